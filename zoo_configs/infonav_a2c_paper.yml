# Ours exactly as the paper configures it (Wu et al. 2021, Sec. III and Appendix), for a GPU machine:
#   the authors' encoder for 300x300 images (six 5x5 stride-2 spectral-norm convolutions, a 3x3 convolution,
#   1024 -> 512), states and z of 512, controller 1024-512-256; RMSprop lr 1e-4 (alpha 0.99, eps 1e-5);
#   6 workers x 10 steps; gamma 0.99 with n-step returns; grad clip 0.5; alpha 1, beta 0.01, gamma 1e-4,
#   omega 0.5; the cross-entropy to the single oracle action; f trained end to end from scratch; the scene
#   curriculum. The reconstruction and KL are per-dimension means, as in the authors' code. f reads its images
#   centred (pixel_mean 0.5, the class default): the paper does not say how it scales them.
#   sb3-infonav train --config infonav_a2c_paper.yml --env InfoNav/THOR-v0 --device cuda
# The SynthHouse section renders the embedded houses at 300x300 only by resizing its 64x64 images; it is here
# for a like-for-like comparison with the CPU default, not as a recommended setting.

InfoNav/THOR-v0:
  n_envs: 6
  n_timesteps: !!float 2e+07
  policy: MultiInputPolicy
  n_steps: 10
  learning_rate: 0.0001
  use_rms_prop: true
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.01
  kl_coef: 0.0001
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
  ce_target: oracle_action
  env_kwargs:
    resolution: 300
  policy_kwargs: "dict(encoder='paper', state_dim=512, latent_dim=512, controller_arch=(1024, 512, 256))"
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 5000000

InfoNav/SynthHouse-v0:
  n_envs: 6
  n_timesteps: !!float 2e+07
  policy: MultiInputPolicy
  n_steps: 10
  learning_rate: 0.0001
  use_rms_prop: true
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.01
  kl_coef: 0.0001
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
  ce_target: oracle_action
  env_kwargs:  # the paper's 20 training houses a category
    resolution: 300
    train_houses: 20
  policy_kwargs: "dict(encoder='paper', state_dim=512, latent_dim=512, controller_arch=(1024, 512, 256))"
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 5000000
