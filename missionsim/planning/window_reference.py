"""The plain numpy candidate window (``field="reference"``): the oracle the compiled
:mod:`missionsim.planning.window` is tested against (tests/test_compiled_vs_reference.py,
tests/test_strategies_agree.py).  Same layouts, same numbers to rounding, many times slower."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from missionsim.planning.profiles import FirstPieces
from missionsim.planning.rates import CellArrays, CellRates
from missionsim.world.geometry import Traversal, load, traverse_reference


def candidates(s: tuple[float, float], sensor_range: float, width: int, height: int,
               observed_obstacle: Callable[[np.ndarray], np.ndarray]
               ) -> tuple[np.ndarray, Traversal | None]:
    """:func:`missionsim.planning.window.window_candidates` with numpy segment traversal;
    ``observed_obstacle(cells)`` tells the observed obstacle cells."""
    x, y, r = s[0], s[1], sensor_range
    xs = np.arange(max(0, math.ceil(x - r - 1e-12)), min(width, math.floor(x + r + 1e-12)) + 1)
    ys = np.arange(max(0, math.ceil(y - r - 1e-12)), min(height, math.floor(y + r + 1e-12)) + 1)
    gx, gy = np.meshgrid(xs, ys)  # row-major in y: sorted by node index y * (W + 1) + x
    nodes = np.stack([gx.ravel(), gy.ravel()], axis=1).astype(float)
    nodes = nodes[(nodes[:, 0] != x) | (nodes[:, 1] != y)]
    if nodes.size == 0:
        return nodes, None
    tr = traverse_reference(np.asarray(s, dtype=float), nodes, width, height)
    ok = ~tr.enters_obstacle(observed_obstacle)
    tr = type(tr)(length=tr.length[ok], cell_a=tr.cell_a[ok], cell_b=tr.cell_b[ok])
    return nodes[ok], tr


def first_pieces(tr: Traversal, terrain: np.ndarray, speeds: np.ndarray, fault_model: Any,
                 rates: CellRates) -> FirstPieces:
    """Lengths, terrains and per-speed drives (S, n, m) of the pieces of the segments s -> s',
    from the fault model's ``drive``, and the segments' weights (S, n) from the cost function's
    rates of their terrain."""
    first_len = tr.length
    first_te = np.where(first_len > 0, tr.terrain(terrain.ravel()), 0.0)
    v = speeds[:, None, None]
    first_drive = np.where(first_len > 0, fault_model.drive(load(first_te, v), first_len / v), 0.0)
    rate, _ = rates.rates(first_te.ravel())
    weight = (rate.reshape(speeds.size, *first_te.shape) * first_len).sum(axis=2)
    return FirstPieces(first_len, first_te, np.ascontiguousarray(first_drive), weight)


class ReferenceWindow:
    """The plain candidates, first pieces and cell rates (computed afresh at every replan) of a
    planner: the interface of :class:`missionsim.planning.window.CompiledWindow`."""

    def __init__(self, width: int, height: int, sensor_range: float) -> None:
        self.width, self.height, self.sensor_range = width, height, sensor_range
        self.rates: CellRates | None = None

    def prepare(self, rates: CellRates) -> None:
        """Fix the mission's rates (at the first replan)."""
        self.rates = rates

    def candidates(self, s: tuple[float, float], belief: Any
                   ) -> tuple[np.ndarray, Traversal | None]:
        """:func:`candidates` of the belief's observed obstacles."""
        return candidates(s, self.sensor_range, self.width, self.height, belief.observed_obstacle)

    def cells(self, terrain: np.ndarray, changed: np.ndarray | None
              ) -> tuple[CellArrays, np.ndarray | None]:
        """The cells' terrain and their rates, computed for the whole map."""
        assert self.rates is not None, "prepare() comes first"
        te = terrain.ravel()
        rate, drive_rate = self.rates.rates(te)
        return CellArrays(te, rate, drive_rate), None

    def first_pieces(self, tr: Traversal, terrain: np.ndarray, cells: CellArrays) -> FirstPieces:
        """:func:`first_pieces` of the traversals ``tr``."""
        assert self.rates is not None, "prepare() comes first"
        return first_pieces(tr, terrain, self.rates.speeds, self.rates.fault_model, self.rates)
