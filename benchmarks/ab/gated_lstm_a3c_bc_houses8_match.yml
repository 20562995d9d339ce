# Gated-LSTM-A3C(BC) over the match fusion: the recurrent GatedLSTMPolicy trained by InfoNavA2C with the cross-entropy
# to the oracle's shortest actions, on the dataset's 32 training houses with the same f, budget and supervision as
# td_a3c_bc_houses8_noreplay.yml and gated_lstm_a3c_bc_houses8.yml, no replay, with TD-A3C(BC)'s match fusion in place
# of the goal gate: it separates what the LSTM's memory adds (against td_a3c_bc_houses8_noreplay.yml) from what the
# gate costs (against gated_lstm_a3c_bc_houses8.yml).
#   TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S" lstmmatch8=benchmarks/ab/gated_lstm_a3c_bc_houses8_match.yml
InfoNav/SynthHouse-v0:
  # As gated_lstm_a3c_bc_houses8.yml, except: fusion 'match' (each view joined with the goal as TD-A3C(BC) does)
  # in place of the goal gate.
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
  policy_kwargs: "dict(state_dim=256, controller_arch=(256,), lstm_hidden_size=256, fusion='match', freeze_encoder=True, thumbnail=8, state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
