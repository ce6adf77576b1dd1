r"""Form finding (report chapter 2): the relaxed and compressed equilibria, the stored energy U and the
jump-height estimate h, for the icosahedron or any user topology / model.

Stored energy and the jump estimate
-----------------------------------
``U = E_comp − E_relax`` of the elastic terms (eq 2.15).  With a consistent sign (energy stored by the
motor counts positive; the report's eq 2.17 has the cable term flipped):

    U = [E_torsion(comp) − E_torsion(relax)] + [E_cable(comp) − E_cable(relax)]      (eq 2.16 + 2.17)

and ``h = U sin θ / (m g)`` (eq 2.19, θ of the compressed state; NaN on a face without a jumping pair).
The other changes (gravity, joint-limit barrier, roll springs, ground) are reported beside it; their sum
with U is the motor work ``W = −∫ τ dα`` along a quasi-static path (tested).  A result whose relaxed or
compressed state is ``collapsed`` or ``not converged`` is not :attr:`~.results.FormFindResult.valid`: its
U, W and h are NaN (None in the summary) — the energies of a collapsed structure describe no design.

Which structure
---------------
``model=`` a model you built, or ``topology=`` a :class:`~el_tensegrity.topology.Topology` (the model is
built and cached by content), or neither (the icosahedron); ``face=None`` is the topology's rest face.
``solver=`` an :class:`~.solver.EquilibriumSolver` overrides all three.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import ENERGY_TERMS
from .cache import get_solver
from .results import Equilibrium, FormFindResult
from .solver import EquilibriumSolver

__all__ = ["solve_equilibrium", "formfind", "stored_energy"]


def _solver(solver, fidelity, bc, face, model, topology) -> EquilibriumSolver:
    if solver is not None:
        return solver
    return get_solver(fidelity, bc, face, model=model, topology=topology)


def solve_equilibrium(params, torque=None, *, fidelity=None, bc="support", face=None, q0=None, overrides=None,
                      model=None, topology=None, solver: EquilibriumSolver | None = None) -> Equilibrium:
    """One equilibrium with :class:`~el_tensegrity.params.Params` ``params`` and ``torque`` (N·m: a scalar
    on the face's jumping pair, or one per leg; default none)."""
    S = _solver(solver, fidelity, bc, face, model, topology)
    p = S.model.parameters(params, overrides=overrides)
    return S.solve(p, torque, q0, torque_limit=params.motor_torque_limit_Nm)


def stored_energy(relaxed: Equilibrium, compressed: Equilibrium) -> tuple[float, dict, float, float]:
    """``(U, ΔE per term, W, h)`` between two states (eq 2.15–2.17, 2.19); see the module docstring."""
    Er, Ec = relaxed.energies_J, compressed.energies_J
    terms = {k: Ec[k] - Er[k] for k in ENERGY_TERMS if k != "kinetic"}
    U = terms["torsion"] + terms["cable"]
    W = sum(terms.values())  # = −∫ τ dα along the quasi-static path
    theta = compressed.theta_deg
    mg = compressed.mass_kg * compressed.gravity_m_s2
    h = math.nan if theta is None or mg <= 0 else U * math.sin(math.radians(theta)) / mg
    return float(U), terms, float(W), float(h)


def formfind(params, torque=None, *, fidelity=None, bc="support", face=None, overrides=None, model=None,
             topology=None, solver: EquilibriumSolver | None = None) -> FormFindResult:
    """Relaxed and compressed equilibria, U (eq 2.15–2.17) and h = U sin θ / (m g) (eq 2.19).

    ``torque``: a scalar on the jumping pair of ``face`` (default ``params.motor_torque_Nm``) or one per
    leg; 0 → relaxed state only.  ``fidelity``: ``"jointed"`` (default) or ``"lumped"``; with ``model=``
    it is the model's.  ``bc``: ``"support"`` or ``"contact"``.
    """
    S = _solver(solver, fidelity, bc, face, model, topology)
    p = S.model.parameters(params, overrides=overrides)
    tau = S.torque_vector(params.motor_torque_Nm if torque is None else torque)
    relaxed = S.solve(p, None)
    if not np.any(tau != 0):
        res = FormFindResult(relaxed, None, S.pair, 0.0, {}, 0.0, 0.0, relaxed.theta_deg)
    else:
        warm = relaxed.status != "not converged" and np.all(np.isfinite(relaxed.q))
        compressed = S.solve(p, tau, q0=relaxed.q if warm else None, torque_limit=params.motor_torque_limit_Nm)
        U, terms, W, h = stored_energy(relaxed, compressed)
        res = FormFindResult(relaxed, compressed, S.pair, U, terms, W, h, compressed.theta_deg)
    if not res.valid:  # a collapsed / failed state: no performance figures
        res.U_J = res.motor_work_J = res.h_estimate_m = math.nan
    return res
