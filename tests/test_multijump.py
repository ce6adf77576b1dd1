"""Multi-jump runs with the decision-and-actuation controller: the stitched segments are one trajectory
(torques as decided, energy bookkeeping across segments), the runner and ``simulate(actuation=controller)``
take the same decisions, the whole run is a trajectory that renders and round-trips through its NPZ, and
(slow) whole runs of several jumps and of 60 s balance their power."""

import json
import warnings

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.cli import main
from el_tensegrity.control import DecisionController
from el_tensegrity.model import build_model
from el_tensegrity.scenarios import rest_state
from el_tensegrity.scenarios.jumps import jump_actuation
from el_tensegrity.scenarios.imperfect import imperfect_parameters
from el_tensegrity.scenarios.multijump import multi_jump
from el_tensegrity.sim.simulate import PowerBalanceWarning, simulate


@pytest.fixture(scope="module")
def setup(optimal):
    m = build_model(et.icosahedron(), "jointed", ground=True)
    p = m.parameters(optimal)
    return m, p, rest_state(m, p, (0, 2, 5))


@pytest.fixture(scope="module")
def short_run(setup):
    """0.6 s from rest: the dwell, the decision at 0.3 s and most of the 0.5 s ramp (no release yet)."""
    m, p, x0 = setup
    return multi_jump(m, p, duration=0.6, x0=x0, torque=40.0, check_interval=0.07, progress=False)


def test_first_decision_ramp_and_stitching(setup, short_run):
    """From rest the controller decides after its dwell; the stitched torque is the decision's at every
    sample, the stitched time is strictly increasing, and the power balance holds across segments."""
    m, p, x0 = setup
    run = short_run
    assert run.n_jumps == 1 and run.stats["n_segments"] >= 5
    d = run.decisions[0]
    assert d.mode == "two-leg" and d.legs == (0, 5)
    assert 0.3 <= d.t <= 0.3 + 2e-3  # dwell 0.3 s, on the output grid
    assert np.all(np.diff(run.t) > 0) and run.t[-1] == pytest.approx(0.6)
    U = np.array([d.torque(t) for t in run.t])
    assert np.allclose(run.u, U, atol=1e-9)
    assert run.power_balance_relative < 1e-5
    # the cumulative motor work is continuous and equals ∫ −u α̇ dt ≥ 0 while the legs fold
    assert np.all(np.diff(run.motor_work.sum(axis=1)) > -1e-9)
    j = run.summary()["jumps"][0]
    assert j["took_off"] is False and j["released"] is False  # the release at 0.8 s lies beyond the run


def test_run_trajectory_geometry_npz_and_animation(setup, short_run, tmp_path, monkeypatch):
    """The whole run as a JumpTrajectory: the joints where the model puts them, slack flags that agree with
    the tensions; its NPZ (``save``) loads back unchanged and ``el-tensegrity animate`` renders it off-screen
    with the frame count and size asked for."""
    from PIL import Image

    from el_tensegrity.animation import animate, is_multi_jump
    from el_tensegrity.scenarios.jump import load_trajectory

    for var in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    m, p, _ = setup
    run = short_run
    traj = run.trajectory()
    assert is_multi_jump(traj) and traj.t.size == run.t.size and traj.joints.shape == (run.t.size, 6, 3)
    # each joint is where the model puts it, at every sample (here the first and last)
    for k in (0, -1):
        J = np.asarray(m["joint_positions"](run.q[k], p).full()).reshape(6, 3)
        np.testing.assert_allclose(traj.joints[k], J, atol=1e-12)
    assert traj.cable_taut.shape == traj.cable_tension.shape == (run.t.size, 24)
    assert np.all(traj.cable_tension[traj.cable_taut < 0.5] == 0)  # tension-only: a slack cable pulls nothing
    files = run.save(tmp_path, plot=False)
    back = load_trajectory(files["trajectory_npz"])
    assert is_multi_jump(back) and back.meta["n_jumps"] == 1
    for k in ("t", "q", "u", "joints", "cable_tension", "motor_work"):
        np.testing.assert_array_equal(getattr(back, k), getattr(traj, k))
    assert load_trajectory(files["json"]).t.size == traj.t.size  # the JSON names its NPZ
    # render: the default window is the whole run, capped at max_frames by a faster playback
    info = animate(back, tmp_path / "run.gif", fps=10, speed=0.05, max_frames=4, size=(4.0, 3.2), dpi=60,
                   progress=False)
    assert info["frames"] == 4 and info["size_px"] == [240, 192] and info["window_s"] == [0.0, pytest.approx(0.6)]
    assert info["speed"] == pytest.approx(0.6 * 10 / 3)
    with Image.open(tmp_path / "run.gif") as im:
        assert im.n_frames == 4 and im.size == (240, 192)
    assert main(["animate", files["trajectory_npz"], "--out", str(tmp_path / "cli.gif"), "--fps", "5",
                 "--speed", "0.5", "--no-progress"]) == 0
    with Image.open(tmp_path / "cli.gif") as im:
        assert im.n_frames == 7  # 0.6 s every 0.1 s


@pytest.mark.slow
def test_runner_and_simulate_with_the_controller_agree(setup):
    """The same policy evaluated by simulate every 5 ms (zero-order hold) decides at the same time and
    produces the same torque, up to the hold (one chunk per control interval: kept short)."""
    m, p, x0 = setup
    cdt = 0.01
    c = DecisionController(m, p, torque=40.0)
    res = simulate(m, p, x0, c, (0.0, 0.4), control_dt=cdt)
    run = multi_jump(m, p, duration=0.4, x0=x0, torque=40.0, progress=False)
    assert len(c.decisions) == 1 and run.n_jumps == 1
    assert c.decisions[0].t == pytest.approx(run.decisions[0].t, abs=cdt + 1e-3)
    assert c.decisions[0].face == run.decisions[0].face and c.decisions[0].legs == run.decisions[0].legs
    u_run = np.interp(res.t, run.t, run.u[:, 0])
    assert np.max(np.abs(res.u[:, 0] - u_run)) <= 40.0 / 0.5 * (2 * cdt + 1e-3)


def test_multi_jump_refuses_bad_input(setup):
    m, p, x0 = setup
    with pytest.raises(ValueError, match="jumps"):
        multi_jump(m, p, x0=x0, progress=False)
    with pytest.raises(ValueError, match="jumps"):
        multi_jump(m, p, jumps=0, x0=x0, progress=False)
    with pytest.raises(ValueError, match="duration"):
        multi_jump(m, p, duration=float("nan"), x0=x0, progress=False)
    with pytest.raises(ValueError, match="check_interval"):
        multi_jump(m, p, duration=1.0, x0=x0, check_interval=0.0, progress=False)


def test_cli_roll_refuses_bad_face_and_outputs_before_running(tmp_path):
    assert main(["roll", "--jumps", "1", "--face", "0,1,9"]) == 2
    assert main(["roll", "--jumps", "1", "--animation", str(tmp_path / "run.avi")]) == 2
    assert main(["roll", "--jumps", "1", "--animation", str(tmp_path / "no" / "run.gif")]) == 2
    assert main(["roll", "--jumps", "1", "--animation-speed", "0"]) == 2


# ------------------------------------------------------------------------------------------------ slow
@pytest.mark.slow
def test_first_jump_of_a_run_reports_what_et_jump_reports(setup):
    """One definition of the jump's figures: the first jump of a multi-jump run from rest and ``et.jump``
    with the same protocol (ramp 0.5 s to 50 N·m, no hold, from the state at the controller's decision)
    give the same apex, flight, distances, take-off and stored energy — to the integration tolerance (the
    run integrates in segments, the jump in one piece) — with the run's times shifted by the decision time.
    The clearance is a sampled maximum on output grids offset by the decision time: it agrees to the lowest
    node's motion over one output step."""
    m, p, x0 = setup
    run = multi_jump(m, p, jumps=1, duration=1.9, x0=x0, torque=50.0, ramp=0.5, hold=0.0, progress=False)
    j, d = run.jumps[0], run.decisions[0]
    assert j["mode"] == "two-leg" and j["took_off"] and j["landed"] and j["released"]
    k0 = int(np.searchsorted(run.t, d.t - 1e-12))
    r = et.jump(p, model=m, x0=run.x[k0], ramp=0.5, hold=0.0, after=run.t[-1] - d.t - 0.5, static=False)
    ref = r.metrics
    assert ref["took_off"] and ref["landed"] and len(ref["bounces"]) == len(j["bounces"])
    assert j["rest_com_height_m"] == ref["rest_com_height_m"]
    assert j["apex_rise_m"] > 0.2  # a real jump: ~24 cm
    for key in ("apex_rise_m", "flight_time_s", "distance_apex_m", "distance_landing_m", "take_off_speed_m_s"):
        assert j[key] == pytest.approx(ref[key], abs=1e-6), key
    for key in ("take_off_time_s", "touch_down_time_s", "apex_time_s"):
        assert j[key] - d.t == pytest.approx(ref[key], abs=1e-6), key
    assert j["stored_energy_J"] == pytest.approx(ref["stored_energy_J"], rel=1e-6)
    assert j["efficiency"] == pytest.approx(ref["efficiency"], rel=1e-5)
    zmin = run.q[:, 2::3].min(axis=1)
    kc = int(np.searchsorted(run.t, j["clearance_time_s"] - 1e-12))
    step = max(abs(zmin[kc + 1] - zmin[kc]), abs(zmin[kc] - zmin[kc - 1]))
    assert abs(j["clearance_m"] - ref["clearance_m"]) <= step


def test_jump_actuation_without_hold_releases_at_the_end_of_the_ramp(setup):
    m, _, _ = setup
    act, t_rel = jump_actuation(m, (0, 2, 5), 50.0, 0.5, 0.0)
    assert t_rel == 0.5
    assert act(0.25)[0] == pytest.approx(25.0) and act(0.5, "left")[0] == pytest.approx(50.0)
    assert np.all(act(0.5, "right") == 0) and np.all(act(0.7) == 0)


@pytest.fixture(scope="module")
def run60(optimal):
    """60 s of jumping and rolling of an imperfect robot (report 4.2 perturbation, seed 3)."""
    m = build_model(et.icosahedron(), "jointed", ground=True)
    p = imperfect_parameters(m, optimal, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PowerBalanceWarning)
        return multi_jump(m, p, duration=60.0, progress=False), m


@pytest.mark.slow
def test_sixty_second_run_completes_and_balances_power(run60):
    run, m = run60
    assert run.t[-1] == pytest.approx(60.0)
    assert run.n_jumps >= 4
    assert run.power_balance_relative < 1e-5
    assert {d.mode for d in run.decisions} <= {"two-leg", "one-leg"}
    # every decision follows the face rule: two-leg exactly on open faces with the face's jumping pair
    for d in run.decisions:
        if d.face_kind == "open":
            assert d.mode == "two-leg" and set(d.legs) == set(m.topology.jumping_pair(d.face))
        else:
            assert d.mode == "one-leg"
    # a jump that came to rest on an open face is followed by a two-leg jump from that face
    for j, d in zip(run.jumps[:-1], run.decisions[1:]):
        if j["landing_face"] is not None:
            assert set(j["landing_face"]) == set(d.face)


@pytest.mark.slow
def test_cli_roll_writes_its_outputs(tmp_path):
    from PIL import Image

    out = tmp_path / "roll"
    gif = tmp_path / "run.gif"
    assert main(["roll", "--jumps", "2", "--imperfect", "3", "--out", str(out), "--animation", str(gif)]) == 0
    s = json.loads((out / "multijump.json").read_text())
    assert s["n_jumps"] == 2 and s["checks"]["power_balance_relative"]["passed"]
    assert (out / "multijump_path.png").stat().st_size > 10_000
    z = np.load(out / "multijump.npz")
    assert z["q"].shape[0] == z["t"].size and np.abs(z["power_residual"]).max() < 1e-3
    # the whole run at real time, 20 fps: one frame per 50 ms of simulated time
    with Image.open(gif) as im:
        assert im.n_frames == int(np.floor(s["duration_s"] / 0.05 + 1e-9)) + 1 and im.size == (800, 640)
