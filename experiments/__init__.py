"""Experiment scripts reproducing the paper's results in simulation.

* :mod:`experiments.table2`: Table 2 (ASE of cases 1-4) and Figs. 3-6,
  ``python -m experiments.table2 --out DIR``.
* :mod:`experiments.disturbance`: the impulse-rejection experiment of Figs. 7-8,
  ``python -m experiments.disturbance --out DIR``.
* :mod:`experiments.compare`: learned agents and residual hybrids against the paper's
  controllers and a tuned EID-LQR, ASE and falls across scenarios,
  ``python -m experiments.compare --out DIR`` (models from ``models/``).
* :mod:`experiments.tune_eid_lqr`: ``eid_lqr_tuned``, EID-LQR's Q, R and observer poles optimized
  for ASE without a fall on the training distribution.
* :mod:`experiments.residual_scale`: the residual agent's authority chosen by a measured sweep.
* :mod:`experiments.swingup`, :mod:`experiments.margins`, :mod:`experiments.effects`: the
  swing-up benchmark, the margin of each modelled effect per controller, one effect at a time.
* :mod:`experiments.common`: the metrics (ASE of eq. 41, confidence interval), atomic result
  writing, the git revision, the command-line parser built from an ``Args`` dataclass, and the
  batched roll-out both scripts share.

Each script writes its results (JSON, markdown, PNG figures) atomically and records the scenario,
seeds, git revision and command line that produced them.
"""
