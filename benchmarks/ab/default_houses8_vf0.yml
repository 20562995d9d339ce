# The SynthHouse default on 32 houses (benchmarks/ab/default_houses8.yml) with vf_coef 0: no value term, the
# paper's Ours-NoVal row. With pg_coef 0 the value head is never read for acting, yet its loss gives 43-45% of the
# gradient on the shared layers (benchmarks/grad_shares.py on the state adapter). Asks whether the fusion and the
# controller, shaped by the supervised terms alone, generalize better and whether the margin over TD-A3C(BC) (the
# same change) grows. TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S"
#   ours8v=benchmarks/ab/default_houses8_vf0.yml td8v=benchmarks/ab/td_a3c_bc_houses8_vf0.yml
InfoNav/SynthHouse-v0:
  # As default_houses8.yml (the CPU default on 32 houses), except: vf_coef=0 (no value term).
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
  vf_coef: 0.0  # no value term (Ours-NoVal)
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
