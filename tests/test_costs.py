"""The cross-method cost table: read from the trial summaries and bank manifests."""

import json
import os

import numpy as np
import pytest

from ferl_ctrl.exceptions import FerlValueError
from ferl_ctrl.experiments import costs as C

ROOT = os.path.join(os.path.dirname(__file__), "..", "docs", "results")


def _write(path, obj):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        json.dump(obj, fh)


def _summary(seeds, steps, wall, heldout=(0.01, 0.005, 0.02)):
    return {"n_clusters": 10, "trials": {"ferl": list(seeds), "dr": []},
            "cost": {"ferl": {"trials": len(seeds), "env_steps": {"values": list(steps)},
                              "wall_time_s": {"values": list(wall)}}},
            "sets": {"heldout": {"methods": {"ferl": dict(zip(("median", "low", "high"),
                                                              heldout))}}}}


def test_manifests_give_the_cost_and_a_refined_bank_counts_both_stages(tmp_path):
    root = str(tmp_path)
    _write(os.path.join(root, "refine-c10-v64", "summary.json"),
           _summary([3], [1], [100.0]))                  # the trial record: first stage only
    _write(os.path.join(root, "refine-c10-v64", "manifests", "pendulum-c10-s3.json"),
           {"env_steps_total": 700_000, "wall_time_s": 600.0, "refine_wall_time_s": 300.0,
            "pretrain": {"agent": {"total_steps": 60_000}}})
    _write(os.path.join(root, "trials-c10-v64", "summary.json"),     # no manifests: summary
           _summary([0, 1, 2], [300_000, 500_000, 400_000], [60.0, 180.0, 120.0]))
    rows = {r["key"]: r for r in C.collect_costs(root)["rows"]}
    ref = rows["refine-v64"]
    assert ref["trials"] == 1
    assert ref["env_steps"]["median"] == 700_000
    assert ref["wall_time_s"]["median"] == 900.0
    v64 = rows["ferl10-v64"]
    assert v64["env_steps"] == {"values": [3e5, 5e5, 4e5], "median": 4e5, "min": 3e5,
                                "max": 5e5}
    assert v64["failure"]["heldout"] == {"median": 0.01, "low": 0.005, "high": 0.02}
    assert v64["failure"]["grid"] is None
    assert rows["ferl10-m1"]["trials"] == 0 and rows["ferl10-m1"]["env_steps"] is None
    assert rows["dr-fair"]["budget"] == 600_000 and rows["dr-fair"]["trials"] == 0
    text = C.markdown({"rows": list(rows.values())})
    assert "| 3 | 400 000 (300 000-500 000) | 2 (1-3) | shared | 1.00 [0.50, 2.00] | - |" \
        in text
    assert "| 1 | 700 000 | 15 | shared |" in text
    assert "budget 600 000" in text


def test_bad_folders_and_files_are_typed_errors(tmp_path):
    with pytest.raises(FerlValueError, match="not a folder"):
        C.collect_costs(str(tmp_path / "missing"))
    bad = tmp_path / "trials-c10-v64"
    bad.mkdir()
    (bad / "summary.json").write_text("{not json")
    with pytest.raises(FerlValueError, match="not valid JSON"):
        C.collect_costs(str(tmp_path))


def test_committed_cost_table_is_what_the_command_collects_now():
    """docs/results/costs.json and costs.md are regenerated whenever a set changes."""
    with open(os.path.join(ROOT, "costs.json")) as fh:
        committed = json.load(fh)
    assert committed == json.loads(json.dumps(C.collect_costs(ROOT)))
    with open(os.path.join(ROOT, "costs.md")) as fh:
        assert fh.read() == C.markdown(committed)
    rows = {r["key"]: r for r in committed["rows"]}
    with open(os.path.join(ROOT, "trials-c10-v64", "summary.json")) as fh:
        v64 = json.load(fh)
    assert rows["ferl10-v64"]["trials"] == len(v64["trials"]["ferl"])
    assert rows["ferl10-v64"]["env_steps"]["median"] == v64["cost"]["ferl"]["env_steps"][
        "median"]
    assert np.isclose(rows["ferl10-v64"]["failure"]["heldout"]["median"],
                      v64["sets"]["heldout"]["methods"]["ferl"]["median"])


def test_validated_row_is_training_plus_map_of_the_three_banks():
    import json
    import os

    from ferl_ctrl.experiments.costs import VALIDATED, collect_costs
    from ferl_ctrl.stats import bootstrap_median

    root = os.path.join(os.path.dirname(__file__), "..", "docs", "results")
    row = next(r for r in collect_costs(root)["rows"] if r["key"] == VALIDATED[0])
    recs = []
    for f in VALIDATED[3]:
        with open(os.path.join(root, VALIDATED[2], f)) as fh:
            recs.append(json.load(fh))
    assert row["trials"] == 3 == len(recs)
    assert sorted(r["trained"]["seed"] for r in recs) == [1, 4, 8]
    want = [r["cost"]["bank_training"]["env_steps"] + r["cost"]["map_env_steps"] for r in recs]
    assert row["env_steps"]["values"] == want
    held = [r["sets"]["heldout"]["methods"]["validated"]["failure"] for r in recs]
    assert row["failure"]["heldout"]["median"] == bootstrap_median(held)["median"]
