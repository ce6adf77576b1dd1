"""Old module paths that moved in 0.2 (the layered package): importing one works for this release and
warns with a :class:`DeprecationWarning` naming the new module."""

from __future__ import annotations

import warnings

#: old module → new module
MOVED = {
    "el_tensegrity.simulation": "el_tensegrity.sim",
    "el_tensegrity.integrate": "el_tensegrity.sim.integrate",
    "el_tensegrity.compiled": "el_tensegrity.codegen",
    "el_tensegrity.layout": "el_tensegrity.params.layout",
    "el_tensegrity.contact": "el_tensegrity.model.contact",
    "el_tensegrity.symbolic": "el_tensegrity.model.symbolic",
    "el_tensegrity.sweep": "el_tensegrity.studies.sweep",
    "el_tensegrity.atomic": "el_tensegrity.io",
}


def moved(old: str) -> None:
    """Warn that module ``old`` moved (called at the top of each compatibility module)."""
    warnings.warn(f"{old} is deprecated: import {MOVED[old]} instead (the old path will be removed in the "
                  f"next release)", DeprecationWarning, stacklevel=3)
