"""Atomic training checkpoints in safetensors (no pickled code).

A checkpoint is a flat dict of tensors (weights, targets, Adam moments,
replay buffers, best snapshots) plus one JSON text (counters, random-generator
states, histories, the configuration) stored as safetensors metadata.  It is
written to a temporary file in the same folder and renamed over the old one
(``os.replace``), so a run killed at any instant leaves either the previous or
the new checkpoint, never a torn one.  Loading never executes code.

Examples
--------
>>> import tempfile, os, torch
>>> path = os.path.join(tempfile.mkdtemp(), "run.ckpt")
>>> save(path, ({"w": torch.ones(2)}, '{"steps": 3}'))
>>> tensors, meta = load(path)
>>> tensors["w"].tolist(), meta
([1.0, 1.0], '{"steps": 3}')
"""

import os
import tempfile

from safetensors import safe_open
from safetensors.torch import load_file, save_file

__all__ = ["save", "load"]


def save(path, state):
    """Write ``(tensors, meta_json)`` to ``path`` atomically."""
    tensors, meta = state
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".ckpt", dir=folder)
    os.close(fd)
    try:
        save_file({k: v.detach().contiguous() for k, v in tensors.items()}, tmp,
                  metadata={"meta": meta})
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def load(path):
    """Read a checkpoint written by :func:`save` -> ``(tensors, meta_json)``."""
    path = os.fspath(path)
    with safe_open(path, framework="pt") as f:
        meta = f.metadata()["meta"]
    return load_file(path), meta
