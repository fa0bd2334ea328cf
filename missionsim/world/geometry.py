"""Exact traversal of straight segments through the grid, and the costs of a polyline (docs/reference.md §2.2).

A segment is split at every cell boundary it crosses.  A piece inside a cell takes that cell's
terrain; a piece lying on the shared edge of two cells takes the smaller terrain of the two, so a
path may run along an obstacle's edge when the cell on the other side is free.  A piece of length
l and terrain te driven at speed v costs time l/v, terrain te*l, and applies the load L(te, v)
for l/v seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from missionsim import numba_cache

numba_cache.install()  # before the first cached kernel: its cache follows its imports

#: Pieces shorter than this are dropped: a segment through a cell corner would otherwise yield a
#: zero-length sliver assigned to one of the two cells that merely touch the corner.
MIN_PIECE = 1e-9
#: How close to an integer a coordinate must be to count as lying on a grid line.
ON_LINE = 1e-9


def load(terrain: np.ndarray | float, speed: np.ndarray | float) -> np.ndarray:
    """The paper's load L(te, v) = 50 (v te^0.2 + te v^0.5) (AIAA 2011-6294 eq. 14)."""
    te = np.asarray(terrain, dtype=float)
    v = np.asarray(speed, dtype=float)
    return 50.0 * (v * te ** 0.2 + te * np.sqrt(v))


@dataclass(frozen=True)
class Traversal:
    """Pieces of a batch of segments, padded to a common count (padding has length 0).

    ``length[k, m]`` is the length of piece m of segment k; ``cell_a``/``cell_b`` the flat cell
    indices (``j * W + i``) the piece lies in (``cell_b`` = -1) or between (an edge piece).
    """

    length: np.ndarray
    cell_a: np.ndarray
    cell_b: np.ndarray

    def terrain(self, terrain_flat: np.ndarray) -> np.ndarray:
        """Terrain of each piece under a flat terrain array (shared-edge rule: the smaller)."""
        ta = terrain_flat[self.cell_a]
        tb = np.where(self.cell_b >= 0, terrain_flat[np.maximum(self.cell_b, 0)], np.inf)
        return np.minimum(ta, tb)

    def enters_obstacle(self, blocked: np.ndarray | Callable[[np.ndarray], np.ndarray]
                        ) -> np.ndarray:
        """Per segment: whether any piece of positive length lies in, or only beside, obstacles.

        ``blocked`` is a flat bool array over the cells, or a function of flat cell indices.
        """
        lookup = blocked if callable(blocked) else (lambda cells: blocked[cells])
        a = lookup(self.cell_a)
        b = np.where(self.cell_b >= 0, lookup(np.maximum(self.cell_b, 0)), True)
        inside = self.cell_b < 0
        bad = np.where(inside, a, a & b) & (self.length > 0)
        return np.asarray(bad.any(axis=1))


def traverse(p0: np.ndarray, p1: np.ndarray, width: int, height: int) -> Traversal:
    """Split segments ``p0[k] -> p1[k]`` exactly at the cell boundaries (compiled, batched).

    ``p0`` and ``p1`` are (n, 2) arrays (``p0`` may be a single (2,) point shared by all).  Points
    must lie inside the map, [0, W] x [0, H].  Same numbers as :func:`traverse_reference`.
    """
    # contiguous and writable, whatever was given (a read-only view would compile a second
    # signature of the kernel)
    p1 = np.require(np.atleast_2d(np.asarray(p1, dtype=float)), requirements=["C", "W"])
    p0 = np.require(np.broadcast_to(np.asarray(p0, dtype=float), p1.shape), requirements=["C", "W"])
    length, cell_a, cell_b = traverse_kernel(p0, p1, width, height, MIN_PIECE, ON_LINE)
    return Traversal(length=length, cell_a=cell_a, cell_b=cell_b)


@numba.njit(cache=True, inline="always")
def _insertion_sort(a, n):  # pragma: no cover - compiled
    for i in range(1, n):
        v = a[i]
        j = i - 1
        while j >= 0 and a[j] > v:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = v


@numba.njit(cache=True)
def traverse_kernel(p0: np.ndarray, p1: np.ndarray, width: int, height: int, min_piece: float, on_line: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    n = p1.shape[0]
    counts = np.zeros(2, dtype=np.int64)
    for axis in range(2):
        best = 0.0
        for r in range(n):
            lo = min(p0[r, axis], p1[r, axis])
            hi = max(p0[r, axis], p1[r, axis])
            best = max(best, math.ceil(hi) - (math.floor(lo) + 1.0))
        counts[axis] = int(best)
    m = 1 + counts[0] + counts[1]
    length = np.zeros((n, m))
    cell_a = np.zeros((n, m), dtype=np.int64)
    cell_b = np.full((n, m), -1, dtype=np.int64)
    ts = np.empty(m + 1)
    for r in range(n):
        x0, y0 = p0[r, 0], p0[r, 1]
        dx, dy = p1[r, 0] - x0, p1[r, 1] - y0
        ts[0] = 0.0
        ts[1] = 1.0
        w = 2
        for axis in range(2):
            a0 = p0[r, axis]
            d = p1[r, axis] - a0
            lo = min(a0, p1[r, axis])
            hi = max(a0, p1[r, axis])
            first = math.floor(lo) + 1.0
            for j in range(counts[axis]):
                k = first + j
                ts[w] = (k - a0) / d if (k < hi and d != 0.0) else 1.0
                w += 1
        t = ts
        _insertion_sort(t, w)  # a dozen nearly sorted values: no allocation
        seg = math.hypot(dx, dy)
        on_v = dx == 0.0 and abs(x0 - np.rint(x0)) < on_line
        on_h = dy == 0.0 and abs(y0 - np.rint(y0)) < on_line
        for q in range(m):
            piece = (t[q + 1] - t[q]) * seg
            length[r, q] = piece if piece > min_piece else 0.0
            tm = 0.5 * (t[q + 1] + t[q])
            ci = int(min(max(math.floor(x0 + tm * dx), 0.0), width - 1.0))
            cj = int(min(max(math.floor(y0 + tm * dy), 0.0), height - 1.0))
            if on_v:
                X = int(np.rint(x0))
                left = cj * width + X - 1 if X - 1 >= 0 else -1
                right = cj * width + X if X < width else -1
                cell_a[r, q] = left if left >= 0 else right
                cell_b[r, q] = right if left >= 0 else -1
            elif on_h:
                Y = int(np.rint(y0))
                below = (Y - 1) * width + ci if Y - 1 >= 0 else -1
                above = Y * width + ci if Y < height else -1
                cell_a[r, q] = below if below >= 0 else above
                cell_b[r, q] = above if below >= 0 else -1
            else:
                cell_a[r, q] = cj * width + ci
    return length, cell_a, cell_b


@numba.njit(cache=True)
def leg_pieces(x0: float, y0: float, x1: float, y1: float, width: int, height: int,
               terrain: np.ndarray, speed: float, min_piece: float, on_line: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """The pieces of positive length of the one segment (x0, y0) -> (x1, y1) driven at
    ``speed`` over the flat ``terrain``: their lengths, terrains (:meth:`Traversal.terrain`),
    durations and loads (:func:`load`), in one call (the numbers of those functions)."""
    p0 = np.empty((1, 2))
    p1 = np.empty((1, 2))
    p0[0, 0], p0[0, 1], p1[0, 0], p1[0, 1] = x0, y0, x1, y1
    length, cell_a, cell_b = traverse_kernel(p0, p1, width, height, min_piece, on_line)
    n = 0
    for q in range(length.shape[1]):
        if length[0, q] > 0:
            n += 1
    lengths = np.empty(n)
    terrains = np.empty(n)
    durations = np.empty(n)
    loads = np.empty(n)
    root = math.sqrt(speed)
    k = 0
    for q in range(length.shape[1]):
        piece = length[0, q]
        if not piece > 0:
            continue
        te = terrain[cell_a[0, q]]
        b = cell_b[0, q]
        if b >= 0 and terrain[b] < te:  # np.minimum of the two (no NaN terrain)
            te = terrain[b]
        lengths[k] = piece
        terrains[k] = te
        durations[k] = piece / speed
        loads[k] = 50.0 * (speed * te ** 0.2 + te * root)
        k += 1
    return lengths, terrains, durations, loads


def traverse_reference(p0: np.ndarray, p1: np.ndarray, width: int, height: int) -> Traversal:
    """The plain numpy version of :func:`traverse`."""
    p1 = np.atleast_2d(np.asarray(p1, dtype=float))
    p0 = np.broadcast_to(np.asarray(p0, dtype=float), p1.shape)
    n = p1.shape[0]
    d = p1 - p0
    ts = [np.zeros((n, 1)), np.ones((n, 1))]
    for axis in (0, 1):
        lo = np.minimum(p0[:, axis], p1[:, axis])
        hi = np.maximum(p0[:, axis], p1[:, axis])
        first = np.floor(lo) + 1.0
        count = int(np.max(np.ceil(hi) - first, initial=0.0)) if n else 0
        if count <= 0:
            continue
        k = first[:, None] + np.arange(count)[None, :]
        valid = (k < hi[:, None]) & (d[:, axis, None] != 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (k - p0[:, axis, None]) / d[:, axis, None]
        ts.append(np.where(valid, t, 1.0))
    t = np.sort(np.concatenate(ts, axis=1), axis=1)
    seg_len = np.hypot(d[:, 0], d[:, 1])
    length = (t[:, 1:] - t[:, :-1]) * seg_len[:, None]
    tm = 0.5 * (t[:, 1:] + t[:, :-1])
    mx = p0[:, 0, None] + tm * d[:, 0, None]
    my = p0[:, 1, None] + tm * d[:, 1, None]
    on_v = (d[:, 0] == 0) & (np.abs(p0[:, 0] - np.round(p0[:, 0])) < ON_LINE)
    on_h = (d[:, 1] == 0) & (np.abs(p0[:, 1] - np.round(p0[:, 1])) < ON_LINE)
    ci = np.clip(np.floor(mx), 0, width - 1).astype(np.int64)
    cj = np.clip(np.floor(my), 0, height - 1).astype(np.int64)
    cell_a = cj * width + ci
    cell_b = np.full_like(cell_a, -1)
    # pieces on a vertical grid line x = X: between cells (X-1, j) and (X, j)
    if on_v.any():
        X = np.round(p0[on_v, 0]).astype(np.int64)[:, None]
        j = cj[on_v]
        left = np.where(X - 1 >= 0, j * width + X - 1, -1)
        right = np.where(X < width, j * width + X, -1)
        cell_a[on_v] = np.where(left >= 0, left, right)
        cell_b[on_v] = np.where(left >= 0, right, -1)
    if on_h.any():
        Y = np.round(p0[on_h, 1]).astype(np.int64)[:, None]
        i = ci[on_h]
        below = np.where(Y - 1 >= 0, (Y - 1) * width + i, -1)
        above = np.where(Y < height, Y * width + i, -1)
        cell_a[on_h] = np.where(below >= 0, below, above)
        cell_b[on_h] = np.where(below >= 0, above, -1)
    length = np.where(length > MIN_PIECE, length, 0.0)
    return Traversal(length=length, cell_a=cell_a, cell_b=cell_b)


@dataclass(frozen=True)
class Profile:
    """Pieces of a polyline in driving order: length, terrain, and the speed on each."""

    length: np.ndarray
    terrain: np.ndarray
    speed: np.ndarray

    @property
    def duration(self) -> np.ndarray:
        return self.length / self.speed

    @property
    def load(self) -> np.ndarray:
        return load(self.terrain, self.speed)

    @property
    def time(self) -> float:
        return float(self.duration.sum())

    @property
    def terrain_cost(self) -> float:
        return float((self.terrain * self.length).sum())

    @property
    def path_length(self) -> float:
        return float(self.length.sum())


def polyline_profile(points: np.ndarray, terrain: np.ndarray, speed: float | np.ndarray) -> Profile:
    """Exact pieces of a polyline over a (H, W) terrain, driven at ``speed`` (one per segment)."""
    pts = np.asarray(points, dtype=float)
    h, w = terrain.shape
    tr = traverse(pts[:-1], pts[1:], w, h)
    te = tr.terrain(terrain.ravel())
    v = np.broadcast_to(np.asarray(speed, dtype=float).reshape(-1, 1), tr.length.shape)
    keep = tr.length > 0
    return Profile(length=tr.length[keep], terrain=te[keep], speed=v[keep])
