"""Fuzzy c-means partition of the parameter space (paper eq. 1-5).

:func:`~ferl_ctrl.fcm` clusters plant parameters :math:`x^s` into K centres :math:`C^j`
by minimising

.. math::

    J_q = \\sum_{s=1}^M \\sum_{j=1}^K \\mu_{sj}^q\\,\\lvert x^s - C^j \\rvert^2
    \\quad\\text{s.t.}\\quad \\sum_j \\mu_{sj} = 1

with the alternating updates (eq. fc1, fc2)

.. math::

    \\mu_{sj} = \\Big(\\sum_{l=1}^K \\Big(\\frac{\\lvert x^s - C^j\\rvert}
    {\\lvert x^s - C^l\\rvert}\\Big)^{\\frac{2}{q-1}}\\Big)^{-1}, \\qquad
    C^j = \\frac{\\sum_s \\mu_{sj}^q x^s}{\\sum_s \\mu_{sj}^q}.

With a :class:`~ferl_ctrl.ParameterSpace` the distances are measured on axes
normalised to [0, 1] (so kilograms and metres do not weigh differently by
accident); the centres are reported in physical units.  Written by hand (a
few lines of NumPy) because the method needs eq. fc1 for new plants,
batched, exact at a centre and warning-free, and several restarts;
``skfuzzy.cluster.cmeans`` is the test oracle.
"""

import numbers

import numpy as np
from scipy.spatial.distance import cdist

from .checks import _show, choice, finite_array, positive, positive_int, real_check
from .checks import rng as _rng
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .params import ParameterSpace, as_param_array

__all__ = ["FuzzyPartition", "fcm", "memberships", "choose_n_clusters"]


def _sqdist(z, c):
    """Squared Euclidean distances (N, K), exact zeros at coincident points."""
    return cdist(z, c, "sqeuclidean")


def _rel_sqdist_nearest(z, c):
    """Squared distances (N, K) scaled per row, always finite, and the nearest centre (N,).

    Memberships (eq. fc1) and the nearest centre depend only on the ratios of
    a row's distances, so each row may be scaled freely.  Rows whose squared
    distances overflow (points ~1e154 or more from the centres) are recomputed
    from coordinates divided by a power of two near the row's largest
    coordinate (exact division), so far points get their true limit instead of
    ``inf / inf = NaN``.
    For far (rescaled) rows the squared distances agree to rounding, so the
    nearest centre is found by comparing centres pairwise with
    :math:`|z - C_j|^2 - |z - C_b|^2 = (C_j - C_b) \\cdot (C_j + C_b - 2 z)`,
    which has no :math:`|z|^2` term to cancel.
    """
    d2 = _sqdist(z, c)
    bad = ~np.all(np.isfinite(d2), axis=1)
    nearest = np.argmin(d2, axis=1)
    if np.any(bad):
        zb = z[bad]
        big = np.maximum(np.abs(zb).max(axis=1), np.abs(c).max())            # (m,)
        scale = np.ldexp(1.0, np.frexp(big)[1] - 1)[:, None]     # big / scale in [1, 2)
        diff = zb[:, None, :] / scale[:, :, None] - c[None] / scale[:, :, None]
        d2 = d2.copy()
        d2[bad] = np.einsum("mkd,mkd->mk", diff, diff)
        # tournament on f_j - f_b = (C_j - C_b) . (C_j + C_b - 2 z), divided by the
        # row scale in the second factor only: no z^2 term to cancel, no overflow
        zs = zb / scale
        best = np.zeros(zb.shape[0], dtype=int)
        with np.errstate(over="ignore", invalid="ignore"):
            for j in range(1, c.shape[0]):
                cb = c[best]
                diff_f = np.sum((c[j] - cb) * ((c[j] + cb) / scale - 2.0 * zs), axis=1)
                best = np.where(diff_f < 0, j, best)
        nearest[bad] = best
    return d2, nearest


def _memberships(d2, q):
    """Eq. fc1 from finite non-negative squared distances (unchecked)."""
    dmin = d2.min(axis=1, keepdims=True)
    at_center = dmin[:, 0] <= 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        # (dmin / d)^(2/(q-1)) in [0, 1]: no overflow whatever the scale
        r = dmin / d2
        if q != 2.0:
            r **= 1.0 / (q - 1.0)
    if np.any(at_center):
        r[at_center] = (d2[at_center] <= 0.0).astype(float)
    return r / r.sum(axis=1, keepdims=True)


def memberships(d2, q=2.0):
    """Eq. fc1 from squared distances, stable and exact at a centre.

    Parameters
    ----------
    d2 : ndarray, shape (N, K)
        Squared distances of N points to K centres.
    q : float, optional
        Fuzzifier (> 1).

    Returns
    -------
    ndarray, shape (N, K)
        Rows sum to 1; a point on a centre gets that centre's one-hot row
        (split equally between coincident centres).

    Raises
    ------
    FerlValueError
        For NaN or negative entries, or a row of only inf (use
        :meth:`ferl_ctrl.FuzzyPartition.memberships`, which scales far points, instead).
    FerlDimension
        If ``d2`` is not 2-D.

    Examples
    --------
    >>> memberships(np.array([[1.0, 1.0], [0.0, 4.0], [1.0, 4.0]]))
    array([[0.5, 0.5],
           [1. , 0. ],
           [0.8, 0.2]])
    """
    real_check(d2, "d2")
    try:
        d2 = np.asarray(d2, dtype=float)
    except (TypeError, ValueError) as err:
        raise FerlArgument(f"d2 must be an (N, K) array of squared distances, got "
                           f"{_show(d2)}") from err
    if d2.ndim != 2 or d2.shape[1] < 1:
        raise FerlDimension(f"d2 must have shape (N, K) with K >= 1, got shape {d2.shape}")
    if np.any(np.isnan(d2)) or np.any(d2 < 0):
        raise FerlValueError(f"d2 must hold squared distances >= 0 (no NaN), got {_show(d2)}")
    rows_inf = np.all(np.isinf(d2), axis=1)
    if np.any(rows_inf):
        raise FerlValueError(f"d2 rows {np.flatnonzero(rows_inf)[:5].tolist()} are all inf: "
                             f"the memberships are undefined (compute distances on scaled "
                             f"coordinates, as FuzzyPartition.memberships does)")
    return _memberships(d2, _check_q(q))


class FuzzyPartition:
    """Fuzzy clusters of a parameter space: centres and memberships.

    Usually made by :func:`fcm`; can also be built from known centres.

    Parameters
    ----------
    centers : array_like, shape (K, d)
        Centres in physical units, columns in ``names`` order (or a dict
        ``name -> (K,) array``).
    q : float, optional
        Fuzzifier of eq. fc1 (> 1).
    space : ParameterSpace, optional
        Normalises the axes for distances (raw units without).
    names : sequence of str, optional
        Parameter names (``space.names`` when a space is given).
    train_memberships, history : ndarray, optional
        The fit's memberships and objective (set by :func:`fcm`).
    n_iter : int, optional
        Iterations of the fit (set by :func:`fcm`).
    converged : bool, optional
        Whether the fit met its tolerance (set by :func:`fcm`).
    features : FeatureMap or str, optional
        Derived coordinates the distances are taken in
        (:mod:`ferl_ctrl.features`, e.g. ``"pendulum_dimensionless"``);
        None: the normalised parameters (the paper).

    Attributes
    ----------
    centers, normalized_centers : ndarray (K, d)
        Centres in physical units and in the clustering's (normalised)
        coordinates, computed once and read-only (:meth:`with_centers` makes
        another partition).
    names : tuple of str
    q : float
    space : ParameterSpace or None
    train_memberships : ndarray (M, K) or None
        Memberships of the training samples.
    history : ndarray
        Objective :math:`J_q` per iteration (normalised units).
    fpc, xie_beni : float or None
        Fuzzy partition coefficient and Xie-Beni index of the training fit.

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    >>> part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space)
    >>> part.memberships({"l": [6.5, 7.0], "m": [1.0, 1.5]})
    array([[1. , 0. ],
           [0.5, 0.5]])
    """

    def __init__(self, centers, q=2.0, space=None, names=None, train_memberships=None,
                 history=None, n_iter=None, converged=None, features=None):
        if space is not None and not isinstance(space, ParameterSpace):
            raise FerlArgument(f"space must be a ParameterSpace or None, got {space!r}")
        if space is not None and names is not None and tuple(names) != space.names:
            raise FerlDimension(f"names {tuple(names)} differ from space names {space.names}")
        if isinstance(centers, dict) and names is None and space is None:
            names = tuple(centers)
        elif names is not None and space is None:
            names = _check_names(names, centers, "centers")
        if names is None and space is None:
            width = np.shape(centers)[-1] if np.ndim(centers) == 2 else 0
            names = tuple(f"p{i}" for i in range(width))
        self.names = space.names if space is not None else tuple(names)
        c, _ = as_param_array(centers, self.names, where="centers")
        if c.shape[0] < 1:
            raise FerlDimension("a partition needs at least one centre")
        self.q = _check_q(q)
        self.space = space
        self.features, self._box = _unit_box(features, space)
        self.centers, self.normalized_centers = c, self._unit(c)     # settled once, read-only
        for a in (c, self.normalized_centers):
            a.setflags(write=False)
        if train_memberships is not None:
            train_memberships = _check_memberships(train_memberships, self.n_clusters)
        self.train_memberships = train_memberships
        self.history = np.asarray([] if history is None else history, dtype=float)
        self.n_iter, self.converged = n_iter, converged
        self.fpc = None if train_memberships is None else \
            float((train_memberships ** 2).sum() / train_memberships.shape[0])
        self.xie_beni = None

    @property
    def n_clusters(self):
        """Number of centres K."""
        return self.centers.shape[0]

    @property
    def dim(self):
        """Number of parameters d."""
        return len(self.names)

    def normalize(self, psi):
        """Points (dict or (N, d) array) in the clustering's coordinates, (N, d).

        Min-max normalised axes of the space, or of the feature map's image of
        the space when the partition has ``features``.
        """
        return self._unit(as_param_array(psi, self.names, where="parameters psi")[0])

    def _unit(self, arr):
        """:meth:`normalize` of a checked (N, d) array in ``names`` order."""
        if self.space is None:
            return arr
        with np.errstate(over="ignore"):
            z = self._box._unit(arr if self.features is None else self.features.forward(arr))
        if not np.all(np.isfinite(z)):
            rows = np.flatnonzero(~np.all(np.isfinite(z), axis=1))
            raise FerlValueError(
                f"parameters psi rows {rows[:5].tolist()} overflow when normalised to the "
                f"space {self.space}: {_show(arr[rows[:1]])}; accepted: values whose "
                f"normalised coordinates are finite floats"
            )
        return z

    def sqdist(self, psi):
        """Squared distances (N, K) of parameters to the centres (normalised axes)."""
        return _sqdist(self.normalize(psi), self.normalized_centers)

    def memberships(self, psi):
        """Memberships of new plants (eq. fc1), (N, K), rows sum to 1.

        Parameters
        ----------
        psi : dict or array_like, (d,) or (N, d)
            Parameters, columns in ``names`` order.  Points outside the
            space are valid (memberships stay in [0, 1]).
        """
        return _memberships(self.rel_sqdist(psi), self.q)

    def rel_sqdist(self, psi):
        """Squared distances (N, K) scaled per row so they never overflow.

        Each row is :meth:`sqdist`'s divided by a power of two (by one for
        ordinary points), so ratios, memberships and the nearest centre are
        exact even for points ~1e300 away.
        """
        return _rel_sqdist_nearest(self.normalize(psi), self.normalized_centers)[0]

    def nearest(self, psi):
        """Index (N,) of the nearest centre (normalised axes), exact for far points."""
        return _rel_sqdist_nearest(self.normalize(psi), self.normalized_centers)[1]

    def center_dict(self, i):
        """Centre ``i`` as ``{name: value}``.

        Raises
        ------
        FerlArgument
            If ``i`` is not an integer.
        FerlValueError
            If ``i`` is not in ``[-K, K)``.
        """
        k = self.n_clusters
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, numbers.Integral):
            raise FerlArgument(f"center_dict index i must be an integer in [0, {k}), got "
                               f"{_show(i)}")
        if not -k <= i < k:
            raise FerlValueError(f"center_dict index i must be in [0, {k}) (or [-{k}, 0) "
                                 f"from the end) for a partition of {k} centres, got {i}")
        return {n: float(v) for n, v in zip(self.names, self.centers[i])}

    def to_dict(self):
        """JSON-ready description (centres, q, names, bounds, feature map)."""
        out = {"names": list(self.names), "centers": self.centers.tolist(), "q": self.q,
               "bounds": None if self.space is None else
               {n: list(b) for n, b in self.space.bounds.items()}}
        if self.features is not None:
            out["features"] = self.features.to_dict()
        return out

    def with_centers(self, centers):
        """The same coordinates (q, space, features) over other centres."""
        return FuzzyPartition(centers, q=self.q, space=self.space, names=self.names,
                              features=self.features)

    @classmethod
    def from_dict(cls, d):
        """Inverse of :meth:`to_dict`.

        Raises
        ------
        FerlArgument
            If ``d`` is not a dict, lacks ``"centers"`` or ``"names"``, or has
            unknown keys.
        """
        if not isinstance(d, dict):
            raise FerlArgument(f"FuzzyPartition.from_dict needs a dict (from to_dict), got "
                               f"{type(d).__name__}")
        required, optional = ("centers", "names"), ("q", "bounds", "features")
        missing = [k for k in required if k not in d]
        unknown = sorted(set(d) - set(required) - set(optional))
        if missing or unknown:
            raise FerlArgument(
                f"FuzzyPartition.from_dict: keys must be {list(required)} plus optional "
                f"{list(optional)}; missing {missing}, unknown {unknown}"
            )
        bounds = d.get("bounds")
        if bounds is not None and not isinstance(bounds, dict):
            raise FerlArgument(f"from_dict: 'bounds' must be a dict name -> [low, high] or "
                               f"None, got {bounds!r}")
        names = d["names"]
        if isinstance(names, str) or not all(isinstance(n, str) for n in names):
            raise FerlArgument(f"from_dict: 'names' must be a list of str, got {names!r}")
        space = None if bounds is None else ParameterSpace(**bounds)
        feats = d.get("features")
        if feats is not None:
            if not isinstance(feats, dict) or set(feats) != {"name", "kwargs"} or \
                    not isinstance(feats["kwargs"], dict):
                raise FerlArgument(f"from_dict: 'features' must be {{'name': str, 'kwargs': "
                                   f"dict}} (a registered feature map), got {feats!r}")
            from .features import get_feature_map

            feats = get_feature_map(feats["name"], **feats["kwargs"])
        return cls(d["centers"], q=d.get("q", 2.0), space=space, names=names, features=feats)

    def __repr__(self):
        f = "" if self.features is None else f", features={self.features.name!r}"
        return (f"FuzzyPartition(K={self.n_clusters}, names={self.names}, q={self.q:g}, "
                f"normalised={self.space is not None}{f})")


def _check_memberships(u, n_clusters):
    """Training memberships: a finite (N, K) array in [0, 1] (else a typed error)."""
    try:
        u = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise FerlArgument(f"train_memberships must be an (N, {n_clusters}) array of numbers, "
                           f"got {_show(u)}") from None
    if u.ndim != 2 or u.shape[1] != n_clusters:
        raise FerlDimension(f"train_memberships must have shape (N, {n_clusters}) (one column "
                            f"per centre), got shape {u.shape}")
    if not np.all(np.isfinite(u)) or np.any(u < 0) or np.any(u > 1 + 1e-9):
        raise FerlValueError(f"train_memberships must be finite and in [0, 1], got {_show(u)}")
    return u


def _check_names(names, data, where):
    """``names`` as a tuple of str, one per column of ``data`` (an array, not a dict)."""
    if isinstance(names, (str, bytes)) or not hasattr(names, "__iter__"):
        raise FerlArgument(f"names must be a sequence of str (one per column of {where}), "
                           f"got {names!r}")
    names = tuple(names)
    if not all(isinstance(n, str) for n in names):
        raise FerlArgument(f"names must be a sequence of str (one per column of {where}), "
                           f"got {list(names)!r}")
    if len(set(names)) != len(names):
        raise FerlValueError(f"names must be distinct, got {list(names)!r}")
    if not isinstance(data, dict):
        try:
            shape = np.shape(data)
        except ValueError:            # ragged: as_param_array reports it
            shape = ()
        if len(shape) == 2 and shape[1] != len(names):
            raise FerlDimension(
                f"names gives {len(names)} name(s) {list(names)} but {where} has {shape[1]} "
                f"columns (shape {shape}); accepted: one name per column"
            )
    return names


def _unit_box(features, space):
    """``(FeatureMap or None, box)``: the box (a ParameterSpace) normalised to [0, 1],
    ``space`` itself or the features' image of it."""
    if features is None:
        return None, space
    from .features import feature_bounds, get_feature_map

    fmap = get_feature_map(features)
    if space is None:
        raise FerlArgument(f"features={fmap.name!r} needs a space (its image is normalised)")
    lo, hi = feature_bounds(fmap, space)
    return fmap, ParameterSpace(**{n: b for n, *b in zip(fmap.feature_names, lo, hi)})


def _check_q(q):
    q = positive(q, "q")
    if q <= 1.0:
        raise FerlValueError(f"fuzzifier q must be > 1 (eq. fc1 has 2/(q-1)), got {q!r}")
    return q


def _xie_beni(z, c, u, q):
    d2c = _sqdist(c, c)
    np.fill_diagonal(d2c, np.inf)
    sep = d2c.min()
    return float((u ** q * _sqdist(z, c)).sum() / (z.shape[0] * sep)) if sep > 0 else np.inf


def _kmeanspp(z, k, rng):
    idx = [rng.integers(z.shape[0])]
    d2 = _sqdist(z, z[idx]).min(axis=1)
    for _ in range(1, k):
        p = d2 / d2.sum() if d2.sum() > 0 else None
        idx.append(rng.choice(z.shape[0], p=p))
        d2 = np.minimum(d2, _sqdist(z, z[idx[-1:]])[:, 0])
    return z[idx]


def _run(z, u, q, tol, max_iter):
    """Alternate eq. fc2 / fc1 from memberships u (skfuzzy's iteration)."""
    eps = np.finfo(float).eps
    hist = []
    for it in range(1, max_iter + 1):
        um = np.fmax(u, eps)
        um = um * um if q == 2.0 else um ** q
        c = (um.T @ z) / um.sum(axis=0)[:, None]
        d2 = _sqdist(z, c)
        hist.append(float((um * d2).sum()))
        u_new = _memberships(d2, q)
        diff = u_new - u
        step = np.sqrt(np.einsum("ij,ij->", diff, diff))   # Frobenius norm, no BLAS
        u = u_new
        if step < tol:
            return c, u, hist, it, True
    return c, u, hist, max_iter, False


def fcm(samples, n_clusters, q=2.0, space=None, tol=1e-5, max_iter=1000, seed=None,
        n_init=5, init=None, names=None, features=None, **kwargs):
    """Fuzzy c-means clustering of plant parameters (eq. 1-5).

    Parameters
    ----------
    samples : dict or array_like, shape (M, d)
        Plant parameters, columns in ``space.names`` (or ``names``) order.
    n_clusters : int
        Number of centres K, 2 <= K <= M.
    q : float, optional
        Fuzzifier (> 1); the paper's q = 2.
    space : ParameterSpace, optional
        Normalise each axis to [0, 1] before clustering (recommended).
    tol : float, optional
        Stop when the Frobenius norm of the membership change is below tol
        (``skfuzzy``'s criterion).
    max_iter : int, optional
        Iterations per initialisation.
    seed : None, int >= 0, numpy Generator or SeedSequence, optional
        Seed of the initialisations.
    n_init : int, optional
        Number of k-means++ initialisations; the fit with the lowest
        :math:`J_q` and no collapsed centres is kept.
    init : array_like, shape (M, K), optional
        Initial memberships (one run, ``n_init`` ignored), e.g. to compare
        with another implementation.
    names : sequence of str, optional
        Parameter names when no space is given.
    features : str, dict or FeatureMap, optional
        Cluster in derived coordinates (:mod:`ferl_ctrl.features`, e.g.
        ``"pendulum_dimensionless"``), min-max normalised over the image of
        ``space``; the centres are mapped back to physical units.

    Returns
    -------
    FuzzyPartition
        Its ``history`` is in the clustering's units; for samples with
        coordinates beyond about 1e77 (or below 1e-77) those are divided by
        a power of two first, so squared distances stay finite.

    Raises
    ------
    FerlValueError
        For ``init`` rows that sum to zero or identical ``init`` columns
        (centres that could never separate), too many clusters, NaN/inf.

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    >>> part = fc.fcm(space.grid(10), n_clusters=4, space=space, seed=0)
    >>> part.centers.shape, part.memberships(space.grid(3)).sum(axis=1).round(12)
    ((4, 2), array([1., 1., 1., 1., 1., 1., 1., 1., 1.]))
    """
    if kwargs:
        raise FerlArgument(f"fcm() got unknown keyword(s) {sorted(kwargs)!r}")
    if space is not None and not isinstance(space, ParameterSpace):
        raise FerlArgument(f"space must be a ParameterSpace or None, got {space!r}")
    if space is not None:
        names = space.names
    elif names is None:
        names = tuple(samples) if isinstance(samples, dict) else \
            tuple(f"p{i}" for i in range(np.shape(samples)[-1] if np.ndim(samples) == 2 else 0))
    else:
        names = _check_names(names, samples, "samples")
    gen = _rng(seed)
    x, _ = as_param_array(samples, names, where="samples")
    m = x.shape[0]
    k = positive_int(n_clusters, "n_clusters", 2)
    if k > m:
        raise FerlValueError(f"n_clusters must be <= the number of samples {m}, got {k}")
    q = _check_q(q)
    tol = positive(tol, "tol")
    max_iter = positive_int(max_iter, "max_iter")
    n_init = positive_int(n_init, "n_init")
    fmap, box = _unit_box(features, space)
    if space is None:
        z = x
    else:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            z = box._unit(x if fmap is None else fmap.forward(x))
        if not np.all(np.isfinite(z)):
            raise FerlValueError(f"samples overflow when normalised to {space}: "
                                 f"{_show(x[~np.all(np.isfinite(z), axis=1)][:1])}; accepted: "
                                 f"samples and bounds whose differences are finite doubles "
                                 f"(rescale the units, e.g. to SI prefixes)")
    # clustering is invariant to a common scale: very large (or tiny) coordinates
    # are divided by a power of two (exact) so squared distances neither
    # overflow nor underflow; centres are scaled back at the end
    amax = float(np.abs(z).max()) if z.size else 0.0
    zscale = 1.0
    if amax > 2.0 ** 256 or 0.0 < amax < 2.0 ** -256:
        zscale = float(np.ldexp(1.0, np.frexp(amax)[1] - 1))     # amax / zscale in [1, 2)
        z = z / zscale
    if len(np.unique(z, axis=0)) < k:
        raise FerlValueError(f"n_clusters = {k} exceeds the {len(np.unique(z, axis=0))} "
                             f"distinct samples")
    if init is not None:
        u0 = finite_array(init, "init")
        if u0.shape != (m, k):
            raise FerlDimension(f"init must be memberships of shape ({m}, {k}) (samples x "
                                f"clusters), got shape {u0.shape}")
        if np.any(u0 < 0):
            raise FerlValueError(f"init memberships must be >= 0, got {_show(u0)}")
        tot = u0.sum(axis=1, keepdims=True)
        if np.any(tot <= 0):
            raise FerlValueError(
                f"init: every row must have a positive sum (memberships are normalised per "
                f"sample); rows {np.flatnonzero(tot[:, 0] <= 0)[:5].tolist()} are all zero"
            )
        u0 = u0 / tot
        same = [(i, j) for i in range(k) for j in range(i + 1, k)
                if np.array_equal(u0[:, i], u0[:, j])]
        if same:
            raise FerlValueError(
                f"init: columns {same[0][0]} and {same[0][1]} are identical, so those centres "
                f"would coincide at every iteration; accepted: memberships whose {k} "
                f"columns all differ"
            )
        starts = [u0]
    else:
        starts = [_memberships(_sqdist(z, _kmeanspp(z, k, gen)), q) for _ in range(n_init)]
    best, best_key = None, None
    for u0 in starts:
        c, u, hist, it, conv = _run(z, u0, q, tol, max_iter)
        d2c = _sqdist(c, c)
        np.fill_diagonal(d2c, np.inf)
        collapsed = bool(d2c.min() < 1e-12 * max(1.0, float(np.abs(z).max()) ** 2))
        key = (collapsed, hist[-1])
        if best_key is None or key < best_key:
            best, best_key = (c, u, hist, it, conv), key
    c, u, hist, it, conv = best
    cz = c * zscale
    centers = cz if space is None else box.denormalize(cz)
    centers = centers if fmap is None else fmap.inverse(centers)
    part = FuzzyPartition(centers, q=q, space=space, names=names, train_memberships=u,
                          history=hist, n_iter=it, converged=conv, features=fmap)
    part.xie_beni = _xie_beni(z, c, u, q)
    part.collapsed = best_key[0]
    return part


_INDICES = {"xie_beni": min, "fpc": max, "entropy": min}


def choose_n_clusters(samples, candidates, index="xie_beni", q=2.0, space=None, seed=0,
                      **fcm_kwargs):
    """Pick the number of clusters by a validity index.

    Parameters
    ----------
    samples : dict or array_like, shape (M, d)
    candidates : iterable of int
        Numbers of clusters to try (each >= 2).
    index : {"xie_beni", "fpc", "entropy"}, optional
        Xie-Beni compactness/separation (minimised), fuzzy partition
        coefficient (maximised) or partition entropy (minimised).
    q, space, seed, **fcm_kwargs
        Passed to :func:`fcm`.

    Returns
    -------
    best : int
        The chosen number of clusters.
    scores : dict
        ``K -> index value`` for every candidate.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> blobs = np.concatenate([rng.normal(c, 0.05, (30, 2)) for c in ([0, 0], [1, 0], [0, 1])])
    >>> choose_n_clusters(blobs, [2, 3, 4, 5])[0]
    3
    """
    choice(index, "index", _INDICES)
    if isinstance(candidates, (str, bytes)) or not hasattr(candidates, "__iter__"):
        raise FerlArgument(f"candidates must be an iterable of numbers of clusters (e.g. "
                           f"range(2, 8)), got {candidates!r}")
    cands = sorted({positive_int(c, "candidate", 2) for c in candidates})
    if not cands:
        raise FerlValueError("candidates must list at least one number of clusters")
    scores = {}
    for k in cands:
        part = fcm(samples, k, q=q, space=space, seed=seed, **fcm_kwargs)
        u = part.train_memberships
        if index == "xie_beni":
            scores[k] = part.xie_beni
        elif index == "fpc":
            scores[k] = part.fpc
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                scores[k] = float(-np.where(u > 0, u * np.log(u), 0.0).sum() / u.shape[0])
    best = _INDICES[index](scores, key=scores.get)
    return best, scores
