"""Interfaces of the health components: fault models and prognosers.

A *fault model* turns the load history of a health tick into a scalar damage *drive* K, moves the
fault one tick under that drive, and gives the linearisation an EKF needs.  It also brings the
additive *damage proxy* that the cost-to-go field sums along graph edges (SPEC 2.6).

A *prognoser* estimates the fault online (one measurement per tick) and predicts, for a batch of
candidate plans at once, the fault at the end of each plan: its mean, variance, FVaR_alpha, and the
tick at which the alpha-quantile first reaches the critical fault (the RUL).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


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
        """Ground-truth transition of one tick: ``mean_step`` plus process noise."""

    def linearize(self, mean: np.ndarray, var: np.ndarray, drive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """EKF prediction of one tick: the predicted mean and the (guarded) Jacobian dF/df."""


@dataclass(frozen=True)
class Prediction:
    """Prognosis of a batch of plans at the end of each plan.

    ``rul_ticks[k]`` is the number of ticks from the current tick boundary until the predicted
    alpha-quantile of plan k first reaches the critical fault; -1 when it never does within the
    plan (censored at the plan's horizon).
    """

    mean: np.ndarray
    var: np.ndarray
    fvar: np.ndarray
    rul_ticks: np.ndarray

    @property
    def censored(self) -> np.ndarray:
        return self.rul_ticks < 0


class Prognoser(Protocol):
    """What the engine asks of a prognoser."""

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
