"""Tabular Q-learning of K agents in lock-step on a discretised plant.

The paper's simulations also use Q-learning to show that the ensemble does
not depend on the learning algorithm.  Here the observation (``[wrap θ, θ̇]``
by default) is discretised on a grid of cells (:func:`ferl_ctrl.observations.discretize`),
the torque on ``n_actions`` evenly spaced levels in ``[-u_max, u_max]``, and
each of K agents keeps its own table ``Q[k]`` (one ``(K, cells..., actions)``
array).  Every agent steps ``n_envs`` copies of its plant at once (one NumPy
call for all ``K x n_envs`` environments, no Python loop over them), and each
visited pair is moved towards its ``n_step`` return

.. math::

    G = \\sum_{i=0}^{n-1} \\gamma^i r_{t+i} + \\gamma^n \\max_{a'} Q(s_{t+n}, a'),
    \\qquad Q(s_t, a_t) \\leftarrow Q(s_t, a_t) + \\alpha\\,(G - Q(s_t, a_t))

(``n_step = 1``: one-step Q-learning; pairs visited by several environments
in one step move by the mean of their errors), with ε-greedy exploration
decaying linearly over ``epsilon_decay_steps``, episodes started from random
states (``exploring_starts``) and, optionally, the potential-based energy
shaping of the pendulum (``shaping``, Ng et al. 1999: it keeps the optimal
policy).  The result becomes :class:`ferl_ctrl.TabularPolicy` members of a bank.

Examples
--------
>>> import numpy as np
>>> from ferl_ctrl.models import pendulum
>>> task = pendulum.swingup_task(steps=20, success_time=0.5)
>>> cfg = QLearningConfig(total_steps=200, bins=(8, 8), n_envs=2, n_actions=5)
>>> res = train_qlearning(task, [[9.81, 1.0]], seeds=[0], config=cfg, progress=False)
>>> res.weights[0][0].shape
(8, 8, 5)
"""

import numbers
import time
from dataclasses import asdict, dataclass

import numpy as np

from ..checks import choice, positive, positive_int
from ..exceptions import FerlArgument, FerlValueError
from ..policy import OBSERVATIONS, discretize
from ..sim import Stepper
from .envs import VecPlantEnv
from .result import TrainResult

__all__ = ["QLearningConfig", "train_qlearning", "default_bins", "energy_potential"]


@dataclass
class QLearningConfig:
    """Hyper-parameters of tabular Q-learning (one-line doc per field).

    The defaults are those measured on the paper's box at 50 N m
    (``docs/deviations.rst``, "Tabular Q-learning"): 64 environments per
    agent, half the episodes from random starts, angle and rate cells finer
    near upright, 9 torque levels, learning rate 0.1, 16-step returns at gamma
    0.998 and the energy shaping.  The default budget (``total_steps``) swings up light
    pendulums (torque ratio ``u_max / (m g l)`` above about 0.5); the heavy
    corner of the paper's box needs about 10 million steps per agent.

    Examples
    --------
    >>> cfg = QLearningConfig(bins=(41, 41), n_actions=9)
    >>> cfg.observation, cfg.bins, cfg.n_actions, QLearningConfig().bins
    ('pendulum_wrap', (41, 41), 9, (81, 61))
    >>> QLearningConfig(n_step=0)
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: n_step must be an integer >= 1, got 0
    """

    total_steps: int = 400_000
    """Environment steps per agent (all its ``n_envs`` environments together); the
    trials on the paper's box use 10 000 000."""
    observation: str = "pendulum_wrap"
    """Observation that is discretised ([wrap θ, θ̇])."""
    bins: tuple = (81, 61)
    """Cells per observation axis (each >= 2)."""
    obs_low: tuple = (-np.pi, -4.0)
    """Lower edge of the grid per axis (values beyond fall in the outer cell)."""
    obs_high: tuple = (np.pi, 4.0)
    """Upper edge of the grid per axis (4 rad/s: above the 2 sqrt(g / l) <= 2.6 rad/s
    with which the box's pendulums pass hanging on their way up)."""
    bin_power: object = 1.5
    """Spacing of the cells, one number for every axis or one per axis: 1 uniform; p > 1
    puts finer cells near the middle of the range (edges ``mid + half * sign(s) |s|**p``
    for ``s`` uniform in [-1, 1]), where a swing-up policy must balance."""
    n_actions: int = 9
    """Torque levels (>= 2), evenly spaced in [-u_max, u_max] (both limits included)."""
    alpha: float = 0.1
    """Learning rate, in (0, 1] (0.2, the outside probe's, left the heaviest centre of the
    paper's box hanging in every trial)."""
    gamma: float = 0.998
    """Discount factor, in [0, 1) (the paper's DDPG: 0.99; a horizon of 1 / (1 - gamma)
    = 500 steps, 25 s, covers the several energy pumps of a heavy pendulum)."""
    n_step: int = 16
    """Steps of the return each update looks ahead (1: one-step Q-learning)."""
    n_envs: int = 64
    """Environments each agent steps at once (its copies of its plant); fewer when the
    budget is smaller than ``n_envs x task.steps`` (``total_steps // task.steps``, at
    least one)."""
    shaping: float = 3000.0
    """Weight of the potential-based energy shaping (0: off, needed for plants other than
    the pendulum).  Each step's reward gains
    ``shaping * (gamma * Phi(x') - Phi(x))`` with ``Phi`` = ``energy_potential`` (the
    pendulum's energy gap to upright rest, in units of ``2 m g l``); potential-based, so
    the optimal policy is unchanged.  Pendulum plants only."""
    epsilon_start: float = 1.0
    """Initial exploration probability."""
    epsilon_end: float = 0.05
    """Final exploration probability."""
    epsilon_decay_steps: int = None
    """Steps (per agent) over which epsilon decays linearly (None: half of total_steps)."""
    eval_every: int = 4
    """Greedy evaluation every this many rounds (a round: one episode in every
    environment, ``n_envs x task.steps`` steps per agent)."""
    stop_on_success: bool = True
    """Freeze an agent at its first greedy success."""
    exploring_starts: float = 0.5
    """Share of the training episodes that start from a state drawn uniformly in
    [start_low, start_high] instead of the task's x0 (exploring starts; 0: never, the
    paper; 1: always).  A swing-up from hanging seldom visits the cells near upright, so
    their actions stay untrained; these episodes visit them, while the others train the
    first, small pumps from hanging, which random starts seldom reach."""
    start_low: tuple = (-np.pi, -2.0)
    """Lower corner of the exploring-start states (plant state: theta, omega)."""
    start_high: tuple = (np.pi, 2.0)
    """Upper corner of the exploring-start states."""
    seed: int = 0
    """Base seed (int >= 0)."""

    def __post_init__(self):
        for name in ("total_steps", "n_actions", "eval_every", "n_step", "n_envs"):
            setattr(self, name, positive_int(getattr(self, name), name))
        if self.epsilon_decay_steps is not None:
            self.epsilon_decay_steps = positive_int(self.epsilon_decay_steps,
                                                    "epsilon_decay_steps")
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
        self.shaping = positive(self.shaping, "shaping (weight of the energy shaping, >= 0)",
                                strict=False)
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


def energy_potential(plant, x, params):
    """The shaping potential of a pendulum: minus its energy gap to upright rest.

    ``Phi = -|E| / (2 m g l)`` with ``E = m l^2 omega^2 / 2 + m g l (cos theta - 1)``
    (0 at upright rest, -1 hanging at rest).

    Parameters
    ----------
    plant : ferl_ctrl.Plant
        A pendulum (states ``theta, omega``, parameters ``l, m``, constant ``g``).
    x : ndarray, shape (N, 2)
    params : ndarray, shape (N, 2)

    Returns
    -------
    ndarray, shape (N,)

    Raises
    ------
    FerlValueError
        The plant is not a pendulum.

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> p = pendulum.plant()
    >>> energy_potential(p, np.array([[np.pi, 0.0], [0.0, 0.0]]), np.array([[7.0, 1.0]] * 2))
    array([-1., -0.])
    """
    if plant.param_names != ("l", "m") or plant.state_names[:2] != ("theta", "omega") \
            or "g" not in plant.constants:
        raise FerlValueError(f"shaping (the energy potential) needs a pendulum plant (states "
                             f"theta, omega; parameters l, m; constant g), got "
                             f"{plant.name!r} with parameters {plant.param_names}; give "
                             f"shaping=0 for other plants")
    g = float(plant.constants["g"])
    lm = np.asarray(params, float)
    ln, m = lm[:, 0], lm[:, 1]
    e = 0.5 * m * ln**2 * x[:, 1] ** 2 + m * g * ln * (np.cos(x[:, 0]) - 1.0)
    return -np.abs(e) / (2.0 * m * g * ln)


def _greedy_eval(task, q, bins, actions, observation, eval_params):
    """Greedy episodes of K tables on their (K, E) plants.

    Returns mean returns (K,), per-plant success (K, E) and final offsets (K, E).
    """
    K, E = eval_params.shape[:2]
    rows = np.repeat(np.arange(K), E)

    def greedy(x, psi):
        cell = tuple(discretize(OBSERVATIONS[observation](x), bins).T)
        return actions[np.argmax(q[(rows, *cell)], axis=1)][:, None]

    loop = Stepper(task.plant, task.x0, eval_params.reshape(K * E, -1), task.dt, terminate=False)
    states, ret = loop.run(greedy, task.steps, reward=task.reward)
    off = task.final_offset(states).reshape(K, E)
    return ret.reshape(K, E).mean(1), off <= task.success_tol, off


def _episode_starts(cfg, task, rngs, n_envs=None):
    """Initial states (K n_envs, n_x) of one round: x0, or exploring starts.

    Rows ``k n_envs ... (k + 1) n_envs - 1`` are agent ``k``'s, drawn from its own
    generator ``rngs[k]`` (so an agent trains alike alone or in a group);
    ``n_envs`` defaults to ``cfg.n_envs``.
    """
    n_envs = cfg.n_envs if n_envs is None else n_envs
    K, E, n_x = len(rngs), n_envs, task.plant.n_states
    x0 = np.broadcast_to(np.asarray(task.x0, float).reshape(1, -1), (K * E, n_x)).copy()
    if cfg.exploring_starts == 0:                   # no draws: the paper's streams unchanged
        return x0
    lo, hi = np.asarray(cfg.start_low), np.asarray(cfg.start_high)
    if lo.size != n_x:
        raise FerlValueError(f"start_low/start_high need one entry per plant state ({n_x}), "
                             f"got {lo.size}: give this plant's box of exploring starts, or "
                             f"exploring_starts=0 (every episode from the task's x0)")
    for k, r in enumerate(rngs):                    # each agent's own stream
        pick, u = r.random(E), r.random((E, n_x))
        rows = k * E + np.flatnonzero(pick < cfg.exploring_starts)
        x0[rows] = lo + (hi - lo) * u[pick < cfg.exploring_starts]
    return x0


def _update(qflat, pair, target, alpha):
    """Move ``qflat[pair]`` towards ``target`` by ``alpha`` (duplicate pairs: the mean error)."""
    if pair.size == 0:
        return
    uniq, inv = np.unique(pair, return_inverse=True)
    err = target - qflat[pair]
    qflat[uniq] += alpha * np.bincount(inv, err) / np.bincount(inv)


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
    Two agents, two environments each, 200 steps (far too few to swing up): each
    result is a Q table over the 11 x 11 cells and 3 torque levels, its bin
    edges and the torques.

    >>> from ferl_ctrl.models import pendulum
    >>> task = pendulum.swingup_task(steps=20, success_time=0.5)
    >>> cfg = QLearningConfig(total_steps=200, bins=(11, 11), n_actions=3, n_envs=2)
    >>> res = train_qlearning(task, [[6.0, 1.0], [8.0, 2.0]], seeds=[0, 1], config=cfg,
    ...                       progress=False)
    >>> q, edges, torques = res.weights[0]
    >>> res.algo, res.env_steps.tolist(), q.shape, torques.tolist()
    ('qlearning', [200, 200], (11, 11, 3), [-30.0, 0.0, 30.0])
    """
    cfg = config if config is not None else QLearningConfig()
    if not isinstance(cfg, QLearningConfig):
        raise FerlArgument(f"config must be a QLearningConfig, got {type(cfg).__name__}")
    t_start = time.perf_counter()
    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
    K = len(seeds)
    env = VecPlantEnv(task, params)                  # checks the parameter rows
    if env.num_envs != K:
        raise FerlValueError(f"{env.num_envs} parameter rows but {K} seeds")
    ev = env.params[:, None, :] if eval_params is None else \
        np.asarray(eval_params, float).reshape(K, -1, task.plant.n_params)
    E_ev = ev.shape[1]
    T, n, A = min(task.steps, cfg.total_steps), cfg.n_step, cfg.n_actions
    E = max(1, min(cfg.n_envs, cfg.total_steps // T))   # a small budget: fewer environments
    N = K * E
    plant, dt = task.plant, task.dt
    p_env = np.repeat(env.params, E, axis=0)                        # (N, n_p)
    if cfg.shaping:
        energy_potential(plant, np.zeros((1, plant.n_states)), p_env[:1])   # a pendulum?
    rngs = [np.random.default_rng(int(s)) for s in seeds]
    bins = default_bins(cfg)
    actions = np.linspace(-1.0, 1.0, A)                             # normalised
    torques = actions[:, None] * task.u_max[None, :]                # (A, n_u)
    q = np.zeros((K, *cfg.bins, A))
    qflat = q.reshape(-1)
    n_cells = int(np.prod(cfg.bins))
    agent = np.repeat(np.arange(K), E)                              # env -> agent
    obs_fn = OBSERVATIONS[cfg.observation]
    cell_shape = cfg.bins

    def state_index(x):
        return agent * n_cells + np.ravel_multi_index(tuple(discretize(obs_fn(x), bins).T),
                                                      cell_shape)

    qs = q.reshape(K * n_cells, A)
    disc = cfg.gamma ** np.arange(n + 1)
    best_frac = np.full(K, -1.0)
    plant_ok = np.zeros((K, E_ev), dtype=bool)
    plant_off = np.full((K, E_ev), np.inf)
    active = np.ones(K, dtype=bool)
    best = [None] * K
    best_ret = np.full(K, -np.inf)
    success = np.zeros(K, dtype=bool)
    to_success = np.full(K, -1, dtype=np.int64)
    env_steps = np.zeros(K, dtype=np.int64)
    history = [[] for _ in range(K)]
    rounds_total = cfg.total_steps // (E * T)
    decay = cfg.epsilon_decay_steps or max(1, cfg.total_steps // 2)
    steps = rnd = 0
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=rounds_total, desc=f"Q-learning x{K}x{E}", unit="round", leave=False)
    p_buf = np.zeros((n, N), dtype=np.intp)
    r_buf = np.zeros((n, N))
    while rnd < rounds_total and active.any():
        x = _episode_starts(cfg, task, rngs, E)
        loop = Stepper(plant, x, p_env, dt, terminate=False)
        draws = [(r.random((T, E)), r.integers(0, A, (T, E))) for r in rngs]
        explore_u = np.concatenate([d[0] for d in draws], axis=1)   # (T, N)
        random_a = np.concatenate([d[1] for d in draws], axis=1)
        live = np.repeat(active, E)
        s = state_index(x)
        phi = energy_potential(plant, x, p_env) if cfg.shaping else None
        for t in range(T):
            frac = min(1.0, steps / decay)
            eps = cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)
            a = np.where(explore_u[t] < eps, random_a[t], np.argmax(qs[s], axis=1))
            u = torques[a]
            x = loop.step(u)
            r = task.reward(x, u)
            if cfg.shaping:
                phi2 = energy_potential(plant, x, p_env)
                r = r + cfg.shaping * (cfg.gamma * phi2 - phi)
                phi = phi2
            s2 = state_index(x)
            j = t % n
            p_buf[j], r_buf[j] = s * A + a, r
            if t >= n - 1:                            # the pair n - 1 steps back: n rewards
                o = (t + 1) % n                       # its slot (the oldest)
                order = (o + np.arange(n)) % n
                g = disc[:n] @ r_buf[order] + disc[n] * qs[s2].max(axis=1)
                _update(qflat, p_buf[o][live], g[live], cfg.alpha)
            s = s2
            steps += E
        vmax = qs[s].max(axis=1)                      # the episode ends: shorter returns
        for m in range(min(n - 1, T), 0, -1):         # for the last pairs: m < n rewards
            order = (T - m + np.arange(m)) % n
            g = disc[:m] @ r_buf[order] + disc[m] * vmax
            _update(qflat, p_buf[order[0]][live], g[live], cfg.alpha)
        rnd += 1
        env_steps[active] = steps
        if rnd % cfg.eval_every == 0 or rnd == rounds_total:
            ret, pok, off = _greedy_eval(task, q, bins, torques[:, 0], cfg.observation, ev)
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
    weights = [((best[k] if best[k] is not None else q[k].copy()), bins, torques[:, 0].copy())
               for k in range(K)]
    return TrainResult(weights, success, to_success, best_ret, env_steps, history, seeds,
                       time.perf_counter() - t_start, {"episodes": rnd * E, "rounds": rnd},
                       success_fraction=np.maximum(best_frac, 0.0), plant_success=plant_ok,
                       plant_offset=plant_off, algo="qlearning")
