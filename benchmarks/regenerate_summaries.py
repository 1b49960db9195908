"""Recompute the committed statistics of docs/results from the committed records, no training.

Every summary whose numbers come from :mod:`ferl_ctrl.stats` is rewritten from the
records it was computed from:

* the training-trials folders (``summary.json`` of format ``ferl-trials-summary/1``):
  :func:`ferl_ctrl.experiments.trial_summary.write_summary` on the trial JSONs under
  ``trials/`` (and the bank manifests under ``manifests/``), with the folder's own
  K, bootstrap resamples and seed; the figures are not redrawn (``plots=False``:
  they show the per-trial values, which do not change);
* ``slung_trials``: :func:`ferl_ctrl.experiments.slung_trials.summarize` of the
  flights ``trials/s*/results.json`` (its ``config`` kept);
* the validated-fusion records (``validated-*/validated.json``, ``earlier/*.json``):
  the Wilson interval of each stored failure count (the McNemar tests need the
  per-plant outcomes, which are not stored; they were SciPy's binomtest already).

``costs.json`` reads these summaries: rerun ``ferl reproduce costs``
afterwards.

Command (from the repository root)::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/regenerate_summaries.py [--results docs/results]
"""

import argparse
import glob
import json
import os
import sys


def trial_folders(results):
    """The training-trials folders of ``results`` (their summary's format)."""
    out = []
    for path in sorted(glob.glob(os.path.join(results, "*", "summary.json"))):
        with open(path) as fh:
            if json.load(fh).get("format") == "ferl-trials-summary/1":
                out.append(os.path.dirname(path))
    return out


def regenerate_trials(folder):
    """Rewrite ``summary.json`` / ``summary.md`` of one trials folder from its trial JSONs."""
    from ferl_ctrl.experiments.pretrain import PretrainConfig
    from ferl_ctrl.experiments.trial_summary import write_summary
    from ferl_ctrl.experiments.trials import TrialsConfig

    with open(os.path.join(folder, "summary.json")) as fh:
        old = json.load(fh)
    cfg = TrialsConfig(PretrainConfig(n_clusters=old["n_clusters"]), seeds=None, dr_seeds=None,
                       evaluate_only=True, plots=False, n_boot=old["n_boot"],
                       boot_seed=old["boot_seed"])
    return write_summary(folder, cfg)


def regenerate_slung(folder):
    """Rewrite the slung-load trials' ``summary.json`` / ``summary.md`` from the flights."""
    from ferl_ctrl import safeio
    from ferl_ctrl.experiments import slung_trials as st

    with open(os.path.join(folder, "summary.json")) as fh:
        old = json.load(fh)
    flights = []
    for j in range(old["n_trials"]):
        with open(os.path.join(folder, "trials", f"s{j}", "results.json")) as fh:
            flights.append(json.load(fh))
    summary = st.summarize(flights)
    summary["config"] = old["config"]
    safeio.write_json(os.path.join(folder, "summary.json"), summary)
    safeio.write_file(os.path.join(folder, "summary.md"), st.markdown(summary))
    return summary


def regenerate_validated(path):
    """Recompute the Wilson interval of every stored failure count of a validated record."""
    from ferl_ctrl.stats import wilson_interval

    with open(path) as fh:
        rec = json.load(fh)
    for s in rec.get("sets", {}).values():
        for row in s["methods"].values():
            if "failures" in row:
                row["lo"], row["hi"] = wilson_interval(row["failures"], s["n"])
    with open(path, "w") as fh:
        json.dump(rec, fh, indent=2)
    return rec


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=os.path.join("docs", "results"))
    args = ap.parse_args(argv)
    for folder in trial_folders(args.results):
        regenerate_trials(folder)
        print("trials summary:", folder)
    slung = os.path.join(args.results, "slung_trials")
    if os.path.isfile(os.path.join(slung, "summary.json")):
        regenerate_slung(slung)
        print("slung-load trials summary:", slung)
    for path in sorted(glob.glob(os.path.join(args.results, "validated-c*", "validated.json"))
                       + glob.glob(os.path.join(args.results, "validated-c*", "earlier",
                                                "*.json"))):
        regenerate_validated(path)
        print("validated record:", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
