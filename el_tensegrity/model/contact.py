r"""Contact laws: the ground (Hunt–Crossley normal force) and member–member contact (penalty between
solid segments), with the segment–segment distance they need.

Ground
------
The ground is the plane z = 0.  Every node (end nodes and, for ``jointed``, joints) has the penetration
``δ = max(−z, 0)`` (m) and, while ``δ > 0``, the Hunt–Crossley normal force (report eq 3.3)

    F_n = max(k_g δⁿ (1 + c_g δ̇), 0),      δ̇ = −ż,

clamped at zero (no adhesion).  Its elastic part ``k_g δⁿ`` is the force of the ground energy
``k_g δ^{n+1}/(n+1)`` (:func:`el_tensegrity.model.energies.ground`); the rest, ``F_n − k_g δⁿ``, is the
dissipative force ``ground_damping`` (:mod:`el_tensegrity.model.dissipation`), and ``F_n`` sets the
Coulomb–Stribeck friction (``friction``, same module).  :class:`GroundContact` computes δ, ``k_g δⁿ`` and
``F_n`` of every node; :func:`hunt_crossley` is the normal law alone.

Member–member contact (this project's addition; the report has no member contact)
----------------------------------------------------------------------------------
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
point; ``a`` and ``c`` carry ``+ε_L²`` so that degenerate (zero-length) segments stay finite.  The
distance is regularised as ``sqrt(|P − Q|² + ε_L²)``.

Pairs: every pair of segments that does not share a node (the two halves of one leg share their joint and
never touch elsewhere).  For the icosahedron that is 60 half-bar pairs (15 leg pairs for ``lumped`` × 4
half-bar combinations = 60 as well).  No pair is pruned: bent legs of a parallel pair are the common
case, but under large deformation (landing on an edge, optimiser-driven motions) every non-adjacent pair
can meet, and the cost of all pairs was measured (docs/simulation.md) to be acceptable.
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

__all__ = ["segment_distance", "segment_distance_np", "segment_closest_np", "member_segments", "member_pairs",
           "MEMBER_DAMPING_RAMP", "PARALLEL_EPS", "GroundContact", "MemberContact", "hunt_crossley",
           "contact_power"]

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


# ------------------------------------------------------------------------------------------------ ground
def contact_power(depth, exponent):
    """``δ^e`` for ``δ ≥ 0`` with a zero derivative w.r.t. the (runtime) exponent ``e`` out of contact.

    ``δ^e = exp(e log δ)`` has ``∂/∂e = δ^e log δ``, which is ``0 · log 0 = NaN`` at ``δ = 0``; such a NaN
    poisons the full Jacobians CasADi forms for MX calls and IDAS.  The switch ``[δ > 0]`` and the floor
    ``max(δ, 1e-30)`` make value and every derivative exactly 0 there.
    """
    return ca.if_else(depth > 0, 1, 0) * ca.fmax(depth, 1e-30) ** exponent


def hunt_crossley(depth, height_rate, par):
    """Hunt–Crossley normal force of one node: ``(k_g δⁿ, max(k_g δⁿ (1 − c_g ż), 0))`` (N), i.e. its
    elastic part and the total force clamped at zero (no adhesion); ``δ̇ = −ż``."""
    elastic = par("ground_stiffness") * contact_power(depth, par("ground_exponent"))
    return elastic, ca.fmax(elastic * (1 - par("ground_damping") * height_rate), 0)


class GroundContact:
    """The ground plane z = 0 for every node of ``kin`` (see the module docstring).

    Attributes: ``depth`` δ = max(−z, 0) per node (m, SX column), ``elastic_force`` (list, k_g δⁿ per
    node, N) and ``normal_force`` (SX column, F_n per node, N).
    """

    def __init__(self, kin, par):
        self.depth = ca.fmax(-kin.heights, 0)
        self.elastic_force = []
        self.normal_force = ca.SX.zeros(kin.n_nodes)
        for i in range(kin.n_nodes):
            elastic, normal = hunt_crossley(self.depth[i], kin.v[3 * i + 2], par)
            self.elastic_force.append(elastic)
            self.normal_force[i] = normal


# ------------------------------------------------------------------------------------------------ members
class MemberContact:
    """Member–member contact of the segment ``pairs`` (indices into :func:`member_segments`) of ``kin``.

    Geometry: ``distance`` d (m, one per pair), ``penetration`` δ = [2r − d]₊; per pair the four segment
    ends, the closest-point weights ``(1 − s, s, −(1 − t), −t)`` and the unit normal from Q to P.
    Forces (see the module docstring): ``elastic_normal`` k_m δ and ``normal_force`` F_n (per pair, N);
    ``elastic_force`` and ``damping_force`` their generalised forces in q (N).

    The forces are applied at the closest points along the unit normal.  By the envelope theorem this *is*
    ``−∂V_member/∂q`` (s, t are minimisers, or locally constant at a clamp), obtained without
    differentiating through the clamped solve — about 8× fewer instructions than AD of the energy.
    """

    def __init__(self, kin, par, pairs):
        t = kin.topology
        self.kin, self.par = kin, par
        self.segments = member_segments(t, kin.fidelity)
        self.pairs = list(pairs)
        self.labels = [f"{self.segments[a][0]}-{self.segments[b][0]}" for a, b in self.pairs]
        self.radius = par("bar_radius")
        self.geometry = []  # per pair: (ends, weights, unit normal P ← Q)
        if not self.pairs:
            self.distance = self.penetration = ca.SX(0, 1)
            return
        distances = []
        for a, b in self.pairs:
            ends = (self.segments[a][1], self.segments[a][2], self.segments[b][1], self.segments[b][2])
            P0, P1, Q0, Q1 = (self._position(e) for e in ends)
            d_ab, s_ab, t_ab = segment_distance(P0, P1, Q0, Q1)
            diff = (P0 + s_ab * (P1 - P0)) - (Q0 + t_ab * (Q1 - Q0))
            self.geometry.append((ends, (1 - s_ab, s_ab, -(1 - t_ab), -t_ab), diff / d_ab))
            distances.append(d_ab)
        self.distance = ca.vertcat(*distances)
        self.penetration = ca.fmax(2 * self.radius - self.distance, 0)

    def _position(self, end):
        return self.kin.joint_positions[end[1]] if isinstance(end, tuple) else self.kin.positions[end]

    def _velocity(self, end):
        return self.kin.joint_velocities[end[1]] if isinstance(end, tuple) else self.kin.node(end, self.kin.v)

    @cached_property
    def elastic_normal(self) -> ca.SX:
        """``k_m δ`` per pair (N)."""
        return self.par("member_contact_stiffness") * self.penetration

    @cached_property
    def _forces(self):
        """Normal forces per pair, the elastic and damping end forces (3-vectors) per segment end (summed over
        the pairs), and per pair its four ``(end, elastic force, damping force)``."""
        normal = []
        end_forces: dict = {}
        per_pair = []
        elastic_normal = self.elastic_normal
        for r, (ends, weights, n_ab) in enumerate(self.geometry):
            rel_v = sum(w * self._velocity(e) for w, e in zip(weights, ends))  # ḋ = n·(v_P − v_Q)
            pen_rate = -ca.dot(n_ab, rel_v)
            c_eff = self.par("member_contact_damping") * ca.fmin(
                self.penetration[r] / (MEMBER_DAMPING_RAMP * self.radius), 1)
            fn = ca.fmax(elastic_normal[r] + c_eff * pen_rate, 0)
            normal.append(fn)
            pair = []
            for w, e in zip(weights, ends):
                el, damp = w * elastic_normal[r] * n_ab, w * (fn - elastic_normal[r]) * n_ab
                f_el, f_damp = end_forces.get(e, (0, 0))
                end_forces[e] = (f_el + el, f_damp + damp)
                pair.append((e, el, damp))
            per_pair.append(pair)
        return (ca.vertcat(*normal) if normal else ca.SX(0, 1)), end_forces, per_pair

    @property
    def pair_end_forces(self) -> list:
        """Per pair, its four ``(end, elastic force, damping force)`` (3-vectors, N): the pair's share of
        :attr:`elastic_force` and :attr:`damping_force` (what a per-pair Jacobian is built from)."""
        return self._forces[2]

    @property
    def normal_force(self) -> ca.SX:
        """``F_n = max(k_m δ + c_eff δ̇, 0)`` per pair (N)."""
        return self._forces[0]

    def _generalised(self, part: int) -> ca.SX:
        kin = self.kin
        Q = ca.SX.zeros(kin.nq)
        for e, forces in self._forces[1].items():
            f = forces[part]
            if isinstance(e, tuple) and kin.fidelity == "lumped":
                Q += ca.jtimes(kin.joint_positions[e[1]], kin.q, f, True)  # (∂x_joint/∂q)ᵀ f
            else:
                n_idx = kin.joint_node_index(e[1]) if isinstance(e, tuple) else e
                for c in range(3):
                    Q[3 * n_idx + c] += f[c]
        return Q

    @cached_property
    def elastic_force(self) -> ca.SX:
        """Generalised elastic force ``−∂(½ k_m Σ δ²)/∂q`` (closed form, see the class docstring)."""
        return self._generalised(0)

    @cached_property
    def damping_force(self) -> ca.SX:
        """Generalised force of the damped part ``F_n − k_m δ`` of the normal forces."""
        return self._generalised(1)
