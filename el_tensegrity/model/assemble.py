r"""The symbolic Euler–Lagrange model, assembled from its terms: one Lagrangian, equations of motion by AD.

``L(q, q̇) = T(q̇) − V(q)`` in node coordinates (``x = [q; v]``, ``v = q̇``; the symbols and every
geometric quantity are in :mod:`~el_tensegrity.model.kinematics`):

* ``T = ½ q̇ᵀ M q̇`` with a constant ``M = M̃ ⊗ I₃`` — :mod:`~el_tensegrity.model.inertia`;
* ``V = V_gravity + V_cable + V_torsion + V_barrier + V_roll + V_ground + V_member_contact`` — one function
  per term in :mod:`~el_tensegrity.model.energies` (cable law: :mod:`~el_tensegrity.model.cables`;
  contact laws: :mod:`~el_tensegrity.model.contact`);
* non-conservative generalised forces — Rayleigh damping of cables, joints and roll, ground damping,
  friction and member-contact damping, one function per mechanism in
  :mod:`~el_tensegrity.model.dissipation`; the motors by virtual work, :mod:`~el_tensegrity.model.motors`.

The generalised force of the implicit form ``M q̈ = f(q, q̇, u, p) + Jᵀλ`` is

    f = −∂V/∂q + Σ_mechanisms Q_diss + Q_u,

with ``∂V/∂q`` by AD except for member contact, whose elastic force is supplied in closed form (the
closest points of the segments are minimisers, so by the envelope theorem the force at the closest points
is the exact gradient; :class:`~el_tensegrity.model.contact.MemberContact`).  The rigid members are
holonomic constraints ``g(q) = 0`` whose multipliers are eliminated in closed form, block by block, with
Baumgarte stabilisation (:mod:`~el_tensegrity.model.constraints`): the result is a plain ODE
``ẋ = F(x, u, p)`` that IDAS, CVODES, explicit integrators and the code generator all accept.

:class:`Model` assembles these pieces in a few lines (``_potentials``, ``_dissipation``, ``_forces``) and
creates the named CasADi Functions (``_functions``; each with its one-line description, listed in
``docs/model.md`` by ``docs/make_model_functions.py``).  Conventions, units and the Function list:
``docs/model.md``.
"""

from __future__ import annotations

from typing import Literal

import casadi as ca
import numpy as np

from . import configuration, energies
from . import dissipation as diss
from .cables import cable_state
from .constraints import eliminate_multipliers, rigid_member_constraints
from .contact import GroundContact, MemberContact, member_pairs, member_segments
from .dissipation import DAMPING_PARAMETERS, DISSIPATION_TERMS, STRUCTURAL_DAMPING, scale_damping
from .energies import POTENTIAL_TERMS
from .inertia import Inertia
from .kinematics import Kinematics
from .motors import applied_torque, motor_force, motor_power
from .options import CABLE_LAWS, FIDELITIES, check_option
from ..params.layout import ParameterLayout, make_layout, parameter_vector
from ..topology import Topology, icosahedron

__all__ = ["Model", "build_model", "ENERGY_TERMS", "DISSIPATION_TERMS", "DAMPING_PARAMETERS",
           "STRUCTURAL_DAMPING"]

#: Outputs of the ``energy`` Function (before ``total``): the kinetic energy, then every potential term.
ENERGY_TERMS = ("kinetic",) + POTENTIAL_TERMS

Fidelity = Literal["jointed", "lumped"]


class Model:
    """A built symbolic model.  Create with :func:`build_model`.

    Symbols ``q, v, u, p, x``; expressions ``T`` (kinetic energy), ``V`` (potential), ``M``, ``Mt`` (M̃),
    ``alpha``, ``phi``, ``f`` (generalised force of ``M q̈ = f + Jᵀλ``), ``a``, ``lam`` (accelerations and
    multipliers), ``constraint_residual`` (alias ``g``) and ``constraint_jacobian``; ``layout``
    (:class:`ParameterLayout`); ``functions`` (dict of named ``casadi.Function``, also ``model[name]``) and
    ``function_docs`` (their one-line descriptions); sizes ``nq, nx, nu, n_end, n_joint, n_nodes,
    n_constraints``; the building blocks ``kinematics``, ``inertia``, ``cable_state``, ``ground_contact``
    (None without ground), ``members`` (member contact), ``potentials`` (term → V_term),
    ``dissipative`` (mechanism → :class:`~el_tensegrity.model.dissipation.Dissipation`) and
    ``closed_form_forces`` (term → its force, where it is not the AD gradient of the energy).
    """

    def __init__(self, topology: Topology, fidelity: Fidelity, cable_law: str, ground: bool,
                 member_contact: bool = False, motor_envelope: bool = False):
        self.topology = topology
        self.motor_envelope = bool(motor_envelope)
        self.fidelity = fidelity
        self.cable_law = cable_law
        self.ground = ground
        self.member_contact = member_contact
        self.layout: ParameterLayout = make_layout(topology)
        kin = self.kinematics = Kinematics(topology, fidelity, self.layout)
        self.n_end, self.n_joint, self.n_nodes = kin.n_end, kin.n_joint, kin.n_nodes
        self.nq, self.nx, self.nu = kin.nq, kin.nx, kin.nu
        self.node_names = kin.node_names
        self.q, self.v, self.u, self.p, self.x = kin.q, kin.v, kin.u, kin.p, kin.x
        self.alpha, self.phi = kin.alpha, kin.phi
        self.functions: dict[str, ca.Function] = {}
        self.function_docs: dict[str, str] = {}
        self._build()

    # ------------------------------------------------------------------ assembly
    def _build(self):
        kin, par = self.kinematics, self.kinematics.par
        self.inertia = Inertia(kin)
        self.M, self.Mt, self.T = self.inertia.M, self.inertia.Mt, self.inertia.T
        self.cable_state = cable_state(kin, par, self.cable_law)
        self.ground_contact = GroundContact(kin, par) if self.ground else None
        pairs = member_pairs(self.topology, self.fidelity) if self.member_contact else []
        self.members = MemberContact(kin, par, pairs)
        self.member_pairs = self.members.pairs
        self.member_pair_labels = self.members.labels
        self.member_segment_labels = [s[0] for s in member_segments(self.topology, self.fidelity)]

        self.potentials = self._potentials()
        self.dissipative = self._dissipation()
        if tuple(self.potentials) != POTENTIAL_TERMS or tuple(self.dissipative) != DISSIPATION_TERMS:
            raise RuntimeError("Model._potentials/_dissipation must list the terms of POTENTIAL_TERMS and "
                               "DISSIPATION_TERMS, in that order (they name the energy/dissipation outputs)")
        self.V = sum(self.potentials.values())
        # potential terms whose force enters f in closed form instead of by AD of their energy
        self.closed_form_forces = {"member_contact": self.members.elastic_force}
        # the torque the motors apply: u, or u clipped to the motor envelope (motor_envelope=True)
        self.tau = applied_torque(kin, self.motor_envelope)
        self.Q_motor = motor_force(kin, self.tau)
        self.f = self._forces()

        elimination = eliminate_multipliers(kin, self.inertia.blocks, rigid_member_constraints(kin, par),
                                            self.f, par("stabilisation_rate"))
        self.a, self.lam = elimination.a, elimination.lam
        self.constraint_residual = elimination.residual
        self.constraint_names = elimination.names
        self.n_constraints = self.constraint_residual.numel()
        self.constraint_jacobian = (ca.jacobian(self.constraint_residual, self.q) if self.n_constraints
                                    else ca.SX(0, self.nq))
        self._functions()

    def _potentials(self) -> dict:
        """Every potential term (J), in the order of :data:`ENERGY_TERMS`."""
        kin, par = self.kinematics, self.kinematics.par
        return {
            "gravity": energies.gravity(kin, par, self.inertia.mass_weights),
            "cable": energies.cable(self.cable_state, par),
            "torsion": energies.torsion(kin, par),
            "barrier": energies.barrier(kin, par),
            "roll": energies.roll(kin, par),
            "ground": energies.ground(self.ground_contact, par) if self.ground_contact else ca.SX(0),
            "member_contact": energies.member_contact(self.members, par),
        }

    def _dissipation(self) -> dict:
        """Every dissipation mechanism, in the order of :data:`DISSIPATION_TERMS`."""
        kin, par, ground = self.kinematics, self.kinematics.par, self.ground_contact
        return {
            "cable_damping": diss.cable_damping(kin, par, self.cable_state),
            "joint_damping": diss.joint_damping(kin, par),
            "roll_damping": diss.roll_damping(kin, par),
            "ground_damping": diss.ground_damping(kin, ground) if ground else diss.absent(kin),
            "friction": diss.friction(kin, par, ground) if ground else diss.absent(kin),
            "member_damping": diss.member_damping(kin, self.members),
        }

    def _forces(self) -> ca.SX:
        """``f = −∂V/∂q + Σ Q_diss + Q_u`` (N), with the forces of ``closed_form_forces`` in place of the
        AD gradient of their energies."""
        closed_form = self.closed_form_forces
        by_ad = self.V - sum(self.potentials[k] for k in closed_form)
        return (-ca.gradient(by_ad, self.q) + sum(closed_form.values())
                + sum(d.force for d in self.dissipative.values()) + self.Q_motor)

    # ------------------------------------------------------------------ named Functions
    def _function(self, name: str, doc: str, inputs: dict, outputs: dict) -> None:
        """Create the named Function ``name`` (inputs and outputs named by the dict keys) with its
        one-line description ``doc``."""
        self.functions[name] = ca.Function(name, list(inputs.values()), list(outputs.values()),
                                           list(inputs), list(outputs))
        self.function_docs[name] = doc

    def _functions(self):
        kin, par, inertia = self.kinematics, self.kinematics.par, self.inertia
        q, v, u, p, x = self.q, self.v, self.u, self.p, self.x
        qvp = {"q": q, "v": v, "p": p}
        xdot = ca.vertcat(v, self.a)
        powers = [d.power for d in self.dissipative.values()]
        motor = motor_power(kin, self.tau)
        ground = self.ground_contact
        F = self._function
        F("ode", "ẋ = [v; a] of the constrained system (multipliers eliminated)",
          {"x": x, "u": u, "p": p}, {"xdot": xdot})
        F("dynamics", "accelerations a = q̈ and rigid-member multipliers λ",
          {"q": q, "v": v, "u": u, "p": p}, {"a": self.a, "lam": self.lam})
        F("mass_matrix", "constant mass matrix M = M̃ ⊗ I₃ (kg)", {"p": p}, {"M": self.M})
        F("kinetic_hessian", "∂²T/∂v² of the element-wise kinetic energy (equals M)",
          {"v": v, "p": p}, {"d2T_dv2": ca.hessian(self.T, v)[0]})
        F("energy", "kinetic energy, every potential term and their total (J)", qvp,
          {"kinetic": self.T, **self.potentials, "total": self.T + self.V})
        F("potential", "potential energy V (J) and its gradient ∂V/∂q (N, all by AD)",
          {"q": q, "p": p}, {"V": self.V, "dV_dq": ca.gradient(self.V, q)})
        F("joint_angles", "interior joint angle α of every leg (rad)", {"q": q, "p": p}, {"alpha": self.alpha})
        F("roll_angles", "roll angle φ of every leg's bend plane (rad; jointed only)",
          {"q": q, "p": p}, {"phi": self.phi})
        F("joint_positions", "position of every leg's joint (n_legs × 3, m)", {"q": q, "p": p},
          {"joints": ca.horzcat(*kin.joint_positions).T if kin.joint_positions else ca.SX(0, 3)})
        F("cables", "length (m), tension (N) and taut indicator of every cable", qvp,
          {"length": self.cable_state.length, "tension": self.cable_state.tension(par),
           "taut": self.cable_state.taut})
        F("constraints", "rigid-member residuals g (m), their rate ġ = J v (m/s) and J = ∂g/∂q", qvp,
          {"g": self.constraint_residual, "g_dot": ca.mtimes(self.constraint_jacobian, v),
           "J": self.constraint_jacobian})
        F("com", "centre of mass (m), its velocity (m/s) and the total mass (kg)", qvp,
          {"com": inertia.com, "com_vel": inertia.com_velocity, "mass": inertia.total_mass})
        linear, angular = inertia.momentum()
        F("momentum", "linear (kg·m/s) and angular momentum about the origin (kg·m²/s)", qvp,
          {"linear": linear, "angular": angular})
        F("dissipation", "power dissipated by every mechanism (W, ≥ 0)", qvp, dict(zip(DISSIPATION_TERMS, powers)))
        F("motor_power", "power delivered by every motor, −τ α̇ (W; τ the applied torque)", {"q": q, "v": v, "u": u, "p": p},
          {"power": motor})
        F("contact", "ground normal force (N) and penetration depth (m) of every node", qvp,
          {"normal_force": ground.normal_force if ground else ca.SX.zeros(self.n_nodes),
           "depth": ground.depth if ground else ca.SX.zeros(self.n_nodes)})
        F("member_contact", "closest distance (m) and normal force (N) of every member pair", qvp,
          {"distance": self.members.distance, "normal_force": self.members.normal_force})
        F("ode_power", "ẋ with every dissipated power and every motor power (for the power balance)",
          {"x": x, "u": u, "p": p}, {"xdot": xdot, "power": ca.vertcat(*powers, motor)})
        # the implicit form M q̈ = f + Jᵀλ, g(q) = 0 (for collocation transcriptions)
        F("forces", "generalised force f of M q̈ = f + Jᵀλ: every force but the constraint forces (N)",
          {"q": q, "v": v, "u": u, "p": p}, {"f": self.f})
        F("constraint_residual", "rigid-member residuals g(q) (m)", {"q": q, "p": p},
          {"g": self.constraint_residual})
        F("constraint_jacobian", "J = ∂g/∂q of the rigid-member residuals", {"q": q, "p": p},
          {"J": self.constraint_jacobian})

    # ------------------------------------------------------------------ accessors and aliases
    @property
    def g(self) -> ca.SX:
        """Alias of ``constraint_residual`` (the rigid-member residuals, m)."""
        return self.constraint_residual

    @property
    def Q_terms(self) -> dict:
        """Generalised force of every dissipation mechanism (N), by name."""
        return {k: d.force for k, d in self.dissipative.items()}

    @property
    def D_terms(self) -> dict:
        """Rayleigh dissipation function of every Rayleigh mechanism (J/s), by name."""
        return {k: d.rayleigh for k, d in self.dissipative.items() if d.rayleigh is not None}

    def P(self, name: str) -> ca.SX:
        """The SX entry ``name`` of the parameter symbol ``p``."""
        return self.kinematics.par(name)

    def node(self, i: int, q=None) -> ca.SX:
        """The 3-vector of node ``i`` in ``q`` (default the symbol ``q``)."""
        return self.kinematics.node(i, q)

    def joint_node_index(self, leg: int) -> int:
        """Index of leg ``leg``'s joint node (``jointed`` only)."""
        return self.kinematics.joint_node_index(leg)

    @property
    def contact_nodes(self) -> list[int]:
        """Nodes that can touch the ground: every end node and, for ``jointed``, every joint."""
        return list(range(self.n_nodes))

    def key(self) -> dict:
        """What defines this model's generated code (for content-hash caching)."""
        t = self.topology
        return {
            "fidelity": self.fidelity, "cable_law": self.cable_law, "ground": self.ground,
            "member_contact": self.member_contact,
            # only when on: the default model's key (and its compiled code) is unchanged
            **({"motor_envelope": True} if self.motor_envelope else {}),
            "legs": t.legs, "bars": t.bars, "cables": t.cables, "pairs": t.pairs,
            "nodes": np.round(t.nodes, 12).tolist(),
        }

    def __getitem__(self, name: str) -> ca.Function:
        try:
            return self.functions[name]
        except KeyError:
            raise KeyError(f"model has no function {name!r}; available: {sorted(self.functions)}") from None

    # ------------------------------------------------------------------ numeric conveniences
    def parameters(self, params, **kw) -> np.ndarray:
        """Runtime parameter vector ``p`` for this model's topology (see
        :func:`~el_tensegrity.params.layout.parameter_vector`)."""
        return parameter_vector(params, self.topology, **kw)

    def with_damping_scaled(self, p, factor: float, mechanisms=None) -> np.ndarray:
        """``p`` with the damping coefficients of ``mechanisms`` (names of :data:`DAMPING_PARAMETERS`;
        default all) multiplied by ``factor`` (:func:`~el_tensegrity.model.dissipation.scale_damping`)."""
        return scale_damping(self.layout, p, factor, mechanisms)

    def undamped(self, p) -> np.ndarray:
        """``p`` with every damping coefficient zero (friction, which has none, is unchanged)."""
        return scale_damping(self.layout, p, 0.0)

    def split_state(self, x):
        """``(q, v)`` of a state vector ``x = [q; v]``."""
        x = np.asarray(x, float).ravel()
        return x[:self.nq], x[self.nq:]

    def joint_initial_positions(self, X_end: np.ndarray, p) -> np.ndarray:
        """Joint nodes bent outward (away from the partner) for end nodes ``X_end`` (n_end, 3)."""
        return configuration.joint_initial_positions(self, X_end, p)

    def reference_configuration(self, p, face=None, height: float = 0.0) -> np.ndarray:
        """``q`` of the undeformed structure, legs at their rest angle, optionally resting on ``face``
        (:func:`~el_tensegrity.model.configuration.reference_configuration`)."""
        return configuration.reference_configuration(self, p, face, height)

    def project(self, q, v, p, tol: float = 1e-13, max_iter: int = 50):
        """Project ``(q, v)`` onto the rigid-member constraints
        (:func:`~el_tensegrity.model.configuration.project`)."""
        return configuration.project(self, q, v, p, tol, max_iter)


def build_model(topology: Topology | None = None, fidelity: Fidelity = "jointed", *,
                cable_law: str = "exact", ground: bool = False, member_contact: bool | None = None,
                motor_envelope: bool = False) -> Model:
    """Build the symbolic model.

    Parameters
    ----------
    topology
        the tensegrity (default: :func:`~el_tensegrity.topology.icosahedron`).
    fidelity
        ``"jointed"`` (each joint a node, rigid half-bars, roll spring) or ``"lumped"`` (end nodes
        only, joint angle from the end-node distance, report chapters 2, 3, 5).
    cable_law
        ``"exact"`` (tension-only switch) or ``"smooth"`` (softplus of width ``Params.cable_smoothing_m``).
    ground
        include the ground plane z = 0 (Hunt–Crossley normal force, Coulomb–Stribeck friction).
    member_contact
        include the member–member contact penalty between every pair of solid segments that
        share no node (:mod:`el_tensegrity.model.contact`).  Default: the value of ``ground`` (contact
        models are the simulation models; the free-space models used for model-level checks stay small).
    motor_envelope
        ``False`` (default): the input ``u`` is the applied torque (an ideal torque source; plain
        simulation is unchanged).  ``True``: ``u`` is the *commanded* torque and every motor applies it
        clipped to its DC gear-motor envelope at the joint's speed — torque–speed line, stall torque, power
        bound, from the runtime parameters ``motor_stall_torque``, ``motor_no_load_speed``,
        ``motor_power_limit`` (:mod:`el_tensegrity.model.motors`); force, motor power and the power
        balance use the applied torque.  The optimal-control problem builds its models with it
        (``Params.motor_envelope = "envelope"``).
    """
    if topology is None:
        topology = icosahedron()
    if not isinstance(topology, Topology):
        raise TypeError(f"topology must be a Topology, got {type(topology).__name__}")
    check_option("fidelity", fidelity, FIDELITIES)
    check_option("cable_law", cable_law, CABLE_LAWS)
    if member_contact is None:
        member_contact = bool(ground)
    if not isinstance(motor_envelope, (bool, np.bool_)):
        raise TypeError(f"motor_envelope = {motor_envelope!r} is not allowed: True or False")
    return Model(topology, fidelity, cable_law, bool(ground), bool(member_contact), bool(motor_envelope))
