# default_pretrain16_geometry_replay.yml (the default) with an 8x8 thumbnail of each image appended to its state and the Siamese fusion [view, goal, view*goal, |view-goal|]: the stop probe (benchmarks/stop_probe.py --thumbnail 8) tells a goal view from another view of the goal object in unseen houses with AUC 0.86 against 0.79.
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
  replay_size: 30000
  replay_steps: 4
  replay_batch_size: 256
  policy_kwargs: "dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
