"""Field D*: the interpolated cost-to-go field from the goal, computed from scratch (compiled),
with its plain Python reference (the ``planner.cost_to_go = "field_dstar"`` graph).

Ferguson and Stentz's field: the least value over a node's 8 triangles of the closed forms of
:mod:`missionsim.planning.fields.interpolation`.  A value exceeds the g it interpolates from
wherever that g has weight, so nodes are settled like Dijkstra's, in increasing g.
"""

from __future__ import annotations

import heapq

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.planning.fields.base import CostToGo
from missionsim.planning.fields.corner_graph import DX, DY
from missionsim.planning.fields.heap import heap4_pop, heap4_push
from missionsim.planning.fields.interpolation import INF, SQRT2, TRI, cell_costs, through
from missionsim.planning.profiles import FirstPieces, PlanProfiles, field_dstar_profiles
from missionsim.planning.rates import CellArrays

numba_cache.install()  # before the first cached kernel: its cache follows its imports


@numba.njit(cache=True)
def _field_kernel(width, height, cc, goal):  # pragma: no cover - compiled
    """On settling u, only the neighbours' triangles through u can change (and only drop)."""
    w1 = width + 1
    n = w1 * (height + 1)
    out = np.full((cc.shape[0], n), INF)
    rhs = np.empty(n)
    done = np.zeros(n, dtype=np.bool_)
    keys = np.empty(8 * n + 1)
    vals = np.empty(8 * n + 1, dtype=np.int64)
    for s in range(cc.shape[0]):
        g, c_s = out[s], cc[s]
        rhs[:] = INF
        done[:] = False
        rhs[goal] = 0.0
        size = heap4_push(keys, vals, 0, 0.0, goal)
        while size > 0:
            key, u, size = heap4_pop(keys, vals, size)
            if done[u] or key > rhs[u]:
                continue
            done[u] = True
            g[u] = key
            ux, uy = u % w1, u // w1
            for k in range(8):
                ex, ey = DX[k], DY[k]
                x, y = ux - ex, uy - ey  # the neighbour; u = it + e
                if x < 0 or x > width or y < 0 or y > height or done[y * w1 + x]:
                    continue
                v = through(x, y, ex, ey, g, c_s, width, height)
                m = y * w1 + x
                if v < rhs[m]:
                    rhs[m] = v
                    size = heap4_push(keys, vals, size, v, m)
    return out


def field_dstar(width: int, height: int, terrain: np.ndarray, obstacle: float, rate: np.ndarray,
                goal: int) -> np.ndarray:
    """Field D* cost-to-go to ``goal`` of every node, one row per rate row: (S, N), +inf where
    unreachable (compiled; :func:`field_dstar_reference` is the plain version)."""
    return _field_kernel(int(width), int(height), cell_costs(terrain, obstacle, rate), int(goal))


def _tri_values(g1, g2, c, b):
    """The reference's own, vectorised, triangle values."""
    with np.errstate(invalid="ignore"):
        m = np.minimum(c, b)
        f = g1 - g2
        inner = g1 + np.sqrt(np.maximum(c * c - f * f, 0.0))
        across = np.where(f > 0.0, np.where(2.0 * f * f >= c * c, c * SQRT2 + g2, inner), c + g1)
        cut = np.where(2.0 * m * m < c * c, g2 + m + np.sqrt(np.maximum(c * c - m * m, 0.0)), INF)
        return np.minimum(np.minimum(m + g1, across), cut)


def field_dstar_reference(width: int, height: int, terrain: np.ndarray, obstacle: float,
                          rate: np.ndarray, goal: int) -> np.ndarray:
    """Plain Python version of :func:`field_dstar` (heapq; a neighbour of a settled node is
    re-evaluated over all 8 of its triangles)."""
    w1 = width + 1

    def at(arr: np.ndarray, i: int, j: int, ni: int, nj: int) -> float:
        return arr[j * ni + i] if 0 <= i < ni and 0 <= j < nj else INF

    out = np.full((np.atleast_2d(rate).shape[0], w1 * (height + 1)), INF)
    for g, cost in zip(out, cell_costs(terrain, obstacle, rate)):
        rhs, heap, done = {goal: 0.0}, [(0.0, goal)], set()
        while heap:
            key, u = heapq.heappop(heap)
            if u in done or key > rhs[u]:
                continue
            done.add(u)
            g[u] = key
            for dx, dy in zip(DX.tolist(), DY.tolist()):
                x, y = u % w1 + dx, u // w1 + dy
                m = y * w1 + x
                if not (0 <= x <= width and 0 <= y <= height) or m in done:
                    continue
                cols = np.array([(at(g, x + ax, y + ay, w1, height + 1),
                                  at(g, x + ax + px, y + ay + py, w1, height + 1),
                                  at(cost, x + min(0, ax + px), y + min(0, ay + py), width, height),
                                  at(cost, x + min(0, ax - px), y + min(0, ay - py), width, height))
                                 for ax, ay, px, py in TRI.tolist()]).T
                v = float(_tri_values(*cols).min())
                if v < rhs.get(m, INF):
                    rhs[m] = v
                    heapq.heappush(heap, (v, m))
    return out


class FieldDStar(CostToGo):
    """The Field D* field from scratch at every replan (``field="dijkstra"``, the default for
    this graph), and the plans along its any-angle paths."""

    graph = "field_dstar"

    def distances(self, cells: CellArrays, changed: np.ndarray | None,
                  vehicle: tuple[float, float], targets: np.ndarray) -> np.ndarray:
        spec = self.spec
        return field_dstar(spec.width, spec.height, cells.terrain, spec.obstacle, cells.rate,
                           spec.goal)

    def profiles(self, dist: np.ndarray, cells: CellArrays, pieces: FirstPieces,
                 targets: np.ndarray, phase: float, partial: float) -> PlanProfiles:
        spec = self.spec
        T, D, n_ticks, drives = field_dstar_profiles(
            dist, spec.width, spec.height, cells.terrain, spec.obstacle, cells.rate,
            cells.drive_rate, spec.speeds, targets, pieces.length, pieces.terrain, pieces.drive,
            phase, partial, spec.dt, goal=spec.goal)
        weight = pieces.weight + dist[:, targets]
        return PlanProfiles(T, D, weight.reshape(-1), n_ticks, drives)
