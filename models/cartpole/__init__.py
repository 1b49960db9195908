"""The cart-pole, in one place: a third shipped model that is not a pendulum.

* :mod:`~ferl_ctrl.models.cartpole.dynamics`: the model
  (:func:`~ferl_ctrl.models.cartpole.dynamics.plant`, its three-parameter box
  ``M, m, l``, the force limit) and the balance-and-recover task
  (:func:`~ferl_ctrl.models.cartpole.dynamics.task`).

``ferl evaluate --model ferl_ctrl.models.cartpole:task`` and the shipped bank
``cartpole-c8`` use :func:`~ferl_ctrl.models.cartpole.dynamics.task`.

Examples
--------
>>> from ferl_ctrl.models import cartpole
>>> cartpole.plant().default_space
ParameterSpace(M=(0.5, 2), m=(0.05, 0.5), l=(0.3, 1))
>>> cartpole.task().name
'cartpole-balance'
"""

from .dynamics import (
    BOX,
    DT,
    F_MAX,
    NOMINAL,
    PARAM_NAMES,
    POS_TOL,
    RAIL,
    STATE_NAMES,
    STEPS,
    STOP_DAMPING,
    STOP_STIFFNESS,
    SUCCESS_TIME,
    SUCCESS_TOL,
    THETA0,
    BalanceTask,
    G,
    accelerations,
    default_space,
    end_stop_force,
    plant,
    task,
    upright_linearization,
)

__all__ = ["G", "NOMINAL", "F_MAX", "DT", "STEPS", "THETA0", "SUCCESS_TOL", "SUCCESS_TIME",
           "POS_TOL", "RAIL", "STOP_STIFFNESS", "STOP_DAMPING", "end_stop_force", "STATE_NAMES",
           "BalanceTask",
           "PARAM_NAMES", "BOX", "default_space", "plant", "task", "accelerations",
           "upright_linearization"]
