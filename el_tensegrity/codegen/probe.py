"""The probe: does a compiled library compute what the interpreted model computes?

Every Function of a library (and, once per library, its derivatives) is evaluated at a fixed probe point and
compared with the interpreted (SX) Function, relative tolerance 1e-9 (:func:`agree`).

* The probe point (:func:`probe_point`) is physically meaningful: the optimal preset's parameters, the
  reference configuration perturbed by 1 mm, seeded random velocities and torques.  The interpreted values
  there must be finite (:func:`cases` raises :class:`CacheError` otherwise): a probe that evaluates to NaN
  compares nothing, so it is a defect of the model or of the probe point, never a pass.
* :func:`in_child` runs the comparison in a separate process (``_probe_child``) that loads the library
  itself.  A library that crashes (a tampered or truncated file whose manifest was rewritten, a compiler
  bug) kills that process, not the caller: :class:`Crashed`.  The cache does this once per library (the
  first time it is loaded, and right after a build) and records the result in the entry.
* :func:`in_process` compares the Functions already loaded in this process (on every cache hit: fast).

A disagreement raises :class:`Untrusted`.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from . import processes
from .key import CacheError

__all__ = ["probe_point", "cases", "agree", "in_process", "in_child", "Untrusted", "Crashed", "RTOL",
           "CHILD_TIMEOUT_S"]

#: Relative tolerance of the compiled-vs-interpreted comparison (absolute: ``RTOL × max(1, max |reference|)``).
RTOL = 1e-9
#: A probe process that has not finished after this many seconds is treated as crashed (a library that
#: hangs); it normally takes 0.3–1 s, mostly the Python start.
CHILD_TIMEOUT_S = 120.0


class Untrusted(Exception):
    """The library loads but computes something else than the interpreted model (or cannot be loaded)."""


class Crashed(Untrusted):
    """Loading or evaluating the library killed the probe process (or it hung)."""


@dataclass
class Case:
    """One comparison: Function ``name`` (``kind`` None) or one of its derivatives (``"jac"``, ``"fwd"``,
    ``"adj"``), the interpreted Function, the probe inputs (nonzeros) and the interpreted outputs."""

    name: str
    kind: str | None
    ref: ca.Function
    args: list
    want: list

    @property
    def label(self) -> str:
        return self.ref.name()


def probe_point(model, seed: int = 20240531) -> dict:
    """A fixed, physically meaningful evaluation point: the optimal preset's parameters, the reference
    configuration perturbed by 1 mm, random velocities and torques (the same in every process)."""
    rng = np.random.default_rng(seed)
    try:
        from ..params import preset

        p = np.asarray(model.parameters(preset("optimal")), float)
    except Exception:  # a topology the preset cannot fill: any positive vector still probes the code
        p = rng.uniform(0.5, 1.5, model.layout.size)
    try:
        q = np.asarray(model.reference_configuration(p), float)
    except Exception:
        q = rng.normal(scale=0.1, size=model.nq)
    q = q + rng.normal(scale=1e-3, size=q.size)
    v = rng.normal(scale=0.2, size=model.nq)
    u = rng.normal(scale=1.0, size=model.nu)
    return {"q": q, "v": v, "u": u, "p": p, "x": np.r_[q, v]}


def _inputs(fn: ca.Function, point: dict, seed: int = 7) -> list[np.ndarray]:
    """Nonzeros of ``fn``'s inputs at the probe point; derivative seeds and other inputs are seeded random."""
    rng = np.random.default_rng(seed)
    args = []
    for i in range(fn.n_in()):
        val = point.get(fn.name_in(i))
        if val is None or val.size != fn.nnz_in(i):  # derivative seeds, nominal outputs, unknown inputs
            val = rng.normal(size=fn.nnz_in(i))
        args.append(np.asarray(val, float))
    return args


def _evaluate(fn: ca.Function, args) -> list[np.ndarray]:
    dm = [ca.DM(fn.sparsity_in(i), a) for i, a in enumerate(args)]
    return [np.asarray(r.full(), float) for r in fn.call(dm)]


def _derivative(f: ca.Function, kind: str | None) -> ca.Function:
    return {None: lambda: f, "jac": f.jacobian, "fwd": lambda: f.forward(1), "adj": lambda: f.reverse(1)}[kind]()


def cases(model, names, der, derivatives: bool) -> list[Case]:
    """The comparisons for a library holding ``names`` (and, with ``derivatives``, the compiled derivatives
    ``der``), with the interpreted values at the probe point.

    Raises :class:`CacheError` if an interpreted value is not finite there: such a probe would test nothing."""
    point = probe_point(model)
    todo = [(n, None) for n in names]
    if derivatives:
        todo += [(n, k) for n, kinds in der.items() for k in kinds]
    out = []
    for n, kind in todo:
        ref = _derivative(model.functions[n], kind)
        args = _inputs(ref, point)
        want = _evaluate(ref, args)
        for k, w in enumerate(want):
            if not np.all(np.isfinite(w)):
                raise CacheError(
                    f"cannot verify the compiled {ref.name()}: the interpreted {ref.name()} gives non-finite "
                    f"values ({int(np.sum(~np.isfinite(w)))} of {w.size} in output {ref.name_out(k)!r}) at the "
                    f"probe point (the optimal preset, its reference configuration perturbed by 1 mm); a probe "
                    f"that evaluates to NaN or inf compares nothing, so this is a defect of the model or of "
                    f"the probe point (el_tensegrity.codegen.probe.probe_point), not of the library")
        out.append(Case(n, kind, ref, args, want))
    return out


def agree(got: np.ndarray, want: np.ndarray, rtol: float = RTOL) -> bool:
    """``got`` (compiled) equals ``want`` (interpreted, finite) to ``rtol`` relative to ``max(1, max |want|)``;
    a non-finite ``got`` never agrees."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    if got.shape != want.shape or not np.all(np.isfinite(got)) or not np.all(np.isfinite(want)):
        return False
    scale = max(1.0, float(np.max(np.abs(want), initial=0.0)))
    return bool(np.allclose(got, want, rtol=rtol, atol=rtol * scale))


def _signature(fn: ca.Function) -> dict:
    return {"name_in": list(fn.name_in()), "name_out": list(fn.name_out()),
            "sparsity_in": [fn.sparsity_in(i).serialize() for i in range(fn.n_in())],
            "sparsity_out": [fn.sparsity_out(i).serialize() for i in range(fn.n_out())]}


def _compare_signature(case: Case, signature: dict) -> None:
    """Raise :class:`Untrusted` unless the compiled names and sparsities equal the interpreted ones."""
    ref, want = case.ref, _signature(case.ref)
    if signature["name_in"] != want["name_in"] or signature["name_out"] != want["name_out"]:
        raise Untrusted(f"{case.label}: names {signature['name_in']}->{signature['name_out']} vs "
                        f"{want['name_in']}->{want['name_out']}")
    for what in ("in", "out"):
        for i, (a, b) in enumerate(zip(signature[f"sparsity_{what}"], want[f"sparsity_{what}"])):
            if a != b:
                nm = ref.name_in(i) if what == "in" else ref.name_out(i)
                raise Untrusted(f"{case.label}: sparsity of {what}put {nm!r} differs")


def _compare_outputs(case: Case, got) -> None:
    """Raise :class:`Untrusted` unless every compiled output agrees with the interpreted one."""
    if len(got) != len(case.want):
        raise Untrusted(f"{case.label}: {len(got)} outputs instead of {len(case.want)}")
    for k, (g, w) in enumerate(zip(got, case.want)):
        g = np.asarray(g, float)
        if not agree(g, w):
            if g.shape != w.shape:
                detail = f"shape {g.shape} vs {w.shape}"
            elif not np.all(np.isfinite(g)):
                detail = f"{int(np.sum(~np.isfinite(g)))} non-finite values"
            else:
                detail = f"max |Δ| = {float(np.max(np.abs(g - w))):.3g}"
            raise Untrusted(f"{case.label}: output {case.ref.name_out(k)!r} differs from the interpreted "
                            f"value ({detail})")


def in_process(fns: dict, todo: list[Case]) -> None:
    """Compare the loaded compiled Functions ``fns`` (name → Function) with the interpreted ones."""
    for case in todo:
        try:
            ext = _derivative(fns[case.name], case.kind)
            _compare_signature(case, _signature(ext))
            got = _evaluate(ext, case.args)
        except RuntimeError as exc:
            raise Untrusted(f"{case.label}: evaluation failed: {exc}") from None
        _compare_outputs(case, got)


def in_child(library: Path, todo: list[Case], timeout: float | None = None) -> None:
    """Load ``library`` in a separate Python process, evaluate every case there and compare here.

    Raises :class:`Crashed` when the process dies by a signal or exceeds ``timeout`` (default
    :data:`CHILD_TIMEOUT_S`), :class:`Untrusted` when the library cannot be loaded or its values differ, and
    :class:`CacheError` when the probe process itself cannot run (the message has its error output)."""
    spec = {"library": str(library),
            "cases": [{"function": c.name, "kind": c.kind, "args": [a.tolist() for a in c.args]} for c in todo]}
    # the child runs the file itself, not the package: it needs only CasADi (0.2 s faster to start)
    child = Path(__file__).with_name("_probe_child.py")
    cmd = [sys.executable, "-c", "import runpy, sys; runpy.run_path(sys.argv[1], run_name='__main__')", str(child)]
    timeout = CHILD_TIMEOUT_S if timeout is None else timeout
    try:
        out = processes.run(cmd, library.parent, input=json.dumps(spec), timeout=timeout)
    except subprocess.TimeoutExpired:
        raise Crashed(f"the probe process loading {library.name} did not finish within {timeout:g} s") from None
    except OSError as exc:
        raise CacheError(f"the probe process could not start ({sys.executable} {child}): {exc}") from exc
    code = out.returncode
    if code < 0 or code > 128:
        sig = -code if code < 0 else code - 128
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = f"signal {sig}"
        raise Crashed(f"loading or evaluating {library.name} killed the probe process ({name})")
    result = None
    for line in reversed(out.stdout.splitlines()):
        if line.startswith("PROBE "):
            result = json.loads(line[len("PROBE "):])
            break
    if result is None:
        raise CacheError(f"the probe process failed (exit {code}) without a result: "
                         f"{out.stderr.strip()[-1500:] or 'no error output'}")
    if "error" in result:
        raise Untrusted(f"cannot load or evaluate {library.name}: {result['error']}")
    if len(result.get("cases", ())) != len(todo):
        raise Untrusted(f"the probe process answered {len(result.get('cases', ()))} of {len(todo)} cases")
    for case, res in zip(todo, result["cases"]):
        if "error" in res:
            raise Untrusted(f"{case.label}: {res['error']}")
        _compare_signature(case, res["signature"])
        got = [np.reshape(np.asarray(o["data"], float), o["shape"], order="F") for o in res["outputs"]]
        _compare_outputs(case, got)
