"""The FERL ensemble: fuzzy fusion of K policies.

Its python-control block and the linearised closed loop are
:mod:`ferl_ctrl.ensemble_block`.

Given policies :math:`\\pi_i` trained at the centres :math:`C_i` of a
:class:`~ferl_ctrl.FuzzyPartition`, the action applied to a plant with
parameters :math:`\\psi` is (eq. combo)

.. math::

    u = \\sum_{i=1}^{K} w_i(\\psi)\\, \\pi_i(x)

with the weights chosen by ``fusion``:

* ``"fcm"``: :math:`w_i = \\mu_i(\\psi)`, the memberships of eq. fc1;
* ``"hull"`` (FERLHull): only the vertices of the Delaunay simplex of the
  (normalised) centres that contains :math:`\\psi` take part, their
  memberships renormalised; outside the convex hull of the centres, the
  nearest centre's policy (python-control's gain-scheduling semantics);
* ``"nearest"``: the nearest centre's policy (the paper's baseline).

Beyond the paper, two ensembles: :class:`SwitchedEnsemble` (one fusion inside
a region of the states, another outside), :class:`~ferl_ctrl.ValidatedEnsemble`.

Agreement (paper: "actions compared pairwise; when the difference is below a
threshold the policies qualify; others are discarded"), made exact here:
policies i and j *agree* when :math:`\\max_a |\\pi_{i,a} - \\pi_{j,a}| \\le
\\text{tol}`.  Among the policies with positive weight, the *anchor* is the
one whose agreeing neighbours carry the largest total weight
:math:`s_i = \\sum_j w_j [i \\sim j]` (ties: the larger own weight); the
anchor and the policies agreeing with it are kept, the others dropped, and
the kept weights renormalised.  If no two policies agree, the anchor is the
highest-weight policy alone, i.e. the nearest centre's policy.
"""

import warnings

import numpy as np

from .bank import PRECISIONS, PolicyBank
from .checks import _show, choice, finite_array, no_extra_kwargs, positive
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .fuzzy import FuzzyPartition, _memberships, _rel_sqdist_nearest
from .params import as_param_array
from .policy import Policy

__all__ = ["FuzzyEnsemble", "SwitchedEnsemble"]

FUSIONS = ("fcm", "hull", "nearest")


class _Hull:
    """Delaunay simplices of the normalised centres (intervals when d = 1)."""

    def __init__(self, centers):
        self.centers = centers
        if centers.shape[1] == 1:
            self.order = np.argsort(centers[:, 0])
            self.tri = None
            return
        from scipy.spatial import Delaunay, QhullError

        try:
            self.tri = Delaunay(centers)
        except (QhullError, ValueError) as err:
            raise FerlValueError(
                f"fusion='hull' needs centres spanning the parameter space (at least d + 1 "
                f"not on one hyperplane); Delaunay failed: {str(err).splitlines()[0]}"
            ) from err

    def vertex_mask(self, z):
        """Boolean (N, K) mask of the containing simplex's vertices, and inside (N,)."""
        n, k = z.shape[0], self.centers.shape[0]
        mask = np.zeros((n, k), dtype=bool)
        if self.tri is None:
            c = self.centers[self.order, 0]
            pos = np.searchsorted(c, z[:, 0], side="right")
            inside = (z[:, 0] >= c[0]) & (z[:, 0] <= c[-1])
            lo = np.clip(pos - 1, 0, k - 1)
            hi = np.clip(pos, 0, k - 1)
            rows = np.flatnonzero(inside)
            mask[rows, self.order[lo[rows]]] = True
            mask[rows, self.order[hi[rows]]] = True
            return mask, inside
        simplex = self.tri.find_simplex(z)
        inside = simplex >= 0
        rows = np.flatnonzero(inside)
        verts = self.tri.simplices[simplex[rows]]
        mask[np.repeat(rows, verts.shape[1]), verts.ravel()] = True
        return mask, inside


class FuzzyEnsemble:
    """Fuzzy fusion of a policy bank over a parameter partition.

    Parameters
    ----------
    bank : PolicyBank or sequence of Policy
        One policy per centre, in the partition's centre order.
    partition : FuzzyPartition
        Centres and memberships (eq. fc1).
    fusion : {"fcm", "hull", "nearest"}, optional
        Weighting (see the module doc); ``"fcm"`` is the paper's eq. combo.
    agreement_tol : float or array_like, optional
        Agreement threshold per action; None disables the agreement rule.
    agreement_units : {"action", "range"}, optional
        ``agreement_tol`` in action units, or as a fraction of the action
        range ``2 u_max`` (needs bounded policies).
    renormalize : bool, optional
        Renormalise the kept weights to sum 1 after agreement.
    param_names : sequence of str, optional
        Column order of ``psi`` arrays given to :meth:`act` (``rollout``
        passes ``plant.param_names``); the partition's names by default.
        Dicts are matched by name.
    check_centers : bool, optional
        When every policy's metadata records a ``"center"`` dict, check it
        matches the partition's centre of the same index.
    record : bool, optional
        Append the kept mask (N, K) of every :meth:`act` call to
        ``agreement_log`` (with agreement on), so a rollout shows who
        was dropped and when; :meth:`reset` clears it.
    precision : {"float32", "float64", "bfloat16"}, optional
        Arithmetic of the stacked MLP policies in :meth:`act` (see
        :meth:`PolicyBank.act`): float32 for batched rollouts, float64 exact,
        bfloat16 fastest for thousands of plants on CPUs with AMX.  Blocks
        made by :func:`~ferl_ctrl.create_ensemble_iosystem` always evaluate in float64.
    dt : float, optional
        Sample time (s) the policies were trained at; by default the
        ``"dt"`` their metadata records (:func:`ferl_ctrl.train_policies`
        writes it), None when none does.  Blocks run at it, and a plant
        system sampled at another rate is refused.

    Warns
    -----
    UserWarning
        When scheduled at parameters outside the partition's box
        (:meth:`in_domain`): once until :meth:`reset` (which
        :func:`ferl_ctrl.rollout` calls at the start, and
        :func:`~ferl_ctrl.create_ensemble_iosystem` when it makes a block).

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    >>> part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space)
    >>> bank = fc.PolicyBank([fc.LinearPolicy([[100.0, 0.0]]), fc.LinearPolicy([[300.0, 0.0]])])
    >>> ens = fc.FuzzyEnsemble(bank, part)
    >>> ens.act(np.array([[0.1, 0.0]]), {"l": 7.0, "m": 1.5})     # 0.5 (-10) + 0.5 (-30)
    array([[-20.]])
    """

    FUSIONS = FUSIONS                     # the fusions a class accepts
    _repr_fields = ()                     # a variant's own settings, shown by __repr__

    def __init__(self, bank, partition, fusion="fcm", agreement_tol=None, renormalize=True,
                 agreement_units="action", param_names=None, check_centers=True, record=False,
                 precision="float32", dt=None, **kwargs):
        no_extra_kwargs(kwargs, type(self).__name__)
        self.precision = choice(precision, "precision", PRECISIONS)
        if not isinstance(bank, PolicyBank):
            if isinstance(bank, (list, tuple)) and all(isinstance(p, Policy) for p in bank):
                bank = PolicyBank(bank)
            else:
                raise FerlArgument(f"bank must be a PolicyBank, got {type(bank).__name__}")
        if not isinstance(partition, FuzzyPartition):
            raise FerlArgument(f"partition must be a FuzzyPartition, got "
                               f"{type(partition).__name__}")
        if len(bank) != partition.n_clusters:
            raise FerlDimension(f"the bank has {len(bank)} policies but the partition "
                                f"{partition.n_clusters} centres; they must match one to one")
        self.bank, self.partition = bank, partition
        self.fusion = choice(fusion, "fusion", self.FUSIONS)
        self.renormalize = bool(renormalize)
        self.n_act = bank.n_act
        choice(agreement_units, "agreement_units", ("action", "range"))
        self.agreement_units = agreement_units
        self.agreement_tol = agreement_tol
        self._tol = None
        if agreement_tol is not None:
            tol = finite_array(agreement_tol, "agreement_tol").reshape(-1)
            if np.any(tol < 0) or tol.size not in (1, self.n_act):
                raise FerlValueError(f"agreement_tol must be >= 0, a scalar or one per action "
                                     f"({self.n_act}), got {_show(agreement_tol)}")
            tol = np.broadcast_to(tol, (self.n_act,)).astype(float)
            if agreement_units == "range":
                u_max = bank.u_max.max(axis=0)
                if not np.all(np.isfinite(u_max)):
                    raise FerlValueError("agreement_units='range' needs policies with u_max")
                tol = tol * 2.0 * u_max
            self._tol = tol
        names = partition.names
        param_names = names if param_names is None else param_names
        if isinstance(param_names, (str, bytes)) or not hasattr(param_names, "__iter__"):
            raise FerlArgument(f"param_names must be a sequence of str, got {param_names!r}")
        param_names = tuple(param_names)
        if sorted(param_names) != sorted(names):
            raise FerlDimension(f"param_names {list(param_names)} must be the partition's "
                                f"names {list(names)} in some order")
        self.param_names = param_names
        self._perm = np.array([param_names.index(n) for n in names])   # -> partition order
        if check_centers:
            self._check_centers()
        self._hull = _Hull(partition.normalized_centers) if self.fusion == "hull" else None
        self._cache = {}                  # fusion -> (psi, weights) of its last call
        self._abuf = None
        self.record = bool(record)
        self.agreement_log = []
        self.dt = self._trained_dt(dt)
        """Sample time (s) the policies were trained at, or None when unknown."""
        self._outside_warned = False

    def _trained_dt(self, dt):
        """``dt`` checked, else the one the policies' metadata agree on (or None)."""
        if dt is not None:
            return positive(dt, "dt (the policies' sample time)")
        seen = {float(p.metadata["dt"]) for p in self.bank
                if isinstance(getattr(p, "metadata", None), dict)
                and isinstance(p.metadata.get("dt"), (int, float))}
        if len(seen) > 1:
            raise FerlValueError(f"the policies were trained at different sample times "
                                 f"{sorted(seen)} s (metadata 'dt'); pass dt=... to choose")
        return seen.pop() if seen else None

    # ------------------------------------------------------------------ domain
    def in_domain(self, psi):
        """Whether parameters lie in the partition's box (where the policies were trained).

        Parameters
        ----------
        psi : dict or array_like, (N, d) or (d,)
            As for :meth:`act` (a dict by name, or columns in ``param_names``).

        Returns
        -------
        ndarray of bool, shape (N,)
            True everywhere for a partition without a box (``space=None``).

        Examples
        --------
        >>> import ferl_ctrl as fc
        >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
        >>> ens = fc.FuzzyEnsemble([fc.LinearPolicy([[1.0, 0.0]])] * 2,
        ...                        fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space))
        >>> ens.in_domain([[7.0, 1.0], [9.0, 3.0]])
        array([ True, False])
        """
        return self._inside(self._psi(psi))

    def _inside(self, pv):
        space = self.partition.space
        if space is None:
            return np.ones(pv.shape[0], dtype=bool)
        return np.all((pv >= space.low) & (pv <= space.high), axis=1)

    def _warn_outside(self, pv):
        """One ``UserWarning`` (until :meth:`reset`) for parameters outside the box."""
        if self._outside_warned:
            return
        # python-control probes a block at zero input: psi = 0 is no plant, not a schedule
        out = ~self._inside(pv) & np.any(pv != 0, axis=1)
        if not np.any(out):
            return
        self._outside_warned = True
        space = self.partition.space
        row = dict(zip(self.partition.names, pv[np.flatnonzero(out)[0]].tolist()))
        warnings.warn(
            f"FuzzyEnsemble scheduled outside its partition's box "
            f"{ {n: list(b) for n, b in space.bounds.items()} }: psi = {row} ({int(out.sum())} "
            f"of {len(out)} plants); the policies were trained inside it, so the action there "
            f"is an extrapolation (warned once until reset())", UserWarning, stacklevel=4)

    def reset(self, x0=None, psi0=None):
        """Clear ``agreement_log`` (called by :func:`ferl_ctrl.rollout` at t = 0).

        ``x0`` and ``psi0``, when given, are checked (finite; ``psi0`` in the
        partition's parameters) so that a bad start is refused here rather than
        at the first :meth:`act`.
        """
        if x0 is not None:
            finite_array(x0, "x0")
        if psi0 is not None:
            self._psi(psi0)
        self.agreement_log = []
        self._outside_warned = False

    def _check_centers(self):
        metas = [p.metadata.get("center") for p in self.bank]
        if not all(isinstance(c, dict) for c in metas):
            return
        for i, c in enumerate(metas):
            want = self.partition.center_dict(i)
            try:
                got = [float(c[n]) for n in want] if set(c) == set(want) else None
            except (TypeError, ValueError):
                raise FerlValueError(f"policy {i}'s metadata 'center' must map "
                                     f"{list(want)} to numbers, got {c!r}") from None
            if got is None or not np.allclose(got, list(want.values()), rtol=1e-6):
                raise FerlDimension(f"policy {i} was trained at centre {c} but the partition's "
                                    f"centre {i} is {want}")

    # ------------------------------------------------------------------ weights
    def _psi(self, psi, n=None):
        """User psi checked and as (N, d) in the partition's order (the one place it is)."""
        if psi is None:
            raise FerlArgument("psi (plant parameters) is required by FuzzyEnsemble.act")
        if isinstance(psi, dict):
            arr = as_param_array(psi, self.partition.names, where="psi")[0]
        else:
            arr = as_param_array(psi, self.param_names, where="psi")[0][:, self._perm]
        if n is not None and arr.shape[0] != n:
            if arr.shape[0] != 1:
                raise FerlDimension(f"psi has {arr.shape[0]} rows but the states have {n}")
            arr = np.repeat(arr, n, axis=0)
        return arr

    def weights(self, psi, x=None):
        """Fusion weights (N, K) before agreement, rows sum to 1.

        ``psi`` as for :meth:`act` (a dict, or columns in ``param_names``);
        ``x``, the states, matters only to a :class:`SwitchedEnsemble`
        (without it, the weights of ``fusion``, those inside its region).
        """
        if x is None:
            return self._weights(self._psi(psi))
        xb = finite_array(x, "states")
        if xb.ndim not in (1, 2) or xb.size == 0:
            raise FerlDimension(f"states x must be one state (n_x,) or a batch (N, n_x), got "
                                f"{_show(x)} of shape {xb.shape}")
        xb = xb.reshape(-1, xb.shape[-1])
        return self._schedule(xb, self._psi(psi, xb.shape[0]))

    def _schedule(self, xb, psi):
        """Weights (N, K) from checked states (N, n_x) and parameters (N, d) in the
        partition's order; the variants' one hook (the states matter to switching)."""
        return self._weights(psi)

    def _weights(self, psi, fusion=None):
        """Weights of ``fusion`` (default ``self.fusion``) from checked parameters in
        the partition's names order (the last ``psi`` of each fusion is remembered)."""
        fusion = fusion or self.fusion
        cached_psi, cached_w = self._cache.get(fusion, (None, None))
        if cached_psi is not None and cached_psi.shape == psi.shape and \
                np.array_equal(cached_psi, psi):
            return cached_w
        self._warn_outside(psi)
        w = self._fusion_weights(psi, fusion)
        w.setflags(write=False)
        self._cache[fusion] = (psi.copy(), w)
        return w

    def _fusion_weights(self, psi, fusion):
        """Uncached weights of one fusion of :data:`FUSIONS` (a new array)."""
        part = self.partition
        z = part._unit(psi)       # normalised once; distances finite and exact for far points
        d2, pick = _rel_sqdist_nearest(z, part.normalized_centers)
        if fusion == "fcm":
            return _memberships(d2, part.q)
        w = np.zeros((psi.shape[0], part.n_clusters))
        w[np.arange(len(w)), pick] = 1.0
        if fusion == "hull":
            mask, inside = self._hull.vertex_mask(z)
            mu = _memberships(d2[inside], part.q) * mask[inside]
            tot = mu.sum(axis=1, keepdims=True)
            ok = tot[:, 0] > 0
            rows = np.flatnonzero(inside)[ok]
            w[rows] = mu[ok] / tot[ok]
        return w

    def _agree(self, a, w):
        """Kept mask (N, K) and anchor (N,) from actions a (K, N, n_act), weights (N, K).

        Differences are formed in float32 whatever the evaluation precision,
        so float32, float64 and bfloat16 actions are compared alike.  Plants
        whose K actions all lie within tol of each other are settled by one
        pass (everything agrees: all positive weights kept); only the others
        get the pairwise (K, K) test, in preallocated buffers, with no Python
        loop over plants or policies.
        """
        k, n = a.shape[0], a.shape[1]
        tol = self._tol.astype(np.float32)
        a32 = a.astype(np.float32)
        split = np.any(a32.max(axis=0) - a32.min(axis=0) > tol, axis=1)       # (N,)
        kept = w > 0
        anchor = np.argmax(w, axis=1)
        if n == 1:                                      # python-control's one plant
            return self._agree_one(a32[:, 0, :], w, tol, kept, anchor) if split[0] else \
                (kept, anchor)
        rows = np.flatnonzero(split)
        m = rows.size
        if m == 0:
            return kept, anchor
        if self._abuf is None or self._abuf[0].size < k * k * m:
            self._abuf = (np.empty(k * k * n, np.float32), np.empty(k * k * n, bool))
        d = self._abuf[0][: k * k * m].reshape(k, k, m)
        agree = self._abuf[1][: k * k * m].reshape(k, k, m)
        wt = np.ascontiguousarray(w[rows].T, dtype=np.float32)               # (K, m)
        for j in range(self.n_act):                                         # n_act is tiny
            at = np.ascontiguousarray(a32[:, rows, j])                      # (K, m)
            np.subtract(at[:, None, :], at[None, :, :], out=d)
            np.abs(d, out=d)
            if j == 0:
                np.less_equal(d, tol[0], out=agree)
            else:
                agree &= d <= tol[j]
        np.multiply(agree, wt[None], out=d)
        s_ = d.sum(axis=1)                                                  # (K, m)
        s_[wt <= 0] = -1.0
        top = s_.max(axis=0)
        anc = np.argmax(np.where(s_ >= top * (1 - 1e-6), wt, -1.0), axis=0)
        kept[rows] = agree[anc, :, np.arange(m)] & kept[rows]
        anchor[rows] = anc
        return kept, anchor

    @staticmethod
    def _agree_one(a1, w, tol, kept, anchor):
        """The pairwise test of :meth:`_agree` for one plant, a1 (K, n_act) float32.

        The same arithmetic in the same shapes ((K, K, 1) for the weighted
        sums), so one plant gets bit for bit the batched decision.
        """
        agree = np.all(np.abs(a1[:, None, :] - a1[None, :, :]) <= tol, axis=2)[:, :, None]
        wt = w.T.astype(np.float32)                                          # (K, 1)
        s_ = (agree * wt[None]).sum(axis=1)                                  # (K, 1)
        s_[wt <= 0] = -1.0
        top = s_.max(axis=0)
        anc = int(np.argmax(np.where(s_ >= top * (1 - 1e-6), wt, -1.0), axis=0)[0])
        kept[0] &= agree[anc, :, 0]
        anchor[0] = anc
        return kept, anchor

    def _fuse(self, x, psi, precision=None):
        xb = finite_array(x, "states")
        single = xb.ndim == 1
        xb = xb[None] if single else xb
        if xb.ndim != 2:
            raise FerlDimension(f"states must have shape (N, n_x), got {xb.shape}")
        w = self._schedule(xb, self._psi(psi, xb.shape[0]))
        return (single,) + self._combine(xb, w, precision or self.precision)

    def _combine(self, xb, w, precision):
        """Fused actions from checked states (N, n_x) and weights (N, K)."""
        a = self.bank._act64(xb) if precision == "exact" else self.bank.act(xb, precision)
        kept = anchor = None
        wk = w
        if self._tol is not None:
            kept, anchor = self._agree(a, w)
            if self.record:
                self.agreement_log.append(kept)
            wk = w * kept
            if self.renormalize:
                wk = wk / wk.sum(axis=1, keepdims=True)
        u = np.einsum("nk,kna->na", wk, a)
        return u, w, wk, a, kept, anchor

    def act(self, x, psi):
        """Fused actions (N, n_act) for states x (N, n_x) and parameters psi.

        Parameters
        ----------
        x : array_like, (N, n_x) or (n_x,)
            Plant states (each policy applies its own observation).
        psi : dict or array_like, (N, d) or (d,)
            Plant parameters: a dict by name, or an array with columns in
            ``param_names`` order; one row is used for all states.
        """
        single, u, *_ = self._fuse(x, psi)
        return u[0] if single else u

    __call__ = act

    def explain(self, x, psi):
        """Who took part: weights before/after agreement, kept set, actions.

        Returns
        -------
        dict
            ``weights`` (N, K) before agreement, ``weights_kept`` (N, K) after,
            ``kept`` (N, K) bool, ``dropped`` list of index lists per plant,
            ``anchor`` (N,) or None, ``actions`` (K, N, n_act), ``u`` (N, n_act).
        """
        _, u, w, wk, a, kept, anchor = self._fuse(x, psi)
        kept = w > 0 if kept is None else kept
        dropped = [np.flatnonzero((w[n] > 0) & ~kept[n]).tolist() for n in range(len(w))]
        return {"weights": np.array(w), "weights_kept": np.array(wk), "kept": kept,
                "dropped": dropped, "anchor": anchor, "actions": a, "u": u}

    def jacobian(self, x, psi):
        """du/dx (n_act, n_x) at one state, weights (and kept set) held fixed.

        Each policy's Jacobian by autograd in float64 (central differences for
        policies without a torch form); the kept set is the float64 one.
        """
        x0 = finite_array(x, "state").reshape(-1)
        wk = self._fuse(x0[None], psi, "float64")[3][0]
        return np.einsum("k,kan->an", wk, self.bank.jacobians(x0))

    def act64(self, x, psi):
        """:meth:`act` evaluated in float64 (policies and fusion)."""
        single, u, *_ = self._fuse(x, psi, "exact")
        return u[0] if single else u

    def block_map(self, param_names):
        """The block's float64 map, parameters in ``param_names`` order.

        ``f(x, psi) -> u`` for states (N, n_x) and parameters (N, d) that the
        adapter (:func:`ferl_ctrl.create_controller_iosystem`) has checked;
        the permutation into the partition's order is resolved here, once
        per block.

        Examples
        --------
        >>> import numpy as np, ferl_ctrl as fc
        >>> part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]],
        ...                          space=fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5)))
        >>> ens = fc.FuzzyEnsemble([fc.LinearPolicy([[100.0, 0.0]]),
        ...                         fc.LinearPolicy([[300.0, 0.0]])], part)
        >>> ens.block_map(["m", "l"])(np.array([[0.1, 0.0]]), np.array([[1.5, 7.0]]))
        array([[-20.]])
        """
        perm = np.array([list(param_names).index(n) for n in self.partition.names])
        return lambda xb, pv: self._combine(xb, self._schedule(xb, pv[:, perm]), "exact")[0]

    def __repr__(self):
        """Two or three lines: K and the fusion, the parameter box, the sample time.

        Examples
        --------
        >>> import ferl_ctrl as fc
        >>> pre = fc.pretrained.load("pendulum-c10")
        >>> fc.FuzzyEnsemble(pre.bank, pre.partition, agreement_tol=0.5,
        ...                  agreement_units="range", dt=0.05)
        FuzzyEnsemble(K=10, fusion='fcm', agreement_tol=0.5, names=('l', 'm'))
          box: l in [6, 8], m in [0.5, 2.5]
          dt = 0.05 s
        """
        from .checks import _box_text

        extra = "".join(f", {k}={getattr(self, k)!r}" for k in self._repr_fields)
        lines = [f"{type(self).__name__}(K={len(self.bank)}, fusion={self.fusion!r}{extra}, "
                 f"agreement_tol={self.agreement_tol!r}, names={self.partition.names})"]
        space = self.partition.space
        if space is not None:
            lines.append(f"  box: {_box_text(space.bounds)}")
        else:
            c = np.asarray(self.partition.centers, dtype=float)
            lines.append("  centres: " + _box_text(
                {n: (c[:, j].min(), c[:, j].max()) for j, n in enumerate(self.partition.names)}))
        if self.dt is not None:
            lines.append(f"  dt = {self.dt:g} s")
        return "\n".join(lines)


class SwitchedEnsemble(FuzzyEnsemble):
    """One fusion inside a region of the states, another outside.

    Beyond the paper: the weights of ``fusion`` inside ``region``, those of
    ``fusion_outside`` elsewhere, before the agreement rule; e.g. the nearest
    policy while the pendulum swings up (blended swing-ups, pumping energy
    with different timings, can cancel) and the blend while it balances.

    Parameters
    ----------
    bank, partition, **kwargs
        As for :class:`FuzzyEnsemble` (``fusion``, ``agreement_tol``, ...).
    region : callable
        ``region(x) -> (N,) bool`` of the states (e.g.
        :func:`ferl_ctrl.models.pendulum.near_upright`), pure in ``x`` (no
        time, no memory), so the ensemble stays a static map.
    fusion_outside : {"fcm", "hull", "nearest"}, optional
        The weighting outside ``region``.

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]],
    ...                          space=fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5)))
    >>> bank = fc.PolicyBank([fc.LinearPolicy([[100.0, 0.0]]), fc.LinearPolicy([[300.0, 0.0]])])
    >>> sw = fc.SwitchedEnsemble(bank, part, pendulum.near_upright(0.6))    # nearest far out
    >>> sw.act(np.array([[0.1, 0.0], [2.0, 0.0]]), {"l": 6.6, "m": 1.1})
    array([[ -10.24390244],
           [-200.        ]])
    """

    _repr_fields = ("region", "fusion_outside")

    def __init__(self, bank, partition, region, fusion_outside="nearest", **kwargs):
        super().__init__(bank, partition, **kwargs)
        if not callable(region):
            raise FerlArgument(f"region must be a callable region(x) -> (N,) bool, got "
                               f"{_show(region)}")
        self.region = region
        self.fusion_outside = choice(fusion_outside, "fusion_outside", self.FUSIONS)
        if self.fusion_outside == "hull" and self._hull is None:
            self._hull = _Hull(self.partition.normalized_centers)

    def _schedule(self, xb, psi):
        w = super()._schedule(xb, psi)
        inside = np.asarray(self.region(xb))
        if inside.shape != (xb.shape[0],) or inside.dtype != bool:
            raise FerlDimension(f"region(x) must return a bool array of shape "
                                f"({xb.shape[0]},), got {inside.dtype} {inside.shape}")
        if inside.all():
            return w
        return np.where(inside[:, None], w, self._weights(psi, self.fusion_outside))
