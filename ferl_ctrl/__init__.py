"""ferl_ctrl: fuzzy ensembles of reinforcement-learning policies for python-control.

The flat public API; see the user guide for the pipeline
ParameterSpace -> fcm -> train_policies -> FuzzyEnsemble -> python-control blocks.
"""

from .exceptions import (
    FerlArgument,
    FerlDimension,
    FerlError,
    FerlMissingDependency,
    FerlValueError,
)
from .params import ParameterSpace
from .plant import Plant
from .policy import (
    OBSERVATIONS,
    CallablePolicy,
    LinearPolicy,
    MLPPolicy,
    Policy,
    PolicyBank,
    TabularPolicy,
    register_observation,
)
from .sim import RolloutResult, rollout

__version__ = "0.1.0"

__all__ = [
    "FerlArgument",
    "FerlDimension",
    "FerlError",
    "FerlMissingDependency",
    "FerlValueError",
    "ParameterSpace",
    "Plant",
    "OBSERVATIONS",
    "CallablePolicy",
    "LinearPolicy",
    "MLPPolicy",
    "Policy",
    "PolicyBank",
    "TabularPolicy",
    "register_observation",
    "RolloutResult",
    "rollout",
]
