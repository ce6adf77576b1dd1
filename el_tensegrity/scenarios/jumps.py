"""Standard simulation scenarios: settle from a drop, the standard jump, the release jump.

* :func:`rest_state` — the robot at rest on a face (optionally with a held torque on the jumping pair):
  by default the static equilibrium on the penalty ground (contact form finding, ~45 ms), or by *settling*
  (``method="settle"``: a drop simulated with boosted structural damping, ~1.6 s; independent of the
  statics module — a slow test checks that both agree).  Cached in memory per (model, parameters, face,
  torque, method, options) for as long as the model object lives.
* :func:`settle` — the physical drop: the real parameters, from ``drop_height`` onto ``face``.
* :func:`standard_jump` — from rest on an open face, ramp the torque on the grounded parallel pair
  0 → τ over 0.5 s, hold 1 s, release (torque to zero at 1.5 s), fly, land, stop 1 s after release.
* :func:`release_jump` — from the static compressed state (the pair held at τ) release at t = 0.

The jump torque defaults to the parameter vector's ``motor_torque`` entry (``Params.motor_torque_Nm``) and is
checked against its ``motor_torque_limit`` entry, so a raw vector ``p`` carries both.

Every scenario returns ``(result, metrics)``: the :class:`~el_tensegrity.sim.SimulationResult` and a
JSON-ready dict with at least ``rest_com_height_m``, ``apex_rise_m``, ``clearance_m``, ``flight_time_s``,
``events``, ``power_balance_residual_J`` and ``wall_time_s``.
"""

from __future__ import annotations

import hashlib
import math
import time
import weakref

import numpy as np

from ..control.actuation import PiecewiseLinear
from ..model import ENERGY_TERMS
from ..model.dissipation import STRUCTURAL_DAMPING
from ..sim.simulate import SimulationResult, simulate
from ..topology import DEFAULT_FACE
from . import _rest_store
from .metrics import MIN_FLIGHT_S, jump_metrics as flight_metrics

__all__ = ["rest_state", "REST_METHODS", "settle", "standard_jump", "release_jump", "jump_metrics", "SCENARIOS", "contact_sensitivity",
           "jump_actuation", "DEFAULT_FACE", "RestStateError"]

#: model → {(parameters hash, face, torque, settling options): rest state}; an entry dies with its model
_REST_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


class RestStateError(RuntimeError):
    """The rest state was not reached: the settle did not come to rest, or the contact form finding failed
    or left an unbalanced force (a physics failure, the CLI's exit code 1)."""


def check_torque(torque, limit: float = math.inf, name: str = "torque") -> float:
    """Refuse a jump torque that is not a finite number or exceeds the actuator limit ``±limit`` (N·m)."""
    if isinstance(torque, bool) or not isinstance(torque, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(torque)):
        raise ValueError(f"{name} = {torque!r} is not allowed: must be a finite number (N·m)")
    if abs(float(torque)) > limit:
        raise ValueError(f"{name} = {float(torque)} N·m is not allowed: must be within the motor limit "
                         f"±{limit} N·m (motor_torque_limit_Nm)")
    return float(torque)


def _checked_pvec(model, params, torque):
    """``(p, torque)``: the parameter vector and the jump torque — ``p``'s ``motor_torque`` when ``torque``
    is None — checked against ``p``'s ``motor_torque_limit``; ``p``'s gravity must be > 0."""
    p = _pvec(model, params)
    vals = model.layout.unpack(p)
    g = float(vals["gravity"][0])
    if not g > 0:  # checked before any simulation: the rest on the ground and the jump figures need weight
        raise ValueError(f"gravity_m_s2 = {g!r} is not allowed for a rest state or a jump: must be > 0 (m/s^2)")
    if torque is None:
        torque = float(vals["motor_torque"][0])
    return p, check_torque(torque, float(vals["motor_torque_limit"][0]))


def _pvec(model, params):
    return np.asarray(params, float).ravel() if isinstance(params, np.ndarray) else model.parameters(params)


def _boosted(model, p, boost):
    """``p`` with the structure's damping (cables, joints, roll; not the contact laws) times ``boost``."""
    return model.with_damping_scaled(p, boost, STRUCTURAL_DAMPING)


def _pair(model, face):
    pair = model.topology.jumping_pair(face)
    if pair is None:
        raise ValueError(f"face = {tuple(face)} is not allowed: it is a closed face (no parallel pair on the "
                         f"ground); choose an open face, e.g. {model.topology.open_faces()[:3]}")
    return pair


#: How :func:`rest_state` finds the rest state.
REST_METHODS = ("formfind", "settle")


def rest_state(model, params, face=DEFAULT_FACE, torque: float = 0.0, *, method: str = "formfind",
               drop_height: float = 0.005, damping_boost: float = 10.0, duration: float = 2.0,
               mode: str = "compiled", force_tol: float = 0.5, progress: bool = False) -> np.ndarray:
    """State ``x = [q; v]`` at rest on ``face`` with ``torque`` (N·m) held on the face's jumping pair.

    ``method``:

    * ``"formfind"`` (default) — the static equilibrium on the penalty ground
      (:class:`~el_tensegrity.statics.EquilibriumSolver` with ``bc="contact"``: IPOPT on the potential, then
      a Newton polish of the KKT system; ~45 ms, the solver built once per process), ``v = 0``.  It is solved
      on the model without member contact (a 6× cheaper NLP to build) and accepted when no member pair
      touches there: then the member-contact energy and force vanish in a neighbourhood, so the equilibrium
      is exactly that of the full model; otherwise it is re-solved on the full model from that point.
    * ``"settle"`` — a drop from ``drop_height`` simulated for ``duration`` s with the structure's damping
      multiplied by ``damping_boost`` (the static equilibrium does not depend on damping; only the time to
      reach it does); velocities are kept (the regularised friction "sticks" by a creep of ≲ 1 cm/s).
      ``drop_height``, ``damping_boost``, ``duration`` and ``mode`` apply to this method only.

    The two agree (slow test ``test_simulated_rest_state_agrees_with_contact_form_finding``) up to the
    horizontal placement, which any horizontal shift and yaw leave an equilibrium.  Either way the state is
    verified with the real parameters: ``RuntimeError`` if the largest unbalanced node force ``|M a|``
    exceeds ``force_tol`` N.  Cached in memory per model object (weakly) and (parameters, face, torque,
    method, options); a form-found state also on disk by content key (``scenarios/_rest_store.py``: a warm process
    reads it instead of building the statics NLP, ≈ 0.35 s).
    """
    if method not in REST_METHODS:
        raise ValueError(f"method = {method!r} is not allowed: choose one of {REST_METHODS}")
    if not model.ground:
        raise ValueError("rest_state needs a model with ground contact: build_model(..., ground=True)")
    p, torque = _checked_pvec(model, params, torque)
    opts = (drop_height, damping_boost, duration, mode) if method == "settle" else ()
    key = (hashlib.sha1(p.tobytes()).hexdigest(), tuple(face), float(torque), method, opts)
    per_model = _REST_CACHE.setdefault(model, {})
    if key in per_model:
        return per_model[key].copy()
    U = np.zeros(model.nu)
    if torque:
        U[list(_pair(model, face))] = torque
    if method == "settle":
        x = _settled(model, p, face, U, drop_height, damping_boost, duration, mode, progress)
    else:
        # a form-found state is stored on disk by content key (scenarios._rest_store): a warm process reads
        # it instead of building the statics NLP; it is verified below like a fresh one
        disk_key = _rest_store.key(model, p, face, torque)
        x = _rest_store.load(disk_key, model.nx)
        if x is None:
            x = _form_found(model, p, face, U, force_tol)
            fresh = True
        else:
            fresh = False
    a = model.functions["ode"](x, U, p).full().ravel()[model.nq:]
    fres = np.max(np.abs(model.functions["mass_matrix"](p).full() @ a))
    if fres > force_tol:
        how = (f"after {duration} s of settling" if method == "settle"
               else "at the form-finding equilibrium (bc='contact')")
        raise RestStateError(f"rest_state: not at rest {how}: max unbalanced node force {fres:.3g} N > force_tol = "
                           f"{force_tol} N" + ("; increase duration" if method == "settle" else
                                               "; try method='settle'"))
    if method != "settle" and fresh:
        _rest_store.save(disk_key, x)
    per_model[key] = x.copy()
    return x


def _settled(model, p, face, U, drop_height, damping_boost, duration, mode, progress) -> np.ndarray:
    """The settle: drop from ``drop_height`` with boosted structural damping, torque ramped in over 0.5 s."""
    pvb = _boosted(model, p, damping_boost)
    q0 = model.reference_configuration(pvb, face=face, height=drop_height)
    act = PiecewiseLinear([0.0, min(0.5, duration / 2), duration], np.vstack([np.zeros_like(U), U, U]))
    # the former tolerances (legacy): like the physical drop, this run's energy scale is small (~2 J)
    res = simulate(model, pvb, np.r_[q0, np.zeros(model.nq)], act, (0.0, duration), mode=mode,
                   accuracy="legacy", detect_events=False, progress=progress)
    x = res.x[-1].copy()  # velocities kept: regularised friction "sticks" by a tiny creep velocity
    q, v = model.project(x[:model.nq], x[model.nq:], p)
    return np.r_[q, v]


#: model → its twin without member contact (what the rest-state form finding solves on)
_TWINS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _form_found(model, p, face, U, force_tol) -> np.ndarray:
    """The static equilibrium on the penalty ground with the per-leg torques ``U`` (see :func:`rest_state`)."""
    from ..model import build_model
    from ..statics import get_solver

    limit = float(model.layout.unpack(p)["motor_torque_limit"][0])
    solve_on = model
    if model.member_contact:
        solve_on = _TWINS.get(model)
        if solve_on is None:
            solve_on = _TWINS[model] = build_model(model.topology, model.fidelity, cable_law=model.cable_law,
                                                   ground=True, member_contact=False)
    S = get_solver(model=solve_on, bc="contact", face=tuple(face))
    pt = S.find(p, None)
    if np.any(U != 0):
        pt = S.find(p, U, q0=pt.q if pt.finite else None, torque_limit=limit)
    q = pt.q
    if model.member_contact and pt.finite:
        d = model.functions["member_contact"](q, np.zeros(model.nq), p)[0].full().ravel()
        if np.any(d < 2 * float(model.layout.unpack(p)["bar_radius"][0])):
            # a member pair touches at the equilibrium: the full model's problem differs there
            pt = get_solver(model=model, bc="contact", face=tuple(face)).find(p, U, q0=q, torque_limit=limit)
            q = pt.q
    if not (pt.finite and pt.solver_ok):
        raise RestStateError(f"rest_state: the form finding on face {tuple(face)} failed ({pt.attempts}); try "
                           f"method='settle'")
    return np.r_[q, np.zeros(model.nq)]


def jump_actuation(model, face=DEFAULT_FACE, torque: float | None = None, ramp: float = 0.5, hold: float = 1.0,
                   *, p=None, legs=None):
    """The standard-jump torque table: 0 → τ on the jumping pair (or on ``legs``) over ``ramp`` s, hold,
    release to 0.

    ``torque`` (N·m) defaults to the ``motor_torque`` of the parameter vector ``p`` (one of them is needed)
    and is checked against its ``motor_torque_limit`` when ``p`` is given."""
    if p is not None:
        _, torque = _checked_pvec(model, p, torque)
    elif torque is None:
        raise ValueError("jump_actuation: give the torque (N·m) or the parameter vector p (its motor_torque)")
    else:
        check_torque(torque)
    t_rel = ramp + hold
    # knots 0, ramp, release (the torque's last value), release (0); without a hold the end of the ramp is
    # the release: one knot less (a table allows two knots at one time, one jump)
    times = [0.0, ramp, t_rel, t_rel] if hold > 0 else [0.0, ramp, ramp]
    U = np.zeros((len(times), model.nu))
    for k in (_pair(model, face) if legs is None else legs):
        U[1:-1, k] = torque
    return PiecewiseLinear(times, U), t_rel


def jump_metrics(model, p, res: SimulationResult, rest_com_z: float | None, t_release: float, *,
                 x_rest=None, min_flight: float = MIN_FLIGHT_S, static_estimate: dict | None = None) -> dict:
    """Scenario figures from a jump result (heights in m, times in s, energies in J): the one-flight
    metrics of :func:`el_tensegrity.scenarios.metrics.jump_metrics` plus the run's power balance and cost.

    ``x_rest``: the rest state with zero torque when the run does not start there (the release jump); the
    rest COM height and the stored energy are measured from it (else from the first sample, or
    ``rest_com_z``)."""
    nq = model.nq
    x_ref = res.x[0] if x_rest is None else np.asarray(x_rest, float)
    com, _, mass = model["com"](x_ref[:nq], x_ref[nq:], p)
    rest_energy = None
    if x_rest is not None:
        e = model["energy"](x_ref[:nq], x_ref[nq:], p)
        rest_energy = {k: float(v) for k, v in zip(list(ENERGY_TERMS) + ["total"], e)}
        rest_com_z = float(com[2])
    g = float(model.layout.unpack(p)["gravity"][0])
    m = flight_metrics(res, gravity=g, mass_kg=float(mass), t_release=t_release, rest_com_height=rest_com_z,
                       rest_energy=rest_energy, min_flight=min_flight, static_estimate=static_estimate)
    m.update({
        "power_balance_residual_J": res.power_balance_residual_J,
        "power_balance_relative": res.power_balance_relative,
        "n_steps": res.stats.get("n_steps"),
        "sim_wall_time_s": res.wall_time_s,
    })
    return m


def standard_jump(model, params, torque: float | None = None, face=DEFAULT_FACE, *, mode: str = "compiled",
                  accuracy: str = "default", rtol: float | None = None, atol=None, after_release: float = 1.0,
                  progress: bool = False, x0=None, rest: str = "formfind", **kw):
    """Standard jump (≈ 2.5 s): returns ``(result, metrics)``.  ``torque`` defaults to the parameters'
    ``motor_torque``; ``x0`` defaults to :func:`rest_state` (by ``rest``: ``"formfind"`` or ``"settle"``);
    ``accuracy`` / ``rtol`` / ``atol`` and ``kw`` go to :func:`~el_tensegrity.sim.simulate`."""
    t_wall = time.perf_counter()
    p, torque = _checked_pvec(model, params, torque)
    x0 = rest_state(model, p, face, 0.0, method=rest, mode=mode, progress=progress) if x0 is None else x0
    act, t_rel = jump_actuation(model, face, torque)
    res = simulate(model, p, x0, act, (0.0, t_rel + after_release), mode=mode, accuracy=accuracy, rtol=rtol,
                   atol=atol, progress=progress, **kw)
    rest_z = float(res.com[0, 2])
    m = jump_metrics(model, p, res, rest_z, t_rel)
    m.update({"scenario": "standard-jump", "torque_Nm": float(torque), "face": list(face),
              "wall_time_s": time.perf_counter() - t_wall})
    return res, m


def release_jump(model, params, torque: float | None = None, face=DEFAULT_FACE, *, mode: str = "compiled",
                 accuracy: str = "default", rtol: float | None = None, atol=None, duration: float = 1.0,
                 progress: bool = False, rest: str = "formfind", **kw):
    """Release jump: from rest with τ (default: the parameters' ``motor_torque``) held on the jumping pair
    (:func:`rest_state` by ``rest``), release at t = 0."""
    t_wall = time.perf_counter()
    p, torque = _checked_pvec(model, params, torque)
    x_rest0 = rest_state(model, p, face, 0.0, method=rest, mode=mode, progress=progress)
    rest_z = float(model.functions["com"](x_rest0[:model.nq], x_rest0[model.nq:], p)[0][2])
    x0 = rest_state(model, p, face, torque, method=rest, mode=mode, progress=progress)
    res = simulate(model, p, x0, None, (0.0, duration), mode=mode, accuracy=accuracy, rtol=rtol, atol=atol,
                   progress=progress, **kw)
    m = jump_metrics(model, p, res, rest_z, 0.0, x_rest=x_rest0)
    m.update({"scenario": "release-jump", "torque_Nm": float(torque), "face": list(face),
              "compressed_com_height_m": float(res.com[0, 2]), "wall_time_s": time.perf_counter() - t_wall})
    return res, m


def settle(model, params, face=DEFAULT_FACE, *, drop_height: float = 0.02, duration: float = 2.0,
           mode: str = "compiled", accuracy: str = "legacy", rtol: float | None = None, atol=None,
           progress: bool = False, **kw):
    """Drop from ``drop_height`` (lowest node height, m) onto ``face`` with the real parameters.

    ``accuracy`` defaults to ``"legacy"`` (rtol 1e-6, atol 1e-9), not the jump's fast default: the drop's
    energy scale (2.5 J) is 28× smaller than the jump's, so the fast preset's state errors give a power
    residual of 5.5e-4 of it (legacy: 5.9e-5), above simulate's 1e-4 check; the run is short either way."""
    t_wall = time.perf_counter()
    p = _pvec(model, params)
    q0 = model.reference_configuration(p, face=face, height=drop_height)
    res = simulate(model, p, np.r_[q0, np.zeros(model.nq)], None, (0.0, duration), mode=mode, accuracy=accuracy,
                   rtol=rtol, atol=atol, progress=progress, **kw)
    contact = np.where(res.depth[-1] > 0)[0]
    m = {
        "scenario": "settle",
        "rest_com_height_m": float(res.com[-1, 2]),
        "apex_rise_m": 0.0,
        "clearance_m": 0.0,
        "flight_time_s": float(res.event("touch-down")["t"]) if res.event("touch-down") else 0.0,
        "events": [{"kind": e["kind"], "t_s": e["t"], "com_z_m": e["com_z"]} for e in res.events],
        "final_kinetic_energy_J": float(res.energy["kinetic"][-1]),
        "contact_nodes": [int(i) for i in contact],
        "cables_taut": int(res.cable_taut[-1].sum()),
        "n_cables": int(res.cable_taut.shape[1]),
        "drop_height_m": drop_height,
        "face": list(face),
        "power_balance_residual_J": res.power_balance_residual_J,
        "power_balance_relative": res.power_balance_relative,
        "n_steps": res.stats.get("n_steps"),
        "wall_time_s": time.perf_counter() - t_wall,
    }
    return res, m


SCENARIOS = {"settle": settle, "standard-jump": standard_jump, "release-jump": release_jump}


def contact_sensitivity(model, params, factors=(0.5, 2.0), torque: float | None = None, *, mode: str = "compiled",
                        accuracy: str = "default", rtol: float | None = None, progress: bool = False) -> list[dict]:
    """Standard-jump apex with each contact stiffness (ground, member) scaled by each of ``factors``.

    Each variant re-settles to its own rest state.  Returns one dict per run with the relative change of
    the apex COM height and of the apex rise with respect to the nominal parameters.
    """
    pv0 = _pvec(model, params)
    vals0 = model.layout.unpack(pv0)
    runs = [("nominal", 1.0)] + [(k, f) for k in ("ground_stiffness", "member_contact_stiffness") for f in factors]
    out, ref = [], None
    for name, f in runs:
        vals = {k: v.copy() for k, v in vals0.items()}
        if name != "nominal":
            vals[name] = vals[name] * f
        p = model.layout.pack(vals)
        _, m = standard_jump(model, p, torque, mode=mode, accuracy=accuracy, rtol=rtol, progress=progress)
        row = {"parameter": name, "factor": f, "apex_com_height_m": m["apex_com_height_m"],
               "apex_rise_m": m["apex_rise_m"], "rest_com_height_m": m["rest_com_height_m"],
               "flight_time_s": m["flight_time_s"]}
        if ref is None:
            ref = row
        row["apex_change_rel"] = row["apex_com_height_m"] / ref["apex_com_height_m"] - 1
        row["apex_rise_change_rel"] = row["apex_rise_m"] / ref["apex_rise_m"] - 1
        out.append(row)
    return out
