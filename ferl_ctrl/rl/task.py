"""Training tasks: a plant with its start state, reward and success test.

A :class:`Task` is what :func:`ferl_ctrl.train_policies` and the
environments of :mod:`ferl_ctrl.rl.envs` take.  Everything in it is batched
NumPy over N plants, so the same task drives one Gymnasium environment, the
vectorised environment of K lock-step agents and greedy evaluation.

The pendulum swing-up task is built by
``ferl_ctrl.models.pendulum.swingup_task()``; a task is rebuilt from its
factory (the function that made it and its keywords) when pickled, so it crosses
process and Ray boundaries without pickling CasADi objects; pickle stores the
function by reference, so nothing is imported by a string.
"""

from dataclasses import dataclass, field

import numpy as np

from .. import policy as _policy
from ..angles import wrap_angle
from ..checks import _show, finite_array, positive, positive_int
from ..checks import rng as _rng
from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..observations import cos_sin_name
from ..policy import OBSERVATIONS

__all__ = ["Task", "OBSERVATIONS", "observe", "observation_size"]

START_SEED = 0xE7A1
"""Seed of :meth:`ferl_ctrl.rl.Task.start_states`, the fixed random starts of evaluations."""


def observe(name, x):
    """Apply the named observation to plant states ``x`` (N, n_x).

    The functions are :data:`ferl_ctrl.OBSERVATIONS`, so a trained
    policy and its environment share one definition.

    Parameters
    ----------
    name : str
        A registered observation.
    x : ndarray (N, n_x)
        Plant states.

    Returns
    -------
    ndarray (N, width)

    Examples
    --------
    >>> observe("pendulum_cos_sin", np.array([[0.0, 1.0]]))
    array([[1., 0., 1.]])
    """
    return np.asarray(_policy.observe(name, np.asarray(x, dtype=float)), dtype=float)


def observation_size(name, n_states):
    """Length of the named observation of a plant with ``n_states`` states."""
    return observe(name, np.zeros((1, n_states))).shape[1]


@dataclass(eq=False)
class Task:
    """A plant, its start state, reward, horizon and success criterion.

    Parameters
    ----------
    name : str
        Task name (stored in policy metadata).
    plant : ferl_ctrl.Plant or python-control system
        The plant; its ``input_bounds`` scale normalised actions.  A
        ``ct.nlsys`` is converted by :func:`ferl_ctrl.as_plant` (a continuous
        one sampled first with :func:`ferl_ctrl.sample_system`, which gives
        the task its sample time).
    x0 : ndarray, shape (n_x,)
        Initial state of every episode (the swing-up starts hanging, θ = π).
    steps : int
        Steps per episode (400 = 20 s at 0.05 s).
    observation : str
        Name of the observation function the policy sees (see
        :data:`~ferl_ctrl.OBSERVATIONS`).
    state_cost : ndarray, shape (n_x,)
        Diagonal weights ``Q`` of the reward (angle states are wrapped).
    input_cost : ndarray, shape (n_u,)
        Diagonal weights ``R`` of the reward.
    success_tol : float
        Success when ``|x[success_state]| <= success_tol`` ...
    success_window : int
        ... over the last ``success_window`` samples of an episode.
    success_state : int
        Index of the state the success test looks at (when
        ``success_states`` is None).
    factory : tuple, optional
        ``(function, kwargs)``: a module-level function that rebuilds this
        task as ``function(**kwargs)`` (for pickling).
    target : array_like (n_x,), optional
        The goal state (zeros): the reward penalises ``x - target`` and the
        success test reads ``|x - target|`` (angle differences wrapped).
    success_states : sequence of int, optional
        Indices of the states the success test reads (all within
        ``success_tol`` of the target over the window); ``(success_state,)``
        by default.
    x0_low, x0_high : array_like (n_x,), optional
        A uniform start-state distribution (both or neither): every episode
        of training, every validation and validity-map rollout starts from a
        draw (:meth:`sample_x0`); ``x0`` is then its centre's stand-in for
        code that wants one state.  None: every episode starts at ``x0``.

    Notes
    -----
    The reward after applying :math:`u_{t-1}` from :math:`x_{t-1}` is

    .. math::

        r_t = -\\left(x_t^\\top Q\\, x_t + u_{t-1}^\\top R\\, u_{t-1}\\right)

    which for the pendulum is the paper's
    :math:`r = -(\\theta^2 + 0.1\\dot\\theta^2 + 0.0001 u_{t-1}^2)`.

    Examples
    --------
    The pendulum's swing-up task: 400 steps from hanging, success over the final
    5 s (100 samples):

    >>> import numpy as np
    >>> from ferl_ctrl.models import pendulum
    >>> task = pendulum.swingup_task(u_max=50.0)
    >>> task.steps, task.x0.tolist(), task.success_window, task.n_obs
    (400, [3.141592653589793, 0.0], 100, 3)
    >>> x = np.array([[np.pi, 0.0], [0.1, -0.2]])
    >>> task.observe(x).round(3)
    array([[-1.   ,  0.   ,  0.   ],
           [ 0.995,  0.1  , -0.2  ]])
    >>> task.reward(x, np.zeros((2, 1))).round(3)
    array([-9.87 , -0.014])
    """

    name: str
    plant: object
    x0: np.ndarray
    steps: int
    observation: str
    state_cost: np.ndarray
    input_cost: np.ndarray
    success_tol: float
    success_window: int
    success_state: int = 0
    factory: tuple = field(default=None, repr=False)
    target: np.ndarray = None
    success_states: tuple = None
    x0_low: np.ndarray = None
    x0_high: np.ndarray = None

    def __post_init__(self):
        from ..convert import as_plant

        self.plant = as_plant(self.plant, where="Task")      # converted once, here
        self.x0 = np.asarray(self.x0, dtype=float).reshape(-1)
        if self.x0.shape != (self.plant.n_states,):
            raise FerlDimension(
                f"x0 must have shape ({self.plant.n_states},), got {self.x0.shape}"
            )
        self.steps = positive_int(self.steps, "steps")
        self.success_window = positive_int(self.success_window, "success_window")
        if self.success_window > self.steps:
            raise FerlDimension(
                f"success_window ({self.success_window}) exceeds steps ({self.steps})"
            )
        self.state_cost = np.broadcast_to(np.asarray(self.state_cost, float),
                                          (self.plant.n_states,)).copy()
        self.input_cost = np.broadcast_to(np.asarray(self.input_cost, float),
                                          (self.plant.n_inputs,)).copy()
        self.n_obs = observation_size(self.observation, self.plant.n_states)
        self._wrap = np.array([n in self.plant.wrap_states for n in self.plant.state_names])
        n_x = self.plant.n_states
        self.target = np.zeros(n_x) if self.target is None else \
            finite_array(self.target, "target").reshape(-1)
        if self.target.shape != (n_x,):
            raise FerlDimension(f"target must have shape ({n_x},) {self.plant.state_names}, "
                                f"got {self.target.shape}")
        states = (self.success_state,) if self.success_states is None else self.success_states
        states = tuple(int(i) for i in np.atleast_1d(states))
        if not states or any(not 0 <= i < n_x for i in states):
            raise FerlDimension(f"success_states must be state indices in [0, {n_x}), got "
                                f"{self.success_states!r}")
        self.success_states = states
        if (self.x0_low is None) != (self.x0_high is None):
            raise FerlArgument("x0_low and x0_high go together (a uniform start box) or not "
                               "at all")
        if self.x0_low is not None:
            lo = finite_array(self.x0_low, "x0_low").reshape(-1)
            hi = finite_array(self.x0_high, "x0_high").reshape(-1)
            if lo.shape != (n_x,) or hi.shape != (n_x,) or np.any(lo > hi):
                raise FerlValueError(f"the start box must be x0_low <= x0_high, each of shape "
                                     f"({n_x},), got {_show(lo)} and {_show(hi)}")
            self.x0_low, self.x0_high = lo, hi
        if self.factory is not None and not (
                isinstance(self.factory, tuple) and len(self.factory) == 2
                and callable(self.factory[0]) and isinstance(self.factory[1], dict)):
            raise FerlArgument(f"factory must be (function, kwargs) with a module-level "
                               f"function and a dict, got {self.factory!r}")

    @classmethod
    def from_names(cls, plant, success, *, target=None, tol=0.1, window=None, steps=400,
                   x0=None, start=None, state_cost=None, input_cost=1e-4, observation=None,
                   name=None):
        """A task stated by names: no observation registry, no cost vectors by hand.

        Parameters
        ----------
        plant : ferl_ctrl.Plant or python-control system
            Converted by :func:`ferl_ctrl.as_plant`.
        success : str or sequence of str
            The state(s) the success test reads.
        target : dict, optional
            Goal value of states by name (0 for the others).
        tol : float, optional
            Success when every ``success`` state is within ``tol`` of its
            target (angles wrapped) ...
        window : int, optional
            ... over the last ``window`` samples (a quarter of ``steps``).
        steps : int, optional
            Samples per episode.
        x0 : dict, optional
            The start state by name (0 for the others).
        start : dict, optional
            A start-state distribution: ``{state: (low, high)}`` uniform per
            state (the others at ``x0``); training, validation and validity
            maps then start from draws.
        state_cost : dict, optional
            Diagonal weights of ``(x - target)`` by state name: 1 for the
            ``success`` states and 0.1 for the others by default.
        input_cost : float or dict, optional
            Weight of every input, or by input name.
        observation : str, optional
            A registered observation; by default the states with every angle
            state (the plant's ``wrap_states``) as (cos, sin)
            (:func:`ferl_ctrl.observations.cos_sin_name`), needing no registry.
        name : str, optional
            Task name (``"<plant>-task"``).

        Returns
        -------
        Task

        Examples
        --------
        The pendulum's swing-up, from names:

        >>> from ferl_ctrl.models import pendulum
        >>> task = Task.from_names(pendulum.plant(u_max=50.0), "theta", x0={"theta": np.pi},
        ...                        window=100, state_cost={"theta": 1.0, "omega": 0.1})
        >>> task.observation, task.n_obs, task.state_cost.tolist(), task.success_states
        ('cos_sin[0]', 3, [1.0, 0.1], (0,))
        >>> rand = Task.from_names(pendulum.plant(), "theta", start={"theta": (-np.pi, np.pi)})
        >>> rand.random_start, rand.sample_x0(2, 0).shape
        (True, (2, 2))
        """
        from ..convert import as_plant

        plant = as_plant(plant, where="Task.from_names")
        xs, us = list(plant.state_names), list(plant.input_names)

        def by_name(values, names, what, default):
            out = np.full(len(names), float(default))
            if values is None:
                return out
            if not isinstance(values, dict):
                raise FerlArgument(f"{what} must be a dict name -> value, got {_show(values)}")
            unknown = sorted(set(values) - set(names))
            if unknown:
                raise FerlDimension(f"{what} names {unknown} are not among {names}")
            for k, v in values.items():
                out[names.index(k)] = float(finite_array(v, f"{what}[{k!r}]"))
            return out

        succ = [success] if isinstance(success, str) else list(success)
        bad = [n for n in succ if n not in xs]
        if not succ or bad:
            raise FerlDimension(f"success states {bad or succ} must be state names of "
                                f"{plant.name}: {xs}")
        steps = positive_int(steps, "steps")
        tol = positive(tol, "tol")
        window = max(1, steps // 4) if window is None else positive_int(window, "window")
        base = by_name(x0, xs, "x0", 0.0)
        cost = by_name(state_cost, xs, "state_cost", 0.1) if state_cost is not None else \
            np.array([1.0 if n in succ else 0.1 for n in xs])
        rcost = by_name(input_cost, us, "input_cost", 0.0) if isinstance(input_cost, dict) \
            else np.full(len(us), positive(input_cost, "input_cost", strict=False))
        lo = hi = None
        if start is not None:
            if not isinstance(start, dict):
                raise FerlArgument(f"start must be a dict state -> (low, high), got "
                                   f"{_show(start)}")
            lo, hi = base.copy(), base.copy()
            for k, v in start.items():
                if k not in xs:
                    raise FerlDimension(f"start names {k!r} is not among {xs}")
                try:
                    lo[xs.index(k)], hi[xs.index(k)] = (float(b) for b in v)
                except (TypeError, ValueError):
                    raise FerlArgument(f"start[{k!r}] must be (low, high), got "
                                       f"{_show(v)}") from None
            base = 0.5 * (lo + hi)
        obs = observation if observation is not None else \
            cos_sin_name([xs.index(n) for n in plant.wrap_states])
        return cls(name or f"{plant.name}-task", plant, base, steps, obs, cost, rcost, tol,
                   window, success_states=tuple(xs.index(n) for n in succ),
                   target=by_name(target, xs, "target", 0.0), x0_low=lo, x0_high=hi)

    def __reduce__(self):
        if self.factory is None:
            raise FerlArgument(
                f"task {self.name!r} has no factory (function, kwargs) and cannot "
                "be sent to another process"
            )
        return (_rebuild, self.factory)

    @property
    def u_max(self):
        """Upper input bounds (n_u,), the scale of normalised actions."""
        return self.plant.input_bounds[1].copy()

    @property
    def dt(self):
        """Sample time of the task (the plant's)."""
        return self.plant.dt

    @property
    def random_start(self):
        """Whether episodes start from a distribution (``x0_low``, ``x0_high``)."""
        return self.x0_low is not None

    def sample_x0(self, n, rng=None):
        """``n`` start states (n, n_x): uniform draws from the start box, else ``x0`` repeated.

        Parameters
        ----------
        n : int
        rng : None, int, numpy Generator or SeedSequence, optional
        """
        n = positive_int(n, "n")
        if not self.random_start:
            return np.repeat(self.x0[None], n, axis=0)
        return _rng(rng, "rng").uniform(self.x0_low, self.x0_high, (n, self.plant.n_states))

    def start_states(self, n, seed=START_SEED):
        """The fixed starts (n, n_x) of evaluations: :meth:`sample_x0` with a fixed seed."""
        return self.sample_x0(n, np.random.default_rng(seed))

    def observe(self, x):
        """Observation of states ``x`` (N, n_x) -> (N, n_obs)."""
        return observe(self.observation, x)

    def wrapped(self, x):
        """States with the angle states wrapped to [-pi, pi) (:meth:`ferl_ctrl.Plant.wrap`)."""
        return self.plant.wrap(x)

    def reward(self, x_next, u):
        """Reward (N,) after applying physical input ``u`` (N, n_u) and reaching ``x_next``."""
        xw = self.wrapped(np.asarray(x_next, dtype=float) - self.target)
        return -(xw**2 @ self.state_cost + np.asarray(u) ** 2 @ self.input_cost)

    def final_offset(self, states, window=None):
        """Largest ``|x[s] - target[s]|`` over the success window and states, (N,).

        The success test is ``final_offset(states) <= success_tol``; the offset
        itself measures how precisely a policy holds the goal (NaN states give
        ``inf``).  ``window`` (samples) replaces ``success_window``: a longer one
        asks for an earlier arrival (``success_margin`` of
        :class:`~ferl_ctrl.rl.DDPGConfig`).
        """
        window = self.success_window if window is None else \
            positive_int(window, "window")
        idx = list(self.success_states)
        s = np.asarray(states, dtype=float)[:, -window:, idx] - self.target[idx]
        ang = self._wrap[idx]
        if ang.any():
            s[..., ang] = wrap_angle(s[..., ang])
        return np.nan_to_num(np.abs(s).max(axis=(1, 2)), nan=np.inf)

    def success(self, states):
        """Success of trajectories ``states`` (N, T+1, n_x) -> bool (N,)."""
        return self.final_offset(states) <= self.success_tol


def _rebuild(function, kwargs):
    return function(**kwargs)
