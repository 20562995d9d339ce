# Gated-LSTM-A3C(BC): a recurrent policy (each view gated by the goal, an LSTM over the episode; Wu et al. 2018) over the
# same encoder, cross-entropy to a^gt only. InfoNavA2C carries the LSTM's state through its rollouts and trains on
# whole rollouts (truncated backpropagation through n_steps). No replay, as the paper trains it (replay_steps > 0
# replays whole sequences from their stored states).
# rl-zoo hyperparameters keyed by env id. Use with
#   sb3-infonav train --config gated_lstm_a3c_bc.yml [--env ID]
#   sb3-infonav zoo train --algo infonav_a2c --env ID --conf-file zoo_configs/gated_lstm_a3c_bc.yml --gym-packages sb3_infonav
# Paper settings (Wu et al. 2021, Appendix): 6 workers x 10 unrolled steps (batch 60), RMSprop lr 1e-4
# (alpha 0.99, eps 1e-5: A2C's RMSprop defaults), gamma 0.99, n-step returns (gae_lambda 1.0), grad clip 0.5,
# loss weights alpha (ce_coef) 1.0, omega (vf_coef) 0.5.
# SynthHouse: the CPU default of infonav_a2c.yml with this row's changes, so that Table I compares like with like;
# the AI2-THOR and AVD budgets are starting points for a GPU machine.
# TestHouse (the hand-made test scene) has a smoke-test budget.

InfoNav/SynthHouse-v0:
  # As infonav_a2c.yml (the CPU default), except: GatedLSTMPolicy (no imagination module, so no reconstruction and
  # no KL; each view gated by the goal, its default fusion 'gate', in place of the match fusion; an LSTM of 256 after
  # the gated views), no replay. Measured on the dataset's 32 training houses
  # (benchmarks/ab/gated_lstm_a3c_bc_houses8.yml; docs/RESULTS.md). The gate is the paper's and costs it there:
  # fusion='match' in policy_kwargs, the same LSTM over the feed-forward rows' comparison, tested +11.9 / +14.2 SR
  # over it (known / novel targets, seeds 0-3) and level with TD-A3C(BC).
  n_envs: 6
  env_kwargs:
    train_houses: 40
  n_timesteps: !!float 250000
  policy: GatedLSTMPolicy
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
  replay_size: 0
  replay_steps: 0
  policy_kwargs: "dict(state_dim=256, controller_arch=(256,), lstm_hidden_size=256, freeze_encoder=True, thumbnail=8, state_dropout=0.4, value_init_gain=1.0)"
  pretrain_encoder:
    epochs: 16
    geometry_coef: 1.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 50000

InfoNav/THOR-v0:
  n_envs: 6
  n_timesteps: !!float 2e+07
  policy: GatedLSTMPolicy
  n_steps: 10
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.0
  kl_coef: 0.0
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
  # the paper's curriculum: kitchens first, one more scene category per stage
  callback:
    - sb3_infonav.callbacks.SceneCurriculum:
        categories: [kitchen, living_room, bedroom, bathroom]
        stage_timesteps: 5000000

InfoNav/AVD-v0:
  n_envs: 6
  n_timesteps: !!float 1e+07
  policy: GatedLSTMPolicy
  n_steps: 10
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.0
  kl_coef: 0.0
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0

InfoNav/TestHouse-v0:
  n_envs: 6
  n_timesteps: !!float 2000
  policy: GatedLSTMPolicy
  n_steps: 10
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ce_coef: 1.0
  recon_coef: 0.0
  kl_coef: 0.0
  vf_coef: 0.5
  pg_coef: 0.0
  ent_coef: 0.0
