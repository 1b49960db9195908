"""The paper's inverted pendulum, in one place.

* :mod:`~ferl_ctrl.models.pendulum.dynamics`: the model (:func:`plant`, its
  parameter box, the swing-up task and the RLS regression of the adaptive loop);
* :mod:`~ferl_ctrl.models.pendulum.swingup`: the model-based baseline, the
  energy swing-up oracle (:class:`~ferl_ctrl.EnergySwingUp`,
  :func:`~ferl_ctrl.create_swingup_iosystem`).

Every public name of the two is importable from here.

Examples
--------
>>> import ferl_ctrl as fc
>>> from ferl_ctrl.models import pendulum
>>> pendulum.EnergySwingUp is fc.EnergySwingUp, pendulum.RLS_MODEL.name
(True, 'pendulum')
"""

from .dynamics import (
    DT,
    NOMINAL,
    RLS_DEAD_ZONE,
    RLS_MODEL,
    U_MAX_SIM,
    U_MAX_TRAIN,
    UPRIGHT_ANGLE,
    G,
    UprightRegion,
    default_space,
    near_upright,
    params_to_rls,
    plant,
    rls_angle_regression,
    rls_regression,
    rls_to_params,
    swingup_task,
    wrap,
)
from .swingup import PLAN_CANDIDATES, EnergySwingUp, create_swingup_iosystem

__all__ = [
    "G", "NOMINAL", "U_MAX_SIM", "U_MAX_TRAIN", "DT", "default_space", "plant", "swingup_task",
    "wrap", "near_upright", "UprightRegion", "UPRIGHT_ANGLE", "params_to_rls", "rls_regression",
    "rls_to_params", "rls_angle_regression",
    "RLS_DEAD_ZONE", "RLS_MODEL", "EnergySwingUp", "create_swingup_iosystem", "PLAN_CANDIDATES",
]
