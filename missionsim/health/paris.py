"""The Paris-law crack-growth fault model (AIAA 2011-6294 eq. 1; docs/reference.md §2.5, §2.6).

f[k+1] = max(0, f[k] + K[k] * max(f[k], 0)^p2 + w[k]),   K[k] = p1 * sum_i L_i^p3 * dt_i,
w ~ N(0, q): a crack length is held at its physical floor 0 (``fault.bounded = false`` drops the
outer max, the paper's literal equation).

For p2 < 1 the deterministic part is additive in u = f^(1-p2): du/dt = (1 - p2) * p1 * L^p3, so the
drive K itself is an exact additive proxy of the end-of-mission fault (docs/reference.md §2.6).

The model's compiled EKF and particle predictions are in :mod:`missionsim.health.paris_kernels`;
``kernel_equations`` says which of its equations each implements, so that a subclass that
replaces one of them runs the plain paths (see :mod:`missionsim.health.protocols`).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from scipy.special import ndtr

from missionsim.health import paris_kernels as kernels
from missionsim.health.base import FaultModelBase, hold
from missionsim.health.paris_kernels import F_FLOOR, SD_FLOOR, SQRT_2PI
from missionsim.hookspecs import hookimpl
from missionsim.threads import work_threads


class ParisLaw(FaultModelBase):
    """Paris-law fault growth under a piecewise load."""

    name = "paris"
    #: the built-in [fault] keys that are this model's own parameters ([truth] may set them)
    own_keys = ("p1", "p2", "p3")
    #: the compiled kernels and the equations each computes: a subclass that replaces one of
    #: them runs the plain path until it brings a kernel of its own (health.protocols)
    kernel_equations: ClassVar[dict[str, tuple[str, ...]]] = {
        "linearize_tick": ("linearize",), "ekf_predict": ("linearize",),
        "particle_predict": ("mean_step",)}

    def __init__(self, config: Any) -> None:
        super().__init__(config)
        self.p1 = float(config.p1)
        self.p2 = float(config.p2)
        self.p3 = float(config.p3)

    def drive(self, load: Any, duration: Any) -> np.ndarray:
        return self.p1 * np.asarray(load, dtype=float) ** self.p3 * np.asarray(duration, dtype=float)

    proxy = drive

    def mean_step(self, fault: Any, drive: Any) -> np.ndarray:
        f = np.asarray(fault, dtype=float)
        return f + drive * np.maximum(f, 0.0) ** self.p2

    def truth_step(self, fault: Any, drive: Any, rng: np.random.Generator) -> Any:
        # a mission's truth: no arrays, the numbers of this class's mean_step
        if isinstance(fault, float) and type(self).mean_step is ParisLaw.mean_step:
            noise = float(rng.normal(0.0, math.sqrt(self.process_var)))
            return hold(fault + drive * max(fault, 0.0) ** self.p2 + noise, self.floor)
        noise = rng.normal(0.0, np.sqrt(self.process_var), size=np.shape(fault))
        return hold(self.mean_step(fault, drive) + noise, self.floor)

    def linearize(self, mean: Any, var: Any, drive: Any) -> tuple[np.ndarray, np.ndarray]:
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
        return kernels.linearize1(float(mean), float(var), float(drive), self.p2)

    def ekf_predict(self, mean0: float, var0: float, drives: np.ndarray, n_ticks: np.ndarray,
                    z_alpha: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Compiled EKF prediction along many plans; same numbers as the generic numpy loop."""
        args = (float(mean0), float(var0), np.ascontiguousarray(drives, dtype=np.float64),
                np.ascontiguousarray(n_ticks, dtype=np.int64), self.p2, self.process_var,
                self.critical, float(z_alpha), self.floor)
        threads = work_threads(drives.size)
        if threads > 1:
            return kernels.ekf_predict_threads(*args, threads)
        return kernels.ekf_predict(*args)

    def particle_predict(self, particles: np.ndarray, drives: np.ndarray, n_ticks: np.ndarray,
                         noise: np.ndarray, critical: float) -> tuple[np.ndarray, np.ndarray]:
        """Compiled particle prediction along many plans; same numbers as the numpy reference
        :func:`missionsim.health.particle.particle_predict_reference`."""
        args = (np.ascontiguousarray(particles, dtype=np.float64),
                np.ascontiguousarray(drives, dtype=np.float64),
                np.ascontiguousarray(n_ticks, dtype=np.int64),
                np.ascontiguousarray(noise, dtype=np.float64), float(critical))
        return kernels.particle_predict(*args, self.p2, self.floor)


@hookimpl
def missionsim_register_fault_models(register: Any) -> None:
    register("paris", ParisLaw)
