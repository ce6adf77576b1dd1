"""``el-tensegrity formfind``: relaxed and compressed static equilibria, certificate and jump estimate."""

from __future__ import annotations

from ..statics.faces import BCS
from ._common import (add_bounds_arguments, add_params_arguments, check_output, describe_params, load_params, number,
                      params_source, run_limits, write_json_atomic)

NAME = "formfind"
HELP = ("static equilibrium standing on a face (relaxed and with the motor torque on the jumping pair): joint "
        "angles, jumping angle, clearance, energies, certificate, U and h = U sin(theta)/(m g)")


def parse_face(text):
    """``"i,j,k"`` (0-based node indices) → tuple; errors name the option."""
    try:
        face = tuple(int(s) for s in str(text).split(","))
    except ValueError:
        raise ValueError(f"--face = {text!r} is not allowed: give three comma-separated 0-based node indices, "
                         f"e.g. 0,2,5 (= report nodes 1,3,6)") from None
    if len(face) != 3:
        raise ValueError(f"--face = {text!r} is not allowed: give exactly three node indices, e.g. 0,2,5")
    return face


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    ap.add_argument("--torque", type=number(unit="N·m"), default=None, metavar="N·m",
                    help="motor torque on each leg of the jumping pair (> 0 closes the joint; default: the "
                         "parameter set's motor_torque_Nm; 0 = relaxed state only)")
    ap.add_argument("--face", default=None, metavar="i,j,k",
                    help="rest face as 0-based node indices (report label − 1); default: the structure's rest "
                         "face, 0,2,5 = report nodes 1,3,6 for the icosahedron, an open face (2-legged jumping "
                         "mode on legs 1–7 and 6–12)")
    ap.add_argument("--bc", default="support", choices=list(BCS),
                    help="support: the report's boundary condition (face nodes held at z = 0); contact: the "
                         "model's penalty ground (default support)")
    ap.add_argument("--json", metavar="PATH", help="write the full result as JSON (atomically)")
    add_bounds_arguments(ap, steps=False)


def _figure(res, value: float, fmt: str) -> str:
    """A derived figure, or ``n/a (<status>)`` when the result is not valid (a collapsed / failed state)."""
    return fmt.format(value) if res.valid else f"n/a ({res.status})"


def run(args) -> int:
    from ..sim.limits import interrupt_at_deadline
    from ..statics import formfind

    params = load_params(args)
    face = None if args.face is None else parse_face(args.face)
    if args.torque is not None and abs(args.torque) > params.motor_torque_limit_Nm:
        raise ValueError(f"--torque = {args.torque!r} N·m is not allowed: |torque| must be <= "
                         f"motor_torque_limit_Nm = {params.motor_torque_limit_Nm!r} N·m")
    if args.json:
        check_output(args.json, "--json")
    with run_limits(args):
        with interrupt_at_deadline("formfind"):  # IPOPT polls for the alarm's interrupt in its iterations
            res = formfind(params, args.torque, fidelity=args.fidelity, bc=args.bc, face=face)
    r, c = res.relaxed, res.compressed
    face = r.face
    labels = r.leg_labels
    pair = (f", jumping pair legs {' and '.join(labels[k] for k in res.jumping_legs)}" if res.jumping_legs else "")
    print(f"form finding: {args.fidelity} legs, bc {args.bc}, face {face} (report nodes "
          f"{[i + 1 for i in face]}){pair}, overall status: {res.status}")
    print(f"  {describe_params(args)}")
    for nm, s in (("relaxed", r), ("compressed", c)):
        if s is None:
            continue
        ce = s.certificate
        print(f"  {nm:10s} status {s.status}" + (f" ({s.message})" if s.message else ""))
        print(f"    joint angles [deg] " + ", ".join(f"{lb}: {a:.2f}" for lb, a in zip(labels, s.joint_angles_deg)))
        th = "n/a (closed face)" if s.theta_deg is None else f"{s.theta_deg:.2f} deg"
        print(f"    COM height {s.com_height_m:.4f} m, jumping angle {th}, joint clearance "
              f"{s.joint_clearance_m * 1e3:.1f} mm, slack cables {int(s.cable_slack.sum())}")
        print(f"    certificate: residual {ce['residual_N']:.1e} N, min eigenvalue of the reduced Hessian "
              f"{ce['min_eigenvalue']:.4g} N/m ({'stable' if ce['stable'] else 'NOT stable'}), "
              f"{'prestressed' if ce['prestressed'] else 'NOT prestressed'}")
    if c is not None:
        t = res.U_terms_J
        if res.valid:
            print(f"  U = dE_torsion + dE_cable = {t['torsion']:.3f} + {t['cable']:.3f} = {res.U_J:.3f} J "
                  f"(motor work {res.motor_work_J:.3f} J, dE_gravity {t['gravity']:.3f} J)")
        else:
            print(f"  U = {_figure(res, res.U_J, '{:.3f} J')}: no stored energy is reported for a "
                  f"{res.status} state")
        print(f"  h = U sin(theta) / (m g) = {_figure(res, res.h_estimate_m, '{:.3f} m')}  (m = {c.mass_kg:.3f} kg)")
    if args.json:
        data = res.to_dict()
        data["params"] = params.to_dict()
        data["params_source"] = params_source(args)
        data["fidelity"], data["bc"], data["face"] = args.fidelity, args.bc, list(face)
        write_json_atomic(args.json, data)
        print(f"  wrote {args.json}")
    return 0 if res.status == "converged" else 1
