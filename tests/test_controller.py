"""The decision-and-actuation controller (report sec. 4.4): static detection, the support face, the choice
of mode and legs, and the torque it produces over time (ramp, hold, release with delay, repeat)."""

import math

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.control import Decision, DecisionController, StaticThresholds, support_face
from el_tensegrity.model import build_model
from el_tensegrity.scenarios import rest_state

OPEN, CLOSED = (0, 2, 5), (0, 3, 8)  # report faces {1, 3, 6} (open, pair 1-7 / 6-12) and {1, 4, 9} (closed)


@pytest.fixture(scope="module")
def ground_model():
    return build_model(et.icosahedron(), "jointed", ground=True)


@pytest.fixture(scope="module")
def p(ground_model, optimal):
    return ground_model.parameters(optimal)


@pytest.fixture(scope="module")
def rest_open(ground_model, p):
    return rest_state(ground_model, p, OPEN)


@pytest.fixture(scope="module")
def rest_closed(ground_model, p):
    return rest_state(ground_model, p, CLOSED)


def _rigid(q, angle, shift):
    """``q`` rotated by ``angle`` about z and shifted horizontally (a rigid motion on the ground)."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    X = q.reshape(-1, 3) @ R.T + np.array([shift[0], shift[1], 0.0])
    return X.ravel()


# ------------------------------------------------------------------------------------------ decisions
def test_two_leg_mode_on_an_open_face(ground_model, p, rest_open):
    c = DecisionController(ground_model, p, torque=50.0)
    q = rest_open[:ground_model.nq]
    nq = ground_model.nq
    assert c.static_mask(rest_open[None, nq:], rest_open[None, :nq])[0], "the settled robot must count as static"
    lifted = rest_open[:nq].reshape(-1, 3).copy()
    lifted[OPEN[1], 2] += 0.01  # one foot 1 cm up: on an edge, not static
    assert not c.static_mask(rest_open[None, nq:], lifted.reshape(1, -1))[0]
    for angle, shift in ((0.0, (0, 0)), (1.1, (0.4, -2.0)), (-2.7, (3.0, 1.0))):
        d = c.decide(0.0, _rigid(q, angle, shift))
        assert d.mode == "two-leg" and d.face_kind == "open" and d.face_source == "lowest"
        assert set(d.face) == set(OPEN) and d.legs == (0, 5)  # legs 1-7 and 6-12
        assert d.torque_Nm == 50.0 and d.release == (0.5, 0.5)


def test_one_leg_mode_on_a_closed_face_and_the_leg_that_rolls_it_over_the_chosen_edge(ground_model, p,
                                                                                      rest_closed):
    t = ground_model.topology
    q = rest_closed[:ground_model.nq]
    X = q.reshape(-1, 3)
    c = DecisionController(ground_model, p, torque=50.0)
    d = c.decide(0.0, q)
    assert d.mode == "one-leg" and d.face_kind == "closed" and set(d.face) == set(CLOSED)
    assert d.torque_Nm == 30.0 and len(d.legs) == 1
    # the perfect robot stands symmetrically on the closed face: the three edges are equally near the COM,
    # and the tie goes to the lowest leg index among the face's legs (0-6, 2-8, 3-9)
    assert d.legs == (0,)
    # "heading": aim at each edge's outward direction in turn; the leg opposite that edge is chosen
    centroid = X[list(CLOSED), :2].mean(axis=0)
    legs_of = {n: k for k, (i, j) in enumerate(t.legs) for n in (i, j)}
    for a in CLOSED:
        b, cc = [n for n in CLOSED if n != a]
        out = 0.5 * (X[b, :2] + X[cc, :2]) - centroid
        for miss in (0.0, 0.4, -0.4):  # within ±60° of the edge's outward direction
            h = math.atan2(out[1], out[0]) + miss
            dh = DecisionController(ground_model, p, torque=50.0, one_leg_rule="heading", heading=h).decide(0.0, q)
            assert dh.legs == (legs_of[a],), (a, miss)


def test_one_leg_nearest_edge_follows_the_centre_of_mass(ground_model, p, rest_closed):
    """Tilt the resting robot so that its COM projection moves towards one edge: that edge is the nearest,
    and the leg at the opposite vertex is chosen."""
    q = rest_closed[:ground_model.nq].reshape(-1, 3).copy()
    c = DecisionController(ground_model, p, torque=50.0)
    legs_of = {n: k for k, (i, j) in enumerate(ground_model.topology.legs) for n in (i, j)}
    for a in CLOSED:
        b, cc = [n for n in CLOSED if n != a]
        mid = 0.5 * (q[b] + q[cc])
        qq = q.copy()
        g = c.com(qq.ravel())
        shift = 0.6 * (mid - g)
        others = [i for i in range(qq.shape[0]) if i not in CLOSED]
        qq[others, :2] += shift[:2]
        d = c.decide(0.0, qq.ravel())
        assert d.mode == "one-leg" and d.legs == (legs_of[a],)


def test_support_face_when_the_lowest_three_nodes_are_not_a_face(ground_model, p, rest_open):
    """Lift node 2 (report 3) of the open face slightly above a node that is not on a shared face with
    nodes 0 and 5: the fallback picks the most downward-facing hull face."""
    t = ground_model.topology
    X = rest_open[:ground_model.nq].reshape(-1, 3)[:t.n_nodes].copy()
    faces = {frozenset(f) for f in t.faces()}
    # choose an end node that forms no hull face with nodes 0 and 5 and put it at the bottom
    k = next(i for i in range(t.n_nodes) if i not in OPEN and frozenset((0, 5, i)) not in faces)
    X[k, 2] = -0.01
    X[2, 2] += 0.005  # node 2 above nodes 0 and 5 (at rest the three touch the ground within 0.1 mm)
    sf = support_face(t, X.ravel())
    assert sf.source == "normal" and set(sf.lowest) != set(sf.face)
    assert frozenset(sf.face) in faces


# ------------------------------------------------------------------------------------------ the policy
def _drive(c, times, q, v):
    return np.array([c(t, q, v) for t in times])


def test_policy_timeline_ramp_release_with_delay_and_repeat(ground_model, p, rest_open):
    nq = ground_model.nq
    q, v = rest_open[:nq], np.zeros(nq)
    moving = np.full(nq, 0.3)  # every node at 0.52 m/s: not static
    th = StaticThresholds(dwell_s=0.1)
    c = DecisionController(ground_model, p, torque=40.0, ramp=0.5, hold=0.2, release_delay=0.03,
                           thresholds=th, refractory_s=0.3)
    dt = 0.01
    # moving: nothing happens
    assert np.all(_drive(c, np.arange(0.0, 0.2, dt), q, moving) == 0) and c.phase == "idle"
    # static from t = 0.2: the decision falls at 0.2 + dwell
    assert np.all(_drive(c, np.arange(0.2, 0.3 - 1e-9, dt), q, v) == 0)
    u = c(0.3, q, v)
    assert c.phase == "actuating" and len(c.decisions) == 1
    d = c.decisions[0]
    assert d.t == pytest.approx(0.3) and d.legs == (0, 5) and np.all(u == 0)
    # ramp: linear in time on both legs, nothing on the others
    for tt in (0.35, 0.55, 0.79):
        u = c(tt, q, moving)  # the state does not matter while actuating
        assert u[0] == pytest.approx(40.0 * (tt - 0.3) / 0.5) and u[5] == u[0]
        assert np.all(np.delete(u, [0, 5]) == 0)
    # hold until 1.0 s, then leg 1-7 (index 0) first, leg 6-12 30 ms later
    assert np.allclose(c(0.9, q, v)[[0, 5]], 40.0)
    u = c(1.0, q, v)
    assert u[0] == 0 and u[5] == 40.0
    u = c(1.02, q, v)
    assert u[0] == 0 and u[5] == 40.0
    u = c(1.03, q, v)
    assert np.all(u == 0) and c.phase == "idle"
    # refractory: static right after the release is not acted on before 1.03 + 0.3 (+ dwell)
    assert np.all(_drive(c, np.arange(1.04, 1.43, dt), q, v) == 0) and len(c.decisions) == 1
    _drive(c, np.arange(1.43, 1.50, dt), q, v)
    assert len(c.decisions) == 2 and c.decisions[1].t == pytest.approx(1.43, abs=1.5 * dt)
    with pytest.raises(ValueError, match="times must not decrease"):
        c(0.5, q, v)


def test_max_jumps_and_static_reported_without_a_jump(ground_model, p, rest_open):
    nq = ground_model.nq
    q, v = rest_open[:nq], np.zeros(nq)
    c = DecisionController(ground_model, p, torque=50.0, max_jumps=0, thresholds=StaticThresholds(dwell_s=0.05))
    k = c.scan(np.arange(0, 0.2, 0.01), np.tile(q, (20, 1)), np.tile(v, (20, 1)), stop_on_static=True)
    assert k == 5 and c.static_at == pytest.approx(0.05) and c.decisions == [] and c.phase == "idle"


def test_decision_table_equals_the_torque_at_every_time(ground_model, p, rest_open):
    q = rest_open[:ground_model.nq]
    for delay, hold in ((0.0, 0.0), (0.02, 0.0), (-0.015, 0.3), (0.0, 0.2)):
        d = DecisionController(ground_model, p, torque=45.0, release_delay=delay, hold=hold).decide(1.0, q)
        tab = d.table()
        ts = np.r_[np.linspace(0.9, d.t_end + 0.1, 301), d.t, d.t_full, list(d.release)]
        for tt in ts:
            assert np.allclose(tab(tt, "right"), d.torque(tt)), (delay, hold, tt)
            assert np.allclose(tab(tt, "left"), d._left(tt)), (delay, hold, tt)
        assert max(d.release) - min(d.release) == pytest.approx(abs(delay))


def test_bad_options_are_refused_with_the_name(ground_model, p):
    for kw, name in (({"torque": -1.0}, "torque"), ({"torque": 80.0}, "torque"), ({"ramp": -0.1}, "ramp"),
                     ({"one_leg_rule": "random"}, "one_leg_rule"), ({"one_leg_rule": "heading"}, "heading"),
                     ({"release_delay": math.nan}, "release_delay"), ({"max_jumps": -2}, "max_jumps"),
                     ({"one_leg_torque": math.inf}, "one_leg_torque")):
        with pytest.raises(ValueError, match=name):
            DecisionController(ground_model, p, **({"torque": 50.0} | kw))
    with pytest.raises(ValueError, match="node_speed_m_s"):
        StaticThresholds(node_speed_m_s=0.0)
    with pytest.raises(ValueError, match="entries"):
        DecisionController(ground_model, p[:-1], torque=50.0)


def test_decision_summary_uses_report_labels(ground_model, p, rest_open):
    d = DecisionController(ground_model, p, torque=50.0).decide(0.0, rest_open[:ground_model.nq])
    s = d.summary(ground_model.topology)
    assert isinstance(d, Decision)
    assert sorted(s["face_labels"], key=int) == ["1", "3", "6"] and s["leg_labels"] == ["1-7", "6-12"]
