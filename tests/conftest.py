"""Shared fixtures: canonical models are built once per session."""

import pytest

import el_tensegrity as et
from el_tensegrity.model import build_model
from el_tensegrity.topology import icosahedron


@pytest.fixture(scope="session")
def optimal():
    return et.preset("optimal")


@pytest.fixture(scope="session")
def standard():
    return et.preset("standard")


@pytest.fixture(scope="session", params=["jointed", "lumped"])
def robot(request):
    """The 6-leg robot in both fidelities (free space, no ground)."""
    return build_model(icosahedron(), request.param)


@pytest.fixture(scope="session")
def jointed():
    return build_model(icosahedron(), "jointed")


@pytest.fixture(scope="session")
def lumped():
    return build_model(icosahedron(), "lumped")
