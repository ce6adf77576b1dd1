"""Random valid designs drawn from the rule table, for fuzzing and Monte-Carlo studies.

:func:`sampling_box` turns every rule of :data:`~el_tensegrity.params.FIELD_RULES` into a sampling range:

* a field bounded on both sides (angles, prestrain) is drawn uniformly between its bounds;
* a field with only a lower bound (stiffnesses, masses, lengths …) is drawn log-uniformly over
  ``decades`` decades on either side of its ``standard`` value, clipped to the rule (a field allowed to be
  ``0`` is exactly ``0`` with probability ``p_zero``);
* a choice is drawn uniformly; an optional field keeps its default (``None``).

:func:`random_params` draws one point of that box, ordering the pairs that cross-field rules order
(``joint_min_deg < joint_max_deg``, ``friction_mu_k <= friction_mu_s``) and re-drawing points that still
break a rule, so every returned :class:`Params` is valid — per-field, cross-field and plausibility rules
(:data:`~el_tensegrity.params.PLAUSIBILITY_RULES`).  :func:`random_values` stops before the plausibility
rules: its points are what the rule table accepts field by field, and testing the plausibility rules on
them is the caller's business (the fuzz harness, ``benchmarks/fuzz.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .params import FIELD_RULES, ImplausibleParameters, ParameterError, Params, preset

__all__ = ["SamplingRange", "sampling_box", "random_values", "random_params"]

#: Fields not drawn by default: the numerical model's own choices, and the motor (its torque is the
#: scenario's input, checked against the limit by the scenario).
FIXED_BY_DEFAULT = ("cable_rest_length_m", "cable_smoothing_m", "motor_torque_Nm", "motor_torque_limit_Nm")


@dataclass(frozen=True)
class SamplingRange:
    """How one field is drawn: ``kind`` ``"uniform"`` on ``[lo, hi]``, ``"log"`` on ``[lo, hi]`` (> 0) with
    ``p_zero`` the probability of an exact 0, or ``"choice"`` among ``choices``."""

    kind: str
    lo: float = 0.0
    hi: float = 0.0
    p_zero: float = 0.0
    choices: tuple = ()

    def draw(self, rng: np.random.Generator):
        if self.kind == "choice":
            return self.choices[int(rng.integers(len(self.choices)))]
        if self.kind == "uniform":
            return float(rng.uniform(self.lo, self.hi))
        if self.p_zero and rng.random() < self.p_zero:
            return 0.0
        return float(math.exp(rng.uniform(math.log(self.lo), math.log(self.hi))))


def _open_lower(rule) -> tuple[float | None, bool]:
    if rule.gt is not None:
        return rule.gt, True
    if rule.ge is not None:
        return rule.ge, False
    return None, False


def sampling_box(decades: float = 1.0, p_zero: float = 0.1, *, fraction: float = 1.0, fields=None,
                 base: Params | None = None) -> dict[str, SamplingRange]:
    """``{field: SamplingRange}`` for ``fields`` (default: every field except ``FIXED_BY_DEFAULT``).

    ``decades``: the half-width of the log-uniform range of a field without an upper bound, around its
    value in ``base`` (default: the ``standard`` preset; a zero default uses ``[1e-3, 1]``).
    ``fraction``: the width of the range of a field bounded on both sides, as a fraction of its allowed
    interval, centred on the ``base`` value (1 = the whole interval).
    """
    if not (isinstance(decades, (int, float)) and math.isfinite(decades) and decades > 0):
        raise ParameterError(f"decades = {decades!r} is not allowed: must be a finite number > 0")
    if not (0 < fraction <= 1):
        raise ParameterError(f"fraction = {fraction!r} is not allowed: must be in (0, 1]")
    if not (0 <= p_zero <= 1):
        raise ParameterError(f"p_zero = {p_zero!r} is not allowed: must be in [0, 1]")
    base = base or preset("standard")
    names = [n for n in FIELD_RULES if n not in FIXED_BY_DEFAULT] if fields is None else list(fields)
    box = {}
    for nm in names:
        rule = FIELD_RULES[nm]
        if rule.choices is not None:
            box[nm] = SamplingRange("choice", choices=tuple(rule.choices))
            continue
        lo, strict = _open_lower(rule)
        hi = rule.lt if rule.lt is not None else rule.le
        if lo is not None and hi is not None:
            half = fraction * (hi - lo) / 2
            c = getattr(base, nm)
            box[nm] = SamplingRange("uniform", max(lo, c - half), min(hi, c + half))
            continue
        centre = getattr(base, nm) or 0.0
        if centre <= 0:
            a, b = 1e-3, 1.0
        else:
            a, b = centre * 10.0 ** -decades, centre * 10.0 ** decades
        if lo is not None:
            a = max(a, lo * (1 + 1e-9) if lo > 0 else a)
        box[nm] = SamplingRange("log", a, b, p_zero=(p_zero if (lo == 0 and not strict) else 0.0))
    return box


def _draw(rng, box, base) -> dict:
    values = base.to_dict()
    values.update({nm: r.draw(rng) for nm, r in box.items()})
    # a point of the box often breaks an ordering rule: order the pair instead of rejecting the point
    for lo_name, hi_name in (("joint_min_deg", "joint_max_deg"), ("friction_mu_k", "friction_mu_s")):
        if lo_name in box and hi_name in box and values[lo_name] > values[hi_name]:
            values[lo_name], values[hi_name] = values[hi_name], values[lo_name]
    return values


def _generator(rng):
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def random_values(rng, box: Mapping[str, SamplingRange] | None = None, *, base: Params | None = None,
                  max_tries: int = 1000) -> dict:
    """A random ``{field: value}`` that passes the per-field and cross-field rules; it may break a
    plausibility rule (``Params(**values)`` then raises :class:`ImplausibleParameters`) — what a fuzz test
    of the validation wants."""
    rng, base = _generator(rng), base or preset("standard")
    box = sampling_box(base=base) if box is None else box
    last = None
    for _ in range(max_tries):
        values = _draw(rng, box, base)
        try:
            Params(**values)
            return values
        except ImplausibleParameters:
            return values
        except ParameterError as exc:
            last = exc
    raise ParameterError(f"random_values: no valid point in {max_tries} draws (last: {last})")


def random_params(rng, box: Mapping[str, SamplingRange] | None = None, *, base: Params | None = None,
                  max_tries: int = 1000) -> Params:
    """One random valid :class:`Params` — every rule, plausibility included — drawn from ``box`` (default
    :func:`sampling_box`) around ``base`` (default ``standard``) with ``rng`` (a ``numpy`` Generator or a
    seed); points that break a rule are drawn again (:class:`ParameterError` after ``max_tries``)."""
    rng, base = _generator(rng), base or preset("standard")
    box = sampling_box(base=base) if box is None else box
    last = None
    for _ in range(max_tries):
        try:
            return Params(**_draw(rng, box, base))
        except ParameterError as exc:
            last = exc
    raise ParameterError(f"random_params: no valid point in {max_tries} draws (last: {last})")
