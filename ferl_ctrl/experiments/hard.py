"""The hard family: a pendulum box that one policy cannot cover (issue 28).

On the paper's box (l in [6, 8] m, m in [0.5, 2.5] kg) every reasonable
controller, one policy included, fails about 1 %: the inertia :math:`m l^2`
spans only 9x.  This module chooses, on *box-selection plants* only (drawn with
:data:`BOX_SEED`, never a test plant), a wider box where the model-based oracle
with the true parameters still swings up (almost) every plant while no single
parameter-blind controller can: light short pendulums need small, fast gains
and heavy long ones several full-torque pumps.

:func:`select_box` measures each candidate of :data:`CANDIDATES` (ordered from
the smallest change of the paper's box to the largest):

* ``oracle`` -- :class:`~ferl_ctrl.EnergySwingUp` with the true parameters;
* ``best_center_oracle`` / ``nearest_center_oracle`` -- the same swing-up
  designed for each of K fuzzy centres and applied with its fixed parameters
  (the best one alone, and the nearest centre's): a model-based stand-in for a
  local policy, available before any training;

and keeps the first candidate whose oracle fails at most
:data:`ORACLE_MAX` (Wilson upper bound) and whose best centre-oracle fails at
least :data:`SINGLE_MIN`.  :data:`HARD_BOX` is that choice (the committed
``docs/results/hard-box/selection.json`` is its record).
:func:`confirm_box` repeats the single-policy criterion with trained
policies on the same box-selection plants.

The trials on the box use :func:`ferl_ctrl.experiments.trials.run_trials`
with ``box=HARD_BOX`` (:func:`hard_trials_config`): the same test sets (the
40 x 40 grid and 1000 held-out plants, now of the hard box), methods and
paired statistics as on the paper's box.

:func:`run_hard_adaptation` is the time-varying family on the box: random step
and ramp profiles of l and m inside it
(:func:`ferl_ctrl.experiments.time_varying.run_adaptation` with
``AdaptationConfig(box=HARD_BOX)``), FERL + RLS against FERL held at a fixed guess
(the box's centre) and FERL on the true parameters, for a trained bank.

Command line: ``ferl reproduce hard-box``, ``ferl reproduce hard-c10``,
``ferl reproduce hard-c30``, ``ferl reproduce hard-time-varying``.
"""

import os
import time

import numpy as np

from ..checks import positive, positive_int
from ..exceptions import FerlValueError

__all__ = ["HARD_BOX", "BOX_SEED", "CANDIDATES", "ORACLE_MAX", "SINGLE_MIN", "HARD_STEPS",
           "select_box", "confirm_box", "hard_trials_config", "box_markdown",
           "write_selection", "write_confirmation", "run_hard_adaptation"]

HARD_BOX = {"l": [1.0, 8.0], "m": [0.5, 2.5]}
"""The hard family: l in [1, 8] m, m in [0.5, 2.5] kg (the paper's masses and heavy
corner, lengths down to 1 m; inertia 0.5-160 kg m^2, a 320x range)."""
BOX_SEED = 55501
"""Entropy of the box-selection plants (``SeedSequence``); no training, validation or
test draw uses it."""
CANDIDATES = (
    {"l": [6.0, 8.0], "m": [0.5, 2.5]},
    {"l": [2.0, 8.0], "m": [0.2, 2.5]},
    {"l": [1.0, 8.0], "m": [0.5, 2.5]},
    {"l": [0.5, 8.0], "m": [0.5, 2.5]},
    {"l": [1.0, 8.0], "m": [0.1, 2.5]},
    {"l": [1.0, 10.0], "m": [0.1, 3.0]},
)
"""Boxes tried by :func:`select_box`, from the smallest change of the paper's box to the
largest (the first is the paper's own)."""
ORACLE_MAX = 0.01
"""Largest failure of the oracle with true parameters a hard box may have (Wilson upper
bound on the box-selection plants)."""
SINGLE_MIN = 0.15
"""Smallest failure of the best single controller a hard box must have."""
HARD_STEPS = 40_000
"""Environment steps per agent of the hard-family trials (the DR policy gets K x this);
below the paper-box trials' 60 000 so that a K = 10 trial fits well inside a session."""


def _space(box):
    from .pretrain import pendulum_box

    return pendulum_box(box)


def _failure(plant, ctrl, psi, steps, tol, hold):
    from ..metrics import final_offset, success_within
    from ..sim import rollout

    x0 = np.tile([np.pi, 0.0], (psi.shape[0], 1))
    off = final_offset(rollout(plant, ctrl, psi, x0, steps), hold=hold)
    return int(np.sum(~success_within(off, tol)))


def _rate(k, n):
    from ..stats import wilson_interval

    lo, hi = wilson_interval(k, n)
    return {"failed": int(k), "n": int(n), "failure": k / n, "wilson95": [float(lo), float(hi)]}


def select_box(candidates=CANDIDATES, n=2000, n_clusters=10, u_max=50.0, seed=BOX_SEED,
               steps=400, tol=0.1, hold=5.0):
    """Measure candidate boxes on box-selection plants and choose the hard one.

    Parameters
    ----------
    candidates : sequence of dict, optional
        Boxes ``{"l": [lo, hi], "m": [lo, hi]}``, in order of preference.
    n : int, optional
        Box-selection plants per candidate, uniform over it.
    n_clusters : int, optional
        K of the fuzzy partition whose centres the centre-oracles use.
    u_max : float, optional
        Torque limit (N m).
    seed : int, optional
        Entropy of the box-selection plants.
    steps, tol, hold : optional
        The success test (samples, rad, s): the trials' own.

    Returns
    -------
    dict
        ``"candidates"``: per box its torque ratio and inertia ranges, the
        ``oracle``, ``best_center_oracle`` (with its index) and
        ``nearest_center_oracle`` failures (count, n, share, Wilson 95 %
        interval) and whether it ``passes``; ``"chosen"``: the first box that
        passes (None if none does) and ``"rule"``.

    Examples
    --------
    The paper's box is not hard: its best fixed-parameter swing-up fails little.

    >>> res = select_box(candidates=({"l": [6, 8], "m": [0.5, 2.5]},), n=40, n_clusters=3)
    >>> c = res["candidates"][0]
    >>> c["oracle"]["failed"], c["passes"], res["chosen"]
    (0, False, None)
    """
    from ..ensemble import FuzzyEnsemble
    from ..fuzzy import fcm
    from ..models import pendulum
    from .failures import center_oracle_bank
    from .pretrain import check_box

    n = positive_int(n, "n", 1)
    n_clusters = positive_int(n_clusters, "n_clusters", 2)
    u_max = positive(u_max, "u_max")
    if isinstance(candidates, dict) or not candidates:
        raise FerlValueError(f"candidates must be a non-empty sequence of boxes, got "
                             f"{candidates!r}")
    boxes = [check_box(b) for b in candidates]
    plant = pendulum.plant(u_max=u_max)
    out, chosen = [], None
    t0 = time.perf_counter()
    for box in boxes:
        space = _space(box)
        psi = space.sample(n, seed=np.random.SeedSequence(int(seed)))
        part = fcm(space.grid(40), n_clusters, space=space, seed=0)
        bank = center_oracle_bank(part, u_max=u_max)
        oracle = _failure(plant, pendulum.EnergySwingUp(u_max=u_max), psi, steps, tol, hold)
        singles = [_failure(plant, lambda x, p, pol=pol: pol(x), psi, steps, tol, hold)
                   for pol in bank]
        best = int(np.argmin(singles))
        nearest = _failure(plant, FuzzyEnsemble(bank, part, fusion="nearest",
                                                check_centers=False), psi, steps, tol, hold)
        (l0, l1), (m0, m1) = box["l"], box["m"]
        g = pendulum.G
        row = {"box": box,
               "torque_ratio": [u_max / (g * m1 * l1), u_max / (g * m0 * l0)],
               "inertia": [m0 * l0 ** 2, m1 * l1 ** 2],
               "oracle": _rate(oracle, n),
               "best_center_oracle": {**_rate(singles[best], n), "index": best},
               "nearest_center_oracle": _rate(nearest, n)}
        row["passes"] = bool(row["oracle"]["wilson95"][1] <= ORACLE_MAX
                             and row["best_center_oracle"]["failure"] >= SINGLE_MIN)
        if row["passes"] and chosen is None:
            chosen = box
        out.append(row)
    return {"format": "ferl-hard-box/1", "seed": int(seed), "n": n, "n_clusters": n_clusters,
            "u_max": float(u_max), "success": {"steps": steps, "tol": tol, "hold": hold},
            "rule": (f"the first candidate (smallest change of the paper's box first) whose "
                     f"oracle with true parameters fails <= {ORACLE_MAX:.0%} (Wilson upper "
                     f"bound) and whose best fixed-parameter centre swing-up fails >= "
                     f"{SINGLE_MIN:.0%}"),
            "candidates": out, "chosen": chosen, "wall_time_s": time.perf_counter() - t0}


def confirm_box(bank, box=HARD_BOX, n=2000, u_max=50.0, seed=BOX_SEED, steps=400, tol=0.1,
                hold=5.0):
    """Failure of each trained policy alone on the box-selection plants.

    Parameters
    ----------
    bank : PolicyBank
        Trained local policies (parameter-blind static maps).
    box : dict, optional
    n, u_max, seed, steps, tol, hold : optional
        As :func:`select_box`.

    Returns
    -------
    dict
        ``"singles"`` (one rate per policy), ``"best"`` (index and rate) and
        ``"passes"`` (the best fails at least :data:`SINGLE_MIN`).
    """
    from ..models import pendulum

    space = _space(box)
    psi = space.sample(positive_int(n, "n", 1), seed=np.random.SeedSequence(int(seed)))
    plant = pendulum.plant(u_max=positive(u_max, "u_max"))
    singles = [_rate(_failure(plant, lambda x, p, pol=pol: pol(x), psi, steps, tol, hold), n)
               for pol in bank]
    best = int(np.argmin([s["failed"] for s in singles]))
    return {"box": _space(box).bounds, "n": int(n), "seed": int(seed), "singles": singles,
            "best": {"index": best, **singles[best]},
            "passes": bool(singles[best]["failure"] >= SINGLE_MIN)}


def hard_trials_config(n_clusters=10, seeds=(0, 1, 2, 3, 4), dr_seeds=(), **kwargs):
    """The :class:`~ferl_ctrl.experiments.trials_config.TrialsConfig` of the hard-family trials.

    Its banks are trained on :data:`HARD_BOX` with :data:`HARD_STEPS` env steps per
    agent and 64 validation plants per cell; ``kwargs`` are further TrialsConfig fields.

    Examples
    --------
    >>> cfg = hard_trials_config(seeds="0-1")
    >>> cfg.bank.box, cfg.bank.agent.total_steps, cfg.bank.validation, cfg.seeds
    ({'l': [1.0, 8.0], 'm': [0.5, 2.5]}, 40000, 64, (0, 1))
    """
    from .pretrain import PretrainConfig
    from .trials import TrialsConfig

    bank = PretrainConfig(n_clusters=n_clusters, agent={"total_steps": HARD_STEPS},
                          validation=64, box=HARD_BOX)
    return TrialsConfig(bank, seeds=seeds, dr_seeds=dr_seeds, **kwargs)


def box_markdown(selection):
    """The table of :func:`select_box`'s record (failures in %)."""
    def pct(r):
        lo, hi = r["wilson95"]
        return f"{100 * r['failure']:.2f} [{100 * lo:.2f}, {100 * hi:.2f}]"

    lines = [f"Box selection on {selection['n']} plants per box (seed {selection['seed']}), "
             f"K = {selection['n_clusters']}, {selection['u_max']:g} N m. Rule: "
             f"{selection['rule']}.", "",
             "| box | torque ratio | inertia (kg m^2) | oracle (true parameters) % | "
             "best centre swing-up % | nearest centre swing-up % | passes |",
             "|---|---|---|---|---|---|---|"]
    for c in selection["candidates"]:
        b = c["box"]
        lines.append(f"| l {b['l'][0]:g}-{b['l'][1]:g}, m {b['m'][0]:g}-{b['m'][1]:g} | "
                     f"{c['torque_ratio'][0]:.2f}-{c['torque_ratio'][1]:.1f} | "
                     f"{c['inertia'][0]:.2g}-{c['inertia'][1]:.3g} | {pct(c['oracle'])} | "
                     f"{pct(c['best_center_oracle'])} | {pct(c['nearest_center_oracle'])} | "
                     f"{'yes' if c['passes'] else 'no'} |")
    ch = selection["chosen"]
    lines += ["", "Chosen: " + ("none" if ch is None else
                                f"l in [{ch['l'][0]:g}, {ch['l'][1]:g}] m, "
                                f"m in [{ch['m'][0]:g}, {ch['m'][1]:g}] kg")]
    return "\n".join(lines) + "\n"


def write_selection(out_dir, selection):
    """Write ``selection.json`` and ``selection.md`` atomically into ``out_dir``."""
    from .. import safeio

    os.makedirs(out_dir, exist_ok=True)
    safeio.write_json(os.path.join(out_dir, "selection.json"), selection)
    safeio.write_file(os.path.join(out_dir, "selection.md"), box_markdown(selection))
    return safeio.jsonable(selection, "selection", "null")


def write_confirmation(out_dir, banks_dir, n=2000):
    """:func:`confirm_box` for every hard-box bank ``pendulum-c*-s*`` in ``banks_dir``.

    Writes ``confirm.json`` into ``out_dir``: per bank the failure of each policy alone
    on the box-selection plants, the best one and whether it still fails at least
    :data:`SINGLE_MIN` (the box's single-policy criterion, now with trained policies).
    """
    import re

    from .. import pretrained, safeio

    names = sorted(d for d in os.listdir(banks_dir)
                   if re.fullmatch(r"pendulum-c\d+-s\d+", d)
                   and os.path.isfile(os.path.join(banks_dir, d, "manifest.json")))
    if not names:
        raise FerlValueError(f"{banks_dir!r} holds no bank folder pendulum-cK-sS")
    banks = {}
    for name in names:
        pre = pretrained.load(name, path=os.path.join(banks_dir, name))
        if (pre.manifest.get("pretrain") or {}).get("box") != HARD_BOX:
            continue
        banks[name] = confirm_box(pre.bank, n=n)
    if not banks:
        raise FerlValueError(f"no bank in {banks_dir!r} was trained on the hard box "
                             f"{HARD_BOX}")
    rec = {"format": "ferl-hard-confirm/1", "box": HARD_BOX, "single_min": SINGLE_MIN,
           "banks": banks}
    os.makedirs(out_dir, exist_ok=True)
    safeio.write_json(os.path.join(out_dir, "confirm.json"), rec)
    return safeio.jsonable(rec, "confirm", "null")


ADAPTATION_GOALS = {"ferl+rls >= 95 %": ("ferl+rls", None, 0.95),
                    "ferl+rls >= 10 pp above the fixed guess": ("ferl+rls",
                                                                 "ferl (fixed guess)", 0.10)}
"""Goals of the hard time-varying family (issue 28): (method, baseline, margin)."""


def run_hard_adaptation(bank_dir, out_dir=None, n_profiles=500, dr_dir=None,
                        validity_plants=2000):
    """The time-varying family on the hard box for one trained bank.

    Parameters
    ----------
    bank_dir : str
        A bank folder (pretrained layout) trained on :data:`HARD_BOX`.
    out_dir : str, optional
        Writes ``adaptation.json`` and ``adaptation.png``.
    n_profiles : int, optional
        Profiles per split (validation chooses the RLS form, test reports).
    dr_dir : str, optional
        A DR bank folder of the same box (adds ``"dr"``).
    validity_plants : int, optional
        Validation plants of the bank's validity map (adds the
        ``ferl-validated`` controllers; 0: none).

    Returns
    -------
    dict
        :func:`~ferl_ctrl.experiments.time_varying.run_adaptation`'s record
        plus ``"bank"``, ``"box"`` and ``"hard_goals"`` (:data:`ADAPTATION_GOALS`).
    """
    from .. import pretrained
    from ..models import pendulum
    from ..validity import VALIDITY_SEED, build_validity_map
    from .time_varying import AdaptationConfig, _write_adaptation, run_adaptation

    pre = pretrained.load(os.path.basename(os.path.normpath(bank_dir)), path=bank_dir)
    made = (pre.manifest.get("pretrain") or {}).get("box")
    if made != HARD_BOX:
        raise FerlValueError(f"{bank_dir} was trained on the box {made!r}, not the hard box "
                             f"{HARD_BOX}")
    dr = None
    if dr_dir is not None:
        dr = pretrained.load(os.path.basename(os.path.normpath(dr_dir)), path=dr_dir).bank[0]
    vmap = None
    if validity_plants:
        vmap = build_validity_map(pendulum.swingup_task(u_max=50.0), pre.bank,
                                  positive_int(validity_plants, "validity_plants"),
                                  space=_space(HARD_BOX), seed=VALIDITY_SEED)
    cfg = AdaptationConfig(box=HARD_BOX, n_profiles=positive_int(n_profiles, "n_profiles"))
    out = run_adaptation(cfg, bank=pre.bank, partition=pre.partition, dr_policy=dr,
                         validity=vmap)
    rates = {k: v["rate"] for k, v in out["test"]["rates"].items()}
    goals = {}
    for name, (method, base, margin) in ADAPTATION_GOALS.items():
        goals[name] = bool(rates[method] >= (margin if base is None else rates[base] + margin))
    out.update(bank=os.path.basename(os.path.normpath(bank_dir)), box=HARD_BOX,
               hard_goals=goals)
    out.pop("goals", None)              # the paper box's thresholds do not apply here
    if out_dir is not None:
        _write_adaptation(out, out_dir)
    return out
