"""Fuzzy c-means partition of the parameter space (paper eq. 1-5).

:func:`fcm` clusters plant parameters :math:`x^s` into K centres :math:`C^j`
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

import numpy as np
from scipy.spatial.distance import cdist

from ._validate import _show, choice, finite_array, positive, positive_int
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .params import ParameterSpace, as_param_array

__all__ = ["FuzzyPartition", "fcm", "memberships", "choose_n_clusters"]


def _sqdist(z, c):
    """Squared Euclidean distances (N, K), exact zeros at coincident points."""
    return cdist(z, c, "sqeuclidean")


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

    Examples
    --------
    >>> memberships(np.array([[1.0, 1.0], [0.0, 4.0], [1.0, 4.0]]))
    array([[0.5, 0.5],
           [1. , 0. ],
           [0.8, 0.2]])
    """
    d2 = np.asarray(d2, dtype=float)
    dmin = d2.min(axis=1, keepdims=True)
    at_centre = dmin[:, 0] <= 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        # (dmin / d)^(2/(q-1)) in [0, 1]: no overflow whatever the scale
        r = dmin / d2
        if q != 2.0:
            r **= 1.0 / (q - 1.0)
    if np.any(at_centre):
        r[at_centre] = (d2[at_centre] <= 0.0).astype(float)
    return r / r.sum(axis=1, keepdims=True)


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

    Attributes
    ----------
    centers : ndarray (K, d)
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
                 history=None, n_iter=None, converged=None):
        if space is not None and not isinstance(space, ParameterSpace):
            raise FerlArgument(f"space must be a ParameterSpace or None, got {space!r}")
        if space is not None and names is not None and tuple(names) != space.names:
            raise FerlDimension(f"names {tuple(names)} differ from space names {space.names}")
        if isinstance(centers, dict) and names is None and space is None:
            names = tuple(centers)
        if names is None and space is None:
            width = np.shape(centers)[-1] if np.ndim(centers) == 2 else 0
            names = tuple(f"p{i}" for i in range(width))
        self.names = space.names if space is not None else tuple(names)
        c, _ = as_param_array(centers, self.names, where="centers")
        if c.shape[0] < 1:
            raise FerlDimension("a partition needs at least one centre")
        self.centers = c
        self.q = _check_q(q)
        self.space = space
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
        """Points (dict or (N, d) array) in the clustering's coordinates, (N, d)."""
        arr, _ = as_param_array(psi, self.names, where="parameters psi")
        if self.space is None:
            return arr
        return (arr - self.space.low) / (self.space.high - self.space.low)

    @property
    def normalized_centers(self):
        """Centres in the clustering's (normalised) coordinates, (K, d)."""
        return self.normalize(self.centers)

    def sqdist(self, psi):
        """Squared distances (N, K) of parameters to the centres (normalised axes)."""
        return _sqdist(self.normalize(psi), self.normalized_centers)

    def memberships(self, psi):
        """Memberships of new plants (eq. fc1), (N, K), rows sum to 1.

        Parameters
        ----------
        psi : dict or array_like, (d,) or (N, d)
            Parameters, columns in :attr:`names` order.  Points outside the
            space are valid (memberships stay in [0, 1]).
        """
        return memberships(self.sqdist(psi), self.q)

    def nearest(self, psi):
        """Index (N,) of the nearest centre (normalised axes)."""
        return np.argmin(self.sqdist(psi), axis=1)

    def center_dict(self, i):
        """Centre ``i`` as ``{name: value}``."""
        return {n: float(v) for n, v in zip(self.names, self.centers[i])}

    def to_dict(self):
        """JSON-ready description (centres, q, names, bounds)."""
        return {"names": list(self.names), "centers": self.centers.tolist(), "q": self.q,
                "bounds": None if self.space is None else
                {n: list(b) for n, b in self.space.bounds.items()}}

    @classmethod
    def from_dict(cls, d):
        """Inverse of :meth:`to_dict`."""
        space = None if d.get("bounds") is None else ParameterSpace(**d["bounds"])
        return cls(d["centers"], q=d.get("q", 2.0), space=space, names=d["names"])

    def __repr__(self):
        return (f"FuzzyPartition(K={self.n_clusters}, names={self.names}, q={self.q:g}, "
                f"normalised={self.space is not None})")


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
        u_new = memberships(d2, q)
        diff = u_new - u
        step = np.sqrt(np.einsum("ij,ij->", diff, diff))   # Frobenius norm, no BLAS
        u = u_new
        if step < tol:
            return c, u, hist, it, True
    return c, u, hist, max_iter, False


def fcm(samples, n_clusters, q=2.0, space=None, tol=1e-5, max_iter=1000, seed=None,
        n_init=5, init=None, names=None, **kwargs):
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
    seed : int, optional
        Seed of the initialisations.
    n_init : int, optional
        Number of k-means++ initialisations; the fit with the lowest
        :math:`J_q` and no collapsed centres is kept.
    init : array_like, shape (M, K), optional
        Initial memberships (one run, ``n_init`` ignored), e.g. to compare
        with another implementation.
    names : sequence of str, optional
        Parameter names when no space is given.

    Returns
    -------
    FuzzyPartition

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
    x, _ = as_param_array(samples, names, where="samples")
    m = x.shape[0]
    k = positive_int(n_clusters, "n_clusters", 2)
    if k > m:
        raise FerlValueError(f"n_clusters must be <= the number of samples {m}, got {k}")
    q = _check_q(q)
    tol = positive(tol, "tol")
    max_iter = positive_int(max_iter, "max_iter")
    n_init = positive_int(n_init, "n_init")
    z = x if space is None else (x - space.low) / (space.high - space.low)
    if len(np.unique(z, axis=0)) < k:
        raise FerlValueError(f"n_clusters = {k} exceeds the {len(np.unique(z, axis=0))} "
                             f"distinct samples")
    if init is not None:
        u0 = finite_array(init, "init")
        if u0.shape != (m, k) or np.any(u0 < 0):
            raise FerlDimension(f"init must be non-negative memberships of shape ({m}, {k}), "
                                f"got {_show(u0)} of shape {u0.shape}")
        starts = [u0 / u0.sum(axis=1, keepdims=True)]
    else:
        rng = np.random.default_rng(seed)
        starts = [memberships(_sqdist(z, _kmeanspp(z, k, rng)), q) for _ in range(n_init)]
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
    centers = c if space is None else space.low + c * (space.high - space.low)
    part = FuzzyPartition(centers, q=q, space=space, names=names, train_memberships=u,
                          history=hist, n_iter=it, converged=conv)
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
