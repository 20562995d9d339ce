# The recurrent policy over the match fusion (gated_lstm_a3c_bc_houses8_match.yml) with the labelled replay of
# td_a3c_bc_houses8.yml and default_houses8.yml, replayed as whole sequences: memory with the recipe of the other two.
#   TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S" lstmmatch8r=benchmarks/ab/gated_lstm_a3c_bc_houses8_match_replay.yml
InfoNav/SynthHouse-v0:
  # As gated_lstm_a3c_bc_houses8_match.yml, except: the replay of the default (30,000 transitions, 4 more steps of 250
  # transitions a rollout), as 3,000 sequences of 10 steps replayed from their stored states.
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
  replay_size: 30000
  replay_steps: 4
  replay_batch_size: 256
  policy_kwargs: "dict(state_dim=256, controller_arch=(256,), lstm_hidden_size=256, fusion='match', freeze_encoder=True, thumbnail=8, state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
