# zoo_configs/td_a3c_bc.yml's SynthHouse section with Adam's eps at 1e-8 (PyTorch's) instead of SB3's 1e-5: the
# baseline for benchmarks/ab/default_eps1e-8.yml, so that what eps does to Ours' imagination is told apart from what
# it does to the layers both models share (TD-A3C(BC)'s controller: mean step factor 0.58 at 1e-5,
# docs/results/adam_eps_probe.json).
InfoNav/SynthHouse-v0:
  # As infonav_a2c.yml (the CPU default), except: TDA3CPolicy (no imagination module), so no reconstruction and no KL.
  # Measured at 250k steps on these 160 training houses (docs/results/runs/td40_s*, 12 seeds), on 80 (train_houses: 20;
  # td20_s*_val250, 3 seeds) and on the dataset's 32 (td04_s*, 3 seeds; docs/RESULTS.md).
  n_envs: 6
  env_kwargs:
    train_houses: 40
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
  policy_kwargs: "dict(state_dim=256, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0, optimizer_kwargs=dict(eps=1e-8))"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
