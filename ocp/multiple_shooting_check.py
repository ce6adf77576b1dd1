"""Multiple vs single shooting on the release problem of the tests (docs/ocp.md, "Open points").

``python ocp/multiple_shooting_check.py noise`` — how far the continuity rows and the objective leave their
linearisation along a unit direction of ``z`` (±1e-3) at several integrator tolerances;
``python ocp/multiple_shooting_check.py solve [--solver ipopt|scipy-slsqp] [--max-iter N]`` — single shooting
(SLSQP) and multiple shooting from the plain release, each end point's profile evaluated by both transcriptions.
"""

import argparse
import time

import numpy as np

import el_tensegrity as et
from el_tensegrity.ocp import JumpOCP, single_shooting, solve_nlp
from el_tensegrity.ocp.transcription import multiple_shooting
from el_tensegrity.sim import IntegratorOptions


def release_ocp(model, params):
    return JumpOCP(model, params, phase="release", actuator="bidirectional", motor="ideal", knots=3)


def noise(model, params):
    ocp = release_ocp(model, params)
    rng = np.random.default_rng(0)
    d = np.r_[rng.standard_normal(3), np.zeros(ocp.nx)]
    d /= np.linalg.norm(d)
    ts = np.linspace(-1e-3, 1e-3, 11)
    for rtol, atol in ((1e-5, 1e-7), (1e-6, 1e-8), (1e-7, 1e-9), (1e-8, 1e-10)):
        tr = multiple_shooting(ocp, options=IntegratorOptions(rtol=rtol, atol=atol))
        x0 = tr.initial_guess(ocp.ramp_and_release(0.0))
        F = tr.nlp.fg
        base = F(x0, ocp.par).full().ravel()
        t = time.perf_counter()
        lin = F.forward(1)(x0, ocp.par, base, d, np.zeros(ocp.n_par)).full().ravel()
        t_dir = time.perf_counter() - t
        V = np.array([F(x0 + s * d, ocp.par).full().ravel() for s in ts])
        dev = np.abs(V - base - np.outer(ts, lin)).max(0)
        c = dev[1:1 + ocp.nx] * tr.state_scale  # physical units: m, m/s
        print(f"rtol {rtol:g}: continuity rows off their linearisation by {c.max():.2e} (m or m/s, state {c.argmax()}), "
              f"objective by {dev[0]:.1e} m; one directional derivative {t_dir:.2f} s")


def solve(model, params, solver, max_iter):
    ocp = release_ocp(model, params)
    ss, ms = single_shooting(ocp), multiple_shooting(ocp)
    z0 = ocp.ramp_and_release(0.0)
    s1 = solve_nlp(ss.nlp, ocp.par, z0, solver="scipy-slsqp", max_iter=15)
    print(f"single shooting: {-s1.f:.5f} m, {s1.status}, {s1.iterations} it., {s1.wall_time_s:.1f} s")
    s2 = solve_nlp(ms.nlp, ocp.par, ms.initial_guess(z0), solver=solver, max_iter=max_iter)
    cont = np.abs(s2.g[:ocp.nx * ms.n_stage_states]).max()
    print(f"multiple shooting ({solver}): {-s2.f:.5f} m, {s2.status}, {s2.iterations} it., {s2.wall_time_s:.1f} s, "
          f"continuity residual {cont:.1e}, Jacobian {s2.stats['jac_each_s']:.1f} s each")
    for name, z in (("single-shooting optimum", s1.x), (f"multiple shooting ({solver}) end", ms.z_of(s2.x))):
        a = ss.nlp.fg(z, ocp.par).full().ravel()
        b = ms.nlp.fg(ms.initial_guess(z), ocp.par).full().ravel()
        print(f"{name} z = {np.round(z, 3)}: single shooting {-a[0]:.5f} m (failed {ss.nlp.report(a[1:])['failed']}), "
              f"multiple shooting {-b[0]:.5f} m (failed {ms.nlp.report(b[1:])['failed']})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("noise", "solve"))
    ap.add_argument("--solver", default="ipopt", choices=("ipopt", "scipy-slsqp"))
    ap.add_argument("--max-iter", type=int, default=15)
    a = ap.parse_args()
    model, params = et.build_model(ground=True), et.preset("optimal")
    noise(model, params) if a.what == "noise" else solve(model, params, a.solver, a.max_iter)


if __name__ == "__main__":
    main()
