"""A plain NumPy implementation of the same physics, written the way a researcher would (the baseline).

Independent of the CasADi model: forces are assembled by hand, member by member, in Python loops; the
gradients of the joint angle α and the roll angle φ (the only awkward ones) by the complex-step method
(``f'(x) ≈ Im f(x + ih)/h``, exact to rounding), and the constrained accelerations block by block with
``numpy.linalg.solve``.  It serves two purposes: an oracle for the CasADi model (tests check that both
give the same accelerations to 1e-9) and the baseline of ``benchmarks/bench_sim.py`` (µs per right-hand
side, and ``scipy.integrate.solve_ivp`` wall time for the standard jump).

Only the ``jointed`` fidelity with legs (no rigid bars) is implemented, with ground and member contact,
exact (tension-only) cables — the configuration the simulator uses for the robot; legs with a parallel
partner (the robot) and without one (the prism with legs, a single leg: roll reference from the centroid
of every end node).
"""

from __future__ import annotations

import numpy as np

from .model.contact import MEMBER_DAMPING_RAMP, segment_closest_np
from .model.symbolic import EPS_AREA, EPS_LENGTH, EPS_REFERENCE, EPS_ROLL

__all__ = ["NumpyRobot"]

_H = 1e-30  # complex-step size


def _cnorm(x, eps):
    return np.sqrt(np.sum(x * x) + eps * eps)


def _alpha(a, b):
    """Interior angle atan2(|a×b|, a·b) in a complex-step-safe form (|a×b|_reg > 0 always)."""
    c = np.cross(a, b)
    y = np.sqrt(np.sum(c * c) + EPS_AREA ** 2)
    x = np.sum(a * b)
    return np.pi / 2 - np.arctan(x / y)


def _phi(Xi, Xj, J, ref):
    mid = 0.5 * (Xi + Xj)
    chord = Xj - Xi
    e = chord / _cnorm(chord, EPS_LENGTH)
    uo = mid - ref
    uo = uo - np.sum(uo * e) * e
    uh = uo / _cnorm(uo, EPS_REFERENCE)
    w = J - mid
    w = w - np.sum(w * e) * e
    s = np.sum(np.cross(uh, w) * e)
    c = np.sum(uh * w)
    rho = np.sqrt(s * s + c * c + EPS_ROLL ** 2)
    return 2 * np.arctan(s / (rho + c))  # = 2 atan2(s, ρ + c) since ρ + c > 0


def _cgrad(f, z):
    """Complex-step gradient and value of a real-analytic f at the real vector z."""
    g = np.empty(z.size)
    zc = z.astype(complex)
    for k in range(z.size):
        zc[k] += 1j * _H
        g[k] = f(zc).imag / _H
        zc[k] -= 1j * _H
    return float(f(z).real) if np.iscomplexobj(f(z)) else float(f(z)), g


class NumpyRobot:
    """``NumpyRobot(model, p)``: ``acceleration(q, v, u)`` and ``rhs(t, x, u)`` in plain NumPy.

    ``model`` provides only the topology, the node count and the member-pair list (no CasADi is called).
    """

    def __init__(self, model, p):
        if model.fidelity != "jointed" or model.topology.n_bars:
            raise ValueError("NumpyRobot implements the jointed fidelity with legs only")
        self.t = model.topology
        self.n_end, self.n_nodes, self.nq = model.n_end, model.n_nodes, model.nq
        self.ground, self.member_pairs = model.ground, list(model.member_pairs)
        self.P = model.layout.unpack(p)
        P, t = self.P, self.t
        self.partner = [t.partner(k) for k in range(t.n_legs)]
        # node-level mass blocks per leg (order: end i, joint, end j) exactly as the model's rods + points
        self.blocks = []
        w = float(P["attached_uniform"][0])
        mw = np.zeros(self.n_nodes)
        for k, (i, j) in enumerate(t.legs):
            Mt = np.zeros((3, 3))
            lh, mbar, matt = P["half_bar_length"][k], P["leg_bar_mass"][k], P["attached_mass"][k]
            s = 1 - P["attached_offset"][k] / lh
            for le in (0, 2):
                m = mbar / 2 + w * matt / 2
                Mt[le, le] += m / 3
                Mt[1, 1] += m / 3
                Mt[le, 1] += m / 6
                Mt[1, le] += m / 6
                mp = (1 - w) * matt / 2
                Mt[le, le] += mp * (1 - s) ** 2
                Mt[1, 1] += mp * s ** 2
                Mt[le, 1] += mp * s * (1 - s)
                Mt[1, le] += mp * s * (1 - s)
            nodes = [i, self.n_end + k, j]
            self.blocks.append((nodes, np.linalg.inv(Mt), lh))
            for a_, n in enumerate(nodes):
                mw[n] += Mt[a_].sum()
        self.mass_weights = mw
        segs = []
        for k, (i, j) in enumerate(t.legs):
            segs += [(i, self.n_end + k), (self.n_end + k, j)]
        self.segs = segs

    # ------------------------------------------------------------------------------------------ forces
    def forces(self, q, v, u):
        P, t = self.P, self.t
        X = q.reshape(-1, 3)
        V = v.reshape(-1, 3)
        F = np.zeros_like(X)
        g = P["gravity"][0]
        F[:, 2] -= g * self.mass_weights
        # cables: tension only, damping while taut
        for c, (i, j) in enumerate(t.cables):
            s = X[j] - X[i]
            d = np.sqrt(s @ s + EPS_LENGTH ** 2)
            ext = d - P["cable_rest_length"][c]
            if ext > 0:
                n = s / d
                ddot = n @ (V[j] - V[i])
                T = P["cable_stiffness"][c] * ext + P["cable_damping"][c] * ddot
                F[i] += T * n
                F[j] -= T * n
        # legs: torsion spring, barrier, joint damping, motor, roll spring and damping
        amax, amin = P["joint_max"][0], P["joint_min"][0]
        pl, E0 = P["limit_steepness"][0], P["limit_energy"][0]
        for k, (i, j) in enumerate(t.legs):
            J = self.n_end + k
            z = np.r_[X[i], X[J], X[j]]
            alpha, ga = _cgrad(lambda y: _alpha(y[0:3] - y[3:6], y[6:9] - y[3:6]), z)
            zv = np.r_[V[i], V[J], V[j]]
            adot = ga @ zv
            dV_da = (-P["joint_stiffness"][k] * (P["rest_angle"][k] - alpha)
                     + E0 * pl * (np.exp(min(pl * (alpha - amax), 600)) - np.exp(min(pl * (amin - alpha), 600))))
            gen = -(dV_da + P["joint_damping"][k] * adot + u[k]) * ga
            F[i] += gen[0:3]
            F[J] += gen[3:6]
            F[j] += gen[6:9]
            prt = self.partner[k]
            if prt is None:
                # the reference is the centroid of every end node
                zz = np.r_[X[i], X[j], X[J], X[:self.n_end].ravel()]

                def fphi(y):
                    return _phi(y[0:3], y[3:6], y[6:9], y[9:].reshape(-1, 3).mean(axis=0))
                phi, gp = _cgrad(fphi, zz)
                gp_nodes = {i: gp[0:3], j: gp[3:6], J: gp[6:9]}
                for n in range(self.n_end):
                    gp_nodes[n] = gp_nodes.get(n, 0) + gp[9 + 3 * n:12 + 3 * n]
            else:
                pi, pj = t.legs[prt]
                zz = np.r_[X[i], X[j], X[J], X[pi], X[pj]]
                phi, gp = _cgrad(lambda y: _phi(y[0:3], y[3:6], y[6:9], 0.5 * (y[9:12] + y[12:15])), zz)
                gp_nodes = {i: gp[0:3], j: gp[3:6], J: gp[6:9]}
                gp_nodes[pi] = gp_nodes.get(pi, 0) + gp[9:12]
                gp_nodes[pj] = gp_nodes.get(pj, 0) + gp[12:15]
            phidot = sum(gn @ V[n] for n, gn in gp_nodes.items())
            coef = P["roll_stiffness"][k] * phi + P["roll_damping"][k] * phidot
            for n, gn in gp_nodes.items():
                F[n] -= coef * gn
        # ground: Hunt–Crossley + regularised Coulomb–Stribeck
        if self.ground:
            kg, ng, cg = P["ground_stiffness"][0], P["ground_exponent"][0], P["ground_damping"][0]
            mus, muk, vs, ds, vr = (P[n][0] for n in ("mu_s", "mu_k", "stribeck_velocity", "stribeck_exponent",
                                                      "friction_reg_velocity"))
            for n in range(self.n_nodes):
                depth = -X[n, 2]
                if depth <= 0:
                    continue
                f_el = kg * depth ** ng
                fn = max(f_el * (1 - cg * V[n, 2]), 0.0)
                vt = np.sqrt(V[n, 0] ** 2 + V[n, 1] ** 2 + EPS_LENGTH ** 2)
                mu = muk + (mus - muk) * np.exp(-(vt / vs) ** ds)
                reg = np.sqrt(vt * vt + vr * vr)
                F[n, 2] += fn
                F[n, 0] -= mu * fn * V[n, 0] / reg
                F[n, 1] -= mu * fn * V[n, 1] / reg
        # member contact
        r, km, cm = P["bar_radius"][0], P["member_contact_stiffness"][0], P["member_contact_damping"][0]
        for a_, b_ in self.member_pairs:
            (p0, p1), (q0, q1) = self.segs[a_], self.segs[b_]
            d, s, tt, diff = segment_closest_np(X[p0], X[p1], X[q0], X[q1])
            pen = 2 * r - d
            if pen <= 0:
                continue
            n = diff / d
            wts = ((p0, 1 - s), (p1, s), (q0, -(1 - tt)), (q1, -tt))
            rel = sum(wt * V[nd] for nd, wt in wts)
            pen_dot = -(n @ rel)
            c_eff = cm * min(pen / (MEMBER_DAMPING_RAMP * r), 1.0)
            fn = max(km * pen + c_eff * pen_dot, 0.0)
            for nd, wt in wts:
                F[nd] += wt * fn * n
        return F.ravel()

    # ------------------------------------------------------------------------------------------ dynamics
    def acceleration(self, q, v, u):
        q, v = np.asarray(q, float), np.asarray(v, float)
        u = np.zeros(self.t.n_legs) if u is None else np.asarray(u, float)
        f = self.forces(q, v, u).reshape(-1, 3)
        X, V = q.reshape(-1, 3), v.reshape(-1, 3)
        A = np.zeros_like(X)
        beta = self.P["stabilisation_rate"][0]
        for nodes, Mt_inv, lh in self.blocks:
            i, J, j = nodes
            Minv = np.kron(Mt_inv, np.eye(3))
            fb = np.r_[f[i], f[J], f[j]]
            Jm = np.zeros((2, 9))
            gv, Jv, Jdv = np.zeros(2), np.zeros(2), np.zeros(2)
            for r_, (end, col) in enumerate(((i, 0), (j, 6))):
                d = X[end] - X[J]
                dv = V[end] - V[J]
                gv[r_] = (d @ d - lh ** 2) / (2 * lh)
                Jm[r_, col:col + 3] = d / lh
                Jm[r_, 3:6] = -d / lh
                Jv[r_] = d @ dv / lh
                Jdv[r_] = dv @ dv / lh
            rhs = -Jdv - 2 * beta * Jv - beta ** 2 * gv - Jm @ (Minv @ fb)
            lam = np.linalg.solve(Jm @ Minv @ Jm.T, rhs)
            ab = Minv @ (fb + Jm.T @ lam)
            A[i], A[J], A[j] = ab[0:3], ab[3:6], ab[6:9]
        return A.ravel()

    def rhs(self, t, x, u=None):
        """``ẋ = [v; a]`` (signature of ``scipy.integrate.solve_ivp``; ``u`` constant or a callable of t)."""
        nq = self.nq
        uu = u(t) if callable(u) else u
        return np.r_[x[nq:], self.acceleration(x[:nq], x[nq:], uu)]
