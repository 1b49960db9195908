"""The ``ferl`` command line.

* ``ferl demo [--out DIR]`` -- the short demo of the whole pipeline;
* ``ferl train --clusters K --out DIR`` (or ``--dr``) -- train a pendulum bank; a run
  whose policies fail their own centre exits with status 1 and leaves ``DIR`` as it
  was, unless ``--keep-partial`` keeps the partial bank;
* ``ferl evaluate BANK [--json FILE]`` -- failure statistics of a saved bank
  (a folder in the :mod:`ferl_ctrl.pretrained` layout, or a shipped name), with a
  progress bar on stderr; the table states the test (grid, start at theta = pi,
  20 s, 50 N m, 0.1 rad) and the JSON stores fractions (``units`` says so); for a
  bank of any plant, ``ferl evaluate --model package.module:function BANK`` (the
  model is not needed for a shipped one such as ``cartpole-c8``) rolls the
  ensembles, each policy alone and a per-plant LQR out on held-out random plants
  (``--plants N``) from the task's start states, with Wilson intervals;
* ``ferl train --model package.module:function --out DIR`` -- a bank for the task
  that function returns (any plant); the manifest records the spec;
* ``ferl reproduce NAME [--out DIR] [--trials-dir DIR]`` -- regenerate a result of
  the paper: ``failures-c10``, ``failures-c30``, ``trials-c10``, ``trials-c30`` (the
  training trials of ``docs/results/trials-c{10,30}-v64``, resumable: ten trials and the
  ten-seed fair DR at K = 10, three trials at K = 30, 64 validation plants per cell),
  ``time-varying``, ``validated-c10``, ``validated-c30`` (the validity map of the shipped
  bank and the validated fusion on the held-out plants and the grid), ``validated-fresh``
  (the validated fusion of both shipped banks on 2000 fresh plants), ``slung-load``,
  ``slung-load-trials`` (ten trainings of the slung-load policies, resumable), ``costs``
  (the training cost of every method beside its failure, collected from the committed
  results in ``--trials-dir``, ``docs/results`` by default); the failure statistics take
  further training trials from ``--trials-dir``; beyond the paper, ``hard-box`` (the
  choice of the hard family's box on box-selection plants; with ``--trials-dir DIR``, the
  check of that choice with the trained banks ``pendulum-c10-s*`` in ``DIR``) and
  ``hard-c10``,
  ``hard-c30`` (the training trials on that box, ``docs/results/hard-c{10,30}``,
  resumable: eight ensemble trials and eight DR seeds at K = 10, three trials at K = 30),
  ``hard-time-varying`` (random l, m profiles inside the hard box: FERL + RLS against the
  fixed guess and the true parameters, for the bank ``pendulum-c10-s0`` in
  ``--trials-dir``, ``docs/results/hard-c10/banks`` by default), ``which-controller``
  (the short answer of the docs page "Which controller to use", from
  the committed summaries in ``--trials-dir``, ``docs/results`` by default); the named
  trials results, ``validated-c*`` (``--ship``), ``slung-load`` (``--policies lqr``,
  ``--bank DIR``, ``--train``), ``slung-load-trials`` and ``costs`` take further options of
  their runner after the name (``ferl reproduce hard-c10 --seeds 6-7``);
* ``ferl reproduce RUNNER [options]`` -- an experiment runner with all its options:
  ``trials`` (training trials of any configuration, resumable), ``anatomy``, ``select``,
  ``cartpole``, ``validated`` (``ferl reproduce RUNNER --help``); the one command line of the
  reproduction (its modules have no ``python -m`` entry points of their own);
* ``ferl status DIR [--json FILE]`` -- how far the training runs writing checkpoints
  under ``DIR`` are (e.g. a ``ferl reproduce trials-c10`` in the background): env steps
  against the budget, the best validation fraction, time trained and left (at the
  recent training rate), and the
  banks already finished.

Errors in the input (a typed :class:`ferl_ctrl.FerlError`, or a missing or
unwritable file given on the command line) are reported on one line,
``ferl: error: ...``, with exit status 2; a training whose policies fail their own
centre (without ``--keep-partial``) exits with status 1; an interruption (Ctrl-C)
exits with status 130.  Output files and folders are checked before any work is done.
"""

import argparse
import contextlib
import json
import os
import sys
import tempfile

from . import safeio
from .exceptions import FerlError, FerlValueError
from .experiments.cli_args import EXIT_USAGE, FerlArgumentParser, plain_text

__all__ = ["main", "status_table", "elapsed_ticker", "TICKED"]

REPRODUCE_TRIALS = {"10": ("--seeds", "0-9", "--dr-seeds", "0-9"), "30": ("--seeds", "0-2")}
"""Seeds of ``ferl reproduce trials-cK``: the design of ``docs/results/trials-c{K}-v64``
(ten ensemble trials and the ten-seed fair DR at K = 10, three trials at K = 30)."""

REPRODUCE_HARD = {"10": ("--seeds", "0-7", "--dr-seeds", "0-7"), "30": ("--seeds", "0-2")}
"""Seeds of ``ferl reproduce hard-cK``: the design of ``docs/results/hard-c{K}`` (eight
ensemble trials and eight DR seeds at K = 10, the fewest pairs whose exact Wilcoxon tests can
pass Holm over the goal's four comparisons and over FERL's six; three trials at K = 30)."""

REPRODUCE = ("failures-c10", "failures-c30", "trials-c10", "trials-c30", "time-varying",
             "validated-c10", "validated-c30", "validated-fresh", "slung-load",
             "slung-load-trials", "costs", "hard-box", "hard-c10", "hard-c30",
             "hard-time-varying", "which-controller")

RUNNERS = {
    "trials": "training trials of any configuration and their statistics (resumable)",
    "anatomy": "where and why the ensembles of given banks fail",
    "select": "choose the bank to ship among trained candidates, on selection plants",
    "cartpole": "train, refine or evaluate a cart-pole bank",
    "validated": "the validity map and validated fusion of any bank folder",
}
"""``ferl reproduce RUNNER [options]``: the experiment runners behind the named results,
with every option of theirs (``ferl reproduce RUNNER --help``)."""

FORWARDED = ("trials-c10", "trials-c30", "hard-c10", "hard-c30", "slung-load",
             "slung-load-trials", "costs", "validated-c10", "validated-c30")
"""Named results that take further options of their runner after the name (e.g.
``ferl reproduce hard-c10 --seeds 6-7``): later options override the preset's."""

EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def _first_existing(path):
    """The nearest ancestor of ``path`` (or ``path`` itself) that exists."""
    path = os.path.abspath(path)
    while not os.path.lexists(path):
        parent = os.path.dirname(path)
        if parent == path:
            break
        path = parent
    return path


def _check_out_dir(path, option):
    """Raise :class:`FerlValueError` unless folder ``path`` exists writable or can be made."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise FerlValueError(f"{option} {path!r} is a file, not a folder; give a folder "
                             f"that exists or can be created")
    base = _first_existing(path)
    if not os.path.isdir(base):
        raise FerlValueError(f"{option} {path!r} cannot be created: {base!r} is not a "
                             f"folder; give a folder that exists or can be created")
    if not os.access(base, os.W_OK | os.X_OK):
        what = "is not writable" if base == os.path.abspath(path) else \
            f"cannot be created: {base!r} is not writable"
        raise FerlValueError(f"{option} {path!r} {what}; give a writable folder")
    # permission bits do not tell (root, read-only mounts, /proc): try it, leaving no trace
    made, parent = [], os.path.abspath(path)
    while not os.path.exists(parent):
        made.append(parent)
        parent = os.path.dirname(parent)
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as err:
        raise FerlValueError(f"{option} {path!r} cannot be written ({err.strerror or err}); "
                             f"give a writable folder") from None
    finally:
        for folder in made:                       # deepest first: the probe's folders only
            with contextlib.suppress(OSError):
                os.rmdir(folder)


def _check_out_file(path, option):
    """Raise :class:`FerlValueError` unless file ``path`` can be written (folder must exist)."""
    if os.path.isdir(path):
        raise FerlValueError(f"{option} {path!r} is a folder; give a file name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FerlValueError(f"{option} {path!r}: folder {folder!r} does not exist; give a "
                             f"file in an existing, writable folder")
    if not os.access(folder, os.W_OK | os.X_OK) or (
            os.path.exists(path) and not os.access(path, os.W_OK)):
        raise FerlValueError(f"{option} {path!r} is not writable; give a file in an "
                             f"existing, writable folder")


def _check_in_dir(path, option):
    if not os.path.isdir(path):
        what = "does not exist" if not os.path.exists(path) else "is not a folder"
        raise FerlValueError(f"{option} {path!r} {what}; give an existing folder")


def _load_bank(ref, option="BANK"):
    from . import pretrained

    return pretrained.load_ref(ref, option)


def _dr_policy():
    from . import pretrained

    if "pendulum-dr" in pretrained.available():
        return pretrained.load("pendulum-dr").bank[0]
    return None


def _trial_folders(root, prefix):
    """Folders ``root/<prefix><seed>`` holding further training trials, by seed."""
    if not root:
        return []
    found = [d for d in os.listdir(root) if d.startswith(prefix) and d[len(prefix):].isdigit()
             and os.path.isfile(os.path.join(root, d, "manifest.json"))]
    return [os.path.join(root, d) for d in sorted(found, key=lambda d: int(d[len(prefix):]))]


def _evaluate(args):
    from .experiments.failures import FailureConfig, run_failure_stats

    if args.json:
        _check_out_file(args.json, "--json")
    if args.out:
        _check_out_dir(args.out, "--out")
    if args.model is not None:
        from . import pretrained

        # the user named the module on the command line: importing it is their consent
        task = pretrained.model_task(args.model, "--model")
        pre = pretrained.load_ref(args.bank, "BANK", task=task)
    else:
        pre = _load_bank(args.bank)
    if pre.task is not None:
        return _evaluate_task(args, pre)
    if args.plants is not None:
        raise FerlValueError("--plants sets the held-out plants of a --model bank; the "
                             "pendulum banks are evaluated on the --grid")
    if pre.partition is None:
        raise FerlValueError(f"BANK {args.bank!r} has no partition.json, so no ensemble can "
                             f"be scheduled; give a bank trained on a fuzzy partition "
                             f"(e.g. pendulum-c10)")
    methods = FailureConfig.methods + (("ferl_validated",) if pre.validity is not None else ())
    res = run_failure_stats([(pre.bank, pre.partition, pre.validity)], [_dr_policy()],
                            FailureConfig(grid=args.grid, methods=methods), out_dir=args.out,
                            label=pre.manifest.get("algo"), progress=True)
    print(res.markdown())
    if args.json:
        res.save_json(args.json)
    return 0


def _evaluate_task(args, pre):
    """``ferl evaluate`` of a bank with a task (``--model`` or a manifest's model)."""
    from .experiments.task_bank import HELDOUT_SEED, evaluate_task_bank, task_markdown

    if pre.partition is None:
        raise FerlValueError(f"BANK {args.bank!r} has no partition.json, so no ensemble can "
                             f"be scheduled; give a bank trained on a fuzzy partition")
    res = evaluate_task_bank(pre.bank, pre.partition, pre.task, pre.validity,
                             plants=500 if args.plants is None else args.plants,
                             seed=HELDOUT_SEED)
    res = {"bank": pre.name, "model": args.model or pre.manifest.get("model"), **res}
    print(task_markdown(res))
    if args.out:
        safeio.write_json(os.path.join(args.out, "evaluation.json"), res)
    if args.json:
        safeio.write_json(args.json, res)
    return 0


def _n(count):
    return f"{count:,}".replace(",", " ")


def _hours(seconds):
    if seconds is None:
        return "?"
    return f"{seconds / 60:.0f} min" if seconds < 5400 else f"{seconds / 3600:.1f} h"


def status_table(status):
    """The rows of :func:`ferl_ctrl.rl.training_status` as a Markdown table.

    Parameters
    ----------
    status : list of dict

    Returns
    -------
    str

    Examples
    --------
    >>> print(status_table([]))
    no training checkpoints
    """
    import time

    if not status:
        return "no training checkpoints"
    lines = ["| checkpoint | algo | agents | env steps per agent | best validation "
             "fraction (min / median / max) | trained | left, at the recent rate | written |",
             "|---|---|---|---|---|---|---|---|"]
    for rec in status:
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(rec["modified"])) \
            if "modified" in rec else "?"
        if "error" in rec:
            lines.append(f"| {rec['path']} | {rec['algo'] or '?'} | unreadable: "
                         f"{rec['error']} | | | | | {when} |")
            continue
        steps, total = rec["env_steps"], rec["total_steps"]
        lo, hi = min(steps), max(steps)
        done = _n(lo) if lo == hi else f"{_n(lo)}-{_n(hi)}"
        frac = sorted(f for f in rec["best_fraction"] if f is not None)
        best = "not evaluated yet" if not frac else \
            f"{frac[0]:.3f} / {frac[len(frac) // 2]:.3f} / {frac[-1]:.3f}"
        left = "finished" if rec["done"] else _hours(rec["remaining_seconds"])
        lines.append(f"| {rec['path']} | {rec['algo'] or '?'} | {rec['agents']} "
                     f"({rec['active']} training) | {done} of {_n(total)} "
                     f"({100 * hi / total:.0f} %) | {best} | {_hours(rec['wall_time'])} | "
                     f"{left} | {when} |")
    return "\n".join(lines)


def _status(args):
    from .rl import training_status

    if args.json:
        _check_out_file(args.json, "--json")
    _check_in_dir(args.folder, "DIR")
    status = training_status(args.folder)
    banks = _finished_banks(args.folder)
    if args.json:                           # first: the file does not depend on the terminal
        safeio.write_json(args.json, {"checkpoints": status, "finished_banks": banks})
    print(status_table(status))
    if banks:
        print(f"\nfinished banks ({len(banks)}): {', '.join(banks)}")
    return 0


def _finished_banks(folder):
    """Bank folders (with a manifest) under ``folder``, relative to it, sorted."""
    from .pretrained import MANIFEST

    found = []
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        if MANIFEST in files:
            found.append(os.path.relpath(root, folder))
            dirs.clear()                                  # a bank holds no further banks
    return found


def _runner(name, argv):
    """``ferl reproduce NAME argv...`` of a runner of :data:`RUNNERS` (or the runner behind
    a name of :data:`FORWARDED`)."""
    if name == "trials" or name.startswith(("trials-", "hard-c")):
        from .experiments.trials import main
    elif name == "anatomy":
        from .experiments.anatomy import main
    elif name == "select":
        from .experiments.select import main
    elif name.startswith("validated"):
        from .experiments.validated import main
    elif name == "slung-load":
        from .experiments.slung_load import main
    elif name == "slung-load-trials":
        from .experiments.slung_trials import main
    elif name == "costs":
        from .experiments.costs import main
    else:
        from .experiments.cartpole import main
    status = main(argv)
    return status if isinstance(status, int) else 0


def _reproduce(args, extra=()):
    out = args.out or os.path.join("out", args.name)
    _check_out_dir(out, "--out")
    if args.trials_dir is not None:
        _check_in_dir(args.trials_dir, "--trials-dir")
    if args.name.startswith("failures-"):
        from .experiments.failures import FailureConfig, run_failure_stats

        kind = args.name.split("-")[1]
        pre = _load_bank("pendulum-" + kind)
        trials, drs = [(pre.bank, pre.partition, pre.validity)], [_dr_policy()]
        for folder in _trial_folders(args.trials_dir, f"pendulum-{kind}-s"):
            extra = _load_bank(folder, "--trials-dir bank")
            trials.append((extra.bank, extra.partition, extra.validity))
            dr_dir = folder.replace(f"pendulum-{kind}-s", "pendulum-dr-s")
            drs.append(_load_bank(dr_dir, "--trials-dir bank").bank[0]
                       if os.path.isdir(dr_dir) else None)
        methods = FailureConfig.methods + \
            (("ferl_validated",) if pre.validity is not None else ())
        res = run_failure_stats(trials, drs, FailureConfig(methods=methods), out_dir=out,
                                label=pre.manifest.get("algo"), progress=True)
        print(res.markdown())
    elif args.name.startswith("trials-"):
        K = args.name.split("-c")[1]
        return _runner("trials", ["--clusters", K, *REPRODUCE_TRIALS[K], "--validation", "64",
                                  "--executor", "processes", "--out", out, *extra])
    elif args.name == "which-controller":
        from .experiments.answer import rst_table, write_answer

        results = args.trials_dir or os.path.join("docs", "results")
        _check_in_dir(results, "--trials-dir")
        for box in write_answer(results, out_dir=out):
            print(rst_table(box))
    elif args.name == "hard-box" and args.trials_dir is not None:
        from .experiments.hard import write_confirmation

        res = write_confirmation(out, args.trials_dir)
        print(json.dumps({b: {"best": r["best"]["index"],
                              "failure %": round(100 * r["best"]["failure"], 2),
                              "passes": r["passes"]} for b, r in res["banks"].items()},
                         indent=2))
    elif args.name == "hard-box":
        from .experiments.hard import box_markdown, select_box, write_selection

        print(box_markdown(write_selection(out, select_box())))
    elif args.name == "hard-time-varying":
        from .experiments.hard import run_hard_adaptation

        banks = args.trials_dir or os.path.join("docs", "results", "hard-c10", "banks")
        _check_in_dir(banks, "--trials-dir")
        dr = os.path.join(banks, "pendulum-dr-s0")
        res = run_hard_adaptation(os.path.join(banks, "pendulum-c10-s0"), out_dir=out,
                                  dr_dir=dr if os.path.isdir(dr) else None)
        print(json.dumps({k: round(100 * v["rate"], 1)
                          for k, v in res["test"]["rates"].items()}, indent=2))
        print(json.dumps(res["hard_goals"], indent=2))
    elif args.name.startswith("hard-"):
        from .experiments.hard import HARD_BOX, HARD_STEPS

        K = args.name.split("-c")[1]
        box = ",".join(f"{n}={lo:g}:{hi:g}" for n, (lo, hi) in HARD_BOX.items())
        return _runner("trials", ["--clusters", K, *REPRODUCE_HARD[K], "--validation", "64",
                                  "--steps", str(HARD_STEPS), "--box", box, "--out", out,
                                  *extra])
    elif args.name == "time-varying":
        from .experiments.time_varying import reproduce

        res = reproduce(out, _load_bank("pendulum-c10"))
        print(json.dumps({"scenario": res["scenario"]["success"],
                          "adaptation": res["adaptation"]["test"]["rates"],
                          "chosen": res["adaptation"]["chosen"],
                          "goals": res["adaptation"]["goals"]}, indent=2))
    elif args.name == "validated-fresh":
        return _runner("validated", ["--fresh", out])
    elif args.name.startswith("validated-"):
        return _runner("validated", ["pendulum-" + args.name.split("-")[1], out, *extra])
    elif args.name == "costs":
        results = args.trials_dir or os.path.join("docs", "results")
        _check_in_dir(results, "--trials-dir")
        return _runner("costs", ["--results", results, "--out", out, *extra])
    elif args.name == "slung-load-trials":
        _runner("slung-load-trials", ["--out", out, *extra])
    else:
        _runner("slung-load", ["--out", out, *extra])
    print(f"-> {out}")
    return 0


def _parser():
    from .safeio import __version__

    parser = FerlArgumentParser(prog="ferl", description=plain_text(__doc__),
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"ferl {__version__}",
                        help="print the version of ferl_ctrl and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = sub.add_parser("demo", help="short demo of the pipeline: a figure and a table",
                          description="Short demo of the whole pipeline: a figure and a "
                                      "table.")
    demo.add_argument("--out", default="out/demo", metavar="DIR",
                      help="output folder, created if missing (default: %(default)s)")
    sub.add_parser("train", help="train a pendulum bank or one of any --model (see ferl "
                                 "train --help)",
                   add_help=False)
    ev = sub.add_parser("evaluate", help="failure statistics of a saved bank",
                        description="Failure statistics of a saved bank: over the grid of "
                                    "pendulums, or, for a bank of a --model task, on "
                                    "held-out random plants of its box against a per-plant "
                                    "LQR.")
    ev.add_argument("bank", metavar="BANK",
                    help="bank folder (ferl_ctrl.pretrained layout) or shipped name "
                         "(e.g. pendulum-c10, cartpole-c8)")
    ev.add_argument("--model", default=None, metavar="package.module:function",
                    help="the bank's task: this function returns it (the module is "
                         "imported, i.e. its code runs, because you name it here); needed "
                         "for a bank trained with 'ferl train --model' unless it is a "
                         "shipped model")
    ev.add_argument("--plants", type=_positive_int, default=None, metavar="N",
                    help="held-out random plants of a --model bank (default 500)")
    ev.add_argument("--json", default=None, metavar="FILE",
                    help="write the statistics to this file (its folder must exist)")
    ev.add_argument("--out", default=None, metavar="DIR",
                    help="folder for the figures and table, created if missing")
    ev.add_argument("--grid", type=_grid, default=40, metavar="N",
                    help=f"plants per axis, an integer from 1 to {MAX_GRID} (default: "
                         f"%(default)s)")
    rep = sub.add_parser("reproduce", help="regenerate a result of the paper, or run an "
                                           "experiment runner",
                         description="Regenerate a result of the paper (NAME), or run an "
                                     "experiment runner with its own options: "
                         + "; ".join(f"'ferl reproduce {k} --help' ({v})"
                                     for k, v in RUNNERS.items())
                         + ".  The named results " + ", ".join(FORWARDED) + " take further "
                           "options of their runner after the name (they override the "
                           "preset's, e.g. 'ferl reproduce hard-c10 --seeds 6-7').")
    rep.add_argument("name", choices=REPRODUCE + tuple(RUNNERS), metavar="NAME",
                     help="the result: " + ", ".join(REPRODUCE) + "; or a runner: "
                          + ", ".join(RUNNERS))
    rep.add_argument("--out", default=None, metavar="DIR",
                     help="output folder, created if missing (default: out/NAME)")
    rep.add_argument("--trials-dir", default=None, metavar="DIR",
                     help="failures-*: also evaluate the banks pendulum-cK-s<seed> (and "
                          "pendulum-dr-s<seed>) found in this folder, made by "
                          "'ferl train --seed S'; costs: the results folder to read "
                          "(default: docs/results)")
    st = sub.add_parser("status", help="progress of the training runs under a folder",
                        description="Progress of every training checkpoint under DIR (read "
                                    "from the checkpoints' headers, so it is cheap and safe "
                                    "while the runs write them).")
    st.add_argument("folder", metavar="DIR",
                    help="a run's output or checkpoint folder (searched recursively)")
    st.add_argument("--json", default=None, metavar="FILE",
                    help="also write the status to this file (its folder must exist)")
    return parser


def _train_paths(argv):
    """The output folders given to ``ferl train`` (checked before training)."""
    pre = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    pre.add_argument("--out", default=None)
    pre.add_argument("--checkpoint-dir", default=None)
    known, _ = pre.parse_known_args(argv)
    return {"--out": known.out, "--checkpoint-dir": known.checkpoint_dir}


MAX_GRID = 300
"""Largest ``ferl evaluate --grid N``: N x N plants are rolled out at once (N = 300 is
90 000 plants, about 1.5 GB per batched rollout of 400 samples)."""

U_MAX_RANGE = (0.1, 1e6)
"""Accepted ``ferl train --u-max`` (N m): below 0.1 N m no pendulum of the box moves
measurably in a 20 s episode (gravity's torque is 29-196 N m), above 10^6 the torque
limit is no limit."""

TRAIN_LIMITS = {"--clusters": 1000, "--seeds-per-center": 100, "--validation": 100_000,
                "--refine-validation": 1_000_000, "--refine-check": 1_000_000}
"""Upper bounds of the ``ferl train`` sizes that allocate (agents, rollout batches)."""

REFINE_OPTIONS = ("--refine-budget", "--refine-action", "--refine-validation", "--refine-check")
"""``ferl train`` options that only act on a refinement, so they need ``--target-failure``."""


def _check_train_args(argv):
    """Refuse ``ferl train`` arguments that would make the run meaningless (before training).

    Plausibility range of ``--u-max``, upper bounds of the sizes in
    :data:`TRAIN_LIMITS`, and options that would be silently ignored: the
    refinement options without ``--target-failure``, ``--clusters`` with
    ``--dr``.  Other checks are
    :class:`~ferl_ctrl.experiments.pretrain.PretrainConfig`'s.  Options are
    recognised by their full names (``--opt VALUE`` or ``--opt=VALUE``).
    """
    given, values = set(), {}
    for i, a in enumerate(argv):
        name, eq, val = a.partition("=")
        if name in TRAIN_LIMITS or name in REFINE_OPTIONS or name in ("--u-max",
                                                                      "--target-failure"):
            given.add(name)
            if eq:
                values[name] = val
            elif i + 1 < len(argv):
                values[name] = argv[i + 1]
    if "--u-max" in values:
        lo, hi = U_MAX_RANGE
        try:
            u = float(values["--u-max"])
        except ValueError:
            u = None                          # the parser reports a non-number
        if u is not None and not lo <= u <= hi and not u <= 0:    # <= 0: the config's error
            raise FerlValueError(f"--u-max {values['--u-max']} N m is not a plausible torque "
                                 f"limit; accepted: {lo:g} to {hi:g} N m (default 50)")
    for name, hi in TRAIN_LIMITS.items():
        try:
            n = int(values[name]) if name in values else None
        except ValueError:
            n = None
        if n is not None and n > hi:
            raise FerlValueError(f"{name} {n} is too large (it sizes what is allocated); "
                                 f"accepted: at most {hi}")
    if "--dr" in argv and "--clusters" in given:
        raise FerlValueError("--clusters has no effect with --dr (the DR baseline is one "
                             "policy for the whole box); give one of them")
    if "--target-failure" not in given:
        extra = [o for o in REFINE_OPTIONS if o in given]
        if extra:
            raise FerlValueError(f"{', '.join(extra)} only act on a refinement, which "
                                 f"--target-failure asks for; give --target-failure (e.g. "
                                 f"0.5%) or leave {'them' if len(extra) > 1 else 'it'} out")


def _grid(text):
    value = _positive_int(text)
    if value > MAX_GRID:
        raise argparse.ArgumentTypeError(
            f"expected at most {MAX_GRID} plants per axis, got {text!r} ({value}^2 plants "
            f"would not fit in memory)")
    return value


def _run(argv, user_paths):
    if argv[:1] == ["train"]:
        from .experiments.train_cli import main as train_main

        if not {"-h", "--help"} & set(argv[1:]):
            _check_train_args(argv[1:])
            for option, path in _train_paths(argv[1:]).items():
                if path is not None:
                    user_paths.append(path)
                    _check_out_dir(path, option)
        return train_main(argv[1:])
    if argv[:1] == ["reproduce"] and argv[1:2] and argv[1] in RUNNERS:
        return _runner(argv[1], argv[2:])
    if argv[:1] == ["reproduce"] and argv[1:2] and argv[1] in FORWARDED \
            and {"-h", "--help"} & set(argv[2:]):
        return _runner(argv[1], ["--help"])          # the options it forwards
    parser = _parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not (args.command == "reproduce" and args.name in FORWARDED):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    for name in ("bank", "json", "out", "trials_dir", "folder"):
        if getattr(args, name, None):
            user_paths.append(getattr(args, name))
    if args.command == "demo":
        from .experiments.demo import run_demo

        _check_out_dir(args.out, "--out")
        run_demo(args.out)
        return 0
    if args.command == "evaluate":
        return _evaluate(args)
    if args.command == "status":
        return _status(args)
    if args.name in TICKED:
        with elapsed_ticker(f"ferl reproduce {args.name}"):
            return _reproduce(args, extra)
    return _reproduce(args, extra)


TICKED = ("time-varying", "validated-c10", "validated-c30", "validated-fresh", "slung-load",
          "hard-box",
          "hard-time-varying", "costs")
"""``ferl reproduce`` names whose work shows no bar of its own: :func:`elapsed_ticker`
reports their elapsed time on stderr (the trials commands show their training bars)."""


@contextlib.contextmanager
def elapsed_ticker(label, after=2.0, every=None, stream=None):
    """Report ``label: N s`` on stderr while a command runs longer than ``after`` seconds.

    On a terminal the line is rewritten every second; otherwise a line is
    written every ``every`` seconds (15 by default), so logs stay short.  The
    ticker is a daemon thread; it stops (and ends its line) when the block
    exits, also on an error, so an error message still starts on its own line.

    Examples
    --------
    >>> import io, time
    >>> out = io.StringIO()
    >>> with elapsed_ticker("job", after=0.05, every=0.05, stream=out):
    ...     time.sleep(0.2)
    >>> out.getvalue().splitlines()[0].startswith("job: running, ")
    True
    """
    import threading
    import time

    stream = sys.stderr if stream is None else stream
    tty = bool(getattr(stream, "isatty", lambda: False)())
    every = (1.0 if tty else 15.0) if every is None else every
    stop, t0, wrote = threading.Event(), time.monotonic(), []

    def run():
        if stop.wait(after):
            return
        while True:
            text = f"{label}: running, {time.monotonic() - t0:.0f} s"
            try:
                stream.write(("\r" + text) if tty else text + "\n")
                stream.flush()
            except (OSError, ValueError):          # a closed stream: stop quietly
                return
            wrote.append(True)
            if stop.wait(every):
                return

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=1.0)
        if wrote and tty:
            with contextlib.suppress(OSError, ValueError):
                stream.write("\n")
                stream.flush()


def _on_user_path(err, user_paths):
    """Whether an ``OSError`` concerns a path given on the command line (or below it)."""
    names = [getattr(err, "filename", None), getattr(err, "filename2", None)]
    for name in names:
        if not isinstance(name, (str, bytes, os.PathLike)):
            continue
        name = os.path.abspath(os.fsdecode(name))
        for path in user_paths:
            path = os.path.abspath(path)
            if name == path or name.startswith(path.rstrip(os.sep) + os.sep):
                return True
    return False


def main(argv=None):
    """Entry point of ``ferl``.

    A :class:`ferl_ctrl.FerlError`, or an ``OSError`` (missing file, no
    permission, ...) on a path given on the command line, is printed as one
    line ``ferl: error: ...`` and gives exit status 2; Ctrl-C gives one line
    and status 130; a closed output pipe (``ferl status DIR | head``) ends
    quietly with status 141, as a shell tool killed by SIGPIPE; running out of
    memory is one line and status 1.  Any other exception is a bug and keeps
    its traceback.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (``sys.argv[1:]`` by default).

    Returns
    -------
    int
        Exit status.
    """
    argv = sys.argv[1:] if argv is None else [os.fspath(a) for a in argv]
    user_paths = []
    try:
        status = _run(argv, user_paths)
        sys.stdout.flush()                  # a closed pipe shows here, not at exit
        return status
    except BrokenPipeError:
        # the reader went away: no traceback; point stdout at devnull so the
        # interpreter's final flush does not raise again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print("ferl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except FerlError as err:
        message = " ".join(str(err).split()) or type(err).__name__
        print(f"ferl: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print("ferl: error: out of memory (try a smaller --grid, fewer plants or fewer "
              "agents)", file=sys.stderr)
        return 1
    except OSError as err:
        if not _on_user_path(err, user_paths):
            raise
        reason = err.strerror or type(err).__name__
        print(f"ferl: error: {reason}: {os.fsdecode(err.filename)!r}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
