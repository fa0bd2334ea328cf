"""The implicit 8-connected corner graph: its edges, quantised weights and canonical next hops
(compiled, numba ``cache=True``).

No edge list is stored: an edge's cell, length and weight are derived from the node and one of
eight directions, and a cell's weight and drive *rates* (per unit length) come from per-cell
arrays.  This keeps a 1024 x 1024 map within a few arrays of the map's size.

Conventions shared by every corner-graph kernel (:mod:`~missionsim.planning.fields.corner_dijkstra`,
:mod:`~missionsim.planning.fields.dstar_lite`, :mod:`missionsim.planning.profiles`) and by the
explicit reference (:mod:`missionsim.planning.fields.reference`):

- directions k = 0..7 are (dx, dy) = (-1,-1), (0,-1), (1,-1), (-1,0), (1,0), (-1,1), (0,1),
  (1,1): neighbour node indices ascend with k, so "first minimum" = "lowest node index";
- a diagonal runs through its cell; an axis edge takes the smaller-terrain cell beside it (the
  first one on a tie), and is blocked when that terrain is at or above the obstacle threshold;
- the quantised weight of an edge is max(1, rint(length * rate[cell] * quantum)), quantum a power
  of two fixed per mission (:func:`quantum_for`), so distances are exact integers whatever order
  an algorithm relaxes edges in, and the path from a node always steps to the neighbour m
  minimising w(n, m) + g(m), ties going to the lowest node index (:func:`next_hop`).  Any correct
  shortest-path algorithm therefore yields the same paths.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from missionsim import numba_cache

numba_cache.install()  # before the first cached kernel: its cache follows its imports

#: Path sums of quantised weights stay below this, so float64 holds them exactly too.
EXACT = 2.0 ** 52
#: Quantised weight of a blocked edge (and distance of an unreachable node).
Q_INF = np.int64(2 ** 62)


def quantum_for(max_weight: float, n_nodes: int) -> float:
    """The largest power of two q such that a path through every node, each edge weighing
    ``max_weight``, still sums below 2^52 once quantised to integer units of 1/q."""
    bound = max(float(max_weight), 1e-300) * max(n_nodes, 2)
    return float(2.0 ** math.floor(math.log2(EXACT / bound)))


DX = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
DY = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True, inline="always")
def edge(n: int, k: int, width: int, height: int, terrain: np.ndarray,
         obstacle: float) -> tuple[int, int, float]:  # pragma: no cover - compiled
    """(neighbour, cell, length) of the edge from node n in direction k; neighbour -1 when it
    leaves the map, cell -1 when the edge is blocked."""
    w1 = width + 1
    x = n % w1
    y = n // w1
    m = neighbour(x, y, k, width, height)
    if m < 0:
        return -1, -1, 0.0
    c = edge_cell(x, y, DX[k], DY[k], width, height, terrain, obstacle)
    return m, c, (SQRT2 if DX[k] != 0 and DY[k] != 0 else 1.0)


@numba.njit(cache=True, inline="always")
def neighbour(x: int, y: int, k: int, width: int, height: int) -> int:  # pragma: no cover - compiled
    """The node one step in direction k from node (x, y); -1 off the map."""
    mx = x + DX[k]
    my = y + DY[k]
    if mx < 0 or mx > width or my < 0 or my > height:
        return -1
    return my * (width + 1) + mx


@numba.njit(cache=True, inline="always")
def qweight(length: float, rate: float, quantum: float) -> np.int64:  # pragma: no cover - compiled
    """The quantised weight max(1, rint(length * rate * quantum)) of an edge."""
    q = np.rint(length * rate * quantum)
    return max(np.int64(q), np.int64(1))


@numba.njit(cache=True, inline="always")
def edge_cell(x: int, y: int, dx: int, dy: int, width: int, height: int, terrain: np.ndarray,
              obstacle: float) -> int:  # pragma: no cover - compiled
    """The cell of the in-map edge from node (x, y) in direction (dx, dy), -1 when blocked
    (the rule of :func:`edge`)."""
    if dx != 0 and dy != 0:
        c = min(y, y + dy) * width + min(x, x + dx)
        return -1 if terrain[c] >= obstacle else c
    if dy == 0:  # along a horizontal grid line: the cells below and above it
        i = min(x, x + dx)
        a = (y - 1) * width + i if y >= 1 else -1
        b = y * width + i if y < height else -1
    else:  # along a vertical grid line: the cells left and right of it
        j = min(y, y + dy)
        a = j * width + x - 1 if x >= 1 else -1
        b = j * width + x if x < width else -1
    c = -1
    best = np.inf
    for cell in (a, b):  # the smaller terrain, the first on a tie (NaN never wins)
        if cell >= 0 and terrain[cell] < best:
            best = terrain[cell]
            c = cell
    return -1 if best >= obstacle else c


@numba.njit(cache=True)
def next_hop(u: int, dist_s: np.ndarray, width: int, height: int, terrain: np.ndarray,
             obstacle: float, rate_s: np.ndarray, quantum: float, inf: int | np.integer
             ) -> tuple[int, int, float]:  # pragma: no cover
    """The canonical next hop from u: argmin_m w(u, m) + g(m), ties to the lowest m.
    Returns (m, cell, length); m = -1 at the goal or when u is unreachable."""
    if dist_s[u] == 0 or dist_s[u] >= inf:
        return -1, -1, 0.0
    best = inf
    bm = -1
    bc = -1
    bl = 0.0
    w1 = width + 1
    x = u % w1
    y = u // w1
    for k in range(8):  # the edges of :func:`edge`, with the node's coordinates computed once
        m = neighbour(x, y, k, width, height)
        if m < 0 or dist_s[m] >= inf:
            continue
        dx = DX[k]
        dy = DY[k]
        c = edge_cell(x, y, dx, dy, width, height, terrain, obstacle)
        if c < 0:
            continue
        length = SQRT2 if dx != 0 and dy != 0 else 1.0
        v = qweight(length, rate_s[c], quantum) + dist_s[m]
        if v < best:
            best = v
            bm = m
            bc = c
            bl = length
    return bm, bc, bl
