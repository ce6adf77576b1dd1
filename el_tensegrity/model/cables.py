r"""The tension-only cable law (report eq 2.2): stretch, taut indicator and tension of every cable.

A cable of stiffness k, damping c and rest length l₀ whose end nodes are d apart pulls with

    T = k [d − l₀]₊ + c H(d − l₀) ḋ          (N, ≥ 0 for the elastic part; no push)

``cable_law="exact"`` uses the exact switch (``[x]₊ = max(x, 0)``, ``H`` the Heaviside step);
``cable_law="smooth"`` replaces ``[x]₊`` by the softplus ``w log(1 + exp(x/w))`` of width
``w = cable_smoothing`` (m) and ``H`` by its derivative, the logistic function — C∞ in q, for optimisers.
The elastic part is the gradient of the cable energy ``½ k [d − l₀]₊²``
(:func:`el_tensegrity.model.energies.cable`), the damping part that of the Rayleigh function
:func:`el_tensegrity.model.dissipation.cable_damping`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from . import symbolic as sym
from .kinematics import Kinematics, ParameterSymbols

__all__ = ["CableState", "cable_state"]


@dataclass
class CableState:
    """Per-cable SX columns: ``length`` d (m), ``rate`` ḋ (m/s), ``stretch`` [d − l₀]₊ (m, exact or
    softplus), ``taut`` H(d − l₀) (1/0, or the logistic for the smooth law)."""

    length: ca.SX
    rate: ca.SX
    stretch: ca.SX
    taut: ca.SX

    def tension(self, par: ParameterSymbols) -> ca.SX:
        """``T = k [d − l₀]₊ + c H(d − l₀) ḋ`` (N) of every cable."""
        return par("cable_stiffness") * self.stretch + par("cable_damping") * self.taut * self.rate


def cable_state(kin: Kinematics, par: ParameterSymbols, law: str) -> CableState:
    """The cables of ``kin`` under the cable law ``law`` (``"exact"`` or ``"smooth"``)."""
    width = par("cable_smoothing") if law == "smooth" else None
    extension = kin.cable_lengths - par("cable_rest_length")
    return CableState(kin.cable_lengths, kin.cable_rates, sym.positive_part(extension, width),
                      sym.step(extension, width))
