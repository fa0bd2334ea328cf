"""Battery capacity fade under load (``fault.model = "battery"``).

The fault is the capacity lost, in percent.  Cycling fade follows a power law in the charge
throughput Q (Wang et al., J. Power Sources 196, 2011: Q_loss = B Q^z with z ~ 0.55), and the
load sets how fast charge flows and how much each unit of it hurts:

    f[k+1] = max(0, B * ((max(f[k], 0) / B)^(1/z) + A[k])^z + w[k]),   w ~ N(0, process_var)
    A[k]   = rate * sum_i (L_i / L_ref)^m * dt_i

A is the stress-weighted throughput of the tick (m > 1: high current ages faster per unit of
charge).  The tick map is the exact solution of df/dQ = z B^(1/z) f^(1 - 1/z) over the tick, so
the fade decelerates as it grows, and the noise-free fault after a whole plan is B (Q0 + sum A)^z.
Its own keys in ``[fault]``:

- ``fade_coefficient`` B (default 0.5): fade in percent after one unit of throughput;
- ``fade_exponent`` z (default 0.55, in (0, 1]);
- ``rate`` (default 1.0): throughput per second at the reference load;
- ``reference_load`` L_ref (default 25.0) and ``load_exponent`` m (default 1.5).

``p1``, ``p2`` and ``p3`` (the Paris law's) are not used; set ``fault.critical`` to the fade at
end of life (20 % is usual).  Damage proxy (docs/reference.md §2.6): A, exact and additive,
since Q = (f / B)^(1/z) grows by exactly A along a noise-free path.  The particle prognoser runs
the numpy reference (two powers per particle-step: slower than the compiled models).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from missionsim.health.base import FaultModelBase, hold, ndtr, power_load_drive
from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values

SD_FLOOR = 1e-12
F_FLOOR = 1e-12
SQRT_2PI = math.sqrt(2.0 * math.pi)


class CapacityFade(FaultModelBase):
    """Power-law capacity fade driven by stress-weighted charge throughput."""

    name = "battery"
    #: none of the built-in [fault] keys is its own: p1, p2, p3 are not listed in its config
    own_keys: tuple[str, ...] = ()
    params = {
        "fade_coefficient": Param(0.5, "fade B (percent) after one unit of throughput", gt=0.0),
        "fade_exponent": Param(0.55, "power-law exponent z of the fade in throughput",
                               gt=0.0, le=1.0),
        "rate": Param(1.0, "throughput per second at the reference load", gt=0.0),
        "reference_load": Param(25.0, "load L_ref of the nominal current", gt=0.0),
        "load_exponent": Param(1.5, "stress exponent m of the normalised load", gt=0.0),
    }

    def __init__(self, config: Any) -> None:
        super().__init__(config)
        p = param_values(config, self.params)
        self.coefficient = float(p["fade_coefficient"])
        self.exponent = float(p["fade_exponent"])
        self.rate = float(p["rate"])
        self.reference_load = float(p["reference_load"])
        self.load_exponent = float(p["load_exponent"])

    def drive(self, load: Any, duration: Any) -> np.ndarray:
        return power_load_drive(self.rate, load, self.reference_load, self.load_exponent,
                                duration)

    proxy = drive  # the throughput Q = (f / B)^(1/z) grows by exactly the drive

    def throughput(self, fault: Any) -> np.ndarray:
        """Q of a fade level: (max(f, 0) / B)^(1/z)."""
        return (np.maximum(np.asarray(fault, dtype=float), 0.0) / self.coefficient) \
            ** (1.0 / self.exponent)

    def mean_step(self, fault: Any, drive: Any) -> np.ndarray:
        f = np.asarray(fault, dtype=float)
        grown = self.coefficient * (self.throughput(f) + drive) ** self.exponent
        return np.where(f > 0, grown, f + self.coefficient * np.asarray(drive) ** self.exponent)

    def truth_step(self, fault: Any, drive: Any, rng: np.random.Generator) -> Any:
        noise = rng.normal(0.0, math.sqrt(self.process_var), size=np.shape(fault))
        return hold(self.mean_step(fault, drive) + noise, self.floor)

    def linearize(self, mean: Any, var: Any, drive: Any) -> tuple[np.ndarray, np.ndarray]:
        """EKF step at the expected positive part fbar of the Gaussian (the law is flat below
        zero): mean + (g(fbar) - fbar), Jacobian 1 + (g'(fbar) - 1) Phi(mu / sigma), with g the
        noise-free map of a positive fault."""
        mean = np.asarray(mean, dtype=float)
        sd = np.sqrt(np.maximum(var, SD_FLOOR ** 2))
        z = mean / sd
        cdf = ndtr(z)
        fbar = mean * cdf + sd * np.exp(-0.5 * z * z) / SQRT_2PI
        drive = np.asarray(drive, dtype=float)
        b, e = self.coefficient, self.exponent
        alive = fbar > F_FLOOR
        safe = np.where(alive, fbar, 1.0)
        q = (safe / b) ** (1.0 / e)
        g = b * (q + drive) ** e
        # dg/df = ((q + A) / q)^(e - 1), which tends to 0 as f -> 0 (for e < 1)
        dg = np.where(drive > 0, ((q + drive) / q) ** (e - 1.0), 1.0)
        start = b * drive ** e  # growth from f <= 0 (the law's value at f = 0)
        growth = np.where(alive, (g - safe) * cdf + start * (1.0 - cdf), start)
        jac = np.where(alive, 1.0 + (dg - 1.0) * cdf, 1.0)
        return mean + growth, jac


@hookimpl
def missionsim_register_fault_models(register: Any) -> None:
    register("battery", CapacityFade)
