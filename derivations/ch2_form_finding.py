"""Report chapter 2 (form finding) re-derived: eq 2.3, 2.4, 2.6, 2.8, 2.10, 2.13–2.19.

* 2.3–2.6: icosahedron geometry, the cable rest length, the joint angle by the law of cosines.
* 2.8, 2.10: the lever-arm forces of the torsion spring and the motor on the end nodes.  Virtual work on
  ``V = ½ κ (α_r − α)²`` and ``Q = −τ ∇α`` gives twice the report's values (it halves the spring torque
  "distributed among two end nodes", but each half-bar carries the whole torque).
* 2.13–2.14: the jumping angle θ — the dihedral angle between the plane of the jumping legs and the
  ground, on the side of the support node — against :func:`el_tensegrity.topology.jumping_angle` and the
  statics results of both fidelities.
* 2.15–2.19: the stored energy ``U = E_comp − E_relax`` and ``h = U sin θ/(m g)`` on the table 2.2 robot.
  Eq 2.17 writes the cable term as ``E_relax − E_comp``; the quasi-static motor work ``W = −∫ τ dα``
  (Gauss–Legendre over the torque ramp, independent of the energy Function) shows which sign is right:
  ``ΔV = W`` to 1e-9, and the report's U exceeds W — more energy than the motor ever put in.
  Eq 2.18's ``U sin θ`` is not the vertical share of a kinetic energy launched at θ (that is ``U sin²θ``).
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from el_tensegrity.model import build_model
from el_tensegrity.statics import formfind, get_solver
from el_tensegrity.topology import DEFAULT_FACE, jumping_angle, single_leg

from .common import Derivation, below, optimal, sig

#: the report's nodes of eq 2.13 (1-based 1, 6, 3, 7): jumping-pair face nodes a, b, support node c, far end f
REPORT_NODES = (0, 5, 2, 6)


def check_eq_2_3_cable_length() -> Derivation:
    """Eq 2.3: cable-connected end nodes are √(3/8)·L apart in the ideal icosahedron (L: end-node distance)."""
    L = ca.SX.sym("L")
    n1 = ca.vertcat(0, L / 4, L / 2)
    n3 = ca.vertcat(L / 2, 0, L / 4)
    ratio = ca.Function("ratio", [L], [ca.dot(n1 - n3, n1 - n3) / L ** 2])
    vals = np.array([float(ratio(x)) for x in np.random.default_rng(23).uniform(0.1, 2, 5)])
    err = float(np.max(np.abs(vals - 3 / 8)))
    return Derivation("2.3", "L_c = √(3/8)·L_b", f"L_c²/L² − 3/8 {below(err, 1e-15)} (5 random L)", "3/8",
                      err < 1e-15, "exact for every L", values={"err": err})


def check_eq_2_4_rest_length() -> Derivation:
    """Eq 2.4: l_c = (√6/4)·L·(1 − δ) gives table 2.2's 13.39 cm with L = l_l sin(α_r/2), the end-node distance
    at the rest angle; with L = l_l literally it gives 13.60 cm."""
    p = optimal()
    ours, literal = p.cable_rest_length_eq24_m, p.cable_rest_length_literal_m
    return Derivation("2.4", "l_c = (√6/4)·l_l·(1 − δ) = 13.39 cm (table 2.2)",
                      f"{ours * 100:.2f} cm with l_l → l_l sin(α_r/2)", f"{literal * 100:.2f} cm with l_l literally",
                      abs(ours - 0.1339) < 5e-5, "table 2.2's value needs the end-node distance at rest, not l_l",
                      values={"ours_m": ours, "literal_m": literal})


@functools.lru_cache(maxsize=None)
def _single_lumped_leg():
    """One lumped leg without gravity and with wide joint limits (a clean lever)."""
    p = optimal().replace(gravity_m_s2=0.0, joint_max_deg=179.0, joint_min_deg=1.0)
    model = build_model(single_leg(), "lumped")
    return p, model, model.parameters(p)


def _leg_state(d: float) -> np.ndarray:
    return np.array([0, 0, 0, d, 0, 0.0])


def check_eq_2_6_law_of_cosines() -> Derivation:
    """Eq 2.5–2.6: cos α = 1 − d²/(2 l_b²) with l_b the half-bar; the last line cos⁻¹((l_b² − 2d²)/l_b²) is the same
    only if there l_b means the whole leg length."""
    p, model, pv = _single_lumped_leg()
    lh, ll = p.half_bar_length_m, p.leg_length_m
    e_half, e_full, e_last_half = [], [], []
    for alpha in np.random.default_rng(26).uniform(np.deg2rad(20), np.deg2rad(175), 6):
        d = 2 * lh * np.sin(alpha / 2)
        ours = float(model["joint_angles"](_leg_state(d), pv)[0])
        e_half.append(abs(ours - np.arccos(1 - d ** 2 / (2 * lh ** 2))))
        e_full.append(abs(ours - np.arccos((ll ** 2 - 2 * d ** 2) / ll ** 2)))
        e_last_half.append(abs(ours - np.arccos(np.clip((lh ** 2 - 2 * d ** 2) / lh ** 2, -1, 1))))
    err = max(max(e_half), max(e_full))
    return Derivation("2.6", "α = cos⁻¹((2l_b² − d²)/(2l_b²)) = cos⁻¹((l_b² − 2d²)/l_b²)",
                      f"model α (lumped) − line 1 (l_b = half-bar) {below(max(e_half), 1e-12)} rad",
                      f"last line with l_b = half-bar: off by up to {sig(np.degrees(max(e_last_half)), 3)}°",
                      err < 1e-12, "the two lines hold with l_b = half-bar (line 1) and l_b = whole leg (last line)",
                      values={"err_half": max(e_half), "err_last_full": max(e_full)})


def _chord_forces(model, pv, d: float, torque: float):
    """Spring and motor forces pushing the two end nodes apart along the chord (virtual work on the model)."""
    q = _leg_state(d)
    dV = model["potential"](q, pv)[1].full().ravel()
    qs = ca.SX.sym("q", model.nq)
    grad_alpha = ca.Function("dalpha", [qs], [ca.jacobian(model["joint_angles"](qs, pv), qs)])(q).full()[0]
    return -dV[3], -torque * grad_alpha[3]  # Q = −∇V, Q_u = −τ ∇α on node 2 along +x


def check_eq_2_8_torsion_force() -> Derivation:
    """Eq 2.8: F_tor = κ(α_r − α)/(l_l cos(α/2)).  Virtual work gives F = −dV/dd = κ(α_r − α)/(l_h cos(α/2))
    = 2κ(α_r − α)/(l_l cos(α/2))."""
    p, model, pv = _single_lumped_leg()
    lh, kap, ar = p.half_bar_length_m, p.joint_stiffness_Nm_per_rad, p.rest_angle_rad
    ratios = []
    for alpha in np.deg2rad([90.0, 120.0, 140.0]):
        ours, _ = _chord_forces(model, pv, 2 * lh * np.sin(alpha / 2), 0.0)
        ratios.append(ours / (kap * (ar - alpha) / (p.leg_length_m * np.cos(alpha / 2))))
    r = float(np.mean(ratios))
    return Derivation("2.8", "F_tor = κ(α_r − α)/(l_l cos(α/2))", f"virtual work: {sig(r, 6)} × the report's",
                      "1 ×", False if np.allclose(ratios, 2.0, rtol=1e-6) else None,
                      "virtual work gives twice the force: each half-bar carries the whole spring torque, the "
                      "report shares it between the two ends",
                      values={"ratio": r})


def check_eq_2_10_motor_force() -> Derivation:
    """Eq 2.10: F_motor = τ/(l_l cos(α/2)); by virtual work it is τ/(l_h cos(α/2)) — again a factor 2."""
    p, model, pv = _single_lumped_leg()
    lh, tau = p.half_bar_length_m, 10.0
    ratios = []
    for alpha in np.deg2rad([90.0, 120.0, 140.0]):
        _, ours = _chord_forces(model, pv, 2 * lh * np.sin(alpha / 2), tau)
        ratios.append(-ours / (tau / (p.leg_length_m * np.cos(alpha / 2))))  # positive torque pulls the ends in
    r = float(np.mean(ratios))
    return Derivation("2.10", "F_motor = τ/(l_l cos(α/2))", f"virtual work: {sig(r, 6)} × the report's", "1 ×",
                      False if np.allclose(ratios, 2.0, rtol=1e-9) else None,
                      "factor 2 (the lever arm is l_h, not l_l); positive torque closes the leg",
                      values={"ratio": r})


# --------------------------------------------------------------------------------------------- jumping angle
@functools.lru_cache(maxsize=None)
def _theta_eq_2_14() -> ca.Function:
    """Eq 2.13–2.14 literally: n₁ = (a − f) × (a − b), n₂ = (a − c) × (a − b), θ = cos⁻¹(n₂·n₁/(|n₂||n₁|))."""
    a, b, c, f = (ca.SX.sym(s, 3) for s in "abcf")
    n1 = ca.cross(a - f, a - b)
    n2 = ca.cross(a - c, a - b)
    theta = ca.acos(ca.dot(n2, n1) / (ca.norm_2(n2) * ca.norm_2(n1)))
    return ca.Function("theta_eq_2_14", [a, b, c, f], [theta], list("abcf"), ["theta"])


def _theta_report_deg(X) -> float:
    X = np.asarray(X, float).reshape(-1, 3)
    return math.degrees(float(_theta_eq_2_14()(*(X[i] for i in REPORT_NODES))))


@functools.lru_cache(maxsize=None)
def formfind_optimal(fidelity: str = "jointed"):
    """Relaxed and compressed (50 N·m on legs 1–7, 6–12) equilibria of the table 2.2 robot on face {1, 3, 6}."""
    return formfind(optimal(), fidelity=fidelity)


def check_eq_2_13_2_14_jumping_angle() -> Derivation:
    """Eq 2.13–2.14 against ``topology.jumping_angle`` (atan2 form), a constructed geometry and the statics."""
    F = _theta_eq_2_14()
    rng = np.random.default_rng(213)
    a_, b_, c_, f_ = REPORT_NODES
    err_random = 0.0
    for _ in range(20):
        X = rng.normal(size=(12, 3))
        err_random = max(err_random, abs(_theta_report_deg(X) - jumping_angle(X, a_, b_, c_, f_)))
    # constructed: ground z = 0 through a, b (x axis) and c (+y side); the legs' plane rises by φ towards c
    err_built = 0.0
    for phi in rng.uniform(np.deg2rad(1.0), np.deg2rad(179.0), 20):
        a, b, c = np.zeros(3), np.array([0.3, 0, 0]), np.array([0.15, 0.25, 0])
        f = 0.29 * np.array([0.1, np.cos(phi), np.sin(phi)])
        err_built = max(err_built, abs(math.degrees(float(F(a, b, c, f))) - math.degrees(phi)))
    # precision near 0°: acos of a normalised dot product cannot resolve θ < ~1e-8 rad; atan2 can
    phi = 1e-7
    X0 = np.zeros((12, 3))
    X0[[0, 5, 2, 6]] = [[0, 0, 0], [0.3, 0, 0], [0.15, 0.25, 0], [0, 0.29 * np.cos(phi), 0.29 * np.sin(phi)]]
    rel_acos = abs(math.radians(_theta_report_deg(X0)) - phi) / phi
    rel_atan2 = abs(math.radians(jumping_angle(X0, a_, b_, c_, f_)) - phi) / phi
    # statics: both fidelities, both states
    err_statics, thetas = 0.0, {}
    for fid in ("jointed", "lumped"):
        res = formfind_optimal(fid)
        for name, eq in (("relaxed", res.relaxed), ("compressed", res.compressed)):
            thetas[f"{fid}_{name}"] = eq.theta_deg
            err_statics = max(err_statics, abs(_theta_report_deg(eq.nodes) - eq.theta_deg))
    ok = (tuple(DEFAULT_FACE) == (0, 2, 5) and max(err_random, err_built, err_statics) < 1e-9)
    return Derivation(
        "2.13–2.14", "θ = ∠(n₁, n₂), n₁ = (x₁ − x₇) × (x₁ − x₆), n₂ = (x₁ − x₃) × (x₁ − x₆)",
        f"θ = {thetas['jointed_relaxed']:.2f}° relaxed, {thetas['jointed_compressed']:.2f}° compressed (statics, "
        f"atan2 form)", f"eq 2.14 on the same nodes: Δθ {below(err_statics, 1e-9)}°",
        ok, "θ is the dihedral angle to the ground on the support node's side (constructed geometry: θ = φ "
            f"{below(err_built, 1e-9)}°); acos loses precision near 0° (rel. error {sig(rel_acos, 2)} at "
            f"θ = 1e-7 rad, atan2 {below(rel_atan2, 1e-9)})",
        values={"err_random_deg": err_random, "err_constructed_deg": err_built, "err_statics_deg": err_statics,
                "rel_err_acos_small": rel_acos, "rel_err_atan2_small": rel_atan2, **thetas})


# --------------------------------------------------------------------------------------------- stored energy
def _torsion_energy(eq, params) -> float:
    a = np.radians(eq.joint_angles_deg)
    return 0.5 * params.joint_stiffness_Nm_per_rad * float(np.sum((params.rest_angle_rad - a) ** 2))


def _cable_energy(eq, params) -> float:
    ext = np.maximum(eq.cable_lengths_m - eq.cable_rest_lengths_m, 0.0)  # eq 2.2, tension only
    return 0.5 * params.cable_stiffness_N_per_m * float(np.sum(ext ** 2))


@functools.lru_cache(maxsize=None)
def quasi_static_motor_work(n_nodes: int = 8) -> float:
    """``W = −∫ τ dα`` of the motors along the quasi-static torque ramp 0 → τ_m (jointed, support bc).

    By parts, ``W = ∫₀^τm (α(s) − α(τ_m)) ds`` (α: the sum of the jumping-pair angles at torque s on each),
    a smooth integrand for ``n_nodes``-point Gauss–Legendre quadrature over warm-started equilibria.
    """
    params = optimal()
    res = formfind_optimal("jointed")
    S = get_solver("jointed", "support")
    pv = S.model.parameters(params)
    legs = list(res.jumping_legs)
    tau_m = params.motor_torque_Nm
    x, w = np.polynomial.legendre.leggauss(n_nodes)
    alpha_end = float(np.radians(res.compressed.joint_angles_deg[legs]).sum())
    q, work = res.relaxed.q, 0.0
    for s, ws in zip(0.5 * tau_m * (x + 1), 0.5 * tau_m * w):
        eq = S.solve(pv, S.torque_vector(s), q0=q, torque_limit=params.motor_torque_limit_Nm)
        if eq.status != "converged":
            raise RuntimeError(f"quasi-static path: the equilibrium at {s:.3f} N·m is {eq.status}: {eq.message}")
        q = eq.q
        work += ws * (float(np.radians(eq.joint_angles_deg[legs]).sum()) - alpha_end)
    return work


@functools.lru_cache(maxsize=None)
def stored_energy_numbers() -> dict:
    """Every number of eq 2.15–2.19 on the table 2.2 robot (jointed legs, support condition, 50 N·m)."""
    params = optimal()
    res = formfind_optimal("jointed")
    rel, comp = res.relaxed, res.compressed
    dE_t = _torsion_energy(comp, params) - _torsion_energy(rel, params)  # eq 2.16
    Ec_report = _cable_energy(rel, params) - _cable_energy(comp, params)  # eq 2.17 as written
    terms = res.U_terms_J  # E_comp − E_relax of every energy Function output
    W = quasi_static_motor_work()
    mg = comp.mass_kg * comp.gravity_m_s2
    s = math.sin(math.radians(res.theta_deg))
    U_report = dE_t + Ec_report
    return {
        "dE_torsion_eq216_J": dE_t, "dE_torsion_model_J": terms["torsion"],
        "Ec_eq217_J": Ec_report, "dE_cable_model_J": terms["cable"],
        "dE_gravity_J": terms["gravity"],
        "dE_other_J": sum(v for k, v in terms.items() if k not in ("torsion", "cable", "gravity")),
        "dV_J": sum(terms.values()), "W_quadrature_J": W,
        "U_J": res.U_J, "U_report_J": U_report, "theta_deg": res.theta_deg, "mass_kg": comp.mass_kg,
        "total_mass_params_kg": params.total_mass_kg(6), "mg_N": mg,
        "h_statics_m": res.h_estimate_m, "h_eq219_m": res.U_J * s / mg, "h_report_sign_m": U_report * s / mg,
        "h_ballistic_m": res.U_J * s * s / mg,
        "prestressed": bool(rel.certificate["prestressed"] and comp.certificate["prestressed"]),
        "statuses": (rel.status, comp.status),
    }


def check_eq_2_15_2_16_torsion_energy() -> Derivation:
    """Eq 2.15–2.16: U = E_comp − E_relax; its torsion part from the joint angles of both states."""
    n = stored_energy_numbers()
    err = abs(n["dE_torsion_eq216_J"] - n["dE_torsion_model_J"]) / abs(n["dE_torsion_model_J"])
    return Derivation("2.15–2.16", "E_j = ½Σκ(α_r − α_comp)² − ½Σκ(α_r − α_relax)²",
                      f"{n['dE_torsion_model_J']:.2f} J (energy Function, comp − relax)",
                      f"{n['dE_torsion_eq216_J']:.2f} J", err < 1e-12 and n["statuses"] == ("converged", "converged"),
                      f"relative difference {below(err, 1e-12)}", values={**n, "err": err})


def check_eq_2_17_cable_sign() -> Derivation:
    """Eq 2.17: E_c = ½Σk(d_relax − l_r)² − ½Σk(d_comp − l_r)², the opposite order of eq 2.15–2.16.

    The cables relax when the jumping legs fold, so the report's order makes the cable term positive.  The
    motor's quasi-static work W (quadrature of −∫τ dα, not an energy difference) equals ΔV = U + ΔE_gravity
    + ΔE_barrier + ΔE_roll with our sign; the report's U is larger than W — energy the motor never supplied.
    """
    n = stored_energy_numbers()
    flipped = abs(n["Ec_eq217_J"] + n["dE_cable_model_J"]) < 1e-9 * abs(n["dE_cable_model_J"])
    balance = abs(n["W_quadrature_J"] - n["dV_J"]) / abs(n["W_quadrature_J"])
    off = flipped and balance < 1e-9 and n["U_report_J"] > n["W_quadrature_J"] and n["prestressed"]
    return Derivation(
        "2.17", "E_c = ½Σk(d_relax − l_r)² − ½Σk(d_comp − l_r)²",
        f"ΔE_c = {n['dE_cable_model_J']:.2f} J, U = {n['U_J']:.2f} J; U + ΔE_gravity ({n['dE_gravity_J']:.2f} J) + "
        f"ΔE_barrier+roll ({n['dE_other_J']:.4f} J) = ΔV = W = {n['W_quadrature_J']:.2f} J, the "
        f"motor work −∫τ dα by quadrature ({below(balance, 1e-9)} apart)",
        f"E_c = {n['Ec_eq217_J']:+.2f} J, U = {n['U_report_J']:.2f} J",
        False if off else None,
        f"cable term flipped: the report's U exceeds the motor's work by {n['U_report_J'] - n['W_quadrature_J']:.2f} J",
        values={**n, "balance": balance, "flipped": flipped})


def check_eq_2_18_vertical_share() -> Derivation:
    """Eq 2.18: U_jump = U sin θ.  A body launched at θ with kinetic energy U rises by h = (v sin θ)²/(2g) =
    U sin²θ/(m g): the vertical share of the energy is sin²θ (sin θ is the share of the velocity)."""
    n = stored_energy_numbers()
    U, th, m, g = (ca.SX.sym(s) for s in ("U", "theta", "m", "g"))
    v0 = ca.sqrt(2 * U / m)
    t_apex = v0 * ca.sin(th) / g  # vertical velocity is zero at the apex
    h = v0 * ca.sin(th) * t_apex - 0.5 * g * t_apex ** 2
    ratio = ca.Function("h_ratio", [U, th, m, g], [h * m * g / (U * ca.sin(th) ** 2)])
    rng = np.random.default_rng(218)
    err = max(abs(float(ratio(*x)) - 1) for x in zip(rng.uniform(1, 100, 8), rng.uniform(0.1, 1.5, 8),
                                                      rng.uniform(1, 5, 8), rng.uniform(1, 10, 8)))
    s = math.sin(math.radians(n["theta_deg"]))
    return Derivation("2.18", "U_jump = U sin θ (the vertical share)",
                      f"ballistic apex h = U sin²θ/(mg) {below(err, 1e-14)}: sin²θ = {s * s:.4f}",
                      f"sin θ = {s:.4f}", False if err < 1e-14 else None,
                      f"sin θ is the velocity share; the energy share is sin²θ (h × {1 / s:.3f} at θ = "
                      f"{n['theta_deg']:.1f}°)", values={**n, "err": err, "sin_theta": s})


def check_eq_2_19_height_estimate() -> Derivation:
    """Eq 2.19: h = U sin θ/(m g), evaluated with our U (statics) and with the report's sign of eq 2.17."""
    n = stored_energy_numbers()
    err = abs(n["h_statics_m"] - n["h_eq219_m"]) / n["h_eq219_m"]
    mass_err = abs(n["mass_kg"] - n["total_mass_params_kg"]) / n["total_mass_params_kg"]
    return Derivation("2.19", "h = U sin θ/(m g)",
                      f"h = {n['h_statics_m']:.3f} m (statics, m = {n['mass_kg']:.3f} kg, θ = {n['theta_deg']:.2f}°); "
                      f"ballistic U sin²θ/(mg) = {n['h_ballistic_m']:.3f} m",
                      f"{n['h_report_sign_m']:.3f} m with eq 2.17's sign", err < 1e-12 and mass_err < 1e-12,
                      "the formula is what statics computes; the report's cable sign would add "
                      f"{n['h_report_sign_m'] - n['h_statics_m']:.2f} m", values={**n, "err": err})


CHECKS = [check_eq_2_3_cable_length, check_eq_2_4_rest_length, check_eq_2_6_law_of_cosines,
          check_eq_2_8_torsion_force, check_eq_2_10_motor_force, check_eq_2_13_2_14_jumping_angle,
          check_eq_2_15_2_16_torsion_energy, check_eq_2_17_cable_sign, check_eq_2_18_vertical_share,
          check_eq_2_19_height_estimate]
