"""One-off migration (issue 31, item 5): drop ``stop_on_success`` from shipped DDPG configs.

``DDPGConfig.stop_on_success`` (the old "freeze at the first greedy success" rule) is
removed; every shipped bank was trained with it off (``false``), the only behaviour left.
The shipped banks record their ``DDPGConfig`` in ``manifest.json`` (``"config"``) and in
each policy's metadata (``bank/bank.json``), and ``experiments.cartpole`` builds a
``DDPGConfig(**manifest["config"])`` from a shipped bank, so the key is removed there,
once.  Q-learning configs (``QLearningConfig.stop_on_success`` is a live option) are left
alone: only dicts that are DDPG configs (they hold ``actor_lr``) are edited.  The result
records in ``docs/results`` keep the config they were run with.  The edit is textual
(one line per config; the layout is kept elsewhere) and is checked by parsing.  Run from
the repository root: ``python tools/migrate_ddpg_config.py``.
"""

import glob
import json
import re
import sys


def _drop(obj):
    if isinstance(obj, dict):
        out = {k: _drop(v) for k, v in obj.items()}
        if "actor_lr" in out and "stop_on_success" in out:
            if out.pop("stop_on_success") is not False:
                sys.exit("a shipped DDPG config has stop_on_success true; not migrating")
        return out
    if isinstance(obj, list):
        return [_drop(v) for v in obj]
    return obj


def migrate(path):
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    new, n = re.subn(r'\n[ \t]*"stop_on_success": false,(?=\n)', "", text)
    if n == 0:
        return 0
    if json.loads(new) != _drop(json.loads(text)):
        sys.exit(f"{path}: the textual edit is not the removal of the DDPG key; nothing "
                 "written")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(new)
    return n


def main():
    files = sorted(glob.glob("models/pretrained/*/manifest.json")
                   + glob.glob("models/pretrained/*/bank/bank.json"))
    changed = 0
    for path in files:
        n = migrate(path)
        if n:
            changed += 1
            print(f"{path}: {n} config(s)")
    print(f"{changed} of {len(files)} files migrated")


if __name__ == "__main__":
    main()
