"""Generating and compiling one model library: translation units, split Jacobians, parallel compiler calls.

:func:`compile_library` writes everything into a given (temporary) directory: the C sources, the shared
library ``el_<key[:12]>_<build>.so`` and ``manifest.json``.  It neither loads nor verifies the library and
never touches the cache (that is :mod:`el_tensegrity.codegen.cache`).

Translation units (:func:`plan_units`): one for the ordinary functions (``DEFAULT_FLAGS``), one per very
large function (``LARGE_FLAGS``, CasADi's ``avoid_stack``).  Derivatives come in two ways
(``jacobian``): ``"structured"`` (default, for ``ode_power`` / ``ode`` of a model with the element structure
of :mod:`el_tensegrity.model.structure`) — the Jacobian by groups (x, u, p), the forward and the reverse
directional derivative assembled from mapped element derivatives (:mod:`el_tensegrity.codegen.structured`,
one unit), and ``jac_<name>`` as a small C wrapper that evaluates only the requested groups; ``"symbolic"``
— CasADi's AD of the whole Function, with Jacobians above ``BLOCK_INSTRUCTIONS`` as interleaved column
blocks (one unit each) behind a small wrapper with the ``jac_<name>`` signature.  The units compile in
parallel (``jobs`` at a time, largest first) and are linked into one library.  Every SX function gets
``casadi.cse`` first.  Each compiler call runs through :func:`el_tensegrity.codegen.processes.run`, so it
dies with this process.
"""

from __future__ import annotations

import os
import threading
import time
import uuid
from pathlib import Path

import casadi as ca
import numpy as np

from ..io import write_json_atomic
from ..progress import activity
from . import key as K
from . import processes
from .key import STATS, CacheError, sha256_file

__all__ = ["compile_library", "plan_units", "describe"]


def _run_compiler(cmd: list[str], cwd: Path) -> None:
    """One compiler call (instrumented through :data:`STATS`; tests patch it to count calls)."""
    STATS["compiles"] += 1
    try:
        out = processes.run(cmd, cwd)
    except OSError as exc:
        raise CacheError(f"compiler call {' '.join(cmd)} could not start: {exc}") from exc
    if out.returncode != 0:
        raise CacheError(f"compiler call failed (exit {out.returncode}): {' '.join(cmd)}\n"
                         f"{out.stderr.strip()[-2000:]}")


# ---------------------------------------------------------------------------------------------- functions
def _cse(g: ca.Function) -> ca.Function:
    """``g`` with common subexpressions merged (``casadi.cse``): the same operations on the same values,
    so identical results, with about 10 % fewer instructions for the model's functions."""
    if not g.is_a("SXFunction"):
        return g
    ins = g.sx_in()
    outs = g.call(ins)
    return ca.Function(g.name(), ins, ca.cse(outs) if outs else outs, g.name_in(), g.name_out())


def _jacobian_blocks(f: ca.Function, J: ca.Function, n_blocks: int, stem: str):
    """Split ``J = f.jacobian()`` into ``n_blocks`` SX Functions, block ``b`` holding the input columns
    ``b, b + n_blocks, b + 2·n_blocks, …`` of all inputs stacked.

    Interleaving spreads the expensive columns (end-node positions) evenly: for the icosahedron's
    ``jac_ode`` (226 k instructions) two blocks have 121 k and 123 k, three 84–86 k.  Each block also
    recomputes the primal sweep (~10 k).  Returns [(block Function, column indices)] or None.
    """
    n_in = f.n_in()
    if n_blocks < 2 or any(not f.sparsity_in(i).is_dense() for i in range(n_in)):
        return None
    ins = f.sx_in()
    outs = f.call(ins)
    stacked = ca.vertcat(*ins)
    n = stacked.numel()
    if n < 2 * n_blocks:
        return None
    blocks = []
    for b in range(n_blocks):
        idx = list(range(b, n, n_blocks))
        fb = ca.Function(f"{stem}_jb{b}", ins, [ca.jacobian(o, stacked[idx]) for o in outs])
        blocks.append((_cse(fb), idx))
    return blocks


def _jacobian_wrapper(J: ca.Function, f: ca.Function, block_fns, plans) -> ca.Function | None:
    """``J``'s signature (MX) assembled from the (external) block Functions; None if a sparsity differs."""
    n_in, n_out = f.n_in(), f.n_out()
    mx = J.mx_in()
    res = [fb.call(mx[:n_in]) for fb in block_fns]
    order = [c for idx in plans for c in idx]  # column of the stacked inputs at each position
    pos = np.empty(len(order), dtype=int)
    pos[order] = np.arange(len(order))
    offsets = np.r_[0, np.cumsum([f.nnz_in(i) for i in range(n_in)])].astype(int).tolist()
    outs = []
    for o in range(n_out):
        stacked = ca.horzcat(*[r[o] for r in res])[:, pos.tolist()]
        parts = ca.horzsplit(stacked, offsets)
        for i in range(n_in):
            sp = J.sparsity_out(o * n_in + i)
            M = parts[i]
            if M.sparsity() != sp:
                return None
            outs.append(M)
    return ca.Function(J.name(), mx, outs, J.name_in(), J.name_out())


def plan_units(model, names, der, stem: str, flags, large_flags, jacobian: str = "structured"):
    """Decide what goes into which translation unit.

    Returns (units, splits, counts, structured): units = [(c_file, flags, [Functions] or C source text, avoid_stack)]
    for ordinary functions (one unit), very large ones (one unit each, ``large_flags``, ``avoid_stack``),
    the structured derivatives (one unit) and their ``jac_<name>`` wrappers (C text); splits = [(f, J,
    blocks)] for symbolic Jacobians larger than ``BLOCK_INSTRUCTIONS``, compiled as column blocks (one unit
    each, in parallel) plus a small wrapper with ``J``'s signature; counts = instructions per generated
    function (for the structured ones an estimate of the operations per evaluation, mapped calls counted);
    structured = the names whose derivatives are structured.
    """
    from ..model.structure import structure
    from .structured import GROUPS, Structured

    small, large, splits, structured, wrappers, done_structured = [], [], [], [], [], []
    st = structure(model) if jacobian == "structured" and any(
        n in K.STRUCTURED_FUNCTIONS and der.get(n) for n in names) else None
    counts: dict = {}
    for n in names:
        f = model.functions[n]
        group = [f]
        kinds = der.get(n, ())
        if st is not None and n in K.STRUCTURED_FUNCTIONS and kinds:
            S = Structured(model, st, f"{stem}_{n}", n)
            if "jac" in kinds:
                J = f.jacobian()
                gfs = {g: S.jacobian_group(g, J) for g in GROUPS}
                structured.extend(gfs.values())
                wrappers.append((J, {g: F.name() for g, F in gfs.items()}))
                counts[J.name()] = sum(S.costs[F.name()] for F in gfs.values())
            for kind, make, ref in (("fwd", S.forward, f.forward), ("adj", S.reverse, f.reverse)):
                if kind in kinds:
                    F = make(ref(1))
                    structured.append(F)
                    counts[F.name()] = S.costs[F.name()]
            done_structured.append(n)
            kinds = ()
        if "jac" in kinds:
            J = f.jacobian()
            nb = int(np.ceil(J.n_instructions() / K.BLOCK_INSTRUCTIONS))
            blocks = _jacobian_blocks(f, J, nb, f"{stem}_{len(splits)}")
            if blocks:
                splits.append((f, J, blocks))
            else:
                group.append(J)
        if "fwd" in kinds:
            group.append(f.forward(1))
        if "adj" in kinds:
            group.append(f.reverse(1))
        for g in group:
            g = _cse(g)
            (large if g.n_instructions() > K.LARGE_INSTRUCTIONS else small).append(g)
    counts.update({g.name(): int(g.n_instructions()) for g in small + large})
    for f, J, blocks in splits:
        counts[J.name()] = int(sum(b.n_instructions() for b, _ in blocks))
    units = []
    if small:
        units.append((f"{stem}_0.c", tuple(flags), small, False))
    if structured:
        from .structured import wrapper_source

        units.append((f"{stem}_D.c", tuple(flags), structured, False))
        units.append((f"{stem}_W.c", tuple(flags), "".join(wrapper_source(J, J.name(), g) for J, g in wrappers),
                      False))
    for k, g in enumerate(large):
        units.append((f"{stem}_L{k}.c", tuple(large_flags), [g], True))
    for s, (_, _, blocks) in enumerate(splits):
        for b, (fb, _) in enumerate(blocks):
            units.append((f"{stem}_S{s}b{b}.c", tuple(large_flags), [fb], True))
    return units, splits, counts, done_structured


# ---------------------------------------------------------------------------------------------- compiling
def _write_unit(outdir: Path, cname: str, fs, avoid_stack: bool) -> None:
    if isinstance(fs, str):  # C source written here (the structured Jacobian's wrapper)
        (outdir / cname).write_text(fs)
        return
    opts = {"with_header": False}
    if avoid_stack:  # very large: work vector instead of locals (gcc -O1 needs 1.8 GB instead of 9 GB)
        opts["avoid_stack"] = True
    cg = ca.CodeGenerator(cname, opts)
    for g in fs:
        cg.add(g)
    cg.generate(str(outdir) + os.sep)


def _compile_objects(cc: str, units, workdir: Path, jobs: int) -> dict:
    """Compile translation units to objects, ``jobs`` at a time; returns the wall seconds per unit.

    The compiler calls run in worker threads; if the main thread is interrupted (Ctrl-C, SIGTERM during a
    build) every running compiler is killed before the exception propagates."""
    errors: list[BaseException] = []
    seconds: dict[str, float] = {}

    def one(cfile, fl):
        t0 = time.perf_counter()
        try:
            _run_compiler([cc, *fl, "-fPIC", "-c", cfile, "-o", cfile[:-2] + ".o"], workdir)
        except BaseException as exc:  # noqa: BLE001 - re-raised below
            errors.append(exc)
        seconds[cfile] = round(time.perf_counter() - t0, 3)

    threads: list[threading.Thread] = []
    try:
        # biggest first, so that the long ones do not end up last on one core
        for cfile, fl in sorted(units, key=lambda u: -(workdir / u[0]).stat().st_size):
            while sum(t.is_alive() for t in threads) >= jobs and not errors:
                time.sleep(0.05)
            if errors:
                break
            t = threading.Thread(target=one, args=(cfile, fl), daemon=True)
            t.start()
            threads.append(t)
        for t in threads:
            t.join()
    except BaseException:
        processes.kill_all()
        for t in threads:
            t.join(timeout=10)
        raise
    if errors:
        raise errors[0]
    return seconds


def _link(cc: str, units, splits, workdir: Path, stem: str, lib_name: str, flags, jobs: int):
    """Compile every unit, assemble split Jacobians, link one library; returns [(c, flags, names, s)]."""
    seconds = _compile_objects(cc, [(c, fl) for c, fl, _, _ in units], workdir, jobs)
    done = [(c, fl, _unit_names(fs), seconds.get(c)) for c, fl, fs, _ in units]
    objs = [c[:-2] + ".o" for c, _, _, _ in units]
    if splits:
        # the blocks as externals (from a temporary library) so that the wrapper's generated code calls
        # them by symbol; the final link resolves those symbols inside the one library
        block_names = {fb.name() for _, _, blocks in splits for fb, _ in blocks}
        block_objs = [c[:-2] + ".o" for c, _, fs, _ in units if _unit_names(fs)[0] in block_names]
        tmp_lib = workdir / f"{stem}_blocks_tmp.so"
        _run_compiler([cc, "-shared", *block_objs, "-o", tmp_lib.name, "-lm"], workdir)
        imp = ca.Importer(str(tmp_lib), "dll")
        wrappers = []
        for f, J, blocks in splits:
            exts = [ca.external(fb.name(), imp) for fb, _ in blocks]
            W = _jacobian_wrapper(J, f, exts, [p for _, p in blocks])
            if W is None:
                raise CacheError(f"internal error: the column blocks of {J.name()} do not reassemble to its "
                                 f"sparsity")
            wrappers.append(W)
        wname = f"{stem}_W.c"
        _write_unit(workdir, wname, wrappers, False)
        t0 = time.perf_counter()
        _run_compiler([cc, *flags, "-fPIC", "-c", wname, "-o", wname[:-2] + ".o"], workdir)
        done.append((wname, tuple(flags), [w.name() for w in wrappers], round(time.perf_counter() - t0, 3)))
        objs.append(wname[:-2] + ".o")
        del imp, exts, wrappers
        tmp_lib.unlink(missing_ok=True)
    _run_compiler([cc, "-shared", *objs, "-o", lib_name, "-lm"], workdir)
    for o in objs:
        (workdir / o).unlink(missing_ok=True)
    return done


def _unit_names(fs) -> list[str]:
    """Names of what a unit defines (for a C-text unit: its ``jac_<name>`` wrappers)."""
    if isinstance(fs, str):
        import re

        return [n for n in re.findall(r"CASADI_SYMBOL_EXPORT int (jac_\w+)\(", fs) if not n.endswith("_work")]
    return [g.name() for g in fs]


def describe(model, names, der) -> str:
    """What a library holds, for messages: ``compiling ode + jac_ode, ... of the jointed prism-3bar model``."""
    t = model.topology
    extra = [f"{k}_{n}" if k == "jac" else f"{k}1_{n}" for n, ks in der.items() for k in ks]
    what = f"{len(names)} function{'s' if len(names) > 1 else ''}" if len(names) > 3 else ", ".join(names)
    return (f"{what}{' + ' + ', '.join(extra) if extra else ''} of the {model.fidelity} "
            f"{getattr(t, 'name', 'model')} model{' with ground' if model.ground else ''}")


def compile_library(model, spec: K.Spec, workdir: Path, progress: bool, jobs: int) -> dict:
    """Generate and compile ``spec``'s library into ``workdir``; writes and returns its manifest.

    The manifest holds the key and key material, the library's file name and SHA-256, per-source SHA-256,
    flags, sizes and compile seconds, and the instruction count of every generated function."""
    names, der, flags, large_flags, cc = spec.names, spec.der, spec.flags, spec.large_flags, spec.cc
    stem = f"el_{spec.key[:12]}"
    lib_name = f"{stem}_{uuid.uuid4().hex[:8]}.so"  # unique per build: never confused with a dlopen-ed copy
    t0 = time.perf_counter()
    units, splits, counts, structured = plan_units(model, names, der, stem, flags, large_flags, spec.jacobian)
    for c, _, fs, avoid in units:
        _write_unit(workdir, c, fs, avoid)
    t_gen = time.perf_counter() - t0
    size = sum((workdir / c).stat().st_size for c, _, _, _ in units)
    n_large = sum(1 for u in units if u[3])
    large_txt = ""
    if n_large:
        large_txt = f", {n_large} large with avoid_stack" + (
            f" and {' '.join(large_flags)}" if tuple(large_flags) != tuple(flags) else "")
    text = (f"compiling {describe(model, names, der)} ({size / 1e6:.1f} MB of C in {len(units)} unit"
            f"{'s' if len(units) > 1 else ''}{large_txt}, {Path(cc).name} {' '.join(flags)}, "
            f"{min(jobs, len(units))} in parallel)")
    t1 = time.perf_counter()
    with activity(text, enabled=progress):
        done = _link(cc, units, splits, workdir, stem, lib_name, flags, jobs)
    t_cc = time.perf_counter() - t1
    manifest = {
        "key": spec.key, "key_material": spec.material, "library": lib_name,
        "library_sha256": sha256_file(workdir / lib_name),
        "sources": {c: {"sha256": sha256_file(workdir / c), "flags": list(fl), "functions": fs,
                        "bytes": (workdir / c).stat().st_size, "compile_s": sec}
                    for c, fl, fs, sec in done},
        "instructions": counts, "functions": list(names), "derivatives": {n: list(k) for n, k in der.items()},
        "jacobian": spec.jacobian, "structured": structured,
        "codegen_s": round(t_gen, 3), "compile_s": round(t_cc, 3),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    write_json_atomic(workdir / "manifest.json", manifest)
    return manifest
