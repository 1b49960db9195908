"""Reinforcement learning: tasks, environments, DDPG, Q-learning, training.

The pipeline's training stage: :func:`train_policies` trains one agent per
fuzzy centre (times ``seeds_per_centre``), K agents in lock-step in one
process, and returns a :class:`ferl_ctrl.PolicyBank`.
"""

from .envs import PlantEnv, VecPlantEnv
from .task import OBSERVATIONS, Task, observe

__all__ = ["OBSERVATIONS", "PlantEnv", "Task", "VecPlantEnv", "observe"]
