"""Compiled model functions and their content-hash cache.

:func:`model_functions` turns a model's CasADi Functions (:attr:`Model.functions`) into C code (CasADi's
``CodeGenerator``), compiles it with the system C compiler into one shared library per model and loads it
with ``casadi.external``.  The compiled Functions have the same names, inputs, outputs and sparsities as the
interpreted ones, so they are drop-in replacements (also inside ``casadi.integrator`` called on MX symbols).

Derivatives that travel with the library (``DEFAULT_DERIVATIVES``): for ``ode`` its full Jacobian
``jac_ode`` (found by ``casadi.external`` under exactly that name; used by IDAS/CVODES for their Newton
matrix), a forward (``fwd1_ode``) and a reverse (``adj1_ode``) directional derivative.  Functions without
compiled derivatives cannot be differentiated through the external (CasADi has no expression graph for
them); ask for the derivatives you need with ``derivatives=``.

Cache
-----
A library is identified by a SHA-256 *content* key over: the serialized expression graph of every requested
Function (so any change of the model's equations changes the key), ``model.key()``, the requested
derivatives, ``el_tensegrity.__version__``, the CasADi version, the compiler's identity (``cc --version``)
and flags, the platform and :data:`CODEGEN_VERSION` — never a file name.  Parameters are a runtime input
of every Function, so changing a parameter *value* never rebuilds.

Layout (``cache_dir()`` = ``$EL_TENSEGRITY_CACHE``, else ``$XDG_CACHE_HOME/el_tensegrity``, else
``~/.cache/el_tensegrity``)::

    <cache_dir>/lib-v1/<key[:32]>/manifest.json      key material, file names, SHA-256 of .so and .c
                                  el_<key[:12]>_<build>.so  (unique per build: never dlopen-ed stale)
                                  el_<key[:12]>_*.c   the generated sources (for inspection)
    <cache_dir>/lib-v1/tmp-*      builds in progress (renamed into place when complete)

Translation units: one for the ordinary functions (``DEFAULT_FLAGS``), one per very large function
(``LARGE_FLAGS``, CasADi's ``avoid_stack``), and Jacobians above ``BLOCK_INSTRUCTIONS`` as interleaved
column blocks (one unit each) behind a small wrapper with the ``jac_<name>`` signature; the units
compile in parallel and are linked into one library.

A build happens in a temporary directory next to the entry and is renamed into place in one ``rename``
(atomic on POSIX), so a reader never sees a half-written entry and two processes building the same model
at once both succeed (the loser of the rename discards its copy and loads the winner's).  On load the
manifest's key, the library's SHA-256 and a probe evaluation (compiled vs interpreted at a fixed state)
are checked; a corrupt or mismatching entry is moved aside and rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import casadi as ca
import numpy as np

from ..io import atomic_path

__all__ = ["CacheError", "cache_dir", "model_functions", "save_functions", "load_functions", "cache_key",
           "cache_entry", "cache_root", "clear_cache", "STATS", "DEFAULT_FLAGS", "LARGE_FLAGS", "DEFAULT_DERIVATIVES"]

#: Bump when the way code is generated or laid out changes (invalidates every cache entry).
CODEGEN_VERSION = 4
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
_DERIVATIVE_KINDS = ("jac", "fwd", "adj")
_LAYOUT = "lib-v1"
_MODES = ("compiled", "interpreted")

#: Counters for tests and diagnostics: compiler invocations, cache hits, rebuilds of corrupt entries.
STATS = {"compiles": 0, "hits": 0, "rebuilds": 0, "races_lost": 0}


class CacheError(RuntimeError):
    """Compiling or loading a model library failed (the message says which step and why)."""


class _Corrupt(Exception):
    """A cache entry that exists but cannot be trusted (internal: triggers a rebuild)."""


# ---------------------------------------------------------------------------------------------- paths
def cache_dir() -> Path:
    """The user cache directory: ``$EL_TENSEGRITY_CACHE`` if set, else ``$XDG_CACHE_HOME/el_tensegrity``,
    else ``~/.cache/el_tensegrity``.  (Not created here.)"""
    env = os.environ.get("EL_TENSEGRITY_CACHE")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "el_tensegrity"


def cache_root(cache=None) -> Path:
    """The directory holding this code version's cache entries: ``<cache_dir()>/lib-v1`` for ``cache=None``,
    ``<cache>/lib-v1`` for a directory (what ``el-tensegrity cache`` lists and clears)."""
    if cache is None:
        return cache_dir() / _LAYOUT
    if isinstance(cache, (str, os.PathLike)):
        return Path(cache).expanduser() / _LAYOUT
    raise TypeError(f"cache = {cache!r} is not allowed: give None (the user cache), a directory path, "
                    f"or False (build into a private temporary directory, no reuse)")


def clear_cache(cache=None) -> int:
    """Delete every compiled library under ``cache`` (default :func:`cache_dir`); returns the number of
    entries removed.  Safe while no process is building into the same cache."""
    root = cache_root(cache)
    if not root.is_dir():
        return 0
    n = 0
    for child in root.iterdir():
        shutil.rmtree(child, ignore_errors=True)
        n += 1
    return n


# ---------------------------------------------------------------------------------------------- compiler
_CC_ID: dict[str, str] = {}


def _compiler() -> tuple[str, str]:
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


def _run_compiler(cmd: list[str], cwd: Path) -> None:
    """One compiler call (instrumented through :data:`STATS`; tests patch it to count calls)."""
    STATS["compiles"] += 1
    try:
        out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    except OSError as exc:
        raise CacheError(f"compiler call {' '.join(cmd)} could not start: {exc}") from exc
    if out.returncode != 0:
        raise CacheError(f"compiler call failed (exit {out.returncode}): {' '.join(cmd)}\n"
                         f"{out.stderr.strip()[-2000:]}")


# ---------------------------------------------------------------------------------------------- key
def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _normalise(model, names, derivatives):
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
        bad = [k for k in kinds if k not in _DERIVATIVE_KINDS]
        if bad:
            raise ValueError(f"derivatives[{n!r}] = {bad} is not allowed: choose from {_DERIVATIVE_KINDS}")
        if n in names and kinds:
            der[n] = tuple(k for k in _DERIVATIVE_KINDS if k in kinds)
    return names, der


def _key_material(model, names, der, flags, large_flags, cc_id) -> dict:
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
        "functions": {n: hashlib.sha256(model.functions[n].serialize().encode()).hexdigest() for n in names},
        "derivatives": {n: list(k) for n, k in der.items()},
    }


def _key_of(material: dict) -> str:
    return hashlib.sha256(json.dumps(material, sort_keys=True, default=str).encode()).hexdigest()


def cache_key(model, names=None, *, derivatives=None, flags=None, large_flags=None) -> str:
    """The content key (64 hex digits) under which :func:`model_functions` caches this build."""
    names, der = _normalise(model, names, derivatives)
    _, cc_id = _compiler()
    return _key_of(_key_material(model, names, der, _flags(flags, DEFAULT_FLAGS, "flags"),
                                 _flags(large_flags, LARGE_FLAGS, "large_flags"), cc_id))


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


# ---------------------------------------------------------------------------------------------- probe
def _probe_point(model, seed: int = 20240531) -> dict:
    """A fixed, physically meaningful evaluation point: the optimal preset's parameters, the reference
    configuration perturbed by 1 mm, random velocities and torques (the same in every process)."""
    rng = np.random.default_rng(seed)
    try:
        from ..params import preset

        pv = np.asarray(model.parameters(preset("optimal")), float)
    except Exception:  # a topology the preset cannot fill: any positive vector still probes the code
        pv = rng.uniform(0.5, 1.5, model.layout.size)
    try:
        q = np.asarray(model.reference_configuration(pv), float)
    except Exception:
        q = rng.normal(scale=0.1, size=model.nq)
    q = q + rng.normal(scale=1e-3, size=q.size)
    v = rng.normal(scale=0.2, size=model.nq)
    u = rng.normal(scale=1.0, size=model.nu)
    return {"q": q, "v": v, "u": u, "p": pv, "x": np.r_[q, v]}


def _probe_inputs(fn: ca.Function, point: dict, seed: int = 7) -> list:
    """Inputs of ``fn`` at the probe point; derivative seeds and other inputs are seeded random numbers."""
    rng = np.random.default_rng(seed)
    args = []
    for i in range(fn.n_in()):
        nm, sp = fn.name_in(i), fn.sparsity_in(i)
        val = point.get(nm)
        if val is None or val.size != sp.nnz():  # derivative seeds, nominal outputs, unknown inputs
            val = rng.normal(size=sp.nnz())
        args.append(ca.DM(sp, val))
    return args


def _evaluate(fn: ca.Function, args) -> list[np.ndarray]:
    return [np.asarray(r.full(), float) for r in fn.call(args)]


def _agree(a: np.ndarray, b: np.ndarray, rtol: float = 1e-9) -> bool:
    scale = max(1.0, float(np.max(np.abs(b[np.isfinite(b)]), initial=0.0)))
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=rtol, atol=rtol * scale, equal_nan=True))


def _check_same_signature(ext: ca.Function, ref: ca.Function) -> str | None:
    if ext.name_in() != ref.name_in() or ext.name_out() != ref.name_out():
        return f"{ref.name()}: names {ext.name_in()}->{ext.name_out()} vs {ref.name_in()}->{ref.name_out()}"
    for i in range(ref.n_in()):
        if ext.sparsity_in(i) != ref.sparsity_in(i):
            return f"{ref.name()}: sparsity of input {ref.name_in(i)!r} differs"
    for i in range(ref.n_out()):
        if ext.sparsity_out(i) != ref.sparsity_out(i):
            return f"{ref.name()}: sparsity of output {ref.name_out(i)!r} differs"
    return None


def _probe(pairs, model) -> str | None:
    """Compare compiled vs interpreted Functions at the probe point; returns a reason or None."""
    point = _probe_point(model)
    for ext, ref in pairs:
        why = _check_same_signature(ext, ref)
        if why:
            return why
        args = _probe_inputs(ref, point)
        try:
            got, want = _evaluate(ext, args), _evaluate(ref, args)
        except RuntimeError as exc:
            return f"{ref.name()}: evaluation failed: {exc}"
        for k, (g, w) in enumerate(zip(got, want)):
            if not _agree(g, w):
                err = float(np.nanmax(np.abs(g - w))) if g.shape == w.shape else float("nan")
                return f"{ref.name()}: output {ref.name_out(k)!r} differs from the interpreted value (max |Δ| = {err:.3g})"
    return None


# ---------------------------------------------------------------------------------------------- load
def _external_options(name: str, der: dict, manifest: dict, ref: ca.Function) -> dict:
    """``casadi.external`` options for ``name``: steer CasADi's derivative heuristics to the compiled code.

    CasADi's MX AD propagates ``nfwd`` forward directions through a call either with ``fwd1_<name>``
    (``nfwd`` calls) or with ``jac_<name>`` (one call plus a product).  Its rule is: use the Jacobian if
    ``jac_penalty·(1 − w)·nnz_out < w·nfwd`` (``w`` = ``ad_weight``).  With ``w = 2·nnz_out/(2·nnz_out + r)``
    and ``r`` = (instructions of jac) / (instructions of fwd1) the Jacobian is used exactly when it is
    cheaper (``nfwd > r``): IDAS's Newton matrix then costs one ``jac_ode`` call, not one ``fwd1_ode``
    call per colour (84 for the icosahedron), while single forward directions still use ``fwd1_ode``.
    The reverse rule then never prefers the Jacobian, so adjoints use ``adj1_<name>``.
    """
    kinds = der.get(name, ())
    if "jac" in kinds and "fwd" in kinds:
        counts = manifest.get("instructions", {})
        n_jac, n_fwd = counts.get(f"jac_{name}"), counts.get(f"fwd1_{name}")
        if n_jac and n_fwd:
            r = max(n_jac / n_fwd, 1.0)
            nnz_out = float(ref.nnz_out())
            return {"ad_weight": 2 * nnz_out / (2 * nnz_out + r)}
    return {}


def _load_entry(entry: Path, key: str, names, der, model, full_probe: bool) -> dict:
    """Load and verify a cache entry; raises :class:`_Corrupt` with the reason if it cannot be trusted."""
    mpath = entry / "manifest.json"
    try:
        manifest = json.loads(mpath.read_text())
    except (OSError, ValueError) as exc:
        raise _Corrupt(f"manifest unreadable: {exc}") from exc
    if not isinstance(manifest, dict) or manifest.get("key") != key:
        raise _Corrupt("manifest key does not match")
    lib = entry / str(manifest.get("library", ""))
    if not lib.is_file():
        raise _Corrupt(f"library {lib.name} missing")
    if _sha256_file(lib) != manifest.get("library_sha256"):
        raise _Corrupt(f"SHA-256 of {lib.name} does not match the manifest")
    try:
        imp = ca.Importer(str(lib), "dll")
        fns = {n: ca.external(n, imp, _external_options(n, der, manifest, model.functions[n])) for n in names}
    except RuntimeError as exc:
        raise _Corrupt(f"cannot load {lib.name}: {exc}") from exc
    pairs = [(fns[n], model.functions[n]) for n in names]
    if full_probe:  # derivatives too (only right after a build: the interpreted Jacobian is costly)
        for n, kinds in der.items():
            f, e = model.functions[n], fns[n]
            if "jac" in kinds:
                pairs.append((e.jacobian(), f.jacobian()))
            if "fwd" in kinds:
                pairs.append((e.forward(1), f.forward(1)))
            if "adj" in kinds:
                pairs.append((e.reverse(1), f.reverse(1)))
    why = _probe(pairs, model)
    if why:
        raise _Corrupt(f"probe evaluation failed: {why}")
    return fns


# ---------------------------------------------------------------------------------------------- build
class _Progress:
    """One line on stderr: what is compiled, then the elapsed seconds (updated in place on a terminal)."""

    def __init__(self, enabled: bool, text: str):
        self.enabled, self.text, self.t0 = enabled, text, time.perf_counter()
        self._stop = threading.Event()
        self._tty = enabled and hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
        self._thread = None

    def __enter__(self):
        if self.enabled:
            sys.stderr.write(f"el_tensegrity: {self.text} ..." + ("" if self._tty else "\n"))
            sys.stderr.flush()
            if self._tty:
                self._thread = threading.Thread(target=self._tick, daemon=True)
                self._thread.start()
        return self

    def _tick(self):
        while not self._stop.wait(1.0):
            sys.stderr.write(f"\rel_tensegrity: {self.text} ... {time.perf_counter() - self.t0:.0f} s")
            sys.stderr.flush()

    def __exit__(self, et, ev, tb):
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self.enabled:
            status = "done" if et is None else "FAILED"
            prefix = "\r" if self._tty else ""
            sys.stderr.write(f"{prefix}el_tensegrity: {self.text} ... {status} in "
                             f"{time.perf_counter() - self.t0:.1f} s\n")
            sys.stderr.flush()
        return False


def _cse(g: ca.Function) -> ca.Function:
    """``g`` with common subexpressions merged (``casadi.cse``): the same operations on the same values,
    so identical results, with about 10 % fewer instructions for the model's functions."""
    if not g.is_a("SXFunction"):
        return g
    ins = g.sx_in()
    outs = g.call(ins)
    return ca.Function(g.name(), ins, ca.cse(outs) if outs else outs, g.name_in(), g.name_out())


def _jacobian_blocks(f: ca.Function, J: ca.Function, n_blocks: int, stem: str):
    """Split ``J = f.jacobian()`` into ``n_blocks`` SX Functions, block ``b`` holding the input columns
    ``b, b + n_blocks, b + 2·n_blocks, …`` of all inputs stacked.

    Interleaving spreads the expensive columns (end-node positions) evenly: for the icosahedron's
    ``jac_ode`` (226 k instructions) two blocks have 121 k and 123 k, three 84–86 k.  Each block also
    recomputes the primal sweep (~10 k).  Returns [(block Function, column indices)] or None.
    """
    n_in = f.n_in()
    if n_blocks < 2 or any(not f.sparsity_in(i).is_dense() for i in range(n_in)):
        return None
    ins = f.sx_in()
    outs = f.call(ins)
    stacked = ca.vertcat(*ins)
    n = stacked.numel()
    if n < 2 * n_blocks:
        return None
    blocks = []
    for b in range(n_blocks):
        idx = list(range(b, n, n_blocks))
        fb = ca.Function(f"{stem}_jb{b}", ins, [ca.jacobian(o, stacked[idx]) for o in outs])
        blocks.append((_cse(fb), idx))
    return blocks


def _jacobian_wrapper(J: ca.Function, f: ca.Function, block_fns, plans) -> ca.Function | None:
    """``J``'s signature (MX) assembled from the (external) block Functions; None if a sparsity differs."""
    n_in, n_out = f.n_in(), f.n_out()
    mx = J.mx_in()
    res = [fb.call(mx[:n_in]) for fb in block_fns]
    order = [c for idx in plans for c in idx]  # column of the stacked inputs at each position
    pos = np.empty(len(order), dtype=int)
    pos[order] = np.arange(len(order))
    offsets = np.r_[0, np.cumsum([f.nnz_in(i) for i in range(n_in)])].astype(int).tolist()
    outs = []
    for o in range(n_out):
        stacked = ca.horzcat(*[r[o] for r in res])[:, pos.tolist()]
        parts = ca.horzsplit(stacked, offsets)
        for i in range(n_in):
            sp = J.sparsity_out(o * n_in + i)
            M = parts[i]
            if M.sparsity() != sp:
                return None
            outs.append(M)
    return ca.Function(J.name(), mx, outs, J.name_in(), J.name_out())


def _plan_units(model, names, der, stem: str, flags, large_flags):
    """Decide what goes into which translation unit.

    Returns (units, splits, counts): units = [(c_file, flags, [Functions])] for ordinary functions (one
    unit) and very large ones (one unit each, ``large_flags``, ``avoid_stack``); splits = [(f, J, blocks)]
    for Jacobians larger than ``BLOCK_INSTRUCTIONS``, compiled as column blocks (one unit each, in parallel)
    plus a small wrapper with ``J``'s signature; counts = instructions per generated function.
    """
    small, large, splits = [], [], []
    for n in names:
        f = model.functions[n]
        group = [f]
        kinds = der.get(n, ())
        if "jac" in kinds:
            J = f.jacobian()
            nb = int(np.ceil(J.n_instructions() / BLOCK_INSTRUCTIONS))
            blocks = _jacobian_blocks(f, J, nb, f"{stem}_{len(splits)}")
            if blocks:
                splits.append((f, J, blocks))
            else:
                group.append(J)
        if "fwd" in kinds:
            group.append(f.forward(1))
        if "adj" in kinds:
            group.append(f.reverse(1))
        for g in group:
            g = _cse(g)
            (large if g.n_instructions() > LARGE_INSTRUCTIONS else small).append(g)
    counts = {g.name(): int(g.n_instructions()) for g in small + large}
    for f, J, blocks in splits:
        counts[J.name()] = int(sum(b.n_instructions() for b, _ in blocks))
    units = []
    if small:
        units.append((f"{stem}_0.c", tuple(flags), small, False))
    for k, g in enumerate(large):
        units.append((f"{stem}_L{k}.c", tuple(large_flags), [g], True))
    for s, (_, _, blocks) in enumerate(splits):
        for b, (fb, _) in enumerate(blocks):
            units.append((f"{stem}_S{s}b{b}.c", tuple(large_flags), [fb], True))
    return units, splits, counts


def _write_unit(outdir: Path, cname: str, fs, avoid_stack: bool) -> None:
    opts = {"with_header": False}
    if avoid_stack:  # very large: work vector instead of locals (gcc -O1 needs 1.8 GB instead of 9 GB)
        opts["avoid_stack"] = True
    cg = ca.CodeGenerator(cname, opts)
    for g in fs:
        cg.add(g)
    cg.generate(str(outdir) + os.sep)


def _compile_objects(cc: str, units, workdir: Path, jobs: int) -> dict:
    """Compile translation units to objects, ``jobs`` at a time; returns the wall seconds per unit."""
    errors: list[BaseException] = []
    seconds: dict[str, float] = {}

    def one(cfile, fl):
        t0 = time.perf_counter()
        try:
            _run_compiler([cc, *fl, "-fPIC", "-c", cfile, "-o", cfile[:-2] + ".o"], workdir)
        except BaseException as exc:  # noqa: BLE001 - re-raised below
            errors.append(exc)
        seconds[cfile] = round(time.perf_counter() - t0, 3)

    threads: list[threading.Thread] = []
    # biggest first, so that the long ones do not end up last on one core
    for cfile, fl in sorted(units, key=lambda u: -(workdir / u[0]).stat().st_size):
        while sum(t.is_alive() for t in threads) >= jobs:
            time.sleep(0.05)
        t = threading.Thread(target=one, args=(cfile, fl))
        t.start()
        threads.append(t)
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return seconds


def _compile_library(cc: str, units, splits, workdir: Path, stem: str, lib_name: str, flags, jobs: int):
    """Compile every unit, assemble split Jacobians, link one library; returns [(c, flags, names, s)]."""
    seconds = _compile_objects(cc, [(c, fl) for c, fl, _, _ in units], workdir, jobs)
    done = [(c, fl, [g.name() for g in fs], seconds.get(c)) for c, fl, fs, _ in units]
    objs = [c[:-2] + ".o" for c, _, _, _ in units]
    if splits:
        # the blocks as externals (from a temporary library) so that the wrapper's generated code calls
        # them by symbol; the final link resolves those symbols inside the one library
        block_names = {fb.name() for _, _, blocks in splits for fb, _ in blocks}
        block_objs = [c[:-2] + ".o" for c, _, fs, _ in units if fs[0].name() in block_names]
        tmp_lib = workdir / f"{stem}_blocks_tmp.so"
        _run_compiler([cc, "-shared", *block_objs, "-o", tmp_lib.name, "-lm"], workdir)
        imp = ca.Importer(str(tmp_lib), "dll")
        wrappers = []
        for f, J, blocks in splits:
            exts = [ca.external(fb.name(), imp) for fb, _ in blocks]
            W = _jacobian_wrapper(J, f, exts, [p for _, p in blocks])
            if W is None:
                raise CacheError(f"internal error: the column blocks of {J.name()} do not reassemble to its "
                                 f"sparsity")
            wrappers.append(W)
        wname = f"{stem}_W.c"
        _write_unit(workdir, wname, wrappers, False)
        t0 = time.perf_counter()
        _run_compiler([cc, *flags, "-fPIC", "-c", wname, "-o", wname[:-2] + ".o"], workdir)
        done.append((wname, tuple(flags), [w.name() for w in wrappers], round(time.perf_counter() - t0, 3)))
        objs.append(wname[:-2] + ".o")
        del imp, exts, wrappers
        tmp_lib.unlink(missing_ok=True)
    _run_compiler([cc, "-shared", *objs, "-o", lib_name, "-lm"], workdir)
    for o in objs:
        (workdir / o).unlink(missing_ok=True)
    return done


def _write_json(path: Path, data) -> None:
    with open(path, "w") as fh:
        json.dump(data, fh, indent=2, sort_keys=True)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())


def _describe(model, names, der) -> str:
    t = model.topology
    extra = [f"{k}_{n}" if k == "jac" else f"{k}1_{n}" for n, ks in der.items() for k in ks]
    what = f"{len(names)} function{'s' if len(names) > 1 else ''}" if len(names) > 3 else ", ".join(names)
    return (f"compiling {what}{' + ' + ', '.join(extra) if extra else ''} of the {model.fidelity} "
            f"{getattr(t, 'name', 'model')} model{' with ground' if model.ground else ''}")


_STALE_S = 6 * 3600  # a build directory older than this belongs to a killed process


def _remove_stale(root: Path) -> None:
    """Remove ``tmp-*``/``trash-*`` directories left by killed processes (older than 6 h)."""
    now = time.time()
    for child in root.glob("*-*"):
        if child.name.startswith(("tmp-", "trash-")):
            try:
                if now - child.stat().st_mtime > _STALE_S:
                    shutil.rmtree(child, ignore_errors=True)
            except OSError:
                pass


def _build(model, names, der, root: Path, key: str, material: dict, flags, large_flags, progress: bool,
           jobs: int) -> tuple[Path, dict]:
    """Generate, compile, verify in a temporary directory; returns (tmp_dir, loaded functions)."""
    cc, _ = _compiler()
    root.mkdir(parents=True, exist_ok=True)
    _remove_stale(root)
    tmp = Path(tempfile.mkdtemp(prefix=f"tmp-{key[:12]}-", dir=root))
    try:
        stem = f"el_{key[:12]}"
        lib_name = f"{stem}_{uuid.uuid4().hex[:8]}.so"
        t0 = time.perf_counter()
        units, splits, counts = _plan_units(model, names, der, stem, flags, large_flags)
        for c, _, fs, avoid in units:
            _write_unit(tmp, c, fs, avoid)
        t_gen = time.perf_counter() - t0
        size = sum((tmp / c).stat().st_size for c, _, _, _ in units)
        n_large = sum(1 for u in units if u[3])
        large_txt = ""
        if n_large:
            large_txt = f", {n_large} large with avoid_stack" + (
                f" and {' '.join(large_flags)}" if tuple(large_flags) != tuple(flags) else "")
        text = (f"{_describe(model, names, der)} ({size / 1e6:.1f} MB of C in {len(units)} unit"
                f"{'s' if len(units) > 1 else ''}{large_txt}, {Path(cc).name} {' '.join(flags)}, "
                f"{min(jobs, len(units))} in parallel)")
        t1 = time.perf_counter()
        with _Progress(progress, text):
            done = _compile_library(cc, units, splits, tmp, stem, lib_name, flags, jobs)
        t_cc = time.perf_counter() - t1
        manifest = {
            "key": key, "key_material": material, "library": lib_name,
            "library_sha256": _sha256_file(tmp / lib_name),
            "sources": {c: {"sha256": _sha256_file(tmp / c), "flags": list(fl), "functions": fs,
                            "bytes": (tmp / c).stat().st_size, "compile_s": sec}
                        for c, fl, fs, sec in done},
            "instructions": counts, "functions": names, "derivatives": {n: list(k) for n, k in der.items()},
            "codegen_s": round(t_gen, 3), "compile_s": round(t_cc, 3),
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        _write_json(tmp / "manifest.json", manifest)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700; a published entry gets the usual permissions
        try:
            fns = _load_entry(tmp, key, names, der, model, full_probe=True)
        except _Corrupt as exc:
            raise CacheError(f"the freshly compiled library disagrees with the interpreted model: {exc} "
                             f"(build kept for inspection in {tmp})") from None
        return tmp, fns
    except BaseException as exc:
        if not isinstance(exc, CacheError) or "kept for inspection" not in str(exc):
            shutil.rmtree(tmp, ignore_errors=True)
        raise


def _move_aside(entry: Path, root: Path) -> None:
    trash = root / f"trash-{uuid.uuid4().hex[:12]}"
    try:
        os.rename(entry, trash)
    except FileNotFoundError:
        return  # another process moved it already
    shutil.rmtree(trash, ignore_errors=True)


def _publish(tmp: Path, entry: Path, root: Path, key, names, der, model, fns):
    """Rename the verified build into place; if another process won the race, use (and verify) theirs."""
    for _attempt in range(3):
        try:
            os.rename(tmp, entry)
            return fns
        except OSError:
            if not entry.exists():
                continue
        try:  # someone else published first: prefer theirs, so every process maps the same file
            theirs = _load_entry(entry, key, names, der, model, full_probe=False)
            STATS["races_lost"] += 1
            shutil.rmtree(tmp, ignore_errors=True)
            return theirs
        except _Corrupt:
            _move_aside(entry, root)
    # could not publish (pathological contention): keep using the private, verified build
    return fns


def model_functions(model, mode: str = "compiled", names=None, cache=None, progress: bool = True, *,
                    derivatives: dict | None = None, flags=None, large_flags=None, jobs: int | None = None
                    ) -> dict[str, ca.Function]:
    """The model's Functions, compiled to C and cached, or interpreted.

    Parameters
    ----------
    model : a :class:`~el_tensegrity.model.Model` from :func:`~el_tensegrity.model.build_model`.
    mode : ``"compiled"`` (C code, shared library, ``casadi.external``) or ``"interpreted"`` (returns
        ``model.functions`` unchanged: SX virtual machine).
    names : function names to include (default: all of ``model.functions``).
    cache : ``None`` (the user cache :func:`cache_dir`), a directory, or ``False`` (private temporary
        directory, nothing reused).
    progress : print a one-line progress message with elapsed seconds to stderr while compiling.
    derivatives : dict name → kinds (``"jac"``, ``"fwd"``, ``"adj"``) compiled along (default
        :data:`DEFAULT_DERIVATIVES`: the ``ode``'s Jacobian and one forward and one reverse direction).
    flags, large_flags : compiler flags for ordinary / very large functions (default
        :data:`DEFAULT_FLAGS`, :data:`LARGE_FLAGS`).
    jobs : parallel compiler processes (default: min(2, CPU count)).

    Returns a dict name → ``casadi.Function`` with the same names, inputs, outputs and sparsities as
    ``model.functions[name]``.  Raises :class:`CacheError` when compiling or verifying fails.
    """
    if mode not in _MODES:
        raise ValueError(f"mode = {mode!r} is not allowed: choose one of {_MODES}")
    if not hasattr(model, "functions") or not isinstance(model.functions, dict):
        raise TypeError(f"model must be an el_tensegrity Model, got {type(model).__name__}")
    names, der = _normalise(model, names, derivatives)
    if mode == "interpreted":
        return {n: model.functions[n] for n in names}
    flags = _flags(flags, DEFAULT_FLAGS, "flags")
    large_flags = _flags(large_flags, LARGE_FLAGS, "large_flags")
    if jobs is None:
        jobs = max(1, min(2, os.cpu_count() or 1))
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs = {jobs!r} is not allowed: must be an integer >= 1")
    _, cc_id = _compiler()
    material = _key_material(model, names, der, flags, large_flags, cc_id)
    key = _key_of(material)

    if cache is False:
        root = Path(tempfile.mkdtemp(prefix="el_tensegrity_nocache_"))
        tmp, fns = _build(model, names, der, root, key, material, flags, large_flags, progress, jobs)
        return fns
    root = cache_root(cache)
    entry = root / key[:32]
    if entry.exists():
        try:
            fns = _load_entry(entry, key, names, der, model, full_probe=False)
            STATS["hits"] += 1
            return fns
        except _Corrupt as exc:
            if progress:
                sys.stderr.write(f"el_tensegrity: cache entry {entry} is unusable ({exc}); rebuilding\n")
            STATS["rebuilds"] += 1
            _move_aside(entry, root)
    tmp, fns = _build(model, names, der, root, key, material, flags, large_flags, progress, jobs)
    return _publish(tmp, entry, root, key, names, der, model, fns)


def cache_entry(model, names=None, cache=None, **kw) -> dict | None:
    """The manifest of this model's cache entry (``None`` if not built yet); adds ``"path"``."""
    key = cache_key(model, names, **kw)
    entry = cache_root(cache) / key[:32]
    try:
        manifest = json.loads((entry / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    manifest["path"] = str(entry)
    return manifest


# ---------------------------------------------------------------------------------------------- .casadi files
def save_functions(fns: dict, path) -> list[Path]:
    """Write each Function of ``fns`` to ``<path>/<name>.casadi`` (``Function.save``), atomically (temp
    file in the same directory, then rename).  Compiled (external) Functions are saved as references to
    their shared library, so save the interpreted ones for a self-contained file."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    out = []
    for name, f in fns.items():
        if not isinstance(f, ca.Function):
            raise TypeError(f"fns[{name!r}] is a {type(f).__name__}, expected casadi.Function")
        if not name or os.sep in name or name.startswith("."):
            raise ValueError(f"function name {name!r} is not allowed as a file name")
        target = path / f"{name}.casadi"
        with atomic_path(target) as tmp:
            f.save(str(tmp))
        out.append(target)
    return out


def load_functions(path, names=None) -> dict[str, ca.Function]:
    """Load ``<path>/<name>.casadi`` files written by :func:`save_functions` (all of them by default)."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"path = {str(path)!r}: no such directory of .casadi files")
    files = sorted(path.glob("*.casadi")) if names is None else [path / f"{n}.casadi" for n in names]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise FileNotFoundError(f"missing in {path}: {missing}")
    return {f.stem: ca.Function.load(str(f)) for f in files}
