"""The compiled-model cache under failure: probes that test nothing, read-only caches, stray files, killed and
interrupted builds, libraries that crash, concurrent builds (el_tensegrity.codegen).

Each test reproduces the failure first (a read-only directory, a library rewritten to dereference NULL, a
build killed while its compiler runs) and checks what the user gets: working Functions, at most one
CacheWarning saying why, no process and no directory left behind.  Builds use the 3-bar prism's small
Functions; every test has its own cache directory.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import el_tensegrity as et
import el_tensegrity.codegen as CG
from el_tensegrity.codegen import build as B
from el_tensegrity.codegen import cache as C
from el_tensegrity.codegen import key as K
from el_tensegrity.codegen import probe as P

NAMES, DER = ["energy"], {}
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def prism_model():
    return et.build_model(et.prism(), "jointed")


@pytest.fixture(scope="module")
def energy_cache(prism_model, tmp_path_factory):
    """A cache holding the prism's ``energy`` library, built once; tests damage copies of it."""
    cache = tmp_path_factory.mktemp("energy_cache")
    CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=cache, progress=False)
    return cache


def _copy_entry(src: Path, dst: Path) -> None:
    """Copy a cache's entries (content-keyed, so a copy is as good as a build)."""
    shutil.copytree(src / C._LAYOUT, dst / C._LAYOUT, symlinks=True, dirs_exist_ok=True)


def _agrees_with_interpreted(model, fns, name="energy"):
    pv = model.parameters(et.preset("optimal"))
    rng = np.random.default_rng(3)
    q = model.reference_configuration(pv) + rng.normal(scale=0.01, size=model.nq)
    v = rng.normal(scale=0.5, size=model.nq)
    for g, w in zip(fns[name](q, v, pv), model[name](q, v, pv)):
        g, w = g.full(), w.full()
        assert np.all(np.isfinite(w)) and np.allclose(g, w, rtol=1e-10, atol=1e-10 * max(1.0, np.max(np.abs(w))))


def _forbid_compiler(monkeypatch):
    def boom(cmd, cwd):
        raise AssertionError(f"compiler called: {cmd}")

    monkeypatch.setattr(B, "_run_compiler", boom)


def _children(root: Path) -> list[str]:
    return sorted(p.name for p in root.iterdir()) if root.is_dir() else []


@contextmanager
def _read_only(path: Path):
    """Make ``path`` (recursively) unwritable: permission bits for a normal user; for root, whom permission
    bits do not stop, the immutable attribute (``chattr +i``).  Skips where neither works."""
    path = Path(path)
    if os.geteuid() != 0:
        modes = {p: p.stat().st_mode for p in [path, *path.rglob("*")]}
        for p in sorted(modes, key=lambda p: -len(p.parts)):
            os.chmod(p, modes[p] & ~0o222)
        undo = lambda: [os.chmod(p, m) for p, m in modes.items()]  # noqa: E731
    else:
        if shutil.which("chattr") is None or subprocess.run(["chattr", "-R", "+i", str(path)],
                                                            capture_output=True).returncode != 0:
            pytest.skip("running as root without chattr +i: cannot make a directory read-only")
        undo = lambda: subprocess.run(["chattr", "-R", "-i", str(path)], check=True)  # noqa: E731
    try:
        probe_file = path / "write-test"
        try:
            probe_file.write_text("x")
        except OSError:
            pass
        else:
            probe_file.unlink()
            pytest.skip(f"{path} stays writable on this system")
        yield
    finally:
        undo()


# ------------------------------------------------------------------------------------------ probe: NaN
class _ModelWithNaNTerm:
    """The prism model plus one Function that is NaN everywhere (the square root of a negative number), as a
    model term with a sign error would be at the probe point."""

    def __init__(self, model):
        self._model = model
        q, v, p = (ca.SX.sym(n, model.functions["energy"].sparsity_in(i)) for i, n in enumerate("qvp"))
        broken = ca.Function("broken", [q, v, p], [ca.sqrt(-1.0 - ca.sumsqr(q)) * ca.sum1(p)],
                             ["q", "v", "p"], ["s"])
        self.functions = dict(model.functions, broken=broken)

    def key(self):
        return {**self._model.key(), "extra": "broken"}

    def __getattr__(self, name):
        return getattr(self._model, name)


def test_probe_that_evaluates_to_nan_is_refused():
    """NaN on both sides used to pass (np.allclose(..., equal_nan=True)): it compares nothing."""
    nan, one = np.array([[np.nan, 1.0]]), np.array([[1.0, 1.0]])
    assert not P.agree(nan, nan)
    assert not P.agree(nan, one)  # a compiled NaN where the model is finite
    assert not P.agree(one, nan)
    assert P.agree(one * (1 + 1e-12), one) and not P.agree(one * (1 + 1e-6), one)


def test_model_that_is_nan_at_the_probe_point_is_reported_before_compiling(prism_model, tmp_path, monkeypatch):
    model = _ModelWithNaNTerm(prism_model)
    _forbid_compiler(monkeypatch)
    with pytest.raises(CG.CacheError) as info:
        CG.model_functions(model, names=["energy", "broken"], derivatives={}, cache=tmp_path, progress=False)
    msg = str(info.value)
    for words in ("broken", "non-finite", "output 's'", "probe point", "defect of the model"):
        assert words in msg, msg
    assert _children(tmp_path / C._LAYOUT) == []  # nothing left behind


def test_library_that_returns_nan_fails_the_probe(prism_model):
    """A compiled Function giving NaN where the interpreted one is finite is untrusted, in process and in the
    probe process alike."""
    (case,) = P.cases(prism_model, ["energy"], {}, derivatives=False)
    ref = prism_model["energy"]
    ins = ref.sx_in()
    outs = ref.call(ins)
    outs[0] = outs[0] * ca.sqrt(-1.0 - ca.sumsqr(ins[0]))  # NaN in the first output
    poisoned = ca.Function("energy", ins, outs, ref.name_in(), ref.name_out())
    with pytest.raises(P.Untrusted, match="non-finite"):
        P.in_process({"energy": poisoned}, [case])
    P.in_process({"energy": ref}, [case])  # the model itself passes


# ------------------------------------------------------------------------------------------ read-only caches
@pytest.mark.parametrize("layout", ["root read-only", "parent read-only"])
def test_read_only_cache_builds_privately_with_one_warning(prism_model, tmp_path, layout):
    """Today: PermissionError.  Now: one CacheWarning saying why, and a private build that works."""
    if layout == "root read-only":
        cache = tmp_path / "cache"
        (cache / C._LAYOUT).mkdir(parents=True)
        locked = cache
    else:
        locked = tmp_path / "ro"
        locked.mkdir()
        cache = locked / "cache"
    private = CG.STATS["private_builds"]
    with _read_only(locked), pytest.warns(CG.CacheWarning) as rec:
        fns = CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=cache, progress=False)
    assert len(rec) == 1, [str(w.message) for w in rec]
    msg = str(rec[0].message)
    assert str(cache / C._LAYOUT) in msg and "private copy" in msg
    assert re.search(r"not writable|cannot be created", msg) and re.search(r"Permission denied|not permitted", msg)
    assert rec[0].filename == __file__  # attributed to the caller, not to the package
    assert fns["energy"].is_a("External")
    _agrees_with_interpreted(prism_model, fns)
    assert CG.STATS["private_builds"] == private + 1
    assert _children(cache / C._LAYOUT) == []
    assert C._PRIVATE and C._PRIVATE[-1].is_dir()  # removed when this process exits


def _garble(entry: Path):
    man = json.loads((entry / "manifest.json").read_text())
    lib = entry / man["library"]
    data = bytearray(lib.read_bytes())
    data[len(data) // 2:len(data) // 2 + 64] = b"\xff" * 64
    lib.write_bytes(bytes(data))


def _entry_of(model, cache) -> Path:
    return C.cache_root(cache) / CG.cache_key(model, NAMES, derivatives=DER)[:32]


def test_corrupt_entry_in_a_read_only_cache(prism_model, energy_cache, tmp_path):
    """Today: a traceback while moving the entry aside.  Now: one warning and a private build."""
    _copy_entry(energy_cache, tmp_path)
    entry = _entry_of(prism_model, tmp_path)
    _garble(entry)
    with _read_only(tmp_path), pytest.warns(CG.CacheWarning) as rec:
        fns = CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=tmp_path, progress=False)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert entry.name in msg and "unusable" in msg and "SHA-256" in msg and "cannot be moved aside" in msg
    _agrees_with_interpreted(prism_model, fns)
    assert entry.is_dir()  # untouched


@pytest.mark.parametrize("probed", [True, False])
def test_read_only_cache_hit_writes_nothing(prism_model, energy_cache, tmp_path, monkeypatch, probed):
    """A valid entry in a read-only cache is a hit; one never probed in a child process is probed there on
    every load (its result cannot be recorded), still without a warning."""
    _copy_entry(energy_cache, tmp_path)
    entry = _entry_of(prism_model, tmp_path)
    if not probed:
        (entry / "probed.json").unlink()
    _forbid_compiler(monkeypatch)
    before = dict(CG.STATS)
    with _read_only(tmp_path), warnings.catch_warnings():
        warnings.simplefilter("error", CG.CacheWarning)
        for _ in range(2):
            fns = CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=tmp_path, progress=False)
    _agrees_with_interpreted(prism_model, fns)
    assert CG.STATS["hits"] == before["hits"] + 2
    assert CG.STATS["child_probes"] == before["child_probes"] + (0 if probed else 2)
    assert (entry / "probed.json").exists() == probed


# ------------------------------------------------------------------------------------------ stray files
@pytest.mark.parametrize("stray", ["file", "dangling symlink", "empty directory"])
def test_stray_item_where_an_entry_should_be(prism_model, tmp_path, stray):
    """Today a plain file there is renamed to trash-* and left for good.  Now it is removed and rebuilt."""
    entry = _entry_of(prism_model, tmp_path)
    entry.parent.mkdir(parents=True)
    if stray == "file":
        entry.write_text("not a cache entry")
    elif stray == "dangling symlink":
        entry.symlink_to(tmp_path / "nowhere")
    else:
        entry.mkdir()
    rebuilds = CG.STATS["rebuilds"]
    fns = CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=tmp_path, progress=False)
    _agrees_with_interpreted(prism_model, fns)
    assert CG.STATS["rebuilds"] == rebuilds + 1
    assert _children(entry.parent) == [entry.name] and entry.is_dir() and not entry.is_symlink()


# ------------------------------------------------------------------------------------------ probe process
def test_entry_is_probed_in_a_child_process_once(prism_model, energy_cache, tmp_path):
    """An entry whose library no probe process has vouched for (older entries, a replaced library) is
    probed once in a child process, recorded in probed.json, and then loaded without one."""
    _copy_entry(energy_cache, tmp_path)
    entry = _entry_of(prism_model, tmp_path)
    man = CG.cache_entry(prism_model, NAMES, cache=tmp_path, derivatives=DER)
    assert man["probed"] is True
    (entry / "probed.json").unlink()
    n = CG.STATS["child_probes"]
    CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=tmp_path, progress=False)
    assert CG.STATS["child_probes"] == n + 1
    assert json.loads((entry / "probed.json").read_text())["library_sha256"] == man["library_sha256"]
    CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=tmp_path, progress=False)
    assert CG.STATS["child_probes"] == n + 1


_CRASH = {"evaluation": ("int energy(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
                         "int mem){", "*(volatile int*)0 = 0;"),
          "load": ("casadi_int energy_n_in(void) {", "*(volatile int*)0 = 0;"),
          "hang": ("int energy(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
                   "int mem){", "for (volatile int k = 0; ; k++) {}")}

_SCENARIO = textwrap.dedent("""
    import json, sys, warnings
    import numpy as np
    import el_tensegrity as et, el_tensegrity.codegen as CG
    from el_tensegrity.codegen import probe
    probe.CHILD_TIMEOUT_S = 5.0
    m = et.build_model(et.prism(), "jointed")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        fns = CG.model_functions(m, names=["energy"], derivatives={}, cache=sys.argv[1], progress=False)
    pv = m.parameters(et.preset("optimal"))
    q, v = m.reference_configuration(pv), np.linspace(-1, 1, m.nq)
    pairs = zip(fns["energy"](q, v, pv), m["energy"](q, v, pv))
    ok = all(np.allclose(a.full(), b.full(), rtol=1e-10) for a, b in pairs)
    print(json.dumps({"stats": CG.STATS, "ok": bool(ok),
                      "warnings": [str(w.message) for w in rec if issubclass(w.category, CG.CacheWarning)]}))
""")


def _run_scenario(cache: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", _SCENARIO, str(cache)], capture_output=True, text=True,
                         timeout=300, cwd=REPO)
    assert out.returncode == 0, f"exit {out.returncode}: {out.stderr[-3000:]}"
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("where", ["evaluation", pytest.param("load", marks=pytest.mark.slow),
                                   pytest.param("hang", marks=pytest.mark.slow)])
def test_library_that_crashes_is_quarantined_not_loaded(prism_model, energy_cache, tmp_path, where):
    """A library replaced by one that dereferences NULL (or never returns), with the manifest's SHA-256
    rewritten to match: today every later run segfaults until ``cache clear``.  Now the probe process dies
    instead, the entry is quarantined with one warning and rebuilt, and the next run is a plain hit."""
    _copy_entry(energy_cache, tmp_path)
    entry = _entry_of(prism_model, tmp_path)
    man = json.loads((entry / "manifest.json").read_text())
    (source,) = [c for c in man["sources"]]
    anchor, poison = _CRASH[where]
    text = (entry / source).read_text()
    assert anchor in text
    crash_c = tmp_path / "crash.c"
    crash_c.write_text(text.replace(anchor, anchor + "\n  " + poison, 1))
    crash_so = entry / "el_crash.so"
    subprocess.run(["gcc", "-O0", "-fPIC", "-shared", str(crash_c), "-o", str(crash_so), "-lm"], check=True)
    man["library"], man["library_sha256"] = crash_so.name, K.sha256_file(crash_so)
    (entry / "manifest.json").write_text(json.dumps(man))

    first = _run_scenario(tmp_path)
    assert first["ok"], first
    assert first["stats"]["quarantined"] == 1 and first["stats"]["compiles"] > 0
    (msg,) = first["warnings"]
    assert "crashed its probe process" in msg and "quarantine-" in msg
    assert ("did not finish within 5 s" if where == "hang" else "SIGSEGV") in msg
    (kept,) = [p for p in (tmp_path / C._LAYOUT).iterdir() if p.name.startswith("quarantine-")]
    assert (kept / crash_so.name).is_file() and "probe process" in (kept / "QUARANTINED.txt").read_text()
    if where == "evaluation":
        again = _run_scenario(tmp_path)
        assert again["ok"] and again["warnings"] == []
        assert again["stats"]["compiles"] == 0 and again["stats"]["child_probes"] == 0
        assert again["stats"]["hits"] == 1


# ------------------------------------------------------------------------------------------ killed builds
_SLOW_CC = """#!/bin/sh
# gcc, but every compile first waits in a child process (standing in for cc1, a grandchild of Python)
if [ "$1" = "--version" ]; then exec gcc --version; fi
sleep 300
exec gcc "$@"
"""

_BUILD = textwrap.dedent("""
    import sys
    import el_tensegrity as et
    from el_tensegrity.codegen import model_functions
    m = et.build_model(et.prism(), "jointed")
    model_functions(m, names=["energy"], derivatives={}, cache=sys.argv[1], progress=True)
    print("finished")
""")


def _processes_in(directory: Path) -> list[tuple[int, str]]:
    """Processes whose working directory is in ``directory`` (the compiler runs in the build directory)."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cwd = os.readlink(d / "cwd")
                comm = (d / "comm").read_text().strip()
            except OSError:
                continue
            if cwd.startswith(str(directory)):
                found.append((int(d.name), comm))
    return found


@pytest.mark.skipif(not Path("/proc/self/cwd").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_killed_build_leaves_no_compiler_and_no_build_directory(prism_model, tmp_path, sig):
    """Today ``kill -9`` or Ctrl-C during a compile leaves the compiler running and the tmp-* directory.
    Now the compiler's process group dies with the build; Ctrl-C and SIGTERM remove the directory at once,
    and a directory left by ``kill -9`` goes at the next build (its owner is dead)."""
    cc = tmp_path / "slowcc"
    cc.write_text(_SLOW_CC)
    cc.chmod(0o755)
    cache = tmp_path / "cache"
    root = cache / C._LAYOUT
    env = dict(os.environ, CC=str(cc), PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-c", _BUILD, str(cache)], env=env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not any(c == "sleep" for _, c in _processes_in(root)):
            assert proc.poll() is None, proc.communicate()
            assert time.time() < deadline, "the compiler never started"
            time.sleep(0.05)
        (tmp,) = [p for p in root.iterdir() if p.name.startswith("tmp-")]
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -sig, (proc.returncode, err[-2000:])
    assert "finished" not in out
    deadline = time.time() + 15
    while _processes_in(root) and time.time() < deadline:
        time.sleep(0.1)
    assert _processes_in(root) == [], "compiler processes outlived the build"
    if sig == signal.SIGKILL:
        assert tmp.is_dir()  # nobody could clean up; its owner file names a dead process ...
        fns = CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=cache, progress=False)
        _agrees_with_interpreted(prism_model, fns)  # ... so the next build removes it
        assert _children(root) == [_entry_of(prism_model, cache).name]
    else:
        assert "FAILED after" in err
        assert _children(root) == []  # no build directory, no lock file


# ------------------------------------------------------------------------------------------ clearing
def test_clear_cache_removes_leftovers_and_keeps_builds_in_progress(prism_model, energy_cache, tmp_path):
    _copy_entry(energy_cache, tmp_path)
    root = tmp_path / C._LAYOUT
    (root / ("f" * 32)).write_text("a stray file")
    (root / "quarantine-0123456789ab-00000000").mkdir()
    (root / "lock-free").write_text("")
    live = C._new_workdir(root, "tmp-0123456789ab-")
    held = root / "lock-held"
    fd = os.open(held, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        assert CG.clear_cache(tmp_path) == 3
        assert _children(root) == sorted([live.name, held.name])
    finally:
        os.close(fd)


def test_clear_read_only_cache_says_what_it_could_not_remove(prism_model, energy_cache, tmp_path, capsys, monkeypatch):
    from el_tensegrity.cli import main

    _copy_entry(energy_cache, tmp_path)
    entry = _entry_of(prism_model, tmp_path)
    with _read_only(tmp_path):
        with pytest.raises(CG.CacheError, match=f"could not remove 1 item from .*{entry.name}"):
            CG.clear_cache(tmp_path)
        monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
        assert main(["cache", "clear"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "could not remove" in err and entry.name in err
    assert entry.is_dir()


def test_private_builds_of_dead_processes_are_removed(prism_model, tmp_path, monkeypatch):
    """Private builds (``cache=False``, or a read-only cache) live in the temporary directory until their
    process exits; one left by a killed process goes at the next private build; nothing else there is
    touched."""
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmpdir))
    dead, live = tmpdir / f"{C._PRIVATE_PREFIX}dead", tmpdir / f"{C._PRIVATE_PREFIX}live"
    for d, pid in ((dead, _dead_pid()), (live, os.getpid())):
        d.mkdir()
        (d / "owner.json").write_text(json.dumps({"pid": pid, "host": socket.gethostname()}))
    unrelated = [tmpdir / "trash-of-another-program", tmpdir / "el_tensegrity-notes.txt"]
    unrelated[0].mkdir()
    unrelated[1].write_text("x")
    fns = CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=False, progress=False)
    _agrees_with_interpreted(prism_model, fns)
    assert not dead.exists() and live.exists() and all(p.exists() for p in unrelated)
    assert C._PRIVATE[-1].parent == tmpdir and C._PRIVATE[-1].is_dir()


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_no_writable_directory_at_all_gives_the_interpreted_functions(prism_model, tmp_path, monkeypatch):
    locked = tmp_path / "ro"
    (locked / "cache" / C._LAYOUT).mkdir(parents=True)
    (locked / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(locked / "tmp"))
    _forbid_compiler(monkeypatch)
    with _read_only(locked), pytest.warns(CG.CacheWarning) as rec:
        fns = CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=locked / "cache", progress=False)
    assert [("private copy" in str(w.message), "interpreted" in str(w.message)) for w in rec] == \
        [(True, False), (False, True)]
    assert fns["energy"] is prism_model["energy"]


# ------------------------------------------------------------------------------------------ the build lock
def test_second_builder_waits_for_the_lock_and_loads_the_entry(prism_model, energy_cache, tmp_path, monkeypatch,
                                                               capfd):
    """While another process holds the key's build lock, a caller waits (and says so), then loads the entry
    that process published instead of compiling it again."""
    key = CG.cache_key(prism_model, NAMES, derivatives=DER)
    root = tmp_path / C._LAYOUT
    root.mkdir()
    lock = root / f"lock-{key[:32]}"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # "the other process" is building
    _forbid_compiler(monkeypatch)
    waits = CG.STATS["lock_waits"]
    result = {}

    def caller():
        try:
            result["fns"] = CG.model_functions(prism_model, names=NAMES, derivatives=DER, cache=tmp_path)
        except BaseException as exc:  # noqa: BLE001 - reported below
            result["error"] = exc

    thread = threading.Thread(target=caller)
    thread.start()
    deadline = time.time() + 60
    while CG.STATS["lock_waits"] == waits and time.time() < deadline:
        time.sleep(0.05)
    assert thread.is_alive() and CG.STATS["lock_waits"] == waits + 1
    _copy_entry(energy_cache, tmp_path)  # the other process publishes its entry ...
    os.unlink(lock)  # ... removes its lock file and releases the lock
    os.close(fd)
    thread.join(timeout=60)
    assert "error" not in result, result
    _agrees_with_interpreted(prism_model, result["fns"])
    assert "waiting for another process compiling energy of the jointed prism-3bar model" in capfd.readouterr().err
    assert _children(root) == [key[:32]]


def test_cache_info_says_what_each_item_is(tmp_path, monkeypatch, capsys):
    from el_tensegrity.cli import main

    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
    root = C.cache_root()
    for name in ("0" * 32, "quarantine-0123456789ab-1", "tmp-0123456789ab-2"):
        (root / name).mkdir(parents=True)
    (root / f"lock-{'0' * 32}").write_text("")
    assert main(["cache"]) == 0
    lines = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines()[1:-1]}
    assert "(" not in lines["0" * 32]
    assert "quarantined" in lines["quarantine-0123456789ab-1"] and "in progress" in lines["tmp-0123456789ab-2"]
    assert "build lock" in lines[f"lock-{'0' * 32}"]
