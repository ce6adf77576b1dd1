r"""NLPs whose objective and constraints come out of one integration, and the solvers that use them.

An :class:`NLP` holds the CasADi graph ``fg(x, par) = [f; g]`` (``f`` to minimise, ``g`` the labelled
constraint rows) and its Jacobian ``J(x, par) = (fg, ∂fg/∂x)``.  IPOPT asks for ``f``, ``g``, ``∇f`` and
``∂g/∂x`` separately; if each were its own CasADi Function every request would integrate the jump again.
:class:`CachedEvaluator` therefore evaluates ``fg`` (one integration) or ``J`` (one integration with its
sensitivities) and answers every request at the same ``x`` from that cache; IPOPT sees it through a CasADi
``Callback`` with a Jacobian.  Per accepted IPOPT iterate: one ``fg`` per line-search trial, one ``J``.

Sensitivities of ``J`` (option ``sensitivities``): ``"forward"`` — one IDAS run with ``n_x`` forward
sensitivity directions (the whole Jacobian, every constraint row included); ``"adjoint"`` — reverse mode,
``1 + n_g`` adjoint directions; ``"auto"`` — whichever needs fewer directions (CasADi's choice).  The
measured costs are in ``docs/ocp.md`` and ``benchmarks/bench_ocp.py``.

Solvers (:func:`solve_nlp`): ``ipopt`` (limited-memory Hessian; ``hessian="exact"`` differentiates the
graph twice — second-order sensitivities through IDAS, available with the interpreted model only, since the
compiled model carries first derivatives), ``scipy-lbfgsb`` (bounds only: refused when the NLP has
constraint rows) and ``scipy-slsqp`` (constraints as inequality/equality callbacks on the same cache).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..progress import progress_bar
from .constraints import ConstraintSet, violation_report

__all__ = ["NLP", "CachedEvaluator", "NLPSolution", "solve_nlp", "SOLVERS", "SENSITIVITIES"]

SOLVERS = ("ipopt", "scipy-lbfgsb", "scipy-slsqp")
SENSITIVITIES = ("forward", "adjoint", "auto")


class NLP:
    """``min f(x; par)  s.t.  lbg ≤ g(x; par) ≤ ubg,  lbx ≤ x ≤ ubx`` with named constraint groups."""

    def __init__(self, name: str, x: ca.MX, par: ca.MX, f, cs: ConstraintSet, lbx, ubx,
                 sensitivities: str = "forward", names=None):
        if sensitivities not in SENSITIVITIES:
            raise ValueError(f"sensitivities = {sensitivities!r} is not allowed: choose one of {SENSITIVITIES}")
        self.name, self.cs = name, cs
        self.nx, self.ng, self.n_par = x.numel(), cs.size, par.numel()
        self.lbx, self.ubx = np.asarray(lbx, float).copy(), np.asarray(ubx, float).copy()
        self.lbg, self.ubg = cs.lb, cs.ub
        self.groups = cs.merged()
        self.names = list(names) if names is not None else [f"x[{i}]" for i in range(self.nx)]
        fg = ca.vertcat(f, cs.expression())
        weight = {"forward": 0.0, "adjoint": 1.0}.get(sensitivities)
        opts = {} if weight is None else {"ad_weight": weight, "ad_weight_sp": weight}
        self.fg = ca.Function(f"{name}_fg", [x, par], [fg], ["x", "par"], ["fg"], opts)
        xs, ps = ca.MX.sym("x", self.nx), ca.MX.sym("par", self.n_par)
        val = self.fg(xs, ps)
        self.jac = ca.Function(f"{name}_jac", [xs, ps], [val, ca.jacobian(val, xs)], ["x", "par"], ["fg", "J"])
        self.sensitivities = sensitivities
        self._graph = (x, par, f, cs)

    def report(self, g, tol: float = 1e-5, bounds: dict | None = None) -> dict:
        """:func:`~el_tensegrity.ocp.constraints.violation_report` of ``g``."""
        return violation_report(self.groups, g, tol, bounds)


class CachedEvaluator:
    """``fg`` and ``J`` of an :class:`NLP` at fixed ``par``, cached by ``x`` (see the module docstring);
    counts and times every real evaluation (``stats``)."""

    def __init__(self, nlp: NLP, par):
        self.nlp = nlp
        self.set_par(par)
        self.n_fg = self.n_jac = 0
        self.t_fg = self.t_jac = 0.0
        self.on_eval = None  # optional hook: f(kind, x, value)

    def set_par(self, par) -> None:
        self.par = np.asarray(par, float).ravel().copy()
        self._k_fg = self._k_j = None

    def fg(self, x) -> np.ndarray:
        x = np.asarray(x, float).ravel()
        k = x.tobytes()
        if k != self._k_fg:
            t = time.perf_counter()
            v = self.nlp.fg(x, self.par).full().ravel()
            self.t_fg += time.perf_counter() - t
            self.n_fg += 1
            if not np.all(np.isfinite(v)):
                raise FloatingPointError(f"{self.nlp.name}: the objective or a constraint is not finite at x = {x}")
            self._k_fg, self._fg = k, v
        return self._fg

    def jacobian(self, x) -> np.ndarray:
        x = np.asarray(x, float).ravel()
        k = x.tobytes()
        if k != self._k_j:
            t = time.perf_counter()
            v, J = self.nlp.jac(x, self.par)
            self.t_jac += time.perf_counter() - t
            self.n_jac += 1
            v, J = v.full().ravel(), J.full()
            if not (np.all(np.isfinite(v)) and np.all(np.isfinite(J))):
                raise FloatingPointError(f"{self.nlp.name}: a derivative is not finite at x = {x}")
            self._k_j, self._J = k, J
            self._k_fg, self._fg = k, v
        return self._J

    def stats(self) -> dict:
        return {"n_fg": self.n_fg, "n_jac": self.n_jac, "t_fg_s": self.t_fg, "t_jac_s": self.t_jac,
                "fg_each_s": self.t_fg / self.n_fg if self.n_fg else None,
                "jac_each_s": self.t_jac / self.n_jac if self.n_jac else None}


class _FGCallback(ca.Callback):
    """``x → [f; g]`` answered from a :class:`CachedEvaluator`, with its Jacobian."""

    def __init__(self, name, ev: CachedEvaluator):
        ca.Callback.__init__(self)
        self.ev, self.n, self.m = ev, ev.nlp.nx, 1 + ev.nlp.ng
        self.construct(name, {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.m, 1)

    def eval(self, arg):
        return [ca.DM(self.ev.fg(np.asarray(arg[0]).ravel()))]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _JacCallback(name, self.ev, self.n, self.m, opts)
        return self._jac


class _JacCallback(ca.Callback):
    def __init__(self, name, ev, n, m, opts):
        ca.Callback.__init__(self)
        self.ev, self.n, self.m = ev, n, m
        self.construct(name, opts)

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n, 1) if i == 0 else ca.Sparsity.dense(self.m, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.m, self.n)

    def eval(self, arg):
        return [ca.DM(self.ev.jacobian(np.asarray(arg[0]).ravel()))]


class _IterationCallback(ca.Callback):
    """IPOPT's per-iteration hook: advances the progress bar (objective, constraint violation)."""

    def __init__(self, name, nx, ng, bar, nlp: NLP, history: list):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.bar, self.nlp, self.history = nx, ng, bar, nlp, history
        self.construct(name, {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        f = float(arg[1])
        g = np.asarray(arg[2]).ravel()
        viol = float(np.max(np.maximum(self.nlp.lbg - g, g - self.nlp.ubg), initial=0.0)) if g.size else 0.0
        self.history.append({"f": f, "constraint_violation": max(viol, 0.0), "x": np.asarray(arg[0]).ravel().copy()})
        self.bar.set_postfix(f=f"{f:.6g}", viol=f"{max(viol, 0.0):.1e}", refresh=False)
        self.bar.update(1)
        return [0]


@dataclass
class NLPSolution:
    """What a solve returns: ``x``, ``f``, ``g``, multipliers, status and statistics."""

    x: np.ndarray
    f: float
    g: np.ndarray
    success: bool
    status: str
    iterations: int
    wall_time_s: float
    solver: str
    stats: dict = field(default_factory=dict)
    history: list = field(default_factory=list)
    lam_g: np.ndarray | None = None
    constraints: dict = field(default_factory=dict)


def _ipopt_options(max_iter, tol, hessian, verbose, extra):
    o = {"ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol), "ipopt.acceptable_tol": max(float(tol) * 100, 1e-4),
         "ipopt.acceptable_iter": 4, "ipopt.acceptable_obj_change_tol": 1e-6,
         "ipopt.hessian_approximation": "limited-memory" if hessian == "limited-memory" else "exact",
         "ipopt.print_level": 5 if verbose else 0, "print_time": bool(verbose), "ipopt.sb": "yes",
         "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6,
         # the objective is an apex in metres (~0.3) with gradients ~0.1 per unit knot: scaled to centimetres,
         # and a monotone barrier from a small initial value, so that the log-barrier of the knots' bounds (the
         # ramp-and-release start sits on them) does not outweigh it: with the adaptive barrier the first
         # iterates of the whole-jump problem lost 30 % of the start's apex (docs/ocp.md, "Solvers")
         "ipopt.obj_scaling_factor": 100.0, "ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-4}
    o.update(extra or {})
    return o


def solve_nlp(nlp: NLP, par, x0, *, solver: str = "ipopt", hessian: str = "limited-memory", max_iter: int = 60,
              tol: float = 1e-6, progress: bool = True, verbose: bool = False, label: str | None = None,
              ipopt_options: dict | None = None, constraint_tol: float = 1e-5) -> NLPSolution:
    """Solve ``nlp`` at parameters ``par`` from ``x0`` (see the module docstring for the solvers)."""
    if solver not in SOLVERS:
        raise ValueError(f"solver = {solver!r} is not allowed: choose one of {SOLVERS}")
    if hessian not in ("limited-memory", "exact"):
        raise ValueError(f"hessian = {hessian!r} is not allowed: 'limited-memory' or 'exact'")
    x0 = np.clip(np.asarray(x0, float).ravel(), nlp.lbx, nlp.ubx)
    if x0.size != nlp.nx:
        raise ValueError(f"x0 has {x0.size} entries, the NLP has {nlp.nx} variables")
    ev = CachedEvaluator(nlp, par)
    history: list = []
    t0, c0 = time.perf_counter(), time.process_time()
    desc = label or nlp.name
    with progress_bar(max_iter, f"{desc} ({solver})", enabled=progress, unit="iter") as bar:
        if solver == "ipopt":
            sol = _solve_ipopt(nlp, ev, x0, hessian, max_iter, tol, verbose, bar, history, ipopt_options)
        else:
            sol = _solve_scipy(nlp, ev, x0, solver, max_iter, tol, bar, history)
    sol.wall_time_s = time.perf_counter() - t0
    sol.history = history
    sol.stats.update(ev.stats())
    # this process's CPU time of the solve: on a shared machine the wall time is mostly the wait for a core
    sol.stats["cpu_time_s"] = time.process_time() - c0
    g = sol.g if sol.g is not None and sol.g.size == nlp.ng else ev.fg(sol.x)[1:]
    sol.g = g
    sol.constraints = nlp.report(g, constraint_tol)
    if sol.constraints["failed"]:
        sol.success = False
    return sol


def _solve_ipopt(nlp, ev, x0, hessian, max_iter, tol, verbose, bar, history, extra) -> NLPSolution:
    opts = _ipopt_options(max_iter, tol, hessian, verbose, extra)
    if hessian == "exact":
        x, par, f, cs = nlp._graph
        prob = {"x": x, "p": par, "f": f, "g": cs.expression()}
        it = _IterationCallback(f"{nlp.name}_iter", nlp.nx, nlp.ng, bar, nlp, history)
        S = ca.nlpsol(f"{nlp.name}_exact", "ipopt", prob, {**opts, "iteration_callback": it})
        r = S(x0=x0, p=ev.par, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    else:
        cb = _FGCallback(f"{nlp.name}_cached", ev)
        xs = ca.MX.sym("x", nlp.nx)
        out = cb(xs)
        prob = {"x": xs, "f": out[0], "g": out[1:]}
        it = _IterationCallback(f"{nlp.name}_iter", nlp.nx, nlp.ng, bar, nlp, history)
        S = ca.nlpsol(f"{nlp.name}_ipopt", "ipopt", prob, {**opts, "iteration_callback": it})
        r = S(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    st = S.stats()
    status = str(st.get("return_status"))
    ok = bool(st.get("success")) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    return NLPSolution(r["x"].full().ravel(), float(r["f"]), r["g"].full().ravel(), ok, status,
                       int(st.get("iter_count", 0)), 0.0, "ipopt",
                       {"return_status": status, "t_wall_total": st.get("t_wall_total")}, lam_g=r["lam_g"].full().ravel())


def _solve_scipy(nlp, ev, x0, solver, max_iter, tol, bar, history) -> NLPSolution:
    from scipy.optimize import minimize

    bounds = list(zip(nlp.lbx, nlp.ubx))

    def fun(x):
        J = ev.jacobian(x)
        return float(ev.fg(x)[0]), J[0].copy()

    def cb(xk, *a):
        v = ev.fg(xk)
        f, g = float(v[0]), v[1:]
        viol = float(np.max(np.maximum(nlp.lbg - g, g - nlp.ubg), initial=0.0)) if g.size else 0.0
        history.append({"f": f, "constraint_violation": max(viol, 0.0), "x": np.asarray(xk, float).copy()})
        bar.set_postfix(f=f"{f:.6g}", refresh=False)
        bar.update(1)

    if solver == "scipy-lbfgsb":
        if nlp.ng:
            raise ValueError(f"solver = 'scipy-lbfgsb' handles bounds only, but {nlp.name} has {nlp.ng} constraint "
                             f"rows (groups {[g.name for g in nlp.groups]}): use 'ipopt' or 'scipy-slsqp'")
        r = minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=bounds, callback=cb,
                     options={"maxiter": int(max_iter), "ftol": tol, "gtol": tol})
    else:
        cons = []
        lb, ub = nlp.lbg, nlp.ubg
        eq = np.isfinite(lb) & np.isfinite(ub) & (lb == ub)
        lo = np.isfinite(lb) & ~eq
        hi = np.isfinite(ub) & ~eq
        if eq.any():
            cons.append({"type": "eq", "fun": lambda x: ev.fg(x)[1:][eq] - lb[eq],
                         "jac": lambda x: ev.jacobian(x)[1:][eq]})
        if lo.any():
            cons.append({"type": "ineq", "fun": lambda x: ev.fg(x)[1:][lo] - lb[lo],
                         "jac": lambda x: ev.jacobian(x)[1:][lo]})
        if hi.any():
            cons.append({"type": "ineq", "fun": lambda x: ub[hi] - ev.fg(x)[1:][hi],
                         "jac": lambda x: -ev.jacobian(x)[1:][hi]})
        r = minimize(fun, x0, jac=True, method="SLSQP", bounds=bounds, constraints=cons, callback=cb,
                     options={"maxiter": int(max_iter), "ftol": tol})
    x = np.asarray(r.x, float)
    v = ev.fg(x)
    return NLPSolution(x, float(v[0]), v[1:], bool(r.success), str(r.message), int(getattr(r, "nit", 0)), 0.0, solver,
                       {"return_status": str(r.message)})

