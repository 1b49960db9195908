"""Move the learner's settings of recorded bank configs into ``pretrain["agent"]``.

``PretrainConfig`` holds its learner's config as ``agent`` (a ``DDPGConfig`` or
``QLearningConfig``) instead of re-declaring ``total_steps``, ``seed``, ``patience``, ...
as its own fields, so a manifest's (and a trial record's) ``"pretrain"`` now nests them
under ``"agent"``.  This script rewrites the files written before, once, in place:

* DDPG banks: the recorded ``total_steps``, ``seed``, ``updates_per_step``,
  ``patience``, ``settle_after``, ``budget``, ``pool_cap``, ``success_margin`` and
  ``threads`` (whichever the file has) go to ``agent``;
* Q-learning banks: ``total_steps``, ``seed`` and the ``qlearning`` options go to
  ``agent`` with ``stop_on_success: false`` (what a bank always trained with); the
  DDPG-only keys, which a Q-learning bank never used, are dropped;
* ``qlearning`` goes in both cases.

Only what the file recorded moves (no default is invented).  A file whose JSON does not
re-serialise to its own bytes is left alone and reported, so nothing else in it changes.
Idempotent: a ``"pretrain"`` that already has ``"agent"`` is skipped.

Usage::

    python benchmarks/migrate_manifests.py docs/results models/pretrained [more folders]
"""

import argparse
import json
import os
import sys

DDPG_KEYS = ("total_steps", "seed", "updates_per_step", "patience", "settle_after", "budget",
             "pool_cap", "success_margin", "threads")
QLEARNING_KEYS = ("total_steps", "seed")


def migrate_pretrain(pre):
    """The ``pretrain`` dict with its learner keys under ``agent`` (a new dict)."""
    if not isinstance(pre, dict) or "agent" in pre:
        return pre
    out = {k: v for k, v in pre.items() if k not in DDPG_KEYS and k != "qlearning"}
    if pre.get("algo") == "qlearning":
        agent = {k: pre[k] for k in QLEARNING_KEYS if k in pre}
        agent.update(pre.get("qlearning") or {})
        agent["stop_on_success"] = False
    else:
        agent = {k: pre[k] for k in DDPG_KEYS if k in pre}
    items = list(out.items())
    at = list(out).index("algo") + 1 if "algo" in out else len(items)
    return dict(items[:at] + [("agent", agent)] + items[at:])


def _walk(obj):
    if isinstance(obj, dict):
        return {k: migrate_pretrain(_walk(v)) if k == "pretrain" else _walk(v)
                for k, v in obj.items()}
    if isinstance(obj, list):
        return [_walk(v) for v in obj]
    return obj


def _indent(text):
    lines = text.splitlines()
    if len(lines) < 2:
        return None
    return len(lines[1]) - len(lines[1].lstrip(" "))


def migrate_file(path):
    """Rewrite ``path`` if it holds an old ``pretrain``; ``"migrated"``, ``"current"`` or
    ``"skipped: ..."``."""
    text = open(path, encoding="utf-8").read()
    if '"pretrain"' not in text:
        return "current"
    obj = json.loads(text)
    indent, end = _indent(text), "\n" if text.endswith("\n") else ""
    if json.dumps(obj, indent=indent) + end != text:
        return "skipped: its JSON does not re-serialise to the same bytes"
    new = _walk(obj)
    if new == obj:
        return "current"
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(json.dumps(new, indent=indent) + end)
    os.replace(tmp, path)
    return "migrated"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("roots", nargs="+", help="folders searched for *.json")
    args = ap.parse_args(argv)
    counts = {}
    for root in args.roots:
        for base, _, files in os.walk(root):
            for name in sorted(files):
                if name.endswith(".json"):
                    path = os.path.join(base, name)
                    what = migrate_file(path)
                    counts[what.split(":")[0]] = counts.get(what.split(":")[0], 0) + 1
                    if what.startswith("skipped"):
                        print(f"{path}: {what}", file=sys.stderr)
    print(json.dumps(counts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
