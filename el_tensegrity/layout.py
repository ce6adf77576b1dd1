"""Deprecated: moved to :mod:`el_tensegrity.params.layout` (this path works for this release only)."""

from ._deprecated import moved

moved(__name__)

from .params.layout import *  # noqa: E402,F401,F403
from .params.layout import __all__  # noqa: E402,F401
