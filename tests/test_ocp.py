"""The jump OCP (el_tensegrity.ocp): actuator envelope, profile layout, gradient, a small solve verified by
re-simulation, labelled infeasibility; the whole-jump and multiple-shooting checks are slow tests."""

import math

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.control.profile_io import TorqueProfile, load_profile, save_profile
from el_tensegrity.ocp import (Actuator, JumpOCP, JumpProfile, best_jump, single_shooting, solve_nlp,
                               violation_report)
from el_tensegrity.ocp.actuators import envelope_rows, envelope_violation, torque_bound_violation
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


def test_envelope_rows_agree_with_the_exact_check():
    import casadi as ca

    ts, w0, pm = 100.0, 4.0, 150.0
    rng = np.random.default_rng(1)
    # |τ| ≤ τ_stall (the rows also imply it when braking; every motor has τ_max ≤ τ_stall)
    tau, om = rng.uniform(-99, 99, 400), rng.uniform(-8, 8, 400)
    rows = envelope_rows(ca.DM(tau), ca.DM(-om), ts, w0, pm)
    line = np.asarray(rows["motor_speed_line"][0]).ravel()
    power = np.asarray(rows["motor_power"][0]).ravel()
    for k in range(tau.size):
        ev = envelope_violation([tau[k]], [om[k]], ts, w0, pm)
        assert (line[k] <= 1e-12) == (ev["speed_line_Nm"] == 0.0)
        assert (abs(power[k]) <= 1.0) == (ev["power_W"] == 0.0)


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
    # the OCP integrates at rtol 1e-5: sensitivities and differences agree to ~1 % there
    # (the slow test repeats this at rtol 1e-8, where they agree far more closely)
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
    # the envelope is constrained at the optimiser's samples; between them the dense output may exceed it by
    # the curvature of α̇ over a sample interval only
    vals = model.layout.unpack(r.ocp.p)
    assert s["speed_line_Nm"] < 0.02 * float(vals["motor_stall_torque"][0])
    assert s["power_W"] < 0.05 * float(vals["motor_power_limit"][0])
    assert v["power_balance_relative"] < 1e-6


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="multiple shooting now leaves its start (rtol 1e-7 stage integrators) but "
                   "after 15 SLSQP iterations its continuity rows are at 2e-5, above the report's 1e-5, so the start "
                   "is kept; its IPOPT iterates reach 0.2999 against 0.2895 (profiles re-simulated): docs/ocp.md")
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

    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        r = best_jump(model, params, ocp=release_ocp, starts=3, seed=3, executor=ex, max_iter=4, verify=False,
                      progress=False)
    # every start is reported; a random start whose integration fails (an extreme profile) says why
    assert len(r.starts) == 3 and all(math.isfinite(s["objective"]) or s["error"] for s in r.starts)
    assert math.isfinite(r.starts[0]["objective"]) and r.starts[0]["feasible"]
    assert r.objective == max(s["objective"] for s in r.starts if s.get("feasible"))


def test_multistart_refuses_a_thread_pool(model, params, release_ocp):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as ex, pytest.raises(ValueError, match="ThreadPoolExecutor is not supported"):
        best_jump(model, params, ocp=release_ocp, starts=2, seed=3, executor=ex, max_iter=1, verify=False,
                  progress=False)
