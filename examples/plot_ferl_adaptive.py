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
                       agreement_units="range", param_names=plant)

# python-control: plant (l, m as inputs) + RLS estimator + ensemble, connected by name
rls = fc.create_rls_estimator(pendulum, params0={"l": 6.0, "m": 2.5})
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

fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
axes[0].plot(t, resp.outputs[0], label="FERL + RLS (ct.interconnect)")
axes[0].plot(res.time, res.state("theta")[0], "--", label="FERL, true parameters (rollout)")
axes[0].set_ylabel(r"$\theta$ (rad)")
axes[0].legend(fontsize=8)
axes[1].plot(t, resp.outputs[1])
axes[1].set_ylabel("u (N m)")
axes[2].plot(t, resp.outputs[2], label=r"$\hat l$")
axes[2].plot(t, l_true, "k--", lw=0.8)
axes[2].plot(t, resp.outputs[3], label=r"$\hat m$")
axes[2].plot(t, m_true, "k--", lw=0.8)
axes[2].set_ylabel("estimates")
axes[2].set_xlabel("t (s)")
axes[2].legend(fontsize=8)
fig.tight_layout()
out = os.environ.get("FERL_EXAMPLES_OUT", "out/examples")
os.makedirs(out, exist_ok=True)
fig.savefig(os.path.join(out, "ferl_adaptive.png"), dpi=110)
print(f"final |theta| = {abs(resp.outputs[0, -1]):.4f} rad; "
      f"estimates l = {resp.outputs[2, -1]:.3f} m, m = {resp.outputs[3, -1]:.3f} kg")
