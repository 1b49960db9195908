"""Training trials and their statistics: a resumable runner (issue 11).

A *trial* is one bank of K DDPG policies (or tabular Q-learning policies,
``algo="qlearning"``) trained on the same fuzzy partition
(``fcm_seed`` fixed) with a new trainer seed, or one domain-randomisation (DR)
policy trained with a new seed and the same total environment-step budget as
one ensemble (``K x`` the steps of one agent).  :func:`run_trials` trains what
is missing and evaluates every trial on two plant sets:

* ``"grid"`` -- the paper's 40 x 40 grid over l in [6, 8] m, m in [0.5, 2.5] kg;
* ``"heldout"`` -- a held-out uniform random sample of the same box
  (1000 plants by default), drawn with the *test seed*
  :data:`ferl_ctrl.experiments.failures.HELDOUT_SEED`
  (``numpy.random.SeedSequence(20261212)``), which no training, validation
  or refinement draw uses.

Methods of an ensemble trial: ``ferl`` (fusion ``"fcm"`` with the agreement
rule), ``ferl_hull``, ``nearest``, ``ferl_switched`` (beyond the paper: the
nearest centre's policy while swinging up, the ``ferl`` blend within
``upright_angle`` of upright), ``ferl_validated`` (beyond the paper: the
policy the bank's :class:`~ferl_ctrl.ValidityMap`, built on 2000 validation
plants, chooses; trials evaluated before it existed lack it), every policy of
the bank alone (``single-<k>``) and the model-based ``oracle``; a DR trial
evaluates ``dr``.
For each method and set the trial JSON keeps every plant's final offset
(largest :math:`|\\operatorname{wrap}\\theta|` over the final 5 s; ``null`` when
the state became NaN), so success at any tolerance can be recomputed, plus
the failure at 0.1 rad, the failure-vs-tolerance curve and the median offset
of the successes.

``best_single`` is the single policy with the lowest failure on the *other*
set (ties: lowest index): on the grid it is chosen on the held-out plants and
vice versa, so no figure selects a policy on the plants it is reported on.

Layout of ``out_dir``::

    banks/pendulum-c{K}-s{seed}/     trained banks (pretrained layout), reused
    banks/pendulum-dr-s{seed}/
    checkpoints/...                  resumable training checkpoints
    trials/c{K}-s{seed}.json         one evaluated trial (written atomically)
    trials/dr-s{seed}.json
    summary.json, summary.md         statistics over all trial JSONs present
    trials_box.png, trials_tolerance.png

The summary (recomputed after every trial) reports per method and set the
median over trials with a bootstrap 95 % interval, the paired comparisons of
:func:`ferl_ctrl.stats.compare` (FERL against nearest, FERLHull, DR and the
best single policy; exact Wilcoxon signed-rank, Holm within each set; DR
trial ``s`` is paired with ensemble trial ``s``), the median
failure-vs-tolerance curves and the training cost (env steps, wall time) of
each kind of bank (:mod:`ferl_ctrl.experiments.trial_summary`, whose
:func:`~ferl_ctrl.experiments.trial_summary.markdown` renders it).

Command line::

    ferl reproduce trials --clusters 10 --seeds 0-4 --dr-seeds 0-4 --out DIR
    ferl reproduce trials --clusters 10 --out DIR --evaluate-only
"""

import argparse
import json
import os
import re
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np

from .. import safeio
from ..exceptions import FerlArgument, FerlValueError, require
from .pretrain import PretrainConfig
from .trial_summary import SETS, manifest_cost, markdown, write_summary
from .trials_config import TRIAL_EXECUTORS, TrialsConfig, parse_box, parse_seeds

__all__ = ["TrialsConfig", "parse_box", "parse_seeds", "run_trials", "evaluate_trial",
           "publish_trials", "main"]

TRIAL_FORMAT = "ferl-trial/1"


# ----------------------------------------------------------------------------- files

def _bank_name(kind, K, seed):
    return f"pendulum-dr-s{seed}" if kind == "dr" else f"pendulum-c{K}-s{seed}"


def _trial_name(kind, K, seed):
    return f"dr-s{seed}" if kind == "dr" else f"c{K}-s{seed}"


def _found_seeds(banks_dir, kind, K):
    prefix = "pendulum-dr-s" if kind == "dr" else f"pendulum-c{K}-s"
    if not os.path.isdir(banks_dir):
        return ()
    seeds = [int(d[len(prefix):]) for d in os.listdir(banks_dir)
             if d.startswith(prefix) and d[len(prefix):].isdigit()
             and os.path.isfile(os.path.join(banks_dir, d, "manifest.json"))]
    return tuple(sorted(seeds))


# ----------------------------------------------------------------------------- training

_DR_SHARED = ("u_max", "box", "fcm_seed")
"""Fields of the trials' bank that a DR bank shares beside the learner's settings."""


def _pretrain_config(cfg, kind, seed):
    """The bank settings of trial ``seed``: ``cfg.bank`` with that agent seed, or for a DR
    trial its agent, ``u_max``, ``box`` and ``fcm_seed`` with K x the steps and validation
    plants (the rest the PretrainConfig defaults; the agent's ``budget`` always "agent": a
    DR seed is one agent, and the ensemble's pooled budget is the same K x steps)."""
    b = cfg.bank
    if kind != "dr":
        return b.with_agent(seed=seed)
    agent = replace(b.agent, seed=seed, total_steps=b.n_clusters * b.agent.total_steps,
                    budget="agent")
    return PretrainConfig(**{n: getattr(b, n) for n in _DR_SHARED}, n_clusters=2, agent=agent,
                          validation=b.n_clusters * b.validation)


def _default_train(kind, bank_dir, pretrain_config, checkpoint_dir, executor, progress,
                   source=None):
    from .pretrain import refine_pendulum_bank, train_pendulum_bank, train_pendulum_dr

    if source is not None:
        refine_pendulum_bank(source, bank_dir, pretrain_config, executor=executor,
                             progress=progress)
    elif kind == "dr":
        train_pendulum_dr(bank_dir, pretrain_config, checkpoint_dir=checkpoint_dir,
                          progress=progress)
    else:
        train_pendulum_bank(bank_dir, pretrain_config, executor=executor,
                            checkpoint_dir=checkpoint_dir, progress=progress)


def _default_train_dr(bank_dirs, pretrain_configs, checkpoint_dir, executor, progress):
    from .pretrain import train_pendulum_dr_seeds

    train_pendulum_dr_seeds(bank_dirs, pretrain_configs, checkpoint_dir=checkpoint_dir,
                            executor=executor, progress=progress)


def _default_load(bank_dir):
    from .. import pretrained

    pre = pretrained.load(os.path.basename(bank_dir), path=bank_dir)
    return pre.bank, pre.partition, pre.manifest


# ----------------------------------------------------------------------------- evaluation

def _best_single(sets):
    """Per set, the single policy with the lowest failure on the other set."""
    out = {}
    for name, other in (("grid", "heldout"), ("heldout", "grid")):
        singles = [m for m in sets[other]["methods"] if m.startswith("single-")]
        if not singles:
            continue
        singles.sort(key=lambda m: int(m.split("-")[1]))
        chosen = min(singles, key=lambda m: sets[other]["methods"][m]["failure"])
        out[name] = {"policy": chosen, "chosen_on": other,
                     "failure_on_selection": sets[other]["methods"][chosen]["failure"]}
    return out


def evaluate_trial(bank, partition, config=None, dr_policy=None, manifest=None):
    """Evaluate one trial (an ensemble bank, or a DR policy) on both plant sets.

    Parameters
    ----------
    bank : PolicyBank or None
        The K policies of an ensemble trial (None for a DR trial).
    partition : FuzzyPartition or None
        Their fuzzy partition.
    config : TrialsConfig, optional
        Its evaluation settings are used.
    dr_policy : Policy, optional
        The DR policy of a DR trial.
    manifest : dict, optional
        The bank's manifest (its cost is copied).

    Returns
    -------
    dict
        The trial record (see the module docs): ``"sets" -> set -> {"n",
        "plants", "methods" -> method -> {"failure", "failure_vs_tol",
        "median_offset_success", "n", "final_offset"}}``, ``"best_single"``,
        ``"cost"``, ``"evaluation"`` and ``"eval_wall_time_s"``; ``"omitted"``
        names a method left out and why (``ferl_hull`` when the K centres
        span no hull, e.g. K = 2 in a 2-D space).

    Examples
    --------
    A tiny evaluation (2 x 2 grid, 4 held-out plants, no validity map) of
    model-based stand-ins (:func:`~ferl_ctrl.experiments.failures.center_oracle_bank`):

    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.experiments.failures import center_oracle_bank
    >>> from ferl_ctrl.experiments.pretrain import PretrainConfig
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    >>> cfg = TrialsConfig(PretrainConfig(n_clusters=3), grid=2, heldout=4, validity_plants=0)
    >>> rec = evaluate_trial(center_oracle_bank(part), part, cfg)
    >>> rec["kind"], rec["n_clusters"], {s: v["n"] for s, v in rec["sets"].items()}
    ('ferl', 3, {'grid': 4, 'heldout': 4})
    >>> {m: v["failure"] for m, v in rec["sets"]["heldout"]["methods"].items()}
    {'ferl': 0.5, 'ferl_hull': 0.5, 'nearest': 0.5, 'ferl_switched': 0.5, 'oracle': 0.0,
     'single-0': 0.75, 'single-1': 0.25, 'single-2': 0.25}
    >>> rec["best_single"]["grid"]                  # chosen on the other set
    {'policy': 'single-1', 'chosen_on': 'heldout', 'failure_on_selection': 0.25}

    A DR trial evaluates its one policy, here the swing-up designed for the box's centre:

    >>> law = fc.EnergySwingUp(u_max=50.0)
    >>> swing = fc.CallablePolicy(lambda x: law(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
    ...                           u_max=50.0)
    >>> dr = evaluate_trial(None, None, cfg, dr_policy=swing)
    >>> dr["kind"], {s: v["methods"]["dr"]["failure"] for s, v in dr["sets"].items()}
    ('dr', {'grid': 0.25, 'heldout': 0.5})
    """
    from .failures import FailureConfig, evaluate_offsets, heldout_plants, offset_summary
    from .pretrain import pendulum_box

    cfg = config or TrialsConfig()
    if bank is None and dr_policy is None:
        raise FerlArgument("evaluate_trial needs a bank (ensemble trial) or a dr_policy")
    methods = ("dr",) if bank is None else \
        ("ferl", "ferl_hull", "nearest", "ferl_switched", "ferl_validated", "oracle")
    omitted = {}
    if bank is not None and not _spans_hull(partition.centers):
        methods = tuple(m for m in methods if m != "ferl_hull")
        omitted["ferl_hull"] = (f"the {len(partition.centers)} centres span no hull in "
                                f"{partition.centers.shape[1]}-D (d + 1 not on one "
                                f"hyperplane are needed)")
    u_max, box = cfg.bank.u_max, cfg.bank.box
    fcfg = FailureConfig(grid=cfg.grid, u_max=u_max, steps=cfg.steps, tol=cfg.tol,
                         hold=cfg.hold, agreement_tol=cfg.agreement_tol, methods=methods,
                         upright_angle=cfg.upright_angle, box=box)
    space = pendulum_box(box)
    plants = {"grid": None, "heldout": heldout_plants(cfg.heldout, cfg.heldout_seed, space)}
    t0 = time.perf_counter()
    vmap, validity = None, None
    if bank is not None and cfg.validity_plants:    # beyond the paper: the bank's map
        from ..models import pendulum
        from ..validity import VALIDITY_SEED, build_validity_map

        vmap = build_validity_map(pendulum.swingup_task(u_max=u_max, steps=cfg.steps,
                                                        success_tol=cfg.tol,
                                                        success_time=cfg.hold),
                                  bank, cfg.validity_plants, space=space, seed=VALIDITY_SEED)
        validity = {"k": vmap.k, "loo": {str(k): v for k, v in vmap.loo.items()},
                    "n_plants": vmap.n_plants, "seed": VALIDITY_SEED}  # time: eval_wall_time_s
    sets = {}
    for name in SETS:
        psi, offsets = evaluate_offsets(bank, partition, dr_policy, fcfg, psi=plants[name],
                                        singles=bank is not None, validity=vmap)
        sets[name] = {"n": int(psi.shape[0]), "plants": psi,
                      "methods": {m: {**offset_summary(o, cfg.tol, cfg.tolerances),
                                      "final_offset": o} for m, o in offsets.items()}}
    record = {"format": TRIAL_FORMAT, "kind": "dr" if bank is None else "ferl",
              "n_clusters": None if bank is None else len(bank),
              "policies": (manifest or {}).get("algo"), "cost": manifest_cost(manifest or {}),
              "pretrain": (manifest or {}).get("pretrain"),
              "evaluation": cfg.evaluation(), "sets": sets, "best_single": _best_single(sets),
              "eval_wall_time_s": time.perf_counter() - t0}
    if bank is not None:
        record["switched"] = {"upright_angle": float(cfg.upright_angle),
                              "fusion_outside": "nearest"}
        record["validity"] = validity
    if omitted:
        record["omitted"] = omitted
    return safeio.jsonable(record, "trial", "null")


def _spans_hull(centers):
    """Whether FERLHull can triangulate these centres (d + 1 affinely independent)."""
    c = np.asarray(centers, dtype=float)
    return c.shape[0] > c.shape[1] and \
        np.linalg.matrix_rank(c[1:] - c[0]) == c.shape[1]


# ----------------------------------------------------------------------------- publishing

def publish_trials(src, dest, config, banks=True):
    """Copy the finished trials of ``src`` into a results folder ``dest`` and summarise it.

    Every ``trials/*.json`` of K = ``config.bank.n_clusters`` (and the DR trials) is copied to
    ``dest/trials``, its bank's ``manifest.json`` to ``dest/manifests/NAME.json`` (the
    training cost the summary reads) and, with ``banks``, the bank folder to
    ``dest/banks/NAME``; then :func:`~ferl_ctrl.experiments.trial_summary.write_summary`
    runs on ``dest`` with ``config``.  A
    trial already in ``dest`` must be the same file (else a typed error, nothing copied).

    Returns
    -------
    list of str
        The trials copied (names without ``.json``); those already there are left out.
    """

    src, dest = os.fspath(src), os.fspath(dest)
    names = sorted(n[:-5] for n in os.listdir(os.path.join(src, "trials"))
                   if n.endswith(".json") and
                   re.fullmatch(rf"(c{config.bank.n_clusters}|dr)-s\d+", n[:-5]))
    plan = []
    for name in names:
        with open(os.path.join(src, "trials", name + ".json"), "rb") as fh:
            data = fh.read()
        target = os.path.join(dest, "trials", name + ".json")
        if os.path.isfile(target):
            with open(target, "rb") as fh:
                if fh.read() != data:
                    raise FerlValueError(f"{target} exists and differs from the trial in "
                                         f"{src}; remove it or publish to another folder")
            continue
        bank = json.loads(data)["bank"]
        bank_dir = os.path.join(src, "banks", bank)
        if not os.path.isfile(os.path.join(bank_dir, "manifest.json")):
            raise FerlValueError(f"{name}: its bank {bank_dir} has no manifest.json")
        plan.append((name, data, bank, bank_dir))
    for name, data, bank, bank_dir in plan:
        if banks:
            files = _folder_files(bank_dir)
            _write_bank(os.path.join(dest, "banks", bank), files)
        with open(os.path.join(bank_dir, "manifest.json"), "rb") as fh:
            safeio.write_file(os.path.join(dest, "manifests", bank + ".json"), fh.read())
        safeio.write_file(os.path.join(dest, "trials", name + ".json"), data)
    write_summary(dest, config)
    return [p[0] for p in plan]


# ----------------------------------------------------------------------------- runner

def run_trials(config, out_dir, progress=True, train=None, load=None, train_dr=None):
    """Train (what is missing), evaluate (what is missing) and summarise trials.

    For each seed: the bank ``banks/pendulum-c{K}-s{seed}`` is reused when its
    ``manifest.json`` exists, else trained (checkpoints under
    ``out_dir/checkpoints/``, so a killed run resumes) unless
    ``config.evaluate_only``; then ``trials/c{K}-s{seed}.json`` is written
    (temporary file + ``os.replace``) unless it exists; then the summary is
    recomputed from every trial JSON present.  The same for the DR seeds,
    except that every missing DR bank is trained in one lock-step run (each
    bank as it would be alone; :func:`~ferl_ctrl.experiments.pretrain.train_pendulum_dr_seeds`),
    when the first of them is reached.

    Parameters
    ----------
    config : TrialsConfig
    out_dir : str
    progress : bool, optional
        Print what is done.
    train : callable, optional
        ``train(kind, bank_dir, pretrain_config, checkpoint_dir, executor,
        progress)`` writing a bank in the pretrained layout (``kind`` is
        ``"ferl"`` or ``"dr"``); the DDPG trainers of
        :mod:`ferl_ctrl.experiments.pretrain` by default.
    load : callable, optional
        ``load(bank_dir) -> (bank, partition, manifest)``;
        :func:`ferl_ctrl.pretrained.load` by default (stand-in policies can be
        injected here).
    train_dr : callable, optional
        ``train_dr(bank_dirs, pretrain_configs, checkpoint_dir, executor,
        progress)`` writing the missing DR banks at once; the lock-step DR
        trainer by default.  When only ``train`` is given, the DR banks are
        trained one by one through ``train``.

    Returns
    -------
    dict
        ``"trained"``, ``"evaluated"``, ``"missing"`` (bank names) and
        ``"summary"`` (None when no trial exists).

    Raises
    ------
    FerlValueError
        A stored trial evaluated with other settings, or a bank whose size
        is not K.
    """
    if not isinstance(config, TrialsConfig):
        raise FerlArgument(f"config must be a TrialsConfig, got {type(config).__name__}")
    out_dir = os.fspath(out_dir)
    if train_dr is None and train is None:
        train_dr = _default_train_dr
    train = train or _default_train
    load = load or _default_load
    banks_dir = config.banks_dir or os.path.join(out_dir, "banks")
    K = config.bank.n_clusters
    done = {"trained": [], "evaluated": [], "missing": [], "summary": None}

    def say(msg):
        if progress:
            print(msg, file=sys.stderr, flush=True)

    seeds = {"ferl": config.seeds, "dr": config.dr_seeds}
    for kind in ("ferl", "dr"):
        if seeds[kind] is None:
            seeds[kind] = _found_seeds(banks_dir, kind, K)
    order = []                                  # ensemble trial i, then DR trial i, ...
    for i in range(max(len(seeds["ferl"]), len(seeds["dr"]))):
        order += [(kind, seeds[kind][i]) for kind in ("ferl", "dr") if i < len(seeds[kind])]

    def trial_file(kind, seed):
        return os.path.join(out_dir, "trials", _trial_name(kind, K, seed) + ".json")

    def has_bank(kind, seed):
        return os.path.isfile(os.path.join(banks_dir, _bank_name(kind, K, seed),
                                           "manifest.json"))

    dr_missing = [] if config.evaluate_only or train_dr is None else \
        [s for s in seeds["dr"] if not os.path.isfile(trial_file("dr", s))
         and not has_bank("dr", s)]
    if config.trial_executor == "ray" and not config.evaluate_only:
        todo = {kind: [s for s in seeds[kind]
                       if not os.path.isfile(trial_file(kind, s)) and not has_bank(kind, s)]
                for kind in ("ferl", "dr")}
        for name, rec_paths in _ray_trials(config, out_dir, banks_dir, todo["ferl"],
                                           todo["dr"], train, load, train_dr, say):
            done["trained"].append(name)
            done["evaluated"] += rec_paths
            done["summary"] = write_summary(out_dir, config)
        dr_missing = []
    for kind, seed in order:
        name = _bank_name(kind, K, seed)
        bank_dir = os.path.join(banks_dir, name)
        trial_path = trial_file(kind, seed)
        if kind == "dr" and seed in dr_missing:        # all the missing DR seeds at once
            names = [_bank_name("dr", K, s) for s in dr_missing]
            say(f"{', '.join(names)}: training in one lock-step run")
            group = "pendulum-dr-" + "-".join(f"s{s}" for s in dr_missing)
            train_dr([os.path.join(banks_dir, n) for n in names],
                     [_pretrain_config(config, "dr", s) for s in dr_missing],
                     os.path.join(out_dir, "checkpoints", group), config.executor, progress)
            done["trained"] += names
            dr_missing = []
        if os.path.isfile(trial_path):
            with open(trial_path) as fh:
                stored = json.load(fh).get("evaluation")
            if stored != safeio.jsonable(config.evaluation(), "trial", "null"):
                raise FerlValueError(
                    f"{trial_path} was evaluated with {stored}, not the requested "
                    f"{config.evaluation()}; use another --out folder or delete the trials")
            continue
        if not os.path.isfile(os.path.join(bank_dir, "manifest.json")):
            if config.evaluate_only:
                say(f"{name}: no bank in {banks_dir} (evaluate-only: skipped)")
                done["missing"].append(name)
                continue
            ck = os.path.join(out_dir, "checkpoints", name)
            if config.refine_from is not None:
                source = os.path.join(config.refine_from, name)
                if not os.path.isfile(os.path.join(source, "manifest.json")):
                    say(f"{name}: no bank in {config.refine_from} to refine (skipped)")
                    done["missing"].append(name)
                    continue
                say(f"{name}: refining {source}")
                train(kind, bank_dir, _pretrain_config(config, kind, seed), ck,
                      config.executor, progress, source=source)
            else:
                say(f"{name}: training")
                train(kind, bank_dir, _pretrain_config(config, kind, seed), ck,
                      config.executor, progress)
            done["trained"].append(name)
        say(f"{name}: evaluating")
        rec = _evaluate_bank(config, kind, seed, bank_dir, load)
        safeio.write_json(trial_path, rec)
        done["evaluated"].append(name)
        done["summary"] = write_summary(out_dir, config)
    if done["summary"] is None:
        done["summary"] = write_summary(out_dir, config)
    return done


def _evaluate_bank(config, kind, seed, bank_dir, load):
    """The trial record of one trained bank (the runner's evaluation step)."""
    K = config.bank.n_clusters
    bank, part, manifest = load(bank_dir)
    if not config.evaluate_only:
        _check_budget(bank_dir, manifest, _pretrain_config(config, kind, seed))
    # a bank refined earlier (its manifest says so) may be larger than K, also when it is
    # only scored again (--evaluate-only)
    refined = config.refine_from is not None or manifest.get("refined_from") is not None
    if kind == "ferl" and (part is None or len(bank) < K or (len(bank) != K and not refined)):
        raise FerlValueError(f"{bank_dir}: expected a bank of K = {K} policies with a "
                             f"partition, got {len(bank)} policies"
                             f"{'' if part is not None else ' and no partition'}")
    if kind == "dr":
        rec = evaluate_trial(None, None, config, dr_policy=bank[0], manifest=manifest)
    else:
        rec = evaluate_trial(bank, part, config, manifest=manifest)
    rec.update({"seed": int(seed), "bank": _bank_name(kind, config.bank.n_clusters, seed)})
    return rec


def _folder_files(folder):
    """{relative name: bytes} of every regular file under ``folder``."""
    out = {}
    for root, _, names in os.walk(folder):
        for n in names:
            path = os.path.join(root, n)
            if os.path.isfile(path) and not os.path.islink(path):
                with open(path, "rb") as fh:
                    out[os.path.relpath(path, folder).replace(os.sep, "/")] = fh.read()
    return out


def _write_bank(folder, files):
    """Swap in a bank folder holding ``files`` ({relative name: bytes}) atomically."""
    safeio.write_folder(folder, lambda tmp: safeio.write_files(tmp, files), "manifest.json",
                        what="bank")


def _remote_trial(config, kind, seeds, checkpoint_root, train, load, train_dr):
    """One Ray task: train the bank(s) of ``seeds`` in a scratch folder, evaluate each, and
    return ``[(bank name, {file: bytes}, trial record)]`` (so no shared file system is
    needed; checkpoints go to ``checkpoint_root`` on the worker's machine)."""
    K = config.bank.n_clusters
    with tempfile.TemporaryDirectory(prefix="ferl-trial-") as scratch:
        dirs = [os.path.join(scratch, _bank_name(kind, K, s)) for s in seeds]
        if kind == "dr" and train_dr is not None:
            group = "pendulum-dr-" + "-".join(f"s{s}" for s in seeds)
            train_dr(dirs, [_pretrain_config(config, "dr", s) for s in seeds],
                     os.path.join(checkpoint_root, group), config.executor, False)
        else:
            for s, d in zip(seeds, dirs):
                train(kind, d, _pretrain_config(config, kind, s),
                      os.path.join(checkpoint_root, os.path.basename(d)), config.executor,
                      False)
        return [(os.path.basename(d), _folder_files(d), _evaluate_bank(config, kind, s, d, load))
                for s, d in zip(seeds, dirs)]


def _ray_trials(config, out_dir, banks_dir, ferl_seeds, dr_seeds, train, load, train_dr, say):
    """Run the missing trials as Ray tasks; yield ``(bank name, [trial paths])`` as each task
    finishes, after its banks and trial files are written (atomically) under ``out_dir``."""

    ray = require("ray", "ray")
    if not ray.is_initialized():
        ray.init(address=config.ray_address, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(_remote_trial)
    ck_root = os.path.join(os.path.abspath(out_dir), "checkpoints")
    jobs = {remote.remote(config, "ferl", [s], ck_root, train, load, train_dr):
            _bank_name("ferl", config.bank.n_clusters, s) for s in ferl_seeds}
    if dr_seeds:
        jobs[remote.remote(config, "dr", list(dr_seeds), ck_root, train, load, train_dr)] = \
            ", ".join(_bank_name("dr", config.bank.n_clusters, s) for s in dr_seeds)
    say(f"{len(jobs)} Ray task(s): {', '.join(jobs.values())}")
    pending, failed = list(jobs), []
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        try:
            results = ray.get(ready[0])
        except Exception as err:         # the others go on; this one is rerun next time
            failed.append(f"{jobs[ready[0]]}: {type(err).__name__}: {err}")
            say(f"{jobs[ready[0]]}: failed ({type(err).__name__})")
            continue
        for name, files, rec in results:
            _write_bank(os.path.join(banks_dir, name), files)
            kind = "dr" if name.startswith("pendulum-dr-") else "ferl"
            path = os.path.join(out_dir, "trials",
                                _trial_name(kind, config.bank.n_clusters, rec["seed"]) + ".json")
            safeio.write_json(path, rec)
            say(f"{name}: trained and evaluated (Ray)")
            yield name, [name]
    if failed:
        raise FerlValueError(f"{len(failed)} of {len(jobs)} Ray trial task(s) failed, the "
                             f"others are written: {'; '.join(failed)}; rerun the same "
                             f"command to train what is missing")


def _check_budget(bank_dir, manifest, pcfg):
    """A reused bank must have been trained with the requested seed and budget."""
    made = manifest.get("pretrain") or {}
    from .pretrain import ALGOS

    if manifest.get("algo") in ALGOS and manifest["algo"] != pcfg.algo:
        raise FerlValueError(
            f"{bank_dir} holds {manifest.get('algo')!r} policies, the trials ask for "
            f"algo={pcfg.algo!r}; use another --out folder")
    if made.get("box") != pcfg.box:                  # older manifests: the paper's box
        raise FerlValueError(
            f"{bank_dir} was trained on the box {made.get('box')!r} (None: the paper's), the "
            f"trials ask for box={pcfg.box!r}; use another --out folder")
    if made.get("features") != pcfg.features:        # older manifests: raw parameters
        raise FerlValueError(
            f"{bank_dir} was clustered with features={made.get('features')!r}, the trials ask "
            f"for features={pcfg.features!r}; use another --out folder")
    agent = made.get("agent") or {}
    for key in ("seed", "total_steps"):
        if key in agent and agent[key] != getattr(pcfg.agent, key):
            raise FerlValueError(
                f"{bank_dir} was trained with {key}={agent[key]}, the trials ask for "
                f"{key}={getattr(pcfg.agent, key)}; use another --out folder, or "
                f"--evaluate-only to score the banks as they are")


def main(argv=None):
    """Command line of :func:`run_trials`."""
    from . import train_cli as tc
    from .cli_args import add_config_options

    ap = argparse.ArgumentParser(prog="ferl reproduce trials",
                                 description="Train and evaluate FERL/DR training trials; "
                                             "resumable (a rerun continues).")
    text = {"type": str}

    def trial(**options):                          # {field: (flag, add_argument keywords)}
        return add_config_options(ap, TrialsConfig, options)

    banks = tc.add_bank_options(ap, "n_clusters")
    names = trial(seeds=("--seeds", text), dr_seeds=("--dr-seeds", text))
    banks += tc.add_bank_options(ap, *tc.TRAINING)
    agent = tc.add_agent_options(ap, *tc.AGENT)
    names += trial(refine_from=("--refine-from", {**text, "metavar": "DIR"}))
    banks += tc.add_bank_options(ap, *tc.REFINING)
    names += trial(executor=("--executor", {"choices": ["serial", "processes", "ray"]}))
    ap.add_argument("--publish", default=None, metavar="DIR",
                    help="afterwards copy the finished trials, their manifests and banks "
                         "into this results folder and summarise it there")
    names += trial(trial_executor=("--trial-executor", {"choices": list(TRIAL_EXECUTORS)}),
                   ray_address=("--ray-address", text), grid=("--grid", {}),
                   heldout=("--heldout", {}), heldout_seed=("--heldout-seed", {}))
    banks += tc.add_bank_options(ap, "box")
    names += trial(banks_dir=("--banks", text), evaluate_only=("--evaluate-only", {}))
    ap.add_argument("--quiet", action="store_true", help="no progress messages")
    ap.add_argument("--out", required=True, help="output folder")
    args = ap.parse_args(argv)
    kw = {n: getattr(args, n) for n in names if hasattr(args, n)}
    if kw.get("evaluate_only"):                   # every bank found, unless seeds are given
        kw = {"seeds": None, "dr_seeds": None, **kw}
    try:
        box = {"box": parse_box(args.box)} if hasattr(args, "box") else {}
        cfg = TrialsConfig(tc.bank_config(args, banks, agent, **box), **kw)
    except (FerlValueError, FerlArgument) as err:
        ap.error(str(err))
    res = run_trials(cfg, args.out, progress=not args.quiet)
    if res["summary"] is not None:
        print(markdown(res["summary"]))
    print(f"trained {len(res['trained'])}, evaluated {len(res['evaluated'])}, missing "
          f"{len(res['missing'])} -> {args.out}")
    if args.publish is not None:
        try:
            copied = publish_trials(args.out, args.publish, cfg)
        except FerlValueError as err:
            ap.error(str(err))
        print(f"published {len(copied)} trial(s) -> {args.publish}"
              + (f": {', '.join(copied)}" if copied else ""))
    return 0

