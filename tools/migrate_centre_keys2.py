"""One-off: rename the last British-spelled result keys (issue 31, item 5).

``best_centre_oracle`` / ``nearest_centre_oracle`` (hard-box selection) and
``centre_success`` (cart-pole) become ``best_center_oracle`` /
``nearest_center_oracle`` / ``center_success``, as every other key of the project
spells it.  Run once from the repository root; deleted in the next commit.
"""
import json
import pathlib

RENAME = {"best_centre_oracle": "best_center_oracle",
          "nearest_centre_oracle": "nearest_center_oracle",
          "centre_success": "center_success"}
FILES = ["docs/results/hard-box/selection.json", "docs/results/cartpole/cartpole.json",
         "docs/results/cartpole/refined/cartpole.json"]


def rename(obj):
    if isinstance(obj, dict):
        return {RENAME.get(k, k): rename(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [rename(v) for v in obj]
    return obj


for f in FILES:
    p = pathlib.Path(f)
    text = p.read_text()
    indent = 1 if '\n "' in text[:200] else 2
    p.write_text(json.dumps(rename(json.loads(text)), indent=indent) + "\n")
    print("migrated", f)
