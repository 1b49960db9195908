"""train_policies: one policy per fuzzy centre, as a PolicyBank.

The paper trains one agent per cluster centre :math:`\\psi_k`
(":math:`K` agents ... trained independently ... allows parallel
training").  :func:`~ferl_ctrl.train_policies` trains the ``K x S`` agents (``S =
seeds_per_center``) in lock-step groups (:mod:`ferl_ctrl.rl.ddpg`) and returns
the :class:`ferl_ctrl.PolicyBank` with a :class:`~ferl_ctrl.rl.TrainingReport`
(:mod:`ferl_ctrl.rl.report`).

Cell validation (beyond the paper, which checks a policy at its centre only):
every greedy evaluation scores an agent on its centre plus ``validation``
plants drawn at random from its fuzzy cell (:mod:`ferl_ctrl.cells`) -- by the
fraction swung up first, then by the mean return.  Each agent keeps its
best-scoring snapshot and trains until its budget is spent or its score has
stayed at 100 % for ``DDPGConfig.patience`` evaluations; of the ``S`` seeds of
a centre the best by the same score is kept.  With ``train_on="cell"`` every
episode's plant is also drawn from the cell (a local domain randomisation).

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
>>> len(bank), bank[0].metadata["center"]
(2, {'l': 6.0, 'm': 1.0})

40 steps swing up nothing, so each centre was retrained once (``retries=1``)
with a fresh seed: two agents per centre, the better kept.

>>> report.retries.tolist(), report.success.shape
([1, 1], (2, 2))
"""

import os
import time
from dataclasses import replace

import numpy as np

from .. import safeio
from ..cells import VALIDATION
from ..checks import choice, positive, positive_int
from ..exceptions import FerlArgument, FerlDimension, FerlValueError, require
from ..params import ParameterSpace, as_param_array
from .report import TrainingReport

__all__ = ["train_policies", "agent_seed", "training_status"]

ALGOS = ("ddpg", "dr", "qlearning")
EXECUTORS = ("serial", "processes", "ray")
TRAIN_ON = ("center", "cell")
POOL_SIZE = 256
"""Cell plants per agent that ``train_on="cell"`` draws each episode's plant from."""
RETRIES = 1
"""Default rounds of retraining centres whose policy fails a validation plant."""
RETRY_SEED_STRIDE = 1_000_003
"""A retry round ``r`` trains with ``config.seed + r * RETRY_SEED_STRIDE``."""


def agent_seed(base, center, index):
    """The seed of agent ``(centre, index)`` derived from ``base``.

    Parameters
    ----------
    base : int
        The configuration's seed (one training trial).
    center : int
        Index of the centre.
    index : int
        Index of the agent among the centre's ``seeds_per_center``.

    Returns
    -------
    int
        A 32-bit seed (``numpy.random.SeedSequence`` of the three).

    Examples
    --------
    >>> agent_seed(0, 0, 0) == agent_seed(0, 0, 0) != agent_seed(0, 0, 1)
    True
    """
    return int(np.random.SeedSequence([int(base), int(center), int(index)])
               .generate_state(1, np.uint32)[0])


# ---------------------------------------------------------------- groups of agents
def _resumed_wall_time(results):
    """Seconds the groups trained before this call: they run side by side, so the longest."""
    return max((float(r.extra.get("resumed_wall_time", 0.0)) for r in results), default=0.0)


def _run_group(algo, task, params, seeds, config, eval_params, space, checkpoint, resume,
               progress, train_pool=None):
    """Train one lock-step group (top level so processes and Ray can call it)."""
    if algo == "qlearning":
        from .qlearning import train_qlearning

        return train_qlearning(task, params, seeds, config, progress=progress,
                               eval_params=eval_params)
    from .ddpg import LockstepDDPG

    trainer = LockstepDDPG(task, params, seeds, config, eval_params=eval_params, space=space,
                           train_pool=train_pool)
    return trainer.run(checkpoint=checkpoint, resume=resume, progress=progress)


def _check_checkpoint_grouping(folder, algo, names):
    """Refuse to start over silently when checkpoints of another grouping exist."""
    if folder is None or not os.path.isdir(folder):
        return
    found = sorted(f for f in os.listdir(folder)
                   if f.startswith(f"{algo}-agents") and f.endswith(".ckpt"))
    stray = [f for f in found if f not in names]
    if stray:
        raise FerlValueError(
            f"checkpoint_dir {folder!r} holds checkpoints of another grouping of agents "
            f"({stray}); this run groups them as {names}. Resume with the executor and "
            "n_workers that wrote them, or use an empty checkpoint_dir"
        )


def training_status(folder):
    """Progress of every lock-step checkpoint under ``folder``, for a run in the background.

    Every ``*.ckpt`` file below ``folder`` (a run's ``checkpoint_dir``, or a
    results folder holding several) is read with
    :func:`ferl_ctrl.rl.checkpoint.read_meta` -- its header only, so this is
    cheap and safe while the run writes -- and summarised by
    :func:`ferl_ctrl.rl.ddpg_state.progress_of`.

    Parameters
    ----------
    folder : str or path
        An existing folder.

    Returns
    -------
    list of dict
        One per checkpoint, sorted by path: the fields of
        ``progress_of`` (``agents``, ``seeds``, ``env_steps``,
        ``total_steps``, ``active``, ``success``, ``best_fraction``,
        ``wall_time``, ``steps_per_second``, ``remaining_seconds``, ``done``)
        plus ``path`` (relative to ``folder``), ``algo`` (from the file name
        ``{algo}-agents{a}-{b}.ckpt``) and ``modified`` (POSIX time of the last
        write).  A file that cannot
        be read carries ``error`` (its message) instead of the progress.

    Raises
    ------
    FerlValueError
        ``folder`` is not a folder.

    Examples
    --------
    >>> import tempfile
    >>> training_status(tempfile.mkdtemp())
    []
    """
    from . import checkpoint
    from .ddpg_state import progress_of

    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        raise FerlValueError(f"training_status needs an existing folder, got {folder!r}")
    found = []
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        found += [os.path.join(root, f) for f in sorted(files)
                  if f.endswith(".ckpt") and not f.startswith(".tmp-")]
    status = []
    for path in found:
        name = os.path.basename(path)
        rec = {"path": os.path.relpath(path, folder),
               "algo": name.split("-agents")[0] if "-agents" in name else None}
        try:
            rec["modified"] = os.path.getmtime(path)
            rec.update(progress_of(checkpoint.read_meta(path)))
        except (OSError, FerlValueError) as err:
            rec["error"] = str(err)
        status.append(rec)
    return status


def _split(n, parts):
    parts = max(1, min(parts, n))
    return [a for a in np.array_split(np.arange(n), parts) if a.size]


def _default_config(algo):
    if algo == "qlearning":
        from .qlearning import QLearningConfig

        return QLearningConfig()
    from .ddpg_config import DDPGConfig

    return DDPGConfig()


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


def train_policies(task, centers, algo="ddpg", config=None, seeds_per_center=1,
                   executor="serial", checkpoint_dir=None, resume=True, progress=True,
                   n_workers=None, space=None, ray_address=None, validation=VALIDATION,
                   validation_seed=None, train_on="center", subset=None, retries=RETRIES,
                   retry_below=1.0, hard_plants=None, dr_seeds=None, **kwargs):
    """Train one policy per centre and return them as a PolicyBank.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
        E.g. ``pendulum.swingup_task(u_max=30.0)``; its plant may be any
        system :func:`ferl_ctrl.as_plant` converts (the task converts it when
        made).  Each policy's metadata records the task's sample time
        (``"dt"``), which :class:`~ferl_ctrl.FuzzyEnsemble` carries.
    centers : FuzzyPartition, array_like (K, d) or dict
        Training plants, columns ``task.plant.param_names``.  A
        :class:`~ferl_ctrl.FuzzyPartition` also defines the cells (largest
        membership); plain centres get the cells of a partition over them in
        ``space`` (``task.plant.default_space`` by default), i.e. the nearest
        centre on normalised axes.  Ignored by ``algo="dr"`` (may be None).
    algo : {"ddpg", "dr", "qlearning"}, optional
        ``"dr"``: DDPG with the plant drawn from ``space`` every episode (the
        paper's domain-randomisation baseline); one policy, validated on
        ``validation`` plants drawn at random from ``space`` plus its centre.
    config : DDPGConfig or QLearningConfig, optional
        The paper's hyper-parameters by default.
    seeds_per_center : int, optional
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
        Randomisation box for ``algo="dr"`` and the box cells are drawn from
        (by default the space of ``centers`` when it is a partition that has one,
        else ``task.plant.default_space``).
    ray_address : str, optional
    validation : int, optional
        Validation plants per centre drawn at random from its cell
        (:data:`ferl_ctrl.cells.VALIDATION`, 64; 0: the centre only, the
        paper's check).  Each snapshot and seed is scored by the fraction of
        the centre and these plants swung up, then by the mean return.
    validation_seed : int, optional
        Seed of the validation plants (derived from ``config.seed`` by
        default; the same for every seed of a centre).
    train_on : {"center", "cell"}, optional
        ``"center"``: every episode at the centre (the paper); ``"cell"``:
        each episode's plant drawn from the centre's cell (256 plants per
        agent, seeded).
    subset : sequence of int, optional
        Train only these centres of ``centers`` (their cells still those of
        all the centres): how :func:`ferl_ctrl.refine_ensemble` trains a new
        or weak centre alone.
    retries : int, optional
        Rounds of retraining (1; 0: none, the paper).  After training, every
        centre whose kept policy swings up less than ``retry_below`` of its
        evaluation plants (centre and validation plants) gets ``S`` new agents
        with fresh seeds, on the same evaluation plants; the best of all its
        agents by the same score is kept.  A round trains only those centres,
        so it costs nothing when every policy passes.  Ignored by
        ``algo="dr"``.
    retry_below : float, optional
        Evaluation success fraction under which a centre is retrained (1.0:
        any failed validation plant).
    hard_plants : array_like (n, d), optional
        Plants every trained centre must also swing up: appended to each
        centre's evaluation plants (so they count in its score) and, with
        ``train_on="cell"``, a quarter of each agent's episode pool is drawn
        from them.  How :func:`ferl_ctrl.refine_ensemble` retrains a cell on
        the plants where the ensemble fails.
    dr_seeds : sequence of int, optional
        ``algo="dr"`` only: train one DR policy per seed, all in one
        lock-step run.  Policy ``j`` is the policy of a run alone with
        ``config.seed = dr_seeds[j]``: the same agent seeds, first plant,
        episode plants and validation plants, so independent DR trials share
        the batched updates (how the trials runner trains its DR seeds).
        Default: ``(config.seed,)``, one policy.

    Returns
    -------
    bank : ferl_ctrl.PolicyBank
        K policies (``len(dr_seeds)`` for ``"dr"``), metadata holding the
        centre, the seed, the training result and the configuration.
    report : TrainingReport

    Examples
    --------
    Two centres, a budget far too small to swing up (the real one is 60 000 steps
    per agent): each policy is an MLP on the task's observation, its metadata the
    centre it was trained at.

    >>> from ferl_ctrl.models import pendulum
    >>> from ferl_ctrl.rl import DDPGConfig
    >>> task = pendulum.swingup_task(steps=20, success_time=0.5)
    >>> cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    >>> bank, report = train_policies(task, [[6.0, 1.0], [8.0, 2.0]], config=cfg,
    ...                               retries=0, progress=False)
    >>> len(bank), type(bank[1]).__name__, bank[1].metadata["center"]
    (2, 'MLPPolicy', {'l': 8.0, 'm': 2.0})
    """
    if kwargs:
        raise FerlArgument(f"train_policies() got unknown keyword(s) {sorted(kwargs)!r}")
    if dr_seeds is not None and algo != "dr":
        raise FerlArgument(f"dr_seeds is for algo='dr' only, got algo={algo!r}")
    retries = positive_int(retries, "retries", minimum=0)
    retry_below = positive(retry_below, "retry_below", strict=False)
    if retry_below > 1:
        raise FerlValueError(f"retry_below must be a fraction in [0, 1], got {retry_below!r}")
    t0 = time.perf_counter()
    config = config if config is not None else _default_config(algo)
    if algo == "dr" and getattr(config, "budget", "agent") != "agent":
        raise FerlValueError(f"DR seeds must each equal a run alone, so their group cannot "
                             f"pool its budget; give DDPGConfig(budget='agent'), got "
                             f"budget={config.budget!r}")
    bank, report = _train_once(task, centers, algo, config, seeds_per_center, executor,
                               checkpoint_dir, resume, progress, n_workers, space,
                               ray_address, validation, validation_seed, train_on, subset,
                               hard_plants=hard_plants, dr_seeds=dr_seeds)
    report.retries = np.zeros(len(report.chosen), dtype=int)
    prior = report.resumed_wall_time                     # trained before a resume
    if algo == "dr" or retries == 0:
        report.wall_time = time.perf_counter() - t0 + prior
        return bank, report
    base = config.seed
    rounds = np.zeros(len(report.chosen), dtype=int)
    for r in range(1, retries + 1):
        score = report.plant_success[np.arange(len(report.chosen)), report.chosen].mean(1)
        weak = np.flatnonzero(score < retry_below)
        if weak.size == 0:
            break
        if progress:
            print(f"retry round {r}: retraining centres {weak.tolist()} (evaluation success "
                  f"{np.round(score[weak], 3).tolist()})")
        cfg = replace(config, seed=int(base) + RETRY_SEED_STRIDE * r)
        sub = weak if subset is None else np.asarray(subset, dtype=int).reshape(-1)[weak]
        new_bank, new = _train_once(
            task, centers, algo, cfg, seeds_per_center, executor,
            None if checkpoint_dir is None else os.path.join(checkpoint_dir, f"retry{r}"),
            resume, progress, n_workers, space, ray_address, validation,
            validation_seed, train_on, sub, vseed_base=base, hard_plants=hard_plants)
        prior += new.resumed_wall_time
        bank, report = _merge_retry(bank, report, new_bank, new, weak, config)
        rounds[weak] += 1
    report.retries = rounds
    report.wall_time = time.perf_counter() - t0 + prior
    report.resumed_wall_time = prior
    return bank, report


def _best_seed(plant_ok, plant_off, best_return, hold_tol):
    """Index of the best of S agents (rows) by :func:`~ferl_ctrl.rl.ddpg_config.snapshot_score`."""
    from .ddpg_config import snapshot_score

    scores = [snapshot_score(ok.mean(), off, ret, hold_tol)
              for ok, off, ret in zip(plant_ok, plant_off, best_return)]
    return int(max(range(len(scores)), key=lambda i: (scores[i], i)))   # ties: the last


def _kept_steps(report):
    """A report's ``kept_steps``, all -1 (unknown) when it records none."""
    if report.kept_steps is None:
        return np.full(np.shape(report.seeds), -1, dtype=np.int64)
    return report.kept_steps


def _merge_retry(bank, report, new_bank, new, weak, config):
    """Append the retried agents of centres ``weak`` as extra seeds; keep the best."""
    from ..bank import PolicyBank

    K = len(report.chosen)
    n_new = new.seeds.shape[1]

    def widen(old, add, fill):
        out = np.concatenate([old, np.full((K, n_new) + old.shape[2:], fill, dtype=old.dtype)],
                             axis=1)
        out[weak, old.shape[1]:] = add
        return out

    fields = {
        "seeds": widen(report.seeds, new.seeds, -1),
        "success": widen(report.success, new.success, False),
        "steps_to_success": widen(report.steps_to_success, new.steps_to_success, -1),
        "best_return": widen(report.best_return, new.best_return, np.nan),
        "env_steps": widen(report.env_steps, new.env_steps, 0),
        "plant_success": widen(report.plant_success, new.plant_success, False),
        "plant_offset": widen(report.plant_offset, new.plant_offset, np.inf),
        "kept_steps": widen(_kept_steps(report), _kept_steps(new), -1),
    }
    width = report.seeds.shape[1]
    history = [list(h) + ([[]] * n_new) for h in report.history]
    chosen = report.chosen.copy()
    policies = list(bank.policies)
    for j, k in enumerate(weak):
        history[k][width:] = new.history[j]
        c = _best_seed(fields["plant_success"][k], fields["plant_offset"][k],
                       fields["best_return"][k], getattr(config, "hold_tol", None))
        if c >= width:
            policies[k] = new_bank[j]
        chosen[k] = c
    timing = dict(report.timing)
    for key, sec in new.timing.items():
        timing[key] = timing.get(key, 0.0) + sec
    merged = replace(report, chosen=chosen, history=history, timing=timing, **fields)
    return PolicyBank(policies), merged


def _train_once(task, centers, algo, config, seeds_per_center, executor, checkpoint_dir,
                resume, progress, n_workers, space, ray_address, validation, validation_seed,
                train_on, subset, vseed_base=None, hard_plants=None, dr_seeds=None):
    """One training pass (see :func:`~ferl_ctrl.train_policies`; ``vseed_base``: the seed the
    validation plants derive from when ``config.seed`` is a retry's)."""
    from ..bank import PolicyBank

    t0 = time.perf_counter()
    from ..fuzzy import FuzzyPartition
    from ..rl.task import Task

    if not isinstance(task, Task):
        raise FerlArgument(
            f"task must be a ferl_ctrl.rl.Task (e.g. pendulum.swingup_task()), got "
            f"{type(task).__name__}"
        )
    algo = choice(algo, "algo", ALGOS)
    executor = choice(executor, "executor", EXECUTORS)
    train_on = choice(train_on, "train_on", TRAIN_ON)
    S = positive_int(seeds_per_center, "seeds_per_center")
    n_val = positive_int(validation, "validation", minimum=0)
    plant = task.plant
    if not np.all(np.isfinite(task.u_max)):
        raise FerlValueError(
            f"plant {plant.name!r} has unbounded inputs {list(plant.input_names)} (input_bounds "
            f"{plant.input_bounds[1].tolist()}); the policies' actions are scaled by the bounds: "
            f"give input_bounds=(low, high) to fc.as_plant / fc.from_iosys")
    config = config if config is not None else _default_config(algo)
    expected = "QLearningConfig" if algo == "qlearning" else "DDPGConfig"
    if type(config).__name__ != expected:
        raise FerlArgument(f"algo={algo!r} takes a {expected}, got {type(config).__name__}")
    if space is None:
        own = getattr(centers, "space", None) if isinstance(centers, FuzzyPartition) else None
        space = plant.default_space if own is None or \
            set(own.names) != set(plant.param_names) else \
            ParameterSpace(**{n: tuple(own.bounds[n]) for n in plant.param_names})
    if not isinstance(space, ParameterSpace) or space.names != plant.param_names:
        raise FerlDimension(
            f"space must be a ParameterSpace over {plant.param_names}, got {space!r}"
        )
    def rngs(base):
        vseed = np.random.SeedSequence([int(base), 0xCE11]) if validation_seed is None \
            else np.random.SeedSequence([int(validation_seed)])
        return [np.random.default_rng(s) for s in vseed.spawn(2)]

    val_rng, pool_rng = rngs(config.seed if vseed_base is None else vseed_base)
    pool = None
    if algo == "dr":
        bases = [config.seed] if dr_seeds is None else list(dr_seeds)
        if not bases:
            raise FerlValueError("dr_seeds must hold at least one seed, got an empty sequence")
        bases = [positive_int(b, "dr_seeds", minimum=0) for b in bases]
        if len(set(bases)) < len(bases):
            raise FerlValueError(f"dr_seeds must be distinct, got {list(dr_seeds)!r}")
        centers = np.repeat(space.center()[None], len(bases), axis=0)
        ev = np.stack([np.concatenate([centers[:1], space.sample(n_val, seed=rngs(b)[0])
                                       if n_val else np.empty((0, plant.n_params))])
                       for b in bases])                                     # (K, E, d)
    else:
        if centers is None:
            raise FerlArgument(f"algo={algo!r} needs centers (K, {plant.n_params})")
        if isinstance(centers, FuzzyPartition):
            if centers.names != plant.param_names:
                raise FerlDimension(
                    f"the partition's parameters {centers.names} must be the plant's "
                    f"{plant.param_names}"
                )
            part, centers = centers, centers.centers
        else:
            part = None
        centers, _ = as_param_array(centers, plant.param_names, where="centers")
        centers = plant.param_array(centers)
        idx = np.arange(len(centers))
        if subset is not None:
            idx = np.asarray(subset, dtype=int).reshape(-1)
            if idx.size == 0 or idx.min() < 0 or idx.max() >= len(centers):
                raise FerlValueError(
                    f"subset must hold indices in [0, {len(centers)}), got {subset!r}"
                )
        if n_val or train_on == "cell":
            from ..cells import cell_partition, sample_cells

            part = part if part is not None else cell_partition(centers, space)
        ev = centers[idx, None, :]
        if n_val:
            cells = sample_cells(part, n_val, seed=val_rng, space=space, cells=idx)
            ev = np.concatenate([ev, cells], 1)
        if train_on == "cell":
            pool = sample_cells(part, POOL_SIZE, seed=pool_rng, space=space, cells=idx)
        if hard_plants is not None:
            hard, _ = as_param_array(hard_plants, plant.param_names, where="hard_plants")
            hard = plant.param_array(hard)
            ev = np.concatenate([ev, np.broadcast_to(hard, (len(idx),) + hard.shape)], 1)
            if pool is not None:                 # a quarter of the pool: the hard plants
                n_hard = POOL_SIZE // 4
                pick = pool_rng.integers(0, len(hard), size=(len(idx), n_hard))
                pool[:, :n_hard] = hard[pick]
        centers = centers[idx]
    K = centers.shape[0]
    if algo == "dr":                          # DR policy k: agent (0, s) of its own base seed
        seeds = np.array([[agent_seed(b, 0, s) for s in range(S)] for b in bases])
    else:
        seeds = np.array([[agent_seed(config.seed, k, s) for s in range(S)] for k in range(K)])
    params = np.repeat(centers, S, axis=0)                     # agent i = (k, s) = i // S, i % S
    eval_params = np.repeat(ev, S, axis=0)                     # (K S, E, d)
    train_pool = None if pool is None else np.repeat(pool, S, axis=0)
    flat_seeds = seeds.reshape(-1)
    if algo == "dr":
        params = np.concatenate([space.sample(S, seed=int(seeds[k, 0])) for k in range(K)])
    n_agents = K * S

    if n_workers is not None:
        n_workers = positive_int(n_workers, "n_workers")
    parts = 1 if executor == "serial" else (n_workers or os.cpu_count() or 1)
    groups = _split(n_agents, parts)
    jobs = []
    names = [f"{algo}-agents{g[0]}-{g[-1]}.ckpt" for g in groups]
    if checkpoint_dir is not None and algo != "qlearning" and resume:
        _check_checkpoint_grouping(checkpoint_dir, algo, names)
    for g, name in zip(groups, names):
        ck = None
        if checkpoint_dir is not None and algo != "qlearning":
            os.makedirs(checkpoint_dir, exist_ok=True)
            ck = os.path.join(checkpoint_dir, name)
        jobs.append((algo, task, params[g], flat_seeds[g], config, eval_params[g],
                     space if algo == "dr" else None, ck, resume,
                     progress and executor == "serial",
                     None if train_pool is None else train_pool[g]))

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

    t_sel = time.perf_counter()
    success, steps = cat("success"), cat("steps_to_success")
    kept_steps = cat("kept_steps") if all(r.kept_steps is not None for r in results) else \
        np.full((K, S), -1, dtype=np.int64)
    timing = {}
    for r in results:
        for key, sec in (r.timing or {}).items():
            timing[key] = timing.get(key, 0.0) + float(sec)
    best_return, env_steps = cat("best_return"), cat("env_steps")
    E = eval_params.shape[1]
    plant_ok = np.concatenate([np.asarray(r.plant_success) for r in results]).reshape(K, S, E)
    plant_off = np.concatenate([np.asarray(r.plant_offset) for r in results]).reshape(K, S, E)
    weights = [w for r in results for w in r.weights]
    history = [h for r in results for h in r.history]
    frac = plant_ok.mean(2)
    hold_tol = getattr(config, "hold_tol", None)
    chosen = np.array([_best_seed(plant_ok[k], plant_off[k], best_return[k], hold_tol)
                       for k in range(K)])
    names = plant.param_names
    cfg_dict = config.to_dict()
    versions = safeio.versions()
    policies = []
    for k in range(K):
        i = k * S + int(chosen[k])
        meta = {
            "algo": algo, "task": task.name, "center": dict(zip(names, centers[k].tolist())),
            "param_names": list(names), "seed": int(flat_seeds[i]),
            "success": bool(success[k, chosen[k]]),
            "steps_to_success": int(steps[k, chosen[k]]),
            "greedy_return": float(best_return[k, chosen[k]])
            if np.isfinite(best_return[k, chosen[k]]) else None,
            "validation_success": float(frac[k, chosen[k]]),
            "validation_plants": int(E), "train_on": train_on,
            "env_steps": int(env_steps[k, chosen[k]]), "config": cfg_dict, "versions": versions,
            "dt": float(task.dt),
        }
        if algo == "dr":
            meta["space"] = {n: list(b) for n, b in space.bounds.items()}
        policies.append(_make_policy(algo, task, weights[i], config, meta))
    report = TrainingReport(
        algo=algo, centers=centers, param_names=names, seeds=seeds, success=success,
        steps_to_success=steps, best_return=best_return, env_steps=env_steps, chosen=chosen,
        wall_time=time.perf_counter() - t0 + _resumed_wall_time(results), config=cfg_dict,
        executor=executor, resumed_wall_time=_resumed_wall_time(results),
        history=[history[k * S:(k + 1) * S] for k in range(K)], eval_params=ev,
        plant_success=plant_ok, plant_offset=plant_off, train_on=train_on,
        kept_steps=kept_steps, timing=timing,
    )
    if timing:
        report.timing["selection"] = time.perf_counter() - t_sel
    return PolicyBank(policies), report
