"""Contact events from IDAS's rootfinding in the C backend (``event_location="auto"`` on the C backend):
the guards as linear data reproduce the guard Functions, rootfinding leaves the trajectory unchanged bit
for bit, every root found lies on its guard's zero, the located touch-down of a dropped bar is the analytic
one (more closely than by re-integration), ``"auto"`` agrees with ``"reintegrate"`` on a landing to the
stated tolerances, and CasADi's IDAS still re-integrates.  The C tests are skipped without libsundials."""

import importlib

import numpy as np
import pytest

from el_tensegrity.model import DISSIPATION_TERMS, build_model
from el_tensegrity.sim import simulate
from el_tensegrity.sim import sundials_backend as sb
from el_tensegrity.sim.events import contact_guard_rows, event_signals
from el_tensegrity.sim.integrators import IntegratorOptions, interval_integrator, use_backend

S = importlib.import_module("el_tensegrity.sim.simulate")
OK, WHY = sb.available()
needs_sundials = pytest.mark.skipif(not OK, reason=f"C SUNDIALS backend not available: {WHY}")


@pytest.fixture(scope="module")
def leg():
    from el_tensegrity.fixtures import single_leg

    return build_model(single_leg(0.25), "jointed", ground=True)


@pytest.fixture(scope="module")
def bar():
    from el_tensegrity.fixtures import single_bar

    return build_model(single_bar(0.3), "jointed", ground=True)


def _leg_start(m, optimal, height):
    pv = m.parameters(optimal.replace(attached_mass_kg=0.2))
    q, v = m.project(m.reference_configuration(pv, height=height), np.tile((0.2, 0.0, -0.3), m.n_nodes), pv)
    return pv, np.r_[q, v]


def test_contact_guard_rows_reproduce_the_guard_function(leg, optimal):
    pv = leg.parameters(optimal)
    rows = contact_guard_rows(leg)
    assert len(rows) == leg.n_nodes
    X = np.random.default_rng(3).normal(scale=0.2, size=(50, leg.nx))
    zmin, _, _ = event_signals(leg, pv, X)
    assert np.array_equal(zmin, X[:, rows].min(axis=1))


@needs_sundials
def test_rootfinding_leaves_the_trajectory_unchanged_and_finds_the_zeros(leg, optimal):
    """A leg dropped from 4 mm, motor torque 0.5 -> 0 N·m: the same outputs with and without rootfinding
    (it only inspects IDAS's steps), and the lowest node height vanishes at every root (to 1e-9 m)."""
    pv, x0 = _leg_start(leg, optimal, 0.004)
    I = interval_integrator(leg, S._uniform(40), IntegratorOptions(backend="sundials"))
    e0 = np.zeros(len(DISSIPATION_TERMS) + leg.nu)
    ua, ub = np.full(leg.nu, 0.5), np.zeros(leg.nu)
    X, E = I(x0, e0, pv, ua, ub, 0.2)
    X2, E2, roots = I.run_roots(x0, e0, pv, ua, ub, 0.2, contact_guard_rows(leg))
    assert np.array_equal(X, X2) and np.array_equal(E, E2)
    assert roots["complete"] and roots["t"].size >= 2
    assert np.all(np.diff(roots["t"]) >= 0) and np.all((roots["t"] > 0) & (roots["t"] <= 0.2))
    zmin, _, _ = event_signals(leg, pv, roots["x"])
    assert np.all(np.abs(zmin) < 1e-9)
    assert roots["dir"][0] == -1 and set(roots["dir"]) == {-1, 1}  # touch-down first, then bounces
    # a cap on the stored roots: the first ones kept, the rest counted
    *_, few = I.run_roots(x0, e0, pv, ua, ub, 0.2, contact_guard_rows(leg), max_roots=1)
    assert not few["complete"] and few["t"].size == 1 and few["t"][0] == roots["t"][0]


@needs_sundials
def test_dropped_bar_touches_down_at_the_analytic_time_and_speed(bar, optimal):
    """Drop from 5 cm: t = √(2h/g), speed √(2gh).  Rootfinding on IDAS's interpolant (measured: 4e-12 in
    time, 7e-11 in speed, relative) against the re-integrated interval (7e-10, 6.5e-6)."""
    h, g = 0.05, optimal.gravity_m_s2
    pv = bar.parameters(optimal)
    x0 = np.r_[0.0, 0, h, 0.3, 0, h, np.zeros(6)]
    with use_backend("sundials"):
        r = simulate(bar, pv, x0, None, (0.0, 0.12), rtol=1e-9, atol=1e-12, dt_out=1e-3)
    td = r.event("touch-down")
    assert r.stats["backend"] == "sundials" and r.stats["n_events_rootfind"] >= 1 and r.stats["n_steps_refine"] == 0
    assert td["t"] == pytest.approx(np.sqrt(2 * h / g), rel=1e-8)
    assert -td["com_vz"] == pytest.approx(np.sqrt(2 * g * h), rel=1e-7)
    assert td["com_z"] == pytest.approx(float(bar["com"](td["x"][:6], td["x"][6:], pv)[0][2]), abs=1e-15)


@needs_sundials
def test_auto_agrees_with_reintegration_on_a_landing(leg, optimal):
    """The leg's landing (legacy accuracy: the default one's power residual is above 1e-4 of this small
    energy scale): the same outputs; the same 12 events (four bounces), their times within 1e-6 s, COM
    height within 1e-7 m, vertical velocity within 5e-6 m/s (measured: 1.3e-7 s, 1.8e-8 m, 6.3e-7 m/s; the
    apex is on the Hermite interpolant in "auto", re-integrated in "reintegrate"), with 743 refinement steps
    fewer (measured) for 5 046 of the trajectory."""
    pv, x0 = _leg_start(leg, optimal, 0.02)
    with use_backend("sundials"):
        # the step budget's windows depend on the steps so far, refinement included: a budget that never
        # binds keeps the chunks (and so the IDAS restarts) the same for both
        kw = dict(accuracy="legacy", max_steps_per_second=1e9)
        a = simulate(leg, pv, x0, np.full(leg.nu, 0.3), (0.0, 0.4), **kw)
        b = simulate(leg, pv, x0, np.full(leg.nu, 0.3), (0.0, 0.4), event_location="reintegrate", **kw)
    assert np.array_equal(a.t, b.t) and np.array_equal(a.x, b.x)
    assert a.stats["n_events_rootfind"] >= 1 and a.stats["n_steps_refine"] < b.stats["n_steps_refine"]
    assert [e["kind"] for e in a.events] == [e["kind"] for e in b.events]
    assert [e["kind"] for e in a.events].count("touch-down") >= 3
    for ea, eb in zip(a.events, b.events):
        assert abs(ea["t"] - eb["t"]) < 1e-6, ea["kind"]
        assert abs(ea["com_z"] - eb["com_z"]) < 1e-7, ea["kind"]
        assert abs(ea["com_vz"] - eb["com_vz"]) < 5e-6, ea["kind"]


@needs_sundials
def test_casadi_backend_still_reintegrates(bar, optimal):
    pv = bar.parameters(optimal)
    x0 = np.r_[0.0, 0, 0.02, 0.3, 0, 0.02, np.zeros(6)]
    with use_backend("casadi"):
        r = simulate(bar, pv, x0, None, (0.0, 0.1), accuracy="legacy")
    assert r.stats["backend"] == "casadi" and r.event("touch-down") is not None
    assert r.stats["n_events_rootfind"] == 0 and r.stats["n_steps_refine"] > 0


def test_root_locator_falls_back_without_a_matching_root():
    """No falling crossing in the interval (only a rising one): the locator gives None, the scan then
    re-integrates (``fallback``)."""
    roots = {"t": np.array([0.0015]), "dir": np.array([1]), "x": np.zeros((1, 6))}
    loc = S._RootLocator(roots, 1.0, fallback="re-integrate")
    assert loc.locate("touch-down", None, None, 1.001, 1.002) is None
    assert loc.locate("apex", None, None, 1.001, 1.002) is None
    assert loc.fallback == "re-integrate"


@needs_sundials
def test_a_failure_of_the_rootfinding_repeats_the_call_without_it(bar, optimal, monkeypatch):
    """IDAS's rootfinding can fail on its own (``IDA_ILL_INPUT``: a guard zero at and very near a root):
    the chunk is integrated again without it and the contact events re-integrated, as before rootfinding."""
    pv = bar.parameters(optimal)
    x0 = np.r_[0.0, 0, 0.02, 0.3, 0, 0.02, np.zeros(6)]
    kw = dict(accuracy="legacy", max_steps_per_second=1e9)
    with use_backend("sundials"):
        ref = simulate(bar, pv, x0, None, (0.0, 0.1), event_location="reintegrate", **kw)

        def broken(self, *a, **k):
            raise RuntimeError("IDAS (C SUNDIALS backend) failed: IDA_ILL_INPUT at t = 0 s: Root found at and very "
                               "near t")

        monkeypatch.setattr(sb.SundialsIntervalIntegrator, "run_roots", broken)
        r = simulate(bar, pv, x0, None, (0.0, 0.1), **kw)
    assert r.stats["n_root_retries"] >= 1 and r.stats["n_events_rootfind"] == 0
    assert np.array_equal(r.x, ref.x)
    td, td_ref = r.event("touch-down"), ref.event("touch-down")
    assert td["t"] == td_ref["t"] and td["com_vz"] == td_ref["com_vz"]
