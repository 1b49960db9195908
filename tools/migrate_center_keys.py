"""One-off migration (issue 31, item 5): British "centre" keys -> "center" in committed JSON.

The code no longer accepts "centre" as an alias of "center"; this rewrites, once, the
committed files that still use the old spelling for a key the code reads or a config
field / option it names:

* ``"centre"`` (a policy's or a manifest's centre) -> ``"center"``;
* ``"per_centre"`` / ``"centre_success"`` (a training manifest's per-centre rows, as
  :meth:`ferl_ctrl.TrainingReport.per_center` writes them) -> ``"per_center"`` /
  ``"center_success"``;
* ``"seeds_per_centre"`` (the config field) -> ``"seeds_per_center"``;
* the value ``"train_on": "centre"`` -> ``"train_on": "center"``.

Keys the current code itself writes with the British spelling (``centre_success`` of
the cart-pole results, ``best_centre_oracle`` of the hard-box selection) are not
aliases and are left alone, as is English prose.  The edit is textual (the files keep
their layout byte for byte elsewhere) and is checked by parsing each file before and
after.  Run from the repository root: ``python tools/migrate_center_keys.py``.
"""

import glob
import json
import re
import sys

KEYS = {"centre": "center", "per_centre": "per_center", "centre_success": "center_success",
        "seeds_per_centre": "seeds_per_center"}
ROW_KEYS = ("per_centre", "centre_success")
"""Renamed only in training manifests (and trial records that embed them)."""
LEAVE = {"docs/results/cartpole/cartpole.json", "docs/results/cartpole/refined/cartpole.json"}
"""Files whose ``centre_success`` is the current writer's own key (experiments.cartpole)."""


def _rename(obj, keys):
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            v = _rename(v, keys)
            if k == "train_on" and v == "centre":
                v = "center"
            out[keys.get(k, k)] = v
        return out
    if isinstance(obj, list):
        return [_rename(v, keys) for v in obj]
    return obj


def migrate(path):
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    keys = {k: v for k, v in KEYS.items() if not (path in LEAVE and k in ROW_KEYS)}
    new = text
    for old, good in keys.items():
        new = re.sub(rf'"{old}"(\s*):', rf'"{good}"\1:', new)
    new = re.sub(r'"train_on"(\s*):(\s*)"centre"', r'"train_on"\1:\2"center"', new)
    if new == text:
        return None
    if json.loads(new) != _rename(json.loads(text), keys):
        sys.exit(f"{path}: the textual edit is not the key rename; nothing written")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(new)
    found = {k for k in keys if re.search(rf'"{k}"\s*:', text)}
    if re.search(r'"train_on"\s*:\s*"centre"', text):
        found.add('train_on value')
    return sorted(found)


def main():
    files = sorted(glob.glob("docs/results/**/*.json", recursive=True)
                   + glob.glob("models/pretrained/**/*.json", recursive=True))
    changed = 0
    for path in files:
        renamed = migrate(path)
        if renamed:
            changed += 1
            print(f"{path}: {', '.join(renamed)}")
    print(f"{changed} of {len(files)} files migrated")


if __name__ == "__main__":
    main()
