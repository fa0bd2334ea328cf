"""A Forman-type crack-growth fault model with a fracture threshold (``fault.model = "forman"``).

    f[k+1] = max(0, min(f + K f+^p2 / (1 - f+ / f_c), f_c) + w),   f+ = max(f, 0),   K = p1 sum L^p3 dt

The Paris law divided by the distance to fracture: growth turns unstable as f nears f_c
(``fracture``).  A crack length is held at its physical floor 0 (``fault.bounded = false``: the
literal equation, which lets it go negative).  The damage proxy is the drive K, exact and additive for the noise-free law (see
README.md).
"""

from __future__ import annotations

import math

import numpy as np

from missionsim.health.base import hold, model_floor, ndtr  # scipy's, imported on use
from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values

__version__ = "0.1.0"

F_FLOOR = 1e-9
SD_FLOOR = 1e-12
#: The amplification 1 / (1 - f / f_c) is evaluated no closer to f_c than this fraction of it.
EDGE = 1e-6


class FormanLaw:
    """Forman-type crack growth: the Paris rate divided by (1 - f / fracture)."""

    name = "forman"
    #: the built-in [fault] keys it uses (the Paris coefficients): [truth] may set them
    own_keys = ("p1", "p2", "p3")
    params = {
        "fracture": Param(1000.0, "fracture threshold f_c; fault.critical must be below it",
                          gt=0.0),
    }

    def __init__(self, config) -> None:
        self.p1 = float(config.p1)
        self.p2 = float(config.p2)
        self.p3 = float(config.p3)
        self.fracture = float(param_values(config, self.params)["fracture"])
        self.process_var = float(config.process_var)
        self.critical = float(config.critical)
        self.initial_mean = float(config.initial_mean)
        self.initial_var = float(config.initial_var)
        self.floor = model_floor(0.0, config)

    @staticmethod
    def check_config(config):
        """The critical fault must come before fracture (a cross-key rule of ``[fault]``)."""
        fracture = float(param_values(config, FormanLaw.params)["fracture"])
        if not config.critical < fracture:
            return ("fracture", f"must exceed fault.critical = {config.critical:g}, "
                                f"got {fracture:g}")
        return None

    def drive(self, load, duration):
        return self.p1 * np.asarray(load, dtype=float) ** self.p3 * np.asarray(duration, dtype=float)

    proxy = drive  # u(f) grows by exactly K along a noise-free path

    def _rate(self, f):
        """f^p2 / (1 - f / f_c) for 0 <= f < f_c, and its derivative."""
        fc = self.fracture
        f = np.minimum(f, fc * (1.0 - EDGE))
        gap = 1.0 - f / fc
        rate = f ** self.p2 / gap
        with np.errstate(divide="ignore"):
            d = np.where(f > 0, self.p2 * f ** (self.p2 - 1.0) / gap, 0.0) + f ** self.p2 / (fc * gap * gap)
        return rate, d

    def mean_step(self, fault, drive):
        f = np.asarray(fault, dtype=float)
        pos = np.maximum(f, 0.0)
        rate, _ = self._rate(pos)
        grown = np.minimum(f + drive * rate, self.fracture)
        return np.where(f >= self.fracture, f, grown)

    def truth_step(self, fault, drive, rng):
        noise = rng.normal(0.0, math.sqrt(self.process_var), size=np.shape(fault))
        return hold(self.mean_step(fault, drive) + noise, self.floor)

    def linearize(self, mean, var, drive):
        """EKF step at the expected positive part fbar of the Gaussian (as the Paris law does)."""
        mean = np.asarray(mean, dtype=float)
        sd = np.sqrt(np.maximum(var, SD_FLOOR ** 2))
        z = mean / sd
        cdf = ndtr(z)
        fbar = mean * cdf + sd * np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
        alive = fbar > F_FLOOR
        safe = np.where(alive, fbar, 1.0)
        rate, d = self._rate(safe)
        grown = np.where(alive, np.minimum(mean + drive * rate, self.fracture), mean)
        capped = alive & (mean + drive * rate >= self.fracture)
        jac = np.where(alive & ~capped, 1.0 + drive * d * cdf, np.where(capped, 0.0, 1.0))
        return grown, jac


@hookimpl
def missionsim_register_fault_models(register) -> None:
    register("forman", FormanLaw)
