r"""Contact building blocks: segment–segment distance (member contact) and the contact-law constants.

Member–member contact
---------------------
Half-bars (``jointed``), the two virtual half-bars of a ``lumped`` leg (end node → joint position) and
rigid bars are solid cylinders of radius ``r`` (``bar_radius``).  For two segments ``P(s) = P₀ + s·u`` and
``Q(t) = Q₀ + t·w`` (s, t ∈ [0, 1]) the penetration is ``δ = [2r − d]₊`` with ``d`` the closest-point
distance.  The potential ``½ k_m δ²`` is part of ``V`` (energy term ``member_contact``); the damping force
acts along the same direction with the coefficient ramped in over the first ``MEMBER_DAMPING_RAMP``·r of
penetration (``c_eff = c_m·min(δ / (0.1 r), 1)``) so the force is continuous at first touch, and the total
normal force is clamped at zero (no adhesion), exactly like the Hunt–Crossley ground law.

The closest points are the classic clamped solution of the 2 × 2 least-squares problem
(Ericson, *Real-Time Collision Detection*, §5.1.9) written with ``fmin``/``fmax`` only:

    s* = clamp((b e − c d) / max(a c − b², ε a c)),   t = clamp((b s* + e) / c),   s = clamp((b t − d) / a)

with ``a = u·u, b = u·w, c = w·w, d = u·r₀, e = w·r₀, r₀ = P₀ − Q₀``.  The third step is the exact
re-projection (it changes nothing when t was not clamped), so the result is the true minimum distance for
every configuration; the ``max(…, ε a c)`` guard (sin²θ ≥ ε = 1e-8) keeps the value and its derivative
finite for parallel segments, where the numerator vanishes too and any point of the overlap is a closest
point; ``a`` and ``c`` carry ``+ε_L²`` so that degenerate (zero-length) segments stay finite.  The distance is regularised as ``sqrt(|P − Q|² + ε_L²)``.

Pairs: every pair of segments that does not share a node (the two halves of one leg share their joint and
never touch elsewhere).  For the icosahedron that is 60 half-bar pairs (15 leg pairs for ``lumped`` × 4
half-bar combinations = 60 as well).  No pair is pruned: bent legs of a parallel pair are the common
case, but under large deformation (landing on an edge, optimiser-driven motions) every non-adjacent pair
can meet, and the cost of all pairs was measured (docs/simulation.md) to be acceptable.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["segment_distance", "segment_distance_np", "segment_closest_np", "member_segments", "member_pairs",
           "MEMBER_DAMPING_RAMP", "PARALLEL_EPS"]

PARALLEL_EPS = 1e-8  # guard of the 2×2 determinant, relative (sin² of the angle between the segments)
MEMBER_DAMPING_RAMP = 0.1  # damping ramps in over this fraction of the bar radius of penetration
EPS_DIST = 1e-9  # m, distance regularisation


def _clamp01(x):
    return ca.fmin(ca.fmax(x, 0), 1)


def segment_distance(P0, P1, Q0, Q1):
    """Closest-point distance (m) between segments P0–P1 and Q0–Q1 (CasADi SX/MX 3-vectors).

    Returns ``(d, s, t)``; ``d`` is regularised by ``EPS_DIST`` and has a finite derivative everywhere.
    """
    u = P1 - P0
    w = Q1 - Q0
    r0 = P0 - Q0
    a = ca.dot(u, u) + EPS_DIST ** 2  # regularised: zero-length segments stay finite
    b = ca.dot(u, w)
    c = ca.dot(w, w) + EPS_DIST ** 2
    d = ca.dot(u, r0)
    e = ca.dot(w, r0)
    den = ca.fmax(a * c - b * b, PARALLEL_EPS * a * c)
    s = _clamp01((b * e - c * d) / den)
    t = _clamp01((b * s + e) / c)
    s = _clamp01((b * t - d) / a)
    diff = r0 + s * u - t * w
    return ca.sqrt(ca.dot(diff, diff) + EPS_DIST ** 2), s, t


def segment_closest_np(P0, P1, Q0, Q1):
    """NumPy twin of :func:`segment_distance`: ``(d, s, t, diff)`` with ``diff = P(s) − Q(t)``."""
    u, w, r0 = P1 - P0, Q1 - Q0, P0 - Q0
    a, b, c, d, e = u @ u + EPS_DIST ** 2, u @ w, w @ w + EPS_DIST ** 2, u @ r0, w @ r0
    den = max(a * c - b * b, PARALLEL_EPS * a * c)
    s = min(max((b * e - c * d) / den, 0.0), 1.0)
    t = min(max((b * s + e) / c, 0.0), 1.0)
    s = min(max((b * t - d) / a, 0.0), 1.0)
    diff = r0 + s * u - t * w
    return np.sqrt(diff @ diff + EPS_DIST ** 2), s, t, diff


def segment_distance_np(P0, P1, Q0, Q1) -> float:
    """NumPy twin of :func:`segment_distance` (distance only)."""
    return float(segment_closest_np(P0, P1, Q0, Q1)[0])


def member_segments(topology, fidelity: str) -> list[tuple[str, object, object]]:
    """Segments of the solid members as ``(label, end_a, end_b)``; ends are node indices or
    ``("joint", k)`` for the joint of leg k (a node for ``jointed``, a computed point for ``lumped``)."""
    segs = []
    for k, (i, j) in enumerate(topology.legs):
        segs.append((f"leg{k + 1}a", i, ("joint", k)))
        segs.append((f"leg{k + 1}b", ("joint", k), j))
    for k, (i, j) in enumerate(topology.bars):
        segs.append((f"bar{k + 1}", i, j))
    return segs


def member_pairs(topology, fidelity: str) -> list[tuple[int, int]]:
    """Index pairs into :func:`member_segments` that can touch: every pair that shares no end."""
    segs = member_segments(topology, fidelity)
    out = []
    for a in range(len(segs)):
        for b in range(a + 1, len(segs)):
            ea = {segs[a][1], segs[a][2]}
            eb = {segs[b][1], segs[b][2]}
            if ea & eb:
                continue
            out.append((a, b))
    return out
