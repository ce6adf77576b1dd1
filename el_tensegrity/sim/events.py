r"""Events as guard Functions: CasADi Functions of ``(x, p)`` that define take-off, apex and touch-down.

The same Functions serve :func:`~el_tensegrity.sim.simulate` (its event scan evaluates them mapped over
the dense output), an optimal-control problem (as path constraints or terminal conditions) and
controllers (phase detection).  Every Function has inputs ``x`` (the state ``[q; v]``, nx) and ``p`` (the
runtime parameter vector); :func:`guard_functions` returns them, built once per model (cached in the
simulation layer's cache).  :func:`contact_guard_rows` gives ``lowest_node_height`` as plain data (the
state rows it is the minimum of) for the C backend's IDAS rootfinding.

=========================  ==========  ===================================================================
Function                   output      definition
=========================  ==========  ===================================================================
``node_heights``           n_nodes     ``z_i``, height of every node (end and joint nodes), m
``lowest_node_height``     1           ``min_i z_i`` (m); ≤ 0 ⇔ some node touches the ground plane z = 0
``com_height``             1           ``z_G = Σ m_i z_i / Σ m_i`` (m), ``m_i`` the mass weights of the nodes
``com_vertical_velocity``  1           ``ż_G`` (m/s)
``ballistic_apex``         1           ``z_G + max(ż_G, 0)² / (2 g)`` (m): the apex the COM reaches from this
                                       state if only gravity acts on it — exact in flight (internal forces
                                       cancel in the COM's equation), so from the take-off state it *is*
                                       the apex of the first flight
``event_signals``          3           (``lowest_node_height``, ``com_vertical_velocity``, ``com_height``)
                                       in one call (what the event scan maps over the output)
=========================  ==========  ===================================================================

The events (:data:`EVENTS`), each a guard, a crossing direction and a condition on the phase:

============  =========================  ================================  =================================
event         guard                      direction (crossing of 0)         condition
============  =========================  ================================  =================================
take-off      ``lowest_node_height``     rising: ≤ 0 → > 0                 in contact before (some node at
                                                                           z ≤ 0)
apex          ``com_vertical_velocity``  falling: > 0 → ≤ 0                in flight, first apex of this
                                                                           flight phase (a run that *starts*
                                                                           airborne is in a flight phase)
touch-down    ``lowest_node_height``     falling: > 0 → ≤ 0                in flight before
============  =========================  ================================  =================================

In flight the COM moves on a parabola, so ``ballistic_apex`` at take-off, the apex event's height and
``com_height`` at the apex agree to the integration tolerance (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._cache import cached

__all__ = ["Event", "EVENTS", "EVENT_KINDS", "GUARDS", "guard_functions", "guard", "event_signals",
           "contact_guard_rows"]

#: Guard Function names (see the module table).
GUARDS = ("node_heights", "lowest_node_height", "com_height", "com_vertical_velocity", "ballistic_apex",
          "event_signals")


@dataclass(frozen=True)
class Event:
    """An event: the zero crossing of ``guard`` (a name in :data:`GUARDS`) in ``direction`` (+1 rising
    ≤ 0 → > 0, −1 falling > 0 → ≤ 0) while ``condition`` holds."""

    kind: str
    guard: str
    direction: int
    condition: str


#: The events :func:`~el_tensegrity.sim.simulate.simulate` locates, in the order of the module table.
EVENTS = (
    Event("take-off", "lowest_node_height", +1, "in contact before (some node at z <= 0)"),
    Event("apex", "com_vertical_velocity", -1, "in flight; first apex of this flight phase"),
    Event("touch-down", "lowest_node_height", -1, "in flight before"),
)
EVENT_KINDS = tuple(e.kind for e in EVENTS)


def guard_functions(model) -> dict[str, ca.Function]:
    """The guard Functions of ``model`` (name → ``casadi.Function`` of ``(x, p)``), built once per model."""
    return cached(model, ("guards",), lambda: _build(model))


def guard(model, name: str) -> ca.Function:
    """One guard Function by name (see :data:`GUARDS`)."""
    if name not in GUARDS:
        raise ValueError(f"guard {name!r} is not allowed: choose one of {GUARDS}")
    return guard_functions(model)[name]


def _build(model) -> dict[str, ca.Function]:
    nq, nx = model.nq, model.nx
    x = ca.SX.sym("x", nx)
    p = ca.SX.sym("p", model.layout.size)
    q, v = x[:nq], x[nq:]
    com, com_vel, _ = model["com"](q, v, p)
    z = x[_node_z_rows(model)]
    zmin = ca.mmin(z)
    g = p[model.layout.slice("gravity")]
    vz_up = ca.fmax(com_vel[2], 0)
    # gravity off (g = 0): nothing brings the COM down; the guard is finite for g > 0 only
    apex = com[2] + vz_up ** 2 / (2 * ca.fmax(g, 1e-300))
    io = (["x", "p"],)
    F = {
        "node_heights": ca.Function("node_heights", [x, p], [z], *io, ["z"]),
        "lowest_node_height": ca.Function("lowest_node_height", [x, p], [zmin], *io, ["z_min"]),
        "com_height": ca.Function("com_height", [x, p], [com[2]], *io, ["z_com"]),
        "com_vertical_velocity": ca.Function("com_vertical_velocity", [x, p], [com_vel[2]], *io, ["vz_com"]),
        "ballistic_apex": ca.Function("ballistic_apex", [x, p], [apex], *io, ["z_apex"]),
        "event_signals": ca.Function("event_signals", [x, p], [zmin, com_vel[2], com[2]], *io,
                                     ["lowest_node_height", "com_vertical_velocity", "com_height"]),
    }
    return F


def _node_z_rows(model) -> list[int]:
    """The rows of the state holding the node heights ``z_i`` (q stacks the nodes' x, y, z)."""
    return list(range(2, model.nq, 3))


def contact_guard_rows(model):
    r"""The contact guard as data for a rootfinder (the C backend's IDAS rootfinding): the state rows
    ``z_rows`` with ``lowest_node_height = min_i x[z_rows[i]]`` (m); None for a model without nodes."""
    rows = _node_z_rows(model)
    return np.array(rows) if rows else None


def event_signals(model, p, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(lowest_node_height, com_vertical_velocity, com_height)`` for every row of ``X`` (N × ≥nx; extra
    columns, e.g. the power quadratures, are ignored), by one mapped call of the ``event_signals`` guard."""
    from .observables import evaluate_mapped

    X = np.atleast_2d(np.asarray(X, float))[:, :model.nx]
    out = evaluate_mapped(guard_functions(model)["event_signals"], [X.T, np.asarray(p, float).ravel()], X.shape[0])
    return tuple(o.ravel() for o in out)
