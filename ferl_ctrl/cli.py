"""The ``ferl`` command line.

* ``ferl demo [--out DIR]`` -- the short demo of the whole pipeline;
* ``ferl train --clusters K --out DIR`` (or ``--dr``) -- train a pendulum bank;
* ``ferl evaluate BANK [--json FILE]`` -- failure statistics of a saved bank
  (a folder in the :mod:`ferl_ctrl.pretrained` layout, or a shipped name);
* ``ferl reproduce NAME [--out DIR] [--trials-dir DIR]`` -- regenerate a result of
  the paper: ``failures-c10``, ``failures-c30``, ``time-varying``, ``slung-load``
  (the failure statistics take further training trials from ``--trials-dir``).
"""

import argparse
import json
import os
import sys

__all__ = ["main"]

REPRODUCE = ("failures-c10", "failures-c30", "time-varying", "slung-load")


def _load_bank(ref):
    from . import pretrained

    if os.path.isdir(ref):
        return pretrained.load(os.path.basename(os.path.normpath(ref)), path=ref)
    return pretrained.load(ref)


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

    pre = _load_bank(args.bank)
    if pre.partition is None:
        print(f"{args.bank}: no partition.json, cannot schedule an ensemble", file=sys.stderr)
        return 2
    res = run_failure_stats([(pre.bank, pre.partition)], [_dr_policy()],
                            FailureConfig(grid=args.grid), out_dir=args.out,
                            label=pre.manifest.get("algo"))
    print(res.markdown())
    if args.json:
        res.save_json(args.json)
    return 0


def _reproduce(args):
    out = args.out or os.path.join("out", args.name)
    if args.name.startswith("failures-"):
        from .experiments.failures import FailureConfig, run_failure_stats

        kind = args.name.split("-")[1]
        pre = _load_bank("pendulum-" + kind)
        trials, drs = [(pre.bank, pre.partition)], [_dr_policy()]
        for folder in _trial_folders(args.trials_dir, f"pendulum-{kind}-s"):
            extra = _load_bank(folder)
            trials.append((extra.bank, extra.partition))
            dr_dir = folder.replace(f"pendulum-{kind}-s", "pendulum-dr-s")
            drs.append(_load_bank(dr_dir).bank[0] if os.path.isdir(dr_dir) else None)
        res = run_failure_stats(trials, drs, FailureConfig(), out_dir=out,
                                label=pre.manifest.get("algo"))
        print(res.markdown())
    elif args.name == "time-varying":
        from .experiments.time_varying import run_time_varying

        pre = _load_bank("pendulum-c10")
        res = run_time_varying(pre.bank, pre.partition, _dr_policy(), out_dir=out)
        print(json.dumps(res["success"], indent=2))
    else:
        from .experiments.slung_load import SlungLoadConfig, run_slung_load

        res = run_slung_load(SlungLoadConfig(bank="pretrained"), out_dir=out)
        print(res.markdown())
    print(f"-> {out}")
    return 0


def main(argv=None):
    """Entry point of ``ferl``.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (``sys.argv[1:]`` by default).

    Returns
    -------
    int
        Exit status.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["train"]:
        from .experiments.pretrain import main as train_main

        return train_main(argv[1:])
    parser = argparse.ArgumentParser(prog="ferl", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="short demo of the pipeline: a figure and a table")
    demo.add_argument("--out", default="out/demo", help="output folder")
    sub.add_parser("train", help="train a pendulum bank (see ferl train --help)")
    ev = sub.add_parser("evaluate", help="failure statistics of a saved bank")
    ev.add_argument("bank", help="bank folder or shipped name (e.g. pendulum-c10)")
    ev.add_argument("--json", default=None, help="write the statistics to this file")
    ev.add_argument("--out", default=None, help="folder for the figures and table")
    ev.add_argument("--grid", type=int, default=40, help="plants per axis")
    rep = sub.add_parser("reproduce", help="regenerate a result of the paper")
    rep.add_argument("name", choices=REPRODUCE)
    rep.add_argument("--out", default=None)
    rep.add_argument("--trials-dir", default=None,
                     help="failures-*: also evaluate the banks pendulum-cK-s<seed> (and "
                          "pendulum-dr-s<seed>) found here, made by `ferl train --seed S`")
    args = parser.parse_args(argv)
    if args.command == "demo":
        from .experiments.demo import run_demo

        run_demo(args.out)
        return 0
    if args.command == "evaluate":
        return _evaluate(args)
    return _reproduce(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
