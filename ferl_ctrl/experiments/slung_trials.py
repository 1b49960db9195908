"""The slung-load experiment over independent trainings: spread and paired tests.

The paper's table (:mod:`ferl_ctrl.experiments.slung_load`) comes from one
training of the two policies (cable lengths L = 0.5 m and L = 1 m), so it
cannot tell the ensemble's advantage from the luck of one seed.  This
experiment repeats the training ``n_trials`` times with new seeds and flies
every trial's three controllers -- policy L = 0.5, policy L = 1 and their
fuzzy ensemble at L = 0.75 m, each alone over the paper's whole schedule --
through the same batched rollout as the paper's table.  It reports, per
controller, the tracking RMSE per axis and in 3-D in the last calm window
(50-65 s) and in the wind window (65-80 s): the median over trials with its
bootstrap 95 % interval and the range.  The ensemble is compared with each
single policy *paired by trial* (the same training gave both): the median
paired difference with its bootstrap interval, the exact two-sided Wilcoxon
signed-rank p-value and Holm's correction over every comparison of the table
(:mod:`ferl_ctrl.stats`).

Training.  The ``2 n_trials`` agents are trained as one lock-step group
(:func:`~ferl_ctrl.experiments.slung_load.train_agents`: the two centres repeated
once per trial; trial ``j`` owns centres ``2 j`` and ``2 j + 1``, whose agent
seeds are :func:`ferl_ctrl.rl.agent_seed` ``(seed, 2 j + i, 0)``, so trial 0 is
the single experiment's pair): one batched network update serves all the
agents, about twice as fast per agent step on this CPU as training the trials
one after the other.  As in the paper (and the shipped
``slung-load-L*`` banks) each policy is checked at its own centre only
(``validation=0``, no retry round) and keeps its best-evaluated snapshot over
its whole budget.  The run is resumable: the training checkpoints its groups,
every trial's bank and flight are saved as they are made, and a rerun
continues; the summary is rewritten from the saved flights.  A folder holds one
run: its ``n_trials``, ``seed`` and training settings are fixed when it starts.

``ferl reproduce slung-load-trials --trials 10 --out DIR`` writes
``DIR/trials/s<j>/`` (bank, training summary, ``results.json``),
``DIR/summary.json``, ``DIR/summary.md`` and ``DIR/slung_trials.png``.

Examples
--------
The statistics of saved flights (two made-up trials, RMSE in m):

>>> from ferl_ctrl.experiments.slung_trials import summarize
>>> rows = {"policy L=0.5": {"3d": [0.04, 0.04, 0.04, 0.05]},
...         "policy L=1": {"3d": [0.03, 0.03, 0.03, 0.04]},
...         "ensemble": {"3d": [0.02, 0.02, 0.02, 0.03]}}
>>> s = summarize([{"rows": rows}, {"rows": rows}], axes=("3d",), n_boot=100)
>>> s["controllers"]["ensemble"]["calm"]["3d"]["median"]
0.02
>>> s["comparisons"][0]["against"], round(s["comparisons"][0]["median_difference"], 3)
('policy L=0.5', -0.02)
"""

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass

import numpy as np

from .. import safeio
from ..checks import choice, positive, positive_int
from ..exceptions import FerlValueError
from .slung_load import ROWS, SlungLoadConfig, run_slung_load, train_agents

__all__ = ["SlungTrialsConfig", "run_slung_trials", "summarize", "markdown", "main"]

FORMAT = "ferl-slung-trials/1"
CONTROLLERS = ROWS[1:]
"""The controllers flown alone: the two single policies and their ensemble."""
SINGLES = CONTROLLERS[:2]
ENSEMBLE = CONTROLLERS[2]
CONDITIONS = {"calm": 2, "wind": 3}
"""Scored window of each condition (index into the paper's four windows):
the last calm window (50-65 s) and the wind window (65-80 s)."""
AXES = ("x", "y", "z", "3d")


@dataclass
class SlungTrialsConfig:
    """Settings of the slung-load trials (the paper's flight and training otherwise)."""

    n_trials: int = 10
    """Independent trainings of the two policies.  Ten, so that the exact paired
    Wilcoxon test can reach p < 0.05 after Holm's correction (with 5 trials
    its smallest two-sided p-value is 0.0625)."""
    seed: int = 0
    """Base seed of the agent seeds (:func:`ferl_ctrl.rl.agent_seed`)."""
    train_steps: int = SlungLoadConfig.train_steps
    """Environment steps per agent (the single experiment's default)."""
    noise_sigma: float = SlungLoadConfig.noise_sigma
    """OU exploration noise on the normalised action."""
    L_train: tuple = SlungLoadConfig.L_train
    """Cable lengths of the two policies (m)."""
    L_true: float = SlungLoadConfig.L_true
    """Cable length of the flown plant (m)."""
    executor: str = "serial"
    """``"serial"``: all agents in one lock-step group; ``"processes"``: one group per
    worker (``n_workers``, all cores by default)."""
    n_workers: int = None
    """Groups of the ``"processes"`` executor."""

    def __post_init__(self):
        self.n_trials = positive_int(self.n_trials, "n_trials")
        self.seed = positive_int(self.seed, "seed", minimum=0)
        self.noise_sigma = positive(self.noise_sigma, "noise_sigma")
        flight = self.flight()                  # checks the settings it shares
        self.train_steps, self.L_train, self.L_true = \
            flight.train_steps, flight.L_train, flight.L_true
        self.executor = choice(self.executor, "executor", ("serial", "processes"))
        if self.n_workers is not None:
            self.n_workers = positive_int(self.n_workers, "n_workers")

    def flight(self, bank=None):
        """The :class:`~ferl_ctrl.experiments.slung_load.SlungLoadConfig` of one trial's flight
        (and of its training)."""
        return SlungLoadConfig(L_train=self.L_train, L_true=self.L_true,
                               train_steps=self.train_steps, noise_sigma=self.noise_sigma,
                               seed=self.seed, bank=bank, figure=False)

    def identity(self):
        """What fixes the trained agents: a folder holds one run of these."""
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()
                if k not in ("executor", "n_workers")}


def _trial_dir(out_dir, j):
    return os.path.join(out_dir, "trials", f"s{j}")


def _check_identity(out_dir, config):
    path = os.path.join(out_dir, "config.json")
    ident = config.identity()
    if os.path.exists(path):
        with open(path) as f:
            found = json.load(f)
        if found != ident:
            raise FerlValueError(
                f"{out_dir!r} holds a slung-load trials run with settings {found}; this run "
                f"asks for {ident}. Rerun with those settings to continue it, or use a new "
                "--out folder")
    else:
        safeio.write_json(path, ident)


def _train(config, out_dir, progress):
    """Train every trial's agents in one lock-step run; save each trial's bank."""
    from ..bank import PolicyBank

    bank, report = train_agents(config.flight(), repeats=config.n_trials,
                                executor=config.executor, n_workers=config.n_workers,
                                checkpoint_dir=os.path.join(out_dir, "checkpoints"),
                                progress=progress)
    rep = report.to_dict()
    n = len(config.L_train)
    for j in range(config.n_trials):
        folder = _trial_dir(out_dir, j)
        own = slice(n * j, n * (j + 1))
        summary = {k: rep[k][own] for k in ("seeds", "success", "steps_to_success",
                                               "best_return", "env_steps")}
        summary.update(wall_time=report.wall_time / config.n_trials,
                       wall_time_note=f"the lock-step run of all {config.n_trials} trials "
                                      f"({report.wall_time:.0f} s) shared equally",
                       executor=config.executor, config=rep["config"])
        os.makedirs(folder, exist_ok=True)
        PolicyBank([bank[i] for i in range(own.start, own.stop)]).save(
            os.path.join(folder, "bank"))
        safeio.write_json(os.path.join(folder, "training_report.json"), summary)


def run_slung_trials(config=None, out_dir="out/slung_trials", progress=True):
    """Train (or resume) the trials, fly each one, write the summary.

    Parameters
    ----------
    config : SlungTrialsConfig, optional
    out_dir : str, optional
        The run's folder (created; see the module docstring for its layout).
    progress : bool, optional
        Training progress bar and one line per flown trial.

    Returns
    -------
    dict
        :func:`summarize` of the flights.
    """
    cfg = SlungTrialsConfig() if config is None else config
    os.makedirs(out_dir, exist_ok=True)
    _check_identity(out_dir, cfg)
    banks = [os.path.join(_trial_dir(out_dir, j), "bank") for j in range(cfg.n_trials)]
    if not all(os.path.isfile(os.path.join(b, "bank.json")) for b in banks):
        _train(cfg, out_dir, progress)
    flights = []
    for j, bank in enumerate(banks):
        path = os.path.join(_trial_dir(out_dir, j), "results.json")
        if not os.path.exists(path):
            t0 = time.perf_counter()
            res = run_slung_load(cfg.flight(bank=bank), out_dir=_trial_dir(out_dir, j))
            if progress:
                print(f"trial {j}: 3-D RMSE calm / wind (m): " + ", ".join(
                    f"{r} {res.rows[r]['3d'][CONDITIONS['calm']]:.4f} / "
                    f"{res.rows[r]['3d'][CONDITIONS['wind']]:.4f}" for r in CONTROLLERS)
                    + f" ({time.perf_counter() - t0:.0f} s)")
        with open(path) as f:
            flights.append(json.load(f))
    summary = summarize(flights)
    summary["config"] = cfg.identity()
    summary["config"]["executor"] = cfg.executor
    safeio.write_json(os.path.join(out_dir, "summary.json"), summary)
    safeio.write_file(os.path.join(out_dir, "summary.md"), markdown(summary))
    _figure(summary, flights, os.path.join(out_dir, "slung_trials.png"))
    return summary


def summarize(flights, axes=AXES, n_boot=None, seed=None):
    """Statistics over trials of the controllers flown alone.

    Parameters
    ----------
    flights : list of dict
        Per trial, the ``results.json`` of
        :func:`~ferl_ctrl.experiments.slung_load.run_slung_load` (its ``"rows"``:
        controller -> axis -> RMSE per window).
    axes : sequence of str, optional
    n_boot, seed : int, optional
        Bootstrap resamples and seed (:mod:`ferl_ctrl.stats` defaults).

    Returns
    -------
    dict
        ``"controllers"``: controller -> condition -> axis -> ``median, low, high``
        (bootstrap 95 % interval), ``min, max, values``; ``"comparisons"``: one
        record per condition, axis and single policy -- the ensemble minus the
        policy (negative: the ensemble tracks better), its interval, the exact
        Wilcoxon p-value and Holm's over all the records; ``"training"``; ``"n_trials"``.
    """
    from .. import stats

    kw = {k: v for k, v in (("n_boot", n_boot), ("seed", seed)) if v is not None}
    if not flights:
        raise FerlValueError("summarize needs at least one trial's flight, got none")
    vals = {c: {cond: {ax: np.array([f["rows"][c][ax][w] for f in flights])
                       for ax in axes} for cond, w in CONDITIONS.items()}
            for c in CONTROLLERS}
    controllers = {}
    for c, by_cond in vals.items():
        controllers[c] = {}
        for cond, by_ax in by_cond.items():
            controllers[c][cond] = {}
            for ax, v in by_ax.items():
                b = stats.bootstrap_median(v, **kw)
                controllers[c][cond][ax] = {"median": b["median"], "low": b["low"],
                                            "high": b["high"], "min": float(v.min()),
                                            "max": float(v.max()), "values": v.tolist()}
    comparisons = []
    for cond in CONDITIONS:
        for ax in axes:
            rates = {c: vals[c][cond][ax] for c in CONTROLLERS}
            res = stats.compare(rates, reference=ENSEMBLE, against=list(SINGLES), **kw)
            for s in SINGLES:
                r = res[s]
                comparisons.append({"condition": cond, "axis": ax, "against": s,
                                    "median_difference": r["median_difference"],
                                    "low": r["low"], "high": r["high"],
                                    "better_in": int(np.sum(vals[ENSEMBLE][cond][ax]
                                                            < vals[s][cond][ax])),
                                    "n": r["n"], "pvalue": r["pvalue"], "test": r["test"]})
    holm = stats.holm([c["pvalue"] for c in comparisons]) if comparisons else []
    for c, p in zip(comparisons, holm):
        c["pvalue_holm"] = float(p)
    training = {}
    if all("info" in f and "training" in f["info"] for f in flights):
        tr = [f["info"]["training"] for f in flights]
        steps = [int(np.sum(t["env_steps"])) for t in tr]
        training = {"agents_succeeded": int(sum(np.sum(t["success"]) for t in tr)),
                    "agents": int(sum(np.size(t["success"]) for t in tr)),
                    "env_steps_per_trial": int(np.median(steps)),
                    "wall_time_s_per_trial": float(np.median([t.get("wall_time") or np.nan
                                                              for t in tr]))}
    return {"format": FORMAT, "n_trials": len(flights), "axes": list(axes),
            "conditions": {k: {"window": flights[0].get("windows", [None] * 4)[w]}
                           for k, w in CONDITIONS.items()},
            "controllers": controllers, "comparisons": comparisons,
            "holm_family": len(comparisons), "training": training}


def markdown(summary):
    """The summary as markdown tables (RMSE in m)."""
    n = summary["n_trials"]
    lines = [f"### Slung-load tracking over {n} training trials", "",
             "Tracking RMSE (m) of each controller flown alone at L = 0.75 m: median over "
             "trials [bootstrap 95 % interval] (min-max).", ""]
    for cond, info in summary["conditions"].items():
        w = info.get("window")
        when = f", {w[0]:g} <= t < {w[1]:g} s" if w else ""
        lines += [f"**{cond}{when}**", "", "| controller | " + " | ".join(summary["axes"])
                  + " |", "|---" * (len(summary["axes"]) + 1) + "|"]
        for c, rec in summary["controllers"].items():
            cells = [f"{r['median']:.4f} [{r['low']:.4f}, {r['high']:.4f}] "
                     f"({r['min']:.4f}-{r['max']:.4f})"
                     for r in (rec[cond][ax] for ax in summary["axes"])]
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["**Ensemble minus single policy**, paired by trial (m; negative: the ensemble "
              "tracks better). Exact two-sided Wilcoxon signed-rank test; Holm over all "
              f"{summary['holm_family']} comparisons.", "",
              "| condition | axis | against | median difference [95 % CI] | ensemble better "
              "in | p | Holm p |", "|---|---|---|---|---|---|---|"]
    for c in summary["comparisons"]:
        lines.append(f"| {c['condition']} | {c['axis']} | {c['against']} | "
                     f"{c['median_difference']:+.4f} [{c['low']:+.4f}, {c['high']:+.4f}] | "
                     f"{c['better_in']}/{c['n']} | {c['pvalue']:.3g} | "
                     f"{c['pvalue_holm']:.3g} |")
    tr = summary.get("training") or {}
    if tr:
        lines += ["", f"Training: {tr['agents_succeeded']} of {tr['agents']} agents passed "
                  f"their centre; {tr['env_steps_per_trial']} env steps and "
                  f"{tr['wall_time_s_per_trial']:.0f} s per trial (median; the lock-step run "
                  "of all trials shared equally)."]
    return "\n".join(lines) + "\n"


def _figure(summary, flights, path):
    """Box plots of the 3-D RMSE per controller, calm and wind; trials joined."""
    from ..plotting import figure

    fig = figure(figsize=(9, 3.6))
    axs = fig.subplots(1, len(CONDITIONS), sharey=True)
    for ax, cond in zip(np.atleast_1d(axs), CONDITIONS):
        data = [summary["controllers"][c][cond]["3d"]["values"] for c in CONTROLLERS]
        ax.boxplot(data, widths=0.5)
        pos = np.arange(1, len(CONTROLLERS) + 1)
        ax.set_xticks(pos, list(CONTROLLERS))
        ax.plot(pos, np.array(data), color="0.6", lw=0.6, marker="o", ms=3, zorder=0)
        w = summary["conditions"][cond].get("window")
        ax.set_title(f"{cond}" + (f", {w[0]:g}-{w[1]:g} s" if w else ""), fontsize=9)
        ax.tick_params(axis="x", labelsize=8)
    np.atleast_1d(axs)[0].set_ylabel("3-D tracking RMSE (m)")
    fig.suptitle(f"Slung load at L = 0.75 m, {summary['n_trials']} training trials "
                 "(lines join one trial)", fontsize=9)
    fig.tight_layout()
    safeio.save_figure(fig, path)
    return path


def main(argv=None):
    """``ferl reproduce slung-load-trials [options]``."""
    ap = argparse.ArgumentParser(prog="ferl reproduce slung-load-trials",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/slung_trials", metavar="DIR",
                    help="the run's folder, created if missing; a rerun continues it "
                         "(default: %(default)s)")
    ap.add_argument("--trials", type=int, default=SlungTrialsConfig.n_trials, metavar="N",
                    help="independent trainings (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0, help="base seed (default: %(default)s)")
    ap.add_argument("--train-steps", type=int, default=SlungTrialsConfig.train_steps,
                    metavar="N", help="environment steps per agent (default: %(default)s)")
    ap.add_argument("--executor", choices=("serial", "processes"), default="serial",
                    help="one lock-step group, or one per core (default: %(default)s)")
    args = ap.parse_args(argv)
    cfg = SlungTrialsConfig(n_trials=args.trials, seed=args.seed,
                            train_steps=args.train_steps, executor=args.executor)
    summary = run_slung_trials(cfg, args.out)
    print(markdown(summary))
    return summary
