"""Quick start: the robot of report table 2.2 from parameters to a simulated push-off, in ~20 lines.

Run ``python examples/quickstart.py``; ``tests/test_examples.py`` imports and runs :func:`main`.
"""

import numpy as np

import el_tensegrity as et
from el_tensegrity.sim import simulate
from el_tensegrity.statics import formfind


def main(duration: float = 0.05, mode: str = "interpreted") -> dict:
    params = et.preset("optimal")                        # report table 2.2, validated SI values
    ff = formfind(params, bc="contact")                  # equilibria on face {1, 3, 6}, on the contact ground
    model = et.build_model(fidelity="jointed", ground=True)
    p = model.parameters(params)
    q0 = ff.compressed.q                                 # the certified compressed shape (50 N·m held)
    x0 = np.r_[q0, np.zeros(model.nq)]
    res = simulate(model, p, x0, None, (0.0, duration), mode=mode)   # release: motors off at t = 0
    out = {
        "status": ff.status,
        "h_estimate_m": ff.h_estimate_m,
        "com_rise_m": float(res.com[-1, 2] - res.com[0, 2]),
        "power_balance_relative": res.power_balance_relative,
    }
    print(f"form finding: {ff.status}, U = {ff.U_J:.1f} J, θ = {ff.theta_deg:.1f}°, h estimate {ff.h_estimate_m:.2f} m")
    print(f"release: COM rises {out['com_rise_m'] * 100:.2f} cm in {duration} s, power balance "
          f"{out['power_balance_relative']:.1e} of the energy scale")
    return out


if __name__ == "__main__":
    main()
