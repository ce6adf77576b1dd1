"""Shared helpers of the speed diagnosis scripts (``benchmarks/diagnose_step.py``, ``benchmarks/proto_*.py``).

* the standard model (jointed icosahedron, ground + member contact, optimal preset) and its rest state
  (settled once by :func:`el_tensegrity.scenarios.rest_state`, then kept in ``$EL_SPEED_DATA`` — default
  ``/tmp/el_speed`` — so that the scripts do not re-settle for 2 s every time);
* compiled Jacobian variants (x-only column blocks of ∂a/∂x and ∂power/∂x) put into the content-hash cache
  through :func:`el_tensegrity.codegen.model_functions` (they are injected into ``model.functions`` under
  new names, so the cache key covers their expression graphs);
* the C/SUNDIALS diagnostic driver ``benchmarks/c/idas_diag.c`` (Debian ``libsundials-dev`` 6.4.1 and
  ``libsuitesparse-dev``): built on demand, configured by a text file, returns one JSON dict;
* the standard-jump torque chunks (the same chunk boundaries as :func:`el_tensegrity.sim.simulate`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np

HERE = Path(__file__).resolve().parent
DATA = Path(os.environ.get("EL_SPEED_DATA", "/tmp/el_speed"))
DRIVER_SRC = HERE / "c" / "idas_diag.c"
SUNDIALS_LIBS = ["-lsundials_idas", "-lsundials_nvecserial", "-lsundials_sunlinsolklu", "-lsundials_sunlinsoldense",
                 "-lsundials_sunmatrixsparse", "-lsundials_sunmatrixdense", "-lklu", "-ldl", "-lm"]


def model_and_params(member_contact: bool = True):
    import el_tensegrity as et
    from el_tensegrity.model import build_model

    m = build_model(et.icosahedron(), "jointed", ground=True, member_contact=member_contact)
    par = et.preset("optimal")
    return m, par, m.parameters(par)


def _hash(*arrays) -> str:
    h = hashlib.sha1()
    for a in arrays:
        h.update(np.ascontiguousarray(a, float).tobytes())
    return h.hexdigest()[:16]


def rest(m, pv, torque: float = 0.0) -> np.ndarray:
    """The settled rest state of :func:`el_tensegrity.scenarios.rest_state`, kept on disk."""
    from el_tensegrity.scenarios import rest_state

    DATA.mkdir(parents=True, exist_ok=True)
    f = DATA / f"rest_{_hash(pv, [torque, m.member_contact])}.npy"
    if f.is_file():
        return np.load(f)
    x = rest_state(m, pv, torque=torque)
    np.save(f, x)
    return x


# ------------------------------------------------------------------------------------------- Jacobians
def jacobian_functions(m, n_blocks: int = 4, power: bool = True, prefix: str = "dg", source=None) -> tuple:
    """SX Functions ``(x, u, p) -> block`` of ∂a/∂x (interleaved column blocks, as the codegen splits them)
    and ∂power/∂x; ``source`` is the model whose equations are differentiated (default ``m``: exact;
    another model with the same state layout gives an approximate Newton matrix).  Returns
    (functions, specs) with specs = [(name, rows, cols)] in the driver's global numbering
    (y = [q; v; power integrals])."""
    src = source if source is not None else m
    x, u, p = src.x, src.u, src.p
    a = src.a
    nq, nx = m.nq, m.nx
    fns, specs = {}, []
    for b in range(n_blocks):
        cols = list(range(b, nx, n_blocks))
        nm = f"{prefix}_ax_b{b}of{n_blocks}"
        fns[nm] = ca.Function(nm, [x, u, p], [ca.jacobian(a, x[cols])], ["x", "u", "p"], ["jac"])
        specs.append((nm, list(range(nq, nx)), cols))
    if power:
        pw = src.functions["ode_power"](x, u, p)[1]
        nm = f"{prefix}_powx"
        fns[nm] = ca.Function(nm, [x, u, p], [ca.jacobian(pw, x)], ["x", "u", "p"], ["jac"])
        specs.append((nm, list(range(nx, nx + pw.numel())), list(range(nx))))
    return fns, specs


def library(m, extra: dict, names=("ode_power",), progress: bool = True) -> tuple[str, dict]:
    """Compile ``names`` of the model plus the ``extra`` Functions into one cached library; returns
    (path of the .so, manifest)."""
    from el_tensegrity.codegen import model_functions
    from el_tensegrity.codegen.cache import cache_entry

    for k, f in extra.items():
        m.functions[k] = f
    allnames = list(names) + list(extra)
    model_functions(m, names=allnames, derivatives={}, progress=progress)
    man = cache_entry(m, allnames, derivatives={})
    return str(Path(man["path"]) / man["library"]), man


# ------------------------------------------------------------------------------------------- the driver
def driver() -> Path:
    """Build ``benchmarks/c/idas_diag.c`` (once per source version) and return the executable."""
    DATA.mkdir(parents=True, exist_ok=True)
    src = DRIVER_SRC.read_bytes() + (HERE.parent / "el_tensegrity" / "sim" / "_sundials" / "schur.h").read_bytes()
    exe = DATA / f"idas_diag_{hashlib.sha1(src).hexdigest()[:10]}"
    if not exe.is_file():
        cc = shutil.which(os.environ.get("CC", "gcc"))
        subprocess.run([cc, "-O2", "-o", str(exe), str(DRIVER_SRC), "-I/usr/include/suitesparse", *SUNDIALS_LIBS],
                       check=True)
    return exe


def standard_chunks(m, torque: float = 50.0, face=None, ramp: float = 0.5, hold: float = 1.0,
                    after: float = 1.0):
    """Chunks (a, b, u_a, u_b) of the standard jump, split as :func:`el_tensegrity.sim.simulate` does
    (at the knots 0.5 and 1.5 s; ≤ 1 s each)."""
    from el_tensegrity.topology import DEFAULT_FACE

    pair = m.topology.jumping_pair(DEFAULT_FACE if face is None else face)
    U = np.zeros(m.nu)
    U[list(pair)] = torque
    z = np.zeros(m.nu)
    t_rel = ramp + hold
    return [(0.0, ramp, z, U), (ramp, t_rel, U, U), (t_rel, t_rel + after, z, z)]


def run_driver(m, pv, x0, chunks, lib: str, specs, *, rtol=1e-6, atol=1e-9, quad_mode=0, qatol=None, ls="klu",
               maxord=5, nlconv=0.0, dcj=0.0, maxstep=0.0, record: str | None = None, reps: int = 1,
               rhs="ode_power", maxsteps=1_000_000, slow_every=0, slow_dq=0.0, maxcor=0, maxwall=300.0,
               timeout=3600) -> dict:
    """Run the C driver; ``atol`` a scalar or a vector over y = [x; power integrals].

    ``specs``: [(name, rows, cols)] or [(name, rows, cols, slow)] Jacobian blocks; a ``slow`` block is
    re-evaluated only every ``slow_every`` Newton-matrix setups (and at every chunk start, and when a
    coordinate moved by more than ``slow_dq`` m), its last values reused otherwise.
    ``ls``: "klu" (sparse), "dense" (SUNDIALS dense LU of size ny) or "schur" (dense LU of the nq × nq
    Schur complement of the Newton matrix)."""
    from el_tensegrity.model import DISSIPATION_TERMS

    npow = len(DISSIPATION_TERMS) + m.nu
    ny = m.nx + npow
    av = np.broadcast_to(np.asarray(atol, float), (ny,)) if np.ndim(atol) == 0 else np.asarray(atol, float)
    if av.size != ny:
        raise ValueError(f"atol has {av.size} entries, need {ny}")
    qa = np.full(npow, 1e-9) if qatol is None else np.broadcast_to(np.asarray(qatol, float), (npow,))
    massw = m.functions["mass_matrix"](pv).full()[::3, ::3].sum(axis=1)
    g = float(m.layout.unpack(pv)["gravity"][0])
    lines = [f"nx {m.nx}", f"nq {m.nq}", f"nu {m.nu}", f"np {m.layout.size}", f"npow {npow}", f"lib {lib}",
             f"rhs {rhs}", f"ls {ls}", f"rtol {rtol!r}", f"nlconv {nlconv!r}", f"dcj {dcj!r}",
             f"maxstep {maxstep!r}", f"maxord {maxord}", f"maxsteps {maxsteps}", f"reps {reps}",
             f"quad_mode {quad_mode}", f"gravity {g!r}", f"slow_every {int(slow_every)}", f"slow_dq {slow_dq!r}",
             f"maxcor {int(maxcor)}", f"maxwall {float(maxwall)!r}"]
    fmt = lambda v: " ".join(repr(float(t)) for t in np.ravel(v))  # noqa: E731
    lines += ["x0 " + fmt(x0), "p " + fmt(pv), "atol " + fmt(av), "qatol " + fmt(qa), "massw " + fmt(massw)]
    if record:
        lines.append(f"record {record}")
    lines.append(f"chunks {len(chunks)}")
    for a, b, ua, ub in chunks:
        lines.append(f"{a!r} {b!r} {fmt(ua)} {fmt(ub)}")
    for spec in specs:
        nm, rows, cols = spec[:3]
        kw = "blockslow" if len(spec) > 3 and spec[3] else "block"
        lines.append(f"{kw} {nm} {len(rows)} {' '.join(map(str, rows))} {len(cols)} {' '.join(map(str, cols))}")
    DATA.mkdir(parents=True, exist_ok=True)
    cfg = DATA / f"cfg_{os.getpid()}.txt"
    cfg.write_text("\n".join(lines) + "\n")
    out = subprocess.run([str(driver()), str(cfg)], capture_output=True, text=True, timeout=timeout)
    try:
        res = json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        raise RuntimeError(f"driver failed (exit {out.returncode}): {out.stderr[-2000:]}") from None
    res["x_final"] = np.array(res["x_final"])
    res["e_final"] = np.array(res["e_final"])
    return res


def read_record(path: str, m) -> dict:
    """Per-step records of the driver: t, h, order, cumulative counters, weighted local errors, state."""
    from el_tensegrity.model import DISSIPATION_TERMS

    ny = m.nx + len(DISSIPATION_TERMS) + m.nu
    raw = np.fromfile(path, dtype=float)
    n = 10 + ny + m.nx
    raw = raw.reshape(-1, n)
    names = ["t", "h", "order", "nsteps", "nre", "nsetups", "netf", "nni", "nncf", "njac"]
    out = {k: raw[:, i] for i, k in enumerate(names)}
    out["werr"] = raw[:, 10:10 + ny]
    out["x"] = raw[:, 10 + ny:]
    return out


def power_residual(m, pv, x0, x1, e1) -> float:
    """E(t1) − E(t0) + D − W (J) from the final state and the power integrals [dissipations; motor works]."""
    from el_tensegrity.model import DISSIPATION_TERMS

    E = lambda x: float(m.functions["energy"](x[:m.nq], x[m.nq:], pv)[-1])  # noqa: E731
    nd = len(DISSIPATION_TERMS)
    return E(x1) - E(x0) + float(np.sum(e1[:nd])) - float(np.sum(e1[nd:]))


def leg_projectors(m):
    """Per rigid block (a jointed leg): node-coordinate indices and Π = ∂a/∂f, the constrained-acceleration
    map of the closed-form multiplier elimination (a = Π f + c with Π = M⁻¹ − M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹JM⁻¹)."""
    out = []
    for b in m._blocks:
        idx = [3 * n + c for n in b.nodes for c in range(3)]
        Minv = ca.kron(ca.inv(b.Mt), ca.SX.eye(3))
        if b.g:
            Jb = ca.jacobian(ca.vertcat(*b.g), m.q[idx])
            A = Jb @ Minv @ Jb.T + 1e-12 * ca.SX.eye(Jb.shape[0])
            Pi = Minv - Minv @ Jb.T @ ca.solve(A, Jb @ Minv)
        else:
            Pi = Minv
        out.append((idx, Pi))
    return out


def ground_force(m):
    """The ground force on every node (nq vector): friction in x, y and the Hunt–Crossley normal force in z."""
    fn = m.functions["contact"](m.q, m.v, m.p)[0]
    fg = ca.SX(m.Q_terms["friction"])
    for i in range(m.n_nodes):
        fg[3 * i + 2] = fn[i]
    return fg


def ground_jacobian_function(m, name="dg_ground"):
    """Π ∂f_ground/∂x: the ground-contact part of ∂a/∂x (exact up to the geometric term (∂Π/∂q) f_ground,
    which is of order |f_ground|/l_half-bar ≈ 10² N/m against the contact stiffness ≈ 10⁵ N/m)."""
    fg = ground_force(m)
    dfg = ca.jacobian(fg, m.x)
    rows = [None] * m.nq
    for idx, Pi in leg_projectors(m):
        blk = Pi @ dfg[idx, :]
        for r, i in enumerate(idx):
            rows[i] = blk[r, :]
    J = ca.vertcat(*rows)
    f = ca.Function(name, [m.x, m.u, m.p], [J], ["x", "u", "p"], ["jac"])
    return {name: f}, [(name, list(range(m.nq, m.nx)), list(range(m.nx)))]


def standard_setup(progress: bool = False):
    """(model, params, p, rest state, library with the exact x-only Jacobian blocks, their specs)."""
    m, par, pv = model_and_params()
    x0 = rest(m, pv)
    fe, se = jacobian_functions(m, 4)
    lib, _ = library(m, fe, progress=progress)
    return m, par, pv, x0, lib, se
