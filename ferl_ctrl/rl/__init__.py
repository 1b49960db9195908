"""Reinforcement learning: tasks, environments, DDPG, Q-learning, training.

The pipeline's training stage: :func:`~ferl_ctrl.train_policies` trains one agent per
fuzzy centre (times ``seeds_per_center``), K agents in lock-step in one
process, and returns a :class:`ferl_ctrl.PolicyBank`.

Modules: :mod:`~ferl_ctrl.rl.task` (what is learnt), :mod:`~ferl_ctrl.rl.envs`
(Gymnasium environments), :mod:`~ferl_ctrl.rl.ddpg` (lock-step DDPG), with
:mod:`~ferl_ctrl.rl.ddpg_config` (its configuration), :mod:`~ferl_ctrl.rl.stacked` (its
stacked networks and Adam) and :mod:`~ferl_ctrl.rl.ddpg_state` (its checkpoint state and
progress),
:mod:`~ferl_ctrl.rl.qlearning` (tabular), :mod:`~ferl_ctrl.rl.result` (what both
return), :mod:`~ferl_ctrl.rl.train` (``train_policies`` and executors),
:mod:`~ferl_ctrl.rl.checkpoint`,
:mod:`~ferl_ctrl.rl.interop` (Stable-Baselines3, TorchScript, ONNX).
"""

from .ddpg import LockstepDDPG, train_ddpg
from .ddpg_config import DDPGConfig
from .envs import PlantEnv, VecPlantEnv, make_env
from .interop import (
    convert_to_bank,
    from_onnx,
    from_torchscript,
    policy_from_sb3,
    to_onnx,
    to_torchscript,
)
from .qlearning import QLearningConfig, train_qlearning
from .report import TrainingReport
from .result import TrainResult
from .task import OBSERVATIONS, Task, observe
from .train import agent_seed, train_policies, training_status

__all__ = [
    "DDPGConfig",
    "LockstepDDPG",
    "OBSERVATIONS",
    "PlantEnv",
    "QLearningConfig",
    "Task",
    "TrainResult",
    "TrainingReport",
    "VecPlantEnv",
    "agent_seed",
    "convert_to_bank",
    "from_onnx",
    "from_torchscript",
    "make_env",
    "observe",
    "policy_from_sb3",
    "to_onnx",
    "to_torchscript",
    "train_ddpg",
    "train_policies",
    "train_qlearning",
    "training_status",
]
