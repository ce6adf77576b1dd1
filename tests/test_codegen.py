"""Compiled model functions and their content-hash cache (el_tensegrity.codegen): agreement with the
interpreted Functions, the key, hits, corruption, concurrency.  The failure modes (read-only caches, crashing
libraries, killed builds) are in test_codegen_failures.py.

Every test uses its own cache directory (EL_TENSEGRITY_CACHE monkeypatched or ``cache=`` given), so no
test reads or pollutes the user cache.  The real compiles use the 3-bar prism (bars), which compiles in
seconds; the full icosahedron build is in the slow tests.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import el_tensegrity as et
import el_tensegrity.codegen as CG
from el_tensegrity.codegen import build as B
from el_tensegrity.codegen import cache as C
from el_tensegrity.codegen import key as K

NAMES = ["ode", "dynamics", "energy"]
TOL = 1e-10


def _close(a, b, tol=TOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    scale = max(1.0, float(np.max(np.abs(b), initial=0.0)))
    err = float(np.max(np.abs(a - b))) if a.size else 0.0
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    assert err <= tol * scale, f"max |Δ| = {err:.3g} > {tol:g} × {scale:.3g}"


def _states(model, pv, n, seed):
    """Random states around the reference configuration of the optimal preset (1 cm node noise, 0.5 m/s
    velocities); ``pv`` may be a perturbed parameter vector that the functions are then evaluated with."""
    rng = np.random.default_rng(seed)
    q0 = model.reference_configuration(model.parameters(et.preset("optimal")))
    for _ in range(n):
        q = q0 + rng.normal(scale=0.01, size=q0.size)
        v = rng.normal(scale=0.5, size=model.nq)
        u = rng.normal(scale=2.0, size=model.nu)
        yield q, v, u


def _perturbed_params(model, seed):
    """The optimal preset with every runtime parameter scaled by a random factor in [0.9, 1.1]."""
    rng = np.random.default_rng(seed)
    pv = model.parameters(et.preset("optimal"))
    return pv * rng.uniform(0.9, 1.1, pv.size)


def _count_compiles(monkeypatch):
    calls = []
    real = B._run_compiler

    def counting(cmd, cwd):
        calls.append(cmd)
        return real(cmd, cwd)

    monkeypatch.setattr(B, "_run_compiler", counting)
    return calls


def _forbid_compiler(monkeypatch):
    def boom(cmd, cwd):
        raise AssertionError(f"compiler called on what should be a cache hit: {cmd}")

    monkeypatch.setattr(B, "_run_compiler", boom)


@pytest.fixture(scope="module")
def prism_model():
    return et.build_model(et.prism(), "jointed")


@pytest.fixture(scope="module")
def prism_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def energy_cache(prism_model, tmp_path_factory):
    """A cache holding the prism's ``energy`` library, built once; tests damage copies of it."""
    cache = tmp_path_factory.mktemp("energy_cache")
    CG.model_functions(prism_model, names=["energy"], derivatives={}, cache=cache, progress=False)
    return cache


@pytest.fixture(scope="module")
def prism_compiled(prism_model, prism_cache):
    """One real compile (ode with jac/fwd/adj, dynamics, energy) shared by the agreement tests."""
    return CG.model_functions(prism_model, "compiled", names=NAMES, cache=prism_cache, progress=False)


# ------------------------------------------------------------------------------------------ cache_dir
def test_cache_dir_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path / "mine"))
    assert CG.cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("EL_TENSEGRITY_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert CG.cache_dir() == tmp_path / "xdg" / "el_tensegrity"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert CG.cache_dir() == tmp_path / "home" / ".cache" / "el_tensegrity"


# ------------------------------------------------------------------------------------------ input checks
def test_interpreted_mode_returns_the_model_functions(prism_model):
    fns = CG.model_functions(prism_model, "interpreted")
    assert set(fns) == set(prism_model.functions)
    assert all(fns[n] is prism_model.functions[n] for n in fns)
    sub = CG.model_functions(prism_model, "interpreted", names=["ode"])
    assert list(sub) == ["ode"] and sub["ode"] is prism_model["ode"]


@pytest.mark.parametrize("kw, words", [
    ({"mode": "fast"}, ["mode", "'fast'", "compiled", "interpreted"]),
    ({"names": ["ode", "nope"]}, ["names", "nope", "ode"]),
    ({"names": []}, ["names"]),
    ({"flags": ("-O2", "-ffast-math")}, ["flags", "-ffast-math"]),
    ({"flags": ("O2",)}, ["flags", "O2"]),
    ({"jobs": 0}, ["jobs", "0", ">= 1"]),
    ({"derivatives": {"ode": ("hessian",)}}, ["derivatives", "hessian", "jac"]),
])
def test_bad_arguments_are_refused_with_a_clear_message(prism_model, tmp_path, kw, words):
    kw.setdefault("cache", tmp_path)
    with pytest.raises(ValueError) as info:
        CG.model_functions(prism_model, **kw)
    for w in words:
        assert w in str(info.value)
    assert not (tmp_path / C._LAYOUT).exists() or not any((tmp_path / C._LAYOUT).iterdir())


def test_bad_cache_argument(prism_model):
    with pytest.raises(TypeError, match="cache"):
        CG.model_functions(prism_model, names=["energy"], cache=3)


def test_missing_compiler_is_reported(prism_model, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-el-tensegrity")
    with pytest.raises(CG.CacheError, match="no-such-compiler-el-tensegrity"):
        CG.model_functions(prism_model, names=["energy"], cache=tmp_path, progress=False)


# ------------------------------------------------------------------------------------------ agreement
def test_compiled_functions_have_the_same_signature(prism_model, prism_compiled):
    for n in NAMES:
        ext, ref = prism_compiled[n], prism_model[n]
        assert ext.is_a("External") and not ref.is_a("External")
        assert ext.name() == ref.name()
        assert ext.name_in() == ref.name_in() and ext.name_out() == ref.name_out()
        for i in range(ref.n_in()):
            assert ext.sparsity_in(i) == ref.sparsity_in(i)
        for i in range(ref.n_out()):
            assert ext.sparsity_out(i) == ref.sparsity_out(i)


def test_compiled_interpreted_and_deserialized_agree(prism_model, prism_compiled, tmp_path):
    interp = CG.model_functions(prism_model, "interpreted", names=NAMES)
    saved = CG.save_functions(interp, tmp_path / "fns")
    assert sorted(p.name for p in saved) == sorted(f"{n}.casadi" for n in NAMES)
    assert not list((tmp_path / "fns").glob(".*.tmp"))  # no temp files left behind
    loaded = CG.load_functions(tmp_path / "fns")
    assert sorted(loaded) == sorted(NAMES)
    pv = _perturbed_params(prism_model, 1)
    variants = {"compiled": prism_compiled, "deserialized": loaded}
    for q, v, u in _states(prism_model, pv, 5, seed=2):
        x = np.r_[q, v]
        want = {"ode": [interp["ode"](x, u, pv)],
                "dynamics": interp["dynamics"](q, v, u, pv),
                "energy": interp["energy"](q, v, pv)}
        assert abs(float(want["energy"][-1])) > 0  # a non-trivial state
        for label, fns in variants.items():
            got = {"ode": [fns["ode"](x, u, pv)],
                   "dynamics": fns["dynamics"](q, v, u, pv),
                   "energy": fns["energy"](q, v, pv)}
            for n in NAMES:
                for g, w in zip(got[n], want[n]):
                    _close(g.full(), w.full())


def test_ode_jacobian_is_the_compiled_one_and_agrees(prism_model, prism_compiled):
    fi, fc = prism_model["ode"], prism_compiled["ode"]
    Ji, Jc = fi.jacobian(), fc.jacobian()
    assert Jc.is_a("External") and Jc.name() == "jac_ode"  # loaded from the library, not finite differences
    pv = _perturbed_params(prism_model, 3)
    for q, v, u in _states(prism_model, pv, 3, seed=4):
        x = np.r_[q, v]
        xd = fi(x, u, pv)
        for g, w in zip(Jc(x, u, pv, xd), Ji(x, u, pv, xd)):
            _close(g.full(), w.full())
        # independent oracle: central finite differences of the compiled RHS
        h = 1e-6
        Jx = Jc(x, u, pv, xd)[0].full()
        rng = np.random.default_rng(5)
        for k in rng.choice(prism_model.nx, 6, replace=False):
            e = np.zeros(prism_model.nx)
            e[k] = h
            fd = (fc(x + e, u, pv).full() - fc(x - e, u, pv).full()).ravel() / (2 * h)
            assert np.allclose(fd, Jx[:, k], rtol=1e-5, atol=1e-5 * max(1.0, np.max(np.abs(Jx))))


def test_directional_derivatives_are_compiled_and_agree(prism_model, prism_compiled):
    fi, fc = prism_model["ode"], prism_compiled["ode"]
    pv = _perturbed_params(prism_model, 6)
    rng = np.random.default_rng(7)
    q, v, u = next(_states(prism_model, pv, 1, seed=8))
    x = np.r_[q, v]
    xd = fi(x, u, pv)
    F1c, F1i = fc.forward(1), fi.forward(1)
    A1c, A1i = fc.reverse(1), fi.reverse(1)
    assert F1c.is_a("External") and A1c.is_a("External")
    seeds = [rng.normal(size=prism_model.nx), np.zeros(prism_model.nu), rng.normal(size=pv.size)]
    args = [x, u, pv, xd, *seeds]
    for g, w in zip(F1c.call(args), F1i.call(args)):
        _close(g.full(), w.full())
    aseed = rng.normal(size=prism_model.nx)
    for g, w in zip(A1c(x, u, pv, xd, aseed), A1i(x, u, pv, xd, aseed)):
        _close(g.full(), w.full())


def test_compiled_ode_inside_idas_uses_the_compiled_jacobian(prism_model, prism_compiled):
    """The external ode called on MX symbols drives IDAS; its Newton matrix comes from jac_ode, and the
    trajectory equals the interpreted one."""
    m = prism_model
    pv = m.parameters(et.preset("optimal"))
    q, v = m.project(m.reference_configuration(pv) * 1.01, np.zeros(m.nq), pv)
    x0 = np.r_[q, v]
    out = {}
    for label, ode in (("compiled", prism_compiled["ode"]), ("interpreted", m["ode"])):
        X = ca.MX.sym("x", m.nx)
        P = ca.MX.sym("p", m.layout.size + m.nu)
        rhs = ode(X, P[m.layout.size:], P[:m.layout.size])
        F = ca.integrator("F", "idas", {"x": X, "p": P, "ode": rhs}, 0.0, np.linspace(0.02, 0.2, 10),
                          {"abstol": 1e-10, "reltol": 1e-9})
        if label == "compiled":
            jacF = F.get_function("jacF")
            assert [jacF.get_function(n).name() for n in jacF.get_function()] == ["jac_ode"]
        out[label] = F(x0=x0, p=np.r_[pv, np.zeros(m.nu)])["xf"].full()
    assert np.max(np.abs(out["compiled"] - x0[:, None])) > 1e-4  # it moved
    _close(out["compiled"], out["interpreted"], tol=1e-9)


def test_adjoint_gradient_through_idas_with_the_compiled_ode(prism_model, prism_compiled):
    """Reverse mode through IDAS (what single-shooting optimal control uses) works with the external ode
    (its adj1_ode) and gives the interpreted model's gradient."""
    m = prism_model
    pv = m.parameters(et.preset("optimal"))
    q, v = m.project(m.reference_configuration(pv) * 1.01, np.zeros(m.nq), pv)
    x0, p0 = np.r_[q, v], np.r_[pv, np.zeros(m.nu)]
    res = {}
    for label, ode in (("compiled", prism_compiled["ode"]), ("interpreted", m["ode"])):
        X = ca.MX.sym("x", m.nx)
        P = ca.MX.sym("p", m.layout.size + m.nu)
        F = ca.integrator("F", "idas", {"x": X, "p": P, "ode": ode(X, P[m.layout.size:], P[:m.layout.size])},
                          0.0, [0.1], {"reltol": 1e-10, "abstol": 1e-12})
        J = ca.sumsqr(F(x0=X, p=P)["xf"][:m.nq])
        G = ca.Function("G", [X, P], [J, ca.gradient(J, X), ca.gradient(J, P)])
        res[label] = [r.full() for r in G(x0, p0)]
    for g, w in zip(res["compiled"], res["interpreted"]):
        assert np.linalg.norm(w) > 0
        assert np.linalg.norm(g - w) <= 1e-6 * np.linalg.norm(w)


def test_without_steering_casadi_would_build_the_newton_matrix_from_fwd1(prism_model, prism_cache,
                                                                         prism_compiled):
    """Guards the reason for the ad_weight option: the same library loaded plainly makes IDAS's jacF call
    fwd1_ode per direction.  If a CasADi upgrade changes this, revisit _external_options."""
    m = prism_model
    entry = CG.cache_entry(m, NAMES, cache=prism_cache)
    plain = ca.external("ode", str(Path(entry["path"]) / entry["library"]))
    X = ca.MX.sym("x", m.nx)
    P = ca.MX.sym("p", m.layout.size + m.nu)
    F = ca.integrator("F", "idas", {"x": X, "p": P, "ode": plain(X, P[m.layout.size:], P[:m.layout.size])},
                      0.0, [0.1])
    jacF = F.get_function("jacF")
    assert [jacF.get_function(n).name() for n in jacF.get_function()] == ["fwd1_ode"]
    assert prism_compiled["ode"].forward(1).is_a("External")  # steering keeps fwd1 for few directions


# ------------------------------------------------------------------------------------------ cache
def test_second_build_is_a_cache_hit(prism_model, prism_cache, prism_compiled, monkeypatch):
    _forbid_compiler(monkeypatch)
    before = dict(CG.STATS)
    again = CG.model_functions(et.build_model(et.prism(), "jointed"), names=NAMES, cache=prism_cache,
                              progress=False)
    assert CG.STATS["hits"] == before["hits"] + 1
    assert CG.STATS["child_probes"] == before["child_probes"]  # probed once, right after the build
    pv = _perturbed_params(prism_model, 9)
    q, v, u = next(_states(prism_model, pv, 1, seed=10))
    _close(again["ode"](np.r_[q, v], u, pv).full(), prism_model["ode"](np.r_[q, v], u, pv).full())
    entries = [p for p in (prism_cache / C._LAYOUT).iterdir()]
    assert len(entries) == 1 and not entries[0].name.startswith(("tmp-", "trash-"))
    man = json.loads((entries[0] / "manifest.json").read_text())
    assert man["key"] == CG.cache_key(prism_model, NAMES)
    assert entries[0].name == man["key"][:32]


def test_parameter_change_does_not_rebuild(prism_model, prism_cache, prism_compiled, monkeypatch):
    _forbid_compiler(monkeypatch)
    key = CG.cache_key(prism_model, NAMES)
    for seed in (11, 12):
        pv = _perturbed_params(prism_model, seed)
        fns = CG.model_functions(prism_model, names=NAMES, cache=prism_cache, progress=False)
        q, v, u = next(_states(prism_model, pv, 1, seed=seed))
        _close(fns["ode"](np.r_[q, v], u, pv).full(), prism_model["ode"](np.r_[q, v], u, pv).full())
    assert CG.cache_key(prism_model, NAMES) == key


def test_different_models_get_different_keys():
    ico = et.icosahedron()
    models = {
        "jointed": et.build_model(ico, "jointed"),
        "lumped": et.build_model(ico, "lumped"),
        "jointed+ground": et.build_model(ico, "jointed", ground=True),
        "jointed smooth": et.build_model(ico, "jointed", cable_law="smooth"),
        "prism": et.build_model(et.prism(), "jointed"),
    }
    keys = {label: CG.cache_key(m, ["ode"]) for label, m in models.items()}
    assert len(set(keys.values())) == len(keys), keys
    # the key is a content hash: rebuilding the same model gives the same key ...
    assert CG.cache_key(et.build_model(ico, "jointed"), ["ode"]) == keys["jointed"]
    # ... and the function set, derivatives and flags are part of it
    m = models["jointed"]
    assert CG.cache_key(m, ["ode", "energy"]) != keys["jointed"]
    assert CG.cache_key(m, ["ode"], derivatives={}) != keys["jointed"]
    assert CG.cache_key(m, ["ode"], flags=("-O2",)) != keys["jointed"]


def _entry(cache: Path) -> Path:
    (entry,) = [p for p in (cache / C._LAYOUT).iterdir() if len(p.name) == 32]
    return entry


def _garble_library(entry: Path):
    man = json.loads((entry / "manifest.json").read_text())
    lib = entry / man["library"]
    data = bytearray(lib.read_bytes())
    data[len(data) // 2:len(data) // 2 + 64] = b"\xff" * 64
    tmp = lib.with_suffix(".garbled")
    tmp.write_bytes(bytes(data))
    os.replace(tmp, lib)  # a new inode: a copy mapped by this process stays intact


def _truncate_library(entry: Path):
    man = json.loads((entry / "manifest.json").read_text())
    lib = entry / man["library"]
    tmp = lib.with_suffix(".trunc")
    tmp.write_bytes(lib.read_bytes()[:1000])
    os.replace(tmp, lib)


def _garble_manifest(entry: Path):
    (entry / "manifest.json").write_text('{"key": "not json')


def _wrong_key_manifest(entry: Path):
    man = json.loads((entry / "manifest.json").read_text())
    man["key"] = "0" * 64
    (entry / "manifest.json").write_text(json.dumps(man))


def _delete_library(entry: Path):
    man = json.loads((entry / "manifest.json").read_text())
    (entry / man["library"]).unlink()


@pytest.mark.parametrize("damage", [_garble_library, _truncate_library, _garble_manifest, _wrong_key_manifest,
                                    _delete_library])
def test_corrupt_cache_entry_is_detected_and_rebuilt(prism_model, energy_cache, tmp_path, monkeypatch, damage):
    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
    names = ["energy"]
    shutil.copytree(energy_cache / C._LAYOUT, tmp_path / C._LAYOUT)
    entry = _entry(tmp_path)
    damage(entry)
    calls = _count_compiles(monkeypatch)
    rebuilds = CG.STATS["rebuilds"]
    fns = CG.model_functions(prism_model, names=names, derivatives={}, progress=False)
    assert calls, "the damaged entry was not rebuilt"
    assert CG.STATS["rebuilds"] == rebuilds + 1
    pv = _perturbed_params(prism_model, 13)
    for q, v, _ in _states(prism_model, pv, 2, seed=14):
        for g, w in zip(fns["energy"](q, v, pv), prism_model["energy"](q, v, pv)):
            _close(g.full(), w.full())
    # the repaired entry is trusted again: the next call is a hit
    _forbid_compiler(monkeypatch)
    CG.model_functions(prism_model, names=names, derivatives={}, progress=False)
    assert [p.name for p in (tmp_path / C._LAYOUT).iterdir()] == [_entry(tmp_path).name]


def test_library_that_computes_something_else_is_rejected(prism_model, energy_cache, tmp_path, monkeypatch):
    """A library whose SHA-256 matches its manifest but whose numbers are wrong fails the probe check."""
    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
    shutil.copytree(energy_cache / C._LAYOUT, tmp_path / C._LAYOUT)
    entry = _entry(tmp_path)
    man = json.loads((entry / "manifest.json").read_text())
    # the same function names and signature from a different robot (the prism's bars paired with other
    # nodes: another kinetic energy), smuggled into the entry with a consistent checksum
    t = et.prism()
    swapped = et.Topology(nodes=t.nodes, cables=t.cables, bars=tuple((k, 3 + (k + 2) % 3) for k in range(3)),
                          name=t.name)
    other = et.build_model(swapped, "jointed")
    assert other["energy"].name_in() == prism_model["energy"].name_in()
    wrong_cache = tmp_path / "other"
    CG.model_functions(other, names=["energy"], derivatives={}, cache=wrong_cache, progress=False)
    wrong_entry = _entry(wrong_cache)
    wman = json.loads((wrong_entry / "manifest.json").read_text())
    new_lib = entry / ("x" + man["library"])
    new_lib.write_bytes((wrong_entry / wman["library"]).read_bytes())
    man["library"] = new_lib.name
    man["library_sha256"] = K.sha256_file(new_lib)
    (entry / "manifest.json").write_text(json.dumps(man))
    calls = _count_compiles(monkeypatch)
    fns = CG.model_functions(prism_model, names=["energy"], derivatives={}, progress=False)
    assert calls, "a library with wrong numbers was accepted"
    pv = prism_model.parameters(et.preset("optimal"))
    q, v, _ = next(_states(prism_model, pv, 1, seed=15))
    for g, w in zip(fns["energy"](q, v, pv), prism_model["energy"](q, v, pv)):
        _close(g.full(), w.full())


def _worker(cache, queue, barrier):
    import el_tensegrity as et_
    import el_tensegrity.codegen as CG_

    m = et_.build_model(et_.prism(), "jointed")
    try:
        barrier.wait(timeout=120)  # both processes ask for the library at the same moment
        fns = CG_.model_functions(m, names=["energy", "com"], derivatives={}, cache=cache, progress=False)
        pv = m.parameters(et_.preset("optimal"))
        q = m.reference_configuration(pv)
        v = np.linspace(-1, 1, m.nq)
        queue.put(("ok", [np.asarray(r.full()).tolist() for r in fns["energy"](q, v, pv)], dict(CG_.STATS)))
    except BaseException as exc:  # report instead of dying silently
        queue.put(("error", repr(exc), None))


def test_two_processes_building_at_once_compile_once(prism_model, tmp_path):
    """Two processes asking for the same library at once: the build lock makes the second one wait and load
    the first one's entry (without the lock both compile and one loses the publish race)."""
    ctx = mp.get_context("spawn")
    queue, barrier = ctx.Queue(), ctx.Barrier(2)
    procs = [ctx.Process(target=_worker, args=(str(tmp_path), queue, barrier)) for _ in range(2)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=300) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    assert all(r[0] == "ok" for r in results), results
    assert results[0][1] == results[1][1]
    pv = prism_model.parameters(et.preset("optimal"))
    want = prism_model["energy"](prism_model.reference_configuration(pv), np.linspace(-1, 1, prism_model.nq), pv)
    for g, w in zip(results[0][1], want):
        _close(g, w.full())
    # exactly one published entry, no temporary build directories or lock files left behind
    children = sorted(p.name for p in (tmp_path / C._LAYOUT).iterdir())
    assert len(children) == 1 and len(children[0]) == 32, children
    stats = [r[2] for r in results]
    assert sorted(st["compiles"] > 0 for st in stats) == [False, True], stats  # one compiled ...
    (other,) = [st for st in stats if st["compiles"] == 0]
    assert other["hits"] == 1 and other["child_probes"] == 0  # ... the other loaded its entry
    assert sum(st["races_lost"] for st in stats) == 0


def test_losing_the_publish_race_uses_the_winners_entry(prism_model, tmp_path):
    """Where locks do not work, two builds can finish at once: the second rename fails and that process
    discards its copy and loads the published entry (the same library file in every process)."""
    names, der = ["com"], {}
    CG.model_functions(prism_model, names=names, derivatives=der, cache=tmp_path, progress=False)
    spec = K.spec_for(prism_model, names, derivatives=der)
    root = C.cache_root(tmp_path)
    workdir = C._new_workdir(root, f"tmp-{spec.key[:12]}-")
    mine = C._build_verified(prism_model, spec, workdir, "quarantine-", False, 1)
    lost = CG.STATS["races_lost"]
    got = C._publish(workdir, root / spec.key[:32], root, prism_model, spec, mine, False)
    assert CG.STATS["races_lost"] == lost + 1 and got is not mine
    assert not workdir.exists()
    assert [p.name for p in root.iterdir()] == [spec.key[:32]]


def test_progress_message_says_what_is_compiled(prism_model, tmp_path, capfd):
    CG.model_functions(prism_model, names=["energy"], derivatives={}, cache=tmp_path, progress=True)
    err = capfd.readouterr().err
    assert "compiling energy" in err and "prism-3bar" in err and "done in" in err and " s\n" in err
    CG.model_functions(prism_model, names=["energy"], derivatives={}, cache=tmp_path, progress=True)
    assert "compiling" not in capfd.readouterr().err  # a hit is silent


def test_no_cache_mode_builds_privately(prism_model, tmp_path, monkeypatch):
    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
    calls = _count_compiles(monkeypatch)
    fns = CG.model_functions(prism_model, names=["energy"], derivatives={}, cache=False, progress=False)
    assert calls and not (tmp_path / C._LAYOUT).exists()
    pv = prism_model.parameters(et.preset("optimal"))
    q = prism_model.reference_configuration(pv)
    v = np.zeros(prism_model.nq)
    for g, w in zip(fns["energy"](q, v, pv), prism_model["energy"](q, v, pv)):
        _close(g.full(), w.full())


def test_clear_cache(prism_model, tmp_path):
    CG.model_functions(prism_model, names=["energy"], derivatives={}, cache=tmp_path, progress=False)
    assert CG.cache_entry(prism_model, ["energy"], cache=tmp_path, derivatives={}) is not None
    assert CG.clear_cache(tmp_path) == 1
    assert CG.cache_entry(prism_model, ["energy"], cache=tmp_path, derivatives={}) is None


# ------------------------------------------------------------------------------------------ slow: full robot
@pytest.mark.slow
def test_icosahedron_compiled_agrees_and_hits(tmp_path, monkeypatch):
    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
    m = et.build_model(et.icosahedron(), "jointed")
    fns = CG.model_functions(m, progress=False)
    assert set(fns) == set(m.functions)
    pv = _perturbed_params(m, 16)
    for q, v, u in _states(m, pv, 3, seed=17):
        x = np.r_[q, v]
        _close(fns["ode"](x, u, pv).full(), m["ode"](x, u, pv).full())
        xd = m["ode"](x, u, pv)
        for g, w in zip(fns["ode"].jacobian()(x, u, pv, xd), m["ode"].jacobian()(x, u, pv, xd)):
            _close(g.full(), w.full())
        for g, w in zip(fns["energy"](q, v, pv), m["energy"](q, v, pv)):
            _close(g.full(), w.full())
    _forbid_compiler(monkeypatch)
    CG.model_functions(et.build_model(et.icosahedron(), "jointed"), progress=False)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_build_directories_are_removed(prism_model, tmp_path):
    """Build directories of dead processes go at the next build; those of live processes stay; those whose
    owner cannot be checked (no owner file: an older version, or another host) go after 6 h."""
    root = tmp_path / C._LAYOUT
    old_unknown, new_unknown = root / "tmp-0123456789ab-old", root / "tmp-0123456789ab-new"
    dead, live, other_host = (root / f"tmp-0123456789ab-{n}" for n in ("dead", "live", "host"))
    for d in (old_unknown, new_unknown, dead, live, other_host):
        d.mkdir(parents=True)
        (d / "el_x.c").write_text("/* a partial build */")
    (dead / "owner.json").write_text(json.dumps({"pid": _dead_pid(), "host": socket.gethostname()}))
    (live / "owner.json").write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                                 "started": C._process_start(os.getpid())}))
    (other_host / "owner.json").write_text(json.dumps({"pid": _dead_pid(), "host": "another-host"}))
    (root / "trash-0123456789ab").write_text("a moved-aside entry that was a plain file")
    old = time.time() - 7 * 3600
    os.utime(old_unknown, (old, old))
    CG.model_functions(prism_model, names=["com"], derivatives={}, cache=tmp_path, progress=False)
    assert not dead.exists() and not old_unknown.exists()  # left by killed processes
    assert not (root / "trash-0123456789ab").exists()
    assert live.exists() and new_unknown.exists() and other_host.exists()  # may be builds in progress


def test_jacobian_split_into_column_blocks_agrees(prism_model, tmp_path, monkeypatch):
    """Large Jacobians are compiled as column blocks (parallel translation units) behind a wrapper with
    the jac_ode signature; forced here on the small model by lowering the block size."""
    monkeypatch.setattr(K, "BLOCK_INSTRUCTIONS", 5_000)
    fns = CG.model_functions(prism_model, names=["ode"], derivatives={"ode": ("jac",)}, cache=tmp_path,
                            progress=False, jacobian="symbolic")
    man = CG.cache_entry(prism_model, ["ode"], cache=tmp_path, derivatives={"ode": ("jac",)}, jacobian="symbolic")
    blocks = [c for c, u in man["sources"].items() if any("_jb" in f for f in u["functions"])]
    assert len(blocks) >= 3, man["sources"]
    Jc, Ji = fns["ode"].jacobian(), prism_model["ode"].jacobian()
    assert Jc.name() == "jac_ode" and Jc.is_a("External")
    pv = _perturbed_params(prism_model, 18)
    for q, v, u in _states(prism_model, pv, 3, seed=19):
        x = np.r_[q, v]
        xd = prism_model["ode"](x, u, pv)
        for g, w in zip(Jc(x, u, pv, xd), Ji(x, u, pv, xd)):
            assert g.sparsity() == w.sparsity()
            _close(g.full(), w.full())


@pytest.mark.slow
def test_ground_model_split_jacobian_agrees(tmp_path):
    """The model with ground contact: its ode Jacobian (~580 k instructions) is compiled as several
    column blocks; it must equal the interpreted Jacobian, also with nodes in contact."""
    m = et.build_model(et.icosahedron(), "jointed", ground=True)
    fns = CG.model_functions(m, names=["ode"], derivatives={"ode": ("jac",)}, cache=tmp_path, progress=False,
                             jacobian="symbolic")
    man = CG.cache_entry(m, ["ode"], cache=tmp_path, derivatives={"ode": ("jac",)}, jacobian="symbolic")
    assert sum(any("_jb" in f for f in u["functions"]) for u in man["sources"].values()) >= 3
    pv = m.parameters(et.preset("optimal"))
    rng = np.random.default_rng(20)
    q0 = m.reference_configuration(pv, face=(0, 2, 5), height=-0.002)  # resting face pressed 2 mm in
    Jc, Ji = fns["ode"].jacobian(), m["ode"].jacobian()
    for _ in range(3):
        q = q0 + rng.normal(scale=1e-3, size=m.nq)
        x, u = np.r_[q, rng.normal(scale=0.3, size=m.nq)], rng.normal(size=m.nu)
        assert np.max(m["contact"](q, x[m.nq:], pv)[0].full()) > 0  # some node is in contact
        xd = m["ode"](x, u, pv)
        _close(fns["ode"](x, u, pv).full(), xd.full())
        for g, w in zip(Jc(x, u, pv, xd), Ji(x, u, pv, xd)):
            _close(g.full(), w.full())
