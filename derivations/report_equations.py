"""Re-derivations of the report's equations (chapters 2, 3 and 5), each checked against our model.

Run ``python derivations/report_equations.py`` for a table; ``tests/test_derivations.py`` runs every check.
Each ``check_*`` function returns a dict: ``eq`` (report equation), ``claim``, ``ours`` and ``report``
(numbers), ``agree`` (bool) and ``note``.  Where the report is wrong the check says so and shows by how much
— the test then asserts the *disagreement*, so a regression in either direction is caught.

All symbolic work uses CasADi SX (the same machinery as the model); a claim is verified by evaluating the
symbolic residual at random points, not by typing the expected number.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

import el_tensegrity as et
from el_tensegrity.fixtures import single_leg
from el_tensegrity.model import build_model
from el_tensegrity.topology import icosahedron

RNG = np.random.default_rng(2024)


def check_eq_2_3_cable_length():
    """Eq 2.3: cable-connected end nodes are √(3/8)·L apart in the ideal icosahedron."""
    L = ca.SX.sym("L")
    a, b = L / 4, L / 2
    n1 = ca.vertcat(0, a, b)
    n3 = ca.vertcat(b, 0, a)
    ratio = ca.Function("r", [L], [ca.dot(n1 - n3, n1 - n3) / L ** 2])
    vals = [float(ratio(x)) for x in RNG.uniform(0.1, 2, 5)]
    return dict(eq="2.3", claim="L_c^2 / L^2 = 3/8", ours=vals[0], report=3 / 8,
                agree=bool(np.allclose(vals, 3 / 8, rtol=1e-15)), note="exact for every L")


def check_eq_2_4_rest_length():
    """Eq 2.4: l_c = (√6/4)·L·(1 − δ) with L the end-node distance at the rest angle gives table 2.2's 13.39 cm."""
    p = et.preset("optimal")
    ours = p.cable_rest_length_eq24_m
    literal = p.cable_rest_length_literal_m
    return dict(eq="2.4", claim="l_c(optimal) = 13.39 cm", ours=ours, report=0.1339,
                agree=abs(ours - 0.1339) < 5e-5,
                note=f"with L = l_l sin(α_r/2); the literal reading L = l_l gives {literal * 100:.2f} cm")


def _lumped_leg():
    p = et.preset("optimal").replace(gravity_m_s2=0.0, joint_max_deg=179.0, joint_min_deg=1.0)
    model = build_model(single_leg(), "lumped")
    return p, model, model.parameters(p)


def check_eq_2_6_law_of_cosines():
    """Eq 2.5–2.6: cos α = 1 − d²/(2 l_b²) with l_b the half-bar length; the report's last line
    cos⁻¹((l_b² − 2d²)/l_b²) is the same formula only if there l_b means the *whole* leg length."""
    p, model, pv = _lumped_leg()
    lh = p.half_bar_length_m
    errs_half, errs_last_full = [], []
    for alpha in RNG.uniform(np.deg2rad(20), np.deg2rad(175), 6):
        d = 2 * lh * np.sin(alpha / 2)
        q = np.array([0, 0, 0, d, 0, 0.0])
        ours = float(model["joint_angles"](q, pv)[0])
        errs_half.append(abs(ours - np.arccos(1 - d ** 2 / (2 * lh ** 2))))
        errs_last_full.append(abs(ours - np.arccos((p.leg_length_m ** 2 - 2 * d ** 2) / p.leg_length_m ** 2)))
    return dict(eq="2.6", claim="α(d) by the law of cosines", ours=max(errs_half), report=max(errs_last_full),
                agree=max(errs_half) < 1e-12 and max(errs_last_full) < 1e-12,
                note="both forms agree with ours once l_b is read as half-bar (first line) / leg length (last)")


def _chord_force(model, pv, d, u=0.0):
    """Force pushing the two end nodes apart along the chord, from the model's generalised forces."""
    q = np.array([0, 0, 0, d, 0, 0.0])
    dV = model["potential"](q, pv)[1].full().ravel()
    # virtual work: Q_u = −u ∇α; the generalised force on node 2 along +x is the push on that node
    grad_alpha = ca.Function("ga", [model.q, model.p], [ca.jacobian(model.alpha, model.q)])(q, pv).full()[0]
    return -dV[3], -u * grad_alpha[3]


def check_eq_2_8_torsion_force():
    """Eq 2.8: F_tor = κ(α_r − α) / (l_l cos(α/2)).  Virtual work on V = ½κ(α_r − α)² gives
    F = −dV/dd = κ(α_r − α)/(l_h cos(α/2)) = 2κ(α_r − α)/(l_l cos(α/2)): the report halves the spring
    torque ("distributed among two end nodes"), but each half-bar carries the whole torque."""
    p, model, pv = _lumped_leg()
    lh, kap, ar = p.half_bar_length_m, p.joint_stiffness_Nm_per_rad, p.rest_angle_rad
    ratios = []
    for alpha in np.deg2rad([90.0, 120.0, 140.0]):
        d = 2 * lh * np.sin(alpha / 2)
        ours, _ = _chord_force(model, pv, d)
        report = kap * (ar - alpha) / (p.leg_length_m * np.cos(alpha / 2))
        ratios.append(ours / report)
    return dict(eq="2.8", claim="torsion-spring force on the end nodes", ours=float(np.mean(ratios)), report=1.0,
                agree=False if np.allclose(ratios, 2.0, rtol=1e-6) else None,
                note="ours / report = 2: the report's end-node force is half the virtual-work value")


def check_eq_2_10_motor_force():
    """Eq 2.10: F_motor = τ/(l_l cos(α/2)); by virtual work it is τ/(l_h cos(α/2)) — again a factor 2."""
    p, model, pv = _lumped_leg()
    lh, tau = p.half_bar_length_m, 10.0
    ratios = []
    for alpha in np.deg2rad([90.0, 120.0, 140.0]):
        _, ours = _chord_force(model, pv, 2 * lh * np.sin(alpha / 2), u=tau)
        report = tau / (p.leg_length_m * np.cos(alpha / 2))
        ratios.append(-ours / report)  # positive torque closes the joint: pulls the ends together
    return dict(eq="2.10", claim="motor force on the end nodes", ours=float(np.mean(ratios)), report=1.0,
                agree=False if np.allclose(ratios, 2.0, rtol=1e-9) else None,
                note="ours / report = 2 (same lever-arm slip as eq 2.8); sign: positive torque closes the leg")


def check_eq_3_2_joint_rate():
    """Eq 3.2: α̇ = 2 x·v / sqrt(|x|²(l_i² − |x|²)) with l_i the whole leg length — correct; AD agrees.
    But the report then applies c_t α̇ as a *force* along the chord; the Rayleigh function ½ c_t α̇² gives
    the chord force c_t α̇ dα/dd (a torque turned into a force by the lever arm)."""
    p, model, pv = _lumped_leg()
    errs = []
    for alpha in np.deg2rad([80.0, 120.0, 150.0]):
        d = 2 * p.half_bar_length_m * np.sin(alpha / 2)
        x = np.array([d, 0, 0])
        vrel = RNG.normal(size=3)
        q = np.r_[0, 0, 0, x]
        v = np.r_[0, 0, 0, vrel]
        ours = float(ca.Function("ad", [model.q, model.v, model.p],
                                 [ca.jtimes(model.alpha, model.q, model.v)])(q, v, pv)[0])
        rep = 2 * x @ vrel / np.sqrt(d ** 2 * (p.leg_length_m ** 2 - d ** 2))
        errs.append(abs(ours - rep) / abs(rep))
    return dict(eq="3.2", claim="joint angular rate from the node velocities", ours=max(errs), report=0.0,
                agree=max(errs) < 1e-10, note="the rate agrees; the force in eq 3.2 lacks the lever arm dα/dd")


def check_eq_5_5_gravity_and_5_7_cables():
    """Eq 5.5 V_g = −gᵀ(Σ m X̄_k) q and eq 5.7 V_s = ½ qᵀ Y (σ²/k ⊗ I) q with σ = k(1 − l_s/|s|):
    both equal our potentials (lumped legs: the report's bar mass sits at the bar's centre)."""
    params = et.preset("optimal")
    model = build_model(icosahedron(), "lumped")
    pv = model.parameters(params)
    q = model.reference_configuration(pv) + RNG.normal(scale=2e-3, size=model.nq)
    E = model["energy"](q, 0 * q, pv)
    topo = model.topology
    m_leg = params.leg_mass_kg
    Vg = 0.0
    for i, j in topo.legs:  # X̄_k q = bar centre
        Vg += m_leg * params.gravity_m_s2 * 0.5 * (q[3 * i + 2] + q[3 * j + 2])
    k, ls = params.cable_stiffness_N_per_m, params.cable_rest_length_effective_m
    Vs = 0.0
    for i, j in topo.cables:
        s = q[3 * j:3 * j + 3] - q[3 * i:3 * i + 3]
        sig = k * (1 - ls / np.linalg.norm(s))
        if np.linalg.norm(s) > ls:  # the report's tension-only condition
            Vs += 0.5 * sig ** 2 / k * (s @ s)
    err = max(abs(float(E[1]) - Vg) / abs(Vg), abs(float(E[2]) - Vs) / Vs)
    return dict(eq="5.5, 5.7", claim="gravity and cable energies in q", ours=err, report=0.0, agree=err < 1e-12,
                note="identical")


def check_eq_5_12_rigid_rod_kinetic_energy():
    """Eq 5.3/5.12 build T of a bar from its centre velocity and ω with I = m(3r² + d²)/12, giving a
    state-dependent mass matrix.  In node coordinates a rigid thin rod has the *constant*
    T = (m/6)(|v_a|² + v_a·v_b + |v_b|²), which equals ½ m|v_c|² + ½ (m L²/12) |ω|² exactly."""
    m, L = 0.3, 0.25
    errs = []
    for _ in range(5):
        e = RNG.normal(size=3)
        e /= np.linalg.norm(e)
        omega = RNG.normal(size=3)
        omega -= (omega @ e) * e  # a thin rod has no spin about its axis
        vc = RNG.normal(size=3)
        a, b = -0.5 * L * e, 0.5 * L * e
        va, vb = vc + np.cross(omega, a), vc + np.cross(omega, b)
        T_nodes = m / 6 * (va @ va + va @ vb + vb @ vb)
        T_rigid = 0.5 * m * vc @ vc + 0.5 * (m * L ** 2 / 12) * omega @ omega
        errs.append(abs(T_nodes - T_rigid) / T_rigid)
    return dict(eq="5.12", claim="rigid-rod kinetic energy in node coordinates", ours=max(errs), report=0.0,
                agree=max(errs) < 1e-14,
                note="constant mass matrix; the report's variable M (never balanced energy) is not needed")


CHECKS = [check_eq_2_3_cable_length, check_eq_2_4_rest_length, check_eq_2_6_law_of_cosines,
          check_eq_2_8_torsion_force, check_eq_2_10_motor_force, check_eq_3_2_joint_rate,
          check_eq_5_5_gravity_and_5_7_cables, check_eq_5_12_rigid_rod_kinetic_energy]


def run_check(chk) -> dict:
    """Run one check and normalise its verdict to True / False / None (plain Python bools)."""
    r = chk()
    r["agree"] = None if r["agree"] is None else bool(r["agree"])
    return r


def main() -> int:
    print(f"{'eq':>9}  {'result':<9} claim — note")
    for chk in CHECKS:
        r = run_check(chk)
        verdict = {True: "agrees", False: "REPORT OFF", None: "UNEXPECTED"}[r["agree"]]
        print(f"{r['eq']:>9}  {verdict:<9} {r['claim']} — {r['note']} (ours {r['ours']:.6g}, report {r['report']:.6g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
