"""The fusion goal's test family (trial_summary.goal_test) against SciPy and a hand Holm."""
import numpy as np
import pytest
from scipy import stats as sps

from ferl_ctrl.exceptions import FerlDimension
from ferl_ctrl.experiments import trial_summary

RNG = np.random.default_rng(28)


def _rates(n=8, dr=True):
    r = {"ferl": RNG.uniform(0.0, 0.08, n), "ferl_validated": RNG.uniform(0.0, 0.02, n),
         "best_single": RNG.uniform(0.06, 0.16, n)}
    if dr:
        r["dr"] = RNG.uniform(0.10, 0.20, n)
    return r


def _holm(p):
    """Holm by its definition, independent of ferl_ctrl.stats.holm."""
    p = np.asarray(p, float)
    order = np.argsort(p)
    adj, run = np.empty_like(p), 0.0
    for rank, i in enumerate(order):
        run = max(run, min(1.0, (p.size - rank) * p[i]))
        adj[i] = run
    return adj


def test_pvalues_are_scipy_exact_wilcoxon_with_holm_over_the_family():
    r = _rates()
    g = trial_summary.goal_test(r, n_boot=200)
    assert g["complete"] and g["family"] == [list(p) for p in trial_summary.GOAL_FAMILY]
    raw = [sps.wilcoxon(r[a], r[b], method="exact").pvalue for a, b in trial_summary.GOAL_FAMILY]
    got = [g["comparisons"][f"{a}-{b}"] for a, b in trial_summary.GOAL_FAMILY]
    assert [c["pvalue"] for c in got] == pytest.approx(raw, rel=1e-12)
    assert [c["pvalue_holm"] for c in got] == pytest.approx(_holm(raw), rel=1e-12)
    for (a, b), c in zip(trial_summary.GOAL_FAMILY, got):
        assert c["median_difference"] == pytest.approx(np.median(r[a] - r[b]))


def test_a_missing_baseline_counts_as_p_one_and_the_goal_is_not_met():
    r = _rates(dr=False)
    g = trial_summary.goal_test(r, n_boot=200)
    assert not g["complete"] and g["family"] == [["ferl", "best_single"],
                                                 ["ferl_validated", "best_single"]]
    raw = [sps.wilcoxon(r["ferl"], r["best_single"], method="exact").pvalue, 1.0,
           sps.wilcoxon(r["ferl_validated"], r["best_single"], method="exact").pvalue, 1.0]
    adj = _holm(raw)
    assert g["comparisons"]["ferl-best_single"]["pvalue_holm"] == pytest.approx(adj[0])
    assert g["comparisons"]["ferl_validated-best_single"]["pvalue_holm"] == \
        pytest.approx(adj[2])
    assert g["met"] == {"ferl": False, "ferl_validated": False}


@pytest.mark.parametrize("saving, n, met", [(0.12, 8, True), (0.08, 8, False),
                                             (0.12, 7, False)])
def test_met_needs_the_margin_and_holm_significance(saving, n, met):
    """All trials better by `saving`: exact p = 2 / 2**n, Holm x 4 for the smallest."""
    base = RNG.uniform(0.12, 0.2, n)
    r = {"ferl": base - saving, "ferl_validated": base - saving,
         "best_single": base + RNG.uniform(0, 1e-3, n), "dr": base + RNG.uniform(0, 1e-3, n)}
    g = trial_summary.goal_test(r, n_boot=200)
    assert g["met"] == {"ferl": met, "ferl_validated": met}
    assert min(c["pvalue_holm"] for c in g["comparisons"].values()) == \
        pytest.approx(min(1.0, 4 * 2 / 2 ** n))


def test_no_shared_trial_gives_none_and_bad_rates_a_typed_error():
    assert trial_summary.goal_test({"ferl": [0.1, 0.2], "nearest": [0.2, 0.3]}) is None
    assert trial_summary.goal_test({"ferl": [np.nan, 0.1], "best_single": [0.2, np.nan]}) is None
    with pytest.raises(FerlDimension, match="one value per trial"):
        trial_summary.goal_test({"ferl": [0.1, 0.2], "best_single": [0.3]})


def test_markdown_shows_the_goal_table_with_the_json_numbers():
    def record(f):
        methods = {m: {"failure": v, "failure_vs_tol": {"0.1": v}} for m, v in f.items()}
        return {"evaluation": {"tol": 0.1, "tolerances": [0.1]},
                "cost": {"env_steps": 1, "wall_time_s": 1.0},
                "best_single": {s: {"policy": "single-0"} for s in trial_summary.SETS},
                "sets": {s: {"n": 100, "methods": methods} for s in trial_summary.SETS}}
    r = _rates()
    recs = {"ferl": {k: record({"ferl": float(r["ferl"][k]),
                                "ferl_validated": float(r["ferl_validated"][k]),
                                "single-0": float(r["best_single"][k])})
                     for k in range(8)},
            "dr": {k: record({"dr": float(r["dr"][k])}) for k in range(8)}}
    summary = trial_summary.summarize(recs, n_clusters=3, n_boot=200)
    md = trial_summary.markdown(summary)
    assert "### Fusion goal" in md
    for s in trial_summary.SETS:
        g = summary["sets"][s]["goal"]
        assert g["complete"]
        for (a, b) in trial_summary.GOAL_FAMILY:
            c = g["comparisons"][f"{a}-{b}"]
            lab = trial_summary._LABELS
            row = next(line for line in md.splitlines() if line.startswith(
                f"| {trial_summary._SET_LABELS[s]} | {lab[a]} | {lab[b]} |"))
            assert f"{c['pvalue_holm']:.4g}" in row and f"| {c['n']} |" in row
        verdict = ", ".join(f"{trial_summary._LABELS[a]} {'met' if ok else 'not met'}"
                            for a, ok in g["met"].items())
        assert f"Goal on the {trial_summary._SET_LABELS[s]} set: {verdict}." in md
