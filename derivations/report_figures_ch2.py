"""Regenerate the report's chapter-2 form-finding figures 2.7–2.10, 2.12–2.14 with the sweep API.

    PYTHONPATH=. python derivations/report_figures_ch2.py [--quick] [--out docs/figures]

Writes ``statics_fig2_*.png`` and ``statics_ch2.json`` (every swept number, the cubic fits and the fitted
optimal-k line of eq 2.20) into ``--out``.  Both leg fidelities (``jointed`` solid, ``lumped`` dashed);
hollow markers are points whose status is not ``converged`` (collapsed, tipped, joint below ground, not
converged).  Base parameters: table 2.1 (``standard``) for figs 2.7–2.13, as the report states; fig 2.14
uses κ = 35 N·m/rad, k = 1200 N/m (the ``optimal`` preset with δ swept).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import el_tensegrity as et
from el_tensegrity.io import jsonable, write_bytes_atomic
from el_tensegrity.studies.sweep import FormFindSpec, sweep

FIDS = ("jointed", "lumped")
STYLE = {"jointed": "-", "lumped": "--"}
REPORT_LINE = (45.82, 395.7)  # eq 2.20: k = 45.82 κ + 395.7


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    write_bytes_atomic(path, buf.getvalue())
    print(f"wrote {path}", file=sys.stderr)


def _run(base, grid, label):
    return {fid: sweep(FormFindSpec(base=base, fidelity=fid), grid, label=f"{label} {fid:8s}") for fid in FIDS}


def _curve(ax, x, y, ok, fid, color, label):
    ax.plot(x, y, STYLE[fid], color=color, label=label)
    ax.plot(x[ok], y[ok], "o", color=color, ms=3)
    ax.plot(x[~ok], y[~ok], "o", mfc="none", color=color, ms=5)


def _ok(res):
    return np.array([s == "converged" for s in res.statuses()])


def _h_report_signs(res):
    """h with the report's eq 2.17 sign (cable term flipped): (ΔE_t − ΔE_c) sin θ / (m g)."""
    dt, dc = res.column("dE_torsion_J"), res.column("dE_cable_J")
    th, m = res.column("theta_deg"), res.column("mass_kg")
    return (dt - dc) * np.sin(np.radians(th)) / (m * 9.81)


def panel_set(runs, xkey, xlabel, panels, path, title, xscale=1.0):
    import matplotlib.pyplot as plt

    n = len(panels)
    ncol = 2 if n > 1 else 1
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.6 * ncol, 3.6 * nrow), squeeze=False)
    for ax, (ylabel, series) in zip(axes.flat, panels):
        for fid in FIDS:
            res = runs[fid]
            x = res.column(xkey) * xscale
            ok = _ok(res)
            for j, (lab, fn) in enumerate(series):
                y = fn(res)
                _curve(ax, x, y, ok, fid, f"C{j}", f"{lab} ({fid})")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle(title + "  (solid: jointed, dashed: lumped; hollow: not 'converged')", fontsize=9)
    _save(fig, path)
    plt.close(fig)


def col(key, scale=1.0):
    return lambda r: r.column(key) * scale


def diff(k1, k2):
    return lambda r: r.column(k1) - r.column(k2)


def summarise(res):
    return {"x": res.values[0].tolist(), "records": res.to_dict()["records"]}


def fit_k_opt(run2d, kappas, ks, k_range=None):
    """Per κ: cubic fit of h(k) over converged points (within ``k_range``), its interior maximum; then the
    line k_opt(κ) (the report's method, eq 2.20)."""
    H = run2d.table("h_estimate_m")
    OK = np.array([s == "converged" for s in run2d.statuses()]).reshape(run2d.shape)
    if k_range is not None:
        OK = OK & ((ks >= k_range[0]) & (ks <= k_range[1]))[None, :]
    fits = []
    for i, kap in enumerate(kappas):
        m = OK[i] & np.isfinite(H[i])
        entry = {"kappa": float(kap), "n_points": int(m.sum()), "k_opt": None, "h_max": None, "coef": None}
        if m.sum() >= 5:
            c = np.polyfit(ks[m], H[i, m], 3)
            entry["coef"] = c.tolist()
            r = np.roots(np.polyder(c))
            r = r[np.isreal(r)].real
            r = r[(r > ks[m].min()) & (r < ks[m].max()) & (np.polyval(np.polyder(c, 2), r) < 0)]
            if r.size:
                entry["k_opt"] = float(r[0])
                entry["h_max"] = float(np.polyval(c, r[0]))
        fits.append(entry)
    pts = [(f["kappa"], f["k_opt"]) for f in fits if f["k_opt"] is not None]
    line = None
    if len(pts) >= 2:
        a, b = np.polyfit([p[0] for p in pts], [p[1] for p in pts], 1)
        line = {"slope_N_per_m_per_Nm_rad": float(a), "intercept_N_per_m": float(b), "n_points": len(pts),
                "k_at_kappa35": float(a * 35 + b)}
    return fits, line


def argmax_line(run2d, kappas, ks, k_range=None):
    """Fit-free variant: the grid point of largest converged h per κ, then a straight line through them."""
    H = run2d.table("h_estimate_m")
    OK = np.array([s == "converged" for s in run2d.statuses()]).reshape(run2d.shape)
    if k_range is not None:
        OK = OK & ((ks >= k_range[0]) & (ks <= k_range[1]))[None, :]
    pts = []
    for i, kap in enumerate(kappas):
        if OK[i].sum() >= 4:
            j = int(np.nanargmax(np.where(OK[i], H[i], np.nan)))
            if 0 < j < len(ks) - 1 and OK[i, j - 1] and OK[i, j + 1]:  # an interior maximum only
                pts.append((float(kap), float(ks[j])))
    if len(pts) < 2:
        return None
    a, b = np.polyfit(*zip(*pts), 1)
    return {"slope": float(a), "intercept": float(b), "points": pts, "k_at_kappa35": float(35 * a + b)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="coarse grids (for a smoke run)")
    ap.add_argument("--out", default="docs/figures", help="output folder")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(args.out)
    q = args.quick
    std, opt = et.preset("standard"), et.preset("optimal")
    t0 = time.perf_counter()
    numbers = {"base_standard": std.to_dict(), "base_optimal": opt.to_dict()}

    # ---- figs 2.7, 2.8: leg length
    L = np.linspace(0.15, 0.60, 10 if q else 46)
    runs = _run(std, {"leg_length_m": L}, "leg length")
    numbers["leg_length"] = {f: summarise(r) for f, r in runs.items()}
    panel_set(runs, "leg_length_m", "leg length l_l [cm]",
              [("jumping-joint angle [deg]", [("relaxed", col("alpha_jump_relaxed_deg")),
                                              ("compressed", col("alpha_jump_compressed_deg"))]),
               ("compression α_relax − α_comp [deg]", [("difference", diff("alpha_jump_relaxed_deg",
                                                                           "alpha_jump_compressed_deg"))])],
              out / "statics_fig2_7.png", "Fig 2.7: compression angle of the jumping joints vs leg length, 50 N·m",
              xscale=100)
    panel_set(runs, "leg_length_m", "leg length l_l [cm]",
              [("jumping angle θ [deg]", [("θ compressed", col("theta_deg"))]),
               ("jump height estimate h [m]", [("h = U sin θ/(mg)", col("h_estimate_m")),
                                               ("report's eq 2.17 sign", _h_report_signs)])],
              out / "statics_fig2_8.png", "Fig 2.8: jumping angle and jump height vs leg length", xscale=100)

    # ---- fig 2.9: joint stiffness
    K = np.linspace(10, 100, 10 if q else 46)
    runs = _run(std, {"joint_stiffness_Nm_per_rad": K}, "kappa")
    numbers["kappa"] = {f: summarise(r) for f, r in runs.items()}
    panel_set(runs, "joint_stiffness_Nm_per_rad", "joint stiffness κ [N·m/rad]",
              [("jumping-joint angle [deg]", [("relaxed", col("alpha_jump_relaxed_deg")),
                                              ("compressed", col("alpha_jump_compressed_deg"))]),
               ("joint clearance [cm]", [("relaxed", col("joint_clearance_relaxed_m", 100)),
                                         ("compressed", col("joint_clearance_compressed_m", 100))]),
               ("jumping angle θ [deg]", [("θ compressed", col("theta_deg"))]),
               ("jump height estimate h [m]", [("h", col("h_estimate_m"))])],
              out / "statics_fig2_9.png", "Fig 2.9: sweep of the torsion spring stiffness κ, 50 N·m")

    # ---- fig 2.10: cable stiffness
    Kc = np.linspace(300, 6000, 10 if q else 39)
    runs = _run(std, {"cable_stiffness_N_per_m": Kc}, "k")
    numbers["cable_stiffness"] = {f: summarise(r) for f, r in runs.items()}
    panel_set(runs, "cable_stiffness_N_per_m", "cable stiffness k [N/m]",
              [("jumping-joint angle [deg]", [("relaxed", col("alpha_jump_relaxed_deg")),
                                              ("compressed", col("alpha_jump_compressed_deg"))]),
               ("jumping angle θ [deg]", [("θ compressed", col("theta_deg"))]),
               ("α_relax − α_comp [deg]", [("angle 1: jumping leg 1–7", diff("alpha1_relaxed_deg", "alpha1_compressed_deg")),
                                          ("leg 2–8", diff("alpha2_relaxed_deg", "alpha2_compressed_deg")),
                                          ("leg 3–9 (support)", diff("alpha3_relaxed_deg", "alpha3_compressed_deg"))]),
               ("jump height estimate h [m]", [("h", col("h_estimate_m"))])],
              out / "statics_fig2_10.png", "Fig 2.10: sweep of the cable stiffness k, 50 N·m")

    # ---- fig 2.12: κ × k and the optimal-k line (eq 2.20)
    kap2 = np.arange(25.0, 70.1, 5.0) if not q else np.array([30.0, 45.0, 60.0])
    k2 = np.linspace(400, 6000, 8 if q else 36)
    two = {fid: sweep(FormFindSpec(base=std, fidelity=fid),
                      {"joint_stiffness_Nm_per_rad": kap2, "cable_stiffness_N_per_m": k2}, label=f"kappa x k {fid}")
           for fid in FIDS}
    numbers["kappa_x_k"] = {}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    for ax, fid in zip(axes, FIDS):
        r2 = two[fid]
        H = r2.table("h_estimate_m")
        OK = np.array([s == "converged" for s in r2.statuses()]).reshape(r2.shape)
        fits, line = fit_k_opt(r2, kap2, k2)
        sens = {}
        for rng in ((400, 6000), (1000, 4000), (500, 5000), (500, 3000)):
            _, ln = fit_k_opt(r2, kap2, k2, rng)
            sens[f"{rng[0]}-{rng[1]}"] = {"cubic_line": ln, "argmax_line": argmax_line(r2, kap2, k2, rng)}
        numbers["kappa_x_k"][fid] = {"kappa": kap2.tolist(), "k": k2.tolist(), "h": H.tolist(),
                                     "status": np.array(r2.statuses()).reshape(r2.shape).tolist(),
                                     "cubic_fits": fits, "k_opt_line": line, "report_line": REPORT_LINE,
                                     "k_range_sensitivity": sens}
        kk = np.linspace(k2.min(), k2.max(), 200)
        for i, kap in enumerate(kap2):
            c = f"C{i % 10}"
            ax.plot(k2[OK[i]], H[i, OK[i]], "o", color=c, ms=3)
            ax.plot(k2[~OK[i]], H[i, ~OK[i]], "o", mfc="none", color=c, ms=4)
            if fits[i]["coef"] is not None:
                ax.plot(kk, np.polyval(fits[i]["coef"], kk), "-", color=c, lw=0.8, label=f"κ = {kap:g}")
            if fits[i]["k_opt"] is not None:
                ax.plot(fits[i]["k_opt"], fits[i]["h_max"], "k*", ms=7)
        ax.set_xlabel("cable stiffness k [N/m]")
        ax.set_ylabel("h estimate [m]")
        ax.set_title(f"{fid}: cubic fits per κ (★ = maximum)", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
        ins = ax.inset_axes([0.6, 0.08, 0.36, 0.36])
        pts = [(f_["kappa"], f_["k_opt"]) for f_ in fits if f_["k_opt"] is not None]
        if pts:
            ins.plot(*zip(*pts), "ko", ms=3)
        xs = np.array([kap2.min(), kap2.max()])
        if line:
            ins.plot(xs, line["slope_N_per_m_per_Nm_rad"] * xs + line["intercept_N_per_m"], "k-", lw=1,
                     label=f"k = {line['slope_N_per_m_per_Nm_rad']:.1f}κ + {line['intercept_N_per_m']:.0f}")
        ins.plot(xs, REPORT_LINE[0] * xs + REPORT_LINE[1], "r--", lw=1, label="report: 45.82κ + 395.7")
        ins.set_xlabel("κ", fontsize=7)
        ins.set_ylabel("k_opt", fontsize=7)
        ins.tick_params(labelsize=6)
        ins.legend(fontsize=5)
    fig.suptitle("Fig 2.12: h(k) for several κ, cubic fits and the optimal-k line (eq 2.20); hollow: not "
                 "'converged' (not fitted)", fontsize=9)
    _save(fig, out / "statics_fig2_12.png")
    plt.close(fig)

    # ---- fig 2.13: cable prestrain δ (table 2.1 base)
    D = np.linspace(0.0, 0.45, 10 if q else 46)
    runs = _run(std, {"cable_prestrain": D}, "delta")
    numbers["delta"] = {f: summarise(r) for f, r in runs.items()}
    panel_set(runs, "cable_prestrain", "cable rest length deviation δ [%]",
              [("α_relax − α_comp, jumping joints [deg]", [("difference", diff("alpha_jump_relaxed_deg",
                                                                                "alpha_jump_compressed_deg"))]),
               ("joint clearance [cm]", [("relaxed", col("joint_clearance_relaxed_m", 100)),
                                         ("compressed", col("joint_clearance_compressed_m", 100))]),
               ("jumping angle θ [deg]", [("θ compressed", col("theta_deg"))]),
               ("jump height estimate h [m]", [("h", col("h_estimate_m"))])],
              out / "statics_fig2_13.png", "Fig 2.13: sweep of the cable rest length deviation δ (table 2.1)",
              xscale=100)

    # ---- fig 2.14: δ at κ = 35, k = 1200
    runs = _run(opt, {"cable_prestrain": D}, "delta k35")
    numbers["delta_kappa35"] = {f: summarise(r) for f, r in runs.items()}
    panel_set(runs, "cable_prestrain", "cable rest length deviation δ [%]",
              [("joint clearance [cm]", [("relaxed", col("joint_clearance_relaxed_m", 100)),
                                         ("compressed", col("joint_clearance_compressed_m", 100))]),
               ("jump height estimate h [m]", [("h", col("h_estimate_m"))])],
              out / "statics_fig2_14.png", "Fig 2.14: δ sweep with κ = 35 N·m/rad, k = 1200 N/m", xscale=100)

    # ---- equilibrium shapes (cf. report figs 2.6 and 2.11): optimal preset relaxed / compressed, a collapse
    from el_tensegrity import statics as st
    from el_tensegrity.plotting import plot_structure

    S = st.get_solver("jointed", "support")
    res = st.formfind(opt, fidelity="jointed")
    bad = st.formfind(opt.replace(joint_stiffness_Nm_per_rad=20.0), fidelity="jointed").compressed
    fig = plt.figure(figsize=(15, 5))
    for j, (eq, name) in enumerate(((res.relaxed, "relaxed"), (res.compressed, "compressed, 50 N·m"),
                                    (bad, "κ = 20 N·m/rad, 50 N·m"))):
        ax = fig.add_subplot(1, 3, j + 1, projection="3d")
        plot_structure(S.model, eq.q, S.model.parameters(opt if j < 2 else opt.replace(joint_stiffness_Nm_per_rad=20.0)),
                       ax=ax, ground=True, title=f"{name}: {eq.status}\nθ = {eq.theta_deg:.1f}°, clearance "
                       f"{eq.joint_clearance_m * 1e3:.1f} mm")
        ax.view_init(elev=8, azim=-60)
    _save(fig, out / "statics_shapes.png")
    plt.close(fig)
    numbers["optimal_preset"] = {"relaxed": res.relaxed.to_dict(), "compressed": res.compressed.to_dict(),
                                 "U_J": res.U_J, "U_terms_J": res.U_terms_J, "h_estimate_m": res.h_estimate_m,
                                 "theta_deg": res.theta_deg}

    numbers["wall_time_s"] = time.perf_counter() - t0
    numbers["quick"] = q
    data = json.dumps(jsonable(numbers), indent=1, allow_nan=False, default=lambda o: None).encode()
    write_bytes_atomic(out / "statics_ch2.json", data + b"\n")
    print(f"wrote {out / 'statics_ch2.json'} ({numbers['wall_time_s']:.1f} s)", file=sys.stderr)
    for fid in FIDS:
        print(fid, "k_opt line:", numbers["kappa_x_k"][fid]["k_opt_line"], file=sys.stderr)
        for rng, v in numbers["kappa_x_k"][fid]["k_range_sensitivity"].items():
            c, a = v["cubic_line"], v["argmax_line"]
            print(f"   k in {rng}: cubic {c and round(c['slope_N_per_m_per_Nm_rad'], 1)} κ + "
                  f"{c and round(c['intercept_N_per_m'])}; argmax {a and round(a['slope'], 1)} κ + "
                  f"{a and round(a['intercept'])}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
