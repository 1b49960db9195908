"""The settings of a set of training trials and the parsers of their command-line spellings.

:class:`TrialsConfig` holds them; :func:`parse_seeds` and :func:`parse_box` read ``0-4,7``
and ``l=1:8,m=0.5:2.5``.

:func:`ferl_ctrl.experiments.trials.run_trials` runs them; a TrialsConfig holds one
:class:`~ferl_ctrl.experiments.pretrain.PretrainConfig` as ``bank`` and adds only which
trials run, where, and how they are scored.
"""

import os
import re
from dataclasses import dataclass, field, replace

from ..checks import choice, positive, positive_int
from ..exceptions import FerlArgument, FerlValueError
from ..stats import BOOTSTRAP_SEED, N_BOOTSTRAP
from .failures import HELDOUT_SEED, TOLERANCES, UPRIGHT_ANGLE
from .pretrain import PretrainConfig, check_box

__all__ = ["TrialsConfig", "TRIAL_EXECUTORS", "parse_seeds", "parse_box"]

TRIAL_EXECUTORS = ("serial", "ray")
"""Accepted ``TrialsConfig.trial_executor`` values."""

@dataclass
class TrialsConfig:
    """Settings of a set of training trials and their evaluation.

    The training of every bank is one :class:`~ferl_ctrl.experiments.pretrain.PretrainConfig`
    (``bank``); the other fields say which trials run, where, and how they are evaluated.

    Examples
    --------
    >>> from ferl_ctrl.experiments.pretrain import PretrainConfig
    >>> cfg = TrialsConfig(PretrainConfig(n_clusters=3), seeds="0-2", grid=2, heldout=4)
    >>> cfg.seeds, cfg.bank.algo, cfg.bank.agent.total_steps  # seeds may be given as text
    ((0, 1, 2), 'ddpg', 60000)
    >>> ev = cfg.evaluation()                        # what a stored trial must match
    >>> ev["grid"], ev["heldout"], ev["steps"], ev["tol"]
    (2, 4, 400, 0.1)
    >>> TrialsConfig(PretrainConfig(algo="qlearning")).bank.agent.total_steps
    400000
    >>> TrialsConfig(PretrainConfig(algo="qlearning"), dr_seeds=(0,))
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: DR trials and refinement train DDPG policies; ...
    """

    bank: PretrainConfig = field(default_factory=PretrainConfig)
    """Training of every ensemble bank (each trial gives its own ``seed``; its ``u_max`` and
    ``box`` are also those of both test sets).  A DR bank takes its learner settings,
    ``u_max``, ``box`` and ``fcm_seed``, with ``n_clusters`` x its ``total_steps`` and
    ``validation``."""
    seeds: tuple = (0, 1, 2, 3, 4)
    """Ensemble trainer seeds, e.g. 0-4, or none (None with evaluate_only: every bank
    found)."""
    dr_seeds: tuple = ()
    """DR trainer seeds, e.g. 0-4 (DR seed s is paired with ensemble seed s; None with
    evaluate_only: every DR bank found)."""
    refine_from: str = None
    """Folder of trained banks pendulum-cK-s<seed>: refine them (to the bank's
    target_failure, default 0.5 %) instead of training new ones; the trial banks may then
    hold more than K."""
    validity_plants: int = 2000
    """Validation plants of each ensemble bank's validity map, for ``ferl_validated``
    (0: no map, no ``ferl_validated``); they are drawn with
    :data:`ferl_ctrl.validity.VALIDITY_SEED`, never a test plant."""
    executor: str = "serial"
    """Where the agents of one bank train ("serial", "processes", "ray")."""
    trial_executor: str = "serial"
    """Where whole trials run: "serial" (one after another, here) or "ray" (each missing
    ensemble trial, and the missing DR seeds together, as a Ray task on the cluster at
    ``ray_address``; each bank and trial file is written here as its task finishes)."""
    ray_address: str = None
    """``ray.init(address=...)`` of ``trial_executor="ray"`` (None: Ray's default, a local
    instance unless one is running)."""
    grid: int = 40
    """Plants per axis of the grid set (40: the paper's 1600)."""
    heldout: int = 1000
    """Plants of the held-out set (at least 1000 for reported results)."""
    heldout_seed: int = HELDOUT_SEED
    """Test seed of the held-out plants (SeedSequence entropy; not used in training)."""
    steps: int = 400
    """Samples per evaluation episode (20 s)."""
    hold: float = 5.0
    """Final window of the success test (s)."""
    tol: float = 0.1
    """Tolerance of the reported failure rate (rad)."""
    tolerances: tuple = TOLERANCES
    """Tolerances of the failure-vs-tolerance curve (rad)."""
    agreement_tol: float = 0.5
    """Agreement threshold of the ensembles, fraction of the action range (None: off)."""
    upright_angle: float = UPRIGHT_ANGLE
    """Half-width (rad) of the region where the switched ensemble (``"ferl_switched"``)
    blends; the nearest centre's policy acts outside it.  Recorded in each trial's
    ``"switched"``; trials evaluated before it existed lack the method."""
    evaluate_only: bool = False
    """Never train: evaluate the banks found (missing seeds are reported and skipped)."""
    banks_dir: str = None
    """Folder of the banks (default out_dir/banks); e.g. an outside folder to score."""
    plots: bool = True
    """Redraw trials_box.png and trials_tolerance.png with every summary."""
    n_boot: int = N_BOOTSTRAP
    """Bootstrap resamples of every interval."""
    boot_seed: int = BOOTSTRAP_SEED
    """Seed of the bootstrap."""

    def __post_init__(self):
        if not isinstance(self.bank, PretrainConfig):
            raise FerlArgument(f"bank must be a PretrainConfig, got {type(self.bank).__name__}")
        if self.bank.model is not None:
            raise FerlValueError(f"trials train pendulum banks; bank.model must be None, got "
                                 f"{self.bank.model!r}")
        self.seeds = _seed_list(self.seeds, "seeds", allow_none=self.evaluate_only)
        self.dr_seeds = _seed_list(self.dr_seeds, "dr_seeds", allow_none=self.evaluate_only)
        if self.bank.algo != "ddpg" and (self.dr_seeds or self.refine_from is not None):
            raise FerlValueError(f"DR trials and refinement train DDPG policies; with "
                                 f"algo={self.bank.algo!r} give neither dr_seeds nor "
                                 f"refine_from")
        choice(self.trial_executor, "trial_executor", TRIAL_EXECUTORS)
        if self.trial_executor == "ray" and self.refine_from is not None:
            raise FerlValueError("refine_from refines banks found here, one after another: "
                                 "give trial_executor='serial' with it")
        if self.ray_address is not None and not isinstance(self.ray_address, str):
            raise FerlArgument(f"ray_address must be a str (e.g. 'auto' or 'ray://host:10001'),"
                               f" got {self.ray_address!r}")
        self.upright_angle = positive(self.upright_angle, "upright_angle")
        self.grid = positive_int(self.grid, "grid", 2)
        self.heldout = positive_int(self.heldout, "heldout", 1)
        self.validity_plants = positive_int(self.validity_plants, "validity_plants", 0)
        self.steps = positive_int(self.steps, "steps", 1)
        self.n_boot = positive_int(self.n_boot, "n_boot", 1)
        if not (isinstance(self.tol, (int, float)) and self.tol > 0):
            raise FerlValueError(f"tol must be a positive angle (rad), got {self.tol!r}")
        tols = tuple(float(t) for t in self.tolerances)
        if not tols or min(tols) <= 0:
            raise FerlValueError(f"tolerances must be positive angles (rad), got {tols}")
        self.tolerances = tols
        if self.refine_from is not None:
            if not os.path.isdir(self.refine_from):
                raise FerlValueError(f"refine_from must be a folder of trained banks, got "
                                     f"{self.refine_from!r}")
            if self.dr_seeds:
                raise FerlValueError(f"refine_from refines ensemble banks; dr_seeds must be "
                                     f"empty, got {self.dr_seeds!r}")
            if self.bank.target_failure is None:
                self.bank = replace(self.bank, target_failure=0.005)

    def evaluation(self):
        """The settings a trial JSON depends on (a stored trial must match them; ``box``
        only when it is not the paper's)."""
        box = {} if self.bank.box is None else {"box": self.bank.box}
        return {**box, "grid": self.grid, "heldout": self.heldout,
                "heldout_seed": self.heldout_seed,
                "u_max": float(self.bank.u_max), "steps": self.steps, "hold": float(self.hold),
                "tol": float(self.tol), "tolerances": list(self.tolerances),
                "agreement_tol": self.agreement_tol}


def _seed_list(seeds, name, allow_none=False):
    if seeds is None:
        if allow_none:
            return None
        raise FerlValueError(f"{name}=None (every bank found) needs evaluate_only=True")
    if isinstance(seeds, str):
        return tuple(parse_seeds(seeds))
    try:
        out = tuple(int(s) for s in seeds)
    except (TypeError, ValueError) as err:
        raise FerlArgument(f"{name} must be a list of integer seeds, got {seeds!r}") from err
    if any(s < 0 for s in out) or len(set(out)) != len(out):
        raise FerlValueError(f"{name} must be distinct non-negative integers, got {list(out)}")
    return out


def parse_box(text):
    """``"l=1:8,m=0.5:2.5"`` -> ``{"l": [1.0, 8.0], "m": [0.5, 2.5]}``; None stays None.

    Examples
    --------
    >>> parse_box("l=1:8,m=0.5:2.5")
    {'l': [1.0, 8.0], 'm': [0.5, 2.5]}
    >>> parse_box("l=1-8")
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: box must look like l=1:8,m=0.5:2.5, got 'l=1-8'
    """
    if text is None:
        return None
    box = {}
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\w+)\s*=\s*([^:\s]+)\s*:\s*([^:\s]+)\s*", part)
        if not m or m.group(1) in box:
            raise FerlValueError(f"box must look like l=1:8,m=0.5:2.5, got {text!r}")
        box[m.group(1)] = (m.group(2), m.group(3))
    return check_box(box)


def parse_seeds(text):
    """``"0-4,7"`` -> ``[0, 1, 2, 3, 4, 7]``; ``"none"`` -> ``[]``.

    Examples
    --------
    >>> parse_seeds("0-2,5")
    [0, 1, 2, 5]
    >>> parse_seeds("none")             # e.g. DR trials only
    []
    """
    if str(text).strip().lower() == "none":
        return []
    out = []
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise FerlValueError(f"seeds must look like 0-4,7 (ranges and integers) or "
                                 f"none, got {text!r}")
        lo = int(m.group(1))
        out.extend(range(lo, int(m.group(2) or lo) + 1))
    if len(set(out)) != len(out):
        raise FerlValueError(f"seeds {text!r} repeat a seed")
    return out
