# All learning fixes with RMSprop lr 5e-4 (the optimizer alone against fixed.yml).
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
  # pixel_mean=0.0: f read the images uncentred when this was measured (the class default now centres them)
  policy_kwargs: "dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), value_init_gain=1.0, pixel_mean=0.0)"
