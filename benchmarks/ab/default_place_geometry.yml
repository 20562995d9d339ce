# The default SynthHouse config (zoo_configs/infonav_a2c.yml) with f also pretrained on same-place pairs (place_coef 0.5) and each visible class's distance and bearing (geometry_coef 1.0), 12 epochs.
InfoNav/SynthHouse-v0:
  # The CPU default; what it changes from the paper's configuration and why (each measured, see docs/RESULTS.md):
  # - f is pretrained on the objects visible in each view of the training houses (about 1.5 min), then frozen with
  #   its state of every image cached: an update becomes MLP-only, several times faster on a CPU, and f's
  #   features carry object identity from the start (val SR 2% -> 16-20% at 50-75k steps);
  # - an auxiliary term (visibility_coef) asks, for each view fused with the target, whether the goal is visible;
  # - Adam lr 5e-4 instead of RMSprop 1e-4, narrower layers (256/128/256-128 instead of 512/512/1024-512-256);
  # - the cross-entropy is to the set of shortest actions (ce_target), the terms are per-dimension means.
  n_envs: 6
  n_timesteps: !!float 600000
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
  policy_kwargs: "dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 12
    place_coef: 0.5
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
