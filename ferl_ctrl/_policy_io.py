"""Saving and loading policy banks: safetensors + JSON, no code (internal).

Layout of a bank directory::

    bank.json            format, versions, bank metadata, one spec per policy,
                         and the SHA-256 of the weights file
    weights.safetensors  every array, named "p{i}.{field}"

Loading parses JSON and safetensors only (neither can execute code); a
weights file that is not safetensors (e.g. a pickle), a hash mismatch, missing
keys, wrong shapes or non-float dtypes raise :class:`ferl_ctrl.FerlValueError` /
:class:`ferl_ctrl.FerlDimension` naming the file.

Folders are written atomically: everything goes into a fresh hidden folder in
the same parent, which is then swapped in (``renameat2(RENAME_EXCHANGE)`` on
Linux, otherwise rename the old aside and the new in), and the old version is
deleted *sentinel first* (``bank.json`` / ``manifest.json``).  A folder is
never modified once it is visible.  Readers (:func:`read_snapshot`) open the
folder once and read every file relative to that one directory handle, so
they see exactly one version; if the sentinel has vanished by the end of the
read, the version was being deleted under them and they read again.
"""

import errno
import hashlib
import json
import math
import os
import platform
import secrets
import shutil
import time

import numpy as np

from .exceptions import FerlArgument, FerlDimension, FerlError, FerlValueError

FORMAT = "ferl_ctrl.PolicyBank"
FORMAT_VERSION = 1
JSON_NAME = "bank.json"
WEIGHTS_NAME = "weights.safetensors"
BANK_FILES = (JSON_NAME, WEIGHTS_NAME)
READ_TIMEOUT = 5.0
"""Seconds a reader keeps retrying while the folder is being swapped."""


def _versions():
    import safetensors
    import torch

    from . import __version__

    return {"ferl_ctrl": __version__, "numpy": np.__version__, "torch": torch.__version__,
            "safetensors": safetensors.__version__, "python": platform.python_version()}


# ---------------------------------------------------------------- atomic folders

def _fspath(path, what):
    try:
        return os.path.abspath(os.fspath(path))
    except TypeError:
        raise FerlArgument(f"{what} must be a str or os.PathLike folder path, got "
                           f"{type(path).__name__} {path!r}") from None


def _hidden(path, tag):
    parent, base = os.path.split(path)
    return os.path.join(parent, f".{base}.{tag}-{os.getpid()}-{secrets.token_hex(4)}")


_EXCHANGE = [None]   # libc renameat2, False once known to be unavailable


def _exchange(a, b):
    """Atomically swap folders ``a`` and ``b``; False if ``b`` is missing or unsupported."""
    if _EXCHANGE[0] is None:
        _EXCHANGE[0] = False
        if hasattr(os, "O_DIRECTORY") and platform.system() == "Linux":
            try:
                import ctypes

                libc = ctypes.CDLL(None, use_errno=True)
                fn = libc.renameat2
                fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                               ctypes.c_uint]
                _EXCHANGE[0] = fn
            except (OSError, AttributeError):
                pass
    fn = _EXCHANGE[0]
    if not fn:
        return False
    import ctypes

    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err == errno.ENOENT:
        return False
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.EPERM, errno.EXDEV):
        _EXCHANGE[0] = False       # file system without RENAME_EXCHANGE: two renames
        return False
    raise OSError(err, os.strerror(err), b)


def _discard(folder, sentinel):
    try:
        os.unlink(os.path.join(folder, sentinel))   # readers of this version retry
    except FileNotFoundError:
        pass
    shutil.rmtree(folder, ignore_errors=True)


def check_replaceable(path, allowed, what):
    """Refuse to replace anything at ``path`` but an empty folder or one of ours."""
    for _ in range(1000):
        try:                           # one look, so a concurrent writer cannot race it
            entries = os.listdir(path)
            break
        except FileNotFoundError:      # missing, or another writer moved it aside just now
            if not os.path.lexists(path):
                return
            if os.path.islink(path) and not os.path.exists(path):
                raise FerlValueError(f"{path!r} is a broken link; a {what} is a folder "
                                     f"(pick another path)") from None
            # another writer swapped its version in between the two looks: look again
        except NotADirectoryError:
            raise FerlValueError(f"{path!r} exists and is not a folder; a {what} is a folder "
                                 f"(pick another path)") from None
    else:
        raise OSError(errno.EBUSY, f"could not check {path!r}: too many concurrent writers")
    extra = sorted(e for e in entries if e not in allowed and not e.endswith(".tmp"))
    if extra:
        raise FerlValueError(
            f"{path!r} exists and holds {extra[:5]}, so it is not a {what} (which holds only "
            f"{sorted(allowed)}); refusing to replace it: pick a new or empty folder"
        )


def write_folder(path, write, sentinel):
    """Build a folder with ``write(tmp)`` and swap it in at ``path`` atomically."""
    parent = os.path.dirname(path)
    os.makedirs(parent, exist_ok=True)
    tmp = _hidden(path, "tmp")
    os.mkdir(tmp)
    try:
        write(tmp)
        for _ in range(10000):
            if _exchange(tmp, path):                 # tmp now holds the old version
                _discard(tmp, sentinel)
                return
            try:
                os.rename(tmp, path)                 # path missing (or an empty folder)
                return
            except OSError as err:
                if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
            if _EXCHANGE[0] is False and os.path.isdir(path):
                aside = _hidden(path, "old")
                try:
                    os.rename(path, aside)
                except FileNotFoundError:            # another writer moved it: try again
                    continue
                try:
                    os.rename(tmp, path)
                except OSError as err:               # another writer got in between
                    if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                        raise
                    _discard(aside, sentinel)
                    continue
                _discard(aside, sentinel)
                return
        raise OSError(errno.EBUSY, f"could not swap in {path!r}: too many concurrent writers")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


class _Retry(Exception):
    pass


def _read_at(dfd, rel, where):
    """Bytes of ``rel`` below directory handle ``dfd``, or None if it is missing."""
    parts = rel.split("/")
    fds = []
    try:
        cur = dfd
        for d in parts[:-1]:
            try:
                cur = os.open(d, os.O_RDONLY | os.O_DIRECTORY, dir_fd=cur)
            except (FileNotFoundError, NotADirectoryError):
                return None
            fds.append(cur)
        try:
            fd = os.open(parts[-1], os.O_RDONLY, dir_fd=cur)
        except FileNotFoundError:
            return None
        with os.fdopen(fd, "rb") as fh:
            try:
                return fh.read()
            except IsADirectoryError:
                raise FerlValueError(f"{os.path.join(where, rel)} is a folder, not a file") \
                    from None
    finally:
        for fd in fds:
            os.close(fd)


def read_snapshot(path, names, sentinel, what):
    """Read files ``names`` (relative, "/"-separated) of one version of folder ``path``.

    Returns
    -------
    dict
        name -> bytes, or None for a file the version does not have.

    Raises
    ------
    FerlValueError
        ``path`` does not exist or is not a folder.
    """
    if not (hasattr(os, "O_DIRECTORY") and os.open in os.supports_dir_fd):
        if not os.path.isdir(path):            # pragma: no cover - non-POSIX fallback
            raise FerlValueError(f"{what} folder {path!r} does not exist")
        out = {}
        for n in names:                        # pragma: no cover
            f = os.path.join(path, *n.split("/"))
            out[n] = open(f, "rb").read() if os.path.isfile(f) else None
        return out
    deadline = time.monotonic() + READ_TIMEOUT
    while True:
        try:
            dfd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
        except FileNotFoundError:
            # really missing, or between the two renames of a non-atomic swap (then the
            # writer's ".<name>.old-*" folder exists next to it)
            parent, base = os.path.split(path)
            try:
                swapping = any(e.startswith(f".{base}.old-") for e in os.listdir(parent))
            except OSError:
                swapping = False
            if not swapping or time.monotonic() > deadline:
                raise FerlValueError(f"{what} folder {path!r} does not exist") from None
            time.sleep(0.002)
            continue
        except NotADirectoryError:
            raise FerlValueError(f"{path!r} is a file, not a {what} folder") from None
        try:
            out = {n: _read_at(dfd, n, path) for n in names}
            try:
                os.stat(sentinel, dir_fd=dfd)
                return out                      # no deletion of this version had begun
            except FileNotFoundError:
                pass
            try:
                live = os.path.samestat(os.stat(path), os.fstat(dfd))
            except FileNotFoundError:
                live = False
            if live:                            # the current version has no sentinel
                return out
        finally:
            os.close(dfd)
        if time.monotonic() > deadline:
            raise FerlValueError(f"{what} folder {path!r}: kept changing while being read "
                                 f"for {READ_TIMEOUT} s")
        time.sleep(0.001)


# ---------------------------------------------------------------- JSON

def _reject_constant(name):
    raise ValueError(f"{name} is not JSON (non-finite numbers are not allowed)")


def parse_json(data, where):
    """Parse JSON bytes of file ``where``; typed error for anything invalid."""
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except RecursionError:
        raise FerlValueError(f"{where}: not valid JSON (nested too deeply)") from None
    except (UnicodeDecodeError, ValueError) as err:   # JSONDecodeError is a ValueError
        raise FerlValueError(f"{where}: not valid JSON ({err})") from None


def dumps(obj, where, indent=1):
    """JSON text of ``obj``, checked before anything is written."""
    obj = _jsonable(obj, where)
    try:
        return json.dumps(obj, indent=indent, allow_nan=False)
    except (ValueError, RecursionError) as err:   # pragma: no cover - _jsonable checks
        raise FerlValueError(f"{where} is not JSON data ({err})") from None


def _jsonable(value, where):
    if isinstance(value, dict):
        return {str(k): _jsonable(v, f"{where}[{k!r}]") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist(), where)
    if isinstance(value, np.generic):
        return _jsonable(value.item(), where)
    if isinstance(value, float) and not math.isfinite(value):
        raise FerlValueError(f"{where} holds {value!r}; JSON data must be finite numbers "
                             f"(use None for a missing value)")
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise FerlArgument(
        f"{where} must be JSON data (dict, list, str, number, bool, None, arrays), "
        f"got {type(value).__name__}"
    )


_KINDS = {}
"""The savable policy classes, ``{"mlp": MLPPolicy, "linear": ..., "tabular": ...}``,
registered by :mod:`ferl_ctrl.policy` (this module never imports it: no import cycle)."""


def register_kind(name, cls):
    """Register the policy class saved under ``"type": name``."""
    _KINDS[name] = cls


def _classes():
    return _KINDS["linear"], _KINDS["mlp"], _KINDS["tabular"]


def _spec(i, p, tensors):
    LinearPolicy, MLPPolicy, TabularPolicy = _classes()

    u_max = None if p.u_max is None else p.u_max.tolist()
    base = {"observation": p.observation, "n_act": p.n_act, "u_max": u_max,
            "metadata": _jsonable(p.metadata, f"policies[{i}].metadata")}
    if isinstance(p, MLPPolicy):
        for j, (W, b) in enumerate(zip(p.weights, p.biases)):
            tensors[f"p{i}.W{j}"] = W.numpy().copy()
            tensors[f"p{i}.b{j}"] = b.numpy().copy()
        return {"type": "mlp", "layers": [list(s) for s in p.layer_shapes],
                "hidden_activation": p.hidden_activation,
                "output_activation": p.output_activation, **base}
    if isinstance(p, LinearPolicy):
        tensors[f"p{i}.K"], tensors[f"p{i}.x_ref"], tensors[f"p{i}.u_ref"] = \
            p.K.copy(), p.x_ref.copy(), p.u_ref.copy()
        return {"type": "linear", "shape": list(p.K.shape), **base}
    if isinstance(p, TabularPolicy):
        tensors[f"p{i}.q"] = p.q_table.copy()
        tensors[f"p{i}.actions"] = p.actions.copy()
        for d, e in enumerate(p.bins):
            tensors[f"p{i}.bins{d}"] = e.copy()
        return {"type": "tabular", "shape": list(p.q_table.shape), **base}
    raise FerlArgument(
        f"policies[{i}] is a {type(p).__name__}; only MLP, linear and tabular policies "
        f"can be saved (a callable is code, not data)"
    )


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def bank_files(bank, metadata=None):
    """Validate ``bank`` and build its files -> {name: bytes}; writes nothing."""
    from safetensors.numpy import save

    policies = getattr(bank, "policies", None)
    if not isinstance(policies, (list, tuple)):
        raise FerlArgument(f"expected a PolicyBank, got {type(bank).__name__}")
    if metadata is not None and not isinstance(metadata, dict):
        raise FerlArgument(f"metadata must be a dict or None, got {type(metadata).__name__}")
    meta = _jsonable(metadata or {}, "metadata")
    tensors = {}
    specs = [_spec(i, p, tensors) for i, p in enumerate(policies)]
    weights = save(tensors)
    doc = {"format": FORMAT, "format_version": FORMAT_VERSION, "n_policies": len(specs),
           "versions": _versions(), "metadata": meta,
           "weights": WEIGHTS_NAME, "weights_sha256": hashlib.sha256(weights).hexdigest(),
           "policies": specs}
    text = dumps(doc, JSON_NAME)
    return {JSON_NAME: text.encode("utf-8"), WEIGHTS_NAME: weights}


def write_files(folder, files):
    """Write {relative name: bytes} into a fresh folder (sub-folders created)."""
    for name, data in files.items():
        target = os.path.join(folder, *name.split("/"))
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with open(target, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def save_bank(bank, path, metadata=None):
    """Write ``bank`` to directory ``path`` atomically (fresh folder + swap)."""
    path = _fspath(path, "path")
    files = bank_files(bank, metadata)                 # every check before any write
    check_replaceable(path, set(BANK_FILES), "policy bank")
    write_folder(path, lambda tmp: write_files(tmp, files), JSON_NAME)


def _need(d, key, kind, where):
    if key not in d:
        raise FerlValueError(f"{where}: missing key {key!r}")
    if not isinstance(d[key], kind) or (kind is not bool and isinstance(d[key], bool)):
        raise FerlValueError(f"{where}: {key!r} must be {_kind_name(kind)}, got {d[key]!r}")
    return d[key]


def _kind_name(kind):
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(k.__name__ for k in kinds)


def _shape(s, key, where, ndim=None):
    shape = _need(s, key, list, where)
    if not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape) \
            or (ndim is not None and len(shape) != ndim):
        want = f"{ndim} " if ndim is not None else ""
        raise FerlValueError(f"{where}: {key!r} must be a list of {want}non-negative ints, "
                             f"got {shape!r}")
    return shape


def load_bank(cls, path):
    """Read a bank directory written by :func:`save_bank` (one consistent version)."""
    path = _fspath(path, "path")
    files = read_snapshot(path, BANK_FILES, JSON_NAME, "policy bank")
    return bank_from_files(cls, path, files[JSON_NAME], files[WEIGHTS_NAME])


def _check_weights_bytes(data, wpath):
    # safetensors: an 8-byte little-endian header length, then the JSON header
    head = data[:9]
    header_len = int.from_bytes(head[:8], "little") if len(head) == 9 else -1
    if head[8:9] != b"{" or not 0 < header_len <= len(data) - 8:
        if head[:1] == b"\x80" or head[:2] == b"PK":
            raise FerlValueError(f"{wpath} is a pickle/zip payload, not safetensors; refused "
                                 f"(loading it could run code)")
        if not data:
            raise FerlValueError(f"{wpath}: empty file, not safetensors")
        raise FerlValueError(f"{wpath}: not a valid safetensors file (bad header)")


def bank_from_files(cls, path, jdata, wdata):
    """Build a bank from the bytes of its ``bank.json`` and ``weights.safetensors``."""
    from safetensors.numpy import load

    jpath, wpath = os.path.join(path, JSON_NAME), os.path.join(path, WEIGHTS_NAME)
    if jdata is None or wdata is None:
        missing = [n for n, d in ((JSON_NAME, jdata), (WEIGHTS_NAME, wdata)) if d is None]
        raise FerlValueError(f"{path!r} is not a policy bank: missing {missing} (a bank "
                             f"folder holds {JSON_NAME} and {WEIGHTS_NAME})")
    doc = parse_json(jdata, jpath)
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise FerlValueError(f"{jpath}: format must be {FORMAT!r}, got {got!r}")
    if doc.get("format_version") != FORMAT_VERSION:
        raise FerlValueError(f"{jpath}: format_version {doc.get('format_version')!r} is not "
                             f"supported (expected {FORMAT_VERSION})")
    _check_weights_bytes(wdata, wpath)
    digest = _need(doc, "weights_sha256", str, jpath)
    if hashlib.sha256(wdata).hexdigest() != digest:
        raise FerlValueError(f"{wpath}: SHA-256 does not match {JSON_NAME} (tampered or "
                             f"corrupt file?)")
    try:
        arrays = load(wdata)
    except Exception as err:        # the Rust parser's errors: SafetensorError, ValueError...
        raise FerlValueError(f"{wpath}: not a valid safetensors file ({err})") from None
    for key, a in arrays.items():
        if a.dtype.kind != "f":
            raise FerlValueError(
                f"{wpath}: tensor {key!r} has dtype {a.dtype}; weights must be floating "
                f"point (float16, float32 or float64 are accepted and converted)"
            )
    specs = _need(doc, "policies", list, jpath)
    if doc.get("n_policies") != len(specs):
        raise FerlValueError(f"{jpath}: n_policies {doc.get('n_policies')!r} != "
                             f"{len(specs)} specs")
    if not specs:
        raise FerlValueError(f"{jpath}: a bank holds at least one policy, got 0 specs")
    policies = []
    for i, s in enumerate(specs):
        where = f"{jpath} policies[{i}]"
        try:
            policies.append(_policy(i, s, arrays, where, wpath))
        except FerlError as err:
            if jpath in str(err) or wpath in str(err):
                raise
            raise type(err)(f"{where}: {err}") from None
        except (TypeError, ValueError, KeyError, IndexError) as err:
            raise FerlValueError(f"{where}: malformed policy spec ({err})") from None
    try:
        bank = cls(policies)
    except FerlError as err:
        raise type(err)(f"{jpath}: {err}") from None
    meta = doc.get("metadata", {})
    if not isinstance(meta, dict):
        raise FerlValueError(f"{jpath}: 'metadata' must be an object, got {meta!r}")
    bank.file_metadata = meta
    bank.versions = doc.get("versions", {})
    return bank


def _policy(i, s, arrays, where, wpath):
    LinearPolicy, MLPPolicy, TabularPolicy = _classes()

    def arr(key, shape=None):
        if key not in arrays:
            raise FerlValueError(f"{wpath}: missing tensor {key!r}")
        a = arrays[key]
        if shape is not None and tuple(a.shape) != tuple(shape):
            raise FerlDimension(f"{wpath}: tensor {key!r} has shape {a.shape}, the JSON says "
                                f"{tuple(shape)}")
        return a.astype(np.float64)     # float16/32/64 -> float64; the policy picks its own

    if not isinstance(s, dict):
        raise FerlValueError(f"{where}: must be an object, got {type(s).__name__}")
    kind = _need(s, "type", str, where)
    obs = _need(s, "observation", str, where)
    meta = s.get("metadata", {})
    if not isinstance(meta, dict):
        raise FerlValueError(f"{where}: 'metadata' must be an object, got {meta!r}")
    u_max = s.get("u_max")
    if kind == "mlp":
        layers = _need(s, "layers", list, where)
        if not layers:
            raise FerlValueError(f"{where}: 'layers' must list at least one (out, in) shape")
        shapes = [_shape({"layer": sh}, "layer", f"{where} layers[{j}]", 2)
                  for j, sh in enumerate(layers)]
        Ws = [arr(f"p{i}.W{j}", sh) for j, sh in enumerate(shapes)]
        bs = [arr(f"p{i}.b{j}", sh[:1]) for j, sh in enumerate(shapes)]
        # float32 weights stay bit-identical (float32 -> float64 -> float32 is exact); the
        # policy and the bank's stacked evaluation use the same float32 tensors
        pol = MLPPolicy(Ws, bs, _need(s, "hidden_activation", str, where),
                        _need(s, "output_activation", str, where), u_max=u_max,
                        observation=obs, metadata=meta)
    elif kind == "linear":
        shape = _shape(s, "shape", where, 2)
        pol = LinearPolicy(arr(f"p{i}.K", shape), arr(f"p{i}.x_ref", shape[1:]),
                           arr(f"p{i}.u_ref", shape[:1]), u_max=u_max, observation=obs,
                           metadata=meta)
    elif kind == "tabular":
        shape = _shape(s, "shape", where)
        if len(shape) < 2:
            raise FerlValueError(f"{where}: 'shape' must be (cells per axis..., actions), "
                                 f"got {shape!r}")
        bins = [arr(f"p{i}.bins{d}", (n + 1,)) for d, n in enumerate(shape[:-1])]
        pol = TabularPolicy(arr(f"p{i}.q", shape), bins, arr(f"p{i}.actions", shape[-1:]),
                            observation=obs, metadata=meta)
    else:
        raise FerlValueError(f"{where}: unknown policy type {kind!r} "
                             f"(accepted: 'mlp', 'linear', 'tabular')")
    if pol.n_act != s.get("n_act", pol.n_act):
        raise FerlDimension(f"{where}: n_act {s.get('n_act')!r} does not match weights")
    return pol
