"""Choose the bank to ship among training trials, on validation plants only.

A set of trials (:mod:`ferl_ctrl.experiments.trials`) gives several banks of
the same configuration.  Which one becomes ``pendulum-c10`` must not be read
off the test sets (the paper's grid, the held-out plants), or the shipped
figures would be the best trial's.  :func:`select_bank` scores every candidate
on its own random sample of the space -- the *selection* plants,
``SeedSequence(SELECT_SEED)``, drawn from no other seed of the project -- and
picks by

0. eligibility: the fused ensemble must swing up every plant at its own fuzzy
   centres (the plants its policies were trained on); a candidate that fails one
   is ranked after every candidate that does not, and is chosen only if no
   candidate is eligible;
1. the fused ensemble's failure share at the success tolerance (0.1 rad) -- the
   candidates whose failures are not significantly more than the best's (exact McNemar
   test on the same plants, two-sided p >= ``alpha``) count as tied with it, since 2000
   plants cannot separate 0.9 % from 1.0 %;
2. among those, the failure share at ``hold_tol`` (0.05 rad: how precisely it holds),
3. then the median final offset of its successes,

and writes the scores and the choice to a JSON file.  A domain-randomisation bank
(one policy, no partition; e.g. the fair DR of the trials) is scored as that policy
alone; having no centres, it is always eligible.  Candidates are all ensembles or
all DR policies, never a mix.  ``--ship NAME`` copies the
chosen bank into the package's shipped banks (:mod:`ferl_ctrl.pretrained`)
with the selection recorded in its manifest.

Command line::

    ferl reproduce select --candidates /work/runs/trials-c10-v64/banks \\
        --out docs/results/select-c10.json [--ship pendulum-c10]

Examples
--------
>>> import numpy as np, ferl_ctrl as fc
>>> from ferl_ctrl.models import pendulum
>>> part = fc.fcm(pendulum.default_space().grid(8), 2, space=pendulum.default_space(), seed=0)
>>> law = fc.EnergySwingUp(u_max=50.0)
>>> swing = fc.CallablePolicy(lambda x: law(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
...                           u_max=50.0)
>>> idle = fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)
>>> cands = {"idle": (fc.PolicyBank([idle, idle]), part),
...          "swing": (fc.PolicyBank([swing, swing]), part)}
>>> sel = select_bank(cands, SelectConfig(n_plants=8))
>>> sel["chosen"], sel["candidates"]["idle"]["failure"]
('swing', 1.0)
"""

import argparse
import datetime
import os
import re
from dataclasses import asdict, dataclass, replace

import numpy as np

from .. import safeio
from ..checks import positive, positive_int
from ..exceptions import FerlArgument, FerlValueError
from .failures import FailureConfig

__all__ = ["SelectConfig", "SELECT_SEED", "selection_plants", "select_bank", "compare_fusions",
           "main"]

SELECT_FORMAT = "ferl-bank-selection/2"
FUSION_ANGLES = (0.3, 0.6, 1.0)
"""Half-widths (rad) of the switched rules that
:func:`ferl_ctrl.experiments.select.compare_fusions` scores by default."""
SELECT_SEED = (7919, 3)
"""Entropy of the selection plants: ``SeedSequence((7919, 3))``.

Not the held-out test seed (:data:`ferl_ctrl.experiments.failures.HELDOUT_SEED`),
not the grid, not the refinement's validation plants (``(7919, 1)``) nor any
trainer's cell validation plants (``SeedSequence([seed, 0xCE11])``).
"""


@dataclass
class SelectConfig:
    """Settings of the selection.

    The episode and success settings default to those of the failure statistics
    (:class:`~ferl_ctrl.experiments.failures.FailureConfig`), so a bank is chosen
    under the test's own rules.

    Examples
    --------
    >>> cfg = SelectConfig(n_plants=8, seed=3)
    >>> cfg.n_plants, cfg.seed, cfg.steps, cfg.tol, cfg.hold_tol    # the seed as a tuple
    (8, (3,), 400, 0.1, 0.05)
    >>> SelectConfig(alpha=1.5)
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: alpha must be a probability in (0, 1), got 1.5
    """

    n_plants: int = 2000
    """Selection plants drawn uniformly from the pendulum box."""
    seed: tuple = SELECT_SEED
    """Entropy of their ``numpy.random.SeedSequence``."""
    u_max: float = FailureConfig.u_max
    """Torque limit (N m)."""
    steps: int = FailureConfig.steps
    """Samples per episode (20 s)."""
    hold: float = FailureConfig.hold
    """Final window of the success test (s)."""
    tol: float = FailureConfig.tol
    """Success tolerance (rad): the first criterion."""
    hold_tol: float = 0.05
    """Tighter tolerance (rad): the second criterion."""
    agreement_tol: float = FailureConfig.agreement_tol
    """Agreement threshold of the ensemble, fraction of the action range (None: off)."""
    alpha: float = 0.05
    """A candidate fails significantly more often than the best below this McNemar p."""

    def __post_init__(self):
        self.n_plants = positive_int(self.n_plants, "n_plants", 1)
        if not (isinstance(self.alpha, (int, float)) and 0 < self.alpha < 1):
            raise FerlValueError(f"alpha must be a probability in (0, 1), got {self.alpha!r}")
        self.steps = positive_int(self.steps, "steps", 1)
        for name in ("u_max", "hold", "tol", "hold_tol"):
            setattr(self, name, positive(getattr(self, name), name))
        seed = np.atleast_1d(np.asarray(self.seed))
        if seed.dtype.kind not in "iu" or seed.ndim != 1 or np.any(seed < 0):
            raise FerlValueError(f"seed must be a non-negative int or a tuple of them, got "
                                 f"{self.seed!r}")
        self.seed = tuple(int(s) for s in seed)


def selection_plants(config=None):
    """The selection plants, shape ``(n_plants, 2)``, columns ``("l", "m")``.

    Examples
    --------
    >>> import numpy as np
    >>> from ferl_ctrl.experiments.failures import heldout_plants
    >>> psi = selection_plants(SelectConfig(n_plants=5))
    >>> psi.shape, psi[0].round(3).tolist()
    ((5, 2), [7.28, 2.098])
    >>> bool(np.array_equal(selection_plants(SelectConfig(n_plants=8))[:5], psi))
    True
    >>> bool(np.isin(psi, heldout_plants(5)).any())       # not the test plants
    False
    """
    from ..models import pendulum

    cfg = config or SelectConfig()
    return pendulum.default_space().sample(cfg.n_plants, seed=np.random.SeedSequence(cfg.seed))


def _score(offsets, cfg):
    off = np.asarray(offsets, float)
    ok = off <= cfg.tol
    return {"failure": float(1.0 - ok.mean()),
            "failure_hold_tol": float(np.mean(off > cfg.hold_tol)),
            "median_offset": float(np.median(off[ok])) if ok.any() else None,
            "n_plants": int(off.size)}


def _key(rec):
    """Order among candidates tied on failure: holding, then offset, then failure."""
    med = rec["median_offset"]
    return (rec["failure_hold_tol"], np.inf if med is None else med, rec["failure"])


def _rank(scores, ok, alpha):
    """Names, best first: the candidates tied with the lowest failure, then the others.

    ``ok``: name -> per-plant success (bool, same plants).  Writes ``p_vs_best`` and
    ``tied_with_best`` into each score.  Candidates not ``eligible`` (an ensemble that
    fails at one of its own centres) follow all eligible ones, ranked among themselves
    by the same rule; "best" is the best eligible candidate (of all if none is).
    """
    from ..stats import mcnemar_exact

    names = list(scores)
    eligible = [n for n in names if scores[n]["eligible"]] or names
    best = min(eligible, key=lambda n: scores[n]["failure"])  # ties: the first
    for n in names:
        p = 1.0 if n == best else mcnemar_exact(ok[best], ok[n])["p"]
        scores[n]["p_vs_best"] = p
        scores[n]["tied_with_best"] = bool(p >= alpha)

    def order(group):
        tied = sorted((n for n in group if scores[n]["tied_with_best"]),
                      key=lambda n: _key(scores[n]))
        rest = sorted((n for n in group if not scores[n]["tied_with_best"]),
                      key=lambda n: (scores[n]["failure"],) + _key(scores[n]))
        return tied + rest

    return order(eligible) + order([n for n in names if n not in eligible])


def _write_json(result, out):
    """Write ``result`` as indented JSON to ``out`` (nothing when ``out`` is None)."""
    if out is None:
        return
    safeio.write_json(out, result)


def select_bank(candidates, config=None, out=None):
    """Score candidate banks on the selection plants and choose one.

    Parameters
    ----------
    candidates : dict
        ``name -> (bank, partition)``; ``partition`` None for a DR bank (one
        policy, scored alone).  All ensembles or all DR banks.
    config : SelectConfig, optional
    out : path, optional
        Write the result as JSON there.

    Returns
    -------
    dict
        ``{"format", "config", "candidates": {name: {"failure", "failure_hold_tol",
        "median_offset", "n_plants", "centers_failed", "eligible", "p_vs_best",
        "tied_with_best"}}, "ranking": [names, best first], "chosen": name}``.
        ``centers_failed`` lists the indices of the centres whose plant the ensemble
        does not swing up; ``eligible`` is whether that list is empty.  Exact ties keep
        the order of ``candidates``.
    """
    from .failures import FailureConfig, evaluate_offsets

    cfg = config or SelectConfig()
    if not isinstance(cfg, SelectConfig):
        raise FerlArgument(f"config must be a SelectConfig, got {type(cfg).__name__}")
    if not isinstance(candidates, dict) or not candidates:
        raise FerlArgument(f"candidates must be a non-empty dict name -> (bank, partition), "
                           f"got {type(candidates).__name__}")
    psi = selection_plants(cfg)
    fcfg = FailureConfig(u_max=cfg.u_max, steps=cfg.steps, tol=cfg.tol, hold=cfg.hold,
                         agreement_tol=cfg.agreement_tol, methods=("ferl",))
    scores, ok = {}, {}
    kinds = {}
    for name, pair in candidates.items():
        if not (isinstance(pair, tuple) and len(pair) == 2):
            raise FerlArgument(f"candidate {name!r} must be a (bank, partition) pair, got "
                               f"{type(pair).__name__}")
        kinds[name] = "ensemble" if pair[1] is not None else "dr"
        if kinds[name] == "dr" and len(pair[0]) != 1:
            raise FerlArgument(f"candidate {name!r} has no partition, so it must be a DR bank "
                               f"of one policy; it has {len(pair[0])}")
    if len(set(kinds.values())) > 1:
        raise FerlArgument(f"candidates must be all ensembles or all DR banks, got {kinds}")
    for name, (bank, partition) in candidates.items():
        if partition is None:                     # a DR policy: no centres to pass
            _, offsets = evaluate_offsets(None, None, dr_policy=bank[0],
                                          config=replace(fcfg, methods=("dr",)), psi=psi)
            off = np.asarray(offsets["dr"], float)
            scores[name] = _score(off, cfg)
            ok[name] = off <= cfg.tol
            scores[name].update(centers_failed=[], eligible=True)
            continue
        # one batched rollout: the selection plants, then the plants at the centres
        centers = np.asarray(partition.centers, float)
        _, offsets = evaluate_offsets(bank, partition, config=fcfg,
                                      psi=np.vstack([psi, centers]))
        off = np.asarray(offsets["ferl"], float)
        scores[name] = _score(off[:len(psi)], cfg)
        ok[name] = off[:len(psi)] <= cfg.tol
        failed = np.flatnonzero(~(off[len(psi):] <= cfg.tol))
        scores[name]["centers_failed"] = [int(i) for i in failed]
        scores[name]["eligible"] = not failed.size
    ranking = _rank(scores, ok, cfg.alpha)
    result = {"format": SELECT_FORMAT, "config": asdict(cfg), "candidates": scores,
              "ranking": ranking, "chosen": ranking[0]}
    _write_json(result, out)
    return result


def compare_fusions(bank, partition, config=None, angles=FUSION_ANGLES, out=None):
    """Score one bank's fusion rules on the selection plants (never the test sets).

    The rules: ``"ferl"`` (the paper's blend, with the agreement rule),
    ``"nearest"`` and, per angle, ``"ferl_switched-<angle>"`` (the nearest
    centre's policy outside ``angle`` rad of upright, the blend inside;
    :func:`ferl_ctrl.models.pendulum.near_upright`).  They are ranked as
    :func:`select_bank` ranks banks (failure, ties by exact McNemar, then
    holding at ``hold_tol`` and the median offset).

    Parameters
    ----------
    bank : PolicyBank
    partition : FuzzyPartition
    config : SelectConfig, optional
    angles : sequence of float, optional
        Half-widths (rad) of the switched rules.
    out : path, optional
        Write the result as JSON there.

    Returns
    -------
    dict
        ``{"format", "config", "angles", "rules": {rule: {"failure",
        "failure_hold_tol", "median_offset", "n_plants", "p_vs_ferl",
        "p_vs_best", "tied_with_best"}}, "ranking"}``; ``p_vs_ferl`` is the exact
        McNemar p of the rule against ``"ferl"`` on the same plants.
    """
    from ..stats import mcnemar_exact
    from .failures import FailureConfig, evaluate_offsets

    cfg = config or SelectConfig()
    if not isinstance(cfg, SelectConfig):
        raise FerlArgument(f"config must be a SelectConfig, got {type(cfg).__name__}")
    angles = [positive(a, "angle") for a in np.atleast_1d(np.asarray(angles, float))]
    psi = selection_plants(cfg)
    offsets = {}
    base = dict(u_max=cfg.u_max, steps=cfg.steps, tol=cfg.tol, hold=cfg.hold,
                agreement_tol=cfg.agreement_tol)
    _, off = evaluate_offsets(bank, partition, config=FailureConfig(
        **base, methods=("ferl", "nearest")), psi=psi)
    offsets.update(off)
    for a in angles:
        _, off = evaluate_offsets(bank, partition, config=FailureConfig(
            **base, methods=("ferl_switched",), upright_angle=a), psi=psi)
        offsets[f"ferl_switched-{a:g}"] = off["ferl_switched"]
    scores = {r: {**_score(o, cfg), "eligible": True} for r, o in offsets.items()}
    ok = {r: np.asarray(o, float) <= cfg.tol for r, o in offsets.items()}
    for r in scores:
        scores[r]["p_vs_ferl"] = 1.0 if r == "ferl" else mcnemar_exact(ok["ferl"], ok[r])["p"]
    ranking = _rank(scores, ok, cfg.alpha)
    for r in scores:
        del scores[r]["eligible"]
    result = {"format": "ferl-fusion-selection/1", "config": asdict(cfg), "angles": angles,
              "rules": scores, "ranking": ranking}
    _write_json(result, out)
    return result


def _candidate_folders(paths):
    """Bank folders named by ``paths`` (a bank folder, or a folder of them), by unique name.

    A name is the folder's name when all are distinct, else its path relative to the
    folders' common parent (``trials-c10-v64/banks/pendulum-c10-s0``).
    """
    from .. import pretrained

    found = []
    for p in paths:
        if os.path.isfile(os.path.join(p, pretrained.MANIFEST)):
            found.append(os.path.abspath(p))
            continue
        if not os.path.isdir(p):
            raise FerlValueError(f"candidate {p!r} is neither a bank folder nor a folder of "
                                 f"banks")
        subs = sorted(d for d in os.listdir(p)
                      if os.path.isfile(os.path.join(p, d, pretrained.MANIFEST)))
        if not subs:
            raise FerlValueError(f"{p!r} holds no bank folders (each has a "
                                 f"{pretrained.MANIFEST})")
        found += [os.path.abspath(os.path.join(p, d)) for d in subs]
    found = list(dict.fromkeys(found))                       # the same folder once
    names = [os.path.basename(f) for f in found]
    if len(set(names)) < len(names):
        common = os.path.commonpath(found)
        names = [os.path.relpath(f, common) for f in found]
    return dict(zip(names, found))


def _ship(source, name, selection, selection_path):
    """Copy the chosen bank to the shipped banks as ``name``, its manifest recording why."""
    from .. import pretrained

    if not re.fullmatch(r"[a-z0-9][a-z0-9.-]*", name):
        raise FerlValueError(f"ship name must be lower-case letters, digits, '.' and '-', got "
                             f"{name!r}")
    pre = pretrained.load(os.path.basename(source), path=source)
    manifest = dict(pre.manifest)
    manifest["name"] = name
    manifest["selection"] = {
        "source": selection["chosen"],
        "chosen_among": selection["ranking"],
        "score": selection["candidates"][selection["chosen"]],
        "plants": f"{selection['config']['n_plants']} random plants, "
                  f"SeedSequence({tuple(selection['config']['seed'])})",
        "file": selection_path,
        "date": datetime.date.today().isoformat(),
    }
    target = os.path.join(pretrained.root(), name)
    pretrained.save(target, pre.bank, pre.partition, manifest)
    return target


def main(argv=None):
    """Command line of :func:`select_bank`."""
    from .. import pretrained

    ap = argparse.ArgumentParser(
        prog="ferl reproduce select",
        description="Choose a bank among trials by its FERL failure (a DR bank: its "
                    "policy's failure) on selection plants (never the test sets); "
                    "optionally ship it.")
    ap.add_argument("--candidates", nargs="+", required=True, metavar="DIR",
                    help="bank folders, or folders of bank folders (e.g. a trials run's banks)")
    ap.add_argument("--plants", type=int, default=SelectConfig.n_plants,
                    help="selection plants (default %(default)s)")
    ap.add_argument("--out", required=True, help="JSON file of the scores and the choice")
    ap.add_argument("--ship", default=None, metavar="NAME",
                    help="copy the chosen bank into the shipped banks under this name")
    ap.add_argument("--fusions", nargs="*", type=float, default=None, metavar="ANGLE",
                    help="instead of choosing a bank, score one bank's fusion rules: FERL, "
                         "nearest, and switched at these angles (rad; default "
                         + " ".join(f"{a:g}" for a in FUSION_ANGLES) + ")")
    args = ap.parse_args(argv)
    try:
        folders = _candidate_folders(args.candidates)
        cfg = SelectConfig(n_plants=args.plants)
    except (FerlValueError, FerlArgument) as err:
        ap.error(str(err))
    if args.fusions is not None:
        if len(folders) != 1 or args.ship:
            ap.error("--fusions scores one bank: give one --candidates folder and no --ship")
        folder = next(iter(folders.values()))
        pre = pretrained.load(os.path.basename(folder), path=folder)
        if pre.partition is None:
            ap.error(f"{folder} has no fuzzy partition: only ensemble banks have fusions")
        try:
            res = compare_fusions(pre.bank, pre.partition, cfg,
                                  angles=args.fusions or FUSION_ANGLES, out=args.out)
        except (FerlValueError, FerlArgument) as err:
            ap.error(str(err))
        for name in res["ranking"]:
            rec = res["rules"][name]
            print(f"{name:22s} failure {100 * rec['failure']:5.2f} %   at {cfg.hold_tol:g} rad "
                  f"{100 * rec['failure_hold_tol']:5.1f} %   McNemar p vs FERL "
                  f"{rec['p_vs_ferl']:.3g}")
        print(f"-> {args.out}")
        return 0
    cands = {}
    for key, folder in folders.items():
        pre = pretrained.load(os.path.basename(folder), path=folder)
        if pre.partition is None and len(pre.bank) != 1:
            ap.error(f"{folder} has no fuzzy partition and {len(pre.bank)} policies: only "
                     "ensemble banks and DR banks (one policy) can be chosen")
        cands[key] = (pre.bank, pre.partition)
    try:
        sel = select_bank(cands, cfg, out=args.out)
    except FerlArgument as err:
        ap.error(str(err))
    for name in sel["ranking"]:
        rec = sel["candidates"][name]
        med = "-" if rec["median_offset"] is None else f"{rec['median_offset']:.3f}"
        bad = ("" if rec["eligible"] else
               f"   fails at its centres {rec['centers_failed']} (not eligible)")
        print(f"{name:28s} failure {100 * rec['failure']:5.2f} %   at {cfg.hold_tol:g} rad "
              f"{100 * rec['failure_hold_tol']:5.1f} %   median offset {med} rad{bad}")
    print(f"chosen: {sel['chosen']} -> {args.out}")
    if args.ship:
        target = _ship(folders[sel["chosen"]], args.ship, sel, args.out)
        print(f"shipped as {args.ship}: {target}")
    return 0
