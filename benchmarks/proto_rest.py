"""Prototype: the standard jump started from the contact-ground form finding instead of the 2 s settle.

Compares :func:`el_tensegrity.scenarios.rest_state` (drop from 5 mm, damping ×10, 2 s of IDAS) with
``el_tensegrity.statics.formfind(params, 0, bc="contact")`` (IPOPT on the same penalty ground, no
friction: the static equilibrium): wall time (first call builds the NLP), the rest shape, and the standard
jump's apex / clearance / flight time from each start (C driver, rtol 1e-6 / atol 1e-9).
Prints JSON lines.
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _speedlab as L  # noqa: E402


def main():
    warnings.simplefilter("ignore")
    from el_tensegrity.scenarios import rest_state
    from el_tensegrity.scenarios.jumps import _REST_CACHE
    from el_tensegrity.statics import formfind

    m, par, pv = L.model_and_params()
    x_settle = L.rest(m, pv)
    _REST_CACHE.clear()
    t0 = time.perf_counter()
    rest_state(m, pv)
    t_settle = time.perf_counter() - t0
    t0 = time.perf_counter()
    ff = formfind(par, 0, bc="contact")
    t_ff1 = time.perf_counter() - t0
    t0 = time.perf_counter()
    ff = formfind(par, 0, bc="contact")
    t_ff2 = time.perf_counter() - t0
    q_ff, v_ff = m.project(np.asarray(ff.relaxed.q, float).ravel(), np.zeros(m.nq), pv)
    x_ff = np.r_[q_ff, v_ff]
    com = lambda x: float(m.functions["com"](x[:m.nq], x[m.nq:], pv)[0][2])  # noqa: E731
    d = (x_ff[:m.nq] - x_settle[:m.nq]).reshape(-1, 3)
    print(json.dumps({"what": "rest state", "settle_wall_s": t_settle, "formfind_first_wall_s": t_ff1,
                      "formfind_warm_wall_s": t_ff2, "formfind_status": ff.status,
                      "com_z_settle_m": com(x_settle), "com_z_formfind_m": com(x_ff),
                      "max_node_dz_m": float(np.max(np.abs(d[:, 2]))), "max_node_dxy_m": float(np.max(np.abs(d[:, :2]))),
                      "settle_max_speed_m_s": float(np.max(np.abs(x_settle[m.nq:])))}), flush=True)
    _, _, _, _, lib, se = L.standard_setup()
    out = {}
    for name, x0 in (("settle", x_settle), ("formfind", x_ff)):
        r = L.run_driver(m, pv, x0, L.standard_chunks(m), lib, se, rtol=1e-6, atol=1e-9)
        out[name] = r
        print(json.dumps({"what": f"standard jump from the {name} rest state", "steps": r["nsteps"],
                          "apex_com_z_m": r["apex_com_z"], "apex_rise_m": r["apex_com_z"] - com(x0),
                          "clearance_m": r["clearance"], "flight_time_s": r["t_touchdown"] - r["t_takeoff"]}), flush=True)
    a, b = out["settle"], out["formfind"]
    print(json.dumps({"what": "formfind start vs settle start", "apex_rel": b["apex_com_z"] / a["apex_com_z"] - 1,
                      "clearance_rel": b["clearance"] / a["clearance"] - 1,
                      "flight_time_rel": (b["t_touchdown"] - b["t_takeoff"]) / (a["t_touchdown"] - a["t_takeoff"]) - 1}))


if __name__ == "__main__":
    main()
