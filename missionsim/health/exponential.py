"""Exponential degradation under load (``fault.model = "exponential"``).

    f[k+1] = max(0, f[k] + (exp(K[k]) - 1) * max(f[k] + c, 0) + w[k]),   w ~ N(0, process_var)
    K[k]   = rate * sum_i (L_i / L_ref)^m * dt_i

The shifted fault f + c grows by the factor exp(K) in a tick: the classic exponential degradation
signal (Gebraeel et al. 2005), with the growth rate driven by the load instead of calendar time.
``c`` (``offset``) is the level from which growth starts: at f = 0 the fault already grows at
rate c, so there is no fixed point at zero (unlike the Paris law).  Its own keys in ``[fault]``:

- ``rate`` (default 0.05): growth of log(f + c) per unit of normalised load-time;
- ``load_exponent`` m (default 2.0) and ``reference_load`` L_ref (default 25.0, about the paper's
  load at 0.2 on terrain 0.55);
- ``offset`` c (default 1.0).

``p1``, ``p2`` and ``p3`` (the Paris law's) are not used.  Damage proxy (docs/reference.md
§2.6): the drive K itself, exact and additive, since log(f + c) grows by exactly K along a
noise-free path.  The map is affine in f above -c, so while P(f < -c) is nil the EKF's mean
and variance are exact.  Early process noise is amplified by exp(sum K) like the fault itself,
so the spread at the end of a mission is wide relative to the mean when the fault starts near
zero.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from missionsim.health.base import FaultModelBase, hold, ndtr, power_load_drive
from missionsim.health.protocols import LazyEquations
from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values

SD_FLOOR = 1e-12
SQRT_2PI = math.sqrt(2.0 * math.pi)


class ExponentialDegradation(FaultModelBase):
    """Load-driven exponential growth of f + c."""

    name = "exponential"
    #: none of the built-in [fault] keys is its own: p1, p2, p3 are not listed in its config
    own_keys: tuple[str, ...] = ()
    params = {
        "rate": Param(0.05, "growth of log(f + offset) per unit of normalised load-time", gt=0.0),
        "load_exponent": Param(2.0, "exponent m of the normalised load (L / L_ref)^m", gt=0.0),
        "reference_load": Param(25.0, "load L_ref that drives growth at `rate` per second", gt=0.0),
        "offset": Param(1.0, "level c from which growth starts: f + c grows", gt=0.0),
    }
    #: the compiled ``mean_step`` the particle filter's loop calls, imported on first use
    #: (health.protocols)
    compiled_equations: ClassVar[Any] = LazyEquations("missionsim.health.exponential_kernels")

    def __init__(self, config: Any) -> None:
        super().__init__(config)
        p = param_values(config, self.params)
        self.rate = float(p["rate"])
        self.load_exponent = float(p["load_exponent"])
        self.reference_load = float(p["reference_load"])
        self.offset = float(p["offset"])

    def drive(self, load: Any, duration: Any) -> np.ndarray:
        return power_load_drive(self.rate, load, self.reference_load, self.load_exponent,
                                duration)

    proxy = drive  # log(f + c) grows by exactly the drive: an exact additive proxy

    def mean_step(self, fault: Any, drive: Any) -> np.ndarray:
        f = np.asarray(fault, dtype=float)
        return f + np.expm1(drive) * np.maximum(f + self.offset, 0.0)

    def truth_step(self, fault: Any, drive: Any, rng: np.random.Generator) -> Any:
        noise = rng.normal(0.0, np.sqrt(self.process_var), size=np.shape(fault))
        return hold(self.mean_step(fault, drive) + noise, self.floor)

    def linearize(self, mean: Any, var: Any, drive: Any) -> tuple[np.ndarray, np.ndarray]:
        """EKF step at the expected positive part g = E[max(f + c, 0)] of the Gaussian.

        Predicted mean mu + (e^K - 1) g (exact for a Gaussian), Jacobian 1 + (e^K - 1) Phi(z),
        z = (mu + c) / sigma: the plain affine Jacobian 1 + (e^K - 1) once mu + c >> sigma.
        """
        mean = np.asarray(mean, dtype=float)
        sd = np.sqrt(np.maximum(var, SD_FLOOR ** 2))
        shifted = mean + self.offset
        z = shifted / sd
        cdf = ndtr(z)
        g = shifted * cdf + sd * np.exp(-0.5 * z * z) / SQRT_2PI
        growth = np.expm1(drive)
        return mean + growth * g, 1.0 + growth * cdf

    def equation_parameters(self) -> np.ndarray:
        """[offset c], for the compiled equation."""
        return np.array([self.offset])


@hookimpl
def missionsim_register_fault_models(register: Any) -> None:
    register("exponential", ExponentialDegradation)
