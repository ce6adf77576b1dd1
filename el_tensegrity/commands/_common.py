"""Arguments shared by several sub-commands."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path


def add_params_arguments(ap) -> None:
    ap.add_argument("--preset", default="optimal", help="parameter preset: standard (table 2.1) or optimal "
                    "(table 2.2); default optimal")
    ap.add_argument("--params", metavar="FILE.toml", help="TOML parameter file (overrides the preset)")
    ap.add_argument("--fidelity", default="jointed", choices=["jointed", "lumped"], help="leg model")


def load_params(args):
    from ..params import load_toml, preset

    if getattr(args, "params", None):
        return load_toml(args.params)
    return preset(args.preset)


def write_json_atomic(path, data) -> None:
    """Write ``data`` as JSON to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=2, sort_keys=True)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
