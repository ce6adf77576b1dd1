"""Scenarios: the jump torque comes from (and is limited by) the parameter vector; the rest-state cache
lives exactly as long as its model."""

import gc
import weakref

import numpy as np
import pytest

from el_tensegrity.model import build_model
from el_tensegrity.topology import icosahedron, prism


@pytest.fixture(scope="module")
def lumped_ground():
    return build_model(icosahedron(), "lumped", ground=True)


def _with(model, params, **entries):
    vals = model.layout.unpack(model.parameters(params))
    vals.update({k: np.atleast_1d(float(v)) for k, v in entries.items()})
    return model.layout.pack(vals)


def test_parameter_vector_carries_the_actuator(lumped_ground, optimal):
    vals = lumped_ground.layout.unpack(lumped_ground.parameters(optimal.replace(motor_torque_Nm=30.0)))
    assert vals["motor_torque"][0] == 30.0 and vals["motor_torque_limit"][0] == optimal.motor_torque_limit_Nm


@pytest.mark.parametrize("fn", ["standard_jump", "release_jump"])
def test_raw_vector_torque_is_checked_against_its_limit(lumped_ground, optimal, fn):
    """A raw p carries motor_torque_limit: an explicit torque above it is refused before anything runs."""
    from el_tensegrity import scenarios

    pv = lumped_ground.parameters(optimal)
    with pytest.raises(ValueError, match="motor limit"):
        getattr(scenarios, fn)(lumped_ground, pv, torque=optimal.motor_torque_limit_Nm + 5.0, mode="interpreted")


@pytest.mark.parametrize("fn", ["standard_jump", "release_jump"])
def test_default_torque_is_the_vectors_motor_torque(lumped_ground, optimal, fn):
    """torque=None takes p's motor_torque (not a hard-coded 50 N·m): 60 N·m above a 55 N·m limit is refused."""
    from el_tensegrity import scenarios

    pv = _with(lumped_ground, optimal, motor_torque=60.0, motor_torque_limit=55.0)
    with pytest.raises(ValueError, match="60.0 N·m is not allowed"):
        getattr(scenarios, fn)(lumped_ground, pv, mode="interpreted")


def test_jump_actuation_uses_the_vectors_torque(lumped_ground, optimal):
    from el_tensegrity.scenarios import jump_actuation

    pv = _with(lumped_ground, optimal, motor_torque=30.0)
    act, t_rel = jump_actuation(lumped_ground, p=pv)
    pair = list(lumped_ground.topology.jumping_pair((0, 2, 5)))
    assert np.all(act(1.0)[pair] == 30.0) and act(t_rel, "right").max() == 0.0
    with pytest.raises(ValueError, match="torque"):
        jump_actuation(lumped_ground)  # neither a torque nor p


def test_rest_state_cache_dies_with_its_model(optimal):
    """The cache is keyed by the model object weakly: a model's rest state is never served to another
    model (ids are reused after garbage collection) and does not outlive it."""
    from el_tensegrity.scenarios import jumps, rest_state

    params = optimal.replace(cable_rest_length_m=0.1)
    kw = dict(face=(0, 1, 2), duration=0.2, force_tol=1e3, mode="interpreted")
    m = build_model(prism(), "jointed", ground=True)
    x = rest_state(m, m.parameters(params), **kw)
    assert x.shape == (m.nx,)
    assert rest_state(m, m.parameters(params), **kw) is not x  # a copy from the cache ...
    assert np.array_equal(rest_state(m, m.parameters(params), **kw), x)  # ... of the same state
    n = len(jumps._REST_CACHE)
    ref = weakref.ref(m)
    del m
    gc.collect()
    assert ref() is None and len(jumps._REST_CACHE) == n - 1
    m2 = build_model(icosahedron(), "lumped", ground=True)  # a new model (maybe at the old id), another size
    x2 = rest_state(m2, m2.parameters(params), **{**kw, "face": (0, 2, 5)})
    assert x2.shape == (m2.nx,) != x.shape


def test_form_found_rest_state_is_stored_on_disk_by_content(optimal, tmp_path, monkeypatch):
    """A form-found rest state is read back from the on-disk store bit for bit (a new model object, as in a
    new process, builds no statics solver); another torque or parameter vector is another key; a corrupted
    or wrong-sized file is ignored and the state solved again."""
    from el_tensegrity.scenarios import _rest_store, jumps, rest_state

    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
    m = build_model(icosahedron(), "lumped", ground=True)
    pv = m.parameters(optimal)
    x = rest_state(m, pv, (0, 2, 5))
    files = list((tmp_path / _rest_store.LAYOUT).glob("*.json"))
    assert len(files) == 1
    k = _rest_store.key(m, pv, (0, 2, 5), 0.0)
    assert np.array_equal(_rest_store.load(k, m.nx), x)
    assert k != _rest_store.key(m, pv, (0, 2, 5), 10.0) != _rest_store.key(m, pv * (1 + 1e-12), (0, 2, 5), 0.0)

    def no_solve(*a, **kw):
        raise AssertionError("the stored rest state was not used")

    m2 = build_model(icosahedron(), "lumped", ground=True)  # a fresh model: empty in-memory cache
    monkeypatch.setattr(jumps, "_form_found", no_solve)
    assert np.array_equal(rest_state(m2, pv, (0, 2, 5)), x)
    monkeypatch.undo()
    monkeypatch.setenv("EL_TENSEGRITY_CACHE", str(tmp_path))
    for bad in ("{not json", '{"key": "%s", "x": [1.0, 2.0]}' % k):
        files[0].write_text(bad)
        assert _rest_store.load(k, m.nx) is None
        m3 = build_model(icosahedron(), "lumped", ground=True)
        assert np.allclose(rest_state(m3, pv, (0, 2, 5)), x, atol=1e-9)
    assert np.array_equal(_rest_store.load(k, m.nx), rest_state(m3, pv, (0, 2, 5)))  # rewritten
    assert _rest_store.clear() == 1 and _rest_store.load(k, m.nx) is None
