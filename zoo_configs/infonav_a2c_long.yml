# Ours, the long SynthHouse configuration: the paper's 80 training houses (20 a category, the previous default,
# benchmarks/ab/default_dropout04_houses20.yml) for 500k steps instead of 250k. On those houses the training houses
# lead the validation houses by -8 to +22 SR points at 250k steps, against 20-30 on the dataset's 32 houses (whose
# validation SR stayed flat from 250k to 600k steps), so more steps may still generalize. Measured on seed 0 (the
# 250k-step run continued; docs/RESULTS.md): test SR 46.0 / 31.2 against 44.4 / 37.6 for the same run's best model
# by 250k, so the extra steps buy nothing measurable there; it reaches the 45% aimed for on known targets. The
# default (infonav_a2c.yml) has since doubled the training houses, unmeasured at 500k. About 2 h on 2 cores.
#   sb3-infonav train --config infonav_a2c_long.yml
InfoNav/SynthHouse-v0:
  # every setting but n_timesteps is benchmarks/ab/default_dropout04_houses20.yml's, and every one but n_timesteps
  # and train_houses the default's (tests/test_workflow.py checks both); what each changes from the paper's
  # configuration and why: infonav_a2c.yml's SynthHouse section
  n_envs: 6
  env_kwargs:
    train_houses: 20
  n_timesteps: !!float 500000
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
