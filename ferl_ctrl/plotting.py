"""Matplotlib figures of ferl_ctrl results.

matplotlib is imported inside each function, so ``import ferl_ctrl`` stays
light.  Each function draws on ``ax`` when given (a new figure otherwise) and
returns the axes.
"""

import numpy as np

from .exceptions import FerlArgument, FerlDimension
from .params import as_param_array

__all__ = ["plot_partition"]


def _axes(ax):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(5, 4))[1]


def plot_partition(partition, samples=None, failed=None, ax=None, axes=None,
                   color_by_cluster=True):
    """Centres as X, plants as o, failed plants marked (paper's Fig. clusters).

    Parameters
    ----------
    partition : FuzzyPartition
    samples : dict or array_like, shape (M, d), optional
        Plant parameters (columns in ``partition.names`` order).
    failed : array_like of bool, shape (M,), optional
        Plants the ensemble failed to control; drawn as o with an asterisk.
    ax : matplotlib.axes.Axes, optional
    axes : (str, str), optional
        The two parameter names on the x and y axes (the first two names by
        default; the paper plots mass against length).
    color_by_cluster : bool, optional
        Colour each plant by its highest-membership cluster.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import ferl_ctrl as fc
    >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    >>> psi = space.grid(8)
    >>> part = fc.fcm(psi, 4, space=space, seed=0)
    >>> ax = plot_partition(part, psi, failed=psi[:, 1] > 2.3, axes=("m", "l"))
    >>> ax.get_xlabel(), ax.get_ylabel()
    ('m', 'l')
    """
    from .fuzzy import FuzzyPartition

    if not isinstance(partition, FuzzyPartition):
        raise FerlArgument(f"partition must be a FuzzyPartition, got {type(partition).__name__}")
    names = partition.names
    axes = tuple(axes) if axes is not None else (names + names)[:2]
    if len(axes) != 2 or any(a not in names for a in axes):
        raise FerlDimension(f"axes must be two of {list(names)}, got {axes!r}")
    ix, iy = names.index(axes[0]), names.index(axes[1])
    ax = _axes(ax)
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab20" if partition.n_clusters > 10 else "tab10")
    if samples is not None:
        psi, _ = as_param_array(samples, names, where="samples")
        colors = cmap(partition.nearest(psi) % cmap.N) if color_by_cluster else "0.4"
        ax.scatter(psi[:, ix], psi[:, iy], s=14, facecolors="none", edgecolors=colors,
                   marker="o", linewidths=0.8, label="plants")
        if failed is not None:
            failed = np.asarray(failed, dtype=bool).reshape(-1)
            if failed.shape != (psi.shape[0],):
                raise FerlDimension(f"failed must have shape ({psi.shape[0]},), got "
                                    f"{failed.shape}")
            ax.scatter(psi[failed, ix], psi[failed, iy], s=18, marker="*", color="k",
                       label=f"failed ({int(failed.sum())})")
    c = partition.centers
    ax.scatter(c[:, ix], c[:, iy], s=90, marker="X", color="crimson", edgecolors="k",
               linewidths=0.6, label="centres", zorder=3)
    ax.set_xlabel(axes[0])
    ax.set_ylabel(axes[1])
    ax.set_title(f"fuzzy partition, K = {partition.n_clusters}, q = {partition.q:g}")
    ax.legend(loc="best", fontsize="small")
    return ax
