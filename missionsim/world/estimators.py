"""Terrain estimators for the unobserved cells (SPEC 2.3).

``fixed``: the operator's guess (the paper's choice, 0.55).  ``running_average``: the mean terrain
of the cells observed so far.  Neither ever guesses an unobserved cell to be an obstacle: a guess
at or above the obstacle threshold is capped just below it.
"""

from __future__ import annotations

import numpy as np

from missionsim.hookspecs import hookimpl


def below_obstacle(value: float, obstacle: float) -> float:
    """``value``, capped just below the obstacle threshold."""
    return min(value, float(np.nextafter(obstacle, -np.inf)))


class FixedGuess:
    """Every unobserved cell takes one fixed value."""

    name = "fixed"

    def __init__(self, config) -> None:
        self.guess = float(config.guess)

    def estimate(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> float:
        return below_obstacle(self.guess, obstacle)


class RunningAverage:
    """Unobserved cells take the mean of the observed ones (the guess until any is observed)."""

    name = "running_average"

    def __init__(self, config) -> None:
        self.guess = float(config.guess)

    def estimate(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> float:
        if not observed.any():
            return below_obstacle(self.guess, obstacle)
        return below_obstacle(float(terrain[observed].mean()), obstacle)


@hookimpl
def missionsim_register_terrain_estimators(register) -> None:
    register("fixed", FixedGuess)
    register("running_average", RunningAverage)
