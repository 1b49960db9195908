"""
Training a (tiny) bank of policies
==================================

The whole FERL pipeline in a few seconds: cluster the parameter box, train
one DDPG agent per centre with :func:`ferl_ctrl.train_policies`, save and
reload the :class:`ferl_ctrl.PolicyBank`, and fuse it into an ensemble.  The
budget here is 800 environment steps per agent, two episodes, so **the
result is not a working policy**: it shows the calls and the data they
return, nothing more.  Real banks take tens of thousands of
steps per agent (``examples/train_pendulum_ddpg.py``, ``ferl train``); the
shipped ``pendulum-c10`` was trained that way.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

# %%
# Task, partition and a tiny configuration
# ----------------------------------------
# The paper's swing-up task trains at 30 N m with 20 s episodes (400 steps).
# :class:`ferl_ctrl.rl.DDPGConfig` holds the paper's hyper-parameters; we
# shrink the budget (``total_steps``), start learning after 200 steps and use
# small minibatches.  ``retries=0`` skips the retraining of centres whose
# policy fails its validation plants (here all of them would be retrained).

task = pendulum.swingup_task(u_max=30.0)
space = task.plant.default_space
part = fc.fcm(space.grid(10), n_clusters=3, space=space, seed=0)
config = fc.rl.DDPGConfig(total_steps=800, learning_starts=200, batch_size=32, seed=0)
bank, report = fc.train_policies(task, part, config=config, progress=False, retries=0)
print(report.summary())
print(bank)

# %%
# What the report holds
# ---------------------
# Per centre and seed: the greedy evaluations during training
# (``report.history``: environment steps, greedy return, fraction of the
# evaluation plants swung up), the evaluation plants themselves (the centre
# and random plants of its fuzzy cell) and the success of the kept policy on
# each.

for k, centre in enumerate(part.centers):
    steps, ret, frac = np.array(report.history[k][0]).T
    print(f"centre l = {centre[0]:.2f} m, m = {centre[1]:.2f} kg: greedy return "
          f"{ret.round(0).tolist()} after {steps.astype(int).tolist()} steps; "
          f"{int(report.plant_success[k, 0].sum())} of {report.eval_params.shape[1]} "
          f"evaluation plants swung up")

# %%
# Save, reload, fuse
# ------------------
# A bank is saved as safetensors and JSON (loading never runs code), here in
# the examples' output folder ``$FERL_EXAMPLES_OUT``.

out = os.environ.get("FERL_EXAMPLES_OUT", "out/examples")
os.makedirs(out, exist_ok=True)
path = os.path.join(out, "tiny-bank")
bank.save(path)
again = fc.PolicyBank.load(path)
x = np.array([[np.pi, 0.0], [0.1, 0.0]])
print("reloaded bank acts identically:", np.array_equal(bank.act(x), again.act(x)))

ens = fc.FuzzyEnsemble(again, part, param_names=task.plant.param_names)
res = fc.rollout(task.plant, ens, part.centers, task.x0, task.steps)
print("swing-up success at the centres:", fc.swingup_success(res).tolist())

fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
for i, centre in enumerate(part.centers):                   # unwrapped along time
    ax.plot(res.time, np.unwrap(res.state("theta")[i]),
            label=f"l = {centre[0]:.2f} m, m = {centre[1]:.2f} kg")
ax.set(xlabel="t (s)", ylabel="theta (rad), unwrapped",
       title="the tiny ensemble at its centres, from hanging at 30 N m\n"
             "(800 steps per agent: not a working policy)")
fc.plotting.pi_ticks(ax, step=0.25)
ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
