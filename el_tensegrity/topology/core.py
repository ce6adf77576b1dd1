"""Tensegrity topology: nodes, legs, bars, cables, connectivity matrices and faces.

Conventions
-----------
* Node indices are **0-based** in Python.  Labels (``node_labels``) are the report's **1-based** numbers,
  so node index ``i`` is the report's node ``i + 1`` (label ``"n01"`` … ``"n12"``).  The labels name the
  model's symbols (``q_n01_x``), so they must be identifier-like.
* Leg labels (``leg_labels``) name a leg by its two end nodes, ``"<i>-<j>"``, with each node shown by its
  label — a default label ``"nNN"`` is shown as its number ``NN`` — so the icosahedron's legs are the report's
  ``"1-7"`` … ``"6-12"``; a user's labels ``("A", …, "D")`` give ``"A-D"``.
* The rest face (:attr:`Topology.default_face`) is where form finding and the scenarios stand the structure
  by default: the ``rest_face`` given at construction, else the first open face with a jumping pair (the
  2-legged jumping mode), else the first closed face, else the first hull face.
* A *leg* is a compressible member: two rigid half-bars joined by a revolute joint (torsion spring,
  motor).  A *bar* is a rigid straight member.  A *cable* is a tension-only spring.
* Connectivity matrices follow the report's eq 5.1: row ``k`` of ``C_b`` (legs then bars) and of ``C_s``
  (cables) holds ``-1`` at the member's first node ``i`` and ``+1`` at its second node ``j``, so the member
  vector is ``b_k = (θ_kᵀ C ⊗ I₃) q = n_j − n_i`` with ``q`` the stacked node coordinates (x, y, z per node).

The 6-leg / 24-cable icosahedron
--------------------------------
With ``L`` the end-node distance of a leg, the 12 end nodes are the cyclic permutations of
``(0, ±L/4, ±L/2)``.  Leg ``k`` (report numbering ``k+1``) joins nodes ``k`` and ``k+6``, i.e. the report's
legs 1–7, 2–8, …, 6–12.  The numbering reproduces every relation the report states: legs 1–7 and 6–12
are a parallel pair whose nodes 1 and 6 lie on the same side; {1, 3, 6} and {1, 6, 9} are open faces
(the 2-legged jumping mode on legs 1–7 and 6–12 with leg 3–9 supporting); {1, 4, 9} is a closed face
(no parallel pair on the ground).  The figure ``docs/figures/node_numbering.png`` shows the labels.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from functools import cached_property
from itertools import combinations
from typing import Sequence

import numpy as np

__all__ = ["TopologyError", "Topology", "connectivity_matrix"]

_DEFAULT_LABEL = re.compile(r"n(\d+)")  # the default node label "nNN": shown as the number NN


class TopologyError(ValueError):
    """Raised for an invalid tensegrity definition (bad indices, duplicates, zero-length members…)."""


def connectivity_matrix(members: Sequence[tuple[int, int]], n_nodes: int) -> np.ndarray:
    """Report eq 5.1: ``C[k, i] = -1``, ``C[k, j] = +1`` for member ``k = (i, j)``."""
    C = np.zeros((len(members), n_nodes))
    for k, (i, j) in enumerate(members):
        C[k, i] = -1.0
        C[k, j] = 1.0
    return C


@dataclass(frozen=True)
class Topology:
    """A validated class-1 tensegrity: every node lies on at most one leg or bar.

    Parameters
    ----------
    nodes
        (n, 3) array (m): reference coordinates of the end nodes.  Their geometry gives the bar lengths and the leg
        directions; leg lengths come from the parameters (the model rescales legs to their rest shape).
    legs, bars, cables
        sequences of (i, j) node index pairs (0-based).
    name : str
        the structure's name.
    pairs
        parallel leg pairs (detected when not given).
    node_labels
        one identifier-like label per node (default ``"n01"``, ``"n02"``, …).
    rest_face
        3 node indices of a hull face the structure stands on by default (see
        :attr:`default_face`); must be a face of the convex hull of ``nodes``.
    leg_labels
        one label per leg (default from the node labels, ``"1-7"`` for the icosahedron's first leg).
    """

    nodes: np.ndarray
    legs: tuple[tuple[int, int], ...] = ()
    bars: tuple[tuple[int, int], ...] = ()
    cables: tuple[tuple[int, int], ...] = ()
    name: str = "tensegrity"
    pairs: tuple[tuple[int, int], ...] | None = None
    node_labels: tuple[str, ...] = field(default=())
    rest_face: tuple[int, int, int] | None = None
    leg_labels: tuple[str, ...] = field(default=())

    def __post_init__(self):
        X = np.asarray(self.nodes, dtype=float)
        if X.ndim != 2 or X.shape[1] != 3 or X.shape[0] < 2:
            raise TopologyError(f"nodes must be an (n, 3) array with n >= 2, got shape {X.shape}")
        if not np.all(np.isfinite(X)):
            raise TopologyError("nodes contain NaN or inf coordinates")
        X = X.copy()
        X.setflags(write=False)
        object.__setattr__(self, "nodes", X)
        n = X.shape[0]
        groups = {}
        for gname in ("legs", "bars", "cables"):
            members = []
            for k, m in enumerate(getattr(self, gname)):
                try:
                    i, j = m
                except (TypeError, ValueError):
                    raise TopologyError(f"{gname}[{k}] = {m!r} is not a pair of node indices") from None
                for idx in (i, j):
                    if isinstance(idx, bool) or not isinstance(idx, (int, np.integer)):
                        raise TopologyError(f"{gname}[{k}] = {m!r}: node index {idx!r} is not an integer")
                    if not 0 <= idx < n:
                        raise TopologyError(
                            f"{gname}[{k}] = {m!r}: node index {idx} out of range, allowed 0..{n - 1}")
                if i == j:
                    raise TopologyError(f"{gname}[{k}] = {m!r} joins node {i} to itself")
                length = float(np.linalg.norm(X[j] - X[i]))
                if length < 1e-9:
                    raise TopologyError(
                        f"{gname}[{k}] = {m!r} has zero length ({length:.3g} m): coincident nodes")
                members.append((int(i), int(j)))
            groups[gname] = tuple(members)
            object.__setattr__(self, gname, tuple(members))
        seen = {}
        for gname, members in groups.items():
            for k, (i, j) in enumerate(members):
                key = frozenset((i, j))
                if key in seen:
                    raise TopologyError(
                        f"{gname}[{k}] = {(i, j)} duplicates {seen[key][0]}[{seen[key][1]}] (same two nodes)")
                seen[key] = (gname, k)
        rigid = groups["legs"] + groups["bars"]
        owner = {}
        for k, (i, j) in enumerate(rigid):
            for idx in (i, j):
                if idx in owner:
                    raise TopologyError(
                        f"node {idx} lies on two legs/bars (members {owner[idx]} and {k}); "
                        "only class-1 tensegrities (one leg or bar per node) are supported")
                owner[idx] = k
        touched = {idx for m in rigid + groups["cables"] for idx in m}
        for idx in range(n):
            if idx not in touched:
                raise TopologyError(f"node {idx} has no member (no leg, bar or cable)")
            if idx not in owner:
                raise TopologyError(
                    f"node {idx} is on no leg or bar, so it has no mass; every node must carry mass")
        if not rigid:
            raise TopologyError("a tensegrity needs at least one leg or bar")
        if not self.node_labels:
            object.__setattr__(self, "node_labels", tuple(f"n{i + 1:02d}" for i in range(n)))
        elif len(self.node_labels) != n:
            raise TopologyError(f"node_labels has {len(self.node_labels)} entries, expected {n}")
        else:
            object.__setattr__(self, "node_labels", tuple(str(s) for s in self.node_labels))
        if not self.leg_labels:
            short = self.short_node_labels
            object.__setattr__(self, "leg_labels", tuple(f"{short[i]}-{short[j]}" for i, j in self.legs))
        elif len(self.leg_labels) != self.n_legs:
            raise TopologyError(f"leg_labels has {len(self.leg_labels)} entries, expected {self.n_legs} (one per leg)")
        else:
            object.__setattr__(self, "leg_labels", tuple(str(s) for s in self.leg_labels))
        if self.rest_face is not None:
            object.__setattr__(self, "rest_face", self._check_rest_face(self.rest_face))
        if self.pairs is None:
            object.__setattr__(self, "pairs", self._detect_pairs())
        else:
            pairs = tuple((int(a), int(b)) for a, b in self.pairs)
            for a, b in pairs:
                if not (0 <= a < self.n_legs and 0 <= b < self.n_legs) or a == b:
                    raise TopologyError(f"pair {(a, b)} must name two different legs 0..{self.n_legs - 1}")
            object.__setattr__(self, "pairs", pairs)

    # ------------------------------------------------------------------ sizes and matrices
    @property
    def n_nodes(self) -> int:
        return self.nodes.shape[0]

    @property
    def n_legs(self) -> int:
        return len(self.legs)

    @property
    def n_bars(self) -> int:
        return len(self.bars)

    @property
    def n_cables(self) -> int:
        return len(self.cables)

    @property
    def C_b(self) -> np.ndarray:
        """Connectivity of legs then bars, (n_legs + n_bars) × n_nodes (report eq 5.1, C_l)."""
        return connectivity_matrix(self.legs + self.bars, self.n_nodes)

    @property
    def C_s(self) -> np.ndarray:
        """Cable connectivity, n_cables × n_nodes (report eq 5.1)."""
        return connectivity_matrix(self.cables, self.n_nodes)

    def member_matrix(self, C_row: np.ndarray) -> np.ndarray:
        """``X_k = (θ_kᵀ C) ⊗ I₃``: the 3 × 3n matrix with ``b_k = X_k q`` (report eq 5.1)."""
        return np.kron(np.asarray(C_row)[None, :], np.eye(3))

    def partner(self, leg: int) -> int | None:
        """The parallel partner of ``leg`` or None."""
        for a, b in self.pairs:
            if a == leg:
                return b
            if b == leg:
                return a
        return None

    def _detect_pairs(self):
        dirs = []
        for i, j in self.legs:
            d = self.nodes[j] - self.nodes[i]
            dirs.append(d / np.linalg.norm(d))
        pairs = []
        for a, b in combinations(range(self.n_legs), 2):
            if abs(float(dirs[a] @ dirs[b])) > 1 - 1e-9:
                pairs.append((a, b))
        counts = np.zeros(self.n_legs, int)
        for a, b in pairs:
            counts[a] += 1
            counts[b] += 1
        if np.any(counts > 1):
            return ()  # ambiguous: several parallel legs, no unique partner
        return tuple(pairs)

    # ------------------------------------------------------------------ labels and content
    @cached_property
    def short_node_labels(self) -> tuple[str, ...]:
        """Node labels as shown to users: a default label ``"nNN"`` as its number ``"NN"`` (the report's node
        number), any other label unchanged."""
        return tuple(str(int(m.group(1))) if (m := _DEFAULT_LABEL.fullmatch(s)) else s for s in self.node_labels)

    def key(self) -> dict:
        """The content that defines the structure (nodes rounded to 1e-12 m, members, parallel pairs): equal
        keys mean equal structures, whatever the Python object.  Labels and the rest face are not part of it."""
        return {"nodes": np.round(self.nodes, 12).tolist(), "legs": [list(m) for m in self.legs],
                "bars": [list(m) for m in self.bars], "cables": [list(m) for m in self.cables],
                "pairs": [list(m) for m in self.pairs]}

    def key_string(self) -> str:
        """:meth:`key` as a canonical JSON string (hashable; a cache key)."""
        return json.dumps(self.key(), sort_keys=True, separators=(",", ":"))

    # ------------------------------------------------------------------ faces
    @cached_property
    def default_face(self) -> tuple[int, int, int] | None:
        """The rest face: ``rest_face`` if given, else the first open face with a jumping pair, else the first
        closed face, else the first hull face (node indices in ascending order); None without a 3-D hull."""
        if self.rest_face is not None:
            return self.rest_face
        from scipy.spatial import QhullError

        try:
            faces = self.faces()
        except QhullError:  # fewer than 4 nodes, or all coplanar
            return None
        for group in ([f for f in self.open_faces() if self.jumping_pair(f) is not None], self.closed_faces(), faces):
            if group:
                return tuple(sorted(group[0]))
        return None

    def _check_rest_face(self, face) -> tuple[int, int, int]:
        try:
            fc = tuple(int(i) for i in face)
            ok = len(fc) == 3 and len(set(fc)) == 3 and all(int(i) == i for i in face)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise TopologyError(f"rest_face = {face!r} is not allowed: must be 3 distinct node indices")
        if self._strict_hull_facet(fc):
            return fc  # certainly a hull face: no need for qhull (importing scipy.spatial costs ~0.3 s)
        from scipy.spatial import QhullError

        try:
            faces = {frozenset(f) for f in self.faces()}
        except QhullError:  # no 3-D hull
            faces = set()
        if frozenset(fc) not in faces:
            raise TopologyError(f"rest_face = {face!r} is not allowed: must be a face of the convex hull of the "
                                f"nodes; faces: {', '.join(str(tuple(sorted(f))) for f in self.faces())}"
                                if faces else f"rest_face = {face!r} is not allowed: the nodes span no 3-D hull")
        return fc

    def _strict_hull_facet(self, fc) -> bool:
        """True if the plane through the nodes ``fc`` has every other node strictly on one side (by more than
        1e-9 of the structure's size): then the triangle is a facet of the convex hull on its own, and qhull
        lists it.  False means "not decided here" (the caller asks qhull)."""
        if any(not 0 <= i < len(self.nodes) for i in fc):
            return False
        a, b, d = (self.nodes[i] for i in fc)
        nrm = np.cross(b - a, d - a)
        size = float(np.ptp(self.nodes, axis=0).max())
        if not size > 0 or np.linalg.norm(nrm) <= 1e-12 * size ** 2:
            return False
        others = np.delete(self.nodes, list(fc), axis=0)
        if not len(others):
            return False
        side = (others - a) @ (nrm / np.linalg.norm(nrm))
        return bool(np.all(side < -1e-9 * size) or np.all(side > 1e-9 * size))

    def faces(self) -> list[tuple[int, int, int]]:
        """Triangular faces of the convex hull of the reference nodes, outward-oriented."""
        from scipy.spatial import ConvexHull

        hull = ConvexHull(self.nodes)
        c = self.nodes.mean(axis=0)
        out = []
        for tri in hull.simplices:
            a, b, d = (int(t) for t in tri)
            nrm = np.cross(self.nodes[b] - self.nodes[a], self.nodes[d] - self.nodes[a])
            if nrm @ (self.nodes[a] - c) < 0:
                b, d = d, b
            out.append((a, b, d))
        return sorted(out, key=lambda t: tuple(sorted(t)))

    def _cable_set(self):
        return {frozenset(m) for m in self.cables}

    def closed_faces(self) -> list[tuple[int, int, int]]:
        """Hull faces all of whose three edges are cables."""
        cs = self._cable_set()
        return [f for f in self.faces() if all(frozenset(e) in cs for e in combinations(f, 2))]

    def open_faces(self) -> list[tuple[int, int, int]]:
        """Hull faces with exactly two cable edges; the third edge is a gap (no member)."""
        cs = self._cable_set()
        return [f for f in self.faces() if sum(frozenset(e) in cs for e in combinations(f, 2)) == 2]

    def face_legs(self, face: Sequence[int]) -> list[int]:
        """Indices of the legs having an end node in ``face``."""
        return [k for k, (i, j) in enumerate(self.legs) if i in face or j in face]

    def jumping_pair(self, face: Sequence[int]) -> tuple[int, int] | None:
        """The parallel pair with an end node of each leg in ``face`` (2-legged jumping mode), or None."""
        legs = set(self.face_legs(face))
        for a, b in self.pairs:
            if a in legs and b in legs:
                return (a, b)
        return None

    def leg_end_distances(self) -> np.ndarray:
        return np.array([np.linalg.norm(self.nodes[j] - self.nodes[i]) for i, j in self.legs])

    def bar_lengths(self) -> np.ndarray:
        return np.array([np.linalg.norm(self.nodes[j] - self.nodes[i]) for i, j in self.bars])

    def summary(self) -> dict:
        return {
            "name": self.name,
            "n_nodes": self.n_nodes,
            "n_legs": self.n_legs,
            "n_bars": self.n_bars,
            "n_cables": self.n_cables,
            "parallel_pairs": [list(p) for p in self.pairs],
            "n_closed_faces": len(self.closed_faces()),
            "n_open_faces": len(self.open_faces()),
            "default_face": None if self.default_face is None else list(self.default_face),
        }
