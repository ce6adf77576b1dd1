"""The runtime parameter vector ``p`` of every model Function.

Parameters are a *symbolic input* of the compiled model: one build serves every value, so sweeps,
Monte-Carlo runs over imperfect robots and optimisers never rebuild.  Per-member quantities (each cable's
rest length and stiffness, each leg's spring) are separate entries so that a robot with scattered member
properties is just another vector.

:class:`ParameterLayout` names every entry (``"cable_rest_length[3]"``), packs a dict of arrays into the
vector and unpacks it again; :func:`parameter_vector` fills it from a validated :class:`~el_tensegrity.params.Params`.

Every entry has one *kind* (:data:`ENTRY_KINDS`, listed by :data:`ENTRY_TAGS`) so that studies and
co-design can select a group — ``layout.names_tagged("design")``:

* ``design`` — what a designer of the robot chooses: geometry, masses, springs, rest lengths and angles,
  joint stops, bar radius;
* ``physics`` — the environment and the identified behaviour of the parts: gravity, damping of cables,
  joints and roll, the roll spring, the joint-stop barrier;
* ``contact`` — the ground and member-contact laws (stiffness, exponent, damping, friction);
* ``numerics`` — choices of the numerical model (Baumgarte rate, smoothing widths, regularisations);
* ``actuator`` — the motors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..topology import Topology
from .params import FIELD_RULES

__all__ = ["ParameterLayout", "make_layout", "parameter_vector", "ENTRY_KINDS", "ENTRY_TAGS"]

#: The kinds an entry can have (see the module docstring).
ENTRY_KINDS = ("design", "physics", "contact", "numerics", "actuator")

#: Kind of every parameter-vector entry (names a layout has no entry for are ignored).
ENTRY_TAGS = {
    "gravity": "physics",
    "half_bar_length": "design",
    "leg_bar_mass": "design",
    "attached_mass": "design",
    "attached_offset": "design",
    "attached_uniform": "design",
    "joint_stiffness": "design",
    "rest_angle": "design",
    "joint_damping": "physics",
    "roll_stiffness": "physics",
    "roll_damping": "physics",
    "joint_max": "design",
    "joint_min": "design",
    "limit_steepness": "physics",
    "limit_energy": "physics",
    "bar_length": "design",
    "bar_mass": "design",
    "cable_stiffness": "design",
    "cable_rest_length": "design",
    "cable_damping": "physics",
    "cable_smoothing": "numerics",
    "ground_stiffness": "contact",
    "ground_exponent": "contact",
    "ground_damping": "contact",
    "mu_s": "contact",
    "mu_k": "contact",
    "stribeck_velocity": "contact",
    "stribeck_exponent": "contact",
    "friction_reg_velocity": "numerics",
    "member_contact_stiffness": "contact",
    "member_contact_damping": "contact",
    "bar_radius": "design",
    "stabilisation_rate": "numerics",
    "motor_torque": "actuator",
    "motor_torque_limit": "actuator",
    "motor_stall_torque": "actuator",
    "motor_no_load_speed": "actuator",
    "motor_power_limit": "actuator",
}


@dataclass(frozen=True)
class ParameterLayout:
    """Ordered (name, size, unit) entries of the parameter vector, each with its kind (:data:`ENTRY_TAGS`)."""

    entries: tuple[tuple[str, int, str], ...]

    def __post_init__(self):
        untagged = [nm for nm, _, _ in self.entries if ENTRY_TAGS.get(nm) not in ENTRY_KINDS]
        if untagged:
            raise ValueError(f"parameter entries {untagged} have no kind: add them to ENTRY_TAGS with one "
                             f"of {ENTRY_KINDS}")

    def tag(self, name: str) -> str:
        """The kind of entry ``name`` (one of :data:`ENTRY_KINDS`)."""
        self.slice(name)  # a clear error for an unknown entry
        return ENTRY_TAGS[name]

    def tagged(self, *kinds: str) -> list[str]:
        """Entry names of the given kinds, in layout order: ``layout.tagged("design", "contact")``."""
        bad = [k for k in kinds if k not in ENTRY_KINDS]
        if bad or not kinds:
            raise ValueError(f"kinds = {list(kinds)} is not allowed: give one or more of {ENTRY_KINDS}")
        return [nm for nm, _, _ in self.entries if ENTRY_TAGS[nm] in kinds]

    def names_tagged(self, *kinds: str) -> list[str]:
        """Element names (as :meth:`names`, e.g. ``"cable_rest_length[3]"``) of the entries of the given
        kinds, in vector order."""
        keep = set(self.tagged(*kinds))
        return [n for nm, n_el, _ in self.entries if nm in keep for n in self._element_names(nm, n_el)]

    def indices_tagged(self, *kinds: str) -> np.ndarray:
        """Positions in the vector of the elements of the entries of the given kinds."""
        return np.concatenate([np.arange(self.size)[self.slice(nm)] for nm in self.tagged(*kinds)]
                              or [np.zeros(0, int)])

    @property
    def size(self) -> int:
        return sum(n for _, n, _ in self.entries)

    def slice(self, name: str) -> slice:
        start = 0
        for nm, n, _ in self.entries:
            if nm == name:
                return slice(start, start + n)
            start += n
        raise KeyError(f"unknown parameter entry {name!r}; entries: {[e[0] for e in self.entries]}")

    @staticmethod
    def _element_names(nm: str, n: int) -> list[str]:
        return [nm] if n == 1 and not nm.endswith("]") else [f"{nm}[{k}]" for k in range(n)]

    def names(self) -> list[str]:
        """One name per vector element: ``"gravity"``, ``"cable_rest_length[3]"``, …"""
        return [n for nm, n_el, _ in self.entries for n in self._element_names(nm, n_el)]

    def pack(self, values: dict) -> np.ndarray:
        """Dict of entry name → scalar/array → vector; every entry must be given, values finite."""
        missing = [nm for nm, _, _ in self.entries if nm not in values]
        if missing:
            raise KeyError(f"parameter vector entries missing: {missing}")
        unknown = sorted(set(values) - {nm for nm, _, _ in self.entries})
        if unknown:
            raise KeyError(f"unknown parameter vector entries: {unknown}")
        out = np.empty(self.size)
        for nm, n, unit in self.entries:
            arr = np.broadcast_to(np.asarray(values[nm], dtype=float), (n,)) if np.ndim(values[nm]) == 0 \
                else np.asarray(values[nm], dtype=float)
            if arr.shape != (n,):
                raise ValueError(f"parameter entry {nm!r} has shape {arr.shape}, expected ({n},)")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"parameter entry {nm!r} = {arr} contains NaN or inf ({unit})")
            out[self.slice(nm)] = arr
        return out

    def unpack(self, vec) -> dict:
        vec = np.asarray(vec, dtype=float).ravel()
        if vec.size != self.size:
            raise ValueError(f"parameter vector has {vec.size} entries, expected {self.size}")
        return {nm: vec[self.slice(nm)].copy() for nm, _, _ in self.entries}


def make_layout(topology: Topology) -> ParameterLayout:
    nl, nb, nc = topology.n_legs, topology.n_bars, topology.n_cables
    return ParameterLayout((
        ("gravity", 1, "m/s^2"),
        ("half_bar_length", nl, "m"),
        ("leg_bar_mass", nl, "kg"),
        ("attached_mass", nl, "kg"),
        ("attached_offset", nl, "m"),
        ("attached_uniform", 1, "1 = spread uniformly, 0 = point masses"),
        ("joint_stiffness", nl, "N m/rad"),
        ("rest_angle", nl, "rad"),
        ("joint_damping", nl, "N m s/rad"),
        ("roll_stiffness", nl, "N m/rad"),
        ("roll_damping", nl, "N m s/rad"),
        ("joint_max", 1, "rad"),
        ("joint_min", 1, "rad"),
        ("limit_steepness", 1, "1/rad"),
        ("limit_energy", 1, "J"),
        ("bar_length", nb, "m"),
        ("bar_mass", nb, "kg"),
        ("cable_stiffness", nc, "N/m"),
        ("cable_rest_length", nc, "m"),
        ("cable_damping", nc, "N s/m"),
        ("cable_smoothing", 1, "m (smooth cable law only)"),
        ("ground_stiffness", 1, "N/m^n"),
        ("ground_exponent", 1, "-"),
        ("ground_damping", 1, "s/m"),
        ("mu_s", 1, "-"),
        ("mu_k", 1, "-"),
        ("stribeck_velocity", 1, "m/s"),
        ("stribeck_exponent", 1, "-"),
        ("friction_reg_velocity", 1, "m/s"),
        ("member_contact_stiffness", 1, "N/m"),
        ("member_contact_damping", 1, "N s/m"),
        ("bar_radius", 1, "m"),
        ("stabilisation_rate", 1, "1/s (Baumgarte rate of the rigid-rod constraints)"),
        ("motor_torque", 1, "N m (actuator: nominal jump torque)"),
        ("motor_torque_limit", 1, "N m (actuator: |torque| limit of every motor)"),
        ("motor_stall_torque", 1, "N m (actuator envelope: stall torque of the torque-speed line)"),
        ("motor_no_load_speed", 1, "rad/s (actuator envelope: no-load speed of the torque-speed line)"),
        ("motor_power_limit", 1, "W (actuator envelope: |torque * joint speed| bound)"),
    ))


def parameter_vector(params, topology: Topology, overrides: dict | None = None,
                     stabilisation_rate: float | None = None, cable_smoothing: float | None = None) -> np.ndarray:
    """Fill the runtime vector from ``params`` (a :class:`~el_tensegrity.params.Params`).

    ``overrides`` replaces whole entries (e.g. ``{"cable_rest_length": perturbed_array}``) for imperfect
    robots.  Bar lengths come from the topology's reference geometry; bar mass from density, radius, length.
    ``stabilisation_rate`` (1/s) and ``cable_smoothing`` (m), when given, override
    ``params.stabilisation_rate_per_s`` and ``params.cable_smoothing_m`` (checked by the same rules);
    prefer setting the fields, which a TOML file keeps.
    """
    if stabilisation_rate is not None:
        stabilisation_rate = FIELD_RULES["stabilisation_rate_per_s"].check("stabilisation_rate",
                                                                           stabilisation_rate)
    if cable_smoothing is not None:
        cable_smoothing = FIELD_RULES["cable_smoothing_m"].check("cable_smoothing", cable_smoothing)
    layout = make_layout(topology)
    nl, nb, nc = topology.n_legs, topology.n_bars, topology.n_cables
    bar_len = topology.bar_lengths() if nb else np.zeros(0)
    area = np.pi * params.bar_radius_m ** 2
    values = {
        "gravity": params.gravity_m_s2,
        "half_bar_length": np.full(nl, params.half_bar_length_m),
        "leg_bar_mass": np.full(nl, params.bar_mass_kg),
        "attached_mass": np.full(nl, params.attached_mass_kg),
        "attached_offset": np.full(nl, params.attached_mass_offset_m),
        "attached_uniform": 1.0 if params.attached_mass_placement == "uniform" else 0.0,
        "joint_stiffness": np.full(nl, params.joint_stiffness_Nm_per_rad),
        "rest_angle": np.full(nl, params.rest_angle_rad),
        "joint_damping": np.full(nl, params.joint_damping_Nms_per_rad),
        "roll_stiffness": np.full(nl, params.roll_stiffness_Nm_per_rad),
        "roll_damping": np.full(nl, params.roll_damping_Nms_per_rad),
        "joint_max": params.joint_max_rad,
        "joint_min": params.joint_min_rad,
        "limit_steepness": params.limit_steepness_per_rad,
        "limit_energy": params.limit_energy_J,
        "bar_length": bar_len,
        "bar_mass": params.bar_density_kg_m3 * area * bar_len,
        "cable_stiffness": np.full(nc, params.cable_stiffness_N_per_m),
        "cable_rest_length": np.full(nc, params.cable_rest_length_effective_m),
        "cable_damping": np.full(nc, params.cable_damping_Ns_per_m),
        "cable_smoothing": params.cable_smoothing_m if cable_smoothing is None else cable_smoothing,
        "ground_stiffness": params.ground_stiffness,
        "ground_exponent": params.ground_exponent,
        "ground_damping": params.ground_damping_s_per_m,
        "mu_s": params.friction_mu_s,
        "mu_k": params.friction_mu_k,
        "stribeck_velocity": params.stribeck_velocity_m_s,
        "stribeck_exponent": params.stribeck_exponent,
        "friction_reg_velocity": params.friction_reg_velocity_m_s,
        "member_contact_stiffness": params.member_contact_stiffness_N_per_m,
        "member_contact_damping": params.member_contact_damping_Ns_per_m,
        "bar_radius": params.bar_radius_m,
        "stabilisation_rate": (params.stabilisation_rate_per_s if stabilisation_rate is None
                               else stabilisation_rate),
        "motor_torque": params.motor_torque_Nm,
        "motor_torque_limit": params.motor_torque_limit_Nm,
        "motor_stall_torque": params.motor_stall_torque_Nm,
        "motor_no_load_speed": params.motor_no_load_speed_rad_s,
        "motor_power_limit": params.motor_power_limit_W,
    }
    if params.pair_joint_stiffness_Nm_per_rad is not None or params.other_attached_mass_kg is not None:
        pair = topology.jumping_pair(topology.default_face) if topology.default_face is not None else None
        if pair is None:
            raise ValueError("pair_joint_stiffness_Nm_per_rad / other_attached_mass_kg are not allowed for a "
                             "topology whose rest face has no jumping pair: leave them None")
        in_pair = np.isin(np.arange(nl), pair)
        if params.pair_joint_stiffness_Nm_per_rad is not None:
            values["joint_stiffness"] = np.where(in_pair, params.pair_joint_stiffness_Nm_per_rad,
                                                 params.joint_stiffness_Nm_per_rad)
        if params.other_attached_mass_kg is not None:
            values["attached_mass"] = np.where(in_pair, params.attached_mass_kg, params.other_attached_mass_kg)
    for k, v in (overrides or {}).items():
        if k not in values:
            raise KeyError(f"override {k!r} is not a parameter vector entry; entries: {sorted(values)}")
        values[k] = v
    return layout.pack(values)
