"""AD-safe scalar building blocks for CasADi SX expressions.

Every helper here has a finite value *and* a finite derivative everywhere, including the degenerate
points (zero-length vectors, straight legs) where the textbook formula (``norm_2``, ``acos`` of a
normalised dot product, ``atan2(0, 0)``) gives an infinite derivative or NaN.  Regularisation constants
are tiny lengths that bias the result by O(ε²/x), far below every tolerance used in this package.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["EPS_LENGTH", "EPS_AREA", "EPS_ROLL", "EPS_REFERENCE", "safe_norm", "interior_angle",
           "angle_from_chord", "signed_angle_about", "positive_part", "step", "exp_clamped"]

EPS_LENGTH = 1e-9  # m: regularisation of Euclidean lengths, bias ~ ε²/(2 d)
EPS_AREA = 1e-12  # m²: regularisation of |a × b| in joint angles
EPS_ROLL = 1e-6  # m: regularisation of the roll-angle half-angle formula
EPS_REFERENCE = 1e-3  # m: regularisation of the roll reference direction (see model/kinematics.py)


def safe_norm(x, eps: float = EPS_LENGTH):
    """``sqrt(x·x + ε²)``: the Euclidean norm with a finite gradient (zero) at ``x = 0``."""
    return ca.sqrt(ca.dot(x, x) + eps * eps)


def interior_angle(u, w, eps: float = EPS_AREA):
    """Angle between vectors ``u`` and ``w`` (rad, in [0, π]) as ``atan2(|u × w|, u · w)``.

    Unlike ``acos(u·w / |u||w|)`` this has a finite gradient at 0 and π (a straight leg) and never turns
    NaN on rounding.  At ``u × w = 0`` the gradient of the regularised ``|u × w|`` is zero.
    """
    c = ca.cross(u, w)
    return ca.atan2(ca.sqrt(ca.dot(c, c) + eps * eps), ca.dot(u, w))


def angle_from_chord(d, half_length, eps: float = 1e-9):
    """Interior joint angle of a leg with two half-bars of length ``half_length`` whose end nodes are ``d``
    apart (report eq 2.5–2.6, law of cosines): ``α = 2·asin(d / 2l_h)``, written as an ``atan2`` so that it is
    defined (and saturates at π) for ``d ≥ 2 l_h``.
    """
    x = d / (2 * half_length)
    return 2 * ca.atan2(x, ca.sqrt(ca.fmax(1 - x * x, 0) + eps * eps))


def signed_angle_about(ref, w, axis, eps: float = EPS_ROLL):
    """Signed angle (rad, in (−π, π]) from unit vector ``ref`` to vector ``w`` about unit vector ``axis``.

    Half-angle form ``φ = 2·atan2(s, ρ + c)`` with ``s = (ref × w)·axis``, ``c = ref·w`` and
    ``ρ = sqrt(s² + c² + ε²)``: smooth for every ``w`` including ``w = 0`` (value 0, finite gradient).
    """
    s = ca.dot(ca.cross(ref, w), axis)
    c = ca.dot(ref, w)
    rho = ca.sqrt(s * s + c * c + eps * eps)
    return 2 * ca.atan2(s, rho + c)


def positive_part(x, width=None):
    """``max(x, 0)`` (``width`` None) or its softplus smoothing ``w·log(1 + exp(x/w))`` (C∞, for optimisers).

    The softplus is evaluated in the overflow-free form ``max(x, 0) + w·log1p(exp(−|x|/w))``.
    """
    if width is None:
        return ca.fmax(x, 0)
    return ca.fmax(x, 0) + width * ca.log1p(ca.exp(-ca.fabs(x) / width))


def step(x, width=None):
    """Heaviside step (exact switch, ``width`` None) or the logistic derivative of :func:`positive_part`."""
    if width is None:
        return ca.if_else(x > 0, 1, 0)
    return 0.5 * (1 + ca.tanh(x / (2 * width)))


def exp_clamped(x, cap: float = 600.0):
    """``exp(min(x, cap))``: the barrier exponential without overflow for absurd states."""
    return ca.exp(ca.fmin(x, cap))
