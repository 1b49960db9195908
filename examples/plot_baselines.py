"""
Classical baselines: the swing-up oracle and the slung-load tracker
===================================================================

What is physically possible within the torque limit?  The model-based
:class:`ferl_ctrl.EnergySwingUp` oracle (energy pumping + braking curve + LQR
catch, true m and l) is run on the paper's 1600 pendulums at 50 N m and
30 N m, and the slung-load LQR tracker follows a slow circle at L = 0.75 m.
Runs in a few seconds; writes ``baselines.png`` into ``$FERL_EXAMPLES_OUT``
(``out/examples`` by default).
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum, slung_load

space = pendulum.default_space()
psi = space.grid(40)                                   # 1600 plants, columns (l, m)

fig, ax = plt.subplots(2, 2, figsize=(10, 8), constrained_layout=True)
# sphinx_gallery_defer_figures

# %%
# Swing-up of three plants at 50 N m
plant50 = pendulum.plant(u_max=50.0)
corners = np.array([[6.0, 0.5], [7.0, 1.5], [8.0, 2.5]])
res = fc.rollout(plant50, fc.EnergySwingUp(u_max=50.0), corners, [np.pi, 0.0], steps=400)
for i, (l, m) in enumerate(corners):           # unwrapped: upright at multiples of 2 pi
    ax[0, 0].plot(res.time, np.unwrap(res.state("theta")[i]), label=f"l = {l:g} m, m = {m:g} kg")
ax[0, 0].axvspan(15, 20, color="0.9", label="success window")
ax[0, 0].set(xlabel="t (s)", ylabel="theta (rad), unwrapped",
             title="EnergySwingUp from hanging, 50 N m")
fc.plotting.pi_ticks(ax[0, 0])
ax[0, 0].legend(fontsize=8)
# sphinx_gallery_defer_figures

# %%
# Failure maps over the 1600-plant grid
for k, u_max in enumerate((50.0, 30.0)):
    plant = pendulum.plant(u_max=u_max)
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=u_max), psi, [np.pi, 0.0], steps=400)
    ok = fc.swingup_success(res)
    fm = fc.failure_map(ok, psi)
    a = ax[0, 1] if k == 0 else ax[1, 0]
    a.pcolormesh(fm["l"], fm["m"], fm["failed"], cmap="Reds", vmin=0, vmax=1.5, shading="auto")
    a.fill_between([], [], color=plt.get_cmap("Reds")(1 / 1.5), label="failed")
    a.set(xlabel="l (m)", ylabel="m (kg)",
          title=f"oracle at {u_max:g} N m: {100 * fm['rate']:.2f} % failed\n"
                f"({int(fm['failed'].sum())} of the {ok.size} plants, "
                f"{fc.plotting.grid_label(psi)})")
    a.legend(loc="lower left", fontsize=8)
    print(f"u_max = {u_max:g} N m: success {100 * ok.mean():.2f} % of {ok.size} plants")
# sphinx_gallery_defer_figures

# %%
# Slung load: LQR tracker on a slow circle, L = 0.75 m
quad = slung_load.plant()
p = {**slung_load.NOMINAL, "L": 0.75}
trk = fc.SlungLoadTracker(quad, params=p)
res = fc.rollout(quad, trk, p, np.r_[0.0, 0.0, 1.0, np.zeros(7)], steps=1500)
ref = trk.reference.position(res.time)
rmse = fc.tracking_rmse(res.states[0, :, :3], ref, res.time, window=15.0)
ax[1, 1].plot(ref[:, 0], ref[:, 1], color="0.6", lw=5, label="reference")
ax[1, 1].plot(res.states[0, :, 0], res.states[0, :, 1], lw=1, label="quadrotor")
ax[1, 1].set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
             title=f"SlungLoadTracker, 3-D RMSE {1e3 * rmse['3d'][1]:.3f} mm (15-30 s)")
ax[1, 1].legend(fontsize=8)
print("slung-load 3-D RMSE per 15 s window (m):", np.round(rmse["3d"], 5).tolist())

out = os.environ.get("FERL_EXAMPLES_OUT", "out/examples")
os.makedirs(out, exist_ok=True)
fig.savefig(os.path.join(out, "baselines.png"), dpi=90)
