"""Compiled model functions: build time (cold / warm cache) and evaluation speed, compiled vs interpreted.

Figures (medians; the machine has 2 noisy cores):

* ``build_cold_s`` — ``build_model`` + code generation + compilation into an empty cache of the library
  ``simulate`` and the integrators load (the ground model's ``ode_power`` with its structured Jacobian and
  directional derivatives; one run); ``compile_s`` is the compiler part alone (from the cache manifest);
  target 30 s.
* ``first_jump_s`` — the whole ``el-tensegrity simulate`` process on an empty cache (full mode only);
  target 60 s.
* ``simulate_process_s`` — the same process warm, median of 5, split into the jump's ``simulate`` call
  (``jump_wall_s``), setup (model, library, rest state) and start-up (imports, output), and the process's
  CPU time (``cpu_s``, less sensitive to the machine's load than wall); target: the ``overhead_s`` beyond
  the jump ≤ 1 s (``python benchmarks/bench_build.py --process [--src CHECKOUT]``).
* ``cache_hit_s`` — the cache load of that library (after ``build_model``, whose time is beside it);
  target 0.5 s.
* ``build_warm_s`` — ``build_model`` + cache load (key, SHA-256 check, dlopen, probe); target ≤ 0.5 s;
  ``load_s`` is the cache load alone.
* ``load_unprobed_s`` — the first load of an entry no probe process has vouched for yet (``probed.json``
  missing: an entry from an older version, or a replaced library): the same plus the probe of the library
  and its derivatives in a child process; paid once per entry.
* ``ode_eval_us[...]`` / ``jac_ode_eval_us[...]`` — µs per evaluation of ``ode`` / its Jacobian ``jac_ode``,
  compiled, with the interpreted (SX virtual machine) time as baseline; ``ratio`` = interpreted / compiled.
  Evaluated through ``Function.map(N, "serial")`` so that the ~30 µs Python call overhead is excluded.
* ``idas_sim_s`` — wall time of a passive IDAS run (0.2 s of motion from a perturbed rest shape) with the
  compiled ``ode`` (its Newton matrix from ``jac_ode``) vs the interpreted one, both called on MX symbols.

``--quick`` uses the 3-bar prism for the cold build and the cache hit; the evaluation
figures always use the jointed icosahedron (its warm cache entry is built once if missing).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np


def _median_per_eval(f, args, n_map: int, repeat: int) -> float:
    F = f.map(n_map, "serial")
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        F(*args)
        ts.append((time.perf_counter() - t0) / n_map)
    return statistics.median(ts)


def _idas_run(model, ode, x0, pv, duration):
    X = ca.MX.sym("x", model.nx)
    P = ca.MX.sym("p", model.layout.size + model.nu)
    rhs = ode(X, P[model.layout.size:], P[:model.layout.size])
    F = ca.integrator("F", "idas", {"x": X, "p": P, "ode": rhs}, 0.0, [duration],
                      {"abstol": 1e-10, "reltol": 1e-8, "max_num_steps": 10 ** 6})
    t0 = time.perf_counter()
    xf = F(x0=x0, p=np.r_[pv, np.zeros(model.nu)])["xf"].full()
    return time.perf_counter() - t0, F.stats(), xf


def run(quick: bool) -> list[dict]:
    import el_tensegrity as et
    import el_tensegrity.codegen as C

    out = []
    repeat = 3 if quick else 7
    with tempfile.TemporaryDirectory(prefix="bench_build_") as tmp:
        # ------------------------------------------------------------------ cold build
        # the library simulate and the integrators load: ode_power with its structured derivatives
        from el_tensegrity.sim.integrators import SENSITIVITY_DERIVATIVES

        topo = et.prism if quick else et.icosahedron
        label = "prism-3bar" if quick else "icosahedron"
        t0 = time.perf_counter()
        m = et.build_model(topo(), "jointed", ground=True)
        C.model_functions(m, names=["ode_power"], cache=tmp, progress=True,
                          derivatives={"ode_power": SENSITIVITY_DERIVATIVES})
        cold = time.perf_counter() - t0
        man = C.cache_entry(m, ["ode_power"], cache=tmp, derivatives={"ode_power": SENSITIVITY_DERIVATIVES})
        out.append({"name": "build_cold_s", "value": round(cold, 2), "unit": "s", "target": 30.0,
                    "model": f"jointed {label} with ground and member contact (ode_power + structured derivatives)",
                    "compile_s": man["compile_s"], "codegen_s": man["codegen_s"],
                    "units": {c: [u["bytes"], u["compile_s"], u["flags"]] for c, u in man["sources"].items()},
                    "flags": f"{' '.join(C.DEFAULT_FLAGS)} / large {' '.join(C.LARGE_FLAGS)}"})
        if not quick:
            # the whole first `el-tensegrity simulate` on an empty cache (library build, statics solver, jump)
            import os
            import subprocess
            import sys

            env = dict(os.environ, EL_TENSEGRITY_CACHE=str(Path(tmp) / "first"))
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", "import sys, el_tensegrity.cli as c; sys.exit(c.main())", "simulate"], env=env, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", "import sys, el_tensegrity.cli as c; sys.exit(c.main())", "simulate"], env=env, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            second = time.perf_counter() - t0
            out.append({"name": "first_jump_s", "value": round(first, 2), "unit": "s", "target": 60.0,
                        "second_run_s": round(second, 2),
                        "note": "el-tensegrity simulate (standard jump) as a process on an empty cache"})
            out.append(simulate_process(5, env=env))
        # the cache hit of the ground model's simulation library
        ts, tb = [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            mg = et.build_model(topo(), "jointed", ground=True)
            t1 = time.perf_counter()
            C.model_functions(mg, names=["ode_power"], cache=tmp, progress=False,
                              derivatives={"ode_power": SENSITIVITY_DERIVATIVES})
            ts.append(time.perf_counter() - t1)
            tb.append(t1 - t0)
        out.append({"name": "cache_hit_s", "value": round(statistics.median(ts), 3), "unit": "s", "target": 0.5,
                    "build_model_s": round(statistics.median(tb), 3),
                    "model": f"jointed {label} with ground: the cache load (key, SHA-256, dlopen, in-process "
                             f"probe) after build_model (build_model_s, the symbolic model, beside it)"})
        # ------------------------------------------------------------------ warm build (icosahedron)
        ico_cache = tmp
        if quick:
            ico_cache = None  # the user cache: built once, then reused by every quick run
        C.model_functions(et.build_model(et.icosahedron(), "jointed"), cache=ico_cache, progress=True)
        ts, loads = [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            m = et.build_model(et.icosahedron(), "jointed")
            t1 = time.perf_counter()
            fns = C.model_functions(m, cache=ico_cache, progress=False)
            ts.append(time.perf_counter() - t0)
            loads.append(time.perf_counter() - t1)
        t_model = statistics.median([_timed(lambda: et.build_model(et.icosahedron(), "jointed"))
                                     for _ in range(repeat)])
        out.append({"name": "build_warm_s", "value": round(statistics.median(ts), 3), "unit": "s",
                    "model": "jointed icosahedron", "build_model_s": round(t_model, 3),
                    "load_s": round(statistics.median(loads), 3), "target": 0.5})
        entry = Path(C.cache_entry(m, cache=ico_cache)["path"])
        ts = []
        for _ in range(repeat):
            (entry / "probed.json").unlink()
            t0 = time.perf_counter()
            C.model_functions(m, cache=ico_cache, progress=False)
            ts.append(time.perf_counter() - t0)
        assert (entry / "probed.json").is_file()
        out.append({"name": "load_unprobed_s", "value": round(statistics.median(ts), 3), "unit": "s",
                    "model": "jointed icosahedron",
                    "note": "cache load incl. the child-process probe (once per entry)"})

        # ------------------------------------------------------------------ evaluation speed
        pv = m.parameters(et.preset("optimal"))
        rng = np.random.default_rng(0)
        q = m.reference_configuration(pv) + rng.normal(scale=1e-3, size=m.nq)
        x = np.r_[q, rng.normal(scale=0.2, size=m.nq)]
        n_map = 100 if quick else 400
        X = np.tile(x[:, None], (1, n_map))
        U = np.zeros((m.nu, n_map))
        PV = np.tile(pv[:, None], (1, n_map))
        XD = np.tile(m["ode"](x, np.zeros(m.nu), pv).full(), (1, n_map))
        fi, fc = m["ode"], fns["ode"]
        Ji, Jc = fi.jacobian(), fc.jacobian()
        for name, (a, b, args) in {"ode_eval_us[compiled vs interpreted]": (fc, fi, (X, U, PV)),
                                   "jac_ode_eval_us[compiled vs interpreted]": (Jc, Ji, (X, U, PV, XD))}.items():
            tc = _median_per_eval(a, args, n_map, repeat) * 1e6
            ti = _median_per_eval(b, args, n_map, repeat) * 1e6
            out.append({"name": name, "value": round(tc, 2), "unit": "us", "baseline": round(ti, 2),
                        "ratio": round(ti / tc, 2), "model": "jointed icosahedron",
                        "instructions": int(b.n_instructions())})

        # ------------------------------------------------------------------ IDAS with the compiled model
        q0, v0 = m.project(m.reference_configuration(pv, face=(0, 2, 5), height=0.05) * 1.0,
                           rng.normal(scale=0.1, size=m.nq), pv)
        X0 = q0.reshape(-1, 3)
        X0[:m.n_end] = X0[:m.n_end].mean(axis=0) + 0.995 * (X0[:m.n_end] - X0[:m.n_end].mean(axis=0))
        q0, v0 = m.project(X0.ravel(), v0, pv)
        x0 = np.r_[q0, v0]
        duration = 0.05 if quick else 0.2
        # the same library loaded without the derivative steering: IDAS's Newton matrix from fwd1_ode calls
        entry = C.cache_entry(m, cache=ico_cache)
        plain = ca.external("ode", f"{entry['path']}/{entry['library']}")
        res = {}
        for lab, ode in (("compiled", fc), ("interpreted", fi), ("fwd1", plain)):
            walls = []
            for _ in range(1 if quick else 3):
                wall, stats, xf = _idas_run(m, ode, x0, pv, duration)
                walls.append(wall)
            res[lab] = (statistics.median(walls), stats, xf)
        (tc, sc, xc), (ti, si, xi), (tf, _, _) = res["compiled"], res["interpreted"], res["fwd1"]
        out.append({"name": "idas_sim_s", "value": round(tc, 4), "unit": "s", "baseline": round(ti, 4),
                    "ratio": round(ti / tc, 2), "duration_s": duration, "nsteps": int(sc.get("nsteps", -1)),
                    "nlinsetups": int(sc.get("nlinsetups", -1)),
                    "max_state_difference": float(np.max(np.abs(xc - xi))),
                    "newton_matrix_from_fwd1_s": round(tf, 4)})
    return out


def simulate_process(repeat: int = 5, env: dict | None = None, src: str | None = None) -> dict:
    """``simulate_process_s``: the whole warm ``el-tensegrity simulate`` process (standard jump), median of
    ``repeat`` runs, with its split from the run's own JSON: ``jump_wall_s`` (the ``simulate`` call of the
    jump, ``sim_wall_time_s``), ``setup_s`` (``build_model``, library load, rest state: ``wall_time_s`` −
    ``sim_wall_time_s``), ``startup_s`` (interpreter, imports, parser, printing, JSON: the rest), and the
    ``overhead_s`` beyond the jump (target 1 s).  ``src``: run another checkout's package (PYTHONPATH), e.g.
    the integration branch for a before/after figure."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ if env is None else env)
    if src:
        env["PYTHONPATH"] = str(src)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_process_") as tmp:
        js = Path(tmp) / "run.json"
        # the console script's entry point (``entry``: main + fast exit; ``main`` in older checkouts)
        cmd = [sys.executable, "-c", "import sys, el_tensegrity.cli as c; "
               "c.entry() if hasattr(c, 'entry') else sys.exit(c.main())", "simulate", "--json", str(js)]
        subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # warm
        for _ in range(repeat):
            c0 = _children_cpu()
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            total = time.perf_counter() - t0
            m = json.loads(js.read_text())
            rows.append((total, m["sim_wall_time_s"], m["wall_time_s"] - m["sim_wall_time_s"],
                         total - m["wall_time_s"], total - m["sim_wall_time_s"], _children_cpu() - c0))
    med = [statistics.median(c) for c in zip(*rows)]
    return {"name": "simulate_process_s", "value": round(med[0], 3), "unit": "s",
            "jump_wall_s": round(med[1], 3), "setup_s": round(med[2], 3), "startup_s": round(med[3], 3),
            "overhead_s": round(med[4], 3), "overhead_target_s": 1.0, "cpu_s": round(med[5], 3), "repeat": repeat,
            "load_average": os.getloadavg()[0], "source": src or "this checkout",
            "note": "warm el-tensegrity simulate (standard jump) as a process; overhead_s = process wall - jump "
                    "wall, per run (the jump's simulate call, from the run's JSON); medians per column"}


def _children_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    import json
    import sys

    if "--process" in sys.argv:  # only simulate_process_s: [--process [--src CHECKOUT] [--repeat N]]
        a = sys.argv
        src = a[a.index("--src") + 1] if "--src" in a else None
        n = int(a[a.index("--repeat") + 1]) if "--repeat" in a else 5
        print(json.dumps(simulate_process(n, src=src)))
    else:
        for fig in run("--quick" in sys.argv):
            print(json.dumps(fig))
