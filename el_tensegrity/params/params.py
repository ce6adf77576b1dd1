"""Physical parameters of the jumping 6-leg tensegrity robot.

Everything here is a validated, immutable :class:`Params` dataclass. Its
defaults are the "standard" preset of the report (table 2.1).

Units
-----
Every value is in SI units, with one exception: angles are in **degrees**, and
those fields end in ``_deg``. Each field name ends in its unit (``_m``,
``_kg``, ``_N_per_m``, ``_Nm_per_rad`` ...). Dimensionless values have no
suffix. The ``*_rad`` properties (:attr:`Params.rest_angle_rad`,
:attr:`Params.joint_max_rad`, :attr:`Params.joint_min_rad`) give the angles in
radians. Those are what the dynamics and the joint-limit barrier use.

Sign conventions
----------------
* A joint angle ``alpha`` is the *interior* angle between the two half-bars of
  a leg: ``180 deg`` is a straight leg and smaller values mean a more folded
  (compressed) leg. The joint limits require ``joint_min_deg <= alpha <=
  joint_max_deg``.
* Stiffness, damping, torque, friction coefficients and gravity are stored as
  non-negative **magnitudes**. The dynamics layer decides which way they act:

  - gravity acts along ``-z`` with magnitude ``gravity_m_s2``;
  - ``motor_torque_Nm`` is the torque magnitude that compresses a leg (it closes
    the joint, which decreases ``alpha``). ``motor_torque_limit_Nm`` is the
    symmetric actuator limit ``|tau| <= motor_torque_limit_Nm``;
  - cables pull only. They exert force only while their length is greater than
    the rest length (taut), and so does their damping;
  - the joint spring pulls ``alpha`` back towards ``rest_angle_deg``.
* The joint-limit barrier (``alpha`` in rad) is
  ``V = E0 * (exp(p*(alpha - alpha_max)) + exp(p*(alpha_min - alpha)))``
  with ``E0 = limit_energy_J`` and ``p = limit_steepness_per_rad``.
* Ground contact (Hunt-Crossley): ``F_N = k_g * d**n * (1 + c_g * d_dot)`` for
  penetration ``d > 0`` (``d_dot > 0`` while penetrating deeper), with
  ``k_g = ground_stiffness`` [N/m^n], ``n = ground_exponent`` and
  ``c_g = ground_damping_s_per_m``.
* Friction (Stribeck): ``mu(v) = mu_k + (mu_s - mu_k) * exp(-(|v|/v_s)**e)``
  with ``v_s = stribeck_velocity_m_s`` and ``e = stribeck_exponent``. The sign of
  the slip velocity ``sgn(v_T)`` is smoothed over ``friction_reg_velocity_m_s``.

Numerics
--------
``stabilisation_rate_per_s`` (the Baumgarte rate of the rigid-member
constraints) and ``cable_smoothing_m`` (the width of the smooth cable law) are
choices of the numerical model, not properties of the robot. They are fields
here so that a parameter file records every value a result depends on.

Damping
-------
The report (section 3.2.5) gives damping as dimensionless ratios ``zeta``. This
module stores physical SI damping coefficients. Convert a ratio with
:func:`damping_from_ratio`:

* cable:  ``c = zeta * 2 * sqrt(k * m_eff)`` where ``m_eff = m1*m2/(m1+m2)`` is the
  reduced mass of the cable's two end nodes (:func:`reduced_mass`);
* joint:  ``c = zeta * 2 * sqrt(kappa * I_eff)`` where ``I_eff`` is the effective
  moment of inertia about the joint.

Validation
----------
There is one rule for each field, kept in :data:`FIELD_RULES` (built from the
dataclass field metadata). Cross-field rules are in :data:`CROSS_RULES`. The
checks, the generated docs and the error messages all come from these two
tables. A rule that fails raises :class:`ParameterError`, a ``ValueError``,
whose message names the field, the value and the allowed range, e.g.
``cable_stiffness_N_per_m = -1.0 is not allowed: must be > 0 (N/m)``.

Files
-----
:func:`load_toml` / :func:`save_toml` read and write flat TOML files (top-level
keys are field names, plus an optional ``preset = "..."`` base).
:func:`save_toml` writes atomically and the round trip is exact.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import operator
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from . import plausibility as _plaus

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

__all__ = [
    "ParameterError",
    "ImplausibleParameters",
    "Rule",
    "CrossRule",
    "PlausibilityRule",
    "Params",
    "FIELD_RULES",
    "CROSS_RULES",
    "PLAUSIBILITY_RULES",
    "PRESETS",
    "preset",
    "damping_from_ratio",
    "reduced_mass",
    "load_toml",
    "loads_toml",
    "read_toml",
    "save_toml",
    "dumps_toml",
]


class ParameterError(ValueError):
    """Raised for an invalid parameter value, name, preset or parameter file.

    ``field`` holds the offending field or key name when there is exactly one
    (otherwise ``None``).
    """

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class ImplausibleParameters(ParameterError):
    """Raised when every field is in its range but the combination is not physically plausible (a body
    without mass, a structure too stiff for its masses to integrate); ``rule`` names the
    :class:`PlausibilityRule` that failed, ``field`` the field that dominates it."""

    def __init__(self, message: str, field: str | None = None, rule: str | None = None) -> None:
        super().__init__(message, field=field)
        self.rule = rule


def _short_repr(value: Any) -> str:
    """``repr`` for messages, with a huge integer shortened (a TOML file may hold 400 digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** 20:
        digits = len(str(abs(value))) if abs(value) < 10 ** 4000 else "more than 4000"
        return f"{'-' if value < 0 else ''}<an integer of {digits} digits>"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


# --------------------------------------------------------------------------
# Rule table
# --------------------------------------------------------------------------


def _fmt(x: float) -> str:
    """Short bound formatting: 0 instead of 0.0, 180 instead of 180.0."""
    return repr(int(x)) if float(x).is_integer() and abs(x) < 1e15 else repr(x)


@dataclass(frozen=True)
class Rule:
    """Validation and documentation rule for one :class:`Params` field.

    Numeric rules use ``gt``/``ge`` (lower bound, exclusive/inclusive) and
    ``lt``/``le`` (upper bound). Categorical rules use ``choices``.
    ``optional`` allows ``None``.
    """

    unit: str
    doc: str
    ref: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[str, ...] | None = None
    optional: bool = False

    @property
    def kind(self) -> str:
        """``"choice"`` for string fields, otherwise ``"real"``."""
        return "choice" if self.choices is not None else "real"

    def describe(self) -> str:
        """Human-readable constraint, e.g. ``must be in (0, 180] (deg)``."""
        if self.choices is not None:
            text = "must be one of " + ", ".join(repr(c) for c in self.choices)
        else:
            lo = (f"> {_fmt(self.gt)}" if self.gt is not None
                  else f">= {_fmt(self.ge)}" if self.ge is not None else None)
            hi = (f"< {_fmt(self.lt)}" if self.lt is not None
                  else f"<= {_fmt(self.le)}" if self.le is not None else None)
            if lo and hi:
                lb = "(" if self.gt is not None else "["
                rb = ")" if self.lt is not None else "]"
                lv = self.gt if self.gt is not None else self.ge
                hv = self.lt if self.lt is not None else self.le
                text = f"must be in {lb}{_fmt(lv)}, {_fmt(hv)}{rb}"
            elif lo or hi:
                text = f"must be {lo or hi}"
            else:
                text = "must be a finite real number"
        if self.optional:
            text += " or None"
        if self.unit:
            text += f" ({self.unit})"
        return text

    def check(self, name: str, value: Any) -> Any:
        """Return the normalised value (ints become floats) or raise ParameterError."""

        def fail(extra: str = "") -> ParameterError:
            return ParameterError(
                f"{name} = {_short_repr(value)} is not allowed: {self.describe()}{extra}", field=name
            )

        if value is None:
            if self.optional:
                return None
            raise fail(", got None")
        if self.choices is not None:
            if not isinstance(value, str):
                raise fail(f", got {type(value).__name__}")
            if value not in self.choices:
                raise fail()
            return value
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise fail(f"; expected a real number, got {type(value).__name__}")
        try:
            x = float(value)
        except OverflowError:
            raise fail("; the value is too large for a floating-point number") from None
        if not math.isfinite(x):
            raise fail("; the value must be finite")
        if ((self.gt is not None and not x > self.gt)
                or (self.ge is not None and not x >= self.ge)
                or (self.lt is not None and not x < self.lt)
                or (self.le is not None and not x <= self.le)):
            raise fail()
        return x


def _param(default: Any, unit: str, doc: str, ref: str = "", **bounds: Any) -> Any:
    """Dataclass field with its :class:`Rule` in the metadata (the one rule table)."""
    return field(default=default, metadata={"rule": Rule(unit, doc, ref, **bounds)})


_REF21 = "report table 2.1"
_GROUND = "this project (the report bounds z >= 0 by integrator limits, sec. 3.1.3)"
_FRICTION = "report sec. 3.1.3, eq. 3.3-3.6"
_MEMBER = "this project; not in the report"
_MOTOR = ("datasheet of a 24 V brushless-DC gear-motor with a ~500:1 gear head (0.855 kg; "
          "44.7 N·m at 29.0 rpm, 33.1 rpm no load), docs/ocp.md")


@dataclass(frozen=True)
class CrossRule:
    """A rule relating ``name`` to a bound computed from other fields.

    It holds when ``op(params.<name>, bound(params))`` is true. ``bound_desc`` is
    the bound as the message shows it (e.g. ``"leg_length_m/4"``).
    """

    name: str
    op: str
    bound_desc: str
    bound: Callable[["Params"], float]
    unit: str = ""

    _OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}

    def holds(self, p: "Params") -> bool:
        return bool(self._OPS[self.op](getattr(p, self.name), self.bound(p)))

    def error(self, p: "Params") -> ParameterError:
        value = getattr(p, self.name)
        desc = f"{self.bound_desc} = {self.bound(p)!r}"
        unit = f" ({self.unit})" if self.unit else ""
        return ParameterError(
            f"{self.name} = {value!r} is not allowed: must be {self.op} {desc}{unit}",
            field=self.name,
        )


# --------------------------------------------------------------------------
# Params
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Params:
    # The class docstring is built from FIELD_RULES below (one line per field).

    # -- geometry and mass -------------------------------------------------
    leg_length_m: float = _param(
        0.30, "m", "total stretched leg length l_l (two half-bars of l_l/2)", _REF21, gt=0)
    bar_radius_m: float = _param(
        0.005, "m", "radius of the (solid) carbon-fibre bar; also < leg_length_m/4",
        _REF21, gt=0)
    bar_density_kg_m3: float = _param(
        1900.0, "kg/m^3", "bar material density rho (carbon fibre)", _REF21, gt=0)
    attached_mass_kg: float = _param(
        0.618, "kg", "motor + battery mass attached to each leg", _REF21, ge=0)
    attached_mass_placement: str = _param(
        "point", "", "'point': the attached mass is split equally between the two "
        "half-bars as point masses attached_mass_offset_m from the joint; 'uniform': "
        "spread uniformly along the half-bars", "report sec. 2.1",
        choices=("point", "uniform"))
    attached_mass_offset_m: float = _param(
        0.02, "m", "distance of each attached point mass from the joint along its "
        "half-bar; also < half_bar_length_m", "report sec. 2.1", ge=0)
    other_attached_mass_kg: float | None = _param(
        None, "kg", "attached mass of each leg outside the jumping pair of the rest face (lighter motors "
        "for rolling); None = attached_mass_kg", "report ch. 6 (legs for jumping and for rolling)",
        ge=0, optional=True)
    # -- springs -------------------------------------------------------------
    joint_stiffness_Nm_per_rad: float = _param(
        50.0, "N·m/rad", "torsional joint stiffness kappa (the report writes N/rad)",
        _REF21, gt=0)
    pair_joint_stiffness_Nm_per_rad: float | None = _param(
        None, "N·m/rad", "torsional stiffness of the two legs of the rest face's jumping pair; None = "
        "joint_stiffness_Nm_per_rad", "report ch. 6 (legs for jumping and for rolling)", gt=0, optional=True)
    cable_stiffness_N_per_m: float = _param(
        2500.0, "N/m", "cable stiffness k (tension only)", _REF21, gt=0)
    rest_angle_deg: float = _param(
        160.0, "deg", "joint rest angle alpha_r (interior angle, 180 = straight)",
        _REF21, gt=0, le=180)
    cable_prestrain: float = _param(
        0.20, "-", "cable prestrain delta of eq. 2.4", "report eq. 2.4, table 2.1",
        ge=0, lt=1)
    cable_rest_length_m: float | None = _param(
        None, "m", "explicit cable rest length; None = derived from eq. 2.4 "
        "(cable_rest_length_eq24_m)", "report eq. 2.4", gt=0, optional=True)
    # -- damping ---------------------------------------------------------------
    cable_damping_Ns_per_m: float = _param(
        2.0, "N·s/m", "cable damping c (acts only while the cable is taut); "
        "from a ratio: damping_from_ratio(zeta, k, m_eff)", "report sec. 3.2.5", ge=0)
    joint_damping_Nms_per_rad: float = _param(
        0.01, "N·m·s/rad", "joint bending damping; from a ratio: "
        "damping_from_ratio(zeta, kappa, I_eff)", "report sec. 3.2.5", ge=0)
    roll_stiffness_Nm_per_rad: float = _param(
        30.0, "N·m/rad", "bend-plane roll spring about the leg axis (0 = free roll)",
        "this project; not in the report (its Simscape legs roll freely, sec. 4.3)", ge=0)
    roll_damping_Nms_per_rad: float = _param(
        0.05, "N·m·s/rad", "bend-plane roll damping about the leg axis",
        "this project; not in the report", ge=0)
    # -- joint limits (exponential barrier) ------------------------------------
    joint_max_deg: float = _param(
        160.0, "deg", "upper joint limit alpha_max (interior angle)",
        "report sec. 2.2", gt=0, le=180)
    joint_min_deg: float = _param(
        30.0, "deg", "lower joint limit alpha_min; also < joint_max_deg",
        "report sec. 2.2", gt=0, le=180)
    limit_steepness_per_rad: float = _param(
        200.0, "1/rad", "barrier steepness p", "report sec. 2.2", gt=0)
    limit_energy_J: float = _param(
        0.01, "J", "barrier energy scale E0", "report sec. 2.2", gt=0)
    # -- motor -------------------------------------------------------------------
    motor_torque_Nm: float = _param(
        50.0, "N·m", "motor torque tau_m used to compress a leg; also "
        "<= motor_torque_limit_Nm", _REF21, ge=0)
    motor_torque_limit_Nm: float = _param(
        50.0, "N·m", "actuator torque limit tau_max: 0 <= tau <= tau_max ('winding') or "
        "|tau| <= tau_max ('bidirectional')", _REF21, gt=0)
    motor_actuator: str = _param(
        "winding", "", "'winding': the report's cam-and-winder, 0 <= tau <= tau_max (closes the joint or "
        "brakes its opening, never pushes it open); 'bidirectional': |tau| <= tau_max",
        "report sec. 1.1 (cam, motor, gearbox)", choices=("winding", "bidirectional"))
    motor_envelope: str = _param(
        "envelope", "", "'envelope': the DC gear-motor envelope holds at every instant (torque-speed line "
        "in the driving quadrant, |tau*omega| <= motor_power_limit_W); 'ideal': only the torque bounds",
        _MOTOR, choices=("envelope", "ideal"))
    motor_stall_torque_Nm: float = _param(
        361.0, "N·m", "stall torque tau_stall of the torque-speed line |tau| <= tau_stall*(1 - |omega|/omega_0) "
        "in the driving quadrant (tau*omega closing the way tau turns; omega the joint speed)", _MOTOR, gt=0)
    motor_no_load_speed_rad_s: float = _param(
        3.466, "rad/s", "no-load output speed omega_0 of the torque-speed line (33.1 rpm)", _MOTOR, gt=0)
    motor_power_limit_W: float = _param(
        136.0, "W", "mechanical power bound |tau*omega| <= P_max (driving and braking)", _MOTOR, gt=0)
    # -- environment / ground contact ------------------------------------------
    gravity_m_s2: float = _param(
        9.81, "m/s^2", "gravitational acceleration along -z (0 allowed for tests)",
        "", ge=0)
    ground_stiffness: float = _param(
        4.0e6, "N/m^ground_exponent", "Hunt-Crossley normal stiffness k_g (4e6: the standard-jump "
        "apex is converged, docs/simulation.md)", _GROUND, gt=0)
    ground_exponent: float = _param(
        1.5, "-", "Hunt-Crossley exponent n", _GROUND, ge=1)
    ground_damping_s_per_m: float = _param(
        1.0, "s/m", "Hunt-Crossley damping factor c_g: F = k_g*d^n*(1 + c_g*d_dot)",
        _GROUND, ge=0)
    friction_mu_s: float = _param(
        0.45, "-", "static friction coefficient mu_s", _FRICTION, ge=0)
    friction_mu_k: float = _param(
        0.35, "-", "kinetic friction coefficient mu_k; also <= friction_mu_s",
        _FRICTION, ge=0)
    stribeck_velocity_m_s: float = _param(
        0.2, "m/s", "Stribeck velocity v_s", _FRICTION, gt=0)
    stribeck_exponent: float = _param(
        2.0, "-", "Stribeck exponent", _FRICTION, gt=0)
    friction_reg_velocity_m_s: float = _param(
        1.0e-3, "m/s", "regularisation velocity of sgn(v_T) near zero slip",
        "this project (the report's sgn, eq. 3.6, is exact)", gt=0)
    member_contact_stiffness_N_per_m: float = _param(
        2.0e4, "N/m", "penalty stiffness between bar cylinders", _MEMBER, gt=0)
    member_contact_damping_Ns_per_m: float = _param(
        5.0, "N·s/m", "penalty damping between bar cylinders", _MEMBER, ge=0)
    # -- numerics ------------------------------------------------------------------
    stabilisation_rate_per_s: float = _param(
        200.0, "1/s", "Baumgarte rate beta of the rigid-member constraints: "
        "J*q_ddot + J_dot*q_dot + 2*beta*J*q_dot + beta^2*g = 0 (0 = no drift correction)", "", ge=0)
    cable_smoothing_m: float = _param(
        1.0e-3, "m", "softplus width of the smooth cable law (build_model(cable_law='smooth') only)",
        "", gt=0)

    # ---------------------------------------------------------------- checks
    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = f.metadata["rule"].check(f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, value)
        for rule in CROSS_RULES:
            if not rule.holds(self):
                raise rule.error(self)
        for prule in PLAUSIBILITY_RULES:
            prule.check(self)

    # --------------------------------------------------------------- derived
    @property
    def half_bar_length_m(self) -> float:
        """Half-bar length ``l_l / 2`` [m]."""
        return self.leg_length_m / 2.0

    @property
    def bar_mass_kg(self) -> float:
        """Bar mass of one leg ``m_b = rho * pi * r**2 * l_l`` [kg] (both half-bars)."""
        return self.bar_density_kg_m3 * math.pi * self.bar_radius_m ** 2 * self.leg_length_m

    @property
    def leg_mass_kg(self) -> float:
        """Mass of one leg ``m_leg = m_b + m_attached`` [kg]."""
        return self.bar_mass_kg + self.attached_mass_kg

    def total_mass_kg(self, n_legs: int = 6) -> float:
        """Robot mass ``n_legs * m_leg`` [kg]. Cables are massless (3.98 kg standard).  With
        ``other_attached_mass_kg`` set, the two legs of the jumping pair carry ``attached_mass_kg`` and the
        other ``n_legs − 2`` legs ``other_attached_mass_kg``."""
        if isinstance(n_legs, bool) or not isinstance(n_legs, numbers.Integral) or n_legs < 1:
            raise ParameterError(
                f"n_legs = {n_legs!r} is not allowed: must be an integer >= 1", field="n_legs")
        if self.other_attached_mass_kg is None:
            return int(n_legs) * self.leg_mass_kg
        n_pair = min(2, int(n_legs))
        return n_pair * self.leg_mass_kg + (int(n_legs) - n_pair) * (self.bar_mass_kg + self.other_attached_mass_kg)

    @property
    def rest_angle_rad(self) -> float:
        """``rest_angle_deg`` in radians."""
        return math.radians(self.rest_angle_deg)

    @property
    def joint_max_rad(self) -> float:
        """``joint_max_deg`` in radians (alpha_max of the barrier)."""
        return math.radians(self.joint_max_deg)

    @property
    def joint_min_rad(self) -> float:
        """``joint_min_deg`` in radians (alpha_min of the barrier)."""
        return math.radians(self.joint_min_deg)

    @property
    def rest_end_distance_m(self) -> float:
        """Distance between a leg's two end nodes at the rest angle [m].

        ``d_r = 2 * (l_l/2) * sin(alpha_r/2) = l_l * sin(alpha_r/2)``
        (two half-bars of length l_l/2 with interior angle alpha_r).
        """
        return self.leg_length_m * math.sin(self.rest_angle_rad / 2.0)

    @property
    def cable_rest_length_eq24_m(self) -> float:
        """Cable rest length from eq. 2.4 [m]. This reading is the one used.

        ``l_c = (sqrt(6)/4) * l_l * sin(alpha_r/2) * (1 - delta)``

        In eq. 2.4 the length is the end-node distance of a leg at its rest
        angle, ``l_l * sin(alpha_r/2)`` (:attr:`rest_end_distance_m`), not the
        stretched leg length ``l_l``. With the ``optimal`` preset (l_l = 0.30 m,
        alpha_r = 160 deg, delta = 0.26) this gives 0.13388 m = 13.39 cm, which
        is the value in table 2.2. The literal reading
        ``(sqrt(6)/4) * l_l * (1 - delta)`` (:attr:`cable_rest_length_literal_m`)
        gives 0.1359 m instead, which does not match the table.
        """
        return math.sqrt(6.0) / 4.0 * self.rest_end_distance_m * (1.0 - self.cable_prestrain)

    @property
    def cable_rest_length_literal_m(self) -> float:
        """The literal reading of eq. 2.4, ``(sqrt(6)/4) * l_l * (1 - delta)`` [m].

        This is for comparison only and is NOT used (see
        :attr:`cable_rest_length_eq24_m`).
        """
        return math.sqrt(6.0) / 4.0 * self.leg_length_m * (1.0 - self.cable_prestrain)

    @property
    def cable_rest_length_effective_m(self) -> float:
        """The cable rest length the model uses [m].

        This is ``cable_rest_length_m`` if it is set, otherwise
        :attr:`cable_rest_length_eq24_m`.
        """
        if self.cable_rest_length_m is not None:
            return self.cable_rest_length_m
        return self.cable_rest_length_eq24_m

    # ------------------------------------------------------------ functional
    def replace(self, **changes: Any) -> "Params":
        """Return a copy with ``changes`` applied, validated again.

        An unknown name raises :class:`ParameterError` that names it and lists
        the allowed names.
        """
        _reject_unknown(changes, "Params.replace()")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain ``{name: value}`` dict (in field order)."""
        return {name: getattr(self, name) for name in FIELD_RULES}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, base: "Params | None" = None) -> "Params":
        """Build validated Params from a mapping of field names.

        Missing keys take their values from ``base`` (default: the standard
        preset). Unknown keys raise :class:`ParameterError` that names them.
        A wrong type or range raises one that names the field.
        """
        if not isinstance(d, Mapping):
            raise ParameterError(
                f"Params.from_dict() expects a mapping, got {type(d).__name__}")
        _reject_unknown(d, "Params.from_dict()")
        values = (base if base is not None else cls()).to_dict()
        values.update(d)
        return cls(**values)

    def summary(self) -> dict[str, Any]:
        """Main values plus derived quantities, ready for printing."""
        return {
            "leg_length_m": self.leg_length_m,
            "half_bar_length_m": self.half_bar_length_m,
            "bar_radius_m": self.bar_radius_m,
            "bar_mass_kg": self.bar_mass_kg,
            "attached_mass_kg": self.attached_mass_kg,
            "attached_mass_placement": self.attached_mass_placement,
            "leg_mass_kg": self.leg_mass_kg,
            "total_mass_kg": self.total_mass_kg(),
            "joint_stiffness_Nm_per_rad": self.joint_stiffness_Nm_per_rad,
            "cable_stiffness_N_per_m": self.cable_stiffness_N_per_m,
            "rest_angle_deg": self.rest_angle_deg,
            "rest_end_distance_m": self.rest_end_distance_m,
            "cable_prestrain": self.cable_prestrain,
            "cable_rest_length_eq24_m": self.cable_rest_length_eq24_m,
            "cable_rest_length_effective_m": self.cable_rest_length_effective_m,
            "cable_rest_length_source": ("cable_rest_length_m (override)"
                                         if self.cable_rest_length_m is not None
                                         else "eq. 2.4"),
            "joint_limits_deg": (self.joint_min_deg, self.joint_max_deg),
            "motor_torque_Nm": self.motor_torque_Nm,
            "motor_torque_limit_Nm": self.motor_torque_limit_Nm,
            "motor_actuator": self.motor_actuator,
            "motor_envelope": self.motor_envelope,
            "motor_stall_torque_Nm": self.motor_stall_torque_Nm,
            "motor_no_load_speed_rad_s": self.motor_no_load_speed_rad_s,
            "motor_power_limit_W": self.motor_power_limit_W,
            "gravity_m_s2": self.gravity_m_s2,
            "friction_mu_s": self.friction_mu_s,
            "friction_mu_k": self.friction_mu_k,
        }


#: Per-field rules ``{field name: Rule}``, in field order. This is the single
#: source of validation, docs and messages.
FIELD_RULES: Mapping[str, Rule] = MappingProxyType(
    {f.name: f.metadata["rule"] for f in dataclasses.fields(Params)}
)

#: Cross-field rules, checked after the per-field rules.
CROSS_RULES: tuple[CrossRule, ...] = (
    CrossRule("joint_min_deg", "<", "joint_max_deg", lambda p: p.joint_max_deg, "deg"),
    CrossRule("friction_mu_k", "<=", "friction_mu_s", lambda p: p.friction_mu_s, "-"),
    CrossRule("motor_torque_Nm", "<=", "motor_torque_limit_Nm",
              lambda p: p.motor_torque_limit_Nm, "N·m"),
    CrossRule("attached_mass_offset_m", "<", "half_bar_length_m",
              lambda p: p.half_bar_length_m, "m"),
    CrossRule("bar_radius_m", "<", "leg_length_m/4", lambda p: p.leg_length_m / 4.0, "m"),
)



# Which fields set each mechanism of the plausibility estimates (the first one is named as the culprit).
_MASS_FIELDS = ("bar_density_kg_m3", "bar_radius_m", "leg_length_m", "attached_mass_kg",
                "attached_mass_offset_m", "attached_mass_placement")
_MECHANISM_FIELDS = {
    "cable": ("cable_stiffness_N_per_m",),
    "ground": ("ground_stiffness", "ground_exponent", "gravity_m_s2"),
    "member": ("member_contact_stiffness_N_per_m",),
    "joint stop": ("limit_steepness_per_rad", "limit_energy_J", "motor_torque_limit_Nm",
                   "joint_stiffness_Nm_per_rad"),
    "joint spring": ("joint_stiffness_Nm_per_rad",),
    "constraint": ("stabilisation_rate_per_s",),
    "cable damping": ("cable_damping_Ns_per_m",),
    "ground damping": ("ground_damping_s_per_m", "gravity_m_s2"),
    "member damping": ("member_contact_damping_Ns_per_m",),
    "joint damping": ("joint_damping_Nms_per_rad",),
    "friction": ("friction_reg_velocity_m_s", "friction_mu_s", "gravity_m_s2"),
}


@dataclass(frozen=True)
class PlausibilityRule:
    """A bound on a quantity derived from several fields (:mod:`.plausibility`).

    ``values(params)`` returns ``{mechanism: value}``; the rule holds when every value satisfies
    ``op bound``.  A failure raises :class:`ImplausibleParameters` naming the rule, the mechanism, its
    value, the bound and the fields that set it.
    """

    name: str
    op: str
    bound: float
    unit: str
    values: Callable[["Params"], dict]
    why: str
    scale: float = 1.0  #: shown value = value / scale (e.g. rad/s shown in Hz)

    def failures(self, p: "Params") -> list[tuple[str, float]]:
        ok = CrossRule._OPS[self.op]
        return [(k, v) for k, v in self.values(p).items() if not (math.isfinite(v) and ok(v / self.scale, self.bound))]

    def check(self, p: "Params") -> None:
        bad = self.failures(p)
        if not bad:
            return
        mech, v = max(bad, key=lambda kv: kv[1] if self.op.startswith("<") else -kv[1])
        fields = _MECHANISM_FIELDS.get(mech, ())
        setting = ", ".join(f"{f} = {getattr(p, f)!r}" for f in fields + _MASS_FIELDS[:4])
        shown = v / self.scale
        raise ImplausibleParameters(
            f"{self.name} = {shown:.3g} {self.unit} ({mech}) is not allowed: must be {self.op} {self.bound:g} "
            f"{self.unit}, {self.why}; it is set by {setting}",
            field=fields[0] if fields else None, rule=self.name)


def _body_masses(p: "Params") -> dict:
    m = _plaus.body_masses(p)
    return {"bar": m["bar_kg"], "half-bar end (effective)": m["end_effective_kg"],
            "half-bar about the joint": m["joint_inertia_kg_m2"]}


#: Plausibility rules, checked after the cross-field rules (see :mod:`el_tensegrity.params.plausibility`).
PLAUSIBILITY_RULES: tuple[PlausibilityRule, ...] = (
    PlausibilityRule("body mass", ">", 0.0, "kg (kg·m² for the inertia)", _body_masses,
                     "every body needs a positive mass (a zero mass makes the mass matrix singular)"),
    PlausibilityRule("fastest oscillation", "<=", _plaus.MAX_FREQUENCY_HZ, "Hz", _plaus.frequency_estimates,
                     "the fastest motion an integrator can follow in useful time (>= 10 steps per period need "
                     ">= 1e7 steps per simulated second); lower the stiffness or raise the masses", scale=2 * math.pi),
    PlausibilityRule("fastest decay rate", "<=", _plaus.MAX_DECAY_RATE_PER_S, "1/s", _plaus.decay_rate_estimates,
                     "beyond it the Newton matrix of the implicit integrator loses its digits; lower the "
                     "damping or raise the masses"),
)


def _build_class_doc() -> str:
    lines = [
        "Validated, immutable robot parameters in SI units (angles in degrees).",
        "",
        "The defaults are the report's table 2.1 \"standard\" preset. Construction",
        "and :meth:`replace` check every rule in :data:`FIELD_RULES` and",
        ":data:`CROSS_RULES` and raise :class:`ParameterError` on a violation.",
        "Ints are accepted and stored as floats.",
        "",
        "Attributes (name: allowed range -- meaning [reference])::",
        "",
    ]
    defaults = {f.name: f.default for f in dataclasses.fields(Params)}
    for name, rule in FIELD_RULES.items():
        ref = f" [{rule.ref}]" if rule.ref else ""
        allowed = rule.describe().removeprefix("must be ")
        lines.append(f"    {name} = {defaults[name]!r}: {allowed} -- {rule.doc}{ref}")
    lines.append("")
    lines.append("Cross-field rules::")
    lines.append("")
    for r in CROSS_RULES:
        lines.append(f"    {r.name} {r.op} {r.bound_desc}")
    lines.append("")
    lines.append("Plausibility rules (el_tensegrity.params.plausibility):")
    for pr in PLAUSIBILITY_RULES:
        lines.append(f"    {pr.name} {pr.op} {pr.bound:g} {pr.unit}")
    return "\n".join(lines)


Params.__doc__ = _build_class_doc()


def _reject_unknown(keys: Any, where: str) -> None:
    unknown = [k for k in keys if k not in FIELD_RULES]
    if unknown:
        names = ", ".join(repr(k) for k in unknown)
        raise ParameterError(
            f"{where}: unknown parameter name(s) {names}; allowed names: "
            + ", ".join(FIELD_RULES),
            field=str(unknown[0]) if len(unknown) == 1 else None,
        )


# --------------------------------------------------------------------------
# Presets
# --------------------------------------------------------------------------

#: Named parameter sets: ``standard`` = table 2.1, ``optimal`` = table 2.2.
PRESETS: Mapping[str, Params] = MappingProxyType({
    "standard": Params(),
    "optimal": Params(
        joint_stiffness_Nm_per_rad=35.0,
        cable_stiffness_N_per_m=1200.0,
        cable_prestrain=0.26,
    ),
})


def preset(name: str) -> Params:
    """Return the preset ``name``. Unknown names raise :class:`ParameterError`."""
    try:
        return PRESETS[name]
    except (KeyError, TypeError):
        raise ParameterError(
            f"unknown preset {name!r}; allowed presets: " + ", ".join(PRESETS)
        ) from None


# --------------------------------------------------------------------------
# Damping helpers
# --------------------------------------------------------------------------


def _check_real(name: str, value: Any, *, positive: bool) -> float:
    rule = Rule("", "", gt=0.0) if positive else Rule("", "", ge=0.0)
    return rule.check(name, value)


def reduced_mass(m1: float, m2: float) -> float:
    """Reduced mass ``m1*m2/(m1+m2)`` [kg] of two bodies (m1, m2 > 0)."""
    a = _check_real("m1", m1, positive=True)
    b = _check_real("m2", m2, positive=True)
    return a * b / (a + b)


def damping_from_ratio(zeta: float, stiffness: float, effective_inertia: float) -> float:
    """Physical damping coefficient from a dimensionless ratio (report sec. 3.2.5).

    ``c = zeta * 2 * sqrt(stiffness * effective_inertia)``

    * cable: stiffness = k [N/m] and effective_inertia = m_eff [kg], the reduced
      mass of the two end nodes (:func:`reduced_mass`). The result is in N·s/m.
    * joint: stiffness = kappa [N·m/rad] and effective_inertia = I_eff [kg·m^2].
      The result is in N·m·s/rad.

    ``zeta`` must be >= 0 and the other two > 0. All three must be finite real
    numbers, otherwise :class:`ParameterError` is raised.
    """
    z = _check_real("zeta", zeta, positive=False)
    k = _check_real("stiffness", stiffness, positive=True)
    m = _check_real("effective_inertia", effective_inertia, positive=True)
    return z * 2.0 * math.sqrt(k * m)


# --------------------------------------------------------------------------
# TOML
# --------------------------------------------------------------------------


def _toml_str(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, float):
        if not math.isfinite(v):  # cannot happen for validated Params
            raise ParameterError(f"cannot write non-finite float {v!r} to TOML")
        return repr(v)  # shortest round-trip repr, valid TOML float syntax
    raise ParameterError(f"cannot write {type(v).__name__} value {v!r} to TOML")


def dumps_toml(params: Params) -> str:
    """Write ``params`` as flat TOML text. ``None`` fields are left out."""
    if not isinstance(params, Params):
        raise ParameterError(f"dumps_toml() expects Params, got {type(params).__name__}")
    lines = ["# el_tensegrity parameters (SI units, angles in degrees)"]
    for name, rule in FIELD_RULES.items():
        value = getattr(params, name)
        if value is None:
            lines.append(f"# {name} not set (None)")
            continue
        unit = f"  # {rule.unit}" if rule.unit and rule.unit != "-" else ""
        lines.append(f"{name} = {_toml_value(value)}{unit}")
    return "\n".join(lines) + "\n"


def _parse_toml(text: str, source: str) -> dict:
    """The TOML table of ``text`` (a leading UTF-8 byte-order mark is accepted); every failure is a
    :class:`ParameterError` naming ``source``."""
    if text.startswith("\ufeff"):
        text = text[1:]
    try:
        return _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: invalid TOML: {exc}") from exc
    except ValueError as exc:  # e.g. an integer of more than 4300 digits (Python's int-to-str limit)
        raise ParameterError(f"{source}: invalid TOML: {exc}") from exc


def _from_table(data: dict, source: str, base: "Params | str | None") -> Params:
    data = dict(data)
    base_name = data.pop("preset", None)
    if base_name is not None and not isinstance(base_name, str):
        raise ParameterError(
            f"{source}: preset = {_short_repr(base_name)} is not allowed: must be a preset name "
            "string, one of " + ", ".join(PRESETS), field="preset")
    try:
        if base_name is not None:
            base_params = preset(base_name)
        elif isinstance(base, Params):
            base_params = base
        else:
            base_params = preset(base or "standard")
        _reject_unknown(data, source)
        return Params.from_dict(data, base=base_params)
    except ParameterError as exc:
        msg = str(exc)
        if not msg.startswith(source):
            msg = f"{source}: {msg}"
        raise type(exc)(msg, field=exc.field) if type(exc) is ParameterError else \
            ImplausibleParameters(msg, field=exc.field, rule=getattr(exc, "rule", None)) from exc


def loads_toml(text: str, source: str = "<string>", *, base: "Params | str | None" = None) -> Params:
    """Parse TOML text into Params (see :func:`load_toml`)."""
    return _from_table(_parse_toml(text, source), source, base)


def read_toml(path: str | os.PathLike[str]) -> dict:
    """The key-value table of a parameter file, not yet validated (its ``preset`` key included).

    Accepts a UTF-8 byte-order mark.  A file that is not UTF-8 or not TOML raises
    :class:`ParameterError` naming the file; a missing or unreadable one the usual ``OSError``.
    """
    with open(path, "rb") as fh:
        raw = fh.read()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{os.fspath(path)}: invalid TOML: not UTF-8 ({exc})") from exc
    return _parse_toml(text, os.fspath(path))


def load_toml(path: str | os.PathLike[str], *, base: "Params | str | None" = None) -> Params:
    """Load Params from a flat TOML file.

    Top-level keys are field names. An optional ``preset = "<name>"`` key picks
    the base values, and the other keys override them; without it the base is
    ``base`` (a :class:`Params` or a preset name; default ``standard``).
    Unknown keys, invalid values and TOML syntax errors raise
    :class:`ParameterError`, and the message names the file. A UTF-8 byte-order
    mark is accepted. A missing file raises the usual ``OSError``.
    """
    return _from_table(read_toml(path), os.fspath(path), base)


def save_toml(params: Params, path: str | os.PathLike[str]) -> None:
    """Write ``params`` to ``path`` atomically so that ``load_toml`` returns it exactly.

    The text goes to a temp file in the same directory. That file is flushed,
    fsync'ed and moved over ``path`` with :func:`os.replace`, so readers see the
    old file or the new one, never half of one. The temp file is removed if
    anything fails. An existing file keeps its permission bits (new files get
    0o644).
    """
    from ..io import write_text_atomic

    write_text_atomic(path, dumps_toml(params))
