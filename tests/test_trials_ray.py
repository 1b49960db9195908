"""Whole trials as Ray tasks (``TrialsConfig(trial_executor="ray")``): the same records as
the serial runner, each bank and trial written as its task finishes, resumable.

The default suite runs the task body and the driver with an in-process stand-in for Ray
(no cluster needed); ``test_ray_cluster_runs_whole_trials`` (marked ``ray``) uses the
running instance CI starts (``ray_address="auto"``) and skips without one (a failure under
``FERL_REQUIRE_EXTRAS=ray``).
"""

import json
import os
import sys

import pytest

from ferl_ctrl.exceptions import FerlArgument, FerlValueError
from ferl_ctrl.experiments import trials

sys.path.insert(0, os.path.dirname(__file__))
from test_trials import StandIn, _config  # noqa: E402

VARYING = ("eval_wall_time_s",)


def _records(out):
    folder = os.path.join(out, "trials")
    recs = {}
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name)) as fh:
            rec = json.load(fh)
        recs[name] = {k: v for k, v in rec.items() if k not in VARYING}
    return recs


class _Ref:
    def __init__(self, fn, args):
        self.fn, self.args = fn, args


class FakeRay:
    """The part of Ray's API the runner uses, in this process (a task runs when fetched)."""

    def __init__(self):
        self.initialised, self.tasks = False, 0

    def is_initialized(self):
        return self.initialised

    def init(self, address=None, **kw):
        self.initialised, self.address = True, address

    def remote(self, fn):
        fake = self

        class _Remote:
            @staticmethod
            def remote(*args):
                fake.tasks += 1
                return _Ref(fn, args)

        return _Remote

    def wait(self, pending, num_returns=1):
        return pending[:num_returns], pending[num_returns:]

    def get(self, ref):
        return ref.fn(*ref.args)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    stand = StandIn()
    trials.run_trials(_config(plots=False), out, progress=False, train=stand.train,
                      load=stand.load)
    return out


def test_trials_as_tasks_equal_the_serial_runner(serial, tmp_path, monkeypatch):
    fake = FakeRay()
    monkeypatch.setattr(trials, "require", lambda module, extra: fake)
    stand = StandIn()
    cfg = _config(plots=False, trial_executor="ray", ray_address="ray://nowhere:1")
    res = trials.run_trials(cfg, tmp_path, progress=False, train=stand.train, load=stand.load)
    assert fake.address == "ray://nowhere:1"
    assert fake.tasks == 4                            # three ensemble trials, the DR seeds
    assert sorted(res["trained"]) == ["pendulum-c4-s0", "pendulum-c4-s1", "pendulum-c4-s2",
                                      "pendulum-dr-s0", "pendulum-dr-s1"]
    assert _records(tmp_path) == _records(serial)
    for name in res["trained"]:                       # the banks, written by the driver
        assert os.path.isfile(tmp_path / "banks" / name / "manifest.json")
    # the checkpoints of the tasks go under this run's folder
    assert {c[3] for c in stand.calls} == {
        os.path.join(os.path.abspath(tmp_path), "checkpoints", n) for n in res["trained"]}
    # resumable: a second run finds every trial and starts no task
    again = trials.run_trials(cfg, tmp_path, progress=False, train=stand.train,
                              load=stand.load)
    assert again["trained"] == [] and fake.tasks == 4
    assert again["summary"] == res["summary"]


def test_a_finished_task_is_kept_when_a_later_one_fails(tmp_path, monkeypatch):
    fake = FakeRay()
    monkeypatch.setattr(trials, "require", lambda module, extra: fake)
    stand = StandIn()

    def train(kind, bank_dir, pcfg, *rest):
        if pcfg.agent.seed == 1:
            raise RuntimeError("worker lost")
        stand.train(kind, bank_dir, pcfg, *rest)

    cfg = _config(plots=False, trial_executor="ray", dr_seeds=())
    with pytest.raises(FerlValueError, match=r"pendulum-c4-s1.*worker lost.*rerun"):
        trials.run_trials(cfg, tmp_path, progress=False, train=train, load=stand.load)
    # the tasks before and after the failed one are written
    assert os.path.isfile(tmp_path / "trials" / "c4-s0.json")
    assert os.path.isfile(tmp_path / "trials" / "c4-s2.json")
    assert not os.path.exists(tmp_path / "trials" / "c4-s1.json")


def test_trial_executor_is_checked():
    with pytest.raises(FerlValueError, match="trial_executor.*dask"):
        _config(trial_executor="dask")
    with pytest.raises(FerlValueError, match="refine_from"):
        _config(trial_executor="ray", refine_from="somewhere")
    with pytest.raises(FerlArgument, match="ray_address"):
        _config(trial_executor="ray", ray_address=5)


@pytest.mark.ray
def test_ray_cluster_runs_whole_trials(serial, tmp_path):
    ray = pytest.importorskip("ray", reason="ray is not installed (extra 'ray')")
    address = os.environ.get("FERL_RAY_ADDRESS", "auto")
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    except ConnectionError as exc:
        pytest.skip(f"no running Ray instance at address={address!r}: {exc}")
    try:
        import ray.cloudpickle as cloudpickle

        # the stand-in trainer lives in a test module the workers cannot import: by value
        cloudpickle.register_pickle_by_value(sys.modules[StandIn.__module__])
        stand = StandIn()
        cfg = _config(plots=False, trial_executor="ray", ray_address=address)
        res = trials.run_trials(cfg, tmp_path, progress=False, train=stand.train,
                                load=stand.load)
        assert len(res["trained"]) == 5
        assert _records(tmp_path) == _records(serial)
    finally:
        ray.shutdown()


def test_publish_copies_trials_manifests_and_banks(serial, tmp_path):
    """publish_trials: the results folder gets the trial files (byte-equal), the manifests
    the summary reads and the banks; publishing again copies nothing; a differing trial
    already there is refused."""
    cfg = _config(plots=False)
    dest = tmp_path / "results"
    copied = trials.publish_trials(serial, dest, cfg)
    assert copied == ["c4-s0", "c4-s1", "c4-s2", "dr-s0", "dr-s1"]
    for name in copied:
        assert (dest / "trials" / f"{name}.json").read_bytes() == \
            (serial / "trials" / f"{name}.json").read_bytes()
    assert sorted(os.listdir(dest / "manifests")) == sorted(
        os.listdir(serial / "banks")[i] + ".json" for i in range(5))
    assert (dest / "banks" / "pendulum-c4-s1" / "manifest.json").is_file()
    with open(dest / "summary.json") as a, open(serial / "summary.json") as b:
        assert json.load(a)["sets"] == json.load(b)["sets"]
    assert trials.publish_trials(serial, dest, cfg) == []
    path = dest / "trials" / "c4-s0.json"
    path.write_text(path.read_text().replace('"seed": 0', '"seed": 0 '))
    with pytest.raises(FerlValueError, match="differs"):
        trials.publish_trials(serial, dest, cfg)
