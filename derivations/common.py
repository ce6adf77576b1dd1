"""What every derivation returns, how its numbers are written in the table, and the shared robot models.

A check returns a :class:`Derivation`: the report's equation and claim, our value and the report's value
as table text, the verdict (``agree``: the report's equation holds; ``False``: it does not, by the amount
shown; ``None``: neither the agreement nor the expected disagreement held — a failed check), and the raw
numbers in ``values`` that ``tests/test_derivations.py`` asserts.

Table text is written with few significant digits and residuals as bounds (``< 1e-12``), so that
``docs/derivations.md`` does not change with the last bits of a platform's floating point.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

import el_tensegrity as et
from el_tensegrity.model import build_model
from el_tensegrity.topology import icosahedron

__all__ = ["Derivation", "sig", "below", "optimal", "undamped", "robot", "random_state", "shrunk_rest_shape",
           "report_matrices"]


@dataclass
class Derivation:
    eq: str  # report equation number(s)
    claim: str  # what the report states
    ours: str  # our derivation / the model's AD value (table text)
    report: str  # the report's formula evaluated on the same states (table text)
    agree: bool | None
    why: str  # one line: why the verdict is what it is
    values: dict = field(default_factory=dict)  # the numbers the tests assert

    def __post_init__(self):
        if self.agree is not None:
            self.agree = bool(self.agree)  # plain bool (checks compute it from NumPy comparisons)

    @property
    def verdict(self) -> str:
        word = {True: "agrees", False: "report off", None: "CHECK FAILED"}[self.agree]
        return f"{word}: {self.why}" if self.why else word


def sig(x: float, n: int = 4) -> str:
    """``x`` with ``n`` significant digits (exponents without padding: ``4.7e9``, ``3.1e-5``)."""
    text = f"{x:.{n}g}"
    if "e" not in text:
        return text
    mant, ex = text.split("e")
    return f"{mant}e{int(ex)}"


def below(x: float, bound: float) -> str:
    """A residual as a bound: ``< 1e-12`` when ``|x| < bound``, else the number itself (the check then fails)."""
    return f"< {_exp(bound)}" if abs(x) < bound else _exp(x, 2)


def _exp(x: float, digits: int = 0) -> str:
    """``1e-12`` / ``3.1e-05`` → ``3.1e-5``: scientific notation without the exponent's padding zero."""
    mant, ex = f"{x:.{digits}e}".split("e")
    return f"{mant}e{int(ex)}"


@functools.lru_cache(maxsize=None)
def optimal() -> et.Params:
    """Table 2.2 (the report's chosen robot)."""
    return et.preset("optimal")


@functools.lru_cache(maxsize=None)
def undamped() -> et.Params:
    """Table 2.2 without damping: passive motion must conserve T + V exactly."""
    return optimal().replace(cable_damping_Ns_per_m=0.0, joint_damping_Nms_per_rad=0.0,
                             roll_damping_Nms_per_rad=0.0)


@functools.lru_cache(maxsize=None)
def robot(fidelity: str = "lumped"):
    """The free-space icosahedron model (built once per process)."""
    return build_model(icosahedron(), fidelity)


def shrunk_rest_shape(model, pv, shrink: float = 0.995):
    """The reference configuration with the end nodes moved towards their centroid by the factor ``shrink``:
    every leg bent a little more than at rest (none straight), every cable still taut."""
    X = model.reference_configuration(pv).reshape(-1, 3)
    ends = X[:model.n_end]
    cen = ends.mean(axis=0)
    X[:model.n_end] = cen + shrink * (ends - cen)
    return X.ravel()


def random_state(model, pv, rng, scale: float = 1e-3, speed: float = 0.5):
    """A random state near the rest shape: :func:`shrunk_rest_shape` with every node moved by N(0, scale) m;
    velocities N(0, speed) m/s.  Not projected onto rigid-member constraints (``model.project`` does that)."""
    q = shrunk_rest_shape(model, pv) + rng.normal(scale=scale, size=model.nq)
    return q, rng.normal(scale=speed, size=model.nq)


def report_matrices(topology):
    """Report eq 5.1: ``X_k`` (b_k = X_k q, leg vectors), ``X̄_k`` (leg centres) and ``Y_k`` (cable vectors)."""
    n_legs = topology.n_legs
    C_l, C_s = topology.C_b[:n_legs], topology.C_s
    X = [topology.member_matrix(C_l[k]) for k in range(n_legs)]
    Xbar = [0.5 * topology.member_matrix(np.abs(C_l[k])) for k in range(n_legs)]
    Y = [topology.member_matrix(C_s[k]) for k in range(topology.n_cables)]
    return X, Xbar, Y

