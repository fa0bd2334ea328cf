"""Field D*'s interpolated step across a cell: the closed forms every Field D* kernel shares
(docs/reference.md §2.4 step 3, the interpolation option).

Field D* (D. Ferguson, A. Stentz, "Using interpolation to improve path planning: the Field D*
algorithm", J. Field Robotics 23(2), 2006) lets a path cross a cell to any point of a side, the
cost-to-go there interpolated linearly between the side's two nodes.  Numbering follows
:mod:`missionsim.planning.fields.corner_graph`; ``rate[s, c]`` is the cost per unit length through cell c
at speed s, a blocked cell costs +inf, a piece along a shared edge the smaller of its cells'.

Triangle (s, s1, s2) of node s: s1 = s + a (a an axis step), s2 = s1 + p (p perpendicular to
a), in cell c; the edge s-s1 also borders cell b (none on the map border).  In the frame
s = (0, 0), s1 = (1, 0), s2 = (1, 1) the cost from s is the least of

- ``m + g1``: along s-s1 at m = min(c, b);
- ``min_y c sqrt(1 + y^2) + (1 - y) g1 + y g2``: for f = g1 - g2 in (0, c / sqrt 2) at
  y = f / sqrt(c^2 - f^2), worth ``g1 + sqrt(c^2 - f^2)``; ``c + g1`` for f <= 0 and the
  diagonal ``c sqrt 2 + g2`` for larger f;
- ``min_x m x + c sqrt((1 - x)^2 + 1) + g2`` (along s-s1 to (x, 0), then to s2), for
  m < c / sqrt 2 at 1 - x = m / sqrt(c^2 - m^2), worth ``g2 + m + sqrt(c^2 - m^2)``.

These are the paper's closed forms, all three kept (the paper picks one per case).  The field is
their least value over the 8 triangles.  A value exceeds the g it interpolates from wherever that
g has weight, so it is settled like Dijkstra's, in increasing g.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from missionsim import numba_cache

numba_cache.install()  # before the first cached kernel: its cache follows its imports

SQRT2 = math.sqrt(2.0)
#: The 8 triangles of a node: the axis step (ax, ay) to s1, then (px, py) on to s2.
TRI = np.array([[1, 0, 0, 1], [1, 0, 0, -1], [-1, 0, 0, 1], [-1, 0, 0, -1],
                [0, 1, 1, 0], [0, 1, -1, 0], [0, -1, 1, 0], [0, -1, -1, 0]], dtype=np.int64)
#: Interpolation parameters within this of 0 or 1 land on the node.
SNAP = 1e-9
INF = np.inf


def cell_costs(terrain: np.ndarray, obstacle: float, rate: np.ndarray) -> np.ndarray:
    """(S, W*H) cost per unit length of each cell, +inf where it is blocked."""
    blocked = np.asarray(terrain, dtype=float).ravel()[None, :] >= obstacle
    return np.ascontiguousarray(np.where(blocked, INF, np.atleast_2d(rate).astype(float)))


@numba.njit(cache=True, inline="always")
def _tri(g1, g2, c, b):  # pragma: no cover - compiled
    """(value, kind, t) across one triangle: kind 1 along s-s1; 2 to (1, t); 3 along s-s1 to
    (t, 0), then to s2."""
    m = min(c, b)
    best, kind, t = INF, 0, 0.0
    if m < INF and g1 < INF:
        best, kind = m + g1, 1
    if c < INF:
        v, y = c * SQRT2 + g2, 1.0
        if g1 < INF:
            f = g1 - g2  # -inf when g2 is not known (yet)
            if not f > 0.0:
                v, y = c + g1, 0.0
            elif 2.0 * f * f < c * c:
                r = math.sqrt(c * c - f * f)
                v, y = g1 + r, f / r
        if v < best:
            best, kind, t = v, 2, y
        if g2 < INF and 2.0 * m * m < c * c:
            r = math.sqrt(c * c - m * m)
            if g2 + m + r < best:
                best, kind, t = g2 + m + r, 3, 1.0 - m / r
    return best, kind, t


@numba.njit(cache=True, inline="always")
def cell_cost(cc: np.ndarray, width: int, height: int, i: int, j: int) -> float:  # pragma: no cover - compiled
    if i < 0 or i >= width or j < 0 or j >= height:
        return INF
    return cc[j * width + i]


@numba.njit(cache=True, inline="always")
def tri_at(x: int, y: int, ax: int, ay: int, px: int, py: int, g: np.ndarray,
           cc: np.ndarray, width: int, height: int) -> tuple[float, int, float]:  # pragma: no cover - compiled
    """_tri of the triangle (a, p) of node (x, y); +inf off the map."""
    x2, y2 = x + ax + px, y + ay + py
    if x2 < 0 or x2 > width or y2 < 0 or y2 > height:
        return INF, 0, 0.0
    c = cc[(y + min(0, ay + py)) * width + x + min(0, ax + px)]
    b = cell_cost(cc, width, height, x + min(0, ax - px), y + min(0, ay - py))
    w1 = width + 1
    return _tri(g[(y + ay) * w1 + x + ax], g[y2 * w1 + x2], c, b)


@numba.njit(cache=True, inline="always")
def through(x: int, y: int, ex: int, ey: int, g: np.ndarray, cc: np.ndarray, width: int,
            height: int) -> float:  # pragma: no cover - compiled
    """The least value at node (x, y) of its two triangles through its neighbour (x, y) + e."""
    if ex == 0 or ey == 0:  # the neighbour is s1 of the triangles (e, +-perp)
        v1 = tri_at(x, y, ex, ey, ey, ex, g, cc, width, height)[0]
        v2 = tri_at(x, y, ex, ey, -ey, -ex, g, cc, width, height)[0]
    else:  # the neighbour is s2 of ((ex, 0), (0, ey)) and ((0, ey), (ex, 0))
        v1 = tri_at(x, y, ex, 0, 0, ey, g, cc, width, height)[0]
        v2 = tri_at(x, y, 0, ey, ex, 0, g, cc, width, height)[0]
    return min(v1, v2)
