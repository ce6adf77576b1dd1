"""The report's equations re-derived (derivations/report_equations.py): agreement, or the documented error."""

import importlib.util
from pathlib import Path

import pytest

spec = importlib.util.spec_from_file_location(
    "report_equations", Path(__file__).resolve().parents[1] / "derivations" / "report_equations.py")
report_equations = importlib.util.module_from_spec(spec)
spec.loader.exec_module(report_equations)

# eq 2.8 and 2.10: the report's end-node forces are half the virtual-work value (see the module)
REPORT_WRONG = {"2.8", "2.10"}


@pytest.mark.parametrize("check", report_equations.CHECKS, ids=lambda c: c.__name__)
def test_report_equation(check):
    r = report_equations.run_check(check)
    if r["eq"] in REPORT_WRONG:
        assert r["agree"] is False, r
        assert r["ours"] == pytest.approx(2.0, rel=1e-6)
    else:
        assert r["agree"] is True, r


def test_main_prints_table(capsys):
    assert report_equations.main() == 0
    assert "REPORT OFF" in capsys.readouterr().out
