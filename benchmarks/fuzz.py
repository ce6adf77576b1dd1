"""Fuzz harness (issue 11): random valid designs through validation, form finding and a short release jump.

``python benchmarks/fuzz.py [--n 200] [--seed 0] [--box wide|near] [--workers 2] [--no-jump] [--json FILE]``

Every case is a point drawn from the rule table's bounds (:mod:`el_tensegrity.params.sampling`: log-uniform
over ± ``decades`` around the standard value for fields without an upper bound, uniform over the allowed
interval for bounded ones), run through

1. validation (``Params(**values)``: per-field, cross-field and plausibility rules),
2. form finding (``formfind``, relaxed and compressed at the motor torque, ``bc="support"``),
3. a short release jump (``scenarios.release_jump``: rest state, then ``--duration`` s after the release at
   ``--torque-fraction`` of the motor limit), inside ``run_limits(max_wall_s, max_steps_per_second)``,

and classified (:data:`OUTCOMES`):

* ``ok`` — every stage finished with a finite result whose checks pass (form finding: a documented
  status with finite figures, no U/h for an invalid state; jump: finite trajectory, power balance within
  ``--power-tol``, rigid members within 1e-6 m, finite metrics);
* ``clear error`` — a documented failure: a refused design (``ParameterError``, or a ``ValueError`` from a
  stage that refuses it, e.g. a jump without gravity), a documented statics
  status other than converged, an integration failure (``SimulationError``), a run bound
  (``RunLimitExceeded``), a rest state not reached, a failed power check; its ``kind`` says which;
* ``crash`` — any other exception (what the CLI would report as an internal error, exit 3);
* ``hang`` — the case was still running at the hard timeout (``max_wall_s`` + ``--grace``) and its worker
  was killed: a bound that did not hold;
* ``silent wrong`` — a stage reported success with a NaN, an inconsistent power balance, a drifting
  member or a figure where none may be.

Cases run in worker processes (``--workers``); a worker whose case exceeds the hard timeout is killed and
replaced.  The figures are printed as JSON lines (``{"name": ..., "value": ...}``) and, with ``--json``,
every case's record is written.  ``tests/test_fuzz.py`` runs the same :func:`run_case` under hypothesis.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import queue
import sys
import time
import traceback
from pathlib import Path

import numpy as np

OUTCOMES = ("ok", "clear error", "crash", "hang", "silent wrong")
POWER_TOL = 1e-4
#: Rigid-member drift allowed at the end of a jump (m), for the accuracy preset the harness runs at
#: (``legacy``: rtol 1e-6, atol 1e-9; the optimal robot's 0.2 s release jump at 40 N·m: 3e-8 m).  The default preset
#: (rtol 1e-5, atol 1e-7 m) lets the standard robot itself drift 5–18 µm, so this bound does not apply to it.
MEMBER_TOL_M = 1e-6

BOXES = {
    "wide": {"decades": 1.0, "fraction": 1.0},  # the rule table's bounds (± 1 decade for open-ended fields)
    "near": {"decades": 0.3, "fraction": 0.1},  # around the optimal robot: designs a user would try
}


def draw(seed: int, n: int, box: str = "wide") -> list[dict]:
    """``n`` field-valid designs (dicts; some may break a plausibility rule) from ``seed``."""
    from el_tensegrity.params import preset
    from el_tensegrity.params.sampling import random_values, sampling_box

    base = preset("standard" if box == "wide" else "optimal")
    b = sampling_box(base=base, **BOXES[box])
    rng = np.random.default_rng(seed)
    return [random_values(rng, b, base=base) for _ in range(n)]


# ---------------------------------------------------------------------------------------------- checks
def _finite(x) -> bool:
    try:
        return bool(np.all(np.isfinite(np.asarray(x, float))))
    except (TypeError, ValueError):
        return False


def check_formfind(res) -> list[str]:
    """Problems that would make a form-finding result silently wrong."""
    from el_tensegrity.statics.status import INVALID_STATUSES, RESIDUAL_TOL_N, STATUSES

    bad = []
    if res.status not in STATUSES:
        bad.append(f"undocumented status {res.status!r}")
    for nm, st in (("relaxed", res.relaxed), ("compressed", res.compressed)):
        if st is None:
            continue
        if st.status == "converged":
            if not _finite(st.q):
                bad.append(f"{nm}: converged with non-finite coordinates")
            r = st.certificate.get("residual_N")
            if r is None or not (r <= 10 * RESIDUAL_TOL_N):
                bad.append(f"{nm}: converged with residual {r}")
    summ = res.summary()
    if res.valid and res.compressed is not None:
        if summ.get("U_J") is None:
            bad.append("valid result without U_J")
        # h = U sin θ/(m g) is undefined (NaN) without gravity or a jumping angle: then None is right
        if summ.get("h_estimate_m") is None and math.isfinite(res.h_estimate_m):
            bad.append("valid result without h_estimate_m")
    if res.status in INVALID_STATUSES:
        for k in ("U_J", "h_estimate_m", "motor_work_J"):
            if summ.get(k) is not None:
                bad.append(f"{res.status} result reports {k} = {summ[k]}")
    for k, v in summ.items():
        if isinstance(v, float) and not math.isfinite(v):
            bad.append(f"summary {k} = {v}")
    return bad


def check_jump(model, pv, res, m, power_tol: float = POWER_TOL) -> tuple[list[str], str | None]:
    """``(problems, failed check)``: problems make a reported success silently wrong; a failed check (the
    power balance) is a documented failure (the CLI exits 1)."""
    bad = []
    for nm, arr in (("state", res.x), ("power residual", res.power_residual), ("energy", res.energy["total"])):
        if not _finite(arr):
            bad.append(f"non-finite {nm}")
    D = sum(v for v in res.dissipated.values())
    W = res.motor_work.sum(axis=1)
    E = res.energy["total"]
    r = E - E[0] + D - W
    if _finite(r) and _finite(res.power_residual) and np.max(np.abs(r - res.power_residual)) > 1e-9 * max(res.energy_scale, 1):
        bad.append("power residual inconsistent with the energies")
    for k in ("apex_rise_m", "clearance_m", "flight_time_s", "power_balance_relative", "rest_com_height_m"):
        v = m.get(k)
        if k == "flight_time_s" and v is None and m.get("landed") is False:
            continue  # still airborne at the end of the run: no flight time yet, as documented
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            bad.append(f"metric {k} = {v}")
    if isinstance(m.get("flight_time_s"), float) and m["flight_time_s"] < 0:
        bad.append("negative flight time")
    if model.n_constraints:
        g = model["constraints"](res.q[-1], res.v[-1], pv)[0].full()
        if not (np.max(np.abs(g)) <= MEMBER_TOL_M):
            bad.append(f"rigid members drift {np.max(np.abs(g)):.2e} m")
    failed = None
    rel = m.get("power_balance_relative")
    if isinstance(rel, float) and math.isfinite(rel) and rel > power_tol:
        failed = f"power balance {rel:.2e} > {power_tol:g}"
    return bad, failed


# ---------------------------------------------------------------------------------------------- one case
def _clear_errors():
    from el_tensegrity.params import ParameterError
    from el_tensegrity.sim import IntegrationError, SimulationError
    from el_tensegrity.sim.limits import RunLimitExceeded

    # ValueError: an input the library refuses with a one-line message (the CLI's exit code 2)
    out = [ParameterError, SimulationError, IntegrationError, RunLimitExceeded, ValueError]
    try:
        from el_tensegrity.scenarios import RestStateError

        out.append(RestStateError)
    except ImportError:
        pass
    return tuple(out)


def _kind(exc) -> str:
    lim = getattr(exc, "limit", "")
    if lim:
        return {"max_wall_s": "wall-clock limit", "max_steps_per_second": "step budget"}[lim]
    name = type(exc).__name__
    if name == "RuntimeError" and "not at rest" in str(exc):
        return "not at rest"
    return {"ImplausibleParameters": "implausible", "ParameterError": "invalid", "ValueError": "refused"}.get(name, name)


_MODELS: dict = {}


def _model(fidelity: str):
    if fidelity not in _MODELS:
        from el_tensegrity.model import build_model
        from el_tensegrity.topology import icosahedron

        _MODELS[fidelity] = build_model(icosahedron(), fidelity, ground=True)
    return _MODELS[fidelity]


def run_case(values: dict, *, jump: bool = True, fidelity: str = "jointed", mode: str = "compiled",
             duration: float = 0.2, torque_fraction: float = 0.8, accuracy: str = "legacy", power_tol: float = POWER_TOL,
             max_wall_s: float | None = 120.0, max_steps_per_second: float | None = None) -> dict:
    """Run one design through the stages; a JSON-ready record with ``outcome`` (:data:`OUTCOMES`),
    ``stage`` (where it ended), ``kind`` and ``message``."""
    import warnings

    from el_tensegrity.params import Params
    from el_tensegrity.scenarios import release_jump
    from el_tensegrity.sim.limits import run_limits
    from el_tensegrity.statics import formfind

    rec = {"outcome": "ok", "stage": "params", "kind": None, "message": None, "wall_s": {}}
    clear = _clear_errors()
    t0 = time.perf_counter()

    def end(outcome, kind, message):
        rec.update(outcome=outcome, kind=kind, message=(message or "")[:1500])
        rec["wall_s"]["total"] = time.perf_counter() - t0
        return rec

    try:
        params = Params(**values)
    except clear as exc:
        return end("clear error", _kind(exc), str(exc))
    except Exception as exc:  # noqa: BLE001 - a crash is what the harness looks for
        return end("crash", type(exc).__name__, traceback.format_exc(limit=4))
    try:
        rec["stage"] = "formfind"
        t = time.perf_counter()
        with run_limits(max_wall_s=max_wall_s, max_steps_per_second=max_steps_per_second):
            ff = formfind(params, fidelity=fidelity)
        rec["wall_s"]["formfind"] = time.perf_counter() - t
        rec["formfind_status"] = ff.status
        bad = check_formfind(ff)
        if bad:
            return end("silent wrong", "formfind", "; ".join(bad))
        if not jump:
            return end("ok" if ff.status == "converged" else "clear error",
                       None if ff.status == "converged" else f"formfind {ff.status}", None)
        rec["stage"] = "jump"
        model = _model(fidelity)
        pv = model.parameters(params)
        torque = torque_fraction * params.motor_torque_limit_Nm
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the power balance is checked below
            with run_limits(max_wall_s=max_wall_s, max_steps_per_second=max_steps_per_second):
                res, m = release_jump(model, pv, torque, mode=mode, accuracy=accuracy, duration=duration,
                                      power_tol=power_tol)
        rec["wall_s"]["jump"] = time.perf_counter() - t
        rec["n_steps"] = m.get("n_steps")
        rec["apex_rise_m"] = m.get("apex_rise_m")
        rec["power_balance_relative"] = m.get("power_balance_relative")
        bad, failed = check_jump(model, pv, res, m, power_tol)
        if bad:
            return end("silent wrong", "jump", "; ".join(bad))
        if failed:
            return end("clear error", "check failed", failed)
        return end("ok", None, None)
    except clear as exc:
        return end("clear error", _kind(exc), str(exc))
    except RuntimeError as exc:
        if "not at rest" in str(exc):
            return end("clear error", "not at rest", str(exc))
        return end("crash", type(exc).__name__, f"{exc}\n" + traceback.format_exc(limit=-4))
    except Exception as exc:  # noqa: BLE001
        return end("crash", type(exc).__name__, f"{exc}\n" + traceback.format_exc(limit=-4))


# ---------------------------------------------------------------------------------------------- the CLI
def toml_text(values: dict) -> str:
    """A parameter file holding ``values`` (None: the field is left to the preset)."""
    lines = []
    for k, v in values.items():
        if v is None:
            continue
        lines.append(f"{k} = {json.dumps(v) if isinstance(v, (str, bool)) else repr(float(v))}")
    return "\n".join(lines) + "\n"


def cli_case(values: dict, folder, i: int, *, torque: float = 40.0, max_wall_s: float | None = 120.0,
             hard_timeout: float = 300.0, extra: tuple = ()) -> dict:
    """``el-tensegrity simulate --scenario release-jump --torque TORQUE --params F [--max-wall S]`` on one
    design, in a subprocess killed after ``hard_timeout`` s: ``{exit_code, wall_s, outcome, message}``
    (outcome ``hang`` when killed; ``crash`` for exit code 3 or a signal)."""
    import subprocess

    f = Path(folder) / f"design_{i:03d}.toml"
    f.write_text(toml_text(values))
    cmd = [sys.executable, "-c", "import sys; from el_tensegrity.cli import main; sys.exit(main())", "simulate", "--scenario", "release-jump", "--torque",
           f"{torque:g}", "--params", str(f), *extra]
    if max_wall_s is not None:
        cmd += ["--max-wall", f"{max_wall_s:g}"]
    t = time.perf_counter()
    try:
        cp = subprocess.run(cmd, capture_output=True, text=True, timeout=hard_timeout)
    except subprocess.TimeoutExpired:
        return {"design": str(f), "exit_code": None, "wall_s": time.perf_counter() - t, "outcome": "hang",
                "message": f"still running after {hard_timeout:g} s (killed)"}
    wall = time.perf_counter() - t
    lines = [ln for ln in cp.stderr.splitlines() if ln.startswith("el-tensegrity simulate:")]
    msg = lines[-1] if lines else (cp.stderr.strip().splitlines() or [""])[-1]
    rc = cp.returncode
    outcome = {0: "ok", 1: "clear error", 2: "clear error"}.get(rc, "crash")
    if rc in (1, 2) and not lines:  # a code without the one-line message is a traceback
        outcome = "crash"
    return {"design": str(f), "exit_code": rc, "wall_s": wall, "outcome": outcome, "message": msg[:400]}


# ---------------------------------------------------------------------------------------------- at scale
def _worker(tasks, results, opts):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    while True:
        item = tasks.get()
        if item is None:
            return
        i, values = item
        results.put(("start", i, os.getpid(), time.time()))
        rec = run_case(values, **opts)
        results.put(("done", i, os.getpid(), rec))


def run_many(cases: list[dict], *, workers: int = 2, hard_timeout: float = 300.0, progress: bool = True,
             **opts) -> list[dict]:
    """Run ``cases`` in ``workers`` processes; a case still running after ``hard_timeout`` s is a hang
    (its worker is killed and replaced)."""
    ctx = mp.get_context("spawn")
    tasks, results = ctx.Queue(), ctx.Queue()
    for i, v in enumerate(cases):
        tasks.put((i, v))
    procs: dict = {}

    def spawn():
        p = ctx.Process(target=_worker, args=(tasks, results, opts), daemon=True)
        p.start()
        procs[p.pid] = {"proc": p, "case": None, "t": None}

    for _ in range(workers):
        spawn()
    out: list = [None] * len(cases)
    done = 0
    t0 = time.time()
    while done < len(cases):
        try:
            kind, i, pid, payload = results.get(timeout=1.0)
            if kind == "start":
                if pid in procs:
                    procs[pid].update(case=i, t=payload)
            else:
                out[i] = payload
                done += 1
                if pid in procs:
                    procs[pid].update(case=None, t=None)
                if progress:
                    print(f"  fuzz: {done}/{len(cases)} cases, {time.time() - t0:.0f} s; case {i}: "
                          f"{payload['outcome']} ({payload['kind']})", file=sys.stderr, flush=True)
        except queue.Empty:
            pass
        now = time.time()
        for pid, w in list(procs.items()):
            if w["case"] is not None and now - w["t"] > hard_timeout:
                w["proc"].kill()
                w["proc"].join()
                out[w["case"]] = {"outcome": "hang", "stage": "?", "kind": "hard timeout",
                                  "message": f"still running after {hard_timeout:g} s", "wall_s": {"total": now - w["t"]}}
                done += 1
                del procs[pid]
                spawn()
            elif not w["proc"].is_alive() and w["case"] is not None:  # the worker died (segfault …)
                out[w["case"]] = {"outcome": "crash", "stage": "?", "kind": "worker died",
                                  "message": f"exit code {w['proc'].exitcode}", "wall_s": {}}
                done += 1
                del procs[pid]
                spawn()
    for _ in procs:
        tasks.put(None)
    for w in procs.values():
        w["proc"].join(timeout=10)
    return out


def figures(records: list[dict]) -> dict:
    """The harness's figures: inputs tried, each outcome's count, the kinds of clear errors, wall times."""
    from collections import Counter

    c = Counter(r["outcome"] for r in records)
    kinds = Counter(r["kind"] for r in records if r["outcome"] == "clear error")
    walls = sorted(r["wall_s"].get("total", 0.0) for r in records)
    return {"inputs": len(records), **{o: c.get(o, 0) for o in OUTCOMES},
            "clear_error_kinds": dict(kinds.most_common()),
            "formfind_statuses": dict(Counter(r.get("formfind_status") for r in records if r.get("formfind_status"))),
            "wall_median_s": walls[len(walls) // 2] if walls else None, "wall_max_s": walls[-1] if walls else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="number of designs (default 100)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--box", default="wide", choices=sorted(BOXES))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-jump", action="store_true", help="validation and form finding only")
    ap.add_argument("--fidelity", default="jointed", choices=["jointed", "lumped"])
    ap.add_argument("--duration", type=float, default=0.2, help="simulated time after the release, s")
    ap.add_argument("--max-wall", type=float, default=120.0, help="wall-clock limit per stage, s")
    ap.add_argument("--max-steps-per-second", type=float, default=None, help="step budget (default: the library's)")
    ap.add_argument("--grace", type=float, default=60.0, help="hard timeout = 2 × max-wall + grace (s)")
    ap.add_argument("--json", metavar="FILE", help="write every case's record")
    ap.add_argument("--cli", type=float, metavar="TORQUE", default=None,
                    help="instead: run 'el-tensegrity simulate --scenario release-jump --torque TORQUE --params F "
                         "--max-wall MAX_WALL' on each design, one subprocess each (--workers at a time)")
    ap.add_argument("--no-bounds", action="store_true", help="with --cli: no --max-wall and an unlimited step budget "
                    "(--max-steps-per-second 1e15), to reproduce the runs that never ended")
    args = ap.parse_args(argv)
    cases = draw(args.seed, args.n, args.box)
    if args.cli is not None:
        return _main_cli(args, cases)
    t0 = time.time()
    recs = run_many(cases, workers=args.workers, hard_timeout=2 * args.max_wall + args.grace, jump=not args.no_jump,
                    fidelity=args.fidelity, duration=args.duration, max_wall_s=args.max_wall,
                    max_steps_per_second=args.max_steps_per_second)
    fig = figures(recs)
    fig["wall_total_s"] = time.time() - t0
    fig.update({"seed": args.seed, "box": args.box, "jump": not args.no_jump, "fidelity": args.fidelity})
    for k, v in fig.items():
        print(json.dumps({"bench": "fuzz", "name": k, "value": v}), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"figures": fig, "cases": [{"values": c, **r} for c, r in zip(cases, recs)]},
                                              indent=1, default=str))
    return 0 if fig["crash"] == fig["hang"] == fig["silent wrong"] == 0 else 1


def _main_cli(args, cases) -> int:
    import tempfile
    from concurrent.futures import ThreadPoolExecutor

    folder = Path(tempfile.mkdtemp(prefix="el_tensegrity_fuzz_cli_"))
    hard = 2 * args.max_wall + args.grace
    extra = ("--max-steps-per-second", "1e15") if args.no_bounds else ()
    wall = None if args.no_bounds else args.max_wall
    t0 = time.time()
    with ThreadPoolExecutor(args.workers) as ex:
        futs = [ex.submit(cli_case, v, folder, i, torque=args.cli, max_wall_s=wall, hard_timeout=hard, extra=extra)
                for i, v in enumerate(cases)]
        recs = []
        for i, fu in enumerate(futs):
            r = fu.result()
            recs.append(r)
            print(f"  fuzz --cli: case {i}: exit {r['exit_code']}, {r['wall_s']:.1f} s: {r['message'][:160]}",
                  file=sys.stderr, flush=True)
    from collections import Counter

    fig = {"inputs": len(recs), **{o: sum(r["outcome"] == o for r in recs) for o in OUTCOMES if o != "silent wrong"},
           "exit_codes": dict(Counter(str(r["exit_code"]) for r in recs)),
           "wall_max_s": max(r["wall_s"] for r in recs), "wall_total_s": time.time() - t0, "seed": args.seed,
           "box": args.box, "torque": args.cli, "bounds": not args.no_bounds, "max_wall_s": wall}
    for k, v in fig.items():
        print(json.dumps({"bench": "fuzz-cli", "name": k, "value": v}), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"figures": fig, "cases": [{"values": c, **r} for c, r in zip(cases, recs)]},
                                              indent=1, default=str))
    return 0 if fig["crash"] == fig["hang"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
