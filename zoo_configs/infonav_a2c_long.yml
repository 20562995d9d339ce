# Ours, the long SynthHouse configuration: the default (infonav_a2c.yml) trained on the paper's AI2-THOR count of
# training houses, 20 a category (env_kwargs train_houses: 20, 80 houses; the 48 added ones are generated past house
# 12 by the same seed rule, so the val and test houses and their task lists are the default's). What bounds the
# default is generalization from its 32 training houses (validation SR flat from 250k to 600k steps while the
# training-house SR climbs, README "Results"); the same 250k steps on 2.5 times the houses, with the model taken by
# validation SR on the whole 250-task validation list, raise the test SR to the paper's AI2-THOR level. About 80 min
# on 2 cores with two runs at once (f's pretraining on the 80 houses: 12-16 min of it).
#   sb3-infonav train --config infonav_a2c_long.yml
# Same as benchmarks/ab/default_dropout04_houses20.yml, the runs that measured it.
InfoNav/SynthHouse-v0:
  # every setting but train_houses is the default's (tests/test_workflow.py checks it); what each changes from the
  # paper's configuration and why: infonav_a2c.yml's SynthHouse section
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
