"""Regenerate the report's chapter-3 dynamic sweeps (figs 3.3–3.8) with the sweep API and the simulated jump,
and the fidelity comparison (lumped vs jointed legs) with both energy budgets.

    PYTHONPATH=. python derivations/report_figures_ch3.py [--quick] [--out docs/figures] [--workers 2]
        [--parts sweeps,fidelity,roll,montecarlo] [--n 40] [--seconds 60]

Every point is a simulated standard jump (:class:`el_tensegrity.studies.dynamic.JumpSpec`: rest state on
the open face {1, 3, 6}, 0 → 50 N·m on legs 1–7 and 6–12 over 0.5 s, hold 1 s, release, 1 s more; jointed
legs, compiled IDAS, rtol 1e-6).  Writes ``dynamics_fig3_*.png``, ``dynamics_fidelity.png`` and
``dynamics_ch3.json`` (every number) into ``--out``; the ``roll`` part a 60 s multi-jump run of an
imperfect robot (``dynamics_roll_path.png``, ``dynamics_roll.json``), the ``montecarlo`` part ``--n``
imperfect-robot jumps (``dynamics_montecarlo.png``, ``dynamics_montecarlo.json``).  The full run simulates ~60 jumps (about 10 minutes
on 2 free cores); ``--quick`` runs two points of one sweep with a short protocol (for the tests).

Base parameters (report sec. 3.2): table 2.2 (``optimal``: κ = 35 N·m/rad, k = 1200 N/m, δ = 26 %) for
figs 3.4, 3.5, 3.7 and the δ × k grid of fig 3.6; fig 3.3 uses k = 1000 N/m, δ = 15 % (as the report);
fig 3.8 uses δ = 20 %, k = 2200 N/m (as the report) and sweeps one damping ratio with the other at 1.
Damping ratios map to coefficients by :func:`el_tensegrity.studies.dynamic.critical_damping`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import el_tensegrity as et
from el_tensegrity.io import jsonable, write_text_atomic
from el_tensegrity.model import build_model
from el_tensegrity.plotting_runs import plot_dynamic_sweep
from el_tensegrity.studies.dynamic import JumpSpec, critical_damping
from el_tensegrity.studies.sweep import sweep

METRICS = (("apex_rise_m", "apex COM rise [m]"), ("distance_landing_m", "COM distance at landing [m]"),
           ("efficiency", "η = m g h / U"))


def _one(spec, grid, label, base, workers):
    return sweep(spec, grid, base=base, label=label, max_workers=workers)


def _curves(res, xkey, xscale=1.0, label="jointed"):
    x = res.column(xkey) * xscale
    return {label: (x, {k: res.column(k) for k, _ in METRICS})}


def sweeps(quick: bool, workers: int, out: Path) -> dict:
    opt = et.preset("optimal")
    spec = JumpSpec(hold=0.0, after_release=0.6) if quick else JumpSpec()
    spec.warm()
    data, figs = {}, {}
    if quick:
        plan = {"fig3_4": ("joint_stiffness_Nm_per_rad", [35.0, 50.0], opt, "κ [N·m/rad]", 1.0)}
    else:
        plan = {
            "fig3_3": ("leg_length_m", [0.20, 0.25, 0.30, 0.35, 0.40],
                       opt.replace(cable_stiffness_N_per_m=1000.0, cable_prestrain=0.15), "leg length [cm]", 100.0),
            "fig3_4": ("joint_stiffness_Nm_per_rad", [35.0, 42.5, 50.0, 57.5, 65.0], opt, "κ [N·m/rad]", 1.0),
            "fig3_5": ("cable_stiffness_N_per_m", [600.0, 1200.0, 1800.0, 2400.0, 3200.0, 4000.0], opt,
                       "k [N/m]", 1.0),
            "fig3_7": ("cable_prestrain", [0.10, 0.15, 0.20, 0.26, 0.32, 0.40], opt, "δ [%]", 100.0),
        }
    for name, (field, values, base, xlabel, xs) in plan.items():
        t0 = time.perf_counter()
        res = _one(spec, {field: values}, name, base, workers)
        data[name] = {"field": field, "values": values, "base": base.to_dict(), "records": res.records,
                      "wall_time_s": time.perf_counter() - t0}
        figs[name] = plot_dynamic_sweep(_curves(res, field, xs), out / f"dynamics_{name}.png", xlabel=xlabel,
                                        metrics=METRICS, title=f"report {name.replace('fig', 'fig ').replace('_', '.')}: "
                                        f"simulated standard jump (jointed)")
    if quick:
        return {"sweeps": data, "figures": {k: str(v) for k, v in figs.items()}}
    # fig 3.6: δ × k grid (κ = 35)
    t0 = time.perf_counter()
    ks, ds = [1200.0, 2200.0, 3200.0, 4000.0], [0.15, 0.20, 0.26, 0.32]
    res = _one(spec, {"cable_prestrain": ds, "cable_stiffness_N_per_m": ks}, "fig3_6", opt, workers)
    data["fig3_6"] = {"fields": ["cable_prestrain", "cable_stiffness_N_per_m"], "values": [ds, ks],
                      "records": res.records, "wall_time_s": time.perf_counter() - t0}
    curves = {}
    for i, d in enumerate(ds):
        recs = res.records[i * len(ks):(i + 1) * len(ks)]
        curves[f"jointed δ = {d * 100:.0f} %"] = (np.array(ks), {k: np.array([r.get(k) if r.get(k) is not None
                                                                           else np.nan for r in recs], float)
                                                             for k, _ in METRICS})
    figs["fig3_6"] = plot_dynamic_sweep(curves, out / "dynamics_fig3_6.png", xlabel="k [N/m]", metrics=METRICS,
                                        title="report fig 3.6: δ × k (κ = 35 N·m/rad), simulated standard jump")
    # fig 3.8: damping ratios, δ = 20 %, k = 2200, the other ratio at 1
    base8 = opt.replace(cable_prestrain=0.20, cable_stiffness_N_per_m=2200.0)
    model = build_model(et.icosahedron(), "jointed", ground=True)
    crit = critical_damping(model, base8)
    zetas = [0.3, 1.0, 3.0, 10.0, 30.0, 50.0]
    c_joint1 = crit["joint_c_crit"]
    c_cable1 = crit["cable_c_crit"]
    t0 = time.perf_counter()
    res_s = _one(spec, {"cable_damping_Ns_per_m": [z * c_cable1 for z in zetas]}, "fig3_8 c_s",
                 base8.replace(joint_damping_Nms_per_rad=c_joint1), workers)
    res_t = _one(spec, {"joint_damping_Nms_per_rad": [z * c_joint1 for z in zetas]}, "fig3_8 c_t",
                 base8.replace(cable_damping_Ns_per_m=c_cable1), workers)
    data["fig3_8"] = {"zetas": zetas, "critical": jsonable(crit), "cable_records": res_s.records,
                      "joint_records": res_t.records, "wall_time_s": time.perf_counter() - t0}
    curves = {"jointed ζ_s (cable), ζ_t = 1": (np.array(zetas), {k: res_s.column(k) for k, _ in METRICS}),
              "jointed ζ_t (joint), ζ_s = 1": (np.array(zetas), {k: res_t.column(k) for k, _ in METRICS})}
    figs["fig3_8"] = plot_dynamic_sweep(curves, out / "dynamics_fig3_8.png", xlabel="damping ratio ζ (1 = critical)",
                                        metrics=METRICS, logx=True,
                                        title="report fig 3.8: damping ratios (δ = 20 %, k = 2200 N/m)")
    return {"sweeps": data, "figures": {k: str(v) for k, v in figs.items()}}


def fidelity(out: Path, quick: bool) -> dict:
    """The standard jump with lumped and with jointed legs: apex, energy budgets, folding inertia."""
    opt = et.preset("optimal")
    spec_kw = dict(hold=0.0, after_release=0.6) if quick else {}
    rows = {}
    for fid in ("lumped", "jointed"):
        spec = JumpSpec(fidelity=fid, **spec_kw)
        rec = spec(opt)
        model = build_model(et.icosahedron(), fid, ground=True)
        rec["critical_damping"] = jsonable(critical_damping(model, opt))
        rec["folding_kinetic_energy_J_at_1m_s"] = folding_kinetic_energy(model, opt)
        rows[fid] = rec
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from el_tensegrity.plotting import save_figure_atomic

    mechs = ["cable_damping", "joint_damping", "roll_damping", "ground_damping", "friction", "member_damping"]
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for i, fid in enumerate(("lumped", "jointed")):
        r = rows[fid]
        parts = [("COM kinetic at take-off", r.get("com_kinetic_at_take_off_J", 0.0)),
                 ("internal kinetic at take-off", r.get("kinetic_at_take_off_J", 0.0) - r.get("com_kinetic_at_take_off_J", 0.0))]
        parts += [(m.replace("_", " "), r.get(f"dissipated_to_take_off_{m}_J", 0.0)) for m in mechs]
        left = 0.0
        for j, (lab, val) in enumerate(parts):
            ax.barh(i, val, left=left, color=f"C{j}", label=lab if i == 0 else None)
            left += val
        ax.text(left + 0.5, i, f"U = {r['stored_energy_J']:.1f} J, apex rise {r['apex_rise_m'] * 100:.1f} cm",
                va="center", fontsize=8)
    ax.set_yticks([0, 1], ["lumped", "jointed"])
    ax.set_xlabel("energy from the release to the take-off [J]")
    ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.2))
    ax.set_xlim(0, 1.45 * max(r["stored_energy_J"] for r in rows.values()))
    save_figure_atomic(fig, out / "dynamics_fidelity.png")
    plt.close(fig)
    return rows


def folding_kinetic_energy(model, params, d_rate: float = 1.0) -> float:
    """Kinetic energy (J) of one leg unfolding symmetrically at end-distance rate ``d_rate`` (m/s) at its
    rest angle, COM at rest: the ends move apart along the leg axis at ±ḋ/2; a jointed leg's joint moves
    sideways at ḣ = −tan(α/2) ḋ/2 (d = 2 l sin(α/2), h = l cos(α/2))."""
    p = model.parameters(params)
    q0 = model.reference_configuration(p)
    M = np.asarray(model.functions["mass_matrix"](p).full())
    t = model.topology
    i, j = t.legs[0]
    X = q0.reshape(-1, 3)
    e = (X[j] - X[i]) / np.linalg.norm(X[j] - X[i])
    v = np.zeros_like(X)
    v[i], v[j] = -0.5 * d_rate * e, 0.5 * d_rate * e
    if model.fidelity == "jointed":
        J = model.joint_node_index(0)
        mid = 0.5 * (X[i] + X[j])
        n = X[J] - mid
        h = np.linalg.norm(n)
        alpha = float(model.functions["joint_angles"](q0, p).full().ravel()[0])
        v[J] = -math.tan(alpha / 2) * 0.5 * d_rate * n / h
    nodes = [i, j] + ([model.joint_node_index(0)] if model.fidelity == "jointed" else [])
    vv = np.zeros(M.shape[0])
    for k in nodes:
        vv[3 * k:3 * k + 3] = v[k]
    return float(0.5 * vv @ M @ vv)


def roll(out: Path, seconds: float, seed: int = 3) -> dict:
    """A multi-jump run of the imperfect robot of ``seed``: ``dynamics_roll_path.png`` and its summary."""
    from el_tensegrity.plotting_runs import plot_top_view
    from el_tensegrity.scenarios.imperfect import imperfect_parameters
    from el_tensegrity.scenarios.multijump import multi_jump

    model = build_model(et.icosahedron(), "jointed", ground=True)
    p = imperfect_parameters(model, et.preset("optimal"), seed)
    run = multi_jump(model, p, duration=seconds, progress=True)
    plot_top_view(run, out / "dynamics_roll_path.png",
                  title=f"{run.n_jumps} jumps in {seconds:g} s, imperfect robot (seed {seed}), COM from above")
    return run.summary()


def montecarlo(out: Path, n: int, workers: int, seed: int = 0) -> dict:
    """``n`` imperfect robots, one controller jump each: ``dynamics_montecarlo.png`` and the summary."""
    from el_tensegrity.plotting_runs import plot_montecarlo
    from el_tensegrity.studies.montecarlo import monte_carlo

    res = monte_carlo(None, n, seed=seed, max_workers=workers, progress=True)
    plot_montecarlo(res, out / "dynamics_montecarlo.png")
    return {"summary": res.summary(), "info": res.info, "records": res.records, "spec": res.spec_dict}


PARTS = ("sweeps", "fidelity", "roll", "montecarlo")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two points, short protocol (for the tests)")
    ap.add_argument("--out", default="docs/figures", help="output folder (default docs/figures)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--parts", default="sweeps,fidelity", help=f"comma-separated subset of {','.join(PARTS)} "
                    "(default sweeps,fidelity; roll: a 60 s multi-jump run, montecarlo: --n imperfect robots)")
    ap.add_argument("--skip-fidelity", action="store_true", help="do not run the lumped/jointed comparison")
    ap.add_argument("--n", type=int, default=40, help="Monte-Carlo runs for the montecarlo part (default 40)")
    ap.add_argument("--seconds", type=float, default=60.0, help="duration of the roll part (default 60 s)")
    a = ap.parse_args(argv)
    parts = [s for s in a.parts.split(",") if s]
    bad = [s for s in parts if s not in PARTS]
    if bad:
        ap.error(f"--parts {bad} not allowed: choose from {PARTS}")
    if a.skip_fidelity and "fidelity" in parts:
        parts.remove("fidelity")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    result = {}
    if "sweeps" in parts:
        result.update(sweeps(a.quick, a.workers, out))
    if "fidelity" in parts:
        result["fidelity"] = fidelity(out, a.quick)
    if result:
        path = out / "dynamics_ch3.json"
        if path.exists() and not ("sweeps" in parts and "fidelity" in parts):  # a partial rerun: keep the rest
            result = {**json.loads(path.read_text()), **result}
        result["wall_time_s"] = time.perf_counter() - t0
        result["quick"] = a.quick
        write_text_atomic(path, json.dumps(jsonable(result), indent=1) + "\n")
        print(f"wrote {path} ({result['wall_time_s']:.0f} s)", file=sys.stderr)
    for name, fn in (("roll", lambda: roll(out, a.seconds)), ("montecarlo", lambda: montecarlo(out, a.n, a.workers))):
        if name in parts:
            t1 = time.perf_counter()
            data = fn()
            data["wall_time_s"] = time.perf_counter() - t1
            path = out / f"dynamics_{name}.json"
            write_text_atomic(path, json.dumps(jsonable(data), indent=1) + "\n")
            print(f"wrote {path} ({data['wall_time_s']:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
