"""Plain time integration of a model's ODE with a constant torque on a fixed output grid.

What the model-level checks (energy conservation, momentum, analytic cases) use: one knot interval of the
integrator layer (:func:`~el_tensegrity.sim.integrators.interval_integrator`, constant torque, the output
grid as fractions of the span), evaluated numerically.  The full simulator with contact events and power
balance is :func:`el_tensegrity.sim.simulate`; differentiable Functions are
:func:`el_tensegrity.sim.integrators.integrator`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import DISSIPATION_TERMS
from . import limits as _limits
from .integrators import METHODS, IntegratorOptions, interval_integrator

__all__ = ["IntegrationError", "Trajectory", "integrate", "energy_check"]


class IntegrationError(RuntimeError):
    """An integration failed; carries the time reached and the last good state."""

    def __init__(self, message, t_fail=None, x_last=None):
        super().__init__(message)
        self.t_fail = t_fail
        self.x_last = x_last


@dataclass
class Trajectory:
    t: np.ndarray  # (N,)
    x: np.ndarray  # (N, nx)
    stats: dict

    def q(self, nq):
        return self.x[:, :nq]

    def v(self, nq):
        return self.x[:, nq:]


@_limits.bounded
def integrate(model, x0, p, t_grid, u=None, *, method: str = "idas", rtol: float = 1e-8,
              atol: float = 1e-10, max_num_steps: int = 10 ** 6, mode: str = "interpreted") -> Trajectory:
    """Integrate ``ẋ = F(x, u, p)`` with a constant torque ``u`` from ``x0`` over ``t_grid``.

    ``method``: ``"idas"`` (BDF, default), ``"bdf"`` (CVODES BDF) or ``"adams"`` (CVODES Adams, non-stiff).
    ``mode``: ``"interpreted"`` (SX, default) or ``"compiled"``.  ``stats`` holds SUNDIALS's statistics.
    Raises :class:`IntegrationError` with the reason instead of returning NaNs, and
    :class:`~el_tensegrity.sim.limits.RunLimitExceeded` at a run bound (one call: the step budget is checked
    per output interval and after the call; the wall clock interrupts the call).
    """
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not allowed: choose one of {sorted(METHODS)}")
    t_grid = np.asarray(t_grid, float)
    if t_grid.ndim != 1 or t_grid.size < 2 or np.any(np.diff(t_grid) <= 0) or not np.all(np.isfinite(t_grid)):
        raise ValueError("t_grid must be a strictly increasing 1-D array of finite times with at least 2 points")
    x0 = np.asarray(x0, float).ravel()
    if x0.size != model.nx or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be {model.nx} finite numbers")
    u = np.zeros(model.nu) if u is None else np.asarray(u, float).ravel()
    if u.size != model.nu or not np.all(np.isfinite(u)):
        raise ValueError(f"u must be {model.nu} finite torques (N·m), got {u!r}")
    span = t_grid[-1] - t_grid[0]
    taus = (t_grid[1:] - t_grid[0]) / span
    taus[-1] = 1.0
    # the step budget: a cap per output interval (the widest one) and the total after the call
    budget = _limits.StepBudget(t_grid[0], float(np.max(np.diff(t_grid))), "integrate", rtol=rtol)
    cap = budget.max_num_steps()
    opts = IntegratorOptions(mode=mode, method=method, rtol=rtol, atol=atol, max_num_steps=min(max_num_steps, cap))
    I = interval_integrator(model, tuple(taus), opts)
    try:
        with _limits.interruptible():
            X, _ = I(x0, np.zeros(len(DISSIPATION_TERMS) + model.nu), p, u, u, span)
    except (Exception, _limits._Deadline) as exc:  # an interrupted CasADi call may end in any error
        if _limits.interrupted_by_deadline(exc):
            raise _limits.wall_error("integrate", _limits.current_limits(), t_reached=float(t_grid[0]),
                                     x_last=x0, t_last=float(t_grid[0])) from None
        if not isinstance(exc, RuntimeError):
            raise
        if "TOO_MUCH_WORK" in str(exc) and cap < max_num_steps:
            raise budget.cap_error(float(t_grid[0]), x_last=x0, t_last=float(t_grid[0])) from None
        raise IntegrationError(f"{method} failed between t = {t_grid[0]} and {t_grid[-1]} s: {exc}",
                               t_fail=None, x_last=x0) from exc
    budget.charge(int(I.stats.get("nsteps", 0) or 0), float(t_grid[-1]))
    X = np.vstack([x0[None, :], X])
    if not np.all(np.isfinite(X)):
        k = int(np.argmax(~np.all(np.isfinite(X), axis=1)))
        raise IntegrationError(f"state became non-finite at t = {t_grid[k]:.6g} s", t_grid[k], X[k - 1])
    return Trajectory(t_grid, X, dict(I.stats))


def energy_check(model, p, duration: float = 1.0, *, seed: int = 0, speed: float = 0.2,
                 rtol: float = 1e-11, atol: float = 1e-12, n_out: int = 101) -> dict:
    """Passive, undamped, ground-free run from a perturbed rest shape; returns the relative energy drift.

    Every damping coefficient of ``p`` is zeroed (``model.undamped``), so energy must be conserved
    exactly; the initial state is the reference configuration with every end node moved 0.5 % towards the
    centre (a compressed, excited structure) and random velocities of RMS ``speed`` m/s, projected onto the
    constraints.
    """
    p = model.undamped(p)
    q0 = model.reference_configuration(p)
    X = q0.reshape(-1, 3)
    cen = X[:model.n_end].mean(axis=0)
    X[:model.n_end] = cen + 0.995 * (X[:model.n_end] - cen)
    rng = np.random.default_rng(seed)
    q, v = model.project(X.ravel(), rng.normal(scale=speed, size=model.nq), p)
    t = np.linspace(0.0, duration, n_out)
    import time

    t0 = time.perf_counter()
    tr = integrate(model, np.r_[q, v], p, t, method="adams", rtol=rtol, atol=atol)
    wall = time.perf_counter() - t0
    E = np.array([float(model["energy"](xk[:model.nq], xk[model.nq:], p)[-1]) for xk in tr.x])
    scale = max(abs(E[0]), 1e-12)
    g = [np.max(np.abs(model["constraints"](xk[:model.nq], xk[model.nq:], p)[0].full()))
         for xk in tr.x] if model.n_constraints else [0.0]
    return {
        "energy_initial_J": float(E[0]),
        "energy_drift_rel": float(np.max(np.abs(E - E[0])) / scale),
        "constraint_error_max_m": float(np.max(g)),
        "duration_s": duration,
        "wall_time_s": wall,
        "n_steps": int(tr.stats.get("nsteps", -1)),
    }
