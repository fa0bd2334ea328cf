"""The compiled prognosis kernels of the Paris law (:mod:`missionsim.health.paris`).

numba versions of the model's EKF prediction and particle prediction along many plans at once,
with the numbers of the plain references (:func:`missionsim.health.ekf.ekf_predict_reference`
and :func:`missionsim.health.particle.particle_predict_reference` run on
:meth:`ParisLaw.linearize <missionsim.health.paris.ParisLaw.linearize>` and
:meth:`~missionsim.health.paris.ParisLaw.mean_step`); tests compare them.

- :func:`linearize1`: ``linearize`` of one scalar state (the EKF estimator's health tick);
- :func:`ekf_predict` / :func:`ekf_predict_threads`: the rectified-Gaussian EKF prediction of
  every plan, held at the floor, serial or with the plans split over threads;
- :func:`particle_predict`: every particle along every plan, with common process noise.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from missionsim.health.base import censor1
from missionsim.health.filter_kernels import LINEARIZE, STEP

#: Below this expected positive part the fault is taken to sit at its fixed point f <= 0; the
#: standard deviation is floored to keep mu / sd finite.
F_FLOOR = 1e-9
SD_FLOOR = 1e-12
SQRT_2PI = math.sqrt(2.0 * math.pi)
INV_SQRT_2PI = 1.0 / SQRT_2PI
INV_SQRT2 = 1.0 / math.sqrt(2.0)


@numba.njit(cache=True, error_model="numpy")
def particle_predict(particles: np.ndarray, drives: np.ndarray, n_ticks: np.ndarray, noise: np.ndarray, critical: float,
                     p2: float, floor: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """f <- max(floor, f + K max(f, 0)^p2 + w) for every plan and particle; for p2 = 0.5 (the
    paper's) the particle loop takes a square root, which vectorises."""
    n = drives.shape[0]
    m = particles.size
    root = p2 == 0.5
    f_end = np.empty((n, m))
    first = np.full((n, m), -1, dtype=np.int64)
    for k in range(n):
        f = f_end[k]
        hit = first[k]
        f[:] = particles
        for t in range(min(n_ticks[k], drives.shape[1])):
            K = drives[k, t]
            w = noise[t]
            tick = t + 1
            if root:
                for i in range(m):
                    x = f[i]
                    x = max(x + K * math.sqrt(max(x, 0.0)) + w[i], floor)
                    f[i] = x
                    hit[i] = tick if (x >= critical and hit[i] < 0) else hit[i]
            else:
                for i in range(m):
                    x = f[i]
                    g = x ** p2 if x > 0.0 else 0.0
                    x = max(x + K * g + w[i], floor)
                    f[i] = x
                    hit[i] = tick if (x >= critical and hit[i] < 0) else hit[i]
    return f_end, first


@numba.njit(cache=True, inline="always")
def _ekf_start(mean0, var0, drives, n_ticks):  # pragma: no cover - compiled
    """Every plan's state at the current tick, and the longest horizon any plan runs."""
    n, horizon = drives.shape
    mean = np.full(n, mean0)
    var = np.full(n, var0)
    rul = np.full(n, -1, dtype=np.int64)
    last = 0
    for k in range(n):
        last = max(last, min(n_ticks[k], horizon))
    return mean, var, rul, last


@numba.njit(cache=True)
def ekf_predict(mean0: float, var0: float, drives: np.ndarray, n_ticks: np.ndarray, p2: float, q: float,
                critical: float, z_alpha: float, floor: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """The rectified-Gaussian EKF prediction of :meth:`~missionsim.health.paris.ParisLaw.linearize`, held at the floor
    (:func:`~missionsim.health.base.censor1`), tick by tick for all plans at once (the plans are
    independent, so the inner loop over them pipelines)."""
    mean, var, rul, last = _ekf_start(mean0, var0, drives, n_ticks)
    _ekf_chunk(mean, var, rul, drives, n_ticks, 0, mean.size, last, p2, q, critical, z_alpha,
               z_alpha * z_alpha, p2 == 0.5, floor)
    return mean, var, rul


@numba.njit(cache=True, parallel=True)
def ekf_predict_threads(mean0: float, var0: float, drives: np.ndarray, n_ticks: np.ndarray, p2: float,
                        q: float, critical: float, z_alpha: float, floor: float, threads: int
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """:func:`ekf_predict` with the plans split over ``threads`` threads (same numbers)."""
    mean, var, rul, last = _ekf_start(mean0, var0, drives, n_ticks)
    n = mean.size
    for ch in numba.prange(threads):
        _ekf_chunk(mean, var, rul, drives, n_ticks, ch * n // threads, (ch + 1) * n // threads,
                   last, p2, q, critical, z_alpha, z_alpha * z_alpha, p2 == 0.5, floor)
    return mean, var, rul


@numba.njit(cache=True, inline="always")
def _rectified(m, v, K, p2, root):  # pragma: no cover - compiled
    """One tick of the rectified-Gaussian EKF prediction: (next mean, Jacobian)."""
    v2 = max(v, SD_FLOOR * SD_FLOOR)
    if m > 0.0 and m * m > 81.0 * v2:  # z > 9: Phi = 1, phi = 0 to double precision
        cdf = 1.0
        fbar = m
    else:
        sd = math.sqrt(v2)
        z = m / sd
        cdf = 0.5 * math.erfc(z * -INV_SQRT2)
        fbar = m * cdf + sd * math.exp(-0.5 * z * z) * INV_SQRT_2PI
    if fbar > F_FLOOR:
        if root:  # pw / fbar = 1 / sqrt(fbar): one division fewer
            pw = math.sqrt(fbar)
            return m + K * pw, 1.0 + K * p2 * cdf / pw
        pw = fbar ** p2
        return m + K * pw, 1.0 + K * p2 * (pw / fbar) * cdf
    return m, 1.0


@numba.njit(cache=True)
def linearize1(mean: float, var: float, drive: float, p2: float
               ) -> tuple[float, float]:  # pragma: no cover - compiled
    return _rectified(mean, var, drive, p2, p2 == 0.5)


@numba.njit(cache=True)
def _ekf_chunk(mean, var, rul, drives, n_ticks, lo, hi, last, p2, q, critical, z_alpha, za2,
               root, floor):  # pragma: no cover - compiled
    bounded = floor > -np.inf
    for t in range(last):
        for k in range(lo, hi):
            if t >= n_ticks[k]:
                continue
            m = mean[k]
            v = var[k]
            m, jac = _rectified(m, v, drives[k, t], p2, root)
            v = jac * jac * v + q
            if bounded:  # loop-invariant: the unbounded model skips the hold entirely
                m, v = censor1(m, v, floor)
            mean[k] = m
            var[k] = v
            if rul[k] < 0:  # m + z_alpha sqrt(v) >= critical, without the square root
                gap = critical - m
                if z_alpha >= 0.0:
                    hit = gap <= 0.0 or gap * gap <= za2 * v
                else:
                    hit = gap <= 0.0 and gap * gap >= za2 * v
                if hit:
                    rul[k] = t + 1


# ---- the law's compiled equations, for the filters' loops (missionsim.health.filter_kernels) --

@numba.njit(STEP, cache=True, error_model="numpy")
def mean_step_equation(f, K, params):  # pragma: no cover - compiled
    """f <- f + K max(f, 0)^p2 for every particle (params = [p2]); a square root for
    p2 = 0.5 (the paper's), which vectorises."""
    p2 = params[0]
    if p2 == 0.5:
        for i in range(f.size):
            x = f[i]
            f[i] = x + K * math.sqrt(max(x, 0.0))
    else:
        for i in range(f.size):
            x = f[i]
            g = x ** p2 if x > 0.0 else 0.0
            f[i] = x + K * g


@numba.njit(LINEARIZE, cache=True)
def linearize_equation(m, v, K, params):  # pragma: no cover - compiled
    """:meth:`ParisLaw.linearize <missionsim.health.paris.ParisLaw.linearize>` of one state
    (params = [p2])."""
    p2 = params[0]
    return _rectified(m, v, K, p2, p2 == 0.5)
