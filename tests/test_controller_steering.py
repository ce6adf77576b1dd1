"""Steering by a release delay (report sec. 4.4): releasing one leg of the pair earlier turns the 2-legged
jump to one side, the mirror delay turns it to the other side by the same angle, and no delay keeps the
launch in the pair's symmetry plane."""

import math

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.control import DecisionController
from el_tensegrity.model import build_model
from el_tensegrity.scenarios import rest_state
from el_tensegrity.sim.simulate import simulate


@pytest.fixture(scope="module")
def setup(optimal):
    m = build_model(et.icosahedron(), "jointed", ground=True)
    p = m.parameters(optimal)
    return m, p, rest_state(m, p, (0, 2, 5))


def _launch(setup, delay):
    """Decision on the rest state with ``delay``; the COM velocity once airborne (ballistic from then on)."""
    m, p, x0 = setup
    # a 0.2 s ramp (the report's is 0.5 s) keeps the test short; the steering does not depend on it
    d = DecisionController(m, p, torque=50.0, ramp=0.2, release_delay=delay).decide(0.0, x0[:m.nq])
    res = simulate(m, p, x0, d.table(), (0.0, d.t_end + 0.08), accuracy="legacy")  # rtol 1e-6, atol 1e-9
    assert res.q[-1, 2::3].min() > 0.02, "the robot must be airborne: the COM velocity is then ballistic"
    return d, res.com_vel[-1].copy()


@pytest.fixture(scope="module")
def launches(setup):
    return {delay: _launch(setup, delay) for delay in (0.01, -0.01)}


@pytest.mark.slow
def test_zero_delay_launches_in_the_symmetry_plane(setup, launches):
    """The perfect robot on face {1, 3, 6} is mirror-symmetric about the plane y = 0 that swaps legs 1-7
    and 6-12 (its rest state is placed that way): with both legs released together the launch stays in it."""
    d, v = _launch(setup, 0.0)
    assert d.release[0] == d.release[1]
    assert abs(v[1]) < 1e-6 * np.linalg.norm(v)
    # the delayed launches leave the plane by much more than that
    assert abs(launches[0.01][1][1]) > 1e3 * abs(v[1])


def test_release_delay_turns_the_jump_consistently(launches):
    (dp, vp), (dm, vm) = launches[0.01], launches[-0.01]
    v0 = 0.5 * (vp + vm)  # the mirror images average to the symmetric launch direction
    assert dp.release == pytest.approx((0.2, 0.21)) and dm.release == pytest.approx((0.21, 0.2))

    def turn(v):  # signed angle (deg) from the symmetric launch direction to v, in the ground plane
        return math.degrees(math.atan2(v0[0] * v[1] - v0[1] * v[0], v0[0] * v[0] + v0[1] * v[1]))

    turn_p, turn_m = turn(vp), turn(vm)
    # a 10 ms delay turns the launch by several degrees ...
    assert abs(turn_p) > 2.0
    # ... and the mirror delay by the mirror angle (the reflection y -> -y swaps the two legs), to the
    # integration tolerance (rtol 1e-6: the two runs take their own steps)
    assert turn_m == pytest.approx(-turn_p, abs=1e-4)
    assert vm[0] == pytest.approx(vp[0], rel=1e-5) and vm[2] == pytest.approx(vp[2], rel=1e-5)
    # releasing leg 1-7 (index 0) first turns the launch towards +y for this placement
    assert vp[1] > 0 > vm[1]
