"""The result of a lock-step training run, whatever the algorithm.

:func:`ferl_ctrl.rl.train_ddpg` and :func:`ferl_ctrl.rl.train_qlearning` both
return a :class:`TrainResult`; only ``weights`` differs in kind, and ``algo``
says which.
"""

from dataclasses import dataclass, field

import numpy as np

__all__ = ["TrainResult"]


@dataclass
class TrainResult:
    """What a lock-step run returns, one entry per agent.

    Attributes
    ----------
    weights : list
        Per agent, the kept solution: for ``algo="ddpg"`` a dict of actor
        arrays (``actor.W0 (in, out)``, ``actor.b0 (out,)``, ...); for
        ``algo="qlearning"`` a tuple ``(q_table, bins, actions)``.  The first
        greedy success (or the best validation score when training runs its
        budget), else the best-evaluated snapshot.
    success : ndarray of bool
        Whether the kept weights passed the greedy success test.
    steps_to_success : ndarray of int
        Environment steps at the first success (-1 if none).
    best_return : ndarray
        Greedy return (mean over evaluation plants) of the kept weights.
    env_steps : ndarray of int
        Environment steps each agent took.
    history : list of list
        Per agent, ``(env_steps, greedy_return, success_fraction)`` of every
        evaluation.
    seeds : ndarray of int
    wall_time : float
        Seconds.
    extra : dict
        Counters (updates, episodes).
    success_fraction : ndarray
        Fraction of the evaluation plants the kept weights swing up.
    plant_success : ndarray of bool, shape (K, E)
        Per evaluation plant, success of the kept weights.
    plant_offset : ndarray, shape (K, E)
        Per evaluation plant, the kept weights' final offset
        (:meth:`ferl_ctrl.rl.Task.final_offset`).
    algo : {"ddpg", "qlearning"}
        The algorithm that made it.
    kept_steps : ndarray of int, optional
        Environment steps of each agent when its kept weights were evaluated
        (-1: never evaluated; None: the learner does not record it).
    timing : dict, optional
        Seconds per training phase (for DDPG the keys of
        :data:`ferl_ctrl.rl.ddpg_state.TIMING`); None: not recorded.

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> from ferl_ctrl.rl import DDPGConfig, train_ddpg
    >>> task = pendulum.swingup_task(steps=20, success_time=0.5)
    >>> cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    >>> res = train_ddpg(task, [[7.0, 1.0]], seeds=[0], config=cfg, progress=False)
    >>> res.algo, res.env_steps.tolist(), res.kept_steps.tolist(), sorted(res.timing)[:2]
    ('ddpg', [40], [40], ['acting', 'buffer'])
    """

    weights: list
    success: np.ndarray
    steps_to_success: np.ndarray
    best_return: np.ndarray
    env_steps: np.ndarray
    history: list
    seeds: np.ndarray
    wall_time: float = 0.0
    extra: dict = field(default_factory=dict)
    success_fraction: np.ndarray = None
    plant_success: np.ndarray = None
    plant_offset: np.ndarray = None
    algo: str = "ddpg"
    kept_steps: np.ndarray = None
    timing: dict = None

