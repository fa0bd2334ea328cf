"""The full-knowledge damage optimum of a mission, an oracle independent of the planner.

The least damage drive any 8-connected corner-graph path from the start to the goal can apply on
the *true* map: every edge of length l on terrain te (a diagonal its cell's; an axis edge the
smaller terrain of the cells beside it; edges beside or through obstacles only where the rule
of docs/reference.md §2.2 allows) costs l times the least drive per unit length over the vehicle's speeds,
min_v drive(L(te, v), 1 / v), the fault model's own ``drive``.  Shortest paths by scipy's
Dijkstra on an explicitly built graph.  The receding-horizon planner may beat it a little (its
executed path is any-angle, not restricted to the graph); it can never know more.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from missionsim.world.geometry import load

if TYPE_CHECKING:  # pragma: no cover
    from missionsim.config import Scenario


def damage_optimum(scenario: Scenario) -> float:
    """The least damage drive from start to goal on the scenario's true map (+inf: no path)."""
    key = json.dumps({k: scenario.to_dict()[k] for k in ("map", "vehicle", "fault")},
                     sort_keys=True, default=str)
    return _optimum(key)


@lru_cache(maxsize=256)
def _optimum(key: str) -> float:
    from missionsim.config import load_scenario
    from missionsim.kernel.mission import build_components
    from missionsim.world.grid import grid_for

    data = json.loads(key)
    scenario = load_scenario(data)
    grid = grid_for(scenario)
    fault_model = build_components(scenario)[0]
    speeds = np.asarray(scenario.vehicle.speeds, dtype=float)

    def per_length(te: np.ndarray) -> np.ndarray:
        v = speeds[:, None]
        return np.min(fault_model.drive(load(te[None, :], v), 1.0 / v), axis=0)

    t, obstacle = grid.terrain, grid.obstacle
    h, w = t.shape
    n1 = w + 1
    a, b, length, te = [], [], [], []
    for y in range(h + 1):
        for x in range(w + 1):
            if x < w:  # along y = const: the cells below and above
                cells = [t[j, x] for j in (y - 1, y) if 0 <= j < h]
                a.append(y * n1 + x); b.append(y * n1 + x + 1); length.append(1.0)
                te.append(min(cells))
            if y < h:  # along x = const: the cells left and right
                cells = [t[y, i] for i in (x - 1, x) if 0 <= i < w]
                a.append(y * n1 + x); b.append((y + 1) * n1 + x); length.append(1.0)
                te.append(min(cells))
            if x < w and y < h:  # the two diagonals through cell (x, y)
                a += [y * n1 + x, y * n1 + x + 1]
                b += [(y + 1) * n1 + x + 1, (y + 1) * n1 + x]
                length += [math.sqrt(2.0)] * 2
                te += [t[y, x]] * 2
    te_arr = np.array(te)
    free = te_arr < obstacle
    cost = np.array(length)[free] * per_length(te_arr[free])
    n = n1 * (h + 1)
    graph = coo_matrix((np.maximum(cost, 1e-300), (np.array(a)[free], np.array(b)[free])),
                       shape=(n, n)).tocsr()
    (sx, sy), (gx, gy) = scenario.vehicle.start, scenario.vehicle.goal
    dist = dijkstra(graph, directed=False, indices=sy * n1 + sx)
    return float(dist[gy * n1 + gx])
