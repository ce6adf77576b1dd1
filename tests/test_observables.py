"""Dense-output observables: the zero-copy mapped call agrees with CasADi's own mapped call (dense,
broadcast, one sample, sparse fallback), the compiled energies equal the interpreted ones, and the console
script's fast exit keeps its exit codes and flushes its output."""

import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from el_tensegrity.model import build_model
from el_tensegrity.sim.observables import evaluate_mapped, observables
from el_tensegrity.topology import prism


def _reference(fn, args, n):
    out = fn.map(n)(*args)
    out = out if isinstance(out, (tuple, list)) else (out,)
    return [np.asarray(o.full()).T for o in out]


def test_zero_copy_mapped_call_equals_casadis_map():
    x = ca.SX.sym("x", 4)
    p = ca.SX.sym("p", 2)
    f = ca.Function("f", [x, p], [x[0] * p[1] + x[3], ca.vertcat(x[1] * x[2], p[0], ca.sin(x[0]))])
    rng = np.random.default_rng(1)
    for n in (1, 2, 7, 300):
        X, P = rng.normal(size=(4, n)), rng.normal(size=2)
        for args in ([X, P[:, None]], [X, P], [X, np.tile(P[:, None], (1, n))]):
            got, ref = evaluate_mapped(f, args, n), _reference(f, [args[0], np.asarray(args[1]).reshape(2, -1)], n)
            assert [g.shape for g in got] == [r.shape for r in ref] == [(n, 1), (n, 3)]
            for g, r in zip(got, ref):
                assert np.array_equal(g, r)
    # a structurally sparse output (an exact zero) takes the conversion path and gives the same numbers
    s = ca.Function("s", [x, p], [ca.vertcat(x[0], ca.SX(1, 1)), x[1] + p[0]])
    X = rng.normal(size=(4, 5))
    for g, r in zip(evaluate_mapped(s, [X, P[:, None]], 5), _reference(s, [X, P[:, None]], 5)):
        assert np.array_equal(g, r)


def test_blocks_of_the_mapped_call_are_bit_for_bit_one_map():
    """More than MAP_BLOCK samples go through one map of that size, block by block (the last one padded):
    the same numbers as one map over every sample, to the last bit; zero samples give empty arrays."""
    from el_tensegrity.sim.observables import MAP_BLOCK

    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    f = ca.Function("g", [x, p], [ca.exp(x[0]) * p[0] + ca.sqrt(x[1] ** 2 + p[1]), x[2] / (1 + x[0] ** 2)])
    rng = np.random.default_rng(7)
    for n in (MAP_BLOCK - 1, MAP_BLOCK, MAP_BLOCK + 1, 3 * MAP_BLOCK + 17):
        X, P = rng.normal(size=(3, n)), rng.normal(size=2) ** 2
        got, ref = evaluate_mapped(f, [X, P], n), _reference(f, [X, np.tile(P[:, None], (1, n))], n)
        assert all(g.shape == r.shape and np.array_equal(g, r) for g, r in zip(got, ref)), n
    assert [o.shape for o in evaluate_mapped(f, [np.zeros((3, 0)), P], 0)] == [(0, 1), (0, 1)]


def test_compiled_energies_equal_the_interpreted(optimal, tmp_path, monkeypatch):
    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
    m = build_model(prism(legs=True), "jointed", ground=True)
    p = m.parameters(optimal.replace(cable_rest_length_m=0.1))
    q0 = m.reference_configuration(p, face=(0, 1, 2), height=0.001)
    rng = np.random.default_rng(2)
    X = np.r_[q0, np.zeros(m.nq)][:, None] + rng.normal(scale=1e-3, size=(m.nx, 40))
    fi, fc = observables(m, "interpreted"), observables(m, "compiled")
    assert fc is observables(m, "compiled")  # built once per model and mode
    for a, b in zip(evaluate_mapped(fi, [X, p[:, None]], 40), evaluate_mapped(fc, [X, p[:, None]], 40)):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="mode = 'fast' is not allowed"):
        observables(m, "fast")


@pytest.mark.parametrize("argv, code, text", [(["--version"], 0, "el_tensegrity"),
                                              (["simulate", "--scenario", "nope"], 2, "invalid choice"),
                                              (["cache"], 0, "compiled-model cache")])
def test_console_entry_keeps_exit_codes_and_flushes(argv, code, text, tmp_path):
    """``entry`` ends the process with os._exit after the command: the exit code is the command's and
    everything printed (to a pipe, i.e. block-buffered) arrives."""
    env = {"EL_TENSEGRITY_CACHE": str(tmp_path), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    r = subprocess.run([sys.executable, "-c", "import el_tensegrity.cli as c; c.entry()", *argv],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == code, r.stderr
    assert text in r.stdout + r.stderr
