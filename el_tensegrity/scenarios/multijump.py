r"""Multi-jump runs: the decision-and-actuation controller jumps, the robot lands, rolls, settles and jumps
again — for a number of jumps or a number of seconds.

:func:`multi_jump` runs a :class:`~el_tensegrity.control.DecisionController` on the full model (contact,
friction, every damper) from the rest state.  It integrates the run as a sequence of :func:`simulate`
segments so that the integrator sees the controller's torques as exact knots:

* **idle** — zero torque, in windows of ``check_interval`` s; the controller's state machine runs over each
  window's dense output (:meth:`~el_tensegrity.control.DecisionController.scan`), and at the sample where it
  decides a jump the window is cut and the state there becomes the start of the next segment;
* **actuating** — the decision's ramp, hold and releases as a
  :class:`~el_tensegrity.control.PiecewiseLinear` (:meth:`~el_tensegrity.control.Decision.table`), up to the
  end of the controller's refractory time after the last release.

This is the same policy as ``simulate(..., actuation=controller)`` (which evaluates it every
``control_dt`` with a zero-order hold and costs one integrator chunk per control interval: 15× the wall
time at 1 ms) without the zero-order hold.  Segments continue from the previous segment's last state
unprojected, and the dissipated energies and motor work are accumulated across segments, so the power
balance ``r(t) = E(t) − E(0) + D(t) − W(t)`` holds over the whole run (:attr:`MultiJumpResult.power_residual`).

The run ends after ``duration`` s, or — with ``jumps=N`` — when the robot is static after its N-th jump
(``duration`` then caps the run, default 10 s per jump).  Per jump (:attr:`MultiJumpResult.jumps`, from
:func:`jump_figures`): where it stood (face, kind), the mode and legs, the torque, the release times, and the
figures of :func:`el_tensegrity.scenarios.metrics.jump_metrics` for the window from its decision to the next
decision — the same definitions as ``el-tensegrity jump`` (the one-flight rule: apex rise above the
pre-jump rest, clearance, flight time, take-off velocity, distances at the apex and at touch-down, landing
heading, stored energy, efficiency, the energy budgets, bounces and later hops) — plus the horizontal COM
distance and heading from rest to rest, and the face it came to rest on (and whether that is an open face,
from which it can jump again).

:meth:`MultiJumpResult.trajectory` is the whole run as a
:class:`~el_tensegrity.scenarios.JumpTrajectory` (joint positions, cable tensions and slackness, the
topology): :meth:`MultiJumpResult.save` writes it as the NPZ that ``el-tensegrity animate`` renders, and
:func:`el_tensegrity.animation.animate` renders it directly (``el-tensegrity roll --animation run.gif``).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..control.decision import DecisionController
from ..io import atomic_path, jsonable, write_json_atomic
from ..model import DISSIPATION_TERMS
from ..progress import progress_bar
from ..sim.simulate import PowerBalanceWarning, simulate
from ..topology import DEFAULT_FACE
from .jump import JumpTrajectory, save_trajectory
from .jumps import rest_state
from .metrics import HEADING_MIN_M, MIN_FLIGHT_S, jump_metrics

__all__ = ["multi_jump", "MultiJumpResult", "jump_figures", "MIN_FLIGHT_S"]


@dataclass
class MultiJumpResult:
    """A multi-jump run: the stitched dense output (times in s, SI units), the controller's decisions and
    the per-jump figures."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    nq: int
    com: np.ndarray
    com_vel: np.ndarray
    joint_angles: np.ndarray
    cable_tension: np.ndarray
    cable_taut: np.ndarray
    energy: dict
    dissipated: dict
    motor_work: np.ndarray
    events: list
    decisions: list
    jumps: list = field(default_factory=list)
    final: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    #: joint positions (N × n_legs × 3, m) and the topology's drawing data (legs, bars, cables, n_end,
    #: labels) — what :meth:`trajectory` needs to draw the run without the model
    joints: np.ndarray | None = None
    geometry: dict = field(default_factory=dict)

    @property
    def q(self) -> np.ndarray:
        return self.x[:, :self.nq]

    @property
    def v(self) -> np.ndarray:
        return self.x[:, self.nq:]

    @property
    def power_residual(self) -> np.ndarray:
        """``E(t) − E(0) + D(t) − W(t)`` (J) over the whole run."""
        D = sum(self.dissipated.values())
        return self.energy["total"] - self.energy["total"][0] + D - self.motor_work.sum(axis=1)

    @property
    def energy_scale(self) -> float:
        T = self.energy["kinetic"]
        Vt = self.energy["total"] - T
        D = sum(self.dissipated.values())
        return max(float(T.max()), float(np.abs(Vt - Vt[0]).max()), float(D[-1]),
                   float(np.abs(self.motor_work[-1]).sum()), 1e-9)

    @property
    def power_balance_relative(self) -> float:
        return float(np.abs(self.power_residual).max() / self.energy_scale)

    @property
    def n_jumps(self) -> int:
        return len(self.decisions)

    def summary(self) -> dict:
        """JSON-ready: options, every jump's figures, the final state, the power balance and the cost."""
        return jsonable({
            "scenario": "multi-jump", "options": self.options, "n_jumps": self.n_jumps, "jumps": self.jumps,
            "final": self.final, "duration_s": float(self.t[-1] - self.t[0]),
            # rest to rest: the COM's sampled path would count the standing robot's sway as travel
            "travel_m": float(sum(j["distance_m"] for j in self.jumps)),
            "modes": {m: sum(1 for d in self.decisions if d.mode == m) for m in ("two-leg", "one-leg")},
            "net_displacement_m": float(np.linalg.norm(self.com[-1, :2] - self.com[0, :2])),
            "power_balance_residual_J": float(np.abs(self.power_residual).max()),
            "power_balance_relative": self.power_balance_relative,
            "energy_dissipated_J": {k: float(v[-1]) for k, v in self.dissipated.items()},
            "motor_work_J": float(self.motor_work[-1].sum()), **self.stats})

    def trajectory(self) -> JumpTrajectory:
        """The whole run as a :class:`~el_tensegrity.scenarios.JumpTrajectory` (what plots and animations
        need, without the model); ``meta`` is :meth:`summary` with ``protocol.kind = "multi-jump"``."""
        g = self.geometry
        if self.joints is None or not g:
            raise ValueError("this MultiJumpResult has no joint positions or topology (geometry): make it with "
                             "multi_jump, which records them")
        meta = {**self.summary(), "metrics": {},
                "protocol": {"kind": "multi-jump", "release_time_s": None,
                             "release_times_s": [list(d.release) for d in self.decisions]}}
        return JumpTrajectory(
            t=self.t, q=self.q, v=self.v, u=self.u, com=self.com, com_vel=self.com_vel,
            joint_angles=self.joint_angles, joints=self.joints, cable_tension=self.cable_tension,
            cable_taut=self.cable_taut, energy=dict(self.energy), dissipated=dict(self.dissipated),
            motor_work=self.motor_work, power_residual=self.power_residual, legs=g["legs"], bars=g["bars"],
            cables=g["cables"], n_end=g["n_end"], node_labels=g["node_labels"], leg_labels=g["leg_labels"],
            events=[{k: e[k] for k in ("kind", "t", "com_z")} for e in self.events], meta=jsonable(meta))

    def save(self, out_dir, stem: str = "multijump", *, plot: bool = True, extra: dict | None = None) -> dict:
        """Write ``<stem>.json`` (summary), ``<stem>.npz`` (the :meth:`trajectory`: time, q, v, u, COM,
        joints, cable tensions, energies, dissipation, motor work, power residual — what
        ``el-tensegrity animate`` renders) and ``<stem>_path.png`` (top view) into ``out_dir``, each
        atomically; ``extra`` is merged into the JSON."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        files = {"json": str(out / f"{stem}.json"), "trajectory_npz": str(out / f"{stem}.npz")}
        save_trajectory(self.trajectory(), files["trajectory_npz"])
        if plot:
            # Deferred, call-time use of the plotting layer (this module never imports matplotlib).
            import el_tensegrity.plotting_runs as plotting_runs

            files["path_png"] = str(plotting_runs.plot_top_view(self, out / f"{stem}_path.png"))
        write_json_atomic(files["json"], {**self.summary(), **(extra or {}), "files": files})
        return files


# ------------------------------------------------------------------------------------------------ metrics
def jump_figures(run: MultiJumpResult, i: int, topology, *, gravity: float, mass_kg: float,
                 min_flight: float = MIN_FLIGHT_S, landing=None) -> dict:
    """Figures of jump ``i`` of ``run`` (heights and distances in m, times in s, energies in J).

    The window is from its decision (the robot at rest: the origin of distances and budgets, the rest COM
    height and rest energies) to the next decision or the end of the run; the flight is searched after its
    first release.  Every flight figure is :func:`el_tensegrity.scenarios.metrics.jump_metrics` of that
    window (``gravity`` in m/s², ``mass_kg`` the robot's mass), the definitions of ``el-tensegrity jump``;
    ``events`` are those of the window.  Added: ``released`` (the first release lies inside the run),
    ``distance_m`` and ``rest_heading_deg`` (COM from rest to rest, or to the end of the run), and with
    ``landing`` — the support face (:class:`~el_tensegrity.control.SupportFace`) where it came to rest —
    that face, its kind and whether the robot can jump again from it."""
    d = run.decisions[i]
    t = run.t
    t_next = run.decisions[i + 1].t if i + 1 < len(run.decisions) else float(t[-1])
    k0 = int(np.searchsorted(t, d.t - 1e-12))
    k1 = int(np.searchsorted(t, t_next + 1e-12)) - 1
    t_rel = min(d.release)
    released = t_rel <= t_next + 1e-12
    m = jump_metrics(run, gravity=gravity, mass_kg=mass_kg, t_release=min(t_rel, t_next), t_start=d.t,
                     t_end=t_next, min_flight=min_flight)
    m["events"] = [e for e in m["events"] if d.t - 1e-12 <= e["t_s"] <= t_next + 1e-12]
    rec = {"jump": i + 1, **d.summary(topology), **m, "released": bool(released)}
    disp = run.com[k1, :2] - run.com[k0, :2]
    dist = float(np.linalg.norm(disp))
    rec["distance_m"] = dist
    rec["rest_heading_deg"] = float(math.degrees(math.atan2(disp[1], disp[0]))) if dist > HEADING_MIN_M else None
    if landing is not None:
        rec["landing_face"] = list(landing.face)
        rec["landing_face_labels"] = [topology.short_node_labels[n] for n in landing.face]
        rec["landing_face_kind"] = landing.kind
        rec["can_jump_again"] = landing.kind == "open"
        rec["rest_after_release_s"] = float(t_next - t_rel)  # to the next decision: at rest for the dwell
    else:
        rec.update({"landing_face": None, "landing_face_labels": None, "landing_face_kind": None,
                    "can_jump_again": None, "rest_after_release_s": None})
    return rec


# ------------------------------------------------------------------------------------------------ the run
_KEEP = ("com", "com_vel", "joint_angles", "cable_tension", "cable_taut")


class _Stitcher:
    """Appends simulation segments: drops each segment's first sample (the previous one's last) and adds
    the running totals to its cumulative dissipation and motor work."""

    def __init__(self):
        self.parts = {k: [] for k in ("t", "x", "u", "motor_work") + _KEEP}
        self.energy, self.diss, self.events = {}, {k: [] for k in DISSIPATION_TERMS}, []
        self.D0 = {k: 0.0 for k in DISSIPATION_TERMS}
        self.W0 = None
        self.n_steps = 0
        self.n_segments = 0

    def add(self, res, n: int | None = None):
        """Append samples ``[1, n]`` of ``res`` (all when n is None; sample 0 too for the first segment)."""
        first = not self.parts["t"]
        lo = 0 if first else 1
        hi = res.t.size if n is None else n + 1
        if self.W0 is None:
            self.W0 = np.zeros(res.motor_work.shape[1])
        sl = slice(lo, hi)
        self.parts["t"].append(res.t[sl])
        self.parts["x"].append(res.x[sl])
        self.parts["u"].append(res.u[sl])
        self.parts["motor_work"].append(res.motor_work[sl] + self.W0)
        for k in _KEEP:
            self.parts[k].append(getattr(res, k)[sl])
        for k, v in res.energy.items():
            self.energy.setdefault(k, []).append(v[sl])
        for k in DISSIPATION_TERMS:
            self.diss[k].append(res.dissipated[k][sl] + self.D0[k])
            self.D0[k] += float(res.dissipated[k][hi - 1])
        self.W0 = self.W0 + res.motor_work[hi - 1]
        t_last = res.t[hi - 1]
        self.events += [e for e in res.events if e["t"] <= t_last + 1e-12]
        self.n_steps += int(res.stats.get("n_steps") or 0)
        self.n_segments += 1

    def result(self, nq, decisions) -> MultiJumpResult:
        cat = {k: np.concatenate(v) for k, v in self.parts.items()}
        return MultiJumpResult(
            t=cat["t"], x=cat["x"], u=cat["u"], nq=nq, com=cat["com"], com_vel=cat["com_vel"],
            joint_angles=cat["joint_angles"], cable_tension=cat["cable_tension"], cable_taut=cat["cable_taut"],
            energy={k: np.concatenate(v) for k, v in self.energy.items()},
            dissipated={k: np.concatenate(v) for k, v in self.diss.items()}, motor_work=cat["motor_work"],
            events=[{k: v for k, v in e.items() if k != "x"} for e in self.events], decisions=list(decisions))


def multi_jump(model, params, *, jumps: int | None = None, duration: float | None = None, x0=None,
               face=DEFAULT_FACE, controller: DecisionController | None = None, check_interval: float = 0.1,
               mode: str = "compiled", rtol: float = 1e-6, atol: float = 1e-9, dt_out: float = 1e-3,
               power_tol: float = 1e-4, progress: bool = True, **controller_options) -> MultiJumpResult:
    """Run the decision-and-actuation controller for ``jumps`` jumps or ``duration`` s (module docstring).

    Parameters
    ----------
    params : a :class:`~el_tensegrity.params.Params` or a runtime vector (e.g. an imperfect robot from
        :func:`~el_tensegrity.scenarios.imperfect.imperfect_parameters`).
    jumps, duration : at least one; with ``jumps`` the run ends when the robot is static after the last jump
        (or at ``duration``, default ``10 s × jumps``).
    x0 : start state (default: :func:`~el_tensegrity.scenarios.rest_state` on ``face``).
    controller : a :class:`~el_tensegrity.control.DecisionController` to copy the options of; otherwise one is
        built from ``controller_options`` (``torque``, ``one_leg_torque``, ``ramp``, ``hold``,
        ``release_delay``, ``one_leg_rule``, ``heading``, ``thresholds``, ``refractory_s``).
    check_interval : length (s) of the zero-torque windows in which the controller watches for rest.
    power_tol : relative power-balance tolerance of the whole run (a :class:`PowerBalanceWarning` above it).
    progress : a bar of simulated seconds (and jumps) on stderr.
    """
    t_wall = time.perf_counter()
    if jumps is None and duration is None:
        raise ValueError("give jumps (a number of jumps) or duration (s), or both")
    if jumps is not None and (isinstance(jumps, bool) or not isinstance(jumps, (int, np.integer)) or jumps < 1):
        raise ValueError(f"jumps = {jumps!r} is not allowed: must be an integer >= 1")
    if duration is None:
        duration = 10.0 * jumps
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r} is not allowed: must be a finite number > 0 (s)")
    if not (isinstance(check_interval, (int, float)) and math.isfinite(check_interval) and check_interval > 0):
        raise ValueError(f"check_interval = {check_interval!r} is not allowed: must be a finite number > 0 (s)")
    p = np.asarray(params, float).ravel() if isinstance(params, np.ndarray) else model.parameters(params)
    if controller is None:
        ctrl = DecisionController(model, p, max_jumps=jumps, **controller_options)
    else:
        if controller_options:
            raise ValueError(f"give either controller or controller options, not both: {sorted(controller_options)}")
        ctrl = controller.with_options(max_jumps=jumps, t0=0.0)
    if x0 is None:
        x0 = rest_state(model, p, face, mode=mode)
    x = np.asarray(x0, float).ravel()
    nq = model.nq
    st = _Stitcher()
    t, t_end = 0.0, float(duration)
    ctrl.reset(0.0)
    sim_kw = dict(mode=mode, rtol=rtol, atol=atol, dt_out=dt_out)
    first = True
    stop_reason = "duration"
    landings = {}  # decision index -> the support face at the next rest
    final_face = None
    with progress_bar(None if jumps else t_end, "multi-jump", enabled=progress, unit="s") as bar:
        while t < t_end - 1e-9:
            if ctrl.phase == "actuating":
                dec = ctrl.current
                seg_end, act = min(dec.t_end + ctrl.refractory_s, t_end), dec.table()
            else:
                seg_end, act = min(t + check_interval, t_end), None
            if seg_end - t < 1e-9:
                break
            with warnings.catch_warnings():
                # a window at rest has a tiny energy scale; the balance is checked over the whole run below
                warnings.simplefilter("ignore", PowerBalanceWarning)
                res = simulate(model, p, x, act, (t, seg_end), project=first, detect_events=True, **sim_kw)
            first = False
            n_dec = len(ctrl.decisions)
            stop_static = jumps is not None and n_dec >= jumps
            k = ctrl.scan(res.t[1:], res.q[1:], res.v[1:], stop_on_decision=True, stop_on_static=stop_static)
            n = None if k is None else k + 1
            st.add(res, n)
            x = res.x[-1 if n is None else n].copy()
            t_new = float(res.t[-1 if n is None else n])
            bar.update(t_new - t)
            t = t_new
            if len(ctrl.decisions) > n_dec:  # a jump was decided here: the robot was at rest
                new = ctrl.decisions[-1]
                if n_dec > 0:
                    landings[n_dec - 1] = ctrl.support_face(x[:nq])
                bar.set_postfix(jumps=len(ctrl.decisions), mode=new.mode, refresh=False)
            elif stop_static and k is not None:
                final_face = ctrl.support_face(x[:nq])
                if n_dec > 0:
                    landings[n_dec - 1] = final_face
                stop_reason = "at rest after the last jump"
                break
    run = st.result(nq, ctrl.decisions)
    top = model.topology
    if final_face is None and ctrl.static_mask(x[nq:][None, :], x[None, :nq])[0]:
        final_face = ctrl.support_face(x[:nq])  # at rest at the end of a timed run (no dwell checked)
    if final_face is not None and run.n_jumps and (run.n_jumps - 1) not in landings \
            and run.decisions[-1].t_end < run.t[-1]:
        landings[run.n_jumps - 1] = final_face
    N = run.t.size
    if top.n_legs:
        J = model["joint_positions"].map(N)(run.q.T, p.reshape(-1, 1)).full()
        run.joints = J.reshape(top.n_legs, N, 3).transpose(1, 0, 2)
    else:
        run.joints = np.zeros((N, 0, 3))
    run.geometry = {"legs": np.array(top.legs, int).reshape(-1, 2), "bars": np.array(top.bars, int).reshape(-1, 2),
                    "cables": np.array(top.cables, int).reshape(-1, 2), "n_end": model.n_end,
                    "node_labels": tuple(top.short_node_labels), "leg_labels": tuple(top.leg_labels)}
    gravity = float(model.layout.unpack(p)["gravity"][0])
    mass = float(model["com"](run.q[0], run.v[0], p)[2])
    run.jumps = [jump_figures(run, i, top, gravity=gravity, mass_kg=mass, landing=landings.get(i))
                 for i in range(run.n_jumps)]
    fin = final_face
    run.final = {"t_s": float(run.t[-1]), "stop_reason": stop_reason, "com_m": run.com[-1].tolist(),
                 "at_rest": fin is not None,
                 "face": None if fin is None else list(fin.face), "face_kind": None if fin is None else fin.kind,
                 "face_labels": None if fin is None else [top.short_node_labels[i] for i in fin.face]}
    run.options = {"jumps": jumps, "duration_s": float(duration), "check_interval_s": check_interval,
                   "mode": mode, "rtol": rtol, "atol": atol, "dt_out_s": dt_out, "start_face": list(face),
                   "fidelity": model.fidelity, "mass_kg": mass, "gravity_m_s2": gravity,
                   **ctrl.options()}
    rel = run.power_balance_relative
    if not np.isfinite(rel) or rel > power_tol:
        warnings.warn(f"POWER BALANCE VIOLATED over the multi-jump run: max |E(t) - E(0) + D(t) - W(t)| = "
                      f"{np.abs(run.power_residual).max():.3e} J = {rel:.2e} of the energy scale "
                      f"{run.energy_scale:.3g} J (tolerance {power_tol:.1e})", PowerBalanceWarning, stacklevel=2)
    run.stats = {"n_steps": st.n_steps, "n_segments": st.n_segments, "wall_time_s": time.perf_counter() - t_wall}
    return run
