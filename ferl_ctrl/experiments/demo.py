"""The short demo behind ``ferl demo``: the whole pipeline on shipped defaults.

1. the paper's parameter box (l in [6, 8] m, m in [0.5, 2.5] kg) is clustered by
   fuzzy c-means into K = 10 clusters on normalised axes;
2. one policy per centre: the shipped DDPG bank ``pendulum-c10`` when it is
   installed, otherwise model-based stand-ins (an energy swing-up designed at
   each centre, :func:`~ferl_ctrl.experiments.failures.center_oracle_bank`),
   labelled as such in the table;
3. the policies are fused into a :class:`ferl_ctrl.FuzzyEnsemble` (FERL,
   FERLHull, nearest policy; with the shipped bank also ``ferl_validated``, the
   policy its :class:`~ferl_ctrl.ValidityMap` chooses, beyond the paper) and flown
   on all 1600 plants at once from the hanging position (batched
   :func:`ferl_ctrl.rollout`, 20 s at 50 N m), beside the DR policy (if shipped)
   and the model-based oracle;
4. the time-varying pendulum (mass and length steps) is swung up by the
   ensemble scheduled on online RLS estimates.

It writes ``demo.png`` (partition with failures, the time-varying response and
its estimates), ``table.md`` (failure rates) and ``summary.json``.
"""

import os
from dataclasses import asdict, dataclass

from .. import safeio

__all__ = ["DemoConfig", "run_demo"]


@dataclass
class DemoConfig:
    """Settings of the demo."""

    n_clusters: int = 10
    """Fuzzy clusters = policies."""
    grid: int = 40
    """Plants per parameter axis (40 gives the paper's 1600)."""
    u_max: float = 50.0
    """Torque limit (N m)."""
    seed: int = 0
    """Seed of fuzzy c-means."""


def _bank(cfg):
    from .. import pretrained
    from ..fuzzy import fcm
    from ..models import pendulum
    from .failures import center_oracle_bank

    name = f"pendulum-c{cfg.n_clusters}"
    if name in pretrained.available():
        pre = pretrained.load(name)
        dr = pretrained.load("pendulum-dr").bank[0] \
            if "pendulum-dr" in pretrained.available() else None
        return pre.bank, pre.partition, dr, f"DDPG ({name})", pre.validity
    space = pendulum.default_space()
    part = fcm(space.grid(cfg.grid), cfg.n_clusters, space=space, seed=cfg.seed)
    return center_oracle_bank(part, cfg.u_max), part, None, "centre swing-up stand-ins", None


def run_demo(out_dir="out/demo", config=None):
    """Run the demo; write ``demo.png``, ``table.md`` and ``summary.json``.

    Parameters
    ----------
    out_dir : str
        Output folder (created).
    config : DemoConfig, optional

    Returns
    -------
    dict
        The summary (also written as JSON).
    """
    import numpy as np

    from ..plotting import figure, grid_label, pi_ticks, plot_partition
    from .failures import FailureConfig, run_failure_stats
    from .time_varying import plot_response, run_time_varying

    cfg = config or DemoConfig()
    os.makedirs(out_dir, exist_ok=True)
    bank, part, dr, label, validity = _bank(cfg)
    methods = FailureConfig.methods + (("ferl_validated",) if validity is not None else ())
    fail = run_failure_stats([(bank, part, validity)], [dr],
                             FailureConfig(grid=cfg.grid, u_max=cfg.u_max, methods=methods),
                             label=label, progress=True)
    rates = {m: r[0] for m, r in fail.failure_rates.items()}
    tv = run_time_varying(bank, part, dr)

    fig = figure(figsize=(15, 4.4))
    axes = fig.subplots(1, 3)
    failed = ~fail.success["ferl"]
    plot_partition(part, fail.psi, failed=failed, ax=axes[0], units={"l": "m", "m": "kg"})
    axes[0].set_title(f"FERL failures: {int(failed.sum())} of {fail.psi.shape[0]} plants "
                      f"({grid_label(fail.psi)}, K = {part.n_clusters})", fontsize=10)
    axes[0].legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize="small")
    for name, theta in tv["theta"].items():          # unwrapped: upright at multiples of 2 pi
        ok = "ok" if tv["success"][name] else "failed"
        axes[1].plot(tv["time"], np.unwrap(theta), label=f"{name} ({ok})")
    axes[1].set(xlabel="t (s)", ylabel=r"$\theta$ (rad), unwrapped")
    pi_ticks(axes[1])
    axes[1].legend(fontsize=7)
    plot_response(tv, estimate_ax=axes[2])
    axes[1].set_title("time-varying pendulum (m: 2 -> 3 kg at 2 s, l: 7 -> 8 m at 4 s)",
                      fontsize=10)
    axes[2].set_title("online RLS estimates (forgetting 0.998)", fontsize=10)
    fig.tight_layout()
    safeio.save_figure(fig, os.path.join(out_dir, "demo.png"), dpi=110)

    lines = [f"Policies: {label}.  {fail.psi.shape[0]} pendulums from theta = pi, 20 s at "
             f"{cfg.u_max:g} N m; success = |theta| <= 0.1 rad over the final 5 s.",
             "This is ONE training trial (the shipped bank, chosen among trials on selection "
             "plants); medians over trials with intervals: `ferl reproduce trials-c10` "
             "(in the repository: docs/results/trials-c10-v64/summary.md).", "",
             "| controller | failure rate of this bank (%) |", "|---|---|"]
    lines += [f"| {m} | {100 * r:.2f} |" for m, r in rates.items()]
    lines += ["", "| time-varying swing-up | success |", "|---|---|"]
    lines += [f"| {m} | {ok} |" for m, ok in tv["success"].items()]
    table = "\n".join(lines) + "\n"
    safeio.write_file(os.path.join(out_dir, "table.md"), table)
    summary = {"config": asdict(cfg), "policies": label,
               "failure_rates": rates,
               "time_varying_success": tv["success"]}
    safeio.write_json(os.path.join(out_dir, "summary.json"), summary, indent=2)
    print(table)
    return summary
