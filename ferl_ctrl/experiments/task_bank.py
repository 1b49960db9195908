"""A bank of any task measured on held-out plants: ``ferl evaluate`` of a trained bank.

:func:`evaluate_task_bank` runs every method the bank supports (FERL, nearest, the
validated fusion when the bank has a validity map, every single policy, a per-plant
LQR when the task has an upright equilibrium) on random plants of the task's box
drawn with :data:`HELDOUT_SEED`, with Wilson intervals; :func:`task_markdown`
renders the result.
"""

import numpy as np

from ..checks import positive_int

__all__ = ["evaluate_task_bank", "task_markdown", "HELDOUT_SEED"]

HELDOUT_SEED = 20261224
"""Seed of the held-out plants and start states of :func:`evaluate_task_bank`
(``numpy.random.default_rng(20261224)``), distinct from the training seeds (cell
validation ``SeedSequence([seed, 0xCE11])``, agents ``SeedSequence([seed, centre,
index])``) and from the validity maps' :data:`ferl_ctrl.validity.VALIDITY_SEED`."""


def _per_plant_lqr(task, psi):
    """Per-plant discrete LQR at the task's target (true parameters), saturated; or None.

    Designed with the task's own weights (``Q = diag(state_cost)``, ``R =
    diag(input_cost)``) on the zero-order-hold linearisation at ``target``,
    ``u = 0``; None (with the reason) when the target is no equilibrium at zero
    input or an input weight is zero.
    """
    from ..baselines import dlqr_batch, linearize_batch, zoh_batch

    plant = task.plant
    u0 = np.zeros(plant.n_inputs)
    if np.any(task.input_cost <= 0):
        return None, "an input weight of the task is zero (LQR needs R > 0)"
    if not plant.discrete:
        drift = np.abs(plant.rhs(np.tile(task.target, (len(psi), 1)),
                                 np.zeros((len(psi), plant.n_inputs)), psi)).max()
        if drift > 1e-9:
            return None, f"the target is no equilibrium at zero input (|xdot| = {drift:.3g})"
        A, B = linearize_batch(plant, task.target, u0, psi)
        A, B = zoh_batch(A, B, plant.dt)
    else:
        A, B = linearize_batch(plant, task.target, u0, psi)
    K, _ = dlqr_batch(A, B, np.diag(task.state_cost), np.diag(task.input_cost))
    lo, hi = plant.input_bounds

    def law(x, _psi):
        return np.clip(-np.einsum("nij,nj->ni", K, task.wrapped(x - task.target)), lo, hi)

    return law, None


def evaluate_task_bank(bank, partition, task, validity=None, plants=500, seed=HELDOUT_SEED,
                       lqr=True):
    """Held-out failure statistics of a bank on its task (any plant).

    Random plants drawn uniformly from the partition's box and random start
    states from the task's start-state distribution (both from
    ``default_rng(seed)``), the same for every method; each method is one
    batched :func:`ferl_ctrl.rollout` of the task's episode, judged by the
    task's success test.  Methods: ``"ferl"`` (fuzzy c-means fusion),
    ``"ferl_hull"``, ``"nearest"``, ``"ferl_validated"`` (with a validity map),
    every policy alone (``"single-<k>"``, the best reported as
    ``"best_single"``), and ``"lqr"``: a per-plant discrete LQR designed on the
    true parameters at the task's target with the task's weights, saturated at
    the input bounds (when the target is an equilibrium at zero input).

    Parameters
    ----------
    bank : PolicyBank
    partition : FuzzyPartition
    task : ferl_ctrl.rl.Task
    validity : ValidityMap, optional
    plants : int, optional
        Held-out plants.
    seed : int, optional
    lqr : bool, optional
        Include the per-plant LQR reference.

    Returns
    -------
    dict
        JSON-ready: ``methods`` (failures, n, failure share and its 95 %
        Wilson interval per method), ``best_single``, ``plants`` and ``x0``
        (the held-out set), ``success`` (per plant and method), ``lqr_note``.

    Examples
    --------
    Five LQR gains designed at the centres of the cart-pole box, as a bank, on
    20 held-out plants:

    >>> import ferl_ctrl as fc
    >>> from ferl_ctrl.models import cartpole
    >>> task = cartpole.task()
    >>> space = task.plant.default_space
    >>> part = fc.fcm(space.grid(4), 5, space=space, seed=0)
    >>> bank = fc.PolicyBank([fc.LinearPolicy(fc.LQR(task.plant, Q=task.state_cost, R=1e-3,
    ...                                               params=c).K, u_max=15.0)
    ...                       for c in part.centers])
    >>> res = evaluate_task_bank(bank, part, task, plants=20)
    >>> res["n_plants"], res["methods"]["ferl"]["failures"], res["methods"]["lqr"]["failures"]
    (20, 0, 0)
    >>> sorted(m for m in res["methods"] if not m.startswith("single"))
    ['ferl', 'ferl_hull', 'lqr', 'nearest']

    ``skipped`` says which fusions could not be built (the hull needs d + 1
    centres spanning the box).
    """
    from ..ensemble import FuzzyEnsemble
    from ..exceptions import FerlValueError
    from ..sim import rollout
    from ..stats import wilson_interval
    from ..validity import ValidatedEnsemble

    n = positive_int(plants, "plants")
    space = partition.space if partition.space is not None else task.plant.default_space
    rng = np.random.default_rng(seed)
    psi = space.sample(n, rng)
    x0 = task.sample_x0(n, rng)
    ctrls, skipped = {}, {}
    for method, fusion in (("ferl", "fcm"), ("ferl_hull", "hull"), ("nearest", "nearest")):
        try:
            ctrls[method] = FuzzyEnsemble(bank, partition, fusion=fusion, check_centers=False)
        except FerlValueError as err:             # the hull needs d + 1 spanning centres
            skipped[method] = str(err)
    if validity is not None:
        ctrls["ferl_validated"] = ValidatedEnsemble(bank, partition, validity, check_centers=False)
    for k, pol in enumerate(bank):
        ctrls[f"single-{k}"] = (lambda x, _psi, pol=pol: pol(x))
    note = None
    if lqr:
        law, note = _per_plant_lqr(task, psi)
        if law is not None:
            ctrls["lqr"] = law
    methods, success = {}, {}
    for name, ctrl in ctrls.items():
        res = rollout(task.plant, ctrl, psi, x0, steps=task.steps)
        ok = task.success(res.states)
        fails = int((~ok).sum())
        lo, hi = wilson_interval(fails, n)
        methods[name] = {"failures": fails, "n": n, "failure": fails / n,
                         "wilson95": [lo, hi]}
        success[name] = ok.astype(bool).tolist()
    singles = [m for m in methods if m.startswith("single-")]
    best = min(singles, key=lambda m: (methods[m]["failure"], m))
    return {"task": task.name, "n_plants": n, "seed": int(seed), "units": "fractions",
            "test": {"steps": task.steps, "dt": task.dt, "success_tol": task.success_tol,
                     "success_window": task.success_window,
                     "success_states": [task.plant.state_names[i]
                                        for i in task.success_states],
                     "random_start": task.random_start},
            "param_names": list(space.names), "methods": methods,
            "best_single": {"method": best, **methods[best]},
            "lqr_note": note, "skipped": skipped, "plants": psi.tolist(), "x0": x0.tolist(),
            "success": success}


def task_markdown(result):
    """A Markdown table of :func:`evaluate_task_bank`'s failure rates (single policies
    summarised by the best).

    Examples
    --------
    >>> print(task_markdown({"task": "t", "n_plants": 10, "methods": {
    ...     "ferl": {"failures": 1, "n": 10, "failure": 0.1, "wilson95": [0.018, 0.404]}},
    ...     "best_single": {"method": "single-0", "failures": 2, "n": 10, "failure": 0.2,
    ...                     "wilson95": [0.057, 0.51]}}))
    | t, 10 held-out plants | failures | failure % [95 % Wilson] |
    |---|---|---|
    | ferl | 1 | 10.00 [1.80, 40.40] |
    | best single (single-0) | 2 | 20.00 [5.70, 51.00] |
    """
    rows = [f"| {result['task']}, {result['n_plants']} held-out plants | failures | "
            f"failure % [95 % Wilson] |", "|---|---|---|"]

    def row(label, m):
        lo, hi = m["wilson95"]
        return f"| {label} | {m['failures']} | {100 * m['failure']:.2f} " \
               f"[{100 * lo:.2f}, {100 * hi:.2f}] |"

    for name, m in result["methods"].items():
        if not name.startswith("single-"):
            rows.append(row(name, m))
    b = result["best_single"]
    rows.append(row(f"best single ({b['method']})", b))
    return "\n".join(rows)
