r"""The jump, as a user runs it: :func:`jump` (``et.jump``) and ``el-tensegrity jump``.

Three protocols, all from the robot at rest on an open ``face`` (default: the topology's rest face, {1, 3, 6}
of the icosahedron) and all with the torque on that face's jumping pair (legs 1–7 and 6–12 there):

* **standard** (default) — torque 0 → τ over ``ramp`` s (0.5), hold ``hold`` s (1.0), release (torque to
  zero at ``t_r = ramp + hold``), run ``after`` s more (1.0);
* **release** (``release=True``) — from the static compressed state with τ held (found by settling), release
  at t = 0, run ``after`` s;
* **profile** (``torque_profile=``) — replay a torque table ``t_s``, ``torque_Nm`` per motor (a JSON file,
  :func:`read_torque_profile`) from the rest state, run ``after`` s past its last knot; the release time is
  the file's ``t_release_s`` or the end of the last interval at peak total torque.

τ defaults to ``Params.motor_torque_Nm`` (50 N·m) and is refused beyond ``motor_torque_limit_Nm``.  The run
is :func:`~el_tensegrity.sim.simulate` (compiled IDAS, events, power balance); every figure comes from
:func:`~el_tensegrity.scenarios.metrics.jump_metrics` (the one-flight rule, energy budgets), and beside
the simulated apex stands the report's static estimate ``h = U sin θ / (m g)`` (eq 2.19, form finding with
the report's three-support boundary condition, :func:`~el_tensegrity.statics.formfind`) with the ratio —
the static estimate assumes all of U becomes the COM's vertical motion, which a real push-off never does.

:class:`JumpResult` holds the simulation, the figures and the protocol; :meth:`JumpResult.table` is the
terminal table, :meth:`JumpResult.summary` the JSON, :meth:`JumpResult.save_trajectory` the NPZ (everything
needed to plot and animate it without the model: :func:`load_trajectory`) or CSV.  Plots and animations
are in :mod:`el_tensegrity.plotting` and :mod:`el_tensegrity.animation`.
"""

from __future__ import annotations

import io as _io
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..control.actuation import PiecewiseLinear
from ..io import atomic_path, jsonable, write_json_atomic, write_text_atomic
from ..model import DISSIPATION_TERMS, build_model
from ..params import Params, ParameterError, load_toml, preset
from ..progress import activity
from ..sim.simulate import SimulationResult, simulate
from ..topology import icosahedron
from .jumps import _checked_pvec, _pair, check_torque, jump_actuation, jump_metrics, rest_state
from .metrics import MIN_FLIGHT_S, check_min_flight

__all__ = ["jump", "JumpResult", "JumpTrajectory", "read_torque_profile", "load_trajectory", "static_estimate",
           "format_jump_table", "TRAJECTORY_SUFFIXES", "DEFAULT_RAMP_S", "DEFAULT_HOLD_S", "DEFAULT_AFTER_S"]

DEFAULT_RAMP_S = 0.5
DEFAULT_HOLD_S = 1.0
DEFAULT_AFTER_S = 1.0

#: Trajectory file formats (by suffix): NPZ keeps the geometry for plots and animations, CSV is a flat table.
TRAJECTORY_SUFFIXES = (".npz", ".csv")


# ------------------------------------------------------------------------------------------------ inputs
def _resolve_params(params) -> Params:
    """A :class:`Params`, a preset name, or a TOML file path (None: the ``optimal`` preset, table 2.2)."""
    if params is None:
        return preset("optimal")
    if isinstance(params, Params):
        return params
    if isinstance(params, (str, os.PathLike)):
        s = os.fspath(params)
        if not s.lower().endswith(".toml") and os.sep not in s:
            return preset(s)
        return load_toml(s)
    raise ParameterError(f"params = {params!r} is not allowed: give a Params, a preset name or a .toml path")


def _duration(name, value, default, *, positive=False):
    v = default if value is None else value
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v) \
            or v < 0 or (positive and v == 0):
        raise ValueError(f"{name} = {value!r} is not allowed: must be a finite number {'>' if positive else '>='} 0 (s)")
    return float(v)


def read_torque_profile(source, n_motors: int | None = None, leg_labels=None) -> tuple[PiecewiseLinear, dict]:
    """Read a torque profile: ``(table, info)``.

    ``source``: a JSON file path or the decoded dict ::

        {"t_s": [t_0, …, t_K],                      # knot times (s), non-decreasing; a repeated time is a jump
         "torque_Nm": [[τ_0 … τ_K] per motor]        # or {"<motor index or leg label>": [τ_0 … τ_K], …}
         "interpolation": "linear" | "zoh",          # optional, default linear
         "t_release_s": 1.5}                         # optional

    Motors missing from a dict are zero.  ``info`` holds ``t_release_s`` (given, or the end of the last
    interval at peak total torque) and the file's other top-level entries (``parameters``, ``metrics``…).
    """
    path = None
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        try:
            with open(path, "rb") as fh:
                data = json.loads(fh.read().decode("utf-8-sig"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"torque profile {path}: not valid JSON ({exc})") from None
    else:
        data = source
    where = f"torque profile {path}" if path else "torque profile"
    if not isinstance(data, dict) or "t_s" not in data or "torque_Nm" not in data:
        raise ValueError(f"{where}: needs the keys 't_s' (knot times, s) and 'torque_Nm' (per motor, N·m)")
    try:
        t = np.asarray(data["t_s"], float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{where}: 't_s' must be a list of numbers (s)") from None
    if t.size < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0) or t[0] < 0:
        raise ValueError(f"{where}: 't_s' must be finite, non-decreasing and start at >= 0 s")
    raw = data["torque_Nm"]
    n = n_motors
    if isinstance(raw, dict):
        if n is None:
            raise ValueError(f"{where}: a 'torque_Nm' dict needs the number of motors")
        U = np.zeros((t.size, n))
        labels = list(leg_labels or [])
        for key, vals in raw.items():
            k = labels.index(key) if key in labels else (int(key) if str(key).isdigit() else None)
            if k is None or not 0 <= k < n:
                raise ValueError(f"{where}: motor {key!r} is not allowed: use 0..{n - 1} or a leg label "
                                 f"{labels}")
            U[:, k] = _row(where, key, vals, t.size)
    else:
        rows = list(raw) if isinstance(raw, (list, tuple)) else None
        if rows is None or (n is not None and len(rows) != n):
            raise ValueError(f"{where}: 'torque_Nm' must be {n if n is not None else 'one'} list(s) of "
                             f"{t.size} torques (one per motor)")
        U = np.column_stack([_row(where, k, r, t.size) for k, r in enumerate(rows)])
    interp = data.get("interpolation", "linear")
    if interp not in ("linear", "zoh"):
        raise ValueError(f"{where}: interpolation = {interp!r} is not allowed: 'linear' or 'zoh'")
    if interp == "zoh":  # hold each value up to the next knot: jumps at every inner knot
        tt = np.repeat(t, 2)[1:]
        U = np.repeat(U, 2, axis=0)[:-1]
        t = tt
    table = PiecewiseLinear(t, U)
    tot = np.abs(U).sum(axis=1)
    peak = np.where(tot >= tot.max() * (1 - 1e-12))[0]
    t_rel = data.get("t_release_s")
    if t_rel is None:
        t_rel = float(t[int(peak[-1])])  # the last knot at peak total torque: the release starts there
    elif isinstance(t_rel, bool) or not isinstance(t_rel, (int, float)) or not t[0] <= t_rel <= t[-1]:
        raise ValueError(f"{where}: t_release_s = {t_rel!r} is not allowed: must be a time in "
                         f"[{t[0]:g}, {t[-1]:g}] s")
    info = {k: v for k, v in data.items() if k not in ("t_s", "torque_Nm")}
    info.update({"t_release_s": float(t_rel), "source": path, "interpolation": interp})
    return table, info


def _row(where, key, vals, n):
    try:
        r = np.asarray(vals, float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{where}: torques of motor {key!r} must be numbers (N·m)") from None
    if r.size != n or not np.all(np.isfinite(r)):
        raise ValueError(f"{where}: motor {key!r} needs {n} finite torques (one per knot time), got {r.size}")
    return r


def static_estimate(params: Params, torque: float, face, model) -> dict:
    """The report's static jump-height estimate ``h = U sin θ / (m g)`` (eq 2.19) by form finding with the
    three-support boundary condition (chapter 2), for this topology, fidelity and torque on ``face``."""
    from ..statics import formfind

    r = formfind(params, torque, fidelity=model.fidelity, face=tuple(face), topology=model.topology)
    fig = lambda v: float(v) if (v is not None and r.valid and math.isfinite(v)) else None  # noqa: E731
    return {"h_estimate_m": fig(r.h_estimate_m), "U_J": fig(r.U_J), "theta_deg": r.theta_deg,
            "status": r.status, "bc": "support", "torque_Nm": float(torque), "equation": "2.19"}


# ------------------------------------------------------------------------------------------------ result
@dataclass
class JumpTrajectory:
    """A jump's dense output and geometry — what plots and animations need, without the model.

    Arrays are indexed by output sample first: ``t`` (N, s), ``q``/``v`` (N × nq), ``u`` (N × nu, N·m),
    ``com``/``com_vel`` (N × 3), ``joint_angles`` (N × n_legs, rad), ``joints`` (N × n_legs × 3, joint
    positions, m), ``cable_tension``/``cable_taut`` (N × n_cables), ``energy`` (term → N, J), ``dissipated``
    (mechanism → N, cumulative J), ``motor_work`` (N × nu, cumulative J), ``power_residual`` (N, J).
    Topology: ``legs``, ``bars``, ``cables`` (node index pairs), ``n_end`` end nodes (the first nodes of
    ``q``), labels.  ``meta``: the JSON summary (metrics, protocol, parameters)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    joint_angles: np.ndarray
    joints: np.ndarray
    cable_tension: np.ndarray
    cable_taut: np.ndarray
    energy: dict
    dissipated: dict
    motor_work: np.ndarray
    power_residual: np.ndarray
    legs: np.ndarray
    bars: np.ndarray
    cables: np.ndarray
    n_end: int
    node_labels: tuple
    leg_labels: tuple
    events: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    @property
    def end_nodes(self) -> np.ndarray:
        """End-node positions (N × n_end × 3, m)."""
        return self.q[:, :3 * self.n_end].reshape(len(self.t), self.n_end, 3)

    @property
    def metrics(self) -> dict:
        return self.meta.get("metrics", {})


@dataclass
class JumpResult:
    """A simulated jump: ``sim`` (the :class:`~el_tensegrity.sim.SimulationResult`), ``metrics`` (the figures
    of :func:`~el_tensegrity.scenarios.metrics.jump_metrics`), ``protocol`` (what was run), the ``model``,
    its parameter vector ``p``, the :class:`Params` (None when given as a vector) and ``timing`` (s)."""

    sim: SimulationResult
    metrics: dict
    protocol: dict
    model: object
    p: np.ndarray
    params: Params | None
    timing: dict

    def summary(self) -> dict:
        """The JSON record: protocol, model, metrics, power balance, solver statistics, timing."""
        s = self.sim
        return jsonable({
            "el_tensegrity": __version__,
            "protocol": self.protocol,
            "model": {"topology": self.model.topology.name, "fidelity": self.model.fidelity,
                      "cable_law": self.model.cable_law, "ground": self.model.ground,
                      "member_contact": self.model.member_contact},
            "parameters": self.params.to_dict() if self.params is not None else None,
            "metrics": self.metrics,
            "power_balance_residual_J": s.power_balance_residual_J,
            "power_balance_relative": s.power_balance_relative,
            "energy_scale_J": s.energy_scale,
            "solver": dict(s.stats),
            "timing_s": self.timing,
        })

    def table(self) -> str:
        """The terminal table (see :func:`format_jump_table`)."""
        return format_jump_table(self.summary())

    def save_json(self, path, extra: dict | None = None) -> Path:
        """Write :meth:`summary` (plus ``extra``) as JSON, atomically."""
        write_json_atomic(path, {**self.summary(), **(extra or {})})
        return Path(path)

    def trajectory(self) -> JumpTrajectory:
        """The dense output with the geometry for plots and animations (joint positions evaluated for every
        sample: the ``lumped`` model has no joint nodes)."""
        s, m = self.sim, self.model
        N = s.t.size
        if m.topology.n_legs:
            J = m["joint_positions"].map(N)(s.q.T, self.p.reshape(-1, 1)).full()
            J = J.reshape(m.topology.n_legs, N, 3).transpose(1, 0, 2)
        else:
            J = np.zeros((N, 0, 3))
        topo = m.topology
        return JumpTrajectory(
            t=s.t, q=s.q, v=s.v, u=s.u, com=s.com, com_vel=s.com_vel, joint_angles=s.joint_angles, joints=J,
            cable_tension=s.cable_tension, cable_taut=s.cable_taut, energy=dict(s.energy),
            dissipated=dict(s.dissipated), motor_work=s.motor_work, power_residual=s.power_residual,
            legs=np.array(topo.legs, int).reshape(-1, 2), bars=np.array(topo.bars, int).reshape(-1, 2),
            cables=np.array(topo.cables, int).reshape(-1, 2), n_end=m.n_end,
            node_labels=tuple(topo.short_node_labels), leg_labels=tuple(topo.leg_labels),
            events=[{"kind": e["kind"], "t": e["t"], "com_z": e["com_z"]} for e in s.events], meta=self.summary())

    def save_trajectory(self, path) -> Path:
        """The trajectory as ``.npz`` (everything :func:`load_trajectory` needs to plot and animate it) or
        ``.csv`` (one row per output sample: time, q, v, u, COM, energies, dissipation, motor work)."""
        return save_trajectory(self.trajectory(), path)


def _suffix(path) -> str:
    suf = Path(path).suffix.lower()
    if suf not in TRAJECTORY_SUFFIXES:
        raise ValueError(f"trajectory file {os.fspath(path)!r} is not allowed: the suffix must be one of "
                         f"{', '.join(TRAJECTORY_SUFFIXES)}")
    return suf


def save_trajectory(traj: JumpTrajectory, path) -> Path:
    """Write ``traj`` to ``path`` (``.npz`` or ``.csv``), atomically."""
    suf = _suffix(path)
    if suf == ".npz":
        arrays = {k: getattr(traj, k) for k in ("t", "q", "v", "u", "com", "com_vel", "joint_angles", "joints",
                                                "cable_tension", "cable_taut", "motor_work", "power_residual",
                                                "legs", "bars", "cables")}
        arrays.update({f"energy__{k}": v for k, v in traj.energy.items()})
        arrays.update({f"dissipated__{k}": v for k, v in traj.dissipated.items()})
        header = {"format": "el_tensegrity jump trajectory", "version": 1, "n_end": traj.n_end,
                  "node_labels": list(traj.node_labels), "leg_labels": list(traj.leg_labels),
                  "events": traj.events, "meta": traj.meta}
        arrays["header_json"] = np.array(json.dumps(jsonable(header)))
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        return Path(path)
    cols, names = [traj.t], ["t_s"]
    n_nodes = traj.q.shape[1] // 3
    labels = list(traj.node_labels) + [f"j{k + 1}" for k in range(n_nodes - len(traj.node_labels))]
    for key, arr, unit in (("q", traj.q, "m"), ("v", traj.v, "m_per_s")):
        for i in range(n_nodes):
            for c, ax in enumerate("xyz"):
                cols.append(arr[:, 3 * i + c])
                names.append(f"{key}_{labels[i]}_{ax}_{unit}")
    for k, lab in enumerate(traj.leg_labels[:traj.u.shape[1]]):
        cols.append(traj.u[:, k])
        names.append(f"u_{lab}_Nm")
    for c, ax in enumerate("xyz"):
        cols.append(traj.com[:, c])
        names.append(f"com_{ax}_m")
    for k, v in traj.energy.items():
        cols.append(v)
        names.append(f"energy_{k}_J")
    for k, v in traj.dissipated.items():
        cols.append(v)
        names.append(f"dissipated_{k}_J")
    for k, lab in enumerate(traj.leg_labels[:traj.motor_work.shape[1]]):
        cols.append(traj.motor_work[:, k])
        names.append(f"motor_work_{lab}_J")
    cols.append(traj.power_residual)
    names.append("power_residual_J")
    buf = _io.StringIO()
    np.savetxt(buf, np.column_stack(cols), delimiter=",", fmt="%.10g", header=",".join(names), comments="")
    write_text_atomic(path, buf.getvalue())
    return Path(path)


def load_trajectory(path) -> JumpTrajectory:
    """Read a trajectory written by :meth:`JumpResult.save_trajectory` as ``.npz``, or the JSON written
    beside it (its ``files.trajectory`` entry names the NPZ)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        try:
            d = json.loads(path.read_text(encoding="utf-8-sig"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from None
        npz = (d.get("files") or {}).get("trajectory_npz")
        if not npz:
            raise ValueError(f"{path} names no NPZ trajectory (files.trajectory_npz); write one with "
                             f"el-tensegrity jump --trajectory FILE.npz (or --out DIR)")
        p = Path(npz)
        return load_trajectory(p if p.is_absolute() else path.parent / p.name if not p.exists() else p)
    if path.suffix.lower() != ".npz":
        raise ValueError(f"{os.fspath(path)!r} is not allowed: give the .npz trajectory of a jump (or its .json); "
                         f"a CSV trajectory has no geometry to draw")
    try:
        z = np.load(path, allow_pickle=False)
        header = json.loads(str(z["header_json"]))
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{os.fspath(path)}: not an el_tensegrity jump trajectory ({exc})") from None
    if header.get("format") != "el_tensegrity jump trajectory":
        raise ValueError(f"{os.fspath(path)}: not an el_tensegrity jump trajectory")
    energy = {k.split("__", 1)[1]: z[k] for k in z.files if k.startswith("energy__")}
    diss = {k.split("__", 1)[1]: z[k] for k in z.files if k.startswith("dissipated__")}
    return JumpTrajectory(
        t=z["t"], q=z["q"], v=z["v"], u=z["u"], com=z["com"], com_vel=z["com_vel"], joint_angles=z["joint_angles"],
        joints=z["joints"], cable_tension=z["cable_tension"], cable_taut=z["cable_taut"], energy=energy,
        dissipated=diss, motor_work=z["motor_work"], power_residual=z["power_residual"], legs=z["legs"],
        bars=z["bars"], cables=z["cables"], n_end=int(header["n_end"]), node_labels=tuple(header["node_labels"]),
        leg_labels=tuple(header["leg_labels"]), events=header.get("events", []), meta=header.get("meta", {}))


# ------------------------------------------------------------------------------------------------ the jump
def jump(params=None, *, release: bool = False, torque: float | None = None, face=None, ramp: float | None = None,
         hold: float | None = None, after: float | None = None, torque_profile=None, legs=None, model=None,
         fidelity: str = "jointed", mode: str = "compiled", rtol: float = 1e-6, atol=1e-9, x0=None,
         min_flight: float = MIN_FLIGHT_S, static: bool = True, progress: bool = False, **simulate_kw) -> JumpResult:
    """Simulate one jump of the robot and compute its figures (module docstring: the protocols).

    Parameters
    ----------
    params : a :class:`Params`, a preset name (``"optimal"``, ``"standard"``), a TOML path, or a runtime
        parameter vector ``p`` of ``model``; None = the ``optimal`` preset (report table 2.2).
    release : the release jump (from the held compressed state) instead of the standard jump.
    torque : τ (N·m) on the face's jumping pair; default ``motor_torque_Nm``; at most ``motor_torque_limit_Nm``.
    face : the rest face (3 node indices, 0-based), an open face; default the topology's rest face.
    ramp, hold, after : protocol durations (s): 0.5, 1.0, 1.0 (``ramp``/``hold`` not with ``release``).
    torque_profile : a torque-profile JSON path or dict (:func:`read_torque_profile`), replayed from rest.
    legs : the legs (0-based indices) that carry the torque of the standard jump; default the face's jumping
        pair (e.g. one leg for the report's re-orientation jump, all three legs of a prism).
    model : a model with ground contact (default: the icosahedron, ``fidelity``, built and cached).
    mode, rtol, atol, simulate_kw : passed to :func:`~el_tensegrity.sim.simulate`.
    x0 : the start state ``[q; v]`` instead of the rest state (for the standard jump and profiles); the rest
        reference of the figures (COM height, stored energy) is then ``x0``.
    min_flight : the one-flight rule's minimum airborne time (s), default 5 ms.
    static : compute the report's static estimate (eq 2.19) beside the simulated apex (needs ``Params``).
    progress : one progress line per long step on stderr (:func:`el_tensegrity.progress.activity`).
    """
    t_wall = time.perf_counter()
    min_flight = check_min_flight(min_flight)
    if release and torque_profile is not None:
        raise ValueError("release = True and torque_profile are not allowed together: a profile defines its "
                         "own release")
    if (release or torque_profile is not None) and (ramp is not None or hold is not None):
        raise ValueError("ramp and hold are not allowed with a release jump or a torque profile (they belong to "
                         "the standard jump's protocol)")
    if torque_profile is not None and torque is not None:
        raise ValueError("torque and torque_profile are not allowed together: the profile gives the torques")
    ramp = _duration("ramp", ramp, DEFAULT_RAMP_S)
    hold = _duration("hold", hold, DEFAULT_HOLD_S)
    after = _duration("after", after, DEFAULT_AFTER_S, positive=True)
    if not release and torque_profile is None and ramp + hold <= 0:
        raise ValueError(f"ramp + hold = {ramp + hold} s is not allowed: the torque needs time to build up "
                         f"(use release=True to start from the held compressed state)")
    par = None if isinstance(params, np.ndarray) else _resolve_params(params)
    if model is None:
        with activity(f"building the {fidelity} model", enabled=progress):
            model = build_model(icosahedron(), fidelity, ground=True)
    if not model.ground:
        raise ValueError("model has no ground contact: build it with build_model(..., ground=True) to jump")
    topo = model.topology
    face = tuple(int(i) for i in (topo.default_face if face is None else face))
    if legs is None:
        pair = _pair(model, face)
    else:
        pair = tuple(int(k) for k in legs)
        if not pair or any(not 0 <= k < model.nu for k in pair) or len(set(pair)) != len(pair):
            raise ValueError(f"legs = {legs!r} is not allowed: give distinct leg indices 0..{model.nu - 1}")
        if release:
            raise ValueError("legs is not allowed with release = True: the held compressed state is found "
                             "with the torque on the face's jumping pair")
    if x0 is not None and release:
        raise ValueError("x0 is not allowed with release = True: the release jump starts from the held "
                         "compressed state")
    p = np.asarray(params, float).ravel() if par is None else model.parameters(par)
    timing = {}

    # --------------------------------------------------------------- the protocol
    if torque_profile is not None:
        table, info = read_torque_profile(torque_profile, model.nu, topo.leg_labels)
        limit = float(model.layout.unpack(p)["motor_torque_limit"][0])
        peak = float(np.abs(table.U).max())
        check_torque(peak, limit, "torque profile peak")
        u0 = table(float(table.t[0]), "right")
        tau0 = _pair_torque(u0, pair, "the torque profile's first knot", model)
        torque = _pair_torque(table.U[np.argmax(np.abs(table.U).sum(axis=1))], pair, None, model)
        t_rel = info["t_release_s"]
        t_end = float(table.t[-1]) + after
        kind = "profile"
    else:
        p, torque = _checked_pvec(model, p, torque)
        info = {}
        tau0 = torque if release else 0.0
        if release:
            table, t_rel, t_end, kind = None, 0.0, after, "release"
        else:
            table, t_rel = jump_actuation(model, face, torque, ramp, hold, p=p, legs=legs)
            t_end, kind = t_rel + after, "standard"
    t0 = time.perf_counter()
    if x0 is None:
        with activity(f"rest state on face {_face_label(topo, face)}", enabled=progress):
            x_rest = rest_state(model, p, face, 0.0, mode=mode)
            x0 = x_rest if not tau0 else rest_state(model, p, face, tau0, mode=mode)
    else:
        x0 = np.asarray(x0, float).ravel()
        if x0.size != model.nx or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 must be {model.nx} finite numbers (q then v), got {x0.size} entries")
        x_rest = x0
    timing["rest_state_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    with activity(f"simulating the {kind} jump ({t_end:.3g} s of motion)", enabled=progress):
        sim = simulate(model, p, x0, table, (0.0, t_end), mode=mode, rtol=rtol, atol=atol, **simulate_kw)
    timing["simulate_s"] = time.perf_counter() - t0

    # --------------------------------------------------------------- figures
    t0 = time.perf_counter()
    est = None
    if static and par is not None and torque and legs is None:
        with activity("static estimate (form finding, eq 2.19)", enabled=progress):
            est = static_estimate(par, torque, face, model)
    timing["static_estimate_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    metrics = jump_metrics(model, p, sim, None, t_rel, x_rest=x_rest, min_flight=min_flight,
                           static_estimate=est)
    timing["metrics_s"] = time.perf_counter() - t0
    timing["total_s"] = time.perf_counter() - t_wall
    protocol = {"kind": kind, "face": list(face), "face_labels": [topo.short_node_labels[i] for i in face],
                "jumping_legs": list(pair), "jumping_leg_labels": [topo.leg_labels[k] for k in pair],
                "torque_Nm": float(torque), "ramp_s": ramp if kind == "standard" else None,
                "hold_s": hold if kind == "standard" else None, "release_time_s": float(t_rel), "after_s": after,
                "duration_s": float(t_end), "min_flight_s": min_flight, "mode": mode, "rtol": rtol,
                "atol": atol, "torque_profile": info or None}
    return JumpResult(sim=sim, metrics=metrics, protocol=protocol, model=model, p=p, params=par, timing=timing)


def _pair_torque(u, pair, what, model) -> float:
    """The common torque of the jumping pair in ``u`` (all other motors zero), else an error naming ``what``."""
    u = np.asarray(u, float).ravel()
    others = [k for k in range(u.size) if k not in pair]
    if np.any(u[others] != 0) or u[pair[0]] != u[pair[1]]:
        if what is None:
            return float(np.abs(u).max())
        labels = model.topology.leg_labels
        raise ValueError(f"{what} = {np.round(u, 6).tolist()} N·m is not allowed: a replayed profile starts from "
                         f"rest (all zero) or from the held compressed state (equal torques on the jumping pair "
                         f"{labels[pair[0]]}, {labels[pair[1]]} only)")
    return float(u[pair[0]])


def _face_label(topo, face) -> str:
    return "{" + ", ".join(topo.short_node_labels[i] for i in face) + "}"


# ------------------------------------------------------------------------------------------------ the table
def _cm(v):
    return "—" if v is None else f"{v * 100:.2f} cm"


def _deg(a):
    """An angle in (−180°, 180°] for display."""
    a = (a + 180.0) % 360.0 - 180.0
    return 180.0 if a <= -180.0 + 5e-2 else a


def _num(v, nd=3):
    return f"{round(v, nd) + 0.0:.{nd}f}"  # no "-0.000"


def format_jump_table(s: dict) -> str:
    """The terminal table of a jump summary (:meth:`JumpResult.summary`, or its JSON read back)."""
    pr, m = s["protocol"], s["metrics"]
    mdl = s.get("model", {})
    lines = []
    head = {"standard": "standard jump", "release": "release jump", "profile": "torque-profile jump"}[pr["kind"]]
    legs = ", ".join(pr["jumping_leg_labels"])
    lines.append(f"el-tensegrity jump: {head} — {mdl.get('topology', '')} {mdl.get('fidelity', '')}, "
                 f"face {{{', '.join(pr['face_labels'])}}}, legs {legs}, τ = {pr['torque_Nm']:.4g} N·m")
    if pr["kind"] == "standard":
        lines.append(f"  protocol: ramp {pr['ramp_s']:g} s, hold {pr['hold_s']:g} s, release at "
                     f"{pr['release_time_s']:.3f} s, {pr['after_s']:g} s after; {pr['mode']} IDAS rtol {pr['rtol']:g}")
    elif pr["kind"] == "release":
        lines.append(f"  protocol: release from the held compressed state at t = 0, {pr['after_s']:g} s; "
                     f"{pr['mode']} IDAS rtol {pr['rtol']:g}")
    else:
        src = (pr.get("torque_profile") or {}).get("source") or "(dict)"
        lines.append(f"  protocol: torque profile {src}, release at {pr['release_time_s']:.4f} s, "
                     f"{pr['after_s']:g} s after the last knot; {pr['mode']} IDAS rtol {pr['rtol']:g}")
    rows = []

    def row(name, value, note=""):
        rows.append((name, value, note))

    if not m["took_off"]:
        row("take-off", "none", f"no airborne phase of ≥ {m['min_flight_s'] * 1e3:g} ms after the release")
        row("apex COM rise above rest", _cm(m["apex_rise_m"]), "highest COM after the release (not a flight)")
    else:
        apex_note = f"COM {m['apex_com_height_m'] * 100:.2f} cm at {m['apex_time_s']:.4f} s (rest " \
                    f"{m['rest_com_height_m'] * 100:.2f} cm)"
        if not m["apex_reached"]:
            apex_note += ("; the COM still rose at touch-down" if m["landed"] else
                          "; predicted: the run ended before the apex")
        row("apex COM rise above rest", _cm(m["apex_rise_m"]), apex_note)
        row("max clearance of the lowest point", _cm(m["clearance_m"]), f"at {m['clearance_time_s']:.4f} s")
        row("horizontal COM distance at apex", _cm(m["distance_apex_m"]))
        if m["landed"]:
            row("horizontal COM distance at landing", _cm(m["distance_landing_m"]),
                "" if m["heading_deg"] is None else f"heading {_deg(m['heading_deg']):.1f}° (world frame, from +x "
                                                    f"towards +y)")
            to = "start" if m["take_off_time_s"] is None else f"{m['take_off_time_s']:.4f} s"
            row("flight time", f"{m['flight_time_s']:.3f} s", f"take-off {to} → touch-down {m['touch_down_time_s']:.4f} s")
        else:
            row("horizontal COM distance at landing", "—", "still airborne at the end of the run")
            row("flight time", "—", "still airborne at the end of the run")
        v = m["take_off_velocity_m_s"]
        hd = "" if m["take_off_heading_deg"] is None else f", heading {_deg(m['take_off_heading_deg']):.1f}°"
        row("take-off velocity (COM)", f"{m['take_off_speed_m_s']:.3f} m/s",
            f"{m['take_off_angle_deg']:.1f}° above horizontal{hd} (v = {_num(v[0])}, {_num(v[1])}, {_num(v[2])} m/s)")
    if "stored_energy_J" in m:
        t = m["stored_energy_terms_J"]
        row("energy stored before release U", f"{m['stored_energy_J']:.2f} J",
            f"torsion {t['torsion']:.2f} J + cables {t['cable']:.2f} J (eq 2.15–2.17)")
        eff = m.get("efficiency")
        row("efficiency η = m g h_apex / U", "—" if eff is None else f"{eff * 100:.2f} %",
            f"m = {m['mass_kg']:.3f} kg")
    est = m.get("static_estimate")
    if est is not None:
        h = est.get("h_estimate_m")
        ratio = m.get("apex_rise_over_static")
        row("static estimate h = U sin θ/(m g)", _cm(h) if h is not None else f"— ({est['status']})",
            f"eq 2.19, support BC, U = {est['U_J']:.2f} J, θ = {est['theta_deg']:.1f}°" if h is not None else "")
        if ratio is not None:
            row("simulated apex rise / static estimate", f"{ratio:.3f}", "eq 2.19 turns all of U into height: "
                "it is not the jump height")
    nb = m.get("bounces") or []
    row("short bounces (not the flight)", str(len(nb)),
        "; ".join(f"{b['t_start']:.4f} s, {b['duration_s'] * 1e3:.1f} ms" if b["duration_s"] is not None
                  else f"{b['t_start']:.4f} s (unfinished)" for b in nb[:4]) + (" …" if len(nb) > 4 else ""))
    hops = m.get("hops") or []
    if hops:
        row("later hops (after landing)", str(len(hops)),
            "; ".join(f"{h['t_start']:.3f} s" + (f", {h['duration_s']:.3f} s" if h["duration_s"] else "")
                      + f", clearance {h['clearance_m'] * 100:.1f} cm" for h in hops[:3]))
    w = max(len(r[0]) for r in rows)
    wv = max(len(r[1]) for r in rows)
    lines.append("")
    lines += [f"  {n:<{w}}  {v:>{wv}}  {note}".rstrip() for n, v, note in rows]

    # energy budget
    bud = m.get("budget") or {}
    if bud:
        names = [k for k in ("release", "take_off", "apex") if k in bud]
        heads = {"release": "to release", "take_off": "to take-off", "apex": "to apex"}
        lines.append("")
        lines.append(f"  {'energy budget (J), from t = 0':<34}" + "".join(f"{heads[k]:>13}" for k in names))
        lines.append(f"  {'':<34}" + "".join(f"{bud[k]['t_s']:>11.4f} s" for k in names))

        def brow(label, get):
            lines.append(f"  {label:<34}" + "".join(f"{get(bud[k]):>13.3f}" for k in names))

        brow("motor work W", lambda b: b["motor_work_J"])
        order = ["torsion", "cable", "barrier", "roll", "gravity", "ground", "member_contact", "kinetic_com",
                 "kinetic_internal"]
        nice = {"torsion": "Δ torsion springs", "cable": "Δ cables", "barrier": "Δ joint-limit barrier",
                "roll": "Δ roll springs", "gravity": "Δ gravity", "ground": "Δ ground (elastic)",
                "member_contact": "Δ member contact (elastic)", "kinetic_com": "Δ kinetic: COM translation",
                "kinetic_internal": "Δ kinetic: rotation + vibration"}
        for k in order:
            if k in bud[names[0]]["delta_energy_J"]:
                brow(nice[k], lambda b, k=k: b["delta_energy_J"][k])
        for k in DISSIPATION_TERMS:
            if k in bud[names[0]]["dissipated_J"]:
                brow(f"dissipated: {k.replace('_', ' ')}", lambda b, k=k: b["dissipated_J"][k])
        brow("residual W − ΔE − D", lambda b: b["residual_J"])
    lines.append("")
    lines.append(f"  power balance max |E − E0 + D − W| = {s['power_balance_residual_J']:.2e} J "
                 f"({s['power_balance_relative']:.1e} of the energy scale {s['energy_scale_J']:.3g} J); "
                 f"{s['solver'].get('n_steps')} IDAS steps"
                 + {"sundials": " (C SUNDIALS backend)", "casadi": " (CasADi's IDAS)"}.get(s["solver"].get("backend"), ""))
    tm = s.get("timing_s", {})
    if tm:
        lines.append(f"  wall {tm.get('total_s', 0):.2f} s (rest state {tm.get('rest_state_s', 0):.2f} s, simulation "
                     f"{tm.get('simulate_s', 0):.2f} s, static estimate {tm.get('static_estimate_s', 0):.2f} s)")
    return "\n".join(lines)
