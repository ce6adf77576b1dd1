r"""Torque profiles: what the motors do over time, as data the integrators and optimisers can read.

* :class:`PiecewiseLinear` — knot times and values, linear in between (a repeated time is a jump);
* :func:`piecewise_constant` — zero-order-hold samples as a :class:`PiecewiseLinear`;
* :class:`TorqueParameterisation` — the *shape* of a profile over a duration ``T`` whose values are the
  parameters of an integrator Function (:func:`el_tensegrity.sim.integrators.integrator`): constant,
  zero-order hold or piecewise linear over knots given as **fractions of the duration**, so that ``T``
  itself stays a differentiable input.

Torques are in N·m, one column per motor (leg), positive closes the joint (decreases α).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PiecewiseLinear", "piecewise_constant", "TorqueParameterisation", "PARAMETERISATION_KINDS"]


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


#: The torque parameterisations an integrator Function accepts.
PARAMETERISATION_KINDS = ("constant", "zoh", "linear")


@dataclass(frozen=True)
class TorqueParameterisation:
    r"""How the torque-profile parameters ``U`` (nu × K, N·m) define ``u(t)`` on ``t ∈ [0, T]``.

    Knots are fractions ``s_k`` of the duration ``T`` (knot time ``t_k = s_k T``), so a profile scales
    with ``T`` and ``T`` can be a decision variable.  With ``s = t / T``:

    * ``constant`` — K = 1: ``u(t) = U[:, 0]``;
    * ``zoh`` (zero-order hold) — knots ``0 = s_0 < s_1 < … < s_{K−1} < 1``:
      ``u(t) = U[:, k]`` for ``s_k ≤ s < s_{k+1}`` (``s_K = 1``);
    * ``linear`` (piecewise linear) — knots ``0 = s_0 < … < s_{K−1} = 1``:
      ``u(t) = U[:, k] + (U[:, k+1] − U[:, k]) (s − s_k)/(s_{k+1} − s_k)`` for ``s_k ≤ s ≤ s_{k+1}``.

    Each knot interval is one integrator call (the torque is linear — or constant — inside it, so the
    integrator never steps across a kink or a jump of ``u``).  Build with :meth:`constant`, :meth:`zoh`,
    :meth:`linear` or :meth:`uniform`.
    """

    kind: str
    knots: tuple = (0.0,)

    def __post_init__(self):
        if self.kind not in PARAMETERISATION_KINDS:
            raise ValueError(f"kind = {self.kind!r} is not allowed: choose one of {PARAMETERISATION_KINDS}")
        s = np.asarray(self.knots, float).ravel()
        object.__setattr__(self, "knots", tuple(float(v) for v in s))
        if not np.all(np.isfinite(s)):
            raise ValueError(f"knots = {self.knots} is not allowed: knot fractions must be finite")
        if s.size < 1 or s[0] != 0.0:
            raise ValueError(f"knots = {self.knots} is not allowed: the first knot fraction must be 0")
        if np.any(np.diff(s) <= 0):
            raise ValueError(f"knots = {self.knots} is not allowed: knot fractions must be strictly increasing")
        if self.kind == "constant" and s.size != 1:
            raise ValueError(f"knots = {self.knots} is not allowed for a constant torque: use knots=(0.0,)")
        if self.kind == "zoh" and s[-1] >= 1.0:
            raise ValueError(f"knots = {self.knots} is not allowed for a zero-order hold: fractions in [0, 1)")
        if self.kind == "linear" and (s.size < 2 or s[-1] != 1.0):
            raise ValueError(f"knots = {self.knots} is not allowed for a piecewise-linear profile: at least two "
                             f"fractions from 0 to exactly 1")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def constant(cls) -> "TorqueParameterisation":
        return cls("constant", (0.0,))

    @classmethod
    def zoh(cls, knots) -> "TorqueParameterisation":
        """Zero-order hold, ``U[:, k]`` from fraction ``knots[k]`` to the next knot (or to 1)."""
        return cls("zoh", tuple(knots))

    @classmethod
    def linear(cls, knots) -> "TorqueParameterisation":
        """Piecewise linear through ``U[:, k]`` at fraction ``knots[k]`` (first 0, last 1)."""
        return cls("linear", tuple(knots))

    @classmethod
    def uniform(cls, kind: str, n_knots: int) -> "TorqueParameterisation":
        """``n_knots`` equally spaced knots (``linear``: 0 … 1; ``zoh``: 0, 1/n, …, (n−1)/n)."""
        if isinstance(n_knots, bool) or not isinstance(n_knots, (int, np.integer)) or n_knots < 1:
            raise ValueError(f"n_knots = {n_knots!r} is not allowed: must be an integer >= 1")
        if kind == "constant":
            return cls.constant()
        if kind == "linear":
            return cls.linear(np.linspace(0.0, 1.0, max(int(n_knots), 2)))
        return cls(kind, tuple(np.arange(int(n_knots)) / int(n_knots)))

    # ------------------------------------------------------------------ structure
    @property
    def n_knots(self) -> int:
        """K, the number of columns of ``U``."""
        return len(self.knots)

    def intervals(self) -> list[tuple[float, float, int, int]]:
        """Knot intervals ``(s_a, s_b, k_a, k_b)``: the torque goes linearly from ``U[:, k_a]`` at ``s_a``
        to ``U[:, k_b]`` at ``s_b`` (``k_a = k_b`` for constant and zero-order hold)."""
        s = list(self.knots)
        if self.kind == "linear":
            return [(s[k], s[k + 1], k, k + 1) for k in range(len(s) - 1)]
        ends = s[1:] + [1.0]
        return [(s[k], ends[k], k, k) for k in range(len(s))]

    def check_values(self, U, nu: int) -> np.ndarray:
        """``U`` as a (nu × K) float array, refused with a clear message if the shape or values are wrong."""
        arr = np.asarray(U, float)
        if arr.ndim == 1 and self.n_knots == 1:
            arr = arr[:, None]
        if arr.shape != (nu, self.n_knots) or not np.all(np.isfinite(arr)):
            raise ValueError(f"torque-profile values U must be {nu} × {self.n_knots} finite N·m (motors × knots) "
                             f"for this {self.kind} parameterisation, got shape {arr.shape}")
        return arr

    def table(self, U, T: float, t0: float = 0.0) -> PiecewiseLinear:
        """The profile with values ``U`` over ``[t0, t0 + T]`` as a :class:`PiecewiseLinear` in absolute time
        (what :func:`~el_tensegrity.sim.simulate` replays); a zero-order hold becomes a table with jumps."""
        U = np.asarray(U, float)
        U = U[:, None] if U.ndim == 1 else U
        if not (np.isfinite(T) and T > 0):
            raise ValueError(f"T = {T!r} is not allowed: the duration must be a finite number > 0 s")
        tk, rows = [], []
        for sa, sb, ka, kb in self.intervals():
            tk += [t0 + sa * T, t0 + sb * T]
            rows += [U[:, ka], U[:, kb]]
        # a shared knot between two linear pieces is one knot (no jump); zero-order-hold knots keep both rows
        t_out, U_out = [tk[0]], [rows[0]]
        for t, r in zip(tk[1:], rows[1:]):
            if t == t_out[-1] and np.array_equal(r, U_out[-1]):
                continue
            t_out.append(t)
            U_out.append(r)
        return PiecewiseLinear(np.array(t_out), np.array(U_out))

    def __call__(self, U, T: float, t: float, side: str = "right") -> np.ndarray:
        """Torque (nu,) at time ``t`` of a profile with values ``U`` over ``[0, T]``."""
        return self.table(U, T)(t, side)
