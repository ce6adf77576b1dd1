"""The jump OCP (el_tensegrity.ocp): actuator envelope, profile layout, gradient, a small solve verified by
re-simulation, labelled infeasibility; the whole-jump and multiple-shooting checks are slow tests."""

import math

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.control.profile_io import TorqueProfile, load_profile, save_profile
from el_tensegrity.ocp import (Actuator, JumpOCP, JumpProfile, best_jump, single_shooting, solve_nlp,
                               violation_report)
from el_tensegrity.ocp.actuators import applied_torque, envelope_violation, torque_bound_violation
from el_tensegrity.ocp.constraints import ConstraintSet
from el_tensegrity.ocp.transcription import multiple_shooting


# ---------------------------------------------------------------------------------------------- no model
def test_envelope_check_on_the_torque_speed_line():
    ts, w0, pm = 100.0, 4.0, 150.0
    # closing at s = 2 rad/s (α̇ = −2): the line allows 50 N·m, the power bound 75 N·m
    ok = envelope_violation([49.9], [-2.0], ts, w0, pm)
    bad = envelope_violation([60.0], [-2.0], ts, w0, pm)
    assert ok["speed_line_Nm"] == 0.0 and ok["power_W"] == 0.0
    assert bad["speed_line_Nm"] == pytest.approx(10.0)
    # above ω₀ no driving torque is allowed: the excess is the torque itself
    fast = envelope_violation([1e-3, 2.0], [-9.0, -9.0], ts, w0, pm)
    assert fast["speed_line_Nm"] == pytest.approx(2.0)
    # braking (torque closes, joint opens fast): no speed line, but the power bound
    brake = envelope_violation([10.0], [20.0], ts, w0, pm)
    assert brake["speed_line_Nm"] == 0.0 and brake["power_W"] == pytest.approx(50.0)
    assert brake["max_braking_power_W"] == pytest.approx(200.0)


def test_applied_torque_is_the_command_clipped_to_the_envelope():
    ts, w0, pm = 100.0, 4.0, 150.0
    rng = np.random.default_rng(1)
    u, om = rng.uniform(-120, 120, 2000), rng.uniform(-12, 12, 2000)
    tau = applied_torque(u, om, ts, w0, pm)
    # the applied torque never leaves the envelope, has the command's sign and is never larger
    for k in range(u.size):
        ev = envelope_violation([tau[k]], [om[k]], ts, w0, pm)
        assert ev["speed_line_Nm"] <= 1e-12 and ev["power_W"] <= 1e-9, (u[k], om[k], tau[k], ev)
    assert np.all(tau * u >= 0) and np.all(np.abs(tau) <= np.abs(u))
    # inside the envelope (with a margin for the power term's ε) it is the command itself, exactly
    inside = np.array([envelope_violation([x], [w], ts * 0.999, w0 * 0.999, pm * 0.999)["speed_line_Nm"] == 0
                       and envelope_violation([x], [w], ts * 0.999, w0 * 0.999, pm * 0.999)["power_W"] == 0
                       and abs(x) <= ts * 0.999 for x, w in zip(u, om)])
    assert inside.sum() > 100 and np.array_equal(tau[inside], u[inside])
    # outside it the motor delivers its limit: the line (driving) or the power bound, whichever is lower
    s = -om
    line = ts * np.maximum(1 - np.where(u * s > 0, np.abs(s), 0.0) / w0, 0.0)
    limit = np.minimum(line, pm / np.sqrt(s ** 2 + 1e-6))
    out = np.abs(u) > limit
    assert out.sum() > 100
    np.testing.assert_allclose(np.abs(tau[out]), limit[out], rtol=1e-12, atol=1e-12)
    # a zero command applies nothing at any speed
    assert np.all(applied_torque(np.zeros(5), [-50.0, -3.0, 0.0, 3.0, 50.0], ts, w0, pm) == 0.0)



def test_actuator_bounds_and_bad_input():
    assert Actuator("winding").torque_bounds(50) == (0.0, 50.0)
    assert Actuator("bidirectional", "ideal").torque_bounds(50) == (-50.0, 50.0)
    assert torque_bound_violation([-1.0, 20.0], Actuator("winding"), 50.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="actuator = 'pushing'"):
        Actuator("pushing")
    with pytest.raises(ValueError, match="motor = 'magic'"):
        Actuator("winding", "magic")


def test_profile_layout_is_dense_at_the_release():
    pr = JumpProfile("whole", knots=7)
    wind, push = [s for s in pr.stages if s.phase == "wind_up"], [s for s in pr.stages if s.phase == "push_off"]
    assert sum(s.intervals for s in wind) == 6 and sum(s.intervals for s in push) == 6
    # the last wind-up stage (0.4 T_w) and the first push-off stage (8 ms) are the densest per second
    assert wind[-1].intervals / wind[-1].duration > wind[0].intervals / wind[0].duration
    assert push[0].intervals / push[0].duration > push[-1].intervals / push[-1].duration
    kt = pr.knot_times(1.0)
    assert kt["wind_up"][0] == 0 and kt["wind_up"][-1] == pytest.approx(1.0)
    assert kt["push_off"][0] == pytest.approx(1.0) and kt["push_off"][-1] == pytest.approx(1.05)
    z = pr.ramp_and_release(0.5, 40.0, 2.0, 50.0)
    B = np.zeros((6, 1))
    B[[1, 4], 0] = 1.0
    tab = pr.table(z, 2.0, 50.0, B)
    assert tab(0.25)[1] == pytest.approx(20.0) and tab(0.5, side="left")[4] == pytest.approx(40.0)
    assert tab(0.5, side="right")[1] == 0.0 and tab(0.52)[0] == 0.0
    with pytest.raises(ValueError, match="knots = 2"):
        JumpProfile("whole", knots=2)


def test_constraint_groups_report_the_failing_one():
    import casadi as ca

    cs = ConstraintSet()
    x = ca.MX.sym("x", 2)
    cs.add("a", x[0], 0.0, 1.0)
    cs.add("b", x[1], -np.inf, 0.0, "m")
    rep = violation_report(cs.merged(), np.array([0.5, 0.3]))
    assert rep["failed"] == ["b"] and rep["groups"]["b"]["max_violation"] == pytest.approx(0.3)


def test_profile_file_round_trip(tmp_path):
    prof = TorqueProfile([0.0, 0.5, 0.5, 0.55], np.array([[0, 0], [50, 50], [0, 0], [3, 3.0]]),
                         ["leg 1-7", "leg 2-8"], {"state": "rest", "face": [0, 2, 5]},
                         metrics={"predicted": {"apex_rise_m": 0.3}})
    path = tmp_path / "p.json"
    save_profile(path, prof)
    back = load_profile(path)
    np.testing.assert_array_equal(back.t_s, prof.t_s)
    np.testing.assert_array_equal(back.torque_Nm, prof.torque_Nm)
    assert back.metrics["predicted"]["apex_rise_m"] == 0.3
    assert back.table()(0.5, side="left")[0] == 50.0 and back.table()(0.5)[0] == 0.0
    path.write_text(path.read_text().replace('"t_s"', '"time"'))
    with pytest.raises(ValueError, match="'t_s' is missing"):
        load_profile(path)


# ---------------------------------------------------------------------------------------------- with the model
@pytest.fixture(scope="module")
def model():
    return et.build_model(ground=True)


@pytest.fixture(scope="module")
def params():
    return et.preset("optimal")


@pytest.fixture(scope="module")
def release_ocp(model, params):
    """The small problem: push-off of the release jump, 3 knots, bidirectional ideal motor."""
    return JumpOCP(model, params, phase="release", actuator="bidirectional", motor="ideal", knots=3)


def test_envelope_model_is_the_ideal_model_driven_by_the_applied_torque(model, params):
    """The envelope in the dynamics: the model with ``motor_envelope=True`` driven by a command ``u`` is the
    ideal-source model driven by the clipped torque ``applied_torque(u, α̇)`` — ẋ and every power — and its
    structured Jacobian's element sum is its own right-hand side."""
    from el_tensegrity.model.structure import check, structure

    env = et.build_model(ground=True, motor_envelope=True)
    assert env.key() != model.key() and "motor_envelope" not in model.key()
    p = model.parameters(params)
    vals = model.layout.unpack(p)
    rng = np.random.default_rng(4)
    x = np.r_[np.asarray(model.reference_configuration(p)).ravel(), rng.normal(0.0, 3.0, model.nq)]
    import casadi as ca

    q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
    alpha_rate = ca.Function("ar", [q, v], [ca.jtimes(model["joint_angles"](q, p), q, v)])
    om = alpha_rate(x[:model.nq], x[model.nq:]).full().ravel()
    assert np.max(np.abs(om)) > 5.0  # fast enough that the envelope binds
    clipped = 0
    for u in (np.zeros(model.nu), np.full(model.nu, 40.0), rng.uniform(-50, 50, model.nu)):
        tau = applied_torque(u, om, float(vals["motor_stall_torque"][0]), float(vals["motor_no_load_speed"][0]),
                             float(vals["motor_power_limit"][0]))
        clipped += int(np.sum(tau != u))
        a_env, P_env = (o.full().ravel() for o in env["ode_power"](x, u, p))
        a_id, P_id = (o.full().ravel() for o in model["ode_power"](x, tau, p))
        np.testing.assert_allclose(a_env, a_id, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(P_env, P_id, rtol=1e-12, atol=1e-9)
    assert clipped >= 6
    assert check(env, structure(env), x, np.full(model.nu, 40.0), p) < 1e-9


def test_envelope_holds_at_every_step_of_the_dense_resimulation(model, params):
    """A command far outside the envelope (30 N·m braking a joint that opens at ~300 rad/s — 9 kW — then
    30 N·m pushing it open, which a motor above its no-load speed cannot drive at all), re-simulated at rtol
    1e-9 with output every 0.1 ms: the applied torque respects |τ| ≤ τ_stall (1 − |ω|/ω₀) while driving and
    |τ ω| ≤ P_max at every sample; the simulator's motor-work quadrature — the integral over every integrator
    step of the model's motor power — never rises faster than P_max between two samples; it equals the work of
    the applied torque on the samples (not that of the command), and the power balance holds."""
    from el_tensegrity.ocp.verify import _sample_checks, resimulate

    ocp = JumpOCP(model, params, phase="release", actuator="bidirectional", motor="envelope", knots=3)
    assert ocp.model.motor_envelope and not model.motor_envelope
    z = np.array([0.6, -0.6, 0.6])
    res, m, _ = resimulate(ocp, z, rtol=1e-9, dt_out=1e-4, after=0.0)
    s = _sample_checks(ocp, res)
    vals = model.layout.unpack(ocp.p)
    p_max = float(vals["motor_power_limit"][0])
    assert s["samples"] > 400 and s["envelope_in_dynamics"]
    assert s["max_command_excess_Nm"] > 20.0  # the envelope is active: it removes most of the command
    assert s["speed_line_Nm"] <= 1e-9 and s["power_W"] <= 1e-6, s
    assert s["max_braking_power_W"] > 0.9 * p_max  # the motor brakes at its power limit
    # between samples: the quadrature of the model's motor power over every integrator step
    dW = np.diff(np.asarray(res.motor_work, float)[:, list(ocp.pair)], axis=0) / np.diff(res.t)[:, None]
    assert np.max(np.abs(dW)) <= p_max * (1 + 1e-6), np.max(np.abs(dW))
    # the work is the applied torque's: the trapezoidal rule on the samples against the quadrature (the rule's
    # error is O(dt²): 1.1 % at 0.1 ms, 5e-4 at 20 µs, 2e-5 at 5 µs — measured — so 10 µs output here)
    fine = _sample_checks(ocp, resimulate(ocp, z, rtol=1e-9, dt_out=1e-5, after=0.0)[0])
    assert fine["motor_work_J"] == pytest.approx(s["motor_work_J"], rel=1e-9)
    assert fine["motor_work_J"] == pytest.approx(fine["motor_work_from_applied_torque_J"], rel=1e-3)
    cmd = np.asarray(res.u, float)[:, list(ocp.pair)]
    rate = ocp._probe.map(res.x.shape[0])(res.x.T, ocp.p)[1].full()[list(ocp.pair), :].T
    w_cmd = np.sum(0.5 * (-(cmd * rate)[1:] - (cmd * rate)[:-1]) * np.diff(res.t)[:, None])
    assert abs(w_cmd - s["motor_work_J"]) > 10 * abs(s["motor_work_J"]) + 1.0  # the command's would be far off
    assert res.power_balance_relative < 1e-6


def test_gradient_matches_central_differences(release_ocp):
    tr = single_shooting(release_ocp)
    z = np.array([0.4, -0.3, 0.2])
    f = lambda v: float(tr.nlp.fg(v, release_ocp.par).full()[0, 0])  # noqa: E731
    _, J = tr.nlp.jac(z, release_ocp.par)
    g = J.full()[0]
    d = np.array([-0.1, 0.7, 0.6])
    d /= np.linalg.norm(d)
    h = 1e-3
    fd = (f(z + h * d) - f(z - h * d)) / (2 * h)
    # the OCP integrates at rtol 1e-4 (DEFAULT_OCP_OPTIONS): sensitivities and differences agree to 1.2 % there
    # (0.26 % at the former rtol 1e-5; the difference is the noisier one: the analytic directional derivative is
    # within 1e-4 of the rtol-1e-8 one); the slow test repeats this at rtol 1e-8, where they agree far more closely
    assert abs(fd) > 0.5 * np.linalg.norm(g)  # a direction the objective changes along
    assert abs(g @ d - fd) <= 0.02 * abs(fd)


def test_multiple_shooting_jacobian_matches_central_differences(model, params):
    """The continuity rows (and every other row) of multiple shooting: sensitivities against differences, along
    a direction in the profile and one in the stage state, on a 2 ms push-off (two 1 ms stages)."""
    ocp = JumpOCP(model, params, phase="release", actuator="bidirectional", motor="ideal", knots=3,
                  push_off=(0.001, 0.001))
    tr = multiple_shooting(ocp)
    assert tr.options.tolerances == (1e-7, 1e-9)
    x = tr.initial_guess(np.array([0.5, -0.4, 0.3]))
    fg = lambda v: tr.nlp.fg(v, ocp.par).full().ravel()  # noqa: E731
    v0, J = (a.full() for a in tr.nlp.jac(x, ocp.par))
    cont = slice(1, 1 + ocp.nx)  # rows 1..nx: continuity of the one stage boundary
    assert np.abs(v0.ravel()[cont]).max() < 1e-12  # the initial guess is the simulated profile
    rng = np.random.default_rng(2)
    h = 1e-4
    for part in (slice(0, 3), slice(3, None)):
        d = np.zeros(tr.nlp.nx)
        d[part] = rng.standard_normal(d[part].size)
        d /= np.linalg.norm(d)
        fd = (fg(x + h * d) - fg(x - h * d)) / (2 * h)
        an = J @ d
        assert np.abs(fd[cont]).max() > 1e-2  # the direction moves the continuity rows
        np.testing.assert_allclose(an[cont], fd[cont], rtol=0, atol=1e-4 * np.abs(fd[cont]).max())
        # the objective and the smooth path rows too (not ``airborne``, the last row: a min over the nodes, whose
        # symmetric pair of stance nodes sits on its kink)
        np.testing.assert_allclose(an[:-1], fd[:-1], rtol=0, atol=1e-4 * np.abs(fd).max())


def test_multiple_shooting_iterates_are_projected_onto_their_profiles(model, params, release_ocp, monkeypatch):
    """An iterate of multiple shooting whose stage states miss continuity (here by 1e-3 scaled, as integration
    noise does at 1e-5) is projected onto its profile: the stage starts re-integrated in one piece, continuity
    zero, objective that of the profile; best_jump keeps that projection when it is the best feasible point."""
    import el_tensegrity.ocp.jump as jump
    from el_tensegrity.ocp.nlp import NLPSolution

    tr = multiple_shooting(release_ocp)
    fg = lambda v: tr.nlp.fg(v, release_ocp.par).full().ravel()  # noqa: E731
    cont = slice(1, 1 + release_ocp.nx * tr.n_stage_states)
    # single shooting's local optimum of this problem (docs/ocp.md), better than the plain release
    z = np.array([0.856, -0.176, -0.098])
    x = tr.initial_guess(z)
    x_noisy = x.copy()
    x_noisy[3:] += 1e-3 * np.random.default_rng(0).standard_normal(x.size - 3)
    v_noisy = fg(x_noisy)
    assert "continuity" in tr.nlp.report(v_noisy[1:])["failed"]
    (f, xp, label), = jump.projected_candidates(tr, [(x_noisy, "iterate 3"), (x, "iterate 4")])  # one profile
    assert label == "iterate 3, projected"
    np.testing.assert_array_equal(xp[:3], z)
    vp = fg(xp)
    assert np.abs(vp[cont]).max() < 1e-12 and not tr.nlp.report(vp[1:])["failed"]
    assert f == -vp[0] == -fg(x)[0]
    # the same profile in one piece by single shooting jumps as high (its own, looser integration tolerance)
    assert -float(single_shooting(release_ocp).nlp.fg(z, release_ocp.par).full()[0, 0]) == pytest.approx(f, rel=1e-3)

    def solver_ending_off_continuity(nlp, par, x0, **kw):
        return NLPSolution(x_noisy, float(v_noisy[0]), v_noisy[1:], True, "Solve_Succeeded (stubbed)", 1, 0.0,
                           "ipopt", history=[{"f": float(v_noisy[0]), "constraint_violation": 1e-3, "x": x_noisy}],
                           constraints=tr.nlp.report(v_noisy[1:]))

    monkeypatch.setattr(jump, "solve_nlp", solver_ending_off_continuity)
    monkeypatch.setattr(jump, "transcribe", lambda ocp, *a, **k: tr)
    r = best_jump(model, params, ocp=release_ocp, transcription="multiple", max_iter=1, verify=False,
                  progress=False)
    run = r.starts[0]
    assert run["feasible"] and run["projected"] and run["success"], run["status"]
    assert "the end point, projected" in run["status"] and "continuity" in run["status"]
    assert r.objective == pytest.approx(f) and r.objective > r.baseline["objective"] + 0.03
    np.testing.assert_array_equal(r.z, z)


def test_small_problem_beats_its_baseline_and_is_reproduced(model, params, release_ocp):
    r = best_jump(model, params, ocp=release_ocp, max_iter=2, stiffness_factors=(), progress=False)
    base = r.baseline["objective"]
    assert r.baseline["feasible"] and r.baseline_predicted["apex_rise_m"] == pytest.approx(base)
    assert r.objective > base + 0.005, (r.objective, base)
    v = r.verified
    assert abs(v["apex_error_rel"]) < 0.005
    assert v["samples"]["torque_bounds_Nm"] == 0.0
    assert v["power_balance_relative"] < 1e-6
    assert not r.constraints["failed"]
    prof = r.profile
    assert prof.start["state"] == "compressed" and prof.metrics["resimulated"]["apex_rise_m"] == pytest.approx(
        v["apex_rise_m"])
    assert prof.n_motors == model.nu


def test_impossible_clearance_names_its_group(model, params):
    ocp = JumpOCP(model, params, phase="release", knots=3, clearance=1.0)
    tr = single_shooting(ocp)
    fg = tr.nlp.fg(ocp.ramp_and_release(0.0), ocp.par).full().ravel()
    rep = tr.nlp.report(fg[1:])
    assert rep["failed"] == ["joint_clearance"]
    assert rep["groups"]["joint_clearance"]["max_violation"] > 0.5


def test_bad_problem_input_is_refused(model, params):
    with pytest.raises(ValueError, match="objective = 'speed'"):
        JumpOCP(model, params, phase="release", objective="speed")
    with pytest.raises(ValueError, match="needs a model with the ground"):
        JumpOCP(et.build_model(), params)
    with pytest.raises(ValueError, match="hold_torque = -5"):
        JumpOCP(model, params, phase="release", hold_torque=-5.0)


# ---------------------------------------------------------------------------------------------- slow
@pytest.mark.slow
def test_gradient_at_tight_tolerance(model, params):
    from el_tensegrity.sim import IntegratorOptions

    ocp = JumpOCP(model, params, phase="release", actuator="bidirectional", motor="ideal", knots=3,
                  options=IntegratorOptions(rtol=1e-8, atol=1e-10))
    tr = single_shooting(ocp)
    z = np.array([0.4, -0.3, 0.2])
    f = lambda v: float(tr.nlp.fg(v, ocp.par).full()[0, 0])  # noqa: E731
    g = tr.nlp.jac(z, ocp.par)[1].full()[0]
    h = 1e-4
    fd = np.array([(f(z + h * e) - f(z - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(g, fd, rtol=2e-3, atol=2e-3 * np.abs(fd).max())


@pytest.mark.slow
def test_infeasible_solve_reports_the_group(model, params):
    ocp = JumpOCP(model, params, phase="release", knots=3, clearance=1.0)
    tr = single_shooting(ocp)
    sol = solve_nlp(tr.nlp, ocp.par, ocp.ramp_and_release(0.0), max_iter=3, progress=False)
    assert not sol.success and "joint_clearance" in sol.constraints["failed"]


@pytest.mark.slow
def test_whole_jump_winding_envelope_verified(model, params):
    r = best_jump(model, params, phase="whole", knots=3, wind_up_bounds=(0.05, 0.5), max_iter=6, progress=False)
    assert r.objective >= r.baseline["objective"] - 1e-9
    v = r.verified
    assert abs(v["apex_error_rel"]) < 0.005
    for row in v["contact_stiffness"]:
        assert abs(row["change_rel"]) < 0.02, row
    s = v["samples"]
    assert s["torque_bounds_Nm"] == 0.0
    # the envelope is in the dynamics: the applied torque respects it at every sample of the dense output
    assert s["envelope_in_dynamics"] and s["speed_line_Nm"] <= 1e-9 and s["power_W"] <= 1e-6, s
    assert v["power_balance_relative"] < 1e-6


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="multiple shooting leaves its start (rtol 1e-7 stage integrators, iterates "
                   "projected onto their profiles) but converges in neither SLSQP's nor IPOPT's 15 iterations "
                   "(measured with IPOPT: best projected iterate 0.2829 m, 2.3 % below single shooting's 0.2895 m, "
                   "in another basin: single shooting from there climbs to >= 0.3068 m): docs/ocp.md")
def test_multiple_shooting_reaches_the_single_shooting_optimum(model, params, release_ocp):
    ss = best_jump(model, params, ocp=release_ocp, max_iter=15, verify=False, progress=False)
    ms = best_jump(model, params, ocp=release_ocp, transcription="multiple", max_iter=15, verify=False,
                   progress=False)
    assert ms.baseline["objective"] == pytest.approx(ss.baseline["objective"])
    assert ms.objective > ms.baseline["objective"] + 0.02  # it leaves its start
    assert ms.objective == pytest.approx(ss.objective, rel=0.02)
    # its profile integrated in one piece (single shooting: no continuity gap) jumps as high
    f_ss = -float(single_shooting(release_ocp).nlp.fg(ms.z, release_ocp.par).full()[0, 0])
    assert f_ss == pytest.approx(ms.objective, rel=1e-3)


@pytest.mark.slow
def test_multistart_through_an_executor(model, params, release_ocp):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # seed 1: both random starts integrate (serially 3.5-4.2 s each, measured) and one of them ends above the
    # plain release's start (0.2927 against 0.2838 m after 4 iterations), so the best-of selection is tested;
    # seed 3 has a start whose extreme profile grinds IDAS for ~300 s before failing (that path: the test below)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        r = best_jump(model, params, ocp=release_ocp, starts=3, seed=1, executor=ex, max_iter=4, verify=False,
                      progress=False)
    serial = best_jump(model, params, ocp=release_ocp, starts=3, seed=1, max_iter=4, verify=False, progress=False)
    assert len(r.starts) == 3 and all(s["feasible"] and math.isfinite(s["objective"]) for s in r.starts)
    # the pool's workers rebuild the problem from its spec: the same solves as in this process
    for a, b in zip(r.starts, serial.starts):
        assert a["objective"] == pytest.approx(b["objective"], rel=1e-9)
    assert r.objective == max(s["objective"] for s in r.starts)


def test_multistart_records_a_failed_start_and_keeps_the_others(model, params, release_ocp, monkeypatch):
    """A start whose solve raises (an IDAS failure on an extreme random profile) is recorded with its reason;
    the best of the others is the result (serial path, the solver of start 2 made to fail)."""
    import el_tensegrity.ocp.jump as jump

    real = jump.solve_nlp

    def failing(nlp, par, x0, *, label=None, **kw):
        if (label or "").startswith("start 2"):
            raise RuntimeError("Error in Function::call for 'jump_ss_release_jac': IDAS failed (stubbed)")
        return real(nlp, par, x0, label=label, **kw)

    monkeypatch.setattr(jump, "solve_nlp", failing)
    r = best_jump(model, params, ocp=release_ocp, starts=2, seed=1, max_iter=1, verify=False, progress=False)
    assert len(r.starts) == 2 and r.starts[1]["objective"] == -math.inf and not r.starts[1]["feasible"]
    assert "IDAS failed (stubbed)" in r.starts[1]["error"]
    assert r.starts[0]["feasible"] and r.objective == r.starts[0]["objective"]


def test_multistart_refuses_a_thread_pool(model, params, release_ocp):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as ex, pytest.raises(ValueError, match="ThreadPoolExecutor is not supported"):
        best_jump(model, params, ocp=release_ocp, starts=2, seed=3, executor=ex, max_iter=1, verify=False,
                  progress=False)


def test_envelope_profile_replays_on_the_envelope_model(tmp_path):
    """A saved optimum of the envelope motor is a *command* beyond the envelope (50 N·m braking a joint at
    ~300 rad/s): ``simulate --torque-profile`` replays it on the model with the envelope in its dynamics and
    reproduces the optimiser's apex and motor work (on the ideal model the same command would brake kilowatts)."""
    import json
    from pathlib import Path

    from el_tensegrity.cli import main

    src = Path(__file__).resolve().parents[1] / "ocp" / "results" / "release_winding_envelope_k5_s4.profile.json"
    prof = load_profile(src)
    assert prof.model["motor_envelope"] is True and max(map(max, prof.torque_Nm)) == pytest.approx(50.0)
    out = tmp_path / "replay.json"
    assert main(["simulate", "--torque-profile", str(src), "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    pred = prof.metrics["predicted"]
    assert rep["apex_rise_m"] == pytest.approx(pred["apex_rise_m"], rel=5e-3)
    assert rep["motor_work_J"] == pytest.approx(pred["motor_work_J"], rel=0.02)
