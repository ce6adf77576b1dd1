"""Layer 4 — code generation: the model's Functions as C, compiled, cached by content hash, loaded.

* :mod:`~el_tensegrity.codegen.key` — what identifies a library: build settings, compiler, content key;
* :mod:`~el_tensegrity.codegen.build` — translation units, split Jacobians, parallel compiler calls;
* :mod:`~el_tensegrity.codegen.probe` — compiled vs interpreted at a probe point, in this or a child process;
* :mod:`~el_tensegrity.codegen.processes` — compiler and probe processes that die with this one;
* :mod:`~el_tensegrity.codegen.cache` — the on-disk cache (lock, atomic publish, corruption and crash
  handling, read-only fallback), :func:`model_functions`, ``el-tensegrity cache``, ``.casadi`` files.

* :mod:`~el_tensegrity.codegen.export` — :func:`~el_tensegrity.codegen.export.export` (also
  ``el_tensegrity.export``): the library, header, sources, ``.casadi`` files and a manifest in a user directory;
* :mod:`~el_tensegrity.codegen.mjcf` — the robot as a MuJoCo model (MJCF) and the state conversion.

May import: :mod:`el_tensegrity.model` (for the probe point: :mod:`el_tensegrity.params`),
:mod:`el_tensegrity.io`, :mod:`el_tensegrity.progress`.
"""

from .cache import (CacheWarning, cache_dir, cache_entry, cache_root, clear_cache, load_functions,  # noqa: F401
                    model_functions, save_functions)
from .key import DEFAULT_DERIVATIVES, DEFAULT_FLAGS, LARGE_FLAGS, STATS, CacheError, cache_key  # noqa: F401

__all__ = ["CacheError", "CacheWarning", "cache_dir", "model_functions", "save_functions", "load_functions",
           "cache_key", "cache_entry", "cache_root", "clear_cache", "STATS", "DEFAULT_FLAGS", "LARGE_FLAGS",
           "DEFAULT_DERIVATIVES"]
