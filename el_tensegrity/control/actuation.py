"""Torque profiles: what the motors do over time, as data the integrators and optimisers can read.

* :class:`PiecewiseLinear` — knot times and values, linear in between (a repeated time is a jump);
* :func:`piecewise_constant` — zero-order-hold samples as a :class:`PiecewiseLinear`.

Torques are in N·m, one column per motor (leg), positive closes the joint (decreases α).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PiecewiseLinear", "piecewise_constant"]


@dataclass
class PiecewiseLinear:
    """Torque table: knot times ``t`` (s, non-decreasing; a repeated time is a jump) and values ``U``
    (len(t) × nu, N·m).  Before the first knot the first value holds, after the last the last value."""

    t: np.ndarray
    U: np.ndarray

    def __post_init__(self):
        self.t = np.asarray(self.t, float).ravel()
        U = np.asarray(self.U, float)
        self.U = U.reshape(len(self.t), -1) if U.ndim < 2 else U
        if self.t.size < 1 or self.U.shape[0] != self.t.size:
            raise ValueError(f"PiecewiseLinear: t has {self.t.size} knots but U has {self.U.shape[0]} rows")
        if not (np.all(np.isfinite(self.t)) and np.all(np.isfinite(self.U))):
            raise ValueError("PiecewiseLinear: knot times and values must be finite")
        if np.any(np.diff(self.t) < 0):
            raise ValueError(f"PiecewiseLinear: knot times must be non-decreasing, got {self.t}")
        if np.any(np.diff(self.t)[1:] == 0) and np.any((np.diff(self.t)[:-1] == 0) & (np.diff(self.t)[1:] == 0)):
            raise ValueError("PiecewiseLinear: at most two knots may share a time (one jump)")

    def __call__(self, t: float, side: str = "right") -> np.ndarray:
        """Value at ``t``; at a jump ``side='left'`` gives the value before, ``'right'`` after."""
        tk, U = self.t, self.U
        if t < tk[0] or (t == tk[0] and side == "left"):
            return U[0].copy()
        if t > tk[-1] or (t == tk[-1] and side == "right"):
            return U[-1].copy()
        k = np.searchsorted(tk, t, side=side)  # tk[k-1] <= t < tk[k] (right) / tk[k-1] < t <= tk[k] (left)
        k = int(np.clip(k, 1, tk.size - 1))
        t0, t1 = tk[k - 1], tk[k]
        if t1 == t0:
            return (U[k] if side == "right" else U[k - 1]).copy()
        s = (t - t0) / (t1 - t0)
        return (1 - s) * U[k - 1] + s * U[k]


def piecewise_constant(t, U) -> PiecewiseLinear:
    """Zero-order-hold torque samples: ``U[k]`` holds on ``[t[k], t[k+1])``; the last sample holds on."""
    t = np.asarray(t, float).ravel()
    U = np.asarray(U, float).reshape(t.size, -1)
    tk, Uk = [t[0]], [U[0]]
    for k in range(1, t.size):
        tk += [t[k], t[k]]
        Uk += [U[k - 1], U[k]]
    return PiecewiseLinear(np.array(tk), np.array(Uk))
