"""Jump benchmarks: the standard jump as a user runs it — ``et.jump`` and the ``el-tensegrity jump`` process —
and the cost of its outputs.

Figures (JSON lines via ``benchmarks/run.py``; medians; the machine is shared, so compare ratios measured
in the same run):

* ``jump_wall_s[et.jump]`` — ``et.jump(model=m)`` on the default robot (optimal preset, 50 N·m, compiled,
  rtol 1e-6) with the in-memory rest-state cache cleared: rest state, 2.5 s of simulation, the static
  estimate (eq 2.19) and every figure.  ``baseline`` = the same protocol through
  ``scenarios.standard_jump`` (rest state + simulation, the older figures), ``ratio`` = baseline ÷ value
  (≈ 1: what the one-flight metrics, budgets and the static estimate add).  ``target`` = the
  standard jump's speed target (0.35 s, docs/performance.md), which is the simulation's.
* ``jump_phase_s[...]`` — the same call split: rest state, simulation, static estimate, metrics.
* ``jump_cli_s`` — the whole ``el-tensegrity jump`` process (interpreter start, imports, cached library load,
  the jump, the table), no output files: what a user waits for after the README's command.
* ``jump_output_s[...]`` — writing each output of the standard jump: NPZ, CSV, the PNG summary, the GIF (default
  20 fps at 0.25× real time from 0.1 s before the release to the end: 89 frames, 800 × 640 px).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path


def _median(fn, repeat):
    from run import median_time

    return median_time(fn, repeat=repeat)


def run(quick: bool) -> list[dict]:
    import statistics

    import el_tensegrity as et
    from el_tensegrity.model import build_model
    from el_tensegrity.scenarios import standard_jump
    from el_tensegrity.scenarios.jumps import _REST_CACHE

    warnings.simplefilter("ignore")
    rep = 1 if quick else 3
    m = build_model(et.icosahedron(), "jointed", ground=True)
    par = et.preset("optimal")
    out = []

    res = {}

    def api():
        _REST_CACHE.clear()
        res["r"] = et.jump(par, model=m)
        res.setdefault("timings", []).append(res["r"].timing)

    def old():
        _REST_CACHE.clear()
        standard_jump(m, par)

    api()  # warm: the compiled library and the statics solver are loaded once per process
    res["timings"].clear()
    t_api = _median(api, rep)
    t_old = _median(old, rep)
    r = res["r"]
    out.append({"name": "jump_wall_s[et.jump]", "value": t_api, "unit": "s", "baseline": t_old,
                "ratio": t_old / t_api, "target": 0.35, "n_steps": r.sim.stats["n_steps"],
                "apex_rise_m": r.metrics["apex_rise_m"]})
    for k in ("rest_state_s", "simulate_s", "static_estimate_s", "metrics_s"):
        out.append({"name": f"jump_phase_s[{k[:-2]}]", "value": statistics.median(t[k] for t in res["timings"]),
                    "unit": "s"})

    # the whole process, as the README runs it
    def cli():
        subprocess.run([sys.executable, "-c", "import sys; from el_tensegrity.cli import main; "
                        "sys.exit(main(['jump', '--no-progress']))"], check=True, capture_output=True)

    out.append({"name": "jump_cli_s", "value": _median(cli, rep), "unit": "s"})

    # outputs
    from el_tensegrity.animation import animate
    from el_tensegrity.plotting import plot_jump_summary

    traj = r.trajectory()
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        for name, fn in (("npz", lambda: r.save_trajectory(d / "j.npz")),
                         ("csv", lambda: r.save_trajectory(d / "j.csv")),
                         ("png", lambda: plot_jump_summary(traj, d / "j.png"))):
            out.append({"name": f"jump_output_s[{name}]", "value": _median(fn, rep), "unit": "s"})
        t0 = time.perf_counter()
        info = animate(traj, d / "j.gif", progress=False)
        dt = time.perf_counter() - t0
        out.append({"name": "jump_output_s[gif]", "value": dt, "unit": "s", "frames": info["frames"],
                    "frames_per_s": info["frames"] / dt, "size_px": info["size_px"],
                    "file_MB": (d / "j.gif").stat().st_size / 1e6})
    return out
