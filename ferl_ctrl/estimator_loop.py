"""A controller on online estimates: the estimator in the loop.

:class:`~ferl_ctrl.EstimatorInTheLoop` is the one scheduled composition of a controller and
a :class:`~ferl_ctrl.ModelEstimator`, a stateful controller of the contract
(:mod:`ferl_ctrl.controller`) that :func:`ferl_ctrl.rollout` and the python-control
adapter both drive; without a controller it is the estimator alone, the law of
:func:`~ferl_ctrl.create_rls_estimator`.

Examples
--------
>>> import numpy as np, ferl_ctrl as fc
>>> from ferl_ctrl.models import pendulum
>>> loop = fc.EstimatorInTheLoop(fc.EnergySwingUp(u_max=50.0),
...                              fc.ModelEstimator(pendulum.RLS_MODEL), u_max=50.0)
>>> res = fc.rollout(pendulum.plant(u_max=50.0), loop, {"l": 7.0, "m": 2.0},
...                  [np.pi, 0.0], 60)
>>> res.extra["estimates"].shape, np.round(res.extra["estimates"][0, -1], 2)
((1, 60, 2), array([7., 2.]))
"""

import numpy as np

from .checks import _show, positive, positive_int
from .controller import is_stateful
from .estimator import ModelEstimator
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["EstimatorInTheLoop"]


class EstimatorInTheLoop:
    """A controller scheduled on online estimates, as one stateful controller.

    At sample k the estimator takes the measured state and the control held
    over the last sample; the controller gets the estimates instead of the
    true parameters (which :func:`ferl_ctrl.rollout` hands it; they are ignored):
    :math:`s_k = \\text{RLS}(s_{k-1}; x_k, u_{k-1})`,
    :math:`u_k = \\operatorname{sat}(c(x_k, \\hat\\psi(s_k)))`.

    The stateful form of the contract (:mod:`ferl_ctrl.controller`): the rows
    (N, n_s) hold the recursion's state (estimate, covariance, previous sample,
    sums, counters, detector, the reported estimates), then the controller's
    own state when it is stateful; the object keeps none, so ``rollout`` and
    :func:`ferl_ctrl.create_controller_iosystem` (``scheduling=None``) run the
    same law.  The RLS step runs once per sample: :meth:`update` reuses the
    step :meth:`output` made (the last few are remembered by the value of
    their inputs).  ``rollout`` keeps :meth:`record` of every state:
    ``res.extra["estimates"]`` (N, T, d), the estimates u_k was computed from,
    and ``res.extra["alarm"]`` (N, T).  With ``controller=None`` it is the
    estimator alone (the law of :func:`~ferl_ctrl.create_rls_estimator`): it measures the
    states then the applied controls and outputs the estimates.

    Parameters
    ----------
    controller : static map, stateful controller or None
        ``(x, psi) -> u``, psi in the estimator's ``param_names`` order, or the
        stateful form.  A static map's ``reset(x0, psi0)`` is called by
        :meth:`initial_state` with the initial estimates (as ``rollout`` does).
    estimator : ModelEstimator
        The recursion (not changed); its ``n_batch`` is the number of plants.
    u_max : float, optional
        Saturation of the controller's output (what the estimator is fed).
    n_states : int, optional
        Number of measured states, needed for ``state_names`` (else
        :meth:`initial_state` takes it from ``x0``).
    n_inputs : int, optional
        Number of controls; with ``controller=None`` the last measured signals.

    Examples
    --------
    The energy swing-up on the estimates, in a rollout and as a python-control block:

    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant(u_max=50.0)
    >>> est = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    >>> loop = fc.EstimatorInTheLoop(fc.EnergySwingUp(u_max=50.0), est, u_max=50.0,
    ...                              n_states=2)
    >>> res = fc.rollout(plant, loop, {"l": 7.0, "m": 2.0}, [3.0, 0.0], 40)
    >>> np.round(res.extra["estimates"][:, -1], 2)
    array([[7., 2.]])
    >>> blk = fc.create_controller_iosystem(loop, plant, scheduling=None)
    >>> sys = ct.interconnect([plant.to_iosys(params={"l": 7.0, "m": 2.0}), blk],
    ...                       inputs=[], outputs=["u"])
    >>> resp = ct.input_output_response(sys, res.time[:-1], 0,
    ...                                 np.concatenate([[3.0, 0.0], blk.x0()]))
    >>> bool(np.allclose(resp.outputs, res.actions[0, :, 0], atol=1e-8))
    True
    """

    MEMO = 4
    """Steps remembered (python-control asks for outputs at a few inputs per sample)."""

    def __init__(self, controller, estimator, u_max=None, n_states=None, n_inputs=1):
        if controller is not None and not (callable(controller) or is_stateful(controller)):
            raise FerlArgument(f"controller must be a static map (x, psi) -> u, a stateful "
                               f"controller or None, got {_show(controller)}")
        if not isinstance(estimator, ModelEstimator):
            raise FerlArgument(f"estimator must be a ModelEstimator, got {_show(estimator)}")
        self.controller, self.estimator, self.dt = controller, estimator, estimator.dt
        self.u_max = None if u_max is None else positive(u_max, "u_max")
        self.n_states = None if n_states is None else positive_int(n_states, "n_states")
        self.n_inputs = positive_int(n_inputs, "n_inputs")
        self._inner = controller is not None and is_stateful(controller)
        self._n_c = len(controller.state_names) if self._inner else 0
        st = {**estimator.initial_state(), "u_prev": np.zeros((1, self.n_inputs)),
              "psi_hat": np.zeros((1, len(estimator.param_names)))}
        del st["x_prev"]                          # last but the controller's: its width varies
        self._layout, self._names, off = [], [], 0     # (key, kind, offset, size, P's index)
        for key in sorted(st, key=lambda k: (np.ndim(st[k]) > 1, k)):   # the scalars first
            shape = np.shape(st[key])[1:]
            if key == "P":
                k = shape[0]
                iu = np.triu_indices(k)
                tri = np.zeros((k, k), int)
                tri[iu] = np.arange(len(iu[0]))
                idx = (off + np.maximum(tri, tri.T)).reshape(-1), iu, k
                self._names += [f"P[{i},{j}]" for i, j in zip(*iu)]
                size = len(iu[0])
            else:
                idx, size = None, int(np.prod(shape)) if shape else 1
                self._names += [key] if not shape else [f"{key}[{i}]" for i in range(size)]
            self._layout.append((key, 2 if key == "P" else int(bool(shape)), off, size, idx))
            off += size
        self._n_fixed, self._memo, self._last, self._adv = off, {}, (None, None), None
        self._scalars = [key for key, kind, *_ in self._layout if kind == 0]
        cols = {key: (off, size) for key, _kind, off, size, _idx in self._layout}
        self._record = cols["alarm"][0], cols["psi_hat"]

    @property
    def time_varying(self):
        """Whether the controller takes the time ``t``."""
        return bool(getattr(self.controller, "time_varying", False))

    @property
    def state_names(self):
        """Names of the state's columns (needs ``n_states``)."""
        if self.n_states is None:
            raise FerlValueError("EstimatorInTheLoop: give n_states= (the number of measured "
                                 "states) to name its states")
        return tuple(self._names + [f"x_prev[{i}]" for i in range(self.n_states)]
                     + [f"ctrl_{n}" for n in (self.controller.state_names if self._inner
                                              else ())])

    def pack(self, st):
        """A state dict (:meth:`unpack`) as rows (N, n_s)."""
        x_prev, end = st["x_prev"], self._n_fixed + st["x_prev"].shape[1]
        out = np.empty((x_prev.shape[0], end + self._n_c))
        n_sc = len(self._scalars)
        np.stack([st[key] for key in self._scalars], axis=1, out=out[:, :n_sc])
        for key, kind, off, size, idx in self._layout[n_sc:]:
            out[:, off:off + size] = st[key] if kind == 1 else st[key][:, idx[1][0], idx[1][1]]
        out[:, self._n_fixed:end] = x_prev
        if self._inner:
            out[:, end:] = st["ctrl"]
        return out

    def unpack(self, X):
        """Rows (N, n_s) as a dict: the recursion's state (:meth:`ModelEstimator.step`),
        ``u_prev``, ``psi_hat`` (the reported estimates), ``ctrl`` (a stateful
        controller's state)."""
        X = np.asarray(X, float)
        N, est = X.shape[0], self.estimator
        if X.ndim != 2 or N != est.n_batch or X.shape[1] <= self._n_fixed + self._n_c:
            raise FerlDimension(f"EstimatorInTheLoop runs {est.n_batch} estimator(s) with more "
                                f"than {self._n_fixed + self._n_c} state columns, got shape "
                                f"{np.shape(X)}")
        # contiguous copies: the same arrays (and roundings) as the recursion's own
        st = {key: X[:, off].copy() if kind == 0 else X[:, off:off + size].copy() if kind == 1
              else X[:, idx[0]].reshape(N, idx[2], idx[2])
              for key, kind, off, size, idx in self._layout}
        end = X.shape[1] - self._n_c
        st["x_prev"] = X[:, self._n_fixed:end].copy()
        if self._inner:
            st["ctrl"] = X[:, end:].copy()
        return st

    def initial_state(self, n, x0=None, psi0=None, params0=None):
        """Initial rows (n, n_s), from the estimator's guesses or ``params0``.

        Parameters
        ----------
        n : int
            Number of plants (the estimator's ``n_batch``).
        x0 : array_like, (n, n_x), optional
            Initial states (their width is ``n_states`` when that is not given).
        psi0 : ignored
            The true parameters.
        params0 : dict, optional
            New physical guesses, e.g. ``{"l": 7.5, "m": 1.0}``.

        Returns
        -------
        ndarray, (n, n_s)
        """
        est = self.estimator
        if n != est.n_batch:
            raise FerlDimension(f"the rollout has {n} plants but the estimator "
                                f"n_batch={est.n_batch}")
        if self.n_states is None and x0 is None:
            raise FerlValueError("EstimatorInTheLoop.initial_state: give x0 or n_states=")
        theta0 = None if params0 is None else np.atleast_2d(est.model.params_to_rls(params0))
        st = est.initial_state(theta0, self.n_states or np.shape(np.atleast_2d(x0))[1])
        st.update(u_prev=np.zeros((n, self.n_inputs)), psi_hat=est.estimates(st))
        if self._inner:
            st["ctrl"] = np.asarray(self.controller.initial_state(n, x0, st["psi_hat"]), float)
        elif hasattr(self.controller, "reset"):
            self.controller.reset(x0, st["psi_hat"])
        out = self.pack(st)
        self._last = out, st
        return out

    def _advance(self, s, x):
        """The state dict after x_k (a controller's state not advanced), remembered.

        ``rollout`` hands back the rows :meth:`update` made and the same ``x`` to
        :meth:`output` and :meth:`update` (found by identity: rows are never changed
        in place); python-control's calls are found by value."""
        s, x = np.asarray(s, float), np.asarray(x, float)
        x = x[:, :x.shape[1] - self.n_inputs] if self.controller is None else x
        if self._adv is not None and self._adv[0] is s and self._adv[1] is x:
            return self._adv[2]
        if s is self._last[0]:
            hit = self._step(dict(self._last[1]), x)
            self._adv = s, x, hit
            return hit
        key = s.tobytes() + x.tobytes()        # the step does not depend on this u
        hit = self._memo.pop(key, None)
        if hit is None:
            hit = self._step(self.unpack(s), x)
            if len(self._memo) >= self.MEMO:
                del self._memo[next(iter(self._memo))]
        self._memo[key] = hit
        return hit

    def _step(self, st, x):
        own = {k: st.pop(k) for k in ("u_prev", "psi_hat", "ctrl") if k in st}
        hit = {**self.estimator.step(st, x, own["u_prev"]), **own}
        hit["psi_hat"] = self.estimator.estimates(hit)
        return hit

    def output(self, s, x, psi=None, t=None):
        """The control u_k (N, n_u); the estimates (N, d) with ``controller=None``.

        Parameters
        ----------
        s : ndarray, (N, n_s)
            State.
        x : ndarray, (N, n_x)
            Measured states (then the applied controls with ``controller=None``).
        psi : ignored
            The true parameters.
        t : float, optional
            Time, for a time-varying controller.

        Returns
        -------
        ndarray
        """
        st = self._advance(s, x)
        if self.controller is None:
            return st["psi_hat"].copy()
        at = {"t": t} if self.time_varying else {}
        u = np.asarray(self.controller.output(st["ctrl"], x, st["psi_hat"], **at) if self._inner
                       else self.controller(x, st["psi_hat"], **at), dtype=float)
        u = u[:, None] if u.ndim == 1 else u
        return u if self.u_max is None else np.clip(u, -self.u_max, self.u_max)

    def update(self, s, x, psi, u, t=None):
        """The state after sample k, rows (N, n_s).

        Parameters
        ----------
        s, x, psi, t
            As in :meth:`output`.
        u : ndarray, (N, n_u)
            The output at this sample (the applied control).

        Returns
        -------
        ndarray
        """
        st, x = {**self._advance(s, x)}, np.asarray(x, float)
        if self.controller is None:
            st["u_prev"] = x[:, x.shape[1] - self.n_inputs:]
        else:
            st["u_prev"] = np.asarray(u, dtype=float).reshape(x.shape[0], self.n_inputs)
        if self._inner:
            st["ctrl"] = np.asarray(self.controller.update(
                st["ctrl"], x, st["psi_hat"], st["u_prev"],
                **({"t": t} if self.time_varying else {})), dtype=float)
        out = self.pack(st)
        self._last = out, st
        return out

    def record(self, s):
        """``{"estimates": (N, d), "alarm": (N,)}`` of a state (what ``rollout`` keeps).

        Parameters
        ----------
        s : ndarray, (N, n_s)
            State.

        Returns
        -------
        dict
        """
        a, (p, d) = self._record
        return {"estimates": np.array(s[:, p:p + d], float), "alarm": s[:, a] > 0}

