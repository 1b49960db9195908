"""The validated fusion (beyond the paper) on a shipped bank: held-out and grid failure.

For one bank (``pendulum-c10`` by default):

1. a :class:`ferl_ctrl.ValidityMap` is built on ``n_validation`` random
   validation plants of the space (seed :data:`ferl_ctrl.validity.VALIDITY_SEED`,
   never a test plant): every policy of the bank alone swings up each plant at
   the evaluation's torque limit; ``k`` is chosen by leave-one-out on these
   plants (the table is kept);
2. on the test plants -- the held-out sample
   (:func:`~ferl_ctrl.experiments.failures.heldout_plants`, 1000 plants) and
   the paper's 1600-plant grid -- the methods ``"ferl"`` (the paper's fusion
   with the agreement rule), ``"nearest"``, ``"validated"``
   (:class:`~ferl_ctrl.ValidatedEnsemble`), ``"best_single"`` (the bank's
   policy that fails least *on the validation plants*, alone) and
   ``"oracle"`` are run in one batched rollout each;
3. each method's failure carries a 95 % Wilson interval and its
   failure-vs-tolerance curve; ``"validated"`` is compared, paired by plant,
   with ``"ferl"``, ``"nearest"`` and ``"best_single"`` (exact McNemar, Holm
   over the three);
4. the map's cost: environment steps (N x K x horizon) and wall time, beside
   the bank's training cost from its manifest.

``ferl reproduce validated [bank] [out_dir]`` (or ``ferl
reproduce validated-c10`` / ``validated-c30``) writes ``validated.json``; with
``--ship`` the map is also written into the shipped bank's folder as
``validity.json``.

The held-out sample of step 2 has been the test set of more than 15
configurations, so a figure on it is optimistic for whichever configuration was
kept.  :func:`run_validated_fresh` (``ferl reproduce validated-fresh``) measures the
shipped banks, with their shipped maps, on
:data:`FRESH_PLANTS` fresh random plants of the box (seed :data:`FRESH_SEED`,
never used before) and writes ``docs/results/validated-fresh/validated-fresh.json``.
"""

import json
import os
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

from .. import safeio
from ..stats import holm, mcnemar_exact, wilson_interval
from ..validity import K_CANDIDATES, N_VALIDITY, VALIDITY_SEED

__all__ = ["ValidatedConfig", "run_validated", "run_validated_fresh", "FRESH_SEED",
           "FRESH_PLANTS", "main"]

METHODS = ("ferl", "nearest", "validated", "best_single", "oracle")
"""Methods of :func:`run_validated`."""
FRESH_SEED = 20261228
"""SeedSequence entropy of the fresh test plants of :func:`run_validated_fresh`: drawn
for issue 28 and never used before (not in training, validation, selection,
refinement, nor in any earlier test set: the held-out sample
:data:`~ferl_ctrl.experiments.failures.HELDOUT_SEED` was reused for more than 15
configurations)."""
FRESH_PLANTS = 2000
"""Fresh test plants of :func:`run_validated_fresh`."""
FRESH_COMMAND = "ferl reproduce validated-fresh"
"""The command that writes ``docs/results/validated-fresh/validated-fresh.json``."""


@dataclass
class ValidatedConfig:
    """Settings of :func:`run_validated` (the failure statistics' values by default)."""

    n_validation: int = N_VALIDITY
    """Random validation plants of the map."""
    seed: int = VALIDITY_SEED
    """Their seed."""
    candidates: tuple = K_CANDIDATES
    """Neighbour counts tried by leave-one-out."""
    heldout: int = 1000
    """Held-out test plants."""
    grid: int = 40
    """Grid test plants per axis."""
    u_max: float = 50.0
    """Torque limit (N m) of the validation and test plants."""
    agreement_tol: float = 0.5
    """Agreement threshold of ``"ferl"`` (fraction of the action range)."""


def _measure(pre, vmap, best, psi, cfg):
    """Failure of every method of :data:`METHODS` on the plants ``psi`` (None: the grid).

    Returns ``({"n", "methods" -> method -> {failure, failures, lo, hi (Wilson 95 %),
    failure_vs_tol, median_offset_success}}, {"validated vs m" -> McNemar with Holm})``.
    """
    from ..metrics import final_offset
    from ..models import pendulum
    from ..sim import rollout
    from .failures import FailureConfig, evaluate_offsets, offset_summary

    fcfg = FailureConfig(grid=cfg.grid, u_max=cfg.u_max, agreement_tol=cfg.agreement_tol,
                         methods=("ferl", "nearest", "ferl_validated", "oracle"))
    plant = pendulum.plant(u_max=cfg.u_max)
    psi, off = evaluate_offsets(pre.bank, pre.partition, None, fcfg, psi=psi, validity=vmap)
    off["validated"] = off.pop("ferl_validated")
    x0 = np.tile([np.pi, 0.0], (psi.shape[0], 1))
    off["best_single"] = final_offset(rollout(plant, lambda x, p: pre.bank[best](x), psi,
                                              x0, fcfg.steps), hold=fcfg.hold)
    n = psi.shape[0]
    rows = {}
    for method in METHODS:
        s = offset_summary(off[method], fcfg.tol)
        k_fail = int(round(s["failure"] * n))
        lo, hi = wilson_interval(k_fail, n)
        rows[method] = {"failure": s["failure"], "failures": k_fail, "lo": lo, "hi": hi,
                        "failure_vs_tol": s["failure_vs_tol"],
                        "median_offset_success": s["median_offset_success"]}
    ok = {m: np.asarray(off[m]) <= fcfg.tol for m in METHODS}
    tests = {f"validated vs {m}": mcnemar_exact(ok["validated"], ok[m])
             for m in ("ferl", "nearest", "best_single")}
    adj = holm([t["p"] for t in tests.values()])
    for t, p in zip(tests.values(), adj):
        t["p_holm"] = float(p)
    return {"n": n, "methods": rows}, tests


def run_validated(bank="pendulum-c10", config=None, out_dir=None):
    """Build a bank's validity map and measure the validated fusion.

    Parameters
    ----------
    bank : str or Pretrained, optional
        A shipped bank's name, a folder in the pretrained layout (e.g. an
        earlier shipped bank taken from git history) or a loaded bank (with
        a partition).
    config : ValidatedConfig, optional
    out_dir : str, optional
        Writes ``validated.json`` there.

    Returns
    -------
    dict
        ``config``, ``map`` (k, leave-one-out table, validation failure of each
        policy), ``sets`` (per test set: ``n`` and per method ``failure``,
        ``lo``, ``hi``, ``failure_vs_tol``, ``median_offset_success``),
        ``paired`` (per set: McNemar of validated vs each other method, Holm),
        ``cost`` and, not written, ``validity`` (the map).
    """
    from .. import pretrained
    from ..exceptions import FerlArgument
    from ..models import pendulum
    from ..validity import build_validity_map
    from .failures import HELDOUT_SEED, heldout_plants
    from .trial_summary import manifest_cost

    cfg = config or ValidatedConfig()
    pre = pretrained.load_ref(bank) if isinstance(bank, (str, os.PathLike)) else bank
    if pre.partition is None:
        raise FerlArgument(f"{pre.name}: the validated fusion needs a bank with a partition")
    task = pendulum.swingup_task(u_max=cfg.u_max)
    t0 = time.perf_counter()
    vmap = build_validity_map(task, pre.bank, cfg.n_validation, seed=cfg.seed,
                              candidates=cfg.candidates)
    map_time = time.perf_counter() - t0
    best = int(np.argmin(vmap.failure_of_each()))       # chosen on the validation plants
    sets, paired = {}, {}
    for name, psi in (("heldout", heldout_plants(cfg.heldout, HELDOUT_SEED)), ("grid", None)):
        sets[name], paired[name] = _measure(pre, vmap, best, psi, cfg)
    steps = int(vmap.n_plants * vmap.n_policies * task.steps)
    made = pre.manifest.get("pretrain") or {}
    out = {"bank": pre.name, "config": asdict(cfg),
           "trained": {"seed": (made.get("agent") or {}).get("seed"),
                       "validation": made.get("validation"),
                       "n_clusters": len(pre.bank),
                       "refined_from": pre.manifest.get("refined_from")},
           "interval": "Wilson score, 95 %",
           "paired_test": "exact McNemar on the plants, Holm over the three comparisons",
           "map": {"k": vmap.k, "loo": {str(k): v for k, v in vmap.loo.items()},
                   "n_validation": vmap.n_plants, "tol": vmap.tol,
                   "validation_failure_each": vmap.failure_of_each().tolist(),
                   "best_single": best},
           "sets": sets, "paired": paired,
           "cost": {"map_env_steps": steps, "map_wall_time_s": map_time,
                    "bank_training": manifest_cost(pre.manifest or {})},
           "validity": vmap}
    if out_dir is not None:
        safeio.write_json(os.path.join(out_dir, "validated.json"),
                          {k: v for k, v in out.items() if k != "validity"}, indent=2)
    return out


def run_validated_fresh(banks=("pendulum-c10", "pendulum-c30"), n=FRESH_PLANTS,
                        seed=FRESH_SEED, config=None, out_dir=None):
    """The validated fusion of shipped banks on fresh random plants of the box.

    Each bank is run with its *shipped* validity map (``validity.json``; built
    on validation plants only) and its best single policy chosen on those
    validation plants, on ``n`` plants drawn uniformly from the paper's box
    with :func:`~ferl_ctrl.experiments.failures.heldout_plants` and seed
    ``seed`` -- by default :data:`FRESH_SEED`, a seed no earlier experiment
    used, so no choice of method, bank or setting has seen these plants.

    Parameters
    ----------
    banks : sequence of str, optional
        Shipped banks (with a validity map).
    n : int, optional
        Fresh plants (:data:`FRESH_PLANTS`).
    seed : int, optional
        Their SeedSequence entropy.
    config : ValidatedConfig, optional
        Torque limit and agreement threshold (its test-set fields are not used).
    out_dir : str, optional
        Writes ``validated-fresh.json`` there.

    Returns
    -------
    dict
        ``plants`` (``n``, ``seed``, ``box``), ``banks`` -> bank -> ``{"map",
        "methods" -> method -> {failure, failures, lo, hi, ...}, "paired"}``
        (Wilson 95 % intervals; exact McNemar of validated vs the others, Holm
        over the three), ``command`` and ``wall_time_s``.

    Raises
    ------
    FerlArgument
        A bank without a validity map or partition.

    Examples
    --------
    Five fresh plants (the reported run uses 2000):

    >>> r = run_validated_fresh(("pendulum-c10",), n=5)
    >>> r["plants"]["n"], r["plants"]["seed"] == FRESH_SEED
    (5, True)
    >>> m = r["banks"]["pendulum-c10"]["methods"]["validated"]
    >>> m["failures"] <= 5 and m["lo"] <= m["failure"] <= m["hi"]
    True
    """
    from .. import pretrained
    from ..checks import positive_int
    from ..exceptions import FerlArgument
    from ..models import pendulum
    from .failures import heldout_plants

    cfg = config or ValidatedConfig()
    n = positive_int(n, "n")
    seed = positive_int(seed, "seed", minimum=0)
    psi = heldout_plants(n, seed)
    t0 = time.perf_counter()
    out = {"format": "ferl-validated-fresh/1", "command": FRESH_COMMAND,
           "plants": {"n": n, "seed": seed, "drawn": "heldout_plants(n, seed): uniform over "
                      "the box, numpy.random.SeedSequence(seed)",
                      "box": {k: [float(v) for v in b]
                              for k, b in pendulum.default_space().bounds.items()}},
           "config": {"u_max": cfg.u_max, "agreement_tol": cfg.agreement_tol,
                      "grid": cfg.grid},
           "interval": "Wilson score, 95 %",
           "paired_test": "exact McNemar on the plants, Holm over the three comparisons",
           "banks": {}}
    for name in banks:
        pre = pretrained.load_ref(name)
        if pre.partition is None or pre.validity is None:
            raise FerlArgument(f"{pre.name}: the validated fusion needs a bank with a "
                               f"partition and a validity map (validity.json)")
        vmap = pre.validity
        best = int(np.argmin(vmap.failure_of_each()))
        rows, tests = _measure(pre, vmap, best, psi, cfg)
        out["banks"][pre.name] = {
            "map": {"k": vmap.k, "n_validation": vmap.n_plants, "tol": vmap.tol,
                    "best_single": best},
            "methods": rows["methods"], "paired": tests}
    out["wall_time_s"] = time.perf_counter() - t0
    if out_dir is not None:
        safeio.write_json(os.path.join(out_dir, "validated-fresh.json"), out, indent=2)
    return out


def main(argv=None):
    """``ferl reproduce validated [bank] [out_dir] [--ship]``.

    ``bank``: a shipped name (default ``pendulum-c10``; ``out_dir`` defaults to
    ``docs/results/validated-c{K}``, ``--ship`` writes the map into the
    shipped folder) or a bank folder (then ``out_dir`` is required).
    ``--fresh [out_dir]``: :func:`run_validated_fresh` of the shipped
    ``pendulum-c10`` and ``pendulum-c30`` (``out_dir`` defaults to
    ``docs/results/validated-fresh``).
    """
    from .. import pretrained
    from ..exceptions import FerlValueError
    from .cli_args import FerlArgumentParser

    ap = FerlArgumentParser(prog="ferl reproduce validated",
                            description="The validity map and the validated fusion of a bank "
                                        "(or, with --fresh, of both shipped banks on fresh "
                                        "plants).")
    ap.add_argument("paths", nargs="*", metavar="[BANK] [OUT]",
                    help="a shipped name (default pendulum-c10; OUT defaults to "
                         "docs/results/validated-cK) or a bank folder (then OUT is needed); "
                         "with --fresh only OUT (default docs/results/validated-fresh)")
    ap.add_argument("--ship", action="store_true",
                    help="also write the map into the shipped bank's folder")
    ap.add_argument("--fresh", action="store_true",
                    help="run_validated_fresh of the shipped pendulum-c10 and pendulum-c30")
    opts = ap.parse_args(sys.argv[1:] if argv is None else argv)
    args = list(opts.paths)
    if len(args) > (1 if opts.fresh else 2):
        ap.error(f"too many paths: {' '.join(args)}")
    if opts.fresh:
        out_dir = args[0] if args else os.path.join("docs", "results", "validated-fresh")
        res = run_validated_fresh(out_dir=out_dir)
        print(json.dumps({b: {m: f"{r['failures']}/{res['plants']['n']} = "
                              f"{100 * r['failure']:.2f} % [{100 * r['lo']:.2f}, "
                              f"{100 * r['hi']:.2f}]" for m, r in v["methods"].items()}
                          for b, v in res["banks"].items()}, indent=2))
        print(f"written to {out_dir}")
        return 0
    ship = opts.ship
    bank = args[0] if args else "pendulum-c10"
    shipped = bank in pretrained.available() and not os.path.isdir(bank)
    if len(args) < 2 and not shipped:
        raise FerlValueError(f"give an output folder for the bank folder {bank!r}")
    if ship and not shipped:
        raise FerlValueError(f"--ship writes into a shipped bank; {bank!r} is not one of "
                             f"{pretrained.available()}")
    out_dir = args[1] if len(args) > 1 else os.path.join(
        "docs", "results", bank.replace("pendulum-", "validated-"))
    res = run_validated(bank, out_dir=out_dir)
    if ship:
        pre = pretrained.load(bank)
        pretrained.save(os.path.join(pretrained.root(), bank), pre.bank, pre.partition,
                        pre.manifest, validity=res["validity"])
    print(json.dumps({s: {m: round(100 * r["failure"], 2) for m, r in v["methods"].items()}
                      for s, v in res["sets"].items()}, indent=2))
    print(f"k = {res['map']['k']}; written to {out_dir}")
    return 0
