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
from .._validate import positive_int
from ..angles import wrap_angle
from ..exceptions import FerlArgument, FerlDimension
from ..policy import OBSERVATIONS

__all__ = ["Task", "OBSERVATIONS", "observe", "observation_size"]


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
        Index of the state the success test looks at.
    factory : tuple, optional
        ``(function, kwargs)``: a module-level function that rebuilds this
        task as ``function(**kwargs)`` (for pickling).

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
        if self.factory is not None and not (
                isinstance(self.factory, tuple) and len(self.factory) == 2
                and callable(self.factory[0]) and isinstance(self.factory[1], dict)):
            raise FerlArgument(f"factory must be (function, kwargs) with a module-level "
                               f"function and a dict, got {self.factory!r}")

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

    def observe(self, x):
        """Observation of states ``x`` (N, n_x) -> (N, n_obs)."""
        return observe(self.observation, x)

    def wrapped(self, x):
        """States with the angle states wrapped to [-pi, pi)."""
        x = np.array(x, dtype=float)
        if self._wrap.any():
            x[..., self._wrap] = wrap_angle(x[..., self._wrap])
        return x

    def reward(self, x_next, u):
        """Reward (N,) after applying physical input ``u`` (N, n_u) and reaching ``x_next``."""
        xw = self.wrapped(x_next)
        return -(xw**2 @ self.state_cost + np.asarray(u) ** 2 @ self.input_cost)

    def final_offset(self, states, window=None):
        """Largest ``|x[success_state]|`` over the success window, (N,).

        The success test is ``final_offset(states) <= success_tol``; the offset
        itself measures how precisely a policy holds the goal (NaN states give
        ``inf``).  ``window`` (samples) replaces ``success_window``: a longer one
        asks for an earlier arrival (``success_margin`` of
        :class:`~ferl_ctrl.rl.DDPGConfig`).
        """
        window = self.success_window if window is None else \
            positive_int(window, "window")
        s = np.asarray(states, dtype=float)[:, -window:, self.success_state]
        if self._wrap[self.success_state]:
            s = wrap_angle(s)
        return np.nan_to_num(np.abs(s).max(axis=1), nan=np.inf)

    def success(self, states):
        """Success of trajectories ``states`` (N, T+1, n_x) -> bool (N,)."""
        return self.final_offset(states) <= self.success_tol


def _rebuild(function, kwargs):
    return function(**kwargs)
