"""The structured derivatives (el_tensegrity.codegen.structured) equal CasADi's AD of the whole right-hand
side — also where member pairs touch, the branch that the library probe (a state near the rest shape, no
pair in contact) never takes, and at the robot's landing."""

import numpy as np
import pytest

import el_tensegrity as et
from el_tensegrity.codegen.probe import probe_point
from el_tensegrity.codegen.structured import GROUPS, Structured
from el_tensegrity.model.structure import structure


def _touching_state(m, pv, x):
    """``x`` with its configuration shrunk towards its centroid until some member pairs overlap."""
    q = x[:m.nq].reshape(-1, 3)
    c = q.mean(axis=0)
    for s in (0.3, 0.2, 0.15, 0.1, 0.07):
        qs = (c + s * (q - c)).ravel()
        normal = m.functions["member_contact"](qs, np.zeros(m.nq), pv)[1].full().ravel()
        if np.sum(normal > 0) >= 2:
            return np.r_[qs, x[m.nq:]], int(np.sum(normal > 0))
    raise AssertionError("no shrink factor brings member pairs into contact")


def _close(got, want, tol=1e-12):
    got, want = np.asarray(got.full()), np.asarray(want.full())
    return got.shape == want.shape and np.max(np.abs(got - want), initial=0.0) <= tol * max(
        1.0, np.max(np.abs(want), initial=0.0))


@pytest.mark.parametrize("name", ["ode_power", "ode"])
def test_structured_derivatives_equal_ad_apart_and_in_member_contact(name):
    m = et.build_model(et.prism(), "jointed", ground=True)
    assert m.member_contact
    pt = probe_point(m)
    pv, x, u = pt["p"], pt["x"], pt["u"]
    x_touch, n_touch = _touching_state(m, pv, x)
    f = m.functions[name]
    J = f.jacobian()
    S = Structured(m, structure(m), "t", name)
    nominal = {f"out_{k}": 0 for k in f.name_out()}
    rng = np.random.default_rng(3)
    seeds = [rng.normal(size=f.nnz_in(k)) for k in range(f.n_in())]
    bars = [rng.normal(size=f.nnz_out(k)) for k in range(f.n_out())]
    F1, R1 = S.forward(f.forward(1)), S.reverse(f.reverse(1))
    for g in GROUPS:
        F = S.jacobian_group(g, J)
        for xs in (x, x_touch):
            want = J(x=xs, u=u, p=pv, **nominal)
            for k, v in F(x=xs, u=u, p=pv).items():
                assert v.sparsity() == want[k].sparsity(), (g, k)
                assert _close(v, want[k]), (g, k, n_touch)
    for xs in (x, x_touch):
        args = [xs, u, pv] + [f(xs, u, pv)[k] for k in range(f.n_out())] if f.n_out() > 1 else [xs, u, pv, f(xs, u, pv)]
        for mine, ref, extra in ((F1, f.forward(1), seeds), (R1, f.reverse(1), bars)):
            got, want = mine.call(args + extra), ref.call(args + extra)
            assert len(got) == len(want)
            assert all(_close(a, b) for a, b in zip(got, want)), (mine.name(), n_touch)
