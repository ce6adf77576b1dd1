"""The examples run (they are part of the documentation)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quickstart(capsys):
    out = _load("quickstart").main(duration=0.03)
    assert out["status"] == "converged"
    assert out["h_estimate_m"] == pytest.approx(1.7, abs=0.1)
    assert out["com_rise_m"] > 0.005  # the released legs push the body up
    # the default accuracy preset integrates the power balance to atol 1e-5 J (≈ 2e-5 of the energy scale
    # of a jump, docs/performance.md); the former rtol-1e-6/atol-1e-9 default gave ~1e-6
    assert out["power_balance_relative"] < 5e-5
    assert "form finding: converged" in capsys.readouterr().out
