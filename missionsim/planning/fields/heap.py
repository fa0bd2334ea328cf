"""The priority queues of the cost-to-go searches (compiled, numba ``cache=True``).

- a 4-ary min-heap of (key, value) pairs with lazy deletion (:func:`heap4_push`,
  :func:`heap4_pop`): Dijkstra on the corner graph, the Field D* field and its repair;
- an indexed binary min-heap on (k1, k2) keys whose entries can be changed and removed
  (:func:`heap_set`, :func:`heap_remove`; ``pos[u]`` is node u's slot, -1 when not queued): the
  D* Lite queue.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from missionsim import numba_cache

numba_cache.install()  # before the first cached kernel: its cache follows its imports

# ---- a 4-ary min-heap ---------------------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def heap4_push(keys: np.ndarray, vals: np.ndarray, size: int, key: float, val: int) -> int:  # pragma: no cover - compiled
    """Push onto a 4-ary min-heap (the hole moves up; no swaps)."""
    i = size
    while i > 0:
        parent = (i - 1) >> 2
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        vals[i] = vals[parent]
        i = parent
    keys[i] = key
    vals[i] = val
    return size + 1


@numba.njit(cache=True, inline="always")
def heap4_pop(keys: np.ndarray, vals: np.ndarray, size: int) -> tuple[Any, Any, int]:  # pragma: no cover - compiled
    """Pop the least key of a 4-ary min-heap: (key, value, new size)."""
    top_key = keys[0]
    top_val = vals[0]
    size -= 1
    key = keys[size]
    val = vals[size]
    i = 0
    while True:
        child = 4 * i + 1
        if child >= size:
            break
        best = child
        best_key = keys[child]
        for j in range(child + 1, min(child + 4, size)):
            if keys[j] < best_key:
                best_key = keys[j]
                best = j
        if key <= best_key:
            break
        keys[i] = best_key
        vals[i] = vals[best]
        i = best
    keys[i] = key
    vals[i] = val
    return top_key, top_val, size


# ---- an indexed binary min-heap on (k1, k2) keys ------------------------------------------------

@numba.njit(cache=True, inline="always")
def _less(hk1, hk2, i, j):  # pragma: no cover - compiled
    return hk1[i] < hk1[j] or (hk1[i] == hk1[j] and hk2[i] < hk2[j])


@numba.njit(cache=True)
def _swap(hk1, hk2, hn, pos, i, j):  # pragma: no cover - compiled
    hk1[i], hk1[j] = hk1[j], hk1[i]
    hk2[i], hk2[j] = hk2[j], hk2[i]
    hn[i], hn[j] = hn[j], hn[i]
    pos[hn[i]] = i
    pos[hn[j]] = j


@numba.njit(cache=True)
def _sift_up(hk1, hk2, hn, pos, i):  # pragma: no cover - compiled
    while i > 0:
        p = (i - 1) // 2
        if not _less(hk1, hk2, i, p):
            break
        _swap(hk1, hk2, hn, pos, i, p)
        i = p


@numba.njit(cache=True)
def _sift_down(hk1, hk2, hn, pos, size, i):  # pragma: no cover - compiled
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        c = left
        if left + 1 < size and _less(hk1, hk2, left + 1, left):
            c = left + 1
        if not _less(hk1, hk2, c, i):
            break
        _swap(hk1, hk2, hn, pos, i, c)
        i = c


@numba.njit(cache=True)
def heap_set(hk1: np.ndarray, hk2: np.ndarray, hn: np.ndarray, pos: np.ndarray, size: int,
             u: int, k1: int, k2: int) -> int:  # pragma: no cover - compiled
    """Insert u or change its key; returns the new size."""
    i = pos[u]
    if i < 0:
        i = size
        hn[i] = u
        pos[u] = i
        hk1[i] = k1
        hk2[i] = k2
        _sift_up(hk1, hk2, hn, pos, i)
        return size + 1
    hk1[i] = k1
    hk2[i] = k2
    _sift_up(hk1, hk2, hn, pos, i)
    _sift_down(hk1, hk2, hn, pos, size, pos[u])
    return size


@numba.njit(cache=True)
def heap_remove(hk1: np.ndarray, hk2: np.ndarray, hn: np.ndarray, pos: np.ndarray, size: int,
                u: int) -> int:  # pragma: no cover - compiled
    i = pos[u]
    if i < 0:
        return size
    last = size - 1
    if i != last:
        _swap(hk1, hk2, hn, pos, i, last)
    pos[u] = -1
    size = last
    if i < size:
        moved = hn[i]
        _sift_up(hk1, hk2, hn, pos, i)
        _sift_down(hk1, hk2, hn, pos, size, pos[moved])
    return size
