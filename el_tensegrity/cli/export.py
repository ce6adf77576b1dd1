"""``el-tensegrity export DIR``: the model as a C library + header + .casadi files + manifest, or as MJCF."""

from __future__ import annotations

from ._common import PhysicsError, add_params_arguments, check_output, describe_params, load_params

NAME = "export"
HELP = ("export the model for use without Python: compiled C library, header, sources, .casadi files and a "
        "JSON manifest (--format c), or a MuJoCo model (--format mjcf)")

_TOPOLOGIES = ("icosahedron", "prism")
_REST_SOURCE = {"formfind": "static equilibrium on the rest face without roll springs (el_tensegrity.statics), "
                            "lifted by the contact radius",
                "reference": "reference configuration on the rest face, lifted by the contact radius"}


def add_arguments(ap) -> None:
    ap.add_argument("directory", metavar="DIR", help="export directory (created; an existing non-empty one is "
                    "refused unless --force and it holds an earlier export)")
    ap.add_argument("--format", default="c", choices=["c", "mjcf"], help="c (default): shared library, header, "
                    "sources, .casadi files, manifest; mjcf: robot.xml for MuJoCo")
    add_params_arguments(ap)
    ap.add_argument("--topology", default="icosahedron", choices=_TOPOLOGIES, help="icosahedron (the 6-leg "
                    "robot, default) or prism (the 3-leg prism, small)")
    ap.add_argument("--ground", default=True, action="store_true", help="include the ground contact (default)")
    ap.add_argument("--no-ground", dest="ground", action="store_false", help="free space: no ground, no member "
                    "contact (a smaller library, compiled in seconds instead of minutes)")
    ap.add_argument("--functions", metavar="NAMES", help="comma-separated model Functions to export (default "
                    "all; e.g. ode,dynamics,energy); --format c only")
    ap.add_argument("--no-jacobians", dest="jacobians", action="store_false", help="do not compile the ode's "
                    "derivatives (jac_ode, fwd1_ode, adj1_ode); --format c only")
    ap.add_argument("--rest", default="formfind", choices=["formfind", "reference"], help="--format mjcf: the "
                    "pose of the bodies at qpos0: the static equilibrium on the rest face of the MuJoCo robot "
                    "(roll springs removed, default) or the reference configuration (legs at their rest angle)")
    ap.add_argument("--force", action="store_true", help="replace DIR if it holds an earlier export")


def _rest_pose(model, params, how: str):
    """The MJCF's rest pose: the relaxed static equilibrium on the topology's rest face with the roll springs
    and dampers removed (MuJoCo cannot represent them: its legs roll freely), lifted by the contact spheres'
    radius; or the reference configuration on the rest face."""
    import numpy as np

    from ..codegen.mjcf import DROPPED
    from ..statics.formfind import solve_equilibrium

    p = model.parameters(params)
    r = float(model.layout.unpack(p)["bar_radius"][0])
    if how == "reference":
        q = model.reference_configuration(p, face=model.topology.rest_face)
    else:
        zero = {k: np.zeros(model.topology.n_legs) for k in DROPPED}
        eq = solve_equilibrium(params, bc="contact" if model.ground else "support", overrides=zero, model=model)
        if eq.status != "converged":
            raise PhysicsError(f"--rest formfind: the static equilibrium did not converge ({eq.status}: "
                               f"{eq.message}); use --rest reference", "not converged")
        q = eq.q
    q = np.array(q, float).reshape(-1, 3)
    q[:, 2] += r  # the contact spheres (radius bar_radius) rest on the plane where the model's nodes did
    return q.ravel()


def run(args) -> int:
    from ..codegen.export import ExportError, export
    from ..model import build_model
    from ..topology import icosahedron, prism

    params = load_params(args)
    check_output(args.directory, "DIR", directory=True)
    topology = icosahedron() if args.topology == "icosahedron" else prism(legs=True)
    if args.format == "mjcf" and args.fidelity != "jointed":
        raise ValueError(f"--fidelity {args.fidelity} is not allowed with --format mjcf: a MuJoCo leg is two "
                         f"bodies and a hinge, the jointed model")
    model = build_model(topology, args.fidelity, ground=args.ground)
    source = describe_params(args).removeprefix("parameters: ")
    if args.format == "c":
        names = None
        if args.functions:
            names = [n.strip() for n in args.functions.split(",") if n.strip()]
        man = export(model, args.directory, params, functions=names, jacobians=args.jacobians,
                     force=args.force, params_source=source)
    else:
        if args.functions or not args.jacobians:
            raise ExportError("--functions / --no-jacobians are not allowed with --format mjcf")
        man = export(model, args.directory, params, format="mjcf", force=args.force, params_source=source,
                     q=_rest_pose(model, params, args.rest), rest_source=_REST_SOURCE[args.rest])
    what = (f"{len(man['functions'])} functions in {man['library']['file']}" if man["kind"] == "c"
            else man["file"])
    print(f"el-tensegrity export: wrote {what} of the {model.fidelity} {topology.name} model"
          f"{' with ground' if model.ground else ''} to {man['directory']} (manifest.json)")
    return 0
