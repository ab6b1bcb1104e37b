# A 2 x 2 grid with tiny budgets (a few minutes on 2 cores):
#   python -m experiments.sweep examples/sweep_tiny.yaml --out results/sweep_tiny [--ray --workers 2]
name: tiny
algorithms: [ppo]
residual: [false, true]
training_scenarios: [uncertain]
seeds: [0, 1]
timesteps: 2048
hyperparams:
  ppo: {n_envs: 4, n_steps: 128, batch_size: 128, n_epochs: 2}
  residual_ppo: {actor_warmup_steps: 0}
baselines: [eid_lqr]
evaluation:
  scenarios: [nominal, ood]
  episodes: 4
  seed: 0
