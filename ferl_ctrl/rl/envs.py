"""Gymnasium environments built from a :class:`~ferl_ctrl.rl.Task`.

* :class:`PlantEnv` — one plant, the standard ``gymnasium.Env`` API
  (``check_env`` passes with no warnings);
* :class:`VecPlantEnv` — K plants with different parameters stepped in one
  batched call of the plant's generated NumPy step, a Gymnasium
  ``VectorEnv`` (the trainers use its raw batch methods).

Actions are normalised to [-1, 1] and scaled to the plant's input bounds
inside; the reward is the task's (paper: :math:`r = -(\\theta^2 +
0.1\\dot\\theta^2 + 0.0001 u_{t-1}^2)`); episodes are truncated (never
terminated) after ``task.steps`` steps.  Plant parameters and the exact initial
state are set at construction and in ``reset(options={"params": ...,
"x0": ...})``; with ``space=`` a ``ParameterSpace``, parameters are drawn
uniformly at every reset from the seeded generator (domain randomisation).
"""

import gymnasium as gym
import numpy as np

from ..checks import _show, batch
from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..params import ParameterSpace
from ..sim import Stepper

__all__ = ["PlantEnv", "VecPlantEnv", "make_env"]

_BIG = 1e6
"""Observation-space bound (finite, so check_env has no warning); observations are clipped."""


def _check_space(task, space):
    """``space`` (domain randomisation) must be a ParameterSpace over the plant's parameters."""
    if not isinstance(space, ParameterSpace):
        raise FerlArgument(f"space must be a ParameterSpace, got {type(space).__name__}")
    if space.names != task.plant.param_names:
        raise FerlDimension(f"space names {space.names} must be the plant's "
                            f"{task.plant.param_names}")


def _params_row(task, params):
    return task.plant.param_array(params)[0]


class PlantEnv(gym.Env):
    """One plant of a task as a Gymnasium environment.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
        E.g. ``pendulum.swingup_task()``.
    params : dict or array_like, optional
        Plant parameters (the plant's defaults when omitted).
    x0 : array_like, optional
        Initial state (``task.x0`` by default).
    space : ParameterSpace, optional
        Draw the parameters uniformly from this box at every reset instead.
    render_mode : None
        No rendering is offered.

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> env = PlantEnv(pendulum.swingup_task(), params={"l": 7.0, "m": 1.0})
    >>> obs, info = env.reset(seed=0)
    >>> obs.round(3), info["params"]
    (array([-1.,  0.,  0.], dtype=float32), {'l': 7.0, 'm': 1.0})
    >>> obs, r, terminated, truncated, info = env.step(np.array([1.0], np.float32))
    >>> round(float(r), 3), terminated, truncated
    (-9.955, False, False)
    """

    metadata = {"render_modes": []}

    def __init__(self, task, params=None, x0=None, space=None, render_mode=None):
        if render_mode is not None:
            raise FerlArgument(f"render_mode must be None (no rendering), got {render_mode!r}")
        if space is not None:
            _check_space(task, space)
        self.task = task
        self.render_mode = None
        self.space = space
        self._params = _params_row(task, params)
        self._x0 = task.x0.copy() if x0 is None else batch(x0, task.plant.n_states, "x0")[0][0]
        self._draw_x0 = x0 is None and task.random_start    # the task's start distribution
        n_u = task.plant.n_inputs
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n_u,), np.float32)
        self.observation_space = gym.spaces.Box(-_BIG, _BIG, (task.n_obs,), np.float32)
        self._loop = Stepper(task.plant, self._x0, self._params, task.dt, terminate=False)

    @property
    def params(self):
        """Current plant parameters as a dict."""
        return dict(zip(self.task.plant.param_names, self._params.tolist()))

    @property
    def state(self):
        """Current plant state (a copy)."""
        return self._loop.x[0].copy()

    def _obs(self):
        return np.clip(self.task.observe(self._loop.x)[0], -_BIG, _BIG).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        """Start an episode; ``options`` may hold ``params`` and ``x0``."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"params", "x0"})
        if unknown:
            raise FerlArgument(f"reset options {unknown} unknown; accepted: ['params', 'x0']")
        if "params" in options:
            self._params = _params_row(self.task, options["params"])
        elif self.space is not None:
            self._params = self.space.sample(1, seed=self.np_random)[0]
        if "x0" in options:
            self._x0 = batch(options["x0"], self.task.plant.n_states, "x0")[0][0]
        elif self._draw_x0:
            self._x0 = self.task.sample_x0(1, self.np_random)[0]
        self._loop = Stepper(self.task.plant, self._x0, self._params, self.task.dt,
                             terminate=False)
        return self._obs(), {"params": self.params}

    def step(self, action):
        """Apply a normalised action in [-1, 1]; returns the Gymnasium 5-tuple."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise FerlDimension(
                f"action must be finite with shape {self.action_space.shape}, got {_show(a)}"
            )
        u = np.clip(a, -1.0, 1.0) * self.task.u_max
        x_next = self._loop.step(u[None])[0]
        reward = float(self.task.reward(x_next[None], u[None])[0])
        truncated = self._loop.k >= self.task.steps
        return self._obs(), reward, False, truncated, {"u": u}


class VecPlantEnv(gym.vector.VectorEnv):
    """K plants with their own parameters, stepped in one batched call.

    A Gymnasium vector environment (:class:`gymnasium.vector.VectorEnv`):
    ``reset(seed=, options=)`` returns ``(obs, info)`` and ``step(actions)``
    the 5-tuple of ``(K, ...)`` arrays, with float32 observations clipped as
    :class:`PlantEnv`'s, next-step autoreset (the step after a truncation
    starts new episodes and ignores its actions) and ``single_*`` / batched
    spaces.  Each of the K environments equals a :class:`PlantEnv` with its
    row of parameters.

    The lock-step trainers use the raw batch methods :meth:`reset_batch` and
    :meth:`step_batch` instead (float64, no clipping, no autoreset: all K
    episodes have the task's fixed length and are reset together).

    With ``space=`` (domain randomisation) every Gymnasium reset, the
    autoreset included, draws K new rows of parameters uniformly from the
    box with the environment's seeded generator (``reset(seed=...)``); an
    explicit ``options["params"]`` takes their place.  The raw
    :meth:`reset_batch` keeps the current rows unless given new ones.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
    params : array_like, shape (K, n_p) or dict, optional
        One row of parameters per plant (columns ``plant.param_names``);
        required without ``space``.
    x0 : array_like, optional
        Initial state(s), (n_x,) or (K, n_x); ``task.x0`` by default.
    space : ParameterSpace, optional
        Draw the K rows from this box at every reset instead (then give
        ``num_envs`` and no ``params``).
    num_envs : int, optional
        K with ``space`` (the number of rows of ``params`` otherwise).

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> env = VecPlantEnv(pendulum.swingup_task(), [[6.0, 0.5], [8.0, 2.5]])
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.single_action_space.shape, info["params"].tolist()
    ((2, 3), (1,), [[6.0, 0.5], [8.0, 2.5]])
    >>> obs, r, terminated, truncated, info = env.step(np.ones((2, 1), np.float32))
    >>> r.round(2), truncated
    (array([-9.95, -9.96]), array([False, False]))

    The trainers' raw loop:

    >>> obs = env.reset_batch()
    >>> obs, r, truncated = env.step_batch(np.ones((2, 1)))
    >>> obs.dtype, truncated
    (dtype('float64'), False)

    Domain randomisation: four plants drawn from the box at every reset:

    >>> dr = VecPlantEnv(pendulum.swingup_task(), space=pendulum.default_space(), num_envs=4)
    >>> _, info = dr.reset(seed=0)
    >>> info["params"].shape, bool(pendulum.default_space().contains(info["params"]).all())
    ((4, 2), True)
    """

    metadata = {"render_modes": [], "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, task, params=None, x0=None, space=None, num_envs=None):
        self.task = task
        if space is None:
            if params is None:
                raise FerlArgument("VecPlantEnv needs params (K rows) or space= with num_envs=")
            self.params = task.plant.param_array(np.asarray(params, float)
                                                 if not isinstance(params, dict) else params)
            if num_envs is not None and num_envs != self.params.shape[0]:
                raise FerlDimension(f"num_envs={num_envs!r} but params has "
                                    f"{self.params.shape[0]} rows")
        else:
            _check_space(task, space)
            if params is not None:
                raise FerlArgument("give params or space (domain randomisation), not both")
            if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                    or num_envs < 1:
                raise FerlValueError(f"space= needs num_envs, an int >= 1, got {num_envs!r}")
            self.params = np.repeat(task.plant.param_array(None), int(num_envs), axis=0)
        self.space = space
        self.num_envs = self.params.shape[0]
        self._x0 = task.x0 if x0 is None else x0
        self._draw_x0 = x0 is None and task.random_start    # the task's start distribution
        self._loop = None
        self.render_mode = None
        n_u = task.plant.n_inputs
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (n_u,), np.float32)
        self.single_observation_space = gym.spaces.Box(-_BIG, _BIG, (task.n_obs,), np.float32)
        self._autoreset = False

    @property
    def x(self):
        """Current plant states (K, n_x), None before the first reset."""
        return None if self._loop is None else self._loop.x

    @property
    def action_space(self):
        """The batched action space, ``(K, n_u)`` in [-1, 1] (K = ``num_envs``)."""
        return gym.vector.utils.batch_space(self.single_action_space, self.num_envs)

    @property
    def observation_space(self):
        """The batched observation space, ``(K, n_obs)``."""
        return gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)

    # ------------------------------------------------------------ the trainers' raw loop

    def reset_batch(self, params=None, x0=None):
        """Reset all K plants (optionally with new parameters / initial states) -> obs.

        Raw: float64 observations ``(K, n_obs)``, unclipped.
        """
        if params is not None:
            p = self.task.plant.param_array(np.asarray(params, float))
            if p.shape != self.params.shape:
                raise FerlDimension(f"params must have shape {self.params.shape}, got {p.shape}")
            self.params = p
        if x0 is not None:
            self._x0 = x0
        elif self._draw_x0:
            self._x0 = self.task.sample_x0(self.num_envs, self.np_random)
        xb, _ = batch(self._x0, self.task.plant.n_states, "x0")
        if xb.shape[0] not in (1, self.num_envs):
            raise FerlDimension(f"x0 must have 1 or {self.num_envs} rows, got {xb.shape[0]}")
        self._loop = Stepper(self.task.plant, xb, self.params, self.task.dt, terminate=False)
        self._autoreset = False
        return self.task.observe(self.x)

    def step_batch(self, action):
        """Step all plants with normalised actions (K, n_u) -> (obs, reward, truncated).

        Raw: float64, unchecked (the trainer's actions are finite by construction),
        ``truncated`` one bool for all K (their episodes have one length).
        """
        a = np.asarray(action, dtype=float).reshape(self.num_envs, -1)
        u = np.clip(a, -1.0, 1.0) * self.task.u_max
        x_next = self._loop.step(u)
        return self.task.observe(x_next), self.task.reward(x_next, u), \
            self._loop.k >= self.task.steps

    # ------------------------------------------------------------ Gymnasium's vector API

    def _obs(self, raw):
        return np.clip(raw, -_BIG, _BIG).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        """Start K episodes; ``options`` may hold ``params`` (K, n_p) and ``x0``.

        Returns ``(obs, info)``: float32 observations ``(K, n_obs)`` and
        ``info["params"]``, the (K, n_p) parameters.
        """
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"params", "x0"})
        if unknown:
            raise FerlArgument(f"reset options {unknown} unknown; accepted: ['params', 'x0']")
        params = options["params"] if "params" in options else self._draw()
        obs = self.reset_batch(params, options.get("x0"))
        return self._obs(obs), {"params": self.params.copy()}

    def _draw(self):
        """K new rows from ``space`` (None without domain randomisation)."""
        if self.space is None:
            return None
        return self.space.sample(self.num_envs, seed=self.np_random)

    def step(self, actions):
        """Apply normalised actions (K, n_u) in [-1, 1]; returns the vector 5-tuple.

        ``(obs, rewards, terminations, truncations, info)``, arrays over the K
        plants (never terminated; truncated after ``task.steps`` steps).  The
        call after a truncation resets every plant and ignores ``actions``
        (reward 0), Gymnasium's next-step autoreset.
        """
        a = np.asarray(actions, dtype=float)
        shape = (self.num_envs,) + self.single_action_space.shape
        if a.shape != shape or not np.all(np.isfinite(a)):
            raise FerlDimension(f"actions must be finite with shape {shape}, got {_show(a)}")
        if self.x is None:
            raise FerlValueError("call reset() before step()")
        done = np.zeros(self.num_envs, bool)
        if self._autoreset:
            obs = self.reset_batch(self._draw())
            return self._obs(obs), np.zeros(self.num_envs), done, done.copy(), {}
        obs, reward, truncated = self.step_batch(a)
        self._autoreset = bool(truncated)
        u = np.clip(a, -1.0, 1.0) * self.task.u_max
        return (self._obs(obs), np.asarray(reward, float), done,
                np.full(self.num_envs, bool(truncated)),
                {"u": u, "_u": np.ones(self.num_envs, bool)})


def make_env(task, params=None, x0=None, space=None, vectorized=False, num_envs=None):
    """The Gymnasium environment of a training task.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
        Plant, reward, horizon and observation.
    params : dict or array_like, optional
        Plant parameters: one vector, or (K, n_p) rows with
        ``vectorized=True`` (the plant's defaults otherwise).
    x0 : array_like, optional
        Initial state (the task's by default).
    space : ParameterSpace, optional
        Draw the parameters from this box at every reset (domain
        randomisation; with ``vectorized=True`` K rows, ``num_envs``).
    vectorized : bool, optional
        A :class:`VecPlantEnv` of K plants stepped in one batched call (a
        ``gymnasium.vector.VectorEnv``) instead of one ``gymnasium.Env``.
    num_envs : int, optional
        K of a vectorised domain randomisation (``vectorized=True`` and
        ``space``).

    Returns
    -------
    PlantEnv or VecPlantEnv

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> env = make_env(pendulum.swingup_task(u_max=30.0), params={"l": 7.0, "m": 1.0})
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((3,), (1,))
    """
    from .task import Task

    if not isinstance(task, Task):
        raise FerlArgument(f"task must be a ferl_ctrl.rl.Task (e.g. pendulum.swingup_task()), "
                           f"got {_show(task)} ({type(task).__name__})")
    if vectorized:                   # params=None: the defaults, unless the rows are drawn
        rows = None if params is None and space is not None else task.plant.param_array(params)
        return VecPlantEnv(task, rows, x0=x0, space=space, num_envs=num_envs)
    if num_envs is not None:
        raise FerlArgument(f"num_envs={num_envs!r} needs vectorized=True")
    return PlantEnv(task, params=params, x0=x0, space=space)
