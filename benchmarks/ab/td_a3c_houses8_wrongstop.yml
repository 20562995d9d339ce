# TD-A3C on 32 houses (benchmarks/ab/td_a3c_houses8.yml) with the wrong-stop penalty of the authors' code: a stop
# outside the goal set is rewarded -5 (env_kwargs reward_wrong_stop), the first action's too, instead of Eq. 1's reward
# for it. Under Eq. 1 the policy gradient alone learns to stop at once (98% of the test episodes end in a wrong stop at
# step 2.3).
#   TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S" tdrl8ws=benchmarks/ab/td_a3c_houses8_wrongstop.yml
InfoNav/SynthHouse-v0:
  # As zoo_configs/td_a3c.yml, except: env_kwargs train_houses 8 and reward_wrong_stop -5.
  n_envs: 6
  env_kwargs:
    train_houses: 8
    reward_wrong_stop: -5.0
  n_timesteps: !!float 250000
  policy: TDA3CPolicy
  n_steps: 10
  learning_rate: 0.0005
  use_rms_prop: false
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 0.0
  recon_coef: 0.0
  kl_coef: 0.0
  vf_coef: 0.5
  pg_coef: 1.0
  ent_coef: 0.01
  visibility_coef: 0.0
  replay_size: 0
  replay_steps: 0
  replay_batch_size: 256
  policy_kwargs: "dict(state_dim=256, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
