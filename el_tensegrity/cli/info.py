"""``el-tensegrity info``: model summary and a passive energy-conservation check.

Exit code 1 when the check fails: the relative energy drift of the passive, undamped run above
``--energy-tol`` or its largest rigid-member constraint error above ``--constraint-tol`` (the JSON's
``checks`` says which), or when the run reaches a bound (``--max-wall``, ``--max-steps-per-second``).
"""

from __future__ import annotations

from ._checks import check as check_, report, summary_line
from ._common import (add_bounds_arguments, add_params_arguments, check_output, describe_params, load_params,
                      number, params_source, run_limits, write_json_atomic)

#: Default tolerances: the passive run (CVODES Adams, rtol 1e-11) conserves energy to ~1e-10 and the rigid
#: half-bar lengths to ~1e-11 m over 1 s; the model tests hold both to these bounds.
ENERGY_DRIFT_TOL = 1e-8
CONSTRAINT_TOL_M = 1e-9
#: Allowed ranges of the tolerances: below the lower end the check cannot pass in double precision (the
#: passive run itself drifts ~1e-11), above the upper end it checks nothing.
ENERGY_TOL_RANGE = (1e-14, 1e-2)
CONSTRAINT_TOL_RANGE_M = (1e-15, 1e-3)
MAX_DURATION_S = 1000.0

NAME = "info"
HELP = "print the model summary (nodes, members, masses, lengths, state size) and a 1 s passive energy check"


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    ap.add_argument("--duration", type=number(0, MAX_DURATION_S, lo_open=True, unit="s"), default=1.0,
                    help=f"energy-check duration, s (default 1; at most {MAX_DURATION_S:g})")
    ap.add_argument("--energy-tol", type=number(*ENERGY_TOL_RANGE), default=ENERGY_DRIFT_TOL,
                    help=f"relative energy drift allowed in the passive check (default {ENERGY_DRIFT_TOL:g}, "
                         f"range {ENERGY_TOL_RANGE[0]:g}..{ENERGY_TOL_RANGE[1]:g}); above it the exit code is 1")
    ap.add_argument("--constraint-tol", type=number(*CONSTRAINT_TOL_RANGE_M, unit="m"), default=CONSTRAINT_TOL_M,
                    help=f"largest rigid-member constraint error allowed, m (default {CONSTRAINT_TOL_M:g}, range "
                         f"{CONSTRAINT_TOL_RANGE_M[0]:g}..{CONSTRAINT_TOL_RANGE_M[1]:g}); above it the exit code is 1")
    ap.add_argument("--json", metavar="PATH", help="also write the summary as JSON")
    add_bounds_arguments(ap)


def summary(params, fidelity: str = "jointed", duration: float = 1.0, energy_tol: float = ENERGY_DRIFT_TOL,
            constraint_tol: float = CONSTRAINT_TOL_M) -> dict:
    from ..sim.integrate import energy_check
    from ..model import build_model
    from ..topology import icosahedron

    topo = icosahedron()
    model = build_model(topo, fidelity)
    p = model.parameters(params)
    check = energy_check(model, p, duration=duration)
    out = {
        "fidelity": fidelity,
        "topology": topo.summary(),
        "n_model_nodes": model.n_nodes,
        "n_coordinates": model.nq,
        "n_states": model.nx,
        "n_constraints": model.n_constraints,
        "n_parameters": model.layout.size,
        "total_mass_kg": params.total_mass_kg(topo.n_legs),
        "leg_mass_kg": params.leg_mass_kg,
        "bar_mass_kg": params.bar_mass_kg,
        "half_bar_length_m": params.half_bar_length_m,
        "rest_end_distance_m": params.rest_end_distance_m,
        "cable_rest_length_m": params.cable_rest_length_effective_m,
        "ode_instructions": model["ode"].n_instructions(),
        "energy_drift_rel": check["energy_drift_rel"],
        "energy_check": check,
        "checks": {"energy_drift_rel": check_(check["energy_drift_rel"], energy_tol),
                   "constraint_error_max_m": check_(check["constraint_error_max_m"], constraint_tol)},
        "params": params.to_dict(),
    }
    return out


def run(args) -> int:
    params = load_params(args)
    if args.json:
        check_output(args.json, "--json")
    with run_limits(args):
        s = summary(params, args.fidelity, args.duration, args.energy_tol, args.constraint_tol)
    s["params_source"] = params_source(args)
    t = s["topology"]
    print(f"el_tensegrity model: {t['name']} ({s['fidelity']} legs)")
    print(f"  {describe_params(args)}")
    print(f"  nodes {t['n_nodes']} end + {s['n_model_nodes'] - t['n_nodes']} joint; legs {t['n_legs']}, "
          f"cables {t['n_cables']}, parallel pairs {t['parallel_pairs']}")
    print(f"  faces: {t['n_closed_faces']} closed, {t['n_open_faces']} open")
    print(f"  state size {s['n_states']} (q {s['n_coordinates']}, v {s['n_coordinates']}), "
          f"{s['n_constraints']} rigid-rod constraints, {s['n_parameters']} runtime parameters")
    print(f"  mass: bar {s['bar_mass_kg']:.4f} kg, leg {s['leg_mass_kg']:.4f} kg, total {s['total_mass_kg']:.3f} kg")
    print(f"  lengths: half-bar {s['half_bar_length_m']:.4f} m, rest end distance {s['rest_end_distance_m']:.4f} m,"
          f" cable rest length {s['cable_rest_length_m']:.5f} m (eq 2.4)")
    c = s["energy_check"]
    print(f"  passive energy check over {c['duration_s']} s: relative drift {c['energy_drift_rel']:.2e}, "
          f"max constraint error {c['constraint_error_max_m']:.2e} m ({c['n_steps']} steps, {c['wall_time_s']:.2f} s)")
    print(summary_line(s["checks"]))
    if args.json:
        write_json_atomic(args.json, s)
        print(f"  wrote {args.json}")
    return report(NAME, s["checks"])
