"""Compiled inner loops of the planner (numba, cached), each with a plain reference beside it.

- :func:`dijkstra_many`: goal-rooted Dijkstra on one CSR graph under several integer weight
  vectors (one per speed) in a single call; reference: ``scipy.sparse.csgraph.dijkstra``
  (:meth:`missionsim.planning.costtogo.CornerGraph.reference_distances`).
- :func:`plan_profiles`: walk every (candidate, speed) plan s -> s' -> goal along the canonical
  next hops, summing time and terrain and binning the damage drive into health ticks; reference:
  :meth:`missionsim.planning.step.Planner.profiles_reference`.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _heap_push(keys, vals, size, key, val):  # pragma: no cover - compiled
    i = size
    keys[i] = key
    vals[i] = val
    while i > 0:
        parent = (i - 1) // 2
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        vals[parent], vals[i] = vals[i], vals[parent]
        i = parent
    return size + 1


@numba.njit(cache=True)
def _heap_pop(keys, vals, size):  # pragma: no cover - compiled
    key = keys[0]
    val = vals[0]
    size -= 1
    keys[0] = keys[size]
    vals[0] = vals[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and keys[left + 1] < keys[left]:
            child = left + 1
        if keys[i] <= keys[child]:
            break
        keys[child], keys[i] = keys[i], keys[child]
        vals[child], vals[i] = vals[i], vals[child]
        i = child
    return key, val, size


@numba.njit(cache=True)
def dijkstra_many(indptr, indices, csr_edge, qweight, source, inf):  # pragma: no cover - compiled
    """Exact integer distances to ``source`` under each row of ``qweight`` (S, E).

    ``csr_edge[k]`` is the edge id of CSR entry k; a weight >= ``inf`` is no edge.  The graph is
    symmetric (both directions stored).  Returns dist (S, N), ``inf`` where unreachable.
    """
    n_sets = qweight.shape[0]
    n = indptr.size - 1
    dist = np.full((n_sets, n), inf, dtype=np.int64)
    cap = indices.size + n + 1
    keys = np.empty(cap, dtype=np.int64)
    vals = np.empty(cap, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    for s in range(n_sets):
        done[:] = False
        d = dist[s]
        w = qweight[s]
        d[source] = 0
        size = _heap_push(keys, vals, 0, 0, source)
        while size > 0:
            key, u, size = _heap_pop(keys, vals, size)
            if done[u]:
                continue
            done[u] = True
            for k in range(indptr[u], indptr[u + 1]):
                wk = w[csr_edge[k]]
                if wk >= inf:
                    continue
                v = indices[k]
                alt = key + wk
                if alt < d[v]:
                    d[v] = alt
                    size = _heap_push(keys, vals, size, alt, v)
    return dist


@numba.njit(cache=True)
def next_hop(u, dist_s, indptr, indices, csr_edge, qweight_s, inf):  # pragma: no cover - compiled
    """The canonical next hop from u: argmin_m w(u, m) + g(m), ties to the lowest m (CSR columns
    ascend).  Returns (m, edge id), or (-1, -1) at the goal or when u is unreachable."""
    if dist_s[u] == 0 or dist_s[u] >= inf:
        return -1, -1
    best = inf
    bm = -1
    be = -1
    for k in range(indptr[u], indptr[u + 1]):
        e = csr_edge[k]
        w = qweight_s[e]
        m = indices[k]
        if w >= inf or dist_s[m] >= inf:
            continue
        c = w + dist_s[m]
        if c < best:
            best = c
            bm = m
            be = e
    return bm, be


@numba.njit(cache=True)
def _bin(out, row, tick, tau, acc, dur, drv, dt):  # pragma: no cover - compiled
    """Add a piece (duration, drive) that starts at ``tau`` in tick ``tick`` to the tick bins."""
    while dur > 0.0:
        room = (tick + 1) * dt - tau
        if dur <= room:
            acc += drv
            tau += dur
            break
        frac = room / dur
        part = drv * frac
        out[row, tick] = acc + part
        drv -= part
        dur -= room
        tick += 1
        tau = tick * dt
        acc = 0.0
    return tick, tau, acc


@numba.njit(cache=True)
def plan_profiles(dist, indptr, indices, csr_edge, qweight, inf, edge_len, edge_te, edge_drive,
                  speeds, cand_nodes, first_len, first_te, first_drive, phase, partial,
                  dt):  # pragma: no cover - compiled
    """Time T, terrain D and per-tick drives of every plan s -> s' -> goal.

    Pairs are laid out speed-major: pair p = s * n + c.  Pairs whose field ``dist`` is
    ``inf`` (the goal unreachable on the belief) get T = +inf.  The path from s' follows the
    canonical next hops.  ``first_drive[s, c, m]`` is the drive of piece m of the segment
    s -> s'.  Returns (T (S*n,), D (S*n,), n_ticks (S*n,), drives (S*n, H)) where drives[p, t]
    is the drive of tick t counted from the last tick boundary, whose first entry includes
    ``partial``.
    """
    n_sets = speeds.size
    n = cand_nodes.size
    m1 = first_len.shape[1]
    T = np.full(n_sets * n, np.inf)
    D = np.full(n_sets * n, np.inf)
    n_ticks = np.zeros(n_sets * n, dtype=np.int64)
    horizon = 1
    for s in range(n_sets):
        for c in range(n):
            node = cand_nodes[c]
            if dist[s, node] >= inf:
                continue
            time = 0.0
            terrain = 0.0
            for m in range(m1):
                time += first_len[c, m] / speeds[s]
                terrain += first_te[c, m] * first_len[c, m]
            u = node
            while True:
                v, e = next_hop(u, dist[s], indptr, indices, csr_edge, qweight[s], inf)
                if v < 0:
                    break
                time += edge_len[e] / speeds[s]
                terrain += edge_te[e] * edge_len[e]
                u = v
            p = s * n + c
            T[p] = time
            D[p] = terrain
            k = int(np.ceil((phase + time) / dt - 1e-9))
            n_ticks[p] = max(k, 1)
            horizon = max(horizon, n_ticks[p])
    drives = np.zeros((n_sets * n, horizon + 1))  # one spare column takes rounding slivers
    for s in range(n_sets):
        for c in range(n):
            p = s * n + c
            if not (T[p] < np.inf):
                continue
            tick = 0
            tau = phase
            acc = partial
            for m in range(m1):
                if first_len[c, m] > 0.0:
                    tick, tau, acc = _bin(drives, p, tick, tau, acc, first_len[c, m] / speeds[s],
                                          first_drive[s, c, m], dt)
            u = cand_nodes[c]
            while True:
                v, e = next_hop(u, dist[s], indptr, indices, csr_edge, qweight[s], inf)
                if v < 0:
                    break
                tick, tau, acc = _bin(drives, p, tick, tau, acc, edge_len[e] / speeds[s],
                                      edge_drive[s, e], dt)
                u = v
            drives[p, min(tick, horizon)] += acc
    return T, D, n_ticks, drives[:, :horizon]
