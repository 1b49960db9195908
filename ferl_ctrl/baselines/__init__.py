"""Classical baselines: PID, LQR, gain-scheduled LQR, swing-up oracle.

Every baseline is both a batched rollout controller ``(x, psi) -> u`` (a
:class:`ferl_ctrl.Policy`, or a stateful object with ``reset`` for the PID and
the slung-load tracker) and a discrete python-control block from a
``create_*_iosystem`` factory:

====================================  ================================================
rollout controller                    python-control block
====================================  ================================================
:class:`~ferl_ctrl.PID`               :func:`~ferl_ctrl.create_pid_iosystem`
:class:`~ferl_ctrl.LQR`               :func:`~ferl_ctrl.create_lqr_iosystem`
:class:`~ferl_ctrl.GainScheduledLQR`  :func:`~ferl_ctrl.create_gainsched_lqr_iosystem`
                                      (``ct.create_statefbk_iosystem`` with
                                      ``gainsched_indices``)
:class:`~ferl_ctrl.EnergySwingUp`     :func:`~ferl_ctrl.create_swingup_iosystem` (pendulum)
:class:`~ferl_ctrl.SlungLoadTracker`  :func:`~ferl_ctrl.create_slung_load_tracker_iosystem`
====================================  ================================================

One module each: :mod:`~ferl_ctrl.baselines.pid`, :mod:`~ferl_ctrl.baselines.lqr` (fixed
LQR), :mod:`~ferl_ctrl.baselines.gainsched` (gain-scheduled LQR),
:mod:`~ferl_ctrl.baselines.lqr_design` (the batched design); the two baselines that are
one plant's physics live next to their model: the pendulum's energy swing-up in
:mod:`ferl_ctrl.models.pendulum.swingup`, the slung-load tracker in
:mod:`ferl_ctrl.models.slung_load.tracker`.  Import those two from ``ferl_ctrl`` (or
their model): this package stays below the models, so it does not import them.

Examples
--------
>>> import numpy as np, ferl_ctrl as fc
>>> from ferl_ctrl.models import pendulum
>>> plant = pendulum.plant(u_max=50.0)
>>> psi = np.array([[6.0, 0.5], [8.0, 2.5]])
>>> res = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), psi, [np.pi, 0.0], steps=400)
>>> fc.metrics.swingup_success(res).tolist()
[True, True]
"""

from .gainsched import GainScheduledLQR, create_gainsched_lqr_iosystem
from .lqr import LQR, create_lqr_iosystem
from .lqr_design import dlqr_batch, linearize_batch, zoh_batch
from .pid import PID, create_pid_iosystem

__all__ = [
    "PID",
    "create_pid_iosystem",
    "LQR",
    "create_lqr_iosystem",
    "GainScheduledLQR",
    "create_gainsched_lqr_iosystem",
    "linearize_batch",
    "zoh_batch",
    "dlqr_batch",
]
