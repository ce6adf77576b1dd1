"""el_tensegrity: symbolic Euler–Lagrange dynamics and optimal control of a jumping tensegrity robot.

The package is layered; each subpackage imports only the ones above it in this list (``docs/architecture.md``):

1. :mod:`~el_tensegrity.topology` — nodes, legs, bars, cables, faces;
2. :mod:`~el_tensegrity.params` — validated physical parameters (SI) and the runtime vector ``p``;
3. :mod:`~el_tensegrity.model` — the Lagrangian, every energy/dissipation/contact term, the named Functions;
4. :mod:`~el_tensegrity.codegen` — C code generation and the content-hash cache;
5. :mod:`~el_tensegrity.control` — torque profiles and controllers;
6. :mod:`~el_tensegrity.sim` — integrators, events, simulation, power balance;
7. :mod:`~el_tensegrity.statics` — form finding and its certificate;
8. :mod:`~el_tensegrity.scenarios` — rest, drop, standard and release jumps (:func:`jump`, the main job);
9. :mod:`~el_tensegrity.studies` — sweeps and sensitivities;

beside them :mod:`~el_tensegrity.io` (atomic files), :mod:`~el_tensegrity.plotting` (matplotlib, imported
by nothing numerical), :mod:`~el_tensegrity.numpy_reference` (the independent NumPy oracle) and
:mod:`~el_tensegrity.cli`.
"""

__version__ = "0.2.0"

from .params import Params, ParameterError, preset, load_toml, save_toml  # noqa: F401,E402
from .topology import Topology, TopologyError, icosahedron, prism  # noqa: F401,E402
from .model import Model, build_model  # noqa: F401,E402
from .codegen.export import export  # noqa: F401,E402
from .scenarios.jump import jump  # noqa: F401,E402


def __getattr__(name):
    # the optimal-control layer (et.ocp.best_jump) is imported on first use: `import el_tensegrity` stays light
    if name == "ocp":
        import importlib

        return importlib.import_module(".ocp", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
