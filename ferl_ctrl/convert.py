"""Your own plant: python-control systems and rhs callables as :class:`~ferl_ctrl.Plant`.

A user brings a plant family in the form they already have -- a python-control
``nlsys`` (continuous or sampled), a ``ct.StateSpace``, a numpy or CasADi
``rhs(x, u, params)`` or a :class:`~ferl_ctrl.Plant` -- and every entry point
of the toolbox converts it once, at the entry, with :func:`~ferl_ctrl.as_plant`:

* the update function is **traced** with CasADi symbols (the states and inputs
  as NumPy object arrays of ``SX`` scalars, the parameters as ``SX`` symbols),
  so the plant gets exact Jacobians and the generated batched step; NumPy's
  elementwise math (``np.sin``, ``np.clip``, ``np.where``, ``@``, slicing,
  ``np.array([...])``) traces, a Python ``if`` on a signal, ``float()``,
  ``math.*`` or writing into a float array (``np.zeros(n)``) does not, and is
  refused with a :class:`~ferl_ctrl.FerlValueError` that names what to change;
* the trace is checked against the original function at random points (a
  value that silently became NaN or a constant is caught there);
* the parameters are the system's ``params`` (names and defaults); the box
  (``space``) is the user's, and names the uncertain ones (the other
  numeric ``params`` stay fixed at their values).

:func:`~ferl_ctrl.sample_system` (:mod:`ferl_ctrl.sampling`) makes a continuous system a
discrete ``ct.nlsys`` that meets the discrete blocks of the FERL loop.

Hand-written because neither python-control nor CasADi converts one into the
other: this module is that seam.
"""

import contextlib
import copy
import numbers
import traceback
import warnings

import casadi as ca
import control as ct
import numpy as np

from .checks import _show, positive, positive_int, system_name
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .params import ParameterSpace
from .plant import Plant
from .plant_iosys import PlantIOSystem
from .sampling import SUBSTEPS, SampledIOSystem

__all__ = ["as_plant", "from_iosys", "from_rhs", "from_statespace", "ACCEPTED_PLANTS"]

ACCEPTED_PLANTS = ("a ferl_ctrl.Plant, a python-control system (ct.nlsys continuous or "
                   "discrete, ct.StateSpace, plant.to_iosys(), fc.sample_system(...)) or a "
                   "callable rhs(x, u, params) through fc.from_rhs")
"""What :func:`~ferl_ctrl.as_plant` accepts (quoted by every entry point's error)."""

_CHECK_POINTS = 6
_CHECK_TOL = 1e-8


# ------------------------------------------------------------------------------ tracing
@contextlib.contextmanager
def _legacy_numpy():
    """CasADi's legacy NumPy interplay (SX through ufuncs), silently, restored after."""
    opts = ca.GlobalOptions
    old = opts.getNumpyMode() if hasattr(opts, "getNumpyMode") else None
    try:
        if old is not None:
            opts.setNumpyMode(-1)
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            yield
    finally:
        if old is not None:
            opts.setNumpyMode(old)


def _user_line(err):
    """``file:line: code`` of the innermost frame outside numpy/casadi/ferl_ctrl."""
    for frame in reversed(traceback.extract_tb(err.__traceback__)):
        f = frame.filename.replace("\\", "/")
        if not any(s in f for s in ("/numpy/", "/casadi/", "/ferl_ctrl/convert.py")):
            return f"{frame.filename}:{frame.lineno}: {(frame.line or '').strip()}"
    return None


def _hint(err):
    text = str(err)
    if isinstance(err, KeyError):
        return (f"the function reads params[{text}], which the system does not declare; give "
                f"it in the system's params (its default value)")
    if "truth value" in text:
        return ("a Python if/and/or/while or a comparison used as a bool on a signal; write "
                "the branch as np.where(cond, a, b) (or ca.if_else)")
    if "Implicit conversion" in text or "convert symbolic" in text or "numeric" in text:
        return ("a NumPy function that needs numbers (np.asarray(x, float), np.linalg.solve, "
                "np.interp, scipy, ...); use elementwise NumPy math, @, or CasADi "
                "(ca.solve, ca.interpolant)")
    return "an operation CasADi symbols do not support"


def _as_column(value, size, what):
    """SX column of ``size`` from what a traced function returned."""
    if isinstance(value, (ca.SX, ca.MX)):
        col = ca.reshape(value, value.numel(), 1)
    else:
        arr = np.asarray(value, dtype=object).reshape(-1)
        col = ca.vertcat(*[ca.SX(v) for v in arr]) if arr.size else ca.SX(0, 1)
    if col.numel() != size:
        raise FerlDimension(f"{what} returned {col.numel()} values, expected {size}")
    return ca.SX(col)


def _trace(fun, call, n_x, n_u, n_y, what):
    """Symbols (x, u, t) and the SX column ``fun`` gives, or a typed error saying why not.

    ``call(fun, t, x, u)`` applies the user's function to the symbols; the
    states and inputs are offered first as object arrays of SX scalars (NumPy
    semantics: slicing, unpacking, ufuncs), then as SX columns.
    """
    x, u, t = ca.SX.sym("x", n_x), ca.SX.sym("u", n_u), ca.SX.sym("t")
    first = None
    for kind in ("objects", "columns"):
        if kind == "objects":
            xa = np.array([x[i] for i in range(n_x)], dtype=object)
            ua = np.array([u[i] for i in range(n_u)], dtype=object)
        else:
            xa, ua = x, u
        try:
            with _legacy_numpy():
                out = call(fun, t, xa, ua)
                col = _as_column(out, n_y, what)
        except FerlDimension:
            raise
        except Exception as err:      # noqa: BLE001 - any failure of the user's code is reported
            first = first or err
            continue
        if ca.depends_on(col, t):
            raise FerlValueError(
                f"{what} depends on the time t; a plant of the toolbox is time-invariant "
                f"(x' = f(x, u, p)): make the time-varying quantity a parameter (a rollout "
                f"schedule or a varying input of plant.to_iosys)")
        return x, u, col
    where = _user_line(first)
    raise FerlValueError(
        f"{what} cannot be traced with CasADi symbols: {type(first).__name__}: "
        f"{str(first).strip().splitlines()[0][:160]}"
        + (f" at {where}" if where else "") + f". Cause: {_hint(first)}. Accepted: NumPy "
        "elementwise math (np.sin, np.clip, np.where, np.array([...]), @, slicing) or CasADi "
        "(ca.sin, ca.if_else, ca.vertcat); or write the model as CasADi symbols in fc.Plant"
    ) from None


def _check_trace(traced, numeric, n_x, n_u, defaults, what, seed=0):
    """Compare the traced function with the original at random points."""
    rng = np.random.default_rng(seed)
    names = list(defaults)
    p0 = np.array([defaults[n] for n in names], dtype=float)
    checked = 0
    for i in range(_CHECK_POINTS):
        x = rng.standard_normal(n_x) * (0.5 if i % 2 else 1.5)
        u = rng.standard_normal(n_u)
        p = p0 * (1.0 + 0.1 * rng.uniform(-1, 1, p0.shape)) if i else p0
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                want = np.asarray(numeric(x, u, dict(zip(names, p.tolist()))),
                                  dtype=float).reshape(-1)
        except Exception as err:          # noqa: BLE001
            raise FerlValueError(f"{what} fails on numbers at x = {_show(x)}, u = {_show(u)}: "
                                 f"{type(err).__name__}: {str(err)[:160]}") from None
        got = np.array(traced(x, u, p), dtype=float).reshape(-1)
        if not np.all(np.isfinite(want)):
            continue
        checked += 1
        bad = ~np.isclose(got, want, rtol=_CHECK_TOL, atol=_CHECK_TOL)
        if np.any(bad):
            j = int(np.flatnonzero(bad)[0])
            nan = not np.isfinite(got[j])
            cause = ("a symbol became NaN: float(), math.* or assignment into a float array "
                     "(np.zeros(n), np.empty(n)); use np.zeros_like(x), np.array([...]) and "
                     "NumPy's ufuncs") if nan else \
                ("the traced expression differs from the function (a branch taken once at "
                 "trace time, a cached value, or randomness)")
            raise FerlValueError(
                f"{what}: the CasADi trace of component {j} gives {got[j]!r} where the "
                f"function gives {want[j]!r} at x = {_show(x)}, u = {_show(u)}; cause: "
                f"{cause}") from None
    if checked == 0:
        raise FerlValueError(f"{what} is not finite at any of {_CHECK_POINTS} random test "
                             f"points near the default parameters; the trace cannot be checked")


# ------------------------------------------------------------------------------ parameters
def _split_params(sys_params, space, params, what, names=None):
    """(uncertain names, their defaults, fixed constants) from a system's params.

    The uncertain ones are ``space.names``, else ``names``, else every real scalar.
    """
    given = dict(sys_params or {})
    if params is not None:
        if not isinstance(params, dict):
            raise FerlArgument(f"params must be a dict name -> value or None, got {params!r}")
        unknown = sorted(set(params) - set(given)) if given else []
        if unknown:
            raise FerlDimension(f"params {unknown} are not parameters of {what}; accepted: "
                                f"{sorted(given)}")
        given.update(params)
    if space is not None and not isinstance(space, ParameterSpace):
        raise FerlArgument(f"space must be a ParameterSpace (the box of the uncertain "
                           f"parameters) or None, got {_show(space)}")
    scalar = {k: v for k, v in given.items()
              if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))
              or isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind in "fiu"}
    if space is None and names is None:
        names = list(scalar)
    else:
        names = list(space.names if space is not None else names)
        missing = [n for n in names if n not in given]
        if missing:
            raise FerlDimension(f"parameter names {missing} are not parameters of {what}; its "
                                f"params are {sorted(given)}")
        bad = [n for n in names if n not in scalar]
        if bad:
            raise FerlArgument(f"parameter names {bad} must be real scalar params of {what}, "
                               f"got {[given[n] for n in bad]!r}")
    defaults = {n: float(scalar[n]) for n in names}
    fixed = {k: v for k, v in given.items() if k not in defaults}
    for n, v in defaults.items():
        if not np.isfinite(v):
            raise FerlValueError(f"parameter {n!r} of {what} must be finite, got {v!r}")
    return names, defaults, fixed


def _dt_of(sys, dt, where):
    """Sample time of the plant made from ``sys``: its own if discrete, else ``dt``."""
    if sys.isctime():
        if dt is None:
            raise FerlValueError(
                f"{where}: {sys.name!r} is continuous (dt = 0) and no sample time was given; "
                f"pass dt=... (the rate of the discrete loop, e.g. dt=0.05), or sample it "
                f"first with fc.sample_system(sys, dt)")
        return positive(dt, "dt"), False
    if sys.dt is True:
        raise FerlValueError(f"{where}: {sys.name!r} is discrete with an unspecified sample "
                             f"time (dt=True); give the system a numeric dt")
    own = float(sys.dt)
    if dt is not None and not np.isclose(positive(dt, "dt"), own, rtol=1e-9, atol=0.0):
        raise FerlValueError(f"{where}: dt = {dt!r} differs from the discrete system's dt = "
                             f"{own!r}; accepted: dt=None or {own!r}")
    return own, True


def _outputs(out_col, x, names, state_names, what):
    """Extra named outputs of a traced output map (the states' own outputs dropped)."""
    extra = {}
    for i, n in enumerate(names):
        e = out_col[i]
        if n in state_names:
            j = state_names.index(n)
            if not ca.is_equal(ca.simplify(e - x[j]), ca.SX(0), 5):
                raise FerlValueError(f"{what}: output {n!r} has a state's name but is not "
                                     f"that state; rename it")
            continue
        extra[n] = e
    return extra


# ------------------------------------------------------------------------------ converters
def from_iosys(sys, space=None, *, dt=None, substeps=SUBSTEPS, params=None, name=None,
               wrap_states=(), input_bounds=None, description="", param_names=None):
    """A :class:`~ferl_ctrl.Plant` from a python-control nonlinear system.

    The update function ``sys.updfcn(t, x, u, params)`` (and the output
    function, when there is one) is traced with CasADi symbols; see the module
    doc for what traces.  A continuous system (``dt = 0``) is a rhs
    :math:`\\dot x = f(x, u, p)`, stepped by RK4 with ``substeps``; a discrete
    one (``dt > 0``) is its map :math:`x_{k+1} = f(x_k, u_k, p)` at its own
    sample time.

    Parameters
    ----------
    sys : control.NonlinearIOSystem
        The system (``ct.nlsys``; a ``ct.StateSpace`` goes to
        :func:`~ferl_ctrl.convert.from_statespace`, ``plant.to_iosys()`` and
        :func:`~ferl_ctrl.sample_system` systems give back their plant).
    space : ParameterSpace, optional
        The box of the uncertain parameters; its names must be numeric
        ``sys.params`` (the others stay fixed at their values).  Without it
        every real scalar ``param`` is a parameter and the plant has no box.
    dt : float, optional
        Sample time of the plant's discrete step: required for a continuous
        system, the system's own (or None) for a discrete one.
    substeps : int, optional
        RK4 substeps per sample (continuous systems).
    params : dict, optional
        Values overriding ``sys.params`` (the parameters' defaults).
    name : str, optional
        Plant name (``sys.name``).
    wrap_states : sequence of str, optional
        Angle states (wrapped where they are observed).
    input_bounds : (array_like, array_like), optional
        Saturation limits of the inputs (documentation for controllers; the
        saturation itself belongs in ``updfcn``).
    description : str, optional
        One line for reprs.
    param_names : sequence of str, optional
        The uncertain parameters when no ``space`` is given (e.g. an
        ensemble's partition names); every real scalar ``param`` by default.

    Returns
    -------
    Plant
        With ``positive_params=False`` (any finite parameter value).

    Raises
    ------
    FerlArgument
        ``sys`` not a python-control system, a bad ``space`` or ``params``.
    FerlValueError
        An update function that cannot be traced (the message names the
        operation and the line), one that depends on ``t``, a continuous system
        without ``dt``.

    Examples
    --------
    A pendulum written for python-control with NumPy:

    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> def f(t, x, u, p):
    ...     return np.array([x[1], p["g"] / p["l"] * np.sin(x[0]) + u[0] / (p["m"] * p["l"] ** 2)])
    >>> sys = ct.nlsys(f, None, states=["theta", "omega"], inputs=["u"],
    ...                outputs=["theta", "omega"], params={"g": 9.81, "l": 1.0, "m": 1.0},
    ...                name="pend")
    >>> plant = fc.from_iosys(sys, space=fc.ParameterSpace(l=(0.5, 1.5), m=(1, 2)),
    ...                             dt=0.05)
    >>> plant.param_names, plant.constants["g"], plant.linearize([0, 0], [0]).A
    (('l', 'm'), 9.81, array([[0.  , 1.  ],
           [9.81, 0.  ]]))

    Where tracing fails the error says what to change:

    >>> bad = ct.nlsys(lambda t, x, u, p: [x[1], 1.0 if x[0] > 0 else -1.0], None,
    ...                states=2, inputs=1, outputs=2)
    >>> fc.from_iosys(bad, dt=0.1)
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: ... Cause: a Python if/and/or/while ... np.where...
    """
    if isinstance(sys, ct.StateSpace):
        return from_statespace(sys, dt=dt, substeps=substeps, name=name, space=space,
                               wrap_states=wrap_states, input_bounds=input_bounds)
    if not isinstance(sys, ct.NonlinearIOSystem):
        raise FerlArgument(f"sys must be a python-control nonlinear system (ct.nlsys), got "
                           f"{type(sys).__name__}; accepted: {ACCEPTED_PLANTS}")
    if isinstance(sys, (PlantIOSystem, SampledIOSystem)):
        return as_plant(sys, dt=dt, space=space, param_names=param_names)
    what = f"{sys.name}.updfcn"
    if sys.updfcn is None or not callable(sys.updfcn) or \
            isinstance(sys, ct.InterconnectedSystem):
        raise FerlArgument(
            f"{sys.name!r} ({type(sys).__name__}) has no update function of its own to trace "
            f"(an interconnection or a static system); accepted: {ACCEPTED_PLANTS}")
    system_name(name)
    sample, discrete = _dt_of(sys, dt, "from_iosys")
    names, defaults, fixed = _split_params(sys.params, space, params, f"{sys.name!r}",
                                           param_names)
    n_x, n_u = sys.nstates, sys.ninputs
    if n_x == 0:
        raise FerlDimension(f"{sys.name!r} has no states; a plant needs at least one")
    p = ca.SX.sym("p", len(names))

    def prm():
        return {**fixed, **{n: p[i] for i, n in enumerate(names)}}

    upd = sys.updfcn
    x, u, col = _trace(upd, lambda f, t, xa, ua: f(t, xa, ua, prm()), n_x, n_u, n_x, what)
    outputs = None
    if sys.outfcn is not None:
        def out_call(f, t, xa, ua):
            return f(t, xa, ua, prm())
        xo, uo, ycol = _trace(sys.outfcn, out_call, n_x, n_u, sys.noutputs,
                              f"{sys.name}.outfcn")
        ycol = ca.substitute(ycol, ca.vertcat(xo, uo), ca.vertcat(x, u))
        outputs = _outputs(ycol, x, list(sys.output_labels), list(sys.state_labels),
                           f"{sys.name!r}") or None
    traced = ca.Function("traced", [x, u, p], [col])
    _check_trace(traced, lambda xv, uv, pv: upd(0.0, xv, uv, {**fixed, **pv}), n_x, n_u,
                 defaults, what)
    return Plant(name or sys.name, x, u, p, col, list(sys.state_labels), list(sys.input_labels),
                 names, defaults, space, dt=sample, substeps=substeps, wrap_states=wrap_states,
                 outputs=outputs, input_bounds=input_bounds, description=description,
                 constants=dict(fixed),
                 discrete=discrete, positive_params=False)


def from_rhs(rhs, states, inputs, params=None, space=None, *, dt, substeps=SUBSTEPS,
             name="plant", discrete=False, wrap_states=(), input_bounds=None, description=""):
    """A :class:`~ferl_ctrl.Plant` from a NumPy or CasADi ``rhs(x, u, params)``.

    Parameters
    ----------
    rhs : callable or casadi.Function
        ``rhs(x, u, params) -> dx/dt`` (or the next state when
        ``discrete``), ``params`` a dict name -> value; traced with CasADi
        symbols as in :func:`~ferl_ctrl.convert.from_iosys`.  A ``ca.Function`` of three inputs
        ``(x, u, p)`` is called with ``p`` the parameter vector in ``params``
        order.
    states, inputs : int or list of str
        Numbers of states and inputs or their names (``x[i]``, ``u[i]``
        python-control style when numbers).
    params : dict, optional
        Parameter names and default values.
    space : ParameterSpace, optional
        The uncertain box (see :func:`~ferl_ctrl.convert.from_iosys`).
    dt : float
        Sample time of the plant's discrete step (the map's, if ``discrete``).
    substeps : int, optional
        RK4 substeps per sample.
    name : str, optional
    discrete : bool, optional
        ``rhs`` is the state update of a sampled model.
    wrap_states, input_bounds, description
        As for :func:`~ferl_ctrl.convert.from_iosys`.

    Returns
    -------
    Plant

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> lag = fc.from_rhs(lambda x, u, p: (u - x) / p["tau"], ["y"], ["u"],
    ...                         {"tau": 2.0}, dt=0.1)
    >>> lag.linearize([0.0], [0.0]).A, lag.param_names
    (array([[-0.5]]), ('tau',))
    """
    names_x = _signal_names(states, "x", "states")
    names_u = _signal_names(inputs, "u", "inputs")
    if isinstance(rhs, ca.Function):
        fun = rhs
        if fun.n_in() != 3:
            raise FerlArgument(f"a ca.Function rhs takes (x, u, p), got {fun.n_in()} inputs")
        order = list((params or {}).keys())

        def rhs(x, u, p):  # noqa: F811 - the Function applied to the parameter vector
            pv = ca.vertcat(*[p[k] for k in order]) if order else ca.DM(0, 1)
            xv = ca.vertcat(*x) if isinstance(x, np.ndarray) else x
            uv = ca.vertcat(*u) if isinstance(u, np.ndarray) else u
            out = fun(xv, uv, pv)
            return np.array(out).reshape(-1) if isinstance(out, ca.DM) else out
    if not callable(rhs):
        raise FerlArgument(f"rhs must be a callable rhs(x, u, params) or a ca.Function, got "
                           f"{type(rhs).__name__}")
    sys = ct.nlsys(lambda t, x, u, p: rhs(x, u, p), None, states=names_x, inputs=names_u,
                   outputs=names_x, params=dict(params or {}), dt=positive(dt, "dt")
                   if discrete else 0, name=name)
    return from_iosys(sys, space, dt=dt, substeps=substeps, wrap_states=wrap_states,
                      input_bounds=input_bounds, description=description)


def _signal_names(value, prefix, what):
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return [f"{prefix}[{i}]" for i in range(positive_int(value, what))]
    if isinstance(value, str) or not hasattr(value, "__iter__"):
        raise FerlArgument(f"{what} must be a number or a list of names, got {value!r}")
    return list(value)


def from_statespace(sys, dt=None, *, substeps=SUBSTEPS, name=None, space=None, wrap_states=(),
                    input_bounds=None):
    """A :class:`~ferl_ctrl.Plant` from a linear ``ct.StateSpace``.

    :math:`\\dot x = A x + B u` (continuous, RK4 at ``dt``) or
    :math:`x_{k+1} = A x_k + B u_k` (discrete, at its own ``dt``); outputs
    :math:`C x + D u` other than the states become the plant's extra outputs.
    A state space has no parameters (``space`` must be None).

    Parameters
    ----------
    sys : control.StateSpace
    dt : float, optional
        Sample time (required when ``sys`` is continuous).
    substeps : int, optional
        RK4 substeps per sample.
    name : str, optional
    space : None
        Accepted for a uniform signature; a state space has no parameters.
    wrap_states, input_bounds
        As for :func:`~ferl_ctrl.convert.from_iosys`.

    Returns
    -------
    Plant

    Examples
    --------
    >>> import control as ct, ferl_ctrl as fc
    >>> dbl = ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0, name="dbl")
    >>> plant = fc.from_statespace(dbl, dt=0.1)
    >>> plant.state_names, plant.output_names, plant.n_params
    (('x[0]', 'x[1]'), ('y[0]',), 0)
    """
    if not isinstance(sys, ct.StateSpace):
        raise FerlArgument(f"sys must be a ct.StateSpace, got {type(sys).__name__}")
    if space is not None:
        raise FerlValueError("a ct.StateSpace has no parameters, so it takes no space; write "
                             "the family as a ct.nlsys with params (or fc.from_rhs)")
    system_name(name)
    sample, discrete = _dt_of(sys, dt, "from_statespace")
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n_x, n_u = A.shape[0], B.shape[1]
    if n_x == 0:
        raise FerlDimension(f"{sys.name!r} has no states; a plant needs at least one")
    x, u, p = ca.SX.sym("x", n_x), ca.SX.sym("u", n_u), ca.SX.sym("p", 0)
    xdot = ca.mtimes(ca.DM(A), x) + ca.mtimes(ca.DM(B), u)
    y = ca.mtimes(ca.DM(C), x) + ca.mtimes(ca.DM(D), u)
    outputs = _outputs(y, x, list(sys.output_labels), list(sys.state_labels),
                       f"{sys.name!r}") or None
    return Plant(name or sys.name, x, u, p, xdot, list(sys.state_labels),
                 list(sys.input_labels), [], {}, None, dt=sample, substeps=substeps,
                 wrap_states=wrap_states, outputs=outputs, input_bounds=input_bounds,
                 discrete=discrete, positive_params=False)


def _replace(plant, dt=None, substeps=None, defaults=None):
    """A shallow copy of ``plant`` at another dt / substeps / default parameters."""
    if (dt is None or dt == plant.dt) and (substeps is None or substeps == plant.substeps) \
            and not defaults:
        return plant
    new = copy.copy(plant)
    if dt is not None:
        new.dt = plant._sample_time(dt)
    if defaults:
        new.default_params = {**plant.default_params,
                              **{k: float(v) for k, v in defaults.items()
                                 if k in plant.param_names}}
    if substeps is not None and substeps != plant.substeps:
        from ._codegen import numpy_function

        new.substeps = positive_int(substeps, "substeps")
        new._step_fun = new._build_step()
        new._np_step = numpy_function(new._step_fun, "step")
        new._maps, new._jacobians = {}, None
    return new


_OPTIONS = ("wrap_states", "input_bounds", "name", "params", "description")


def as_plant(plant, *, where="plant", dt=None, space=None, substeps=None, param_names=None,
             **options):
    """Any accepted plant as a :class:`~ferl_ctrl.Plant`, converted once (the entry helper).

    Parameters
    ----------
    plant : Plant, control.NonlinearIOSystem or control.StateSpace
        A plant, the system ``plant.to_iosys()`` or :func:`~ferl_ctrl.sample_system`
        made (their plant at the system's sample time and parameters), or
        any python-control system (:func:`~ferl_ctrl.convert.from_iosys`,
        :func:`~ferl_ctrl.convert.from_statespace`; a transfer function through ``ct.ss``).
    where : str, optional
        The caller, for error messages (``"rollout"``, ...).
    dt : float, optional
        Sample time for a continuous system (see :func:`~ferl_ctrl.convert.from_iosys`); a
        :class:`Plant` is returned as it is.
    space : ParameterSpace, optional
        The box of a converted system's parameters.
    substeps : int, optional
        RK4 substeps of a converted continuous system (:data:`~ferl_ctrl.sampling.SUBSTEPS`).
    param_names : sequence of str, optional
        The uncertain parameters of a converted system without ``space``
        (see :func:`~ferl_ctrl.convert.from_iosys`).
    **options
        ``wrap_states``, ``input_bounds``, ``name``, ``params``,
        ``description`` of a converted system (see :func:`~ferl_ctrl.convert.from_iosys`).

    Returns
    -------
    Plant

    Raises
    ------
    FerlArgument
        Anything else, with :data:`~ferl_ctrl.convert.ACCEPTED_PLANTS` in the message.

    Examples
    --------
    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> sys = ct.nlsys(lambda t, x, u, p: -p["a"] * x + u, None, states=1, inputs=1,
    ...                outputs=1, params={"a": 2.0}, dt=0)
    >>> fc.as_plant(sys, dt=0.1)
    Plant('sys...', states=('x[0]',), inputs=('u[0]',), params=('a',), dt=0.1)
    >>> fc.as_plant("pendulum", where="rollout")
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlArgument: rollout: plant must be a ferl_ctrl.Plant, a python-control...
    """
    unknown = sorted(set(options) - set(_OPTIONS))
    if unknown:
        raise FerlArgument(f"as_plant() got unknown keyword(s) {unknown}; accepted: "
                           f"where, dt, space, substeps, param_names, {', '.join(_OPTIONS)}")
    if options and isinstance(plant, (Plant, PlantIOSystem)):
        raise FerlArgument(f"{where}: {sorted(options)} apply to a converted python-control "
                           f"system; {type(plant).__name__} {plant.name!r} already has them")
    if isinstance(plant, Plant):
        return plant
    if isinstance(plant, PlantIOSystem):
        sys_dt = plant.dt if plant.dt not in (0, True) else None
        return _replace(plant.plant, dt=sys_dt, defaults=plant.params)
    if isinstance(plant, SampledIOSystem):
        src = as_plant(plant.continuous, where=where, dt=plant.dt, space=space,
                       substeps=plant.substeps, param_names=param_names, **options)
        return _replace(src, dt=plant.dt, substeps=plant.substeps, defaults=plant.params)
    if isinstance(plant, ct.LTI) and not isinstance(plant, ct.StateSpace):
        plant = ct.ss(plant)                  # a transfer function: python-control's realisation
    if isinstance(plant, ct.StateSpace):
        extra = {k: options[k] for k in ("wrap_states", "input_bounds", "name")
                 if k in options}
        return from_statespace(plant, dt=dt, substeps=substeps or SUBSTEPS, space=space,
                               **extra)
    if isinstance(plant, ct.NonlinearIOSystem):
        try:
            return from_iosys(plant, space, dt=dt, substeps=substeps or SUBSTEPS,
                              param_names=param_names, **options)
        except FerlValueError as err:
            raise FerlValueError(f"{where}: {err}") from None
    raise FerlArgument(f"{where}: plant must be {ACCEPTED_PLANTS}; got {_show(plant)} "
                       f"({type(plant).__name__})")
