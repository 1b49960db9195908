"""Input checks shared by every module, and by code built on ferl_ctrl.

Each helper raises a typed error from :mod:`ferl_ctrl.exceptions` whose message
shows the bad value and what is accepted.  They are public so that your own blocks,
configs and scripts (the paper's reproduction in :mod:`ferl_ctrl.experiments` among
them) refuse bad input with the same errors as the toolbox.

Examples
--------
>>> from ferl_ctrl import checks
>>> checks.positive_int(3, "clusters")
3
>>> checks.choice("ddpg", "algo", ("ddpg", "qlearning"))
'ddpg'
"""

import numbers

import numpy as np

from .exceptions import FerlArgument, FerlDimension, FerlValueError


def _show(value, limit=60):
    if isinstance(value, str):
        text = repr(value)
    else:
        try:
            text = np.array2string(np.asarray(value), threshold=6)
        except (TypeError, ValueError):       # ragged or unconvertible: show it as Python does
            text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."



def _box_text(bounds, digits=3):
    """``{"l": (6, 8), "m": (0.5, 2.5)}`` as ``"l in [6, 8], m in [0.5, 2.5]"`` (for reprs)."""
    return ", ".join(f"{n} in [{float(lo):.{digits}g}, {float(hi):.{digits}g}]"
                     for n, (lo, hi) in bounds.items())

def real_check(value, name):
    """Raise :class:`~ferl_ctrl.FerlArgument` if ``value`` is complex, boolean or text.

    That is, if it is not a real number.

    Cheap for arrays (a dtype check); lists are converted once to find out.
    Strings are refused even when they spell a number (``"0.05"``): a str is
    not a number.
    """
    kind = getattr(value, "dtype", None)
    if kind is None:
        if isinstance(value, (str, bytes)):
            kind = np.dtype(str)
        elif isinstance(value, (bool, np.bool_)):
            kind = np.dtype(bool)
        elif isinstance(value, (complex, np.complexfloating)):
            kind = np.dtype(complex)
        elif isinstance(value, (list, tuple)):
            try:
                kind = np.asarray(value).dtype
            except (TypeError, ValueError):
                return
        else:
            return
    try:
        kind = np.dtype(kind)
    except TypeError:                 # e.g. a torch dtype: ask NumPy what it converts to
        try:
            kind = np.asarray(value).dtype
        except Exception:             # noqa: BLE001 - conversion errors are reported later
            return
    if kind.kind == "c":
        raise FerlArgument(
            f"{name} must be real; got complex values {_show(value)} (pass the real part "
            f"explicitly, e.g. np.real(x), if the imaginary part is zero)"
        )
    if kind.kind == "b":
        raise FerlArgument(f"{name} must be numbers, not booleans; got {_show(value)}")
    if kind.kind in "US":
        what = "a real number, not a str" if isinstance(value, (str, bytes)) else \
            "numbers, not strings"
        raise FerlArgument(f"{name} must be {what}; got {_show(value)}")


def finite_array(value, name, dtype=float):
    """Return ``value`` as a float array, rejecting NaN/inf, complex, bool and non-numbers."""
    real_check(value, name)
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as err:
        raise FerlArgument(
            f"{name} must be numeric (array-like of numbers), got {_show(value)}"
        ) from err
    if not np.all(np.isfinite(arr)):
        raise FerlValueError(f"{name} must be finite (no NaN or inf), got {_show(arr)}")
    return arr


def batch(value, width, name, allow_nan=False):
    """Return ``value`` as an (N, width) float array.

    A 1-D input of length ``width`` becomes one row; a scalar is accepted when
    ``width == 1``.  The second element of the result tells whether the input
    was a single row (so callers can return the same shape they were given).
    """
    real_check(value, name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise FerlArgument(f"{name} must be numeric, got {_show(value)}") from err
    single = arr.ndim <= 1
    if arr.ndim == 0 and width == 1:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1 and arr.shape[0] == width:
        arr = arr.reshape(1, width)
    elif arr.ndim == 1 and width == 1:
        arr, single = arr.reshape(-1, 1), False
    if arr.ndim != 2 or arr.shape[1] != width:
        raise FerlDimension(
            f"{name} must have shape ({width},) or (N, {width}), got shape {np.shape(value)}"
        )
    if not allow_nan and not np.all(np.isfinite(arr)):
        raise FerlValueError(f"{name} must be finite (no NaN or inf), got {_show(arr)}")
    return arr, single


def positive(value, name, strict=True):
    """Return ``value`` as a float, checking it is finite and (strictly) positive."""
    if isinstance(value, (bool, np.bool_)):
        raise FerlArgument(f"{name} must be a real number, not a boolean; got {value!r}")
    if not isinstance(value, numbers.Real):
        real_check(value, name)
        try:
            value = float(np.asarray(value).item())
        except (TypeError, ValueError) as err:
            raise FerlArgument(f"{name} must be a real number, got {_show(value)}") from err
    value = float(value)
    if not np.isfinite(value) or (value <= 0 if strict else value < 0):
        bound = "> 0" if strict else ">= 0"
        raise FerlValueError(f"{name} must be finite and {bound}, got {value!r}")
    return value


def finite_scalar(value, name):
    """Return ``value`` as a finite real float (any sign); bool/complex/arrays refused."""
    if isinstance(value, (bool, np.bool_)):
        raise FerlArgument(f"{name} must be a real number, not a boolean; got {value!r}")
    real_check(value, name)
    if np.ndim(value) != 0 and np.size(value) != 1:
        raise FerlDimension(f"{name} must be a scalar, got {_show(value)} of shape "
                            f"{np.shape(value)}")
    try:
        value = float(np.asarray(value, dtype=float).reshape(()))
    except (TypeError, ValueError) as err:
        raise FerlArgument(f"{name} must be a real number, got {_show(value)}") from err
    if not np.isfinite(value):
        raise FerlValueError(f"{name} must be finite (no NaN or inf), got {value!r}")
    return value


def positive_int(value, name, minimum=1):
    """Return ``value`` as an int >= ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise FerlArgument(f"{name} must be an integer >= {minimum}, got {_show(value)}")
    if value < minimum:
        raise FerlValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def choice(value, name, accepted):
    """Check that ``value`` is one of ``accepted``."""
    if value not in accepted:
        raise FerlValueError(f"{name} must be one of {sorted(accepted, key=str)!r}, got {value!r}")
    return value


def signal_list(value, what):
    """A list of signal names from a name or an iterable of names.

    Anything else raises :class:`~ferl_ctrl.FerlArgument`.
    """
    if isinstance(value, str):
        return [value]
    if not hasattr(value, "__iter__"):
        raise FerlArgument(f"{what} must be a signal name or a list of them, got {value!r}")
    return list(value)


def system_name(value):
    """``value`` if it is None or a str, else :class:`~ferl_ctrl.FerlArgument`."""
    if value is not None and not isinstance(value, str):
        raise FerlArgument(f"name must be a str or None, got {value!r}")
    return value


def no_extra_kwargs(kwargs, where):
    """Raise :class:`~ferl_ctrl.FerlArgument` (a ``TypeError``) for unknown keywords."""
    if kwargs:
        raise FerlArgument(f"{where}() got unknown keyword(s) {sorted(kwargs)!r}")


def rng(seed, name="seed"):
    """Return ``np.random.default_rng(seed)`` after checking the kind of ``seed``.

    Accepted: None, an int >= 0 (not a bool), a :class:`numpy.random.Generator`
    or a :class:`numpy.random.SeedSequence`; anything else (a str, a float, a
    negative int, ...) raises :class:`~ferl_ctrl.FerlArgument` naming ``name``.
    """
    if isinstance(seed, (np.random.Generator, np.random.SeedSequence)) or seed is None:
        return np.random.default_rng(seed)
    if isinstance(seed, numbers.Integral) and not isinstance(seed, (bool, np.bool_)) \
            and seed >= 0:
        return np.random.default_rng(int(seed))
    raise FerlArgument(
        f"{name} must be None, an int >= 0, a numpy Generator or a SeedSequence, "
        f"got {_show(seed)} ({type(seed).__name__})"
    )
