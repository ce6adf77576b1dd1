r"""Form finding and the report's static analysis (chapter 2), solved and certified.

Problem
-------
A static equilibrium is a constrained minimiser of the potential

    Π(q; p, τ) = V(q; p) + Σ_k τ_k α_k(q)          (τ_k > 0 closes joint k: Q = −τ ∇α ⇒ +τ·α in Π)

subject to the rigid half-bar constraints ``g(q) = 0`` of the ``jointed`` legs and a boundary condition:

* ``bc="support"`` — the report's boundary condition (figs 2.4–2.5): the three nodes of the rest face are
  held at ``z = 0`` (bilateral); the horizontal rigid motions are removed by fixing ``x, y`` of the first
  jumping-pair face node ``a`` and one horizontal coordinate of ``b`` (the one most nearly perpendicular to
  ``b − a``).  The multipliers of the three ``z`` constraints are the support reactions.
* ``bc="contact"`` — the model's penalty ground (``build_model(..., ground=True)``: its elastic energy is in
  ``V``); only the horizontal drift and yaw are fixed (same three coordinates).  The ground decides which
  nodes carry load.

The symbolic problem has ``[p; τ]`` as NLP parameters, so one build per (model, face, bc) serves every
parameter value and torque.  IPOPT (exact Hessian, through ``casadi.nlpsol``) finds a local minimiser from
``m.reference_configuration(pv, face)`` (relaxed state) or from the relaxed solution (compressed state,
with a torque continuation as fallback).  A few Newton steps on the square KKT system then polish the
point to a residual at machine level (≤ 1e-9 N).  The exact cable law is only C¹; if IPOPT fails with it,
the point is found with the smooth (softplus) law first and polished with the exact law — equilibria are
always reported with the exact law (``solver["fallback"]`` says what was used).

Outputs (per state, :class:`Equilibrium`)
-----------------------------------------
Joint angles (interior, 180° = straight), roll angles (``jointed``), joint positions and the *joint
clearance* (lowest joint height), cable lengths, tensions and slack flags, every energy term of the
model, the COM, the support reactions / ground normal forces, and the report's *jumping angle* θ
(eq 2.13–2.14) generalised to any open face: with ``a, b`` the face nodes of the jumping pair (legs
``k_a < k_b``), ``c`` the third face node and ``f`` the far end of leg ``k_a``,

    n₁ = (a − f) × (a − b),   n₂ = (a − c) × (a − b),   θ = ∠(n₁, n₂)       (report: a, b, c, f = 1, 6, 3, 7)

θ is the dihedral angle between the plane of the jumping pair and the ground plane, measured on the side
of the support node (computed with ``atan2`` so it is accurate near 0° and 180°).

Stored energy and the jump estimate (:class:`FormFindResult`)
-------------------------------------------------------------
``U = E_comp − E_relax`` of the elastic terms (eq 2.15).  With a consistent sign (energy stored by the
motor counts positive; the report's eq 2.17 has the cable term flipped):

    U = [E_torsion(comp) − E_torsion(relax)] + [E_cable(comp) − E_cable(relax)]      (eq 2.16 + 2.17)

and ``h = U sin θ / (m g)`` (eq 2.19, θ of the compressed state).  The other changes (gravity, joint-limit
barrier, roll springs, ground) are reported beside it; their sum with U is the motor work
``W = −∫ τ dα`` along a quasi-static path (tested).

Certificate
-----------
* ``prestressed`` — every cable taut;
* ``min_eigenvalue`` — smallest eigenvalue (N/m) of the Hessian of the Lagrangian reduced to the tangent
  space of all active equality constraints (half-bars + boundary condition, which remove the rigid-body
  motions); ``stable`` when it exceeds ``STABILITY_REL_TOL`` × the largest one;
* ``residual_N`` (stationarity) and ``constraint_m`` (max |g|) of the polished point.

Status (first that applies): ``not converged`` (solver failure, non-finite values or residual above
``RESIDUAL_TOL_N``), ``collapsed`` (a joint inside the lower limit barrier, a cable stretched beyond
``COLLAPSE_CABLE_STRETCH`` × rest length, nodes merged, a bend plane flipped (|roll| > 150°: a leg passed
through its parallel partner), or the COM below ``COLLAPSE_COM_FRACTION`` of its undeformed height), ``tipped`` (a support reaction pulling down, the COM projection outside the support
polygon, or an end node other than the face nodes on or below the ground), ``joint below ground`` (a joint
below / on the ground), ``converged``.  Every check that fired is listed in ``flags``.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from ..model import ENERGY_TERMS, Model, build_model
from ..topology import DEFAULT_FACE, icosahedron, jumping_angle

__all__ = [
    "StaticsError", "EquilibriumSolver", "Equilibrium", "FormFindResult", "get_solver", "solve_equilibrium",
    "formfind", "jumping_angle", "face_nodes", "STATUSES", "DEFAULT_FACE",
]

STATUSES = ("converged", "joint below ground", "tipped", "collapsed", "not converged")  # increasing severity
BCS = ("support", "contact")

RESIDUAL_TOL_N = 1e-9  # stationarity residual accepted after the Newton polish (N)
CONSTRAINT_TOL_M = 1e-10  # constraint residual accepted (m)
STABILITY_REL_TOL = 1e-7  # min eig of the reduced Hessian must exceed this × max eig
COLLAPSE_BARRIER_MARGIN_DEG = 5.0  # a joint closer than this to joint_min is inside the lower barrier
COLLAPSE_CABLE_STRETCH = 2.0  # cable longer than this × rest length: absurd deformation
COLLAPSE_NODE_DISTANCE_M = 1e-3  # two end nodes closer than this: merged
COLLAPSE_COM_FRACTION = 0.2  # COM below this fraction of the undeformed COM height: collapsed
COLLAPSE_ROLL_DEG = 150.0  # |roll| beyond this: the bend plane flipped (leg through its partner)
GROUND_TOL_M = 1e-6  # (support bc) a non-support node below z = −GROUND_TOL_M penetrates the ground
CONTACT_FORCE_FRACTION = 1e-3  # (contact bc) a node carries load if F_N > this × robot weight
REACTION_TOL_N = 1e-6  # (support bc) a support reaction below −REACTION_TOL_N pulls the node down


class StaticsError(ValueError):
    """Bad input to the statics layer (names the argument, value and allowed values)."""


# ---------------------------------------------------------------------------------------------- geometry
def face_nodes(topology, face: Sequence[int]):
    """Validate ``face`` and return ``(a, b, c, f, (k_a, k_b))`` for an open face, ``(face, None)``-style
    ``(None, None, None, None, None)`` entries for a closed face.

    ``a, b``: face nodes of the jumping pair (leg ``k_a < k_b``); ``c``: third face node; ``f``: far end of
    leg ``k_a``.
    """
    face = _check_face(topology, face)
    pair = topology.jumping_pair(face)
    if pair is None:
        return None, None, None, None, None
    ka, kb = sorted(pair)
    la, lb = topology.legs[ka], topology.legs[kb]
    a = la[0] if la[0] in face else la[1]
    b = lb[0] if lb[0] in face else lb[1]
    c = [n for n in face if n not in (a, b)][0]
    f = la[1] if a == la[0] else la[0]
    return a, b, c, f, (ka, kb)


def _check_face(topology, face) -> tuple:
    try:
        fc = tuple(int(i) for i in face)
        if any(int(i) != i for i in face):
            raise ValueError
    except (TypeError, ValueError):
        raise StaticsError(f"face = {face!r} is not allowed: must be 3 node indices (0-based ints)") from None
    faces = {frozenset(f): f for f in topology.faces()}
    if len(fc) != 3 or len(set(fc)) != 3 or frozenset(fc) not in faces:
        opened = ", ".join(str(f) for f in topology.open_faces())
        raise StaticsError(f"face = {face!r} is not allowed: must be 3 distinct 0-based node indices forming a "
                           f"face of the convex hull; open faces (2-legged jumping mode): {opened}")
    return fc


def _cross2(u, v) -> float:
    return float(u[0] * v[1] - u[1] * v[0])


def _point_in_triangle(p, tri) -> tuple[bool, float]:
    """Is 2-D point ``p`` inside triangle ``tri`` (3, 2)?  Also the signed distance to the nearest edge
    (positive inside, m)."""
    tri = np.asarray(tri, float)
    area2 = _cross2(tri[1] - tri[0], tri[2] - tri[0])
    s = 1.0 if area2 > 0 else -1.0
    d = []
    for i in range(3):
        e0, e1 = tri[i], tri[(i + 1) % 3]
        edge = e1 - e0
        d.append(s * _cross2(edge, p - e0) / max(np.linalg.norm(edge), 1e-300))
    dmin = float(min(d))
    return dmin >= 0, dmin


def _polygon_margin(p, pts) -> float:
    """Signed distance (m) of 2-D point ``p`` to the boundary of the convex hull of ``pts`` (positive inside);
    −inf when fewer than 3 points or a degenerate hull."""
    pts = np.asarray(pts, float)
    if len(pts) < 3:
        return -math.inf
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(pts)
    except QhullError:
        return -math.inf
    # hull.equations: n·x + off <= 0 inside, n unit
    return float(-np.max(hull.equations[:, :2] @ p + hull.equations[:, 2]))


# ---------------------------------------------------------------------------------------------- results
@dataclass
class Equilibrium:
    """One static equilibrium (or the best point a failed solve reached; see ``status``)."""

    status: str
    flags: list
    message: str
    q: np.ndarray
    torque_Nm: np.ndarray
    joint_angles_deg: np.ndarray
    roll_angles_deg: np.ndarray | None
    joint_positions_m: np.ndarray
    joint_clearance_m: float
    com_m: np.ndarray
    com_height_m: float
    theta_deg: float | None
    cable_lengths_m: np.ndarray
    cable_rest_lengths_m: np.ndarray
    cable_tensions_N: np.ndarray
    cable_slack: np.ndarray
    energies_J: dict
    reactions_N: dict
    grounded_nodes: list
    certificate: dict
    solver: dict
    face: tuple
    bc: str
    fidelity: str
    mass_kg: float
    gravity_m_s2: float

    @property
    def ok(self) -> bool:
        """Status 'converged' (a valid equilibrium standing on its face)."""
        return self.status == "converged"

    @property
    def certified(self) -> bool:
        """Converged, stable (reduced Hessian positive definite) and prestressed (all cables taut)."""
        return self.ok and self.certificate["stable"] and self.certificate["prestressed"]

    @property
    def nodes(self) -> np.ndarray:
        return self.q.reshape(-1, 3)

    def to_dict(self) -> dict:
        """JSON-ready dict (lists and plain floats; node indices 0-based, ``*_labels`` 1-based)."""
        def arr(x):
            return None if x is None else np.asarray(x, float).tolist()

        return {
            "status": self.status, "flags": list(self.flags), "message": self.message,
            "face": list(self.face), "face_labels": [i + 1 for i in self.face], "bc": self.bc,
            "fidelity": self.fidelity, "torque_Nm": arr(self.torque_Nm),
            "joint_angles_deg": arr(self.joint_angles_deg), "roll_angles_deg": arr(self.roll_angles_deg),
            "joint_positions_m": arr(self.joint_positions_m), "joint_heights_m": arr(self.joint_positions_m[:, 2]),
            "joint_clearance_m": float(self.joint_clearance_m), "com_m": arr(self.com_m),
            "com_height_m": float(self.com_height_m), "theta_deg": self.theta_deg,
            "cable_lengths_m": arr(self.cable_lengths_m), "cable_rest_lengths_m": arr(self.cable_rest_lengths_m),
            "cable_tensions_N": arr(self.cable_tensions_N), "cable_slack": [bool(s) for s in self.cable_slack],
            "n_slack": int(np.sum(self.cable_slack)), "energies_J": {k: float(v) for k, v in self.energies_J.items()},
            "reactions_N": {str(k): float(v) for k, v in self.reactions_N.items()},
            "grounded_nodes": list(self.grounded_nodes), "grounded_node_labels": [i + 1 for i in self.grounded_nodes],
            "certificate": self.certificate, "mass_kg": self.mass_kg,
            "solver": {k: v for k, v in self.solver.items() if k != "pv"},
            "node_positions_m": self.nodes.tolist(),
        }


@dataclass
class FormFindResult:
    """Relaxed and compressed equilibria, the stored energy U and the report's jump-height estimate."""

    relaxed: Equilibrium
    compressed: Equilibrium | None
    jumping_legs: tuple | None
    U_J: float
    U_terms_J: dict
    motor_work_J: float
    h_estimate_m: float
    theta_deg: float | None

    @property
    def status(self) -> str:
        """The worse of the two states' statuses (severity order of :data:`STATUSES`)."""
        states = [self.relaxed] + ([self.compressed] if self.compressed is not None else [])
        return max((s.status for s in states), key=STATUSES.index)

    def summary(self) -> dict:
        """Scalar figures of merit (what a sweep records)."""
        r, c = self.relaxed, self.compressed
        jl = list(self.jumping_legs) if self.jumping_legs else []
        out = {
            "status": self.status, "status_relaxed": r.status,
            "status_compressed": c.status if c else None,
            "U_J": self.U_J, "h_estimate_m": self.h_estimate_m, "theta_deg": self.theta_deg,
            "theta_relaxed_deg": r.theta_deg, "motor_work_J": self.motor_work_J,
            "joint_clearance_relaxed_m": r.joint_clearance_m,
            "joint_clearance_compressed_m": c.joint_clearance_m if c else None,
            "com_height_relaxed_m": r.com_height_m, "com_height_compressed_m": c.com_height_m if c else None,
            "min_eig_relaxed": r.certificate["min_eigenvalue"],
            "min_eig_compressed": c.certificate["min_eigenvalue"] if c else None,
            "prestressed": r.certificate["prestressed"], "n_slack_compressed": int(c.cable_slack.sum()) if c else None,
            "mass_kg": r.mass_kg,
        }
        if jl:
            out["alpha_jump_relaxed_deg"] = float(np.mean(r.joint_angles_deg[jl]))
            out["alpha_jump_compressed_deg"] = float(np.mean(c.joint_angles_deg[jl])) if c else None
        for k in range(len(r.joint_angles_deg)):
            out[f"alpha{k + 1}_relaxed_deg"] = float(r.joint_angles_deg[k])
            if c is not None:
                out[f"alpha{k + 1}_compressed_deg"] = float(c.joint_angles_deg[k])
        for nm, v in self.U_terms_J.items():
            out[f"dE_{nm}_J"] = v
        return out

    def to_dict(self) -> dict:
        r, c = self.relaxed, self.compressed
        both = lambda f: {"relaxed": f(r), "compressed": f(c) if c is not None else None}  # noqa: E731
        return {
            "status": self.status,
            "joint_angles_deg": both(lambda s: s.joint_angles_deg.tolist()),
            "compression_angle_deg": both(lambda s: s.joint_angles_deg[list(self.jumping_legs)].tolist())
            if self.jumping_legs else None,
            "jumping_legs": list(self.jumping_legs) if self.jumping_legs else None,
            "jumping_leg_labels": [_leg_label(r, k) for k in self.jumping_legs] if self.jumping_legs else None,
            "com_height_m": both(lambda s: s.com_height_m),
            "theta_deg": self.theta_deg,
            "theta_relaxed_deg": r.theta_deg,
            "joint_clearance_m": both(lambda s: s.joint_clearance_m),
            "U_J": self.U_J, "U_terms_J": self.U_terms_J, "motor_work_J": self.motor_work_J,
            "h_estimate_m": self.h_estimate_m,
            "energies_J": both(lambda s: s.energies_J),
            "cable_lengths_m": both(lambda s: s.cable_lengths_m.tolist()),
            "cable_tensions_N": both(lambda s: s.cable_tensions_N.tolist()),
            "cable_slack": both(lambda s: [bool(x) for x in s.cable_slack]),
            "certificate": both(lambda s: s.certificate),
            "relaxed": r.to_dict(), "compressed": c.to_dict() if c is not None else None,
        }


def _leg_label(eq, k):
    """Report label of leg ``k`` (its two 1-based node numbers, e.g. '1-7')."""
    return f"{k + 1}-{k + 7}" if len(eq.joint_angles_deg) == 6 else f"leg {k + 1}"


# ---------------------------------------------------------------------------------------------- solver
class EquilibriumSolver:
    """Static equilibria of one model on one face with one boundary condition; built once, solved often.

    ``model`` must have been built with ``ground=True`` for ``bc="contact"`` and ``ground=False`` for
    ``bc="support"``.  Use :func:`get_solver` for a per-process cache.
    """

    def __init__(self, model: Model, face: Sequence[int] = DEFAULT_FACE, bc: str = "support",
                 ipopt_options: dict | None = None):
        if bc not in BCS:
            raise StaticsError(f"bc = {bc!r} is not allowed: choose 'support' (report's boundary condition) "
                               f"or 'contact' (model's penalty ground)")
        if (bc == "contact") != model.ground:
            raise StaticsError(f"bc = {bc!r} needs a model built with ground={bc == 'contact'} "
                               f"(got ground={model.ground})")
        self.model, self.bc = model, bc
        t = model.topology
        self.face = _check_face(t, face)
        self.a, self.b, self.c, self.f, self.pair = face_nodes(t, self.face)
        # nodes fixing the horizontal rigid motion: the jumping-pair face nodes, else the first two face nodes
        self._na = self.a if self.a is not None else self.face[0]
        self._nb = self.b if self.b is not None else self.face[1]
        self._ipopt_options = dict(ipopt_options or {})
        self._build()
        self._fallback = None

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
        # outputs
        self._out = ca.Function("statics_out", [q, p], [m.alpha], ["q", "p"], ["alpha"])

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

    # --------------------------------------------------------------------------------------------- solve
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
                    raise StaticsError(f"torque = {float(t[0])} N·m on face {self.face} is not allowed: it is a "
                                       f"closed face with no jumping pair; use torque 0 (relaxed state only), a "
                                       f"per-leg vector of {nu} torques, or an open face: "
                                       f"{self.model.topology.open_faces()}")
                out[list(self.pair)] = t[0]
            return out
        if t.size != nu:
            raise StaticsError(f"torque has {t.size} entries; allowed: a scalar (the jumping pair) or {nu} (one per leg)")
        return t

    def solve(self, pv, torque=None, q0=None, *, torque_limit: float | None = None,
              continuation: int = 4) -> Equilibrium:
        """Equilibrium for runtime parameters ``pv`` and ``torque`` (see :meth:`torque_vector`).

        ``q0``: initial guess (default: the reference configuration resting on the face).  The boundary
        values of the fixed horizontal coordinates are taken from ``q0``.  If IPOPT fails, the torque is
        ramped in ``continuation`` steps from 0, then the smooth cable law is tried.
        """
        m = self.model
        t0 = time.perf_counter()
        pv = np.asarray(pv, float).ravel()
        if pv.size != self.n_p:
            raise StaticsError(f"parameter vector has {pv.size} entries, expected {self.n_p}")
        tau = self.torque_vector(torque)
        if torque_limit is not None and np.any(np.abs(tau) > torque_limit * (1 + 1e-12)):
            raise StaticsError(f"torque = {tau.max():g} N·m is not allowed: |torque| must be <= "
                               f"motor_torque_limit_Nm = {torque_limit:g} N·m")
        qref = m.reference_configuration(pv, face=self.face)
        q0 = qref if q0 is None else np.asarray(q0, float).ravel()
        if q0.size != m.nq or not np.all(np.isfinite(q0)):
            raise StaticsError(f"q0 must be {m.nq} finite coordinates (m)")
        Xa, Xb = q0[3 * self._na:3 * self._na + 3], q0[3 * self._nb:3 * self._nb + 3]
        choice = 0 if abs(Xb[0] - Xa[0]) <= abs(Xb[1] - Xa[1]) else 1  # fix b's coordinate ⟂ to b − a
        n_c = self._kkt[choice]["n"]
        cval = np.zeros(n_c)
        cval[self.n_base:] = [Xa[0], Xa[1], Xb[choice]]
        pp = np.r_[pv, tau]

        attempts = []
        q_sol, lam, st = self._ipopt(choice, q0, pp, cval)
        attempts.append(("ipopt", st["return_status"], st["iter_count"]))
        fallback = None
        if not st["success"] and np.any(tau != 0) and continuation > 1:
            qc = q0
            okc = True
            for s in np.linspace(0, 1, continuation + 1)[1:]:
                qc, lam, st = self._ipopt(choice, qc, np.r_[pv, s * tau], cval)
                attempts.append((f"ipopt τ×{s:.2f}", st["return_status"], st["iter_count"]))
                okc = okc and st["success"]
            if okc:
                q_sol, fallback = qc, "torque continuation"
        if not st["success"] and m.cable_law == "exact":
            sm = self._smooth_solver()
            qs, _, st2 = sm._ipopt(choice, q0, pp, cval)
            attempts.append(("ipopt smooth law", st2["return_status"], st2["iter_count"]))
            if st2["success"]:
                q_sol, fallback = qs, "smooth cable law, polished with the exact law"
                lam = None
        self._last_statuses = [a[1] for a in attempts]
        q_sol, lam, pol = self._polish(choice, q_sol, lam, pp, cval)
        ipopt_ok = st["success"] or fallback is not None
        eq = self._evaluate(q_sol, lam, pv, tau, choice, qref, ipopt_ok, pol)
        eq.solver.update({"pv": pv.tolist(), "attempts": attempts, "fallback": fallback,
                          "time_s": time.perf_counter() - t0, "iterations": int(sum(a[2] for a in attempts))})
        return eq

    def stiffness_modes(self, eq: Equilibrium):
        """Eigenvalues (N/m, ascending) and mode shapes (columns, unit vectors in q-space) of the Hessian of
        the Lagrangian reduced to the tangent space of all constraints at ``eq`` (the certificate's matrix)."""
        choice = "xy".index(eq.solver["choice_fixed_b"])
        K = self._kkt[choice]
        lam = np.asarray(eq.solver["multipliers"], float)
        H, J, _, _ = (x.full() for x in K["HJ"](eq.q, lam, np.r_[eq.solver["pv"], eq.torque_Nm]))
        _, sv, Vt = np.linalg.svd(J)
        rank = int(np.sum(sv > 1e-10 * max(sv.max(), 1.0)))
        Z = Vt[rank:].T
        ev, W = np.linalg.eigh(0.5 * (Z.T @ H @ Z + (Z.T @ H @ Z).T))
        return ev, Z @ W

    def _ipopt(self, choice, q0, pp, cval):
        S = self._solvers[choice]
        r = S(x0=q0, p=pp, lbg=cval, ubg=cval)
        st = S.stats()
        q = r["x"].full().ravel()
        lam = r["lam_g"].full().ravel()
        ok = bool(st.get("success", False)) and np.all(np.isfinite(q))
        return q, lam, {"success": ok, "return_status": st.get("return_status", "?"),
                        "iter_count": int(st.get("iter_count", 0))}

    def _smooth_solver(self):
        if self._fallback is None:
            m = self.model
            ms = build_model(m.topology, m.fidelity, cable_law="smooth", ground=m.ground)
            self._fallback = EquilibriumSolver(ms, self.face, self.bc, self._ipopt_options)
        return self._fallback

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
            if not np.all(np.isfinite(dw)) or np.max(np.abs(dw[:nq])) > 1e-2:  # Newton only near the solution
                break
            q, lam = q + dw[:nq], lam + dw[nq:]
        q, lam, r_s, r_c = best if best is not None else (q, lam, math.inf, math.inf)
        return q, lam, {"iterations": it, "residual_N": r_s, "constraint_m": r_c}

    # --------------------------------------------------------------------------------------------- analyse
    def _evaluate(self, q, lam, pv, tau, choice, qref, ipopt_ok, pol) -> Equilibrium:
        m = self.model
        K = self._kkt[choice]
        vals = m.layout.unpack(pv)
        z0 = np.zeros(m.nq)
        flags = []
        finite = np.all(np.isfinite(q)) and np.all(np.isfinite(lam))
        alpha = m["joint_angles"](q, pv).full().ravel() if finite else np.full(m.nu, np.nan)
        roll = m["roll_angles"](q, pv).full().ravel() if m.fidelity == "jointed" else None
        joints = m["joint_positions"](q, pv).full().reshape(-1, 3)
        d, ten, taut = (x.full().ravel() for x in m["cables"](q, z0, pv))
        E = {k: float(v) for k, v in zip(list(ENERGY_TERMS) + ["total"],
                                         (x.full().item() for x in m["energy"](q, z0, pv)))}
        E["motor_potential"] = float(tau @ alpha)
        com, _, mass = m["com"](q, z0, pv)
        com, mass = com.full().ravel(), float(mass)
        ref_com_h = float(m["com"](qref, z0, pv)[0].full().ravel()[2])
        X = q.reshape(-1, 3)
        theta = jumping_angle(X, self.a, self.b, self.c, self.f) if self.pair is not None else None
        grav = float(vals["gravity"][0])
        weight = mass * grav
        # certificate
        cert = {"residual_N": pol["residual_N"], "constraint_m": pol["constraint_m"],
                "prestressed": bool(np.all(taut > 0.5)), "n_slack": int(np.sum(taut < 0.5)),
                "min_eigenvalue": math.nan, "max_eigenvalue": math.nan, "n_tangent_dof": 0, "stable": False,
                "constraints": K["names"]}
        if finite:
            H, J, _, _ = (x.full() for x in K["HJ"](q, lam, pv_tau(pv, tau)))
            _, sv, Vt = np.linalg.svd(J)
            rank = int(np.sum(sv > 1e-10 * max(sv.max(), 1.0)))
            Z = Vt[rank:].T
            Hr = Z.T @ H @ Z
            ev = np.linalg.eigvalsh(0.5 * (Hr + Hr.T))
            cert.update({"min_eigenvalue": float(ev[0]), "max_eigenvalue": float(ev[-1]),
                         "n_tangent_dof": int(Z.shape[1]),
                         "stable": bool(ev[0] > STABILITY_REL_TOL * max(abs(ev[-1]), 1e-300))})
        # reactions and grounded nodes
        reactions, grounded = {}, []
        if self.bc == "support" and finite:
            i0 = m.n_constraints
            for r, i in enumerate(self.face):
                reactions[i] = float(-lam[i0 + r])  # normal force on node i (N, > 0 pushes up)
            grounded = list(self.face)
        elif finite:
            fn, _ = m["contact"](q, z0, pv)
            fn = fn.full().ravel()
            thr = max(CONTACT_FORCE_FRACTION * weight, 1e-9)
            grounded = [i for i in range(m.n_end) if fn[i] > thr]
            reactions = {i: float(fn[i]) for i in range(m.n_nodes) if fn[i] > 0}
            jgr = [k for k in range(m.n_joint) if fn[m.n_end + k] > thr]
        clearance = float(np.min(joints[:, 2])) if joints.size else math.inf

        # status checks
        msg = []
        if not ipopt_ok:
            flags.append("solver failed")
            msg.append("IPOPT: " + ", ".join(sorted({str(a) for a in self._last_statuses})))
        if not finite:
            flags.append("non-finite values")
        if pol["residual_N"] > RESIDUAL_TOL_N or pol["constraint_m"] > CONSTRAINT_TOL_M:
            flags.append("residual too large")
            msg.append(f"KKT residual {pol['residual_N']:.2e} N, constraint {pol['constraint_m']:.2e} m")
        not_conv = bool(flags)
        n_before_collapse = len(flags)
        if finite:
            jmin = float(vals["joint_min"][0])
            if np.any(alpha < jmin + math.radians(COLLAPSE_BARRIER_MARGIN_DEG)):
                flags.append("joint at the lower limit barrier")
                msg.append(f"min joint angle {math.degrees(alpha.min()):.1f}° (limit {math.degrees(jmin):.1f}°)")
            l0 = vals["cable_rest_length"]
            if np.any(d > COLLAPSE_CABLE_STRETCH * l0):
                flags.append("cable absurdly stretched")
                msg.append(f"max cable stretch {np.max(d / l0):.2f} × rest length")
            Xe = X[:m.n_end]
            dd = np.linalg.norm(Xe[:, None] - Xe[None], axis=-1) + np.eye(m.n_end)
            if dd.min() < COLLAPSE_NODE_DISTANCE_M:
                flags.append("nodes merged")
            if roll is not None and np.any(np.abs(roll) > math.radians(COLLAPSE_ROLL_DEG)):
                k = int(np.argmax(np.abs(roll)))
                flags.append("bend plane flipped")
                msg.append(f"leg {k + 1} roll angle {math.degrees(roll[k]):.0f}° (the leg crossed its parallel "
                           f"partner: the model's roll reference is singular there)")
            if com[2] < COLLAPSE_COM_FRACTION * ref_com_h:
                flags.append("COM collapsed")
                msg.append(f"COM height {com[2]:.4f} m vs undeformed {ref_com_h:.4f} m")
        collapsed = len(flags) > n_before_collapse
        n_before_tip = len(flags)
        if finite:
            if self.bc == "support":
                if weight > 0 and any(v < -REACTION_TOL_N for v in reactions.values()):
                    flags.append("support reaction pulls down (a support node would lift off)")
                    msg.append("reactions " + ", ".join(f"n{i + 1}: {v:.3g} N" for i, v in reactions.items()))
                others = [i for i in range(m.n_end) if i not in self.face and X[i, 2] < -GROUND_TOL_M]
                if others:
                    flags.append("end node below ground")
                    msg.append("end nodes below ground: " + ", ".join(f"n{i + 1}" for i in others))
                if weight > 0:
                    inside, margin = _point_in_triangle(com[:2], X[list(self.face), :2])
                    if not inside:
                        flags.append("COM outside support polygon")
                        msg.append(f"COM {margin * 1e3:.1f} mm outside the support triangle")
            else:
                extra = sorted(set(grounded) - set(self.face))
                lifted = sorted(set(self.face) - set(grounded))
                if extra:
                    flags.append("extra end node on the ground")
                if lifted:
                    flags.append("face node lifted off the ground")
                if extra or lifted:
                    msg.append("grounded end nodes: " + ", ".join(f"n{i + 1}" for i in grounded)
                               + (f" (face nodes lifted: {', '.join(f'n{i + 1}' for i in lifted)})" if lifted else ""))
                if weight > 0 and _polygon_margin(com[:2], X[grounded, :2]) < 0:
                    flags.append("COM outside support polygon")
        tipped = len(flags) > n_before_tip
        n_before_joint = len(flags)
        if finite:
            if self.bc == "support" and clearance < -GROUND_TOL_M:
                flags.append("joint below ground")
                msg.append(f"joint clearance {clearance * 1e3:.2f} mm")
            if self.bc == "contact" and jgr:
                flags.append("joint below ground")
                msg.append("joints on the ground: " + ", ".join(f"leg {k + 1}" for k in jgr))
        jbelow = len(flags) > n_before_joint
        if finite and not cert["stable"]:
            flags.append("not certified: reduced Hessian not positive definite")
            msg.append(f"min eigenvalue {cert['min_eigenvalue']:.3g} N/m (max {cert['max_eigenvalue']:.3g})")
        if finite and not cert["prestressed"]:
            flags.append(f"{cert['n_slack']} slack cables")
        if not_conv:
            status = "not converged"
        elif collapsed:
            status = "collapsed"
        elif tipped:
            status = "tipped"
        elif jbelow:
            status = "joint below ground"
        else:
            status = "converged"
        return Equilibrium(
            status=status, flags=flags, message="; ".join(msg), q=q, torque_Nm=tau,
            joint_angles_deg=np.degrees(alpha), roll_angles_deg=None if roll is None else np.degrees(roll),
            joint_positions_m=joints, joint_clearance_m=clearance, com_m=com, com_height_m=float(com[2]),
            theta_deg=theta, cable_lengths_m=d, cable_rest_lengths_m=np.asarray(vals["cable_rest_length"]),
            cable_tensions_N=ten, cable_slack=taut < 0.5, energies_J=E, reactions_N=reactions,
            grounded_nodes=grounded, certificate=cert,
            solver={"polish": pol, "choice_fixed_b": "xy"[choice], "multipliers": lam.tolist(),
                    "constraint_names": list(K["names"])}, face=self.face, bc=self.bc,
            fidelity=m.fidelity, mass_kg=mass, gravity_m_s2=grav)


def pv_tau(pv, tau):
    return np.r_[np.asarray(pv, float).ravel(), np.asarray(tau, float).ravel()]


# ---------------------------------------------------------------------------------------------- caching
_LOCAL = threading.local()  # CasADi Function/solver instances are not shared across threads


def _cache() -> dict:
    if not hasattr(_LOCAL, "solvers"):
        _LOCAL.models, _LOCAL.solvers = {}, {}
    return _LOCAL.__dict__


def _cached_model(fidelity: str, cable_law: str, ground: bool) -> Model:
    c = _cache()["models"]
    key = (fidelity, cable_law, ground)
    if key not in c:
        c[key] = build_model(icosahedron(), fidelity, cable_law=cable_law, ground=ground)
    return c[key]


def _cached_solver(fidelity: str, cable_law: str, bc: str, face: tuple) -> EquilibriumSolver:
    c = _cache()["solvers"]
    key = (fidelity, cable_law, bc, face)
    if key not in c:
        c[key] = EquilibriumSolver(_cached_model(fidelity, cable_law, bc == "contact"), face, bc)
    return c[key]


def get_solver(fidelity: str = "jointed", bc: str = "support", face: Sequence[int] = DEFAULT_FACE,
               cable_law: str = "exact") -> EquilibriumSolver:
    """Cached solver for the icosahedron: the model and the NLP are built once per process and thread
    (forked worker processes inherit what the parent built)."""
    if bc not in BCS:
        raise StaticsError(f"bc = {bc!r} is not allowed: choose 'support' or 'contact'")
    if fidelity not in ("jointed", "lumped"):
        raise StaticsError(f"fidelity = {fidelity!r} is not allowed: choose 'jointed' or 'lumped'")
    if cable_law not in ("exact", "smooth"):
        raise StaticsError(f"cable_law = {cable_law!r} is not allowed: choose 'exact' or 'smooth'")
    face = _check_face(icosahedron(), face)
    return _cached_solver(fidelity, cable_law, bc, face)


# ---------------------------------------------------------------------------------------------- high level
def solve_equilibrium(params, torque=None, *, fidelity="jointed", bc="support", face=DEFAULT_FACE,
                      q0=None, overrides=None, solver: EquilibriumSolver | None = None) -> Equilibrium:
    """One equilibrium of the robot with :class:`~el_tensegrity.params.Params` ``params``."""
    S = solver or get_solver(fidelity, bc, face)
    pv = S.model.parameters(params, overrides=overrides)
    return S.solve(pv, torque, q0, torque_limit=params.motor_torque_limit_Nm)


def formfind(params, torque=None, *, fidelity="jointed", bc="support", face=DEFAULT_FACE, overrides=None,
             solver: EquilibriumSolver | None = None) -> FormFindResult:
    """Relaxed and compressed equilibria, U (eq 2.15–2.17) and h = U sin θ / (m g) (eq 2.19).

    ``torque``: on the jumping pair of ``face`` (default ``params.motor_torque_Nm``); 0 → relaxed only.
    """
    S = solver or get_solver(fidelity, bc, face)
    pv = S.model.parameters(params, overrides=overrides)
    tq = params.motor_torque_Nm if torque is None else torque
    tau = S.torque_vector(tq)
    relaxed = S.solve(pv, None)
    if not np.any(tau != 0):
        return FormFindResult(relaxed, None, S.pair, 0.0, {}, 0.0, 0.0, relaxed.theta_deg)
    warm = relaxed.status != "not converged" and np.all(np.isfinite(relaxed.q))
    compressed = S.solve(pv, tau, q0=relaxed.q if warm else None, torque_limit=params.motor_torque_limit_Nm)
    Er, Ec = relaxed.energies_J, compressed.energies_J
    terms = {k: Ec[k] - Er[k] for k in ENERGY_TERMS if k != "kinetic"}
    U = terms["torsion"] + terms["cable"]
    W = sum(terms.values())  # = −∫ τ dα along the quasi-static path
    theta = compressed.theta_deg
    mg = compressed.mass_kg * compressed.gravity_m_s2
    if theta is None or mg <= 0:
        h = math.nan
    else:
        h = U * math.sin(math.radians(theta)) / mg
    return FormFindResult(relaxed, compressed, S.pair, float(U), terms, float(W), float(h), theta)
