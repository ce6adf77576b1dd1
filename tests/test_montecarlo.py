"""Monte-Carlo studies of imperfect robots (report sec. 4.2): the seeded perturbation, reproducibility,
results that do not depend on the executor (serial, process pool, Dask), incremental files and resume."""

import concurrent.futures as cf
import json
import multiprocessing as mp
import shutil

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.cli import main
from el_tensegrity.model import build_model
from el_tensegrity.scenarios.imperfect import imperfect_parameters, rest_length_offsets, run_seed
from el_tensegrity.studies.montecarlo import MonteCarloSpec, SerialExecutor, _load_finished, monte_carlo

#: A short protocol for the tests: a 0.2 s ramp, 0.05 s after the release (the physics of the full jump is
#: not what these tests check; the determinism and the plumbing are).
SPEC = MonteCarloSpec(ramp=0.2, after_release_s=0.05)
VOLATILE = ("wall_time_s", "worker_pid")


def _strip(records):
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in records]


def test_perturbation_is_seeded_bounded_and_only_touches_rest_lengths(optimal):
    m = build_model(et.icosahedron(), "jointed", ground=True)
    p0 = m.parameters(optimal)
    sl = m.layout.slice("cable_rest_length")
    a = imperfect_parameters(m, optimal, run_seed(5, 3))
    b = imperfect_parameters(m, optimal, run_seed(5, 3))
    c = imperfect_parameters(m, optimal, run_seed(5, 4))
    assert np.array_equal(a, b) and not np.array_equal(a[sl], c[sl])
    d = a - p0
    mask = np.zeros(p0.size, bool)
    mask[sl] = True
    assert np.all(d[~mask] == 0) and np.all(np.abs(d[mask]) <= 0.003) and np.abs(d[mask]).max() > 0.002
    # uniform on [-a, a]: mean and variance of many draws (a² / 3)
    x = rest_length_offsets(200_000, 11, 0.003)
    assert abs(x.mean()) < 4 * 0.003 / np.sqrt(3 * 200_000)  # 4 standard errors
    assert x.var() == pytest.approx(0.003 ** 2 / 3, rel=0.01)
    with pytest.raises(ValueError, match="amplitude_m"):
        imperfect_parameters(m, optimal, 1, amplitude_m=-1.0)
    with pytest.raises(ValueError, match="seed"):
        run_seed(-1, 0)


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc_serial")
    return monte_carlo(SPEC, 2, seed=3, executor=SerialExecutor(), progress=False, out=out, plot=False), out


def test_serial_and_process_pool_give_the_same_records(serial_run):
    res_s, _ = serial_run
    assert all(r["error"] is None for r in res_s.records), res_s.records
    assert {r["mode"] for r in res_s.records} == {"two-leg"}
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with cf.ProcessPoolExecutor(2, mp_context=ctx) as ex:
        res_p = monte_carlo(SPEC, 2, seed=3, executor=ex, progress=False)
    assert _strip(res_p.records) == _strip(res_s.records)
    # the two robots differ, so do their jumps
    a0, a1 = res_s.column("apex_rise_m")
    assert a0 != a1 and a0 > 0.005 and a1 > 0.005  # rising (the short protocol stops before the apex)


def test_incremental_files_and_resume(serial_run, tmp_path):
    res_s, out = serial_run
    files = sorted((out / "runs").glob("run_*.json"))
    assert [f.name for f in files] == ["run_000000.json", "run_000001.json"]
    summary = json.loads((out / "montecarlo.json").read_text())
    assert summary["summary"]["n_runs"] == 2 and len(summary["records"]) == 2
    # a crash after run 0: only run 1 is run again, and the result is the same
    again = tmp_path / "resume"
    shutil.copytree(out, again)
    (again / "runs" / "run_000001.json").unlink()
    res_r = monte_carlo(SPEC, 2, seed=3, executor=SerialExecutor(), progress=False, out=again, plot=False)
    assert res_r.info["n_run_now"] == 1 and res_r.info["n_reused"] == 1
    assert _strip(res_r.records) == _strip(res_s.records)
    # another seed or another spec does not reuse the files
    assert _load_finished(again, SPEC.key(), 4, 2) == {}
    assert _load_finished(again, MonteCarloSpec(ramp=0.3, after_release_s=0.05).key(), 3, 2) == {}
    assert sorted(_load_finished(again, SPEC.key(), 3, 2)) == [0, 1]


def test_summary_statistics_and_bad_input(serial_run):
    res, _ = serial_run
    s = res.summary()
    a = res.column("apex_rise_m")
    assert s["apex_rise_m"]["median"] == pytest.approx(np.median(a))
    assert s["apex_rise_m"]["p10"] == pytest.approx(np.percentile(a, 10))
    assert s["n_runs"] == 2 and s["n_errors"] == 0
    with pytest.raises(ValueError, match="n = 0"):
        monte_carlo(SPEC, 0, progress=False)
    with pytest.raises(ValueError, match="after_release_s"):
        MonteCarloSpec(after_release_s=0.0)
    assert main(["montecarlo", "0"]) == 2


@pytest.mark.slow
def test_dask_distributed_client_executor_works_unchanged(serial_run):
    distributed = pytest.importorskip("distributed", reason="the optional extra 'dask' is not installed")
    res_s, _ = serial_run
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        res_d = monte_carlo(SPEC, 2, seed=3, executor=client.get_executor(), progress=False)
    assert _strip(res_d.records) == _strip(res_s.records)
    assert len({r["worker_pid"] for r in res_d.records}) >= 1
