"""D* Lite: the corner-graph field from the goal, repaired incrementally (compiled).

After each sensor sweep only the vertices around cells whose belief changed are updated, and
the search repairs just what the targets need: it stops once every vertex whose key is at most
the largest key of the *targets* (the candidate nodes s' of the replan) is locally consistent.
Keys and weights are exact integers (see :mod:`missionsim.planning.fields.corner_graph`), and the stop
condition includes ties, so every vertex on a shortest path from a target is exact and the
canonical next hops read off it are the ones a from-scratch Dijkstra gives: the two fields give
identical plans (tests/test_dstar_lite.py).

The heuristic is h(u) = floor(c * max(0, octile(u, vehicle) - rho)), with c a lower bound of
the quantised weight per unit length and rho the octile radius of the candidate window: a lower
bound of the cost from any target to u, and consistent.  When the vehicle moves, k_m grows by a
bound of how much h can shrink (D* Lite's key modifier).  Reference: S. Koenig, M. Likhachev,
"D* Lite", AAAI 2002; and "Fast replanning for navigation in unknown terrain", IEEE T-RO 2005.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.planning.fields.base import FieldSpec
from missionsim.planning.fields.corner_dijkstra import CornerGraphPlans
from missionsim.planning.fields.corner_graph import Q_INF, edge, qweight
from missionsim.planning.fields.heap import heap_remove, heap_set
from missionsim.planning.profiles import PathMemo, forget_hop, forget_hops
from missionsim.planning.rates import CellArrays, CellRates

numba_cache.install()  # before the first cached kernel: its cache follows its imports

SQRT2M1 = math.sqrt(2.0) - 1.0


class Queue(NamedTuple):
    """The D* Lite state, a row per speed (S, N): g and rhs per node, and the indexed heap (keys
    ``hk1``, ``hk2``, nodes ``hn``, each node's slot ``pos``;
    :mod:`missionsim.planning.fields.heap`)."""

    g: np.ndarray
    rhs: np.ndarray
    hk1: np.ndarray
    hk2: np.ndarray
    hn: np.ndarray
    pos: np.ndarray


class SearchGraph(NamedTuple):
    """The corner graph: ``width`` x ``height`` cells of ``terrain`` with the ``obstacle``
    threshold, the cells' weight ``rate`` per speed (S, W*H), the ``quantum`` and ``inf``."""

    width: int
    height: int
    terrain: np.ndarray
    obstacle: float
    rate: np.ndarray
    quantum: float
    inf: np.int64


class KeyTerms(NamedTuple):
    """The heuristic and key modifier of the searches: the vehicle at (``vx``, ``vy``), each
    speed's slope ``c`` (S,), the window radius ``rho`` and each speed's D* Lite ``km`` (S,)."""

    vx: float
    vy: float
    c: np.ndarray
    rho: float
    km: np.ndarray


# ---- D* Lite --------------------------------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def _h(u, width, vx, vy, c, rho):  # pragma: no cover - compiled
    w1 = width + 1
    dx = abs(u % w1 - vx)
    dy = abs(u // w1 - vy)
    octile = max(dx, dy) + SQRT2M1 * min(dx, dy)
    return np.int64(math.floor(c * max(0.0, octile - rho)))


@numba.njit(cache=True, inline="always")
def _forget(memo, tails, s, u, old, g, width, height):  # pragma: no cover - compiled
    """g(u) changed from ``old``: the kept next hops of u and its neighbours at speed s are
    stale (:func:`~missionsim.planning.profiles.forget_hop`; ``memo`` (S, 0, 7): none kept)."""
    if memo.shape[1] == 0:
        return
    w1 = width + 1
    x = u % w1
    y = u // w1
    for my in range(max(y - 1, 0), min(y + 1, height) + 1):
        for mx in range(max(x - 1, 0), min(x + 1, width) + 1):
            m = my * w1 + mx
            forget_hop(memo, tails, s, m, old if m == u else g[m])


@numba.njit(cache=True)
def _rhs_of(u, g, width, height, terrain, obstacle, rate, quantum, inf):  # pragma: no cover
    best = inf
    for k in range(8):
        m, cell, length = edge(u, k, width, height, terrain, obstacle)
        if m < 0 or cell < 0 or g[m] >= inf:
            continue
        v = qweight(length, rate[cell], quantum) + g[m]
        if v < best:
            best = v
    return best


@numba.njit(cache=True)
def _requeue(u, g, rhs, hk1, hk2, hn, pos, size, width, vx, vy, c, rho, km):  # pragma: no cover
    """Put u in the queue with its key when inconsistent, take it out otherwise."""
    if g[u] != rhs[u]:
        m = min(g[u], rhs[u])
        return heap_set(hk1, hk2, hn, pos, size, u, m + _h(u, width, vx, vy, c, rho) + km, m)
    return heap_remove(hk1, hk2, hn, pos, size, u)


@numba.njit(cache=True)
def _update_vertex(u, goal, g, rhs, hk1, hk2, hn, pos, size, width, height, terrain, obstacle,
                   rate, quantum, inf, vx, vy, c, rho, km):  # pragma: no cover - compiled
    """Recompute rhs(u) from all neighbours, then requeue u."""
    if u != goal:
        rhs[u] = _rhs_of(u, g, width, height, terrain, obstacle, rate, quantum, inf)
    return _requeue(u, g, rhs, hk1, hk2, hn, pos, size, width, vx, vy, c, rho, km)


@numba.njit(cache=True)
def _update_nodes(nodes, goal, g, rhs, hk1, hk2, hn, pos, size, width, height, terrain, obstacle,
                 rate, quantum, inf, vx, vy, c, rho, km):  # pragma: no cover - compiled
    """UpdateVertex for each node (those around cells whose weight changed); returns the size."""
    for u in nodes:
        size = _update_vertex(u, goal, g, rhs, hk1, hk2, hn, pos, size, width, height, terrain,
                              obstacle, rate, quantum, inf, vx, vy, c, rho, km)
    return size


@numba.njit(cache=True)
def _compute(targets, goal, g, rhs, hk1, hk2, hn, pos, size, width, height, terrain, obstacle,
            rate, quantum, inf, vx, vy, c, rho, km, memo, tails, s):  # pragma: no cover - compiled
    """ComputeShortestPath until the top key exceeds every target's key (ties included);
    every g it changes makes the kept next hops around it stale in the path memo (``memo``,
    ``tails``; speed ``s``) (:func:`_forget`).

    Returns (size, expansions)."""
    expansions = 0
    while size > 0:
        # the largest target key
        t1 = np.int64(-1)
        t2 = np.int64(-1)
        for t in targets:
            m = min(g[t], rhs[t])
            k1 = m + km if m < inf else inf
            if k1 > t1 or (k1 == t1 and m > t2):
                t1 = k1
                t2 = m
        top1 = hk1[0]
        top2 = hk2[0]
        if top1 > t1 or (top1 == t1 and top2 > t2):
            break
        u = hn[0]
        m = min(g[u], rhs[u])
        n1 = m + _h(u, width, vx, vy, c, rho) + km
        expansions += 1
        if top1 < n1 or (top1 == n1 and top2 < m):
            size = heap_set(hk1, hk2, hn, pos, size, u, n1, m)
        elif g[u] > rhs[u]:  # overconsistent: settle u, and offer it to its neighbours
            old = g[u]
            g[u] = rhs[u]
            _forget(memo, tails, s, u, old, g, width, height)
            size = heap_remove(hk1, hk2, hn, pos, size, u)
            for k in range(8):
                nb, cell, length = edge(u, k, width, height, terrain, obstacle)
                if nb < 0 or cell < 0 or nb == goal:
                    continue
                alt = qweight(length, rate[cell], quantum) + g[u]
                if alt < rhs[nb]:
                    rhs[nb] = alt
                    size = _requeue(nb, g, rhs, hk1, hk2, hn, pos, size, width, vx, vy, c, rho,
                                    km)
        else:  # underconsistent: raise u, and recompute the neighbours that relied on it
            old = g[u]
            g[u] = inf
            _forget(memo, tails, s, u, old, g, width, height)
            size = _update_vertex(u, goal, g, rhs, hk1, hk2, hn, pos, size, width, height,
                                  terrain, obstacle, rate, quantum, inf, vx, vy, c, rho, km)
            for k in range(8):
                nb, cell, length = edge(u, k, width, height, terrain, obstacle)
                if nb < 0 or cell < 0 or nb == goal:
                    continue
                if rhs[nb] == qweight(length, rate[cell], quantum) + old:
                    size = _update_vertex(nb, goal, g, rhs, hk1, hk2, hn, pos, size, width,
                                          height, terrain, obstacle, rate, quantum, inf, vx, vy,
                                          c, rho, km)
    return size, expansions


@numba.njit(cache=True)
def repair(corners: np.ndarray, fresh: np.ndarray, targets: np.ndarray, goal: int,
           queue: Queue, size: np.ndarray, graph: SearchGraph, key: KeyTerms,
           memo: np.ndarray, tails: np.ndarray) -> int:  # pragma: no cover - compiled
    """Every speed's repair: UpdateVertex for the ``corners`` of the cells whose weight changed
    (for the goal alone where ``fresh``), then ComputeShortestPath until the top key exceeds
    every target's key (ties included).  Updates the queue sizes ``size`` (S,); returns the
    number of expansions.  The plans' kept next hops that the changed g make stale are cleared
    (the path memo's ``memo`` (S, N, 7) and ``tails``, or (S, 0, 7): none).

    The search loops take one speed's arrays one by one (they are the hot path); this entry
    point takes every speed's bundled, in one call."""
    g, rhs, hk1, hk2, hn, pos = queue
    width, height, terrain, obstacle, rate, quantum, inf = graph
    vx, vy, c, rho, km = key
    seed = np.full(1, goal, dtype=np.int64)
    expansions = 0
    for s in range(size.size):
        nodes = seed if fresh[s] else corners
        n = _update_nodes(nodes, goal, g[s], rhs[s], hk1[s], hk2[s], hn[s], pos[s], size[s],
                          width, height, terrain, obstacle, rate[s], quantum, inf, vx, vy, c[s],
                          rho, km[s])
        n, expanded = _compute(targets, goal, g[s], rhs[s], hk1[s], hk2[s], hn[s], pos[s], n,
                               width, height, terrain, obstacle, rate[s], quantum, inf, vx, vy,
                               c[s], rho, km[s], memo, tails, s)
        size[s] = n
        expansions += expanded
    return expansions


# ---- the search state and the strategy ----------------------------------------------------------

class DStarLiteState:
    """Per-speed D* Lite state over a W x H grid; :meth:`update` returns the distances g (S, N).

    ``rate`` rows are the per-cell weight rates of each speed (see
    :class:`missionsim.planning.rates.CellRates`); ``lower`` bounds each row from below for
    every terrain the mission can meet (the heuristic's slope).  A rate below its bound restarts
    that speed's search, so the heuristic stays admissible whatever a cost function does.
    """

    def __init__(self, width: int, height: int, goal: int, obstacle: float, quantum: float,
                 lower: np.ndarray, rho: float, inf: int, paths: PathMemo | None = None) -> None:
        self.width, self.height, self.goal = width, height, goal
        self.obstacle, self.quantum, self.rho, self.inf = obstacle, quantum, rho, np.int64(inf)
        self.lower = np.asarray(lower, dtype=float).copy()
        n_sets = self.lower.size
        n = (width + 1) * (height + 1)
        self.g = np.full((n_sets, n), self.inf, dtype=np.int64)
        self.rhs = np.full((n_sets, n), self.inf, dtype=np.int64)
        self.hk1 = np.zeros((n_sets, n), dtype=np.int64)
        self.hk2 = np.zeros((n_sets, n), dtype=np.int64)
        self.hn = np.zeros((n_sets, n), dtype=np.int64)
        self.pos = np.full((n_sets, n), -1, dtype=np.int64)
        self.size = np.zeros(n_sets, dtype=np.int64)
        self.km = np.zeros(n_sets, dtype=np.int64)
        self.vehicle: tuple[float, float] | None = None
        self.expansions = 0
        #: the plans' path memo, kept across the repairs, which clear what they make stale
        #: (:class:`~missionsim.planning.profiles.PathMemo`), or an empty one
        self.paths = PathMemo.empty(n_sets, 0) if paths is None else paths
        self.rhs[:, goal] = 0
        for s in range(n_sets):
            self.paths.keep(s)
        self._queue = Queue(self.g, self.rhs, self.hk1, self.hk2, self.hn, self.pos)
        self._graph: SearchGraph | None = None

    def _search_graph(self, terrain: np.ndarray, rate: np.ndarray) -> SearchGraph:
        """The :class:`SearchGraph` of these arrays (built again only when they change)."""
        graph = self._graph
        if graph is None or graph.terrain is not terrain or graph.rate is not rate:
            graph = self._graph = SearchGraph(self.width, self.height, terrain, self.obstacle,
                                              rate, self.quantum, self.inf)
        return graph

    def _reset(self, s: int) -> None:
        self.g[s] = self.inf
        self.rhs[s] = self.inf
        self.pos[s] = -1
        self.size[s] = 0
        self.km[s] = 0
        self.rhs[s, self.goal] = 0
        self.paths.keep(s)

    def update(self, terrain: np.ndarray, rate: np.ndarray, changed_cells: np.ndarray,
               vehicle: tuple[float, float], targets: np.ndarray) -> np.ndarray:
        """Repair after the cells in ``changed_cells`` took new terrain and rates; the vehicle
        is at ``vehicle`` and the field must be exact for ``targets``."""
        vx, vy = float(vehicle[0]), float(vehicle[1])
        changed_cells = np.asarray(changed_cells, dtype=np.int64)
        n_sets = self.lower.size
        if changed_cells.size:
            least = rate[:, changed_cells].min(axis=1).tolist()
            for s in range(n_sets):
                if least[s] < self.lower[s]:
                    self.lower[s] = least[s]
                    self._reset(s)
        # the heuristic's slope: below every quantised weight per unit length (rint's half unit)
        slopes = np.maximum(0.0, self.lower * self.quantum - 0.5)
        if self.vehicle is not None:
            ox, oy = self.vehicle
            dx, dy = abs(vx - ox), abs(vy - oy)
            moved = max(dx, dy) + SQRT2M1 * min(dx, dy)
            self.km += np.ceil(slopes * moved).astype(np.int64) + 1
        fresh = (self.size == 0) & (self.g[:, self.goal] != 0)  # seed the goal
        corners = (_corners(changed_cells, self.width) if not fresh.all()
                   else np.zeros(0, dtype=np.int64))
        memo, tails = self.paths.hops, self.paths.tails
        if memo.size and corners.size:  # the hops beside a changed cell read its rates
            forget_hops(memo, tails, self.g, corners)  # (a fresh speed's is empty already)
        key = KeyTerms(vx, vy, slopes, self.rho, self.km)
        self.expansions += int(repair(corners, fresh, np.asarray(targets, dtype=np.int64),
                                      self.goal, self._queue, self.size,
                                      self._search_graph(terrain, rate), key, memo, tails))
        self.vehicle = (vx, vy)
        return self.g


@numba.njit(cache=True)
def _corners(cells: np.ndarray, width: int) -> np.ndarray:  # pragma: no cover - compiled
    """The distinct corner nodes of cells (flat indices j * W + i), ascending."""
    w1 = width + 1
    out = np.empty(4 * cells.size, dtype=np.int64)
    for k in range(cells.size):
        base = (cells[k] // width) * w1 + cells[k] % width
        out[4 * k] = base
        out[4 * k + 1] = base + 1
        out[4 * k + 2] = base + w1
        out[4 * k + 3] = base + w1 + 1
    return np.unique(out)


class CornerDStarLite(CornerGraphPlans):
    """The corner-graph field repaired by D* Lite where the sweep changed the belief
    (``field="incremental"``); the plans are
    :class:`~missionsim.planning.fields.corner_dijkstra.CornerDijkstra`'s, to the bit."""

    def __init__(self, spec: FieldSpec) -> None:
        super().__init__(spec)
        self.state: DStarLiteState | None = None

    def prepare(self, rates: CellRates, quantum: float) -> None:
        super().prepare(rates, quantum)
        spec = self.spec
        lower = rates.rates(np.linspace(0.0, spec.obstacle, 65))[0].min(axis=1)
        rho = math.sqrt(2.0) * spec.sensor_range + 1e-9  # octile radius of the window
        self.state = DStarLiteState(spec.width, spec.height, spec.goal, spec.obstacle, quantum,
                                    lower, rho, int(Q_INF), self.paths)

    def distances(self, cells: CellArrays, changed: np.ndarray | None,
                  vehicle: tuple[float, float], targets: np.ndarray) -> np.ndarray:
        assert self.state is not None and changed is not None, "prepare() comes first"
        self.stamp += 1
        return self.state.update(cells.terrain, cells.rate, changed, vehicle, targets)
