r"""Actuator models of the joint motors and the DC gear-motor envelope, as constraints on torque and joint speed.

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
  the no-load speed ``ω₀`` the motor cannot drive at all.  Written without a case split as

      g_line = τ̂₊ (τ̂₊ + ŝ₊ − 1) + τ̂₋ (τ̂₋ + ŝ₋ − 1) ≤ 0,    τ̂ = τ/τ_stall,  ŝ = s/ω₀,  x₊ = max(x, 0), x₋ = max(−x, 0),

  which is the line for the quadrant the torque is in (``τ̂₊ > 0`` only for ``τ > 0``, then ``ŝ₊ > 0`` only
  while driving), admits ``τ = 0`` at any speed (a free-wheeling or disengaged motor) and is continuously
  differentiable in ``τ``; when braking it reduces to ``|τ| ≤ τ_stall``, which the torque bound implies
  for every real gear-motor (``τ_max ≤ τ_stall``);
* the power bound in both quadrants: ``−1 ≤ τ s / P_max ≤ 1`` (driving and braking).

``ideal`` leaves only the bounds: an ideal source can pump kilowatts into the legs within milliseconds, so an
optimum found with it is not a physical motor's.  The envelope values live in the runtime parameter vector
(``motor_stall_torque``, ``motor_no_load_speed``, ``motor_power_limit``; the bound in ``motor_torque_limit``), so
co-design can vary them without rebuilding anything.  Default figures: ``docs/ocp.md`` ("The motor").
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["Actuator", "ACTUATORS", "MOTOR_MODELS", "envelope_rows", "envelope_violation", "torque_bound_violation"]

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


def envelope_rows(tau, s, tau_stall, omega0, p_max) -> dict:
    """Constraint rows of the envelope for torques ``tau`` and closing speeds ``s`` (CasADi expressions of the
    same shape): ``{"motor_speed_line": (g, lb, ub), "motor_power": (g, lb, ub)}`` with ``g`` normalised
    (dimensionless, see the module docstring)."""
    th, sh = tau / tau_stall, s / omega0
    tp, tm = ca.fmax(th, 0), ca.fmax(-th, 0)
    sp, sm = ca.fmax(sh, 0), ca.fmax(-sh, 0)
    line = tp * (tp + sp - 1) + tm * (tm + sm - 1)
    power = tau * s / p_max
    n = tau.numel()
    return {"motor_speed_line": (ca.vec(line), -np.inf * np.ones(n), np.zeros(n)),
            "motor_power": (ca.vec(power), -np.ones(n), np.ones(n))}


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
