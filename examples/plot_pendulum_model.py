"""
The pendulum plant family and its exact linearisation
=====================================================

Every plant in ferl_ctrl is one CasADi model, :class:`ferl_ctrl.Plant`, from
which the batched simulator, the exact Jacobians and the python-control
system are generated.  This example builds the paper's inverted pendulum,
linearises it with :meth:`~ferl_ctrl.Plant.linearize`, turns it into a
continuous ``ct.NonlinearIOSystem`` with ``plant.to_iosys(dt=0)``, finds the
hanging and the upright operating points with ``ct.find_operating_point`` and
shows how the family's poles and the torque limit change over the parameter
space.
"""

import control as ct
import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

# %%
# One model, a family of plants
# -----------------------------
# The plant's parameters are the length ``l`` and the mass ``m``; the
# paper's test box is l in [6, 8] m, m in [0.5, 2.5] kg.  The torque is
# saturated at ``u_max`` inside the model.

plant = pendulum.plant(u_max=50.0)
print(plant)
print("parameters:", plant.param_names, "default space:", plant.default_space)

# %%
# The exact linearisation
# -----------------------
# ``plant.linearize`` evaluates CasADi's Jacobian at an operating point (no
# finite differences) and returns a ``ct.StateSpace`` with named signals.
# Upright, :math:`A = [[0, 1], [g/l, 0]]` and :math:`B = [0, 1/(m l^2)]^T`;
# with ``dt`` it is the zero-order-hold sampled model the discrete
# controllers are designed on.

p = {"l": 7.0, "m": 1.5}
lin = plant.linearize([0.0, 0.0], [0.0], p)
print(lin)
print("upright poles:", ct.poles(lin))
lin_d = plant.linearize([0.0, 0.0], [0.0], p, dt=plant.dt)
print(f"sampled at dt = {lin_d.dt} s, poles:", ct.poles(lin_d))

# %%
# The python-control system and its operating points
# ---------------------------------------------------
# ``plant.to_iosys(dt=0)`` is the continuous system
# :math:`\dot x = f(x, u, p)`.  ``ct.find_operating_point`` finds the two
# unforced equilibria from nearby guesses, and ``ct.linearize`` at each gives
# the same exact Jacobian: a saddle upright (one unstable pole) and a centre
# hanging (undamped oscillation).

sys = plant.to_iosys(dt=0, params=p)
ops = {"upright": ct.find_operating_point(sys, [0.3, 0.0], [0.0]),
       "hanging": ct.find_operating_point(sys, [3.0, 0.1], [0.0])}
for name, op in ops.items():
    print(f"{name:8s} x = {np.round(op.states, 9)}, poles {ct.poles(ct.linearize(sys, op))}")

# %%
# With the torque as a free input, ``ct.find_operating_point`` also answers
# "which torque holds the pendulum at a given angle?" (fix the output
# ``theta`` with ``y0`` and ``iy``).  The torque is :math:`-m g l \sin\theta`;
# beyond the angle printed below the heaviest, longest plant of the box
# needs more than the 50 N m the motor has: the saturated model has no
# operating point there, the solver reports failure (``return_result=True``)
# and the curve stops (on the 5 deg steps of the solve; the dot on the
# 50 N m line is the exact limit :math:`\arcsin(u_{max} / (m g l))`).  A
# linear controller that starts beyond that angle saturates, and from
# hanging the task is a swing-up.

angles = np.deg2rad(np.arange(0, 91, 5))
corners = {"l = 6 m, m = 0.5 kg": {"l": 6.0, "m": 0.5},
           "l = 7 m, m = 1.5 kg": p,
           "l = 8 m, m = 2.5 kg": {"l": 8.0, "m": 2.5}}
hold = {}
for label, prm in corners.items():
    sys_c = plant.to_iosys(dt=0, params=prm)
    hold[label] = []
    for a in angles:
        op = ct.find_operating_point(sys_c, [a, 0.0], [0.0], y0=[a, 0.0], iy=[0],
                                     return_result=True)
        hold[label].append(op.inputs[0] if op.result.success else np.nan)
heavy = corners["l = 8 m, m = 2.5 kg"]
limit = np.arcsin(plant.u_max[0] / (heavy["m"] * plant.constants["g"] * heavy["l"]))
print(f"l = 8 m, m = 2.5 kg: holdable up to {np.rad2deg(limit):.1f} deg at 50 N m")

# %%
# Poles over the family
# ---------------------
# The upright poles are :math:`\pm\sqrt{g/l}`: they depend on the length
# only, while the input gain :math:`1/(m l^2)` varies much more across the
# box: that spread is what one fixed controller has to cope with.

psi = plant.default_space.grid(15)
poles = np.array([ct.poles(plant.linearize([0.0, 0.0], [0.0], row)).real for row in psi])
gain = np.array([plant.linearize([0.0, 0.0], [0.0], row).B[1, 0] for row in psi])
print(f"unstable pole from {poles.max(axis=1).min():.3f} to {poles.max(axis=1).max():.3f} rad/s;"
      f" input gain 1/(m l^2) from {gain.min():.4f} to {gain.max():.4f} "
      f"(x {gain.max() / gain.min():.1f})")

fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
for label, u in hold.items():
    line, = axes[0].plot(np.rad2deg(angles), np.abs(u), "o-", ms=3, label=label)
    prm = corners[label]
    ratio = plant.u_max[0] / (prm["m"] * plant.constants["g"] * prm["l"])
    if ratio < 1:                                   # the exact holdable limit at u_max
        axes[0].plot(np.rad2deg(np.arcsin(ratio)), plant.u_max[0], "o", ms=7,
                     color=line.get_color(), mec="k")
axes[0].axhline(plant.u_max[0], color="k", ls="--", lw=0.8, label="u_max = 50 N m")
axes[0].set(xlabel="held angle theta (deg)", ylabel="|holding torque| (N m)",
            title="ct.find_operating_point: torque to hold an angle")
axes[0].legend(fontsize=8)
sc = axes[1].scatter(poles.max(axis=1), gain, c=psi[:, 1], s=14, cmap="viridis")
fig.colorbar(sc, ax=axes[1], label="m (kg)")
axes[1].set(xlabel="unstable upright pole sqrt(g/l) (rad/s)",
            ylabel="input gain 1/(m l^2) (1/(kg m^2))",
            title=f"the family: {fc.plotting.grid_label(psi)} of the 6-8 m, 0.5-2.5 kg box")
