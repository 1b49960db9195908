"""The file layer (issue 27): saves never damage another folder, loads stay inside what
they were given, and every file error is typed.

Links, link loops, folders and FIFOs in a file's place, /dev/zero, huge (sparse) files,
permissions, bad encodings, truncated JSON, malformed validity maps, checkpoints missing
a tensor, leftovers of killed writers, the CLI's limits and the physics guards.  Every
case asserts a :class:`ferl_ctrl.FerlError` that is also a ``ValueError`` / ``TypeError``
and whose message names the file (or option), and, for the writers, that nothing outside
the given path changed.  Each test builds its own folders under ``tmp_path``.
"""

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

import ferl_ctrl as fc
from ferl_ctrl import pretrained, safeio
from ferl_ctrl.cli import main
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, LockstepDDPG
from ferl_ctrl.rl import checkpoint as ckpt

ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False
needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo")
not_root = pytest.mark.skipif(ROOT, reason="root ignores permission bits")


# --- shared builders -------------------------------------------------------------------

def _space():
    return fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


def _bank(k=3, gain=400.0):
    return fc.PolicyBank([fc.LinearPolicy([[gain + i, 150.0]], u_max=50.0) for i in range(k)])


def _part(k=3):
    return fc.fcm(_space().grid(4), k, space=_space(), seed=0)


def _vmap(k=3):
    plants = _space().sample(12, seed=np.random.SeedSequence(3))
    offsets = np.linspace(0.0, 0.3, 12 * k).reshape(12, k)
    return fc.ValidityMap(plants, offsets, _space(), k=2)


def _save(folder, k=3, note="mine"):
    pretrained.save(folder, _bank(k), _part(k), {"note": note}, validity=_vmap(k))
    return folder


@pytest.fixture()
def folder(tmp_path):
    return _save(tmp_path / "p")


@contextlib.contextmanager
def no_hang(seconds=20):
    """Fail (instead of hanging the suite) if the block blocks."""
    def boom(*_):
        raise TimeoutError("the call blocked")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _typed(call, *names, exc=ValueError):
    """``call()`` raises a typed FerlError that is ``exc`` and names every ``names``."""
    with no_hang(), pytest.raises(fc.FerlError) as info:
        call()
    assert isinstance(info.value, exc), (type(info.value).__mro__, info.value)
    for name in names:
        assert str(name) in str(info.value), (name, str(info.value))
    return str(info.value)


def _load(folder):
    return pretrained.load("p", path=folder)


def _tree(path):
    """Everything below ``path`` (names, kinds, bytes), to show that nothing changed."""
    out = {}
    for base, dirs, files in os.walk(path):
        for d in dirs:
            out[os.path.relpath(os.path.join(base, d), path)] = "dir"
        for f in files:
            p = os.path.join(base, f)
            out[os.path.relpath(p, path)] = ("link", os.readlink(p)) if os.path.islink(p) \
                else open(p, "rb").read()
    return out


# --- 1. writers: a symlink target is refused, the target stays intact ------------------

@pytest.mark.parametrize("kind", ["pretrained", "bank", "check_target"])
def test_a_save_through_a_symlink_is_refused_and_the_target_survives(tmp_path, kind):
    target = _save(tmp_path / "target", note="target")
    before = _tree(target)
    link = tmp_path / "link"
    os.symlink(target, link)
    call = {"pretrained": lambda: pretrained.save(link, _bank(), _part(), {"note": "new"}),
            "bank": lambda: _bank().save(link),
            "check_target": lambda: pretrained.check_target(link)}[kind]
    msg = _typed(call, str(link), "symbolic link")
    assert "never written through" in msg
    assert os.path.islink(link) and _tree(target) == before
    assert _load(target).manifest == {"note": "target"}


def test_a_bank_save_through_a_symlink_to_a_bank_keeps_that_bank(tmp_path):
    real = tmp_path / "real"
    _bank(2).save(real)
    before = _tree(real)
    os.symlink(real, tmp_path / "alias")
    _typed(lambda: _bank(3).save(tmp_path / "alias"), "alias")
    assert _tree(real) == before and len(fc.PolicyBank.load(real)) == 2


def test_a_dangling_link_target_is_refused(tmp_path):
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    _typed(lambda: pretrained.save(tmp_path / "dangling", _bank(), _part()), "broken link")
    assert not os.path.exists(tmp_path / "nowhere")


def test_old_version_links_are_removed_not_followed(tmp_path):
    """The old version held links to files of another folder: only the links go."""
    other = _save(tmp_path / "other", note="other")
    before = _tree(other)
    mine = _save(tmp_path / "mine")
    for name in ("manifest.json", "validity.json"):
        os.unlink(mine / name)
        os.symlink(other / name, mine / name)
    (mine / "bank").rename(tmp_path / "old-bank")
    os.symlink(other / "bank", mine / "bank")
    pretrained.save(mine, _bank(), _part(), {"note": "again"})
    assert _tree(other) == before and _load(other).manifest == {"note": "other"}
    assert _load(mine).manifest == {"note": "again"} and not os.path.islink(mine / "bank")


def test_discard_of_a_swapped_in_link_unlinks_only_the_link(tmp_path):
    """A concurrent process replaced the target by a link just before the swap."""
    other = _save(tmp_path / "other")
    before = _tree(other)
    os.symlink(other, tmp_path / "swapped")
    safeio.discard(str(tmp_path / "swapped"), "manifest.json")
    assert not os.path.lexists(tmp_path / "swapped") and _tree(other) == before


def test_a_file_write_through_a_symlink_is_refused(tmp_path):
    (tmp_path / "precious.json").write_text("{}")
    os.symlink(tmp_path / "precious.json", tmp_path / "out.json")
    _typed(lambda: safeio.write_file(tmp_path / "out.json", "{\"x\": 1}", "summary"), "out.json",
           "symbolic link")
    assert (tmp_path / "precious.json").read_text() == "{}"


def test_a_file_write_onto_a_folder_is_refused(tmp_path):
    (tmp_path / "out.json").mkdir()
    _typed(lambda: safeio.write_file(tmp_path / "out.json", "{}", "summary"), "out.json",
           "folder")


def test_a_save_into_a_file_place_is_refused(tmp_path):
    (tmp_path / "afile").write_text("x")
    _typed(lambda: pretrained.save(tmp_path / "afile" / "p", _bank(), _part()), "afile")
    assert (tmp_path / "afile").read_text() == "x"


@not_root
def test_a_save_into_a_read_only_folder_is_typed(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _typed(lambda: pretrained.save(ro / "p", _bank(), _part()), "ro")
    finally:
        ro.chmod(0o755)


# --- 1b. leftovers of killed writers ---------------------------------------------------

def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


@pytest.mark.parametrize("kind", ["pretrained", "bank"])
def test_a_dead_writers_temporary_folder_is_removed_by_the_next_save(tmp_path, kind):
    stale = tmp_path / f".x.tmp-{_dead_pid()}-0123abcd"
    stale.mkdir()
    (stale / "manifest.json").write_text("{}")
    other = tmp_path / f".y.tmp-{_dead_pid()}-0123abcd"       # another name: not ours
    other.mkdir()
    if kind == "pretrained":
        pretrained.save(tmp_path / "x", _bank(), _part())
    else:
        _bank().save(tmp_path / "x")
    assert not stale.exists() and other.exists()


def test_a_live_writers_recent_temporary_folder_is_kept(tmp_path):
    live = tmp_path / f".x.tmp-{os.getppid()}-0123abcd"
    live.mkdir()
    _bank().save(tmp_path / "x")
    assert live.exists()


def test_an_old_temporary_folder_is_removed_even_if_its_pid_lives(tmp_path):
    old = tmp_path / f".x.old-{os.getppid()}-0123abcd"
    old.mkdir()
    t = time.time() - 2 * safeio.STALE_SECONDS
    os.utime(old, (t, t))
    _bank().save(tmp_path / "x")
    assert not old.exists()


def test_a_link_named_like_a_leftover_is_neither_followed_nor_removed(tmp_path):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep").write_text("k")
    os.symlink(victim, tmp_path / f".x.tmp-{_dead_pid()}-0123abcd")
    _bank().save(tmp_path / "x")
    assert (victim / "keep").read_text() == "k"


def test_a_killed_writer_leaves_a_folder_the_next_save_removes(tmp_path):
    code = ("import os, ferl_ctrl as fc\n"
            "from ferl_ctrl import safeio\n"
            "def write(tmp):\n"
            "    open(os.path.join(tmp, 'bank.json'), 'w').write('{}')\n"
            "    os._exit(9)\n"
            f"safeio.write_folder({str(tmp_path / 'x')!r}, write, 'bank.json')\n")
    subprocess.run([sys.executable, "-c", code], env={**os.environ, "OMP_NUM_THREADS": "1"},
                   check=False)
    assert [e for e in os.listdir(tmp_path) if e.startswith(".x.tmp-")]
    _bank().save(tmp_path / "x")
    assert not [e for e in os.listdir(tmp_path) if e.startswith(".x.")]


def test_checkpoint_leftovers_of_dead_writers_are_removed(tmp_path):
    (tmp_path / f".run.ckpt.tmp-{_dead_pid()}-0123abcd").write_bytes(b"partial")
    legacy = tmp_path / ".tmp-abcd1234.ckpt"
    legacy.write_bytes(b"partial")
    t = time.time() - 2 * safeio.STALE_SECONDS
    os.utime(legacy, (t, t))
    ckpt.save(tmp_path / "run.ckpt", ({"w": torch.ones(2)}, "{}"))
    assert sorted(os.listdir(tmp_path)) == ["run.ckpt"]


# --- 2. readers: inside the folder, regular files, capped ------------------------------

def _json_elsewhere(tmp_path):
    path = tmp_path / "elsewhere.json"
    path.write_text(json.dumps({"stolen": True}))
    return path


@pytest.mark.parametrize("name", ["manifest.json", "partition.json", "validity.json",
                                  "bank/bank.json", "bank/weights.safetensors"])
def test_a_link_out_of_the_folder_is_refused(folder, tmp_path, name):
    outside = tmp_path / "outside"
    outside.write_bytes((folder / name).read_bytes())
    os.unlink(folder / name)
    os.symlink(outside, folder / name)
    _typed(lambda: _load(folder), name, "outside")


def test_a_manifest_linked_to_any_json_is_not_returned(folder, tmp_path):
    os.unlink(folder / "manifest.json")
    os.symlink(_json_elsewhere(tmp_path), folder / "manifest.json")
    _typed(lambda: _load(folder), "manifest.json", "outside")


def test_a_bank_folder_linked_elsewhere_is_refused(folder, tmp_path):
    _bank(3, gain=1.0).save(tmp_path / "foreign")
    (folder / "bank").rename(tmp_path / "mine")
    os.symlink(tmp_path / "foreign", folder / "bank")
    _typed(lambda: _load(folder), "bank", "outside")


def test_a_relative_link_climbing_out_is_refused(folder, tmp_path):
    _json_elsewhere(tmp_path)
    os.unlink(folder / "manifest.json")
    os.symlink("../elsewhere.json", folder / "manifest.json")
    _typed(lambda: _load(folder), "manifest.json", "outside")


def test_links_that_stay_inside_are_followed(folder):
    (folder / "manifest.json").rename(folder / "bank" / "m.json")
    os.symlink("bank/m.json", folder / "manifest.json")
    os.rename(folder / "partition.json", folder / "p.json")
    os.symlink(os.path.realpath(folder / "p.json"), folder / "partition.json")   # absolute
    pre = _load(folder)
    assert pre.manifest == {"note": "mine"} and pre.partition.n_clusters == 3


def test_the_folder_given_may_itself_be_a_link(folder, tmp_path):
    os.symlink(folder, tmp_path / "alias")
    assert pretrained.load("alias", path=tmp_path / "alias").manifest == {"note": "mine"}
    os.symlink(folder / "bank", tmp_path / "bank-alias")
    assert len(fc.PolicyBank.load(tmp_path / "bank-alias")) == 3


def test_dev_zero_behind_a_link_is_refused_at_once(folder):
    os.unlink(folder / "validity.json")
    os.symlink("/dev/zero", folder / "validity.json")
    _typed(lambda: _load(folder), "validity.json", "outside")


@pytest.mark.parametrize("loop", ["self", "pair", "dir"])
def test_link_loops_are_typed(folder, loop):
    os.unlink(folder / "manifest.json")
    if loop == "self":
        os.symlink("manifest.json", folder / "manifest.json")
    elif loop == "pair":
        os.symlink("a.json", folder / "manifest.json")
        os.symlink("manifest.json", folder / "a.json")
    else:
        os.symlink("loop/manifest.json", folder / "manifest.json")
        os.symlink(".", folder / "loop")
    _typed(lambda: _load(folder), "manifest.json", "loop")


def test_a_bank_path_that_is_a_link_loop_is_typed(tmp_path):
    os.symlink(tmp_path / "b", tmp_path / "a")
    os.symlink(tmp_path / "a", tmp_path / "b")
    _typed(lambda: fc.PolicyBank.load(tmp_path / "a"), "a")


@pytest.mark.parametrize("name", ["manifest.json", "validity.json", "partition.json",
                                  "bank/bank.json", "bank/weights.safetensors"])
def test_a_folder_in_a_files_place_is_typed(folder, name):
    os.unlink(folder / name)
    os.mkdir(folder / name)
    _typed(lambda: _load(folder), name, "folder")


def test_a_file_in_the_bank_folders_place_is_typed(folder):
    import shutil

    shutil.rmtree(folder / "bank")
    (folder / "bank").write_text("not a folder")
    _typed(lambda: _load(folder), "bank", "not a folder")


@needs_fifo
@pytest.mark.parametrize("name", ["manifest.json", "validity.json", "partition.json",
                                  "bank/bank.json", "bank/weights.safetensors"])
def test_a_fifo_never_blocks(folder, name):
    os.unlink(folder / name)
    os.mkfifo(folder / name)
    _typed(lambda: _load(folder), name, "FIFO")


@needs_fifo
def test_a_fifo_in_a_bank_never_blocks(tmp_path):
    _bank().save(tmp_path / "b")
    os.unlink(tmp_path / "b" / "weights.safetensors")
    os.mkfifo(tmp_path / "b" / "weights.safetensors")
    _typed(lambda: fc.PolicyBank.load(tmp_path / "b"), "weights.safetensors", "FIFO")


@needs_fifo
def test_a_fifo_given_as_the_bank_folder_is_typed(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    _typed(lambda: fc.PolicyBank.load(tmp_path / "fifo"), "fifo")


@pytest.mark.skipif(not ROOT or not hasattr(os, "mknod"), reason="mknod needs root")
def test_a_device_node_in_a_files_place_is_refused(folder):
    os.unlink(folder / "validity.json")
    os.mknod(folder / "validity.json", 0o600 | __import__("stat").S_IFCHR, os.makedev(1, 5))
    _typed(lambda: _load(folder), "validity.json", "character device")


@needs_fifo
def test_a_link_inside_to_a_fifo_inside_is_refused_as_a_fifo(folder):
    os.mkfifo(folder / "pipe")
    os.unlink(folder / "manifest.json")
    os.symlink("pipe", folder / "manifest.json")
    _typed(lambda: _load(folder), "manifest.json", "FIFO")


@pytest.mark.parametrize("value", ["1e999", "-1e999"])
def test_an_overflowing_offset_in_a_validity_map_is_refused(folder, value):
    text = (folder / "validity.json").read_text()
    doc = json.loads(text)
    doc["offsets"][0][0] = 12345.678
    text = json.dumps(doc).replace("12345.678", value)
    (folder / "validity.json").write_text(text)
    _typed(lambda: _load(folder), "validity.json", "overflows")


def test_a_socket_in_a_files_place_is_typed(folder):
    path = folder / "manifest.json"
    os.unlink(path)
    if len(os.fsencode(path)) > 100:
        pytest.skip("socket path too long")
    with socket.socket(socket.AF_UNIX) as s:
        s.bind(str(path))
        _typed(lambda: _load(folder), "manifest.json")


@pytest.mark.parametrize("name, cap", [("manifest.json", safeio.JSON_CAP),
                                       ("validity.json", safeio.VALIDITY_CAP),
                                       ("partition.json", safeio.JSON_CAP),
                                       ("bank/bank.json", safeio.JSON_CAP)])
def test_a_huge_sparse_file_is_refused_by_its_size(folder, name, cap):
    with open(folder / name, "r+b") as fh:
        fh.truncate(cap + 1)                      # sparse: nothing is written or read
    msg = _typed(lambda: _load(folder), name, str(cap + 1))
    assert "bytes" in msg


def test_huge_weights_are_refused_by_their_size(tmp_path, monkeypatch):
    _bank().save(tmp_path / "b")
    monkeypatch.setitem(fc._policy_io.BANK_CAPS, "weights.safetensors", 100)
    _typed(lambda: fc.PolicyBank.load(tmp_path / "b"), "weights.safetensors", "100 bytes")


@not_root
@pytest.mark.parametrize("name", ["manifest.json", "bank/weights.safetensors"])
def test_an_unreadable_file_is_typed(folder, name):
    os.chmod(folder / name, 0)
    try:
        _typed(lambda: _load(folder), name, "permission denied")
    finally:
        os.chmod(folder / name, 0o644)


@not_root
def test_an_unreadable_bank_folder_is_typed(folder):
    os.chmod(folder / "bank", 0)
    try:
        _typed(lambda: _load(folder), "bank")
    finally:
        os.chmod(folder / "bank", 0o755)


@pytest.mark.parametrize("name, errno_", [("manifest.json", "EACCES"),
                                           ("weights.safetensors", "EACCES"),
                                           ("validity.json", "EIO")])
def test_an_os_error_on_open_is_typed_even_as_root(folder, monkeypatch, name, errno_):
    """Permission bits do not stop root: the refusal is simulated at the system call."""
    import errno

    real = os.open

    def refusing(path, flags, *args, **kw):
        if os.path.basename(os.fsdecode(path)) == name:
            code = getattr(errno, errno_)
            raise OSError(code, os.strerror(code), path)
        return real(path, flags, *args, **kw)

    monkeypatch.setattr(safeio.os, "open", refusing)
    msg = _typed(lambda: _load(folder), name)
    assert "Errno" not in msg and ("permission denied" in msg or "input/output" in msg)


@pytest.mark.parametrize("data, what", [
    ("{\"a\": \"caf\xe9\"}".encode("latin-1"), "UTF-8"),
    (json.dumps({"a": 1}).encode("utf-16"), "UTF-8"),
    (b"\xff\xfe\x00\x00", "UTF-8"),
    (b"{\"a\": 1", "JSON"),
    (b"", "JSON"),
    (b"{\"a\": NaN}", "non-finite"),
    (b"{\"a\": -Infinity}", "non-finite"),
    (b"{\"a\": 1e999}", "overflows"),
    (b"{\"a\": " + b"9" * 5000 + b"}", "JSON"),
    (b"[" * 100000 + b"]" * 100000, "JSON"),
    (b"[1, 2, 3]", "object"),
    (b"\x00\x00\x00", "JSON"),
])
def test_bad_manifest_bytes_are_typed(folder, data, what):
    (folder / "manifest.json").write_bytes(data)
    _typed(lambda: _load(folder), "manifest.json", what)


def test_a_manifest_with_a_bom_loads(folder):
    (folder / "manifest.json").write_bytes(b"\xef\xbb\xbf" + b'{"note": "bom"}')
    assert _load(folder).manifest == {"note": "bom"}


@pytest.mark.parametrize("name", ["partition.json", "validity.json", "bank/bank.json"])
def test_truncated_json_is_typed(folder, name):
    data = (folder / name).read_bytes()
    (folder / name).write_bytes(data[: len(data) // 2])
    _typed(lambda: _load(folder), name, "JSON")


def test_truncated_weights_are_typed(folder):
    data = (folder / "bank" / "weights.safetensors").read_bytes()
    (folder / "bank" / "weights.safetensors").write_bytes(data[:40])
    _typed(lambda: _load(folder), "weights.safetensors")


def test_a_nul_in_the_path_is_typed(tmp_path):
    _typed(lambda: fc.PolicyBank.load(str(tmp_path) + "/b\x00c"), "NUL")
    _typed(lambda: _bank().save(str(tmp_path) + "/b\x00c"), "NUL")


def test_read_file_refuses_a_path_outside_its_root(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "x.json").write_text("{}")
    _typed(lambda: safeio.read_file(tmp_path / "x.json", 100, "results file",
                                 root=tmp_path / "a"), "not inside")


# --- 3. validity maps: every malformed field, names and bounds vs the partition --------

def _edit_validity(folder, edit):
    doc = json.loads((folder / "validity.json").read_text())
    edit(doc)
    (folder / "validity.json").write_text(json.dumps(doc))


def _set(key, value):
    return lambda d: d.__setitem__(key, value)


def _row(key, r, value):
    return lambda d: d[key].__setitem__(r, value)


VALIDITY_CASES = [
    pytest.param(_row("offsets", 3, [0.1]), "ragged", id="offsets-ragged"),
    pytest.param(_row("offsets", 0, ["a", 0.1, 0.2]), "offsets", id="offsets-str"),
    pytest.param(_row("offsets", 0, [True, 0.1, 0.2]), "offsets", id="offsets-bool"),
    pytest.param(_row("offsets", 0, 0.5), "offsets", id="offsets-row-number"),
    pytest.param(_set("offsets", "many"), "offsets", id="offsets-string"),
    pytest.param(_set("offsets", []), "offsets", id="offsets-empty"),
    pytest.param(_row("offsets", 0, [-1.0, 0.1, 0.2]), "offsets", id="offsets-negative"),
    pytest.param(lambda d: d.__setitem__("offsets", [r[:2] for r in d["offsets"]]),
                 "policies", id="offsets-too-few-policies"),
    pytest.param(_row("plants", 0, [7.0]), "ragged", id="plants-ragged"),
    pytest.param(_row("plants", 0, ["x", 1.0]), "plants", id="plants-str"),
    pytest.param(lambda d: d.__setitem__("plants", [r[:1] for r in d["plants"]]), "plants",
                 id="plants-narrow"),
    pytest.param(_set("loo", [0.1]), "loo", id="loo-list"),
    pytest.param(_set("loo", {"one": 0.1}), "loo", id="loo-key-word"),
    pytest.param(_set("loo", {"3": 1.5}), "loo", id="loo-share-above-1"),
    pytest.param(_set("loo", {"3": "low"}), "loo", id="loo-share-str"),
    pytest.param(_set("loo", "good"), "loo", id="loo-string"),
    pytest.param(_set("names", ["a", "b"]), "names", id="names-relabelled"),
    pytest.param(lambda d: d.update(names=["m", "l"]), "names", id="names-swapped"),
    pytest.param(_set("names", "lm"), "names", id="names-string"),
    pytest.param(_set("names", ["l", "l"]), "names", id="names-repeated"),
    pytest.param(lambda d: d["bounds"].__setitem__("l", [1.0, 2.0]), "bounds",
                 id="bounds-other"),
    pytest.param(_set("bounds", "6-8"), "bounds", id="bounds-string"),
    pytest.param(lambda d: d["bounds"].__setitem__("m", [0.5, 1.5, 2.5]), "bounds",
                 id="bounds-three"),
    pytest.param(lambda d: d["bounds"].__setitem__("m", ["a", "b"]), "bounds",
                 id="bounds-str"),
    pytest.param(lambda d: d["bounds"].pop("m"), "bounds", id="bounds-missing-name"),
    pytest.param(_set("tol", "small"), "tol", id="tol-str"),
    pytest.param(_set("tol", -0.1), "tol", id="tol-negative"),
    pytest.param(_set("k", 2.5), "k", id="k-float"),
    pytest.param(_set("k", 0), "k", id="k-zero"),
    pytest.param(_set("k", 999), "k", id="k-above-n"),
    pytest.param(lambda d: d.pop("plants"), "plants", id="plants-missing"),
    pytest.param(_set("format", "other"), "format", id="format-other"),
]


@pytest.mark.parametrize("edit, name", VALIDITY_CASES)
def test_malformed_validity_map_is_typed_naming_validity_json(folder, edit, name):
    _edit_validity(folder, edit)
    _typed(lambda: _load(folder), "validity.json", name)


def test_swapped_names_with_swapped_bounds_are_refused(folder):
    """The probe's silent case: it loaded and acted with the axes exchanged."""
    def swap(d):
        d["names"] = ["m", "l"]
        d["bounds"] = {"m": d["bounds"]["m"], "l": d["bounds"]["l"]}
        d["plants"] = [[m, lv] for lv, m in d["plants"]]

    _edit_validity(folder, swap)
    _typed(lambda: _load(folder), "validity.json", "names")


def test_from_dict_without_a_space_accepts_a_consistent_map():
    vmap = _vmap()
    again = fc.ValidityMap.from_dict(json.loads(json.dumps(vmap.to_dict())))
    assert np.array_equal(again.choose(_space().grid(3)), vmap.choose(_space().grid(3)))


# --- 4. checkpoints --------------------------------------------------------------------

PARAMS, SEEDS = [[6.0, 0.5], [8.0, 2.5]], [5, 6]


def _task():
    return pendulum.swingup_task(steps=30, success_time=0.5)


def _cfg():
    return DDPGConfig(total_steps=120, learning_starts=30, batch_size=16, checkpoint_every=1)


@pytest.fixture()
def written(tmp_path):
    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    tr.train_episode()
    tr._after_evaluation(*tr.evaluate())
    tr.train_episode()
    path = tmp_path / "run.ckpt"
    ckpt.save(path, tr.state_dict())
    return path


def _rehashed(path, edit):
    from safetensors.torch import save_file

    tensors, meta = ckpt.load(path)
    tensors = dict(tensors)
    edit(tensors)
    bad = path.with_name("edited.ckpt")
    save_file({k: v.contiguous() for k, v in tensors.items()}, str(bad),
              metadata={"format": ckpt.FORMAT, "meta": meta,
                        "sha256": ckpt._digest(tensors, meta)})
    return bad


@pytest.mark.parametrize("name", ["p.actor.W0", "target.actor.W0", "actor_opt.m0",
                                  "critic_opt.v1", "buf.rew", "env.params", "best0.actor.W0"])
def test_a_rehashed_checkpoint_missing_a_tensor_is_refused_by_name(written, name):
    bad = _rehashed(written, lambda t: t.pop(name))
    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    _typed(lambda: tr.run(checkpoint=bad, progress=False), name, str(bad), "from scratch")
    assert tr.steps == 0


@pytest.mark.parametrize("name", ["actor_opt.m0", "buf.obs", "p.actor.W0"])
def test_a_wrong_tensor_shape_names_the_checkpoint(written, name):
    bad = _rehashed(written, lambda t: t.__setitem__(name, t[name][..., :1].clone()))
    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    _typed(lambda: tr.run(checkpoint=bad, progress=False), name, str(bad), "from scratch")


def test_a_corrupt_checkpoint_says_how_to_restart(written):
    raw = bytearray(written.read_bytes())
    raw[-3] ^= 0x01
    written.write_bytes(bytes(raw))
    tr = LockstepDDPG(_task(), PARAMS, SEEDS, _cfg())
    _typed(lambda: tr.run(checkpoint=written, progress=False), str(written), "delete",
           "from scratch")


def test_load_checks_a_required_tensor_set(written):
    _typed(lambda: ckpt.load(written, required={"nope": None}), "nope", "from scratch")
    _typed(lambda: ckpt.load(written, required={"buf.rew": (1, 1, 1)}), "buf.rew", "shape")


@needs_fifo
@pytest.mark.parametrize("reader", ["load", "read_meta", "run"])
def test_a_fifo_checkpoint_never_blocks(tmp_path, reader):
    path = tmp_path / "run.ckpt"
    os.mkfifo(path)
    call = {"load": lambda: ckpt.load(path), "read_meta": lambda: ckpt.read_meta(path),
            "run": lambda: LockstepDDPG(_task(), PARAMS, SEEDS, _cfg()).run(
                checkpoint=path, progress=False)}[reader]
    _typed(call, "run.ckpt", "FIFO")


def test_a_checkpoint_linked_out_of_its_folder_is_refused(written, tmp_path):
    sub = tmp_path / "runs"
    sub.mkdir()
    os.symlink(written, sub / "run.ckpt")
    _typed(lambda: ckpt.load(sub / "run.ckpt"), "run.ckpt", "outside")
    _typed(lambda: ckpt.read_meta(sub / "run.ckpt"), "run.ckpt", "outside")


def test_a_checkpoint_save_through_a_link_is_refused(written, tmp_path):
    before = written.read_bytes()
    os.symlink(written, tmp_path / "alias.ckpt")
    _typed(lambda: ckpt.save(tmp_path / "alias.ckpt", ({"w": torch.ones(1)}, "{}")),
           "alias.ckpt", "symbolic link")
    assert written.read_bytes() == before


def test_a_folder_as_checkpoint_is_typed(tmp_path):
    (tmp_path / "run.ckpt").mkdir()
    _typed(lambda: ckpt.load(tmp_path / "run.ckpt"), "run.ckpt", "folder")
    _typed(lambda: ckpt.save(tmp_path / "run.ckpt", ({"w": torch.ones(1)}, "{}")),
           "run.ckpt", "folder")


@pytest.mark.parametrize("path, exc", [(None, TypeError), (5, TypeError), ("", ValueError)])
@pytest.mark.parametrize("reader", [ckpt.load, ckpt.read_meta])
def test_a_checkpoint_path_that_is_no_path_is_typed(reader, path, exc):
    _typed(lambda: reader(path), "checkpoint path", exc=exc)


def test_a_checkpoint_beyond_its_cap_is_refused(written, monkeypatch):
    monkeypatch.setattr(safeio, "CHECKPOINT_CAP", 64)
    _typed(lambda: ckpt.load(written), "run.ckpt", "64 bytes")


# --- 5. the CLI ------------------------------------------------------------------------

def _cli(argv, capsys):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    return code, lines, err


CLI_CASES = [
    pytest.param(["evaluate", "pendulum-c10", "--grid", "99999999"], "--grid", id="grid-huge"),
    pytest.param(["evaluate", "pendulum-c10", "--grid", "301"], "300", id="grid-above-max"),
    pytest.param(["train", "--u-max", "1e-300", "--out", "OUT"], "--u-max", id="u-max-tiny"),
    pytest.param(["train", "--u-max=0.01", "--out", "OUT"], "--u-max", id="u-max-eq-small"),
    pytest.param(["train", "--u-max", "1e300", "--out", "OUT"], "--u-max", id="u-max-huge"),
    pytest.param(["train", "--u-max", "nan", "--out", "OUT"], "--u-max", id="u-max-nan"),
    pytest.param(["train", "--refine-budget", "1000", "--out", "OUT"], "--target-failure",
                 id="refine-budget-alone"),
    pytest.param(["train", "--refine-action", "focus", "--out", "OUT"], "--refine-action",
                 id="refine-action-alone"),
    pytest.param(["train", "--refine-validation", "50", "--refine-check=10", "--out", "OUT"],
                 "--refine-check", id="refine-two-alone"),
    pytest.param(["train", "--clusters", "100000000", "--out", "OUT"], "--clusters",
                 id="clusters-huge"),
    pytest.param(["train", "--seeds-per-center", "100000", "--out", "OUT"],
                 "--seeds-per-center", id="seeds-huge"),
    pytest.param(["train", "--validation", "999999999", "--out", "OUT"], "--validation",
                 id="validation-huge"),
    pytest.param(["train", "--dr", "--clusters", "10", "--out", "OUT"], "--clusters",
                 id="dr-with-clusters"),
    pytest.param(["reproduce", "costs", "--trials-dir", "EMPTY", "--out", "OUT"], "EMPTY",
                 id="costs-empty-results"),
]


@pytest.mark.parametrize("argv, name", CLI_CASES)
def test_cli_limits(argv, name, capsys, tmp_path, monkeypatch):
    from ferl_ctrl.experiments import failures, pretrain

    monkeypatch.setattr(failures, "run_failure_stats",
                        lambda *a, **k: pytest.fail("the work started despite bad input"))
    monkeypatch.setattr(pretrain, "train_pendulum_bank",
                        lambda *a, **k: pytest.fail("training started despite bad input"))
    (tmp_path / "empty").mkdir()
    places = {"OUT": tmp_path / "out", "EMPTY": tmp_path / "empty"}
    argv = [str(places.get(a, a)) for a in argv]
    name = str(places.get(name, name))
    code, lines, err = _cli(argv, capsys)
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("ferl: error: "), err
    assert name in lines[0], (name, err)


@needs_fifo
def test_cli_evaluate_with_a_fifo_manifest_never_blocks(folder, capsys):
    os.unlink(folder / "validity.json")
    os.mkfifo(folder / "validity.json")
    with no_hang():
        code, lines, err = _cli(["evaluate", folder], capsys)
    assert code == 2 and len(lines) == 1 and "validity.json" in lines[0], err


def test_cli_evaluate_with_a_ragged_validity_map_is_one_line(folder, capsys):
    _edit_validity(folder, _row("offsets", 0, [0.1]))
    code, lines, err = _cli(["evaluate", folder], capsys)
    assert code == 2 and len(lines) == 1 and "validity.json" in lines[0], err
    assert "Traceback" not in err


def test_costs_of_an_empty_folder_is_an_error_not_a_table(tmp_path):
    from ferl_ctrl.experiments.costs import collect_costs

    _typed(lambda: collect_costs(str(tmp_path)), str(tmp_path), "empty")


def test_costs_refuse_a_summary_that_is_not_an_object(tmp_path):
    from ferl_ctrl.experiments.costs import collect_costs

    (tmp_path / "trials-c10-v64").mkdir()
    (tmp_path / "trials-c10-v64" / "summary.json").write_text("[1, 2]")
    _typed(lambda: collect_costs(str(tmp_path)), "summary.json", "object")


def test_costs_refuse_a_summary_with_a_wrong_field(tmp_path):
    from ferl_ctrl.experiments.costs import collect_costs

    (tmp_path / "trials-c10-v64").mkdir()
    (tmp_path / "trials-c10-v64" / "summary.json").write_text(json.dumps({"trials": 5}))
    _typed(lambda: collect_costs(str(tmp_path)), "summary.json", "malformed")


def test_costs_refuse_a_summary_linked_out_of_the_results(tmp_path):
    from ferl_ctrl.experiments.costs import collect_costs

    (tmp_path / "res" / "trials-c10-v64").mkdir(parents=True)
    (tmp_path / "elsewhere.json").write_text("{}")
    os.symlink(tmp_path / "elsewhere.json", tmp_path / "res" / "trials-c10-v64" / "summary.json")
    _typed(lambda: collect_costs(str(tmp_path / "res")), "summary.json", "outside")


# --- 6. physics ------------------------------------------------------------------------

def _lin():
    return fc.LinearPolicy([[400.0, 150.0]], u_max=50.0)


@pytest.mark.parametrize("dt", [1e6, 1e3, 100.0])
def test_rollout_refuses_a_dt_far_outside_rk4_stability(dt):
    msg = _typed(lambda: fc.rollout(pendulum.plant(), _lin(), {"l": 7.0, "m": 1.0},
                                    [0.1, 0.0], 3, dt=dt), "dt", "RK4")
    assert "accepted" in msg


def test_rollout_accepts_a_coarse_but_stable_dt():
    res = fc.rollout(pendulum.plant(), _lin(), {"l": 7.0, "m": 1.0}, [0.1, 0.0], 5, dt=0.5)
    assert np.isfinite(res.states).all()


def test_a_runaway_state_ends_the_episode_as_terminated():
    res = fc.rollout(pendulum.plant(u_max=50.0), _lin(),
                     [[7.0, 1.0], [7.0, 1e-100]], [0.1, 0.0], 20)
    assert res.terminated[0] == -1 and res.terminated[1] >= 1
    assert np.isnan(res.states[1, res.terminated[1]:]).all()
    assert np.nanmax(np.abs(res.states)) <= fc.sim.RUNAWAY_LIMIT


def test_fcm_refuses_a_space_whose_widths_overflow():
    x = np.array([[1.7e308, 1.0], [-1.7e308, 2.0], [0.0, 1.5], [1e308, 1.2]])
    space = fc.ParameterSpace(a=(-1.79e308, 1.79e308), b=(1.0, 2.0))
    with np.errstate(all="raise"):
        _typed(lambda: fc.fcm(x, 2, space=space, seed=0), "overflow")


def test_fcm_normalises_raw_values_near_1e300():
    rng = np.random.default_rng(0)
    x = rng.uniform(0.5, 1.5, (40, 2)) * 1e300
    with np.errstate(all="raise"):
        part = fc.fcm(x, 3, seed=0)
    assert np.isfinite(part.centers).all() and np.isfinite(part.memberships(x)).all()
    assert (part.centers > 1e299).all()


@pytest.mark.onnx
def test_from_onnx_refuses_a_file_too_large_to_be_a_model(tmp_path):
    """A sparse 3 GiB file is refused by size before a byte of it is read."""
    pytest.importorskip("onnx", reason="onnx is not installed (extra 'onnx')")
    from ferl_ctrl.rl import interop

    big = tmp_path / "big.onnx"
    with open(big, "wb") as fh:
        fh.truncate(3 * 2**30)
    with pytest.raises(fc.FerlValueError, match="more than an ONNX model can hold"):
        interop.from_onnx(big)
