r"""The jump OCP: start state, torque profile, actuator, objective and labelled constraints, as CasADi graphs.

:class:`JumpOCP` defines the problem once; the transcriptions (:mod:`~el_tensegrity.ocp.transcription`) turn
it into an NLP.  Everything numeric that co-design may vary is an *input* of the graphs, not a constant:

    par = [x0 (nx); com_rest (3); p (n_p)]

— the start state, the rest-state COM the objective is measured from, and the runtime parameter vector
(:mod:`el_tensegrity.params.layout`; the torque bound and the envelope come from its ``motor_*`` entries,
the joint limits from ``joint_min/max``).  :meth:`JumpOCP.set_parameters` fills ``par`` for a parameter set
(form finding of the start state on the same model), so a nearby parameter set warm-starts the same solver.

The problem (``z`` the decision vector of :class:`~el_tensegrity.ocp.profile.JumpProfile`)::

    maximise   J(x(T_end)) = w_h · h_apex + w_d · d          (default w_h = 1, w_d = 0)
    subject to the model's dynamics through IDAS (el_tensegrity.sim.integrator, one call per knot interval),
               with the motor envelope in them (motor="envelope": the model built with motor_envelope=True,
               whose motors apply the command clipped to the envelope — it holds at every integrator step),
               torque bounds on every knot, joint-angle limits, joint clearance and
               (optionally) no-slip at every integrator output sample, and every node airborne at T_end,

with ``h_apex`` the rise of the COM apex above the rest COM — ballistic from ``x(T_end)``, ``z_G + ż_G²/2g``
(exact once airborne: in flight only gravity acts on the COM), or by integrating the flight up to the
apex time ``ż_G/g`` (``apex="integrate"``, which also keeps every node above the ground up to the apex) — and
``d`` the horizontal COM distance at the ballistic landing (COM back at its rest height):
``d = |r_xy(T_end) − r_xy,rest + v_xy t_land|``, ``t_land = (ż_G + √(ż_G² + 2 g (z_G − z_rest)))/g``.

Member–member contact is part of the model (``build_model(ground=True)`` turns it on): legs cannot pass
through each other.  Friction is the model's regularised Coulomb–Stribeck law, whose force stays inside the
cone ``|F_t| ≤ μ_s F_n`` by construction; ``no_slip=v_max`` adds the requirement that the stance nodes do not
slip faster than ``v_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..control.actuation import TorqueParameterisation
from ..model import DISSIPATION_TERMS
from ..params import Params
from ..sim import IntegratorOptions, guard, integrator, output_fractions
from ..statics import get_solver
from ..topology import DEFAULT_FACE
from .actuators import Actuator, model_for
from .constraints import ConstraintSet
from .profile import JumpProfile

__all__ = ["JumpOCP", "OBJECTIVES", "APEX_MODES", "DEFAULT_OCP_OPTIONS", "StageOutput"]

OBJECTIVES = ("height", "distance", "mix")
APEX_MODES = ("ballistic", "integrate")

#: IDAS options of the OCP's integrators: rtol 1e-4 with atol 1e-6 on every state (rtol 1e-5 / atol 1e-7
#: before).  Measured side by side (docs/ocp.md, "Benchmarks"; ``benchmarks/ocp_tolerance.py``): the Jacobian
#: costs ≈ 1.2× less CPU time (1.06–1.6× over five runs), the optima re-simulate at rtol 1e-9 within 5e-5, the
#: gradient agrees with central differences within the tests' 2 % (1.2 %, against 0.26 % at 1e-5).  The
#: velocities keep the scalar atol: the simulator's per-component one (1e-5 m/s) makes the objective too noisy
#: for the optimiser (the central difference of the test is off by 32 %).  Multiple shooting tightens its
#: stage integrators itself (:data:`~el_tensegrity.ocp.transcription.MS_TOLERANCES`).
DEFAULT_OCP_OPTIONS = IntegratorOptions(rtol=1e-4, atol=1e-6)


@dataclass
class StageOutput:
    """Symbolic outputs of one stage: samples ``X`` (nx × N), torques ``U`` at the samples (nu × N), the end
    state, and the power integrals of the stage (from its start): ``dissipated`` (6), ``motor_work`` (nu)."""

    X: ca.MX
    U: ca.MX
    xf: ca.MX
    dissipated: ca.MX
    motor_work: ca.MX


def _weights(fractions, n_knots):
    """Interpolation matrix W (N × K+1): torque at output fraction ``s`` of a uniform linear profile."""
    knots = np.linspace(0.0, 1.0, n_knots)
    W = np.zeros((len(fractions), n_knots))
    for j, s in enumerate(fractions):
        k = min(int(np.searchsorted(knots, s, side="right")) - 1, n_knots - 2)
        th = (s - knots[k]) / (knots[k + 1] - knots[k])
        W[j, k], W[j, k + 1] = 1.0 - th, th
    return W


class JumpOCP:
    """The best-jump optimal-control problem (see the module docstring).

    Parameters
    ----------
    model : a :class:`~el_tensegrity.model.Model` built with ``ground=True`` (member contact on); with
        ``motor="envelope"`` the problem uses its twin with the envelope in the dynamics
        (:func:`~el_tensegrity.ocp.actuators.model_for`), available as ``ocp.model``.
    params : :class:`~el_tensegrity.params.Params` (or a runtime vector ``p``; then ``actuator``/``motor`` default
        to ``winding``/``envelope``).
    phase : ``"whole"`` (from rest: wind-up of free duration, release, push-off) or ``"release"`` (from the
        static compressed state with ``hold_torque`` N·m on the jumping pair, default ``τ_max``: push-off only).
    actuator, motor : ``winding``/``bidirectional`` and ``envelope``/``ideal``; default: the parameters'.
    symmetric : one profile for both motors of the jumping pair (default) or one each.
    knots : knots per phase (:class:`~el_tensegrity.ocp.profile.JumpProfile`).
    wind_up_bounds : ``(T_min, T_max)`` of the free wind-up duration (s), default (0.05, 2.0).
    push_off : stage durations of the push-off (s), default (0.008, 0.042): 50 ms in all.
    objective : ``height`` (apex COM rise, default), ``distance`` (horizontal COM distance at landing) or
        ``mix`` (``weights = (w_h, w_d)``).
    apex : ``ballistic`` (from the final state) or ``integrate`` (flight integrated up to the apex time).
    joint_limit_tolerance_deg : how far a joint may enter its exponential stop (the barrier is soft: a leg
        opening at full speed enters it by ~1°).
    clearance : lower bound (m) of the lowest joint height during stance (default 0: joints off the ground).
    no_slip : None, or the largest slip speed (m/s) of a loaded node.
    airborne : lowest node height (m) required at the end of the push-off.
    samples : integrator outputs per knot interval at which the path constraints are evaluated.
    options : :class:`~el_tensegrity.sim.IntegratorOptions` (default :data:`DEFAULT_OCP_OPTIONS`).
    """

    def __init__(self, model, params, *, phase: str = "whole", face=DEFAULT_FACE, hold_torque: float | None = None,
                 actuator: str | None = None, motor: str | None = None, symmetric: bool = True, knots: int = 7,
                 wind_up_bounds=(0.05, 2.0), wind_up_fractions=(0.6, 0.4), push_off=(0.008, 0.042),
                 objective: str = "height", weights=(1.0, 0.0), apex: str = "ballistic",
                 joint_limit_tolerance_deg: float = 2.0, clearance: float = 0.0, no_slip: float | None = None,
                 airborne: float = 1e-3, samples: int = 4, options: IntegratorOptions | None = None,
                 progress: bool = False):
        # the construction arguments: a worker process rebuilds the same problem from them (multi-start)
        self.init_kw = {k: v for k, v in locals().items() if k not in ("self", "model", "params", "progress")}
        if not getattr(model, "ground", False):
            raise ValueError("the jump OCP needs a model with the ground: build_model(..., ground=True)")
        if objective not in OBJECTIVES:
            raise ValueError(f"objective = {objective!r} is not allowed: choose one of {OBJECTIVES}")
        if apex not in APEX_MODES:
            raise ValueError(f"apex = {apex!r} is not allowed: choose one of {APEX_MODES}")
        w = tuple(float(v) for v in weights)
        if len(w) != 2 or not all(math.isfinite(v) and v >= 0 for v in w) or sum(w) <= 0:
            raise ValueError(f"weights = {weights!r} is not allowed: two finite numbers >= 0, not both 0")
        if objective == "height":
            w = (1.0, 0.0)
        elif objective == "distance":
            w = (0.0, 1.0)
        lo, hi = (float(v) for v in wind_up_bounds)
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ValueError(f"wind_up_bounds = {wind_up_bounds!r} is not allowed: 0 < T_min < T_max (s)")
        for nm, val, ok in (("joint_limit_tolerance_deg", joint_limit_tolerance_deg, lambda v: v >= 0),
                            ("clearance", clearance, lambda v: True), ("airborne", airborne, lambda v: v >= 0)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and ok(val)):
                raise ValueError(f"{nm} = {val!r} is not allowed: a finite number" + (" >= 0" if nm != "clearance"
                                                                                      else "") + " is needed")
        if no_slip is not None and not (isinstance(no_slip, (int, float)) and no_slip > 0):
            raise ValueError(f"no_slip = {no_slip!r} is not allowed: None or a slip speed > 0 (m/s)")
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
            raise ValueError(f"samples = {samples!r} is not allowed: an integer >= 1 (outputs per knot interval)")
        self.params = params if isinstance(params, Params) else None
        self.actuator = Actuator.from_params(self.params, actuator, motor) if self.params is not None \
            else Actuator(actuator or "winding", motor or "envelope")
        # the envelope is written into the dynamics: the motor applies the commanded torque clipped to it
        self.model = model = model_for(model, self.actuator.envelope)
        self.face = tuple(int(i) for i in face)
        pair = model.topology.jumping_pair(self.face)
        if pair is None:
            raise ValueError(f"face = {self.face} is not allowed: it has no jumping pair (choose an open face)")
        self.pair = tuple(int(k) for k in pair)
        self.profile = JumpProfile("whole" if phase == "whole" else phase, int(knots), tuple(wind_up_fractions),
                                   tuple(push_off), 1 if symmetric else 2)
        self.phase = self.profile.phase
        self.symmetric = bool(symmetric)
        self.T_min, self.T_max = lo, hi
        self.objective, self.weights, self.apex = objective, w, apex
        self.joint_limit_tolerance = math.radians(float(joint_limit_tolerance_deg))
        self.clearance, self.no_slip, self.airborne = float(clearance), no_slip, float(airborne)
        self.samples = int(samples)
        self.options = options if options is not None else DEFAULT_OCP_OPTIONS
        if not isinstance(self.options, IntegratorOptions):
            raise TypeError(f"options must be an IntegratorOptions, got {type(self.options).__name__}")
        self.progress = progress
        nu = model.nu
        B = np.zeros((nu, self.profile.channels))
        for c, k in enumerate(self.pair):
            B[k, 0 if symmetric else c] = 1.0
        self.B = B
        self.nx, self.n_p = model.nx, model.layout.size
        self.n_par = self.nx + 3 + self.n_p
        self._hold_torque = hold_torque
        self._stage_fns: dict = {}
        self._probe = self._build_probe()
        self.set_parameters(params)

    # ------------------------------------------------------------------ numeric parameters
    def start_state(self, params) -> dict:
        """The start of the jump for ``params`` (a Params or a vector ``p``), without changing the problem:
        form finding on the contact model of the rest state on the face (and, for the release phase, of the
        static compressed state with the hold torque).  Keys ``p``, ``x0``, ``q_rest``, ``com_rest``,
        ``hold_torque``, ``tau_max``, ``par``."""
        m = self.model
        p = np.asarray(params, float).ravel() if isinstance(params, np.ndarray) else m.parameters(params)
        if p.size != self.n_p:
            raise ValueError(f"parameter vector has {p.size} entries, the model expects {self.n_p}")
        vals = m.layout.unpack(p)
        tau_max = float(vals["motor_torque_limit"][0])
        S = get_solver(m.fidelity, "contact", self.face, model=m)
        rest = S.solve(p, None)
        if rest.status in ("collapsed", "not converged"):
            raise RuntimeError(f"the rest state on face {self.face} is {rest.status}: no jump problem for this robot")
        q_rest = np.asarray(rest.q, float)
        com_rest = m["com"](q_rest, np.zeros(m.nq), p)[0].full().ravel()
        if self.phase == "release":
            tau = tau_max if self._hold_torque is None else float(self._hold_torque)
            lo, hi = self.actuator.torque_bounds(tau_max)
            if not (lo <= tau <= hi):
                raise ValueError(f"hold_torque = {tau} N·m is not allowed: the {self.actuator.kind} actuator "
                                 f"allows [{lo}, {hi}] N·m")
            comp = S.solve(p, tau, q0=q_rest, torque_limit=tau_max)
            if comp.status in ("collapsed", "not converged"):
                raise RuntimeError(f"the compressed state at {tau} N·m is {comp.status}")
            q0, hold = np.asarray(comp.q, float), tau
        else:
            q0, hold = q_rest, 0.0
        x0 = np.r_[q0, np.zeros(m.nq)]
        return {"p": p, "x0": x0, "q_rest": q_rest, "com_rest": com_rest, "hold_torque": hold, "tau_max": tau_max,
                "par": np.r_[x0, com_rest, p]}

    def set_parameters(self, params) -> np.ndarray:
        """Make ``params`` (a Params or a vector ``p``) the problem's parameters (:meth:`start_state`); returns
        ``par`` and keeps it as ``par``."""
        st = self.start_state(params)
        self.tau_max, self.hold_torque = st["tau_max"], st["hold_torque"]
        self.p, self.q_rest, self.com_rest, self.x0, self.par = st["p"], st["q_rest"], st["com_rest"], st["x0"], st["par"]
        return self.par

    def unpack_par(self, par):
        """``(x0, com_rest, p)`` slices of ``par`` (symbolic or numeric)."""
        nx = self.nx
        return par[:nx], par[nx:nx + 3], par[nx + 3:]

    # ------------------------------------------------------------------ bounds on z
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lbz, ubz)``: the wind-up duration bounds and the actuator's torque bounds (normalised by τ_max)."""
        prof = self.profile
        lo, hi = self.actuator.torque_bounds(1.0)
        lb, ub = np.full(prof.n_z, lo), np.full(prof.n_z, hi)
        if prof.has_wind_up:
            lb[0], ub[0] = self.T_min / self.T_max, 1.0
        return lb, ub

    # ------------------------------------------------------------------ building blocks
    def stage_function(self, intervals: int, options: IntegratorOptions | None = None) -> ca.Function:
        """The integrator Function of a stage with ``intervals`` uniform linear knot intervals (cached), at the
        problem's integrator options (``JumpOCP.options``) or at the given ``options`` (multiple shooting
        integrates its stages more tightly)."""
        opts = self.options if options is None else options
        if (intervals, opts) not in self._stage_fns:
            prof = TorqueParameterisation.uniform("linear", intervals + 1)
            F = integrator(self.model, prof, grid=self.samples, options=opts,
                           name=f"ocp_stage_k{intervals}_n{self.samples}", progress=self.progress)
            self._stage_fns[(intervals, opts)] = F
        return self._stage_fns[(intervals, opts)]

    def stage_weights(self, intervals: int) -> np.ndarray:
        """Interpolation matrix (samples × knots) of a stage's torque at its output samples."""
        prof = TorqueParameterisation.uniform("linear", intervals + 1)
        return _weights(output_fractions(prof, self.samples), intervals + 1)

    def _build_probe(self) -> ca.Function:
        """SX Function of (x, p) with what the path constraints need at a sample."""
        m = self.model
        q, v = ca.SX.sym("q", m.nq), ca.SX.sym("v", m.nq)
        p = ca.SX.sym("p", m.layout.size)
        alpha = m["joint_angles"](q, p)
        rate = ca.jtimes(alpha, q, v)
        joints = m["joint_positions"](q, p)
        z_joint = ca.mmin(joints[:, 2]) if joints.shape[0] else ca.SX(np.inf)
        z_min = ca.mmin(q[2::3])
        fn, _ = m["contact"](q, v, p)
        vt2 = v[0::3] ** 2 + v[1::3] ** 2
        return ca.Function("ocp_probe", [ca.vertcat(q, v), p], [alpha, rate, z_joint, z_min, fn, vt2],
                           ["x", "p"], ["alpha", "alpha_rate", "z_joint_min", "z_min", "normal_force", "slip2"])

    def stage_torques(self, z, p, stage) -> ca.MX:
        """Motor torques at the knots of ``stage`` (nu × K+1, N·m) from the decision vector ``z``."""
        tau_max = p[self.model.layout.slice("motor_torque_limit")]
        cols = []
        for c in range(self.profile.channels):
            cols.append(ca.vertcat(*[z[i] for i in self.profile.stage_knots(stage, c)]).T)
        Uc = ca.vertcat(*cols) * tau_max  # channels × (K+1)
        return ca.mtimes(ca.DM(self.B), Uc)

    def stage_output(self, stage, T_stage, x_start, z, p) -> StageOutput:
        """Integrate one stage from ``x_start`` (symbolic)."""
        F, W = self.stage_function(stage.intervals), self.stage_weights(stage.intervals)
        U = self.stage_torques(z, p, stage)
        out = F(x0=x_start, u=U, p=p, T=T_stage)
        return StageOutput(out["x"], ca.mtimes(U, ca.DM(W.T)), out["xf"], out["dissipated"][:, -1],
                           out["motor_work"][:, -1])

    def path_rows(self, cs: ConstraintSet, so: StageOutput, p, stance: bool = True) -> None:
        """Append the path-constraint rows of one stage's samples to ``cs``.  The motor envelope needs no
        rows: it is in the dynamics (the model's applied torque, :mod:`el_tensegrity.model.motors`), so it holds
        at every instant of the integration, not only at the samples."""
        N = so.X.shape[1]
        alpha, rate, zj, zmin, fn, vt2 = self._probe.map(N)(so.X, p)
        lay = self.model.layout
        a_max, a_min = p[lay.slice("joint_max")], p[lay.slice("joint_min")]
        tol = self.joint_limit_tolerance
        cs.add("joint_angle_limits", ca.vertcat(ca.vec(alpha - a_max), ca.vec(a_min - alpha)), -np.inf, tol, "rad")
        if stance and math.isfinite(self.clearance):
            cs.add("joint_clearance", zj.T, self.clearance, np.inf, "m")
        if self.no_slip is not None:
            mg = 40.0  # ~ the robot's weight (N): normalises the normal force
            cs.add("no_slip", ca.vec(fn / mg * (vt2 / self.no_slip ** 2 - 1)), -np.inf, 0.0)

    def terminal(self, xf, x0, com_rest, p):
        """``(J, apex_rise, distance, extra)``: the objective (to maximise) at the final state, and for
        ``apex="integrate"`` the flight samples (to keep the robot off the ground up to the apex)."""
        m = self.model
        g = p[m.layout.slice("gravity")]
        com, vcom, _ = m["com"](xf[:m.nq], xf[m.nq:], p)
        flight = None
        if self.apex == "integrate":
            Ff = integrator(m, TorqueParameterisation.constant(), grid=8, options=self.options,
                            name="ocp_flight_to_apex", progress=self.progress)
            T_f = ca.fmax(vcom[2], 0.05) / ca.fmax(g, 1e-6)
            fo = Ff(x0=xf, u=ca.DM.zeros(m.nu, 1), p=p, T=T_f)
            z_apex = m["com"](fo["xf"][:m.nq], fo["xf"][m.nq:], p)[0][2]
            flight = fo["x"]
        else:
            z_apex = guard(m, "ballistic_apex")(xf, p)
        h = z_apex - com_rest[2]
        vz = vcom[2]
        t_land = (vz + ca.sqrt(ca.fmax(vz ** 2 + 2 * g * (com[2] - com_rest[2]), 0) + 1e-12)) / ca.fmax(g, 1e-6)
        dxy = com[:2] - com_rest[:2] + vcom[:2] * t_land
        d = ca.sqrt(ca.sumsqr(dxy) + 1e-10)
        J = self.weights[0] * h + self.weights[1] * d
        return J, h, d, flight

    # ------------------------------------------------------------------ graphs
    def stage_times(self, z):
        return self.profile.stage_durations(z[0] * self.T_max if self.profile.has_wind_up else 0.0)

    def symbols(self):
        """Fresh MX symbols ``z`` and ``par``."""
        return ca.MX.sym("z", self.profile.n_z), ca.MX.sym("par", self.n_par)

    def single_shooting_graph(self):
        """``(z, par, J, cs, outputs)``: the single-shooting graph (stages chained)."""
        z, par = self.symbols()
        x0, com_rest, p = self.unpack_par(par)
        cs = ConstraintSet()
        x = x0
        diss, work, Xs, Us, starts = 0, 0, [], [], []
        x_release = x0
        for stage, T in zip(self.profile.stages, self.stage_times(z)):
            starts.append(x)
            so = self.stage_output(stage, T, x, z, p)
            self.path_rows(cs, so, p)
            x = so.xf
            diss, work = diss + so.dissipated, work + so.motor_work
            if stage.phase == "wind_up":
                x_release = x
            Xs.append(so.X)
            Us.append(so.U)
        J, h, d, flight = self.terminal(x, x0, com_rest, p)
        self.terminal_rows(cs, x, p, flight)
        outputs = {"apex_rise_m": h, "distance_m": d, "objective": J, "xf": x, "x_release": x_release,
                   "dissipated_J": diss, "motor_work_J": work, "X": ca.horzcat(*Xs), "U": ca.horzcat(*Us),
                   "stage_starts": ca.horzcat(*starts)}
        return z, par, J, cs, outputs

    def terminal_rows(self, cs: ConstraintSet, xf, p, flight=None) -> None:
        zmin = guard(self.model, "lowest_node_height")
        if flight is not None:
            rows = zmin.map(flight.shape[1])(flight, p)
            cs.add("airborne", ca.vertcat(zmin(xf, p), ca.vec(rows)), self.airborne, np.inf, "m")
        else:
            cs.add("airborne", zmin(xf, p), self.airborne, np.inf, "m")

    def outputs_function(self) -> ca.Function:
        """``report(z, par) → apex_rise_m, distance_m, objective, xf, x_release, dissipated_J, motor_work_J, X, U,
        stage_starts`` (single-shooting graph; ``X``/``U`` the states and torques at every output sample,
        ``stage_starts`` the state at the start of every stage)."""
        if not hasattr(self, "_outputs_fn"):
            z, par, J, cs, out = self.single_shooting_graph()
            self._outputs_fn = ca.Function("ocp_report", [z, par], list(out.values()), ["z", "par"], list(out))
            self._sample_times_cache = None
        return self._outputs_fn

    def sample_times(self, z) -> np.ndarray:
        """Absolute times (s) of the output samples of a numeric ``z``."""
        T_w = self.profile.wind_up_time(z, self.T_max)
        out, t = [], 0.0
        for stage, T in zip(self.profile.stages, self.profile.stage_durations(T_w)):
            prof = TorqueParameterisation.uniform("linear", stage.intervals + 1)
            out += list(t + T * output_fractions(prof, self.samples))
            t += T
        return np.array(out)

    # ------------------------------------------------------------------ conveniences
    def table(self, z):
        """Motor torques of a numeric ``z`` as a :class:`~el_tensegrity.control.PiecewiseLinear`."""
        return self.profile.table(z, self.T_max, self.tau_max, self.B)

    def end_time(self, z) -> float:
        return self.profile.wind_up_time(z, self.T_max) + self.profile.push_off_duration

    def ramp_and_release(self, T_ramp: float, tau: float | None = None) -> np.ndarray:
        """``z`` of a ramp-and-release profile (0 → ``tau``, default τ_max, over ``T_ramp`` s, then release)."""
        tau = self.tau_max if tau is None else tau
        if self.phase == "release":
            return self.profile.ramp_and_release(0.0, 0.0, self.T_max, self.tau_max)
        return self.profile.ramp_and_release(float(np.clip(T_ramp, self.T_min, self.T_max)), tau, self.T_max,
                                             self.tau_max)

    def describe(self) -> dict:
        """The problem's definition as plain data (for JSON and reports)."""
        pr = self.profile
        return {"phase": self.phase, "face": list(self.face), "jumping_pair_legs": [k + 1 for k in self.pair],
                "actuator": self.actuator.kind, "motor": self.actuator.motor, "symmetric": self.symmetric,
                "knots_per_phase": pr.knots, "n_decision_variables": pr.n_z,
                "stages": [{"phase": s.phase, "duration": s.duration, "intervals": s.intervals} for s in pr.stages],
                "wind_up_bounds_s": [self.T_min, self.T_max], "push_off_s": pr.push_off_duration,
                "hold_torque_Nm": self.hold_torque, "objective": self.objective, "weights": list(self.weights),
                "apex": self.apex, "joint_limit_tolerance_deg": math.degrees(self.joint_limit_tolerance),
                "clearance_m": self.clearance, "no_slip_m_s": self.no_slip, "airborne_m": self.airborne,
                "samples_per_interval": self.samples, "tau_max_Nm": self.tau_max,
                "integrator": {"rtol": self.options.rtol, "atol": self.options.atol, "mode": self.options.mode},
                "dissipation_terms": list(DISSIPATION_TERMS)}

