"""Checkpoint files of long runs: a JSON header that can be checked without loading the state, then a pickle.

Layout of ``checkpoint.pkl`` (binary)::

    CAVITYPDE-CHECKPOINT 1\\n                 magic line and format version
    {"meta": {...}, "payload_bytes": n, "payload_sha256": "..."}\\n     one line of JSON
    <n bytes: pickle (protocol 4) of the state object>

:func:`read_meta` reads the first two lines only: a command compares the stored arguments in ``meta``
with the new ones (and refuses a folder that is not a checkpoint) before anything is unpickled or
computed.  :func:`read_checkpoint` checks the payload's length and SHA-256 (a truncated or altered file
is refused with one line) before unpickling it.  :func:`write_checkpoint` writes a temporary file in
the same folder, flushes it to disk and renames it over the old checkpoint (``os.replace``): a crash
while writing leaves the previous checkpoint whole.

Unpickling runs code named in the file: resume only from checkpoints you (or this program) wrote.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from pathlib import Path
from typing import Any, Mapping

from cavitypde.errors import CavityInputError
from cavitypde.io.output import jsonable

__all__ = ["MAGIC", "write_checkpoint", "read_meta", "read_checkpoint", "is_checkpoint"]

MAGIC = b"CAVITYPDE-CHECKPOINT 1\n"
PROTOCOL = 4
_MAX_HEADER = 1 << 22  # 4 MB: a header line longer than this is not ours


def write_checkpoint(path: str | os.PathLike, state: Any, meta: Mapping) -> Path:
    """Pickle ``state`` with the JSON-able ``meta`` into ``path`` atomically (tmp + fsync + os.replace)."""
    path = Path(path)
    payload = pickle.dumps(state, protocol=PROTOCOL)
    header = json.dumps({"meta": jsonable(dict(meta)), "payload_bytes": len(payload),
                         "payload_sha256": hashlib.sha256(payload).hexdigest()}, sort_keys=True)
    tmp = path.with_name(f".{path.name}.part")
    with open(tmp, "wb") as fh:
        fh.write(MAGIC)
        fh.write(header.encode("utf-8") + b"\n")
        fh.write(payload)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def _header(fh, path: Path, option: str) -> dict:
    if fh.read(len(MAGIC)) != MAGIC:
        raise CavityInputError(f"{option} {str(path)!r} is not a cavitypde checkpoint")
    line = fh.readline(_MAX_HEADER)
    try:
        head = json.loads(line.decode("utf-8"))
        if not isinstance(head, dict) or not isinstance(head.get("meta"), dict):
            raise ValueError("no meta")
        int(head["payload_bytes"]), str(head["payload_sha256"])
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        raise CavityInputError(f"{option} {str(path)!r}: the checkpoint's header is damaged") from None
    return head


def _open(path, option):
    path = Path(path)
    try:
        return path, open(path, "rb")
    except OSError as exc:
        raise CavityInputError(f"{option} {str(path)!r}: cannot read the checkpoint: {exc.strerror or exc}") from None


def is_checkpoint(path: str | os.PathLike) -> bool:
    """True if ``path`` is a file that starts like a checkpoint."""
    try:
        with open(path, "rb") as fh:
            return fh.read(len(MAGIC)) == MAGIC
    except OSError:
        return False


def read_meta(path: str | os.PathLike, *, option: str = "--resume") -> dict:
    """The ``meta`` mapping of a checkpoint (nothing unpickled); one-line
    :class:`~cavitypde.errors.CavityInputError` naming ``option`` if it is not one."""
    path, fh = _open(path, option)
    with fh:
        return _header(fh, path, option)["meta"]


def read_checkpoint(path: str | os.PathLike, *, option: str = "--resume") -> tuple[dict, Any]:
    """``(meta, state)`` of a checkpoint, its payload checked (length, SHA-256) before unpickling."""
    path, fh = _open(path, option)
    with fh:
        head = _header(fh, path, option)
        payload = fh.read()
    if len(payload) != head["payload_bytes"] or hashlib.sha256(payload).hexdigest() != head["payload_sha256"]:
        raise CavityInputError(f"{option} {str(path)!r}: the checkpoint is truncated or damaged "
                               f"({len(payload)} of {head['payload_bytes']} bytes, checksum mismatch)")
    try:
        state = pickle.loads(payload)
    except Exception as exc:  # a class that no longer exists, an incompatible version
        raise CavityInputError(f"{option} {str(path)!r}: the checkpoint cannot be loaded by this version "
                               f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    return head["meta"], state
