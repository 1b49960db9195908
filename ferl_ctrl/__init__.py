"""ferl_ctrl: fuzzy ensembles of reinforcement-learning policies for python-control.

The flat public API; see the user guide for the pipeline
ParameterSpace -> fcm -> train_policies -> FuzzyEnsemble -> python-control blocks.
"""

from . import metrics, plotting, pretrained, rl, stats
from .bank import PolicyBank
from .baselines import (
    LQR,
    PID,
    GainScheduledLQR,
    create_gainsched_lqr_iosystem,
    create_lqr_iosystem,
    create_pid_iosystem,
)
from .change_detection import ChangeDetection
from .controller import ControllerIOSystem, create_controller_iosystem, is_stateful
from .convert import as_plant, from_iosys, from_rhs, from_statespace
from .ensemble import FuzzyEnsemble, SwitchedEnsemble
from .ensemble_block import create_ensemble_iosystem, linearize_closed_loop
from .estimator import ModelEstimator, RLSModel
from .estimator_block import create_rls_estimator
from .estimator_loop import EstimatorInTheLoop
from .exceptions import (
    FerlArgument,
    FerlDimension,
    FerlError,
    FerlMissingDependency,
    FerlValueError,
)
from .fuzzy import FuzzyPartition, choose_n_clusters, fcm
from .metrics import (
    failure_map,
    failure_rate,
    mann_whitney,
    summary_statistics,
    swingup_success,
    swingup_time,
    tracking_rmse,
)
from .models.pendulum.swingup import EnergySwingUp, create_swingup_iosystem
from .models.slung_load.tracker import SlungLoadTracker, create_slung_load_tracker_iosystem
from .params import ParameterSpace
from .plant import Plant
from .plotting import plot_partition
from .policy import (
    OBSERVATIONS,
    CallablePolicy,
    LinearPolicy,
    MLPPolicy,
    Policy,
    TabularPolicy,
    register_observation,
)
from .refine import refine_ensemble
from .rl.report import TrainingReport
from .rl.train import train_policies
from .rls import RLS, BatchRLS
from .safeio import __version__  # noqa: F401 (the package's version)
from .sampling import sample_system
from .sim import RolloutResult, rollout
from .validity import ValidatedEnsemble, ValidityMap, build_validity_map

__all__ = [
    "metrics",
    "stats",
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
    "rl",
    "TrainingReport",
    "train_policies",
    "refine_ensemble",
    "ValidityMap",
    "ValidatedEnsemble",
    "build_validity_map",
    "FerlArgument",
    "FerlDimension",
    "FerlError",
    "FerlMissingDependency",
    "FerlValueError",
    "BatchRLS",
    "ChangeDetection",
    "EstimatorInTheLoop",
    "ModelEstimator",
    "RLSModel",
    "RLS",
    "create_rls_estimator",
    "FuzzyEnsemble",
    "SwitchedEnsemble",
    "create_ensemble_iosystem",
    "create_controller_iosystem",
    "ControllerIOSystem",
    "is_stateful",
    "linearize_closed_loop",
    "FuzzyPartition",
    "choose_n_clusters",
    "fcm",
    "ParameterSpace",
    "Plant",
    "as_plant",
    "from_iosys",
    "from_rhs",
    "from_statespace",
    "sample_system",
    "plot_partition",
    "plotting",
    "pretrained",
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

# The shipped slung-load banks name the model's tracking observation: registered here, once
# the package is imported, so that they load in a fresh process (the registry itself knows
# no model).
from .models.slung_load.tracking import register_tracking_observation as _register  # noqa: E402

_register()
del _register
