# TD-A3C(BC)'s SynthHouse config before replay and the geometry term (f pretrained 8 epochs on the visible classes alone): the runs td_a3c_bc_s0-1.
InfoNav/SynthHouse-v0:
  # The same CPU changes as infonav_a2c.yml (pretrained frozen f, the visibility term, Adam, the set of shortest
  # actions), so that this row differs from Ours only by the imagination module and its two terms.
  n_envs: 6
  n_timesteps: !!float 600000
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
  policy_kwargs: "dict(state_dim=256, controller_arch=(256, 128), freeze_encoder=True, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 8
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
