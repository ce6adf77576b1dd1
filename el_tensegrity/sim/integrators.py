r"""The public integrator layer: named, differentiable CasADi Functions that integrate the model.

:func:`integrator` returns a CasADi Function

    F(x0, u, p, T) → (x, xf, dissipated, motor_work)

==============  ======================  ======================================================================
input / output  shape                   meaning
==============  ======================  ======================================================================
``x0``          nx                      initial state ``[q; v]`` (m, m/s), on the constraint manifold
``u``           nu × K                  torque-profile parameters (N·m), one column per knot, see below
``p``           n_p                     runtime parameter vector (``model.parameters(params)``)
``T``           1                       duration (s), > 0; differentiable like every other input
``x``           nx × N                  states at the output grid (fractions of ``T``, last = 1)
``xf``          nx                      final state ``x(T)``
``dissipated``  len(DISSIPATION_TERMS)  energy dissipated since ``t = 0`` by each mechanism of
                × N                     :data:`~el_tensegrity.model.DISSIPATION_TERMS` (rows in that order), J
``motor_work``  nu × N                  work done by each motor since ``t = 0`` (J), ``∫ −u_k α̇_k dt``
==============  ======================  ======================================================================

so that along every output the power balance ``E(x) − E(x0) + Σ dissipated − Σ motor_work = 0`` holds to
the integration tolerance (``E`` = the model's ``energy`` Function, output ``total``).

Torque parameterisation (:class:`~el_tensegrity.control.TorqueParameterisation`): constant, zero-order
hold or piecewise linear, over knots given as *fractions* ``s_k`` of ``T`` (so ``T`` stays a smooth input:
knot times ``s_k T`` move with it).  Each knot interval ``[s_a, s_b]`` is one call of an
:class:`IntervalIntegrator`: the DAE written in normalised time ``τ ∈ [0, 1]``,

    dx/dτ = h · F(x, u_a + (u_b − u_a) τ, p),   de/dτ = h · P(x, u(τ), p),   h = (s_b − s_a) T,

with ``F, P`` the model Function ``ode_power`` (state derivative; power of every dissipation mechanism and
motor).  The torque is linear inside an interval, so the integrator never steps across a kink or a jump of
``u``; the intervals are chained inside the returned Function.  (A single integrator over a many-point
grid with the torques as integrator controls made IPOPT crash in earlier trials; one call per knot interval
with the torque as a parameter is what works — see ``docs/simulation.md``.)

Output grid (``grid``): ``None`` → the end of every knot interval (N = number of intervals); an integer
``n`` → ``n`` equally spaced outputs inside every interval; a sequence → those fractions of ``T`` (strictly
increasing in (0, 1], the last one 1).  :func:`output_fractions` gives the fractions of a choice.

Options (:class:`IntegratorOptions`): ``mode`` (``"compiled"``: the content-hash cached C library of
``ode_power`` with its Jacobian and one forward and one reverse directional derivative, which IDAS's
forward and adjoint sensitivities need; ``"interpreted"``: the SX Function inlined into the DAE),
``method`` (``"idas"``; ``"bdf"`` and ``"adams"`` through CVODES), ``rtol``, ``atol``, ``linear_solver``,
``max_num_steps``, ``max_step`` (fraction of a knot interval) and ``power_states`` (the power quadratures
as states inside IDAS's error test — the default, which the simulator has always used — or as IDAS
quadratures outside it) and ``backend`` (``"casadi"``; ``"sundials"``: the optional C SUNDIALS IDAS backend
of :mod:`~el_tensegrity.sim.sundials_backend` for the numeric knot intervals
:func:`~el_tensegrity.sim.simulate` runs —
the symbolic Functions of :func:`integrator` always chain CasADi's IDAS; ``"auto"``, the default: the C
one where available).

Caching: every Function is built once per model and options and kept in the simulation layer's one cache
(:mod:`el_tensegrity.sim._cache`, a ``WeakKeyDictionary`` on the model: entries die with the model).

Sensitivities: the Function is an MX graph of integrator calls, so ``casadi.jacobian``, ``gradient``,
``F.forward``, ``F.reverse`` and IPOPT differentiate it through IDAS's forward and adjoint sensitivity
analysis (the augmented-system Newton matrix without its second-order correction, so that the compiled
model needs first derivatives only).  Measured accuracy: ``docs/simulation.md`` ("Sensitivities").
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
import threading
from dataclasses import dataclass, replace
from typing import Sequence

import casadi as ca
import numpy as np

from ..codegen.key import JACOBIANS
from ..control.actuation import TorqueParameterisation
from ..model import DISSIPATION_TERMS
from ._cache import cached

__all__ = ["integrator", "IntegratorOptions", "ACCURACY", "IntervalIntegrator", "interval_integrator", "output_fractions",
           "model_functions_for", "METHODS", "LINEAR_SOLVERS", "MODES", "SENSITIVITY_DERIVATIVES", "BACKENDS",
           "resolve_backend", "use_backend"]

MODES = ("compiled", "interpreted")
#: method → (CasADi plugin, plugin options).  ``adams`` uses functional iteration: for smooth, non-stiff,
#: conservative runs (the passive energy checks); the contact model is stiff and wants ``idas``/``bdf``.
METHODS = {
    "idas": ("idas", {}),
    "bdf": ("cvodes", {}),
    "adams": ("cvodes", {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}),
}
#: CasADi linear-solver plugins usable for the Newton systems (those present in the installed CasADi).
LINEAR_SOLVERS = tuple(n for n in ("csparse", "qr", "lapacklu", "lapackqr", "ldl", "mumps", "symbolicqr")
                       if ca.has_linsol(n))
#: Derivatives compiled with ``ode_power``: the Jacobian (Newton matrix) and one forward and one reverse
#: directional derivative (forward / adjoint sensitivities).  One library serves simulation and optimisation.
SENSITIVITY_DERIVATIVES = ("jac", "fwd", "adj")
#: Integrator backends: ``"casadi"`` (CasADi's ``idas`` / ``cvodes`` plugins), ``"sundials"`` (the C SUNDIALS
#: IDAS backend, :mod:`el_tensegrity.sim.sundials_backend`: numeric knot intervals, method ``"idas"``,
#: compiled mode), ``"auto"`` (the C backend where it is available and applies, else CasADi).
BACKENDS = ("casadi", "sundials", "auto")
#: The backend of an ``IntegratorOptions()`` that names none: :func:`use_backend`'s inside its block, else
#: ``$EL_TENSEGRITY_BACKEND``, else ``"auto"`` (the C backend agrees with CasADi's IDAS to the integration
#: tolerance and integrates the standard jump ≈ 1.9× faster: docs/performance.md, section 6).
DEFAULT_BACKEND_ENV = "EL_TENSEGRITY_BACKEND"
_DEFAULT_BACKEND: contextvars.ContextVar = contextvars.ContextVar("el_tensegrity_backend", default=None)


@contextlib.contextmanager
def use_backend(backend: str):
    """Inside the block (this thread / context), ``IntegratorOptions()`` without a ``backend`` — e.g. the
    ones :func:`~el_tensegrity.sim.simulate` builds — take ``backend`` (one of :data:`BACKENDS`)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend = {backend!r} is not allowed: choose one of {BACKENDS}")
    token = _DEFAULT_BACKEND.set(backend)
    try:
        yield
    finally:
        _DEFAULT_BACKEND.reset(token)


# ---------------------------------------------------------------------------------------------- options
#: Named tolerance presets: ``accuracy`` → (rtol, atol), atol one number or (positions m, velocities m/s,
#: power integrals J).  What each guarantees on the standard jump (apex, clearance, flight time against an
#: rtol-1e-9 reference; docs/performance.md):
#:
#: * ``"default"`` — rtol 1e-5, atol 1e-7 m / 1e-5 m/s / 1e-5 J: apex within 1e-4 relative (measured
#:   −2.6e-5), clearance and flight time within 5e-4, power balance 1.2e-5 of the energy scale (with the
#:   Baumgarte rate 200 s⁻¹; 6.5e-5 at 20 s⁻¹, where the constraint drift λᵀg dominated it); 2.8× fewer
#:   steps than ``"legacy"``.  The step is limited by the absolute tolerance on the velocities of the light
#:   end nodes (contact vibration, ~450 Hz modes), which the apex does not need to nm/s.
#: * ``"reference"`` — rtol 1e-9, atol 1e-12: the tight reference the other presets are measured against.
#: * ``"legacy"`` — rtol 1e-6, atol 1e-9 on every state: the default before issue 8 (apex within 3e-7).
ACCURACY = {
    "default": (1e-5, (1e-7, 1e-5, 1e-5)),
    "reference": (1e-9, 1e-12),
    "legacy": (1e-6, 1e-9),
}


@dataclass(frozen=True)
class IntegratorOptions:
    """Integrator settings; hashable, so they are part of the cache key.

    ``accuracy`` names a tolerance preset of :data:`ACCURACY` (``"default"``, ``"reference"``,
    ``"legacy"``); ``rtol`` / ``atol``, when given, override the preset's.  ``rtol`` is SUNDIALS's relative
    tolerance; ``atol`` the absolute tolerance — one number for every state (and for the power
    quadratures), or a triple ``(positions m, velocities m/s, power integrals J)``; :attr:`tolerances`
    gives the pair in force.  A per-component ``atol`` is realised by integrating the scaled states
    ``x̃_i = x_i / s_i``, ``s_i = atol_i / atol_q``, with the scalar tolerance ``atol_q``: SUNDIALS's weighted
    error norm is then exactly the per-component one, for every method and for the forward and adjoint
    sensitivities (CasADi's ``abstolv`` covers the states only, not their sensitivities).  ``max_step`` bounds the step
    as a fraction of a knot interval (None: unbounded); ``max_num_steps`` bounds the steps per interval.
    ``backend`` (:data:`BACKENDS`): ``"casadi"``, ``"sundials"`` (the C SUNDIALS IDAS backend,
    :mod:`~el_tensegrity.sim.sundials_backend`, with ``sundials_linear_solver`` ``"schur"`` or ``"dense"``)
    or ``"auto"``; None takes :func:`use_backend`'s choice, else ``$EL_TENSEGRITY_BACKEND``, else
    ``"auto"`` — the way to choose it for :func:`~el_tensegrity.sim.simulate`, which builds its options
    itself.  :func:`resolve_backend` says
    which one a knot interval runs on.
    """

    mode: str = "compiled"
    method: str = "idas"
    rtol: float | None = None
    atol: float | tuple | None = None
    linear_solver: str = "csparse"
    max_num_steps: int = 200_000
    max_step: float | None = None
    power_states: bool = True
    accuracy: str = "default"
    jacobian: str = "structured"
    backend: str | None = None
    sundials_linear_solver: str = "schur"

    def __post_init__(self):
        if self.backend is None:  # the default (simulate() builds its options without a backend)
            env = _DEFAULT_BACKEND.get() or os.environ.get(DEFAULT_BACKEND_ENV) or "auto"
            if env not in BACKENDS:
                raise ValueError(f"${DEFAULT_BACKEND_ENV} = {env!r} is not allowed: choose one of {BACKENDS}")
            object.__setattr__(self, "backend", env)
        if self.backend not in BACKENDS:
            raise ValueError(f"backend = {self.backend!r} is not allowed: choose one of {BACKENDS}")
        if self.sundials_linear_solver not in ("schur", "dense"):
            raise ValueError(f"sundials_linear_solver = {self.sundials_linear_solver!r} is not allowed: choose "
                             f"'schur' or 'dense'")
        if self.mode not in MODES:
            raise ValueError(f"mode = {self.mode!r} is not allowed: choose 'compiled' or 'interpreted'")
        if self.method not in METHODS:
            raise ValueError(f"method = {self.method!r} is not allowed: choose one of {sorted(METHODS)}")
        if self.linear_solver not in LINEAR_SOLVERS:
            raise ValueError(f"linear_solver = {self.linear_solver!r} is not allowed: choose one of {LINEAR_SOLVERS}")
        if not isinstance(self.accuracy, str) or self.accuracy not in ACCURACY:
            raise ValueError(f"accuracy = {self.accuracy!r} is not allowed: choose one of {tuple(ACCURACY)}")
        if self.rtol is not None:
            object.__setattr__(self, "rtol", _positive("rtol", self.rtol))
        if self.atol is not None:
            object.__setattr__(self, "atol", _atol(self.atol))
        if isinstance(self.max_num_steps, bool) or not isinstance(self.max_num_steps, (int, np.integer)) \
                or self.max_num_steps < 1:
            raise ValueError(f"max_num_steps = {self.max_num_steps!r} is not allowed: must be an integer >= 1")
        object.__setattr__(self, "max_num_steps", int(self.max_num_steps))
        if self.max_step is not None:
            if not (isinstance(self.max_step, (int, float)) and math.isfinite(self.max_step) and self.max_step > 0):
                raise ValueError(f"max_step = {self.max_step!r} is not allowed: must be None or a number > 0")
            object.__setattr__(self, "max_step", float(self.max_step))
        if not isinstance(self.power_states, bool):
            raise ValueError(f"power_states = {self.power_states!r} is not allowed: must be True or False")
        if self.jacobian not in JACOBIANS:
            raise ValueError(f"jacobian = {self.jacobian!r} is not allowed: choose one of {JACOBIANS}")

    @property
    def tolerances(self) -> tuple:
        """``(rtol, atol)`` in force: the explicit values where given, else the :data:`ACCURACY` preset's."""
        rtol, atol = ACCURACY[self.accuracy]
        return (rtol if self.rtol is None else self.rtol), (atol if self.atol is None else self.atol)

    def abstol_vector(self, nq: int, n_pow: int) -> np.ndarray | None:
        """The absolute tolerance of every state ``[q; v]`` (and ``n_pow`` power integrals), or None when
        ``atol`` is one number."""
        atol = self.tolerances[1]
        if isinstance(atol, float):
            return None
        a_q, a_v, a_e = atol
        return np.r_[np.full(nq, a_q), np.full(nq, a_v), np.full(n_pow, a_e)]

    def casadi_options(self) -> tuple[str, dict]:
        """(plugin, options) for ``casadi.integrator``."""
        plugin, extra = METHODS[self.method]
        rtol, atol = self.tolerances
        opts = {"abstol": atol if isinstance(atol, float) else min(atol),
                "reltol": rtol, "max_num_steps": self.max_num_steps,
                "show_eval_warnings": False,
                # the Newton matrix of the sensitivity-augmented system without its second-order term: the
                # compiled model then needs first derivatives only (convergence, not accuracy, is affected)
                "second_order_correction": False, **extra}
        if extra.get("nonlinear_solver_iteration") != "functional":
            opts["linear_solver"] = self.linear_solver
        # IDAS: calc_ic stays on — it computes the consistent ẋ(0); with ẋ(0) = 0 the first step fails
        if self.max_step is not None:
            opts["max_step_size"] = self.max_step
        if not self.power_states:
            opts["quad_err_con"] = False
        return plugin, opts


def _atol(atol):
    if isinstance(atol, (tuple, list, np.ndarray)):
        if len(atol) != 3:
            raise ValueError(f"atol = {atol!r} is not allowed: one number or (positions, velocities, power integrals)")
        return tuple(_positive("atol", v) for v in atol)
    return _positive("atol", atol)


def _positive(name, val) -> float:
    if isinstance(val, bool) or not isinstance(val, (int, float, np.floating)) or not (math.isfinite(val) and val > 0):
        raise ValueError(f"{name} = {val!r} is not allowed: must be a finite number > 0")
    return float(val)


def _options(options, kw) -> IntegratorOptions:
    if options is None:
        return IntegratorOptions(**kw)
    if not isinstance(options, IntegratorOptions):
        raise TypeError(f"options must be an IntegratorOptions, got {type(options).__name__}")
    return replace(options, **kw) if kw else options


# ---------------------------------------------------------------------------------------------- model functions
def model_functions_for(model, mode: str = "compiled", names=("ode_power",), progress: bool = False,
                        jacobian: str = "structured") -> dict:
    """The model Functions the integrators call: compiled (content-hash cached C with the derivatives of
    :data:`SENSITIVITY_DERIVATIVES`, ``jacobian`` ``"structured"`` or ``"symbolic"``,
    :func:`el_tensegrity.codegen.model_functions`) or interpreted (SX)."""
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r} is not allowed: choose 'compiled' or 'interpreted'")
    names = tuple(names)
    if mode == "interpreted":
        return {n: model[n] for n in names}

    def build():
        from ..codegen import model_functions

        return model_functions(model, mode="compiled", names=list(names), progress=progress,
                               derivatives={n: SENSITIVITY_DERIVATIVES for n in names}, jacobian=jacobian)

    return cached(model, ("model_functions", mode, names, jacobian), build)


# ---------------------------------------------------------------------------------------------- one interval
class IntervalIntegrator:
    r"""One knot interval: the integrator of ``[x; e]`` over ``τ ∈ [0, 1]`` with the torque linear in τ.

    The raw CasADi integrator (``function``) has inputs ``x0`` and ``p = [p; u_a; u_b; h]`` (``h`` the
    interval's duration in s) and outputs at the τ-grid ``taus``: with ``power_states`` the augmented
    states ``[x; e]`` (``e`` the power quadratures, dissipation per mechanism then work per motor, J);
    otherwise ``xf`` (states) and ``qf`` (quadratures from 0).  :meth:`symbolic` chains it in an MX graph
    (what :func:`integrator` does), :meth:`__call__` evaluates it numerically and records the SUNDIALS
    statistics (what :func:`~el_tensegrity.sim.simulate` does).
    """

    def __init__(self, model, taus: Sequence[float], options: IntegratorOptions, progress: bool = True,
                 knots: Sequence[float] | None = None):
        taus = tuple(float(t) for t in taus)
        if not taus or taus[-1] != 1.0 or any(b <= a for a, b in zip((0.0,) + taus[:-1], taus)):
            raise ValueError(f"interval output grid {taus} must increase strictly in (0, 1] and end at 1")
        self.taus, self.options = taus, options
        self.knots = None if knots is None else tuple(float(k) for k in knots)
        self.nx, self.nu, self.n_p = model.nx, model.nu, model.layout.size
        self.n_pow = len(DISSIPATION_TERMS) + model.nu
        fn = model_functions_for(model, options.mode, progress=progress, jacobian=options.jacobian)["ode_power"]
        S = ca.SX if options.mode == "interpreted" else ca.MX  # an SX DAE inlines the interpreted model
        nx, nu, n_p = self.nx, self.nu, self.n_p
        xa = S.sym("x", nx + self.n_pow) if options.power_states else S.sym("x", nx)
        n_u = 2 if self.knots is None else len(self.knots)
        P = S.sym("P", n_p + n_u * nu + 1)
        tau = S.sym("tau")
        p, h = P[:n_p], P[-1]
        Uk = ca.reshape(P[n_p:n_p + n_u * nu], nu, n_u)
        if self.knots is None:  # linear inside the interval
            u = Uk[:, 0] + (Uk[:, 1] - Uk[:, 0]) * tau
        else:  # piecewise linear over the knots (fractions of the interval): hat functions of τ
            u = ca.mtimes(Uk, _hats(self.knots, tau))
        atolv = options.abstol_vector(model.nq, self.n_pow if options.power_states else 0)
        # per-component tolerance by scaling (see IntegratorOptions): IDAS integrates x̃ = x / s
        self.scale = None if atolv is None else atolv / atolv[0]
        xs = xa if self.scale is None else xa * ca.DM(self.scale)
        xdot, pw = fn(xs[:nx], u, p)
        dae = {"x": xa, "p": P, "t": tau}
        if options.power_states:
            dae["ode"] = h * ca.vertcat(xdot, pw)
        else:
            dae["ode"], dae["quad"] = h * xdot, h * pw
        if self.scale is not None:
            dae["ode"] = dae["ode"] / ca.DM(self.scale)
        plugin, opts = options.casadi_options()
        if atolv is not None:
            opts["abstol"] = float(atolv[0])
        n = len(taus)
        self.function = ca.integrator(f"interval_{options.method}_{n}", plugin, dae, 0.0, list(taus), opts)
        self._last = threading.local()  # statistics of this thread's last numeric call

    def symbolic(self, x, e, p, ua, ub, h):
        """MX ``(X, E)`` at the τ-grid: states (nx × N) and power quadratures (n_pow × N, continuing from e).
        The torque: ``ua`` → ``ub`` linear, or (with ``knots``) ``ua`` the nu × K knot values (``ub`` None)."""
        par = ca.vertcat(p, ca.vec(ua), h) if ub is None else ca.vertcat(p, ua, ub, h)
        s = None if self.scale is None else ca.DM(self.scale)
        if self.options.power_states:
            xe = ca.vertcat(x, e)
            xf = self.function(x0=xe if s is None else xe / s, p=par)["xf"]
            xf = xf if s is None else xf * ca.repmat(s, 1, len(self.taus))
            return xf[:self.nx, :], xf[self.nx:, :]
        r = self.function(x0=x if s is None else x / s, p=par)
        xf = r["xf"] if s is None else r["xf"] * ca.repmat(s, 1, len(self.taus))
        return xf, ca.repmat(e, 1, len(self.taus)) + r["qf"]

    def __call__(self, x, e, p, ua, ub, h) -> tuple[np.ndarray, np.ndarray]:
        """Numeric ``(X, E)``: (N × nx) states and (N × n_pow) quadratures at the τ-grid; the SUNDIALS
        statistics in :attr:`stats`.  A failed integration raises ``RuntimeError`` (CasADi's message)."""
        self._last.stats = {}
        par = np.r_[np.asarray(p, float).ravel(), np.asarray(ua, float).ravel(order="F"),
                    np.asarray(ub if ub is not None else [], float).ravel(), h]
        x = np.asarray(x, float).ravel()
        e = np.asarray(e, float).ravel()
        s = np.ones(1) if self.scale is None else self.scale
        if self.options.power_states:
            XE = self.function(x0=np.r_[x, e] / s, p=par)["xf"].full().T * s[None, :]
            X, E = XE[:, :self.nx], XE[:, self.nx:]
        else:
            r = self.function(x0=x / s, p=par)
            X, E = r["xf"].full().T * s[None, :], e[None, :] + r["qf"].full().T
        self._last.stats = {**self.function.stats(), "backend": "casadi"}
        return X, E

    @property
    def stats(self) -> dict:
        """SUNDIALS statistics (``nsteps``, ``nfevals``, ``nlinsetups``, …) of this thread's last call."""
        return getattr(self._last, "stats", {})

    @property
    def n_steps(self) -> int:
        """Steps of the last numeric call."""
        return int(self.stats.get("nsteps", 0) or 0)


def _hats(knots, tau):
    """The piecewise-linear hat functions of ``knots`` (0 = s_0 < … < s_{K-1} = 1) at ``tau`` (K × 1):
    ``u(τ) = Σ_k U_k hat_k(τ)`` interpolates linearly between the knot values."""
    K = len(knots)
    out = []
    for k in range(K):
        rise = 1 if k == 0 else (tau - knots[k - 1]) / (knots[k] - knots[k - 1])
        fall = 1 if k == K - 1 else (knots[k + 1] - tau) / (knots[k + 1] - knots[k])
        out.append(ca.fmax(ca.fmin(rise, fall), 0))
    return ca.vertcat(*out)


def resolve_backend(options: IntegratorOptions, knots=None) -> str:
    """``"casadi"`` or ``"sundials"``: the backend a knot interval with ``options`` runs on.  ``"auto"``
    takes the C backend when it applies (method ``"idas"``, compiled mode, a torque linear in the interval)
    and builds and loads here (:func:`~el_tensegrity.sim.sundials_backend.available`); an explicit
    ``"sundials"`` that does not apply raises ``ValueError``, one that is not available
    :class:`~el_tensegrity.sim.sundials_backend.SundialsUnavailable` (an ``ImportError``) with the reason."""
    if options.backend == "casadi":
        return "casadi"
    why = ("method = %r (the C backend is IDAS only)" % options.method if options.method != "idas" else
           "mode = 'interpreted' (the C backend loads the compiled model)" if options.mode != "compiled" else
           "knots inside the interval (the C backend takes a torque linear in the interval)" if knots is not None
           else None)
    if options.backend == "auto":
        if why:
            return "casadi"
        from .sundials_backend import available

        return "sundials" if available()[0] else "casadi"
    if why:
        raise ValueError(f"backend = 'sundials' is not allowed with {why}: use backend 'casadi' or 'auto'")
    from .sundials_backend import require

    require()  # raises SundialsUnavailable with the reason
    return "sundials"


def interval_integrator(model, taus: Sequence[float] = (1.0,), options: IntegratorOptions | None = None,
                        *, progress: bool = True, knots=None, **option_kw) -> IntervalIntegrator:
    """The cached :class:`IntervalIntegrator` of ``model`` for the τ-grid ``taus`` and ``options``
    (``knots``: the torque piecewise linear over these fractions of the interval instead of linear); with
    the ``"sundials"`` backend (:func:`resolve_backend`) a
    :class:`~el_tensegrity.sim.sundials_backend.SundialsIntervalIntegrator` with the same interface."""
    opt = _options(options, option_kw)
    taus = tuple(float(t) for t in taus)
    knots = None if knots is None else tuple(float(k) for k in knots)
    auto = opt.backend == "auto"
    opt = replace(opt, backend=resolve_backend(opt, knots))
    if opt.backend == "sundials":
        from .sundials_backend import SundialsIntervalIntegrator, SundialsUnavailable

        try:
            return cached(model, ("interval", taus, opt, knots),
                          lambda: SundialsIntervalIntegrator(model, taus, opt, progress))
        except SundialsUnavailable:  # e.g. the model library is a private build the C code cannot find
            if not auto:
                raise
        opt = replace(opt, backend="casadi")
    opt = replace(opt, sundials_linear_solver="schur")  # one CasADi integrator whatever the C option says
    return cached(model, ("interval", taus, opt, knots),
                  lambda: IntervalIntegrator(model, taus, opt, progress, knots))


# ---------------------------------------------------------------------------------------------- the factory
def _grid_spec(grid):
    if grid is None:
        return None
    if isinstance(grid, (int, np.integer)) and not isinstance(grid, bool):
        if grid < 1:
            raise ValueError(f"grid = {grid} is not allowed: an output count per interval must be >= 1")
        return int(grid)
    g = np.asarray(grid, float).ravel()
    if g.size < 1 or not np.all(np.isfinite(g)) or g[0] <= 0 or g[-1] != 1.0 or np.any(np.diff(g) <= 0):
        raise ValueError(f"grid = {grid!r} is not allowed: None, an output count per knot interval, or fractions "
                         f"of the duration increasing strictly in (0, 1] and ending at 1")
    return tuple(float(v) for v in g)


def _interval_grids(parameterisation: TorqueParameterisation, grid):
    """Per knot interval: ``(s_a, s_b, k_a, k_b, taus, reported, fractions)`` with ``taus`` the τ-grid
    (ends at 1), ``reported`` which of its points are outputs and ``fractions`` their fractions of ``T``."""
    out = []
    for sa, sb, ka, kb in parameterisation.intervals():
        if grid is None:
            taus, rep, fr = (1.0,), (True,), (sb,)
        elif isinstance(grid, int):
            taus = tuple(float(v) for v in np.linspace(0.0, 1.0, grid + 1)[1:])
            rep = (True,) * grid
            fr = tuple(sb if t == 1.0 else sa + t * (sb - sa) for t in taus)
        else:
            fr = tuple(s for s in grid if sa < s <= sb)
            taus = [1.0 if s == sb else (s - sa) / (sb - sa) for s in fr]
            rep = [True] * len(taus)
            if not taus or taus[-1] != 1.0:
                taus.append(1.0)
                rep.append(False)
            taus, rep = tuple(taus), tuple(rep)
        out.append((sa, sb, ka, kb, taus, rep, fr))
    return out


def output_fractions(parameterisation: TorqueParameterisation, grid=None) -> np.ndarray:
    """The output times of :func:`integrator` as fractions of the duration (multiply by ``T``)."""
    return np.array([f for *_, fr in _interval_grids(parameterisation, _grid_spec(grid)) for f in fr])


def integrator(model, parameterisation: TorqueParameterisation | None = None, grid=None,
               options: IntegratorOptions | None = None, *, name: str | None = None, progress: bool = True,
               restart_at_knots: bool | None = None, **option_kw) -> ca.Function:
    """A named CasADi Function ``F(x0, u, p, T) → (x, xf, dissipated, motor_work)`` (see the module doc).

    Parameters
    ----------
    model
        a :class:`~el_tensegrity.model.Model`.
    parameterisation
        the torque profile's shape (default: constant torque), a
        :class:`~el_tensegrity.control.TorqueParameterisation`.
    grid
        output grid — ``None`` (end of every knot interval), an integer (outputs per knot interval) or
        fractions of the duration (strictly increasing, ending at 1).
    options
        :class:`IntegratorOptions`; keyword arguments (``mode=``, ``rtol=``, ``atol=``,
        ``linear_solver=``, ``max_num_steps=``, ``max_step=``, ``method=``, ``power_states=``) override it.
    name
        the Function's name (default ``integrate_<kind><K>``).
    progress
        show the compiler's progress if the model library has to be built first.
    restart_at_knots
        ``True`` (default; ``None`` means the same) — integrate each knot interval separately (one IDAS run
        each, restarted at the knot: what a zero-order hold needs, its torque jumps there); ``False`` (a
        piecewise linear profile only) — the whole duration in one run with the torque interpolated between
        the knots inside the ODE (hat functions of τ: continuous; IDAS steps over the kinks of u̇ under its
        error control).  One run saves the restarts (order 1, a tiny first step), but measured on the
        45 ms push-off with 4 knots it is not faster (240 vs 269 ms plain, noise level) and its adjoint
        gradient is 100× less accurate at rtol 1e-6 (4e-4 vs 4e-6 of the largest component; forward
        sensitivities unaffected), so it is an option, not the default.

    Notes
    -----
    The Function is cached per (model, parameterisation, grid, options, name): calling this again is free.
    """
    par = TorqueParameterisation.constant() if parameterisation is None else parameterisation
    if not isinstance(par, TorqueParameterisation):
        raise TypeError(f"parameterisation must be a TorqueParameterisation, got {type(par).__name__}")
    g = _grid_spec(grid)
    opt = _options(options, option_kw)
    nm = name or f"integrate_{par.kind}{par.n_knots}"
    if not nm.isidentifier():
        raise ValueError(f"name = {nm!r} is not allowed: must be a valid identifier (CasADi Function name)")
    if restart_at_knots is None:
        restart_at_knots = True
    if not isinstance(restart_at_knots, bool):
        raise ValueError(f"restart_at_knots = {restart_at_knots!r} is not allowed: True, False or None")
    if not restart_at_knots and par.kind == "zoh":
        raise ValueError("restart_at_knots = False is not allowed with a zero-order hold: its torque jumps at "
                         "the knots, where the integration must restart")
    single = not restart_at_knots and par.kind == "linear"

    def build():
        nx, nu, n_p = model.nx, model.nu, model.layout.size
        n_d = len(DISSIPATION_TERMS)
        x0 = ca.MX.sym("x0", nx)
        U = ca.MX.sym("u", nu, par.n_knots)
        p = ca.MX.sym("p", n_p)
        T = ca.MX.sym("T")
        x, e = x0, ca.MX.zeros(n_d + nu)
        xs, es = [], []
        if single:
            fr = output_fractions(par, g)
            I = interval_integrator(model, tuple(fr), opt, progress=progress, knots=par.knots)
            X, E = I.symbolic(x, e, p, U, None, T)
            return ca.Function(nm, [x0, U, p, T], [X, X[:, -1], E[:n_d, :], E[n_d:, :]],
                               ["x0", "u", "p", "T"], ["x", "xf", "dissipated", "motor_work"])
        for sa, sb, ka, kb, taus, rep, _ in _interval_grids(par, g):
            I = interval_integrator(model, taus, opt, progress=progress)
            X, E = I.symbolic(x, e, p, U[:, ka], U[:, kb], (sb - sa) * T)
            cols = [k for k, r in enumerate(rep) if r]
            if cols:
                xs.append(X[:, cols])
                es.append(E[:, cols])
            x, e = X[:, -1], E[:, -1]
        Xo, Eo = ca.horzcat(*xs), ca.horzcat(*es)
        return ca.Function(nm, [x0, U, p, T], [Xo, x, Eo[:n_d, :], Eo[n_d:, :]],
                           ["x0", "u", "p", "T"], ["x", "xf", "dissipated", "motor_work"])

    return cached(model, ("integrator", par, g, opt, nm, single), build)
