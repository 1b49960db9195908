"""Named plant-parameter spaces: bounds, grids, samples, normalisation.

A :class:`ParameterSpace` fixes the names and the order of a plant's uncertain
parameters (e.g. ``l`` and ``m`` of the pendulum).  Arrays of parameters always
have shape ``(N, d)`` with columns in ``ParameterSpace.names`` order; dicts
``name -> value or array`` are accepted wherever an array is.
"""

import numpy as np

from .checks import _show, positive, positive_int, real_check
from .checks import rng as _rng
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["ParameterSpace", "as_param_array"]


def as_param_array(psi, names, where="parameters"):
    """Convert ``psi`` (dict or array) to an (N, d) array in ``names`` order.

    Parameters
    ----------
    psi : dict or array_like
        ``{name: value or (N,) array}`` or an array of shape (d,) or (N, d).
    names : sequence of str
        Column order.
    where : str, optional
        What is being converted, for error messages.

    Returns
    -------
    arr : ndarray, shape (N, d)
    single : bool
        True if ``psi`` described one point (dict of scalars or a 1-D array).

    Examples
    --------
    >>> arr, single = as_param_array({"m": 1.0, "l": 7.0}, ("l", "m"))
    >>> arr, single
    (array([[7., 1.]]), True)
    """
    names = tuple(names)
    d = len(names)
    if d == 0:
        shape = None if isinstance(psi, dict) else np.shape(psi)
        if shape is None:
            got = "a dict with no names"
        elif len(shape) == 1:
            got = (f"a 1-D array of {shape[0]} values; pass {where.split()[-1]}.reshape(-1, 1) "
                   f"for one parameter")
        else:
            got = f"a {len(shape)}-D array of shape {shape}"
        raise FerlDimension(
            f"{where} must be 2-D (N, d): one row per point, one column per parameter "
            f"(or give names/space); got {got}"
        )
    if isinstance(psi, dict):
        unknown = sorted(set(psi) - set(names))
        missing = [n for n in names if n not in psi]
        if unknown or missing:
            raise FerlDimension(
                f"{where}: names must be exactly {list(names)}; "
                f"unknown {unknown}, missing {missing}"
            )
        cols = []
        for n in names:
            real_check(psi[n], f"{where}[{n!r}]")
            try:
                cols.append(np.asarray(psi[n], dtype=float))
            except (TypeError, ValueError) as err:
                raise FerlArgument(
                    f"{where}[{n!r}] must be a number or an array of numbers, got "
                    f"{_show(psi[n])}"
                ) from err
        single = all(c.ndim == 0 for c in cols)
        try:
            cols = np.broadcast_arrays(*[np.atleast_1d(c) for c in cols])
        except ValueError as err:
            raise FerlDimension(
                f"{where}: values must be scalars or arrays of one length, got shapes "
                f"{[np.shape(psi[n]) for n in names]}"
            ) from err
        if any(c.ndim != 1 for c in cols):
            raise FerlDimension(f"{where}: each value must be a scalar or a 1-D array")
        arr = np.stack(cols, axis=1)
    else:
        real_check(psi, where)
        try:
            arr = np.array(psi, dtype=float)
        except (TypeError, ValueError) as err:
            raise FerlArgument(
                f"{where} must be a dict {list(names)} -> values or an array, got {_show(psi)}"
            ) from err
        single = arr.ndim <= 1
        if arr.ndim == 0 and d == 1:
            arr = arr.reshape(1, 1)
        elif arr.ndim == 1 and arr.shape[0] == d:
            arr = arr.reshape(1, d)
        if arr.ndim != 2 or arr.shape[1] != d:
            raise FerlDimension(
                f"{where} must have shape ({d},) or (N, {d}) with columns {list(names)}, "
                f"got shape {arr.shape}"
            )
    if not np.all(np.isfinite(arr)):
        raise FerlValueError(f"{where} must be finite (no NaN or inf), got {_show(arr)}")
    return arr, single


class ParameterSpace:
    """A box of named plant parameters.

    Parameters
    ----------
    **bounds : (float, float)
        ``name=(low, high)`` for each parameter, in the order the columns of
        every parameter array will have.

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    >>> space.names
    ('l', 'm')
    >>> space.grid(40).shape
    (1600, 2)
    >>> space.normalize({"l": 7.0, "m": 0.5})
    array([0.5, 0. ])
    """

    def __init__(self, **bounds):
        if not bounds:
            raise FerlArgument("ParameterSpace needs at least one name=(low, high) bound")
        names, lows, highs = [], [], []
        for name, b in bounds.items():
            if isinstance(b, (str, bytes)) or (hasattr(b, "__len__") and any(
                    isinstance(v, (bool, np.bool_, complex, np.complexfloating, str, bytes))
                    for v in b)):
                raise FerlArgument(
                    f"bound of {name!r} must be a pair (low, high) of real numbers, got {b!r}"
                )
            try:
                lo, hi = (float(v) for v in b)
            except (TypeError, ValueError) as err:
                raise FerlArgument(
                    f"bound of {name!r} must be a pair (low, high) of numbers, got {b!r}"
                ) from err
            if not (np.isfinite(lo) and np.isfinite(hi)) or lo >= hi:
                raise FerlValueError(
                    f"bound of {name!r} must be finite with low < high, got ({lo}, {hi})"
                )
            names.append(name)
            lows.append(lo)
            highs.append(hi)
        self._names = tuple(names)
        self._low = np.array(lows)
        self._high = np.array(highs)

    # -- basic properties -------------------------------------------------
    @property
    def names(self):
        """Parameter names, in column order."""
        return self._names

    @property
    def bounds(self):
        """Dict ``name -> (low, high)``."""
        return {n: (float(a), float(b)) for n, a, b in zip(self._names, self._low, self._high)}

    @property
    def low(self):
        """Lower bounds, shape (d,)."""
        return self._low.copy()

    @property
    def high(self):
        """Upper bounds, shape (d,)."""
        return self._high.copy()

    @property
    def dim(self):
        """Number of parameters d."""
        return len(self._names)

    def __repr__(self):
        inner = ", ".join(f"{n}=({a:g}, {b:g})" for n, (a, b) in self.bounds.items())
        return f"ParameterSpace({inner})"

    def __eq__(self, other):
        return (
            isinstance(other, ParameterSpace)
            and self._names == other._names
            and np.array_equal(self._low, other._low)
            and np.array_equal(self._high, other._high)
        )

    def __hash__(self):
        return hash((self._names, tuple(self._low), tuple(self._high)))

    # -- conversions --------------------------------------------------------
    def as_array(self, psi):
        """Return ``psi`` (dict or array) as an (N, d) array in :attr:`names` order."""
        return as_param_array(psi, self._names)[0]

    def as_dict(self, psi):
        """Return ``psi`` as ``{name: (N,) array}`` (or scalars for one point)."""
        arr, single = as_param_array(psi, self._names)
        if single:
            return {n: float(arr[0, i]) for i, n in enumerate(self._names)}
        return {n: arr[:, i].copy() for i, n in enumerate(self._names)}

    def _out(self, arr, single, as_dict):
        if as_dict:
            return self.as_dict(arr[0] if single else arr)
        return arr[0] if single else arr

    def normalize(self, psi):
        """Map parameters to [0, 1] per axis (same shape as given, as an array)."""
        arr, single = as_param_array(psi, self._names)
        out = self._unit(arr)
        return out[0] if single else out

    def denormalize(self, z, as_dict=False):
        """Map normalised coordinates back to physical units."""
        arr, single = as_param_array(z, self._names, where="normalised parameters")
        return self._out(self._low + arr * (self._high - self._low), single, as_dict)

    def _unit(self, arr):
        """:meth:`normalize` of checked (N, d) arrays: the one min-max normalisation."""
        return (arr - self._low) / (self._high - self._low)

    def contains(self, psi, atol=0.0):
        """Boolean mask (or bool) telling which points lie in the box."""
        arr, single = as_param_array(psi, self._names)
        atol = positive(atol, "atol", strict=False)
        inside = np.all((arr >= self._low - atol) & (arr <= self._high + atol), axis=1)
        return bool(inside[0]) if single else inside

    # -- sampling -------------------------------------------------------------
    def grid(self, num):
        """A full-factorial grid including both bounds.

        Parameters
        ----------
        num : int or dict
            Points per axis, or ``{name: points}``.

        Returns
        -------
        ndarray, shape (prod(num), d)
            The first name varies slowest.
        """
        if isinstance(num, dict):
            bad = sorted(set(num) - set(self._names))
            if bad or len(num) != self.dim:
                raise FerlDimension(
                    f"grid(num) dict must give a count for each of {list(self._names)}, "
                    f"got {sorted(num)}"
                )
            counts = [positive_int(num[n], f"grid count of {n!r}", 1) for n in self._names]
        else:
            counts = [positive_int(num, "grid num", 1)] * self.dim
        axes = [
            np.linspace(lo, hi, c) if c > 1 else np.array([(lo + hi) / 2])
            for lo, hi, c in zip(self._low, self._high, counts)
        ]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in mesh], axis=1)

    def sample(self, n, seed=None):
        """``n`` points drawn uniformly from the box, shape (n, d).

        ``seed`` is None, an int >= 0, a numpy Generator or a SeedSequence.
        """
        n = positive_int(n, "n", 1)
        rng = _rng(seed)
        return self._low + rng.random((n, self.dim)) * (self._high - self._low)

    def center(self):
        """The centre of the box, shape (d,)."""
        return (self._low + self._high) / 2
