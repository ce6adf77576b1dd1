"""Multi-jump runs with the decision-and-actuation controller: the stitched segments are one trajectory
(torques as decided, energy bookkeeping across segments), the runner and ``simulate(actuation=controller)``
take the same decisions, and (slow) whole runs of several jumps and of 60 s balance their power."""

import json
import warnings

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.cli import main
from el_tensegrity.control import DecisionController
from el_tensegrity.model import build_model
from el_tensegrity.scenarios import rest_state
from el_tensegrity.scenarios.imperfect import imperfect_parameters
from el_tensegrity.scenarios.multijump import multi_jump
from el_tensegrity.sim.simulate import PowerBalanceWarning, simulate


@pytest.fixture(scope="module")
def setup(optimal):
    m = build_model(et.icosahedron(), "jointed", ground=True)
    p = m.parameters(optimal)
    return m, p, rest_state(m, p, (0, 2, 5))


def test_first_decision_ramp_and_stitching(setup):
    """From rest the controller decides after its dwell; the stitched torque is the decision's at every
    sample, the stitched time is strictly increasing, and the power balance holds across segments."""
    m, p, x0 = setup
    run = multi_jump(m, p, duration=0.6, x0=x0, torque=40.0, check_interval=0.07, progress=False)
    assert run.n_jumps == 1 and run.stats["n_segments"] >= 5
    d = run.decisions[0]
    assert d.mode == "two-leg" and d.legs == (0, 5)
    assert 0.3 <= d.t <= 0.3 + 2e-3  # dwell 0.3 s, on the output grid
    assert np.all(np.diff(run.t) > 0) and run.t[-1] == pytest.approx(0.6)
    U = np.array([d.torque(t) for t in run.t])
    assert np.allclose(run.u, U, atol=1e-9)
    assert run.power_balance_relative < 1e-5
    # the cumulative motor work is continuous and equals ∫ −u α̇ dt ≥ 0 while the legs fold
    assert np.all(np.diff(run.motor_work.sum(axis=1)) > -1e-9)
    assert run.summary()["jumps"][0]["took_off"] is False


@pytest.mark.slow
def test_runner_and_simulate_with_the_controller_agree(setup):
    """The same policy evaluated by simulate every 5 ms (zero-order hold) decides at the same time and
    produces the same torque, up to the hold (one chunk per control interval: kept short)."""
    m, p, x0 = setup
    cdt = 0.01
    c = DecisionController(m, p, torque=40.0)
    res = simulate(m, p, x0, c, (0.0, 0.4), control_dt=cdt)
    run = multi_jump(m, p, duration=0.4, x0=x0, torque=40.0, progress=False)
    assert len(c.decisions) == 1 and run.n_jumps == 1
    assert c.decisions[0].t == pytest.approx(run.decisions[0].t, abs=cdt + 1e-3)
    assert c.decisions[0].face == run.decisions[0].face and c.decisions[0].legs == run.decisions[0].legs
    u_run = np.interp(res.t, run.t, run.u[:, 0])
    assert np.max(np.abs(res.u[:, 0] - u_run)) <= 40.0 / 0.5 * (2 * cdt + 1e-3)


def test_multi_jump_refuses_bad_input(setup):
    m, p, x0 = setup
    with pytest.raises(ValueError, match="jumps"):
        multi_jump(m, p, x0=x0, progress=False)
    with pytest.raises(ValueError, match="jumps"):
        multi_jump(m, p, jumps=0, x0=x0, progress=False)
    with pytest.raises(ValueError, match="duration"):
        multi_jump(m, p, duration=float("nan"), x0=x0, progress=False)
    with pytest.raises(ValueError, match="check_interval"):
        multi_jump(m, p, duration=1.0, x0=x0, check_interval=0.0, progress=False)


def test_cli_roll_refuses_bad_face():
    assert main(["roll", "--jumps", "1", "--face", "0,1,9"]) == 2


# ------------------------------------------------------------------------------------------------ slow
@pytest.fixture(scope="module")
def run60(optimal):
    """60 s of jumping and rolling of an imperfect robot (report 4.2 perturbation, seed 3)."""
    m = build_model(et.icosahedron(), "jointed", ground=True)
    p = imperfect_parameters(m, optimal, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PowerBalanceWarning)
        return multi_jump(m, p, duration=60.0, progress=False), m


@pytest.mark.slow
def test_sixty_second_run_completes_and_balances_power(run60):
    run, m = run60
    assert run.t[-1] == pytest.approx(60.0)
    assert run.n_jumps >= 4
    assert run.power_balance_relative < 1e-5
    assert {d.mode for d in run.decisions} <= {"two-leg", "one-leg"}
    # every decision follows the face rule: two-leg exactly on open faces with the face's jumping pair
    for d in run.decisions:
        if d.face_kind == "open":
            assert d.mode == "two-leg" and set(d.legs) == set(m.topology.jumping_pair(d.face))
        else:
            assert d.mode == "one-leg"
    # a jump that came to rest on an open face is followed by a two-leg jump from that face
    for j, d in zip(run.jumps[:-1], run.decisions[1:]):
        if j["landing_face"] is not None:
            assert set(j["landing_face"]) == set(d.face)


@pytest.mark.slow
def test_cli_roll_writes_its_outputs(tmp_path):
    out = tmp_path / "roll"
    assert main(["roll", "--jumps", "2", "--imperfect", "3", "--out", str(out)]) == 0
    s = json.loads((out / "multijump.json").read_text())
    assert s["n_jumps"] == 2 and s["checks"]["power_balance_relative"]["passed"]
    assert (out / "multijump_path.png").stat().st_size > 10_000
    z = np.load(out / "multijump.npz")
    assert z["q"].shape[0] == z["t"].size and np.abs(z["power_residual"]).max() < 1e-3
