"""Co-design of the robot and its jump (issue: co-design): the importable builder and ``main``.

``build(names, base)`` returns the :class:`~el_tensegrity.codesign.JumpEvaluator` of the problem (model with
ground and member contact, design space, ramp-and-release jump with exact gradients); ``main(argv)`` is
``el-tensegrity codesign`` (see ``el-tensegrity codesign --help`` and docs/co_design.md)::

    python ocp/co_design.py --vars kappa_pair,prestrain,mass_position --max-iter 10 --out codesign_run
"""

from __future__ import annotations

import sys

from el_tensegrity.codesign import DEFAULT_VARIABLES, make_evaluator, nested, simultaneous

__all__ = ["build", "solve", "main"]


def build(names=DEFAULT_VARIABLES, base=None, **kw):
    """The co-design problem's evaluator (see :func:`el_tensegrity.codesign.make_evaluator`)."""
    return make_evaluator(names, base, **kw)


def solve(names=DEFAULT_VARIABLES, base=None, method: str = "simultaneous", **kw):
    """Build and solve: a :class:`~el_tensegrity.codesign.CodesignResult`."""
    ev = build(names, base)
    return {"simultaneous": simultaneous, "nested": nested}[method](ev, **kw)


def main(argv=None) -> int:
    from el_tensegrity.cli import main as cli_main

    return cli_main(["codesign", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
