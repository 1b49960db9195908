"""Plants of a fuzzy cell: where each local policy is validated and trained.

The *cell* of centre :math:`k` is the set of plants of the parameter space
whose largest membership is :math:`\\mu_k` -- for fuzzy c-means memberships
that is the nearest centre in the partition's coordinates (a Voronoi cell), so
:func:`cell_index` is :meth:`ferl_ctrl.FuzzyPartition.nearest`.  :func:`sample_cells`
draws plants uniformly from each cell by rejection from the box (seeded, in
batches, so a small cell of a large K costs a few vectorised draws, not a
Python loop per plant).

These plants are *validation* plants: they are drawn at random from the
space, so they never coincide with the paper's test grid, and their seed is
separate from any test sample's.

Examples
--------
>>> import ferl_ctrl as fc
>>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
>>> part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space)
>>> plants = sample_cells(part, 4, seed=0)
>>> plants.shape
(2, 4, 2)
>>> bool((part.nearest(plants[1]) == 1).all())
True
"""

import numpy as np

from .checks import positive_int
from .exceptions import FerlArgument, FerlValueError
from .params import ParameterSpace

__all__ = ["VALIDATION", "cell_index", "sample_cells", "cell_partition"]

VALIDATION = 64
"""Default number of validation plants drawn from each cell (plus the centre).

64, not 16: with 16 a snapshot's score seldom sees how precisely it holds over
its whole cell (two K = 10 trials: FERL fails 1.3 and 4.8 % of held-out plants at
a 0.05 rad tolerance with 64, 15.3 % with 16; the same at 0.1 rad), for about 40 %
more environment steps (``docs/results/trials-c10-v64``).
"""


def cell_partition(centers, space):
    """A :class:`~ferl_ctrl.FuzzyPartition` over ``centers`` (a partition passes through).

    Parameters
    ----------
    centers : FuzzyPartition or array_like (K, d)
        Centres in physical units, columns ``space.names``.
    space : ParameterSpace
        Normalises the axes when ``centers`` is not a partition.

    Returns
    -------
    FuzzyPartition

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> part = cell_partition([[6.5, 1.0], [7.5, 2.0]], pendulum.default_space())
    >>> part.n_clusters, cell_index(part, [[6.1, 0.6], [7.9, 2.4]]).tolist()
    (2, [0, 1])
    """
    from .fuzzy import FuzzyPartition

    if isinstance(centers, FuzzyPartition):
        return centers
    if not isinstance(space, ParameterSpace):
        raise FerlArgument(f"space must be a ParameterSpace, got {type(space).__name__}")
    return FuzzyPartition(centers, space=space)


def cell_index(partition, psi):
    """The cell (index of the largest membership) of each plant, (N,).

    Parameters
    ----------
    partition : FuzzyPartition
    psi : array_like (N, d) or dict
        Plants, columns ``partition.names``.

    Returns
    -------
    ndarray of int, shape (N,)

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(6), 3, space=space, seed=0)
    >>> cell_index(part, [[6.1, 0.6], [7.9, 2.4]]).tolist()
    [1, 0]
    """
    return partition.nearest(psi)


def sample_cells(partition, n, seed=None, space=None, cells=None, max_draws=2_000_000):
    """Draw ``n`` plants uniformly from each fuzzy cell.

    Parameters
    ----------
    partition : FuzzyPartition
        Defines the cells (largest membership).
    n : int
        Plants per cell.
    seed : int or numpy.random.Generator, optional
    space : ParameterSpace, optional
        The box to draw from (``partition.space`` by default).
    cells : sequence of int, optional
        Only these cells (all by default), in this order.
    max_draws : int, optional
        Give up (typed error) after this many candidate plants: a cell that
        has (almost) no volume inside the box.

    Returns
    -------
    ndarray, shape (len(cells), n, d)
        Physical units, columns ``partition.names``.

    Examples
    --------
    Four plants of each of three cells, each inside its own cell:

    >>> import ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(6), 3, space=space, seed=0)
    >>> plants = sample_cells(part, 4, seed=0)
    >>> plants.shape, cell_index(part, plants.reshape(-1, 2)).reshape(3, 4).tolist()
    ((3, 4, 2), [[0, 0, 0, 0], [1, 1, 1, 1], [2, 2, 2, 2]])
    """
    n = positive_int(n, "n", 1)
    space = space if space is not None else partition.space
    if not isinstance(space, ParameterSpace):
        raise FerlArgument(
            f"sample_cells needs a ParameterSpace (partition.space is None), got {space!r}"
        )
    K = partition.n_clusters
    cells = list(range(K)) if cells is None else [int(c) for c in cells]
    bad = [c for c in cells if not 0 <= c < K]
    if bad:
        raise FerlValueError(f"cells must be in [0, {K}), got {bad}")
    rng = np.random.default_rng(seed)
    got = {c: [] for c in cells}
    count = {c: 0 for c in cells}
    want = set(cells)
    draws = 0
    chunk = max(256, 8 * n * K)
    while any(count[c] < n for c in cells):
        if draws >= max_draws:
            short = {c: count[c] for c in cells if count[c] < n}
            raise FerlValueError(
                f"after {draws} draws, cells {sorted(short)} have only {short} plants of the "
                f"{n} asked: their volume inside the box is (nearly) zero"
            )
        cand = space.sample(chunk, seed=rng)
        idx = cell_index(partition, cand)
        draws += chunk
        for c in want:
            if count[c] < n:
                rows = cand[idx == c][: n - count[c]]
                got[c].append(rows)
                count[c] += len(rows)
    return np.stack([np.concatenate(got[c])[:n] for c in cells])
