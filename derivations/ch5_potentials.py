"""Report chapter 5 potentials and their gradients re-derived (eq 5.5–5.11), plus the damping of eq 3.1–3.2.

Every report expression is built in CasADi SX from the report's matrices of eq 5.1 (``X_k``, ``X̄_k``,
``Y_k``) and compared, at random states of the lumped icosahedron (the report's 36 coordinates), with the
model's named Functions (``energy``, ``cables``, ``joint_angles``) and their AD gradients.

* 3.1 cable damping and 3.2's joint rate agree with the model's Rayleigh dissipation and AD of its angle.
* 5.5 / 5.9 gravity and 5.6 / 5.7 / 5.10 cables agree (tension only, as the report requires).
* 5.8 writes ``cos`` where ``cos⁻¹`` is meant, and uses ``l_l`` for the half-bar in its first line and for
  the whole leg in its second; with ``cos⁻¹`` and those two readings both lines equal the model.
* 5.11 drops the ``1/l_l²`` of ``∂f/∂q``: the report's gradient is ``l_l²`` times the true one (N·m² for N).
* The ``cos⁻¹`` of 5.8 and 3.2 has an infinite derivative at ±1, a straight leg: AD gives inf / NaN there,
  and rounding past −1 gives NaN values.  The model's ``atan2`` forms stay finite (``el_tensegrity``'s
  ``interior_angle`` for jointed legs, ``angle_from_chord`` for lumped legs, regularised at the straight leg).
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from el_tensegrity.model import build_model
from el_tensegrity.topology import single_leg

from .common import Derivation, below, optimal, random_state, report_matrices, robot, sig

__all__ = ["CHECKS", "lumped_setup"]


@functools.lru_cache(maxsize=None)
def lumped_setup():
    """Table 2.2, the lumped icosahedron, its parameter vector, the eq 5.1 matrices and AD gradients of every
    potential term (gravity, cable, torsion, barrier) as one Function of q."""
    params = optimal()
    model = robot("lumped")
    pv = model.parameters(params)
    X, Xbar, Y = report_matrices(model.topology)
    qs = ca.SX.sym("q", model.nq)
    E = model["energy"](qs, ca.SX.zeros(model.nq), pv)
    grads = ca.Function("potential_gradients", [qs], [ca.gradient(E[k], qs) for k in (1, 2, 3, 4)], ["q"],
                        ["gravity", "cable", "torsion", "barrier"])
    return params, model, pv, X, Xbar, Y, grads


def _states(seed: int, n: int = 5):
    params, model, pv, *_ = lumped_setup()
    rng = np.random.default_rng(seed)
    return [random_state(model, pv, rng)[0] for _ in range(n)]


def _rel(a, b) -> float:
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def check_eq_5_5_5_9_gravity() -> Derivation:
    """Eq 5.5 V_g = −gᵀ(Σ m X̄_k) q = −Gᵀq and eq 5.9 ∂V_g/∂q = −Gᵀ (the leg's mass at its centre)."""
    params, model, pv, X, Xbar, Y, grads = lumped_setup()
    g = np.array([0.0, 0.0, -params.gravity_m_s2])
    G = sum(params.leg_mass_kg * Xb.T @ g for Xb in Xbar)
    e_v = e_g = 0.0
    for q in _states(55):
        e_v = max(e_v, _rel(-G @ q, model["energy"](q, 0 * q, pv)[1]))
        e_g = max(e_g, _rel(-G, grads(q)[0]))
    return Derivation("5.5, 5.9", "V_g = −gᵀ(Σ m X̄_k) q = −Gᵀq, ∂V_g/∂q = −Gᵀ",
                      f"energy Function and its AD gradient (lumped): rel. diff. {below(max(e_v, e_g), 1e-12)}",
                      "the same", max(e_v, e_g) < 1e-12, "identical", values={"err_value": e_v, "err_grad": e_g})


def _report_cable_terms(q, Y, k, l_s):
    """Eq 5.6 σ_k = k(1 − l_s/‖s_k‖) (0 for a slack cable, as the report requires), eq 5.7 V_s, eq 5.10 ∂V_s/∂q."""
    V, dV, ten = 0.0, np.zeros_like(q), []
    for Yk in Y:
        s = Yk @ q
        L = np.linalg.norm(s)
        sigma = k * (1 - l_s / L) if L > l_s else 0.0
        YtY = Yk.T @ Yk
        V += 0.5 * sigma ** 2 / k * q @ YtY @ q
        dV += sigma * YtY @ q
        ten.append(sigma * L)  # tension = force density × length
    return V, dV, np.array(ten)


def check_eq_5_6_5_7_5_10_cables() -> Derivation:
    """Eq 5.6 σ_k, eq 5.7 V_s = ½ qᵀY(σ²/k ⊗ I)q, eq 5.10 ∂V_s/∂q = qᵀY(σ ⊗ I)."""
    params, model, pv, X, Xbar, Y, grads = lumped_setup()
    k, l_s = params.cable_stiffness_N_per_m, params.cable_rest_length_effective_m
    errs, n_slack = [], 0
    for q in _states(56):
        V, dV, ten = _report_cable_terms(q, Y, k, l_s)
        _, ten_model, taut = model["cables"](q, 0 * q, pv)
        n_slack += int(np.sum(taut.full() < 0.5))
        errs += [_rel(V, model["energy"](q, 0 * q, pv)[2]), _rel(dV, grads(q)[1]), _rel(ten, ten_model)]
    err = max(errs)
    return Derivation("5.6, 5.7, 5.10", "σ_k = k(1 − l_s/‖s_k‖), V_s = ½qᵀY(σ²/k ⊗ I)q, ∂V_s/∂q = qᵀY(σ ⊗ I)",
                      f"cable energy, its AD gradient and the tensions: rel. diff. {below(err, 1e-12)}", "the same",
                      err < 1e-12, "identical (σ = 0 for slack cables, as the report states)",
                      values={"err": err, "n_slack_cables": n_slack})


def _leg_d2(q, X):
    return np.array([float((Xk @ q) @ (Xk @ q)) for Xk in X])


def check_eq_5_8_torsion_energy() -> Derivation:
    """Eq 5.8 V_l = ½Σκ(cos((2l_l² − d²)/(2l_l²)) − α_r)² = ½Σκ(cos((l_l² − 2qᵀX_kᵀX_kq)/l_l²) − α_r)²."""
    params, model, pv, X, *_ = lumped_setup()
    kap, ar = params.joint_stiffness_Nm_per_rad, params.rest_angle_rad
    ll, lh = params.leg_length_m, params.half_bar_length_m
    e_lit, e_line1, e_line2, first = [], [], [], None
    for q in _states(58):
        d2 = _leg_d2(q, X)
        ours = float(model["energy"](q, 0 * q, pv)[3])
        literal = 0.5 * kap * np.sum((np.cos((ll ** 2 - 2 * d2) / ll ** 2) - ar) ** 2)
        first = first or (literal, ours)
        e_lit.append(_rel(literal, ours))
        e_line1.append(_rel(0.5 * kap * np.sum((np.arccos((2 * lh ** 2 - d2) / (2 * lh ** 2)) - ar) ** 2), ours))
        e_line2.append(_rel(0.5 * kap * np.sum((np.arccos((ll ** 2 - 2 * d2) / ll ** 2) - ar) ** 2), ours))
    ok_readings = max(e_line1 + e_line2) < 1e-12
    return Derivation("5.8", "V_l = ½Σκ(cos((l_l² − 2qᵀX_kᵀX_kq)/l_l²) − α_r)²",
                      f"with cos⁻¹: line 1 (l_l = half-bar) and line 2 (l_l = leg) − model "
                      f"{below(max(e_line1 + e_line2), 1e-12)}",
                      f"cos as printed: V_l = {sig(first[0], 3)} J where the model has {sig(first[1], 3)} J",
                      False if ok_readings and min(e_lit) > 0.1 else None,
                      "cos must be cos⁻¹, and l_l means the half-bar in line 1 but the whole leg in line 2",
                      values={"err_literal": e_lit, "err_line1": max(e_line1), "err_line2": max(e_line2)})


def check_eq_5_11_torsion_gradient() -> Derivation:
    """Eq 5.11: ∂V_l/∂q = Σ 4κ(cos⁻¹f_k − α_r)/√(1 − f_k²) b_kᵀX_k with f_k = (l_l² − 2b_kᵀb_k)/l_l².

    The chain rule gives ∂f_k/∂q = −4 b_kᵀX_k / l_l² (the report writes −4 b_kᵀ ∂b_k/∂q): the report's gradient
    is l_l² times the true one, and has units N·m² instead of N.
    """
    params, model, pv, X, Xbar, Y, grads = lumped_setup()
    kap, ar, ll = params.joint_stiffness_Nm_per_rad, params.rest_angle_rad, params.leg_length_m
    ratios, e_fixed = [], []
    for q in _states(511):
        rep = np.zeros(model.nq)
        for Xk in X:
            b = Xk @ q
            f = (ll ** 2 - 2 * b @ b) / ll ** 2
            rep += 4 * kap * (np.arccos(f) - ar) / np.sqrt(1 - f ** 2) * (Xk.T @ b)
        ad = grads(q)[2].full().ravel()
        big = np.abs(ad) > 1e-6 * np.max(np.abs(ad))
        ratios += list(rep[big] / ad[big])
        e_fixed.append(_rel(rep / ll ** 2, ad))
    r = float(np.mean(ratios))
    spread = float(np.max(np.abs(np.array(ratios) / ll ** 2 - 1)))
    return Derivation("5.11", "∂V_l/∂q = Σ 4κ(cos⁻¹f_k − α_r)/√(1 − f_k²) b_kᵀX_k",
                      f"AD gradient of the torsion energy = the report's / l_l² (rel. diff. "
                      f"{below(max(e_fixed), 1e-12)})",
                      f"{sig(r, 6)} m² × the AD gradient", False if spread < 1e-10 else None,
                      f"the 1/l_l² of ∂f/∂q is lost: the report's gradient is l_l² = {ll ** 2:g} m² times the true "
                      "one (units N·m², not N)", values={"ratio": r, "ratio_spread": spread, "err_fixed": max(e_fixed)})


@functools.lru_cache(maxsize=None)
def _single_legs():
    p = optimal().replace(gravity_m_s2=0.0, joint_max_deg=179.0, joint_min_deg=1.0)
    out = {}
    for fid in ("lumped", "jointed"):
        m = build_model(single_leg(), fid)
        out[fid] = (m, m.parameters(p))
    return p, out


def _grad_norm(F: ca.Function, q) -> float:
    qs = ca.SX.sym("q", q.size)
    return float(np.linalg.norm(ca.Function("g", [qs], [ca.jacobian(F(qs), qs)])(q).full()))


def check_acos_derivative() -> Derivation:
    """Eq 5.8 / 3.2: α = cos⁻¹(f) has dα/df = −1/√(1 − f²), infinite at f = ±1 (a straight leg), and NaN for
    |f| > 1 after rounding.  The model's atan2 forms have finite derivatives there."""
    p, legs = _single_legs()
    lh, ll = p.half_bar_length_m, p.leg_length_m
    # lumped (chord) form at the straight leg and just beyond it
    m_l, pv_l = legs["lumped"]
    d = ca.SX.sym("d")
    acos_chord = ca.Function("a", [d], [ca.acos((ll ** 2 - 2 * d ** 2) / ll ** 2)])
    dacos = ca.Function("da", [d], [ca.jacobian(acos_chord(d), d)])
    d_beyond = ll * (1 + 1e-12)
    report_chord = (float(dacos(ll)), float(acos_chord(d_beyond)))
    q_str = np.array([0, 0, 0, ll, 0, 0.0])
    ours_chord = (_grad_norm(lambda qq: m_l["joint_angles"](qq, pv_l), q_str),
                  float(m_l["joint_angles"](np.array([0, 0, 0, d_beyond, 0, 0.0]), pv_l)[0]))
    # jointed form: cos⁻¹ of the normalised dot product of the half-bar vectors, at a straight leg
    m_j, pv_j = legs["jointed"]
    u, w = ca.SX.sym("u", 3), ca.SX.sym("w", 3)
    acos_dot = ca.acos(ca.dot(u, w) / (ca.norm_2(u) * ca.norm_2(w)))
    g_acos = ca.Function("g", [u, w], [ca.jacobian(acos_dot, ca.vertcat(u, w))])(
        np.array([-lh, 0, 0]), np.array([lh, 0, 0])).full()
    q_j = np.array([0, 0, 0, 2 * lh, 0, 0, lh, 0, 0.0])  # end nodes, then the joint
    g_ours = _grad_norm(lambda qq: m_j["joint_angles"](qq, pv_j), q_j)
    # precision just short of straight: π − 1e-8
    eps = 1e-8
    uu, ww = np.array([-lh, 0, 0]), lh * np.array([np.cos(eps), np.sin(eps), 0])
    err_acos = abs(float(ca.Function("a", [u, w], [acos_dot])(uu, ww)) - (np.pi - eps))
    q_near = np.r_[0, 0, 0, np.array([lh, 0, 0]) + ww, lh, 0, 0]
    err_atan2 = abs(float(m_j["joint_angles"](q_near, pv_j)[0]) - (np.pi - eps))
    report_bad = (not np.isfinite(report_chord[0]) and np.isnan(report_chord[1]) and not np.all(np.isfinite(g_acos)))
    ours_ok = (np.isfinite(ours_chord[0]) and abs(ours_chord[1] - np.pi) < 1e-8 and g_ours < 1e-6
               and err_atan2 < 1e-12)
    return Derivation(
        "5.8, 3.2 (cos⁻¹)", "α = cos⁻¹(f), dα/dt = −ḟ/√(1 − f²)",
        f"atan2 forms at a straight leg: finite gradients (|∇α| = {sig(ours_chord[0], 2)} m⁻¹ lumped, "
        f"{below(g_ours, 1e-6)} m⁻¹ jointed: the regularised |u × w| is flat there); α = π − "
        f"{sig(np.pi - ours_chord[1], 1)} beyond it; error at π − 1e-8: {below(err_atan2, 1e-12)} rad",
        f"dα/dd = {report_chord[0]} at the straight leg, α = {report_chord[1]} just beyond it, ∇α = NaN (dot-product "
        f"form); error at π − 1e-8: {sig(err_acos, 2)} rad",
        False if report_bad and ours_ok else None,
        "cos⁻¹ has an infinite derivative at ±1 (inf/NaN in AD, NaN past −1 after rounding); "
        "the model uses atan2(|u × w|, u·w) (regularised) and 2 atan2(d/2l_h, √(1 − d²/4l_h²))",
        values={"report_dalpha_dd": report_chord[0], "report_alpha_beyond": report_chord[1],
                "ours_grad_lumped": ours_chord[0], "ours_alpha_beyond": ours_chord[1], "ours_grad_jointed": g_ours,
                "err_acos_near_straight": err_acos, "err_atan2_near_straight": err_atan2})


def check_eq_3_1_cable_damping() -> Derivation:
    """Eq 3.1: f_s,k = −c_s (ṡ_kᵀs_k) s_k/‖s_k‖² on a taut cable.  Its magnitude is the damping part of the model's
    cable tension (``cables``), and −Σ f·ṡ the model's cable-damping power (``dissipation``)."""
    params, model, pv, X, Xbar, Y, grads = lumped_setup()
    c, l_s = params.cable_damping_Ns_per_m, params.cable_rest_length_effective_m
    rng = np.random.default_rng(31)
    e_force = e_power = 0.0
    for q in _states(310):
        v = rng.normal(scale=0.5, size=model.nq)
        forces, power = [], 0.0
        for Yk in Y:
            s, sd = Yk @ q, Yk @ v
            taut = np.linalg.norm(s) > l_s
            f = -c * (sd @ s) * s / (s @ s) if taut else np.zeros(3)  # on the cable's second node
            forces.append(-(f @ s) / np.linalg.norm(s))  # as a tension (> 0 pulls the ends together)
            power -= f @ sd
        ten_v, ten_0 = (model["cables"](q, vv, pv)[1].full().ravel() for vv in (v, 0 * v))
        e_force = max(e_force, _rel(np.array(forces), ten_v - ten_0))
        e_power = max(e_power, _rel(power, model["dissipation"](q, v, pv)[0]))
    err = max(e_force, e_power)
    return Derivation("3.1", "f_s,k = −c_s (ṡ_kᵀs_k) s_k/‖s_k‖²",
                      f"damping part of the model's tension and its dissipated power: rel. diff. {below(err, 1e-12)}",
                      "the same", err < 1e-12, "the Rayleigh function ½ c_s ḋ² (taut cables) gives exactly this force",
                      values={"err_force": e_force, "err_power": e_power})


def check_eq_3_2_joint_rate() -> Derivation:
    """Eq 3.2: α̇ = 2 x·v / √(|x|²(l_i² − |x|²)) with l_i the whole leg length — equals AD of the model's angle."""
    p, legs = _single_legs()
    model, pv = legs["lumped"]
    qs, vs = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
    rate = ca.Function("alpha_dot", [qs, vs], [ca.jtimes(model["joint_angles"](qs, pv), qs, vs)])
    rng = np.random.default_rng(32)
    errs = []
    for alpha in np.deg2rad([80.0, 120.0, 150.0]):
        x = np.array([2 * p.half_bar_length_m * np.sin(alpha / 2), 0, 0])
        vrel = rng.normal(size=3)
        ours = float(rate(np.r_[0, 0, 0, x], np.r_[0, 0, 0, vrel]))
        rep = 2 * x @ vrel / np.sqrt((x @ x) * (p.leg_length_m ** 2 - x @ x))
        errs.append(abs(ours - rep) / abs(rep))
    err = max(errs)
    return Derivation("3.2", "α̇ = 2x·v/√(|x|²(l_i² − |x|²))", f"AD of the model's α: rel. diff. {below(err, 1e-10)}",
                      "the same", err < 1e-10,
                      "the rate agrees; the damping force c_t α̇ then lacks the lever arm dα/dd",
                      values={"err": err})


CHECKS = [check_eq_3_1_cable_damping, check_eq_3_2_joint_rate, check_eq_5_5_5_9_gravity, check_eq_5_6_5_7_5_10_cables,
          check_eq_5_8_torsion_energy, check_eq_5_11_torsion_gradient, check_acos_derivative]
