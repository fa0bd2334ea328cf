"""Plan profiles: the time T, terrain D and per-tick fault-model drives of every plan
s -> s' -> goal, and the binning of a plan's drive into health ticks.

A plan is the straight segment s -> s' (its pieces, :class:`FirstPieces`) followed by the tail
the cost-to-go field gives from s': the canonical next hops on the corner graph
(:func:`corner_plan_profiles`, compiled) or the any-angle Field D* path
(:func:`field_dstar_profiles`).  Pairs are speed-major: pair p = speed * n + candidate.

Tick binning: plan p's drive in tick t is counted from the last tick boundary, ``phase``
seconds ago, the first tick also holding the drive ``partial`` already applied in it.  The
compiled binning adds one piece at a time (:func:`_bin`); :func:`tick_drives_reference`, the
plain numpy version of the reference pipeline, interpolates the cumulative drive.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.planning.fields.corner_graph import SQRT2, next_hop
from missionsim.threads import work_threads
from missionsim.world.geometry import traverse

numba_cache.install()  # before the first cached kernel: its cache follows its imports


class PlanProfiles(NamedTuple):
    """Every plan s -> s' -> goal, speed-major (pair p = speed * n + candidate); +inf time,
    terrain and weight (and no ticks) where s' cannot reach the goal on the belief."""

    time: np.ndarray      # T (s)
    terrain: np.ndarray   # D, the terrain cost
    weight: np.ndarray    # the plan's total weighted edge cost, in the cost-to-go field's units
    n_ticks: np.ndarray   # health ticks from the last tick boundary to the end of the plan
    drives: np.ndarray    # (pairs, horizon) fault-model drive per tick


class CornerMap(NamedTuple):
    """The corner graph of the belief as the compiled kernels read it: ``width`` x ``height``
    cells of ``terrain`` (W*H,) with the ``obstacle`` threshold, the cells' weight ``rate`` and
    ``drive_rate`` per speed (S, W*H), the weight ``quantum`` and ``inf``, the distance of an
    unreachable node (see :mod:`missionsim.planning.fields.corner_graph`)."""

    width: int
    height: int
    terrain: np.ndarray
    obstacle: float
    rate: np.ndarray
    drive_rate: np.ndarray
    quantum: float
    inf: np.int64


class PathMemo(NamedTuple):
    """The plans along the corner graph: ``hops`` (int32, (S, N, :data:`MEMO_COLUMNS`)) the
    next hop of each node and its bookkeeping, ``tails`` (S, N + 1, 2) each node's remaining
    path length and terrain cost and, in the last row, each speed's *floor* (:func:`_tails`),
    ``stack`` (int64, (N,)) the nodes of a walk.

    The hops and tails of one call are shared by its pairs.  Where an incremental search keeps
    the memo across replans (:meth:`keep`), it clears the hops its changes make stale and
    lowers the floor to their field (:func:`forget_hops`): every tail verified earlier below
    the floor still holds."""

    @classmethod
    def empty(cls, n_sets: int, n_nodes: int) -> PathMemo:
        """A memo of ``n_sets`` speeds over ``n_nodes`` nodes that holds nothing yet, kept
        across no calls (floor -inf)."""
        tails = sparse_zeros((n_sets, n_nodes + 1, 2), np.float64)
        tails[:, n_nodes, 0] = -np.inf
        return cls(hops=sparse_zeros((n_sets, n_nodes, MEMO_COLUMNS), np.int32),
                   tails=tails, stack=np.zeros(n_nodes, dtype=np.int64))

    def keep(self, s: int) -> None:
        """Speed s's hops and tails are kept across calls from now on, none kept yet: the
        search that calls this clears what its changes make stale (:func:`forget_hops`).
        (While nothing is kept, the floor -inf, no hop is marked ``KEPT``.)"""
        if self.tails[s, -1, 0] > -np.inf:  # a restart: forget what was kept
            self.hops[s, :, KEPT] = 0
        self.tails[s, -1, 0] = np.inf

    hops: np.ndarray
    tails: np.ndarray
    stack: np.ndarray


def sparse_zeros(shape: tuple[int, ...], dtype: Any) -> np.ndarray:
    """np.zeros of an array that is touched sparsely (the path memo: a plan's consecutive nodes
    are a row of the map apart), without numpy's advice to the kernel to back it by huge pages:
    a first touch then maps a 4 KiB page, not a 2 MiB one (the first replan's walks at
    1024 x 1024 took ~0.5 s with it, 0.04 s without: docs/performance.md)."""
    import importlib

    try:
        multiarray: Any = importlib.import_module("numpy._core.multiarray")
    except ImportError:  # numpy 1
        multiarray = importlib.import_module("numpy.core.multiarray")
    advise = getattr(multiarray, "_set_madvise_hugepage", None)
    if advise is None:  # a numpy without the switch
        return np.zeros(shape, dtype=dtype)
    before = advise(False)
    try:
        return np.zeros(shape, dtype=dtype)
    finally:
        advise(before)


class FirstPieces(NamedTuple):
    """The pieces of the segments s -> s': ``length`` and ``terrain`` (n, m), per-speed
    ``drive`` (S, n, m), and each segment's ``weight`` (S, n) in the cost-to-go field's units;
    padding pieces have length 0."""

    length: np.ndarray
    terrain: np.ndarray
    drive: np.ndarray
    weight: np.ndarray


# ---- tick binning --------------------------------------------------------------------------------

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


@numba.njit(cache=True)
def _bin_rows(duration, drive, phase, partial, dt, n_ticks):  # pragma: no cover - compiled
    """Each row's pieces (``duration``, ``drive``) binned into its ``n_ticks`` by :func:`_bin`,
    as the corner-graph plans are."""
    out = np.zeros((duration.shape[0], n_ticks.max()))
    for r in range(duration.shape[0]):
        row = out[r, : n_ticks[r]]
        tick = np.int64(0)  # not the literal 0: one compiled _bin, not two
        tau = phase
        acc = partial
        for j in range(duration.shape[1]):
            tick, tau, acc = _bin(row, tick, tau, acc, duration[r, j], drive[r, j], dt)
        if tick < row.size:
            row[tick] += acc
    return out


def tick_drives(duration: np.ndarray, drive: np.ndarray, phase: float, partial: float,
                dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Bin plans' pieces (rows of ``duration``, ``drive``: (n, m), zero-padded) into health ticks
    from the last tick boundary, ``phase`` ago, the first tick also holding ``partial``
    (compiled; :func:`tick_drives_reference` is the plain version): ((n, horizon) drives, (n,)
    tick counts)."""
    end = phase + np.cumsum(duration, axis=1)[:, -1]
    n_ticks = np.maximum(1, np.ceil(end / dt - 1e-9)).astype(np.int64)
    return _bin_rows(np.ascontiguousarray(duration, dtype=float),
                     np.ascontiguousarray(drive, dtype=float), float(phase), float(partial),
                     float(dt), n_ticks), n_ticks


def tick_drives_reference(dur: np.ndarray, drv: np.ndarray, phase: float, partial: float,
                          dt: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tick_drives` in numpy: the cumulative drive of each plan, linear over each piece,
    through (0, 0) and (phase, partial), interpolated at the tick boundaries.

    The first tick holds the drive already applied since the last boundary plus the plan's drive
    until the next boundary.  Returns (n, T) drives and each plan's tick count.
    """
    n = dur.shape[0]
    xp = np.concatenate([np.zeros((n, 1)), np.full((n, 1), phase), phase + np.cumsum(dur, axis=1)], axis=1)
    fp = np.concatenate([np.zeros((n, 1)), np.full((n, 1), partial), partial + np.cumsum(drv, axis=1)], axis=1)
    end = xp[:, -1]
    n_ticks = np.maximum(1, np.ceil(end / dt - 1e-9)).astype(np.int64)
    horizon = int(n_ticks.max())
    big = float(end.max()) + 2.0 * dt * (horizon + 1)
    # hold each row's last value past its end, so rows stay apart under one np.interp
    xp = np.concatenate([xp, np.full((n, 1), 0.5 * big)], axis=1)
    fp = np.concatenate([fp, fp[:, -1:]], axis=1)
    offset = (np.arange(n) * big)[:, None]
    q = np.arange(horizon + 1)[None, :] * dt
    cum = np.interp((q + offset).ravel(), (xp + offset).ravel(), fp.ravel()).reshape(n, horizon + 1)
    return np.diff(cum, axis=1), n_ticks


# ---- plans along the corner graph ----------------------------------------------------------------

#: The columns of the path memo's ``hops`` (:class:`PathMemo`): the next hop (neighbour, cell,
#: diagonal?), the call that wrote it, the call that last verified the node's tail, whether the
#: hop is kept (1) until an incremental search clears it, and the call that last computed the
#: tail (-1: to compute again).
HOP, CELL, DIAG, HOP_STAMP, TAIL_STAMP, KEPT, TAIL_GEN = range(7)
MEMO_COLUMNS = 7


@numba.njit(cache=True, inline="always")
def memo_floor(tails, s):  # pragma: no cover - compiled
    """Speed s's floor of the kept tails (:class:`PathMemo`): -inf when nothing is kept."""
    return tails[s, tails.shape[1] - 1, 0]


@numba.njit(cache=True)
def _tails(s, start, dist, width, height, terrain, obstacle, rate, quantum, inf, memo, tails,
           stack, stamp):  # pragma: no cover - compiled
    """Length and terrain cost of the canonical path from ``start`` to the goal, memoised in
    tails[s, node] (docs/design.md, "The plans' tails kept across replans").

    The walk ends at a node verified this call (``stamp``) or, where an incremental search
    keeps the memo (its floor > -inf), at a node whose hop is kept and whose field is below the
    floor: every hop its path had when it was verified is still kept (:func:`forget_hops`).
    On the way, a node's hop is the one written this call (by the search), the kept one, or
    :func:`~missionsim.planning.fields.corner_graph.next_hop` computed again.  Back up the
    walk, a node's tail is its hop's length and terrain plus its next node's tail, computed
    again unless it was computed after its hop was set and no earlier than its next node's
    (``TAIL_GEN``).  The numbers are those of a walk from scratch: the same sums along the
    same hops."""
    floor = memo_floor(tails, s)
    keep = floor > -np.inf
    depth = 0
    u = start
    while memo[s, u, TAIL_STAMP] != stamp:
        kept = keep and memo[s, u, KEPT] == 1
        if kept and memo[s, u, TAIL_STAMP] > 0 and dist[s, u] < floor:
            break  # its tail holds
        if memo[s, u, HOP_STAMP] != stamp and not kept:
            v, cell, length = next_hop(u, dist[s], width, height, terrain, obstacle, rate[s],
                                       quantum, inf)
            memo[s, u, HOP] = v
            memo[s, u, CELL] = cell
            memo[s, u, DIAG] = 1 if length > 1.0 else 0
            memo[s, u, KEPT] = 1 if keep else 0
            memo[s, u, TAIL_GEN] = -1
        memo[s, u, HOP_STAMP] = stamp
        stack[depth] = u
        depth += 1
        u = memo[s, u, HOP]
        if u < 0:  # the goal
            break
    while depth > 0:
        depth -= 1
        w = stack[depth]
        nxt = memo[s, w, HOP]
        gen = memo[s, w, TAIL_GEN]
        if nxt < 0:
            if gen < 0:
                tails[s, w, 0] = 0.0
                tails[s, w, 1] = 0.0
                memo[s, w, TAIL_GEN] = stamp
        elif gen < 0 or gen < memo[s, nxt, TAIL_GEN]:
            length = SQRT2 if memo[s, w, DIAG] else 1.0
            tails[s, w, 0] = length + tails[s, nxt, 0]
            tails[s, w, 1] = terrain[memo[s, w, CELL]] * length + tails[s, nxt, 1]
            memo[s, w, TAIL_GEN] = stamp
        memo[s, w, TAIL_STAMP] = stamp
    return tails[s, start, 0], tails[s, start, 1]


@numba.njit(cache=True, inline="always")
def forget_hop(memo, tails, s, u, g):  # pragma: no cover - compiled
    """Node u's next hop at speed s is no longer kept (the field or a cell beside u changed);
    ``g`` is its field when its tail was last verified (or less).  Lowers the floor to g."""
    if memo[s, u, KEPT] == 1:
        memo[s, u, KEPT] = 0
        row = tails.shape[1] - 1
        if g < tails[s, row, 0]:
            tails[s, row, 0] = g


@numba.njit(cache=True)
def forget_hops(memo, tails, dist, nodes):  # pragma: no cover - compiled
    """:func:`forget_hop` of ``nodes`` at every speed, before the search changes ``dist``."""
    for s in range(memo.shape[0]):
        for u in nodes:
            forget_hop(memo, tails, s, u, dist[s, u])


def corner_plan_profiles(dist: np.ndarray, graph: CornerMap, speeds: np.ndarray,
                         cand_nodes: np.ndarray, pieces: FirstPieces, phase: float,
                         partial: float, dt: float, paths: PathMemo, stamp: np.int32
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Time T, terrain D and per-tick drives of every plan s -> s' -> goal along the corner
    graph ``graph`` and its field ``dist`` (S, N).

    Pairs are speed-major: pair p = s * n + c.  A pair whose s' has an infinite field gets
    T = +inf.  The path from s' follows the canonical next hops; an edge of length l on cell c
    takes l / v seconds, terrain terrain[c] * l and drive l * drive_rate[s, c].
    ``pieces.drive[s, c, m]`` is the drive of piece m of the segment s -> s'.  Returns
    (T, D, n_ticks, drives (S*n, H)); drives[p, t] is plan p's drive in tick t counted from the
    last tick boundary, the first entry including ``partial``.  ``paths`` (:class:`PathMemo`)
    caches next hops and each node's remaining path length and terrain cost across the pairs of
    this call, which is told apart by ``stamp`` (a new one for each new field; a strategy that
    keeps its field keeps the stamp, and the tails verified under it hold).  Large batches bin their plans on several threads
    (:func:`missionsim.threads.work_threads`); the numbers do not depend on it.
    """
    T, D, n_ticks, horizon = _plan_times(dist, graph, speeds, cand_nodes, pieces, phase, dt,
                                         paths, stamp)
    drives = bin_plans(horizon, T, n_ticks, cand_nodes.size, cand_nodes, pieces.length,
                       pieces.drive, speeds, graph.drive_rate, paths.hops, phase, partial, dt)
    return T, D, n_ticks, drives


def bin_plans(horizon: int, *binning: Any) -> np.ndarray:
    """Every plan's drive binned into ticks, (pairs, ``horizon``): the arguments of
    :func:`_bin_range` after the drive matrix and before the range, on several threads for a
    large batch (:func:`missionsim.threads.work_threads`; the numbers do not depend on it)."""
    drives = np.zeros((binning[0].size, horizon))  # calloc: pages zeroed as the binning goes
    threads = work_threads(drives.size)
    if threads > 1:
        loop: Any = _bin_pairs_threads  # a numba dispatcher: its signature is numba's
        loop(drives, *binning, threads)
    else:
        _bin_pairs(drives, *binning)
    return drives


@numba.njit(cache=True)
def _plan_times(dist, graph, speeds, cand_nodes, pieces, phase, dt, paths,
                stamp):  # pragma: no cover - compiled
    """T, D and tick counts of every pair, and the longest horizon (at least 1)."""
    width, height, terrain, obstacle, rate, _, quantum, inf = graph
    memo, tails, stack = paths
    T, D, n_ticks = pair_times(dist, width, height, terrain, obstacle, rate, quantum, inf,
                               speeds, cand_nodes, pieces.length, pieces.terrain, phase, dt,
                               memo, tails, stack, stamp)
    horizon = 1
    for p in range(n_ticks.size):  # a pair with no route has 0 ticks
        horizon = max(horizon, n_ticks[p])
    return T, D, n_ticks, horizon


@numba.njit(cache=True)
def pair_times(dist, width, height, terrain, obstacle, rate, quantum, inf, speeds, cand_nodes,
               first_len, first_te, phase, dt, memo, tails, stack,
               stamp):  # pragma: no cover - compiled
    """Time T, terrain D and tick count of every pair (speed-major: pair = speed * n + node)
    along its first pieces and its field's canonical tail; a pair whose s' has no route keeps
    T = D = inf and 0 ticks.  The inner kernels take the arrays one by one: their loops are
    the hot path."""
    n_sets = speeds.size
    n = cand_nodes.size
    m1 = first_len.shape[1]
    T = np.full(n_sets * n, np.inf)
    D = np.full(n_sets * n, np.inf)
    n_ticks = np.zeros(n_sets * n, dtype=np.int64)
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
    return T, D, n_ticks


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
               memo, phase, partial, dt, np.int64(0), T.size)  # the threads' signature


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
        tick = np.int64(0)  # not the literal 0: one compiled _bin, not two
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


# ---- plans along Field D* paths ------------------------------------------------------------------

def field_dstar_profiles(g: np.ndarray, width: int, height: int, terrain: np.ndarray,
                       obstacle: float, rate: np.ndarray, drive_rate: np.ndarray,
                       speeds: np.ndarray, cand_nodes: np.ndarray, first_len: np.ndarray,
                       first_te: np.ndarray, first_drive: np.ndarray, phase: float,
                       partial: float, dt: float, *, goal: int | None = None,
                       max_points: int | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """T, D, tick counts and per-tick drives of every plan s -> s' -> goal over the Field D*
    field ``g`` (S, N), laid out as :func:`corner_plan_profiles`: pair p = speed * n +
    candidate; T = D = +inf, 0 ticks and a zero drive row where s' cannot reach the goal; drives
    (S*n, horizon).

    A plan is the segment s -> s' (pieces ``first_len``, ``first_te`` (n, M) and
    ``first_drive`` (S, n, M)), then the Field D* path from s' at that speed
    (:func:`~missionsim.planning.fields.field_dstar_paths.extract_paths`).  Its segments are
    split by :func:`missionsim.world.geometry.traverse`, as in ``polyline_profile``.  A piece
    takes its cell, or on a shared edge the smaller-terrain one (docs/reference.md §2.2, the
    first on a tie), and costs time l / v, terrain te * l and drive l * drive_rate[s, cell];
    the drives are binned by :func:`tick_drives`.  ``goal`` defaults to the node where g = 0,
    ``max_points`` to 4 (W + H).
    """
    # Field D*'s kernels on demand: a corner-graph mission does not import them
    from missionsim.planning.fields.field_dstar_paths import extract_paths
    from missionsim.planning.fields.interpolation import INF, cell_costs

    g = np.atleast_2d(np.asarray(g, dtype=float))
    te = np.asarray(terrain, dtype=float).ravel()
    speeds, cand = np.asarray(speeds, dtype=float), np.asarray(cand_nodes, dtype=np.int64)
    cc = cell_costs(te, obstacle, rate)
    goal = int(np.argmin(g[0])) if goal is None else int(goal)
    max_points = 4 * (width + height) if max_points is None else int(max_points)
    S, n = speeds.size, cand.size
    T, D, n_ticks = np.full(S * n, INF), np.full(S * n, INF), np.zeros(S * n, dtype=np.int64)
    reach = g[:, cand] < INF  # (S, n)
    pr = np.flatnonzero(reach.ravel())
    if pr.size == 0:
        return T, D, n_ticks, np.zeros((S * n, 1))
    sp, cn = pr // n, pr % n
    pts, offs = extract_paths(np.ascontiguousarray(g), width, height, cc, sp, cand[cn], goal, max_points)
    nseg = np.diff(offs) - 1
    owner = np.repeat(np.arange(pr.size), nseg)  # the pair of each path segment
    seg = np.flatnonzero(np.diff(np.repeat(np.arange(pr.size), np.diff(offs))) == 0)
    length, cell = np.zeros((0, 1)), np.zeros((0, 1), dtype=np.int64)
    if owner.size:
        tr = traverse(pts[seg], pts[seg + 1], width, height)
        b_low = (tr.cell_b >= 0) & (te[np.maximum(tr.cell_b, 0)] < te[tr.cell_a])
        length, cell = tr.length, np.where(b_low, tr.cell_b, tr.cell_a)
    dur = length / speeds[sp[owner]][:, None]
    drv = length * drive_rate[sp[owner][:, None], cell]
    first_dur = first_len[cn] / speeds[sp][:, None]
    T[pr] = first_dur.sum(1) + np.bincount(owner, dur.sum(1), pr.size)
    D[pr] = (first_te[cn] * first_len[cn]).sum(1) + np.bincount(owner, (te[cell] * length).sum(1),
                                                                pr.size)
    m1, m = first_len.shape[1], length.shape[1]
    rows_dur = np.zeros((pr.size, m1 + int(nseg.max()) * m))
    rows_drv = np.zeros_like(rows_dur)
    rows_dur[:, :m1], rows_drv[:, :m1] = first_dur, first_drive[sp, cn]
    cols = m1 + (np.arange(owner.size) - (np.cumsum(nseg) - nseg)[owner])[:, None] * m
    cols = cols + np.arange(m)[None, :]
    rows_dur[owner[:, None], cols], rows_drv[owner[:, None], cols] = dur, drv
    tick, counts = tick_drives(rows_dur, rows_drv, phase, partial, dt)
    drives = np.zeros((S * n, tick.shape[1]))
    drives[pr], n_ticks[pr] = tick, counts
    return T, D, n_ticks, drives
