"""
Online estimation of a pendulum's length and mass (paper Fig. "parameters")
===========================================================================

The paper's scenario: the pendulum swings up from hanging (theta = pi) while RLS
with forgetting factor 0.998 estimates its length and mass from the measured
angle and rate.  Initial guesses l = 6 m, m = 2.5 kg; truth l = 7 m stepping to
8 m at t = 4 s, m = 2 kg stepping to 3 kg at t = 2 s; dt = 0.05 s.

The controller is the energy swing-up oracle ``fc.EnergySwingUp`` scheduled on
the *estimates* (as the FERL ensemble is), so the estimator is in the loop.
Measurements carry the noise of a 16-bit-class encoder (sigma_theta = 3.3e-5
rad, sigma_omega = 1e-3 rad/s).  We compare the paper's plain RLS with the
change-detecting variant that ``fc.create_rls_estimator`` uses by default, and
report the time after each step until both relative errors stay below 2 %.
Writes ``rls_estimates.png`` into ``$FERL_EXAMPLES_OUT`` (``out/examples`` by
default).
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.metrics import time_to_tolerance
from ferl_ctrl.models import pendulum

DT, T_END = 0.05, 10.0
STEPS = {"m": [(2.0, 3.0)], "l": [(4.0, 8.0)]}
EVENTS = (2.0, 4.0)
ENCODER_16BIT = [3.3e-5, 1e-3]      # sigma_theta (rad), sigma_omega (rad/s)
ENCODER_12BIT = [4.4e-4, 1e-2]


def run(n=1, noise=ENCODER_16BIT, seed=0, **options):
    """Swing up n pendulums (independent noise) with the estimator in the loop."""
    est = fc.ModelEstimator(pendulum.RLS_MODEL, n_batch=n, forgetting=0.998,
                            params0={"l": 6.0, "m": 2.5}, dt=DT, **options)
    loop = fc.EstimatorInTheLoop(fc.EnergySwingUp(u_max=50.0, dt=DT), est, u_max=50.0)
    res = fc.rollout(pendulum.plant(u_max=50.0), loop, {"l": 7.0, "m": 2.0},
                     np.tile([np.pi, 0.0], (n, 1)), int(round(T_END / DT)), dt=DT,
                     schedule=STEPS, noise_std=noise, seed=seed)
    res.extra["n_alarms"] = res.extra["alarm"].sum(axis=1)   # the rollout kept "estimates"
    return res


def settle(res):
    """Seconds after each step until both errors stay below 2 % (N, 2)."""
    t = res.time[:-1]
    return time_to_tolerance(t, res.extra["estimates"], res.params[:, :-1], EVENTS)


# %%
# One run of each, plotted against the truth
# ------------------------------------------
# The grey band is the 2 % tolerance around the true value; the dotted
# lines mark the two steps.  The first second, while the pendulum starts to
# swing and the regressors carry little information, has large transients;
# the axes are limited to the parameter range of interest so the
# convergence to the band stays readable (the transients leave the axes).
plain = run(change_detection=False, regression="difference")   # the paper's RLS
cd = run()                                                       # the FERL-loop default

fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5))
units = {"l": "m", "m": "kg"}
fc.plotting.plot_estimates(plain, axes=axes, tol=0.02, label="plain RLS (paper)",
                           style={"color": "tab:orange"}, units=units)
fc.plotting.plot_estimates(cd, axes=axes, label="default (change detection)",
                           style={"color": "tab:blue"}, units=units)
for ax in axes:
    for t0 in EVENTS:
        ax.axvline(t0, color="0.6", ls=":", lw=0.8)
axes[0].set_ylim(5.0, 9.5)
axes[1].set_ylim(0.0, 4.5)
axes[0].legend(loc="lower right", fontsize="small", ncol=2)
axes[0].set_title("RLS estimates in the swing-up loop, forgetting 0.998, "
                  "16-bit-class encoder noise", fontsize=10)
fig.tight_layout()
out = os.environ.get("FERL_EXAMPLES_OUT", "out/examples")
os.makedirs(out, exist_ok=True)
fig.savefig(os.path.join(out, "rls_estimates.png"), dpi=120)

for name, res in (("plain RLS", plain), ("change detection", cd)):
    t1, t2 = settle(res)[0]
    print(f"{name:18s}: time to 2 % after the m step {t1:.2f} s, after the l step {t2:.2f} s "
          f"(alarms: {res.extra['n_alarms'][0]})")

# %%
# Over noise seeds and encoders
# -----------------------------
# Ten independent noise realisations per case, all in one batched rollout.
rows = [("plain, difference (paper)", dict(change_detection=False, regression="difference")),
        ("CD, difference", dict(regression="difference")),
        ("CD, integral", dict(regression="integral", change_isolation=False)),
        ("CD, double + isolation (default)", dict())]
for noise_name, noise in (("noise-free", None), ("16-bit", ENCODER_16BIT),
                          ("12-bit", ENCODER_12BIT)):
    for name, opts in rows:
        tt = settle(run(n=10, noise=noise, seed=1, **opts))
        med, worst = np.median(tt, axis=0), np.max(tt, axis=0)
        print(f"{noise_name:10s} {name:26s} median {med[0]:5.2f} / {med[1]:5.2f} s, "
              f"worst {worst[0]:5.2f} / {worst[1]:5.2f} s  (m step / l step)")
