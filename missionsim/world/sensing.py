"""The sensor window and the vehicle's belief about the terrain (SPEC 2.3)."""

from __future__ import annotations

import math

import numpy as np

from missionsim.world.grid import Grid


def window_cells(position: tuple[float, float], sensor_range: float, width: int, height: int
                 ) -> tuple[slice, slice]:
    """Cells whose centre (cx, cy) has |cx - x| <= R and |cy - y| <= R, as (rows, cols) slices."""
    x, y = position
    i0 = max(0, math.ceil(x - sensor_range - 0.5 - 1e-12))
    i1 = min(width - 1, math.floor(x + sensor_range - 0.5 + 1e-12))
    j0 = max(0, math.ceil(y - sensor_range - 0.5 - 1e-12))
    j1 = min(height - 1, math.floor(y + sensor_range - 0.5 + 1e-12))
    return slice(j0, max(j1 + 1, j0)), slice(i0, max(i1 + 1, i0))


class Belief:
    """What the vehicle knows: observed cells keep their true terrain, the rest an estimate."""

    def __init__(self, grid: Grid, estimator) -> None:
        self.grid = grid
        self.estimator = estimator
        self.observed = np.zeros(grid.terrain.shape, dtype=bool)
        self.terrain = np.empty_like(grid.terrain)
        self._refresh()

    def sweep(self, position: tuple[float, float], sensor_range: float) -> int:
        """Observe the window around ``position``; returns how many cells were new."""
        rows, cols = window_cells(position, sensor_range, self.grid.width, self.grid.height)
        before = int(self.observed[rows, cols].sum())
        self.observed[rows, cols] = True
        new = self.observed[rows, cols].size - before
        if new:
            self._refresh()
        return new

    def _refresh(self) -> None:
        guess = self.estimator.estimate(self.grid.terrain, self.observed, self.grid.obstacle)
        self.terrain = np.where(self.observed, self.grid.terrain, guess)

    @property
    def blocked(self) -> np.ndarray:
        """Obstacles on the belief map (observed ones, and any an estimator guesses)."""
        return self.terrain >= self.grid.obstacle

    @property
    def observed_blocked(self) -> np.ndarray:
        """Obstacles judged on observed terrain only."""
        return self.observed & self.grid.blocked
