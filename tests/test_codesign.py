"""Co-design: the design map, the mass model, the equilibrium sensitivities and the apex gradient w.r.t. the
design (IDAS forward sensitivities + implicit-function theorem) against central finite differences."""

import math

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.codesign import (BATTERY_MASS_KG, DESIGN_VARIABLES, MOTOR_MASS_KG, DesignSpace,
                                    JumpEvaluator)


@pytest.fixture(scope="module")
def model():
    return et.build_model(fidelity="jointed", ground=True)


@pytest.fixture(scope="module")
def space(model):
    return DesignSpace(model)


def test_symbolic_design_map_equals_the_validated_params_path(space):
    """p(d) written with CasADi (the path the gradients take) equals Params → model.parameters, entry by
    entry, at the base design and at random designs inside the bounds."""
    f = space.p_function()
    rng = np.random.default_rng(3)
    for d in [space.x0] + [space.lower + rng.random(space.n) * (space.upper - space.lower) for _ in range(5)]:
        try:
            p_valid = space.to_p(d)
        except et.ParameterError:  # a random corner can break a cross rule (offset < half-bar): not this test
            continue
        np.testing.assert_allclose(np.asarray(f(d)).ravel(), p_valid, rtol=1e-14, atol=1e-15)
    # the base design is table 2.2 exactly
    np.testing.assert_array_equal(space.to_p(space.x0), space.model.parameters(et.preset("optimal")))


def test_total_mass_follows_leg_length_and_lighter_motors(space):
    P = et.preset("optimal")
    d = space.x0.copy()
    assert space.total_mass_kg(d) == pytest.approx(P.total_mass_kg(), rel=1e-12)  # 3.9766 kg, table 2.2
    i_l, i_phi = space.names.index("leg_length"), space.names.index("other_motor_fraction")
    d[i_l], d[i_phi] = 0.40, 0.5
    bar = P.bar_density_kg_m3 * math.pi * P.bar_radius_m ** 2 * 0.40
    expected = 6 * bar + 2 * P.attached_mass_kg + 4 * (BATTERY_MASS_KG + 0.5 * MOTOR_MASS_KG)
    assert space.total_mass_kg(d) == pytest.approx(expected, rel=1e-12)
    assert space.other_motor_torque_limit_Nm(d) == pytest.approx(0.5 * P.motor_torque_limit_Nm)
    assert BATTERY_MASS_KG + MOTOR_MASS_KG == pytest.approx(P.attached_mass_kg)


def test_design_variable_out_of_bounds_names_it(space):
    d = space.x0.copy()
    d[space.names.index("prestrain")] = 0.7
    with pytest.raises(ValueError, match=r"prestrain = 0.7 .*\[0.05, 0.4\]"):
        space.to_p(d)
    with pytest.raises(ValueError, match="not allowed"):
        DesignSpace(space.model, names=("kappa", ))
    for v in DESIGN_VARIABLES.values():  # every variable says where its bounds come from
        assert v.lower < v.upper and len(v.bounds_source) > 20


def test_equilibrium_sensitivity_matches_finite_differences_of_the_statics(space):
    """dq/dz of the compressed equilibrium by the implicit-function theorem on the KKT system vs central
    differences of converged static solves (residual ~1e-12 N, so h = 1e-4 relative is clean)."""
    ev = JumpEvaluator(space)
    d0, tau = space.x0, 40.0
    rel, comp = ev.equilibria(d0, tau)
    assert comp.status == "converged"
    dq = ev.equilibrium_sensitivity(comp, d0, tau, True)
    for name in ("kappa_pair", "prestrain", "leg_length"):
        i = space.names.index(name)
        h = 1e-4 * (space.upper[i] - space.lower[i])
        dp, dm = d0.copy(), d0.copy()
        dp[i] += h
        dm[i] -= h
        qp, qm = ev.equilibria(dp, tau)[1].q, ev.equilibria(dm, tau)[1].q
        fd = (qp - qm) / (2 * h)
        assert np.max(np.abs(dq[:, i] - fd)) <= 1e-4 * np.max(np.abs(fd)), name
    h = 0.01
    fd = (ev.equilibria(d0, tau + h)[1].q - ev.equilibria(d0, tau - h)[1].q) / (2 * h)
    assert np.max(np.abs(dq[:, -1] - fd)) <= 1e-4 * np.max(np.abs(fd))


@pytest.mark.slow
def test_apex_gradient_wrt_design_matches_central_differences(space):
    """The apex rise after a release from the static compressed state (ramp-and-release), table 2.2 at
    τ_p = 45 N·m: every component of the exact gradient (IDAS forward sensitivities through p(d) and x0(d))
    vs central differences at rtol 1e-8.  Measured: agreement to ≤ 1e-3 of each component (mass_position
    needs h = 5e-4: its second derivative is large)."""
    ev = JumpEvaluator(space, rtol=1e-8, atol=1e-11, robust_checks=False)  # the gradient, not the gates
    d0, tau = space.x0.copy(), 45.0
    e = ev.evaluate(d0, tau, gradient=True)
    g = e.rise_grad
    hs = {"kappa_pair": 0.5, "kappa_other": 0.5, "cable_stiffness": 20.0, "prestrain": 0.002,
          "mass_position": 0.0005, "leg_length": 0.002, "other_motor_fraction": 0.01}
    for i, n in enumerate(space.names):
        h = hs[n]
        dp, dm = d0.copy(), d0.copy()
        dp[i] += h
        dm[i] -= h
        if dp[i] > space.upper[i]:  # one-sided box (φ = 1 is the upper bound): shift the stencil inside
            dp[i], dm[i], d_mid = d0[i], d0[i] - 2 * h, d0[i] - h
            mid = d0.copy()
            mid[i] = d_mid
            g_i = ev.evaluate(mid, tau, gradient=True).rise_grad[i]
        else:
            g_i = g[i]
        fd = (ev.evaluate(dp, tau, gradient=False).rise_m - ev.evaluate(dm, tau, gradient=False).rise_m) / (2 * h)
        assert g_i == pytest.approx(fd, rel=3e-3, abs=1e-6), n
    fd = (ev.evaluate(d0, tau + 0.5, gradient=False).rise_m - ev.evaluate(d0, tau - 0.5, gradient=False).rise_m)
    assert g[-1] == pytest.approx(fd, rel=3e-3)


def test_design_round_trips_through_a_toml_parameter_file(space, tmp_path):
    """The saved design (per-leg κ and lighter motors included) gives the same runtime vector and mass."""
    d = space.x0.copy()
    for name, v in (("kappa_pair", 42.0), ("kappa_other", 70.0), ("other_motor_fraction", 0.6),
                    ("mass_position", 0.3), ("leg_length", 0.33)):
        d[space.names.index(name)] = v
    P = space.save_toml(d, tmp_path / "design.toml")
    Q = et.load_toml(tmp_path / "design.toml")
    np.testing.assert_array_equal(space.model.parameters(Q), space.to_p(d))
    assert Q.total_mass_kg() == pytest.approx(space.total_mass_kg(d), rel=1e-12)
    kappa = space.model.layout.unpack(space.to_p(d))["joint_stiffness"]
    assert sorted(np.nonzero(kappa == 42.0)[0]) == list(space.pair) and np.sum(kappa == 70.0) == 4
    assert P.pair_joint_stiffness_Nm_per_rad == 42.0


def test_cli_codesign_rejects_an_unknown_design_variable(capsys):
    from el_tensegrity.cli import main

    assert main(["codesign", "--vars", "kappa_pair,stiffness", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "stiffness" in err and "kappa_pair" in err and "not allowed" in err


@pytest.mark.slow
def test_small_simultaneous_codesign_improves_the_jump_and_stays_feasible(model):
    """Three variables (κ of the jumping pair, δ, mass position) and τ_p from table 2.2, 6 SLSQP iterations:
    the rise grows, every constraint group and every gating check (certificate, statics, contact
    robustness of the release) hold at the result."""
    from el_tensegrity.codesign import check, gates, simultaneous
    from el_tensegrity.codesign.constraints import gates_ok

    ev = JumpEvaluator(DesignSpace(model, ("kappa_pair", "prestrain", "mass_position")))
    r = simultaneous(ev, max_iter=6, progress=False)
    assert r.rise_m > r.start_rise_m + 0.02
    assert all(g["ok"] for g in check(r.evaluation).values())
    assert gates(r.evaluation)["certificate"]["ok"] and "contact_robust" in gates(r.evaluation)
    assert gates_ok(r.evaluation)


def test_ocp_inner_gradient_is_forward_through_the_envelope_clip(space):
    """:meth:`OCPInner.value_gradient_wrt_par` along a seed (here dp/d(mass_position): the six attached_offset
    entries) at a profile that the motor envelope clips during the first knot interval (z = (0.8, 0, 0) on
    table 2.2: a 40 N·m brake at the release, clipped to P_max/|α̇| as the joints open) against central
    differences of J at fixed z.  Measured: −0.26531 against −0.26504 (h = 1e-3), 1e-3 apart; along the
    same seed the forward sensitivities stay within 1e-3 of the differences for z₁ from 0.5 to 0.95.  The
    reverse mode CasADi picks for ``jacobian`` of the scalar (the IDAS adjoint) is erratic across the clip:
    −0.32093 here (21 % off; −0.27948, 5.4 % off, as ``jacobian(Lagrangian, par) @ seed`` in this function),
    −0.3056 at z₁ = 0.5, −0.2612 at 0.87, −0.2747 at 0.95 (and at z₁ = 0.8708 it does not converge with the
    tolerance: −0.27827, −0.26924, −0.26139 at rtol 1e-5, 1e-7, 1e-9 against −0.26543 by differences), so a
    1 % tolerance — 10× the differences' own error at this h — fails on it (checked)."""
    import casadi as ca

    from el_tensegrity.codesign.solve import OCPInner
    from el_tensegrity.ocp.problem import JumpOCP

    sp = DesignSpace(space.model, ("mass_position",))
    ocp = JumpOCP(space.model, sp.to_params(sp.x0), phase="release", knots=3)
    dsym = ca.SX.sym("d", 1)
    dp = ca.Function("dp", [dsym], [ca.jacobian(sp.p_expr(dsym), dsym)])(sp.x0).full().ravel()
    seed = np.r_[np.zeros(ocp.nx + 3), dp]
    z = np.array([0.8, 0.0, 0.0])
    Jv, g = OCPInner.value_gradient_wrt_par(ocp, z, seed[:, None])
    zs, pars, J, _, _ = ocp.single_shooting_graph()
    f = ca.Function("J", [zs, pars], [J])
    h = 1e-3
    fd = (float(f(z, ocp.par + h * seed)) - float(f(z, ocp.par - h * seed))) / (2 * h)
    assert float(Jv.ravel()[0]) == pytest.approx(float(f(z, ocp.par)), rel=1e-12)
    assert abs(fd) > 0.2  # the direction moves the jump
    assert float(g[0, 0]) == pytest.approx(fd, rel=1e-2)


@pytest.mark.slow
def test_ocp_inner_gradient_matches_central_differences_of_the_ocp_optimum(space):
    """The OCP (release phase, envelope on, 3 knots) as the inner problem at table 2.2, solved to convergence:
    its envelope-theorem gradient (∂L/∂par of the OCP's graph by forward sensitivities along dpar/dd, chained
    with this module's equilibrium sensitivities and p_expr) matches central differences of the re-optimised
    OCP value J*(d ± h e_i) in every component (κ_pair, δ, mass_position).

    Measured (docs/co_design.md, "The inner problem"): analytic (−0.020097, 0.524528, −0.280138) against
    re-optimised differences (−0.020103, 0.524553, −0.280378), within 8.5e-4 relative.  The tolerance, 2e-3,
    is set by the differences' own convergence: at fixed z, mass_position's move from −0.27944 (h = 4e-3) to
    −0.28012 (h = 1e-3), a large second derivative whose h² fit leaves ≈ 6e-4 relative at this h = 2e-3;
    δ's move by 1e-4 (h = 2e-3 to 5e-4), κ_pair's by 3e-4 (h = 0.35 to 0.1); the re-optimisation (SLSQP to
    tol 1e-10) adds its objective error / 2h.  The former reverse-mode (IDAS adjoint) gradient was −0.2929 in
    mass_position, 4.6 % off: this test fails on it.  The value: the OCP's plain release (z = 0) is the
    evaluator's release to 1e-5, and the optimum (a brief brake in the first 8 ms) is at least as high."""
    import casadi as ca

    from el_tensegrity.codesign import MotorEnvelope
    from el_tensegrity.codesign.solve import OCPInner
    from el_tensegrity.ocp import best_jump
    from el_tensegrity.sim import IntegratorOptions

    names = ("kappa_pair", "prestrain", "mass_position")
    ev = JumpEvaluator(DesignSpace(space.model, names), robust_checks=False)
    d = ev.space.x0
    # differences of an OCP re-optimised to tol 1e-10 need its integration tighter than the OCP's default
    # rtol 1e-4 (there SLSQP's last steps drown in the objective's integration noise: it "ended at 0.246225
    # below iterate 13"); rtol 1e-5 is the accuracy the figures above were measured at
    kw = dict(phase="release", knots=3, max_iter=30, tol=1e-10, options=IntegratorOptions(rtol=1e-5, atol=1e-7))
    inner = OCPInner(**kw)
    e, z = inner(ev, d, MotorEnvelope(), None)
    assert inner.last.solver["success"], inner.last.solver["status"]
    ocp = inner.last.ocp
    zs, pars, J, _, _ = ocp.single_shooting_graph()
    J0 = float(ca.Function("J", [zs, pars], [J])(np.zeros(z.size), ocp.par))
    plain = e.info["plain_release_rise_m"]
    assert J0 == pytest.approx(plain, rel=1e-5)  # the same push-off, two implementations
    assert e.rise_m >= J0 - 1e-9
    for i, h in ((0, 0.35), (1, 2e-3), (2, 2e-3)):
        vals = []
        for sgn in (1, -1):
            dd = d.copy()
            dd[i] += sgn * h
            r = best_jump(space.model, ev.space.to_params(dd), z0=z, verify=False, progress=False, **kw)
            assert not r.constraints.get("failed"), (names[i], sgn, r.constraints)
            vals.append(r.objective)
        fd = (vals[0] - vals[1]) / (2 * h)
        assert e.rise_grad[i] == pytest.approx(fd, rel=2e-3), names[i]


@pytest.mark.slow
def test_design_and_profile_nlp_gradient_and_a_short_run(space):
    """The design and the OCP's torque knots in one NLP (:func:`design_and_profile`).  At table 2.2 the OCP's
    parameters built from the design evaluation's equilibria are exactly the OCP's own (the same contact form
    finding); the plain release (z = 0) is the design evaluation's push-off (two implementations); the
    gradient w.r.t. ``[d; z]`` (one IDAS run, n_z + n_d forward directions, the IFT through the statics)
    matches central differences along a design and a knot direction; a short run from table 2.2 ends
    feasible in every design group and every OCP group, higher than it started."""
    from el_tensegrity.codesign import design_and_profile
    from el_tensegrity.codesign.design_profile import DesignProfileProblem
    from el_tensegrity.ocp import JumpOCP
    from el_tensegrity.sim import IntegratorOptions

    names = ("kappa_pair", "prestrain", "mass_position")
    ev = JumpEvaluator(DesignSpace(space.model, names), robust_checks=False)
    d = ev.space.x0
    # the differences need the integration tighter than the OCP's default rtol 1e-4
    ocp = JumpOCP(space.model, ev.space.to_params(d), phase="release", knots=3,
                  options=IntegratorOptions(rtol=1e-6, atol=1e-8))
    prob = DesignProfileProblem(ev, ocp, progress=False)
    e0 = prob.evaluate(np.r_[d, np.zeros(3)])
    np.testing.assert_allclose(e0.info["par"], ocp.par, rtol=0, atol=1e-12)
    assert e0.rise_m == pytest.approx(e0.info["plain_release_rise_m"], rel=1e-5)
    w = np.r_[d, 0.2, 0.6, 0.0]  # a brake at the release (winding actuator, envelope on)
    grad = prob.evaluate(w).jac["rise_m"].ravel()
    for i, h in ((1, 2e-3), (4, 1e-3)):  # prestrain; the second knot
        vals = []
        for sgn in (1, -1):
            ww = w.copy()
            ww[i] += sgn * h
            vals.append(prob.evaluate(ww).rise_m)
        fd = (vals[0] - vals[1]) / (2 * h)
        assert abs(fd) > 1e-2 and grad[i] == pytest.approx(fd, rel=5e-3), (i, grad[i], fd)
    r = design_and_profile(ev, max_iter=3, progress=False)
    assert r.method == "design+profile" and r.profile_z.shape == (3,) and r.tau_peak_Nm == 50.0
    assert r.start_rise_m == pytest.approx(e0.info["plain_release_rise_m"], rel=1e-3)
    assert r.rise_m > r.start_rise_m + 0.02, (r.rise_m, r.start_rise_m, r.message)
    s = r.summary()
    failed = [k for k, v in s["constraints"].items() if k in ("prestress_relaxed", "prestress_compressed",
                                                                "clearance_relaxed", "clearance_compressed",
                                                                "joint_limits") and not v["ok"]]
    assert not failed and "feasible" in r.message and "INFEASIBLE" not in r.message, (failed, r.message)
    g, _, lo, hi, labels = DesignProfileProblem(ev, ocp, progress=False).stack(r.evaluation)
    assert any(lab.startswith("ocp:") for lab in labels)
    assert np.all(g >= lo - 1e-4) and np.all(g <= hi + 1e-4)


# ------------------------------------------------------------------------------------------------ robustness
def test_rests_on_face_check_on_table22_rest_states(model):
    """The "rests on a face" check (the decision-and-actuation controller's static rule) on table 2.2: the
    formfound rest state on the open start face and on a closed face is at rest on exactly that face, of
    the right kind; the same state lifted 1 cm (no foot on the ground) or with one node moving at 0.5 m/s
    is not; over a trajectory the controller's dwell applies (a run that ends still moving is not at rest,
    and one static for ≥ 0.3 s after the release is, with the time its static stretch began)."""
    from types import SimpleNamespace

    from el_tensegrity.codesign.verify import landing_face, rest_after_landing
    from el_tensegrity.scenarios.jumps import rest_state

    topo = model.topology
    p = model.parameters(et.preset("optimal"))
    for face, kind in ((topo.default_face, "open"), (topo.closed_faces()[0], "closed")):
        x = rest_state(model, p, face)
        lf = landing_face(model, x, p)
        assert lf["ok"] and lf["kind"] == kind and set(lf["face"]) == set(face), (face, lf)
        up = x.copy()
        up[2:model.nq:3] += 0.01
        assert not landing_face(model, up, p)["ok"] and not landing_face(model, up, p)["on_ground"]
        mv = x.copy()
        mv[model.nq + 3 * face[0]] = 0.5  # one foot sliding at 0.5 m/s > 0.2 m/s
        assert not landing_face(model, mv, p)["ok"]
    x = rest_state(model, p, topo.default_face)
    t = np.linspace(0.0, 1.0, 101)
    X = np.tile(x, (t.size, 1))
    r = rest_after_landing(model, p, SimpleNamespace(t=t, x=X), 0.2)
    assert r["ok"] and r["at_rest"] and r["rest_after_release_s"] == pytest.approx(0.01)
    X[-5:, model.nq + 2] = 0.5  # moving again at the end
    assert not rest_after_landing(model, p, SimpleNamespace(t=t, x=X), 0.2)["ok"]
    X[-5:, model.nq + 2] = 0.0
    X[:-20, model.nq + 2] = 0.5  # static only for the last 0.19 s: shorter than the 0.3 s dwell
    assert not rest_after_landing(model, p, SimpleNamespace(t=t, x=X), 0.2)["at_rest"]


def test_a_failed_robustness_gate_makes_a_design_infeasible():
    """The contact-robustness gate counts in the acceptance: a contact change above 5 % fails ``gates_ok``
    and raises the violation the optimiser sees; a hold shorter than the settling needs is reported only."""
    from el_tensegrity.codesign.constraints import MAX_CONTACT_CHANGE, gates, gates_ok
    from el_tensegrity.codesign.evaluate import Evaluation
    from el_tensegrity.codesign.solve import FEAS_TOL, _with_gates

    info = {"stable": True, "prestressed": True, "certificate_relaxed": 1.0, "certificate_compressed": 1.0,
            "relaxed_status": "converged", "compressed_status": "converged",
            "robustness": {"max_contact_change": 0.01, "hold_needed_s": 2.6, "protocol_hold_s": 3.0,
                           "settling": {"sigma_min_per_s": 0.35}}}
    e = Evaluation(z=np.zeros(2), rise_m=1.0, outputs={}, jac=None, relaxed=None, compressed=None, T_s=0.03,
                   info=info)
    assert gates_ok(e) and _with_gates(e, 0.0, "-") == (0.0, "-")
    info["robustness"]["max_contact_change"] = MAX_CONTACT_CHANGE * 1.6  # the 8 % of the 1 s-hold protocol
    assert not gates(e)["contact_robust"]["ok"] and not gates_ok(e)
    v, worst = _with_gates(e, 0.0, "-")
    assert v > FEAS_TOL and "contact_robust" in worst
    info["robustness"].update(max_contact_change=0.01, hold_needed_s=3.5)
    assert not gates(e)["settles_in_hold"]["ok"] and gates_ok(e)  # reported, not gating
    del info["robustness"]  # an evaluator without robust_checks: only the certificate and the statics
    assert set(gates(e)) == {"certificate", "statics_status"} and gates_ok(e)


def test_settling_modes_predict_the_decay_of_the_held_robot(model):
    """The least-damped mode of the linearised held robot (``settling_modes``) against the nonlinear
    simulation: table 2.2 held at τ = 50 N·m from its static compressed state, started with a small
    perturbation along that mode (node speeds ≤ 10 µm/s, inside the friction's linear range); the mode's
    coordinate ``c(t) = wᴴ δx(t)`` (left eigenvector) decays by ``exp(−σ t)`` over 1 s."""
    import scipy.linalg as sla

    from el_tensegrity.codesign.verify import _A_CACHE, settling_modes
    from el_tensegrity.control.actuation import PiecewiseLinear
    from el_tensegrity.sim import simulate

    space = DesignSpace(model)
    ev = JumpEvaluator(space, robust_checks=False)
    _, comp = ev.equilibria(space.x0, 50.0)
    p = space.to_p(space.x0)
    u = np.zeros(model.nu)
    u[list(space.pair)] = 50.0
    st = settling_modes(model, p, comp.q, u)
    sigma = st["sigma_min_per_s"]
    assert 0 < sigma < 20.0 and st["modes"][0][0] > 0.5  # a slow, oscillatory mode (not the stabilisation)
    x_eq = np.r_[comp.q, np.zeros(model.nq)]
    A = _A_CACHE[id(model)](x_eq, u, p).full()
    w, vl, vr = sla.eig(A, left=True, right=True)
    k = int(np.argmin(np.abs(w - complex(-sigma, 2 * np.pi * st["modes"][0][0]))))
    dx = np.real(vr[:, k])
    dx *= 1e-5 / np.max(np.abs(dx[model.nq:]))
    T = 1.0
    act = PiecewiseLinear([0.0, T], np.tile(u, (2, 1)))
    res = simulate(model, p, x_eq + dx, act, (0.0, T), rtol=1e-10, atol=1e-14, dt_out=1e-2, project=False)
    c = (vl[:, k].conj() @ (res.x - x_eq).T)
    ratio = abs(c[-1]) / abs(c[0])
    assert ratio == pytest.approx(math.exp(-sigma * T), rel=0.03), (ratio, math.exp(-sigma * T), st)
