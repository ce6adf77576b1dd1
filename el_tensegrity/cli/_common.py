"""What every sub-command shares: the exit codes and the errors mapped to them, typed option values,
the parameter set (preset + file), output paths checked before any work, and the run bounds.

Exit codes (:data:`EXIT_CODES`; applied by :func:`el_tensegrity.cli.main` to every command):

====  ========================================================================================================
0     ok: the run finished and every physics check passed
1     the physics said no: not converged, collapsed, not at rest, an energy/power check failed, an
      integration failed, or a run bound (step budget, wall clock) was reached — the message says which
2     bad input: an option, a parameter file, a parameter value or an output path was refused (nothing ran)
3     internal error: a bug or a broken environment (compiler, cache); the message says what, ``--traceback``
      shows where
====  ========================================================================================================

A command returns its exit code or raises; :func:`exit_code` maps an exception to its code: the CLI's own
:class:`InputError` (2) and :class:`PhysicsError` (1); the library's bad-input errors (``ValueError`` and
its subclasses ``ParameterError``, ``StaticsError``, ``TopologyError``, ``ExportError``) → 2; the
library's physics failures (``SimulationError``, ``IntegrationError``, ``RunLimitExceeded``,
``RestStateError``) → 1; anything else → 3.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

__all__ = ["EXIT_OK", "EXIT_PHYSICS", "EXIT_INPUT", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_CODES",
           "CommandError", "InputError", "PhysicsError", "exit_code", "number", "add_params_arguments",
           "load_params", "params_source", "describe_params", "check_output", "check_output_file",
           "check_output_dir", "PLOT_SUFFIXES",
           "add_bounds_arguments", "run_limits", "write_json_atomic", "allow_leading_dash"]

EXIT_OK, EXIT_PHYSICS, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT), the shell convention

#: The documented exit codes (``el-tensegrity --help``, README, docs/reliability.md).
EXIT_CODES = {
    EXIT_OK: "ok: finished, every physics check passed",
    EXIT_PHYSICS: "the physics said no: not converged, collapsed, not at rest, a check failed, the "
                  "integration failed or a run bound (--max-wall, --max-steps-per-second) was reached",
    EXIT_INPUT: "bad input: an option, parameter file, parameter value or output path was refused "
                "before anything ran",
    EXIT_INTERNAL: "internal error: a bug or a broken environment (compiler, cache); --traceback shows it",
}


def exit_codes_text() -> str:
    return "exit codes:\n" + "\n".join(f"  {k}  {v}" for k, v in EXIT_CODES.items()) + \
        f"\n  {EXIT_INTERRUPTED}  interrupted (Ctrl-C)"


# ---------------------------------------------------------------------------------------------- errors
class CommandError(Exception):
    """An error a command reports in one line; ``exit_code`` says which row of :data:`EXIT_CODES`."""

    exit_code = EXIT_INTERNAL


class InputError(CommandError, ValueError):
    """Bad input (exit code 2): the message names the option or file, the value and what is allowed."""

    exit_code = EXIT_INPUT


class PhysicsError(CommandError):
    """The physics said no (exit code 1); ``kind`` is a short tag (``"not converged"``, ``"not at rest"``,
    ``"step budget"`` …) recorded in the failure JSON."""

    exit_code = EXIT_PHYSICS

    def __init__(self, message: str, kind: str = "physics"):
        super().__init__(message)
        self.kind = kind


def _physics_classes() -> tuple:
    """The library's exceptions that mean "the physics said no" (imported when an error is mapped)."""
    import importlib

    out = []
    for mod, name in (("..sim", "SimulationError"), ("..sim", "IntegrationError"), ("..sim.limits", "RunLimitExceeded"),
                      ("..scenarios", "RestStateError")):
        try:
            cls = getattr(importlib.import_module(mod, __package__), name, None)
        except ImportError:  # pragma: no cover - a layer that failed to import is reported by its own error
            cls = None
        if isinstance(cls, type):
            out.append(cls)
    return tuple(out)


def failure_kind(exc: BaseException) -> str:
    """Short tag of a physics failure for messages and the failure JSON."""
    if isinstance(exc, PhysicsError):
        return exc.kind
    limit = getattr(exc, "limit", None)
    if limit:
        return {"max_wall_s": "wall-clock limit", "max_steps_per_second": "step budget"}.get(limit, str(limit))
    name = type(exc).__name__
    return {"RestStateError": "not at rest", "IntegrationError": "integration failed",
            "SimulationError": "integration failed"}.get(name, name)


def exit_code(exc: BaseException) -> int:
    """The exit code of an exception a command raised (see the module docstring)."""
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(exc, CommandError):
        return exc.exit_code
    if isinstance(exc, _physics_classes()):
        return EXIT_PHYSICS
    try:
        from ..codegen import CacheError
    except ImportError:  # pragma: no cover
        CacheError = ()  # noqa: N806
    if isinstance(exc, CacheError):
        return EXIT_INTERNAL
    if isinstance(exc, ValueError) and not isinstance(exc, (UnicodeError,)):
        return EXIT_INPUT
    return EXIT_INTERNAL


# ---------------------------------------------------------------------------------------------- option values
def _fmt(x: float) -> str:
    return f"{x:g}"


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False,
           unit: str = "", integer: bool = False):
    """An argparse ``type=``: a finite number (an integer with ``integer=True``) in the range
    ``[lo, hi]`` (``lo_open`` / ``hi_open`` make an end exclusive).  Refused values — NaN, inf, text, out
    of range — give argparse's one-line error and exit code 2, e.g. ``argument --duration: 'nan' is not
    allowed: must be a finite number > 0 (s)``."""
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {_fmt(lo)}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '<='} {_fmt(hi)}")
    what = "an integer" if integer else "a finite number"
    if lo is not None and hi is not None:
        rng = f" in {'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}{')' if hi_open else ']'}"
    else:
        rng = (" " + parts[0]) if parts else ""
    allowed = f"must be {what}{rng}" + (f" ({unit})" if unit else "")

    def convert(text: str):
        try:
            v = float(text)
            if integer:  # "100000" and "1e5" alike; "1.5" and "nan" are refused
                v = int(text) if text.strip().lstrip("+-").isdigit() else (int(v) if v.is_integer() else None)
        except (TypeError, ValueError, OverflowError):
            v = None
        if v is None:
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed: {allowed}")
        if not integer and not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed: {allowed}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed: {allowed}")
        if hi is not None and (v >= hi if hi_open else v > hi):
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed: {allowed}")
        return v

    convert.__name__ = "integer" if integer else "number"  # argparse names the type in its messages
    convert.allowed = allowed
    return convert


#: Option strings whose value may start with "-" (a negative number or list), collected by
#: :func:`allow_leading_dash` and rewritten to ``--opt=value`` by :func:`el_tensegrity.cli.main`.
LEADING_DASH_OPTIONS: set[str] = set()


def allow_leading_dash(*option_strings: str) -> None:
    """Let ``--values -5,30`` mean the value ``-5,30`` (argparse would read it as an option)."""
    LEADING_DASH_OPTIONS.update(option_strings)


def rewrite_leading_dash(argv: list[str]) -> list[str]:
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in LEADING_DASH_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-") \
                and argv[i + 1][1:2] not in ("", "-") and not argv[i + 1][1:2].isalpha():
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def refuse_non_finite(args, parser) -> None:
    """Refuse NaN / inf in any float option (every command, including ones using a plain ``type=float``)."""
    for action in parser._actions:  # noqa: SLF001 - argparse has no public accessor
        v = getattr(args, action.dest, None)
        vals = v if isinstance(v, (list, tuple)) else [v]
        for x in vals:
            if isinstance(x, float) and not math.isfinite(x):
                opt = action.option_strings[-1] if action.option_strings else action.dest
                raise InputError(f"{opt} = {x!r} is not allowed: must be a finite number")


# ---------------------------------------------------------------------------------------------- parameters
DEFAULT_PRESET = "optimal"


def add_params_arguments(ap) -> None:
    ap.add_argument("--preset", default=None, help="parameter preset: standard (table 2.1) or optimal (table "
                    "2.2); default optimal, or the file's own 'preset = ...' key")
    ap.add_argument("--params", metavar="FILE.toml", help="TOML parameter file: its values override the "
                    "preset (a 'preset = \"...\"' key in the file names its base; it must agree with an "
                    "explicit --preset)")
    ap.add_argument("--fidelity", default="jointed", choices=["jointed", "lumped"], help="leg model")


def read_params_file(path: str, option: str = "--params") -> dict:
    """The file's key-value table (its ``preset`` key included), refused with :class:`InputError` naming
    ``option`` and the path for anything that is not a readable TOML file."""
    from ..params import ParameterError, read_toml

    p = Path(path)
    if p.is_dir():
        raise InputError(f"{option} = {path!r} is not allowed: it is a directory; give a TOML file")
    if not p.exists():
        raise InputError(f"{option} = {path!r} is not allowed: no such file")
    try:
        return read_toml(p)
    except ParameterError as exc:
        raise InputError(f"{option}: {exc}") from None
    except OSError as exc:
        raise InputError(f"{option} = {path!r} cannot be read: {exc.strerror or exc}") from None


def load_params(args):
    """The run's :class:`~el_tensegrity.params.Params`: the preset (``--preset``, else the file's
    ``preset`` key, else ``optimal``) with the ``--params`` file's values on top.  An explicit ``--preset``
    that contradicts the file's ``preset`` key is refused.  Where the values came from is kept on ``args``
    (:func:`params_source`, :func:`describe_params`)."""
    from ..params import ParameterError, Params, preset

    cli_preset = getattr(args, "preset", None)
    path = getattr(args, "params", None)
    table: dict = {}
    if path:
        table = dict(read_params_file(path))
    file_preset = table.pop("preset", None)
    if file_preset is not None and cli_preset is not None and file_preset != cli_preset:
        raise InputError(f"--preset {cli_preset} contradicts preset = {file_preset!r} in {path}: drop one of them")
    name = cli_preset or file_preset or DEFAULT_PRESET
    origin = "--preset" if cli_preset else ("the file's preset key" if file_preset else "default")
    try:
        base = preset(name)
        params = Params.from_dict(table, base=base) if table else base
    except ParameterError as exc:
        where = f"{path}: " if path and not str(exc).startswith(str(path)) else ""
        raise InputError(f"{'--params ' if path else '--preset '}{where}{exc}") from None
    args._params_source = {"preset": name, "preset_from": origin, "file": path,
                           "overrides": {k: getattr(params, k) for k in table}}
    return params


def params_source(args) -> dict:
    """``{preset, preset_from, file, overrides}`` of the last :func:`load_params` on ``args``."""
    return dict(getattr(args, "_params_source", {}) or {})


def describe_params(args) -> str:
    """One line: ``parameters: preset optimal (default) + 2 values from o.toml: a = 1, b = 2``."""
    s = params_source(args)
    if not s:
        return "parameters: (not loaded)"
    text = f"parameters: preset {s['preset']} ({s['preset_from']})"
    ov = s.get("overrides") or {}
    if s.get("file"):
        text += f" + {len(ov)} value{'s' if len(ov) != 1 else ''} from {s['file']}"
        if ov:
            text += ": " + ", ".join(f"{k} = {v!r}" for k, v in list(ov.items())[:6]) + (" …" if len(ov) > 6 else "")
    return text


# ---------------------------------------------------------------------------------------------- output paths
#: Figure formats matplotlib's Agg backend writes (by file suffix).
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")


def _probe_writable(directory: Path) -> str | None:
    """None if a file can be created in ``directory`` (tried, then removed), else why not."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".el_tensegrity-probe-", dir=directory)
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    try:
        os.unlink(tmp)
    except OSError:  # pragma: no cover - removing what was just created
        pass
    return None


def check_output(path, option: str, *, directory: bool = False, suffixes=None) -> Path:
    """Refuse an output path before any work starts, with :class:`InputError` (exit code 2) naming
    ``option`` and the user's ``path``: a file wanted where a directory is (or a directory wanted where a
    file is), a suffix not in ``suffixes`` (lower case, with the dot; matters for figures, whose format is
    the suffix), a parent folder that does not exist (a directory ``--out`` may itself be new: its parent
    must exist), a folder in which nothing can be created (probed by creating and removing a file, which
    also catches read-only file systems, where ``os.access`` says yes to root)."""
    p = Path(path)
    shown = f"{option} {str(path)!r} is not allowed"
    if str(path) == "":
        raise InputError(f"{shown}: give a {'folder' if directory else 'file'} name")
    if directory:
        if p.exists():
            if not p.is_dir():
                raise InputError(f"{shown}: it exists and is not a folder")
            target = p
        else:
            target = p.parent if str(p.parent) else Path(".")
            if not target.is_dir():
                raise InputError(f"{shown}: its parent folder {str(target)!r} does not exist")
    else:
        if p.is_dir():
            hint = f" (give a file name ending in {', '.join(suffixes)})" if suffixes else ""
            raise InputError(f"{shown}: it is a directory{hint}")
        if suffixes is not None and p.suffix.lower() not in suffixes:
            why = "it has no suffix" if not p.suffix else f"the suffix {p.suffix!r} is not one of {', '.join(suffixes)}"
            raise InputError(f"{shown}: {why} (give a file name ending in {', '.join(suffixes)})")
        target = p.parent if str(p.parent) else Path(".")
        if not target.is_dir():
            what = "is a file, not a folder" if target.exists() else "does not exist"
            raise InputError(f"{shown}: its folder {str(target)!r} {what}")
    why = _probe_writable(target)
    if why is not None:
        raise InputError(f"{shown}: no permission to write in {str(target)!r} ({why})")
    return p


def check_output_file(path, option: str, suffixes=None) -> Path:
    """:func:`check_output` for a file (``suffixes``: the allowed ones, e.g. ``(".png",)``)."""
    return check_output(path, option, suffixes=suffixes)


def check_output_dir(path, option: str) -> Path:
    """:func:`check_output` for a folder that may not exist yet (its parent must)."""
    return check_output(path, option, directory=True)


def write_json_atomic(path, data) -> None:
    """Write ``data`` as JSON to ``path`` atomically (see :mod:`el_tensegrity.io`)."""
    from ..io import write_json_atomic as _write

    _write(path, data)


# ---------------------------------------------------------------------------------------------- run bounds
def add_bounds_arguments(ap, *, steps: bool = True) -> None:
    """``--max-wall SECONDS`` (and, for commands that integrate, ``--max-steps-per-second N``)."""
    from ..sim.limits import DEFAULT_MAX_STEPS_PER_SECOND

    ap.add_argument("--max-wall", type=number(0, lo_open=True, unit="s"), default=None, metavar="SECONDS",
                    help="wall-clock limit of the whole computation; reaching it ends the run with exit code 1 "
                         "and says where it stopped (default: none)")
    if steps:
        ap.add_argument("--max-steps-per-second", type=number(1, integer=True), metavar="N",
                        default=DEFAULT_MAX_STEPS_PER_SECOND,
                        help="integrator step budget per simulated second (default "
                             f"{DEFAULT_MAX_STEPS_PER_SECOND:g}); exhausting it ends the run with exit code 1 "
                             "and the time reached")


def run_limits(args):
    """The context manager that bounds every simulation and solve of this command
    (:func:`el_tensegrity.sim.limits.run_limits`) from ``--max-wall`` / ``--max-steps-per-second``."""
    from ..sim.limits import run_limits as _limits

    return _limits(max_wall_s=getattr(args, "max_wall", None),
                   max_steps_per_second=getattr(args, "max_steps_per_second", None))
