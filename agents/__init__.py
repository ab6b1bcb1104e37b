"""agents: stable-baselines3 agents on the rip_gym plant, alone or as residuals on EID-LQR.

* :mod:`agents.control`: the env an agent trains in (:class:`~agents.control.AgentEnv`: 100 Hz
  agent, 1 kHz plant and base controller) and the trained agent as a batched 1 kHz policy
  (:class:`~agents.control.AgentPolicy`).
* :mod:`agents.config`: hyperparameters in rl-zoo3's YAML format, read with ``yaml.safe_load``.
* :mod:`agents.models`: building, saving (with a manifest), safe loading and checkpoints.
* ``python -m agents.train``: the training command.
"""

from agents.config import ALGORITHMS, AgentConfig, load_hyperparams
from agents.control import AGENT_PERIOD, AgentEnv, AgentPolicy, TrainingReward, make_base
from agents.models import UntrustedFileError, agent_policy, load_agent, save_agent

__all__ = [
    "AGENT_PERIOD",
    "ALGORITHMS",
    "AgentConfig",
    "AgentEnv",
    "AgentPolicy",
    "TrainingReward",
    "UntrustedFileError",
    "agent_policy",
    "load_agent",
    "load_hyperparams",
    "make_base",
    "save_agent",
]
