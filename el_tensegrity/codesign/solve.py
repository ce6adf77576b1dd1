"""Co-design methods: simultaneous (design and protocol in one NLP) and nested (design outer, the protocol's
inner problem solved for each design, warm-started), both with SciPy SLSQP on exact gradients
(:mod:`.evaluate`), and a multi-start through any ``concurrent.futures.Executor``.

Variables are scaled to the unit box of their physical bounds.  The objective is the apex COM rise above
rest (m); the constraints are the groups of :mod:`el_tensegrity.codesign.constraints`.  An evaluation that fails (a static solve
that does not converge, an integration that fails) is reported to SLSQP as a large objective and violated
constraints, so its line search backs off.

Nested: for a design ``d`` the inner problem is max_τ rise(d, τ) s.t. the constraints, 0 < τ ≤ τ_max (SLSQP
on one variable, started from the previous τ*).  The outer objective V(d) = rise(d, τ*(d)) has the gradient
``∂rise/∂d + ∂rise/∂τ · dτ*/dd`` with ``dτ*/dd = 0`` when τ* sits on its bound or is interior (envelope
theorem), and ``−(∂g_a/∂τ)⁻¹ ∂g_a/∂d`` when an inner constraint row ``g_a`` is active; the outer
constraints use the same total derivative.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from ..progress import activity
from .constraints import MotorEnvelope, check, gates, gates_ok, stack
from .evaluate import Evaluation, JumpEvaluator

__all__ = ["CodesignResult", "simultaneous", "nested", "multistart", "METHODS", "TAU_MIN_NM",
           "RampAndReleaseInner", "OCPInner", "FEAS_TOL", "ocp_par_of_design"]

TAU_MIN_NM = 5.0  #: smallest peak torque the inner problem considers (below it there is no jump)
FAIL_OBJECTIVE = 10.0  #: objective (m, minimised: −rise) reported for a failed evaluation
#: A constraint violated by less than this (in its own unit: m, rad, J, strain, s) counts as satisfied:
#: 0.1 mm, 0.006°, 0.1 mJ — far below what a builder can resolve, far above SLSQP's own tolerance.
FEAS_TOL = 1e-4
#: Violation reported for a point that fails a gate (not a smooth constraint: SLSQP cannot follow it, the
#: trust region and the final acceptance reject the point).
GATE_VIOLATION = 1e-2


@dataclass
class CodesignResult:
    method: str
    d: np.ndarray
    tau_peak_Nm: float
    rise_m: float
    evaluation: Evaluation
    success: bool
    message: str
    n_iter: int
    n_evaluations: int
    n_gradients: int
    wall_s: float
    history: list = field(default_factory=list)  #: (count, rise, max violation, worst group, z) per evaluation
    start_rise_m: float = float("nan")
    names: tuple = ()
    profile_z: np.ndarray | None = None  #: the torque-profile knots (method ``design+profile``), else None

    @property
    def design(self) -> dict:
        return {n: float(v) for n, v in zip(self.names, self.d)}

    def summary(self) -> dict:
        # the design's own evaluation (design+profile keeps it beside the OCP's objective and rows)
        ev = self.evaluation.info.get("design_evaluation", self.evaluation)
        extra = {} if self.profile_z is None else {"profile_z": [float(v) for v in self.profile_z],
                                                   "plain_release_rise_m": float(ev.rise_m)}
        return {**extra, "method": self.method, "success": self.success, "message": self.message,
                "design": self.design, "tau_peak_Nm": self.tau_peak_Nm, "rise_m": self.rise_m,
                "start_rise_m": self.start_rise_m, "mass_kg": ev.info["mass_kg"],
                "stored_energy_J": float(ev.outputs["stored_energy_J"][0]),
                "contact_dissipation_J": float(ev.outputs["contact_dissipation_J"][0]),
                "n_iter": self.n_iter, "n_evaluations": self.n_evaluations, "n_gradients": self.n_gradients,
                "wall_s": self.wall_s, "constraints": check(ev), "gates": gates(ev)}


def _with_gates(e: Evaluation, viol: float, worst: str) -> tuple[float, str]:
    """A failed gate (certificate, statics, robustness: :func:`~.constraints.gates`) makes the point
    infeasible: its violation is raised to ``GATE_VIOLATION`` and named after the gate."""
    failed = [k for k, g in gates(e).items() if g["gating"] and not g["ok"]]
    if failed:
        return max(viol, GATE_VIOLATION), "gate:" + ",".join(failed)
    return viol, worst


class _Cache:
    """Evaluations by z (the objective and the constraints of one point share one integration)."""

    def __init__(self, evaluator: JumpEvaluator, envelope: MotorEnvelope, progress: bool):
        self.ev, self.env = evaluator, envelope
        self.last_z, self.last = None, None
        self.history = []
        self.best = None
        self.progress = progress

    def stack(self, e):
        """The constraint rows of an evaluation: ``(g, G, lower, upper, labels)`` (:func:`~.constraints.stack`)."""
        return stack(e, self.env)

    def __call__(self, z) -> Evaluation | None:
        return evaluate_point(self, z, lambda v: self.ev.evaluate(v[:-1], float(v[-1]), gradient=True))


def max_violation(cache, e) -> tuple[float, str]:
    """The largest violation of ``e``'s constraint rows (``cache.stack``, each in its group's unit) and the
    group it is in (``"-"`` when none is violated); a failed gate raises it to :data:`GATE_VIOLATION`."""
    g, _, lo, hi, labels = cache.stack(e)
    excess = np.maximum(lo - g, g - hi)
    viol = float(max(0.0, np.max(excess)))
    worst = labels[int(np.argmax(excess))] if viol > 0 else "-"
    return _with_gates(e, viol, worst)


def evaluate_point(cache, z, evaluate, describe=lambda e: ""):
    """One point of a cached co-design NLP (``cache``: ``last_z``, ``last``, ``best``, ``history``,
    ``progress``, ``stack``): ``evaluate(z)``, its largest constraint violation and worst group (a failed gate
    raises it to :data:`GATE_VIOLATION`), the best feasible point so far, one history row
    ``(count, rise, violation, worst, z)`` and the progress line; a failed evaluation is recorded as
    ``"failed"`` and returns None (a point SLSQP must back off from)."""
    z = np.asarray(z, float)
    if cache.last_z is not None and np.array_equal(z, cache.last_z):
        return cache.last
    try:
        e = evaluate(z)
        viol, worst = max_violation(cache, e)
        if viol <= FEAS_TOL and (cache.best is None or e.rise_m > cache.best.rise_m):
            cache.best = e
        cache.history.append((len(cache.history) + 1, e.rise_m, viol, worst, z.tolist()))
        if cache.progress:
            print(f"  eval {len(cache.history):3d}: rise {e.rise_m:.4f} m{describe(e)}, max violation {viol:.2e} "
                  f"({worst}), {e.info['wall_s']:.1f} s", flush=True)
    except Exception as err:  # noqa: BLE001 — a failed solve is a point SLSQP must back off from
        e = None
        cache.history.append((len(cache.history) + 1, float("nan"), float("inf"), "failed", z.tolist()))
        if cache.progress:
            print(f"  eval {len(cache.history):3d}: failed ({type(err).__name__}: {err})"[:200], flush=True)
    cache.last_z, cache.last = z.copy(), e
    return e


def _bounds(ev: JumpEvaluator):
    sp = ev.space
    lo = np.r_[sp.lower, TAU_MIN_NM]
    hi = np.r_[sp.upper, sp.base.motor_torque_limit_Nm]
    return lo, hi


def _slsqp(cache: _Cache, z0, lo, hi, free, max_iter: int, ftol: float, trust: float | None = None,
           pass_iter: int = 3):
    """SLSQP over the ``free`` entries of z (scaled to [0, 1]); the others stay at ``z0``."""
    free = np.asarray(free)
    scale = hi - lo
    zfix = np.asarray(z0, float).copy()

    def full(y):
        z = zfix.copy()
        z[free] = lo[free] + scale[free] * y
        return z

    def fun(y):
        e = cache(full(y))
        return -e.rise_m if e is not None else FAIL_OBJECTIVE

    def jac(y):
        e = cache(full(y))
        return (-e.jac["rise_m"].ravel()[free] * scale[free]) if e is not None else np.zeros(free.size)

    def cons(y):
        e = cache(full(y))
        if e is None:
            return -np.ones(cache.n_rows)
        g, _, l, h, _ = cache.stack(e)
        fin_l, fin_h = np.isfinite(l), np.isfinite(h)
        return np.r_[(g - l)[fin_l], (h - g)[fin_h]]

    def cons_jac(y):
        e = cache(full(y))
        if e is None:
            return np.zeros((cache.n_rows, free.size))
        g, G, l, h, _ = cache.stack(e)
        Gs = G[:, free] * scale[free]
        return np.vstack([Gs[np.isfinite(l)], -Gs[np.isfinite(h)]])

    y0 = np.clip((np.asarray(z0, float)[free] - lo[free]) / scale[free], 0, 1)
    e0 = cache(full(y0))
    if e0 is None:
        raise RuntimeError(f"the start design cannot be evaluated: z = {full(y0)}")
    cache.n_rows = cons(y0).size
    if trust is None:
        res = minimize(fun, y0, jac=jac, method="SLSQP", bounds=[(0.0, 1.0)] * free.size,
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                       options={"maxiter": max_iter, "ftol": ftol})
        return res, full(np.clip(res.x, 0, 1))
    # trust region around SLSQP: each pass may move at most ``r`` (scaled units) from the accepted point;
    # a pass whose end point is feasible and better is accepted (r grows if the step reached the box), else
    # r halves.  It keeps SLSQP's quasi-Newton steps from leaping across the box onto a barrier or a stop
    # where the linearised constraints no longer describe the design.
    def merit(y):
        c = cons(y)
        e = cache(full(y))
        v = float(max(0.0, -np.min(c))) if c.size else 0.0
        if e is not None:
            v = _with_gates(e, v, "-")[0]
        return (-e.rise_m if e is not None else FAIL_OBJECTIVE), v

    def best_of_pass(k0, y_end):
        """The best feasible point SLSQP evaluated in this pass (its end point may be slightly infeasible)."""
        best = None
        for h in cache.history[k0:]:
            if np.isfinite(h[1]) and h[2] <= FEAS_TOL and (best is None or h[1] > best[1]):
                best = h
        if best is None:
            return y_end
        zb = np.asarray(best[4], float)
        return np.clip((zb[free] - lo[free]) / scale[free], 0, 1)

    y, r, it, passes = y0.copy(), float(trust), 0, 0
    f_y, v_y = merit(y)
    res = None
    while it < max_iter and r >= 1e-3:
        box = [(max(0.0, a - r), min(1.0, a + r)) for a in y]
        k0 = len(cache.history)
        res = minimize(fun, y, jac=jac, method="SLSQP", bounds=box,
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                       options={"maxiter": min(pass_iter, max_iter - it), "ftol": ftol})
        it += max(int(res.nit), 1)
        passes += 1
        y_new = best_of_pass(k0, np.clip(res.x, 0, 1))
        f_new, v_new = merit(y_new)
        better = (v_new <= FEAS_TOL and (v_y > FEAS_TOL or f_new < f_y - 1e-9)) or (v_y > FEAS_TOL and v_new < v_y)
        if better:
            step = float(np.max(np.abs(y_new - y)))
            converged = step < 1e-4 or abs(f_new - f_y) < ftol * max(1.0, abs(f_y))
            y, f_y, v_y = y_new, f_new, v_new
            if step >= 0.9 * r:
                r = min(2 * r, 0.5)
            if converged and v_y <= FEAS_TOL:
                break
        else:
            r *= 0.5
    res.x, res.nit = y, it
    res.success = bool(v_y <= FEAS_TOL and it < max_iter)
    res.message = (f"trust-region SLSQP: {passes} passes, {it} iterations, final radius {r:.3g}"
                   + ("" if res.success else " (iteration limit or no feasible progress)"))
    return res, full(y)


def _result(method, cache, res, z, t0, names, start_rise, n_iter=None, split=None) -> CodesignResult:
    """The result at the end point ``z`` of a solve, or at the best feasible point seen when that beats it;
    ``split(w) → (d, τ_p, profile knots or None)`` reads an evaluation's point (default ``w = [d; τ_p]``)."""
    e = cache(z)
    ok_point = e is not None
    if e is None or (cache.best is not None and cache.best.rise_m > e.rise_m + 1e-9 and not _feasible(cache, e)):
        e = cache.best  # the best feasible point seen beats an infeasible or failed last iterate
    if e is None:
        raise RuntimeError(f"{method}: no design could be evaluated ({res.message})")
    feas = _feasible(cache, e)
    d, tau, profile = (e.z[:-1], float(e.z[-1]), None) if split is None else split(e.z)
    return CodesignResult(method=method, d=d, tau_peak_Nm=tau, rise_m=e.rise_m, evaluation=e,
                          success=bool(res.success) and feas and ok_point,
                          message=f"{res.message}; {'feasible' if feas else 'INFEASIBLE'}",
                          n_iter=int(res.nit if n_iter is None else n_iter), n_evaluations=cache.ev.n_evaluations,
                          n_gradients=cache.ev.n_gradients, wall_s=time.perf_counter() - t0,
                          history=list(cache.history), start_rise_m=start_rise, names=names, profile_z=profile)


def _feasible(cache, e) -> bool:
    g, _, lo, hi, _ = cache.stack(e)
    return bool(np.all(g >= lo - FEAS_TOL) and np.all(g <= hi + FEAS_TOL) and gates_ok(e))


def simultaneous(evaluator: JumpEvaluator, d0=None, tau0: float | None = None, *, max_iter: int = 20,
                 ftol: float = 1e-5, envelope: MotorEnvelope | None = None, trust: float | None = 0.1,
                 progress: bool = True) -> CodesignResult:
    """Design and the protocol's peak torque in one NLP (SLSQP, exact gradients; ``trust``: initial
    trust-region radius in scaled units, None = plain SLSQP on the whole box)."""
    t0 = time.perf_counter()
    sp = evaluator.space
    lo, hi = _bounds(evaluator)
    z0 = np.r_[sp.x0 if d0 is None else np.asarray(d0, float), hi[-1] if tau0 is None else tau0]
    cache = _Cache(evaluator, envelope or MotorEnvelope(), progress)
    with activity("co-design (simultaneous)", enabled=progress):
        res, z = _slsqp(cache, z0, lo, hi, np.arange(z0.size), max_iter, ftol, trust)
    return _result("simultaneous", cache, res, z, t0, sp.names, cache.history[0][1])


class RampAndReleaseInner:
    """The nested method's inner problem for one design: max over the peak torque τ_p of the ramp-and-release
    rise, s.t. the constraint groups, ``TAU_MIN_NM ≤ τ_p ≤ τ_max`` (SLSQP on one variable, warm-started from
    the last τ*).

    Any object with this call signature can replace it (the pluggable inner problem): ``inner(evaluator, d,
    env, warm) -> (evaluation, warm)``, where the returned :class:`~.evaluate.Evaluation` carries the
    *total* Jacobians w.r.t. ``d`` (n_d columns) at the inner optimum and ``evaluation.z[-1]`` the inner
    optimum's peak torque."""

    name = "ramp-and-release"

    def __init__(self, max_iter: int = 6):
        self.max_iter = max_iter
        self.iterations = []

    def __call__(self, evaluator: JumpEvaluator, d, env: MotorEnvelope, warm):
        lo, hi = _bounds(evaluator)
        n = evaluator.space.n
        cache = getattr(self, "_cache", None)
        if cache is None or cache.ev is not evaluator:
            cache = self._cache = _Cache(evaluator, env, False)
        cache.last_z = None
        tau0 = hi[-1] if warm is None else float(warm)
        res, z = _slsqp(cache, np.r_[d, tau0], lo, hi, [n], self.max_iter, 1e-7)
        self.iterations.append(int(res.nit))
        e = cache(z)
        if e is None:
            return None, warm
        # total derivative through τ*(d): 0 on a bound or interior (envelope theorem), from the active row else
        g, G, lo_g, hi_g, _ = stack(e, env)
        dtau = np.zeros(n)
        span = hi[-1] - lo[-1]
        at_bound = z[-1] >= hi[-1] - 1e-6 * span or z[-1] <= lo[-1] + 1e-6 * span
        if not at_bound:
            act = np.nonzero((np.abs(g - lo_g) < 1e-5) | (np.abs(hi_g - g) < 1e-5))[0]
            act = [i for i in act if abs(G[i, -1]) > 1e-12]
            if act:
                dtau = -G[act[0], :n] / G[act[0], -1]
        e = copy.copy(e)  # the cache keeps its own (partial-derivative) Jacobians
        e.jac = {k: v[:, :n] + np.outer(v[:, -1], dtau) for k, v in e.jac.items()}
        e.info = dict(e.info, dtau_dd=dtau, inner=self.name)
        return e, float(z[-1])


def ocp_par_of_design(evaluator: JumpEvaluator, e: Evaluation, d, tau: float):
    """The release OCP's parameter input ``par = [x0; com_rest; p]`` of design ``d`` and ``dpar/dd``
    (n_par × n_d) from the evaluation ``e`` at the hold torque ``tau``: ``x0 = [q_c; 0]`` (the compressed
    equilibrium), ``com_rest`` the COM of the relaxed one, both differentiated through the implicit-function
    theorem on their KKT systems (:meth:`~.evaluate.JumpEvaluator.equilibrium_sensitivity`), ``p`` through
    :meth:`~.design.DesignSpace.p_expr`."""
    import casadi as ca

    sp, m = evaluator.space, evaluator.model
    n = sp.n
    d = np.asarray(d, float)
    dq_c = evaluator.equilibrium_sensitivity(e.compressed, d, tau, True)[:, :n]
    dq_r = evaluator.equilibrium_sensitivity(e.relaxed, d, tau, False)[:, :n]
    dsym = ca.SX.sym("d", n)
    dp = ca.Function("dp", [dsym], [ca.jacobian(sp.p_expr(dsym), dsym)])(d).full()
    q, pp = ca.SX.sym("q", m.nq), ca.SX.sym("p", m.layout.size)
    com = m["com"](q, ca.DM.zeros(m.nq), pp)[0]
    p = sp.to_p(d)
    com_v, Cq, Cp = (v.full() for v in ca.Function("dcom", [q, pp], [com, ca.jacobian(com, q),
                                                                     ca.jacobian(com, pp)])(e.relaxed.q, p))
    par = np.r_[e.compressed.q, np.zeros(m.nq), com_v.ravel(), p]
    dpar = np.vstack([dq_c, np.zeros((m.nq, n)), Cq @ dq_r + Cp @ dp, dp])
    return par, dpar


class OCPInner:
    """The OCP as the nested method's inner problem: :func:`el_tensegrity.ocp.best_jump` on the release phase
    (the torque profile after the release from the static compressed state at the hold torque τ_max),
    warm-started from the last optimal profile ``z``.

    The outer gradient is the envelope theorem: at the OCP's optimum ``z*``, ``dJ*/dd = ∂J/∂par · dpar/dd``
    with ``par = [x0; com_rest; p]`` the OCP's parameter input (its objective is a graph of ``par``) and
    ``dpar/dd`` from this module: ``x0 = [q_c; 0]`` and ``com_rest`` through the implicit-function theorem on
    the same equilibria (the OCP's start state is the same contact form finding), ``p`` through
    :meth:`~.design.DesignSpace.p_expr`.  (Exact when the OCP's active set does not change with ``d`` —
    bounds on ``z`` included, whose multipliers do not depend on ``d``.)

    The static constraint groups and the gates come from the plain-release evaluation of the same design;
    the dynamic groups (``takes_off``, ``joint_stop``, ``contact_dissipation``) there describe the plain
    release, while the OCP's own path and terminal groups hold at its optimum (checked: a design whose OCP
    optimum is infeasible is reported as a failed evaluation)."""

    name = "ocp"

    def __init__(self, **best_jump_kw):
        self.kw = dict(phase="release", knots=3, max_iter=10, verify=False, progress=False)
        self.kw.update(best_jump_kw)
        self.iterations = []
        self.last = None

    @staticmethod
    def value_gradient_wrt_par(ocp, z, seeds=None, act_tol: float = 1e-6):
        """``(J*, dJ*/dpar · seeds)`` at the OCP optimum ``z``: the envelope theorem with the multipliers of the
        active constraint rows and z-bounds, from least squares on ``∇_z J = Σ_A μ_i ∇_z g_i + Σ_B ν_j e_j``;
        ``dJ*/dpar = ∂J/∂par − Σ_A μ_i ∂g_i/∂par`` (the bounds on z do not depend on par), projected on the
        columns of ``seeds`` (n_par × k; default the identity: the whole ``dJ*/dpar``, k = n_par directions).

        Every derivative is a *forward* directional derivative (IDAS forward sensitivities, ``n_z`` directions
        for the z-Jacobians, k for the par part).  Not the reverse mode CasADi picks for ``jacobian`` of a
        scalar: with the motor envelope in the dynamics (a clip, ``fmin``/``fmax``, that switches during the
        push-off) the IDAS adjoint is off by 5 % in the mass_position direction at table 2.2 (−0.2929 against
        −0.2801 by central differences of J at fixed z; −0.2614 at rtol 1e-9, so it does not converge with the
        tolerance), while the forward sensitivities agree with the differences to 2e-4 (docs/co_design.md,
        "The inner problem")."""
        import casadi as ca

        zs, pars, J, cs, _ = ocp.single_shooting_graph()
        G = cs.expression()
        lbg, ubg = np.asarray(cs.lb, float), np.asarray(cs.ub, float)
        par = np.asarray(ocp.par, float)
        z = np.asarray(z, float).ravel()
        S = np.eye(par.size) if seeds is None else np.asarray(seeds, float).reshape(par.size, -1)
        fwd = {"ad_weight": 0, "ad_weight_sp": 0}
        JG = ca.vertcat(J, G)
        Iz = ca.DM.eye(z.size)
        kkt = ca.Function("ocp_kkt", [zs, pars], [J, G, ca.jtimes(JG, zs, Iz)], fwd)
        Jv, Gv, dJGz = (v.full() for v in kkt(z, par))
        dJz, dGz = dJGz[0], dJGz[1:]
        Gv = Gv.ravel()
        tol = act_tol * np.maximum(1.0, np.abs(np.where(np.isfinite(lbg), lbg, ubg)))
        act = np.nonzero((np.isfinite(lbg) & (Gv <= lbg + tol)) | (np.isfinite(ubg) & (Gv >= ubg - tol)))[0]
        lbz, ubz = ocp.bounds()
        bz = np.nonzero((z <= lbz + act_tol) | (z >= ubz - act_tol))[0]
        A = np.hstack([dGz[act].T, np.eye(z.size)[:, bz]]) if (act.size or bz.size) else np.zeros((z.size, 0))
        mu = np.linalg.lstsq(A, dJz.ravel(), rcond=None)[0][:act.size] if A.shape[1] else np.zeros(0)
        lam = ca.MX.sym("mu", act.size)
        Lag = J - (ca.dot(lam, G[act.tolist()]) if act.size else 0)
        V = ca.MX.sym("seeds", par.size, S.shape[1])
        dL = ca.Function("ocp_dL", [zs, pars, lam, V], [ca.jtimes(Lag, pars, V)], fwd)(z, par, mu, S).full()
        return Jv, dL

    def __call__(self, evaluator: JumpEvaluator, d, env: MotorEnvelope, warm):
        from ..ocp import best_jump

        sp, m = evaluator.space, evaluator.model
        n = sp.n
        r = best_jump(m, sp.to_params(d), z0=warm, **self.kw)
        self.last = r
        self.iterations.append(r.solver.get("iterations"))
        if r.constraints.get("failed"):  # the OCP's optimum violates one of its groups
            return None, warm
        ocp = r.ocp
        tau = float(ocp.hold_torque)
        e = evaluator.evaluate(d, tau, gradient=True)
        _, dpar = ocp_par_of_design(evaluator, e, d, tau)
        Jv, dJ = self.value_gradient_wrt_par(ocp, np.asarray(r.z, float), dpar)  # n_d forward directions
        plain = e.rise_m
        e = copy.copy(e)
        e.jac = {k: v[:, :n] for k, v in e.jac.items()}  # τ is the OCP's hold torque: not a variable here
        e.jac["rise_m"] = dJ
        e.rise_m = float(Jv.ravel()[0])
        e.outputs = dict(e.outputs, rise_m=np.array([e.rise_m]))
        e.info = dict(e.info, inner=self.name, ocp_z=np.asarray(r.z, float).tolist(), ocp_converged=r.converged,
                      plain_release_rise_m=plain)
        return e, np.asarray(r.z, float)


def nested(evaluator: JumpEvaluator, d0=None, tau0: float | None = None, *, max_iter: int = 20,
           inner_max_iter: int = 6, ftol: float = 1e-5, envelope: MotorEnvelope | None = None,
           trust: float | None = 0.1, inner=None, progress: bool = True) -> CodesignResult:
    """Design outer (trust-region SLSQP), the inner problem for each design (default
    :class:`RampAndReleaseInner`, warm-started)."""
    t0 = time.perf_counter()
    sp = evaluator.space
    env = envelope or MotorEnvelope()
    lo, hi = _bounds(evaluator)
    n = sp.n
    inner = inner if inner is not None else RampAndReleaseInner(inner_max_iter)
    warm = {"w": None if tau0 is None else float(tau0)}
    outer_hist = []

    def solve_inner(d):
        e, warm["w"] = inner(evaluator, d, env, warm["w"])
        return e

    class _Outer(_Cache):
        def __call__(self, z):
            d = np.asarray(z, float)[:n]
            if self.last_z is not None and np.array_equal(d, self.last_z[:n]):
                return self.last
            e = solve_inner(d)
            if e is not None:
                # the outer sees z = [d; τ*] with the τ-column already folded into the d-columns
                e.jac = {k: np.c_[v, np.zeros(v.shape[0])] for k, v in e.jac.items()}
                viol, worst = max_violation(self, e)
                if viol <= FEAS_TOL and (self.best is None or e.rise_m > self.best.rise_m):
                    self.best = e
                outer_hist.append((len(outer_hist) + 1, e.rise_m, viol, worst, e.z.tolist()))
                if progress:
                    print(f"  outer {len(outer_hist):3d}: rise {e.rise_m:.4f} m, τ* {e.z[-1]:.2f} N·m, "
                          f"max violation {viol:.2e} ({worst})", flush=True)
            self.last_z, self.last = np.r_[d, 0.0], e
            self.history = outer_hist
            return e

    outer = _Outer(evaluator, env, False)
    z0 = np.r_[sp.x0 if d0 is None else np.asarray(d0, float), 0.0]
    with activity("co-design (nested)", enabled=progress):
        res, z = _slsqp(outer, z0, np.r_[lo[:n], 0.0], np.r_[hi[:n], 1.0], np.arange(n), max_iter, ftol, trust)
    r = _result("nested", outer, res, z, t0, sp.names, outer_hist[0][1])
    r.tau_peak_Nm = float(r.evaluation.z[-1])
    r.message += f"; inner ({getattr(inner, 'name', type(inner).__name__)}) iterations " \
                 f"{getattr(inner, 'iterations', '?')}"
    return r


METHODS = {"simultaneous": simultaneous, "nested": nested}


def _run_start(args):
    factory, method, d0, tau0, kw = args
    ev = factory()
    return METHODS[method](ev, d0, tau0, progress=False, **kw).summary()


def multistart(evaluator_factory, starts, *, method: str = "simultaneous", executor=None, **kw) -> list[dict]:
    """Run ``method`` from each start ``(d0, tau0)`` through ``executor`` (any
    ``concurrent.futures.Executor``; default: serial in this process).  ``evaluator_factory()`` builds a
    :class:`~.evaluate.JumpEvaluator` in the worker (a picklable callable, e.g. a module-level function or
    ``functools.partial``).  Returns the summaries, best first."""
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not allowed: one of {list(METHODS)}")
    jobs = [(evaluator_factory, method, d0, tau0, kw) for d0, tau0 in starts]
    if executor is None:
        out = [_run_start(j) for j in jobs]
    else:
        out = [f.result() for f in [executor.submit(_run_start, j) for j in jobs]]
    return sorted(out, key=lambda s: (not s["success"], -s["rise_m"]))
