"""The model's build options and their one validation: leg fidelity, cable law.

Every layer that takes one of these options (model building, statics, sweeps, the CLI) checks it with
:func:`check_option`, so the allowed values and the error message exist once.
"""

from __future__ import annotations

__all__ = ["FIDELITIES", "CABLE_LAWS", "check_option"]

#: ``jointed``: each joint a node, rigid half-bars, roll spring; ``lumped``: end nodes only (report ch. 2, 3, 5).
FIDELITIES = ("jointed", "lumped")
#: ``exact``: tension-only switch; ``smooth``: softplus of width ``Params.cable_smoothing_m`` (for optimisers).
CABLE_LAWS = ("exact", "smooth")


def check_option(name: str, value, allowed, error: type[Exception] = ValueError):
    """Return ``value`` if it is one of ``allowed``; else raise ``error`` naming the option, the value and
    the allowed values: ``fidelity = 'x' is not allowed: choose one of 'jointed', 'lumped'``."""
    if isinstance(value, str) and value in allowed:
        return value
    choices = ", ".join(repr(a) for a in allowed)
    raise error(f"{name} = {value!r} is not allowed: choose one of {choices}")
