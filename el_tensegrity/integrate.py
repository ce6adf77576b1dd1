"""Deprecated: moved to :mod:`el_tensegrity.sim.integrate` (this path works for this release only)."""

from ._deprecated import moved

moved(__name__)

from .sim.integrate import *  # noqa: E402,F401,F403
from .sim.integrate import __all__  # noqa: E402,F401
