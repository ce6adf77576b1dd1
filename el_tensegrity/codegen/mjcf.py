r"""The robot as a MuJoCo model (MJCF): what maps to what, and the state conversion both ways.

:func:`mjcf_model` writes the MJCF text of a ``jointed`` model at a configuration ``q`` (the bodies' poses
at ``qpos0``) with the parameter vector ``p``; :func:`export_mjcf` writes it into an export directory with
a manifest (called by :func:`el_tensegrity.codegen.export.export` with ``format="mjcf"``).  Nothing here
imports ``mujoco``: the text is plain XML, and the tests load it with MuJoCo when it is installed.

Mapping (docs/export.md has the table and what differs)
-------------------------------------------------------
* **half-bar** ``leg<k>a`` (end node i → joint), ``leg<k>b`` (joint → end node j): one body each, ``a`` with a
  free joint, ``b`` its child; a capsule of the bar radius; an explicit ``<inertial>`` with this project's
  mass model: the uniform half-rod (``leg_bar_mass/2``, plus ``attached_mass/2`` when
  ``attached_uniform = 1``) and the point mass ``attached_mass/2`` at ``attached_offset`` from the joint, so
  mass, centre of mass and the inertia across the bar equal the model's.  About its own axis a thin rod
  has no inertia; MuJoCo needs some, so the bar gets a solid cylinder's ``½ m r²`` (``bar_radius``) times
  ``axial_inertia_scale``.
  A **bar** (rigid member) is one body with a free joint.
* **joint** ``leg<k>``: a hinge at the joint node about ``n = (n_J − n_i) × (n_j − n_J)`` (the bend plane's
  normal), so ``θ = α₀ − α`` (α₀ the interior angle at ``qpos0``; positive θ closes the joint, as a positive
  motor torque does here).  The torsion spring ½κ(α_r − α)² is ``stiffness = κ`` with
  ``springref = α₀ − α_r``; the joint damping ``damping``; the stop barrier (eq 6.1) is the hinge's
  ``range = [α₀ − α_max, α₀ − α_min]`` (``limited``), a MuJoCo soft constraint.
* **motor** ``u_leg<k>``: ``<motor joint="leg<k>" gear="1">`` with ``ctrlrange = ±motor_torque_limit``.
* **cable** ``c<i>-<j>``: a spatial tendon between the sites of its end nodes with ``stiffness = k``,
  ``damping = c`` and ``springlength = "0 l₀"``: MuJoCo's spring dead band, so the spring force is zero
  while the length is below ``l₀`` and ``k (l − l₀)`` (pulling) above it — the tension-only law of eq 2.2.
  MuJoCo ≥ 4.1 treats such a tendon as a *cable*: spring S and damper D combine into the pull-only tension
  ``S (1 + D/√(S² + D²))``, which is this project's ``S + D`` (damping only while taut) to first order in
  D/S (older MuJoCo applied the damping also while slack).  A model built with ``cable_law="smooth"`` is
  exported with this exact switch.
* **ground** (``model.ground``): a plane at z = 0 touched by a sphere of ``contact_radius`` at every node
  (end nodes and joints, the model's contact points); friction ``μ_s``; ``solref`` from the Hunt–Crossley
  stiffness linearised at the static load, critically damped (:func:`contact_solref`).  **Member contact**
  (``model.member_contact``): the capsules of different members collide with each other.
* **roll**: MuJoCo has no element for a spring on the rotation of a leg's bend plane about its chord
  (measured from the outward direction set by the parallel partner), so the MJCF robot rolls freely: it
  is this project's model with ``roll_stiffness = roll_damping = 0`` (:data:`DROPPED`).

Sites ``n01`` … (end nodes) and ``j1`` … (joints) sit at the model's nodes, so ``q`` is the sites'
positions in ``model.node_names`` order (:func:`q_from_sites`); :func:`mujoco_state` gives ``qpos, qvel``
for a model state ``(q, v)`` (the bodies' orientations from the half-bar directions and the bend plane).
"""

from __future__ import annotations

import math
import time
from xml.sax.saxutils import quoteattr

import numpy as np

__all__ = ["mjcf_model", "export_mjcf", "mujoco_state", "q_from_sites", "contact_solref", "DROPPED",
           "MJCF_FILE", "hinge_frame"]

MJCF_FILE = "robot.xml"
#: Parameter entries the MJCF cannot represent (they are taken as zero there).
DROPPED = ("roll_stiffness", "roll_damping")


def _f(x) -> str:
    return f"{float(x):.17g}"


def _v(x) -> str:
    return " ".join(_f(c) for c in np.asarray(x, float).ravel())


def _check_model(model):
    if model.fidelity != "jointed" and model.topology.n_legs:
        raise ValueError(f"fidelity = {model.fidelity!r} is not allowed for the MJCF export: a MuJoCo leg is two "
                         f"bodies joined by a hinge, the 'jointed' model (build_model(..., 'jointed'))")


# ---------------------------------------------------------------------------------------------- inertia
def _rod_point_inertia(a, b, m_rod, m_point, s_point, radius, axial_scale):
    """(mass, COM, 3×3 inertia about the COM, world axes) of a uniform thin rod a→b of mass ``m_rod`` and a
    point mass ``m_point`` at ``a + s_point (b − a)``; about the axis the rod gets ``axial_scale`` times a
    solid cylinder's ``½ m_rod radius²`` (a thin rod has none; MuJoCo needs a positive inertia)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = np.linalg.norm(b - a)
    e = (b - a) / L
    mid, pt = 0.5 * (a + b), a + s_point * (b - a)
    m = m_rod + m_point
    c = (m_rod * mid + m_point * pt) / m
    P = np.eye(3) - np.outer(e, e)
    I = m_rod * L ** 2 / 12.0 * P + axial_scale * 0.5 * m_rod * radius ** 2 * np.outer(e, e)
    for mi, xi in ((m_rod, mid), (m_point, pt)):
        d = xi - c
        I = I + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, I


def _inertial(m, c, I, origin) -> str:
    full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    return f'<inertial pos="{_v(c - origin)}" mass="{_f(m)}" fullinertia="{_v(full)}"/>'


# ---------------------------------------------------------------------------------------------- contact
def contact_solref(vals: dict, total_mass: float, n_support: int = 3) -> tuple[float, float]:
    """MuJoCo ``solref = (timeconst, dampratio)`` for the ground, from the Hunt–Crossley law
    ``F = k δⁿ (1 + c δ̇)`` (``ground_stiffness``, ``ground_exponent``).

    Stiffness: linearised at the static load of one of ``n_support`` supporting nodes, ``N = m g / n``,
    ``δ = (N/k)^{1/n}``, ``k_lin = n k δ^{n−1}``, with the mass ``m / n`` per node: ``ω = √(k_lin n / m)``.
    MuJoCo's soft constraint has the stiffness ``1/(d² τ² ζ²)`` per unit mass (impedance ``d`` ≈ 0.95), so
    ``τ = 1/(d ω ζ)``.  Damping ratio ζ = 1 (MuJoCo's default): the Hunt–Crossley damping ``c`` (a linearised
    ratio of about 0.02 at rest, 0.13 matched to its restitution at 0.5 m/s) is not represented, because with
    such ratios MuJoCo's soft contacts kept the resting robot vibrating and creeping over the ground at a
    0.2 ms step (measured; docs/export.md).  A linearisation: MuJoCo's contact is a soft constraint, not
    this force law.
    """
    k, n = float(vals["ground_stiffness"][0]), float(vals["ground_exponent"][0])
    g = float(vals["gravity"][0])
    N = total_mass * g / n_support
    delta = (N / k) ** (1.0 / n)
    k_lin = n * k * delta ** (n - 1.0)
    omega = math.sqrt(k_lin * n_support / total_mass)
    zeta = 1.0
    return 1.0 / (0.95 * omega * zeta), zeta


# ---------------------------------------------------------------------------------------------- geometry
def hinge_frame(a, J, b):
    """``(n, α)`` of a leg with end nodes a, b and joint J: the hinge axis ``n`` (unit bend-plane normal,
    ``(J − a) × (b − J)``) and the interior angle α (rad)."""
    u, w = np.asarray(a, float) - J, np.asarray(b, float) - J
    n = np.cross(J - a, b - J)
    s = np.linalg.norm(n)
    if s < 1e-12 * np.linalg.norm(u) * np.linalg.norm(w):
        raise ValueError("a straight leg has no bend plane (hinge axis undefined); give a bent configuration q")
    return n / s, math.atan2(s, float(u @ w))


def _nodes(model, q):
    q = np.asarray(q, float).ravel()
    if q.size != model.nq:
        raise ValueError(f"q has {q.size} entries, expected nq = {model.nq} (model.node_names × xyz)")
    if not np.all(np.isfinite(q)):
        raise ValueError("q contains NaN or inf")
    return q.reshape(-1, 3)


# ---------------------------------------------------------------------------------------------- the MJCF
def mjcf_model(model, p, q, *, contact_radius: float | None = None, timestep: float = 2e-4,
               integrator: str = "implicitfast", torque_limit: float | None = None,
               axial_inertia_scale: float = 1.0, name: str | None = None) -> tuple[str, dict]:
    """``(xml, mapping)``: the MJCF text of ``model`` at configuration ``q`` with parameter vector ``p``, and
    the names of its bodies, joints, sites, tendons and actuators per model element (module docstring).

    ``contact_radius`` (m): the spheres at the nodes that touch the ground (default ``bar_radius``; the
    model's nodes touch at their centre, so MuJoCo heights are higher by this radius).  ``timestep`` (s) and
    ``integrator`` go to ``<option>``; ``torque_limit`` (N·m, ``Params.motor_torque_limit_Nm``) to every
    motor's ``ctrlrange``.  ``axial_inertia_scale`` multiplies the bars' inertia about their own axis,
    ``½ m r²`` (1: a solid bar of ``bar_radius``; this project's thin rods have none, the limit 0 — keep it
    positive: with ground friction acting at the contact spheres' surface a bar without axial inertia spins
    up without bound).
    """
    _check_model(model)
    X = _nodes(model, q)
    vals = model.layout.unpack(p)
    t = model.topology
    r = float(vals["bar_radius"][0])
    rc = r if contact_radius is None else float(contact_radius)
    _check_mjcf_options(contact_radius, rc, timestep, axial_inertia_scale, integrator)
    total_mass = float(np.sum(vals["leg_bar_mass"]) + np.sum(vals["attached_mass"]) + np.sum(vals["bar_mass"]))
    member = "contype=\"2\" conaffinity=\"2\"" if model.member_contact else "contype=\"0\" conaffinity=\"0\""
    mu = float(vals["mu_s"][0])
    mapping = {"bodies": {}, "joints": {}, "hinges": {}, "sites": {}, "tendons": [], "actuators": [],
               "alpha0": [], "legs": list(t.leg_labels)}
    out = []
    w = out.append
    w(f'<mujoco model={quoteattr(name or getattr(t, "name", "tensegrity"))}>')
    w("  <!-- generated by el_tensegrity (el_tensegrity.codegen.mjcf); angles in rad; SI units -->")
    w('  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>')
    w(f'  <option timestep="{_f(timestep)}" integrator="{integrator}" gravity="0 0 {_f(-vals["gravity"][0])}"'
      f' cone="elliptic"/>')
    w('  <visual><global offwidth="1280" offheight="960"/></visual>')
    w("  <default>")
    w(f'    <geom type="capsule" size="{_f(r)}" rgba="0.25 0.25 0.28 1" {member} friction="{_f(mu)} 0.005 0.0001"/>')
    w(f'    <site size="{_f(r * 0.6)}" rgba="0.9 0.6 0.1 1"/>')
    w('    <tendon width="0.001" rgba="0.8 0.1 0.1 1"/>')
    w("  </default>")
    w("  <worldbody>")
    solref = None
    if model.ground:
        solref = contact_solref(vals, total_mass)
        mapping["ground_solref"] = list(solref)
        w('    <light pos="0 0 3" dir="0 0 -1" directional="true"/>')
        w(f'    <geom name="ground" type="plane" size="0 0 0.05" rgba="0.8 0.85 0.9 1" contype="0" conaffinity="1"'
          f' condim="3" friction="{_f(mu)} 0.005 0.0001" solref="{_f(solref[0])} {_f(solref[1])}"/>')

    def sphere(node, pos, indent):
        return _contact_sphere(node, pos, indent, rc, mu, solref)

    _mjcf_legs(w, mapping, model, X, vals, r, axial_inertia_scale, sphere)
    _mjcf_bars(w, mapping, model, X, vals, r, axial_inertia_scale, sphere)
    w("  </worldbody>")
    _mjcf_tendons(w, mapping, model, vals)
    _mjcf_actuators(w, mapping, model, torque_limit)
    w("</mujoco>")
    return "\n".join(out) + "\n", mapping


def _check_mjcf_options(contact_radius, rc, timestep, axial_inertia_scale, integrator) -> None:
    """Clear errors for the MJCF writer's numeric and named options."""
    if not (rc > 0 and math.isfinite(rc)):
        raise ValueError(f"contact_radius = {contact_radius!r} is not allowed: must be a positive length (m)")
    if not (timestep > 0 and math.isfinite(timestep)):
        raise ValueError(f"timestep = {timestep!r} is not allowed: must be positive (s)")
    if not (axial_inertia_scale > 0 and math.isfinite(axial_inertia_scale)):
        raise ValueError(f"axial_inertia_scale = {axial_inertia_scale!r} is not allowed: must be positive")
    if integrator not in ("Euler", "RK4", "implicit", "implicitfast", "discrete"):
        raise ValueError(f"integrator = {integrator!r} is not allowed: choose Euler, RK4, implicit, implicitfast or discrete")


def _contact_sphere(node, pos, indent, rc, mu, solref) -> str:
    """A ground-contact sphere of radius ``rc`` (m) at a node; ``solref`` = (time constant, damping ratio) of
    the ground, or None without ground (the sphere then collides with nothing)."""
    touch = 'contype="1" conaffinity="0" condim="3"' if solref is not None else 'contype="0" conaffinity="0"'
    return (f'{indent}<geom name="{node}_contact" type="sphere" size="{_f(rc)}" pos="{_v(pos)}" '
            f'{touch} friction="{_f(mu)} 0.005 0.0001" rgba="0.1 0.1 0.1 1"'
            + (f' solref="{_f(solref[0])} {_f(solref[1])}"/>' if solref is not None else "/>"))


def _mjcf_legs(w, mapping, model, X, vals, r, axial_inertia_scale, sphere) -> None:
    """Each leg: half-bar A (free body at its end node) carrying half-bar B through the hinge with the
    torsion spring (stiffness, spring reference α₀ − α_rest, damping) and the joint-stop range."""
    t = model.topology
    names = list(model.node_names)
    for k, (i, j) in enumerate(t.legs):
        Jn = model.n_end + k
        a, Jp, b = X[i], X[Jn], X[j]
        n_axis, alpha0 = hinge_frame(a, Jp, b)
        lh = float(vals["half_bar_length"][k])
        uni = float(vals["attached_uniform"][0])
        att, bar = float(vals["attached_mass"][k]), float(vals["leg_bar_mass"][k])
        s = 1.0 - float(vals["attached_offset"][k]) / lh  # point mass: this fraction of the way end → joint
        ar, br = f"leg{k + 1}a", f"leg{k + 1}b"
        mapping["bodies"][ar] = {"leg": t.leg_labels[k], "from": names[i], "to": names[Jn]}
        mapping["bodies"][br] = {"leg": t.leg_labels[k], "from": names[Jn], "to": names[j]}
        mapping["joints"][f"{ar}_free"] = {"body": ar, "type": "free"}
        mapping["hinges"][f"leg{k + 1}"] = {"leg": t.leg_labels[k], "axis": n_axis.tolist(), "alpha0": alpha0}
        mapping["alpha0"].append(alpha0)
        mA = _rod_point_inertia(a, Jp, bar / 2 + uni * att / 2, (1 - uni) * att / 2, s, r, axial_inertia_scale)
        mB = _rod_point_inertia(b, Jp, bar / 2 + uni * att / 2, (1 - uni) * att / 2, s, r, axial_inertia_scale)
        kap, ar_rest = float(vals["joint_stiffness"][k]), float(vals["rest_angle"][k])
        lo, hi = alpha0 - float(vals["joint_max"][0]), alpha0 - float(vals["joint_min"][0])
        w(f'    <body name="{ar}" pos="{_v(a)}">')
        w(f'      <freejoint name="{ar}_free"/>')
        w(f"      {_inertial(*mA, a)}")
        w(f'      <geom name="{ar}_bar" fromto="0 0 0 {_v(Jp - a)}"/>')
        w(f'      <site name="{names[i]}" pos="0 0 0"/>')
        w(sphere(names[i], np.zeros(3), "      "))
        w(f'      <body name="{br}" pos="{_v(Jp - a)}">')
        w(f'        <joint name="leg{k + 1}" type="hinge" pos="0 0 0" axis="{_v(n_axis)}" stiffness="{_f(kap)}"'
          f' springref="{_f(alpha0 - ar_rest)}" damping="{_f(vals["joint_damping"][k])}" limited="true"'
          f' range="{_f(lo)} {_f(hi)}"/>')
        w(f"        {_inertial(*mB, Jp)}")
        w(f'        <geom name="{br}_bar" fromto="0 0 0 {_v(b - Jp)}"/>')
        w(f'        <site name="{names[Jn]}" pos="0 0 0"/>')
        w(sphere(names[Jn], np.zeros(3), "        "))
        w(f'        <site name="{names[j]}" pos="{_v(b - Jp)}"/>')
        w(sphere(names[j], b - Jp, "        "))
        w("      </body>")
        w("    </body>")
        mapping["sites"].update({names[i]: ar, names[Jn]: br, names[j]: br})


def _mjcf_bars(w, mapping, model, X, vals, r, axial_inertia_scale, sphere) -> None:
    """Each rigid (jointless) bar: one free body with its two end sites and contact spheres."""
    names = list(model.node_names)
    for k, (i, j) in enumerate(model.topology.bars):
        a, b = X[i], X[j]
        bn = f"bar{k + 1}"
        mapping["bodies"][bn] = {"bar": k, "from": names[i], "to": names[j]}
        mapping["joints"][f"{bn}_free"] = {"body": bn, "type": "free"}
        mb = _rod_point_inertia(a, b, float(vals["bar_mass"][k]), 0.0, 0.5, r, axial_inertia_scale)
        w(f'    <body name="{bn}" pos="{_v(a)}">')
        w(f'      <freejoint name="{bn}_free"/>')
        w(f"      {_inertial(*mb, a)}")
        w(f'      <geom name="{bn}_bar" fromto="0 0 0 {_v(b - a)}"/>')
        w(f'      <site name="{names[i]}" pos="0 0 0"/>')
        w(f'      <site name="{names[j]}" pos="{_v(b - a)}"/>')
        w(sphere(names[i], np.zeros(3), "      "))
        w(sphere(names[j], b - a, "      "))
        w("    </body>")
        mapping["sites"].update({names[i]: bn, names[j]: bn})


def _mjcf_tendons(w, mapping, model, vals) -> None:
    """Each cable: a spatial tendon between its two node sites, stiffness, damping and slack below the rest
    length (``springlength="0 L0"``)."""
    t = model.topology
    if not t.cables:
        return
    names = list(model.node_names)
    labels = t.short_node_labels
    w("  <tendon>")
    for c, (i, j) in enumerate(t.cables):
        cname = f"c{labels[i]}-{labels[j]}"
        mapping["tendons"].append(cname)
        w(f'    <spatial name="{cname}" stiffness="{_f(vals["cable_stiffness"][c])}" damping='
          f'"{_f(vals["cable_damping"][c])}" springlength="0 {_f(vals["cable_rest_length"][c])}">')
        w(f'      <site site="{names[i]}"/>')
        w(f'      <site site="{names[j]}"/>')
        w("    </spatial>")
    w("  </tendon>")


def _mjcf_actuators(w, mapping, model, torque_limit) -> None:
    """One torque motor per leg hinge (gear 1, N·m), with ``ctrlrange`` ±``torque_limit`` when given."""
    t = model.topology
    if not t.legs:
        return
    w("  <actuator>")
    for k in range(t.n_legs):
        rng = "" if torque_limit is None else f' ctrlrange="{_f(-torque_limit)} {_f(torque_limit)}"'
        w(f'    <motor name="u_leg{k + 1}" joint="leg{k + 1}" gear="1"{rng}/>')
        mapping["actuators"].append(f"u_leg{k + 1}")
    w("  </actuator>")


# ---------------------------------------------------------------------------------------------- states
def _quat(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0, R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0, R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0, R[1, 0] - R[0, 1])
    qt = np.array([w, x, y, z])
    return qt / np.linalg.norm(qt)


def _frame(e, n):
    e = e / np.linalg.norm(e)
    n = n - (n @ e) * e
    n = n / np.linalg.norm(n)
    return np.column_stack([e, n, np.cross(e, n)])


def mujoco_state(model, q_ref, q, v) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos, qvel)`` of the MJCF built at ``q_ref`` (:func:`mjcf_model`) for the model state ``(q, v)``
    (which must satisfy the half-bar constraints).

    Per leg: the free joint of ``leg<k>a`` holds the position of end node i and the rotation taking the
    reference frame (half-bar direction, hinge axis) to the current one; its velocity part is the velocity
    of end node i (world frame) and the angular velocity (body frame, MuJoCo's convention for free joints),
    fitted by least squares to the node velocities; the hinge holds ``θ = α₀ − α``.  A bar: the same with
    its own direction and any normal (the spin about a bar's axis is not a state of the model: zero)."""
    Xr, X, V = _nodes(model, q_ref), _nodes(model, q), np.asarray(v, float).reshape(-1, 3)
    t = model.topology
    qpos, qvel = [], []
    for k, (i, j) in enumerate(t.legs):
        Jn = model.n_end + k
        a, Jp, b = X[i], X[Jn], X[j]
        n0, alpha0 = hinge_frame(Xr[i], Xr[Jn], Xr[j])
        n, alpha = hinge_frame(a, Jp, b)
        R = _frame(Jp - a, n) @ _frame(Xr[Jn] - Xr[i], n0).T
        # angular velocity ω of half-bar a and hinge rate θ̇ from v_J = v_a + ω × u, v_b = v_J + (ω + θ̇ n) × w
        u, wv = Jp - a, b - Jp
        A = np.zeros((6, 4))
        A[:3, :3] = -_skew(u)
        A[3:, :3] = -_skew(wv)
        A[3:, 3] = np.cross(n, wv)
        rhs = np.r_[V[Jn] - V[i], V[j] - V[Jn]]
        sol = np.linalg.lstsq(A, rhs, rcond=None)[0]
        omega, theta_dot = sol[:3], sol[3]
        qpos += [*a, *_quat(R), alpha0 - alpha]
        qvel += [*V[i], *(R.T @ omega), theta_dot]
    for k, (i, j) in enumerate(t.bars):
        a, b = X[i], X[j]
        e0, e = Xr[j] - Xr[i], b - a
        # the smallest rotation taking e0 to e (Rodrigues): R = I + [m]× + [m]×² (1 − c)/s², m = ê0 × ê
        m = np.cross(e0 / np.linalg.norm(e0), e / np.linalg.norm(e))
        s, c = np.linalg.norm(m), float(e0 @ e) / (np.linalg.norm(e0) * np.linalg.norm(e))
        R = np.eye(3) if s < 1e-15 else np.eye(3) + _skew(m) + _skew(m) @ _skew(m) * (1 - c) / s ** 2
        omega = np.cross(e, V[j] - V[i]) / (e @ e)
        qpos += [*a, *_quat(R)]
        qvel += [*V[i], *(R.T @ omega)]
    return np.array(qpos), np.array(qvel)


def _skew(x):
    return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def q_from_sites(model, site_names, site_xpos) -> np.ndarray:
    """The model's ``q`` (``model.node_names`` order) from MuJoCo's site positions (``data.site_xpos``, with
    ``site_names`` the names of its rows)."""
    pos = {nm: np.asarray(x, float) for nm, x in zip(site_names, site_xpos)}
    return np.concatenate([pos[nm] for nm in model.node_names])


# ---------------------------------------------------------------------------------------------- export
def export_mjcf(model, directory, params, source: str, *, q=None, contact_radius: float | None = None,
                timestep: float = 2e-4, integrator: str = "implicitfast", axial_inertia_scale: float = 1.0,
                rest_source: str | None = None) -> dict:
    """Write ``robot.xml``, ``params.toml`` and ``manifest.json`` into ``directory`` (the temporary export
    directory of :func:`~el_tensegrity.codegen.export.export`); returns the manifest.  ``q``: the rest pose
    (default: the reference configuration on the topology's rest face, legs at their rest angle);
    ``rest_source`` says where a given ``q`` came from (for the manifest)."""
    import casadi as ca

    from .. import __version__
    from ..io import write_json_atomic, write_text_atomic
    from ..params import save_toml
    from .export import EXPORT_FORMAT, EXPORT_FORMAT_VERSION, MANIFEST, _model_info, _parameter_entries

    _check_model(model)
    p = model.parameters(params)
    face = getattr(model.topology, "rest_face", None)
    if q is None:
        q = model.reference_configuration(p, face=face) if face is not None else model.reference_configuration(p)
        q_source = f"reference configuration on face {face}" if face is not None else "reference configuration"
    else:
        q_source = rest_source or "given"
    q = _nodes(model, q).ravel()
    xml, mapping = mjcf_model(model, p, q, contact_radius=contact_radius, timestep=timestep,
                              integrator=integrator, torque_limit=params.motor_torque_limit_Nm,
                              axial_inertia_scale=axial_inertia_scale)
    write_text_atomic(directory / MJCF_FILE, xml)
    save_toml(params, directory / "params.toml")
    manifest = {
        "format": EXPORT_FORMAT, "format_version": EXPORT_FORMAT_VERSION, "kind": "mjcf",
        "package_version": __version__, "casadi_version": ca.__version__,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "file": MJCF_FILE, "model": _model_info(model),
        "parameters": {"source": source, "file": "params.toml", "entries": _parameter_entries(model, p),
                       "not_represented": list(DROPPED)},
        "rest_pose": {"source": q_source, "q": q.tolist(), "node_names": list(model.node_names)},
        "contact_radius_m": float(model.layout.unpack(p)["bar_radius"][0] if contact_radius is None
                                  else contact_radius),
        "mapping": mapping,
        "qpos": "per leg: free joint of leg<k>a (position of its end node i, quaternion w x y z), then hinge "
                "leg<k> (theta = alpha0 - alpha); then per bar its free joint",
    }
    write_json_atomic(directory / MANIFEST, manifest)
    return manifest
