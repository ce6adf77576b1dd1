"""One evaluation of a design: the ramp-and-release jump, its apex, the constraints and their exact
gradients w.r.t. the design and the inner (protocol) variables.

The ramp-and-release inner problem (the report's protocol): the motors of the jumping pair ramp their torque
from 0 to the peak τ_p, hold it until the robot is at rest, and release it at once (the cam disengages).
With a ramp slow enough for the motor's envelope and a hold that damps the compression (0.5 s + 1 s in the
report), the state at release is the *static compressed equilibrium* at τ_p on the penalty ground — the
form-finding solution (``statics``, ``bc="contact"``, the same model).  So the jump is

    x0(d, τ_p) = [q_c(d, τ_p); 0]        q_c: static equilibrium under τ_p (KKT system F(q, λ, p, τ) = 0)
    x(T)        = Φ_T(x0, u = 0, p(d))   the push-off after the release, compiled IDAS
    apex        = z_G + max(ż_G, 0)²/(2g) at T, airborne (exact in flight: only gravity acts on the COM)
    rise        = apex − z_G,rest(d)     z_G,rest from the relaxed equilibrium q_r(d)

and its gradient is exact: ``∂(·)/∂p`` and ``∂(·)/∂x0`` come from the IDAS forward sensitivities of the
integrator Function (``el_tensegrity.sim.integrators``), ``∂p/∂d`` from the symbolic map
(:meth:`~.design.DesignSpace.p_expr`) and ``∂q_c/∂(d, τ_p)``, ``∂q_r/∂d`` from the implicit-function theorem
on the equilibrium's KKT system, ``dw/dz = −(∂F/∂w)⁻¹ ∂F/∂z``.  All of it is one CasADi MX graph of
``z = [d; τ_p]`` (the equilibria enter as their first-order expansion about the solved point, exact for
the first derivative), so ``casadi.jacobian`` runs IDAS forward sensitivities in ``n_z`` directions.

The duration T of the push-off is located by a plain run first: the first output sample from which the
robot stays airborne until the end of a scan window, plus a margin (``takeoff_margin_s``); the apex is
independent of T once airborne, so T is a constant of the evaluation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..control import TorqueParameterisation
from ..model.dissipation import DISSIPATION_TERMS
from ..model.energies import POTENTIAL_TERMS
from ..sim import guard, integrator
from ..statics import get_solver
from .design import DesignSpace

__all__ = ["JumpEvaluator", "Evaluation", "CONTACT_MECHANISMS"]

#: Dissipation mechanisms of the contacts (a design that lives on them is a contact artefact).
CONTACT_MECHANISMS = ("ground_damping", "friction", "member_damping")


@dataclass
class Evaluation:
    """Values (and, when asked, Jacobians w.r.t. ``z = [d; τ_p]``) of one design."""

    z: np.ndarray
    rise_m: float
    outputs: dict  #: name -> value array (constraint inputs, see :mod:`el_tensegrity.codesign.constraints`)
    jac: dict | None  #: name -> (len(value), n_z) Jacobian, or None
    relaxed: object  #: statics Equilibrium (relaxed, on the contact ground)
    compressed: object  #: statics Equilibrium at τ_p
    T_s: float  #: push-off duration used
    info: dict = field(default_factory=dict)

    @property
    def rise_grad(self) -> np.ndarray | None:
        return None if self.jac is None else self.jac["rise_m"].ravel()


class JumpEvaluator:
    """Evaluates designs of ``space`` (a :class:`~.design.DesignSpace` of a model built with
    ``ground=True``) with the ramp-and-release protocol.  ``rtol``/``atol``: IDAS tolerances.
    ``t_scan_s``: window in which take-off is looked for; ``n_scan``: samples in it; ``n_samples``:
    output samples of the push-off used for the per-sample constraints (joint-stop barrier, heights).
    ``robust_checks``: also evaluate (values only) the robustness checks of every design,
    :meth:`robustness` — the rise with each contact and stop stiffness ×0.5 and ×2 and the settling of the
    compressed robot within the protocol's hold."""

    def __init__(self, space: DesignSpace, *, rtol: float = 1e-6, atol: float = 1e-9, t_scan_s: float = 0.15,
                 n_scan: int = 75, n_samples: int = 16, takeoff_margin_s: float = 0.006, mode: str = "compiled",
                 robust_checks: bool = True):
        m = space.model
        if not m.ground:
            raise ValueError("the co-design needs a model built with ground=True (the jump needs the ground)")
        self.space, self.model = space, m
        self.solver = get_solver(model=m, bc="contact", face=space.face)
        prof = TorqueParameterisation.constant()
        self._opts = dict(rtol=rtol, atol=atol, mode=mode)
        self.F_scan = integrator(m, prof, grid=n_scan, **self._opts)
        self.F = integrator(m, prof, grid=n_samples, **self._opts)
        self.t_scan_s, self.n_scan, self.n_samples = t_scan_s, n_scan, n_samples
        self.takeoff_margin_s = takeoff_margin_s
        self.p_of_d = space.p_function()
        self._guards = {n: guard(m, n) for n in ("lowest_node_height", "ballistic_apex", "com_height")}
        self._warm = {}  # last equilibria: warm starts for the statics
        self._T, self._t_to = None, None  # push-off duration of the last evaluation, its take-off time
        self.n_evaluations = 0
        self.n_gradients = 0
        self.robust_checks = bool(robust_checks)

    # ------------------------------------------------------------------ statics with sensitivities
    def _equilibrium(self, p, tau, q0=None):
        S = self.solver
        eq = S.solve(p, tau, q0=q0)
        return eq

    def equilibria(self, d, tau_peak: float):
        """Relaxed and compressed (τ_p on the jumping pair) equilibria of design ``d`` on the contact
        ground, the relaxed one warm-started from the last."""
        p = self.space.to_p(d)
        rel = self._equilibrium(p, None, q0=self._warm.get("rel"))
        comp = self._equilibrium(p, tau_peak, q0=rel.q if np.all(np.isfinite(rel.q)) else None)
        if np.all(np.isfinite(rel.q)):
            self._warm["rel"] = rel.q
        return rel, comp

    def equilibrium_sensitivity(self, eq, d, tau_peak: float, with_tau: bool) -> np.ndarray:
        """``dq/dz`` (nq × (n_d + 1)) of an equilibrium by the implicit-function theorem on its KKT system.

        The KKT residual ``F(q, λ, [p; τ], c0)`` is the solver's own (the same constraints, the same fixed
        horizontal coordinates ``c0``, which do not depend on z)."""
        S = self.solver
        choice = "xy".index(eq.solver["choice_fixed_b"])
        K = S._kkt[choice]  # the equilibrium solver's KKT residual and its Jacobian w.r.t. (q, λ)
        n_z = self.space.n + 1
        z = ca.SX.sym("z", n_z)
        tau_vec = ca.DM(S.torque_vector(1.0)) * (z[-1] if with_tau else 0.0)
        pp = ca.vertcat(self.p_of_d(z[:-1]), tau_vec)
        q = ca.SX.sym("q", self.model.nq)
        lam = ca.SX.sym("lam", K["n"])
        c0 = ca.SX.sym("c0", K["n"])
        Fz = ca.Function("dF_dz", [q, lam, z, c0], [ca.jacobian(K["F"](q, lam, pp, c0)[0], z)])
        lam_v = np.asarray(eq.solver["multipliers"], float)
        q0 = eq.q
        cval = S._boundary_values(q0, choice)
        zv = np.r_[d, tau_peak]
        p = self.space.to_p(d)
        dFw = K["F"](q0, lam_v, np.r_[p, S.torque_vector(tau_peak if with_tau else 0.0)], cval)[1].full()
        dFz = Fz(q0, lam_v, zv, cval).full()
        dw = -np.linalg.solve(dFw, dFz)
        return dw[:self.model.nq]

    # ------------------------------------------------------------------ the take-off scan
    def takeoff_time(self, x0, p) -> tuple[float | None, np.ndarray]:
        """First scan sample from which every node stays above the ground to the end of the window."""
        out = self.F_scan(x0=x0, u=np.zeros((self.model.nu, 1)), p=p, T=self.t_scan_s)
        X = out["x"].full()
        low = np.array([float(self._guards["lowest_node_height"](X[:, k], p)) for k in range(X.shape[1])])
        t = self.t_scan_s * np.arange(1, X.shape[1] + 1) / X.shape[1]
        ground = np.nonzero(low <= 0)[0]
        if ground.size == 0:
            return float(t[0]), low
        k = int(ground[-1]) + 1
        return (float(t[k]) if k < t.size else None), low

    def _duration(self, x0, p) -> tuple[float, float | None]:
        """Push-off duration T: the last one if the robot is still airborne there (one plain run of
        the push-off, which the airborne check needs anyway), else a new take-off scan."""
        T = self._T
        if T is not None:
            xf = self.F(x0=x0, u=np.zeros((self.model.nu, 1)), p=p, T=T)["x"].full()
            low = [float(self._guards["lowest_node_height"](xf[:, k], p)) for k in range(xf.shape[1])]
            # airborne at the end, and over the last ``takeoff_margin_s`` (no touch in between)
            k0 = int(np.floor((1.0 - self.takeoff_margin_s / T) * len(low)))
            if min(low[max(k0, 0):]) > 0 and low[-1] > 1e-4:
                return T, self._t_to
        t_to, _ = self.takeoff_time(x0, p)
        T = self.t_scan_s if t_to is None else min(t_to + self.takeoff_margin_s, self.t_scan_s)
        if t_to is not None:
            self._T, self._t_to = T, t_to
        return T, t_to

    def evaluate_p(self, p, tau_peak: float, overrides: dict | None = None) -> dict:
        """The same jump for a raw runtime vector ``p`` (entries in ``overrides`` replaced, e.g. perturbed
        cable rest lengths), values only: ``rise_m``, ``apex_m``, ``rest_com_height_m``, statuses (the
        compressed state is solved warm from the relaxed one and, if that does not converge — e.g. it tips
        the robot off its face — again from the default start)."""
        m = self.model
        p = np.array(p, float, copy=True)
        for k, v in (overrides or {}).items():
            p[m.layout.slice(k)] = v
        rel = self._equilibrium(p, None)
        comp = self._equilibrium(p, tau_peak, q0=rel.q if np.all(np.isfinite(rel.q)) else None)
        if comp.status != "converged":  # the warm start from the relaxed state can tip the robot: start cold
            comp = self._equilibrium(p, tau_peak)
        x0 = np.r_[comp.q, np.zeros(m.nq)]
        T, t_to = self._duration(x0, p)
        xf = self.F(x0=x0, u=np.zeros((m.nu, 1)), p=p, T=T)["xf"].full().ravel()
        apex = float(self._guards["ballistic_apex"](xf, p))
        z_rest = float(rel.com_height_m)
        return {"rise_m": apex - z_rest, "apex_m": apex, "rest_com_height_m": z_rest, "T_s": T,
                "airborne": float(self._guards["lowest_node_height"](xf, p)) > 0,
                "relaxed_status": rel.status, "compressed_status": comp.status,
                "certified": bool(rel.certified and comp.certified)}

    # ------------------------------------------------------------------ robustness gates
    def robustness(self, p, tau_peak: float, rise_m: float, q_compressed) -> dict:
        """The robustness checks' inputs for one design (values only, ~1 s each):

        * ``contact``: the release rise with each of the ground, joint-stop barrier and member-contact
          stiffnesses (:data:`~.verify.STIFFNESS_ENTRIES`) ×0.5 and ×2, each from its own static compressed
          state, as the relative change against ``rise_m``; the gate holds when every change is within
          :data:`~.constraints.MAX_CONTACT_CHANGE` (5 %) — a jump that does not live on a contact or
          barrier artefact;
        * ``settling``: the least-damped modes of the robot held at ``q_compressed``
          (:func:`~.verify.settling_modes`) and the hold ``ln(1/A)/σ_min`` after which a ringing excited by
          the ramp keeps at most the fraction A = :data:`~.constraints.RELEASE_RESIDUAL_AMPLITUDE` of its
          amplitude; the check holds when that is within the protocol's hold :data:`~.verify.HOLD_S`, so
          the release starts (nearly) from the static state this evaluator releases from (reported, not
          gating: :func:`~.constraints.gates`)."""
        from .constraints import RELEASE_RESIDUAL_AMPLITUDE
        from .verify import HOLD_S, STIFFNESS_ENTRIES, settling_modes

        m = self.model
        rows = []
        T_keep = (self._T, self._t_to)
        for label, entry in STIFFNESS_ENTRIES:
            for f in (0.5, 2.0):
                pp = np.array(p, float, copy=True)
                pp[m.layout.slice(entry)] *= f
                try:
                    o = self.evaluate_p(pp, tau_peak)
                except Exception as err:  # noqa: BLE001 — a failed variant fails the gate, with its reason
                    r, why = float("nan"), f"{type(err).__name__}: {err}"
                else:
                    bad = [f"{k} {o[k]}" for k in ("relaxed_status", "compressed_status") if o[k] != "converged"]
                    r, why = (float("nan"), "statics: " + ", ".join(bad)) if bad else (o["rise_m"], None)
                rows.append({"entry": entry, "factor": f, "rise_m": r, "change": r / rise_m - 1.0, "error": why})
        self._T, self._t_to = T_keep
        u = np.zeros(m.nu)
        u[list(self.space.pair)] = tau_peak
        st = settling_modes(m, p, q_compressed, u)
        sig = st["sigma_min_per_s"]
        hold = math.log(1.0 / RELEASE_RESIDUAL_AMPLITUDE) / sig if sig > 0 else float("inf")
        return {"contact": rows, "max_contact_change": float(max(abs(r["change"]) for r in rows)),
                "settling": st, "hold_needed_s": hold, "protocol_hold_s": HOLD_S}

    # ------------------------------------------------------------------ the evaluation
    def evaluate(self, d, tau_peak: float, *, gradient: bool = True) -> Evaluation:
        t0 = time.perf_counter()
        sp, m = self.space, self.model
        d = sp.check(d)
        tau_max = sp.base.motor_torque_limit_Nm
        if not (0.0 <= tau_peak <= tau_max * (1 + 1e-12)):
            raise ValueError(f"tau_peak = {tau_peak!r} N·m is not allowed: 0 <= tau_peak <= "
                             f"motor_torque_limit_Nm = {tau_max:g}")
        p = sp.to_p(d)
        rel, comp = self.equilibria(d, tau_peak)
        x0 = np.r_[comp.q, np.zeros(m.nq)]
        T, t_to = self._duration(x0, p)
        self.n_evaluations += 1

        # ---- the MX graph of z = [d; tau]
        n_z = sp.n + 1
        z = ca.MX.sym("z", n_z)
        zv = np.r_[d, tau_peak]
        if gradient:
            dq_c = self.equilibrium_sensitivity(comp, d, tau_peak, True)
            dq_r = self.equilibrium_sensitivity(rel, d, tau_peak, False)
            dz = z - zv
            q_c = ca.DM(comp.q) + ca.DM(dq_c) @ dz
            q_r = ca.DM(rel.q) + ca.DM(dq_r) @ dz
        else:
            q_c, q_r = ca.DM(comp.q), ca.DM(rel.q)
        pz = self.p_of_d(z[:-1])
        zeros_v = ca.DM.zeros(m.nq)
        out = self.F(x0=ca.vertcat(q_c, zeros_v), u=ca.DM.zeros(m.nu, 1), p=pz, T=T)
        X = out["x"]
        xf = out["xf"]
        apex = self._guards["ballistic_apex"](xf, pz)
        z_rest = m["com"](q_r, zeros_v, pz)[0][2]
        diss = out["dissipated"][:, -1]
        i_contact = [DISSIPATION_TERMS.index(k) for k in CONTACT_MECHANISMS]
        contact_diss = ca.sum1(diss[i_contact])
        E = m["energy"]
        i_bar = 1 + POTENTIAL_TERMS.index("barrier")  # energy outputs: kinetic, potentials..., total
        i_member = 1 + POTENTIAL_TERMS.index("member_contact")
        barrier, member, lowest_end = [], [], []
        for k in range(self.n_samples):
            qk, vk = X[:m.nq, k], X[m.nq:, k]
            Ek = E(qk, vk, pz)
            barrier.append(Ek[i_bar])
            member.append(Ek[i_member])
        ang = lambda q: m["joint_angles"](q, pz)  # noqa: E731
        cab = lambda q: m["cables"](q, zeros_v, pz)[0]  # noqa: E731
        jpos = lambda q: ca.reshape(m["joint_positions"](q, pz), -1, 3)  # noqa: E731
        rest_len = self.p_of_d(z[:-1])[m.layout.slice("cable_rest_length")]
        e_rel = E(q_r, zeros_v, pz)
        e_comp = E(q_c, zeros_v, pz)
        i_tor = 1 + POTENTIAL_TERMS.index("torsion")
        i_cab = 1 + POTENTIAL_TERMS.index("cable")
        stored = (e_comp[i_tor] + e_comp[i_cab]) - (e_rel[i_tor] + e_rel[i_cab])  # U, eq 2.15
        named = {
            "rise_m": apex - z_rest,
            "apex_m": apex,
            "rest_com_height_m": z_rest,
            "stored_energy_J": stored,
            "contact_dissipation_J": contact_diss,
            "dissipated_J": diss,
            "barrier_energy_J": ca.vertcat(*barrier),
            "member_contact_energy_J": ca.vertcat(*member),
            "lowest_node_height_T_m": self._guards["lowest_node_height"](xf, pz),
            "cable_strain_relaxed": cab(q_r) / rest_len - 1.0,
            "cable_strain_compressed": cab(q_c) / rest_len - 1.0,
            "joint_angles_relaxed_rad": ang(q_r),
            "joint_angles_compressed_rad": ang(q_c),
            "joint_heights_relaxed_m": jpos(q_r)[:, 2],
            "joint_heights_compressed_m": jpos(q_c)[:, 2],
            "joint_angles_pushoff_rad": ca.vertcat(*[ang(X[:m.nq, k]) for k in range(self.n_samples)]),
            "x_release": ca.vertcat(q_c, zeros_v),
            "x_rest": ca.vertcat(q_r, zeros_v),
            "x_T": xf,
        }
        names = list(named)
        outs = [named[n] for n in names]
        no_jac = {"x_release", "x_rest", "x_T"}  # states: values only
        fn = ca.Function("design_jump", [z], outs, ["z"], names)
        vals = {n: v.full().ravel() for n, v in zip(names, fn(zv))}
        jac = None
        if gradient:
            jn = [n for n in names if n not in no_jac]
            J = ca.Function("design_jump_jac", [z], [ca.jacobian(ca.vertcat(*[ca.vec(named[n]) for n in jn]), z)])
            Jv = J(zv).full()
            self.n_gradients += 1
            jac, row = {}, 0
            for n in jn:
                k = vals[n].size
                jac[n] = Jv[row:row + k]
                row += k
        info = {"takeoff_s": t_to, "wall_s": time.perf_counter() - t0,
                "relaxed_status": rel.status, "compressed_status": comp.status,
                "certificate_relaxed": rel.certificate.get("min_eigenvalue"),
                "certificate_compressed": comp.certificate.get("min_eigenvalue"),
                "stable": bool(rel.certificate.get("stable")) and bool(comp.certificate.get("stable")),
                "prestressed": bool(rel.certificate.get("prestressed")) and bool(comp.certificate.get("prestressed")),
                "mass_kg": sp.total_mass_kg(d), "pair": sp.pair,
                "joint_min_rad": sp.base.joint_min_rad, "joint_max_rad": sp.base.joint_max_rad}
        if self.robust_checks:
            info["robustness"] = self.robustness(p, tau_peak, float(vals["rise_m"][0]), comp.q)
            info["wall_s"] = time.perf_counter() - t0
        return Evaluation(z=zv, rise_m=float(vals["rise_m"][0]), outputs=vals, jac=jac, relaxed=rel,
                          compressed=comp, T_s=T, info=info)
