# TD3 hyperparameters in rl-zoo3's format (read with yaml.safe_load; see agents/config.py).
RIPTrack-v1:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  scenario: uncertain
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"

RIPTrack-v1-residual:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  scenario: uncertain
  base: eid_lqr
  reward_error_scale: 0.01
  residual_scale: 1.0  # the SAC sweep's best (python -m experiments.residual_scale)
  actor_warmup_steps: 10000
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.3
  policy_kwargs: "dict(net_arch=[64, 64])"
