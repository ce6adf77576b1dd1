"""The effect of writing the motor envelope into the dynamics on plain simulation (docs/ocp.md, "The motor envelope").

    python ocp/envelope_effect.py

Runs the standard jump (0.5 s ramp to 50 N·m on the jumping pair, 1 s hold, release) and the form-found rest state
on the default model (``motor_envelope=False``: the applied torque is the command) and on its twin with the
envelope in the dynamics, and prints both apexes and the largest difference of the rest states.
"""

from __future__ import annotations

import numpy as np

import el_tensegrity as et
from el_tensegrity.scenarios.jumps import rest_state, standard_jump


def main() -> int:
    params = et.preset("optimal")
    out = {}
    for env in (False, True):
        m = et.build_model(ground=True, motor_envelope=env)
        x_rest = rest_state(m, m.parameters(params))
        _, met = standard_jump(m, params, progress=False)
        out[env] = (np.asarray(x_rest, float), float(met["apex_rise_m"]), met.get("power_balance_relative"))
        print(f"motor_envelope={env}: standard-jump apex rise {met['apex_rise_m'] * 100:.3f} cm, power balance "
              f"{met.get('power_balance_relative')}")
    print(f"apex difference {(out[True][1] - out[False][1]) * 1000:+.2f} mm; rest state difference "
          f"{np.max(np.abs(out[True][0] - out[False][0])):.3g} (max |Δx|)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
