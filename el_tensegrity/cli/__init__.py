"""Command-line interface ``el-tensegrity``: a thin shell over the Python API.

Sub-commands live in this package, one module each (``info``, ``formfind``, ``sweep``, ``simulate``,
``cache``), discovered automatically (modules starting with ``_`` are helpers): a module defines ``NAME`` (the sub-command), ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from .. import __version__


def _commands():
    mods = []
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{__name__}.{info.name}"))
    return mods


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="el-tensegrity", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"el_tensegrity {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _commands():
        sp = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(sp)
        sp.set_defaults(_run=mod.run)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if not getattr(args, "command", None):
        ap.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except Exception as exc:  # noqa: BLE001 - the CLI reports errors in one line
        from ..params import ParameterError
        from ..topology import TopologyError

        if isinstance(exc, (ParameterError, TopologyError, ValueError, FileNotFoundError)):
            print(f"el-tensegrity {args.command}: error: {exc}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
