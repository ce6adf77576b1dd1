"""Deprecated: moved to :mod:`el_tensegrity.studies.sweep` (this path works for this release only)."""

from ._deprecated import moved

moved(__name__)

from .studies.sweep import *  # noqa: E402,F401,F403
from .studies.sweep import __all__  # noqa: E402,F401
