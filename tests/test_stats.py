"""ferl_ctrl.stats against scipy and closed forms."""

import itertools

import numpy as np
import pytest
from scipy import stats as sst

import ferl_ctrl as fc
from ferl_ctrl import metrics, stats


def _brute_force(d, alternative="two-sided"):
    """Exact conditional p over all 2^n sign flips of the mid-ranks (zeros dropped).

    ``d`` must be exact (e.g. integer plant counts): ties are taken as given.
    """
    nz = np.asarray(d, float)
    nz = nz[nz != 0]
    r = sst.rankdata(np.abs(nz))
    w = r[nz > 0].sum()
    flips = np.array(list(itertools.product([0, 1], repeat=nz.size)))
    null = flips @ r
    ge, le = np.mean(null >= w - 1e-9), np.mean(null <= w + 1e-9)
    return {"greater": ge, "less": le, "two-sided": min(1.0, 2 * min(ge, le))}[alternative]


def _convolution(d, alternative="two-sided"):
    """The same exact p by convolution of the doubled mid-ranks (feasible for n ~ 30)."""
    nz = np.asarray(d, float)
    nz = nz[nz != 0]
    r = sst.rankdata(np.abs(nz))
    twice = np.rint(2 * r).astype(int)
    dist = np.zeros(int(twice.sum()) + 1)
    dist[0] = 1.0
    for t in twice:
        dist = 0.5 * dist + 0.5 * np.concatenate([np.zeros(t), dist[:dist.size - t]])
    k = int(round(2 * r[nz > 0].sum()))
    ge, le = dist[k:].sum(), dist[:k + 1].sum()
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
    ka = np.array([5, 7, 7, 3, 9, 4, 6, 8])
    kb = np.array([4, 5, 5, 3, 6, 6, 6, 4])
    dk = ka - kb                                          # exact: plant counts
    r = stats.wilcoxon_signed_rank(ka / 1600, kb / 1600, alternative=alternative)
    assert r["method"] == "exact-permutation" and r["ties"] and r["n_zero"] == 2
    assert r["n"] == 8
    assert r["statistic"] == sst.rankdata(np.abs(dk[dk != 0]))[dk[dk != 0] > 0].sum()
    assert r["pvalue"] == pytest.approx(_brute_force(dk, alternative), rel=1e-12)
    ref = sst.wilcoxon(dk[dk != 0], alternative=alternative,
                       method=sst.PermutationMethod(n_resamples=np.inf))
    assert r["pvalue"] == pytest.approx(float(ref.pvalue), rel=1e-12)
    # the same differences given directly, and given as counts: the same test
    assert stats.wilcoxon_signed_rank(ka / 1600 - kb / 1600, alternative=alternative) == r
    assert stats.wilcoxon_signed_rank(ka, kb, alternative=alternative) == r


def test_wilcoxon_float_rates_tie_as_their_plant_counts():
    # differences of 2 plants (of 1600) that are not bit-equal as floats
    ka, kb = np.array([5, 12, 7, 6, 30]), np.array([3, 10, 5, 4, 9])
    fa, fb = ka / 1600, kb / 1600
    d = fa - fb
    assert len(set(d[:4].tolist())) > 1                   # the floats differ ...
    r = stats.wilcoxon_signed_rank(fa, fb)
    assert r["ties"] and r["method"] == "exact-permutation"   # ... but tie
    # mid-ranks 2.5 x 4 and 5, all positive: W+ = 15, p = 2 / 2**5
    assert r["statistic"] == 15.0 and r["pvalue"] == pytest.approx(1 / 16, abs=1e-15)
    # one negative tie: ranking the floats gave it a rank of 1..4 by rounding noise
    kb2 = kb.copy()
    kb2[2] = 9
    dk = ka - kb2
    r = stats.wilcoxon_signed_rank(fa, kb2 / 1600)
    assert r["statistic"] == 12.5
    assert r["pvalue"] == pytest.approx(_brute_force(dk), rel=1e-12)
    ref = sst.wilcoxon(dk, method=sst.PermutationMethod(n_resamples=np.inf))
    assert r["pvalue"] == pytest.approx(float(ref.pvalue), rel=1e-12)


def test_wilcoxon_zeros_up_to_rounding_are_zeros():
    # 0.1 + 0.2 - 0.3 is 5.6e-17, not 0: a zero difference, dropped
    r = stats.wilcoxon_signed_rank([0.1 + 0.2, 0.5, 0.7, 0.9], [0.3, 0.1, 0.2, 0.3])
    assert r["n_zero"] == 1 and r["method"] == "exact-permutation"
    assert r["pvalue"] == pytest.approx(_brute_force([0.4, 0.5, 0.6]), rel=1e-12)
    # tiny differences of tiny values are not rounded away (the scale is the data's)
    a = np.array([3.0, 1.0, 2.0, 5.0, 4.0]) * 1e-20
    r = stats.wilcoxon_signed_rank(a, np.zeros(5), alternative="greater")
    assert (r["n_zero"], r["method"], r["pvalue"]) == (0, "exact", 1 / 32)


def test_wilcoxon_many_tied_pairs_use_seeded_permutations():
    alternative = "two-sided"
    rng = np.random.default_rng(3)
    dk = rng.integers(1, 5, size=stats.EXACT_PERMUTATION_MAX + 2) * rng.choice([-1, 1, 1], 15)
    r = stats.wilcoxon_signed_rank(dk / 1600, alternative=alternative)
    assert r["method"] == "permutation" and r["ties"] and r["n_zero"] == 0
    exact = _convolution(dk, alternative)
    se = np.sqrt(exact * (1 - exact) / stats.N_PERMUTATIONS)
    assert abs(r["pvalue"] - exact) < 4 * se + 1e-12
    assert stats.wilcoxon_signed_rank(dk / 1600, alternative=alternative) == r   # seeded


def test_wilcoxon_exact_enumeration_up_to_its_limit():
    rng = np.random.default_rng(4)
    dk = rng.integers(1, 4, size=stats.EXACT_PERMUTATION_MAX) * rng.choice([-1, 1, 1], 13)
    dk = np.concatenate([dk, [0, 0]])                    # zeros do not count to the limit
    r = stats.wilcoxon_signed_rank(dk / 1600)
    assert r["method"] == "exact-permutation" and r["n_zero"] == 2
    assert r["pvalue"] == pytest.approx(_convolution(dk), rel=1e-9)


def test_wilcoxon_all_zero_nan_pairs_and_bad_input():
    r = stats.wilcoxon_signed_rank([0.1, 0.2], [0.1, 0.2])
    assert (r["pvalue"], r["method"], r["n_zero"]) == (1.0, "all-zero", 2)
    # one nonzero difference beside zeros: its two signs are equally likely
    for alt, p in (("two-sided", 1.0), ("greater", 0.5), ("less", 1.0)):
        r = stats.wilcoxon_signed_rank([0.3, 0.1, 0.2], [0.1, 0.1, 0.2], alternative=alt)
        assert (r["pvalue"], r["n_zero"], r["method"]) == (p, 2, "exact-permutation")
        assert r["pvalue"] == _brute_force([0.2], alt)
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


def test_bootstrap_intervals_are_scipys_percentile_bootstrap():
    x = np.array([0.009, 0.011, 0.0145, 0.0085, 0.03, 0.0125, 0.01])
    r = stats.bootstrap_median(x, n_boot=3000, seed=5, level=0.9)
    ref = sst.bootstrap((x,), np.median, n_resamples=3000, method="percentile",
                        confidence_level=0.9, rng=np.random.default_rng(5))
    assert (r["low"], r["high"]) == (ref.confidence_interval.low, ref.confidence_interval.high)
    assert (r["n_boot"], r["level"]) == (3000, 0.9)
    a = np.array([1, 1, 0, 1, 1, 1, 0, 1, 1, 1], bool)
    b = np.array([1, 0, 0, 1, 0, 1, 0, 1, 1, 0], bool)
    d = stats.paired_bootstrap_difference(a, b, n_boot=4000, seed=7)
    # the documented resampling: the same (n_boot, n) case indices for both methods
    idx = np.random.default_rng(7).integers(0, a.size, size=(4000, a.size))
    lo, hi = np.quantile(a[idx].mean(axis=1) - b[idx].mean(axis=1), [0.025, 0.975])
    assert d["diff"] == pytest.approx(0.3)
    assert d["lo"] == pytest.approx(lo, abs=1e-12) and d["hi"] == pytest.approx(hi, abs=1e-12)
    # one trial: every resample is that trial (scipy refuses one observation)
    assert stats.bootstrap_median([0.02], n_boot=50) == {
        "median": 0.02, "low": 0.02, "high": 0.02, "n": 1, "n_boot": 50, "level": 0.95}
    with pytest.raises(fc.FerlValueError, match="n_boot"):
        stats.bootstrap_median([0.1, 0.2], n_boot=0)


@pytest.mark.parametrize("k, n", [(0, 1), (1, 1), (3, 1000), (492, 500), (17, 1600)])
@pytest.mark.parametrize("level", [0.9, 0.95])
def test_wilson_interval_is_scipys_and_its_closed_form(k, n, level):
    lo, hi = stats.wilson_interval(k, n, level)
    ci = sst.binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
    assert (lo, hi) == (pytest.approx(ci.low, abs=1e-15), pytest.approx(ci.high, abs=1e-15))
    z, p = sst.norm.ppf(0.5 + level / 2), k / n
    mid, half = p + z * z / (2 * n), z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    den = 1 + z * z / n
    assert lo == pytest.approx(max(0.0, (mid - half) / den), abs=1e-12)
    assert hi == pytest.approx(min(1.0, (mid + half) / den), abs=1e-12)
    assert 0.0 <= lo <= p <= hi <= 1.0


def test_mcnemar_exact_is_the_two_sided_binomial_of_the_discordant_pairs():
    rng = np.random.default_rng(11)
    a, b = rng.random(300) < 0.9, rng.random(300) < 0.8
    m = stats.mcnemar_exact(a, b)
    n10, n01 = int(np.sum(a & ~b)), int(np.sum(~a & b))
    assert (m["a_only"], m["b_only"]) == (n10, n01)
    # closed form: twice the smaller binomial tail at 1/2
    n, k = n10 + n01, min(n10, n01)
    tail = sum(sst.binom.pmf(i, n, 0.5) for i in range(k + 1))
    assert m["p"] == pytest.approx(min(1.0, 2 * tail), rel=1e-10)
    assert stats.mcnemar_exact(b, a)["p"] == m["p"]
