"""refine_ensemble: measures on validation plants, adds or retrains where the ensemble fails."""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.refine import validation_failures
from ferl_ctrl.rl import DDPGConfig

SPACE = pendulum.default_space()
GOOD = fc.LinearPolicy(np.array([[400.0, 150.0]]), u_max=50.0)     # balances every plant
ZERO = fc.CallablePolicy(lambda x: np.zeros((len(x), 1)), 1)        # lets every plant fall
TINY = DDPGConfig(total_steps=60, learning_starts=20, batch_size=8)


@pytest.fixture()
def task():
    t = pendulum.swingup_task(u_max=50.0, steps=60, success_time=0.5)
    t.x0 = np.array([0.2, 0.0])                                      # balancing from 0.2 rad
    return t


@pytest.fixture()
def part():
    return fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=SPACE)


def test_validation_failures_match_the_task_test(task):
    plants = SPACE.sample(40, seed=0)
    fail, off = validation_failures(task, GOOD, plants)
    assert not fail.any() and np.all(off < 0.2)
    fail, off = validation_failures(task, ZERO, plants)
    assert fail.all() and np.all(off > task.success_tol)


def test_target_reached_without_training(task, part):
    bank, part2, hist = fc.refine_ensemble(task, part, fc.PolicyBank([GOOD, GOOD]),
                                           target=0.0, n_validation=100, config=TINY)
    assert len(hist) == 1 and hist[0]["failure"] == 0.0
    assert hist[0]["action"] == "target reached" and part2 is part and len(bank) == 2


def test_adds_a_centre_in_the_failure_region(task, part):
    """The synthetic failure region is the cell of the useless policy: the new centre goes there."""
    bank = fc.PolicyBank([GOOD, ZERO])
    plants = SPACE.sample(300, seed=1)
    fail0, _ = validation_failures(task, fc.FuzzyEnsemble(bank, part), plants)
    assert 0.2 < fail0.mean() < 0.8
    new_bank, new_part, hist = fc.refine_ensemble(
        task, part, bank, target=0.0, budget=TINY.total_steps, n_validation=300, seed=5,
        config=TINY, seeds=1, action="add", accept="always")
    assert [h["n_clusters"] for h in hist] == [2, 3]
    assert hist[0]["action"] == "add" and hist[0]["cell"] == 1
    assert hist[1]["action"] == "budget spent" and hist[1]["env_steps"] == TINY.total_steps
    row = hist[0]["per_center"]                  # the new agent's row of its training report
    assert row["env_steps"] == TINY.total_steps and \
        list(row["center"].values()) == hist[0]["center"]
    assert len(new_bank) == 3 and new_part.n_clusters == 3
    np.testing.assert_array_equal(new_part.centers[:2], part.centers)     # trained centres fixed
    centre = np.array(hist[0]["center"])
    np.testing.assert_array_equal(new_part.centers[2], centre)
    # the new centre is a failing plant of cell 1 of the validation sample
    val = SPACE.sample(300, seed=np.random.default_rng([5, 1]))
    fail, _ = validation_failures(task, fc.FuzzyEnsemble(bank, part), val)
    hits = np.all(np.isclose(val, centre), axis=1)
    assert hits.any() and fail[hits].all() and part.nearest(centre[None])[0] == 1


def test_auto_retrains_a_policy_that_fails_its_own_cell(task, part):
    bank = fc.PolicyBank([GOOD, ZERO])
    _, new_part, hist = fc.refine_ensemble(task, part, bank, target=0.0,
                                           budget=TINY.total_steps, n_validation=200,
                                           config=TINY, seeds=1, accept="always",
                                           action="retrain")
    assert hist[0]["action"] == "retrain" and hist[0]["cell"] == 1
    assert hist[0]["kept"] in ("old", "new") and new_part.n_clusters == 2


def test_bad_arguments(task, part):
    bank = fc.PolicyBank([GOOD, ZERO])
    with pytest.raises(fc.FerlValueError, match="one policy per centre"):
        fc.refine_ensemble(task, part, fc.PolicyBank([GOOD]))
    with pytest.raises(fc.FerlValueError, match="target"):
        fc.refine_ensemble(task, part, bank, target=1.5)
    with pytest.raises(fc.FerlValueError, match="action"):
        fc.refine_ensemble(task, part, bank, action="grow")
    with pytest.raises(fc.FerlArgument, match="space"):
        fc.refine_ensemble(task, fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]]), bank)
    with pytest.raises(fc.FerlArgument, match="unknown keyword"):
        fc.refine_ensemble(task, part, bank, rounds=3)


def test_auto_moves_on_after_moves_that_did_not_help(task, part):
    """auto on a useless cell: focus, then retrain (it fails its own cell), then add."""
    bank = fc.PolicyBank([GOOD, ZERO])
    _, new_part, hist = fc.refine_ensemble(task, part, bank, target=0.0,
                                           budget=3 * TINY.total_steps, n_validation=200,
                                           config=TINY, seeds=1)
    assert [(h["action"], h["cell"], h["kept"]) for h in hist[:2]] == \
        [("focus", 1, "old"), ("retrain", 1, "old")]                  # 60 steps: useless
    assert hist[2]["action"] == "add" and hist[2]["cell"] == 1
    assert new_part.n_clusters == (3 if hist[2]["kept"] == "new" else 2)


class _StandInTrainer:
    """train_policies stand-in: hands out the given policies in turn, 60 env steps each."""

    def __init__(self, *policies):
        self.policies, self.calls = list(policies), []

    def __call__(self, task, centers, subset=None, **kw):
        import types

        self.calls.append((list(subset), kw))
        row = {"env_steps": TINY.total_steps, "call": len(self.calls)}
        return (fc.PolicyBank([self.policies.pop(0)]),
                types.SimpleNamespace(env_steps=np.array([[TINY.total_steps]]),
                                      to_dict=lambda: {"per_center": [row]}))


def test_a_move_that_makes_the_fusion_worse_is_kept_back(task, part, monkeypatch):
    """accept="improve": useless candidates are refused, moves go on; never worse."""
    from ferl_ctrl.rl import train as train_mod

    trainer = _StandInTrainer(ZERO, ZERO, GOOD)
    monkeypatch.setattr(train_mod, "train_policies", trainer)
    bank = fc.PolicyBank([GOOD, ZERO])
    new_bank, new_part, hist = fc.refine_ensemble(
        task, part, bank, target=0.0, budget=3 * TINY.total_steps, n_validation=200,
        config=TINY, seeds=1)
    moves = [(h["action"], h["cell"], h["kept"]) for h in hist[:-1]]
    assert moves[:2] == [("focus", 1, "old"), ("retrain", 1, "old")]
    assert moves[2][:2] == ("add", 1)
    # focus retrains cell 1 on the validation plants the ensemble fails there
    (sub, kw) = trainer.calls[0]
    assert sub == [1] and kw["train_on"] == "cell" and len(kw["hard_plants"]) == \
        hist[0]["hard_plants"] > 0
    assert np.all(part.nearest(kw["hard_plants"]) == 1)
    assert "hard_plants" not in trainer.calls[1][1]
    assert all(h["candidate_failure"] >= h["failure"] for h in hist[:2])
    failures = [h["failure"] for h in hist]
    assert all(b <= a for a, b in zip(failures, failures[1:]))       # never worse
    kept = [h for h in hist[:-1] if h["kept"] == "new"]
    assert all(h["candidate_failure"] < h["failure"] for h in kept)
    assert new_part.n_clusters == 2 + sum(h["action"] == "add" for h in kept)
    assert len(new_bank) == new_part.n_clusters


def test_retraining_with_a_good_policy_is_kept(task, part, monkeypatch):
    from ferl_ctrl.rl import train as train_mod

    monkeypatch.setattr(train_mod, "train_policies", _StandInTrainer(GOOD))
    new_bank, new_part, hist = fc.refine_ensemble(
        task, part, fc.PolicyBank([GOOD, ZERO]), target=0.0, budget=TINY.total_steps,
        n_validation=200, config=TINY, seeds=1, action="retrain")
    assert (hist[0]["action"], hist[0]["cell"], hist[0]["kept"]) == ("retrain", 1, "new")
    assert hist[1]["failure"] == hist[0]["candidate_failure"] == 0.0
    assert hist[1]["action"] == "target reached" and new_bank[1] is GOOD


def test_refines_the_ensemble_with_the_agreement_filter_it_is_used_with(task, part, monkeypatch):
    """The fused failures are those of the ensemble with the requested agreement filter."""
    seen = []
    real = fc.FuzzyEnsemble

    def spy(*args, **kw):
        seen.append((kw.get("agreement_tol"), kw.get("agreement_units")))
        return real(*args, **kw)

    monkeypatch.setattr(fc, "FuzzyEnsemble", spy)
    import ferl_ctrl.ensemble as ens_mod

    monkeypatch.setattr(ens_mod, "FuzzyEnsemble", spy)
    fc.refine_ensemble(task, part, fc.PolicyBank([GOOD, GOOD]), target=0.0, n_validation=20,
                       config=TINY, agreement_tol=0.5, agreement_units="range")
    assert seen and all(s == (0.5, "range") for s in seen)


def test_the_refined_per_centre_table_follows_the_kept_moves(task, part, monkeypatch):
    """A kept retrain replaces its cell's row, a kept add appends one, a refused move none."""
    from ferl_ctrl.experiments.pretrain import refined_per_center
    from ferl_ctrl.rl import train as train_mod

    monkeypatch.setattr(train_mod, "train_policies", _StandInTrainer(ZERO, ZERO, GOOD))
    _, new_part, hist = fc.refine_ensemble(
        task, part, fc.PolicyBank([GOOD, ZERO]), target=0.0, budget=3 * TINY.total_steps,
        n_validation=200, config=TINY, seeds=1)
    first = [{"cell_success": 1.0}, {"cell_success": 0.0}]
    rows = refined_per_center(first, hist)
    assert len(rows) == new_part.n_clusters == 3
    assert rows[:2] == [{"cell_success": 1.0, "stage": "train"},
                        {"cell_success": 0.0, "stage": "train"}]
    assert rows[2] == {"env_steps": TINY.total_steps, "call": 3, "stage": "refine round 2"}
    # a kept retrain of cell 0 replaces its row; no rows at all are reported as unknown
    hist = [{"round": 0, "n_clusters": 2, "action": "retrain", "cell": 0, "kept": "new",
             "per_center": {"cell_success": 0.5}}, {"round": 1, "n_clusters": 2}]
    assert [r["stage"] for r in refined_per_center(first, hist)] == ["refine round 0", "train"]
    assert refined_per_center(None, hist) == [{"cell_success": 0.5, "stage": "refine round 0"},
                                              None]
    assert refined_per_center(None, hist[1:]) is None


def test_the_check_plants_decide_when_to_stop(task, part, monkeypatch):
    """Stopping is read on the check plants, a second sample no move trains on.

    A stand-in test fails every check plant and no validation plant: the
    validation plants alone would call the target reached; the check plants
    do not, and with no failure to work on the refinement has nothing to try.
    """
    from ferl_ctrl import refine as refine_mod

    seed, n = 11, 30
    checks = SPACE.sample(n, seed=np.random.default_rng([seed, 2]))
    valids = SPACE.sample(n, seed=np.random.default_rng([seed, 1]))
    assert not np.any(np.all(np.isclose(checks[:, None], valids[None]), axis=-1))

    def stand_in(task, controller, plants):
        bad = np.array([np.all(np.isclose(checks, p), axis=1).any() for p in plants])
        return bad, np.where(bad, 1.0, 0.0)

    monkeypatch.setattr(refine_mod, "validation_failures", stand_in)
    bank = fc.PolicyBank([GOOD, GOOD])
    _, _, hist = fc.refine_ensemble(task, part, bank, target=0.0, n_validation=n, seed=seed,
                                    config=TINY, seeds=1)
    assert (hist[0]["failure"], hist[0]["check_failure"]) == (0.0, 1.0)
    assert hist[-1]["action"] == "nothing left to try"
    _, _, hist = fc.refine_ensemble(task, part, bank, target=0.0, n_validation=n, seed=seed,
                                    n_check=0, config=TINY, seeds=1)
    assert hist[0]["check_failure"] is None and hist[0]["action"] == "target reached"


def test_the_check_failure_is_measured_again_after_a_kept_move(task, part, monkeypatch):
    from ferl_ctrl.rl import train as train_mod

    monkeypatch.setattr(train_mod, "train_policies", _StandInTrainer(GOOD))
    _, _, hist = fc.refine_ensemble(
        task, part, fc.PolicyBank([GOOD, ZERO]), target=0.0, budget=TINY.total_steps,
        n_validation=100, n_check=150, config=TINY, seeds=1, action="retrain")
    checks = SPACE.sample(150, seed=np.random.default_rng([7919, 2]))
    fail, _ = validation_failures(task, fc.FuzzyEnsemble(fc.PolicyBank([GOOD, ZERO]), part),
                                  checks)
    assert hist[0]["check_failure"] == fail.mean() > 0
    assert hist[0]["kept"] == "new" and hist[1]["check_failure"] == 0.0
    assert hist[1]["action"] == "target reached"


def test_n_check_must_be_a_count(task, part):
    with pytest.raises(fc.FerlValueError, match="n_check.*-1"):
        fc.refine_ensemble(task, part, fc.PolicyBank([GOOD, ZERO]), n_check=-1)
