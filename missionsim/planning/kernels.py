"""Compiled inner loops of the planner (numba, cached), each with a plain reference beside it.

- :func:`dijkstra_many`: goal-rooted Dijkstra on one CSR graph under several weight vectors
  (one per speed) in a single call; reference: ``scipy.sparse.csgraph.dijkstra``.
- :func:`plan_profiles`: walk every (candidate, speed) plan s -> s' -> goal along the fields,
  summing time and terrain and binning the damage drive into health ticks; reference:
  :meth:`missionsim.planning.step.Planner._profiles_reference`.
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
def dijkstra_many(indptr, indices, weights, source):  # pragma: no cover - compiled
    """Shortest distances to ``source`` and the next hop toward it, for each weight row.

    ``weights[s, k]`` is the weight of CSR entry k under weight set s (+inf: no edge).  The graph
    must be symmetric (both directions stored).  Returns (dist (S, N), next_hop (S, N)) with
    next_hop = -1 at the source and at unreachable nodes.
    """
    n_sets = weights.shape[0]
    n = indptr.size - 1
    dist = np.full((n_sets, n), np.inf)
    nxt = np.full((n_sets, n), -1, dtype=np.int64)
    cap = indices.size + n + 1
    keys = np.empty(cap)
    vals = np.empty(cap, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    for s in range(n_sets):
        done[:] = False
        d = dist[s]
        h = nxt[s]
        d[source] = 0.0
        size = _heap_push(keys, vals, 0, 0.0, source)
        while size > 0:
            key, u, size = _heap_pop(keys, vals, size)
            if done[u]:
                continue
            done[u] = True
            for k in range(indptr[u], indptr[u + 1]):
                w = weights[s, k]
                if not (w < np.inf):
                    continue
                v = indices[k]
                alt = key + w
                if alt < d[v]:
                    d[v] = alt
                    h[v] = u
                    size = _heap_push(keys, vals, size, alt, v)
    return dist, nxt


@numba.njit(cache=True)
def _walk(node, next_hop_s, edge_id, width1, edge_len, edge_te, edge_drive_s, speed):  # pragma: no cover
    """Time, terrain and drive of the field path from ``node`` to the goal at one speed."""
    time = 0.0
    terrain = 0.0
    drive = 0.0
    u = node
    while next_hop_s[u] >= 0:
        v = next_hop_s[u]
        e = edge_id[u, (v // width1 - u // width1 + 1) * 3 + (v % width1 - u % width1 + 1)]
        time += edge_len[e] / speed
        terrain += edge_te[e] * edge_len[e]
        drive += edge_drive_s[e]
        u = v
    return time, terrain, drive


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
def plan_profiles(dist, next_hop, edge_id, width1, edge_len, edge_te, edge_drive, speeds,
                  cand_nodes, first_len, first_te, first_drive, phase, partial, dt):  # pragma: no cover
    """Time T, terrain D and per-tick drives of every plan s -> s' -> goal.

    Pairs are laid out speed-major: pair p = s * n + c.  Pairs whose field ``dist`` is infinite
    (the goal unreachable on the belief) get T = +inf.  ``first_drive[s, c, m]`` is the drive of piece m of the segment s -> s'.  Returns
    (T (S*n,), D (S*n,), n_ticks (S*n,), drives (S*n, H)) where drives[p, t] is the drive of tick
    t counted from the last tick boundary, whose first entry includes ``partial``.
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
            if not (dist[s, node] < np.inf):
                continue
            t1 = 0.0
            d1 = 0.0
            for m in range(m1):
                t1 += first_len[c, m] / speeds[s]
                d1 += first_te[c, m] * first_len[c, m]
            t2, d2, _ = _walk(node, next_hop[s], edge_id, width1, edge_len, edge_te, edge_drive[s], speeds[s])
            p = s * n + c
            T[p] = t1 + t2
            D[p] = d1 + d2
            k = int(np.ceil((phase + T[p]) / dt - 1e-9))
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
            while next_hop[s, u] >= 0:
                v = next_hop[s, u]
                e = edge_id[u, (v // width1 - u // width1 + 1) * 3 + (v % width1 - u % width1 + 1)]
                tick, tau, acc = _bin(drives, p, tick, tau, acc, edge_len[e] / speeds[s],
                                      edge_drive[s, e], dt)
                u = v
            drives[p, min(tick, horizon)] += acc
    return T, D, n_ticks, drives[:, :horizon]
