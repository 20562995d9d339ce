# The SynthHouse default on 32 houses (benchmarks/ab/default_houses8.yml) with policy_kwargs prior='standard_normal':
# the paper's Ours-VallinaGen row (a vanilla VAE prior p(z) = N(0, I) in place of p(z | f(x_t), a^gt_t)), on the same f
# a seed as ours8 and td8.
#   TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S" ours8vallina=benchmarks/ab/default_houses8_vallinagen.yml
InfoNav/SynthHouse-v0:
  # As default_houses8.yml (the CPU default on 32 houses), except: policy_kwargs prior='standard_normal'.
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
  replay_steps: 4
  replay_batch_size: 256
  policy_kwargs: "dict(prior='standard_normal', state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
