"""The MJCF export (el_tensegrity.codegen.mjcf, ``el-tensegrity export --format mjcf``).

Without MuJoCo: the XML's structure and every number that maps a model parameter.  With the optional
``mujoco`` package (``pip install 'el_tensegrity[mujoco]'``): the state conversion, the kinetic and potential
energy, a passive motion in free space and the rest state on the ground against this project's model, each
within a tolerance stated (and explained) at the test.

What is compared is this project's model *with the roll springs removed* (``roll_stiffness = roll_damping =
0``): MuJoCo cannot represent them (docs/export.md), so that is the robot the MJCF describes.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.codegen import mjcf as X
from el_tensegrity.fixtures import perturbed_state
from el_tensegrity.sim.integrate import integrate

NO_ROLL = ("roll_stiffness", "roll_damping")


def _free_roll(model, params, **extra):
    over = {k: np.zeros(model.topology.n_legs) for k in NO_ROLL}
    over.update(extra)
    return model.parameters(params, overrides=over)


@pytest.fixture(scope="module")
def robot():
    return et.build_model(ground=True)


@pytest.fixture(scope="module")
def free_robot():
    return et.build_model()


# ---------------------------------------------------------------------------------------------- structure
def test_mjcf_structure_maps_every_parameter(robot, tmp_path):
    params = et.preset("optimal")
    man = et.export(robot, tmp_path / "m", params, format="mjcf")
    root = ET.parse(tmp_path / "m" / "robot.xml").getroot()
    assert root.tag == "mujoco" and root.find("compiler").get("angle") == "radian"
    vals = robot.layout.unpack(robot.parameters(params))
    t = robot.topology
    bodies = root.findall(".//body")
    assert [b.get("name") for b in bodies] == [f"leg{k + 1}{s}" for k in range(6) for s in "ab"]
    assert len(root.findall(".//freejoint")) == 6
    # masses: the model's total mass, split evenly between the half-bars
    masses = [float(b.find("inertial").get("mass")) for b in bodies]
    assert sum(masses) == pytest.approx(np.sum(vals["leg_bar_mass"]) + np.sum(vals["attached_mass"]), rel=1e-14)
    assert masses[0] == pytest.approx(vals["leg_bar_mass"][0] / 2 + vals["attached_mass"][0] / 2, rel=1e-14)
    q = np.array(man["rest_pose"]["q"]).reshape(-1, 3)
    for k, (i, j) in enumerate(t.legs):
        hinge = root.find(f".//joint[@name='leg{k + 1}']")
        n, alpha0 = X.hinge_frame(q[i], q[robot.n_end + k], q[j])
        assert alpha0 == pytest.approx(man["mapping"]["alpha0"][k], abs=1e-15)
        assert float(hinge.get("stiffness")) == vals["joint_stiffness"][k]
        assert float(hinge.get("springref")) == pytest.approx(alpha0 - vals["rest_angle"][k], abs=1e-15)
        lo, hi = map(float, hinge.get("range").split())
        assert (alpha0 - hi, alpha0 - lo) == pytest.approx((vals["joint_min"][0], vals["joint_max"][0]), abs=1e-15)
        assert float(hinge.get("damping")) == vals["joint_damping"][k]
        assert np.allclose(np.array(hinge.get("axis").split(), float), n, atol=1e-15)
    tendons = root.findall("./tendon/spatial")
    assert len(tendons) == t.n_cables == 24
    for c, ten in enumerate(tendons):
        assert ten.get("springlength").split()[0] == "0"  # MuJoCo's cable: pull-only beyond l0
        assert float(ten.get("springlength").split()[1]) == vals["cable_rest_length"][c]
        assert float(ten.get("stiffness")) == vals["cable_stiffness"][c]
        assert float(ten.get("damping")) == vals["cable_damping"][c]
        i, j = t.cables[c]
        assert [s.get("site") for s in ten.findall("site")] == [robot.node_names[i], robot.node_names[j]]
    motors = root.findall("./actuator/motor")
    assert [m.get("joint") for m in motors] == [f"leg{k + 1}" for k in range(6)]
    assert all(m.get("ctrlrange") == "-50 50" for m in motors)
    ground = root.find(".//geom[@name='ground']")
    assert ground.get("type") == "plane" and float(ground.get("friction").split()[0]) == params.friction_mu_s
    spheres = [g for g in root.iter("geom") if g.get("type") == "sphere"]
    assert sorted(g.get("name") for g in spheres) == sorted(f"{n}_contact" for n in robot.node_names)
    assert man["parameters"]["not_represented"] == list(NO_ROLL)
    # without ground: no plane, no collisions at all
    man = et.export(et.build_model(), tmp_path / "free", params, format="mjcf")
    root = ET.parse(tmp_path / "free" / "robot.xml").getroot()
    assert root.find(".//geom[@name='ground']") is None
    assert all(g.get("contype") in (None, "0") for g in root.iter("geom") if g.get("type") == "sphere")


def test_contact_solref_is_the_linearised_hunt_crossley_stiffness(robot):
    vals = robot.layout.unpack(robot.parameters(et.preset("optimal")))
    m = 3.97
    tau, zeta = X.contact_solref(vals, m)
    k, n, g = vals["ground_stiffness"][0], vals["ground_exponent"][0], vals["gravity"][0]
    delta = (m * g / 3 / k) ** (1 / n)  # the static penetration under a third of the weight
    k_lin = n * k * delta ** (n - 1)
    # MuJoCo's soft-constraint stiffness per unit mass 1/(d² τ² ζ²) equals k_lin / (m/3)
    assert 1 / (0.95 * tau * zeta) ** 2 == pytest.approx(k_lin / (m / 3), rel=1e-12)
    assert zeta == 1.0 and 2e-3 < tau < 1e-2


def test_mjcf_refuses_bad_input(robot):
    p = robot.parameters(et.preset("optimal"))
    q = robot.reference_configuration(p)
    with pytest.raises(ValueError, match="contact_radius = 0 is not allowed"):
        X.mjcf_model(robot, p, q, contact_radius=0)
    with pytest.raises(ValueError, match="integrator = 'rk45' is not allowed"):
        X.mjcf_model(robot, p, q, integrator="rk45")
    with pytest.raises(ValueError, match="q has 3 entries, expected nq = 54"):
        X.mjcf_model(robot, p, np.zeros(3))
    with pytest.raises(ValueError, match="axial_inertia_scale = 0 is not allowed"):
        X.mjcf_model(robot, p, q, axial_inertia_scale=0)


# ---------------------------------------------------------------------------------------------- MuJoCo
@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco", reason="MuJoCo is not installed (pip install 'el_tensegrity[mujoco]'): "
                                                "the MJCF is checked for structure only")


@pytest.fixture(autouse=True)
def _mujoco_log_in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory on warnings


def _load(mujoco, model, p, q, **kw):
    xml, mapping = X.mjcf_model(model, p, q, torque_limit=50.0, **kw)
    mm = mujoco.MjModel.from_xml_string(xml)
    return mm, mujoco.MjData(mm), mapping


def _sites(mujoco, mm, d, model):
    names = [mm.site(i).name for i in range(mm.nsite)]
    q = X.q_from_sites(model, names, d.site_xpos)
    vel, res = {}, np.zeros(6)
    for i, nm in enumerate(names):
        mujoco.mj_objectVelocity(mm, d, mujoco.mjtObj.mjOBJ_SITE, i, res, 0)
        vel[nm] = res[3:].copy()
    return q, np.concatenate([vel[nm] for nm in model.node_names])


def test_state_conversion_and_energies(mujoco, free_robot):
    """MuJoCo at ``mujoco_state(q, v)`` has its sites at q moving with v, its tendons as long as the cables,
    the model's joint angles, and — with (almost) no axial inertia, as the model's thin rods — the model's
    kinetic and elastic energy (axial inertia scaled by 1e-6: smaller fails MuJoCo's positive-eigenvalue check
    after rounding).  With the solid bar's axial inertia (default) the kinetic energy is higher by
    the bars' spin about their own axis: 0.1–0.3 % here."""
    m = free_robot
    p = _free_roll(m, et.preset("optimal"))
    q, v = perturbed_state(m, p, seed=2, scale=0.003, speed=0.3, compress=0.97)
    qref = m.reference_configuration(p)
    for scale in (1e-6, 1.0):
        mm, d, mp = _load(mujoco, m, p, qref, axial_inertia_scale=scale)
        mm.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        d.qpos[:], d.qvel[:] = X.mujoco_state(m, qref, q, v)
        mujoco.mj_forward(mm, d)
        qs, vs = _sites(mujoco, mm, d, m)
        assert np.max(np.abs(qs - q)) < 1e-14 and np.max(np.abs(vs - v)) < 1e-13
        assert np.max(np.abs(d.ten_length - m["cables"](q, v, p)[0].full().ravel())) < 1e-14
        hinge = [mm.joint(f"leg{k + 1}").qposadr[0] for k in range(6)]
        alpha = m["joint_angles"](q, p).full().ravel()
        assert np.max(np.abs(np.array(mp["alpha0"]) - d.qpos[hinge] - alpha)) < 1e-14
        E = m["energy"](q, v, p)
        T, V = float(E[0]), float(E[1] + E[2] + E[3])  # kinetic; gravity + cables + torsion springs
        assert d.energy[0] == pytest.approx(V, rel=1e-9)
        if scale < 1e-3:
            assert d.energy[1] == pytest.approx(T, rel=1e-6)  # the remaining 1e-6 of the axial inertia
        else:
            assert 1e-4 < d.energy[1] / T - 1 < 1e-2


def _passive_error(mujoco, model, p, q, v, T, dt, **kw):
    """Max node-position difference (m) between MuJoCo (RK4, step dt) and IDAS on the model (rtol 1e-11)
    at 10 samples over T."""
    tr = integrate(model, np.r_[q, v], p, np.linspace(0, T, 11), rtol=1e-11, atol=1e-12)
    mm, d, _ = _load(mujoco, model, p, q, integrator="RK4", timestep=dt, **kw)
    d.qpos[:], d.qvel[:] = X.mujoco_state(model, q, q, v)
    names = [mm.site(i).name for i in range(mm.nsite)]
    err = 0.0
    for k in range(1, 11):
        while d.time < tr.t[k] - 1e-12:
            mujoco.mj_step(mm, d)
        mujoco.mj_kinematics(mm, d)
        err = max(err, float(np.max(np.abs(X.q_from_sites(model, names, d.site_xpos) - tr.x[k, :model.nq]))))
    return err


def test_passive_motion_in_free_space_matches_the_model(mujoco, free_robot):
    """50 ms of passive motion of the free robot from a perturbed, moving state (legs inside their stops,
    barrier off: MuJoCo's limit is a constraint that is inactive there):

    * undamped, thin rods (axial inertia → 0): the same equations, node positions within 1e-7 m
      (measured 4.3e-9 m; RK4 at 10 µs vs IDAS at rtol 1e-11);
    * with the cable and joint damping: within 2e-5 m (measured 3.8e-6 m) — MuJoCo's cable tension
      S (1 + D/√(S² + D²)) equals this project's S + D only to first order in the damping force D;
    * with the solid bars' axial inertia ½ m r² (the default; the model's thin rods have none, and it adds
      0.1–0.3 % to the kinetic energy of these states): within 3e-4 m (measured 7.5e-5 m).
    """
    m = free_robot
    params = et.preset("optimal")
    undamped = _free_roll(m, params, limit_energy=0.0)
    undamped = m.undamped(undamped)
    q, v = perturbed_state(m, undamped, seed=1, scale=0.003, speed=0.3, compress=0.97)
    assert _passive_error(mujoco, m, undamped, q, v, 0.03, 1e-5, axial_inertia_scale=1e-6) < 1e-7
    damped = _free_roll(m, params, limit_energy=0.0)
    assert _passive_error(mujoco, m, damped, q, v, 0.03, 1e-5, axial_inertia_scale=1e-6) < 2e-5
    assert _passive_error(mujoco, m, damped, q, v, 0.03, 1e-5) < 3e-4


def test_rest_state_on_the_ground_matches_the_statics(mujoco, robot):
    """The MJCF built at the project's static equilibrium on the rest face (penalty ground, no roll springs)
    stays there in MuJoCo with its default options (implicitfast, 0.2 ms): after 2 s the joint angles are
    within 0.01° (measured 0.003°), the cables within 0.05 mm (0.02 mm), the horizontal node positions within
    1 mm (0.2 mm) and the COM height within 0.5 mm (+0.2 mm: MuJoCo's soft contact sinks 0.08 mm into the
    plane, the Hunt–Crossley law 0.28 mm)."""
    from el_tensegrity.statics.formfind import solve_equilibrium

    params = et.preset("optimal")
    zero = {k: np.zeros(6) for k in NO_ROLL}
    eq = solve_equilibrium(params, bc="contact", overrides=zero, model=robot)
    assert eq.status == "converged"
    p = robot.parameters(params, overrides=zero)
    r = float(robot.layout.unpack(p)["bar_radius"][0])
    q0 = eq.q.reshape(-1, 3) + [0.0, 0.0, r]  # the contact spheres rest where the nodes did
    mm, d, _ = _load(mujoco, robot, p, q0.ravel())
    while d.time < 2.0:
        mujoco.mj_step(mm, d)
    q, _ = _sites(mujoco, mm, d, robot)
    q = (q.reshape(-1, 3) - [0.0, 0.0, r]).ravel()
    dalpha = np.degrees(np.abs(robot["joint_angles"](q, p).full().ravel() - np.radians(eq.joint_angles_deg)))
    dcable = np.abs(robot["cables"](q, 0 * q, p)[0].full().ravel() - eq.cable_lengths_m)
    dcom = float(robot["com"](q, 0 * q, p)[0][2]) - eq.com_height_m
    dxy = np.abs(q.reshape(-1, 3)[:, :2] - eq.q.reshape(-1, 3)[:, :2])
    assert dalpha.max() < 0.01 and dcable.max() < 5e-5 and dxy.max() < 1e-3, (dalpha.max(), dcable.max(), dxy.max())
    assert 0 < dcom < 5e-4, dcom
    touching = sorted(mm.geom(int(g)).name for c in range(d.ncon) for g in (d.contact.geom1[c], d.contact.geom2[c])
                      if mm.geom(int(g)).name != "ground")
    assert touching == sorted(f"{robot.node_names[i]}_contact" for i in eq.grounded_nodes)


@pytest.mark.slow
def test_drop_onto_the_ground_follows_the_simulation(mujoco, robot):
    """A 1 cm drop onto the rest face (the statics' equilibrium lifted, no roll springs), 0.3 s: impact,
    bounce and the structure's oscillation.  MuJoCo (default options) against IDAS on the model (rtol 1e-7):
    COM height within 2 mm (measured 0.8 mm), node positions within 6 mm (3.0 mm), joint angles within 0.5°
    (0.26°).  The differences are the contact laws (soft constraint vs Hunt–Crossley, friction μ_s without the
    Stribeck drop, no Hunt–Crossley damping), so they grow with each impact."""
    from el_tensegrity.statics.formfind import solve_equilibrium

    params = et.preset("optimal")
    zero = {k: np.zeros(6) for k in NO_ROLL}
    eq = solve_equilibrium(params, bc="contact", overrides=zero, model=robot)
    p = robot.parameters(params, overrides=zero)
    r = float(robot.layout.unpack(p)["bar_radius"][0])
    q0 = (eq.q.reshape(-1, 3) + [0.0, 0.0, 0.01]).ravel()
    t = np.linspace(0.0, 0.3, 31)
    tr = integrate(robot, np.r_[q0, np.zeros(robot.nq)], p, t, rtol=1e-7, atol=1e-9)
    mm, d, _ = _load(mujoco, robot, p, (q0.reshape(-1, 3) + [0.0, 0.0, r]).ravel())
    names = [mm.site(i).name for i in range(mm.nsite)]

    def com_z(q):
        return float(robot["com"](q, 0 * q, p)[0][2])

    worst = {"com": 0.0, "node": 0.0, "alpha": 0.0}
    for k in range(1, t.size):
        while d.time < t[k] - 1e-12:
            mujoco.mj_step(mm, d)
        q = (X.q_from_sites(robot, names, d.site_xpos).reshape(-1, 3) - [0.0, 0.0, r]).ravel()
        ours = tr.x[k, :robot.nq]
        worst["com"] = max(worst["com"], abs(com_z(q) - com_z(ours)))
        worst["node"] = max(worst["node"], float(np.max(np.abs(q - ours))))
        da = robot["joint_angles"](q, p).full().ravel() - robot["joint_angles"](ours, p).full().ravel()
        worst["alpha"] = max(worst["alpha"], float(np.degrees(np.max(np.abs(da)))))
    assert com_z(tr.x[10, :robot.nq]) < com_z(q0) - 0.005  # it did fall and hit the ground
    assert worst["com"] < 2e-3 and worst["node"] < 6e-3 and worst["alpha"] < 0.5, worst
