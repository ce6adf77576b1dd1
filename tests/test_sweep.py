"""Sweep facility (sweep.py): grid validation, pluggable executors, outputs, CLI.  All sweeps are tiny."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import json

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.params import ParameterError
from el_tensegrity.studies.sweep import FormFindSpec, SweepResult, parse_values, sweep

SPEC = FormFindSpec(fidelity="lumped")


class _NoSubmit(cf.Executor):
    def submit(self, *a, **k):  # pragma: no cover - must never be reached
        raise AssertionError("work was submitted although the grid is invalid")


def _mass_and_kappa(params):
    """A plain picklable function: the sweep passes validated Params."""
    if params.joint_stiffness_Nm_per_rad > 60:
        raise RuntimeError("deliberate failure")
    return {"mass": params.total_mass_kg(), "kappa": params.joint_stiffness_Nm_per_rad}


def test_parse_values():
    np.testing.assert_allclose(parse_values("1:2:3"), [1.0, 1.5, 2.0])
    np.testing.assert_allclose(parse_values("10, 20,40"), [10, 20, 40])
    for bad in ("1:2", "a:b:3", "1:2:0", "", "x,y"):
        with pytest.raises(ParameterError, match="values = "):
            parse_values(bad)


def test_grid_is_validated_before_any_work():
    with pytest.raises(ParameterError, match="not a Params field"):
        sweep(SPEC, {"kappa": [1, 2]}, executor=_NoSubmit(), progress=False)
    with pytest.raises(ParameterError, match="cable_stiffness_N_per_m"):
        sweep(SPEC, {"cable_stiffness_N_per_m": [1000.0, -5.0]}, executor=_NoSubmit(), progress=False)
    with pytest.raises(ParameterError, match="1 or 2"):
        sweep(SPEC, {"leg_length_m": [0.3], "cable_prestrain": [0.2], "joint_stiffness_Nm_per_rad": [30]},
              executor=_NoSubmit(), progress=False)


def test_default_process_pool_and_thread_executor_agree(capsys):
    grid = {"joint_stiffness_Nm_per_rad": [35.0, 50.0]}
    a = sweep(SPEC, grid)  # default: 2 local processes
    with cf.ThreadPoolExecutor(max_workers=2) as ex:
        b = sweep(SPEC, grid, executor=ex, progress=False)
    assert a.info["executor"] == "ProcessPoolExecutor" and b.info["executor"] == "ThreadPoolExecutor"
    for key in ("h_estimate_m", "U_J", "theta_deg", "alpha_jump_compressed_deg"):
        np.testing.assert_allclose(a.column(key), b.column(key), rtol=1e-9)
    assert a.statuses() == ["converged", "converged"]
    # each point equals a direct call
    direct = et.statics.formfind(et.preset("optimal").replace(joint_stiffness_Nm_per_rad=50.0), fidelity="lumped")
    assert a.column("h_estimate_m")[1] == pytest.approx(direct.h_estimate_m, rel=1e-9)
    err = capsys.readouterr().err
    assert "el_tensegrity: sweep" in err and "2/2" in err  # the package's progress bar, on stderr


def test_callable_errors_are_recorded_and_2d_grid_order(tmp_path):
    grid = {"joint_stiffness_Nm_per_rad": [30.0, 70.0], "attached_mass_kg": [0.5, 0.6, 0.7]}
    with cf.ThreadPoolExecutor(max_workers=2) as ex:
        r = sweep(_mass_and_kappa, grid, executor=ex, progress=False, out=tmp_path, stem="t")
    assert r.shape == (2, 3)
    assert r.n_errors == 3
    assert all("deliberate failure" in rec["error"] for rec in r.records[3:])
    m = r.table("mass")
    assert np.isnan(m[1]).all()
    base = et.preset("optimal")
    np.testing.assert_allclose(m[0], [base.replace(attached_mass_kg=x).total_mass_kg() for x in (0.5, 0.6, 0.7)])
    # files
    rows = list(csv.DictReader(open(tmp_path / "t.csv")))
    assert len(rows) == 6 and float(rows[2]["attached_mass_kg"]) == 0.7
    d = json.loads((tmp_path / "t.json").read_text())
    assert d["shape"] == [2, 3] and d["names"] == list(grid)
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temp files


def test_bad_function_and_workers():
    with pytest.raises(TypeError, match="fn_or_spec"):
        sweep(42, {"leg_length_m": [0.3]})
    with pytest.raises(ParameterError, match="max_workers = 0"):
        sweep(SPEC, {"leg_length_m": [0.3]}, max_workers=0)


def test_cli_sweep(tmp_path, capsys):
    from el_tensegrity.cli import main

    out = tmp_path / "sw"
    rc = main(["sweep", "--fidelity", "lumped", "--param", "cable_prestrain", "--values", "0.2:0.26:2",
               "--out", str(out), "--no-progress"])
    assert rc == 0
    d = json.loads((out / "sweep.json").read_text())
    assert [r["cable_prestrain"] for r in d["records"]] == pytest.approx([0.2, 0.26])
    assert (out / "sweep.csv").exists() and (out / "sweep.png").exists()
    assert main(["sweep", "--param", "nope", "--values", "1:2:2", "--out", str(out)]) == 2
    assert "nope" in capsys.readouterr().err


def test_result_roundtrip_columns():
    r = SweepResult(["leg_length_m"], [np.array([0.2, 0.3])],
                    [{"leg_length_m": 0.2, "x": 1.0, "status": "converged"},
                     {"leg_length_m": 0.3, "x": None, "status": "collapsed"}])
    np.testing.assert_array_equal(np.isnan(r.column("x")), [False, True])
    assert np.isnan(r.column("x", only_status=["collapsed"])[0])


def test_choice_valued_field_can_be_swept(tmp_path):
    with cf.ThreadPoolExecutor(max_workers=1) as ex:
        r = sweep(_mass_and_kappa, {"attached_mass_placement": ["point", "uniform"]}, executor=ex,
                  progress=False, out=tmp_path)
    assert [rec["attached_mass_placement"] for rec in r.records] == ["point", "uniform"]
    assert r.n_errors == 0
    with pytest.raises(ParameterError, match="attached_mass_placement"):
        sweep(_mass_and_kappa, {"attached_mass_placement": ["glued"]}, executor=_NoSubmit(), progress=False)


def _figures_module():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "derivations" / "report_figures_ch2.py"
    spec = importlib.util.spec_from_file_location("report_figures_ch2", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_optimal_k_line_fit_recovers_a_known_line():
    """eq 2.20 machinery on synthetic data: h(κ, k) = −(k − k*(κ))² with k* = 40κ + 300 (a cubic fits exactly)."""
    mod = _figures_module()
    kap, ks = np.array([30.0, 40.0, 50.0, 60.0]), np.linspace(500, 4000, 15)
    recs = [{"joint_stiffness_Nm_per_rad": a, "cable_stiffness_N_per_m": k, "status": "converged",
             "h_estimate_m": -((k - (40 * a + 300)) / 1000) ** 2} for a in kap for k in ks]
    r = SweepResult(["joint_stiffness_Nm_per_rad", "cable_stiffness_N_per_m"], [kap, ks], recs)
    fits, line = mod.fit_k_opt(r, kap, ks)
    assert [f["k_opt"] for f in fits] == pytest.approx(40 * kap + 300, rel=1e-9)
    assert line["slope_N_per_m_per_Nm_rad"] == pytest.approx(40.0, rel=1e-9)
    assert line["intercept_N_per_m"] == pytest.approx(300.0, rel=1e-7)
    recs[3]["status"] = "collapsed"  # non-converged points are not fitted
    assert mod.fit_k_opt(r, kap, ks)[0][0]["n_points"] == len(ks) - 1


@pytest.mark.slow
def test_report_figures_script_quick_run(tmp_path):
    mod = _figures_module()
    assert mod.main(["--quick", "--out", str(tmp_path)]) == 0
    for n in ("2_7", "2_8", "2_9", "2_10", "2_12", "2_13", "2_14"):
        assert (tmp_path / f"statics_fig{n}.png").read_bytes()[:4] == b"\x89PNG"
    d = json.loads((tmp_path / "statics_ch2.json").read_text())
    assert {"leg_length", "kappa", "cable_stiffness", "kappa_x_k", "delta", "delta_kappa35"} <= set(d)


def test_formfind_spec_on_a_user_topology_and_invalid_points():
    """A sweep over the prism's cable stiffness with a torque on every leg (threads), and κ points of the
    icosahedron where the compressed state collapses: those records are not valid and carry no U or h."""
    from el_tensegrity.topology import prism

    spec = FormFindSpec(fidelity="lumped", topology=prism(legs=True), torque=(20.0, 20.0, 20.0))
    assert spec.face is None and "prism-3bar" in repr(spec)
    with cf.ThreadPoolExecutor(max_workers=2) as ex:
        r = sweep(spec, {"cable_stiffness_N_per_m": [1500.0, 2500.0]}, executor=ex, progress=False)
        k = sweep(SPEC, {"joint_stiffness_Nm_per_rad": [10.0, 50.0]}, executor=ex, progress=False)
    assert r.statuses() == ["converged", "converged"] and np.all(r.column("U_J") > 0)
    direct = et.statics.formfind(et.preset("optimal").replace(cable_stiffness_N_per_m=2500.0), [20.0] * 3,
                                 topology=prism(legs=True), fidelity="lumped")
    assert r.column("U_J")[1] == pytest.approx(direct.U_J, rel=1e-12)
    assert k.statuses() == ["collapsed", "converged"]
    assert [rec["valid"] for rec in k.records] == [False, True]
    assert np.isnan(k.column("h_estimate_m")[0]) and k.column("h_estimate_m")[1] > 0
    with pytest.raises(et.statics.StaticsError, match=r"face = \(0, 1, 7\)"):
        FormFindSpec(face=(0, 1, 7))  # checked against the structure before any work
    with pytest.raises(et.statics.StaticsError, match="bc = 'floor' is not allowed"):
        FormFindSpec(bc="floor")
