# The 2 x 2 grid of sweep_tiny.yaml with 10 times the budget, for measuring scaling:
#   python -m experiments.sweep examples/sweep_small.yaml --out results/sweep_small --ray --workers 2
name: small
algorithms: [ppo]
residual: [false, true]
training_scenarios: [uncertain]
seeds: [0, 1]
timesteps: 20480
hyperparams:
  ppo: {n_envs: 4, n_steps: 128, batch_size: 128, n_epochs: 2}
  residual_ppo: {actor_warmup_steps: 0}
baselines: [eid_lqr]
evaluation:
  scenarios: [nominal, ood]
  episodes: 4
  seed: 0
