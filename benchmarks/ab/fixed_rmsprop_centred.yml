# fixed_rmsprop.yml with f reading centred images (pixel_mean 0.5, the class default), all else the same.
InfoNav/SynthHouse-v0:
  n_envs: 6
  n_timesteps: !!float 100000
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
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 25000
  learning_rate: 0.0005
  policy_kwargs: "dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), value_init_gain=1.0)"
