"""The sensor window and the vehicle's belief about the terrain (docs/reference.md §2.3)."""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.world.grid import Grid

numba_cache.install()  # before the first cached kernel: its cache follows its imports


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

    def __init__(self, grid: Grid, estimator: Any) -> None:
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
        fresh = _observe(self.observed, rows.start, rows.stop, cols.start, cols.stop)
        if fresh.size == 0:
            self.changed = fresh
            return 0
        guess = self._estimate()
        if _scalar(guess) and _scalar(self._guess) and guess == self._guess:
            belief = self.terrain.reshape(-1)
            values = self.grid.terrain.reshape(-1)[fresh]
            moved = values != belief[fresh]
            belief[fresh] = values
            self.changed = fresh[moved]
        else:
            terrain = np.where(self.observed, self.grid.terrain, guess)
            self.changed = np.flatnonzero(terrain != self.terrain)
            self.terrain = terrain
        self._guess = guess
        return int(fresh.size)

    def _estimate(self):
        return self.estimator.estimate(self.grid.terrain, self.observed, self.grid.obstacle)

    @property
    def blocked(self) -> np.ndarray:
        """Obstacles on the belief map (observed ones, and any an estimator guesses)."""
        return self.terrain >= self.grid.obstacle

    def observed_obstacle(self, cells: np.ndarray) -> np.ndarray:
        """Whether each flat cell index is an observed obstacle (without a full-map array)."""
        return self.observed.ravel()[cells] & self.grid.blocked.ravel()[cells]


def _scalar(value: Any) -> bool:
    """Whether an estimate is one value for every unknown cell (np.ndim 0, a float quickly)."""
    return isinstance(value, float) or np.ndim(value) == 0


@numba.njit(cache=True)
def _observe(observed, j0, j1, i0, i1):  # pragma: no cover - compiled
    """Mark the cells [j0, j1) x [i0, i1) observed; the flat indices of those that were not,
    in row-major order."""
    width = observed.shape[1]
    fresh = np.empty(max(j1 - j0, 0) * max(i1 - i0, 0), dtype=np.int64)
    n = 0
    for j in range(j0, j1):
        for i in range(i0, i1):
            if not observed[j, i]:
                observed[j, i] = True
                fresh[n] = j * width + i
                n += 1
    return fresh[:n].copy()
