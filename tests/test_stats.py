"""ferl_ctrl.stats against scipy and closed forms."""

import itertools

import numpy as np
import pytest
from scipy import stats as sst

import ferl_ctrl as fc
from ferl_ctrl import metrics, stats


def _brute_force(d, alternative="two-sided"):
    """Exact conditional p over all 2^n sign flips of the mid-ranks (zeros dropped)."""
    nz = np.asarray(d, float)
    nz = nz[nz != 0]
    r = sst.rankdata(np.abs(nz))
    w = r[nz > 0].sum()
    flips = np.array(list(itertools.product([0, 1], repeat=nz.size)))
    null = flips @ r
    ge, le = np.mean(null >= w - 1e-9), np.mean(null <= w + 1e-9)
    return {"greater": ge, "less": le, "two-sided": min(1.0, 2 * min(ge, le))}[alternative]


def test_wilcoxon_closed_forms_n5_all_positive():
    a, b = [0.3, 0.5, 0.2, 0.9, 0.4], [0.0] * 5
    assert stats.wilcoxon_signed_rank(a, b)["pvalue"] == pytest.approx(1 / 16, abs=1e-15)
    assert stats.wilcoxon_signed_rank(a, b, alternative="greater")["pvalue"] == \
        pytest.approx(1 / 32, abs=1e-15)
    assert stats.wilcoxon_signed_rank(a, b, alternative="less")["pvalue"] == pytest.approx(1.0)
    r = stats.wilcoxon_signed_rank(b, a)                  # symmetric in the order
    assert r["pvalue"] == pytest.approx(1 / 16) and r["statistic"] == 0.0
    assert stats.wilcoxon_signed_rank(a, b)["statistic"] == 15.0
    # one pair: the two signs are equally likely
    assert stats.wilcoxon_signed_rank([0.2], [0.1])["pvalue"] == 1.0


@pytest.mark.parametrize("n", [3, 6, 9, 12])
@pytest.mark.parametrize("alternative", ["two-sided", "greater", "less"])
def test_wilcoxon_without_ties_is_scipy_exact(n, alternative):
    rng = np.random.default_rng(n)
    a, b = rng.normal(size=n) + 0.4, rng.normal(size=n)
    r = stats.wilcoxon_signed_rank(a, b, alternative=alternative)
    ref = sst.wilcoxon(a, b, method="exact", alternative=alternative)
    assert r["method"] == "exact" and not r["ties"] and r["n_zero"] == 0
    assert r["pvalue"] == pytest.approx(float(ref.pvalue), rel=1e-12)
    assert r["pvalue"] == pytest.approx(_brute_force(a - b, alternative), rel=1e-12)


@pytest.mark.parametrize("alternative", ["two-sided", "greater", "less"])
def test_wilcoxon_ties_and_zeros_are_exact_sign_flips(alternative):
    # failure rates of 1600 plants tie often: 1/1600 steps
    a = np.array([5, 7, 7, 3, 9, 4, 6, 8]) / 1600
    b = np.array([4, 5, 5, 3, 6, 6, 6, 4]) / 1600
    d = a - b
    r = stats.wilcoxon_signed_rank(a, b, alternative=alternative)
    assert r["method"] == "exact-permutation" and r["ties"] and r["n_zero"] == 2
    assert r["n"] == 8
    assert r["pvalue"] == pytest.approx(_brute_force(d, alternative), rel=1e-12)
    ref = sst.wilcoxon(d[d != 0], alternative=alternative,
                       method=sst.PermutationMethod(n_resamples=np.inf))
    assert r["pvalue"] == pytest.approx(float(ref.pvalue), rel=1e-9)


def test_wilcoxon_all_zero_nan_pairs_and_bad_input():
    r = stats.wilcoxon_signed_rank([0.1, 0.2], [0.1, 0.2])
    assert (r["pvalue"], r["method"], r["n_zero"]) == (1.0, "all-zero", 2)
    r = stats.wilcoxon_signed_rank([0.3, np.nan, 0.5, 0.2], [0.0, 0.1, np.nan, 0.1])
    assert r["n"] == 2 and r["pvalue"] == 0.5          # two positive differences: 2 / 4
    with pytest.raises(fc.FerlValueError, match="at least one pair"):
        stats.wilcoxon_signed_rank([np.nan], [0.1])
    with pytest.raises(fc.FerlDimension, match="one value per trial"):
        stats.wilcoxon_signed_rank([0.1, 0.2], [0.1])
    with pytest.raises(fc.FerlValueError, match="alternative"):
        stats.wilcoxon_signed_rank([0.1], [0.0], alternative="bigger")
    with pytest.raises(fc.FerlValueError, match="infinite"):
        stats.wilcoxon_signed_rank([np.inf], [0.0])


def test_holm_closed_form():
    p = [0.01, 0.04, 0.03, 0.005]
    # sorted 0.005, 0.01, 0.03, 0.04 -> x4, x3, x2, x1 = 0.02, 0.03, 0.06, 0.04 -> running max
    np.testing.assert_allclose(stats.holm(p), [0.03, 0.06, 0.06, 0.02])
    np.testing.assert_allclose(stats.holm([0.5, 0.6]), [1.0, 1.0])
    np.testing.assert_allclose(stats.holm([0.2]), [0.2])
    assert stats.holm([]).size == 0
    with pytest.raises(fc.FerlValueError, match=r"\[0, 1\]"):
        stats.holm([0.1, 1.5])


def test_bootstrap_median_closed_forms():
    r = stats.bootstrap_median([0.0, 1.0], n_boot=20_000)
    # resampled medians: 0 (1/4), 0.5 (1/2), 1 (1/4) -> 2.5 % and 97.5 % percentiles 0 and 1
    assert (r["median"], r["low"], r["high"], r["n"]) == (0.5, 0.0, 1.0, 2)
    r = stats.bootstrap_median([0.3], n_boot=10)
    assert (r["low"], r["high"]) == (0.3, 0.3)
    # the documented resampling, reproduced
    x = np.array([0.05, 0.01, 0.03, 0.08, 0.02, 0.04])
    idx = np.random.default_rng(stats.BOOTSTRAP_SEED).integers(0, 6, size=(stats.N_BOOTSTRAP, 6))
    lo, hi = np.percentile(np.median(x[idx], axis=1), [2.5, 97.5])
    r = stats.bootstrap_median(x)
    assert (r["low"], r["high"], r["n_boot"]) == (lo, hi, stats.N_BOOTSTRAP)
    assert r == stats.bootstrap_median(x)                        # seeded
    assert r["low"] <= np.median(x) <= r["high"]
    assert stats.bootstrap_median([0.1, np.nan, 0.3])["n"] == 2   # missing trial dropped
    with pytest.raises(fc.FerlValueError, match="at least one"):
        stats.bootstrap_median([np.nan])
    with pytest.raises(fc.FerlValueError, match="level"):
        stats.bootstrap_median([0.1], level=95)


def test_bootstrap_median_difference_is_paired():
    a = np.array([0.10, 0.20, 0.30, 0.40])
    r = stats.bootstrap_median_difference(a + 0.05, a, n_boot=500)
    assert r["median"] == pytest.approx(0.05) and r["low"] == pytest.approx(0.05)
    assert r["high"] == pytest.approx(0.05)            # unpaired, the spread would show


def test_compare_against_the_functions_and_refuses_the_oracle():
    rates = {"ferl": [0.01, 0.02, 0.015, 0.03, 0.02],
             "nearest": [0.10, 0.12, 0.09, 0.15, 0.11],
             "dr": [0.05, np.nan, 0.01, 0.06, 0.07],
             "oracle": [0.0] * 5}
    out = stats.compare(rates, n_boot=300)
    assert list(out) == ["nearest", "dr"]              # oracle skipped by default
    p = [stats.wilcoxon_signed_rank(rates["ferl"], rates[m])["pvalue"] for m in out]
    np.testing.assert_allclose([out[m]["pvalue_holm"] for m in out], stats.holm(p))
    assert out["nearest"]["pvalue"] == pytest.approx(1 / 16)
    assert out["dr"]["n"] == 4                         # the NaN trial is not a pair
    d = stats.bootstrap_median_difference(rates["ferl"], rates["dr"], n_boot=300)
    assert (out["dr"]["median_difference"], out["dr"]["low"], out["dr"]["high"]) == \
        (d["median"], d["low"], d["high"])
    assert out["nearest"]["median_difference"] < 0     # FERL fails less
    with pytest.raises(fc.FerlValueError, match="deterministic"):
        stats.compare(rates, against=["nearest", "oracle"])
    with pytest.raises(fc.FerlValueError, match="deterministic"):
        stats.compare(rates, reference="oracle")
    with pytest.raises(fc.FerlValueError, match="not among"):
        stats.compare(rates, against=["magic"])
    with pytest.raises(fc.FerlValueError, match="reference"):
        stats.compare(rates, against=["ferl"])
    with pytest.raises(fc.FerlValueError, match="share no trial"):
        stats.compare({"ferl": [0.1, np.nan], "dr": [np.nan, 0.2]})
    with pytest.raises(fc.FerlArgument, match="dict"):
        stats.compare([0.1, 0.2])


def test_statistics_still_importable_from_metrics_and_the_package():
    assert metrics.mann_whitney is stats.mann_whitney is fc.mann_whitney
    assert metrics.summary_statistics is stats.summary_statistics is fc.summary_statistics


def test_wilson_interval_matches_its_closed_form():
    z = sst.norm.ppf(0.975)
    n = 40
    assert stats.wilson_interval(0, n) == (0.0, pytest.approx(z * z / (n + z * z)))
    assert stats.wilson_interval(n, n) == (pytest.approx(n / (n + z * z)), 1.0)
    lo, hi = stats.wilson_interval(13, n)
    lo2, hi2 = stats.wilson_interval(n - 13, n)
    assert lo == pytest.approx(1 - hi2) and hi == pytest.approx(1 - lo2)
    # the interval is where the score statistic |p_hat - p| / sqrt(p (1-p) / n) equals z
    for p in (lo, hi):
        assert abs(13 / n - p) / np.sqrt(p * (1 - p) / n) == pytest.approx(z)


def test_mcnemar_exact_and_paired_bootstrap():
    a = np.array([1, 1, 1, 0, 1, 0], bool)
    b = np.array([0, 0, 0, 0, 1, 0], bool)
    m = stats.mcnemar_exact(a, b)
    assert (m["a_only"], m["b_only"]) == (3, 0) and m["p"] == pytest.approx(0.25)
    assert stats.mcnemar_exact(a, a)["p"] == 1.0
    d = stats.paired_bootstrap_difference(a, a)
    assert d == {"diff": 0.0, "lo": 0.0, "hi": 0.0}
    d = stats.paired_bootstrap_difference(a, b, n_boot=2000, seed=0)
    assert d["diff"] == pytest.approx(0.5) and d["lo"] <= 0.5 <= d["hi"]
