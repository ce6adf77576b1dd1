r"""The equilibrium solver: IPOPT on the potential with the rigid-member constraints and a boundary
condition, then a Newton polish of the KKT system.

Problem
-------
A static equilibrium is a constrained minimiser of the potential

    Π(q; p, τ) = V(q; p) + Σ_k τ_k α_k(q)          (τ_k > 0 closes joint k: Q = −τ ∇α ⇒ +τ·α in Π)

subject to the rigid half-bar constraints ``g(q) = 0`` of the ``jointed`` legs (and bars) and a boundary
condition:

* ``bc="support"`` — the report's boundary condition (figs 2.4–2.5): the three nodes of the rest face are
  held at ``z = 0`` (bilateral); the horizontal rigid motions are removed by fixing ``x, y`` of face node
  ``a`` (of the jumping pair on an open face, else the first face node) and one horizontal coordinate of
  ``b`` (the one most nearly perpendicular to ``b − a``).  The multipliers of the ``z`` rows are the
  support reactions.
* ``bc="contact"`` — the model's penalty ground (``build_model(..., ground=True)``: its elastic energy is in
  ``V``); only the horizontal drift and yaw are fixed (same three coordinates).  The ground decides which
  nodes carry load.

The symbolic problem has ``[p; τ]`` as NLP parameters, so one build per (model, face, bc) serves every
parameter value and torque.  IPOPT (exact Hessian, through ``casadi.nlpsol``) finds a local minimiser from
``model.reference_configuration(p, face)`` (relaxed state) or a given ``q0`` (the compressed state starts
from the relaxed one).  If it fails: a torque continuation (τ ramped from 0); for a ``jointed`` model, a
start from the ``lumped`` model's equilibrium with the joints placed outward (the lumped problem has no
half-bar constraints and no roll spring, so IPOPT reaches it from far away); then the smooth (softplus)
cable law, polished with the exact law.  A few Newton steps on the square KKT system polish the point to
a residual at machine level (≤ 1e-9 N).  ``solver["fallback"]`` says which fallback was used.

Steps (each callable on its own)
--------------------------------
:meth:`EquilibriumSolver.find` → a :class:`KKTPoint` (q, λ and how it was found);
:meth:`EquilibriumSolver.certify` → the certificate (:mod:`.certificate`);
:meth:`EquilibriumSolver.status_inputs` → :class:`~.status.StatusInputs` for :func:`~.status.classify`;
:meth:`EquilibriumSolver.evaluate` → an :class:`~.results.Equilibrium` (all of the above);
:meth:`EquilibriumSolver.solve` = ``evaluate(find(...))``.

Outputs (per state, :class:`~.results.Equilibrium`): joint and roll angles, joint positions and the
*joint clearance* (lowest joint height), cable lengths, tensions and slack flags, every energy term of the
model, the COM, the support reactions / ground normal forces, and the report's *jumping angle* θ
(eq 2.13–2.14) generalised to any open face (:func:`~el_tensegrity.topology.jumping_angle` on the nodes
of :func:`~.faces.face_nodes`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from ..model import ENERGY_TERMS, Model, build_model
from ..topology import jumping_angle
from .certificate import certify, stiffness_modes
from .faces import StaticsError, check_bc, face_nodes, resolve_face
from .results import Equilibrium
from .status import CONSTRAINT_TOL_M, CONTACT_FORCE_FRACTION, RESIDUAL_TOL_N, StatusInputs, classify

__all__ = ["EquilibriumSolver", "KKTPoint"]

POLISH_MAX_STEP_M = 1e-2  # Newton steps larger than this are not taken: the polish acts only near a solution


@dataclass
class KKTPoint:
    """A candidate equilibrium as the solver found it: coordinates ``q`` (m), multipliers ``lam`` of the
    constraints (order ``constraint_names``), the problem data and how it was found."""

    q: np.ndarray
    lam: np.ndarray
    p: np.ndarray  #: runtime parameter vector
    torque_Nm: np.ndarray  #: per-leg motor torques
    choice: int  #: 0: x of node b fixed, 1: y
    q_reference: np.ndarray  #: the undeformed structure on the face (for the COM-collapse check)
    solver_ok: bool  #: IPOPT or a fallback succeeded
    polish: dict  #: Newton polish: iterations, residual_N, constraint_m
    attempts: list = field(default_factory=list)  #: (method, IPOPT return status, iterations)
    fallback: str | None = None
    time_s: float = 0.0
    constraint_names: list = field(default_factory=list)

    @property
    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.lam)))


class EquilibriumSolver:
    """Static equilibria of one model on one face with one boundary condition; built once, solved often.

    ``model`` must have been built with ``ground=True`` for ``bc="contact"`` and ``ground=False`` for
    ``bc="support"``; ``face=None`` is the topology's rest face.  Use :func:`~.cache.get_solver` for a
    per-process cache.
    """

    def __init__(self, model: Model, face: Sequence[int] | None = None, bc: str = "support",
                 ipopt_options: dict | None = None):
        check_bc(bc)
        if (bc == "contact") != model.ground:
            raise StaticsError(f"bc = {bc!r} needs a model built with ground={bc == 'contact'} "
                               f"(got ground={model.ground})")
        self.model, self.bc = model, bc
        t = model.topology
        self.face = resolve_face(t, face)
        self.a, self.b, self.c, self.f, self.pair = face_nodes(t, self.face)
        # nodes fixing the horizontal rigid motion: the jumping-pair face nodes, else the first two face nodes
        self._na = self.a if self.a is not None else self.face[0]
        self._nb = self.b if self.b is not None else self.face[1]
        self._ipopt_options = dict(ipopt_options or {})
        self._build()
        self._fallbacks = {}

    @property
    def topology(self):
        return self.model.topology

    # --------------------------------------------------------------------------------------------- build
    def _build(self):
        m = self.model
        q, p = m.q, m.p
        tau = ca.SX.sym("tau", m.nu)
        pp = ca.vertcat(p, tau)
        self.n_p = m.layout.size
        f = m.V + ca.dot(tau, m.alpha)
        rows, names = [], []
        if m.n_constraints:
            rows.append(m.g)
            names += list(m.constraint_names)
        na, nb = self._na, self._nb
        if self.bc == "support":
            for i in self.face:
                rows.append(q[3 * i + 2])
                names.append(f"support_z_n{i + 1:02d}")
        # horizontal coordinate of b: pick at solve time the one most perpendicular to b − a: both built
        self._fix_cols = [3 * na, 3 * na + 1, 3 * nb, 3 * nb + 1]
        self._fix_names = [f"fix_x_n{na + 1:02d}", f"fix_y_n{na + 1:02d}", f"fix_x_n{nb + 1:02d}", f"fix_y_n{nb + 1:02d}"]
        self._base_rows = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        self._base_names = names
        self.n_base = self._base_rows.numel()
        self._solvers = {}
        self._sym = {"q": q, "pp": pp, "f": f, "tau": tau}
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                "ipopt.max_iter": 300, "error_on_fail": False,
                "calc_lam_p": False}  # d/dp of the ground's depth**n is NaN at depth 0 (log 0); not needed
        opts.update({k if k.startswith("ipopt.") or k in ("print_time", "error_on_fail") else f"ipopt.{k}": v
                     for k, v in self._ipopt_options.items()})
        self._opts = opts
        # certificate / polish functions for both choices of b's fixed coordinate
        self._kkt = {}
        for choice in (0, 1):
            self._make(choice)

    def _constraints(self, choice):
        q = self._sym["q"]
        cols = self._fix_cols[:2] + [self._fix_cols[2 + choice]]
        extra = ca.vertcat(*[q[c] for c in cols])
        return ca.vertcat(self._base_rows, extra), self._base_names + [self._fix_names[i] for i in (0, 1, 2 + choice)]

    def _make(self, choice):
        q, pp, f = self._sym["q"], self._sym["pp"], self._sym["f"]
        c, names = self._constraints(choice)
        nlp = {"x": q, "p": pp, "f": f, "g": c}
        self._solvers[choice] = ca.nlpsol(f"equilibrium_{self.bc}_{choice}", "ipopt", nlp, self._opts)
        lam = ca.SX.sym("lam", c.numel())
        c0 = ca.SX.sym("c0", c.numel())
        L = f + ca.dot(lam, c)
        gradL = ca.gradient(L, q)
        F = ca.vertcat(gradL, c - c0)
        w = ca.vertcat(q, lam)
        Jc = ca.jacobian(c, q)
        H = ca.hessian(L, q)[0]
        self._kkt[choice] = {
            "F": ca.Function("kkt", [q, lam, pp, c0], [F, ca.jacobian(F, w)], ["q", "lam", "pp", "c0"], ["F", "dF"]),
            "HJ": ca.Function("hess_jac", [q, lam, pp], [H, Jc, gradL, ca.gradient(f, q)],
                              ["q", "lam", "pp"], ["H", "J", "gradL", "gradf"]),
            "names": names, "n": c.numel(),
        }

    # --------------------------------------------------------------------------------------------- inputs
    def torque_vector(self, torque) -> np.ndarray:
        """Scalar torque → on the jumping pair of the face; vector → per leg (N·m, > 0 closes)."""
        nu = self.model.nu
        t = np.atleast_1d(np.asarray(torque if torque is not None else 0.0, float)).ravel()
        if not np.all(np.isfinite(t)):
            raise StaticsError(f"torque = {torque!r} is not allowed: must be finite (N·m)")
        if t.size == 1:
            out = np.zeros(nu)
            if t[0] != 0.0:
                if self.pair is None:
                    raise StaticsError(f"torque = {float(t[0])} N·m on face {self.face} is not allowed: the face has "
                                       f"no jumping pair (a closed face, or no parallel legs); use torque 0 (relaxed "
                                       f"state only), a per-leg vector of {nu} torques, or an open face: "
                                       f"{self.model.topology.open_faces()}")
                out[list(self.pair)] = t[0]
            return out
        if t.size != nu:
            raise StaticsError(f"torque has {t.size} entries; allowed: a scalar (the jumping pair) or {nu} (one per leg)")
        return t

    def _check_p(self, p) -> np.ndarray:
        p = np.asarray(p, float).ravel()
        if p.size != self.n_p:
            raise StaticsError(f"parameter vector has {p.size} entries, expected {self.n_p}")
        return p

    def _boundary_values(self, q0, choice) -> np.ndarray:
        """Right-hand sides of the constraints: 0 for the half-bars and supports, the start's coordinates
        for the fixed horizontal ones."""
        cval = np.zeros(self._kkt[choice]["n"])
        Xa, Xb = q0[3 * self._na:3 * self._na + 3], q0[3 * self._nb:3 * self._nb + 3]
        cval[self.n_base:] = [Xa[0], Xa[1], Xb[choice]]
        return cval

    # --------------------------------------------------------------------------------------------- solve
    def find(self, p, torque=None, q0=None, *, torque_limit: float | None = None,
             continuation: int = 4) -> KKTPoint:
        """Locate the equilibrium for runtime parameters ``p`` and ``torque`` (see :meth:`torque_vector`).

        ``q0``: initial guess (default: the reference configuration resting on the face).  The boundary
        values of the fixed horizontal coordinates are taken from ``q0``.  If IPOPT fails, the torque is
        ramped in ``continuation`` steps from 0, then (jointed models) the lumped model's equilibrium is
        used as the start, then the smooth cable law is tried.  Never raises for a failed solve: the point's
        ``solver_ok`` and ``polish`` residuals say how good it is.
        """
        m = self.model
        t0 = time.perf_counter()
        p = self._check_p(p)
        tau = self.torque_vector(torque)
        if torque_limit is not None and np.any(np.abs(tau) > torque_limit * (1 + 1e-12)):
            raise StaticsError(f"torque = {tau.max():g} N·m is not allowed: |torque| must be <= "
                               f"motor_torque_limit_Nm = {torque_limit:g} N·m")
        qref = m.reference_configuration(p, face=self.face)
        q0 = qref if q0 is None else np.asarray(q0, float).ravel()
        if q0.size != m.nq or not np.all(np.isfinite(q0)):
            raise StaticsError(f"q0 must be {m.nq} finite coordinates (m)")
        Xa, Xb = q0[3 * self._na:3 * self._na + 3], q0[3 * self._nb:3 * self._nb + 3]
        choice = 0 if abs(Xb[0] - Xa[0]) <= abs(Xb[1] - Xa[1]) else 1  # fix b's coordinate ⟂ to b − a
        cval = self._boundary_values(q0, choice)
        pp = np.r_[p, tau]

        attempts = []
        q_sol, lam, st = self._ipopt(choice, q0, pp, cval)
        attempts.append(("ipopt", st["return_status"], st["iter_count"]))
        ok, fallback = st["success"], None
        if not ok and np.any(tau != 0) and continuation > 1:
            qc = q0
            for s in np.linspace(0, 1, continuation + 1)[1:]:  # each step starts from the previous one
                qc, lamc, stc = self._ipopt(choice, qc, np.r_[p, s * tau], cval)
                attempts.append((f"ipopt τ×{s:.2f}", stc["return_status"], stc["iter_count"]))
            if stc["success"]:
                q_sol, lam, ok, fallback = qc, lamc, True, "torque continuation"
        if not ok and m.fidelity == "jointed":
            qj = self._lumped_start(choice, q0, pp)
            if qj is not None:
                ql, laml, stl = self._ipopt(choice, qj, pp, cval)
                attempts.append(("ipopt from the lumped equilibrium", stl["return_status"], stl["iter_count"]))
                if stl["success"]:
                    q_sol, lam, ok, fallback = ql, laml, True, "start from the lumped model's equilibrium"
        if not ok and m.cable_law == "exact":
            qs, _, sts = self._fallback_solver("smooth")._ipopt(choice, q0, pp, cval)
            attempts.append(("ipopt smooth law", sts["return_status"], sts["iter_count"]))
            if sts["success"]:
                q_sol, lam, ok, fallback = qs, None, True, "smooth cable law, polished with the exact law"
        q_sol, lam, pol = self._polish(choice, q_sol, lam, pp, cval)
        return KKTPoint(q=q_sol, lam=lam, p=p, torque_Nm=tau, choice=choice, q_reference=qref,
                        solver_ok=bool(ok), polish=pol, attempts=attempts,
                        fallback=fallback, time_s=time.perf_counter() - t0,
                        constraint_names=list(self._kkt[choice]["names"]))

    def solve(self, p, torque=None, q0=None, *, torque_limit: float | None = None,
              continuation: int = 4) -> Equilibrium:
        """Equilibrium for runtime parameters ``p`` and ``torque``: :meth:`find`, then :meth:`evaluate`
        (certificate and status)."""
        t0 = time.perf_counter()
        eq = self.evaluate(self.find(p, torque, q0, torque_limit=torque_limit, continuation=continuation))
        eq.solver["time_s"] = time.perf_counter() - t0
        return eq

    def _ipopt(self, choice, q0, pp, cval):
        S = self._solvers[choice]
        r = S(x0=q0, p=pp, lbg=cval, ubg=cval)
        st = S.stats()
        q = r["x"].full().ravel()
        lam = r["lam_g"].full().ravel()
        ok = bool(st.get("success", False)) and np.all(np.isfinite(q))
        return q, lam, {"success": ok, "return_status": st.get("return_status", "?"),
                        "iter_count": int(st.get("iter_count", 0))}

    def _fallback_solver(self, kind: str) -> EquilibriumSolver:
        """The same problem with the smooth cable law (``kind="smooth"``) or the lumped legs
        (``kind="lumped"``); built on first use."""
        if kind not in self._fallbacks:
            m = self.model
            fid, law = ("lumped", m.cable_law) if kind == "lumped" else (m.fidelity, "smooth")
            ms = build_model(m.topology, fid, cable_law=law, ground=m.ground, member_contact=m.member_contact)
            self._fallbacks[kind] = EquilibriumSolver(ms, self.face, self.bc, self._ipopt_options)
        return self._fallbacks[kind]

    def _lumped_start(self, choice, q0, pp):
        """A start for the jointed problem: the lumped model's equilibrium (same parameters, torque and
        boundary values) with each joint bent outward at its half-bar length, projected on the constraints;
        None if the lumped solve fails."""
        m = self.model
        lumped = self._fallback_solver("lumped")
        n_end = 3 * m.n_end
        qe, _, st = lumped._ipopt(choice, q0[:n_end], pp, lumped._boundary_values(q0[:n_end], choice))
        if not st["success"]:
            return None
        p = pp[:self.n_p]
        X = qe.reshape(-1, 3)
        try:
            q = np.r_[qe, m.joint_initial_positions(X, p).ravel()]
            q, _ = m.project(q, np.zeros(m.nq), p)
        except (ValueError, RuntimeError, np.linalg.LinAlgError):  # a leg stretched beyond its half-bars
            return None
        return q

    def _polish(self, choice, q, lam, pp, cval, max_iter: int = 8):
        """Newton on the square KKT system; returns (q, λ, info).  λ is refit by least squares first."""
        K = self._kkt[choice]
        nq = self.model.nq
        if not np.all(np.isfinite(q)):
            return q, np.full(K["n"], np.nan), {"iterations": 0, "residual_N": math.inf, "constraint_m": math.inf}
        H, J, _, gf = (x.full() for x in K["HJ"](q, np.zeros(K["n"]), pp))
        if lam is None or not np.all(np.isfinite(lam)):
            lam = -np.linalg.lstsq(J.T, gf.ravel(), rcond=None)[0]
        best = None
        it = 0
        prev = math.inf
        for it in range(max_iter + 1):
            F, dF = K["F"](q, lam, pp, cval)
            F = F.full().ravel()
            r_s, r_c = float(np.max(np.abs(F[:nq]))), float(np.max(np.abs(F[nq:]))) if F.size > nq else 0.0
            if not (np.isfinite(r_s) and np.isfinite(r_c)):
                break
            if best is None or max(r_s, r_c * 1e3) < max(best[2], best[3] * 1e3):
                best = (q.copy(), lam.copy(), r_s, r_c)
            if r_s < 1e-12 and r_c < 1e-14:
                break
            if best[2] < 0.1 * RESIDUAL_TOL_N and best[3] < 0.1 * CONSTRAINT_TOL_M and it >= 1 \
                    and max(r_s, 1e3 * r_c) >= 0.5 * prev:
                break  # converged to rounding level: no more progress
            prev = max(r_s, 1e3 * r_c)
            if it == max_iter:
                break
            try:
                dw = np.linalg.solve(dF.full(), -F)
            except np.linalg.LinAlgError:
                break
            if not np.all(np.isfinite(dw)) or np.max(np.abs(dw[:nq])) > POLISH_MAX_STEP_M:
                break
            q, lam = q + dw[:nq], lam + dw[nq:]
        q, lam, r_s, r_c = best if best is not None else (q, lam, math.inf, math.inf)
        return q, lam, {"iterations": it, "residual_N": r_s, "constraint_m": r_c}

    # --------------------------------------------------------------------------------------------- analyse
    def hessian_and_jacobian(self, point: KKTPoint) -> tuple[np.ndarray, np.ndarray]:
        """``(H, J)`` at ``point``: the Hessian of the Lagrangian Π + λᵀc and the Jacobian of all active
        constraints (half-bars, boundary condition)."""
        H, J, _, _ = (x.full() for x in self._kkt[point.choice]["HJ"](point.q, point.lam,
                                                                      np.r_[point.p, point.torque_Nm]))
        return H, J

    def certify(self, point: KKTPoint, *, _taut=None) -> dict:
        """The certificate of ``point`` (:func:`~.certificate.certify`): prestress, reduced-Hessian
        eigenvalues, residuals."""
        m = self.model
        if _taut is not None:
            taut = _taut
        elif point.finite:
            taut = m["cables"](point.q, np.zeros(m.nq), point.p)[2].full().ravel()
        else:
            taut = np.zeros(m.topology.n_cables)
        H, J = self.hessian_and_jacobian(point) if point.finite else (None, None)
        return certify(H, J, taut, residual_N=point.polish["residual_N"], constraint_m=point.polish["constraint_m"],
                       constraint_names=self._kkt[point.choice]["names"])

    def stiffness_modes(self, eq: Equilibrium):
        """Eigenvalues (N/m, ascending) and mode shapes (columns, unit vectors in q-space) of the Hessian of
        the Lagrangian reduced to the tangent space of all constraints at ``eq`` (the certificate's matrix)."""
        point = KKTPoint(q=eq.q, lam=np.asarray(eq.solver["multipliers"], float),
                         p=np.asarray(eq.solver["p"], float), torque_Nm=eq.torque_Nm,
                         choice="xy".index(eq.solver["choice_fixed_b"]), q_reference=eq.q, solver_ok=True, polish={})
        return stiffness_modes(*self.hessian_and_jacobian(point))

    def _measure(self, point: KKTPoint) -> dict:
        """Everything reported about ``point`` (before its status): angles, positions, cables, energies,
        COM, reactions and grounded nodes."""
        m = self.model
        q, lam, p, tau = point.q, point.lam, point.p, point.torque_Nm
        vals = m.layout.unpack(p)
        z0 = np.zeros(m.nq)
        finite = point.finite
        alpha = m["joint_angles"](q, p).full().ravel() if finite else np.full(m.nu, np.nan)
        roll = m["roll_angles"](q, p).full().ravel() if m.fidelity == "jointed" else None
        joints = m["joint_positions"](q, p).full().reshape(-1, 3)
        d, ten, taut = (x.full().ravel() for x in m["cables"](q, z0, p))
        E = {k: float(v) for k, v in zip(list(ENERGY_TERMS) + ["total"],
                                         (x.full().item() for x in m["energy"](q, z0, p)))}
        E["motor_potential"] = float(tau @ alpha)
        com, _, mass = m["com"](q, z0, p)
        com, mass = com.full().ravel(), float(mass)
        ref_com_h = float(m["com"](point.q_reference, z0, p)[0].full().ravel()[2])
        X = q.reshape(-1, 3)
        theta = jumping_angle(X, self.a, self.b, self.c, self.f) if self.pair is not None else None
        grav = float(vals["gravity"][0])
        weight = mass * grav
        reactions, grounded, jgr = {}, [], []
        if self.bc == "support" and finite:
            i0 = m.n_constraints
            for r, i in enumerate(self.face):
                reactions[i] = float(-lam[i0 + r])  # normal force on node i (N, > 0 pushes up)
            grounded = list(self.face)
        elif finite:
            fn, _ = m["contact"](q, z0, p)
            fn = fn.full().ravel()
            thr = max(CONTACT_FORCE_FRACTION * weight, 1e-9)
            grounded = [i for i in range(m.n_end) if fn[i] > thr]
            reactions = {i: float(fn[i]) for i in range(m.n_nodes) if fn[i] > 0}
            jgr = [k for k in range(m.n_joint) if fn[m.n_end + k] > thr]
        clearance = float(np.min(joints[:, 2])) if joints.size else math.inf
        return {"alpha": alpha, "roll": roll, "joints": joints, "d": d, "ten": ten, "taut": taut, "E": E,
                "com": com, "mass": mass, "ref_com_h": ref_com_h, "theta": theta, "grav": grav, "weight": weight,
                "reactions": reactions, "grounded": grounded, "grounded_joints": jgr, "clearance": clearance,
                "joint_min": float(vals["joint_min"][0]), "rest_lengths": np.asarray(vals["cable_rest_length"])}

    def status_inputs(self, point: KKTPoint, certificate: dict | None = None, *, _measures=None) -> StatusInputs:
        """What :func:`~.status.classify` needs about ``point`` (certificate computed if not given)."""
        cert = self.certify(point) if certificate is None else certificate
        mm = self._measure(point) if _measures is None else _measures
        t = self.model.topology
        return StatusInputs(
            bc=self.bc, face=self.face, solver_ok=point.solver_ok, finite=point.finite,
            residual_N=point.polish["residual_N"], constraint_m=point.polish["constraint_m"],
            end_nodes_m=point.q.reshape(-1, 3)[:self.model.n_end], joint_angles_rad=mm["alpha"],
            joint_min_rad=mm["joint_min"], cable_lengths_m=mm["d"], cable_rest_lengths_m=mm["rest_lengths"],
            com_m=mm["com"], reference_com_height_m=mm["ref_com_h"], weight_N=mm["weight"],
            joint_clearance_m=mm["clearance"], reactions_N=mm["reactions"], grounded_nodes=tuple(mm["grounded"]),
            grounded_joints=tuple(mm["grounded_joints"]), roll_angles_rad=mm["roll"], stable=cert["stable"],
            min_eigenvalue=cert["min_eigenvalue"], max_eigenvalue=cert["max_eigenvalue"],
            prestressed=cert["prestressed"], n_slack=cert["n_slack"],
            solver_statuses=tuple(a[1] for a in point.attempts), node_labels=t.short_node_labels,
            leg_labels=t.leg_labels)

    def evaluate(self, point: KKTPoint, certificate: dict | None = None) -> Equilibrium:
        """The :class:`~.results.Equilibrium` at ``point``: measured quantities, the certificate (computed
        if not given) and the status (:func:`~.status.classify`)."""
        m = self.model
        mm = self._measure(point)
        cert = self.certify(point, _taut=mm["taut"] if point.finite else None) if certificate is None \
            else certificate
        status, flags, message = classify(self.status_inputs(point, cert, _measures=mm))
        t = m.topology
        return Equilibrium(
            status=status, flags=flags, message=message, q=point.q, torque_Nm=point.torque_Nm,
            joint_angles_deg=np.degrees(mm["alpha"]),
            roll_angles_deg=None if mm["roll"] is None else np.degrees(mm["roll"]),
            joint_positions_m=mm["joints"], joint_clearance_m=mm["clearance"], com_m=mm["com"],
            com_height_m=float(mm["com"][2]), theta_deg=mm["theta"], cable_lengths_m=mm["d"],
            cable_rest_lengths_m=mm["rest_lengths"], cable_tensions_N=mm["ten"], cable_slack=mm["taut"] < 0.5,
            energies_J=mm["E"], reactions_N=mm["reactions"], grounded_nodes=mm["grounded"], certificate=cert,
            solver={"polish": point.polish, "choice_fixed_b": "xy"[point.choice], "multipliers": point.lam.tolist(),
                    "constraint_names": list(point.constraint_names), "p": point.p.tolist(),
                    "attempts": list(point.attempts), "fallback": point.fallback, "time_s": point.time_s,
                    "iterations": int(sum(a[2] for a in point.attempts))},
            face=self.face, bc=self.bc, fidelity=m.fidelity, mass_kg=mm["mass"], gravity_m_s2=mm["grav"],
            leg_labels=tuple(t.leg_labels), node_labels=tuple(t.short_node_labels))

