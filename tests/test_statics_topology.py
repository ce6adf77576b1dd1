"""Statics on a user's topology: the 3-bar prism standing on its base (bars, or jointed/lumped legs),
relaxed and with a motor torque on its legs; the content-keyed solver cache."""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity import statics as st
from el_tensegrity.model import build_model
from el_tensegrity.topology import prism
from statics_checks import stationarity_residual

FIDELITIES = ("jointed", "lumped")
TORQUE = [20.0, 20.0, 20.0]  # N·m on each of the three legs


def _twist_deg(eq) -> np.ndarray:
    """Angle (deg, in [0, 360)) about the vertical axis from base node k to top node k + 3 (the diagonal's
    span), each measured about its own triangle's centroid."""
    X = eq.nodes[:6]
    cb, ct = X[:3].mean(axis=0), X[3:6].mean(axis=0)
    ang = lambda v: math.degrees(math.atan2(v[1], v[0]))  # noqa: E731
    return np.array([(ang(X[k + 3] - ct) - ang(X[k] - cb)) % 360 for k in range(3)])


def _rotate_120(eq) -> float:
    """Max distance (m) between the configuration rotated by 120° about the vertical axis through the base
    centroid and the configuration with its nodes relabelled k → k + 1 (in each triangle; joints likewise)."""
    X = eq.nodes
    c = X[:3].mean(axis=0)
    t = 2 * math.pi / 3
    R = np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])
    Y = (X - c) @ R.T + c
    n = len(X)
    perm = [1, 2, 0, 4, 5, 3] + ([7, 8, 6] if n == 9 else [])
    # node i goes to where node perm[i] is (rotation by +120° maps base node k onto node k + 1, or k − 1)
    d1 = np.max(np.abs(Y - X[perm]))
    inv = np.argsort(perm)
    d2 = np.max(np.abs(Y - X[inv]))
    return float(min(d1, d2))


@pytest.mark.parametrize("fidelity", FIDELITIES)
@pytest.mark.parametrize("bc", st.BCS)
def test_prism_with_legs_on_its_base_is_certified_symmetric_and_carries_its_weight(fidelity, bc):
    P = et.preset("optimal")
    t = prism(legs=True)
    res = st.formfind(P, TORQUE, topology=t, fidelity=fidelity, bc=bc)
    assert res.status == "converged" and res.valid
    S = st.get_solver(fidelity, bc, topology=t)
    p = S.model.parameters(P)
    weight = res.relaxed.mass_kg * P.gravity_m_s2
    for eq in (res.relaxed, res.compressed):
        assert eq.face == (0, 1, 2) and eq.certified, (eq.flags, eq.message)
        assert eq.certificate["residual_N"] <= 1e-9 and eq.certificate["constraint_m"] <= 1e-12
        assert stationarity_residual(S, eq, p) <= 1e-9
        assert sorted(eq.grounded_nodes) == [0, 1, 2]
        # the supports carry the weight, equally (3-fold symmetry)
        assert sum(eq.reactions_N.values()) == pytest.approx(weight, rel=1e-9)
        for i in (0, 1, 2):
            assert eq.reactions_N[i] == pytest.approx(weight / 3, rel=1e-8)
        # 3-fold symmetry of the shape, the joint angles and each class of cables
        assert _rotate_120(eq) < 1e-9
        assert np.ptp(eq.joint_angles_deg) < 1e-8
        for cls in (slice(0, 3), slice(3, 6), slice(6, 9)):
            assert np.ptp(eq.cable_tensions_N[cls]) < 1e-8 * eq.cable_tensions_N[cls].mean()
    # the motor closes the joints; U > 0; no jumping pair, so no jumping angle and no h
    assert res.compressed.joint_angles_deg[0] < res.relaxed.joint_angles_deg[0] - 20
    assert res.U_J > 0 and res.theta_deg is None and math.isnan(res.h_estimate_m)
    assert res.summary()["h_estimate_m"] is None and res.summary()["valid"]
    assert res.leg_labels == ("1-4", "2-5", "3-6")


@pytest.mark.parametrize("legs, fidelity", [(False, "jointed"), (True, "lumped"), (True, "jointed")])
@pytest.mark.parametrize("k", [800.0, 2500.0])
def test_prism_in_zero_gravity_has_the_analytic_twist_and_force_densities(legs, fidelity, k):
    """The prestressed 3-prism without gravity, for any member stiffness: with base nodes b_k at angles
    120°·k, top nodes t_k at 120°·k + α and force densities q_h (triangle cables), q_v (vertical cable
    b_k–t_{k+1}), q_s (diagonal b_k–t_k, compressed), the equilibrium of b_0 reads
    −3 q_h b_0 + q_v (t_1 − b_0) − q_s (t_0 − b_0) = 0: vertically q_s = q_v, horizontally
    t_1 − t_0 ∥ b_0 ⇒ cos(60° + α) = 0 ⇒ α = −150° (this connectivity), and |t_1 − t_0| = √3 r ⇒
    q_v / q_h = √3 (the classic self-stress of the 3-prism)."""
    P = et.preset("optimal").replace(gravity_m_s2=0.0, cable_stiffness_N_per_m=k)
    eq = st.solve_equilibrium(P, topology=prism(legs=legs), fidelity=fidelity)
    assert eq.certified, (eq.flags, eq.message)
    np.testing.assert_allclose(_twist_deg(eq), 210.0, atol=1e-8)
    qd = eq.cable_tensions_N / eq.cable_lengths_m
    np.testing.assert_allclose(qd[6:9] / qd[0:3], math.sqrt(3), rtol=1e-9)
    np.testing.assert_allclose(qd[3:6], qd[0:3], rtol=1e-9)  # top triangle = bottom triangle


def test_prism_energy_stored_equals_motor_work_along_the_quasi_static_path():
    """V(T) − V(0) = −∫ τ·dα along τ ∈ [0, T] on all three legs (Gauss–Legendre over warm-started solves)."""
    P = et.preset("optimal")
    S = st.get_solver("lumped", topology=prism(legs=True))
    p = S.model.parameters(P)
    T = 25.0
    relaxed = S.solve(p)
    x, w = np.polynomial.legendre.leggauss(12)
    q, alphas = relaxed.q, []
    for tq in 0.5 * T * (x + 1):
        e = S.solve(p, [tq] * 3, q0=q)
        assert e.status == "converged"
        q = e.q
        alphas.append(np.radians(e.joint_angles_deg).sum())
    comp = S.solve(p, [T] * 3, q0=q)
    W = -T * np.radians(comp.joint_angles_deg).sum() + 0.5 * T * np.dot(w, alphas)
    assert comp.energies_J["total"] - relaxed.energies_J["total"] == pytest.approx(W, rel=1e-7)
    assert st.formfind(P, [T] * 3, solver=S).motor_work_J == pytest.approx(W, rel=1e-7)


def test_jointed_solve_far_from_equilibrium_uses_the_lumped_start_and_finds_the_same_equilibrium():
    """The same prism (same members, same parameters) with its reference nodes at the mirror twist
    (+150°: the vertical cables span 270°, far from the equilibrium) cannot be solved by IPOPT from that
    reference with jointed legs; the solver falls back to the lumped model's equilibrium as the start and
    reaches the equilibrium found directly from the −150° reference: the same shape, tensions and U."""
    P = et.preset("optimal")
    far = st.formfind(P, TORQUE, topology=prism(legs=True, twist_deg=150.0), fidelity="jointed")
    ref = st.formfind(P, TORQUE, topology=prism(legs=True), fidelity="jointed")
    assert far.relaxed.solver["attempts"][0][1] != "Solve_Succeeded"
    assert far.relaxed.solver["fallback"] == "start from the lumped model's equilibrium"
    assert ref.relaxed.solver["fallback"] is None
    assert far.status == "converged" and far.relaxed.certified and far.compressed.certified
    for a, b in ((far.relaxed, ref.relaxed), (far.compressed, ref.compressed)):
        np.testing.assert_allclose(_twist_deg(a), _twist_deg(b), atol=1e-7)
        np.testing.assert_allclose(a.joint_angles_deg, b.joint_angles_deg, atol=1e-7)
        np.testing.assert_allclose(a.cable_tensions_N, b.cable_tensions_N, rtol=1e-7)
    assert far.U_J == pytest.approx(ref.U_J, rel=1e-9)


def test_prism_default_face_labels_and_bad_torque():
    P = et.preset("optimal")
    t = prism(legs=True)
    assert t.default_face == (0, 1, 2)
    S = st.get_solver("lumped", topology=t)
    assert S.face == (0, 1, 2) and S.pair is None
    with pytest.raises(st.StaticsError, match="no jumping pair"):
        st.formfind(P, 20.0, solver=S)  # a scalar torque means "the jumping pair": the prism has none
    with pytest.raises(st.StaticsError, match="torque has 2 entries"):
        st.formfind(P, [1.0, 2.0], solver=S)
    with pytest.raises(st.StaticsError, match=r"face = \(0, 1, 3\)"):
        st.get_solver("lumped", face=(0, 1, 3), topology=t)
    d = st.formfind(P, TORQUE, solver=S).to_dict()
    assert d["leg_labels"] == ["1-4", "2-5", "3-6"] and d["relaxed"]["leg_labels"] == ["1-4", "2-5", "3-6"]


# ------------------------------------------------------------------------------------------------ cache
def test_solver_cache_is_keyed_by_content_not_by_object_identity():
    """Equal models built separately share one solver; a model garbage-collected and replaced by another
    (whose id() may be the same) never gets the first one's solver."""
    m1 = build_model(prism(legs=True), "lumped")
    m2 = build_model(prism(legs=True), "lumped")
    assert st.get_solver(model=m1) is st.get_solver(model=m2)
    assert st.get_solver(model=m1) is st.get_solver("lumped", topology=prism(legs=True))
    sizes = set()
    for k in range(6):
        t = prism(legs=True) if k % 2 else prism(legs=False)
        m = build_model(t, "lumped")
        S = st.get_solver(model=m)
        assert st.model_key(S.model) == st.model_key(m)
        assert S.model.topology.n_legs == t.n_legs and S.model.nq == m.nq
        sizes.add(S.model.topology.n_legs)
        del m, S
        gc.collect()
    assert sizes == {0, 3}
    # a different content is a different solver
    assert st.get_solver(model=m1) is not st.get_solver(topology=prism(legs=True, height=0.25), fidelity="lumped")


def test_model_argument_is_checked():
    m = build_model(prism(legs=True), "lumped")
    with pytest.raises(st.StaticsError, match="model or topology"):
        st.get_solver(model=m, topology=prism())
    with pytest.raises(st.StaticsError, match="fidelity = 'jointed' is not allowed with this model"):
        st.get_solver("jointed", model=m)
    with pytest.raises(st.StaticsError, match=r"bc = 'contact' needs a model built with ground=True"):
        st.get_solver(bc="contact", model=m)
    with pytest.raises(st.StaticsError, match="topology = 'prism'"):
        st.formfind(et.preset("optimal"), 0.0, topology="prism")
    with pytest.raises(st.StaticsError, match="fidelity = 'rigid' is not allowed: choose one of 'jointed', 'lumped'"):
        st.get_solver("rigid")
    # with the model given, formfind uses it: the same numbers as with its topology
    P = et.preset("optimal")
    a = st.formfind(P, TORQUE, model=m)
    b = st.formfind(P, TORQUE, topology=prism(legs=True), fidelity="lumped")
    assert a.U_J == b.U_J and np.array_equal(a.compressed.q, b.compressed.q)
