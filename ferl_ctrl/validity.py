"""Where each local policy is known to work: a validity map from validation rollouts.

Beyond the paper.  Fuzzy memberships weight a policy by how close its centre
is to the plant, not by whether it works there, and a blend of policies can
fail where each of them alone would succeed.  A :class:`~ferl_ctrl.ValidityMap` records,
for *validation* plants drawn from the parameter space (never the test
plants), the final offset of every policy of a bank run alone on the task
(:func:`~ferl_ctrl.build_validity_map`: one batched rollout per policy).  For parameters
:math:`\\psi` it then chooses the policy with the most successes among the
:math:`k` validation plants nearest :math:`\\psi` (in the space's normalised
coordinates), ties going to the smaller mean offset over those plants, and
:class:`~ferl_ctrl.ValidatedEnsemble` applies that policy alone: a switched gain
schedule whose switching surface is learned from rollouts instead of drawn by
the cluster geometry.  The map is a static
function of :math:`\\psi`, so the ensemble stays a static map of the state
for fixed parameters (scheduled on RLS estimates, it switches as they move).

:math:`k` is chosen by leave-one-out on the validation plants
(:meth:`ferl_ctrl.ValidityMap.select_k`: each plant's choice made from its :math:`k`
nearest *other* plants), the largest :math:`k` on a tie.  The map is valid for
the task it was built on (start state, horizon, torque limit, tolerance):
another task needs another map.

Nearest-neighbour queries use :class:`scipy.spatial.cKDTree` (a k-d tree;
thousands of queries per call cost microseconds each).

Examples
--------
Two policies, one succeeding on the light half of the space, one on the heavy
half:

>>> import numpy as np, ferl_ctrl as fc
>>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
>>> plants = np.column_stack([np.full(8, 7.0), [0.6, 0.8, 1.0, 1.2, 1.8, 2.0, 2.2, 2.4]])
>>> heavy = plants[:, 1] > 1.5
>>> offsets = np.column_stack([np.where(heavy, 1.0, 0.01), np.where(heavy, 0.02, 2.0)])
>>> vmap = fc.ValidityMap(plants, offsets, space, k=1)
>>> vmap.choose(np.array([[7.0, 0.7], [7.0, 2.3]])).tolist()
[0, 1]
>>> vmap.loo_failure()
0.0
"""

import numpy as np

from .checks import _show, finite_array, positive, positive_int
from .ensemble import FUSIONS, FuzzyEnsemble
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .params import ParameterSpace, as_param_array

__all__ = ["ValidityMap", "ValidatedEnsemble", "build_validity_map", "check_validity_map",
           "K_CANDIDATES", "N_VALIDITY", "VALIDITY_SEED"]

K_CANDIDATES = (1, 2, 3, 5, 7, 10, 20)
"""Neighbour counts :meth:`ferl_ctrl.ValidityMap.select_k` tries by default."""

N_VALIDITY = 2000
"""Default number of validation plants of :func:`~ferl_ctrl.build_validity_map` (uniform)."""

VALIDITY_SEED = 7061
"""Default seed of those plants (distinct from every test seed of the project)."""

FORMAT = "ferl-validity-1"


class ValidityMap:
    """Which policy of a bank to apply at each plant, from validation rollouts.

    Parameters
    ----------
    plants : array_like, shape (N, d)
        Validation plants in physical units, columns ``space.names``.
    offsets : array_like, shape (N, K)
        Final offset of each of the K policies alone on each plant (the
        task's :meth:`~ferl_ctrl.rl.Task.final_offset`; ``inf`` where the
        rollout diverged).  Success is ``offset <= tol``.
    space : ParameterSpace
        Normalises the axes of the nearest-neighbour search.
    tol : float, optional
        Success tolerance (the task's ``success_tol``).
    k : int, optional
        Validation plants consulted per query (``1 <= k <= N``).

    Attributes
    ----------
    loo : dict or None
        ``{k: leave-one-out failure}`` of the last :meth:`select_k`.

    Examples
    --------
    Offsets of two policies on four plants (the first fails on the heavy two);
    each query gets the policy that succeeds at its two nearest plants, and the
    map round-trips through its JSON dict:

    >>> import numpy as np, ferl_ctrl as fc
    >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    >>> plants = [[7.0, 0.6], [7.0, 0.9], [7.0, 2.1], [7.0, 2.4]]
    >>> offsets = [[0.01, 0.05], [0.02, 0.04], [3.0, 0.03], [np.inf, 0.02]]
    >>> vmap = ValidityMap(plants, offsets, space, k=2)
    >>> vmap.failure_of_each().tolist(), vmap.choose({"l": [7.0, 7.0], "m": [0.7, 2.3]})
    ([0.5, 0.0], array([0, 1]))
    >>> ValidityMap.from_dict(vmap.to_dict()).weights([[7.0, 2.3]])
    array([[0., 1.]])
    """

    def __init__(self, plants, offsets, space, tol=0.1, k=3):
        if not isinstance(space, ParameterSpace):
            raise FerlArgument(f"space must be a ParameterSpace, got {type(space).__name__}")
        plants = finite_array(plants, "plants")
        if plants.ndim != 2 or plants.shape[1] != space.dim or plants.shape[0] == 0:
            raise FerlDimension(f"plants must be (N, {space.dim}) with N >= 1 (columns "
                                f"{list(space.names)}), got shape {plants.shape}")
        try:
            off = np.array(offsets, dtype=float)
        except (TypeError, ValueError):
            raise FerlArgument(f"offsets must be a numeric (N, K) array, got "
                               f"{_show(offsets)}") from None
        if off.ndim != 2 or off.shape[0] != plants.shape[0] or off.shape[1] == 0:
            raise FerlDimension(f"offsets must be ({plants.shape[0]}, K) with K >= 1, one row "
                                f"per plant, got shape {off.shape}")
        if np.isnan(off).any() or (off < 0).any():
            raise FerlValueError(f"offsets must be >= 0 (inf for a diverged rollout), got "
                                 f"{_show(off[np.isnan(off) | (off < 0)][:5])}")
        self.space = space
        self.plants = plants
        self.offsets = off
        self.tol = positive(tol, "tol")
        self.k = self._check_k(k)
        self.loo = None
        from scipy.spatial import cKDTree

        self._tree = cKDTree(space._unit(plants))
        self._success = off <= self.tol
        self._clipped = np.minimum(off, np.pi)     # a diverged rollout counts as pi

    @property
    def n_plants(self):
        """Validation plants N."""
        return self.plants.shape[0]

    @property
    def n_policies(self):
        """Policies K."""
        return self.offsets.shape[1]

    @property
    def names(self):
        """Parameter names (columns of ``plants``)."""
        return self.space.names

    def _check_k(self, k):
        k = positive_int(k, "k")
        if k > self.n_plants:
            raise FerlValueError(f"k must be at most the {self.n_plants} validation plants, "
                                 f"got {k}")
        return k

    def _neighbours(self, arr, k, skip_self=False):
        z = self.space._unit(arr)
        _, idx = self._tree.query(z, k=k + int(skip_self))
        idx = np.asarray(idx).reshape(z.shape[0], -1)
        return idx[:, 1:] if skip_self else idx

    def _pick(self, idx):
        votes = self._success[idx].sum(axis=1)                 # (Nq, K)
        mean = self._clipped[idx].mean(axis=1)                 # (Nq, K), <= pi
        return np.argmax(votes - mean / (np.pi + 1.0), axis=1)  # ties: smaller mean offset

    def choose(self, psi):
        """Index of the policy to apply at each plant, shape (N,).

        Parameters
        ----------
        psi : dict or array_like (N, d)
            Parameters (arrays in ``names`` order).
        """
        return self._choose(as_param_array(psi, self.names, "psi")[0])

    def _choose(self, arr):
        """:meth:`choose` of checked parameters (N, d) in ``names`` order."""
        return self._pick(self._neighbours(arr, self.k))

    def weights(self, psi):
        """One-hot weights (N, K) of :meth:`choose` (the ensemble's fusion weights)."""
        ch = self.choose(psi)
        w = np.zeros((ch.size, self.n_policies))
        w[np.arange(ch.size), ch] = 1.0
        return w

    def loo_failure(self, k=None):
        """Leave-one-out failure on the validation plants.

        Each plant's policy is chosen from its ``k`` nearest other plants
        (default ``self.k``); the failure is the fraction of plants where the
        chosen policy fails.
        """
        k = self.k if k is None else positive_int(k, "k")
        if k >= self.n_plants:
            raise FerlValueError(f"leave-one-out needs k < {self.n_plants} plants, got {k}")
        ch = self._pick(self._neighbours(self.plants, k, skip_self=True))
        return float(1.0 - self._success[np.arange(self.n_plants), ch].mean())

    def select_k(self, candidates=K_CANDIDATES):
        """Set ``k`` to the candidate of least leave-one-out failure (largest on a tie).

        Returns
        -------
        ValidityMap
            ``self``, with ``k`` and ``loo`` set.
        """
        ks = sorted({positive_int(k, "candidate k") for k in np.atleast_1d(candidates)})
        ks = [k for k in ks if k < self.n_plants]
        if not ks:
            raise FerlValueError(f"no candidate k below the {self.n_plants} validation "
                                 f"plants in {_show(candidates)}")
        self.loo = {k: self.loo_failure(k) for k in ks}
        best = min(self.loo.values())
        self.k = max(k for k, v in self.loo.items() if v == best)
        return self

    def failure_of_each(self):
        """Failure (K,) of each policy alone on the validation plants."""
        return 1.0 - self._success.mean(axis=0)

    def to_dict(self):
        """JSON-ready dict (``inf`` offsets as None); :meth:`from_dict` reads it."""
        off = np.where(np.isfinite(self.offsets), self.offsets, np.nan)
        return {"format": FORMAT, "names": list(self.names), "bounds": {
                    n: [float(a), float(b)] for n, (a, b) in self.space.bounds.items()},
                "tol": self.tol, "k": self.k,
                "loo": None if self.loo is None else {str(k): v for k, v in self.loo.items()},
                "plants": self.plants.tolist(),
                "offsets": [[None if np.isnan(v) else float(v) for v in row] for row in off]}

    @classmethod
    def from_dict(cls, data, space=None):
        """The map of a :meth:`to_dict` dict (plain data: nothing is executed).

        Every field is checked (types, a rectangular numeric ``offsets`` table,
        ``loo`` a ``{k: share}`` object, ``names`` matching ``bounds``); a
        malformed field raises a typed error naming it.

        Parameters
        ----------
        data : dict
        space : ParameterSpace, optional
            The space the map must be over (a bank's partition's): the stored
            names must be its names in its order and the bounds its bounds,
            else :class:`~ferl_ctrl.FerlValueError` (a relabelled or swapped
            map would choose policies for other plants).

        Raises
        ------
        FerlValueError
            A malformed field, or names and bounds other than ``space``'s.
        """
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            got = data.get("format") if isinstance(data, dict) else data
            raise FerlValueError(f"not a validity map (format {FORMAT!r}): got {_show(got)}")
        missing = [key for key in ("names", "bounds", "tol", "k", "plants", "offsets")
                   if key not in data]
        if missing:
            raise FerlValueError(f"malformed validity map: missing keys {missing} (a map holds "
                                 f"format, names, bounds, tol, k, loo, plants, offsets)")
        names, bounds = data["names"], data["bounds"]
        if not isinstance(names, list) or not names or \
                not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
            raise FerlValueError(f"validity map 'names' must be a list of distinct parameter "
                                 f"names, got {_show(names)}")
        if not isinstance(bounds, dict) or sorted(bounds) != sorted(names):
            got = sorted(bounds) if isinstance(bounds, dict) else _show(bounds)
            raise FerlValueError(f"validity map 'bounds' must be an object with the keys "
                                 f"{names} ('names'), got {got}")
        box = {}
        for n in names:
            b = bounds[n]
            if not isinstance(b, list) or len(b) != 2 or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in b):
                raise FerlValueError(f"validity map 'bounds'[{n!r}] must be [low, high] "
                                     f"numbers, got {_show(b)}")
            box[n] = (float(b[0]), float(b[1]))
        if space is not None:
            if list(space.names) != names:
                raise FerlValueError(
                    f"validity map names {names} are not the partition's parameters "
                    f"{list(space.names)} in that order; the map was built for another space")
            other = {n: box[n] for n in names
                     if not np.allclose(box[n], space.bounds[n], rtol=1e-9, atol=0.0)}
            if other:
                raise FerlValueError(
                    f"validity map bounds {other} differ from the partition's "
                    f"{ {n: tuple(space.bounds[n]) for n in other} }; the map was built for "
                    f"another parameter box")
        for key, kinds in (("tol", (int, float)), ("k", (int,))):
            v = data[key]
            if not isinstance(v, kinds) or isinstance(v, bool):
                raise FerlValueError(f"validity map {key!r} must be "
                                     f"{'a number' if key == 'tol' else 'an int'}, got "
                                     f"{_show(v)}")
        plants, offsets = data["plants"], data["offsets"]
        for key, rows, allow_none in (("plants", plants, False), ("offsets", offsets, True)):
            if not isinstance(rows, list) or not rows:
                raise FerlValueError(f"validity map {key!r} must be a non-empty list of rows, "
                                     f"got {_show(rows)}")
            width = None
            for r, row in enumerate(rows):
                if not isinstance(row, list) or not all(
                        (v is None and allow_none) or
                        (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in row):
                    what = "numbers or null (a diverged rollout)" if allow_none else "numbers"
                    raise FerlValueError(f"validity map {key!r} row {r} must be a list of "
                                         f"{what}, got {_show(row)}")
                if width is None:
                    width = len(row)
                elif len(row) != width:
                    raise FerlValueError(f"validity map {key!r} is ragged: row {r} has "
                                         f"{len(row)} values, row 0 has {width}")
        off = np.array([[np.inf if v is None else v for v in row] for row in offsets],
                       dtype=float)
        try:
            space_ = ParameterSpace(**box)
        except (FerlValueError, FerlArgument, FerlDimension) as err:
            raise FerlValueError(f"validity map 'bounds' are not a parameter space: "
                                 f"{err}") from None
        try:
            vmap = cls(plants, off, space_ if space is None else space, tol=data["tol"],
                       k=data["k"])
        except (FerlValueError, FerlArgument, FerlDimension) as err:
            raise FerlValueError(f"malformed validity map: {err}") from None
        loo = data.get("loo")
        if loo is not None:
            if not isinstance(loo, dict):
                raise FerlValueError(f"validity map 'loo' must be null or an object "
                                     f"{{k: leave-one-out failure}}, got {_show(loo)}")
            parsed = {}
            for key, v in loo.items():
                if not key.isdigit() or int(key) < 1 or not isinstance(v, (int, float)) or \
                        isinstance(v, bool) or not 0.0 <= v <= 1.0:
                    raise FerlValueError(f"validity map 'loo' entries must be k >= 1 -> a "
                                         f"share in [0, 1], got {key!r}: {_show(v)}")
                parsed[int(key)] = float(v)
            vmap.loo = parsed
        return vmap

    def __repr__(self):
        """Two lines: plants, policies, neighbours and tolerance; the parameter box."""
        from .checks import _box_text

        return (f"ValidityMap(N={self.n_plants}, K={self.n_policies}, k={self.k}, "
                f"tol={self.tol:g})\n  box: {_box_text(self.space.bounds)}")


def check_validity_map(validity, n_policies):
    """``validity`` itself if it is a :class:`~ferl_ctrl.ValidityMap` of ``n_policies`` policies.

    Raises
    ------
    FerlArgument
        Not a ValidityMap.
    FerlDimension
        Another number of policies.
    """
    if not isinstance(validity, ValidityMap):
        raise FerlArgument(f"validity must be a ValidityMap, got {type(validity).__name__}")
    if validity.n_policies != n_policies:
        raise FerlDimension(f"the validity map has {validity.n_policies} policies, the bank "
                            f"{n_policies}; they must match one to one")
    return validity


class ValidatedEnsemble(FuzzyEnsemble):
    """The policy a validity map chooses at each plant, alone.

    Beyond the paper: a :class:`~ferl_ctrl.FuzzyEnsemble` whose weights
    (``fusion="validated"``) are one-hot on :meth:`ValidityMap.choose`.

    Parameters
    ----------
    bank, partition, **kwargs
        As for :class:`~ferl_ctrl.FuzzyEnsemble` (``agreement_tol``, ...),
        less ``fusion``.
    validity : ValidityMap
        Which policy works where (:func:`build_validity_map`); one column
        per policy of ``bank``, the partition's parameter names.

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    >>> part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space)
    >>> bank = fc.PolicyBank([fc.LinearPolicy([[100.0, 0.0]]), fc.LinearPolicy([[300.0, 0.0]])])
    >>> vmap = fc.ValidityMap([[7.0, 0.6], [7.0, 2.4]], [[0.01, 1.0], [2.0, 0.02]], space, k=1)
    >>> fc.ValidatedEnsemble(bank, part, vmap).act(np.array([[0.1, 0.0]]), [7.0, 2.2])
    array([[-30.]])
    """

    FUSIONS = FUSIONS + ("validated",)

    def __init__(self, bank, partition, validity, **kwargs):
        super().__init__(bank, partition, fusion="validated", **kwargs)
        self.validity = check_validity_map(validity, len(self.bank))
        names = self.partition.names
        if sorted(validity.names) != sorted(names):
            raise FerlDimension(f"the validity map's parameters {list(validity.names)} must "
                                f"be the partition's {list(names)}")
        self._vperm = np.array([names.index(n) for n in validity.names])

    def _fusion_weights(self, psi, fusion):
        if fusion == "validated":
            return self.validity.weights(psi[:, self._vperm])
        return super()._fusion_weights(psi, fusion)


def _start_states(task, x0, n, rng):
    """Start states (n, n_x) of the validation rollouts (see :func:`build_validity_map`)."""
    from .checks import batch

    n_x = task.plant.n_states
    if x0 is None:
        x0 = getattr(task, "sample_x0", None) or task.x0
    if callable(x0):
        out = x0(n, rng)
        xb, _ = batch(out, n_x, "x0(n, rng)")
        if xb.shape[0] != n:
            raise FerlDimension(f"x0(n, rng) must return ({n}, {n_x}) start states, got shape "
                                f"{np.shape(out)}")
        return xb
    xb, _ = batch(x0, n_x, "x0")
    if xb.shape[0] not in (1, n):
        raise FerlDimension(f"x0 must be one start state ({n_x},) or one per plant ({n}, "
                            f"{n_x}), got shape {np.shape(x0)}")
    return np.repeat(xb, n, axis=0) if xb.shape[0] == 1 else xb


def _factor_grid(psi_factors, d):
    """Scalings (M, d) of the true plant: every combination of 1 and 1/f per parameter."""
    if psi_factors is None:
        return np.ones((1, d))
    f = finite_array(psi_factors, "psi_factors").reshape(-1)
    if f.size == 0 or np.any(f <= 0):
        raise FerlValueError(f"psi_factors must be positive factors (estimate / true "
                             f"parameter, e.g. (0.9, 1.1)), got {_show(psi_factors)}")
    levels = np.unique(np.concatenate([[1.0], 1.0 / f]))
    grids = np.meshgrid(*[levels] * d, indexing="ij")
    return np.stack([g.reshape(-1) for g in grids], axis=1)


def build_validity_map(task, bank, plants=N_VALIDITY, space=None, seed=VALIDITY_SEED,
                       k="loo", candidates=K_CANDIDATES, x0=None, psi_factors=None):
    """Run every policy of ``bank`` alone on validation plants; return their map.

    Parameters
    ----------
    task : ferl_ctrl.rl.Task
        Start state, horizon, plant and success test (its ``success_tol`` is
        the map's ``tol``).
    bank : PolicyBank or sequence of Policy
        The policies, in the ensemble's order.
    plants : int or array_like (N, d), optional
        Validation plants, or how many to draw uniformly from ``space``
        (seeded with ``seed``).  Never the plants a result is reported on.
    space : ParameterSpace, optional
        ``task.plant.default_space`` by default.
    seed : int, optional
        Seed of the drawn plants.
    k : int or "loo", optional
        Neighbours per query, or chosen by leave-one-out over ``candidates``.
    candidates : sequence of int, optional
    x0 : None, array_like or callable, optional
        Start states of the validation rollouts: None, the task's own (its
        start-state distribution ``task.sample_x0(n, rng)`` when it has one,
        else ``task.x0``); one state (n_x,) or one per plant (N, n_x); or a
        sampler ``x0(n, rng) -> (n, n_x)``, drawn with a generator seeded from
        ``seed``.  Every policy (and every perturbed plant) starts from the
        same states.
    psi_factors : sequence of float, optional
        The scheduling error to tolerate, as factors estimate / true
        parameter (e.g. ``(0.9, 1.1)``: an estimator 10 % off).  A policy
        then counts as working at a validation point :math:`\\psi_i` only if it
        works on every plant that could be behind that estimate,
        :math:`\\psi_i \\oslash f` for every combination ``f`` of 1 and the
        factors, one per parameter (:math:`3^d` plants for two factors); the
        map's offset there is the worst of them.  None: exact parameters.

    Returns
    -------
    ValidityMap

    Notes
    -----
    One batched :func:`ferl_ctrl.rollout` per policy (an offline loop over
    the K policies, each over all N plants at once).  Offsets are rounded to
    1e-6 rad, as :meth:`ferl_ctrl.ValidityMap.to_dict` stores them, so a saved and
    reloaded map chooses exactly as the built one.

    Examples
    --------
    Two model-based swing-ups, one designed for a light and one for a heavy
    pendulum, on 40 validation plants: alone they fail on 65 % and 25 % of
    them; the map gives each plant the one that works near it.

    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> law = fc.EnergySwingUp(u_max=50.0)
    >>> light, heavy = (fc.CallablePolicy(
    ...     lambda x, p=p: law(x, np.tile(p, (len(x), 1))), 1, u_max=50.0)
    ...     for p in ([7.0, 1.0], [7.0, 2.2]))
    >>> vmap = build_validity_map(pendulum.swingup_task(u_max=50.0), [light, heavy],
    ...                           plants=40, candidates=(1, 3, 5))
    >>> vmap.failure_of_each().round(2).tolist(), vmap.k
    ([0.65, 0.25], 3)
    >>> vmap.choose(np.array([[7.0, 0.7], [7.0, 2.4]])).tolist()
    [0, 1]
    """
    from .bank import PolicyBank
    from .rl.task import Task
    from .sim import rollout

    if not isinstance(task, Task):
        raise FerlArgument(f"task must be a ferl_ctrl.rl.Task, got {type(task).__name__}")
    if not isinstance(bank, PolicyBank):
        bank = PolicyBank(list(bank))
    space = space or task.plant.default_space
    if not isinstance(space, ParameterSpace):
        raise FerlArgument(f"space must be a ParameterSpace, got {type(space).__name__}")
    if isinstance(plants, (int, np.integer)) and not isinstance(plants, bool):
        plants = space.sample(positive_int(plants, "plants"), seed=np.random.SeedSequence(seed))
    else:
        plants = as_param_array(plants, space.names, "plants")[0]
    names = task.plant.param_names
    if sorted(names) != sorted(space.names):
        raise FerlValueError(f"the space's names {list(space.names)} must be the plant's "
                             f"parameters {list(names)}")
    psi = plants[:, [space.names.index(n) for n in names]]       # the plant's column order
    n = plants.shape[0]
    starts = _start_states(task, x0, n, np.random.default_rng(np.random.SeedSequence(
        [int(seed), 0x5A27])))
    scales = _factor_grid(psi_factors, psi.shape[1])
    offsets = np.full((n, len(bank)), -np.inf)
    for j, pol in enumerate(bank):
        for f in scales:
            res = rollout(task.plant, lambda x, p, pol=pol: pol(x), psi * f, starts, task.steps)
            offsets[:, j] = np.maximum(offsets[:, j], task.final_offset(res.states))
    offsets = np.where(np.isfinite(offsets), np.round(offsets, 6), np.inf)   # as stored
    vmap = ValidityMap(plants, offsets, space, tol=task.success_tol,
                       k=1 if k == "loo" else k)
    if isinstance(k, str):
        if k != "loo":
            raise FerlValueError(f"k must be a positive int or 'loo', got {k!r}")
        vmap.select_k(candidates)
    return vmap
