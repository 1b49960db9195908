"""
Your own plant: a DC motor from python-control to a FERL loop
=============================================================

A plant family the shipped models know nothing of, written the way a
python-control user writes one: a continuous ``ct.nlsys`` whose update
function uses NumPy math.  A DC motor turns a load of uncertain inertia
:math:`J` against uncertain viscous friction :math:`b` and a small Coulomb
friction; the task is to turn the shaft to :math:`\\theta = 1` rad from a
random start.  The example converts the system (:func:`ferl_ctrl.as_plant`),
samples it (:func:`ferl_ctrl.sample_system`), states the task by names
(:meth:`ferl_ctrl.rl.Task.from_names`), trains three policies on a fuzzy
partition of the box with a small budget (:func:`ferl_ctrl.train_policies`),
connects the ensemble to the user's own sampled system in
``ct.interconnect``, compares that loop with :func:`ferl_ctrl.rollout`, reads
the margins of the linearised loop, and counts the held-out plants of the box
the ensemble turns to the target.  The guide page :doc:`/guide/own_plant`
explains each step.
"""

import control as ct
import matplotlib.pyplot as plt
import numpy as np
import torch

import ferl_ctrl as fc

torch.set_num_threads(1)                # deterministic and light on a shared machine

# %%
# The user's system
# -----------------
# :math:`\dot\theta = \omega`,
# :math:`J\dot\omega = k_t\,\mathrm{sat}(v) - b\,\omega - f_c\tanh(\omega/0.05)`,
# the voltage saturated at 3 V inside the update function (where a
# saturation belongs).  Every parameter is in ``params``; the box below
# names the two uncertain ones, the others stay fixed at their values.

V_MAX = 3.0


def motor_rhs(t, x, u, params):
    volt = np.clip(u[0], -params["v_max"], params["v_max"])
    torque = params["kt"] * volt - params["b"] * x[1] - params["fc"] * np.tanh(x[1] / 0.05)
    return np.array([x[1], torque / params["J"]])


motor = ct.nlsys(motor_rhs, None, states=["theta", "omega"], inputs=["v"],
                 outputs=["theta", "omega"], name="motor",
                 params={"J": 1.0, "b": 0.5, "kt": 1.0, "fc": 0.1, "v_max": V_MAX})
box = fc.ParameterSpace(J=(0.5, 2.0), b=(0.1, 1.0))

# %%
# A plant, traced
# ---------------
# :func:`ferl_ctrl.as_plant` traces ``motor_rhs`` with CasADi symbols: the
# plant gets exact Jacobians and a generated batched step.  The controller
# runs at 20 Hz (``dt=0.05``); ``input_bounds`` is the action scale of the
# policies.  The traced Jacobian agrees with python-control's numerical
# ``ct.linearize`` of the original system.

plant = fc.as_plant(motor, space=box, dt=0.05, input_bounds=(-V_MAX, V_MAX))
print(plant)
p_test = {"J": 1.4, "b": 0.3}
ours = plant.linearize([0.2, 0.5], [1.0], params=p_test)      # continuous: dt=None
theirs = ct.linearize(motor, [0.2, 0.5], [1.0], params=p_test)
print("traced vs ct.linearize, largest difference in A:",
      f"{np.abs(ours.A - theirs.A).max():.1e}")

# %%
# The task, by names
# ------------------
# Success: :math:`|\theta - 1| \le 0.1` rad over the last quarter of a 5 s
# episode (100 samples).  Every episode starts from
# :math:`\theta_0 \sim U(-0.5, 0.5)` at rest; the reward is quadratic in
# :math:`x - x^*` with the weights given by state name.

task = fc.rl.Task.from_names(plant, "theta", target={"theta": 1.0}, tol=0.1, steps=100,
                             start={"theta": (-0.5, 0.5)},
                             state_cost={"theta": 1.0, "omega": 0.1}, input_cost=1e-4)
print("observation:", task.observation, " success window:", task.success_window, "samples")

# %%
# Partition and training
# ----------------------
# Fuzzy c-means with three clusters over a 10 x 10 grid of the box, then one
# DDPG agent per centre.  The budget is small (2000 environment steps per
# agent, one gradient update per step, smaller minibatches than the
# paper's); every other setting is the default, including the validation of
# each policy on random plants of its cell (besides the centre) and one round
# of retraining for a centre that fails any of them.

part = fc.fcm(box.grid(10), n_clusters=3, space=box, seed=0)
config = fc.rl.DDPGConfig(total_steps=2000, learning_starts=200, batch_size=64,
                          updates_per_step=1, patience=5, seed=0)
bank, report = fc.train_policies(task, part, config=config, progress=False)
print(report.summary())
print("evaluation plants per centre (the centre and its validation plants):",
      report.eval_params.shape[1])
ens = fc.FuzzyEnsemble(bank, part, precision="float64")
print("the ensemble carries its sample time: dt =", ens.dt)

# %%
# The ensemble in ``ct.interconnect`` with the user's system
# ----------------------------------------------------------
# The user's continuous ``motor`` is sampled by zero-order hold and RK4
# substeps; the sampled system keeps its names and ``params``.  The ensemble
# block with ``scheduling="fixed"`` takes the plant parameters as system
# parameters, so one ``params`` dict sets the plant and the schedule.  The
# same loop by :func:`ferl_ctrl.rollout` (the user's continuous system
# again, converted at the ensemble's sample time) gives the same samples.

motor_d = fc.sample_system(motor, 0.05)
ctrl = fc.create_ensemble_iosystem(ens, motor_d, scheduling="fixed")
loop = ct.interconnect([motor_d, ctrl], inputs=[], outputs=["theta", "omega", "v"])

shown = [{"J": 0.5, "b": 0.1}, {"J": 2.0, "b": 0.1}, {"J": 2.0, "b": 1.0}]
x0 = [0.4, 0.0]
t = np.arange(task.steps + 1) * plant.dt
fig, (ax_th, ax_v) = plt.subplots(2, 1, sharex=True, figsize=(7, 5), constrained_layout=True)
diff = 0.0
for p in shown:
    resp = ct.input_output_response(loop, t, 0, X0=x0, params=p)
    res = fc.rollout(motor, ens, p, x0, task.steps)
    diff = max(diff, float(np.abs(resp.outputs[:2].T - res.states[0]).max()))
    label = f"J = {p['J']}, b = {p['b']}"
    line, = ax_th.plot(resp.time, resp.outputs[0], label=label + " (ct loop)")
    ax_th.plot(res.time, res.states[0, :, 0], "o", ms=2.5, color=line.get_color(),
               label=label + " (fc.rollout)")
    ax_v.step(resp.time, resp.outputs[2], where="post", color=line.get_color())
print(f"ct.interconnect loop vs fc.rollout: largest state difference {diff:.1e}")
ax_th.axhspan(1.0 - task.success_tol, 1.0 + task.success_tol, color="0.9", zorder=0)
ax_th.set(ylabel="theta (rad)", title="the FERL ensemble on the user's sampled motor\n"
          "(shaded: the target band of the success test)")
ax_th.legend(fontsize=7, ncol=2)
ax_v.set(xlabel="t (s)", ylabel="v (V), held")

# %%
# Margins of the linearised loop
# ------------------------------
# A learned policy is not exactly zero at the target, so the loop settles
# where the fused policy's output vanishes; ``ct.find_operating_point`` on
# the discrete loop finds that state.  Break the loop at the voltage:
# :math:`P` is the sampled motor linearised there (voltage to states),
# :math:`C` the linearised ensemble block (states to voltage), and the loop
# gain is :math:`L = -C P`.  Its closed loop has the poles of
# :func:`ferl_ctrl.linearize_closed_loop`.  The phase of :math:`L` reaches
# -180 deg only at the Nyquist frequency :math:`\pi/dt`
# (:math:`z = -1`), the end of the frequency axis, where
# ``ct.stability_margins`` finds no crossing and reports an infinite gain
# margin; the gain margin is then :math:`1/|L(-1)|` when :math:`L(-1)` is
# negative, printed below.

p = {"J": 1.2, "b": 0.5}
op = ct.find_operating_point(loop, [1.0, 0.0], [], params=p)
x_eq = op.states
print("the loop settles at theta =", round(float(x_eq[0]), 4), "rad")
P = ct.linearize(motor_d, x_eq, [0.0], params=p)
C = ct.linearize(ctrl, [], x_eq, params=p)
L = ct.ss((-C) * P, name="L")
poles_ct = np.sort_complex(ct.poles(ct.feedback(1, L)))
poles_fc = np.sort_complex(ct.poles(fc.linearize_closed_loop(motor_d, ens, x_eq, params=p)))
print("closed-loop poles:", poles_ct.round(4), " |z|:", np.abs(poles_ct).round(4))
print(f"linearize_closed_loop poles differ by {np.abs(poles_ct - poles_fc).max():.1e}")
gm, pm, sm, wpc, wgc, wms = ct.stability_margins(L)
print(f"ct.stability_margins: gm = {gm}, phase margin {pm:.1f} deg (at {wgc:.2f} rad/s), "
      f"stability margin {sm:.3f}")
l_nyq = complex(L(-1)).real                       # L at z = -1, real for a real system
print(f"L(-1) = {l_nyq:.4f}: gain margin {-20 * np.log10(abs(l_nyq)):.1f} dB at "
      f"{np.pi / plant.dt:.1f} rad/s")
plt.figure(figsize=(7, 5))
ct.bode_plot(L, dB=True, display_margins=True,
             title=f"Bode plot of L = -C P, J = {p['J']}, b = {p['b']}")

# %%
# Held-out plants
# ---------------
# 400 plants drawn at random from the box (a seed no training or validation
# plant used), each from its own random start: the share the ensemble turns
# to the target, with its 95 % Wilson interval, and the share of each policy
# alone.

held = box.sample(400, seed=2026)
starts = task.sample_x0(400, np.random.default_rng(7))
res = fc.rollout(plant, ens, held, starts, task.steps)
ok = task.success(res.states)
lo, hi = fc.stats.wilson_interval(int(ok.sum()), ok.size)
print(f"FERL: {ok.mean():.1%} of {ok.size} held-out plants reach the target "
      f"[{lo:.1%}, {hi:.1%}]")
alone = [task.success(fc.rollout(plant, pol, held, starts, task.steps).states).mean()
         for pol in bank]
print("each policy alone:", [f"{s:.1%}" for s in alone])
print("inside the box:", ens.in_domain(held).all(), "; J = 3 is not:",
      ens.in_domain({"J": 3.0, "b": 0.5}).tolist())

fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
off = task.final_offset(res.states)
sc = ax.scatter(held[:, 0], held[:, 1], c=off, cmap="viridis", s=12,
                vmin=0, vmax=task.success_tol)
ax.scatter(held[~ok, 0], held[~ok, 1], marker="x", color="red", s=30,
           label=f"missed ({int((~ok).sum())})")
ax.plot(*part.centers.T, "k*", ms=12, label="centres (one policy each)")
fig.colorbar(sc, ax=ax, label="largest |theta - 1| over the success window (rad)")
ax.set(xlabel="J (kg m^2)", ylabel="b (N m s)",
       title=f"{ok.size} held-out plants from random starts: {ok.mean():.1%} on target")
ax.legend(fontsize=8, loc="upper right")
