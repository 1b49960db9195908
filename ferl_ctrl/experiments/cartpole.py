"""The cart-pole bank: train it, map it, and measure it against per-plant LQR.

The third shipped model (:mod:`ferl_ctrl.models.cartpole`) exercises the
pipeline in three parameters: fuzzy c-means over the box of cart mass ``M``,
pole mass ``m`` and pole length ``l``, one DDPG balance-and-recover policy per
centre (:func:`ferl_ctrl.train_policies`, through ``ferl train --model
ferl_ctrl.models.cartpole:task``'s own function), the validity map on
validation plants (:data:`VALIDATION_SEED`), and the held-out comparison
(:data:`~ferl_ctrl.experiments.task_bank.HELDOUT_SEED`, distinct from both) of
FERL, the hull and nearest fusions, the validated fusion, each policy alone and
a per-plant discrete LQR designed on the true parameters, saturated at the force
limit.

* ``ferl reproduce cartpole train --out DIR`` trains the bank
  (``--clusters``, ``--steps``) and writes it with its validity map;
* ``ferl reproduce cartpole evaluate [BANK] [--out DIR]`` writes
  ``cartpole.json`` (failures with 95 % Wilson intervals), ``partition.png`` (the
  centres in 3-D) and ``failures.png`` (the failure rates and where the plants
  that fail lie) into ``DIR`` (``docs/results/cartpole`` by default).
"""

import os
import time

import numpy as np

from .. import safeio
from ..checks import positive_int
from ..exceptions import FerlValueError
from .pretrain import PretrainConfig, refined_per_center
from .task_bank import HELDOUT_SEED, evaluate_task_bank, task_markdown

__all__ = ["MODEL", "BANK", "VALIDATION_SEED", "N_VALIDATION", "N_HELDOUT",
           "train_bank", "refine_bank", "evaluate_bank", "plot_partition_3d", "plot_failures",
           "docs_table", "main"]

MODEL = "ferl_ctrl.models.cartpole:task"
"""The model spec of the cart-pole task (recorded in the bank's manifest)."""
BANK = "cartpole-c8"
"""The shipped bank."""
VALIDATION_SEED = 7062
"""Seed of the validity map's validation plants and starts (not the held-out seed)."""
N_VALIDATION = 1000
"""Validation plants of the validity map."""
N_HELDOUT = 500
"""Held-out test plants."""


def train_bank(out_dir, n_clusters=8, total_steps=30_000, seed=0, validation=16, retries=1,
               executor="serial", checkpoint_dir=None, progress=True,
               n_validation=N_VALIDATION):
    """Train the cart-pole bank and save it with its validity map.

    Parameters
    ----------
    out_dir : str
        Bank folder (the :mod:`ferl_ctrl.pretrained` layout).
    n_clusters : int, optional
        Centres K of fuzzy c-means over the 3-D box (1728 grid points).
    total_steps : int, optional
        DDPG environment steps per agent.
    seed : int, optional
        Base seed of the agents.
    validation : int, optional
        Cell validation plants per centre (random starts of the task).
    retries : int, optional
        Rounds of retraining the centres that fail a validation plant.
    executor : str, optional
        See :func:`ferl_ctrl.train_policies`.
    checkpoint_dir : str, optional
    progress : bool, optional
    n_validation : int, optional
        Validation plants of the validity map (seed :data:`VALIDATION_SEED`).

    Returns
    -------
    ferl_ctrl.pretrained.Pretrained
    """
    from .. import pretrained
    from ..validity import build_validity_map
    from .pretrain import train_pendulum_bank

    cfg = PretrainConfig(model=MODEL, n_clusters=n_clusters, validation=validation,
                         retries=retries, agent={"total_steps": total_steps, "seed": seed})
    t0 = time.perf_counter()
    pre = train_pendulum_bank(out_dir, cfg, executor=executor, checkpoint_dir=checkpoint_dir,
                              progress=progress)
    t1 = time.perf_counter()
    vmap = build_validity_map(pre.task, pre.bank, plants=positive_int(n_validation,
                                                                      "n_validation"),
                              space=pre.partition.space, seed=VALIDATION_SEED)
    manifest = dict(pre.manifest, validity={"plants": int(n_validation),
                                            "seed": VALIDATION_SEED,
                                            "starts": "the task's random starts",
                                            "build_time_s": time.perf_counter() - t1},
                    total_wall_time_s=time.perf_counter() - t0)
    pretrained.save(out_dir, pre.bank, pre.partition, manifest, vmap)
    return pretrained.load(pre.name, path=out_dir)


def refine_bank(source, out_dir, budget=100_000, total_steps=50_000, action="add", seeds=1,
                n_validation=N_VALIDATION, progress=True):
    """Add centres where a cart-pole bank fails (:func:`ferl_ctrl.refine_ensemble`).

    The refinement looks for failures on its own random validation plants
    (``refine_ensemble``'s seed 7919, never the held-out plants), adds a
    centre at the medoid of the failures (``action="add"``) with a new DDPG
    agent of ``total_steps``, and keeps it only if the fused ensemble then
    fails fewer validation plants; the validity map is rebuilt for the new
    bank (seed :data:`VALIDATION_SEED`).

    Parameters
    ----------
    source : str
        A shipped name or bank folder (a cart-pole bank).
    out_dir : str
        Folder of the refined bank (named ``cartpole-c<K>`` after its size).
    budget : int, optional
        Environment steps the refinement may spend.
    total_steps : int, optional
        Steps of each new agent.
    action : str, optional
        See :func:`ferl_ctrl.refine_ensemble`.
    seeds : int, optional
        Agents per move.
    n_validation : int, optional
        Validation plants of the refinement and of the rebuilt validity map.
    progress : bool, optional

    Returns
    -------
    ferl_ctrl.pretrained.Pretrained
    """
    from .. import pretrained
    from ..refine import refine_ensemble
    from ..rl.ddpg_config import DDPGConfig
    from ..validity import build_validity_map

    pre = pretrained.load_ref(source, "source")
    if pre.manifest.get("model") != MODEL:
        raise FerlValueError(f"{source!r} is not a cart-pole bank (model "
                             f"{pre.manifest.get('model')!r}, expected {MODEL!r})")
    pretrained.check_target(out_dir)
    cfg = DDPGConfig(**{**(pre.manifest.get("config") or {}),
                        "total_steps": positive_int(total_steps, "total_steps")})
    t0 = time.perf_counter()
    bank, part, history = refine_ensemble(pre.task, pre.partition, pre.bank, target=0.0,
                                          budget=budget, n_validation=n_validation,
                                          n_check=0, config=cfg, seeds=seeds, action=action,
                                          cell_validation=16, progress=progress)
    t1 = time.perf_counter()
    vmap = build_validity_map(pre.task, bank, plants=n_validation, space=part.space,
                              seed=VALIDATION_SEED)
    name = f"cartpole-c{part.n_clusters}"
    manifest = dict(pre.manifest, name=name, refined_from=pre.name, refinement=history,
                    centers=np.asarray(part.centers).tolist(),
                    per_center=refined_per_center(pre.manifest.get("per_center"), history),
                    refine_config={"budget": budget, "total_steps": total_steps,
                                   "action": action, "seeds": seeds,
                                   "n_validation": n_validation},
                    refine_wall_time_s=t1 - t0,
                    env_steps_total=int(pre.manifest.get("env_steps_total", 0))
                    + int(history[-1]["env_steps"]),
                    validity={"plants": int(n_validation), "seed": VALIDATION_SEED,
                              "starts": "the task's random starts",
                              "build_time_s": time.perf_counter() - t1},
                    created=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    pretrained.save(out_dir, bank, part, manifest, vmap)
    return pretrained.load(name, path=out_dir)


def plot_partition_3d(partition, result=None, ax=None):
    """The fuzzy centres in the 3-D box (M, m, l), with the held-out plants FERL fails.

    Parameters
    ----------
    partition : FuzzyPartition
    result : dict, optional
        :func:`evaluate_bank`'s result: its held-out plants are drawn small,
        FERL's failures as crosses.
    ax : matplotlib 3-D axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(6.4, 5.2))
        ax = fig.add_subplot(projection="3d")
    fig = ax.figure
    c = np.asarray(partition.centers)
    names = partition.space.names
    if result is not None:
        psi = np.asarray(result["plants"])
        ax.scatter(psi[:, 0], psi[:, 1], psi[:, 2], s=3, c="0.75", alpha=0.5,
                   label=f"held-out plants ({len(psi)})")
        bad = ~np.asarray(result["success"]["ferl"])
        if bad.any():
            ax.scatter(psi[bad, 0], psi[bad, 1], psi[bad, 2], marker="x", c="C3", s=30,
                       label=f"FERL fails ({int(bad.sum())})")
    ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=80, c=np.arange(len(c)), cmap="tab10",
               edgecolors="k", depthshade=False, label=f"centres (K = {len(c)})")
    for k, ck in enumerate(c):
        ax.text(ck[0], ck[1], ck[2], f" {k}", fontsize=8)
    (x0, x1), (y0, y1), (z0, z1) = partition.space.bounds.values()
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(z0, z1)
    units = {"M": "kg", "m": "kg", "l": "m"}
    ax.set_xlabel(f"{names[0]} ({units.get(names[0], '')})")
    ax.set_ylabel(f"{names[1]} ({units.get(names[1], '')})")
    ax.set_zlabel(f"{names[2]} ({units.get(names[2], '')})")
    ax.set_title("Cart-pole: fuzzy c-means centres in the (M, m, l) box")
    ax.legend(loc="upper left", fontsize=8)
    return fig


def plot_failures(result, ax=None):
    """Failure rates with 95 % Wilson intervals, and which plants each method fails.

    Parameters
    ----------
    result : dict
        :func:`evaluate_bank`'s result.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    labels = {"ferl": "FERL (fcm)", "ferl_hull": "FERL hull", "nearest": "nearest",
              "ferl_validated": "validated", "lqr": "per-plant LQR"}
    rows = [(labels[m], result["methods"][m]) for m in labels if m in result["methods"]]
    b = result["best_single"]
    rows.append((f"best single ({b['method'].split('-')[1]})", b))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2),
                                   gridspec_kw={"width_ratios": [1.1, 1]})
    y = np.arange(len(rows))
    rate = np.array([100 * r["failure"] for _, r in rows])
    lo = np.array([100 * r["wilson95"][0] for _, r in rows])
    hi = np.array([100 * r["wilson95"][1] for _, r in rows])
    ax1.barh(y, rate, color=[f"C{i}" for i in range(len(rows))], alpha=0.8)
    ax1.errorbar(rate, y, xerr=[rate - lo, hi - rate], fmt="none", ecolor="k", capsize=3)
    for yi, (_, r) in zip(y, rows):
        ax1.text(hi[yi] + 0.3, yi, f"{r['failures']}/{r['n']}", va="center", fontsize=8)
    ax1.set_yticks(y, [n for n, _ in rows])
    ax1.invert_yaxis()
    ax1.set_xlabel("failure on held-out plants (%) with 95 % Wilson interval")
    ax1.set_title(f"{result['n_plants']} held-out plants, random starts")
    psi = np.asarray(result["plants"])
    names = result["param_names"]
    mass_ratio, length = psi[:, 1] / psi[:, 0], psi[:, 2]
    ax2.scatter(mass_ratio, length, s=4, c="0.8", label="held-out plants")
    marks = (("ferl", "x", "C0"), ("ferl_validated", "+", "C3"), ("lqr", "o", "C4"),
             (b["method"], "s", "C5"))
    for m, marker, color in marks:
        if m not in result["success"]:
            continue
        bad = ~np.asarray(result["success"][m])
        style = {"facecolors": "none", "edgecolors": color} if marker in "os" else \
            {"c": color}
        label = labels.get(m, m if m != b["method"] else f"best single ({m.split('-')[1]})")
        ax2.scatter(mass_ratio[bad], length[bad], marker=marker, s=28,
                    label=f"{label} fails ({int(bad.sum())})", **style)
    ax2.set_xscale("log")
    from matplotlib.ticker import NullFormatter

    ax2.xaxis.set_minor_formatter(NullFormatter())
    ax2.set_xticks([0.03, 0.1, 0.3, 1.0], ["0.03", "0.1", "0.3", "1"])
    ax2.set_xlabel(f"mass ratio {names[1]} / {names[0]}")
    ax2.set_ylabel(f"pole length {names[2]} (m)")
    ax2.set_title("where the failures lie")
    ax2.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def evaluate_bank(bank=BANK, out_dir=None, plants=N_HELDOUT, seed=HELDOUT_SEED,
                  figures=True):
    """Held-out comparison of a cart-pole bank; the JSON and figures of the docs.

    Parameters
    ----------
    bank : str, optional
        A shipped name or a bank folder (its manifest names the cart-pole model).
    out_dir : str, optional
        Writes ``cartpole.json``, and with ``figures`` ``partition.png`` and
        ``failures.png``.
    plants : int, optional
    seed : int, optional
        Seed of the held-out plants and starts
        (:data:`~ferl_ctrl.experiments.task_bank.HELDOUT_SEED`).
    figures : bool, optional

    Returns
    -------
    dict
        :func:`~ferl_ctrl.experiments.task_bank.evaluate_task_bank`'s result,
        with ``bank``, ``model``, ``goals`` (FERL within 2 percentage points of
        the per-plant LQR; the validated fusion no worse than FERL) and the
        bank's training figures.
    """
    from .. import pretrained

    pre = pretrained.load_ref(bank, "bank")
    if pre.task is None or pre.manifest.get("model") != MODEL:
        raise FerlValueError(f"bank {bank!r} is not a cart-pole bank (its manifest names "
                             f"model {pre.manifest.get('model')!r}, expected {MODEL!r})")
    t0 = time.perf_counter()
    res = evaluate_task_bank(pre.bank, pre.partition, pre.task, pre.validity, plants=plants,
                             seed=seed)
    m = res["methods"]
    gap = 100 * (m["ferl"]["failure"] - m["lqr"]["failure"])
    goals = {"ferl_minus_lqr_pp": gap, "ferl_within_2pp_of_lqr": bool(gap <= 2.0)}
    if "ferl_validated" in m:
        goals["validated_no_worse_than_ferl"] = bool(
            m["ferl_validated"]["failures"] <= m["ferl"]["failures"])
    man = pre.manifest
    res = {"bank": pre.name, "model": MODEL, **res, "goals": goals,
           "training": {"n_clusters": len(pre.bank),
                        "total_steps": man["pretrain"]["agent"]["total_steps"],
                        "env_steps_total": man.get("env_steps_total"),
                        "wall_time_s": man.get("wall_time_s"),
                        "center_success": [r.get("center_success")
                                           for r in man.get("per_center") or []]},
           "validity": man.get("validity"), "eval_time_s": time.perf_counter() - t0}
    if out_dir is not None:
        safeio.write_json(os.path.join(out_dir, "cartpole.json"), res)
        if figures:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            for name, fig in (("partition.png", plot_partition_3d(pre.partition, res)),
                              ("failures.png", plot_failures(res))):
                safeio.save_figure(fig, os.path.join(out_dir, name))
                plt.close(fig)
    return res


_LABELS = {"ferl": "FERL (fcm fusion)", "ferl_hull": "FERL, hull fusion",
           "nearest": "nearest centre", "ferl_validated": "validated fusion (validity map)",
           "lqr": "per-plant LQR, true parameters (reference)"}


def docs_table(result):
    """The reStructuredText table and goal line of the docs, made from a result.

    ``docs/guide/models.rst`` quotes this text verbatim (a test checks it
    against ``docs/results/cartpole/cartpole.json``).

    Parameters
    ----------
    result : dict
        :func:`evaluate_bank`'s result (or the JSON it wrote).

    Returns
    -------
    str

    Examples
    --------
    >>> res = {"n_plants": 10, "methods": {
    ...     "ferl": {"failures": 1, "n": 10, "failure": 0.1, "wilson95": [0.018, 0.404]},
    ...     "lqr": {"failures": 0, "n": 10, "failure": 0.0, "wilson95": [0.0, 0.278]}},
    ...     "best_single": {"method": "single-3", "failures": 4, "n": 10, "failure": 0.4,
    ...                     "wilson95": [0.168, 0.687]},
    ...     "goals": {"ferl_minus_lqr_pp": 10.0, "ferl_within_2pp_of_lqr": False}}
    >>> print(docs_table(res))
    .. list-table:: Cart-pole, 10 held-out plants with random starts
       :header-rows: 1
    <BLANKLINE>
       * - method
         - failures
         - failure % [95 % Wilson interval]
       * - FERL (fcm fusion)
         - 1 / 10
         - 10.00 [1.80, 40.40]
       * - per-plant LQR, true parameters (reference)
         - 0 / 10
         - 0.00 [0.00, 27.80]
       * - best single policy (policy 3)
         - 4 / 10
         - 40.00 [16.80, 68.70]
    <BLANKLINE>
    FERL minus LQR: +10.00 percentage points (goal: at most 2, missed).
    """
    rows = [(label, result["methods"][m]) for m, label in _LABELS.items()
            if m in result["methods"]]
    b = result["best_single"]
    rows.append((f"best single policy (policy {b['method'].split('-')[1]})", b))
    out = [f".. list-table:: Cart-pole, {result['n_plants']} held-out plants with random "
           f"starts", "   :header-rows: 1", "",
           "   * - method", "     - failures", "     - failure % [95 % Wilson interval]"]
    for label, r in rows:
        lo, hi = r["wilson95"]
        out += [f"   * - {label}", f"     - {r['failures']} / {r['n']}",
                f"     - {100 * r['failure']:.2f} [{100 * lo:.2f}, {100 * hi:.2f}]"]
    g = result["goals"]
    line = (f"FERL minus LQR: {g['ferl_minus_lqr_pp']:+.2f} percentage points (goal: at most "
            f"2, {'met' if g['ferl_within_2pp_of_lqr'] else 'missed'})")
    if "validated_no_worse_than_ferl" in g:
        v, f = result["methods"]["ferl_validated"], result["methods"]["ferl"]
        line += (f"; validated fusion {v['failures']} failures against FERL's "
                 f"{f['failures']} (goal: no worse, "
                 f"{'met' if g['validated_no_worse_than_ferl'] else 'missed'})")
    return "\n".join(out + ["", line + "."])


def main(argv=None):
    """``ferl reproduce cartpole {train,evaluate}``."""
    from .cli_args import FerlArgumentParser, plain_text

    ap = FerlArgumentParser(prog="ferl reproduce cartpole",
                            description=plain_text(__doc__.splitlines()[0]))
    sub = ap.add_subparsers(dest="command", required=True)
    tr = sub.add_parser("train", help="train the cart-pole bank with its validity map")
    tr.add_argument("--out", required=True, help="bank folder")
    tr.add_argument("--clusters", type=int, default=8, help="centres K (default 8)")
    tr.add_argument("--steps", type=int, default=30_000,
                    help="DDPG env steps per agent (default 30000)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--validation", type=int, default=16,
                    help="cell validation plants per centre (default 16)")
    tr.add_argument("--retries", type=int, default=1)
    tr.add_argument("--checkpoint-dir", default=None)
    rf = sub.add_parser("refine", help="add centres where a bank fails (refine_ensemble)")
    rf.add_argument("source", nargs="?", default=BANK)
    rf.add_argument("--out", required=True, help="folder of the refined bank")
    rf.add_argument("--budget", type=int, default=100_000,
                    help="env steps the refinement may spend (default 100000)")
    rf.add_argument("--steps", type=int, default=50_000,
                    help="env steps of each new agent (default 50000)")
    ev = sub.add_parser("evaluate", help="held-out comparison, JSON and figures")
    ev.add_argument("bank", nargs="?", default=BANK)
    ev.add_argument("--out", default=os.path.join("docs", "results", "cartpole"))
    ev.add_argument("--plants", type=int, default=N_HELDOUT)
    args = ap.parse_args(argv)
    if args.command == "train":
        pre = train_bank(args.out, n_clusters=args.clusters, total_steps=args.steps,
                         seed=args.seed, validation=args.validation, retries=args.retries,
                         checkpoint_dir=args.checkpoint_dir)
        ok = sum(bool(r.get("center_success")) for r in pre.manifest["per_center"])
        print(f"{pre.name}: {ok}/{len(pre.bank)} policies succeed on their own centre; "
              f"validity map of {pre.validity.n_plants} plants -> {args.out}")
        return 0
    if args.command == "refine":
        pre = refine_bank(args.source, args.out, budget=args.budget, total_steps=args.steps)
        print(f"{pre.name}: {len(pre.bank)} policies after the refinement of "
              f"{pre.manifest['refined_from']} -> {args.out}")
        return 0
    res = evaluate_bank(args.bank, args.out, plants=args.plants)
    print(task_markdown(res))
    print(docs_table(res))
    return 0

