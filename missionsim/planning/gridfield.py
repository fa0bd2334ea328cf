"""Cost-to-go fields on the implicit 8-connected corner graph (compiled, numba ``cache=True``).

No edge list is stored: an edge's cell, length and weight are derived from the node and one of
eight directions, and a cell's weight and drive *rates* (per unit length) come from per-cell
arrays.  This keeps a 1024 x 1024 map within a few arrays of the map's size.

Conventions shared by every kernel here and by the explicit reference in
:mod:`missionsim.planning.costtogo`:

- directions k = 0..7 are (dx, dy) = (-1,-1), (0,-1), (1,-1), (-1,0), (1,0), (-1,1), (0,1),
  (1,1): neighbour node indices ascend with k, so "first minimum" = "lowest node index";
- a diagonal runs through its cell; an axis edge takes the smaller-terrain cell beside it (the
  first one on a tie), and is blocked when that terrain is at or above the obstacle threshold;
- the quantised weight of an edge is max(1, rint(length * rate[cell] * quantum)).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from missionsim.threads import work_threads

DX = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
DY = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True, inline="always")
def edge(n, k, width, height, terrain, obstacle):  # pragma: no cover - compiled
    """(neighbour, cell, length) of the edge from node n in direction k; neighbour -1 when it
    leaves the map, cell -1 when the edge is blocked."""
    w1 = width + 1
    x = n % w1
    y = n // w1
    m = neighbour(x, y, k, width, height)
    if m < 0:
        return -1, -1, 0.0
    c = _edge_cell(x, y, DX[k], DY[k], width, height, terrain, obstacle)
    return m, c, (SQRT2 if DX[k] != 0 and DY[k] != 0 else 1.0)


@numba.njit(cache=True, inline="always")
def neighbour(x, y, k, width, height):  # pragma: no cover - compiled
    """The node one step in direction k from node (x, y); -1 off the map."""
    mx = x + DX[k]
    my = y + DY[k]
    if mx < 0 or mx > width or my < 0 or my > height:
        return -1
    return my * (width + 1) + mx


@numba.njit(cache=True, inline="always")
def qweight(length, rate, quantum):  # pragma: no cover - compiled
    q = np.rint(length * rate * quantum)
    return max(np.int64(q), np.int64(1))


@numba.njit(cache=True, inline="always")
def heap4_push(keys, vals, size, key, val):  # pragma: no cover - compiled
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
def heap4_pop(keys, vals, size):  # pragma: no cover - compiled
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


@numba.njit(cache=True)
def dijkstra(width, height, terrain, obstacle, rate, quantum, source, inf, targets):  # pragma: no cover
    """:func:`dijkstra_hops` without the next hops: exact integer distances to ``source`` for
    each rate row (one per speed), (S, N)."""
    return dijkstra_hops(width, height, terrain, obstacle, rate, quantum, source, inf, targets,
                         np.zeros((0, 0, 5), dtype=np.int32), np.int32(0))


@numba.njit(cache=True)
def dijkstra_hops(width, height, terrain, obstacle, rate, quantum, source, inf, targets, memo,
                 stamp):  # pragma: no cover
    """Exact integer distances to ``source`` for each rate row (one per speed): (S, N).

    With ``targets`` (node indices; empty: every node) the search stops once all targets are
    settled and every node at most as far as the farthest target is: the distances are then
    exact on every shortest path from a target and the canonical next hops along them are the
    full field's (an unsettled neighbour is farther than any node of those paths).

    The edges are those of :func:`edge` with the weights of :func:`qweight`; the quantised
    weights of a cell's axis and diagonal edges are computed once per speed, not per relaxation;
    the queue is a 4-ary heap.

    Every node it settles also gets its canonical next hop in ``memo`` (the cache of
    :func:`plan_profiles`, stamped ``stamp``): the lowest-index settled neighbour m with
    g(m) + w = g(u), tracked as the neighbours relax it (a neighbour that ties or wins is nearer
    the source, so it was settled first).  An empty ``memo`` (shape (0, 0, 5)) skips this.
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
            if keep:
                memo[s, u, 0] = hop[u]
                memo[s, u, 1] = hop_cell[u]
                memo[s, u, 2] = hop_diag[u]
                memo[s, u, 3] = stamp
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
                c = _edge_cell(x, y, dx, dy, width, height, terrain, obstacle)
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


@numba.njit(cache=True, inline="always")
def _edge_cell(x, y, dx, dy, width, height, terrain, obstacle):  # pragma: no cover - compiled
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
def next_hop(u, dist_s, width, height, terrain, obstacle, rate_s, quantum, inf):  # pragma: no cover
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
        c = _edge_cell(x, y, dx, dy, width, height, terrain, obstacle)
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


@numba.njit(cache=True, inline="always")
def _hop(s, u, dist, width, height, terrain, obstacle, rate, quantum, inf, memo, stamp):  # pragma: no cover
    """next_hop memoised for this call: memo[s, u, :4] = (neighbour, cell, is_diagonal, stamp)."""
    if memo[s, u, 3] == stamp:
        return memo[s, u, 0], memo[s, u, 1], (SQRT2 if memo[s, u, 2] else 1.0)
    v, cell, length = next_hop(u, dist[s], width, height, terrain, obstacle, rate[s], quantum,
                               inf)
    memo[s, u, 0] = v
    memo[s, u, 1] = cell
    memo[s, u, 2] = 1 if length > 1.0 else 0
    memo[s, u, 3] = stamp
    return v, cell, length


@numba.njit(cache=True)
def _tails(s, start, dist, width, height, terrain, obstacle, rate, quantum, inf, memo, tails,
           stack, stamp):  # pragma: no cover - compiled
    """Length and terrain cost of the canonical path from ``start`` to the goal, memoised for
    this call in tails[s, node] (valid where memo[s, node, 4] == stamp)."""
    depth = 0
    u = start
    while memo[s, u, 4] != stamp:
        v, cell, length = _hop(s, u, dist, width, height, terrain, obstacle, rate, quantum, inf,
                               memo, stamp)
        if v < 0:  # the goal
            tails[s, u, 0] = 0.0
            tails[s, u, 1] = 0.0
            memo[s, u, 4] = stamp
            break
        stack[depth] = u
        depth += 1
        u = v
    while depth > 0:
        depth -= 1
        w = stack[depth]
        nxt = memo[s, w, 0]
        length = SQRT2 if memo[s, w, 2] else 1.0
        tails[s, w, 0] = length + tails[s, nxt, 0]
        tails[s, w, 1] = terrain[memo[s, w, 1]] * length + tails[s, nxt, 1]
        memo[s, w, 4] = stamp
    return tails[s, start, 0], tails[s, start, 1]


@numba.njit(cache=True)
def _bin(row, tick, tau, acc, dur, drv, dt):  # pragma: no cover - compiled
    """Add a piece (duration, drive) that starts at ``tau`` in tick ``tick`` to a plan's tick
    bins ``row``; drive past the row's end is dropped.  The drive is spread at the piece's
    constant rate; what is left after the last boundary carries on in ``acc``."""
    if not dur > 0.0:
        return tick, tau, acc
    room = (tick + 1) * dt - tau
    if dur <= room:
        return tick, tau + dur, acc + drv
    rate = drv / dur
    while dur > room:
        part = rate * room
        if tick < row.size:
            row[tick] = acc + part
        drv -= part
        dur -= room
        tick += 1
        tau = tick * dt
        acc = 0.0
        room = (tick + 1) * dt - tau
    return tick, tau + dur, acc + drv


def plan_profiles(dist, width, height, terrain, obstacle, rate, drive_rate, quantum, inf,
                  speeds, cand_nodes, first_len, first_te, first_drive, phase, partial,
                  dt, memo, tails, stack, stamp):
    """Time T, terrain D and per-tick drives of every plan s -> s' -> goal.

    Pairs are speed-major: pair p = s * n + c.  A pair whose s' has an infinite field gets
    T = +inf.  The path from s' follows the canonical next hops; an edge of length l on cell c
    takes l / v seconds, terrain terrain[c] * l and drive l * drive_rate[s, c].
    ``first_drive[s, c, m]`` is the drive of piece m of the segment s -> s'.  Returns
    (T, D, n_ticks, drives (S*n, H)); drives[p, t] is plan p's drive in tick t counted from the
    last tick boundary, the first entry including ``partial``.  ``memo`` (int32, (S, N, 5)) caches
    next hops and ``tails`` (float, (S, N, 2)) each node's remaining path length and terrain
    cost across the pairs of this call, which is told apart by ``stamp`` (unique per call);
    ``stack`` (int64, (N,)) is scratch space.  Large batches bin their plans on several threads
    (:func:`missionsim.threads.work_threads`); the numbers do not depend on it.
    """
    T, D, n_ticks, drives = _plan_times(dist, width, height, terrain, obstacle, rate, quantum,
                                        inf, speeds, cand_nodes, first_len, first_te, phase, dt,
                                        memo, tails, stack, stamp)
    n = cand_nodes.size
    args = (drives, T, n_ticks, n, cand_nodes, first_len, first_drive, speeds, drive_rate, memo,
            phase, partial, dt)
    threads = work_threads(drives.size)
    if threads > 1:
        _bin_pairs_threads(*args, threads)
    else:
        _bin_pairs(*args)
    return T, D, n_ticks, drives


@numba.njit(cache=True)
def _plan_times(dist, width, height, terrain, obstacle, rate, quantum, inf, speeds, cand_nodes,
                first_len, first_te, phase, dt, memo, tails, stack, stamp):  # pragma: no cover
    """T, D and tick counts of every pair, and a zeroed drive matrix of the longest horizon."""
    n_sets = speeds.size
    n = cand_nodes.size
    m1 = first_len.shape[1]
    T = np.full(n_sets * n, np.inf)
    D = np.full(n_sets * n, np.inf)
    n_ticks = np.zeros(n_sets * n, dtype=np.int64)
    horizon = 1
    for s in range(n_sets):
        for c in range(n):
            u = cand_nodes[c]
            if dist[s, u] >= inf:
                continue
            time = 0.0
            ter = 0.0
            for m in range(m1):
                time += first_len[c, m] / speeds[s]
                ter += first_te[c, m] * first_len[c, m]
            tail_len, tail_ter = _tails(s, u, dist, width, height, terrain, obstacle, rate,
                                        quantum, inf, memo, tails, stack, stamp)
            time += tail_len / speeds[s]
            ter += tail_ter
            p = s * n + c
            T[p] = time
            D[p] = ter
            k = int(np.ceil((phase + time) / dt - 1e-9))
            n_ticks[p] = max(k, 1)
            horizon = max(horizon, n_ticks[p])
    drives = np.zeros((n_sets * n, horizon))
    return T, D, n_ticks, drives


@numba.njit(cache=True, parallel=True)
def _bin_pairs_threads(drives, T, n_ticks, n, cand_nodes, first_len, first_drive, speeds,
                       drive_rate, memo, phase, partial, dt, threads):  # pragma: no cover
    """:func:`_bin_pairs` with the plans split over ``threads`` threads (same numbers)."""
    total = T.size
    for ch in numba.prange(threads):
        _bin_range(drives, T, n_ticks, n, cand_nodes, first_len, first_drive, speeds, drive_rate,
                   memo, phase, partial, dt, ch * total // threads, (ch + 1) * total // threads)


@numba.njit(cache=True)
def _bin_pairs(drives, T, n_ticks, n, cand_nodes, first_len, first_drive, speeds, drive_rate,
               memo, phase, partial, dt):  # pragma: no cover - compiled
    _bin_range(drives, T, n_ticks, n, cand_nodes, first_len, first_drive, speeds, drive_rate,
               memo, phase, partial, dt, 0, T.size)


@numba.njit(cache=True)
def _bin_range(drives, T, n_ticks, n, cand_nodes, first_len, first_drive, speeds, drive_rate,
               memo, phase, partial, dt, lo, hi):  # pragma: no cover - compiled
    """Bin the drive of scored plans lo..hi-1 into ticks; the next hops are all in ``memo``
    already.  A rounding sliver past a plan's last tick is dropped."""
    m1 = first_len.shape[1]
    for p in range(lo, hi):
        if not (T[p] < np.inf):
            continue
        s = p // n
        c = p % n
        row = drives[p, : n_ticks[p]]
        tick = 0
        tau = phase
        acc = partial
        for m in range(m1):
            if first_len[c, m] > 0.0:
                tick, tau, acc = _bin(row, tick, tau, acc, first_len[c, m] / speeds[s],
                                      first_drive[s, c, m], dt)
        u = cand_nodes[c]
        while memo[s, u, 0] >= 0:
            v = memo[s, u, 0]
            cell = memo[s, u, 1]
            length = SQRT2 if memo[s, u, 2] else 1.0
            tick, tau, acc = _bin(row, tick, tau, acc, length / speeds[s],
                                  length * drive_rate[s, cell], dt)
            u = v
        if tick < row.size:
            row[tick] += acc
