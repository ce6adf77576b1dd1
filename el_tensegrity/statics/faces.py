"""The face a structure stands on, its jumping pair and the boundary conditions (checked once, here).

A rest face is 3 node indices forming a face of the convex hull of the topology's reference nodes.  On an
*open* face (two cable edges, a gap) the legs with a node in the face include a parallel pair — the
*jumping pair* of the report's 2-legged jumping mode; a closed face has none.  ``face=None`` everywhere in
the statics means the topology's own rest face, :attr:`~el_tensegrity.topology.Topology.default_face`.
"""

from __future__ import annotations

from typing import Sequence

from ..model import check_option

__all__ = ["StaticsError", "BCS", "check_bc", "check_face", "resolve_face", "face_nodes"]

#: Boundary conditions: ``support`` — the report's (face nodes held at z = 0, bilateral); ``contact`` — the
#: model's penalty ground decides which nodes carry load.
BCS = ("support", "contact")


class StaticsError(ValueError):
    """Bad input to the statics layer (names the argument, value and allowed values)."""


def check_bc(bc) -> str:
    """``bc`` if it is one of :data:`BCS`, else a :class:`StaticsError` naming it."""
    return check_option("bc", bc, BCS, StaticsError)


def check_face(topology, face) -> tuple:
    """``face`` as a tuple of 3 ints if it is a face of ``topology``'s hull, else a :class:`StaticsError`
    listing the open faces."""
    try:
        fc = tuple(int(i) for i in face)
        if any(int(i) != i for i in face):
            raise ValueError
    except (TypeError, ValueError):
        raise StaticsError(f"face = {face!r} is not allowed: must be 3 node indices (0-based ints)") from None
    faces = {frozenset(f): f for f in topology.faces()}
    if len(fc) != 3 or len(set(fc)) != 3 or frozenset(fc) not in faces:
        opened = ", ".join(str(f) for f in topology.open_faces())
        raise StaticsError(f"face = {face!r} is not allowed: must be 3 distinct 0-based node indices forming a "
                           f"face of the convex hull; open faces (2-legged jumping mode): {opened}")
    return fc


def resolve_face(topology, face=None) -> tuple:
    """``face`` checked against ``topology``; ``None`` → the topology's rest face."""
    if face is None:
        face = topology.default_face
        if face is None:
            raise StaticsError(f"face = None is not allowed for topology {topology.name!r}: it has no rest face "
                               f"(its nodes span no 3-D hull); give 3 node indices")
    return check_face(topology, face)


def face_nodes(topology, face: Sequence[int] | None = None):
    """``(a, b, c, f, (k_a, k_b))`` for an open face; ``(None, None, None, None, None)`` for a face without a
    jumping pair.

    ``a, b``: face nodes of the jumping pair (legs ``k_a < k_b``); ``c``: third face node; ``f``: far end of
    leg ``k_a`` — the nodes of the jumping angle (eq 2.13–2.14; report nodes 1, 6, 3, 7 on face {1, 3, 6}).
    """
    face = resolve_face(topology, face)
    pair = topology.jumping_pair(face)
    if pair is None:
        return None, None, None, None, None
    ka, kb = sorted(pair)
    la, lb = topology.legs[ka], topology.legs[kb]
    a = la[0] if la[0] in face else la[1]
    b = lb[0] if lb[0] in face else lb[1]
    c = [n for n in face if n not in (a, b)][0]
    f = la[1] if a == la[0] else la[0]
    return a, b, c, f, (ka, kb)
