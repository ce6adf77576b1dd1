"""The CLI's main job for issue 2 (`info`), its JSON, its errors; README and CI stay in step."""

import json
import re
from pathlib import Path

import pytest

from el_tensegrity.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_info_json(tmp_path, capsys):
    (tmp_path / "sub").mkdir()  # an output's folder must exist (a missing one is refused before computing)
    out = tmp_path / "sub" / "info.json"
    assert main(["info", "--duration", "0.1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["total_mass_kg"] == pytest.approx(3.98, abs=0.005)
    assert data["cable_rest_length_m"] == pytest.approx(0.1339, abs=5e-5)
    assert data["n_states"] == 108
    assert 0 <= data["energy_drift_rel"] < 1e-8
    c = data["checks"]
    assert c["energy_drift_rel"] == {"value": data["energy_drift_rel"], "tolerance": 1e-8, "passed": True}
    assert c["constraint_error_max_m"]["passed"] and c["constraint_error_max_m"]["tolerance"] == 1e-9
    assert "passive energy check" in capsys.readouterr().out
    assert not [p for p in out.parent.iterdir() if p.name != "info.json"]  # no temp files left


def test_info_exits_1_when_the_energy_check_fails(tmp_path, capsys):
    """A tolerance the passive run cannot meet (its drift is ~1e-11 over 0.05 s; 1e-13 is inside the
    allowed range): the physics says no, so the exit code is 1, stderr says which check failed, and the JSON
    records it."""
    out = tmp_path / "info.json"
    assert main(["info", "--duration", "0.05", "--energy-tol", "1e-13", "--json", str(out)]) == 1
    err = capsys.readouterr().err
    assert "CHECK FAILED: energy_drift_rel" in err and "constraint_error" not in err
    c = json.loads(out.read_text())["checks"]
    assert c["energy_drift_rel"]["passed"] is False and c["energy_drift_rel"]["tolerance"] == 1e-13
    assert c["energy_drift_rel"]["value"] > 1e-13 and c["constraint_error_max_m"]["passed"] is True


def test_info_lumped_standard(tmp_path):
    out = tmp_path / "info.json"
    assert main(["info", "--preset", "standard", "--fidelity", "lumped", "--duration", "0.1",
                 "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["n_states"] == 72 and data["params"]["cable_stiffness_N_per_m"] == 2500.0


def test_info_params_file(tmp_path):
    from el_tensegrity import preset, save_toml

    f = tmp_path / "robot.toml"
    save_toml(preset("optimal").replace(attached_mass_kg=0.5), f)
    out = tmp_path / "info.json"
    assert main(["info", "--params", str(f), "--duration", "0.05", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["leg_mass_kg"] == pytest.approx(0.5 + 0.04477, abs=1e-4)


@pytest.mark.parametrize("argv, message", [
    (["info", "--preset", "huge"], "huge"),
    (["info", "--duration", "-1"], "argument --duration: '-1' is not allowed: must be a finite number in (0, 1000]"),
    (["info", "--duration", "nan"], "argument --duration: 'nan' is not allowed"),
    (["info", "--energy-tol", "0"], "argument --energy-tol: '0' is not allowed: must be a finite number in [1e-14, 0.01]"),
])
def test_info_bad_input(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_info_bad_params_file(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("cable_stiffness_N_per_m = -5.0\n")
    assert main(["info", "--params", str(f)]) == 2
    assert "cable_stiffness_N_per_m" in capsys.readouterr().err


def test_readme_commands_match_ci():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    test_cmd = [ln for ln in ci.splitlines() if "pytest" in ln and "pip install" in ln][0].strip()
    assert test_cmd in readme
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    assert any("el-tensegrity" in b and "pip install ." in b for b in blocks[:2])
    assert any("pytest" in b for b in blocks[:2])


def test_parameter_docs_are_current():
    """docs/parameters.md is generated from the rule table; regenerate it when a field changes."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("mpt", ROOT / "docs" / "make_parameter_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert (ROOT / "docs" / "parameters.md").read_text() == mod.render(), \
        "docs/parameters.md is stale: run python docs/make_parameter_table.py"


def test_cache_command(tmp_path, monkeypatch, capsys):
    from el_tensegrity.codegen import cache_root

    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path / "c"))
    root = cache_root()
    assert str(root).startswith(str(tmp_path / "c"))
    (root / "entry1").mkdir(parents=True)
    (root / "entry1" / "lib.so").write_bytes(b"x" * 1000)
    assert main(["cache"]) == 0
    out = capsys.readouterr().out
    assert str(root) in out and "entry1" in out and "1 entries" in out
    assert main(["cache", "clear"]) == 0
    assert "removed 1 cache entry" in capsys.readouterr().out
    assert not any(root.iterdir())
