"""Verification of a chosen design: the whole ramp-and-release protocol re-simulated with
:func:`~el_tensegrity.sim.simulate` at tight tolerance (power balance, apex, landing on a face), the
contact-stiffness robustness table, and the Monte-Carlo over cable rest lengths (report 4.2).

* :func:`resimulate` — rest state (settled), ramp 0 → τ_p over the envelope's ramp time (≥ 0.5 s), hold
  1 s, release, 2 s after the release; the apex and the power balance from ``simulate``'s bookkeeping;
  ``rests_on_face``: at the end every velocity is small and the three lowest end nodes on the ground are a
  hull face of the structure (open: it can jump again at once; closed: it must roll first).
* :func:`contact_robustness` — the same run with each of the ground stiffness, the joint-stop barrier
  (its energy scale E₀, which scales the barrier's force and stiffness at every angle) and the
  member-contact stiffness ×0.5 and ×2; the apex change relative to the nominal run.
* :func:`rest_length_montecarlo` — ``n`` robots with every cable rest length perturbed by a uniform
  ±``tol_m`` (report 4.2: ±0.3 cm), each evaluated by the co-design's release jump from its own static
  compressed state (:class:`~.evaluate.JumpEvaluator` on the perturbed vector), through any
  ``concurrent.futures.Executor``; median and 10th percentile of the apex rise.
"""

from __future__ import annotations

import time

import numpy as np

from ..scenarios.jumps import jump_actuation, jump_metrics, rest_state
from ..sim import simulate

__all__ = ["resimulate", "energy_budget", "contact_robustness", "rest_length_montecarlo", "landing_face", "STIFFNESS_ENTRIES"]

#: (label, runtime entry) of the contact and barrier stiffnesses scaled by :func:`contact_robustness`.
STIFFNESS_ENTRIES = (("ground stiffness", "ground_stiffness"),
                     ("joint-stop barrier", "limit_energy"),
                     ("member-contact stiffness", "member_contact_stiffness"))


def landing_face(model, x, p, *, ground_tol_m: float = 3e-3, speed_tol_m_s: float = 0.05) -> dict:
    """Whether the state ``x`` rests on a face: all node speeds below ``speed_tol_m_s`` and the three
    lowest end nodes within ``ground_tol_m`` of the ground forming a hull face."""
    t = model.topology
    q, v = model.split_state(x)
    X = q.reshape(-1, 3)[:model.n_end]
    V = v.reshape(-1, 3)
    low = tuple(sorted(int(i) for i in np.argsort(X[:, 2])[:3]))
    faces = {tuple(sorted(f)) for f in t.faces()} if hasattr(t, "faces") else set()
    open_faces = {tuple(sorted(f)) for f in t.open_faces()}
    on_ground = bool(np.all(X[list(low), 2] < ground_tol_m))
    speed = float(np.max(np.linalg.norm(V, axis=1)))
    is_face = low in faces or low in open_faces
    return {"nodes": list(low), "on_ground": on_ground, "is_face": bool(is_face), "open": low in open_faces,
            "max_node_speed_m_s": speed,
            "ok": bool(on_ground and is_face and speed < speed_tol_m_s)}


def resimulate(model, p, tau_peak: float, *, face=None, ramp_s: float = 0.5, hold_s: float = 1.0,
               after_release_s: float = 2.0, rtol: float = 1e-9, atol: float | None = None,
               progress: bool = False, return_result: bool = False):
    """The whole protocol with ``simulate`` (see the module doc).  Returns the jump metrics plus
    ``rests_on_face``, ``power_balance_relative``, ``rtol`` and the wall time (and the
    :class:`~el_tensegrity.sim.SimulationResult` too with ``return_result=True``)."""
    t0 = time.perf_counter()
    face = tuple(face) if face is not None else model.topology.default_face
    atol = 1e-3 * rtol if atol is None else atol
    x0 = rest_state(model, p, face, 0.0, progress=progress)
    act, t_rel = jump_actuation(model, face, tau_peak, ramp=ramp_s, hold=hold_s)
    res = simulate(model, p, x0, act, (0.0, t_rel + after_release_s), rtol=rtol, atol=atol, progress=progress)
    rest_z = float(res.com[0, 2])
    met = jump_metrics(model, p, res, rest_z, t_rel)
    met.update({"rtol": rtol, "atol": atol, "ramp_s": ramp_s, "hold_s": hold_s, "tau_peak_Nm": float(tau_peak),
                "rests_on_face": landing_face(model, res.x[-1], p), "wall_s": time.perf_counter() - t0})
    return (met, res) if return_result else met


def energy_budget(evaluator, ev) -> dict:
    """Where the stored energy of an evaluation goes by the end of the push-off (J): ``U`` (eq 2.15), the
    energy dissipated by each mechanism, the COM's translational kinetic energy at T (what lifts the robot:
    ``½ m ż_G²`` of it becomes ``m g`` × the rise above the take-off COM height), the rest of the kinetic
    energy (rotation and vibration: lost to the jump) and the elastic energy still stored at T relative to
    the rest state; ``η = m g rise / U``."""
    from ..model.dissipation import DISSIPATION_TERMS
    from ..model.energies import POTENTIAL_TERMS

    m = evaluator.model
    p = evaluator.space.to_p(ev.z[:-1])
    o = ev.outputs
    E = m["energy"]
    names = ["kinetic", *POTENTIAL_TERMS, "total"]
    e_rest = dict(zip(names, (float(v) for v in E(o["x_rest"][:m.nq], o["x_rest"][m.nq:], p))))
    e_T = dict(zip(names, (float(v) for v in E(o["x_T"][:m.nq], o["x_T"][m.nq:], p))))
    _, vG, mass = m["com"](o["x_T"][:m.nq], o["x_T"][m.nq:], p)
    vG, mass = np.asarray(vG).ravel(), float(mass)
    ke_com = 0.5 * mass * float(vG @ vG)
    U = float(o["stored_energy_J"][0])
    elastic = {k: e_T[k] - e_rest[k] for k in ("cable", "torsion", "barrier", "roll", "ground", "member_contact")}
    g = float(m.layout.unpack(p)["gravity"][0])
    return {"stored_energy_J": U, "dissipated_J": dict(zip(DISSIPATION_TERMS, map(float, o["dissipated_J"]))),
            "com_translation_kinetic_J": ke_com, "com_vertical_kinetic_J": 0.5 * mass * float(vG[2]) ** 2,
            "other_kinetic_J": e_T["kinetic"] - ke_com, "elastic_left_J": elastic,
            "gravity_gain_J": e_T["gravity"] - e_rest["gravity"], "mass_kg": mass,
            "efficiency": mass * g * ev.rise_m / U if U > 0 else float("nan")}


def contact_robustness(model, p, tau_peak: float, *, factors=(0.5, 2.0), rtol: float = 1e-6,
                       nominal: dict | None = None, progress: bool = False, **kw) -> dict:
    """Apex rise with each stiffness of :data:`STIFFNESS_ENTRIES` scaled by each factor (full protocol at
    ``rtol``).  Returns ``{"nominal_rise_m", "rows": [{label, entry, factor, rise_m, change}], "max_change"}``."""
    lay = model.layout
    nom = nominal if nominal is not None else resimulate(model, p, tau_peak, rtol=rtol, progress=progress, **kw)
    rows = []
    for label, entry in STIFFNESS_ENTRIES:
        for f in factors:
            pp = np.array(p, float, copy=True)
            pp[lay.slice(entry)] *= f
            r = resimulate(model, pp, tau_peak, rtol=rtol, progress=progress, **kw)
            rows.append({"label": label, "entry": entry, "factor": f, "rise_m": r["apex_rise_m"],
                         "change": r["apex_rise_m"] / nom["apex_rise_m"] - 1.0})
    return {"nominal_rise_m": nom["apex_rise_m"], "rtol": rtol, "rows": rows,
            "max_change": float(max(abs(r["change"]) for r in rows))}


def _mc_one(args):
    factory, d, tau, rest_lengths = args
    ev = factory()
    try:
        return ev.evaluate_p(ev.space.to_p(d), tau, overrides={"cable_rest_length": rest_lengths})
    except Exception as err:  # noqa: BLE001 — one failed robot is a data point, not the end of the study
        return {"rise_m": float("nan"), "error": f"{type(err).__name__}: {err}"}


def rest_length_montecarlo(evaluator_factory, d, tau_peak: float, *, n: int = 50, tol_m: float = 0.003,
                           seed: int = 0, executor=None) -> dict:
    """``n`` robots with cable rest lengths ``l0 + U(−tol_m, tol_m)`` (see the module doc)."""
    ev = evaluator_factory()
    p = ev.space.to_p(d)
    l0 = p[ev.model.layout.slice("cable_rest_length")]
    rng = np.random.default_rng(seed)
    samples = [l0 + rng.uniform(-tol_m, tol_m, l0.size) for _ in range(n)]
    jobs = [(evaluator_factory, np.asarray(d, float), float(tau_peak), s) for s in samples]
    if executor is None:
        out = [_mc_one(j) for j in jobs]
    else:
        out = [f.result() for f in [executor.submit(_mc_one, j) for j in jobs]]
    rise = np.array([o["rise_m"] for o in out], float)
    ok = np.isfinite(rise)
    return {"n": n, "tol_m": tol_m, "seed": seed, "n_failed": int(np.sum(~ok)),
            "median_rise_m": float(np.median(rise[ok])) if ok.any() else float("nan"),
            "p10_rise_m": float(np.percentile(rise[ok], 10)) if ok.any() else float("nan"),
            "min_rise_m": float(np.min(rise[ok])) if ok.any() else float("nan"),
            "max_rise_m": float(np.max(rise[ok])) if ok.any() else float("nan"),
            "rises_m": rise.tolist(), "errors": [o.get("error") for o in out if "error" in o]}
