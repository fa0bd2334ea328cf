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
        self._guess = self._estimate()
        self.terrain = np.where(self.observed, grid.terrain, self._guess)
        #: flat indices of the cells whose belief the last sweep changed
        self.changed = np.zeros(0, dtype=np.int64)

    def sweep(self, position: tuple[float, float], sensor_range: float) -> int:
        """Observe the window around ``position``; returns how many cells were new.

        Afterwards :attr:`changed` lists the cells whose believed terrain changed: the new cells
        alone while the estimate of the unknown cells stays the same, else every cell whose
        value moved."""
        rows, cols = window_cells(position, sensor_range, self.grid.width, self.grid.height)
        fresh = ~self.observed[rows, cols]
        if not fresh.any():
            self.changed = np.zeros(0, dtype=np.int64)
            return 0
        self.observed[rows, cols] = True
        guess = self._estimate()
        if np.ndim(guess) == 0 and np.ndim(self._guess) == 0 and guess == self._guess:
            jj, ii = np.nonzero(fresh)
            jj, ii = jj + rows.start, ii + cols.start
            flat = jj * self.grid.width + ii
            values = self.grid.terrain[jj, ii]
            moved = values != self.terrain[jj, ii]
            self.terrain[jj, ii] = values
            self.changed = flat[moved]
        else:
            terrain = np.where(self.observed, self.grid.terrain, guess)
            self.changed = np.flatnonzero(terrain != self.terrain)
            self.terrain = terrain
        self._guess = guess
        return int(fresh.sum())

    def _estimate(self):
        return self.estimator.estimate(self.grid.terrain, self.observed, self.grid.obstacle)

    @property
    def blocked(self) -> np.ndarray:
        """Obstacles on the belief map (observed ones, and any an estimator guesses)."""
        return self.terrain >= self.grid.obstacle

    def observed_obstacle(self, cells: np.ndarray) -> np.ndarray:
        """Whether each flat cell index is an observed obstacle (without a full-map array)."""
        return self.observed.ravel()[cells] & self.grid.blocked.ravel()[cells]
