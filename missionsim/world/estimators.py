"""Terrain estimators for the unobserved cells (docs/reference.md §2.3).

``fixed``: the operator's guess (the paper's choice, 0.55).  ``running_average``: the mean terrain
of the cells observed so far.  ``expected_rate``: the terrain whose damage rate is the mean damage
rate of the free cells observed so far (damage is convex in terrain, so this lies above their
mean terrain).  None ever guesses an unobserved cell to be an obstacle: a guess at or above the
obstacle threshold is capped just below it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values
from missionsim.world.geometry import load

if TYPE_CHECKING:  # pragma: no cover
    from missionsim.hookspecs import Register
    from missionsim.sections import EstimatorConfig


def below_obstacle(value: float, obstacle: float) -> float:
    """``value``, capped just below the obstacle threshold."""
    return min(value, float(np.nextafter(obstacle, -np.inf)))


class FixedGuess:
    """Every unobserved cell takes one fixed value."""

    name = "fixed"

    def __init__(self, config: EstimatorConfig) -> None:
        self.guess = float(config.guess)

    def estimate(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> float:
        return below_obstacle(self.guess, obstacle)


class RunningAverage:
    """Unobserved cells take the mean of the observed ones (the guess until any is observed)."""

    name = "running_average"

    def __init__(self, config: EstimatorConfig) -> None:
        self.guess = float(config.guess)

    def estimate(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> float:
        if not observed.any():
            return below_obstacle(self.guess, obstacle)
        return below_obstacle(float(terrain[observed].mean()), obstacle)


class ExpectedRate:
    """Unobserved cells take the certainty equivalent of the observed free terrain for the
    damage: te* with L(te*, v)^m = mean over the observed free cells of L(te, v)^m, L the load
    of docs/reference.md §2.2 (the guess until a free cell is observed).

    The damage drive of the Paris law per unit length at speed v is p1 L^p3 / v, so with
    m = p3 and v the speed the prognosis planner drives at, the belief gives each unknown cell
    the *expected* damage rate of a cell drawn from what has been seen, where a mean terrain
    would under-state it (Jensen).  Its own keys: ``exponent`` m (default 3, the paper's p3) and
    ``speed`` v (default 0.2, the paper's slowest).  Study (d) of docs/results.md measured it:
    no better than the fixed 0.55 guess within the 95% intervals.
    """

    name = "expected_rate"
    params = {
        "exponent": Param(3.0, "load exponent m of the damage whose mean rate is matched "
                          "(the Paris law's p3)", gt=0.0),
        "speed": Param(0.2, "speed at which the damage rates are matched", gt=0.0),
    }

    def __init__(self, config: EstimatorConfig) -> None:
        own = param_values(config, self.params)
        self.exponent = float(own["exponent"])
        self.speed = float(own["speed"])
        self.guess = float(config.guess)

    def estimate(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> float:
        free = terrain[observed & (terrain < obstacle)]
        if free.size == 0:
            return below_obstacle(self.guess, obstacle)
        lo, hi = float(free.min()), float(free.max())
        if hi - lo <= 1e-12 * max(1.0, hi):
            return below_obstacle(lo, obstacle)
        from scipy import optimize  # on use: registering the plugin does not need scipy.optimize

        m, v = self.exponent, self.speed
        target = float(np.mean(load(free, v) ** m))
        te = optimize.brentq(lambda t: float(load(t, v)) ** m - target, lo, hi, xtol=1e-12)
        return below_obstacle(float(te), obstacle)


@hookimpl
def missionsim_register_terrain_estimators(register: Register) -> None:
    register("fixed", FixedGuess)
    register("running_average", RunningAverage)
    register("expected_rate", ExpectedRate)
