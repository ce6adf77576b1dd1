"""Form finding on the icosahedron (el_tensegrity.statics): analytic cases, equilibrium residuals, certificate, energy = motor work."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import el_tensegrity as et
from el_tensegrity import statics as st
from el_tensegrity.topology import icosahedron
from statics_checks import boundary_rows, stationarity_residual

FIDELITIES = ("jointed", "lumped")


# --------------------------------------------------------------------------------------------- analytic
@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_zero_gravity_symmetric_structure_matches_1d_analytic_minimum(fidelity):
    """Without gravity the structure keeps the icosahedral symmetry: 6 equal joint angles, 24 equal tensions,
    and the common end distance L minimises the 1-D energy 6·½κ(α_r − α(L))² + 24·½k(√(3/8)L − l₀)²."""
    P = et.preset("optimal").replace(gravity_m_s2=0.0)
    eq = st.solve_equilibrium(P, fidelity=fidelity)
    assert eq.status == "converged", eq.message
    assert np.ptp(eq.joint_angles_deg) < 1e-8
    assert np.ptp(eq.cable_tensions_N) < 1e-9 * eq.cable_tensions_N.mean()
    assert not eq.cable_slack.any()
    # analytic 1-D oracle (no CasADi): dE/dL = 0
    lh, kap, k = P.half_bar_length_m, P.joint_stiffness_Nm_per_rad, P.cable_stiffness_N_per_m
    ar, l0, c = P.rest_angle_rad, P.cable_rest_length_effective_m, math.sqrt(3 / 8)

    def dE(L):
        a = 2 * math.asin(L / (2 * lh))
        da = 2 / math.sqrt(4 * lh ** 2 - L ** 2)
        return -6 * kap * (ar - a) * da + 24 * k * (c * L - l0) * c

    L = brentq(dE, l0 / c, 2 * lh * math.sin(ar / 2) * 1.0001, xtol=1e-15)
    alpha = math.degrees(2 * math.asin(L / (2 * lh)))
    assert eq.joint_angles_deg[0] == pytest.approx(alpha, abs=1e-8)
    assert eq.cable_tensions_N[0] == pytest.approx(k * (c * L - l0), rel=1e-9)


@pytest.mark.parametrize("theta0", [12.0, 45.0, 90.0, 131.0])
def test_jumping_angle_of_constructed_geometry(theta0):
    """Ground plane z = 0 through a, b, c; far end f on a half-plane through the edge a–b at a known
    dihedral angle θ₀ (measured from the side of c).  Also the report's literal acos formula (eq 2.13–2.14)."""
    a, b, c = np.array([0.1, -0.2, 0.0]), np.array([0.1, 0.3, 0.0]), np.array([0.6, 0.05, 0.0])
    t = np.radians(theta0)
    f = a + np.array([0.0, 0.2, 0.0]) + 0.35 * np.array([math.cos(t), 0.0, math.sin(t)])
    X = np.vstack([a, b, c, f])
    assert st.jumping_angle(X, 0, 1, 2, 3) == pytest.approx(theta0, abs=1e-10)
    n1, n2 = np.cross(a - f, a - b), np.cross(a - c, a - b)
    lit = math.degrees(math.acos(n1 @ n2 / np.linalg.norm(n1) / np.linalg.norm(n2)))
    assert st.jumping_angle(X, 0, 1, 2, 3) == pytest.approx(lit, abs=1e-6)
    # invariant under a rigid motion
    R = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    assert st.jumping_angle(X @ R.T + 0.7, 0, 1, 2, 3) == pytest.approx(theta0, abs=1e-9)


def test_face_nodes_map_to_the_reports_choice():
    a, b, c, f, pair = st.face_nodes(icosahedron(), (0, 2, 5))
    assert (a + 1, b + 1, c + 1, f + 1) == (1, 6, 3, 7)  # report eq 2.13: x1, x6, x3, x7
    assert pair == (0, 5)  # legs 1–7 and 6–12
    closed = icosahedron().closed_faces()[0]
    assert st.face_nodes(icosahedron(), closed)[4] is None


# --------------------------------------------------------------------------------------------- solver
@pytest.mark.parametrize("fidelity", FIDELITIES)
@pytest.mark.parametrize("bc", st.BCS)
def test_equilibrium_residual_below_1e_9(fidelity, bc):
    P = et.preset("optimal")
    S = st.get_solver(fidelity, bc)
    pv = S.model.parameters(P)
    relaxed = S.solve(pv)
    compressed = S.solve(pv, P.motor_torque_Nm, q0=relaxed.q)
    for eq in (relaxed, compressed):
        assert eq.certificate["residual_N"] <= 1e-9
        assert eq.certificate["constraint_m"] <= 1e-12
        assert stationarity_residual(S, eq, pv) <= 1e-9
    assert compressed.joint_angles_deg[0] < relaxed.joint_angles_deg[0] - 30  # the motor closes the joints


@pytest.mark.parametrize("preset", ["standard", "optimal"])
@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_converges_from_ideal_icosahedron_and_is_certified(preset, fidelity):
    res = st.formfind(et.preset(preset), fidelity=fidelity)
    for eq in (res.relaxed, res.compressed):
        assert eq.status == "converged", (eq.flags, eq.message)
        assert eq.certified
        assert eq.certificate["min_eigenvalue"] > 0
        assert eq.joint_clearance_m > 0
        assert 0 < eq.theta_deg < 90
        # support reactions carry the weight
        assert sum(eq.reactions_N.values()) == pytest.approx(eq.mass_kg * eq.gravity_m_s2, rel=1e-9)
    assert res.relaxed.solver["attempts"][0][1] == "Solve_Succeeded"


def test_no_prestress_is_flagged_unstable():
    """δ = 0 without gravity: every cable exactly at rest length, the structure has infinitesimal mechanisms."""
    for fid in FIDELITIES:
        eq = st.solve_equilibrium(et.preset("optimal").replace(cable_prestrain=0.0, gravity_m_s2=0.0), fidelity=fid)
        ce = eq.certificate
        assert not ce["prestressed"]
        assert not ce["stable"]
        assert ce["min_eigenvalue"] < st.STABILITY_REL_TOL * ce["max_eigenvalue"]
        assert not eq.certified
        assert any("not certified" in f for f in eq.flags)
    # the same structure with prestress is certified: the flag is due to δ
    eq = st.solve_equilibrium(et.preset("optimal").replace(gravity_m_s2=0.0), fidelity="lumped")
    assert eq.certified


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_very_low_joint_stiffness_is_flagged_collapsed(fidelity):
    eq = st.solve_equilibrium(et.preset("optimal").replace(joint_stiffness_Nm_per_rad=3.0), fidelity=fidelity)
    assert eq.status == "collapsed", (eq.flags, eq.message)
    assert "COM collapsed" in eq.flags
    assert eq.com_height_m < st.COLLAPSE_COM_FRACTION * 0.13


def test_joint_below_ground_and_tipping_are_detected():
    """κ = 10: relaxed joints touch the ground; at 50 N·m the jumping joints hit the lower limit."""
    r = st.formfind(et.preset("optimal").replace(joint_stiffness_Nm_per_rad=10.0), fidelity="lumped")
    assert r.relaxed.status == "joint below ground"
    assert r.relaxed.joint_clearance_m < 0
    assert r.compressed.status == "collapsed"
    assert "joint at the lower limit barrier" in r.compressed.flags


def test_tipping_onto_another_face_is_detected_with_the_contact_ground():
    """Soft cables (k = 500 N/m, table 2.1 otherwise): at 50 N·m the robot rolls off its support node 3 onto
    nodes 8 and 10 (cf. report 2.2.3: tipping below ~900 N/m).  With the bilateral support condition the same
    case cannot tip and sinks through the plane instead (collapsed)."""
    P = et.preset("standard").replace(cable_stiffness_N_per_m=500.0)
    rc = st.formfind(P, fidelity="lumped", bc="contact")
    assert rc.relaxed.status == "converged"
    c = rc.compressed
    assert c.status == "tipped", (c.flags, c.message)
    assert "face node lifted off the ground" in c.flags and 2 not in c.grounded_nodes
    assert {0, 5} <= set(c.grounded_nodes)
    assert sum(c.reactions_N.values()) == pytest.approx(c.mass_kg * c.gravity_m_s2, rel=1e-8)
    assert st.formfind(P, fidelity="lumped", bc="support").compressed.status == "collapsed"


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_stored_energy_equals_motor_work_along_quasi_static_path(fidelity):
    """Π = V + τ·α stationary along τ ∈ [0, T] ⇒ V(T) − V(0) = −∫ τ dα = −T α(T) + ∫₀ᵀ α(τ) dτ (per jumping
    leg).  The integral uses only α(τ) at Gauss–Legendre nodes (warm-started solves); V only energies."""
    P = et.preset("standard")
    S = st.get_solver(fidelity, "support")
    pv = S.model.parameters(P)
    T = 30.0
    legs = list(S.pair)
    relaxed = S.solve(pv)
    x, w = np.polynomial.legendre.leggauss(16)
    taus = 0.5 * T * (x + 1)
    q = relaxed.q
    alphas, slack = [], []
    for tq in taus:
        e = S.solve(pv, tq, q0=q)
        assert e.status == "converged"
        q = e.q
        alphas.append(np.radians(e.joint_angles_deg[legs]).sum())
        slack.append(tuple(e.cable_slack))
    comp = S.solve(pv, T, q0=q)
    assert len(set(slack + [tuple(comp.cable_slack), tuple(relaxed.cable_slack)])) == 1  # smooth path
    integral = 0.5 * T * np.dot(w, alphas)
    W = -T * np.radians(comp.joint_angles_deg[legs]).sum() + integral
    dV = comp.energies_J["total"] - relaxed.energies_J["total"]
    assert dV == pytest.approx(W, rel=1e-6)
    # and formfind's bookkeeping: motor work = U + other terms
    res = st.formfind(P, T, fidelity=fidelity)
    assert res.motor_work_J == pytest.approx(W, rel=1e-6)
    assert res.U_J == pytest.approx(res.U_terms_J["torsion"] + res.U_terms_J["cable"], rel=1e-12)
    assert res.U_J > 0 and res.U_terms_J["torsion"] > 0 and res.U_terms_J["gravity"] < 0


def test_reduced_hessian_matches_finite_differences_on_the_manifold():
    """½ zᵀH_L z of the certificate = second difference of Π along a curve on the constraint manifold."""
    P = et.preset("optimal")
    S = st.get_solver("jointed", "support")
    pv = S.model.parameters(P)
    eq = S.solve(pv, 20.0)
    ev, modes = S.stiffness_modes(eq)
    assert ev[0] == pytest.approx(eq.certificate["min_eigenvalue"], rel=1e-12)
    m = S.model
    bc_rows = boundary_rows(S, eq)
    bc_vals = bc_rows @ eq.q

    def project(q):
        for _ in range(30):
            g, _, J = m["constraints"](q, np.zeros(m.nq), pv)
            r = np.r_[g.full().ravel(), bc_rows @ q - bc_vals]
            if np.max(np.abs(r)) < 1e-15:
                break
            A = np.vstack([J.full(), bc_rows])
            q = q - A.T @ np.linalg.solve(A @ A.T, r)
        return q

    def Pi(q):
        return m["energy"](q, np.zeros(m.nq), pv)[-1].full().item() + eq.torque_Nm @ m["joint_angles"](q, pv).full().ravel()

    for j in (0, 3):
        z, h = modes[:, j], 2e-4
        fd = (Pi(project(eq.q + h * z)) - 2 * Pi(eq.q) + Pi(project(eq.q - h * z))) / h ** 2
        assert fd == pytest.approx(ev[j], rel=2e-3)


def test_all_open_faces_are_equivalent_by_symmetry():
    """The 12 open faces are images of each other under the structure's rotations: same Π, θ and U."""
    P = et.preset("optimal")
    ref = None
    for face in icosahedron().open_faces():
        r = st.formfind(P, fidelity="lumped", face=face)
        assert r.status == "converged"
        vals = np.array([r.U_J, r.theta_deg, r.relaxed.energies_J["total"], r.compressed.com_height_m])
        if ref is None:
            ref = vals
        np.testing.assert_allclose(vals, ref, rtol=1e-8)


def test_contact_ground_agrees_with_support_condition():
    """With the penalty ground the face nodes sink by δ = (F/k_g)^(1/n); the equilibria agree to O(δ)."""
    P = et.preset("optimal")
    rs = st.formfind(P, fidelity="lumped", bc="support")
    rc = st.formfind(P, fidelity="lumped", bc="contact")
    assert rc.status == "converged"
    assert sorted(rc.relaxed.grounded_nodes) == sorted(st.DEFAULT_FACE)
    depth = (rs.relaxed.mass_kg * P.gravity_m_s2 / 3 / P.ground_stiffness) ** (1 / P.ground_exponent)
    assert abs(rc.relaxed.com_height_m - rs.relaxed.com_height_m) < 3 * depth
    assert np.max(np.abs(rc.compressed.joint_angles_deg - rs.compressed.joint_angles_deg)) < 0.1
    assert sum(rc.relaxed.reactions_N.values()) == pytest.approx(rc.relaxed.mass_kg * P.gravity_m_s2, rel=1e-8)


# --------------------------------------------------------------------------------------------- bad input
def test_bad_inputs_name_the_argument():
    P = et.preset("optimal")
    with pytest.raises(st.StaticsError, match=r"face = \(0, 1, 7\)"):
        st.get_solver("lumped", "support", (0, 1, 7))
    with pytest.raises(st.StaticsError, match="bc = 'floor'"):
        st.get_solver("lumped", "floor")
    with pytest.raises(st.StaticsError, match="motor_torque_limit_Nm"):
        st.solve_equilibrium(P, 80.0, fidelity="lumped")
    closed = icosahedron().closed_faces()[0]
    with pytest.raises(st.StaticsError, match="closed face"):
        st.formfind(P, fidelity="lumped", face=closed)
    with pytest.raises(st.StaticsError, match="torque has 4 entries"):
        st.solve_equilibrium(P, [1.0, 2.0, 3.0, 4.0], fidelity="lumped")
    r = st.formfind(P, 0.0, fidelity="lumped", face=closed)  # relaxed only on a closed face is fine
    assert r.compressed is None and r.theta_deg is None and r.relaxed.status == "converged"


def test_cli_formfind_json(tmp_path, capsys):
    from el_tensegrity.cli import main

    path = tmp_path / "ff.json"
    assert main(["formfind", "--fidelity", "lumped", "--json", str(path)]) == 0
    d = json.loads(path.read_text())
    for k in ("status", "joint_angles_deg", "com_height_m", "theta_deg", "joint_clearance_m", "U_J",
              "h_estimate_m", "energies_J", "cable_lengths_m", "cable_tensions_N", "cable_slack", "certificate"):
        assert k in d
    assert d["status"] == "converged"
    mass = d["compressed"]["mass_kg"]
    assert d["h_estimate_m"] == pytest.approx(d["U_J"] * math.sin(math.radians(d["theta_deg"])) / (mass * 9.81),
                                              rel=1e-12)
    assert len(d["joint_angles_deg"]["relaxed"]) == 6 and len(d["cable_slack"]["compressed"]) == 24
    assert main(["formfind", "--fidelity", "lumped", "--face", "0,1"]) == 2
    assert "--face" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------- failed results
def test_collapsed_result_reports_no_stored_energy_or_jump_height(tmp_path, capsys):
    """κ = 10: at 50 N·m the jumping joints reach the lower limit (collapsed); the energies of that state
    describe no design, so U, W and h are not reported (NaN on the result, None in the summary and JSON,
    'n/a (collapsed)' on the terminal); the state differences stay available in U_terms_J."""
    from el_tensegrity.cli import main
    from el_tensegrity.params import save_toml

    P = et.preset("optimal").replace(joint_stiffness_Nm_per_rad=10.0)
    r = st.formfind(P, fidelity="lumped")
    assert r.status == "collapsed" and not r.valid
    assert math.isnan(r.U_J) and math.isnan(r.h_estimate_m) and math.isnan(r.motor_work_J)
    s = r.summary()
    assert s["valid"] is False and s["U_J"] is None and s["h_estimate_m"] is None and s["motor_work_J"] is None
    assert r.U_terms_J["torsion"] > 0 and s["dE_torsion_J"] == r.U_terms_J["torsion"]
    d = r.to_dict()
    assert d["valid"] is False and d["U_J"] is None and d["h_estimate_m"] is None
    # a valid result keeps its figures, and they are the stored-energy formula's
    ok = st.formfind(et.preset("optimal"), fidelity="lumped")
    assert ok.valid and ok.summary()["valid"] and ok.summary()["U_J"] == ok.U_J > 0
    assert ok.U_J == pytest.approx(ok.U_terms_J["torsion"] + ok.U_terms_J["cable"], rel=1e-12)
    # the CLI says so, and exits 1 (the physics said no)
    path = tmp_path / "k10.toml"
    save_toml(P, path)
    capsys.readouterr()
    assert main(["formfind", "--params", str(path), "--fidelity", "lumped"]) == 1
    out = capsys.readouterr().out
    assert "U = n/a (collapsed)" in out and "h = U sin(theta) / (m g) = n/a (collapsed)" in out
    assert "overall status: collapsed" in out


def test_relaxed_only_result_of_a_collapsed_structure_is_invalid_too():
    r = st.formfind(et.preset("optimal").replace(joint_stiffness_Nm_per_rad=3.0), 0.0, fidelity="lumped")
    assert r.compressed is None and r.relaxed.status == "collapsed"
    assert not r.valid and math.isnan(r.U_J) and r.summary()["h_estimate_m"] is None


def test_cli_formfind_prints_the_topologys_leg_labels(capsys):
    from el_tensegrity.cli import main

    assert main(["formfind", "--fidelity", "lumped"]) == 0
    out = capsys.readouterr().out
    assert "jumping pair legs 1-7 and 6-12" in out
    assert out.count("1-7: ") == 2 and "6-12: " in out and "4-10: " in out
    d = st.formfind(et.preset("optimal"), fidelity="lumped").to_dict()
    assert d["jumping_leg_labels"] == ["1-7", "6-12"]
    assert d["leg_labels"] == ["1-7", "2-8", "3-9", "4-10", "5-11", "6-12"]
