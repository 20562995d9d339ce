# TD-A3C(BC) on the dataset's 32 training houses (td_a3c_bc_houses8.yml) without the labelled replay, as the paper trains
# it: the feed-forward twin of gated_lstm_a3c_bc_houses8.yml, so that the two differ only by the network.
#   TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S" td8nr=benchmarks/ab/td_a3c_bc_houses8_noreplay.yml
InfoNav/SynthHouse-v0:
  # As td_a3c_bc_houses8.yml, except: no replay.
  n_envs: 6
  env_kwargs:
    train_houses: 8
  n_timesteps: !!float 250000
  policy: TDA3CPolicy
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
  policy_kwargs: "dict(state_dim=256, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
