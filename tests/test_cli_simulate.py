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
    # energy scale ≈ the motor's 67 J; the default accuracy's residual: measured 2.9e-3 J (4.2e-5 of it)
    assert d["accuracy"] == "default" and abs(d["power_balance_residual_J"]) < 1e-4 * 70.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "apex rise" in capsys.readouterr().out
    pb = d["checks"]["power_balance_relative"]
    assert pb == {"value": d["power_balance_relative"], "tolerance": 1e-4, "passed": True}


def test_simulate_exits_1_when_the_power_balance_fails(tmp_path, capsys, monkeypatch):
    """A run whose power balance misses its tolerance: exit code 1, a CHECK FAILED line on stderr, the
    figures still printed and written with ``checks`` saying why (scenario stubbed: the CLI's verdict is
    what is tested; the real residual is checked by the slow tests)."""
    from el_tensegrity import scenarios

    def fake(model, p, **kw):
        assert kw["power_tol"] == 1e-6  # the CLI's tolerance reaches simulate (its PowerBalanceWarning)
        return object(), {"rest_com_height_m": 0.12, "final_kinetic_energy_J": 0.0, "contact_nodes": [0],
                          "cables_taut": 24, "n_cables": 24, "events": [], "power_balance_residual_J": 0.2,
                          "power_balance_relative": 3e-3, "n_steps": 10}

    monkeypatch.setitem(scenarios.SCENARIOS, "settle", fake)
    js = tmp_path / "s.json"
    assert main(["simulate", "--scenario", "settle", "--fidelity", "lumped", "--interpreted",
                 "--power-tol", "1e-6", "--json", str(js)]) == 1
    cap = capsys.readouterr()
    assert "CHECK FAILED: power_balance_relative = 3.000e-03 exceeds its tolerance 1.0e-06" in cap.err
    assert "power balance residual" in cap.out
    assert json.loads(js.read_text())["checks"]["power_balance_relative"] == \
        {"value": 3e-3, "tolerance": 1e-6, "passed": False}


@pytest.mark.slow
def test_simulate_settle_with_a_tolerance_it_cannot_meet_exits_1(tmp_path, capsys):
    """The real physics check: the settle run's power balance (5.9e-5 of its 2.5 J energy scale at rtol
    1e-6, inside the default 1e-4) is refused at --power-tol 1e-12."""
    js = tmp_path / "s.json"
    assert main(["simulate", "--scenario", "settle", "--power-tol", "1e-12", "--json", str(js)]) == 1
    c = json.loads(js.read_text())["checks"]["power_balance_relative"]
    assert not c["passed"] and 1e-12 < c["value"] < 1e-4
    assert "CHECK FAILED: power_balance_relative" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("name, rise_ref_m", [("codesign_design", 1.0568), ("codesign_design_identical_motors", None)])
def test_shipped_design_files_simulate_with_their_checks_passed(name, rise_ref_m, tmp_path):
    """The parameter files the docs ship (docs/figures/*.toml, the co-designed robots) replay with
    ``simulate --params`` at the default accuracy and pass its power-balance check: with the former Baumgarte
    rate 20 1/s pinned in the file the co-designed robot failed it (1.24e-4 against 1e-4, constraint drift;
    docs/performance.md, section 7). Its apex rise agrees with the rtol-1e-9 run (105.68 cm, measured) within
    0.5 %."""
    from pathlib import Path

    f = Path(__file__).resolve().parents[1] / "docs" / "figures" / f"{name}.toml"
    js = tmp_path / "d.json"
    assert main(["simulate", "--params", str(f), "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    assert d["checks"]["power_balance_relative"]["passed"], d["checks"]
    if rise_ref_m is not None:
        assert d["apex_rise_m"] == pytest.approx(rise_ref_m, rel=5e-3)


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--torque", "80"], "--torque = 80.0 n·m is not allowed"),
    (["simulate", "--torque", "nan"], "--torque = nan"),
    (["simulate", "--rtol", "0"], "argument --rtol: '0' is not allowed: must be a finite number in [1e-12, 0.001]"),
    (["simulate", "--rtol", "0.9"], "argument --rtol: '0.9' is not allowed"),
    (["simulate", "--power-tol", "-1"], "argument --power-tol: '-1' is not allowed"),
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
