"""
The adaptive FERL loop in python-control
========================================

The shipped bank of 10 DDPG swing-up policies (``pendulum-c10``) is fused by
fuzzy memberships, scheduled on online RLS estimates, and interconnected with
the pendulum by signal name.  The true length steps from 7 m to 8 m at 4 s and
the mass from 2 kg to 3 kg at 2 s; the estimator starts from l = 6 m,
m = 2.5 kg.  For comparison, the ensemble scheduled on the true parameters
runs as a batched :func:`ferl_ctrl.rollout`.  Writes ``ferl_adaptive.png``
into ``$FERL_EXAMPLES_OUT`` (``out/examples`` by default).
"""

import os

import control as ct
import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

# %%
# The ensemble and the python-control loop
# ----------------------------------------
# With ``scheduling="input"`` the ensemble block reads the parameters from
# the inputs ``l_hat``, ``m_hat``, which the RLS block provides.

plant = pendulum.plant(u_max=50.0)
pre = fc.pretrained.load("pendulum-c10")
ens = fc.FuzzyEnsemble(pre.bank, pre.partition, fusion="fcm", agreement_tol=0.5,
                       agreement_units="range", param_names=plant.param_names)

# python-control: plant (l, m as inputs) + RLS estimator + ensemble, connected by name
rls = fc.create_rls_estimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="input")
loop = ct.interconnect([plant.to_iosys(varying=("l", "m")), rls, ctrl], inplist=["l", "m"],
                       outlist=["theta", "u", "l_hat", "m_hat"])
t = np.arange(401) * plant.dt
l_true, m_true = np.where(t < 4, 7.0, 8.0), np.where(t < 2, 2.0, 3.0)
resp = ct.input_output_response(loop, t, [l_true, m_true],
                                np.concatenate([[np.pi, 0.0], rls.x0()]))

# %%
# The batched front end, scheduled on the truth
# ---------------------------------------------
# The same steps of l and m as a ``schedule`` of :func:`ferl_ctrl.rollout`.

res = fc.rollout(plant, ens, {"l": 7.0, "m": 2.0}, [np.pi, 0.0], 400,
                 schedule={"l": [(4.0, 8.0)], "m": [(2.0, 3.0)]})

# %%
# Angle, torque and estimates
# ---------------------------
# The angle is unwrapped along time (``np.unwrap``): both runs pump energy
# with swings past the bottom and end upright at a multiple of
# :math:`2\pi`.  The torque is the one applied (the ensemble's output lies
# within the plant's 50 N m), drawn as the zero-order hold it is.

u_lo, u_hi = plant.input_bounds[0][0], plant.input_bounds[1][0]
fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
axes[0].plot(t, np.unwrap(resp.outputs[0]), label="FERL + RLS (ct.interconnect)")
axes[0].plot(res.time, np.unwrap(res.state("theta")[0]), "--",
             label="FERL, true parameters (rollout)")
axes[0].set_ylabel(r"$\theta$ (rad), unwrapped")
fc.plotting.pi_ticks(axes[0])
axes[0].legend(fontsize=8)
axes[0].set_title("time-varying pendulum: m 2 -> 3 kg at 2 s, l 7 -> 8 m at 4 s")
axes[1].plot(t, np.clip(resp.outputs[1], u_lo, u_hi), drawstyle="steps-post",
             label="FERL + RLS")
axes[1].plot(res.time[:-1], np.clip(res.actions[0, :, 0], u_lo, u_hi), "--",
             drawstyle="steps-post", label="FERL, true parameters")
for bound in (u_lo, u_hi):
    axes[1].axhline(bound, color="k", ls=":", lw=0.8)
axes[1].set_ylabel("applied torque u (N m)")
axes[1].legend(fontsize=8, loc="upper right")
axes[2].plot(t, resp.outputs[2], label=r"$\hat l$ (m)")
axes[2].plot(t, resp.outputs[3], label=r"$\hat m$ (kg)")
axes[2].step(t, l_true, "k--", where="post", lw=0.8, label="true values")
axes[2].step(t, m_true, "k--", where="post", lw=0.8)
axes[2].set_ylabel("RLS estimates (m, kg)")
axes[2].set_xlabel("t (s)")
axes[2].legend(fontsize=8, loc="center right")
fig.tight_layout()
out = os.environ.get("FERL_EXAMPLES_OUT", "out/examples")
os.makedirs(out, exist_ok=True)
fig.savefig(os.path.join(out, "ferl_adaptive.png"), dpi=110)
print(f"final |theta| = {abs(resp.outputs[0, -1]):.4f} rad; "
      f"estimates l = {resp.outputs[2, -1]:.3f} m, m = {resp.outputs[3, -1]:.3f} kg")
