"""Layer 2 — parameters: the robot's physical values, validated, in SI units, and the runtime vector ``p``.

Owns :class:`Params` (one frozen dataclass, one rule table that drives validation, error messages and
``docs/parameters.md``; presets; TOML files) and :class:`ParameterLayout` (the named entries of the runtime
parameter vector ``p`` that every model Function takes as its last input).

Naming across the package: ``params`` is a :class:`Params`, ``p`` the runtime vector
(``model.parameters(params)``).

May import: :mod:`el_tensegrity.topology`, :mod:`el_tensegrity.io`.
"""

from .layout import ParameterLayout, make_layout, parameter_vector  # noqa: F401
from .params import *  # noqa: F401,F403
from .params import __all__ as _params_all

__all__ = list(_params_all) + ["ParameterLayout", "make_layout", "parameter_vector"]
