"""The on-disk store of form-found rest states: a warm process skips the statics NLP (and the model twin it
is solved on) and reads the state it computed before.

A rest state by contact form finding is a deterministic function of the model (its content key and the
code that builds it), the parameter vector, the face and the held torque; it is solved to machine
precision (IPOPT, then a Newton polish of the KKT system), so it does not depend on any integrator
tolerance.  The store keys it by the SHA-256 of exactly that: the package and CasADi versions, the
model's content key, the SHA-256 of the sources of the layers that produce it (params, topology, model,
statics, this scenario module), the parameter vector's bytes, the face and the torque.  Any edit of those
sources, any other parameter, gives another key.  What is read is still verified by the caller
(:func:`~el_tensegrity.scenarios.jumps.rest_state` checks the unbalanced node force with the model it is
given), and a file that does not parse, has the wrong size or non-finite entries is ignored (recomputed
and overwritten).

Layout: ``<cache_dir()>/rest-v1/<key[:40]>.json`` (``cache_dir`` of :mod:`el_tensegrity.codegen.cache`,
i.e. ``$EL_TENSEGRITY_CACHE`` or the user cache), written atomically; ``el-tensegrity cache clear``
removes them.  Storing is best effort: a cache that cannot be written costs nothing but the next solve.
"""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from pathlib import Path

import numpy as np

LAYOUT = "rest-v1"
#: the packages whose sources define a form-found rest state (relative to el_tensegrity/)
_SOURCES = ("params", "topology", "model", "statics", "scenarios/jumps.py", "scenarios/_rest_store.py")


def store_dir() -> Path:
    """``<cache_dir()>/rest-v1`` (not created here)."""
    from ..codegen.cache import cache_dir

    return cache_dir() / LAYOUT


@lru_cache(maxsize=1)
def _source_hash() -> str:
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for rel in _SOURCES:
        path = root / rel
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for f in files:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def key(model, p: np.ndarray, face, torque: float) -> str:
    """The content key of the rest state of ``model`` with parameters ``p`` on ``face`` under ``torque``."""
    import casadi as ca

    from .. import __version__

    material = {"layout": LAYOUT, "package": __version__, "casadi": ca.__version__, "model": model.key(),
                "sources": _source_hash(), "p": hashlib.sha256(np.asarray(p, float).tobytes()).hexdigest(),
                "face": [int(i) for i in face], "torque": float(torque)}
    return hashlib.sha256(json.dumps(material, sort_keys=True, default=str).encode()).hexdigest()


def load(k: str, nx: int) -> np.ndarray | None:
    """The stored state under key ``k`` (``nx`` finite numbers), else None."""
    try:
        rec = json.loads((store_dir() / f"{k[:40]}.json").read_text())
        x = np.asarray(rec["x"], float)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if rec.get("key") != k or x.shape != (nx,) or not np.all(np.isfinite(x)):
        return None
    return x


def save(k: str, x: np.ndarray) -> None:
    """Store ``x`` under ``k`` (atomically; silently skipped when the cache cannot be written)."""
    from ..io import write_json_atomic

    try:
        write_json_atomic(store_dir() / f"{k[:40]}.json", {"key": k, "x": [float(v) for v in x]})
    except OSError:
        pass


def clear() -> int:
    """Remove every stored rest state; returns how many."""
    n = 0
    d = store_dir()
    if d.is_dir():
        for f in d.glob("*.json"):
            try:
                f.unlink()
                n += 1
            except OSError:
                pass
    return n
