r"""The one-call driver: :func:`best_jump` — build the OCP, find the baseline, solve (multi-start), verify.

    res = et.ocp.best_jump(model, params, phase="whole", actuator="winding", motor="envelope", knots=7)
    res.verified["apex_rise_m"], res.profile (a TorqueProfile: save_profile(path, res.profile))

Steps: (1) :class:`~el_tensegrity.ocp.problem.JumpOCP` and its transcription (single or multiple shooting);
(2) the best ramp-and-release (:mod:`~el_tensegrity.ocp.baseline`), the first start; (3) ``starts − 1``
further seeded starts (random knots inside the bounds, random wind-up time), solved serially in this process
or, with ``executor`` (any :class:`concurrent.futures.Executor`, as :func:`el_tensegrity.studies.sweep`),
in parallel — each worker rebuilds the problem once from a picklable :class:`ProblemSpec`; (4) the best
feasible solution (highest objective among the solves whose constraint groups all hold) is re-simulated by
:func:`~el_tensegrity.ocp.verify.verify`.  ``converged`` is True when IPOPT reported success *and* every
constraint group holds *and* (if verified) the re-simulated apex agrees with the prediction within 0.5 %.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..control.profile_io import TorqueProfile, motor_labels
from ..io import jsonable
from ..model import ENERGY_TERMS
from ..params import Params
from .baseline import best_ramp_and_release
from .nlp import solve_nlp
from .problem import JumpOCP
from .transcription import TRANSCRIPTIONS, multiple_shooting, single_shooting
from .verify import verify as verify_profile

__all__ = ["best_jump", "BestJump", "ProblemSpec", "predicted_metrics", "projected_candidates", "APEX_AGREEMENT"]

#: Relative agreement of the re-simulated apex with the optimiser's prediction that counts as verified.
APEX_AGREEMENT = 0.005


@dataclass(frozen=True)
class ProblemSpec:
    """Everything needed to rebuild a transcribed problem in another process (picklable)."""

    params: dict
    ocp_kw: dict
    transcription: str = "single"
    sensitivities: str = "forward"
    model_kw: dict = field(default_factory=lambda: {"fidelity": "jointed", "ground": True})

    def build(self):
        from ..model import build_model

        key = repr((sorted(self.params.items()), sorted(self.ocp_kw.items()), self.transcription, self.sensitivities,
                    sorted(self.model_kw.items())))
        if key not in _WORKER_CACHE:
            model = build_model(**self.model_kw)
            ocp = JumpOCP(model, Params.from_dict(self.params), **self.ocp_kw)
            _WORKER_CACHE[key] = transcribe(ocp, self.transcription, self.sensitivities)
        return _WORKER_CACHE[key]


_WORKER_CACHE: dict = {}


def transcribe(ocp, transcription: str = "single", sensitivities: str = "forward", threads: int = 2):
    if transcription not in TRANSCRIPTIONS:
        raise ValueError(f"transcription = {transcription!r} is not allowed: choose one of {TRANSCRIPTIONS}")
    if transcription == "single":
        return single_shooting(ocp, sensitivities)
    return multiple_shooting(ocp, threads=threads, sensitivities=sensitivities)


def _run_start(tr, z0, solve_kw, label):
    x0 = tr.initial_guess(z0)
    try:
        sol = solve_nlp(tr.nlp, tr.ocp.par, x0, label=label, **solve_kw)
    except (RuntimeError, FloatingPointError) as exc:
        return {"z0": z0, "error": f"{type(exc).__name__}: {exc}", "objective": -math.inf, "feasible": False}
    out = {"z0": z0, "z": tr.z_of(sol.x), "x": sol.x, "objective": -sol.f, "success": sol.success,
           "status": sol.status, "iterations": sol.iterations, "wall_time_s": sol.wall_time_s,
           "feasible": not sol.constraints["failed"], "constraints": sol.constraints, "stats": sol.stats,
           "history": sol.history, "projected": False}
    # a solver may end below an iterate it passed or below its own feasible start (a quasi-Newton step into a
    # worse basin, a line search that traded objective for constraint margin): the best feasible point seen
    # — start, iterates, end — is the result, and the status says so
    fg0 = tr.nlp.fg(x0, tr.ocp.par).full().ravel()
    cands = [(float(-fg0[0]), x0, "the start")] if not tr.nlp.report(fg0[1:])["failed"] else []
    cands += [(-h["f"], h["x"], f"iterate {k}") for k, h in enumerate(sol.history)
              if "x" in h and h.get("constraint_violation", np.inf) <= 1e-5]
    if tr.kind == "multiple":
        # the end point first: of equal profiles, the solver's own end point gives the label
        cands += projected_candidates(tr, [(sol.x, "the end point")]
                                      + [(h["x"], f"iterate {k}") for k, h in enumerate(sol.history) if "x" in h])
    best = max(cands, key=lambda c: c[0], default=None)
    if best is not None and (best[0] > out["objective"] + 1e-12 or not out["feasible"]):
        fgb = tr.nlp.fg(best[1], tr.ocp.par).full().ravel()
        # a projection of the solver's own end point keeps its success flag (it only closes the continuity gap)
        success = bool(sol.success) and best[2] == "the end point, projected"
        out.update({"z": tr.z_of(best[1]), "x": best[1], "objective": float(-fgb[0]), "feasible": True,
                    "success": success, "constraints": tr.nlp.report(fgb[1:]),
                    "projected": best[2].endswith(", projected"),
                    "status": f"{sol.status}; " + (f"ended at {out['objective']:.6g} below {best[2]}"
                                                   if out["feasible"] else
                                                   f"ended infeasible ({out['objective']:.6g}, groups "
                                                   f"{out['constraints']['failed']})")
                              + f"; the best feasible point, {best[2]} ({best[0]:.6g}), is kept"})
    out["history"] = [{k: v for k, v in h.items() if k != "x"} for h in sol.history]
    return out


def projected_candidates(tr, points) -> list:
    """Multiple shooting's iterates made continuous: for each ``(x, label)``, the profile ``z`` of ``x`` with its
    stage start states re-integrated in one piece through the same stage integrators
    (:meth:`~el_tensegrity.ocp.transcription.Transcription.initial_guess`: the continuity rows are zero by
    construction, ≈ 1e-16), evaluated by the transcription's own ``fg``; returns
    ``(objective, x_projected, label + ", projected")`` for those whose every constraint group then holds.

    Why: an iterate's stage end states carry integration noise that the continuity rows see at the 1e-5 level
    (docs/ocp.md, "Multiple shooting"), so an iterate can be a good profile and still fail the continuity bound;
    its projection is the trajectory the profile really produces — what ``simulate`` replays.  The cost is one
    integration of the horizon per point, ≈ 1/(n_z + nx·(S−1)) of a multiple-shooting Jacobian.
    """
    out, seen = [], set()
    for x, label in points:
        z = tr.z_of(x)
        key = tuple(np.round(z, 12))
        if key in seen or not np.all(np.isfinite(z)):
            continue
        seen.add(key)
        try:
            xp = tr.initial_guess(z)
            fg = tr.nlp.fg(xp, tr.ocp.par).full().ravel()
        except RuntimeError:  # an integration failure of this profile: not a candidate
            continue
        if np.all(np.isfinite(fg)) and not tr.nlp.report(fg[1:])["failed"]:
            out.append((float(-fg[0]), xp, f"{label}, projected"))
    return out


def _remote_start(spec: ProblemSpec, z0, solve_kw, label):
    return _run_start(spec.build(), z0, {**solve_kw, "progress": False}, label)


def random_starts(ocp, n: int, seed: int = 0) -> list[np.ndarray]:
    """``n`` seeded random decision vectors inside the bounds (wind-up time uniform in its bounds; knots
    uniform in the actuator's torque range, sorted upwards in the wind-up so that it winds the spring)."""
    rng = np.random.default_rng(seed)
    lb, ub = ocp.bounds()
    prof = ocp.profile
    out = []
    for _ in range(n):
        z = rng.uniform(lb, ub)
        if prof.has_wind_up:
            for c in range(prof.channels):
                idx = [prof.knot_index(c, "wind_up", k) for k in range(prof.n_wind_up_knots)]
                z[idx] = np.sort(rng.uniform(0.0, ub[idx]))
                z[idx[0]] = 0.0
        out.append(z)
    return out


def predicted_metrics(ocp, z) -> dict:
    """The optimiser's own figures of ``z`` (OCP integrators): apex rise, distance, stored energy at release,
    motor work and energy dissipated by each mechanism up to the end of the push-off."""
    from ..model import DISSIPATION_TERMS

    out = ocp.outputs_function()(z, ocp.par)
    names = ocp.outputs_function().name_out()
    o = dict(zip(names, out))
    m, p = ocp.model, ocp.p
    nq = m.nq
    xr = o["x_release"].full().ravel()
    e_rel = [float(v) for v in m["energy"](xr[:nq], xr[nq:], p)]
    e_rest = [float(v) for v in m["energy"](ocp.q_rest, np.zeros(nq), p)]
    terms = dict(zip(list(ENERGY_TERMS) + ["total"], np.subtract(e_rel, e_rest)))
    U = float(terms.get("torsion", 0.0) + terms.get("cable", 0.0))
    mass = float(m["com"](ocp.q_rest, np.zeros(nq), p)[2])
    g = float(m.layout.unpack(p)["gravity"][0])
    h = float(o["apex_rise_m"])
    diss = o["dissipated_J"].full().ravel()
    return {"apex_rise_m": h, "distance_m": float(o["distance_m"]), "objective": float(o["objective"]),
            "stored_energy_J": U, "motor_work_J": float(np.sum(o["motor_work_J"].full())),
            "dissipated_J": {k: float(v) for k, v in zip(DISSIPATION_TERMS, diss)},
            "efficiency": m_g_h(mass, g, h) / U if U > 0 else None, "mass_kg": mass,
            "wind_up_s": ocp.profile.wind_up_time(z, ocp.T_max), "end_time_s": ocp.end_time(z)}


def m_g_h(mass, g, h):
    return mass * g * h


@dataclass
class BestJump:
    """What :func:`best_jump` returns (see the module docstring)."""

    ocp: JumpOCP
    z: np.ndarray
    objective: float
    predicted: dict
    verified: dict | None
    baseline: dict
    baseline_predicted: dict
    starts: list
    best_start: int
    converged: bool
    constraints: dict
    solver: dict
    wall_time_s: float

    @property
    def apex_rise_m(self) -> float:
        return float(self.verified["apex_rise_m"] if self.verified else self.predicted["apex_rise_m"])

    @property
    def profile(self) -> TorqueProfile:
        """The optimum as a replayable :class:`~el_tensegrity.control.profile_io.TorqueProfile`."""
        ocp = self.ocp
        tab = ocp.table(self.z)
        start = {"state": "compressed" if ocp.phase == "release" else "rest", "face": list(ocp.face),
                 "torque_Nm": ocp.hold_torque, "x0": ocp.x0,
                 "rest_com_height_m": float(ocp.com_rest[2])}
        metrics = {"predicted": self.predicted,
                   "resimulated": None if self.verified is None else _verified_summary(self.verified)}
        return TorqueProfile(tab.t, tab.U, motor_labels(ocp.model.topology), start,
                             ocp.params.to_dict() if ocp.params is not None else None,
                             {"fidelity": ocp.model.fidelity, "ground": bool(ocp.model.ground),
                              "member_contact": bool(ocp.model.member_contact),
                              "motor_envelope": bool(ocp.model.motor_envelope)},
                             jsonable(metrics), jsonable({"producer": "el_tensegrity.ocp.best_jump",
                                                          "problem": ocp.describe(), "solver": self.solver,
                                                          "converged": self.converged}),
                             ocp.profile.wind_up_time(self.z, ocp.T_max))

    def summary(self) -> dict:
        """JSON-ready summary (no trajectories)."""
        return jsonable({"converged": self.converged, "objective": self.objective, "z": self.z,
                         "problem": self.ocp.describe(), "predicted": self.predicted,
                         "verified": None if self.verified is None else _verified_summary(self.verified),
                         "baseline": {k: v for k, v in self.baseline.items() if k != "grid"},
                         "baseline_grid": self.baseline.get("grid"), "baseline_predicted": self.baseline_predicted,
                         "starts": [{k: v for k, v in s.items() if k not in ("history", "x", "stats", "constraints")}
                                    for s in self.starts],
                         "best_start": self.best_start, "constraints": self.constraints, "solver": self.solver,
                         "wall_time_s": self.wall_time_s})


def _verified_summary(v: dict) -> dict:
    m = v["metrics"]
    keep = ("apex_rise_m", "distance_landing_m", "distance_apex_m", "stored_energy_J", "efficiency", "motor_work_J",
            "take_off_time_s", "apex_time_s", "flight_time_s", "clearance_m", "budget")
    return {**{k: v[k] for k in v if k != "metrics"}, "jump": {k: m.get(k) for k in keep}}


def best_jump(model, params, *, phase: str = "whole", actuator: str | None = None, motor: str | None = None,
              objective: str = "height", knots: int = 7, symmetric: bool = True, transcription: str = "single",
              solver: str = "scipy-slsqp", hessian: str = "limited-memory", sensitivities: str = "forward",
              starts: int = 1, seed: int = 0, executor=None, max_iter: int = 40, tol: float = 1e-6,
              verify: bool = True, stiffness_factors=(0.5, 2.0), verify_rtol: float = 1e-9, z0=None,
              progress: bool = True, ocp: JumpOCP | None = None, **ocp_kw) -> BestJump:
    """Optimise the jumping pair's torque profile for the best jump (see the module docstring).

    ``phase``, ``actuator``, ``motor``, ``objective``, ``knots``, ``symmetric`` and ``ocp_kw`` define the
    :class:`~el_tensegrity.ocp.problem.JumpOCP` (or pass a built ``ocp``); ``transcription`` ``single`` |
    ``multiple``; ``solver`` (default ``scipy-slsqp``: from the bound-active ramp-and-release start it improves
    monotonically, see docs/ocp.md "Solvers"; ``ipopt`` the alternative) and ``hessian``/``max_iter``/``tol``
    go to :func:`~el_tensegrity.ocp.nlp.solve_nlp`;
    ``starts`` the number of starts (the first is the best ramp-and-release, or ``z0`` when given — a warm
    start); ``executor`` runs the further starts in parallel; ``verify`` re-simulates the optimum at
    ``verify_rtol`` with the contact stiffnesses scaled by ``stiffness_factors``.
    """
    t0 = time.perf_counter()
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 1:
        raise ValueError(f"starts = {starts!r} is not allowed: an integer >= 1")
    kw = dict(phase=phase, actuator=actuator, motor=motor, objective=objective, knots=knots, symmetric=symmetric,
              **ocp_kw)
    if ocp is None:
        ocp = JumpOCP(model, params, **kw)
    tr = transcribe(ocp, transcription, sensitivities)
    base = best_ramp_and_release(single_shooting(ocp) if transcription != "single" else tr)
    solve_kw = {"solver": solver, "hessian": hessian, "max_iter": max_iter, "tol": tol, "progress": progress}
    first = base["z"] if z0 is None else np.clip(np.asarray(z0, float).ravel(), *ocp.bounds())
    zs = [first] + random_starts(ocp, starts - 1, seed)
    if len(zs) > 1 and isinstance(executor, ThreadPoolExecutor):
        raise ValueError("executor: a ThreadPoolExecutor is not supported for the multi-start (each worker "
                         "rebuilds and loads the compiled problem; a thread pool was seen to hang): use a "
                         "ProcessPoolExecutor, a Dask client's executor or executor=None (serial)")
    runs: list = [None] * len(zs)
    if len(zs) == 1 or executor is None:
        for i in range(len(zs)):
            runs[i] = _run_start(tr, zs[i], solve_kw, f"start {i + 1}/{len(zs)}")
    else:
        if ocp.params is None:
            raise ValueError("a parallel multi-start needs params as a Params (workers rebuild the problem)")
        spec = ProblemSpec(ocp.params.to_dict(), dict(ocp.init_kw), transcription, sensitivities,
                           {"fidelity": ocp.model.fidelity, "ground": bool(ocp.model.ground),
                            "member_contact": bool(ocp.model.member_contact),
                            "motor_envelope": bool(ocp.model.motor_envelope)})
        # every start, the first included, goes to the pool: its workers are the only solving processes
        futs = {executor.submit(_remote_start, spec, zs[i], solve_kw, f"start {i + 1}"): i for i in range(len(zs))}
        for f, i in futs.items():
            try:
                runs[i] = f.result()
            except Exception as exc:  # noqa: BLE001 - a worker died: recorded, the others go on
                runs[i] = {"z0": zs[i], "error": f"{type(exc).__name__}: {exc}", "objective": -math.inf,
                           "feasible": False}
    ok = [i for i, r in enumerate(runs) if r.get("feasible")]
    pool = ok or [i for i, r in enumerate(runs) if "z" in r]
    if not pool:
        raise RuntimeError(f"every start failed: {[r.get('error') for r in runs]}")
    b = max(pool, key=lambda i: runs[i]["objective"])
    best = runs[b]
    z = best["z"]
    pred = predicted_metrics(ocp, z)
    ver = None
    if verify:
        ver = verify_profile(ocp, z, pred["apex_rise_m"], rtol=verify_rtol, stiffness_factors=stiffness_factors,
                             progress=False)
    converged = bool(best.get("success")) and bool(best.get("feasible"))
    if ver is not None and ver["apex_error_rel"] is not None:
        converged = converged and abs(ver["apex_error_rel"]) <= APEX_AGREEMENT
    solver_info = {"solver": solver, "hessian": hessian, "transcription": transcription,
                   "sensitivities": sensitivities, "status": best.get("status"), "success": best.get("success"),
                   "iterations": best.get("iterations"), "wall_time_s": best.get("wall_time_s"),
                   "evaluations": best.get("stats"), "history": best.get("history"), "max_iter": max_iter, "tol": tol,
                   "starts": len(zs), "seed": seed}
    return BestJump(ocp, z, float(best["objective"]), pred, ver, base, predicted_metrics(ocp, base["z"]), runs, b,
                    converged, best.get("constraints", {}), solver_info, time.perf_counter() - t0)
