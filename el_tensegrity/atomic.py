"""Deprecated: moved to :mod:`el_tensegrity.io` (this path works for this release only)."""

from ._deprecated import moved

moved(__name__)

from .io import *  # noqa: E402,F401,F403
from .io import __all__  # noqa: E402,F401
