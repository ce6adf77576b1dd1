"""Status classification of an evaluated static equilibrium: the flags and the status rules.

Pure functions of :class:`StatusInputs` (plain numbers and arrays of one evaluated point — no model, no
solver), so every rule can be tested on a constructed state.  The status is the first that applies, in
increasing severity (:data:`STATUSES` lists them from best to worst):

1. ``not converged`` — the solver failed, a value is not finite, or the KKT residual is above
   :data:`RESIDUAL_TOL_N` (or the constraint residual above :data:`CONSTRAINT_TOL_M`);
2. ``collapsed`` — a joint within :data:`COLLAPSE_BARRIER_MARGIN_DEG` of its lower limit (inside the
   barrier), a cable longer than :data:`COLLAPSE_CABLE_STRETCH` × its rest length, two end nodes closer
   than :data:`COLLAPSE_NODE_DISTANCE_M`, a bend plane flipped (``|roll|`` > :data:`COLLAPSE_ROLL_DEG`: the leg
   passed through its parallel partner), or the COM below :data:`COLLAPSE_COM_FRACTION` of its undeformed
   height;
3. ``tipped`` — support bc: a support reaction pulling down, an end node other than the face's below the
   ground, the COM outside the support triangle; contact bc: the grounded end nodes are not the face's,
   or the COM is outside their convex hull;
4. ``joint below ground`` — support bc: the lowest joint below the plane; contact bc: a joint carries load;
5. ``converged``.

Every check that fired is listed in ``flags`` (the certificate's ``not stable`` / slack cables too, which do
not change the status), and ``message`` gives the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

__all__ = ["STATUSES", "INVALID_STATUSES", "StatusInputs", "Classification", "classify", "convergence_flags",
           "collapse_flags", "tipping_flags", "ground_flags", "certificate_flags", "RESIDUAL_TOL_N",
           "CONSTRAINT_TOL_M", "COLLAPSE_BARRIER_MARGIN_DEG", "COLLAPSE_CABLE_STRETCH", "COLLAPSE_NODE_DISTANCE_M",
           "COLLAPSE_COM_FRACTION", "COLLAPSE_ROLL_DEG", "GROUND_TOL_M", "CONTACT_FORCE_FRACTION", "REACTION_TOL_N"]

#: Form-finding statuses, in increasing severity.
STATUSES = ("converged", "joint below ground", "tipped", "collapsed", "not converged")
#: Statuses of a failed solve: a form-finding result with one of these reports no U, h or motor work.
INVALID_STATUSES = ("collapsed", "not converged")

RESIDUAL_TOL_N = 1e-9  #: stationarity residual accepted after the Newton polish (N)
CONSTRAINT_TOL_M = 1e-10  #: constraint residual accepted (m)
COLLAPSE_BARRIER_MARGIN_DEG = 5.0  #: a joint closer than this to joint_min is inside the lower barrier
COLLAPSE_CABLE_STRETCH = 2.0  #: cable longer than this × rest length: absurd deformation
COLLAPSE_NODE_DISTANCE_M = 1e-3  #: two end nodes closer than this: merged
COLLAPSE_COM_FRACTION = 0.2  #: COM below this fraction of the undeformed COM height: collapsed
COLLAPSE_ROLL_DEG = 150.0  #: ``|roll|`` beyond this: the bend plane flipped (leg through its partner)
GROUND_TOL_M = 1e-6  #: (support bc) a non-support node below z = −GROUND_TOL_M penetrates the ground
CONTACT_FORCE_FRACTION = 1e-3  #: (contact bc) a node carries load if F_N > this × robot weight
REACTION_TOL_N = 1e-6  #: (support bc) a support reaction below −REACTION_TOL_N pulls the node down


@dataclass(frozen=True)
class StatusInputs:
    """What the status rules look at, for one evaluated point (SI units, 0-based indices)."""

    bc: str  #: "support" or "contact"
    face: tuple  #: the 3 face node indices
    solver_ok: bool  #: IPOPT (or one of its fallbacks) reported success
    finite: bool  #: coordinates and multipliers finite
    residual_N: float  #: KKT stationarity residual of the polished point
    constraint_m: float  #: constraint residual of the polished point
    end_nodes_m: np.ndarray  #: (n_end, 3) end-node positions
    joint_angles_rad: np.ndarray  #: interior joint angles α
    joint_min_rad: float  #: lower joint limit α_min
    cable_lengths_m: np.ndarray
    cable_rest_lengths_m: np.ndarray
    com_m: np.ndarray
    reference_com_height_m: float  #: COM height of the undeformed structure on the face
    weight_N: float  #: m g
    joint_clearance_m: float  #: lowest joint height (inf without legs)
    reactions_N: dict = field(default_factory=dict)  #: node → normal force (N, > 0 pushes up)
    grounded_nodes: tuple = ()  #: end nodes carrying load (contact bc) / the face (support bc)
    grounded_joints: tuple = ()  #: legs whose joint node carries load (contact bc)
    roll_angles_rad: np.ndarray | None = None  #: bend-plane roll angles (jointed fidelity)
    stable: bool = True  #: the certificate's verdict
    min_eigenvalue: float = math.nan
    max_eigenvalue: float = math.nan
    prestressed: bool = True
    n_slack: int = 0
    solver_statuses: tuple = ()  #: IPOPT return statuses of every attempt (for the message)
    node_labels: tuple = ()  #: short node labels for messages (default: 1-based numbers)
    leg_labels: tuple = ()  #: leg labels for messages (default: "leg 1", ...)

    def node(self, i: int) -> str:
        lbl = self.node_labels[i] if i < len(self.node_labels) else str(i + 1)
        return f"n{lbl}" if lbl.isdigit() else lbl

    def leg(self, k: int) -> str:
        return f"leg {self.leg_labels[k] if k < len(self.leg_labels) else k + 1}"


class Classification(NamedTuple):
    status: str
    flags: list
    message: str


Rule = list  # list of (flag, message or None)


def convergence_flags(s: StatusInputs) -> Rule:
    """``not converged``: solver failure, non-finite values, residuals above tolerance."""
    out = []
    if not s.solver_ok:
        out.append(("solver failed", "IPOPT: " + ", ".join(sorted({str(a) for a in s.solver_statuses}))))
    if not s.finite:
        out.append(("non-finite values", None))
    if s.residual_N > RESIDUAL_TOL_N or s.constraint_m > CONSTRAINT_TOL_M:
        out.append(("residual too large", f"KKT residual {s.residual_N:.2e} N, constraint {s.constraint_m:.2e} m"))
    return out


def collapse_flags(s: StatusInputs) -> Rule:
    """``collapsed``: joint in the lower barrier, absurd cable stretch, merged nodes, flipped bend plane,
    COM sunk below :data:`COLLAPSE_COM_FRACTION` of its undeformed height."""
    out = []
    alpha = np.asarray(s.joint_angles_rad, float)
    if alpha.size and np.any(alpha < s.joint_min_rad + math.radians(COLLAPSE_BARRIER_MARGIN_DEG)):
        out.append(("joint at the lower limit barrier",
                    f"min joint angle {math.degrees(alpha.min()):.1f}° (limit {math.degrees(s.joint_min_rad):.1f}°)"))
    d, l0 = np.asarray(s.cable_lengths_m, float), np.asarray(s.cable_rest_lengths_m, float)
    if d.size and np.any(d > COLLAPSE_CABLE_STRETCH * l0):
        out.append(("cable absurdly stretched", f"max cable stretch {np.max(d / l0):.2f} × rest length"))
    X = np.asarray(s.end_nodes_m, float)
    dd = np.linalg.norm(X[:, None] - X[None], axis=-1) + np.eye(len(X))
    if dd.min() < COLLAPSE_NODE_DISTANCE_M:
        out.append(("nodes merged", None))
    roll = s.roll_angles_rad
    if roll is not None and len(roll) and np.any(np.abs(roll) > math.radians(COLLAPSE_ROLL_DEG)):
        k = int(np.argmax(np.abs(roll)))
        out.append(("bend plane flipped", f"{s.leg(k)} roll angle {math.degrees(roll[k]):.0f}° (the leg crossed its "
                                          f"parallel partner: the model's roll reference is singular there)"))
    if s.com_m[2] < COLLAPSE_COM_FRACTION * s.reference_com_height_m:
        out.append(("COM collapsed", f"COM height {s.com_m[2]:.4f} m vs undeformed {s.reference_com_height_m:.4f} m"))
    return out


def tipping_flags(s: StatusInputs) -> Rule:
    """``tipped``: the structure does not stand on its face (see the module docstring)."""
    out = []
    X = np.asarray(s.end_nodes_m, float)
    face = list(s.face)
    if s.bc == "support":
        if s.weight_N > 0 and any(v < -REACTION_TOL_N for v in s.reactions_N.values()):
            out.append(("support reaction pulls down (a support node would lift off)",
                        "reactions " + ", ".join(f"{s.node(i)}: {v:.3g} N" for i, v in s.reactions_N.items())))
        others = [i for i in range(len(X)) if i not in face and X[i, 2] < -GROUND_TOL_M]
        if others:
            out.append(("end node below ground", "end nodes below ground: " + ", ".join(s.node(i) for i in others)))
        if s.weight_N > 0:
            inside, margin = point_in_triangle(s.com_m[:2], X[face, :2])
            if not inside:
                out.append(("COM outside support polygon", f"COM {margin * 1e3:.1f} mm outside the support triangle"))
    else:
        grounded = list(s.grounded_nodes)
        extra = sorted(set(grounded) - set(face))
        lifted = sorted(set(face) - set(grounded))
        if extra:
            out.append(("extra end node on the ground", None))
        if lifted:
            out.append(("face node lifted off the ground", None))
        if extra or lifted:
            out.append((None, "grounded end nodes: " + ", ".join(s.node(i) for i in grounded)
                        + (f" (face nodes lifted: {', '.join(s.node(i) for i in lifted)})" if lifted else "")))
        if s.weight_N > 0 and polygon_margin(s.com_m[:2], X[grounded, :2] if grounded else np.zeros((0, 2))) < 0:
            out.append(("COM outside support polygon", None))
    return out


def ground_flags(s: StatusInputs) -> Rule:
    """``joint below ground``: a joint below the support plane / carrying ground load."""
    if s.bc == "support" and s.joint_clearance_m < -GROUND_TOL_M:
        return [("joint below ground", f"joint clearance {s.joint_clearance_m * 1e3:.2f} mm")]
    if s.bc == "contact" and s.grounded_joints:
        return [("joint below ground", "joints on the ground: " + ", ".join(s.leg(k) for k in s.grounded_joints))]
    return []


def certificate_flags(s: StatusInputs) -> Rule:
    """The certificate's failures (flags only; the status is unchanged)."""
    out = []
    if not s.stable:
        out.append(("not certified: reduced Hessian not positive definite",
                    f"min eigenvalue {s.min_eigenvalue:.3g} N/m (max {s.max_eigenvalue:.3g})"))
    if not s.prestressed:
        out.append((f"{s.n_slack} slack cables", None))
    return out


def classify(s: StatusInputs) -> Classification:
    """The status, every flag that fired and the message with the numbers (rules in severity order; the
    physical checks run only on finite points)."""
    groups = [("not converged", convergence_flags(s))]
    if s.finite:
        groups += [("collapsed", collapse_flags(s)), ("tipped", tipping_flags(s)),
                   ("joint below ground", ground_flags(s)), (None, certificate_flags(s))]
    status = "converged"
    flags, msg = [], []
    for st, rule in groups:
        if st is not None and status == "converged" and any(f is not None for f, _ in rule):
            status = st
        flags += [f for f, _ in rule if f is not None]
        msg += [m for _, m in rule if m is not None]
    return Classification(status, flags, "; ".join(msg))


# ---------------------------------------------------------------------------------------------- geometry
def _cross2(u, v) -> float:
    return float(u[0] * v[1] - u[1] * v[0])


def point_in_triangle(p, tri) -> tuple[bool, float]:
    """Is 2-D point ``p`` inside triangle ``tri`` (3, 2)?  Also the signed distance to the nearest edge
    (positive inside, m)."""
    tri = np.asarray(tri, float)
    p = np.asarray(p, float)
    area2 = _cross2(tri[1] - tri[0], tri[2] - tri[0])
    s = 1.0 if area2 > 0 else -1.0
    d = []
    for i in range(3):
        e0, e1 = tri[i], tri[(i + 1) % 3]
        edge = e1 - e0
        d.append(s * _cross2(edge, p - e0) / max(np.linalg.norm(edge), 1e-300))
    dmin = float(min(d))
    return dmin >= 0, dmin


def polygon_margin(p, pts) -> float:
    """Signed distance (m) of 2-D point ``p`` to the boundary of the convex hull of ``pts`` (positive
    inside); −inf when fewer than 3 points or a degenerate hull."""
    pts = np.asarray(pts, float)
    if len(pts) < 3:
        return -math.inf
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(pts)
    except QhullError:
        return -math.inf
    # hull.equations: n·x + off <= 0 inside, n unit
    return float(-np.max(hull.equations[:, :2] @ np.asarray(p, float) + hull.equations[:, 2]))
