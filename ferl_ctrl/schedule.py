"""Time-varying plant parameters: schedules for :func:`~ferl_ctrl.rollout`.

A schedule is ``None`` (the parameters stay), a dict ``{name: [(t0, value), ...]}``
(piecewise constant, zero-order hold) or a callable ``f(t, base) -> (N, d)``;
:func:`compile_schedule` checks a dict once and makes it a callable,
:func:`evaluate_schedule` gives the parameters in force at a time.
"""

import numpy as np

from .checks import _show, finite_array, real_check
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["evaluate_schedule", "compile_schedule"]


def evaluate_schedule(schedule, t, base):
    """Parameters in force at time ``t`` under ``schedule``.

    Parameters
    ----------
    schedule : None, dict or callable
        ``None``: ``base``.  Dict ``{name: [(t0, value), ...]}``: piecewise
        constant; from ``t0`` on (inclusive) the parameter takes ``value``
        (scalar or (N,)).  Callable ``f(t, base) -> (N, d) array``.
    t : float
    base : ndarray, shape (N, d)
        Parameters at t = 0 (columns ``names`` order is the caller's).

    Returns
    -------
    ndarray, shape (N, d)
    """
    if schedule is None:
        return base
    if callable(schedule):
        out = schedule(t, base)
        real_check(out, f"schedule(t={t})")
        try:
            out = np.asarray(out, dtype=float)
        except (TypeError, ValueError) as err:
            raise FerlArgument(f"schedule(t={t}) must return an array of parameters of shape "
                               f"{base.shape}, got {_show(out)}") from err
        if out.ndim == 1 and out.shape == base.shape[1:]:
            out = np.broadcast_to(out, base.shape).copy()
        if out.shape != base.shape or not np.all(np.isfinite(out)):
            raise FerlDimension(
                f"schedule(t={t}) must return finite parameters of shape {base.shape}, "
                f"got {_show(out)} of shape {np.shape(out)}"
            )
        if np.any(out <= 0):
            raise FerlValueError(f"schedule(t={t}) must return parameters > 0 (as a plant's "
                                 f"parameters), got {_show(out[np.any(out <= 0, axis=1)][:1])}")
        return out
    raise FerlArgument(f"schedule must be None or a callable f(t, base) here (a dict "
                       f"schedule is compiled by rollout), got {type(schedule).__name__}")


def compile_schedule(schedule, names, base):
    """A schedule as :func:`evaluate_schedule` takes it: a dict made a callable.

    Parameters
    ----------
    schedule : None, dict or callable
        As in :func:`evaluate_schedule`; a dict ``{name: [(t0, value), ...]}`` is
        checked here (names among ``names``, finite times, values > 0, scalar or
        one per plant) and made piecewise constant; callables are checked when
        evaluated.
    names : sequence of str
        Parameter names, the columns of ``base``.
    base : ndarray, shape (N, d)
        Parameters at t = 0.

    Returns
    -------
    None or callable ``f(t, base) -> (N, d)``

    Examples
    --------
    >>> import numpy as np
    >>> f = compile_schedule({"m": [(1.0, 2.0)]}, ["l", "m"], np.array([[7.0, 1.0]]))
    >>> evaluate_schedule(f, 0.5, np.array([[7.0, 1.0]])), f(1.0, np.array([[7.0, 1.0]]))
    (array([[7., 1.]]), array([[7., 2.]]))
    """
    if schedule is None or callable(schedule):
        return schedule
    if not isinstance(schedule, dict):
        raise FerlArgument(
            f"schedule must be None, a dict {{name: [(t, value), ...]}} or a callable "
            f"f(t, psi0), got {type(schedule).__name__}"
        )
    unknown = sorted(set(schedule) - set(names))
    if unknown:
        raise FerlDimension(f"schedule names {unknown} are not parameters {list(names)}")
    events = []
    for name, steps in schedule.items():
        j = names.index(name)
        if isinstance(steps, (str, bytes)) or not hasattr(steps, "__iter__"):
            raise FerlArgument(f"schedule[{name!r}] must be a list of (time, value) pairs, "
                               f"got {steps!r}")
        for item in steps:
            try:
                t0, value = item
            except (TypeError, ValueError) as err:
                raise FerlArgument(
                    f"schedule[{name!r}] entries must be (time, value) pairs, got {item!r}"
                ) from err
            if isinstance(t0, (bool, np.bool_)) or isinstance(t0, (str, bytes)):
                raise FerlArgument(f"schedule[{name!r}] event time must be a real number, got "
                                   f"{t0!r}")
            try:
                t0 = float(finite_array(t0, f"schedule[{name!r}] event time").reshape(()))
            except FerlValueError as err:
                raise FerlValueError(
                    f"schedule[{name!r}] event time must be finite (an event at {t0!r} would "
                    f"never fire), got {t0!r}"
                ) from err
            except ValueError as err:
                raise FerlDimension(f"schedule[{name!r}] event time must be a scalar, got "
                                    f"{_show(t0)}") from err
            value = finite_array(value, f"schedule[{name!r}] value")
            if np.any(value <= 0):
                raise FerlValueError(
                    f"schedule[{name!r}] values must be finite and > 0, got {_show(value)}"
                )
            if value.ndim > 1 or value.size not in (1, base.shape[0]):
                raise FerlDimension(
                    f"schedule[{name!r}] value must be a scalar or one per plant "
                    f"({base.shape[0]},), got {_show(value)} of shape {value.shape}"
                )
            events.append((t0, j, np.broadcast_to(value.reshape(-1), base.shape[:1]).copy()))
    events.sort(key=lambda e: e[0])

    def f(t, psi0):
        out = psi0.copy()
        for t0, j, value in events:
            if t >= t0 - 1e-9:
                out[:, j] = value
        return out

    return f
