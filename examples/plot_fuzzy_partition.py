"""
The fuzzy partition of the parameter space
==========================================

FERL trains one policy per cluster centre of the plant-parameter space and
fuses them with the plant's fuzzy memberships.  This example clusters the
paper's 1600 pendulums (a 40 x 40 grid of the l-m box) with
:func:`ferl_ctrl.fcm`, asks :func:`ferl_ctrl.choose_n_clusters` what the
validity indices say about the number of clusters K, checks that the shipped
``pendulum-c10`` partition is this fit, and draws the memberships that weight
the policies.
"""

import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

plant = pendulum.plant()
space = plant.default_space
psi = space.grid(40)                       # (1600, 2), columns (l, m)

# %%
# How many clusters?
# ------------------
# :func:`~ferl_ctrl.choose_n_clusters` runs :func:`~ferl_ctrl.fcm` for each
# candidate K and scores the fit: the Xie-Beni index (compactness over
# separation, lower is better) and the fuzzy partition coefficient (FPC,
# higher is crisper).  The grid is uniform, so it has no natural clusters:
# the FPC simply prefers the fewest clusters and the Xie-Beni index wanders.
# K is a design choice that trades training cost against how close every
# plant is to a centre; the paper uses K = 10 and K = 30.

candidates = range(2, 13)
best_xb, xb = fc.choose_n_clusters(psi, candidates, index="xie_beni", space=space, seed=0)
best_fpc, fpc = fc.choose_n_clusters(psi, candidates, index="fpc", space=space, seed=0)
print(f"Xie-Beni picks K = {best_xb}, FPC picks K = {best_fpc}")

# %%
# The K = 10 partition
# --------------------
# Distances are measured on axes normalised to [0, 1] (``space=space``), so
# metres and kilograms weigh the same; the centres are reported in physical
# units.  With the same seed the fit is the partition shipped with the
# pretrained bank.

part = fc.fcm(psi, n_clusters=10, q=2.0, space=space, seed=0)
print(part)
print("centres (l, m):\n", part.centers.round(3))
print(f"FPC {part.fpc:.3f}, Xie-Beni {part.xie_beni:.3f}, {part.n_iter} iterations")
shipped = fc.pretrained.load("pendulum-c10").partition
order = [int(np.argmin(np.linalg.norm(shipped.centers - c, axis=1))) for c in part.centers]
print("largest difference to the shipped partition:",
      np.abs(part.centers - shipped.centers[order]).max())

# %%
# Memberships of new plants
# -------------------------
# ``part.memberships(psi)`` is eq. fc1 for any plant, in or outside the box:
# one weight per centre, summing to 1.  The ensemble's action is
# :math:`u = \sum_i \mu_i \pi_i`.  The largest weight shows how fuzzy the
# fusion is: 1 at a centre, about 1/2 on the border of two cells and lower
# where several centres are equally close.

fine = space.grid(120)
mu = part.memberships(fine)
print("memberships of the plant l = 7 m, m = 1.5 kg:",
      part.memberships({"l": 7.0, "m": 1.5}).round(3))
shape = (120, 120)
L, M = fine[:, 0].reshape(shape), fine[:, 1].reshape(shape)

fig, axes = plt.subplots(2, 2, figsize=(10, 8), constrained_layout=True)
axes[0, 0].plot(list(xb), list(xb.values()), "o-", label="Xie-Beni (lower is better)")
axes[0, 0].plot(list(fpc), list(fpc.values()), "s-", label="FPC (higher is crisper)")
axes[0, 0].set(xlabel="number of clusters K", ylabel="validity index",
               title=f"fc.choose_n_clusters, {fc.plotting.grid_label(psi)}")
axes[0, 0].legend(fontsize=8)
units = {"l": "m", "m": "kg"}
fc.plot_partition(part, space.grid(20), ax=axes[0, 1], units=units)
axes[0, 1].get_legend().remove()
axes[0, 1].set_title("K = 10 partition of the 40 x 40 grid: centres (X),\n"
                     "a 20 x 20 grid of plants (o) coloured by their nearest centre",
                     fontsize=9)
k = 6
cs = axes[1, 0].contourf(L, M, mu[:, k].reshape(shape), levels=np.linspace(0, 1, 11))
fig.colorbar(cs, ax=axes[1, 0], label=f"membership $\\mu_{{{k}}}$")
axes[1, 0].plot(*part.centers[k], "rX", ms=10)
axes[1, 0].set(xlabel="l (m)", ylabel="m (kg)",
               title=f"membership of centre {k} ({part.centers[k, 0]:.2f} m, "
                     f"{part.centers[k, 1]:.2f} kg)")
cs = axes[1, 1].contourf(L, M, mu.max(axis=1).reshape(shape), levels=np.linspace(0, 1, 11),
                         cmap="magma")
fig.colorbar(cs, ax=axes[1, 1], label="largest membership")
axes[1, 1].plot(part.centers[:, 0], part.centers[:, 1], "wX", ms=8)
axes[1, 1].set(xlabel="l (m)", ylabel="m (kg)", title="largest membership (1 at a centre)")
