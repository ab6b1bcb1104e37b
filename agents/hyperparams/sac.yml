# SAC hyperparameters in rl-zoo3's format (read with yaml.safe_load; see agents/config.py).
# The agent acts at 100 Hz on the 1 kHz plant (agents/control.py). Budgets fit the 2-core
# machine: about 30 minutes of training per agent (the manifests in models/ record the wall time).
RIPTrack-v1:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  scenario: uncertain
  learning_rate: !!float 3e-4
  buffer_size: 200000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"

RIPTrack-v1-residual:
  n_timesteps: !!float 1.5e5
  policy: 'MlpPolicy'
  scenario: uncertain
  base: eid_lqr
  reward_error_scale: 0.01
  residual_scale: 1.0  # python -m experiments.residual_scale (results/residual_scale): best of 0.25, 0.5, 1, 2 V
  actor_warmup_steps: 10000
  residual_log_std_init: -1.0
  learning_rate: !!float 3e-4
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"

RIPSwingUp-v1:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  scenario: uncertain
  reward_error_scale: 2.0
  learning_rate: !!float 3e-4
  buffer_size: 200000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"

RIPSwingUp-v1-residual:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  scenario: uncertain
  base: swingup_eid_lqr
  residual_scale: 1.0
  actor_warmup_steps: 10000
  residual_log_std_init: -1.0
  reward_error_scale: 2.0
  learning_rate: !!float 3e-4
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"
