"""Numeric configurations of a built model (NumPy): the reference shape, joint placement, projection onto
the rigid-member constraints.  :class:`~el_tensegrity.model.assemble.Model` exposes these as methods."""

from __future__ import annotations

import numpy as np

__all__ = ["joint_initial_positions", "reference_configuration", "project"]


def joint_initial_positions(model, X_end: np.ndarray, p) -> np.ndarray:
    """Joint nodes bent outward (away from the partner) for end nodes ``X_end`` (n_end, 3); (n_legs, 3)."""
    vals = model.layout.unpack(p)
    t = model.topology
    cen = X_end.mean(axis=0)
    out = []
    for k, (i, j) in enumerate(t.legs):
        a, b = X_end[i], X_end[j]
        mid, e = 0.5 * (a + b), (b - a) / np.linalg.norm(b - a)
        prt = t.partner(k)
        ref = cen if prt is None else 0.5 * (X_end[t.legs[prt][0]] + X_end[t.legs[prt][1]])
        uo = mid - ref
        uo -= (uo @ e) * e
        if np.linalg.norm(uo) < 1e-9 * max(1.0, np.linalg.norm(b - a)):
            # no outward direction (a lone leg): bend in the plane of the leg and the vertical,
            # or of the leg and x if the leg is vertical
            helper = np.array([0.0, 0.0, 1.0]) if abs(e[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
            uo = np.cross(np.cross(e, helper), e)
        uo /= np.linalg.norm(uo)
        lh = vals["half_bar_length"][k]
        d = np.linalg.norm(b - a)
        if d >= 2 * lh:
            raise ValueError(f"leg {k + 1}: end nodes {d:.4g} m apart, longer than the stretched leg "
                             f"{2 * lh:.4g} m; cannot place its joint")
        out.append(mid + np.sqrt(lh ** 2 - d ** 2 / 4) * uo)
    return np.array(out).reshape(-1, 3)


def reference_configuration(model, p, face=None, height: float = 0.0) -> np.ndarray:
    """``q`` of the undeformed structure: legs at their rest angle, joints bent outward.

    The topology's node geometry is scaled so that the mean leg end-node distance is
    ``2 l_h sin(α_r/2)``.  With ``face`` (3 node indices) the structure rests on that face at z = 0;
    ``height`` lifts it.  The result is projected onto the rigid-member constraints.
    """
    from ..topology import rest_on_face

    vals = model.layout.unpack(p)
    t = model.topology
    X = np.array(t.nodes, float)
    if t.n_legs:
        target = np.mean(2 * vals["half_bar_length"] * np.sin(vals["rest_angle"] / 2))
        X = X * (target / np.mean(t.leg_end_distances()))
    if face is not None:
        X = rest_on_face(X, face)
    X = X + np.array([0.0, 0.0, height])
    parts = [X]
    if model.fidelity == "jointed":
        parts.append(joint_initial_positions(model, X, p))
    q = np.vstack(parts).ravel()
    q, _ = project(model, q, np.zeros(model.nq), p)
    return q


def project(model, q, v, p, tol: float = 1e-13, max_iter: int = 50):
    """Project ``(q, v)`` onto the rigid-member constraints: Gauss–Newton on ``g(q) = 0`` (minimum-norm
    steps), then the mass-weighted velocity projection ``v ← v − M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹ J v``."""
    q = np.asarray(q, float).ravel().copy()
    v = np.asarray(v, float).ravel().copy()
    if model.n_constraints == 0:
        return q, v
    cf = model.functions["constraints"]
    for _ in range(max_iter):
        residual, _, J = cf(q, v, p)
        residual, J = residual.full().ravel(), J.full()
        if np.max(np.abs(residual)) < tol:
            break
        q -= J.T @ np.linalg.solve(J @ J.T, residual)
    else:
        raise RuntimeError(f"constraint projection did not converge: max |g| = {np.max(np.abs(residual)):.3g} m")
    _, Jv, J = cf(q, v, p)
    J = J.full()
    M = model.functions["mass_matrix"](p).full()
    MinvJT = np.linalg.solve(M, J.T)
    v -= MinvJT @ np.linalg.solve(J @ MinvJT, Jv.full().ravel())
    return q, v
