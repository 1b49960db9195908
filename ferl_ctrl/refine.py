"""Refine an ensemble until it fails on at most a target share of plants.

The paper fixes K before training.  :func:`~ferl_ctrl.refine_ensemble` instead measures
the ensemble on a validation sample of the parameter space, finds where it
fails, and spends a budget of environment steps where it helps:

1. evaluate the fused controller (``fusion``, default the paper's eq. combo)
   greedily on ``n_validation`` random plants of the space (seeded; never the
   paper's test grid) and on ``n_check`` further *check* plants;
2. stop when the failure share on the check plants is ``<= target`` or the
   budget cannot pay for another round;
3. take the cell (largest membership) holding most failures and try a move
   there: *focus* (retrain its policy on the failing plants: they join its
   validation plants and a quarter of its training episodes), *retrain* (fresh
   seeds at the centre) or *add* (a centre at the medoid of the failing plants,
   normalised axes, with its own policy; the trained centres stay fixed, so
   only the new policy is trained);
4. keep the move only if the fused ensemble then fails on fewer validation
   plants (``accept="improve"``): a policy that is better on its own cell can
   still fuse worse with its neighbours.  A move kept back is not tried again
   for that cell; the other moves, then the next cell by failures, are; repeat.

The check plants are a second seeded sample that no move trains on or is
chosen by.  The validation plants cannot tell when to stop: a focus move
trains on their failures and a move is kept when it fails fewer of them, so
their failure share falls faster than the ensemble's failure on new plants
(one refinement reached 0.40 % on them and 0.80 % on held-out plants).
``n_check=0`` stops on the validation plants, as the refinement did before.

The history records, per round, K, the validation and check failure shares, the
cumulative environment steps, the move tried, its failure and whether it was kept.

Examples
--------
A synthetic bank whose second policy is useless around m = 2.5 kg: the first
round evaluates, finds the failures, and adds or retrains there (here with a
budget of zero the history shows only the measurement):

>>> import numpy as np, ferl_ctrl as fc
>>> from ferl_ctrl.models import pendulum
>>> task = pendulum.swingup_task(u_max=50.0, steps=40, success_time=0.5)
>>> part = fc.FuzzyPartition([[7.0, 1.0], [7.0, 2.0]], space=pendulum.default_space())
>>> zero = fc.CallablePolicy(lambda x: np.zeros((len(x), 1)), 1)
>>> bank, part2, hist = fc.refine_ensemble(task, part, fc.PolicyBank([zero, zero]),
...                                        target=0.0, budget=0, n_validation=50)
>>> hist[0]["n_clusters"], hist[0]["failure"], hist[-1]["action"]
(2, 1.0, 'budget spent')
"""

import time

import numpy as np

from .cells import VALIDATION
from .checks import choice, positive, positive_int
from .exceptions import FerlArgument, FerlValueError

__all__ = ["refine_ensemble", "validation_failures"]

ACTIONS = ("add", "retrain", "focus", "auto")


def validation_failures(task, controller, plants):
    """Greedy episodes of ``controller`` on ``plants`` -> failure mask (N,) and offsets (N,).

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
        Start state (its fixed draws :meth:`~ferl_ctrl.rl.Task.start_states`
        for a task with a start distribution), horizon, plant and success test.
    controller : callable
        ``controller(x, psi) -> u`` (an ensemble, a policy ...).
    plants : ndarray (N, d)
        Parameters, columns ``task.plant.param_names``.
    """
    from .sim import rollout

    x0 = task.start_states(len(plants)) if task.random_start else task.x0   # fixed draws
    res = rollout(task.plant, controller, plants, x0, task.steps)
    off = task.final_offset(res.states)
    return off > task.success_tol, off


def _medoid(z):
    """Index of the point with the least summed distance to the others."""
    d = np.sqrt(((z[:, None] - z[None]) ** 2).sum(-1))
    return int(np.argmin(d.sum(1)))


def _next_move(task, policies, plants, cells, fail, action, retrain_threshold, tried):
    """(cell, "retrain" | "add") to try next, or (None, None) when every failing cell is spent.

    Cells are taken by decreasing number of validation failures; a cell's move
    is the requested ``action``, or for ``"auto"`` a retraining when its own
    policy fails more than ``retrain_threshold`` of the cell, else an added
    centre; a move that was kept back before is not tried again (the other
    one is, under ``"auto"``).
    """
    counts = np.bincount(cells[fail], minlength=len(policies))
    for cell in np.argsort(-counts, kind="stable"):
        cell = int(cell)
        if counts[cell] == 0:
            break
        if action != "auto":
            if cell not in tried[action]:
                return cell, action
            continue
        own_fail, _ = validation_failures(task, policies[cell], plants[cells == cell])
        order = (("focus", "retrain", "add") if own_fail.mean() > retrain_threshold
                 else ("focus", "add", "retrain"))
        for move in order:
            if cell not in tried[move]:
                return cell, move
    return None, None


def refine_ensemble(task, partition, bank, target=0.005, budget=None, n_validation=1000,
                    n_check=None, seed=None, config=None, seeds=2, fusion="fcm",
                    agreement_tol=None,
                    agreement_units="action",
                    action="auto", retrain_threshold=0.05, cell_validation=VALIDATION,
                    max_rounds=20, executor="serial", accept="improve", progress=False,
                    **kwargs):
    """Add or retrain local policies where the ensemble fails, down to ``target``.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
        Training and evaluation task (e.g. ``pendulum.swingup_task(u_max=50)``).
    partition : FuzzyPartition
        The trained centres (kept fixed); must carry its ``space``.
    bank : PolicyBank
        One policy per centre.
    target : float, optional
        Failure share on the check plants to reach (0.005 = 0.5 %).
    budget : int, optional
        Environment steps the refinement may spend (default: 2 rounds of
        ``seeds`` agents at ``config.total_steps``); 0 only measures.
    n_validation : int, optional
        Random validation plants of ``partition.space``: where failures are
        looked for (a focus move trains on them) and moves are judged.
    n_check : int, optional
        Random check plants of ``partition.space``, drawn apart from the
        validation plants and used only to decide when to stop (default: as
        many as ``n_validation``; 0: stop on the validation plants).
    seed : int, optional
        Seed of the validation and check plants (default 7919); the new agents of round
        ``r`` are seeded ``seed + config.seed + 1000 r``.
    config : DDPGConfig, optional
        Configuration of every new agent (its ``seed`` is replaced per round).
    seeds : int, optional
        Agents trained per new or retrained centre (the best is kept).
    fusion, agreement_tol, agreement_units : optional
        Of the :class:`FuzzyEnsemble` being refined (refine it as it will be
        used: the trials evaluate with ``agreement_tol=0.5,
        agreement_units="range"``).
    action : {"auto", "focus", "add", "retrain"}, optional
        ``"focus"``: retrain the worst cell's policy on the plants where the
        ensemble fails (they join its validation plants and a quarter of its
        episodes, the rest drawn from its cell); ``"retrain"``: retrain it at
        its centre with fresh seeds; ``"add"``: add a centre at the medoid of
        the failures.  ``"auto"``: per cell, focus first, then retrain when the
        cell's own policy fails on more than ``retrain_threshold`` of it, else
        add, skipping moves that were kept back.
    retrain_threshold : float, optional
    cell_validation : int, optional
        Cell plants each new agent is validated on (see
        :func:`train_policies`).
    max_rounds : int, optional
    executor : str, optional
        Of :func:`train_policies`.
    accept : {"improve", "always"}, optional
        ``"improve"``: a new or retrained policy is kept only when the fused
        ensemble then fails on fewer validation plants (a better local policy
        can still make the fusion worse with its neighbours); a move kept back
        is not tried again for that cell.  ``"always"``: keep every move.
    progress : bool, optional

    Returns
    -------
    bank : PolicyBank
    partition : FuzzyPartition
    history : list of dict
        Per round: ``round, n_clusters, failure`` (validation plants),
        ``check_failure`` (check plants; None when ``n_check=0``),
        ``env_steps, wall_time`` of the ensemble so far, then the move tried,
        ``action, cell, center``, the fused validation failure with it,
        ``candidate_failure``, the new agent's ``per_center`` row (as in
        :meth:`ferl_ctrl.rl.TrainingReport.per_center`) and whether it was
        ``kept`` (``"new"``) or not (``"old"``); the last row's action says
        why it stopped.

    Examples
    --------
    ``budget=0`` only measures: two model-based swing-ups, each designed for its
    centre's pendulum, fused over 20 validation plants (a real refinement trains
    new DDPG agents where this fails):

    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(6), 2, space=space, seed=0)
    >>> law = fc.EnergySwingUp(u_max=50.0)
    >>> bank = fc.PolicyBank([fc.CallablePolicy(
    ...     lambda x, c=c: law(x, np.tile(c, (len(x), 1))), 1, u_max=50.0)
    ...     for c in part.centers])
    >>> bank, part, history = refine_ensemble(pendulum.swingup_task(u_max=50.0), part,
    ...                                       bank, budget=0, n_validation=20, n_check=0)
    >>> history[-1]["failure"], history[-1]["action"]
    (0.45, 'budget spent')
    """
    from .bank import PolicyBank
    from .ensemble import FuzzyEnsemble
    from .fuzzy import FuzzyPartition
    from .rl.ddpg_config import DDPGConfig
    from .rl.task import Task
    from .rl.train import train_policies

    if kwargs:
        raise FerlArgument(f"refine_ensemble() got unknown keyword(s) {sorted(kwargs)!r}")
    if not isinstance(task, Task):
        raise FerlArgument(f"task must be a ferl_ctrl.rl.Task, got {type(task).__name__}")
    if not isinstance(partition, FuzzyPartition) or partition.space is None:
        raise FerlArgument("partition must be a FuzzyPartition with a space (its box), got "
                           f"{partition!r}")
    if not isinstance(bank, PolicyBank) or len(bank) != partition.n_clusters:
        raise FerlValueError(
            f"bank must be a PolicyBank with one policy per centre ({partition.n_clusters}), "
            f"got {bank!r}"
        )
    target = positive(target, "target", strict=False)
    if target >= 1:
        raise FerlValueError(f"target is a failure share in [0, 1), got {target!r}")
    action = choice(action, "action", ACTIONS)
    accept = choice(accept, "accept", ("improve", "always"))
    seeds = positive_int(seeds, "seeds")
    n_validation = positive_int(n_validation, "n_validation")
    n_check = n_validation if n_check is None else positive_int(n_check, "n_check", minimum=0)
    max_rounds = positive_int(max_rounds, "max_rounds", minimum=0)
    retrain_threshold = positive(retrain_threshold, "retrain_threshold", strict=False)
    config = config if config is not None else DDPGConfig()
    if not isinstance(config, DDPGConfig):
        raise FerlArgument(f"config must be a DDPGConfig, got {type(config).__name__}")
    per_round = seeds * config.total_steps
    budget = 2 * per_round if budget is None else positive_int(budget, "budget", minimum=0)
    seed = 7919 if seed is None else int(seed)
    space = partition.space
    plants = space.sample(n_validation, seed=np.random.default_rng([seed, 1]))
    checks = space.sample(n_check, seed=np.random.default_rng([seed, 2])) if n_check else None
    t0 = time.perf_counter()
    spent = 0
    history = []
    policies = list(bank)
    tried = {"retrain": set(), "add": set(), "focus": set()}   # kept back: not tried again

    def fused_failures(pols, part, where=plants):
        ens = FuzzyEnsemble(PolicyBank(pols), part, fusion=fusion, agreement_tol=agreement_tol,
                            agreement_units=agreement_units)
        return validation_failures(task, ens, where)[0]

    def check_failure(pols, part):
        return None if checks is None else float(fused_failures(pols, part, checks).mean())

    fail = fused_failures(policies, partition)
    check = check_failure(policies, partition)
    for rnd in range(max_rounds + 1):
        row = {"round": rnd, "n_clusters": partition.n_clusters, "failure": float(fail.mean()),
               "check_failure": check, "env_steps": int(spent),
               "wall_time": time.perf_counter() - t0}
        history.append(row)
        stop = fail.mean() if check is None else check
        if progress:
            print(f"refine round {rnd}: K={partition.n_clusters} failure {fail.mean():.2%}"
                  + ("" if check is None else f", check {check:.2%}")
                  + f" ({spent} env steps)")
        if stop <= target:
            row["action"] = "target reached"
            break
        if spent + per_round > budget:
            row["action"] = "budget spent"
            break
        if rnd == max_rounds:
            row["action"] = "max_rounds"
            break
        cells = partition.nearest(plants)
        worst, todo = _next_move(task, policies, plants, cells, fail, action,
                                 retrain_threshold, tried)
        if worst is None:
            row["action"] = "nothing left to try"
            break
        in_cell = cells == worst
        # new agents: seeded by the trial (config.seed) and the round, so that the
        # refinements of independent trials never share an agent's seed
        cfg = DDPGConfig(**{**config.to_dict(),
                            "seed": seed + int(config.seed) + 1000 * (rnd + 1)})
        # retries=0 below: the refinement decides and budgets its own retraining
        if todo == "add":
            bad = plants[fail & in_cell]
            centre = bad[_medoid(space.normalize(bad))]
            cand_part = partition.with_centers(np.vstack([partition.centers, centre]))
            new_bank, rep = train_policies(task, cand_part, subset=[cand_part.n_clusters - 1],
                                           config=cfg, seeds_per_center=seeds,
                                           executor=executor, validation=cell_validation,
                                           space=space, progress=progress, retries=0)
            cand = policies + [new_bank[0]]
            row.update(action="add", cell=worst, center=centre.tolist())
        elif todo == "focus":
            # retrain the cell on the plants where the ensemble fails: they join its
            # validation plants and a quarter of its episodes
            new_bank, rep = train_policies(task, partition, subset=[worst], config=cfg,
                                           seeds_per_center=seeds, executor=executor,
                                           validation=cell_validation, space=space,
                                           progress=progress, retries=0, train_on="cell",
                                           hard_plants=plants[fail & in_cell])
            cand_part, cand = partition, list(policies)
            cand[worst] = new_bank[0]
            row.update(action="focus", cell=worst, center=partition.centers[worst].tolist(),
                       hard_plants=int((fail & in_cell).sum()))
        else:
            new_bank, rep = train_policies(task, partition, subset=[worst], config=cfg,
                                           seeds_per_center=seeds, executor=executor,
                                           validation=cell_validation, space=space,
                                           progress=progress, retries=0)
            cand_part, cand = partition, list(policies)
            cand[worst] = new_bank[0]
            row.update(action="retrain", cell=worst,
                       center=partition.centers[worst].tolist())
        spent += int(rep.env_steps.sum())
        row["per_center"] = rep.to_dict()["per_center"][0]    # the new agent's training row
        cand_fail = fused_failures(cand, cand_part)
        row["candidate_failure"] = float(cand_fail.mean())
        if accept == "always" or cand_fail.mean() < fail.mean():
            partition, policies, fail = cand_part, cand, cand_fail
            check = check_failure(policies, partition)
            row["kept"] = "new"
        else:
            tried[todo].add(worst)
            row["kept"] = "old"
    return PolicyBank(policies), partition, history

