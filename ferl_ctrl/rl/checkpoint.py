"""Atomic, verified training checkpoints in safetensors (no pickled code).

A checkpoint is a flat dict of tensors (weights, targets, Adam moments,
replay buffers, best snapshots) plus one JSON text (counters, random-generator
states, histories, the configuration) stored as safetensors metadata, with a
SHA-256 over every tensor's name, dtype, shape and bytes and over the JSON
text.  It is written to a temporary file in the same folder and renamed over
the old one (``os.replace``), so a run killed at any instant leaves either the
previous or the new checkpoint, never a torn one.

:func:`load` reads the file once (one ``read`` of the whole file, so a writer
replacing it concurrently cannot mix two versions), parses it with
safetensors, and checks the format, the hash and that every tensor is finite;
anything else is a :class:`~ferl_ctrl.FerlValueError` naming the file.
Loading never executes code.  :func:`read_meta` reads the JSON text alone
from the header, without the tensors (not verified: for progress reports of a
run still writing its checkpoints).

Examples
--------
>>> import tempfile, os, torch
>>> path = os.path.join(tempfile.mkdtemp(), "run.ckpt")
>>> save(path, ({"w": torch.ones(2)}, '{"steps": 3}'))
>>> tensors, meta = load(path)
>>> tensors["w"].tolist(), meta
([1.0, 1.0], '{"steps": 3}')
"""

import hashlib
import json
import os
import struct
import tempfile

import torch

from ..exceptions import FerlArgument, FerlValueError

__all__ = ["save", "load", "read_meta", "FORMAT"]

FORMAT = "ferl-checkpoint-1"
"""Format tag stored in every checkpoint."""

_MAX_HEADER = 100 * 2**20


def _digest(tensors, meta):
    h = hashlib.sha256()
    for name in sorted(tensors):
        t = tensors[name].detach().contiguous().cpu()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    h.update(meta.encode())
    return h.hexdigest()


def save(path, state):
    """Write ``(tensors, meta_json)`` to ``path`` atomically, with its hash.

    Parameters
    ----------
    path : str or path
    state : tuple (dict of str -> torch.Tensor, str)
        The tensors and a JSON text.
    """
    from safetensors.torch import save_file

    try:
        tensors, meta = state
    except (TypeError, ValueError) as err:
        raise FerlArgument(f"state must be (tensors, meta_json), got {type(state).__name__}") \
            from err
    if not isinstance(meta, str):
        raise FerlArgument(f"the checkpoint's meta must be a JSON str, got {type(meta).__name__}")
    tensors = {k: v.detach().contiguous() for k, v in tensors.items()}
    bad = [k for k, v in tensors.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise FerlValueError(f"refusing to checkpoint non-finite tensors {bad[:5]}")
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".ckpt", dir=folder)
    os.close(fd)
    try:
        save_file(tensors, tmp, metadata={"format": FORMAT, "meta": meta,
                                          "sha256": _digest(tensors, meta)})
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _header(head, size, path):
    """The checked ``__metadata__`` of a checkpoint from its first bytes ``head``."""
    what = f"checkpoint {path!r}"
    if size < 8:
        raise FerlValueError(f"{what} is empty or truncated ({size} bytes); a "
                             "safetensors checkpoint starts with an 8-byte header length")
    (n,) = struct.unpack("<Q", head[:8])
    if n > _MAX_HEADER or 8 + n > size:
        raise FerlValueError(f"{what} is not a ferl checkpoint (header length {n} for a file of "
                             f"{size} bytes: truncated, or another format such as a pickle)")
    try:
        header = json.loads(head[8:8 + n])
        info = header.get("__metadata__") or {}
    except (ValueError, AttributeError, RecursionError):
        raise FerlValueError(f"{what} has a broken safetensors header") from None
    if not isinstance(info, dict) or info.get("format") != FORMAT or \
            not isinstance(info.get("meta"), str) or not isinstance(info.get("sha256"), str):
        raise FerlValueError(
            f"{what} is not a {FORMAT} file (its metadata has format "
            f"{info.get('format') if isinstance(info, dict) else None!r}; it must hold "
            "'format', 'meta' and 'sha256')"
        )
    return info


def load(path):
    """Read and verify a checkpoint written by :func:`save` -> ``(tensors, meta_json)``.

    Raises
    ------
    FerlValueError
        Missing, empty, truncated or foreign file (e.g. a pickle), broken
        header, wrong format, hash mismatch or non-finite tensors; the
        message names the file.
    """
    from safetensors.torch import load as st_load

    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as err:
        raise FerlValueError(f"checkpoint {path!r} cannot be read: {err}") from None
    info = _header(data, len(data), path)
    what = f"checkpoint {path!r}"
    try:
        tensors = st_load(data)
    except Exception as err:  # safetensors raises its own error types for corrupt data
        raise FerlValueError(f"{what} holds corrupt tensor data: {err}") from None
    meta = info["meta"]
    if _digest(tensors, meta) != info["sha256"]:
        raise FerlValueError(f"{what} is corrupt: its SHA-256 does not match its contents")
    bad = [k for k, v in tensors.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise FerlValueError(f"{what} holds non-finite tensors {bad[:5]}")
    return tensors, meta


def read_meta(path):
    """The JSON text of a checkpoint, read from its header alone.

    Only the header is read (not the tensors), so this is fast on a large
    checkpoint and safe while a run replaces it (the rename is atomic), but
    the hash is **not** verified: use it to report progress, and
    :func:`load` to resume.

    Raises
    ------
    FerlValueError
        Missing, empty, truncated or foreign file, broken header or wrong
        format; the message names the file.

    Examples
    --------
    >>> import tempfile, os, torch
    >>> path = os.path.join(tempfile.mkdtemp(), "run.ckpt")
    >>> save(path, ({"w": torch.zeros(1000)}, '{"steps": 3}'))
    >>> read_meta(path)
    '{"steps": 3}'
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
            if len(head) == 8:
                (n,) = struct.unpack("<Q", head)
                if n <= _MAX_HEADER:
                    head += fh.read(n)
            size = os.fstat(fh.fileno()).st_size
    except OSError as err:
        raise FerlValueError(f"checkpoint {path!r} cannot be read: {err}") from None
    return _header(head, size, path)["meta"]
