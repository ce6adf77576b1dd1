r"""The model's force structure: the generalised force as a sum of small *elements*, and the accelerations
as one small function per rigid *mass block* — what a cheap, exact Jacobian of ``ode_power`` is built from.

Why
---
``ẋ = [v; a]`` with ``a_b = E_b(q_b, v_b, f_b)`` per mass block b (a ``jointed`` leg: end i, joint, end j;
a bar: its two end nodes; :mod:`~el_tensegrity.model.constraints`): the multipliers are eliminated block
by block, so block b's accelerations depend on its own coordinates and on the force ``f_b`` acting on its
nodes, and *affinely* on that force.  The force is a sum of elements, each acting on a few nodes:

=============  ========================================  =====================================================
kind           support (nodes)                           terms (energy → force by AD; dissipation; power)
=============  ========================================  =====================================================
``cable``      its two end nodes                         ½ k [d − l₀]₊², ½ c H ḋ² (``cable_damping``)
``leg``        end i, joint, end j, and the parallel      ½ κ (α_r − α)², the joint-limit barrier, ½ c_t α̇²
               partner's two end nodes (the roll          (``joint_damping``), the motor −(∂α/∂q)ᵀ u and
               reference; all end nodes without one)      its power −u α̇, ½ k_φ φ², ½ c_φ φ̇² (``roll_damping``)
``ground``     one node                                   k_g δ^{n+1}/(n+1), Hunt–Crossley damping
                                                          (``ground_damping``), friction (``friction``)
``pair``       the four ends of two segments              member contact, closed-form elastic force and
                                                          damping (``member_damping``)
=============  ========================================  =====================================================

Gravity depends on ``p`` only and is added inside the block function.  Hence, with ``A_b = ∂E_b/∂f_b``,

    ∂a_b/∂x = ∂E_b/∂(q_b, v_b) + A_b Σ_e ∂f_{e,b}/∂x_e,     ∂P_m/∂x = Σ_e ∂P_{e,m}/∂x_e,

and the same for ``u`` and ``p``: a sum of small dense element Jacobians, mapped over the elements of a
kind (each kind's code is generated once), instead of one Jacobian of the whole 23 k-instruction
right-hand side (613 k instructions, 18 MB of C).  A member pair contributes exactly nothing — force,
power and every derivative — while its segments are apart (the penetration ``[2r − d]₊`` and the damping
ramp vanish with their derivatives), so its Jacobian needs evaluating only in contact.

Each element's force and powers are the model's own per-element expressions (cable lengths and rates,
joint and roll angles and rates, depths and normal forces, the friction force entries of a node, the
member pairs' end forces), with the energies ½ k s², ½ κ (α_r − α)², … written per element: their sum is
the model's ``f`` (checked by :func:`check` and the tests, to rounding).

:func:`structure` returns the kinds (:class:`ElementKind`, :class:`BlockKind`): one SX Function per kind,
built from its first element, and per element the indices that gather its inputs (nodes, torques,
parameters) from the model's vectors.  ``None`` when the model has no such structure (``lumped``: its
joint positions are computed points whose member forces are pulled back through the chord geometry).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import symbolic as sym
from .constraints import eliminate_multipliers, rigid_member_constraints
from .dissipation import DISSIPATION_TERMS

__all__ = ["ElementKind", "BlockKind", "Structure", "structure", "check"]


@dataclass
class ElementKind:
    """Elements of one kind: ``fn(x_loc, u_loc, p_loc) → (f_loc, P_loc)`` with ``x_loc = [q; v]`` of the
    support nodes (in ``nodes`` order), ``u_loc`` its motor torques, ``p_loc`` its parameter entries;
    ``f_loc`` the generalised force on the support nodes (3 per node, N) and ``P_loc`` its powers (W).
    ``nodes``, ``torques``, ``params``, ``power_rows``: one row per element (indices into the nodes, ``u``,
    ``p`` and the rows of ``ode_power``'s ``power`` output).  ``contact``: for member pairs, the Function
    ``(x_loc, p_loc) → 1 if the segments touch else 0`` (outside contact the element is exactly zero)."""

    name: str
    fn: ca.Function
    nodes: np.ndarray
    torques: np.ndarray
    params: np.ndarray
    power_rows: np.ndarray
    contact: ca.Function | None = None

    @property
    def n(self) -> int:
        return self.nodes.shape[0]


@dataclass
class BlockKind:
    """Mass blocks of one kind: ``fn(q_b, v_b, f_b, p_b) → a_b`` (the accelerations of the block's nodes,
    gravity included, ``f_b`` every other force on them); ``nodes`` and ``params`` one row per block."""

    name: str
    fn: ca.Function
    nodes: np.ndarray
    params: np.ndarray

    @property
    def n(self) -> int:
        return self.nodes.shape[0]


@dataclass
class Structure:
    """The element and block kinds of a model (see the module docstring)."""

    elements: list
    blocks: list
    n_power: int


# ---------------------------------------------------------------------------------------------- elements
def _node_vec(x, n):
    return x[3 * n:3 * n + 3]


def _elements(model) -> list[tuple]:
    """Every element as ``(kind, support nodes, torques, force on the support (SX, 3 per node), {power row:
    SX}, index in its family, family size)`` (a family: the cables, the legs, the nodes, the member pairs),
    from the model's per-element expressions."""
    kin, par = model.kinematics, model.kinematics.par
    q, v, u = kin.q, kin.v, kin.u
    t = model.topology
    row = {m: k for k, m in enumerate(DISSIPATION_TERMS)}
    out = []

    def force(V, D, nodes, extra=0):
        """−∂V/∂q − ∂D/∂v (+ extra) on ``nodes``."""
        qs = ca.vertcat(*[_node_vec(q, n) for n in nodes])
        vs = ca.vertcat(*[_node_vec(v, n) for n in nodes])
        f = -ca.gradient(V, qs) if not _is_zero(V) else ca.SX.zeros(qs.numel())
        if not _is_zero(D):
            f = f - ca.gradient(D, vs)
        return f + extra

    cs = model.cable_state
    for c, (i, j) in enumerate(t.cables):
        V = 0.5 * par("cable_stiffness")[c] * cs.stretch[c] ** 2
        D = 0.5 * par("cable_damping")[c] * cs.taut[c] * cs.rate[c] ** 2
        out.append(("cable", [i, j], [], force(V, D, [i, j]), {row["cable_damping"]: 2 * D}, c, t.n_cables))

    if model.fidelity == "jointed":
        steep, scale = par("limit_steepness"), par("limit_energy")
        for k, (i, j) in enumerate(t.legs):
            J = kin.joint_node_index(k)
            partner = t.partner(k)
            ref = list(t.legs[partner]) if partner is not None else [n for n in range(model.n_end) if n not in (i, j)]
            nodes = [i, J, j] + ref
            alpha, rate = kin.alpha[k], kin.alpha_rate[k]
            V = 0.5 * par("joint_stiffness")[k] * (par("rest_angle")[k] - alpha) ** 2
            V = V + scale * (sym.exp_clamped(steep * (alpha - par("joint_max")))
                             + sym.exp_clamped(steep * (par("joint_min") - alpha)))
            V = V + 0.5 * par("roll_stiffness")[k] * kin.phi[k] ** 2
            D_joint = 0.5 * par("joint_damping")[k] * rate ** 2
            D_roll = 0.5 * par("roll_damping")[k] * kin.phi_rate[k] ** 2
            qs = ca.vertcat(*[_node_vec(q, n) for n in nodes])
            tau = model.tau[k]  # the applied torque: u[k], or u[k] clipped to the motor envelope at α̇
            motor = -ca.jacobian(alpha, qs).T * tau
            powers = {row["joint_damping"]: 2 * D_joint, row["roll_damping"]: 2 * D_roll,
                      len(DISSIPATION_TERMS) + k: -tau * rate}
            out.append(("leg", nodes, [k], force(V, D_joint + D_roll, nodes, motor), powers, k, t.n_legs))

    gc = model.ground_contact
    if gc is not None:
        n_exp = par("ground_exponent")
        Q_fric = model.dissipative["friction"].force
        from .contact import contact_power

        for n in range(model.n_nodes):
            V = par("ground_stiffness") / (n_exp + 1) * contact_power(gc.depth[n], n_exp + 1)
            q_damp = gc.normal_force[n] - gc.elastic_force[n]
            extra = ca.vertcat(Q_fric[3 * n], Q_fric[3 * n + 1], q_damp)
            vn = _node_vec(v, n)
            powers = {row["ground_damping"]: -q_damp * vn[2],
                      row["friction"]: -(Q_fric[3 * n] * vn[0] + Q_fric[3 * n + 1] * vn[1])}
            out.append(("ground", [n], [], force(V, 0, [n], extra), powers, n, model.n_nodes))

    mc = model.members
    pairs = mc.pair_end_forces if mc.pairs else []
    for r, pair in enumerate(pairs):
        nodes = [kin.joint_node_index(e[1]) if isinstance(e, tuple) else e for e, _, _ in pair]
        f = ca.vertcat(*[el + damp for _, el, damp in pair])
        P = -sum(ca.dot(damp, _node_vec(v, n)) for n, (_, _, damp) in zip(nodes, pair))
        out.append(("pair", nodes, [], f, {row["member_damping"]: P}, r, len(pairs)))
    return out


def _is_zero(x) -> bool:
    return isinstance(x, (int, float)) and x == 0


def _blocks(model) -> list[tuple]:
    """Every mass block as ``(kind, nodes, a_b expression, force symbol F, index in its family, family
    size)``: the accelerations with the non-gravity force as the symbol ``F`` (nq), gravity added from
    its potential."""
    kin = model.kinematics
    F = ca.SX.sym("F", model.nq)
    gravity = -ca.gradient(model.potentials["gravity"], kin.q)
    elim = eliminate_multipliers(kin, model.inertia.blocks, rigid_member_constraints(kin, kin.par), F + gravity,
                                 kin.par("stabilisation_rate"))
    out = []
    t = model.topology
    for b in model.inertia.blocks:
        idx = [3 * n + c for n in b.nodes for c in range(3)]
        leg = b.label.startswith("leg")
        k = int(b.label[3 if leg else 3:]) - 1
        out.append(("leg" if leg else "bar", list(b.nodes), elim.a[idx], F, k, t.n_legs if leg else t.n_bars))
    return out


# ---------------------------------------------------------------------------------------------- kinds
def _names(v: ca.SX) -> dict:
    return {v[k].name(): k for k in range(v.numel())}


def _dependencies(expr, names: dict) -> list[int]:
    """Indices (into the vector named by ``names``) of the symbols ``expr`` depends on."""
    return sorted({names[s.name()] for s in ca.symvar(expr) if s.name() in names})


def _param_roles(model, idx: list[int]) -> list[tuple[str, int, int]]:
    """(parameter name, offset in its slice, slice length) of each entry of ``p``."""
    starts, start = [], 0
    for name, n, _ in model.layout.entries:
        starts.append((name, start, n))
        start += n
    out = []
    for k in idx:
        name, s0, n = next(e for e in starts if e[1] <= k < e[1] + e[2])
        out.append((name, k - s0, n))
    return out


def _gather_params(model, rep_idx: list[int], e: int, e0: int, n_family: int) -> list[int] | None:
    """The entries of ``p`` that play, for element ``e`` of a family of ``n_family`` (the cables, the
    legs, …), the roles of the representative ``e0``'s entries ``rep_idx``: per-element parameters (a
    slice with one entry per member of the family) shift with the element, global ones (one entry) do
    not; None if a role is neither."""
    lay = model.layout
    out = []
    for name, off, length in _param_roles(model, rep_idx):
        if length == n_family and n_family > 1:
            out.append(lay.slice(name).start + off + (e - e0))
        elif length == 1:
            out.append(lay.slice(name).start)
        else:
            return None
    return out


def _kind_groups(items):
    groups: dict = {}
    for k, it in enumerate(items):
        groups.setdefault((it[0], len(it[1])), []).append(k)
    return groups


def structure(model) -> Structure | None:
    """The element and block kinds of ``model`` (module docstring), or None if it has no such structure
    (``lumped`` fidelity) or an element does not fit its kind's parameter pattern."""
    if model.fidelity != "jointed":
        return None
    kin = model.kinematics
    q, v, u, p = kin.q, kin.v, kin.u, kin.p
    pn, qn, vn = _names(p), _names(q), _names(v)
    els = _elements(model)
    kinds = []
    pairs = [k for k, e in enumerate(els) if e[0] == "pair"]
    for (name, n_sup), members in _kind_groups(els).items():
        e0 = members[0]
        _, nodes0, tq0, f0, P0, i0, _ = els[e0]
        rows0 = list(P0)  # power rows in the elements' common order (the motor's row moves with the leg)
        Pv0 = ca.vertcat(*P0.values())
        p_idx0 = _dependencies(ca.vertcat(f0, Pv0), pn)
        # every element of the kind: its own parameter entries must be the representative's, shifted
        nodes, torques, params, rows = [], [], [], []
        for e in members:
            _, nodes_e, tq_e, f_e, P_e, i_e, n_fam = els[e]
            if len(P_e) != len(rows0):
                return None
            gathered = _gather_params(model, p_idx0, i_e, i0, n_fam)
            if gathered is None or sorted(gathered) != _dependencies(ca.vertcat(f_e, *P_e.values()), pn):
                return None
            rows.append(list(P_e))
            support = {3 * n + c for n in nodes_e for c in range(3)}
            deps = set(_dependencies(f_e, qn)) | set(_dependencies(f_e, vn))
            if not deps <= support:
                return None
            nodes.append(nodes_e)
            torques.append(tq_e)
            params.append(gathered)
        xl = ca.vertcat(*[_node_vec(q, n) for n in nodes0], *[_node_vec(v, n) for n in nodes0])
        ul = ca.vertcat(*[u[k] for k in tq0]) if tq0 else ca.SX(0, 1)
        pl = ca.vertcat(*[p[k] for k in p_idx0]) if p_idx0 else ca.SX(0, 1)
        fn = ca.Function(f"el_{name}{n_sup}", [xl, ul, pl], [f0, Pv0], ["x", "u", "p"], ["f", "power"])
        contact = None
        if name == "pair":
            # the segments touch ⇔ d < 2r; apart, force, power and every derivative are exactly zero
            touch = model.members.distance[pairs.index(e0)] < 2 * model.members.radius
            if not set(_dependencies(touch, pn)) <= set(p_idx0):
                return None
            contact = ca.Function(f"touch_{name}{n_sup}", [xl, pl], [touch], ["x", "p"], ["touch"])
        kinds.append(ElementKind(f"{name}{n_sup}", fn, np.array(nodes, int),
                                 np.array(torques, int).reshape(len(members), -1),
                                 np.array(params, int).reshape(len(members), -1), np.array(rows, int), contact))
    blocks = []
    bl = _blocks(model)
    for (name, n_nodes), members in _kind_groups(bl).items():
        _, nodes0, a0, F, i0, _ = bl[members[0]]
        fb0 = ca.vertcat(*[_node_vec(F, n) for n in nodes0])
        p_idx0 = _dependencies(a0, pn)
        nodes, params = [], []
        for b in members:
            _, nodes_b, a_b, _, i_b, n_fam = bl[b]
            gathered = _gather_params(model, p_idx0, i_b, i0, n_fam)
            if gathered is None or sorted(gathered) != _dependencies(a_b, pn):
                return None
            nodes.append(nodes_b)
            params.append(gathered)
        qb = ca.vertcat(*[_node_vec(q, n) for n in nodes0])
        vb = ca.vertcat(*[_node_vec(v, n) for n in nodes0])
        pb = ca.vertcat(*[p[k] for k in p_idx0])
        fn = ca.Function(f"block_{name}{n_nodes}", [qb, vb, fb0, pb], [a0], ["q", "v", "f", "p"], ["a"])
        blocks.append(BlockKind(f"{name}{n_nodes}", fn, np.array(nodes, int), np.array(params, int)))
    return Structure(kinds, blocks, len(DISSIPATION_TERMS) + model.nu)


# ---------------------------------------------------------------------------------------------- check
def evaluate(model, st: Structure, x, u, p) -> tuple[np.ndarray, np.ndarray]:
    """``(ẋ, power)`` assembled from the structure at one point (numeric, interpreted): the sum of the
    elements' forces through the block functions.  Equals ``ode_power(x, u, p)`` to rounding."""
    x, u, p = (np.asarray(a, float).ravel() for a in (x, u, p))
    nq = model.nq
    f = np.zeros(nq)
    power = np.zeros(st.n_power)
    for K in st.elements:
        for e in range(K.n):
            nodes = K.nodes[e]
            xl = np.r_[[x[3 * n + c] for n in nodes for c in range(3)],
                       [x[nq + 3 * n + c] for n in nodes for c in range(3)]]
            fl, Pl = (o.full().ravel() for o in K.fn(xl, u[K.torques[e]], p[K.params[e]]))
            for a, n in enumerate(nodes):
                f[3 * n:3 * n + 3] += fl[3 * a:3 * a + 3]
            power[K.power_rows[e]] += Pl
    a = np.zeros(nq)
    for B in st.blocks:
        for b in range(B.n):
            idx = [3 * n + c for n in B.nodes[b] for c in range(3)]
            a[idx] = B.fn(x[idx], x[[nq + i for i in idx]], f[idx], p[B.params[b]]).full().ravel()
    return np.r_[x[nq:], a], power


def check(model, st: Structure, x, u, p, rtol: float = 1e-9) -> float:
    """Largest relative difference between ``evaluate`` and ``ode_power`` at ``(x, u, p)``."""
    xd, pw = evaluate(model, st, x, u, p)
    ref_xd, ref_pw = (o.full().ravel() for o in model.functions["ode_power"](x, u, p))
    scale = max(1.0, float(np.max(np.abs(ref_xd))), float(np.max(np.abs(ref_pw))))
    return float(max(np.max(np.abs(xd - ref_xd)), np.max(np.abs(pw - ref_pw))) / scale)
