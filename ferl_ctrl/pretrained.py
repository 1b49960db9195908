"""Shipped pretrained policy banks: ``fc.pretrained.load(name)``.

Each entry is a folder ``ferl_ctrl/models/pretrained/<name>/`` (installed with
the package) holding

* ``bank/`` — a :class:`ferl_ctrl.PolicyBank` (safetensors + JSON; loading
  never runs code);
* ``partition.json`` — the :class:`ferl_ctrl.FuzzyPartition` the policies were
  trained for (centres, q, parameter box), absent for a single DR policy;
* ``validity.json`` — optionally, the bank's :class:`ferl_ctrl.ValidityMap`
  (which policy works where, from validation rollouts; for
  :class:`ferl_ctrl.ValidatedEnsemble`);
* ``manifest.json`` — what was trained, how (task, algorithm, configuration,
  seeds, budget), the training report's figures, and the library versions.

Nothing is downloaded: a name that is not shipped raises
:class:`ferl_ctrl.FerlValueError` listing the names that are.

A bank trained by ``ferl train --model package.module:function`` records that
*model spec* in its manifest (``"model"``): the function, called with no
arguments, returns the bank's :class:`ferl_ctrl.rl.Task`.  :func:`load` gives
that task as :attr:`Pretrained.task`, but importing a module is running code,
so it imports a model only when the caller says so (``trusted=True``) or when
the spec is one of the library's own (:data:`SHIPPED_MODELS`); otherwise it
refuses with a :class:`~ferl_ctrl.FerlValueError` that says how to go on
(``trusted=True``, or the task given as ``task=``).

Examples
--------
>>> import ferl_ctrl as fc
>>> "slung-load-L0.5" in fc.pretrained.available()
True
>>> pre = fc.pretrained.load("slung-load-L0.5")
>>> len(pre.bank), pre.manifest["task"]
(1, 'slung_load_tracking')
"""

import os
import re
from dataclasses import dataclass

from . import _policy_io as io
from . import safeio
from .bank import PolicyBank
from .exceptions import FerlArgument, FerlError, FerlValueError
from .fuzzy import FuzzyPartition

__all__ = ["Pretrained", "available", "check_target", "load", "load_ref", "save", "root",
           "check_model_spec", "model_task", "MODEL_FORM", "SHIPPED_MODELS"]

MANIFEST, PARTITION, BANK, VALIDITY = "manifest.json", "partition.json", "bank", "validity.json"
_FILES = (MANIFEST, PARTITION, VALIDITY) + tuple(f"{BANK}/{n}" for n in io.BANK_FILES)
_CAPS = {MANIFEST: safeio.JSON_CAP, PARTITION: safeio.JSON_CAP, VALIDITY: safeio.VALIDITY_CAP,
         **{f"{BANK}/{n}": cap for n, cap in io.BANK_CAPS.items()}}
"""Size caps of the folder's files (:mod:`ferl_ctrl.safeio`: 64 MiB of JSON, 256 MiB of
validity map, 4 GiB of weights)."""


MODEL_FORM = "package.module:function"
"""The accepted form of a model spec (``--model``, a manifest's ``"model"``)."""

SHIPPED_MODELS = ("ferl_ctrl.models.cartpole:task", "ferl_ctrl.models.pendulum:swingup_task")
"""Model specs of the library's own tasks: :func:`load` calls them without ``trusted=True``
(they run no code but the installed library's)."""

_SPEC = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$")


def check_model_spec(spec, what="--model"):
    """A model spec checked, without importing anything: ``package.module:function``.

    Parameters
    ----------
    spec : str
        Dotted module path, a colon, and the name of a function in it.
    what : str, optional
        How the caller calls it, for the error message.

    Returns
    -------
    str
        ``spec`` with surrounding blanks removed.

    Raises
    ------
    FerlValueError
        ``spec`` is not of the form :data:`MODEL_FORM`.

    Examples
    --------
    >>> check_model_spec(" ferl_ctrl.models.cartpole:task ")
    'ferl_ctrl.models.cartpole:task'
    >>> check_model_spec("mymodels/plant.py")
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: --model 'mymodels/plant.py' is not a model spec; ...
    """
    if not isinstance(spec, str) or not _SPEC.match(spec.strip()):
        raise FerlValueError(
            f"{what} {spec!r} is not a model spec; accepted: {MODEL_FORM}, an importable "
            f"module and the function in it that returns a ferl_ctrl Task (e.g. "
            f"ferl_ctrl.models.cartpole:task or mymodels.plants:my_task)")
    return spec.strip()


def model_task(spec, what="--model"):
    """Import the model function of ``spec`` and call it: the :class:`~ferl_ctrl.rl.Task`.

    Importing a module runs its code: call this only with a spec the user
    named (a command-line option) or trusts.

    Parameters
    ----------
    spec : str
        ``package.module:function`` (:func:`check_model_spec`); the function
        takes no arguments and returns a :class:`ferl_ctrl.rl.Task`.
    what : str, optional
        How the caller calls it, for the error messages.

    Returns
    -------
    ferl_ctrl.rl.Task
        With a ``factory`` (the function itself when it gives none), so the
        task pickles to worker processes that can import the module.

    Raises
    ------
    FerlValueError
        A malformed spec, a module that cannot be imported, a missing function.
    FerlArgument
        The name is not a function, or it does not return a ``Task``.

    Examples
    --------
    >>> task = model_task("ferl_ctrl.models.cartpole:task")
    >>> task.name, task.plant.param_names
    ('cartpole-balance', ('M', 'm', 'l'))
    >>> model_task("ferl_ctrl.models.cartpole:BOX")
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlArgument: --model 'ferl_ctrl.models.cartpole:BOX' names a dict, ...
    """
    import importlib
    from dataclasses import replace

    from .rl.task import Task

    spec = check_model_spec(spec, what)
    module_name, _, func_name = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise FerlValueError(
            f"{what} {spec!r}: module {module_name!r} cannot be imported "
            f"({type(err).__name__}: {err}); install it or put its folder on PYTHONPATH "
            f"(accepted: {MODEL_FORM})") from None
    func = getattr(module, func_name, None)
    if func is None:
        raise FerlValueError(f"{what} {spec!r}: module {module_name!r} has no "
                             f"{func_name!r} (accepted: {MODEL_FORM}, a function of that "
                             f"module returning a ferl_ctrl Task)")
    if not callable(func):
        raise FerlArgument(f"{what} {spec!r} names a {type(func).__name__}, not a function; "
                           f"give {MODEL_FORM} with a function that returns a ferl_ctrl Task")
    task = func()
    if not isinstance(task, Task):
        raise FerlArgument(
            f"{what} {spec!r} returned a {type(task).__name__}, not a ferl_ctrl Task; the "
            f"function must return one (e.g. ferl_ctrl.rl.Task.from_names(plant, ...))")
    if task.factory is None:
        task = replace(task, factory=(model_task, {"spec": spec, "what": what}))
    return task


def root():
    """Folder of the shipped banks (inside the installed ``ferl_ctrl.models``).

    Examples
    --------
    >>> import os
    >>> sorted(os.listdir(os.path.join(root(), "pendulum-c10")))
    ['bank', 'manifest.json', 'partition.json', 'validity.json']
    """
    import ferl_ctrl.models

    return os.path.join(os.path.dirname(ferl_ctrl.models.__file__), "pretrained")


@dataclass
class Pretrained:
    """A shipped bank with its partition and manifest.

    Attributes
    ----------
    name : str
    bank : PolicyBank
    partition : FuzzyPartition or None
        None for a single DR policy.
    manifest : dict
        What was trained and how (``manifest.json``); the repr only summarises it.
    validity : ValidityMap or None
    path : str or None
        The folder it was loaded from.
    task : ferl_ctrl.rl.Task or None
        The task of a bank whose manifest names a model (``"model"``), else None.

    Examples
    --------
    >>> pre = load("pendulum-c10")
    >>> pre
    Pretrained('pendulum-c10'): K = 10 ddpg policies for pendulum-swingup, dt = 0.05 s
      box: l in [6, 8], m in [0.5, 2.5] (fuzzy partition); validity map of 2000 plants
      source: shipped, .../pendulum-c10 (created 2026-12-22T01:38:37Z)
      manifest: .manifest (16 entries: name, task, algo, pretrain, config, ...)
    >>> pre.name, len(pre.bank), pre.partition.n_clusters, pre.manifest["algo"]
    ('pendulum-c10', 10, 10, 'ddpg')
    >>> pre.validity
    ValidityMap(N=2000, K=10, k=7, tol=0.1)
      box: l in [6, 8], m in [0.5, 2.5]
    """

    name: str
    bank: PolicyBank
    partition: FuzzyPartition
    manifest: dict
    validity: object = None
    """The bank's :class:`ferl_ctrl.ValidityMap`, if the folder has one."""
    path: str = None
    """The folder it was loaded from (None if made in memory)."""
    task: object = None
    """The bank's :class:`~ferl_ctrl.rl.Task` when its manifest names a model (else None)."""

    @property
    def dt(self):
        """The policies' sample time (s): their metadata's, else their task's (None if unknown)."""
        seen = {float(p.metadata["dt"]) for p in self.bank
                if isinstance(getattr(p, "metadata", None), dict)
                and isinstance(p.metadata.get("dt"), (int, float))}
        if len(seen) == 1:
            return seen.pop()
        task = self.manifest.get("task") if isinstance(self.manifest, dict) else None
        if isinstance(task, str) and task in _TASK_DT:
            return float(_TASK_DT[task]())
        return None

    def __repr__(self):
        from .checks import _box_text

        m = self.manifest if isinstance(self.manifest, dict) else {}
        algo = m.get("algo")
        task = m.get("task")
        head = f"Pretrained({self.name!r}): K = {len(self.bank)}" + \
            (f" {algo}" if algo else "") + f" polic{'y' if len(self.bank) == 1 else 'ies'}" + \
            (f" for {task}" if task else "") + \
            (f", dt = {self.dt:g} s" if self.dt is not None else ", dt not recorded")
        lines = [head]
        part = self.partition
        box = None
        if part is not None and part.space is not None:
            box = f"{_box_text(part.space.bounds)} (fuzzy partition)"
        elif self.validity is not None:
            box = _box_text(self.validity.space.bounds)
        else:
            first = self.bank[0].metadata if len(self.bank) else {}
            if isinstance(first, dict) and isinstance(first.get("space"), dict):
                box = f"{_box_text(first['space'])} (domain randomisation)"
            elif isinstance(m.get("center"), dict):
                lines.append("  centre: " + ", ".join(
                    f"{k} = {v:g}" for k, v in m["center"].items() if isinstance(v, (int, float))))
        if box is not None or self.validity is not None:
            val = "" if self.validity is None else \
                f"validity map of {self.validity.n_plants} plants"
            lines.append("  box: " + "; ".join(t for t in (box, val) if t))
        where = "in memory" if self.path is None else self.path
        shipped = self.path is not None and os.path.dirname(os.path.abspath(self.path)) == \
            os.path.abspath(root())
        created = f" (created {m['created']})" if isinstance(m.get("created"), str) else ""
        lines.append(f"  source: {'shipped, ' if shipped else ''}{where}{created}")
        keys = list(m)
        shown = ", ".join(keys[:5]) + (", ..." if len(keys) > 5 else "")
        lines.append(f"  manifest: .manifest ({len(keys)} entries: {shown})")
        return "\n".join(lines)


def _pendulum_dt():
    from .models.pendulum.dynamics import DT

    return DT


def _slung_load_dt():
    from .models.slung_load.tracking import TRACK_DT

    return TRACK_DT


_TASK_DT = {"pendulum-swingup": _pendulum_dt, "slung_load_tracking": _slung_load_dt}
"""Sample time of the tasks of the shipped banks whose policies do not record one."""


def available():
    """Names of the shipped banks, sorted.

    Examples
    --------
    >>> available()
    ['cartpole-c10', 'cartpole-c8', 'pendulum-c10', 'pendulum-c30', 'pendulum-dr',
     'slung-load-L0.5', 'slung-load-L1.0']
    """
    base = root()
    if not os.path.isdir(base):
        return []
    return sorted(d for d in os.listdir(base) if not d.startswith(".")
                  and os.path.isfile(os.path.join(base, d, MANIFEST)))


def load(name, path=None, *, trusted=False, task=None):
    """Load a shipped (or any saved) bank by name.

    Reads only JSON and safetensors (never runs code unless ``trusted=True``),
    and reads one version
    of the folder: a concurrent :func:`save` is seen entirely or not at all.
    Every file is read from inside the folder (a symbolic link that leads out
    of it, or a link loop, is refused), must be a regular file (not a folder,
    FIFO or device) and is read with a size cap (64 MiB of JSON, 256 MiB for
    ``validity.json``, 4 GiB of weights).  A ``validity.json`` whose parameter
    names or bounds disagree with ``partition.json`` is refused.

    Parameters
    ----------
    name : str
        One of :func:`available` (e.g. ``"pendulum-c10"``).
    path : str, optional
        Load from this folder instead of the shipped ones.
    trusted : bool, optional
        The manifest's model spec (``"model"``, written by ``ferl train
        --model``) may be imported and called to give :attr:`Pretrained.task`.
        Without it only the library's own specs (:data:`SHIPPED_MODELS`) are.
    task : ferl_ctrl.rl.Task, optional
        The bank's task, given explicitly (nothing is imported); its plant's
        parameter names must be the partition's.

    Returns
    -------
    Pretrained

    Raises
    ------
    FerlValueError
        A manifest naming a model that is not the library's, without
        ``trusted=True`` or ``task``; a model spec that is malformed or cannot
        be imported; unknown name; a folder that is missing, lacks ``manifest.json`` or the
        bank, or holds invalid JSON, a corrupt bank, a partition or validity
        map that does not match the bank, or a file that is a link out of the
        folder, not a regular file, too large or unreadable (the message names
        the file).

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> pre = fc.pretrained.load("pendulum-c10")
    >>> ens = fc.FuzzyEnsemble(pre.bank, pre.partition)
    >>> ens.act([[3.14, 0.0]], [[7.0, 1.0]]).shape
    (1, 1)
    >>> fc.pretrained.load("pendulum-c99")
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: no pretrained bank 'pendulum-c99'; shipped: [...]
    """
    if path is None:
        if not isinstance(name, str) or name not in available():
            raise FerlValueError(f"no pretrained bank {name!r}; shipped: {available()}")
        folder = os.path.join(root(), name)
    else:
        folder = io._fspath(path, "path")
    files = io.read_snapshot(folder, _FILES, MANIFEST, "pretrained", _CAPS)
    mpath = os.path.join(folder, MANIFEST)
    if files[MANIFEST] is None:
        raise FerlValueError(f"{folder!r} is not a pretrained folder: no {MANIFEST} (it holds "
                             f"{MANIFEST}, {BANK}/ and optionally {PARTITION})")
    manifest = io.parse_json(files[MANIFEST], mpath)
    if not isinstance(manifest, dict):
        raise FerlValueError(f"{mpath}: must hold a JSON object, got "
                             f"{type(manifest).__name__}")
    bank_dir = os.path.join(folder, BANK)
    bank = io.bank_from_files(PolicyBank, bank_dir, files[f"{BANK}/{io.JSON_NAME}"],
                              files[f"{BANK}/{io.WEIGHTS_NAME}"])
    partition = None
    if files[PARTITION] is not None:
        ppath = os.path.join(folder, PARTITION)
        try:
            partition = FuzzyPartition.from_dict(io.parse_json(files[PARTITION], ppath))
        except FerlValueError:
            raise
        except (FerlError, TypeError, ValueError, KeyError) as err:
            raise FerlValueError(f"{ppath}: not a valid FuzzyPartition ({err})") from None
        if partition.n_clusters != len(bank):
            raise FerlValueError(f"{ppath}: {partition.n_clusters} centres, but the bank "
                                 f"holds {len(bank)} policies")
    validity = None
    if files[VALIDITY] is not None:
        from .validity import ValidityMap, check_validity_map

        vpath = os.path.join(folder, VALIDITY)
        try:
            validity = check_validity_map(
                ValidityMap.from_dict(io.parse_json(files[VALIDITY], vpath),
                                      space=None if partition is None else partition.space),
                len(bank))
        except FerlError as err:
            msg = str(err)
            raise FerlValueError(msg if msg.startswith(vpath) else
                                 f"{vpath}: not a valid ValidityMap for this bank ({msg})") \
                from None
    task = _bank_task(manifest, mpath, trusted, task, partition)
    return Pretrained(str(name), bank, partition, manifest, validity, path=str(folder),
                      task=task)


def _bank_task(manifest, mpath, trusted, task, partition):
    """The task of a bank: ``task`` checked, or its manifest's model (imported if allowed)."""
    from .rl.task import Task

    spec = manifest.get("model")
    if task is not None:
        if not isinstance(task, Task):
            raise FerlArgument(f"task must be a ferl_ctrl Task (the bank's task), got "
                               f"{type(task).__name__}")
    elif spec is not None:
        spec = check_model_spec(spec, f"{mpath}: model")
        if not trusted and spec not in SHIPPED_MODELS:
            raise FerlValueError(
                f"{mpath} names the model {spec!r}; loading it would import and run that "
                f"code, which load() does only when asked: pass trusted=True if you trust "
                f"this folder, or give the task explicitly (task=..., the Task that "
                f"{spec!r} returns; on the command line --model {spec})")
        task = model_task(spec, f"{mpath}: model")
    if task is not None and partition is not None and partition.space is not None and \
            tuple(task.plant.param_names) != tuple(partition.space.names):
        raise FerlValueError(f"the task's plant has parameters {task.plant.param_names}, but "
                             f"the bank's partition {partition.space.names}; give the task "
                             f"the bank was trained for")
    return task


def load_ref(ref, what="bank", *, trusted=False, task=None):
    """Load a bank given as a folder (the shipped layout) or as a shipped name.

    Parameters
    ----------
    ref : str
        A folder holding ``manifest.json`` (named after the folder), or one of
        :func:`available`.
    what : str, optional
        How the caller calls it, for the error message (e.g. ``"--from"``).
    trusted, task : optional
        As :func:`load`.

    Returns
    -------
    Pretrained

    Raises
    ------
    FerlValueError
        A folder without ``manifest.json``, or neither a folder nor a shipped name.

    Examples
    --------
    >>> load_ref("pendulum-c10").name
    'pendulum-c10'
    """
    if not isinstance(ref, (str, os.PathLike)):
        raise FerlArgument(f"{what} must be a folder or a shipped name, got "
                           f"{type(ref).__name__}")
    ref = os.fspath(ref)
    if os.path.isdir(ref):
        if not os.path.lexists(os.path.join(ref, MANIFEST)):
            raise FerlValueError(f"{what} {ref!r} is a folder without {MANIFEST}; give a "
                                 f"bank folder (ferl_ctrl.pretrained layout) or a shipped "
                                 f"name: {available()}")
        return load(os.path.basename(os.path.normpath(ref)), path=ref, trusted=trusted,
                    task=task)
    if ref not in available():
        raise FerlValueError(f"{what} {ref!r} is neither a bank folder nor a shipped bank; "
                             f"shipped: {available()}")
    return load(ref, trusted=trusted, task=task)


def check_target(folder):
    """Raise now if :func:`save` would refuse ``folder`` (call it before a long training run).

    :func:`save` replaces the whole folder, so it must be missing, empty or a
    pretrained folder (``manifest.json``, ``partition.json``, ``validity.json``,
    ``bank/``), and not a symbolic link.

    Parameters
    ----------
    folder : str or path

    Raises
    ------
    FerlValueError
        ``folder`` is a file, a symbolic link, or a folder holding anything else.

    Examples
    --------
    >>> import os, tempfile
    >>> out = tempfile.mkdtemp()
    >>> check_target(os.path.join(out, "new-bank"))            # missing: fine
    >>> with open(os.path.join(out, "notes.txt"), "w") as fh:
    ...     _ = fh.write("mine")
    >>> check_target(out)
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: ... holds ['notes.txt'], so it is not a pretrained ...
    """
    io.check_replaceable(io._fspath(folder, "folder"), {MANIFEST, PARTITION, VALIDITY, BANK},
                         "pretrained folder")


def save(folder, bank, partition=None, manifest=None, validity=None):
    """Write a bank, its partition and a manifest in the shipped layout, atomically.

    Everything is validated and encoded first, then written into a fresh
    hidden folder next to ``folder`` and swapped in: a reader sees the old or
    the new version, never a mix, and a failed or killed save leaves the old
    one.  An existing ``folder`` is replaced entirely (a ``partition.json`` of
    the old version does not survive a save with ``partition=None``); it must
    be empty or a pretrained folder.  Files are readable by everyone (0644).
    A ``folder`` that is a symbolic link is refused (nothing is written
    through a link: give the folder it points to); the old version is deleted
    only inside the folder that was swapped out, and hidden temporary folders
    ``.NAME.tmp-PID-*`` left by writers that died are removed (their process
    is gone, or they are more than an hour old).

    Parameters
    ----------
    folder : str
        Created if missing.
    bank : PolicyBank
    partition : FuzzyPartition, optional
        Must have one centre per policy.
    manifest : dict, optional
        JSON-serialisable description (task, algorithm, config, figures).
    validity : ValidityMap, optional
        Must have one column per policy.

    Examples
    --------
    Copy a shipped bank with a manifest of one's own, and load it back:

    >>> import os, tempfile
    >>> pre = load("pendulum-c10")
    >>> folder = os.path.join(tempfile.mkdtemp(), "my-bank")
    >>> save(folder, pre.bank, pre.partition, {"algo": "ddpg", "note": "a copy"})
    >>> mine = load("my-bank", path=folder)
    >>> mine.manifest, len(mine.bank), mine.validity is None
    ({'algo': 'ddpg', 'note': 'a copy'}, 10, True)
    """
    folder = io._fspath(folder, "folder")
    files = {f"{BANK}/{n}": data for n, data in io.bank_files(bank).items()}
    if partition is not None:
        if not isinstance(partition, FuzzyPartition):
            raise FerlArgument(f"partition must be a FuzzyPartition or None, got "
                                  f"{type(partition).__name__}")
        if partition.n_clusters != len(bank):
            raise FerlValueError(f"partition has {partition.n_clusters} centres but the bank "
                                 f"{len(bank)} policies; they must match")
        files[PARTITION] = io.dumps(partition.to_dict(), "partition", indent=2).encode()
    if validity is not None:
        from .validity import check_validity_map

        files[VALIDITY] = io.dumps(check_validity_map(validity, len(bank)).to_dict(),
                                   "validity").encode()
    if manifest is not None and not isinstance(manifest, dict):
        raise FerlArgument(f"manifest must be a dict or None, got "
                              f"{type(manifest).__name__}")
    files[MANIFEST] = io.dumps(manifest or {}, "manifest", indent=2).encode()
    check_target(folder)

    def write(tmp):
        io.write_files(tmp, files)
        for base, dirs, names in os.walk(tmp):     # shipped data: readable by everyone
            for d in dirs:
                os.chmod(os.path.join(base, d), 0o755)
            for f in names:
                os.chmod(os.path.join(base, f), 0o644)
        os.chmod(tmp, 0o755)

    io.write_folder(folder, write, MANIFEST, "pretrained folder")
