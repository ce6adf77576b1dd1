"""Layer 4 — code generation: the model's Functions as C, compiled, cached by content hash, loaded.

Owns the content key (expression graphs, versions, compiler, flags), the build (translation units, split
Jacobians, parallel compilation, probe verification), the on-disk cache (atomic publish, corruption
detection, ``el-tensegrity cache``) and ``.casadi`` serialization.  Export to a user directory joins here.

May import: :mod:`el_tensegrity.model` (for the probe point: :mod:`el_tensegrity.params`), :mod:`el_tensegrity.io`.
"""

from .cache import *  # noqa: F401,F403
from .cache import __all__  # noqa: F401
