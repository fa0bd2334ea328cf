"""Cell rates: the weight and drive per unit length of driving on each cell, at each speed.

:class:`CellRates` evaluates them for terrain values; :class:`RateTable` keeps them for every
cell of the belief across replans, recomputing only the cells whose belief changed and serving
repeated terrain values from a memo (:func:`scatter_memoised`, compiled).  The kernels read the
table's arrays, :class:`CellArrays`, which it updates in place.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.world.geometry import load

numba_cache.install()  # before the first cached kernel: its cache follows its imports

if TYPE_CHECKING:
    from missionsim.planning.costs import Scales

#: Edge weights are floored here: scipy's sparse graphs cannot hold an edge of weight zero.
MIN_WEIGHT = 1e-300
#: Rates are memoised per terrain value for batches of at most this many cells, up to this many
#: distinct values (a raster of continuous terrain skips the memo).
RATE_MEMO_BATCH = 512
RATE_MEMO_SIZE = 4096
#: A larger batch has its rates computed once per distinct value when it holds at most this many
RATE_FEW_VALUES = 64


class CellRates:
    """Weight and drive per unit length of driving on a terrain value, at each speed.

    An edge of length l on terrain te weighs l * rate(te) and applies the drive
    l * drive_rate(te): time, terrain cost and damage are all proportional to length at a fixed
    speed.  Evaluated elementwise, so a cell's rates are the same numbers whichever array it is
    computed in.
    """

    def __init__(self, speeds: np.ndarray, cost_fn: Any, fault_model: Any, scales: Scales) -> None:
        self.speeds = np.asarray(speeds, dtype=float)
        self.cost_fn = cost_fn
        self.fault_model = fault_model
        self.scales = scales

    def rates(self, terrain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rate, drive_rate), each (S, n), for a flat array of n terrain values."""
        te = np.asarray(terrain, dtype=float)[None, :]
        v = self.speeds[:, None]
        duration = 1.0 / v
        loads = load(te, v)
        drive = self.fault_model.drive(loads, duration)
        damage = self.fault_model.proxy(loads, duration)
        rate = self.cost_fn.edge_weight(1.0, te, duration, damage, self.scales)
        rate = np.maximum(np.broadcast_to(rate, (v.size, te.size)), MIN_WEIGHT)
        return np.ascontiguousarray(rate), np.ascontiguousarray(np.broadcast_to(drive, rate.shape))


class CellArrays(NamedTuple):
    """The belief's cells as the kernels read them: ``terrain`` (W*H,) and, per speed, the
    weight ``rate`` and the ``drive_rate`` (S, W*H), per unit length."""

    terrain: np.ndarray
    rate: np.ndarray
    drive_rate: np.ndarray


class RateTable:
    """The rates of every cell of the belief, kept across replans (arrays updated in place)."""

    def __init__(self, rates: CellRates, n_cells: int) -> None:
        self.rates = rates
        n_sets = rates.speeds.size
        #: the terrain the rates were computed for (NaN: not yet), and the rates
        self.cells = CellArrays(terrain=np.full(n_cells, np.nan),
                                rate=np.zeros((n_sets, n_cells)),
                                drive_rate=np.zeros((n_sets, n_cells)))
        self._fresh = True
        # the memo of rates by terrain value: sorted values, and their rates column by column
        self._memo_values = np.zeros(0)
        self._memo_rates = (np.zeros((n_sets, 0)), np.zeros((n_sets, 0)))

    def refresh(self, terrain: np.ndarray, changed: np.ndarray | None) -> np.ndarray:
        """Recompute the rates of the cells whose belief changed (``changed``; found by comparing
        the whole map when None, and at the first call); returns those cells."""
        te = terrain.ravel()
        known = self.cells.terrain
        if changed is None or self._fresh:
            changed = np.flatnonzero(te != known)  # every cell the first time (NaN)
            self._fresh = False
        if changed.size:
            values = te[changed]
            if not self._scatter_memoised(values, changed):
                rate, drive_rate = self._rates_by_value(values)
                cols = slice(None) if changed.size == te.size else changed  # (sorted, distinct)
                self.cells.rate[:, cols] = rate
                self.cells.drive_rate[:, cols] = drive_rate
            known[changed] = values
        return changed

    def _rates_by_value(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`CellRates.rates` of ``values``, computed once per distinct value when a large
        batch holds at most RATE_FEW_VALUES of them (a whole map of a few terrain classes, at
        the first replan; the same numbers: the rates are evaluated elementwise)."""
        if values.size > RATE_MEMO_BATCH:
            distinct, inverse = few_values(values, RATE_FEW_VALUES)
            if distinct.size:
                rate, drive_rate = self.rates.rates(distinct)
                return rate[:, inverse], drive_rate[:, inverse]
        return self.rates.rates(values)

    def _scatter_memoised(self, values: np.ndarray, cells: np.ndarray) -> bool:
        """Write the rates of ``cells`` (terrain ``values``) from the memo of rates by terrain
        value (a cell's rates depend on its terrain alone, and a map holds few distinct values),
        adding the values it lacks; False (nothing written) for a batch too large for the memo,
        or once the map has shown too many distinct values."""
        if values.size > RATE_MEMO_BATCH or self._memo_values.size > RATE_MEMO_SIZE:
            return False
        rate_out, drive_out = self.cells.rate, self.cells.drive_rate
        known, known_rate, known_drive = self._memo_values, *self._memo_rates
        if not scatter_memoised(rate_out, drive_out, known, known_rate, known_drive, values,
                                cells):
            new = np.setdiff1d(values, known)  # sorted, distinct
            rate, drive_rate = self.rates.rates(new)
            merged = np.concatenate([known, new])
            order = np.argsort(merged, kind="stable")
            self._memo_values = merged[order]
            self._memo_rates = (np.ascontiguousarray(np.concatenate([known_rate, rate], 1)[:, order]),
                                np.ascontiguousarray(np.concatenate([known_drive, drive_rate], 1)[:, order]))
            if not scatter_memoised(rate_out, drive_out, self._memo_values, *self._memo_rates,
                                    values, cells):
                return False  # values the memo cannot hold (NaN)
        return True


@numba.njit(cache=True)
def scatter_memoised(rate: np.ndarray, drive_rate: np.ndarray, known: np.ndarray,
                     known_rate: np.ndarray, known_drive: np.ndarray, values: np.ndarray,
                     cells: np.ndarray) -> bool:  # pragma: no cover - compiled
    """rate[:, cells[k]] = known_rate[:, j] (and the drive rates) where known[j] == values[k],
    ``known`` sorted.  False, writing nothing, when some value is not known."""
    cols = np.empty(values.size, dtype=np.int64)
    for k in range(values.size):
        x = values[k]
        j, hi = 0, known.size  # the first known >= x (np.searchsorted's left side, by hand:
        while j < hi:  # its compiled overload costs a second of compiling a first run)
            mid = (j + hi) // 2
            if known[mid] < x:
                j = mid + 1
            else:
                hi = mid
        if j >= known.size or known[j] != x:
            return False
        cols[k] = j
    for s in range(rate.shape[0]):
        for k in range(cells.size):
            rate[s, cells[k]] = known_rate[s, cols[k]]
            drive_rate[s, cells[k]] = known_drive[s, cols[k]]
    return True


@numba.njit(cache=True)
def few_values(values: np.ndarray, limit: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """The distinct values of ``values`` in order of appearance and each value's index among
    them, or two empty arrays when there are more than ``limit`` of them (or a NaN)."""
    found = np.empty(limit)
    inverse = np.empty(values.size, dtype=np.int64)
    k = 0
    last = -1
    for i in range(values.size):
        v = values[i]
        if last >= 0 and found[last] == v:  # runs of one value are common
            inverse[i] = last
            continue
        j = 0
        while j < k and found[j] != v:
            j += 1
        if j == k:
            if k == limit or v != v:
                return np.empty(0), np.empty(0, dtype=np.int64)
            found[k] = v
            k += 1
        inverse[i] = j
        last = j
    return found[:k].copy(), inverse
