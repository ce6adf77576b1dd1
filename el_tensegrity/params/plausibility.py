r"""Physical plausibility of a parameter set: every body has a mass, and the fastest motion of the structure
is one an integrator can follow.

The per-field rules accept any positive stiffness and any positive density, so ``cable_stiffness_N_per_m =
1e300`` or ``bar_density_kg_m3 = 1e-300`` pass them — and then no integrator can take a step (``t + h = t``)
or the mass matrix is singular.  These rules bound the *combinations*: closed-form estimates of the
structure's fastest oscillation and fastest decay, computed from the parameters alone (no model is built),
each with the mechanism it comes from, so a refusal says which bound failed and which fields set it.

Masses of a ``jointed`` leg (:mod:`el_tensegrity.model.inertia`): two half-bars, each a uniform rod of mass
``m_r = m_b/2`` (``+ m_a/2`` with ``attached_mass_placement = 'uniform'``) and a point mass ``m_p = m_a/2``
(``'point'``) a distance ``d_p`` (``attached_mass_offset_m``) from the joint.  A half-bar of length
``L = l_l/2`` and mass ``M = m_r + m_p`` has its centre of mass ``x_c = (m_r L/2 + m_p d_p)/M`` from the
joint, the moments of inertia ``I_c`` about it and ``I_J`` about the joint, and at its free end (a distance
``r = L − x_c`` from the centre of mass) the transverse effective mass of a free rigid body

    I_J = m_r L²/3 + m_p d_p²,        m_e = 1 / (1/M + r²/I_c)

— the mass a cable, the ground or another bar feels when it pushes on the end node.  (Held at the joint
it would be ``I_J/L²``, up to 2× heavier for the standard leg and 85× for one with 1 % of its bar mass:
the lighter one is what sets the fastest mode.)

Fastest oscillation ``ω_max = max_k ω_k`` (rad/s) over the mechanisms (each a Gershgorin-type upper
estimate ``ω² ≤ Σ|K|/m`` for the lightest body the term acts on):

=============  =============================================================================================
cable          ``ω² = 2 n_c k / m_e`` — ``n_c = 4`` cables at an end node of the icosahedron, two end nodes
ground         ``ω² = n F / (d m_e)``: the Hunt–Crossley law ``k_g dⁿ`` linearised at the penetration
               ``d = (F/k_g)^(1/n)`` of a node carrying ``F = M max(g, 9.81 m/s²)/3`` (a third of the
               robot's weight, at least on Earth)
member         ``ω² = 2 k_m / m_e`` (two half-bars in contact)
joint stop     ``ω² = 2 K_stop / I_J`` with ``K_stop = E0 p² + p·max(τ_lim, κ(α_r − α_max)⁺, κ(α_min − α_r)⁺)``:
               the barrier's curvature where it holds a joint against the largest torque pressing it into
               a stop (the motor limit or a spring preloaded past the stop)
joint spring   ``ω² = 2 κ / I_J``
constraint     ``ω = β`` (the Baumgarte rate of the rigid half-bars)
=============  =============================================================================================

Fastest decay rate ``σ_max`` (1/s) of the damping terms (real eigenvalues; BDF integrates them stably, so
the bound is far looser): cable ``2 n_c c / m_e``, ground ``c_g F / m_e`` (the Hunt–Crossley damping
coefficient ``k_g dⁿ c_g = F c_g``), member ``2 c_m / m_e``, joint ``2 c_j / I_J``, and the regularised
friction ``μ_s F / (v_reg m_e)`` (the slope of ``μ F_n v_T / sqrt(v_T² + v_reg²)`` at zero slip; 7.8e5 1/s
for the standard preset, which IDAS handles).

The roll spring is not estimated: its inertia about the leg axis vanishes for a straight leg, where the
roll angle itself is undefined.  The bounds (:data:`MAX_FREQUENCY_HZ`, :data:`MAX_DECAY_RATE_PER_S`) are
generous on purpose — they are meant for physics beyond any use (a 1e300 stiffness, a 1e-300 density), not
for stiff designs: what they refuse would need more than 10⁷ integrator steps per simulated second (≥ 10
steps per period of a 1 MHz mode, 100× the default step budget, thousands of seconds of wall time per
simulated second) or a Newton matrix whose entries span more than the double-precision range can resolve.
The step budget of a run (:mod:`el_tensegrity.sim.limits`) ends what is merely slow, with its own error.
"""

from __future__ import annotations

import math

__all__ = ["MAX_FREQUENCY_HZ", "MAX_DECAY_RATE_PER_S", "CABLES_PER_NODE", "GRAVITY_FLOOR_M_S2", "body_masses",
           "frequency_estimates", "decay_rate_estimates", "fastest_mode"]

#: Fastest allowed oscillation of the structure (Hz): ≥ 10 steps per period need ≥ 1e7 steps per second.
MAX_FREQUENCY_HZ = 1.0e6
#: Fastest allowed decay rate of a damping term (1/s): 1000× the regularised friction of the standard preset.
MAX_DECAY_RATE_PER_S = 1.0e9
#: Cables meeting at an end node of the icosahedron.
CABLES_PER_NODE = 4
#: The ground's load is estimated with at least Earth's gravity (a zero-g design still lands on something).
GRAVITY_FLOOR_M_S2 = 9.81


def body_masses(p) -> dict:
    """Masses and inertias of one leg of ``p`` (a :class:`~el_tensegrity.params.Params`): ``bar_kg`` (the
    bar), ``half_bar_kg`` (M: one half-bar with its share of the attached mass), ``rod_kg`` (m_r),
    ``point_kg`` (m_p), ``end_effective_kg`` (m_e), ``joint_inertia_kg_m2`` (I_J), ``total_kg`` (six legs)."""
    m_b, m_a = p.bar_mass_kg, p.attached_mass_kg
    uniform = p.attached_mass_placement == "uniform"
    L = p.half_bar_length_m
    m_r = m_b / 2 + (m_a / 2 if uniform else 0.0)
    m_p = 0.0 if uniform else m_a / 2
    d_p = p.attached_mass_offset_m
    M = m_r + m_p
    I_J = m_r * L ** 2 / 3 + m_p * d_p ** 2
    x_c = (m_r * L / 2 + m_p * d_p) / M if M > 0 else L / 2
    I_c = I_J - M * x_c ** 2
    r = L - x_c
    m_e = 1.0 / (1.0 / M + r * r / I_c) if M > 0 and I_c > 0 else 0.0
    return {"bar_kg": m_b, "half_bar_kg": M, "rod_kg": m_r, "point_kg": m_p, "end_effective_kg": m_e,
            "joint_inertia_kg_m2": I_J, "total_kg": 6 * (m_b + m_a)}


def _safe(f):
    """``f()`` as a float, ``inf`` where it overflows (an overflow *is* an implausible value)."""
    try:
        v = float(f())
    except (OverflowError, ZeroDivisionError):
        return math.inf
    return v if not math.isnan(v) else math.inf


def _support_force(p, m) -> float:
    return m["total_kg"] * max(p.gravity_m_s2, GRAVITY_FLOOR_M_S2) / 3.0


def frequency_estimates(p) -> dict:
    """``{mechanism: ω (rad/s)}`` of the table in the module docstring (``inf`` where a value overflows)."""
    m = body_masses(p)
    me, IJ = m["end_effective_kg"], m["joint_inertia_kg_m2"]
    F = _support_force(p, m)
    n, kg = p.ground_exponent, p.ground_stiffness
    k, kap, P, E0 = p.cable_stiffness_N_per_m, p.joint_stiffness_Nm_per_rad, p.limit_steepness_per_rad, p.limit_energy_J
    ar, amax, amin = p.rest_angle_rad, p.joint_max_rad, p.joint_min_rad
    press = max(p.motor_torque_limit_Nm, kap * max(ar - amax, 0.0), kap * max(amin - ar, 0.0))
    return {
        "cable": _safe(lambda: math.sqrt(2 * CABLES_PER_NODE * k / me)),
        "ground": _safe(lambda: math.sqrt(n * F / ((F / kg) ** (1.0 / n) * me))),
        "member": _safe(lambda: math.sqrt(2 * p.member_contact_stiffness_N_per_m / me)),
        "joint stop": _safe(lambda: math.sqrt(2 * (E0 * P * P + P * press) / IJ)),
        "joint spring": _safe(lambda: math.sqrt(2 * kap / IJ)),
        "constraint": float(p.stabilisation_rate_per_s),
    }


def decay_rate_estimates(p) -> dict:
    """``{mechanism: σ (1/s)}`` of the damping terms (module docstring)."""
    m = body_masses(p)
    me, IJ = m["end_effective_kg"], m["joint_inertia_kg_m2"]
    F = _support_force(p, m)
    return {
        "cable damping": _safe(lambda: 2 * CABLES_PER_NODE * p.cable_damping_Ns_per_m / me),
        "ground damping": _safe(lambda: p.ground_damping_s_per_m * F / me),
        "member damping": _safe(lambda: 2 * p.member_contact_damping_Ns_per_m / me),
        "joint damping": _safe(lambda: 2 * p.joint_damping_Nms_per_rad / IJ),
        "friction": _safe(lambda: p.friction_mu_s * F / (p.friction_reg_velocity_m_s * me)),
    }


def fastest_mode(p) -> tuple[str, float]:
    """``(mechanism, frequency in Hz)`` of the fastest oscillation estimate."""
    est = frequency_estimates(p)
    k = max(est, key=lambda n: est[n])
    return k, est[k] / (2 * math.pi)
