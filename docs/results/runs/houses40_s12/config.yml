env: InfoNav/SynthHouse-v0
algo: infonav_a2c
config_file: benchmarks/ab/default_houses40.yml
seed: 12
device: auto
n_timesteps: 250000
n_envs: 6
vec_env: dummy
eval_freq: 50000
eval_episodes: null
eval_train_episodes: 50
checkpoint_freq: 50000
keep_replay: false
encoder_file: runs/f12/encoder.pt
hyperparams:
  n_envs: 6
  env_kwargs:
    train_houses: 40
  n_timesteps: 250000.0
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
  replay_size: 30000
  replay_steps: 4
  replay_batch_size: 256
  policy_kwargs: dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True,
    thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0)
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  callback:
  - sb3_infonav.callbacks.SceneCurriculum:
      categories:
      - kitchen
      - living_room
      - bedroom
      - bathroom
      stage_timesteps: 50000
