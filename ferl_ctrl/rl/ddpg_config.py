"""Configuration of lock-step DDPG and the rule its snapshots are ranked by.

:class:`DDPGConfig` holds every hyper-parameter of :mod:`ferl_ctrl.rl.ddpg` (the
paper's values are the defaults); :func:`snapshot_score` is the key by which the
trainer keeps an agent's best snapshot and :func:`ferl_ctrl.train_policies` picks the
best of several seeds.  Kept apart from the trainer so that it reads top to bottom.
"""

from dataclasses import asdict, dataclass

import numpy as np

from ..checks import choice, positive, positive_int
from ..exceptions import FerlArgument, FerlValueError

__all__ = ["DDPGConfig", "PRECISIONS", "BUDGETS", "snapshot_score"]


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
    evaluations in a row have not beaten it (:func:`~ferl_ctrl.rl.ddpg_config.snapshot_score`;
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
