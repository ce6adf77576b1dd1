"""Parameter sweeps: one facility for every 1-D or 2-D study (report chapter 2 figures), run in parallel.

``sweep(fn_or_spec, {"joint_stiffness_Nm_per_rad": values}, executor=None)`` evaluates ``fn(params)`` at
every grid point (``params = base.replace(field=value, ...)``) and returns a :class:`SweepResult`.

* ``fn_or_spec``: a :class:`FormFindSpec` (relaxed + compressed form finding, records
  :meth:`FormFindResult.summary`) or any picklable callable ``Params -> dict`` of scalars (or returning an
  object with ``summary()``).
* ``grid``: 1 or 2 :class:`~el_tensegrity.params.Params` field names → values.  Every point's Params is
  validated *before* any work starts, so a bad value fails at once with the field, value and range.
* ``executor``: anything with the :class:`concurrent.futures.Executor` interface (``submit`` returning
  futures) — e.g. a ``ThreadPoolExecutor``, a Dask ``distributed.Client.get_executor()`` or an MPI pool —
  is used as given and not shut down.  Default: a local ``ProcessPoolExecutor`` with ``max_workers=2``.
  Each worker process builds the model and its solvers once (:func:`~el_tensegrity.statics.get_solver` caches per
  process, by the model's content) and reuses them for all its points.
* A point that raises is recorded with its ``error`` message; the sweep goes on.  Inside a
  :func:`el_tensegrity.sim.limits.run_limits` block with a wall-clock limit, the points not finished at the
  deadline are cancelled and recorded with status ``"not run"`` (``info["n_not_run"]``).  Progress (points done,
  rate, ETA, errors) is shown on stderr by :func:`el_tensegrity.progress.progress_bar`.
* :meth:`SweepResult.save` writes CSV, JSON and PNG plots atomically; the figure is drawn by
  :func:`el_tensegrity.plotting.plot_sweep` (this module never imports matplotlib).
* A :class:`FormFindSpec` runs on any topology (``FormFindSpec(topology=prism(legs=True))``); its records
  carry ``valid`` (False for collapsed / failed points, whose ``U_J``, ``h_estimate_m`` are None).
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..io import atomic_path, jsonable as _jsonable
from ..model import FIDELITIES, check_option
from ..params import FIELD_RULES, ParameterError, Params, preset
from ..sim.limits import current_limits
from ..statics import StaticsError, check_bc, formfind, get_solver, resolve_face
from ..topology import Topology, icosahedron
from .executor import default_executor, run_tasks

__all__ = ["FormFindSpec", "SweepResult", "sweep", "parse_values", "DEFAULT_METRICS", "MAX_AXIS_VALUES",
           "MAX_POINTS"]

#: Metrics plotted by default for a form-finding sweep (report figs 2.7–2.14).
DEFAULT_METRICS = ("alpha_jump_relaxed_deg", "alpha_jump_compressed_deg", "theta_deg",
                   "joint_clearance_relaxed_m", "joint_clearance_compressed_m", "U_J", "h_estimate_m")


@dataclass(frozen=True)
class FormFindSpec:
    """Picklable description of a form-finding evaluation: ``spec(params) -> summary dict``.

    ``topology``: the structure (default: the icosahedron); ``face``: its rest face (default: the
    topology's :attr:`~el_tensegrity.topology.Topology.default_face`); ``torque``: N·m on the jumping pair
    (or one per leg; None = ``params.motor_torque_Nm``).
    """

    base: Params | None = None
    fidelity: str = "jointed"
    bc: str = "support"
    face: tuple | None = None
    torque: float | tuple | None = None
    topology: Topology | None = None

    def __post_init__(self):
        check_option("fidelity", self.fidelity, FIDELITIES, StaticsError)
        check_bc(self.bc)
        if self.topology is not None and not isinstance(self.topology, Topology):
            raise StaticsError(f"topology = {self.topology!r} is not allowed: must be an "
                               f"el_tensegrity.topology.Topology")
        if self.face is not None:  # checked against the structure now, before any work is submitted
            object.__setattr__(self, "face", resolve_face(self.topology or icosahedron(), self.face))
        if self.torque is not None and not isinstance(self.torque, (int, float)):
            object.__setattr__(self, "torque", tuple(float(t) for t in self.torque))

    def base_params(self) -> Params:
        return self.base if self.base is not None else preset("optimal")

    def check_torque(self, params: Params, where: dict | None = None) -> None:
        """Refuse a torque beyond ``params.motor_torque_limit_Nm`` (before any work is submitted)."""
        if self.torque is None:
            return
        t = np.abs(np.atleast_1d(np.asarray(self.torque, float)))
        if not np.all(np.isfinite(t)):
            raise ParameterError(f"torque = {self.torque!r} is not allowed: must be finite (N·m)", field="torque")
        lim = params.motor_torque_limit_Nm
        if float(t.max()) > lim:
            at = f" at sweep point {where}" if where else ""
            raise ParameterError(f"torque = {self.torque!r} N·m is not allowed{at}: |torque| must be <= "
                                 f"motor_torque_limit_Nm = {lim!r} N·m", field="torque")

    def warm(self) -> None:
        """Build the cached solver in this process (forked workers inherit it)."""
        get_solver(self.fidelity, self.bc, self.face, topology=self.topology)

    def __call__(self, params: Params) -> dict:
        return formfind(params, self.torque, fidelity=self.fidelity, bc=self.bc, face=self.face,
                        topology=self.topology).summary()

    def __repr__(self) -> str:
        t = "icosahedron" if self.topology is None else self.topology.name
        return (f"FormFindSpec(topology={t!r}, fidelity={self.fidelity!r}, bc={self.bc!r}, face={self.face!r}, "
                f"torque={self.torque!r})")


#: Largest number of values on one axis and of points in a sweep (a typo such as 0:1:1000000 is refused
#: instead of filling the memory).
MAX_AXIS_VALUES = 10_000
MAX_POINTS = 1_000_000


def parse_values(text: str, option: str = "values") -> np.ndarray:
    """``"a:b:n"`` → ``linspace(a, b, n)``; ``"v1,v2,..."`` → those values.  Every item must be a finite
    number (an empty item, as in ``30,,40``, is refused, not dropped); at most :data:`MAX_AXIS_VALUES`."""
    s = str(text).strip()
    usage = "use 'start:stop:n' (n >= 1 points) or a comma-separated list of finite numbers"

    def bad(why: str) -> ParameterError:
        return ParameterError(f"{option} = {text!r} is not allowed: {why}; {usage}")

    def num(item: str, what: str) -> float:
        try:
            v = float(item)
        except ValueError:
            raise bad(f"{what} {item.strip()!r} is not a number") from None
        if not np.isfinite(v):
            raise bad(f"{what} {item.strip()!r} is not finite")
        return v

    if not s:
        raise bad("it is empty")
    if ":" in s:
        parts = s.split(":")
        if len(parts) != 3:
            raise bad("a range has exactly three parts")
        a, b = num(parts[0], "start"), num(parts[1], "stop")
        try:
            n = int(parts[2])
        except ValueError:
            raise bad(f"n {parts[2].strip()!r} is not an integer") from None
        if not 1 <= n <= MAX_AXIS_VALUES:
            raise bad(f"n = {n} must be in [1, {MAX_AXIS_VALUES}]")
        return np.linspace(a, b, n)
    items = s.split(",")
    for k, item in enumerate(items):
        if not item.strip():
            raise bad(f"item {k + 1} is empty")
    if len(items) > MAX_AXIS_VALUES:
        raise bad(f"{len(items)} values, at most {MAX_AXIS_VALUES}")
    return np.array([num(v, f"item {k + 1}") for k, v in enumerate(items)])


def _check_grid(grid: Mapping[str, Sequence[float]]) -> tuple[list[str], list[np.ndarray]]:
    if not isinstance(grid, Mapping) or not 1 <= len(grid) <= 2:
        raise ParameterError(f"grid = {grid!r} is not allowed: give a mapping of 1 or 2 Params field names to values")
    names, values = [], []
    for nm, vals in grid.items():
        if nm not in FIELD_RULES:
            raise ParameterError(f"sweep parameter {nm!r} is not a Params field; allowed: {', '.join(FIELD_RULES)}",
                                 field=str(nm))
        if isinstance(vals, str):
            vals = [vals]
        try:
            v = np.atleast_1d(np.asarray(vals, dtype=float))
        except (TypeError, ValueError):
            v = np.atleast_1d(np.asarray(list(vals), dtype=object))  # e.g. attached_mass_placement
        if v.ndim != 1 or v.size == 0:
            raise ParameterError(f"values of {nm!r} must be a non-empty 1-D sequence", field=nm)
        names.append(nm)
        values.append(v)
    return names, values


def _value(v):
    return float(v) if isinstance(v, (int, float, np.integer, np.floating)) else v


def _evaluate_point(fn, params: Params) -> dict:
    """Worker: evaluate one point; never raises (errors are recorded)."""
    t0 = time.perf_counter()
    try:
        out = fn(params)
        if hasattr(out, "summary"):
            out = out.summary()
        if not isinstance(out, Mapping):
            raise TypeError(f"sweep function returned {type(out).__name__}, expected a dict of scalars")
        rec = dict(out)
        rec["error"] = None
    except Exception as exc:  # noqa: BLE001 - recorded per point
        rec = {"error": f"{type(exc).__name__}: {exc}"}
    rec["wall_time_s"] = time.perf_counter() - t0
    rec["worker_pid"] = os.getpid()
    return rec


def _atomic_write(path: Path, write: Callable[[Any], None]) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as fh:
            write(fh)


@dataclass
class SweepResult:
    """Records of a sweep, in grid order (C order: the last parameter varies fastest)."""

    names: list
    values: list
    records: list
    base: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple:
        return tuple(len(v) for v in self.values)

    def keys(self) -> list[str]:
        out = []
        for r in self.records:
            for k in r:
                if k not in out:
                    out.append(k)
        return out

    def column(self, key: str, *, only_status: Sequence[str] | None = None) -> np.ndarray:
        """Values of ``key`` (float array; NaN where missing, None or failed).  With ``only_status``, points
        whose ``status`` is not in it are NaN too."""
        out = np.full(len(self.records), np.nan)
        for i, r in enumerate(self.records):
            v = r.get(key)
            if only_status is not None and r.get("status") not in only_status:
                continue
            if isinstance(v, (bool, np.bool_)):
                v = float(v)
            if isinstance(v, (int, float, np.floating, np.integer)) and v is not None:
                out[i] = float(v)
        return out

    def table(self, key: str, **kw) -> np.ndarray:
        """``column`` reshaped to the grid (2-D for a 2-parameter sweep)."""
        return self.column(key, **kw).reshape(self.shape)

    def statuses(self) -> list:
        return [r.get("status", "error" if r.get("error") else None) for r in self.records]

    @property
    def n_errors(self) -> int:
        return sum(1 for r in self.records if r.get("error"))

    # ------------------------------------------------------------------------------------------ output
    def to_csv(self, path) -> Path:
        keys = self.keys()

        def write(fh):
            w = csv.writer(fh)
            w.writerow(keys)
            for r in self.records:
                w.writerow(["" if r.get(k) is None else r.get(k) for k in keys])

        _atomic_write(Path(path), write)
        return Path(path)

    def to_dict(self) -> dict:
        return _jsonable({"names": self.names, "values": [list(v) for v in self.values], "shape": list(self.shape),
                          "records": self.records, "base_params": self.base, "info": self.info})

    def to_json(self, path) -> Path:
        data = self.to_dict()
        _atomic_write(Path(path), lambda fh: (json.dump(data, fh, indent=1, sort_keys=False), fh.write("\n")))
        return Path(path)

    def plot(self, path, metrics: Sequence[str] | None = None, title: str | None = None) -> Path:
        """PNG of ``metrics`` against the (first) swept parameter (:func:`el_tensegrity.plotting.plot_sweep`)."""
        # Deferred, call-time use of the plotting layer: importing this module never imports matplotlib.
        import el_tensegrity.plotting as plotting

        return plotting.plot_sweep(self, path, metrics or DEFAULT_METRICS, title)

    def plottable(self, metrics: Sequence[str] | None = None) -> list[str]:
        """The ``metrics`` (default :data:`DEFAULT_METRICS`) that have a finite value at a converged point
        (or at any point for records without a ``status``): what a figure can show."""
        keys = self.keys()
        want = [k for k in (metrics or DEFAULT_METRICS) if k in keys]
        if not want and metrics is None:  # a user function's records: its numeric columns
            want = [k for k in keys if k not in self.names and k not in ("error", "wall_time_s", "worker_pid")]
        conv = ["converged"] if any("status" in r for r in self.records) else None
        return [k for k in want if np.any(np.isfinite(self.column(k, only_status=conv)))]

    def save(self, out_dir, stem: str = "sweep", metrics: Sequence[str] | None = None) -> dict:
        """Write ``<stem>.csv``, ``<stem>.json`` and — when a metric has a value at a converged point —
        ``<stem>.png`` into ``out_dir`` (atomically)."""
        out = Path(out_dir)
        files = {"csv": str(self.to_csv(out / f"{stem}.csv")), "json": str(self.to_json(out / f"{stem}.json"))}
        drawn = self.plottable(metrics)
        if drawn:
            files["png"] = str(self.plot(out / f"{stem}.png", drawn if metrics else metrics))
        return files


_default_executor = default_executor  # the name other modules imported before executor.py


def sweep(fn_or_spec, grid: Mapping[str, Sequence[float]], *, base: Params | None = None, executor=None,
          max_workers: int = 2, progress: bool = True, out: str | os.PathLike | None = None,
          stem: str = "sweep", label: str = "sweep") -> SweepResult:
    """Evaluate ``fn_or_spec`` over a 1-D or 2-D grid of Params fields (see the module docstring)."""
    fn = fn_or_spec
    if not callable(fn):
        raise TypeError(f"fn_or_spec must be a FormFindSpec or a callable Params -> dict, got {type(fn).__name__}")
    if base is None:
        base = fn.base_params() if isinstance(fn, FormFindSpec) else preset("optimal")
    if not isinstance(base, Params):
        raise TypeError(f"base must be Params, got {type(base).__name__}")
    if isinstance(max_workers, bool) or not isinstance(max_workers, int) or max_workers < 1:
        raise ParameterError(f"max_workers = {max_workers!r} is not allowed: must be an integer >= 1")
    names, values = _check_grid(grid)
    n_points = int(np.prod([len(v) for v in values]))
    if n_points > MAX_POINTS:
        raise ParameterError(f"grid of {n_points} points is not allowed: at most {MAX_POINTS}")
    mesh = np.meshgrid(*values, indexing="ij")
    points = [tuple(m.flat[i] for m in mesh) for i in range(mesh[0].size)]
    params = []
    for pt in points:  # validate every point before any work starts
        ch = {nm: _value(v) for nm, v in zip(names, pt)}
        try:
            params.append(base.replace(**ch))
        except ParameterError as exc:
            raise ParameterError(f"sweep point {ch}: {exc}", field=exc.field) from None
        if isinstance(fn, FormFindSpec):
            fn.check_torque(params[-1], ch)
    own = executor is None
    if own:
        if isinstance(fn, FormFindSpec):
            fn.warm()  # forked workers inherit the built solver
        executor = _default_executor(max_workers)
    t0 = time.perf_counter()
    limits = current_limits()
    timeout = None if limits.deadline is None else max(limits.remaining_s(), 0.0)
    timed_out = False
    try:
        done, n_err, timed_out = run_tasks(executor, {i: (_evaluate_point, fn, p) for i, p in enumerate(params)},
                                           label=label, unit="points", progress=progress, timeout=timeout)
    finally:
        if own:  # at the deadline, points still running in a worker finish in the background (one solve)
            executor.shutdown(wait=not timed_out, cancel_futures=True)
    records: list = [None] * len(points)
    for i, rec in done.items():
        records[i] = {**{nm: _value(v) for nm, v in zip(names, points[i])}, **rec}
    n_not_run = 0
    for i, r in enumerate(records):
        if r is None:
            n_not_run += 1
            records[i] = {**{nm: _value(v) for nm, v in zip(names, points[i])}, "status": "not run",
                          "not_run": f"wall-clock limit max_wall_s = {limits.max_wall_s:g} s reached", "error": None}
    info = {"wall_time_s": time.perf_counter() - t0, "n_points": len(points), "n_errors": n_err,
            "n_not_run": n_not_run, "executor": type(executor).__name__,
            "max_workers": max_workers if own else None, "function": repr(fn)}
    res = SweepResult(names, [np.asarray(v) for v in values], records, base.to_dict(), info)
    if out is not None:
        res.info["files"] = res.save(out, stem)
    return res
