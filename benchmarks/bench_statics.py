"""Issue 3 figures: ms per static equilibrium after the build, and a 50-point κ sweep on 2 cores.

Targets: ``equilibrium_ms`` ≤ 20 ms (one full solve from the reference configuration, incl. the KKT polish
and the certificate); ``kappa_sweep_50_s`` ≤ 5 s (50 κ values × relaxed + compressed form finding, default
2-process pool, wall time including the pool start and the one model build).  ``formfind_prism_ms``: the
3-bar prism with jointed legs on its base (relaxed + 20 N·m on every leg), informational: form finding on
a user topology through the same solver and cache.
"""

from __future__ import annotations

import time

import numpy as np

from run import median_time

import el_tensegrity as et
from el_tensegrity import statics as st
from el_tensegrity.studies.sweep import FormFindSpec, sweep
from el_tensegrity.topology import prism


def run(quick: bool) -> list[dict]:
    figs = []
    params = et.preset("optimal")
    repeat = 3 if quick else 7
    for fidelity in ("jointed", "lumped"):
        t0 = time.perf_counter()
        S = st.EquilibriumSolver(st.get_model(None, fidelity), st.DEFAULT_FACE, "support")
        t_build = time.perf_counter() - t0
        pv = S.model.parameters(params)
        relaxed = S.solve(pv)
        n = 5 if quick else 20
        t_rel = median_time(lambda: S.solve(pv), repeat=repeat, number=n)
        t_comp = median_time(lambda: S.solve(pv, 50.0, q0=relaxed.q), repeat=repeat, number=n)
        t_ff = median_time(lambda: st.formfind(params, fidelity=fidelity, solver=S), repeat=repeat, number=n // 2)
        suffix = "" if fidelity == "jointed" else "_lumped"
        figs += [
            {"name": f"equilibrium_ms{suffix}", "value": t_rel * 1e3, "unit": "ms", "target": 20.0,
             "note": "relaxed state from the reference configuration"},
            {"name": f"equilibrium_compressed_ms{suffix}", "value": t_comp * 1e3, "unit": "ms",
             "note": "50 N·m on the jumping pair, warm start from the relaxed state"},
            {"name": f"formfind_ms{suffix}", "value": t_ff * 1e3, "unit": "ms", "note": "relaxed + compressed + U, h"},
            {"name": f"solver_build_s{suffix}", "value": t_build, "unit": "s"},
        ]
    Sp = st.get_solver("jointed", topology=prism(legs=True))
    st.formfind(params, [20.0] * 3, solver=Sp)  # builds the fallback (lumped) solver once
    t_p = median_time(lambda: st.formfind(params, [20.0] * 3, solver=Sp), repeat=repeat, number=5 if quick else 10)
    figs.append({"name": "formfind_prism_ms", "value": t_p * 1e3, "unit": "ms",
                 "note": "3-bar prism, jointed legs, support on its base, relaxed + 20 N·m per leg"})
    # 50-point κ sweep, default executor (2 processes), fresh solver cache in this process
    reps = 1 if quick else 3
    times = []
    for _ in range(reps):
        st.clear_cache()
        t0 = time.perf_counter()
        res = sweep(FormFindSpec(base=params), {"joint_stiffness_Nm_per_rad": np.linspace(20, 80, 50)},
                    progress=False)
        times.append(time.perf_counter() - t0)
    t = float(np.median(times))
    figs.append({"name": "kappa_sweep_50_s", "value": t, "unit": "s", "target": 5.0,
                 "note": f"jointed, 2 workers, incl. model build and pool start; {res.n_errors} errors"})
    return figs
