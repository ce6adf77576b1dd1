"""The results table and figures of docs/ocp.md from the runs of ``ocp/best_jump.py`` (``ocp/results/*.json``).

    python ocp/make_docs.py [--results ocp/results] [--figures docs/figures]

Prints the Markdown table (baseline = best ramp-and-release / plain release, and the optimum, per actuator
model) and writes ``ocp_<phase>_<actuator>_<motor>_k<knots>.png`` (trajectories overlaid) and, when runs with
several knot counts exist, ``ocp_knot_convergence.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from el_tensegrity.plotting import plot_knot_convergence, plot_ocp_trajectories

MECHS = ("cable_damping", "joint_damping", "roll_damping", "ground_damping", "friction", "member_damping")


def _row(label, pred, resim, mass=None):
    d = pred["dissipated_J"]
    eff = pred.get("efficiency")
    return (f"| {label} | {pred['apex_rise_m'] * 100:.2f} | {'' if resim is None else f'{resim * 100:.2f}'} | "
            f"{pred['distance_m'] * 100:.1f} | {pred['wind_up_s']:.3f} | {pred['stored_energy_J']:.1f} | "
            f"{pred['motor_work_J']:.1f} | " + " | ".join(f"{d[k]:.1f}" for k in MECHS)
            + f" | {'' if eff is None else f'{eff:.3f}'} |")


def _one_line(text, n: int = 160) -> str:
    """The first line of ``text`` (an error message may span many), shortened to ``n`` characters, pipes escaped."""
    line = str(text).strip().splitlines()[0] if text else ""
    return (line if len(line) <= n else line[:n - 1] + "…").replace("|", "\\|")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=Path("ocp/results"))
    ap.add_argument("--figures", type=Path, default=Path("docs/figures"))
    a = ap.parse_args(argv)
    runs = [json.loads(p.read_text()) for p in sorted(a.results.glob("*_k*.json")) if ".profile." not in p.name]
    head = ("| case | apex rise (cm) | re-simulated (cm) | distance (cm) | wind-up (s) | stored U (J) | motor work (J) | "
            + " | ".join(f"{k} (J)" for k in MECHS) + " | m g h / U |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    conv = []
    for r in runs:
        s = r["summary"]
        lab = f"{r['phase']} {r['actuator']}/{r['motor']} k{r['knots']}"
        base_resim = r["baseline"].get("apex_rise_m")
        print(_row(f"{lab}: baseline", s["baseline_predicted"], base_resim))
        ver = (s.get("verified") or {}).get("apex_rise_m")
        print(_row(f"{lab}: optimised ({s['solver']['iterations']} it., {s['solver']['status']})", s["predicted"], ver))
        stem = f"ocp_{r['phase']}_{r['actuator']}_{r['motor']}_k{r['knots']}"
        tr = {k: {kk: (np.asarray(vv) if isinstance(vv, list) else vv) for kk, vv in r[k].items()}
              for k in ("baseline", "optimised")}
        plot_ocp_trajectories({"ramp-and-release" if r["phase"] == "whole" else "release": tr["baseline"],
                               "optimised": tr["optimised"]}, a.figures / f"{stem}.png",
                              title=f"{r['phase']} jump, {r['actuator']}/{r['motor']}, {r['knots']} knots/phase")
        conv.append({"label": f"{r['phase']} {r['actuator']}/{r['motor']}", "knots": r["knots"],
                     "predicted_m": s["predicted"]["apex_rise_m"], "verified_m": ver})
    for r in runs:
        st = r["summary"].get("starts") or []
        if len(st) > 1:
            best = r["summary"].get("best_start")
            print(f"\nmulti-start: {r['phase']} {r['actuator']}/{r['motor']} k{r['knots']}, {len(st)} starts "
                  f"(seed {r['summary']['solver'].get('seed')}), best = start {None if best is None else best + 1}")
            print("| start | from | apex rise (cm) | iterations | feasible | status |")
            print("|---|---|---|---|---|---|")
            for i, x in enumerate(st):
                obj = x.get("objective")
                ok = obj is not None and np.isfinite(obj)
                print(f"| {i + 1}{' (best)' if i == best else ''} | {'plain release / ramp' if i == 0 else 'random'} | "
                      f"{f'{obj * 100:.2f}' if ok else '—'} | {x.get('iterations', '')} | {x.get('feasible')} | "
                      f"{_one_line(x.get('status') or x.get('error'))} |")
    labels = {c["label"] for c in conv}
    if any(sum(c["label"] == lab for c in conv) > 1 for lab in labels):
        plot_knot_convergence([c for c in conv if sum(d["label"] == c["label"] for d in conv) > 1],
                              a.figures / "ocp_knot_convergence.png", title="apex rise vs knots per phase")
        print("\n| problem | knots | apex rise (cm) | re-simulated (cm) |")
        print("|---|---|---|---|")
        for c in sorted(conv, key=lambda c: (c["label"], c["knots"])):
            if sum(d["label"] == c["label"] for d in conv) < 2:
                continue
            v = "" if c["verified_m"] is None else f"{c['verified_m'] * 100:.3f}"
            print(f"| {c['label']} | {c['knots']} | {c['predicted_m'] * 100:.3f} | {v} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
