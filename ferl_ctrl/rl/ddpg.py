"""DDPG for K agents in lock-step: stacked networks, one process.

The paper trains one DDPG agent per fuzzy centre; the agents are independent,
so ferl_ctrl trains all K of them *together*: every weight tensor carries a
leading agent axis ``(K, in, out)`` and each layer is one batched matmul
(``torch.baddbmm``).  Each agent has its own replay buffer (rows of
preallocated ``(K, capacity, .)`` tensors), its own Ornstein-Uhlenbeck noise,
its own Adam moments and its own random generator, so stacking changes the
speed and not the results (tested against K separate runs).

The loop reads like CleanRL's ``ddpg_continuous_action.py``:

.. math::

    y = r + \\gamma\\, Q'(s', \\mu'(s')), \\qquad
    L_Q = \\tfrac1B \\sum (Q(s, a) - y)^2, \\qquad
    L_\\mu = -\\tfrac1B \\sum Q(s, \\mu(s)) + \\lambda\\, \\overline{z^2}

with :math:`z` the actor's pre-tanh output (:math:`\\lambda` =
``DDPGConfig.pre_tanh_penalty``) and Polyak-averaged targets
:math:`\\theta' \\leftarrow (1-\\tau)\\theta' + \\tau\\theta`.

Adam is written out here (the same update as ``torch.optim.Adam``) because
its state must live on the stacked tensors and be sliced when agents finish;
Adam is elementwise, so one Adam over stacked parameters is exactly K Adams.

Examples
--------
Balance from 0.2 rad (a short run; the real swing-up needs tens of thousands
of steps):

>>> import numpy as np
>>> from ferl_ctrl.models import pendulum
>>> task = pendulum.swingup_task(steps=40, success_time=1.0)
>>> task.x0 = np.array([0.2, 0.0])
>>> cfg = DDPGConfig(total_steps=80, learning_starts=40, batch_size=16)
>>> res = train_ddpg(task, [[9.81, 1.0]], seeds=[0], config=cfg, progress=False)
>>> res.weights[0]["actor.W0"].shape, res.env_steps.tolist()
((3, 200), [80])
"""

import contextlib
import math
import os
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch

from ..checks import choice, positive, positive_int
from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..policy import mlp_forward
from ..sim import Stepper
from .ddpg_state import TIMELINE, TIMING, LockstepState
from .envs import VecPlantEnv
from .result import TrainResult

__all__ = ["DDPGConfig", "LockstepDDPG", "train_ddpg", "snapshot_score"]


@dataclass
class DDPGConfig:
    """Hyper-parameters of DDPG; the paper's values are the defaults.

    Every field carries a one-line doc below; options beyond the paper are
    off unless noted (see the "Training" section of the deviations page).

    Examples
    --------
    >>> cfg = DDPGConfig(total_steps=20_000, batch_size=64)
    >>> cfg.total_steps, cfg.actor_hidden, cfg.actor_lr, cfg.critic_lr
    (20000, (200, 100), 0.0001, 0.001)
    >>> DDPGConfig(**cfg.to_dict()) == cfg
    True
    >>> DDPGConfig(actor_lr=-1.0)
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: actor_lr must be finite and > 0, got -1.0
    """

    total_steps: int = 60_000
    """Environment steps per agent (the budget)."""
    actor_hidden: tuple = (200, 100)
    """Actor hidden sizes (paper: 200 -> ReLU -> 100), then tanh scaled to u_max."""
    critic_obs_hidden: tuple = (200, 100)
    """Critic observation branch (paper: 200 -> ReLU -> 100)."""
    critic_act_hidden: int = 100
    """Critic action branch (paper: one dense layer of 100)."""
    actor_lr: float = 1e-4
    """Actor learning rate (paper)."""
    critic_lr: float = 1e-3
    """Critic learning rate (paper)."""
    gamma: float = 0.99
    """Discount factor (paper)."""
    tau: float = 0.005
    """Polyak factor of the target networks."""
    batch_size: int = 128
    """Minibatch size per agent (MATLAB's DDPG example value)."""
    buffer_size: int = 1_000_000
    """Replay capacity per agent (capped at total_steps)."""
    learning_starts: int = 1000
    """Steps collected before the first update."""
    updates_per_step: int = 2
    """Gradient updates per environment step (2: deviation, halves the steps to success)."""
    noise: str = "ou"
    """Exploration noise on the normalised action: "ou", "gaussian" or "none"."""
    noise_sigma: float = 0.6
    """Noise scale on the normalised action ("noise variance 0.6", see deviations)."""
    noise_theta: float = 0.15
    """Mean attraction of the Ornstein-Uhlenbeck process (per unit of noise_dt)."""
    noise_dt: float = 1.0
    """OU time step (1 = one agent step, MATLAB's convention)."""
    noise_decay: float = 0.0
    """Per-step multiplicative decay of noise_sigma (0: off)."""
    pre_tanh_penalty: float = 1e-3
    """Weight of the actor's squared pre-tanh output in its loss (0: off)."""
    warmup_steps: int = 0
    """Uniform random actions for this many steps at the start (0: off)."""
    twin_critics: bool = False
    """TD3's clipped double-Q (off)."""
    target_noise: float = 0.0
    """TD3's target policy smoothing noise std (0: off)."""
    target_noise_clip: float = 0.5
    """Clip of the target smoothing noise."""
    policy_delay: int = 1
    """Actor and target updates every this many critic updates (1: DDPG)."""
    eval_every: int = 1
    """Greedy evaluation every this many episodes."""
    patience: int = 10
    """Stop an agent once its evaluation success has been 100 % this many evaluations in a row."""
    settle_after: int = 0
    """Stop an agent once its kept snapshot passes every evaluation plant and this many
    evaluations in a row have not beaten it (:func:`~ferl_ctrl.rl.ddpg.snapshot_score`;
    0: off).  Most agents reach 100 % once and then drift, so ``patience``'s run of 100 %
    evaluations rarely comes and they spend the rest of the budget on snapshots that are
    never kept; see the "Training"
    section of the deviations page for the measurements."""
    hold_tol: float = 0.05
    """Second key of the snapshot score: the share of evaluation plants held within this
    angle over the success window (rad), after the success share and before the return, so
    the kept policy holds the plant upright precisely (None: success share, then return)."""
    success_margin: float = 0.0
    """Seconds of head start the greedy evaluations ask for (0: the task's own test).  A
    snapshot counts a plant as swung up only if it holds it over the task's success window
    lengthened by this much, i.e. it arrives this much earlier than the test requires; the
    success share, the kept snapshot, the retries and the report all use that stricter test.
    Against failures that are late arrivals (the swing-up completes just after the deadline)."""
    seed: int = 0
    """Base seed (train_policies derives each agent's seed from it)."""
    budget: str = "agent"
    """How a lock-step group spends its steps: "agent" (each agent stops at ``total_steps``)
    or "pooled" (the group shares K x ``total_steps``: the steps an agent leaves unspent by
    stopping early go to the agents still training, each up to ``pool_cap`` x
    ``total_steps``).  Pooled results depend on how agents are grouped (as with
    ``fused_adam``), so DR seeds, which must each equal a run alone, refuse it."""
    pool_cap: float = 2.0
    """With ``budget="pooled"``: the most steps one agent may take, as a multiple of
    ``total_steps`` (>= 1)."""
    checkpoint_every: int = 10
    """Episodes between checkpoints (when a checkpoint path is given)."""
    threads: int = 1
    """torch.set_num_threads while training (1: small nets gain nothing from more; None: as is)."""
    fused_adam: bool = False
    """torch's fused Adam kernel: faster, but results then depend on how agents are grouped."""
    precision: str = "float32"
    """Arithmetic of the gradient updates: "float32", or "bfloat16" (the networks' forward and
    backward passes under ``torch.autocast`` in bfloat16, float32 master weights, losses and
    Adam).  bfloat16 is faster only on CPUs with bfloat16 matrix instructions (AVX-512 BF16,
    AMX) and far slower elsewhere; acting and the greedy evaluations stay in float32."""

    def __post_init__(self):
        for name in ("total_steps", "batch_size", "buffer_size", "policy_delay", "updates_per_step",
                     "eval_every", "checkpoint_every", "critic_act_hidden"):
            setattr(self, name, positive_int(getattr(self, name), name))
        for name in ("learning_starts", "warmup_steps", "patience", "settle_after"):
            setattr(self, name, positive_int(getattr(self, name), name, minimum=0))
        for name in ("actor_lr", "critic_lr", "tau", "noise_dt"):
            setattr(self, name, positive(getattr(self, name), name))
        if self.hold_tol is not None:
            self.hold_tol = positive(self.hold_tol, "hold_tol")
        self.success_margin = positive(self.success_margin, "success_margin", strict=False)
        for name in ("noise_sigma", "noise_theta", "noise_decay", "pre_tanh_penalty",
                     "target_noise", "target_noise_clip", "gamma"):
            setattr(self, name, positive(getattr(self, name), name, strict=False))
        if self.learning_starts > self.total_steps:
            raise FerlValueError(
                f"total_steps={self.total_steps} is below learning_starts="
                f"{self.learning_starts}: no gradient update would ever be made; give "
                "total_steps >= learning_starts"
            )
        if self.batch_size > self.buffer_size:
            raise FerlValueError(
                f"batch_size={self.batch_size} exceeds buffer_size={self.buffer_size}; give "
                "buffer_size >= batch_size"
            )
        if self.threads is not None:
            self.threads = positive_int(self.threads, "threads")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or \
                self.seed < 0:
            raise FerlArgument(f"seed must be an int >= 0, got {self.seed!r}")
        self.seed = int(self.seed)
        if self.gamma >= 1.0 or self.tau > 1.0:
            raise FerlValueError(f"need gamma < 1 and tau <= 1, got {self.gamma}, {self.tau}")
        choice(self.noise, "noise", {"ou", "gaussian", "none"})
        choice(self.precision, "precision", PRECISIONS)
        choice(self.budget, "budget", BUDGETS)
        self.pool_cap = positive(self.pool_cap, "pool_cap")
        if self.pool_cap < 1.0:
            raise FerlValueError(f"pool_cap must be >= 1 (a multiple of total_steps), got "
                                 f"{self.pool_cap!r}")
        self.actor_hidden = tuple(positive_int(h, "actor_hidden") for h in self.actor_hidden)
        self.critic_obs_hidden = tuple(positive_int(h, "critic_obs_hidden")
                                       for h in self.critic_obs_hidden)
        if not self.critic_obs_hidden:
            raise FerlValueError("critic_obs_hidden needs at least one layer")

    def to_dict(self):
        """The configuration as a JSON-ready dict."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


PRECISIONS = ("float32", "bfloat16")
"""Accepted ``DDPGConfig.precision`` values."""
BUDGETS = ("agent", "pooled")
"""Accepted ``DDPGConfig.budget`` values."""


def snapshot_score(success_fraction, offsets, mean_return, hold_tol):
    """The key snapshots and seeds are ranked by (larger is better), a tuple.

    ``(success share, share held within hold_tol, mean return)``; without
    ``hold_tol`` the middle key is left out.  ``offsets`` are the final offsets
    on the evaluation plants (:meth:`ferl_ctrl.rl.Task.final_offset`).

    Examples
    --------
    >>> import numpy as np
    >>> a = snapshot_score(1.0, np.array([0.02, 0.08]), -90.0, 0.05)
    >>> b = snapshot_score(1.0, np.array([0.02, 0.03]), -95.0, 0.05)
    >>> a < b                     # same success, b holds both plants within 0.05 rad
    True
    """
    ret = float(mean_return) if np.isfinite(mean_return) else -np.inf
    if hold_tol is None:
        return (float(success_fraction), ret)
    held = float(np.mean(np.asarray(offsets) <= hold_tol)) if np.size(offsets) else 0.0
    return (float(success_fraction), held, ret)




# ---------------------------------------------------------------- stacked networks
def _linear(x, w, b):
    """One stacked dense layer: x (K, B, in) @ w (K, in, out) + b (K, 1, out).

    A stack of one goes through torch's batched kernel as a stack of two:
    torch routes a batch of one matrix to another kernel whose rounding
    differs, and an agent's arithmetic must not depend on how many agents
    share its group (serial and parallel executors give bit-identical banks).
    """
    if x.shape[0] == 1:
        return torch.baddbmm(b.expand(2, -1, -1), x.expand(2, -1, -1), w.expand(2, -1, -1))[:1]
    return torch.baddbmm(b, x, w)


def _actor(p, obs, n_layers):
    """Stacked actor (MLPPolicy's network, ReLU): linear output z; returns (tanh z, z)."""
    z = mlp_forward(obs, [(p[f"actor.W{i}"], p[f"actor.b{i}"]) for i in range(n_layers)],
                    _linear, torch.relu)
    return torch.tanh(z), z


def _critic(p, obs, act, n_obs_layers):
    """Stacked two-branch critic (paper): obs 200 -> ReLU -> 100, act 100, sum, ReLU, linear."""
    h = mlp_forward(obs, [(p[f"critic.W{i}"], p[f"critic.b{i}"]) for i in range(n_obs_layers)],
                    _linear, torch.relu)
    h = torch.relu(h + _linear(act, p["critic.Wa"], p["critic.ba"]))
    return _linear(h, p["critic.Wq"], p["critic.bq"])[..., 0]


def _layer_sizes(cfg, n_obs, n_act):
    actor = [n_obs, *cfg.actor_hidden, n_act]
    shapes = {}
    for i in range(len(actor) - 1):
        shapes[f"actor.W{i}"] = (actor[i], actor[i + 1])
        shapes[f"actor.b{i}"] = (1, actor[i + 1])
    crit = [n_obs, *cfg.critic_obs_hidden]
    for i in range(len(crit) - 1):
        shapes[f"critic.W{i}"] = (crit[i], crit[i + 1])
        shapes[f"critic.b{i}"] = (1, crit[i + 1])
    shapes["critic.Wa"] = (n_act, crit[-1])
    shapes["critic.ba"] = (1, crit[-1])
    shapes["critic.Wq"] = (crit[-1], 1)
    shapes["critic.bq"] = (1, 1)
    return shapes


def _init_agent(rng, shapes, n_critics):
    """PyTorch's default nn.Linear init, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), from numpy."""
    out = {}
    fan_in = {}
    for name, shape in shapes.items():
        if ".W" in name:
            fan_in[name.replace(".W", ".b")] = shape[0]
    for c in range(n_critics if n_critics > 1 else 1):
        for name, shape in shapes.items():
            if c > 0 and not name.startswith("critic"):
                continue
            fi = shape[0] if ".W" in name else fan_in[name]
            bound = 1.0 / math.sqrt(fi)
            out.setdefault(name, []).append(rng.uniform(-bound, bound, shape))
    return out


class _Adam:
    """Adam on stacked tensors (``torch.optim.Adam``'s update, sliceable).

    By default the step is a handful of ``torch._foreach`` calls over all
    tensors (instead of seven elementwise ops per tensor): elementwise, so an
    agent's result does not depend on how many agents are stacked with it.
    ``fused=True`` calls torch's fused CPU Adam kernel (``torch._fused_adam_``,
    what ``torch.optim.Adam(fused=True)`` calls), about 3x faster again for
    the optimiser step (~15 % of a whole update), but its vectorised loop
    rounds the last elements of a tensor differently, so results then depend
    on the group size.
    """

    def __init__(self, params, lr, betas=(0.9, 0.999), eps=1e-8, fused=False):
        self.lr, self.betas, self.eps = lr, betas, eps
        self.m = [torch.zeros_like(p) for p in params]
        self.v = [torch.zeros_like(p) for p in params]
        self.t = 0
        self.fused = bool(fused) and hasattr(torch, "_fused_adam_")

    @torch.no_grad()
    def step(self, params, grads):
        b1, b2 = self.betas
        self.t += 1
        if self.fused:
            steps = [torch.tensor(float(self.t))] * len(params)
            torch._fused_adam_(params, list(grads), self.m, self.v, [], steps, lr=self.lr,
                               beta1=b1, beta2=b2, weight_decay=0.0, eps=self.eps,
                               amsgrad=False, maximize=False)
            return
        bias1 = 1 - b1**self.t
        bias2_sqrt = math.sqrt(1 - b2**self.t)
        torch._foreach_lerp_(self.m, list(grads), 1 - b1)
        torch._foreach_mul_(self.v, b2)
        torch._foreach_addcmul_(self.v, list(grads), list(grads), value=1 - b2)
        denom = torch._foreach_sqrt(self.v)
        torch._foreach_div_(denom, bias2_sqrt)
        torch._foreach_add_(denom, self.eps)
        torch._foreach_addcdiv_(params, self.m, denom, value=-self.lr / bias1)

    def keep(self, index, splits):
        self.m = [m[s(index)] for m, s in zip(self.m, splits)]
        self.v = [v[s(index)] for v, s in zip(self.v, splits)]


# ---------------------------------------------------------------- the trainer
class LockstepDDPG(LockstepState):
    """K DDPG agents trained in lock-step (see the module docstring).

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
    params : array_like, shape (K, n_p)
        Each agent's training plant (columns ``task.plant.param_names``).
    seeds : sequence of int, length K
        Each agent's seed (weights, noise, minibatches, sampled parameters).
    config : DDPGConfig
    eval_params : array_like, shape (K, E, n_p), optional
        Plants each agent's greedy policy is evaluated on (its own plant by
        default).  Snapshots are scored by the fraction of these plants swung
        up, then by the mean return; success means success on all E.
    space : ParameterSpace, optional
        Domain randomisation: each agent draws its plant from this box at every
        episode (``params`` is then only the initial draw).
    train_pool : array_like, shape (K, P, n_p), optional
        Local domain randomisation: each agent draws its plant of every
        episode uniformly from its own P plants (e.g. plants of its fuzzy cell).

    Examples
    --------
    Two agents, three 20-step episodes, checkpointed; a new trainer resumes from
    the file where the first stopped:

    >>> import os, tempfile
    >>> from ferl_ctrl.models import pendulum
    >>> from ferl_ctrl.rl import checkpoint
    >>> task = pendulum.swingup_task(steps=20, success_time=0.5)
    >>> cfg = DDPGConfig(total_steps=60, learning_starts=20, batch_size=8)
    >>> path = os.path.join(tempfile.mkdtemp(), "run.ckpt")
    >>> tr = LockstepDDPG(task, [[6.0, 1.0], [8.0, 2.0]], seeds=[0, 1], config=cfg)
    >>> res = tr.run(checkpoint=path, progress=False)
    >>> tr.done, tr.episodes, res.env_steps.tolist()
    (True, 3, [60, 60])
    >>> again = LockstepDDPG(task, [[6.0, 1.0], [8.0, 2.0]], seeds=[0, 1], config=cfg)
    >>> again.load_state_dict(checkpoint.load(path))
    >>> again.steps, again.done
    (60, True)
    """

    def __init__(self, task, params, seeds, config=None, eval_params=None, space=None,
                 train_pool=None):
        self.cfg = cfg = config if config is not None else DDPGConfig()
        if not isinstance(cfg, DDPGConfig):
            raise FerlArgument(f"config must be a DDPGConfig, got {type(cfg).__name__}")
        if cfg.total_steps < task.steps:
            raise FerlValueError(
                f"total_steps={cfg.total_steps} is less than one episode of {task.steps} "
                f"steps; give total_steps >= {task.steps}"
            )
        self.task = task
        self.eval_window = task.success_window + int(round(
            getattr(cfg, "success_margin", 0.0) / task.dt))
        if self.eval_window > task.steps + 1:
            raise FerlValueError(
                f"success_margin={cfg.success_margin} s lengthens the success window to "
                f"{self.eval_window} samples, more than an episode's {task.steps + 1}; give "
                f"success_margin <= {(task.steps + 1 - task.success_window) * task.dt:g} s"
            )
        params = task.plant.param_array(np.asarray(params, float))
        self.seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
        K = self.K = len(self.seeds)
        if params.shape[0] != K:
            raise FerlValueError(f"{params.shape[0]} parameter rows but {K} seeds")
        self.space = space
        if space is not None and train_pool is not None:
            raise FerlArgument("give space (domain randomisation) or train_pool, not both")
        self.train_pool = None
        if train_pool is not None:
            pool = np.asarray(train_pool, float)
            if pool.ndim != 3 or pool.shape[0] != K or pool.shape[2] != task.plant.n_params:
                raise FerlDimension(
                    f"train_pool must have shape ({K}, P, {task.plant.n_params}), "
                    f"got {pool.shape}"
                )
            self.train_pool = pool
        if eval_params is None:
            eval_params = params[:, None, :]
        self.eval_params = np.asarray(eval_params, float).reshape(K, -1, task.plant.n_params)
        E = self.eval_params.shape[1]
        self.n_obs, self.n_act = task.n_obs, task.plant.n_inputs
        self.n_actor = len(cfg.actor_hidden) + 1
        self.n_crit_obs = len(cfg.critic_obs_hidden)
        self.C = 2 if cfg.twin_critics else 1
        self.rngs = [np.random.default_rng(int(s)) for s in self.seeds]

        shapes = _layer_sizes(cfg, self.n_obs, self.n_act)
        per_agent = [_init_agent(r, shapes, self.C) for r in self.rngs]
        self.p = {}
        for name in shapes:
            arrs = [a for agent in per_agent for a in agent[name]]
            self.p[name] = torch.tensor(np.stack(arrs), dtype=torch.float32)
        self.actor_names = [n for n in shapes if n.startswith("actor")]
        self.critic_names = [n for n in shapes if n.startswith("critic")]
        self.target = {n: t.clone() for n, t in self.p.items()}
        self._leaves()
        self.actor_opt = _Adam([self.p[n] for n in self.actor_names], cfg.actor_lr,
                               fused=cfg.fused_adam)
        self.critic_opt = _Adam([self.p[n] for n in self.critic_names], cfg.critic_lr,
                                fused=cfg.fused_adam)

        cap = self.capacity = min(cfg.buffer_size, self.max_steps)
        self.buf = {"obs": torch.zeros(K, cap, self.n_obs), "act": torch.zeros(K, cap, self.n_act),
                    "rew": torch.zeros(K, cap), "obs2": torch.zeros(K, cap, self.n_obs)}
        self.env = VecPlantEnv(task, params)
        self.active = np.arange(K)          # global ids of agents still training
        self.steps = 0                      # env steps taken by every active agent
        self.updates = 0
        self.episodes = 0
        self.sigma = cfg.noise_sigma
        self.env_steps = np.zeros(K, dtype=np.int64)
        self.success = np.zeros(K, dtype=bool)
        self.steps_to_success = np.full(K, -1, dtype=np.int64)
        self.best_return = np.full(K, -np.inf)
        self.best_fraction = np.full(K, -1.0)
        self.plant_success = np.zeros((K, E), dtype=bool)
        self.plant_offset = np.full((K, E), np.inf)
        self.streak = np.zeros(K, dtype=np.int64)    # evaluations in a row at 100 %
        self.since_best = np.zeros(K, dtype=np.int64)  # evaluations since the kept snapshot
        self.kept_steps = np.full(K, -1, dtype=np.int64)  # env steps of the kept snapshot
        self.timing = dict.fromkeys(TIMING, 0.0)     # seconds per phase (see TIMING)
        self.best = [None] * K
        self.history = [[] for _ in range(K)]
        self.wall_time = 0.0
        self.resumed_wall_time = 0.0  # seconds trained before this process (a resumed run)
        self.timeline = []          # (wall_time, steps) at every checkpoint, for progress_of

    def _leaves(self):
        for t in self.p.values():
            t.requires_grad_(True)

    # ------------------------------------------------------------ one episode
    def _draw_episode(self):
        """Per-agent random numbers of one episode (the only loop over agents)."""
        cfg, T = self.cfg, self.task.steps
        U = cfg.updates_per_step
        eps, uni, smooth, warm, pars = [], [], [], [], []
        for k in self.active:
            r = self.rngs[k]
            if self.space is not None:
                pars.append(self.space.sample(1, seed=r)[0])
            elif self.train_pool is not None:
                pars.append(self.train_pool[k, r.integers(self.train_pool.shape[1])])
            eps.append(r.standard_normal((T, self.n_act)))
            warm.append(r.uniform(-1.0, 1.0, (T, self.n_act)))
            uni.append(r.random((T * U, cfg.batch_size)))
            if cfg.target_noise > 0:
                smooth.append(r.standard_normal((T * U, cfg.batch_size, self.n_act)))
        # a task with a start-state distribution: one draw per agent and episode (last, so
        # the other streams are those of a fixed-start task)
        self.ep_x0 = np.concatenate([self.task.sample_x0(1, self.rngs[k]) for k in self.active]) \
            if self.task.random_start else None
        self.ep_eps = np.stack(eps, axis=1)                               # (T, K, n_act)
        self.ep_warm = np.stack(warm, axis=1)
        self.ep_uni = torch.tensor(np.stack(uni, axis=1))                 # (T U, K, B) float64
        self.ep_smooth = torch.tensor(np.stack(smooth, axis=1), dtype=torch.float32) \
            if smooth else None                                            # (T U, K, B, n_act)
        return np.array(pars) if pars else None

    def train_episode(self):
        """Collect one episode per active agent, updating after every step."""
        cfg = self.cfg
        clock, tm = time.perf_counter, self.timing
        t0 = clock()
        pars = self._draw_episode()
        obs = self.env.reset_batch(params=pars, x0=self.ep_x0)
        noise = np.zeros((len(self.active), self.n_act))
        t1 = clock()
        tm["acting"] += t1 - t0
        for t in range(self.task.steps):
            # -- act: greedy actor + exploration noise on the normalised action
            if self.steps < cfg.warmup_steps:
                action = self.ep_warm[t]
            else:
                with torch.no_grad():
                    a, _ = _actor(self.p, torch.tensor(obs, dtype=torch.float32)[:, None],
                                  self.n_actor)
                action = a[:, 0].double().numpy()
                if cfg.noise == "ou":
                    noise = noise + cfg.noise_theta * (-noise) * cfg.noise_dt \
                        + self.sigma * math.sqrt(cfg.noise_dt) * self.ep_eps[t]
                    action = action + noise
                elif cfg.noise == "gaussian":
                    action = action + self.sigma * self.ep_eps[t]
                action = np.clip(action, -1.0, 1.0)
            t2 = clock()
            obs2, reward, _ = self.env.step_batch(action)
            t3 = clock()
            # -- store (never terminal: episodes are only truncated, so always bootstrap)
            i = self.steps % self.capacity
            self.buf["obs"][:, i] = torch.from_numpy(obs)
            self.buf["act"][:, i] = torch.from_numpy(action)
            self.buf["rew"][:, i] = torch.from_numpy(reward)
            self.buf["obs2"][:, i] = torch.from_numpy(obs2)
            obs = obs2
            self.steps += 1
            self.sigma *= 1.0 - cfg.noise_decay
            t4 = clock()
            if self.steps >= cfg.learning_starts:
                for j in range(cfg.updates_per_step):
                    self.update(t * cfg.updates_per_step + j)
            t5 = clock()
            tm["acting"] += t2 - t1
            tm["env_steps"] += t3 - t2
            tm["buffer"] += t4 - t3
            tm["updates"] += t5 - t4
            t1 = t5
        self.env_steps[self.active] = self.steps
        self.episodes += 1

    def _autocast(self):
        """Mixed precision of the updates' network passes (``DDPGConfig.precision``)."""
        if getattr(self.cfg, "precision", "float32") == "bfloat16":
            return torch.autocast("cpu", dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def update(self, t):
        """One gradient step of every active agent on its own minibatch."""
        cfg, p, tg = self.cfg, self.p, self.target
        size = min(self.steps, self.capacity)
        idx = (self.ep_uni[t] * size).long()                               # (K, B)
        rows = torch.arange(idx.shape[0])[:, None]
        o, a = self.buf["obs"][rows, idx], self.buf["act"][rows, idx]
        r, o2 = self.buf["rew"][rows, idx], self.buf["obs2"][rows, idx]
        oc, ac, o2c = (x.repeat_interleave(self.C, 0) for x in (o, a, o2))
        with torch.no_grad(), self._autocast():
            a2, _ = _actor(tg, o2, self.n_actor)
            if self.ep_smooth is not None:
                a2 = (a2 + (cfg.target_noise * self.ep_smooth[t]).clamp(
                    -cfg.target_noise_clip, cfg.target_noise_clip)).clamp(-1.0, 1.0)
            q2 = _critic(tg, o2c, a2.repeat_interleave(self.C, 0), self.n_crit_obs).float()
            q2 = q2.view(-1, self.C, q2.shape[-1]).amin(1)
            y = (r + cfg.gamma * q2).repeat_interleave(self.C, 0)
        with self._autocast():
            q = _critic(p, oc, ac, self.n_crit_obs).float()
        critic_loss = ((q - y) ** 2).mean(1).sum()
        crit = [p[n] for n in self.critic_names]
        grads = torch.autograd.grad(critic_loss, crit)
        self.critic_opt.step(crit, grads)
        self.updates += 1
        if self.updates % cfg.policy_delay:
            return
        act = [p[n] for n in self.actor_names]
        q1 = {n: p[n][:: self.C] for n in self.critic_names} if self.C > 1 else p
        with self._autocast():
            a_pi, z = _actor(p, o, self.n_actor)
            q_pi = _critic(q1, o, a_pi, self.n_crit_obs)
        actor_loss = (-q_pi.float().mean(1)).sum()
        if cfg.pre_tanh_penalty > 0:
            actor_loss = actor_loss + cfg.pre_tanh_penalty * (z.float()**2).mean((1, 2)).sum()
        grads = torch.autograd.grad(actor_loss, act)
        self.actor_opt.step(act, grads)
        with torch.no_grad():
            torch._foreach_lerp_([tg[n] for n in p], [p[n] for n in p], cfg.tau)

    # ------------------------------------------------------------ evaluation
    def evaluate(self):
        """Greedy episodes of every active agent on its evaluation plants.

        Episodes run to the end even beyond the model's valid region
        (``Stepper(terminate=False)``), as the committed banks were trained.

        Returns
        -------
        returns : ndarray (K_active,)
            Mean return over the agent's evaluation plants.
        success : ndarray of bool (K_active, E)
            Success on each evaluation plant.
        offset : ndarray (K_active, E)
            Final offset on each evaluation plant (:meth:`Task.final_offset`).
        """
        task = self.task
        ev = self.eval_params[self.active]                                 # (Ka, E, n_p)
        Ka, E = ev.shape[:2]
        x = np.tile(task.start_states(E), (Ka, 1)) if task.random_start else task.x0

        def greedy(x, psi):
            obs = torch.tensor(task.observe(x), dtype=torch.float32).view(Ka, E, -1)
            return _actor(self.p, obs, self.n_actor)[0].reshape(Ka * E, -1).double().numpy() \
                * task.u_max

        loop = Stepper(task.plant, x, ev.reshape(Ka * E, -1), task.dt, terminate=False)
        with torch.no_grad():
            states, ret = loop.run(greedy, task.steps, reward=task.reward)
        offset = task.final_offset(states, window=self.eval_window).reshape(Ka, E)
        return ret.reshape(Ka, E).mean(1), offset <= task.success_tol, offset

    def _snapshot(self, j):
        return {n: self.p[n][j].detach().numpy().copy() for n in self.actor_names}

    def _after_evaluation(self, returns, plant_ok, offset):
        """Keep each agent's best snapshot (:func:`snapshot_score`); stop the settled."""
        cfg = self.cfg
        frac = plant_ok.mean(1)
        ok = frac == 1.0
        for j, k in enumerate(self.active):
            self.history[k].append((int(self.steps), float(returns[j]), float(frac[j])))
            better = snapshot_score(frac[j], offset[j], returns[j], cfg.hold_tol) > \
                snapshot_score(self.best_fraction[k], self.plant_offset[k],
                               self.best_return[k], cfg.hold_tol)
            if ok[j] and not self.success[k]:
                self.steps_to_success[k] = self.steps
            self.since_best[k] = 0 if better else self.since_best[k] + 1
            if better:
                self.kept_steps[k] = self.steps
                self.best[k] = self._snapshot(j)
                self.best_return[k] = returns[j]
                self.best_fraction[k] = frac[j]
                self.plant_success[k] = plant_ok[j]
                self.plant_offset[k] = offset[j]
                self.success[k] |= bool(ok[j])
        self.streak[self.active] = np.where(ok, self.streak[self.active] + 1, 0)
        settled = self.streak[self.active] >= cfg.patience if cfg.patience > 0 else \
            np.zeros(len(ok), bool)
        if cfg.settle_after > 0:           # the kept snapshot passes all and is not beaten
            settled |= (self.best_fraction[self.active] == 1.0) & \
                (self.since_best[self.active] >= cfg.settle_after)
        if np.any(settled):
            self._keep(~settled)

    def _keep(self, mask):
        """Drop finished agents from every stacked tensor (compaction)."""
        idx = torch.from_numpy(np.flatnonzero(mask))
        C = self.C

        def sl(name):
            if name.startswith("critic") and C > 1:
                return lambda i: (i[:, None] * C + torch.arange(C)).reshape(-1)
            return lambda i: i

        for d in (self.p, self.target):
            for n in d:
                d[n] = d[n][sl(n)(idx)].detach().clone()
        self._leaves()
        self.actor_opt.keep(idx, [sl(n) for n in self.actor_names])
        self.critic_opt.keep(idx, [sl(n) for n in self.critic_names])
        for n in self.buf:
            self.buf[n] = self.buf[n][idx].clone()
        self.env.params = self.env.params[mask]
        self.env.num_envs = int(mask.sum())
        self.active = self.active[mask]

    # ------------------------------------------------------------ driver
    @property
    def max_steps(self):
        """The most env steps one agent may take (``total_steps``; pooled: x ``pool_cap``)."""
        cfg = self.cfg
        return cfg.total_steps if cfg.budget == "agent" else int(cfg.pool_cap * cfg.total_steps)

    @property
    def done(self):
        """True when the budget is spent or no agent is left training.

        ``budget="pooled"``: the group's K x ``total_steps`` would be exceeded by one
        more episode of the agents still training, or they reach :attr:`max_steps`.
        """
        if len(self.active) == 0 or self.steps + self.task.steps > self.max_steps:
            return True
        if self.cfg.budget == "agent":
            return False
        spent = int(self.env_steps.sum())
        return spent + len(self.active) * self.task.steps > self.K * self.cfg.total_steps

    def run(self, checkpoint=None, resume=True, progress=True):
        """Train until :attr:`done`; returns a :class:`~ferl_ctrl.rl.TrainResult`.

        Parameters
        ----------
        checkpoint : str or path, optional
            File written atomically every ``config.checkpoint_every`` episodes
            (and at the end); loaded first when it exists and ``resume``.
        resume : bool, optional
        progress : bool, optional
            Show a tqdm bar over episodes.
        """
        from . import checkpoint as ckpt

        if checkpoint is not None and resume and os.path.lexists(checkpoint):
            try:
                self.load_state_dict(ckpt.load(checkpoint, required=self._required_tensors()))
            except FerlValueError as err:
                raise ckpt.refusal(checkpoint, err) from None
        threads = torch.get_num_threads()
        if self.cfg.threads:
            torch.set_num_threads(self.cfg.threads)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=self.max_steps // self.task.steps, initial=self.episodes,
                       desc=f"DDPG x{self.K}", unit="ep", leave=False)
        try:
            while not self.done:
                t0 = time.perf_counter()
                self.train_episode()
                if self.episodes % self.cfg.eval_every == 0:
                    t1 = time.perf_counter()
                    self._after_evaluation(*self.evaluate())
                    self.timing["validation"] += time.perf_counter() - t1
                self.wall_time += time.perf_counter() - t0
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(active=len(self.active), solved=int(self.success.sum()))
                if checkpoint is not None and (
                        self.episodes % self.cfg.checkpoint_every == 0 or self.done):
                    self.timeline = (self.timeline + [(self.wall_time, int(self.steps))])[
                        -TIMELINE:]
                    t1 = time.perf_counter()
                    ckpt.save(checkpoint, self.state_dict())
                    spent = time.perf_counter() - t1
                    self.timing["checkpoints"] += spent
                    self.wall_time += spent
        finally:
            torch.set_num_threads(threads)
            if bar is not None:
                bar.close()
        return self.result()

    def result(self):
        """The kept weights and statistics of every agent."""
        weights = []
        for k in range(self.K):
            w = self.best[k]
            if w is None:  # never evaluated: the current weights (still active)
                j = int(np.flatnonzero(self.active == k)[0])
                w = self._snapshot(j)
            weights.append({n: (v[0] if ".b" in n else v) for n, v in w.items()})
        return TrainResult(weights, self.success.copy(), self.steps_to_success.copy(),
                          self.best_return.copy(), self.env_steps.copy(),
                          [list(h) for h in self.history], self.seeds.copy(), self.wall_time,
                          {"updates": self.updates, "episodes": self.episodes,
                           "resumed_wall_time": self.resumed_wall_time},
                          success_fraction=np.maximum(self.best_fraction, 0.0),
                          plant_success=self.plant_success.copy(),
                          plant_offset=self.plant_offset.copy(), algo="ddpg",
                          kept_steps=self.kept_steps.copy(), timing=dict(self.timing))


def train_ddpg(task, params, seeds, config=None, eval_params=None, space=None,
               checkpoint=None, resume=True, progress=True, train_pool=None):
    """Train K DDPG agents in lock-step; see :class:`LockstepDDPG`.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
    params : array_like, shape (K, n_p)
        Each agent's plant parameters (columns ``task.plant.param_names``).
    seeds : sequence of int, length K
    config : DDPGConfig, optional
    eval_params : array_like, shape (K, E, n_p), optional
    space : ParameterSpace, optional
        Domain randomisation box.
    checkpoint : path, optional
    resume : bool, optional
    progress : bool, optional
    train_pool : array_like, shape (K, P, n_p), optional
        Per-agent plants to draw each episode's plant from.

    Returns
    -------
    TrainResult
        ``algo="ddpg"``; ``weights[k]`` is the kept actor's arrays.

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> task = pendulum.swingup_task(steps=20, success_time=0.5)
    >>> cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    >>> res = train_ddpg(task, [[6.0, 1.0], [8.0, 2.0]], seeds=[0, 1], config=cfg,
    ...                  progress=False)
    >>> len(res.weights), res.weights[1]["actor.W2"].shape, res.success.tolist()
    (2, (100, 1), [False, False])
    """
    trainer = LockstepDDPG(task, params, seeds, config, eval_params=eval_params, space=space,
                           train_pool=train_pool)
    return trainer.run(checkpoint=checkpoint, resume=resume, progress=progress)
