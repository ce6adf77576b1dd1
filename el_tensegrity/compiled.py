"""Deprecated: moved to :mod:`el_tensegrity.codegen` (this path works for this release only)."""

from ._deprecated import moved

moved(__name__)

from .codegen import *  # noqa: E402,F401,F403
from .codegen import __all__  # noqa: E402,F401
