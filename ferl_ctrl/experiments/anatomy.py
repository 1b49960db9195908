"""Why an ensemble fails: the anatomy of its failures on a plant set.

For every plant a controller fails on (the swing-up test of
:func:`ferl_ctrl.swingup_success`: :math:`|\\operatorname{wrap}\\theta| \\le` ``tol``
over the final ``hold`` seconds), this records *how* it fails:

* ``first_upright_s``: the first time the angle is within ``tol`` (None: never);
  a failure that gets there after the start of the final window,
  ``deadline_s = T - hold``, and then stays is **late**, not unstable;
* ``final_abs_theta``: :math:`|\\operatorname{wrap}\\theta|` at the end;
* ``torque_ratio``: :math:`u_{\\max}/(m g l)`, the pendulum's dimensionless
  torque (it sets how many pump swings a swing-up needs);
* ``cell`` (largest membership) and ``solved_by``: how many single policies of
  the bank swing that plant up on their own.

The summary gives the share of late failures, the range of the torque ratio
over the failures and the counts per cell.  ``"capture"`` gives, over *all* the
plants, when the ensemble and the model-based oracle
(:class:`~ferl_ctrl.EnergySwingUp`, the same torque limit) capture the
pendulum for good (:func:`ferl_ctrl.swingup_time`): quantiles, and the share of
plants that would fail a test asking for the capture ``m`` seconds before the
deadline (:data:`MARGINS`), i.e. how much slack the plants leave and how much the
ensemble uses (the evidence for ``DDPGConfig.success_margin``).  ``python -m
ferl_ctrl.experiments.anatomy --bank pendulum-c10 --out DIR`` writes
``anatomy.json`` for a bank on the held-out plants of
:func:`ferl_ctrl.experiments.failures.heldout_plants` (or the paper's grid).

Examples
--------
>>> import numpy as np, ferl_ctrl as fc
>>> from ferl_ctrl.experiments.anatomy import failure_anatomy
>>> from ferl_ctrl.experiments.failures import center_oracle_bank
>>> from ferl_ctrl.models import pendulum
>>> part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=pendulum.default_space())
>>> rec = failure_anatomy(center_oracle_bank(part), part, [[6.2, 0.6], [7.9, 2.4]],
...                       steps=240, agreement_tol=None)       # a 12 s horizon
>>> s = rec["summary"]
>>> s["n_failures"], s["late"], s["deadline_s"], rec["failures"][0]["first_upright_s"]
(1, 1, 7.0, 11.8)
"""

import argparse
import os

import numpy as np

from .. import safeio
from ..exceptions import FerlArgument

__all__ = ["failure_anatomy", "main"]

FORMAT = "ferl-failure-anatomy/1"
MARGINS = (0.0, 0.5, 1.0, 2.0, 3.0)
"""Head starts (s) of the ``"capture"`` summary's stricter tests."""


def failure_anatomy(bank, partition, plants, u_max=50.0, steps=400, tol=0.1, hold=5.0,
                    fusion="fcm", agreement_tol=0.5):
    """Per-failure record of a fuzzy ensemble on ``plants``.

    Parameters
    ----------
    bank : PolicyBank
    partition : FuzzyPartition
    plants : array_like (N, 2)
        Pendulum parameters ``(l, m)``.
    u_max : float, optional
        Torque limit (N m).
    steps : int, optional
        Samples per episode (0.05 s each).
    tol, hold : float, optional
        The success test: within ``tol`` rad over the final ``hold`` s.
    fusion : str, optional
        Of the :class:`~ferl_ctrl.FuzzyEnsemble`.
    agreement_tol : float or None, optional
        Agreement threshold as a fraction of the action range (as in the
        trials; None: off).

    Returns
    -------
    dict
        ``"failures"`` (one dict per failing plant, see the module docs),
        ``"summary"`` and ``"settings"``.

    Examples
    --------
    Model-based stand-ins for a bank of three policies on a 3 x 3 grid (20 s episodes):

    >>> import ferl_ctrl as fc
    >>> from ferl_ctrl.experiments.failures import center_oracle_bank
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    >>> rec = failure_anatomy(center_oracle_bank(part), part, space.grid(3))
    >>> s = rec["summary"]
    >>> s["n_failures"], s["late"], s["per_cell"], s["solved_by_a_single"]
    (3, 0, [0, 1, 2], 1)
    >>> [(r["l"], r["m"], round(r["first_upright_s"], 2), r["stays_after"])
    ...  for r in rec["failures"]]                   # upright once, then lost
    [(7.0, 2.5, 10.95, False), (8.0, 1.5, 10.0, False), (8.0, 2.5, 12.1, False)]
    >>> s["capture"]["oracle"]["failure_with_margin"]["3"]   # 1 of 9 captured after 12 s
    0.1111111111111111
    """
    from ..angles import wrap_angle
    from ..bank import PolicyBank
    from ..ensemble import FuzzyEnsemble
    from ..models import pendulum
    from ..models.pendulum.swingup import EnergySwingUp
    from ..params import as_param_array
    from ..sim import rollout

    if not isinstance(bank, PolicyBank):
        raise FerlArgument(f"bank must be a PolicyBank, got {type(bank).__name__}")
    plant = pendulum.plant(u_max=u_max)
    psi, _ = as_param_array(plants, plant.param_names, where="plants")
    dt = plant.dt
    window = int(round(hold / dt)) + 1          # the samples of swingup_success's window
    ens = FuzzyEnsemble(bank, partition, fusion=fusion, agreement_tol=agreement_tol,
                        agreement_units="range" if agreement_tol is not None else "action",
                        check_centers=False, param_names=("l", "m"))
    x0 = np.array([np.pi, 0.0])

    def angles(controller, p):
        res = rollout(plant, controller, p, x0, steps)
        return np.nan_to_num(np.abs(wrap_angle(res.states[:, :, 0])), nan=np.inf)

    th = angles(ens, psi)
    fail = th[:, -window:].max(1) > tol
    deadline = (steps + 1 - window) * dt
    capture = {"ferl": _capture(th, dt, tol, deadline),
               "oracle": _capture(angles(EnergySwingUp(u_max=u_max), psi), dt, tol, deadline)}
    bad = psi[fail]
    solved = np.zeros(len(bad), dtype=int)
    if len(bad):
        for pol in bank:
            solved += angles(pol, bad)[:, -window:].max(1) <= tol
    cells = partition.nearest(bad) if len(bad) else np.zeros(0, int)
    rows = []
    for i, j in enumerate(np.flatnonzero(fail)):
        inside = np.flatnonzero(th[j] <= tol)
        first = None if inside.size == 0 else float(inside[0] * dt)
        stays = inside.size > 0 and bool(np.all(th[j, inside[0]:] <= tol))
        rows.append({
            "l": float(psi[j, 0]), "m": float(psi[j, 1]),
            "torque_ratio": float(u_max / (pendulum.G * psi[j, 0] * psi[j, 1])),
            "first_upright_s": first, "stays_after": stays,
            "late": bool(first is not None and first > deadline and stays),
            "final_abs_theta": float(th[j, -1]),
            "offset": float(th[j, -window:].max()),
            "cell": int(cells[i]), "solved_by": int(solved[i]),
        })
    ratios = [r["torque_ratio"] for r in rows]
    lateness = [r["first_upright_s"] - deadline for r in rows if r["late"]]
    summary = {
        "n_plants": int(len(psi)), "n_failures": len(rows),
        "failure": float(fail.mean()) if len(psi) else 0.0,
        "late": int(sum(r["late"] for r in rows)),
        "never_upright": int(sum(r["first_upright_s"] is None for r in rows)),
        "lateness_s": _range(lateness),
        "torque_ratio": _range(ratios),
        "per_cell": np.bincount(cells, minlength=len(bank)).tolist(),
        "solved_by_a_single": int(sum(r["solved_by"] > 0 for r in rows)),
        "deadline_s": float(deadline),
        "capture": capture,
    }
    settings = {"u_max": float(u_max), "steps": int(steps), "tol": float(tol),
                "hold": float(hold), "fusion": fusion, "agreement_tol": agreement_tol,
                "n_clusters": len(bank)}
    return {"format": FORMAT, "settings": settings, "summary": summary, "failures": rows}


def _capture(theta, dt, tol, deadline):
    """Capture-time quantiles (s) and the failure share under each head start of MARGINS."""
    from ..metrics import swingup_time

    t = swingup_time(theta, dt=dt, tol=tol)              # inf: never captured
    srt = np.sort(t)                                     # order statistics (inf-safe)
    q = [srt[max(int(np.ceil(p * len(t))) - 1, 0)] for p in (0.5, 0.9, 0.99)]
    return {"median_s": _num(q[0]), "p90_s": _num(q[1]), "p99_s": _num(q[2]),
            "max_s": _num(t.max()) if t.size else None,
            "failure_with_margin": {f"{m:g}": float(np.mean(t > deadline - m + 1e-9))
                                    for m in MARGINS}}


def _num(v):
    return float(v) if np.isfinite(v) else None


def _range(values):
    if not values:
        return None
    v = np.asarray(values, float)
    return {"min": float(v.min()), "median": float(np.median(v)), "max": float(v.max())}


def main(argv=None):
    """Command line: the failure anatomy of saved banks (JSON)."""
    from .. import pretrained
    from .failures import HELDOUT_SEED, heldout_plants

    ap = argparse.ArgumentParser(prog="ferl reproduce anatomy",
                                 description="Why an ensemble fails: per-failure records.")
    ap.add_argument("--bank", action="append", required=True,
                    help="a shipped name or a bank folder (repeat for several)")
    ap.add_argument("--plants", default="heldout", choices=["heldout", "grid", "selection"],
                    help="held-out random plants (1000, test seed), the paper's 1600 grid, or "
                         "the 2000 selection plants (not test plants)")
    ap.add_argument("--out", required=True, help="output folder (anatomy.json)")
    args = ap.parse_args(argv)
    from ..models import pendulum

    if args.plants == "heldout":
        plants = heldout_plants(1000, HELDOUT_SEED)
    elif args.plants == "grid":
        plants = pendulum.default_space().grid(40)
    else:
        from .select import selection_plants

        plants = selection_plants()
    out = {"format": FORMAT, "plants": args.plants, "banks": {}}
    for src in args.bank:
        pre = pretrained.load_ref(src, "--bank")
        rec = failure_anatomy(pre.bank, pre.partition, plants)
        out["banks"][os.path.basename(os.path.normpath(src))] = rec
        s = rec["summary"]
        print(f"{src}: {s['n_failures']}/{s['n_plants']} failures, {s['late']} late, "
              f"torque ratio {s['torque_ratio']}; failure with a head start (s) "
              + ", ".join(f"{k}: {s['capture']['ferl']['failure_with_margin'][k]:.3f} "
                          f"(oracle {s['capture']['oracle']['failure_with_margin'][k]:.3f})"
                          for k in s["capture"]["ferl"]["failure_with_margin"]))
    safeio.write_json(os.path.join(args.out, "anatomy.json"), out)
    return 0
