"""
FERL, the nearest policy, LQR and PID on one pendulum
=====================================================

The shipped bank ``pendulum-c10`` holds ten DDPG swing-up policies, one per
fuzzy centre.  On one plant of the box (l = 7 m, m = 1.5 kg) we compare the
fuzzy ensemble (FERL), the policy of the nearest centre alone, a discrete LQR
designed on this very plant and a textbook PID, in two tasks: the swing-up
from hanging, and the recovery from a small tilt.  All four are ordinary
controllers ``(x, psi) -> u`` for :func:`ferl_ctrl.rollout`.
"""

import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

plant = pendulum.plant(u_max=50.0)
p = {"l": 7.0, "m": 1.5}

# %%
# The four controllers
# --------------------
# The ensemble fuses the policies with the plant's memberships and drops
# those that disagree with the majority by more than half the action range
# (``agreement_tol=0.5, agreement_units="range"``); ``fusion="nearest"`` uses
# the closest centre's policy only.  The LQR is ``ct.dlqr`` on the sampled
# linearisation at upright (:class:`ferl_ctrl.LQR`); the PID acts on the
# wrapped angle.  Both classical laws saturate at the plant's 50 N m.

pre = fc.pretrained.load("pendulum-c10")
controllers = {
    "FERL": fc.FuzzyEnsemble(pre.bank, pre.partition, fusion="fcm", agreement_tol=0.5,
                             agreement_units="range", param_names=plant.param_names),
    "nearest policy": fc.FuzzyEnsemble(pre.bank, pre.partition, fusion="nearest",
                                       param_names=plant.param_names),
    "LQR": fc.LQR(plant, Q=[10.0, 1.0], R=1e-3, params=p),
    "PID": fc.PID(kp=400.0, ki=50.0, kd=150.0, u_max=50.0, wrap=True),
}
print("FERL weights at this plant:",
      controllers["FERL"].weights(plant.param_array(p)).round(3))

# %%
# Two tasks, 20 s each
# --------------------
# Success is the paper's test: :math:`|\theta| \le 0.1` rad over the last
# 5 s.  From hanging, the LQR and the PID are far outside the region their
# linear design is valid for and never bring the pendulum up; the learned
# policies pump energy first.  From a 0.2 rad tilt all four succeed; the
# LQR and the PID settle much closer to upright, while the learned policies
# keep a small steady offset (their output at upright is not exactly zero;
# :ref:`sphx_glr_auto_examples_plot_loop_analysis.py` finds that equilibrium).

tasks = {"swing-up from theta = pi": [np.pi, 0.0], "recovery from theta = 0.2 rad": [0.2, 0.0]}
results = {}
for task, x0 in tasks.items():
    print(task)
    for name, ctrl in controllers.items():
        res = fc.rollout(plant, ctrl, p, x0, steps=400)
        results[task, name] = res
        ok = fc.swingup_success(res)[0]
        t_up = fc.swingup_time(res)[0]
        offset = np.abs(res.state("theta")[0, -100:]).max()
        print(f"  {name:15s} success {ok!s:5s}  upright from {t_up:5.2f} s  "
              f"max |theta| over the last 5 s {offset:.2e} rad")

# %%
# The figure
# ----------
# The angle is plotted unwrapped (``np.unwrap`` along time): a swing-up
# that goes over the top ends at a multiple of :math:`2\pi`, upright as
# well, instead of jumping between :math:`+\pi` and :math:`-\pi`.  The
# torque is the one applied to the pendulum, the controller's command
# saturated at :math:`\pm 50` N m (``res.actions`` holds the command before
# the plant's saturation), drawn as the zero-order hold it is.

u_lo, u_hi = plant.input_bounds
fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
for j, task in enumerate(tasks):
    for name in controllers:
        res = results[task, name]
        theta = np.unwrap(res.state("theta")[0])
        applied = np.clip(res.actions[0, :, 0], u_lo[0], u_hi[0])
        axes[0, j].plot(res.time, theta, label=name)
        axes[1, j].plot(res.time[:-1], applied, drawstyle="steps-post", label=name)
    for bound in (u_lo[0], u_hi[0]):
        axes[1, j].axhline(bound, color="k", ls=":", lw=0.8)
    axes[0, j].set(title=task, ylabel="theta (rad), unwrapped")
    axes[1, j].set(xlabel="t (s)", ylabel="applied torque u (N m), saturated at ±50")
fc.plotting.pi_ticks(axes[0, 0], step=0.5)
axes[0, 0].legend(fontsize=8)
axes[0, 1].set_ylim(-0.1, 0.25)
