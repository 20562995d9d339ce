# The SynthHouse default on 32 houses (benchmarks/ab/default_houses8.yml) with 2 replay steps per update instead of
# 4. The replay takes about three quarters of a default run's training time (docs/PERFORMANCE.md), so half the steps
# would train the 250k steps in about 37% less time. Asks what the halved replay costs in test SR: each transition is
# replayed about 8.5 times in its stay in the buffer instead of 17. Over seeds 0-3: -1.5 / +0.3 SR, a tie
# (docs/RESULTS.md, "Half the replay"). TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S"
#   ours8r2=benchmarks/ab/default_houses8_replay2.yml (against ours8r_sS, default_houses8.yml on f pretrained the same way)
InfoNav/SynthHouse-v0:
  # As default_houses8.yml (the CPU default on 32 houses), except: replay_steps 2.
  n_envs: 6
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
