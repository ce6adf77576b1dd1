"""The robot's whole jump (slow: compiled icosahedron, 2.5 s of motion): the power balance over the whole
jump and in every energy budget, the one-flight figures against the located events, the mirror symmetry of
a jump released on both legs at once, and ``el-tensegrity jump`` / ``animate`` end to end."""

import json

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.cli import main

pytestmark = pytest.mark.slow


def mirror_normal(x_rest, nq):
    """Unit normal of the robot's mirror plane on its rest face {1, 3, 6}: the plane y = 0 of the topology
    maps node 1 ↔ 6 and 3 ↔ 3, legs 1–7 ↔ 6–12 (the jumping pair), and every cable onto a cable; standing
    on the face it is vertical, so its normal is the direction from node 6 to node 1 (indices 5, 0)."""
    X = x_rest[:nq].reshape(-1, 3)
    n = X[0] - X[5]
    return n / np.linalg.norm(n)


@pytest.fixture(scope="module")
def standard():
    # the tolerances of the measurements quoted below, pinned so a change of the defaults does not move them
    return et.jump("optimal", rtol=1e-6, atol=1e-9)


def test_power_balance_over_the_whole_jump(standard):
    s = standard.sim
    assert s.power_balance_relative < 2e-6  # measured 4.3e-7 of the 70 J scale at rtol 1e-6, 4.2e-9 at 1e-8
    bud = standard.metrics["budget"]
    assert set(bud) == {"release", "take_off", "apex"}
    for name, b in bud.items():  # W − ΔE − D at each event, from the same quadratures
        assert abs(b["residual_J"]) < 2e-6 * s.energy_scale, name
    # the motor's work is all done before the release; after it nothing but the stored energy acts
    assert bud["apex"]["motor_work_J"] == pytest.approx(bud["release"]["motor_work_J"], abs=1e-9)


def test_one_flight_figures_agree_with_the_located_events(standard):
    m, s = standard.metrics, standard.sim
    to, ap, td = (s.event(k) for k in ("take-off", "apex", "touch-down"))
    assert m["bounces"] == [] and m["take_off_time_s"] == to["t"] and m["touch_down_time_s"] == td["t"]
    assert m["apex_com_height_m"] == pytest.approx(ap["com_z"], abs=2e-9)  # ballistic vs event: 4.6e-10 m
    assert m["flight_time_s"] == pytest.approx(td["t"] - to["t"])
    assert 0.1 < m["apex_rise_m"] < m["static_estimate"]["h_estimate_m"]
    assert m["apex_rise_over_static"] == pytest.approx(m["apex_rise_m"] / m["static_estimate"]["h_estimate_m"])
    assert len(m["hops"]) >= 1  # the robot hops again after landing


def test_symmetric_release_keeps_the_com_in_the_mirror_plane(standard):
    """Both legs of the pair released together from a mirror-symmetric rest state: the COM must stay in the
    mirror plane.  The asymmetry can only come from round-off and integration error: the rest state is
    symmetric to 6e-12 m, and the measured out-of-plane COM motion is 1.5e-10 m up to touch-down and
    4.8e-8 m over the whole run with its landing and second hop (3.5e-9 m at rtol 1e-8: it scales with the
    tolerance).  The bound, 1e-6 m, is 20× the measured value and 5e-6 of the 21 cm jump distance: a model
    or event asymmetry of any physical size would exceed it."""
    s = standard.sim
    n = mirror_normal(s.x[0], s.nq)
    off = (s.com - s.com[0]) @ n
    assert np.max(np.abs(off)) < 1e-6
    assert abs(np.dot(standard.metrics["take_off_velocity_m_s"], n)) < 1e-7
    assert standard.metrics["distance_landing_m"] > 0.05  # it does move, in the plane


def test_cli_release_jump_end_to_end(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "release"
    assert main(["jump", "--release", "--out", str(out), "--speed", "1", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "release jump" in text and "apex COM rise above rest" in text and "static estimate" in text
    d = json.loads((out / "jump.json").read_text())
    m = d["metrics"]
    assert d["protocol"]["kind"] == "release" and m["took_off"] and m["bounces"] == []
    assert d["checks"]["power_balance_relative"]["passed"]
    assert 0 < m["efficiency"] < 1 and m["stored_energy_J"] > 30
    traj = et.scenarios.load_trajectory(out / "jump.npz")
    n = mirror_normal(traj.q[0], traj.q.shape[1])
    assert np.max(np.abs((traj.com - traj.com[0]) @ n)) < 1e-6  # symmetric release jump, as above
    with Image.open(out / "jump.gif") as im:
        assert im.n_frames == d["animation"]["frames"] == 21 and im.size == tuple(d["animation"]["size_px"])
    assert main(["animate", str(out / "jump.npz"), "--out", str(tmp_path / "again.gif"), "--speed", "2",
                 "--no-progress"]) == 0
    with Image.open(tmp_path / "again.gif") as im:
        assert im.n_frames == 11
