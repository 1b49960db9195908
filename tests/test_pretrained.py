"""Shipped pretrained banks: registry, loading, round trip."""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import pretrained


def test_shipped_slung_load_banks_load_and_act():
    names = pretrained.available()
    assert {"slung-load-L0.5", "slung-load-L1.0"} <= set(names)
    for name in ("slung-load-L0.5", "slung-load-L1.0"):
        pre = pretrained.load(name)
        assert len(pre.bank) == 1 and pre.partition is None
        assert pre.manifest["task"] == "slung_load_tracking" and pre.manifest["success"]
        assert pre.bank[0].observation == "slung_load_tracking"
        assert pre.manifest["centre"]["L"] == float(name.split("L")[-1])


def test_unknown_name_lists_the_shipped_ones():
    with pytest.raises(fc.FerlValueError, match="slung-load-L0.5"):
        pretrained.load("pendulum-c1000")


def test_save_load_round_trip(tmp_path):
    space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    bank = fc.PolicyBank([fc.LinearPolicy([[100.0 + i, 50.0]], u_max=50.0) for i in range(3)])
    pretrained.save(tmp_path / "x", bank, part, {"name": "x", "task": "t"})
    pre = pretrained.load("x", path=tmp_path / "x")
    assert np.array_equal(pre.partition.centers, part.centers)
    x = np.array([[0.1, -0.2], [0.3, 0.0]])
    assert np.array_equal(pre.bank.act(x), bank.act(x))
    assert pre.manifest == {"name": "x", "task": "t"}
