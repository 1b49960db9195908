"""Shipped pretrained policy banks: ``fc.pretrained.load(name)``.

Each entry is a folder ``ferl_ctrl/models/pretrained/<name>/`` (installed with
the package) holding

* ``bank/`` — a :class:`ferl_ctrl.PolicyBank` (safetensors + JSON; loading
  never runs code);
* ``partition.json`` — the :class:`ferl_ctrl.FuzzyPartition` the policies were
  trained for (centres, q, parameter box), absent for a single DR policy;
* ``manifest.json`` — what was trained, how (task, algorithm, configuration,
  seeds, budget), the training report's figures, and the library versions.

Nothing is downloaded: a name that is not shipped raises
:class:`ferl_ctrl.FerlValueError` listing the names that are.

Examples
--------
>>> import ferl_ctrl as fc
>>> "slung-load-L0.5" in fc.pretrained.available()
True
>>> pre = fc.pretrained.load("slung-load-L0.5")
>>> len(pre.bank), pre.manifest["task"]
(1, 'slung_load_tracking')
"""

import json
import os
import tempfile
from dataclasses import dataclass

from .exceptions import FerlValueError
from .fuzzy import FuzzyPartition
from .policy import PolicyBank

__all__ = ["Pretrained", "available", "load", "save", "root"]


def root():
    """Folder of the shipped banks (inside the installed ``ferl_ctrl.models``)."""
    import ferl_ctrl.models

    return os.path.join(os.path.dirname(ferl_ctrl.models.__file__), "pretrained")


@dataclass
class Pretrained:
    """A shipped bank with its partition and manifest."""

    name: str
    bank: PolicyBank
    partition: FuzzyPartition
    manifest: dict


def available():
    """Names of the shipped banks, sorted."""
    base = root()
    if not os.path.isdir(base):
        return []
    return sorted(d for d in os.listdir(base)
                  if os.path.isfile(os.path.join(base, d, "manifest.json")))


def load(name, path=None):
    """Load a shipped (or any saved) bank by name.

    Parameters
    ----------
    name : str
        One of :func:`available` (e.g. ``"pendulum-c10"``).
    path : str, optional
        Load from this folder instead of the shipped ones.

    Returns
    -------
    Pretrained
    """
    folder = path if path is not None else os.path.join(root(), str(name))
    if path is None and name not in available():
        raise FerlValueError(f"no pretrained bank {name!r}; shipped: {available()}")
    with open(os.path.join(folder, "manifest.json")) as fh:
        manifest = json.load(fh)
    bank = PolicyBank.load(os.path.join(folder, "bank"))
    part_file = os.path.join(folder, "partition.json")
    partition = None
    if os.path.isfile(part_file):
        with open(part_file) as fh:
            partition = FuzzyPartition.from_dict(json.load(fh))
    return Pretrained(str(name), bank, partition, manifest)


def _atomic_json(obj, path):
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(obj, fh, indent=2)
    os.replace(tmp, path)


def save(folder, bank, partition=None, manifest=None):
    """Write a bank, its partition and a manifest in the shipped layout.

    Parameters
    ----------
    folder : str
        Created if missing.
    bank : PolicyBank
    partition : FuzzyPartition, optional
    manifest : dict, optional
        JSON-serialisable description (task, algorithm, config, figures).
    """
    os.makedirs(folder, exist_ok=True)
    bank.save(os.path.join(folder, "bank"))
    if partition is not None:
        _atomic_json(partition.to_dict(), os.path.join(folder, "partition.json"))
    _atomic_json(manifest or {}, os.path.join(folder, "manifest.json"))
    for base, _, files in os.walk(folder):     # shipped data: readable by everyone
        for f in files:
            os.chmod(os.path.join(base, f), 0o644)
