"""Terrain estimators for the unobserved cells (docs/reference.md §2.3).

``fixed``: the operator's guess (the paper's choice, 0.55).  ``running_average``: the mean terrain
of the cells observed so far.  ``expected_rate``: the terrain whose damage rate is the mean damage
rate of the free cells observed so far (damage is convex in terrain, so this lies above their
mean terrain).  ``frequencies``: the Dirichlet posterior of the map's terrain values given the
observed cells (uniform prior), whose point value is the posterior mean terrain of a free cell.
None ever guesses an unobserved cell to be an obstacle: a guess at or above the obstacle threshold
is capped just below it.

Each also says how unsure it is (:meth:`distribution`, the optional member
:class:`~missionsim.health.protocols.TerrainDistributionMember`): the predictive distribution of
one unobserved cell's terrain, a :class:`TerrainDistribution`.  ``fixed`` and ``expected_rate``
are sure of their value (a point mass); ``running_average`` gives the observed cells' empirical
distribution, ``frequencies`` its posterior predictive.  ``prognosis.unseen_terrain =
"sampled"`` draws unseen cells from it (docs/reference.md §2.3).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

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


class TerrainDistribution(NamedTuple):
    """The predictive distribution of one unobserved cell's terrain: ``values`` (K,) with
    ``probabilities`` (K,) summing to 1 (values at or above the obstacle threshold are
    obstacles)."""

    values: np.ndarray
    probabilities: np.ndarray

    @classmethod
    def point(cls, value: float) -> TerrainDistribution:
        """Certainty: all the mass on ``value``."""
        return cls(np.array([float(value)]), np.array([1.0]))

    def free(self, obstacle: float) -> TerrainDistribution:
        """The distribution given that the cell is free (below ``obstacle``); a point mass just
        below the threshold when no free value has mass."""
        keep = (self.values < obstacle) & (self.probabilities > 0)
        if not keep.any():
            return TerrainDistribution.point(below_obstacle(obstacle, obstacle))
        p = self.probabilities[keep]
        return TerrainDistribution(self.values[keep], p / p.sum())

    def mean(self) -> float:
        return float(self.values @ self.probabilities)


class FixedGuess:
    """Every unobserved cell takes one fixed value."""

    name = "fixed"

    def __init__(self, config: EstimatorConfig) -> None:
        self.guess = float(config.guess)

    def estimate(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> float:
        return below_obstacle(self.guess, obstacle)

    def distribution(self, terrain: np.ndarray, observed: np.ndarray,
                     obstacle: float) -> TerrainDistribution:
        """A point mass at the guess: the paper's estimator is sure of it."""
        return TerrainDistribution.point(self.estimate(terrain, observed, obstacle))


class RunningAverage:
    """Unobserved cells take the mean of the observed ones (the guess until any is observed)."""

    name = "running_average"

    def __init__(self, config: EstimatorConfig) -> None:
        self.guess = float(config.guess)

    def estimate(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> float:
        if not observed.any():
            return below_obstacle(self.guess, obstacle)
        return below_obstacle(float(terrain[observed].mean()), obstacle)

    def distribution(self, terrain: np.ndarray, observed: np.ndarray,
                     obstacle: float) -> TerrainDistribution:
        """The empirical distribution of the observed cells (obstacles included, as in the
        mean); a point mass at the guess until any is observed."""
        if not observed.any():
            return TerrainDistribution.point(below_obstacle(self.guess, obstacle))
        values, counts = np.unique(terrain[observed], return_counts=True)
        return TerrainDistribution(values.astype(float), counts / counts.sum())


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

    def distribution(self, terrain: np.ndarray, observed: np.ndarray,
                     obstacle: float) -> TerrainDistribution:
        """A point mass at the certainty equivalent: the estimator replaces the spread of the
        observed terrain by one value of the same mean damage rate."""
        return TerrainDistribution.point(self.estimate(terrain, observed, obstacle))


class FrequencyPosterior:
    """The terrain of an unobserved cell is one of the map's ``terrain_values`` with unknown
    frequencies theta ~ Dirichlet(1, ..., 1) a priori; after observing counts n_k of each
    value, theta | n ~ Dirichlet(1 + n_k), and the predictive probability of value k is
    (1 + n_k) / (K + n).

    Its point value (:meth:`estimate`, the belief of every unobserved cell in the cost-to-go
    field) is the posterior mean terrain of a *free* cell, sum_k te_k P(k | free), since the
    planner never believes an unknown cell to be an obstacle.  An observed value that is not one
    of the terrain values (a map file) counts for the nearest one.  The support is
    ``map.terrain_values``, which the kernel gives it (:meth:`bind_terrain_values`); until then,
    and for a map with no free terrain value, the ``guess``.
    """

    name = "frequencies"

    def __init__(self, config: EstimatorConfig) -> None:
        self.guess = float(config.guess)
        self.support: np.ndarray | None = None

    def bind_terrain_values(self, values: tuple[float, ...]) -> None:
        self.support = np.unique(np.asarray(values, dtype=float))

    def counts(self, terrain: np.ndarray, observed: np.ndarray) -> np.ndarray:
        """How many observed cells hold each support value (the nearest one)."""
        assert self.support is not None
        seen = np.asarray(terrain, dtype=float)[observed]
        if self.support.size == 1:
            return np.array([seen.size])
        edges = 0.5 * (self.support[1:] + self.support[:-1])
        return np.bincount(np.searchsorted(edges, seen), minlength=self.support.size)

    def distribution(self, terrain: np.ndarray, observed: np.ndarray,
                     obstacle: float) -> TerrainDistribution:
        """The posterior predictive (1 + n_k) / (K + n) over the terrain values."""
        if self.support is None:
            return TerrainDistribution.point(below_obstacle(self.guess, obstacle))
        alpha = 1.0 + self.counts(terrain, observed)
        return TerrainDistribution(self.support.copy(), alpha / alpha.sum())

    def estimate(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> float:
        if self.support is None or not (self.support < obstacle).any():
            return below_obstacle(self.guess, obstacle)
        return below_obstacle(self.distribution(terrain, observed, obstacle).free(obstacle).mean(),
                              obstacle)


@hookimpl
def missionsim_register_terrain_estimators(register: Register) -> None:
    register("fixed", FixedGuess)
    register("running_average", RunningAverage)
    register("expected_rate", ExpectedRate)
    register("frequencies", FrequencyPosterior)
