"""The standing fuzz harness (issue 11): designs drawn by hypothesis from the rule table's whole valid space
go through validation, form finding and a short release jump, and each ends either with a finite, checked
result or with a documented failure within its bounds — never a hang, a NaN or a traceback.

The default run tries a handful of seeded examples; ``-m slow`` many more.  ``benchmarks/fuzz.py`` runs
the same :func:`run_case` at scale in worker processes (with a hard timeout that detects hangs) and prints
the figures.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from el_tensegrity.params import preset
from el_tensegrity.params.sampling import sampling_box

_spec = importlib.util.spec_from_file_location("fuzz", Path(__file__).resolve().parents[1] / "benchmarks" / "fuzz.py")
fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzz)

#: Wall-clock bound of each stage in the tests (s); a case must end within it (plus a margin for the
#: checks after an interrupted call).
MAX_WALL_S = 60.0


def _field(r):
    if r.kind == "choice":
        return st.sampled_from(r.choices)
    if r.kind == "uniform":
        return st.floats(r.lo, r.hi, allow_nan=False, allow_infinity=False, exclude_min=r.lo == 0.0)
    log = st.floats(math.log(r.lo), math.log(r.hi), allow_nan=False, allow_infinity=False).map(math.exp)
    return st.one_of(st.just(0.0), log) if r.p_zero else log


@st.composite
def designs(draw, box: str = "wide"):
    """A field-valid design of the fuzz box (it may break a plausibility rule: that is a case too)."""
    base = preset("standard" if box == "wide" else "optimal")
    b = sampling_box(base=base, **fuzz.BOXES[box])
    values = base.to_dict()
    values.update({nm: draw(_field(r)) for nm, r in b.items()})
    for lo, hi in (("joint_min_deg", "joint_max_deg"), ("friction_mu_k", "friction_mu_s")):
        if values[lo] > values[hi]:
            values[lo], values[hi] = values[hi], values[lo]
    if values["joint_min_deg"] == values["joint_max_deg"] or values["attached_mass_offset_m"] >= values["leg_length_m"] / 2 \
            or values["bar_radius_m"] >= values["leg_length_m"] / 4:
        from hypothesis import assume

        assume(False)  # a point on a cross-field rule's boundary: not in the valid space
    return values


def _assert_documented(rec):
    assert rec["outcome"] in ("ok", "clear error"), rec
    if rec["outcome"] == "clear error":
        assert rec["kind"], rec
    for stage, wall in rec["wall_s"].items():
        assert wall < MAX_WALL_S + 30, (stage, rec)


_FAST = settings(max_examples=6, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow,
                                                                                           HealthCheck.filter_too_much])
_SLOW = settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow,
                                                                                            HealthCheck.filter_too_much])


@seed(11)
@_FAST
@given(designs("wide"))
def test_validation_and_form_finding_end_documented(values):
    _assert_documented(fuzz.run_case(values, jump=False, fidelity="lumped", max_wall_s=MAX_WALL_S))


@seed(12)
@_FAST
@given(designs("near"))
def test_form_finding_near_the_robot_ends_documented(values):
    _assert_documented(fuzz.run_case(values, jump=False, max_wall_s=MAX_WALL_S))


@seed(15)
@settings(max_examples=1, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(designs("near").filter(lambda v: v["gravity_m_s2"] > 0))
def test_release_jump_near_the_robot_ends_documented(values):
    """The default run's share of the jump fuzz: one design near the robot, 0.05 s after the release (the
    slow run: 25, and ``benchmarks/fuzz.py`` hundreds).  With gravity: a jump without it is refused before
    it runs (``test_a_jump_without_gravity_is_refused_before_it_runs``), which would make this one example
    a refusal."""
    rec = fuzz.run_case(values, jump=True, duration=0.05, max_wall_s=MAX_WALL_S)
    _assert_documented(rec)
    assert rec["stage"] == "jump" or rec["kind"] == "implausible", rec


@pytest.mark.slow
@seed(13)
@_SLOW
@given(designs("wide"))
def test_form_finding_fuzz_many(values):
    _assert_documented(fuzz.run_case(values, jump=False, max_wall_s=MAX_WALL_S))


@pytest.mark.slow
@seed(14)
@settings(max_examples=25, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(designs("near"))
def test_release_jump_fuzz(values):
    _assert_documented(fuzz.run_case(values, jump=True, duration=0.1, max_wall_s=MAX_WALL_S))


def test_checks_catch_a_silently_wrong_form_finding():
    """The harness's own check: a collapsed result that reports U, or a converged one with NaN coordinates,
    is 'silent wrong'."""
    import numpy as np

    from el_tensegrity.statics import formfind

    res = formfind(preset("optimal"), fidelity="lumped")
    assert fuzz.check_formfind(res) == []
    res.relaxed.q = np.full_like(res.relaxed.q, np.nan)
    assert any("non-finite" in b for b in fuzz.check_formfind(res))


def test_figures_tally():
    recs = [{"outcome": "ok", "kind": None, "wall_s": {"total": 1.0}},
            {"outcome": "clear error", "kind": "step budget", "wall_s": {"total": 3.0}},
            {"outcome": "hang", "kind": "hard timeout", "wall_s": {"total": 300.0}}]
    f = fuzz.figures(recs)
    assert f["inputs"] == 3 and f["ok"] == 1 and f["clear error"] == 1 and f["hang"] == 1 and f["crash"] == 0
    assert f["clear_error_kinds"] == {"step budget": 1} and f["wall_max_s"] == 300.0


def test_a_run_that_ends_airborne_has_no_flight_time_and_is_not_wrong():
    """``flight_time_s`` is None while the robot is still airborne (``landed`` False) — documented, not a
    silent wrong result; a None flight time of a run that landed is."""
    import types

    import numpy as np

    res = types.SimpleNamespace(x=np.zeros((3, 2)), power_residual=np.zeros(3), energy={"total": np.zeros(3)},
                                dissipated={"d": np.zeros(3)}, motor_work=np.zeros((3, 1)), energy_scale=1.0)
    model = types.SimpleNamespace(n_constraints=0)
    m = {"apex_rise_m": 0.1, "clearance_m": 0.05, "flight_time_s": None, "power_balance_relative": 1e-7,
         "rest_com_height_m": 0.2, "landed": False}
    assert fuzz.check_jump(model, None, res, m) == ([], None)
    assert fuzz.check_jump(model, None, res, {**m, "landed": True})[0] == ["metric flight_time_s = None"]
