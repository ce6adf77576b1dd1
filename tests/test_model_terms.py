"""The composed model: implicit form M a = f + Jᵀλ, the term registries, damping helpers, the generated
Function table, and the NumPy oracle on legs without a parallel partner."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.fixtures import perturbed_state
from el_tensegrity.model import (DAMPING_PARAMETERS, DISSIPATION_TERMS, ENERGY_TERMS, STRUCTURAL_DAMPING,
                                 build_model)
from el_tensegrity.model.energies import POTENTIAL_TERMS
from el_tensegrity.topology import icosahedron, prism

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module", params=["jointed", "lumped"])
def contact_model(request):
    """The robot with ground and member contact."""
    return build_model(icosahedron(), request.param, ground=True)


def _contact_states(model, params, n=4, radius=0.04):
    """Random states with nodes in the ground, off the constraint manifold, with fat bars (member contact
    active), random torques."""
    p = model.parameters(params, overrides={"bar_radius": radius})
    rng = np.random.default_rng(3)
    out = []
    for seed in range(n):
        q, v = perturbed_state(model, p, seed=seed, scale=2e-3, speed=0.5)
        q = q - np.array([0.0, 0.0, q[2::3].min() + 1e-3] * model.n_nodes)  # lowest node 1 mm in the ground
        q = q + rng.normal(scale=1e-5, size=q.size)  # off the manifold: Baumgarte terms active
        out.append((q, v, rng.uniform(-20, 20, model.nu), p))
    return out


def _val(fn, *args):
    return [o.full() for o in fn(*args)] if fn.n_out() > 1 else fn(*args).full()


# ---------------------------------------------------------------------------------------------- implicit form
def test_implicit_form_reproduces_the_dynamics(contact_model, optimal):
    """M a − f − Jᵀλ = 0 and the Baumgarte constraint J a + J̇ v + 2β J v + β² g = 0 with (a, λ) from
    ``dynamics``; J̇ v by central differences of ``constraint_jacobian`` along v."""
    m = contact_model
    beta = optimal.stabilisation_rate_per_s
    states = _contact_states(m, optimal)
    assert np.max(m["member_contact"](*states[0][:2], states[0][3])[1].full()) > 0  # member contact active
    assert np.max(m["contact"](*states[0][:2], states[0][3])[0].full()) > 0  # ground contact active
    for q, v, u, p in states:
        a, lam = (x.ravel() for x in _val(m["dynamics"], q, v, u, p))
        M = _val(m["mass_matrix"], p)
        f = _val(m["forces"], q, v, u, p).ravel()
        J = _val(m["constraint_jacobian"], q, p)
        g = _val(m["constraint_residual"], q, p).ravel()
        residual = M @ a - f - J.T @ lam
        assert np.max(np.abs(residual)) <= 1e-10 * max(1.0, np.max(np.abs(f)))
        if m.n_constraints:
            assert np.max(np.abs(J.T @ lam)) > 1.0  # the constraint forces are not trivially zero
            h = 1e-6
            J_plus, J_minus = _val(m["constraint_jacobian"], q + h * v, p), _val(m["constraint_jacobian"], q - h * v, p)
            Jdot_v = (J_plus - J_minus) @ v / (2 * h)
            baumgarte = J @ a + Jdot_v + 2 * beta * J @ v + beta ** 2 * g
            assert np.max(np.abs(baumgarte)) <= 1e-6 * max(1.0, np.max(np.abs(J @ a)))


def test_constraint_functions_agree_with_constraints_and_finite_differences(contact_model, optimal):
    m = contact_model
    for q, v, _, p in _contact_states(m, optimal, n=2):
        g, gdot, J = _val(m["constraints"], q, v, p)
        assert np.array_equal(_val(m["constraint_residual"], q, p), g)
        assert np.array_equal(_val(m["constraint_jacobian"], q, p), J)
        assert J.shape == (m.n_constraints, m.nq)
        h = 1e-7
        J_fd = np.column_stack([(_val(m["constraint_residual"], q + h * e, p)
                                 - _val(m["constraint_residual"], q - h * e, p)).ravel() / (2 * h)
                                for e in np.eye(m.nq)])
        assert J_fd.shape == J.shape
        assert np.max(np.abs(J - J_fd), initial=0.0) < 1e-7


def test_forces_are_minus_potential_gradient_at_rest_and_balance_power(contact_model, optimal):
    """f(q, 0, 0) = −∂V/∂q (every dissipative force vanishes at v = 0): this checks the closed-form
    member-contact force against AD of the full potential.  And f·v = −∂V/∂q·v − Σ P_dissipated + Σ P_motor:
    the forces, the dissipation and the motor-power Functions describe the same physics."""
    m = contact_model
    for q, v, u, p in _contact_states(m, optimal, n=3):
        dV = _val(m["potential"], q, p)[1].ravel()
        f0 = _val(m["forces"], q, 0 * v, 0 * u, p).ravel()
        assert np.max(np.abs(f0 + dV)) <= 1e-9 * max(1.0, np.max(np.abs(dV)))
        f = _val(m["forces"], q, v, u, p).ravel()
        dissipated = sum(float(x) for x in m["dissipation"](q, v, p))
        motor = float(np.sum(_val(m["motor_power"], q, v, u, p)))
        assert dissipated > 0
        assert f @ v == pytest.approx(-dV @ v - dissipated + motor, rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------------------------------------- registries
def test_term_registries_match_the_functions(jointed):
    assert ENERGY_TERMS == ("kinetic",) + POTENTIAL_TERMS
    assert tuple(jointed.potentials) == POTENTIAL_TERMS
    assert tuple(jointed.dissipative) == DISSIPATION_TERMS
    assert jointed["energy"].name_out() == list(ENERGY_TERMS) + ["total"]
    assert jointed["dissipation"].name_out() == list(DISSIPATION_TERMS)
    assert set(DAMPING_PARAMETERS) <= set(DISSIPATION_TERMS) and set(STRUCTURAL_DAMPING) <= set(DAMPING_PARAMETERS)
    entries = [e[0] for e in jointed.layout.entries]
    assert all(v in entries for v in DAMPING_PARAMETERS.values())
    assert set(jointed.function_docs) == set(jointed.functions)
    assert jointed.g is jointed.constraint_residual  # the old name stays an alias


def test_undamped_and_scaled_damping(optimal):
    """Zeroing every damping coefficient leaves friction as the only dissipation; scaling the structural
    damping scales the Rayleigh powers exactly (they are linear in the coefficients) and leaves the
    contact laws' damping alone."""
    m = build_model(icosahedron(), "jointed", ground=True)
    (q, v, _, p), = _contact_states(m, optimal, n=1)
    names = m["dissipation"].name_out()
    P0 = dict(zip(names, (float(x) for x in m["dissipation"](q, v, p))))
    assert all(P0[k] > 0 for k in DISSIPATION_TERMS), P0
    p_copy = p.copy()
    P_none = dict(zip(names, (float(x) for x in m["dissipation"](q, v, m.undamped(p)))))
    assert np.array_equal(p, p_copy)  # the input is not modified
    assert all(P_none[k] == 0 for k in DAMPING_PARAMETERS)
    assert P_none["friction"] > 0  # friction has no damping coefficient
    p2 = m.with_damping_scaled(p, 2.0, STRUCTURAL_DAMPING)
    P2 = dict(zip(names, (float(x) for x in m["dissipation"](q, v, p2))))
    for k in DISSIPATION_TERMS:
        expected = 2 * P0[k] if k in STRUCTURAL_DAMPING else P0[k]
        assert P2[k] == pytest.approx(expected, rel=1e-12), k
    with pytest.raises(ValueError, match="friction"):
        m.with_damping_scaled(p, 2.0, ["friction"])
    with pytest.raises(ValueError, match="factor"):
        m.with_damping_scaled(p, -1.0)


# ---------------------------------------------------------------------------------------------- docs
def test_model_function_table_is_current():
    """The Function table in docs/model.md is generated from the models; regenerate it when a Function
    changes: ``python docs/make_model_functions.py``."""
    spec = importlib.util.spec_from_file_location("mmf", ROOT / "docs" / "make_model_functions.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = (ROOT / "docs" / "model.md").read_text()
    assert text == mod.render(text), "docs/model.md is stale: run python docs/make_model_functions.py"
    m = build_model(ground=True)
    for name in m.functions:
        assert f"| `{name}` |" in text, name


# ---------------------------------------------------------------------------------------------- NumPy oracle
@pytest.mark.parametrize("topology", ["prism-legs", "single-leg"])
def test_numpy_reference_for_legs_without_a_partner(topology, optimal):
    """Legs without a parallel partner take the roll reference from the centroid of every end node; the
    NumPy oracle's branch for them agrees with the CasADi accelerations (ground, member contact, roll
    spring and damping all active for the prism)."""
    from el_tensegrity.numpy_reference import NumpyRobot

    t = prism(legs=True) if topology == "prism-legs" else et.topology.single_leg()
    assert all(t.partner(k) is None for k in range(t.n_legs))
    m = build_model(t, "jointed", ground=True)
    p = m.parameters(optimal.replace(cable_rest_length_m=0.1), overrides={"bar_radius": 0.04})
    nr = NumpyRobot(m, p)
    for seed in range(3):
        q, v = perturbed_state(m, p, seed=seed, scale=2e-3, speed=0.4)
        q = q - np.array([0.0, 0.0, q[2::3].min() + 1e-3] * m.n_nodes)
        u = np.linspace(-5.0, 5.0, m.nu)
        a_ca = m["dynamics"](q, v, u, p)[0].full().ravel()
        a_np = nr.acceleration(q, v, u)
        assert np.max(np.abs(a_ca - a_np)) <= 1e-9 * max(1.0, np.max(np.abs(a_ca)))
    if topology == "prism-legs":  # (a single leg's own midpoint is the centroid: no roll reference, φ = 0)
        assert abs(float(m["energy"](q, v, p)[ENERGY_TERMS.index("roll")])) > 0
        assert np.max(m["member_contact"](q, v, p)[1].full()) > 0
