"""Any-angle paths over a Field D* field (compiled): from each point the least step, at a node by
the closed forms of :mod:`missionsim.planning.fields.interpolation`, from a point on a cell edge
along the edge or across an adjacent cell (see :func:`extract_path`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.planning.fields.corner_graph import DX, DY
from missionsim.planning.fields.interpolation import (
    INF,
    SNAP,
    SQRT2,
    TRI,
    cell_cost,
    cell_costs,
    tri_at,
)

numba_cache.install()  # before the first cached kernel: its cache follows its imports


@numba.njit(cache=True)
def _node_step(x, y, g, cc, width, height):  # pragma: no cover - compiled
    """Best step from node (x, y): (value, qx, qy, g at q, has_mid, mx, my); a kind-3 step
    runs along an axis edge to (mx, my) first."""
    w1 = width + 1
    best, qx, qy, gq, mid, mx, my = INF, 0.0, 0.0, INF, False, 0.0, 0.0
    for k in range(8):
        ax, ay, px, py = TRI[k, 0], TRI[k, 1], TRI[k, 2], TRI[k, 3]
        v, kind, t = tri_at(x, y, ax, ay, px, py, g, cc, width, height)
        if kind == 2 and SNAP < t < 1.0 - SNAP and v < best:  # an edge landing: look ahead
            g1, g2 = g[(y + ay) * w1 + x + ax], g[(y + ay + py) * w1 + x + ax + px]
            v += _edge_value(x + ax + px * t, y + ay + py * t, g, cc, width, height) - (
                g1 + t * (g2 - g1))
        if not v < best:
            continue
        best, mid = v, False
        g1, g2 = g[(y + ay) * w1 + x + ax], g[(y + ay + py) * w1 + x + ax + px]
        if kind == 3 or (kind == 2 and t >= 1.0 - SNAP):
            qx, qy, gq = x + ax + px, y + ay + py, g2
            if kind == 3 and t > SNAP:
                t = 1.0 if t >= 1.0 - SNAP else t
                mid, mx, my = True, x + ax * t, y + ay * t
        elif kind == 1 or t <= SNAP:
            qx, qy, gq = x + ax, y + ay, g1
        else:
            qx, qy, gq = x + ax + px * t, y + ay + py * t, g1 + t * (g2 - g1)
    return best, qx, qy, gq, mid, mx, my


@numba.njit(cache=True, inline="always")
def _gf(g, w1, u, v, sw):  # pragma: no cover - compiled
    """g at frame node (u, v), which is (x, y) = (v, u) when ``sw``."""
    return g[u * w1 + v] if sw else g[v * w1 + u]


@numba.njit(cache=True, inline="always")
def _cf(cc, width, height, i, j, sw):  # pragma: no cover - compiled
    return cell_cost(cc, width, height, j, i) if sw else cell_cost(cc, width, height, i, j)


@numba.njit(cache=True)
def _side(pu, pv, au, av, eu, ev, c, ga, gb):  # pragma: no cover - compiled
    """Best step from (pu, pv) across a cell of cost c to its side A + t e, t in [0, 1], g
    interpolated along it: (value, t, g at the landing point)."""
    ru, rv = pu - au, pv - av
    t0, h = ru * eu + rv * ev, abs(ru * ev - rv * eu)
    if not (ga < INF or gb < INF):
        return INF, 0.0, INF
    d = gb - ga
    if not ga < INF or d <= -c:
        t = 1.0
    elif not gb < INF or d >= c:
        t = 0.0
    else:
        t = min(max(t0 - d * h / math.sqrt(c * c - d * d), 0.0), 1.0)
    if t <= SNAP:
        t, gq = 0.0, ga
    elif t >= 1.0 - SNAP:
        t, gq = 1.0, gb
    else:
        gq = ga + t * d
    return c * math.sqrt(h * h + (t - t0) * (t - t0)) + gq, t, gq


@numba.njit(cache=True, inline="always")
def _edge_frame(px, py, cc, width, height):  # pragma: no cover - compiled
    """A point inside a cell edge in a frame where the edge is vertical, u = u0, v in
    (v0, v0 + 1) (``sw``: (u, v) = (y, x)): (sw, pu, pv, u0, v0, cost left, cost right)."""
    sw = py == math.floor(py)
    pu, pv = (py, px) if sw else (px, py)
    u0, v0 = int(pu), int(math.floor(pv))
    return (sw, pu, pv, u0, v0, _cf(cc, width, height, u0 - 1, v0, sw),
            _cf(cc, width, height, u0, v0, sw))


@numba.njit(cache=True)
def _edge_move(k, fr, g, w1):  # pragma: no cover - compiled
    """Move k from an edge point (frame ``fr``): 0, 1 along the edge to an end; 2 + 3 * side + i
    across the cell on that side to its far side, bottom or top (i = 0, 1, 2).
    (value, qx, qy, g at q)."""
    sw, pu, pv, u0, v0, cl, cr = fr
    if k < 2:
        gl = _gf(g, w1, u0, v0 + k, sw)
        val, qu, qv = min(cl, cr) * abs(pv - v0 - k) + gl, float(u0), float(v0 + k)
    else:
        side, i = (k - 2) // 3, (k - 2) % 3
        c = cl if side == 0 else cr
        au, av, eu, ev = (u0 - 1 + 2 * side, v0, 0, 1) if i == 0 else (u0 - 1 + side,
                                                                       v0 + i - 1, 1, 0)
        val, t, gl = INF, 0.0, INF
        if c < INF:
            val, t, gl = _side(pu, pv, au, av, eu, ev, c, _gf(g, w1, au, av, sw),
                               _gf(g, w1, au + eu, av + ev, sw))
        qu, qv = au + eu * t, av + ev * t
    return (val, qv, qu, gl) if sw else (val, qu, qv, gl)


@numba.njit(cache=True)
def _edge_value(px, py, g, cc, width, height):  # pragma: no cover - compiled
    """The value of the best move from an edge point (interpolated g where it lands)."""
    fr = _edge_frame(px, py, cc, width, height)
    best = INF
    for k in range(8):
        best = min(best, _edge_move(k, fr, g, width + 1)[0])
    return best


@numba.njit(cache=True)
def _edge_step(px, py, g, cc, width, height):  # pragma: no cover - compiled
    """Best move from an edge point, a landing inside an edge valued one move ahead:
    (value, qx, qy, g at q)."""
    fr = _edge_frame(px, py, cc, width, height)
    best, qx, qy, gq = INF, 0.0, 0.0, INF
    for k in range(8):
        val, a, b, gl = _edge_move(k, fr, g, width + 1)
        if val < best and (a != math.floor(a) or b != math.floor(b)):
            val += _edge_value(a, b, g, cc, width, height) - gl
        if val < best:
            best, qx, qy, gq = val, a, b, gl
    return best, qx, qy, gq


@numba.njit(cache=True)
def _step(x, y, g, cc, width, height, goal):  # pragma: no cover - compiled
    """Best step from point (x, y): (value, qx, qy, g at q, has_mid, mx, my); value 0 at the
    goal."""
    if x == math.floor(x) and y == math.floor(y):
        if int(y) * (width + 1) + int(x) == goal:
            return 0.0, x, y, 0.0, False, 0.0, 0.0
        return _node_step(int(x), int(y), g, cc, width, height)
    v, qx, qy, gq = _edge_step(x, y, g, cc, width, height)
    return v, qx, qy, gq, False, 0.0, 0.0


@numba.njit(cache=True)
def _fallback(px, py, gp, g, cc, width, height):  # pragma: no cover - compiled
    """Corner-graph step, lowering g: from a node to the neighbour m with g(m) < g(node) least
    w + g(m); from an edge point along it to the better end with g <= gp.  (ok, qx, qy, g)."""
    best, qx, qy, gq = INF, 0.0, 0.0, INF
    if px != math.floor(px) or py != math.floor(py):
        fr = _edge_frame(px, py, cc, width, height)
        for k in range(2):
            v, a, b, ge = _edge_move(k, fr, g, width + 1)
            if ge <= gp and v < best:
                best, qx, qy, gq = v, a, b, ge
        return best < INF, qx, qy, gq
    x, y, w1 = int(px), int(py), width + 1
    for k in range(8):
        mx, my = x + DX[k], y + DY[k]
        if mx < 0 or mx > width or my < 0 or my > height or not g[my * w1 + mx] < gp:
            continue
        i, j = min(x, mx), min(y, my)
        w = SQRT2 * cc[j * width + i] if DX[k] != 0 and DY[k] != 0 else min(
            cell_cost(cc, width, height, i - int(DX[k] == 0), j - int(DY[k] == 0)),
            cell_cost(cc, width, height, i, j))  # an axis edge: the two cells beside it
        if w + g[my * w1 + mx] < best:
            best, qx, qy, gq = w + g[my * w1 + mx], float(mx), float(my), g[my * w1 + mx]
    return best < INF, qx, qy, gq


@numba.njit(cache=True)
def _extract(g, width, height, cc, start, goal, max_points, out):  # pragma: no cover - compiled
    """Fill ``out`` with the path from ``start``: its point count, 0 when the start is
    unreachable, -1 when stuck or out of room."""
    x, y = float(start % (width + 1)), float(start // (width + 1))
    gcur = g[start]
    if not gcur < INF:
        return 0
    out[0, 0], out[0, 1] = x, y
    k = 1
    v, qx, qy, gq, mid, mx, my = _step(x, y, g, cc, width, height, goal)
    while v > 0.0:
        if k + 2 > out.shape[0]:
            return -1
        if k <= max_points:
            nxt = _step(qx, qy, g, cc, width, height, goal)
            if nxt[0] < v - 1e-12 * (1.0 + v):  # the step value drops: take it
                if mid:
                    out[k, 0], out[k, 1] = mx, my
                    k += 1
                out[k, 0], out[k, 1] = qx, qy
                k += 1
                x, y, gcur = qx, qy, gq
                v, qx, qy, gq, mid, mx, my = nxt
                continue
        ok, x, y, gcur = _fallback(x, y, gcur, g, cc, width, height)
        if not ok:
            return -1
        out[k, 0], out[k, 1] = x, y
        k += 1
        v, qx, qy, gq, mid, mx, my = _step(x, y, g, cc, width, height, goal)
    return k


@numba.njit(cache=True)
def _extract_many(g, width, height, cc, speed, start, goal, max_points):  # pragma: no cover
    """Paths of every (speed[i], start[i]): all points (K, 2), offsets (n + 1,), and the first
    failing i (-1 if none)."""
    scratch = np.empty((2 * max_points + g.shape[1] + 4, 2))
    out = np.empty((16 * start.size + 16, 2))
    offs = np.zeros(start.size + 1, dtype=np.int64)
    used = 0
    for i in range(start.size):
        k = _extract(g[speed[i]], width, height, cc[speed[i]], start[i], goal, max_points,
                     scratch)
        if k <= 0:
            return out[:used], offs, i
        if used + k > out.shape[0]:
            grown = np.empty((2 * (used + k), 2))
            grown[:used] = out[:used]
            out = grown
        out[used:used + k] = scratch[:k]
        used += k
        offs[i + 1] = used
    return out[:used], offs, -1


def extract_paths(g: np.ndarray, width: int, height: int, cc: np.ndarray, speed: np.ndarray,
                  start: np.ndarray, goal: int, max_points: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The paths of many starts at once: ``speed[i]`` picks the field row ``g[speed[i]]`` for
    ``start[i]``; ``cc`` is :func:`cell_costs`.  Returns the points of all paths, one after the
    other, and their offsets (path i is ``points[offs[i]:offs[i + 1]]``)."""
    pts, offs, bad = _extract_many(g, int(width), int(height), cc, speed, start, int(goal),
                                   int(max_points))
    if bad >= 0:
        raise RuntimeError(f"Field D* path extraction from node {start[bad]} got stuck")
    return pts, offs


def extract_path(g_s: np.ndarray, width: int, height: int, terrain: np.ndarray, obstacle: float,
                 rate_s: np.ndarray, start_node: int, goal_node: int,
                 max_points: int) -> np.ndarray:
    """The Field D* path from ``start_node`` to ``goal_node`` over the field ``g_s`` (N,): (K, 2)
    points, nodes or points on cell edges (compiled).

    From each point it takes the least step: the module's closed forms at a node; from an
    edge point along the edge, or across an adjacent cell to a point of another side.  A
    landing inside an edge is valued one step ahead rather than by its interpolated g, which is
    optimistic next to blocked or dear cells.  A step is taken when that value drops,
    v(q) < v(p) (v = g at a node); otherwise, and once the path has ``max_points`` points, a
    corner-graph step, which lowers g strictly.  ValueError if the start cannot reach the goal.
    """
    g = np.ascontiguousarray(np.reshape(g_s, (1, -1)), dtype=float)
    if not g[0, start_node] < INF:
        raise ValueError(f"node {start_node} cannot reach the goal on this field")
    return extract_paths(g, width, height, cell_costs(terrain, obstacle, rate_s),
                         np.zeros(1, np.int64), np.array([start_node], np.int64), goal_node,
                         max_points)[0]
