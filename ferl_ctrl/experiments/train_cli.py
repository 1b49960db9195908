"""Train and export the shipped policy banks (``ferl train``), the command line.

:func:`main` is ``ferl train`` over :mod:`ferl_ctrl.experiments.pretrain` (the
training functions and :class:`~ferl_ctrl.experiments.pretrain.PretrainConfig`);
:func:`add_bank_options` is the one table of a bank's options, shared with
``ferl reproduce trials``; :func:`failed_centres` is the exit rule's reading of a
manifest.
"""

import argparse

import numpy as np

from .. import pretrained
from . import pretrain
from .pretrain import ALGOS, PretrainConfig

__all__ = ["add_bank_options", "add_agent_options", "bank_config", "TRAINING", "AGENT",
           "REFINING", "failed_centres", "main"]


def _share(text):
    """``"0.5%"`` -> 0.005, ``"0.005"`` -> 0.005 (argparse type)."""
    t = str(text).strip()
    try:
        return float(t[:-1]) / 100 if t.endswith("%") else float(t)
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"expected a share such as 0.5% or 0.005, got {text!r}") from err


def _q_option(text):
    """``KEY=VALUE`` of a QLearningConfig field; VALUE is JSON (``bins=[41,41]``)."""
    import json

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (e.g. n_actions=9), got {text!r}")
    try:
        return key.strip(), json.loads(value)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(
            f"the value of {key!r} must be JSON (a number, [41, 41], true), got "
            f"{value!r}") from err


class _QOptions(argparse.Action):
    def __call__(self, parser, namespace, value, option_string=None):
        opts = dict(getattr(namespace, self.dest, None) or {})
        opts[value[0]] = value[1]
        setattr(namespace, self.dest, opts)


TRAINING = ("algo", "train_on", "validation", "retries", "features")
"""The :class:`~ferl_ctrl.experiments.pretrain.PretrainConfig` fields that ``ferl train`` and
the trials runner both expose."""
AGENT = ("total_steps", "settle_after", "budget", "pool_cap", "success_margin", "threads")
"""The fields of the learner's config (:class:`~ferl_ctrl.rl.DDPGConfig`) that both expose
(with ``--q-option`` for any :class:`~ferl_ctrl.rl.QLearningConfig` field)."""
REFINING = ("target_failure", "refine_budget", "refine_action", "refine_validation",
            "refine_check")
"""The refinement fields, also exposed by both."""


def add_bank_options(ap, *names):
    """Add the options of the :class:`~ferl_ctrl.experiments.pretrain.PretrainConfig` fields
    ``names``, in this order.

    The one table of option names of a bank's settings (``n_clusters`` is
    ``--clusters``, the others their field's name); help and default come from the field
    (:func:`~ferl_ctrl.experiments.cli_args.add_config_options`).

    Returns
    -------
    list of str
        The fields added.
    """
    from ..features import FEATURES
    from ..refine import ACTIONS
    from .cli_args import add_config_options

    kw = {"model": {"type": str, "metavar": "package.module:function"},
          "algo": {"choices": list(ALGOS)},
          "train_on": {"choices": ["center", "cell"]},
          "features": {"type": str, "choices": sorted(FEATURES)},
          "target_failure": {"type": _share}, "refine_budget": {"type": int},
          "refine_action": {"choices": list(ACTIONS)}, "refine_check": {"type": int},
          "box": {"type": str, "metavar": "l=LO:HI,m=LO:HI"}}
    return add_config_options(ap, PretrainConfig, {
        n: ("--clusters" if n == "n_clusters" else "--" + n.replace("_", "-"), kw.get(n, {}))
        for n in names})


def add_agent_options(ap, *names):
    """Add the options of the learner's fields ``names`` (of
    :class:`~ferl_ctrl.rl.DDPGConfig`; ``total_steps`` is ``--steps``), and ``--q-option``
    for the fields of :class:`~ferl_ctrl.rl.QLearningConfig`.

    Returns
    -------
    list of str
        The fields added; the parsed ``--q-option`` pairs are ``q_options``
        (see :func:`bank_config`).
    """
    from ..rl.ddpg_config import BUDGETS, DDPGConfig
    from ..rl.qlearning import QLearningConfig
    from .cli_args import add_config_options

    kw = {"total_steps": {"note": f"; {QLearningConfig.total_steps} with --algo qlearning"},
          "success_margin": {"metavar": "SECONDS"}, "budget": {"choices": list(BUDGETS)},
          "threads": {"type": int}}
    added = add_config_options(ap, DDPGConfig, {
        n: ("--steps" if n == "total_steps" else "--" + n.replace("_", "-"), kw.get(n, {}))
        for n in names})
    ap.add_argument("--q-option", dest="q_options", type=_q_option, action=_QOptions,
                    default=argparse.SUPPRESS, metavar="KEY=VALUE",
                    help="with --algo qlearning: a field of QLearningConfig, VALUE in JSON, "
                         "e.g. bins=[41,41] or n_actions=9 (repeat for several)")
    return added


def bank_config(args, banks, agent, **changes):
    """The :class:`~ferl_ctrl.experiments.pretrain.PretrainConfig` of parsed options:
    the bank fields ``banks`` and the learner fields ``agent`` found in ``args`` (with its
    ``q_options``), then ``changes``."""
    given = {n: getattr(args, n) for n in banks if hasattr(args, n)}
    learner = {n: getattr(args, n) for n in agent if hasattr(args, n)}
    learner.update(getattr(args, "q_options", None) or {})
    return PretrainConfig(**{**given, **changes}, agent=learner or None)


def main(argv=None):
    """``ferl train``: train a pendulum bank, the DR baseline, or a bank of any ``--model``."""
    from .cli_args import FerlArgumentParser, plain_text

    ap = FerlArgumentParser(prog="ferl train", description=plain_text(__doc__.splitlines()[0]))
    names = add_bank_options(ap, "model", "n_clusters")
    ap.add_argument("--dr", action="store_true", help="train the DR baseline instead")
    names += add_bank_options(ap, *TRAINING, "seeds_per_center", "u_max")
    agent = add_agent_options(ap, *AGENT, "seed", "updates_per_step", "patience")
    names += add_bank_options(ap, *REFINING)
    ap.add_argument("--from", dest="source", default=None, metavar="BANK",
                    help="refine this saved bank (folder or shipped name) instead of training "
                         "one; needs --target-failure")
    ap.add_argument("--executor", default="serial", choices=["serial", "processes", "ray"],
                    help="where the agents train")
    ap.add_argument("--checkpoint-dir", default=None,
                    help="resumable checkpoints here (a rerun continues)")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--keep-partial", action="store_true",
                    help="keep a bank some of whose policies fail their own centre (exit 0); "
                         "without it such a run exits with status 1, says which centres "
                         "failed and leaves --out as it was")
    args = ap.parse_args(argv)
    given = {n: getattr(args, n) for n in names if hasattr(args, n)}
    if "model" in given:
        bad = [o for o, n in (("--dr", args.dr), ("--from", args.source is not None),
                              ("--u-max", "u_max" in given),
                              ("--features", "features" in given)) if n]
        if bad:
            ap.error(f"{', '.join(bad)} belong to the pendulum banks; with --model the "
                     f"task's own plant, force limits and box are used: leave "
                     f"{', '.join(bad)} out")
    cfg = bank_config(args, names, agent, **({"n_clusters": 2} if args.dr else {}))
    if args.source is not None:
        if args.dr or cfg.target_failure is None:
            ap.error("--from refines a bank: give --target-failure, and not --dr")
        pre = pretrain.refine_pendulum_bank(args.source, args.out, cfg, executor=args.executor)
        last = pre.manifest["refinement"][-1]
        check = last.get("check_failure")
        print(f"{pre.manifest['name']}: validation failure {last['failure']:.2%}"
              + ("" if check is None else f", check {check:.2%}")
              + f" after {last['env_steps']} env steps ({last['action']}) -> {args.out}")
        return 0
    import shutil
    import sys
    import tempfile

    pretrained.check_target(args.out)               # refuse a bad --out before training
    staging = tempfile.mkdtemp(prefix="ferl-train-")    # --out stays untouched until the end
    try:
        if args.dr:
            pre = pretrain.train_pendulum_dr(staging, cfg, checkpoint_dir=args.checkpoint_dir)
        else:
            pre = pretrain.train_pendulum_bank(staging, cfg, executor=args.executor,
                                               checkpoint_dir=args.checkpoint_dir)
        failed = failed_centres(pre.manifest)
        n = len(pre.bank)
        if failed and not args.keep_partial:
            where = "; ".join(f"centre {k} ({_centre_text(c)})" for k, c in failed[:5])
            more = f" and {len(failed) - 5} more" if len(failed) > 5 else ""
            resume = (f"rerun with the same --checkpoint-dir {args.checkpoint_dir!r} and "
                      f"--keep-partial to keep it without training again, "
                      if args.checkpoint_dir else "")
            print(f"ferl: error: {len(failed)} of {n} policies fail their own centre "
                  f"({where}{more}) after {cfg.agent.total_steps} env steps per agent, so the "
                  f"bank is partial and was not written to {args.out!r}; train longer "
                  f"(--steps) or with more agents per centre (--seeds-per-center), "
                  f"{resume}or give --keep-partial to keep a partial bank",
                  file=sys.stderr)
            return 1
        pretrained.save(args.out, pre.bank, pre.partition, pre.manifest, pre.validity)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    kept = f" (partial bank kept: centres {[k for k, _ in failed]} fail their own centre)" \
        if failed else ""
    goal = "swing up" if cfg.model is None else "succeed on"
    print(f"{pre.manifest['name']}: {n - len(failed)}/{n} policies {goal} their own "
          f"centre{kept} -> {args.out}")
    return 0


def failed_centres(manifest):
    """The centres whose policy fails its own centre plant, from a bank's manifest.

    Parameters
    ----------
    manifest : dict
        A training manifest: its ``per_center`` rows (``center_success``), or
        else its ``success`` (K x agents) table.

    Returns
    -------
    list of (int, dict)
        ``(index, centre parameters)`` of each failing centre, in order.

    Examples
    --------
    >>> failed_centres({"per_center": [
    ...     {"center": {"l": 6.5, "m": 1.0}, "center_success": True},
    ...     {"center": {"l": 7.5, "m": 2.0}, "center_success": False}]})
    [(1, {'l': 7.5, 'm': 2.0})]
    >>> failed_centres({"success": [[False, True], [False, False]], "centers": [[6, 1], [8, 2]],
    ...                 "param_names": ["l", "m"]})
    [(1, {'l': 8, 'm': 2})]
    """
    rows = manifest.get("per_center")
    if rows:
        return [(k, dict(r.get("center") or {})) for k, r in enumerate(rows)
                if not r.get("center_success", True)]
    names = manifest.get("param_names") or []
    centres = manifest.get("centers") or []
    return [(k, dict(zip(names, centres[k])) if k < len(centres) else {})
            for k, s in enumerate(manifest.get("success") or []) if not np.any(s)]


def _centre_text(centre):
    return ", ".join(f"{n} = {v:.3g}" for n, v in centre.items()) or "?"
