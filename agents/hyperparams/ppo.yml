# PPO hyperparameters in rl-zoo3's format (read with yaml.safe_load; see agents/config.py).
RIPTrack-v1:
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  scenario: uncertain
  n_envs: 8
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"

RIPTrack-v1-residual:
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  scenario: uncertain
  base: eid_lqr
  reward_error_scale: 0.01
  residual_scale: 2.0  # python -m experiments.residual_scale --algo ppo (results/residual_scale_ppo): best of 1, 2, 4 V
  actor_warmup_steps: 20000
  n_envs: 8
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
