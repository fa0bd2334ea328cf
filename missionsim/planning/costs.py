"""Cost functions: edge weights of the cost-to-go field, feasibility, and the cost J
(docs/reference.md §2.4, §2.6)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.hookspecs import Register, hookimpl

numba_cache.install()  # before the first cached kernel: its cache follows its imports

if TYPE_CHECKING:
    from missionsim.config import CostConfig
    from missionsim.health.base import Prediction


@dataclass(frozen=True)
class Scales:
    """Scales that make time, terrain and damage commensurate in the edge weights
    (docs/reference.md §2.6).

    The straight-line lower bounds from the start to the goal: ``time`` = distance / fastest speed,
    ``terrain`` = distance x least terrain, ``damage`` = least proxy damage of driving the distance
    on the least terrain at any speed.  Fixed for a mission.
    """

    time: float
    terrain: float
    damage: float


def minmax(values: np.ndarray) -> np.ndarray:
    """Min-max normalise to [0, 1]; a term equal for all entries becomes 0."""
    lo, hi = float(values.min()), float(values.max())
    span = hi - lo
    if not np.isfinite(span) or span <= 1e-12 * max(1.0, abs(hi)):
        return np.zeros_like(values)
    return (values - lo) / span


@numba.njit(cache=True)
def _span(values):  # pragma: no cover - compiled
    """(lo, span) of :func:`minmax`; span 0 for a term equal for all entries."""
    lo = values[0]
    hi = values[0]
    for v in values:
        lo = min(lo, v)
        hi = max(hi, v)
    span = hi - lo
    if not np.isfinite(span) or span <= 1e-12 * max(1.0, abs(hi)):
        return lo, 0.0
    return lo, span


@numba.njit(cache=True)
def weighted_score(time: np.ndarray, terrain: np.ndarray, prognosis: np.ndarray, w_time: float,
                   w_terrain: float, w_prognosis: float) -> np.ndarray:  # pragma: no cover
    """w_time T^ + w_terrain D^ + w_prognosis P^ with each term min-max normalised, in one pass
    (the same operations, in the same order, as the numpy expression)."""
    t0, ts = _span(time)
    d0, ds = _span(terrain)
    p0, ps = _span(prognosis)
    out = np.empty(time.size)
    for k in range(time.size):
        a = (time[k] - t0) / ts if ts > 0.0 else 0.0
        b = (terrain[k] - d0) / ds if ds > 0.0 else 0.0
        c = (prognosis[k] - p0) / ps if ps > 0.0 else 0.0
        out[k] = w_time * a + w_terrain * b + w_prognosis * c
    return out


class WeightedCost:
    """The paper's weighted sum J = w_time T^ + w_terrain D^ + w_prognosis P^ (eq. 12)."""

    name = "weighted"

    def __init__(self, config: CostConfig) -> None:
        self.w_time = float(config.w_time)
        self.w_terrain = float(config.w_terrain)
        self.w_prognosis = float(config.w_prognosis)

    def edge_weight(self, length: np.ndarray, terrain: np.ndarray, duration: np.ndarray,
                    damage: np.ndarray, scales: Scales) -> np.ndarray:
        """Additive weight of graph edges driven at one speed (docs/reference.md §2.6)."""
        return (self.w_time * duration / scales.time
                + self.w_terrain * terrain * length / scales.terrain
                + self.w_prognosis * damage / scales.damage)

    def feasible(self, prediction: Prediction, critical: float) -> np.ndarray:
        """A plan is feasible when its FVaR at the end of the mission is below the critical
        fault and its predicted RUL is censored at the plan's end (the FVaR never reached the
        critical fault along the plan).  For a fault that only grows the second follows from
        the first; a health indicator that recovers when the load drops (a battery's voltage
        sag) can pass critical mid-plan and end below it (docs/design.md)."""
        return (prediction.fvar < critical) & (prediction.rul_ticks < 0)

    def score(self, time: np.ndarray, terrain: np.ndarray, prognosis: np.ndarray) -> np.ndarray:
        """J of each competing pair, each term min-max normalised over the pairs (compiled: the
        numbers of ``w_time * minmax(time) + w_terrain * minmax(terrain) + ...``)."""
        return weighted_score(np.ascontiguousarray(time, dtype=np.float64),
                              np.ascontiguousarray(terrain, dtype=np.float64),
                              np.ascontiguousarray(prognosis, dtype=np.float64),
                              self.w_time, self.w_terrain, self.w_prognosis)


@hookimpl
def missionsim_register_cost_functions(register: Register) -> None:
    register("weighted", WeightedCost)
