"""The status rules and the certificate as pure functions, on constructed states (no model, no solver)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from el_tensegrity.statics import status as S
from el_tensegrity.statics.certificate import STABILITY_REL_TOL, certify, reduced_hessian, stiffness_modes

# A plain standing state: an equilateral support triangle of side 0.2 m at z = 0, three more end nodes
# above it, COM over the centroid, every check passing.
_TRI = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.1, 0.2 * math.sqrt(3) / 2, 0.0]])
_TOP = _TRI + np.array([0.0, 0.0, 0.2])
_CENTROID = _TRI.mean(axis=0)


def _state(**kw) -> S.StatusInputs:
    base = dict(bc="support", face=(0, 1, 2), solver_ok=True, finite=True, residual_N=1e-13, constraint_m=1e-16,
                end_nodes_m=np.vstack([_TRI, _TOP]), joint_angles_rad=np.radians([150.0, 150.0, 150.0]),
                joint_min_rad=math.radians(30.0), cable_lengths_m=np.full(9, 0.2),
                cable_rest_lengths_m=np.full(9, 0.18), com_m=_CENTROID + [0, 0, 0.1], reference_com_height_m=0.1,
                weight_N=19.6, joint_clearance_m=0.05, reactions_N={0: 6.5, 1: 6.5, 2: 6.6},
                grounded_nodes=(0, 1, 2), stable=True, min_eigenvalue=50.0, max_eigenvalue=1e5)
    base.update(kw)
    return S.StatusInputs(**base)


def test_a_standing_state_is_converged_with_no_flags():
    c = S.classify(_state())
    assert c == S.Classification("converged", [], "")


@pytest.mark.parametrize("change, status, flag", [
    (dict(solver_ok=False, solver_statuses=("Maximum_Iterations_Exceeded",)), "not converged", "solver failed"),
    (dict(residual_N=1e-6), "not converged", "residual too large"),
    (dict(constraint_m=1e-8), "not converged", "residual too large"),
    (dict(joint_angles_rad=np.radians([150.0, 34.0, 150.0])), "collapsed", "joint at the lower limit barrier"),
    (dict(cable_lengths_m=np.r_[np.full(8, 0.2), 0.37]), "collapsed", "cable absurdly stretched"),
    (dict(com_m=_CENTROID + [0, 0, 0.019]), "collapsed", "COM collapsed"),
    (dict(roll_angles_rad=np.radians([0.0, 151.0, 0.0])), "collapsed", "bend plane flipped"),
    (dict(com_m=_CENTROID + [0.2, 0, 0.1]), "tipped", "COM outside support polygon"),
    (dict(reactions_N={0: -0.1, 1: 10.0, 2: 9.7}), "tipped", "support reaction pulls down (a support node would lift off)"),
    (dict(end_nodes_m=np.vstack([_TRI, _TOP - [0, 0, 0.21]])), "tipped", "end node below ground"),
    (dict(joint_clearance_m=-1e-3), "joint below ground", "joint below ground"),
])
def test_each_rule_gives_its_status_and_flag(change, status, flag):
    c = S.classify(_state(**change))
    assert c.status == status and flag in c.flags, c
    assert c.message  # the numbers are given


def test_severity_order_and_the_certificate_flags():
    # collapse outranks tipping, which outranks the joint below ground; every check that fired is listed
    c = S.classify(_state(com_m=_CENTROID + [0.3, 0, 0.01], joint_clearance_m=-1e-3))
    assert c.status == "collapsed"
    assert {"COM collapsed", "COM outside support polygon", "joint below ground"} <= set(c.flags)
    # the certificate's failures are flags, not a status
    c = S.classify(_state(stable=False, min_eigenvalue=-3.0, prestressed=False, n_slack=2))
    assert c.status == "converged"
    assert "not certified: reduced Hessian not positive definite" in c.flags and "2 slack cables" in c.flags
    # a non-finite point: not converged, and no physical check is attempted on its NaNs
    nan = np.full(3, np.nan)
    c = S.classify(_state(finite=False, com_m=nan, joint_angles_rad=nan))
    assert c.status == "not converged" and c.flags == ["non-finite values"]
    # zero gravity: no reaction or support-polygon check (nothing to carry)
    assert S.classify(_state(weight_N=0.0, com_m=_CENTROID + [0.3, 0, 0.1], reactions_N={0: -1.0})).status == \
        "converged"


def test_contact_rules_use_the_grounded_nodes():
    contact = dict(bc="contact", reactions_N={0: 6.5, 1: 6.5, 2: 6.6})
    assert S.classify(_state(**contact)).status == "converged"
    c = S.classify(_state(**contact, grounded_nodes=(0, 1, 3)))
    assert c.status == "tipped"
    assert {"extra end node on the ground", "face node lifted off the ground"} <= set(c.flags)
    assert "face nodes lifted: n3" in c.message
    c = S.classify(_state(**contact, grounded_joints=(1,), leg_labels=("1-4", "2-5", "3-6")))
    assert c.status == "joint below ground" and "leg 2-5" in c.message
    # the COM over the hull of the grounded nodes: inside a 4-node hull that the face triangle alone misses
    X = np.vstack([_TRI, [0.3, 0.1, 0.0], _TOP[1:]])
    com = np.array([0.22, 0.09, 0.1])
    assert not S.point_in_triangle(com[:2], X[[0, 1, 2], :2])[0]
    assert S.classify(_state(**contact, end_nodes_m=X, grounded_nodes=(0, 1, 2, 3), com_m=com)).status == "tipped"
    assert "COM outside support polygon" not in S.classify(
        _state(**contact, end_nodes_m=X, grounded_nodes=(0, 1, 2, 3), com_m=com)).flags


def test_support_polygon_geometry():
    inside, margin = S.point_in_triangle(_CENTROID[:2], _TRI[:, :2])
    assert inside and margin == pytest.approx(0.2 / (2 * math.sqrt(3)), rel=1e-12)  # inradius
    inside, margin = S.point_in_triangle([0.1, -0.05], _TRI[:, :2])
    assert not inside and margin == pytest.approx(-0.05, rel=1e-12)
    assert S.polygon_margin(_CENTROID[:2], _TRI[:, :2]) == pytest.approx(0.2 / (2 * math.sqrt(3)), rel=1e-12)
    assert S.polygon_margin([0.0, 0.0], _TRI[:2, :2]) == -math.inf


def test_statuses_are_ordered_and_invalid_ones_are_the_failures():
    assert S.STATUSES[0] == "converged" and S.STATUSES[-1] == "not converged"
    assert set(S.INVALID_STATUSES) == {"collapsed", "not converged"}
    assert all(S.STATUSES.index(s) > S.STATUSES.index("tipped") for s in S.INVALID_STATUSES)


# --------------------------------------------------------------------------------------------- certificate
def test_reduced_hessian_of_a_constrained_quadratic_is_analytic():
    """Π = ½ xᵀ diag(1, 2, 3) x on the plane x₃ = 0 (J = [0 0 1]): the reduced Hessian is diag(1, 2);
    on the plane x₁ + x₂ + x₃ = 0 its eigenvalues are the roots of the projected matrix."""
    H = np.diag([1.0, 2.0, 3.0])
    Hr, Z = reduced_hessian(H, [[0.0, 0.0, 1.0]])
    np.testing.assert_allclose(np.linalg.eigvalsh(Hr), [1.0, 2.0], atol=1e-14)
    assert Z.shape == (3, 2) and np.allclose(Z[2], 0)
    ev, modes = stiffness_modes(H, [[1.0, 1.0, 1.0]])
    # closed form: eigenvalues of diag(1,2,3) restricted to 1ᵀx = 0 solve Σ 1/(d_i − λ) = 0 → 2 ± 1/√3
    np.testing.assert_allclose(ev, [2 - 1 / math.sqrt(3), 2 + 1 / math.sqrt(3)], rtol=1e-13)
    np.testing.assert_allclose(modes.sum(axis=0), 0, atol=1e-14)  # the modes lie in the plane
    np.testing.assert_allclose(np.linalg.norm(modes, axis=0), 1, rtol=1e-14)
    for j in range(2):  # H z − λ z is normal to the plane (a multiple of the constraint gradient)
        r = H @ modes[:, j] - ev[j] * modes[:, j]
        np.testing.assert_allclose(r, r.mean(), atol=1e-13)


def test_certify_stability_threshold_and_prestress():
    J = [[0.0, 0.0, 1.0]]
    ok = certify(np.diag([1.0, 5.0, 9.0]), J, [1, 1, 1], residual_N=1e-13, constraint_m=0.0, constraint_names=["z"])
    assert ok["stable"] and ok["prestressed"] and ok["n_tangent_dof"] == 2 and ok["constraints"] == ["z"]
    assert (ok["min_eigenvalue"], ok["max_eigenvalue"]) == pytest.approx((1.0, 5.0))
    # a mechanism: min eigenvalue at rounding level relative to the max → not stable
    mech = certify(np.diag([0.5 * STABILITY_REL_TOL * 1e4, 1e4, 1.0]), J, [1, 0, 1], residual_N=0, constraint_m=0)
    assert not mech["stable"] and not mech["prestressed"] and mech["n_slack"] == 1
    assert not certify(np.diag([-1.0, 2.0, 0.0]), J, [1], residual_N=0, constraint_m=0)["stable"]
    bad = certify(None, None, [1, 1], residual_N=math.inf, constraint_m=math.inf)
    assert not bad["stable"] and math.isnan(bad["min_eigenvalue"])


def test_status_inputs_is_a_plain_record():
    s = _state()
    assert dataclasses.is_dataclass(s)
    assert s.node(2) == "n3" and s.leg(0) == "leg 1"
    t = dataclasses.replace(s, node_labels=("A", "B", "C", "D", "E", "F"), leg_labels=("A-D",))
    assert t.node(1) == "B" and t.leg(0) == "leg A-D"
