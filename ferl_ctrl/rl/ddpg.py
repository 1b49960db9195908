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

The stacked networks and Adam are in :mod:`ferl_ctrl.rl.stacked`, the
hyper-parameters in :mod:`ferl_ctrl.rl.ddpg_config`, the checkpoint state in
:mod:`ferl_ctrl.rl.ddpg_state`.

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

import numpy as np
import torch

from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..sim import Stepper
from .ddpg_config import DDPGConfig, snapshot_score
from .ddpg_state import TIMELINE, TIMING, LockstepState
from .envs import VecPlantEnv
from .result import TrainResult
from .stacked import StackedAdam, actor, critic, init_agent, layer_shapes

__all__ = ["LockstepDDPG", "train_ddpg"]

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
            cfg.success_margin / task.dt))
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

        shapes = layer_shapes(cfg, self.n_obs, self.n_act)
        per_agent = [init_agent(r, shapes, self.C) for r in self.rngs]
        self.p = {}
        for name in shapes:
            arrs = [a for agent in per_agent for a in agent[name]]
            self.p[name] = torch.tensor(np.stack(arrs), dtype=torch.float32)
        self.actor_names = [n for n in shapes if n.startswith("actor")]
        self.critic_names = [n for n in shapes if n.startswith("critic")]
        self.target = {n: t.clone() for n, t in self.p.items()}
        self._leaves()
        self.actor_opt = StackedAdam([self.p[n] for n in self.actor_names], cfg.actor_lr,
                               fused=cfg.fused_adam)
        self.critic_opt = StackedAdam([self.p[n] for n in self.critic_names], cfg.critic_lr,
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
                    a, _ = actor(self.p, torch.tensor(obs, dtype=torch.float32)[:, None],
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
        if self.cfg.precision == "bfloat16":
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
            a2, _ = actor(tg, o2, self.n_actor)
            if self.ep_smooth is not None:
                a2 = (a2 + (cfg.target_noise * self.ep_smooth[t]).clamp(
                    -cfg.target_noise_clip, cfg.target_noise_clip)).clamp(-1.0, 1.0)
            q2 = critic(tg, o2c, a2.repeat_interleave(self.C, 0), self.n_crit_obs).float()
            q2 = q2.view(-1, self.C, q2.shape[-1]).amin(1)
            y = (r + cfg.gamma * q2).repeat_interleave(self.C, 0)
        with self._autocast():
            q = critic(p, oc, ac, self.n_crit_obs).float()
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
            a_pi, z = actor(p, o, self.n_actor)
            q_pi = critic(q1, o, a_pi, self.n_crit_obs)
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
            return actor(self.p, obs, self.n_actor)[0].reshape(Ka * E, -1).double().numpy() \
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
