"""Small canonical systems for tests, examples and benchmarks: one leg, one bar, the 3-bar prism, the robot."""

from __future__ import annotations

import numpy as np

from .topology import Topology, icosahedron, prism

__all__ = ["single_leg", "single_bar", "prism", "icosahedron", "perturbed_state"]


def single_leg(end_distance: float = 0.25) -> Topology:
    """One free leg (two end nodes, one joint): the two-rod spring pendulum."""
    X = np.array([[0.0, 0.0, 0.0], [end_distance, 0.0, 0.0]])
    return Topology(nodes=X, legs=((0, 1),), name="single-leg")


def single_bar(length: float = 0.3, height: float = 0.0) -> Topology:
    """One free rigid bar along x at height ``height``."""
    X = np.array([[0.0, 0.0, height], [length, 0.0, height]])
    return Topology(nodes=X, bars=((0, 1),), name="single-bar")


def perturbed_state(model, pv, seed: int = 0, scale: float = 1e-3, speed: float = 0.3,
                    compress: float = 0.995):
    """A random state near the rest shape, projected onto the constraint manifold.

    End nodes are first pulled ``compress`` towards their centroid (so no leg starts beyond its stop),
    then every coordinate is perturbed by N(0, ``scale``) m and every velocity drawn from N(0, ``speed``) m/s.
    """
    rng = np.random.default_rng(seed)
    q = model.reference_configuration(pv).reshape(-1, 3)
    cen = q[:model.n_end].mean(axis=0)
    q[:model.n_end] = cen + compress * (q[:model.n_end] - cen)
    q = q.ravel() + rng.normal(scale=scale, size=model.nq)
    v = rng.normal(scale=speed, size=model.nq)
    return model.project(q, v, pv)
