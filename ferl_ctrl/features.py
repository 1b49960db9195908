"""Coordinates of the parameter space that clustering and memberships use.

The paper clusters the raw parameters (l, m) on min-max normalised axes.  The
difficulty of a swing-up is not uniform in those axes, though: it is set by
the natural frequency :math:`\\omega_0 = \\sqrt{g/l}` and by the torque ratio
:math:`\\rho = u_{\\max}/(m g l)` (below 1 the pendulum cannot be lifted
straight up and must be pumped), and failures of local policies lie along
curves of constant :math:`m l`.  A :class:`FeatureMap` is an invertible map
:math:`z = f(\\psi)` of the parameters; a :class:`~ferl_ctrl.FuzzyPartition`
built with ``features=`` clusters and measures memberships in :math:`z`
(min-max normalised over the image of the box) while its centres, the plants
the policies are trained on, stay in physical units.

Feature maps are data, not code: a partition saves the map's registered name
and keywords (``to_dict``), and loading looks the name up in
:data:`FEATURES`, so a file can name only maps this package defines.

.. math::

    f_{\\rm pendulum}(l, m) = \\Big(\\sqrt{g/l},\\; \\frac{u_{\\max}}{m g l}\\Big),
    \\qquad f^{-1}(\\omega_0, \\rho) = \\Big(\\frac{g}{\\omega_0^2},\\;
    \\frac{u_{\\max}\\,\\omega_0^2}{\\rho\\, g^2}\\Big)

Examples
--------
>>> import numpy as np
>>> f = get_feature_map("pendulum_dimensionless", u_max=50.0)
>>> z = f.forward(np.array([[7.0, 1.5]]))
>>> np.round(z, 4)
array([[1.1838, 0.4854]])
>>> np.allclose(f.inverse(z), [[7.0, 1.5]])
True
"""

import numpy as np

from .checks import _show, positive
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["FeatureMap", "FEATURES", "get_feature_map", "check_features",
           "pendulum_dimensionless"]

G = 9.81


class FeatureMap:
    """An invertible map of named parameters to clustering coordinates.

    Parameters
    ----------
    name : str
        Registered name (see :data:`FEATURES`).
    param_names : tuple of str
        The parameters it takes, in column order.
    feature_names : tuple of str
        The coordinates it returns.
    forward, inverse : callable
        ``(N, d) -> (N, d)`` arrays.
    kwargs : dict
        Keywords that rebuild it with ``get_feature_map(name, **kwargs)``.

    Examples
    --------
    >>> import numpy as np
    >>> fmap = pendulum_dimensionless(u_max=50.0)
    >>> z = fmap.forward(np.array([[7.0, 1.0]]))
    >>> fmap.feature_names, z.round(4), fmap.inverse(z)
    (('omega0', 'torque_ratio'), array([[1.1838, 0.7281]]), array([[7., 1.]]))
    >>> get_feature_map(**fmap.to_dict()["kwargs"], name=fmap.name).kwargs
    {'u_max': 50.0, 'g': 9.81}
    """

    def __init__(self, name, param_names, feature_names, forward, inverse, kwargs):
        self.name = name
        self.param_names = tuple(param_names)
        self.feature_names = tuple(feature_names)
        self._forward, self._inverse = forward, inverse
        self.kwargs = dict(kwargs)

    def _check(self, arr, what):
        a = np.asarray(arr, dtype=float)
        if a.ndim != 2 or a.shape[1] != len(self.param_names):
            raise FerlDimension(
                f"{what} must have shape (N, {len(self.param_names)}) with columns "
                f"{list(self.param_names if what == 'psi' else self.feature_names)}, got "
                f"{np.shape(arr)}"
            )
        return a

    def forward(self, psi):
        """Features ``z`` (N, d) of parameters ``psi`` (N, d)."""
        psi = self._check(psi, "psi")
        if np.any(psi <= 0) or not np.all(np.isfinite(psi)):
            raise FerlValueError(
                f"{self.name} needs finite positive {list(self.param_names)}, got {_show(psi)}"
            )
        return self._forward(psi)

    def inverse(self, z):
        """Parameters (N, d) of features ``z`` (N, d)."""
        z = self._check(z, "z")
        if np.any(z <= 0) or not np.all(np.isfinite(z)):
            raise FerlValueError(
                f"{self.name} features {list(self.feature_names)} must be finite and > 0, "
                f"got {_show(z)}"
            )
        return self._inverse(z)

    def to_dict(self):
        """JSON-ready ``{"name", "kwargs"}`` (rebuilt by :func:`get_feature_map`)."""
        return {"name": self.name, "kwargs": dict(self.kwargs)}

    def __repr__(self):
        kw = ", ".join(f"{k}={v!r}" for k, v in self.kwargs.items())
        return f"FeatureMap({self.name!r}{', ' if kw else ''}{kw})"

    def __eq__(self, other):
        return isinstance(other, FeatureMap) and self.to_dict() == other.to_dict()

    __hash__ = None


def pendulum_dimensionless(u_max=50.0, g=G):
    """The pendulum's pair :math:`(\\sqrt{g/l},\\, u_{\\max}/(m g l))` over ``("l", "m")``.

    Parameters
    ----------
    u_max : float, optional
        Torque limit of the plants clustered (N m).
    g : float, optional
        Gravitational acceleration.

    Returns
    -------
    FeatureMap

    Examples
    --------
    A 7 m, 1 kg pendulum: natural frequency :math:`\\sqrt{9.81/7}` rad/s and a
    torque limit of 0.73 times its largest gravity torque.

    >>> import numpy as np
    >>> pendulum_dimensionless(u_max=50.0).forward(np.array([[7.0, 1.0]])).round(4)
    array([[1.1838, 0.7281]])
    """
    u_max, g = positive(u_max, "u_max"), positive(g, "g")

    def fwd(p):
        l, m = p[:, 0], p[:, 1]
        return np.stack([np.sqrt(g / l), u_max / (m * g * l)], axis=1)

    def inv(z):
        w2, rho = z[:, 0] ** 2, z[:, 1]
        l = g / w2
        return np.stack([l, u_max / (rho * g * l)], axis=1)

    return FeatureMap("pendulum_dimensionless", ("l", "m"), ("omega0", "torque_ratio"),
                      fwd, inv, {"u_max": u_max, "g": g})


def _identity(param_names):
    names = tuple(param_names)
    return FeatureMap("identity", names, names, lambda p: p.copy(), lambda z: z.copy(),
                      {"param_names": list(names)})


FEATURES = {"pendulum_dimensionless": pendulum_dimensionless, "identity": _identity}
"""Registered feature maps, by name (what a saved partition may refer to)."""


def check_features(value, name="features"):
    """``value`` if it is None or a registered feature-map name, else a typed error.

    What configurations call at construction, so that a bad name is refused before training.

    Examples
    --------
    >>> check_features("pendulum_dimensionless")
    'pendulum_dimensionless'
    """
    if value is not None and (not isinstance(value, str) or value not in FEATURES):
        raise FerlValueError(f"{name} must be None or one of {sorted(FEATURES)}, got "
                             f"{value!r}")
    return value


def get_feature_map(name, **kwargs):
    """The registered feature map ``name`` built with ``kwargs``.

    Parameters
    ----------
    name : str or FeatureMap
        A key of :data:`FEATURES` (a FeatureMap passes through).
    **kwargs
        Its keywords (e.g. ``u_max=50.0``).

    Returns
    -------
    FeatureMap

    Examples
    --------
    >>> import numpy as np
    >>> get_feature_map("identity", param_names=["l", "m"]).forward(np.array([[7.0, 1.0]]))
    array([[7., 1.]])
    >>> get_feature_map("pendulum_dimensionless", u_max=30.0).kwargs["u_max"]
    30.0
    """
    if isinstance(name, FeatureMap):
        return name
    if not isinstance(name, str) or name not in FEATURES:
        raise FerlValueError(f"unknown feature map {name!r}; known: {sorted(FEATURES)}")
    try:
        return FEATURES[name](**kwargs)
    except TypeError as err:
        raise FerlArgument(f"feature map {name!r} got bad keywords {sorted(kwargs)}: {err}") \
            from err


def feature_bounds(fmap, space, num=65):
    """Box ``(low, high)`` of the features over ``space`` (a dense grid, incl. corners)."""
    if tuple(space.names) != fmap.param_names:
        raise FerlDimension(
            f"feature map {fmap.name!r} takes {list(fmap.param_names)}, the space has "
            f"{list(space.names)}"
        )
    z = fmap.forward(space.grid(num))
    return z.min(0), z.max(0)
