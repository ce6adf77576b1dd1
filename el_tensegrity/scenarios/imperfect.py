"""Imperfect robots (report sec. 4.2): every cable's rest length perturbed by a seeded uniform random offset.

The report's Simscape model adds "a random value between −0.3 and 0.3 centimeter" to every cable rest
length, because the perfect structure behaves "too perfect": dropped, it balances on two legs instead of
tipping over.  We see the same with the perfect robot: after a symmetric 2-legged jump it can rock on an
edge for seconds, held in its symmetry plane, before rounding errors let it fall to one side.

The rest lengths are per-member entries of the runtime parameter vector (``cable_rest_length``, one per
cable, :class:`~el_tensegrity.params.ParameterLayout`), so an imperfect robot is just another vector ``p``
for the same compiled model.  Seeds: an integer, or a :class:`numpy.random.SeedSequence` (a Monte-Carlo
run ``i`` of a study with seed ``s`` uses ``SeedSequence(s, spawn_key=(i,))``, so the robot of run ``i``
does not depend on which worker runs it or in which order).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["rest_length_offsets", "imperfect_parameters", "run_seed", "REPORT_AMPLITUDE_M"]

#: The report's perturbation amplitude: uniform in ±0.3 cm (sec. 4.2).
REPORT_AMPLITUDE_M = 0.003


def run_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The seed of run ``index`` of a study seeded with ``seed`` (independent of the order of execution)."""
    for nm, v in (("seed", seed), ("index", index)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{nm} = {v!r} is not allowed: must be an integer >= 0")
    return np.random.SeedSequence(int(seed), spawn_key=(int(index),))


def rest_length_offsets(n_cables: int, seed, amplitude_m: float = REPORT_AMPLITUDE_M) -> np.ndarray:
    """``n_cables`` offsets (m), independent and uniform in ``[−amplitude_m, amplitude_m]``."""
    if not (isinstance(amplitude_m, (int, float)) and math.isfinite(amplitude_m) and amplitude_m >= 0):
        raise ValueError(f"amplitude_m = {amplitude_m!r} is not allowed: must be a finite number >= 0 (m)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer, np.random.SeedSequence)):
        raise ValueError(f"seed = {seed!r} is not allowed: give an integer >= 0 or a numpy SeedSequence")
    if isinstance(seed, (int, np.integer)) and seed < 0:
        raise ValueError(f"seed = {seed!r} is not allowed: must be >= 0")
    return np.random.default_rng(seed).uniform(-amplitude_m, amplitude_m, int(n_cables))


def imperfect_parameters(model, params, seed, amplitude_m: float = REPORT_AMPLITUDE_M) -> np.ndarray:
    """The runtime vector of ``params`` (a :class:`~el_tensegrity.params.Params` or a vector) with every cable
    rest length offset by :func:`rest_length_offsets` — the report's imperfect robot."""
    p = np.asarray(params, float).ravel().copy() if isinstance(params, np.ndarray) else model.parameters(params)
    sl = model.layout.slice("cable_rest_length")
    L = p[sl]
    dL = rest_length_offsets(L.size, seed, amplitude_m)
    if np.any(L + dL <= 0):
        raise ValueError(f"amplitude_m = {amplitude_m} m is not allowed here: it makes a cable rest length <= 0 "
                         f"(shortest {L.min():.4g} m)")
    p[sl] = L + dL
    return p
