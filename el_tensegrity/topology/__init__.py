"""Layer 1 — topology: which nodes, legs, bars and cables a tensegrity has, and its faces.

Owns :class:`Topology` (validated structure, connectivity matrices of report eq 5.1, parallel pairs,
open/closed faces, leg labels, the default rest face, a content key), the library of structures (the robot's icosahedron, the 3-bar prism, one
leg, one bar) and node-position geometry (resting on a face, the jumping angle of eq 2.13–2.14).

May import: NumPy only.  Imported by every other layer.  Conventions (0-based indices, the report's
1-based labels, the icosahedron's numbering) are in :mod:`el_tensegrity.topology.core`.
"""

from .core import Topology, TopologyError, connectivity_matrix  # noqa: F401
from .geometry import jumping_angle, rest_on_face  # noqa: F401
from .library import DEFAULT_FACE, icosahedron, prism, single_bar, single_leg  # noqa: F401

__all__ = ["Topology", "TopologyError", "connectivity_matrix", "icosahedron", "prism", "single_leg",
           "single_bar", "rest_on_face", "jumping_angle", "DEFAULT_FACE"]
