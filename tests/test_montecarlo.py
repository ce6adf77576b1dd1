"""Monte-Carlo studies of imperfect robots (report sec. 4.2): the seeded perturbation, reproducibility,
results that do not depend on the executor (serial, process pool, Dask), incremental files and resume."""

import concurrent.futures as cf
import json
import multiprocessing as mp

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
def incremental(tmp_path_factory):
    """Run 0 of a study into a folder, then the 2-run study into the same folder (run 0 is reused)."""
    out = tmp_path_factory.mktemp("mc")
    first = monte_carlo(SPEC, 1, seed=3, executor=SerialExecutor(), progress=False, out=out, plot=False)
    both = monte_carlo(SPEC, 2, seed=3, executor=SerialExecutor(), progress=False, out=out, plot=False)
    return first, both, out


def test_incremental_files_and_resume(incremental):
    first, both, out = incremental
    assert first.info["n_run_now"] == 1 and both.info["n_run_now"] == 1 and both.info["n_reused"] == 1
    assert all(r["error"] is None for r in both.records), both.records
    assert {r["mode"] for r in both.records} == {"two-leg"}
    assert _strip(both.records[:1]) == _strip(first.records)
    files = sorted((out / "runs").glob("run_*.json"))
    assert [f.name for f in files] == ["run_000000.json", "run_000001.json"]
    saved = json.loads((out / "montecarlo.json").read_text())
    assert saved["summary"]["n_runs"] == 2 and len(saved["records"]) == 2
    # another seed or another spec does not reuse the files
    assert _load_finished(out, SPEC.key(), 4, 2) == {}
    assert _load_finished(out, MonteCarloSpec(ramp=0.3, after_release_s=0.05).key(), 3, 2) == {}
    assert sorted(_load_finished(out, SPEC.key(), 3, 2)) == [0, 1]
    # the two robots differ, so do their jumps
    a0, a1 = both.column("apex_rise_m")
    assert a0 != a1 and a0 > 0.005 and a1 > 0.005  # rising (the short protocol stops before the apex)


def test_summary_statistics_and_bad_input(incremental):
    _, res, _ = incremental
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
def test_serial_and_process_pool_give_the_same_records(incremental):
    _, res_s, _ = incremental
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with cf.ProcessPoolExecutor(2, mp_context=ctx) as ex:
        res_p = monte_carlo(SPEC, 2, seed=3, executor=ex, progress=False)
    assert _strip(res_p.records) == _strip(res_s.records)


@pytest.mark.slow
def test_dask_distributed_client_executor_works_unchanged(incremental):
    distributed = pytest.importorskip("distributed", reason="the optional extra 'dask' is not installed")
    _, res_s, _ = incremental
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        res_d = monte_carlo(SPEC, 2, seed=3, executor=client.get_executor(), progress=False)
    assert _strip(res_d.records) == _strip(res_s.records)
