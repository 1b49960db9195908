"""The training cost of every method, side by side, from the committed results.

Each training experiment writes its own cost: the trials runner's
``summary.json`` (:mod:`ferl_ctrl.experiments.trials`: env steps and wall time
of every trial) and each trial bank's manifest (``env_steps_total``,
``wall_time_s``, and for a refined bank ``refine_wall_time_s``, which the
trial records of the refinement sets do not include).
:func:`collect_costs` reads them all, per method, beside the failure each method
reached on the held-out plants and the grid, so that cost and quality are read
in one table; :func:`markdown` renders it.  Methods whose current form has not
been trained yet are listed with their budget and no figures, never left out.

Env steps do not depend on the machine.  Wall times do: they are what each run
took on this 2-core machine, and most runs shared it with other jobs (the
``machine`` column says which were timed alone).

Command line (reads ``docs/results``, writes ``costs.json`` and ``costs.md``
there)::

    ferl reproduce costs [--trials-dir docs/results] [--out DIR]

Examples
--------
>>> import os, tempfile, json
>>> root = tempfile.mkdtemp()
>>> os.makedirs(os.path.join(root, "trials-c10-v64"))
>>> summary = {"n_clusters": 10, "trials": {"ferl": [0, 1]}, "cost": {"ferl": {
...     "trials": 2, "env_steps": {"values": [400000, 500000]},
...     "wall_time_s": {"values": [1200.0, 1800.0]}}},
...     "sets": {"heldout": {"methods": {"ferl": {"median": 0.01, "low": 0.0, "high": 0.02}}}}}
>>> with open(os.path.join(root, "trials-c10-v64", "summary.json"), "w") as fh:
...     json.dump(summary, fh)
>>> rows = collect_costs(root)["rows"]
>>> [r["key"] for r in rows if r["trials"]]
['ferl10-v64']
>>> rows[0]["env_steps"]["median"], rows[0]["wall_time_s"]["median"]
(450000.0, 1500.0)
"""

import argparse
import json
import os

import numpy as np

from ..exceptions import FerlValueError

__all__ = ["COST_SETS", "VALIDATED", "collect_costs", "markdown", "main"]

COST_SETS = (
    ("ferl10-v64", "FERL-10 (DDPG), 64 validation plants per cell, one retry round",
     "trials-c10-v64", "ferl", None),
    ("ferl10-m1", "FERL-10, as above, validation asks a 1 s head start", "trials-c10-m1",
     "ferl", None),
    ("ferl10-v16", "FERL-10, 16 validation plants per cell, one retry round",
     "trials-c10-retry", "ferl", None),
    ("refine-v64", "FERL-10 (v64) + refinement to 0.5 % validation failure",
     "refine-c10-v64", "ferl", None),
    ("refine-v16", "FERL-10 (v16) + refinement to 0.5 % validation failure", "refine-c10",
     "ferl", None),
    ("refine-check", "FERL-10 (v64) + refinement to 0.5 % on 2000 check plants (budget 480 000)",
     "refine-c10-check", "ferl", None),
    ("qlearning10", "FERL-10, tabular Q-learning (10^7 steps per agent, 64 environments)",
     "trials-c10-q3", "ferl", None),
    ("ferl30-v64", "FERL-30 (DDPG), 64 validation plants per cell, one retry round",
     "trials-c30-v64", "ferl", 30 * 60_000),
    ("dr-fair", "DR, fair budget (one policy, 10 x 60 000 steps, 640 validation plants)",
     "trials-c10-v64", "dr", 10 * 60_000),
)
"""(key, label, folder of ``docs/results``, kind of trial, budget) of every method costed.
A method with a budget and no trial in its folder is listed as having no result yet, with
that budget (env steps per bank before retries)."""

VALIDATED = ("ferl10-validated",
             "FERL-10 (v64) + validity map (2000 x 10 greedy rollouts), validated fusion",
             "validated-c10", ("earlier/v64-s1.json", "earlier/v64-s4.json", "validated.json"))
"""The validated fusion on the three independent v64 K = 10 trial banks still at hand
(seeds 1, 4 and 8; :mod:`ferl_ctrl.experiments.validated`): the bank's training plus its
map, and the validated fusion's failure (median over the banks, bootstrap interval)."""

TIMING = ("ferl-train", "`ferl train --clusters 10 --executor processes` (seed 4)",
          "train-c10-timing")
"""The one bank timed alone on the machine (its manifest)."""


def _stats(values):
    v = [float(x) for x in values if x is not None]
    if not v:
        return None
    return {"values": v, "median": float(np.median(v)), "min": min(v), "max": max(v)}


def _failure(summary, set_name, kind):
    rec = (summary.get("sets", {}).get(set_name, {}).get("methods", {}).get(kind))
    if not rec or rec.get("median") is None:
        return None
    return {k: rec.get(k) for k in ("median", "low", "high")}


def _read(path, root=None):
    """A committed JSON object, or None if it does not exist.

    Read through :mod:`ferl_ctrl.safeio` (inside ``root``, a regular file, at most
    64 MiB); anything that is not a JSON object is a typed error naming the file.
    """
    from .. import safeio

    doc = safeio.read_json(path, what="results file", root=root, missing=True)
    if doc is not None and not isinstance(doc, dict):
        raise FerlValueError(f"{path}: must hold a JSON object, got {type(doc).__name__}")
    return doc


def _field(path, fn):
    """``fn()``, with a missing or mistyped field of results file ``path`` as a typed error."""
    try:
        return fn()
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as err:
        if isinstance(err, FerlValueError):
            raise
        raise FerlValueError(f"{path}: malformed results file ({type(err).__name__}: "
                             f"{err}); it holds the fields its writer records") from None


def _bank_costs(results_dir, folder, kind, seeds, summary):
    """Env steps and wall time of each trial's bank: its manifest (a refined bank's wall
    time is both stages), else the summary's record."""
    from .trial_summary import manifest_cost

    K = summary.get("n_clusters", 10)
    cost = summary.get("cost", {}).get(kind, {})
    prefix = "pendulum-dr-s" if kind == "dr" else f"pendulum-c{K}-s"
    steps, wall = [], []
    for i, seed in enumerate(seeds):
        mpath = os.path.join(results_dir, folder, "manifests", f"{prefix}{seed}.json")
        manifest = _read(mpath, results_dir)
        if manifest is not None:
            c = _field(mpath, lambda m=manifest: manifest_cost(m))
        else:
            spath = os.path.join(results_dir, folder, "summary.json")
            c = _field(spath, lambda i=i: {
                k: (cost.get(k, {}).get("values") or [None] * len(seeds))[i]
                for k in ("env_steps", "wall_time_s")})
        steps.append(c["env_steps"])
        wall.append(c["wall_time_s"])
    return steps, wall


def collect_costs(results_dir):
    """Cost and failure of every method, from the committed result files.

    Parameters
    ----------
    results_dir : str
        The ``docs/results`` folder (sets missing from it are listed with no
        trials).

    Returns
    -------
    dict
        ``{"format", "rows"}``; each row has ``key``, ``label``, ``source``,
        ``trials``, ``env_steps`` and ``wall_time_s`` (``values``, ``median``,
        ``min``, ``max``, or None), ``machine`` (``"shared"`` or ``"alone"``),
        ``failure`` (``{"heldout", "grid"}``: the method's median failure over
        trials with its 95 % interval -- FERL's for an ensemble, the DR
        policy's for DR -- or None) and, for a method without a result, ``budget`` and
        ``note``.

    Raises
    ------
    FerlValueError
        ``results_dir`` is not a folder, or holds none of the result folders
        the table reads (an empty folder is said as such, not tabulated as
        "no result yet"); a results file that is not a JSON object, lacks a
        field, is a link out of ``results_dir``, not a regular file or larger
        than 64 MiB (the message names the file).
    """
    if not os.path.isdir(results_dir):
        raise FerlValueError(f"results_dir {results_dir!r} is not a folder; give the "
                             f"docs/results folder")
    _check_not_empty(results_dir)
    rows = []
    for key, label, folder, kind, budget in COST_SETS:
        spath = os.path.join(results_dir, folder, "summary.json")
        summary = _read(spath, results_dir) or {}
        seeds = _field(spath, lambda s=summary, k=kind: list(s.get("trials", {}).get(k, [])))
        row = {"key": key, "label": label, "source": f"{folder}/manifests",
               "trials": len(seeds), "machine": "shared"}
        if not seeds and budget is not None:
            row.update(source=None, env_steps=None, wall_time_s=None, machine=None,
                       failure={"heldout": None, "grid": None}, budget=int(budget),
                       note="no result yet")
            rows.append(row)
            continue
        steps, wall = _bank_costs(results_dir, folder, kind, seeds, summary)
        row.update(env_steps=_field(spath, lambda v=steps: _stats(v)),
                   wall_time_s=_field(spath, lambda v=wall: _stats(v)),
                   failure=_field(spath, lambda s_=summary, k=kind: {
                       s: _failure(s_, s, k) for s in ("heldout", "grid")}))
        rows.append(row)
    rows.append(_validated_row(results_dir))
    key, label, folder = TIMING
    tpath = os.path.join(results_dir, folder, "manifest.json")
    manifest = _read(tpath, results_dir)
    rows.append({
        "key": key, "label": label, "source": f"{folder}/manifest.json",
        "trials": 0 if manifest is None else 1,
        "env_steps": None if manifest is None else
        _field(tpath, lambda: _stats([manifest["env_steps_total"]])),
        "wall_time_s": None if manifest is None else
        _field(tpath, lambda: _stats([manifest["wall_time_s"]])),
        "machine": "alone", "failure": {"heldout": None, "grid": None},
    })
    rows.sort(key=lambda r: "budget" in r)             # the methods not run last
    return {"format": "ferl-costs/1", "rows": rows}


def _check_not_empty(results_dir):
    """Raise if ``results_dir`` holds none of the result folders the table reads."""
    folders = {f for _, _, f, _, _ in COST_SETS} | {VALIDATED[2], TIMING[2]}
    found = sorted(f for f in folders if os.path.isdir(os.path.join(results_dir, f)))
    if not found:
        raise FerlValueError(
            f"results_dir {results_dir!r} holds none of the result folders of the cost table "
            f"(e.g. trials-c10-v64/summary.json, {TIMING[2]}/manifest.json): it is empty or "
            f"not a results folder; give the docs/results folder")


def _validated_row(results_dir):
    from ..stats import bootstrap_median

    key, label, folder, files = VALIDATED
    paths = [os.path.join(results_dir, folder, f) for f in files]
    pairs = [(p, r) for p, r in ((p, _read(p, results_dir)) for p in paths) if r]
    if pairs:
        return _field(", ".join(p for p, _ in pairs),
                      lambda: _validated_figures(_row_of(key, label, folder, files, pairs),
                                                 [r for _, r in pairs], bootstrap_median))
    return {**_row_of(key, label, folder, files, pairs), "env_steps": None,
            "wall_time_s": None, "failure": {"heldout": None, "grid": None}}


def _row_of(key, label, folder, files, pairs):
    """The identifying fields of the validated row."""
    return {"key": key, "label": label, "source": f"{folder}/" + ", ".join(files),
            "trials": len(pairs), "machine": "shared"}


def _validated_figures(row, recs, bootstrap_median):
    steps = [r["cost"]["bank_training"]["env_steps"] + r["cost"]["map_env_steps"]
             for r in recs]
    wall = [r["cost"]["bank_training"]["wall_time_s"] + r["cost"]["map_wall_time_s"]
            for r in recs]
    fail = {}
    for s in ("heldout", "grid"):
        b = bootstrap_median([r["sets"][s]["methods"]["validated"]["failure"] for r in recs])
        fail[s] = {k: b[k] for k in ("median", "low", "high")}
    return {**row, "env_steps": _stats(steps), "wall_time_s": _stats(wall), "failure": fail}


def _range(rec, scale=1.0, fmt="{:.0f}"):
    if rec is None:
        return "-"
    med, lo, hi = (scale * rec[k] for k in ("median", "min", "max"))
    if lo == hi:
        return fmt.format(med)
    return f"{fmt.format(med)} ({fmt.format(lo)}-{fmt.format(hi)})"


def _pct(rec):
    if rec is None:
        return "-"
    if rec["low"] == rec["high"] == rec["median"]:
        return f"{100 * rec['median']:.2f}"
    return f"{100 * rec['median']:.2f} [{100 * rec['low']:.2f}, {100 * rec['high']:.2f}]"


def markdown(costs):
    """The cost table (medians over trials, range in brackets) as Markdown."""
    lines = ["| method | trials | env steps per bank | wall time per bank (min) | machine | "
             "held-out failure (%) | grid failure (%) |",
             "|---|---|---|---|---|---|---|"]
    for r in costs["rows"]:
        if "budget" in r:
            budget = f"{r['budget']:,}".replace(",", " ")
            lines.append(f"| {r['label']} | 0 | budget {budget} | - | - | {r['note']} | - |")
            continue
        steps = _range(r["env_steps"], fmt="{:,.0f}").replace(",", " ")
        wall = _range(r["wall_time_s"], scale=1 / 60)
        lines.append(f"| {r['label']} | {r['trials']} | {steps} | {wall} | "
                     f"{r['machine'] if r['trials'] else '-'} | {_pct(r['failure']['heldout'])} | "
                     f"{_pct(r['failure']['grid'])} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    """Command line of :func:`collect_costs`: write ``costs.json`` and ``costs.md``."""
    ap = argparse.ArgumentParser(prog="ferl reproduce costs",
                                 description="Collect the training cost of every method "
                                             "from the committed results.")
    ap.add_argument("--results", default=os.path.join("docs", "results"), metavar="DIR",
                    help="the committed results folder (default: docs/results)")
    ap.add_argument("--out", default=None, metavar="DIR",
                    help="where costs.json and costs.md go (default: --results)")
    args = ap.parse_args(argv)
    from .. import safeio
    from ..exceptions import FerlError

    try:
        costs = collect_costs(args.results)
        out = args.out or args.results
        safeio.write_file(os.path.join(out, "costs.json"), json.dumps(costs, indent=1) + "\n",
                       "costs.json")
        text = markdown(costs)
        safeio.write_file(os.path.join(out, "costs.md"), text, "costs.md")
    except FerlError as err:
        if argv is not None:
            raise                       # a caller (ferl reproduce costs) reports it
        ap.exit(2, f"{ap.prog}: error: {' '.join(str(err).split())}\n")
    print(text)
    return 0
