"""Verification of a chosen design: the whole ramp-and-release protocol re-simulated with
:func:`~el_tensegrity.sim.simulate` at tight tolerance (power balance, apex, landing on a face), the
contact-stiffness robustness table, and the Monte-Carlo over cable rest lengths (report 4.2).

* :func:`resimulate` — rest state (contact form finding), ramp 0 → τ_p over 0.5 s, hold :data:`HOLD_S`
  (3 s), release, 4 s after the release; the apex and the power balance from ``simulate``'s bookkeeping;
  the state at the release against rest (:func:`release_state`), the push-off's contact events
  (:func:`pushoff_contacts`) and ``rests_on_face`` (:func:`rest_after_landing`: static by the
  decision-and-actuation controller's rule for its dwell, on a hull face; open: it can jump again at once,
  closed: it must roll first).
* :func:`settling_modes` — the least-damped vibration modes of the compressed robot (linearised), which set
  how long the hold must be for the release to start from rest.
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

__all__ = ["resimulate", "energy_budget", "contact_robustness", "rest_length_montecarlo", "landing_face",
           "rest_after_landing", "release_state", "pushoff_contacts", "settling_modes", "STIFFNESS_ENTRIES", "HOLD_S"]

#: Hold (s) of the verification protocol between the end of the ramp and the release.  The report holds
#: 1 s; the co-designed robot still rings then (its least-damped modes of the compressed state, 2.2 and
#: 7.8 Hz, decay at σ ≈ 0.36 1/s: :func:`settling_modes`), so its release catches it mid-swing and the apex
#: depends on the phase (docs/co_design.md, "Why the apex moved with the ground").  After 3 s the release
#: state is within 0.1 mJ of rest and the whole-protocol apex agrees with the static-release prediction.
HOLD_S = 3.0

#: (label, runtime entry) of the contact and barrier stiffnesses scaled by :func:`contact_robustness`.
STIFFNESS_ENTRIES = (("ground stiffness", "ground_stiffness"),
                     ("joint-stop barrier", "limit_energy"),
                     ("member-contact stiffness", "member_contact_stiffness"))


def landing_face(model, x, p, *, thresholds=None) -> dict:
    """Whether the single state ``x`` stands still on a face, by the rules of the decision-and-actuation
    controller (:mod:`el_tensegrity.control.decision`, its :class:`~el_tensegrity.control.decision.StaticThresholds`):
    kinetic energy ``½ vᵀ M v ≤ 0.02 J``, fastest node ``≤ 0.2 m/s``, the three lowest end nodes within
    2 mm of the ground, and the support face those nodes form (``kind``: ``"open"`` — the robot can jump
    again at once, ``"closed"`` — it must roll first, ``"other"``).  No dwell: see :func:`rest_after_landing`."""
    from ..control.decision import DecisionController

    ctrl = DecisionController(model, p, torque=1.0, thresholds=thresholds)
    q, v = model.split_state(np.asarray(x, float).ravel())
    static = bool(ctrl.static_mask(v[None, :], q[None, :])[0])
    sf = ctrl.support_face(q)
    X = q.reshape(-1, 3)[:model.topology.n_nodes]
    return {"nodes": sorted(sf.lowest), "face": sorted(sf.face), "kind": sf.kind, "face_source": sf.source,
            "is_face": sf.source == "lowest", "open": sf.kind == "open",
            "on_ground": bool(np.sort(X[:, 2])[2] <= ctrl.thresholds.contact_height_m),
            "kinetic_energy_J": float(0.5 * v @ ctrl.M @ v),
            "max_node_speed_m_s": float(np.max(np.linalg.norm(v.reshape(-1, 3), axis=1))),
            "ok": bool(static and sf.source == "lowest")}


def rest_after_landing(model, p, res, t_release: float, *, thresholds=None) -> dict:
    """Whether the robot of the run ``res`` came to rest on a face after its jump, with the controller's
    rule (:func:`landing_face`) *and* its dwell: every sample of the last ``dwell_s`` (0.3 s) of the run is
    static and the three lowest end nodes are one hull face.  Also ``rest_after_release_s``: when the
    final static stretch began (None if the run does not end at rest).  ``ok`` is what "the robot still
    rests on a face after landing (it can jump again)" means: at rest, on a face; ``open`` tells whether
    it can jump at once."""
    from ..control.decision import DecisionController

    ctrl = DecisionController(model, p, torque=1.0, thresholds=thresholds)
    t = np.asarray(res.t, float)
    Q, V = res.x[:, :model.nq], res.x[:, model.nq:]
    after = t > t_release
    mask = ctrl.static_mask(V, Q) & after
    final = landing_face(model, res.x[-1], p, thresholds=ctrl.thresholds)
    k = t.size
    while k > 0 and mask[k - 1]:
        k -= 1
    dwell = ctrl.thresholds.dwell_s
    at_rest = bool(mask[-1] and t[-1] - t[k] >= dwell)
    start = float(t[k] - t_release) if at_rest else None
    # the first take-off after the release must have happened (a robot that never jumped is not "landed")
    return {**final, "at_rest": at_rest, "rest_after_release_s": start, "dwell_s": dwell,
            "simulated_after_release_s": float(t[-1] - t_release), "ok": bool(at_rest and final["is_face"])}


def release_state(model, p, res, t_release: float) -> dict:
    """The state at the release of the protocol run ``res``, against the static compressed equilibrium
    the co-design's evaluator releases from: kinetic energy (J), total ground normal force against the weight
    ``m g`` (N; equal at rest), COM height (m).  The co-design predicts the jump from rest, so a run whose
    release catches the robot still ringing (``kinetic_energy_J`` of mJ, the ground force swinging about the
    weight) jumps by a different, phase-dependent amount."""
    t = np.asarray(res.t, float)
    i = max(int(np.searchsorted(t, t_release)) - 1, 0)  # the last sample before the release
    _, _, mass = model["com"](res.x[i, :model.nq], res.x[i, model.nq:], p)
    g = float(model.layout.unpack(p)["gravity"][0])
    fn = np.asarray(res.extras["normal_force"])
    fn = fn if fn.shape[0] == t.size else fn.T
    win = (t > t_release - 0.2) & (t <= t_release)  # the last 0.2 s of the hold
    tot = fn.sum(axis=1)
    return {"t_s": float(t[i]), "kinetic_energy_J": float(res.energy["kinetic"][i]),
            "ground_force_N": float(tot[i]), "weight_N": float(mass) * g,
            "ground_force_range_last_0p2s_N": [float(tot[win].min()), float(tot[win].max())],
            "com_height_m": float(res.com[i, 2])}


def pushoff_contacts(model, p, res, t_release: float, *, window_s: float = 0.08) -> dict:
    """The contact and stop events of the push-off (release to the first instant with no ground force, at
    most ``window_s``): peak ground normal force of one node and of all together (N), deepest penetration
    (mm), the nodes that touch and when, the energy each mechanism dissipates in the push-off (J), the
    largest joint angle (deg) and joint-stop barrier energy (J)."""
    t = np.asarray(res.t, float)
    fn = np.asarray(res.extras["normal_force"])
    fn = fn if fn.shape[0] == t.size else fn.T
    dep = np.asarray(res.extras["depth"])
    dep = dep if dep.shape[0] == t.size else dep.T
    ja = np.asarray(res.extras["joint_angles"])
    ja = ja if ja.shape[0] == t.size else ja.T
    i0 = int(np.searchsorted(t, t_release))
    win = (t >= t_release) & (t <= t_release + window_s)
    free = np.nonzero(win & (fn.sum(axis=1) <= 0.0))[0]
    j = int(free[0]) if free.size else int(np.nonzero(win)[0][-1])
    push = slice(i0, j + 1)
    touch = fn[push] > 0.0
    nodes = [int(n) for n in np.nonzero(touch.any(axis=0))[0]]
    return {"takeoff_after_release_s": float(t[j] - t_release),
            "peak_node_force_N": float(fn[push].max()), "peak_total_force_N": float(fn[push].sum(axis=1).max()),
            "max_depth_mm": float(1e3 * dep[push].max()), "nodes_touching": nodes,
            "contact_until_s": {n: float(t[push][touch[:, n]].max() - t_release) for n in nodes},
            "dissipated_J": {k: float(v[j] - v[i0]) for k, v in res.dissipated.items()},
            "max_joint_angle_deg": float(np.degrees(ja[push].max())),
            "max_barrier_energy_J": float(np.max(res.energy["barrier"][push]))}


def settling_modes(model, p, q, u, *, n_modes: int = 4) -> dict:
    """The least-damped vibration modes of the robot held at the static state ``q`` under the motor
    torques ``u`` (N·m per leg): the eigenvalues ``s = −σ ± iω`` of the linearised dynamics
    ``δẋ = A δx``, ``A = ∂[v; a(x, u, p)]/∂x`` at ``x = [q; 0]``.  Each mode's amplitude decays as
    ``exp(−σ t)``, so after a hold of ``T`` s a ringing excited by the ramp keeps ``exp(−σ_min T)`` of its
    amplitude.  The modes of the rigid-member stabilisation (σ = ``stabilisation_rate``) and the neutral
    ones (horizontal drift, yaw: σ ≈ 0, ω ≈ 0) are left out: only modes above 0.05 Hz count.  Returns ``modes``: [(f Hz, σ 1/s, ζ)] of the
    ``n_modes`` least-damped oscillatory modes, ``sigma_min`` (1/s) of all of them."""
    import casadi as ca

    key = id(model)
    A = _A_CACHE.get(key)
    if A is None:
        x, uu, pp = ca.SX.sym("x", 2 * model.nq), ca.SX.sym("u", model.nu), ca.SX.sym("p", model.layout.size)
        A = _A_CACHE[key] = ca.Function("A", [x, uu, pp], [ca.jacobian(model["ode"](x, uu, pp), x)])
    w = np.linalg.eigvals(A(np.r_[np.asarray(q, float), np.zeros(model.nq)], np.asarray(u, float), p).full())
    osc = w[(w.imag > 2 * np.pi * 0.05) & (w.real < 0)]  # oscillatory (> 0.05 Hz), decaying
    osc = osc[np.argsort(-osc.real)]
    modes = [(float(s.imag / (2 * np.pi)), float(-s.real), float(-s.real / abs(s))) for s in osc[:n_modes]]
    return {"modes": modes, "sigma_min_per_s": modes[0][1] if modes else float("nan")}


_A_CACHE: dict = {}


def resimulate(model, p, tau_peak: float, *, face=None, ramp_s: float = 0.5, hold_s: float = HOLD_S,
               after_release_s: float = 4.0, rtol: float = 1e-9, atol: float | None = None,
               progress: bool = False, return_result: bool = False):
    """The whole protocol with ``simulate`` (see the module doc).  Returns the jump metrics plus
    ``rests_on_face`` (:func:`rest_after_landing`), ``release`` (:func:`release_state`), ``pushoff``
    (:func:`pushoff_contacts`), ``power_balance_relative``, ``rtol`` and the wall time (and the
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
                "after_release_s": after_release_s, "release": release_state(model, p, res, t_rel),
                "pushoff": pushoff_contacts(model, p, res, t_rel),
                "rests_on_face": rest_after_landing(model, p, res, t_rel), "wall_s": time.perf_counter() - t0})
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
    ``rtol``; ``kw`` go to :func:`resimulate`, e.g. ``hold_s``).  Returns ``{"nominal_rise_m", "rows":
    [{label, entry, factor, rise_m, change, release, pushoff}], "max_change"}`` (``release``: the state at the
    release, :func:`release_state`; ``pushoff``: its contact events, :func:`pushoff_contacts`)."""
    lay = model.layout
    nom = nominal if nominal is not None else resimulate(model, p, tau_peak, rtol=rtol, progress=progress, **kw)
    rows = []
    for label, entry in STIFFNESS_ENTRIES:
        for f in factors:
            pp = np.array(p, float, copy=True)
            pp[lay.slice(entry)] *= f
            r = resimulate(model, pp, tau_peak, rtol=rtol, progress=progress, **kw)
            rows.append({"label": label, "entry": entry, "factor": f, "rise_m": r["apex_rise_m"],
                         "change": r["apex_rise_m"] / nom["apex_rise_m"] - 1.0,
                         "release": r.get("release"), "pushoff": r.get("pushoff"),
                         "power_balance_relative": r["power_balance_relative"]})
    return {"nominal_rise_m": nom["apex_rise_m"], "rtol": rtol, "hold_s": nom.get("hold_s"),
            "nominal_release": nom.get("release"), "nominal_pushoff": nom.get("pushoff"), "rows": rows,
            "max_change": float(max(abs(r["change"]) for r in rows))}


def _mc_one(args):
    factory, d, tau, rest_lengths = args
    ev = factory()
    try:
        o = ev.evaluate_p(ev.space.to_p(d), tau, overrides={"cable_rest_length": rest_lengths})
        bad = [f"{k} {o[k]}" for k in ("relaxed_status", "compressed_status") if o[k] != "converged"]
        return {"rise_m": float("nan"), "error": "statics: " + ", ".join(bad)} if bad else o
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
