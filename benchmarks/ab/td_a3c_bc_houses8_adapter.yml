# TD-A3C(BC) on 32 houses (benchmarks/ab/td_a3c_bc_houses8.yml) with a trained residual MLP over f's
# cached states (state_adapter=True, sb3_infonav.torch_layers.StateAdapter), f itself frozen as before. Asks whether
# the reconstruction and the KL, given a layer of the representation to shape (the paper trains f by every term),
# open a margin over TD-A3C(BC) given the same layer. TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S"
#   ours8a=benchmarks/ab/default_houses8_adapter.yml td8a=benchmarks/ab/td_a3c_bc_houses8_adapter.yml
InfoNav/SynthHouse-v0:
  # As infonav_a2c.yml (the CPU default), except: TDA3CPolicy (no imagination module), so no reconstruction and no KL.
  n_envs: 6
  env_kwargs:
    train_houses: 8
  n_timesteps: !!float 250000
  policy: TDA3CPolicy
  n_steps: 10
  learning_rate: 0.0005
  use_rms_prop: false
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.0
  kl_coef: 0.0
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
  visibility_coef: 1.0
  replay_size: 30000
  replay_steps: 4
  replay_batch_size: 256
  policy_kwargs: "dict(state_dim=256, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0, state_adapter=True)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
