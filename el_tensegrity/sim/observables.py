r"""Dense-output observables of a simulation: what :func:`~el_tensegrity.sim.simulate` reports at every
output time, computed by one mapped call per group (the parameter vector broadcast, not repeated).

* Eager (every run needs them: the power balance and the jump figures): the ``energy`` terms of
  :data:`~el_tensegrity.model.ENERGY_TERMS` and their ``total`` (J), the centre of mass ``com`` (m) and its
  velocity ``com_vel`` (m/s) — one Function ``observables(x, p)`` (:func:`observables`).
* Lazy (computed on first access of the result's attribute, then kept): ``a``, ``lam`` (the ``dynamics``
  Function; needs the torques), ``joint_angles``, ``cable_length`` / ``cable_tension`` / ``cable_taut``,
  ``normal_force`` / ``depth``, ``member_distance`` / ``member_force`` (:data:`LAZY_GROUPS`).

The eager quantities share one call (compiled in compiled mode), the rest (``dynamics`` alone is 23 k
instructions per sample, ~0.25 s for a 2.5 s jump) is paid only by who reads it.  Every mapped call hands
numpy memory to CasADi without conversion (:func:`evaluate_mapped`).
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import numpy as np

from ..model import ENERGY_TERMS
from ._cache import cached

__all__ = ["observables", "OBSERVABLE_FUNCTIONS", "LAZY_GROUPS", "LazyExtras", "evaluate_mapped"]

#: group → (model Function, its inputs among "q", "v", "u", "p", and result name per output)
LAZY_GROUPS = {
    "dynamics": ("dynamics", ("q", "v", "u", "p"), ("a", "lam")),
    "joint_angles": ("joint_angles", ("q", "p"), ("joint_angles",)),
    "cables": ("cables", ("q", "v", "p"), ("cable_length", "cable_tension", "cable_taut")),
    "contact": ("contact", ("q", "v", "p"), ("normal_force", "depth")),
    "member_contact": ("member_contact", ("q", "v", "p"), ("member_distance", "member_force")),
}


#: The model Functions the eager observables are made of (compiled together in compiled mode).
OBSERVABLE_FUNCTIONS = ("energy", "com")


def observables(model, mode: str = "interpreted", progress: bool = False) -> ca.Function:
    """``observables(x, p) → (kinetic, gravity, …, total, com, com_vel)``: every energy term (J, in the
    order of :data:`~el_tensegrity.model.ENERGY_TERMS`, then ``total``), the COM (m) and its velocity (m/s);
    built once per model and mode.

    ``mode="compiled"``: from the model's ``energy`` and ``com`` compiled into their own small cached
    library (:func:`el_tensegrity.codegen.model_functions`, no derivatives: ≈ 2 s of gcc once, a few ms to
    load); 8× cheaper than the SX virtual machine over a jump's 2 501 samples (0.035 vs 0.28 s measured).
    ``"interpreted"``: the SX Functions."""
    if mode not in ("interpreted", "compiled"):
        raise ValueError(f"mode = {mode!r} is not allowed: choose 'compiled' or 'interpreted'")

    def build():
        S = ca.SX if mode == "interpreted" else ca.MX
        fns = model.functions
        if mode == "compiled":
            from ..codegen import model_functions

            fns = model_functions(model, mode="compiled", names=list(OBSERVABLE_FUNCTIONS), derivatives={},
                                  progress=progress)
        x = S.sym("x", model.nx)
        p = S.sym("p", model.layout.size)
        q, v = x[:model.nq], x[model.nq:]
        energy = fns["energy"](q, v, p)
        com, com_vel, _ = fns["com"](q, v, p)
        names = list(ENERGY_TERMS) + ["total", "com", "com_vel"]
        return ca.Function("observables", [x, p], [*energy, com, com_vel], ["x", "p"], names)

    return cached(model, ("observables", mode), build)


#: (id of the Function, n, broadcast inputs) → (the Function, its map): a few recent maps, kept (the
#: Function too, so that its id is not reused while the entry lives)
_MAPS: dict = {}
_MAPS_KEPT = 32


def _mapped(fn: ca.Function, n: int, reduce_in: tuple) -> ca.Function:
    key = (id(fn), n, reduce_in)
    hit = _MAPS.get(key)
    if hit is None or hit[0] is not fn:
        if len(_MAPS) >= _MAPS_KEPT:
            _MAPS.pop(next(iter(_MAPS)))
        hit = _MAPS[key] = (fn, fn.map(f"{fn.name()}_map{n}", "serial", n, list(reduce_in), []))
    return hit[1]


#: samples per mapped call: longer runs are evaluated block by block through one map of this size
#: (creating a map costs ≈ 8 µs per sample on this machine, 20 ms for a jump's 2 501 samples, while
#: evaluating one block through the buffer costs a few µs beyond the samples' own work)
MAP_BLOCK = 256


def evaluate_mapped(fn: ca.Function, args, n: int) -> list[np.ndarray]:
    """``fn`` mapped over ``n`` samples: ``args`` are (rows × n) arrays or single columns (broadcast: the
    same value for every sample); returns one (n × rows) array per output.

    The arrays are handed to CasADi without conversion (``Function.buffer``: the mapped Function reads and
    writes numpy memory directly, column-major (rows × n) being row-major (n × rows)).  Converting a
    108 × 2 501 array to a ``DM`` and back costs ≈ 0.1 s on this machine, more than evaluating the
    energies; a Function with a sparse input or output takes that conversion path.  More than
    ``MAP_BLOCK`` samples go through one map of that size, block by block (the last block padded with
    copies of the last sample): every sample is evaluated by the same code on the same inputs, so the
    result is the same as one map over all ``n``, bit for bit."""
    args = [np.asarray(a, float) for a in args]
    args = [a[:, None] if a.ndim == 1 else a for a in args]
    reduce_in = tuple(i for i, a in enumerate(args) if a.shape[1] == 1 and n != 1)
    dense = all(fn.sparsity_in(i).is_dense() for i in range(fn.n_in())) and \
        all(fn.sparsity_out(i).is_dense() for i in range(fn.n_out()))
    shapes_ok = len(args) == fn.n_in() and all(
        a.shape == (fn.size1_in(i), 1 if i in reduce_in else n) for i, a in enumerate(args))
    if not (dense and shapes_ok):
        out = fn.map(n)(*args)
        out = out if isinstance(out, (tuple, list)) else (out,)
        return [np.asarray(o.full()).T for o in out]
    if n == 0:
        return [np.empty((0, fn.numel_out(i))) for i in range(fn.n_out())]
    B = n if n <= MAP_BLOCK else MAP_BLOCK
    n_pad = -(-n // B) * B
    F = _mapped(fn, B, reduce_in)
    buf, run = F.buffer()
    ins = []  # (n_pad × rows) row-major = (rows × n_pad) column-major; broadcast inputs as they are
    for i, a in enumerate(args):
        a = np.ascontiguousarray(a.T)
        if i not in reduce_in and n_pad > n:
            a = np.vstack([a, np.repeat(a[-1:], n_pad - n, axis=0)])
        ins.append(a)
    outs = [np.empty((n_pad, fn.numel_out(i))) for i in range(fn.n_out())]
    for b in range(0, n_pad, B):
        for i, a in enumerate(ins):
            buf.set_arg(i, memoryview(a if i in reduce_in else a[b:b + B]))
        for i, o in enumerate(outs):
            buf.set_res(i, memoryview(o[b:b + B]))
        run()
    return [o[:n] for o in outs]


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
