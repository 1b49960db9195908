"""The trial runner (issue 11): resumable training/evaluation and the summary statistics.

Banks are model-based stand-ins (no DDPG): the "trainer" writes placeholder
banks in the pretrained layout and the loader turns them into centre-oracle
swing-ups designed for seed-perturbed centres, so trials differ.
"""

import json
import os
import re
from dataclasses import asdict, fields

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import pretrained, stats
from ferl_ctrl.experiments import failures, trial_summary, trials
from ferl_ctrl.experiments.pretrain import PretrainConfig
from ferl_ctrl.metrics import failure_rate, success_within
from ferl_ctrl.models import pendulum

K = 4


BANK = {f.name for f in fields(PretrainConfig)} - {"grid"}     # grid: the test grid's
AGENT = {f.name for f in fields(fc.rl.DDPGConfig)} | {f.name for f in fields(fc.rl.QLearningConfig)}


def _config(**kw):
    """Small trials; keywords naming a PretrainConfig field go to the bank, those of its
    learner's config (and the ``qlearning`` options) to the bank's agent."""
    base = dict(n_clusters=K, seeds=(0, 1, 2), dr_seeds=(0, 1), total_steps=500, validation=3,
                grid=3, heldout=6, steps=200, hold=1.0, n_boot=500, validity_plants=40)
    base.update(kw)
    agent = {k: v for k in sorted(AGENT & set(base)) if (v := base.pop(k)) is not None}
    agent.update(base.pop("qlearning", None) or {})
    if base.get("algo") != "qlearning":
        agent.setdefault("learning_starts", 100)
    bank = PretrainConfig(**{k: base.pop(k) for k in BANK & set(base)}, agent=agent)
    return trials.TrialsConfig(bank, **base)


class StandIn:
    """Records training calls; writes placeholder banks; loads centre-oracle stand-ins."""

    def __init__(self):
        self.calls = []

    def train(self, kind, bank_dir, pcfg, checkpoint_dir, executor, progress):
        self.calls.append((kind, os.path.basename(bank_dir), pcfg, checkpoint_dir))
        space = pendulum.default_space()
        n = 1 if kind == "dr" else pcfg.n_clusters
        bank = fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]], u_max=50.0) for _ in range(n)])
        part = None if kind == "dr" else fc.fcm(space.grid(12), n, space=space,
                                                seed=pcfg.fcm_seed)
        manifest = {"algo": "centre-oracle", "pretrain": asdict(pcfg),
                    "env_steps_total": n * pcfg.agent.total_steps - pcfg.agent.seed,
                    "wall_time_s": 10.0 + pcfg.agent.seed}
        pretrained.save(bank_dir, bank, part, manifest)

    @staticmethod
    def load(bank_dir):
        pre = pretrained.load("x", path=bank_dir)
        seed = pre.manifest["pretrain"]["agent"]["seed"]
        rng = np.random.default_rng([seed, 99])
        if pre.partition is None:
            centres = np.array([[7.0, 1.5]])
        else:
            order = [list(pre.partition.names).index(n) for n in ("l", "m")]
            centres = np.asarray(pre.partition.centers)[:, order]
        centres = centres * (1 + 0.3 * rng.standard_normal(centres.shape))
        pols = []
        for c in centres:
            law = fc.EnergySwingUp(u_max=50.0)
            pols.append(fc.CallablePolicy(
                lambda x, law=law, c=c: law(x, np.broadcast_to(c, (x.shape[0], 2))), 1,
                u_max=50.0))
        return fc.PolicyBank(pols), pre.partition, pre.manifest


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("trials")
    stand = StandIn()
    res = trials.run_trials(_config(plots=False), out, progress=False, train=stand.train,
                            load=stand.load)
    return out, stand, res


def _read(path):
    return json.loads(path.read_text())


def _no_time(rec):
    return {k: v for k, v in rec.items() if k != "eval_wall_time_s"}


def test_first_run_trains_and_evaluates_everything(run):
    out, stand, res = run
    names = ["pendulum-c4-s0", "pendulum-dr-s0", "pendulum-c4-s1", "pendulum-dr-s1",
             "pendulum-c4-s2"]
    assert res["trained"] == names and res["evaluated"] == names and res["missing"] == []
    for f in ("c4-s0", "c4-s1", "c4-s2", "dr-s0", "dr-s1"):
        assert (out / "trials" / f"{f}.json").is_file()
    for f in ("summary.json", "summary.md"):
        assert (out / f).stat().st_size > 0
    assert not (out / "trials_box.png").exists()          # plots=False
    # the DR policy gets the budget of one ensemble and K x the validation plants
    by_name = {name: (kind, pcfg, ck) for kind, name, pcfg, ck in stand.calls}
    kind, pcfg, ck = by_name["pendulum-dr-s1"]
    assert kind == "dr" and pcfg.agent.total_steps == K * 500 and pcfg.validation == K * 3
    assert pcfg.agent.seed == 1
    kind, pcfg, ck = by_name["pendulum-c4-s2"]
    assert (pcfg.n_clusters, pcfg.agent.total_steps, pcfg.validation, pcfg.agent.seed) == \
        (K, 500, 3, 2)
    assert ck == os.path.join(str(out), "checkpoints", "pendulum-c4-s2")


def test_second_run_trains_and_evaluates_nothing(run):
    out, _, _ = run
    before = (out / "summary.json").read_text()

    def no_training(*args):
        raise AssertionError("trained again")

    res = trials.run_trials(_config(plots=False), out, progress=False, train=no_training,
                            load=StandIn.load)
    assert res["trained"] == [] and res["evaluated"] == []
    assert (out / "summary.json").read_text() == before


def test_deleted_trial_is_recomputed_identically(run):
    out, _, _ = run
    path = out / "trials" / "c4-s1.json"
    old, summary = _read(path), (out / "summary.json").read_text()
    path.unlink()
    res = trials.run_trials(_config(plots=False), out, progress=False, train=None,
                            load=StandIn.load)
    assert res["trained"] == [] and res["evaluated"] == ["pendulum-c4-s1"]
    assert _no_time(_read(path)) == _no_time(old)
    assert (out / "summary.json").read_text() == summary


def test_trial_offsets_recompute_the_failures(run):
    out, _, _ = run
    rec = _read(out / "trials" / "c4-s0.json")
    assert rec["kind"] == "ferl" and rec["seed"] == 0 and rec["n_clusters"] == K
    grid = rec["sets"]["grid"]
    assert grid["n"] == 9 and rec["sets"]["heldout"]["n"] == 6
    assert set(grid["methods"]) == {"ferl", "ferl_hull", "nearest", "ferl_switched",
                                    "ferl_validated", "oracle"} | {f"single-{k}" for k in range(K)}
    assert rec["switched"] == {"upright_angle": 0.6, "fusion_outside": "nearest"}
    assert rec["validity"]["n_plants"] == 40 and rec["validity"]["k"] in range(1, 40)
    np.testing.assert_array_equal(rec["sets"]["heldout"]["plants"],
                                  failures.heldout_plants(6, failures.HELDOUT_SEED))
    for s in trial_summary.SETS:
        for r in rec["sets"][s]["methods"].values():
            off = np.array(r["final_offset"], dtype=float)        # null -> NaN: a failure
            assert r["failure"] == failure_rate(success_within(off, 0.1))
            for t, f in r["failure_vs_tol"].items():
                assert f == failure_rate(success_within(off, float(t)))
            ok = success_within(off, 0.1)
            assert r["median_offset_success"] == (float(np.median(off[ok])) if ok.any()
                                                  else None)
    # best single: chosen on the other set
    for s, other in (("grid", "heldout"), ("heldout", "grid")):
        singles = {m: r["failure"] for m, r in rec["sets"][other]["methods"].items()
                   if m.startswith("single-")}
        best = min(sorted(singles, key=lambda m: int(m[7:])), key=singles.get)
        assert rec["best_single"][s] == {"policy": best, "chosen_on": other,
                                         "failure_on_selection": singles[best]}
    assert rec["cost"] == {"env_steps": K * 500, "wall_time_s": 10.0, "steps_per_agent": 500}


def test_summary_equals_the_stats_functions(run):
    out, _, _ = run
    summary = _read(out / "summary.json")
    recs = {int(re.search(r"s(\d+)", f).group(1)): _read(out / "trials" / f)
            for f in os.listdir(out / "trials") if f.startswith("c4-")}
    drs = {int(re.search(r"s(\d+)", f).group(1)): _read(out / "trials" / f)
           for f in os.listdir(out / "trials") if f.startswith("dr-")}
    seeds = [0, 1, 2]
    assert summary["seeds"] == seeds and summary["trials"] == {"ferl": seeds, "dr": [0, 1]}
    for s in trial_summary.SETS:
        rates = {}
        for m in ("ferl", "ferl_hull", "nearest", "ferl_switched", "ferl_validated", "oracle"):
            rates[m] = np.array([recs[k]["sets"][s]["methods"][m]["failure"] for k in seeds])
        rates["best_single"] = np.array([
            recs[k]["sets"][s]["methods"][recs[k]["best_single"][s]["policy"]]["failure"]
            for k in seeds])
        rates["dr"] = np.array([drs[k]["sets"][s]["methods"]["dr"]["failure"] if k in drs
                                else np.nan for k in seeds])
        got = summary["sets"][s]
        for m, v in rates.items():
            ci = stats.bootstrap_median(v, n_boot=500)
            rec = got["methods"][m]
            assert (rec["median"], rec["low"], rec["high"], rec["n"]) == \
                (ci["median"], ci["low"], ci["high"], ci["n"])
            assert rec["values"] == [None if np.isnan(x) else x for x in v]
        assert got["methods"]["dr"]["n"] == 2
        expect = stats.compare(rates, "ferl",
                               ["nearest", "ferl_hull", "ferl_switched", "ferl_validated", "dr",
                                "best_single"],
                               n_boot=500)
        assert got["comparisons"] == expect
        assert got["comparisons"]["dr"]["n"] == 2             # paired by seed: 0 and 1
        for t in ("0.02", "0.05", "0.1"):
            assert got["methods"]["ferl"]["curve"][t] == float(np.median(
                [recs[k]["sets"][s]["methods"]["ferl"]["failure_vs_tol"][t] for k in seeds]))
        assert got["singles"]["single-0"] == [
            recs[k]["sets"][s]["methods"]["single-0"]["failure"] for k in seeds]
    assert summary["cost"]["ferl"]["env_steps"] == {"values": [2000, 1999, 1998],
                                                    "median": 1999.0}
    assert summary["cost"]["dr"]["wall_time_s"]["values"] == [10.0, 11.0]
    assert summary["cost"]["dr"]["env_steps"]["values"] == [2000, 1999]


def test_summary_takes_costs_from_the_committed_manifests(run, tmp_path):
    """A manifest in manifests/ (both stages of a refined bank) overrides the copy of its
    cost in the trial record, which older trials made of the first stage only."""
    import shutil

    out, _, _ = run
    copy = tmp_path / "set"
    shutil.copytree(out / "trials", copy / "trials")
    (copy / "manifests").mkdir()
    (copy / "manifests" / "pendulum-c4-s1.json").write_text(json.dumps(
        {"env_steps_total": 5000, "wall_time_s": 100.0, "refine_wall_time_s": 50.0,
         "pretrain": {"agent": {"total_steps": 500}}}))
    summary = trial_summary.write_summary(copy, _config(plots=False))
    cost = summary["cost"]["ferl"]
    assert cost["env_steps"]["values"] == [2000, 5000, 1998]
    assert cost["wall_time_s"]["values"] == [10.0, 150.0, 12.0]
    # the trial records themselves are left as they are
    assert _read(copy / "trials" / "c4-s1.json")["cost"]["wall_time_s"] == 11.0


def test_trials_evaluated_before_a_method_existed_pair_on_the_others(run):
    """Old trial JSONs lack "ferl_switched": the summary counts it where it exists and
    pairs FERL with it on those trials only."""
    out, _, _ = run
    recs = {"ferl": {}, "dr": {}}
    for k in (0, 1, 2):
        rec = _read(out / "trials" / f"c4-s{k}.json")
        if k == 1:
            for s in trial_summary.SETS:
                del rec["sets"][s]["methods"]["ferl_switched"]
        recs["ferl"][k] = rec
    summary = trial_summary.summarize(recs, K, n_boot=500)
    for s in trial_summary.SETS:
        got = summary["sets"][s]["methods"]["ferl_switched"]
        vals = [recs["ferl"][k]["sets"][s]["methods"].get("ferl_switched", {}).get("failure")
                for k in (0, 1, 2)]
        assert got["values"] == vals and vals[1] is None and got["n"] == 2
        assert summary["sets"][s]["comparisons"]["ferl_switched"]["n"] == 2
        assert summary["sets"][s]["comparisons"]["nearest"]["n"] == 3
    assert "FERL switched" in trial_summary.markdown(summary)


def _row(md, *first_cells):
    for line in md.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[:len(first_cells)] == list(first_cells):
            return cells
    raise AssertionError(f"no row {first_cells} in\n{md}")


def _nums(cell):
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", cell)]


def test_markdown_numbers_equal_the_json(run):
    out, _, _ = run
    summary = _read(out / "summary.json")
    md = trial_summary.markdown(summary)
    assert md == (out / "summary.md").read_text()
    for m in trial_summary.SUMMARY_METHODS:
        row = _row(md, trial_summary._LABELS[m])
        assert int(row[1]) == summary["sets"]["grid"]["methods"][m]["n"]
        for cell, s in zip(row[2:], trial_summary.SETS):
            r = summary["sets"][s]["methods"][m]
            assert _nums(cell) == pytest.approx([100 * r["median"], 100 * r["low"],
                                                 100 * r["high"]], abs=0.005)
    for s in trial_summary.SETS:
        for m, c in summary["sets"][s]["comparisons"].items():
            row = _row(md, trial_summary._SET_LABELS[s], trial_summary._LABELS[m])
            assert int(row[2]) == c["n"]
            assert _nums(row[3]) == pytest.approx(
                [100 * c["median_difference"], 100 * c["low"], 100 * c["high"]], abs=0.005)
            assert float(row[4]) == pytest.approx(c["pvalue"], rel=1e-3)
            assert float(row[5]) == pytest.approx(c["pvalue_holm"], rel=1e-3)
        row = _row(md, trial_summary._SET_LABELS[s], "FERL")
        curve = summary["sets"][s]["methods"]["ferl"]["curve"]
        assert [float(x) for x in row[2:]] == pytest.approx(
            [100 * v for v in curve.values()], abs=0.005)
    row = _row(md, f"ensemble, K = {K} (FERL, FERLHull, nearest, singles)")
    assert int(row[1]) == 3 and float(row[2]) == summary["cost"]["ferl"]["env_steps"]["median"]
    assert float(row[3]) == pytest.approx(
        summary["cost"]["ferl"]["wall_time_s"]["median"] / 3600, abs=0.005)


def test_evaluate_only_scores_an_outside_folder(run, tmp_path):
    out, _, _ = run

    def no_training(*args):
        raise AssertionError("evaluate-only trained")

    outside = tmp_path / "outside"
    outside.mkdir()
    for name in ("pendulum-c4-s2", "pendulum-dr-s1"):
        os.symlink(out / "banks" / name, outside / name)
    cfg = _config(seeds=None, dr_seeds=None, evaluate_only=True, banks_dir=str(outside),
                  plots=False)
    res = trials.run_trials(cfg, tmp_path / "a", progress=False, train=no_training,
                            load=StandIn.load)
    assert res["evaluated"] == ["pendulum-c4-s2", "pendulum-dr-s1"] and res["missing"] == []
    assert not (tmp_path / "a" / "banks").exists()
    for f in ("c4-s2.json", "dr-s1.json"):
        assert _no_time(_read(tmp_path / "a" / "trials" / f)) == \
            _no_time(_read(out / "trials" / f))
    assert _read(tmp_path / "a" / "summary.json")["trials"] == {"ferl": [2], "dr": [1]}
    cfg = _config(seeds=(2, 7), dr_seeds=(), evaluate_only=True, banks_dir=str(outside),
                  plots=False)
    res = trials.run_trials(cfg, tmp_path / "a", progress=False, train=no_training,
                            load=StandIn.load)
    assert res["missing"] == ["pendulum-c4-s7"] and res["evaluated"] == []


def test_stored_trials_with_other_settings_are_refused(run):
    out, _, _ = run
    with pytest.raises(fc.FerlValueError, match="evaluated with"):
        trials.run_trials(_config(heldout=7), out, progress=False, load=StandIn.load)


def test_banks_of_another_budget_are_refused(run, tmp_path):
    out, _, _ = run
    cfg = _config(total_steps=800, banks_dir=str(out / "banks"), plots=False)
    with pytest.raises(fc.FerlValueError, match="total_steps=500"):
        trials.run_trials(cfg, tmp_path, progress=False, load=StandIn.load)
    assert not (tmp_path / "trials").exists()


def test_banks_clustered_in_other_coordinates_are_refused(run, tmp_path):
    out, _, _ = run
    cfg = _config(features="pendulum_dimensionless", banks_dir=str(out / "banks"),
                  plots=False)
    with pytest.raises(fc.FerlValueError, match="features=None"):
        trials.run_trials(cfg, tmp_path, progress=False, load=StandIn.load)


def test_features_reach_the_ensemble_banks_only():
    cfg = _config(features="pendulum_dimensionless")
    assert trials._pretrain_config(cfg, "ferl", 3).features == "pendulum_dimensionless"
    assert trials._pretrain_config(cfg, "dr", 3).features is None
    with pytest.raises(fc.FerlValueError, match="pendulum_dimensionless.*'polar'"):
        _config(features="polar")


def test_wrong_bank_size_is_refused(run, tmp_path):
    out, _, _ = run
    cfg = _config(n_clusters=5, seeds=(0,), dr_seeds=(), evaluate_only=True,
                  banks_dir=str(tmp_path))
    os.symlink(out / "banks" / "pendulum-c4-s0", tmp_path / "pendulum-c5-s0")
    with pytest.raises(fc.FerlValueError, match="K = 5"):
        trials.run_trials(cfg, tmp_path / "o", progress=False, load=StandIn.load)


def test_config_and_seed_parsing():
    assert trials.parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert trials.parse_seeds(" None ") == []           # DR trials only
    assert trials.TrialsConfig(seeds="2,5-6").seeds == (2, 5, 6)
    assert trials.TrialsConfig().bank == PretrainConfig()
    for bad in ("3-1", "a", "1,1", ""):
        with pytest.raises(fc.FerlValueError, match="seeds"):
            trials.parse_seeds(bad)
    with pytest.raises(fc.FerlValueError, match="evaluate_only"):
        trials.TrialsConfig(seeds=None)
    with pytest.raises(fc.FerlValueError, match="distinct"):
        trials.TrialsConfig(seeds=(1, 1))
    with pytest.raises(fc.FerlValueError, match="n_clusters"):
        trials.TrialsConfig(PretrainConfig(n_clusters=1))
    with pytest.raises(fc.FerlArgument, match="bank must be a PretrainConfig"):
        trials.TrialsConfig({"n_clusters": 4})
    with pytest.raises(fc.FerlValueError, match="bank.model must be None"):
        trials.TrialsConfig(PretrainConfig(model="ferl_ctrl.models.cartpole:task"))
    with pytest.raises(fc.FerlArgument, match="TrialsConfig"):
        trials.run_trials({"n_clusters": 4}, "x")


def test_command_line_evaluate_only(tmp_path, capsys):
    space = pendulum.default_space()
    part = fc.fcm(space.grid(12), 3, space=space, seed=0)
    bank = fc.PolicyBank([fc.LinearPolicy([[400.0, 150.0]], u_max=50.0,
                                          observation="pendulum_wrap") for _ in range(3)])
    pretrained.save(tmp_path / "in" / "pendulum-c3-s3", bank, part,
                    {"algo": "linear", "env_steps_total": 10, "wall_time_s": 1.0})
    assert trials.main(["--clusters", "3", "--evaluate-only", "--banks", str(tmp_path / "in"),
                        "--grid", "2", "--heldout", "2", "--quiet",
                        "--out", str(tmp_path / "out")]) == 0
    text = capsys.readouterr().out
    assert "evaluated 1" in text and "| FERL | 1 |" in text
    summary = _read(tmp_path / "out" / "summary.json")
    assert summary["trials"] == {"ferl": [3], "dr": []}
    for f in ("trials_box.png", "trials_tolerance.png"):
        assert (tmp_path / "out" / f).stat().st_size > 0
    assert summary["sets"]["grid"]["comparisons"]["nearest"]["n"] == 1
    with pytest.raises(SystemExit):
        trials.main(["--seeds", "4-1", "--out", str(tmp_path / "x")])


def test_refine_from_refines_the_source_banks_and_accepts_a_larger_k(tmp_path):
    src = tmp_path / "src"
    stand = StandIn()
    for seed in (0, 1):                       # seed 2 has no bank to refine
        stand.train("ferl", str(src / f"pendulum-c{K}-s{seed}"),
                    trials._pretrain_config(_config(), "ferl", seed), None, "serial", False)
    calls = []

    def refine(kind, bank_dir, pcfg, checkpoint_dir, executor, progress, source=None):
        calls.append((kind, os.path.basename(bank_dir), pcfg.target_failure, source))
        pre = pretrained.load("x", path=source)
        part = pre.partition.with_centers(np.vstack([pre.partition.centers, [7.5, 2.4]]))
        bank = fc.PolicyBank(list(pre.bank) + [pre.bank[0]])
        pretrained.save(bank_dir, bank, part, dict(pre.manifest, refined_from=source))

    cfg = _config(plots=False, dr_seeds=(), refine_from=str(src))
    assert cfg.bank.target_failure == 0.005            # the default target of a refinement
    res = trials.run_trials(cfg, tmp_path / "out", progress=False, train=refine,
                            load=StandIn.load)
    assert [c[1] for c in calls] == [f"pendulum-c{K}-s0", f"pendulum-c{K}-s1"]
    assert all(c[0] == "ferl" and c[2] == 0.005 for c in calls)
    assert calls[0][3] == os.path.join(str(src), f"pendulum-c{K}-s0")
    assert res["evaluated"] == [f"pendulum-c{K}-s0", f"pendulum-c{K}-s1"]
    assert res["missing"] == [f"pendulum-c{K}-s2"]
    with pytest.raises(fc.exceptions.FerlValueError, match="dr_seeds"):
        _config(dr_seeds=(0,), refine_from=str(src))
    with pytest.raises(fc.exceptions.FerlValueError, match="folder of trained banks"):
        _config(dr_seeds=(), refine_from=str(tmp_path / "nowhere"))


def test_qlearning_trials_config():
    cfg = _config(algo="qlearning", dr_seeds=(), total_steps=None,
                  qlearning={"bins": [9, 9], "n_actions": 3})
    assert isinstance(cfg.bank.agent, fc.rl.QLearningConfig)
    assert cfg.bank.agent.total_steps == fc.rl.QLearningConfig.total_steps  # the learner's
    assert not cfg.bank.agent.stop_on_success          # a bank chooses a snapshot on its cell
    assert _config(total_steps=None).bank.agent.total_steps == 60_000      # DDPG's
    pcfg = trials._pretrain_config(cfg, "ferl", 2)
    assert (pcfg.algo, pcfg.agent.bins, pcfg.agent.n_actions, pcfg.agent.seed) == \
        ("qlearning", (9, 9), 3, 2)
    with pytest.raises(fc.FerlValueError, match="DR trials and refinement"):
        _config(algo="qlearning")                                    # dr_seeds=(0, 1)
    with pytest.raises(fc.FerlValueError, match=r"algo must be one of \['ddpg', 'qlearning'\]"):
        _config(algo="sarsa", dr_seeds=())
    with pytest.raises(fc.FerlValueError, match="bins_ is not a field of QLearningConfig"):
        _config(algo="qlearning", dr_seeds=(), qlearning={"bins_": [9, 9]})
    with pytest.raises(fc.FerlValueError, match="n_actions"):
        _config(algo="qlearning", dr_seeds=(), qlearning={"n_actions": 1})
    with pytest.raises(fc.FerlValueError, match="n_actions is not a field of DDPGConfig"):
        _config(qlearning={"n_actions": 3})
    with pytest.raises(fc.FerlValueError, match="agent must be a QLearningConfig"):
        PretrainConfig(algo="qlearning", agent=fc.rl.DDPGConfig())


def test_banks_of_another_learner_are_refused(tmp_path):
    space = pendulum.default_space()
    part = fc.fcm(space.grid(6), 2, space=space, seed=0)
    bank = fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)] * 2)
    pretrained.save(tmp_path / "pendulum-c2-s0", bank, part,
                    {"algo": "ddpg",
                     "pretrain": {"agent": {"seed": 0, "total_steps": 400_000}}})
    cfg = trials.TrialsConfig(PretrainConfig(n_clusters=2, algo="qlearning"), seeds=(0,),
                              grid=3, heldout=4, banks_dir=str(tmp_path), plots=False)
    with pytest.raises(fc.FerlValueError, match="holds 'ddpg' policies.*algo='qlearning'"):
        trials.run_trials(cfg, tmp_path / "o", progress=False)


def test_cost_of_a_refined_bank_counts_both_stages():
    trained = {"env_steps_total": 300, "wall_time_s": 10.0,
               "pretrain": {"agent": {"total_steps": 100}}}
    assert trial_summary.manifest_cost(trained) == {"env_steps": 300, "wall_time_s": 10.0,
                                     "steps_per_agent": 100}
    refined = dict(trained, env_steps_total=450, refine_wall_time_s=5.5)
    assert trial_summary.manifest_cost(refined)["wall_time_s"] == 15.5
    assert trial_summary.manifest_cost({"env_steps": [[100, 0], [50, 25]]}) == {
        "env_steps": 175, "wall_time_s": None, "steps_per_agent": None}


def test_evaluate_only_scores_a_refined_bank_larger_than_k(tmp_path):
    stand = StandIn()
    src = tmp_path / "src"
    stand.train("ferl", str(src / f"pendulum-c{K}-s0"),
                trials._pretrain_config(_config(), "ferl", 0), None, "serial", False)
    pre = pretrained.load("x", path=str(src / f"pendulum-c{K}-s0"))
    part = pre.partition.with_centers(np.vstack([pre.partition.centers, [7.5, 2.4]]))
    grown = fc.PolicyBank(list(pre.bank) + [pre.bank[0]])
    banks = tmp_path / "banks"
    pretrained.save(banks / f"pendulum-c{K}-s0", grown, part, pre.manifest)
    cfg = _config(seeds=(0,), dr_seeds=(), evaluate_only=True, banks_dir=str(banks),
                  plots=False)
    with pytest.raises(fc.FerlValueError, match=f"K = {K}.*got {K + 1}"):
        trials.run_trials(cfg, tmp_path / "a", progress=False, load=StandIn.load)
    pretrained.save(banks / f"pendulum-c{K}-s0", grown, part,
                    dict(pre.manifest, refined_from=f"pendulum-c{K}-s0"))
    res = trials.run_trials(cfg, tmp_path / "b", progress=False, load=StandIn.load)
    assert res["evaluated"] == [f"pendulum-c{K}-s0"]
    rec = _read(tmp_path / "b" / "trials" / f"c{K}-s0.json")
    assert rec["n_clusters"] == K + 1


def test_two_centres_leave_ferl_hull_out_and_say_why():
    """K = 2 centres span no triangle: the trial is evaluated without FERLHull (no crash after
    the training), the record says why, and the other methods are those of a hull-free run."""
    import ferl_ctrl as fc
    from ferl_ctrl.experiments.failures import center_oracle_bank
    from ferl_ctrl.experiments.trials import TrialsConfig, evaluate_trial
    from ferl_ctrl.models import pendulum

    space = pendulum.default_space()
    part = fc.fcm(space.grid(8), 2, space=space, seed=0)
    rec = evaluate_trial(center_oracle_bank(part), part,
                         TrialsConfig(PretrainConfig(n_clusters=2), grid=2, heldout=3,
                                      validity_plants=0))
    methods = rec["sets"]["grid"]["methods"]
    assert "ferl_hull" not in methods and {"ferl", "nearest", "oracle"} <= set(methods)
    assert "2 centres span no hull in 2-D" in rec["omitted"]["ferl_hull"]
    three = fc.fcm(space.grid(8), 3, space=space, seed=0)
    assert "omitted" not in evaluate_trial(center_oracle_bank(three), three,
                                           TrialsConfig(PretrainConfig(n_clusters=3), grid=2,
                                                        heldout=3, validity_plants=0))
