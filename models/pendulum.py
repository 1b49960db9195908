"""The paper's inverted pendulum with time-varying mass and length.

.. math::

    \\dot\\theta = \\omega, \\qquad
    \\dot\\omega = \\frac{g}{l} \\sin\\theta + \\frac{\\operatorname{sat}(u)}{m l^2}

with :math:`\\theta = 0` upright, torque saturated at ``u_max`` and
:math:`g = 9.81`.  The state :math:`\\theta` is wrapped to [-pi, pi) after every
discrete step, so the state is what an encoder reports.  The paper simulates at
50 N m and trains at 30 N m; the default parameter space is
l in [6, 8] m, m in [0.5, 2.5] kg and the nominal plant is m = 1 kg, l = 9.81 m.

Examples
--------
>>> from ferl_ctrl.models import pendulum
>>> plant = pendulum.plant(u_max=50.0)
>>> plant.state_names, plant.input_names, plant.param_names
(('theta', 'omega'), ('u',), ('l', 'm'))
>>> plant.linearize([0.0, 0.0], [0.0], {"l": 9.81, "m": 1.0}).A
array([[0., 1.],
       [1., 0.]])
"""

import casadi as ca
import numpy as np

from ferl_ctrl._validate import no_extra_kwargs, positive
from ferl_ctrl.params import ParameterSpace
from ferl_ctrl.plant import Plant

__all__ = [
    "G",
    "NOMINAL",
    "U_MAX_SIM",
    "U_MAX_TRAIN",
    "DT",
    "default_space",
    "plant",
    "wrap",
]

G = 9.81
"""Gravitational acceleration used by the paper (m/s^2)."""
NOMINAL = {"l": 9.81, "m": 1.0}
"""The nominal plant (the paper's Matlab pendulum: g/l = 1)."""
U_MAX_SIM = 50.0
"""Torque limit of the paper's simulations (N m)."""
U_MAX_TRAIN = 30.0
"""Torque limit of the paper's training runs (N m)."""
DT = 0.05
"""Agent sample time of the paper (s); 400 steps make a 20 s episode."""


def default_space():
    """The paper's test box, l in [6, 8] m and m in [0.5, 2.5] kg.

    Examples
    --------
    >>> default_space()
    ParameterSpace(l=(6, 8), m=(0.5, 2.5))
    """
    return ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


def wrap(theta):
    """Wrap angles to [-pi, pi).

    Examples
    --------
    >>> float(wrap(3 * np.pi / 2))
    -1.5707963267948966
    """
    return np.mod(np.asarray(theta, dtype=float) + np.pi, 2 * np.pi) - np.pi


def plant(u_max=U_MAX_SIM, dt=DT, substeps=2, g=G, **kwargs):
    """Build the pendulum :class:`ferl_ctrl.Plant`.

    Parameters
    ----------
    u_max : float, optional
        Torque saturation (N m); 50 (simulation) by default, 30 for training.
    dt : float, optional
        Sample time of the discrete step (s).
    substeps : int, optional
        RK4 substeps per sample.
    g : float, optional
        Gravitational acceleration (m/s^2).

    Returns
    -------
    ferl_ctrl.Plant
        States ``theta, omega``; input ``u``; parameters ``l, m``.

    Examples
    --------
    >>> p = plant(u_max=30.0)
    >>> p.step([np.pi, 0.0], [0.0], {"l": 7.0, "m": 1.0}).round(6)
    array([-3.141593,  0.      ])
    """
    no_extra_kwargs(kwargs, "pendulum.plant")
    u_max = positive(u_max, "u_max")
    g = positive(g, "g")
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    p = ca.SX.sym("p", 2)
    theta, omega = x[0], x[1]
    l, m = p[0], p[1]
    torque = ca.fmin(ca.fmax(u[0], -u_max), u_max)
    xdot = ca.vertcat(omega, g / l * ca.sin(theta) + torque / (m * l**2))
    pl = Plant(
        "pendulum", x, u, p, xdot,
        state_names=("theta", "omega"), input_names=("u",), param_names=("l", "m"),
        default_params=NOMINAL, default_space=default_space(), dt=dt, substeps=substeps,
        wrap_states=("theta",), input_bounds=(-u_max, u_max),
        description=f"inverted pendulum, theta = 0 upright, |u| <= {u_max:g} N m",
    )
    pl.g = g
    return pl
