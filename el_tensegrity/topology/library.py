"""The topology library: the robot (the 6-leg / 24-cable icosahedron), the 3-bar prism and the small
canonical systems used by tests, examples and benchmarks (one leg, one bar).

The icosahedron's node numbering is documented in :mod:`el_tensegrity.topology` (and drawn in
``docs/figures/node_numbering.png``).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from .core import Topology, TopologyError

__all__ = ["icosahedron", "prism", "single_leg", "single_bar", "DEFAULT_FACE"]

#: The icosahedron's rest face: report nodes {1, 3, 6}, an open face whose jumping pair is legs 1–7 and
#: 6–12 (0-based node indices).  It is ``icosahedron().default_face``; other structures carry their own
#: (:attr:`Topology.default_face`).
DEFAULT_FACE = (0, 2, 5)


def icosahedron(end_distance: float = 1.0) -> Topology:
    """The 6-leg / 24-cable icosahedron tensegrity with leg end-node distance ``end_distance`` (m)."""
    if not (isinstance(end_distance, (int, float)) and np.isfinite(end_distance) and end_distance > 0):
        raise TopologyError(f"end_distance = {end_distance!r} is not allowed: must be a finite number > 0 (m)")
    a, b = end_distance / 4.0, end_distance / 2.0
    # index: report label - 1 (see module docstring)
    X = np.array([
        [0.0, a, b],     # 1
        [a, b, 0.0],     # 2
        [b, 0.0, a],     # 3
        [-a, b, 0.0],    # 4
        [b, 0.0, -a],    # 5
        [0.0, -a, b],    # 6
        [0.0, a, -b],    # 7
        [a, -b, 0.0],    # 8
        [-b, 0.0, a],    # 9
        [-a, -b, 0.0],   # 10
        [-b, 0.0, -a],   # 11
        [0.0, -a, -b],   # 12
    ])
    legs = tuple((k, k + 6) for k in range(6))
    lc = np.sqrt(3.0 / 8.0) * end_distance  # report eq 2.3
    cables = tuple((i, j) for i, j in combinations(range(12), 2)
                   if abs(np.linalg.norm(X[i] - X[j]) - lc) < 1e-9 * end_distance)
    assert len(cables) == 24
    return Topology(nodes=X, legs=legs, cables=cables, name="icosahedron-6leg-24cable", rest_face=DEFAULT_FACE)


def prism(radius: float = 0.1, height: float = 0.2, twist_deg: float = -150.0, legs: bool = False) -> Topology:
    """The 3-bar tensegrity prism: two triangles of cables, the top one turned by ``twist_deg`` about the
    vertical axis against the bottom one (positive counter-clockwise seen from above), 3 diagonals and 3
    vertical cables.

    Nodes 0–2 form the base triangle (z = 0), nodes 3–5 the top one; diagonal ``k`` joins nodes ``k`` and
    ``k + 3`` (labels ``"1-4"``, ``"2-5"``, ``"3-6"``) and spans ``twist_deg`` about the axis; the vertical
    cable of base node ``k`` goes to top node ``k + 1`` (mod 3) and spans ``twist_deg + 120°``.  The default
    −150° is the prism's prestressable configuration for this connectivity (the classic self-stress
    condition of the 3-prism: diagonal ∓150°, vertical cable ∓30°), so the reference geometry has the
    equilibrium's shape; +150° is its mirror image, which these cables cannot hold in equilibrium.  With
    ``legs=True`` the diagonals are jointed legs instead of rigid bars.  The rest face is the base,
    ``(0, 1, 2)``.
    """
    th = np.deg2rad(np.arange(3) * 120.0)
    tw = np.deg2rad(twist_deg)
    bottom = np.c_[radius * np.cos(th), radius * np.sin(th), np.zeros(3)]
    top = np.c_[radius * np.cos(th + tw), radius * np.sin(th + tw), np.full(3, height)]
    X = np.vstack([bottom, top])
    diag = tuple((k, 3 + k) for k in range(3))
    cables = ((0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 4), (1, 5), (2, 3))
    kw = {"legs": diag} if legs else {"bars": diag}
    return Topology(nodes=X, cables=cables, name="prism-3bar", rest_face=(0, 1, 2), **kw)


def single_leg(end_distance: float = 0.25) -> Topology:
    """One free leg (two end nodes, one joint): the two-rod spring pendulum."""
    X = np.array([[0.0, 0.0, 0.0], [end_distance, 0.0, 0.0]])
    return Topology(nodes=X, legs=((0, 1),), name="single-leg")


def single_bar(length: float = 0.3, height: float = 0.0) -> Topology:
    """One free rigid bar along x at height ``height``."""
    X = np.array([[0.0, 0.0, height], [length, 0.0, height]])
    return Topology(nodes=X, bars=((0, 1),), name="single-bar")
