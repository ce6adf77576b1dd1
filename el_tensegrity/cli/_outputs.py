"""Output paths checked before any computation: a bad ``--json``/``--plot``/``--out`` fails in a second,
with a message naming the user's path, instead of after a long simulation."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["check_output_file", "check_output_dir"]


def _writable_dir(d: Path) -> bool:
    return os.access(d, os.W_OK | os.X_OK)


def check_output_file(path, option: str, suffixes) -> Path:
    """``path`` as a :class:`Path` if a file can be written there with one of ``suffixes`` (lower case,
    with the dot); else ``ValueError("<option> <path> is not allowed: <why>")``."""
    p = Path(path)
    allowed = ", ".join(suffixes)
    if p.is_dir():
        raise ValueError(f"{option} {str(path)!r} is not allowed: it is a directory (give a file name ending in "
                         f"{allowed})")
    if p.suffix.lower() not in suffixes:
        why = "it has no suffix" if not p.suffix else f"the suffix {p.suffix!r} is not one of {allowed}"
        raise ValueError(f"{option} {str(path)!r} is not allowed: {why} (give a file name ending in {allowed})")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"{option} {str(path)!r} is not allowed: its folder {str(parent)!r} does not exist")
    if not _writable_dir(parent) or (p.exists() and not os.access(p, os.W_OK)):
        raise ValueError(f"{option} {str(path)!r} is not allowed: no permission to write there")
    return p


def check_output_dir(path, option: str) -> Path:
    """``path`` as a :class:`Path` if it is a writable folder or can be created (its parent exists and is
    writable); else ``ValueError`` naming the option and the path."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise ValueError(f"{option} {str(path)!r} is not allowed: it exists and is not a folder")
        if not _writable_dir(p):
            raise ValueError(f"{option} {str(path)!r} is not allowed: no permission to write in it")
        return p
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"{option} {str(path)!r} is not allowed: its parent folder {str(parent)!r} does not exist")
    if not _writable_dir(parent):
        raise ValueError(f"{option} {str(path)!r} is not allowed: no permission to create it in {str(parent)!r}")
    return p
