"""Safe file primitives: every file ferl_ctrl reads or writes goes through here.

Public so that code built on the toolbox (the paper's reproduction in
:mod:`ferl_ctrl.experiments` among it) writes its results with the same rules:
:func:`write_file`, :func:`write_folder`, :func:`write_files`, :func:`read_json` and
:func:`dumps`.

One place for the rules of the file layer, used by :mod:`ferl_ctrl.pretrained`,
:class:`ferl_ctrl.PolicyBank` (``_policy_io``), the validity maps,
:mod:`ferl_ctrl.rl.checkpoint` and the experiment writers.

Reading
    :func:`read_snapshot` (several files of one folder, one consistent version)
    and :func:`read_file` (one file) open every file relative to a handle of the
    folder they were given, one path component at a time with ``O_NOFOLLOW``: a
    symbolic link inside that folder is followed only while it stays inside it
    (a link to ``/dev/zero``, to another folder's ``manifest.json`` or to
    ``../other-bank`` is refused, a link loop is refused after
    :data:`MAX_LINKS` links).  Files are opened with ``O_NONBLOCK`` (a FIFO
    never blocks), checked with ``fstat`` to be regular files (not a folder,
    FIFO, device or socket) and read with a size cap that the format justifies
    (:data:`JSON_CAP`, :data:`VALIDITY_CAP`, :data:`WEIGHTS_CAP`,
    :data:`CHECKPOINT_CAP`).  Every ``OSError`` becomes a
    :class:`~ferl_ctrl.FerlValueError` naming the file and what is expected.

Writing
    :func:`write_folder` builds a folder in a fresh hidden sibling
    ``.NAME.tmp-PID-HEX`` and swaps it in (``renameat2(RENAME_EXCHANGE)`` on
    Linux, otherwise rename aside and in); :func:`write_file` writes a file to
    ``.NAME.tmp-PID-HEX`` and renames it over ``NAME``.  **A target that is a
    symbolic link is refused** with a typed error (it is never written through,
    and the link is left as it is): save to the folder it points to, or remove
    the link.  The old version is deleted only inside the entry that was
    swapped out (sentinel first, through a handle of that folder opened with
    ``O_NOFOLLOW``; a link that a concurrent process put there is unlinked, never
    followed).

Leftovers
    A writer killed mid-save leaves its ``.NAME.tmp-PID-HEX`` (or
    ``.NAME.old-PID-HEX``) entry.  The next save of ``NAME`` removes every such
    entry whose process ``PID`` no longer runs on this machine, or that is older
    than :data:`STALE_SECONDS` (one hour: a save writes for seconds, so such an
    entry is dead even if its PID was reused); entries of live writers are
    left alone (:func:`clean_stale`).

JSON
    :func:`parse_json` (typed errors, no NaN/Infinity, UTF-8 only) and
    :func:`dumps` (checked before anything is written).
"""

import errno
import json
import math
import os
import platform
import re
import secrets
import shutil
import stat
import time

import numpy as np

from .exceptions import FerlArgument, FerlValueError

__version__ = "0.1.0"
"""The package's version (``ferl_ctrl.__version__``), kept on the ground floor so
that every writer can stamp it without importing the package's face."""

MiB = 2 ** 20
GiB = 2 ** 30

JSON_CAP = 64 * MiB
"""Largest JSON metadata file read (``manifest.json``, ``partition.json``, ``bank.json``,
result summaries): the shipped ones are below 20 KiB."""

VALIDITY_CAP = 256 * MiB
"""Largest ``validity.json``: about 20 bytes per offset, so 10^5 plants x 100 policies."""

WEIGHTS_CAP = 4 * GiB
"""Largest ``weights.safetensors`` (the shipped banks hold < 3 MiB)."""

CHECKPOINT_CAP = 16 * GiB
"""Largest training checkpoint: 30 agents with a full 10^6-transition replay buffer
each stay below 4 GiB."""

MAX_LINKS = 40
"""Symbolic links followed while resolving one path (as Linux's ``MAXSYMLINKS``)."""

STALE_SECONDS = 3600.0
"""Age after which a writer's hidden temporary entry counts as dead whatever its PID."""

READ_TIMEOUT = 5.0
"""Seconds a reader keeps retrying while the folder is being swapped."""

_O_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_O_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_O_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_O_DIRECTORY = getattr(os, "O_DIRECTORY", 0)
_READ_FLAGS = os.O_RDONLY | _O_NOFOLLOW | _O_NONBLOCK | _O_CLOEXEC


# ---------------------------------------------------------------- paths and errors

def fspath(path, what):
    """``path`` as an absolute str (links not resolved); typed error if it is not a path."""
    try:
        text = os.fspath(path)
    except TypeError:
        raise FerlArgument(f"{what} must be a str or os.PathLike path, got "
                           f"{type(path).__name__} {path!r}") from None
    if isinstance(text, bytes):
        try:
            text = os.fsdecode(text)
        except UnicodeDecodeError:      # pragma: no cover - surrogateescape decodes anything
            raise FerlValueError(f"{what} {path!r} is not a decodable path") from None
    if "\x00" in text:
        raise FerlValueError(f"{what} {text!r} holds a NUL character; give a file system path")
    if not text:
        raise FerlValueError(f"{what} is an empty path; give a file or folder name")
    return os.path.abspath(text)


_REASONS = {
    errno.ENOENT: "does not exist",
    errno.EACCES: "cannot be read or written (permission denied)",
    errno.EPERM: "cannot be read or written (operation not permitted)",
    errno.ELOOP: "is a symbolic link loop (or a chain of too many links)",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOTDIR: "has a path component that is not a folder",
    errno.ENAMETOOLONG: "is a name too long for the file system",
    errno.ENXIO: "is not a regular file (a socket or a device without a reader)",
    errno.EIO: "cannot be read (input/output error)",
    errno.ENOSPC: "cannot be written (no space left on the device)",
    errno.EROFS: "cannot be written (read-only file system)",
    errno.EDQUOT: "cannot be written (disk quota exceeded)",
}


def typed(err, where, expected):
    """A :class:`~ferl_ctrl.FerlValueError` for ``OSError`` ``err`` on ``where``."""
    reason = _REASONS.get(err.errno) or (err.strerror or type(err).__name__)
    return FerlValueError(f"{where} {reason}; {expected}")


def _kind(mode):
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    return "not a regular file"


# ---------------------------------------------------------------- reading

def _is_link(name, dfd):
    try:
        os.readlink(name, dir_fd=dfd)
        return True
    except OSError:
        return False


def _outside(where, target, root, what):
    return FerlValueError(
        f"{where} is a symbolic link to {target!r}, outside {root!r}; a {what} is read "
        f"only from inside its folder (copy the file in instead of linking it)")


def open_in(root_fd, root, root_real, rel, what, want_dir=False):
    """File descriptor of ``rel`` ("/"-separated) below folder handle ``root_fd``.

    Links are followed only while they stay below ``root`` (whose resolved path
    is ``root_real``); the final file is opened with ``O_NONBLOCK``.

    Returns
    -------
    int or None
        An open descriptor (the caller closes it), or None if ``rel`` does not exist.

    Raises
    ------
    FerlValueError
        A link out of the folder or a link loop, a file in a folder's place, or
        an ``OSError`` (permission denied, ...), naming the file.
    """
    where = os.path.join(root, *rel.split("/"))
    pending = [c for c in rel.split("/") if c not in ("", ".")]
    stack, hops = [], 0
    try:
        while pending:
            name = pending.pop(0)
            if name == "..":
                if not stack:
                    raise FerlValueError(f"{where} leads outside {root!r}; a {what} is read "
                                         f"only from inside its folder")
                os.close(stack.pop())
                continue
            cur = stack[-1] if stack else root_fd
            last = not pending
            flags = _READ_FLAGS | (_O_DIRECTORY if (want_dir or not last) else 0)
            try:
                fd = os.open(name, flags, dir_fd=cur)
            except FileNotFoundError:
                return None
            except OSError as err:
                if err.errno in (errno.ELOOP, errno.ENOTDIR, errno.EMLINK) and \
                        _is_link(name, cur):
                    hops += 1
                    if hops > MAX_LINKS:
                        raise FerlValueError(
                            f"{where} is a symbolic link loop (more than {MAX_LINKS} links); "
                            f"a {what} holds regular files") from None
                    target = os.readlink(name, dir_fd=cur)
                    if os.path.isabs(target):
                        if target.rstrip("/") == root_real:
                            inside = ""
                        elif target.startswith(root_real.rstrip("/") + "/"):
                            inside = target[len(root_real.rstrip("/")) + 1:]
                        else:
                            raise _outside(where, target, root, what) from None
                        for fd_ in stack:
                            os.close(fd_)
                        stack = []
                        pending = inside.split("/") + pending
                    else:
                        pending = target.split("/") + pending
                    pending = [c for c in pending if c not in ("", ".")]
                    continue
                if err.errno == errno.ENOTDIR:
                    raise FerlValueError(
                        f"{where}: {name!r} on its path is a file, not a folder; a {what} "
                        f"holds a folder there") from None
                raise typed(err, where, f"a {what} is read from regular files") from None
            if last:
                return fd
            stack.append(fd)
        return os.dup(stack[-1] if stack else root_fd)     # rel named the folder itself
    finally:
        for fd_ in stack:
            os.close(fd_)


def read_fd(fd, where, cap, what):
    """Bytes of the open file ``fd``: a regular file of at most ``cap`` bytes."""
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise FerlValueError(f"{where} is a folder, not a file; a {what} is a regular file")
        if not stat.S_ISREG(st.st_mode):
            raise FerlValueError(f"{where} is {_kind(st.st_mode)}, not a regular file; a "
                                 f"{what} is read only from a regular file")
        if st.st_size > cap:
            raise FerlValueError(f"{where} is {st.st_size} bytes, more than the {cap} bytes "
                                 f"a {what} may have (truncate or regenerate it)")
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(16 * MiB, cap + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > cap:
                raise FerlValueError(f"{where} grew beyond the {cap} bytes a {what} may have "
                                     f"while being read")
        return b"".join(chunks)
    except OSError as err:
        raise typed(err, where, f"a {what} is a readable regular file") from None


def _open_root(path, what):
    """Descriptor of folder ``path`` (a link given as ``path`` itself is followed)."""
    try:
        return os.open(path, os.O_RDONLY | _O_DIRECTORY | _O_CLOEXEC | _O_NONBLOCK)
    except NotADirectoryError:
        raise FerlValueError(f"{path!r} is a file, not a {what} folder") from None
    except FileNotFoundError:
        raise
    except OSError as err:
        raise typed(err, repr(path), f"give a readable {what} folder") from None


def read_file(path, cap, what, root=None):
    """Bytes of one file, read from inside the folder that holds it (see the module).

    Parameters
    ----------
    path : str or path
    cap : int
        Largest size accepted, in bytes.
    what : str
        What the file is, for messages ("checkpoint", "results file").
    root : str, optional
        The folder the caller was given, an ancestor of ``path``: links are
        then followed only while they stay inside ``root`` (by default: inside
        ``path``'s own folder).

    Raises
    ------
    FerlValueError
        Missing, a link out of the folder or a loop, not a regular file,
        beyond ``cap``, or unreadable; the message names the file.
    """
    path = fspath(path, what)
    folder, base = os.path.split(path)
    if root is not None:
        root = fspath(root, what)
        rel = os.path.relpath(path, root)
        if rel == ".." or rel.startswith(".." + os.sep) or os.path.isabs(rel):
            raise FerlValueError(f"{path!r} is not inside {root!r}")
        folder, base = root, rel.replace(os.sep, "/")
    try:
        dfd = _open_root(folder, what)
    except FileNotFoundError:
        raise FerlValueError(f"{what} {path!r} does not exist (nor does its folder)") from None
    try:
        fd = open_in(dfd, folder, os.path.realpath(folder), base, what)
        if fd is None:
            raise FerlValueError(f"{what} {path!r} does not exist")
        try:
            return read_fd(fd, path, cap, what)
        finally:
            os.close(fd)
    finally:
        os.close(dfd)


def read_snapshot(path, names, sentinel, what, caps=None):
    """Read files ``names`` (relative, "/"-separated) of one version of folder ``path``.

    Parameters
    ----------
    path : str
        Absolute folder path (a link given here is followed: it is the caller's).
    names : sequence of str
    sentinel : str
        The file a writer deletes first when it discards a version.
    what : str
        How the folder is called in messages ("policy bank", "pretrained").
    caps : dict, optional
        ``{name: bytes}``; :data:`JSON_CAP` for a ``.json`` name, else
        :data:`WEIGHTS_CAP`, by default.

    Returns
    -------
    dict
        name -> bytes, or None for a file the version does not have.

    Raises
    ------
    FerlValueError
        ``path`` missing or not a folder, or a file that is not a readable
        regular file inside the folder within its cap.
    """
    caps = dict(caps or {})
    if not (_O_DIRECTORY and os.open in os.supports_dir_fd):   # pragma: no cover - not POSIX
        return _read_by_path(path, names, what, caps)
    deadline = time.monotonic() + READ_TIMEOUT
    while True:
        try:
            dfd = _open_root(path, what)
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
        try:
            real = os.path.realpath(path)
            out = {}
            for n in names:
                cap = caps.get(n, JSON_CAP if n.endswith(".json") else WEIGHTS_CAP)
                fd = open_in(dfd, path, real, n, f"{what} file")
                if fd is None:
                    out[n] = None
                    continue
                try:
                    out[n] = read_fd(fd, os.path.join(path, *n.split("/")), cap, f"{what} file")
                finally:
                    os.close(fd)
            try:
                os.stat(sentinel, dir_fd=dfd, follow_symlinks=False)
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


def _read_by_path(path, names, what, caps):  # pragma: no cover - platforms without dir_fd
    """:func:`read_snapshot` without directory handles: the same checks, by path."""
    if not os.path.isdir(path):
        raise FerlValueError(f"{what} folder {path!r} does not exist or is not a folder")
    real = os.path.realpath(path)
    out = {}
    for n in names:
        f = os.path.join(path, *n.split("/"))
        if not os.path.lexists(f):
            out[n] = None
            continue
        target = os.path.realpath(f)
        if os.path.commonpath([real, target]) != real:
            raise _outside(f, target, path, f"{what} file")
        try:
            fd = os.open(target, os.O_RDONLY | _O_NONBLOCK | getattr(os, "O_BINARY", 0))
        except OSError as err:
            raise typed(err, f, f"a {what} file is a readable regular file") from None
        try:
            cap = caps.get(n, JSON_CAP if n.endswith(".json") else WEIGHTS_CAP)
            out[n] = read_fd(fd, f, cap, f"{what} file")
        finally:
            os.close(fd)
    return out


# ---------------------------------------------------------------- leftovers

_STALE = re.compile(r"^\.(?P<base>.+)\.(?:tmp|old)-(?P<pid>\d+)-[0-9a-f]{8}$")


def hidden(path, tag):
    """The hidden sibling ``.NAME.TAG-PID-HEX`` of ``path`` (``tag``: "tmp" or "old")."""
    parent, base = os.path.split(path)
    return os.path.join(parent, f".{base}.{tag}-{os.getpid()}-{secrets.token_hex(4)}")


def _alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return pid > 0              # exists (another user's), or not a pid at all
    return True


def clean_stale(folder, base=None, now=None):
    """Remove the hidden temporary entries of dead writers in ``folder``.

    An entry ``.BASE.tmp-PID-HEX`` or ``.BASE.old-PID-HEX`` (a folder or a
    file; never a link) is removed when process ``PID`` is not running on this
    machine, or when it is older than :data:`STALE_SECONDS`.

    Parameters
    ----------
    folder : str
    base : str, optional
        Only the entries of this name (all names by default).
    now : float, optional
        The current time (``time.time()``).

    Returns
    -------
    list of str
        The entries removed.
    """
    now = time.time() if now is None else now
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _STALE.match(entry.name)
        if not m or (base is not None and m.group("base") != base):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if stat.S_ISLNK(st.st_mode):
            continue                            # not ours: writers never make links
        if _alive(int(m.group("pid"))) and now - st.st_mtime < STALE_SECONDS:
            continue
        try:
            if stat.S_ISDIR(st.st_mode):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
            removed.append(entry.name)
        except OSError:
            pass                                # another cleaner got there first
    return removed


# ---------------------------------------------------------------- writing

def refuse_link(path, what):
    """Raise if ``path`` is a symbolic link (writers never write through one)."""
    if os.path.islink(path):
        try:
            target = os.readlink(path)
        except OSError:                         # pragma: no cover - removed meanwhile
            target = "?"
        if not os.path.exists(path):
            raise FerlValueError(f"{path!r} is a broken link (to {target!r}); a {what} is "
                                 f"written to a real path (pick another path or remove the "
                                 f"link)")
        raise FerlValueError(
            f"{path!r} is a symbolic link to {target!r}; a {what} is never written through a "
            f"link (it would replace the link and damage its target): give the real path "
            f"{os.path.realpath(path)!r}, or remove the link")


def check_replaceable(path, allowed, what):
    """Refuse to replace anything at ``path`` but an empty folder or one of ours.

    A symbolic link is refused (:func:`refuse_link`), a file too, and a folder
    holding any entry not in ``allowed`` (the writer's own names).
    """
    refuse_link(path, what)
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
        except OSError as err:
            raise typed(err, repr(path), f"a {what} replaces only a folder it can read") \
                from None
    else:
        raise FerlValueError(f"could not check {path!r}: too many concurrent writers")
    extra = sorted(e for e in entries if e not in allowed and not e.endswith(".tmp"))
    if extra:
        raise FerlValueError(
            f"{path!r} exists and holds {extra[:5]}, so it is not a {what} (which holds only "
            f"{sorted(allowed)}); refusing to replace it: pick a new or empty folder"
        )


def _makedirs(folder, what):
    try:
        os.makedirs(folder, exist_ok=True)
    except FileExistsError:
        raise FerlValueError(f"{folder!r} exists and is not a folder; a {what} needs a "
                             f"folder there") from None
    except OSError as err:
        raise typed(err, repr(folder), f"a {what} needs a writable folder") from None


_EXCHANGE = [None]   # libc renameat2, False once known to be unavailable


def _exchange(a, b):
    """Atomically swap entries ``a`` and ``b``; False if ``b`` is missing or unsupported."""
    if _EXCHANGE[0] is None:
        _EXCHANGE[0] = False
        if _O_DIRECTORY and platform.system() == "Linux":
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


def discard(entry, sentinel):
    """Delete the swapped-out version at ``entry``, only inside it.

    The sentinel goes first (through a handle of the folder opened with
    ``O_NOFOLLOW``, so readers of that version retry); a link that a concurrent
    process put there is unlinked itself, never followed.
    """
    try:
        st = os.lstat(entry)
    except FileNotFoundError:
        return
    if not stat.S_ISDIR(st.st_mode):            # a link or a file: remove that entry only
        try:
            os.unlink(entry)
        except OSError:
            pass
        return
    try:
        dfd = os.open(entry, os.O_RDONLY | _O_DIRECTORY | _O_NOFOLLOW | _O_CLOEXEC)
    except OSError:
        dfd = None
    if dfd is not None:
        try:
            os.unlink(sentinel, dir_fd=dfd)     # a link named so is removed, not its target
        except OSError:
            pass
        finally:
            os.close(dfd)
    shutil.rmtree(entry, ignore_errors=True)    # never follows links (fd-based on Linux)


def write_folder(path, write, sentinel, what="folder"):
    """Build a folder with ``write(tmp)`` and swap it in at ``path`` atomically.

    ``path`` must not be a symbolic link (refused, see the module); stale
    temporary folders of dead writers of ``path`` are removed first.
    """
    parent, base = os.path.split(path)
    refuse_link(path, what)
    _makedirs(parent, what)
    clean_stale(parent, base)
    tmp = hidden(path, "tmp")
    try:
        os.mkdir(tmp, 0o700)
    except OSError as err:
        raise typed(err, repr(parent), f"a {what} is written into a writable folder") from None
    try:
        write(tmp)
        for _ in range(10000):
            refuse_link(path, what)                  # a link put there meanwhile
            if _exchange(tmp, path):                 # tmp now holds the old entry
                discard(tmp, sentinel)
                return
            try:
                os.rename(tmp, path)                 # path missing (or an empty folder)
                return
            except OSError as err:
                if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
            if _EXCHANGE[0] is False and os.path.isdir(path):
                aside = hidden(path, "old")
                try:
                    os.rename(path, aside)
                except FileNotFoundError:            # another writer moved it: try again
                    continue
                try:
                    os.rename(tmp, path)
                except OSError as err:               # another writer got in between
                    if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                        raise
                    discard(aside, sentinel)
                    continue
                discard(aside, sentinel)
                return
        raise FerlValueError(f"could not swap in {path!r}: too many concurrent writers")
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise typed(err, repr(path), f"a {what} is written to a writable folder") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_files(folder, files):
    """Write {relative name: bytes} into a fresh private folder (sub-folders created)."""
    for name, data in files.items():
        target = os.path.join(folder, *name.split("/"))
        os.makedirs(os.path.dirname(target), exist_ok=True)
        fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _O_NOFOLLOW | _O_CLOEXEC,
                     0o644)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def _fsync_dir(folder):
    try:
        fd = os.open(folder, os.O_RDONLY | _O_DIRECTORY | _O_CLOEXEC)
    except OSError:                 # pragma: no cover - not on every platform
        return
    try:
        os.fsync(fd)
    except OSError:                 # pragma: no cover
        pass
    finally:
        os.close(fd)


def write_file_with(path, produce, what="file", mode=0o644):
    """Atomically write file ``path`` by ``produce(tmp)``, which writes the file ``tmp``.

    ``path`` must not be a symbolic link nor a folder (typed errors); the file
    is written to a hidden sibling, made ``mode`` and renamed over ``path``
    (a reader sees the old or the new file).  Stale temporary files of dead
    writers of ``path`` are removed first.
    """
    path = fspath(path, what)
    folder, base = os.path.split(path)
    refuse_link(path, what)
    if os.path.isdir(path):
        raise FerlValueError(f"{path!r} is a folder; a {what} is a file (give a file name)")
    _makedirs(folder, what)
    clean_stale(folder, base)
    tmp = hidden(path, "tmp")
    try:
        produce(tmp)
        os.chmod(tmp, mode)
        refuse_link(path, what)
        os.replace(tmp, path)
        _fsync_dir(folder)
    except OSError as err:
        raise typed(err, repr(path), f"a {what} is written to a writable folder") from None
    finally:
        if os.path.lexists(tmp):
            try:
                os.unlink(tmp)
            except OSError:         # pragma: no cover
                pass


def write_file(path, data, what="file", mode=0o644):
    """Atomically write ``data`` (bytes, or str as UTF-8) to file ``path``.

    See :func:`write_file_with`.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")

    def produce(tmp):
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _O_NOFOLLOW | _O_CLOEXEC,
                     0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    write_file_with(path, produce, what, mode)


# ---------------------------------------------------------------- JSON

def _reject_constant(name):
    raise ValueError(f"{name} is not JSON (non-finite numbers are not allowed)")


def _finite_float(text):
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} overflows a double (non-finite numbers are not allowed)")
    return value


def parse_json(data, where):
    """Parse JSON bytes of file ``where``; typed error for anything invalid."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise FerlValueError(f"{where}: not valid JSON (not UTF-8 text: {err})") from None
    if text.startswith("\ufeff"):
        text = text[1:]
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except RecursionError:
        raise FerlValueError(f"{where}: not valid JSON (nested too deeply)") from None
    except ValueError as err:   # JSONDecodeError is a ValueError
        raise FerlValueError(f"{where}: not valid JSON ({err})") from None


def read_json(path, cap=JSON_CAP, what="JSON file", root=None, missing=False):
    """Parsed JSON of file ``path`` (:func:`read_file` then :func:`parse_json`).

    With ``missing=True`` a file that does not exist (nor its folder) gives None.
    """
    path = fspath(path, what)
    if missing and not os.path.lexists(path):
        return None
    return parse_json(read_file(path, cap, what, root), path)


def jsonable(value, where, nonfinite="raise"):
    """``value`` as plain JSON data (arrays to lists); typed error for anything else.

    ``nonfinite="raise"`` refuses NaN and infinities with a typed error;
    ``nonfinite="null"`` writes them as None (a result's missing value).
    """
    if nonfinite not in ("raise", "null"):
        raise FerlArgument(f"nonfinite must be 'raise' or 'null', got {nonfinite!r}")
    return _plain(value, where, nonfinite == "null")


def _plain(value, where, null):
    if isinstance(value, dict):
        return {str(k): _plain(v, f"{where}[{k!r}]", null) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{where}[{i}]", null) for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist(), where, null)
    if isinstance(value, np.generic):
        return _plain(value.item(), where, null)
    if isinstance(value, float) and not math.isfinite(value):
        if null:
            return None
        raise FerlValueError(f"{where} holds {value!r}; JSON data must be finite numbers "
                             f"(use None for a missing value)")
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise FerlArgument(
        f"{where} must be JSON data (dict, list, str, number, bool, None, arrays), "
        f"got {type(value).__name__}"
    )


def dumps(obj, where, indent=1, nonfinite="raise"):
    """JSON text of ``obj``, checked before anything is written (:func:`jsonable`)."""
    obj = jsonable(obj, where, nonfinite)
    try:
        return json.dumps(obj, indent=indent, allow_nan=False)
    except (ValueError, RecursionError) as err:   # pragma: no cover - jsonable checks
        raise FerlValueError(f"{where} is not JSON data ({err})") from None


def write_json(path, obj, indent=1, nonfinite="null", what=None):
    """Atomically write ``obj`` as JSON (and a final newline) to file ``path``.

    The one JSON writer of results, reports and summaries: :func:`dumps` (NaN and
    infinities as ``null`` by default: a result's missing value) then
    :func:`write_file` (a symbolic link at ``path`` is refused).

    Examples
    --------
    >>> import json, os, tempfile, numpy as np
    >>> from ferl_ctrl import safeio
    >>> path = os.path.join(tempfile.mkdtemp(), "r.json")
    >>> safeio.write_json(path, {"rate": np.float64(0.25), "missing": float("nan")})
    >>> json.load(open(path))
    {'rate': 0.25, 'missing': None}
    """
    name = what or os.path.basename(os.fspath(path))
    write_file(path, dumps(obj, name, indent, nonfinite) + "\n", name)


def save_figure(fig, path, dpi=120, what=None):
    """Atomically save matplotlib figure ``fig`` to file ``path`` (format from its suffix).

    Examples
    --------
    >>> import os, tempfile, matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from ferl_ctrl import safeio
    >>> fig, ax = plt.subplots()
    >>> path = os.path.join(tempfile.mkdtemp(), "f.png")
    >>> safeio.save_figure(fig, path)
    >>> open(path, "rb").read(4)[1:]
    b'PNG'
    >>> plt.close(fig)
    """
    name = what or os.path.basename(os.fspath(path))
    fmt = os.path.splitext(os.fspath(path))[1].lstrip(".") or "png"
    write_file_with(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt), name)


def versions(**extra):
    """Versions stamped into every file ferl_ctrl writes (banks, reports, checkpoints).

    Parameters
    ----------
    **extra : str
        Further packages' versions to record, by name (e.g.
        ``safetensors=safetensors.__version__``).

    Returns
    -------
    dict
        ``{"ferl_ctrl", "numpy", "torch", *extra, "python"}`` to version strings.

    Examples
    --------
    >>> from ferl_ctrl import safeio
    >>> sorted(safeio.versions(safetensors="0.7.0"))
    ['ferl_ctrl', 'numpy', 'python', 'safetensors', 'torch']
    """
    import torch

    return {"ferl_ctrl": __version__, "numpy": np.__version__, "torch": torch.__version__,
            **{k: str(v) for k, v in extra.items()}, "python": platform.python_version()}
