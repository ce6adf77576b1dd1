"""Tests for el_tensegrity.params (validated robot parameters, presets, TOML I/O)."""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from el_tensegrity.params import params as P
from el_tensegrity.params import (
    CROSS_RULES,
    FIELD_RULES,
    ImplausibleParameters,
    PRESETS,
    ParameterError,
    Params,
    damping_from_ratio,
    dumps_toml,
    load_toml,
    loads_toml,
    preset,
    reduced_mass,
    save_toml,
)

NUMERIC = [name for name, rule in FIELD_RULES.items() if rule.kind == "real"]
CHOICE = [name for name, rule in FIELD_RULES.items() if rule.kind == "choice"]


# --------------------------------------------------------------------------
# rule table / documentation
# --------------------------------------------------------------------------


def test_rule_table_covers_every_field():
    assert list(FIELD_RULES) == [f.name for f in dataclasses.fields(Params)]
    assert len(FIELD_RULES) == 41
    for name, rule in FIELD_RULES.items():
        assert rule.doc, name
        assert rule.kind == "choice" or rule.unit, name


# The brief's field list, written out independently of the module's rule table,
# so that a wrong default or bound in the table fails here:
# name -> (default, allowed range as Rule.describe() words it, unit)
SPEC = {
    "leg_length_m": (0.30, "> 0", "m"),
    "bar_radius_m": (0.005, "> 0", "m"),
    "bar_density_kg_m3": (1900.0, "> 0", "kg/m^3"),
    "attached_mass_kg": (0.618, ">= 0", "kg"),
    "attached_mass_placement": ("point", "one of 'point', 'uniform'", ""),
    "attached_mass_offset_m": (0.02, ">= 0", "m"),
    "other_attached_mass_kg": (None, ">= 0 or None", "kg"),
    "joint_stiffness_Nm_per_rad": (50.0, "> 0", "N·m/rad"),
    "pair_joint_stiffness_Nm_per_rad": (None, "> 0 or None", "N·m/rad"),
    "cable_stiffness_N_per_m": (2500.0, "> 0", "N/m"),
    "rest_angle_deg": (160.0, "in (0, 180]", "deg"),
    "cable_prestrain": (0.20, "in [0, 1)", "-"),
    "cable_rest_length_m": (None, "> 0 or None", "m"),
    "cable_damping_Ns_per_m": (2.0, ">= 0", "N·s/m"),
    "joint_damping_Nms_per_rad": (0.01, ">= 0", "N·m·s/rad"),
    "roll_stiffness_Nm_per_rad": (30.0, ">= 0", "N·m/rad"),
    "roll_damping_Nms_per_rad": (0.05, ">= 0", "N·m·s/rad"),
    "joint_max_deg": (160.0, "in (0, 180]", "deg"),
    "joint_min_deg": (30.0, "in (0, 180]", "deg"),
    "limit_steepness_per_rad": (200.0, "> 0", "1/rad"),
    "limit_energy_J": (0.01, "> 0", "J"),
    "motor_torque_Nm": (50.0, ">= 0", "N·m"),
    "motor_torque_limit_Nm": (50.0, "> 0", "N·m"),
    "motor_actuator": ("winding", "one of 'winding', 'bidirectional'", ""),
    "motor_envelope": ("envelope", "one of 'envelope', 'ideal'", ""),
    "motor_stall_torque_Nm": (361.0, "> 0", "N·m"),
    "motor_no_load_speed_rad_s": (3.466, "> 0", "rad/s"),
    "motor_power_limit_W": (136.0, "> 0", "W"),
    "gravity_m_s2": (9.81, ">= 0", "m/s^2"),
    "ground_stiffness": (4.0e6, "> 0", "N/m^ground_exponent"),
    "ground_exponent": (1.5, ">= 1", "-"),
    "ground_damping_s_per_m": (1.0, ">= 0", "s/m"),
    "friction_mu_s": (0.45, ">= 0", "-"),
    "friction_mu_k": (0.35, ">= 0", "-"),
    "stribeck_velocity_m_s": (0.2, "> 0", "m/s"),
    "stribeck_exponent": (2.0, "> 0", "-"),
    "friction_reg_velocity_m_s": (1.0e-3, "> 0", "m/s"),
    "member_contact_stiffness_N_per_m": (2.0e4, "> 0", "N/m"),
    "member_contact_damping_Ns_per_m": (5.0, ">= 0", "N·s/m"),
    "stabilisation_rate_per_s": (200.0, ">= 0", "1/s"),
    "cable_smoothing_m": (1.0e-3, "> 0", "m"),
}


@pytest.mark.parametrize("name", list(SPEC))
def test_rule_table_matches_spec(name):
    default, allowed, unit = SPEC[name]
    assert getattr(Params(), name) == default
    expected = f"must be {allowed}" + (f" ({unit})" if unit else "")
    assert FIELD_RULES[name].describe() == expected


def test_spec_lists_every_field():
    assert list(SPEC) == list(FIELD_RULES)


def test_class_docstring_has_one_line_per_field():
    doc = Params.__doc__
    for name, rule in FIELD_RULES.items():
        lines = [ln for ln in doc.splitlines() if ln.strip().startswith(name + " = ")]
        assert len(lines) == 1, name
        assert rule.doc in lines[0]
        assert rule.describe().removeprefix("must be ") in lines[0]


def test_module_docstring_states_units_and_conventions():
    doc = P.__doc__
    for word in ("SI", "degrees", "interior", "180", "damping_from_ratio", "sqrt(k * m_eff)"):
        assert word in doc


# --------------------------------------------------------------------------
# defaults and derived quantities
# --------------------------------------------------------------------------


def test_standard_defaults_table_2_1():
    p = Params()
    assert p == preset("standard")
    assert p.leg_length_m == 0.30
    assert p.joint_stiffness_Nm_per_rad == 50.0
    assert p.cable_stiffness_N_per_m == 2500.0
    assert p.rest_angle_deg == 160.0
    assert p.cable_prestrain == 0.20
    assert p.motor_torque_Nm == 50.0
    assert p.cable_rest_length_m is None


def test_bar_leg_and_total_mass():
    p = Params()
    assert p.bar_mass_kg == pytest.approx(0.04477, abs=5e-6)
    assert p.bar_mass_kg == pytest.approx(1900 * math.pi * 0.005**2 * 0.30, rel=1e-12)
    assert p.leg_mass_kg == pytest.approx(0.6628, abs=5e-5)
    assert p.total_mass_kg() == pytest.approx(3.98, abs=0.01)
    assert p.total_mass_kg(4) == pytest.approx(4 * p.leg_mass_kg)
    assert p.half_bar_length_m == pytest.approx(0.15)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "6"])
def test_total_mass_rejects_bad_leg_count(bad):
    with pytest.raises(ParameterError, match="n_legs"):
        Params().total_mass_kg(bad)


def test_radian_helpers_and_rest_end_distance():
    p = Params()
    assert p.rest_angle_rad == pytest.approx(math.radians(160))
    assert p.joint_max_rad == pytest.approx(math.radians(160))
    assert p.joint_min_rad == pytest.approx(math.radians(30))
    assert p.rest_end_distance_m == pytest.approx(0.30 * math.sin(math.radians(80)))
    # a straight leg has its end nodes a full leg length apart
    assert p.replace(rest_angle_deg=180).rest_end_distance_m == pytest.approx(0.30)


def test_optimal_cable_rest_length_eq24_table_2_2():
    o = preset("optimal")
    assert o.cable_rest_length_eq24_m == pytest.approx(0.1339, abs=5e-5)
    assert o.cable_rest_length_eq24_m == pytest.approx(0.13388, abs=5e-6)
    assert o.cable_rest_length_effective_m == o.cable_rest_length_eq24_m
    # the literal reading of eq. 2.4 (l_l instead of the end-node distance) does NOT match
    assert o.cable_rest_length_literal_m == pytest.approx(0.1359, abs=5e-5)
    assert abs(o.cable_rest_length_literal_m - 0.1339) > 5e-4


def test_explicit_cable_rest_length_overrides():
    p = Params(cable_rest_length_m=0.12)
    assert p.cable_rest_length_effective_m == 0.12
    assert p.cable_rest_length_eq24_m == pytest.approx(Params().cable_rest_length_eq24_m)
    assert "override" in p.summary()["cable_rest_length_source"]
    assert Params().summary()["cable_rest_length_source"] == "eq. 2.4"


def test_summary_contains_main_and_derived_values():
    s = preset("optimal").summary()
    for key in ("bar_mass_kg", "leg_mass_kg", "total_mass_kg", "rest_end_distance_m",
                "cable_rest_length_eq24_m", "cable_rest_length_effective_m",
                "joint_stiffness_Nm_per_rad", "cable_stiffness_N_per_m", "cable_prestrain"):
        assert key in s
    assert s["total_mass_kg"] == pytest.approx(3.98, abs=0.01)
    assert s["cable_rest_length_effective_m"] == pytest.approx(0.13388, abs=5e-6)


# --------------------------------------------------------------------------
# presets
# --------------------------------------------------------------------------


def test_presets():
    assert set(PRESETS) == {"standard", "optimal"}
    o, s = preset("optimal"), preset("standard")
    assert (o.joint_stiffness_Nm_per_rad, o.cable_stiffness_N_per_m, o.cable_prestrain) == (
        35.0, 1200.0, 0.26)
    assert o.motor_torque_Nm == 50.0
    differing = {k for k in FIELD_RULES if getattr(o, k) != getattr(s, k)}
    assert differing == {"joint_stiffness_Nm_per_rad", "cable_stiffness_N_per_m",
                         "cable_prestrain"}


def test_unknown_preset_lists_allowed_names():
    with pytest.raises(ParameterError) as ei:
        preset("fastest")
    msg = str(ei.value)
    assert "'fastest'" in msg and "standard" in msg and "optimal" in msg


def test_presets_are_read_only():
    with pytest.raises(TypeError):
        PRESETS["mine"] = Params()  # type: ignore[index]


# --------------------------------------------------------------------------
# per-field validation, driven by the rule table
# --------------------------------------------------------------------------


def _outside_values(rule):
    """Values just outside each bound of a numeric rule."""
    out = []
    if rule.gt is not None:
        out.append(float(rule.gt))
    if rule.ge is not None:
        out.append(math.nextafter(float(rule.ge), -math.inf))
    if rule.lt is not None:
        out.append(float(rule.lt))
    if rule.le is not None:
        out.append(math.nextafter(float(rule.le), math.inf))
    return out


def _inside_values(rule):
    """Values on/just inside each bound (must pass the per-field rule)."""
    out = []
    if rule.gt is not None:
        out.append(math.nextafter(float(rule.gt), math.inf))
    if rule.ge is not None:
        out.append(float(rule.ge))
    if rule.lt is not None:
        out.append(math.nextafter(float(rule.lt), -math.inf))
    if rule.le is not None:
        out.append(float(rule.le))
    return out


BAD_CASES = []
for _name in NUMERIC:
    _rule = FIELD_RULES[_name]
    _cases = [("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf),
              ("str", "1.0"), ("bool", True), ("boolF", False), ("list", [1.0])]
    if not _rule.optional:
        _cases.append(("None", None))
    _cases += [(f"outside{i}", v) for i, v in enumerate(_outside_values(_rule))]
    BAD_CASES += [pytest.param(_name, v, id=f"{_name}-{tag}") for tag, v in _cases]
for _name in CHOICE:
    BAD_CASES += [pytest.param(_name, v, id=f"{_name}-{i}")
                  for i, v in enumerate(["Point", "", 1.0, None, True])]


def test_every_numeric_rule_has_a_bound():
    for name in NUMERIC:
        assert _outside_values(FIELD_RULES[name]), name


@pytest.mark.parametrize("name,value", BAD_CASES)
def test_bad_value_rejected_with_named_field_and_value(name, value):
    with pytest.raises(ParameterError) as ei:
        Params(**{name: value})
    msg = str(ei.value)
    assert ei.value.field == name
    assert msg.startswith(f"{name} = {value!r} is not allowed")
    assert FIELD_RULES[name].describe() in msg
    assert isinstance(ei.value, ValueError)


@pytest.mark.parametrize("name", NUMERIC)
def test_boundary_values_pass_the_field_rule(name):
    rule = FIELD_RULES[name]
    for v in _inside_values(rule):
        assert rule.check(name, v) == v


INTEGRAL_DEFAULTS = [n for n in NUMERIC
                     if getattr(Params(), n) is not None and getattr(Params(), n).is_integer()]


@pytest.mark.parametrize("name", INTEGRAL_DEFAULTS)
def test_int_accepted_and_stored_as_float(name):
    default = getattr(Params(), name)
    p = Params(**{name: int(default)})
    assert type(getattr(p, name)) is float
    assert getattr(p, name) == default


def test_optional_cable_rest_length():
    assert Params(cable_rest_length_m=None).cable_rest_length_m is None
    assert Params(cable_rest_length_m=1).cable_rest_length_m == 1.0
    with pytest.raises(ParameterError, match=r"cable_rest_length_m = 0\.0 is not allowed"):
        Params(cable_rest_length_m=0.0)


def test_uniform_placement_accepted():
    assert Params(attached_mass_placement="uniform").attached_mass_placement == "uniform"


def test_error_message_example_from_spec():
    with pytest.raises(ParameterError) as ei:
        Params(cable_stiffness_N_per_m=-1.0)
    assert str(ei.value) == "cable_stiffness_N_per_m = -1.0 is not allowed: must be > 0 (N/m)"


def test_params_is_frozen():
    p = Params()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.leg_length_m = 1.0  # type: ignore[misc]


# --------------------------------------------------------------------------
# cross-field rules
# --------------------------------------------------------------------------

CROSS_CASES = [
    # (field named in the error, violating changes, satisfying changes)
    ("joint_min_deg", {"joint_min_deg": 160.0}, {"joint_min_deg": 159.9}),
    ("joint_min_deg", {"joint_max_deg": 29.0}, {"joint_max_deg": 30.1}),
    ("friction_mu_k", {"friction_mu_k": 0.46}, {"friction_mu_k": 0.45}),
    ("friction_mu_k", {"friction_mu_s": 0.3}, {"friction_mu_s": 0.35}),
    ("motor_torque_Nm", {"motor_torque_Nm": 50.5}, {"motor_torque_Nm": 50.0}),
    ("motor_torque_Nm", {"motor_torque_limit_Nm": 40.0},
     {"motor_torque_limit_Nm": 40.0, "motor_torque_Nm": 40.0}),
    ("attached_mass_offset_m", {"attached_mass_offset_m": 0.15},
     {"attached_mass_offset_m": 0.1499}),
    ("attached_mass_offset_m", {"leg_length_m": 0.04}, {"leg_length_m": 0.0401}),
    ("bar_radius_m", {"bar_radius_m": 0.075}, {"bar_radius_m": 0.0749}),
    ("bar_radius_m", {"leg_length_m": 0.02, "attached_mass_offset_m": 0.0},
     {"leg_length_m": 0.0201, "attached_mass_offset_m": 0.0, "bar_radius_m": 0.005}),
]


@pytest.mark.parametrize("name,bad,good", CROSS_CASES)
def test_cross_field_rules(name, bad, good):
    with pytest.raises(ParameterError) as ei:
        Params(**bad)
    assert ei.value.field == name
    assert str(ei.value).startswith(f"{name} = ")
    assert "is not allowed: must be" in str(ei.value)
    Params(**good)  # the neighbouring valid value passes


def test_every_cross_rule_is_tested():
    assert {r.name for r in CROSS_RULES} == {c[0] for c in CROSS_CASES}


def test_cross_rule_message_contains_bound():
    with pytest.raises(ParameterError) as ei:
        Params(bar_radius_m=0.1)
    assert str(ei.value) == "bar_radius_m = 0.1 is not allowed: must be < leg_length_m/4 = 0.075 (m)"


# --------------------------------------------------------------------------
# replace / to_dict / from_dict
# --------------------------------------------------------------------------


def test_replace_returns_new_validated_params():
    p = Params()
    q = p.replace(cable_stiffness_N_per_m=1200, cable_prestrain=0.26,
                  joint_stiffness_Nm_per_rad=35)
    assert q == preset("optimal")
    assert p == Params()  # unchanged
    with pytest.raises(ParameterError, match="leg_length_m = -1 is not allowed"):
        p.replace(leg_length_m=-1)
    with pytest.raises(ParameterError, match="joint_min_deg"):
        p.replace(joint_max_deg=20.0)


def test_replace_unknown_name_lists_allowed():
    with pytest.raises(ParameterError) as ei:
        Params().replace(leg_lenght_m=0.3)
    msg = str(ei.value)
    assert "'leg_lenght_m'" in msg
    for name in FIELD_RULES:
        assert name in msg


def test_to_dict_from_dict_round_trip():
    p = Params(cable_rest_length_m=0.1, attached_mass_placement="uniform")
    d = p.to_dict()
    assert list(d) == list(FIELD_RULES)
    assert Params.from_dict(d) == p
    # missing keys come from the base
    assert Params.from_dict({"cable_prestrain": 0.26, "cable_stiffness_N_per_m": 1200.0,
                             "joint_stiffness_Nm_per_rad": 35.0}) == preset("optimal")
    assert Params.from_dict({}, base=preset("optimal")) == preset("optimal")


def test_from_dict_rejects_unknown_keys_and_wrong_types():
    with pytest.raises(ParameterError) as ei:
        Params.from_dict({"leg_length_m": 0.3, "foo": 1, "bar": 2})
    assert "'foo'" in str(ei.value) and "'bar'" in str(ei.value)
    with pytest.raises(ParameterError) as ei:
        Params.from_dict({"cable_prestrain": "0.2"})
    assert ei.value.field == "cable_prestrain"
    assert "cable_prestrain = '0.2'" in str(ei.value)
    with pytest.raises(ParameterError):
        Params.from_dict([("leg_length_m", 0.3)])  # type: ignore[arg-type]


# --------------------------------------------------------------------------
# damping helpers
# --------------------------------------------------------------------------


def test_damping_from_ratio():
    m_eff = reduced_mass(0.3, 0.6)
    assert m_eff == pytest.approx(0.2)
    assert damping_from_ratio(0.1, 2500.0, m_eff) == pytest.approx(0.1 * 2 * math.sqrt(500.0))
    assert damping_from_ratio(0, 50.0, 1e-3) == 0.0
    # critical damping of a 1 kg / 1 N/m oscillator is 2 N·s/m
    assert damping_from_ratio(1.0, 1.0, 1.0) == pytest.approx(2.0)


@pytest.mark.parametrize("args,name", [
    ((-0.1, 1.0, 1.0), "zeta"),
    ((math.nan, 1.0, 1.0), "zeta"),
    (("0.1", 1.0, 1.0), "zeta"),
    ((0.1, 0.0, 1.0), "stiffness"),
    ((0.1, math.inf, 1.0), "stiffness"),
    ((0.1, 1.0, -2.0), "effective_inertia"),
    ((0.1, 1.0, True), "effective_inertia"),
])
def test_damping_from_ratio_validates(args, name):
    with pytest.raises(ParameterError) as ei:
        damping_from_ratio(*args)
    assert ei.value.field == name
    assert str(ei.value).startswith(f"{name} = ")


def test_reduced_mass_validates():
    with pytest.raises(ParameterError, match="m2"):
        reduced_mass(1.0, 0.0)


# --------------------------------------------------------------------------
# TOML
# --------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_toml_round_trip_presets(tmp_path, name):
    p = preset(name)
    f = tmp_path / f"{name}.toml"
    save_toml(p, f)
    assert load_toml(f) == p
    assert load_toml(str(f)) == p
    assert loads_toml(dumps_toml(p)) == p


def test_toml_round_trip_non_default_values(tmp_path):
    p = Params(cable_rest_length_m=0.1234567890123, attached_mass_placement="uniform",
               gravity_m_s2=0, friction_reg_velocity_m_s=1.2345e-7,
               ground_stiffness=1.0e16, leg_length_m=0.1 + 0.2)
    f = tmp_path / "p.toml"
    save_toml(p, f)
    q = load_toml(f)
    assert q == p
    assert q.leg_length_m == 0.1 + 0.2  # exact, not 0.3


_finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def random_params(draw):
    leg = draw(st.floats(0.05, 2.0, **_finite))
    jmax = draw(st.floats(1.0, 180.0, **_finite))
    mu_s = draw(st.floats(0.0, 2.0, **_finite))
    limit = draw(st.floats(1e-3, 500.0, **_finite))
    values = dict(
        leg_length_m=leg,
        bar_radius_m=draw(st.floats(1e-4, 0.0124, **_finite)),
        attached_mass_offset_m=draw(st.floats(0.0, 0.0249, **_finite)),
        attached_mass_placement=draw(st.sampled_from(["point", "uniform"])),
        cable_stiffness_N_per_m=draw(st.floats(1e-3, 1e7, **_finite)),
        cable_prestrain=draw(st.floats(0.0, 1.0, exclude_max=True, **_finite)),
        rest_angle_deg=draw(st.floats(0.0, 180.0, exclude_min=True, **_finite)),
        cable_rest_length_m=draw(st.none() | st.floats(1e-6, 10.0, **_finite)),
        joint_max_deg=jmax,
        joint_min_deg=draw(st.floats(0.0, jmax, exclude_min=True, exclude_max=True,
                                     **_finite)),
        friction_mu_s=mu_s,
        friction_mu_k=draw(st.floats(0.0, mu_s, **_finite)),
        motor_torque_limit_Nm=limit,
        motor_torque_Nm=draw(st.floats(0.0, limit, **_finite)),
        gravity_m_s2=draw(st.floats(0.0, 30.0, **_finite)),
        stabilisation_rate_per_s=draw(st.floats(0.0, 1e4, **_finite)),
        cable_smoothing_m=draw(st.floats(1e-9, 1.0, **_finite)),
    )
    try:
        return Params(**values)
    except ImplausibleParameters:  # e.g. a 0.1 mm bar holding 0.6 kg at its joint: not a valid design
        assume(False)


@settings(max_examples=60, deadline=None)
@given(random_params())
def test_toml_round_trip_random(p):
    assert loads_toml(dumps_toml(p)) == p
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "rand.toml"
        save_toml(p, f)
        assert load_toml(f) == p
        assert os.listdir(d) == ["rand.toml"]
    assert Params.from_dict(p.to_dict()) == p


def test_toml_preset_key_and_overrides(tmp_path):
    f = tmp_path / "o.toml"
    f.write_text('preset = "optimal"\ncable_prestrain = 0.3\nmotor_torque_Nm = 40\n')
    p = load_toml(f)
    assert p == preset("optimal").replace(cable_prestrain=0.3, motor_torque_Nm=40.0)
    f.write_text('cable_prestrain = 0.26\n')
    assert load_toml(f) == preset("standard").replace(cable_prestrain=0.26)
    f.write_text("")
    assert load_toml(f) == Params()


def test_toml_unknown_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("leg_length_m = 0.3\ncable_stifness_N_per_m = 1200.0\n")
    with pytest.raises(ParameterError) as ei:
        load_toml(f)
    msg = str(ei.value)
    assert "'cable_stifness_N_per_m'" in msg and str(f) in msg
    assert "cable_stiffness_N_per_m" in msg  # allowed names are listed


def test_toml_table_is_an_unknown_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[geometry]\nleg_length_m = 0.3\n")
    with pytest.raises(ParameterError, match="'geometry'"):
        load_toml(f)


def test_toml_syntax_error_names_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("leg_length_m = = 0.3\n")
    with pytest.raises(ParameterError) as ei:
        load_toml(f)
    assert str(f) in str(ei.value)
    assert "invalid TOML" in str(ei.value)


@pytest.mark.parametrize("line,name", [
    ('leg_length_m = "0.3"', "leg_length_m"),
    ("cable_prestrain = true", "cable_prestrain"),
    ("rest_angle_deg = 200.0", "rest_angle_deg"),
    ("ground_exponent = nan", "ground_exponent"),
    ("friction_mu_s = inf", "friction_mu_s"),
    ('attached_mass_placement = "spread"', "attached_mass_placement"),
    ("joint_min_deg = 170.0", "joint_min_deg"),
])
def test_toml_bad_values_name_file_and_field(tmp_path, line, name):
    f = tmp_path / "v.toml"
    f.write_text(line + "\n")
    with pytest.raises(ParameterError) as ei:
        load_toml(f)
    assert ei.value.field == name
    assert str(f) in str(ei.value) and name in str(ei.value)


@pytest.mark.parametrize("text", ['preset = "fastest"\n', "preset = 3\n"])
def test_toml_bad_preset(tmp_path, text):
    f = tmp_path / "p.toml"
    f.write_text(text)
    with pytest.raises(ParameterError) as ei:
        load_toml(f)
    assert "standard" in str(ei.value) and "optimal" in str(ei.value)
    assert str(f) in str(ei.value)


def test_toml_missing_file_raises_oserror(tmp_path):
    with pytest.raises(OSError):
        load_toml(tmp_path / "nope.toml")


# --------------------------------------------------------------------------
# atomic write
# --------------------------------------------------------------------------


def test_save_leaves_no_temp_files_and_overwrites(tmp_path):
    f = tmp_path / "p.toml"
    save_toml(Params(), f)
    save_toml(preset("optimal"), f)
    assert sorted(os.listdir(tmp_path)) == ["p.toml"]
    assert load_toml(f) == preset("optimal")


def test_save_fsyncs_and_replaces(tmp_path, monkeypatch):
    calls = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace",
                        lambda a, b: (calls.append(("replace", Path(a).parent)),
                                      real_replace(a, b))[1])
    save_toml(Params(), tmp_path / "p.toml")
    assert calls[0] == "fsync"  # data synced before the rename
    assert ("replace", tmp_path) in calls  # temp file lives in the target directory


def test_save_failure_keeps_old_file_and_removes_temp(tmp_path, monkeypatch):
    f = tmp_path / "p.toml"
    save_toml(Params(), f)
    before = f.read_bytes()

    def boom(a, b):
        raise OSError("disk on fire")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk on fire"):
        save_toml(preset("optimal"), f)
    assert f.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["p.toml"]


def test_save_rejects_non_params(tmp_path):
    with pytest.raises(ParameterError):
        save_toml({"leg_length_m": 0.3}, tmp_path / "x.toml")  # type: ignore[arg-type]
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------
# numerics fields and the runtime vector
# --------------------------------------------------------------------------


def test_numerics_fields_survive_toml_and_fill_the_runtime_vector(tmp_path):
    """The Baumgarte rate and the cable smoothing width are Params fields: a TOML file keeps them and the
    runtime vector takes them (before, they were keyword arguments lost in a round trip)."""
    from el_tensegrity.params import parameter_vector
    from el_tensegrity.params.layout import make_layout
    from el_tensegrity.topology import icosahedron

    p = Params(stabilisation_rate_per_s=35.5, cable_smoothing_m=2.5e-4)
    f = tmp_path / "num.toml"
    save_toml(p, f)
    q = load_toml(f)
    assert q.stabilisation_rate_per_s == 35.5 and q.cable_smoothing_m == 2.5e-4
    t = icosahedron()
    lay = make_layout(t)
    vals = lay.unpack(parameter_vector(q, t))
    assert vals["stabilisation_rate"][0] == 35.5 and vals["cable_smoothing"][0] == 2.5e-4
    # the keyword arguments still override the fields, checked by the same rules
    vals = lay.unpack(parameter_vector(q, t, stabilisation_rate=7.0, cable_smoothing=1e-5))
    assert vals["stabilisation_rate"][0] == 7.0 and vals["cable_smoothing"][0] == 1e-5
    with pytest.raises(ParameterError, match=r"cable_smoothing = 0 is not allowed: must be > 0 \(m\)"):
        parameter_vector(q, t, cable_smoothing=0)
    with pytest.raises(ParameterError, match="stabilisation_rate_per_s = -1"):
        Params(stabilisation_rate_per_s=-1)


def test_layout_entries_are_tagged_by_kind():
    from el_tensegrity.params.layout import ENTRY_KINDS, ParameterLayout, make_layout
    from el_tensegrity.topology import icosahedron

    lay = make_layout(icosahedron())
    entries = [e[0] for e in lay.entries]
    every = [nm for kind in ENTRY_KINDS for nm in lay.tagged(kind)]
    assert sorted(every) == sorted(entries)  # a partition: every entry has exactly one kind
    assert lay.tag("gravity") == "physics" and lay.tag("cable_rest_length") == "design"
    assert set(lay.tagged("numerics")) == {"cable_smoothing", "friction_reg_velocity", "stabilisation_rate"}
    assert "ground_stiffness" in lay.tagged("contact") and "half_bar_length" in lay.tagged("design")
    # element names and positions of a group agree with the whole vector's
    idx = lay.indices_tagged("design", "contact")
    assert [lay.names()[i] for i in idx] == lay.names_tagged("design", "contact")
    assert len(lay.names_tagged("design")) == sum(n for nm, n, _ in lay.entries if lay.tag(nm) == "design")
    with pytest.raises(ValueError, match="kinds"):
        lay.tagged("geometry")
    with pytest.raises(KeyError, match="unknown parameter entry"):
        lay.tag("nope")
    with pytest.raises(ValueError, match="no kind"):
        ParameterLayout((("gravity", 1, "m/s^2"), ("mystery", 2, "-")))
