"""The Paris-law crack-growth fault model (AIAA 2011-6294 eq. 1; docs/reference.md §2.5, §2.6).

f[k+1] = max(0, f[k] + K[k] * max(f[k], 0)^p2 + w[k]),   K[k] = p1 * sum_i L_i^p3 * dt_i,
w ~ N(0, q): a crack length is held at its physical floor 0 (``fault.bounded = false`` drops the
outer max, the paper's literal equation).

For p2 < 1 the deterministic part is additive in u = f^(1-p2): du/dt = (1 - p2) * p1 * L^p3, so the
drive K itself is an exact additive proxy of the end-of-mission fault (docs/reference.md §2.6).

The law's compiled equations are in :mod:`missionsim.health.paris_kernels`; the filters' loops
call them (:mod:`missionsim.health.filter_kernels`), and a subclass that replaces ``mean_step``
or ``linearize`` runs the plain paths with its own (see :mod:`missionsim.health.protocols`).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from missionsim.health.base import FaultModelBase, hold, ndtr
from missionsim.health.protocols import LazyEquations
from missionsim.hookspecs import hookimpl

#: Below this expected positive part the fault is taken to sit at its fixed point f <= 0; the
#: standard deviation is floored to keep mu / sd finite.  The compiled equations
#: (health.paris_kernels) take these too, frozen when they compile; an edit here compiles them
#: again (their cache follows their imports: missionsim.numba_cache).
F_FLOOR = 1e-9
SD_FLOOR = 1e-12
SQRT_2PI = math.sqrt(2.0 * math.pi)


class ParisLaw(FaultModelBase):
    """Paris-law fault growth under a piecewise load."""

    name = "paris"
    #: the built-in [fault] keys that are this model's own parameters ([truth] may set them)
    own_keys = ("p1", "p2", "p3")
    #: the compiled ``mean_step`` and ``linearize`` the filters' loops call, imported on first
    #: use: a subclass that replaces one of them runs the plain path with its own
    #: (health.protocols)
    compiled_equations: ClassVar[Any] = LazyEquations("missionsim.health.paris_kernels")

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

    def equation_parameters(self) -> np.ndarray:
        """[p2], for the compiled equations."""
        return np.array([self.p2])


@hookimpl
def missionsim_register_fault_models(register: Any) -> None:
    register("paris", ParisLaw)
