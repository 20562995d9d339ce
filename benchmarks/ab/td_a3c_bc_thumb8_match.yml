# TD-A3C(BC) with the changes of default_thumb8_match.yml: an 8x8 thumbnail of each image appended to its state, and the Siamese fusion [view, goal, view*goal, |view-goal|].
InfoNav/SynthHouse-v0:
  # The same CPU changes as infonav_a2c.yml (pretrained frozen f, the visibility term, Adam, the set of shortest
  # actions), so that this row differs from Ours only by the imagination module and its two terms.
  n_envs: 6
  n_timesteps: !!float 400000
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
  policy_kwargs: "dict(state_dim=256, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
