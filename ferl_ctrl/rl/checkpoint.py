"""Atomic, verified training checkpoints in safetensors (no pickled code).

A checkpoint is a flat dict of tensors (weights, targets, Adam moments,
replay buffers, best snapshots) plus one JSON text (counters, random-generator
states, histories, the configuration) stored as safetensors metadata, with a
SHA-256 over every tensor's name, dtype, shape and bytes and over the JSON
text.  It is written to a temporary file ``.NAME.tmp-PID-HEX`` in the same
folder and renamed over the old one (``os.replace``, ``ferl_ctrl.safeio``), so
a run killed at any instant leaves either the previous or the new checkpoint,
never a torn one; the temporary files of runs that died are removed by the
next save.  A checkpoint path that is a symbolic link is refused (never
written through).

:func:`load` reads the file once (one open file, so a writer replacing it
concurrently cannot mix two versions) without following a link out of its
folder, refusing anything but a regular file (a FIFO or a device) and files
beyond ``ferl_ctrl.safeio.CHECKPOINT_CAP`` (16 GiB); it parses it with safetensors,
and checks the format, the hash, that every tensor is finite and, given
``required``, that the tensor set is complete and of the right shapes;
anything else is a :class:`~ferl_ctrl.FerlValueError` naming the file and
saying how to restart from scratch.  Loading never executes code.
:func:`read_meta` reads the JSON text alone from the header, without the
tensors (not verified: for progress reports of a run still writing its
checkpoints).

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
import re
import stat
import struct
import time

import torch

from .. import safeio
from ..exceptions import FerlArgument, FerlValueError

__all__ = ["save", "load", "read_meta", "refusal", "restart_hint", "FORMAT"]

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
    path = safeio.fspath(path, "checkpoint path")
    _clean_legacy(os.path.dirname(path))
    safeio.write_file_with(path, lambda tmp: save_file(
        tensors, tmp, metadata={"format": FORMAT, "meta": meta,
                                "sha256": _digest(tensors, meta)}), "checkpoint")


_LEGACY = re.compile(r"^\.tmp-[A-Za-z0-9_]{8}\.ckpt$")


def _clean_legacy(folder):
    """Remove the ``.tmp-XXXXXXXX.ckpt`` files of older versions' writers (> 1 h old)."""
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    now = time.time()
    for e in entries:
        try:
            if _LEGACY.match(e.name) and e.is_file(follow_symlinks=False) and \
                    now - e.stat(follow_symlinks=False).st_mtime > safeio.STALE_SECONDS:
                os.unlink(e.path)
        except OSError:
            pass


def restart_hint(path):
    """How to start the training of checkpoint ``path`` from scratch (for messages)."""
    return (f"to start this training from scratch, delete {os.fspath(path)!r} (or run with "
            f"resume=False / another --checkpoint-dir)")


def refusal(path, err):
    """``err`` as a :class:`~ferl_ctrl.FerlValueError` naming checkpoint ``path``, with the
    :func:`restart_hint`."""
    path = os.fspath(path)
    msg = str(err)
    if path not in msg:
        msg = f"checkpoint {path!r}: {msg}"
    if "from scratch" not in msg:
        msg = f"{msg}; {restart_hint(path)}"
    return FerlValueError(msg)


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


def load(path, required=None):
    """Read and verify a checkpoint written by :func:`save` -> ``(tensors, meta_json)``.

    Parameters
    ----------
    path : str or path
    required : dict, optional
        ``{tensor name: shape or None}`` the reader needs: a missing tensor, or
        one of another shape (``None``: any shape), is refused by name.

    Raises
    ------
    FerlValueError
        Missing, empty, truncated or foreign file (e.g. a pickle), a link out of
        its folder, not a regular file, larger than
        ``ferl_ctrl.safeio.CHECKPOINT_CAP`` (16 GiB), broken header, wrong format, hash
        mismatch, non-finite tensors, or a missing or misshapen ``required``
        tensor; the message names the file and says how to restart from scratch.
    """
    from safetensors.torch import load as st_load

    path = safeio.fspath(path, "checkpoint path")
    try:
        data = safeio.read_file(path, safeio.CHECKPOINT_CAP, "checkpoint")
    except FerlValueError as err:
        raise FerlValueError(f"checkpoint {path!r} cannot be read: {err}; "
                             f"{restart_hint(path)}") from None
    try:
        info = _header(data, len(data), path)
    except FerlValueError as err:
        raise refusal(path, err) from None
    what = f"checkpoint {path!r}"
    try:
        tensors = st_load(data)
    except Exception as err:  # safetensors raises its own error types for corrupt data
        raise refusal(path, f"{what} holds corrupt tensor data: {err}") from None
    meta = info["meta"]
    if _digest(tensors, meta) != info["sha256"]:
        raise refusal(path, f"{what} is corrupt: its SHA-256 does not match its contents")
    bad = [k for k, v in tensors.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise refusal(path, f"{what} holds non-finite tensors {bad[:5]}")
    if required is not None:
        check_tensors(tensors, required, path)
    return tensors, meta


def check_tensors(tensors, required, path):
    """Raise unless ``tensors`` holds every name of ``required`` with its shape.

    Parameters
    ----------
    tensors : dict of str -> torch.Tensor
    required : dict of str -> tuple or None
    path : str
        The checkpoint, for the message.
    """
    missing = sorted(n for n in required if n not in tensors)
    if missing:
        raise refusal(path, f"checkpoint {os.fspath(path)!r} lacks the tensors {missing[:5]}"
                            f"{' ...' if len(missing) > 5 else ''} ({len(missing)} of "
                            f"{len(required)} required); it was not written by this trainer "
                            f"or was edited")
    for name, shape in required.items():
        if shape is not None and tuple(tensors[name].shape) != tuple(shape):
            raise refusal(path, f"checkpoint {os.fspath(path)!r}: tensor {name!r} has shape "
                                f"{tuple(tensors[name].shape)}, this trainer needs "
                                f"{tuple(shape)}")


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
    path = safeio.fspath(path, "checkpoint path")
    try:
        head, size = _read_head(path)
    except FerlValueError as err:
        raise FerlValueError(f"checkpoint {path!r} cannot be read: {err}") from None
    return _header(head, size, path)["meta"]


def _read_head(path):
    """The first bytes of checkpoint ``path`` (length and header) and its size."""
    apath = safeio.fspath(path, "checkpoint")
    folder, base = os.path.split(apath)
    try:
        dfd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as err:
        raise safeio.typed(err, repr(folder), "a checkpoint is in a readable folder") from None
    try:
        fd = safeio.open_in(dfd, folder, os.path.realpath(folder), base, "checkpoint")
    finally:
        os.close(dfd)
    if fd is None:
        raise FerlValueError(f"{apath!r} does not exist")
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise FerlValueError(f"{apath!r} is {safeio._kind(st.st_mode)}, not a regular file")
        head = os.read(fd, 8)
        if len(head) == 8:
            (n,) = struct.unpack("<Q", head)
            if n <= _MAX_HEADER:
                while len(head) < 8 + n:
                    chunk = os.read(fd, 8 + n - len(head))
                    if not chunk:
                        break
                    head += chunk
        return head, st.st_size
    except OSError as err:
        raise safeio.typed(err, repr(apath), "a checkpoint is a readable regular file") from None
    finally:
        os.close(fd)
