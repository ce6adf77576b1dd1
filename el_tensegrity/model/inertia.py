r"""Inertia in node coordinates: rigid blocks, element mass matrices, ``M``, ``T``, COM and momentum.

Every material point of a rigid rod is linear in the rod's end nodes, so the kinetic energy is a constant
quadratic form ``T = ½ q̇ᵀ M q̇`` with ``M = M̃ ⊗ I₃`` (``M̃`` node level, n_nodes × n_nodes, depending on
``p`` only).  It is assembled element by element:

* a uniform thin rod of mass m between nodes a, b:  ``T = (m/6)(|v_a|² + v_a·v_b + |v_b|²)``, i.e.
  ``M̃_aa = M̃_bb = m/3``, ``M̃_ab = m/6``;
* a point mass m at ``a + s(b − a)``:  ``T = ½ m |v_a + s(v_b − v_a)|²``, i.e. ``M̃_aa = m(1 − s)²``,
  ``M̃_bb = m s²``, ``M̃_ab = m s(1 − s)``.

A ``jointed`` leg is two half-rods (end i → joint, end j → joint), each carrying half of the bar mass and
half of the attached mass (uniformly spread with ``attached_uniform = 1``, or as a point mass
``attached_offset`` from the joint); a ``lumped`` leg is one uniform rod of the leg's mass between its
end nodes; a bar is one uniform rod.  Legs and bars share no nodes and cables are massless, so ``M̃`` is
block-diagonal with one :class:`MassBlock` per leg and per bar (legs first, in topology order).

The mass weights ``m_i`` (row sums of ``M̃``) are exact lumped masses for gravity, the COM and the linear
momentum of rods: ``Σ_i m_i q_i = ∫ x dm``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .kinematics import Kinematics

__all__ = ["MassBlock", "Inertia"]


@dataclass
class MassBlock:
    """One rigid member in node coordinates: ``label`` (``"leg1"``, ``"bar2"``), its node indices
    (``jointed`` leg: end i, joint, end j; otherwise the two end nodes) and its node-level mass matrix."""

    label: str
    nodes: list
    mass: ca.SX  # |nodes| × |nodes| node-level mass matrix M̃ of the block (kg)


class Inertia:
    """``Inertia(kin)``: the mass blocks, ``Mt`` (M̃), ``M``, ``T``, ``mass_weights``, ``total_mass``,
    ``com``, ``com_velocity``, ``linear_momentum``, ``angular_momentum`` of the model with kinematics
    ``kin`` (see the module docstring)."""

    def __init__(self, kin: Kinematics):
        self.kin = kin
        self._kinetic = 0
        self.blocks: list[MassBlock] = self._blocks()
        n = kin.n_nodes
        Mt = ca.SX.zeros(n, n)
        for b in self.blocks:
            for a_loc, a in enumerate(b.nodes):
                for c_loc, c in enumerate(b.nodes):
                    Mt[a, c] = b.mass[a_loc, c_loc]
        self.Mt = Mt
        self.mass_weights = ca.sum2(Mt)
        self.total_mass = ca.sum1(self.mass_weights)  # Σ m_i (kg)
        self.M = ca.kron(Mt, ca.SX.eye(3))
        self.T = self._kinetic

    # ------------------------------------------------------------------ elements
    def _rod(self, m, ia, ib, block, la, lb):
        """A uniform rod of mass ``m`` between nodes ``ia``, ``ib`` (local indices ``la``, ``lb``)."""
        va, vb = self.kin.node(ia, self.kin.v), self.kin.node(ib, self.kin.v)
        self._kinetic += m / 6 * (ca.dot(va, va) + ca.dot(va, vb) + ca.dot(vb, vb))
        block[la, la] += m / 3
        block[lb, lb] += m / 3
        block[la, lb] += m / 6
        block[lb, la] += m / 6

    def _point(self, m, ia, ib, s, block, la, lb):
        """A point mass ``m`` at ``(1 − s)·n_ia + s·n_ib``."""
        vp = (1 - s) * self.kin.node(ia, self.kin.v) + s * self.kin.node(ib, self.kin.v)
        self._kinetic += 0.5 * m * ca.dot(vp, vp)
        block[la, la] += m * (1 - s) ** 2
        block[lb, lb] += m * s ** 2
        block[la, lb] += m * s * (1 - s)
        block[lb, la] += m * s * (1 - s)

    def _blocks(self) -> list[MassBlock]:
        kin, par, t = self.kin, self.kin.par, self.kin.topology
        uniform = par("attached_uniform")
        half_bar = par("half_bar_length")
        blocks = []
        for k, (i, j) in enumerate(t.legs):
            bar_mass, attached, lh = par("leg_bar_mass")[k], par("attached_mass")[k], half_bar[k]
            if kin.fidelity == "jointed":
                J = kin.joint_node_index(k)
                block = ca.SX.zeros(3, 3)  # local order: end i, joint, end j
                s = 1 - par("attached_offset")[k] / lh  # point-mass fraction from the end node
                for end, le in ((i, 0), (j, 2)):
                    self._rod(bar_mass / 2 + uniform * attached / 2, end, J, block, le, 1)
                    self._point((1 - uniform) * attached / 2, end, J, s, block, le, 1)
                blocks.append(MassBlock(f"leg{k + 1}", [i, J, j], block))
            else:
                block = ca.SX.zeros(2, 2)
                self._rod(bar_mass + attached, i, j, block, 0, 1)
                blocks.append(MassBlock(f"leg{k + 1}", [i, j], block))
        for k, (i, j) in enumerate(t.bars):
            block = ca.SX.zeros(2, 2)
            self._rod(par("bar_mass")[k], i, j, block, 0, 1)
            blocks.append(MassBlock(f"bar{k + 1}", [i, j], block))
        return blocks

    # ------------------------------------------------------------------ mass properties
    def _weighted_mean(self, x: ca.SX) -> ca.SX:
        return ca.vertcat(*[ca.dot(self.mass_weights, x[c::3]) for c in range(3)]) / self.total_mass

    @property
    def com(self) -> ca.SX:
        """Centre of mass ``Σ m_i q_i / Σ m_i`` (m)."""
        return self._weighted_mean(self.kin.q)

    @property
    def com_velocity(self) -> ca.SX:
        """COM velocity (m/s)."""
        return self._weighted_mean(self.kin.v)

    def momentum(self) -> tuple[ca.SX, ca.SX]:
        """Linear ``Σ_ij M̃_ij v_j`` (kg·m/s) and angular ``Σ_ij M̃_ij q_i × v_j`` (about the origin, kg·m²/s)
        momentum, block by block."""
        kin = self.kin
        linear = ca.SX.zeros(3)
        angular = ca.SX.zeros(3)
        for b in self.blocks:
            for a_loc, ia in enumerate(b.nodes):
                for c_loc, ic in enumerate(b.nodes):
                    mij = b.mass[a_loc, c_loc]
                    linear += mij * kin.node(ic, kin.v)
                    angular += mij * ca.cross(kin.node(ia), kin.node(ic, kin.v))
        return linear, angular
