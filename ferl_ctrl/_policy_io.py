"""Saving and loading policy banks: safetensors + JSON, no code (internal).

Layout of a bank directory::

    bank.json            format, versions, bank metadata, one spec per policy,
                         and the SHA-256 of the weights file
    weights.safetensors  every array, named "p{i}.{field}"

Loading parses JSON and safetensors only (neither can execute code); a
weights file that is not safetensors (e.g. a pickle), a hash mismatch, missing
keys or wrong shapes raise :class:`ferl_ctrl.FerlValueError` /
:class:`ferl_ctrl.FerlDimension`.
"""

import hashlib
import json
import os
import platform
import tempfile

import numpy as np

from .exceptions import FerlArgument, FerlDimension, FerlValueError

FORMAT = "ferl_ctrl.PolicyBank"
FORMAT_VERSION = 1
JSON_NAME = "bank.json"
WEIGHTS_NAME = "weights.safetensors"


def _versions():
    import safetensors
    import torch

    from . import __version__

    return {"ferl_ctrl": __version__, "numpy": np.__version__, "torch": torch.__version__,
            "safetensors": safetensors.__version__, "python": platform.python_version()}


def _jsonable(value, where):
    if isinstance(value, dict):
        return {str(k): _jsonable(v, where) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, where) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise FerlArgument(
        f"{where} must be JSON data (dict, list, str, number, bool, None, arrays), "
        f"got {type(value).__name__}"
    )


def _spec(i, p, tensors):
    from .policy import LinearPolicy, MLPPolicy, TabularPolicy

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


def save_bank(bank, path, metadata=None):
    """Write ``bank`` to directory ``path`` atomically (temp files + rename)."""
    from safetensors.numpy import save_file

    os.makedirs(path, exist_ok=True)
    tensors = {}
    specs = [_spec(i, p, tensors) for i, p in enumerate(bank.policies)]
    fd, tmp_w = tempfile.mkstemp(dir=path, suffix=".tmp")
    os.close(fd)
    save_file(tensors, tmp_w)
    doc = {"format": FORMAT, "format_version": FORMAT_VERSION, "n_policies": len(specs),
           "versions": _versions(), "metadata": _jsonable(metadata or {}, "metadata"),
           "weights": WEIGHTS_NAME, "weights_sha256": _sha256(tmp_w), "policies": specs}
    fd, tmp_j = tempfile.mkstemp(dir=path, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, indent=1, allow_nan=False)
    os.replace(tmp_w, os.path.join(path, WEIGHTS_NAME))
    os.replace(tmp_j, os.path.join(path, JSON_NAME))


def _need(d, key, kind, where):
    if key not in d:
        raise FerlValueError(f"{where}: missing key {key!r}")
    if not isinstance(d[key], kind):
        raise FerlValueError(f"{where}: {key!r} must be {kind}, got {d[key]!r}")
    return d[key]


def load_bank(cls, path):
    """Read a bank directory written by :func:`save_bank`."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    from .policy import LinearPolicy, MLPPolicy, TabularPolicy

    jpath, wpath = os.path.join(path, JSON_NAME), os.path.join(path, WEIGHTS_NAME)
    if not os.path.isfile(jpath) or not os.path.isfile(wpath):
        raise FerlValueError(f"{path!r} is not a policy bank: needs {JSON_NAME} and "
                             f"{WEIGHTS_NAME}")
    try:
        with open(jpath) as f:
            doc = json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise FerlValueError(f"{jpath}: not valid JSON ({err})") from err
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise FerlValueError(f"{jpath}: format must be {FORMAT!r}")
    if doc.get("format_version") != FORMAT_VERSION:
        raise FerlValueError(f"{jpath}: format_version {doc.get('format_version')!r} is not "
                             f"supported (expected {FORMAT_VERSION})")
    with open(wpath, "rb") as f:
        head = f.read(9)
    # safetensors: an 8-byte little-endian header length, then the JSON header
    header_len = int.from_bytes(head[:8], "little") if len(head) == 9 else -1
    if head[8:9] != b"{" or not 0 < header_len <= os.path.getsize(wpath) - 8:
        if head[:1] == b"\x80" or head[:2] == b"PK":
            raise FerlValueError(f"{wpath} is a pickle/zip payload, not safetensors; refused")
        raise FerlValueError(f"{wpath}: not a valid safetensors file (bad header)")
    digest = _need(doc, "weights_sha256", str, jpath)
    if _sha256(wpath) != digest:
        raise FerlValueError(f"{wpath}: SHA-256 does not match {JSON_NAME} (tampered file?)")
    try:
        arrays = load_file(wpath)
    except (SafetensorError, OSError, ValueError) as err:
        raise FerlValueError(f"{wpath}: not a valid safetensors file ({err})") from err
    specs = _need(doc, "policies", list, jpath)
    if doc.get("n_policies") != len(specs):
        raise FerlValueError(f"{jpath}: n_policies {doc.get('n_policies')!r} != "
                             f"{len(specs)} specs")

    def arr(key, shape=None):
        if key not in arrays:
            raise FerlValueError(f"{wpath}: missing tensor {key!r}")
        a = arrays[key]
        if shape is not None and tuple(a.shape) != tuple(shape):
            raise FerlDimension(f"{wpath}: tensor {key!r} has shape {a.shape}, the JSON says "
                                f"{tuple(shape)}")
        return a

    policies = []
    for i, s in enumerate(specs):
        where = f"{jpath} policies[{i}]"
        if not isinstance(s, dict):
            raise FerlValueError(f"{where}: must be an object")
        kind = _need(s, "type", str, where)
        obs, meta = _need(s, "observation", str, where), s.get("metadata", {})
        u_max = s.get("u_max")
        if kind == "mlp":
            layers = _need(s, "layers", list, where)
            Ws = [arr(f"p{i}.W{j}", sh) for j, sh in enumerate(layers)]
            bs = [arr(f"p{i}.b{j}", sh[:1]) for j, sh in enumerate(layers)]
            pol = MLPPolicy(Ws, bs, _need(s, "hidden_activation", str, where),
                            _need(s, "output_activation", str, where), u_max=u_max,
                            observation=obs, metadata=meta)
            # keep the float32 weights bit-identical
            import torch

            pol.weights = [torch.from_numpy(W.copy()) for W in Ws]
            pol.biases = [torch.from_numpy(b.copy()) for b in bs]
        elif kind == "linear":
            shape = _need(s, "shape", list, where)
            pol = LinearPolicy(arr(f"p{i}.K", shape), arr(f"p{i}.x_ref", shape[1:]),
                               arr(f"p{i}.u_ref", shape[:1]), u_max=u_max, observation=obs,
                               metadata=meta)
        elif kind == "tabular":
            shape = _need(s, "shape", list, where)
            bins = [arr(f"p{i}.bins{d}", (n + 1,)) for d, n in enumerate(shape[:-1])]
            pol = TabularPolicy(arr(f"p{i}.q", shape), bins, arr(f"p{i}.actions", shape[-1:]),
                                observation=obs, metadata=meta)
        else:
            raise FerlValueError(f"{where}: unknown policy type {kind!r} "
                                 f"(accepted: 'mlp', 'linear', 'tabular')")
        if pol.n_act != s.get("n_act", pol.n_act):
            raise FerlDimension(f"{where}: n_act {s.get('n_act')!r} does not match weights")
        policies.append(pol)
    bank = cls(policies)
    bank.file_metadata = doc.get("metadata", {})
    bank.versions = doc.get("versions", {})
    return bank
