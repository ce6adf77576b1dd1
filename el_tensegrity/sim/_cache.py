"""The one cache of the simulation layer: CasADi objects built for a model (integrators, guard Functions,
the loaded model Functions), keyed by the model object (weakly) and by what was built with which options.

An entry lives exactly as long as its model: ``WeakKeyDictionary`` drops it when the model is garbage
collected, so a new model that happens to reuse the old one's ``id`` never sees a stale object.
"""

from __future__ import annotations

import weakref
from typing import Callable

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def cached(model, key: tuple, build: Callable[[], object]):
    """``build()`` once per ``(model, key)``; later calls return the same object."""
    per_model = _CACHE.get(model)
    if per_model is None:
        per_model = _CACHE[model] = {}
    if key not in per_model:
        per_model[key] = build()
    return per_model[key]


def cache_info(model=None) -> dict:
    """Number of cached objects per kind (the first element of each key), for one model or all."""
    out: dict = {}
    models = [model] if model is not None else list(_CACHE.keys())
    for m in models:
        for key in _CACHE.get(m, {}):
            out[key[0]] = out.get(key[0], 0) + 1
    return out


def clear_cache(model=None) -> None:
    """Forget what was built for ``model`` (or for every model)."""
    if model is None:
        _CACHE.clear()
    else:
        _CACHE.pop(model, None)
