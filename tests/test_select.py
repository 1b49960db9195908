"""Choosing the bank to ship (issue 10/11): on selection plants, never on the test sets."""

import json

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import pretrained
from ferl_ctrl.experiments import failures, select
from ferl_ctrl.models import pendulum


def _part():
    space = pendulum.default_space()
    return fc.fcm(space.grid(8), 2, space=space, seed=0)


def test_selection_plants_are_no_test_or_refinement_plants():
    sel = select.selection_plants()
    assert sel.shape == (2000, 2)
    assert np.array_equal(sel, select.selection_plants())            # seeded
    others = [failures.heldout_plants(1000), pendulum.default_space().grid(40),
              pendulum.default_space().sample(1000, seed=np.random.default_rng([7919, 1]))]
    for other in others:
        shared = (sel[:, None, :] == other[None, :, :]).all(-1)
        assert not shared.any()


def test_ranking_ties_failures_within_noise_then_holds_then_offset():
    n = 2000

    def ok(fails):
        out = np.ones(n, bool)
        out[list(fails)] = False
        return out

    masks = {"a": ok(range(0, 20)),           # 1.0 %, the same plants as b mostly
             "b": ok(range(2, 20)),           # 0.9 %: the best failure
             "c": ok(range(0, 60)),           # 3.0 %: significantly worse than b
             "d": ok(range(5, 26))}           # 1.05 %
    scores = {k: {"failure": float(1 - v.mean()), "failure_hold_tol": h, "median_offset": m,
                  "eligible": True}
              for (k, v), h, m in zip(masks.items(), (0.05, 0.2, 0.01, 0.05),
                                      (0.02, 0.01, 0.01, 0.01))}
    ranking = select._rank(scores, masks, 0.05)
    assert ranking == ["d", "a", "b", "c"]       # a, b, d tied: by hold, then offset
    assert scores["b"]["p_vs_best"] == 1.0 and not scores["c"]["tied_with_best"]
    assert scores["c"]["p_vs_best"] < 0.05 <= scores["d"]["p_vs_best"]


def test_a_bank_failing_at_its_own_centre_ranks_after_every_eligible_one():
    n = 2000
    masks = {name: np.ones(n, bool) for name in ("fails-a-centre", "worse", "much-worse")}
    masks["worse"][:20] = False                  # 1.0 %
    masks["much-worse"][:80] = False             # 4.0 %: significantly worse than "worse"
    scores = {k: {"failure": float(1 - v.mean()), "failure_hold_tol": 0.0,
                  "median_offset": 0.01, "eligible": k != "fails-a-centre"}
              for k, v in masks.items()}
    # the best failure (0 %) and the best hold, but it fails at one of its own centres
    assert select._rank(scores, masks, 0.05) == ["worse", "much-worse", "fails-a-centre"]
    assert scores["worse"]["p_vs_best"] == 1.0            # best = best eligible
    assert scores["much-worse"]["p_vs_best"] < 0.05
    # with no eligible candidate, all of them are ranked by the usual rule
    for rec in scores.values():
        rec["eligible"] = False
    assert select._rank(scores, masks, 0.05)[0] == "fails-a-centre"


def test_score_counts_the_offsets():
    cfg = select.SelectConfig()
    rec = select._score([0.01, 0.04, 0.06, 0.2, np.inf], cfg)
    assert rec == {"failure": 0.4, "failure_hold_tol": 0.6, "median_offset": 0.04,
                   "n_plants": 5}


def test_a_bank_that_swings_up_beats_one_that_does_not(tmp_path):
    part = _part()
    law = fc.EnergySwingUp(u_max=50.0)
    swing = fc.CallablePolicy(lambda x: law(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
                              u_max=50.0)
    idle = fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)
    out = tmp_path / "sel.json"
    sel = select.select_bank({"idle": (fc.PolicyBank([idle, idle]), part),
                              "swing": (fc.PolicyBank([swing, swing]), part)},
                             select.SelectConfig(n_plants=6), out=out)
    assert sel["chosen"] == "swing" and sel["ranking"] == ["swing", "idle"]
    assert sel["candidates"]["idle"]["failure"] == 1.0
    assert sel["candidates"]["swing"]["failure"] < 1.0
    # the idle bank fails at both of its centres; the swing-up designed for (7 m, 1.5 kg)
    # swings up one of them at least
    assert sel["candidates"]["idle"]["centers_failed"] == [0, 1]
    assert not sel["candidates"]["idle"]["eligible"]
    assert len(sel["candidates"]["swing"]["centers_failed"]) < 2
    assert sel["candidates"]["swing"]["eligible"] == (not sel["candidates"]["swing"]
                                                       ["centers_failed"])
    assert json.loads(out.read_text()) == json.loads(json.dumps(sel))


def test_command_line_scores_folders_and_ships_the_choice(tmp_path, monkeypatch, capsys):
    part = _part()
    runs = tmp_path / "banks"
    for s, gain in ((0, 0.0), (1, -5.0)):
        bank = fc.PolicyBank([fc.LinearPolicy([[gain, 0.0]], u_max=50.0)] * 2)
        pretrained.save(runs / f"pendulum-c2-s{s}", bank, part,
                        {"pretrain": {"agent": {"seed": s}}})
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    monkeypatch.setattr(pretrained, "root", lambda: str(shipped))
    out = tmp_path / "sel.json"
    assert select.main(["--candidates", str(runs), "--plants", "3", "--out", str(out),
                        "--ship", "pendulum-c2"]) == 0
    sel = json.loads(out.read_text())
    assert sorted(sel["ranking"]) == ["pendulum-c2-s0", "pendulum-c2-s1"]
    assert "chosen:" in capsys.readouterr().out
    pre = pretrained.load("pendulum-c2", path=str(shipped / "pendulum-c2"))
    assert pre.manifest["selection"]["source"] == sel["chosen"]
    assert pre.manifest["selection"]["chosen_among"] == sel["ranking"]
    assert pre.manifest["name"] == "pendulum-c2" and len(pre.bank) == 2


def test_dr_banks_are_scored_alone_and_shipped(tmp_path, monkeypatch, capsys):
    """A DR bank (one policy, no partition) is chosen by its own failure."""
    law = fc.EnergySwingUp(u_max=50.0)
    swing = fc.CallablePolicy(lambda x: law(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
                              u_max=50.0)
    idle = fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)
    sel = select.select_bank({"idle": (fc.PolicyBank([idle]), None),
                              "swing": (fc.PolicyBank([swing]), None)},
                             select.SelectConfig(n_plants=6))
    assert sel["ranking"] == ["swing", "idle"]
    assert sel["candidates"]["idle"]["failure"] == 1.0
    assert sel["candidates"]["idle"]["eligible"] and \
        sel["candidates"]["idle"]["centers_failed"] == []
    # the swing-up law on the selection plants, scored independently of select_bank
    psi = select.selection_plants(select.SelectConfig(n_plants=6))
    cfg = failures.FailureConfig(methods=("dr",))
    _, off = failures.evaluate_offsets(None, None, dr_policy=swing, config=cfg, psi=psi)
    assert sel["candidates"]["swing"]["failure"] == pytest.approx(np.mean(off["dr"] > 0.1))
    with pytest.raises(fc.FerlArgument, match="all ensembles or all DR"):
        select.select_bank({"dr": (fc.PolicyBank([idle]), None),
                            "ens": (fc.PolicyBank([idle, idle]), _part())},
                           select.SelectConfig(n_plants=2))
    with pytest.raises(fc.FerlArgument, match="DR bank of one policy; it has 2"):
        select.select_bank({"x": (fc.PolicyBank([idle, idle]), None)},
                           select.SelectConfig(n_plants=2))
    runs = tmp_path / "banks"
    for s, gain in ((0, 0.0), (1, -5.0)):
        pretrained.save(runs / f"pendulum-dr-s{s}",
                        fc.PolicyBank([fc.LinearPolicy([[gain, 0.0]], u_max=50.0)]), None,
                        {"algo": "dr", "pretrain": {"agent": {"seed": s}}})
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    monkeypatch.setattr(pretrained, "root", lambda: str(shipped))
    out = tmp_path / "sel.json"
    assert select.main(["--candidates", str(runs), "--plants", "3", "--out", str(out),
                        "--ship", "pendulum-dr"]) == 0
    chosen = json.loads(out.read_text())["chosen"]
    pre = pretrained.load("pendulum-dr", path=str(shipped / "pendulum-dr"))
    assert pre.partition is None and len(pre.bank) == 1
    assert pre.manifest["selection"]["source"] == chosen


def test_candidates_of_several_runs_get_distinct_names(tmp_path):
    part = _part()
    bank = fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)] * 2)
    for run in ("run-a", "run-b"):
        pretrained.save(tmp_path / run / "banks" / "pendulum-c2-s0", bank, part, {})
    got = select._candidate_folders([str(tmp_path / "run-a" / "banks"),
                                     str(tmp_path / "run-b" / "banks"),
                                     str(tmp_path / "run-a" / "banks" / "pendulum-c2-s0")])
    assert sorted(got) == ["run-a/banks/pendulum-c2-s0", "run-b/banks/pendulum-c2-s0"]
    one = select._candidate_folders([str(tmp_path / "run-b" / "banks")])
    assert list(one) == ["pendulum-c2-s0"]


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(fc.FerlValueError, match="seed"):
        select.SelectConfig(seed=(-1,))
    with pytest.raises(fc.FerlValueError, match="alpha"):
        select.SelectConfig(alpha=1.5)
    with pytest.raises(fc.FerlArgument, match="non-empty dict"):
        select.select_bank({})
    with pytest.raises(SystemExit):
        select.main(["--candidates", str(tmp_path), "--out", str(tmp_path / "x.json")])


def test_fusion_rules_are_scored_on_the_selection_plants(tmp_path):
    """Each rule's failure equals a direct rollout of that ensemble (an independent build)."""
    part = _part()
    law = fc.EnergySwingUp(u_max=50.0)
    swing = fc.CallablePolicy(lambda x: law(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
                              u_max=50.0)
    bank = fc.PolicyBank([swing, fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)])
    cfg = select.SelectConfig(n_plants=6)
    out = tmp_path / "fusions.json"
    res = select.compare_fusions(bank, part, cfg, angles=(0.5,), out=out)
    assert set(res["rules"]) == {"ferl", "nearest", "ferl_switched-0.5"}
    assert sorted(res["ranking"]) == sorted(res["rules"]) and res["angles"] == [0.5]
    psi = select.selection_plants(cfg)
    plant = pendulum.plant(u_max=50.0)
    x0 = np.tile([np.pi, 0.0], (len(psi), 1))
    kw = {"agreement_tol": 0.5, "agreement_units": "range", "check_centers": False}
    for rule, ens in (("ferl", fc.FuzzyEnsemble(bank, part, **kw)),
                      ("nearest", fc.FuzzyEnsemble(bank, part, fusion="nearest", **kw)),
                      ("ferl_switched-0.5", fc.SwitchedEnsemble(bank, part,
                                                                pendulum.near_upright(0.5), **kw))):
        off = fc.metrics.final_offset(fc.rollout(plant, ens, psi, x0, 400), hold=5.0)
        assert res["rules"][rule]["failure"] == float(1.0 - np.mean(off <= 0.1))
    assert res["rules"]["ferl"]["p_vs_ferl"] == 1.0
    assert json.loads(out.read_text()) == json.loads(json.dumps(res))
    runs = tmp_path / "banks"
    pretrained.save(runs / "pendulum-c2-s0", fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]],
                                                                            u_max=50.0)] * 2),
                    part, {})
    assert select.main(["--candidates", str(runs / "pendulum-c2-s0"), "--plants", "3",
                        "--out", str(out), "--fusions", "0.4"]) == 0
    assert set(json.loads(out.read_text())["rules"]) == {"ferl", "nearest", "ferl_switched-0.4"}
    with pytest.raises(ValueError, match="angle"):
        select.compare_fusions(bank, part, cfg, angles=(-1.0,))
