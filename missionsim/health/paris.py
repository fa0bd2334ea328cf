"""The Paris-law crack-growth fault model (AIAA 2011-6294 eq. 1; SPEC 2.5, 2.6).

f[k+1] = max(0, f[k] + K[k] * max(f[k], 0)^p2 + w[k]),   K[k] = p1 * sum_i L_i^p3 * dt_i,
w ~ N(0, q): a crack length is held at its physical floor 0 (``fault.bounded = false`` drops the
outer max, the paper's literal equation).

For p2 < 1 the deterministic part is additive in u = f^(1-p2): du/dt = (1 - p2) * p1 * L^p3, so the
drive K itself is an exact additive proxy of the end-of-mission fault (SPEC 2.6).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.special import ndtr

from missionsim.health.base import FaultModelBase, censor1, hold
from missionsim.hookspecs import hookimpl
from missionsim.threads import work_threads

#: Below this expected positive part the fault is taken to sit at its fixed point f <= 0; the
#: standard deviation is floored to keep mu / sd finite.
F_FLOOR = 1e-9
SD_FLOOR = 1e-12
SQRT_2PI = math.sqrt(2.0 * math.pi)
INV_SQRT_2PI = 1.0 / SQRT_2PI
INV_SQRT2 = 1.0 / math.sqrt(2.0)


class ParisLaw(FaultModelBase):
    """Paris-law fault growth under a piecewise load."""

    name = "paris"

    def __init__(self, config) -> None:
        super().__init__(config)
        self.p1 = float(config.p1)
        self.p2 = float(config.p2)
        self.p3 = float(config.p3)
        # the compiled and scalar paths below implement this class's mean_step and linearize; a
        # subclass that changes either gets the generic paths that call its own methods
        cls = type(self)
        self._own_step = cls.mean_step is ParisLaw.mean_step
        own_linearize = cls.linearize is ParisLaw.linearize
        for name, own in (("linearize_tick", own_linearize), ("ekf_predict", own_linearize),
                          ("particle_predict", self._own_step)):
            if not own and getattr(cls, name) is getattr(ParisLaw, name):
                setattr(self, name, None)  # inherited, but for methods the subclass replaced

    def drive(self, load, duration):
        return self.p1 * np.asarray(load, dtype=float) ** self.p3 * np.asarray(duration, dtype=float)

    proxy = drive

    def mean_step(self, fault, drive):
        f = np.asarray(fault, dtype=float)
        return f + drive * np.maximum(f, 0.0) ** self.p2

    def truth_step(self, fault, drive, rng):
        if self._own_step and isinstance(fault, float):  # a mission's truth: no arrays, same numbers
            noise = float(rng.normal(0.0, math.sqrt(self.process_var)))
            return hold(fault + drive * max(fault, 0.0) ** self.p2 + noise, self.floor)
        noise = rng.normal(0.0, np.sqrt(self.process_var), size=np.shape(fault))
        return hold(self.mean_step(fault, drive) + noise, self.floor)

    def linearize(self, mean, var, drive):
        """EKF prediction of one tick, linearised at the expected positive part of the fault.

        f = 0 is a fixed point of the mean and the Jacobian 1 + K p2 f^(p2-1) is infinite there,
        so a plain EKF started at f ~ N(0, s^2) never predicts growth.  The law's nonlinearity is
        max(f, 0)^p2; it is evaluated at fbar = E[max(f, 0)] = mu Phi(mu/s) + s phi(mu/s) of the
        current Gaussian, and the Jacobian is d/dmu of that drift, 1 + K p2 fbar^(p2-1) Phi(mu/s).
        Both are finite for s > 0 and tend to the plain EKF once mu >> s.
        """
        mean = np.asarray(mean, dtype=float)
        sd = np.sqrt(np.maximum(var, SD_FLOOR ** 2))
        z = mean / sd
        cdf = ndtr(z)
        fbar = mean * cdf + sd * np.exp(-0.5 * z * z) / SQRT_2PI
        alive = fbar > F_FLOOR  # else the fault is surely at or below zero: a fixed point
        safe = np.where(alive, fbar, 1.0)
        pw = safe ** self.p2
        growth = np.where(alive, drive * pw, 0.0)
        jac = np.where(alive, 1.0 + drive * self.p2 * (pw / safe) * cdf, 1.0)
        return mean + growth, jac


    def linearize_tick(self, mean: float, var: float, drive: float) -> tuple[float, float]:
        """:meth:`linearize` of one scalar state, compiled (the numbers of :meth:`ekf_predict`)."""
        return _linearize1(float(mean), float(var), float(drive), self.p2)

    def ekf_predict(self, mean0: float, var0: float, drives: np.ndarray, n_ticks: np.ndarray,
                    z_alpha: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Compiled EKF prediction along many plans; same numbers as the generic numpy loop."""
        args = (float(mean0), float(var0), np.ascontiguousarray(drives, dtype=np.float64),
                np.ascontiguousarray(n_ticks, dtype=np.int64), self.p2, self.process_var,
                self.critical, float(z_alpha), self.floor)
        threads = work_threads(drives.size)
        if threads > 1:
            return _paris_ekf_predict_threads(*args, threads)
        return _paris_ekf_predict(*args)


    def particle_predict(self, particles: np.ndarray, drives: np.ndarray, n_ticks: np.ndarray,
                         noise: np.ndarray, critical: float) -> tuple[np.ndarray, np.ndarray]:
        """Compiled particle prediction along many plans; same numbers as the numpy reference
        :func:`missionsim.health.particle.particle_predict_reference`."""
        args = (np.ascontiguousarray(particles, dtype=np.float64),
                np.ascontiguousarray(drives, dtype=np.float64),
                np.ascontiguousarray(n_ticks, dtype=np.int64),
                np.ascontiguousarray(noise, dtype=np.float64), float(critical))
        return _paris_particles(*args, self.p2, self.floor)


@numba.njit(cache=True, error_model="numpy")
def _paris_particles(particles, drives, n_ticks, noise, critical, p2, floor):  # pragma: no cover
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
def _paris_ekf_predict(mean0, var0, drives, n_ticks, p2, q, critical, z_alpha,
                       floor):  # pragma: no cover
    """The rectified-Gaussian EKF prediction of :meth:`ParisLaw.linearize`, held at the floor
    (:func:`~missionsim.health.base.censor1`), tick by tick for all plans at once (the plans are
    independent, so the inner loop over them pipelines)."""
    mean, var, rul, last = _ekf_start(mean0, var0, drives, n_ticks)
    _ekf_chunk(mean, var, rul, drives, n_ticks, 0, mean.size, last, p2, q, critical, z_alpha,
               z_alpha * z_alpha, p2 == 0.5, floor)
    return mean, var, rul


@numba.njit(cache=True, parallel=True)
def _paris_ekf_predict_threads(mean0, var0, drives, n_ticks, p2, q, critical, z_alpha, floor,
                               threads):  # pragma: no cover
    """:func:`_paris_ekf_predict` with the plans split over ``threads`` threads (same numbers)."""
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
def _linearize1(mean, var, drive, p2):  # pragma: no cover - compiled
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


@hookimpl
def missionsim_register_fault_models(register) -> None:
    register("paris", ParisLaw)
