"""Issue 2 figures: symbolic build time of each model and the cost of one dynamics evaluation (SX VM)."""

from __future__ import annotations

import time

import numpy as np

from run import median_time

import el_tensegrity as et
from el_tensegrity.fixtures import perturbed_state


def run(quick: bool) -> list[dict]:
    figs = []
    params = et.preset("optimal")
    repeat = 3 if quick else 7
    for fidelity in ("jointed", "lumped"):
        for ground in (False, True):
            tag = f"{fidelity}{'_ground' if ground else ''}"
            t_build = median_time(lambda: et.build_model(fidelity=fidelity, ground=ground), repeat=repeat)
            model = et.build_model(fidelity=fidelity, ground=ground)
            pv = model.parameters(params)
            q, v = perturbed_state(model, pv)
            x = np.r_[q, v]
            u = np.zeros(model.nu)
            ode = model["ode"]
            n = 200 if quick else 2000
            t_eval = median_time(lambda: ode(x, u, pv), repeat=repeat, number=n)
            # the SX virtual machine without the Python call overhead: map over a batch in one call
            batch = 500
            fm = ode.map(batch)
            X = np.tile(x[:, None], (1, batch))
            t_vm = median_time(lambda: fm(X, u, pv), repeat=repeat) / batch
            figs += [
                {"name": f"build_s_{tag}", "value": t_build, "unit": "s"},
                {"name": f"ode_eval_us_{tag}_python_call", "value": t_eval * 1e6, "unit": "us"},
                {"name": f"ode_eval_us_{tag}_vm", "value": t_vm * 1e6, "unit": "us",
                 "baseline": t_eval * 1e6, "ratio": t_eval / t_vm},
                {"name": f"ode_instructions_{tag}", "value": ode.n_instructions(), "unit": "SX instructions"},
            ]
    return figs
