r"""The baseline every optimum is compared with and warm-started from: the best ramp-and-release.

Whole jump: the torque of the jumping pair ramps linearly 0 → τ over the wind-up ``T_w`` and is released
(to zero) at ``T_w``; the push-off torque is zero.  The best one over a grid of ramp times
``T_w ∈ [T_min, T_max]`` and torques ``τ ≤ τ_max`` that satisfies every constraint group of the problem
(the envelope included: a ramp that is too fast violates the motor's torque–speed line) is the baseline.
The grid is evaluated in one call of the NLP's ``fg`` Function mapped over threads (one integration per
point, no sensitivities).

Release phase: the baseline is the plain release (zero push-off torque) of the compressed state.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ramp_and_release_grid", "best_ramp_and_release", "DEFAULT_RAMP_TIMES", "DEFAULT_TORQUE_FRACTIONS"]

#: Ramp times (s) of the baseline grid (clipped to the problem's wind-up bounds).
DEFAULT_RAMP_TIMES = (0.1, 0.25, 0.5, 1.0, 2.0)
#: Torques of the baseline grid, as fractions of τ_max.
DEFAULT_TORQUE_FRACTIONS = (0.75, 1.0)


def ramp_and_release_grid(ocp, ramp_times=DEFAULT_RAMP_TIMES, torque_fractions=DEFAULT_TORQUE_FRACTIONS):
    """``(points, Z)``: the grid ``[(T_w, τ), ...]`` and their decision vectors (n_z × n)."""
    if ocp.phase == "release":
        return [(0.0, 0.0)], ocp.ramp_and_release(0.0)[:, None]
    Ts = sorted({float(np.clip(T, ocp.T_min, ocp.T_max)) for T in ramp_times})
    pts = [(T, f * ocp.tau_max) for T in Ts for f in torque_fractions]
    return pts, np.column_stack([ocp.ramp_and_release(T, tau) for T, tau in pts])


def best_ramp_and_release(transcription, ramp_times=DEFAULT_RAMP_TIMES, torque_fractions=DEFAULT_TORQUE_FRACTIONS,
                          threads: int = 2, constraint_tol: float = 1e-5) -> dict:
    """Evaluate the grid (see the module docstring); returns ``{"z", "objective", "ramp_s", "torque_Nm",
    "feasible", "constraints", "grid": [...]}`` for the best feasible point (the best infeasible one, with
    ``feasible`` False, if none is)."""
    ocp, nlp = transcription.ocp, transcription.nlp
    pts, Z = ramp_and_release_grid(ocp, ramp_times, torque_fractions)
    n = Z.shape[1]
    F = nlp.fg.map(n, "thread", max(1, min(int(threads), n))) if n > 1 else nlp.fg
    X = np.vstack([transcription.initial_guess(Z[:, j])[None, :] for j in range(n)]).T \
        if transcription.kind != "single" else Z
    FG = np.asarray(F(X, ocp.par)).reshape(-1, n)
    rows = []
    for j, (T, tau) in enumerate(pts):
        rep = nlp.report(FG[1:, j], constraint_tol)
        rows.append({"ramp_s": T, "torque_Nm": tau, "objective": float(-FG[0, j]), "feasible": not rep["failed"],
                     "failed": rep["failed"]})
    ok = [j for j, r in enumerate(rows) if r["feasible"]]
    pool = ok or list(range(n))
    b = max(pool, key=lambda j: rows[j]["objective"])
    return {"z": Z[:, b].copy(), "objective": rows[b]["objective"], "ramp_s": rows[b]["ramp_s"],
            "torque_Nm": rows[b]["torque_Nm"], "feasible": rows[b]["feasible"],
            "constraints": nlp.report(FG[1:, b], constraint_tol), "grid": rows}
