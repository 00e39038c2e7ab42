"""Output folders that never lose a user's files and are never left half-written.

Every command that writes a folder (``--out DIR``) goes through two functions:

* :func:`check_out` -- called by the command BEFORE any computation: a one-line
  :class:`~cavitypde.errors.CavityInputError` (exit status 2) for a target that is ``''``, ``.``,
  ``..``, the working folder or one of its ancestors, an existing file, a symbolic link, a folder
  whose nearest existing parent is not writable, or an existing non-empty folder without
  ``overwrite=True`` (``--overwrite``).
* :func:`atomic_dir` -- a context manager yielding a temporary sibling folder ``.NAME.tmp-XXXX``.
  When the block succeeds the temporary folder becomes ``DIR``: a new or empty ``DIR`` is replaced by
  one rename; with ``overwrite=True`` an existing ``DIR`` is exchanged with the complete new folder
  (one atomic ``renameat2(RENAME_EXCHANGE)`` where the kernel offers it, otherwise two renames with
  the old folder set aside first and put back if the second rename fails), and only then is the old
  folder, now our own sibling, deleted.  A crash at any point therefore leaves the old or the new
  folder under ``DIR``, never neither.  On any exception (``KeyboardInterrupt`` and SIGTERM included)
  the temporary folder is removed and ``DIR`` is untouched.

Nothing here ever deletes a path the user typed: the only folders removed are our own temporary
folder and the old folder after it was swapped aside under ``--overwrite``.  Created folders get the
user's umask (``mkdtemp`` would give 0700).

:func:`merge_entries` is the variant of ``cavitypde demo``: it installs named entries (files or
folders) into an existing folder, replacing only entries listed in that folder's manifest (our own
earlier output) and leaving everything else alone.
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import errno
import functools
import json
import math
import os
import shutil
import signal
import tempfile
from pathlib import Path
from typing import Iterable, Iterator, Mapping, Sequence

import numpy as np

from cavitypde.errors import CavityInputError

__all__ = ["check_out", "check_out_file", "atomic_dir", "check_merge", "merge_entries", "read_manifest", "write_json", "write_csv",
           "read_csv", "jsonable"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _nonempty(folder) -> bool:
    with os.scandir(folder) as it:
        return next(it, None) is not None


def _fail(option: str, path: str, why: str) -> None:
    raise CavityInputError(f"{option} {path!r}: {why}")


def check_out(path: str | os.PathLike, overwrite: bool = False, *, option: str = "--out",
              merge: bool = False) -> Path:
    """Validate an output folder before any work; return it as a :class:`~pathlib.Path`.

    Parameters
    ----------
    path : str or path
        The folder the user asked for.
    overwrite : bool
        Accept an existing non-empty folder (it is replaced only once the new one is complete).
    option : str
        Name of the command-line option, for the message.
    merge : bool
        Accept an existing non-empty folder without ``overwrite`` (``demo``: only its own entries
        are replaced, see :func:`merge_entries`).

    Raises
    ------
    CavityInputError
        One line naming ``option``, the path and why it is refused.
    """
    s = os.fspath(path)
    try:
        return _check_out(s, overwrite, option, merge)
    except CavityInputError:
        raise
    except OSError as exc:  # e.g. a parent we may not even look into
        _fail(option, s, f"cannot be inspected: {exc.strerror or exc}")
    except ValueError as exc:  # e.g. an embedded NUL character
        _fail(option, s, f"is not a usable path: {exc}")


def _check_out(s: str, overwrite: bool, option: str, merge: bool) -> Path:
    if not s.strip():
        _fail(option, s, "empty: accepted the name of a new folder")
    p = Path(s)
    if p.name in ("", ".", "..") or s.rstrip("/").endswith(("/.", "/..")) or s.rstrip("/") in (".", ".."):
        _fail(option, s, "is '.' or '..': accepted the name of a new folder")
    if p.is_symlink():
        _fail(option, s, "is a symbolic link: accepted a folder that is not a link")
    target = Path(os.path.abspath(s))
    real = target.resolve()
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        _fail(option, s, "is the working folder or one of its ancestors: accepted a new folder")
    if p.exists() and not p.is_dir():
        _fail(option, s, "is an existing file: accepted a folder")
    if p.is_dir():
        if not merge and not overwrite and _nonempty(p):
            _fail(option, s, "exists and is not empty: accepted a new or empty folder, or add --overwrite")
        if merge and not os.access(p, os.W_OK | os.X_OK):
            _fail(option, s, "is not writable")
    _check_parent(target.parent, option, s)
    return p


def _check_parent(anc: Path, option: str, s: str) -> None:
    """The nearest existing ancestor ``anc`` of an output must be a writable folder that can hold a new
    entry (one-line error otherwise)."""
    while not anc.exists():
        if anc.is_symlink():  # dangling link on the way
            _fail(option, s, f"parent {str(anc)!r} is a broken symbolic link")
        anc = anc.parent
    if not anc.is_dir():
        _fail(option, s, f"parent {str(anc)!r} is a file: accepted a folder path")
    if not os.access(anc, os.W_OK | os.X_OK):
        _fail(option, s, f"parent folder {str(anc)!r} is not writable")
    _probe(anc, option, s)


def _probe(folder: Path, option: str, s: str) -> None:
    """Create and remove an empty folder in ``folder``: ``os.access`` is blind to read-only or virtual
    file systems (``/proc``, ``/sys``) and says yes to everything for root."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".cavitypde-probe-", dir=folder))
    except OSError as exc:
        _fail(option, s, f"folder {str(folder)!r} cannot hold a new folder: {exc.strerror or exc}")


def check_out_file(path: str | os.PathLike, overwrite: bool = False, *, option: str = "--out",
                   suffix: str | None = None) -> Path:
    """Validate an output FILE before any work (``show --out PNG``); one-line
    :class:`~cavitypde.errors.CavityInputError` for ``''``, a wrong suffix, a symbolic link, a folder,
    an existing file without ``overwrite``, or a parent that cannot hold a new file."""
    s = os.fspath(path)
    if not s.strip():
        _fail(option, s, "empty: accepted a file name")
    p = Path(s)
    if suffix is not None and (p.suffix.lower() != suffix or p.name.lower() == suffix):
        _fail(option, s, f"accepted a {suffix} path")
    try:
        if p.is_symlink():
            _fail(option, s, "is a symbolic link: accepted a plain file")
        if p.exists() and not p.is_file():
            _fail(option, s, "is a folder or not a regular file: accepted a file")
        if p.exists() and not overwrite:
            _fail(option, s, "exists: accepted a new file, or add --overwrite")
        _check_parent(Path(os.path.abspath(s)).parent, option, s)
    except CavityInputError:
        raise
    except OSError as exc:
        _fail(option, s, f"cannot be inspected: {exc.strerror or exc}")
    except ValueError as exc:
        _fail(option, s, f"is not a usable path: {exc}")
    return p


# --------------------------------------------------------------------------- atomic installation
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


@functools.lru_cache(maxsize=1)
def _renameat2():
    """libc's ``renameat2`` (Linux, glibc >= 2.28), or None."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


def _exchange(a: Path, b: Path) -> bool:
    """Atomically exchange two paths with Linux ``renameat2(RENAME_EXCHANGE)``; False where unavailable."""
    fn = _renameat2()
    if fn is None:
        return False
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextlib.contextmanager
def _signals_blocked():
    """Defer SIGINT/SIGTERM during a rename sequence (delivered right after)."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    except (AttributeError, OSError, ValueError):  # platform without pthread_sigmask
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _install(new: Path, dest: Path, overwrite: bool, option: str = "--out") -> None:
    """Put the complete folder or file ``new`` at ``dest`` (a sibling); see the module docstring."""
    with _signals_blocked():
        if not os.path.lexists(dest):
            os.rename(new, dest)
            return
        if dest.is_symlink() or (dest.is_dir() != new.is_dir()):
            raise CavityInputError(f"{option} {str(dest)!r} changed while the command ran: refused to replace it")
        if new.is_dir() and not _nonempty(dest):
            os.rename(new, dest)  # rename(2) replaces an empty folder atomically
            return
        if not overwrite:
            raise CavityInputError(f"{option} {str(dest)!r} was filled by someone else while the command ran: "
                                   "nothing written (use --overwrite)")
        if _exchange(new, dest):  # dest is now the new folder, ``new`` holds the old one
            old = new
        else:
            old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.old-", dir=dest.parent))
            os.rmdir(old)
            os.rename(dest, old)
            try:
                os.rename(new, dest)
            except BaseException:
                os.rename(old, dest)
                raise
        _remove(old)  # still with signals deferred: no half-deleted old folder left behind


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _make_tmp(parent: Path, name: str, option: str = "--out") -> Path:
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}.tmp-", dir=parent))
    except OSError as exc:  # changed since check_out, or a file system that refuses: one line, exit 2
        raise CavityInputError(f"{option} {str(parent / name)!r}: cannot create the folder: "
                               f"{exc.strerror or exc}") from None
    os.chmod(tmp, 0o777 & ~_umask())
    return tmp


@contextlib.contextmanager
def atomic_dir(out: str | os.PathLike, overwrite: bool = False, *, option: str = "--out") -> Iterator[Path]:
    """Yield a temporary folder that becomes ``out`` on success and vanishes on failure.

    ``out`` is checked with :func:`check_out` first (commands call that before computing, so the
    same check here only repeats it).  See the module docstring for the replacement rules.
    """
    out = check_out(out, overwrite, option=option)
    target = Path(os.path.abspath(out))
    tmp = _make_tmp(target.parent, target.name, option)
    try:
        yield tmp
        _install(tmp, target, overwrite, option)
    except BaseException:
        _remove(tmp)
        raise


# --------------------------------------------------------------------------- demo: merge into out/
MANIFEST = ".cavitypde-demo.json"


def read_manifest(folder: str | os.PathLike) -> list[str]:
    """Entries recorded by an earlier :func:`merge_entries` into ``folder`` (empty if none)."""
    f = Path(folder) / MANIFEST
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
        return [str(e) for e in data.get("entries", []) if _plain_name(str(e))]
    except (OSError, ValueError, AttributeError):
        return []


def _plain_name(e: str) -> bool:
    return bool(e) and e not in (".", "..", MANIFEST) and "/" not in e and os.sep not in e


def check_merge(folder: str | os.PathLike, entries: Iterable[str], overwrite: bool = False,
                option: str = "--out") -> Path:
    """Validate ``folder`` for :func:`merge_entries` before any work (one-line error if refused).

    An existing entry of the same name that the folder's manifest does not list is somebody else's:
    refused unless ``overwrite``.
    """
    p = check_out(folder, overwrite, option=option, merge=True)
    own = set(read_manifest(p)) if p.is_dir() else set()
    for e in entries:
        dest = p / e
        if os.path.lexists(dest) and e not in own and not overwrite:
            _fail(option, str(dest), "exists and was not written by this command: move it away or add --overwrite")
        if dest.is_symlink():
            _fail(option, str(dest), "is a symbolic link: refused to replace it")
    return p


@contextlib.contextmanager
def merge_entries(folder: str | os.PathLike, entries: Sequence[str], overwrite: bool = False, *,
                  option: str = "--out", label: str = "cavitypde") -> Iterator[Path]:
    """Yield a temporary folder; on success install its top-level ``entries`` into ``folder``.

    Each entry replaces an earlier one of the same name only if ``folder``'s manifest lists it (or
    ``overwrite``); others in ``folder`` are never touched.  The manifest ``.cavitypde-demo.json``
    then lists the installed entries.  An entry the block did not create is an internal error.
    """
    entries = list(entries)
    for e in entries:
        if not _plain_name(e):
            raise ValueError(f"entry {e!r} is not a plain name")
    p = check_merge(folder, entries, overwrite, option)
    target = Path(os.path.abspath(p))
    created = not target.exists()  # then an interrupted or failed run removes it again (if still empty)
    try:
        target.mkdir(parents=True, exist_ok=True)
        tmp = _make_tmp(target, MANIFEST.lstrip(".").split(".")[0], option)
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                target.rmdir()
        raise
    ok = False
    try:
        yield tmp
        missing = [e for e in entries if not os.path.lexists(tmp / e)]
        extra = sorted(set(os.listdir(tmp)) - set(entries))
        if missing or extra:
            raise RuntimeError(f"merge_entries: missing {missing}, unexpected {extra}")
        own = set(read_manifest(target))
        installed = []
        for e in entries:
            _install(tmp / e, target / e, overwrite=(e in own or overwrite), option=option)
            installed.append(e)
        previous = [e for e in read_manifest(target) if e not in installed and os.path.lexists(target / e)]
        mf = tmp / MANIFEST
        write_json(mf, {"written_by": label, "entries": installed + previous})
        os.replace(mf, target / MANIFEST)
        ok = True
    finally:
        _remove(tmp)
        if created and not ok:
            with contextlib.suppress(OSError):  # only if nothing else appeared in it meanwhile
                target.rmdir()


# --------------------------------------------------------------------------- writers
def finite_or_none(x) -> float | None:
    """``float(x)`` if it is a finite number, else None (JSON has no NaN or inf: summaries write null)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def jsonable(obj):
    """``obj`` with numpy scalars/arrays made plain and non-finite floats made ``None``."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


_jsonable = jsonable  # old name, still imported by other modules


def write_json(path: str | os.PathLike, data: Mapping) -> None:
    """Write ``data`` as indented JSON (NaN and inf become null)."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(_jsonable(data), fh, indent=2, sort_keys=False)
        fh.write("\n")


def write_csv(path: str | os.PathLike, columns: Mapping[str, Sequence[float]]) -> None:
    """Write equal-length columns to CSV with a header row, full float precision."""
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    n = {len(a) for a in arrays}
    if len(n) > 1:
        raise ValueError(f"columns of unequal length: {dict(zip(names, map(len, arrays)))}")
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*arrays):
            w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in row])


def read_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv` (lines starting with '#' are comments).

    Raises ``ValueError`` (``UnicodeDecodeError`` included) or ``IndexError`` on a malformed file.
    """
    from cavitypde.cases import read_table  # the one reader; it lives below io for the case library

    return read_table(path)
