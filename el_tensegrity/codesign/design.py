"""Design variables of the robot, their physical bounds, the total-mass model and the map
design vector ``d`` → :class:`~el_tensegrity.params.Params` → runtime vector ``p``.

Every design variable ends up in entries of the runtime parameter vector ``p`` (tagged ``design`` in
:data:`~el_tensegrity.params.layout.ENTRY_TAGS`), which is a symbolic input of every model Function and of
every integrator.  The map ``d → p`` is written once with CasADi operations (:meth:`DesignSpace.p_expr`), so
the same code gives the numeric vector and, on a symbol, the Jacobian ``∂p/∂d`` that carries the IDAS
sensitivities ``∂apex/∂p`` to the design.  The numeric path goes through the one rule table
(:meth:`DesignSpace.to_params` builds a validated ``Params``; :meth:`DesignSpace.to_p` fills the vector from
it), and a test checks that both paths agree entry by entry.

Mass model (report table 2.1, model notes): a leg is a solid carbon-fibre bar of length ``l`` and radius
``r`` (mass ``ρ π r² l``) plus the attached motor + battery mass.  The attached mass of a leg is
``m_battery + m_motor``; for the four legs outside the jumping pair the motor may be a lighter one of the same
class, ``m_motor' = φ m_motor``, whose torque scales with its mass, ``τ' = φ τ_max`` (a geared DC motor of one
technology has a roughly constant output torque per unit mass: its stall torque grows with the rotor volume
and the gear stages in proportion to the housing).  The report gives only the sum 0.618 kg; the split
0.500 kg motor + 0.118 kg battery is this module's stated assumption (:data:`MOTOR_MASS_KG`).  The total mass
``Σ_legs (ρ π r² l + m_attached)`` therefore changes with the leg length and with φ, never silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..params import Params, preset

__all__ = ["DesignVariable", "DESIGN_VARIABLES", "DEFAULT_VARIABLES", "DesignSpace", "MOTOR_MASS_KG",
           "BATTERY_MASS_KG"]

#: Share of the report's attached mass (0.618 kg per leg, table 2.1) that is the motor.  The report does not
#: split it; 0.5 kg is the mass class of a 50 N·m planetary DC gear-motor (an assumption, stated).
MOTOR_MASS_KG = 0.500
#: The rest of the attached mass: battery, wiring, cam and winder (0.618 − 0.500 kg).
BATTERY_MASS_KG = 0.118


@dataclass(frozen=True)
class DesignVariable:
    """One design variable: name, unit, physical bounds and where they come from."""

    name: str
    unit: str
    lower: float
    upper: float
    meaning: str
    bounds_source: str

    def check(self, value: float) -> float:
        v = float(value)
        if not (math.isfinite(v) and self.lower <= v <= self.upper):
            raise ValueError(f"design variable {self.name} = {value!r} is not allowed: must be in "
                             f"[{self.lower:g}, {self.upper:g}] {self.unit} ({self.bounds_source})")
        return v


#: Every design variable the co-design knows.  Bounds are physical (what can be bought or built), not
#: numerical conveniences; the constraints (:mod:`el_tensegrity.codesign.constraints`) decide feasibility inside them.
DESIGN_VARIABLES: dict[str, DesignVariable] = {v.name: v for v in (
    DesignVariable("kappa_pair", "N·m/rad", 15.0, 150.0,
                   "torsion stiffness κ of the two legs of the jumping pair",
                   "report fig 2.9 sweeps κ 10–100 N·m/rad; off-the-shelf torsion springs of this size span "
                   "~10–150 N·m/rad; below ~30 the 50 N·m compression collapses (docs/statics.md), which the "
                   "constraints see"),
    DesignVariable("kappa_other", "N·m/rad", 15.0, 150.0,
                   "torsion stiffness κ of the four other legs (report ch. 6: legs for rolling)",
                   "the torsion springs of kappa_pair (~10–150 N·m/rad); stiff legs hold the shape on "
                   "landing, soft ones fold under the robot's weight (the constraints see it)"),
    DesignVariable("cable_stiffness", "N/m", 300.0, 6000.0,
                   "stiffness k of every cable",
                   "report fig 2.10 sweeps k 300–5000 N/m (elastic cords of this length); collapse below "
                   "~750 N/m at table 2.1 (docs/statics.md)"),
    DesignVariable("prestrain", "-", 0.05, 0.40,
                   "cable prestrain δ of eq 2.4 (sets the cable rest length)",
                   "report figs 2.13/2.14 sweep δ 0–45 %; slack cables below ~7 %, joint clearance lost "
                   "above ~36 % (docs/statics.md)"),
    DesignVariable("mass_position", "-", 0.05, 0.90,
                   "distance of the attached point masses from the joint as a fraction of the half-bar "
                   "length (report 4.3: 'close to the joint')",
                   "a motor body is ~3–4 cm long: its centre cannot sit closer than ~5 % of a 15 cm "
                   "half-bar to the joint, nor past the cable attachment at the end (90 %)"),
    DesignVariable("leg_length", "m", 0.20, 0.45,
                   "stretched leg length l_l (bar mass ρ π r² l_l follows)",
                   "report figs 2.7/2.8 sweep 15–55 cm; above ~54 cm the relaxed joints touch the ground, "
                   "below 20 cm the 0.5 kg motor no longer fits on a half-bar"),
    DesignVariable("other_motor_fraction", "-", 0.2, 1.0,
                   "mass of the motors on the four non-jumping legs as a fraction φ of the jumping motors' "
                   "(0.5 kg); their torque limit scales with it, τ' = φ τ_max",
                   "φ = 1: the report's identical motors; φ = 0.2: a 0.1 kg, 10 N·m gear-motor, the "
                   "smallest that still bends a κ = 35 N·m/rad leg by ~15° for rolling"),
)}

#: The default design vector of the co-design (every variable).
DEFAULT_VARIABLES = tuple(DESIGN_VARIABLES)


class DesignSpace:
    """A selection of :data:`DESIGN_VARIABLES` around a base :class:`Params` (default: table 2.2,
    the ``optimal`` preset).  Variables not selected keep their base value.

    ``face`` selects the jumping pair (default: the topology's rest face).
    """

    def __init__(self, model, names=DEFAULT_VARIABLES, base: Params | None = None, face=None):
        unknown = [n for n in names if n not in DESIGN_VARIABLES]
        if unknown or not names:
            raise ValueError(f"design variables {unknown or list(names)} are not allowed: choose from "
                             f"{list(DESIGN_VARIABLES)}")
        self.model = model
        self.names = tuple(names)
        self.variables = [DESIGN_VARIABLES[n] for n in self.names]
        self.base = base if base is not None else preset("optimal")
        if self.base.attached_mass_placement != "point":
            raise ValueError("DesignSpace needs attached_mass_placement = 'point' (mass_position moves "
                             "point masses)")
        t = model.topology
        self.face = tuple(face) if face is not None else t.default_face
        self.pair = t.jumping_pair(self.face)
        if self.pair is None:
            raise ValueError(f"face {self.face} has no jumping pair; give an open face")
        self.n = len(self.names)
        self._p_base = model.parameters(self.base)
        self._base_full = self.full_defaults(self.base)

    # ------------------------------------------------------------------ vectors
    @staticmethod
    def full_defaults(base: Params) -> dict:
        """Every design variable's value in ``base`` (table 2.2 for the optimal preset)."""
        return {
            "kappa_pair": base.joint_stiffness_Nm_per_rad,
            "kappa_other": base.joint_stiffness_Nm_per_rad,
            "cable_stiffness": base.cable_stiffness_N_per_m,
            "prestrain": base.cable_prestrain,
            "mass_position": base.attached_mass_offset_m / base.half_bar_length_m,
            "leg_length": base.leg_length_m,
            "other_motor_fraction": 1.0,
        }

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lower for v in self.variables])

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.upper for v in self.variables])

    @property
    def x0(self) -> np.ndarray:
        """The base design (clipped into the bounds)."""
        return np.clip([self._base_full[n] for n in self.names], self.lower, self.upper)

    @property
    def scale(self) -> np.ndarray:
        """Width of each variable's box: the optimisers work in d / scale."""
        return self.upper - self.lower

    def as_dict(self, d) -> dict:
        d = np.asarray(d, float).ravel()
        if d.size != self.n:
            raise ValueError(f"design vector has {d.size} entries, expected {self.n} ({list(self.names)})")
        return {n: float(v) for n, v in zip(self.names, d)}

    def full(self, d) -> dict:
        """Every design variable (selected ones from ``d``, the rest from the base)."""
        out = dict(self._base_full)
        out.update(self.as_dict(d))
        return out

    def check(self, d) -> np.ndarray:
        vals = self.as_dict(d)
        return np.array([DESIGN_VARIABLES[n].check(v) for n, v in vals.items()])

    # ------------------------------------------------------------------ the map d -> p
    def p_expr(self, d):
        """The runtime vector as a CasADi expression of ``d`` (SX/MX symbol or DM).

        Entries written: half_bar_length, leg_bar_mass, attached_mass, attached_offset, joint_stiffness,
        cable_stiffness, cable_rest_length (eq 2.4 with the rest end-node distance, docs/parameters.md);
        everything else is the base's."""
        b, lay, t = self.base, self.model.layout, self.model.topology
        full = {n: self._base_full[n] for n in DESIGN_VARIABLES}
        for i, n in enumerate(self.names):
            full[n] = d[i]
        nl, nc = t.n_legs, t.n_cables
        pair = np.zeros(nl)
        pair[list(self.pair)] = 1.0
        other = 1.0 - pair
        l = full["leg_length"]
        half = l / 2
        bar_mass = b.bar_density_kg_m3 * math.pi * b.bar_radius_m ** 2 * l
        m_other = BATTERY_MASS_KG + full["other_motor_fraction"] * MOTOR_MASS_KG
        m_pair = b.attached_mass_kg
        rest_len = math.sqrt(6.0) / 4.0 * l * math.sin(b.rest_angle_rad / 2.0) * (1.0 - full["prestrain"])
        entries = {
            "half_bar_length": ca.repmat(half, nl, 1),
            "leg_bar_mass": ca.repmat(bar_mass, nl, 1),
            "attached_mass": ca.DM(pair) * m_pair + ca.DM(other) * m_other,
            "attached_offset": ca.repmat(full["mass_position"] * half, nl, 1),
            "joint_stiffness": ca.DM(pair) * full["kappa_pair"] + ca.DM(other) * full["kappa_other"],
            "cable_stiffness": ca.repmat(full["cable_stiffness"], nc, 1),
            "cable_rest_length": ca.repmat(rest_len, nc, 1),
        }
        parts, start = [], 0
        for nm, n_el, _ in lay.entries:
            sl = lay.slice(nm)
            parts.append(entries[nm] if nm in entries else ca.DM(self._p_base[sl]))
            start += n_el
        return ca.vertcat(*parts)

    def p_function(self) -> ca.Function:
        """``p_of_d(d) -> p`` as a CasADi Function (SX)."""
        d = ca.SX.sym("d", self.n)
        return ca.Function("p_of_d", [d], [self.p_expr(d)], ["d"], ["p"])

    # ------------------------------------------------------------------ the validated path
    def to_params(self, d) -> Params:
        """Validated :class:`Params` of the design: every value goes through the rule table, the per-leg
        ones as ``pair_joint_stiffness_Nm_per_rad`` and ``other_attached_mass_kg`` (the legs of the rest
        face's jumping pair and the others), so a TOML file of it is the whole design."""
        self.check(d)
        if self.face != self.model.topology.default_face:
            raise ValueError(f"to_params needs the rest face {self.model.topology.default_face} (the Params "
                             f"per-leg fields refer to its jumping pair); this space uses face {self.face}")
        f = self.full(d)
        return self.base.replace(
            leg_length_m=f["leg_length"], joint_stiffness_Nm_per_rad=f["kappa_other"],
            pair_joint_stiffness_Nm_per_rad=f["kappa_pair"],
            other_attached_mass_kg=BATTERY_MASS_KG + f["other_motor_fraction"] * MOTOR_MASS_KG,
            cable_stiffness_N_per_m=f["cable_stiffness"], cable_prestrain=f["prestrain"],
            attached_mass_offset_m=f["mass_position"] * f["leg_length"] / 2, cable_rest_length_m=None)

    def to_p(self, d) -> np.ndarray:
        """Runtime vector of the design through the validated Params."""
        return self.model.parameters(self.to_params(d))

    # ------------------------------------------------------------------ derived figures
    def total_mass_kg(self, d) -> float:
        """Σ_legs (ρ π r² l + m_attached) (kg)."""
        p = self.to_p(d)
        v = self.model.layout.unpack(p)
        return float(np.sum(v["leg_bar_mass"]) + np.sum(v["attached_mass"]) + np.sum(v["bar_mass"]))

    def save_toml(self, d, path) -> Params:
        """Write the design as a parameter file (``el-tensegrity simulate --params FILE``); returns it."""
        from ..params import save_toml
        P = self.to_params(d)
        save_toml(P, path)
        return P

    def other_motor_torque_limit_Nm(self, d) -> float:
        """Torque limit of the lighter motors on the four other legs, φ τ_max (N·m)."""
        return self.full(d)["other_motor_fraction"] * self.base.motor_torque_limit_Nm
