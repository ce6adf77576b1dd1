r"""Monte-Carlo studies of imperfect robots (report sec. 4.2): N jumps, each robot with its own seeded cable
rest-length errors, run in parallel through any ``concurrent.futures.Executor``.

Run ``i`` of a study with seed ``s``:

1. the robot: every cable rest length of ``spec.base`` plus an independent uniform offset in
   ``±spec.amplitude_m`` (default ±0.3 cm, the report's), drawn from ``SeedSequence(s, spawn_key=(i,))``
   (:func:`~el_tensegrity.scenarios.imperfect.imperfect_parameters`) — so run ``i`` is the same robot
   whichever worker runs it, in whichever order;
2. its rest state on ``spec.face`` (:func:`~el_tensegrity.scenarios.rest_state`, a settle of that robot);
3. one jump of the decision-and-actuation controller (:func:`~el_tensegrity.scenarios.multijump.multi_jump`
   with ``jumps=1``: it checks the robot is static, reads the face — normally the open start face, so the
   2-legged jump — ramps, releases), then the run goes on until the robot is at rest again or
   ``spec.after_release_s`` after the release;
4. the record: the start face and mode, and the jump's figures of
   :func:`~el_tensegrity.scenarios.multijump.jump_figures` — the one-flight metrics of ``el-tensegrity jump``
   (:func:`~el_tensegrity.scenarios.metrics.jump_metrics`): apex rise, clearance, flight time, horizontal COM
   distance at the apex and at the landing and its heading, stored energy and efficiency — the distance
   and heading to the rest point, the face it came to rest on and whether it is open (it can jump again),
   the power balance, the wall time, the worker's process id.

Results are deterministic functions of ``(spec, seed, i)``: a serial run, a process pool and a Dask cluster
give the same records (tested).  Any executor works: the default local 2-process pool, a
``ThreadPoolExecutor``, :class:`SerialExecutor`, or a Dask ``distributed.Client(...).get_executor()`` (the
optional extra ``pip install 'el_tensegrity[dask]'``) — that is how ten thousand jumps run on a cluster.
The executor is used as given and never shut down.

**Incremental, atomic output** (``out=DIR``): each finished run is written at once to
``DIR/runs/run_NNNNNN.json`` (atomically, :mod:`el_tensegrity.io`), so a crash loses nothing that
finished; started again with the same ``out``, spec and seed, the study reads those files and runs only the
missing indices.  ``DIR/montecarlo.json`` (spec, summary, every record), ``DIR/montecarlo.csv`` and
``DIR/montecarlo.png`` (distributions) are written at the end.

**Summary statistics** (:meth:`MonteCarloResult.summary`): median and 10th/90th percentiles (and mean,
standard deviation, min, max) of the apex rise and of the distance, the fraction of runs that came to rest
on an open face, counts of runs at rest, not at rest and failed.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..control.decision import StaticThresholds
from ..io import atomic_path, jsonable, write_json_atomic
from ..model import FIDELITIES, check_option
from ..params import Params, preset
from ..scenarios.imperfect import REPORT_AMPLITUDE_M, imperfect_parameters, run_seed
from ..scenarios.jumps import rest_state
from ..scenarios.multijump import multi_jump
from ..topology import DEFAULT_FACE
from .dynamic import ground_model
from .executor import SerialExecutor, default_executor as _default_executor, run_tasks

__all__ = ["MonteCarloSpec", "MonteCarloResult", "monte_carlo", "run_one", "SerialExecutor", "SUMMARY_KEYS"]

#: Record fields summarised by median and percentiles.
SUMMARY_KEYS = ("apex_rise_m", "distance_m", "distance_landing_m", "flight_time_s", "clearance_m")


@dataclass(frozen=True)
class MonteCarloSpec:
    """What every run of a study does (picklable; see the module docstring).

    ``base``: the nominal robot (default the optimal preset); ``fidelity``; ``face``: the start face;
    ``torque`` (N·m, default ``base.motor_torque_Nm``), ``ramp``, ``hold``, ``release_delay`` (s): the
    controller's jump; ``amplitude_m``: the rest-length error bound; ``after_release_s``: the longest time
    simulated after the release waiting for rest; ``rtol``, ``atol``: IDAS tolerances; ``thresholds``: the
    controller's static detection."""

    base: Params | None = None
    fidelity: str = "jointed"
    face: tuple = DEFAULT_FACE
    torque: float | None = None
    ramp: float = 0.5
    hold: float = 0.0
    release_delay: float = 0.0
    amplitude_m: float = REPORT_AMPLITUDE_M
    after_release_s: float = 6.0
    rtol: float = 1e-6
    atol: float = 1e-9
    thresholds: StaticThresholds = field(default_factory=StaticThresholds)

    def __post_init__(self):
        check_option("fidelity", self.fidelity, FIDELITIES)
        if self.base is not None and not isinstance(self.base, Params):
            raise TypeError(f"base must be a Params, got {type(self.base).__name__}")
        for nm in ("ramp", "hold", "amplitude_m", "after_release_s", "rtol", "atol"):
            v = getattr(self, nm)
            strict = nm in ("after_release_s", "rtol", "atol")
            if not (isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 if strict else v >= 0)):
                raise ValueError(f"{nm} = {v!r} is not allowed: must be a finite number {'>' if strict else '>='} 0")
        if not math.isfinite(self.release_delay):
            raise ValueError(f"release_delay = {self.release_delay!r} is not allowed: must be finite (s)")
        object.__setattr__(self, "face", tuple(int(i) for i in self.face))

    def base_params(self) -> Params:
        return self.base if self.base is not None else preset("optimal")

    def jump_torque(self) -> float:
        return float(self.base_params().motor_torque_Nm if self.torque is None else self.torque)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["base"] = self.base_params().to_dict()
        d["torque"] = self.jump_torque()
        return jsonable(d)

    def key(self) -> str:
        """Content hash of the spec (what a run file must match to be reused)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def run_one(spec: MonteCarloSpec, seed: int, index: int) -> dict:
    """Run ``index`` of the study (module docstring).  Never raises: a failure is recorded in ``error``."""
    t0 = time.perf_counter()
    rec = {"index": int(index), "seed": int(seed)}
    try:
        model = ground_model(spec.fidelity)
        p = imperfect_parameters(model, spec.base_params(), run_seed(seed, index), spec.amplitude_m)
        p0 = model.parameters(spec.base_params())
        sl = model.layout.slice("cable_rest_length")
        rec["rest_length_offset_max_m"] = float(np.abs(p[sl] - p0[sl]).max())
        x0 = rest_state(model, p, spec.face)
        duration = spec.thresholds.dwell_s + spec.ramp + spec.hold + abs(spec.release_delay) + spec.after_release_s
        run = multi_jump(model, p, jumps=1, duration=duration, x0=x0, face=spec.face, torque=spec.jump_torque(),
                         ramp=spec.ramp, hold=spec.hold, release_delay=spec.release_delay,
                         thresholds=spec.thresholds, rtol=spec.rtol, atol=spec.atol, progress=False)
        if not run.jumps:
            raise RuntimeError(f"the robot was not at rest on face {spec.face} within {spec.thresholds.dwell_s} s "
                               f"of its settled state: no jump")
        j = run.jumps[0]
        fin = run.final
        rec.update({
            "start_face": j["face"], "start_face_kind": j["face_kind"], "mode": j["mode"], "legs": j["legs"],
            "took_off": j["took_off"], "apex_rise_m": j["apex_rise_m"], "clearance_m": j["clearance_m"],
            "flight_time_s": j["flight_time_s"], "distance_landing_m": j["distance_landing_m"],
            "distance_apex_m": j["distance_apex_m"], "distance_m": j["distance_m"], "heading_deg": j["heading_deg"],
            "rest_heading_deg": j["rest_heading_deg"], "stored_energy_J": j.get("stored_energy_J"),
            "efficiency": j.get("efficiency"), "at_rest": fin["at_rest"],
            "rest_face": fin["face"], "rest_face_kind": fin["face_kind"],
            "can_jump_again": bool(fin["at_rest"] and fin["face_kind"] == "open"),
            "rest_after_release_s": j["rest_after_release_s"] if fin["at_rest"] else None,
            "power_balance_relative": run.power_balance_relative, "n_steps": run.stats["n_steps"],
            "error": None})
    except Exception as exc:  # noqa: BLE001 - recorded per run, the study goes on
        rec["error"] = f"{type(exc).__name__}: {exc}"
    rec["wall_time_s"] = time.perf_counter() - t0
    rec["worker_pid"] = os.getpid()
    return rec


def _stats(vals: np.ndarray) -> dict:
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return {"n": 0}
    p10, p50, p90 = np.percentile(vals, [10, 50, 90])
    return {"n": int(vals.size), "median": float(p50), "p10": float(p10), "p90": float(p90),
            "mean": float(vals.mean()), "std": float(vals.std(ddof=1)) if vals.size > 1 else 0.0,
            "min": float(vals.min()), "max": float(vals.max())}


@dataclass
class MonteCarloResult:
    """Records of a study in index order, with the spec and the seed."""

    records: list
    spec_dict: dict
    seed: int
    info: dict = field(default_factory=dict)

    def column(self, key: str) -> np.ndarray:
        """Values of ``key`` per run (float; NaN where missing, None or failed)."""
        out = np.full(len(self.records), np.nan)
        for i, r in enumerate(self.records):
            v = r.get(key)
            if isinstance(v, (bool, np.bool_)):
                v = float(v)
            if isinstance(v, (int, float, np.integer, np.floating)):
                out[i] = float(v)
        return out

    def summary(self) -> dict:
        ok = [r for r in self.records if not r.get("error")]
        n_ok = len(ok)
        at_rest = [r for r in ok if r.get("at_rest")]
        n_open = sum(1 for r in at_rest if r.get("rest_face_kind") == "open")
        return jsonable({
            "n_runs": len(self.records), "n_errors": len(self.records) - n_ok, "n_at_rest": len(at_rest),
            "n_not_at_rest": n_ok - len(at_rest), "n_open_face": n_open,
            "open_face_fraction": n_open / n_ok if n_ok else math.nan,
            "took_off_fraction": sum(1 for r in ok if r.get("took_off")) / n_ok if n_ok else math.nan,
            **{k: _stats(self.column(k)) for k in SUMMARY_KEYS}})

    def to_dict(self) -> dict:
        return jsonable({"spec": self.spec_dict, "seed": self.seed, "summary": self.summary(), "info": self.info,
                         "records": self.records})

    def to_csv(self, path) -> Path:
        keys = []
        for r in self.records:
            keys += [k for k in r if k not in keys]
        with atomic_path(path) as tmp:
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(keys)
                for r in self.records:
                    w.writerow(["" if r.get(k) is None else r.get(k) for k in keys])
        return Path(path)

    def plot(self, path) -> Path:
        # Deferred, call-time use of the plotting layer: importing this module never imports matplotlib.
        import el_tensegrity.plotting_runs as plotting_runs

        return plotting_runs.plot_montecarlo(self, path)

    def save(self, out_dir, stem: str = "montecarlo", *, plot: bool = True) -> dict:
        out = Path(out_dir)
        files = {"json": str(out / f"{stem}.json"), "csv": str(self.to_csv(out / f"{stem}.csv"))}
        write_json_atomic(files["json"], self.to_dict())
        if plot:
            files["png"] = str(self.plot(out / f"{stem}.png"))
        return files


def _run_path(out: Path, index: int) -> Path:
    return out / "runs" / f"run_{index:06d}.json"


def _load_finished(out: Path, key: str, seed: int, n: int) -> dict:
    done = {}
    for i in range(n):
        f = _run_path(out, i)
        if not f.exists():
            continue
        try:
            d = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # unreadable: run it again
        if d.get("spec_key") == key and d.get("seed") == seed and d.get("index") == i:
            done[i] = d
    return done


def monte_carlo(spec: MonteCarloSpec | None = None, n: int = 100, *, seed: int = 0, executor=None,
                max_workers: int = 2, progress: bool = True, out=None, plot: bool = True) -> MonteCarloResult:
    """Run ``n`` imperfect-robot jumps (module docstring) and return the :class:`MonteCarloResult`.

    ``executor``: any ``concurrent.futures.Executor`` (used as given, not shut down); default a local
    ``ProcessPoolExecutor`` with ``max_workers`` workers.  ``out``: directory for the incremental run files
    and the final JSON/CSV/PNG; runs already there (same spec and seed) are reused."""
    spec = MonteCarloSpec() if spec is None else spec
    if not isinstance(spec, MonteCarloSpec):
        raise TypeError(f"spec must be a MonteCarloSpec, got {type(spec).__name__}")
    for nm, v, lo in (("n", n, 1), ("seed", seed, 0), ("max_workers", max_workers, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{nm} = {v!r} is not allowed: must be an integer >= {lo}")
    key = spec.key()
    outp = None if out is None else Path(out)
    records: list = [None] * n
    if outp is not None:
        for i, d in _load_finished(outp, key, seed, n).items():
            records[i] = {k: v for k, v in d.items() if k != "spec_key"}
    todo = [i for i in range(n) if records[i] is None]
    own = executor is None and todo
    if own:
        ground_model(spec.fidelity)  # forked workers inherit the built model (and its loaded library)
        executor = _default_executor(max_workers)
    t0 = time.perf_counter()

    def keep(i, rec):
        records[i] = rec
        if outp is not None:
            write_json_atomic(_run_path(outp, i), {**rec, "spec_key": key})

    try:
        run_tasks(executor, {i: (run_one, spec, seed, i) for i in todo}, label="monte-carlo", unit="jumps",
                  progress=progress, total=n, already_done=n - len(todo), on_record=keep,
                  error_record=lambda i, exc: {"index": i, "seed": seed, "error": f"{type(exc).__name__}: {exc}"})
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    n_err = sum(1 for r in records if r is not None and r.get("error"))
    wall = time.perf_counter() - t0
    info = {"wall_time_s": wall, "n_run_now": len(todo), "n_reused": n - len(todo), "n_errors": n_err,
            "executor": type(executor).__name__ if executor is not None else None,
            "max_workers": max_workers if own else None, "spec_key": key,
            "jumps_per_minute": 60.0 * len(todo) / wall if todo and wall > 0 else None}
    res = MonteCarloResult(records, spec.to_dict(), int(seed), info)
    if outp is not None:
        res.info["files"] = res.save(outp, plot=plot)
    return res
