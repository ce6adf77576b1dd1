"""End-to-end: `el-tensegrity simulate` runs the showcase jump, writes its JSON and PNG, refuses bad input."""

import json

import pytest

from el_tensegrity.cli import main


@pytest.mark.slow
def test_simulate_standard_jump_json_and_plot(tmp_path, capsys):
    js, png = tmp_path / "jump.json", tmp_path / "jump.png"
    assert main(["simulate", "--scenario", "standard-jump", "--json", str(js), "--plot", str(png)]) == 0
    d = json.loads(js.read_text())
    for key in ("rest_com_height_m", "apex_rise_m", "clearance_m", "flight_time_s", "events",
                "power_balance_residual_J", "wall_time_s"):
        assert key in d, key
    kinds = [e["kind"] for e in d["events"]]
    assert kinds[:3] == ["take-off", "apex", "touch-down"]
    assert 0.05 < d["apex_rise_m"] < 1.0 and d["flight_time_s"] > 0.1
    assert abs(d["power_balance_residual_J"]) < 1e-5 * 70.0  # energy scale ≈ the motor's 67 J
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "apex rise" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--torque", "80"], "--torque = 80.0 n·m is not allowed"),
    (["simulate", "--torque", "nan"], "--torque = nan"),
    (["simulate", "--rtol", "0"], "--rtol = 0.0 is not allowed"),
])
def test_simulate_bad_input(argv, message, capsys):
    assert main(argv) == 2  # refused before anything is built or compiled
    assert message in capsys.readouterr().err.lower()


def test_scenario_refuses_torque_beyond_actuator_limit(optimal):
    from el_tensegrity.model import build_model
    from el_tensegrity.scenarios import release_jump, standard_jump
    from el_tensegrity.topology import icosahedron

    m = build_model(icosahedron(), "lumped", ground=True)
    for fn in (standard_jump, release_jump):
        with pytest.raises(ValueError, match="motor limit"):
            fn(m, optimal, torque=-60.0, mode="interpreted")
