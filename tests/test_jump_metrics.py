"""Jump metrics (el_tensegrity.scenarios.metrics): the one-flight rule, the ballistic flight figures and the
energy budget — on analytic trajectories with known answers, and on a simulated construct (a 3-leg prism
thrown up from the ground while its legs release) whose feet tap the ground once before it flies."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from el_tensegrity.scenarios.metrics import (MIN_FLIGHT_S, airborne_phases, energy_budget, jump_metrics,
                                             select_flight)

G = 9.81


def dumbbell(v0=(0.3, -0.1, 1.5), t_bounce=(0.050, 0.053), t_to=0.060, bump=1e-4, dt=5e-4, t_end=0.6):
    """Two equal point masses 0.2 m apart on a vertical line (COM 0.1 m above the lower one): at rest on the
    ground, a 3 ms bounce of height ``bump``, back on the ground, then a ballistic flight from ``t_to``
    with COM velocity ``v0`` until the lower mass touches down, then at rest again.  Known answers:
    apex rise vz²/2g at t_to + vz/g, flight 2vz/g, clearance vz²/2g, landing distance |v_xy| 2vz/g."""
    t = np.arange(0.0, t_end + dt / 2, dt)
    v0 = np.asarray(v0, float)
    t_td = t_to + 2 * v0[2] / G
    com = np.tile([0.0, 0.0, 0.1], (t.size, 1))
    vel = np.zeros((t.size, 3))
    fl = (t > t_to) & (t < t_td)
    s = t[fl] - t_to
    com[fl] = np.array([0.0, 0.0, 0.1]) + v0 * s[:, None] - 0.5 * G * np.outer(s ** 2, [0, 0, 1])
    vel[fl] = v0 - G * np.outer(s, [0, 0, 1])
    after = t >= t_td
    com[after] = np.array([v0[0], v0[1], 0.0]) * 2 * v0[2] / G + [0, 0, 0.1]
    bo = (t > t_bounce[0]) & (t < t_bounce[1])
    com[bo, 2] += bump * np.sin(np.pi * (t[bo] - t_bounce[0]) / (t_bounce[1] - t_bounce[0]))
    q = np.zeros((t.size, 6))
    q[:, 0:3] = com - [0, 0, 0.1]
    q[:, 3:6] = com + [0, 0, 0.1]
    return SimpleNamespace(t=t, q=q, com=com, com_vel=vel, events=[]), t_td


def test_the_flight_not_the_bounce_gives_every_figure():
    """Issue 11's failure: a 3 ms bounce before the real flight.  The flight is the long phase and apex,
    clearance, flight time, distances and take-off velocity all belong to it; the bounce is listed."""
    v0 = np.array([0.3, -0.1, 1.5])
    traj, t_td = dumbbell(v0)
    m = jump_metrics(traj, gravity=G, mass_kg=1.0)
    assert m["took_off"] and m["min_flight_s"] == MIN_FLIGHT_S
    assert m["take_off_time_s"] == pytest.approx(0.060, abs=1e-12)  # a sample where the COM height is exact
    assert m["touch_down_time_s"] == pytest.approx(t_td, abs=5e-4)  # crossing interpolated between samples
    assert m["flight_time_s"] == pytest.approx(2 * v0[2] / G, abs=5e-4)
    h = v0[2] ** 2 / (2 * G)
    assert m["apex_rise_m"] == pytest.approx(h, rel=1e-12)  # ballistic: exact, not the sampled maximum
    assert m["apex_time_s"] == pytest.approx(0.060 + v0[2] / G, rel=1e-12)
    assert m["apex_reached"] and m["landed"]
    assert m["clearance_m"] == pytest.approx(h, abs=G * 5e-4 ** 2)  # the sampled maximum of the lowest point
    assert m["take_off_time_s"] < m["clearance_time_s"] < m["touch_down_time_s"]
    vh = math.hypot(v0[0], v0[1])
    assert m["distance_apex_m"] == pytest.approx(vh * v0[2] / G, rel=1e-12)
    assert m["distance_landing_m"] == pytest.approx(vh * 2 * v0[2] / G, abs=vh * 5e-4)  # touch-down ± dt
    assert m["heading_deg"] == pytest.approx(math.degrees(math.atan2(v0[1], v0[0])), abs=1e-9)
    assert m["take_off_velocity_m_s"] == pytest.approx(list(v0), abs=1e-12)
    assert m["take_off_angle_deg"] == pytest.approx(math.degrees(math.atan2(v0[2], vh)), rel=1e-12)
    (b,) = m["bounces"]
    assert b["kind"] == "bounce" and b["duration_s"] == pytest.approx(3e-3, abs=5e-4)
    assert b["clearance_m"] == pytest.approx(1e-4, rel=0.02) and m["hops"] == []


def test_min_flight_decides_what_counts_as_the_flight():
    """With a minimum flight time below the bounce, the bounce is the flight (first long-enough phase): the
    rule is the option, applied consistently — the apex is then the bounce's own highest point."""
    traj, _ = dumbbell()
    m = jump_metrics(traj, gravity=G, mass_kg=1.0, min_flight=0.002)
    assert m["flight_time_s"] == pytest.approx(3e-3, abs=5e-4)
    assert m["clearance_m"] == pytest.approx(1e-4, rel=0.02)
    assert m["apex_time_s"] <= m["touch_down_time_s"] and m["apex_rise_m"] < 2e-4
    assert [h["kind"] for h in m["hops"]] == ["hop"] and m["bounces"] == []
    with pytest.raises(ValueError, match="min_flight = -0.001 is not allowed"):
        jump_metrics(traj, gravity=G, mass_kg=1.0, min_flight=-0.001)
    with pytest.raises(ValueError, match="min_flight = nan"):
        select_flight(airborne_phases(traj), float("nan"))


def test_only_phases_after_the_release_are_searched():
    traj, _ = dumbbell()
    m = jump_metrics(traj, gravity=G, mass_kg=1.0, t_release=0.055)
    assert m["bounces"] == [] and m["take_off_time_s"] == pytest.approx(0.060)


def test_unfinished_flight_and_no_flight():
    v0 = (0.0, 0.0, 1.5)
    traj, _ = dumbbell(v0, t_end=0.1)  # ends while still rising (apex at 0.213 s)
    m = jump_metrics(traj, gravity=G, mass_kg=1.0)
    assert m["took_off"] and not m["landed"] and not m["apex_reached"]
    assert m["flight_time_s"] is None and m["distance_landing_m"] is None and m["heading_deg"] is None
    assert m["apex_rise_m"] == pytest.approx(1.5 ** 2 / (2 * G), rel=1e-12)  # predicted on the parabola
    assert m["take_off_heading_deg"] is None  # vertical: no direction
    rest, _ = dumbbell(v0, t_bounce=(0.0, 0.0), t_to=10.0, t_end=0.2)
    m = jump_metrics(rest, gravity=G, mass_kg=1.0)
    assert not m["took_off"] and m["flight_time_s"] == 0.0 and m["clearance_m"] == 0.0
    assert m["take_off_velocity_m_s"] is None and m["bounces"] == []


def test_located_events_set_the_phase_ends():
    traj, t_td = dumbbell()
    traj.events = [{"kind": "take-off", "t": 0.0601, "com_z": 0.1}, {"kind": "touch-down", "t": t_td, "com_z": 0.1}]
    ph = airborne_phases(traj)
    assert ph[-1].t_start == 0.0601 and ph[-1].t_end == t_td  # the events, not the sample interpolation


def test_energy_budget_is_the_power_balance_between_two_times():
    """W − ΔE − D at an interpolated time: an exact bookkeeping identity on the dense output (here built
    with a known residual of 1e-3 t J)."""
    t = np.linspace(0.0, 1.0, 11)
    W = np.c_[5.0 * t, 2.0 * t]  # two motors
    ke = 0.5 * t ** 2
    grav = 1.0 * t
    D = {"cable_damping": 2.0 * t, "friction": 4.0 * t - 0.5 * t ** 2 - 1e-3 * t}
    traj = SimpleNamespace(t=t, energy={"kinetic": ke, "gravity": grav, "total": ke + grav}, dissipated=D,
                           motor_work=W, com_vel=np.c_[t, 0 * t, 0 * t])
    b = energy_budget(traj, 0.55, mass_kg=0.5)
    assert b["motor_work_J"] == pytest.approx(7.0 * 0.55)
    assert b["delta_energy_J"]["kinetic_com"] == pytest.approx(0.5 * 0.5 * np.interp(0.55, t, t ** 2))
    assert b["delta_energy_J"]["kinetic"] == pytest.approx(b["delta_energy_J"]["kinetic_com"]
                                                           + b["delta_energy_J"]["kinetic_internal"])
    assert b["residual_J"] == pytest.approx(1e-3 * 0.55, abs=1e-12)


# ------------------------------------------------------------------------------------------------ simulated
@pytest.fixture(scope="module")
def thrown_prism(optimal):
    """The 3-leg jointed prism on the ground, its legs held compressed at 8 N·m (settled with boosted
    damping), then thrown upward at 0.5 m/s while the torque is released: the legs pulled back down by the
    structure's load tap the ground ~5 ms later (a bounce), then the prism flies (interpreted, ~3 s)."""
    from el_tensegrity.model import build_model
    from el_tensegrity.scenarios.jumps import _boosted
    from el_tensegrity.sim import PiecewiseLinear, simulate
    from el_tensegrity.topology import prism

    m = build_model(prism(legs=True), "jointed", ground=True)
    p = m.parameters(optimal.replace(cable_rest_length_m=0.1))
    q0 = m.reference_configuration(p, face=(0, 1, 2), height=0.002)
    tau = np.full(3, 8.0)
    hold = PiecewiseLinear([0.0, 0.1, 0.4], np.array([0 * tau, tau, tau]))
    xs = simulate(m, _boosted(m, p, 10.0), np.r_[q0, np.zeros(m.nq)], hold, (0.0, 0.4), mode="interpreted",
                  detect_events=False).x[-1].copy()
    xs[m.nq:] = 0.0
    xs[:m.nq] = m.project(xs[:m.nq], xs[m.nq:], p)[0]  # on the constraints (simulate's projection: a no-op)
    xs[2:m.nq:3] -= xs[2:m.nq:3].min()  # lowest node on the ground plane (a rigid shift)
    xs[m.nq + 2::3] += 0.5  # thrown up at 0.5 m/s
    res = simulate(m, p, xs, None, (0.0, 0.25), mode="interpreted", rtol=1e-6, atol=1e-9)
    mass = float(m["com"](xs[:m.nq], xs[m.nq:], p)[2])
    return m, p, res, mass


def test_simulated_bounce_then_flight(thrown_prism):
    m, p, res, mass = thrown_prism
    kinds = [e["kind"] for e in res.events]
    assert kinds[:4] == ["take-off", "touch-down", "take-off", "apex"], kinds  # the bounce, then the flight
    first_td, second_to = res.events[1]["t"], res.events[2]["t"]
    met = jump_metrics(res, gravity=float(m.layout.unpack(p)["gravity"][0]), mass_kg=mass)
    (b,) = met["bounces"]
    assert b["duration_s"] == pytest.approx(first_td - res.events[0]["t"]) and b["duration_s"] < MIN_FLIGHT_S
    assert met["take_off_time_s"] == second_to  # the second take-off starts the flight
    td = res.event("touch-down", 1)["t"]
    assert met["touch_down_time_s"] == td and met["flight_time_s"] == pytest.approx(td - second_to)
    # the apex, the clearance and the flight time describe the same flight
    apex = res.event("apex")
    assert second_to < apex["t"] < td
    assert met["apex_time_s"] == pytest.approx(apex["t"], abs=1e-6)
    assert met["apex_com_height_m"] == pytest.approx(apex["com_z"], abs=1e-8)  # ballistic vs located event
    assert second_to < met["clearance_time_s"] < td and met["clearance_m"] > 10 * b["clearance_m"]
    # vertical jump of a C3-symmetric structure: no horizontal drift beyond the integration error
    assert met["distance_landing_m"] < 1e-6
    # the power balance over the whole run and the budgets at take-off and apex
    assert res.power_balance_relative < 1e-5  # measured 5.8e-7 at rtol 1e-6
    for name in ("take_off", "apex"):
        assert abs(met["budget"][name]["residual_J"]) < 1e-5 * res.energy_scale, name
    # the budget's COM translation at take-off is ½ m v_G² of the take-off velocity, up to the linear
    # interpolation across the take-off kink: at most the change of ½ m v² in one 1 ms output interval
    v = np.asarray(met["take_off_velocity_m_s"])
    assert met["budget"]["take_off"]["delta_energy_J"]["kinetic_com"] == pytest.approx(
        0.5 * mass * (v @ v - 0.5 ** 2), abs=mass * np.linalg.norm(v) * 9.81 * 1e-3)


def test_a_jump_inside_a_longer_run_is_measured_from_its_own_start():
    """``t_start`` (one jump of a multi-jump run): distances from the COM there, not from the run's start."""
    traj, _ = dumbbell()
    whole = jump_metrics(traj, gravity=G, mass_kg=1.0)
    traj.com = traj.com.copy()
    traj.com[traj.t < 0.02, 0] -= 1.0  # an earlier jump ended 1 m away
    m = jump_metrics(traj, gravity=G, mass_kg=1.0, t_start=0.02)
    assert m["distance_landing_m"] == pytest.approx(whole["distance_landing_m"], rel=1e-12)
    assert jump_metrics(traj, gravity=G, mass_kg=1.0)["distance_landing_m"] > 0.9
