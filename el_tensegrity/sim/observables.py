r"""Dense-output observables of a simulation: what :func:`~el_tensegrity.sim.simulate` reports at every
output time, computed by one mapped call per group (the parameter vector broadcast, not repeated).

* Eager (every run needs them: the power balance and the jump figures): the ``energy`` terms of
  :data:`~el_tensegrity.model.ENERGY_TERMS` and their ``total`` (J), the centre of mass ``com`` (m) and its
  velocity ``com_vel`` (m/s) — one Function ``observables(x, p)`` (:func:`observables`).
* Lazy (computed on first access of the result's attribute, then kept): ``a``, ``lam`` (the ``dynamics``
  Function; needs the torques), ``joint_angles``, ``cable_length`` / ``cable_tension`` / ``cable_taut``,
  ``normal_force`` / ``depth``, ``member_distance`` / ``member_force`` (:data:`LAZY_GROUPS`).

A mapped call of a CasADi Function over N samples costs a fixed ~30 ms of conversion and set-up besides
the evaluation, so the eager quantities share one call, and the rest (``dynamics`` alone is 23 k
instructions per sample, ~0.25 s for a 2.5 s jump) is paid only by who reads it.
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import numpy as np

from ..model import ENERGY_TERMS
from ._cache import cached

__all__ = ["observables", "LAZY_GROUPS", "LazyExtras", "evaluate_mapped"]

#: group → (model Function, its inputs among "q", "v", "u", "p", and result name per output)
LAZY_GROUPS = {
    "dynamics": ("dynamics", ("q", "v", "u", "p"), ("a", "lam")),
    "joint_angles": ("joint_angles", ("q", "p"), ("joint_angles",)),
    "cables": ("cables", ("q", "v", "p"), ("cable_length", "cable_tension", "cable_taut")),
    "contact": ("contact", ("q", "v", "p"), ("normal_force", "depth")),
    "member_contact": ("member_contact", ("q", "v", "p"), ("member_distance", "member_force")),
}


def observables(model) -> ca.Function:
    """``observables(x, p) → (kinetic, gravity, …, total, com, com_vel)``: every energy term (J, in the
    order of :data:`~el_tensegrity.model.ENERGY_TERMS`, then ``total``), the COM (m) and its velocity (m/s);
    built once per model."""
    def build():
        x = ca.SX.sym("x", model.nx)
        p = ca.SX.sym("p", model.layout.size)
        q, v = x[:model.nq], x[model.nq:]
        energy = model.functions["energy"](q, v, p)
        com, com_vel, _ = model.functions["com"](q, v, p)
        names = list(ENERGY_TERMS) + ["total", "com", "com_vel"]
        return ca.Function("observables", [x, p], [*energy, com, com_vel], ["x", "p"], names)

    return cached(model, ("observables",), build)


def evaluate_mapped(fn: ca.Function, args, n: int) -> list[np.ndarray]:
    """``fn`` mapped over ``n`` samples: ``args`` are (rows × n) arrays or single columns (broadcast);
    returns one (n × rows) array per output."""
    out = fn.map(n)(*args)
    out = out if isinstance(out, (tuple, list)) else (out,)
    return [np.asarray(o.full()).T for o in out]


class LazyExtras(Mapping):
    """The dense outputs besides states and energies: a mapping whose groups (:data:`LAZY_GROUPS`) are
    evaluated on first access.  ``values`` holds what is already known (computed groups and plain arrays)."""

    def __init__(self, model, p, Q, V, U, values: dict | None = None):
        self._model, self._pv, self._Q, self._V, self._U = model, p, Q, V, U
        self.values = dict(values or {})
        self._where = {name: g for g, (_, _, outs) in LAZY_GROUPS.items() for name in outs}

    def __getitem__(self, name):
        if name not in self.values:
            group = self._where.get(name)
            if group is None:
                raise KeyError(name)
            fname, ins, outs = LAZY_GROUPS[group]
            data = {"q": self._Q, "v": self._V, "u": self._U, "p": self._pv[:, None]}
            vals = evaluate_mapped(self._model.functions[fname], [data[i] for i in ins], self._Q.shape[1])
            self.values.update(zip(outs, vals))
        return self.values[name]

    def __iter__(self):
        return iter(list(self.values) + [n for n in self._where if n not in self.values])

    def __len__(self):
        return len(set(self.values) | set(self._where))
