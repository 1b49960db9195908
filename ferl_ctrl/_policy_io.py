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

The file primitives themselves (no-follow reads with size caps, atomic swaps,
refusing symbolic-link targets, removing dead writers' leftovers, JSON) live
in :mod:`ferl_ctrl.safeio`.
"""

import hashlib
import os

import numpy as np

from . import safeio
from .exceptions import FerlArgument, FerlDimension, FerlError, FerlValueError
from .safeio import (  # noqa: F401 - the file layer, re-exported for the bank's callers
    _EXCHANGE,
    READ_TIMEOUT,
    check_replaceable,
    clean_stale,
    dumps,
    parse_json,
    write_files,
    write_folder,
)
from .safeio import discard as _discard  # noqa: F401
from .safeio import hidden as _hidden  # noqa: F401
from .safeio import jsonable as _jsonable

FORMAT = "ferl_ctrl.PolicyBank"
FORMAT_VERSION = 1
JSON_NAME = "bank.json"
WEIGHTS_NAME = "weights.safetensors"
BANK_FILES = (JSON_NAME, WEIGHTS_NAME)
BANK_CAPS = {JSON_NAME: safeio.JSON_CAP, WEIGHTS_NAME: safeio.WEIGHTS_CAP}
"""Size caps of the bank's files (:mod:`ferl_ctrl.safeio`)."""


def _fspath(path, what):
    return safeio.fspath(path, what)


def read_snapshot(path, names, sentinel, what, caps=None):
    """:func:`ferl_ctrl.safeio.read_snapshot` (one version, links kept inside, sizes capped)."""
    return safeio.read_snapshot(path, names, sentinel, what, caps)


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


def bank_files(bank, metadata=None):
    """Validate ``bank`` and build its files -> {name: bytes}; writes nothing."""
    import safetensors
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
           "versions": safeio.versions(safetensors=safetensors.__version__), "metadata": meta,
           "weights": WEIGHTS_NAME, "weights_sha256": hashlib.sha256(weights).hexdigest(),
           "policies": specs}
    text = dumps(doc, JSON_NAME)
    return {JSON_NAME: text.encode("utf-8"), WEIGHTS_NAME: weights}


def save_bank(bank, path, metadata=None):
    """Write ``bank`` to directory ``path`` atomically (fresh folder + swap)."""
    path = _fspath(path, "path")
    files = bank_files(bank, metadata)                 # every check before any write
    check_replaceable(path, set(BANK_FILES), "policy bank")
    write_folder(path, lambda tmp: write_files(tmp, files), JSON_NAME, "policy bank")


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
    files = read_snapshot(path, BANK_FILES, JSON_NAME, "policy bank", BANK_CAPS)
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
