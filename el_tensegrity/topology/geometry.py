"""Geometry on a topology's node positions: resting a structure on a face, the report's jumping angle."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .core import TopologyError

__all__ = ["rest_on_face", "jumping_angle"]


def rest_on_face(X: np.ndarray, face: Sequence[int]) -> np.ndarray:
    """Rigidly move node positions ``X`` (n, 3) so that ``face``'s nodes lie in z = 0 with the body above.

    The face's centroid goes to the origin in x, y.  Works for any 3 nodes that span a plane with all
    other nodes on one side (a hull face).
    """
    X = np.asarray(X, float)
    a, b, c = (X[i] for i in face)
    nrm = np.cross(b - a, c - a)
    nn = np.linalg.norm(nrm)
    if nn < 1e-12:
        raise TopologyError(f"face {tuple(face)} is degenerate (collinear nodes)")
    nrm /= nn
    centroid = X.mean(axis=0)
    if nrm @ (a - centroid) < 0:
        nrm = -nrm  # outward
    target = np.array([0.0, 0.0, -1.0])
    v = np.cross(nrm, target)
    s, cth = np.linalg.norm(v), float(nrm @ target)
    if s < 1e-12:
        R = np.eye(3) if cth > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
        ang = np.arctan2(s, cth)
        R = np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K
    Y = X @ R.T
    fc = Y[list(face)].mean(axis=0)
    Y = Y - np.array([fc[0], fc[1], Y[list(face), 2].mean()])
    return Y


def jumping_angle(X, a: int, b: int, c: int, f: int) -> float:
    """Jumping angle θ (deg) of eq 2.13–2.14 from node positions ``X`` (n, 3).

    ``n₁ = (a − f) × (a − b)``, ``n₂ = (a − c) × (a − b)``, ``θ = ∠(n₁, n₂)`` via ``atan2(|n₁×n₂|, n₁·n₂)``:
    the dihedral angle between the plane of the jumping pair (face nodes ``a, b``, far end ``f`` of the leg
    through ``a``) and the ground plane (``a, b`` and the third face node ``c``).
    """
    X = np.asarray(X, float).reshape(-1, 3)
    n1 = np.cross(X[a] - X[f], X[a] - X[b])
    n2 = np.cross(X[a] - X[c], X[a] - X[b])
    return math.degrees(math.atan2(np.linalg.norm(np.cross(n1, n2)), float(n1 @ n2)))
