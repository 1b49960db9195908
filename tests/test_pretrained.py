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
        assert pre.manifest["center"]["L"] == float(name.split("L")[-1])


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


@pytest.mark.parametrize("name, k", [("pendulum-c10", 10), ("pendulum-c30", 30)])
def test_shipped_pendulum_bank_matches_its_partition(name, k):
    if name not in pretrained.available():
        pytest.skip(f"{name} not shipped")
    pre = pretrained.load(name)
    assert len(pre.bank) == pre.partition.n_clusters == k
    assert pre.partition.names == ("l", "m")
    for pol, centre in zip(pre.bank, pre.partition.centers):
        assert pol.observation == "pendulum_cos_sin"
        got = [pol.metadata["center"][n] for n in ("l", "m")]
        assert np.allclose(got, centre)
    # every centre's kept policy swings up its centre (after a retry round, if it took one)
    per = pre.manifest.get("per_center")
    if per is not None:
        assert all(rec["center_success"] for rec in per)
    else:
        assert all(any(s) for s in pre.manifest["success"])
    # the bank acts on plant states, batched: (K, N, 1) bounded by the torque limit
    a = pre.bank.act(np.array([[np.pi, 0.0], [0.1, -0.3]]))
    assert a.shape == (k, 2, 1) and np.all(np.abs(a) <= 50.0)


def test_weights_whose_header_length_starts_with_byte_0x80_load(tmp_path):
    """A safetensors header of length 128 + 256 n begins with the byte a pickle begins with
    (0x80); it must load, not be refused as a pickle (a shipped bank once had one)."""
    import hashlib
    import json
    import os

    bank = fc.PolicyBank([fc.LinearPolicy([[100.0, 50.0]], u_max=50.0),
                          fc.LinearPolicy([[80.0, 40.0]], u_max=50.0)])
    bank.save(tmp_path / "b")
    wpath, jpath = tmp_path / "b" / "weights.safetensors", tmp_path / "b" / "bank.json"
    data = wpath.read_bytes()
    n = int.from_bytes(data[:8], "little")
    pad = (0x80 - n) % 256                         # spaces may pad a safetensors header
    padded = (n + pad).to_bytes(8, "little") + data[8:8 + n] + b" " * pad + data[8 + n:]
    assert padded[0] == 0x80
    wpath.write_bytes(padded)
    doc = json.loads(jpath.read_text())
    doc["weights_sha256"] = hashlib.sha256(padded).hexdigest()
    jpath.write_text(json.dumps(doc))
    back = fc.PolicyBank.load(os.fspath(tmp_path / "b"))
    x = np.array([[0.1, -0.2]])
    assert np.array_equal(back.act(x), bank.act(x))
    wpath.write_bytes(b"\x80\x04\x95" + b"\x00" * 16)   # a real pickle stays refused
    doc["weights_sha256"] = hashlib.sha256(wpath.read_bytes()).hexdigest()
    jpath.write_text(json.dumps(doc))
    with pytest.raises(fc.FerlValueError, match="pickle"):
        fc.PolicyBank.load(os.fspath(tmp_path / "b"))
