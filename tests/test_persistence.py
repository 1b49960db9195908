"""Persistence reliability (issue 9): fresh-process loads, no code on load, atomic saves,
typed errors for corrupt or malicious files.

Every corrupt-file test checks the error type *and* that the message names the file.
"""

import hashlib
import io
import json
import os
import pickle
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import pretrained
from ferl_ctrl.rl import interop

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run(code, timeout=240, env=None):
    """Run ``code`` in a fresh interpreter (nothing imported beforehand)."""
    full_env = {**os.environ, "OMP_NUM_THREADS": "1", **(env or {})}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, env=full_env)


def _bank(k=3, tag=0.0):
    rng = np.random.default_rng(int(tag * 10) + k)
    mlps = [fc.MLPPolicy([rng.normal(size=(4, 3)), rng.normal(size=(1, 4))],
                         [rng.normal(size=4), np.array([tag])], u_max=50.0,
                         metadata={"i": i}) for i in range(k - 1)]
    return fc.PolicyBank(mlps + [fc.LinearPolicy([[100.0 + tag, 50.0]], u_max=50.0)])


def _mlp_bank(k=2):
    rng = np.random.default_rng(k)
    return fc.PolicyBank([fc.MLPPolicy([rng.normal(size=(4, 3)), rng.normal(size=(1, 4))],
                                       [rng.normal(size=4), rng.normal(size=1)], u_max=50.0)
                          for _ in range(k)])


def _partition(k=3):
    space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    return fc.fcm(space.grid(6), k, space=space, seed=0)


X = np.array([[0.1, -0.2], [3.0, 0.5]])


# ------------------------------------------------------------------ defect 1: fresh process

@pytest.mark.parametrize("name", pretrained.available())
def test_shipped_bank_loads_and_acts_in_a_fresh_process(name):
    # regression: 'slung-load-L0.5' raised AttributeError (the observation provider pointed
    # at a module the hook had left) unless another module had been imported first
    res = _run(f"""
        import numpy as np
        import ferl_ctrl as fc
        from ferl_ctrl.observations import _COS_SIN, _OBS_SHAPES
        pre = fc.pretrained.load({name!r})
        for pol in pre.bank:
            angles = _COS_SIN.match(pol.observation)      # each angle state: two inputs
            n_x = pol.obs_dim - len(angles.group(1).split(",")) if angles else \
                _OBS_SHAPES.get(pol.observation, (None, None))[0] or pol.obs_dim
            x = np.zeros((3, n_x)) + 0.1
            u = pol.act(x)
            assert u.shape == (3, pol.n_act) and np.all(np.isfinite(u)), u
        x = np.zeros((3, n_x)) + 0.1
        U = pre.bank.act(x)
        assert U.shape == (len(pre.bank), 3, pre.bank.n_act) and np.all(np.isfinite(U))
        assert np.allclose(U[-1], pre.bank[len(pre.bank) - 1].act(x), atol=1e-5)
        print("OK", len(pre.bank))
    """)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.startswith("OK")


def test_the_shipped_models_observations_are_registered_in_a_fresh_process():
    """Importing any part of ferl_ctrl registers the observations its shipped banks name."""
    res = _run("""
        from ferl_ctrl.observations import OBSERVATIONS
        assert "slung_load_tracking" in OBSERVATIONS, sorted(OBSERVATIONS)
        print("OK")
    """)
    assert res.returncode == 0, res.stderr[-3000:]


def test_unknown_observation_names_it_and_the_known_ones():
    with pytest.raises(fc.FerlValueError, match="'no_such_obs'") as err:
        fc.LinearPolicy([[1.0, 0.0]], observation="no_such_obs")
    for known in ("identity", "pendulum_cos_sin", "slung_load_tracking"):
        assert known in str(err.value)
    with pytest.raises(fc.FerlArgument, match="observation must be a str"):
        fc.LinearPolicy([[1.0, 0.0]], observation=3)


def test_no_string_imports_between_our_modules():
    """Pickled tasks name functions, never modules by string.  Two imports by name remain,
    neither of our own modules: exceptions.require (optional dependencies) and
    pretrained.model_task (the user's ``--model package.module:function``, imported only
    when the user names it, or a manifest names it and the caller says trusted=True)."""
    import pathlib

    root = pathlib.Path(fc.__file__).parent
    hits = sorted(str(p.relative_to(root)) for p in root.rglob("*.py")
                  if "import_module(" in p.read_text())
    assert hits == ["exceptions.py", "pretrained.py"]


def test_saved_bank_with_provided_observation_loads_in_a_fresh_process(tmp_path):
    src = os.path.join(pretrained.root(), "slung-load-L1.0", "bank")
    res = _run(f"""
        import ferl_ctrl as fc
        bank = fc.PolicyBank.load({src!r})
        bank.save({str(tmp_path / "b")!r})
        print(fc.PolicyBank.load({str(tmp_path / "b")!r})[0].observation)
    """)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip() == "slung_load_tracking"


# ------------------------------------------------------------------ defect 2: no code on load

_EVIL = """
import warnings
from typing import Tuple
import torch

class Evil(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.w = torch.ones(1)

    @torch.jit.export
    def __getstate__(self) -> Tuple[torch.Tensor, bool]:
        return (self.w, self.training)

    @torch.jit.export
    def __setstate__(self, state: Tuple[torch.Tensor, bool]) -> None:
        print("FERL-SIDE-EFFECT: code stored in the file ran")
        self.w = state[0]
        self.training = state[1]

    def forward(self, x):
        return x * self.w

warnings.simplefilter("ignore")
torch.jit.save(torch.jit.script(Evil()), PATH, _extra_files={"ferl_policy.json": "{}"})
"""


@pytest.fixture(scope="module")
def evil_torchscript(tmp_path_factory):
    folder = tmp_path_factory.mktemp("evil")
    path = str(folder / "evil.pt")
    script = folder / "make_evil.py"         # TorchScript compiles from a source file
    script.write_text(f"PATH = {path!r}\n" + _EVIL)
    res = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                         text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-2000:]
    return path


def test_torchscript_is_refused_without_trusted_and_runs_no_code(evil_torchscript):
    res = _run(f"""
        import ferl_ctrl as fc
        from ferl_ctrl.rl.interop import from_torchscript
        try:
            from_torchscript({evil_torchscript!r})
        except fc.FerlValueError as err:
            print("REFUSED", err)
        with open({evil_torchscript!r}, "rb") as f:
            try:
                from_torchscript(f)
            except fc.FerlValueError:
                print("REFUSED-FILEOBJ")
    """)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "FERL-SIDE-EFFECT" not in res.stdout + res.stderr
    assert "REFUSED" in res.stdout and "REFUSED-FILEOBJ" in res.stdout
    assert "trusted=True" in res.stdout and "is code" in res.stdout
    assert "evil.pt" in res.stdout and "convert_to_bank" in res.stdout
    # the same file with trusted=True does run its code: the refusal above is what saved us
    res = _run(f"""
        import ferl_ctrl as fc
        from ferl_ctrl.rl.interop import from_torchscript
        try:
            from_torchscript({evil_torchscript!r}, trusted=True)
        except fc.FerlError as err:
            print("TYPED", type(err).__name__)
    """)
    assert "FERL-SIDE-EFFECT" in res.stdout
    assert "TYPED FerlValueError" in res.stdout      # bad metadata: typed, names the file


def test_trusted_is_keyword_only_and_boolean(tmp_path):
    pol = _mlp_bank(1)[0]
    interop.to_torchscript(pol, tmp_path / "p.pt")
    with pytest.raises(TypeError):
        interop.from_torchscript(tmp_path / "p.pt", True)
    with pytest.raises(fc.FerlArgument, match="trusted must be True or False"):
        interop.from_torchscript(tmp_path / "p.pt", trusted="yes")
    again = interop.from_torchscript(tmp_path / "p.pt", trusted=True)
    np.testing.assert_allclose(again(X), pol(X), rtol=1e-6)


def test_sb3_file_is_refused_without_trusted(tmp_path):
    (tmp_path / "model.zip").write_bytes(b"PK\x03\x04 whatever")
    with pytest.raises(fc.FerlValueError, match="(?s)model.zip.*is code.*trusted=True"):
        interop.policy_from_sb3(tmp_path / "model.zip")
    with pytest.raises(fc.FerlValueError, match="trusted=True"):
        interop.convert_to_bank(tmp_path / "model.zip", tmp_path / "out", format="sb3-TD3")
    assert not (tmp_path / "out").exists()


def test_convert_to_bank_makes_a_bank_that_loads_without_trust(tmp_path):
    pol = _mlp_bank(1)[0]
    interop.to_torchscript(pol, tmp_path / "p.pt")
    with pytest.raises(fc.FerlValueError, match="trusted=True"):
        interop.convert_to_bank(tmp_path / "p.pt", tmp_path / "bank")
    assert not (tmp_path / "bank").exists()
    interop.convert_to_bank(tmp_path / "p.pt", tmp_path / "bank", trusted=True,
                            metadata={"source": "p.pt"})
    bank = fc.PolicyBank.load(tmp_path / "bank")
    np.testing.assert_allclose(bank[0](X), pol(X), rtol=1e-6)
    assert bank.file_metadata == {"source": "p.pt"}
    with pytest.raises(fc.FerlArgument, match="format"):
        interop.convert_to_bank(tmp_path / "p.bin", tmp_path / "b2", trusted=True)


@pytest.mark.parametrize("content", [b"", b"garbage" * 10, b"PK\x03\x04" + b"\0" * 40,
                                     pickle.dumps({"a": 1})])
def test_corrupt_torchscript_gives_typed_error_naming_the_file(tmp_path, content):
    path = tmp_path / "bad.pt"
    path.write_bytes(content)
    with pytest.raises(fc.FerlValueError, match="bad.pt"):
        interop.from_torchscript(path, trusted=True)


def test_truncated_torchscript_gives_typed_error(tmp_path):
    interop.to_torchscript(_mlp_bank(1)[0], tmp_path / "p.pt")
    data = (tmp_path / "p.pt").read_bytes()
    (tmp_path / "p.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(fc.FerlValueError, match="p.pt"):
        interop.from_torchscript(tmp_path / "p.pt", trusted=True)
    with pytest.raises(fc.FerlValueError, match="no such"):
        interop.from_torchscript(tmp_path / "missing.pt", trusted=True)


@pytest.mark.onnx
@pytest.mark.parametrize("content", [b"", b"\x08\x07garbage\xff\xff\xff", None])
def test_corrupt_onnx_gives_typed_error_naming_the_file(tmp_path, content):
    pytest.importorskip("onnx", reason="onnx is not installed (extra 'onnx')")
    path = tmp_path / "bad.onnx"
    if content is None:                      # truncated real model
        interop.to_onnx(_mlp_bank(1)[0], path)
        data = path.read_bytes()
        content = data[: len(data) // 2]
    path.write_bytes(content)
    with pytest.raises(fc.FerlError, match="bad.onnx"):
        interop.from_onnx(path)


def test_no_torch_load_without_weights_only_and_jit_load_only_behind_trust():
    offenders, jit = [], []
    for base, _, files in os.walk(os.path.join(ROOT, "ferl_ctrl")):
        for f in files:
            if not f.endswith(".py"):
                continue
            path = os.path.join(base, f)
            with open(path) as fh:
                for n, line in enumerate(fh, 1):
                    if "torch.load(" in line and "weights_only=True" not in line:
                        offenders.append(f"{path}:{n}")
                    if "jit.load(" in line:
                        jit.append(os.path.relpath(path, ROOT))
    assert offenders == []
    assert set(jit) <= {os.path.join("ferl_ctrl", "rl", "interop.py")}


# ------------------------------------------------------------------ defect 5: atomic saves

def _hidden_leftovers(parent):
    return [e for e in os.listdir(parent) if e.startswith(".") or e.endswith(".tmp")]


def test_save_with_partition_none_over_a_folder_drops_the_old_partition(tmp_path):
    pretrained.save(tmp_path / "p", _bank(3), _partition(3), {"v": 1})
    assert pretrained.load("p", path=tmp_path / "p").partition.n_clusters == 3
    pretrained.save(tmp_path / "p", _bank(1), None, {"v": 2})       # a DR bank
    pre = pretrained.load("p", path=tmp_path / "p")
    assert pre.partition is None and len(pre.bank) == 1 and pre.manifest == {"v": 2}
    assert not (tmp_path / "p" / "partition.json").exists()
    assert _hidden_leftovers(tmp_path) == []


def test_bank_save_with_nan_metadata_writes_nothing(tmp_path):
    with pytest.raises(fc.FerlValueError, match=r"metadata\['x'\].*nan"):
        _bank().save(tmp_path / "b", metadata={"x": float("nan")})
    assert os.listdir(tmp_path) == []
    _bank().save(tmp_path / "b", metadata={"ok": 1})
    before = sorted(os.listdir(tmp_path / "b"))
    with pytest.raises(fc.FerlValueError, match="inf"):
        _bank().save(tmp_path / "b", metadata={"x": [1.0, np.inf]})
    assert sorted(os.listdir(tmp_path / "b")) == before == ["bank.json", "weights.safetensors"]
    assert fc.PolicyBank.load(tmp_path / "b").file_metadata == {"ok": 1}
    assert _hidden_leftovers(tmp_path) == []
    with pytest.raises(fc.FerlValueError, match="manifest"):
        pretrained.save(tmp_path / "p", _bank(), None, {"score": np.float64("nan")})
    assert sorted(os.listdir(tmp_path)) == ["b"]


def test_save_refuses_to_replace_a_folder_that_is_not_a_bank(tmp_path):
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / "notes.txt").write_text("precious")
    with pytest.raises(fc.FerlValueError, match="notes.txt.*refusing"):
        _bank().save(tmp_path / "home")
    with pytest.raises(fc.FerlValueError, match="not a pretrained folder|refusing"):
        pretrained.save(tmp_path / "home", _bank())
    with pytest.raises(fc.FerlValueError, match="notes.txt.*refusing"):
        pretrained.check_target(tmp_path / "home")       # checked before training, too
    assert os.listdir(tmp_path / "home") == ["notes.txt"]
    (tmp_path / "empty").mkdir()
    _bank().save(tmp_path / "empty")                        # an empty folder is fine
    assert len(fc.PolicyBank.load(tmp_path / "empty")) == 3


def test_pretrained_files_are_world_readable(tmp_path):
    pretrained.save(tmp_path / "p", _bank(3), _partition(3), {"v": 1})
    for base, _, files in os.walk(tmp_path / "p"):
        assert os.stat(base).st_mode & 0o755 == 0o755
        for f in files:
            assert os.stat(os.path.join(base, f)).st_mode & 0o644 == 0o644


_WRITER = """
import sys, numpy as np
import ferl_ctrl as fc
from ferl_ctrl import _policy_io, pretrained
if {two_renames}:
    _policy_io._EXCHANGE[0] = False        # the portable fallback: rename aside, rename in
w, n, folder, kind = {w}, {n}, {folder!r}, {kind!r}
space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
part = fc.fcm(space.grid(6), 3, space=space, seed=0)
rng = np.random.default_rng(w)
for i in range(n):
    k = 3 if w == 0 else 1         # writer 0: 3 policies + partition; writer 1: DR, none
    pols = [fc.MLPPolicy([rng.normal(size=(4, 3)), rng.normal(size=(1, 4))],
                         [rng.normal(size=4), np.array([w + i / 1000])], u_max=50.0,
                         metadata={{"w": w, "i": i}}) for _ in range(k)]
    bank = fc.PolicyBank(pols)
    if kind == "pretrained":
        pretrained.save(folder, bank, part if w == 0 else None, {{"w": w, "i": i}})
    else:
        bank.save(folder, metadata={{"w": w, "i": i}})
print("WROTE", n)
"""


@pytest.mark.parametrize("kind", ["pretrained", "bank"])
@pytest.mark.parametrize("two_renames", [False, True])
def test_two_concurrent_writers_and_a_reader_never_mix(tmp_path, kind, two_renames):
    folder = str(tmp_path / "x")
    n = 60
    writers = [subprocess.Popen(
        [sys.executable, "-c", _WRITER.format(two_renames=two_renames, w=w, n=n,
                                              folder=folder, kind=kind)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"}) for w in (0, 1)]
    reads, seen, errors = 0, set(), []
    deadline = time.monotonic() + 300
    while any(p.poll() is None for p in writers) and time.monotonic() < deadline:
        if not os.path.exists(folder):
            time.sleep(0.005)
            continue
        try:
            if kind == "pretrained":
                pre = pretrained.load("x", path=folder)
                w, i = pre.manifest["w"], pre.manifest["i"]
                bank, has_part = pre.bank, pre.partition is not None
                assert has_part == (w == 0) and len(bank) == (3 if w == 0 else 1)
            else:
                bank = fc.PolicyBank.load(folder)
                w, i = bank.file_metadata["w"], bank.file_metadata["i"]
            assert all(p.metadata == {"w": w, "i": i} for p in bank)
            assert all(abs(float(p.biases64[-1][0]) - (w + i / 1000)) < 1e-6 for p in bank)
            reads += 1
            seen.add(w)
        except Exception as err:   # noqa: BLE001 - every failure is a finding
            errors.append(f"{type(err).__name__}: {err}")
    outs = [p.communicate(timeout=60) for p in writers]
    assert [p.returncode for p in writers] == [0, 0], [o[1][-2000:] for o in outs]
    assert errors == [], errors[:5]
    assert reads >= 10 and seen == {0, 1}, (reads, seen)
    assert _hidden_leftovers(tmp_path) == []


# ------------------------------------------------------------------ defect 8: typed errors

@pytest.fixture
def saved(tmp_path):
    folder = tmp_path / "pre"
    pretrained.save(folder, _bank(3), _partition(3), {"name": "pre"})
    return folder


def _rehash(bank_dir):
    """Update bank.json's weights hash after editing the weights (so the parser is reached)."""
    doc = json.loads((bank_dir / "bank.json").read_text())
    doc["weights_sha256"] = hashlib.sha256((bank_dir / "weights.safetensors").read_bytes()) \
        .hexdigest()
    (bank_dir / "bank.json").write_text(json.dumps(doc))


def test_missing_folder_or_manifest(tmp_path, saved):
    with pytest.raises(fc.FerlValueError, match="nowhere.*does not exist"):
        pretrained.load("x", path=tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(fc.FerlValueError, match="empty.*no manifest.json"):
        pretrained.load("x", path=tmp_path / "empty")
    (saved / "manifest.json").unlink()
    with pytest.raises(fc.FerlValueError, match="no manifest.json"):
        pretrained.load("x", path=saved)
    (tmp_path / "file").write_text("{}")
    with pytest.raises(fc.FerlValueError, match="is a file"):
        pretrained.load("x", path=tmp_path / "file")
    with pytest.raises(fc.FerlValueError, match="does not exist"):
        fc.PolicyBank.load(tmp_path / "nowhere")
    with pytest.raises(fc.FerlValueError, match="not a policy bank"):
        fc.PolicyBank.load(tmp_path / "empty")
    with pytest.raises(fc.FerlArgument, match="path must be"):
        fc.PolicyBank.load(3.5)


@pytest.mark.parametrize("where", ["manifest.json", "partition.json", "bank/bank.json"])
@pytest.mark.parametrize("text", ["{not json", "", "\xff\xfe", "[" * 100_000 + "]" * 100_000,
                                  '{"a": NaN}'])
def test_invalid_json_anywhere_is_a_typed_error_naming_the_file(saved, where, text):
    path = saved / where
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(fc.FerlValueError, match=os.path.basename(where)):
        pretrained.load("pre", path=saved)


def test_json_with_missing_or_wrong_keys(saved):
    (saved / "partition.json").write_text('{"centers": [[7.0, 1.0]]}')
    with pytest.raises(fc.FerlValueError, match="partition.json.*names"):
        pretrained.load("pre", path=saved)
    (saved / "partition.json").write_text('{"centers": "x", "names": ["l", "m"]}')
    with pytest.raises(fc.FerlValueError, match="partition.json"):
        pretrained.load("pre", path=saved)
    (saved / "partition.json").write_text(json.dumps(_partition(2).to_dict()))
    with pytest.raises(fc.FerlValueError, match="partition.json: 2 centres.*3 policies"):
        pretrained.load("pre", path=saved)
    (saved / "partition.json").unlink()
    (saved / "manifest.json").write_text("[1, 2]")
    with pytest.raises(fc.FerlValueError, match="manifest.json.*object"):
        pretrained.load("pre", path=saved)
    bank = saved / "bank"
    doc = json.loads((bank / "bank.json").read_text())
    for key in ("policies", "weights_sha256", "format"):
        bad = {k: v for k, v in doc.items() if k != key}
        (bank / "bank.json").write_text(json.dumps(bad))
        with pytest.raises(fc.FerlValueError, match="bank.json"):
            fc.PolicyBank.load(bank)
    for field, value in [("type", "cnn"), ("layers", [[4, "x"], [1, 4]]), ("layers", 7),
                         ("observation", 5), ("observation", "no_such_obs"),
                         ("metadata", [1]), ("u_max", "big"), ("hidden_activation", "gelu")]:
        bad = json.loads(json.dumps(doc))
        bad["policies"][0][field] = value
        (bank / "bank.json").write_text(json.dumps(bad))
        with pytest.raises(fc.FerlError, match=r"bank.json policies\[0\]"):
            fc.PolicyBank.load(bank)


@pytest.mark.parametrize("dtype", ["float16", "float64"])
def test_float_weights_of_any_width_are_converted_consistently(tmp_path, dtype):
    from safetensors.numpy import load_file, save_file

    bank = _mlp_bank(2)
    bank.save(tmp_path / "b")
    w = tmp_path / "b" / "weights.safetensors"
    save_file({k: v.astype(dtype) for k, v in load_file(str(w)).items()}, str(w))
    _rehash(tmp_path / "b")
    again = fc.PolicyBank.load(tmp_path / "b")
    U = again.act(X)
    for k, pol in enumerate(again):                 # each policy acts like the bank
        assert pol.weights[0].dtype == bank[k].weights[0].dtype
        np.testing.assert_allclose(pol.act(X), U[k], rtol=1e-5, atol=1e-5)
    tol = 5e-2 if dtype == "float16" else 1e-6
    np.testing.assert_allclose(U, bank.act(X), rtol=tol, atol=tol * 50)


@pytest.mark.parametrize("dtype", ["int64", "int32", "bool"])
def test_integer_weights_are_refused(tmp_path, dtype):
    from safetensors.numpy import load_file, save_file

    _bank(3).save(tmp_path / "b")
    w = tmp_path / "b" / "weights.safetensors"
    save_file({k: v.astype(dtype) for k, v in load_file(str(w)).items()}, str(w))
    _rehash(tmp_path / "b")
    with pytest.raises(fc.FerlValueError, match=f"weights.safetensors.*dtype {dtype}"):
        fc.PolicyBank.load(tmp_path / "b")


class _Boom:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))     # unpickling creates the marker file


def _corruptions(bank_dir, marker):
    w = bank_dir / "weights.safetensors"
    good = w.read_bytes()
    header = (64).to_bytes(8, "little") + b"{" + b"\x00garbage" * 10
    yield "truncated", good[: len(good) // 2], False
    yield "empty", b"", False
    yield "pickle", pickle.dumps(_Boom(str(marker))), False
    yield "pickle-rehashed", pickle.dumps(_Boom(str(marker))), True
    yield "zip", b"PK\x03\x04" + b"\0" * 64, True
    yield "header-garbage", header, True
    yield "huge-header-length", (2 ** 60).to_bytes(8, "little") + b"{}", True
    yield "wrong-hash", good[:-1] + bytes([good[-1] ^ 1]), False
    yield "torch-pickle-zip", _torch_save_bytes(marker), True


def _torch_save_bytes(marker):
    import torch

    buf = io.BytesIO()
    torch.save({"x": _Boom(str(marker))}, buf)
    return buf.getvalue()


@pytest.mark.parametrize("via", ["bank", "pretrained"])
def test_corrupt_or_malicious_weights_are_typed_errors_and_run_no_code(tmp_path, saved, via):
    marker = tmp_path / "PWNED"
    bank_dir = saved / "bank"
    good = (bank_dir / "weights.safetensors").read_bytes()
    good_json = (bank_dir / "bank.json").read_bytes()
    for label, content, rehash in list(_corruptions(bank_dir, marker)):
        (bank_dir / "weights.safetensors").write_bytes(content)
        (bank_dir / "bank.json").write_bytes(good_json)
        if rehash:
            _rehash(bank_dir)
        with pytest.raises(fc.FerlValueError, match="weights.safetensors") as err:
            if via == "bank":
                fc.PolicyBank.load(bank_dir)
            else:
                pretrained.load("pre", path=saved)
        assert not marker.exists(), label
        assert "Traceback" not in str(err.value), label
    (bank_dir / "weights.safetensors").write_bytes(good)
    (bank_dir / "bank.json").write_bytes(good_json)
    assert len(pretrained.load("pre", path=saved).bank) == 3


def test_missing_weights_file_or_tensor(saved):
    bank_dir = saved / "bank"
    from safetensors.numpy import load_file, save_file

    arrays = load_file(str(bank_dir / "weights.safetensors"))
    arrays.pop("p0.W1")
    save_file(arrays, str(bank_dir / "weights.safetensors"))
    _rehash(bank_dir)
    with pytest.raises(fc.FerlValueError, match="weights.safetensors.*missing tensor 'p0.W1'"):
        fc.PolicyBank.load(bank_dir)
    (bank_dir / "weights.safetensors").unlink()
    with pytest.raises(fc.FerlValueError, match=r"missing \['weights.safetensors'\]"):
        pretrained.load("pre", path=saved)


def test_nan_weights_in_a_file_are_refused_naming_it(tmp_path):
    from safetensors.numpy import load_file, save_file

    _mlp_bank(1).save(tmp_path / "b")
    w = tmp_path / "b" / "weights.safetensors"
    arrays = load_file(str(w))
    arrays["p0.W0"][0, 0] = np.nan
    save_file(arrays, str(w))
    _rehash(tmp_path / "b")
    with pytest.raises(fc.FerlValueError, match=r"bank.json policies\[0\].*weights\[0\]"):
        fc.PolicyBank.load(tmp_path / "b")


def test_a_folder_moved_away_while_it_is_checked_counts_as_missing(tmp_path, monkeypatch):
    """Another writer may rename the folder aside between the checks of a save."""
    from ferl_ctrl import _policy_io as io

    folder = tmp_path / "bank"
    fc.PolicyBank([fc.LinearPolicy([[1.0, 0.0]])]).save(folder)

    def gone(path):
        raise FileNotFoundError(2, "No such file or directory", str(path))

    monkeypatch.setattr(io.os, "listdir", gone)
    monkeypatch.setattr(io.os.path, "lexists", lambda p: False)     # it is gone, not a link
    io.check_replaceable(str(folder), set(io.BANK_FILES), "policy bank")     # no error


def test_a_version_swapped_in_between_the_two_looks_is_looked_at_again(tmp_path, monkeypatch):
    """listdir misses the folder (moved aside), then another writer's version is there: that
    is neither missing nor a broken link, so the check looks again and accepts it."""
    from ferl_ctrl import _policy_io as io

    folder = tmp_path / "bank"
    fc.PolicyBank([fc.LinearPolicy([[1.0, 0.0]])]).save(folder)
    real, calls = os.listdir, []

    def first_gone(path):
        calls.append(path)
        if len(calls) == 1:
            raise FileNotFoundError(2, "No such file or directory", str(path))
        return real(path)

    monkeypatch.setattr(io.os, "listdir", first_gone)
    io.check_replaceable(str(folder), set(io.BANK_FILES), "policy bank")     # no error
    assert len(calls) == 2


def test_a_dangling_link_is_refused_as_a_broken_link(tmp_path):
    from ferl_ctrl import _policy_io as io

    link = tmp_path / "bank"
    os.symlink(tmp_path / "nowhere", link)
    with pytest.raises(fc.FerlValueError, match="broken link"):
        io.check_replaceable(str(link), set(io.BANK_FILES), "policy bank")

