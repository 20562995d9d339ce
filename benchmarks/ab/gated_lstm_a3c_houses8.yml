# Gated-LSTM-A3C as shipped (zoo_configs/gated_lstm_a3c.yml: sb3-contrib RecurrentPPO over the raw images, the
# policy gradient only, no oracle labels) on the dataset's own 8 training houses a category (32 houses instead of
# 160; val and test houses and task lists unchanged): the paper's Gated-LSTM-A3C row beside the 32-house Table I rows.
#   sb3-infonav train --algo recurrent_ppo --config benchmarks/ab/gated_lstm_a3c_houses8.yml --seed S --out DIR
InfoNav/SynthHouse-v0:
  # As zoo_configs/gated_lstm_a3c.yml, except: env_kwargs train_houses 8.
  n_envs: 6
  env_kwargs:
    train_houses: 8
  n_timesteps: !!float 250000
  policy: MultiInputLstmPolicy
  n_steps: 10
  batch_size: 60
  n_epochs: 1
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 1.0
  max_grad_norm: 0.5
  ent_coef: 0.01
  vf_coef: 0.5
  policy_kwargs: "dict(lstm_hidden_size=256)"
