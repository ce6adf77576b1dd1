"""The symbolic Euler–Lagrange model: mass matrix, derivatives, conservation laws, analytic cases."""

import casadi as ca
import numpy as np
import pytest

from el_tensegrity.fixtures import perturbed_state, single_bar, single_leg
from el_tensegrity.sim.integrate import integrate
from el_tensegrity.model import ENERGY_TERMS, build_model
from el_tensegrity.topology import icosahedron, prism


def undamped(params):
    return params.replace(cable_damping_Ns_per_m=0.0, joint_damping_Nms_per_rad=0.0,
                          roll_damping_Nms_per_rad=0.0)


def node_masses(model, pv):
    return model.functions["mass_matrix"](pv).full()[::3, ::3].sum(axis=1)


# ---------------------------------------------------------------------------------------------- mass
def test_total_mass_matches_parameters(robot, optimal):
    pv = robot.parameters(optimal)
    q = robot.reference_configuration(pv)
    mass = float(robot["com"](q, 0 * q, pv)[2])
    assert mass == pytest.approx(optimal.total_mass_kg(6), rel=1e-12)
    assert mass == pytest.approx(3.98, abs=0.005)  # report table 2.2


@pytest.mark.parametrize("placement", ["point", "uniform"])
def test_mass_matrix_spd_and_equals_kinetic_hessian(robot, optimal, placement):
    rng = np.random.default_rng(1)
    p = optimal.replace(attached_mass_placement=placement, attached_mass_offset_m=0.035)
    pv = robot.parameters(p, overrides={"attached_mass": rng.uniform(0.2, 1.0, 6),
                                        "leg_bar_mass": rng.uniform(0.01, 0.1, 6)})
    M = robot["mass_matrix"](pv).full()
    H = robot["kinetic_hessian"](rng.normal(size=robot.nq), pv).full()  # ∂²T/∂q̇² from the element-wise T
    assert np.allclose(M, M.T, atol=0, rtol=0)
    assert np.max(np.abs(M - H)) < 1e-14
    assert np.linalg.eigvalsh(M).min() > 0


def test_attached_point_mass_location(jointed, optimal):
    """Point masses 2 cm from the joint: the leg's first mass moment about the joint is as placed."""
    pv = jointed.parameters(optimal)
    q = jointed.reference_configuration(pv)
    X = q.reshape(-1, 3)
    Mt = jointed["mass_matrix"](pv).full()[::3, ::3]
    leg = 0
    i, j = jointed.topology.legs[leg]
    J = jointed.joint_node_index(leg)
    nodes = [i, J, j]
    m = Mt[np.ix_(nodes, nodes)].sum(axis=1)  # lumped masses of the three nodes
    com_leg = (m[:, None] * X[nodes]).sum(axis=0) / m.sum()
    lh = optimal.half_bar_length_m
    # expected: two half rods (COM at l_h/2 from the joint) and two point masses 2 cm from it
    mb, ma = optimal.bar_mass_kg / 2, optimal.attached_mass_kg / 2
    dist = []
    for end in (i, j):
        u = (X[end] - X[J]) / lh
        dist.append(X[J] + u * (mb * lh / 2 + ma * 0.02) / (mb + ma))
    expected = 0.5 * (dist[0] + dist[1])
    assert np.allclose(com_leg, expected, atol=1e-13)


# ---------------------------------------------------------------------------------------------- derivatives
def _fd_grad(f, x, h=1e-7):
    g = np.zeros_like(x)
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        g[k] = (f(x + e) - f(x - e)) / (2 * h)
    return g


@pytest.mark.parametrize("cable_law", ["exact", "smooth"])
@pytest.mark.parametrize("fidelity", ["jointed", "lumped"])
def test_energy_gradients_match_finite_differences(fidelity, cable_law, optimal):
    model = build_model(icosahedron(), fidelity, cable_law=cable_law, ground=True)
    pv = model.parameters(optimal)
    q, v = perturbed_state(model, pv, seed=3, scale=2e-3)
    q = q - np.array([0, 0, 0.001] * model.n_nodes)  # some nodes slightly below ground
    energy = model["energy"]
    for k, name in enumerate(ENERGY_TERMS[1:], start=1):
        grad_sym = ca.Function("g", [model.q, model.p],
                               [ca.gradient(energy(model.q, 0 * model.q, model.p)[k], model.q)])(q, pv).full().ravel()
        grad_fd = _fd_grad(lambda qq: float(energy(qq, v, pv)[k]), q)
        scale = max(1.0, np.max(np.abs(grad_sym)))
        assert np.max(np.abs(grad_sym - grad_fd)) < 2e-6 * scale, name
    V, dV = model["potential"](q, pv)
    total_fd = _fd_grad(lambda qq: float(model["potential"](qq, pv)[0]), q)
    assert np.max(np.abs(dV.full().ravel() - total_fd)) < 2e-6 * max(1, np.abs(total_fd).max())


def test_kinetic_gradient_is_momentum(robot, optimal):
    pv = robot.parameters(optimal)
    q, v = perturbed_state(robot, pv, seed=4)
    M = robot["mass_matrix"](pv).full()
    fd = _fd_grad(lambda vv: float(robot["energy"](q, vv, pv)[0]), v)
    assert np.allclose(fd, M @ v, rtol=1e-7, atol=1e-9)


def test_ode_jacobian_matches_finite_differences(robot, optimal):
    pv = robot.parameters(optimal)
    q, v = perturbed_state(robot, pv, seed=5)
    x = np.r_[q, v]
    u = np.array([3.0, -2.0, 1.0, 0.5, 0.0, 4.0])
    ode = robot["ode"]
    Jf = ca.Function("J", [robot.x, robot.u, robot.p],
                     [ca.jacobian(ode(robot.x, robot.u, robot.p), robot.x)])
    J = Jf(x, u, pv).full()
    rng = np.random.default_rng(0)
    for _ in range(4):
        d = rng.normal(size=x.size)
        h = 1e-7
        fd = (ode(x + h * d, u, pv).full() - ode(x - h * d, u, pv).full()).ravel() / (2 * h)
        assert np.linalg.norm(J @ d - fd) < 1e-5 * max(1.0, np.linalg.norm(fd))


def test_dissipative_forces_are_rayleigh_gradients(jointed, optimal):
    """Damping powers are 2D (quadratic Rayleigh functions) and match −Q·v of the generalised forces."""
    pv = jointed.parameters(optimal)
    q, v = perturbed_state(jointed, pv, seed=6, speed=0.5)
    P = [float(x) for x in jointed["dissipation"](q, v, pv)]
    assert all(p >= 0 for p in P)
    a_damped = jointed["dynamics"](q, v, np.zeros(6), pv)[0].full().ravel()
    pv0 = jointed.parameters(undamped(optimal))
    a_free = jointed["dynamics"](q, v, np.zeros(6), pv0)[0].full().ravel()
    M = jointed["mass_matrix"](pv).full()
    # constraint forces do no work on a velocity tangent to the manifold, so the power difference of the
    # two accelerations is exactly the damping power
    assert (M @ (a_damped - a_free)) @ v == pytest.approx(-sum(P[:3]), rel=1e-8)


def test_motor_torque_closes_joint_and_power_sign(robot, optimal):
    pv = robot.parameters(optimal.replace(gravity_m_s2=0.0))
    q = robot.reference_configuration(pv)
    v = np.zeros(robot.nq)
    u = np.zeros(6)
    u[0] = 10.0
    a0 = robot["dynamics"](q, v, np.zeros(6), pv)[0].full().ravel()
    a1 = robot["dynamics"](q, v, u, pv)[0].full().ravel()
    # α̈ = ∇α · q̈ at v = 0 (the curvature term vanishes): the torque's effect alone must close joint 0
    grad = ca.Function("ga", [robot.q, robot.p], [ca.jacobian(robot.alpha, robot.q)])(q, pv).full()
    dalpha_dd = grad @ (a1 - a0)
    assert dalpha_dd[0] < 0
    # and its instantaneous power −u α̇ is positive while the joint closes
    qd = -grad[0]  # a velocity that closes joint 0
    assert float(robot["motor_power"](q, qd, u, pv)[0][0]) > 0


# ---------------------------------------------------------------------------------------------- conservation
def test_free_flight_com_accelerates_at_g(robot, optimal):
    pv = robot.parameters(optimal)
    g = optimal.gravity_m_s2
    rng = np.random.default_rng(7)
    m = node_masses(robot, pv)
    for seed in range(5):
        q, v = perturbed_state(robot, pv, seed=seed, scale=3e-3, speed=1.0)
        u = rng.uniform(-50, 50, 6)
        a = robot["dynamics"](q, v, u, pv)[0].full().reshape(-1, 3)
        com_acc = (m[:, None] * a).sum(axis=0) / m.sum()
        assert np.allclose(com_acc, [0.0, 0.0, -g], atol=1e-9 * np.abs(a).max())


def test_internal_forces_conserve_momentum_instantaneously(robot, optimal):
    """Without gravity: dP/dt = Σ M̃ q̈ = 0 and dL/dt = Σ M̃_ij q_i × q̈_j = 0 at random states, with
    damping, motors and the rigid-member constraint forces (incl. Baumgarte terms) all active."""
    pv = robot.parameters(optimal.replace(gravity_m_s2=0.0))
    Mt = robot["mass_matrix"](pv).full()[::3, ::3]
    rng = np.random.default_rng(8)
    for seed in range(4):
        q, v = perturbed_state(robot, pv, seed=seed, scale=3e-3, speed=1.0)
        q = q + rng.normal(scale=1e-4, size=q.size)  # off the manifold: Baumgarte terms active
        a = robot["dynamics"](q, v, rng.uniform(-50, 50, 6), pv)[0].full().reshape(-1, 3)
        X = q.reshape(-1, 3)
        dP = Mt @ a
        dL = sum(Mt[i, j] * np.cross(X[i], a[j]) for i in range(len(X)) for j in range(len(X)))
        scale = np.abs(Mt @ np.abs(a)).max()
        assert np.abs(dP.sum(axis=0)).max() < 1e-10 * scale
        assert np.abs(dL).max() < 1e-10 * scale


def test_momentum_constant_along_trajectory(robot, optimal):
    pv = robot.parameters(optimal.replace(gravity_m_s2=0.0))
    q, v = perturbed_state(robot, pv, seed=9, speed=0.5)
    tr = integrate(robot, np.r_[q, v], pv, np.linspace(0, 0.3, 7), u=np.full(6, 5.0), rtol=1e-10, atol=1e-12)
    P0, L0 = (x.full().ravel() for x in robot["momentum"](q, v, pv))
    for xk in tr.x[1:]:
        P, L = (x.full().ravel() for x in robot["momentum"](xk[:robot.nq], xk[robot.nq:], pv))
        assert np.allclose(P, P0, atol=1e-8)
        assert np.allclose(L, L0, atol=1e-8)
    assert np.abs(P0).max() > 1e-2 and np.abs(L0).max() > 1e-3  # a non-trivial check


def _passive_energy_run(model, params, duration, seed=10):
    pv = model.parameters(undamped(params))
    q, v = perturbed_state(model, pv, seed=seed, speed=0.3)
    t = np.linspace(0, duration, 41)
    tr = integrate(model, np.r_[q, v], pv, t, method="adams", rtol=1e-11, atol=1e-12)
    E = np.array([float(model["energy"](x[:model.nq], x[model.nq:], pv)[-1]) for x in tr.x])
    return pv, tr, E


def test_passive_energy_conserved_jointed(jointed, optimal):
    pv, tr, E = _passive_energy_run(jointed, optimal, 2.0)
    assert np.max(np.abs(E - E[0])) / abs(E[0]) <= 1e-8
    # every half-bar keeps its length (the constraints are written as ≈ length errors, m)
    lengths = []
    for x in tr.x:
        X = x[:jointed.nq].reshape(-1, 3)
        for k, (i, j) in enumerate(jointed.topology.legs):
            J = X[jointed.joint_node_index(k)]
            lengths += [np.linalg.norm(X[i] - J), np.linalg.norm(X[j] - J)]
    assert np.max(np.abs(np.array(lengths) - optimal.half_bar_length_m)) <= 1e-9
    # and the run was not trivial: energy moved between kinetic and elastic forms
    T = [float(jointed["energy"](x[:jointed.nq], x[jointed.nq:], pv)[0]) for x in tr.x]
    assert np.ptp(T) > 0.1


def test_passive_energy_conserved_lumped(lumped, optimal):
    pv, tr, E = _passive_energy_run(lumped, optimal, 2.0)
    assert np.max(np.abs(E - E[0])) / abs(E[0]) <= 1e-8


def test_damping_dissipates(jointed, optimal):
    pv = jointed.parameters(optimal.replace(gravity_m_s2=0.0))
    q, v = perturbed_state(jointed, pv, seed=11, speed=0.5)
    tr = integrate(jointed, np.r_[q, v], pv, np.linspace(0, 0.2, 21), rtol=1e-9, atol=1e-11)
    E = np.array([float(jointed["energy"](x[:jointed.nq], x[jointed.nq:], pv)[-1]) for x in tr.x])
    assert np.all(np.diff(E) < 1e-9)  # never gains energy
    assert E[-1] < E[0] - 1e-3


# ---------------------------------------------------------------------------------------------- degenerate states
def test_jacobians_finite_at_degenerate_states(optimal):
    model = build_model(icosahedron(), "jointed", ground=True)
    pv = model.parameters(optimal)
    q0 = model.reference_configuration(pv)
    Jf = ca.Function("J", [model.x, model.u, model.p],
                     [ca.jacobian(model["ode"](model.x, model.u, model.p), model.x)])
    cases = {}
    X = q0.reshape(-1, 3).copy()
    i, j = model.topology.legs[0]
    X[model.joint_node_index(0)] = 0.5 * (X[i] + X[j])  # straight leg: joint on the chord
    cases["straight leg"] = X.ravel()
    X = q0.reshape(-1, 3).copy()
    X[model.joint_node_index(1)] = X[model.topology.legs[1][0]]  # joint on its end node
    a, b = model.topology.cables[0]
    X[b] = X[a]  # a zero-length cable
    cases["coincident nodes"] = X.ravel()
    cases["all nodes at the origin"] = np.zeros(model.nq)
    for name, q in cases.items():
        x = np.r_[q, np.zeros(model.nq)]
        J = Jf(x, np.full(6, 1.0), pv).full()
        f = model["ode"](x, np.full(6, 1.0), pv).full()
        assert np.all(np.isfinite(J)), name
        assert np.all(np.isfinite(f)), name
    lm = build_model(icosahedron(), "lumped")
    pvl = lm.parameters(optimal)
    Jl = ca.Function("J", [lm.x, lm.u, lm.p], [ca.jacobian(lm["ode"](lm.x, lm.u, lm.p), lm.x)])
    X = lm.reference_configuration(pvl).reshape(-1, 3)
    i, j = lm.topology.legs[0]
    X[j] = X[i] + (X[j] - X[i]) / np.linalg.norm(X[j] - X[i]) * 2 * optimal.half_bar_length_m  # straight
    assert np.all(np.isfinite(Jl(np.r_[X.ravel(), np.zeros(lm.nq)], np.zeros(6), pvl).full()))


# ---------------------------------------------------------------------------------------------- analytic cases
def _oscillation_period(t, y):
    """Mean period from the upward zero crossings of y (linear interpolation)."""
    s = np.sign(y)
    idx = np.where((s[:-1] < 0) & (s[1:] >= 0))[0]
    tc = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    return np.diff(tc).mean(), len(tc)


@pytest.mark.parametrize("fidelity", ["jointed", "lumped"])
def test_single_leg_spring_pendulum_period(fidelity, optimal):
    """A free leg, gravity off, joint spring about α_r = 120°.

    jointed: two uniform rods (mass m, length l) on a hinge, symmetric mode:
        T = m l² ψ̇² (cos²ψ/4 + 1/12), V = ½ κ (2ψ − α_r)²  ⇒  ω² = 4κ / (2 m l² (cos²ψ₀/4 + 1/12)).
    lumped: a uniform rod of mass 2m between the end nodes, α = 2 asin(d / 2l):
        T = (2m/24) ḋ², V ≈ ½ κ δd² / (l² cos²ψ₀)      ⇒  ω² = 12 κ / (2m l² cos²ψ₀).
    """
    p = undamped(optimal).replace(gravity_m_s2=0.0, rest_angle_deg=120.0, attached_mass_placement="uniform",
                                  joint_max_deg=175.0, joint_min_deg=5.0)
    l = p.half_bar_length_m
    model = build_model(single_leg(2 * l * np.sin(np.deg2rad(60))), fidelity)
    pv = model.parameters(p)
    m = p.leg_mass_kg / 2
    psi0 = np.deg2rad(60.0)
    if fidelity == "jointed":
        omega = np.sqrt(4 * p.joint_stiffness_Nm_per_rad / (2 * m * l ** 2 * (np.cos(psi0) ** 2 / 4 + 1 / 12)))
    else:
        omega = np.sqrt(12 * p.joint_stiffness_Nm_per_rad / (2 * m * l ** 2 * np.cos(psi0) ** 2))
    # initial state: joint opened by 0.2° (tiny amplitude: the nonlinear period shift is ~1e-6)
    q0 = model.reference_configuration(pv)
    X = q0.reshape(-1, 3)
    d_new = 2 * l * np.sin(np.deg2rad(60.1))
    X[1] = X[0] + (X[1] - X[0]) / np.linalg.norm(X[1] - X[0]) * d_new
    if fidelity == "jointed":
        X[2] = model.joint_initial_positions(X[:2], pv)[0]
    q, v = model.project(X.ravel(), np.zeros(model.nq), pv)
    period = 2 * np.pi / omega
    t = np.linspace(0, 6 * period, 6001)
    tr = integrate(model, np.r_[q, v], pv, t, method="adams", rtol=1e-12, atol=1e-14)
    alpha = np.array([float(model["joint_angles"](x[:model.nq], pv)[0]) for x in tr.x])
    T_meas, n = _oscillation_period(t, alpha - np.deg2rad(120.0))
    assert n >= 5
    assert T_meas == pytest.approx(period, rel=1e-4)


def test_prism_with_bars_conserves_energy_and_constraints(optimal):
    """Other tensegrities share the code path: the 3-bar prism with rigid bars."""
    model = build_model(prism(), "jointed")
    pv = model.parameters(undamped(optimal).replace(cable_rest_length_m=0.1))
    rng = np.random.default_rng(12)
    q, v = model.project(model.reference_configuration(pv) + rng.normal(scale=1e-3, size=model.nq),
                         rng.normal(scale=0.3, size=model.nq), pv)
    tr = integrate(model, np.r_[q, v], pv, np.linspace(0, 1, 11), method="adams", rtol=1e-11, atol=1e-12)
    E = np.array([float(model["energy"](x[:model.nq], x[model.nq:], pv)[-1]) for x in tr.x])
    assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-8
    g = [np.abs(model["constraints"](x[:model.nq], x[model.nq:], pv)[0].full()).max() for x in tr.x]
    assert max(g) < 1e-9


def test_free_bar_falls_at_g(optimal):
    model = build_model(single_bar(), "jointed")
    pv = model.parameters(optimal)
    q = model.reference_configuration(pv)
    a = model["dynamics"](q, np.zeros(model.nq), np.zeros(0), pv)[0].full().reshape(-1, 3)
    assert np.allclose(a, [[0, 0, -optimal.gravity_m_s2]] * 2, atol=1e-12)


def test_smooth_cable_law_converges_to_exact(optimal):
    exact = build_model(icosahedron(), "jointed", cable_law="exact")
    smooth = build_model(icosahedron(), "jointed", cable_law="smooth")
    pv0 = exact.parameters(optimal)
    q, v = perturbed_state(exact, pv0, seed=13)
    # put cable 0 exactly at its rest length, cable 1 just slack: where the two laws differ most
    d = exact["cables"](q, v, pv0)[0].full().ravel()
    lc = exact.layout.unpack(pv0)["cable_rest_length"]
    lc[0], lc[1] = d[0], d[1] + 1e-4
    overrides = {"cable_rest_length": lc}
    pv = exact.parameters(optimal, overrides=overrides)
    Ve = float(exact["energy"](q, v, pv)[2])
    errs = []
    for w in (1e-3, 1e-4, 1e-5):
        pvs = smooth.parameters(optimal, overrides=overrides, cable_smoothing=w)
        errs.append(abs(float(smooth["energy"](q, v, pvs)[2]) - Ve))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-6 * Ve


# ---------------------------------------------------------------------------------------------- structure
def test_symbols_and_functions_are_named(jointed):
    assert jointed.q[0].name() == "q_n01_x"
    assert jointed.q[3 * 12].name() == "q_j1_x"
    f = jointed["dynamics"]
    assert f.name_in() == ["q", "v", "u", "p"] and f.name_out() == ["a", "lam"]
    assert jointed["energy"].name_out() == list(ENERGY_TERMS) + ["total"]
    with pytest.raises(KeyError, match="available"):
        jointed["nope"]


def test_expression_size_budget(jointed, lumped):
    """Catch expression swell early (numbers recorded when the model was written, with ~50 % headroom)."""
    assert jointed["ode"].n_instructions() < 15000
    assert lumped["ode"].n_instructions() < 5000


def test_parameters_change_without_rebuild(jointed, optimal, standard):
    q = jointed.reference_configuration(jointed.parameters(optimal))
    E1 = float(jointed["energy"](q, 0 * q, jointed.parameters(optimal))[2])
    E2 = float(jointed["energy"](q, 0 * q, jointed.parameters(standard))[2])
    assert E1 != E2  # same Function, different runtime parameters


def test_per_member_overrides(jointed, optimal):
    pv = jointed.parameters(optimal)
    lc = jointed.layout.unpack(pv)["cable_rest_length"].copy()
    lc[5] *= 0.9
    pv2 = jointed.parameters(optimal, overrides={"cable_rest_length": lc})
    q = jointed.reference_configuration(pv)
    T1 = jointed["cables"](q, 0 * q, pv)[1].full().ravel()
    T2 = jointed["cables"](q, 0 * q, pv2)[1].full().ravel()
    assert T2[5] > T1[5] and np.allclose(np.delete(T2, 5), np.delete(T1, 5))


def test_bad_model_options():
    with pytest.raises(ValueError, match="fidelity = 'rigid'"):
        build_model(icosahedron(), "rigid")
    with pytest.raises(ValueError, match="cable_law = 'soft'"):
        build_model(icosahedron(), cable_law="soft")
    with pytest.raises(TypeError, match="Topology"):
        build_model("icosahedron")


def test_bad_parameter_vector(jointed, optimal):
    with pytest.raises(KeyError, match="not a parameter vector entry"):
        jointed.parameters(optimal, overrides={"cable_lenght": 1.0})
    with pytest.raises(ValueError, match="shape"):
        jointed.parameters(optimal, overrides={"cable_rest_length": np.ones(3)})
    with pytest.raises(ValueError, match="NaN or inf"):
        jointed.parameters(optimal, overrides={"joint_stiffness": np.full(6, np.nan)})
    with pytest.raises(ValueError, match=f"expected {jointed.layout.size}"):
        jointed.layout.unpack(np.zeros(3))


# ---------------------------------------------------------------------------------------------- invariance
from hypothesis import given, settings, strategies as st  # noqa: E402


def _rotation(axis, angle):
    axis = np.asarray(axis, float)
    axis /= np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


_ELASTIC = [ENERGY_TERMS.index(k) for k in ("cable", "torsion", "barrier", "roll")]


@settings(max_examples=25, deadline=None)
@given(axis=st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda a: np.linalg.norm(a) > 0.1),
       angle=st.floats(-np.pi, np.pi), shift=st.lists(st.floats(-2, 2), min_size=3, max_size=3),
       seed=st.integers(0, 1000))
def test_internal_energies_invariant_under_rigid_motion(jointed, optimal, axis, angle, shift, seed):
    """Cable, torsion, barrier and roll energies (and T under a rigid rotation of q and v) are frame-free."""
    pv = jointed.parameters(optimal)
    q, v = perturbed_state(jointed, pv, seed=seed, scale=2e-3)
    R = _rotation(axis, angle)
    q2 = (q.reshape(-1, 3) @ R.T + np.asarray(shift)).ravel()
    v2 = (v.reshape(-1, 3) @ R.T).ravel()
    E1 = [float(e) for e in jointed["energy"](q, v, pv)]
    E2 = [float(e) for e in jointed["energy"](q2, v2, pv)]
    for k in _ELASTIC + [0]:
        assert E2[k] == pytest.approx(E1[k], rel=1e-9, abs=1e-12), ENERGY_TERMS[k]


def test_icosahedral_symmetry_gives_equal_joint_forces(jointed, optimal):
    """The 3-fold rotation about (1,1,1) maps the icosahedron onto itself (legs onto legs, cables onto
    cables), so at the reference shape without gravity all six joint angles and all 24 tensions are equal
    and the potential is stationary under that rotation's permutation."""
    pv = jointed.parameters(optimal.replace(gravity_m_s2=0.0))
    q = jointed.reference_configuration(pv)
    alpha = jointed["joint_angles"](q, pv).full().ravel()
    _, T, _ = (x.full().ravel() for x in jointed["cables"](q, 0 * q, pv))
    assert np.ptp(alpha) < 1e-12 and np.ptp(T) < 1e-9 and T.min() > 0
    R = _rotation([1, 1, 1], 2 * np.pi / 3)
    X = q.reshape(-1, 3)
    Y = X @ R.T
    perm = [int(np.argmin(np.linalg.norm(X - y, axis=1))) for y in Y]
    assert np.allclose(X[perm], Y, atol=1e-12)  # a symmetry of the node set (joints included)
    g = jointed["potential"](q, pv)[1].full().reshape(-1, 3)
    assert np.allclose(g[perm], g @ R.T, atol=1e-9)  # forces transform like the nodes
