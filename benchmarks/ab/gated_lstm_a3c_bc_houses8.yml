# Gated-LSTM-A3C(BC), the paper's row: the recurrent GatedLSTMPolicy trained by InfoNavA2C with the cross-entropy to the
# oracle's shortest actions, on the dataset's 32 training houses with the same f, budget and supervision as
# td_a3c_bc_houses8_noreplay.yml: no replay, as the paper trains it (with the replay: ..._replay.yml).
#   TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S" glstmbc8=benchmarks/ab/gated_lstm_a3c_bc_houses8.yml
InfoNav/SynthHouse-v0:
  # As td_a3c_bc_houses8_noreplay.yml, except: GatedLSTMPolicy (each view gated by the goal, its default fusion
  # 'gate', in place of the match fusion; an LSTM of 256 over the episode).
  n_envs: 6
  env_kwargs:
    train_houses: 8
  n_timesteps: !!float 250000
  policy: GatedLSTMPolicy
  n_steps: 10
  learning_rate: 0.0005
  use_rms_prop: false
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.0
  kl_coef: 0.0
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
  visibility_coef: 1.0
  replay_size: 0
  replay_steps: 0
  policy_kwargs: "dict(state_dim=256, controller_arch=(256,), lstm_hidden_size=256, freeze_encoder=True, thumbnail=8, state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
