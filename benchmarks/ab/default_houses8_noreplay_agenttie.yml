# Ours without the labelled replay on the dataset's 32 training houses (default_houses8_noreplay.yml) with the
# authors' relabelling (env_kwargs oracle_tie_break: agent): where the agent's action is one of the shortest, it is
# a^gt_t and the view it reached x^gt_{t+1}, so the prior and the generator learn the view of the agent's own choice
# among tied actions rather than of the lowest id. The cross-entropy is to the set of shortest actions either way, so
# TD-A3C(BC) (td_a3c_bc_houses8_noreplay.yml) would train the same with it: its runs td8nr pair with these.
#   TRAIN_HOUSES=8 bash benchmarks/ab/seeds.sh "S" ours8nragent=benchmarks/ab/default_houses8_noreplay_agenttie.yml
InfoNav/SynthHouse-v0:
  # As default_houses8_noreplay.yml, except: a^gt_t and x^gt_{t+1} follow the agent's shortest action.
  n_envs: 6
  env_kwargs:
    train_houses: 8
    oracle_tie_break: agent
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
  replay_size: 0
  replay_steps: 0
  policy_kwargs: "dict(state_dim=256, latent_dim=128, controller_arch=(256, 128), freeze_encoder=True, thumbnail=8, fusion='match', state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000
