"""Dijkstra from scratch on the corner graph (compiled), and the strategies that plan along
the corner graph's canonical next hops.

:class:`CornerDijkstra` computes the field from scratch with :func:`dijkstra_hops`, which
leaves the next hops of the nodes it settles in the path memo, at every replan whose sweep
changed the belief or needs a node the last search did not settle; :class:`CornerGraphPlans` is the
part every compiled corner-graph strategy shares: the path memo and the plan profiles
(:func:`missionsim.planning.profiles.corner_plan_profiles`).
"""

from __future__ import annotations

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.planning.fields.base import CostToGo, FieldSpec
from missionsim.planning.fields.corner_graph import (
    DX,
    DY,
    Q_INF,
    SQRT2,
    edge_cell,
    neighbour,
    qweight,
)
from missionsim.planning.fields.heap import heap4_pop, heap4_push
from missionsim.planning.profiles import (
    CELL,
    DIAG,
    HOP,
    HOP_STAMP,
    KEPT,
    MEMO_COLUMNS,
    TAIL_GEN,
    CornerMap,
    FirstPieces,
    PathMemo,
    PlanProfiles,
    corner_plan_profiles,
)
from missionsim.planning.rates import CellArrays, CellRates

numba_cache.install()  # before the first cached kernel: its cache follows its imports


@numba.njit(cache=True)
def dijkstra(width: int, height: int, terrain: np.ndarray, obstacle: float, rate: np.ndarray,
             quantum: float, source: int, inf: int | np.integer, targets: np.ndarray
             ) -> np.ndarray:  # pragma: no cover
    """:func:`dijkstra_hops` without the next hops: exact integer distances to ``source`` for
    each rate row (one per speed), (S, N)."""
    return dijkstra_hops(width, height, terrain, obstacle, rate, quantum, source, inf, targets,
                         np.zeros((0, 0, MEMO_COLUMNS), dtype=np.int32), np.int32(0))


@numba.njit(cache=True)
def dijkstra_hops(width: int, height: int, terrain: np.ndarray, obstacle: float,
                  rate: np.ndarray, quantum: float, source: int, inf: int | np.integer,
                  targets: np.ndarray, memo: np.ndarray, stamp: int | np.integer) -> np.ndarray:  # pragma: no cover
    """Exact integer distances to ``source`` for each rate row (one per speed): (S, N).

    With ``targets`` (node indices; empty: every node) the search stops once all targets are
    settled and every node at most as far as the farthest target is: the distances are then
    exact on every shortest path from a target and the canonical next hops along them are the
    full field's (an unsettled neighbour is farther than any node of those paths).

    The edges are those of :func:`edge` with the weights of :func:`qweight`; the quantised
    weights of a cell's axis and diagonal edges are computed once per speed, not per relaxation;
    the queue is a 4-ary heap.

    Every node it settles also gets its canonical next hop in ``memo`` (the cache of
    :func:`~missionsim.planning.profiles.corner_plan_profiles`, stamped ``stamp``): the lowest-index settled neighbour m with
    g(m) + w = g(u), tracked as the neighbours relax it (a neighbour that ties or wins is nearer
    the source, so it was settled first).  An empty ``memo`` (shape (0, 0, 7)) skips this.
    """
    n_sets = rate.shape[0]
    w1 = width + 1
    n = w1 * (height + 1)
    n_cells = width * height
    dist = np.full((n_sets, n), inf, dtype=np.int64)
    keys = np.empty(8 * n + 1, dtype=np.int64)
    vals = np.empty(8 * n + 1, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    q_axis = np.empty(n_cells, dtype=np.int64)
    q_diag = np.empty(n_cells, dtype=np.int64)
    hop = np.empty(n, dtype=np.int64)  # (best neighbour, its edge's cell, diagonal?) so far
    hop_cell = np.empty(n, dtype=np.int64)
    hop_diag = np.empty(n, dtype=np.int32)
    keep = memo.shape[0] > 0
    if keep and memo.shape[2] < MEMO_COLUMNS:
        raise ValueError("the path memo has too few columns")
    is_target = np.zeros(n, dtype=np.bool_)
    for t in targets:
        is_target[t] = True
    n_targets = 0
    for t in range(n):
        if is_target[t]:
            n_targets += 1
    for s in range(n_sets):
        done[:] = False
        d = dist[s]
        r = rate[s]
        for c in range(n_cells):
            q_axis[c] = qweight(1.0, r[c], quantum)
            q_diag[c] = qweight(SQRT2, r[c], quantum)
        d[source] = 0
        hop[source] = -1
        hop_cell[source] = -1
        hop_diag[source] = 0
        size = heap4_push(keys, vals, 0, 0, source)
        left = n_targets
        bound = inf
        while size > 0:
            if keys[0] > bound:
                break
            key, u, size = heap4_pop(keys, vals, size)
            if done[u]:
                continue
            done[u] = True
            if keep:  # this call's hop: the node's tail is computed again
                memo[s, u, HOP] = hop[u]
                memo[s, u, CELL] = hop_cell[u]
                memo[s, u, DIAG] = hop_diag[u]
                memo[s, u, HOP_STAMP] = stamp
                memo[s, u, KEPT] = 0
                memo[s, u, TAIL_GEN] = -1
            if is_target[u]:
                left -= 1
                if left == 0:
                    bound = key  # settle the ties of the farthest target too
            x = u % w1
            y = u // w1
            for k in range(8):
                m = neighbour(x, y, k, width, height)
                if m < 0 or done[m]:
                    continue
                dx = DX[k]
                dy = DY[k]
                c = edge_cell(x, y, dx, dy, width, height, terrain, obstacle)
                if c < 0:
                    continue
                diag = dx != 0 and dy != 0
                alt = key + (q_diag[c] if diag else q_axis[c])
                if alt < d[m]:
                    d[m] = alt
                    size = heap4_push(keys, vals, size, alt, m)
                    hop[m] = u
                    hop_cell[m] = c
                    hop_diag[m] = 1 if diag else 0
                elif alt == d[m] and u < hop[m]:
                    hop[m] = u
                    hop_cell[m] = c
                    hop_diag[m] = 1 if diag else 0
    return dist


class CornerGraphPlans(CostToGo):
    """The plans of a compiled corner-graph strategy: each s' follows the canonical next hops,
    read through a memo (filled by the search where it can) whose hops and tails an incremental
    search keeps across replans where they still hold.  Subclasses compute :meth:`distances`."""

    graph = "corner"

    def __init__(self, spec: FieldSpec) -> None:
        super().__init__(spec)
        n_sets = spec.speeds.size
        n_nodes = (spec.width + 1) * (spec.height + 1)
        #: next hops and tails of the plans (:class:`~missionsim.planning.profiles.PathMemo`)
        self.paths = PathMemo.empty(n_sets, n_nodes)
        self.memo = self.paths.hops
        self.stamp = 0  # this replan's entries of the memo
        self._map: CornerMap | None = None  # the kernels' view of the last cells

    def corner_map(self, cells: CellArrays) -> CornerMap:
        """The kernels' view of ``cells`` (built again only when the cells' arrays change)."""
        m = self._map
        if (m is None or m.terrain is not cells.terrain or m.rate is not cells.rate
                or m.drive_rate is not cells.drive_rate):
            spec = self.spec
            assert self.quantum is not None, "prepare() comes first"
            m = self._map = CornerMap(spec.width, spec.height, cells.terrain, spec.obstacle,
                                      cells.rate, cells.drive_rate, self.quantum, Q_INF)
        return m

    def profiles(self, dist: np.ndarray, cells: CellArrays, pieces: FirstPieces,
                 targets: np.ndarray, phase: float, partial: float) -> PlanProfiles:
        spec = self.spec
        T, D, n_ticks, drives = corner_plan_profiles(
            dist, self.corner_map(cells), spec.speeds, targets, pieces, phase, partial, spec.dt,
            self.paths, np.int32(self.stamp))
        return PlanProfiles(T, D, self.weights(dist, pieces, targets), n_ticks, drives)

    def weights(self, dist: np.ndarray, pieces: FirstPieces, targets: np.ndarray) -> np.ndarray:
        """W of every plan, speed-major: its segment's weight plus the field at s', in the
        field's units (where s' cannot reach the goal, dist Q_INF, T is +inf and the pair is
        not scored)."""
        assert self.quantum is not None
        return (pieces.weight + dist[:, targets] * (1.0 / self.quantum)).reshape(-1)


class CornerDijkstra(CornerGraphPlans):
    """The corner-graph field by Dijkstra from scratch at every replan (``field="dijkstra"``),
    stopped once the targets' paths are exact.

    A replan whose sweep changed no cell's belief keeps the last search's field, memo and
    stamp when that search settled every one of its targets (:func:`settled`): the cells are
    the same, so the settled distances and next hops are the ones a new search would give
    (docs/design.md, "A field kept when the sweep changed nothing")."""

    #: Whether such a replan keeps the last field (tests set it False to search every time)
    REUSE = True

    def __init__(self, spec: FieldSpec) -> None:
        super().__init__(spec)
        self._last: np.ndarray | None = None  # the field of the last search
        #: replans that kept the last search's field
        self.reused = 0

    def prepare(self, rates: CellRates, quantum: float) -> None:
        super().prepare(rates, quantum)
        self._last = None  # a field in the units of another quantum is not kept

    def distances(self, cells: CellArrays, changed: np.ndarray | None,
                  vehicle: tuple[float, float], targets: np.ndarray) -> np.ndarray:
        spec = self.spec
        assert self.quantum is not None, "prepare() comes first"
        if (self.REUSE and self._last is not None and changed is not None and changed.size == 0
                and settled(self.memo, targets, np.int32(self.stamp))):
            self.reused += 1
            return self._last
        self.stamp += 1
        # the search leaves the next hops of the nodes it settles in the memo
        self._last = dijkstra_hops(spec.width, spec.height, cells.terrain, spec.obstacle,
                                   cells.rate, self.quantum, spec.goal, Q_INF, targets,
                                   self.memo, np.int32(self.stamp))
        return self._last


@numba.njit(cache=True)
def settled(memo: np.ndarray, targets: np.ndarray, stamp: int | np.integer
            ) -> bool:  # pragma: no cover - compiled
    """Whether the search of call ``stamp`` settled every node of ``targets`` at every speed
    (its hop is stamped ``stamp``; a plan's walk stamps only nodes on a settled target's path,
    which are settled too)."""
    for s in range(memo.shape[0]):
        for t in targets:
            if memo[s, t, HOP_STAMP] != stamp:
                return False
    return True
