r"""Labelled constraint groups: every row of an NLP's ``g`` belongs to one named group, so that an
infeasibility report says *which* physical requirement failed, and by how much.

The groups an OCP of this package builds (:class:`~el_tensegrity.ocp.problem.JumpOCP`; rows are evaluated at
every integrator output sample, not only at the knots):

======================  ==================================================================  ==============
group                   rows                                                                unit of excess
======================  ==================================================================  ==============
``joint_angle_limits``  ``α_min − tol ≤ α ≤ α_max + tol`` for every leg and sample          rad
``joint_clearance``     lowest joint height ≥ the clearance bound while in stance           m
``no_slip``             (optional) ``F_n (|v_T|² − v_max²) ≤ 0`` for every node and sample  (normalised)
``airborne``            lowest node height at the end of the push-off ≥ ε (the ballistic    m
                        apex of that state is then the apex)
``continuity``          multiple shooting: stage end state = next stage's start state       (scaled state)
======================  ==================================================================  ==============

The torque bounds (``0 ≤ τ ≤ τ_max`` / ``|τ| ≤ τ_max``) are bounds on the decision variables (exact for a
piecewise-linear profile) and reported as the group ``torque_bounds``.  The DC gear-motor envelope has no rows:
it is written into the dynamics (:mod:`~el_tensegrity.ocp.actuators`), so it holds at every integrator step by
construction; the verification checks it on the dense re-simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ConstraintGroup", "ConstraintSet", "violation_report", "GROUP_DOCS"]

GROUP_DOCS = {
    "joint_angle_limits": "every joint angle within its limits (plus the barrier tolerance)",
    "joint_clearance": "lowest joint height >= the clearance bound during stance",
    "no_slip": "stance nodes do not slip",
    "airborne": "every node off the ground at the end of the push-off",
    "continuity": "multiple shooting: stage end state = next stage's start state",
    "torque_bounds": "actuator torque bounds on every knot",
}


@dataclass(frozen=True)
class ConstraintGroup:
    """Rows ``[start, stop)`` of ``g`` with bounds ``lb ≤ g ≤ ub``; ``scale`` converts the rows' values to
    ``unit`` for reports."""

    name: str
    start: int
    stop: int
    lb: np.ndarray
    ub: np.ndarray
    unit: str = ""
    scale: float = 1.0
    doc: str = ""

    @property
    def size(self) -> int:
        return self.stop - self.start


class ConstraintSet:
    """Builder of ``g``: ``add(name, expr, lb, ub)`` appends rows; ``rows()`` the expressions in order."""

    def __init__(self):
        self.groups: list[ConstraintGroup] = []
        self._exprs: list = []
        self._n = 0

    def add(self, name: str, expr, lb, ub, unit: str = "", scale: float = 1.0) -> None:
        import casadi as ca

        e = ca.vec(expr)
        n = e.numel()
        if n == 0:
            return
        lb = np.broadcast_to(np.asarray(lb, float), (n,)).copy()
        ub = np.broadcast_to(np.asarray(ub, float), (n,)).copy()
        # one group per name: rows added later under the same name join it when contiguous
        if self.groups and self.groups[-1].name == name:
            g = self.groups.pop()
            self.groups.append(ConstraintGroup(name, g.start, self._n + n, np.r_[g.lb, lb], np.r_[g.ub, ub], unit,
                                               scale, g.doc))
        else:
            self.groups.append(ConstraintGroup(name, self._n, self._n + n, lb, ub, unit, scale,
                                               GROUP_DOCS.get(name, "")))
        self._exprs.append(e)
        self._n += n

    @property
    def size(self) -> int:
        return self._n

    def expression(self):
        import casadi as ca

        return ca.vertcat(*self._exprs) if self._exprs else ca.MX(0, 1)

    @property
    def lb(self) -> np.ndarray:
        return np.concatenate([g.lb for g in self.groups]) if self.groups else np.zeros(0)

    @property
    def ub(self) -> np.ndarray:
        return np.concatenate([g.ub for g in self.groups]) if self.groups else np.zeros(0)

    def merged(self) -> list[ConstraintGroup]:
        """Groups merged by name (a name may appear in several stages), in first-appearance order."""
        by = {}
        for g in self.groups:
            by.setdefault(g.name, []).append(g)
        return [_Merged(name, gs) for name, gs in by.items()]


class _Merged:
    """A group spread over several row ranges (one per stage)."""

    def __init__(self, name, parts):
        self.name, self.parts = name, parts
        self.unit, self.scale, self.doc = parts[0].unit, parts[0].scale, parts[0].doc

    @property
    def size(self) -> int:
        return sum(p.size for p in self.parts)

    def values(self, g):
        return np.concatenate([g[p.start:p.stop] for p in self.parts])

    @property
    def lb(self):
        return np.concatenate([p.lb for p in self.parts])

    @property
    def ub(self):
        return np.concatenate([p.ub for p in self.parts])


def violation_report(groups, g, tol: float = 1e-6, bounds: dict | None = None) -> dict:
    """Per group: the largest violation of its bounds at ``g`` (in the group's unit), the number of rows
    violated by more than ``tol`` and whether the group holds; ``bounds`` adds ``torque_bounds`` (a value
    already computed in N·m).  The failing group names are listed under ``"failed"``."""
    g = np.asarray(g, float).ravel()
    out = {}
    for grp in groups:
        vals = grp.values(g) if hasattr(grp, "values") else g[grp.start:grp.stop]
        exc = np.maximum(grp.lb - vals, vals - grp.ub)
        exc = np.where(np.isfinite(exc), exc, 0.0)
        worst = float(max(exc.max(initial=0.0), 0.0))
        out[grp.name] = {"max_violation": worst * grp.scale, "unit": grp.unit, "rows": int(grp.size),
                         "violated_rows": int(np.sum(exc > tol)), "holds": bool(worst <= tol),
                         "description": grp.doc}
    if bounds is not None:
        for name, v in bounds.items():
            out[name] = {"max_violation": float(v), "unit": "N·m", "rows": None, "violated_rows": None,
                         "holds": bool(v <= tol), "description": GROUP_DOCS.get(name, "")}
    out_failed = [k for k, v in out.items() if not v["holds"]]
    return {"groups": out, "failed": out_failed}
