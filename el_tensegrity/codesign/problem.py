"""The co-design problem from plain arguments: :func:`make_evaluator` builds (once per process) the model
with ground and member contact, the :class:`~.design.DesignSpace` and the :class:`~.evaluate.JumpEvaluator`,
so a ``functools.partial`` of it is a picklable factory for executors (multi-start, Monte Carlo)."""

from __future__ import annotations

from ..model import build_model
from ..params import Params
from .design import DEFAULT_VARIABLES, DesignSpace
from .evaluate import JumpEvaluator

__all__ = ["make_evaluator", "table22_starts"]

_CACHE: dict = {}


def make_evaluator(names=DEFAULT_VARIABLES, base: Params | None = None, *, fidelity: str = "jointed",
                   rtol: float = 1e-6, atol: float = 1e-9) -> JumpEvaluator:
    """A :class:`JumpEvaluator` for ``names`` around ``base`` (default table 2.2), cached per process."""
    key = (tuple(names), base, fidelity, rtol, atol)
    if key not in _CACHE:
        m = build_model(fidelity=fidelity, ground=True)
        _CACHE[key] = JumpEvaluator(DesignSpace(m, names, base), rtol=rtol, atol=atol)
    return _CACHE[key]


def table22_starts(space: DesignSpace, n_seeded: int = 0, seed: int = 0, tau0: float | None = None):
    """Starts of a multi-start: table 2.2 (the base design) and ``n_seeded`` designs drawn uniformly in
    the middle half of every variable's box (reproducible with ``seed``)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    tau = space.base.motor_torque_limit_Nm if tau0 is None else tau0
    starts = [(space.x0, tau)]
    lo, hi = space.lower, space.upper
    for _ in range(n_seeded):
        starts.append((lo + (0.25 + 0.5 * rng.random(space.n)) * (hi - lo), tau))
    return starts
