r"""Simulation: SUNDIALS IDAS on the (compiled) model, events, power balance, dense output.

:func:`simulate` integrates ``ẋ = F(x, u(t), p)`` augmented with one quadrature state per dissipation
mechanism (:data:`~el_tensegrity.model.DISSIPATION_TERMS`) and one per motor (its work), all in the *same*
IDAS integrator, so the power balance

    r(t) = E(t) − E(0) + D(t) − W(t)          (E = T + V, every term of ENERGY_TERMS)

is exact bookkeeping up to the integration tolerance.  ``|r|`` above ``power_tol`` × energy scale raises a
loud :class:`PowerBalanceWarning`.

Time stepping: the run is split into *chunks* at every actuation knot (and at most ``max_chunk`` s long).
Inside a chunk the torque is linear in time, ``u = u_a + (u_b − u_a) τ`` with τ ∈ [0, 1] the normalised
chunk time: a chunk is one knot interval of the integrator layer
(:class:`~el_tensegrity.sim.integrators.IntervalIntegrator`, parameters ``(p, u_a, u_b, T)``, one cached
integrator object per output-grid size serves every chunk).  Torque jumps (release) fall on chunk
boundaries, so the integrator never steps across a discontinuity.  A controller callable is evaluated once
per control interval (zero-order hold).

Events (CasADi 3.8's integrator events are unreliable with IDAS, see the model notes) are the zero
crossings of the guard Functions of :mod:`~el_tensegrity.sim.events` (table there), evaluated mapped over
the dense output, located in the bracketing output interval (``event_location``; default ``"auto"``): the
apex on the cubic Hermite interpolant of the two outputs; take-off and touch-down on the C backend at the
zero crossing of the lowest node height that IDAS's own rootfinding found while integrating the chunk (on
its interpolating polynomial, the one the outputs come from; ``_RootLocator``), on CasADi's IDAS (or
where IDAS saw no crossing) by re-integrating the interval from its left state on a 64-point sub-grid,
then interpolated linearly (crossing time) and by a cubic Hermite (COM height):

* ``take-off``  — the lowest node rises above the ground (no node in contact),
* ``apex``      — the COM vertical velocity crosses zero from above in a flight phase (also the first
  flight of a run that starts airborne),
* ``touch-down`` — a node reaches the ground from flight.

A failed integration raises :class:`SimulationError` with the time, the reason, the last good state (the
longest successful prefix of the failed chunk is found by bisection) and the result up to it; results are
never NaN.
"""

from __future__ import annotations

import functools
import math
import sys
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from ..control.actuation import PiecewiseLinear, piecewise_constant
from ..model import DISSIPATION_TERMS, ENERGY_TERMS
from .events import EVENT_KINDS, contact_guard_rows, event_signals
from . import limits as _limits
from .integrators import IntegratorOptions, interval_integrator, model_functions_for
from .observables import LazyExtras, evaluate_mapped, observables

#: How :func:`simulate` locates an event inside an output interval.
EVENT_LOCATIONS = ("auto", "hermite", "reintegrate")

__all__ = ["EVENT_LOCATIONS", "simulate", "SimulationResult", "SimulationError", "PowerBalanceWarning", "PiecewiseLinear",
           "piecewise_constant", "EVENT_KINDS", "model_functions_for"]


class SimulationError(RuntimeError):
    """An integration failed.  ``t_fail`` (s), ``reason``, ``x_last`` (last good state) and ``t_last`` (its
    time) are attributes; ``partial`` holds the :class:`SimulationResult` from the start up to the last good
    output point (``x_last`` is its final state), or None."""

    def __init__(self, message, t_fail=None, reason="", x_last=None, partial=None, t_last=None):
        super().__init__(message)
        self.t_fail = t_fail
        self.reason = reason
        self.x_last = x_last
        self.t_last = t_last
        self.partial = partial


class PowerBalanceWarning(UserWarning):
    """The power-balance residual of a run exceeded its tolerance."""


# ------------------------------------------------------------------------------------------------ result
@dataclass
class SimulationResult:
    """Dense output of :func:`simulate` (arrays indexed by output time first)."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    nq: int
    extras: dict
    energy: dict  # term -> (N,) J, plus "total"
    dissipated: dict  # mechanism -> (N,) cumulative J
    motor_work: np.ndarray  # (N, nu) cumulative J
    events: list
    power_residual: np.ndarray  # (N,) J
    energy_scale: float
    stats: dict = field(default_factory=dict)
    wall_time_s: float = 0.0

    @property
    def q(self):
        return self.x[:, :self.nq]

    @property
    def v(self):
        return self.x[:, self.nq:]

    def __getattr__(self, name):
        ex = self.__dict__.get("extras", {})
        if name in ex:
            return ex[name]  # a lazy dense output is computed here on first access
        raise AttributeError(f"SimulationResult has no field {name!r}; dense outputs: {sorted(ex)}")

    @property
    def power_balance_residual_J(self) -> float:
        return float(np.max(np.abs(self.power_residual)))

    @property
    def power_balance_relative(self) -> float:
        return self.power_balance_residual_J / self.energy_scale

    def event(self, kind: str, occurrence: int = 0):
        """The ``occurrence``-th event of ``kind`` (dict with ``t``, ``com_z`` …) or None."""
        if kind not in EVENT_KINDS:
            raise ValueError(f"event kind {kind!r} is not allowed: choose one of {EVENT_KINDS}")
        evs = [e for e in self.events if e["kind"] == kind]
        return evs[occurrence] if len(evs) > occurrence else None

    def at(self, t: float) -> np.ndarray:
        """State at time ``t`` by linear interpolation of the dense output."""
        if not (self.t[0] <= t <= self.t[-1]):
            raise ValueError(f"t = {t} s is outside the simulated span [{self.t[0]}, {self.t[-1]}] s")
        return np.array([np.interp(t, self.t, self.x[:, k]) for k in range(self.x.shape[1])])


# ------------------------------------------------------------------------------------------------ integrators
def _bucket(n: int) -> int:
    """Round an output count up to 1, 2, 3, 4, 6, 8, 12, 16, … (few integrator objects, ≤ 50 % denser)."""
    if n <= 2:
        return max(n, 1)
    e = 2 ** int(math.floor(math.log2(n)))
    for c in (e, 3 * e // 2, 2 * e):
        if c >= n:
            return c
    return 2 * e


@functools.lru_cache(maxsize=64)
def _uniform(n: int) -> tuple:
    return tuple(float(v) for v in np.linspace(0.0, 1.0, n + 1)[1:])


class _Stepper:
    """Runs knot intervals of one simulation through the integrator layer's :class:`IntervalIntegrator`
    (uniform τ-grids of ``n`` outputs) and counts the steps: of the trajectory (``n_steps``) and of the
    re-integrations that locate events or a failure (``n_steps_refine``)."""

    def __init__(self, model, p, opts: IntegratorOptions, max_step: float | None,
                 budget: _limits.StepBudget | None = None, restate=None):
        # the run bounds (sim.limits): the step budget caps SUNDIALS's steps per output interval (one value
        # per run); whether its cap or the caller's max_num_steps binds decides what "too much work" means.
        # ``restate(err)`` restates a bound's error at the run's last stored output.
        self.budget = budget or _limits.StepBudget()
        self.restate = restate or (lambda err: err)
        cap = self.budget.max_num_steps()
        self.budget_binds = cap < opts.max_num_steps
        opts = replace(opts, max_num_steps=min(cap, opts.max_num_steps))
        self.model, self.p, self.opts, self.max_step = model, p, opts, max_step
        self.nx = model.nx
        self.n_steps = 0
        self.n_steps_refine = 0
        self.backends: set = set()  # which integrator backends ran ("casadi", "sundials")
        self.roots = None  # the guard's zero crossings of the last call with ``guards`` (C backend only)
        self.n_root_retries = 0  # calls repeated without rootfinding

    def run(self, xa, ua, ub, T, n, refine: bool = False, guards=None):
        """Augmented states ``[x; e]`` (n × (nx + n_pow)) at ``n`` equally spaced outputs over ``(0, T]``.
        ``guards`` (the rows of :func:`~el_tensegrity.sim.events.contact_guard_rows`): on the C backend, IDAS
        also finds the contact guard's zero crossings (``self.roots``, times from the call's start; None on
        CasADi's IDAS).  Should IDAS's rootfinding itself fail (``IDA_ILL_INPUT``: a guard zero at and very
        near a root), the call is repeated without it (``n_root_retries``): never a failure the plain call
        would not have."""
        opts = self.opts if self.max_step is None else replace(self.opts, max_step=self.max_step / T)
        I = interval_integrator(self.model, _uniform(n), opts)
        self.roots = None
        try:
            with _limits.interruptible():  # the wall-clock alarm may end this call
                X = None
                if guards is not None and hasattr(I, "run_roots"):
                    try:
                        X, E, self.roots = I.run_roots(xa[:self.nx], xa[self.nx:], self.p, ua, ub, T, guards)
                    except RuntimeError as exc:
                        if "IDA_ILL_INPUT" not in str(exc) and "IDA_RTFUNC_FAIL" not in str(exc):
                            raise
                        self.n_root_retries += 1
                if X is None:
                    X, E = I(xa[:self.nx], xa[self.nx:], self.p, ua, ub, T)
        except (Exception, _limits._Deadline) as exc:  # an interrupted CasADi call may end in any error
            if _limits.interrupted_by_deadline(exc):
                raise self.restate(_limits.wall_error("simulate", _limits.current_limits())) from None
            raise
        self.backends.add(I.options.backend)
        if refine:
            self.n_steps_refine += I.n_steps
        else:
            self.n_steps += I.n_steps
        self.budget.note(I.n_steps)
        return np.hstack([X, E])

    def check_bounds(self, t: float) -> None:
        """Between integrator calls: the step budget up to ``t`` and the wall clock."""
        try:
            self.budget.check(t)
            _limits.check_wall("simulate")
        except _limits.RunLimitExceeded as err:
            raise self.restate(err) from None


# ------------------------------------------------------------------------------------------------ simulate
def _normalise_actuation(actuation, nu, t0, tf):
    if actuation is None:
        return PiecewiseLinear([t0], np.zeros((1, nu))), None
    if callable(actuation) and not isinstance(actuation, PiecewiseLinear):
        return None, actuation
    if isinstance(actuation, tuple) and len(actuation) == 2:
        actuation = PiecewiseLinear(*actuation)
    if isinstance(actuation, PiecewiseLinear):
        if actuation.U.shape[1] != nu:
            raise ValueError(f"actuation has {actuation.U.shape[1]} torques per knot, the model has {nu} motors")
        return actuation, None
    arr = np.asarray(actuation, float).ravel()
    if arr.size != nu or not np.all(np.isfinite(arr)):
        raise ValueError(f"actuation must be None, {nu} finite torques, a PiecewiseLinear, a (t, U) table or "
                         f"a callable controller(t, q, v) -> u; got {actuation!r}")
    return PiecewiseLinear([t0], arr[None, :]), None


@_limits.bounded
def simulate(model, params, x0, actuation=None, t_span=(0.0, 1.0), *, mode: str = "compiled",
             accuracy: str = "default", rtol: float | None = None, atol=None, dt_out: float = 1e-3, stop_at: str | None = None,
             stop_delay: float = 0.0, max_chunk: float = 1.0, control_dt: float = 1e-3,
             power_tol: float = 1e-4, max_num_steps: int = 200000, max_step: float | None = None,
             project: bool = True, progress: bool = False, detect_events: bool = True,
             event_location: str = "auto", linear_solver: str = "csparse", power_states: bool = True,
             jacobian: str = "structured") -> SimulationResult:
    """Simulate ``model`` from ``x0`` over ``t_span``.

    Parameters
    ----------
    params
        a :class:`~el_tensegrity.params.Params` or the runtime parameter vector.
    x0
        initial state ``[q; v]`` (projected onto the rigid-member constraints unless ``project=False``).
    actuation
        None (no torque), ``nu`` constant torques, a :class:`PiecewiseLinear` (or a ``(t, U)``
        table; :func:`piecewise_constant` for zero-order-hold samples) or a controller ``f(t, q, v) -> u``
        evaluated every ``control_dt`` s and held in between.
    mode
        ``"compiled"`` (generated C, cached) or ``"interpreted"`` (CasADi SX virtual machine).
    accuracy
        tolerance preset (:data:`~el_tensegrity.sim.integrators.ACCURACY`): ``"default"`` (rtol 1e-5,
        atol 1e-7 m / 1e-5 m/s / 1e-5 J; the standard jump's apex within 1e-4 of the reference),
        ``"reference"`` (rtol 1e-9, atol 1e-12) or ``"legacy"`` (rtol 1e-6, atol 1e-9: the former default).
    rtol, atol
        IDAS tolerances overriding the preset's; ``atol`` one number or (positions m, velocities m/s,
        power integrals J); ``dt_out`` the dense-output spacing (s).
    stop_at
        stop at the first event of this kind (``"take-off"``, ``"apex"``, ``"touch-down"``), or
        ``stop_delay`` s after it.
    event_location
        how an event is located inside the output interval where its guard changes sign: ``"hermite"`` —
        on the cubic Hermite interpolant of the state between the two outputs (their states and
        derivatives ``ẋ = F(x, u, p)``): no extra integration, exact for the COM in flight, but O(h Δa)
        in the velocities across a contact switch (one end of the interval feels the contact force: a bar
        dropped from 5 cm hits at a 6 % too high speed); ``"reintegrate"`` — the interval integrated again
        from its left state on a 64-point sub-grid (the former method; its event state is within
        ``g h²/8`` of the integrator's, h = dt_out/64); ``"auto"`` (default) — the apex (in flight) on the
        Hermite interpolant, take-off and touch-down where IDAS's rootfinding put them on the C backend
        (``stats["n_events_rootfind"]``; a 5 cm bar drop: time and speed within 1e-11 and 1e-10 relative,
        against 7e-10 and 6.5e-6 re-integrated), re-integrated on CasADi's IDAS.
    power_tol
        relative power-balance tolerance (warns with :class:`PowerBalanceWarning` above it).
    max_num_steps
        IDAS steps allowed per chunk; ``max_step`` the largest step (s), None = unbounded.
    linear_solver, power_states, jacobian
        see :class:`~el_tensegrity.sim.integrators.IntegratorOptions` (``jacobian="symbolic"``: the Newton
        matrix from CasADi's AD of the whole right-hand side, the former library; ``"structured"`` is exact
        too, 4–10× cheaper, and compiles in seconds).
    progress
        print the simulated time to stderr after every chunk.
    """
    t_wall0 = time.perf_counter()
    t0, tf = _check_arguments(t_span, dt_out, max_chunk, control_dt, power_tol, rtol, stop_at, event_location,
                              stop_delay, max_step)
    opts = IntegratorOptions(mode=mode, method="idas", accuracy=accuracy, rtol=rtol, atol=atol,
                             linear_solver=linear_solver, max_num_steps=max_num_steps, power_states=power_states,
                             jacobian=jacobian)
    p, x0 = _checked_start(model, params, x0, project)
    table, controller = _normalise_actuation(actuation, model.nu, t0, tf)
    bounds = _chunk_bounds(table, controller, t0, tf, max_chunk, control_dt)
    run = _Run(model, p, opts, max_step, x0, t0, dt_out, power_tol, controller, table)
    stop_time = run.chunks(bounds, detect_events, event_location, stop_at, stop_delay, progress, tf)
    t_arr, X_arr, U_arr, events = run.trimmed(stop_time)
    res = _assemble(model, p, t_arr, X_arr, U_arr, events, power_tol, mode)
    res.stats = {"n_steps": run.stepper.n_steps, "n_steps_refine": run.stepper.n_steps_refine,
                 "n_events_rootfind": run.n_events_rootfind, "n_root_retries": run.stepper.n_root_retries,
                 "n_chunks": len(bounds) - 1, "mode": mode, "accuracy": opts.accuracy, "rtol": opts.tolerances[0],
                 "atol": opts.tolerances[1], "backend": "+".join(sorted(run.stepper.backends)) or None}
    res.wall_time_s = time.perf_counter() - t_wall0
    return res


def _check_arguments(t_span, dt_out, max_chunk, control_dt, power_tol, rtol, stop_at, event_location,
                     stop_delay, max_step) -> tuple[float, float]:
    """:func:`simulate`'s scalar arguments checked (ValueError naming the argument); returns ``(t0, tf)``."""
    t0, tf = (float(v) for v in t_span)
    if not (math.isfinite(t0) and math.isfinite(tf) and tf > t0):
        raise ValueError(f"t_span = {t_span!r} is not allowed: need finite t0 < tf")
    for nm, val in (("dt_out", dt_out), ("max_chunk", max_chunk), ("control_dt", control_dt),
                    ("power_tol", power_tol)) + ((("rtol", rtol),) if rtol is not None else ()):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ValueError(f"{nm} = {val!r} is not allowed: must be a finite number > 0")
    if stop_at is not None and stop_at not in EVENT_KINDS:
        raise ValueError(f"stop_at = {stop_at!r} is not allowed: choose one of {EVENT_KINDS} or None")
    if event_location not in EVENT_LOCATIONS:
        raise ValueError(f"event_location = {event_location!r} is not allowed: choose one of {EVENT_LOCATIONS}")
    if stop_delay < 0:
        raise ValueError(f"stop_delay = {stop_delay} is not allowed: must be >= 0 s")
    if max_step is not None and not (isinstance(max_step, (int, float)) and math.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step = {max_step!r} is not allowed: must be None or a finite number > 0 s")
    return t0, tf


def _checked_start(model, params, x0, project: bool) -> tuple[np.ndarray, np.ndarray]:
    """The parameter vector and the initial state, checked (and ``x0`` projected onto the constraints)."""
    p = params if isinstance(params, np.ndarray) else model.parameters(params)
    p = np.asarray(p, float).ravel()
    if p.size != model.layout.size:
        raise ValueError(f"parameter vector has {p.size} entries, the model expects {model.layout.size}")
    x0 = np.asarray(x0, float).ravel()
    if x0.size != model.nx or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be {model.nx} finite numbers (q then v), got {x0.size} entries")
    if project:
        q0, v0 = model.project(x0[:model.nq], x0[model.nq:], p)
        x0 = np.r_[q0, v0]
    return p, x0


def _chunk_bounds(table, controller, t0: float, tf: float, max_chunk: float, control_dt: float) -> list:
    """The chunk boundaries: every control interval (a controller), else every knot of the table inside
    ``(t0, tf)`` with chunks at most ``max_chunk`` s long."""
    if controller is not None:
        n_ctrl = int(math.ceil((tf - t0) / control_dt - 1e-9))
        return list(np.linspace(t0, tf, n_ctrl + 1))
    knots = sorted({float(t) for t in table.t if t0 < t < tf})
    bounds = [t0] + knots + [tf]
    fine = [bounds[0]]
    for a, b in zip(bounds[:-1], bounds[1:]):
        n = max(1, int(math.ceil((b - a) / max_chunk - 1e-9)))
        fine += list(np.linspace(a, b, n + 1)[1:])
    return fine


class _Output:
    """The dense output as it grows, one block per chunk: times (s), augmented states ``[x; e]`` (m, m/s,
    J) and torques (N·m), joined into arrays once (:meth:`arrays`) instead of row by row."""

    def __init__(self, t0, x0, u0):
        self.t, self.x, self.u = [np.array([float(t0)])], [np.asarray(x0)[None, :]], [np.asarray(u0)[None, :]]

    def append(self, t, X, U) -> None:
        self.t.append(t)
        self.x.append(X)
        self.u.append(U)

    @property
    def t_last(self) -> float:
        return float(self.t[-1][-1])

    @property
    def x_last(self) -> np.ndarray:
        return self.x[-1][-1]

    def copy(self) -> "_Output":
        out = _Output.__new__(_Output)
        out.t, out.x, out.u = list(self.t), list(self.x), list(self.u)
        return out

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.concatenate(self.t), np.concatenate(self.x), np.concatenate(self.u)


class _Run:
    """The dense output of one :func:`simulate` run as it grows (``out``, an :class:`_Output`) and its
    events; :meth:`chunks` integrates, :meth:`trimmed` ends it at the stop time."""

    def __init__(self, model, p, opts, max_step, x0, t0, dt_out, power_tol, controller, table):
        self.model, self.p, self.dt_out, self.power_tol = model, p, dt_out, power_tol
        self.controller, self.table = controller, table
        n_pow = len(DISSIPATION_TERMS) + model.nu
        u_first = controller(t0, x0[:model.nq], x0[model.nq:]) if controller else table(t0, "right")
        self.out = _Output(t0, np.r_[x0, np.zeros(n_pow)], np.asarray(u_first, float).ravel())
        self.events: list = []
        self.n_events_rootfind = 0  # events located at a root of IDAS's rootfinding
        self.stepper = _Stepper(model, p, opts, max_step,
                                _limits.StepBudget(t0, dt_out, "simulate", rtol=opts.tolerances[0]),
                                lambda err: _at_last_output(err, model, p, self.out, self.events, power_tol,
                                                            self.stepper))

    def _torques(self, a, b):
        """``(u_a, u_b)`` of the chunk ``[a, b]``: the controller's (held) or the table's."""
        model, nu = self.model, self.model.nu
        if self.controller is None:
            return self.table(a, "right"), self.table(b, "left")
        xa = self.out.x_last
        ua = np.asarray(self.controller(a, xa[:model.nq], xa[model.nx // 2:model.nx]), float).ravel()
        if ua.size != nu or not np.all(np.isfinite(ua)):
            raise ValueError(f"controller returned {ua!r} at t = {a} s: need {nu} finite torques")
        return ua, ua

    def chunks(self, bounds, detect_events, event_location, stop_at, stop_delay, progress, tf):
        """Integrate chunk after chunk (events scanned in each), until ``tf`` or the stop time; returns the
        stop time (None: no stop)."""
        model, p, stepper = self.model, self.p, self.stepper
        ev_state = _EventState()
        stop_time = None
        # "auto": the contact events at the zero crossings IDAS's rootfinding finds (C backend)
        guards = contact_guard_rows(model) if detect_events and event_location == "auto" else None
        for a, b in stepper.budget.windows(bounds, split=self.controller is None):
            T = b - a
            n_out = _bucket(int(math.ceil(T / self.dt_out - 1e-9)))
            ua, ub = self._torques(a, b)
            try:
                Xc = _run_chunk(stepper, self.out.x_last, ua, ub, a, T, n_out, guards)
            except SimulationError as err:
                err.partial = _partial(model, p, self.out, self.events, self.power_tol, stepper, err, ua, ub, a, T)
                raise
            s = np.linspace(0, 1, n_out + 1)[1:]
            t_prev, x_prev = self.out.t_last, self.out.x_last
            tc = a + T * s
            self.out.append(tc, Xc, ua[None, :] + (ub - ua)[None, :] * s[:, None])
            if detect_events:
                rein = _refiner(stepper, ua, ub, a, T) if event_location != "hermite" else None
                herm = _interpolator(model, p, ua, ub, a, T) if event_location != "reintegrate" else None
                if stepper.roots is not None:  # "auto" on the C backend: re-integration only as the fallback
                    rein = _RootLocator(stepper.roots, a, rein)
                refine = {k: (herm if event_location == "hermite" or (event_location == "auto" and k == "apex")
                              else rein) for k in EVENT_KINDS}
                new = ev_state.scan(model, p, np.r_[t_prev, tc], np.vstack([x_prev[None, :], Xc]), refine)
                self.events.extend(new)
                self.n_events_rootfind = ev_state.n_rootfind
                if stop_at and stop_time is None:
                    hit = [e for e in new if e["kind"] == stop_at]
                    if hit:
                        stop_time = hit[0]["t"] + stop_delay
            if progress:
                print(f"  simulate: t = {b:.3f} / {tf:.3f} s", file=sys.stderr, flush=True)
            if stop_time is not None and self.out.t_last >= stop_time:
                break
            if b < tf:  # the run's bounds, between integrator calls
                stepper.check_bounds(b)
        return stop_time

    def trimmed(self, stop_time):
        """``(t, X, U, events)`` as arrays, ended at ``stop_time`` (if it falls inside the output): the last
        piece integrated to it (the torque is linear inside an output interval), so that the final state —
        and the power balance there — is the integrator's, not an interpolation."""
        (t_arr, X_arr, U_arr), events = self.out.arrays(), self.events
        if stop_time is None or stop_time >= t_arr[-1]:
            return t_arr, X_arr, U_arr, events
        nu = self.model.nu
        k = int(np.sum(t_arr <= stop_time))
        ue = np.array([np.interp(stop_time, t_arr[k - 1:k + 1], U_arr[k - 1:k + 1, c]) for c in range(nu)])
        xe = X_arr[k - 1]
        if t_arr[k - 1] < stop_time:
            xe = self.stepper.run(X_arr[k - 1], U_arr[k - 1], ue, stop_time - t_arr[k - 1], 1)[-1]
        t_arr = np.r_[t_arr[:k], stop_time] if t_arr[k - 1] < stop_time else t_arr[:k]
        X_arr = np.vstack([X_arr[:k], xe]) if len(t_arr) > k else X_arr[:k]
        U_arr = np.vstack([U_arr[:k], ue]) if len(t_arr) > k else U_arr[:k]
        return t_arr, X_arr, U_arr, [e for e in events if e["t"] <= stop_time]


def _at_last_output(err, model, p, out, events, power_tol, stepper):
    """A bound's error restated at the run's last stored output (of the :class:`_Output` ``out``): its
    time, state and the result up to there (assembled on first access of ``err.partial``)."""
    t_last, nx = out.t_last, stepper.nx
    if isinstance(err, _limits.WallClockExceeded):
        err = _limits.wall_error("simulate", _limits.current_limits(), t_reached=t_last)
    err.x_last, err.t_last, err.t_reached, err.t_fail = out.x_last[:nx], t_last, t_last, t_last
    err._x_aug = out.x_last
    out, events = out.copy(), list(events)
    err.partial = lambda: _partial(model, p, out, events, power_tol, stepper, err, None, None, t_last, 1.0)
    return err


def _run_chunk(stepper: _Stepper, xa, ua, ub, a, T, n_out, guards=None):
    """Integrate one chunk (``guards``: with rootfinding, see :meth:`_Stepper.run`); on failure find the
    last good output by bisection and raise."""
    try:
        Xc = stepper.run(xa, ua, ub, T, n_out, guards=guards)
        ok = np.all(np.isfinite(Xc))
        reason = "the state became non-finite"
    except _limits.RunLimitExceeded:
        raise
    except RuntimeError as exc:
        ok, Xc = False, None
        reason = str(exc).strip().splitlines()[-1][:300]
        if "IDA_TOO_MUCH_WORK" in str(exc) and stepper.budget_binds:
            # one output interval needed more steps than the budget's cap: no bisection (it would repeat
            # the work); the run ends where this call started
            raise stepper.restate(stepper.budget.cap_error(a)) from None
    if ok:
        return Xc
    # bisection for the longest good prefix (resolution: one output interval)
    lo, hi = 0, n_out  # lo outputs known good, hi fails
    x_last, t_last = xa, a
    while hi - lo > 1 and not _limits.deadline_passed() and not stepper.budget.over(a + T):
        mid = (lo + hi) // 2
        try:
            xm = stepper.run(xa, ua, ua + (ub - ua) * mid / n_out, T * mid / n_out, 1, refine=True)[-1]
            good = np.all(np.isfinite(xm))
        except RuntimeError:  # a failed prefix (or the wall clock, which also ends the loop)
            good = False
        if good:
            lo, x_last, t_last = mid, xm, a + T * mid / n_out
        else:
            hi = mid
    t_fail = a + T * hi / n_out
    nx = stepper.nx
    err = SimulationError(f"integration failed between t = {t_last:.6g} s and t = {t_fail:.6g} s: {reason}. "
                          f"Last good state at t = {t_last:.6g} s (attribute x_last; the run up to it: partial).",
                          t_fail=t_fail, reason=reason, x_last=x_last[:nx], t_last=t_last)
    err._x_aug = x_last
    raise err


def _partial(model, p, out, events, power_tol, stepper, err, ua, ub, a, T):
    """The :class:`SimulationResult` up to the last good output before a failure (or None); ``out`` the
    run's :class:`_Output`."""
    t, X, U = out.arrays()
    if err.t_last is not None and err.t_last > t[-1]:
        t = np.r_[t, err.t_last]
        X = np.vstack([X, err._x_aug[None, :]])
        U = np.vstack([U, (ua + (ub - ua) * (err.t_last - a) / T)[None, :]])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PowerBalanceWarning)
            res = _assemble(model, p, t, X, U, list(events), power_tol, stepper.opts.mode)
    except Exception:  # noqa: BLE001 - a partial result is a courtesy; the integration error is what counts
        return None
    res.stats = {"n_steps": stepper.n_steps, "mode": stepper.opts.mode, "accuracy": stepper.opts.accuracy,
                 "rtol": stepper.opts.tolerances[0], "atol": stepper.opts.tolerances[1], "failed_at_s": err.t_fail,
                 "backend": "+".join(sorted(stepper.backends)) or None}
    return res


def _refiner(stepper: _Stepper, ua, ub, a, T, n_sub: int = 64):
    """Return f(t_left, x_left, t_right, x_right) -> (t_sub, X_sub): re-integration of one output interval
    from its left state on a fine grid."""
    def refine(tl, xl, tr, xr):
        dt = tr - tl
        s0, s1 = (tl - a) / T, (tl + dt - a) / T
        u0, u1 = ua + (ub - ua) * s0, ua + (ub - ua) * s1
        X = stepper.run(xl, u0, u1, dt, n_sub, refine=True)
        return tl + dt * np.linspace(0, 1, n_sub + 1), np.vstack([xl[None, :], X])
    return refine


def _interpolator(model, p, ua, ub, a, T, n_sub: int = 64):
    """Return f(t_left, x_left, t_right, x_right) -> (t_sub, X_sub): the cubic Hermite interpolant of the
    augmented state ``[x; e]`` between two outputs, from their values and derivatives (``ode_power`` at the
    two ends, the torque linear in between), on a fine grid.  Its error is O(h⁴ x⁗) where the motion is
    smooth; across a contact switch (take-off, touch-down) the acceleration has a kink and it is O(h² Δa)."""
    f = model.functions["ode_power"]

    def deriv(t, x):
        u = ua + (ub - ua) * (t - a) / T
        xdot, pw = f(x[:model.nx], u, p)
        return np.r_[xdot.full().ravel(), pw.full().ravel()]

    def refine(tl, xl, tr, xr):
        h = tr - tl
        fl, fr = deriv(tl, xl), deriv(tr, xr)
        s = np.linspace(0, 1, n_sub + 1)[:, None]
        h00, h10, h01, h11 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        X = h00 * xl[None, :] + h10 * h * fl[None, :] + h01 * xr[None, :] + h11 * h * fr[None, :]
        X[0], X[-1] = xl, xr
        return tl + h * s.ravel(), X
    return refine


class _RootLocator:
    """Take-off and touch-down at the zero crossings of ``lowest_node_height`` that IDAS's rootfinding found
    in a chunk (C backend; ``roots`` from :meth:`SundialsIntervalIntegrator.run_roots`, times from the
    chunk's start ``a``): the event of an output interval ``(t_l, t_r]`` is its first crossing in the
    event's direction (rising: take-off, falling: touch-down), the state there on IDAS's interpolating
    polynomial (the same polynomial the outputs come from: accurate to the integration tolerance, no
    second integration).  Where IDAS saw no such crossing (e.g. two inside one step) ``fallback``
    re-integrates the interval (:func:`_refiner`)."""

    def __init__(self, roots, a, fallback):
        self.t, self.dir, self.x = a + roots["t"], roots["dir"], roots["x"]
        self.fallback = fallback

    def locate(self, kind, model, p, tl, tr):
        """The event dict (as :meth:`_EventState._locate` gives it) or None (no crossing found)."""
        if kind not in ("take-off", "touch-down"):
            return None
        want = 1 if kind == "take-off" else -1
        k = np.flatnonzero((self.t > tl) & (self.t <= tr) & (self.dir == want))
        if k.size == 0:
            return None
        xe = self.x[k[0]]
        zmin, vz, zc = event_signals(model, p, xe[None, :])
        return {"kind": kind, "t": float(self.t[k[0]]), "com_z": float(zc[0]), "com_vz": float(vz[0]), "x": xe.copy()}


class _EventState:
    """Tracks the contact phase across chunks and locates the events of :data:`~el_tensegrity.sim.events.EVENTS`
    in each new chunk of output, from the guard Functions evaluated on the dense output."""

    def __init__(self):
        self.in_flight = None  # unknown until the first sample
        self.apex_done = False  # the current flight phase has had its apex
        self.n_rootfind = 0  # events located by a _RootLocator

    def scan(self, model, p, t, X, refine):
        out = []
        zmin, vz, zc = event_signals(model, p, X)
        if self.in_flight is None:
            # a run that starts airborne is in a flight phase whose apex is still to come
            self.in_flight = bool(zmin[0] > 0)
        # only where the contact phase changes or ż_G crosses zero downwards can anything happen (the phase
        # after sample k is zmin[k + 1] > 0): the loop visits those samples, in order.  The phase carried
        # over is that of the first sample (a scan leaves in_flight = zmin[-1] > 0, and the next chunk starts
        # at that sample)
        air = zmin > 0
        cand = np.flatnonzero((air[1:] != air[:-1]) | ((vz[:-1] > 0) & (vz[1:] <= 0)))
        for k in cand:
            seg = (t[k], X[k], t[k + 1], X[k + 1])
            if not self.in_flight and zmin[k + 1] > 0:
                out.append(self._locate("take-off", model, p, seg, refine))
                self.in_flight, self.apex_done = True, False
            elif self.in_flight and zmin[k + 1] <= 0:
                out.append(self._locate("touch-down", model, p, seg, refine))
                self.in_flight = False
            if self.in_flight and not self.apex_done and vz[k] > 0 >= vz[k + 1]:
                out.append(self._locate("apex", model, p, seg, refine))
                self.apex_done = True
        return out

    def _locate(self, kind, model, p, seg, refine):
        loc = refine[kind]
        if isinstance(loc, _RootLocator):
            ev = loc.locate(kind, model, p, seg[0], seg[2])
            if ev is not None:
                self.n_rootfind += 1
                return ev
            loc = loc.fallback
        ts, Xs = loc(*seg)
        zmin, vz, zc = event_signals(model, p, Xs)
        if kind == "touch-down":
            idx = np.where(zmin[1:] <= 0)[0]
        elif kind == "apex":
            idx = np.where(vz[1:] <= 0)[0]
        else:
            idx = np.where(zmin[1:] > 0)[0]
        j = int(idx[0]) if idx.size else len(ts) - 2
        sig = vz if kind == "apex" else zmin  # the crossing of this signal through zero
        s = 1.0 if sig[j + 1] == sig[j] else float(np.clip(sig[j] / (sig[j] - sig[j + 1]), 0, 1))
        te = ts[j] + s * (ts[j + 1] - ts[j])
        xe = (1 - s) * Xs[j] + s * Xs[j + 1]
        h = ts[j + 1] - ts[j]
        # cubic Hermite of the COM height (velocity from the state) at the located time
        z0, z1, v0, v1 = zc[j], zc[j + 1], vz[j], vz[j + 1]
        h00, h10, h01, h11 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        z_e = h00 * z0 + h10 * h * v0 + h01 * z1 + h11 * h * v1
        return {"kind": kind, "t": float(te), "com_z": float(z_e), "com_vz": float((1 - s) * v0 + s * v1),
                "x": xe[:model.nx]}


# ------------------------------------------------------------------------------------------------ assembly
def _assemble(model, p, t, X, U, events, power_tol, mode: str = "interpreted") -> SimulationResult:
    """The result: energies, COM and power balance now (one mapped call of :func:`observables`, compiled in
    compiled ``mode``), the other dense outputs when they are first read
    (:class:`~el_tensegrity.sim.observables.LazyExtras`)."""
    nx, nq, nu = model.nx, model.nq, model.nu
    N = t.size
    Q, V = X[:, :nq].T, X[:, nq:nx].T
    obs = evaluate_mapped(observables(model, mode), [X[:, :nx].T, p[:, None]], N)
    n_e = len(ENERGY_TERMS) + 1
    energy = {nm: obs[k].ravel() for k, nm in enumerate(list(ENERGY_TERMS) + ["total"])}
    com, com_vel = obs[n_e], obs[n_e + 1]
    nd = len(DISSIPATION_TERMS)
    diss = {nm: X[:, nx + k].copy() for k, nm in enumerate(DISSIPATION_TERMS)}
    W = X[:, nx + nd:nx + nd + nu].copy()
    D_tot = sum(diss.values())
    resid = energy["total"] - energy["total"][0] + D_tot - W.sum(axis=1)
    T = energy["kinetic"]
    Vtot = energy["total"] - T
    scale = max(float(np.max(T)), float(np.max(np.abs(Vtot - Vtot[0]))), float(D_tot[-1]),
                float(np.sum(np.abs(W[-1]))), 1e-9)
    extras = LazyExtras(model, p, Q, V, U.T, {"com": com, "com_vel": com_vel, "dissipated_total": D_tot})
    res = SimulationResult(t=t, x=X[:, :nx], u=U, nq=nq, extras=extras, energy=energy, dissipated=diss,
                           motor_work=W, events=events, power_residual=resid, energy_scale=scale)
    rel = res.power_balance_relative
    if not np.isfinite(rel) or rel > power_tol:
        warnings.warn(f"POWER BALANCE VIOLATED: max |E(t) - E(0) + D(t) - W(t)| = {res.power_balance_residual_J:.3e} J"
                      f" = {rel:.2e} of the energy scale {scale:.3g} J (tolerance {power_tol:.1e}); tighten rtol/atol "
                      f"or check the model", PowerBalanceWarning, stacklevel=3)
    return res
