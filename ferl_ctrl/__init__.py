"""ferl_ctrl: fuzzy ensembles of reinforcement-learning policies for python-control.

The flat public API; see the user guide for the pipeline
ParameterSpace -> fcm -> train_policies -> FuzzyEnsemble -> python-control blocks.
"""

from . import plotting
from . import rl
from .ensemble import FuzzyEnsemble, create_ensemble_iosystem, linearize_closed_loop
from .exceptions import (
    FerlArgument,
    FerlDimension,
    FerlError,
    FerlMissingDependency,
    FerlValueError,
)
from .estimator import (
    BatchRLS,
    ChangeDetection,
    EstimatorInTheLoop,
    ModelEstimator,
    RLS,
    create_rls_estimator,
)
from .fuzzy import FuzzyPartition, choose_n_clusters, fcm
from .params import ParameterSpace
from .plant import Plant
from .plotting import plot_partition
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
from .rl.train import TrainingReport, train_policies
from .sim import RolloutResult, rollout
from . import metrics  # noqa: E402  (scores: ferl_ctrl.metrics)
from .baselines import (  # noqa: E402
    LQR,
    PID,
    EnergySwingUp,
    GainScheduledLQR,
    SlungLoadTracker,
    create_gainsched_lqr_iosystem,
    create_lqr_iosystem,
    create_pid_iosystem,
    create_slung_load_tracker_iosystem,
    create_swingup_iosystem,
)
from .metrics import (  # noqa: E402
    failure_map,
    failure_rate,
    mann_whitney,
    summary_statistics,
    swingup_success,
    swingup_time,
    tracking_rmse,
)

__version__ = "0.1.0"

__all__ = [
    "rl",
    "TrainingReport",
    "train_policies",
    "metrics",
    "LQR",
    "PID",
    "EnergySwingUp",
    "GainScheduledLQR",
    "SlungLoadTracker",
    "create_slung_load_tracker_iosystem",
    "create_gainsched_lqr_iosystem",
    "create_lqr_iosystem",
    "create_pid_iosystem",
    "create_swingup_iosystem",
    "failure_map",
    "failure_rate",
    "mann_whitney",
    "summary_statistics",
    "swingup_success",
    "swingup_time",
    "tracking_rmse",
    "FerlArgument",
    "FerlDimension",
    "FerlError",
    "FerlMissingDependency",
    "FerlValueError",
    "BatchRLS",
    "ChangeDetection",
    "EstimatorInTheLoop",
    "ModelEstimator",
    "RLS",
    "create_rls_estimator",
    "FuzzyEnsemble",
    "create_ensemble_iosystem",
    "linearize_closed_loop",
    "FuzzyPartition",
    "choose_n_clusters",
    "fcm",
    "ParameterSpace",
    "Plant",
    "plot_partition",
    "plotting",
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
