"""
Which policy where: the validity map of the shipped bank
========================================================

The fuzzy memberships weight each policy by how close its centre is to the
plant.  A :class:`~ferl_ctrl.ValidityMap` asks instead which policy *works*
there: the shipped ``pendulum-c10`` bank carries one, built from every policy
swinging up 2000 random validation plants alone.  This example draws the
policy the map chooses over the parameter box beside the fuzzy cells (the
nearest centre), shows where the two disagree, and flies both fusions on the
paper's 1600 plants.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

pre = fc.pretrained.load("pendulum-c10")
vmap, part = pre.validity, pre.partition
print(vmap)
print("leave-one-out failure on the validation plants for each k:",
      {k: round(100 * v, 2) for k, v in vmap.loo.items()}, "(%)")
print("each policy alone fails on (% of the validation plants):",
      (100 * vmap.failure_of_each()).round(1))

# %%
# The choice over the box
# -----------------------
# ``vmap.choose(psi)`` is the index of the policy applied at each plant;
# ``part.nearest(psi)`` the fuzzy cell the memberships favour.  Where every
# policy near a plant succeeds, the tie goes to the one that holds closest to
# upright, so one precise, robust policy can cover most of the box, and the
# others take over only where it fails (look at the heavy, long corner).

plant = pendulum.plant(u_max=50.0)
psi = plant.default_space.grid(80)
chosen, cell = vmap.choose(psi), part.nearest(psi)
print(f"the map picks another policy than the nearest centre's on "
      f"{100 * np.mean(chosen != cell):.1f} % of the box")
share = np.bincount(chosen, minlength=len(pre.bank)) / chosen.size
print("share of the box given to each policy (%):", (100 * share).round(1))

where = fc.plotting.grid_label(psi)
l_axis, m_axis = np.unique(psi[:, 0]), np.unique(psi[:, 1])
fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True, constrained_layout=True)
for ax, idx, title in ((axes[0], cell, f"fuzzy cells (nearest centre), {where}"),
                       (axes[1], chosen, f"validity map's choice (k = {vmap.k}), {where}")):
    # space.grid: m varies fastest, so rows of the reshaped index are l
    mesh = ax.pcolormesh(l_axis, m_axis, idx.reshape(l_axis.size, m_axis.size).T,
                         cmap="tab10", vmin=-0.5, vmax=9.5, shading="auto")
    ax.plot(*part.centers.T, "kX", ms=9, mec="w")
    for i, (l, m) in enumerate(part.centers):
        ax.annotate(str(i), (l, m), xytext=(5, 4), textcoords="offset points", fontsize=9,
                    fontweight="bold")
    ax.set(xlabel="l (m)", title=title)
axes[0].set_ylabel("m (kg)")
fig.colorbar(mesh, ax=axes, ticks=range(10), label="policy (centre index)")
out = os.environ.get("FERL_EXAMPLES_OUT", "out/examples")
os.makedirs(out, exist_ok=True)
fig.savefig(os.path.join(out, "validity_map.png"), dpi=110)

# %%
# Both fusions on the paper's grid
# --------------------------------
# The same bank, the same 1600 plants, one batched rollout each.

grid = plant.default_space.grid(40)
for ens in (fc.FuzzyEnsemble(pre.bank, part, agreement_tol=0.5, agreement_units="range"),
            fc.ValidatedEnsemble(pre.bank, part, vmap)):
    fusion = ens.fusion
    ok = fc.swingup_success(fc.rollout(plant, ens, grid, [np.pi, 0.0], steps=400))
    print(f"fusion={fusion!r:12s}: {int((~ok).sum())} of {ok.size} plants fail "
          f"({100 * fc.failure_rate(ok):.2f} %)")
