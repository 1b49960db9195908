"""Statistics across training trials: paired tests, bootstrap intervals, Holm.

A training trial is one bank trained with a new seed; every method evaluated
on that trial gives one number (e.g. its failure rate on the 1600-plant
grid).  Methods are compared *paired by trial*.  The tests and intervals are
SciPy's (:mod:`scipy.stats`); this module chooses their settings, forms the
inputs and keeps by hand only what SciPy lacks (Holm's adjustment):

* :func:`wilcoxon_signed_rank` -- the exact two-sided Wilcoxon signed-rank
  test of the paired differences, :func:`scipy.stats.wilcoxon`.  The
  differences are first rounded to :data:`TIE_DECIMALS` decimals of the
  data's scale, so differences equal up to floating-point error tie (two
  failure rates of 1600 plants that differ by the same number of plants give
  differences that are not bit-equal; unrounded, real ties got distinct
  ranks).  Without zero differences and without ties among ``|d|`` the test
  is ``method="exact"`` (the exact null distribution of :math:`W^+` over the
  :math:`2^n` sign patterns).  With ties or zeros that table is not exact, so
  instead zero differences are dropped (``zero_method="wilcox"``, ``n_zero``
  is reported), the remaining ``|d|`` get mid-ranks, and the p-value is the
  exact conditional one over all :math:`2^{n'}` equally likely sign flips
  (``method=PermutationMethod(n_resamples=inf)``; above
  :data:`EXACT_PERMUTATION_MAX` nonzero pairs a seeded Monte Carlo
  permutation test of :data:`N_PERMUTATIONS` flips).  The ``method`` entry of
  the result says which was used.  All differences zero gives p = 1.
* :func:`bootstrap_median` / :func:`bootstrap_median_difference` -- 95 %
  percentile intervals of the median over trials (and of the median paired
  difference), :func:`scipy.stats.bootstrap` with ``method="percentile"``,
  :data:`N_BOOTSTRAP` resamples of the trials with replacement, seeded
  (:data:`BOOTSTRAP_SEED`).
* :func:`holm` -- Holm's step-down adjustment over a family of p-values
  (SciPy has none; by hand, tested against its closed form).
* :func:`compare` -- all of the above for a reference method against others.
  The deterministic ``"oracle"`` (a model-based controller with the true
  parameters: every trial gives the same value) is never tested.
* :func:`wilson_interval`, :func:`mcnemar_exact`,
  :func:`paired_bootstrap_difference` -- one rate over many plants or profiles
  (the Wilson score interval of :meth:`scipy.stats.binomtest`'s
  ``proportion_ci``), and two methods compared on the *same* plants (the
  exact McNemar test: :func:`scipy.stats.binomtest` of the discordant pairs;
  a paired :func:`scipy.stats.bootstrap` interval of the difference of rates).
* :func:`~ferl_ctrl.summary_statistics`, :func:`~ferl_ctrl.mann_whitney` -- median and quartiles,
  and the unpaired two-sided Mann-Whitney U test (:func:`scipy.stats.mannwhitneyu`;
  also importable from :mod:`ferl_ctrl.metrics`).

Examples
--------
>>> from ferl_ctrl import stats
>>> r = stats.wilcoxon_signed_rank([0.1, 0.2, 0.3, 0.4, 0.5], [0.0] * 5)
>>> r["pvalue"], r["method"]                     # 2 / 2**5: all five signs agree
(0.0625, 'exact')
>>> stats.holm([0.01, 0.04, 0.03]).round(3).tolist()
[0.03, 0.06, 0.06]

Failure rates of 1600 plants, the second trial's and the third's both one plant
apart: their differences tie (mid-ranks 1.5, 1.5, 3), though ``0.0075 - 0.00625``
and ``0.00375 - 0.0025`` are not bit-equal floats:

>>> a, b = [0.01, 0.0075, 0.00375], [0.005, 0.00625, 0.0025]
>>> a[1] - b[1] == a[2] - b[2]
False
>>> r = stats.wilcoxon_signed_rank(a, b)
>>> r["ties"], r["method"], r["pvalue"]          # all three positive: 2 / 2**3
(True, 'exact-permutation', 0.25)
"""

import numpy as np

from .checks import _show, choice
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = [
    "N_BOOTSTRAP",
    "BOOTSTRAP_SEED",
    "DETERMINISTIC",
    "TIE_DECIMALS",
    "EXACT_PERMUTATION_MAX",
    "N_PERMUTATIONS",
    "summary_statistics",
    "mann_whitney",
    "wilcoxon_signed_rank",
    "bootstrap_median",
    "bootstrap_median_difference",
    "holm",
    "compare",
    "wilson_interval",
    "mcnemar_exact",
    "paired_bootstrap_difference",
]

N_BOOTSTRAP = 10_000
"""Bootstrap resamples of the trials behind every interval."""
BOOTSTRAP_SEED = 20240611
"""Default seed of the bootstrap resampling (intervals are reproducible)."""
DETERMINISTIC = ("oracle",)
"""Methods that give the same value in every trial; never tested."""
TIE_DECIMALS = 12
"""Decimals, relative to the largest ``|value|`` of a test, to which paired differences
are rounded before ranking: differences equal up to floating-point error (about
1e-16 of that scale) tie; failure rates of n plants that differ (steps of 1/n,
n < 10**9) stay apart."""
EXACT_PERMUTATION_MAX = 13
"""Nonzero pairs up to which a Wilcoxon test with ties or zeros enumerates all
2**n sign flips (exact; SciPy's own limit for ``method="auto"``, 2**13 < 9999,
and about a second per test); above, :data:`N_PERMUTATIONS` seeded random flips."""
N_PERMUTATIONS = 9999
"""Random sign flips of the Monte Carlo permutation test (above
:data:`EXACT_PERMUTATION_MAX` nonzero pairs), seeded with :data:`BOOTSTRAP_SEED`."""


def _numbers(values, name):
    """Real numbers as a float array (NaN allowed: the statistics are NaN-aware)."""
    from .checks import real_check

    real_check(values, name)
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise FerlArgument(f"{name} must be numbers (array-like), got {values!r:.80}") from None


def summary_statistics(values, axis=-1):
    """Median, quartiles, mean, min and max across trials (NaN-aware).

    Parameters
    ----------
    values : array_like
        E.g. failure rates of repeated trials.
    axis : int, optional
        Axis of the trials.

    Returns
    -------
    dict
        ``median, q1, q3, iqr, mean, min, max, n``; NaN values (e.g. a trial
        without that method) are left out of every statistic, and ``n`` counts
        the values used (an int, or an int array for several slices).

    Raises
    ------
    FerlValueError
        No values, or a slice along ``axis`` whose values are all NaN.

    Examples
    --------
    >>> s = summary_statistics([0.1, 0.2, 0.3, 0.4, 0.5])
    >>> float(s["median"]), float(s["q1"]), float(s["q3"]), s["n"]
    (0.3, 0.2, 0.4, 5)
    >>> summary_statistics([0.1, float("nan"), 0.3])["n"]
    2
    """
    v = _numbers(values, "values")
    if v.size == 0:
        raise FerlValueError("summary_statistics needs at least one value")
    n = np.sum(~np.isnan(v), axis=axis)
    if np.any(n == 0):
        raise FerlValueError(f"summary_statistics needs a value that is not NaN in every "
                             f"slice along axis {axis}, got {_show(v)}")
    q1, med, q3 = np.nanpercentile(v, [25, 50, 75], axis=axis)
    return {"median": med, "q1": q1, "q3": q3, "iqr": q3 - q1, "mean": np.nanmean(v, axis=axis),
            "min": np.nanmin(v, axis=axis), "max": np.nanmax(v, axis=axis),
            "n": int(n) if np.ndim(n) == 0 else n.astype(int)}


def mann_whitney(a, b, alternative="two-sided"):
    """Mann-Whitney U test between two methods' trial results (scipy).

    Parameters
    ----------
    a, b : array_like, 1-D
        Results of the trials of each method (NaN dropped).
    alternative : {"two-sided", "less", "greater"}, optional

    Returns
    -------
    dict
        ``statistic`` (U of ``a``), ``pvalue``, ``n_a``, ``n_b``, and the
        medians ``median_a``, ``median_b``.

    Examples
    --------
    >>> r = mann_whitney([0.10, 0.12, 0.11, 0.13, 0.09], [0.30, 0.28, 0.31, 0.29, 0.33])
    >>> float(r["statistic"]), round(float(r["pvalue"]), 4)
    (0.0, 0.0079)
    """
    from scipy import stats

    choice(alternative, "alternative", {"two-sided", "less", "greater"})
    x = _numbers(a, "a").ravel()
    y = _numbers(b, "b").ravel()
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if x.size < 1 or y.size < 1:
        raise FerlValueError(
            f"mann_whitney needs at least one finite value per method, got {x.size} and {y.size}"
        )
    res = stats.mannwhitneyu(x, y, alternative=alternative)
    return {"statistic": float(res.statistic), "pvalue": float(res.pvalue), "n_a": int(x.size),
            "n_b": int(y.size), "median_a": float(np.median(x)), "median_b": float(np.median(y))}


def _vector(values, name):
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as err:
        raise FerlArgument(f"{name} must be numbers, got {values!r:.80}") from err
    if v.ndim != 1:
        raise FerlDimension(f"{name} must be 1-D (one value per trial), got shape {v.shape}")
    if np.isinf(v).any():
        raise FerlValueError(f"{name} holds infinite values: {v.tolist()}")
    return v


def _pairs(a, b, names=("a", "b")):
    """Paired finite values of two per-trial vectors (NaN = trial missing)."""
    x, y = _vector(a, names[0]), _vector(b, names[1])
    if x.shape != y.shape:
        raise FerlDimension(f"paired values need one value per trial in both, got "
                            f"{x.size} {names[0]} and {y.size} {names[1]}")
    keep = np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def _tie_rounded(d, scale):
    """Differences rounded to :data:`TIE_DECIMALS` decimals of ``scale`` (ties tie)."""
    if not scale > 0:
        return d
    return np.round(d / scale, TIE_DECIMALS) * scale


def wilcoxon_signed_rank(a, b=None, alternative="two-sided"):
    """Exact Wilcoxon signed-rank test of paired trials (:func:`scipy.stats.wilcoxon`).

    Parameters
    ----------
    a : array_like, 1-D
        Per-trial values of the first method, or the differences when ``b``
        is None.
    b : array_like, 1-D, optional
        Per-trial values of the second method (same trial order).  Pairs with
        a NaN on either side (a missing trial) are dropped.
    alternative : {"two-sided", "less", "greater"}, optional
        ``"greater"``: the differences ``a - b`` tend to be positive.

    Returns
    -------
    dict
        ``statistic`` (:math:`W^+`, the sum of the ranks of the positive
        differences), ``pvalue``, ``n`` (pairs used), ``n_zero`` (zero
        differences, dropped), ``ties`` (whether nonzero ``|d|`` tie) and
        ``method``: ``"exact"`` (scipy's exact table: no ties, no zeros),
        ``"exact-permutation"`` (exact conditional p over all sign flips of
        the mid-ranks: ties or zeros), ``"permutation"`` (ties or zeros and
        more than :data:`EXACT_PERMUTATION_MAX` nonzero pairs:
        :data:`N_PERMUTATIONS` seeded random flips) or ``"all-zero"`` (p = 1).

    Raises
    ------
    FerlValueError
        No pair of finite values, or an unknown ``alternative``.

    Notes
    -----
    The differences are rounded to :data:`TIE_DECIMALS` decimals of the
    largest ``|value|`` (of ``a`` and ``b``, or of the differences) before
    ranking, so that differences equal up to floating-point error are ties
    and zeros are zeros.

    Examples
    --------
    >>> wilcoxon_signed_rank([3, 1, 2, 5, 4], alternative="greater")["pvalue"]
    0.03125
    >>> r = wilcoxon_signed_rank([0.2, 0.1, 0.1, 0.0], [0.0, 0.0, 0.0, 0.0])
    >>> r["method"], r["n_zero"], r["pvalue"]     # mid-ranks 3, 1.5, 1.5; 2 of 8 flips
    ('exact-permutation', 1, 0.25)
    """
    from scipy import stats

    choice(alternative, "alternative", {"two-sided", "less", "greater"})
    if b is None:
        d = _vector(a, "differences")
        d = d[np.isfinite(d)]
        scale = float(np.max(np.abs(d))) if d.size else 0.0
    else:
        x, y = _pairs(a, b)
        d = x - y
        scale = float(max(np.max(np.abs(x)), np.max(np.abs(y)))) if d.size else 0.0
    n = int(d.size)
    if n == 0:
        raise FerlValueError("wilcoxon_signed_rank needs at least one pair of finite values")
    d = _tie_rounded(d, scale)
    nz = d[d != 0]
    out = {"n": n, "n_zero": int(n - nz.size)}
    if nz.size == 0:
        return {**out, "statistic": 0.0, "pvalue": 1.0, "ties": False, "method": "all-zero"}
    ties = bool(np.unique(np.abs(nz)).size < nz.size)
    w_plus = float(stats.rankdata(np.abs(nz))[nz > 0].sum())   # mid-ranks of the ties
    if nz.size == 1:                  # two equally likely signs (scipy's permutation needs 2)
        p = {"greater": 0.5 if w_plus > 0 else 1.0, "less": 1.0 if w_plus > 0 else 0.5,
             "two-sided": 1.0}[alternative]
        return {**out, "statistic": w_plus, "pvalue": p, "ties": False,
                "method": "exact" if out["n_zero"] == 0 else "exact-permutation"}
    if not ties and out["n_zero"] == 0:
        method, how = "exact", "exact"
    elif nz.size <= EXACT_PERMUTATION_MAX:
        method, how = "exact-permutation", stats.PermutationMethod(n_resamples=np.inf)
    else:
        method = "permutation"
        how = stats.PermutationMethod(n_resamples=N_PERMUTATIONS,
                                      rng=np.random.default_rng(BOOTSTRAP_SEED))
    p = float(stats.wilcoxon(nz, zero_method="wilcox", alternative=alternative,
                             method=how).pvalue)
    return {**out, "statistic": w_plus, "pvalue": float(min(1.0, p)), "ties": ties,
            "method": method}


def _percentile_bootstrap(values, statistic, n_boot, seed, level):
    """scipy.stats.bootstrap's percentile interval of ``statistic`` of a 1-D sample.

    The resamples are one ``(n_boot, n)`` index array of
    ``numpy.random.default_rng(seed).integers(0, n, ...)`` (SciPy's); a sample of
    one value (which SciPy refuses) gives that value at both ends, as every
    resample does.
    """
    from scipy import stats

    if values.size == 1:
        v = float(statistic(values, axis=-1))
        return v, v
    res = stats.bootstrap((values,), statistic, n_resamples=int(n_boot), vectorized=True,
                          method="percentile", confidence_level=level,
                          rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _interval(values, n_boot, seed, level, name):
    v = _vector(values, name)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise FerlValueError(f"{name}: a bootstrap interval needs at least one finite value")
    _level(level)
    from .checks import positive_int

    n_boot = positive_int(n_boot, "n_boot")
    lo, hi = _percentile_bootstrap(v, np.median, n_boot, seed, level)
    return {"median": float(np.median(v)), "low": lo, "high": hi,
            "n": int(v.size), "n_boot": int(n_boot), "level": float(level)}


def bootstrap_median(values, n_boot=N_BOOTSTRAP, seed=BOOTSTRAP_SEED, level=0.95):
    """Median over trials with a bootstrap percentile interval (:func:`scipy.stats.bootstrap`).

    The trials are resampled with replacement ``n_boot`` times (one
    ``(n_boot, n)`` index array from ``numpy.random.default_rng(seed)``); the
    interval is the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of
    the resampled medians (``method="percentile"``).  NaN values (missing
    trials) are dropped.

    Parameters
    ----------
    values : array_like, 1-D
    n_boot : int, optional
        Resamples, :data:`N_BOOTSTRAP` by default.
    seed : int, optional
    level : float, optional
        Coverage, 0.95 by default.

    Returns
    -------
    dict
        ``median, low, high, n, n_boot, level``.

    Raises
    ------
    FerlValueError
        No finite value, ``level`` outside (0, 1) or ``n_boot < 1``.

    Examples
    --------
    >>> r = bootstrap_median([0.2, 0.2, 0.2])
    >>> r["median"], r["low"], r["high"]
    (0.2, 0.2, 0.2)
    """
    return _interval(values, n_boot, seed, level, "values")


def bootstrap_median_difference(a, b, n_boot=N_BOOTSTRAP, seed=BOOTSTRAP_SEED, level=0.95):
    """Median of the paired differences ``a - b`` with a bootstrap percentile interval.

    Trials (pairs) are resampled, as in :func:`bootstrap_median`; pairs with a
    NaN on either side are dropped.

    Examples
    --------
    >>> r = bootstrap_median_difference([0.1, 0.2, 0.3], [0.2, 0.3, 0.4])
    >>> round(r["median"], 12), round(r["low"], 12), round(r["high"], 12)
    (-0.1, -0.1, -0.1)
    """
    x, y = _pairs(a, b)
    return _interval(x - y, n_boot, seed, level, "paired differences")


def holm(pvalues):
    """Holm's step-down adjusted p-values (same order as given).

    With the :math:`m` p-values sorted, :math:`p_{(1)} \\le \\dots \\le p_{(m)}`,

    .. math::

        \\tilde p_{(i)} = \\min\\Big(1, \\max_{j \\le i} (m - j + 1)\\, p_{(j)}\\Big).

    Rejecting every :math:`\\tilde p \\le \\alpha` controls the family-wise
    error rate at :math:`\\alpha`.

    Examples
    --------
    >>> holm([0.01, 0.02, 0.03, 0.5]).round(4).tolist()
    [0.04, 0.06, 0.06, 0.5]
    """
    p = _vector(pvalues, "pvalues")
    if np.isnan(p).any() or (p < 0).any() or (p > 1).any():
        raise FerlValueError(f"p-values must lie in [0, 1], got {p.tolist()}")
    m = p.size
    if m == 0:
        return p
    order = np.argsort(p, kind="stable")
    adj = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    out = np.empty(m)
    out[order] = adj
    return out


def compare(rates, reference="ferl", against=None, n_boot=N_BOOTSTRAP, seed=BOOTSTRAP_SEED):
    """Paired comparisons of a reference method against others, Holm-corrected.

    Parameters
    ----------
    rates : dict
        ``method -> per-trial values`` (1-D, all in the same trial order; NaN
        where a method has no value for a trial -- such pairs are dropped).
    reference : str, optional
        The method compared against the others.
    against : list of str, optional
        The other methods (the family of the Holm correction); every method
        of ``rates`` except the reference and :data:`DETERMINISTIC` ones by
        default.
    n_boot, seed : optional
        Of the bootstrap interval of the median difference.

    Returns
    -------
    dict
        ``method -> {"median_difference", "low", "high"`` (reference minus
        method, with its bootstrap interval), ``"median_reference",
        "median_other"`` (over the pairs used), ``"pvalue"`` (exact two-sided
        Wilcoxon signed-rank), ``"pvalue_holm"``, ``"n"``, ``"n_zero"``,
        ``"statistic"``, ``"test"`` (the Wilcoxon method)``}``, in the order
        of ``against``.

    Raises
    ------
    FerlValueError
        An unknown method, the reference among ``against``, a deterministic
        method (``"oracle"``: the same value in every trial, a test of it
        would only test the other method's spread), or a comparison without
        any complete pair.

    Examples
    --------
    >>> r = compare({"ferl": [0.01, 0.02, 0.01, 0.03, 0.02],
    ...              "nearest": [0.10, 0.12, 0.09, 0.15, 0.11]}, n_boot=200)
    >>> r["nearest"]["pvalue"], r["nearest"]["n"]
    (0.0625, 5)
    """
    if not isinstance(rates, dict):
        raise FerlArgument(f"rates must be a dict method -> per-trial values, got "
                           f"{type(rates).__name__}")
    if reference not in rates:
        raise FerlValueError(f"reference {reference!r} is not among the methods {list(rates)}")
    if reference in DETERMINISTIC:
        raise FerlValueError(f"reference {reference!r} is deterministic (the same in every "
                             f"trial); choose a trained method of {list(rates)}")
    if against is None:
        against = [m for m in rates if m != reference and m not in DETERMINISTIC]
    against = list(against)
    for m in against:
        if m not in rates:
            raise FerlValueError(f"method {m!r} is not among the methods {list(rates)}")
        if m == reference:
            raise FerlValueError(f"{m!r} is the reference; compare it against other methods")
        if m in DETERMINISTIC:
            raise FerlValueError(
                f"{m!r} is deterministic (the same value in every trial) and is not tested; "
                f"report its value beside the trials instead (accepted: "
                f"{[k for k in rates if k != reference and k not in DETERMINISTIC]})")
    out = {}
    for m in against:
        x, y = _pairs(rates[reference], rates[m], (reference, m))
        if x.size == 0:
            raise FerlValueError(f"{reference!r} and {m!r} share no trial with values for both")
        w = wilcoxon_signed_rank(x, y)
        ci = bootstrap_median_difference(x, y, n_boot=n_boot, seed=seed)
        out[m] = {"median_difference": ci["median"], "low": ci["low"], "high": ci["high"],
                  "median_reference": float(np.median(x)), "median_other": float(np.median(y)),
                  "pvalue": w["pvalue"], "n": w["n"], "n_zero": w["n_zero"],
                  "statistic": w["statistic"], "test": w["method"]}
    adj = holm([out[m]["pvalue"] for m in against])
    for m, p in zip(against, adj):
        out[m]["pvalue_holm"] = float(p)
    return out


def _level(level):
    if isinstance(level, (bool, np.bool_)) or not isinstance(level, (int, float, np.floating)) \
            or not 0 < level < 1:
        raise FerlValueError(f"level must be in (0, 1) (0.95 = 95 %), got {level!r}")


def _outcomes(values, name):
    """A 1-D bool array of per-case outcomes (bools, or 0/1 numbers); else a typed error."""
    v = np.asarray(values)
    if v.ndim != 1:
        raise FerlDimension(f"{name} must be 1-D (one outcome per case), got shape {v.shape}")
    if v.dtype == bool:
        return v
    if v.dtype.kind not in "iuf" or not np.all(np.isin(v, (0, 1))):
        raise FerlValueError(f"{name} must hold outcomes True/False (or 1/0), got "
                             f"{values!r:.80}")
    return v.astype(bool)


def wilson_interval(k, n, level=0.95):
    """Wilson score interval of a binomial rate k / n (scipy's ``binomtest(k, n).proportion_ci``).

    .. math::

        \\frac{\\hat p + z^2/2n \\pm z\\sqrt{\\hat p(1-\\hat p)/n + z^2/4n^2}}{1 + z^2/n}

    Parameters
    ----------
    k, n : int
        Successes and trials (n >= 1).
    level : float, optional
        Confidence level in (0, 1).

    Returns
    -------
    (float, float)

    Raises
    ------
    FerlValueError
        ``n < 1``, ``k`` outside ``[0, n]`` or ``level`` outside (0, 1).

    Examples
    --------
    No success in 10 trials still allows a rate up to :math:`z^2/(n+z^2)`:

    >>> lo, hi = wilson_interval(0, 10)
    >>> lo, round(hi, 4), round(1.959964**2 / (10 + 1.959964**2), 4)
    (0.0, 0.2775, 0.2775)
    >>> [round(v, 4) for v in wilson_interval(492, 500)]
    [0.9687, 0.9919]
    """
    from scipy.stats import binomtest

    from .checks import positive_int

    n = positive_int(n, "n")
    k = positive_int(k, "k", minimum=0)
    if k > n:
        raise FerlValueError(f"k (successes) must be <= n (trials), got k={k}, n={n}")
    _level(level)
    ci = binomtest(k, n).proportion_ci(confidence_level=float(level), method="wilson")
    return float(max(0.0, ci.low)), float(min(1.0, ci.high))


def mcnemar_exact(a, b):
    """Exact McNemar test of paired successes ``a`` and ``b`` (bool arrays).

    Parameters
    ----------
    a, b : array_like of bool (or 1/0), same shape
        Success of two methods on the same cases (plants, profiles).

    Returns
    -------
    dict
        ``a_only`` (a succeeded, b failed), ``b_only`` and the two-sided exact
        p value (binomial test of ``a_only`` out of the discordant pairs at 1/2;
        1.0 without discordant pairs).

    Examples
    --------
    ``b`` fails on six cases ``a`` passes and nowhere else: :math:`p = 2 / 2^6`.

    >>> import numpy as np
    >>> a = np.ones(100, bool)
    >>> b = a.copy(); b[:6] = False
    >>> mcnemar_exact(a, b)
    {'a_only': 6, 'b_only': 0, 'p': 0.03125}
    """
    from scipy.stats import binomtest

    a, b = _outcomes(a, "a"), _outcomes(b, "b")
    if a.shape != b.shape:
        raise FerlDimension(f"paired outcomes need one value per case in both, got {a.size} a "
                            f"and {b.size} b")
    n10, n01 = int(np.sum(a & ~b)), int(np.sum(~a & b))
    p = 1.0 if n10 + n01 == 0 else float(binomtest(n10, n10 + n01, 0.5).pvalue)
    return {"a_only": n10, "b_only": n01, "p": p}


def paired_bootstrap_difference(a, b, n_boot=N_BOOTSTRAP, seed=BOOTSTRAP_SEED, level=0.95):
    """Difference of success rates a - b with a paired percentile bootstrap interval.

    Cases are resampled with replacement, the same index for both methods
    (:func:`scipy.stats.bootstrap` of the mean of the paired differences
    ``a - b``, ``method="percentile"``).

    Parameters
    ----------
    a, b : array_like of bool (or 1/0), same shape (n,)
        Success of two methods on the same n cases.
    n_boot : int, optional
        Bootstrap resamples.
    seed : int, optional
        Seed of the resampling.
    level : float, optional
        Confidence level in (0, 1).

    Returns
    -------
    dict
        ``diff``, ``lo``, ``hi``.

    Raises
    ------
    FerlValueError
        Outcomes that are not True/False (or 1/0), different numbers of cases
        or none, ``level`` outside (0, 1), ``n_boot < 1``.

    Examples
    --------
    ``a`` succeeds on 6 more of 100 cases; the interval of the difference stays
    above zero because the two never disagree the other way:

    >>> import numpy as np
    >>> a = np.ones(100, bool)
    >>> b = a.copy(); b[:6] = False
    >>> r = paired_bootstrap_difference(a, b, n_boot=2000)
    >>> round(r["diff"], 2), r["lo"] > 0, r["hi"] <= 0.12
    (0.06, True, True)
    """
    a, b = _outcomes(a, "a").astype(float), _outcomes(b, "b").astype(float)
    if a.shape != b.shape or a.size == 0:
        raise FerlDimension(f"paired outcomes need the same number (>= 1) of cases in both, got "
                            f"{a.size} a and {b.size} b")
    _level(level)
    from .checks import positive_int

    n_boot = positive_int(n_boot, "n_boot")
    lo, hi = _percentile_bootstrap(a - b, np.mean, n_boot, seed, level)
    return {"diff": float(a.mean() - b.mean()), "lo": lo, "hi": hi}
