"""Controller benchmarks (issue 10, item 6): the standard jump via ``jump``, a 3-jump run of the
decision-and-actuation controller and Monte-Carlo throughput with its scaling from 1 to 2 workers.

Figures (JSON lines via ``benchmarks/run.py --only controller``; the machine's 1-minute load average before
and after each figure is recorded, because the 2 cores are shared):

* ``controller_standard_jump_wall_s`` — wall seconds of ``et.jump(model=m)`` on the default robot (optimal
  preset, 50 N·m, jointed, compiled IDAS rtol 1e-6) with the in-memory rest-state cache cleared: rest
  state, 2.5 s of simulation, the static estimate (eq 2.19) and every figure; median of repeats.  The same
  figure as ``bench_jump``'s ``jump_wall_s[et.jump]``, measured here beside the controller run so the two
  can be compared under the same load; ``target`` = the standard jump's speed target (0.35 s,
  docs/performance.md).
* ``controller_3jump_wall_s`` — wall seconds of :func:`el_tensegrity.scenarios.multijump.multi_jump` with
  ``jumps=3`` on the imperfect robot of seed 3 (report 4.2 perturbation; optimal preset, jointed, compiled
  IDAS rtol 1e-6) from its rest state, until it is at rest after the third jump; median of repeats, with
  the simulated seconds and the IDAS steps.  Accuracy: the run's power balance (relative) is reported.
  ``wall_per_simulated_s``, and ``relative_to_jump_per_simulated_s`` = that divided by the standard
  jump's wall seconds per simulated second (≈ 1 when a controller run costs what its simulated time costs;
  a landed robot rolling and swaying costs more per second than a robot at rest).
* ``montecarlo_jumps_per_min`` — throughput of :func:`el_tensegrity.studies.monte_carlo` (default spec:
  rest state, one controller jump, up to 6 s to come to rest) on a local process pool of 2 workers.
* ``montecarlo_wall_per_jump_s`` — wall seconds per jump with 2 workers; ``baseline`` = the same study with
  1 worker, so ``ratio`` = the speed-up from 1 to 2 workers; ``montecarlo_speedup`` is that speed-up as
  its own figure (``target`` 1.8 on 2 cores, a lower bound).
"""

from __future__ import annotations

import os
import statistics
import time
import warnings


def _load() -> float:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return float("nan")


def run(quick: bool) -> list[dict]:
    import concurrent.futures as cf
    import multiprocessing as mp

    import el_tensegrity as et
    from el_tensegrity.model import build_model
    from el_tensegrity.scenarios import rest_state
    from el_tensegrity.scenarios.imperfect import imperfect_parameters
    from el_tensegrity.scenarios.multijump import multi_jump
    from el_tensegrity.studies.montecarlo import MonteCarloSpec, monte_carlo

    warnings.simplefilter("ignore")
    out = []
    m = build_model(et.icosahedron(), "jointed", ground=True)
    p = imperfect_parameters(m, et.preset("optimal"), 3)
    x0 = rest_state(m, p)

    # ------------------------------------------------------------------ the standard jump via jump
    from el_tensegrity.scenarios.jumps import _REST_CACHE

    load0 = _load()
    walls, r = [], None
    for _ in range(1 if quick else 3):
        _REST_CACHE.clear()
        t0 = time.perf_counter()
        r = et.jump(et.preset("optimal"), model=m)
        walls.append(time.perf_counter() - t0)
    jump_wall = statistics.median(walls)
    jump_sim_s = float(r.sim.t[-1] - r.sim.t[0])
    out.append({"name": "controller_standard_jump_wall_s", "value": jump_wall, "unit": "s", "repeats": len(walls),
                "target": 0.35, "simulated_s": jump_sim_s, "n_steps": r.sim.stats["n_steps"],
                "apex_rise_m": r.metrics["apex_rise_m"], "load_before": load0, "load_after": _load()})

    # ------------------------------------------------------------------ 3-jump controller run
    load0 = _load()
    walls, run = [], None
    for _ in range(1 if quick else 3):
        t0 = time.perf_counter()
        run = multi_jump(m, p, jumps=3, x0=x0, progress=False)
        walls.append(time.perf_counter() - t0)
    out.append({"name": "controller_3jump_wall_s", "value": statistics.median(walls), "unit": "s",
                "repeats": len(walls), "simulated_s": float(run.t[-1]), "n_jumps": run.n_jumps,
                "modes": [d.mode for d in run.decisions], "n_steps": run.stats["n_steps"],
                "power_balance_relative": run.power_balance_relative,
                "wall_per_simulated_s": statistics.median(walls) / float(run.t[-1]),
                "relative_to_jump_per_simulated_s":
                    statistics.median(walls) / float(run.t[-1]) / (jump_wall / jump_sim_s),
                "load_before": load0, "load_after": _load()})

    # ------------------------------------------------------------------ Monte-Carlo throughput, 1 vs 2 workers
    n = 2 if quick else 4
    spec = MonteCarloSpec(after_release_s=2.0) if quick else MonteCarloSpec()
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    per_jump = {}
    for workers in (1, 2):
        load0 = _load()
        with cf.ProcessPoolExecutor(workers, mp_context=ctx) as ex:
            t0 = time.perf_counter()
            res = monte_carlo(spec, n * workers, seed=100 + workers, executor=ex, progress=False)
            wall = time.perf_counter() - t0
        per_jump[workers] = (wall / (n * workers), load0, _load(), res.summary()["n_errors"])
    w2, w1 = per_jump[2], per_jump[1]
    out.append({"name": "montecarlo_jumps_per_min", "value": 60.0 / w2[0], "unit": "jumps/min", "workers": 2,
                "n_jumps": 2 * n, "after_release_s": spec.after_release_s, "errors": w2[3],
                "load_before": w2[1], "load_after": w2[2]})
    out.append({"name": "montecarlo_wall_per_jump_s", "value": w2[0], "unit": "s", "workers": 2,
                "baseline": w1[0], "baseline_workers": 1, "ratio": w1[0] / w2[0],
                "n_jumps": {"1": n, "2": 2 * n}, "load_before": w1[1], "load_after": w2[2]})
    out.append({"name": "montecarlo_speedup", "value": w1[0] / w2[0], "unit": "x", "target": 1.8,
                "note": "wall per jump with 1 worker / with 2 workers (the ratio above), on 2 cores"})
    return out
