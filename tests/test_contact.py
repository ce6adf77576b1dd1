"""Ground and member contact: segment distance, conservative forces, analytic drop and slide, crossing bars."""

import warnings

import casadi as ca
import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.model.contact import segment_distance, segment_distance_np
from el_tensegrity.model import build_model
from el_tensegrity.sim import simulate
from el_tensegrity.topology import Topology


def _brute(P0, P1, Q0, Q1, n=801):
    s = np.linspace(0, 1, n)
    P = P0 + s[:, None] * (P1 - P0)
    Q = Q0 + s[:, None] * (Q1 - Q0)
    return np.min(np.linalg.norm(P[:, None, :] - Q[None, :, :], axis=2))


def test_segment_distance_matches_brute_force_incl_parallel():
    rng = np.random.default_rng(1)
    f = ca.Function("d", [ca.SX.sym("a", 3), ca.SX.sym("b", 3), ca.SX.sym("c", 3), ca.SX.sym("e", 3)], [])
    a, b, c, e = (ca.SX.sym(n, 3) for n in "abce")
    f = ca.Function("d", [a, b, c, e], [segment_distance(a, b, c, e)[0]])
    cases = [rng.normal(size=(4, 3)) for _ in range(30)]
    P0, P1 = np.zeros(3), np.array([1.0, 0, 0])
    cases.append(np.array([P0, P1, [0.3, 0.2, 0], [1.5, 0.2, 0]]))  # parallel, overlapping
    cases.append(np.array([P0, P1, [1.2, 0.1, 0], [2.0, 0.1, 0]]))  # parallel, disjoint
    cases.append(np.array([P0, P1, [0.5, -1, 0.05], [0.5, 1, 0.05]]))  # crossing
    for C in cases:
        ref = _brute(*C)
        assert segment_distance_np(*C) == pytest.approx(ref, abs=2e-3 * max(1, ref))
        assert float(f(*C)) == pytest.approx(segment_distance_np(*C), rel=1e-12, abs=1e-12)
    # exact on the crossing case (closest points interior)
    assert segment_distance_np(*cases[-1]) == pytest.approx(0.05, rel=1e-12)
    # the derivative stays finite for exactly parallel segments
    J = ca.Function("J", [a, b, c, e], [ca.jacobian(segment_distance(a, b, c, e)[0], ca.vertcat(a, b, c, e))])
    assert np.all(np.isfinite(J(*cases[-3]).full()))


def two_bars(gap=0.008):
    """Bar 1 along x at z = 0, bar 2 along y at height ``gap`` (crossing above its middle); no cables."""
    X = np.array([[-0.15, 0, 0], [0.15, 0, 0], [0, -0.15, gap], [0, 0.15, gap]])
    return Topology(nodes=X, bars=((0, 1), (2, 3)), name="two-bars")


def test_member_contact_force_is_minus_gradient_of_its_potential(optimal):
    m = build_model(two_bars(), "jointed", member_contact=True)
    assert m.member_pairs == [(0, 1)]
    pv = m.parameters(optimal.replace(gravity_m_s2=0.0))
    q = m.topology.nodes.ravel() + np.random.default_rng(0).normal(scale=1e-4, size=m.nq)
    # potential only member contact (no cables), so ∇V = −(elastic force); compare with central differences
    Vf = lambda qq: float(m["energy"](qq, 0 * qq, pv)[-2])  # noqa: E731 (member_contact term)
    assert Vf(q) > 0
    h = 1e-7
    g = np.array([(Vf(q + h * e) - Vf(q - h * e)) / (2 * h) for e in np.eye(m.nq)])
    M = m["mass_matrix"](pv).full()
    # with zero velocity and no other loads, M a = f + Jᵀλ; project out the constraint part by comparing
    # the generalised force along rigid-body-free directions: use the model's f via dynamics at λ-free test
    f = ca.Function("f", [m.q, m.v, m.u, m.p], [m.f])(q, 0 * q, np.zeros(0), pv).full().ravel()
    assert np.max(np.abs(f + g)) < 1e-6 * max(1.0, np.max(np.abs(g)))
    assert np.all(np.isfinite(M))


def test_crossing_bars_driven_into_each_other_separate(optimal):
    """Bar 2 moves down onto bar 1 at 1 m/s (no gravity): they bounce apart instead of passing through."""
    m = build_model(two_bars(gap=0.02), "jointed", member_contact=True)
    pv = m.parameters(optimal.replace(gravity_m_s2=0.0))
    q0 = m.topology.nodes.ravel()
    v0 = np.zeros(m.nq)
    v0[3 * 2 + 2] = v0[3 * 3 + 2] = -1.0
    r = simulate(m, pv, np.r_[q0, v0], None, (0.0, 0.05), mode="interpreted", rtol=1e-8, atol=1e-11,
                 dt_out=1e-4, detect_events=False)
    d = r.member_distance[:, 0]
    z_rel = r.q[:, 3 * 2 + 2] - r.q[:, 2]
    assert np.all(z_rel > 0), "bar 2 passed through bar 1"
    assert d.min() < 2 * optimal.bar_radius_m  # they did touch
    assert d.min() > 0.5 * 2 * optimal.bar_radius_m  # penetration bounded
    vz1 = 0.5 * (r.v[-1, 2] + r.v[-1, 5])  # bar centres' vertical velocities
    vz2 = 0.5 * (r.v[-1, 8] + r.v[-1, 11])
    assert vz2 - vz1 > 0.5  # separating, coefficient of restitution > 0.5 (penalty damping dissipates some)
    assert z_rel[-1] > 0.02  # and further apart than at the start
    assert vz1 + vz2 == pytest.approx(-1.0, abs=1e-6)  # momentum conserved
    assert r.power_balance_relative < 1e-6


def _bar_model(optimal, **over):
    from el_tensegrity.fixtures import single_bar

    m = build_model(single_bar(0.3), "jointed", ground=True)
    return m, m.parameters(optimal.replace(**over))


def test_drop_from_height_meets_ground_at_sqrt_2gh(optimal):
    h = 0.05
    m, pv = _bar_model(optimal)
    q0 = np.array([0.0, 0, h, 0.3, 0, h])
    g = optimal.gravity_m_s2
    # located by re-integrating the bracketing output interval (also the default "auto" for a contact
    # event), and on the Hermite interpolant between the 1 ms outputs (the right one already decelerated by
    # the contact: O(h² Δa) early, measured 13 µs, and its speed O(h Δa) off)
    for loc, t_tol in (("reintegrate", 1e-4 * np.sqrt(2 * h / g)), ("auto", 1e-4 * np.sqrt(2 * h / g)),
                       ("hermite", 2e-5)):
        r = simulate(m, pv, np.r_[q0, np.zeros(6)], None, (0.0, 0.12), mode="interpreted", rtol=1e-9,
                     atol=1e-12, dt_out=1e-3, event_location=loc)
        td = r.event("touch-down")
        assert td is not None
        assert abs(td["t"] - np.sqrt(2 * h / g)) < t_tol, loc
        if loc != "hermite":
            assert -td["com_vz"] == pytest.approx(np.sqrt(2 * g * h), rel=1e-4)
        assert r.events[0]["kind"] == "touch-down"  # starts in flight: the first event is the touch-down
        assert r.power_balance_relative < 1e-6


def test_sliding_bar_decelerates_at_mu_k_g_and_stops(optimal):
    m, pv = _bar_model(optimal)
    g, mu_k = optimal.gravity_m_s2, optimal.friction_mu_k
    mass = float(m["com"](np.zeros(6), np.zeros(6), pv)[2])
    # static penetration of each node: k δ^n = m g / 2
    delta = (mass * g / 2 / optimal.ground_stiffness) ** (1 / optimal.ground_exponent)
    q0 = np.array([0.0, 0, -delta, 0.3, 0, -delta])
    v0 = np.array([1.5, 0, 0, 1.5, 0, 0])
    r = simulate(m, pv, np.r_[q0, v0], None, (0.0, 0.6), mode="interpreted", rtol=1e-8, atol=1e-11,
                 detect_events=False)
    vx = r.com_vel[:, 0]
    fast = vx > 0.8  # Stribeck term exp(-(v/0.2)^2) < 1e-7 here: pure kinetic friction
    slope = np.polyfit(r.t[fast], vx[fast], 1)[0]
    assert -slope == pytest.approx(mu_k * g, rel=2e-3)
    t_stop = 1.5 / (mu_k * g)  # ≈ 0.44 s (slightly less: μ rises towards μ_s at low speed)
    assert np.abs(vx[r.t > t_stop + 0.05]).max() < 2e-3
    assert r.power_balance_relative < 1e-6
    assert r.dissipated["friction"][-1] == pytest.approx(0.5 * mass * 1.5 ** 2, rel=1e-3)
