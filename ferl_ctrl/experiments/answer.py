"""Which controller to use: the short answer, generated from the committed trials.

For each parameter box with committed training trials (the paper's box and the
hard family of :mod:`ferl_ctrl.experiments.hard`), one table: every controller's
held-out and grid failure (median over training trials with its bootstrap 95 %
interval), the paired comparison with FERL (Holm-adjusted exact Wilcoxon p on
the held-out plants), the training cost of its bank, and a verdict derived from
those numbers by a fixed rule (:func:`verdicts`):

* the *best* learned controller is the one with the lowest held-out median among those
  with at least two trials (any, if none has two): a one-trial row has no interval, so one
  lucky trial cannot displace a controller measured over many; it is compared with the best
  by the one-trial rule below;
* a learned controller is *tied with the best* when its interval overlaps the
  best one's (with one trial, when its median is within 0.5 pp);
* among the tied ones the cheapest (fewest training env steps per bank, then
  the lowest held-out median) is *recommended*; the others are "tied, at Nx the
  training"; the rest "fails X pp more than the best".  A validity map's
  rollouts are shown beside the training cost, not added to it: they are greedy
  rollouts of the trained bank (no gradient step, one batched call), a small
  fraction of the training's wall time, and counting each as a training step
  made the validated fusion look 20x dearer than the bank it uses;
* the oracle is the model-based reference with the true parameters, never a
  recommendation.

:func:`write_answer` writes ``docs/results/which-controller.txt`` (reStructuredText,
included by the docs page "Which controller") and ``which-controller.json``; a
test regenerates both from the JSON and compares.  Command line:
``ferl reproduce which-controller``.
"""

import json
import os

import numpy as np

from .trial_summary import GOAL_FAMILY

__all__ = ["BOXES", "collect", "verdicts", "rst_table", "short_table", "write_answer"]

BOXES = (
    {"key": "paper", "title": "The paper's box: l in [6, 8] m, m in [0.5, 2.5] kg",
     "trials": {10: "trials-c10-v64", 30: "trials-c30-v64", "q10": "trials-c10-q3"},
     "extra": {("ferl_validated", 10): "trials-c10-val"},
     "reused": {"trials-c10-val": ("validated-fresh", "pendulum-c10")},
     "adaptation": "time-varying/adaptation.json"},
    {"key": "hard", "title": "The hard box: l in [1, 8] m, m in [0.5, 2.5] kg",
     "trials": {10: "hard-c10", 30: "hard-c30"}, "extra": {}, "reused": {},
     "adaptation": "hard-c10/time-varying/adaptation.json"},
)
"""Boxes of the answer, the results folders of their K = 10 and K = 30 trials, and
folders that hold a method the main trials lack (the paper box's validated fusion comes
from the later trials of ``trials-c10-val``, evaluated after the validity maps existed)."""

_ROWS = (("ferl", 10, "FERL (u = sum mu_i pi_i, agreement filter)"),
         ("ferl_hull", 10, "FERLHull"),
         ("nearest", 10, "nearest centre's policy"),
         ("ferl_switched", 10, "FERL switched (nearest while swinging up)"),
         ("ferl_validated", 10, "validated fusion (the validity map's policy)"),
         ("best_single", 10, "best single policy (chosen on the other set)"),
         ("ferl", 30, "FERL"),
         ("ferl_validated", 30, "validated fusion"),
         ("ferl", "q10", "FERL, tabular Q-learning policies"),
         ("ferl_validated", "q10", "validated fusion, tabular Q-learning policies"),
         ("dr", 10, "domain randomisation (one policy, the ensemble's budget)"),
         ("oracle", 10, "oracle (true parameters, model-based)"))
TIE_ONE_TRIAL = 0.005
"""With a single trial (no interval), medians within this share are tied."""


def _load(path):
    if not os.path.isfile(path):
        return None
    with open(path) as fh:
        return json.load(fh)


def collect(results_dir):
    """The rows of every box from the committed summaries.

    Parameters
    ----------
    results_dir : str
        The results folder (``docs/results``).

    Returns
    -------
    list of dict
        One entry per box of :data:`BOXES`: ``key``, ``title``, ``rows``
        (method, K, label, trials, held-out and grid median / low / high,
        Holm p against FERL, env steps and wall time per bank) and
        ``evaluation`` (the test settings); a box with no summary has no rows.
    """
    out = []
    for box in BOXES:
        rows, evaluation = [], None
        for method, K, label in _ROWS:
            folder = box["extra"].get((method, K), box["trials"].get(K))
            if folder is None:
                continue
            summ = _load(os.path.join(results_dir, folder, "summary.json"))
            if summ is None:
                continue
            evaluation = evaluation or summ.get("evaluation")
            sets = summ["sets"]
            if method not in sets["heldout"]["methods"]:
                continue
            kind = "dr" if method == "dr" else "ferl"
            cost = summ.get("cost", {}).get(kind) or {}
            row = {"method": method, "K": K, "source": folder,
                   "reused": folder in box["reused"],
                   "label": label + (" (held-out set reused: see the note)"
                                     if folder in box["reused"] else "")}
            for s in ("heldout", "grid"):
                st = sets[s]["methods"][method]
                row[s] = {"median": st["median"], "low": st.get("low"),
                          "high": st.get("high"), "n": st["n"]}
            comp = sets["heldout"].get("comparisons", {}).get(method)
            same = folder == box["trials"].get(10)      # tested against this FERL row
            row["holm_p"] = None if comp is None or not same else comp.get("pvalue_holm")
            row["trials"] = row["heldout"]["n"]
            if method == "oracle":
                row["env_steps"], row["wall_time_s"] = 0, 0.0
            else:
                row["env_steps"] = (cost.get("env_steps") or {}).get("median")
                row["wall_time_s"] = (cost.get("wall_time_s") or {}).get("median")
            if method == "ferl_validated" and row["env_steps"] is not None:
                n_val = _validity_plants(results_dir, folder)
                row["validity_rollout_steps"] = None if n_val is None else \
                    n_val * _k(K) * int(summ["evaluation"]["steps"])
            rows.append(row)
        notes = []
        for folder, (fresh_dir, bank) in box["reused"].items():
            fresh = _load(os.path.join(results_dir, fresh_dir, "validated-fresh.json"))
            if fresh is None or not any(r["source"] == folder for r in rows):
                continue
            m = fresh["banks"][bank]["methods"]
            notes.append({"source": folder, "fresh": fresh_dir, "bank": bank,
                          "n": fresh["plants"]["n"],
                          "validated": [m["validated"][k] for k in ("failure", "lo", "hi")],
                          "ferl": [m["ferl"][k] for k in ("failure", "lo", "hi")]})
        adapt = _load(os.path.join(results_dir, box["adaptation"]))
        if adapt is not None:
            t = adapt["test"]
            adapt = {"source": box["adaptation"], "n": t["n"],
                     "rates": {k: [v["rate"], v["lo"], v["hi"]] for k, v in t["rates"].items()},
                     "paired": {k: {"diff": v["diff"], "lo": v["lo"], "hi": v["hi"],
                                    "p": v["mcnemar"]["p"]} for k, v in t["paired"].items()}}
        out.append({"key": box["key"], "title": box["title"], "rows": verdicts(rows),
                    "evaluation": evaluation, "notes": notes, "adaptation": adapt,
                    "goal": _goal(results_dir, box)})
    return out


def _goal(results_dir, box):
    """The K = 10 trials' fusion goal (:func:`ferl_ctrl.experiments.trial_summary.goal_test`) on
    the held-out set, as the summary holds it; None before a summary carries one."""
    folder = box["trials"].get(10)
    summ = None if folder is None else _load(os.path.join(results_dir, folder, "summary.json"))
    goal = None if summ is None else summ["sets"]["heldout"].get("goal")
    if goal is None:
        return None
    return {"source": folder, "complete": goal["complete"], "margin": goal["margin"],
            "met": goal["met"],
            "comparisons": {k: {"diff": c["median_difference"], "n": c["n"],
                                "p": c["pvalue"], "holm": c["pvalue_holm"]}
                            for k, c in goal["comparisons"].items()}}


_GOAL_NAMES = {"ferl": "FERL", "ferl_validated": "the validated fusion",
               "best_single": "the best single policy", "dr": "DR"}


def _goal_text(goal):
    """The fusion goal's verdict as one paragraph."""
    parts = []
    for key, c in goal["comparisons"].items():
        a, b = key.split("-")
        parts.append(f"{_GOAL_NAMES[a]} minus {_GOAL_NAMES[b]} {100 * c['diff']:+.2f} pp "
                     f"({c['n']} pairs, Holm p = {c['holm']:.3g})")
    met = [_GOAL_NAMES[a] for a, ok in goal["met"].items() if ok]
    missing = [f"{_GOAL_NAMES[a]} against {_GOAL_NAMES[b]}" for a, b in GOAL_FAMILY
               if f"{a}-{b}" not in goal["comparisons"]]
    verdict = (f"met by {' and '.join(met)}" if met else "not met") + \
        (f" (no paired trials yet for {' or '.join(missing)}; an untested comparison "
         f"counts as p = 1)" if missing else "")
    return ("Does fusion pay here?  The criterion (fixed for the hard box before its trials "
            "ran, applied to both boxes): FERL or the "
            f"validated fusion fails at least {100 * goal['margin']:g} pp less than the best "
            f"single policy and than DR, significant after Holm over the four comparisons "
            f"(held-out plants, exact Wilcoxon paired by trial, ``docs/results/"
            f"{goal['source']}``): " + "; ".join(parts) + f".  Goal {verdict}.")


def _k(K):
    """The number of policies of a row key (``"q10"``: ten tabular policies)."""
    return int(str(K).lstrip("q"))


def _validity_plants(results_dir, folder):
    trials_dir = os.path.join(results_dir, folder, "trials")
    if not os.path.isdir(trials_dir):
        return None
    for f in sorted(os.listdir(trials_dir)):
        if f.startswith("c") and f.endswith(".json"):
            rec = _load(os.path.join(trials_dir, f))
            if (rec.get("validity") or {}).get("n_plants"):
                return int(rec["validity"]["n_plants"])
    return None


def _tied(a, b):
    if a["n"] > 1 and b["n"] > 1 and a["low"] is not None and b["low"] is not None:
        return a["low"] <= b["high"] and b["low"] <= a["high"]
    return abs(a["median"] - b["median"]) <= TIE_ONE_TRIAL


def verdicts(rows):
    """Add each row's ``verdict`` by the module's rule (see the module docs).

    Examples
    --------
    >>> r = lambda m, med, lo, hi, steps: {"method": m, "env_steps": steps, "heldout":
    ...     {"median": med, "low": lo, "high": hi, "n": 5}}
    >>> out = verdicts([r("ferl", 0.02, 0.01, 0.03, 400_000), r("dr", 0.25, 0.2, 0.3, 400_000),
    ...                 r("nearest", 0.025, 0.02, 0.04, 400_000),
    ...                 r("oracle", 0.0, 0.0, 0.0, 0)])
    >>> [row["verdict"] for row in out]          # doctest: +NORMALIZE_WHITESPACE
    ['recommended: lowest failure within the intervals, least training',
     'fails 23.0 pp more than the best (held-out medians)',
     'tied with the best (intervals overlap), at 1.0x the training',
     'reference: needs the model and the true parameters']
    """
    learned = [r for r in rows if r["method"] != "oracle" and not r.get("reused")]
    for r in rows:
        if r.get("reused"):
            r["verdict"] = ("not ranked: its held-out set was reused (fresh-plant figure: "
                            "docs/results/validated-fresh)")
    if not learned:
        return rows
    ranked = [r for r in learned if r["heldout"]["n"] > 1] or learned
    best = min(ranked, key=lambda r: r["heldout"]["median"])
    tied = [r for r in learned if _tied(r["heldout"], best["heldout"])]
    cheapest = min(tied, key=lambda r: (np.nan_to_num(_steps(r), nan=np.inf),
                                        r["heldout"]["median"]))
    for r in rows:
        if r.get("reused"):
            continue
        if r["method"] == "oracle":
            r["verdict"] = "reference: needs the model and the true parameters"
        elif r is cheapest:
            one = r["heldout"]["n"] < 2
            r["verdict"] = (
                "recommended: lowest failure within the intervals, least training"
                if len(tied) > 1 and not one else
                "recommended: lowest failure and least training of those within 0.5 pp "
                "(one trial: no interval yet)" if len(tied) > 1 else
                "recommended: lowest failure, no other within 0.5 pp (one trial: no "
                "interval yet)" if one else
                "recommended: lowest failure, no other controller's interval overlaps")
        elif r in tied:
            ratio = _steps(r) / _steps(cheapest) if _steps(cheapest) else np.nan
            why = "intervals overlap" if min(r["heldout"]["n"], best["heldout"]["n"]) > 1 \
                else "within 0.5 pp, one trial: no interval yet"
            r["verdict"] = (f"tied with the best ({why}), at {ratio:.1f}x the "
                            f"training" + (" (and its map's rollouts)"
                                           if r.get("validity_rollout_steps") else ""))
        else:
            gap = 100 * (r["heldout"]["median"] - best["heldout"]["median"])
            r["verdict"] = f"fails {gap:.1f} pp more than the best (held-out medians)"
    return rows


def _steps(r):
    """Training env steps of a row's bank (its validity map's rollouts are not training)."""
    if r.get("env_steps") is None:
        return np.nan
    return r["env_steps"]


def _pct(st):
    if st["n"] > 1 and st.get("low") is not None:
        return f"{100 * st['median']:.2f} [{100 * st['low']:.2f}, {100 * st['high']:.2f}]"
    return f"{100 * st['median']:.2f} (1 trial)"


def _cost(r):
    if r["method"] == "oracle":
        return "none (a model)"
    if r.get("env_steps") is None:
        return "-"
    text = f"{r['env_steps'] / 1000:,.0f} k steps"
    if r.get("wall_time_s"):
        text += f", {r['wall_time_s'] / 60:.0f} min"
    if r.get("validity_rollout_steps"):
        text += f"; map: {r['validity_rollout_steps'] / 1e6:.1f} M greedy rollout steps"
    return text


def rst_table(box):
    """One box's table as reStructuredText (a ``list-table``)."""
    lines = [box["title"], "-" * len(box["title"]), ""]
    if not box["rows"]:
        return "\n".join(lines + ["No training trial is committed yet for this box.", ""])
    ev = box["evaluation"] or {}
    lines += [f"Start hanging, {ev.get('steps', 400) * 0.05:g} s at {ev.get('u_max', 50):g} N m, "
              f"success = within {ev.get('tol', 0.1):g} rad over the final "
              f"{ev.get('hold', 5):g} s; held-out: {ev.get('heldout', 1000)} random plants of "
              f"the box, grid: {ev.get('grid', 40)} x {ev.get('grid', 40)}. Failure in %, "
              f"median over training trials [bootstrap 95 %]; Holm p: FERL (K = 10) against "
              f"the row on the held-out plants (exact Wilcoxon, paired by trial; none with "
              f"one trial).", "",
              ".. list-table::", "   :header-rows: 1", "",
              "   * - controller", "     - K", "     - trials", "     - held-out failure %",
              "     - grid failure %", "     - Holm p vs FERL", "     - training per bank",
              "     - verdict"]
    for r in box["rows"]:
        p = "-" if r.get("holm_p") is None or r["trials"] < 2 else f"{r['holm_p']:.3g}"
        k = "-" if r["method"] in ("dr", "oracle") else str(_k(r["K"]))
        lines += [f"   * - {r['label']}", f"     - {k}", f"     - {r['trials']}",
                  f"     - {_pct(r['heldout'])}", f"     - {_pct(r['grid'])}", f"     - {p}",
                  f"     - {_cost(r)}", f"     - {r['verdict']}"]
    ad = box.get("adaptation")
    if ad:
        r = ad["rates"]

        def rate(k):
            v = r[k]
            return f"{100 * v[0]:.1f} % [{100 * v[1]:.1f}, {100 * v[2]:.1f}]"

        d = ad["paired"].get("ferl+rls - ferl (fixed guess)")
        lines += ["", f"Time-varying parameters: {ad['n']} random step and ramp profiles of "
                  f"l and m inside the box (test profiles, ``docs/results/{ad['source']}``; "
                  f"swing-up success, Wilson 95 %): FERL scheduled on online RLS estimates "
                  f"{rate('ferl+rls')}, held at a fixed guess (the box's centre) "
                  f"{rate('ferl (fixed guess)')}, on the true parameters "
                  f"{rate('ferl (true params)')}"
                  + (f"; RLS minus the fixed guess {100 * d['diff']:+.1f} pp "
                     f"[{100 * d['lo']:+.1f}, {100 * d['hi']:+.1f}] (paired bootstrap; exact "
                     f"McNemar p = {d['p']:.2g})" if d else "")
                  + (f"; the validated fusion on RLS estimates {rate('ferl-validated+rls')}"
                     if "ferl-validated+rls" in r else "")
                  + (f"; DR {rate('dr')}" if "dr" in r else "") + "."]
    if box.get("goal"):
        lines += ["", _goal_text(box["goal"])]
    for note in box.get("notes", []):
        v, f = note["validated"], note["ferl"]
        lines += ["", f"The held-out plants of ``{note['source']}`` were reused for more "
                  f"than 15 configurations before it was measured, so its held-out figure is "
                  f"optimistic.  On {note['n']} fresh plants (``docs/results/{note['fresh']}"
                  f"``) the shipped ``{note['bank']}`` fails {100 * v[0]:.2f} % "
                  f"[{100 * v[1]:.2f}, {100 * v[2]:.2f}] with the validated fusion and "
                  f"{100 * f[0]:.2f} % [{100 * f[1]:.2f}, {100 * f[2]:.2f}] with FERL "
                  f"(Wilson 95 %)."]
    return "\n".join(lines + [""])


_SHORT = (("ferl", 10), ("ferl_validated", 10), ("best_single", 10), ("dr", 10),
          ("oracle", 10))


def short_table(boxes):
    """The one-screen answer: per box the recommended controller, FERL, the validated fusion,
    the best single policy, DR and the oracle (held-out failure, training, verdict)."""
    lines = [".. list-table::", "   :header-rows: 1", "",
             "   * - box", "     - controller", "     - trials",
             "     - held-out failure %", "     - training per bank", "     - verdict"]
    for box in boxes:
        rows = {(r["method"], r["K"]): r for r in box["rows"]}
        pick = [rows[k] for k in _SHORT if k in rows]
        rec = [r for r in box["rows"] if r["verdict"].startswith("recommended")]
        pick = rec + [r for r in pick if r not in rec]
        name = box["title"].split(":")[0]
        if not pick:
            lines += [f"   * - {name}", "     - no trial yet", "     - 0", "     - -",
                      "     - -", "     - -"]
        for i, r in enumerate(pick):
            first = name if i == 0 else "\\ "           # an empty cell
            lines += [f"   * - {first}", f"     - {r['label']}",
                      f"     - {r['trials']}", f"     - {_pct(r['heldout'])}",
                      f"     - {_cost(r)}", f"     - {r['verdict']}"]
    return "\n".join(lines + [""])


def write_answer(results_dir="docs/results", out_dir=None):
    """Write ``which-controller.txt``, ``-short.txt`` and ``.json`` (into ``results_dir``).

    Returns
    -------
    list of dict
        :func:`collect`'s boxes.
    """
    from .. import safeio

    boxes = collect(results_dir)
    out_dir = out_dir or results_dir
    text = "\n".join(rst_table(b) for b in boxes)
    safeio.write_file(os.path.join(out_dir, "which-controller.txt"), text)
    safeio.write_file(os.path.join(out_dir, "which-controller-short.txt"), short_table(boxes))
    safeio.write_json(os.path.join(out_dir, "which-controller.json"), boxes)
    return boxes
