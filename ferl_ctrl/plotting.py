"""Matplotlib figures of ferl_ctrl results.

matplotlib is imported inside each function, so ``import ferl_ctrl`` stays
light.  Each function draws on ``ax`` when given (a new figure otherwise) and
returns the axes.
"""

import numpy as np

from .exceptions import FerlArgument, FerlDimension
from .params import as_param_array

__all__ = ["figure", "grid_label", "pi_ticks", "plot_estimates", "plot_partition"]


def figure(**kwargs):
    """A matplotlib figure that pyplot does not manage, for writing files.

    Drawing and ``savefig`` on it never switch the caller's backend, open a
    window or keep the figure alive in pyplot's list, so a library function
    may write its PNG from inside a notebook or a GUI session.  The experiment
    writers use it.

    Parameters
    ----------
    **kwargs
        Passed to :class:`matplotlib.figure.Figure` (e.g. ``figsize``).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import os, tempfile
    >>> import matplotlib.pyplot as plt
    >>> before = plt.get_fignums()
    >>> fig = figure(figsize=(3, 2))
    >>> ax = fig.subplots()
    >>> _ = ax.plot([0, 1], [1, 0])
    >>> path = os.path.join(tempfile.mkdtemp(), "line.png")
    >>> fig.savefig(path)
    >>> os.path.getsize(path) > 0, plt.get_fignums() == before
    (True, True)
    """
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def grid_label(psi):
    """How a set of plants is laid out, for figure titles: ``"20 x 20 grid"``.

    Parameters
    ----------
    psi : array_like, shape (M, d)
        Plant parameters, one row per plant.

    Returns
    -------
    str
        ``"n1 x n2 x ... grid"`` when the rows are every combination of
        their distinct values per column (as
        :meth:`ferl_ctrl.ParameterSpace.grid` makes them), otherwise
        ``"M plants"``.

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    >>> grid_label(space.grid(20)), grid_label(space.grid(20)[:7])
    ('20 x 20 grid', '7 plants')
    """
    psi = np.asarray(psi, dtype=float)
    psi = psi.reshape(psi.shape[0], -1) if psi.ndim else psi.reshape(1, 1)
    m = psi.shape[0]
    sizes = [np.unique(psi[:, j]).size for j in range(psi.shape[1])]
    if min(sizes) > 1 and int(np.prod(sizes)) == m == np.unique(psi, axis=0).shape[0]:
        return " x ".join(str(n) for n in sizes) + " grid"
    return f"{m} plant" + ("" if m == 1 else "s")


def pi_ticks(ax, axis="y", step=1.0):
    """Ticks at multiples of ``step`` * pi, labelled in pi (for angle axes).

    Plot angles unwrapped (``numpy.unwrap`` along time), so a pendulum that
    goes over the top shows as a continuous curve ending at a multiple of
    2 pi rather than a jump between +pi and -pi; these ticks make those
    multiples readable.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    axis : {"y", "x"}, optional
    step : float, optional
        Tick spacing in units of pi (0.5 gives pi/2 ticks).

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import numpy as np
    >>> fig = figure()
    >>> ax = fig.subplots()
    >>> _ = ax.plot([0, 1, 2], np.unwrap([3.0, -3.1, -2.0]))
    >>> _ = pi_ticks(ax, step=0.5)
    >>> fmt = ax.yaxis.get_major_formatter()
    >>> [fmt(v, None) for v in np.pi * np.array([-2, -0.5, 0, 1, 1.5])]
    ['-2π', '-π/2', '0', 'π', '3π/2']
    """
    from fractions import Fraction

    from matplotlib.ticker import FuncFormatter, MultipleLocator

    if axis not in ("x", "y"):
        raise FerlArgument(f"axis must be 'x' or 'y', got {axis!r}")

    def label(value, _pos):
        f = Fraction(value / np.pi).limit_denominator(12)
        if f == 0:
            return "0"
        num = {1: "", -1: "-"}.get(f.numerator, str(f.numerator))
        return f"{num}π" + ("" if f.denominator == 1 else f"/{f.denominator}")

    target = ax.yaxis if axis == "y" else ax.xaxis
    target.set_major_locator(MultipleLocator(step * np.pi))
    target.set_major_formatter(FuncFormatter(label))
    return ax


def _label(name, units):
    unit = (units or {}).get(name)
    return f"{name} ({unit})" if unit else name


def _axes(ax):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(5, 4))[1]


def plot_partition(partition, samples=None, failed=None, ax=None, axes=None,
                   color_by_cluster=True, units=None):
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
    units : dict, optional
        Unit of each parameter for the axis labels, e.g. ``{"l": "m", "m":
        "kg"}`` gives ``"l (m)"``.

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
    >>> ax = plot_partition(part, psi, failed=psi[:, 1] > 2.3, axes=("m", "l"),
    ...                     units={"l": "m", "m": "kg"})
    >>> ax.get_xlabel(), ax.get_ylabel()
    ('m (kg)', 'l (m)')
    >>> ax.get_title()
    'fuzzy partition, K = 4, q = 2, 8 x 8 grid'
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
            ax.scatter(psi[failed, ix], psi[failed, iy], s=45, marker="*", color="k",
                       label=f"failed ({int(failed.sum())})")
    c = partition.centers
    ax.scatter(c[:, ix], c[:, iy], s=90, marker="X", color="crimson", edgecolors="k",
               linewidths=0.6, label="centres", zorder=3)
    ax.set_xlabel(_label(axes[0], units))
    ax.set_ylabel(_label(axes[1], units))
    where = "" if samples is None else f", {grid_label(psi)}"
    ax.set_title(f"fuzzy partition, K = {partition.n_clusters}, q = {partition.q:g}{where}")
    ax.legend(loc="best", fontsize="small")
    return ax


def _estimate_series(result, i):
    """(time, {name: estimates}) from a rollout, a ct response or a dict."""
    if hasattr(result, "extra") and hasattr(result, "param_names"):
        if "estimates" not in result.extra:
            raise FerlArgument(
                "the RolloutResult carries no estimates (extra['estimates']); roll out an "
                "EstimatorInTheLoop, whose estimates the rollout keeps there"
            )
        est = np.asarray(result.extra["estimates"], dtype=float)[i]
        names = result.extra.get("estimate_names", result.param_names)
        return result.time[:est.shape[0]], {n: est[:, j] for j, n in enumerate(names)}
    if hasattr(result, "output_labels") and hasattr(result, "outputs"):
        labels = list(result.output_labels)
        out = np.atleast_2d(result.outputs)
        series = {lab[:-4]: out[j] for j, lab in enumerate(labels) if lab.endswith("_hat")}
        if not series:
            raise FerlArgument(f"the response has no '<name>_hat' outputs, got {labels}")
        return np.asarray(result.time), series
    if isinstance(result, dict) and "time" in result:
        return np.asarray(result["time"], float), {k: np.asarray(v, float)
                                                   for k, v in result.items() if k != "time"}
    raise FerlArgument(
        "result must be a RolloutResult with extra['estimates'], a ct.TimeResponseData "
        f"with '<name>_hat' outputs, or a dict with 'time'; got {type(result).__name__}"
    )


def plot_estimates(result, truth=None, i=0, axes=None, tol=None, label="estimate",
                   style=None, units=None):
    """Online parameter estimates against the truth (paper's Fig. parameters).

    Parameters
    ----------
    result : RolloutResult, control.TimeResponseData or dict
        A rollout whose ``extra["estimates"]`` is (N, T, d) (a rollout of
        :class:`ferl_ctrl.EstimatorInTheLoop` keeps them there), a response
        with outputs ``l_hat, m_hat`` (the :func:`ferl_ctrl.create_rls_estimator`
        block), or ``{"time": t, "l": ..., "m": ...}``.
    truth : RolloutResult, dict, optional
        True parameters: a rollout (its ``params``), or ``{"time": t, name:
        values}`` / ``{name: values}`` on the estimates' time base; the
        rollout's own ``params`` when ``result`` is one.
    i : int, optional
        Which plant of a batch.
    axes : sequence of matplotlib Axes, optional
        One per parameter (new figure otherwise).
    tol : float, optional
        Shade the band truth * (1 +- tol) (e.g. 0.02).
    label : str, optional
        Legend entry of the estimate.
    style : dict, optional
        Keyword arguments of the estimate's line.
    units : dict, optional
        Unit of each parameter for the axis labels, e.g. ``{"l": "m", "m":
        "kg"}``.

    Returns
    -------
    ndarray of matplotlib.axes.Axes

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import numpy as np
    >>> t = np.arange(5) * 0.05
    >>> axes = plot_estimates({"time": t, "l": [6, 6.5, 7, 7, 7]},
    ...                       {"time": t, "l": np.full(5, 7.0)}, tol=0.02)
    >>> [ax.get_ylabel() for ax in axes]
    ['l']

    Drawn twice on the same axes (two estimators), the truth and the band are
    drawn and labelled once:

    >>> axes = plot_estimates({"time": t, "l": [6, 6.5, 7, 7, 7]},
    ...                       {"time": t, "l": np.full(5, 7.0)}, tol=0.02, units={"l": "m"})
    >>> axes = plot_estimates({"time": t, "l": [6, 7, 7, 7, 7]},
    ...                       {"time": t, "l": np.full(5, 7.0)}, axes=axes, label="other")
    >>> axes[0].get_legend_handles_labels()[1], axes[0].get_ylabel()
    (['true', '±2 %', 'estimate', 'other'], 'l (m)')
    """
    time, est = _estimate_series(result, i)
    if truth is None and hasattr(result, "params"):
        truth = result
    tr_time, tr = None, {}
    if truth is not None:
        if hasattr(truth, "params") and hasattr(truth, "param_names"):
            tr_time = truth.time
            tr = {n: truth.params[i, :, j] for j, n in enumerate(truth.param_names)}
        elif isinstance(truth, dict):
            tr_time = np.asarray(truth.get("time", time), float)
            tr = {k: np.asarray(v, float) for k, v in truth.items() if k != "time"}
        else:
            raise FerlArgument(f"truth must be a RolloutResult or a dict, got "
                               f"{type(truth).__name__}")
    names = list(est)
    if axes is None:
        import matplotlib.pyplot as plt

        axes = plt.subplots(len(names), 1, sharex=True, figsize=(6, 2.2 * len(names)),
                            squeeze=False)[1][:, 0]
    axes = np.atleast_1d(axes)
    if axes.shape[0] != len(names):
        raise FerlDimension(f"axes must hold {len(names)} axes ({names}), got {axes.shape[0]}")
    for ax, n in zip(axes, names):
        drawn = ax.get_legend_handles_labels()[1]
        if n in tr and "true" not in drawn:          # once per axes, however many estimates
            ax.step(tr_time, tr[n], where="post", color="k", lw=1.2, label="true")
        if n in tr and tol and not any(lab.startswith("±") for lab in drawn):
            ax.fill_between(tr_time, tr[n] * (1 - tol), tr[n] * (1 + tol), step="post",
                            color="0.85", zorder=0, label=f"±{100 * tol:g} %")
        ax.plot(time, est[n], label=label, **(style or {}))
        if units is not None or not ax.get_ylabel():
            ax.set_ylabel(_label(n, units))
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time (s)")
    return axes
