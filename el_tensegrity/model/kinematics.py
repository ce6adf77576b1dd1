r"""Node-coordinate kinematics: the symbols and every geometric quantity the energies and forces use.

Coordinates
-----------
``q`` stacks the Cartesian coordinates (x, y, z; m) of the model's nodes: first the topology's end nodes
(``q_n01_x`` …), then, for the ``jointed`` fidelity, one joint node per leg (``q_j1_x`` …).  ``v = q̇``
(``v_n01_x`` …).  ``u`` holds one motor torque per leg (``u_leg1`` …; N·m, positive closes the joint).
``p`` is the runtime parameter vector (:mod:`el_tensegrity.params.layout`); :class:`ParameterSymbols`
names its entries.

Quantities (all SX expressions in ``q``, ``v`` and ``p``)
---------------------------------------------------------
* joint angle ``α_k`` — the interior angle at leg k's joint (rad, 180° = straight):
  ``jointed``: ``atan2(|u × w|, u·w)`` of the two half-bar vectors u = n_i − n_J, w = n_j − n_J;
  ``lumped``: from the chord ``d = |n_j − n_i|`` by the law of cosines, ``α = 2 asin(d / 2l_h)`` (report
  eq 2.5–2.6), as an atan2 that saturates at π;
* roll angle ``φ_k`` (``jointed`` only) — the signed rotation, about the unit chord ``e``, of the bend
  plane (the joint's offset from the chord midpoint) from the leg's *outward* direction ``û``: the
  component normal to ``e`` of (chord midpoint − reference point), the reference point being the
  parallel partner's chord midpoint, or the centroid of all end nodes for a leg without a partner;
* joint positions — the joint node (``jointed``), or the point ``mid + h û`` with
  ``h = sqrt(l_h² − d²/4)`` that a lumped leg's two half-bars would meet at (``lumped``: legs bend outward);
* cable vectors ``n_j − n_i``, lengths ``d`` (regularised, :func:`~el_tensegrity.model.symbolic.safe_norm`)
  and rates ``ḋ = ∂d/∂q · v``; joint-angle rates ``α̇`` and roll rates ``φ̇`` likewise by AD
  (``jtimes``), joint velocities (the joint node's ``v``, or ``∂(mid + h û)/∂q · v`` for ``lumped``).
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca

from . import symbolic as sym
from ..params.layout import ParameterLayout
from ..topology import Topology

__all__ = ["ParameterSymbols", "Kinematics", "empty"]


def empty() -> ca.SX:
    """A 0 × 1 SX column: the value of a per-member quantity for a topology without such members."""
    return ca.SX(0, 1)


class ParameterSymbols:
    """Named entries of the runtime parameter symbol ``p``: ``par("cable_stiffness")`` is the SX column of
    that entry (one element per cable), ``par("gravity")`` a 1 × 1 SX."""

    def __init__(self, p: ca.SX, layout: ParameterLayout):
        self.p, self.layout = p, layout

    def __call__(self, name: str) -> ca.SX:
        return self.p[self.layout.slice(name)]


class Kinematics:
    """The symbols ``q, v, u, p`` of one model and its geometric quantities (see the module docstring).

    ``Kinematics(topology, fidelity, layout)``; attributes ``q, v, u, p, x``, ``par``
    (:class:`ParameterSymbols`), sizes ``n_end, n_joint, n_nodes, nq, nx, nu``, ``node_names``,
    ``positions`` (list of the nodes' 3-vectors), ``alpha``, ``phi``, ``joint_positions`` (list of
    3-vectors, one per leg), ``cable_lengths``; rates ``alpha_rate``, ``phi_rate``, ``cable_rates``,
    ``joint_velocities`` (built on first use).
    """

    def __init__(self, topology: Topology, fidelity: str, layout: ParameterLayout):
        t = topology
        self.topology, self.fidelity, self.layout = t, fidelity, layout
        self.n_end = t.n_nodes
        self.n_joint = t.n_legs if fidelity == "jointed" else 0
        self.n_nodes = self.n_end + self.n_joint
        self.nq = 3 * self.n_nodes
        self.nx = 2 * self.nq
        self.nu = t.n_legs
        self.node_names = list(t.node_labels) + [f"j{k + 1}" for k in range(self.n_joint)]
        self.q = ca.vertcat(*[ca.SX.sym(f"q_{n}_{c}") for n in self.node_names for c in "xyz"])
        self.v = ca.vertcat(*[ca.SX.sym(f"v_{n}_{c}") for n in self.node_names for c in "xyz"])
        self.u = ca.vertcat(*[ca.SX.sym(f"u_leg{k + 1}") for k in range(self.nu)]) if self.nu else empty()
        self.p = ca.SX.sym("p", layout.size)
        self.x = ca.vertcat(self.q, self.v)
        self.par = ParameterSymbols(self.p, layout)
        self.positions = [self.node(i) for i in range(self.n_nodes)]
        self._legs()
        self.cable_vectors = [self.positions[j] - self.positions[i] for i, j in t.cables]
        self.cable_lengths = (ca.vertcat(*[sym.safe_norm(s) for s in self.cable_vectors]) if t.n_cables
                              else empty())

    # ------------------------------------------------------------------ accessors
    def node(self, i: int, x: ca.SX | None = None) -> ca.SX:
        """The 3-vector of node ``i`` in ``x`` (default ``q``; pass ``v`` for its velocity)."""
        x = self.q if x is None else x
        return x[3 * i:3 * i + 3]

    def joint_node_index(self, leg: int) -> int:
        """Index of leg ``leg``'s joint node (``jointed`` only)."""
        if self.fidelity != "jointed":
            raise ValueError("the lumped model has no joint nodes")
        return self.n_end + leg

    @property
    def heights(self) -> ca.SX:
        """z coordinate of every node (m)."""
        return self.q[2::3]

    # ------------------------------------------------------------------ legs: α, φ, joint positions
    def _legs(self):
        t, X, par = self.topology, self.positions, self.par
        half_bar = par("half_bar_length")
        ends_centroid = sum(X[:self.n_end]) / self.n_end
        alpha, phi, joints = [], [], []
        for k, (i, j) in enumerate(t.legs):
            end_i, end_j = X[i], X[j]
            mid = 0.5 * (end_i + end_j)
            chord = end_j - end_i
            axis = chord / sym.safe_norm(chord)
            partner = t.partner(k)
            ref_pt = (ends_centroid if partner is None
                      else 0.5 * (X[t.legs[partner][0]] + X[t.legs[partner][1]]))
            outward = mid - ref_pt
            outward = outward - ca.dot(outward, axis) * axis
            # The roll angle is invariant to the length of the reference direction (sine and cosine scale
            # together), so it is normalised with a 1 mm regulariser: exact away from the degenerate
            # line-up of a leg with its partner (|outward| ~ 0.15 m normally), and a bounded Hessian
            # (~1/mm, not ~1/ε) when they do line up.
            outward_unit = outward / sym.safe_norm(outward, sym.EPS_REFERENCE)
            if self.fidelity == "jointed":
                joint = X[self.joint_node_index(k)]
                alpha.append(sym.interior_angle(end_i - joint, end_j - joint))
                bend = joint - mid
                bend = bend - ca.dot(bend, axis) * axis
                phi.append(sym.signed_angle_about(outward_unit, bend, axis))
                joints.append(joint)
            else:
                d = sym.safe_norm(chord)
                alpha.append(sym.angle_from_chord(d, half_bar[k]))
                rise = ca.sqrt(ca.fmax(half_bar[k] ** 2 - d * d / 4, 0) + sym.EPS_LENGTH ** 2)
                joints.append(mid + rise * outward_unit)
        self.alpha = ca.vertcat(*alpha) if alpha else empty()
        self.phi = ca.vertcat(*phi) if phi else empty()
        self.joint_positions = joints

    # ------------------------------------------------------------------ rates (AD, built on first use)
    @cached_property
    def alpha_rate(self) -> ca.SX:
        """``α̇ = ∂α/∂q · v`` (rad/s), one per leg."""
        return ca.jtimes(self.alpha, self.q, self.v) if self.nu else empty()

    @cached_property
    def phi_rate(self) -> ca.SX:
        """``φ̇ = ∂φ/∂q · v`` (rad/s), one per leg of the ``jointed`` fidelity."""
        return ca.jtimes(self.phi, self.q, self.v) if self.phi.numel() else empty()

    @cached_property
    def cable_rates(self) -> ca.SX:
        """``ḋ = ∂d/∂q · v`` (m/s), one per cable."""
        return ca.jtimes(self.cable_lengths, self.q, self.v) if self.topology.n_cables else empty()

    @cached_property
    def joint_velocities(self) -> list:
        """Velocity 3-vector of every leg's joint position (the joint node's ``v`` for ``jointed``)."""
        if self.fidelity == "lumped":
            return [ca.jtimes(jp, self.q, self.v) for jp in self.joint_positions]
        return [self.node(self.joint_node_index(k), self.v) for k in range(self.n_joint)]
