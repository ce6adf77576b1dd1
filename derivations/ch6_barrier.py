"""Report eq 6.1, the joint-limit barrier, against ours.

The report (section 6.1) writes, for leg k with b_k = X_k q,

    R(q) = exp(−p(b_kᵀb_k − d₁)) + exp(p(b_kᵀb_k − d₂)),      ∂R/∂q = 2p qᵀX_kᵀX_k [exp(−p(…)) + exp(p(…))]

with d₁, d₂ "nodal separations" at the minimum and maximum joint angle, and proposes it as a constraint for
the multiplier term of eq 5.4.  The exponents compare b_kᵀb_k = d² (m²) with a separation (m); and the
derivative of the first term has the wrong sign.  Ours is a potential in the joint angle (rad):

    V_barrier = E₀ [exp(p(α − α_max)) + exp(p(α_min − α))]

in both fidelities.  Since d = 2 l_h sin(α/2) for a leg with rigid half-bars, the report's form with d₁², d₂²
puts its walls where ours are; read as printed, its upper wall needs d = √d₂ ≈ 0.54 m, longer than the leg,
and its lower wall sits at α ≈ 136°, inside the working range.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from el_tensegrity.model import build_model
from el_tensegrity.topology import single_leg

from .common import Derivation, below, optimal, sig

__all__ = ["CHECKS"]


@functools.lru_cache(maxsize=None)
def _legs():
    p = optimal()
    return p, {fid: (m := build_model(single_leg(), fid), m.parameters(p)) for fid in ("lumped", "jointed")}


def _leg_at(alpha: float, lh: float, fidelity: str) -> np.ndarray:
    """One leg bent to the interior angle α: ends on the x axis, the joint (jointed) on +y."""
    d, h = 2 * lh * math.sin(alpha / 2), lh * math.cos(alpha / 2)
    q = np.array([-d / 2, 0, 0, d / 2, 0, 0])
    return np.r_[q, 0, h, 0] if fidelity == "jointed" else q


def check_eq_6_1_ours() -> Derivation:
    """Our barrier: the model's energy (and its AD gradient) = E₀[exp(p(α − α_max)) + exp(p(α_min − α))]·(∇α)."""
    p, legs = _legs()
    E0, steep = p.limit_energy_J, p.limit_steepness_per_rad
    a_min, a_max = p.joint_min_rad, p.joint_max_rad
    angles = np.radians(np.r_[np.linspace(150, 165, 7), np.linspace(25, 40, 7)])
    e_val = e_grad = 0.0
    for fid, (model, pv) in legs.items():
        qs = ca.SX.sym("q", model.nq)
        E = model["energy"](qs, ca.SX.zeros(model.nq), pv)[4]
        alpha = model["joint_angles"](qs, pv)[0]
        F = ca.Function("b", [qs], [E, ca.gradient(E, qs), alpha, ca.gradient(alpha, qs)])
        for a in angles:
            Eb, gE, al, ga = (x.full().ravel() for x in F(_leg_at(a, p.half_bar_length_m, fid)))
            ref = E0 * (math.exp(steep * (al[0] - a_max)) + math.exp(steep * (a_min - al[0])))
            dref = E0 * steep * (math.exp(steep * (al[0] - a_max)) - math.exp(steep * (a_min - al[0]))) * ga
            e_val = max(e_val, abs(Eb[0] - ref) / ref)
            e_grad = max(e_grad, float(np.max(np.abs(gE - dref)) / np.max(np.abs(dref))))
    err = max(e_val, e_grad)
    return Derivation("6.1 (ours)", "a steep potential keeps α in [α_min, α_max]",
                      f"model energy and AD gradient = E₀[e^p(α−α_max) + e^p(α_min−α)] {below(err, 1e-12)} "
                      "(both fidelities, α from 25° to 165°)", "—", err < 1e-12,
                      f"E₀ = {E0:g} J, p = {steep:g}/rad, α_min = {p.joint_min_deg:g}°, α_max = {p.joint_max_deg:g}°",
                      values={"err_value": e_val, "err_grad": e_grad})


def check_eq_6_1_walls() -> Derivation:
    """Where eq 6.1's exponents vanish, read as printed (d₁, d₂ in m against bᵀb in m²) and with d₁², d₂²."""
    p, legs = _legs()
    model, pv = legs["lumped"]
    lh = p.half_bar_length_m
    d1, d2 = (2 * lh * math.sin(a / 2) for a in (p.joint_min_rad, p.joint_max_rad))

    def wall_deg(d_sq: float):
        d = math.sqrt(d_sq)
        return math.degrees(float(model["joint_angles"](np.array([0, 0, 0, d, 0, 0.0]), pv)[0])) if d < 2 * lh else None

    printed = (wall_deg(d1), wall_deg(d2))
    squared = (wall_deg(d1 ** 2), wall_deg(d2 ** 2))
    ok_sq = abs(squared[0] - p.joint_min_deg) < 1e-6 and abs(squared[1] - p.joint_max_deg) < 1e-6
    off = printed[1] is None and printed[0] is not None and printed[0] > p.joint_min_deg + 45
    return Derivation("6.1 (form)", "R = e^−p(bᵀb − d₁) + e^p(bᵀb − d₂), d₁, d₂ the nodal separations at the limits",
                      f"with d₁², d₂²: walls at {squared[0]:.2f}° and {squared[1]:.2f}° (= α_min, α_max, as ours)",
                      f"as printed: lower wall at {printed[0]:.1f}°, upper wall unreachable (needs "
                      f"d = {math.sqrt(d2):.3f} m > l_l = {p.leg_length_m:g} m)", False if ok_sq and off else None,
                      "bᵀb − d compares m² with m; written in α (ours) the walls and their steepness do not "
                      "depend on l_h",
                      values={"d1_m": d1, "d2_m": d2, "walls_printed_deg": printed, "walls_squared_deg": squared})


def check_eq_6_1_gradient() -> Derivation:
    """Eq 6.1's derivative: ∂/∂q e^{−p(bᵀb − d₁)} = −2p bᵀX e^{−p(bᵀb − d₁)}; the report writes +."""
    p = optimal()
    lh = p.half_bar_length_m
    d1, d2 = (2 * lh * math.sin(a / 2) for a in (p.joint_min_rad, p.joint_max_rad))
    steep = 500.0  # 1/m², any value: the check is about the formula
    q = ca.SX.sym("q", 6)
    b = q[3:] - q[:3]
    R = ca.exp(-steep * (ca.dot(b, b) - d1 ** 2)) + ca.exp(steep * (ca.dot(b, b) - d2 ** 2))
    report = 2 * steep * ca.vertcat(-b, b) * R  # 2p X_kᵀX_k q [e^… + e^…], X_k q = b
    F = ca.Function("R", [q], [ca.gradient(R, q), report, R])
    e_report, e_fixed = 0.0, 0.0
    for a in np.radians([32.0, 40.0, 150.0, 158.0]):
        qq = _leg_at(a, lh, "lumped")
        ad, rep, _ = (x.full().ravel() for x in F(qq))
        bb = qq[3:] - qq[:3]
        walls = -math.exp(-steep * (bb @ bb - d1 ** 2)) + math.exp(steep * (bb @ bb - d2 ** 2))
        fixed = 2 * steep * np.r_[-bb, bb] * walls
        e_report = max(e_report, float(np.max(np.abs(rep - ad)) / np.max(np.abs(ad))))
        e_fixed = max(e_fixed, float(np.max(np.abs(fixed - ad)) / np.max(np.abs(ad))))
    return Derivation("6.1 (∂R/∂q)", "∂R/∂q = 2p qᵀX_kᵀX_k [e^−p(bᵀb − d₁) + e^p(bᵀb − d₂)]",
                      f"AD: the first term enters with −2p ({below(e_fixed, 1e-12)})",
                      f"rel. error up to {sig(e_report, 3)} near the lower wall",
                      False if e_fixed < 1e-12 and e_report > 0.5 else None,
                      "the sign of the lower-wall term is flipped: that wall would pull the leg shut",
                      values={"err_report": e_report, "err_fixed": e_fixed})


CHECKS = [check_eq_6_1_ours, check_eq_6_1_walls, check_eq_6_1_gradient]
