"""Co-design of the robot and its jump (issue: co-design): the importable builder and ``main``.

``build(names, base)`` returns the :class:`~el_tensegrity.codesign.JumpEvaluator` of the problem (model with
ground and member contact, design space, ramp-and-release jump with exact gradients); ``main(argv)`` is
``el-tensegrity codesign`` (see ``el-tensegrity codesign --help`` and docs/co_design.md)::

    python ocp/co_design.py --vars kappa_pair,prestrain,mass_position --max-iter 10 --out codesign_run
"""

from __future__ import annotations

import sys

from el_tensegrity.codesign import DEFAULT_VARIABLES, make_evaluator, nested, simultaneous

__all__ = ["build", "solve", "main"]


def build(names=DEFAULT_VARIABLES, base=None, **kw):
    """The co-design problem's evaluator (see :func:`el_tensegrity.codesign.make_evaluator`)."""
    return make_evaluator(names, base, **kw)


def solve(names=DEFAULT_VARIABLES, base=None, method: str = "simultaneous", **kw):
    """Build and solve: a :class:`~el_tensegrity.codesign.CodesignResult`."""
    ev = build(names, base)
    return {"simultaneous": simultaneous, "nested": nested}[method](ev, **kw)


def main(argv=None) -> int:
    from el_tensegrity.cli import main as cli_main

    return cli_main(["codesign", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())


# ------------------------------------------------------------------------------------------------ results
def make_results(design: dict, tau_peak: float, *, out="docs/figures", history=None, n_mc: int = 50,
                 workers: int = 2, verify_rtol: float = 1e-9, progress: bool = True) -> dict:
    """The numbers and figures of docs/co_design.md for a co-designed ``design`` (name → value) at
    ``tau_peak``: table 2.2 and the co-designed robot evaluated (predicted) and re-simulated with the whole
    protocol at ``verify_rtol``, normalised sensitivities, the energy budget at take-off, the
    contact-stiffness table and the rest-length Monte Carlo (``n_mc`` robots).  Writes
    ``codesign_*.png`` and ``codesign_results.json`` into ``out``."""
    import concurrent.futures as cf
    import functools
    import json
    import pathlib

    import numpy as np

    from el_tensegrity.codesign import contact_robustness, resimulate, rest_length_montecarlo
    from el_tensegrity.codesign.verify import energy_budget
    from el_tensegrity.io import jsonable, write_json_atomic
    from el_tensegrity.progress import activity

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = tuple(design)
    factory = functools.partial(make_evaluator, names, None)
    ev = factory()
    sp = ev.space
    d_opt = np.array([design[n] for n in names])
    rows = {}
    sims = {}
    for label, d, tau in (("table 2.2, ramp-and-release", sp.x0, sp.base.motor_torque_limit_Nm),
                          ("co-designed, ramp-and-release", d_opt, tau_peak)):
        with activity(f"{label}: evaluation", enabled=progress):
            e = ev.evaluate(d, tau, gradient=True)
        p = sp.to_p(d)
        with activity(f"{label}: re-simulation at rtol {verify_rtol:g}", enabled=progress):
            met, res = resimulate(sp.model, p, tau, rtol=verify_rtol, return_result=True)
        sims[label] = res
        full = sp.full(d)
        grad = e.rise_grad
        sens = {n: float(grad[i] * d[i] / e.rise_m) for i, n in enumerate(names)}
        sens["tau_peak"] = float(grad[-1] * tau / e.rise_m)
        rows[label] = {"predicted_rise_m": e.rise_m, "resimulated_rise_m": met["apex_rise_m"],
                       "distance_m": met.get("distance_landing_m"), "stored_energy_J": met.get("stored_energy_J"),
                       "efficiency": met.get("efficiency"), "mass_kg": e.info["mass_kg"], "tau_peak_Nm": tau,
                       "power_balance_relative": met["power_balance_relative"],
                       "rests_on_face": met["rests_on_face"], "design": full,
                       "normalised_sensitivities": sens, "budget": energy_budget(ev, e),
                       "takeoff_s": e.info["takeoff_s"], "n_steps": met.get("n_steps")}
    p_opt = sp.to_p(d_opt)
    with activity("contact-stiffness robustness", enabled=progress):
        robust = contact_robustness(sp.model, p_opt, tau_peak)
    pool = cf.ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        with activity(f"Monte Carlo over {n_mc} robots", enabled=progress):
            mc = rest_length_montecarlo(factory, d_opt, tau_peak, n=n_mc, executor=pool)
    finally:
        if pool is not None:
            pool.shutdown()
    results = {"rows": rows, "contact_robustness": robust, "montecarlo": mc, "history": history}
    write_json_atomic(out / "codesign_results.json", jsonable(results))
    _figures(out, rows, sims, mc, history)
    return results


def _figures(out, rows, sims, mc, history):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for label, res in sims.items():
        ax.plot(res.t, res.com[:, 2], label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("COM height (m)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "codesign_jump.png", dpi=120)
    plt.close(fig)

    sens = rows["co-designed, ramp-and-release"]["normalised_sensitivities"]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.barh(list(sens), list(sens.values()))
    ax.set_xlabel("(d_i / rise) ∂rise/∂d_i at the co-designed optimum")
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(out / "codesign_sensitivities.png", dpi=120)
    plt.close(fig)

    plot_montecarlo_history(out, mc, history)


def plot_montecarlo_history(out, mc, history):
    """The Monte-Carlo histogram and the search history (feasible: every group within ``FEAS_TOL``)."""
    import pathlib

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from el_tensegrity.codesign.solve import FEAS_TOL

    out = pathlib.Path(out)
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.2))
    r = np.asarray(mc["rises_m"], float)
    axs[0].hist(r[np.isfinite(r)], bins=15)
    axs[0].axvline(mc["median_rise_m"], color="k", label="median")
    axs[0].axvline(mc["p10_rise_m"], color="r", label="10th percentile")
    axs[0].set_xlabel(f"apex rise (m), {mc['n']} robots, rest lengths ±{100 * mc['tol_m']:.1f} cm")
    axs[0].legend()
    if history:
        h = [x for x in history if np.isfinite(x[1])]
        feas = [x for x in h if x[2] <= FEAS_TOL]
        inf = [x for x in h if x[2] > FEAS_TOL]
        axs[1].plot([x[0] for x in feas], [x[1] for x in feas], "o", label="feasible")
        axs[1].plot([x[0] for x in inf], [x[1] for x in inf], "x", label=f"infeasible (> {FEAS_TOL:g})")
        axs[1].set_xlabel("evaluation")
        axs[1].set_ylabel("predicted apex rise (m)")
        axs[1].legend()
    fig.tight_layout()
    fig.savefig(out / "codesign_montecarlo_history.png", dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------ robustness
def robustness_report(design: dict, tau_peak: float, *, label: str = "co-designed", holds=(1.0, 3.0),
                      verify_rtol: float = 1e-9, table_rtol: float = 1e-6, out="docs/figures",
                      stem: str = "codesign_robustness", progress: bool = True) -> dict:
    """The robustness numbers of docs/co_design.md for ``design`` (name → value; the names missing from it
    keep table 2.2's values) at ``tau_peak``:

    * the evaluation with its gates (the release rise with every contact/stop stiffness ×0.5, ×2 from the
      static state; the settling of the compressed robot within the hold; the least-damped modes);
    * for each hold of ``holds`` the contact-stiffness table of the whole protocol at ``table_rtol`` (apex
      only: 0.7 s after the release), each row with the state at the release and the push-off's contact
      events (peak ground force, penetration, energy dissipated by each mechanism);
    * the whole protocol with the verification hold (:data:`~el_tensegrity.codesign.verify.HOLD_S`) at
      ``verify_rtol``, 4 s after the release: apex, power balance, whether and on which face it rests.

    Writes ``<out>/<stem>.json`` (atomically) and returns the same dict."""
    import pathlib

    import numpy as np

    from el_tensegrity.codesign import contact_robustness, gates, resimulate
    from el_tensegrity.codesign.verify import HOLD_S, settling_modes
    from el_tensegrity.io import jsonable, write_json_atomic
    from el_tensegrity.progress import activity

    names = tuple(design)
    ev = make_evaluator(names, None)
    sp, m = ev.space, ev.model
    d = np.array([design[n] for n in names], float)
    p = sp.to_p(d)
    with activity(f"{label}: evaluation with its gates", enabled=progress):
        e = ev.evaluate(d, tau_peak, gradient=False)
    u = np.zeros(m.nu)
    u[list(sp.pair)] = tau_peak
    rep = {"label": label, "design": sp.full(d), "tau_peak_Nm": tau_peak, "mass_kg": e.info["mass_kg"],
           "predicted_rise_m": e.rise_m, "gates": gates(e), "robustness_gates": e.info.get("robustness"),
           "settling_modes": settling_modes(m, p, e.compressed.q, u, n_modes=6), "tables": {}}
    for hold in holds:
        with activity(f"{label}: contact-stiffness table, hold {hold:g} s, rtol {table_rtol:g}", enabled=progress):
            rep["tables"][f"hold_{hold:g}s"] = contact_robustness(m, p, tau_peak, rtol=table_rtol, hold_s=hold,
                                                                  after_release_s=0.7)
    with activity(f"{label}: whole protocol, hold {HOLD_S:g} s, rtol {verify_rtol:g}", enabled=progress):
        rep["verified"] = resimulate(m, p, tau_peak, rtol=verify_rtol, hold_s=HOLD_S, after_release_s=4.0)
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / f"{stem}.json", jsonable(rep))
    return rep
