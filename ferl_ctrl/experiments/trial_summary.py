"""Statistics over training trials: the summary, the fusion goal's test, tables, figures.

:func:`summarize` turns the trial records that :func:`~ferl_ctrl.experiments.trials.run_trials`
writes into per-method medians with bootstrap intervals, the paired comparisons of
:func:`ferl_ctrl.stats.compare` and the fusion goal's own family (:func:`goal_test`);
:func:`markdown` renders it, :func:`write_summary` recomputes ``summary.json``,
``summary.md`` and the figures of a trials folder from its trial JSONs.
"""

import json
import os
import re

import numpy as np

from .. import safeio
from ..stats import BOOTSTRAP_SEED, N_BOOTSTRAP, bootstrap_median, compare, holm
from .failures import TOLERANCES

__all__ = ["summarize", "goal_test", "markdown", "write_summary", "manifest_cost", "SETS",
           "SUMMARY_METHODS", "GOAL_FAMILY", "GOAL_MARGIN"]

SETS = ("grid", "heldout")
"""The plant sets of every trial."""
SUMMARY_METHODS = ("ferl", "ferl_hull", "nearest", "ferl_switched", "ferl_validated",
                   "best_single", "dr", "oracle")
"""Methods of the summary, in table order."""
_AGAINST = ("nearest", "ferl_hull", "ferl_switched", "ferl_validated", "dr", "best_single")
GOAL_FAMILY = (("ferl", "best_single"), ("ferl", "dr"),
               ("ferl_validated", "best_single"), ("ferl_validated", "dr"))
"""The fusion goal's comparisons (candidate, baseline), one Holm family: a fusion rule pays
when FERL or the validated fusion fails :data:`GOAL_MARGIN` less than the best single
policy *and* than DR, significant after Holm over these four."""
GOAL_MARGIN = 0.10
"""Failure share a candidate must save against each baseline (10 percentage points)."""
SUMMARY_FORMAT = "ferl-trials-summary/1"


def manifest_cost(manifest):
    """Env steps, wall time (both stages of a refined bank) and per-agent budget of a bank's
    manifest; None where the manifest does not record one."""
    steps = manifest.get("env_steps_total")
    if steps is None and manifest.get("env_steps") is not None:
        steps = int(np.sum(manifest["env_steps"]))
    wall = manifest.get("wall_time_s")
    if wall is not None and manifest.get("refine_wall_time_s") is not None:
        wall = wall + manifest["refine_wall_time_s"]      # a refined bank: both stages
    budget = ((manifest.get("pretrain") or {}).get("agent") or {}).get("total_steps")
    return {"env_steps": None if steps is None else int(steps),
            "wall_time_s": None if wall is None else float(wall),
            "steps_per_agent": None if budget is None else int(budget)}


def _load_trials(trials_dir, K):
    out = {"ferl": {}, "dr": {}}
    if not os.path.isdir(trials_dir):
        return out
    pats = {"ferl": re.compile(rf"c{K}-s(\d+)\.json"), "dr": re.compile(r"dr-s(\d+)\.json")}
    for f in sorted(os.listdir(trials_dir)):
        for kind, pat in pats.items():
            m = pat.fullmatch(f)
            if m:
                with open(os.path.join(trials_dir, f)) as fh:
                    out[kind][int(m.group(1))] = json.load(fh)
    return out


def _method_values(trial, name, method):
    """The per-set record of ``method`` in a trial (best_single resolved)."""
    if method == "best_single":
        chosen = trial.get("best_single", {}).get(name)
        if chosen is None:
            return None
        return trial["sets"][name]["methods"][chosen["policy"]]
    return trial["sets"][name]["methods"].get(method)


def summarize(trials, n_clusters, n_boot=N_BOOTSTRAP, seed=BOOTSTRAP_SEED):
    """Statistics over trial records.

    Parameters
    ----------
    trials : dict
        ``{"ferl": {seed: trial record}, "dr": {seed: trial record}}`` (as
        written by :func:`~ferl_ctrl.experiments.trials.evaluate_trial`).
    n_clusters : int
    n_boot, seed : optional
        Of the bootstrap intervals.

    Returns
    -------
    dict
        ``"seeds"`` (the union of ensemble and DR seeds: the trial axis; a
        method's ``values`` hold None where it has no trial), ``"trials"``
        (seeds per kind), ``"sets" -> set -> {"n_plants", "methods" -> method
        -> {"values", "median", "low", "high", "n", "curve"}, "singles",
        "comparisons"}`` and ``"cost" -> kind -> {"trials", "env_steps",
        "wall_time_s"}`` (median and per-trial values).

    Examples
    --------
    Five ensemble trials given as minimal records
    (:func:`~ferl_ctrl.experiments.trials.evaluate_trial` writes full ones), FERL failing
    less often than the nearest centre in every trial:

    >>> def record(failures):                  # the fields of a trial record read here
    ...     methods = {m: {"failure": f, "failure_vs_tol": {"0.1": f}}
    ...                for m, f in failures.items()}
    ...     return {"evaluation": {"tol": 0.1, "tolerances": [0.1]},
    ...             "cost": {"env_steps": 600_000, "wall_time_s": 5400.0},
    ...             "sets": {s: {"n": 100, "methods": methods} for s in ("grid", "heldout")}}
    >>> pairs = [(0.01, 0.03), (0.02, 0.05), (0.00, 0.04), (0.01, 0.02), (0.03, 0.06)]
    >>> trials = {"ferl": {seed: record({"ferl": f, "nearest": n})
    ...                    for seed, (f, n) in enumerate(pairs)}}
    >>> summary = summarize(trials, n_clusters=3, n_boot=200)
    >>> summary["seeds"], summary["sets"]["grid"]["methods"]["ferl"]["median"]
    ([0, 1, 2, 3, 4], 0.01)
    >>> c = summary["sets"]["grid"]["comparisons"]["nearest"]
    >>> c["median_difference"], c["n"], c["pvalue"]    # exact: 2 / 2**5, all signs agree
    (-0.03, 5, 0.0625)
    >>> summary["cost"]["ferl"]["env_steps"]["median"]
    600000.0
    """
    ferl, dr = trials.get("ferl", {}), trials.get("dr", {})
    seeds = sorted(set(ferl) | set(dr))
    out = {"format": SUMMARY_FORMAT, "n_clusters": int(n_clusters), "seeds": seeds,
           "trials": {"ferl": sorted(ferl), "dr": sorted(dr)},
           "n_boot": int(n_boot), "boot_seed": int(seed), "sets": {}, "cost": {}}
    any_trial = next(iter(list(ferl.values()) + list(dr.values())), None)
    if any_trial is not None:
        out["evaluation"] = any_trial["evaluation"]
    tols = [repr(float(t)) for t in (any_trial or {}).get("evaluation", {}).get(
        "tolerances", TOLERANCES)]
    for name in SETS:
        methods, rates = {}, {}
        n_plants = None
        for method in SUMMARY_METHODS:
            src = dr if method == "dr" else ferl
            recs = [(_method_values(src[s], name, method) if s in src else None) for s in seeds]
            if all(r is None for r in recs):
                continue
            vals = np.array([np.nan if r is None else r["failure"] for r in recs])
            n_plants = next(src[s]["sets"][name]["n"] for s in seeds if s in src)
            ci = bootstrap_median(vals, n_boot=n_boot, seed=seed)
            curve = {t: float(np.median([r["failure_vs_tol"][t] for r in recs if r is not None]))
                     for t in tols}
            methods[method] = {"values": vals, "median": ci["median"], "low": ci["low"],
                               "high": ci["high"], "n": ci["n"], "curve": curve}
            rates[method] = vals
        singles = {}
        for s in seeds:
            if s in ferl:
                for m, rec in ferl[s]["sets"][name]["methods"].items():
                    if m.startswith("single-"):
                        singles.setdefault(m, [None] * len(seeds))[seeds.index(s)] = \
                            rec["failure"]
        against = [m for m in _AGAINST if m in rates and "ferl" in rates
                   and np.any(np.isfinite(rates["ferl"]) & np.isfinite(rates[m]))]
        comps = compare(rates, "ferl", against, n_boot=n_boot, seed=seed) if against else {}
        out["sets"][name] = {"n_plants": n_plants, "methods": methods, "singles": singles,
                             "comparisons": comps, "holm_family": against}
        goal = goal_test(rates, n_boot=n_boot, seed=seed)
        if goal is not None:
            out["sets"][name]["goal"] = goal
    for kind, src in (("ferl", ferl), ("dr", dr)):
        if not src:
            continue
        cost = {"trials": len(src)}
        for key in ("env_steps", "wall_time_s", "steps_per_agent"):
            v = [src[s]["cost"].get(key) for s in sorted(src)]
            known = [x for x in v if x is not None]
            cost[key] = {"values": v, "median": float(np.median(known)) if known else None}
        out["cost"][kind] = cost
    return safeio.jsonable(out, "trial", "null")


def goal_test(rates, margin=GOAL_MARGIN, n_boot=N_BOOTSTRAP, seed=BOOTSTRAP_SEED):
    """Does a fusion rule pay?  The :data:`GOAL_FAMILY` comparisons, Holm over the family.

    Parameters
    ----------
    rates : dict
        ``method -> per-trial failure shares`` in one trial order (NaN where a
        trial lacks the method), as :func:`summarize` builds them.
    margin : float, optional
        Failure share a candidate must save against each baseline.
    n_boot, seed : optional
        Of the bootstrap intervals.

    Returns
    -------
    dict or None
        ``{"family", "complete", "margin", "comparisons", "met"}``: the pairs
        tested (those with a shared trial), whether all four were, each pair's
        :func:`ferl_ctrl.stats.compare` record keyed ``"candidate-baseline"``
        with ``pvalue_holm`` adjusted over the whole family (an untested pair
        counting as p = 1), and per candidate
        whether it met the goal (median saving >= ``margin`` and Holm p <= 0.05
        against both baselines; False while a baseline is missing).  None when
        no pair shares a trial.

    Examples
    --------
    Eight trials where the validated fusion saves 12 points against both
    baselines in every trial (an exact two-sided Wilcoxon p of 2 / 2**8; Holm
    over four needs at least eight pairs to reach 0.05):

    >>> r = {"ferl": [0.05, 0.04, 0.06, 0.05, 0.07, 0.05, 0.04, 0.06],
    ...      "ferl_validated": [0.0] * 8,
    ...      "best_single": [0.12, 0.13, 0.125, 0.14, 0.15, 0.12, 0.16, 0.13],
    ...      "dr": [0.12, 0.15, 0.16, 0.13, 0.12, 0.14, 0.13, 0.17]}
    >>> g = goal_test(r, n_boot=200)
    >>> g["complete"], g["met"]
    (True, {'ferl': False, 'ferl_validated': True})
    >>> g["comparisons"]["ferl_validated-dr"]["pvalue_holm"]   # 4 x 2 / 2**8
    0.03125
    """
    pairs, comps = [], {}
    for a, b in GOAL_FAMILY:
        if a in rates and b in rates and np.any(np.isfinite(np.asarray(rates[a], float))
                                                & np.isfinite(np.asarray(rates[b], float))):
            pairs.append((a, b))
            comps[f"{a}-{b}"] = compare(rates, a, [b], n_boot=n_boot, seed=seed)[b]
    if not pairs:
        return None
    # Holm over the whole family: a pair without trials counts as p = 1, so a
    # missing baseline never makes the correction of the others milder.
    ps = [comps[f"{a}-{b}"]["pvalue"] if (a, b) in pairs else 1.0 for a, b in GOAL_FAMILY]
    for (a, b), p in zip(GOAL_FAMILY, holm(ps)):
        if (a, b) in pairs:
            comps[f"{a}-{b}"]["pvalue_holm"] = float(p)
    met = {}
    for a in dict.fromkeys(a for a, _ in GOAL_FAMILY):
        recs = [comps.get(f"{a}-{b}") for c, b in GOAL_FAMILY if c == a]
        met[a] = all(c is not None and c["median_difference"] <= -margin
                     and c["pvalue_holm"] <= 0.05 for c in recs)
    return {"family": [list(p) for p in pairs], "complete": len(pairs) == len(GOAL_FAMILY),
            "margin": float(margin), "comparisons": comps, "met": met}


def _pct(v):
    return "-" if v is None else f"{100 * v:.2f}"


def _ci(rec, scale=100):
    return (f"{scale * rec['median']:.2f} [{scale * rec['low']:.2f}, "
            f"{scale * rec['high']:.2f}]")


_LABELS = {"ferl": "FERL", "ferl_hull": "FERLHull", "nearest": "nearest centre",
           "ferl_switched": "FERL switched (nearest while swinging up)",
           "ferl_validated": "FERL validated (the validity map's policy)",
           "best_single": "best single policy", "dr": "DR",
           "oracle": "oracle (model-based, true parameters)"}
_SET_LABELS = {"grid": "grid", "heldout": "held-out"}


def markdown(summary):
    """The results tables of a summary (markdown).

    Failure shares are in % (median over trials [95 % bootstrap interval]),
    differences in percentage points, env steps as counts and wall time in
    hours; every number is the summary's, rounded.

    Examples
    --------
    The tables of five ensemble trials given as minimal records (see :func:`summarize`):

    >>> def record(failures):                  # the fields of a trial record read here
    ...     methods = {m: {"failure": f, "failure_vs_tol": {"0.1": f}}
    ...                for m, f in failures.items()}
    ...     return {"evaluation": {"tol": 0.1, "tolerances": [0.1]},
    ...             "cost": {"env_steps": 600_000, "wall_time_s": 5400.0},
    ...             "sets": {s: {"n": 100, "methods": methods} for s in ("grid", "heldout")}}
    >>> pairs = [(0.01, 0.03), (0.02, 0.05), (0.00, 0.04), (0.01, 0.02), (0.03, 0.06)]
    >>> trials = {"ferl": {seed: record({"ferl": f, "nearest": n})
    ...                    for seed, (f, n) in enumerate(pairs)}}
    >>> md = markdown(summarize(trials, n_clusters=3, n_boot=200))
    >>> for line in md.splitlines()[4:8]:            # the first table
    ...     print(line)
    | method | trials | grid (100 plants) | held-out (100 plants) |
    |---|---|---|---|
    | FERL | 5 | 1.00 [0.00, 3.00] | 1.00 [0.00, 3.00] |
    | nearest centre | 5 | 4.00 [2.00, 6.00] | 4.00 [2.00, 6.00] |
    >>> [line for line in md.splitlines() if line.startswith("### ")]
    ['### Failure rate at 0.1 rad (K = 3; 5 ensemble trials, 0 DR trials)',
     '### Paired comparisons (FERL minus method, percentage points)',
     '### Failure vs tolerance (median over trials, %)', '### Training cost (median over trials)']
    """
    K = summary["n_clusters"]
    sets = summary["sets"]
    ev = summary.get("evaluation", {})
    tol = ev.get("tol", 0.1)
    n_f, n_d = len(summary["trials"]["ferl"]), len(summary["trials"]["dr"])
    lines = [f"### Failure rate at {tol:g} rad (K = {K}; {n_f} ensemble trials, "
             f"{n_d} DR trials)", "",
             "Median over training trials [95 % bootstrap percentile interval], % of plants.",
             ""]
    head = ["method", "trials"] + [f"{_SET_LABELS[s]} ({sets[s]['n_plants']} plants)"
                                   for s in SETS if s in sets]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in SUMMARY_METHODS:
        if not any(m in sets[s]["methods"] for s in SETS):
            continue
        n = max(sets[s]["methods"][m]["n"] for s in SETS if m in sets[s]["methods"])
        cells = [_ci(sets[s]["methods"][m]) if m in sets[s]["methods"] else "-" for s in SETS]
        lines.append(f"| {_LABELS[m]} | {n} | " + " | ".join(cells) + " |")
    lines += ["", "### Paired comparisons (FERL minus method, percentage points)", "",
              "Exact two-sided Wilcoxon signed-rank test over paired trials; Holm "
              "correction over the comparisons of each set.  The oracle is deterministic "
              "and not tested.", "",
              "| set | method | pairs | median difference [95 % CI] | p | Holm p |",
              "|---|---|---|---|---|---|"]
    for s in SETS:
        for m, c in sets[s]["comparisons"].items():
            rec = {"median": c["median_difference"], "low": c["low"], "high": c["high"]}
            lines.append(f"| {_SET_LABELS[s]} | {_LABELS[m]} | {c['n']} | {_ci(rec)} | "
                         f"{c['pvalue']:.4g} | {c['pvalue_holm']:.4g} |")
    tols = list(next(iter(sets["grid"]["methods"].values()))["curve"]) \
        if sets.get("grid", {}).get("methods") else []
    lines += ["", "### Failure vs tolerance (median over trials, %)", "",
              "| set | method | " + " | ".join(f"{float(t):g} rad" for t in tols) + " |",
              "|---|---|" + "---|" * len(tols)]
    for s in SETS:
        for m in SUMMARY_METHODS:
            if m in sets[s]["methods"]:
                curve = sets[s]["methods"][m]["curve"]
                lines.append(f"| {_SET_LABELS[s]} | {_LABELS[m]} | "
                             + " | ".join(_pct(curve[t]) for t in tols) + " |")
    lines += _goal_lines(sets)
    lines += ["", "### Training cost (median over trials)", "",
              "| bank | trials | env steps | wall time (h) |", "|---|---|---|---|"]
    names = {"ferl": f"ensemble, K = {K} (FERL, FERLHull, nearest, singles)",
             "dr": "DR (one policy, K x the steps of one agent)"}
    for kind, c in summary["cost"].items():
        steps, wall = c["env_steps"]["median"], c["wall_time_s"]["median"]
        lines.append(f"| {names[kind]} | {c['trials']} | "
                     f"{'-' if steps is None else f'{steps:.0f}'} | "
                     f"{'-' if wall is None else f'{wall / 3600:.2f}'} |")
    return "\n".join(lines) + "\n"


def _goal_lines(sets):
    """The fusion goal's table (:func:`goal_test`), when the summary has one."""
    goals = {s: sets[s]["goal"] for s in SETS if sets.get(s, {}).get("goal")}
    if not goals:
        return []
    g = next(iter(goals.values()))
    lines = ["", "### Fusion goal (candidate minus baseline, percentage points)", "",
             f"FERL or the validated fusion pays when it fails at least "
             f"{100 * g['margin']:g} pp less than the best single policy and than DR, "
             "significant after Holm over the family of four (FERL and the validated "
             "fusion, each against both; a comparison without trials counts as p = 1), "
             "exact two-sided Wilcoxon signed-rank over paired trials.", "",
             "| set | candidate | baseline | pairs | median difference [95 % CI] | p | Holm p |",
             "|---|---|---|---|---|---|---|"]
    for s, g in goals.items():
        for (a, b), c in zip(g["family"], g["comparisons"].values()):
            rec = {"median": c["median_difference"], "low": c["low"], "high": c["high"]}
            lines.append(f"| {_SET_LABELS[s]} | {_LABELS[a]} | {_LABELS[b]} | {c['n']} | "
                         f"{_ci(rec)} | {c['pvalue']:.4g} | {c['pvalue_holm']:.4g} |")
    for s, g in goals.items():
        verdict = ", ".join(f"{_LABELS[a]} {'met' if ok else 'not met'}"
                            for a, ok in g["met"].items())
        missing = "" if g["complete"] else " (incomplete family: a baseline has no trials)"
        lines += ["", f"Goal on the {_SET_LABELS[s]} set: {verdict}{missing}."]
    return lines


def _set_title(summary, s):
    """``"grid: 40 x 40 plants"`` / ``"held-out: 1000 random plants"`` (figure titles)."""
    n = summary["sets"][s]["n_plants"]
    g = (summary.get("evaluation") or {}).get("grid")
    if s == "grid" and g:
        return f"grid: {g} x {g} plants"
    return f"{_SET_LABELS[s]}: {n} random plants" if s == "heldout" else f"{s}: {n} plants"


def _plots(summary, out_dir):
    from ..plotting import figure

    sets = [s for s in SETS if summary["sets"].get(s, {}).get("methods")]
    if not sets:
        return
    fig = figure(figsize=(5 * len(sets), 3.6))
    axes = fig.subplots(1, len(sets), squeeze=False)
    for ax, s in zip(axes[0], sets):
        meth = summary["sets"][s]["methods"]
        names = [m for m in SUMMARY_METHODS if m in meth]
        data = [[100 * v for v in meth[m]["values"] if v is not None] for m in names]
        ax.boxplot(data)
        ax.set_xticks(range(1, len(names) + 1), [_LABELS[m].split(" (")[0] for m in names],
                      rotation=30, ha="right")
        ax.set_ylabel("failure rate (%)")
        ax.set_title(_set_title(summary, s))
    fig.suptitle(f"K = {summary['n_clusters']}, {len(summary['seeds'])} trials")
    fig.tight_layout()
    safeio.save_figure(fig, os.path.join(out_dir, "trials_box.png"))
    fig = figure(figsize=(5 * len(sets), 3.6))
    axes = fig.subplots(1, len(sets), squeeze=False)
    for ax, s in zip(axes[0], sets):
        for m, rec in summary["sets"][s]["methods"].items():
            t = [float(k) for k in rec["curve"]]
            ax.plot(t, [100 * v for v in rec["curve"].values()], "o-", label=_LABELS[m])
        ax.set_xlabel("tolerance (rad)")
        ax.set_ylabel("median failure (%)")
        ax.set_title(_set_title(summary, s))
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    safeio.save_figure(fig, os.path.join(out_dir, "trials_tolerance.png"))


def _manifest_costs(out_dir, trials):
    """Take each trial's cost from its bank's manifest where ``out_dir/manifests/`` has it.

    The manifest is the training's own record (a refined bank's holds both stages); the
    trial record's ``cost`` is a copy made when it was evaluated, which for trials
    evaluated before :func:`manifest_cost` summed the stages lacks the second one.
    """
    folder = os.path.join(out_dir, "manifests")
    for records in trials.values():
        for rec in records.values():
            path = os.path.join(folder, f"{rec.get('bank')}.json")
            if rec.get("bank") and os.path.isfile(path):
                with open(path) as fh:
                    rec["cost"] = manifest_cost(json.load(fh))
    return trials


def write_summary(out_dir, config):
    """Recompute ``summary.json``, ``summary.md`` and the figures from the trial JSONs.

    Training costs come from the bank manifests in ``out_dir/manifests/`` where present
    (else from the trial records).
    """
    trials = _manifest_costs(out_dir,
                             _load_trials(os.path.join(out_dir, "trials"), config.bank.n_clusters))
    if not trials["ferl"] and not trials["dr"]:
        return None
    summary = summarize(trials, config.bank.n_clusters, config.n_boot, config.boot_seed)
    safeio.write_json(os.path.join(out_dir, "summary.json"), summary)
    safeio.write_file(os.path.join(out_dir, "summary.md"), markdown(summary))
    if config.plots:
        _plots(summary, out_dir)
    return summary
