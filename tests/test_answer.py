"""The short answer of the docs page "Which controller to use" (issue 28, item 5)."""

import json
from pathlib import Path

import pytest

from ferl_ctrl.experiments import answer

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _row(method, med, lo, hi, steps, n=5):
    return {"method": method, "env_steps": steps,
            "heldout": {"median": med, "low": lo, "high": hi, "n": n}}


def test_the_rule_recommends_the_cheapest_of_the_tied_and_never_the_oracle():
    rows = answer.verdicts([_row("ferl", 0.02, 0.01, 0.03, 400_000),
                            _row("nearest", 0.022, 0.015, 0.05, 400_000),
                            _row("dr", 0.021, 0.0, 0.2, 300_000),
                            _row("best_single", 0.2, 0.15, 0.25, 400_000),
                            _row("oracle", 0.0, 0.0, 0.0, 0)])
    v = {r["method"]: r["verdict"] for r in rows}
    assert v["dr"].startswith("recommended")           # tied with the best, cheapest
    assert v["ferl"].startswith("tied") and "1.3x" in v["ferl"]
    assert v["best_single"] == "fails 18.0 pp more than the best (held-out medians)"
    assert v["oracle"].startswith("reference")
    assert sum(x.startswith("recommended") for x in v.values()) == 1


def test_single_trials_tie_within_half_a_point():
    rows = answer.verdicts([_row("ferl", 0.010, None, None, 10, n=1),
                            _row("nearest", 0.014, None, None, 5, n=1),
                            _row("dr", 0.03, None, None, 5, n=1)])
    v = {r["method"]: r["verdict"] for r in rows}
    assert v["nearest"].startswith("recommended") and v["ferl"].startswith("tied")
    assert v["dr"].startswith("fails 2.0 pp")


def test_one_lucky_trial_does_not_displace_a_controller_measured_over_many():
    rows = answer.verdicts([_row("ferl_validated", 0.0015, 0.0005, 0.02, 400_000),
                            _row("ferl", 0.023, 0.002, 0.08, 400_000),
                            _row("ferl_k30", 0.001, None, None, 1_300_000, n=1),
                            _row("ferl_k30b", 0.0315, None, None, 1_300_000, n=1)])
    v = {r["method"]: r["verdict"] for r in rows}
    assert v["ferl_validated"].startswith("recommended")
    assert v["ferl"].startswith("tied")                 # its interval holds the best's median
    assert v["ferl_k30"].startswith("tied") and "3.2x" in v["ferl_k30"]   # within 0.5 pp
    assert v["ferl_k30b"] == "fails 3.0 pp more than the best (held-out medians)"


def test_committed_answer_matches_the_committed_summaries(tmp_path):
    """which-controller.txt/.json are what the command writes from today's JSON."""
    answer.write_answer(str(RESULTS), out_dir=str(tmp_path))
    for name in ("which-controller.txt", "which-controller-short.txt",
                 "which-controller.json"):
        assert (tmp_path / name).read_text() == (RESULTS / name).read_text(), \
            f"docs/results/{name} is stale: run ferl reproduce which-controller " \
            f"--out docs/results"
    boxes = json.loads((RESULTS / "which-controller.json").read_text())
    assert [b["key"] for b in boxes] == ["paper", "hard"]
    paper = {(r["method"], r["K"]): r for r in boxes[0]["rows"]}
    summ = json.loads((RESULTS / "trials-c10-v64" / "summary.json").read_text())
    assert paper[("ferl", 10)]["heldout"]["median"] == \
        summ["sets"]["heldout"]["methods"]["ferl"]["median"]


def test_which_controller_quotes_the_map_and_training_times():
    """The page's evaluation-vs-training times are the committed hard trials' range."""
    import re

    root = Path(__file__).resolve().parents[1]
    recs = [json.loads(f.read_text())
            for f in (root / "docs/results/hard-c10/trials").glob("c10-s*.json")]
    ev = [r["eval_wall_time_s"] for r in recs]
    tr = [r["cost"]["wall_time_s"] / 60 for r in recs]
    text = " ".join((root / "docs/guide/which_controller.rst").read_text().split())
    m = re.search(r"took (\d+) to (\d+) s against (\d+) to (\d+) min of training", text)
    assert m, "the sentence is gone"
    assert [int(g) for g in m.groups()] == [round(min(ev)), round(max(ev)), round(min(tr)),
                                            round(max(tr))]


def test_the_goal_paragraph_quotes_the_summary_goal():
    """Each box's 'Does fusion pay here?' numbers are its K = 10 summary's held-out goal."""
    import re

    boxes = json.loads((RESULTS / "which-controller.json").read_text())
    text = (RESULTS / "which-controller.txt").read_text()
    paragraphs = [p for p in text.split("\n\n") if p.startswith("Does fusion pay here?")]
    with_goal = [b for b in boxes if b.get("goal")]
    assert len(paragraphs) == len(with_goal) >= 1
    for box, para in zip(with_goal, paragraphs):
        goal = json.loads((RESULTS / box["goal"]["source"] / "summary.json").read_text())[
            "sets"]["heldout"]["goal"]
        found = re.findall(r"([+-]\d+\.\d\d) pp \((\d+) pairs, Holm p = ([\d.e-]+)\)", para)
        assert len(found) == len(goal["comparisons"])
        for (diff, n, holm), c in zip(found, goal["comparisons"].values()):
            assert float(diff) == pytest.approx(100 * c["median_difference"], abs=0.005)
            assert int(n) == c["n"]
            assert float(holm) == pytest.approx(c["pvalue_holm"], rel=2e-3)
        assert ("Goal not met" in para) == (not any(goal["met"].values()))
