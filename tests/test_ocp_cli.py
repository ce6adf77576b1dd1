"""``el-tensegrity optimize`` and ``simulate --torque-profile``: bad input exits 2 with the option named; the
full optimise → replay round trip is a slow test."""

import json

import pytest

from el_tensegrity.cli import main


@pytest.mark.parametrize("argv, word", [(["--knots", "2"], "--knots = 2"), (["--starts", "0"], "--starts = 0"),
                                        (["--json", "out.txt"], "--json"), (["--plot", "a.jpg"], "--plot")])
def test_optimize_refuses_bad_input(argv, word, capsys):
    assert main(["optimize", *argv]) == 2
    assert word in capsys.readouterr().err


def test_simulate_refuses_a_malformed_profile(tmp_path, capsys):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({"format": "el_tensegrity.torque_profile", "version": 1, "t_s": [0, 1]}))
    assert main(["simulate", "--torque-profile", str(p)]) == 2
    assert "torque_Nm" in capsys.readouterr().err


@pytest.mark.slow
def test_optimize_then_replay(tmp_path, capsys):
    prof = tmp_path / "best.json"
    rc = main(["optimize", "--phase", "release", "--actuator", "bidirectional", "--motor", "ideal", "--knots", "3",
               "--max-iter", "2", "--no-verify", "--json", str(prof)])
    assert rc in (0, 1) and prof.is_file()
    pred = json.loads(prof.read_text())["metrics"]["predicted"]["apex_rise_m"]
    out = tmp_path / "replay.json"
    assert main(["simulate", "--torque-profile", str(prof), "--rtol", "1e-8", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["apex_rise_m"] == pytest.approx(pred, rel=5e-3)
