"""The Field D* field repaired incrementally after each sensor sweep (LPA*, goal-rooted).

The interpolated field of :mod:`missionsim.planning.fields.field_dstar` is the fixed point of
g(u) = min over u's 8 triangles of the closed forms (``tri_at``), g(goal) = 0.  This module
keeps g and rhs (the right-hand side of that equation under the current g) for every node and,
when cells change cost, updates the rhs of their corners and restores g = rhs everywhere in
increasing key min(g, rhs): Koenig and Likhachev's LPA* / D* Lite with no heuristic, the
incremental form Ferguson and Stentz give Field D*.  A node's value never rests on a neighbour
that is farther than it (the module note of :mod:`~missionsim.planning.fields.interpolation`), so the repaired field is the one a
from-scratch :func:`~missionsim.planning.fields.field_dstar.field_dstar` computes (tests compare them
after random sequences of observations).
"""

from __future__ import annotations

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.planning.fields.base import FieldSpec
from missionsim.planning.fields.corner_graph import DX, DY
from missionsim.planning.fields.field_dstar import FieldDStar
from missionsim.planning.fields.heap import heap4_pop, heap4_push
from missionsim.planning.fields.interpolation import INF, TRI, through, tri_at
from missionsim.planning.rates import CellArrays, CellRates

numba_cache.install()  # before the first cached kernel: its cache follows its imports


@numba.njit(cache=True)
def _rhs(u, goal, g, cc, width, height):  # pragma: no cover - compiled
    if u == goal:
        return 0.0
    w1 = width + 1
    x, y = u % w1, u // w1
    best = INF
    for k in range(8):
        v = tri_at(x, y, TRI[k, 0], TRI[k, 1], TRI[k, 2], TRI[k, 3], g, cc, width, height)[0]
        best = min(best, v)
    return best


@numba.njit(cache=True, inline="always")
def _queue(u, g, rhs, keys, vals, size):  # pragma: no cover - compiled
    """Queue u under key min(g, rhs) when it is inconsistent (stale entries are skipped)."""
    if g[u] != rhs[u]:
        if size == keys.size:  # full of stale entries: rebuild from the inconsistent nodes
            size = 0
            for m in range(g.size):
                if g[m] != rhs[m]:
                    size = heap4_push(keys, vals, size, min(g[m], rhs[m]), m)
            return size
        size = heap4_push(keys, vals, size, min(g[u], rhs[u]), u)
    return size


@numba.njit(cache=True)
def _repair(g, rhs, cc, width, height, goal, nodes, keys, vals):  # pragma: no cover - compiled
    """Recompute the rhs of ``nodes``, then pop until every node is consistent.  Returns the
    number of nodes popped."""
    w1 = width + 1
    size = 0  # every node is consistent when a repair ends, so the queue starts empty
    for u in nodes:
        rhs[u] = _rhs(u, goal, g, cc, width, height)
        size = _queue(u, g, rhs, keys, vals, size)
    popped = 0
    while size > 0:
        key, u, size = heap4_pop(keys, vals, size)
        if g[u] == rhs[u] or key != min(g[u], rhs[u]):
            continue  # consistent already, or a stale entry
        popped += 1
        ux, uy = u % w1, u // w1
        if g[u] > rhs[u]:
            # g(u) drops: the closed forms are nondecreasing in g, so only the two triangles of
            # each neighbour through u can lower its rhs (the one-pass field's rule)
            g[u] = rhs[u]
            for k in range(8):
                ex, ey = DX[k], DY[k]
                x, y = ux - ex, uy - ey  # the neighbour; u = it + e
                if x < 0 or x > width or y < 0 or y > height:
                    continue
                m = y * w1 + x
                if m == goal:
                    continue
                v = through(x, y, ex, ey, g, cc, width, height)
                if v < rhs[m]:
                    rhs[m] = v
                    size = _queue(m, g, rhs, keys, vals, size)
        else:  # g rested on a cost that rose: forget it and let the neighbours settle first
            g[u] = INF
            rhs[u] = _rhs(u, goal, g, cc, width, height)
            size = _queue(u, g, rhs, keys, vals, size)
            for k in range(8):  # every neighbour has triangles through u
                x, y = ux + DX[k], uy + DY[k]
                if x < 0 or x > width or y < 0 or y > height:
                    continue
                m = y * w1 + x
                rhs[m] = _rhs(m, goal, g, cc, width, height)
                size = _queue(m, g, rhs, keys, vals, size)
    return popped


class FieldDStarRepairState:
    """Goal-rooted Field D* fields, one per speed, repaired after each change of cell costs."""

    def __init__(self, width: int, height: int, goal: int, n_sets: int) -> None:
        self.width, self.height, self.goal = int(width), int(height), int(goal)
        n = (self.width + 1) * (self.height + 1)
        self.g = np.full((n_sets, n), INF)
        self.rhs = np.full((n_sets, n), INF)
        self.rhs[:, self.goal] = 0.0
        self._keys = np.empty(8 * n + 1)
        self._vals = np.empty(8 * n + 1, dtype=np.int64)
        self._started = False
        #: nodes popped by the last update, per speed (how much the repair touched)
        self.popped = np.zeros(n_sets, dtype=np.int64)

    def update(self, cc: np.ndarray, changed_cells: np.ndarray) -> np.ndarray:
        """The fields (S, N) for cell costs ``cc`` (S, W*H; +inf blocked), of which the cells
        ``changed_cells`` changed since the last call (every cell counts at the first)."""
        cc = np.ascontiguousarray(cc, dtype=np.float64)
        if not self._started:
            nodes = np.array([self.goal], dtype=np.int64)
            self._started = True
        else:
            nodes = _corners(np.asarray(changed_cells, dtype=np.int64), self.width)
        for s in range(self.g.shape[0]):
            self.popped[s] = _repair(self.g[s], self.rhs[s], cc[s], self.width, self.height,
                                     self.goal, nodes, self._keys, self._vals)
        return self.g


def _corners(cells: np.ndarray, width: int) -> np.ndarray:
    """The corner nodes of flat cells: the nodes whose triangles a cell's cost enters (as the
    triangle's cell, or as the cell beside its axis edge)."""
    i, j = cells % width, cells // width
    w1 = width + 1
    base = j * w1 + i
    return np.unique(np.concatenate([base, base + 1, base + w1, base + w1 + 1]))


class FieldDStarRepair(FieldDStar):
    """The Field D* field repaired (LPA*) where the sweep changed the belief
    (``field="incremental"``); the plans are :class:`FieldDStar`'s, to the bit."""

    def __init__(self, spec: FieldSpec) -> None:
        super().__init__(spec)
        self.state: FieldDStarRepairState | None = None
        self._cc = np.zeros((0, 0))  # the cell costs, +inf where blocked

    def prepare(self, rates: CellRates, quantum: float) -> None:
        super().prepare(rates, quantum)
        spec = self.spec
        n_sets, n_cells = spec.speeds.size, spec.width * spec.height
        self.state = FieldDStarRepairState(spec.width, spec.height, spec.goal, n_sets)
        self._cc = np.full((n_sets, n_cells), np.inf)

    def distances(self, cells: CellArrays, changed: np.ndarray | None,
                  vehicle: tuple[float, float], targets: np.ndarray) -> np.ndarray:
        assert self.state is not None and changed is not None, "prepare() comes first"
        te, rate = cells.terrain, cells.rate
        self._cc[:, changed] = np.where(te[changed] >= self.spec.obstacle, np.inf, rate[:, changed])
        return self.state.update(self._cc, changed)
