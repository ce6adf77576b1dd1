"""Issue 11 at the command line: every error is one line naming the user's input with its exit code
(0 ok, 1 physics, 2 bad input, 3 internal), checked before any work starts."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import pytest

from el_tensegrity import preset, save_toml
from el_tensegrity.cli import _common, build_parser, main
from el_tensegrity.cli._common import EXIT_CODES, InputError, PhysicsError, check_output, load_params


def _err(capsys) -> str:
    return capsys.readouterr().err


def _forbid(monkeypatch, module, name):
    """Make ``module.name`` fail if called: the command must refuse its input before computing."""
    def boom(*a, **k):
        raise AssertionError(f"{name} was called although the input is invalid")

    monkeypatch.setattr(module, name, boom)


# ---------------------------------------------------------------------------------------------- exit codes
def test_exit_code_table_in_help_and_readme(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for code, text in EXIT_CODES.items():
        assert f"  {code}  {text}" in out
    assert main(["info", "--help"]) == 0
    assert "exit codes:" in capsys.readouterr().out
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    for code in EXIT_CODES:
        assert f"| {code} |" in readme


def _command(tmp_path, monkeypatch, behaviour):
    """Run a stub sub-command ``stub`` whose ``run`` does ``behaviour(args)``."""
    import types

    mod = types.SimpleNamespace(NAME="stub", HELP="a test stub", run=behaviour,
                                add_arguments=lambda ap: ap.add_argument("--json"))
    real = __import__("el_tensegrity.cli", fromlist=["_commands"])._commands
    monkeypatch.setattr("el_tensegrity.cli._commands", lambda: real() + [mod])


@pytest.mark.parametrize("exc, code, label", [
    (InputError("--x = 3 is not allowed: must be < 2"), 2, "error"),
    (ValueError("cable_stiffness_N_per_m = -1.0 is not allowed"), 2, "error"),
    (PhysicsError("the static equilibrium did not converge", "not converged"), 1, "failed (not converged)"),
    (RuntimeError("an unexpected bug"), 3, "internal error"),
    (KeyboardInterrupt(), 130, "interrupted"),
])
def test_main_maps_exceptions_to_exit_codes(tmp_path, monkeypatch, capsys, exc, code, label):
    def run(args):
        raise exc

    _command(tmp_path, monkeypatch, run)
    assert main(["stub"]) == code
    err = _err(capsys)
    assert err.startswith(f"el-tensegrity stub: {label}")
    if code == 3:
        assert "RuntimeError: an unexpected bug" in err and "--traceback" in err and "Traceback" not in err


def test_traceback_option_and_failure_json(tmp_path, monkeypatch, capsys):
    from el_tensegrity.sim.limits import StepBudgetExceeded

    def run(args):
        raise StepBudgetExceeded("simulate: step budget exhausted at t = 0.5 s", bound=1e5, used=60000,
                                 t_reached=0.5)

    _command(tmp_path, monkeypatch, run)
    js = tmp_path / "fail.json"
    assert main(["stub", "--json", str(js), "--traceback"]) == 1
    err = _err(capsys)
    assert "el-tensegrity stub: failed (step budget): simulate: step budget exhausted" in err
    assert "Traceback (most recent call last)" in err
    rec = json.loads(js.read_text())
    assert rec["status"] == "failed" and rec["exit_code"] == 1
    assert rec["failure"]["kind"] == "step budget" and rec["failure"]["t_reached"] == 0.5
    assert rec["failure"]["limit"] == "max_steps_per_second" and rec["failure"]["used"] == 60000


def test_nan_refused_in_every_float_option(tmp_path, monkeypatch, capsys):
    """A command with a plain ``type=float`` option gets NaN refused by main (NaN passes ``<= 0``)."""
    import types

    called = []
    mod = types.SimpleNamespace(NAME="stub", HELP="h", run=lambda a: called.append(a) or 0,
                                add_arguments=lambda ap: ap.add_argument("--duration", type=float, default=1.0))
    real = __import__("el_tensegrity.cli", fromlist=["_commands"])._commands
    monkeypatch.setattr("el_tensegrity.cli._commands", lambda: real() + [mod])
    for bad in ("nan", "inf", "Infinity"):
        assert main(["stub", "--duration", bad]) == 2
        assert f"--duration = {float(bad)!r} is not allowed: must be a finite number" in _err(capsys)
    assert not called
    assert main(["stub", "--duration", "2"]) == 0 and called


@pytest.mark.parametrize("argv, message", [
    (["info", "--duration", "nan"], "argument --duration: 'nan' is not allowed: must be a finite number in (0, 1000]"),
    (["info", "--duration", "inf"], "argument --duration: 'inf' is not allowed"),
    (["info", "--max-wall", "nan"], "argument --max-wall: 'nan' is not allowed"),
    (["info", "--max-wall", "0"], "argument --max-wall: '0' is not allowed: must be a finite number > 0 (s)"),
    (["info", "--max-steps-per-second", "1.5"], "argument --max-steps-per-second: '1.5' is not allowed: must be an integer"),
    (["simulate", "--rtol", "0.9"], "argument --rtol: '0.9' is not allowed: must be a finite number in [1e-12, 0.001]"),
    (["simulate", "--rtol", "1e-13"], "argument --rtol: '1e-13' is not allowed"),
    (["simulate", "--power-tol", "0.5"], "argument --power-tol: '0.5' is not allowed: must be a finite number in [1e-12, 0.1]"),
    (["info", "--energy-tol", "1"], "argument --energy-tol: '1' is not allowed: must be a finite number in [1e-14, 0.01]"),
    (["info", "--constraint-tol", "1e-20"], "argument --constraint-tol: '1e-20' is not allowed"),
    (["formfind", "--torque", "nan"], "argument --torque: 'nan' is not allowed"),
    (["sweep", "--param", "leg_length_m", "--values", "0.3", "--workers", "0"], "argument --workers: '0' is not allowed"),
])
def test_option_values_refused_before_anything_runs(argv, message, capsys):
    assert main(argv) == 2
    assert message in _err(capsys)


def test_formfind_torque_message_keeps_the_users_digits(capsys):
    assert main(["formfind", "--torque", "50.0000001"]) == 2
    err = _err(capsys)
    assert "--torque = 50.0000001 N·m is not allowed" in err and "motor_torque_limit_Nm = 50.0 N·m" in err


# ---------------------------------------------------------------------------------------------- parameter files
def test_params_file_errors_are_one_line(tmp_path, capsys):
    d = tmp_path / "adir"
    d.mkdir()
    huge = tmp_path / "huge.toml"
    huge.write_text("cable_stiffness_N_per_m = " + "9" * 400 + "\n")
    huger = tmp_path / "huger.toml"
    huger.write_text("cable_stiffness_N_per_m = " + "9" * 5000 + "\n")
    latin = tmp_path / "latin.toml"
    latin.write_bytes("# caf\xe9\ncable_prestrain = 0.2\n".encode("latin-1"))
    cases = [
        (d, f"--params = {str(d)!r} is not allowed: it is a directory"),
        (tmp_path / "missing.toml", "is not allowed: no such file"),
        (huge, "cable_stiffness_N_per_m = <an integer of 400 digits> is not allowed: must be > 0 (N/m); "
               "the value is too large for a floating-point number"),
        (huger, "invalid TOML"),
        (latin, "not UTF-8"),
    ]
    for path, message in cases:
        assert main(["formfind", "--params", str(path)]) == 2, path
        err = _err(capsys)
        assert message in err, err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_params_file_with_a_byte_order_mark_is_accepted(tmp_path):
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbfcable_prestrain = 0.3\n")
    args = argparse.Namespace(preset=None, params=str(f))
    assert load_params(args) == preset("optimal").replace(cable_prestrain=0.3)


@pytest.mark.parametrize("text, message", [
    ("bar_density_kg_m3 = 1e-300\nattached_mass_kg = 0.0\n", "fastest oscillation"),
    ("bar_density_kg_m3 = 1e-300\nbar_radius_m = 1e-30\nattached_mass_kg = 0.0\n", "body mass = 0 kg"),
    ("cable_stiffness_N_per_m = 1e300\n", "Hz (cable) is not allowed: must be <= 1e+06 Hz"),
    ("limit_steepness_per_rad = 1e300\n", "(joint stop)"),
    ("cable_damping_Ns_per_m = 1e300\n", "fastest decay rate"),
])
def test_implausible_parameter_files_are_refused(tmp_path, capsys, text, message):
    f = tmp_path / "p.toml"
    f.write_text(text)
    assert main(["info", "--params", str(f), "--duration", "0.01"]) == 2
    err = _err(capsys)
    assert message in err and str(f) in err and "is not allowed" in err, err


def test_preset_and_params_file_combine(tmp_path, capsys):
    """The file is applied on top of the chosen preset (the issue: the base was always 'standard')."""
    f = tmp_path / "o.toml"
    f.write_text("attached_mass_kg = 0.5\n")
    ns = lambda **k: argparse.Namespace(**{"preset": None, "params": None, **k})  # noqa: E731
    assert load_params(ns(preset="optimal", params=str(f))) == preset("optimal").replace(attached_mass_kg=0.5)
    assert load_params(ns(preset="standard", params=str(f))) == preset("standard").replace(attached_mass_kg=0.5)
    assert load_params(ns(params=str(f))) == preset("optimal").replace(attached_mass_kg=0.5)  # the CLI default
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    assert load_params(ns(params=str(empty))) == load_params(ns())  # an empty file = no file
    keyed = tmp_path / "keyed.toml"
    keyed.write_text('preset = "standard"\ncable_prestrain = 0.25\n')
    a = ns(params=str(keyed))
    assert load_params(a) == preset("standard").replace(cable_prestrain=0.25)
    assert _common.params_source(a) == {"preset": "standard", "preset_from": "the file's preset key",
                                        "file": str(keyed), "overrides": {"cable_prestrain": 0.25}}
    assert "parameters: preset standard (the file's preset key) + 1 value from" in _common.describe_params(a)
    assert load_params(ns(preset="standard", params=str(keyed))) == preset("standard").replace(cable_prestrain=0.25)
    with pytest.raises(InputError, match="--preset optimal contradicts preset = 'standard'"):
        load_params(ns(preset="optimal", params=str(keyed)))
    assert main(["formfind", "--preset", "optimal", "--params", str(keyed)]) == 2


def test_formfind_reports_the_preset_and_overrides(tmp_path, capsys):
    f = tmp_path / "o.toml"
    f.write_text("attached_mass_kg = 0.5\n")
    js = tmp_path / "ff.json"
    assert main(["formfind", "--preset", "optimal", "--params", str(f), "--fidelity", "lumped", "--torque", "0",
                 "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert f"parameters: preset optimal (--preset) + 1 value from {f}: attached_mass_kg = 0.5" in out
    d = json.loads(js.read_text())
    assert d["params"]["cable_stiffness_N_per_m"] == preset("optimal").cable_stiffness_N_per_m
    assert d["params_source"]["overrides"] == {"attached_mass_kg": 0.5}


# ---------------------------------------------------------------------------------------------- output paths
def _unwritable_dir() -> Path | None:
    for cand in (Path("/sys"), Path("/proc/sys")):
        if cand.is_dir() and _common._probe_writable(cand) is not None:
            return cand
    return None


def test_check_output(tmp_path):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    assert check_output(tmp_path / "out.json", "--json") == tmp_path / "out.json"
    assert check_output(tmp_path / "new", "--out", directory=True) == tmp_path / "new"
    assert not (tmp_path / "new").exists()  # nothing is created by the check
    with pytest.raises(InputError, match="--json '.*adir' is not allowed: it is a directory"):
        check_output(tmp_path / "adir", "--json")
    with pytest.raises(InputError, match="its folder '.*afile' is a file, not a folder"):
        check_output(tmp_path / "afile" / "out.json", "--json")
    with pytest.raises(InputError, match="its folder '.*missing' does not exist"):
        check_output(tmp_path / "missing" / "out.json", "--json")
    with pytest.raises(InputError, match="its parent folder '.*missing' does not exist"):
        check_output(tmp_path / "missing" / "out", "--out", directory=True)
    with pytest.raises(InputError, match="it has no suffix .give a file name ending in .png"):
        check_output(tmp_path / "plot", "--plot", suffixes=_common.PLOT_SUFFIXES)
    with pytest.raises(InputError, match="the suffix '.tmp' is not one of .png"):
        check_output(tmp_path / "plot.tmp", "--plot", suffixes=_common.PLOT_SUFFIXES)
    assert check_output(tmp_path / "plot.PDF", "--plot", suffixes=_common.PLOT_SUFFIXES)
    with pytest.raises(InputError, match="it exists and is not a folder"):
        check_output(tmp_path / "afile", "--out", directory=True)
    ro = _unwritable_dir()
    if ro is not None:
        with pytest.raises(InputError, match="no permission to write in"):
            check_output(ro / "out.json", "--json")
    assert not [p for p in tmp_path.rglob(".el_tensegrity-probe-*")]  # probes are removed


@pytest.mark.parametrize("option, value, message", [
    ("--json", "{tmp}/adir", "it is a directory"),
    ("--json", "{tmp}/afile/x.json", "its folder '{tmp}/afile' is a file, not a folder"),
    ("--json", "{tmp}/missing/x.json", "its folder '{tmp}/missing' does not exist"),
    ("--plot", "{tmp}/plot", "it has no suffix"),
    ("--plot", "{tmp}/adir", "it is a directory"),
])
def test_simulate_output_paths_refused_before_computing(tmp_path, monkeypatch, capsys, option, value, message):
    from el_tensegrity import scenarios

    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    _forbid(monkeypatch, __import__("el_tensegrity.model", fromlist=["build_model"]), "build_model")
    monkeypatch.setitem(scenarios.SCENARIOS, "settle", lambda *a, **k: pytest.fail("the scenario ran"))
    path = value.format(tmp=tmp_path)
    assert main(["simulate", "--scenario", "settle", option, path]) == 2
    err = _err(capsys)
    assert f"{option} {path!r} is not allowed: {message.format(tmp=tmp_path)}" in err


def test_info_and_formfind_json_path_refused_before_computing(tmp_path, monkeypatch, capsys):
    from el_tensegrity.cli import info

    (tmp_path / "adir").mkdir()
    monkeypatch.setattr(info, "summary", lambda *a, **k: pytest.fail("computed"))
    assert main(["info", "--json", str(tmp_path / "adir")]) == 2
    assert "it is a directory" in _err(capsys)
    import el_tensegrity.statics as statics

    monkeypatch.setattr(statics, "formfind", lambda *a, **k: pytest.fail("computed"))
    assert main(["formfind", "--json", str(tmp_path / "adir")]) == 2
    assert "--json '" in _err(capsys)


# ---------------------------------------------------------------------------------------------- simulate failures
def test_simulate_not_at_rest_is_a_physics_failure(tmp_path, monkeypatch, capsys):
    from el_tensegrity import scenarios

    def not_at_rest(model, p, **kw):
        raise RuntimeError("rest_state: not at rest after 2.0 s of settling (max unbalanced node force 1.48 N "
                           "> force_tol = 0.5 N); increase duration")

    monkeypatch.setitem(scenarios.SCENARIOS, "settle", not_at_rest)
    js = tmp_path / "r.json"
    assert main(["simulate", "--scenario", "settle", "--fidelity", "lumped", "--interpreted", "--json", str(js)]) == 1
    err = _err(capsys)
    assert err.startswith("el-tensegrity simulate: failed (not at rest): rest_state: not at rest after 2.0 s")
    assert json.loads(js.read_text())["failure"]["kind"] == "not at rest"


# ---------------------------------------------------------------------------------------------- sweep
def test_sweep_values_parsing(capsys, tmp_path):
    from el_tensegrity.params import ParameterError
    from el_tensegrity.studies.sweep import parse_values

    with pytest.raises(ParameterError, match="item 2 is empty"):
        parse_values("30,,40")
    with pytest.raises(ParameterError, match="item 3 'x' is not a number"):
        parse_values("1,2,x")
    with pytest.raises(ParameterError, match="item 1 'nan' is not finite"):
        parse_values("nan,1")
    with pytest.raises(ParameterError, match=r"n = 100000000 must be in \[1, 10000\]"):
        parse_values("0:1:100000000")
    np.testing.assert_allclose(parse_values("-5,30"), [-5, 30])
    out = tmp_path / "sw"
    assert main(["sweep", "--param", "joint_stiffness_Nm_per_rad", "--values", "30,,40", "--out", str(out)]) == 2
    assert "--values = '30,,40' is not allowed: item 2 is empty" in _err(capsys)
    # a leading minus sign is a value, not an option: the field's own rule refuses it
    assert main(["sweep", "--param", "joint_stiffness_Nm_per_rad", "--values", "-5,30", "--out", str(out)]) == 2
    assert "joint_stiffness_Nm_per_rad = -5.0 is not allowed: must be > 0" in _err(capsys)
    assert not out.exists()


def test_sweep_torque_above_the_motor_limit_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "sw"
    assert main(["sweep", "--param", "joint_stiffness_Nm_per_rad", "--values", "30,40", "--torque", "60",
                 "--fidelity", "lumped", "--out", str(out)]) == 2
    err = _err(capsys)
    assert "torque = 60.0 N·m is not allowed at sweep point {'joint_stiffness_Nm_per_rad': 30.0}" in err
    assert "motor_torque_limit_Nm = 50.0" in err and not out.exists()
    # the limit of every point counts: sweeping the limit itself below the torque
    assert main(["sweep", "--param", "motor_torque_limit_Nm", "--values", "60,40", "--torque", "50",
                 "--fidelity", "lumped", "--out", str(out)]) == 2
    assert "{'motor_torque_limit_Nm': 40.0}" in _err(capsys)


def test_sweep_unknown_metric_is_refused(tmp_path, capsys):
    out = tmp_path / "sw"
    assert main(["sweep", "--param", "joint_stiffness_Nm_per_rad", "--values", "30,40", "--fidelity", "lumped",
                 "--metrics", "theta_deg,apex_m", "--out", str(out), "--no-progress"]) == 2
    err = _err(capsys)
    assert "--metrics: unknown name(s) 'apex_m'; known record keys: " in err and "theta_deg" in err
    assert not out.exists()


def test_sweep_where_no_point_converged_exits_1_without_a_blank_figure(tmp_path, capsys):
    """Cables with almost no stiffness cannot hold the structure up: every point collapses."""
    out = tmp_path / "sw"
    assert main(["sweep", "--param", "cable_stiffness_N_per_m", "--values", "0.001,0.002", "--fidelity", "lumped",
                 "--out", str(out), "--no-progress", "--workers", "1"]) == 1
    cap = capsys.readouterr()
    assert "failed (not converged): no point of the sweep converged" in cap.err
    assert "statuses not converged: 2" in cap.out
    assert "no figure written" in cap.out
    assert (out / "sweep.csv").exists() and (out / "sweep.json").exists() and not (out / "sweep.png").exists()


def test_sweep_curves_do_not_join_failed_points(tmp_path, monkeypatch):
    """The figure draws each curve through converged points only; the others are hollow markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from el_tensegrity import plotting
    from el_tensegrity.studies.sweep import SweepResult

    recs = [{"k": k, "status": s, "theta_deg": th} for k, s, th in
            ((1.0, "converged", 70.0), (2.0, "collapsed", 10.0), (3.0, "converged", 72.0))]
    res = SweepResult(["k"], [np.array([1.0, 2.0, 3.0])], recs)
    seen = {}
    real_save = plotting.save_figure_atomic

    def grab(fig, path, **kw):
        seen["lines"] = [ln.get_ydata() for ln in fig.axes[0].get_lines()]
        real_save(fig, path, **kw)

    monkeypatch.setattr(plotting, "save_figure_atomic", grab)
    res.plot(tmp_path / "s.png", ["theta_deg"])
    curve = np.asarray(seen["lines"][0], float)
    assert curve[0] == 70.0 and np.isnan(curve[1]) and curve[2] == 72.0
    plt.close("all")


# ---------------------------------------------------------------------------------------------- every command
#: Commands without --max-wall: those that neither simulate nor solve (their work is bounded by their
#: input), and montecarlo, whose runs go to worker processes (each bounded by the default step budget of
#: its process and recorded as failed when it ends at it; a study-wide wall limit is not offered).
_UNBOUNDED = {"cache", "animate", "export", "montecarlo"}


def test_every_command_that_simulates_or_solves_takes_the_run_bounds():
    """A command module added later (roll, montecarlo, optimize, codesign …) must take ``--max-wall``
    (``_common.add_bounds_arguments``) unless it is listed above as not computing."""
    from el_tensegrity.cli import _commands

    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    names = {m.NAME for m in _commands()}
    assert {"simulate", "info", "formfind", "sweep", "jump", "roll"} <= names
    for name in sorted(names - _UNBOUNDED):
        opts = {o for a in sub.choices[name]._actions for o in a.option_strings}
        assert "--max-wall" in opts, f"el-tensegrity {name} has no --max-wall"
        assert "exit codes:" in sub.choices[name].epilog


def test_jump_refuses_tolerances_outside_their_range_and_is_bounded(tmp_path, monkeypatch, capsys):
    from el_tensegrity.sim.limits import StepBudgetExceeded, current_limits

    jump_mod = __import__("el_tensegrity.scenarios.jump", fromlist=["jump"])
    _forbid(monkeypatch, jump_mod, "jump")
    for argv, message in ((["--rtol", "0.9"], "argument --rtol: '0.9' is not allowed: must be a finite number"),
                          (["--power-tol", "nan"], "argument --power-tol: 'nan' is not allowed"),
                          (["--max-wall", "0"], "argument --max-wall: '0' is not allowed")):
        assert main(["jump", *argv]) == 2
        assert message in _err(capsys)
    seen = {}

    def bounded_jump(*a, **k):
        seen["limits"] = current_limits()
        raise StepBudgetExceeded("simulate: step budget exhausted at t = 0.05 s", bound=7.0, used=9, t_reached=0.05)

    monkeypatch.setattr(jump_mod, "jump", bounded_jump)
    monkeypatch.setattr("el_tensegrity.model.build_model", lambda *a, **k: None)
    js = tmp_path / "j.json"
    assert main(["jump", "--max-wall", "30", "--max-steps-per-second", "7", "--json", str(js), "--no-progress"]) == 1
    assert seen["limits"].max_wall_s == 30 and seen["limits"].max_steps_per_second == 7
    assert _err(capsys).startswith("el-tensegrity jump: failed (step budget): simulate: step budget exhausted")
    rec = json.loads(js.read_text())
    assert rec["status"] == "failed" and rec["failure"]["limit"] == "max_steps_per_second" and rec["exit_code"] == 1


def test_export_rest_pose_not_converged_is_a_physics_failure(tmp_path, monkeypatch, capsys):
    import importlib
    import types

    ff = importlib.import_module("el_tensegrity.statics.formfind")
    monkeypatch.setattr(ff, "solve_equilibrium",
                        lambda *a, **k: types.SimpleNamespace(status="not converged", message="max_iter", q=None))
    assert main(["export", str(tmp_path / "m"), "--topology", "prism", "--format", "mjcf"]) == 1
    assert "el-tensegrity export: failed (not converged): --rest formfind: the static equilibrium did not converge" \
        in _err(capsys)


def test_info_ends_at_its_wall_clock_limit(tmp_path, capsys):
    """``info --duration 100`` takes minutes; ``--max-wall 1`` ends it after about a second with exit code
    1, the bound in the message and the failure record at ``--json``."""
    import time

    js = tmp_path / "i.json"
    t = time.monotonic()
    assert main(["info", "--fidelity", "lumped", "--duration", "100", "--max-wall", "1", "--json", str(js)]) == 1
    assert time.monotonic() - t < 10
    err = _err(capsys)
    assert "el-tensegrity info: failed (wall-clock limit): integrate: wall-clock limit max_wall_s = 1 s reached" in err
    rec = json.loads(js.read_text())
    assert rec["status"] == "failed" and rec["failure"]["limit"] == "max_wall_s" and rec["failure"]["bound"] == 1


def test_formfind_ends_at_its_wall_clock_limit(capsys):
    """A limit shorter than any solve (a warm lumped solve takes ~6 ms): the solve is interrupted or not
    started, never reported as done."""
    assert main(["formfind", "--fidelity", "lumped", "--max-wall", "1e-6"]) == 1
    assert "el-tensegrity formfind: failed (wall-clock limit): formfind: wall-clock limit max_wall_s = 1e-06 s" \
        in _err(capsys)


def test_a_jump_without_gravity_is_refused_before_it_runs(tmp_path, monkeypatch, capsys):
    """A valid design with ``gravity_m_s2 = 0`` (allowed: statics in free space) ran a whole release jump,
    then failed in the jump metrics (found by the fuzz harness); it is refused first, naming the field."""
    import importlib

    jumps = importlib.import_module("el_tensegrity.scenarios.jumps")
    _forbid(monkeypatch, jumps, "simulate")
    f = tmp_path / "zero_g.toml"
    f.write_text("gravity_m_s2 = 0.0\n")
    assert main(["simulate", "--scenario", "release-jump", "--params", str(f)]) == 2
    assert "gravity_m_s2 = 0.0 is not allowed for a rest state or a jump: must be > 0" in _err(capsys)
