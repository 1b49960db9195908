"""The settle rule (stop an agent whose kept snapshot passes all and is not beaten) and the
time split of a training run: deterministic, resumable, reported."""

import json

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, LockstepDDPG
from ferl_ctrl.rl import checkpoint as ckpt
from ferl_ctrl.rl.ddpg_state import TIMING, progress_of

PARAMS = np.array([[6.0, 0.5], [7.0, 1.5], [8.0, 2.5]])


pytestmark = pytest.mark.usefixtures("torch_one_thread")


def _task(steps=30):
    task = pendulum.swingup_task(steps=steps, success_time=0.5)
    task.x0 = np.array([np.pi, 0.0])
    return task


def _four(params):
    """Four evaluation plants per agent (its own plant four times)."""
    return np.repeat(np.asarray(params)[:, None], 4, axis=1)


def _evaluate(tr, fractions, returns):
    """Feed _after_evaluation a made-up evaluation of the active agents: 4 plants each,
    the first round(4 f) of them swung up with offset 0.01, the rest 1.0."""
    ok = np.array([[i < round(4 * f) for i in range(4)] for f in fractions])
    tr._after_evaluation(np.asarray(returns, float), ok, np.where(ok, 0.01, 1.0))


def test_settle_rule_stops_an_agent_whose_kept_snapshot_is_not_beaten():
    cfg = DDPGConfig(total_steps=3000, learning_starts=30, batch_size=8, patience=0,
                     settle_after=3)
    tr = LockstepDDPG(_task(), PARAMS, [0, 1, 2], cfg, eval_params=_four(PARAMS))
    tr.train_episode()
    # agent 0 passes all then drifts; agent 1 improves but never passes; agent 2 passes and
    # keeps improving its return (a better snapshot each time: never settles)
    _evaluate(tr, [1.0, 0.25, 1.0], [-10.0, -50.0, -30.0])
    assert tr.kept_steps.tolist() == [30, 30, 30]
    for i, r2 in enumerate([-29.0, -28.0]):
        tr.train_episode()
        _evaluate(tr, [0.5, 0.5 + 0.25 * i, 1.0], [-20.0, -40.0, r2])
    assert tr.active.tolist() == [0, 1, 2] and tr.since_best.tolist() == [2, 0, 0]
    tr.train_episode()
    _evaluate(tr, [0.0, 0.25, 1.0], [-30.0, -60.0, -27.0])
    assert tr.active.tolist() == [1, 2]               # 3 evaluations without beating it
    assert tr.kept_steps.tolist() == [30, 90, 120]
    res = tr.result()
    assert res.env_steps.tolist()[0] == 120 and res.kept_steps.tolist() == [30, 90, 120]


def test_settle_rule_off_keeps_todays_rule():
    cfg = DDPGConfig(total_steps=3000, learning_starts=30, batch_size=8, patience=0)
    assert cfg.settle_after == 0
    tr = LockstepDDPG(_task(), PARAMS[:1], [0], cfg, eval_params=_four(PARAMS[:1]))
    tr.train_episode()
    for f in (1.0, 0.0, 0.0, 0.0, 0.0):
        _evaluate(tr, [f], [-10.0 if f else -99.0])
    assert tr.active.tolist() == [0]


def test_settle_after_is_validated():
    with pytest.raises(fc.FerlValueError, match="settle_after"):
        DDPGConfig(settle_after=-1)


def test_timing_adds_up_and_survives_a_resume(tmp_path):
    cfg = DDPGConfig(total_steps=120, learning_starts=30, batch_size=8, checkpoint_every=1,
                     settle_after=2)
    ck = tmp_path / "run.ckpt"
    task = _task()
    first = LockstepDDPG(task, PARAMS[:2], [3, 4], cfg)
    first.train_episode()
    first._after_evaluation(*first.evaluate())
    ckpt.save(ck, first.state_dict())
    again = LockstepDDPG(task, PARAMS[:2], [3, 4], cfg)
    again.load_state_dict(ckpt.load(ck))
    assert again.timing == first.timing and set(again.timing) == set(TIMING)
    assert progress_of(ckpt.read_meta(ck))["timing"] == first.timing     # ferl status
    np.testing.assert_array_equal(again.since_best, first.since_best)
    np.testing.assert_array_equal(again.kept_steps, first.kept_steps)
    res = again.run(checkpoint=ck, progress=False)
    assert set(res.timing) == set(TIMING)
    assert all(v >= 0 for v in res.timing.values()) and res.timing["updates"] > 0
    assert res.timing["checkpoints"] > 0
    assert sum(res.timing.values()) <= res.wall_time * 1.05 + 0.05


def test_resumed_run_with_the_settle_rule_is_bit_identical(tmp_path):
    cfg = DDPGConfig(total_steps=150, learning_starts=30, batch_size=8, checkpoint_every=1,
                     settle_after=1, patience=0)
    task = _task()
    ck = tmp_path / "run.ckpt"
    part = LockstepDDPG(task, PARAMS[:2], [5, 6], cfg)
    for _ in range(2):
        part.train_episode()
        part._after_evaluation(*part.evaluate())
    ckpt.save(ck, part.state_dict())
    resumed = LockstepDDPG(task, PARAMS[:2], [5, 6], cfg).run(checkpoint=ck, progress=False)
    straight = LockstepDDPG(task, PARAMS[:2], [5, 6], cfg).run(progress=False)
    assert resumed.history == straight.history
    np.testing.assert_array_equal(resumed.kept_steps, straight.kept_steps)
    np.testing.assert_array_equal(resumed.env_steps, straight.env_steps)


def test_a_checkpoint_from_before_the_rule_resumes_with_the_rule_off(tmp_path):
    """A checkpoint whose config lacks settle_after (and whose meta lacks the counters)
    matches a run with the option at its default, and refuses one that turns it on."""
    cfg = DDPGConfig(total_steps=90, learning_starts=30, batch_size=8)
    task = _task()
    tr = LockstepDDPG(task, PARAMS[:1], [0], cfg)
    tr.train_episode()
    tensors, meta = tr.state_dict()
    meta = json.loads(meta)
    for key in ("since_best", "kept_steps", "timing"):
        meta.pop(key)
    meta["config"].pop("settle_after")
    old = LockstepDDPG(task, PARAMS[:1], [0], cfg)
    old.load_state_dict((tensors, json.dumps(meta)))
    assert old.steps == 30 and old.timing == dict.fromkeys(TIMING, 0.0)
    assert old.kept_steps.tolist() == [-1]
    on = LockstepDDPG(task, PARAMS[:1], [0], DDPGConfig(total_steps=90, learning_starts=30,
                                                       batch_size=8, settle_after=5))
    with pytest.raises(fc.FerlValueError, match="another config"):
        on.load_state_dict((tensors, json.dumps(meta)))


def test_training_report_says_where_the_time_went():
    task = _task(steps=20)
    cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    bank, rep = fc.train_policies(task, [[6.0, 1.0], [8.0, 2.0]], config=cfg, retries=1,
                                  validation=2, progress=False)
    assert set(rep.timing) == set(TIMING) | {"selection"}
    assert rep.kept_steps.shape == rep.env_steps.shape == (2, 2)   # one retry column
    assert ((rep.kept_steps > 0) & (rep.kept_steps <= rep.env_steps)).all()
    assert "; time: updates" in rep.summary()
    row = rep.per_center()[0]
    assert row["kept_steps"] == int(rep.kept_steps[0, rep.chosen[0]])
    d = rep.to_dict()
    assert set(d["timing"]) == set(rep.timing) and len(d["kept_steps"]) == 2


def test_training_guide_quotes_the_replayed_rules():
    """The stop-rule table of the training guide is docs/results/stop-rules/rules.json."""
    import os
    import re

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "docs/results/stop-rules/rules.json")) as fh:
        rules = {r["rule"]: r for r in json.load(fh)["rules"]}
    with open(os.path.join(root, "docs/guide/training.rst")) as fh:
        text = fh.read()
    rows = {"``settle_after=3``": "settle_after=3", "``settle_after=10``": "settle_after=10",
            "``settle_after=20``": "settle_after=20",
            "``settle_after=10`` and give up after 30 evaluations below 100 %":
                "settle_after=10, give up after 30",
            "``settle_after=10``, validating every second episode":
                "settle_after=10, validation every2"}
    for label, key in rows.items():
        m = re.search(r"   \* - " + re.escape(label) + r"\n     - ([0-9.]+)\n     - (\d+)\n",
                      text)
        assert m, label
        assert float(m.group(1)) == round(rules[key]["steps_ratio"], 2), label
        assert int(m.group(2)) == rules[key]["agents_with_lower_share"], label
    with open(os.path.join(root, "docs/results/stop-rules/rules.json")) as fh:
        assert f"on the {json.load(fh)['agents']} agents" in text


def test_training_guide_quotes_the_settle_trial():
    """The settle trial's figures in the training guide are its committed JSON's."""
    import os

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    def load(rel):
        with open(os.path.join(root, rel)) as fh:
            return json.load(fh)

    with open(os.path.join(root, "docs/guide/training.rst")) as fh:
        text = " ".join(fh.read().split())

    def pct(rec, s):
        return f"{100 * rec['sets'][s]['methods']['ferl']['failure']:.2f} %"

    for seed in (0, 1, 2):
        new = load(f"docs/results/settle-c10/trials/c10-s{seed}.json")
        old = load(f"docs/results/trials-c10-v64/trials/c10-s{seed}.json")
        assert load(f"docs/results/settle-c10/manifests/pendulum-c10-s{seed}.json")[
            "pretrain"]["agent"]["settle_after"] == 10
        assert f"took {new['cost']['env_steps']:,} env steps".replace(",", " ") in text
        assert f"against {old['cost']['env_steps']:,} for the same seed".replace(",", " ") \
            in text
        assert f"FERL failed {pct(new, 'heldout')} of the held-out plants against " \
               f"{pct(old, 'heldout')}, and {pct(new, 'grid')} of the grid against " \
               f"{pct(old, 'grid')}" in text
    steps = sorted(load(f"docs/results/settle-c10/trials/c10-s{s}.json")["cost"]["env_steps"]
                   for s in (0, 1, 2))
    assert f"The median of the three is {steps[1]:,} env steps".replace(",", " ") in text
    man = load("docs/results/settle-c10/manifests/pendulum-c10-s0.json")
    total = sum(man["timing_s"].values())
    share = {k: f"{100 * v / total:.1f} %" for k, v in man["timing_s"].items()}
    assert f"gradient updates {share['updates']}, validation {share['validation']}" in text
