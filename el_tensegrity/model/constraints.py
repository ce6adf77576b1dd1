r"""Rigid members as holonomic constraints, and the closed-form elimination of their multipliers.

Residuals
---------
Each rigid member (a half-bar of a ``jointed`` leg; a bar in either fidelity) between nodes i and j of
length l is the constraint::

    g = (|n_j − n_i|² − l²) / (2l) = 0        (≈ the length error in m for small errors)

named ``leg<k>a`` / ``leg<k>b`` (end i / end j to the joint of leg k) or ``bar<k>``.  The report writes
the same kind of constraint with multipliers (sec. 5.2.4, eq 5.16–5.18, there on the leg's end-node
distance).  A ``lumped`` leg has none (its legs are compressible members).

Equations of motion and Baumgarte stabilisation
-----------------------------------------------
``M q̈ = f(q, q̇, u) + Jᵀ λ`` with ``J = ∂g/∂q``, and the constraint imposed at acceleration level with
Baumgarte stabilisation of rate β (``stabilisation_rate``, 1/s):

    J q̈ + J̇ q̇ + 2β J q̇ + β² g = 0.

``M`` is block-diagonal over rigid members (legs share no nodes, cables are massless) and every
constraint touches one block, so ``J M⁻¹ Jᵀ`` is block-diagonal too, with 2 × 2 blocks (a jointed leg)
or 1 × 1 blocks (a bar).  Per block b:

    λ_b = (J_b M_b⁻¹ J_bᵀ + 10⁻¹² I)⁻¹ (−J̇_b q̇_b − 2β J_b q̇_b − β² g_b − J_b M_b⁻¹ f_b),
    q̈_b = M_b⁻¹ (f_b + J_bᵀ λ_b).

The 1e-12 kg⁻¹ Tikhonov term keeps λ finite at the (unphysical) states where a rigid member has zero
length and J loses rank; its relative effect on the manifold is ~1e-13.  The result is a plain ODE
``ẋ = F(x, u, p)``; on the constraint manifold the Baumgarte terms vanish, so energy and momentum are those
of the exact constrained Lagrangian.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from .inertia import MassBlock
from .kinematics import Kinematics, ParameterSymbols, empty

__all__ = ["BlockConstraints", "rigid_member_constraints", "Elimination", "eliminate_multipliers",
           "TIKHONOV"]

TIKHONOV = 1e-12  # kg⁻¹, added to the diagonal of every J M⁻¹ Jᵀ block


@dataclass
class BlockConstraints:
    """The constraints of one mass block: residual expressions (m) and their names."""

    residuals: list = field(default_factory=list)
    names: list = field(default_factory=list)

    def add(self, name: str, node_a: ca.SX, node_b: ca.SX, length) -> None:
        """The rigid distance ``length`` between the 3-vectors ``node_a`` and ``node_b``."""
        d = node_a - node_b
        self.residuals.append((ca.dot(d, d) - length ** 2) / (2 * length))
        self.names.append(name)


def rigid_member_constraints(kin: Kinematics, par: ParameterSymbols) -> list[BlockConstraints]:
    """Constraints of every mass block, in the block order of :class:`~el_tensegrity.model.inertia.Inertia`
    (legs, then bars)."""
    t, out = kin.topology, []
    half_bar = par("half_bar_length")
    for k, (i, j) in enumerate(t.legs):
        c = BlockConstraints()
        if kin.fidelity == "jointed":
            joint = kin.node(kin.joint_node_index(k))
            for end, suffix in ((i, "a"), (j, "b")):
                c.add(f"leg{k + 1}{suffix}", kin.node(end), joint, half_bar[k])
        out.append(c)
    for k, (i, j) in enumerate(t.bars):
        c = BlockConstraints()
        c.add(f"bar{k + 1}", kin.node(j), kin.node(i), par("bar_length")[k])
        out.append(c)
    return out


@dataclass
class Elimination:
    """Result of :func:`eliminate_multipliers`: accelerations ``a`` (m/s², nq), multipliers ``lam`` (one
    per constraint; N, as J is dimensionless for residuals in m), the stacked ``residual`` (m) and its
    ``names``."""

    a: ca.SX
    lam: ca.SX
    residual: ca.SX
    names: list


def eliminate_multipliers(kin: Kinematics, blocks: list[MassBlock], constraints: list[BlockConstraints],
                          force: ca.SX, rate: ca.SX) -> Elimination:
    """Accelerations and multipliers of ``M q̈ = force + Jᵀλ`` with Baumgarte rate ``rate``, block by
    block in closed form (see the module docstring)."""
    q, v = kin.q, kin.v
    acc = [None] * kin.nq
    lam_all, residuals, names = [], [], []
    for b, c in zip(blocks, constraints):
        idx = [3 * n + k for n in b.nodes for k in range(3)]
        qb, vb, fb = q[idx], v[idx], force[idx]
        Minv = ca.kron(ca.inv(b.mass), ca.SX.eye(3))
        if c.residuals:
            gb = ca.vertcat(*c.residuals)
            Jb = ca.jacobian(gb, qb)
            Jv = ca.mtimes(Jb, vb)
            Jdot_v = ca.jtimes(Jv, qb, vb)
            rhs = -Jdot_v - 2 * rate * Jv - rate ** 2 * gb - ca.mtimes(Jb, ca.mtimes(Minv, fb))
            A = ca.mtimes(Jb, ca.mtimes(Minv, Jb.T)) + TIKHONOV * ca.SX.eye(Jb.shape[0])
            lam = ca.solve(A, rhs) if A.shape[0] > 1 else rhs / A
            ab = ca.mtimes(Minv, fb + ca.mtimes(Jb.T, lam))
            lam_all.append(lam)
            residuals.append(gb)
            names.extend(c.names)
        else:
            ab = ca.mtimes(Minv, fb)
        for r, ii in enumerate(idx):
            acc[ii] = ab[r]
    return Elimination(ca.vertcat(*acc), ca.vertcat(*lam_all) if lam_all else empty(),
                       ca.vertcat(*residuals) if residuals else empty(), names)
