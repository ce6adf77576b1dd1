"""Export the model for use without Python: a compiled C library with its header and sources, serialized
``.casadi`` Functions, the parameter values and a JSON manifest of every input and output.

:func:`export` writes one directory::

    DIR/manifest.json                 what is in the directory (format below, and docs/export.md)
        el_tensegrity_model.h         declarations of the CasADi C API of every Function in the library
        libel_tensegrity_model.so     the compiled library (the verified one of the content-hash cache)
        src/el_<key12>_*.c            the generated C; ``cc -O1 -fPIC -shared src/*.c -o lib.so -lm`` rebuilds it
        casadi/<name>.casadi          every exported Function, interpreted (SX, self-contained, ``Function.load``)
        params.toml                   the parameter values (``el_tensegrity.load_toml`` reads them back)
        p.txt, x0.txt                 the parameter vector p and a state x0 (the reference configuration on the
                                      rest face, v = 0), one number per line, ``# name (unit)`` after it

The library is *the* library of :func:`~el_tensegrity.codegen.model_functions` (same key, same build, same
probe against the interpreted Functions), copied out of the cache and checked by its SHA-256, so exporting a
model that was simulated before compiles nothing.  The directory is built in a temporary sibling and renamed
into place: a reader sees no export or a complete one.

Manifest (``format = "el_tensegrity-export"``, ``format_version = 1``): the package, CasADi and compiler
versions and flags, the model's options and content key, the layouts (element names of ``q``, ``v``, ``x``,
``u``, ``p``, the constraints, legs, cables, nodes, ...), one entry per element of ``p`` (name, unit, kind,
value) and per motor (leg label, sign), and per Function its inputs and outputs: shape, number of nonzeros,
dense or the compressed-column sparsity, the layout of rows and columns, and the work sizes of ``<fn>_work``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
import uuid
from pathlib import Path

import casadi as ca
import numpy as np

from ..io import write_json_atomic, write_text_atomic
from ..model import DISSIPATION_TERMS
from . import build, key as K
from .cache import cache_entry, model_functions, save_functions
from .key import CacheError, names_and_derivatives, sha256_file, spec_for

__all__ = ["export", "ExportError", "EXPORT_FORMAT", "EXPORT_FORMAT_VERSION", "LIBRARY", "HEADER",
           "FORMATS", "function_layouts", "read_vector"]

EXPORT_FORMAT = "el_tensegrity-export"
EXPORT_FORMAT_VERSION = 1
#: File names inside an export directory.
LIBRARY = "libel_tensegrity_model.so"
HEADER = "el_tensegrity_model.h"
MANIFEST = "manifest.json"
#: What :func:`export` can write: the C library (with .casadi files) or a MuJoCo model.
FORMATS = ("c", "mjcf")


class ExportError(ValueError):
    """An export cannot be written as asked (the message names the option and what is allowed)."""


# ---------------------------------------------------------------------------------------------- parameters
def _resolve_params(params):
    """``(Params, source)`` from a Params, a preset name or a TOML path (default: the optimal preset)."""
    from ..params import Params, load_toml, preset
    from ..params.params import PRESETS

    if params is None:
        return preset("optimal"), "preset optimal"
    if isinstance(params, Params):
        return params, "Params object"
    if isinstance(params, str) and params in PRESETS:
        return preset(params), f"preset {params}"
    if isinstance(params, (str, os.PathLike)):
        path = Path(params)
        if not path.is_file():
            raise ExportError(f"params = {str(params)!r} is not allowed: not a preset ({', '.join(PRESETS)}) "
                              f"and no such TOML file")
        return load_toml(path), f"file {path.resolve()}"
    raise ExportError(f"params = {params!r} is not allowed: give a Params, a preset name "
                      f"({', '.join(PRESETS)}) or the path of a TOML parameter file")


# ---------------------------------------------------------------------------------------------- layouts
def _layouts(model) -> dict:
    """Element names of every vector an input or output can hold, by layout name."""
    t = model.topology
    legs = list(t.leg_labels)
    node_labels = list(t.short_node_labels)
    return {
        "x": [str(model.x[i].name()) for i in range(model.nx)],
        "q": [str(model.q[i].name()) for i in range(model.nq)],
        "v": [str(model.v[i].name()) for i in range(model.nq)],
        "u": [str(model.u[i].name()) for i in range(model.nu)],
        "p": model.layout.names(),
        "constraints": list(model.constraint_names),
        "legs": legs,
        "cables": [f"{node_labels[i]}-{node_labels[j]}" for i, j in t.cables],
        "nodes": list(model.node_names),
        "member_pairs": list(model.member_pair_labels),
        "xyz": ["x", "y", "z"],
        "powers": list(DISSIPATION_TERMS) + [f"motor_{leg}" for leg in legs],
    }


#: Layout of the model Functions' inputs (by name) and outputs (by function and name): (rows, cols).
_INPUT_LAYOUT = {"x": ("x", None), "q": ("q", None), "v": ("v", None), "u": ("u", None), "p": ("p", None)}
_OUTPUT_LAYOUT = {
    ("ode", "xdot"): ("x", None), ("ode_power", "xdot"): ("x", None), ("ode_power", "power"): ("powers", None),
    ("dynamics", "a"): ("q", None), ("dynamics", "lam"): ("constraints", None),
    ("mass_matrix", "M"): ("q", "q"), ("kinetic_hessian", "d2T_dv2"): ("v", "v"),
    ("potential", "dV_dq"): ("q", None), ("joint_angles", "alpha"): ("legs", None),
    ("roll_angles", "phi"): ("legs", None), ("joint_positions", "joints"): ("legs", "xyz"),
    ("cables", "length"): ("cables", None), ("cables", "tension"): ("cables", None),
    ("cables", "taut"): ("cables", None), ("constraints", "g"): ("constraints", None),
    ("constraints", "g_dot"): ("constraints", None), ("constraints", "J"): ("constraints", "q"),
    ("com", "com"): ("xyz", None), ("com", "com_vel"): ("xyz", None),
    ("momentum", "linear"): ("xyz", None), ("momentum", "angular"): ("xyz", None),
    ("motor_power", "power"): ("legs", None), ("contact", "normal_force"): ("nodes", None),
    ("contact", "depth"): ("nodes", None), ("member_contact", "distance"): ("member_pairs", None),
    ("member_contact", "normal_force"): ("member_pairs", None), ("forces", "f"): ("q", None),
    ("constraint_residual", "g"): ("constraints", None), ("constraint_jacobian", "J"): ("constraints", "q"),
}


def _fit(layout, shape, layouts):
    """``layout`` (rows, cols) if its sizes match ``shape``, else None (e.g. roll angles of a lumped model)."""
    rows, cols = layout
    n_rows = 1 if rows is None else len(layouts[rows])
    n_cols = 1 if cols is None else len(layouts[cols])
    return [rows, cols] if (n_rows, n_cols) == tuple(shape) else [None, None]


def function_layouts(model, f: ca.Function, base: str | None = None) -> tuple[list, list]:
    """Layouts ``[rows, cols]`` (layout names or None for a scalar / unnamed axis) of every input and output
    of ``f``: a model Function, or with ``base`` one of its derivatives (``jac_<base>``, ``fwd1_<base>``,
    ``adj1_<base>``, whose inputs and outputs CasADi names ``out_<o>``, ``fwd_<i>``, ``adj_<o>``,
    ``jac_<o>_<i>``)."""
    layouts = _layouts(model)
    g = model.functions[base or f.name()]
    lin = {g.name_in(i): _INPUT_LAYOUT.get(g.name_in(i), (None, None)) for i in range(g.n_in())}
    lout = {g.name_out(o): _OUTPUT_LAYOUT.get((g.name(), g.name_out(o)), (None, None)) for o in range(g.n_out())}
    ins, outs = dict(lin), dict(lout)
    if base is not None:
        for o, lo in lout.items():
            ins[f"out_{o}"] = lo
            ins[f"adj_{o}"] = lo
            outs[f"fwd_{o}"] = lo
            for i, li in lin.items():
                outs[f"jac_{o}_{i}"] = (lo[0], li[0])
        for i, li in lin.items():
            ins[f"fwd_{i}"] = li
            outs[f"adj_{i}"] = li
    res_in = [_fit(ins.get(f.name_in(i), (None, None)), f.size_in(i), layouts) for i in range(f.n_in())]
    res_out = [_fit(outs.get(f.name_out(o), (None, None)), f.size_out(o), layouts) for o in range(f.n_out())]
    return res_in, res_out


def _sparsity(sp: ca.Sparsity, layout) -> dict:
    entry = {"shape": [int(sp.size1()), int(sp.size2())], "nnz": int(sp.nnz()), "dense": bool(sp.is_dense()),
             "layout": layout}
    if not sp.is_dense():  # compressed column storage, as <fn>_sparsity_in/out returns it after nrow, ncol
        entry["sparsity"] = {"colind": [int(c) for c in sp.colind()], "row": [int(r) for r in sp.row()]}
    return entry


def _function_entry(model, f: ca.Function, base, doc: str, kind: str) -> dict:
    lin, lout = function_layouts(model, f, base)
    return {
        "kind": kind, "of": base, "description": doc,
        "inputs": [{"name": f.name_in(i), **_sparsity(f.sparsity_in(i), lin[i])} for i in range(f.n_in())],
        "outputs": [{"name": f.name_out(o), **_sparsity(f.sparsity_out(o), lout[o])} for o in range(f.n_out())],
        "work": {"sz_arg": int(f.sz_arg()), "sz_res": int(f.sz_res()), "sz_iw": int(f.sz_iw()),
                 "sz_w": int(f.sz_w())},
    }


_DERIVATIVE_DOCS = {"jac": ("jacobian", "jac_{n}", "full Jacobian of {n} (Function.jacobian() signature)"),
                    "fwd": ("forward", "fwd1_{n}", "one forward (Jacobian-times-vector) direction of {n}"),
                    "adj": ("reverse", "adj1_{n}", "one reverse (vector-times-Jacobian) direction of {n}")}


def _library_functions(names, der) -> list[tuple[str, str | None, str]]:
    """(symbol name, base function or None, kind) of every function in the library."""
    out = [(n, None, "model") for n in names]
    for n, kinds in der.items():
        for k in kinds:
            kind, pattern, _ = _DERIVATIVE_DOCS[k]
            out.append((pattern.format(n=n), n, kind))
    return out


# ---------------------------------------------------------------------------------------------- header
_HEADER_PREAMBLE = """\
/* {header}: the CasADi C API of the el_tensegrity model library {library}.
 *
 * Generated by el_tensegrity {version} with CasADi {casadi} for the {what}.
 * Library key {key}.  manifest.json describes every input and output (shape, sparsity, layout).
 *
 * Every function F below has the standard CasADi C API:
 *   F(arg, res, iw, w, mem)       evaluate; arg[i] / res[o] point to the nonzeros of input i / output o
 *                                 (column-major; NULL for an input of zeros / an output not wanted)
 *   F_work(&sz_arg, &sz_res, &sz_iw, &sz_w)   sizes of arg, res and the integer / real work vectors
 *   F_sparsity_in(i), F_sparsity_out(o)       {{nrow, ncol, 1}} if dense, else {{nrow, ncol, colind[ncol+1], row[nnz]}}
 *   F_n_in(), F_n_out(), F_name_in(i), F_name_out(o)
 *   F_incref() / F_decref()       once before first use / after last use
 *   F_checkout() / F_release(mem) a memory slot for the mem argument (one per thread)
 * Return value of F: 0 on success.  casadi_real is double, casadi_int is long long int.
 */
#ifndef EL_TENSEGRITY_MODEL_H
#define EL_TENSEGRITY_MODEL_H

#ifdef __cplusplus
extern "C" {{
#endif

#ifndef casadi_real
#define casadi_real double
#endif

#ifndef casadi_int
#define casadi_int long long int
#endif
"""

_HEADER_FUNCTION = """
/* {name}: {doc}
{io} */
int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
int {name}_checkout(void);
void {name}_release(int mem);
void {name}_incref(void);
void {name}_decref(void);
casadi_int {name}_n_in(void);
casadi_int {name}_n_out(void);
casadi_real {name}_default_in(casadi_int i);
const char* {name}_name_in(casadi_int i);
const char* {name}_name_out(casadi_int i);
const casadi_int* {name}_sparsity_in(casadi_int i);
const casadi_int* {name}_sparsity_out(casadi_int i);
int {name}_work(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w);
int {name}_work_bytes(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w);
"""

#: Symbols every function of the library exports (checked by tests/test_export.py).
API_SUFFIXES = ("", "_checkout", "_release", "_incref", "_decref", "_n_in", "_n_out", "_default_in",
                "_name_in", "_name_out", "_sparsity_in", "_sparsity_out", "_work", "_work_bytes")


def _header(manifest: dict) -> str:
    m = manifest["model"]
    what = (f"{m['fidelity']} {m['topology']} model{' with ground' if m['ground'] else ''}"
            f" (nq = {manifest['sizes']['nq']}, nu = {manifest['sizes']['nu']}, np = {manifest['sizes']['np']})")
    text = _HEADER_PREAMBLE.format(header=HEADER, library=LIBRARY, version=manifest["package_version"],
                                   casadi=manifest["casadi_version"], what=what, key=manifest["cache_key"])

    def line(io, direction):
        shape = "×".join(str(s) for s in io["shape"])
        lay = " × ".join(x for x in io["layout"] if x) or "-"
        dense = "dense" if io["dense"] else f"sparse, {io['nnz']} nonzeros"
        return f" *   {direction} {io['name']:<14} [{shape}] ({dense}; layout {lay})"

    for name, fn in manifest["functions"].items():
        io = "\n".join([line(i, "in ") for i in fn["inputs"]] + [line(o, "out") for o in fn["outputs"]])
        text += _HEADER_FUNCTION.format(name=name, doc=fn["description"], io=io)
    text += '\n#ifdef __cplusplus\n} /* extern "C" */\n#endif\n\n#endif /* EL_TENSEGRITY_MODEL_H */\n'
    return text


# ---------------------------------------------------------------------------------------------- text vectors
def _vector_text(values, labels, title: str) -> str:
    """One value per line (17 significant digits: read back exactly), ``# label`` after it."""
    lines = [f"# {title}: {len(values)} values, one per line; text after '#' is a comment"]
    lines += [f"{float(v):.17g}  # {lab}" for v, lab in zip(values, labels)]
    return "\n".join(lines) + "\n"


def read_vector(path) -> np.ndarray:
    """The numbers of a ``p.txt`` / ``x0.txt`` file of an export (the first token of every line that is not
    a comment)."""
    vals = []
    for line in Path(path).read_text().splitlines():
        tok = line.split("#", 1)[0].split()
        if tok:
            vals.append(float(tok[0]))
    return np.array(vals)


# ---------------------------------------------------------------------------------------------- directory
def _check_target(directory, force: bool) -> Path:
    """The target directory, refused if it exists non-empty (unless ``force`` and it is an earlier export)."""
    if not isinstance(directory, (str, os.PathLike)) or not str(directory):
        raise ExportError(f"directory = {directory!r} is not allowed: give a directory path")
    target = Path(directory).expanduser().absolute()
    if target.exists() or target.is_symlink():
        if not target.is_dir() or target.is_symlink():
            raise ExportError(f"directory = '{target}' is not allowed: it exists and is not a directory")
        if any(target.iterdir()):
            if not force:
                raise ExportError(f"directory = '{target}' is not allowed: it exists and is not empty; pass "
                                  f"force=True (--force) to replace an earlier export")
            try:
                previous = json.loads((target / MANIFEST).read_text()).get("format")
            except (OSError, ValueError, AttributeError):
                previous = None
            if previous != EXPORT_FORMAT:
                raise ExportError(f"directory = '{target}' is not allowed even with force: it is not empty and "
                                  f"holds no el_tensegrity export (no {MANIFEST} of format {EXPORT_FORMAT!r}); "
                                  f"choose another directory or empty it yourself")
    if not target.parent.is_dir():
        raise ExportError(f"directory = '{target}' is not allowed: its parent directory does not exist")
    return target


def _publish(tmp: Path, target: Path) -> None:
    """Rename the finished ``tmp`` over ``target`` (an existing one is moved aside first, then removed)."""
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{uuid.uuid4().hex[:8]}")
        os.rename(target, old)
    try:
        os.rename(tmp, target)
    except BaseException:
        if old is not None:
            os.rename(old, target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


# ---------------------------------------------------------------------------------------------- the library
def _library_files(model, spec, cache, progress: bool, jobs, workdir: Path) -> tuple[Path, dict]:
    """A verified library for ``spec`` and its build manifest: the cache entry's (``model_functions`` builds
    or loads and probes it), or, without a usable cache (``cache=False``, a read-only one), a build in
    ``workdir`` probed the same way."""
    from . import cache as C

    kw = {"derivatives": spec.der, "flags": spec.flags, "large_flags": spec.large_flags}
    if cache is not False:
        model_functions(model, names=list(spec.names), cache=cache, progress=progress, jobs=jobs, **kw)
        entry = cache_entry(model, list(spec.names), cache=cache, **kw)
        if entry is not None:
            return Path(entry["path"]), entry
    workdir.mkdir()
    build.compile_library(model, spec, workdir, progress, jobs or max(1, min(2, os.cpu_count() or 1)))
    try:
        C._open_entry(workdir, model, spec)
    except Exception as exc:  # noqa: BLE001 - an unverified library is never exported
        raise CacheError(f"the freshly compiled library failed its probe: {exc}") from None
    return workdir, json.loads((workdir / MANIFEST).read_text())


def _copy_library(src_dir: Path, build_manifest: dict, tmp: Path) -> dict:
    """Copy the library (checked by its SHA-256) and its sources into the export directory ``tmp``."""
    lib = src_dir / build_manifest["library"]
    shutil.copyfile(lib, tmp / LIBRARY)
    sha = sha256_file(tmp / LIBRARY)
    if sha != build_manifest["library_sha256"]:
        raise CacheError(f"the library {lib} changed while it was copied (SHA-256 {sha} is not the manifest's); "
                         f"export again")
    (tmp / "src").mkdir()
    sources = {}
    for c, info in build_manifest["sources"].items():
        shutil.copyfile(src_dir / c, tmp / "src" / c)
        if sha256_file(tmp / "src" / c) != info["sha256"]:
            raise CacheError(f"the source {c} does not match its build manifest; export again")
        sources[f"src/{c}"] = {"sha256": info["sha256"], "flags": info["flags"], "functions": info["functions"]}
    return {"file": LIBRARY, "sha256": sha, "header": HEADER, "sources": sources,
            "instructions": build_manifest.get("instructions", {})}


def _model_info(model) -> dict:
    t = model.topology
    mkey = model.key()
    return {"topology": getattr(t, "name", "custom"), "fidelity": model.fidelity, "cable_law": model.cable_law,
            "ground": model.ground, "member_contact": model.member_contact, "key": mkey,
            "key_sha256": hashlib.sha256(json.dumps(mkey, sort_keys=True, default=str).encode()).hexdigest()}


def _parameter_entries(model, p) -> list[dict]:
    out, k = [], 0
    for name, n, unit in model.layout.entries:
        for j, el in enumerate(model.layout._element_names(name, n)):
            out.append({"index": k, "name": el, "entry": name, "element": j, "unit": unit,
                        "kind": model.layout.tag(name), "value": float(p[k])})
            k += 1
    return out


def _motor_entries(model) -> list[dict]:
    t = model.topology
    labels = t.short_node_labels
    return [{"index": k, "symbol": str(model.u[k].name()), "leg": t.leg_labels[k],
             "nodes": [labels[i], labels[j]], "unit": "N m",
             "sign": "positive closes the joint (decreases the interior angle alpha)"}
            for k, (i, j) in enumerate(t.legs)]


def _c_export(model, tmp: Path, params, source: str, names, der, jacobians, cache, progress, jobs, flags,
              large_flags) -> dict:
    from .. import __version__
    from ..params import save_toml

    spec = spec_for(model, names, derivatives=der, flags=flags, large_flags=large_flags)
    src_dir, build_manifest = _library_files(model, spec, cache, progress, jobs, tmp / ".build")
    library = _copy_library(src_dir, build_manifest, tmp)
    if (tmp / ".build").exists():
        shutil.rmtree(tmp / ".build")
    p = model.parameters(params)
    imp = ca.Importer(str(tmp / LIBRARY), "dll")
    functions = {}
    for sym, base, kind in _library_functions(spec.names, spec.der):
        f = ca.external(sym, imp)  # names, sparsities and work sizes as the compiled code reports them
        doc = model.function_docs[sym] if base is None else _DERIVATIVE_DOCS[
            {"jacobian": "jac", "forward": "fwd", "reverse": "adj"}[kind]][2].format(n=base)
        functions[sym] = _function_entry(model, f, base, doc, kind)
        functions[sym]["casadi_file"] = f"casadi/{sym}.casadi" if base is None else None
    save_functions({n: model.functions[n] for n in spec.names}, tmp / "casadi")
    save_toml(params, tmp / "params.toml")
    layouts = _layouts(model)
    write_text_atomic(tmp / "p.txt", _vector_text(p, [f"{e['name']} ({e['unit']})" for e in
                                                       _parameter_entries(model, p)], "parameter vector p"))
    face = getattr(model.topology, "rest_face", None)
    q0 = model.reference_configuration(p, face=face)  # on the rest face at z = 0 (free space: same shape)
    x0_text = f"the reference configuration on face {tuple(face) if face else None}, v = 0"
    write_text_atomic(tmp / "x0.txt", _vector_text(np.r_[q0, np.zeros(model.nq)], layouts["x"],
                                                   f"state x0 = [q; v]: {x0_text}"))
    cc, cc_id = K.compiler()
    manifest = {
        "format": EXPORT_FORMAT, "format_version": EXPORT_FORMAT_VERSION, "kind": "c",
        "package_version": __version__, "casadi_version": ca.__version__,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "cache_key": spec.key, "model": _model_info(model),
        "compiler": {"path": spec.cc, "identity": cc_id, "flags": list(spec.flags),
                     "large_flags": list(spec.large_flags), "link": [Path(cc).name, "-shared", "-lm"]},
        "library": library,
        "sizes": {"nq": model.nq, "nx": model.nx, "nu": model.nu, "np": model.layout.size,
                  "n_nodes": model.n_nodes, "n_constraints": model.n_constraints,
                  "n_legs": model.topology.n_legs, "n_cables": model.topology.n_cables},
        "layouts": layouts,
        "parameters": {"source": source, "file": "params.toml", "vector_file": "p.txt",
                       "entries": _parameter_entries(model, p)},
        "motors": _motor_entries(model),
        "state": {"x": "[q; v]", "q": "node coordinates (m): every node's x, y, z in the order of "
                  "layouts.nodes (end nodes, then joints)", "v": "dq/dt (m/s)", "file": "x0.txt",
                  "x0": x0_text + " (legs at their rest angle)"},
        "jacobians": bool(jacobians and spec.der),
        "function_names": list(functions),  # library order (the JSON object below is key-sorted)
        "functions": functions,
    }
    write_text_atomic(tmp / HEADER, _header(manifest))
    write_json_atomic(tmp / MANIFEST, manifest)
    return manifest


# ---------------------------------------------------------------------------------------------- the call
def export(model, directory, params=None, *, format: str = "c", functions=None, jacobians: bool = True,
           derivatives: dict | None = None, force: bool = False, cache=None, progress: bool = True,
           jobs: int | None = None, flags=None, large_flags=None, params_source: str | None = None, q=None,
           **mjcf_options) -> dict:
    """Export ``model`` into the directory ``directory``; returns the manifest (also ``DIR/manifest.json``).

    Parameters
    ----------
    model
        a :class:`~el_tensegrity.model.Model` (its topology, fidelity, cable law, ground).
    directory
        the export directory; created, or replaced with ``force`` (see below).
    params
        the parameter values recorded with the export (``p.txt``, ``params.toml``, the manifest's
        parameter entries; the C library takes ``p`` at run time): a :class:`~el_tensegrity.params.Params`,
        a preset name or a TOML file; default the ``optimal`` preset.
    format
        ``"c"`` — compiled library, header, sources, ``.casadi`` files; ``"mjcf"`` — a MuJoCo model
        (:func:`el_tensegrity.codegen.mjcf.export_mjcf`; ``q`` is then its rest pose, default the reference
        configuration on the rest face; ``mjcf_options`` go there).
    functions
        names of model Functions to export (default all of ``model.functions``).
    jacobians
        compile derivatives along (default: those of :data:`~el_tensegrity.codegen.DEFAULT_DERIVATIVES`,
        the ``ode``'s full Jacobian ``jac_ode`` and one forward / one reverse direction); False for none.
    derivatives
        dict name → kinds (``"jac"``, ``"fwd"``, ``"adj"``) instead of the default (with ``jacobians``).
    force
        replace an existing non-empty ``directory`` — only an earlier export (with its manifest).
    cache
        the compiled-model cache (:func:`~el_tensegrity.codegen.model_functions`): None (the user cache),
        a directory, or False (build in the export's temporary directory, reuse nothing).
    progress, jobs, flags, large_flags
        as for :func:`~el_tensegrity.codegen.model_functions`.
    params_source
        where the parameter values came from, for the manifest (default: said from ``params``).

    Raises
    ------
    ExportError
        (a ValueError) for bad options, naming the option.
    ~el_tensegrity.codegen.CacheError
        when compiling or verifying fails.

    Notes
    -----
    The directory is written in a temporary sibling and renamed into place, so it never holds half an
    export.
    """
    if not hasattr(model, "functions") or not isinstance(getattr(model, "functions"), dict):
        raise ExportError(f"model = {type(model).__name__} is not allowed: give an el_tensegrity Model "
                          f"(el_tensegrity.build_model)")
    if format not in FORMATS:
        raise ExportError(f"format = {format!r} is not allowed: choose one of {FORMATS}")
    if not isinstance(jacobians, bool):
        raise ExportError(f"jacobians = {jacobians!r} is not allowed: give True or False")
    params, source = _resolve_params(params)
    source = params_source or source
    if format == "c":
        if q is not None or mjcf_options:
            bad = "q" if q is not None else sorted(mjcf_options)[0]
            raise ExportError(f"{bad} is not allowed with format = 'c': it is an option of format = 'mjcf'")
        try:
            names, der = names_and_derivatives(model, functions, derivatives if jacobians else {})
        except (ValueError, TypeError) as exc:
            raise ExportError(str(exc).replace("names =", "functions =", 1)) from None
    elif functions is not None or derivatives is not None:
        raise ExportError("functions / derivatives are not allowed with format = 'mjcf': a MuJoCo model holds "
                          "the robot, not Functions")
    target = _check_target(directory, force)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        if format == "c":
            manifest = _c_export(model, tmp, params, source, names, der, jacobians, cache, progress, jobs,
                                 flags, large_flags)
        else:
            from .mjcf import export_mjcf

            manifest = export_mjcf(model, tmp, params, source, q=q, **mjcf_options)
        os.chmod(tmp, 0o755 & ~_umask())
        _publish(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    manifest = json.loads((target / MANIFEST).read_text())  # exactly what a reader of the file sees
    manifest["directory"] = str(target)
    return manifest


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
