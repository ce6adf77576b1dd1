r"""The symbolic Euler–Lagrange model: one Lagrangian, equations of motion by automatic differentiation.

Coordinates
-----------
``q`` stacks the Cartesian coordinates (x, y, z; m) of the model's nodes: first the topology's end nodes
(``q_n01_x`` …), then, for the ``jointed`` fidelity, one joint node per leg (``q_j1_x`` …).  ``v = q̇``.
``u`` holds one motor torque per leg (N·m; **positive closes the joint**, i.e. decreases α).  ``p`` is
the runtime parameter vector (:mod:`el_tensegrity.layout`).  The state of the first-order system is
``x = [q; v]``.

Lagrangian
----------
``L(q, q̇) = T(q̇) − V(q)`` with

* ``T = ½ q̇ᵀ M q̇`` assembled element by element: a uniform thin rod of mass m between nodes a, b has
  ``T = (m/6)(|v_a|² + v_a·v_b + |v_b|²)``; a point mass at ``a + s(b − a)`` has ``T = ½ m |v_a + s(v_b − v_a)|²``.
  In node coordinates every material point of a rigid rod is linear in its end nodes, so ``M`` is
  constant (it depends on ``p`` only).  ``M = M̃ ⊗ I₃``.
* ``V = V_gravity + V_cable + V_torsion + V_barrier + V_roll (+ V_ground)``:

  - gravity (eq 5.5): ``V_g = g Σ_i m_i z_i`` with ``m_i`` the row sums of ``M̃`` (exact for rods);
  - cables (eq 2.2, 5.7): ``½ k [d − l₀]₊²``, tension only (exact switch, or softplus for optimisers);
  - torsion springs (eq 2.9, 5.8): ``½ κ (α_r − α)²``;
  - joint limits (eq 6.1 in the joint angle): ``E₀ [exp(p(α − α_max)) + exp(p(α_min − α))]``;
  - roll spring (``jointed`` only): ``½ k_φ φ²`` with φ the rotation of the bend plane about the leg's
    end-to-end axis, measured from the outward direction in the pair plane (away from the parallel
    partner's midpoint; away from the centroid of all end nodes for legs without a partner);
  - ground elastic energy (with ``ground=True``): ``k_g δ^{n+1}/(n+1)``, δ = max(−z, 0) per contact node;
  - member contact (with ``member_contact=True``, default = ``ground``): ``½ k_m [2r − d]₊²`` for every pair
    of solid segments (half-bars, bars) sharing no node, d the closest-point distance
    (:mod:`el_tensegrity.contact`).

Non-conservative generalised forces: the Rayleigh dissipation ``D = ½ Σ c_s H(d − l₀) ḋ² + ½ Σ c_t α̇²
+ ½ Σ c_φ φ̇²`` (eq 3.1, 3.2) gives ``Q_D = −∂D/∂q̇``; motors by virtual work ``Q_u = −Σ u_k ∇α_k``;
Hunt–Crossley damping and regularised Coulomb–Stribeck friction (eq 3.3–3.6) on the ground:
``F_n = max(k_g δⁿ (1 + c_g δ̇), 0)`` (its elastic part ``k_g δⁿ`` comes from ``V_ground``, the rest is a
force), friction ``F_t = −μ(|v_T|) F_n v_T / sqrt(|v_T|² + v_reg²)`` with
``μ = μ_k + (μ_s − μ_k) exp(−(|v_T|/v_S)^δσ)`` on every contact node; member-contact damping along the
contact normal, ``c_eff = c_m min(δ_m/(0.1 r), 1)``, total member normal force clamped at zero.
``m["dissipation"]`` returns the power (W) of every mechanism in :data:`DISSIPATION_TERMS`;
``m["ode_power"]`` returns ``ẋ`` together with those powers and the motor powers (for the power-balance
quadratures of :mod:`el_tensegrity.simulation`).

Rigid members (half-bars of ``jointed`` legs, bars) are holonomic constraints
``g = (|n_j − n_i|² − l²)/(2l) = 0`` (≈ length error in m).  The equations of motion

    M q̈ = f(q, q̇, u) + Jᵀ λ,      J q̈ + J̇ q̇ + 2β J q̇ + β² g = 0   (Baumgarte, rate β)

are solved for ``q̈`` and ``λ`` in closed form: ``M`` is block-diagonal over rigid members (legs share no
nodes, cables are massless) and each constraint touches one block, so ``J M⁻¹ Jᵀ`` is block-diagonal with
2 × 2 blocks (a jointed leg) or 1 × 1 blocks (a bar).  The result is a plain ODE ``ẋ = F(x, u, p)`` that
IDAS, CVODES, explicit integrators and the code generator all accept.  On the constraint manifold the
Baumgarte terms vanish, so energy and momentum are those of the exact constrained Lagrangian.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from . import symbolic as sym
from .options import CABLE_LAWS, FIDELITIES, check_option
from .contact import MEMBER_DAMPING_RAMP, member_pairs, member_segments, segment_distance
from ..params.layout import ParameterLayout, make_layout, parameter_vector
from ..topology import Topology, icosahedron

__all__ = ["Model", "build_model", "ENERGY_TERMS", "DISSIPATION_TERMS"]

ENERGY_TERMS = ("kinetic", "gravity", "cable", "torsion", "barrier", "roll", "ground", "member_contact")
DISSIPATION_TERMS = ("cable_damping", "joint_damping", "roll_damping", "ground_damping", "friction",
                     "member_damping")

Fidelity = Literal["jointed", "lumped"]


@dataclass
class _Block:
    """A rigid body in node coordinates: its nodes, mass matrix (node level) and constraints."""

    nodes: list
    Mt: ca.SX  # |nodes| × |nodes| node-level mass matrix
    g: list = field(default_factory=list)  # constraint expressions (each ≈ length error, m)
    g_names: list = field(default_factory=list)


class Model:
    """A built symbolic model.  Create with :func:`build_model`.

    Attributes of interest: ``q, v, u, p`` (SX symbols), ``layout`` (:class:`ParameterLayout`),
    ``functions`` (dict of named ``casadi.Function``), ``nq``, ``nx``, ``n_constraints``.
    """

    def __init__(self, topology: Topology, fidelity: Fidelity, cable_law: str, ground: bool,
                 member_contact: bool = False):
        self.topology = topology
        self.fidelity = fidelity
        self.cable_law = cable_law
        self.ground = ground
        self.member_contact = member_contact
        self.layout: ParameterLayout = make_layout(topology)
        self.n_end = topology.n_nodes
        self.n_joint = topology.n_legs if fidelity == "jointed" else 0
        self.n_nodes = self.n_end + self.n_joint
        self.nq = 3 * self.n_nodes
        self.nx = 2 * self.nq
        self.nu = topology.n_legs
        self.node_names = list(topology.node_labels) + [f"j{k + 1}" for k in range(self.n_joint)]
        self.functions: dict[str, ca.Function] = {}
        self._build()

    # ------------------------------------------------------------------ helpers
    def P(self, name):
        return self.p[self.layout.slice(name)]

    def node(self, i, q=None):
        q = self.q if q is None else q
        return q[3 * i:3 * i + 3]

    def joint_node_index(self, leg: int) -> int:
        if self.fidelity != "jointed":
            raise ValueError("the lumped model has no joint nodes")
        return self.n_end + leg

    @property
    def contact_nodes(self) -> list[int]:
        """Nodes that can touch the ground: every end node and, for ``jointed``, every joint."""
        return list(range(self.n_nodes))

    def key(self) -> dict:
        """What defines this model's generated code (for content-hash caching)."""
        t = self.topology
        return {
            "fidelity": self.fidelity, "cable_law": self.cable_law, "ground": self.ground,
            "member_contact": self.member_contact,
            "legs": t.legs, "bars": t.bars, "cables": t.cables, "pairs": t.pairs,
            "nodes": np.round(t.nodes, 12).tolist(),
        }

    # ------------------------------------------------------------------ build
    def _build(self):
        t = self.topology
        q = ca.vertcat(*[ca.SX.sym(f"q_{n}_{c}") for n in self.node_names for c in "xyz"])
        v = ca.vertcat(*[ca.SX.sym(f"v_{n}_{c}") for n in self.node_names for c in "xyz"])
        u = ca.vertcat(*[ca.SX.sym(f"u_leg{k + 1}") for k in range(self.nu)]) if self.nu else ca.SX(0, 1)
        p = ca.SX.sym("p", self.layout.size)
        self.q, self.v, self.u, self.p = q, v, u, p
        P = self.P

        # ---------------------------------------------------------- mass: blocks, T, M̃
        blocks: list[_Block] = []
        T_elem = 0
        mass_weights = ca.SX.zeros(self.n_nodes)  # m_i (row sums of M̃)

        def rod(m, ia, ib, Mt, la, lb):
            nonlocal T_elem
            va, vb = self.node(ia, v), self.node(ib, v)
            T_elem += m / 6 * (ca.dot(va, va) + ca.dot(va, vb) + ca.dot(vb, vb))
            Mt[la, la] += m / 3
            Mt[lb, lb] += m / 3
            Mt[la, lb] += m / 6
            Mt[lb, la] += m / 6

        def point(m, ia, ib, s, Mt, la, lb):
            nonlocal T_elem
            vp = (1 - s) * self.node(ia, v) + s * self.node(ib, v)
            T_elem += 0.5 * m * ca.dot(vp, vp)
            Mt[la, la] += m * (1 - s) ** 2
            Mt[lb, lb] += m * s ** 2
            Mt[la, lb] += m * s * (1 - s)
            Mt[lb, la] += m * s * (1 - s)

        w_uni = P("attached_uniform")
        lh_all = P("half_bar_length")
        for k, (i, j) in enumerate(t.legs):
            mbar, matt, lh = P("leg_bar_mass")[k], P("attached_mass")[k], lh_all[k]
            if self.fidelity == "jointed":
                J = self.joint_node_index(k)
                Mt = ca.SX.zeros(3, 3)  # local order: end i, joint, end j
                s = 1 - P("attached_offset")[k] / lh  # point mass fraction from the end node
                for end, le in ((i, 0), (j, 2)):
                    rod(mbar / 2 + w_uni * matt / 2, end, J, Mt, le, 1)
                    point((1 - w_uni) * matt / 2, end, J, s, Mt, le, 1)
                b = _Block([i, J, j], Mt)
                for end, nm in ((i, "a"), (j, "b")):
                    dvec = self.node(end) - self.node(J)
                    b.g.append((ca.dot(dvec, dvec) - lh ** 2) / (2 * lh))
                    b.g_names.append(f"leg{k + 1}{nm}")
            else:
                Mt = ca.SX.zeros(2, 2)
                rod(mbar + matt, i, j, Mt, 0, 1)
                b = _Block([i, j], Mt)
            blocks.append(b)
        for k, (i, j) in enumerate(t.bars):
            Mt = ca.SX.zeros(2, 2)
            rod(P("bar_mass")[k], i, j, Mt, 0, 1)
            b = _Block([i, j], Mt)
            L = P("bar_length")[k]
            dvec = self.node(j) - self.node(i)
            b.g.append((ca.dot(dvec, dvec) - L ** 2) / (2 * L))
            b.g_names.append(f"bar{k + 1}")
            blocks.append(b)
        self._blocks = blocks

        Mt_full = ca.SX.zeros(self.n_nodes, self.n_nodes)
        for b in blocks:
            for a_loc, a in enumerate(b.nodes):
                for c_loc, c in enumerate(b.nodes):
                    Mt_full[a, c] = b.Mt[a_loc, c_loc]
        mass_weights = ca.sum2(Mt_full)
        M = ca.kron(Mt_full, ca.SX.eye(3))
        T = T_elem
        self.M, self.Mt, self.T = M, Mt_full, T

        # ---------------------------------------------------------- kinematic quantities
        X = [self.node(i) for i in range(self.n_nodes)]
        ends_centroid = sum(X[:self.n_end]) / self.n_end
        alpha, phi, joint_pos = [], [], []
        for k, (i, j) in enumerate(t.legs):
            a, b_ = X[i], X[j]
            mid = 0.5 * (a + b_)
            chord = b_ - a
            e = chord / sym.safe_norm(chord)
            partner = t.partner(k)
            ref_pt = ends_centroid if partner is None else 0.5 * (X[t.legs[partner][0]] + X[t.legs[partner][1]])
            uo = mid - ref_pt
            uo = uo - ca.dot(uo, e) * e
            # The roll angle is invariant to the length of uhat (s and c scale together), so normalise with
            # a 1 mm regulariser: exact away from the degenerate line-up of a leg with its partner
            # (|uo| ~ 0.15 m normally), and a bounded Hessian (~1/mm, not ~1/ε) when they do line up.
            uhat = uo / sym.safe_norm(uo, sym.EPS_REFERENCE)
            if self.fidelity == "jointed":
                Jp = X[self.joint_node_index(k)]
                alpha.append(sym.interior_angle(a - Jp, b_ - Jp))
                w = Jp - mid
                w = w - ca.dot(w, e) * e
                phi.append(sym.signed_angle_about(uhat, w, e))
                joint_pos.append(Jp)
            else:
                d = sym.safe_norm(chord)
                alpha.append(sym.angle_from_chord(d, lh_all[k]))
                h = ca.sqrt(ca.fmax(lh_all[k] ** 2 - d * d / 4, 0) + sym.EPS_LENGTH ** 2)
                joint_pos.append(mid + h * uhat)
        alpha = ca.vertcat(*alpha) if alpha else ca.SX(0, 1)
        phi = ca.vertcat(*phi) if phi else ca.SX(0, 1)
        self.alpha, self.phi = alpha, phi

        cable_vec = [X[j] - X[i] for i, j in t.cables]
        d_c = ca.vertcat(*[sym.safe_norm(s) for s in cable_vec]) if t.n_cables else ca.SX(0, 1)
        width = P("cable_smoothing") if self.cable_law == "smooth" else None
        ext = d_c - P("cable_rest_length")
        ext_pos = sym.positive_part(ext, width)
        taut = sym.step(ext, width)

        # ---------------------------------------------------------- potentials
        g = P("gravity")
        z = q[2::3]
        V_gravity = g * ca.dot(mass_weights, z)
        V_cable = 0.5 * ca.dot(P("cable_stiffness"), ext_pos ** 2)
        V_torsion = 0.5 * ca.dot(P("joint_stiffness"), (P("rest_angle") - alpha) ** 2)
        pl, E0 = P("limit_steepness"), P("limit_energy")
        V_barrier = E0 * ca.sum1(sym.exp_clamped(pl * (alpha - P("joint_max")))
                                 + sym.exp_clamped(pl * (P("joint_min") - alpha))) if self.nu else 0
        V_roll = 0.5 * ca.dot(P("roll_stiffness"), phi ** 2) if self.fidelity == "jointed" and self.nu else ca.SX(0)
        if self.ground:
            depth = ca.fmax(-z, 0)
            n_g = P("ground_exponent")
            # depth^e written so that its derivative w.r.t. the (runtime) exponent is 0, not 0·log 0 = NaN,
            # out of contact (a NaN there poisons the full Jacobian CasADi forms for MX calls / IDAS)
            def dpow(dd, e):
                return ca.if_else(dd > 0, 1, 0) * ca.fmax(dd, 1e-30) ** e
            V_ground = P("ground_stiffness") / (n_g + 1) * ca.sum1(dpow(depth, n_g + 1))
        else:
            depth = ca.SX.zeros(self.n_nodes)
            V_ground = ca.SX(0)
        # member–member contact (see :mod:`el_tensegrity.contact`)
        segs = member_segments(t, self.fidelity)
        self.member_segment_labels = [s_[0] for s_ in segs]
        self.member_pairs = member_pairs(t, self.fidelity) if self.member_contact else []
        self.member_pair_labels = [f"{segs[a][0]}-{segs[b][0]}" for a, b in self.member_pairs]

        def seg_end(e):
            return joint_pos[e[1]] if isinstance(e, tuple) else X[e]

        r_bar = P("bar_radius")
        k_m = P("member_contact_stiffness")
        member_geo = []  # per pair: (ends, weights, unit normal P←Q, distance)
        if self.member_pairs:
            dl = []
            for a, b in self.member_pairs:
                ends = (segs[a][1], segs[a][2], segs[b][1], segs[b][2])
                P0, P1, Q0, Q1 = (seg_end(e) for e in ends)
                d_ab, s_ab, t_ab = segment_distance(P0, P1, Q0, Q1)
                diff = (P0 + s_ab * (P1 - P0)) - (Q0 + t_ab * (Q1 - Q0))
                member_geo.append((ends, (1 - s_ab, s_ab, -(1 - t_ab), -t_ab), diff / d_ab))
                dl.append(d_ab)
            d_m = ca.vertcat(*dl)
            pen_m = ca.fmax(2 * r_bar - d_m, 0)
            V_member = 0.5 * k_m * ca.sumsqr(pen_m)
        else:
            d_m = pen_m = ca.SX(0, 1)
            V_member = ca.SX(0)
        V_terms = {"gravity": V_gravity, "cable": V_cable, "torsion": V_torsion, "barrier": V_barrier,
                   "roll": V_roll, "ground": V_ground, "member_contact": V_member}
        V = sum(V_terms.values())
        self.V = V

        # ---------------------------------------------------------- dissipation and non-conservative forces
        ddot_c = ca.jtimes(d_c, q, v) if t.n_cables else ca.SX(0, 1)
        alpha_dot = ca.jtimes(alpha, q, v) if self.nu else ca.SX(0, 1)
        phi_dot = ca.jtimes(phi, q, v) if phi.numel() else ca.SX(0, 1)
        D_terms = {
            "cable_damping": 0.5 * ca.dot(P("cable_damping") * taut, ddot_c ** 2),
            "joint_damping": 0.5 * ca.dot(P("joint_damping"), alpha_dot ** 2),
            "roll_damping": 0.5 * ca.dot(P("roll_damping"), phi_dot ** 2) if phi.numel() else ca.SX(0),
        }
        Q_terms = {nm: -ca.gradient(D, v) for nm, D in D_terms.items()}
        Q_motor = -ca.mtimes(ca.jacobian(alpha, q).T, u) if self.nu else ca.SX.zeros(self.nq)
        # ground: Hunt–Crossley damping and regularised Coulomb–Stribeck friction (eq 3.3–3.6)
        Q_gd = ca.SX.zeros(self.nq)
        Q_fr = ca.SX.zeros(self.nq)
        F_normal = ca.SX.zeros(self.n_nodes)
        if self.ground:
            n_g = P("ground_exponent")
            for i in range(self.n_nodes):
                vx, vy, vz = v[3 * i], v[3 * i + 1], v[3 * i + 2]
                f_el = P("ground_stiffness") * dpow(depth[i], n_g)
                fn = ca.fmax(f_el * (1 - P("ground_damping") * vz), 0)  # δ̇ = −ż
                F_normal[i] = fn
                Q_gd[3 * i + 2] = fn - f_el
                vt = ca.sqrt(vx * vx + vy * vy + sym.EPS_LENGTH ** 2)
                mu = P("mu_k") + (P("mu_s") - P("mu_k")) * ca.exp(-(vt / P("stribeck_velocity")) ** P("stribeck_exponent"))
                reg = ca.sqrt(vt * vt + P("friction_reg_velocity") ** 2)
                Q_fr[3 * i] = -mu * fn * vx / reg
                Q_fr[3 * i + 1] = -mu * fn * vy / reg
        Q_terms["ground_damping"] = Q_gd
        Q_terms["friction"] = Q_fr
        # member contact.  The forces are applied at the closest points (weights 1−s, s, −(1−t), −t on the
        # segment ends along the unit normal): by the envelope theorem this *is* −∂V_member/∂q (s, t are
        # minimisers or locally constant at a clamp), without differentiating through the clamped solve —
        # ~8× fewer instructions than AD of V_member.  Damping: c_eff = c_m min(δ/(0.1 r), 1), total normal
        # force clamped at 0 (no adhesion); the damped part is the force "member_damping".
        Q_mel = ca.SX.zeros(self.nq)
        Q_mdamp = ca.SX.zeros(self.nq)
        if self.member_pairs:
            if self.fidelity == "lumped":
                jvel = [ca.jtimes(jp, q, v) for jp in joint_pos]
            else:
                jvel = [self.node(self.joint_node_index(k), v) for k in range(self.n_joint)]

            def end_vel(e):
                return jvel[e[1]] if isinstance(e, tuple) else self.node(e, v)

            f_el_m = k_m * pen_m
            fn_l = []
            end_forces: dict = {}
            for r_, (ends, wts, n_ab) in enumerate(member_geo):
                rel_v = sum(w_ * end_vel(e) for w_, e in zip(wts, ends))  # ḋ = n·(v_P − v_Q)
                pen_dot = -ca.dot(n_ab, rel_v)
                c_eff = P("member_contact_damping") * ca.fmin(pen_m[r_] / (MEMBER_DAMPING_RAMP * r_bar), 1)
                fn_r = ca.fmax(f_el_m[r_] + c_eff * pen_dot, 0)
                fn_l.append(fn_r)
                for w_, e in zip(wts, ends):
                    fe, fd_ = end_forces.get(e, (0, 0))
                    end_forces[e] = (fe + w_ * f_el_m[r_] * n_ab, fd_ + w_ * (fn_r - f_el_m[r_]) * n_ab)
            fn_m = ca.vertcat(*fn_l)
            for e, (fe, fd_) in end_forces.items():
                if isinstance(e, tuple) and self.fidelity == "lumped":
                    Q_mel += ca.jtimes(joint_pos[e[1]], q, fe, True)
                    Q_mdamp += ca.jtimes(joint_pos[e[1]], q, fd_, True)
                else:
                    n_idx = self.joint_node_index(e[1]) if isinstance(e, tuple) else e
                    for c_ in range(3):
                        Q_mel[3 * n_idx + c_] += fe[c_]
                        Q_mdamp[3 * n_idx + c_] += fd_[c_]
        else:
            fn_m = ca.SX(0, 1)
        Q_terms["member_damping"] = Q_mdamp
        self.Q_terms, self.D_terms, self.Q_motor = Q_terms, D_terms, Q_motor

        f = -ca.gradient(V - V_member, q) + Q_mel + sum(Q_terms.values()) + Q_motor
        self.f = f

        # ---------------------------------------------------------- constrained accelerations, block by block
        beta = P("stabilisation_rate")
        acc = [None] * self.nq
        lam_all, g_all, g_names = [], [], []
        for b in blocks:
            idx = [3 * n + c for n in b.nodes for c in range(3)]
            qb, vb, fb = q[idx], v[idx], f[idx]
            Mt_inv = ca.inv(b.Mt)
            Minv = ca.kron(Mt_inv, ca.SX.eye(3))
            if b.g:
                gb = ca.vertcat(*b.g)
                Jb = ca.jacobian(gb, qb)
                Jv = ca.mtimes(Jb, vb)
                Jdot_v = ca.jtimes(Jv, qb, vb)
                rhs = -Jdot_v - 2 * beta * Jv - beta ** 2 * gb - ca.mtimes(Jb, ca.mtimes(Minv, fb))
                # J M⁻¹ Jᵀ plus a 1e-12 kg⁻¹ Tikhonov term: it keeps λ finite at the (unphysical) states where a
                # rigid member has zero length and J loses rank; relative effect ~1e-13 on the manifold
                A = ca.mtimes(Jb, ca.mtimes(Minv, Jb.T)) + 1e-12 * ca.SX.eye(Jb.shape[0])
                lam = ca.solve(A, rhs) if A.shape[0] > 1 else rhs / A
                ab = ca.mtimes(Minv, fb + ca.mtimes(Jb.T, lam))
                lam_all.append(lam)
                g_all.append(gb)
                g_names.extend(b.g_names)
            else:
                ab = ca.mtimes(Minv, fb)
            for r, ii in enumerate(idx):
                acc[ii] = ab[r]
        a_expr = ca.vertcat(*acc)
        lam = ca.vertcat(*lam_all) if lam_all else ca.SX(0, 1)
        gvec = ca.vertcat(*g_all) if g_all else ca.SX(0, 1)
        self.constraint_names = g_names
        self.n_constraints = gvec.numel()
        Jg = ca.jacobian(gvec, q) if self.n_constraints else ca.SX(0, self.nq)
        self.a, self.lam, self.g = a_expr, lam, gvec

        # ---------------------------------------------------------- functions
        x = ca.vertcat(q, v)
        self.x = x
        qs, vs, us, ps = ["q", "v", "u", "p"]
        F = {}
        F["ode"] = ca.Function("ode", [x, u, p], [ca.vertcat(v, a_expr)], ["x", "u", "p"], ["xdot"])
        F["dynamics"] = ca.Function("dynamics", [q, v, u, p], [a_expr, lam], [qs, vs, us, ps], ["a", "lam"])
        F["mass_matrix"] = ca.Function("mass_matrix", [p], [M], [ps], ["M"])
        F["kinetic_hessian"] = ca.Function("kinetic_hessian", [v, p], [ca.hessian(T, v)[0]], [vs, ps], ["d2T_dv2"])
        E_terms = [T] + [V_terms[k] for k in ENERGY_TERMS[1:]]
        F["energy"] = ca.Function("energy", [q, v, p], E_terms + [T + V],
                                  [qs, vs, ps], list(ENERGY_TERMS) + ["total"])
        F["potential"] = ca.Function("potential", [q, p], [V, ca.gradient(V, q)], [qs, ps], ["V", "dV_dq"])
        F["joint_angles"] = ca.Function("joint_angles", [q, p], [alpha], [qs, ps], ["alpha"])
        F["roll_angles"] = ca.Function("roll_angles", [q, p], [phi], [qs, ps], ["phi"])
        F["joint_positions"] = ca.Function("joint_positions", [q, p], [ca.horzcat(*joint_pos).T if joint_pos
                                                                         else ca.SX(0, 3)], [qs, ps], ["joints"])
        tension = P("cable_stiffness") * ext_pos + P("cable_damping") * taut * ddot_c
        F["cables"] = ca.Function("cables", [q, v, p], [d_c, tension, taut], [qs, vs, ps],
                                  ["length", "tension", "taut"])
        F["constraints"] = ca.Function("constraints", [q, v, p], [gvec, ca.mtimes(Jg, v), Jg],
                                       [qs, vs, ps], ["g", "g_dot", "J"])
        m_tot = ca.sum1(mass_weights)
        com = ca.vertcat(*[ca.dot(mass_weights, q[c::3]) for c in range(3)]) / m_tot
        com_vel = ca.vertcat(*[ca.dot(mass_weights, v[c::3]) for c in range(3)]) / m_tot
        F["com"] = ca.Function("com", [q, v, p], [com, com_vel, m_tot], [qs, vs, ps], ["com", "com_vel", "mass"])
        Lin = ca.SX.zeros(3)
        Ang = ca.SX.zeros(3)
        for b in blocks:
            for a_loc, ia in enumerate(b.nodes):
                for c_loc, ic in enumerate(b.nodes):
                    mij = b.Mt[a_loc, c_loc]
                    Lin += mij * self.node(ic, v)
                    Ang += mij * ca.cross(self.node(ia), self.node(ic, v))
        F["momentum"] = ca.Function("momentum", [q, v, p], [Lin, Ang], [qs, vs, ps], ["linear", "angular"])
        motor_power = -u * alpha_dot if self.nu else ca.SX(0, 1)
        D_powers = [2 * D_terms[k] for k in ("cable_damping", "joint_damping", "roll_damping")]
        D_powers += [-ca.dot(Q_terms[k], v) for k in ("ground_damping", "friction", "member_damping")]
        F["dissipation"] = ca.Function("dissipation", [q, v, p], D_powers, [qs, vs, ps], list(DISSIPATION_TERMS))
        F["motor_power"] = ca.Function("motor_power", [q, v, u, p], [motor_power], [qs, vs, us, ps], ["power"])
        F["contact"] = ca.Function("contact", [q, v, p], [F_normal, depth], [qs, vs, ps], ["normal_force", "depth"])
        F["member_contact"] = ca.Function("member_contact", [q, v, p], [d_m, fn_m], [qs, vs, ps],
                                          ["distance", "normal_force"])
        F["ode_power"] = ca.Function("ode_power", [x, u, p], [ca.vertcat(v, a_expr), ca.vertcat(*D_powers, motor_power)],
                                     ["x", "u", "p"], ["xdot", "power"])
        self.functions = F

    # ------------------------------------------------------------------ numeric conveniences
    def __getitem__(self, name: str) -> ca.Function:
        try:
            return self.functions[name]
        except KeyError:
            raise KeyError(f"model has no function {name!r}; available: {sorted(self.functions)}") from None

    def parameters(self, params, **kw) -> np.ndarray:
        """Runtime parameter vector for this model's topology (see :func:`layout.parameter_vector`)."""
        return parameter_vector(params, self.topology, **kw)

    def split_state(self, x):
        x = np.asarray(x, float).ravel()
        return x[:self.nq], x[self.nq:]

    def joint_initial_positions(self, X_end: np.ndarray, pvec) -> np.ndarray:
        """Joint nodes bent outward (away from the partner) for end nodes ``X_end`` (n_end, 3)."""
        vals = self.layout.unpack(pvec)
        t = self.topology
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

    def reference_configuration(self, pvec, face=None, height: float = 0.0) -> np.ndarray:
        """``q`` of the undeformed structure: legs at their rest angle, joints bent outward.

        The topology's node geometry is scaled so that the mean leg end-node distance is
        ``2 l_h sin(α_r/2)``.  With ``face`` (3 node indices) the structure rests on that face at z = 0;
        ``height`` lifts it.  The result is projected onto the rigid-member constraints.
        """
        from ..topology import rest_on_face

        vals = self.layout.unpack(pvec)
        t = self.topology
        X = np.array(t.nodes, float)
        if t.n_legs:
            target = np.mean(2 * vals["half_bar_length"] * np.sin(vals["rest_angle"] / 2))
            X = X * (target / np.mean(t.leg_end_distances()))
        if face is not None:
            X = rest_on_face(X, face)
        X = X + np.array([0.0, 0.0, height])
        parts = [X]
        if self.fidelity == "jointed":
            parts.append(self.joint_initial_positions(X, pvec))
        q = np.vstack(parts).ravel()
        q, _ = self.project(q, np.zeros(self.nq), pvec)
        return q

    def project(self, q, v, pvec, tol: float = 1e-13, max_iter: int = 50):
        """Project ``(q, v)`` onto the rigid-member constraints: Gauss–Newton on ``g(q) = 0`` (minimum-norm
        steps), then the mass-weighted velocity projection ``v ← v − M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹ J v``."""
        q = np.asarray(q, float).ravel().copy()
        v = np.asarray(v, float).ravel().copy()
        if self.n_constraints == 0:
            return q, v
        cf = self.functions["constraints"]
        for _ in range(max_iter):
            gval, _, J = cf(q, v, pvec)
            gval, J = gval.full().ravel(), J.full()
            if np.max(np.abs(gval)) < tol:
                break
            q -= J.T @ np.linalg.solve(J @ J.T, gval)
        else:
            raise RuntimeError(f"constraint projection did not converge: max |g| = {np.max(np.abs(gval)):.3g} m")
        _, Jv, J = cf(q, v, pvec)
        J = J.full()
        M = self.functions["mass_matrix"](pvec).full()
        MinvJT = np.linalg.solve(M, J.T)
        v -= MinvJT @ np.linalg.solve(J @ MinvJT, Jv.full().ravel())
        return q, v


def build_model(topology: Topology | None = None, fidelity: Fidelity = "jointed", *,
                cable_law: str = "exact", ground: bool = False, member_contact: bool | None = None) -> Model:
    """Build the symbolic model.

    Parameters
    ----------
    topology : the tensegrity (default: :func:`~el_tensegrity.topology.icosahedron`).
    fidelity : ``"jointed"`` (each joint a node, rigid half-bars, roll spring) or ``"lumped"`` (end nodes
        only, joint angle from the end-node distance, report chapters 2, 3, 5).
    cable_law : ``"exact"`` (tension-only switch) or ``"smooth"`` (softplus of width ``cable_smoothing``).
    ground : include the ground plane z = 0 (Hunt–Crossley normal force, Coulomb–Stribeck friction).
    member_contact : include the member–member contact penalty between every pair of solid segments that
        share no node (:mod:`el_tensegrity.contact`).  Default: the value of ``ground`` (contact models are
        the simulation models; the free-space models used for model-level checks stay small).
    """
    if topology is None:
        topology = icosahedron()
    if not isinstance(topology, Topology):
        raise TypeError(f"topology must be a Topology, got {type(topology).__name__}")
    check_option("fidelity", fidelity, FIDELITIES)
    check_option("cable_law", cable_law, CABLE_LAWS)
    if member_contact is None:
        member_contact = bool(ground)
    return Model(topology, fidelity, cable_law, bool(ground), bool(member_contact))
