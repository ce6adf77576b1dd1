r"""The optional C SUNDIALS IDAS backend of the integrator layer (``IntegratorOptions(backend="sundials")``).

The same knot interval as :class:`~el_tensegrity.sim.integrators.IntervalIntegrator` — ``x' = F(x, u, p)``
and the power quadratures ``e' = P(x, u, p)`` over ``t ∈ [0, h]`` with the torque linear ``u_a → u_b``,
outputs at the fractions ``taus`` of ``h`` — integrated by SUNDIALS IDAS called directly from C
(``_sundials/idas_backend.c`` with ``_sundials/schur.h``) on the same compiled ``ode_power`` and
``jac_ode_power`` (loaded with ``dlopen`` from the content-hash cached model library) instead of through
CasADi's ``idas`` plugin.  What it does differently (docs/performance.md, section 6):

* the linear algebra and the call overhead: IDAS's own setup policy (a new Newton matrix
  ``cj I − ∂g/∂y`` when ``cj`` changed by more than 25 % or the Newton iteration converged slowly or
  failed — about as many setups as through CasADi), each factorised as below instead of by csparse, and
  the model called directly, without CasADi's Function-call machinery around every evaluation;
* ``∂g/∂y`` is only the x groups of the structured Jacobian (∂/∂u, ∂/∂p are not requested);
* the linear solver: ``"schur"`` (default) — the Schur complement on the structure ``q̇ = v`` (the q rows
  of the Newton matrix are ``[cj I, −I, 0]``, so ``δv = cj δq − r_q`` and
  ``(J_vq + cj J_vv) δq = r_v + J_vv r_q``: a dense LU of size nq = 54 instead of 120), or ``"dense"``
  (SUNDIALS's dense LU of the whole matrix);
* the same tolerances as the accuracy presets: ``rtol`` and the per-component ``atol`` vector directly
  (``IDASVtolerances``; the weighted error norm equals the CasADi backend's scaled-state one), the power
  integrals inside the error test (``power_states``) or IDAS quadratures outside it.

:meth:`SundialsIntervalIntegrator.run_roots` adds IDAS's rootfinding (``IDARootInit``) on the contact guard
``min_i z_i`` (what :func:`~el_tensegrity.sim.simulate` locates take-off and touch-down with): the steps and
outputs stay those of the plain call, the crossings come back with their times and states.

Numeric only: the C backend computes no sensitivities.  :meth:`SundialsIntervalIntegrator.symbolic` (what
:func:`~el_tensegrity.sim.integrator` chains into differentiable Functions) uses the CasADi backend with the
same options, so gradients are unchanged.

Requirements: a C compiler (``$CC``, else ``cc`` / ``gcc``) and SUNDIALS 6.x headers and libraries
(Debian/Ubuntu ``libsundials-dev``; also found under ``$SUNDIALS_DIR`` or ``$CONDA_PREFIX``).  The shared
library is compiled on first use and cached by the content hash of the source, the flags, the compiler
and the SUNDIALS version, in ``<cache_dir()>/sundials-backend/`` (written atomically).  :func:`available`
says whether it can be used and why not.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import threading
import weakref
from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np

from ..model import DISSIPATION_TERMS
from .limits import current_limits

__all__ = ["available", "require", "SundialsIntervalIntegrator", "SundialsUnavailable", "LINEAR_SOLVERS",
           "library_path"]

SOURCE = Path(__file__).resolve().parent / "_sundials" / "idas_backend.c"
HEADERS = (SOURCE.parent / "schur.h",)  # included by SOURCE: part of the content hash
#: linear solvers of the C backend (index = the C code's ``linsol``)
LINEAR_SOLVERS = ("dense", "schur")
FLAGS = ("-O2", "-shared", "-fPIC")
LIBS = ("-lsundials_idas", "-lsundials_nvecserial", "-lsundials_sunlinsoldense", "-lsundials_sunmatrixdense",
        "-ldl", "-lm")
#: IDAS's maximum BDF order (its default; 4 / 3 / 2 cost 7 / 20 / 79 % more steps on the standard jump)
MAX_ORDER = 5
#: IDAS's ``dcj`` (``IDASetDeltaCjLSetup``): a new Newton matrix when ``cj`` changed by more than this
#: fraction (0: IDAS's default 0.25; 0.5 measured on the 0.5 s ramp: 85 instead of 111 setups, 1 054
#: instead of 991 steps, no faster)
DELTA_CJ = 0.0
#: zero crossings of the contact guard stored per call of ``run_roots`` (the later ones are counted only)
MAX_ROOTS = 256
#: stats keys of the C call, in the order of its ``stats`` array (CasADi's IDAS names where it has them)
_STATS = ("nsteps", "nfevals", "nlinsetups", "netfails", "nniters", "nncfails", "njevals", "qlast")


class SundialsUnavailable(ImportError):
    """The C SUNDIALS backend cannot be used here (no compiler, no SUNDIALS 6 headers or libraries, or the
    build failed); the message says which.  An ``ImportError``: an optional dependency is missing."""


# ---------------------------------------------------------------------------------------------- build
def _prefixes() -> list[Path]:
    out = [Path(os.environ[k]) for k in ("SUNDIALS_DIR", "CONDA_PREFIX") if os.environ.get(k)]
    return out + [Path("/usr/local"), Path("/usr")]


def _find_sundials() -> tuple[Path, Path, str]:
    """(include dir, lib dir, version) of the first SUNDIALS installation with IDAS headers."""
    for pre in _prefixes():
        inc = pre / "include"
        cfg = inc / "sundials" / "sundials_config.h"
        if (inc / "idas" / "idas.h").is_file() and cfg.is_file():
            m = re.search(r'#define\s+SUNDIALS_VERSION\s+"([^"]+)"', cfg.read_text(errors="replace"))
            version = m.group(1) if m else "unknown"
            libdir = next((d for d in (pre / "lib" / "x86_64-linux-gnu", pre / "lib64", pre / "lib")
                           if any(d.glob("libsundials_idas.*"))), pre / "lib")
            return inc, libdir, version
    raise SundialsUnavailable("SUNDIALS IDAS headers not found (idas/idas.h under $SUNDIALS_DIR, $CONDA_PREFIX, "
                              "/usr/local or /usr): install libsundials-dev (Debian/Ubuntu) or set SUNDIALS_DIR")


def _compiler() -> tuple[str, str]:
    cc = os.environ.get("CC") or next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)
    path = shutil.which(cc) if cc else None
    if not path:
        raise SundialsUnavailable(f"no C compiler found (CC = {os.environ.get('CC')!r}, cc, gcc, clang)")
    try:
        ver = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30).stdout.splitlines()[0]
    except (OSError, subprocess.SubprocessError, IndexError) as exc:
        raise SundialsUnavailable(f"the C compiler {path} does not run: {exc}") from None
    return path, ver


_LOCK = threading.Lock()
_STATE: dict = {}


def library_path() -> Path:
    """The compiled backend library (built on first call, cached by content hash); raises
    :class:`SundialsUnavailable` with the reason when it cannot be built."""
    with _LOCK:
        if "path" in _STATE:
            return _STATE["path"]
        if "error" in _STATE:
            raise SundialsUnavailable(_STATE["error"])
        try:
            _STATE["path"] = _build()
        except SundialsUnavailable as exc:
            _STATE["error"] = str(exc)
            raise
        return _STATE["path"]


def _build() -> Path:
    from ..codegen.cache import cache_dir

    inc, libdir, version = _find_sundials()
    if not version.startswith("6."):
        raise SundialsUnavailable(f"SUNDIALS {version} found in {inc}: the C backend is written for the 6.x API")
    cc, cc_ver = _compiler()
    src = SOURCE.read_bytes() + b"".join(h.read_bytes() for h in HEADERS)
    cmd_tail = [*FLAGS, f"-I{inc}", f"-L{libdir}", f"-Wl,-rpath,{libdir}"]
    key = hashlib.sha256(b"\0".join([src, " ".join(cmd_tail + list(LIBS)).encode(), version.encode(),
                                     cc_ver.encode()])).hexdigest()[:20]
    out_dir = cache_dir() / "sundials-backend"
    lib = out_dir / f"libel_idas_{key}.so"
    if lib.is_file():
        return lib
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError:
        out_dir = Path(tempfile.gettempdir()) / f"el_tensegrity_sundials_{os.getuid()}"
        out_dir.mkdir(parents=True, exist_ok=True)
        lib = out_dir / lib.name
        if lib.is_file():
            return lib
    fd, tmp = tempfile.mkstemp(prefix=f".{lib.stem}.", suffix=".so", dir=out_dir)
    os.close(fd)
    try:
        r = subprocess.run([cc, *cmd_tail, "-o", tmp, str(SOURCE), *LIBS], capture_output=True, text=True,
                           timeout=300)
        if r.returncode != 0:
            raise SundialsUnavailable(f"compiling the C SUNDIALS backend failed (exit {r.returncode}): "
                                      f"{r.stderr.strip()[-1500:]}")
        os.replace(tmp, lib)  # atomic: a concurrent build of the same key writes the same bytes
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


def require():
    """The loaded C backend (a ``ctypes.CDLL``, built on first call); raises :class:`SundialsUnavailable`
    with the reason."""
    if "dll" in _STATE:
        return _STATE["dll"]
    path = library_path()
    try:
        dll = ctypes.CDLL(str(path))
    except OSError as exc:  # e.g. the SUNDIALS shared libraries are gone since the build
        raise SundialsUnavailable(f"loading the C SUNDIALS backend {path} failed: {exc}") from None
    d, i, l_, p = ctypes.c_double, ctypes.c_int, ctypes.c_long, ctypes.c_void_p
    dp, cp = ctypes.POINTER(ctypes.c_double), ctypes.c_char_p
    dll.eb_new.restype = p
    dll.eb_new.argtypes = [cp, cp, cp, i, i, i, i, i, i, i, i, i, d, dp, l_, i, d, ctypes.c_char_p]
    dll.eb_run.restype = i
    dll.eb_run.argtypes = [p, dp, dp, dp, dp, d, i, dp, d, d, dp, dp, dp]
    ip = ctypes.POINTER(ctypes.c_int)
    dll.eb_run_roots.restype = i
    dll.eb_run_roots.argtypes = [p, dp, dp, dp, dp, d, i, dp, d, d, dp, dp, dp, i, dp, ip, dp, ip]
    dll.eb_set_guards.restype = i
    dll.eb_set_guards.argtypes = [p, i, ip]
    dll.eb_free.restype = None
    dll.eb_free.argtypes = [p]
    dll.eb_message.restype = cp
    dll.eb_message.argtypes = [p]
    dll.eb_sundials_version.restype = cp
    _STATE["dll"] = dll
    return dll


def available() -> tuple[bool, str]:
    """``(True, "SUNDIALS <version>")`` when the C backend builds and loads here, else ``(False, reason)``."""
    try:
        dll = require()
    except SundialsUnavailable as exc:
        return False, str(exc)
    return True, f"SUNDIALS {dll.eb_sundials_version().decode()}"


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _iptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_int))


# ---------------------------------------------------------------------------------------------- one interval
class SundialsIntervalIntegrator:
    r"""One knot interval through the C backend: the interface of
    :class:`~el_tensegrity.sim.integrators.IntervalIntegrator` (``taus``, ``options``, ``__call__``,
    ``symbolic``, ``stats``, ``n_steps``) with the torque linear ``u_a → u_b`` in the interval.

    ``__call__(x, e, p, ua, ub, h)`` returns ``(X, E)``: (N × nx) states and (N × n_pow) power integrals
    (continuing from ``e``) at ``t = τ_k h``.  A failed integration raises ``RuntimeError`` whose message
    starts with IDAS's flag name (``IDA_TOO_MUCH_WORK``, ``IDA_ERR_FAIL``, ``IDA_CONV_FAIL``, …) and says at
    which time of the interval and why; no non-finite result is ever returned.
    """

    backend = "sundials"

    def __init__(self, model, taus: Sequence[float], options, progress: bool = True):
        from ..codegen.cache import cache_entry
        from .integrators import SENSITIVITY_DERIVATIVES, model_functions_for

        taus = tuple(float(t) for t in taus)
        if not taus or taus[-1] != 1.0 or any(b <= a for a, b in zip((0.0,) + taus[:-1], taus)):
            raise ValueError(f"interval output grid {taus} must increase strictly in (0, 1] and end at 1")
        self.taus, self.options, self.knots, self.scale = taus, options, None, None
        self._model = weakref.ref(model)  # the integrator is cached on the model: no strong reference back
        self.nx, self.nq, self.nu, self.n_p = model.nx, model.nq, model.nu, model.layout.size
        self.n_pow = len(DISSIPATION_TERMS) + model.nu
        dll = require()
        fn = model_functions_for(model, "compiled", progress=progress, jacobian=options.jacobian)["ode_power"]
        man = cache_entry(model, ["ode_power"], derivatives={"ode_power": SENSITIVITY_DERIVATIVES},
                          jacobian=options.jacobian)
        if man is None:
            raise SundialsUnavailable("the compiled model library is not in the cache (a private build: the cache "
                                      "directory is not writable), so the C backend cannot load it")
        names_out = fn.jacobian().name_out()
        self.ny = self.nx + (self.n_pow if options.power_states else 0)
        rtol, atol = options.tolerances
        av = options.abstol_vector(self.nq, self.n_pow)
        av = np.full(self.nx + self.n_pow, atol) if av is None else av
        av = np.ascontiguousarray(av[:self.ny], float)
        err = ctypes.create_string_buffer(1024)
        self.linear_solver = options.sundials_linear_solver
        h = dll.eb_new(str(Path(man["path"]) / man["library"]).encode(), b"ode_power", b"jac_ode_power",
                       names_out.index("jac_xdot_x"), names_out.index("jac_power_x"), self.nx, self.nq, self.nu,
                       self.n_p, self.n_pow, int(options.power_states), LINEAR_SOLVERS.index(self.linear_solver),
                       float(rtol), _ptr(av), int(options.max_num_steps), MAX_ORDER,
                       DELTA_CJ, err)
        if not h:
            raise SundialsUnavailable(f"the C SUNDIALS backend could not set up the model: {err.value.decode()}")
        self._h, self._dll = h, dll
        self._finalizer = weakref.finalize(self, dll.eb_free, h)
        self._call_lock = threading.Lock()  # one IDAS memory per integrator: calls are serialised
        self._roots_buf = None  # run_roots's output buffers (times, directions, states), reused
        self._last = threading.local()

    def __call__(self, x, e, p, ua, ub, h) -> tuple[np.ndarray, np.ndarray]:
        return self._run(x, e, p, ua, ub, h, None)[:2]

    def run_roots(self, x, e, p, ua, ub, h, z_rows, max_roots: int = MAX_ROOTS):
        r"""``__call__`` with IDAS rootfinding on the contact guard ``g = min_i x[z_rows[i]]`` (m, the lowest
        node height: :func:`~el_tensegrity.sim.events.contact_guard_rows`).  Returns ``(X, E, roots)``;
        ``roots`` holds ``t`` (s from the interval's start), ``dir`` (+1 rising, −1 falling) and ``x``
        (n × nx, the state on IDAS's interpolating polynomial at ``t``) of every crossing IDAS found, in
        time order (the first ``max_roots``; ``complete`` says whether that was all of them).  The steps and
        outputs are those of ``__call__``: rootfinding only inspects the steps IDAS takes anyway."""
        return self._run(x, e, p, ua, ub, h, (z_rows, int(max_roots)))

    def _run(self, x, e, p, ua, ub, h, roots):
        self._last.stats = {}
        h = float(h)
        if not (np.isfinite(h) and h > 0):
            raise ValueError(f"h = {h!r} is not allowed: the interval's duration must be a finite number > 0 s")
        x = np.asarray(x, float).ravel()
        e = np.asarray(e, float).ravel()
        y0 = np.ascontiguousarray(np.r_[x, e] if self.options.power_states else x)
        p = np.ascontiguousarray(np.asarray(p, float).ravel())
        ua = np.ascontiguousarray(np.asarray(ua, float).ravel())
        ub = np.ascontiguousarray(np.asarray(ub, float).ravel())
        for nm, v, n in (("x0", y0, self.ny), ("p", p, self.n_p), ("ua", ua, self.nu), ("ub", ub, self.nu)):
            if v.size != n:
                raise ValueError(f"{nm} has {v.size} entries, the interval integrator expects {n}")
        n = len(self.taus)
        t_out = np.array(self.taus) * h
        t_out[-1] = h
        out = np.empty((n, self.ny))
        outq = np.zeros((n, self.n_pow))
        st = np.zeros(len(_STATS))
        max_step = 0.0 if self.options.max_step is None else self.options.max_step * h
        # the run's wall-clock limit (sim.limits): the C call cannot be interrupted by the alarm, so it ends
        # itself at the deadline (time.monotonic() is CLOCK_MONOTONIC) with a failure the caller reports
        deadline = current_limits().deadline or 0.0
        args = (self._h, _ptr(y0), _ptr(p), _ptr(ua), _ptr(ub), h, n, _ptr(t_out), max_step, deadline, _ptr(out),
                _ptr(outq), _ptr(st))
        found = None
        with self._call_lock:
            if roots is None:
                flag = self._dll.eb_run(*args)
            else:
                z_rows, cap = roots
                z_rows = np.ascontiguousarray(z_rows, np.intc)
                if self._dll.eb_set_guards(self._h, z_rows.size, _iptr(z_rows)):
                    raise ValueError(f"contact guard rows out of range for {self.ny} states: {roots[0]!r}")
                if self._roots_buf is None or self._roots_buf[0].size != cap:  # kept: a chunk is often short
                    self._roots_buf = (np.empty(cap), np.zeros(cap, np.intc), np.empty((cap, self.ny)))
                rt, rd, ry = self._roots_buf
                nr = ctypes.c_int(0)
                flag = self._dll.eb_run_roots(*args, cap, _ptr(rt), _iptr(rd), _ptr(ry), ctypes.byref(nr))
                k = min(nr.value, cap)
                found = {"t": rt[:k].copy(), "dir": rd[:k].astype(int), "x": ry[:k, :self.nx].copy(),
                         "complete": nr.value <= cap}
            msg = self._dll.eb_message(self._h).decode(errors="replace") if flag else ""
        if flag:
            raise RuntimeError(f"IDAS (C SUNDIALS backend) failed: {msg}")
        stats = {k: int(v) for k, v in zip(_STATS, st)}
        stats.update(backend="sundials", linear_solver=self.linear_solver, success=True)
        self._last.stats = stats
        X = out[:, :self.nx]
        E = out[:, self.nx:] if self.options.power_states else e[None, :] + outq
        return X, E, found

    def symbolic(self, x, e, p, ua, ub, h):
        """The differentiable MX graph: through the CasADi backend with the same options (the C backend
        computes no sensitivities)."""
        from .integrators import interval_integrator

        model = self._model()
        if model is None:
            raise RuntimeError("the model of this integrator no longer exists")
        return interval_integrator(model, self.taus, replace(self.options, backend="casadi")).symbolic(x, e, p, ua,
                                                                                                        ub, h)

    @property
    def stats(self) -> dict:
        """IDAS statistics of this thread's last call (``nsteps``, ``nfevals``, ``nlinsetups``, ``njevals``,
        …) and ``backend = "sundials"``."""
        return getattr(self._last, "stats", {})

    @property
    def n_steps(self) -> int:
        return int(self.stats.get("nsteps", 0) or 0)
