"""The public integrator layer: torque parameterisations, the Function factory (values, power balance,
agreement with simulate, caching) and its sensitivities against central finite differences."""

import gc
import weakref

import casadi as ca
import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.model import DISSIPATION_TERMS, build_model
from el_tensegrity.sim import (IntegratorOptions, TorqueParameterisation, cache_info, guard, integrator,
                               output_fractions, simulate)
from el_tensegrity.topology import DEFAULT_FACE


@pytest.fixture(scope="module")
def leg():
    """One jointed leg with ground contact, friction and a motor: small, stiff, with every power term."""
    from el_tensegrity.fixtures import single_leg

    return build_model(single_leg(0.25), "jointed", ground=True)


def _leg_start(m, params):
    pv = m.parameters(params.replace(attached_mass_kg=0.2))
    q0 = m.reference_configuration(pv, height=0.004)
    v0 = np.tile([0.2, 0.0, -0.1], m.n_nodes)  # lands while sliding: contact, damping and friction act
    q, v = m.project(q0, v0, pv)
    return pv, np.r_[q, v]


# ---------------------------------------------------------------------------------------------- parameterisation
def test_parameterisation_shapes_tables_and_refusals():
    lin = TorqueParameterisation.linear([0.0, 0.25, 1.0])
    assert lin.n_knots == 3 and lin.intervals() == [(0.0, 0.25, 0, 1), (0.25, 1.0, 1, 2)]
    U = np.array([[0.0, 4.0, 2.0]])
    assert lin(U, 2.0, 0.25)[0] == pytest.approx(2.0)  # t = 0.25 s is 1/8 of T = 2 s: halfway to knot 1
    assert lin(U, 2.0, 1.25)[0] == pytest.approx(3.0)
    zoh = TorqueParameterisation.zoh([0.0, 0.5])
    tab = zoh.table(np.array([[1.0, 3.0]]), 0.2, t0=1.0)
    assert tab(1.09)[0] == 1.0 and tab(1.1, "left")[0] == 1.0 and tab(1.1, "right")[0] == 3.0
    assert TorqueParameterisation.uniform("linear", 4).knots == (0.0, 1 / 3, 2 / 3, 1.0)
    assert TorqueParameterisation.uniform("zoh", 4).knots == (0.0, 0.25, 0.5, 0.75)
    assert TorqueParameterisation.constant().intervals() == [(0.0, 1.0, 0, 0)]
    for bad, msg in [(("linear", (0.0, 0.5)), "exactly 1"), (("zoh", (0.0, 1.0)), "zero-order hold"),
                     (("linear", (0.1, 1.0)), "first knot"), (("linear", (0.0, 0.6, 0.5, 1.0)), "increasing"),
                     (("spline", (0.0,)), "kind")]:
        with pytest.raises(ValueError, match=msg):
            TorqueParameterisation(*bad)
    with pytest.raises(ValueError, match="1 × 3"):
        lin.check_values(np.zeros((2, 3)), 1)


def test_output_grid_fractions():
    lin = TorqueParameterisation.linear([0.0, 0.25, 1.0])
    assert np.array_equal(output_fractions(lin), [0.25, 1.0])
    assert np.allclose(output_fractions(lin, 2), [0.125, 0.25, 0.625, 1.0])
    assert np.array_equal(output_fractions(lin, [0.1, 0.25, 0.5, 1.0]), [0.1, 0.25, 0.5, 1.0])
    with pytest.raises(ValueError, match="grid"):
        output_fractions(lin, [0.5, 0.9])  # must end at 1


def test_bad_options_name_the_option():
    for kw, msg in [({"mode": "jit"}, "mode"), ({"rtol": 0.0}, "rtol"), ({"linear_solver": "magic"}, "linear_solver"),
                    ({"method": "rk4"}, "method"), ({"max_num_steps": 0}, "max_num_steps"),
                    ({"max_step": -1.0}, "max_step"), ({"atol": (1e-9, 1e-9)}, "atol"),
                    ({"accuracy": "fast"}, "accuracy"), ({"jacobian": "numeric"}, "jacobian")]:
        with pytest.raises(ValueError, match=msg):
            IntegratorOptions(**kw)


def test_per_component_absolute_tolerance(leg, optimal):
    """atol = (positions, velocities, power integrals): equal components reproduce the scalar run exactly;
    a looser velocity tolerance takes fewer steps."""
    m = leg
    pv, x0 = _leg_start(m, optimal)
    kw = dict(mode="interpreted", rtol=1e-8)
    runs = {a: simulate(m, pv, x0, [2.0], (0.0, 0.03), atol=a, **kw) for a in (1e-10, (1e-10, 1e-10, 1e-10),
                                                                                (1e-10, 1e-6, 1e-10))}
    same, vec, loose = runs.values()
    assert np.array_equal(same.x, vec.x) and same.stats["n_steps"] == vec.stats["n_steps"]
    assert loose.stats["n_steps"] < same.stats["n_steps"]


# ---------------------------------------------------------------------------------------------- values
def test_function_signature_power_balance_and_agreement_with_simulate(leg, optimal):
    m = leg
    pv, x0 = _leg_start(m, optimal)
    par = TorqueParameterisation.linear([0.0, 0.4, 1.0])
    U = np.array([[0.0, 3.0, -2.0]])
    T = 0.05
    F = integrator(m, par, grid=5, mode="interpreted", rtol=1e-10, atol=1e-12)
    assert F.name() == "integrate_linear3"
    assert F.name_in() == ["x0", "u", "p", "T"] and F.name_out() == ["x", "xf", "dissipated", "motor_work"]
    r = F(x0=x0, u=U, p=pv, T=T)
    X, D, W = r["x"].full(), r["dissipated"].full(), r["motor_work"].full()
    assert X.shape == (m.nx, 10) and D.shape == (len(DISSIPATION_TERMS), 10) and W.shape == (m.nu, 10)
    assert np.array_equal(r["xf"].full().ravel(), X[:, -1])
    # power balance at every output: E(x) − E(x0) + Σ D − Σ W = 0
    E = m["energy"].map(10)(X[:m.nq], X[m.nq:], np.repeat(pv[:, None], 10, 1))[-1].full().ravel()
    E0 = float(m["energy"](x0[:m.nq], x0[m.nq:], pv)[-1])
    resid = E - E0 + D.sum(axis=0) - W.sum(axis=0)
    scale = max(np.abs(W).max(), D.sum(axis=0).max())
    assert np.abs(resid).max() < 1e-8 * scale
    for k in ("joint_damping", "ground_damping", "friction"):
        assert D[DISSIPATION_TERMS.index(k), -1] > 1e-3 * scale, k  # every mechanism really acts
    # the same torque profile replayed by simulate (table in absolute time) gives the same states
    res = simulate(m, pv, x0, par.table(U, T), (0.0, T), mode="interpreted", rtol=1e-10, atol=1e-12,
                   project=False, detect_events=False)
    t_out = output_fractions(par, 5) * T
    Xs = np.array([res.at(t) for t in t_out]).T
    assert np.max(np.abs(Xs[:, -1] - X[:, -1])) < 1e-7 * max(1.0, np.abs(X).max())
    assert np.max(np.abs(res.motor_work[-1] - W[:, -1])) < 1e-8 * scale


def test_zero_order_hold_and_constant_match_the_linear_equivalents(leg, optimal):
    m = leg
    pv, x0 = _leg_start(m, optimal)
    kw = dict(mode="interpreted", rtol=1e-10, atol=1e-12)
    zoh = integrator(m, TorqueParameterisation.zoh([0.0, 0.5]), **kw)
    lin = integrator(m, TorqueParameterisation.linear([0.0, 0.5, 1.0]), restart_at_knots=True, **kw)
    one = integrator(m, TorqueParameterisation.linear([0.0, 0.5, 1.0]), restart_at_knots=False, **kw)  # one run
    con = integrator(m, None, **kw)
    xz = zoh(x0=x0, u=np.array([[2.0, 2.0]]), p=pv, T=0.03)["xf"].full()
    xl = lin(x0=x0, u=np.array([[2.0, 2.0, 2.0]]), p=pv, T=0.03)["xf"].full()
    xo = one(x0=x0, u=np.array([[2.0, 2.0, 2.0]]), p=pv, T=0.03)["xf"].full()
    xc = con(x0=x0, u=2.0, p=pv, T=0.03)["xf"].full()
    assert np.array_equal(xz, xl)  # the same two interval calls with the same torques
    # the linear profile in one run (torque interpolated inside the ODE) is the constant's single run
    assert np.max(np.abs(xo - xc)) < 1e-9
    # one interval instead of two: another step sequence, so they differ by the global error (the contact
    # and the regularised friction make it ~1e3 × rtol here)
    assert np.max(np.abs(xz - xc)) < 1e-7
    # a genuine hold: the second value acts only in the second half
    x_hold = zoh(x0=x0, u=np.array([[0.0, 4.0]]), p=pv, T=0.03)["xf"].full()
    x_half = con(x0=con(x0=x0, u=0.0, p=pv, T=0.015)["xf"], u=4.0, p=pv, T=0.015)["xf"].full()
    assert np.max(np.abs(x_hold - x_half)) < 1e-7  # (the chained call carries its power quadratures along)
    assert np.max(np.abs(x_hold - xc)) > 1e-4  # and the held torque matters


def test_functions_are_cached_per_model_and_options_and_die_with_the_model(optimal):
    from el_tensegrity.fixtures import single_bar

    m = build_model(single_bar(0.3), "jointed", ground=True)
    par = TorqueParameterisation.constant()
    F1 = integrator(m, par, mode="interpreted")
    assert integrator(m, par, mode="interpreted") is F1
    assert integrator(m, par, mode="interpreted", rtol=1e-7) is not F1
    assert cache_info(m)["integrator"] == 2
    from el_tensegrity.sim import _cache

    gc.collect()  # models of earlier tests that only the cyclic collector frees must not be counted below
    n_models = len(_cache._CACHE)
    ref = weakref.ref(m)
    del m, F1
    gc.collect()
    assert ref() is None  # the cache holds the model weakly ...
    assert len(_cache._CACHE) == n_models - 1  # ... and its entry went with it


# ---------------------------------------------------------------------------------------------- sensitivities
def test_leg_sensitivities_match_central_differences(leg, optimal):
    """d(final COM height)/d(three knot torques, duration T) of a leg pushing on the ground while it lands
    and slides (contact, damping, friction, motor): adjoint and forward sensitivities vs central FD.

    At rtol 1e-10 with h = 1e-3 N·m (1e-6 s for T) the FD's integration noise (~rtol·|z|/h ≈ 1e-9) and
    truncation error (∝ h² times the third derivative: the difference to h = 2e-3 is < 1e-5 of each
    component) are ≲ 1e-6 of each component; measured sensitivity errors are ≲ 2e-6.  Asserted: 1e-4."""
    m = leg
    pv, x0 = _leg_start(m, optimal)
    par = TorqueParameterisation.linear([0.0, 0.3, 1.0])
    F = integrator(m, par, mode="interpreted", rtol=1e-10, atol=1e-12)
    zc = guard(m, "com_height")
    w = ca.MX.sym("w", 1, 3)
    T = ca.MX.sym("T")
    obj = zc(F(x0=x0, u=w, p=pv, T=T)["xf"], pv)
    J = ca.Function("J", [w, T], [obj])
    G = ca.Function("G", [w, T], [ca.gradient(obj, ca.veccat(w, T))])
    w0, T0 = np.array([1.0, 4.0, -3.0]), 0.04
    g_adj = G(w0, T0).full().ravel()
    seeds = np.eye(4)  # direction k: row k (w seeds in columns 0-2, the T seed in column 3)
    g_fwd = J.forward(4)(w0, T0, J(w0, T0), seeds[:, :3].reshape(1, -1), seeds[:, 3].reshape(1, -1))
    g_fwd = g_fwd.full().ravel()
    steps = np.array([1.0, 1.0, 1.0, 1e-3])  # N·m for the knots, s (× 1e-3) for the duration

    def fd(h):
        return np.array([(float(J(w0 + e[:3], T0 + e[3])) - float(J(w0 - e[:3], T0 - e[3]))) / (2 * np.abs(e).max())
                         for e in np.eye(4) * steps * h])

    g_fd, g_fd2 = fd(1e-3), fd(2e-3)
    assert np.all(np.abs(g_fd[:3]) > 1e-4)  # every knot really moves the leg (m per N·m)
    assert np.all(np.abs(g_fd - g_fd2) < 1e-5 * np.abs(g_fd))  # the FD reference is converged in h
    assert np.all(np.abs(g_adj - g_fd) < 1e-4 * np.abs(g_fd)), (g_adj, g_fd)
    assert np.all(np.abs(g_fwd - g_fd) < 1e-4 * np.abs(g_fd)), (g_fwd, g_fd)


@pytest.mark.slow
def test_push_off_gradient_wrt_torque_knots_matches_central_differences(optimal):
    """The OCP building block: ballistic apex after the push-off (45 ms from the static compressed state,
    release → take-off) as a function of 4 piecewise-linear torque knots on the jumping pair.

    Reference: central differences at rtol 1e-10 with h = 0.01 N·m (truncation ~3e-7 of the largest
    component — the h = 0.1 difference is 3e-5 and shrinks as h² — and integration noise
    ~rtol·|apex|/h ≈ 4e-9 m/(N·m) ≈ 1e-6).  Measured sensitivity errors (adjoint / forward, relative to the
    largest component): 7e-7 / 8e-7 at rtol 1e-8, 1.3e-6 / 3.6e-6 at rtol 1e-6; asserted 2e-5 and 1e-4.
    (A central difference with h = 1e-3 N·m at rtol 1e-6 is off by 2.6e-3 of the largest and 21 % of the
    smallest component — integration noise / h: the "5 % gap" of the model notes.)"""
    from el_tensegrity.statics import formfind

    m = build_model(et.icosahedron(), "jointed", ground=True)
    pv = m.parameters(optimal)
    ff = formfind(optimal, bc="contact")
    x0 = np.r_[ff.compressed.q, np.zeros(m.nq)]
    pair = list(m.topology.jumping_pair(DEFAULT_FACE))
    B = np.zeros((m.nu, 1))
    B[pair] = 1.0
    par = TorqueParameterisation.uniform("linear", 4)
    apex = guard(m, "ballistic_apex")
    w = ca.MX.sym("w", 4)

    def objective(rtol, atol):
        F = integrator(m, par, mode="compiled", rtol=rtol, atol=atol)
        a = apex(F(x0=x0, u=ca.DM(B) @ w.T, p=pv, T=0.045)["xf"], pv)
        return ca.Function("apex", [w], [a])

    w0 = np.array([50.0, 20.0, 5.0, 0.0])  # the held torque decays through the push-off
    J_ref = objective(1e-10, 1e-13)
    h = 1e-2
    g_fd = np.array([(float(J_ref(w0 + h * e)) - float(J_ref(w0 - h * e))) / (2 * h) for e in np.eye(4)])
    scale = np.abs(g_fd).max()
    assert float(J_ref(w0)) > ff.compressed.com_height_m + 0.1  # a real jump
    for rtol, atol, tol in [(1e-8, 1e-11, 2e-5), (1e-6, 1e-9, 1e-4)]:
        J = objective(rtol, atol)
        g_adj = ca.Function("g", [w], [ca.gradient(J(w), w)])(w0).full().ravel()
        g_fwd = J.forward(4)(w0, J(w0), np.eye(4)).full().ravel()
        assert np.abs(g_adj - g_fd).max() < tol * scale, (rtol, g_adj, g_fd)
        assert np.abs(g_fwd - g_fd).max() < tol * scale, (rtol, g_fwd, g_fd)
