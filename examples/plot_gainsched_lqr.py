"""
Gain-scheduled LQR against the fuzzy ensemble
=============================================

The classical counterpart of FERL is gain scheduling: one LQR design per
cluster centre, the gain interpolated at the plant's parameters.
:func:`ferl_ctrl.create_gainsched_lqr_iosystem` builds python-control's
scheduled state feedback (as ``ct.create_statefbk_iosystem`` with
``gainsched_indices``) on the same ten centres as the shipped policy bank.
Both controllers are scheduled on the parameters as inputs, ``l_hat`` and
``m_hat``, so in a real loop an estimator could feed them.  We compare them
near upright on three plants, linearise both loops, and run both over a grid
of plants from two starts.
"""

import control as ct
import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

plant = pendulum.plant(u_max=50.0)
pre = fc.pretrained.load("pendulum-c10")
ens = fc.FuzzyEnsemble(pre.bank, pre.partition, fusion="fcm", agreement_tol=0.5,
                       agreement_units="range", param_names=plant.param_names)

# %%
# Two scheduled loops
# -------------------
# ``closed_loop=True`` also returns the loop with the sampled plant; its
# inputs are the set point ``xd``, ``ud`` and the scheduling signals.  The
# FERL loop is built by hand with ``ct.interconnect``.  The LQR block itself
# does not saturate; the plant model does, at 50 N m.

gs_ctrl, gs_loop = fc.create_gainsched_lqr_iosystem(plant, pre.partition, Q=[10.0, 1.0],
                                                    R=1e-3, closed_loop=True)
print("gain-scheduled LQR loop inputs:", gs_loop.input_labels)
ferl = fc.create_ensemble_iosystem(ens, plant, scheduling="input")
ferl_loop = ct.interconnect([plant.to_iosys(), ferl], inputs=["l_hat", "m_hat"],
                            outputs=["theta", "omega", "u"])


def schedule(loop, prm, n):
    """Input array holding l_hat, m_hat at the plant's values (the rest zero)."""
    U = np.zeros((loop.ninputs, n))
    for name in ("l", "m"):
        U[loop.input_labels.index(f"{name}_hat")] = prm[name]
    return U


# %%
# Recovery from a 0.2 rad tilt, and the linearised loops
# ------------------------------------------------------
# Three plants: a light short one, the middle, and a heavy long one outside
# the convex hull of the centres (where python-control's scheduling uses the
# nearest centre's gain).  ``ct.linearize`` of each loop at upright gives its
# poles.  The loops' output ``u`` is the controller's command; the torque
# the pendulum receives is that command saturated at the plant's 50 N m, and
# that is what the lower row draws (solid, as the zero-order hold it is).
# Where the LQR asks for more, on the heavy, long plant, its unsaturated
# command is drawn thin and dashed: the linear design wants about -70 N m
# there and the loop recovers on the saturated torque.

plants = [{"l": 6.2, "m": 0.6}, {"l": 7.0, "m": 1.5}, {"l": 7.9, "m": 2.45}]
t = np.arange(201) * plant.dt
u_lo, u_hi = plant.input_bounds[0][0], plant.input_bounds[1][0]
fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True, constrained_layout=True)
for j, prm in enumerate(plants):
    for name, loop in (("gain-scheduled LQR", gs_loop), ("FERL", ferl_loop)):
        U = schedule(loop, prm, t.size)
        resp = ct.input_output_response(loop, t, U, [0.2, 0.0], params=prm)
        lin = ct.linearize(loop, [0.0, 0.0], U[:, 0], params=prm)
        radius = np.abs(ct.poles(lin)).max()
        print(f"l = {prm['l']}, m = {prm['m']}: {name:18s} largest |pole| {radius:.4f}, "
              f"final theta {resp.outputs[0, -1]:+.2e} rad, largest |command| "
              f"{np.abs(resp.outputs[2]).max():.1f} N m")
        line, = axes[0, j].plot(t, resp.outputs[0], label=f"{name} (|z|max {radius:.3f})")
        command = resp.outputs[2]
        axes[1, j].plot(t, np.clip(command, u_lo, u_hi), drawstyle="steps-post",
                        color=line.get_color(), label=f"{name}, applied")
        if np.any((command < u_lo) | (command > u_hi)):
            axes[1, j].plot(t, command, "--", drawstyle="steps-post", lw=0.8,
                            color=line.get_color(), label=f"{name}, unsaturated command")
    for bound in (u_lo, u_hi):
        axes[1, j].axhline(bound, color="k", ls=":", lw=0.8)
    axes[0, j].set(title=f"l = {prm['l']} m, m = {prm['m']} kg", ylabel="theta (rad)")
    axes[0, j].legend(fontsize=8)
    axes[1, j].set(xlabel="t (s)", ylabel="torque u (N m), saturated at ±50")
axes[1, 2].legend(fontsize=7, loc="lower right")

# %%
# Over the box, from two starts
# -----------------------------
# :class:`ferl_ctrl.GainScheduledLQR` is the same law as a batched rollout
# controller (saturated at the plant's limit).  Near upright both succeed
# everywhere; from hanging the linear law is far outside the small
# deviations it was designed for and fails on most of the grid, while the
# policies were trained for the swing-up.  Near upright, on the other hand,
# the LQR settles exactly where the policies keep an offset of up to a few
# hundredths of a radian, which differs from plant to plant (the final
# angles above).

gs = fc.GainScheduledLQR(plant, pre.partition, Q=[10.0, 1.0], R=1e-3)
psi = plant.default_space.grid(20)
for x0 in ([0.2, 0.0], [np.pi, 0.0]):
    for name, ctrl in (("gain-scheduled LQR", gs), ("FERL", ens)):
        ok = fc.swingup_success(fc.rollout(plant, ctrl, psi, x0, steps=400))
        print(f"theta0 = {x0[0]:.2f} rad, {name:18s}: {100 * fc.failure_rate(ok):5.2f} % of "
              f"{ok.size} plants fail")
