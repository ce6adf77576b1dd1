"""Results of the statics layer: one equilibrium (:class:`Equilibrium`) and a form finding
(:class:`FormFindResult`: relaxed and compressed states, U, h)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .status import INVALID_STATUSES, STATUSES

__all__ = ["Equilibrium", "FormFindResult"]


@dataclass
class Equilibrium:
    """One static equilibrium (or the best point a failed solve reached; see ``status``).

    Lengths in m, angles in degrees (interior joint angles, 180° = straight), forces in N, energies in J;
    node indices 0-based; ``leg_labels``/``node_labels`` are the topology's labels shown to users.
    """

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
    leg_labels: tuple = ()
    node_labels: tuple = ()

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

    def leg_label(self, k: int) -> str:
        """Label of leg ``k`` (the topology's, e.g. '1-7' for the icosahedron's first leg)."""
        return self.leg_labels[k] if k < len(self.leg_labels) else f"leg {k + 1}"

    def to_dict(self) -> dict:
        """JSON-ready dict (lists and plain floats; node indices 0-based, ``face_labels`` and
        ``grounded_node_labels`` the 1-based node numbers, ``leg_labels`` the topology's leg labels)."""
        def arr(x):
            return None if x is None else np.asarray(x, float).tolist()

        return {
            "status": self.status, "flags": list(self.flags), "message": self.message,
            "face": list(self.face), "face_labels": [i + 1 for i in self.face], "bc": self.bc,
            "fidelity": self.fidelity, "torque_Nm": arr(self.torque_Nm), "leg_labels": list(self.leg_labels),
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
            "solver": {k: v for k, v in self.solver.items() if k != "p"},
            "node_positions_m": self.nodes.tolist(),
        }


@dataclass
class FormFindResult:
    """Relaxed and compressed equilibria, the stored energy U and the report's jump-height estimate.

    ``U_J``, ``motor_work_J`` and ``h_estimate_m`` are NaN when the result is not :attr:`valid` (a state
    collapsed or did not converge: its energies describe no design); ``U_terms_J`` always holds the energy
    differences of the two computed states.
    """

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

    @property
    def valid(self) -> bool:
        """False when a state is ``collapsed`` or ``not converged``: U, h and the motor work are then not
        reported (NaN here, None in :meth:`summary` and :meth:`to_dict`)."""
        return self.status not in INVALID_STATUSES

    @property
    def leg_labels(self) -> tuple:
        return tuple(self.relaxed.leg_labels)

    def _figure(self, v):
        """A derived performance figure: None when the result is not valid (or the value not finite)."""
        return float(v) if self.valid and v is not None and math.isfinite(v) else None

    def summary(self) -> dict:
        """Scalar figures of merit (what a sweep records); ``U_J``, ``h_estimate_m`` and ``motor_work_J``
        are None unless ``valid``."""
        r, c = self.relaxed, self.compressed
        jl = list(self.jumping_legs) if self.jumping_legs else []
        out = {
            "status": self.status, "status_relaxed": r.status,
            "status_compressed": c.status if c else None, "valid": self.valid,
            "U_J": self._figure(self.U_J), "h_estimate_m": self._figure(self.h_estimate_m),
            "theta_deg": self.theta_deg,
            "theta_relaxed_deg": r.theta_deg, "motor_work_J": self._figure(self.motor_work_J),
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
        jl = list(self.jumping_legs) if self.jumping_legs else None
        return {
            "status": self.status, "valid": self.valid,
            "leg_labels": list(self.leg_labels),
            "joint_angles_deg": both(lambda s: s.joint_angles_deg.tolist()),
            "compression_angle_deg": both(lambda s: s.joint_angles_deg[jl].tolist()) if jl else None,
            "jumping_legs": jl,
            "jumping_leg_labels": [r.leg_label(k) for k in jl] if jl else None,
            "com_height_m": both(lambda s: s.com_height_m),
            "theta_deg": self.theta_deg,
            "theta_relaxed_deg": r.theta_deg,
            "joint_clearance_m": both(lambda s: s.joint_clearance_m),
            "U_J": self._figure(self.U_J), "U_terms_J": self.U_terms_J, "motor_work_J": self._figure(self.motor_work_J),
            "h_estimate_m": self._figure(self.h_estimate_m),
            "energies_J": both(lambda s: s.energies_J),
            "cable_lengths_m": both(lambda s: s.cable_lengths_m.tolist()),
            "cable_tensions_N": both(lambda s: s.cable_tensions_N.tolist()),
            "cable_slack": both(lambda s: [bool(x) for x in s.cable_slack]),
            "certificate": both(lambda s: s.certificate),
            "relaxed": r.to_dict(), "compressed": c.to_dict() if c is not None else None,
        }
