"""Dynamic studies (report ch. 3): damping ratios mapped through each member's effective mass, and the
sweep script of figs 3.3–3.8 in its quick mode (slow)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.model import build_model
from el_tensegrity.studies.dynamic import critical_damping, params_with_damping_ratios

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def lumped_ground():
    return build_model(et.icosahedron(), "lumped", ground=False)


def test_effective_masses_of_lumped_legs_match_the_free_rod(lumped_ground, optimal):
    """A lumped leg is a free uniform rod of mass m (M̃ = m/6 [[2, 1], [1, 2]], so (M̃⁻¹)_aa = 4/m and
    (M̃⁻¹)_ab = −2/m).  A cable joins ends of two different free rods: 1/m_eff = 4/m + 4/m, m_eff = m/8.  The
    joint angle is α = 2 asin(d / 2l) of the rod's own end distance d, whose gradient is ∓e at its two ends:
    1/I_eff = (dα/dd)² (4/m + 4/m + 2·2/m) = 12/(m l² cos²(α/2)), I_eff = m l² cos²(α/2) / 12."""
    m = lumped_ground
    cd = critical_damping(m, optimal)
    m_leg = optimal.leg_mass_kg
    assert np.allclose(cd["cable_m_eff_kg"], m_leg / 8, rtol=1e-9)
    p = m.parameters(optimal)
    q0 = m.reference_configuration(p)
    alpha = m["joint_angles"](q0, p).full().ravel()
    l_half = optimal.half_bar_length_m
    assert np.allclose(cd["joint_I_eff_kgm2"], m_leg * l_half ** 2 * np.cos(alpha / 2) ** 2 / 12, rtol=1e-9)
    k, kappa = optimal.cable_stiffness_N_per_m, optimal.joint_stiffness_Nm_per_rad
    assert cd["cable_c_crit"] == pytest.approx(2 * math.sqrt(k * m_leg / 8))
    assert np.allclose(cd["joint_c_crit_Nms_per_rad"], 2 * np.sqrt(kappa * cd["joint_I_eff_kgm2"]))


def test_jointed_cable_mass_is_the_light_end_node(optimal):
    """With rigid half-bars hinged at free joints the cable coordinate moves mostly the end nodes: its
    effective mass is far below the lumped m/8 and close to a bar's share at the end (m_bar/6 per half-bar
    rod end ~ 7.5 g; the ~450 Hz end-node modes of docs/simulation.md)."""
    m = build_model(et.icosahedron(), "jointed", ground=False)
    cd = critical_damping(m, optimal)
    assert np.ptp(cd["cable_m_eff_kg"]) < 1e-9  # all 24 cables are equivalent by symmetry
    assert 0.005 < cd["cable_m_eff_kg"][0] < 0.012


def test_params_with_damping_ratios(lumped_ground, optimal):
    cd = critical_damping(lumped_ground, optimal)
    P = params_with_damping_ratios(lumped_ground, optimal, cable=3.0, joint=0.5)
    assert P.cable_damping_Ns_per_m == pytest.approx(3.0 * cd["cable_c_crit"])
    assert P.joint_damping_Nms_per_rad == pytest.approx(0.5 * cd["joint_c_crit"])
    assert params_with_damping_ratios(lumped_ground, optimal) == optimal
    with pytest.raises(ValueError, match="cable"):
        params_with_damping_ratios(lumped_ground, optimal, cable=-1.0)


@pytest.mark.slow
def test_chapter3_script_quick_mode(tmp_path):
    out = tmp_path / "fig"
    r = subprocess.run([sys.executable, str(ROOT / "derivations" / "report_figures_ch3.py"), "--quick",
                        "--skip-fidelity", "--out", str(out)], capture_output=True, text=True, cwd=ROOT,
                       env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())}, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    data = json.loads((out / "dynamics_ch3.json").read_text())
    recs = data["sweeps"]["fig3_4"]["records"]
    assert [rec["joint_stiffness_Nm_per_rad"] for rec in recs] == [35.0, 50.0]
    assert all(rec["error"] is None for rec in recs)
    # report fig 3.4: a stiffer joint stores less energy at 50 N·m and jumps lower
    assert recs[0]["apex_rise_m"] > recs[1]["apex_rise_m"] > 0
    assert (out / "dynamics_fig3_4.png").stat().st_size > 10_000
