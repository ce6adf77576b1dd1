"""Command-line interface ``el-tensegrity``: a thin shell over the Python API.

Sub-commands live in this package, one module each, discovered automatically (modules starting with ``_``
are helpers): a module defines ``NAME`` (the sub-command), ``HELP`` (one line), ``add_arguments(parser)``
and ``run(args) -> int`` (its exit code).

:func:`main` applies one exit-code table to every command (``_common.EXIT_CODES``): 0 ok, 1 the
physics said no, 2 bad input, 3 internal error (130: interrupted).  A command returns its code or raises;
``_common.exit_code`` maps the exception (the CLI's ``InputError`` / ``PhysicsError``, the library's
``ValueError`` family → 2, ``SimulationError`` / ``RunLimitExceeded`` / ``RestStateError`` → 1, anything
else → 3), and the message is one line on stderr naming the command.  Shared pieces a command uses
(``_common``): ``number(...)`` argparse types that refuse NaN/inf/out-of-range values, ``load_params``
(preset + file, with its provenance), ``check_output`` (output paths checked before any work),
``add_bounds_arguments`` / ``run_limits`` (``--max-wall``, ``--max-steps-per-second``).  Whatever a
command does, ``main`` also refuses NaN/inf in any float option and, when a physics failure ends a command
that was given ``--json PATH``, writes a failure record there (``{"status": "failed", "exit_code",
"failure": {kind, message}}``) so a batch of runs can be tallied from its JSON files.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import traceback

from .. import __version__
from . import _common
from ._common import EXIT_INPUT, EXIT_INTERNAL, EXIT_PHYSICS, exit_code, exit_codes_text


def _commands():
    mods = []
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{__name__}.{info.name}"))
    return mods


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="el-tensegrity", description=__doc__.splitlines()[0],
                                 epilog=exit_codes_text(), formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"el_tensegrity {__version__}")
    ap.add_argument("--traceback", action="store_true", help="on an error, also print the Python traceback")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _commands():
        sp = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP, epilog=exit_codes_text(),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(sp)
        sp.add_argument("--traceback", action="store_true", default=argparse.SUPPRESS,
                        help="on an error, also print the Python traceback")
        sp.set_defaults(_run=mod.run, _parser=sp)
    return ap


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 2000 else text[:1997] + "..."


def _write_failure_json(args, code: int, exc: BaseException) -> None:
    """A failure record at the command's ``--json`` path (best effort: never hides the error itself)."""
    path = getattr(args, "json", None)
    if not path or code not in (EXIT_PHYSICS, EXIT_INTERNAL):
        return
    rec = {"command": args.command, "status": "failed", "exit_code": code,
           "failure": {"kind": _common.failure_kind(exc) if code == EXIT_PHYSICS else "internal error",
                       "type": type(exc).__name__, "message": _one_line(exc)},
           "params_source": _common.params_source(args)}
    for attr in ("limit", "bound", "used", "t_reached", "t_fail", "t_last"):
        v = getattr(exc, attr, None)
        if isinstance(v, (int, float, str)):
            rec["failure"][attr] = v
    try:
        _common.write_json_atomic(path, rec)
    except Exception:  # noqa: BLE001 - the original error is what the user must see
        pass


def main(argv=None) -> int:
    ap = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = ap.parse_args(_common.rewrite_leading_dash(argv))
    except SystemExit as exc:  # argparse printed its message (bad option: 2) or the help / version (0)
        return exc.code if isinstance(exc.code, int) else EXIT_INPUT
    if not getattr(args, "command", None):
        ap.print_help()
        return EXIT_INPUT
    name = f"el-tensegrity {args.command}"
    try:
        _common.refuse_non_finite(args, args._parser)
        return int(args._run(args) or 0)
    except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - every error becomes one line and a code
        code = exit_code(exc)
        label = {EXIT_INPUT: "error", EXIT_PHYSICS: "failed", EXIT_INTERNAL: "internal error"}.get(code, "interrupted")
        if code == EXIT_PHYSICS:
            label = f"failed ({_common.failure_kind(exc)})"
        msg = _one_line(exc) if code != EXIT_INTERNAL else f"{type(exc).__name__}: {_one_line(exc)}"
        print(f"{name}: {label}: {msg}", file=sys.stderr)
        if code == EXIT_INTERNAL and not (args.traceback or os.environ.get("EL_TENSEGRITY_TRACEBACK")):
            print(f"{name}: this is a bug or a broken environment; rerun with --traceback for details",
                  file=sys.stderr)
        if args.traceback or os.environ.get("EL_TENSEGRITY_TRACEBACK"):
            traceback.print_exception(exc, file=sys.stderr)
        _write_failure_json(args, code, exc)
        return code


def entry() -> None:
    """The console script ``el-tensegrity``: :func:`main`, then a fast exit with its code.

    Once the command has finished (its files written atomically, its output printed), the interpreter's
    normal shutdown only frees memory: the symbolic model and CasADi's objects, ≈ 0.15 s of a 2-3 s
    simulate process.  So the exit handlers run (``atexit``: e.g. the removal of private build
    directories), the standard streams are flushed, and the process ends with ``os._exit``.  Not while another
    thread is alive (it might still be writing): then the normal exit."""
    code = main()
    import threading

    if threading.active_count() > 1:
        sys.exit(code)
    import atexit

    atexit._run_exitfuncs()
    if "logging" in sys.modules:
        sys.modules["logging"].shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken stream (e.g. `| head`): nothing more to say
            pass
    os._exit(code)


if __name__ == "__main__":
    entry()
