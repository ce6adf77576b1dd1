r"""Jump metrics, in one place for every scenario: the flight, its apex, clearance, distances, take-off
velocity, stored energy, efficiency and the energy budget.

All figures describe **one flight** (the one-flight rule):

* An *airborne phase* is a maximal interval in which every node is above the ground, ``min_i z_i > 0`` —
  the condition of the take-off and touch-down events (:data:`~el_tensegrity.sim.events.EVENTS`).  Its
  ends are the located take-off / touch-down events when the run has them, else the linearly interpolated
  zero crossing of the lowest node height between output samples.
* **Take-off** is the start of the first airborne phase after the release that lasts at least
  ``min_flight`` s (default :data:`MIN_FLIGHT_S` = 10 ms).  That phase is *the flight*; apex, clearance,
  flight time, distances and take-off velocity are all computed for it.
* Shorter airborne phases are **bounces** (contact chatter at the push-off or on landing: the feet leave
  the ground for a few milliseconds while the structure rings) and are listed separately (``bounces``), as
  are the later flights of at least ``min_flight`` s (``hops``: the robot bouncing after it landed).

Why 10 ms: the shortest flight of interest — a COM rise of 1 cm — is airborne for 2 √(2 h/g) = 90 ms,
while the chatter of the feet lasts a few milliseconds (a 1 ms bounce in a release jump of a random
design; 3.8–5.5 ms in the thrown 3-leg prism of the tests, 4.5 ms on the landing
of the lumped robot's standard jump); 10 ms separates the two by about an order of
magnitude each way, and every bounce is reported, so nothing is hidden.

In the flight only gravity acts on the centre of mass (every other force is internal), so its motion is
the parabola ``r_G(t) = r_G(t_a) + v_G(t_a)(t − t_a) − ½ g (t − t_a)² e_z`` from any airborne output
sample ``t_a``.  The take-off velocity, the apex (``z_G + ż_G²/(2g)`` at ``t_a + ż_G/g``), and the COM at
the apex and at touch-down are evaluated on this parabola from the flight's first airborne sample: exact
to the integration tolerance, with no interpolation across the take-off kink (tested against the apex
event of :func:`~el_tensegrity.sim.simulate`).

Definitions (SI units: m, s, J)
-------------------------------
* ``apex_rise_m`` — apex COM height minus the COM height of the robot at rest (torque 0) on its face;
  ``apex_reached`` is False when the COM still rose at touch-down (the apex is then the COM at
  touch-down) or the run ended before the apex (the apex is then the parabola's prediction).
* ``clearance_m`` — the largest height of the lowest node (end or joint node) during the flight.
* ``distance_apex_m``, ``distance_landing_m`` — horizontal distance of the COM at the apex / at
  touch-down from the COM at the start of the run; ``heading_deg`` the direction of the landing
  displacement, ``atan2(Δy, Δx)`` in the world frame.
* ``take_off_velocity_m_s`` — ``v_G`` at take-off; ``take_off_angle_deg`` = ``atan2(ż_G, |v_G,xy|)``
  above the horizontal; ``take_off_heading_deg`` = ``atan2(v_y, v_x)``.
* ``stored_energy_J`` — the elastic energy stored before release, ``U = ΔE_torsion + ΔE_cable`` between the
  state at release and the rest state (eq 2.15–2.17, the report's definition); the change of every
  potential term is in ``stored_energy_terms_J``.
* ``efficiency`` — ``η = m g h_apex / U`` with ``h_apex`` = ``apex_rise_m``.
* ``budget`` — for the windows from the start of the jump to the release, the take-off and the apex: the
  motor work ``W`` (``∫ −u·α̇ dt`` summed over the motors), the change of every energy term (the kinetic
  energy split into the COM's translation ``½ m |v_G|²`` and the rest — rotation and vibration), the energy
  dissipated by each mechanism (:data:`~el_tensegrity.model.DISSIPATION_TERMS`), all from the power-balance
  quadratures of :func:`~el_tensegrity.sim.simulate`, and the residual ``W − ΔE − D`` (zero to the
  integration tolerance).  Values at an event time are linear interpolations of the dense output (so the
  residual there is bounded by the residuals of the neighbouring samples).

The functions take any *trajectory*: an object with ``t`` (N), ``q`` (N × nq, node coordinates x, y, z per
node), ``com`` and ``com_vel`` (N × 3), and — for the budget — ``energy`` (term → N), ``dissipated``
(mechanism → N, cumulative) and ``motor_work`` (N × nu, cumulative); ``events`` (the dicts of
:func:`~el_tensegrity.sim.simulate`) when present.  A :class:`~el_tensegrity.sim.SimulationResult` is one;
stitched multi-jump runs are another.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..model import DISSIPATION_TERMS

__all__ = ["MIN_FLIGHT_S", "AirbornePhase", "airborne_phases", "select_flight", "flight_figures",
           "energy_budget", "jump_metrics", "check_min_flight"]

#: Default minimum duration (s) of an airborne phase that counts as a flight (shorter ones are bounces).
MIN_FLIGHT_S = 0.010

#: Below these a horizontal displacement (m) or velocity (m/s) has no meaningful direction (a vertical jump
#: of a symmetric structure drifts by integration error only): its heading is None.
HEADING_MIN_M = 1e-6
HEADING_MIN_M_S = 1e-6

#: Potential terms that store the jump's energy in the report's definition of U (eq 2.15–2.17).
STORED_TERMS = ("torsion", "cable")


def check_min_flight(min_flight) -> float:
    """Refuse a minimum flight time that is not a finite number ≥ 0 (s)."""
    if isinstance(min_flight, bool) or not isinstance(min_flight, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(min_flight)) or float(min_flight) < 0:
        raise ValueError(f"min_flight = {min_flight!r} is not allowed: must be a finite number >= 0 (s)")
    return float(min_flight)


# ------------------------------------------------------------------------------------------------ phases
@dataclass(frozen=True)
class AirbornePhase:
    """One interval with every node above the ground.

    ``t_start``/``t_end`` (s): take-off and touch-down (``t_end`` None: still airborne at the end of the
    run; ``started_airborne``: airborne at the first sample, ``t_start`` is then that sample's time).
    ``k_start``/``k_end``: its first and last airborne output samples.  ``kind``: ``"flight"`` (the jump),
    ``"bounce"`` (shorter than the minimum flight time) or ``"hop"`` (a later flight), set by
    :func:`select_flight`.  ``clearance_m``: the highest lowest-node height in the phase;
    ``t_last_airborne``: the time of its last airborne sample."""

    t_start: float
    t_end: float | None
    k_start: int
    k_end: int
    clearance_m: float
    t_last_airborne: float
    started_airborne: bool = False
    kind: str = ""

    @property
    def duration_s(self) -> float | None:
        """Airborne time (s); None while the phase is unfinished."""
        return None if self.t_end is None else self.t_end - self.t_start

    @property
    def airborne_so_far_s(self) -> float:
        """The duration, or for an unfinished phase the airborne time up to its last sample (s)."""
        return self.t_last_airborne - self.t_start if self.t_end is None else self.t_end - self.t_start

    def summary(self) -> dict:
        d = asdict(self)
        d.pop("k_start")
        d.pop("k_end")
        d["duration_s"] = self.duration_s
        return d


def _crossing(t, z, k):
    """Time where ``z`` crosses 0 between samples ``k`` and ``k + 1`` (linear interpolation)."""
    z0, z1 = z[k], z[k + 1]
    s = 0.0 if z1 == z0 else float(np.clip(z0 / (z0 - z1), 0.0, 1.0))
    return float(t[k] + s * (t[k + 1] - t[k]))


def _event_in(events, kind, ta, tb):
    for e in events or ():
        if e["kind"] == kind and ta <= e["t"] <= tb:
            return float(e["t"])
    return None


def lowest_node_height(traj) -> np.ndarray:
    """``min_i z_i`` at every output sample (m)."""
    return np.asarray(traj.q)[:, 2::3].min(axis=1)


def airborne_phases(traj, t_from: float | None = None, t_to: float | None = None) -> list[AirbornePhase]:
    """Every airborne phase of ``traj`` that starts in ``[t_from, t_to]`` (default: the whole run), in time
    order, with ``kind`` unset."""
    t = np.asarray(traj.t, float)
    z = lowest_node_height(traj)
    events = getattr(traj, "events", None)
    t_from = t[0] if t_from is None else t_from
    t_to = t[-1] if t_to is None else t_to
    air = z > 0
    out, k, n = [], 0, t.size
    while k < n:
        if not air[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and air[j + 1]:
            j += 1
        if k == 0:
            ts, started = float(t[0]), True
        else:
            ts = _event_in(events, "take-off", t[k - 1], t[k])
            ts, started = (_crossing(t, z, k - 1) if ts is None else ts), False
        if j == n - 1:
            te = None
        else:
            te = _event_in(events, "touch-down", t[j], t[j + 1])
            te = _crossing(t, z, j) if te is None else te
        if t_from - 1e-12 <= ts <= t_to:
            out.append(AirbornePhase(ts, te, k, j, float(z[k:j + 1].max()), float(t[j]), started))
        k = j + 1
    return out


def select_flight(phases: list[AirbornePhase], min_flight: float = MIN_FLIGHT_S):
    """``(flight, bounces, hops)``: the first phase lasting at least ``min_flight`` s (an unfinished phase
    counts with its duration so far — None when there is none), the shorter phases and the later flights,
    each with its ``kind`` set."""
    min_flight = check_min_flight(min_flight)
    flight, bounces, hops = None, [], []
    for ph in phases:
        if ph.airborne_so_far_s < min_flight:
            bounces.append(_with_kind(ph, "bounce"))
        elif flight is None:
            flight = _with_kind(ph, "flight")
        else:
            hops.append(_with_kind(ph, "hop"))
    return flight, bounces, hops


def _with_kind(ph, kind):
    return AirbornePhase(**{**asdict(ph), "kind": kind})


# ------------------------------------------------------------------------------------------------ flight
def _ballistic(traj, k, t, g):
    """COM position and velocity at time ``t`` on the free-flight parabola through airborne sample ``k``."""
    dt = t - float(traj.t[k])
    r0 = np.asarray(traj.com[k], float)
    v0 = np.asarray(traj.com_vel[k], float)
    ez = np.array([0.0, 0.0, 1.0])
    return r0 + v0 * dt - 0.5 * g * dt * dt * ez, v0 - g * dt * ez


def flight_figures(traj, flight: AirbornePhase, g: float, origin) -> dict:
    """Figures of one flight (see the module docstring): times, apex, clearance, distances from the
    horizontal COM position ``origin`` (2,), take-off velocity."""
    k = flight.k_start
    r_to, v_to = _ballistic(traj, k, flight.t_start, g)
    # apex of the parabola, within the flight: a flight that starts descending (a run that starts airborne)
    # has its highest point at its start, one that lands while the COM still rises at its touch-down; an
    # unfinished flight whose apex lies beyond the run reports the parabola's apex as a prediction
    vz = float(v_to[2])
    t_peak = flight.t_start + max(vz, 0.0) / g
    t_last = float(traj.t[-1])
    t_ap = t_peak if flight.t_end is None else min(t_peak, flight.t_end)
    r_ap, _ = _ballistic(traj, k, t_ap, g)
    vh = float(np.hypot(v_to[0], v_to[1]))
    zmin = lowest_node_height(traj)[flight.k_start:flight.k_end + 1]
    out = {
        "take_off_time_s": None if flight.started_airborne else flight.t_start,
        "touch_down_time_s": flight.t_end,
        "landed": flight.t_end is not None,
        "flight_time_s": flight.duration_s,
        "apex_time_s": t_ap,
        "apex_reached": t_peak <= (t_last if flight.t_end is None else flight.t_end),
        "apex_com_height_m": float(r_ap[2]),
        "clearance_m": float(zmin.max()),
        "clearance_time_s": float(traj.t[flight.k_start + int(np.argmax(zmin))]),
        "distance_apex_m": float(np.linalg.norm(r_ap[:2] - origin)),
        "take_off_velocity_m_s": [float(c) for c in v_to],
        "take_off_speed_m_s": float(np.linalg.norm(v_to)),
        "take_off_angle_deg": float(math.degrees(math.atan2(vz, vh))),
        "take_off_heading_deg": float(math.degrees(math.atan2(v_to[1], v_to[0]))) if vh > HEADING_MIN_M_S else None,
    }
    if flight.t_end is not None:
        r_td, _ = _ballistic(traj, k, flight.t_end, g)
        d = r_td[:2] - origin
        dist = float(np.linalg.norm(d))
        out.update({"distance_landing_m": dist,
                    "heading_deg": float(math.degrees(math.atan2(d[1], d[0]))) if dist > HEADING_MIN_M else None})
    else:
        out.update({"distance_landing_m": None, "heading_deg": None})
    return out


# ------------------------------------------------------------------------------------------------ energy
def _interp(t, y, at):
    return float(np.interp(at, t, y))


def energy_budget(traj, t_end: float, mass_kg: float, k0: int = 0) -> dict:
    """Where the energy went from sample ``k0`` to time ``t_end`` (J; see the module docstring).

    Keys: ``t_s``, ``motor_work_J``, ``delta_energy_J`` (term → change, the kinetic energy split into
    ``kinetic_com`` and ``kinetic_internal``), ``dissipated_J`` (mechanism → energy), ``residual_J``
    (``W − ΔE − D``)."""
    t = np.asarray(traj.t, float)
    t0 = float(t[k0])
    W = np.asarray(traj.motor_work).sum(axis=1)
    w = _interp(t, W, t_end) - W[k0]
    dE = {}
    for term, y in traj.energy.items():
        if term == "total":
            continue
        dE[term] = _interp(t, y, t_end) - float(y[k0])
    vg = np.asarray(traj.com_vel, float)
    ke_com = 0.5 * mass_kg * np.einsum("ij,ij->i", vg, vg)
    dE["kinetic_com"] = _interp(t, ke_com, t_end) - float(ke_com[k0])
    dE["kinetic_internal"] = dE["kinetic"] - dE["kinetic_com"]
    D = {mech: _interp(t, traj.dissipated[mech], t_end) - float(traj.dissipated[mech][k0])
         for mech in DISSIPATION_TERMS if mech in traj.dissipated}
    total = sum(v for k, v in dE.items() if k not in ("kinetic_com", "kinetic_internal"))
    return {"t_start_s": t0, "t_s": float(t_end), "motor_work_J": w, "delta_energy_J": dE, "dissipated_J": D,
            "residual_J": w - total - sum(D.values())}


# ------------------------------------------------------------------------------------------------ all
def jump_metrics(traj, *, gravity: float, mass_kg: float, t_release: float = 0.0,
                 rest_com_height: float | None = None, rest_energy: dict | None = None,
                 min_flight: float = MIN_FLIGHT_S, t_start: float | None = None, t_end: float | None = None,
                 static_estimate: dict | None = None) -> dict:
    """The jump's figures (JSON-ready dict; see the module docstring for every definition).

    ``gravity`` (m/s²) and ``mass_kg`` (the robot's total mass) as in the model.  ``t_release``: the
    release time; the flight is searched in ``[t_release, t_end]`` (default the end of the run).
    ``t_start``: where this jump begins (default the first sample; for one jump of a multi-jump run, its
    decision time): the sample there is the origin of the distances and of the budgets.
    ``rest_com_height`` and ``rest_energy`` (term → J): the robot at rest with zero torque (default: the
    start sample — right for the standard jump, which starts at rest; the release jump starts compressed
    and passes its relaxed rest state).  ``static_estimate``: ``{"h_estimate_m": …, …}`` of eq 2.19, shown
    beside the simulated apex with the ratio ``apex_rise_over_static``."""
    if not (math.isfinite(gravity) and gravity > 0):
        raise ValueError(f"gravity = {gravity!r} is not allowed: jump metrics need g > 0 (m/s^2)")
    min_flight = check_min_flight(min_flight)
    t = np.asarray(traj.t, float)
    k0 = 0 if t_start is None else int(min(np.searchsorted(t, t_start - 1e-12), t.size - 1))
    t_end = float(t[-1]) if t_end is None else float(t_end)
    com = np.asarray(traj.com, float)
    rest_z = float(com[k0, 2]) if rest_com_height is None else float(rest_com_height)
    origin = com[k0, :2]
    phases = airborne_phases(traj, t_release, t_end)
    flight, bounces, hops = select_flight(phases, min_flight)
    m = {"min_flight_s": min_flight, "release_time_s": float(t_release), "rest_com_height_m": rest_z,
         "took_off": flight is not None}
    if flight is not None:
        m.update(flight_figures(traj, flight, gravity, origin))
    else:
        after = (t >= t_release) & (t <= t_end)
        m.update({"take_off_time_s": None, "touch_down_time_s": None, "landed": False, "flight_time_s": 0.0,
                  "apex_time_s": None, "apex_reached": False,
                  "apex_com_height_m": float(com[after, 2].max()), "clearance_m": 0.0, "clearance_time_s": None,
                  "distance_apex_m": None, "distance_landing_m": None, "heading_deg": None,
                  "take_off_velocity_m_s": None, "take_off_speed_m_s": None, "take_off_angle_deg": None,
                  "take_off_heading_deg": None})
    m["apex_rise_m"] = m["apex_com_height_m"] - rest_z
    m["bounces"] = [b.summary() for b in bounces]
    m["hops"] = [h.summary() for h in hops]
    m["events"] = [{"kind": e["kind"], "t_s": e["t"], "com_z_m": e["com_z"]} for e in getattr(traj, "events", ())]

    # energy: stored before release, efficiency, budgets (when the trajectory carries the quadratures)
    if getattr(traj, "energy", None):
        rest_e = {k: float(v[k0]) for k, v in traj.energy.items()} if rest_energy is None else rest_energy
        at_rel = {k: _interp(t, v, t_release) for k, v in traj.energy.items() if k != "total"}
        terms = {k: at_rel[k] - rest_e[k] for k in at_rel if k != "kinetic"}
        U = sum(terms[k] for k in STORED_TERMS)
        m["stored_energy_J"] = U
        m["stored_energy_terms_J"] = terms
        m["efficiency"] = mass_kg * gravity * m["apex_rise_m"] / U if U > 0 else None
        windows = {"release": t_release if t_release > t[k0] else None,
                   "take_off": m["take_off_time_s"],
                   "apex": m["apex_time_s"] if m.get("apex_reached") else None}
        m["budget"] = {name: energy_budget(traj, tw, mass_kg, k0) for name, tw in windows.items()
                       if tw is not None and tw <= t_end}
        k1 = int(np.searchsorted(t, t_end + 1e-12)) - 1
        m["energy_dissipated_J"] = {k: float(v[k1] - v[k0]) for k, v in traj.dissipated.items()}
        m["motor_work_J"] = float(np.asarray(traj.motor_work)[k1].sum() - np.asarray(traj.motor_work)[k0].sum())
    m["mass_kg"] = float(mass_kg)
    if static_estimate is not None:
        m["static_estimate"] = static_estimate
        h = static_estimate.get("h_estimate_m")
        m["apex_rise_over_static"] = m["apex_rise_m"] / h if (h is not None and math.isfinite(h) and h > 0) else None
    return m
