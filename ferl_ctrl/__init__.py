"""ferl_ctrl: fuzzy ensembles of reinforcement-learning policies for python-control.

The flat public API; see the user guide for the pipeline
ParameterSpace -> fcm -> train_policies -> FuzzyEnsemble -> python-control blocks.
"""

from .ensemble import FuzzyEnsemble, create_ensemble_iosystem, linearize_closed_loop
from .exceptions import (
    FerlArgument,
    FerlDimension,
    FerlError,
    FerlMissingDependency,
    FerlValueError,
)
from .fuzzy import FuzzyPartition, choose_n_clusters, fcm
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
    "FuzzyEnsemble",
    "create_ensemble_iosystem",
    "linearize_closed_loop",
    "FuzzyPartition",
    "choose_n_clusters",
    "fcm",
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
