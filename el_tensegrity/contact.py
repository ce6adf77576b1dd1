"""Deprecated: moved to :mod:`el_tensegrity.model.contact` (this path works for this release only)."""

from ._deprecated import moved

moved(__name__)

from .model.contact import *  # noqa: E402,F401,F403
from .model.contact import __all__  # noqa: E402,F401
