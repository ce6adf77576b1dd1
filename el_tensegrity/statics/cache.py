"""Solvers built once and reused: a per-thread cache keyed by content, for any topology or model.

Building an :class:`~.solver.EquilibriumSolver` (the model, the NLP, the KKT Functions) costs 0.1–0.8 s;
a solve costs milliseconds.  :func:`get_solver` keeps one solver per

    (the model's content ``model.key()``, boundary condition, face)

in a thread-local cache (CasADi Function and solver instances are not shared across threads; forked
worker processes inherit what the parent built).  The key is the *content* — topology nodes and members,
fidelity, cable law, ground, member contact — as a canonical JSON string, never the ``id()`` of an object
that may be garbage-collected and its address reused: two equal models built separately share one solver,
and a solver never outlives the meaning of its key.  Models built here from a topology are cached the same
way (:func:`get_model`).
"""

from __future__ import annotations

import json
import threading
from typing import Sequence

from ..model import CABLE_LAWS, FIDELITIES, Model, build_model, check_option
from ..topology import Topology, icosahedron
from .faces import StaticsError, check_bc, resolve_face
from .solver import EquilibriumSolver

__all__ = ["get_solver", "get_model", "model_key", "clear_cache"]

_LOCAL = threading.local()


def _cache() -> dict:
    if not hasattr(_LOCAL, "solvers"):
        _LOCAL.models, _LOCAL.solvers = {}, {}
    return _LOCAL.__dict__


def clear_cache() -> None:
    """Forget every model and solver cached in this thread (the next call builds afresh)."""
    c = _cache()
    c["models"].clear()
    c["solvers"].clear()


def model_key(model: Model) -> str:
    """The content key of ``model``: :meth:`Model.key` as canonical JSON (equal for equal models)."""
    return json.dumps(model.key(), sort_keys=True, separators=(",", ":"), default=_plain)


def _plain(v):
    import numpy as np

    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.integer, np.floating, np.bool_)):
        return v.item()
    raise TypeError(f"model key entry of type {type(v).__name__} is not JSON-serialisable")


def _topology(topology) -> Topology:
    if topology is None:
        return icosahedron()
    if not isinstance(topology, Topology):
        raise StaticsError(f"topology = {topology!r} is not allowed: must be an el_tensegrity.topology.Topology "
                           f"(e.g. el_tensegrity.topology.prism(legs=True))")
    return topology


def get_model(topology: Topology | None = None, fidelity: str = "jointed", cable_law: str = "exact",
              ground: bool = False) -> Model:
    """The model of ``topology`` (default: the icosahedron) for statics, built once per content and thread
    (``member_contact`` follows ``ground``, as in :func:`~el_tensegrity.model.build_model`)."""
    t = _topology(topology)
    check_option("fidelity", fidelity, FIDELITIES, StaticsError)
    check_option("cable_law", cable_law, CABLE_LAWS, StaticsError)
    c = _cache()["models"]
    key = (t.key_string(), fidelity, cable_law, bool(ground))
    if key not in c:
        c[key] = build_model(t, fidelity, cable_law=cable_law, ground=bool(ground))
    return c[key]


def get_solver(fidelity: str | None = None, bc: str = "support", face: Sequence[int] | None = None,
               cable_law: str | None = None, *, model: Model | None = None,
               topology: Topology | None = None) -> EquilibriumSolver:
    """A cached solver for ``model`` or ``topology`` (default: the icosahedron) on ``face`` with ``bc``.

    * ``model``: a model you built (``build_model(topology, fidelity, ground=...)``); ``ground=True`` for
      ``bc="contact"``, ``False`` for ``"support"``.  ``fidelity`` / ``cable_law``, if given, must match it.
    * ``topology``: the model is built here (``fidelity`` default ``"jointed"``, ``cable_law`` default
      ``"exact"``, ground from ``bc``) and cached by content.
    * ``face``: 3 node indices of a hull face; ``None`` → the topology's rest face
      (:attr:`~el_tensegrity.topology.Topology.default_face`; ``(0, 2, 5)`` for the icosahedron).
    """
    check_bc(bc)
    if fidelity is not None:
        check_option("fidelity", fidelity, FIDELITIES, StaticsError)
    if cable_law is not None:
        check_option("cable_law", cable_law, CABLE_LAWS, StaticsError)
    if model is not None:
        if topology is not None:
            raise StaticsError("give model or topology, not both (a model carries its topology)")
        if not isinstance(model, Model):
            raise StaticsError(f"model = {model!r} is not allowed: must be an el_tensegrity Model (build_model)")
        for name, want, got in (("fidelity", fidelity, model.fidelity), ("cable_law", cable_law, model.cable_law)):
            if want is not None and want != got:
                raise StaticsError(f"{name} = {want!r} is not allowed with this model: it was built with "
                                   f"{name} = {got!r}")
        if (bc == "contact") != model.ground:
            raise StaticsError(f"bc = {bc!r} needs a model built with ground={bc == 'contact'} (this one has "
                               f"ground={model.ground}); build it with build_model(..., ground={bc == 'contact'})")
    else:
        model = get_model(topology, fidelity or "jointed", cable_law or "exact", ground=bc == "contact")
    face = resolve_face(model.topology, face)
    c = _cache()["solvers"]
    key = (model_key(model), bc, face)
    if key not in c:
        c[key] = EquilibriumSolver(model, face, bc)
    return c[key]
