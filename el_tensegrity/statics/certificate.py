r"""The stability certificate of a static equilibrium: prestress and the reduced Hessian.

At a constrained stationary point ``(q, λ)`` of the potential Π with active equality constraints
``c(q) = 0`` (rigid half-bars + the boundary condition, which also remove the rigid-body motions), the
point is a strict local minimum — a stable equilibrium — when the Hessian of the Lagrangian
``H = ∇²Π + Σ λ_i ∇²c_i`` is positive definite on the tangent space ``{z : J z = 0}``, ``J = ∂c/∂q``:

    H_r = Zᵀ H Z,     Z = an orthonormal basis of null(J)  (from the SVD of J),

and the eigenvalues of ``H_r`` (N/m, the stiffnesses of the structure's modes) are all positive.  The
certificate calls the equilibrium ``stable`` when ``λ_min > STABILITY_REL_TOL · |λ_max|`` (a mechanism —
an infinitesimally flexible mode, e.g. no prestress — has λ_min ≈ 0 to rounding) and ``prestressed`` when
every cable is taut.  These are pure functions of ``H``, ``J`` and the cable states; the solver evaluates
``H`` and ``J`` (:meth:`EquilibriumSolver.certify`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["STABILITY_REL_TOL", "tangent_basis", "reduced_hessian", "stiffness_modes", "certify"]

STABILITY_REL_TOL = 1e-7  # min eig of the reduced Hessian must exceed this × max eig
RANK_REL_TOL = 1e-10  # singular values of J below this × max(σ_max, 1) count as zero


def tangent_basis(J) -> np.ndarray:
    """Orthonormal basis (columns) of the null space of the constraint Jacobian ``J`` (n_c × n_q)."""
    J = np.atleast_2d(np.asarray(J, float))
    if J.shape[0] == 0:
        return np.eye(J.shape[1])
    _, sv, Vt = np.linalg.svd(J)
    rank = int(np.sum(sv > RANK_REL_TOL * max(sv.max(), 1.0)))
    return Vt[rank:].T


def reduced_hessian(H, J) -> tuple[np.ndarray, np.ndarray]:
    """``(H_r, Z)``: the Hessian of the Lagrangian ``H`` reduced to the tangent space of the constraints
    with Jacobian ``J``, symmetrised, and the basis ``Z`` used."""
    Z = tangent_basis(J)
    Hr = Z.T @ np.asarray(H, float) @ Z
    return 0.5 * (Hr + Hr.T), Z


def stiffness_modes(H, J) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (N/m, ascending) and mode shapes (columns, unit vectors in q-space) of the reduced
    Hessian."""
    Hr, Z = reduced_hessian(H, J)
    ev, W = np.linalg.eigh(Hr)
    return ev, Z @ W


def certify(H, J, cable_taut, *, residual_N: float, constraint_m: float, constraint_names=()) -> dict:
    """The certificate (a JSON-ready dict) of a point with Lagrangian Hessian ``H`` and constraint Jacobian
    ``J`` (``None`` for a point with non-finite values: every eigenvalue NaN, not stable).

    Keys: ``residual_N`` (stationarity, max-norm) and ``constraint_m`` (``max |c|``) of the point;
    ``prestressed`` (every cable taut) and ``n_slack``; ``min_eigenvalue``, ``max_eigenvalue`` (N/m) and
    ``n_tangent_dof`` of the reduced Hessian; ``stable``; ``constraints`` (the names of the rows of ``J``).
    """
    taut = np.asarray(cable_taut, float).ravel()
    cert = {"residual_N": float(residual_N), "constraint_m": float(constraint_m),
            "prestressed": bool(np.all(taut > 0.5)), "n_slack": int(np.sum(taut < 0.5)),
            "min_eigenvalue": math.nan, "max_eigenvalue": math.nan, "n_tangent_dof": 0, "stable": False,
            "constraints": list(constraint_names)}
    if H is None or J is None:
        return cert
    Hr, Z = reduced_hessian(H, J)
    if Z.shape[1] == 0:  # no tangent direction at all: rigidly held, trivially a strict minimum
        cert["stable"] = True
        return cert
    ev = np.linalg.eigvalsh(Hr)
    cert.update({"min_eigenvalue": float(ev[0]), "max_eigenvalue": float(ev[-1]), "n_tangent_dof": int(Z.shape[1]),
                 "stable": bool(ev[0] > STABILITY_REL_TOL * max(abs(ev[-1]), 1e-300))})
    return cert
