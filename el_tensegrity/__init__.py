"""el_tensegrity: symbolic Euler–Lagrange dynamics and optimal control of a jumping tensegrity robot.

Layers (each imports only the ones before it): :mod:`topology` → :mod:`params` → :mod:`layout` →
:mod:`model` → simulation, statics, optimal control, export, CLI.
"""

__version__ = "0.1.0"

from .params import Params, ParameterError, preset, load_toml, save_toml  # noqa: F401
from .topology import Topology, TopologyError, icosahedron, prism  # noqa: F401
from .model import Model, build_model  # noqa: F401
