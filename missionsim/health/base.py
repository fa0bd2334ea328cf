"""Interfaces of the health components: fault models and prognosers.

A *fault model* turns the load history of a health tick into a scalar damage *drive* K, moves the
fault one tick under that drive, and gives the linearisation an EKF needs.  It also brings the
additive *damage proxy* that the cost-to-go field sums along graph edges (SPEC 2.6).

A *prognoser* estimates the fault online (one measurement per tick) and predicts, for a batch of
candidate plans at once, the fault at the end of each plan: its mean, variance, FVaR_alpha, and the
tick at which the alpha-quantile first reaches the critical fault (the RUL).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np
from scipy.special import ndtri


class FaultModel(Protocol):
    """What the engine asks of a fault model; arrays broadcast elementwise."""

    name: str
    process_var: float
    critical: float
    initial_mean: float
    initial_var: float

    def drive(self, load: np.ndarray, duration: np.ndarray) -> np.ndarray:
        """Damage drive of applying ``load`` for ``duration`` seconds; additive over pieces."""

    def proxy(self, load: np.ndarray, duration: np.ndarray) -> np.ndarray:
        """Additive damage proxy of a piece for the cost-to-go edge weights (SPEC 2.6)."""

    def mean_step(self, fault: np.ndarray, drive: np.ndarray) -> np.ndarray:
        """Noise-free transition of one tick under ``drive``."""

    def truth_step(self, fault: np.ndarray, drive: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Ground-truth transition of one tick: ``mean_step`` plus N(0, ``process_var``) noise.

        Prognosers rely on this form (the particle prognoser draws the noise itself, shared by
        all candidate plans)."""

    def linearize(self, mean: np.ndarray, var: np.ndarray, drive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """EKF prediction of one tick: the predicted mean and the (guarded) Jacobian dF/df."""


# Optional members of a fault model, used when present:
#   params: dict[str, missionsim.config.Param]   its own scenario keys in [fault]
#   ekf_predict(mean0, var0, drives, n_ticks, z_alpha) -> (mean, var, rul)    compiled EKF
#   linearize_tick(mean, var, drive) -> (float, float)   linearize of one scalar state (ticks)
#   particle_predict(particles, drives, n_ticks, noise, critical) -> (f_end, first_pass)
#       compiled particle prediction along every plan; noise[t] is the process noise of tick t of
#       every particle, shared by all plans; same numbers as particle_predict_reference


class FaultModelBase:
    """The settings of the ``[fault]`` section every fault model shares; models may extend it.

    Subclasses call ``super().__init__(config)`` and add their own parameters.
    """

    def __init__(self, config) -> None:
        self.process_var = float(config.process_var)
        self.critical = float(config.critical)
        self.initial_mean = float(config.initial_mean)
        self.initial_var = float(config.initial_var)


def power_load_drive(rate: float, load, reference_load: float, exponent: float, duration):
    """rate * (L / L_ref)^m * dt: a stress-weighted time, additive over pieces."""
    load = np.asarray(load, dtype=float)
    return rate * (load / reference_load) ** exponent * np.asarray(duration, dtype=float)


@dataclass(frozen=True)
class Prediction:
    """Prognosis of a batch of plans at the end of each plan.

    ``mean``, ``var`` and ``fvar`` (the alpha-quantile, alpha = ``prognosis.risk``) of the fault at
    the end of each plan.  ``rul_ticks[k]`` is the number of ticks from the current tick boundary
    until the predicted alpha-quantile of plan k first reaches the critical fault; -1 when it never
    does within the plan (censored at the plan's horizon).

    Optional extras (None when a prognoser does not provide them; risk-averse cost functions say
    which they need):

    - ``cvar``: CVaR_alpha of the end-of-plan fault, the mean of its worst (1 - alpha) tail;
    - ``exceed``: P(fault at the end of the plan >= critical);
    - ``censored_fraction``: the mass of the RUL distribution censored at the plan's horizon
      (particles that never reach the critical fault within the plan; for a Gaussian prognoser
      P(fault at the end < critical));
    - ``rul_samples``: (n, particles) first tick at which each particle reaches the critical
      fault, -1 when it does not within the plan (censored, not dropped).
    """

    mean: np.ndarray
    var: np.ndarray
    fvar: np.ndarray
    rul_ticks: np.ndarray
    cvar: np.ndarray | None = None
    exceed: np.ndarray | None = None
    censored_fraction: np.ndarray | None = None
    rul_samples: np.ndarray | None = None

    @property
    def censored(self) -> np.ndarray:
        return self.rul_ticks < 0


def gaussian_extras(mean: np.ndarray, var: np.ndarray, risk: float, critical: float) -> dict:
    """``cvar``, ``exceed`` and ``censored_fraction`` of Gaussian end-of-plan faults N(mean, var).

    CVaR_a = mu + sigma phi(z_a) / (1 - a); P(f >= critical) = 1 - Phi((critical - mu) / sigma).
    """
    z = float(ndtri(risk))
    tail = math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi) / (1.0 - risk)
    mean = np.asarray(mean, dtype=np.float64)
    var = np.asarray(var, dtype=np.float64)
    if mean.shape != var.shape or mean.ndim != 1:
        mean, var = np.broadcast_arrays(mean, var)
    shape = mean.shape
    cvar, below = _gaussian_tails(np.ascontiguousarray(mean).reshape(-1),
                                  np.ascontiguousarray(var).reshape(-1), tail, float(critical))
    cvar, below = cvar.reshape(shape), below.reshape(shape)
    return {"cvar": cvar, "exceed": 1.0 - below, "censored_fraction": below}


@numba.njit(cache=True)
def _gaussian_tails(mean, var, tail, critical):  # pragma: no cover - compiled
    """mu + sigma * tail and Phi((critical - mu) / sigma) (a step at sigma = 0), elementwise."""
    cvar = np.empty(mean.size)
    below = np.empty(mean.size)
    for k in range(mean.size):
        sd = math.sqrt(max(var[k], 0.0))
        cvar[k] = mean[k] + sd * tail
        if sd > 0.0:
            below[k] = 0.5 * math.erfc(-((critical - mean[k]) / sd) / math.sqrt(2.0))
        else:
            below[k] = 1.0 if mean[k] < critical else 0.0
    return cvar, below


class Prognoser(Protocol):
    """What the engine asks of a prognoser.

    A prognoser that draws random numbers (a particle filter) may also implement
    ``seed(rng: numpy.random.Generator)``; the kernel calls it once, before the first update, with
    a generator spawned from the mission's noise seed, so that a mission is reproducible.
    """

    name: str

    @property
    def mean(self) -> float:
        """Current estimate of the fault (after the last update)."""

    @property
    def var(self) -> float:
        """Variance of the current estimate."""

    def predict_tick(self, drive: float) -> None:
        """Propagate the estimate over one health tick under the measured load drive."""

    def update(self, measurement: float) -> None:
        """Correct the estimate with one health measurement."""

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        """Predict every plan: ``drives[k, t]`` is plan k's drive in future tick t (t < n_ticks[k])."""
