r"""Decision-and-actuation controller (report sec. 4.4): wait until the robot is static, look at the face it
stands on, jump with the right legs, repeat.

The report's Simscape controller has two parts, and so has :class:`DecisionController`:

* **decision** — at every time step it checks whether the robot's movement is below a threshold (the robot
  is *static*); if so, it takes the three end nodes with the lowest z, and if two of their legs are
  parallel it jumps with that pair (2-legged jumping mode), otherwise with one leg (re-orientation);
* **actuation** — the chosen legs' torque rises linearly from 0 to τ over ``ramp`` s (the report: "the
  torque is gradually applied to the joint in the span of half a second"), optionally holds, and is set
  to zero again: the torsion springs release and the robot jumps.  A *release delay* between the two legs
  of a pair steers the 2-legged jump (the report has the option and sets it to zero).  The controller is
  then *idle* again and jumps the next time the robot is static.

Static detection (all thresholds are fields of :class:`StaticThresholds`)
-------------------------------------------------------------------------
The robot is static at a sample when

* its kinetic energy ``T = ½ vᵀ M v ≤ kinetic_energy_J`` (default 0.02 J: the 3.98 kg robot moving as a
  whole at 10 cm/s),
* the fastest node (end nodes and joints) moves at ``≤ node_speed_m_s`` (default 0.2 m/s), and
* the three lowest end nodes all touch the ground: ``z ≤ contact_height_m`` (default 2 mm; a resting
  foot sinks ~0.2–0.3 mm into the penalty ground) — a robot rocking on an edge has only two,

and all three have held for ``dwell_s`` (default 0.3 s: a robot rocking on an edge or rolling slowly passes
through low speeds at its turning points, for much less than that).  Checks start ``refractory_s``
(default 0.3 s) after the last release, so a jump is never re-triggered before it has taken off.

Why these values: with the default (light) damping a landed robot standing on three feet keeps swaying
on its cables at 2–3 Hz with a few millimetres of amplitude for 5–10 s and more (measured after 2-legged
jumps and a roll, optimal preset, imperfect robot: T between 2e-3 and 1.5e-2 J, node speeds 0.05–0.18 m/s,
the feet still).  That is the structure vibrating, not the robot moving: a controller that waited for it to
die out would hardly ever jump again, and a real robot would not wait for it.  The contact condition,
not the speeds, is what tells a robot that stands from one that rocks on an edge or rolls.  The
regularised friction also lets resting feet creep at ≲ 1 cm/s (docs/simulation.md).

The support face
----------------
The three lowest *end* nodes (joints are not vertices of the hull) are looked up among the topology's hull
faces (:meth:`~el_tensegrity.topology.Topology.faces`).  If they do not form one (the robot leans on an
edge and a joint, say), the hull face whose outward normal, evaluated with the current node positions,
points most nearly straight down is taken instead (``Decision.face_source = "normal"``).

* **Open face** (two cable edges and a parallel-pair gap, :meth:`~el_tensegrity.topology.Topology.open_faces`)
  — its jumping pair (:meth:`~el_tensegrity.topology.Topology.jumping_pair`) is on the ground: mode
  ``"two-leg"``, both legs of the pair, torque ``torque``.
* **Closed face** (three cables): no pair is on the ground, each face node belongs to a different leg:
  mode ``"one-leg"``, torque ``one_leg_torque``.  The report chooses the leg "arbitrarily".  Here the
  choice follows what the leg does: releasing the leg whose end node is vertex ``a`` of the face ``(a, b,
  c)`` pushes that corner up and rolls the robot over the *opposite* edge ``(b, c)`` (measured on the
  optimal preset, jointed, closed face {1, 4, 9}: firing leg 1–7 rolls it over edge {4, 9} onto the open
  face {4, 9, 11}).  Every closed face of the icosahedron is bordered by three open faces (each of the 24
  cables is an edge of exactly one closed and one open face), so one roll always ends on an open face,
  ready for a 2-legged jump.  Which edge:

  - ``one_leg_rule="nearest-edge"`` (default): the edge nearest to the ground projection of the centre of
    mass — the lowest tipping barrier, so a fixed torque most reliably rolls the robot exactly once; ties
    (a perfect robot on a closed face has three equal edges) go to the lowest leg index;
  - ``one_leg_rule="heading"``: the edge whose outward direction (from the face centroid to the edge
    midpoint, horizontal) is closest to ``heading`` (radians in the ground plane, from +x towards +y) —
    the re-orientation roll then also moves the robot towards a goal.

  ``one_leg_torque`` (default 30 N·m) is smaller than the 2-legged torque: on the optimal preset 20 N·m
  does not roll the robot, 30 N·m rolls it once onto the open face, 40 N·m twice (onto the next closed
  face) and 50 N·m makes it hop onto a far closed face.

Release and steering
--------------------
Decision at ``t_d``: every chosen leg's torque is ``τ (t − t_d)/ramp`` for ``t_d ≤ t < t_d + ramp``, then
``τ`` until ``t_r = t_d + ramp + hold``.  In the 2-legged mode the pair ``(a, b)`` (``a < b``, the order of
:meth:`~el_tensegrity.topology.Topology.jumping_pair`) is released at ``t_r`` and ``t_r + |release_delay|``:
``release_delay > 0`` releases leg ``a`` first, ``< 0`` leg ``b`` first, ``0`` both together.  Torques are
N·m, positive closes the joint (decreases α), as everywhere in :mod:`el_tensegrity.control`.

Use
---
``ctrl = DecisionController(model, p)`` is a policy ``u = ctrl(t, q, v)`` with internal state (phase,
timers, the list of :attr:`~DecisionController.decisions`), usable as ``simulate(model, p, x0,
actuation=ctrl, ...)``.  It must see non-decreasing times (``reset()`` to reuse it).  The same state
machine runs on a whole dense output with :meth:`DecisionController.scan`, and every decision's torque is
available as an exact knot table (:meth:`Decision.table`) — :func:`el_tensegrity.scenarios.multijump.multi_jump`
uses both, so that the integrator gets the ramp and the releases as knots instead of a zero-order hold
(which costs a chunk per control interval).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .actuation import PiecewiseLinear

__all__ = ["StaticThresholds", "Decision", "DecisionController", "SupportFace", "MODES", "ONE_LEG_RULES",
           "support_face", "kinetic_energies", "node_speeds"]

#: The jump modes: both legs of the grounded parallel pair, or one leg (re-orientation from a closed face).
MODES = ("two-leg", "one-leg")
#: How the leg of a one-legged jump is chosen (see the module docstring).
ONE_LEG_RULES = ("nearest-edge", "heading")


def _check_number(name: str, value, *, lo: float = 0.0, strict: bool = False, allow_inf: bool = False) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    v = float(value) if ok else math.nan
    if not ok or math.isnan(v) or (not allow_inf and not math.isfinite(v)) or (v <= lo if strict else v < lo):
        rel = ">" if strict else ">="
        raise ValueError(f"{name} = {value!r} is not allowed: must be a finite number {rel} {lo:g}")
    return v


@dataclass(frozen=True)
class StaticThresholds:
    """When the robot counts as static (module docstring): kinetic energy (J), fastest node speed (m/s),
    height below which the three lowest end nodes count as touching the ground (m), and how long all
    three conditions must hold (s)."""

    kinetic_energy_J: float = 0.02
    node_speed_m_s: float = 0.2
    contact_height_m: float = 0.002
    dwell_s: float = 0.3

    def __post_init__(self):
        _check_number("kinetic_energy_J", self.kinetic_energy_J, strict=True)
        _check_number("node_speed_m_s", self.node_speed_m_s, strict=True)
        _check_number("contact_height_m", self.contact_height_m, strict=True)
        _check_number("dwell_s", self.dwell_s)


@dataclass(frozen=True)
class SupportFace:
    """The face the robot stands on: node indices (as in the topology's hull face), ``kind`` (``"open"`` /
    ``"closed"`` / ``"other"``), ``source`` (``"lowest"``: the three lowest end nodes; ``"normal"``: the most
    downward-facing hull face) and the three lowest end nodes."""

    face: tuple
    kind: str
    source: str
    lowest: tuple


@dataclass(frozen=True)
class Decision:
    """One jump decided by the controller (times in s, torques in N·m; legs are 0-based leg indices).

    ``face``/``face_kind``/``face_source`` say where the robot stood, ``mode`` is one of :data:`MODES`,
    ``legs`` the actuated legs, ``release`` the release time of each of them, ``reason`` a sentence a person
    can read.  :meth:`torque` is the motor torque at any time, :meth:`table` the same as exact knots."""

    index: int
    t: float
    face: tuple
    face_kind: str
    face_source: str
    mode: str
    legs: tuple
    torque_Nm: float
    ramp_s: float
    hold_s: float
    release: tuple
    nu: int
    reason: str = ""
    com: tuple = ()

    @property
    def t_full(self) -> float:
        """End of the ramp (full torque reached)."""
        return self.t + self.ramp_s

    @property
    def t_end(self) -> float:
        """The last release."""
        return max(self.release)

    def torque(self, t: float) -> np.ndarray:
        """Torque of every motor at ``t`` (right-continuous: a leg is released *at* its release time)."""
        u = np.zeros(self.nu)
        if t < self.t:
            return u
        level = self.torque_Nm * min((t - self.t) / self.ramp_s, 1.0) if self.ramp_s > 0 else self.torque_Nm
        for k, tr in zip(self.legs, self.release):
            if t < tr:
                u[k] = level
        return u

    def table(self) -> PiecewiseLinear:
        """The torque of this jump as a :class:`PiecewiseLinear` in absolute time (knots at the decision,
        the end of the ramp and every release; a release is a jump of the table)."""
        times = sorted({self.t, self.t_full, *self.release})
        tk, U = [], []
        for tt in times:
            left, right = self._left(tt), self.torque(tt)
            if not np.array_equal(left, right):
                tk += [tt, tt]
                U += [left, right]
            else:
                tk.append(tt)
                U.append(right)
        return PiecewiseLinear(np.array(tk), np.array(U))

    def _left(self, t: float) -> np.ndarray:
        """Limit of the torque from the left at ``t``."""
        u = np.zeros(self.nu)
        if t <= self.t:
            return u
        level = self.torque_Nm * min((t - self.t) / self.ramp_s, 1.0) if self.ramp_s > 0 else self.torque_Nm
        for k, tr in zip(self.legs, self.release):
            if t <= tr:
                u[k] = level
        return u

    def summary(self, topology=None) -> dict:
        """JSON-ready description; with ``topology``, the report's node and leg labels too."""
        d = {"index": self.index, "t_s": self.t, "face": list(self.face), "face_kind": self.face_kind,
             "face_source": self.face_source, "mode": self.mode, "legs": list(self.legs),
             "torque_Nm": self.torque_Nm, "ramp_s": self.ramp_s, "hold_s": self.hold_s,
             "release_s": list(self.release), "reason": self.reason, "com_m": list(self.com)}
        if topology is not None:
            d["face_labels"] = [topology.short_node_labels[i] for i in self.face]
            d["leg_labels"] = [topology.leg_labels[k] for k in self.legs]
        return d


# ------------------------------------------------------------------------------------------------ geometry
def kinetic_energies(M: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``T = ½ vᵀ M v`` (J) for every row of ``V`` (N × nq, or one state)."""
    V = np.atleast_2d(V)
    return 0.5 * np.einsum("ij,jk,ik->i", V, M, V)


def node_speeds(V: np.ndarray) -> np.ndarray:
    """Speed of every node (m/s), N × n_nodes, for rows of node velocities ``V`` (N × nq)."""
    V = np.atleast_2d(V)
    return np.linalg.norm(V.reshape(V.shape[0], -1, 3), axis=2)


def support_face(topology, q, *, faces=None, open_set=None, closed_set=None) -> SupportFace:
    """The face the robot stands on in configuration ``q`` (see the module docstring).  The optional
    arguments are the topology's faces and the frozensets of its open and closed faces (precomputed by the
    controller, which calls this often)."""
    faces = topology.faces() if faces is None else faces
    open_set = {frozenset(f) for f in topology.open_faces()} if open_set is None else open_set
    closed_set = {frozenset(f) for f in topology.closed_faces()} if closed_set is None else closed_set
    X = np.asarray(q, float).ravel()[:3 * topology.n_nodes].reshape(-1, 3)
    lowest = tuple(int(i) for i in np.argsort(X[:, 2], kind="stable")[:3])
    by_set = {frozenset(f): f for f in faces}
    if frozenset(lowest) in by_set:
        face, source = by_set[frozenset(lowest)], "lowest"
    else:
        nz = []
        for a, b, c in faces:
            n = np.cross(X[b] - X[a], X[c] - X[a])
            nz.append(n[2] / max(np.linalg.norm(n), 1e-300))
        face, source = faces[int(np.argmin(nz))], "normal"
    fs = frozenset(face)
    kind = "open" if fs in open_set else "closed" if fs in closed_set else "other"
    return SupportFace(tuple(int(i) for i in face), kind, source, lowest)


# ------------------------------------------------------------------------------------------------ controller
@dataclass
class _State:
    phase: str = "idle"  # "idle" | "actuating"
    static_since: float | None = None
    ready_at: float = 0.0
    last_t: float = -math.inf
    current: Decision | None = None
    decisions: list = field(default_factory=list)
    static_at: float | None = None  # last time the static condition (with dwell) was met


class DecisionController:
    """The report's decision-and-actuation controller (module docstring) as a policy ``u = f(t, q, v)``.

    Parameters
    ----------
    model : the :class:`~el_tensegrity.model.Model` (its topology, mass matrix and motor count are used).
    p : runtime parameter vector (``model.parameters(params)``).
    torque : 2-legged jump torque (N·m); default the vector's ``motor_torque`` entry.
    one_leg_torque : re-orientation torque (N·m), default 30.
    ramp, hold : seconds of linear ramp 0 → τ and of holding τ before the release (report: 0.5 s, no hold).
    release_delay : seconds between the releases of the pair's two legs (sign: which leg first).
    one_leg_rule : one of :data:`ONE_LEG_RULES`; ``heading`` (rad) is used by ``"heading"``.
    thresholds : :class:`StaticThresholds`; ``refractory_s``: no static check this long after a release.
    max_jumps : stop deciding after this many jumps (None: no limit).
    t0 : time of the first sample (static checks start there).
    """

    def __init__(self, model, p, *, torque: float | None = None, one_leg_torque: float = 30.0,
                 ramp: float = 0.5, hold: float = 0.0, release_delay: float = 0.0,
                 one_leg_rule: str = "nearest-edge", heading: float | None = None,
                 thresholds: StaticThresholds | None = None, refractory_s: float = 0.3,
                 max_jumps: int | None = None, t0: float = 0.0):
        self.model = model
        self.topology = model.topology
        p = np.asarray(p, float).ravel()
        if p.size != model.layout.size:
            raise ValueError(f"p has {p.size} entries, the model's parameter vector has {model.layout.size}")
        self.p = p
        limit = self._entry("motor_torque_limit")
        if torque is None:
            torque = self._entry("motor_torque")
            if torque is None:
                raise ValueError("torque = None needs the parameter vector's motor_torque entry, which this "
                                 "model's layout does not have: give torque (N·m)")
        self.torque = _check_number("torque", torque, strict=True)
        self.one_leg_torque = _check_number("one_leg_torque", one_leg_torque, strict=True)
        for nm, val in (("torque", self.torque), ("one_leg_torque", self.one_leg_torque)):
            if limit is not None and val > limit:
                raise ValueError(f"{nm} = {val} N·m is not allowed: must be within the motor limit {limit} N·m "
                                 f"(motor_torque_limit)")
        self.ramp = _check_number("ramp", ramp)
        self.hold = _check_number("hold", hold)
        self.release_delay = float(release_delay)
        if not math.isfinite(self.release_delay):
            raise ValueError(f"release_delay = {release_delay!r} is not allowed: must be a finite number (s)")
        if one_leg_rule not in ONE_LEG_RULES:
            raise ValueError(f"one_leg_rule = {one_leg_rule!r} is not allowed: choose one of {ONE_LEG_RULES}")
        if one_leg_rule == "heading" and (heading is None or not math.isfinite(float(heading))):
            raise ValueError(f"heading = {heading!r} is not allowed with one_leg_rule='heading': give an angle "
                             f"in rad (from +x towards +y)")
        self.one_leg_rule = one_leg_rule
        self.heading = None if heading is None else float(heading)
        self.thresholds = thresholds if thresholds is not None else StaticThresholds()
        if not isinstance(self.thresholds, StaticThresholds):
            raise TypeError(f"thresholds must be a StaticThresholds, got {type(thresholds).__name__}")
        self.refractory_s = _check_number("refractory_s", refractory_s)
        if max_jumps is not None and (isinstance(max_jumps, bool) or not isinstance(max_jumps, (int, np.integer))
                                      or max_jumps < 0):
            raise ValueError(f"max_jumps = {max_jumps!r} is not allowed: must be None or an integer >= 0")
        self.max_jumps = max_jumps
        self.M = np.asarray(model.functions["mass_matrix"](p).full())
        self.nu = model.nu
        self.n_end = self.topology.n_nodes
        self._faces = self.topology.faces()
        self._open = {frozenset(f) for f in self.topology.open_faces()}
        self._closed = {frozenset(f) for f in self.topology.closed_faces()}
        self._mass_w = self.M[::3, ::3].sum(axis=1)
        self._t0 = float(t0)
        self.reset(t0)

    def _entry(self, name: str):
        try:
            return float(self.p[self.model.layout.slice(name)][0])
        except KeyError:
            return None

    # ---------------------------------------------------------------------------------------- state
    def reset(self, t0: float = 0.0) -> None:
        """Forget every decision and timer; static checks start at ``t0``."""
        self._s = _State(ready_at=float(t0))

    @property
    def phase(self) -> str:
        """``"idle"`` (waiting for the robot to be static) or ``"actuating"`` (ramp, hold, release)."""
        return self._s.phase

    @property
    def decisions(self) -> list:
        """Every :class:`Decision` taken so far, in order."""
        return list(self._s.decisions)

    @property
    def current(self) -> Decision | None:
        """The decision being actuated (None when idle)."""
        return self._s.current

    @property
    def static_at(self) -> float | None:
        """The last time the static condition (with its dwell) held — also when no jump followed (the jump
        budget was used up)."""
        return self._s.static_at

    @property
    def jumps_left(self) -> int | None:
        return None if self.max_jumps is None else self.max_jumps - len(self._s.decisions)

    # ---------------------------------------------------------------------------------------- checks
    def static_mask(self, V: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
        """Per sample (rows of velocities ``V`` and configurations ``Q``, N × nq): are the kinetic energy and
        the fastest node below their thresholds and, when ``Q`` is given, do the three lowest end nodes touch
        the ground (no dwell)?"""
        V = np.atleast_2d(np.asarray(V, float))
        th = self.thresholds
        ok = (kinetic_energies(self.M, V) <= th.kinetic_energy_J) & \
            (node_speeds(V).max(axis=1) <= th.node_speed_m_s)
        if Q is not None:
            Z = np.atleast_2d(np.asarray(Q, float))[:, 2:3 * self.n_end:3]
            ok &= np.sort(Z, axis=1)[:, 2] <= th.contact_height_m
        return ok

    def support_face(self, q) -> SupportFace:
        """The face the robot stands on (module docstring)."""
        return support_face(self.topology, q, faces=self._faces, open_set=self._open, closed_set=self._closed)

    def com(self, q) -> np.ndarray:
        X = np.asarray(q, float).ravel().reshape(-1, 3)
        return self._mass_w @ X / self._mass_w.sum()

    def _one_leg(self, face: tuple, q) -> tuple[int, str]:
        """The leg of a one-legged jump from the closed ``face`` and why (module docstring)."""
        X = np.asarray(q, float).ravel().reshape(-1, 3)
        legs_of = {n: k for k, (i, j) in enumerate(self.topology.legs) for n in (i, j)}
        cand = []
        centroid = X[list(face), :2].mean(axis=0)
        g = self.com(q)[:2]
        for a in face:
            b, c = [n for n in face if n != a]
            pb, pc = X[b, :2], X[c, :2]
            e = pc - pb
            # distance of the COM's ground projection from the edge line (b, c)
            dist = abs(e[0] * (g - pb)[1] - e[1] * (g - pb)[0]) / max(np.linalg.norm(e), 1e-300)
            out = 0.5 * (pb + pc) - centroid
            ang = math.atan2(out[1], out[0])
            cand.append((legs_of[a], a, (b, c), dist, ang))
        labels = self.topology.short_node_labels
        if self.one_leg_rule == "heading":
            def miss(cd):
                return abs((cd[4] - self.heading + math.pi) % (2 * math.pi) - math.pi)
            leg, a, edge, dist, ang = min(cand, key=lambda cd: (round(miss(cd), 9), cd[0]))
            why = (f"closed face: leg {self.topology.leg_labels[leg]} (node {labels[a]}) rolls the robot over "
                   f"edge {labels[edge[0]]}-{labels[edge[1]]}, outward direction {math.degrees(ang):.0f}° "
                   f"closest to the heading {math.degrees(self.heading):.0f}°")
        else:
            leg, a, edge, dist, ang = min(cand, key=lambda cd: (round(cd[3], 6), cd[0]))
            why = (f"closed face: leg {self.topology.leg_labels[leg]} (node {labels[a]}) rolls the robot over "
                   f"edge {labels[edge[0]]}-{labels[edge[1]]}, the edge nearest the COM ({dist * 1e3:.1f} mm): "
                   f"the lowest tipping barrier")
        return leg, why

    def decide(self, t: float, q) -> Decision:
        """The jump the controller takes from configuration ``q`` at time ``t`` (does not change its state)."""
        sf = self.support_face(q)
        pair = self.topology.jumping_pair(sf.face) if sf.kind == "open" else None
        t_r = t + self.ramp + self.hold
        labels = self.topology.short_node_labels
        face_txt = "{" + ", ".join(labels[i] for i in sorted(sf.face)) + "}"
        if pair is not None:
            a, b = sorted(pair)
            d = self.release_delay
            rel = (t_r, t_r + d) if d >= 0 else (t_r - d, t_r)
            mode, legs, tau = "two-leg", (a, b), self.torque
            why = (f"open face {face_txt}: parallel pair {self.topology.leg_labels[a]}, "
                   f"{self.topology.leg_labels[b]} on the ground")
            if d:
                first = self.topology.leg_labels[a if d > 0 else b]
                why += f"; leg {first} released {abs(d) * 1e3:.1f} ms earlier (steering)"
        else:
            leg, why = self._one_leg(sf.face, q)
            mode, legs, rel, tau = "one-leg", (leg,), (t_r,), self.one_leg_torque
            why = f"{face_txt} " + why
        return Decision(index=len(self._s.decisions), t=float(t), face=sf.face, face_kind=sf.kind,
                        face_source=sf.source, mode=mode, legs=legs, torque_Nm=tau, ramp_s=self.ramp,
                        hold_s=self.hold, release=tuple(float(r) for r in rel), nu=self.nu, reason=why,
                        com=tuple(float(c) for c in self.com(q)))

    # ---------------------------------------------------------------------------------------- the policy
    def _step(self, t: float, q, static: bool) -> np.ndarray:
        s = self._s
        if t < s.last_t - 1e-12:
            raise ValueError(f"DecisionController got t = {t} s after t = {s.last_t} s: times must not decrease "
                             f"(call reset() to start a new run)")
        s.last_t = max(s.last_t, t)
        if s.phase == "actuating":
            if t >= s.current.t_end:
                s.phase, s.ready_at, s.static_since = "idle", s.current.t_end + self.refractory_s, None
                u_done = s.current.torque(t)
                s.current = None
                return u_done
            return s.current.torque(t)
        if t < s.ready_at or not static:
            s.static_since = None
            return np.zeros(self.nu)
        if s.static_since is None:
            s.static_since = t
        if t - s.static_since + 1e-12 < self.thresholds.dwell_s:
            return np.zeros(self.nu)
        s.static_at = t
        if self.max_jumps is not None and len(s.decisions) >= self.max_jumps:
            return np.zeros(self.nu)
        dec = self.decide(t, q)
        s.decisions.append(dec)
        s.current, s.phase = dec, "actuating"
        return dec.torque(t)

    def __call__(self, t, q, v) -> np.ndarray:
        """The torques at ``t`` for state ``(q, v)`` (advances the internal state)."""
        q, v = np.asarray(q, float).ravel(), np.asarray(v, float).ravel()
        static = bool(self.static_mask(v[None, :], q[None, :])[0])
        return self._step(float(t), q, static)

    def scan(self, t: Sequence[float], Q: np.ndarray, V: np.ndarray, *, stop_on_decision: bool = True,
             stop_on_static: bool = False) -> int | None:
        """Run the state machine over samples ``(t[k], Q[k], V[k])`` in order.  Returns the index of the first
        sample at which a jump was decided (``stop_on_decision``) or at which the robot was found static
        (``stop_on_static``, also when no jump followed), and stops there; None if neither happened."""
        t = np.asarray(t, float).ravel()
        Q, V = np.atleast_2d(Q), np.atleast_2d(V)
        mask = self.static_mask(V, Q)
        for k in range(t.size):
            n_before, static_before = len(self._s.decisions), self._s.static_at
            self._step(float(t[k]), Q[k], bool(mask[k]))
            if stop_on_decision and len(self._s.decisions) > n_before:
                return k
            if stop_on_static and self._s.static_at is not None and self._s.static_at != static_before:
                return k
        return None

    def with_options(self, **changes) -> "DecisionController":
        """A new controller with some constructor options changed (fresh state)."""
        opts = dict(torque=self.torque, one_leg_torque=self.one_leg_torque, ramp=self.ramp, hold=self.hold,
                    release_delay=self.release_delay, one_leg_rule=self.one_leg_rule, heading=self.heading,
                    thresholds=self.thresholds, refractory_s=self.refractory_s, max_jumps=self.max_jumps,
                    t0=self._t0)
        opts.update(changes)
        return DecisionController(self.model, self.p, **opts)

    def options(self) -> dict:
        """The constructor options (JSON-ready)."""
        th = self.thresholds
        return {"torque_Nm": self.torque, "one_leg_torque_Nm": self.one_leg_torque, "ramp_s": self.ramp,
                "hold_s": self.hold, "release_delay_s": self.release_delay, "one_leg_rule": self.one_leg_rule,
                "heading_rad": self.heading, "refractory_s": self.refractory_s, "max_jumps": self.max_jumps,
                "static_kinetic_energy_J": th.kinetic_energy_J, "static_node_speed_m_s": th.node_speed_m_s,
                "static_contact_height_m": th.contact_height_m, "static_dwell_s": th.dwell_s}

