"""Atomic file writes: every result, cache entry, export and figure goes through here.

A file is written to a temporary name in the target folder, flushed and fsync'ed, given the permission
bits of the file it replaces (0o644 for a new one), moved over the target with :func:`os.replace`, and the
folder is fsync'ed so the rename survives a crash.  Readers see the old file or the new one, never a
half-written one; on any error the temporary file is removed and the old file is untouched.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "write_text_atomic", "write_bytes_atomic", "write_json_atomic", "jsonable"]


def _fsync_dir(directory: Path) -> None:
    try:  # best effort: not possible on every platform
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


@contextmanager
def atomic_path(path, suffix: str | None = None):
    """Context manager yielding a temporary :class:`Path` beside ``path``; write the file there.

    On a clean exit the temporary file is fsync'ed and renamed over ``path``; on an exception it is
    removed.  ``suffix`` (default: the target's) matters for writers that pick a format by extension.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = path.stat().st_mode & 0o7777
    except FileNotFoundError:
        mode = 0o644
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix if suffix is not None else
                               (path.suffix or ".tmp"), dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def write_text_atomic(path, text: str) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)


def write_bytes_atomic(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def jsonable(v):
    """Plain-JSON form of ``v``: numpy scalars/arrays to Python, tuples to lists, non-finite floats to None
    (JSON has no NaN or inf: a missing value is ``null``, never an invalid file)."""
    import math

    import numpy as np

    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(float(v)) else None
    if isinstance(v, np.ndarray):
        return [jsonable(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    return v


def write_json_atomic(path, data, **kw) -> None:
    """``data`` as indented, key-sorted JSON; see :func:`jsonable` for NaN and numpy values."""
    text = json.dumps(jsonable(data), indent=2, sort_keys=True, allow_nan=False, **kw) + "\n"
    write_text_atomic(path, text)
