r"""Run bounds: a step budget per simulated second and a wall-clock limit, so that no simulation or solve
runs forever.

Two bounds, both reported in the error that ends a run (:class:`RunLimitExceeded`):

* **Step budget** ``max_steps_per_second`` (default :data:`DEFAULT_MAX_STEPS_PER_SECOND`): a run of
  simulated length ``Δt`` may take ``max_steps_per_second · Δt + STEP_BUDGET_FLOOR`` integrator steps.
  SUNDIALS bounds its steps per *output interval* (``max_num_steps``), so a run uses both: every IDAS call
  gets ``max_num_steps = ceil(BURST · max_steps_per_second · dt_out) + STEP_BUDGET_FLOOR`` per output
  interval of length ``dt_out`` (a burst of steps at an impact or a release is normal; a run that needs
  ``BURST`` times its average budget for a whole output interval is not), and the steps are charged to the
  run's budget after every call (:class:`StepBudget`).  Exhausting either raises
  :class:`StepBudgetExceeded` with the time reached.
* **Wall clock** ``max_wall_s`` (default: none): a deadline on ``time.monotonic()``.  It is checked between
  integrator calls, and — in the main thread, where POSIX signals are delivered — a ``SIGALRM`` at the
  deadline interrupts a running CasADi call (IDAS and IPOPT poll for interrupts in their callbacks: measured
  < 10 ms late, no cost before it fires).  It raises :class:`WallClockExceeded`.

The bounds are set per call (``simulate(..., max_steps_per_second=..., max_wall_s=...)``) or for a block of
code (``with run_limits(max_wall_s=60): ...``), which is how a command bounds *everything* it runs — the rest
state's settling, the jump, a form finding — without threading options through every function.  A nested
block can only tighten: the smaller budget and the earlier deadline win.  The context is a
:mod:`contextvars` variable: each thread (and each worker process) has its own; there is no global state.
"""

from __future__ import annotations

import contextvars
import math
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace

__all__ = ["DEFAULT_MAX_STEPS_PER_SECOND", "STEP_BUDGET_FLOOR", "BURST", "RunLimitExceeded",
           "StepBudgetExceeded", "WallClockExceeded", "Limits", "current_limits", "run_limits", "StepBudget",
           "check_wall", "deadline_passed", "interruptible", "interrupted_by_deadline", "wall_error"]

#: Integrator steps allowed per simulated second.  The standard jump takes ≈ 7.7 k steps/s (19 k for
#: 2.5 s at rtol 1e-6); 10⁵ leaves a margin of 13× for stiffer designs and tighter tolerances.
DEFAULT_MAX_STEPS_PER_SECOND = 100_000
#: Steps every run may take whatever its length (the start-up of an integrator after a restart).
STEP_BUDGET_FLOOR = 2_000
#: How far one output interval may exceed the average budget (impacts and releases concentrate steps).
BURST = 20.0


class RunLimitExceeded(RuntimeError):
    """A run reached one of its bounds.  ``limit`` is ``"max_steps_per_second"`` or ``"max_wall_s"``,
    ``bound`` its value, ``used`` what the run used (steps, s), ``t_reached`` the simulated time reached
    (s, or None for a solve); like a :class:`~el_tensegrity.sim.SimulationError`, ``x_last``/``t_last``
    (the last good state and its time) and ``partial`` (the result up to it) when a simulation was cut."""

    limit = ""

    def __init__(self, message: str, *, bound: float | None = None, used: float | None = None,
                 t_reached: float | None = None, x_last=None, t_last: float | None = None, partial=None):
        super().__init__(message)
        self.bound, self.used, self.t_reached = bound, used, t_reached
        self.x_last, self.t_last, self.partial = x_last, t_last, partial
        self.t_fail = t_reached


class StepBudgetExceeded(RunLimitExceeded):
    """The integrator needed more steps than ``max_steps_per_second`` allows."""

    limit = "max_steps_per_second"


class WallClockExceeded(RunLimitExceeded):
    """The run reached its wall-clock limit ``max_wall_s``."""

    limit = "max_wall_s"


# ------------------------------------------------------------------------------------------------ limits
@dataclass(frozen=True)
class Limits:
    """The bounds in force: ``max_steps_per_second`` (None: unbounded), ``max_wall_s`` (the limit as
    given, for messages) and ``deadline`` (``time.monotonic()`` value, None: none)."""

    max_steps_per_second: float | None = DEFAULT_MAX_STEPS_PER_SECOND
    max_wall_s: float | None = None
    deadline: float | None = None

    def remaining_s(self) -> float:
        return math.inf if self.deadline is None else self.deadline - time.monotonic()


_LIMITS: contextvars.ContextVar[Limits] = contextvars.ContextVar("el_tensegrity_run_limits", default=Limits())


def current_limits() -> Limits:
    """The bounds of the innermost :func:`run_limits` block (defaults outside any)."""
    return _LIMITS.get()


def _positive(name, v, integer=False):
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} = {v!r} is not allowed: must be None or a finite number > 0"
                         + (" (steps per simulated second)" if integer else " (s)"))
    return float(v)


def tightened(max_steps_per_second=None, max_wall_s=None) -> Limits:
    """The current limits tightened by the given ones (the smaller budget, the earlier deadline)."""
    cur = current_limits()
    sps = _positive("max_steps_per_second", max_steps_per_second, integer=True)
    wall = _positive("max_wall_s", max_wall_s)
    if sps is not None:
        cur = replace(cur, max_steps_per_second=sps if cur.max_steps_per_second is None
                      else min(sps, cur.max_steps_per_second))
    if wall is not None:
        dl = time.monotonic() + wall
        if cur.deadline is None or dl < cur.deadline:
            cur = replace(cur, max_wall_s=wall, deadline=dl)
    return cur


# ------------------------------------------------------------------------------------------------ the alarm
class _Deadline(BaseException):
    """Raised by the SIGALRM handler at the deadline inside an :func:`interruptible` call; a BaseException
    so that ``except Exception`` in the interrupted code does not swallow it."""


class _AlarmState(threading.local):
    def __init__(self):
        self.expired = False  # the alarm fired
        self.region = False  # inside an interruptible call


_ALARM = _AlarmState()


def _can_alarm() -> bool:
    return hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()


def _handler(signum, frame):
    _ALARM.expired = True
    if _ALARM.region:  # a CasADi call polls for interrupts and ends with a RuntimeError; Python code raises
        raise _Deadline()


@contextmanager
def interruptible():
    """Inside this block a CasADi call (IDAS, CVODES, IPOPT poll for interrupts in their callbacks) is
    interrupted at the deadline; outside it the alarm only marks the deadline, which the caller checks
    between calls (:func:`check_wall`) — so bookkeeping between calls is never cut in half."""
    prev, _ALARM.region = _ALARM.region, True
    try:
        yield
    finally:
        _ALARM.region = prev


@contextmanager
def _alarm(deadline: float | None):
    if deadline is None or not _can_alarm():
        yield
        return
    prev_handler = signal.getsignal(signal.SIGALRM)
    prev_delay, prev_interval = signal.getitimer(signal.ITIMER_REAL)
    t_set = time.monotonic()
    signal.signal(signal.SIGALRM, _handler)
    signal.setitimer(signal.ITIMER_REAL, max(deadline - t_set, 1e-4))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, prev_handler)
        if prev_delay > 0:  # give an outer timer (ours or someone else's) its remaining time
            left = prev_delay - (time.monotonic() - t_set)
            signal.setitimer(signal.ITIMER_REAL, max(left, 1e-4), prev_interval)


def deadline_passed(limits: Limits | None = None) -> bool:
    lim = limits or current_limits()
    return lim.deadline is not None and time.monotonic() >= lim.deadline


def check_wall(where: str, limits: Limits | None = None, *, t_reached=None, **extra) -> None:
    """Raise :class:`WallClockExceeded` (saying ``where``) if the deadline has passed."""
    lim = limits or current_limits()
    if deadline_passed(lim):
        raise wall_error(where, lim, t_reached=t_reached, **extra)


def wall_error(where: str, limits: Limits, *, t_reached=None, **extra) -> WallClockExceeded:
    used = (limits.max_wall_s or 0.0) - limits.remaining_s()
    at = f" at t = {t_reached:.6g} s (simulated)" if t_reached is not None else ""
    return WallClockExceeded(f"{where}: wall-clock limit max_wall_s = {limits.max_wall_s:g} s reached{at} "
                             f"after {used:.3g} s", bound=limits.max_wall_s, used=used, t_reached=t_reached,
                             **extra)


@contextmanager
def run_limits(max_wall_s: float | None = None, max_steps_per_second: float | None = None):
    """Bound every simulation and solve inside the block (see the module docstring); yields the
    :class:`Limits` in force.  Code inside checks them (``simulate`` does between integrator calls and
    interrupts a call at the deadline); :func:`check_wall` after a step that cannot be interrupted."""
    lim = tightened(max_steps_per_second, max_wall_s)
    token = _LIMITS.set(lim)
    try:
        with _alarm(lim.deadline if max_wall_s is not None else None):
            yield lim
    finally:
        _LIMITS.reset(token)


def interrupted_by_deadline(exc: BaseException, limits: Limits | None = None) -> bool:
    """Whether ``exc`` (e.g. CasADi's ``RuntimeError`` "... KeyboardInterrupt" from an interrupted call)
    is the wall-clock alarm."""
    return isinstance(exc, _Deadline) or (deadline_passed(limits) and "KeyboardInterrupt" in str(exc))


# ------------------------------------------------------------------------------------------------ the budget
class StepBudget:
    """The step account of one run that starts at simulated time ``t0``: :meth:`max_num_steps` (the
    per-output-interval cap for SUNDIALS), :meth:`charge` (after each call; raises
    :class:`StepBudgetExceeded`)."""

    def __init__(self, t0: float, where: str = "simulate", limits: Limits | None = None):
        self.limits = limits or current_limits()
        self.t0, self.where = float(t0), where
        self.used = 0

    @property
    def per_second(self) -> float | None:
        return self.limits.max_steps_per_second

    def allowed(self, t: float) -> float:
        """Steps allowed for the run up to simulated time ``t``."""
        if self.per_second is None:
            return math.inf
        return self.per_second * max(t - self.t0, 0.0) + STEP_BUDGET_FLOOR

    def max_num_steps(self, dt_out: float, cap: int | None = None) -> int:
        """SUNDIALS ``max_num_steps`` (steps per output interval) for outputs ``dt_out`` s apart."""
        if self.per_second is None:
            return int(cap) if cap is not None else 10 ** 9
        n = int(math.ceil(BURST * self.per_second * dt_out)) + STEP_BUDGET_FLOOR
        return min(n, int(cap)) if cap is not None else n

    def charge(self, n_steps: int, t: float, **extra) -> None:
        """Add ``n_steps`` taken up to simulated time ``t``; raise :class:`StepBudgetExceeded` if the run
        is over its budget."""
        self.used += int(n_steps)
        if self.used > self.allowed(t):
            raise self.error(t, **extra)

    def error(self, t: float, reason: str = "", **extra) -> StepBudgetExceeded:
        span = max(t - self.t0, 0.0)
        why = f" ({reason})" if reason else ""
        return StepBudgetExceeded(
            f"{self.where}: step budget exhausted at t = {t:.6g} s{why}: {self.used} steps for {span:.4g} s "
            f"simulated, max_steps_per_second = {self.per_second:g} allows {self.allowed(t):.0f} "
            f"(+ {STEP_BUDGET_FLOOR} per run); the design is too stiff for its masses or the tolerance too "
            f"tight — raise max_steps_per_second (--max-steps-per-second) to go on",
            bound=self.per_second, used=self.used, t_reached=t, **extra)
