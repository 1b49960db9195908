"""Batched closed-loop simulation of N plants: :func:`~ferl_ctrl.rollout`.

``ct.input_output_response`` advances one trajectory in Python; the paper's
statistics need thousands.  :func:`~ferl_ctrl.rollout` advances N plants at once with the
vectorised step generated from the plant's CasADi model, calling the controller
once per sample on all N states.  A test shows both front ends give the same
trajectory.  Its step, :class:`~ferl_ctrl.sim.Stepper`, is the one the environments,
the trainers and the swing-up oracle's planner use too.

The loop, at sample k (time :math:`t_k = k\\,dt`), is

.. math::

    \\psi_k = \\text{schedule}(t_k), \\quad
    u_k = \\text{controller}(x_k + v_k, \\psi_k), \\quad
    x_{k+1} = F(x_k, u_k, \\psi_k)

with zero-order hold on :math:`u` and :math:`\\psi` and optional measurement
noise :math:`v_k`.
"""

from dataclasses import dataclass, field

import numpy as np

from .checks import _show, batch, finite_array, positive_int, real_check
from .checks import rng as _rng
from .controller import is_stateful
from .convert import as_plant
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .plant import Plant
from .schedule import compile_schedule, evaluate_schedule

__all__ = ["RolloutResult", "rollout", "Stepper", "RUNAWAY_LIMIT", "RK4_FAR"]

RUNAWAY_LIMIT = 1e10
"""A state component beyond this magnitude (in the plant's units) has run away: no
physical plant of the library gets there (a pendulum at 10^10 rad/s), only an
integration that diverged (a tiny mass under a large gain);
:func:`ferl_ctrl.rollout` ends that episode as it ends one leaving the model's valid
region (``terminated``)."""

RK4_FAR = 10.0
"""Largest :math:`|\\lambda| h` :func:`ferl_ctrl.rollout` accepts, with :math:`\\lambda`
the fastest eigenvalue of the plant's Jacobian at the start and :math:`h` = dt /
substeps.  RK4 is stable up to about 2.8 (on the real and the imaginary axis); at 10 a
stable mode is amplified about 290-fold per substep, so the result would be numerical
divergence, not the plant."""


def _index(name, names, what):
    if name not in names:
        raise FerlValueError(f"unknown {what} name {name!r}; accepted: {list(names)}")
    return names.index(name)


@dataclass
class RolloutResult:
    """Trajectories of a batched closed loop.

    The arrays are batch-first, ``(N, time, n)`` (plants, samples, signals), so
    ``res.states[i]`` is plant ``i``'s trajectory.  python-control orders one
    response ``(n, time)``: :meth:`to_response` gives plant ``i`` as a
    ``ct.TimeResponseData`` (``.time``, ``.outputs``, ``.states``,
    ``.inputs`` in that order, ``.plot()``), as ``ct.input_output_response``
    returns it.

    Attributes
    ----------
    time : ndarray, shape (T+1,)
    states : ndarray, shape (N, T+1, n_x)
        True plant states.  After a plant leaves its model's valid region the
        remaining states are NaN (see ``terminated``).
    actions : ndarray, shape (N, T, n_u)
        Controller outputs (before the plant's own saturation).
    params : ndarray, shape (N, T+1, d)
        Parameters in force at each sample (columns ``param_names``).
    terminated : ndarray of int, shape (N,)
        Sample at which a plant left its valid region (or its state ran away
        beyond ``ferl_ctrl.sim.RUNAWAY_LIMIT`` (1e10)), or -1.
    measurements : ndarray or None
        What the controller saw, when measurement noise was added.
    state_names, input_names, param_names : tuple of str
    extra : dict
        Per-sample arrays ``(N, T, ...)`` a stateful controller's ``record``
        reads off its state after each sample (e.g. ``extra["estimates"]`` of
        :class:`~ferl_ctrl.EstimatorInTheLoop`), and any a front end attaches.

    Examples
    --------
    Two pendulums swung up by the model-based law for 20 s (400 samples):

    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> res = fc.rollout(pendulum.plant(u_max=50.0), fc.EnergySwingUp(u_max=50.0),
    ...                  [[7.0, 1.0], [6.0, 2.5]], [np.pi, 0.0], 400)
    >>> res.n, res.states.shape, res.actions.shape, res.state("theta").shape
    (2, (2, 401, 2), (2, 400, 1), (2, 401))
    >>> res.param("m")[:, 0], res.terminated, fc.swingup_success(res)
    (array([1. , 2.5]), array([-1, -1]), array([ True,  True]))
    >>> sorted(res.trajectory(1))
    ['l', 'm', 'omega', 'theta', 'time', 'u']

    The python-control view of plant 1, signals first:

    >>> resp = res.to_response(1)
    >>> resp.time.shape, resp.outputs.shape, resp.states.shape, resp.inputs.shape
    ((401,), (2, 401), (2, 401), (1, 401))
    """

    time: np.ndarray
    states: np.ndarray
    actions: np.ndarray
    params: np.ndarray
    terminated: np.ndarray
    state_names: tuple
    input_names: tuple
    param_names: tuple
    measurements: np.ndarray = None
    extra: dict = field(default_factory=dict)

    @property
    def n(self):
        """Number of plants N."""
        return self.states.shape[0]

    def state(self, name):
        """Trajectory of one named state, shape (N, T+1)."""
        return self.states[:, :, _index(name, self.state_names, "state")]

    def param(self, name):
        """Trajectory of one named parameter, shape (N, T+1)."""
        return self.params[:, :, _index(name, self.param_names, "parameter")]

    def trajectory(self, i=0):
        """Dict of named 1-D arrays for plant ``i`` (time, states, inputs, params).

        Inputs have one sample fewer than states; they are padded with NaN at
        the end so every column has length T+1.
        """
        i = self._plant_index(i)
        out = {"time": self.time}
        for j, n in enumerate(self.state_names):
            out[n] = self.states[i, :, j]
        for j, n in enumerate(self.input_names):
            out[n] = np.append(self.actions[i, :, j], np.nan)
        for j, n in enumerate(self.param_names):
            out[n] = self.params[i, :, j]
        return out

    def _plant_index(self, i):
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) or \
                not -self.n <= i < self.n:
            raise FerlValueError(f"plant index i must be an integer in [0, {self.n}) (the "
                                 f"rollout has {self.n} plants), got {i!r}")
        return int(i) % self.n

    def to_pandas(self, i=0):
        """Plant ``i`` as a ``pandas.DataFrame`` indexed by time.

        Columns are :meth:`trajectory`'s (states, inputs padded with NaN,
        parameters).  Needs pandas: ``pip install "ferl_ctrl[pandas]"``.
        """
        from .exceptions import require

        i = self._plant_index(i)
        pd = require("pandas", "pandas")
        return pd.DataFrame(self.trajectory(i)).set_index("time")

    def to_response(self, i=0):
        """Plant ``i`` as a ``ct.TimeResponseData`` (python-control's response).

        The response of the closed loop as python-control reports it:
        ``time``; ``outputs`` and ``states`` the plant states (labels
        ``state_names``); ``inputs`` the actions (labels
        ``input_names``), one sample fewer than the states, padded with
        NaN at the final time; ``params`` the parameters in force at t = 0
        (the whole schedule is in :meth:`trajectory`).  So ``.plot()`` and
        ``.to_pandas()`` (pandas needed) work as for
        ``ct.input_output_response``.

        Parameters
        ----------
        i : int, optional
            Which plant of the batch.

        Returns
        -------
        control.TimeResponseData

        Examples
        --------
        >>> import numpy as np, ferl_ctrl as fc
        >>> from ferl_ctrl.models import pendulum
        >>> res = fc.rollout(pendulum.plant(), lambda x, psi: (-x @ [300.0, 150.0])[:, None],
        ...                  [[7.0, 1.0], [6.0, 2.0]], [0.2, 0.0], steps=100)
        >>> resp = res.to_response(1)
        >>> resp.output_labels, resp.input_labels, resp.outputs.shape, resp.params
        (['theta', 'omega'], ['u'], (2, 101), {'l': 6.0, 'm': 2.0})
        >>> bool(np.array_equal(resp.states.T, res.states[1]))
        True
        """
        import control as ct

        i = self._plant_index(i)
        states = self.states[i].T
        inputs = np.concatenate([self.actions[i].T, np.full((len(self.input_names), 1), np.nan)],
                                axis=1)
        params = dict(zip(self.param_names, self.params[i, 0].tolist()))
        return ct.TimeResponseData(self.time, states.copy(), states=states.copy(), inputs=inputs,
                                   output_labels=list(self.state_names),
                                   state_labels=list(self.state_names),
                                   input_labels=list(self.input_names),
                                   sysname=f"rollout[{i}]", params=params)


class Stepper:
    """N plants advanced together under zero-order-held actions.

    The one closed-loop step of the library: :func:`~ferl_ctrl.rollout`, the
    environments and trainers of :mod:`ferl_ctrl.rl` and the swing-up oracle's
    planner advance their plants here; what they do with the states (the
    controller contract, rewards, exploration, scores) stays with them.
    :meth:`step` holds ``u`` over ``dt`` on all N plants in one batched call of
    the plant's generated step, wraps the angle states of the result (as an
    encoder reads them) and moves the parameters to the schedule's value.

    Parameters
    ----------
    plant : ferl_ctrl.Plant
    x0 : array_like, (n_x,) or (N, n_x)
    params : dict or array_like
        Parameters at t = 0: one vector for all plants or one row per plant.
    dt : float, optional
        Sample time (``plant.dt`` by default).
    schedule : dict or callable, optional
        Time-varying parameters (see :func:`~ferl_ctrl.schedule.evaluate_schedule`).
    terminate : bool, optional
        End a plant's episode when it leaves the model's valid region or runs
        away beyond ``RUNAWAY_LIMIT`` (``x0`` must be valid): its later states
        are NaN and ``x`` keeps its initial state as a finite placeholder.
        ``False`` steps every plant on, as the environments and the trainers'
        greedy evaluations do (the committed banks were trained so).
    backend : str, optional
        Plant stepping backend (see :meth:`ferl_ctrl.Plant.step`).

    Attributes
    ----------
    x, psi : ndarray, shapes (N, n_x) and (N, d)
        States and parameters at the current sample ``k`` (samples taken).
    alive, terminated : ndarray, shape (N,)
        Plants still running; the sample at which each ended, or -1.

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> loop = Stepper(pendulum.plant(), [0.2, 0.0], [[7.0, 1.0], [6.0, 2.0]])
    >>> states, cost = loop.run(lambda x, psi: -x @ [[300.0], [150.0]], 10,
    ...                         reward=lambda x, u: x[:, 0] ** 2)
    >>> states.shape, cost.shape, loop.k, loop.terminated.tolist()
    ((2, 11, 2), (2,), 10, [-1, -1])
    >>> loop.step(np.zeros((2, 1))).shape, loop.k
    ((2, 2), 11)
    """

    def __init__(self, plant, x0, params, dt=None, *, schedule=None, terminate=True,
                 backend="numpy"):
        if not isinstance(plant, Plant):
            raise FerlArgument(f"plant must be a ferl_ctrl.Plant (fc.as_plant converts python-"
                               f"control systems), got {type(plant).__name__}")
        self.plant, self.dt = plant, plant._sample_time(dt)
        self.terminate, self.backend = bool(terminate), backend
        xb, _ = batch(x0, plant.n_states, "x0")
        pb = plant.param_array(params)
        n = max(xb.shape[0], pb.shape[0])
        for arr, what in ((xb, "x0"), (pb, "params")):
            if arr.shape[0] not in (1, n):
                raise FerlDimension(f"x0 has {xb.shape[0]} rows and params {pb.shape[0]}; they "
                                    f"must match (or one of them be a single row), {what} is off")
        self.x = self._x0 = np.repeat(xb, n, axis=0) if xb.shape[0] == 1 else xb.copy()
        self._base = np.repeat(pb, n, axis=0) if pb.shape[0] == 1 else pb
        self._schedule = compile_schedule(schedule, plant.param_names, self._base)
        self.psi = evaluate_schedule(self._schedule, 0.0, self._base)
        self.k = 0
        self.alive = np.atleast_1d(plant.is_valid(self.x)) if self.terminate else np.ones(n, bool)
        self.terminated = np.full(n, -1, dtype=int)
        if not np.all(self.alive):
            raise FerlValueError(f"x0 rows {np.flatnonzero(~self.alive)[:5].tolist()} lie "
                                 f"outside the valid region of {plant.name}")

    def step(self, u):
        """Hold ``u`` (N, n_u) over one sample; returns the new states (N, n_x).

        Rows of plants that have ended (``terminate``) are NaN in the result.
        """
        x_next = self.plant._step_batch(self.x, u, self.psi, self.dt, self.backend)
        self.k += 1
        self.psi = evaluate_schedule(self._schedule, self.k * self.dt, self._base)
        if not self.terminate:
            self.x = x_next
            return x_next
        ok = np.atleast_1d(self.plant.is_valid(x_next))
        with np.errstate(invalid="ignore"):
            ok &= np.all(np.abs(x_next) <= RUNAWAY_LIMIT, axis=1)        # ran away: diverged
        self.terminated[self.alive & ~ok] = self.k
        self.alive = self.alive & ok
        x_next[~self.alive] = np.nan
        self.x = np.where(self.alive[:, None], x_next, self._x0)         # finite placeholder
        return x_next

    def run(self, policy, steps, reward=None):
        """Close the loop with a static map ``policy(x, psi) -> u`` for ``steps`` samples.

        Returns the states (N, steps + 1, n_x) from the current sample on
        and, with ``reward(x_next, u) -> (N,)``, the sum of the rewards (N,).
        """
        if not callable(policy) or not (reward is None or callable(reward)):
            raise FerlArgument(f"policy (x, psi) -> u and reward (x_next, u) -> r must be "
                               f"callables, got {_show(policy)} and {_show(reward)}")
        states = np.empty((len(self.x), positive_int(steps, "steps") + 1, self.plant.n_states))
        states[:, 0] = self.x
        total = None if reward is None else np.zeros(len(self.x))
        for j in range(1, steps + 1):
            u = policy(self.x, self.psi)
            states[:, j] = x = self.step(u)
            if total is not None:
                total += reward(x, u)
        return states if total is None else (states, total)


def _check_dt(plant, dt, x, psi):
    """Refuse a ``dt`` far outside RK4's stability region at the start (:data:`RK4_FAR`)."""
    if plant.discrete:                       # a sampled map: no integrator to check
        return
    rows = np.unique(np.concatenate([x, psi], axis=1), axis=0)
    n_x = plant.n_states
    try:
        jac = plant._jacobian_functions()["rhs"]
        A = np.array(jac(rows[:, :n_x].T, np.zeros((plant.n_inputs, len(rows))),
                         rows[:, n_x:].T)[0])
        A = A.reshape(n_x, len(rows), n_x).transpose(1, 0, 2)
        with np.errstate(all="ignore"):
            lam = np.abs(np.linalg.eigvals(A[np.all(np.isfinite(A), axis=(1, 2))]))
    except (RuntimeError, np.linalg.LinAlgError, ValueError):   # pragma: no cover
        return
    if lam.size == 0 or not np.isfinite(lam).any():
        return
    fastest = float(np.nanmax(np.where(np.isfinite(lam), lam, np.nan)))
    h = dt / plant.substeps
    if fastest * h > RK4_FAR:
        raise FerlValueError(
            f"dt = {dt:g} s is far outside the stability region of the RK4 integrator for "
            f"{plant.name}: its fastest mode |lambda| = {fastest:.3g} 1/s times the substep "
            f"dt/{plant.substeps} = {h:.3g} s is {fastest * h:.3g} (RK4 is stable up to about "
            f"2.8); accepted: dt <= {RK4_FAR * plant.substeps / fastest:.3g} s for these "
            f"plants (the plant's own dt is {plant.dt:g} s)")


def _steps_of(steps, T, dt):
    """The number of samples from ``steps=`` or python-control's time vector ``T=``."""
    if T is None:
        if steps is None:
            raise FerlArgument("rollout needs the length of the run: steps=N (samples) or "
                               "T=time vector (as ct.input_output_response), got neither")
        return positive_int(steps, "steps")
    if steps is not None:
        raise FerlArgument(f"give steps= or T=, not both (steps={steps!r}, T of "
                           f"{np.size(T)} samples)")
    if isinstance(T, (str, bytes)):
        raise FerlArgument(f"T must be a time vector (array of s), got {T!r}")
    T = finite_array(T, "T")
    if T.ndim != 1 or T.size < 2:
        raise FerlDimension(f"T must be a 1-D time vector of at least 2 samples (0, dt, ..., "
                            f"steps * dt), got {_show(T)} of shape {T.shape}")
    k = np.arange(T.size)
    tol = 1e-9 * max(dt, float(np.max(np.abs(T))))
    if abs(T[0]) > tol:
        raise FerlValueError(f"T must start at 0 (the rollout starts at t = 0), got T[0] = "
                             f"{float(T[0]):.6g}; accepted: T = np.arange(steps + 1) * {dt:g}")
    spacing = np.diff(T)
    off = np.abs(T - k * dt) > tol
    if np.any(off):
        j = int(np.flatnonzero(off)[0])
        raise FerlValueError(
            f"T must be spaced by the sample time dt = {dt:g} s, got a spacing of "
            f"{float(spacing[max(j - 1, 0)]):.6g} s (T[{j}] = {float(T[j]):.6g}, expected "
            f"{float(k[j] * dt):.6g}); accepted: T = np.arange(steps + 1) * {dt:g} (or pass "
            f"dt= for a continuous plant)")
    return int(T.size - 1)


def _trained_dt(controller):
    """The sample time a controller carries: its ``dt``, else a policy's ``metadata["dt"]``
    (the sample time it was trained at), else None."""
    dt = getattr(controller, "dt", None)
    if dt is None:
        meta = getattr(controller, "metadata", None)
        dt = meta.get("dt") if isinstance(meta, dict) else None
    return dt


def rollout(plant, controller, params, x0, steps=None, dt=None, schedule=None, noise_std=None,
            seed=None, backend="numpy", T=None, **kwargs):
    """Simulate N closed loops at once with zero-order hold.

    Parameters
    ----------
    plant : ferl_ctrl.Plant or python-control system
        A plant, or anything :func:`ferl_ctrl.as_plant` converts (a ``ct.nlsys``,
        continuous or discrete, a ``ct.StateSpace``, ``fc.sample_system(...)``),
        converted once here; a continuous system is stepped at ``dt`` (else the
        controller's ``dt``) by RK4, a discrete one at its own sample time.
    controller : static map or stateful controller
        The contract of :mod:`ferl_ctrl.controller`: ``controller(x, psi) ->
        u`` with ``x`` the (measured) plant states (N, n_x) and ``psi`` the
        parameters (N, d) in ``plant.param_names`` order, returning (N, n_u)
        (or (N,) when n_u = 1); or an object with ``initial_state(n, x0,
        psi0)``, ``output(s, x, psi)`` and ``update(s, x, psi, u)``, whose
        state ``s`` the rollout carries; if it also has ``record(s) -> {name:
        (N, ...) array}``, those are kept after every sample in
        ``res.extra[name]`` (N, T, ...).  A callable with a ``reset(x0,
        psi0)`` method has it called first (controllers that keep state
        inside, such as the ensemble's agreement log).
    params : dict or array_like
        Parameters at t = 0: one vector for all plants or one row per plant.
    x0 : array_like, (n_x,) or (N, n_x)
        Initial states.
    steps : int, optional
        Number of samples (the run lasts ``steps * dt``).  Give ``steps`` or ``T``.
    dt : float, optional
        Sample time (``plant.dt`` by default).  A ``dt`` far outside the RK4
        integrator's stability region for the plant (``ferl_ctrl.sim.RK4_FAR`` = 10, from the
        Jacobian's eigenvalues at ``x0``, zero input and the initial
        parameters) is refused.
    schedule : dict or callable, optional
        Time-varying parameters (see :func:`~ferl_ctrl.schedule.evaluate_schedule`), e.g.
        ``{"m": [(2.0, 3.0)]}`` steps the mass to 3 kg at t = 2 s.
    noise_std : array_like, optional
        Standard deviation of Gaussian measurement noise per state; the
        controller sees the noisy state.
    seed : None, int >= 0, numpy Generator or SeedSequence, optional
        Seed of the measurement noise.
    backend : str, optional
        Plant stepping backend (see :meth:`ferl_ctrl.Plant.step`).
    T : array_like, optional
        Time vector, as ``ct.input_output_response``: ``0, dt, ..., steps * dt``
        (``np.arange(steps + 1) * dt``), spaced by the sample time ``dt``
        (the plant's unless given).  The same run as ``steps=len(T) - 1``, bit
        for bit; ``res.time`` is ``k * dt``.  A ``T`` that does not start at 0
        or is spaced otherwise is refused.

    Returns
    -------
    RolloutResult
        Batch arrays ``(N, time, n)``; :meth:`RolloutResult.to_response` gives
        one plant as python-control's ``ct.TimeResponseData`` (``(n, time)``).
        A plant whose state leaves the model's valid region, or runs away
        beyond ``ferl_ctrl.sim.RUNAWAY_LIMIT`` = 1e10 (an integration that diverged), ends its
        episode there (``terminated``; its later states are NaN).

    Raises
    ------
    FerlValueError
        A ``dt`` far outside RK4's stability region for the plant, ``x0``
        outside the valid region, non-finite controller actions, bad sizes, a
        ``T`` not starting at 0 or not spaced by ``dt``.
    FerlArgument
        Neither ``steps`` nor ``T``, or both.

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> res = fc.rollout(plant, lambda x, psi: (-x @ [300.0, 150.0])[:, None],
    ...                  {"l": 7.0, "m": 1.0}, [0.2, 0.0], steps=200)
    >>> res.states.shape, bool(abs(res.states[0, -1, 0]) < 1e-3)
    ((1, 201, 2), True)

    With python-control's time vector, and one plant's response in its ``(n, time)`` order:

    >>> T = np.arange(201) * plant.dt                  # 0 to 10 s
    >>> resp = fc.rollout(plant, lambda x, psi: (-x @ [300.0, 150.0])[:, None],
    ...                   {"l": 7.0, "m": 1.0}, [0.2, 0.0], T=T).to_response()
    >>> resp.time.shape, resp.outputs.shape, bool(np.array_equal(resp.states.T, res.states[0]))
    ((201,), (2, 201), True)
    >>> fc.rollout(plant, lambda x, psi: 0 * x[:, :1], {"l": 7.0, "m": 1.0}, [0.2, 0.0],
    ...            T=np.linspace(0, 10, 101))
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: T must be spaced by the sample time dt = 0.05 s, ...
    """
    if kwargs:
        raise FerlArgument(f"rollout() got unknown keyword(s) {sorted(kwargs)!r}")
    plant = as_plant(plant, where="rollout", dt=dt if dt is not None else
                     _trained_dt(controller),
                     param_names=getattr(controller, "param_names", None))
    if not (callable(controller) or is_stateful(controller)):
        raise FerlArgument(
            f"controller must be callable (x, psi) -> u or a stateful controller "
            f"(initial_state, output, update), got {type(controller).__name__}"
        )
    dt = plant._sample_time(dt)
    steps = _steps_of(steps, T, dt)
    loop = Stepper(plant, x0, params, dt, schedule=schedule, backend=backend)
    if noise_std is not None:
        noise_std = finite_array(noise_std, "noise_std")
        if noise_std.ndim > 1 or noise_std.size not in (1, plant.n_states):
            raise FerlDimension(
                f"noise_std must be a scalar or one value per state ({plant.n_states},) "
                f"{plant.state_names}, got {_show(noise_std)} of shape {noise_std.shape}"
            )
        noise_std = np.broadcast_to(noise_std.reshape(-1), (plant.n_states,))
        if np.any(noise_std < 0):
            raise FerlValueError(f"noise_std must be finite and >= 0, got {_show(noise_std)}")
    rng = _rng(seed)

    n, n_x, n_u, d = len(loop.x), plant.n_states, plant.n_inputs, plant.n_params
    time = np.arange(steps + 1) * dt
    states = np.full((n, steps + 1, n_x), np.nan)
    actions = np.full((n, steps, n_u), np.nan)
    params_t = np.empty((n, steps + 1, d))
    meas = None if noise_std is None else np.full((n, steps + 1, n_x), np.nan)
    _check_dt(plant, dt, loop.x, loop.psi)
    stateful = is_stateful(controller)
    timed = bool(getattr(controller, "time_varying", False))
    record = getattr(controller, "record", None) if stateful else None
    kept = {}
    if stateful:
        cstate = np.asarray(controller.initial_state(n, loop.x, loop.psi), dtype=float)
    elif hasattr(controller, "reset"):
        controller.reset(loop.x, loop.psi)
    states[:, 0] = loop.x
    params_t[:, 0] = loop.psi
    for k in range(steps):
        x, psi = loop.x, loop.psi
        y = x if noise_std is None else x + rng.standard_normal(x.shape) * noise_std
        if meas is not None:
            meas[:, k] = y
        at = {"t": float(time[k])} if timed else {}
        u = controller.output(cstate, y, psi, **at) if stateful else controller(y, psi, **at)
        if getattr(u, "dtype", None) is None or u.dtype.kind not in "fiu":
            real_check(u, "controller output")
        try:
            u = np.asarray(u, dtype=float)
        except (TypeError, ValueError) as err:
            raise FerlArgument(f"controller must return numbers (N, {n_u}), got "
                               f"{_show(u)}") from err
        if u.ndim == 1 and n_u == 1 and u.shape[0] == n:
            u = u[:, None]
        if u.shape != (n, n_u):
            raise FerlDimension(
                f"controller returned shape {u.shape}; expected ({n}, {n_u}) "
                f"(N plants x inputs {plant.input_names})"
            )
        bad = ~np.isfinite(u).all(axis=1) & loop.alive
        if np.any(bad):
            raise FerlValueError(
                f"controller returned non-finite actions at t = {time[k]:g} s for plants "
                f"{np.flatnonzero(bad)[:5].tolist()}: {_show(u[bad][:1])}"
            )
        actions[:, k] = u
        if stateful:
            cstate = np.asarray(controller.update(cstate, y, psi, u, **at), dtype=float)
            if record is not None:
                for key, v in record(cstate).items():
                    kept.setdefault(key, []).append(v)
        states[:, k + 1] = loop.step(np.nan_to_num(u))
        params_t[:, k + 1] = loop.psi
    if meas is not None:
        meas[:, steps] = loop.x + rng.standard_normal(loop.x.shape) * noise_std
    return RolloutResult(time, states, actions, params_t, loop.terminated,
                         plant.state_names, plant.input_names, plant.param_names, meas,
                         {k: np.stack(v, axis=1) for k, v in kept.items()})
