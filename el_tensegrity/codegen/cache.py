"""The compiled model library cache: find, verify and load an entry, or build, verify and publish one.

:func:`model_functions` turns a model's CasADi Functions into a compiled shared library
(:mod:`~el_tensegrity.codegen.build`), keyed by content (:mod:`~el_tensegrity.codegen.key`), checked by the
probe (:mod:`~el_tensegrity.codegen.probe`), and loads it with ``casadi.external``.  The compiled Functions
have the same names, inputs, outputs and sparsities as the interpreted ones, so they are drop-in
replacements (also inside ``casadi.integrator`` called on MX symbols).

Layout (``cache_dir()`` = ``$EL_TENSEGRITY_CACHE``, else ``$XDG_CACHE_HOME/el_tensegrity``, else
``~/.cache/el_tensegrity``)::

    <cache_dir>/lib-v1/<key[:32]>/manifest.json   key material, file names, SHA-256 of .so and .c
                                  probed.json     SHA-256 of the library that passed the probe process
                                  owner.json      the process that built it
                                  el_<key[:12]>_<build>.so  (unique per build: never dlopen-ed stale)
                                  el_<key[:12]>_*.c   the generated sources (for inspection)
    <cache_dir>/lib-v1/lock-<key[:32]>   held (flock) by the process building that key
    <cache_dir>/lib-v1/tmp-*             builds in progress (owner.json: pid, host)
    <cache_dir>/lib-v1/quarantine-*      libraries that crashed or failed their probe, kept for inspection

Life of a call (docs/compiled.md has the failure modes and what the user sees for each):

1. *Hit*: the entry's manifest key, the library's SHA-256 (before ``dlopen``) and, if ``probed.json`` does
   not vouch for this very library, a probe in a child process; then ``dlopen`` and the in-process probe.
   No lock, no write (except ``probed.json`` once).
2. *Miss*: take the key's lock (``fcntl.flock``; a second process building the same key waits, then loads
   the first one's entry), look again, build in ``tmp-*`` (compiler children die with this process; Ctrl-C
   and SIGTERM remove the directory), probe in a child process, rename into place (atomic).
3. An entry that fails a check is moved aside and rebuilt; one whose probe *crashed* is quarantined.
4. A cache that cannot be written (read-only, no space for the lock) gives one :class:`CacheWarning` and a
   private build in a temporary directory (removed at exit); if none can be written, the interpreted
   Functions.
"""

from __future__ import annotations

import atexit
import errno
import fcntl
import json
import os
import shutil
import socket
import sys
import tempfile
import time
import uuid
import warnings
from contextlib import ExitStack, contextmanager
from pathlib import Path

import casadi as ca

from ..io import atomic_path, write_json_atomic
from ..progress import activity
from . import build, probe, processes
from .key import STATS, CacheError, Spec, names_and_derivatives, sha256_file, spec_for

__all__ = ["CacheWarning", "cache_dir", "cache_root", "model_functions", "cache_entry", "clear_cache",
           "save_functions", "load_functions"]

_LAYOUT = "lib-v1"
_MODES = ("compiled", "interpreted")
_MANIFEST, _PROBED, _OWNER = "manifest.json", "probed.json", "owner.json"
#: A build directory whose owner cannot be checked (no owner file, another host) is stale after this long.
_STALE_S = 6 * 3600
#: Give up waiting for another process's build of the same key after this long (then build privately).
LOCK_TIMEOUT_S = 3600.0
_PRIVATE_PREFIX = "el_tensegrity-build-"


class CacheWarning(UserWarning):
    """The cache could not be used as intended (read-only, a library that crashed); the call still returns
    working Functions (a private build, or the interpreted ones) and the message says why."""


class _CannotUseCache(Exception):
    """The cache directory cannot be written (or its lock not taken): build privately (internal)."""


def _warn(message: str) -> None:
    """One :class:`CacheWarning`, attributed to the first caller outside this package."""
    pkg = str(Path(__file__).resolve().parents[1])
    frame, level = sys._getframe(0), 1
    while frame is not None and str(Path(frame.f_code.co_filename).resolve()).startswith(pkg):
        frame, level = frame.f_back, level + 1
    warnings.warn(f"el_tensegrity: {message}", CacheWarning, stacklevel=level)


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


def _remove(path: Path) -> None:
    """Remove a file, a symlink or a directory tree; raises OSError if it cannot (a missing path is fine)."""
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    except FileNotFoundError:
        pass


# ---------------------------------------------------------------------------------------------- build dirs
def _process_start(pid: int) -> int | None:
    """Start time of process ``pid`` (clock ticks since boot, Linux), to tell a reused PID apart."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return int(stat[stat.rindex(")") + 2:].split()[19])
    except (OSError, ValueError, IndexError):
        return None


def _owner_alive(workdir: Path) -> bool | None:
    """Whether the process that created ``workdir`` still runs; None when that cannot be told (no owner
    file, or another host sharing the cache)."""
    try:
        owner = json.loads((workdir / _OWNER).read_text())
        pid, host = int(owner["pid"]), owner["host"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if host != socket.gethostname():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        pass
    started = owner.get("started")
    return not (started is not None and _process_start(pid) not in (None, started))


def _new_workdir(parent: Path, prefix: str) -> Path:
    """A fresh build directory in ``parent`` with an owner file (pid, host, start time)."""
    parent.mkdir(parents=True, exist_ok=True)
    workdir = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    pid = os.getpid()
    (workdir / _OWNER).write_text(json.dumps({"pid": pid, "host": socket.gethostname(),
                                              "started": _process_start(pid)}) + "\n")
    return workdir


def _remove_stale(parent: Path, prefix: str, *, trash: bool = False, own_only: bool = False) -> None:
    """Remove build directories ``<prefix>*`` whose owner process is gone (at once) or, when the owner
    cannot be checked, that are older than 6 h; with ``trash`` (the cache root) also every ``trash-*`` left
    behind.  ``own_only``: only this user's (in a shared temporary directory)."""
    try:
        children = list(parent.iterdir())
    except OSError:
        return
    now = time.time()
    for child in children:
        name = child.name
        try:
            if trash and name.startswith("trash-"):
                _remove(child)
            elif name.startswith(prefix):
                st = child.lstat()
                if own_only and st.st_uid != os.geteuid():
                    continue
                alive = _owner_alive(child)
                if alive is False or (alive is None and now - st.st_mtime > _STALE_S):
                    _remove(child)
        except OSError:
            pass


def _make_readable(workdir: Path) -> None:
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(workdir, 0o777 & ~umask)  # mkdtemp makes 0700; a published entry gets the usual permissions


# ---------------------------------------------------------------------------------------------- lock
@contextmanager
def _key_lock(root: Path, spec: Spec, model, progress: bool):
    """Hold ``<root>/lock-<key[:32]>`` (``fcntl.flock``, exclusive) for the block.

    A second process building the same key waits here (with a progress line) until the first one has
    published its entry.  The kernel releases the lock when its holder dies, however it dies.  The holder
    removes the file when done; a waiter that then holds the lock on a removed file tries again.  A
    filesystem without locks (some network filesystems) builds unlocked: the publish rename is still atomic.
    Raises :class:`_CannotUseCache` when the lock file cannot be created or the wait exceeds
    :data:`LOCK_TIMEOUT_S`."""
    path = root / f"lock-{spec.key[:32]}"
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _CannotUseCache(f"the cache directory {root} cannot be created ({exc.strerror or exc})") from None
    t0 = time.monotonic()
    with ExitStack() as waiting:
        announced = False
        while True:
            try:
                fd = os.open(path, os.O_RDONLY | os.O_CREAT, 0o644)  # flock needs no write access
            except OSError as exc:
                raise _CannotUseCache(f"the cache directory {root} is not writable ({exc.strerror or exc})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                if not announced:  # first time: say what we wait for
                    announced = True
                    STATS["lock_waits"] += 1
                    waiting.enter_context(activity(
                        f"waiting for another process compiling {build.describe(model, spec.names, spec.der)} "
                        f"(lock {path})", enabled=progress))
                if time.monotonic() - t0 > LOCK_TIMEOUT_S:
                    raise _CannotUseCache(f"another process has held the build lock {path} for more than "
                                          f"{LOCK_TIMEOUT_S:g} s") from None
                time.sleep(0.2)
                continue
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS):
                    fd = None
                    break
                raise
            try:
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the previous holder removed the file: lock the new one
    try:
        yield
    finally:
        if fd is not None:
            try:
                if os.stat(path).st_ino == os.fstat(fd).st_ino:
                    os.unlink(path)
            except OSError:
                pass
            os.close(fd)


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


def _probed_sha(entry: Path) -> str | None:
    try:
        return json.loads((entry / _PROBED).read_text()).get("library_sha256")
    except (OSError, ValueError, AttributeError):
        return None


def _open_entry(entry: Path, model, spec: Spec, todo: list | None = None) -> dict:
    """Verify and load an entry (or a finished build directory); returns name → external Function.

    Checks, in order: the manifest parses and holds the key; the library exists and its SHA-256 equals the
    manifest's (before any ``dlopen``); unless ``probed.json`` holds that same SHA-256, the library and its
    derivatives are probed in a child process (then ``probed.json`` is written, if the entry is writable);
    the Functions are loaded here and probed again (the Functions only: fast).  ``todo``: the probe cases
    with derivatives, if already computed.  Raises :class:`probe.Untrusted` (:class:`probe.Crashed` if the
    child process died) with the reason."""
    try:
        manifest = json.loads((entry / _MANIFEST).read_text())
    except (OSError, ValueError) as exc:
        raise probe.Untrusted(f"manifest unreadable: {exc}") from None
    if not isinstance(manifest, dict) or manifest.get("key") != spec.key:
        raise probe.Untrusted("manifest key does not match")
    lib = entry / str(manifest.get("library", ""))
    if not lib.is_file():
        raise probe.Untrusted(f"library {lib.name} missing")
    sha = sha256_file(lib)
    if sha != manifest.get("library_sha256"):
        raise probe.Untrusted(f"SHA-256 of {lib.name} does not match the manifest")
    vouched = _probed_sha(entry) == sha
    if todo is None:
        todo = probe.cases(model, spec.names, spec.der, derivatives=not vouched)
    if not vouched:
        STATS["child_probes"] += 1
        probe.in_child(lib, todo)
        try:
            write_json_atomic(entry / _PROBED, {"library_sha256": sha, "cases": [c.label for c in todo],
                                                "probed": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        except OSError:
            pass  # a read-only entry is probed in a child process on every load
    try:
        imp = ca.Importer(str(lib), "dll")
        fns = {n: ca.external(n, imp, _external_options(n, spec.der, manifest, model.functions[n]))
               for n in spec.names}
    except RuntimeError as exc:
        raise probe.Untrusted(f"cannot load {lib.name}: {exc}") from None
    probe.in_process(fns, [c for c in todo if c.kind is None])
    return fns


# ---------------------------------------------------------------------------------------------- entries
def _discard(entry: Path, root: Path, why) -> None:
    """Move an untrusted entry (a directory or a stray file) aside and delete it."""
    trash = root / f"trash-{uuid.uuid4().hex[:12]}"
    try:
        os.rename(entry, trash)
    except FileNotFoundError:
        return  # another process moved it already
    except OSError as exc:
        raise _CannotUseCache(f"the cache entry {entry} is unusable ({why}) and cannot be moved aside "
                              f"({exc.strerror or exc})") from None
    try:
        _remove(trash)
    except OSError:
        pass  # removed by the next build (trash-* is never used)


def _quarantine(entry: Path, prefix: str, why) -> Path:
    """Rename ``entry`` to ``<its directory>/<prefix><random>`` with a note of why (kept for inspection;
    ``el-tensegrity cache clear`` removes it)."""
    target = entry.parent / f"{prefix}{uuid.uuid4().hex[:8]}"
    os.rename(entry, target)
    try:
        (target / "QUARANTINED.txt").write_text(f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}: {why}\n")
    except OSError:
        pass
    return target


def _try_entry(entry: Path, root: Path, model, spec: Spec, progress: bool) -> dict | None:
    """The entry's Functions if it exists and passes every check; None if there is none (any more).

    An entry that fails a check is removed (``rebuilds``); one whose probe process crashed is quarantined
    (``quarantined``, one :class:`CacheWarning`).  Raises :class:`_CannotUseCache` if it must be moved
    aside but the cache is read-only."""
    if not os.path.lexists(entry):
        return None
    try:
        fns = _open_entry(entry, model, spec)
    except probe.Crashed as exc:
        try:
            kept = _quarantine(entry, f"quarantine-{spec.key[:12]}-", exc)
        except FileNotFoundError:
            return None
        except OSError as err:
            raise _CannotUseCache(f"the cache entry {entry} crashed its probe process ({exc}) and cannot be "
                                  f"moved aside ({err.strerror or err})") from None
        STATS["quarantined"] += 1
        _warn(f"the cache entry {entry.name} crashed its probe process ({exc}); moved to {kept} for "
              f"inspection, rebuilding")
        return None
    except probe.Untrusted as exc:
        _discard(entry, root, exc)
        STATS["rebuilds"] += 1
        if progress:
            sys.stderr.write(f"el_tensegrity: cache entry {entry} is unusable ({exc}); rebuilding\n")
        return None
    return fns


def _build_verified(model, spec: Spec, workdir: Path, quarantine_prefix: str, progress: bool, jobs: int
                    ) -> dict:
    """Build in the new directory ``workdir``, probe (child process, then in process); returns the
    Functions.  A build that fails its probe is kept for inspection (renamed to
    ``<quarantine_prefix><key12>-*`` beside it) and raises :class:`CacheError`; on any other error or an
    interruption ``workdir`` is removed."""
    try:
        todo = probe.cases(model, spec.names, spec.der, derivatives=True)  # a NaN probe fails before gcc runs
        build.compile_library(model, spec, workdir, progress, jobs)
        _make_readable(workdir)
        return _open_entry(workdir, model, spec, todo)
    except probe.Untrusted as exc:
        try:
            kept = _quarantine(workdir, f"{quarantine_prefix}{spec.key[:12]}-", exc)
        except OSError:
            kept = workdir
        what = "crashed" if isinstance(exc, probe.Crashed) else "disagrees with the interpreted model"
        raise CacheError(f"the freshly compiled library {what}: {exc} (build kept for inspection in {kept})"
                         ) from None
    except BaseException:
        try:
            _remove(workdir)
        except OSError:
            pass
        raise


def _publish(workdir: Path, entry: Path, root: Path, model, spec: Spec, fns: dict, progress: bool) -> dict:
    """Rename the verified build into place; if another process published first (possible only where
    locks do not work), use (and verify) theirs."""
    for _attempt in range(3):
        try:
            os.rename(workdir, entry)
            return fns
        except OSError:
            if not os.path.lexists(entry):
                continue
        theirs = _try_entry(entry, root, model, spec, progress)
        if theirs is not None:  # prefer theirs, so that every process maps the same file
            STATS["races_lost"] += 1
            _remove(workdir)
            return theirs
    return fns  # could not publish (pathological contention): keep using the private, verified build


def _from_cache(model, spec: Spec, root: Path, progress: bool, jobs: int) -> dict:
    entry = root / spec.key[:32]
    fns = _try_entry(entry, root, model, spec, progress)
    if fns is not None:
        STATS["hits"] += 1
        return fns
    with processes.terminate_unwinds(), _key_lock(root, spec, model, progress):
        fns = _try_entry(entry, root, model, spec, progress)  # built by the process we waited for
        if fns is not None:
            STATS["hits"] += 1
            return fns
        _remove_stale(root, "tmp-", trash=True)
        try:
            workdir = _new_workdir(root, f"tmp-{spec.key[:12]}-")
        except OSError as exc:
            raise _CannotUseCache(f"the cache directory {root} is not writable ({exc.strerror or exc})") from None
        fns = _build_verified(model, spec, workdir, "quarantine-", progress, jobs)
        return _publish(workdir, entry, root, model, spec, fns, progress)


_PRIVATE: list[Path] = []


def _remove_private_builds() -> None:
    for path in _PRIVATE:
        try:
            _remove(path)
        except OSError:
            pass


atexit.register(_remove_private_builds)


def _private(model, spec: Spec, progress: bool, jobs: int) -> dict:
    """Build into a private temporary directory (removed when this process exits)."""
    parent = Path(tempfile.gettempdir())
    _remove_stale(parent, _PRIVATE_PREFIX, own_only=True)
    STATS["private_builds"] += 1
    with processes.terminate_unwinds():
        workdir = _new_workdir(parent, f"{_PRIVATE_PREFIX}{spec.key[:12]}-")
        _PRIVATE.append(workdir)
        return _build_verified(model, spec, workdir, "el_tensegrity-quarantine-", progress, jobs)


# ---------------------------------------------------------------------------------------------- the call
def model_functions(model, mode: str = "compiled", names=None, cache=None, progress: bool = True, *,
                    derivatives: dict | None = None, flags=None, large_flags=None, jobs: int | None = None,
                    jacobian: str = "structured") -> dict[str, ca.Function]:
    """The model's Functions, compiled to C and cached, or interpreted.

    Parameters
    ----------
    model
        a :class:`~el_tensegrity.model.Model` from :func:`~el_tensegrity.model.build_model`.
    mode
        ``"compiled"`` (C code, shared library, ``casadi.external``) or ``"interpreted"`` (returns
        ``model.functions`` unchanged: SX virtual machine).
    names
        function names to include (default: all of ``model.functions``).
    cache
        ``None`` (the user cache :func:`cache_dir`), a directory, or ``False`` (private temporary
        directory, nothing reused, removed at exit).
    progress
        print a one-line progress message with elapsed seconds to stderr while compiling (or
        waiting for another process compiling the same library).
    derivatives
        dict name → kinds (``"jac"``, ``"fwd"``, ``"adj"``) compiled along (default
        :data:`DEFAULT_DERIVATIVES`: the ``ode``'s Jacobian and one forward and one reverse direction).
    flags, large_flags
        compiler flags for ordinary / very large functions (default
        :data:`DEFAULT_FLAGS`, :data:`LARGE_FLAGS`).
    jobs
        parallel compiler processes (default: min(2, CPU count)).
    jacobian
        ``"structured"`` (default: the derivatives of ``ode_power`` / ``ode`` assembled from the model's
        element structure, :mod:`el_tensegrity.codegen.structured` — a small library, seconds to compile,
        a 4–10× cheaper Jacobian) or ``"symbolic"`` (CasADi's AD of the whole Function, split into column
        blocks; the former method, kept while both agree).

    Returns
    -------
    dict
        name → ``casadi.Function`` with the same names, inputs, outputs and sparsities as
        ``model.functions[name]``.

    Raises
    ------
    CacheError
        when compiling or verifying fails.

    Notes
    -----
    A cache directory that cannot be written gives one :class:`CacheWarning` and a private build (or, if no
    temporary directory is writable either, a second warning and the interpreted Functions).
    """
    if mode not in _MODES:
        raise ValueError(f"mode = {mode!r} is not allowed: choose one of {_MODES}")
    if not hasattr(model, "functions") or not isinstance(model.functions, dict):
        raise TypeError(f"model must be an el_tensegrity Model, got {type(model).__name__}")
    if mode == "interpreted":
        return {n: model.functions[n] for n in names_and_derivatives(model, names, derivatives)[0]}
    if jobs is None:
        jobs = max(1, min(2, os.cpu_count() or 1))
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise ValueError(f"jobs = {jobs!r} is not allowed: must be an integer >= 1")
    spec = spec_for(model, names, derivatives=derivatives, flags=flags, large_flags=large_flags, jacobian=jacobian)
    if cache is not False:
        root = cache_root(cache)
        try:
            return _from_cache(model, spec, root, progress, jobs)
        except _CannotUseCache as exc:
            _warn(f"{exc}; building a private copy in a temporary directory instead (not reused by later "
                  f"runs; make the cache writable or point $EL_TENSEGRITY_CACHE elsewhere)")
    try:
        return _private(model, spec, progress, jobs)
    except OSError as exc:
        _warn(f"the private build in the temporary directory {tempfile.gettempdir()} failed too ({exc}); "
              f"using the interpreted functions")
        return {n: model.functions[n] for n in spec.names}


def cache_entry(model, names=None, cache=None, **kw) -> dict | None:
    """The manifest of this model's cache entry (``None`` if not built yet); adds ``"path"``."""
    key = spec_for(model, names, **kw).key
    entry = cache_root(cache) / key[:32]
    try:
        manifest = json.loads((entry / _MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    manifest["path"] = str(entry)
    manifest["probed"] = _probed_sha(entry) == manifest.get("library_sha256")
    return manifest


def clear_cache(cache=None) -> int:
    """Delete every compiled library under ``cache`` (default :func:`cache_dir`), quarantined ones and
    leftovers included; returns the number of items removed.  Builds in progress (``tmp-*`` of a live
    process, a held lock) are left alone.  Raises :class:`CacheError` naming what could not be removed."""
    root = cache_root(cache)
    if not root.is_dir():
        return 0
    n, failed = 0, []
    for child in sorted(root.iterdir()):
        if child.name.startswith("tmp-") and _owner_alive(child):
            continue
        if child.name.startswith("lock-"):
            try:
                fd = os.open(child, os.O_RDONLY)
            except OSError:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue  # held: a build in progress
            try:
                child.unlink()
            except OSError:
                pass
            os.close(fd)
            continue
        try:
            _remove(child)
            n += 1
        except OSError as exc:
            failed.append(f"{child.name} ({exc.strerror or exc})")
    if failed:
        raise CacheError(f"could not remove {len(failed)} item{'s' if len(failed) > 1 else ''} from {root}: "
                         f"{', '.join(failed[:5])}{' …' if len(failed) > 5 else ''}")
    return n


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
