r"""Structured derivatives of ``ode_power``: element derivatives mapped over the elements, assembled sparse.

:func:`~el_tensegrity.model.structure.structure` writes the model as element forces (cables, legs,
ground nodes, member pairs) feeding per-block accelerations ``a_b = E_b(q_b, v_b, f_b)``, affine in the
block's force ``f_b``.  With ``A = ∂E/∂f`` (block diagonal, independent of ``f``) the Jacobian with respect
to ``z`` (``x``, ``u`` or ``p``) is

    ∂a/∂z = A · D_z + E_z,     ∂power/∂z = Σ_e ∂P_e/∂z,      (∂q̇/∂v = I)

with ``D_z = Σ_e ∂f_e/∂z`` (each element's small dense Jacobian, scattered) and ``E_z`` the blocks' own
derivatives at the actual force; the forward and reverse directional derivatives are the element and block
derivatives chained the same way.  Each kind's derivative is one SX Function ``map``-ped over its
elements, so its C code exists once (a loop): the library is a few hundred kB instead of 18 MB, and the
Jacobian costs a fraction of the monolithic one.  Member pairs are exactly zero (force, power, every
derivative) while their segments are apart: their whole stage runs under a ``Switch`` on "some pair
touches", and each pair's derivative under its own.

:class:`Structured` builds, for a model and its structure, the Functions with exactly the signatures and
sparsities of ``ode_power.jacobian()`` groups (:meth:`~Structured.jacobian_group`), ``forward(1)`` and
``reverse(1)``.  :func:`wrapper_source` is the C source of ``jac_<name>`` with CasADi's
``Function.jacobian()`` signature that calls only the groups whose outputs are requested: CasADi passes
NULL for the outputs it does not need (IDAS's Newton matrix requests the ``x`` group alone).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["Structured", "wrapper_source", "GROUPS"]

#: Jacobian groups: the input each differentiates with respect to.
GROUPS = ("x", "u", "p")


# ---------------------------------------------------------------------------------------------- assembly
class _Scatter:
    """Accumulates (source nonzero → target (row, col)) and builds the sparse target as one constant
    sparse matrix–vector product (duplicates are summed)."""

    def __init__(self, shape, owner=None):
        self.shape, self.owner = shape, owner
        self.src: list[ca.MX] = []
        self.offset = 0
        self.rows: list[int] = []
        self.cols: list[int] = []

    def add(self, values: ca.MX, rows, cols=None) -> None:
        """The nonzeros of ``values``, in CasADi's order, go to ``(rows[k], cols[k])`` (``cols`` None: 0)."""
        n = values.nnz()
        if n == 0:
            return
        rows = [int(r) for r in rows]
        cols = [0] * n if cols is None else [int(c) for c in cols]
        if len(rows) != n or len(cols) != n:
            raise ValueError(f"scatter of {n} nonzeros to {len(rows)} positions")
        self.src.append(values if values.is_column() and values.is_dense() else ca.reshape(values.nz[:], n, 1))
        self.rows.extend(rows)
        self.cols.extend(cols)
        self.offset += n

    def build(self, sparsity: ca.Sparsity | None = None) -> ca.MX:
        """The target (its own pattern, or ``sparsity``, which must contain every position)."""
        R, C = self.shape
        sp = ca.Sparsity.triplet(R, C, self.rows, self.cols) if sparsity is None else sparsity
        if not self.src:
            return ca.MX(sp, 0) if sparsity is not None else ca.MX(R, C)
        lookup = {rc: k for k, rc in enumerate(_nz_positions(sp))}
        tgt = [lookup[(r, c)] for r, c in zip(self.rows, self.cols)]
        S = ca.DM(ca.Sparsity.triplet(sp.nnz(), self.offset, tgt, list(range(self.offset))), 1.0)
        if self.owner is not None:
            self.owner._cost += self.offset
        return ca.MX(sp, ca.mtimes(S, ca.vertcat(*self.src)))


def _nz_positions(sp: ca.Sparsity):
    """(row, col) of every nonzero of ``sp`` in CasADi's (column-major) order."""
    colind, row = sp.colind(), sp.row()
    return [(row[k], c) for c in range(sp.size2()) for k in range(colind[c], colind[c + 1])]


def _gather(v: ca.MX, idx: np.ndarray) -> ca.MX:
    """``v[idx]`` as a (columns of ``idx`` rows × elements) matrix: column e = ``v[idx[e]]``."""
    n, m = idx.shape
    if m == 0:
        return ca.MX(0, n)
    return ca.reshape(v[idx.ravel().tolist()], m, n)


def _dense_col(v: ca.MX) -> ca.MX:
    return ca.densify(v)


# ---------------------------------------------------------------------------------------------- the functions
class Structured:
    """The structured derivative Functions of ``model.functions[name]`` (``"ode_power"`` or ``"ode"``; module
    docstring); ``st`` is ``structure(model)``, ``stem`` prefixes every generated Function's name.

    ``costs[function name]``: operations per evaluation (SX instructions of every mapped call times its
    count, plus the sparse products and scatters), the contact stage counted as not taken — what CasADi's
    choice between the Jacobian and directional derivatives is steered by."""

    def __init__(self, model, st, stem: str, name: str = "ode_power"):
        if name not in ("ode_power", "ode"):
            raise ValueError(f"name = {name!r} is not allowed: the structure gives 'ode_power' and 'ode'")
        self.model, self.st, self.stem, self.name = model, st, stem, name
        self.power = name == "ode_power"
        self.f = model.functions[name]
        self.costs: dict[str, int] = {}
        self._cost, self._touch = 0, None
        m = model
        self.nq, self.nx, self.nu, self.n_p = m.nq, m.nx, m.nu, m.layout.size
        self.n_pow = st.n_power
        self.x = ca.MX.sym("x", self.nx)
        self.u = ca.MX.sym("u", self.nu)
        self.p = ca.MX.sym("p", self.n_p)
        nq = self.nq
        self.local = []  # per element kind: (kind, X, U, P, force rows per element, state columns per element)
        for K in st.elements:
            qc = np.array([[3 * n + c for n in nodes for c in range(3)] for nodes in K.nodes], int)
            cols = np.hstack([qc, qc + nq])
            self.local.append((K, _gather(self.x, cols), _gather(self.u, K.torques), _gather(self.p, K.params),
                               qc, cols))
        self.blocks = []
        for B in st.blocks:
            idx = np.array([[3 * n + c for n in nodes for c in range(3)] for nodes in B.nodes], int)
            self.blocks.append((B, idx, _gather(self.x, idx), _gather(self.x, idx + nq), _gather(self.p, B.params)))

    # ------------------------------------------------------------------ shared stages
    def _kinds(self, contact: bool):
        return [loc for loc in self.local if (loc[0].contact is not None) == contact]

    def _switch_each(self, K, G: ca.Function) -> ca.Function:
        """``G(x_loc, u_loc, p_loc, …)`` evaluated only while the pair touches; exact zeros else."""
        ins = G.sx_in()
        zero = ca.Function(f"{G.name()}_apart", ins, [ca.SX.zeros(G.sparsity_out(i)) for i in range(G.n_out())])
        sw = ca.Function.if_else(f"{G.name()}_if", G, zero)
        a = [ca.MX.sym(G.name_in(i), G.sparsity_in(i)) for i in range(G.n_in())]
        out = sw(K.contact(a[0], a[2]), *a)
        F = ca.Function(f"{G.name()}_sw", a, [out] if isinstance(out, ca.MX) else list(out), G.name_in(), G.name_out())
        F._test_cost = K.contact.n_instructions()
        return F

    def _touching(self) -> ca.MX | None:
        """1 if some member pair touches (MX scalar of x and p), None if the model has no contact kinds."""
        if self._touch is None:
            tests = [ca.mmax(self._map(K.contact, K.n, X, P)) for K, X, U, P, _, _ in self._kinds(True)]
            self._touch = ca.mmax(ca.vertcat(*tests)) if tests else None
        return self._touch

    def _map(self, fn: ca.Function, n: int, *args):
        """``fn`` mapped over ``n`` elements, its cost counted (a switched Function: its test only)."""
        self._cost += n * (fn.n_instructions() if fn.is_a("SXFunction") else getattr(fn, "_test_cost", 0))
        return fn.map(n)(*args)

    def _finish(self, name: str, ins, outs, names_in, names_out) -> ca.Function:
        F = ca.Function(name, ins, outs, names_in, names_out)
        self.costs[name] = int(self._cost)
        self._cost, self._touch = 0, None
        return F

    def _sc(self, shape) -> _Scatter:
        return _Scatter(shape, self)

    def _conditional(self, name: str, build, derived: list) -> list:
        """The MX outputs of ``build(*s)`` — ``s`` symbols standing for the MX expressions ``derived`` —
        evaluated only if some pair touches, exact zeros otherwise.  ``build`` may use ``self.x, u, p``."""
        syms = [ca.MX.sym(f"d{k}", v.sparsity()) for k, v in enumerate(derived)]
        base = [self.x, self.u, self.p]
        touch, cost = self._touching(), self._cost
        outputs = list(build(*syms))
        self._cost = cost  # the contact stage is not counted: it runs only while a pair touches
        body = ca.Function(f"{name}_in", base + syms, outputs)
        zero = ca.Function(f"{name}_apart", base + syms, [ca.MX(o.sparsity(), 0) for o in outputs])
        res = ca.Function.if_else(f"{name}_if", body, zero)(touch, *base, *derived)
        return [res] if isinstance(res, ca.MX) else list(res)

    def _values(self, kinds):
        """Element forces (nq) and powers (n_pow) of ``kinds``, summed."""
        f_sc, P_sc = self._sc((self.nq, 1)), self._sc((self.n_pow, 1))
        for K, X, U, P, qc, _ in kinds:
            fn = self._switch_each(K, K.fn) if K.contact is not None else K.fn
            fl, Pl = self._map(fn, K.n, X, U, P)
            f_sc.add(fl, qc.ravel())
            P_sc.add(Pl, K.power_rows.ravel())
        return f_sc.build(ca.Sparsity.dense(self.nq, 1)), P_sc.build(ca.Sparsity.dense(self.n_pow, 1))

    def _force(self):
        """The total non-gravity force on every node (nq): the contact kinds only if some pair touches."""
        f, _ = self._values(self._kinds(False))
        if self._kinds(True):
            fc = self._conditional(f"{self.stem}_contact_f", lambda: [self._values(self._kinds(True))[0]], [])[0]
            f = f + fc
        return f

    def _A(self) -> ca.MX:
        """``A = ∂a/∂f`` (nq × nq, block diagonal; independent of f since a is affine in it)."""
        A_sc = self._sc((self.nq, self.nq))
        for B, idx, Qb, Vb, Pb in self.blocks:
            qb, vb, fb, pb = B.fn.sx_in()
            a = B.fn(qb, vb, fb, pb)
            Af = ca.Function(f"{B.fn.name()}_A", [qb, pb], [ca.jacobian(a, fb)])  # affine: no fb left
            Ab = self._map(Af, B.n, Qb, Pb)
            nz = _nz_positions(Af.sparsity_out(0))
            A_sc.add(Ab, [idx[b][r] for b in range(B.n) for r, _ in nz], [idx[b][c] for b in range(B.n) for _, c in nz])
        return A_sc.build()

    # ------------------------------------------------------------------ Jacobian groups
    def _element_D(self, kinds, g: str, n_z: int, A: ca.MX | None):
        """``D_z`` (or ``A·D_z`` when ``A`` is given) and ``∂P/∂z`` of ``kinds``."""
        D_sc, P_sc = self._sc((self.nq, n_z)), self._sc((self.n_pow, n_z))
        for K, X, U, P, qc, cols in kinds:
            xl, ul, pl = K.fn.sx_in()
            fe, Pe = K.fn(xl, ul, pl)
            z = {"x": xl, "u": ul, "p": pl}[g]
            J = ca.Function(f"{K.fn.name()}_d{g}", [xl, ul, pl], [ca.jacobian(fe, z), ca.jacobian(Pe, z)])
            if K.contact is not None:
                J = self._switch_each(K, J)
            Jf, JP = self._map(J, K.n, X, U, P)
            zc = {"x": cols, "u": K.torques, "p": K.params}[g]
            nzf, nzP = _nz_positions(J.sparsity_out(0)), _nz_positions(J.sparsity_out(1))
            D_sc.add(Jf, [qc[e][r] for e in range(K.n) for r, _ in nzf], [zc[e][c] for e in range(K.n) for _, c in nzf])
            P_sc.add(JP, [K.power_rows[e][r] for e in range(K.n) for r, _ in nzP],
                     [zc[e][c] for e in range(K.n) for _, c in nzP])
        D = D_sc.build()
        return (D if A is None else ca.mtimes(A, D)), P_sc.build()

    def _block_E(self, g: str, n_z: int, f: ca.MX) -> ca.MX:
        """``E_z``: the blocks' derivatives at the force ``f`` (x: w.r.t. their q and v; p: their parameters)."""
        E_sc = self._sc((self.nq, n_z))
        nq = self.nq
        for B, idx, Qb, Vb, Pb in self.blocks:
            qb, vb, fb, pb = B.fn.sx_in()
            a = B.fn(qb, vb, fb, pb)
            z = ca.vertcat(qb, vb) if g == "x" else pb
            Ez = ca.Function(f"{B.fn.name()}_d{g}", [qb, vb, fb, pb], [ca.jacobian(a, z)])
            Eb = self._map(Ez, B.n, Qb, Vb, _gather(f, idx), Pb)
            zc = np.hstack([idx, idx + nq]) if g == "x" else B.params
            nz = _nz_positions(Ez.sparsity_out(0))
            E_sc.add(Eb, [idx[b][r] for b in range(B.n) for r, _ in nz], [zc[b][c] for b in range(B.n) for _, c in nz])
        return E_sc.build()

    def jacobian_group(self, g: str, J_ref: ca.Function) -> ca.Function:
        """``(x, u, p) → (jac_xdot_z[, jac_power_z])`` for ``z = g``, with ``J_ref``'s sparsities."""
        nq = self.nq
        n_z = {"x": self.nx, "u": self.nu, "p": self.n_p}[g]
        A = self._A()
        Ja, JP = self._element_D(self._kinds(False), g, n_z, A)
        if g != "u":  # the contact elements do not depend on u; the blocks do not either
            if self._kinds(True):
                Jc, JPc = self._conditional(f"{self.stem}_contact_d{g}",
                                            lambda As: self._element_D(self._kinds(True), g, n_z, As), [A])
                Ja, JP = Ja + Jc, JP + JPc
            Ja = Ja + self._block_E(g, n_z, self._force())
        top = ca.horzcat(ca.MX(nq, nq), ca.MX.eye(nq)) if g == "x" else ca.MX(nq, n_z)
        names = J_ref.name_out()
        out_names = [f"jac_xdot_{g}"] + ([f"jac_power_{g}"] if self.power else [])
        vals = [ca.vertcat(top, Ja), JP]
        outs = [ca.project(v, J_ref.sparsity_out(names.index(n))) for n, v in zip(out_names, vals)]
        return self._finish(f"{self.stem}_j{g}", [self.x, self.u, self.p], outs, ["x", "u", "p"], out_names)

    # ------------------------------------------------------------------ directional derivatives
    def _seeded(self, kinds, seeds):
        """Forward derivatives of the element forces and powers of ``kinds`` along ``seeds`` = (δx, δu, δp)."""
        dx, du, dp = seeds
        f_sc, P_sc = self._sc((self.nq, 1)), self._sc((self.n_pow, 1))
        for K, X, U, P, qc, cols in kinds:
            Ff = K.fn.forward(1)
            xl, ul, pl = K.fn.sx_in()
            sx, su, sp = (ca.SX.sym(n, s.sparsity()) for n, s in (("sx", xl), ("su", ul), ("sp", pl)))
            f0, P0 = K.fn(xl, ul, pl)
            d = Ff(xl, ul, pl, f0, P0, sx, su, sp)
            G = ca.Function(f"{K.fn.name()}_fwd", [xl, ul, pl, sx, su, sp], list(d))
            if K.contact is not None:
                G = self._switch_each(K, G)
            dfl, dPl = self._map(G, K.n, X, U, P, _gather(dx, cols), _gather(du, K.torques), _gather(dp, K.params))
            f_sc.add(dfl, qc.ravel())
            P_sc.add(dPl, K.power_rows.ravel())
        return f_sc.build(ca.Sparsity.dense(self.nq, 1)), P_sc.build(ca.Sparsity.dense(self.n_pow, 1))

    def _ref_inputs(self, ref: ca.Function) -> dict:
        """Fresh MX symbols for the inputs of ``ref`` (by name), ``x``, ``u``, ``p`` being the shared ones."""
        shared = {"x": self.x, "u": self.u, "p": self.p}
        return {nm: shared[nm] if nm in shared else ca.MX.sym(nm, ref.sparsity_in(k))
                for k, nm in enumerate(ref.name_in())}

    def forward(self, F_ref: ca.Function) -> ca.Function:
        """``fwd1_<name>`` (``F_ref = f.forward(1)``'s signature and sparsities)."""
        nq = self.nq
        ins = self._ref_inputs(F_ref)
        seeds = tuple(_dense_col(ins[n]) for n in ("fwd_x", "fwd_u", "fwd_p"))
        df, dP = self._seeded(self._kinds(False), seeds)
        if self._kinds(True):
            dfc, dPc = self._conditional(f"{self.stem}_contact_fwd",
                                         lambda *s: self._seeded(self._kinds(True), s), list(seeds))
            df, dP = df + dfc, dP + dPc
        f = self._force()
        da_sc = self._sc((nq, 1))
        for B, idx, Qb, Vb, Pb in self.blocks:
            Bf = B.fn.forward(1)
            qb, vb, fb, pb = B.fn.sx_in()
            sd = [ca.SX.sym(f"s{k}", v.sparsity()) for k, v in enumerate((qb, vb, fb, pb))]
            G = ca.Function(f"{B.fn.name()}_fwd", [qb, vb, fb, pb, *sd], [Bf(qb, vb, fb, pb, B.fn(qb, vb, fb, pb), *sd)])
            dab = self._map(G, B.n, Qb, Vb, _gather(f, idx), Pb, _gather(seeds[0], idx), _gather(seeds[0], idx + nq),
                            _gather(df, idx), _gather(seeds[2], B.params))
            da_sc.add(dab, idx.ravel())
        vals = {"fwd_xdot": ca.vertcat(seeds[0][nq:], da_sc.build(ca.Sparsity.dense(nq, 1))), "fwd_power": dP}
        outs = [ca.project(vals[n], F_ref.sparsity_out(k)) for k, n in enumerate(F_ref.name_out())]
        return self._finish(F_ref.name(), [ins[n] for n in F_ref.name_in()], outs, F_ref.name_in(), F_ref.name_out())

    def _adjoint_elements(self, kinds, fbar: ca.MX, Pbar: ca.MX):
        """Reverse derivatives of ``kinds`` with the seeds ``fbar`` (nq) and ``Pbar`` (n_pow): (x̄, ū, p̄)."""
        xs, us, ps = self._sc((self.nx, 1)), self._sc((self.nu, 1)), self._sc((self.n_p, 1))
        for K, X, U, P, qc, cols in kinds:
            Rf = K.fn.reverse(1)
            xl, ul, pl = K.fn.sx_in()
            f0, P0 = K.fn(xl, ul, pl)
            bf, bP = ca.SX.sym("bf", f0.sparsity()), ca.SX.sym("bP", P0.sparsity())
            G = ca.Function(f"{K.fn.name()}_adj", [xl, ul, pl, bf, bP], list(Rf(xl, ul, pl, f0, P0, bf, bP)))
            if K.contact is not None:
                G = self._switch_each(K, G)
            bx, bu, bp = self._map(G, K.n, X, U, P, _gather(fbar, qc), _gather(Pbar, K.power_rows))
            xs.add(bx, cols.ravel())
            us.add(bu, K.torques.ravel())
            ps.add(bp, K.params.ravel())
        return (xs.build(ca.Sparsity.dense(self.nx, 1)), us.build(ca.Sparsity.dense(self.nu, 1)),
                ps.build(ca.Sparsity.dense(self.n_p, 1)))

    def reverse(self, R_ref: ca.Function) -> ca.Function:
        """``adj1_<name>`` (``R_ref = f.reverse(1)``'s signature and sparsities)."""
        nq = self.nq
        ins = self._ref_inputs(R_ref)
        bxd_d = _dense_col(ins["adj_xdot"])
        bP_d = _dense_col(ins["adj_power"]) if self.power else ca.MX.zeros(self.n_pow)
        f = self._force()
        # blocks: seeds on a → adjoints of (q_b, v_b, f_b, p_b)
        bq_sc, bv_sc, bf_sc, bp_sc = (self._sc((n, 1)) for n in (nq, nq, nq, self.n_p))
        for B, idx, Qb, Vb, Pb in self.blocks:
            Br = B.fn.reverse(1)
            qb, vb, fb, pb = B.fn.sx_in()
            a0 = B.fn(qb, vb, fb, pb)
            sa = ca.SX.sym("sa", a0.sparsity())
            G = ca.Function(f"{B.fn.name()}_adj", [qb, vb, fb, pb, sa], list(Br(qb, vb, fb, pb, a0, sa)))
            bq, bv, bfb, bpb = self._map(G, B.n, Qb, Vb, _gather(f, idx), Pb, _gather(bxd_d, idx + nq))
            bq_sc.add(bq, idx.ravel())
            bv_sc.add(bv, idx.ravel())
            bf_sc.add(bfb, idx.ravel())
            bp_sc.add(bpb, B.params.ravel())
        fbar = bf_sc.build(ca.Sparsity.dense(nq, 1))
        bx, bu, bp = self._adjoint_elements(self._kinds(False), fbar, bP_d)
        if self._kinds(True):
            cx, cu, cp = self._conditional(f"{self.stem}_contact_adj",
                                           lambda fb, pb: self._adjoint_elements(self._kinds(True), fb, pb), [fbar, bP_d])
            bx, bu, bp = bx + cx, bu + cu, bp + cp
        # q̇ = v: the seed on q̇ goes to v
        bx = bx + ca.vertcat(bq_sc.build(ca.Sparsity.dense(nq, 1)),
                             bv_sc.build(ca.Sparsity.dense(nq, 1)) + bxd_d[:nq])
        bp = bp + bp_sc.build(ca.Sparsity.dense(self.n_p, 1))
        vals = {"adj_x": bx, "adj_u": bu, "adj_p": bp}
        outs = [ca.project(vals[n], R_ref.sparsity_out(k)) for k, n in enumerate(R_ref.name_out())]
        return self._finish(R_ref.name(), [ins[n] for n in R_ref.name_in()], outs, R_ref.name_in(), R_ref.name_out())


# ---------------------------------------------------------------------------------------------- wrapper
def _carr(name, vals, ctype="casadi_int"):
    vals = list(vals)
    return f"static const {ctype} {name}[{max(len(vals), 1)}] = {{{', '.join(map(str, vals)) or '0'}}};\n"


def wrapper_source(J_ref: ca.Function, jac_name: str, groups: dict[str, str]) -> str:
    """C source of ``jac_name`` with ``J_ref``'s signature (CasADi's external Jacobian interface) that calls
    the group Function named ``groups[g]`` only if one of its outputs (``jac_xdot_<g>``, ``jac_power_<g>``)
    is requested (non-NULL)."""
    names_out = J_ref.name_out()
    n_in, n_out = J_ref.n_in(), J_ref.n_out()
    src = ["/* generated by el_tensegrity.codegen.structured: the Jacobian by groups (x, u, p); a group is\n"
           "   evaluated only if one of its outputs is requested (CasADi passes NULL for the others) */\n",
           "#ifndef casadi_real\n#define casadi_real double\n#endif\n"
           "#ifndef casadi_int\n#define casadi_int long long int\n#endif\n"
           "#ifndef CASADI_SYMBOL_EXPORT\n#define CASADI_SYMBOL_EXPORT __attribute__((visibility(\"default\")))\n#endif\n"]
    for i in range(n_in):
        src.append(_carr(f"{jac_name}_sp_in{i}", J_ref.sparsity_in(i).compress()))
    for i in range(n_out):
        src.append(_carr(f"{jac_name}_sp_out{i}", J_ref.sparsity_out(i).compress()))
    for fname in groups.values():
        src.append(f"int {fname}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);\n"
                   f"int {fname}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);\n")
    src.append(f"CASADI_SYMBOL_EXPORT int {jac_name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
               f"casadi_real* w, int mem) {{\n"
               f"  const casadi_real** a = arg + {n_in};\n  casadi_real** r = res + {n_out};\n"
               f"  a[0] = arg[0]; a[1] = arg[1]; a[2] = arg[2];\n")
    for g, fname in groups.items():
        idx = [names_out.index(n) for n in (f"jac_xdot_{g}", f"jac_power_{g}") if n in names_out]
        src.append(f"  if ({' || '.join(f'res[{i}]' for i in idx)}) {{\n    "
                   + " ".join(f"r[{k}] = res[{i}];" for k, i in enumerate(idx))
                   + f"\n    if ({fname}(a, r, iw, w, 0)) return 1;\n  }}\n")
    src.append("  return 0;\n}\n")
    # the rest of CasADi's external-function API, so that a C program can call this Jacobian like any
    # generated Function (the wrapper keeps no state: one memory slot, no reference counting needed)
    src.append(f"CASADI_SYMBOL_EXPORT int {jac_name}_checkout(void) {{ return 0; }}\n"
               f"CASADI_SYMBOL_EXPORT void {jac_name}_release(int mem) {{ (void)mem; }}\n"
               f"CASADI_SYMBOL_EXPORT void {jac_name}_incref(void) {{}}\n"
               f"CASADI_SYMBOL_EXPORT void {jac_name}_decref(void) {{}}\n")
    src.append(f"CASADI_SYMBOL_EXPORT casadi_int {jac_name}_n_in(void) {{ return {n_in}; }}\n"
               f"CASADI_SYMBOL_EXPORT casadi_int {jac_name}_n_out(void) {{ return {n_out}; }}\n")
    for io, names, n in (("in", J_ref.name_in(), n_in), ("out", names_out, n_out)):
        src.append(f"CASADI_SYMBOL_EXPORT const casadi_int* {jac_name}_sparsity_{io}(casadi_int i) {{\n  switch (i) {{\n")
        src.extend(f"    case {i}: return {jac_name}_sp_{io}{i};\n" for i in range(n))
        src.append("    default: return 0;\n  }\n}\n")
        src.append(f"CASADI_SYMBOL_EXPORT const char* {jac_name}_name_{io}(casadi_int i) {{\n  switch (i) {{\n")
        src.extend(f"    case {i}: return \"{nm}\";\n" for i, nm in enumerate(names))
        src.append("    default: return 0;\n  }\n}\n")
    src.append(f"CASADI_SYMBOL_EXPORT int {jac_name}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, "
               f"casadi_int* sz_w) {{\n  casadi_int a, r, i, ww;\n  *sz_arg = {n_in}; *sz_res = {n_out}; *sz_iw = 0; "
               f"*sz_w = 0;\n")
    for fname in groups.values():
        src.append(f"  {fname}_work(&a, &r, &i, &ww);\n"
                   f"  if ({n_in} + a > *sz_arg) *sz_arg = {n_in} + a;\n"
                   f"  if ({n_out} + r > *sz_res) *sz_res = {n_out} + r;\n"
                   f"  if (i > *sz_iw) *sz_iw = i;\n  if (ww > *sz_w) *sz_w = ww;\n")
    src.append("  return 0;\n}\n")
    return "".join(src)
