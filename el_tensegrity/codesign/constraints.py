"""The co-design's constraints as labelled groups, each ``lower ≤ g(z) ≤ upper`` with its Jacobian from
the same evaluation (:class:`~.evaluate.Evaluation`), so an infeasible design names the group that failed.

The groups::

    | group | g | bound | why |
    |---|---|---|---|
    | ``prestress_relaxed`` / ``prestress_compressed`` | every cable's strain ``l/l0 − 1`` | ≥ ``MIN_CABLE_STRAIN`` | no slack cable (a tensegrity's integrity) |
    | ``clearance_relaxed`` / ``clearance_compressed`` | every joint's height above the ground | ≥ ``MIN_CLEARANCE_M`` | the joint must not touch the ground (report figs 2.13/2.14) |
    | ``joint_limits`` | compressed joint angles − (α_min + 5°); α_max − relaxed joint angles | ≥ 0 | the statics' collapse rule (within 5° of the lower stop) and the spring's stop |
    | ``takes_off`` | lowest node height at the end of the push-off | ≥ 1e-4 m | the ballistic apex is the apex only in flight |
    | ``joint_stop`` | joint-stop barrier energy at every push-off sample | ≤ ``MAX_BARRIER_ENERGY_J`` | 1 J ⇔ ≈ 1.3° into the 160° stop: a design may touch the stop, not slam it |
    | ``contact_dissipation`` | energy dissipated by ground damping, friction and member damping up to T, minus ``MAX_CONTACT_LOSS`` × U | ≤ 0 | a jump must not live on a contact artefact |
    | ``motor_envelope`` | ramp time needed by the DC gear-motor envelope (quasi-static ramp to τ_p) − ``MAX_RAMP_S`` | ≤ 0 | the report's 0.5 s ramp; a soft leg that folds fast needs a slow ramp |

The certificate (the reduced Hessian's smallest eigenvalue positive, ``statics``) is a gate, not a smooth
constraint: every evaluation reports it (:func:`gates`), and an optimiser's result is accepted only if it
holds.  "Still rests on a face after landing" needs the landing simulated: :mod:`el_tensegrity.codesign.verify` checks it on the
chosen design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .evaluate import Evaluation

__all__ = ["ConstraintGroup", "GROUPS", "MotorEnvelope", "stack", "check", "gates", "gates_ok", "MIN_CABLE_STRAIN",
           "MIN_CLEARANCE_M", "MAX_BARRIER_ENERGY_J", "MAX_CONTACT_LOSS", "MAX_RAMP_S", "MAX_CONTACT_CHANGE",
           "RELEASE_RESIDUAL_AMPLITUDE"]

MIN_CABLE_STRAIN = 0.01  #: every cable stretched by ≥ 1 % (taut with margin for the ±0.3 cm tolerance)
MIN_CLEARANCE_M = 0.002  #: joints ≥ 2 mm above the ground (static ground penetration is ~0.35 mm)
MAX_BARRIER_ENERGY_J = 1.0  #: joint-stop barrier energy at any push-off sample
MAX_CONTACT_LOSS = 0.15  #: contact dissipation up to take-off ≤ 15 % of the stored energy (table 2.2: 8.7 %)
MAX_RAMP_S = 1.0  #: the slowest compression ramp accepted (report: 0.5 s)
#: Robustness gate: the release rise may change by at most this fraction when any contact or stop
#: stiffness is halved or doubled (issue 13's criterion, evaluated in the problem on the static release).
MAX_CONTACT_CHANGE = 0.05
#: Settling gate: the fraction of a ramp-excited ringing's amplitude that may remain at the release,
#: ``exp(−σ_min T_hold)``.  Measured on the co-designed robot (docs/co_design.md): 0.70 left (1 s hold)
#: moved the whole-protocol apex by up to 8 % with the ground stiffness, 0.35 left (3 s) by ≤ 1.4 %.
RELEASE_RESIDUAL_AMPLITUDE = 0.4
JOINT_LIMIT_MARGIN_RAD = math.radians(5.0)


@dataclass(frozen=True)
class MotorEnvelope:
    """DC gear-motor envelope: ``|τ| ≤ τ_stall (1 − |ω|/ω₀)`` in the driving quadrant and ``|τ ω| ≤ P_max``.

    Defaults: the class of motor the OCP uses (a 24 V brushless-DC gear-motor with a ~500:1 gear head:
    361 N·m stall, 33.1 rpm = 3.466 rad/s no load, 136 W; docs/ocp.md), torque-limited at 50 N·m."""

    stall_torque_Nm: float = 361.0
    no_load_speed_rad_s: float = 3.466
    power_limit_W: float = 136.0

    def max_speed(self, tau: float) -> float:
        """Largest joint speed (rad/s) at which the motor still delivers ``tau`` (N·m) while driving."""
        line = self.no_load_speed_rad_s * max(0.0, 1.0 - abs(tau) / self.stall_torque_Nm)
        return min(line, self.power_limit_W / abs(tau)) if tau else line

    def ramp_time(self, tau_peak: float, dalpha_dtau: float) -> tuple[float, np.ndarray]:
        """Shortest linear ramp 0 → ``tau_peak`` for which the quasi-static joint speed
        ``ω = |dα/dτ| τ_p / T_r`` stays inside the envelope at the end of the ramp, and its derivative
        w.r.t. ``(tau_peak, |dα/dτ|)``."""
        w_max = self.max_speed(tau_peak)
        T = abs(dalpha_dtau) * tau_peak / w_max
        eps = 1e-6 * max(tau_peak, 1.0)
        dT_dtau = (abs(dalpha_dtau) * (tau_peak + eps) / self.max_speed(tau_peak + eps) -
                   abs(dalpha_dtau) * (tau_peak - eps) / self.max_speed(max(tau_peak - eps, 1e-9))) / (2 * eps)
        return T, np.array([dT_dtau, tau_peak / w_max])


@dataclass(frozen=True)
class ConstraintGroup:
    name: str
    meaning: str


GROUPS = (
    ConstraintGroup("prestress_relaxed", "every cable taut at rest (strain ≥ 1 %)"),
    ConstraintGroup("prestress_compressed", "every cable taut when compressed (strain ≥ 1 %)"),
    ConstraintGroup("clearance_relaxed", "joints ≥ 2 mm above the ground at rest"),
    ConstraintGroup("clearance_compressed", "joints ≥ 2 mm above the ground when compressed"),
    ConstraintGroup("joint_limits", "compressed joints ≥ α_min + 5°, relaxed joints ≤ α_max"),
    ConstraintGroup("takes_off", "airborne at the end of the push-off"),
    ConstraintGroup("joint_stop", "joint-stop barrier energy ≤ 1 J during the push-off"),
    ConstraintGroup("contact_dissipation", "contact losses up to take-off ≤ 15 % of the stored energy"),
    ConstraintGroup("motor_envelope", "the DC motor's envelope allows the ramp within 1 s"),
)


def _rows(ev: Evaluation, p_min_rad: float, p_max_rad: float, envelope: MotorEnvelope):
    """(name, g, J, lower, upper) per group."""
    o, J = ev.outputs, ev.jac
    nz = ev.z.size
    j = (lambda k: J[k]) if J is not None else (lambda k: np.full((o[k].size, nz), np.nan))
    out = []
    for st in ("relaxed", "compressed"):
        k = f"cable_strain_{st}"
        out.append((f"prestress_{st}", o[k], j(k), MIN_CABLE_STRAIN, np.inf))
    for st in ("relaxed", "compressed"):
        k = f"joint_heights_{st}_m"
        out.append((f"clearance_{st}", o[k], j(k), MIN_CLEARANCE_M, np.inf))
    g = np.r_[o["joint_angles_compressed_rad"] - (p_min_rad + JOINT_LIMIT_MARGIN_RAD),
              p_max_rad - o["joint_angles_relaxed_rad"]]
    G = np.vstack([j("joint_angles_compressed_rad"), -j("joint_angles_relaxed_rad")])
    out.append(("joint_limits", g, G, 0.0, np.inf))
    out.append(("takes_off", o["lowest_node_height_T_m"], j("lowest_node_height_T_m"), 1e-4, np.inf))
    out.append(("joint_stop", o["barrier_energy_J"], j("barrier_energy_J"), -np.inf, MAX_BARRIER_ENERGY_J))
    g = o["contact_dissipation_J"] - MAX_CONTACT_LOSS * o["stored_energy_J"]
    G = j("contact_dissipation_J") - MAX_CONTACT_LOSS * j("stored_energy_J")
    out.append(("contact_dissipation", g, G, -np.inf, 0.0))
    # the motor envelope: dα/dτ of the jumping joints at τ_p, from the same Jacobian (its last column)
    pair = list(ev.info["pair"])
    dadt = float(np.max(np.abs(j("joint_angles_compressed_rad")[pair, -1])))
    T, dT = envelope.ramp_time(float(ev.z[-1]), dadt)
    G = np.zeros((1, nz))
    G[0, -1] = dT[0]  # the dependence of |dα/dτ| on z (a second derivative) is neglected
    out.append(("motor_envelope", np.array([T - MAX_RAMP_S]), G, -np.inf, 0.0))
    return out


def stack(ev: Evaluation, envelope: MotorEnvelope | None = None):
    """All groups stacked: ``(g, G, lower, upper, labels)``; ``labels[i]`` is the group of row ``i``."""
    env = envelope or MotorEnvelope()
    b = ev.info
    rows = _rows(ev, b["joint_min_rad"], b["joint_max_rad"], env)
    g = np.concatenate([r[1] for r in rows])
    G = np.vstack([r[2] for r in rows])
    lo = np.concatenate([np.full(r[1].size, r[3]) for r in rows])
    hi = np.concatenate([np.full(r[1].size, r[4]) for r in rows])
    labels = [r[0] for r in rows for _ in range(r[1].size)]
    return g, G, lo, hi, labels


def check(ev: Evaluation, envelope: MotorEnvelope | None = None, tol: float = 1e-4) -> dict:
    """Per group: the worst margin (> 0 satisfied, in the group's unit) and whether it holds."""
    g, _, lo, hi, labels = stack(ev, envelope)
    margin = np.minimum(g - lo, hi - g)
    out = {}
    for grp in GROUPS:
        idx = [i for i, lab in enumerate(labels) if lab == grp.name]
        worst = float(np.min(margin[idx]))
        out[grp.name] = {"margin": worst, "ok": worst >= -tol, "meaning": grp.meaning}
    return out


def gates(ev: Evaluation) -> dict:
    """The non-smooth checks, each ``{"ok": ..., "gating": ..., details}``: the certificate of both
    equilibria, the statics' status and, when the evaluator ran them (``robust_checks``):

    * ``contact_robust`` (a gate): every contact/stop stiffness ×0.5, ×2 moves the release rise by ≤
      :data:`MAX_CONTACT_CHANGE`;
    * ``settles_in_hold`` (reported, not gating): the compressed robot's least-damped mode decays to
      :data:`RELEASE_RESIDUAL_AMPLITUDE` within the protocol's hold.  It is sufficient, not necessary: the
      residual ringing matters only as far as the ramp excites it and the apex depends on it (table 2.2
      needs a 9.9 s hold by this rule, yet its 1 s-hold apex moves by only 0.3 % with the ground), so it
      tells how long to hold rather than rejecting a design.

    A design is accepted only if every gating entry holds (:func:`gates_ok`)."""
    i = ev.info
    out = {"certificate": {"ok": bool(i["stable"]) and bool(i["prestressed"]), "gating": True,
                           "min_eigenvalue_relaxed": i["certificate_relaxed"],
                           "min_eigenvalue_compressed": i["certificate_compressed"]},
           "statics_status": {"ok": i["relaxed_status"] == "converged" and i["compressed_status"] == "converged",
                              "gating": True, "relaxed": i["relaxed_status"], "compressed": i["compressed_status"]}}
    rb = i.get("robustness")
    if rb is not None:
        ch = rb["max_contact_change"]
        out["contact_robust"] = {"ok": bool(np.isfinite(ch) and ch <= MAX_CONTACT_CHANGE), "gating": True,
                                 "max_change": ch, "limit": MAX_CONTACT_CHANGE}
        out["settles_in_hold"] = {"ok": bool(rb["hold_needed_s"] <= rb["protocol_hold_s"]), "gating": False,
                                  "hold_needed_s": rb["hold_needed_s"], "protocol_hold_s": rb["protocol_hold_s"],
                                  "sigma_min_per_s": rb["settling"]["sigma_min_per_s"]}
    return out


def gates_ok(ev: Evaluation) -> bool:
    """Every gating entry of :func:`gates` holds."""
    return all(g["ok"] for g in gates(ev).values() if g["gating"])
