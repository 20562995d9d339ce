env: InfoNav/SynthHouse-v0
algo: infonav_a2c
config_file: benchmarks/ab/fixed_rmsprop_centred.yml
seed: 2
device: auto
n_timesteps: 100000
n_envs: 6
vec_env: dummy
eval_freq: 50000
eval_episodes: null
eval_train_episodes: 50
checkpoint_freq: 50000
keep_replay: false
encoder_file: null
hyperparams:
  n_envs: 6
  n_timesteps: 100000.0
  policy: MultiInputPolicy
  n_steps: 10
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.01
  kl_coef: 0.0001
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
  callback:
  - sb3_infonav.callbacks.SceneCurriculum:
      categories:
      - kitchen
      - living_room
      - bedroom
      - bathroom
      stage_timesteps: 25000
  learning_rate: 0.0005
  policy_kwargs: dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), value_init_gain=1.0)
