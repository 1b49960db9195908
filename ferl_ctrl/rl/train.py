"""train_policies: one policy per fuzzy centre, as a PolicyBank.

The paper trains one agent per cluster centre :math:`\\psi_k`
(":math:`K` agents ... trained independently ... allows parallel
training").  :func:`train_policies` trains the ``K x S`` agents (``S =
seeds_per_centre``) in lock-step groups (:mod:`ferl_ctrl.rl.ddpg`), keeps per
centre the seed whose greedy policy did best on that centre (success first,
then return) and returns the :class:`ferl_ctrl.PolicyBank` with a
:class:`TrainingReport`.

Agent seeds are derived from ``(config.seed, centre, seed index)`` with
``numpy.random.SeedSequence``, so the same configuration gives the same
policies whichever executor ran them and however agents were grouped.

Examples
--------
>>> import numpy as np
>>> from ferl_ctrl.models import pendulum
>>> from ferl_ctrl.rl import DDPGConfig
>>> task = pendulum.swingup_task(steps=20, success_time=0.5)
>>> cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
>>> bank, report = train_policies(task, [[6.0, 1.0], [8.0, 2.0]], config=cfg, progress=False)
>>> len(bank), report.success.shape, bank[0].metadata["centre"]
(2, (2, 1), {'l': 6.0, 'm': 1.0})
"""

import json
import os
import platform
import time
from dataclasses import dataclass, field

import numpy as np

from .._validate import choice, positive_int
from ..exceptions import FerlArgument, FerlDimension, require
from ..params import ParameterSpace, as_param_array

__all__ = ["TrainingReport", "train_policies", "agent_seed"]

ALGOS = ("ddpg", "dr", "qlearning")
EXECUTORS = ("serial", "processes", "ray")


def agent_seed(base, centre, index):
    """The seed of agent ``(centre, index)`` derived from ``base``.

    Examples
    --------
    >>> agent_seed(0, 0, 0) == agent_seed(0, 0, 0) != agent_seed(0, 0, 1)
    True
    """
    return int(np.random.SeedSequence([int(base), int(centre), int(index)])
               .generate_state(1, np.uint32)[0])


@dataclass
class TrainingReport:
    """What :func:`train_policies` did, per centre and seed.

    Attributes
    ----------
    algo : str
    centers : ndarray, shape (K, d)
        Training plants, columns ``param_names``.
    param_names : tuple of str
    seeds : ndarray of int, shape (K, S)
    success : ndarray of bool, shape (K, S)
        Greedy success of each agent's kept policy on its evaluation plants.
    steps_to_success : ndarray of int, shape (K, S)
        Environment steps at first success (-1: none).
    best_return : ndarray, shape (K, S)
    env_steps : ndarray of int, shape (K, S)
    chosen : ndarray of int, shape (K,)
        Seed index kept for each centre.
    wall_time : float
        Seconds for the whole call.
    config : dict
    executor : str
    history : list
        Per centre, per seed: ``(env_steps, greedy_return, success)`` list.
    """

    algo: str
    centers: np.ndarray
    param_names: tuple
    seeds: np.ndarray
    success: np.ndarray
    steps_to_success: np.ndarray
    best_return: np.ndarray
    env_steps: np.ndarray
    chosen: np.ndarray
    wall_time: float
    config: dict
    executor: str
    history: list = field(default_factory=list, repr=False)

    @property
    def centre_success(self):
        """Whether each centre ended with a successful policy, shape (K,)."""
        return self.success[np.arange(len(self.chosen)), self.chosen]

    def summary(self):
        """A few lines for a console."""
        ok = self.success
        steps = self.steps_to_success[ok]
        med = f"{np.median(steps):.0f}" if steps.size else "-"
        return (f"{self.algo}: {int(ok.sum())}/{ok.size} agents succeeded "
                f"(median {med} steps); {int(self.centre_success.sum())}/{len(self.chosen)} "
                f"centres have a successful policy; {self.wall_time:.0f} s ({self.executor})")

    def to_dict(self):
        """JSON-ready dict."""
        out = {}
        for k, v in self.__dict__.items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        out["param_names"] = list(self.param_names)
        return out

    def save(self, path):
        """Write :meth:`to_dict` as JSON."""
        with open(path, "w") as f:
            json.dump(self.to_dict(), f, indent=1)


# ---------------------------------------------------------------- groups of agents
def _run_group(algo, task, params, seeds, config, eval_params, space, checkpoint, resume,
               progress):
    """Train one lock-step group (top level so processes and Ray can call it)."""
    if algo == "qlearning":
        from .qlearning import train_qlearning

        return train_qlearning(task, params, seeds, config, progress=progress)
    from .ddpg import LockstepDDPG

    trainer = LockstepDDPG(task, params, seeds, config, eval_params=eval_params, space=space)
    return trainer.run(checkpoint=checkpoint, resume=resume, progress=progress)


def _split(n, parts):
    parts = max(1, min(parts, n))
    return [a for a in np.array_split(np.arange(n), parts) if a.size]


def _default_config(algo):
    if algo == "qlearning":
        from .qlearning import QLearningConfig

        return QLearningConfig()
    from .ddpg import DDPGConfig

    return DDPGConfig()


def _versions():
    import torch

    import ferl_ctrl

    return {"ferl_ctrl": ferl_ctrl.__version__, "torch": torch.__version__,
            "numpy": np.__version__, "python": platform.python_version()}


def _make_policy(algo, task, weights, config, meta):
    from ..policy import MLPPolicy, TabularPolicy

    if algo == "qlearning":
        q, bins, actions = weights
        return TabularPolicy(q, bins, actions, observation=config.observation, metadata=meta)
    n = len([k for k in weights if k.startswith("actor.W")])
    Ws = [weights[f"actor.W{i}"].T for i in range(n)]
    bs = [weights[f"actor.b{i}"] for i in range(n)]
    return MLPPolicy(Ws, bs, hidden_activation="relu", output_activation="tanh",
                     u_max=task.u_max, observation=task.observation, metadata=meta)


def train_policies(task, centers, algo="ddpg", config=None, seeds_per_centre=1,
                   executor="serial", checkpoint_dir=None, resume=True, progress=True,
                   n_workers=None, space=None, ray_address=None, **kwargs):
    """Train one policy per centre and return them as a PolicyBank.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
        E.g. ``pendulum.swingup_task(u_max=30.0)``.
    centers : array_like (K, d) or dict
        Training plants (e.g. ``FuzzyPartition.centers``), columns
        ``task.plant.param_names``.  Ignored by ``algo="dr"`` (may be None).
    algo : {"ddpg", "dr", "qlearning"}, optional
        ``"dr"``: DDPG with the plant drawn from ``space`` every episode (the
        paper's domain-randomisation baseline); one policy, evaluated on a
        3 x 3 grid of ``space``.
    config : DDPGConfig or QLearningConfig, optional
        The paper's hyper-parameters by default.
    seeds_per_centre : int, optional
        S agents per centre; the best (success, then greedy return on that
        centre) is kept.
    executor : {"serial", "processes", "ray"}, optional
        ``"serial"``: all agents in one lock-step group in this process;
        ``"processes"``: ``n_workers`` groups in a process pool; ``"ray"``:
        ``n_workers`` groups as Ray tasks (extra ``ray``; ``ray_address`` is
        passed to ``ray.init`` unless Ray is already initialised).
    checkpoint_dir : path, optional
        One atomic checkpoint per group, resumed when ``resume``.
    resume : bool, optional
    progress : bool, optional
        tqdm bar (serial executor).
    n_workers : int, optional
        Groups for the parallel executors (``os.cpu_count()`` by default).
    space : ParameterSpace, optional
        Randomisation box for ``algo="dr"`` (``task.plant.default_space`` by
        default).
    ray_address : str, optional

    Returns
    -------
    bank : ferl_ctrl.PolicyBank
        K policies (one for ``"dr"``), metadata holding the centre, the seed,
        the training result and the configuration.
    report : TrainingReport
    """
    if kwargs:
        raise FerlArgument(f"train_policies() got unknown keyword(s) {sorted(kwargs)!r}")
    from ..policy import PolicyBank

    t0 = time.perf_counter()
    algo = choice(algo, "algo", ALGOS)
    executor = choice(executor, "executor", EXECUTORS)
    S = positive_int(seeds_per_centre, "seeds_per_centre")
    plant = task.plant
    config = config if config is not None else _default_config(algo)
    expected = "QLearningConfig" if algo == "qlearning" else "DDPGConfig"
    if type(config).__name__ != expected:
        raise FerlArgument(f"algo={algo!r} takes a {expected}, got {type(config).__name__}")
    eval_params = None
    if algo == "dr":
        space = space if space is not None else plant.default_space
        if not isinstance(space, ParameterSpace) or space.names != plant.param_names:
            raise FerlDimension(
                f"space must be a ParameterSpace over {plant.param_names}, got {space!r}"
            )
        centers = space.center()[None]
        grid = space.grid(3)
        eval_params = np.broadcast_to(grid, (S, *grid.shape))
    else:
        if centers is None:
            raise FerlArgument(f"algo={algo!r} needs centers (K, {plant.n_params})")
        space = None
        centers, _ = as_param_array(centers, plant.param_names, where="centers")
        centers = plant.param_array(centers)
    K = centers.shape[0]
    seeds = np.array([[agent_seed(config.seed, k, s) for s in range(S)] for k in range(K)])
    params = np.repeat(centers, S, axis=0)                     # agent i = (k, s) = i // S, i % S
    flat_seeds = seeds.reshape(-1)
    if algo == "dr":
        params = space.sample(K * S, seed=flat_seeds[0])
    n_agents = K * S

    parts = 1 if executor == "serial" else (n_workers or os.cpu_count() or 1)
    groups = _split(n_agents, parts)
    jobs = []
    for g in groups:
        ck = None
        if checkpoint_dir is not None and algo != "qlearning":
            os.makedirs(checkpoint_dir, exist_ok=True)
            ck = os.path.join(checkpoint_dir, f"{algo}-agents{g[0]}-{g[-1]}.ckpt")
        ev = None if eval_params is None else eval_params[g]
        jobs.append((algo, task, params[g], flat_seeds[g], config, ev, space, ck, resume,
                     progress and executor == "serial"))

    if executor == "serial":
        results = [_run_group(*job) for job in jobs]
    elif executor == "processes":
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(max_workers=len(jobs), mp_context=ctx) as pool:
            results = list(pool.map(_run_group, *zip(*jobs)))
    else:
        ray = require("ray", "ray")
        if not ray.is_initialized():
            ray.init(address=ray_address, include_dashboard=False, log_to_driver=False)
        remote = ray.remote(_run_group)
        results = ray.get([remote.remote(*job) for job in jobs])

    # ---------------------------------------------------------------- gather
    def cat(attr):
        return np.concatenate([np.asarray(getattr(r, attr)) for r in results]).reshape(K, S)

    success, steps = cat("success"), cat("steps_to_success")
    best_return, env_steps = cat("best_return"), cat("env_steps")
    weights = [w for r in results for w in r.weights]
    history = [h for r in results for h in r.history]
    score = np.where(success, 1.0, 0.0) * 1e12 + np.nan_to_num(best_return, neginf=-1e11)
    chosen = np.argmax(score, axis=1)
    names = plant.param_names
    cfg_dict = config.to_dict()
    versions = _versions()
    policies = []
    for k in range(K):
        i = k * S + int(chosen[k])
        meta = {
            "algo": algo, "task": task.name, "centre": dict(zip(names, centers[k].tolist())),
            "param_names": list(names), "seed": int(flat_seeds[i]),
            "success": bool(success[k, chosen[k]]),
            "steps_to_success": int(steps[k, chosen[k]]),
            "greedy_return": float(best_return[k, chosen[k]]),
            "env_steps": int(env_steps[k, chosen[k]]), "config": cfg_dict, "versions": versions,
        }
        if algo == "dr":
            meta["space"] = {n: list(b) for n, b in space.bounds.items()}
        policies.append(_make_policy(algo, task, weights[i], config, meta))
    report = TrainingReport(
        algo=algo, centers=centers, param_names=names, seeds=seeds, success=success,
        steps_to_success=steps, best_return=best_return, env_steps=env_steps, chosen=chosen,
        wall_time=time.perf_counter() - t0, config=cfg_dict, executor=executor,
        history=[history[k * S:(k + 1) * S] for k in range(K)],
    )
    return PolicyBank(policies), report
