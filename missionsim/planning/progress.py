"""How much of a mission was accomplished: progress toward the goal on the true map.

``accomplished`` = 1 - d(end) / d(start), where d is the shortest distance to the goal along the
8-connected corner graph of the *true* map (edge lengths 1 and sqrt 2; an edge is passable by
the rule of the cost-to-go fields: a diagonal through a free cell, an axis edge beside one).  From
a point that is not a node, d is the best corner of the free cells whose closure contains the
point plus the straight distance to it.  It is 1 exactly at the goal, and clipped to [0, 1]
(a vehicle that ends farther away than it started accomplished nothing).
"""

from __future__ import annotations

import math

import numpy as np

from missionsim.planning.fields.corner_dijkstra import dijkstra
from missionsim.planning.fields.corner_graph import Q_INF, quantum_for
from missionsim.world.grid import Grid


def _cells_around(p: tuple[float, float], grid: Grid) -> list[int]:
    """Flat indices of the free cells whose closure contains the point p."""
    def span(c: float, n: int) -> list[int]:
        k = math.floor(c)
        return [i for i in ((k - 1, k) if c == k else (k,)) if 0 <= i < n]

    w = grid.width
    return [j * w + i for j in span(p[1], grid.height) for i in span(p[0], w)
            if not grid.blocked[j, i]]


def _corners(cell: int, width: int) -> list[tuple[int, int]]:
    j, i = divmod(cell, width)
    return [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)]


def goal_distances(grid: Grid, goal: tuple[int, int],
                   points: list[tuple[float, float]]) -> np.ndarray:
    """Shortest corner-graph distance from each point to the goal on the true map (+inf when the
    goal cannot be reached from it)."""
    w1 = grid.width + 1
    near = [[c for cell in _cells_around(p, grid) for c in _corners(cell, grid.width)]
            for p in points]
    targets = np.unique(np.array([y * w1 + x for cs in near for x, y in cs] or [0],
                                 dtype=np.int64))
    n_nodes = w1 * (grid.height + 1)
    quantum = quantum_for(math.sqrt(2.0), n_nodes)
    rate = np.ones((1, grid.width * grid.height))
    dist = dijkstra(grid.width, grid.height, grid.terrain.reshape(-1), float(grid.obstacle), rate,
                    quantum, int(goal[1] * w1 + goal[0]), Q_INF, targets)[0]
    out = np.full(len(points), np.inf)
    for k, (p, corners) in enumerate(zip(points, near)):
        for x, y in corners:
            d = dist[y * w1 + x]
            if d < Q_INF:
                out[k] = min(out[k], math.hypot(p[0] - x, p[1] - y) + d / quantum)
    return out


def accomplished(grid: Grid, start: tuple[float, float], goal: tuple[int, int],
                 end: tuple[float, float]) -> float:
    """1 - d(end) / d(start), clipped to [0, 1]; exactly 1 at the goal, NaN when the goal cannot
    be reached from the start on the true map (a map file may allow that)."""
    if (float(end[0]), float(end[1])) == (float(goal[0]), float(goal[1])):
        return 1.0
    d_start, d_end = goal_distances(grid, goal, [start, end])
    if not math.isfinite(d_start) or d_start <= 0.0:
        return math.nan
    return min(1.0, max(0.0, 1.0 - d_end / d_start))
