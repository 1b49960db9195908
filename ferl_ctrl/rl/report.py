"""What :func:`~ferl_ctrl.train_policies` did: the :class:`TrainingReport`.

Per centre and seed: success on the evaluation plants, steps, returns, the kept
agent, the retries and the time per phase; saved as JSON beside a bank.
"""

from dataclasses import dataclass, field, replace

import numpy as np

from .. import safeio
from ..exceptions import FerlValueError

__all__ = ["TrainingReport"]


@dataclass
class TrainingReport:
    """What :func:`~ferl_ctrl.train_policies` did, per centre and seed.

    Attributes
    ----------
    algo : str
    centers : ndarray, shape (K, d)
        Training plants, columns ``param_names``.
    param_names : tuple of str
    seeds : ndarray of int, shape (K, S)
    success : ndarray of bool, shape (K, S)
        Greedy success of each agent's kept policy on all its evaluation
        plants (centre and cell plants).
    steps_to_success : ndarray of int, shape (K, S)
        Environment steps at first success (-1: none).
    best_return : ndarray, shape (K, S)
    env_steps : ndarray of int, shape (K, S)
    chosen : ndarray of int, shape (K,)
        Seed index kept for each centre.
    wall_time : float
        Seconds for the whole call, plus what a resumed run trained before it
        (``resumed_wall_time``), so a run stopped and resumed reports all of
        its training time.
    config : dict
    executor : str
    resumed_wall_time : float
        Seconds the resumed checkpoints had trained before this call (0 for
        a fresh run; included in ``wall_time``).
    history : list
        Per centre, per seed: ``(env_steps, greedy_return, success_fraction)``
        list.
    eval_params : ndarray, shape (K, E, d)
        Evaluation plants of each centre: the centre first, then its cell's
        validation plants.
    plant_success : ndarray of bool, shape (K, S, E)
        Success of each agent's kept policy on each evaluation plant.
    plant_offset : ndarray, shape (K, S, E)
        Its final offset on each (largest ``|theta|`` over the success window).
    train_on : str
    retries : ndarray of int, shape (K,)
        Retraining rounds each centre went through (see ``retries`` of
        :func:`~ferl_ctrl.train_policies`); a retried centre's extra agents are extra
        columns of the ``(K, S)`` arrays (padding: seed -1, no success, 0
        steps, for centres that were not retried).
    kept_steps : ndarray of int, shape (K, S)
        Environment steps of each agent when its kept policy was evaluated
        (-1: never evaluated or not recorded, e.g. Q-learning).
    timing : dict
        Seconds per phase, summed over the lock-step groups and retry rounds
        (with a parallel executor the sum exceeds the wall time): for DDPG
        ``acting``, ``env_steps``, ``buffer``, ``updates``, ``validation``
        and ``checkpoints`` (:data:`ferl_ctrl.rl.ddpg_state.TIMING`), then
        ``selection`` (choosing each centre's agent and building the
        policies).  Empty when the learner does not record it.

    Examples
    --------
    Forty steps per agent swing up nothing; the report says so per centre and per
    evaluation plant (the centre, then four validation plants of its cell):

    >>> from ferl_ctrl import train_policies
    >>> from ferl_ctrl.models import pendulum
    >>> from ferl_ctrl.rl import DDPGConfig
    >>> task = pendulum.swingup_task(steps=20, success_time=0.5)
    >>> cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    >>> bank, report = train_policies(task, [[6.0, 1.0], [8.0, 2.0]], config=cfg,
    ...                               validation=4, retries=0, progress=False)
    >>> report.center_success.tolist(), report.cell_success.tolist()
    ([False, False], [0.0, 0.0])
    >>> report                                          # doctest: +ELLIPSIS
    TrainingReport(algo='ddpg', K=2, agents per centre=1, train_on='center', executor='serial')
      centres: l in [6, 8], m in [1, 2]
      centres swung up: 0 of 2; cell plants swung up: median 0%
      env steps: 80; wall time ... s
    >>> report.env_steps.tolist(), report.eval_params.shape
    ([[40], [40]], (2, 5, 2))
    """

    algo: str
    centers: np.ndarray
    param_names: tuple
    seeds: np.ndarray
    success: np.ndarray
    steps_to_success: np.ndarray
    best_return: np.ndarray
    env_steps: np.ndarray
    chosen: np.ndarray
    wall_time: float
    config: dict
    executor: str
    history: list = field(default_factory=list, repr=False)
    eval_params: np.ndarray = None
    plant_success: np.ndarray = None
    plant_offset: np.ndarray = None
    train_on: str = "center"
    retries: np.ndarray = None
    resumed_wall_time: float = 0.0
    kept_steps: np.ndarray = None
    timing: dict = field(default_factory=dict)

    def _kept(self, arr):
        return arr[np.arange(len(self.chosen)), self.chosen]

    def __repr__(self):
        """Four lines: learner and K, the centres' span, success, cost (all arrays stay
        attributes; :meth:`summary` is the one-line console form)."""
        from ..checks import _box_text

        K = len(self.chosen)
        c = np.asarray(self.centers, dtype=float).reshape(K, -1)
        span = {n: (c[:, j].min(), c[:, j].max()) for j, n in enumerate(self.param_names)} \
            if K else {}
        agents = np.asarray(self.seeds).shape[1] if np.ndim(self.seeds) == 2 else 1
        lines = [f"TrainingReport(algo={self.algo!r}, K={K}, agents per centre={agents}, "
                 f"train_on={self.train_on!r}, executor={self.executor!r})",
                 f"  centres: {_box_text(span)}"]
        ok = "?" if self.plant_success is None else str(int(self.center_success.sum()))
        cell = "" if self.plant_success is None or np.all(np.isnan(self.cell_success)) else \
            f"; cell plants swung up: median {np.nanmedian(self.cell_success):.0%}"
        lines.append(f"  centres swung up: {ok} of {K}{cell}")
        steps = np.asarray(self.env_steps)
        lines.append(f"  env steps: {int(steps.sum())}; wall time {self.wall_time:.0f} s")
        return "\n".join(lines)

    @property
    def center_success(self):
        """Whether each centre's kept policy swings up its centre plant, shape (K,)."""
        return self._kept(self.plant_success)[:, 0]

    @property
    def cell_success(self):
        """Fraction of its cell's validation plants each kept policy swings up, (K,).

        NaN where no cell plants were used (``validation=0``).
        """
        cell = self._kept(self.plant_success)[:, 1:]
        if cell.shape[1] == 0:
            return np.full(len(self.chosen), np.nan)
        return cell.mean(1)

    @property
    def final_offset(self):
        """Median final offset (rad) of each kept policy over the plants it swings up, (K,)."""
        ok, off = self._kept(self.plant_success), self._kept(self.plant_offset)
        return np.array([np.median(o[s]) if s.any() else np.inf for o, s in zip(off, ok)])

    def per_center(self):
        """Rows of a per-centre table: centre, cell and centre success, steps, offset."""
        rows = []
        for k in range(len(self.chosen)):
            c = self.chosen[k]
            rows.append({
                "center": dict(zip(self.param_names, np.asarray(self.centers[k]).tolist())),
                "cell_success": float(self.cell_success[k]),
                "center_success": bool(self.center_success[k]),
                "env_steps": int(self.env_steps[k, c]),
                "steps_to_success": int(self.steps_to_success[k, c]),
                "final_offset": float(self.final_offset[k]),
                "retries": 0 if self.retries is None else int(self.retries[k]),
                "kept_steps": -1 if self.kept_steps is None else int(self.kept_steps[k, c]),
            })
        return rows

    def rows(self, index, wall_time=None):
        """The report of centres ``index`` only (e.g. one DR policy of ``dr_seeds``).

        Parameters
        ----------
        index : int or sequence of int
        wall_time : float, optional
            The wall time to report (this report's by default).

        Returns
        -------
        TrainingReport
        """
        idx = np.atleast_1d(np.asarray(index, dtype=int))
        K = len(self.chosen)
        if idx.size == 0 or idx.min() < 0 or idx.max() >= K:
            raise FerlValueError(f"index must hold centre indices in [0, {K}), got {index!r}")

        def take(v):
            return None if v is None else np.asarray(v)[idx]

        return replace(self, centers=take(self.centers), seeds=take(self.seeds),
                       success=take(self.success), steps_to_success=take(self.steps_to_success),
                       best_return=take(self.best_return), env_steps=take(self.env_steps),
                       chosen=take(self.chosen), eval_params=take(self.eval_params),
                       plant_success=take(self.plant_success),
                       plant_offset=take(self.plant_offset), retries=take(self.retries),
                       kept_steps=take(self.kept_steps),
                       history=[self.history[i] for i in idx] if self.history else [],
                       wall_time=self.wall_time if wall_time is None else float(wall_time))

    def summary(self):
        """A few lines for a console."""
        ok = self.success
        steps = self.steps_to_success[ok]
        med = f"{np.median(steps):.0f}" if steps.size else "-"
        cell = self.cell_success
        cell_txt = "" if np.all(np.isnan(cell)) else \
            f"; cell success min {np.nanmin(cell):.0%} median {np.nanmedian(cell):.0%}"
        return (f"{self.algo}: {int(ok.sum())}/{ok.size} agents passed all their evaluation "
                f"plants (median {med} steps); {int(self.center_success.sum())}/"
                f"{len(self.chosen)} centres swung up{cell_txt}; "
                f"{int(self.env_steps[np.arange(len(self.chosen)), self.chosen].sum())} env "
                f"steps kept of {int(self.env_steps.sum())}; {self.wall_time:.0f} s "
                f"({self.executor}){self.timing_text()}")

    def timing_text(self):
        """Where the training time went, as ``"; updates 71 %, ..."`` (empty if unknown)."""
        total = sum(self.timing.values()) if self.timing else 0.0
        if total <= 0:
            return ""
        parts = sorted(self.timing.items(), key=lambda kv: -kv[1])
        return "; time: " + ", ".join(f"{k.replace('_', ' ')} {v / total:.0%}"
                                      for k, v in parts if v > 0)

    def to_dict(self):
        """JSON-ready dict (infinite values as None; :func:`ferl_ctrl.safeio.jsonable`)."""
        out = safeio.jsonable(dict(self.__dict__), "TrainingReport", nonfinite="null")
        out["param_names"] = list(self.param_names)
        out["per_center"] = safeio.jsonable(self.per_center(), "per_center", nonfinite="null")
        return out

    def save(self, path):
        """Write :meth:`to_dict` as JSON."""
        safeio.write_json(path, self.to_dict())
