"""Stop and validation-cadence rules of lock-step DDPG, replayed on recorded training runs.

A lock-step agent's training does not depend on when it is evaluated or stopped (the
greedy evaluations use no random numbers and change no weights), so the validation
history a run under today's rule recorded (every episode: env steps, greedy return,
validation success share) tells what any rule that only *stops earlier* or *evaluates
less often* would have kept and spent.  Two steps:

``extract``  the histories of finished checkpoints (``LockstepDDPG`` files under a
             training folder) into one JSON file (committed, so the analysis reruns
             from a clean checkout);
``analyse``  each rule on those histories: env steps spent, evaluations run, and the
             agents whose kept snapshot would have a lower validation share than
             under today's rule.  Snapshots are ranked by (share, return), as
             :func:`ferl_ctrl.rl.ddpg_config.snapshot_score` without its hold key (the
             histories do not record the per-plant offsets).

These are validation plants (each centre's cell plants), never the test sets.

Usage::

    python benchmarks/stop_rules.py extract out/hard-c10/checkpoints \
        docs/results/stop-rules/histories.json
    python benchmarks/stop_rules.py analyse docs/results/stop-rules/histories.json \
        docs/results/stop-rules/rules.json
"""

import argparse
import glob
import json
import os
import sys

SETTLE = (0, 3, 5, 10, 20)
GIVE_UP = (20, 30, 50)


def extract(folder, out):
    from ferl_ctrl.rl import checkpoint

    agents = []
    for path in sorted(glob.glob(os.path.join(folder, "**", "*.ckpt"), recursive=True)):
        _, meta = checkpoint.load(path)
        meta = json.loads(meta) if isinstance(meta, str) else meta
        total = int(meta["config"]["total_steps"])
        if meta["active"] and int(meta["steps"]) + int(meta["steps"]) // max(
                int(meta["episodes"]), 1) <= total:
            print(f"skipped (still training): {path}", file=sys.stderr)
            continue
        for k, hist in enumerate(meta["history"]):
            if hist:
                agents.append({"run": os.path.relpath(path, folder), "agent": k,
                               "seed": int(meta["seeds"][k]),
                               "patience": int(meta["config"]["patience"]),
                               "total_steps": total, "history": hist})
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    with open(out, "w") as f:
        json.dump({"source": folder, "agents": agents}, f, indent=0)
    print(f"{len(agents)} agent histories -> {out}")


def replay(hist, settle=0, give_up=0, cadence="every", patience=10):
    """(kept (share, return), evaluations, env steps) of one agent under a rule.

    ``cadence``: ``"every"`` episode, ``"every2"`` or ``"backoff"`` (after 5
    evaluations without a better snapshot below 100 %, double the gap, up to 8).
    """
    best, since, streak, n_eval, i, gap = None, 0, 0, 0, 0, 1
    while i < len(hist):
        steps, ret, share = hist[i]
        n_eval += 1
        key = (share, ret)
        if best is None or key > best:
            best, since, gap = key, 0, 1
        else:
            since += 1
            if cadence == "backoff" and best[0] < 1.0 and since >= 5:
                gap = min(2 * gap, 8)
        streak = streak + 1 if share == 1.0 else 0
        if (patience and streak >= patience) or \
                (settle and best[0] == 1.0 and since >= settle) or \
                (give_up and best[0] < 1.0 and since >= give_up):
            return best, n_eval, steps
        i += gap if cadence == "backoff" else (2 if cadence == "every2" else 1)
    return best, n_eval, hist[-1][0]


def analyse(histories, out):
    with open(histories) as f:
        agents = json.load(f)["agents"]
    hists = [[tuple(e) for e in a["history"]] for a in agents]
    pats = [a["patience"] for a in agents]
    ref = [replay(h, patience=p) for h, p in zip(hists, pats)]
    base_steps = int(sum(r[2] for r in ref))
    base_evals = int(sum(r[1] for r in ref))

    def score(name, **rule):
        res = [replay(h, patience=p, **rule) for h, p in zip(hists, pats)]
        drops = [{"run": a["run"], "agent": a["agent"], "share": r[0][0], "today": q[0][0]}
                 for a, r, q in zip(agents, res, ref) if r[0][0] < q[0][0]]
        steps = int(sum(r[2] for r in res))
        evals = int(sum(r[1] for r in res))
        return {"rule": name, **rule, "env_steps": steps, "steps_ratio": steps / base_steps,
                "evaluations": evals, "evaluations_ratio": evals / base_evals,
                "agents_with_lower_share": len(drops), "lower": drops}

    rows = [score("today (patience only)")]
    rows += [score(f"settle_after={n}", settle=n) for n in SETTLE if n]
    rows += [score(f"settle_after=10, give up after {g}", settle=10, give_up=g)
             for g in GIVE_UP]
    rows += [score(f"settle_after=10, validation {c}", settle=10, cadence=c)
             for c in ("every2", "backoff")]
    result = {"histories": histories, "agents": len(agents),
              "reached_100": int(sum(max(s for _, _, s in h) == 1.0 for h in hists)),
              "today": {"env_steps": base_steps, "evaluations": base_evals},
              "rules": rows}
    with open(out, "w") as f:
        json.dump(result, f, indent=1)
    for r in rows:
        print(f"{r['rule']:40s} steps {r['steps_ratio']:.2f}  evaluations "
              f"{r['evaluations_ratio']:.2f}  lower share: {r['agents_with_lower_share']}")
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("extract")
    e.add_argument("folder")
    e.add_argument("out")
    a = sub.add_parser("analyse")
    a.add_argument("histories")
    a.add_argument("out")
    args = ap.parse_args(argv)
    if args.cmd == "extract":
        extract(args.folder, args.out)
    else:
        analyse(args.histories, args.out)


if __name__ == "__main__":
    main()
