# Ours without the labelled replay on the dataset's 32 training houses (default_houses8_noreplay.yml) with 12 envs
# instead of 6: n_steps stays 10, so an update is a batch of 120, half the updates in the same 250k steps, at the same
# learning rate.
#   TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S" ours8nre12=benchmarks/ab/default_houses8_noreplay_envs12.yml
InfoNav/SynthHouse-v0:
  # As default_houses8_noreplay.yml, except: 12 envs.
  n_envs: 12
  env_kwargs:
    train_houses: 8
  n_timesteps: !!float 250000
  policy: MultiInputPolicy
  n_steps: 10
  learning_rate: 0.0005
  use_rms_prop: false
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.01
  kl_coef: 0.0001
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
  visibility_coef: 1.0
  replay_size: 0
  replay_steps: 0
  policy_kwargs: "dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
