"""One CasADi model, every use: the :class:`Plant` class.

A plant model is written once, symbolically, as ``rhs(x, u, p)`` in CasADi
(see ``ferl_ctrl.models``).  From it this module generates

* the continuous right-hand side as a ``ca.Function`` (``Plant.rhs_function``);
* a discrete step at sample time ``dt`` with zero-order hold on ``u`` and ``p``
  (fixed-step RK4 with ``substeps`` substeps), as a ``ca.Function``
  (:meth:`ferl_ctrl.Plant.step_function`) and as a vectorised NumPy function generated
  from the same graph for N plants at once;
* the Jacobian linearisation as a ``ct.StateSpace`` (continuous or ZOH-sampled);
* ``ct.NonlinearIOSystem`` objects with named signals (:meth:`ferl_ctrl.Plant.to_iosys`):
  the continuous system of the rhs (``dt=0``) and the sampled plant (``dt>0``),
  whose ``ct.linearize`` is CasADi's exact Jacobian;

Angles are wrapped where they are observed, never inside the state update, so
equilibria stay equilibria: the ct systems integrate the unwrapped angle and
report it wrapped in their outputs; :meth:`ferl_ctrl.Plant.step` (and the batched
simulators :func:`ferl_ctrl.rollout` and the environments, which record what an
encoder reads) wrap the angle states of the *result* of the update to
[-pi, pi).  The physics is periodic in the angle, so both give the same
trajectories up to multiples of 2 pi.

.. math::

    x_{k+1} = F(x_k, u_k, p_k), \\qquad
    F = \\underbrace{\\Phi_{h} \\circ \\dots \\circ \\Phi_{h}}_{\\text{substeps}},\\;
    h = dt / \\text{substeps}

with :math:`\\Phi_h` one classical RK4 step of :math:`\\dot x = f(x, u, p)`.
"""

import re
from collections.abc import Mapping
from types import MappingProxyType

import casadi as ca
import control as ct
import numpy as np

from ._codegen import numpy_function
from .angles import wrap_angle
from .checks import _show, batch, positive, positive_int, signal_list
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .params import ParameterSpace, as_param_array
from .plant_iosys import plant_iosys

__all__ = ["Plant"]


def _distinct_names(names, what):
    """Tuple of distinct str names (else a typed error naming ``what``)."""
    names = tuple(signal_list(names, what))
    if not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
        raise FerlValueError(f"{what} must be distinct strings, got {list(names)!r}")
    return names


def _default_params(given, names, positive_only=True):
    """``{name: float}`` (> 0 when ``positive_only``) for every name, from the user's dict."""
    if not isinstance(given, Mapping):
        raise FerlArgument(f"default_params must be a dict {list(names)} -> values, got "
                           f"{given!r}")
    missing = [n for n in names if n not in given]
    if missing:
        raise FerlValueError(f"default_params lacks {missing}; give a value for each of "
                             f"{list(names)}")
    out = {}
    for n in names:
        value = given[n]
        if isinstance(value, (str, bytes, bool, np.bool_)):
            raise FerlArgument(f"default_params[{n!r}] must be a number, got {value!r}")
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise FerlArgument(f"default_params[{n!r}] must be a number, got "
                               f"{value!r}") from None
        if not np.isfinite(value) or (positive_only and value <= 0):
            bound = " and > 0" if positive_only else ""
            raise FerlValueError(f"default_params[{n!r}] must be finite{bound}, got {value!r}")
        out[n] = value
    return out


def _input_bounds(bounds, n_u):
    """(lo, hi) arrays of shape (n_u,), lo <= hi, no NaN (inf allowed)."""
    if bounds is None:
        return np.full(n_u, -np.inf), np.full(n_u, np.inf)
    try:
        lo_in, hi_in = bounds
        lo = np.broadcast_to(np.asarray(lo_in, float), (n_u,)).copy()
        hi = np.broadcast_to(np.asarray(hi_in, float), (n_u,)).copy()
    except (TypeError, ValueError):
        raise FerlDimension(f"input_bounds must be a pair (lo, hi) of scalars or arrays of "
                            f"{n_u} values, got {_show(bounds)}") from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise FerlValueError(f"input_bounds must satisfy lo <= hi without NaN, got lo = "
                             f"{_show(lo)}, hi = {_show(hi)}")
    return lo, hi

class Plant:
    """A plant model written once in CasADi, with every front end generated.

    Usually made by a model module, e.g. ``ferl_ctrl.models.pendulum.plant()``.

    Parameters
    ----------
    name : str
        Model name.
    x, u, p : casadi.SX
        Column symbols of the state, the input and the parameters.
    xdot : casadi.SX
        Right-hand side ``f(x, u, p)``, same length as ``x``.  Input
        saturation belongs in this expression.
    state_names, input_names, param_names : sequence of str
        Signal names, in symbol order.
    default_params : dict
        Value of every parameter when a caller gives none.
    default_space : ParameterSpace or None
        The uncertain box; its names must be ``param_names`` in order.  None
        for a plant used without one (rollouts, LQR, blocks); what needs the
        box (training, validity maps) then raises :class:`FerlValueError`.
    dt : float, optional
        Default sample time of the discrete step (the agent rate); for a
        ``discrete`` plant the sample time of its map.
    substeps : int, optional
        RK4 substeps per sample.
    wrap_states : sequence of str, optional
        Angle states: wrapped where they are observed (the outputs of
        :meth:`to_iosys`, the result of :meth:`step`), never inside the
        state update.
    outputs : dict, optional
        Extra named outputs ``name -> SX expression of (x, u, p)`` (e.g. cable tension).
    input_bounds : (array_like, array_like), optional
        Saturation limits of the input (documentation for controllers and
        environments; apply the saturation inside ``xdot``).
    valid : casadi.SX, optional
        Scalar expression of ``x`` that is > 0 where the model is valid (a
        chart singularity, say); :meth:`step` raises outside it and
        :func:`ferl_ctrl.rollout` ends those episodes.
    description : str, optional
        One line for reprs.
    constants : dict, optional
        Named model constants ``{name: value}`` (e.g. ``{"g": 9.81}``),
        read-only in :attr:`constants` (``plant.constants["g"]``).
    discrete : bool, optional
        ``xdot`` is not a derivative but the state update
        :math:`x_{k+1} = F(x_k, u_k, p)` of a sampled model at sample time
        ``dt`` (a discrete ``ct.nlsys``): :meth:`step` applies it as it is,
        :meth:`linearize` and :meth:`to_iosys` give the discrete system, and
        :meth:`rhs` and other sample times are refused.
    positive_params : bool, optional
        Refuse parameter values <= 0 (physical masses and lengths; the
        default).  Plants converted from python-control systems
        (:func:`ferl_ctrl.convert.from_iosys`) accept any finite value.

    Raises
    ------
    FerlArgument
        A symbol that is not CasADi SX/MX, ``default_params``, ``outputs`` or
        ``constants`` that is not a dict, a non-numeric default value.
    FerlDimension
        Symbol sizes that disagree with the names, a ``default_space`` that is not a
        :class:`~ferl_ctrl.ParameterSpace` over ``param_names``, malformed ``input_bounds``.
    FerlValueError
        Repeated names, a default parameter that is not finite and > 0,
        ``input_bounds`` with NaN or low > high, or an ``xdot`` that depends on
        a symbol other than ``x``, ``u`` and ``p``.

    Examples
    --------
    A first-order lag :math:`\\dot y = (u - y) / \\tau`:

    >>> import casadi as ca, ferl_ctrl as fc
    >>> x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    >>> lag = fc.Plant("lag", x, u, p, (u - x) / p, ["y"], ["u"], ["tau"], {"tau": 2.0},
    ...                fc.ParameterSpace(tau=(1.0, 3.0)), constants={"order": 1})
    >>> lag.linearize([0.0], [0.0]).A, lag.constants["order"]
    (array([[-0.5]]), 1)
    """

    def __init__(self, name, x, u, p, xdot, state_names, input_names, param_names,
                 default_params, default_space, dt=0.05, substeps=2, wrap_states=(),
                 outputs=None, input_bounds=None, valid=None, description="",
                 constants=None, discrete=False, positive_params=True):
        self.name = str(name)
        self._fid = "f_" + "_".join(re.findall(r"[A-Za-z0-9]+", self.name))  # CasADi names
        self.discrete = bool(discrete)
        """Whether the model is a sampled map (see the ``discrete`` parameter)."""
        self.positive_params = bool(positive_params)
        self.state_names = _distinct_names(state_names, "state_names")
        self.input_names = _distinct_names(input_names, "input_names")
        self.param_names = _distinct_names(param_names, "param_names")
        n_x, n_u, n_p = len(self.state_names), len(self.input_names), len(self.param_names)
        for what, sym in (("x", x), ("u", u), ("p", p), ("xdot", xdot)):
            if not isinstance(sym, (ca.SX, ca.MX)):
                raise FerlArgument(f"{what} must be a CasADi SX or MX expression, got "
                                   f"{type(sym).__name__}")
        if (x.numel(), u.numel(), p.numel(), xdot.numel()) != (n_x, n_u, n_p, n_x):
            raise FerlDimension(
                f"symbol sizes (x {x.numel()}, u {u.numel()}, p {p.numel()}, xdot "
                f"{xdot.numel()}) do not match the names ({n_x}, {n_u}, {n_p}, {n_x})"
            )
        if default_space is not None and (not isinstance(default_space, ParameterSpace) or
                                          default_space.names != self.param_names):
            raise FerlDimension(
                f"default_space must be a ParameterSpace over {self.param_names} or None, "
                f"got {default_space!r}"
            )
        self._space = default_space
        self.default_params = _default_params(default_params, self.param_names,
                                              self.positive_params)
        self.dt = positive(dt, "dt")
        self.substeps = positive_int(substeps, "substeps")
        self.description = description
        unknown = sorted(set(wrap_states) - set(self.state_names))
        if unknown:
            raise FerlDimension(f"wrap_states {unknown} are not states {self.state_names}")
        self.wrap_states = tuple(wrap_states)
        self._wrap_idx = [self.state_names.index(n) for n in self.wrap_states]
        if constants is not None and not isinstance(constants, dict):
            raise FerlArgument(f"constants must be a dict or None, got {constants!r}")
        self._constants = dict(constants or {})
        self.input_bounds = _input_bounds(input_bounds, n_u)
        if outputs is not None and not isinstance(outputs, dict):
            raise FerlArgument(f"outputs must be a dict name -> CasADi expression or None, "
                               f"got {outputs!r}")

        self._x, self._u, self._p = x, u, p
        self._xdot = xdot
        try:
            fun = ca.Function(f"{self._fid}_{'map' if self.discrete else 'rhs'}", [x, u, p],
                              [xdot], ["x", "u", "p"], ["x_next" if self.discrete else "xdot"])
        except RuntimeError as err:
            raise FerlValueError(f"xdot must depend only on the symbols x, u and p; CasADi "
                                 f"says: {str(err).strip().splitlines()[-1][:200]}") from None
        self.rhs_function = None if self.discrete else fun
        """The continuous rhs as a ``ca.Function`` (None for a ``discrete`` plant)."""
        self.output_names = tuple(outputs or {})
        out_exprs = [outputs[k] for k in self.output_names]
        self.output_function = ca.Function(
            f"{self._fid}_out", [x, u, p], [ca.vertcat(*out_exprs) if out_exprs
                                            else ca.SX(0, 1)], ["x", "u", "p"], ["y"]
        )
        self.valid_function = None if valid is None else ca.Function(
            f"{self._fid}_valid", [x], [valid], ["x"], ["valid"]
        )
        self._np_rhs = None if self.discrete else numpy_function(fun, "rhs")
        self._map_function = fun
        self._np_out = numpy_function(self.output_function, "out") if out_exprs else None
        self._np_valid = numpy_function(self.valid_function, "valid") if valid is not None \
            else None
        self._step_fun = self._build_step()
        self._np_step = numpy_function(self._step_fun, "step")
        self._maps = {}
        self._jacobians = None

    # ------------------------------------------------------------------ helpers
    @property
    def default_space(self):
        """The uncertain parameter box (:class:`~ferl_ctrl.ParameterSpace`).

        Raises :class:`~ferl_ctrl.FerlValueError` for a plant made without one.
        """
        if self._space is None:
            raise FerlValueError(
                f"plant {self.name!r} has no parameter box: give space=fc.ParameterSpace("
                f"{', '.join(f'{n}=(low, high)' for n in self.param_names) or '...'}) when "
                f"converting it (fc.as_plant / fc.from_iosys) or to the call that needs it")
        return self._space

    @property
    def has_space(self):
        """Whether the plant carries a parameter box (:attr:`default_space`)."""
        return self._space is not None

    def isctime(self):
        """True for a continuous model (python-control's name), False for a sampled map."""
        return not self.discrete

    def isdtime(self):
        """True for a sampled map (``discrete``), False for a continuous model."""
        return self.discrete

    def _sample_time(self, dt, what="dt"):
        """``dt`` checked (> 0); for a discrete plant it must be the map's own."""
        if dt is None:
            return self.dt
        dt = positive(dt, what)
        if self.discrete and not np.isclose(dt, self.dt, rtol=1e-9, atol=0.0):
            raise FerlValueError(
                f"{what} = {dt!r}: plant {self.name!r} is a discrete map sampled at dt = "
                f"{self.dt!r} s; accepted: {what}=None or {self.dt!r} (resample the continuous "
                f"model with fc.sample_system for another rate)")
        return self.dt if self.discrete else dt

    @property
    def constants(self):
        """Named model constants (read-only mapping)."""
        return MappingProxyType(self._constants)

    @property
    def n_states(self):
        """Number of states."""
        return len(self.state_names)

    @property
    def n_inputs(self):
        """Number of inputs."""
        return len(self.input_names)

    @property
    def n_params(self):
        """Number of parameters."""
        return len(self.param_names)

    @property
    def u_max(self):
        """Symmetric input bound (upper limits), shape (n_u,)."""
        return self.input_bounds[1].copy()

    def __repr__(self):
        kind = ", discrete" if self.discrete else ""
        return (f"Plant({self.name!r}, states={self.state_names}, inputs={self.input_names}, "
                f"params={self.param_names}, dt={self.dt}{kind})")

    def param_array(self, p=None, n=1):
        """Parameters as an (N, n_p) array; missing dict entries take the defaults.

        Parameters
        ----------
        p : dict or array_like or None
            ``{name: value or (N,) array}`` (names a subset of
            ``param_names``) or an array (n_p,) / (N, n_p).
        n : int, optional
            Number of rows wanted when ``p`` describes one plant.

        Returns
        -------
        ndarray, shape (N, n_p)
        """
        if p is None:
            p = {}
        if not self.param_names:
            if isinstance(p, dict) and not p or np.size(p) == 0:
                return np.zeros((max(int(n), 1), 0))
            raise FerlDimension(f"{self.name} has no parameters; pass params=None (or {{}}), "
                                f"got {_show(p)}")
        if isinstance(p, dict):
            unknown = sorted(set(p) - set(self.param_names))
            if unknown:
                fixed = [k for k in unknown if k in self._constants]
                raise FerlDimension(
                    f"unknown parameter name(s) {unknown}; {self.name} has {self.param_names}"
                    + (f" ({fixed} are fixed constants of the plant: convert the system with "
                       f"a space or param_names naming them to vary them)" if fixed else ""))
            p = {**self.default_params, **p}
        arr, _ = as_param_array(p, self.param_names, where=f"{self.name} parameters")
        if self.positive_params and np.any(arr <= 0):
            bad = {self.param_names[j]: float(arr[i, j]) for i, j in zip(*np.nonzero(arr <= 0))}
            raise FerlValueError(
                f"{self.name} parameters must be > 0, got {bad} (names {self.param_names})"
            )
        if arr.shape[0] == 1 and n > 1:
            arr = np.repeat(arr, n, axis=0)
        elif arr.shape[0] != n and n > 1:
            raise FerlDimension(
                f"parameters have {arr.shape[0]} rows but the states have {n}"
            )
        return arr

    def _xup(self, x, u, p):
        xb, single = batch(x, self.n_states, "x")
        ub, single_u = batch(u, self.n_inputs, "u")
        n = max(xb.shape[0], ub.shape[0])
        if xb.shape[0] != n:
            if xb.shape[0] != 1:
                raise FerlDimension(f"x has {xb.shape[0]} rows but u has {ub.shape[0]}")
            xb = np.repeat(xb, n, axis=0)
        if ub.shape[0] != n:
            if ub.shape[0] != 1:
                raise FerlDimension(f"u has {ub.shape[0]} rows but x has {xb.shape[0]}")
            ub = np.repeat(ub, n, axis=0)
        pb = self.param_array(p, n)
        if pb.shape[0] != n:
            if n != 1:
                raise FerlDimension(f"parameters have {pb.shape[0]} rows, states {n}")
            n = pb.shape[0]
            xb, ub = np.repeat(xb, n, axis=0), np.repeat(ub, n, axis=0)
            single = False
        return xb, ub, pb, single and single_u

    # ------------------------------------------------------------------ numerics
    def rhs(self, x, u, p=None):
        """Continuous dynamics dx/dt.

        Parameters
        ----------
        x : array_like, (n_x,) or (N, n_x); or casadi symbols
        u : array_like, (n_u,) or (N, n_u)
        p : dict or array_like, optional
            Parameters (see :meth:`param_array`); defaults when omitted.

        Returns
        -------
        ndarray
            Same shape as ``x`` (symbolic if the inputs are CasADi symbols).
        """
        if self.discrete:
            raise FerlValueError(
                f"plant {self.name!r} is a discrete map x[k+1] = F(x[k], u[k], p) at dt = "
                f"{self.dt} s and has no continuous rhs; use step(x, u, p)")
        if isinstance(x, (ca.SX, ca.MX)) or isinstance(u, (ca.SX, ca.MX)):
            return self.rhs_function(x, u, p)
        xb, ub, pb, single = self._xup(x, u, p)
        out = self._np_rhs(xb.T, ub.T, pb.T)[0].T
        return out[0] if single else out

    def outputs(self, x, u, p=None):
        """Extra outputs (``output_names``, e.g. tension), shape (N, n_y)."""
        xb, ub, pb, single = self._xup(x, u, p)
        if self._np_out is None:
            out = np.zeros((xb.shape[0], 0))
        else:
            out = self._np_out(xb.T, ub.T, pb.T)[0].T
        return out[0] if single else out

    def is_valid(self, x):
        """Boolean mask telling which states lie where the model is valid."""
        xb, single = batch(x, self.n_states, "x", allow_nan=True)
        ok = np.all(np.isfinite(xb), axis=1)
        if self._np_valid is not None:
            with np.errstate(invalid="ignore"):
                ok &= self._np_valid(np.nan_to_num(xb).T)[0][0] > 0
        return bool(ok[0]) if single else ok

    def _build_step(self):
        x, u, p = self._x, self._u, self._p
        dt = ca.SX.sym("dt")
        if self.discrete:                       # the map itself; dt is checked by the callers
            return ca.Function(f"{self._fid}_step", [x, u, p, dt],
                               [self._map_function(x, u, p)], ["x", "u", "p", "dt"],
                               ["x_next"])
        h = dt / self.substeps
        f = self.rhs_function
        xk = x
        for _ in range(self.substeps):
            k1 = f(xk, u, p)
            k2 = f(xk + h / 2 * k1, u, p)
            k3 = f(xk + h / 2 * k2, u, p)
            k4 = f(xk + h * k3, u, p)
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function(f"{self._fid}_step", [x, u, p, dt], [xk],
                           ["x", "u", "p", "dt"], ["x_next"])

    def step_function(self):
        """The discrete state update as a ``ca.Function`` (x, u, p, dt) -> x_next.

        This is :math:`F` itself: angle states are not wrapped (see
        :meth:`wrap`).
        """
        return self._step_fun

    def wrap(self, x):
        """Copy of states ``x`` (..., n_x) with the angle states mapped to [-pi, pi).

        Examples
        --------
        >>> from ferl_ctrl.models import pendulum
        >>> pendulum.plant().wrap([3 * np.pi / 2, 1.0]).round(4)
        array([-1.5708,  1.    ])
        """
        out = np.array(x, dtype=float)
        if self._wrap_idx:
            out[..., self._wrap_idx] = wrap_angle(out[..., self._wrap_idx])
        return out

    def step(self, x, u, p=None, dt=None, backend="numpy", wrap=True):
        """Advance one sample with zero-order hold on ``u`` and ``p``.

        Parameters
        ----------
        x : array_like, (n_x,) or (N, n_x)
        u : array_like, (n_u,) or (N, n_u)
        p : dict or array_like, optional
            One parameter vector for all rows, or one per row.
        dt : float, optional
            Sample time; ``dt`` by default.
        backend : {"numpy", "casadi", "casadi-map"}, optional
            ``"numpy"``: the vectorised NumPy translation of the CasADi graph
            (fastest here); ``"casadi"``: the ``ca.Function`` evaluated on all
            columns; ``"casadi-map"``: ``Function.map(N)``.  All agree to 1e-12.
        wrap : bool, optional
            Map the angle states of the result to [-pi, pi) (default: what an
            encoder reports, as in :func:`ferl_ctrl.rollout`); ``False``
            returns the state update :math:`F(x, u, p)` itself.

        Returns
        -------
        ndarray
            Next state(s), same shape as ``x``.

        Raises
        ------
        FerlValueError
            If a resulting state leaves the model's valid region.
        """
        dt = self._sample_time(dt)
        xb, ub, pb, single = self._xup(x, u, p)
        out = self._step_batch(xb, ub, pb, dt, backend, wrap=bool(wrap))
        if self._np_valid is not None or not np.all(np.isfinite(out)):
            ok = self.is_valid(out)
            if not np.all(ok):
                raise FerlValueError(
                    f"{self.name}: state left the model's valid region at rows "
                    f"{np.flatnonzero(~ok)[:5].tolist()}: {_show(out[~ok][:1])}"
                )
        return out[0] if single else out

    def _step_batch(self, xb, ub, pb, dt, backend="numpy", wrap=True):
        """Unchecked batched step on (N, .) arrays (driven by :class:`ferl_ctrl.sim.Stepper`).

        With ``wrap`` the angle states of the result are mapped to [-pi, pi).
        """
        if backend == "numpy":
            out = self._np_step(xb.T, ub.T, pb.T, np.full((1, xb.shape[0]), dt))[0].T
        elif backend == "casadi":
            out = np.array(self._step_fun(xb.T, ub.T, pb.T, dt)).T
        elif backend == "casadi-map":
            n = xb.shape[0]
            if n not in self._maps:
                self._maps[n] = self._step_fun.map(n)
            out = np.array(self._maps[n](xb.T, ub.T, pb.T, dt)).T
        else:
            raise FerlValueError(
                f"backend must be one of ['casadi', 'casadi-map', 'numpy'], got {backend!r}"
            )
        if wrap and self._wrap_idx:
            out[:, self._wrap_idx] = wrap_angle(out[:, self._wrap_idx])
        return out

    # ------------------------------------------------------------------ analysis
    def _jacobian_functions(self):
        """CasADi Jacobians of the rhs, the step and the extra outputs (cached)."""
        if self._jacobians is None:
            x, u, p, xdot = self._x, self._u, self._p, self._xdot
            dt = ca.SX.sym("dt")
            xn = self._step_fun(x, u, p, dt)
            y = self.output_function(x, u, p)

            def jac(tag, expr, args):
                return ca.Function(f"{self._fid}_{tag}_jac", args,
                                   [ca.densify(ca.jacobian(expr, v)) for v in (x, u, p)])

            self._jacobians = {"step": jac("step", xn, [x, u, p, dt]),
                               "out": jac("out", y, [x, u, p])}
            if not self.discrete:
                self._jacobians["rhs"] = jac("rhs", xdot, [x, u, p])
        return self._jacobians

    def linearize(self, x0, u0, params=None, dt=None):
        """Jacobian linearisation about (x0, u0) as a ``ct.StateSpace``.

        Parameters
        ----------
        x0 : array_like, (n_x,)
        u0 : array_like, (n_u,)
        params : dict or array_like, optional
            One parameter vector (a dict by name, as python-control's
            ``params=``; the plant's defaults when omitted).
        dt : float, optional
            If given, the zero-order-hold sampled system (exact discretisation
            of the linearisation, ``ct.c2d(..., "zoh")``).  A ``discrete``
            plant gives the Jacobian of its map, at its own ``dt`` (another
            ``dt`` is refused).

        Returns
        -------
        control.StateSpace
            Outputs are the states (C = I, D = 0), signals named.
        """
        xb, _ = batch(x0, self.n_states, "x0")
        ub, _ = batch(u0, self.n_inputs, "u0")
        for arr, what, n, names, value in ((xb, "x0", self.n_states, self.state_names, x0),
                                           (ub, "u0", self.n_inputs, self.input_names, u0)):
            if arr.shape[0] != 1:
                raise FerlDimension(
                    f"linearize takes one operating point: {what} must have shape ({n},) "
                    f"{list(names)}, got shape {np.shape(value)}"
                )
        xb, ub, pb, single = self._xup(xb, ub, params)
        if xb.shape[0] != 1:
            raise FerlDimension(f"linearize takes one operating point: params must be one "
                                f"parameter vector, got {xb.shape[0]} rows")
        if self.discrete:
            dt = self._sample_time(dt)
            A, B, _ = (np.array(m) for m in
                       self._jacobian_functions()["step"](xb[0], ub[0], pb[0], dt))
        else:
            A, B, _ = (np.array(m) for m in
                       self._jacobian_functions()["rhs"](xb[0], ub[0], pb[0]))
        sys = ct.ss(A, B, np.eye(self.n_states), np.zeros((self.n_states, self.n_inputs)),
                    self.dt if self.discrete else 0, inputs=list(self.input_names),
                    outputs=list(self.state_names), states=list(self.state_names),
                    name=f"{self.name}_lin")
        if dt is not None and not self.discrete:
            sys = ct.c2d(sys, positive(dt, "dt"), "zoh")
        return sys

    # ------------------------------------------------------------------ python-control
    def to_iosys(self, dt=None, params=None, varying=(), name=None, inputs=None,
                 outputs=None, states=None):
        """The plant as a ``ct.NonlinearIOSystem``: continuous or sampled.

        ``dt=0`` gives the continuous system :math:`\\dot x = f(x, u, p)` of
        the CasADi rhs (for analysis: ``ct.linearize``,
        ``ct.find_operating_point``, ``ct.input_output_response`` with an
        ODE solver); ``dt > 0`` the sampled plant
        :math:`x_{k+1} = F(x_k, u_k, p_k)` (zero-order hold, the RK4 step of
        :meth:`step`).  The states are the plant's, never wrapped, so
        equilibria stay equilibria; the outputs report the angle states
        (``wrap_states``) wrapped: a value in [-pi, pi] as it is, any
        other mapped to [-pi, pi).  ``ct.linearize`` of the system is
        CasADi's exact Jacobian (C = I for the states' outputs), not a finite
        difference.

        Parameters
        ----------
        dt : float, optional
            0 for the continuous system, or the sample time (s) of the
            sampled plant (``dt`` by default).  python-control's
            ``dt=True`` (unspecified sample time) is refused.
        params : dict, optional
            Values of the parameters that are not varying (defaults otherwise);
            they are the system's ``params`` and can be overridden in
            ``ct.input_output_response(..., params=...)``.
        varying : sequence of str, optional
            Parameters that become extra inputs (after the plant inputs), so a
            time-varying m(t), l(t) can be fed in.
        name : str, optional
            System name (the model name by default).
        inputs, outputs, states : list of str, optional
            Signal names (plant inputs + varying; states + extra outputs; states).

        Returns
        -------
        control.NonlinearIOSystem

        Raises
        ------
        FerlArgument
            ``dt`` is a boolean (``dt=True``) or not a number.
        FerlValueError
            ``dt`` is negative or not finite.

        Notes
        -----
        python-control (0.10) cannot interconnect systems of different
        timebases (``ValueError: Systems have incompatible timebases``), so a
        sampled-data loop of the continuous plant and a discrete controller
        is not one ``ct.interconnect``.  The FERL loop is discrete (policies
        and RLS run at the agent rate): interconnect the sampled plant
        (``dt > 0``) with the discrete controller; its samples equal the
        continuous plant's under zero-order hold up to the RK4 error.

        Examples
        --------
        Continuous system: equilibria and exact linearisation.

        >>> import control as ct
        >>> from ferl_ctrl.models import pendulum
        >>> plant = pendulum.plant()
        >>> sys = plant.to_iosys(dt=0, params={"l": 9.81, "m": 1.0})
        >>> sys.isctime(), sys.state_labels, sys.output_labels
        (True, ['theta', 'omega'], ['theta', 'omega'])
        >>> op = ct.find_operating_point(sys, [3.0, 0.1], [0.0])
        >>> bool(abs(op.states[0] - np.pi) < 1e-9 and abs(op.states[1]) < 1e-9)
        True
        >>> ct.linearize(sys, [0.0, 0.0], [0.0]).A
        array([[0., 1.],
               [1., 0.]])

        The discrete loop: sampled plant and a discrete LQR at the agent rate.

        >>> p = {"l": 7.0, "m": 1.0}
        >>> sysd = plant.linearize([0, 0], [0], p, dt=plant.dt)
        >>> K, _, _ = ct.dlqr(sysd, np.diag([10.0, 1.0]), 1e-4)
        >>> ctrl = ct.nlsys(None, lambda t, x, u, prm: -K @ u, inputs=["theta", "omega"],
        ...                 outputs=["u"], dt=plant.dt, name="lqr")
        >>> loop = ct.interconnect([plant.to_iosys(params=p), ctrl], inputs=[],
        ...                        outputs=["theta", "omega", "u"])
        >>> resp = ct.input_output_response(loop, np.arange(101) * plant.dt, 0, X0=[0.3, 0])
        >>> bool(np.all(np.abs(resp.outputs[:2, -1]) < 1e-3))
        True
        """
        return plant_iosys(self, dt, params, varying, name, inputs, outputs, states)
