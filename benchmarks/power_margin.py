"""Power-balance margin of the accuracy presets (issue 8, docs/performance.md section 6): which part of the
residual r = E(t) − E(0) + D(t) − W(t) dominates (the states' energy E or the power integrals D − W,
each against an rtol-1e-9 reference run on the same output grid), and what per-component tolerances buy.

``python benchmarks/power_margin.py [--robots standard,contact2,codesign] [--variants NAME,...]``: one JSON
line per (robot, variant): steps, wall, relative residual, its split, apex COM height vs the reference.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

#: variant → (accuracy preset, atol override or None, rtol override or None)
VARIANTS = {
    "default": ("default", None, None),
    "power1e-7": ("default", (1e-7, 1e-5, 1e-7), None),
    "power1e-9": ("default", (1e-7, 1e-5, 1e-9), None),
    "vel1e-6": ("default", (1e-7, 1e-6, 1e-5), None),
    "vel3e-6": ("default", (1e-7, 3e-6, 1e-5), None),
    "legacy": ("legacy", None, None),
    # velocity tolerance of the joint nodes (37x heavier than the end nodes) only: experiment via a patch
    "vjoint1e-6": ("default", None, None, 1e-6),
    "vjoint3e-7": ("default", None, None, 2.7e-7),
    "vjoint1e-7": ("default", None, None, 1e-7),
    "pos1e-8": ("default", (1e-8, 1e-5, 1e-5), None),
    "pos1e-9": ("default", (1e-9, 1e-5, 1e-5), None),
    "rtol3e-6": ("default", None, 3e-6),
    "rtol2e-6": ("default", None, 2e-6),
    "quad": ("default", None, None, None, {"power_states": False}),
    # the Baumgarte rate of the rigid-member constraints (a numerics parameter: 20 1/s until issue 8's
    # phase 3, 200 1/s since; the runs in docs/performance.md section 6 were made with 20 as the default)
    "beta20": ("default", None, None, None, {}, {"stabilisation_rate": 20.0}),
    "beta80": ("default", None, None, None, {}, {"stabilisation_rate": 80.0}),
    "beta200": ("default", None, None, None, {}, {"stabilisation_rate": 200.0}),
    "reference": ("reference", None, None),
}


def robots(model, which):
    import el_tensegrity as et

    out = {}
    base = et.preset("optimal")
    if "standard" in which:
        out["standard"] = model.parameters(base)
    if "contact2" in which:
        vals = model.layout.unpack(model.parameters(base))
        vals["ground_stiffness"] = vals["ground_stiffness"] * 2.0
        out["contact2"] = model.layout.pack(vals)
    if "codesign" in which:
        out["codesign"] = model.parameters(et.load_toml(HERE.parent / "docs" / "figures" / "codesign_design.toml"))
    return out


def run_one(model, p, variant):
    from el_tensegrity.scenarios import standard_jump
    from el_tensegrity.sim import clear_cache
    from el_tensegrity.sim import integrators as I

    acc, atol, rtol, *more = VARIANTS[variant]
    joint = more[:1] if more and more[0] is not None else []
    kw = more[1] if len(more) > 1 else {}
    if len(more) > 2:
        vals = model.layout.unpack(p)
        vals.update({k: np.atleast_1d(float(v)) for k, v in more[2].items()})
        p = model.layout.pack(vals)
    orig = I.IntegratorOptions.abstol_vector
    if joint:
        def patched(self, nq, n_pow, _a=joint[0]):
            v = orig(self, nq, n_pow)
            v[nq + 3 * model.n_end:2 * nq] = _a  # the joint nodes' velocities
            return v
        I.IntegratorOptions.abstol_vector = patched
    clear_cache(model)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res, m = standard_jump(model, p, accuracy=acc, atol=atol, rtol=rtol, **kw)
    finally:
        I.IntegratorOptions.abstol_vector = orig
        clear_cache(model)
    return res, m, time.perf_counter() - t0


def split(res, ref):
    """The residual's parts against the reference on the common output grid: δE (states) and δ(D − W)."""
    n = min(res.t.size, ref.t.size)
    if not np.allclose(res.t[:n], ref.t[:n], atol=1e-12):
        return {}
    E, Er = res.energy["total"][:n], ref.energy["total"][:n]
    Q = sum(res.dissipated.values())[:n] - res.motor_work.sum(axis=1)[:n]
    Qr = sum(ref.dissipated.values())[:n] - ref.motor_work.sum(axis=1)[:n]
    dE, dQ = (E - E[0]) - (Er - Er[0]), Q - Qr
    k = int(np.argmax(np.abs(res.power_residual[:n])))
    diss = {nm: float(np.max(np.abs(res.dissipated[nm][:n] - ref.dissipated[nm][:n]))) for nm in res.dissipated}
    terms = {nm: float(np.max(np.abs((res.energy[nm][:n] - res.energy[nm][0]) - (ref.energy[nm][:n] - ref.energy[nm][0]))))
             for nm in res.energy if nm != "total"}
    return {"t_max_residual_s": float(res.t[k]), "dE_at_max_J": float(dE[k]), "dQ_at_max_J": float(dQ[k]),
            "max_abs_dE_J": float(np.max(np.abs(dE))), "max_abs_dQ_J": float(np.max(np.abs(dQ))),
            "max_abs_dW_J": float(np.max(np.abs(res.motor_work.sum(axis=1)[:n] - ref.motor_work.sum(axis=1)[:n]))),
            "dissipated_err_J": diss, "energy_term_err_J": terms}


def main(argv=None):
    import el_tensegrity as et

    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", default="standard,contact2,codesign")
    ap.add_argument("--variants", default="default,power1e-7,vel1e-6")
    args = ap.parse_args(argv)
    model = et.build_model(et.icosahedron(), "jointed", ground=True)
    for name, p in robots(model, args.robots.split(",")).items():
        ref, mref, wref = run_one(model, p, "reference")
        print(json.dumps({"robot": name, "variant": "reference", "n_steps": mref["n_steps"], "wall_s": wref,
                          "power_balance_relative": mref["power_balance_relative"],
                          "apex_com_height_m": mref["apex_com_height_m"]}), flush=True)
        for v in args.variants.split(","):
            res, m, wall = run_one(model, p, v)
            row = {"robot": name, "variant": v, "tolerances": VARIANTS[v], "n_steps": m["n_steps"], "wall_s": wall,
                   "power_balance_relative": m["power_balance_relative"],
                   "power_balance_residual_J": m["power_balance_residual_J"], "energy_scale_J": res.energy_scale,
                   "apex_com_height_m": m["apex_com_height_m"],
                   "apex_rel_err": m["apex_com_height_m"] / mref["apex_com_height_m"] - 1,
                   "rest_com_height_m": m["rest_com_height_m"], **split(res, ref)}
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    sys.exit(main())
