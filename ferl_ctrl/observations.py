"""Observation functions of policies, by name (plant state -> policy input).

A policy records only the *name* of its observation, so a saved policy is
data; the functions live in the registry :data:`~ferl_ctrl.OBSERVATIONS`.  The built-in
ones accept NumPy arrays and torch tensors (for exact autograd Jacobians).
"""

import re

import numpy as np
import torch

from .angles import wrap_angle
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["OBSERVATIONS", "register_observation", "observe", "discretize"]


def _identity(x):
    return x


def _pendulum_cos_sin(x):
    if isinstance(x, torch.Tensor):
        return torch.stack([torch.cos(x[:, 0]), torch.sin(x[:, 0]), x[:, 1]], dim=1)
    return np.stack([np.cos(x[:, 0]), np.sin(x[:, 0]), x[:, 1]], axis=1)


def _pendulum_wrap(x):
    if isinstance(x, torch.Tensor):
        return torch.stack([wrap_angle(x[:, 0]), x[:, 1]], dim=1)
    return np.stack([wrap_angle(x[:, 0]), x[:, 1]], axis=1)


OBSERVATIONS = {
    "identity": _identity,
    "pendulum_cos_sin": _pendulum_cos_sin,
    "pendulum_wrap": _pendulum_wrap,
}
"""Observation functions by name: ``fn(x (N, n_x)) -> obs (N, obs_dim)``."""

_OBS_SHAPES = {"identity": (None, None), "pendulum_cos_sin": (2, 3), "pendulum_wrap": (2, 2)}


def register_observation(name, fn, n_x=None, obs_dim=None, overwrite=False):
    """Register an observation function under ``name``.

    Parameters
    ----------
    name : str
        Name recorded by policies (and in saved banks).
    fn : callable
        ``fn(x) -> obs`` on (N, n_x) arrays; may also accept torch tensors,
        which enables exact autograd Jacobians.
    n_x, obs_dim : int, optional
        Expected state width and produced width (checked when given).
    overwrite : bool, optional
        Allow replacing an existing entry.

    Examples
    --------
    >>> import numpy as np
    >>> register_observation("first_state", lambda x: x[:, :1], obs_dim=1, overwrite=True)
    >>> observe("first_state", np.array([[1.0, 2.0]]))
    array([[1.]])
    """
    if not isinstance(name, str) or not name:
        raise FerlArgument(f"observation name must be a non-empty str, got {name!r}")
    if not callable(fn):
        raise FerlArgument(f"observation function must be callable, got {type(fn).__name__}")
    if name in OBSERVATIONS and not overwrite:
        raise FerlValueError(f"observation {name!r} is already registered (overwrite=True)")
    OBSERVATIONS[name] = fn
    _OBS_SHAPES[name] = (n_x, obs_dim)


_COS_SIN = re.compile(r"^cos_sin\[(\d+(?:,\d+)*)\]$")
"""``cos_sin[i,j,...]``: the states with the angle states i, j, ... as (cos, sin)."""


def cos_sin_name(indices):
    """The observation name of the states with angle states ``indices`` as (cos, sin).

    ``"identity"`` when there are none.  The name carries the indices, so a
    saved policy naming it loads in a fresh process (it is registered on first
    use).

    Parameters
    ----------
    indices : sequence of int
        Indices of the wrapped (angle) states.

    Returns
    -------
    str

    Examples
    --------
    >>> name = cos_sin_name([0])
    >>> name, observe(name, np.array([[0.0, 2.0]]))
    ('cos_sin[0]', array([[1., 0., 2.]]))
    """
    idx = sorted({int(i) for i in indices})
    if any(i < 0 for i in idx):
        raise FerlValueError(f"angle state indices must be >= 0, got {list(indices)!r}")
    return "identity" if not idx else "cos_sin[" + ",".join(map(str, idx)) + "]"


def _cos_sin(idx):
    def fn(x):
        lib = torch if isinstance(x, torch.Tensor) else np
        if x.shape[1] <= max(idx):
            raise FerlDimension(f"observation cos_sin{list(idx)} needs states with more than "
                                f"{max(idx)} columns, got shape {tuple(x.shape)}")
        cols = []
        for j in range(x.shape[1]):
            cols += [lib.cos(x[:, j]), lib.sin(x[:, j])] if j in idx else [x[:, j]]
        return lib.stack(cols, **({"dim": 1} if lib is torch else {"axis": 1}))
    return fn


def _known():
    return sorted(OBSERVATIONS) + ["cos_sin[i,j,...]"]


def _check_observation(name):
    if not isinstance(name, str):
        raise FerlArgument(
            f"observation must be a str naming a registered observation, one of "
            f"{_known()} (see register_observation), got {type(name).__name__} {name!r}"
        )
    if name not in OBSERVATIONS and _COS_SIN.match(name):
        idx = tuple(int(i) for i in _COS_SIN.match(name).group(1).split(","))
        OBSERVATIONS[name] = _cos_sin(idx)
    if name not in OBSERVATIONS:
        raise FerlValueError(
            f"unknown observation {name!r}: known observations are {_known()} "
            f"(register new ones with register_observation)"
        )
    return name


def observe(name, x):
    """Apply the registered observation ``name`` to states ``x`` (N, n_x).

    Parameters
    ----------
    name : str
        A registered observation (e.g. ``"pendulum_cos_sin"``).
    x : ndarray (N, n_x)
        Plant states.

    Returns
    -------
    ndarray (N, width)

    Examples
    --------
    >>> import numpy as np
    >>> observe("pendulum_wrap", np.array([[3 * np.pi / 2, 1.0]])).round(4)
    array([[-1.5708,  1.    ]])
    >>> observe("pendulum_cos_sin", np.array([[0.0, 2.0]]))
    array([[1., 0., 2.]])
    """
    fn = OBSERVATIONS[_check_observation(name)]
    n_x, width = _OBS_SHAPES.get(name, (None, None))
    if n_x is not None and x.shape[1] != n_x:
        raise FerlDimension(
            f"observation {name!r} takes states with {n_x} columns, got shape {x.shape}"
        )
    obs = fn(x)
    if width is not None and obs.shape[1] != width:
        raise FerlDimension(f"observation {name!r} returned shape {obs.shape}, not (N, {width})")
    return obs


def discretize(obs, bins):
    """Cell indices of observations in a grid of bin edges.

    Parameters
    ----------
    obs : ndarray, shape (N, D)
    bins : sequence of D increasing arrays
        ``bins[d]`` holds the ``n_d + 1`` edges of the ``n_d`` cells of axis d
        (outer edges included, as in ``np.histogramdd``); values outside
        fall into the outermost cell.

    Returns
    -------
    ndarray of int, shape (N, D)

    Examples
    --------
    >>> discretize(np.array([[-5.0], [0.2], [9.0]]), [np.array([-1.0, 0.0, 1.0])])
    array([[0],
           [1],
           [1]])
    """
    idx = np.empty(obs.shape, dtype=np.intp)
    for d, edges in enumerate(bins):
        idx[:, d] = np.clip(np.searchsorted(edges, obs[:, d], side="right") - 1,
                            0, len(edges) - 2)
    return idx
