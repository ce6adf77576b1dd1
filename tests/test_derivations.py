"""The report's equations re-derived (derivations/): every verdict, the numbers behind it, and that
docs/derivations.md is the page the checks generate.

The expected verdicts are written out here, independently of the checks: an equation that starts to agree
(or stops agreeing) with the report fails its test, and so does a check that confirms neither.
"""

import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from derivations import report_equations  # noqa: E402
from derivations.ch5_energy_balance import energy_runs  # noqa: E402
from derivations.common import optimal  # noqa: E402

LL2 = optimal().leg_length_m ** 2  # m², the factor lost in eq 5.11


def _stored_energy(v):
    """Eq 2.15–2.17: the motor's quasi-static work equals ΔV, the report's U exceeds it, and its E_c is −ΔE_c."""
    return (v["Ec_eq217_J"] == pytest.approx(-v["dE_cable_model_J"], rel=1e-12)
            and v["dE_cable_model_J"] < 0 < v["dE_torsion_model_J"]
            and v["W_quadrature_J"] == pytest.approx(v["dV_J"], rel=1e-9)
            and v["U_J"] + v["dE_gravity_J"] + v["dE_other_J"] == pytest.approx(v["W_quadrature_J"], rel=1e-9)
            and v["U_report_J"] > v["W_quadrature_J"])


#: check name -> (verdict: does the report's equation hold?, a condition on the check's numbers)
EXPECTED = {
    "check_eq_2_3_cable_length": (True, lambda v: v["err"] < 1e-15),
    "check_eq_2_4_rest_length": (True, lambda v: abs(v["ours_m"] - 0.1339) < 5e-5 < abs(v["literal_m"] - 0.1339)),
    "check_eq_2_6_law_of_cosines": (True, lambda v: max(v["err_half"], v["err_last_full"]) < 1e-12),
    "check_eq_2_8_torsion_force": (False, lambda v: v["ratio"] == pytest.approx(2.0, rel=1e-6)),
    "check_eq_2_10_motor_force": (False, lambda v: v["ratio"] == pytest.approx(2.0, rel=1e-9)),
    "check_eq_2_13_2_14_jumping_angle": (True, lambda v: max(v["err_random_deg"], v["err_constructed_deg"],
                                                             v["err_statics_deg"]) < 1e-9
                                         and v["rel_err_atan2_small"] < 1e-9 < v["rel_err_acos_small"]
                                         and v["jointed_compressed"] > v["jointed_relaxed"]),
    "check_eq_2_15_2_16_torsion_energy": (True, lambda v: v["err"] < 1e-12),
    "check_eq_2_17_cable_sign": (False, _stored_energy),
    "check_eq_2_18_vertical_share": (False, lambda v: v["err"] < 1e-14 and v["sin_theta"] < 1),
    "check_eq_2_19_height_estimate": (True, lambda v: v["h_statics_m"] == pytest.approx(
        v["U_J"] * math.sin(math.radians(v["theta_deg"])) / v["mg_N"], rel=1e-12)
        and v["h_ballistic_m"] < v["h_statics_m"] < v["h_report_sign_m"]),
    "check_eq_3_1_cable_damping": (True, lambda v: max(v["err_force"], v["err_power"]) < 1e-12),
    "check_eq_3_2_joint_rate": (True, lambda v: v["err"] < 1e-10),
    "check_eq_5_5_5_9_gravity": (True, lambda v: max(v["err_value"], v["err_grad"]) < 1e-12),
    "check_eq_5_6_5_7_5_10_cables": (True, lambda v: v["err"] < 1e-12),
    "check_eq_5_8_torsion_energy": (False, lambda v: max(v["err_line1"], v["err_line2"]) < 1e-12
                                    and min(v["err_literal"]) > 0.1),
    "check_eq_5_11_torsion_gradient": (False, lambda v: v["ratio"] == pytest.approx(LL2, rel=1e-10)
                                       and v["err_fixed"] < 1e-12),
    "check_acos_derivative": (False, lambda v: not math.isfinite(v["report_dalpha_dd"])
                              and math.isnan(v["report_alpha_beyond"])
                              and math.isfinite(v["ours_grad_lumped"]) and math.isfinite(v["ours_grad_jointed"])
                              and v["err_atan2_near_straight"] < 1e-12 < v["err_acos_near_straight"]),
    "check_eq_5_2_5_3_angular_velocity": (False, lambda v: max(v["ratio_err"], v["err_h"]) < 1e-14),
    "check_eq_5_12_rigid_rod": (True, lambda v: v["err"] < 1e-14),
    "check_eq_5_12_report_kinetic_energy": (False, lambda v: v["T_folding_report"] < 1e-14
                                            and v["T_folding_jointed"] > v["T_folding_lumped"] > 0
                                            and v["err_rigid"] < 1e-12),
    "check_eq_5_13_momentum_and_mass_matrix": (True, lambda v: max(v["err_momentum"], v["err_mass"]) < 1e-12),
    "check_eq_5_13_velocity_terms": (False, lambda v: v["err_derived"] < 1e-12 < 1e-3 < v["err_printed"]
                                     and v["degree_difference"] > 3.5),
    "check_mass_matrix_rank": (False, lambda v: set(v["ranks"]) == {30} and v["force_outside_null"] < 1e-10
                               and v["ours_min_eig"] > 0),
    "check_eq_5_4_missing_term": (False, lambda v: v["err_mass"] < 1e-14 and v["err_dynamics"] < 1e-10
                                  and v["err_power_identity"] < 1e-10 and v["rel_dTdq"] > 1e-3),
    "check_energy_balance_as_written": (False, lambda v: v["ours"]["drift_rel"] < 1e-9
                                        and v["report"]["drift_rel"][0] > 1e5 * v["ours"]["drift_rel"]
                                        and v["report"]["alpha_max_deg"][-1] > 160 > v["ours"]["alpha_max_deg"]
                                        and v["report"]["balance_rel"] < 1e-6
                                        and v["report"]["W_null_J"][0] > 0.99 * v["report"]["dE_J"][0]),
    "check_energy_balance_variable_mass": (False, lambda v: v["variable_M"]["complete"]["drift_rel"] < 1e-9
                                           and v["variable_M"]["eq_5_4"]["drift_rel"]
                                           > 100 * v["variable_M"]["complete"]["drift_rel"]),
    "check_eq_5_16_5_18_leg_constraints": (False, lambda v: v["ratio_range"] == pytest.approx((2.0, 2.0), rel=1e-12)
                                           and v["err_518"] < 1e-12 and v["err_ours"] < 1e-12
                                           and v["d_zero_m"] > optimal().leg_length_m),
    "check_eq_6_1_ours": (True, lambda v: max(v["err_value"], v["err_grad"]) < 1e-12),
    "check_eq_6_1_walls": (False, lambda v: v["walls_printed_deg"][1] is None
                           and v["walls_squared_deg"][0] == pytest.approx(optimal().joint_min_deg, abs=1e-9)
                           and v["walls_squared_deg"][1] == pytest.approx(optimal().joint_max_deg, abs=1e-9)),
    "check_eq_6_1_gradient": (False, lambda v: v["err_fixed"] < 1e-12 and v["err_report"] > 0.5),
}


def test_every_check_has_an_expected_verdict():
    assert sorted(EXPECTED) == sorted(c.__name__ for c in report_equations.CHECKS)


@pytest.mark.parametrize("check", report_equations.CHECKS, ids=lambda c: c.__name__)
def test_verdict(check):
    r = check()
    agree, condition = EXPECTED[check.__name__]
    assert r.agree is agree, r
    assert condition(r.values), r


def test_docs_derivations_is_current():
    """docs/derivations.md is generated by the checks; regenerate it when a check changes."""
    page = report_equations.render(report_equations.run_all())
    assert (ROOT / "docs" / "derivations.md").read_text(encoding="utf-8") == page, \
        "docs/derivations.md is stale: run python -m derivations.report_equations --write"


def test_docs_index_links_the_page():
    assert "(derivations.md)" in (ROOT / "docs" / "index.md").read_text(encoding="utf-8")


def test_main_prints_the_table(capsys):
    assert report_equations.main([]) == 0
    out = capsys.readouterr().out
    assert "report off" in out and "agrees" in out


@pytest.mark.slow
def test_energy_drifts_do_not_depend_on_the_integrator_tolerance():
    """The report's energy errors are properties of its equations, not of the integrator: 10× looser
    tolerances leave them unchanged, while the drift of the complete equations stays at the integrator's level."""
    tight, loose = energy_runs(), energy_runs(1e-10)
    assert loose["report"]["dE_J"][0] == pytest.approx(tight["report"]["dE_J"][0], rel=1e-6)
    for runs in (tight, loose):
        v = runs["variable_M"]
        assert v["eq_5_4"]["drift_rel"] > 100 * max(v["complete"]["drift_rel"], runs["ours"]["drift_rel"])
    assert loose["variable_M"]["eq_5_4"]["drift_rel"] == pytest.approx(
        tight["variable_M"]["eq_5_4"]["drift_rel"], rel=1e-2)
