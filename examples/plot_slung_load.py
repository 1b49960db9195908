"""
Slung-load tracking with wind
=============================

The paper's second system: a quadrotor carrying a load on a cable flies a
figure eight.  Two DDPG policies ship with the package, trained for cables of
0.5 m and 1 m (``slung-load-L0.5``, ``slung-load-L1.0``); the flown load
hangs on 0.75 m, where their fuzzy ensemble weighs them half and half.  A
short version of the experiment in :mod:`ferl_ctrl.experiments.slung_load`:
each controller flies the same 45 s, with gusty wind from 30 s.
"""

import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import slung_load as sl

# %%
# Plant, wind and policies
# ------------------------
# :func:`~ferl_ctrl.models.slung_load.tracking_plant` is the exact
# slung-load model with a velocity inner loop, the reference generator and a
# clock as states (17 states, velocity commands as inputs); the wind is a
# CasADi expression of the clock.  The ensemble is an ordinary
# :class:`ferl_ctrl.FuzzyEnsemble` over a two-centre partition in cable
# length.

wind = sl.gust_wind(start=30.0)
plant = sl.tracking_plant(wind=wind)
print(plant)
bank = fc.PolicyBank([fc.pretrained.load(f"slung-load-L{L}").bank[0] for L in ("0.5", "1.0")])
part = fc.FuzzyPartition([[sl.M_Q, sl.M_L, 0.5], [sl.M_Q, sl.M_L, 1.0]],
                         space=plant.default_space)
ens = fc.FuzzyEnsemble(bank, part, param_names=plant.param_names, check_centers=False)
p = {"L": 0.75}
print("ensemble weights at L = 0.75 m:", ens.weights(plant.param_array(p)).round(3))

# %%
# The flights
# -----------
# Three closed loops from hover on the reference, each with its own
# controller.  The RMSE is taken over 15 s windows (one cycle of the figure
# eight) after a 15 s lead-in; the last window has the wind.

controllers = {"policy L = 0.5 m": bank[0], "policy L = 1 m": bank[1], "ensemble": ens}
x0 = sl.tracking_x0(plant.constants["reference"])
steps = int(round(45.0 / plant.dt))
flights = {name: fc.rollout(plant, ctrl, p, x0, steps) for name, ctrl in controllers.items()}
for name, res in flights.items():
    rmse = fc.tracking_rmse(res.states[0, :, 0:3], res.states[0, :, 10:13], res.time,
                            window=15.0, start=15.0)
    print(f"{name:17s} 3-D RMSE: 15-30 s {rmse['3d'][0]:.4f} m, "
          f"30-45 s (wind) {rmse['3d'][1]:.4f} m")

# %%
# The full experiment (80 s, the paper's schedule and table) is
# ``run_slung_load(SlungLoadConfig(bank="pretrained"))`` from
# :mod:`ferl_ctrl.experiments.slung_load`; see :doc:`/guide/slung_load`.

fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
for name, r in flights.items():
    error = np.linalg.norm(r.states[0, :, 0:3] - r.states[0, :, 10:13], axis=1)
    axes[0].plot(r.time, 100 * error, label=name)
axes[0].axvspan(30, 45, color="0.92", label="wind")
axes[0].set(xlabel="t (s)", ylabel="|p - r| (cm)", ylim=(0, None),
            title="3-D tracking error of the quadrotor, L = 0.75 m")
axes[0].legend(fontsize=8, loc="upper left", ncol=4)
axes[0].set_ylim(top=1.2 * axes[0].get_ylim()[1])          # room for the legend
res = flights["ensemble"]
last = res.time >= 30.0
axes[1].plot(res.state("x_ref")[0, last], res.state("y_ref")[0, last], "k--", lw=1,
             label="reference")
axes[1].plot(res.state("x")[0, last], res.state("y")[0, last], label="ensemble, with wind")
axes[1].set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
            title="last cycle (30-45 s, with wind), seen from above")
axes[1].legend(fontsize=8)
