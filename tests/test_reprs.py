"""Short reprs (issue 30, item 5): one to five lines with the name, K, the box, dt, source."""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import pretrained


def _short(text, *needles):
    lines = text.splitlines()
    assert 1 <= len(lines) <= 5, text
    assert len(text) < 600, text
    for needle in needles:
        assert needle in text, (needle, text)
    return lines


@pytest.fixture(scope="module")
def c10():
    return pretrained.load("pendulum-c10")


BOX = "l in [6, 8], m in [0.5, 2.5]"


def test_pretrained_repr_is_short_and_the_manifest_stays(c10):
    lines = _short(repr(c10), "'pendulum-c10'", "K = 10", BOX, "dt = 0.05 s", "shipped",
                   "pendulum-c10", ".manifest")
    assert lines[0].startswith("Pretrained('pendulum-c10')")
    assert len(repr(c10.manifest)) > 2000 and c10.manifest["algo"] == "ddpg"
    assert c10.path.endswith("pendulum-c10") and c10.dt == 0.05
    assert str(c10) == repr(c10)


@pytest.mark.parametrize("name", pretrained.available())
def test_every_shipped_bank_prints_short(name):
    pre = pretrained.load(name)
    _short(repr(pre), f"K = {len(pre.bank)}", "dt = ", "source: ")
    _short(repr(pre.bank), f"K={len(pre.bank)}")


def test_a_saved_bank_names_its_folder(tmp_path):
    space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    part = fc.fcm(space.grid(4), 2, space=space, seed=0)
    bank = fc.PolicyBank([fc.LinearPolicy([[400.0, 150.0]], u_max=50.0) for _ in range(2)])
    pretrained.save(tmp_path / "b", bank, part, {"algo": "lqr-like"})
    pre = pretrained.load("b", path=tmp_path / "b")
    _short(repr(pre), "K = 2 lqr-like policies", BOX, str(tmp_path / "b"), "dt not recorded")
    assert "shipped" not in repr(pre)


def test_bank_ensemble_and_validity_reprs(c10):
    _short(repr(c10.bank), "PolicyBank(K=10", "centres: l in [6.27, 7.73]", "ddpg")
    ens = fc.FuzzyEnsemble(c10.bank, c10.partition, dt=0.05)
    _short(repr(ens), "FuzzyEnsemble(K=10", "fusion='fcm'", BOX, "dt = 0.05 s")
    _short(repr(c10.validity), "ValidityMap(N=2000, K=10", BOX)
    # a partition without a box shows the centres' span
    part = fc.FuzzyPartition([[6.0, 1.0], [8.0, 2.0]], names=("l", "m"))
    bank = fc.PolicyBank([fc.LinearPolicy([[1.0, 0.0]]) for _ in range(2)])
    _short(repr(fc.FuzzyEnsemble(bank, part)), "K=2", "centres: l in [6, 8], m in [1, 2]")


def test_training_report_repr_is_short():
    from ferl_ctrl.models import pendulum
    from ferl_ctrl.rl import DDPGConfig

    task = pendulum.swingup_task(steps=20, success_time=0.5)
    cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    _, report = fc.train_policies(task, [[6.0, 1.0], [8.0, 2.0]], config=cfg, validation=2,
                                  retries=0, progress=False)
    lines = _short(repr(report), "TrainingReport(algo='ddpg', K=2", "l in [6, 8], m in [1, 2]",
                   "0 of 2", "env steps: 80")
    assert len(lines) == 4
    assert np.asarray(report.history, dtype=object).size       # the arrays stay attributes
