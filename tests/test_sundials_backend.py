"""The optional C SUNDIALS IDAS backend (``IntegratorOptions(backend="sundials")``): the same knot interval
as CasADi's IDAS — trajectories and power integrals agree at rtol 1e-9 with and without contact, the power
balance holds, ``simulate`` runs on it unchanged (events, stop-at-event, failures as SimulationError),
and the standard jump's apex matches the tight reference (slow).  Skipped when libsundials (6.x headers and
libraries) or a C compiler is missing, except the fallback tests, which need neither."""

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.model import DISSIPATION_TERMS, build_model
from el_tensegrity.sim import IntegratorOptions, SimulationError, integrator, simulate
from el_tensegrity.sim import sundials_backend as sb
from el_tensegrity.sim.integrators import interval_integrator, resolve_backend, use_backend

OK, WHY = sb.available()
needs_sundials = pytest.mark.skipif(not OK, reason=f"C SUNDIALS backend not available: {WHY}")
ND = len(DISSIPATION_TERMS)


@pytest.fixture(scope="module")
def leg():
    """One jointed leg with ground contact, friction and a motor (every power term), compiled."""
    from el_tensegrity.fixtures import single_leg

    return build_model(single_leg(0.25), "jointed", ground=True)


def _start(m, optimal, height, v=(0.2, 0.0, -0.1)):
    pv = m.parameters(optimal.replace(attached_mass_kg=0.2))
    q0 = m.reference_configuration(pv, height=height)
    q, v = m.project(q0, np.tile(v, m.n_nodes), pv)
    return pv, np.r_[q, v]


def _both(m, pv, x0, ua, ub, T, taus, **kw):
    out = {}
    for be in ("casadi", "sundials"):
        I = interval_integrator(m, taus, IntegratorOptions(backend=be, **kw))
        X, E = I(x0, np.zeros(ND + m.nu), pv, ua, ub, T)
        assert I.stats["backend"] == be
        out[be] = (X, E, dict(I.stats))
    return out


def _power_residual(m, pv, x0, X, E):
    En = lambda x: float(m.functions["energy"](x[:m.nq], x[m.nq:], pv)[-1])  # noqa: E731
    return np.array([En(X[k]) - En(x0) + E[k, :ND].sum() - E[k, ND:].sum() for k in range(len(X))])


@needs_sundials
@pytest.mark.parametrize("case", ["contact-free", "contact"])
@pytest.mark.parametrize("power_states", [True, False])
def test_agrees_with_casadi_backend_at_rtol_1e9(leg, optimal, case, power_states):
    """Both backends integrate the same DAE at rtol 1e-9 / atol 1e-12 (each a different step sequence:
    the C one keeps the Newton matrix between setups); their outputs must agree to the integration error
    (≈ 10²–10³ rtol of the state scale), far below any modelling effect.  ``contact-free``: the leg falls
    from 5 cm for 40 ms (no node reaches the ground); ``contact``: it lands sliding from 4 mm with the motor
    torque ramping 0 → 0.5 N·m over 60 ms (ground normal force, friction, damping, motor work)."""
    m = leg
    if case == "contact-free":
        pv, x0 = _start(m, optimal, 0.05)
        ua = ub = np.zeros(m.nu)
        T = 0.04
    else:
        pv, x0 = _start(m, optimal, 0.004)
        ua, ub = np.zeros(m.nu), np.full(m.nu, 0.5)
        T = 0.06
    taus = tuple(np.linspace(0, 1, 13)[1:])
    r = _both(m, pv, x0, ua, ub, T, taus, accuracy="reference", power_states=power_states)
    (Xc, Ec, _), (Xs, Es, st) = r["casadi"], r["sundials"]
    z = Xc[:, 2:m.nq:3]
    assert (z.min() > 0) == (case == "contact-free")  # the case is what it says
    assert st["nsteps"] > 50 and st["njevals"] >= 1
    q_scale, v_scale = np.abs(Xc[:, :m.nq]).max(), np.abs(Xc[:, m.nq:]).max()
    assert np.abs(Xs[:, :m.nq] - Xc[:, :m.nq]).max() <= 1e-7 * q_scale
    assert np.abs(Xs[:, m.nq:] - Xc[:, m.nq:]).max() <= 1e-6 * v_scale
    e_scale = max(np.abs(Ec).max(), 1e-6)
    assert np.abs(Es - Ec).max() <= 1e-6 * e_scale
    # and the trajectory is not trivial: the state moved by far more than the disagreement
    assert np.abs(Xs[-1] - x0).max() > 1e3 * np.abs(Xs[-1] - Xc[-1]).max()


@needs_sundials
def test_power_balance_holds_on_the_c_backend(leg, optimal):
    """E(x) − E(x0) + Σ dissipated − Σ motor work = 0 along the outputs (landing with friction and the
    motor working): to 1e-7 of the energy turnover at rtol 1e-9, and through simulate at the legacy preset
    (atol 1e-9: this 20 mJ landing is below the default preset's 1e-5 J power atol) to 1e-5 of the energy
    scale (measured 5.0e-6 on both backends)."""
    m = leg
    pv, x0 = _start(m, optimal, 0.004)
    ua, ub = np.zeros(m.nu), np.full(m.nu, 0.5)
    I = interval_integrator(m, tuple(np.linspace(0, 1, 9)[1:]), IntegratorOptions(backend="sundials",
                                                                                   accuracy="reference"))
    X, E = I(x0, np.zeros(ND + m.nu), pv, ua, ub, 0.06)
    res = _power_residual(m, pv, x0, X, E)
    turnover = np.abs(E[-1]).sum()
    assert turnover > 1e-4  # energy was dissipated and worked
    assert np.abs(res).max() <= 1e-7 * turnover
    with use_backend("sundials"):
        r = simulate(m, pv, x0, np.full(m.nu, 0.5), (0.0, 0.06), dt_out=2e-3, accuracy="legacy")
    assert r.power_balance_relative < 1e-5


@needs_sundials
def test_simulate_runs_unchanged_on_the_c_backend(leg, optimal):
    """simulate under ``use_backend("sundials")``: the same events (touch-down of a leg dropped from 2 cm)
    at the same time as on CasADi's IDAS, stop-at-event honoured, the result's stats say which backend
    ran."""
    m = leg
    pv, x0 = _start(m, optimal, 0.02, v=(0.0, 0.0, 0.0))
    runs = {}
    for be in ("casadi", "sundials"):
        with use_backend(be):
            runs[be] = simulate(m, pv, x0, None, (0.0, 0.2), stop_at="touch-down", stop_delay=0.01, accuracy="legacy")
    tc, ts = runs["casadi"].event("touch-down")["t"], runs["sundials"].event("touch-down")["t"]
    assert ts == pytest.approx(tc, abs=1e-6)
    assert runs["sundials"].t[-1] == pytest.approx(ts + 0.01, abs=1e-12)
    assert np.abs(runs["sundials"].x[-1] - runs["casadi"].x[-1]).max() < 1e-4 * np.abs(runs["casadi"].x[-1]).max()
    assert resolve_backend(IntegratorOptions(backend="auto")) == "sundials"
    assert {be: r.stats["backend"] for be, r in runs.items()} == {"casadi": "casadi", "sundials": "sundials"}


@needs_sundials
def test_failures_raise_with_flag_time_and_reason(leg, optimal):
    """Too few steps: IDA_TOO_MUCH_WORK with the time reached, as a RuntimeError from the interval and as
    simulate's SimulationError (time, reason, last good state, partial result); a non-finite start: a
    residual failure naming it.  No NaN is ever returned."""
    m = leg
    pv, x0 = _start(m, optimal, 0.004)
    I = interval_integrator(m, (1.0,), IntegratorOptions(backend="sundials", max_num_steps=5))
    with pytest.raises(RuntimeError, match=r"IDA_TOO_MUCH_WORK at t = [0-9.e-]+ s of the 0.05 s interval"):
        I(x0, np.zeros(ND + m.nu), pv, np.zeros(m.nu), np.zeros(m.nu), 0.05)
    bad = x0.copy()
    bad[m.nq] = np.nan
    I2 = interval_integrator(m, (1.0,), IntegratorOptions(backend="sundials"))
    with pytest.raises(RuntimeError, match="IDA_RES_FAIL.*not finite at the start"):
        I2(bad, np.zeros(ND + m.nu), pv, np.zeros(m.nu), np.zeros(m.nu), 0.05)
    with use_backend("sundials"), pytest.raises(SimulationError) as ei:
        simulate(m, pv, x0, None, (0.0, 0.05), max_num_steps=5)
    err = ei.value
    assert "IDA_TOO_MUCH_WORK" in err.reason and err.t_fail is not None and 0.0 <= err.t_last < err.t_fail
    assert np.all(np.isfinite(err.x_last))


@needs_sundials
def test_symbolic_graph_goes_through_casadi_with_the_same_result(leg, optimal):
    """integrator(..., backend="sundials") — the differentiable Function — chains CasADi's IDAS (the C
    backend has no sensitivities): the same values and gradients as backend="casadi"."""
    import casadi as ca

    m = leg
    pv, x0 = _start(m, optimal, 0.004)
    Fs = integrator(m, backend="sundials", grid=2)
    Fc = integrator(m, backend="casadi", grid=2)
    u = ca.MX.sym("u", m.nu, 1)
    gs = ca.Function("gs", [u], [ca.jacobian(Fs(x0=x0, u=u, p=pv, T=0.02)["xf"][2], u)])
    gc = ca.Function("gc", [u], [ca.jacobian(Fc(x0=x0, u=u, p=pv, T=0.02)["xf"][2], u)])
    u0 = np.full(m.nu, 0.3)
    assert np.array_equal(Fs(x0=x0, u=u0, p=pv, T=0.02)["x"].full(), Fc(x0=x0, u=u0, p=pv, T=0.02)["x"].full())
    assert np.array_equal(gs(u0).full(), gc(u0).full())


def test_backend_options_are_checked():
    with pytest.raises(ValueError, match="backend = 'fortran' is not allowed"):
        IntegratorOptions(backend="fortran")
    with pytest.raises(ValueError, match="sundials_linear_solver = 'klu' is not allowed"):
        IntegratorOptions(sundials_linear_solver="klu")
    with pytest.raises(ValueError, match="backend = 'sundials' is not allowed with method = 'bdf'"):
        resolve_backend(IntegratorOptions(backend="sundials", method="bdf"))
    with pytest.raises(ValueError, match="backend = 'sundials' is not allowed with mode = 'interpreted'"):
        resolve_backend(IntegratorOptions(backend="sundials", mode="interpreted"))
    assert resolve_backend(IntegratorOptions(backend="auto", mode="interpreted")) == "casadi"
    assert resolve_backend(IntegratorOptions(backend="auto"), knots=(0.0, 0.5, 1.0)) == "casadi"
    assert IntegratorOptions().backend in ("casadi", "sundials", "auto")
    with use_backend("auto"):
        assert IntegratorOptions().backend == "auto"
    with pytest.raises(ValueError, match="backend = 'c' is not allowed"), use_backend("c"):
        pass


def test_without_sundials_auto_falls_back_and_sundials_says_why(monkeypatch):
    """No SUNDIALS installation found: "auto" runs CasADi's IDAS, an explicit "sundials" raises
    SundialsUnavailable (an ImportError) naming what is missing."""
    monkeypatch.setattr(sb, "_STATE", {})
    monkeypatch.setattr(sb, "_prefixes", lambda: [])
    ok, why = sb.available()
    assert not ok and "libsundials-dev" in why
    assert resolve_backend(IntegratorOptions(backend="auto")) == "casadi"
    with pytest.raises(sb.SundialsUnavailable, match="SUNDIALS IDAS headers not found"):
        resolve_backend(IntegratorOptions(backend="sundials"))


@needs_sundials
@pytest.mark.slow
def test_standard_jump_apex_within_half_a_percent_of_the_reference(optimal):
    """The standard jump on the C backend at the default accuracy against CasADi's IDAS at rtol 1e-9 /
    atol 1e-12 (the reference of benchmarks/): apex, clearance and flight time within 0.5 %."""
    from el_tensegrity.scenarios import rest_state, standard_jump

    m = build_model(et.icosahedron(), "jointed", ground=True)
    pv = m.parameters(optimal)
    x0 = rest_state(m, pv)
    with use_backend("sundials"):
        res, fast = standard_jump(m, pv, x0=x0)
    with use_backend("casadi"):
        _, ref = standard_jump(m, pv, x0=x0, accuracy="reference")
    for k in ("apex_com_height_m", "clearance_m", "flight_time_s"):
        assert fast[k] == pytest.approx(ref[k], rel=5e-3), k
    assert res.power_balance_relative < 1e-4


@needs_sundials
def test_wall_clock_limit_ends_a_c_call(leg, optimal):
    """The C call cannot be interrupted by the alarm: it ends itself at the run's deadline (checked in its
    residual function), and simulate reports WallClockExceeded (the run bounds of sim.limits). First deterministically (the deadline made to
    pass before the call: the C code must see it at its first residual), then inside a call that lasts seconds."""
    import time

    from el_tensegrity.sim.limits import WallClockExceeded, run_limits

    m = leg
    pv, x0 = _start(m, optimal, 0.004)
    I = interval_integrator(m, (0.5, 1.0), IntegratorOptions(backend="sundials", rtol=1e-9, atol=1e-12))
    args = (x0, np.zeros(ND + m.nu), pv, np.full(m.nu, 0.5), np.full(m.nu, 0.5), 0.05)
    X, _ = I(*args)  # without a limit the interval integrates
    assert np.isfinite(X).all() and I.stats["nsteps"] > 0
    with run_limits(max_wall_s=1e-3):
        time.sleep(0.01)  # the deadline passes outside the C call (the alarm only marks it there)
        with pytest.raises(RuntimeError, match="wall-clock deadline of the run passed"):
            I(*args)
    # and inside a running call: ended near the deadline, not after the whole call
    t0 = time.perf_counter()
    with use_backend("sundials"), pytest.raises(WallClockExceeded):
        # 5 s in one C call with steps of at most 10 µs: 500 000 steps, seconds without the limit (reference
        # accuracy alone, 25 000 steps, took 1.2 s at load 9 but 0.15 s on a quiet machine: no deadline hit)
        simulate(m, pv, x0, np.full(m.nu, 0.5), (0.0, 5.0), accuracy="reference", max_chunk=5.0, dt_out=0.5,
                 max_step=1e-5, max_wall_s=0.3, max_steps_per_second=1e9)
    assert time.perf_counter() - t0 < 1.0  # ended near the deadline, not after the whole call


@needs_sundials
def test_auto_falls_back_when_the_model_library_is_not_in_the_cache(leg, monkeypatch):
    """A private build of the model library (cache not writable) cannot be found by the C code: "auto"
    then runs CasADi's IDAS, an explicit "sundials" says why."""
    import el_tensegrity.codegen.cache as cache

    monkeypatch.setattr(cache, "cache_entry", lambda *a, **k: None)
    taus = (0.37, 1.0)  # a grid no other test has cached
    I = interval_integrator(leg, taus, IntegratorOptions(backend="auto"))
    assert type(I).__name__ == "IntervalIntegrator"
    with pytest.raises(sb.SundialsUnavailable, match="not in the cache"):
        interval_integrator(leg, taus, IntegratorOptions(backend="sundials"))
