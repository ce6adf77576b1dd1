"""simulate(): power balance with everything active, actuation tables, failure reporting, events, scenarios."""

import warnings

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.model import DISSIPATION_TERMS, build_model
from el_tensegrity.sim import (PiecewiseLinear, PowerBalanceWarning, SimulationError, SimulationResult,
                               piecewise_constant, simulate)


@pytest.fixture(scope="module")
def leg_prism():
    """One jointed leg with ground: joint spring/damping, motor, ground contact and friction; small and fast.
    (Cable and roll damping are exercised with everything else by the slow standard-jump test.)"""
    from el_tensegrity.fixtures import single_leg

    return build_model(single_leg(0.25), "jointed", ground=True)


def test_piecewise_linear_values_and_jumps():
    pl = PiecewiseLinear([0.0, 1.0, 2.0, 2.0], np.array([[0.0], [10.0], [10.0], [0.0]]))
    assert pl(0.5)[0] == pytest.approx(5.0)
    assert pl(2.0, "left")[0] == 10.0 and pl(2.0, "right")[0] == 0.0
    assert pl(-1.0)[0] == 0.0 and pl(5.0)[0] == 0.0
    zoh = piecewise_constant([0.0, 1.0], [[1.0], [3.0]])
    assert zoh(0.99)[0] == 1.0 and zoh(1.0)[0] == 3.0
    with pytest.raises(ValueError, match="non-decreasing"):
        PiecewiseLinear([1.0, 0.0], [[0.0], [1.0]])


def test_power_balance_with_damping_contact_friction_and_motors(leg_prism, optimal):
    m = leg_prism
    pv = m.parameters(optimal.replace(attached_mass_kg=0.2))
    q0 = m.reference_configuration(pv, height=0.01)
    v0 = np.tile([0.3, 0.1, 0.0], m.n_nodes)  # sliding on landing: friction active
    act = PiecewiseLinear([0.0, 0.1, 0.2, 0.2], np.array([[0.0], [3.0], [3.0], [0.0]]))
    r = simulate(m, pv, np.r_[q0, v0], act, (0.0, 0.3), mode="interpreted", rtol=1e-9, atol=1e-12)
    for k in ("joint_damping", "ground_damping", "friction"):
        assert r.dissipated[k][-1] > 1e-4 * r.energy_scale, k  # every mechanism really active
    assert np.all(np.diff(r.dissipated_total) >= -1e-12)  # dissipation is non-negative
    assert np.abs(r.motor_work[-1]).sum() > 1e-3
    assert r.power_balance_relative <= 1e-6
    assert set(r.dissipated) == set(DISSIPATION_TERMS)
    # dense output fields exist with the right shapes
    N = r.t.size
    assert r.q.shape == (N, m.nq) and r.lam.shape == (N, m.n_constraints)
    assert r.cable_tension.shape == (N, m.topology.n_cables) and r.normal_force.shape == (N, m.n_nodes)
    assert r.joint_angles.shape == (N, 1) and r.com.shape == (N, 3)


def test_power_balance_warning_is_loud(leg_prism, optimal):
    m = leg_prism
    pv = m.parameters(optimal)
    q0 = m.reference_configuration(pv, height=0.01)
    with pytest.warns(PowerBalanceWarning, match="POWER BALANCE"):
        simulate(m, pv, np.r_[q0, np.zeros(m.nq)], None, (0.0, 0.1), mode="interpreted", rtol=1e-2, atol=1e-2,
                 power_tol=1e-12)


def test_controller_callable_matches_equivalent_table(leg_prism, optimal):
    m = leg_prism
    pv = m.parameters(optimal)
    q0 = m.reference_configuration(pv, height=0.0)
    x0 = np.r_[q0, np.zeros(m.nq)]
    ctrl = lambda t, q, v: np.array([1.0]) * (t >= 0.02)  # noqa: E731
    r1 = simulate(m, pv, x0, ctrl, (0.0, 0.04), mode="interpreted", control_dt=0.01, rtol=1e-9, atol=1e-12)
    r2 = simulate(m, pv, x0, piecewise_constant([0.0, 0.02], [[0.0], [1.0]]), (0.0, 0.04),
                  mode="interpreted", rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(r1.x[-1] - r2.x[-1])) < 1e-7


def test_failed_integration_raises_with_time_reason_and_state(leg_prism, optimal):
    m = leg_prism
    pv = m.parameters(optimal)
    q0 = m.reference_configuration(pv, height=0.01)
    with pytest.raises(SimulationError) as ei:
        simulate(m, pv, np.r_[q0, np.zeros(m.nq)], None, (0.0, 0.5), mode="interpreted", max_num_steps=20)
    e = ei.value
    assert 0 < e.t_fail <= 0.5 and "IDA" in e.reason
    assert e.x_last.shape == (m.nx,) and np.all(np.isfinite(e.x_last))
    assert "t =" in str(e)


def test_bad_inputs_name_the_parameter(leg_prism, optimal):
    m = leg_prism
    pv = m.parameters(optimal)
    x0 = np.r_[m.reference_configuration(pv), np.zeros(m.nq)]
    with pytest.raises(ValueError, match="t_span"):
        simulate(m, pv, x0, None, (1.0, 0.0))
    with pytest.raises(ValueError, match="rtol"):
        simulate(m, pv, x0, None, (0.0, 1.0), rtol=-1)
    with pytest.raises(ValueError, match="stop_at"):
        simulate(m, pv, x0, None, (0.0, 1.0), stop_at="landing")
    with pytest.raises(ValueError, match="x0"):
        simulate(m, pv, x0[:-1], None, (0.0, 1.0))
    with pytest.raises(ValueError, match="motors"):
        simulate(m, pv, x0, PiecewiseLinear([0.0], [[1.0, 2.0, 3.0]]), (0.0, 1.0))


def test_stop_at_touch_down(optimal):
    from el_tensegrity.fixtures import single_bar

    m = build_model(single_bar(0.3), "jointed", ground=True)
    pv = m.parameters(optimal)
    x0 = np.r_[0.0, 0, 0.02, 0.3, 0, 0.02, np.zeros(6)]
    t_fall = np.sqrt(2 * 0.02 / optimal.gravity_m_s2)
    kw = dict(mode="interpreted", stop_at="touch-down", rtol=1e-9, atol=1e-12)
    r = simulate(m, pv, x0, None, (0.0, 1.0), event_location="reintegrate", **kw)
    assert r.t[-1] == pytest.approx(t_fall, rel=1e-4)
    assert [e["kind"] for e in r.events] == ["touch-down"]
    # the final state is integrated to the stop time, not interpolated: the balance holds there too
    assert r.power_balance_relative < 1e-6
    # on the cubic Hermite between the 1 ms outputs the touch-down is within O(h² Δa) of it: the right output
    # already feels the contact deceleration (measured 15 µs early); the default re-integrates contact events
    h = simulate(m, pv, x0, None, (0.0, 1.0), event_location="hermite", **kw)
    assert [e["kind"] for e in h.events] == ["touch-down"]
    assert abs(h.t[-1] - t_fall) < 50e-6
    d = simulate(m, pv, x0, None, (0.0, 1.0), **kw)
    assert d.t[-1] == pytest.approx(r.t[-1], abs=1e-9)


# ---------------------------------------------------------------------------------------------- the robot
@pytest.fixture(scope="module")
def robot_ground():
    return build_model(et.icosahedron(), "jointed", ground=True)


@pytest.mark.slow
def test_standard_jump_event_order_and_power_balance(robot_ground, optimal):
    from el_tensegrity.scenarios import standard_jump

    res, m = standard_jump(robot_ground, optimal)
    kinds = [e["kind"] for e in res.events]
    assert kinds[:3] == ["take-off", "apex", "touch-down"]
    assert res.event("take-off")["t"] > 1.5  # after release
    assert m["apex_rise_m"] > 0.05 and m["flight_time_s"] > 0.1 and m["clearance_m"] > 0
    # the default accuracy keeps the balance inside simulate's 1e-4 check (measured 4.2e-5) and it
    # tightens with the tolerances (legacy, rtol 1e-6: measured 4e-7)
    assert m["power_balance_relative"] < 1e-4
    _, leg = standard_jump(robot_ground, optimal, accuracy="legacy")
    assert leg["power_balance_relative"] < 1e-5


@pytest.mark.slow
def test_optimal_robot_dropped_from_2cm_settles_with_every_cable_taut(robot_ground, optimal):
    from el_tensegrity.scenarios import settle

    res, m = settle(robot_ground, optimal, drop_height=0.02, duration=3.0)
    assert m["cables_taut"] == m["n_cables"] == 24
    assert set(m["contact_nodes"]) == {0, 2, 5}  # resting on the face it was dropped on
    assert res.event("touch-down") is not None
    # the remaining motion is a lightly damped rocking on the face (~5 Hz in KE): its envelope decays in
    # every 0.5 s window and the COM moves by < 4 mm in the last one (a full stop takes ~10 s)
    env = [res.energy["kinetic"][(res.t >= a) & (res.t <= a + 0.5)].max() for a in (1.0, 1.5, 2.0, 2.5)]
    assert all(e1 < e0 for e0, e1 in zip(env[:-1], env[1:])), env
    last = res.t >= 2.5
    assert np.ptp(res.com[last, 2]) < 4e-3
    assert env[-1] < 0.05 * float(res.energy["gravity"][0] - res.energy["gravity"][-1])


# ---------------------------------------------------------------------------------------------- NumPy oracle
@pytest.mark.parametrize("radius", [None, 0.04])
def test_numpy_reference_agrees_with_casadi_accelerations(robot_ground, optimal, radius):
    """The hand-written NumPy model (complex-step angle gradients) and the AD model agree to 1e-9.

    ``radius = 0.04`` m makes many half-bar cylinders overlap, so member contact is exercised too."""
    from el_tensegrity.fixtures import perturbed_state
    from el_tensegrity.numpy_reference import NumpyRobot

    m = robot_ground
    pv = m.parameters(optimal, overrides=None if radius is None else {"bar_radius": radius})
    nr = NumpyRobot(m, pv)
    for seed in range(3):
        q, v = perturbed_state(m, pv, seed=seed, scale=2e-3, speed=0.4)
        q = q - np.array([0.0, 0.0, q[2::3].min() + 1e-3] * m.n_nodes)  # lowest node 1 mm in the ground
        u = np.array([5.0, -3.0, 0.0, 2.0, 0.0, 1.0])
        a_ca = m["dynamics"](q, v, u, pv)[0].full().ravel()
        a_np = nr.acceleration(q, v, u)
        assert np.max(np.abs(a_ca - a_np)) <= 1e-9 * max(1.0, np.max(np.abs(a_ca)))
    if radius is not None:
        assert np.min(m["member_contact"](q, v, pv)[0].full()) < 2 * radius


@pytest.mark.slow
def test_standard_jump_apex_insensitive_to_contact_stiffness(robot_ground, optimal):
    """Doubling/halving either contact stiffness changes the standard-jump apex by < 2 %.

    At the default k_g = 4e6 N/m^1.5, inside the converged regime found by the study in docs/simulation.md
    (at the former default 5e5 the ground was too soft: +4.4 % / −3.2 %)."""
    from el_tensegrity.scenarios import contact_sensitivity

    assert optimal.ground_stiffness == 4.0e6
    rows = contact_sensitivity(robot_ground, optimal)
    assert len(rows) == 5
    for r in rows:
        assert abs(r["apex_change_rel"]) < 0.02, r


@pytest.mark.slow
def test_compiled_and_interpreted_simulations_agree(robot_ground, optimal):
    """The same 0.1 s of the standard-jump ramp through the compiled library and the SX interpreter."""
    from el_tensegrity.scenarios import jump_actuation, rest_state

    m = robot_ground
    pv = m.parameters(optimal)
    x0 = rest_state(m, pv)
    act, _ = jump_actuation(m, p=pv)
    kw = dict(rtol=1e-10, atol=1e-12, detect_events=False)
    rc = simulate(m, pv, x0, act, (0.0, 0.1), mode="compiled", **kw)
    ri = simulate(m, pv, x0, act, (0.0, 0.1), mode="interpreted", **kw)
    assert np.max(np.abs(rc.x - ri.x)) < 1e-8 * max(1.0, np.max(np.abs(ri.x)))
    assert rc.power_balance_relative < 1e-7


# ---------------------------------------------------------------------------------------------- guards and events
def test_guard_functions_values(leg_prism, optimal):
    from el_tensegrity.sim import EVENTS, GUARDS, guard_functions

    m = leg_prism
    pv = m.parameters(optimal)
    q = m.reference_configuration(pv, height=0.01)
    v = np.tile([0.1, 0.0, 0.8], m.n_nodes)
    x = np.r_[q, v]
    G = guard_functions(m)
    assert sorted(G) == sorted(GUARDS)
    for name, fn in G.items():
        assert fn.name() == name and fn.name_in() == ["x", "p"]
    com, vcom, _ = (o.full().ravel() for o in m["com"](q, v, pv))
    assert np.allclose(G["node_heights"](x, pv).full().ravel(), q[2::3])
    assert float(G["lowest_node_height"](x, pv)) == pytest.approx(q[2::3].min())
    assert float(G["com_height"](x, pv)) == pytest.approx(com[2])
    assert float(G["com_vertical_velocity"](x, pv)) == pytest.approx(0.8)
    g = optimal.gravity_m_s2
    assert float(G["ballistic_apex"](x, pv)) == pytest.approx(com[2] + 0.8 ** 2 / (2 * g))
    assert float(G["ballistic_apex"](np.r_[q, -v], pv)) == pytest.approx(com[2])  # falling: the apex is behind
    assert [e.kind for e in EVENTS] == ["take-off", "apex", "touch-down"]
    assert {e.guard for e in EVENTS} <= set(GUARDS) and {e.direction for e in EVENTS} == {-1, 1}


def test_body_launched_in_the_air_reports_its_apex_and_landing(optimal):
    """A bar thrown upward from 2 cm: no take-off (it never touched), then the apex at t = v/g, height
    z0 + v²/(2g), then the touch-down — the analytic free flight."""
    from el_tensegrity.fixtures import single_bar

    m = build_model(single_bar(0.3), "jointed", ground=True)
    pv = m.parameters(optimal)
    z0, vz, g = 0.02, 0.5, optimal.gravity_m_s2
    x0 = np.r_[0.0, 0, z0, 0.3, 0, z0, 0, 0, vz, 0, 0, vz]
    t_td = (vz + np.sqrt(vz ** 2 + 2 * g * z0)) / g
    for loc, td_tol in (("hermite", 2e-5), ("auto", 1e-6), ("reintegrate", 1e-6)):
        r = simulate(m, pv, x0, None, (0.0, 0.3), mode="interpreted", rtol=1e-10, atol=1e-12, stop_at="touch-down",
                     event_location=loc)
        assert [e["kind"] for e in r.events] == ["apex", "touch-down"]
        ap = r.event("apex")
        # in flight the COM moves on a parabola: its Hermite interpolant is exact
        assert ap["t"] == pytest.approx(vz / g, rel=1e-6)
        assert ap["com_z"] == pytest.approx(z0 + vz ** 2 / (2 * g), rel=1e-9)
        # the touch-down interval ends in contact: the Hermite location is O(h² Δa) early (measured 1.6 µs)
        assert abs(r.event("touch-down")["t"] - t_td) < td_tol, loc


def test_failed_run_carries_the_result_up_to_the_last_good_state(optimal):
    """A bar dropped from 1 cm with too few steps allowed: the free fall passes, the impact chunk fails;
    ``partial`` is the run from t = 0 to the last good state, with its power balance."""
    from el_tensegrity.fixtures import single_bar

    m = build_model(single_bar(0.3), "jointed", ground=True)
    pv = m.parameters(optimal)
    x0 = np.r_[0.0, 0, 0.01, 0.3, 0, 0.01, np.zeros(6)]
    with pytest.raises(SimulationError) as ei:
        simulate(m, pv, x0, None, (0.0, 0.2), mode="interpreted", max_chunk=0.02, max_num_steps=40,
                 accuracy="legacy")
    e = ei.value
    part = e.partial
    assert isinstance(part, SimulationResult)
    assert part.t[0] == 0.0 and part.t[-1] == pytest.approx(e.t_last) and e.t_last < e.t_fail
    assert part.t[-1] > 0.03  # several chunks of free fall made it
    assert np.array_equal(part.x[-1], e.x_last) and np.all(np.isfinite(part.x))
    assert part.power_balance_relative < 1e-4
    assert part.com.shape == (part.t.size, 3)


# ---------------------------------------------------------------------------------------------- accuracy evidence
@pytest.mark.slow
def test_standard_jump_apex_converges_as_rtol_is_tightened(robot_ground, optimal):
    """rtol 1e-5 → 1e-6 → 1e-7 → 1e-8 (atol = 1e-3 rtol) from one rest state: the successive apex changes
    shrink and the last is below 0.1 % (measured: 1.9e-6, 1.7e-7, 6.9e-8 relative)."""
    from el_tensegrity.scenarios import rest_state, standard_jump

    m = robot_ground
    pv = m.parameters(optimal)
    x0 = rest_state(m, pv)
    apex = [standard_jump(m, pv, rtol=r, atol=1e-3 * r, x0=x0)[1]["apex_com_height_m"]
            for r in (1e-5, 1e-6, 1e-7, 1e-8)]
    d = np.abs(np.diff(apex))
    assert np.all(d[1:] < d[:-1]), apex
    assert d[-1] < 1e-3 * apex[-1], apex


@pytest.mark.slow
def test_default_accuracy_agrees_with_the_tight_reference_on_the_standard_jump(robot_ground, optimal):
    """The fast default (rtol 1e-5, atol 1e-7 m / 1e-5 m/s / 1e-5 J, structured Jacobian, events located
    "auto") and the reference preset (rtol 1e-9, atol 1e-12) from one rest state: apex, clearance and flight
    time within 0.5 % (measured: apex −2.6e-5, see docs/performance.md), and the fast run takes fewer
    than half the steps."""
    from el_tensegrity.scenarios import rest_state, standard_jump

    m = robot_ground
    pv = m.parameters(optimal)
    x0 = rest_state(m, pv)
    fast = standard_jump(m, pv, x0=x0)[1]
    ref = standard_jump(m, pv, x0=x0, accuracy="reference")[1]
    assert fast["took_off"] and fast["landed"] and ref["took_off"] and ref["landed"]
    for k in ("apex_com_height_m", "clearance_m", "flight_time_s"):
        assert fast[k] == pytest.approx(ref[k], rel=5e-3), (k, fast[k], ref[k])
    assert fast["n_steps"] < 0.5 * ref["n_steps"]


@pytest.mark.slow
def test_apex_event_is_the_ballistic_apex_of_the_take_off_state(robot_ground, optimal):
    """After take-off only gravity acts on the COM, so the located apex (cubic Hermite of the COM height on
    the event sub-grid) must equal z + vz²/(2g) of the located take-off state.  Tolerance 2e-9 m at rtol
    1e-6 (the legacy preset): the take-off state is interpolated linearly on a 15.6 µs sub-grid (COM height
    error ≤ g h²/8 = 3e-10 m); measured 4.6e-10 m (4.2e-10 m at rtol 1e-9).  At the default accuracy the
    integrator's own error in flight dominates (Newton iterates converged to the velocity atol 1e-5 m/s;
    measured 7.4e-9 m): bound 1e-7 m."""
    from el_tensegrity.scenarios import rest_state, standard_jump
    from el_tensegrity.sim import guard

    m = robot_ground
    pv = m.parameters(optimal)
    for accuracy, tol in (("default", 1e-7), ("legacy", 2e-9)):
        res, _ = standard_jump(m, pv, x0=rest_state(m, pv), stop_at="apex", accuracy=accuracy)
        to, ap = res.event("take-off"), res.event("apex")
        z_ballistic = float(guard(m, "ballistic_apex")(to["x"], pv))
        assert abs(ap["com_z"] - z_ballistic) < tol, accuracy
    # and the apex time is the take-off time plus vz/g
    assert ap["t"] == pytest.approx(to["t"] + to["com_vz"] / optimal.gravity_m_s2, abs=1e-6)
    assert res.t[-1] == pytest.approx(ap["t"])  # stop_at="apex" stops there


@pytest.mark.slow
def test_simulated_rest_state_agrees_with_contact_form_finding(robot_ground, optimal):
    """rest_state (2 s of settling, dynamics) and formfind(bc="contact") (statics, IPOPT + Newton polish)
    find the same shape: after removing the horizontal rigid motion (any horizontal placement and yaw is an
    equilibrium; each method fixes it differently) the COM agrees within 0.5 mm and every joint angle within
    0.1° (measured 0.06 mm and 0.016°: the settled state still creeps at ≲ 1 cm/s on the regularised
    friction)."""
    from el_tensegrity.scenarios import rest_state
    from el_tensegrity.statics import formfind

    m = robot_ground
    pv = m.parameters(optimal)
    x = rest_state(m, pv, method="settle")
    eq = formfind(optimal, bc="contact").relaxed
    assert eq.ok
    A, B = x[:m.nq].reshape(-1, 3), eq.q.reshape(-1, 3).copy()
    # least-squares yaw + horizontal translation taking the static shape onto the simulated one (Kabsch, 2-D)
    ca_, cb = A[:, :2].mean(axis=0), B[:, :2].mean(axis=0)
    U, _, Vt = np.linalg.svd((B[:, :2] - cb).T @ (A[:, :2] - ca_))
    R = Vt.T @ np.diag([1.0, np.linalg.det(Vt.T @ U.T)]) @ U.T
    B[:, :2] = (B[:, :2] - cb) @ R.T + ca_
    com_sim = m["com"](x[:m.nq], x[m.nq:], pv)[0].full().ravel()
    com_ff = m["com"](B.ravel(), x[m.nq:], pv)[0].full().ravel()
    assert np.abs(com_sim - com_ff).max() < 0.5e-3, (com_sim - com_ff)
    alpha_sim = np.degrees(m["joint_angles"](x[:m.nq], pv).full().ravel())
    assert np.abs(alpha_sim - eq.joint_angles_deg).max() < 0.1


@pytest.mark.slow
def test_push_off_agrees_with_solve_ivp_on_the_numpy_oracle(robot_ground, optimal):
    """The first 4 ms of the push-off from the static compressed state (release: node speeds up to 32 m/s)
    through compiled IDAS and through scipy's LSODA on the independent NumPy model, both at rtol 1e-8 /
    atol 1e-11 (LSODA takes ~15 s for it; the whole 40 ms push-off is compared in benchmarks/bench_sim.py).
    Measured against an rtol-1e-10 IDAS reference, each is within 3e-10 m and 1.3e-6 m/s; asserted: 10×
    their sum."""
    from scipy.integrate import solve_ivp

    from el_tensegrity.numpy_reference import NumpyRobot
    from el_tensegrity.sim import guard
    from el_tensegrity.statics import formfind

    m = robot_ground
    pv = m.parameters(optimal)
    x0 = np.r_[formfind(optimal, bc="contact").compressed.q, np.zeros(m.nq)]
    span = (0.0, 0.004)
    ours = simulate(m, pv, x0, None, span, rtol=1e-8, atol=1e-11, detect_events=False, project=False).x[-1]
    sol = solve_ivp(NumpyRobot(m, pv).rhs, span, x0, method="LSODA", rtol=1e-8, atol=1e-11, args=(np.zeros(m.nu),))
    assert sol.success, sol.message
    ref = sol.y[:, -1]
    nq = m.nq
    assert np.abs(ours[nq:]).max() > 10.0  # the release is violent: a real test of both integrators
    assert np.abs(ours[:nq] - ref[:nq]).max() < 5e-9
    assert np.abs(ours[nq:] - ref[nq:]).max() < 2e-5
    for name, tol in (("com_height", 1e-10), ("com_vertical_velocity", 1e-7)):
        g = guard(m, name)
        assert abs(float(g(ours, pv)) - float(g(ref, pv))) < tol, name
