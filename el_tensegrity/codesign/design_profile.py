r"""The design and the torque profile in one NLP: :func:`design_and_profile`.

The variables are ``w = [d; z]``: the design ``d`` (:class:`~.design.DesignSpace`) and the knots ``z`` of the
release-phase OCP's torque profile (:class:`~el_tensegrity.ocp.problem.JumpOCP`, ``phase="release"``: the push-off
from the static compressed state at the hold torque τ_max, the actuator and its envelope in the dynamics).
Maximised: the OCP's apex COM rise ``J(z, par(d))``, with ``par = [x0; com_rest; p]`` its parameter input
(:func:`~.solve.ocp_par_of_design`).  Constraint rows:

* the design's static groups of :mod:`~el_tensegrity.codesign.constraints` at ``d`` (``prestress_*``,
  ``clearance_*``, ``joint_limits``, ``motor_envelope``) with their exact Jacobians (implicit-function theorem
  through the statics);
* every group of the OCP at ``(z, par(d))`` (its path rows at every output sample — joint angle, joint
  clearance, motor envelope when it is rows — and the terminal ``airborne`` row), labelled ``ocp:<group>``.

The plain release's dynamic groups of the design evaluation (``takes_off``, ``joint_stop``,
``contact_dissipation``) describe the ramp-and-release jump, not this profile, and are left out; the OCP's
own groups take their place.  The gates (certificates, statics status, and the contact-robustness gate when
the evaluator runs it) apply unchanged.

Derivatives: ``∂(J, g_ocp)/∂z`` and ``∂(J, g_ocp)/∂par · dpar/dd`` from **one** IDAS run with
``n_z + n_d`` forward-sensitivity directions (forward, not adjoint: the adjoint across the envelope clip is
off by 5 %, docs/co_design.md); the static rows from the design evaluation.  The solver is the
trust-region SLSQP of the other methods (:func:`~.solve.simultaneous`), over ``w`` scaled to ``[0, 1]``.

Cost per point: one design evaluation with its gradient (statics, their sensitivities, and the plain
release the evaluation always integrates) plus one OCP integration with ``n_z + n_d`` directions.
"""

from __future__ import annotations

import copy
import time

import numpy as np

from ..progress import activity
from .constraints import MotorEnvelope
from .evaluate import Evaluation, JumpEvaluator
from .solve import CodesignResult, _result, _slsqp, evaluate_point, ocp_par_of_design

__all__ = ["design_and_profile", "DesignProfileProblem", "STATIC_GROUPS"]

#: the design evaluation's groups that hold whatever the torque profile (the others describe the plain release)
STATIC_GROUPS = ("prestress_relaxed", "prestress_compressed", "clearance_relaxed", "clearance_compressed",
                 "joint_limits", "motor_envelope")


class DesignProfileProblem:
    """Evaluations of ``w = [d; z]`` (cached by ``w``): the design evaluation at the hold torque with the OCP's
    objective and rows appended.  ``ocp`` is a release-phase :class:`~el_tensegrity.ocp.problem.JumpOCP` of the
    evaluator's model; its parameter values are replaced by ``par(d)`` at every point."""

    def __init__(self, evaluator: JumpEvaluator, ocp, envelope: MotorEnvelope | None = None,
                 progress: bool = True):
        import casadi as ca

        if getattr(ocp, "phase", None) != "release":
            raise ValueError(f"ocp.phase = {getattr(ocp, 'phase', None)!r} is not allowed: the design-and-profile "
                             "NLP starts from the static compressed state (phase='release')")
        m = evaluator.model
        if ocp.model.nq != m.nq or ocp.n_p != m.layout.size or ocp.model.fidelity != m.fidelity:
            raise ValueError("ocp and evaluator must describe the same robot model (the OCP's par is built from "
                             f"the evaluator's equilibria): nq {ocp.model.nq} vs {m.nq}, parameters {ocp.n_p} vs "
                             f"{m.layout.size}, fidelity {ocp.model.fidelity!r} vs {m.fidelity!r}")
        # the interface of the other methods' evaluation cache (what the trust-region SLSQP reads)
        self.ev, self.env, self.progress = evaluator, envelope or MotorEnvelope(), progress
        self.last_z, self.last, self.best = None, None, None
        self.history = []  #: (count, rise, max violation, worst group, w) per evaluation
        self.ocp = ocp
        self.tau = float(ocp.hold_torque)
        self.n_d, self.n_z = evaluator.space.n, ocp.profile.n_z
        zs, pars, J, cs, _ = ocp.single_shooting_graph()
        self.groups = cs.groups
        self.lb_ocp, self.ub_ocp = np.asarray(cs.lb, float), np.asarray(cs.ub, float)
        self.labels_ocp = [f"ocp:{g.name}" for g in cs.groups for _ in range(g.stop - g.start)]
        JG = ca.Function("ocp_jg", [zs, pars], [ca.vertcat(J, cs.expression())])
        w = ca.MX.sym("w", self.n_z + self.n_d)  # [z; δd], evaluated at δd = 0
        par0 = ca.MX.sym("par0", ocp.n_par)
        D = ca.MX.sym("dpar_dd", ocp.n_par, self.n_d)
        out = JG(w[:self.n_z], par0 + ca.mtimes(D, w[self.n_z:]))
        fwd = {"ad_weight": 0, "ad_weight_sp": 0}
        self.fn = ca.Function("design_profile_jg", [w, par0, D],
                              [out, ca.jtimes(out, w, ca.DM.eye(self.n_z + self.n_d))], fwd)

    def bounds(self):
        sp = self.ev.space
        lbz, ubz = self.ocp.bounds()
        return np.r_[sp.lower, lbz], np.r_[sp.upper, ubz]

    def stack(self, e):
        """The design's static rows (zero columns for ``z``), then the OCP's rows."""
        from .constraints import stack as design_stack

        g, G, lo, hi, labels = design_stack(e.info["design_evaluation"], self.env)
        keep = [i for i, lab in enumerate(labels) if lab in STATIC_GROUPS]
        Gd = np.c_[G[keep, :self.n_d], np.zeros((len(keep), self.n_z))]
        go, Go = e.info["ocp_rows"]
        return (np.r_[g[keep], go], np.vstack([Gd, Go]), np.r_[lo[keep], self.lb_ocp],
                np.r_[hi[keep], self.ub_ocp], [labels[i] for i in keep] + self.labels_ocp)

    def evaluate(self, w) -> Evaluation:
        """The point ``w`` (no cache): ``rise_m`` = the OCP's objective, ``jac["rise_m"]`` over ``[d; z]``."""
        t0 = time.perf_counter()
        w = np.asarray(w, float).ravel()
        d, z = w[:self.n_d], w[self.n_d:]
        e = self.ev.evaluate(d, self.tau, gradient=True)
        par, dpar = ocp_par_of_design(self.ev, e, d, self.tau)
        val, jac = (v.full() for v in self.fn(np.r_[z, np.zeros(self.n_d)], par, dpar))
        if not (np.all(np.isfinite(val)) and np.all(np.isfinite(jac))):
            raise FloatingPointError(f"the OCP's objective or rows are not finite at w = {w.tolist()}")
        jac = np.c_[jac[:, self.n_z:], jac[:, :self.n_z]]  # columns in the order of w = [d; z]
        out = copy.copy(e)
        out.z = w.copy()
        out.rise_m = float(val[0, 0])
        out.jac = {"rise_m": jac[:1]}
        out.outputs = dict(e.outputs, rise_m=np.array([out.rise_m]))
        out.info = dict(e.info, design_evaluation=e, ocp_rows=(val[1:, 0], jac[1:]), par=par,
                        plain_release_rise_m=e.rise_m, wall_s=time.perf_counter() - t0)
        return out

    def __call__(self, w) -> Evaluation | None:
        return evaluate_point(self, w, self.evaluate,
                              describe=lambda e: f" (plain release {e.info['plain_release_rise_m']:.4f})")


def design_and_profile(evaluator: JumpEvaluator, ocp=None, d0=None, z0=None, *, knots: int = 3,
                       actuator: str | None = None, motor: str | None = None, max_iter: int = 20,
                       ftol: float = 1e-5, envelope: MotorEnvelope | None = None, trust: float | None = 0.1,
                       progress: bool = True) -> CodesignResult:
    """Design and release torque profile in one NLP (see the module docstring).

    ``ocp`` a release-phase :class:`~el_tensegrity.ocp.problem.JumpOCP` (default: built for the start design with
    ``knots``, ``actuator``, ``motor``); ``d0`` the start design (default the space's start), ``z0`` the start
    profile (default the plain release, ``ocp.ramp_and_release(0)``).  The result's ``d`` is the design,
    ``profile_z`` the knots, ``tau_peak_Nm`` the hold torque, ``rise_m`` the OCP's predicted apex rise;
    ``evaluation.info["par"]`` the OCP's parameters at the result (``ocp.set_parameters(sp.to_params(d))``
    rebuilds them for a re-simulation by :func:`el_tensegrity.ocp.verify.verify`)."""
    from ..ocp import JumpOCP

    t0 = time.perf_counter()
    sp = evaluator.space
    d0 = sp.x0 if d0 is None else np.asarray(d0, float)
    if ocp is None:
        ocp = JumpOCP(evaluator.model, sp.to_params(d0), phase="release", knots=knots, actuator=actuator,
                      motor=motor)
    prob = DesignProfileProblem(evaluator, ocp, envelope, progress)
    z0 = ocp.ramp_and_release(0.0) if z0 is None else np.asarray(z0, float)
    lo, hi = prob.bounds()
    w0 = np.clip(np.r_[d0, z0], lo, hi)
    with activity("co-design (design + torque profile)", enabled=progress):
        res, w = _slsqp(prob, w0, lo, hi, np.arange(w0.size), max_iter, ftol, trust)
    n = sp.n
    return _result("design+profile", prob, res, w, t0, sp.names, prob.history[0][1],
                   split=lambda v: (v[:n], prob.tau, v[n:].copy()))
