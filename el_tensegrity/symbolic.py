"""Deprecated: moved to :mod:`el_tensegrity.model.symbolic` (this path works for this release only)."""

from ._deprecated import moved

moved(__name__)

from .model.symbolic import *  # noqa: E402,F401,F403
from .model.symbolic import __all__  # noqa: E402,F401
