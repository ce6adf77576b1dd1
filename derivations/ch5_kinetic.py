"""Report chapter 5 kinetic energy, mass matrix, equations of motion and constraints (eq 5.2–5.4, 5.12–5.18).

The report (after Hsu et al.'s deformable-bar example) writes the kinetic energy of leg k as

    T_k = ½ m |X̄_k q̇|² + ½ (I_k/d_k²) |X_k q̇|² − T_f,k,     T_f,k = ½ (I_k/d_k²) ḋ_k²,     I_k = m(3r² + d_k²)/12

(eq 5.12; d_k = |b_k| the end-node distance), i.e. ``T = ½ m|ċ|² + ½ (I/d²)|ḃ_⊥|²``: the centre's translation
and the rotation of the chord, but **no kinetic energy for the folding motion ḋ** — T_f removes exactly the
axial part.  Hence its ``M_q̈ = ∂²T/∂q̇²`` is singular (rank 30 of 36), with null vectors ``X_kᵀ b̂_k``: the
directions in which the torsion spring (eq 5.11), the joint barrier (eq 6.1) and the motor act.  And eq 5.4,
``d/dt(∂T/∂q̇) + ∂V/∂q = f``, drops the ``−∂T/∂q`` of the Euler–Lagrange equation, which is zero only for a
constant mass matrix: with ``M(q)`` it does the power ``−q̇ᵀ∂T/∂q = −½ q̇ᵀṀq̇``.

Ours: in node coordinates every material point of a rigid rod is linear in its end nodes, so the mass
matrix is constant (``mass_matrix`` depends on ``p`` only), ``∂T/∂q ≡ 0`` and ``M q̈ = −∇V + Q + Jᵀλ`` is the
complete Euler–Lagrange equation.  Both claims are checked against the model's ``energy``, ``mass_matrix``,
``dynamics`` and ``constraints`` Functions at random states.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from el_tensegrity.model import build_model
from el_tensegrity.topology import single_leg

from .common import Derivation, below, optimal, random_state, report_matrices, robot, sig

__all__ = ["CHECKS", "ReportKinetics", "report_kinetics"]


class ReportKinetics:
    """The report's chapter-5 kinetic energy (eq 5.12) on a topology's legs, as CasADi SX in ``q`` and ``v``.

    ``folding=True`` is eq 5.12 as written (with T_f); ``folding=False`` keeps only its summed mass matrix
    ``M(q) = Σ m X̄_kᵀX̄_k + (I_k/d_k²) X_kᵀX_k`` (nonsingular, still configuration-dependent).
    """

    def __init__(self, topology, m: float, r: float, folding: bool = True):
        self.X, self.Xbar, _ = report_matrices(topology)
        self.m, self.r, self.folding = m, r, folding
        n = 3 * topology.n_nodes
        self.q, self.v = ca.SX.sym("q", n), ca.SX.sym("v", n)
        T = 0
        for X, Xb in zip(self.X, self.Xbar):
            b, bd, cd = ca.mtimes(X, self.q), ca.mtimes(X, self.v), ca.mtimes(Xb, self.v)
            d2 = ca.dot(b, b)
            I_over_d2 = m * (3 * r ** 2 + d2) / (12 * d2)
            T += 0.5 * m * ca.dot(cd, cd) + 0.5 * I_over_d2 * ca.dot(bd, bd)
            if folding:
                T -= 0.5 * I_over_d2 * ca.dot(b, bd) ** 2 / d2  # T_f = ½ (I/d²) ḋ², ḋ = b·ḃ/d
        self.T = T
        self.M = ca.hessian(T, self.v)[0]  # M_q̈ of eq 5.13
        self.dT_dv = ca.gradient(T, self.v)
        self.dT_dq = ca.gradient(T, self.q)
        self.Mdot_v = ca.mtimes(ca.jacobian(self.dT_dv, self.q), self.v)  # d/dt(∂T/∂q̇) − M q̈ = Ṁ q̇

    def function(self, name: str, expr) -> ca.Function:
        return ca.Function(name, [self.q, self.v], [expr], ["q", "v"], [name])

    def pseudo_inverse(self):
        """Closed-form Moore–Penrose inverse of ``M`` (eq 5.12 with T_f): per leg, in node coordinates,
        ``M⁺ = (4/m) X̄ᵀX̄ + (d²/(4I)) Xᵀ(I₃ − b̂b̂ᵀ)X`` (X̄X̄ᵀ = ½I, XXᵀ = 2I, X̄Xᵀ = 0); for ``folding=False``
        the true inverse ``(4/m) X̄ᵀX̄ + (d²/(4I)) XᵀX``."""
        Mp = 0
        for X, Xb in zip(self.X, self.Xbar):
            b = ca.mtimes(X, self.q)
            d2 = ca.dot(b, b)
            inertia = self.m * (3 * self.r ** 2 + d2) / 12
            P = ca.SX.eye(3) - (ca.mtimes(b, b.T) / d2 if self.folding else 0)
            Mp += 4 / self.m * ca.mtimes(Xb.T, Xb) + d2 / (4 * inertia) * ca.mtimes([X.T, P, X])
        return Mp


@functools.lru_cache(maxsize=None)
def report_kinetics(folding: bool = True) -> ReportKinetics:
    """Eq 5.12 on the table 2.2 icosahedron (m = leg mass, r = bar radius)."""
    p = optimal()
    return ReportKinetics(robot("lumped").topology, p.leg_mass_kg, p.bar_radius_m, folding)


def _states(seed, n=5):
    model = robot("lumped")
    pv = model.parameters(optimal())
    rng = np.random.default_rng(seed)
    return [random_state(model, pv, rng) for _ in range(n)]


def _rel(a, b) -> float:
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def check_eq_5_12_rigid_rod() -> Derivation:
    """Eq 5.3/5.12 build T of a bar from its centre velocity and ω.  In node coordinates a rigid thin rod has the
    constant T = (m/6)(|v_a|² + v_a·v_b + |v_b|²), equal to ½ m|v_c|² + ½ (m L²/12)|ω|² exactly."""
    m, L = 0.3, 0.25
    rng = np.random.default_rng(512)
    errs = []
    for _ in range(5):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        omega = rng.normal(size=3)
        omega -= (omega @ e) * e  # a thin rod has no spin about its axis
        vc = rng.normal(size=3)
        va, vb = vc + np.cross(omega, -0.5 * L * e), vc + np.cross(omega, 0.5 * L * e)
        T_nodes = m / 6 * (va @ va + va @ vb + vb @ vb)
        T_rigid = 0.5 * m * vc @ vc + 0.5 * (m * L ** 2 / 12) * omega @ omega
        errs.append(abs(T_nodes - T_rigid) / T_rigid)
    err = max(errs)
    return Derivation("5.3, 5.12 (rigid bar)", "T_b = ½ m|v_c|² + ½ I|ω|², I = mL²/12",
                      f"node form (m/6)(|v_a|² + v_a·v_b + |v_b|²): rel. diff. {below(err, 1e-14)}", "the same",
                      err < 1e-14, "a rigid rod has a constant mass matrix in node coordinates", values={"err": err})


def check_eq_5_2_5_3_angular_velocity() -> Derivation:
    """Eq 5.2 ω_k = b_k × ḃ_k / d_k and eq 5.3 h_k = m(3r² + d²)/(12 d²) b_k × ḃ_k, for a bar with ḃ = ω × b, ω ⊥ b.

    b × (ω × b) = ω d², so ω = b × ḃ / d²: eq 5.2 is d times too large (units m/s, not 1/s), while eq 5.3
    (which divides by d²) is I_⊥ ω with I_⊥ = m(3r² + d²)/12.
    """
    b_, w_ = ca.SX.sym("b", 3), ca.SX.sym("omega", 3)
    bdot = ca.cross(w_, b_)
    d2 = ca.dot(b_, b_)
    m, r = 0.66, 0.005
    inertia = m * (3 * r ** 2 + d2) / 12
    F = ca.Function("w", [b_, w_], [ca.cross(b_, bdot) / ca.sqrt(d2), inertia / d2 * ca.cross(b_, bdot), inertia * w_])
    rng = np.random.default_rng(52)
    ratio_err, e_h = 0.0, 0.0
    for _ in range(5):
        b = rng.normal(size=3) * 0.3
        w = rng.normal(size=3)
        w -= (w @ b) / (b @ b) * b  # no spin about the bar axis
        w52, h53, h_true = (x.full().ravel() for x in F(b, w))
        ratio_err = max(ratio_err, abs(np.linalg.norm(w52) / np.linalg.norm(w) / np.linalg.norm(b) - 1))
        e_h = max(e_h, _rel(h53, h_true))
    return Derivation("5.2–5.3", "ω_k = b_k × ḃ_k/d_k;  h_k = m(3r² + d²)/(12d²) b_k × ḃ_k",
                      f"ω = b × ḃ/d²; eq 5.3's h = I_⊥ω ({below(e_h, 1e-14)})",
                      f"eq 5.2's ω = d × the true ω ({below(ratio_err, 1e-14)})",
                      False if max(ratio_err, e_h) < 1e-14 else None,
                      "eq 5.2 divides by d instead of d² (eq 5.3, which divides by d², is right)",
                      values={"ratio_err": ratio_err, "err_h": e_h})


def check_eq_5_12_report_kinetic_energy() -> Derivation:
    """Eq 5.12 against our lumped legs (uniform rods, T = ½m|ċ|² + (m/24)|ḃ|²) and the jointed leg (exact).

    Rigid leg motion (ḋ = 0): T_report − T_ours = (m r²/(8d²))|ḃ|² exactly (the report's bar radius term,
    at most 3r²/d² relative).  Folding (ḃ ∥ b, ċ = 0): T_report = 0.
    """
    p = optimal()
    rk = report_kinetics(True)
    model = robot("lumped")
    pv = model.parameters(p)
    T_rep = rk.function("T", rk.T)
    m, r = p.leg_mass_kg, p.bar_radius_m
    rng = np.random.default_rng(5121)
    e_rigid, share = 0.0, 0.0
    folding_rep, folding_ours = [], []
    for q, _ in _states(5120):
        v_rigid, v_fold, extra = np.zeros(model.nq), np.zeros(model.nq), 0.0
        for k, (i, j) in enumerate(model.topology.legs):
            a, b = q[3 * i:3 * i + 3], q[3 * j:3 * j + 3]
            c, bvec = 0.5 * (a + b), b - a
            omega, vc = rng.normal(size=3), rng.normal(size=3)
            va, vb = vc + np.cross(omega, a - c), vc + np.cross(omega, b - c)
            v_rigid[3 * i:3 * i + 3], v_rigid[3 * j:3 * j + 3] = va, vb
            extra += m * r ** 2 / (8 * bvec @ bvec) * np.sum((vb - va) ** 2)
            ddot = rng.normal()  # folding: the two ends move apart along the chord, the centre at rest
            e = bvec / np.linalg.norm(bvec)
            v_fold[3 * i:3 * i + 3], v_fold[3 * j:3 * j + 3] = -0.5 * ddot * e, 0.5 * ddot * e
        T_o = float(model["energy"](q, v_rigid, pv)[0])
        e_rigid = max(e_rigid, abs(float(T_rep(q, v_rigid)) - T_o - extra) / T_o)
        share = max(share, extra / T_o)
        folding_rep.append(abs(float(T_rep(q, v_fold))))
        folding_ours.append(float(model["energy"](q, v_fold, pv)[0]))
    T_joint, T_lumped = (_folding_energy(p, fid, 1.0) for fid in ("jointed", "lumped"))
    bound = 3 * r ** 2 / (0.99 * p.rest_end_distance_m) ** 2  # 3r²/d² at (nearly) the rest shape
    ok = e_rigid < 1e-12 and max(folding_rep) < 1e-14 * min(folding_ours) and share <= bound
    return Derivation(
        "5.12 (folding leg)", "T_b = ½ q̇ᵀM_b q̇ − T_f, T_f = ½(I/d²)ḋ²",
        f"folding at ḋ = 1 m/s: T = {T_joint:.3f} J (jointed leg, exact), {T_lumped:.4f} J (lumped rod)",
        f"T = 0 for every folding motion ({below(max(folding_rep), 1e-14)} J)", False if ok else None,
        "T_f removes all kinetic energy of the folding ḋ; rigid leg motions agree with ours up to the bar-radius "
        f"term (m r²/8d²)|ḃ|² ({below(e_rigid, 1e-12)}; ≤ 3r²/d² = {sig(bound, 2)})",
        values={"err_rigid": e_rigid, "radius_share": share, "T_folding_report": max(folding_rep),
                "T_folding_lumped_random": min(folding_ours), "T_folding_jointed": T_joint,
                "T_folding_lumped": T_lumped})


def _folding_energy(params, fidelity: str, ddot: float) -> float:
    """Kinetic energy of one leg folding symmetrically at its rest shape: the ends move apart at ±ḋ/2 along the
    chord; in the jointed leg (exact half-bars and attached masses) the joint moves perpendicular to keep the
    half-bars rigid (ḣ from h² + d²/4 = l_h²)."""
    model = build_model(single_leg(), fidelity)
    pv = model.parameters(params)
    lh, alpha = params.half_bar_length_m, params.rest_angle_rad
    d, h = 2 * lh * np.sin(alpha / 2), lh * np.cos(alpha / 2)
    q = np.array([-d / 2, 0, 0, d / 2, 0, 0])
    v = np.array([-ddot / 2, 0, 0, ddot / 2, 0, 0])
    if fidelity == "jointed":  # then the joint node
        q, v = np.r_[q, 0, h, 0], np.r_[v, 0, -d * ddot / (4 * h), 0]
        g_dot = model["constraints"](q, v, pv)[1].full()
        if np.max(np.abs(g_dot)) > 1e-12:
            raise AssertionError(f"folding velocity violates the half-bar constraints: ġ = {g_dot.ravel()}")
    return float(model["energy"](q, v, pv)[0])


def check_eq_5_13_momentum_and_mass_matrix() -> Derivation:
    """Eq 5.12–5.13: ∂T/∂q̇ = q̇ᵀM − qᵀM_f with M_f = Σ (I/d²)(X_kᵀX_k/d) ḋ, and M_q̈ = M − Σ (I/d⁴) X_kᵀX_k q qᵀX_kᵀX_k
    (the report prints the second factor as the matrix I X_kᵀX_k/d³; read as the row qᵀX_kᵀX_k I/d³)."""
    rk = report_kinetics(True)
    p_ = rk.function("dT_dv", rk.dT_dv)
    M_ad = rk.function("M", rk.M)
    e_p = e_m = 0.0
    for q, v in _states(513):
        M = sum(rk.m * Xb.T @ Xb for Xb in rk.Xbar)
        Mf = np.zeros_like(M)
        Mqq = np.zeros_like(M)
        for X in rk.X:
            b, bd = X @ q, X @ v
            d = np.linalg.norm(b)
            inertia = rk.m * (3 * rk.r ** 2 + d ** 2) / 12
            XtX = X.T @ X
            M += inertia / d ** 2 * XtX
            Mf += inertia / d ** 3 * (b @ bd / d) * XtX
            Mqq -= inertia / d ** 4 * np.outer(XtX @ q, XtX @ q)
        e_p = max(e_p, _rel(M @ v - Mf @ q, p_(q, v)))
        e_m = max(e_m, _rel(M + Mqq, M_ad(q, v)))
    return Derivation("5.12–5.13 (∂T/∂q̇, M_q̈)", "∂T/∂q̇ = q̇ᵀM − qᵀM_f;  M_q̈ = M − Σ (X_kᵀX_kq/d)(I X_kᵀX_k/d³)",
                      f"AD of eq 5.12's T: rel. diff. {below(max(e_p, e_m), 1e-12)}",
                      "the same (M_q̈ read as an outer product)", max(e_p, e_m) < 1e-12,
                      "consistent with the report's own T (which is the problem: see the folding rows)",
                      values={"err_momentum": e_p, "err_mass": e_m})


def _velocity_terms(rk, q, v, third: str, sign: float):
    """d/dt(∂T/∂q̇) − M_q̈ q̈ as eq 5.13/5.14 assemble it: (Ṁ − M_f) q̇ + sign · M_q q, with M_q's third term as
    printed (``third="report"``: (q̇ᵀXᵀXq̇/d)(qᵀXᵀXq̇/d²)ḋ · I XᵀX/d³) or derived (``"derived"``:
    (I/d⁴)(|ḃ|² − ḋ²) XᵀX)."""
    out = np.zeros_like(q)
    for X in rk.X:
        b, bd = X @ q, X @ v
        d = np.linalg.norm(b)
        dd = b @ bd / d
        inertia = rk.m * (3 * rk.r ** 2 + d ** 2) / 12
        idot = rk.m * d * dd / 6  # dI/dt
        XtX = X.T @ X
        Mdot = (idot / d ** 2 - 2 * inertia * dd / d ** 3) * XtX
        Mf = inertia / d ** 3 * dd * XtX
        t3 = (bd @ bd / d) * (b @ bd / d ** 2) * dd * inertia / d ** 3 if third == "report" \
            else inertia / d ** 4 * (bd @ bd - dd ** 2)
        Mq = (-idot * dd / d ** 3 + 3 * inertia * dd ** 2 / d ** 4 - t3) * XtX  # l̇_b read as ḋ
        out += (Mdot - Mf) @ v + sign * Mq @ q
    return out


def check_eq_5_13_velocity_terms() -> Derivation:
    """Eq 5.13–5.14: the velocity terms M_q̇ = Ṁ − M_f and M_q of d/dt(∂T/∂q̇).

    M_q's third term is of degree 4 in q̇ (it must be 2, like every term of d/dt(∂T/∂q̇) − M_q̈q̈); and the M_q
    term enters with the opposite sign in both 5.13 and 5.14.  With the derived third term (I/d⁴)(|ḃ|² − ḋ²)XᵀX
    and the M_q term added, the expression equals AD.
    """
    rk = report_kinetics(True)
    ad = rk.function("Mdot_v", rk.Mdot_v)
    e_printed, e_derived = 0.0, 0.0
    for q, v in _states(5131):
        ref = ad(q, v)
        e_printed = max(e_printed, min(_rel(_velocity_terms(rk, q, v, "report", s), ref) for s in (-1.0, 1.0)))
        e_derived = max(e_derived, _rel(_velocity_terms(rk, q, v, "derived", 1.0), ref))
    q, v = _states(5132, 1)[0]
    t = [np.linalg.norm(_velocity_terms(rk, q, s * v, "report", 1.0) - _velocity_terms(rk, q, s * v, "derived", 1.0))
         for s in (1.0, 2.0)]
    degree = float(np.log2(t[1] / t[0]))  # the difference is the printed third term (degree 4) minus the derived (2)
    return Derivation("5.13–5.14 (M_q̇, M_q)", "d/dt(∂T/∂q̇) = q̈ᵀM_q̈ + q̇ᵀM_q̇ − q̇ᵀM_q, M_q as printed",
                      f"derived: + M_q with third term (I/d⁴)(|ḃ|² − ḋ²)XᵀX = AD {below(e_derived, 1e-12)}",
                      f"as printed: rel. error up to {sig(e_printed, 2)} (the better of the two signs)",
                      False if e_derived < 1e-12 and e_printed > 1e-3 else None,
                      "M_q's third term is not quadratic in q̇ (dimensionally wrong) and the M_q term has the "
                      "wrong sign",
                      values={"err_printed": e_printed, "err_derived": e_derived, "degree_difference": degree})


def check_mass_matrix_rank() -> Derivation:
    """Eq 5.12–5.15: M_q̈ of the report's T is singular in the folding direction X_kᵀb̂_k of every leg, exactly where
    the torsion spring and the barrier push; ours is positive definite."""
    rk = report_kinetics(True)
    M_rep = rk.function("M", rk.M)
    model = robot("lumped")
    params = optimal()
    pv = model.parameters(params)
    qs = ca.SX.sym("q", model.nq)
    E = model["energy"](qs, ca.SX.zeros(model.nq), pv)
    forces = ca.Function("f", [qs], [ca.gradient(E[3], qs), ca.gradient(E[4], qs)])
    ranks, in_range, null_err = [], 0.0, 0.0
    for q, v in _states(515):
        M = M_rep(q, v).full()
        w, U = np.linalg.eigh(M)
        null = U[:, w < 1e-10 * w.max()]
        ranks.append(M.shape[0] - null.shape[1])
        fold = np.column_stack([X.T @ (X @ q) / np.linalg.norm(X @ q) for X in rk.X])
        null_err = max(null_err, float(np.linalg.norm(fold - null @ (null.T @ fold))))  # folding ⊂ null space
        for f in (x.full().ravel() for x in forces(q)):  # torsion, barrier
            if np.linalg.norm(f) > 0:
                in_range = max(in_range, float(np.linalg.norm(f - null @ (null.T @ f)) / np.linalg.norm(f)))
    ours = np.linalg.eigvalsh(model["mass_matrix"](pv).full())
    ok = set(ranks) == {30} and null_err < 1e-12 and in_range < 1e-10 and ours.min() > 0
    return Derivation("5.12–5.15 (M_q̈ singular)", "M_q̈ [δq̈; δλ] = ξ solvable (eq 5.15)",
                      f"constant M, eigenvalues {ours.min():.4f}–{ours.max():.4f} kg",
                      f"rank {ranks[0]} of {model.nq}; null space = the 6 folding directions "
                      f"({below(null_err, 1e-12)})",
                      False if ok else None,
                      "the torsion-spring and barrier forces lie in the null space of M_q̈ (share outside "
                      f"{below(in_range, 1e-10)}): they cannot accelerate anything",
                      values={"ranks": ranks, "null_err": null_err, "force_outside_null": in_range,
                              "ours_min_eig": float(ours.min())})


def check_eq_5_4_missing_term() -> Derivation:
    """Eq 5.4: d/dt(∂T/∂q̇) + ∂V/∂q − λᵀ∂R/∂q = fᵀ drops −∂T/∂q; exact only for a constant mass matrix.

    Report's T: ∂T/∂q ≠ 0 and the lost power q̇ᵀ∂T/∂q = ½q̇ᵀṀq̇ ≠ 0.  Ours: ``mass_matrix`` (a function of p
    only) equals ∂²T/∂q̇² of the ``energy`` Function at every q, so ∂T/∂q ≡ 0, and ``dynamics`` solves
    M q̈ = −∇V + Jᵀλ (λ from ``dynamics``, J from ``constraints``) for both fidelities.
    """
    rk = report_kinetics(True)
    dTdq = rk.function("dT_dq", rk.dT_dq)
    power = ca.Function("p", [rk.q, rk.v], [ca.dot(rk.v, rk.dT_dq), 0.5 * ca.dot(rk.v, rk.Mdot_v)])
    Mdot_v = rk.function("Mdot_v", rk.Mdot_v)
    rel_dTdq, e_power = 0.0, 0.0
    for q, v in _states(54):
        g = dTdq(q, v).full().ravel()
        rel_dTdq = max(rel_dTdq, np.linalg.norm(g) / np.linalg.norm(Mdot_v(q, v).full()))
        pw, half = (float(x) for x in power(q, v))
        e_power = max(e_power, abs(pw - half) / abs(half))
    e_mass = e_dyn = 0.0
    params = optimal().replace(cable_damping_Ns_per_m=0.0, joint_damping_Nms_per_rad=0.0, roll_damping_Nms_per_rad=0.0)
    for fid in ("lumped", "jointed"):
        model = robot(fid)
        pv = model.parameters(params)
        M = model["mass_matrix"](pv).full()
        vs = ca.SX.sym("v", model.nq)
        rng = np.random.default_rng(540)
        for _ in range(3):
            q = model.reference_configuration(pv) + rng.normal(scale=1e-3, size=model.nq)
            hess = ca.Function("h", [vs], [ca.hessian(model["energy"](q, vs, pv)[0], vs)[0]])(0 * q).full()
            e_mass = max(e_mass, _rel(hess, M))
            v = rng.normal(size=model.nq)
            a, lam = (x.full().ravel() for x in model["dynamics"](q, v, np.zeros(model.nu), pv))
            J = model["constraints"](q, v, pv)[2].full()
            rhs = -model["potential"](q, pv)[1].full().ravel() + J.T @ lam
            e_dyn = max(e_dyn, _rel(M @ a, rhs))
    ok = e_mass < 1e-14 and e_dyn < 1e-10 and e_power < 1e-10 and rel_dTdq > 1e-3
    return Derivation("5.4", "d/dt(∂T/∂q̇) + ∂V/∂q − λᵀ∂R/∂q = fᵀ",
                      f"M constant (= ∂²T/∂q̇² at every q, {below(e_mass, 1e-14)}); dynamics solves M q̈ = −∇V + Jᵀλ "
                      f"({below(e_dyn, 1e-10)})",
                      f"with eq 5.12's M(q): |∂T/∂q| up to {sig(rel_dTdq, 2)} × |Ṁq̇|, power q̇ᵀ∂T/∂q = ½q̇ᵀṀq̇ ≠ 0",
                      False if ok else None, "−∂T/∂q is dropped: exact only for a constant mass matrix",
                      values={"rel_dTdq": rel_dTdq, "err_power_identity": e_power, "err_mass": e_mass,
                              "err_dynamics": e_dyn})


def check_eq_5_16_5_18_leg_constraints() -> Derivation:
    """Eq 5.16–5.18: R_k = qᵀX_kᵀX_kq − l_k sin(α_k/2) = 0, R_q = qᵀX_kᵀX_k, q̇ᵀ(∂²R_k/∂q²)q̇ = 2q̇ᵀX_kᵀX_kq̇.

    With α_k the constant limit angle, AD gives ∂R_k/∂q = 2qᵀX_kᵀX_k (5.17 drops the 2; 5.18 is right), and
    R_k = 0 needs d = √(l sin(α/2)) — 5.16 compares m² with m.  Ours (jointed): each rigid half-bar is
    g = (|n_j − n_i|² − l_h²)/(2 l_h) (m), whose AD Jacobian (``constraints``) is (n_j − n_i)ᵀ/l_h.
    """
    p = optimal()
    X, _, _ = report_matrices(robot("lumped").topology)
    ll, a_max = p.leg_length_m, p.joint_max_rad
    qs, vs = ca.SX.sym("q", 36), ca.SX.sym("v", 36)
    R = ca.vertcat(*[ca.dot(ca.mtimes(Xk, qs), ca.mtimes(Xk, qs)) - ll * np.sin(a_max / 2) for Xk in X])
    F = ca.Function("R", [qs, vs], [ca.jacobian(R, qs), ca.jtimes(ca.jtimes(R, qs, vs), qs, vs)])
    ratios, e_518 = [], 0.0
    for q, v in _states(516):
        J, second = (x.full() for x in F(q, v))
        rep_J = np.vstack([Xk.T @ Xk @ q for Xk in X])  # 5.17 as printed
        rep_2 = np.array([2 * (Xk @ v) @ (Xk @ v) for Xk in X])
        mask = np.abs(rep_J) > 1e-12
        ratios += list(J[mask] / rep_J[mask])
        e_518 = max(e_518, _rel(rep_2, second.ravel()))
    d_zero = float(np.sqrt(ll * np.sin(a_max / 2)))
    # ours: the jointed model's half-bar constraints and their Jacobian
    model = robot("jointed")
    pv = model.parameters(p)
    rng = np.random.default_rng(5161)
    e_ours, lh = 0.0, p.half_bar_length_m
    for _ in range(3):
        q = model.reference_configuration(pv) + rng.normal(scale=1e-3, size=model.nq)
        g, _, J = (x.full() for x in model["constraints"](q, 0 * q, pv))
        Jref = np.zeros_like(J)
        row = 0
        for k, (i, j) in enumerate(model.topology.legs):
            jn = model.joint_node_index(k)
            for end in (i, j):  # half-bar from the joint to the end node
                dvec = q[3 * end:3 * end + 3] - q[3 * jn:3 * jn + 3]
                Jref[row, 3 * end:3 * end + 3], Jref[row, 3 * jn:3 * jn + 3] = dvec / lh, -dvec / lh
                e_ours = max(e_ours, abs(g[row, 0] - (dvec @ dvec - lh ** 2) / (2 * lh)))
                row += 1
        e_ours = max(e_ours, _rel(J, Jref))
    ok = (max(abs(r - 2) for r in ratios) < 1e-12 and e_518 < 1e-12 and d_zero > ll and e_ours < 1e-12)
    return Derivation("5.16–5.18", "R_k = qᵀX_kᵀX_kq − l_k sin(α_k/2), R_q = qᵀX_kᵀX_k, q̇ᵀR_qq q̇ = 2q̇ᵀX_kᵀX_kq̇",
                      f"AD: ∂R_k/∂q = 2qᵀX_kᵀX_k, 5.18 {below(e_518, 1e-12)}; ours: half-bars "
                      f"g = (|Δ|² − l_h²)/(2l_h), J = Δᵀ/l_h ({below(e_ours, 1e-12)})",
                      f"R_q = ½ × AD; R_k = 0 at d = {d_zero:.3f} m > l_l = {ll:g} m", False if ok else None,
                      "5.17 drops the factor 2 (5.18 has it); 5.16 compares m² with m, so no leg can satisfy it",
                      values={"ratio_range": (float(min(ratios)), float(max(ratios))), "err_518": e_518,
                              "d_zero_m": d_zero, "err_ours": e_ours})


CHECKS = [check_eq_5_2_5_3_angular_velocity, check_eq_5_12_rigid_rod, check_eq_5_12_report_kinetic_energy,
          check_eq_5_13_momentum_and_mass_matrix, check_eq_5_13_velocity_terms, check_mass_matrix_rank,
          check_eq_5_4_missing_term, check_eq_5_16_5_18_leg_constraints]
