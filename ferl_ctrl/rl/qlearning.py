"""Tabular Q-learning of K agents in lock-step on a discretised plant.

The paper's simulations also use Q-learning to show that the ensemble does
not depend on the learning algorithm.  Here the observation (``[wrap θ, θ̇]``
by default) is discretised on a grid of cells (:func:`ferl_ctrl.observations.discretize`),
the torque on ``n_actions`` evenly spaced levels in ``[-u_max, u_max]``, and
each of K agents keeps its own table ``Q[k]`` (one ``(K, cells..., actions)``
array, updated for all agents with one fancy-indexed NumPy expression):

.. math::

    Q(s, a) \\leftarrow Q(s, a) + \\alpha\\left(r + \\gamma \\max_{a'} Q(s', a')
    - Q(s, a)\\right)

with ε-greedy exploration decaying linearly over ``epsilon_decay_steps``.
The result becomes :class:`ferl_ctrl.TabularPolicy` members of a bank.

Examples
--------
>>> import numpy as np
>>> from ferl_ctrl.models import pendulum
>>> task = pendulum.swingup_task(steps=20, success_time=0.5)
>>> cfg = QLearningConfig(total_steps=200, bins=(8, 8))
>>> res = train_qlearning(task, [[9.81, 1.0]], seeds=[0], config=cfg, progress=False)
>>> res.weights[0][0].shape
(8, 8, 5)
"""

import numbers
import time
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import choice, positive, positive_int
from ..exceptions import FerlArgument, FerlValueError
from ..policy import OBSERVATIONS, discretize
from .envs import VecPlantEnv
from .result import TrainResult

__all__ = ["QLearningConfig", "train_qlearning", "default_bins"]


@dataclass
class QLearningConfig:
    """Hyper-parameters of tabular Q-learning (one-line doc per field).

    Examples
    --------
    >>> cfg = QLearningConfig(bins=(41, 41), n_actions=9)
    >>> cfg.observation, cfg.bins, cfg.n_actions, QLearningConfig().bins
    ('pendulum_wrap', (41, 41), 9, (31, 31))
    """

    total_steps: int = 400_000
    """Environment steps per agent."""
    observation: str = "pendulum_wrap"
    """Observation that is discretised ([wrap θ, θ̇])."""
    bins: tuple = (31, 31)
    """Cells per observation axis (each >= 2)."""
    obs_low: tuple = (-np.pi, -6.0)
    """Lower edge of the grid per axis (values beyond fall in the outer cell)."""
    obs_high: tuple = (np.pi, 6.0)
    """Upper edge of the grid per axis."""
    bin_power: object = 1.0
    """Spacing of the cells, one number for every axis or one per axis: 1 uniform; p > 1
    puts finer cells near the middle of the range (edges ``mid + half * sign(s) |s|**p``
    for ``s`` uniform in [-1, 1]), where a swing-up policy must balance."""
    n_actions: int = 5
    """Torque levels (>= 2), evenly spaced in [-u_max, u_max]."""
    alpha: float = 0.1
    """Learning rate, in (0, 1]."""
    gamma: float = 0.99
    """Discount factor (paper), in [0, 1)."""
    epsilon_start: float = 1.0
    """Initial exploration probability."""
    epsilon_end: float = 0.05
    """Final exploration probability."""
    epsilon_decay_steps: int = 200_000
    """Steps over which epsilon decays linearly."""
    eval_every: int = 10
    """Greedy evaluation every this many episodes."""
    stop_on_success: bool = True
    """Freeze an agent at its first greedy success."""
    exploring_starts: float = 0.0
    """Share of each agent's training episodes that start from a state drawn uniformly in
    [start_low, start_high] instead of the task's x0 (exploring starts; 0: never, the
    paper).  A swing-up from hanging seldom visits the cells near upright, so their
    actions stay untrained; these episodes visit them."""
    start_low: tuple = (-np.pi, -2.0)
    """Lower corner of the exploring-start states (plant state: theta, omega)."""
    start_high: tuple = (np.pi, 2.0)
    """Upper corner of the exploring-start states."""
    seed: int = 0
    """Base seed (int >= 0)."""

    def __post_init__(self):
        for name in ("total_steps", "n_actions", "eval_every", "epsilon_decay_steps"):
            setattr(self, name, positive_int(getattr(self, name), name))
        if isinstance(self.bins, (str, bytes)) or not hasattr(self.bins, "__iter__"):
            raise FerlArgument(f"bins must be a sequence of int >= 2 (cells per observation "
                               f"axis), got {self.bins!r}")
        self.bins = tuple(positive_int(b, "bins", 2) for b in self.bins)
        if self.n_actions < 2:
            raise FerlValueError(f"n_actions must be an integer >= 2 (torque levels in "
                                 f"[-u_max, u_max]), got {self.n_actions!r}")
        if isinstance(self.seed, (bool, np.bool_)) or not isinstance(self.seed, numbers.Integral) \
                or self.seed < 0:
            raise FerlArgument(f"seed must be an int >= 0 (the base seed of the agents), got "
                               f"{self.seed!r} ({type(self.seed).__name__})")
        self.seed = int(self.seed)
        if not (len(self.bins) == len(self.obs_low) == len(self.obs_high)):
            raise FerlValueError(
                f"bins, obs_low and obs_high need one entry per observation axis, got "
                f"{len(self.bins)}, {len(self.obs_low)}, {len(self.obs_high)}"
            )
        if isinstance(self.bin_power, (int, float)) and not isinstance(self.bin_power, bool):
            self.bin_power = (self.bin_power,) * len(self.bins)
        power = tuple(self.bin_power)
        if len(power) != len(self.bins) or not all(
                isinstance(v, (int, float)) and np.isfinite(v) and v >= 1 for v in power):
            raise FerlValueError(f"bin_power must be one number >= 1 per observation axis "
                                 f"({len(self.bins)}), got {self.bin_power!r}")
        self.bin_power = tuple(float(v) for v in power)
        self.obs_low = tuple(float(v) for v in self.obs_low)
        self.obs_high = tuple(float(v) for v in self.obs_high)
        if any(lo >= hi for lo, hi in zip(self.obs_low, self.obs_high)):
            raise FerlValueError(f"need obs_low < obs_high, got {self.obs_low}, {self.obs_high}")
        es = self.exploring_starts
        if not (isinstance(es, (int, float)) and not isinstance(es, bool) and 0 <= es <= 1):
            raise FerlValueError(f"exploring_starts must be a share in [0, 1], got {es!r}")
        self.exploring_starts = float(es)
        self.start_low = tuple(float(v) for v in self.start_low)
        self.start_high = tuple(float(v) for v in self.start_high)
        if len(self.start_low) != len(self.start_high) or any(
                not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi)
                for lo, hi in zip(self.start_low, self.start_high)):
            raise FerlValueError(f"start_low and start_high must be finite corners of a box "
                                 f"with start_low <= start_high, got {self.start_low}, "
                                 f"{self.start_high}")
        self.alpha = positive(self.alpha, "alpha")
        if self.alpha > 1:
            raise FerlValueError(f"alpha (learning rate) must be in (0, 1], got {self.alpha!r}")
        self.gamma = positive(self.gamma, "gamma", strict=False)
        if self.gamma >= 1:
            raise FerlValueError(f"gamma (discount factor) must be in [0, 1), got "
                                 f"{self.gamma!r}")
        for name in ("epsilon_start", "epsilon_end"):
            v = positive(getattr(self, name), name, strict=False)
            if v > 1:
                raise FerlValueError(f"{name} must be in [0, 1], got {v}")
        choice(self.observation, "observation", set(OBSERVATIONS))

    def to_dict(self):
        """The configuration as a JSON-ready dict."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def default_bins(config):
    """Bin edges (one array of ``n + 1`` edges per axis) of ``config``.

    Examples
    --------
    >>> cfg = QLearningConfig(bins=(4, 2), obs_low=(-1.0, 0.0), obs_high=(1.0, 1.0),
    ...                       bin_power=(2.0, 1.0))
    >>> [e.tolist() for e in default_bins(cfg)]
    [[-1.0, -0.25, 0.0, 0.25, 1.0], [0.0, 0.5, 1.0]]
    """
    out = []
    for lo, hi, n, p in zip(config.obs_low, config.obs_high, config.bins, config.bin_power):
        s = np.linspace(-1.0, 1.0, n + 1)
        out.append(0.5 * (lo + hi) + 0.5 * (hi - lo) * np.sign(s) * np.abs(s) ** p)
    return out


def _greedy_eval(task, q, bins, actions, observation, eval_params):
    """Greedy episodes of K tables on their (K, E) plants.

    Returns mean returns (K,), per-plant success (K, E) and final offsets (K, E).
    """
    K, E = eval_params.shape[:2]
    pe = eval_params.reshape(K * E, -1)
    x = np.broadcast_to(task.x0, (K * E, task.plant.n_states)).copy()
    states = np.empty((K * E, task.steps + 1, task.plant.n_states))
    states[:, 0] = x
    ret = np.zeros(K * E)
    rows = np.repeat(np.arange(K), E)
    for t in range(task.steps):
        cell = tuple(discretize(OBSERVATIONS[observation](x), bins).T)
        u = actions[np.argmax(q[(rows, *cell)], axis=1)][:, None]
        x = task.plant._step_batch(x, u, pe, task.dt)
        ret += task.reward(x, u)
        states[:, t + 1] = x
    off = task.final_offset(states).reshape(K, E)
    return ret.reshape(K, E).mean(1), off <= task.success_tol, off


def _episode_starts(cfg, task, rngs):
    """Initial states (K, n_x) of one training episode: x0, or exploring starts."""
    K, n_x = len(rngs), task.plant.n_states
    x0 = np.broadcast_to(np.asarray(task.x0, float).reshape(1, -1), (K, n_x)).copy()
    if cfg.exploring_starts == 0:                   # no draws: the paper's streams unchanged
        return x0
    lo, hi = np.asarray(cfg.start_low), np.asarray(cfg.start_high)
    if lo.size != n_x:
        raise FerlValueError(f"start_low/start_high need one entry per plant state ({n_x}), "
                             f"got {lo.size}")
    for k, r in enumerate(rngs):                    # each agent's own stream
        pick, u = r.random(), r.random(n_x)
        if pick < cfg.exploring_starts:
            x0[k] = lo + (hi - lo) * u
    return x0


def train_qlearning(task, params, seeds, config=None, progress=True, eval_params=None):
    """Train K tabular Q-learning agents in lock-step.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
    params : array_like, shape (K, n_p)
        Each agent's plant.
    seeds : sequence of int, length K
    config : QLearningConfig, optional
    progress : bool, optional
    eval_params : array_like, shape (K, E, n_p), optional
        Evaluation plants of each agent (its own plant by default); tables
        are scored by the fraction swung up, then by the mean return.

    Returns
    -------
    TrainResult
        ``algo="qlearning"``; each agent's best-scoring table (the first to pass all its
        evaluation plants when ``stop_on_success``).

    Examples
    --------
    Two agents, ten 20-step episodes each (far too few to swing up): each
    result is a Q table over the 11 x 11 cells and 3 torque levels, its bin
    edges and the torques.

    >>> from ferl_ctrl.models import pendulum
    >>> task = pendulum.swingup_task(steps=20, success_time=0.5)
    >>> cfg = QLearningConfig(total_steps=200, bins=(11, 11), n_actions=3)
    >>> res = train_qlearning(task, [[6.0, 1.0], [8.0, 2.0]], seeds=[0, 1], config=cfg,
    ...                       progress=False)
    >>> q, edges, torques = res.weights[0]
    >>> res.algo, res.env_steps.tolist(), q.shape, torques.shape
    ('qlearning', [200, 200], (11, 11, 3), (3,))
    """
    cfg = config if config is not None else QLearningConfig()
    if not isinstance(cfg, QLearningConfig):
        raise FerlArgument(f"config must be a QLearningConfig, got {type(cfg).__name__}")
    t_start = time.perf_counter()
    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
    K = len(seeds)
    env = VecPlantEnv(task, params)
    if env.num_envs != K:
        raise FerlValueError(f"{env.num_envs} parameter rows but {K} seeds")
    ev = env.params[:, None, :] if eval_params is None else \
        np.asarray(eval_params, float).reshape(K, -1, task.plant.n_params)
    E = ev.shape[1]
    best_frac = np.full(K, -1.0)
    plant_ok = np.zeros((K, E), dtype=bool)
    plant_off = np.full((K, E), np.inf)
    rngs = [np.random.default_rng(int(s)) for s in seeds]
    bins = default_bins(cfg)
    actions = np.linspace(-1.0, 1.0, cfg.n_actions)                 # normalised
    q = np.zeros((K, *cfg.bins, cfg.n_actions))
    rows = np.arange(K)
    active = np.ones(K, dtype=bool)
    best = [None] * K
    best_ret = np.full(K, -np.inf)
    success = np.zeros(K, dtype=bool)
    to_success = np.full(K, -1, dtype=np.int64)
    env_steps = np.zeros(K, dtype=np.int64)
    history = [[] for _ in range(K)]
    T = task.steps
    steps = episode = 0
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=cfg.total_steps // T, desc=f"Q-learning x{K}", unit="ep", leave=False)
    while steps + T <= cfg.total_steps and active.any():
        draws = [(r.random(T), r.integers(0, cfg.n_actions, T)) for r in rngs]
        explore_u = np.stack([d[0] for d in draws], axis=1)          # (T, K)
        random_a = np.stack([d[1] for d in draws], axis=1)
        obs = env.reset_batch(x0=_episode_starts(cfg, task, rngs))
        x_obs = OBSERVATIONS[cfg.observation](env.x)
        cell = tuple(discretize(x_obs, bins).T)
        for t in range(T):
            frac = min(1.0, steps / cfg.epsilon_decay_steps)
            eps = cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)
            greedy = np.argmax(q[(rows, *cell)], axis=1)
            a = np.where(explore_u[t] < eps, random_a[t], greedy)
            obs, r, _ = env.step_batch(actions[a][:, None])
            cell2 = tuple(discretize(OBSERVATIONS[cfg.observation](env.x), bins).T)
            target = r + cfg.gamma * q[(rows, *cell2)].max(axis=1)
            idx = (rows, *cell, a)
            q[idx] += np.where(active, cfg.alpha * (target - q[idx]), 0.0)
            cell = cell2
            steps += 1
        del obs
        episode += 1
        env_steps[active] = steps
        if episode % cfg.eval_every == 0:
            ret, pok, off = _greedy_eval(task, q, bins, actions * task.u_max,
                                         cfg.observation, ev)
            frac = pok.mean(1)
            for k in np.flatnonzero(active):
                history[k].append((int(steps), float(ret[k]), float(frac[k])))
                if frac[k] > best_frac[k] or (frac[k] == best_frac[k] and ret[k] > best_ret[k]):
                    best[k], best_ret[k], best_frac[k] = q[k].copy(), ret[k], frac[k]
                    plant_ok[k], plant_off[k] = pok[k], off[k]
                if frac[k] == 1.0 and not success[k]:
                    success[k], to_success[k] = True, steps
            if cfg.stop_on_success:
                active &= ~success
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    weights = [((best[k] if best[k] is not None else q[k].copy()), bins, actions * task.u_max)
               for k in range(K)]
    return TrainResult(weights, success, to_success, best_ret, env_steps, history, seeds,
                           time.perf_counter() - t_start, {"episodes": episode},
                           success_fraction=np.maximum(best_frac, 0.0), plant_success=plant_ok,
                           plant_offset=plant_off, algo="qlearning")
