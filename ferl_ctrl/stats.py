"""Statistics across training trials: paired tests, bootstrap intervals, Holm.

A training trial is one bank trained with a new seed; every method evaluated
on that trial gives one number (e.g. its failure rate on the 1600-plant
grid).  Methods are compared *paired by trial*:

* :func:`wilcoxon_signed_rank` -- the exact two-sided Wilcoxon signed-rank
  test of the paired differences.  Without zero differences and without ties
  among ``|d|`` it is :func:`scipy.stats.wilcoxon` with ``method="exact"`` (the exact
  null distribution of :math:`W^+` over the :math:`2^n` sign patterns).  With
  ties or zeros that table is not exact, so instead: zero differences are
  dropped (Wilcoxon's ``zero_method="wilcox"``, ``n_zero`` is reported), the
  remaining ``|d|`` get mid-ranks, and the p-value is the exact conditional
  one over all :math:`2^{n'}` equally likely sign flips of those mid-ranks
  (the null distribution of :math:`W^+` computed exactly by convolution;
  the same as :func:`scipy.stats.wilcoxon` with
  ``PermutationMethod(n_resamples=inf)``).  The ``method`` entry of the
  result says which was used.  All differences zero gives p = 1.
* :func:`bootstrap_median` / :func:`bootstrap_median_difference` -- 95 %
  percentile intervals of the median over trials (and of the median paired
  difference), from :data:`N_BOOTSTRAP` resamples of the trials with
  replacement, seeded (:data:`BOOTSTRAP_SEED`), vectorised.
* :func:`holm` -- Holm's step-down adjustment over a family of p-values.
* :func:`compare` -- all of the above for a reference method against others.
  The deterministic ``"oracle"`` (a model-based controller with the true
  parameters: every trial gives the same value) is never tested.
* :func:`wilson_interval`, :func:`mcnemar_exact`,
  :func:`paired_bootstrap_difference` -- one rate over many plants or profiles
  (a binomial interval), and two methods compared on the *same* plants (the
  exact McNemar test of the discordant pairs, a paired bootstrap interval of
  the difference of rates).
* :func:`~ferl_ctrl.summary_statistics`, :func:`~ferl_ctrl.mann_whitney` -- median and quartiles,
  and the unpaired two-sided Mann-Whitney U test (also importable from
  :mod:`ferl_ctrl.metrics`).

Examples
--------
>>> from ferl_ctrl import stats
>>> r = stats.wilcoxon_signed_rank([0.1, 0.2, 0.3, 0.4, 0.5], [0.0] * 5)
>>> r["pvalue"], r["method"]                     # 2 / 2**5: all five signs agree
(0.0625, 'exact')
>>> stats.holm([0.01, 0.04, 0.03]).round(3).tolist()
[0.03, 0.06, 0.06]
"""

import numpy as np

from ._validate import _show, choice
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = [
    "N_BOOTSTRAP",
    "BOOTSTRAP_SEED",
    "DETERMINISTIC",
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


def _numbers(values, name):
    """Real numbers as a float array (NaN allowed: the statistics are NaN-aware)."""
    from ._validate import real_check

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


def wilcoxon_signed_rank(a, b=None, alternative="two-sided"):
    """Exact Wilcoxon signed-rank test of paired trials.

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
        the mid-ranks: ties or zeros) or ``"all-zero"`` (p = 1).

    Raises
    ------
    FerlValueError
        No pair of finite values.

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
    else:
        x, y = _pairs(a, b)
        d = x - y
    n = int(d.size)
    if n == 0:
        raise FerlValueError("wilcoxon_signed_rank needs at least one pair of finite values")
    nz = d[d != 0]
    out = {"n": n, "n_zero": int(n - nz.size)}
    if nz.size == 0:
        return {**out, "statistic": 0.0, "pvalue": 1.0, "ties": False, "method": "all-zero"}
    ties = bool(np.unique(np.abs(nz)).size < nz.size)
    ranks = stats.rankdata(np.abs(nz))                       # mid-ranks of the ties
    w_plus = float(ranks[nz > 0].sum())
    if not ties and out["n_zero"] == 0:
        method = "exact"
        p = float(stats.wilcoxon(nz, alternative=alternative, method="exact").pvalue)
    else:
        method = "exact-permutation"
        p = _sign_flip_pvalue(ranks, w_plus, alternative)
    return {**out, "statistic": w_plus, "pvalue": float(min(1.0, p)), "ties": ties,
            "method": method}


def _sign_flip_pvalue(ranks, w_plus, alternative):
    """Exact p of W+ under independent fair signs of the given (mid-)ranks.

    Mid-ranks are multiples of 1/2, so the doubled ranks are integers and the
    null distribution of 2 W+ is the product of the polynomials
    ``(1 + z**(2 r_i)) / 2`` (a convolution per rank).
    """
    twice = np.rint(2 * np.asarray(ranks)).astype(int)
    dist = np.zeros(int(twice.sum()) + 1)
    dist[0] = 1.0
    for r in twice:
        dist[r:] = 0.5 * dist[r:] + 0.5 * dist[:dist.size - r].copy()
        dist[:r] *= 0.5
    k = int(round(2 * w_plus))
    p_greater, p_less = float(dist[k:].sum()), float(dist[:k + 1].sum())
    if alternative == "greater":
        return p_greater
    if alternative == "less":
        return p_less
    return min(1.0, 2 * min(p_greater, p_less))


def _resample_medians(values, n_boot, seed):
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, values.size, size=(int(n_boot), values.size))
    return np.median(values[idx], axis=1)


def _interval(values, n_boot, seed, level, name):
    v = _vector(values, name)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise FerlValueError(f"{name}: a bootstrap interval needs at least one finite value")
    if not 0 < level < 1:
        raise FerlValueError(f"level must be in (0, 1) (0.95 = 95 %), got {level!r}")
    if int(n_boot) < 1:
        raise FerlValueError(f"n_boot must be a positive number of resamples, got {n_boot!r}")
    meds = _resample_medians(v, n_boot, seed)
    lo, hi = np.percentile(meds, [50 * (1 - level), 50 * (1 + level)])
    return {"median": float(np.median(v)), "low": float(lo), "high": float(hi),
            "n": int(v.size), "n_boot": int(n_boot), "level": float(level)}


def bootstrap_median(values, n_boot=N_BOOTSTRAP, seed=BOOTSTRAP_SEED, level=0.95):
    """Median over trials with a bootstrap percentile interval.

    The trials are resampled with replacement ``n_boot`` times (one
    ``(n_boot, n)`` index array from ``numpy.random.default_rng(seed)``); the
    interval is the ``(1 - level) / 2`` and ``(1 + level) / 2`` percentiles of
    the resampled medians.  NaN values (missing trials) are dropped.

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
    """Wilson score interval of a binomial rate k / n.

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

    Examples
    --------
    No success in 10 trials still allows a rate up to :math:`z^2/(n+z^2)`:

    >>> lo, hi = wilson_interval(0, 10)
    >>> lo, round(hi, 4), round(1.959964**2 / (10 + 1.959964**2), 4)
    (0.0, 0.2775, 0.2775)
    >>> [round(v, 4) for v in wilson_interval(492, 500)]
    [0.9687, 0.9919]
    """
    from scipy.stats import norm

    from ._validate import positive_int

    n = positive_int(n, "n")
    k = positive_int(k, "k", minimum=0)
    if k > n:
        raise FerlValueError(f"k (successes) must be <= n (trials), got k={k}, n={n}")
    _level(level)
    z = float(norm.ppf(0.5 + level / 2))
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return float(max(0.0, mid - half)), float(min(1.0, mid + half))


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


def paired_bootstrap_difference(a, b, n_boot=10_000, seed=20240611, level=0.95):
    """Difference of success rates a - b with a paired percentile bootstrap interval.

    Profiles are resampled with replacement (the same index for both methods).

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
    from ._validate import positive_int

    n_boot = positive_int(n_boot, "n_boot")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, size=(n_boot, a.size))
    d = (a[idx] - b[idx]).mean(axis=1)
    q = np.quantile(d, [0.5 - level / 2, 0.5 + level / 2])
    return {"diff": float(a.mean() - b.mean()), "lo": float(q[0]), "hi": float(q[1])}
