"""Cost functions: edge weights of the cost-to-go field, feasibility, and the cost J (SPEC 2.4, 2.6)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from missionsim.hookspecs import hookimpl


@dataclass(frozen=True)
class Scales:
    """Scales that make time, terrain and damage commensurate in the edge weights (SPEC 2.6).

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


class WeightedCost:
    """The paper's weighted sum J = w_time T^ + w_terrain D^ + w_prognosis P^ (eq. 12)."""

    name = "weighted"

    def __init__(self, config) -> None:
        self.w_time = float(config.w_time)
        self.w_terrain = float(config.w_terrain)
        self.w_prognosis = float(config.w_prognosis)

    def edge_weight(self, length: np.ndarray, terrain: np.ndarray, duration: np.ndarray,
                    damage: np.ndarray, scales: Scales) -> np.ndarray:
        """Additive weight of graph edges driven at one speed (SPEC 2.6)."""
        return (self.w_time * duration / scales.time
                + self.w_terrain * terrain * length / scales.terrain
                + self.w_prognosis * damage / scales.damage)

    def feasible(self, prediction, critical: float) -> np.ndarray:
        """A plan is feasible when its FVaR at the end of the mission is below the critical fault."""
        return prediction.fvar < critical

    def score(self, time: np.ndarray, terrain: np.ndarray, prognosis: np.ndarray) -> np.ndarray:
        """J of each competing pair, each term min-max normalised over the pairs."""
        return (self.w_time * minmax(time) + self.w_terrain * minmax(terrain)
                + self.w_prognosis * minmax(prognosis))


@hookimpl
def missionsim_register_cost_functions(register) -> None:
    register("weighted", WeightedCost)
