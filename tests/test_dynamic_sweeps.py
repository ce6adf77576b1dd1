"""The dynamic sweeps' jump (``studies.dynamic.JumpSpec``) reports the figures of ``el-tensegrity jump``: the
same protocol from the same rest state gives the same apex, clearance, flight, distances, stored energy and
efficiency — one definition of the jump metrics for ``jump``, ``roll``, ``montecarlo`` and the sweeps."""

import math

import pytest

import el_tensegrity as et
from el_tensegrity.studies.dynamic import JumpSpec, ground_model


@pytest.mark.slow
def test_sweep_record_is_the_jump_metrics_of_the_same_jump(optimal):
    spec = JumpSpec(ramp=0.5, hold=0.0, after_release=0.9)  # the report's protocol: ramp, release at once
    rec = spec(optimal)
    r = et.jump(optimal, model=ground_model("jointed"), ramp=0.5, hold=0.0, after=0.9, static=False)
    m = r.metrics
    assert rec["took_off"] and m["took_off"] and rec["apex_rise_m"] > 0.2
    # the optimal preset settles with its own damping in both: the same rest state, the same integration
    for key in ("rest_com_height_m", "apex_rise_m", "clearance_m", "flight_time_s", "distance_apex_m",
                "distance_landing_m", "take_off_speed_m_s", "take_off_angle_deg", "stored_energy_J", "efficiency",
                "take_off_time_s"):
        assert rec[key] == pytest.approx(m[key], rel=1e-9, abs=1e-12), key
    assert rec["bounces"] == len(m["bounces"])
    # the energy analysis of the sweeps: at the take-off the COM carries ½ m |v|² of the kinetic energy,
    # and U (torsion + cables) differs from the rise of every potential term by gravity and contact
    assert 0 < rec["com_kinetic_at_take_off_J"] < rec["kinetic_at_take_off_J"]
    assert rec["potential_rise_J"] != rec["stored_energy_J"] and math.isfinite(rec["potential_rise_J"])
    to = m["budget"]["take_off"]["dissipated_J"]
    rel = m["budget"]["release"]["dissipated_J"]
    for k, v in to.items():
        assert rec[f"dissipated_to_take_off_{k}_J"] == pytest.approx(v - rel[k], abs=1e-12)
