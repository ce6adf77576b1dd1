r"""Run bounds: a step budget per simulated second and a wall-clock limit, so that no simulation or solve
runs forever.

Two bounds, both reported in the error that ends a run (:class:`RunLimitExceeded`):

* **Step budget** ``max_steps_per_second`` (default :data:`DEFAULT_MAX_STEPS_PER_SECOND`): a run of
  simulated length ``Δt`` may take ``max_steps_per_second · Δt + STEP_BUDGET_FLOOR`` integrator steps.
  SUNDIALS bounds its steps per *output interval* only (``max_num_steps``), so a run uses three things
  (:class:`StepBudget`): every IDAS call gets ``max_num_steps = OUTPUT_FLOOR + BURST ·
  max_steps_per_second · dt_out`` per output interval of length ``dt_out`` (a burst of steps after a
  restart, an impact or a release is normal; one that needs ``BURST`` times the budget's rate for a whole
  output interval is not); the steps are charged to the run after every call and checked against
  ``max_steps_per_second · (t − t0) + STEP_BUDGET_FLOOR``; and the first call of a run, and every call
  while the run uses more than ``WINDOW_RATE_FRACTION`` of its budget's rate, covers at most
  ``WINDOW_S`` of simulated time, so that a run that is too stiff is stopped after a short window
  instead of a whole chunk.  Exhausting the budget raises :class:`StepBudgetExceeded` with the time
  reached.
* **Wall clock** ``max_wall_s`` (default: none): a deadline on ``time.monotonic()``.  It is checked between
  integrator calls, and — in the main thread, where POSIX signals are delivered — a ``SIGALRM`` at the
  deadline interrupts a running CasADi call (IDAS and IPOPT poll for interrupts in their callbacks: measured
  < 10 ms late, no cost before it fires).  It raises :class:`WallClockExceeded`.

The bounds are set per call (``simulate(..., max_steps_per_second=..., max_wall_s=...)``) or for a block of
code (``with run_limits(max_wall_s=60): ...``), which is how a command bounds *everything* it runs — the rest
state's settling, the jump, a form finding — without threading options through every function.  A nested
block can only tighten: the smaller budget and the earlier deadline win (the default budget is not a
bound a block tightens: the outermost block that sets a budget may raise it).  The context is a
``contextvars`` variable: each thread (and each worker process) has its own; there is no global state.
"""

from __future__ import annotations

import contextvars
import math
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace

__all__ = ["DEFAULT_MAX_STEPS_PER_SECOND", "STEP_BUDGET_FLOOR", "OUTPUT_FLOOR", "BURST", "WINDOW_S", "RunLimitExceeded",
           "StepBudgetExceeded", "WallClockExceeded", "Limits", "current_limits", "run_limits", "StepBudget",
           "check_wall", "deadline_passed", "interruptible", "interrupt_at_deadline", "interrupted_by_deadline",
           "wall_error", "bounded"]

#: Integrator steps allowed per simulated second.  The standard jump takes ≈ 7.7 k steps/s (19 k for
#: 2.5 s at rtol 1e-6); 10⁵ leaves a margin of 13× for stiffer designs and tighter tolerances.
DEFAULT_MAX_STEPS_PER_SECOND = 100_000
#: Steps every run may take whatever its length (the start-up of an integrator after a restart).
STEP_BUDGET_FLOOR = 2_000
#: Steps one output interval may always take: an IDAS restart from a small first step (measured: the
#: standard jump needs 160–320 steps in the 1 ms after its release, 7.7 on average).
OUTPUT_FLOOR = 500
#: How far one output interval may exceed the budget's average rate beyond :data:`OUTPUT_FLOOR`.
BURST = 5.0
#: While a run uses more than this fraction of its budget's rate (and in its first call), its integrator
#: calls cover at most ``WINDOW_S`` of simulated time, so the budget is checked that often.
WINDOW_RATE_FRACTION = 0.25
WINDOW_S = 0.05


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
        self.x_last, self.t_last = x_last, t_last
        self._partial, self._partial_fn = partial, None
        self.t_fail = t_reached

    @property
    def partial(self):
        """The result up to ``t_last`` (or None), assembled on first access: the run ends at its bound
        without spending time after it on output the caller may not want."""
        if self._partial is None and self._partial_fn is not None:
            fn, self._partial_fn = self._partial_fn, None
            self._partial = fn()
        return self._partial

    @partial.setter
    def partial(self, value):
        if callable(value) and not hasattr(value, "t"):
            self._partial, self._partial_fn = None, value
        else:
            self._partial, self._partial_fn = value, None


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
    #: whether a block set the step budget (the default may be raised by the outermost block that sets it;
    #: a block inside one that set it can only lower it)
    steps_set: bool = False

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
        keep = cur.steps_set and cur.max_steps_per_second is not None
        cur = replace(cur, max_steps_per_second=min(sps, cur.max_steps_per_second) if keep else sps,
                      steps_set=True)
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
    if deadline_passed():  # the alarm fired before the call (outside a region it only marked the deadline)
        raise _Deadline()
    prev, _ALARM.region = _ALARM.region, True
    try:
        yield
    finally:
        _ALARM.region = prev


@contextmanager
def interrupt_at_deadline(where: str):
    """Run a whole block as interruptible (any CasADi call in it, an IPOPT solve included, and its Python
    code): at the deadline it ends with :class:`WallClockExceeded` saying ``where``, and is checked once
    more at its end (a solver that caught the interrupt returns normally).  For work whose state may be
    abandoned — a command's computation, not a library routine with bookkeeping to finish."""
    try:
        with interruptible():
            yield
    except _Deadline:
        raise wall_error(where, current_limits()) from None
    check_wall(where)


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
            try:
                yield lim
            except _Deadline:  # the alarm reached Python code inside an interruptible block
                raise wall_error("run", lim) from None
    finally:
        _LIMITS.reset(token)


def bounded(fn):
    """Give ``fn`` the keyword arguments ``max_steps_per_second`` and ``max_wall_s``: it then runs inside
    ``run_limits(max_wall_s=..., max_steps_per_second=...)`` (None: the enclosing block's bounds)."""
    import functools
    import inspect

    @functools.wraps(fn)
    def wrapper(*args, max_steps_per_second=None, max_wall_s=None, **kw):
        with run_limits(max_wall_s=max_wall_s, max_steps_per_second=max_steps_per_second):
            return fn(*args, **kw)

    sig = inspect.signature(fn)
    extra = [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=None)
             for n in ("max_steps_per_second", "max_wall_s")]
    ps = list(sig.parameters.values())
    at = next((i for i, q in enumerate(ps) if q.kind is inspect.Parameter.VAR_KEYWORD), len(ps))
    wrapper.__signature__ = sig.replace(parameters=ps[:at] + extra + ps[at:])
    wrapper.__doc__ = (fn.__doc__ or "").rstrip() + (
        "\n\n    Other Parameters\n    ----------------\n    max_steps_per_second, max_wall_s\n"
        "        run bounds (:mod:`el_tensegrity.sim.limits`): integrator steps per simulated second (default "
        f"the enclosing\n        ``run_limits`` block's or {DEFAULT_MAX_STEPS_PER_SECOND}) and a wall-clock limit "
        "(s; default none);\n        the run ends with :class:`StepBudgetExceeded` / :class:`WallClockExceeded`.\n")
    return wrapper


def interrupted_by_deadline(exc: BaseException, limits: Limits | None = None) -> bool:
    """Whether ``exc`` — the ``RuntimeError`` CasADi raises when the alarm interrupts a call (its solver
    reports "res failed: KeyboardInterrupt" on stderr, not in the message) — ended a call at the deadline:
    any failure once the deadline has passed ends the run there."""
    return isinstance(exc, _Deadline) or deadline_passed(limits)


# ------------------------------------------------------------------------------------------------ the budget
#: The tolerance the default budget is sized for (the standard jump: ≈ 7.7 k steps per second at rtol 1e-6).
BUDGET_REFERENCE_RTOL = 1e-6


def default_rate(rtol: float | None, base: float = DEFAULT_MAX_STEPS_PER_SECOND) -> float:
    """The default step budget for a run at relative tolerance ``rtol``: ``base · (1e-6/rtol)^(1/3)`` below
    rtol 1e-6, ``base`` above.  A BDF method of order q takes steps ``h ∝ rtol^(1/(q+1))``; at order 2 (the
    lowest IDAS uses for long) the step count grows as ``rtol^(-1/3)`` — 10× at the reference accuracy
    1e-9, whose runs the unscaled budget stopped (7.4 k steps in the first 0.05 s of an OCP's verification)."""
    if rtol is None or not rtol < BUDGET_REFERENCE_RTOL:
        return base
    return base * (BUDGET_REFERENCE_RTOL / rtol) ** (1.0 / 3.0)


class StepBudget:
    """The step account of one run that starts at simulated time ``t0`` with outputs ``dt_out`` s apart:
    :attr:`max_num_steps` (the per-output-interval cap for SUNDIALS), :meth:`note` (steps taken, after
    each call), :meth:`check` / :meth:`charge` (raise :class:`StepBudgetExceeded` when over budget)."""

    def __init__(self, t0: float = 0.0, dt_out: float | None = None, where: str = "simulate",
                 limits: Limits | None = None, rtol: float | None = None):
        self.limits = limits or current_limits()
        self.t0, self.dt_out, self.where = float(t0), dt_out, where
        self.used = 0
        self.rtol = rtol

    @property
    def per_second(self) -> float | None:
        """The budget's rate: the one set by a block or a call, else the default scaled to the run's
        tolerance (``default_rate``)."""
        if self.limits.steps_set or self.limits.max_steps_per_second is None:
            return self.limits.max_steps_per_second
        return default_rate(self.rtol, self.limits.max_steps_per_second)

    def allowed(self, t: float) -> float:
        """Steps allowed for the run up to simulated time ``t``."""
        if self.per_second is None:
            return math.inf
        return self.per_second * max(t - self.t0, 0.0) + STEP_BUDGET_FLOOR

    def max_num_steps(self, dt_out: float | None = None, cap: int | None = None) -> int:
        """SUNDIALS ``max_num_steps`` (steps per output interval) for outputs ``dt_out`` s apart (default:
        the run's), at most ``cap``."""
        dt = self.dt_out if dt_out is None else dt_out
        if self.per_second is None or dt is None:
            return int(cap) if cap is not None else 10 ** 9
        n = int(math.ceil(BURST * self.per_second * dt)) + OUTPUT_FLOOR
        return min(n, int(cap)) if cap is not None else n

    def window(self, t: float, first: bool) -> float:
        """The longest simulated span the next integrator call may cover (s): ``WINDOW_S`` for the
        first call of a run and while its rate is above ``WINDOW_RATE_FRACTION`` of the budget's,
        otherwise unlimited."""
        if self.per_second is None:
            return math.inf
        span = t - self.t0
        if first or span <= 0 or self.used > WINDOW_RATE_FRACTION * self.per_second * span:
            return WINDOW_S
        return math.inf

    def windows(self, bounds, split: bool = True):
        """The intervals ``(a, b)`` of the chunk boundaries ``bounds``, each cut to :meth:`window` when
        ``split`` (decided when the interval is reached, from the steps taken so far)."""
        first = True
        for a, b in zip(bounds[:-1], bounds[1:]):
            while True:
                w = self.window(a, first) if split else math.inf
                first = False
                if b - a <= w + 1e-12:
                    yield a, b
                    break
                yield a, a + w
                a = a + w

    def note(self, n_steps: int) -> None:
        """Add ``n_steps`` to the account (no check)."""
        self.used += int(n_steps or 0)

    def over(self, t: float) -> bool:
        return self.used > self.allowed(t)

    def check(self, t: float, **extra) -> None:
        """Raise :class:`StepBudgetExceeded` if the steps so far exceed the budget up to time ``t``."""
        if self.over(t):
            raise self.error(t, **extra)

    def charge(self, n_steps: int, t: float, **extra) -> None:
        """:meth:`note` then :meth:`check`."""
        self.note(n_steps)
        self.check(t, **extra)

    def error(self, t: float, reason: str = "", **extra) -> StepBudgetExceeded:
        span = max(t - self.t0, 0.0)
        why = f" ({reason})" if reason else ""
        return StepBudgetExceeded(
            f"{self.where}: step budget exhausted at t = {t:.6g} s{why}: {self.used} steps for {span:.4g} s "
            f"simulated, max_steps_per_second = {self.per_second:g} allows {self.allowed(t):.0f} "
            f"({self.per_second:g}/s + {STEP_BUDGET_FLOOR} per run); the design is too stiff for its masses "
            f"or the tolerance too tight — raise max_steps_per_second (--max-steps-per-second) to go on",
            bound=self.per_second, used=self.used, t_reached=t, **extra)

    def cap_error(self, t: float, **extra) -> StepBudgetExceeded:
        """The error when one output interval needed more than :attr:`max_num_steps` steps."""
        cap = self.max_num_steps()
        self.used += cap  # at least: the call that failed took them
        return self.error(t, reason=f"more than {cap} steps within one output interval of {self.dt_out:g} s: "
                                    f"{OUTPUT_FLOOR} + {BURST:g}× the budget's rate", **extra)
