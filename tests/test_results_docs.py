"""The committed results pages show exactly the numbers of their committed JSON."""

import json
import os

import numpy as np
import pytest

from ferl_ctrl.experiments.trial_summary import markdown

ROOT = os.path.join(os.path.dirname(__file__), "..", "docs", "results")
SETS = [d for d in ("trials-c10", "trials-c10-cell", "trials-c10-retry", "refine-c10",
                    "trials-c10-hold", "trials-c10-v64", "trials-c10-phys", "trials-c10-q",
                    "refine-c10-v64", "refine-c10-check", "trials-c10-m1",
                    "trials-c30", "trials-c30-v64", "trials-c10-val", "trials-c10-q2",
                    "trials-c10-q3", "hard-c10")
        if os.path.isfile(os.path.join(ROOT, d, "summary.json"))]


@pytest.mark.parametrize("name", SETS)
def test_summary_markdown_is_the_json_rendered(name):
    with open(os.path.join(ROOT, name, "summary.json")) as fh:
        summary = json.load(fh)
    with open(os.path.join(ROOT, name, "summary.md")) as fh:
        assert fh.read() == markdown(summary)


@pytest.mark.parametrize("name", SETS)
def test_every_trial_of_the_summary_is_committed(name):
    with open(os.path.join(ROOT, name, "summary.json")) as fh:
        summary = json.load(fh)
    have = sorted(os.listdir(os.path.join(ROOT, name, "trials")))
    seeds = summary["trials"]["ferl"]
    assert len(have) >= len(seeds) > 0


def test_failure_anatomy_counts_the_trials_failures():
    """anatomy.json (another command) finds exactly the held-out FERL failures of each trial."""
    path = os.path.join(ROOT, "trials-c10-retry", "anatomy.json")
    with open(path) as fh:
        anatomy = json.load(fh)
    assert anatomy["plants"] == "heldout" and len(anatomy["banks"]) == 5
    for name, rec in anatomy["banks"].items():
        seed = name.rsplit("-s", 1)[1]
        with open(os.path.join(ROOT, "trials-c10-retry", "trials", f"c10-s{seed}.json")) as fh:
            held = json.load(fh)["sets"]["heldout"]
        s = rec["summary"]
        assert s["n_plants"] == held["n"]
        assert s["n_failures"] == round(held["methods"]["ferl"]["failure"] * held["n"])
        assert s["late"] + s["never_upright"] <= s["n_failures"] == len(rec["failures"])


def test_refinement_table_of_the_experiments_page_is_the_committed_json():
    """Every row of the before/after table equals the two trial sets and the manifests."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        text = fh.read()
    table = text.split("FERL before and after refinement")[1].split(".. literalinclude")[0]
    cells = [c.strip() for c in re.findall(r"^\s+[*-] +- (.*)$|^\s+- (.*)$", table, re.M)
             for c in c if c]
    rows = [cells[i:i + 5] for i in range(5, len(cells), 5)]        # after the header row
    assert len(rows) >= 4

    def ferl(set_name, seed, which):
        with open(os.path.join(ROOT, set_name, "trials", f"c10-s{seed}.json")) as fh:
            return json.load(fh)["sets"][which]["methods"]["ferl"]["failure"] * 100

    for trial, grid, held, _moves, steps in rows:
        for cell, which in ((grid, "grid"), (held, "heldout")):
            before, after = (float(v) for v in cell.split("->"))
            assert before == round(ferl("trials-c10-retry", trial, which), 2), (trial, which)
            assert after == round(ferl("refine-c10", trial, which), 2), (trial, which)
        with open(os.path.join(ROOT, "refine-c10", "manifests",
                               f"pendulum-c10-s{trial}.json")) as fh:
            history = json.load(fh)["refinement"]
        assert int(steps.replace(" ", "")) == history[-1]["env_steps"]


def test_validation_table_of_the_experiments_page_is_the_committed_json():
    """The seed-0 table (16 / 64 validation plants, physics coordinates) equals the trial JSON."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        text = fh.read()
    table = text.split("   * - training of seed 0")[1].split("\n\n")[0]
    rows = re.split(r"^   \* - ", table, flags=re.M)[1:]
    assert len(rows) == 3
    for row in rows:
        cells = [c.strip() for c in re.split(r"^     - ", row, flags=re.M)]
        name = re.search(r"``(trials-c10-[a-z0-9]+)``", cells[0]).group(1)
        with open(os.path.join(ROOT, name, "trials", "c10-s0.json")) as fh:
            trial = json.load(fh)
        ferl = {k: trial["sets"][k]["methods"]["ferl"] for k in ("grid", "heldout")}
        at_01 = [float(v) for v in cells[1].replace("*", "").split("/")]
        at_005 = [float(v) for v in cells[2].replace("*", "").split("/")]
        assert at_01 == [round(100 * ferl[k]["failure"], 2) for k in ("grid", "heldout")]
        assert at_005 == [round(100 * ferl[k]["failure_vs_tol"]["0.05"], 2)
                          for k in ("grid", "heldout")]
        assert float(cells[3].replace("*", "")) == round(
            ferl["heldout"]["median_offset_success"], 3)
        assert int(cells[4].split("(")[0].replace(" ", "")) == trial["cost"]["env_steps"]


def test_slung_trials_page_is_the_committed_json_rendered():
    """docs/results/slung_trials/summary.md is markdown(summary.json), every trial committed."""
    from ferl_ctrl.experiments.slung_trials import markdown as slung_markdown

    folder = os.path.join(ROOT, "slung_trials")
    with open(os.path.join(folder, "summary.json")) as fh:
        summary = json.load(fh)
    with open(os.path.join(folder, "summary.md")) as fh:
        assert fh.read() == slung_markdown(summary)
    flights = sorted(os.listdir(os.path.join(folder, "trials")))
    assert len(flights) == summary["n_trials"] == summary["config"]["n_trials"]
    for j, name in enumerate(sorted(flights, key=lambda n: int(n[1:]))):
        with open(os.path.join(folder, "trials", name, "results.json")) as fh:
            rows = json.load(fh)["rows"]
        assert rows["ensemble"]["3d"][2] == \
            summary["controllers"]["ensemble"]["calm"]["3d"]["values"][j]


def test_head_start_table_of_the_experiments_page_is_the_anatomy_json():
    """Each cell 'x % (y)' equals the selection (x) and held-out (y) anatomy JSON."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        table = fh.read().split("failing a test with a head start")[1].split("The oracle")[0]
    cap = {}
    for plants in ("selection", "heldout"):
        with open(os.path.join(ROOT, "anatomy-c10", plants, "anatomy.json")) as fh:
            rec = json.load(fh)["banks"]["pendulum-c10"]["summary"]["capture"]
        cap[plants] = rec
    rows = re.findall(r"^   \* - (FERL|model-based)[^\n]*\n((?:     - .*\n)+)", table, re.M)
    assert [r[0] for r in rows] == ["FERL", "model-based"]
    for (_who, cells), key in zip(rows, ("ferl", "oracle")):
        values = re.findall(r"- ([0-9.]+) % \(([0-9.]+)\)", cells)
        margins = ["0", "0.5", "1", "2", "3"]
        assert len(values) == len(margins)
        for (sel, held), m in zip(values, margins):
            assert float(sel) == round(100 * cap["selection"][key]["failure_with_margin"][m], 2)
            assert float(held) == round(100 * cap["heldout"][key]["failure_with_margin"][m], 2)



def test_head_start_pairs_of_the_experiments_page_are_the_trial_json():
    """Each 'a → b' cell is the v64 trial (a) and the head-start trial (b) of that seed."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        table = fh.read().split("FERL without → with the 1 s head start")[1].split("\n\n")[1]
    rows = re.findall(r"^   \* - (\d+)\n((?:     - .*\n?)+)", table, re.M)
    assert rows
    for seed, cells in rows:
        cells = re.findall(r"^     - (.*)$", cells, re.M)
        pairs = [re.match(r"([0-9. ]+) → ([0-9. ]+)", c).groups() for c in cells]
        for v, name in enumerate(("trials-c10-v64", "trials-c10-m1")):
            with open(os.path.join(ROOT, name, "trials", f"c10-s{seed}.json")) as fh:
                trial = json.load(fh)
            ferl = {k: trial["sets"][k]["methods"]["ferl"] for k in ("grid", "heldout")}
            got = [float(p[v]) if i < 4 else int(p[v].replace(" ", ""))
                   for i, p in enumerate(pairs)]
            assert got == [round(100 * ferl["grid"]["failure"], 2),
                           round(100 * ferl["heldout"]["failure"], 2),
                           round(100 * ferl["heldout"]["failure_vs_tol"]["0.05"], 2),
                           round(ferl["heldout"]["median_offset_success"], 3),
                           trial["cost"]["env_steps"]], (seed, name)


def test_bfloat16_reliability_table_of_the_training_page_is_the_benchmark_json():
    """Each cell 'n/10, median (max m)' equals the float32 and bfloat16 reliability JSON."""
    import re

    bench = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "results")
    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "training.rst")
    with open(page) as fh:
        table = fh.read().split("float32 (updates_per_step 2) and bfloat16")[1].split("\n\n")[1]
    rows = re.findall(r"^   \* - (nominal|light|heavy) .*\n     - (.*)\n     - (.*)$", table, re.M)
    assert [r[0] for r in rows] == ["nominal", "light", "heavy"]
    for plant, *cells in rows:
        for cell, tag in zip(cells, ("utd2", "bf16")):
            with open(os.path.join(bench, f"reliability_{tag}_{plant}.json")) as fh:
                rec = json.load(fh)
            n, med, top = re.fullmatch(r"(\d+)/10, ([\d ]+) \(max ([\d ]+)\)", cell).groups()
            assert int(n) == rec["successes"] and rec["n"] == 10
            assert int(med.replace(" ", "")) == rec["median_steps"]
            assert int(top.replace(" ", "")) == rec["max_steps"]


def test_fusion_table_and_figures_of_the_experiments_page_are_the_json():
    """The switched-fusion table is fusions.json; the test-set figures are trial seed 4's,
    and the c30 figures fusions-c30.json's."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        text = fh.read().split("Switched fusion: the nearest policy")[1].split(
            "Choosing the bank to ship")[0]
    table = text.split("Fusion rules of the shipped bank on the selection plants")[1]
    table = table.split("\n\n")[1]
    rows = re.findall(r"^   \* - (.+)\n((?:     - .*\n?)+)", table, re.M)
    with open(os.path.join(ROOT, "select-c10", "fusions.json")) as fh:
        rules = json.load(fh)["rules"]
    names = {"FERL": "ferl", "nearest": "nearest", "switched, 0.3 rad": "ferl_switched-0.3",
             "switched, 0.6 rad": "ferl_switched-0.6", "switched, 1 rad": "ferl_switched-1"}
    assert [r[0] for r in rows[1:]] == list(names)
    for label, cells in rows[1:]:
        cells = re.findall(r"^     - (.*)$", cells, re.M)
        rec = rules[names[label]]
        assert cells[0] == f"{100 * rec['failure']:.2f} %"
        assert cells[1] == f"{100 * rec['failure_hold_tol']:.2f} %"
        assert cells[2] == ("-" if label == "FERL" else f"{rec['p_vs_ferl']:.3g}")
    flat = " ".join(text.split())
    folder = os.path.join(ROOT, "trials-c10-v64", "trials")
    switched = []
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name)) as fh:
            if "ferl_switched" in json.load(fh)["sets"]["grid"]["methods"]:
                switched.append(int(name[len("c10-s"):-len(".json")]))
    assert switched[:3] == [4, 5, 6]
    for seed in switched:
        with open(os.path.join(folder, f"c10-s{seed}.json")) as fh:
            sets = json.load(fh)["sets"]
        f = {(m, k): f"{100 * sets[k]['methods'][m]['failure']:.2f} %"
             for m in ("ferl", "ferl_switched", "nearest") for k in ("grid", "heldout")}
        assert (f"FERL fails {f['ferl', 'grid']} of the grid and {f['ferl', 'heldout']} "
                f"held-out, the switched rule {f['ferl_switched', 'grid'][:-2]} % and "
                f"{f['ferl_switched', 'heldout']}") in flat, seed
        if seed in (4, 5):                               # "exactly the nearest policy's"
            assert f["ferl_switched", "grid"] == f["nearest", "grid"]
            assert f["ferl_switched", "heldout"] == f["nearest", "heldout"]
    with open(os.path.join(ROOT, "select-c10", "fusions-c30.json")) as fh:
        c30 = json.load(fh)["rules"]
    assert (f"the nearest policy fails {100 * c30['nearest']['failure']:.2f} % of the "
            f"selection plants, FERL {100 * c30['ferl']['failure']:.2f} % and the switched "
            f"rule {100 * c30['ferl_switched-0.6']['failure']:.2f} %") in flat
    assert f"McNemar p = {c30['ferl_switched-0.6']['p_vs_ferl']:.2g};" in flat
    with open(os.path.join(ROOT, "select-c10", "fusions-c30-v64-s1.json")) as fh:
        new = json.load(fh)["rules"]
    sw, near, ferl = new["ferl_switched-0.6"], new["nearest"], new["ferl"]
    assert (f"FERL fails {100 * ferl['failure']:.2f} %, the switched rule "
            f"{100 * sw['failure']:.2f} % and the nearest policy {100 * near['failure']:.2f} % "
            f"(exact McNemar p = {sw['p_vs_ferl']:.2g} for both") in flat
    assert sw["p_vs_ferl"] == near["p_vs_ferl"] < 0.05
    assert (f"({100 * sw['failure_hold_tol']:.2f} % at 0.05 rad, against "
            f"{100 * ferl['failure_hold_tol']:.2f} %; the nearest policy "
            f"{100 * near['failure_hold_tol']:.2f} %)") in flat
    with open(os.path.join(ROOT, "select-c10", "fusions-c30-v64.json")) as fh:
        now = json.load(fh)["rules"]                     # the seed-2 bank shipped now
    sw, near, ferl = now["ferl_switched-0.6"], now["nearest"], now["ferl"]
    assert (f"FERL fails {100 * ferl['failure']:.2f} %, the switched rule "
            f"{100 * sw['failure']:.2f} % (p = {sw['p_vs_ferl']:.2f}) and the nearest policy "
            f"{100 * near['failure']:.2f} % (p = {near['p_vs_ferl']:.2g};") in flat
    assert (f"at 0.05 rad {100 * ferl['failure_hold_tol']:.2f} %, "
            f"{100 * sw['failure_hold_tol']:.2f} % and {100 * near['failure_hold_tol']:.2f} %"
            in flat)
    assert min(sw["p_vs_ferl"], near["p_vs_ferl"]) >= 0.05


def test_v64_seed_table_and_medians_of_the_experiments_page_are_the_json():
    """Each row of the seed-by-seed table is its trial JSON and bank manifest; the medians
    quoted under the summary are the summary's."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        text = fh.read()
    table = text.split("The v64 trials, seed by seed")[1].split("\n\n")[1]
    rows = re.findall(r"^   \* - (\d+)\n((?:     - .*\n?)+)", table, re.M)
    with open(os.path.join(ROOT, "trials-c10-v64", "summary.json")) as fh:
        summary = json.load(fh)
    assert [int(r[0]) for r in rows] == summary["trials"]["ferl"]
    for seed, cells in rows:
        cells = re.findall(r"^     - (.*)$", cells, re.M)
        with open(os.path.join(ROOT, "trials-c10-v64", "trials", f"c10-s{seed}.json")) as fh:
            trial = json.load(fh)
        with open(os.path.join(ROOT, "trials-c10-v64", "manifests",
                               f"pendulum-c10-s{seed}.json")) as fh:
            manifest = json.load(fh)
        g, h = (trial["sets"][k]["methods"]["ferl"] for k in ("grid", "heldout"))
        retried = [str(i) for i, r in enumerate(manifest["per_center"]) if r.get("retries")]
        assert cells == [f"{100 * g['failure']:.2f} / {100 * h['failure']:.2f}",
                         f"{100 * g['failure_vs_tol']['0.05']:.2f} / "
                         f"{100 * h['failure_vs_tol']['0.05']:.2f}",
                         f"{h['median_offset_success']:.3f}",
                         f"{trial['cost']['env_steps']:,}".replace(",", " "),
                         ", ".join(retried) or "none"], seed
        assert manifest["env_steps_total"] == trial["cost"]["env_steps"]
    flat = " ".join(text.split("The v64 trials, seed by seed")[1].split("On this evidence")[0]
                    .split())
    fm = {k: summary["sets"][k]["methods"]["ferl"] for k in ("grid", "heldout")}
    assert (f"The medians, {100 * fm['grid']['median']:.2f} % of the grid and "
            f"{100 * fm['heldout']['median']:.2f} % held-out [{100 * fm['heldout']['low']:.2f}, "
            f"{100 * fm['heldout']['high']:.2f}]") in flat
    assert (f"At 0.05 rad the medians are {100 * fm['grid']['curve']['0.05']:.2f} % of the grid "
            f"and {100 * fm['heldout']['curve']['0.05']:.2f} % of the held-out plants") in flat
    cost = summary["cost"]["ferl"]["env_steps"]
    assert f"(median {int(cost['median']):,})".replace(",", " ") in flat


def _page_text(page, start, end):
    """The words of docs/guide/<page> between ``start`` and ``end``, on one line."""
    path = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", page)
    with open(path) as fh:
        return " ".join(fh.read().split(start)[1].split(end)[0].split())


def _thousands(n):
    """1291200 -> '1 291 200', as the pages write counts."""
    return f"{n:,}".replace(",", " ")


def _p_range(fa, fb, n=2000):
    """Smallest and largest exact McNemar p of fa against fb failures of n plants, over every
    overlap of the two sets of failing plants."""
    import numpy as np

    from ferl_ctrl.stats import mcnemar_exact

    ps = []
    for overlap in range(min(fa, fb) + 1):
        a, b = np.ones(n, bool), np.ones(n, bool)
        a[:fa] = False
        b[fa - overlap:fa - overlap + fb] = False
        ps.append(mcnemar_exact(a, b)["p"])
    return min(ps), max(ps)


def test_seed_8_is_chosen_over_the_whole_pool_and_shipped():
    """Seed 8 is tied with the pool's best for every overlap and holds best among the tied;
    the shipped manifest records that selection."""
    flat = _page_text("experiments.rst", "The banks of v64 seeds 8 and 9 were scored",
                      "The trials without retraining")
    with open(os.path.join(ROOT, "select-c10", "selection-v64-s8s9.json")) as fh:
        new = json.load(fh)
    pools = [new]
    for name in ("selection.json", "selection-v64-s5s6.json"):
        with open(os.path.join(ROOT, "select-c10", name)) as fh:
            pools.append(json.load(fh))
    c = new["candidates"]
    fails = {k: round(v["failure"] * v["n_plants"]) for k, v in c.items()}
    hold = {k: 100 * v["failure_hold_tol"] for k, v in c.items()}
    assert (f"seed 8 fails {fails['pendulum-c10-s8']} of the 2000 plants "
            f"({hold['pendulum-c10-s8']:.2f} % at 0.05 rad, median offset "
            f"{c['pendulum-c10-s8']['median_offset']:.3f} rad), seed 9 fails "
            f"{fails['pendulum-c10-s9']} ({hold['pendulum-c10-s9']:.2f} % at 0.05 rad) and "
            f"seed 4 {fails['pendulum-c10']} ({hold['pendulum-c10']:.2f} %)") in flat
    every = [v for pool in pools for v in pool["candidates"].values() if v["eligible"]]
    best = min(round(v["failure"] * v["n_plants"]) for v in every)
    assert f"seed 2 with {best} failures" in flat
    lo8, _ = _p_range(best, fails["pendulum-c10-s8"])
    _, hi9 = _p_range(best, fails["pendulum-c10-s9"])
    assert lo8 >= 0.05 and f"is at least {lo8:.3g} whatever" in flat
    assert hi9 < 0.05 and f"p is at most {hi9:.2g}," in flat
    # seed 8 holds best of every candidate tied with the best (eligible, p >= 0.05 always)
    tied = [v for v in every
            if _p_range(best, round(v["failure"] * v["n_plants"]))[0] >= 0.05]
    assert min(100 * v["failure_hold_tol"] for v in tied) == hold["pendulum-c10-s8"]
    assert new["chosen"] == "pendulum-c10-s8"
    with open(os.path.join(ROOT, "..", "..", "models", "pretrained", "pendulum-c10",
                           "manifest.json")) as fh:
        shipped = json.load(fh)
    assert shipped["selection"]["source"] == "pendulum-c10-s8"
    assert shipped["pretrain"]["agent"]["seed"] == 8
    with open(os.path.join(ROOT, "trials-c10-v64", "manifests", "pendulum-c10-s8.json")) as fh:
        trial = json.load(fh)
    assert shipped["env_steps_total"] == trial["env_steps_total"]


def test_late_candidates_of_the_experiments_page_are_the_selection_json():
    """Seeds 5 and 6 against the shipped bank; the McNemar bounds hold for every overlap."""
    flat = _page_text("experiments.rst", "The banks of v64 seeds 5 and 6 came later",
                      "The banks of v64 seeds 8 and 9 were scored")
    with open(os.path.join(ROOT, "select-c10", "selection-v64-s5s6.json")) as fh:
        new = json.load(fh)
    with open(os.path.join(ROOT, "select-c10", "selection.json")) as fh:
        old = json.load(fh)
    c = new["candidates"]
    fails = {k: round(v["failure"] * v["n_plants"]) for k, v in c.items()}
    hold = {k: f"{100 * v['failure_hold_tol']:.2f} %" for k, v in c.items()}
    assert (f"seed 5 fails {fails['pendulum-c10-s5']} of the 2000 plants "
            f"({hold['pendulum-c10-s5']} at 0.05 rad) and seed 6 {fails['pendulum-c10-s6']} "
            f"({hold['pendulum-c10-s6']} at 0.05 rad), against {fails['pendulum-c10']} "
            f"({hold['pendulum-c10'][:-2]} %)") in flat
    assert new["chosen"] == "pendulum-c10-s6"
    best = min(old["candidates"].values(), key=lambda v: v["failure"])
    n_best = round(best["failure"] * best["n_plants"])
    assert f"seed 2, failed {n_best}:" in flat
    assert old["candidates"]["trials-c10-v64/banks/pendulum-c10-s2"] is best

    lo6, hi6 = _p_range(n_best, fails["pendulum-c10-s6"])
    assert hi6 < 0.05 and f"is at most {hi6:.2g}," in flat
    lo5, hi5 = _p_range(n_best, fails["pendulum-c10-s5"])
    assert lo5 < 0.05 <= hi5 and f"between {lo5:.2g} and {hi5:.2g}" in flat
    assert c["pendulum-c10-s5"]["failure_hold_tol"] > c["pendulum-c10"]["failure_hold_tol"]


def test_ferl_train_timing_of_the_training_page_is_the_manifest():
    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "training.rst")
    with open(page) as fh:
        flat = " ".join(fh.read().split("How long ``ferl train`` takes")[1]
                        .split("Interoperability")[0].split())
    folder = os.path.join(ROOT, "train-c10-timing")
    with open(os.path.join(folder, "manifest.json")) as fh:
        m = json.load(fh)
    with open(os.path.join(folder, "log.txt")) as fh:
        log = fh.read()
    retried = [i for i, r in enumerate(m["per_center"]) if r.get("retries")]
    steps = f"{m['env_steps_total']:,}".replace(",", " ")
    assert (f"took {m['wall_time_s']:.0f} s ({m['wall_time_s'] / 60:.1f} min) and {steps} "
            f"environment steps; centre {retried[0]} was retried") in flat and len(retried) == 1
    share = float(log.split(f"retraining centres [{retried[0]}] (evaluation success [")[1]
                  .split("]")[0])
    assert f"swung up {100 * share:.1f} % of its evaluation plants" in flat
    assert m["pretrain"]["agent"]["seed"] == 4 and m["pretrain"]["n_clusters"] == 10
    with open(os.path.join(ROOT, "trials-c10-v64", "manifests", "pendulum-c10-s4.json")) as fh:
        trial = json.load(fh)
    assert f"{trial['env_steps_total']:,}".replace(",", " ") + " steps" in flat
    assert not any(r.get("retries") for r in trial["per_center"])


def test_training_page_describes_the_shipped_bank_manifest():
    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "training.rst")
    with open(page) as fh:
        flat = " ".join(fh.read().split())
    with open(os.path.join(ROOT, "..", "..", "models", "pretrained", "pendulum-c10",
                           "manifest.json")) as fh:
        m = json.load(fh)
    per = m["per_center"]
    retried = [str(i) for i, r in enumerate(per) if r.get("retries")]
    short = [(i, round(64 * r["cell_success"])) for i, r in enumerate(per)
             if r["cell_success"] < 1]
    assert all(r["center_success"] for r in per)
    text = (f"v64 seed {m['pretrain']['agent']['seed']}: every centre swung up, centres "
            f"{' and '.join(retried)} retried, every cell 64/64 but "
            + ", ".join(f"centre {i}'s {n}/64" for i, n in short) + ")")
    assert text in flat


def test_c30_selection_paragraph_is_the_selection_json():
    flat = _page_text("experiments.rst", "For K = 30 the same rule chose",
                      "were regenerated with it.")
    with open(os.path.join(ROOT, "select-c10", "selection-c30-s0s1.json")) as fh:
        first = json.load(fh)
    c = first["candidates"]
    old, s0, s1 = c["pendulum-c30"], c["pendulum-c30-s0"], c["pendulum-c30-s1"]
    assert first["chosen"] == "pendulum-c30-s1" and first["ranking"][0] == "pendulum-c30-s1"
    assert (f"the old bank fails {100 * old['failure']:.2f} % of the selection plants "
            f"({100 * old['failure_hold_tol']:.2f} % at 0.05 rad)") in flat
    assert not old["tied_with_best"] and old["p_vs_best"] < 1e-16
    assert (f"Seed 0 fails {100 * s0['failure']:.2f} % ({100 * s0['failure_hold_tol']:.2f} % "
            f"at 0.05 rad) but is not eligible") in flat
    assert s0["centers_failed"] == [14] and not s0["eligible"] and "centre 14" in flat
    assert (f"Seed 1 fails {100 * s1['failure']:.2f} % ({100 * s1['failure_hold_tol']:.2f} % "
            f"at 0.05 rad, median offset {s1['median_offset']:.3f} rad) and was shipped") in flat
    with open(os.path.join(ROOT, "select-c10", "selection-c30.json")) as fh:
        sel = json.load(fh)
    c = sel["candidates"]
    assert sorted(c) == ["pendulum-c30", "pendulum-c30-s1", "pendulum-c30-s2"]
    for name in ("pendulum-c30", "pendulum-c30-s1"):        # the same plants, the same scores
        assert {k: c[name][k] for k in ("failure", "failure_hold_tol", "median_offset")} == \
            {k: first["candidates"][name][k] for k in ("failure", "failure_hold_tol",
                                                       "median_offset")}
    s2 = c["pendulum-c30-s2"]
    assert sel["chosen"] == "pendulum-c30-s2" and s2["tied_with_best"]
    assert c["pendulum-c30-s1"]["tied_with_best"]
    p = min(c["pendulum-c30-s1"]["p_vs_best"], s2["p_vs_best"])
    assert (f"seed 2 fails {100 * s2['failure']:.2f} % ({100 * s2['failure_hold_tol']:.2f} % "
            f"at 0.05 rad, median offset {s2['median_offset']:.3f} rad), tied with seed 1 "
            f"(McNemar p = {p:.2f})") in flat
    assert s2["failure_hold_tol"] < c["pendulum-c30-s1"]["failure_hold_tol"]
    with open(os.path.join(ROOT, "..", "..", "models", "pretrained", "pendulum-c30",
                           "manifest.json")) as fh:
        assert json.load(fh)["selection"]["score"] == s2


def test_shipped_c30_row_of_the_experiments_page_is_its_manifest():
    flat = _page_text("experiments.rst", "   * - ``pendulum-c30``", "   * - ``pendulum-dr``")
    with open(os.path.join(ROOT, "..", "..", "models", "pretrained", "pendulum-c30",
                           "manifest.json")) as fh:
        m = json.load(fh)
    per = m["per_center"]
    assert m["selection"]["source"] == f"pendulum-c30-s{m['pretrain']['agent']['seed']}"
    assert f"trial seed {m['pretrain']['agent']['seed']} of the K = 30 trials" in flat
    retried = [str(i) for i, r in enumerate(per) if r.get("retries")]
    assert f"centres {', '.join(retried[:-1])} and {retried[-1]} were retried" in flat
    full = sum(r["cell_success"] == 1 for r in per)
    short = [(str(i), str(round(64 * r["cell_success"]))) for i, r in enumerate(per)
             if r["cell_success"] < 1]
    assert f"{full} policies swing up all 64" in flat

    def listed(items):
        return ", ".join(items[:-1]) + " and " + items[-1]
    assert (f"centres {listed([i for i, _ in short])} swing up "
            f"{listed([n for _, n in short])} of 64") in flat
    assert all(r["center_success"] for r in per)
    steps = [r["env_steps"] for r in per]
    assert f"{_thousands(m['env_steps_total'])} environment steps in all " \
        f"({_thousands(min(steps))} - {_thousands(max(steps))} per agent), " \
        f"{_thousands(round(m['wall_time_s']))} s" in flat


def test_k30_paragraph_of_the_experiments_page_is_the_json():
    if not os.path.isdir(os.path.join(ROOT, "trials-c30-v64")):
        pytest.skip("no K = 30 trial committed")
    flat = _page_text("experiments.rst", "K = 30 with the current training has",
                      "The fair DR's row")
    with open(os.path.join(ROOT, "trials-c30-v64", "summary.json")) as fh:
        s30 = json.load(fh)
    with open(os.path.join(ROOT, "trials-c10-v64", "summary.json")) as fh:
        v = json.load(fh)
    seeds = s30["seeds"]
    words = {2: "two", 3: "three", 4: "four", 5: "five"}
    assert flat.startswith(f"{words[len(seeds)]} trials"), flat[:40]
    diffs = []                             # FERL minus nearest / switched, both sets
    for seed in seeds:
        with open(os.path.join(ROOT, "trials-c30-v64", "trials", f"c30-s{seed}.json")) as fh:
            t = json.load(fh)
        g, h = (t["sets"][k]["methods"] for k in ("grid", "heldout"))
        diffs += [100 * (m["ferl"]["failure"] - m[n]["failure"])
                  for m in (g, h) for n in ("nearest", "ferl_switched")]
        part = flat.split(f"Seed {seed}: ")[1]
        assert part.startswith(f"FERL-30 fails {100 * g['ferl']['failure']:.2f} % of the grid "
                               f"and {100 * h['ferl']['failure']:.2f} % of the held-out")
        for name in ("nearest", "ferl_switched"):
            assert (f"{100 * g[name]['failure']:.2f} % and {100 * h[name]['failure']:.2f} %"
                    in part.split("environment steps")[0])
        assert f"after {_thousands(t['cost']['env_steps'])} environment steps" in part
        with open(os.path.join(ROOT, "trials-c30-v64", "manifests",
                               f"pendulum-c30-s{seed}.json")) as fh:
            retried = [k for k, r in enumerate(json.load(fh)["per_center"]) if r["retries"]]
        assert f"(retried centres: {', '.join(map(str, retried))})" in part
    held = s30["sets"]["heldout"]["methods"]
    med30, med = held["ferl"]["median"], v["sets"]["heldout"]["methods"]["ferl"]["median"]
    assert f"FERL-30's held-out median, {100 * med30:.2f} %, is above FERL-10's" in flat
    assert med30 > med and f"FERL-10's ({100 * med:.2f} %" in flat
    assert min(diffs) > 0 and f"by {min(diffs):.2f}-{max(diffs):.2f} points" in flat
    assert (f"K = 30 ({100 * held['nearest']['median']:.2f} % and "
            f"{100 * held['ferl_switched']['median']:.2f} %)") in flat
    pvalues = set()
    for name in ("nearest", "ferl_switched"):
        for which in ("grid", "heldout"):
            c = s30["sets"][which]["comparisons"][name]
            assert c["median_difference"] > 0
            pvalues.add(c["pvalue"])
    assert len(pvalues) == 1, pvalues
    assert f"Wilcoxon p = {pvalues.pop():g}" in flat


def test_check_plant_refinement_paragraph_is_the_json():
    """The seed-9 refinement paragraph quotes its manifest's history and both trials' JSON."""
    if not os.path.isdir(os.path.join(ROOT, "refine-c10-check")):
        pytest.skip("no check-plant refinement committed")
    flat = _page_text("experiments.rst", "It now stops on *check* plants",
                      "refine-c10-check/summary.md")
    with open(os.path.join(ROOT, "refine-c10-check", "manifests",
                           "pendulum-c10-s9.json")) as fh:
        man = json.load(fh)
    hist = man["refinement"]
    first = hist[0]
    assert (first["action"], first["cell"], first["kept"]) == ("focus", 7, "new")
    assert (f"from {100 * first['failure']:.2f} % to {100 * hist[1]['failure']:.2f} %"
            in flat)
    assert (f"check plants from {100 * first['check_failure']:.2f} % to "
            f"{100 * hist[1]['check_failure']:.2f} %") in flat
    kept_back = [(h["action"], h["candidate_failure"]) for h in hist[1:-1]]
    assert [a for a, _ in kept_back] == ["focus", "retrain", "add"]
    assert all(h["kept"] == "old" for h in hist[1:-1])
    for _, cand in kept_back:
        assert f"{100 * cand:.2f} %" in flat
    assert hist[-1]["action"] == "budget spent"
    assert f"at {100 * hist[-1]['check_failure']:.2f} % on the check plants" in flat
    assert f"after {_thousands(hist[-1]['env_steps'])} more" in flat
    assert f"({_thousands(man['env_steps_total'])} in all" in flat
    assert f"{round(man['refine_wall_time_s'] / 60)} min of refinement" in flat
    for which, label in (("grid", "of the grid"), ("heldout", "held-out")):
        before, after = (
            json.load(open(os.path.join(ROOT, folder, "trials", "c10-s9.json")))
            ["sets"][which]["methods"]["ferl"]["failure"]
            for folder in ("trials-c10-v64", "refine-c10-check"))
        assert f"from {100 * before:.2f} % to {100 * after:.2f} % {label}" in flat


def test_validated_fusion_table_and_paragraph_are_the_json():
    """The validated-fusion table and prose of the experiments page equal validated-c*.json."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        text = fh.read()
    sec = text.split("Validated fusion: each plant gets")[1].split("Choosing the bank to ship")[0]
    data = {}
    for b in ("c10", "c30"):
        with open(os.path.join(ROOT, f"validated-{b}", "validated.json")) as fh:
            data[b] = json.load(fh)

    def cell(r):
        return f"{100 * r['failure']:.2f} [{100 * r['lo']:.2f}, {100 * r['hi']:.2f}]"

    with open(os.path.join(ROOT, "validated-fresh", "validated-fresh.json")) as fh:
        fresh = json.load(fh)
    for b, d in data.items():
        for st, label in (("heldout", "held-out (1000, reused)"), ("grid", "grid (1600)"),
                          ("fresh", f"fresh ({fresh['plants']['n']})")):
            m = (fresh["banks"][f"pendulum-{b}"] if st == "fresh" else d["sets"][st])["methods"]
            row = sec.split(f"* - pendulum-{b}, {label}")[1].split("* -")[0]
            cells = re.findall(r"^\s+- (.*)$", row, re.M)
            want = [cell(m[k]) for k in ("ferl", "nearest", "best_single", "validated")]
            want.append(f"{100 * m['validated']['failure_vs_tol']['0.05']:.2f}")
            assert cells == want, (b, st)
    prose = " ".join(sec.split())
    c10, c30 = data["c10"], data["c30"]
    assert f":math:`k` = {c10['map']['k']} for the K = 10 bank" in prose
    assert f":math:`k` = {c30['map']['k']} for the K = 30 bank" in prose

    def p(d, st, m):
        return d["paired"][st][f"validated vs {m}"]["p_holm"]

    assert f"p = {p(c10, 'heldout', 'ferl'):.3f} at K = 10" in prose
    assert f"p = {p(c30, 'heldout', 'ferl'):.4f} at K = 30" in prose
    assert f"K = 30 grid (p = {p(c30, 'grid', 'ferl'):.4f})" in prose
    assert f"K = 10 grid (p = {p(c10, 'grid', 'ferl'):.2f})" in prose
    assert f"K = 30 grid (p = {p(c30, 'grid', 'nearest'):.3f})" in prose
    for d in (c10, c30):                      # what the prose calls not significant is not
        assert p(d, "heldout", "nearest") > 0.05
    # the fresh plants: which plants, the command, and the paired tests quoted
    from ferl_ctrl.experiments.failures import HELDOUT_SEED
    from ferl_ctrl.experiments.validated import FRESH_COMMAND, FRESH_SEED

    plants = fresh["plants"]
    assert plants["seed"] == FRESH_SEED != HELDOUT_SEED and plants["n"] >= 2000
    assert fresh["command"] == FRESH_COMMAND and f"``{FRESH_COMMAND}``" in prose
    assert (f"{plants['n']} new random plants of the box, drawn with a seed no earlier "
            f"experiment used ({plants['seed']})") in prose
    assert f"held-out plants (1000, seed {HELDOUT_SEED})" in prose
    fb = {b: fresh["banks"][f"pendulum-{b}"] for b in ("c10", "c30")}

    def fp(b, m):
        return fb[b]["paired"][f"validated vs {m}"]["p_holm"]

    def pct(b, m):
        return f"{100 * fb[b]['methods'][m]['failure']:.2f} %"

    assert (f"at K = 30 the validated fusion fails {pct('c30', 'validated')} against FERL's "
            f"{pct('c30', 'ferl')} (Holm p = {fp('c30', 'ferl'):.1e}; against the nearest "
            f"policy p = {fp('c30', 'nearest'):.2g}, against the best single policy p = "
            f"{fp('c30', 'best_single'):.2g})") in prose
    assert fp("c30", "ferl") < 0.05 and fp("c30", "nearest") < 0.05
    assert fp("c30", "best_single") < 0.05
    assert (f"at K = 10 it fails {pct('c10', 'validated')} against FERL's {pct('c10', 'ferl')}, "
            f"not significantly (Holm p = {fp('c10', 'ferl'):.2f}; against the best single "
            f"policy p = {fp('c10', 'best_single'):.2f})") in prose
    assert fp("c10", "ferl") > 0.05 and fp("c10", "best_single") > 0.05
    v = fb["c10"]["methods"]["validated"]
    assert (f"there it fails {100 * v['failure']:.2f} % [{100 * v['lo']:.2f}, "
            f"{100 * v['hi']:.2f}]") in prose
    for b in fb:                              # "fails less often than FERL on every set"
        assert fb[b]["methods"]["validated"]["failure"] < fb[b]["methods"]["ferl"]["failure"]
    assert p(c10, "grid", "nearest") > 0.05 and p(c10, "grid", "ferl") > 0.05
    held = c10["sets"]["heldout"]["methods"]
    assert f"{held['validated']['median_offset_success']:.1e} rad at K = 10" in prose
    assert f"against {held['ferl']['median_offset_success']:.4f} rad for FERL" in prose
    for d in (c10, c30):
        c = d["cost"]
        assert f"{c['map_env_steps']:,}".replace(",", " ") in prose
        assert f"{c['bank_training']['env_steps']:,}".replace(",", " ") in prose
        assert f"{c['map_wall_time_s']:.0f} s" in prose
        assert f"{c['bank_training']['wall_time_s'] / 60:.0f}" in prose
    dev = os.path.join(os.path.dirname(__file__), "..", "docs", "deviations.rst")
    with open(dev) as fh:
        dtext = " ".join(fh.read().split())
    f = {b: 100 * d["sets"]["heldout"]["methods"]["validated"]["failure"]
         for b, d in data.items()}
    assert f"fails on {f['c10']:.2f} % (K = 10) and {f['c30']:.2f} % (K = 30)" in dtext
    ff = {b: fb[b]["methods"] for b in fb}
    assert (f"on {plants['n']} fresh plants {100 * ff['c10']['validated']['failure']:.2f} % and "
            f"{100 * ff['c30']['validated']['failure']:.2f} %, against FERL's "
            f"{100 * ff['c10']['ferl']['failure']:.2f} and "
            f"{100 * ff['c30']['ferl']['failure']:.2f} %: significant at K = 30 only") in dtext


def test_shipped_banks_carry_the_validity_map_of_their_results():
    import ferl_ctrl as fc

    for b in ("c10", "c30"):
        pre = fc.pretrained.load(f"pendulum-{b}")
        with open(os.path.join(ROOT, f"validated-{b}", "validated.json")) as fh:
            rec = json.load(fh)
        assert pre.validity is not None and pre.validity.n_policies == len(pre.bank)
        assert pre.validity.k == rec["map"]["k"]
        assert pre.validity.n_plants == rec["map"]["n_validation"]
        assert {str(k): v for k, v in pre.validity.loo.items()} == rec["map"]["loo"]


def test_adaptation_table_and_paragraphs_of_the_estimation_page_are_the_json():
    """Every row of the random-profile table and the paired figures equal adaptation.json."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "estimation.rst")
    with open(page) as fh:
        text = fh.read()
    with open(os.path.join(ROOT, "time-varying", "adaptation.json")) as fh:
        d = json.load(fh)
    rates, paired = d["test"]["rates"], d["test"]["paired"]
    labels = {"FERL + RLS": "ferl+rls", "FERL at the fixed guess": "ferl (fixed guess)",
              "FERL on the true params": "ferl (true params)",
              "FERL validated + RLS": "ferl-validated+rls",
              "FERL validated at the fixed guess": "ferl-validated (fixed guess)",
              "FERL validated on the true params": "ferl-validated (true params)",
              "DR": "dr", "oracle + RLS": "oracle+rls",
              "oracle on the true params": "oracle (true params)"}
    table = text.split("controller                          success on 500 profiles")[1]
    table = table.split("\n\n")[0]
    rows = dict(re.findall(r"^(\S.*?)\s{2,}(\d.*)$", table, re.M))
    assert set(rows) == set(labels)
    for label, key in labels.items():
        r = rates[key]
        assert rows[label] == (f"{100 * r['rate']:.1f} % [{100 * r['lo']:.1f}, "
                               f"{100 * r['hi']:.1f}]"), label
    prose = " ".join(text.split())

    def pp(v):
        return f"{100 * v:+.1f}"

    v = paired["ferl-validated+rls - ferl-validated (true params)"]
    assert (f"{pp(v['diff'])} pp [{pp(v['lo'])}, {pp(v['hi'])}] against the validated ensemble "
            f"on the true parameters ({v['mcnemar']['a_only']} vs {v['mcnemar']['b_only']} "
            f"discordant, p = {v['mcnemar']['p']:.1f}") in prose
    v = paired["ferl-validated+rls - ferl+rls"]
    assert (f"{pp(v['diff'])} pp [{pp(v['lo'])}, {pp(v['hi'])}] against FERL + RLS "
            f"({v['mcnemar']['a_only']} vs {v['mcnemar']['b_only']}, "
            f"p = {v['mcnemar']['p']:.3f}") in prose
    assert f"succeeds on {100 * rates['ferl-validated+rls']['rate']:.1f} % (goal ≥ 99 %: **met**)" \
        in prose and d["goals"]["ferl-validated+rls >= 99 %"]
    assert d["goals"]["ferl-validated+rls within 0.5 pp of true params"]
    assert not d["goals"]["ferl-validated+rls >= 20 pp above fixed guess"]
    same = rates["ferl-validated (fixed guess)"]["successes"]
    assert rates["ferl-validated+rls"]["successes"] == same
    assert f"(the same {same} profiles)" in prose
    assert f"FERL + RLS succeeds on {100 * rates['ferl+rls']['rate']:.1f} % (goal ≥ 99 %: " \
           f"**missed**" in prose and not d["goals"]["ferl+rls >= 99 %"]
    dr = rates["dr"]["rate"]
    assert f"needs no estimate and succeeds on {100 * dr:.1f} % of the profiles" in prose
    assert dr == rates["ferl-validated+rls"]["rate"] > rates["ferl+rls"]["rate"]


def test_validated_fusion_on_earlier_banks_is_the_json():
    """The table over every bank shipped so far, and the claims made of it, equal the JSON."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        text = fh.read()
    sec = text.split("FERL and the validated fusion on every bank shipped so far")[1]
    sec = sec.split("The rule is not the default")[0]
    rows = re.findall(r"\* - K = (\d+), .*? \(``(\w+)``\)\n((?:\s+- .*\n){5})", sec)
    assert len(rows) == 9
    files = {("10", "c9572a5"): "earlier/first-success", ("10", "ab4cb47"): "earlier/v16-s0",
             ("10", "0095cb2"): "earlier/v64-s1", ("10", "1bea4dd"): "earlier/v64-s1-refined",
             ("10", "8f34857"): "earlier/v64-s4", ("10", "shipped"): "validated",
             ("30", "bfd41d2"): "earlier/first-success", ("30", "07f13cc"): "earlier/s1",
             ("30", "shipped"): "validated"}
    recs = {}
    for K, sha, cells in rows:
        with open(os.path.join(ROOT, f"validated-c{K}", files[(K, sha)] + ".json")) as fh:
            d = recs[(K, sha)] = json.load(fh)
        h, g = d["sets"]["heldout"]["methods"], d["sets"]["grid"]["methods"]
        p = d["paired"]["heldout"]["validated vs ferl"]["p_holm"]
        want = [f"{100 * h['ferl']['failure']:.2f}", f"{100 * h['validated']['failure']:.2f}",
                f"{100 * g['ferl']['failure']:.2f}", f"{100 * g['validated']['failure']:.2f}",
                f"{p:.2g}"]
        assert re.findall(r"- (.*)", cells) == want, (K, sha)
        assert d["trained"]["n_clusters"] == int(K)
        for st in ("heldout", "grid"):       # "fails less often than FERL on both test sets"
            m = d["sets"][st]["methods"]
            assert m["validated"]["failure"] < m["ferl"]["failure"]
    prose = " ".join(sec.split())
    worst = max(d["paired"]["heldout"]["validated vs ferl"]["p_holm"] for d in recs.values())
    assert f"p ≤ {worst:.3f}" in prose
    trio = [recs[("10", s)] for s in ("0095cb2", "8f34857", "shipped")]
    assert [d["trained"]["seed"] for d in trio] == [1, 4, 8]

    def fmt(vals):
        return f"{vals[0]}, {vals[1]} and {vals[2]}"

    for st, label in (("heldout", "held-out plants"), ("grid", "grid")):
        v = [f"{100 * d['sets'][st]['methods']['validated']['failure']:.2f}" for d in trio]
        assert f"{fmt(v)} % of the {label}" in prose
    f = [f"{100 * d['sets']['heldout']['methods']['ferl']['failure']:.2f}" for d in trio]
    assert f"(FERL {fmt(f)} %)" in prose
    first = [recs[(K, s)]["sets"]["heldout"]["methods"]["validated"]["failure"]
             for K, s in (("10", "c9572a5"), ("30", "bfd41d2"))]
    assert f"{100 * first[0]:.2f} % (K = 10) and {100 * first[1]:.2f} % (K = 30)" in prose


def test_trials_that_evaluate_the_validated_fusion_are_the_json():
    """The paragraph on the trials of trials-c10-val quotes their trial JSON."""
    import re

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        prose = " ".join(fh.read().split())
    folder = os.path.join(ROOT, "trials-c10-val", "trials")
    seeds = sorted(int(re.fullmatch(r"c10-s(\d+)\.json", f).group(1))
                   for f in os.listdir(folder) if f.startswith("c10-s"))
    assert seeds and min(seeds) >= 10                     # new seeds, no bank selected
    for seed in seeds:
        with open(os.path.join(folder, f"c10-s{seed}.json")) as fh:
            rec = json.load(fh)
        h, g = rec["sets"]["heldout"]["methods"], rec["sets"]["grid"]["methods"]
        text = (f"seed {seed}: FERL {100 * h['ferl']['failure']:.2f} % of the held-out plants "
                f"and {100 * g['ferl']['failure']:.2f} % of the grid, the validated fusion "
                f"{100 * h['ferl_validated']['failure']:.2f} % and "
                f"{100 * g['ferl_validated']['failure']:.2f} %")
        assert text in prose, text
    five = []                       # "over the five K = 10 trials ... measured so far"
    for f in ("earlier/v64-s1.json", "earlier/v64-s4.json", "validated.json"):
        with open(os.path.join(ROOT, "validated-c10", f)) as fh:
            h = json.load(fh)["sets"]["heldout"]["methods"]
        five.append((h["validated"]["failure"], h["ferl"]["failure"]))
    for seed in seeds:
        with open(os.path.join(folder, f"c10-s{seed}.json")) as fh:
            h = json.load(fh)["sets"]["heldout"]["methods"]
        five.append((h["ferl_validated"]["failure"], h["ferl"]["failure"]))
    assert len(five) == 5
    val, ferl = np.array(five).T
    assert f"at most {100 * val.max():.2f} % of the held-out plants" in prose
    assert f"(median {100 * np.median(val):.2f} %)" in prose
    assert f"FERL fails on {100 * ferl.min():.2f}-{100 * ferl.max():.2f} %" in prose
    assert val.max() <= 0.01 and np.median(val) <= 0.005       # "hold for the validated"
    assert ferl.max() > 0.01 or np.median(ferl) > 0.005          # "... and not for FERL"


def test_fair_dr_table_and_paragraphs_of_the_experiments_page_are_the_json():
    """Every row of the seed-by-seed DR table is its trial JSON, manifest and training curve;
    the medians, paired tests and curve figures quoted under it are the summary's."""
    import re

    import numpy as np

    page = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "experiments.rst")
    with open(page) as fh:
        text = fh.read()
    part = text.split("The fair DR against the ensembles\n")[1].split("What the last failures")[0]
    table = part.split(".. list-table:: The fair DR, seed by seed")[1].split("\n\n")[1]
    rows = re.findall(r"^   \* - (\d+)\n((?:     - .*\n?)+)", table, re.M)
    d = os.path.join(ROOT, "trials-c10-v64")
    with open(os.path.join(d, "summary.json")) as fh:
        summary = json.load(fh)
    with open(os.path.join(d, "dr-training-status.json")) as fh:
        status = json.load(fh)
    curves = [c for ck in status["checkpoints"] for c in ck["curve"]]
    assert [int(r[0]) for r in rows] == summary["trials"]["dr"] == list(range(len(curves)))
    pct = []
    for seed, cells in rows:
        cells = re.findall(r"^     - (.*)$", cells, re.M)
        with open(os.path.join(d, "trials", f"c10-s{seed}.json")) as fh:
            f = json.load(fh)
        with open(os.path.join(d, "trials", f"dr-s{seed}.json")) as fh:
            r = json.load(fh)
        with open(os.path.join(d, "manifests", f"pendulum-dr-s{seed}.json")) as fh:
            m = json.load(fh)
        fg, fh_ = (f["sets"][k]["methods"]["ferl"]["failure"] for k in ("grid", "heldout"))
        dg, dh = (r["sets"][k]["methods"]["dr"] for k in ("grid", "heldout"))
        assert m["env_steps_total"] == r["cost"]["env_steps"] == 600000
        assert cells == [f"{100 * fg:.2f} / {100 * fh_:.2f}",
                         f"{100 * dg['failure']:.2f} / {100 * dh['failure']:.2f}",
                         f"{100 * dg['failure_vs_tol']['0.05']:.2f} / "
                         f"{100 * dh['failure_vs_tol']['0.05']:.2f}",
                         f"{dh['median_offset_success']:.3f}",
                         str(round(640 * m["per_center"][0]["cell_success"])),
                         _thousands(curves[int(seed)]["best_first_steps"])], seed
        pct.append(100 * dh["failure"])
    flat = " ".join(part.split())
    g, h = (summary["sets"][k]["methods"] for k in ("grid", "heldout"))
    assert (f"DR fails a median {100 * g['dr']['median']:.2f} % of the grid "
            f"[{100 * g['dr']['low']:.2f}, {100 * g['dr']['high']:.2f}] and "
            f"{100 * h['dr']['median']:.2f} % of the held-out plants "
            f"[{100 * h['dr']['low']:.2f}, {100 * h['dr']['high']:.2f}], against FERL's "
            f"{100 * g['ferl']['median']:.2f} % [{100 * g['ferl']['low']:.2f}, "
            f"{100 * g['ferl']['high']:.2f}] and {100 * h['ferl']['median']:.2f} %") in flat
    for name, word in (("heldout", "held-out"), ("grid", "grid")):
        c = summary["sets"][name]["comparisons"]["dr"]
        wins = sum(a < b for a, b in zip(summary["sets"][name]["methods"]["ferl"]["values"],
                                         summary["sets"][name]["methods"]["dr"]["values"]))
        assert (f"in {wins} of 10 {word} pairs, by {'a median ' if name == 'heldout' else ''}"
                f"{-100 * c['median_difference']:.2f}") in flat
        assert f"[{-100 * c['high']:.2f}, {-100 * c['low']:.2f}]" in flat
        assert f"p = {c['pvalue']:#.2g}, Holm p = {c['pvalue_holm']:#.2g}" in \
            flat.replace("Wilcoxon p", "p")
        assert c["pvalue_holm"] >= 0.05             # hence "not met"
    assert "is **not met**" in flat and summary["sets"]["heldout"]["comparisons"]["dr"][
        "pvalue"] < 0.05
    assert (f"At 0.05 rad DR fails a median {100 * g['dr']['curve']['0.05']:.2f} % of the grid "
            f"and {100 * h['dr']['curve']['0.05']:.2f} % of the held-out plants (FERL "
            f"{100 * g['ferl']['curve']['0.05']:.2f} % and {100 * h['ferl']['curve']['0.05']:.2f}"
            f" %)") in flat
    first = [c["best_first_steps"] for c in curves]
    late = [100 * c["late_mean_fraction"] for c in curves]
    assert (f"after {_thousands(min(first))}-{_thousands(max(first))} environment steps "
            f"(median {_thousands(int(np.median(first)))}") in flat
    assert f"a mean of {min(late):.1f}-{max(late):.0f} % of the validation plants" in flat
    cost = summary["cost"]
    assert f"{round(cost['dr']['wall_time_s']['median'] / 60)} min per seed" in flat
    assert f"median {round(cost['ferl']['wall_time_s']['median'] / 60)} min per ensemble" in flat
    wall = status["checkpoints"][0]["wall_time"]
    assert f"{wall / 3600:.2f} h on a machine shared" in flat


def test_shipped_dr_row_of_the_experiments_page_is_its_manifest_and_selection():
    flat = _page_text("experiments.rst", "   * - ``pendulum-dr``", "   * - ``slung-load-L0.5``")
    with open(os.path.join(ROOT, "..", "..", "models", "pretrained", "pendulum-dr",
                           "manifest.json")) as fh:
        m = json.load(fh)
    with open(os.path.join(ROOT, "select-c10", "selection-dr.json")) as fh:
        sel = json.load(fh)
    chosen = sel["chosen"]
    assert m["selection"]["source"] == chosen == f"pendulum-dr-s{m['pretrain']['agent']['seed']}"
    assert f"seed {m['pretrain']['agent']['seed']} of the fair DR" in flat
    c = sel["candidates"]
    best = min(v["failure"] for v in c.values())
    assert (f"it fails {100 * c[chosen]['failure']:.2f} % of them, tied with the best "
            f"({100 * best:.2f} %)") in flat and c[chosen]["tied_with_best"]
    tied = [n for n, v in c.items() if v["tied_with_best"]]
    assert min(tied, key=lambda n: c[n]["failure_hold_tol"]) == chosen
    assert f"{100 * c[chosen]['failure_hold_tol']:.2f} % failing at 0.05 rad" in flat
    assert f"{_thousands(m['env_steps_total'])} environment steps" in flat
    assert f"{round(640 * m['per_center'][0]['cell_success'])} of 640 validation" in flat
    assert f"{_thousands(round(m['wall_time_s']))} s on the loaded machine" in flat


def test_the_too_short_wall_time_of_the_costs_paragraph_is_the_manifests():
    import numpy as np

    flat = _page_text("experiments.rst", "One wall time is too short", "K = 30 with the")
    d = os.path.join(ROOT, "trials-c10-v64", "manifests")
    walls = {}
    for s in range(10):
        with open(os.path.join(d, f"pendulum-c10-s{s}.json")) as fh:
            m = json.load(fh)
        walls[s] = (m["env_steps_total"], m["wall_time_s"])
    with open(os.path.join(ROOT, "train-c10-timing", "manifest.json")) as fh:
        alone = json.load(fh)
    rate = {s: n / w for s, (n, w) in walls.items()}
    fast = max(rate, key=rate.get)
    ratio = rate[fast] / (alone["env_steps_total"] / alone["wall_time_s"])
    assert fast == 2 and (f"trial seed {fast} of ``trials-c10-v64`` records "
                          f"{round(walls[fast][1])} s for {_thousands(walls[fast][0])}") in flat
    assert f"{ratio:.1f} times the rate of the unshared" in flat and ratio > 2
    others = sorted(w for s, (_, w) in walls.items() if s != fast)
    worst = np.median(others + [np.inf])            # seed 2 at any longer time
    assert f"at most {np.ceil(worst / 60):.0f} min" in flat


def test_statistics_paragraph_of_the_deviations_is_the_json_and_the_float_ranking():
    """The one changed comparison: the JSON's p now, the float-ranked p it replaced."""
    import itertools

    from scipy import stats as sst

    from ferl_ctrl.stats import holm

    path = os.path.join(os.path.dirname(__file__), "..", "docs", "deviations.rst")
    with open(path) as fh:
        flat = " ".join(fh.read().split("The statistics are SciPy's")[1].split("* **")[0]
                        .split())
    with open(os.path.join(ROOT, "trials-c10-v64", "summary.json")) as fh:
        grid = json.load(fh)["sets"]["grid"]
    c = grid["comparisons"]["dr"]
    d = np.array(grid["methods"]["ferl"]["values"]) - np.array(grid["methods"]["dr"]["values"])
    # ties in plant counts (the grid has 1600 plants) ...
    counts = np.rint(d * grid["n_plants"])
    assert np.unique(np.abs(counts)).size < counts.size and c["test"] == "exact-permutation"
    # ... that the float differences partly hide: ranked as floats, fewer |d| tie
    ranks = sst.rankdata(np.abs(d))
    assert np.unique(ranks).size > np.unique(sst.rankdata(np.abs(counts))).size
    flips = np.array(list(itertools.product([0, 1], repeat=d.size))) @ ranks
    w = ranks[d > 0].sum()
    old = min(1.0, 2 * min(np.mean(flips >= w - 1e-9), np.mean(flips <= w + 1e-9)))
    family = grid["holm_family"]
    old_holm = holm([old if m == "dr" else grid["comparisons"][m]["pvalue"]
                     for m in family])[family.index("dr")]
    assert (f"p {old:.3f} -> {c['pvalue']:.3f}, Holm p {old_holm:.3f} -> "
            f"{c['pvalue_holm']:.3f}") in flat
    assert c["pvalue_holm"] >= 0.05 and old_holm >= 0.05       # "not significant either way"


def test_fresh_plant_measurement_is_consistent_and_its_seed_new():
    """validated-fresh.json: Wilson intervals of its counts, Holm of its McNemar p-values,
    plants of the box from its seed, and a seed that no other code or result uses."""
    import glob

    from ferl_ctrl.experiments.failures import heldout_plants
    from ferl_ctrl.experiments.validated import FRESH_SEED
    from ferl_ctrl.stats import holm, wilson_interval

    with open(os.path.join(ROOT, "validated-fresh", "validated-fresh.json")) as fh:
        fresh = json.load(fh)
    n = fresh["plants"]["n"]
    psi = heldout_plants(n, fresh["plants"]["seed"])
    (l_lo, l_hi), (m_lo, m_hi) = fresh["plants"]["box"]["l"], fresh["plants"]["box"]["m"]
    assert psi.shape == (n, 2) and (psi[:, 0] >= l_lo).all() and (psi[:, 0] <= l_hi).all()
    assert (psi[:, 1] >= m_lo).all() and (psi[:, 1] <= m_hi).all()
    assert set(fresh["banks"]) == {"pendulum-c10", "pendulum-c30"}
    for rec in fresh["banks"].values():
        for m in rec["methods"].values():
            assert m["failures"] == round(m["failure"] * n)
            assert (m["lo"], m["hi"]) == pytest.approx(wilson_interval(m["failures"], n))
        tests = list(rec["paired"].values())
        np.testing.assert_allclose([t["p_holm"] for t in tests], holm([t["p"] for t in tests]))
        assert rec["methods"]["oracle"]["failures"] == 0
    # a seed never used before: nowhere in the package but its definition, in no other result
    here = os.path.join(os.path.dirname(__file__), "..")
    for path in glob.glob(os.path.join(here, "ferl_ctrl", "**", "*.py"), recursive=True):
        if not path.endswith(os.path.join("experiments", "validated.py")):
            with open(path) as fh:
                assert str(FRESH_SEED) not in fh.read(), path
    for path in glob.glob(os.path.join(ROOT, "**", "*.json"), recursive=True):
        if "validated-fresh" not in path and os.path.getsize(path) < 5_000_000:
            with open(path) as fh:
                assert str(FRESH_SEED) not in fh.read(), path
