"""
The failure map: one batched rollout over the parameter space
=============================================================

Where in the parameter box does the shipped ensemble fail to swing the
pendulum up?  :func:`ferl_ctrl.rollout` simulates all plants of a grid in one
call (the policies are evaluated for the whole batch at once), and
:func:`ferl_ctrl.failure_map` arranges the result for ``pcolormesh``.  A
coarse 20 x 20 grid keeps this example to a few seconds; ``ferl reproduce
failures-c10`` runs the paper's 40 x 40 grid.
"""

import time

import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

plant = pendulum.plant(u_max=50.0)
pre = fc.pretrained.load("pendulum-c10")
psi = plant.default_space.grid(20)                 # 400 plants, columns (l, m)

# %%
# Two fusions, 400 plants each
# ----------------------------
# The paper's FERL (memberships + agreement rule) against the nearest
# centre's policy alone.  Each row of ``psi`` is one plant; the controller
# receives the plants' parameters with their states.

maps = {}
for name, kwargs in {"FERL": dict(fusion="fcm", agreement_tol=0.5, agreement_units="range"),
                     "nearest policy": dict(fusion="nearest")}.items():
    ens = fc.FuzzyEnsemble(pre.bank, pre.partition, param_names=plant.param_names, **kwargs)
    t0 = time.perf_counter()
    res = fc.rollout(plant, ens, psi, [np.pi, 0.0], steps=400)
    elapsed = time.perf_counter() - t0
    ok = fc.swingup_success(res)
    maps[name] = (fc.failure_map(ok, psi), fc.swingup_time(res))
    print(f"{name:15s}: {int((~ok).sum())} of {ok.size} plants fail "
          f"({100 * fc.failure_rate(ok):.2f} %), median swing-up time "
          f"{np.median(fc.swingup_time(res)[ok]):.2f} s; {elapsed:.1f} s for the batch")
    print("    swing-up times of the failed plants (s):", fc.swingup_time(res)[~ok])

# %%
# The map
# -------
# Colour: the time from which each pendulum stays upright; black crosses:
# the failures; red X: the centres the policies were trained at.  A failure
# is not always a pendulum that never comes up: the test asks for the last
# 5 s upright, so a swing-up that ends after 15 s fails too (compare the
# swing-up times of the failed plants printed above).  Look at where the
# slow and the failed plants sit relative to the centres.

fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True, constrained_layout=True)
for ax, (name, (fm, t_up)) in zip(axes, maps.items()):
    # each plant's swing-up time on failure_map's grid: [m index, l index]
    grid = np.full(fm["failed"].shape, np.nan)
    grid[np.searchsorted(fm["m"], psi[:, 1]), np.searchsorted(fm["l"], psi[:, 0])] = t_up
    mesh = ax.pcolormesh(fm["l"], fm["m"], np.where(np.isfinite(grid), grid, np.nan),
                         shading="auto", cmap="viridis", vmin=0, vmax=20)
    jj, ii = np.nonzero(fm["failed"])
    ax.plot(fm["l"][ii], fm["m"][jj], "kx", ms=8, mew=2, label="failed", zorder=4)
    ax.plot(*pre.partition.centers.T, "rX", ms=9, mec="k", label="centres")
    ax.set(xlabel="l (m)", title=f"{name}, {fc.plotting.grid_label(psi)}: "
                                 f"{100 * fm['rate']:.2f} % failed ({fm['failed'].sum()} of "
                                 f"{psi.shape[0]})")
axes[0].set_ylabel("m (kg)")
axes[0].legend(loc="upper left", fontsize=8)
fig.colorbar(mesh, ax=axes, label="swing-up time (s)")
