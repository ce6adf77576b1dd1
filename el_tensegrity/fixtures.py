"""Small canonical systems for tests, examples and benchmarks: one leg, one bar, the 3-bar prism, the robot,
and a random state near a model's rest shape."""

from __future__ import annotations

import numpy as np

from .topology import icosahedron, prism, single_bar, single_leg  # noqa: F401

__all__ = ["single_leg", "single_bar", "prism", "icosahedron", "perturbed_state"]


def perturbed_state(model, p, seed: int = 0, scale: float = 1e-3, speed: float = 0.3,
                    compress: float = 0.995):
    """A random state near the rest shape, projected onto the constraint manifold.

    End nodes are first pulled ``compress`` towards their centroid (so no leg starts beyond its stop),
    then every coordinate is perturbed by N(0, ``scale``) m and every velocity drawn from N(0, ``speed``) m/s.
    """
    rng = np.random.default_rng(seed)
    q = model.reference_configuration(p).reshape(-1, 3)
    cen = q[:model.n_end].mean(axis=0)
    q[:model.n_end] = cen + compress * (q[:model.n_end] - cen)
    q = q.ravel() + rng.normal(scale=scale, size=model.nq)
    v = rng.normal(scale=speed, size=model.nq)
    return model.project(q, v, p)
