"""Physics checks of a CLI run: each a value against a tolerance; a failed one makes the command exit 1.

Exit codes of the commands that check: 0 = every check passed, 1 = the physics said no (a check failed;
the figures are still printed and written), 2 = bad input (see :func:`el_tensegrity.cli.main`).
"""

from __future__ import annotations

import math
import sys

EXIT_CHECK_FAILED = 1


def check(value, tolerance: float) -> dict:
    """``{value, tolerance, passed}`` with ``passed`` = ``value`` finite and ≤ ``tolerance``."""
    v = float(value)
    return {"value": v, "tolerance": float(tolerance), "passed": bool(math.isfinite(v) and v <= tolerance)}


def report(command: str, checks: dict) -> int:
    """Print one line per failed check on stderr; return the exit code (0 or :data:`EXIT_CHECK_FAILED`)."""
    failed = {k: c for k, c in checks.items() if not c["passed"]}
    for k, c in failed.items():
        print(f"el-tensegrity {command}: CHECK FAILED: {k} = {c['value']:.3e} exceeds its tolerance "
              f"{c['tolerance']:.1e}", file=sys.stderr)
    return EXIT_CHECK_FAILED if failed else 0


def summary_line(checks: dict) -> str:
    return "  checks: " + ", ".join(f"{k} {'ok' if c['passed'] else 'FAILED'} ({c['value']:.1e} <= "
                                    f"{c['tolerance']:.0e})" for k, c in checks.items())
