"""The candidate window of one planner step (compiled): the candidates s' (docs/reference.md
§2.4 step 2) and the pieces of their first segments s -> s', with the cell rates they read.

:class:`CompiledWindow` is the planner's compiled pipeline; the plain numpy one is
:class:`missionsim.planning.window_reference.ReferenceWindow` (``field="reference"``), and
tests compare the two.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.planning.profiles import FirstPieces
from missionsim.planning.rates import CellArrays, CellRates, RateTable
from missionsim.world.geometry import MIN_PIECE, ON_LINE, Traversal, traverse_kernel

numba_cache.install()  # before the first cached kernel: its cache follows its imports

#: Window bounds within this of an integer count as that integer.
EDGE_EPS = 1e-12


def window_candidates(s: tuple[float, float], sensor_range: float, width: int, height: int,
                      observed: np.ndarray, blocked: np.ndarray) -> tuple[np.ndarray, Traversal]:
    """Window nodes that s reaches by one straight segment entering no observed obstacle.

    ``observed`` and ``blocked`` are flat bool arrays over the cells (seen; terrain at or above
    the obstacle threshold).  Returns the nodes (n, 2) sorted by node index and the traversals
    of the segments s -> node.
    """
    nodes, length, cell_a, cell_b = _window_kernel(float(s[0]), float(s[1]), float(sensor_range),
                                                   width, height, observed, blocked,
                                                   MIN_PIECE, ON_LINE)
    return nodes, Traversal(length=length, cell_a=cell_a, cell_b=cell_b)


@numba.njit(cache=True)
def _window_kernel(x, y, r, width, height, observed, blocked, min_piece, on_line):  # pragma: no cover
    x0 = max(0, math.ceil(x - r - EDGE_EPS))
    x1 = min(width, math.floor(x + r + EDGE_EPS))
    y0 = max(0, math.ceil(y - r - EDGE_EPS))
    y1 = min(height, math.floor(y + r + EDGE_EPS))
    count = max(0, x1 - x0 + 1) * max(0, y1 - y0 + 1)
    p1 = np.empty((count, 2))
    n = 0
    for j in range(y0, y1 + 1):  # row-major in y: ascending node index
        for i in range(x0, x1 + 1):
            if i == x and j == y:
                continue
            p1[n, 0] = i
            p1[n, 1] = j
            n += 1
    p1 = p1[:n]
    p0 = np.empty((n, 2))
    p0[:, 0] = x
    p0[:, 1] = y
    length, cell_a, cell_b = traverse_kernel(p0, p1, width, height, min_piece, on_line)
    keep = np.zeros(n, dtype=np.bool_)
    kept = 0
    m = length.shape[1]
    for k in range(n):
        bad = False
        for q in range(m):
            if length[k, q] <= 0.0:
                continue
            a = cell_a[k, q]
            b = cell_b[k, q]
            in_a = observed[a] and blocked[a]
            if b < 0:
                bad = bad or in_a
            else:
                bad = bad or (in_a and observed[b] and blocked[b])
        if not bad:
            keep[k] = True
            kept += 1
    nodes = np.empty((kept, 2))
    out_len = np.empty((kept, m))
    out_a = np.empty((kept, m), dtype=np.int64)
    out_b = np.empty((kept, m), dtype=np.int64)
    r = 0
    for k in range(n):
        if keep[k]:
            nodes[r, 0] = p1[k, 0]
            nodes[r, 1] = p1[k, 1]
            for q in range(m):
                out_len[r, q] = length[k, q]
                out_a[r, q] = cell_a[k, q]
                out_b[r, q] = cell_b[k, q]
            r += 1
    return nodes, out_len, out_a, out_b


@numba.njit(cache=True)
def first_pieces(length: np.ndarray, cell_a: np.ndarray, cell_b: np.ndarray,
                 terrain: np.ndarray, drive_rate: np.ndarray, rate: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Terrain (n, m) and per-speed drive (S, n, m) of the pieces of the first segments, and the
    segments' weights (S, n) in the cost-to-go field's units.

    A piece takes the smaller terrain of its cells (the first on a tie, docs/reference.md §2.2) and, driven at
    speed s, the drive ``length * drive_rate[s, cell]`` and weight ``length * rate[s, cell]`` of
    that cell: the edge rule of the cost-to-go tails.  Padding pieces (length 0) get 0.
    """
    n, m = length.shape
    n_sets = drive_rate.shape[0]
    te = np.zeros((n, m))
    drive = np.zeros((n_sets, n, m))
    weight = np.zeros((n_sets, n))
    for k in range(n):
        for q in range(m):
            piece = length[k, q]
            if piece <= 0.0:
                continue
            c = cell_a[k, q]
            b = cell_b[k, q]
            if b >= 0 and terrain[b] < terrain[c]:
                c = b
            te[k, q] = terrain[c]
            for s in range(n_sets):
                drive[s, k, q] = piece * drive_rate[s, c]
                weight[s, k] += piece * rate[s, c]
    return te, drive, weight


class CompiledWindow:
    """The compiled candidates, first pieces and cell rates (kept across replans in a
    :class:`~missionsim.planning.rates.RateTable`) of a planner."""

    def __init__(self, width: int, height: int, sensor_range: float, blocked: np.ndarray) -> None:
        self.width, self.height, self.sensor_range = width, height, sensor_range
        self.blocked = blocked.reshape(-1)
        self.table: RateTable | None = None

    def prepare(self, rates: CellRates) -> None:
        """Fix the mission's rates (at the first replan)."""
        self.table = RateTable(rates, self.width * self.height)

    def candidates(self, s: tuple[float, float], belief: Any) -> tuple[np.ndarray, Traversal]:
        """:func:`window_candidates` of the belief's observed cells."""
        return window_candidates(s, self.sensor_range, self.width, self.height,
                                 belief.observed.reshape(-1), self.blocked)

    def cells(self, terrain: np.ndarray, changed: np.ndarray | None
              ) -> tuple[CellArrays, np.ndarray]:
        """The cells' terrain and rates, refreshed where the belief changed, and the cells that
        changed (found by comparing the whole map when ``changed`` is None)."""
        assert self.table is not None, "prepare() comes first"
        changed = self.table.refresh(terrain, changed)
        return self.table.cells, changed

    def first_pieces(self, tr: Traversal, terrain: np.ndarray, cells: CellArrays) -> FirstPieces:
        """:func:`first_pieces` of the traversals ``tr`` (the rates must be fresh)."""
        te, drive, weight = first_pieces(tr.length, tr.cell_a, tr.cell_b, terrain.reshape(-1),
                                         cells.drive_rate, cells.rate)
        return FirstPieces(tr.length, te, drive, weight)
