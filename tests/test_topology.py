"""Topology: the icosahedron's geometry, connectivity matrices, faces, and validation of user input."""

import dataclasses
from itertools import combinations

import numpy as np
import pytest

from el_tensegrity.topology import Topology, TopologyError, icosahedron, prism, rest_on_face


@pytest.fixture(scope="module")
def ico():
    return icosahedron(0.3)


def test_counts_and_lengths(ico):
    assert (ico.n_nodes, ico.n_legs, ico.n_cables, ico.n_bars) == (12, 6, 24, 0)
    X = ico.nodes
    for i, j in ico.legs:
        assert np.linalg.norm(X[j] - X[i]) == pytest.approx(0.3, rel=1e-14)
    for i, j in ico.cables:  # eq 2.3: L_c = sqrt(3/8) L
        assert np.linalg.norm(X[j] - X[i]) == pytest.approx(np.sqrt(3 / 8) * 0.3, rel=1e-14)
    deg = np.zeros(12, int)
    for i, j in ico.cables:
        deg[i] += 1
        deg[j] += 1
    assert np.all(deg == 4)


def test_connectivity_matrices_eq_5_1(ico):
    Cb, Cs = ico.C_b, ico.C_s
    assert Cb.shape == (6, 12) and Cs.shape == (24, 12)
    assert np.all(Cb.sum(axis=1) == 0) and np.all(Cs.sum(axis=1) == 0)
    assert np.all(np.abs(Cb).sum(axis=0) == 1)  # every node on exactly one leg
    q = ico.nodes.ravel()
    for k, (i, j) in enumerate(ico.cables):
        Y = ico.member_matrix(Cs[k])  # Y_k q = s_k = n_j − n_i
        assert np.allclose(Y @ q, ico.nodes[j] - ico.nodes[i])


def test_parallel_pairs_and_report_relations(ico):
    assert sorted(ico.pairs) == [(0, 5), (1, 3), (2, 4)]
    for a, b in ico.pairs:
        da = np.diff(ico.nodes[list(ico.legs[a])], axis=0)[0]
        db = np.diff(ico.nodes[list(ico.legs[b])], axis=0)[0]
        assert abs(da @ db) == pytest.approx(np.linalg.norm(da) * np.linalg.norm(db))
    # report: nodes 1 and 6 (legs 1–7, 6–12) are on the same side, L/2 apart, without a cable
    assert np.linalg.norm(ico.nodes[0] - ico.nodes[5]) == pytest.approx(0.15)
    assert frozenset((0, 5)) not in {frozenset(c) for c in ico.cables}
    closed = {frozenset(f) for f in ico.closed_faces()}
    opened = {frozenset(f) for f in ico.open_faces()}
    assert len(closed) == 8 and len(opened) == 12
    assert frozenset((0, 2, 5)) in opened and frozenset((0, 5, 8)) in opened  # {1,3,6}, {1,6,9}
    assert frozenset((0, 3, 8)) in closed  # {1,4,9}: no parallel pair on the ground
    assert ico.jumping_pair((0, 2, 5)) == (0, 5)
    assert ico.jumping_pair((0, 3, 8)) is None
    for f in ico.open_faces():
        assert ico.jumping_pair(f) is not None


def test_faces_tile_the_hull(ico):
    faces = ico.faces()
    assert len(faces) == 20
    edges = [frozenset(e) for f in faces for e in combinations(f, 2)]
    assert all(edges.count(e) == 2 for e in set(edges))  # closed surface: every edge on two faces


@pytest.mark.parametrize("face", [(0, 2, 5), (0, 3, 8), (11, 9, 10)])
def test_rest_on_face(ico, face):
    Y = rest_on_face(ico.nodes, face)
    assert np.allclose(Y[list(face), 2], 0, atol=1e-14)
    assert np.all(np.delete(Y[:, 2], face) > 1e-3)
    # a rigid motion: all distances preserved
    D0 = np.linalg.norm(ico.nodes[:, None] - ico.nodes[None], axis=2)
    D1 = np.linalg.norm(Y[:, None] - Y[None], axis=2)
    assert np.allclose(D0, D1, atol=1e-14)


def test_prism_uses_the_same_code_path():
    p = prism()
    assert (p.n_nodes, p.n_bars, p.n_cables, p.n_legs) == (6, 3, 9, 0)
    assert p.C_b.shape == (3, 6)
    assert prism(legs=True).n_legs == 3


GOOD = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])


@pytest.mark.parametrize("kwargs, message", [
    (dict(legs=((0, 4), (2, 3)), cables=((0, 2),)), r"legs\[0\] = \(0, 4\): node index 4 out of range, allowed 0..3"),
    (dict(legs=((0, -1), (2, 3))), r"node index -1 out of range"),
    (dict(legs=((0, 1.5), (2, 3))), r"node index 1.5 is not an integer"),
    (dict(legs=((0, True), (2, 3))), r"node index True is not an integer"),
    (dict(legs=((0, 0), (2, 3))), r"joins node 0 to itself"),
    (dict(legs=((0, 1), (2, 3)), cables=((0, 2), (2, 0))), r"cables\[1\] = \(2, 0\) duplicates cables\[0\]"),
    (dict(legs=((0, 1), (2, 3)), cables=((1, 0),)), r"cables\[0\] = \(1, 0\) duplicates legs\[0\]"),
    (dict(legs=((0, 1), (1, 3)), cables=((0, 2),)), r"node 1 lies on two legs/bars"),
    (dict(legs=((0, 1),), cables=((0, 2), (1, 2))), r"node 2 is on no leg or bar"),
    (dict(legs=((0, 1),), cables=((0, 2),), bars=((2, 3),)), None),  # valid: a leg, a bar, a cable
    (dict(legs=((0, 1),)), r"node 2 has no member"),
    (dict(cables=((0, 1), (2, 3))), r"node 0 is on no leg or bar"),
    (dict(legs=((0, 1), (2, 3)), cables=((0,),)), r"cables\[0\] = \(0,\) is not a pair"),
])
def test_validation(kwargs, message):
    if message is None:
        Topology(nodes=GOOD, **kwargs)
        return
    with pytest.raises(TopologyError, match=message):
        Topology(nodes=GOOD, **kwargs)


def test_zero_length_member():
    X = GOOD.copy()
    X[1] = X[0]
    with pytest.raises(TopologyError, match=r"legs\[0\] = \(0, 1\) has zero length"):
        Topology(nodes=X, legs=((0, 1), (2, 3)))


@pytest.mark.parametrize("nodes, message", [
    (np.zeros((3, 2)), "must be an \\(n, 3\\) array"),
    (np.array([[0, 0, np.nan], [1, 0, 0]]), "NaN or inf"),
])
def test_bad_nodes(nodes, message):
    with pytest.raises(TopologyError, match=message):
        Topology(nodes=nodes, bars=((0, 1),))


def test_bad_icosahedron_size():
    for bad in (0.0, -1.0, float("nan"), "1"):
        with pytest.raises(TopologyError, match="end_distance"):
            icosahedron(bad)


def test_bad_pairs_and_labels():
    with pytest.raises(TopologyError, match="pair"):
        Topology(nodes=GOOD, legs=((0, 1), (2, 3)), pairs=((0, 7),))
    with pytest.raises(TopologyError, match="node_labels"):
        Topology(nodes=GOOD, legs=((0, 1), (2, 3)), node_labels=("a",))


def test_leg_labels_are_the_reports_leg_names(ico):
    assert ico.leg_labels == ("1-7", "2-8", "3-9", "4-10", "5-11", "6-12")
    assert ico.short_node_labels[:3] == ("1", "2", "3") and ico.node_labels[0] == "n01"
    assert prism(legs=True).leg_labels == ("1-4", "2-5", "3-6")
    t = Topology(nodes=GOOD, legs=((0, 1), (2, 3)), node_labels=("A", "B", "C", "D"))
    assert t.leg_labels == ("A-B", "C-D")
    t = Topology(nodes=GOOD, legs=((0, 1), (2, 3)), leg_labels=("front", "back"))
    assert t.leg_labels == ("front", "back")
    with pytest.raises(TopologyError, match="leg_labels has 1 entries, expected 2"):
        Topology(nodes=GOOD, legs=((0, 1), (2, 3)), leg_labels=("x",))


def test_default_rest_face(ico):
    from el_tensegrity.topology import DEFAULT_FACE

    assert ico.default_face == DEFAULT_FACE == (0, 2, 5)
    assert prism().default_face == prism(legs=True).default_face == (0, 1, 2)
    # without a rest_face: the first open face with a jumping pair (icosahedron), the first closed face
    # (the prism, whose legs have no parallel partner)
    auto = dataclasses.replace(ico, rest_face=None).default_face
    assert auto in {tuple(sorted(f)) for f in ico.open_faces()} and ico.jumping_pair(auto) is not None
    assert dataclasses.replace(prism(), rest_face=None).default_face in \
        {tuple(sorted(f)) for f in prism().closed_faces()}
    assert Topology(nodes=GOOD, legs=((0, 1), (2, 3))).default_face is None  # coplanar: no hull
    with pytest.raises(TopologyError, match=r"rest_face = \(0, 1, 7\) is not allowed: must be a face"):
        Topology(nodes=ico.nodes, legs=ico.legs, cables=ico.cables, rest_face=(0, 1, 7))
    with pytest.raises(TopologyError, match="rest_face = "):
        Topology(nodes=ico.nodes, legs=ico.legs, cables=ico.cables, rest_face=(0, 0, 2))


def test_rest_face_fast_check_agrees_with_qhull(ico):
    """The rest-face check's qhull-free fast path (every other node strictly on one side of the triangle's
    plane) accepts exactly the hull faces, on every node triple of the icosahedron and the prism."""
    for topo in (ico, prism(), prism(legs=True)):
        hull = {frozenset(f) for f in topo.faces()}
        for tri in combinations(range(len(topo.nodes)), 3):
            assert topo._strict_hull_facet(tri) == (frozenset(tri) in hull), tri


def test_content_key_ignores_labels_and_sees_members(ico):
    same = Topology(nodes=ico.nodes.copy(), legs=ico.legs, cables=ico.cables, name="other",
                    node_labels=tuple(f"x{i}" for i in range(12)))
    assert same.key_string() == ico.key_string()
    fewer = Topology(nodes=ico.nodes, legs=ico.legs, cables=ico.cables[1:])
    assert fewer.key_string() != ico.key_string()
    assert prism(legs=True).key_string() != prism().key_string()
