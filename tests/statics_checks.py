"""Independent checks of a static equilibrium for the statics tests (built from the model's own Functions,
not from the solver's KKT Functions)."""

from __future__ import annotations

import casadi as ca
import numpy as np


def boundary_rows(S, eq) -> np.ndarray:
    """Rows of the boundary condition: the support z rows (support bc) and the three fixed horizontal
    coordinates (x, y of node a; x or y of node b)."""
    E = np.eye(S.model.nq)
    rows = [E[3 * i + 2] for i in S.face] if S.bc == "support" else []
    fixb = "xy".index(eq.solver["choice_fixed_b"])
    rows += [E[3 * S._na], E[3 * S._na + 1], E[3 * S._nb + fixb]]
    return np.vstack(rows)


def stationarity_residual(S, eq, p) -> float:
    """Max-norm of the part of ∇Π = ∇V + τ·∇α outside the row space of the constraint Jacobian
    (rigid members + boundary condition), N: zero at a KKT point."""
    m = S.model
    q = eq.q
    _, dV = m["potential"](q, p)
    dV = dV.full().ravel()
    Ja = ca.Function("Ja", [m.q, m.p], [ca.jacobian(m.alpha, m.q)])(q, p).full()
    grad = dV + Ja.T @ eq.torque_Nm
    rows = []
    if m.n_constraints:
        rows.append(m["constraints"](q, np.zeros(m.nq), p)[2].full())
    rows.append(boundary_rows(S, eq))
    A = np.vstack(rows)
    mu = np.linalg.lstsq(A.T, grad, rcond=None)[0]
    return float(np.max(np.abs(grad - A.T @ mu)))
