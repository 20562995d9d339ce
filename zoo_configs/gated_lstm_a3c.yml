# Gated-LSTM-A3C: a recurrent policy over the same observations (Wu et al. 2018), trained by RL.
# sb3-contrib's RecurrentPPO serves as the RL variant (PROTOCOL.md); the BC variant, the paper's row, is InfoNavA2C with
# GatedLSTMPolicy (gated_lstm_a3c_bc.yml).
#   sb3-infonav train --algo recurrent_ppo --config gated_lstm_a3c.yml
#   sb3-infonav zoo train --algo ppo_lstm --env ID --conf-file zoo_configs/gated_lstm_a3c.yml --gym-packages sb3_infonav
InfoNav/SynthHouse-v0:
  n_envs: 6
  env_kwargs:
    train_houses: 40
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
InfoNav/THOR-v0:
  n_envs: 6
  n_timesteps: !!float 2e+07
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
InfoNav/AVD-v0:
  n_envs: 6
  n_timesteps: !!float 1e+07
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
InfoNav/TestHouse-v0:
  n_envs: 6
  n_timesteps: !!float 2000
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
