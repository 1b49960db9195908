"""Which parameter moved: hypotheses after a change alarm.

After a change alarm the model estimator's recursion restarts from a wide
covariance, and the unconstrained estimate is poor while the data already fix
the one combination that moved.  :class:`ChangeIsolation` tests, at every
sample after an alarm, the hypotheses "only physical parameter p_j changed"
against the RLS posterior and reports the estimate of the accepted one
(``change_isolation`` of :class:`~ferl_ctrl.ModelEstimator` gives the
equations).  The recursion itself is not changed; only the reported estimate.

Examples
--------
>>> import numpy as np
>>> from ferl_ctrl.change_isolation import ChangeIsolation
>>> from ferl_ctrl.models import pendulum
>>> iso = ChangeIsolation(pendulum.RLS_MODEL, ("l", "m"), 2,
...                       {"l": (1.0, 20.0), "m": (0.5, 5.0)})
>>> sorted(iso.initial_state(np.ones((3, 2))))
['iso_base', 'iso_on', 'iso_q', 'iso_selected', 'iso_u', 'psi_calm', 'psi_sel']
"""

import numpy as np

__all__ = ["ChangeIsolation", "ISOLATION_THRESHOLD"]


_ISO_STEP = 1e-6
"""Step in ln p of the central difference that linearises a hypothesis."""

_ISO_NEWTON = 3
"""Gauss-Newton iterations per sample of each hypothesis (warm-started)."""

ISOLATION_THRESHOLD = 9.0
"""Default chi-square level below which a single-parameter hypothesis is accepted."""

_Q_NEVER = float(np.finfo(float).max)
"""The chi-square statistic of a hypothesis that cannot be evaluated (finite, for the block)."""


class ChangeIsolation:
    """Single-parameter hypotheses tested on the RLS posterior.

    Parameters
    ----------
    model : RLSModel
        Its ``params_to_rls`` (psi' of the hypotheses) and ``rls_to_params``
        (the physical values before the change).
    param_names : tuple of str
        The physical parameters, in the estimator's order.
    n_model : int
        Number of entries of psi' (the offsets of the summed forms follow).
    param_bounds : dict
        ``{name: (lo, hi)}``: the hypotheses live in log physical coordinates,
        clipped to these bounds.
    threshold : float, optional
        Largest chi-square statistic at which a hypothesis is accepted.
    """

    def __init__(self, model, param_names, n_model, param_bounds,
                 threshold=ISOLATION_THRESHOLD):
        self.model, self.param_names, self.n_model = model, tuple(param_names), n_model
        self.param_bounds, self.threshold = param_bounds, threshold

    def initial_state(self, psi0):
        """The hypotheses' state at the start, as a new dict.

        Parameters
        ----------
        psi0 : ndarray, (N, n_model)
            The initial estimate psi'.

        Returns
        -------
        dict of (N, ...) arrays
        """
        N, d = psi0.shape[0], len(self.param_names)
        psi0 = psi0.copy()
        return {"iso_on": np.zeros(N), "iso_base": np.zeros((N, d)),
                "iso_u": np.zeros((N, d)), "iso_q": np.zeros((N, d)),
                "iso_selected": np.zeros(N), "psi_sel": psi0, "psi_calm": psi0.copy()}

    def _log_bounds(self):
        """(lo, hi) of the log physical parameters, (d,) each."""
        b = self.param_bounds
        lo = np.log([float(b[k][0]) for k in self.param_names])
        hi = np.log([float(b[k][1]) for k in self.param_names])
        return lo, hi

    def _hypothesis_psi(self, base, u):
        """psi' of the single-parameter hypotheses and its derivative in ln p_j.

        ``base`` (N, d): log physical parameters before the change; ``u``
        (N, d): ln p_j under hypothesis j (the other parameters at ``base``).
        Returns psi' (N, d, n) and d psi'/d ln p_j (N, d, n), the latter by a
        central difference of the model's ``params_to_rls`` (the one place
        the physics lives).
        """
        N, d = base.shape
        lnP = np.repeat(base[:, None, :], d, axis=1)
        idx = np.arange(d)
        lnP[:, idx, idx] = u
        shifts = np.array([0.0, _ISO_STEP, -_ISO_STEP])
        pts = lnP[None] + shifts[:, None, None, None] * np.eye(d)
        psi = np.asarray(self.model.params_to_rls(
            {k: np.exp(pts[..., i]).reshape(-1) for i, k in enumerate(self.param_names)}),
            float).reshape(3, N, d, self.n_model)
        return psi[0], (psi[1] - psi[2]) / (2.0 * _ISO_STEP)

    @staticmethod
    def _calm_psi(st):
        """The selected psi' before the change the CUSUM is accumulating.

        The estimate after the last sample at which both CUSUM statistics were
        zero (no evidence of a change building up) -- the detector's estimate
        of the change time -- so the samples between the change and the alarm
        do not enter the hypotheses' values before the change.
        """
        calm = (st["g_pos"] <= 0.0) & (st["g_neg"] <= 0.0)
        return np.where(calm[:, None], st["psi_sel"], st["psi_calm"])

    def isolate(self, st, new, noise_floor):
        """Test the hypotheses on the posterior; select the estimate.

        Writes into ``new``: ``psi_sel`` (the reported psi'), ``psi_calm``,
        ``iso_on`` (an alarm has happened), ``iso_base`` (log physical
        parameters before the last change), ``iso_u`` (ln p_j of each
        hypothesis j), ``iso_q`` (their chi-square statistics) and
        ``iso_selected`` (0: the unconstrained estimate, j + 1: hypothesis j).

        Parameters
        ----------
        st : dict
            The recursion's state before the sample; not changed.
        new : dict
            The state after it (estimate, covariance, alarm, noise scale).
        noise_floor : float
            The detector's floor of the noise scale.
        """
        n, d = self.n_model, len(self.param_names)
        N = new["theta"].shape[0]
        psi_calm = self._calm_psi(st)
        base, u = st["iso_base"].copy(), st["iso_u"].copy()
        fork = new["alarm"] > 0
        on = (st["iso_on"] > 0.5) | fork
        if np.any(fork):
            calm = self.model.rls_to_params(psi_calm, bounds=self.param_bounds)
            lnp = np.log(np.stack([np.atleast_1d(calm[k]) for k in self.param_names], -1))
            base[fork] = lnp[fork]
            u[fork] = lnp[fork]
        theta = new["theta"][:, :n]
        psi_sel, q, best = theta.copy(), np.zeros((N, d)), np.zeros(N, int)
        if np.any(on):
            W = np.linalg.inv(new["P"][:, :n, :n])[:, None]    # (N, 1, n, n)
            lo, hi = self._log_bounds()
            for _ in range(_ISO_NEWTON):                       # Gauss-Newton in ln p_j
                psi, J = self._hypothesis_psi(base, u)
                WJ = np.einsum("ndij,ndj->ndi", W, J)
                with np.errstate(divide="ignore", invalid="ignore"):
                    step = -np.einsum("ndi,ndi->nd", WJ, psi - theta[:, None]) / \
                        np.einsum("ndi,ndi->nd", WJ, J)
                u = np.where(on[:, None], np.clip(u + np.where(np.isfinite(step), step, 0.0),
                                                  lo, hi), base)
            psi, _ = self._hypothesis_psi(base, u)
            r = psi - theta[:, None]
            sigma2 = np.maximum(new["sigma2"], noise_floor**2)
            q = np.einsum("ndi,ndij,ndj->nd", r, W, r) / sigma2[:, None]
            q = np.where(on[:, None] & np.isfinite(q), q, _Q_NEVER)
            best = np.argmin(q, axis=1)
            pick = on & (q[np.arange(N), best] <= self.threshold)
            psi_sel[pick] = psi[pick, best[pick]]
            best = np.where(pick, best + 1, 0)
        new.update(iso_on=on.astype(float), iso_base=base, iso_u=u,
                   iso_q=np.where(on[:, None], q, 0.0), iso_selected=best.astype(float),
                   psi_sel=psi_sel, psi_calm=psi_calm)
