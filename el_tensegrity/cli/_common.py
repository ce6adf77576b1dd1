"""Arguments shared by several sub-commands."""

from __future__ import annotations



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
    """Write ``data`` as JSON to ``path`` atomically (see :mod:`el_tensegrity.atomic`)."""
    from ..io import write_json_atomic as _write

    _write(path, data)
