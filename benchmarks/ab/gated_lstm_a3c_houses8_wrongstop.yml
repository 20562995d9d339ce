# Gated-LSTM-A3C on 32 houses (benchmarks/ab/gated_lstm_a3c_houses8.yml) with the wrong-stop penalty of the authors'
# code: a stop outside the goal set is rewarded -5 (env_kwargs reward_wrong_stop), the first action's too, instead of
# Eq. 1's reward for it.
#   sb3-infonav train --algo recurrent_ppo --config benchmarks/ab/gated_lstm_a3c_houses8_wrongstop.yml --seed S --out DIR
InfoNav/SynthHouse-v0:
  # As zoo_configs/gated_lstm_a3c.yml, except: env_kwargs train_houses 8 and reward_wrong_stop -5.
  n_envs: 6
  env_kwargs:
    train_houses: 8
    reward_wrong_stop: -5.0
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
