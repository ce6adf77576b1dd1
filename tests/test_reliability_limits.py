"""Run bounds (issue 11): a step budget per simulated second and a wall-clock limit end every simulation
with a clear reason, the time reached and the result up to it; the bounds nest, are per thread, and leave
other users of SIGALRM alone."""

from __future__ import annotations

import signal
import threading
import time

import numpy as np
import pytest

from el_tensegrity.model import build_model
from el_tensegrity.sim import SimulationError, integrate, simulate
from el_tensegrity.sim import limits as L
from el_tensegrity.sim.limits import (RunLimitExceeded, StepBudget, StepBudgetExceeded, WallClockExceeded,
                                      current_limits, run_limits)


@pytest.fixture(scope="module")
def leg():
    from el_tensegrity.fixtures import single_leg

    return build_model(single_leg(0.25), "jointed", ground=True)


def _drop(m, params, height=0.01):
    pv = m.parameters(params)
    return pv, np.r_[m.reference_configuration(pv, height=height), np.zeros(m.nq)]


# ---------------------------------------------------------------------------------------------- accounting
def test_step_budget_accounting():
    with run_limits(max_steps_per_second=1000):
        b = StepBudget(t0=1.0, dt_out=1e-3)
    assert b.allowed(1.0) == L.STEP_BUDGET_FLOOR and b.allowed(3.0) == 2000 + L.STEP_BUDGET_FLOOR
    assert b.max_num_steps() == L.OUTPUT_FLOOR + int(np.ceil(L.BURST * 1000 * 1e-3))
    assert b.max_num_steps(cap=10) == 10
    b.charge(3000, 2.0)  # 3000 <= 1000 + 2000
    with pytest.raises(StepBudgetExceeded) as ei:
        b.charge(1, 2.0)
    e = ei.value
    assert isinstance(e, RunLimitExceeded) and isinstance(e, RuntimeError)
    assert e.limit == "max_steps_per_second" and e.bound == 1000 and e.used == 3001 and e.t_reached == 2.0
    assert "step budget exhausted at t = 2 s: 3001 steps for 1 s simulated" in str(e)
    assert b.window(1.0, first=True) == L.WINDOW_S  # the first call of a run is short
    assert b.window(2.0, first=False) == L.WINDOW_S  # 3001 steps in 1 s > 0.25 × 1000/s
    with run_limits(max_steps_per_second=1e6):
        assert StepBudget(0.0).window(1.0, first=False) == np.inf  # no steps yet: a cheap run
        cheap = StepBudget(0.0)
        assert list(cheap.windows([0.0, 1.0, 2.0])) == [(0.0, L.WINDOW_S), (L.WINDOW_S, 1.0), (1.0, 2.0)]
        assert list(cheap.windows([0.0, 1.0], split=False)) == [(0.0, 1.0)]
        busy = StepBudget(0.0)
        spans = []
        for a, b in busy.windows([0.0, 0.2]):  # steps at 0.5 × the rate: every call stays short
            busy.note(0.5e6 * (b - a))
            spans.append(round(b - a, 9))
        assert spans == [L.WINDOW_S] * 4


def test_the_default_budget_scales_with_the_tolerance():
    """Tighter tolerances take more steps (BDF order 2: ∝ rtol^(-1/3)); a budget someone set stays as set."""
    base = L.DEFAULT_MAX_STEPS_PER_SECOND
    assert L.default_rate(1e-5) == L.default_rate(1e-6) == L.default_rate(None) == base
    assert L.default_rate(1e-9) == pytest.approx(10 * base)
    assert StepBudget(rtol=1e-9).per_second == pytest.approx(10 * base)
    with run_limits(max_steps_per_second=5000):
        assert StepBudget(rtol=1e-12).per_second == 5000


def test_limits_nest_and_only_tighten():
    assert current_limits().max_steps_per_second == L.DEFAULT_MAX_STEPS_PER_SECOND
    assert current_limits().deadline is None
    with run_limits(max_wall_s=100, max_steps_per_second=5000) as outer:
        with run_limits(max_wall_s=1000, max_steps_per_second=1e7) as inner:
            assert inner.max_steps_per_second == 5000 and inner.deadline == outer.deadline
        with run_limits(max_wall_s=10) as inner2:
            assert inner2.deadline < outer.deadline and inner2.max_wall_s == 10
        assert current_limits() == outer
    assert current_limits().deadline is None
    with run_limits(max_steps_per_second=1e7) as raised:  # the default is not a bound: a block may raise it
        assert raised.max_steps_per_second == 1e7
        with run_limits(max_steps_per_second=1e8) as inner:
            assert inner.max_steps_per_second == 1e7
    seen = {}
    with run_limits(max_steps_per_second=123):
        t = threading.Thread(target=lambda: seen.update(lim=current_limits()))
        t.start()
        t.join()
    assert seen["lim"].max_steps_per_second == L.DEFAULT_MAX_STEPS_PER_SECOND  # another thread: its own
    for bad in (0, -1, float("nan"), float("inf"), "1"):
        with pytest.raises(ValueError, match="is not allowed"):
            with run_limits(max_wall_s=bad):
                pass


def test_the_alarm_restores_an_outer_timer():
    fired = []
    old = signal.signal(signal.SIGALRM, lambda s, f: fired.append(time.monotonic()))
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.4)
        t0 = time.monotonic()
        with run_limits(max_wall_s=5):
            time.sleep(0.05)
        assert signal.getsignal(signal.SIGALRM) is not L._handler
        left = signal.getitimer(signal.ITIMER_REAL)[0]
        assert 0.2 < left < 0.4
        time.sleep(0.5)
        assert len(fired) == 1 and fired[0] - t0 == pytest.approx(0.4, abs=0.1)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def test_the_alarm_interrupts_only_an_interruptible_call():
    """Outside an ``interruptible`` block the alarm only marks the deadline (bookkeeping is never cut in
    half); inside, a running CasADi integrator call ends within milliseconds."""
    import casadi as ca

    x = ca.MX.sym("x", 2)
    F = ca.integrator("osc", "cvodes", {"x": x, "ode": ca.vertcat(x[1], -1e6 * x[0])}, 0, 1e4,
                      {"max_num_steps": 10 ** 9, "reltol": 1e-10, "abstol": 1e-12})
    with run_limits(max_wall_s=0.2) as lim:
        time.sleep(0.3)  # the alarm fires here: nothing happens
        assert L.deadline_passed(lim)
    with run_limits(max_wall_s=0.3) as lim:
        t0 = time.monotonic()
        with pytest.raises(RuntimeError) as ei:
            with L.interruptible():
                F(x0=[1, 0])
        late = time.monotonic() - lim.deadline
        assert L.interrupted_by_deadline(ei.value, lim)
    assert 0.3 <= time.monotonic() - t0 and late < 0.2


def test_a_call_that_starts_after_the_deadline_is_not_run(leg, optimal):
    """The alarm fired during work that cannot be interrupted (a model build, bookkeeping): the next
    integrator call ends at once instead of running to its end (``info --max-wall 1`` ran for 4 min)."""
    pv, x0 = _drop(leg, optimal, height=0.0)
    t = time.monotonic()
    with run_limits(max_wall_s=0.2):
        time.sleep(0.3)
        with pytest.raises(WallClockExceeded, match="integrate: wall-clock limit max_wall_s = 0.2 s reached"):
            integrate(leg, x0, pv, np.linspace(0.0, 50.0, 11))
        with pytest.raises(WallClockExceeded, match="simulate: wall-clock limit max_wall_s = 0.2 s reached at t = 0 s"):
            simulate(leg, pv, x0, None, (0.0, 50.0), mode="interpreted")
    assert time.monotonic() - t < 1.5


# ---------------------------------------------------------------------------------------------- simulate
def test_simulate_ends_at_its_step_budget_with_the_run_so_far(leg, optimal):
    pv, x0 = _drop(leg, optimal)
    # tight tolerances, so the drop takes more steps than the budget's floor (the budget can bind)
    full = simulate(leg, pv, x0, None, (0.0, 0.3), mode="interpreted", accuracy="legacy")
    rate = full.stats["n_steps"] / 0.3
    assert 2 * L.STEP_BUDGET_FLOOR < full.stats["n_steps"] < L.DEFAULT_MAX_STEPS_PER_SECOND * 0.3
    with pytest.raises(StepBudgetExceeded) as ei:
        simulate(leg, pv, x0, None, (0.0, 0.3), mode="interpreted", accuracy="legacy", max_steps_per_second=rate / 20)
    e = ei.value
    assert 0 < e.t_reached < 0.3 and e.bound == pytest.approx(rate / 20) and e.used > e.bound * e.t_reached
    assert "simulate: step budget exhausted at t =" in str(e) and "--max-steps-per-second" in str(e)
    p = e.partial
    assert p is not None and p.t[0] == 0.0 and p.t[-1] == pytest.approx(e.t_reached)
    assert np.all(np.isfinite(p.x)) and np.allclose(p.x[-1], e.x_last)
    # the same motion up to there (the bounded run restarts IDAS every window: positions agree to ~1e-5 m)
    np.testing.assert_allclose(p.q[-1], full.at(e.t_reached)[:leg.nq], atol=1e-4)


def test_an_explicit_max_num_steps_stays_an_integration_failure(leg, optimal):
    pv, x0 = _drop(leg, optimal)
    with pytest.raises(SimulationError) as ei:
        simulate(leg, pv, x0, None, (0.0, 0.5), mode="interpreted", max_num_steps=20)
    assert not isinstance(ei.value, RunLimitExceeded) and "IDA" in ei.value.reason


def test_simulate_ends_at_its_wall_clock_limit(leg, optimal):
    pv, x0 = _drop(leg, optimal)
    t = time.monotonic()
    with pytest.raises(WallClockExceeded) as ei:
        simulate(leg, pv, x0, None, (0.0, 1e3), mode="interpreted", max_wall_s=0.5, max_steps_per_second=1e9)
    wall = time.monotonic() - t
    e = ei.value
    assert 0.5 <= wall < 1.5, wall
    assert e.limit == "max_wall_s" and e.bound == 0.5 and 0 <= e.t_reached < 1e3
    assert "wall-clock limit max_wall_s = 0.5 s reached at t =" in str(e)
    assert e.partial is None or np.all(np.isfinite(e.partial.x))


def test_a_block_bounds_every_simulation_inside(leg, optimal):
    """``run_limits`` reaches simulations started deep inside other code (a scenario's rest state …)."""
    pv, x0 = _drop(leg, optimal)

    def deep():  # tight tolerances: more steps than the budget's floor
        return simulate(leg, pv, x0, None, (0.0, 0.3), mode="interpreted", accuracy="legacy")

    with run_limits(max_steps_per_second=10):
        with pytest.raises(StepBudgetExceeded):
            deep()
    assert deep().t[-1] == pytest.approx(0.3)


def test_integrate_is_bounded(leg, optimal):
    """One IDAS call: the budget caps the steps of each output interval and is charged after the call; a
    budget the drop fits in changes nothing, one below its rate ends it with the bound in the error."""
    pv, x0 = _drop(leg, optimal, height=0.0)
    grid = np.linspace(0.0, 0.2, 21)
    tr = integrate(leg, x0, pv, grid)
    n = tr.stats["nsteps"]
    ample = integrate(leg, x0, pv, grid, max_steps_per_second=10 * n / 0.2 + L.STEP_BUDGET_FLOOR)
    np.testing.assert_array_equal(ample.x, tr.x)
    tight = max((n - L.STEP_BUDGET_FLOOR) / 0.2 / 2, 1.0)
    with pytest.raises(StepBudgetExceeded, match="integrate: step budget exhausted at t = ") as ei:
        integrate(leg, x0, pv, grid, max_steps_per_second=tight)
    assert ei.value.bound == pytest.approx(tight) and 0.0 <= ei.value.t_reached <= 0.2
    assert ei.value.x_last is not None and np.all(np.isfinite(ei.value.x_last))


# ---------------------------------------------------------------------------------------------- the runs
@pytest.mark.slow
def test_the_random_designs_that_ran_forever_end_with_a_clear_reason(tmp_path):
    """``el-tensegrity simulate --scenario release-jump --torque 40 --params F`` on 15 seeded random valid
    designs: without bounds some ran for more than 150 s with no output (``benchmarks/fuzz.py --cli 40
    --no-bounds``); with the default step budget and ``--max-wall 60`` every one ends — ok (0) or one line
    naming the failure (1, 2) — well inside its limit, and none is a traceback (3)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("fuzz", Path(__file__).resolve().parents[1] / "benchmarks" / "fuzz.py")
    fuzz = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fuzz)
    for i, values in enumerate(fuzz.draw(0, 15, "wide")):
        r = fuzz.cli_case(values, tmp_path, i, torque=40.0, max_wall_s=60.0, hard_timeout=150.0)
        assert r["outcome"] in ("ok", "clear error"), r
        assert r["exit_code"] in (0, 1, 2) and r["wall_s"] < 60.0 + 30.0, r
        if r["exit_code"]:
            assert r["message"].startswith("el-tensegrity simulate: "), r
