r"""Transcriptions of a :class:`~el_tensegrity.ocp.problem.JumpOCP` into an :class:`~el_tensegrity.ocp.nlp.NLP`.

Both integrate the same stages with the same integrator Functions (:func:`el_tensegrity.sim.integrator`,
compiled model, one IDAS call per knot interval), so they describe the same problem:

* **single shooting** (:func:`single_shooting`) — decision vector ``z`` only; the stages are chained in
  one graph.  Few variables (10–30), every constraint row a function of all of them: the Jacobian comes from
  one IDAS run with ``n_z`` forward-sensitivity directions.
* **multiple shooting** (:func:`multiple_shooting`) — ``z`` and the state at the start of every stage but
  the first, ``x_s = D ξ_s`` (``D`` = 0.1 m on positions, 10 m/s on velocities: :data:`STATE_SCALE`, the
  states' nominal magnitudes), with the continuity rows ``(x_end,s − x_{s+1})/D = 0`` (group
  ``continuity``).  Consecutive stages with the same structure are evaluated together by
  ``Function.map(n, "thread", threads)``: in parallel on the cores.  The extra variables make each Jacobian
  cost ``n_z + nx·(S−1)`` sensitivity directions.

  The stage integrators run at rtol ≤ 1e-7, atol ≤ 1e-9 (:data:`MS_TOLERANCES`), tighter than the problem's
  1e-5/1e-7: a stage *end state* is much less accurate than the objective.  Measured on the release problem
  (3 knots, the 8 ms stage end, along a unit direction of ``z`` over ±1e-3): the continuity rows depart from
  their linearisation by up to 3e-3 m/s at rtol 1e-5 (the velocities of three nodes: integration error
  that changes with the step sequence, not a derivative), 1.2e-4 at 1e-6, 4.5e-5 at 1e-7, while the objective does by 6e-7 m.  At 1e-5 every step of the
  optimiser therefore broke continuity by ~1e-3 whatever its linearisation predicted, no iterate was feasible
  to the report's 1e-5 and the solve kept its start (docs/ocp.md, "Multiple shooting").
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from ..sim import IntegratorOptions
from .constraints import ConstraintSet
from .nlp import NLP
from .problem import JumpOCP, StageOutput

__all__ = ["single_shooting", "multiple_shooting", "TRANSCRIPTIONS", "MS_TOLERANCES", "STATE_SCALE", "Transcription"]

TRANSCRIPTIONS = ("single", "multiple")

#: ``(rtol, atol)`` ceiling of multiple shooting's stage integrators (docs/ocp.md, "Multiple shooting")
MS_TOLERANCES = (1e-7, 1e-9)
#: nominal scale of the stage states: positions (m), velocities (m/s)
STATE_SCALE = (0.1, 10.0)


class Transcription:
    """An NLP of a JumpOCP with the maps between its variables ``x`` and the profile's ``z``."""

    def __init__(self, ocp: JumpOCP, nlp: NLP, kind: str, n_z: int, state_scale=None, n_stage_states: int = 0,
                 stage_starts=None, options: IntegratorOptions | None = None):
        self.ocp, self.nlp, self.kind, self.n_z = ocp, nlp, kind, n_z
        self.state_scale = state_scale
        self.n_stage_states = n_stage_states
        self.stage_starts = stage_starts
        self.options = ocp.options if options is None else options

    def z_of(self, x) -> np.ndarray:
        return np.asarray(x, float).ravel()[:self.n_z]

    def initial_guess(self, z0, par=None) -> np.ndarray:
        """``x`` from a profile ``z0`` (multiple shooting: the stage start states of the simulated ``z0``)."""
        z0 = np.asarray(z0, float).ravel()
        if self.kind == "single":
            return z0.copy()
        par = self.ocp.par if par is None else par
        starts = self.stage_starts(z0, par).full()  # nx × S, through the stage integrators of the NLP
        xi = (starts[:, 1:] / self.state_scale[:, None]).T.ravel()
        return np.r_[z0, xi]


def single_shooting(ocp: JumpOCP, sensitivities: str = "forward") -> Transcription:
    """Single shooting of ``ocp``: ``min −J(z)`` over the profile only."""
    z, par, J, cs, _ = ocp.single_shooting_graph()
    lbz, ubz = ocp.bounds()
    nlp = NLP(f"jump_ss_{ocp.phase}", z, par, -J, cs, lbz, ubz, sensitivities, ocp.profile.names())
    return Transcription(ocp, nlp, "single", ocp.profile.n_z)


def _ms_options(ocp: JumpOCP, options) -> IntegratorOptions:
    if options is not None:
        if not isinstance(options, IntegratorOptions):
            raise TypeError(f"options must be an IntegratorOptions, got {type(options).__name__}")
        return options
    rtol, atol = ocp.options.tolerances
    r, a = MS_TOLERANCES
    return replace(ocp.options, rtol=min(rtol, r), atol=min(atol, a) if np.isscalar(atol) else a)


def multiple_shooting(ocp: JumpOCP, threads: int = 2, sensitivities: str = "forward",
                      options: IntegratorOptions | None = None) -> Transcription:
    """Multiple shooting of ``ocp`` over its stages (see the module docstring); ``options`` the stage
    integrators' settings (default: the problem's, with the tolerances tightened to :data:`MS_TOLERANCES`)."""
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads = {threads!r} is not allowed: an integer >= 1")
    stages = ocp.profile.stages
    S, nx, nq = len(stages), ocp.nx, ocp.model.nq
    if S < 2:
        raise ValueError("multiple shooting needs at least two stages (see JumpProfile)")
    opts = _ms_options(ocp, options)
    z, par = ocp.symbols()
    x0, com_rest, p = ocp.unpack_par(par)
    D = np.r_[np.full(nq, STATE_SCALE[0]), np.full(nx - nq, STATE_SCALE[1])]
    xi = [ca.MX.sym(f"xi_{s}", nx) for s in range(1, S)]
    starts = [x0] + [ca.DM(D) * v for v in xi]
    times = ocp.stage_times(z)
    # evaluate runs of consecutive stages with the same integrator together, mapped over threads
    outs: list[StageOutput | None] = [None] * S
    s = 0
    while s < S:
        e = s
        while e + 1 < S and stages[e + 1].intervals == stages[s].intervals:
            e += 1
        F, W = ocp.stage_function(stages[s].intervals, opts), ocp.stage_weights(stages[s].intervals)
        n = e - s + 1
        Us = [ocp.stage_torques(z, p, stages[k]) for k in range(s, e + 1)]
        Fm = F.map(n, "thread", min(threads, n)) if n > 1 else F
        res = Fm(x0=ca.horzcat(*starts[s:e + 1]), u=ca.horzcat(*Us), p=p, T=ca.horzcat(*times[s:e + 1]))
        N = res["x"].shape[1] // n
        for j, k in enumerate(range(s, e + 1)):
            X = res["x"][:, j * N:(j + 1) * N]
            outs[k] = StageOutput(X, ca.mtimes(Us[j], ca.DM(W.T)), res["xf"][:, j],
                                  res["dissipated"][:, (j + 1) * N - 1], res["motor_work"][:, (j + 1) * N - 1])
        s = e + 1
    cs = ConstraintSet()
    for k in range(S - 1):
        cs.add("continuity", (outs[k].xf - starts[k + 1]) / ca.DM(D), 0.0, 0.0)
    for so in outs:
        ocp.path_rows(cs, so, p)
    J, h, d, flight = ocp.terminal(outs[-1].xf, x0, com_rest, p)
    ocp.terminal_rows(cs, outs[-1].xf, p, flight)
    x = ca.vertcat(z, *xi)
    lbz, ubz = ocp.bounds()
    lbx = np.r_[lbz, np.full(nx * (S - 1), -np.inf)]
    ubx = np.r_[ubz, np.full(nx * (S - 1), np.inf)]
    names = ocp.profile.names() + [f"x_stage{s}[{i}]/scale" for s in range(1, S) for i in range(nx)]
    nlp = NLP(f"jump_ms_{ocp.phase}", x, par, -J, cs, lbx, ubx, sensitivities, names)
    # the stage starts of a profile, chained through the same stage integrators (the initial guess)
    xs, chain = x0, []
    for stage, T in zip(stages, times):
        chain.append(xs)
        xs = ocp.stage_function(stage.intervals, opts)(x0=xs, u=ocp.stage_torques(z, p, stage), p=p, T=T)["xf"]
    starts_fn = ca.Function("ms_stage_starts", [z, par], [ca.horzcat(*chain)], ["z", "par"], ["starts"])
    return Transcription(ocp, nlp, "multiple", ocp.profile.n_z, D, S - 1, starts_fn, opts)
