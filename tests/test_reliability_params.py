"""Plausibility rules of the parameters (issue 11): every body has a mass, the structure's fastest motion
can be integrated — checked against the linearised model — and parameter files that used to escape as
tracebacks are refused in one line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from el_tensegrity.params import (PLAUSIBILITY_RULES, ImplausibleParameters, ParameterError, Params, load_toml,
                                  loads_toml, preset, read_toml)
from el_tensegrity.params import plausibility as P
from el_tensegrity.params.sampling import random_params, random_values, sampling_box

TWO_PI = 2 * math.pi


def test_presets_are_plausible_with_margin():
    for name in ("standard", "optimal"):
        p = preset(name)
        f = {k: v / TWO_PI for k, v in P.frequency_estimates(p).items()}
        assert max(f.values()) < P.MAX_FREQUENCY_HZ / 100, f  # two decades of room for stiffer designs
        assert max(P.decay_rate_estimates(p).values()) < P.MAX_DECAY_RATE_PER_S / 100
        for rule in PLAUSIBILITY_RULES:
            assert rule.failures(p) == []


@pytest.mark.parametrize("changes, rule, mechanism, field", [
    ({"cable_stiffness_N_per_m": 1e300}, "fastest oscillation", "cable", "cable_stiffness_N_per_m"),
    ({"limit_steepness_per_rad": 1e300}, "fastest oscillation", "joint stop", "limit_steepness_per_rad"),
    ({"ground_stiffness": 1e300}, "fastest oscillation", "ground", "ground_stiffness"),
    ({"member_contact_stiffness_N_per_m": 1e30}, "fastest oscillation", "member", "member_contact_stiffness_N_per_m"),
    ({"stabilisation_rate_per_s": 1e8}, "fastest oscillation", "constraint", "stabilisation_rate_per_s"),
    ({"bar_density_kg_m3": 1e-300, "attached_mass_kg": 0.0}, "fastest oscillation", None, None),
    ({"bar_density_kg_m3": 1e-300, "bar_radius_m": 1e-30, "attached_mass_kg": 0.0}, "body mass", "bar", None),
    ({"cable_damping_Ns_per_m": 1e300}, "fastest decay rate", "cable damping", "cable_damping_Ns_per_m"),
    ({"friction_reg_velocity_m_s": 1e-300}, "fastest decay rate", "friction", "friction_reg_velocity_m_s"),
])
def test_implausible_designs_are_refused_naming_the_bound(changes, rule, mechanism, field):
    with pytest.raises(ImplausibleParameters) as ei:
        preset("standard").replace(**changes)
    e = ei.value
    assert isinstance(e, ParameterError) and isinstance(e, ValueError)
    assert e.rule == rule and str(e).startswith(rule)
    if mechanism:
        assert f"({mechanism})" in str(e)
    if field:
        assert e.field == field and f"{field} = " in str(e)
    assert "is not allowed: must be" in str(e)
    for f in changes:  # the message shows every field that sets the failed bound
        assert f"{f} = " in str(e) or rule == "body mass"


def test_the_frequency_bound_is_sharp():
    """Just inside the bound passes, just outside is refused (the cable estimate ω² = 2 n_c k / m_e)."""
    p = preset("standard")
    m_e = P.body_masses(p)["end_effective_kg"]
    k_max = (TWO_PI * P.MAX_FREQUENCY_HZ) ** 2 * m_e / (2 * P.CABLES_PER_NODE)
    assert p.replace(cable_stiffness_N_per_m=0.999 * k_max).cable_stiffness_N_per_m == 0.999 * k_max
    with pytest.raises(ImplausibleParameters, match="cable"):
        p.replace(cable_stiffness_N_per_m=1.001 * k_max)


def test_estimates_scale_as_their_physics():
    p = preset("standard")
    f0 = P.frequency_estimates(p)
    f1 = P.frequency_estimates(p.replace(cable_stiffness_N_per_m=4 * p.cable_stiffness_N_per_m))
    assert f1["cable"] == pytest.approx(2 * f0["cable"], rel=1e-12)
    # the Hunt–Crossley stiffness n k_g d^(n-1) at d = (F/k_g)^(1/n): ω² ∝ k_g^(1/n)
    f2 = P.frequency_estimates(p.replace(ground_stiffness=16 * p.ground_stiffness))
    assert f2["ground"] ** 2 / f0["ground"] ** 2 == pytest.approx(16 ** (1 / p.ground_exponent), rel=1e-12)
    # a rigid rod's free end: m_e = m/4 (1/M + (L/2)²/(M L²/12) = 4/M)
    m = P.body_masses(p.replace(attached_mass_kg=0.0))
    assert m["end_effective_kg"] == pytest.approx(m["half_bar_kg"] / 4, rel=1e-12)
    assert m["joint_inertia_kg_m2"] == pytest.approx(m["half_bar_kg"] * p.half_bar_length_m ** 2 / 3, rel=1e-12)


def test_overflowing_estimates_are_infinite_not_exceptions():
    p = Params.__new__(Params)  # an unvalidated instance, to reach the estimates with absurd values
    object.__setattr__(p, "__dict__", dict(preset("standard").__dict__))
    object.__setattr__(p, "cable_stiffness_N_per_m", 1e308)
    object.__setattr__(p, "bar_density_kg_m3", 1e-308)
    object.__setattr__(p, "attached_mass_kg", 0.0)
    est = P.frequency_estimates(p)
    assert est["cable"] == math.inf and all(v >= 0 for v in est.values())


# ---------------------------------------------------------------------------------------------- files
def test_parameter_file_edge_cases(tmp_path):
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbfpreset = \"optimal\"\ncable_prestrain = 0.3\n")
    assert load_toml(bom) == preset("optimal").replace(cable_prestrain=0.3)
    assert read_toml(bom) == {"preset": "optimal", "cable_prestrain": 0.3}
    with pytest.raises(ParameterError, match=r"cable_stiffness_N_per_m = <an integer of 400 digits> is not allowed.*"
                                             r"too large for a floating-point number"):
        loads_toml("cable_stiffness_N_per_m = " + "9" * 400)
    with pytest.raises(ParameterError, match="<string>: invalid TOML"):
        loads_toml("cable_stiffness_N_per_m = " + "9" * 5000)
    with pytest.raises(ImplausibleParameters, match=r"^f\.toml: fastest oscillation"):
        loads_toml("cable_stiffness_N_per_m = 1e300", source="f.toml")
    # the base of a file without a preset key
    assert loads_toml("cable_prestrain = 0.3", base="optimal") == preset("optimal").replace(cable_prestrain=0.3)
    assert loads_toml("", base=preset("optimal")) == preset("optimal")
    assert loads_toml("") == preset("standard")  # the library's default base is unchanged
    with pytest.raises(IsADirectoryError):
        load_toml(tmp_path)


# ---------------------------------------------------------------------------------------------- sampling
def test_random_designs_are_valid_and_reproducible():
    a = [random_params(s) for s in range(20)]
    assert a == [random_params(s) for s in range(20)]
    assert len({p.cable_stiffness_N_per_m for p in a}) == 20
    box = sampling_box()
    for p in a:
        for name, r in box.items():
            v = getattr(p, name)
            if r.kind == "choice":
                assert v in r.choices
            elif r.kind == "log" and v != 0.0:
                assert r.lo <= v <= r.hi
    near = sampling_box(decades=0.1, fraction=0.05, base=preset("optimal"))
    q = random_params(1, near, base=preset("optimal"))
    assert abs(math.log10(q.cable_stiffness_N_per_m / 1200.0)) <= 0.1
    assert abs(q.rest_angle_deg - 160.0) <= 0.05 * 180 / 2 + 1e-12


def test_random_values_reach_the_plausibility_rules():
    """Field-valid points that break a plausibility rule exist in a wide box: the fuzz harness needs them."""
    box = sampling_box(decades=6)
    outcomes = set()
    for s in range(60):
        v = random_values(s, box)
        try:
            Params(**v)
            outcomes.add("valid")
        except ImplausibleParameters:
            outcomes.add("implausible")
    assert outcomes == {"valid", "implausible"}


# ---------------------------------------------------------------------------------------------- the physics
def _linearised(model, jac, q, u, p):
    A = jac(np.r_[q, np.zeros(model.nq)], u, model.parameters(p)).full()
    lam = np.linalg.eigvals(A)
    return float(np.max(np.abs(lam.imag))) / TWO_PI, float(np.max(-lam.real))


@pytest.mark.slow
def test_estimates_bound_the_linearised_models_fastest_mode():
    """The estimates against the eigenvalues of ∂ẋ/∂x of the jointed model with ground at its static
    equilibrium: every oscillation estimate is above the fastest mode, and the estimate of the mechanism a
    design makes dominant is within a factor 3 of it (measured 2.0–2.2×); the decay estimate is within a
    factor 2 (measured 0.96–1.4×)."""
    import casadi as ca

    import el_tensegrity as et
    from el_tensegrity.model import build_model
    from el_tensegrity.statics import formfind

    m = build_model(et.icosahedron(), "jointed", ground=True)
    X, U, Pp = ca.SX.sym("x", m.nx), ca.SX.sym("u", m.nu), ca.SX.sym("p", m.layout.size)
    jac = ca.Function("J", [X, U, Pp], [ca.jacobian(m["ode"](X, U, Pp), X)])
    base = preset("optimal")
    cases = [("cable", {"cable_stiffness_N_per_m": 1.2e5}, 0.0),
             ("ground", {"ground_stiffness": 4e8}, 0.0),
             ("joint stop", {"joint_min_deg": 90.0}, 50.0),  # the motor presses the pair into its stop
             ("joint stop", {"joint_min_deg": 90.0, "limit_steepness_per_rad": 1000.0}, 50.0),
             (None, {}, 0.0), (None, {"bar_density_kg_m3": 19.0}, 0.0)]
    for mech, ch, torque in cases:
        p = base.replace(**ch)
        ff = formfind(p, torque, bc="contact")
        st = ff.compressed if torque else ff.relaxed
        u = np.zeros(m.nu)
        if torque:
            u[list(ff.jumping_legs)] = torque
        f_true, decay_true = _linearised(m, jac, st.q, u, p)
        est = {k: v / TWO_PI for k, v in P.frequency_estimates(p).items()}
        assert f_true <= max(est.values()), (ch, f_true, est)
        if mech is not None:
            assert est[mech] <= 3 * f_true, (ch, f_true, est)
        dec = max(P.decay_rate_estimates(p).values())
        assert decay_true / 2 <= dec <= 2 * decay_true, (ch, decay_true, dec)
