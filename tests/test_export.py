"""Exported dynamics (el_tensegrity.codegen.export, ``el-tensegrity export``): the manifest describes every
Function, the library, the header, the sources and the .casadi files agree with the model, and the C example
in examples/c, built with the system compiler, reproduces Python to 1e-12 (one evaluation, the Jacobian and a
stepped trajectory).

The default run exports the lumped 3-leg prism (a library of the issue's Functions that compiles in a few
seconds) into a private cache; the robot with ground contact (minutes of gcc) is a slow test.
"""

from __future__ import annotations

import ctypes
import json
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.params.layout import ENTRY_KINDS
from el_tensegrity.codegen import cache_key
from el_tensegrity.codegen import export as E
from el_tensegrity.codegen.key import DEFAULT_DERIVATIVES
from el_tensegrity.fixtures import perturbed_state

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "c"
#: The Functions issue 12 names (dynamics and its Jacobian, mass matrix, forces, energies, constraints, ...).
NAMES = ["ode", "dynamics", "mass_matrix", "forces", "energy", "constraint_residual", "constraint_jacobian",
         "joint_angles", "com"]


def _cc():
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


CC = _cc()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc or clang) on PATH: the exported library "
                                                 "and the C example cannot be built")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def prism():
    return et.build_model(et.prism(legs=True), "lumped")


@pytest.fixture(scope="module")
def exported(prism, cache, tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler on PATH: cannot compile the model library")
    out = tmp_path_factory.mktemp("exports") / "prism"
    man = E.export(prism, out, "optimal", functions=NAMES, cache=cache, progress=False)
    return out, man


def _states(model, p, n=3, seed=0):
    rng = np.random.default_rng(seed)
    q0 = model.reference_configuration(p)
    for _ in range(n):
        yield (q0 + rng.normal(scale=0.005, size=model.nq), rng.normal(scale=0.3, size=model.nq),
               rng.normal(scale=1.0, size=model.nu))


def _args(f, q, v, u, p):
    values = {"x": np.r_[q, v], "q": q, "v": v, "u": u, "p": p}
    return [values[f.name_in(i)] for i in range(f.n_in())]


def _close(a, b, rtol=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(1.0, float(np.max(np.abs(b), initial=0.0)))
    err = float(np.max(np.abs(a - b), initial=0.0))
    assert err <= rtol * scale, f"max |Δ| = {err:.3g} > {rtol:g} × {scale:.3g}"
    return err / scale


# ---------------------------------------------------------------------------------------------- manifest
def test_manifest_describes_every_function_input_and_output(exported, prism):
    out, man = exported
    assert man == {**json.loads((out / "manifest.json").read_text()), "directory": str(out)}
    assert man["format"] == E.EXPORT_FORMAT and man["format_version"] == 1 and man["kind"] == "c"
    assert man["casadi_version"] == ca.__version__ and man["package_version"] == et.__version__
    assert man["cache_key"] == cache_key(prism, NAMES, derivatives=DEFAULT_DERIVATIVES)
    assert man["compiler"]["flags"] and man["compiler"]["identity"]
    assert man["function_names"] == NAMES + ["jac_ode", "fwd1_ode", "adj1_ode"]
    assert sorted(man["functions"]) == sorted(man["function_names"])
    lay = man["layouts"]
    assert lay["q"] == [f"q_{n}_{c}" for n in prism.node_names for c in "xyz"]
    assert lay["x"] == lay["q"] + lay["v"] and lay["u"] == ["u_leg1", "u_leg2", "u_leg3"]
    assert lay["legs"] == list(prism.topology.leg_labels) and len(lay["cables"]) == prism.topology.n_cables
    jac = prism.functions["ode"].jacobian()
    for name, entry in man["functions"].items():
        f = prism.functions[name] if entry["kind"] == "model" else {"jacobian": jac, "forward":
                                                                    prism.functions["ode"].forward(1),
                                                                    "reverse": prism.functions["ode"].reverse(1)}[entry["kind"]]
        for side, n_io, sp, nm in (("inputs", f.n_in(), f.sparsity_in, f.name_in),
                                   ("outputs", f.n_out(), f.sparsity_out, f.name_out)):
            ios = entry[side]
            assert [io["name"] for io in ios] == [nm(i) for i in range(n_io)], (name, side)
            for i, io in enumerate(ios):
                s = sp(i)
                assert io["shape"] == [s.size1(), s.size2()] and io["nnz"] == s.nnz()
                assert io["dense"] == s.is_dense()
                if not s.is_dense():
                    assert io["sparsity"]["colind"] == list(s.colind()) and io["sparsity"]["row"] == list(s.row())
                rows, cols = io["layout"]  # every named layout has the size of the axis it labels
                assert rows is None or len(lay[rows]) == s.size1(), (name, io["name"], rows)
                assert cols is None or len(lay[cols]) == s.size2(), (name, io["name"], cols)
        assert min(entry["work"].values()) >= 0
    ode = man["functions"]["ode"]
    assert [io["layout"][0] for io in ode["inputs"]] == ["x", "u", "p"] and ode["outputs"][0]["layout"][0] == "x"
    assert man["functions"]["mass_matrix"]["outputs"][0]["layout"] == ["q", "q"]
    assert man["functions"]["jac_ode"]["outputs"][0]["layout"] == ["x", "x"]  # jac_xdot_x
    assert man["functions"]["dynamics"]["outputs"][0]["layout"] == ["q", None]


def test_manifest_parameters_and_motors(exported, prism):
    out, man = exported
    p = prism.parameters(et.preset("optimal"))
    entries = man["parameters"]["entries"]
    assert [e["name"] for e in entries] == prism.layout.names() == man["layouts"]["p"]
    assert np.array_equal([e["value"] for e in entries], p)
    assert np.array_equal(E.read_vector(out / "p.txt"), p)  # 17 digits: read back exactly
    assert all(e["unit"] and e["kind"] in ENTRY_KINDS for e in entries)
    assert man["parameters"]["source"] == "preset optimal"
    assert et.load_toml(out / "params.toml") == et.preset("optimal")
    assert [m["leg"] for m in man["motors"]] == list(prism.topology.leg_labels)
    assert all("closes" in m["sign"] for m in man["motors"])
    x0 = E.read_vector(out / "x0.txt")
    q0 = prism.reference_configuration(p, face=prism.topology.rest_face)
    assert np.array_equal(x0, np.r_[q0, np.zeros(prism.nq)]) and abs(q0[2::3].min()) < 1e-12


# ---------------------------------------------------------------------------------------------- library
def test_library_header_and_casadi_files_agree_with_the_model(exported, prism):
    out, man = exported
    lib = ctypes.CDLL(str(out / E.LIBRARY))
    for name in man["functions"]:
        for suffix in E.API_SUFFIXES:
            assert hasattr(lib, name + suffix), f"{name + suffix} is declared in the header but not in the library"
    header = (out / E.HEADER).read_text()
    for name in man["functions"]:
        assert f"int {name}(const casadi_real** arg" in header and f"int {name}_work(" in header
    # the header is valid C and matches the library's symbols: a program calling every function links
    calls = "\n".join(f"  n += {n}_n_in() + {n}_work(&a, &b, &c, &d);" for n in man["functions"])
    prog = out.parent / "use_header.c"
    prog.write_text(f'#include "{E.HEADER}"\nint main(void) {{ casadi_int a, b, c, d; long long n = 0;\n{calls}\n'
                    f"  return n > 0 ? 0 : 1; }}\n")
    exe = out.parent / "use_header"
    subprocess.run([CC, "-std=c99", "-Wall", "-Werror", "-I", str(out), str(prog), "-o", str(exe),
                    str(out / E.LIBRARY), f"-Wl,-rpath,{out}"], check=True, capture_output=True)
    assert subprocess.run([str(exe)]).returncode == 0
    # compiled library and self-contained .casadi files against the interpreted Functions
    p = prism.parameters(et.preset("optimal")) * np.random.default_rng(3).uniform(0.95, 1.05, prism.layout.size)
    imp = ca.Importer(str(out / E.LIBRARY), "dll")
    worst = 0.0
    for name in NAMES:
        f, ext = prism.functions[name], ca.external(name, imp)
        loaded = ca.Function.load(str(out / man["functions"][name]["casadi_file"]))
        assert loaded.is_a("SXFunction")  # interpreted, no reference to a library
        for q, v, u in _states(prism, p):
            ref, com, ser = f(*_args(f, q, v, u, p)), ext(*_args(f, q, v, u, p)), loaded(*_args(f, q, v, u, p))
            for a, b, c in zip(*(r if isinstance(r, (list, tuple)) else [r] for r in (ref, com, ser))):
                worst = max(worst, _close(ca.DM(b).full(), ca.DM(a).full()))
                assert np.array_equal(ca.DM(c).full(), ca.DM(a).full())
    assert worst <= 1e-12


@needs_cc
@pytest.mark.slow
def test_sources_rebuild_the_library(exported, prism, tmp_path):
    """``cc -O1 -fPIC -shared src/*.c -lm`` (the build line of docs/export.md) gives the same numbers."""
    out, man = exported
    srcs = sorted(str(out / s) for s in man["library"]["sources"])
    lib = tmp_path / "rebuilt.so"
    subprocess.run([CC, *man["compiler"]["flags"], "-fPIC", "-shared", *srcs, "-o", str(lib), "-lm"], check=True)
    a, b = ca.Importer(str(lib), "dll"), ca.Importer(str(out / E.LIBRARY), "dll")
    p = prism.parameters(et.preset("optimal"))
    q, v, u = next(_states(prism, p))
    for name in man["functions"]:
        fa, fb = ca.external(name, a), ca.external(name, b)
        args = [np.r_[q, v] if fa.name_in(i) == "x" else
                {"q": q, "v": v, "u": u, "p": p}.get(fa.name_in(i), np.ones(fa.sparsity_in(i).shape))
                for i in range(fa.n_in())]
        for ra, rb in zip(fa.call(args), fb.call(args)):
            assert np.array_equal(ca.DM(ra).full(), ca.DM(rb).full()), name


# ---------------------------------------------------------------------------------------------- C example
def _build_example(tmp_path) -> Path:
    exe = tmp_path / "step_model"
    subprocess.run([CC, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-o", str(exe),
                    str(EXAMPLE / "step_model.c"), "-ldl", "-lm"], check=True, capture_output=True, text=True)
    return exe


def _run_example(exe, out, T, h, x0_file=None) -> dict:
    cmd = [str(exe), str(out), repr(T), repr(h)] + ([str(x0_file)] if x0_file else [])
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    rec: dict = {}
    for line in res.stdout.splitlines():
        tag, *vals = line.split()
        rec.setdefault(tag, []).append(np.array(vals, float))
    return rec


def _rk4_python(model, x, p, T, h):
    """The example's scheme with the model's interpreted Functions: x += h/6 (k1 + 2k2 + 2k3 + k4), u = 0;
    the energy at the same steps."""
    f, energy = model.functions["ode"], model.functions["energy"]
    u = np.zeros(model.nu)
    n = int(T / h + 0.5)
    every = max(n // 10, 1)
    energies = []

    def F(y):
        return f(y, u, p).full().ravel()

    for k in range(n + 1):
        if k % every == 0 or k == n:
            energies.append((k * h, float(energy(x[:model.nq], x[model.nq:], p)[-1])))
        if k == n:
            break
        k1 = F(x)
        k2 = F(x + 0.5 * h * k1)
        k3 = F(x + 0.5 * h * k2)
        k4 = F(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x, np.array(energies)


def _check_example(exe, out, model, T, h, tmp_path, seed=1):
    """The example's dynamics, Jacobian, energies and final state against Python, from a random state."""
    man = json.loads((out / "manifest.json").read_text())
    p = E.read_vector(out / "p.txt")
    # a random state on the constraints, the legs pulled off their stops (the reference shape has them at
    # the rest angle = the stop, where the barrier is steep), the lowest node on the ground
    q, v = perturbed_state(model, p, seed=seed, scale=0.002, speed=0.2, compress=0.97)
    q[2::3] -= q[2::3].min()
    x0 = np.r_[q, v]
    x0_file = tmp_path / "x0_random.txt"
    x0_file.write_text("".join(f"{v:.17g}\n" for v in x0))
    rec = _run_example(exe, out, T, h, x0_file)
    assert rec["sizes"][0].tolist() == [model.nx, model.nu, model.layout.size]
    u = np.zeros(model.nu)
    xdot = model.functions["ode"](x0, u, p).full().ravel()
    figures = {"xdot0": _close(rec["xdot0"][0], xdot)}
    if "jac_ode" in man["functions"]:
        J = model.functions["ode"].jacobian()(x0, u, p, xdot)[0]  # jac_xdot_x
        assert rec["jac_nnz"][0][0] == J.nnz()
        figures["jac"] = _close(rec["jac"][0], np.array(J.nonzeros()))
    xT, energies = _rk4_python(model, x0, p, T, h)
    assert np.array_equal(np.vstack(rec["energy"])[:, 0], energies[:, 0])
    figures["energy"] = _close(np.vstack(rec["energy"])[:, 1], energies[:, 1])
    figures["xT"] = _close(rec["xT"][0], xT)
    return figures, rec


@needs_cc
def test_c_example_matches_python(exported, prism, tmp_path):
    out, _ = exported
    exe = _build_example(tmp_path)
    figures, rec = _check_example(exe, out, prism, T=0.01, h=1e-4, tmp_path=tmp_path)
    assert max(figures.values()) <= 1e-12, figures


@needs_cc
def test_c_example_conserves_energy_without_damping(prism, cache, tmp_path):
    """Undamped, the example's RK4 keeps the model's total energy (a check of the C loop, not only of
    agreement with Python): relative drift below 1e-6 over 20 ms at h = 1e-5 s."""
    params = et.preset("optimal")
    out = tmp_path / "undamped"
    man = E.export(prism, out, params, functions=["ode", "energy"], jacobians=False, cache=cache, progress=False)
    assert "jac_ode" not in man["functions"] and not man["jacobians"]
    p = prism.undamped(prism.parameters(params))
    (out / "p.txt").write_text("".join(f"{v:.17g}\n" for v in p))
    rec = _run_example(_build_example(tmp_path), out, 0.02, 1e-5)
    E_t = np.vstack(rec["energy"])[:, 1]
    assert np.ptp(E_t) < 1e-6 * abs(E_t[0])
    assert "jac" not in rec


# ---------------------------------------------------------------------------------------------- directory
def _mjcf(model, out, **kw):
    return E.export(model, out, "optimal", format="mjcf", progress=False, **kw)


@pytest.fixture(scope="module")
def free_prism():
    return et.build_model(et.prism(legs=True))


def test_directory_is_refused_replaced_and_written_atomically(free_prism, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    man = _mjcf(free_prism, out)  # an empty directory is fine
    assert (out / "robot.xml").is_file() and man["directory"] == str(out)
    with pytest.raises(E.ExportError, match=r"directory = .* not empty; pass force=True \(--force\)"):
        _mjcf(free_prism, out)
    (out / "stale.txt").write_text("left from before")
    _mjcf(free_prism, out, force=True)
    assert (out / "robot.xml").is_file() and not (out / "stale.txt").exists()  # replaced as a whole
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("not an export")
    with pytest.raises(E.ExportError, match="holds no el_tensegrity export"):
        _mjcf(free_prism, other, force=True)
    assert (other / "notes.txt").read_text() == "not an export"
    (tmp_path / "file").write_text("x")
    with pytest.raises(E.ExportError, match="not a directory"):
        _mjcf(free_prism, tmp_path / "file")
    with pytest.raises(E.ExportError, match="parent directory does not exist"):
        _mjcf(free_prism, tmp_path / "no" / "such")
    # a failure while writing leaves neither a half export nor a temporary directory, and keeps the old one
    import el_tensegrity.codegen.mjcf as M

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(M, "mjcf_model", boom)
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(RuntimeError, match="disk full"):
        _mjcf(free_prism, out, force=True)
    with pytest.raises(RuntimeError, match="disk full"):
        _mjcf(free_prism, tmp_path / "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert json.loads((out / "manifest.json").read_text())["kind"] == "mjcf"


def test_bad_options_name_the_option(free_prism, prism, tmp_path):
    cases = [
        (dict(format="fmu"), r"format = 'fmu' is not allowed: choose one of \('c', 'mjcf'\)"),
        (dict(functions=["ode", "bogus"]), r"functions = \['bogus'\] is not allowed"),
        (dict(jacobians="yes"), r"jacobians = 'yes' is not allowed"),
        (dict(derivatives={"ode": ("hess",)}), r"derivatives\['ode'\] = \['hess'\] is not allowed"),
        (dict(q=np.zeros(3)), r"q is not allowed with format = 'c'"),
        (dict(format="mjcf", functions=["ode"]), "functions / derivatives are not allowed with format = 'mjcf'"),
    ]
    for kw, msg in cases:
        with pytest.raises(E.ExportError, match=msg):
            E.export(free_prism, tmp_path / "x", **kw)
    with pytest.raises(E.ExportError, match="params = 'nope.toml' is not allowed"):
        E.export(free_prism, tmp_path / "x", "nope.toml")
    with pytest.raises(E.ExportError, match="model = .* is not allowed"):
        E.export("model", tmp_path / "x")
    with pytest.raises(ValueError, match="fidelity = 'lumped' is not allowed for the MJCF export"):
        E.export(prism, tmp_path / "x", format="mjcf")
    assert not (tmp_path / "x").exists()


def test_cli_export(prism, cache, exported, tmp_path, monkeypatch, capsys):
    from el_tensegrity.cli import main

    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(cache))
    out = tmp_path / "cli"
    # the same model and Functions as the fixture: a cache hit, no compiler
    assert main(["export", str(out), "--topology", "prism", "--fidelity", "lumped", "--no-ground",
                 "--functions", ",".join(NAMES)]) == 0
    man = json.loads((out / "manifest.json").read_text())
    assert man["cache_key"] == exported[1]["cache_key"]
    assert man["library"]["sha256"] == exported[1]["library"]["sha256"]
    assert "wrote 12 functions" in capsys.readouterr().out
    assert main(["export", str(out), "--topology", "prism", "--no-ground", "--format", "mjcf"]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "m"), "--topology", "prism", "--no-ground", "--format", "mjcf",
                 "--rest", "reference"]) == 0
    assert json.loads((tmp_path / "m" / "manifest.json").read_text())["rest_pose"]["source"].startswith("reference")
    assert main(["export", str(tmp_path / "y"), "--format", "mjcf", "--fidelity", "lumped"]) == 2
    assert "--fidelity lumped is not allowed with --format mjcf" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- the robot
@needs_cc
@pytest.mark.slow
def test_robot_with_ground_export_and_c_example(tmp_path_factory, tmp_path):
    """The simulation model (jointed icosahedron with ground and member contact), every Function and the
    ode's derivatives: the C example reproduces Python to 1e-12 (dynamics, Jacobian, 5 ms of RK4)."""
    model = et.build_model(ground=True)
    out = tmp_path / "robot"
    man = E.export(model, out, "optimal", cache=tmp_path_factory.mktemp("robot-cache"), progress=False)
    assert len(man["functions"]) == len(model.functions) + 3
    assert man["sizes"] == {"nq": 54, "nx": 108, "nu": 6, "np": model.functions["dynamics"].numel_in("p"), "n_nodes": 18,
                            "n_constraints": 12, "n_legs": 6, "n_cables": 24}
    assert man["functions"]["dynamics"]["outputs"][1]["layout"] == ["constraints", None]
    assert man["functions"]["contact"]["outputs"][0]["layout"] == ["nodes", None]
    figures, _ = _check_example(_build_example(tmp_path), out, model, T=0.005, h=1e-5, tmp_path=tmp_path)
    assert max(figures.values()) <= 1e-12, figures
