"""Checkpoints: hash, typed errors for corrupt or foreign files, validated counters, one read."""

import json
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch
from safetensors.torch import save_file

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, LockstepDDPG
from ferl_ctrl.rl import checkpoint as ckpt

PARAMS, SEEDS = [[6.0, 0.5], [8.0, 2.5]], [5, 6]


def _task():
    return pendulum.swingup_task(steps=30, success_time=0.5)


def _cfg():
    return DDPGConfig(total_steps=120, learning_starts=30, batch_size=16, checkpoint_every=1)


@pytest.fixture()
def written(tmp_path):
    """A real checkpoint after two episodes, and the trainer that wrote it."""
    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    tr.train_episode()
    tr._after_evaluation(*tr.evaluate())
    tr.train_episode()
    path = tmp_path / "run.ckpt"
    ckpt.save(path, tr.state_dict())
    return path, tr


def _rewrite(path, tensors, meta, sha=None):
    """Write a file in the checkpoint layout with a correct (or given) hash."""
    save_file({k: v.contiguous() for k, v in tensors.items()}, str(path),
              metadata={"format": ckpt.FORMAT, "meta": meta,
                        "sha256": sha or ckpt._digest(tensors, meta)})


def test_round_trip_resumes(written):
    path, tr = written
    fresh = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    fresh.load_state_dict(ckpt.load(path))
    assert fresh.steps == tr.steps and fresh.episodes == tr.episodes
    for n in tr.p:
        assert torch.equal(fresh.p[n], tr.p[n])


def test_flipped_sign_bit_is_detected(written, tmp_path):
    path, _ = written
    raw = bytearray(path.read_bytes())
    (n,) = np.frombuffer(raw[:8], "<u8")
    raw[8 + int(n) + 3] ^= 0x80                    # sign bit of the first float32 of the data
    bad = tmp_path / "flipped.ckpt"
    bad.write_bytes(bytes(raw))
    with pytest.raises(fc.FerlValueError, match="SHA-256 does not match") as e:
        ckpt.load(bad)
    assert str(bad) in str(e.value)


@pytest.mark.parametrize("case", ["empty", "truncated", "pickle", "garbage-header", "no-format"])
def test_foreign_or_broken_files(written, tmp_path, case):
    path, _ = written
    bad = tmp_path / f"{case}.ckpt"
    data = path.read_bytes()
    if case == "empty":
        bad.write_bytes(b"")
    elif case == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif case == "pickle":
        bad.write_bytes(pickle.dumps({"weights": [1, 2, 3]}))
    elif case == "garbage-header":
        bad.write_bytes((20).to_bytes(8, "little") + b"{not json at all!!!}" + b"\0" * 64)
    else:
        save_file({"w": torch.ones(2)}, str(bad), metadata={"meta": "{}"})
    with pytest.raises(fc.FerlValueError) as e:
        ckpt.load(bad)
    assert str(bad) in str(e.value)


def test_missing_file_is_typed(tmp_path):
    with pytest.raises(fc.FerlValueError, match="cannot be read"):
        ckpt.load(tmp_path / "none.ckpt")


def test_nan_in_buffer_or_weights_is_refused(written, tmp_path):
    path, _ = written
    tensors, meta = ckpt.load(path)
    for name in ("buf.rew", "p.actor.W0"):
        t = {k: v.clone() for k, v in tensors.items()}
        t[name].view(-1)[0] = float("nan")
        bad = tmp_path / "nan.ckpt"
        _rewrite(bad, t, meta)                         # correct hash, NaN content
        with pytest.raises(fc.FerlValueError, match="non-finite"):
            ckpt.load(bad)
        with pytest.raises(fc.FerlValueError, match="non-finite"):
            ckpt.save(tmp_path / "x.ckpt", (t, meta))


@pytest.mark.parametrize("edit, match", [
    (lambda m: m.update(steps=-1000), "steps"),
    (lambda m: m.update(steps=m["steps"] + 1), "steps"),
    (lambda m: m.update(episodes=10**6), "steps"),
    (lambda m: m.update(active=[1, 0]), "active"),
    (lambda m: m.update(active=[0, 7]), "active"),
    (lambda m: m.update(env_steps=[-5, 0]), "env_steps"),
    (lambda m: m.update(K=3), "agent count"),
    (lambda m: m.pop("history"), "malformed"),
    (lambda m: m.update(best_fraction=[2.0, 0.0]), "best_fraction"),
])
def test_corrupt_counters_with_a_valid_hash_are_refused(written, tmp_path, edit, match):
    path, _ = written
    tensors, meta = ckpt.load(path)
    m = json.loads(meta)
    edit(m)
    bad = tmp_path / "edited.ckpt"
    _rewrite(bad, tensors, json.dumps(m))
    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    with pytest.raises(fc.FerlValueError, match=match):
        tr.run(checkpoint=bad, progress=False)
    assert tr.steps == 0                                # nothing restored


def test_wrong_tensor_shape_and_bad_json_are_refused(written, tmp_path):
    path, _ = written
    tensors, meta = ckpt.load(path)
    t = dict(tensors)
    t["buf.obs"] = t["buf.obs"][:1]
    bad = tmp_path / "shape.ckpt"
    _rewrite(bad, t, meta)
    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    with pytest.raises(fc.FerlValueError, match="buf.obs shape"):
        tr.run(checkpoint=bad, progress=False)
    _rewrite(bad, tensors, "{not json")
    with pytest.raises(fc.FerlValueError, match="malformed"):
        tr.run(checkpoint=bad, progress=False)


_WRITER = textwrap.dedent("""
    import sys, torch
    from ferl_ctrl.rl import checkpoint as ckpt
    for i in range(int(sys.argv[2])):
        v = float(i % 7)
        ckpt.save(sys.argv[1], ({"a": torch.full((20000,), v), "b": torch.full((3,), v)},
                                '{"v": %r}' % v))
""")


def test_concurrent_writer_never_mixes_versions(tmp_path):
    """Each read sees one version: tensors and metadata agree (and the hash verifies)."""
    path = tmp_path / "shared.ckpt"
    ckpt.save(path, ({"a": torch.zeros(20000), "b": torch.zeros(3)}, '{"v": 0.0}'))
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(path), "300"],
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    reads = 0
    try:
        while proc.poll() is None or reads < 20:
            tensors, meta = ckpt.load(path)
            v = json.loads(meta)["v"]
            assert torch.all(tensors["a"] == v) and torch.all(tensors["b"] == v)
            reads += 1
            if proc.poll() is not None and reads >= 20:
                break
    finally:
        proc.wait()
    assert proc.returncode == 0 and reads >= 20


def test_changed_grouping_is_reported_not_restarted(tmp_path):
    task = pendulum.swingup_task(steps=20, success_time=0.5)
    cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    centers = np.array([[6.0, 0.5], [8.0, 2.5]])
    fc.train_policies(task, centers, config=cfg, checkpoint_dir=tmp_path, progress=False,
                      validation=0)
    with pytest.raises(fc.FerlValueError, match="another grouping"):
        fc.train_policies(task, centers, config=cfg, checkpoint_dir=tmp_path, progress=False,
                          executor="processes", n_workers=2, validation=0)


def test_read_meta_is_the_header_of_load(written):
    path, _ = written
    assert ckpt.read_meta(path) == ckpt.load(path)[1]


def test_read_meta_does_not_read_the_tensors(written, tmp_path):
    """A file cut inside its tensor data still gives its header (load refuses it)."""
    path, _ = written
    data = path.read_bytes()
    (n,) = np.frombuffer(data[:8], "<u8")
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(data[:8 + int(n) + 10])
    assert ckpt.read_meta(cut) == ckpt.read_meta(path)
    with pytest.raises(fc.FerlValueError, match="cut.ckpt"):
        ckpt.load(cut)


@pytest.mark.parametrize("content", [b"", b"\x00" * 5, pickle.dumps({"a": 1})])
def test_read_meta_refuses_foreign_files(content, tmp_path):
    path = tmp_path / "bad.ckpt"
    path.write_bytes(content)
    with pytest.raises(fc.FerlValueError, match="bad.ckpt"):
        ckpt.read_meta(path)


def test_progress_of_a_run_in_flight(written):
    from ferl_ctrl.rl.ddpg_state import progress_of

    path, tr = written
    p = progress_of(ckpt.read_meta(path))
    assert p["agents"] == 2 and p["active"] == 2 and not p["done"]
    assert p["env_steps"] == [60, 60] and p["total_steps"] == 120
    assert p["seeds"] == tr.seeds.tolist()
    assert p["best_fraction"] == [float(f) for f in tr.best_fraction]
    # the fixture trained outside run(), so no time was counted: no rate, no estimate
    assert tr.wall_time == 0.0 and p["steps_per_second"] is None
    assert p["remaining_seconds"] is None
    meta = json.loads(ckpt.read_meta(path))
    meta["wall_time"] = 3.0
    p = progress_of(json.dumps(meta))
    assert p["steps_per_second"] == 20.0 and p["remaining_seconds"] == 3.0


def test_progress_of_a_finished_run_and_before_any_evaluation(tmp_path):
    from ferl_ctrl.rl.ddpg_state import progress_of

    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    tr.train_episode()
    first = progress_of(tr.state_dict()[1])
    assert first["best_fraction"] == [None, None] and not first["done"]
    path = tmp_path / "run.ckpt"
    tr.run(checkpoint=path, progress=False)
    last = progress_of(ckpt.read_meta(path))
    assert last["done"] and last["remaining_seconds"] == 0.0
    assert last["env_steps"] == tr.env_steps.tolist()
    # the curve summary is the agents' own evaluation history
    for k, c in enumerate(last["curve"]):
        h = tr.history[k]
        fr = [e[2] for e in h]
        assert c["evaluations"] == len(h)
        assert c["best_first_steps"] == h[fr.index(max(fr))][0]
        assert c["late_mean_fraction"] == pytest.approx(np.mean(fr[len(fr) // 2:]))


def test_progress_uses_the_recent_rate_of_the_timeline(tmp_path):
    """A run that sped up: the time left is at the rate of its recent checkpoints."""
    from ferl_ctrl.rl.ddpg_state import TIMELINE, progress_of

    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    path = tmp_path / "run.ckpt"
    tr.run(checkpoint=path, progress=False)
    meta = json.loads(ckpt.read_meta(path))
    assert [s for _, s in meta["timeline"]] == [30, 60, 90, 120]      # every episode
    assert meta["timeline"][-1][0] == pytest.approx(meta["wall_time"])
    assert len(meta["timeline"]) <= TIMELINE
    meta.update(steps=60, episodes=2, active=[0, 1], wall_time=100.0,
                timeline=[[90.0, 40], [100.0, 60]])       # 40 steps in 90 s, then 2/s
    p = progress_of(meta)
    assert p["steps_per_second"] == 2.0 and p["remaining_seconds"] == 30.0
    del meta["timeline"]                                  # an older checkpoint: the mean
    assert progress_of(meta)["steps_per_second"] == 0.6


@pytest.mark.parametrize("meta", ['{"K": 1}', "not json", "[1, 2]"])
def test_progress_of_other_json_is_typed(meta):
    from ferl_ctrl.rl.ddpg_state import progress_of

    with pytest.raises(fc.FerlValueError, match="lock-step DDPG checkpoint"):
        progress_of(meta)


def test_training_status_walks_a_results_folder(written, tmp_path):
    from ferl_ctrl.rl import training_status

    path, _ = written
    run = tmp_path / "out" / "checkpoints" / "group"
    run.mkdir(parents=True)
    os.replace(path, run / "dr-agents0-1.ckpt")
    (run / ".tmp-abc.ckpt").write_bytes(b"half written")
    (tmp_path / "out" / "broken.ckpt").write_bytes(b"nonsense")
    status = training_status(tmp_path / "out")
    assert [r["path"] for r in status] == [
        "broken.ckpt", os.path.join("checkpoints", "group", "dr-agents0-1.ckpt")]
    assert "error" in status[0] and "broken.ckpt" in status[0]["error"]
    assert status[1]["algo"] == "dr" and status[1]["env_steps"] == [60, 60]
    with pytest.raises(fc.FerlValueError, match="existing folder"):
        training_status(tmp_path / "nowhere")
