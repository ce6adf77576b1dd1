"""What identifies a compiled model library: the build settings, the compiler and the content key.

A library is cached under a SHA-256 *content* key (:func:`cache_key`) over the key material
(``key_material``): the serialized expression graph of every requested Function (so any change of the
model's equations changes the key), ``model.key()``, the requested derivatives, ``el_tensegrity.__version__``,
the CasADi version, the compiler's identity (first line of ``cc --version``) and flags, the unit-planning
thresholds, the platform and :data:`CODEGEN_VERSION` — never a file name.  Parameters are a runtime input of
every Function, so changing a parameter *value* never changes the key.

The settings below are read at call time (``key.BLOCK_INSTRUCTIONS``), by the key and by the build alike, so a
test that changes one changes both.  :class:`CacheError` and :data:`STATS` are shared by the whole
:mod:`el_tensegrity.codegen` package.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import weakref
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

__all__ = ["CacheError", "STATS", "CODEGEN_VERSION", "DEFAULT_FLAGS", "LARGE_FLAGS", "LARGE_INSTRUCTIONS",
           "BLOCK_INSTRUCTIONS", "DEFAULT_DERIVATIVES", "JACOBIANS", "Spec", "spec_for", "cache_key", "compiler",
           "names_and_derivatives", "sha256_file"]

#: Bump when the way code is generated or laid out changes (invalidates every cache entry).
CODEGEN_VERSION = 5
#: Compiler flags for ordinary functions (the RHS, energies, ...): cheap to compile, run often.
DEFAULT_FLAGS: tuple[str, ...] = ("-O1",)
#: Flags for very large functions (the ODE Jacobian): see docs/compiled.md for the measured trade-off.
LARGE_FLAGS: tuple[str, ...] = ("-O1",)
#: A generated function with more SX instructions than this is compiled with ``LARGE_FLAGS``.
LARGE_INSTRUCTIONS = 50_000
#: A Jacobian with more instructions than this is split into column blocks of about this size,
#: each its own translation unit, compiled in parallel (see docs/compiled.md).
BLOCK_INSTRUCTIONS = 120_000
#: Derivatives compiled with each function: "jac" (full Jacobian), "fwd" (1 forward), "adj" (1 reverse).
DEFAULT_DERIVATIVES: dict[str, tuple[str, ...]] = {"ode": ("jac", "fwd", "adj")}
DERIVATIVE_KINDS = ("jac", "fwd", "adj")
#: How derivatives are generated: ``"structured"`` — from the model's element structure
#: (:mod:`el_tensegrity.codegen.structured`; for the functions of ``STRUCTURED_FUNCTIONS`` of a model that
#: has it, the others as ``"symbolic"``); ``"symbolic"`` — CasADi's AD of the whole Function (column blocks).
JACOBIANS = ("structured", "symbolic")
#: The Functions whose derivatives the element structure provides.
STRUCTURED_FUNCTIONS = ("ode_power", "ode")

#: Counters for tests and diagnostics: compiler invocations, cache hits, rebuilds of corrupt entries, lost
#: publish races, probes run in a child process, entries quarantined after a crash, waits for another
#: process's build, private builds (the cache directory could not be used).
STATS = {"compiles": 0, "hits": 0, "rebuilds": 0, "races_lost": 0, "child_probes": 0, "quarantined": 0,
         "lock_waits": 0, "private_builds": 0}


class CacheError(RuntimeError):
    """Compiling, verifying or loading a model library failed (the message says which step and why)."""


# ---------------------------------------------------------------------------------------------- compiler
_CC_ID: dict[str, str] = {}


def compiler() -> tuple[str, str]:
    """(path, identity) of the C compiler: ``$CC`` or ``gcc``; identity = first line of ``--version``."""
    name = os.environ.get("CC", "gcc")
    path = shutil.which(name)
    if path is None:
        raise CacheError(f"no C compiler: CC = {name!r} was not found on PATH; install gcc or set CC, or use "
                         f"mode='interpreted'")
    if path not in _CC_ID:
        try:
            out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.SubprocessError) as exc:
            raise CacheError(f"C compiler {path!r} cannot be run: {exc}") from exc
        if out.returncode != 0:
            raise CacheError(f"C compiler {path!r} --version failed: {out.stderr.strip()[:500]}")
        _CC_ID[path] = out.stdout.splitlines()[0].strip() if out.stdout else path
    return path, _CC_ID[path]


# ---------------------------------------------------------------------------------------------- arguments
def names_and_derivatives(model, names, derivatives) -> tuple[list[str], dict[str, tuple[str, ...]]]:
    """Check ``names`` (None: all of ``model.functions``) and ``derivatives`` (None: the defaults); returns
    the names without repeats and, per name that is requested, the derivative kinds in canonical order."""
    if names is None:
        names = list(model.functions)
    elif isinstance(names, str):
        names = [names]
    names = list(dict.fromkeys(names))
    unknown = [n for n in names if n not in model.functions]
    if unknown:
        raise ValueError(f"names = {unknown} is not allowed: the model's functions are {sorted(model.functions)}")
    if not names:
        raise ValueError("names = [] is not allowed: give at least one function name (or None for all)")
    derivatives = DEFAULT_DERIVATIVES if derivatives is None else derivatives
    if not isinstance(derivatives, dict):
        raise TypeError(f"derivatives must be a dict name -> kinds, got {type(derivatives).__name__}")
    der = {}
    for n, kinds in derivatives.items():
        kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
        bad = [k for k in kinds if k not in DERIVATIVE_KINDS]
        if bad:
            raise ValueError(f"derivatives[{n!r}] = {bad} is not allowed: choose from {DERIVATIVE_KINDS}")
        if n in names and kinds:
            der[n] = tuple(k for k in DERIVATIVE_KINDS if k in kinds)
    return names, der


def _flags(value, default, what) -> tuple[str, ...]:
    if value is None:
        return tuple(default)
    if isinstance(value, str):
        value = value.split()
    value = tuple(value)
    if not all(isinstance(f, str) and f.startswith("-") for f in value):
        raise ValueError(f"{what} = {value!r} is not allowed: give compiler options such as ('-O2',)")
    if any(f in ("-ffast-math", "-Ofast") for f in value):
        raise ValueError(f"{what} = {value!r} is not allowed: -ffast-math/-Ofast change floating-point "
                         f"results, so compiled and interpreted functions would no longer agree")
    return value


# ---------------------------------------------------------------------------------------------- key
def sha256_file(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def key_material(model, names, der, flags, large_flags, cc_id, jacobian: str = "structured") -> dict:
    """Everything the library depends on (the input of the content hash; stored in the manifest)."""
    from .. import __version__

    return {
        "codegen_version": CODEGEN_VERSION,
        "package_version": __version__,
        "casadi_version": ca.__version__,
        "compiler": cc_id,
        "flags": list(flags),
        "large_flags": list(large_flags),
        "large_instructions": LARGE_INSTRUCTIONS,
        "block_instructions": BLOCK_INSTRUCTIONS,
        "platform": f"{sys.platform}-{platform.machine()}",
        "model": model.key(),
        "functions": {n: function_hash(model, n) for n in names},
        "derivatives": {n: list(k) for n, k in der.items()},
        "jacobian": jacobian,
        # the structured derivatives are generated by these modules, not from the model's Functions alone
        "generator": _generator_hash() if jacobian == "structured" else None,
    }


#: model -> {name: (Function, SHA-256 of its serialisation)}, as long as the model lives: a Function is
#: immutable, and serialising the model's ``ode_power`` costs ≈ 20 ms, which every key computation paid
#: (each integrator object of a run asks for the key of its library)
_FN_HASH: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def function_hash(model, name: str) -> str:
    """SHA-256 (hex) of ``model.functions[name].serialize()``, computed once per model and Function."""
    fn = model.functions[name]
    per_model = _FN_HASH.setdefault(model, {})
    hit = per_model.get(name)
    if hit is None or hit[0] is not fn:
        hit = per_model[name] = (fn, hashlib.sha256(fn.serialize().encode()).hexdigest())
    return hit[1]


def _generator_hash() -> str:
    """SHA-256 of the sources that generate the structured derivatives (model structure + assembly)."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in (here / "structured.py", here.parent / "model" / "structure.py"):
        h.update(f.read_bytes())
    return h.hexdigest()


def key_of(material: dict) -> str:
    """The content key: SHA-256 of the key material's canonical JSON."""
    return hashlib.sha256(json.dumps(material, sort_keys=True, default=str).encode()).hexdigest()


@dataclass(frozen=True)
class Spec:
    """One requested library: which Functions and derivatives, with which compiler and flags, under which key."""

    names: tuple[str, ...]
    der: dict
    flags: tuple[str, ...]
    large_flags: tuple[str, ...]
    cc: str
    material: dict
    key: str
    jacobian: str = "structured"


def spec_for(model, names=None, *, derivatives=None, flags=None, large_flags=None,
             jacobian: str = "structured") -> Spec:
    """Check the arguments of :func:`~el_tensegrity.codegen.model_functions` and compute the key."""
    names, der = names_and_derivatives(model, names, derivatives)
    flags = _flags(flags, DEFAULT_FLAGS, "flags")
    large_flags = _flags(large_flags, LARGE_FLAGS, "large_flags")
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian = {jacobian!r} is not allowed: choose one of {JACOBIANS}")
    cc, cc_id = compiler()
    material = key_material(model, names, der, flags, large_flags, cc_id, jacobian)
    return Spec(tuple(names), der, flags, large_flags, cc, material, key_of(material), jacobian)


def cache_key(model, names=None, *, derivatives=None, flags=None, large_flags=None,
              jacobian: str = "structured") -> str:
    """The content key (64 hex digits) under which :func:`~el_tensegrity.codegen.model_functions` caches
    this build."""
    return spec_for(model, names, derivatives=derivatives, flags=flags, large_flags=large_flags,
                    jacobian=jacobian).key
