"""et.jump and el-tensegrity jump / animate: the API on a small robot (a 3-leg prism jumping on all three
legs, interpreted — the icosahedron's whole jump is in tests/test_jump_robot.py, slow), its result (table,
JSON, NPZ/CSV trajectory), torque profiles, input checks, and the CLI end to end with outputs checked
before any computation."""

import importlib
import json
import os

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.cli import main
from el_tensegrity.scenarios import jump, load_trajectory, read_torque_profile

PRISM_LEGS = (0, 1, 2)
PROTOCOL = dict(legs=PRISM_LEGS, torque=8.0, ramp=0.03, hold=0.05, mode="interpreted", static=False)


@pytest.fixture(scope="module")
def prism_setup(optimal):
    from el_tensegrity.model import build_model
    from el_tensegrity.scenarios import rest_state
    from el_tensegrity.topology import prism

    model = build_model(prism(legs=True), "jointed", ground=True)
    params = optimal.replace(cable_rest_length_m=0.1)
    x_rest = rest_state(model, model.parameters(params), face=(0, 1, 2), duration=0.6, mode="interpreted")
    return model, params, x_rest


@pytest.fixture(scope="module")
def prism_jump(prism_setup):
    """Ramp 8 N·m on the three legs over 30 ms, hold 50 ms, release, 0.2 s more: a 2.9 cm vertical hop."""
    model, params, x_rest = prism_setup
    return jump(params, model=model, x0=x_rest, after=0.2, **PROTOCOL)


def test_jump_figures_table_and_json(prism_jump):
    r = prism_jump
    m = r.metrics
    assert m["took_off"] and m["landed"] and 0.01 < m["apex_rise_m"] < 0.1
    assert r.protocol["release_time_s"] == pytest.approx(0.08) and r.protocol["jumping_legs"] == [0, 1, 2]
    assert m["take_off_time_s"] > 0.08 and m["stored_energy_J"] > 0
    assert m["efficiency"] == pytest.approx(m["mass_kg"] * 9.81 * m["apex_rise_m"] / m["stored_energy_J"])
    assert r.sim.power_balance_relative < 1e-5  # measured 5.3e-6 of the 6.8 J scale at rtol 1e-6
    s = r.summary()
    text = json.dumps(s, allow_nan=False)  # plain JSON: no NaN, no numpy
    assert json.loads(text)["metrics"]["apex_rise_m"] == pytest.approx(m["apex_rise_m"])
    table = r.table()
    for line in ("apex COM rise above rest", "max clearance of the lowest point", "flight time",
                 "take-off velocity", "energy stored before release U", "efficiency", "energy budget",
                 "residual W − ΔE − D", "legs 1-4, 2-5, 3-6"):
        assert line in table, line
    assert f"{m['apex_rise_m'] * 100:.2f} cm" in table


def test_trajectory_npz_round_trip_and_csv(prism_jump, tmp_path):
    r = prism_jump
    tr = r.trajectory()
    r.save_trajectory(tmp_path / "j.npz")
    back = load_trajectory(tmp_path / "j.npz")
    for k in ("t", "q", "v", "u", "com", "joints", "cable_tension", "motor_work", "power_residual"):
        np.testing.assert_array_equal(getattr(back, k), getattr(tr, k), err_msg=k)
    assert back.leg_labels == tr.leg_labels and back.metrics["apex_rise_m"] == r.metrics["apex_rise_m"]
    assert set(back.energy) == set(tr.energy) and set(back.dissipated) == set(tr.dissipated)
    r.save_trajectory(tmp_path / "j.csv")
    lines = (tmp_path / "j.csv").read_text().splitlines()
    head = lines[0].split(",")
    nq, nu = r.model.nq, r.model.nu
    assert len(head) == 1 + 2 * nq + nu + 3 + len(tr.energy) + len(tr.dissipated) + nu + 1
    assert head[:2] == ["t_s", "q_1_x_m"] and "u_1-4_Nm" in head and head[-1] == "power_residual_J"
    assert len(lines) == 1 + tr.t.size
    row = np.array(lines[5].split(","), float)
    assert row[0] == pytest.approx(tr.t[4]) and row[1] == pytest.approx(tr.q[4, 0])
    with pytest.raises(ValueError, match="suffix must be one of .npz, .csv"):
        r.save_trajectory(tmp_path / "j.txt")
    with pytest.raises(ValueError, match="a CSV trajectory has no geometry"):
        load_trajectory(tmp_path / "j.csv")


def test_torque_profile_replays_the_same_jump(prism_setup, tmp_path):
    """The standard table written as a profile file and replayed gives the same run (same knots)."""
    model, params, x_rest = prism_setup
    prof = {"t_s": [0.0, 0.03, 0.08, 0.08], "torque_Nm": [[0.0, 8.0, 8.0, 0.0]] * 3, "note": "ramp-and-hold"}
    path = tmp_path / "profile.json"
    path.write_text(json.dumps(prof))
    kw = dict(model=model, x0=x_rest, after=0.01, mode="interpreted", static=False)
    a = jump(params, legs=PRISM_LEGS, torque=8.0, ramp=0.03, hold=0.05, **kw)
    b = jump(params, legs=PRISM_LEGS, torque_profile=path, **kw)
    assert b.protocol["kind"] == "profile" and b.protocol["release_time_s"] == 0.08
    assert b.protocol["torque_profile"]["note"] == "ramp-and-hold"
    np.testing.assert_allclose(b.sim.x[-1], a.sim.x[-1], rtol=0, atol=1e-12)
    assert b.metrics["stored_energy_J"] == pytest.approx(a.metrics["stored_energy_J"], rel=1e-12)


def test_torque_profile_reader():
    tab, info = read_torque_profile({"t_s": [0, 1, 2], "torque_Nm": {"2-5": [1, 2, 3]}, "interpolation": "zoh"},
                                    3, ("1-4", "2-5", "3-6"))
    assert tab(0.5)[1] == 1.0 and tab(1.5)[1] == 2.0 and tab(1.5)[0] == 0.0  # held, motors 0 and 2 zero
    assert info["t_release_s"] == 2.0  # the last knot at peak torque
    tab, info = read_torque_profile({"t_s": [0, 1, 2], "torque_Nm": [[0, 5, 0]], "t_release_s": 1.0}, 1)
    assert tab(0.5)[0] == 2.5 and info["t_release_s"] == 1.0
    for bad, msg in [({"t_s": [0, 1]}, "needs the keys"),
                     ({"t_s": [1, 0], "torque_Nm": [[0, 0]]}, "non-decreasing"),
                     ({"t_s": [0, 1], "torque_Nm": [[0, 0, 0]]}, "needs 2 finite torques"),
                     ({"t_s": [0, 1], "torque_Nm": [[0, 0]], "interpolation": "cubic"}, "interpolation"),
                     ({"t_s": [0, 1], "torque_Nm": {"9-9": [0, 0]}}, "motor '9-9' is not allowed"),
                     ({"t_s": [0, 1], "torque_Nm": [[0, 1]], "t_release_s": 5}, "t_release_s = 5")]:
        with pytest.raises(ValueError, match=msg):
            read_torque_profile(bad, 1, ("1-4",))


def test_bad_jump_input_is_refused_before_simulating(prism_setup):
    model, params, x_rest = prism_setup
    kw = dict(model=model, mode="interpreted", static=False)
    for call, msg in [
        (dict(release=True, ramp=0.2), "ramp and hold are not allowed with a release jump"),
        (dict(torque=5.0, torque_profile={"t_s": [0], "torque_Nm": [[0]] * 3}), "torque and torque_profile"),
        (dict(legs=(0, 7)), r"legs = \(0, 7\) is not allowed"),
        (dict(legs=PRISM_LEGS, after=0.0), "after = 0.0 is not allowed"),
        (dict(legs=PRISM_LEGS, ramp=0.0, hold=0.0), "ramp \\+ hold = 0.0 s is not allowed"),
        (dict(legs=PRISM_LEGS, min_flight=float("nan")), "min_flight = nan is not allowed"),
        (dict(legs=PRISM_LEGS, torque=80.0), "motor limit"),
        (dict(legs=PRISM_LEGS, x0=np.zeros(3)), "x0 must be"),
        (dict(), "closed face"),  # the prism's base has no parallel pair: give legs=
    ]:
        with pytest.raises(ValueError, match=msg):
            jump(params, **{**kw, **call})
    from el_tensegrity.model import build_model
    from el_tensegrity.topology import prism

    with pytest.raises(ValueError, match="no ground contact"):
        jump(params, model=build_model(prism(legs=True), "jointed"), legs=PRISM_LEGS)
    with pytest.raises(et.ParameterError, match="unknown preset 'optimum'"):
        jump("optimum", **kw)


# ------------------------------------------------------------------------------------------------ CLI
@pytest.fixture
def cli_on_prism(monkeypatch, prism_setup, prism_jump):
    """The CLI with its model and jump replaced by the prism's (the robot's whole jump runs in the slow
    tests): records the keywords the CLI passes to et.jump."""
    import el_tensegrity.model as model_mod
    jump_mod = importlib.import_module("el_tensegrity.scenarios.jump")  # the module, not the function

    calls = []

    def fake_jump(params, **kw):
        calls.append(kw)
        return prism_jump

    monkeypatch.setattr(jump_mod, "jump", fake_jump)
    monkeypatch.setattr(model_mod, "build_model", lambda *a, **k: prism_setup[0])
    return calls


@pytest.mark.parametrize("argv, message", [
    (["--json", "{tmp}/missing/x.json"], "--json '{tmp}/missing/x.json' is not allowed: its folder"),
    (["--plot", "{tmp}/x"], "--plot '{tmp}/x' is not allowed: it has no suffix"),
    (["--plot", "{tmp}/x.tmp"], "the suffix '.tmp' is not one of .png"),
    (["--json", "{tmp}"], "--json '{tmp}' is not allowed: it is a directory"),
    (["--trajectory", "{tmp}/dir.npz"], "it is a directory"),
    (["--out", "{tmp}/file.txt"], "--out '{tmp}/file.txt' is not allowed: it exists and is not a folder"),
    (["--out", "{tmp}/a/b"], "its parent folder"),
    (["--animation", "{tmp}/x.webm"], "the suffix '.webm' is not one of .gif, .mp4"),
    (["--torque-profile", "{tmp}/none.json"], "--torque-profile '{tmp}/none.json' is not allowed: no such file"),
    (["--release", "--ramp", "0.2"], "--ramp is not allowed with --release"),
    (["--speed", "0"], "--speed = 0.0 is not allowed"),
    (["--min-flight", "-1"], "min_flight = -1.0 is not allowed"),
    (["--torque", "51"], "--torque = 51.0 n·m is not allowed"),
])
def test_cli_refuses_bad_input_before_computing(argv, message, tmp_path, capsys, monkeypatch):
    jump_mod = importlib.import_module("el_tensegrity.scenarios.jump")  # the module, not the function

    (tmp_path / "dir.npz").mkdir()
    (tmp_path / "file.txt").write_text("x")
    monkeypatch.setattr(jump_mod, "jump", lambda *a, **k: pytest.fail("computed before checking the input"))
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(["jump"] + argv) == 2
    assert message.replace("{tmp}", str(tmp_path)).lower() in capsys.readouterr().err.lower()


def test_cli_refuses_mp4_without_ffmpeg(tmp_path, capsys, monkeypatch):
    import el_tensegrity.animation as anim

    monkeypatch.setattr(anim, "ffmpeg_available", lambda: False)
    assert main(["jump", "--animation", str(tmp_path / "x.mp4")]) == 2
    assert "MP4 needs ffmpeg" in capsys.readouterr().err


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_cli_refuses_an_unwritable_folder(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    assert main(["jump", "--json", str(ro / "x.json")]) == 2
    assert "no permission" in capsys.readouterr().err


def test_cli_end_to_end_writes_every_output(cli_on_prism, prism_jump, tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "run"
    assert main(["jump", "--out", str(out), "--ramp", "0.2", "--hold", "0.3", "--after", "0.4", "--face", "0,1,2",
                 "--fps", "10", "--speed", "1", "--no-progress"]) == 0
    (kw,) = cli_on_prism
    assert (kw["ramp"], kw["hold"], kw["after"], kw["face"], kw["release"]) == (0.2, 0.3, 0.4, (0, 1, 2), False)
    assert kw["power_tol"] == 1e-4 and kw["mode"] == "compiled" and kw["min_flight"] == 0.010
    cap = capsys.readouterr()
    assert "apex COM rise above rest" in cap.out and "checks: power_balance_relative ok" in cap.out
    d = json.loads((out / "jump.json").read_text())
    assert d["checks"]["power_balance_relative"]["passed"] is True
    assert set(d["files"]) == {"trajectory_npz", "trajectory_csv", "plot", "animation"}
    assert d["metrics"]["apex_rise_m"] == pytest.approx(prism_jump.metrics["apex_rise_m"])
    assert (out / "jump.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(out / "jump.gif") as im:
        assert im.n_frames == d["animation"]["frames"] > 1
    # el-tensegrity animate renders the saved trajectory, from the NPZ or from the JSON naming it
    assert main(["animate", str(out / "jump.npz"), "--out", str(tmp_path / "a.gif"), "--fps", "10", "--speed", "2",
                 "--still", str(tmp_path / "s.png"), "--no-progress"]) == 0
    assert main(["animate", str(out / "jump.json"), "--fps", "5", "--speed", "2", "--no-progress"]) == 0
    assert (out / "jump.gif").exists() and (tmp_path / "s.png").exists()
    assert main(["animate", str(out / "jump.npz"), "--window", "5,6"]) == 2
    assert "window = (5.0, 6.0) is not allowed" in capsys.readouterr().err


def test_cli_exits_1_when_the_power_balance_check_fails(cli_on_prism, tmp_path, capsys):
    """The prism run's real residual (5e-6 of its energy scale) against a tolerance it cannot meet."""
    js = tmp_path / "j.json"
    assert main(["jump", "--power-tol", "1e-12", "--json", str(js), "--no-progress"]) == 1
    assert "CHECK FAILED: power_balance_relative" in capsys.readouterr().err
    c = json.loads(js.read_text())["checks"]["power_balance_relative"]
    assert not c["passed"] and c["tolerance"] == 1e-12
