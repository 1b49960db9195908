"""
Analysing a FERL loop with python-control
=========================================

A fuzzy ensemble of neural-network policies is a nonlinear, scheduled
controller, but near an equilibrium it is a state feedback like any other,
and python-control's linear tools apply.  This example linearises the FERL
loop at upright (with :func:`ferl_ctrl.linearize_closed_loop` and with
``ct.linearize`` of the ``ct.interconnect`` loop), finds the loop's true
operating point, forms the loop transfer function broken at the torque
input, draws its Bode and Nyquist plots, reads its stability margins, and
maps the closed-loop poles over the whole parameter box.  The
:doc:`/guide/analysis` page explains what to look at.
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
p = {"l": 7.0, "m": 1.5}

# %%
# The linearised closed loop, two ways
# ------------------------------------
# :func:`~ferl_ctrl.linearize_closed_loop` forms
# :math:`A_{cl} = A_d + B_d\,\partial\pi/\partial x` from CasADi's exact
# Jacobian of the sampled plant and the policies' autograd Jacobian.  The
# same loop in python-control: the sampled plant (``plant.to_iosys``, with
# the parameters fixed) and the ensemble block scheduled on those fixed
# parameters, connected by signal name, then ``ct.linearize``.  The two
# agree to the printed difference (python-control differentiates an
# interconnection numerically; the blocks' own Jacobians are exact).  The
# discrete loop is stable when every pole lies inside the unit circle.

sys_cl = fc.linearize_closed_loop(plant, ens, [0.0, 0.0], params=p)
eig = ct.poles(sys_cl)
print("linearize_closed_loop poles:", eig, " |z|:", np.abs(eig))

sys_p = plant.to_iosys(params=p)
ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
loop = ct.interconnect([sys_p, ctrl], inputs=[], outputs=["theta", "omega", "u"])
lin_loop = ct.linearize(loop, [0.0, 0.0], [], params=p)
print("ct.linearize(ct.interconnect(...)) poles:", ct.poles(lin_loop))
print("largest difference of the closed-loop matrices:", np.abs(lin_loop.A - sys_cl.A).max())

# %%
# The operating point
# -------------------
# Upright is not exactly an equilibrium of this loop: the policies' output
# at :math:`\theta = 0` is not exactly zero, so the pendulum settles where
# the torque balances gravity, slightly off upright (the offset seen in
# :ref:`sphx_glr_auto_examples_plot_compare_controllers.py`).
# ``ct.find_operating_point`` of the discrete loop finds that fixed point;
# linearising there moves the poles only a little.

op = ct.find_operating_point(loop, [0.0, 0.0], [], params=p)
print(f"equilibrium theta = {op.states[0]:.5f} rad, torque u = {op.outputs[2]:.4f} N m")
print("poles at the equilibrium:", ct.poles(ct.linearize(loop, op, params=p)))

# %%
# The loop transfer function
# --------------------------
# Break the loop at the torque input.  With the linearised plant
# :math:`P` (torque to the two states) and the linearised controller block
# :math:`C` (states to torque, the feedback :math:`u = C x`), the loop seen
# from the torque is :math:`L = -C P`: in python-control ``(-C) * P`` (the
# product applies ``P`` first).  It is a single-input single-output system,
# so Bode, Nyquist and the classical margins apply; the negative-feedback
# loop ``ct.feedback(1, L)`` has the closed-loop poles found above.

P = ct.linearize(sys_p, [0.0, 0.0], [0.0])
C = ct.linearize(ctrl, [], [0.0, 0.0], params=p)
print("controller gain du/dx:", C.D)
L = ct.ss((-C) * P, name="L")
print("open-loop poles of L:", ct.poles(L), "(one outside the unit circle: upright is unstable)")
print("poles of ct.feedback(1, L):", ct.poles(ct.feedback(1, L)))

# %%
# Margins, Bode and Nyquist
# -------------------------
# The open loop has one unstable pole, so by the Nyquist criterion the closed
# loop is stable only if the plot of :math:`L` encircles :math:`-1` once
# counter-clockwise (``ct.nyquist_response(L).count`` is then -1).  For such
# a loop the gain margin ``ct.stability_margins`` reports is smaller than 1: a
# *lower* gain margin, the factor by which the controller's gain could be
# reduced before the loop goes unstable.  The stability margin ``sm`` is the
# smallest distance of the Nyquist curve to -1.
#
# The Bode plot is python-control's, in dB with the margins marked
# (``display_margins=True``): dotted lines at 0 dB and -180 deg, the phase
# margin as a solid bar at the gain crossover.  python-control reads the
# margins off the plotted frequency response, which starts at 0.1 rad/s; the
# phase of this loop reaches -180 deg only at :math:`\omega = 0` (the
# phase crossover ``wpc`` printed below), so the automatic heading would say
# "Gm = inf".  We mark the lower gain margin at the left edge, where the
# magnitude has reached its DC value, and write the margins of
# ``ct.stability_margins(L)`` (computed from the system itself) in the
# heading.  The plot ends at the Nyquist frequency :math:`\pi/dt` of the
# 0.05 s sample time (dashed).

gm, pm, sm, wpc, wgc, wms = ct.stability_margins(L)
print(f"gain margin {gm:.3f} = {20 * np.log10(gm):.1f} dB (at {wpc:.2f} rad/s), phase margin "
      f"{pm:.1f} deg (at {wgc:.2f} rad/s), stability margin {sm:.3f}")
encirclements = ct.nyquist_response(L).count
print("Nyquist encirclements of -1:", encirclements)

plt.figure(figsize=(7, 6))
cplt = ct.bode_plot(L, dB=True, display_margins=True,
                    title="Bode plot of the FERL loop at upright, L = -C P")
ax_mag, ax_phase = cplt.axes[:, 0]
w_low = ax_mag.get_lines()[0].get_xdata()[0]
gm_db = 20 * np.log10(gm)
ax_mag.plot([w_low, w_low], [0.0, -gm_db], "k", lw=2.5)
ax_mag.annotate(f"lower gain margin {gm_db:.1f} dB\n(phase -180 deg at 0 rad/s)",
                (w_low, -gm_db / 2), xytext=(8, 0), textcoords="offset points", va="center",
                fontsize=8)
ax_mag.set_title(f"Gm = {gm_db:.1f} dB (lower, at {wpc:.0f} rad/s), Pm = {pm:.1f} deg "
                 f"(at {wgc:.2f} rad/s)", fontsize=9)
ax_phase.set_yticks(np.arange(-180, -89, 15))
ax_phase.annotate("Nyquist frequency", (np.pi / plant.dt, -120), xytext=(-4, 0),
                  textcoords="offset points", rotation=90, ha="right", va="center",
                  fontsize=8)

plt.figure(figsize=(6, 6))
ct.nyquist_plot(L, title=f"Nyquist plot of L = -C P: N = {encirclements} (one counter-"
                         "clockwise\nencirclement of -1, for one unstable open-loop pole)")
plt.gca().set_aspect("equal", adjustable="datalim")

# %%
# Over the whole parameter box
# ----------------------------
# The same two linearisations for a 12 x 12 grid of plants: one figure with
# every closed-loop pole in the z-plane (coloured by the mass) and the
# largest pole modulus and phase margin per plant.  Poles close to the unit
# circle mean a slowly decaying (or, outside it, growing) deviation from
# upright; together with low phase margins they mark where in the box the
# fused controller is least robust.  The agreement rule can drop a policy
# from one plant to the next, so neighbouring plants may differ abruptly.

psi = plant.default_space.grid(12)
poles, margins = [], []
for row in psi:
    prm = dict(zip(plant.param_names, row))
    poles.append(ct.poles(fc.linearize_closed_loop(plant, ens, [0.0, 0.0], params=prm)))
    P_i = ct.linearize(sys_p, [0.0, 0.0], [0.0], params=prm)
    C_i = ct.linearize(ctrl, [], [0.0, 0.0], params=prm)
    margins.append(ct.stability_margins((-C_i) * P_i)[:3])
poles, margins = np.array(poles), np.array(margins)
radius = np.abs(poles).max(axis=1)
print(f"{len(psi)} plants: largest |z| {radius.max():.4f}, all stable: {bool(np.all(radius < 1))}")
print(f"phase margin from {margins[:, 1].min():.1f} to {margins[:, 1].max():.1f} deg, "
      f"lower gain margin from {margins[:, 0].min():.3f} to {margins[:, 0].max():.3f}")

where = fc.plotting.grid_label(psi)             # "12 x 12 grid"
fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
phi = np.linspace(0, 2 * np.pi, 400)
axes[0].plot(np.cos(phi), np.sin(phi), "k", lw=0.8, label="unit circle")
sc = axes[0].scatter(poles.real.ravel(), poles.imag.ravel(), c=np.repeat(psi[:, 1], 2),
                     s=10, cmap="viridis")
fig.colorbar(sc, ax=axes[0], label="m (kg)")
x_low = min(poles.real.min(), 0.9) - 0.05       # zoom on the poles: equal axes, |y| <= half
half = (1.05 - x_low) / 2                       # the width, the unit circle's arc at z = 1
axes[0].set(xlim=(x_low, 1.05), ylim=(-half, half), aspect="equal", xlabel="Re z",
            ylabel="Im z", title=f"closed-loop poles, {where}")
axes[0].legend(loc="upper left", fontsize=8)
for ax, values, label in ((axes[1], radius, "largest pole modulus |z|"),
                          (axes[2], margins[:, 1], "phase margin (deg)")):
    grid = values.reshape(12, 12).T             # space.grid: m varies fastest
    mesh = ax.pcolormesh(np.unique(psi[:, 0]), np.unique(psi[:, 1]), grid, shading="auto")
    fig.colorbar(mesh, ax=ax, label=label)
    ax.plot(*pre.partition.centers.T, "rX", ms=8, mec="k", label="centres")
    ax.set(xlabel="l (m)", ylabel="m (kg)", title=f"{label}, {where}")
axes[1].legend(loc="upper left", fontsize=8)
