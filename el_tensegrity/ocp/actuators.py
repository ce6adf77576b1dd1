r"""Actuator models of the joint motors and the DC gear-motor envelope (written into the dynamics) and their checks.

Sign conventions (as the model's motors, :mod:`el_tensegrity.model.motors`): a torque ``τ > 0`` closes the
joint (decreases the interior angle α); ``s = −α̇`` is the *closing speed* (rad/s, > 0 while the joint
closes); the motor delivers the power ``P = τ s`` (W; > 0 driving, < 0 braking).

Actuators (``Params.motor_actuator``):

* ``winding`` — the report's cam-and-winder (sec. 1.1): ``0 ≤ τ ≤ τ_max``.  The motor winds the spring (closes
  the joint) or brakes its opening, it never pushes the joint open.
* ``bidirectional`` — ``|τ| ≤ τ_max``.

The bounds are bounds on the knots of a piecewise-linear profile, so they hold *exactly* between the knots
(the set is convex).  The envelope (``Params.motor_envelope = "envelope"``) of a DC gear-motor adds, at every
instant:

* the torque–speed line in the driving quadrant (``τ s > 0``, the motor turning the joint the way its torque
  acts): ``|τ| ≤ τ_stall (1 − |s|/ω₀)`` — the supply voltage limits the current the back-EMF leaves; above
  the no-load speed ``ω₀`` the motor cannot drive at all; when braking ``|τ| ≤ τ_stall``;
* the power bound in both quadrants: ``|τ s| ≤ P_max`` (driving and braking).

It is **written into the dynamics**: the OCP integrates a model built with ``motor_envelope=True``
(:func:`model_for`), whose motors apply the commanded profile clipped to the envelope at the present joint
speed (:func:`el_tensegrity.model.motors.saturate`).  The envelope then holds at every integrator step — the
motor physically cannot leave it — and the motor work and the power balance are those of the applied torque.
The optimiser commands a torque profile inside the torque bounds; where the command exceeds the envelope the
motor delivers the envelope, and the objective's gradient with respect to the excess is zero (a commanded
torque the motor cannot deliver buys nothing).  :func:`envelope_violation` is the exact check of the applied
torque on output samples (the verification's).

``ideal`` leaves only the bounds (and a model whose applied torque is the command): an ideal source can pump
kilowatts into the legs within milliseconds, so an optimum found with it is not a physical motor's.  The
envelope values live in the runtime parameter vector (``motor_stall_torque``, ``motor_no_load_speed``,
``motor_power_limit``; the bound in ``motor_torque_limit``), so co-design can vary them without rebuilding
anything.  Default figures: ``docs/ocp.md`` ("The motor").
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["Actuator", "ACTUATORS", "MOTOR_MODELS", "applied_torque", "envelope_violation", "model_for",
           "torque_bound_violation"]

ACTUATORS = ("winding", "bidirectional")
MOTOR_MODELS = ("envelope", "ideal")


@dataclass(frozen=True)
class Actuator:
    """``kind`` (``winding`` | ``bidirectional``) and ``motor`` (``envelope`` | ``ideal``)."""

    kind: str = "winding"
    motor: str = "envelope"

    def __post_init__(self):
        if self.kind not in ACTUATORS:
            raise ValueError(f"actuator = {self.kind!r} is not allowed: choose one of {ACTUATORS}")
        if self.motor not in MOTOR_MODELS:
            raise ValueError(f"motor = {self.motor!r} is not allowed: choose one of {MOTOR_MODELS}")

    @classmethod
    def from_params(cls, params, kind: str | None = None, motor: str | None = None) -> "Actuator":
        """The actuator a :class:`~el_tensegrity.params.Params` describes, ``kind``/``motor`` overriding it."""
        return cls(kind or getattr(params, "motor_actuator", "winding"),
                   motor or getattr(params, "motor_envelope", "envelope"))

    @property
    def envelope(self) -> bool:
        return self.motor == "envelope"

    def torque_bounds(self, tau_max: float) -> tuple[float, float]:
        """``(lower, upper)`` torque bound (N·m) of every knot."""
        return (0.0 if self.kind == "winding" else -float(tau_max)), float(tau_max)

    @property
    def label(self) -> str:
        return f"{self.kind}/{self.motor}"


def motor_entries(layout, p):
    """``(τ_max, τ_stall, ω₀, P_max)`` from a (symbolic or numeric) parameter vector."""
    return tuple(p[layout.slice(n)][0] if isinstance(p, np.ndarray) else p[layout.slice(n).start]
                 for n in ("motor_torque_limit", "motor_stall_torque", "motor_no_load_speed", "motor_power_limit"))


def model_for(model, envelope: bool):
    """``model`` if its motors already are what ``envelope`` asks for (``model.motor_envelope``), else its twin
    built with the same options and ``motor_envelope=envelope``."""
    if bool(getattr(model, "motor_envelope", False)) == bool(envelope):
        return model
    from ..model import build_model

    return build_model(model.topology, model.fidelity, cable_law=model.cable_law, ground=model.ground,
                       member_contact=model.member_contact, motor_envelope=bool(envelope))


def applied_torque(u, omega, tau_stall: float, omega0: float, p_max: float) -> np.ndarray:
    """The torque a motor with the envelope applies (N·m) for commanded torques ``u`` at joint speeds ``omega``
    (= α̇, rad/s; arrays of the same shape): the model's own formula
    (:func:`el_tensegrity.model.motors.saturate`), evaluated numerically."""
    from ..model.motors import saturate

    u = np.asarray(u, float)
    s = -np.asarray(omega, float)
    out = saturate(ca.DM(u.reshape(-1, 1)), ca.DM(s.reshape(-1, 1)), tau_stall, omega0, p_max)
    return np.asarray(out.full(), float).reshape(u.shape)


def envelope_violation(tau, omega, tau_stall: float, omega0: float, p_max: float) -> dict:
    """Exact check of the envelope on samples (arrays of the same shape; ``omega`` = α̇, rad/s): the largest
    excess of the torque–speed line (N·m, in the driving quadrant only) and of the power bound (W).
    0 means the envelope holds at every sample."""
    tau, s = np.asarray(tau, float), -np.asarray(omega, float)
    driving = tau * s > 0
    # above the no-load speed the line allows no driving torque at all: the bound is max(0, τ_stall (1 − |s|/ω₀))
    line = np.where(driving, np.abs(tau) - tau_stall * np.maximum(1 - np.abs(s) / omega0, 0.0), -np.inf)
    power = np.abs(tau * s) - p_max
    return {"speed_line_Nm": float(max(np.max(line, initial=-np.inf), 0.0)),
            "power_W": float(max(np.max(power, initial=-np.inf), 0.0)),
            "max_driving_power_W": float(np.max(np.where(driving, tau * s, 0.0), initial=0.0)),
            "max_braking_power_W": float(np.max(np.where(tau * s < 0, -tau * s, 0.0), initial=0.0))}


def torque_bound_violation(tau, actuator: Actuator, tau_max: float) -> float:
    """Largest excess (N·m) of the actuator's torque bounds over the samples ``tau``; 0 if they hold."""
    lo, hi = actuator.torque_bounds(tau_max)
    tau = np.asarray(tau, float)
    return float(max(np.max(tau - hi, initial=0.0), np.max(lo - tau, initial=0.0), 0.0))
