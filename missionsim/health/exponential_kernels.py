"""The compiled prognosis kernel of the exponential degradation model
(:mod:`missionsim.health.exponential`): every particle along every plan, with the numbers of
:func:`missionsim.health.particle.particle_predict_reference` run on the model's ``mean_step``
(tests compare them).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, error_model="numpy")
def particle_predict(particles: np.ndarray, drives: np.ndarray, n_ticks: np.ndarray, noise: np.ndarray, critical: float,
                     c: float, floor: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """f <- max(floor, f + (exp(K) - 1) max(f + c, 0) + w) for every plan and particle."""
    n = drives.shape[0]
    m = particles.size
    f_end = np.empty((n, m))
    first = np.full((n, m), -1, dtype=np.int64)
    for k in range(n):
        f = f_end[k]
        hit = first[k]
        f[:] = particles
        for t in range(min(n_ticks[k], drives.shape[1])):
            g = math.expm1(drives[k, t])
            w = noise[t]
            tick = t + 1
            for i in range(m):
                x = f[i]
                x = max(x + g * max(x + c, 0.0) + w[i], floor)
                f[i] = x
                hit[i] = tick if (x >= critical and hit[i] < 0) else hit[i]
    return f_end, first
