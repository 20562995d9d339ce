# The SynthHouse default (benchmarks/ab/default_houses40.yml, zoo_configs/infonav_a2c.yml's section: 160 training
# houses) with 2 replay steps per update instead of 4. On 32 houses half the replay tied over seeds 0-3 (-1.5 / +0.3
# SR; docs/RESULTS.md, "Half the replay") and cut the run's time to 0.66x; this asks the same of the default. Seeds
# 10-12: +2.7 / -0.3 SR over houses40_s10-12, a tie, at 0.62x the time (docs/RESULTS.md, the 160-house bullet).
#   bash benchmarks/ab/seeds.sh "S" r2h40=benchmarks/ab/default_houses40_replay2.yml (against houses40_sS)
InfoNav/SynthHouse-v0:
  # The CPU default; what it changes from the paper's configuration and why (each measured, see docs/RESULTS.md):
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
  #   which carries over to unseen houses (stop-probe val AUC 0.79 -> 0.86; test SR in docs/RESULTS.md);
  # - state_dropout=0.4: in each training sample two fifths of the state dimensions are hidden, one mask for the
  #   views and the goal, against the over-fitting of the 32 training houses (test SR in docs/RESULTS.md);
  # - 250k steps, the budget of the runs that measured it (without dropout, validation SR plateaued after about
  #   250k while training-house SR kept rising); best_model.zip is taken by validation SR.
  n_envs: 6
  env_kwargs:
    train_houses: 40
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
  replay_steps: 2  # the default's 4, halved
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
