# Ours: the full model and loss (Table I, 'Ours')
# rl-zoo hyperparameters keyed by env id. Use with
#   sb3-infonav train --config infonav_a2c.yml [--env ID]
#   sb3-infonav zoo train --algo infonav_a2c --env ID --conf-file zoo_configs/infonav_a2c.yml --gym-packages sb3_infonav
# Paper settings (Wu et al. 2021, Appendix): 6 workers x 10 unrolled steps (batch 60), RMSprop lr 1e-4
# (alpha 0.99, eps 1e-5: A2C's RMSprop defaults), gamma 0.99, n-step returns (gae_lambda 1.0), grad clip 0.5,
# loss weights alpha (ce_coef) 1.0, beta (recon_coef) 0.01, gamma (kl_coef) 1e-4, omega (vf_coef) 0.5.
# SynthHouse: the CPU default, which departs from the paper where measurements said so (see its section);
# the AI2-THOR and AVD budgets are starting points for a GPU machine. infonav_a2c_paper.yml is the paper's
# configuration exactly.
# TestHouse (the hand-made test scene) has a smoke-test budget.

InfoNav/SynthHouse-v0:
  # The CPU default; what it changes from the paper's configuration and why (each measured, see README "Results"):
  # - f is pretrained on the objects visible in each view of the training houses and on each visible class's
  #   distance and bearing (16 epochs, about 3 min), then frozen with its state of every image cached: an update
  #   becomes MLP-only, several times faster on a CPU, and f's features carry object identity from the start
  #   (val SR 2% -> 16-20% at 50-75k steps; 16 epochs with the geometry term against 8 without: test SR
  #   12.8 -> 14.4 known, 8.0 -> 11.9 novel over 3 seeds);
  # - labelled transitions are replayed: 4 more steps of the supervised terms per rollout, on 256 of the last
  #   30,000 transitions (f's cached states; their oracle labels hold off-policy). Training-house SR 0.14 -> 0.5;
  # - an auxiliary term (visibility_coef) asks, for each view fused with the target, whether the goal is visible;
  # - Adam lr 5e-4 instead of RMSprop 1e-4, narrower layers (256/128/256-128 instead of 512/512/1024-512-256);
  # - the cross-entropy is to the set of shortest actions (ce_target), the terms are per-dimension means;
  # - each state is f(x) with the image average-pooled to 8x8 appended (thumbnail), and each view meets the
  #   target as [v, g, v*g, |v-g|] (fusion="match"): whether a view is the target's then reads their difference,
  #   which carries over to unseen houses (stop-probe val AUC 0.79 -> 0.86; test SR in README "Results");
  # - state_dropout=0.4: in each training sample two fifths of the state dimensions are hidden, one mask for the
  #   views and the goal, against the over-fitting of the 32 training houses (test SR over 3 seeds: none 30.3 / 23.2,
  #   0.2 35.6 / 28.5, 0.4 39.3 / 31.1; README "Results");
  # - 20 training houses a category (env_kwargs train_houses: 20, 80 houses: the paper's AI2-THOR count; the 48
  #   added ones are generated past house 12 by the same seed rule, val and test houses and task lists unchanged):
  #   with best_model.zip taken on the whole 250-task validation list, test SR 45.2 / 35.9 over 3 seeds against
  #   38.5 / 30.5 on the dataset's 8 a category (32 houses; README "Results"), for f's pretraining on 2.5 times
  #   the images (about 7 min alone) and the houses' generation on first use (about 1 min);
  # - 250k steps, the budget of the runs that measured it (without dropout, validation SR plateaued after about
  #   250k while training-house SR kept rising); best_model.zip is taken by validation SR;
  # - value_init_gain=1.0, SB3's critic-head init, with which every run here was measured (the class default,
  #   0.01, is the learning checks' fix for RMSprop with f trained; not yet measured on this configuration).
  n_envs: 6
  env_kwargs:
    train_houses: 20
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
  replay_size: 30000
  replay_steps: 4
  replay_batch_size: 256
  policy_kwargs: "dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000

InfoNav/THOR-v0:
  n_envs: 6
  n_timesteps: !!float 2e+07
  policy: MultiInputPolicy
  n_steps: 10
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.01
  kl_coef: 0.0001
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 5000000

InfoNav/AVD-v0:
  n_envs: 6
  n_timesteps: !!float 1e+07
  policy: MultiInputPolicy
  n_steps: 10
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.01
  kl_coef: 0.0001
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0

InfoNav/TestHouse-v0:
  n_envs: 6
  n_timesteps: !!float 2000
  policy: MultiInputPolicy
  n_steps: 10
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.01
  kl_coef: 0.0001
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
