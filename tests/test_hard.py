"""The hard family (issue 28): the box option of training and trials, and the box choice."""

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import pretrained
from ferl_ctrl.exceptions import FerlValueError
from ferl_ctrl.experiments import failures, hard, trials
from ferl_ctrl.experiments.pretrain import PretrainConfig, check_box, pendulum_box
from ferl_ctrl.models import pendulum

BOX = {"l": [1.0, 8.0], "m": [0.5, 2.5]}
SMALL = {"total_steps": 500, "learning_starts": 100}            # a stand-in bank's agent
RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


@pytest.mark.parametrize("bad", [{"l": (1, 8)}, {"l": (8, 1), "m": (0.5, 2.5)},
                                 {"l": (0, 8), "m": (0.5, 2.5)},
                                 {"l": (1, float("inf")), "m": (0.5, 2.5)},
                                 {"l": "1:8", "m": (0.5, 2.5)}, [1, 8],
                                 {"l": (1, 8), "m": (0.5, 2.5), "g": (9, 10)}])
def test_check_box_refuses_bad_boxes(bad):
    with pytest.raises(FerlValueError, match="box"):
        check_box(bad)


@pytest.mark.parametrize("text", ["l=1-8,m=0.5:2.5", "l=1:8,l=2:3", "l=1:8", "m=0.5:2.5,x",
                                  "l=a:8,m=0.5:2.5"])
def test_parse_box_refuses_bad_text(text):
    with pytest.raises(FerlValueError):
        trials.parse_box(text)


def test_box_reaches_the_space_the_heldout_plants_and_the_grid():
    space = pendulum_box(BOX)
    assert space.bounds == {"l": (1.0, 8.0), "m": (0.5, 2.5)}
    psi = failures.heldout_plants(500, space=space)
    assert psi.min(0)[0] < 6.0 and ((psi >= [1, 0.5]) & (psi <= [8, 2.5])).all()
    # the same seed on the paper's box gives the paper's held-out plants
    np.testing.assert_array_equal(failures.heldout_plants(5), failures.heldout_plants(
        5, space=pendulum.default_space()))
    cfg = failures.FailureConfig(grid=3, box=BOX, methods=("oracle",))
    grid, _ = failures.evaluate_offsets(None, None, config=cfg, singles=False)
    np.testing.assert_allclose(np.unique(grid[:, 0]), [1.0, 4.5, 8.0])


def test_paper_box_trials_keep_their_evaluation_record():
    """Old trial JSONs (no box) still match a config without a box."""
    assert "box" not in trials.TrialsConfig().evaluation()
    assert trials.TrialsConfig(PretrainConfig(box=BOX)).evaluation()["box"] == BOX
    assert PretrainConfig().box is None and PretrainConfig(box=BOX).box == BOX


def test_cells_are_drawn_from_the_partitions_own_box():
    """A partition of a box disjoint from the plant's default one trains: its validation
    cells come from the partition's box (with the plant's box they would be empty)."""
    space = fc.ParameterSpace(l=(1.0, 3.0), m=(0.5, 2.5))
    part = fc.fcm(space.grid(10), 2, space=space, seed=0)
    task = pendulum.swingup_task(u_max=50.0, steps=40, success_time=1.0)
    cfg = fc.rl.DDPGConfig(total_steps=1000, learning_starts=500, seed=0, patience=0)
    bank, report = fc.train_policies(task, part, config=cfg, validation=2, progress=False,
                                     retries=0)
    assert len(bank) == 2 and len(report.success) == 2


def test_a_bank_of_another_box_is_refused(tmp_path):
    """A bank trained on the paper's box cannot be scored as a hard-box trial."""
    space = pendulum.default_space()
    bank = fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]], u_max=50.0) for _ in range(3)])
    part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    cfg = trials.TrialsConfig(PretrainConfig(n_clusters=3, agent=SMALL, validation=3,
                                             box=BOX),
                              seeds=(0,), grid=2, heldout=2, steps=50, hold=1.0, plots=False)
    pcfg = PretrainConfig(n_clusters=3, agent=SMALL, validation=3)   # no box
    bank_dir = tmp_path / "out" / "banks" / "pendulum-c3-s0"
    pretrained.save(bank_dir, bank, part, {"algo": "ddpg", "pretrain": asdict(pcfg)})
    with pytest.raises(FerlValueError, match="box"):
        trials.run_trials(cfg, tmp_path / "out", progress=False)


def test_hard_adaptation_refuses_a_bank_of_another_box(tmp_path):
    bank, part, manifest = _stand_in_bank(tmp_path, hard.HARD_BOX)
    placeholder = fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)] * 3)
    pretrained.save(tmp_path / "paper", placeholder, part, {**manifest, "pretrain": {}})
    with pytest.raises(FerlValueError, match="hard box"):
        hard.run_hard_adaptation(str(tmp_path / "paper"), n_profiles=4, validity_plants=0)


def test_select_box_ranks_the_hard_box_above_the_papers():
    """The wide box's best fixed-parameter swing-up fails far more than on the paper's box,
    while the oracle with true parameters fails (almost) nowhere on either."""
    res = hard.select_box(candidates=(pendulum_box().bounds, BOX), n=150, n_clusters=4)
    paper, wide = res["candidates"]
    assert paper["oracle"]["failed"] == 0 and wide["oracle"]["failure"] <= 0.02
    assert wide["best_center_oracle"]["failure"] > paper["best_center_oracle"]["failure"] + 0.05
    assert wide["inertia"] == [0.5, 160.0]
    np.testing.assert_allclose(wide["torque_ratio"], [50 / (9.81 * 20), 50 / (9.81 * 0.5)])
    assert res["chosen"] in (None, BOX)          # 150 plants: the Wilson bound may be > 1 %
    assert "| l 1-8, m 0.5-2.5 |" in hard.box_markdown(res)


def test_committed_selection_chose_the_hard_box():
    """The committed record is what chose HARD_BOX, by the module's own rule."""
    with open(RESULTS / "hard-box" / "selection.json") as fh:
        sel = json.load(fh)
    assert sel["chosen"] == hard.HARD_BOX
    first = next(c for c in sel["candidates"] if c["passes"])
    assert first["box"] == hard.HARD_BOX
    for c in sel["candidates"]:
        assert c["passes"] == (c["oracle"]["wilson95"][1] <= hard.ORACLE_MAX
                               and c["best_center_oracle"]["failure"] >= hard.SINGLE_MIN)


def _stand_in_bank(tmp_path, box):
    """Centre swing-ups of a K = 3 partition of ``box``, saved as linear placeholders."""
    space = pendulum_box(box)
    part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    bank = failures.center_oracle_bank(part)
    pcfg = PretrainConfig(n_clusters=3, agent=SMALL, validation=3, box=box)
    return bank, part, {"algo": "centre-oracle", "pretrain": asdict(pcfg)}


@pytest.mark.slow
def test_hard_adaptation_runs_on_the_hard_box_and_refuses_other_banks(tmp_path, monkeypatch):
    bank, part, manifest = _stand_in_bank(tmp_path, hard.HARD_BOX)
    saved = tmp_path / "bank"
    placeholder = fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)] * 3)
    pretrained.save(saved, placeholder, part, manifest)
    real_load = pretrained.load

    def load(name, path=None, **kw):           # the placeholders act as centre swing-ups
        pre = real_load(name, path=path, **kw)
        pre.bank = bank
        return pre

    monkeypatch.setattr(pretrained, "load", load)
    res = hard.run_hard_adaptation(str(saved), out_dir=str(tmp_path / "out"), n_profiles=12,
                                   validity_plants=30)
    assert res["box"] == hard.HARD_BOX and set(res["hard_goals"]) == set(hard.ADAPTATION_GOALS)
    rates = res["test"]["rates"]
    assert {"ferl+rls", "ferl (fixed guess)", "ferl (true params)",
            "ferl-validated+rls", "oracle (true params)"} <= set(rates)
    assert res["hard_goals"]["ferl+rls >= 95 %"] == (rates["ferl+rls"]["rate"] >= 0.95)
    assert "goals" not in res                   # the paper box's thresholds are dropped
    assert (tmp_path / "out" / "adaptation.json").is_file()
    other = tmp_path / "paper"
    pretrained.save(other, placeholder, part, {**manifest, "pretrain": {"box": None}})
    with pytest.raises(FerlValueError, match="hard box"):
        hard.run_hard_adaptation(str(other), n_profiles=4, validity_plants=0)


def test_confirmation_scores_each_policy_alone_on_the_selection_plants(tmp_path):
    """Idle policies fail every plant: the best single one fails 100 % >= SINGLE_MIN."""
    _, part, manifest = _stand_in_bank(tmp_path, hard.HARD_BOX)
    idle = fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)] * 3)
    pretrained.save(tmp_path / "banks" / "pendulum-c3-s0", idle, part, manifest)
    pretrained.save(tmp_path / "banks" / "pendulum-c3-s1", idle, part,
                    {**manifest, "pretrain": {"box": None}})           # another box: skipped
    rec = hard.write_confirmation(str(tmp_path / "out"), str(tmp_path / "banks"), n=10)
    assert list(rec["banks"]) == ["pendulum-c3-s0"]
    r = rec["banks"]["pendulum-c3-s0"]
    assert [s["failed"] for s in r["singles"]] == [10, 10, 10] and r["passes"]
    assert json.loads((tmp_path / "out" / "confirm.json").read_text()) == rec
    with pytest.raises(FerlValueError, match="no bank"):
        hard.write_confirmation(str(tmp_path / "o2"), str(tmp_path / "out"))


def _readme_text():
    return " ".join((RESULTS.parents[1] / "README.md").read_text().split())


def test_readme_quotes_the_committed_hard_trials():
    """The README's hard-box figures are the committed summary's held-out medians."""
    summ = json.loads((RESULTS / "hard-c10" / "summary.json").read_text())
    held = summ["sets"]["heldout"]
    med = {m: 100 * held["methods"][m]["median"] for m in ("best_single", "dr", "ferl",
                                                           "ferl_validated", "oracle")}
    text = _readme_text()
    assert f"over {len(summ['seeds'])} training trials" in text
    assert f"median held-out failure of {held['n_plants']} plants" in text
    assert f"the best single policy fails {med['best_single']:.2f} %, DR {med['dr']:.2f} % " \
           f"(one policy trained on the whole box with the ensemble's budget), FERL " \
           f"{med['ferl']:.2f} % and the validated fusion {med['ferl_validated']:.2f} %, " \
           f"against {med['oracle']:.2f} % for the oracle with true parameters" in text
    comps = held["comparisons"]
    v, b = comps["ferl_validated"], comps["best_single"]
    assert f"p = {v['pvalue']:.2g}, Holm {v['pvalue_holm']:.2g} over {len(comps)} " \
           f"comparisons" in text
    assert f"(p = {b['pvalue']:.2g}, Holm {b['pvalue_holm']:.2g}" in text


def test_readme_quotes_the_committed_k30_hard_trials():
    """The README's K = 30 hard-box figures are the committed summary's held-out medians,
    with the number of trials done of those ``ferl reproduce hard-c30`` runs."""
    from ferl_ctrl.cli import REPRODUCE_HARD

    summ = json.loads((RESULTS / "hard-c30" / "summary.json").read_text())
    held = summ["sets"]["heldout"]
    med = {m: 100 * held["methods"][m]["median"] for m in ("best_single", "ferl",
                                                           "ferl_validated")}
    planned = len(trials.parse_seeds(REPRODUCE_HARD["30"][1]))
    n = len(summ["seeds"])
    done = (f"{n} training trial{'s' if n > 1 else ''} of the {planned} planned"
            + (", so no interval or test yet" if n < 2 else "")) if n < planned else \
        f"{n} training trials"
    assert (f"With 30 policies (`docs/results/hard-c30`, {done}) FERL fails "
            f"{med['ferl']:.2f} % of the held-out plants, the validated fusion "
            f"{med['ferl_validated']:.2f} % and the best single policy "
            f"{med['best_single']:.2f} %") in _readme_text()
    def failing_cells(folder, K):
        counts = []
        for f in sorted((RESULTS / folder / "manifests").glob(f"pendulum-c{K}-s*.json")):
            rows = json.loads(f.read_text())["per_center"]
            counts.append(sum((r.get("cell_success") or 0) < 1 for r in rows))
        return min(counts), max(counts)

    lo30, hi30 = failing_cells("hard-c30", 30)
    lo10, hi10 = failing_cells("hard-c10", 10)
    assert (f"{lo30} to {hi30} of the 30 policies fail some plants of their own cell ({lo10} "
            f"to {hi10} of the 10 at K = 10)") in _readme_text()
    comps = held["comparisons"]            # FERL minus the method, over the paired trials
    # the statistic is the sum of the positive ranks: 0 or n (n + 1) / 2 when every pair
    # has the same sign
    same_sign = {m: comps[m]["statistic"] in (0, n * (n + 1) / 2) and comps[m]["n_zero"] == 0
                 for m in ("best_single", "ferl_validated")}
    claim = (f"In each of the {n} trials FERL failed fewer held-out plants than the best "
             f"single policy and the validated fusion fewer than FERL, but {n} pairs cannot "
             f"reach an exact Wilcoxon p below {comps['best_single']['pvalue']:.2g}")
    if claim in _readme_text():
        assert same_sign["best_single"] and comps["best_single"]["median_difference"] < 0
        assert same_sign["ferl_validated"] and comps["ferl_validated"]["median_difference"] > 0
        assert min(comps[m]["pvalue"] for m in same_sign) == comps["best_single"]["pvalue"]
    else:
        assert n < planned, "the README should say how the completed K = 30 trials compare"


def test_readme_quotes_the_hard_trials_goal_family():
    """The README's goal-family figures and verdict are the committed summary's held-out
    goal, whatever its outcome."""
    goal = json.loads((RESULTS / "hard-c10" / "summary.json").read_text())[
        "sets"]["heldout"]["goal"]
    text = _readme_text()
    assert goal["complete"]
    name = {"ferl": "FERL", "ferl_validated": "the validated fusion"}
    for a in ("ferl_validated", "ferl"):
        s, d = (goal["comparisons"][f"{a}-{b}"] for b in ("best_single", "dr"))
        assert (f"{name[a]} minus the best single policy {100 * s['median_difference']:.2f} "
                f"pp (Holm p = {s['pvalue_holm']:.3g}), minus DR "
                f"{100 * d['median_difference']:.2f} pp (Holm p = {d['pvalue_holm']:.3g})"
                ) in text
    met = [name[a] for a in ("ferl_validated", "ferl") if goal["met"][a]]
    verdict = f"so the goal is met by {' and '.join(met)}" if met else "so the goal is not met"
    assert verdict in text
