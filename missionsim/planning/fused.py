"""One compiled call per replan for the built-in components (docs/design.md, "One compiled call
per replan").

When a planner uses the compiled corner-graph plans (Dijkstra or D* Lite), the ``ekf``
prognoser over a fault model with a compiled ``linearize``, the ``weighted`` cost function and
the point-value belief (``prognosis.unseen_terrain = "belief"``), steps 3 and 4 of a replan
(:mod:`missionsim.planning.step`) run in one compiled call, :func:`replan`, after the
candidates and the cost-to-go field:

1. the first pieces s -> s' (:func:`~missionsim.planning.window.first_pieces`) and every plan's
   time T, terrain D and tick count along the canonical next hops (the loop of
   :func:`~missionsim.planning.profiles.corner_plan_profiles`);
2. each scored plan's drive binned into ticks and fed, tick by tick, to the EKF prediction
   (the binning of :func:`~missionsim.planning.profiles._bin` and the step of
   :func:`~missionsim.health.filter_kernels.ekf_predict`, without the (pairs, horizon) drive
   matrix between them);
3. FVaR, feasibility (FVaR < critical and a censored RUL), J and the winner by the rules and
   ties of :func:`~missionsim.planning.selection.choose`.

The numbers are those of the general path (the same operations in the same order); any other
component runs the general path, and tests compare the two (tests/test_fused_replan.py).
"""

from __future__ import annotations

import math
import sys
import warnings
from typing import Any, NamedTuple

import numba
import numpy as np
from numba.core.errors import NumbaExperimentalFeatureWarning

from missionsim import numba_cache
from missionsim.health import paris_kernels
from missionsim.health.base import censor1
from missionsim.health.protocols import compiled_equation
from missionsim.planning.costs import weighted_score
from missionsim.planning.fields.corner_graph import SQRT2
from missionsim.planning.profiles import pair_times
from missionsim.planning.selection import TIE
from missionsim.planning.window import first_pieces
from missionsim.threads import work_threads

numba_cache.install()  # before the first cached kernel: its cache follows its imports

#: ``planner.when_infeasible`` as the kernel's code
MODE_CODES = {"accomplish": 0, "survive": 1, "least_cost": 2}
#: the kernel's status: a winner; no pair reaches the goal; a non-finite cost J
OK, NO_ROUTE, BAD_COST = 0, 1, 2


class Outcome(NamedTuple):
    """What :func:`replan` returns: ``status`` (:data:`OK`, ...); the winner's pair index
    ``pair`` (speed-major), its index ``win`` among the scored pairs, its ``time``,
    ``terrain``, predicted ``mean``, ``var``, ``fvar``, ``rul`` ticks, censored RUL mass
    ``censored_fraction`` and ``cost`` J; ``n_feasible``; and per scored pair (``scored``,
    their indices among all pairs): ``T``, ``D``, ``W``, the predicted ``means``, ``vars``,
    ``ruls`` and the ``fvars``, and the competing pairs' costs ``J``."""

    status: int
    pair: int
    win: int
    time: float
    terrain: float
    mean: float
    var: float
    fvar: float
    rul: int
    censored_fraction: float
    cost: float
    n_feasible: int
    scored: np.ndarray
    T: np.ndarray
    D: np.ndarray
    W: np.ndarray
    means: np.ndarray
    vars: np.ndarray
    ruls: np.ndarray
    fvars: np.ndarray
    J: np.ndarray


@numba.njit(cache=True, inline="always")
def _ekf_tick(linearize, paris, params, m, v, r, t, drive, q, critical, z_alpha, floor
              ):  # pragma: no cover - compiled
    """One tick of :func:`missionsim.health.filter_kernels.ekf_predict` for one plan; with
    ``paris`` (``linearize`` is the Paris law's equation) its body inlined."""
    if paris:
        m1, jac = paris_kernels.linearize_inline(m, v, drive, params)
    else:
        m1, jac = linearize(m, v, drive, params)
    v1 = jac * jac * v + q
    if floor > -np.inf:
        m1, v1 = censor1(m1, v1, floor)
    if r < 0:
        gap = critical - m1
        za2 = z_alpha * z_alpha
        if z_alpha >= 0.0:
            hit = gap <= 0.0 or gap * gap <= za2 * v1
        else:
            hit = gap <= 0.0 and gap * gap >= za2 * v1
        if hit:
            r = t + 1
    return m1, v1, r


@numba.njit(cache=True, inline="always")
def _bin_into(out, off, step, tick, tau, acc, dur, drv, dt, nt):  # pragma: no cover - compiled
    """:func:`~missionsim.planning.profiles._bin` of one piece, each tick it closes (below
    ``nt``) written to ``out[off + step]``; returns the binning's state (step, tick, tau,
    acc)."""
    if not dur > 0.0:
        return step, tick, tau, acc
    room = (tick + 1) * dt - tau
    if dur <= room:
        return step, tick, tau + dur, acc + drv
    rate = drv / dur
    while dur > room:
        part = rate * room
        if tick < nt:
            out[off + step] = acc + part
            step += 1
        drv -= part
        dur -= room
        tick += 1
        tau = tick * dt
        acc = 0.0
        room = (tick + 1) * dt - tau
    return step, tick, tau + dur, acc + drv


#: Plans binned at a time before their prediction (:func:`_predict_range`): the buffer of their
#: drives stays small (it holds BLOCK plans' ticks), on large maps too.
BLOCK = 16


@numba.njit(cache=True)
def _bin_block(out, offsets, lo, hi, scored, n_ticks, n, cand_nodes, first_len, first_drive,
               speeds, drive_rate, memo, phase, partial, dt):  # pragma: no cover - compiled
    """The drives of scored plans lo..hi-1 tick by tick into ``out``, one plan after the other
    (plan k from ``offsets[k - lo]``; ``offsets[hi - lo]`` the total): the ticks
    the EKF is fed, in order, the open tick and the ticks the binning never reached included."""
    size = hi - lo
    total = np.int64(0)
    for i in range(size):
        offsets[i] = total
        total += n_ticks[scored[lo + i]]
    offsets[size] = total
    m1 = first_len.shape[1]
    for i in range(size):
        p = scored[lo + i]
        s = p // n
        c = p % n
        nt = n_ticks[p]
        off = offsets[i]
        step = np.int64(0)
        tick = np.int64(0)
        tau = phase
        acc = partial
        for j in range(m1):
            if first_len[c, j] > 0.0:
                step, tick, tau, acc = _bin_into(out, off, step, tick, tau, acc,
                                                 first_len[c, j] / speeds[s],
                                                 first_drive[s, c, j], dt, nt)
        u = cand_nodes[c]
        while memo[s, u, 0] >= 0:
            cell = memo[s, u, 1]
            length = SQRT2 if memo[s, u, 2] else 1.0
            step, tick, tau, acc = _bin_into(out, off, step, tick, tau, acc, length / speeds[s],
                                             length * drive_rate[s, cell], dt, nt)
            u = memo[s, u, 0]
        if tick < nt:  # the open tick (a rounding sliver past the last one is dropped)
            out[off + step] = 0.0 + acc
            step += 1
        while step < nt:  # ticks the binning never reached hold no drive
            out[off + step] = 0.0
            step += 1


@numba.njit(cache=True)
def _predict_range(linearize, paris, params, lo, hi, scored, n_ticks, n, cand_nodes,
                   first_len, first_drive, speeds, drive_rate, memo, phase, partial, dt, mean0,
                   var0, q, critical, z_alpha, floor, mean, var,
                   rul):  # pragma: no cover - compiled
    """The EKF prediction of scored plans lo..hi-1 along their binned drives (the next hops
    are all in ``memo``): mean, var and rul at index k of ``scored``.

    :data:`BLOCK` plans at a time, their drives are binned first (:func:`_bin_block`), then
    the EKF runs four plans at a time, tick by tick, so that the processor overlaps four
    independent chains of square roots and divisions instead of waiting on one.  Each plan
    gets the operations of a plan on its own, in the same order: the same numbers."""
    longest_block = np.int64(0)
    for b in range(lo, hi, BLOCK):
        total = np.int64(0)
        for k in range(b, min(b + BLOCK, hi)):
            total += n_ticks[scored[k]]
        longest_block = max(longest_block, total)
    drives = np.empty(longest_block)
    offsets = np.empty(BLOCK + 1, dtype=np.int64)
    for b in range(lo, hi, BLOCK):
        end = min(b + BLOCK, hi)
        _bin_block(drives, offsets, b, end, scored, n_ticks, n, cand_nodes, first_len,
                   first_drive, speeds, drive_rate, memo, phase, partial, dt)
        size = end - b
        for g in range(0, size, 4):
            w = min(4, size - g)
            o0 = offsets[g]
            n0 = offsets[g + 1] - o0
            o1 = offsets[g + 1] if w > 1 else o0
            n1 = offsets[g + 2] - o1 if w > 1 else np.int64(0)
            o2 = offsets[g + 2] if w > 2 else o0
            n2 = offsets[g + 3] - o2 if w > 2 else np.int64(0)
            o3 = offsets[g + 3] if w > 3 else o0
            n3 = offsets[g + 4] - o3 if w > 3 else np.int64(0)
            m0, v0, r0 = mean0, var0, np.int64(-1)
            m1, v1, r1 = mean0, var0, np.int64(-1)
            m2, v2, r2 = mean0, var0, np.int64(-1)
            m3, v3, r3 = mean0, var0, np.int64(-1)
            longest = max(max(n0, n1), max(n2, n3))
            for t in range(longest):
                if t < n0:
                    m0, v0, r0 = _ekf_tick(linearize, paris, params, m0, v0, r0, t,
                                                 drives[o0 + t], q, critical, z_alpha, floor)
                if t < n1:
                    m1, v1, r1 = _ekf_tick(linearize, paris, params, m1, v1, r1, t,
                                                 drives[o1 + t], q, critical, z_alpha, floor)
                if t < n2:
                    m2, v2, r2 = _ekf_tick(linearize, paris, params, m2, v2, r2, t,
                                                 drives[o2 + t], q, critical, z_alpha, floor)
                if t < n3:
                    m3, v3, r3 = _ekf_tick(linearize, paris, params, m3, v3, r3, t,
                                                 drives[o3 + t], q, critical, z_alpha, floor)
            k = b + g
            mean[k], var[k], rul[k] = m0, v0, r0
            if w > 1:
                mean[k + 1], var[k + 1], rul[k + 1] = m1, v1, r1
            if w > 2:
                mean[k + 2], var[k + 2], rul[k + 2] = m2, v2, r2
            if w > 3:
                mean[k + 3], var[k + 3], rul[k + 3] = m3, v3, r3


@numba.njit(cache=True)
def _plans(dist, width, height, terrain, obstacle, rate, quantum, inf, speeds, cand_nodes,
           first_len, first_te, weight, phase, dt, memo, tails, stack,
           stamp):  # pragma: no cover - compiled
    """T, D, W and tick counts of every pair (:func:`~missionsim.planning.profiles.pair_times`),
    and the scored pairs' indices."""
    T, D, n_ticks = pair_times(dist, width, height, terrain, obstacle, rate, quantum, inf,
                               speeds, cand_nodes, first_len, first_te, phase, dt, memo, tails,
                               stack, stamp)
    n = cand_nodes.size
    scored = np.empty(T.size, dtype=np.int64)
    n_scored = 0
    for p in range(T.size):
        if T[p] < np.inf:
            scored[n_scored] = p
            n_scored += 1
    scored = scored[:n_scored].copy()
    inv_q = 1.0 / quantum
    Ts = np.empty(n_scored)
    Ds = np.empty(n_scored)
    Ws = np.empty(n_scored)
    for k in range(n_scored):
        p = scored[k]
        s = p // n
        c = p % n
        Ts[k] = T[p]
        Ds[k] = D[p]
        Ws[k] = weight[s, c] + dist[s, cand_nodes[c]] * inv_q
    return scored, n_ticks, Ts, Ds, Ws


@numba.njit(cache=True)
def _least_of(values, rows, n_rows):  # pragma: no cover - compiled
    """``np.min`` of ``values`` at the first ``n_rows`` (> 0) of ``rows``: NaN when one is."""
    lo = values[rows[0]]
    for i in range(n_rows):
        x = values[rows[i]]
        if x != x:
            return x
        if x < lo:
            lo = x
    return lo


@numba.njit(cache=True)
def _first_least(keys, absolute, first_key, rows):  # pragma: no cover - compiled
    """:func:`~missionsim.planning.selection.first_least` over rows ``first_key`` .. 3 of the
    (4, size) ``keys`` (``absolute`` per key row), with ``rows`` a buffer of ``size`` ints.
    Loops in place of numpy's reductions: the same values and the same first index
    (``np.argmin``'s first least, or its first NaN).  One signature: the callers pass no
    integer constant (numba compiles a function again for each literal argument)."""
    k1 = keys[first_key]
    size = k1.shape[0]
    best = 0
    lo = k1[0]
    for i in range(size):
        x = k1[i]
        if x != x:
            best = i
            lo = x
            break
        if x < lo:
            best = i
            lo = x
    tol = TIE * (max(1.0, abs(lo)) if absolute[first_key] else abs(lo))
    n_rows = np.int64(0)
    for i in range(size):
        if k1[i] <= lo + tol:
            rows[n_rows] = i
            n_rows += 1
    if n_rows == 1:
        return best
    if n_rows == 0:  # a NaN first key: numpy's min of the empty tie, as the general path
        raise ValueError("zero-size array to reduction operation minimum which has no identity")
    for key in range(first_key + 1, 4):
        if n_rows == 1:
            break
        values = keys[key]
        lo = _least_of(values, rows, n_rows)
        tol = TIE * (max(1.0, abs(lo)) if absolute[key] else abs(lo))
        kept = 0
        for i in range(n_rows):
            if values[rows[i]] <= lo + tol:
                rows[kept] = rows[i]
                kept += 1
        n_rows = kept
    return rows[0]


@numba.njit(cache=True)
def _choose(scored, n, T, D, W, mean, var, rul, speeds, phase, dt, critical, z_alpha, w_time,
            w_terrain, w_prognosis, mode):  # pragma: no cover - compiled
    """:func:`~missionsim.planning.selection.choose` with the weighted cost's feasibility and
    score (status, win, first, n_feasible, fvar, J); loops in place of numpy's fancy indexing
    and reductions, which cost seconds of compiling and nothing here."""
    size = T.size
    fvar = np.empty(size)
    competing = np.empty(size, dtype=np.int64)
    n_feasible = 0
    for k in range(size):
        fvar[k] = mean[k] + z_alpha * math.sqrt(var[k])
        if fvar[k] < critical and rul[k] < 0:
            competing[n_feasible] = k
            n_feasible += 1
    if not 0 < n_feasible < size:  # all compete (none or all feasible)
        n_competing = size
        for k in range(size):
            competing[k] = k
    else:  # only the feasible pairs compete
        n_competing = n_feasible
    competing = competing[:n_competing]
    # rows of keys: fvar, remaining, J, W of the competing pairs (J and W in every mode)
    keys = np.empty((4, n_competing))
    for i in range(n_competing):
        keys[0, i] = fvar[competing[i]]
        keys[1, i] = T[competing[i]]
        keys[2, i] = D[competing[i]]
        keys[3, i] = W[competing[i]]
    J = weighted_score(keys[1], keys[2], keys[0], w_time, w_terrain, w_prognosis)
    rows = np.empty(n_competing, dtype=np.int64)  # every pair, then _first_least's buffer
    for i in range(n_competing):
        rows[i] = i
    if not math.isfinite(_least_of(J, rows, n_competing)):
        return BAD_COST, -1, -1, n_feasible, fvar, J
    for i in range(n_competing):  # a loop: an array assignment compiles its shape check's message
        keys[2, i] = J[i]
    absolute = np.array([True, True, True, False])
    if n_feasible == 0 and mode != 2:  # the least predicted remaining length at failure
        for k in range(size):
            if rul[k] < 0:
                keys[1, k] = 0.0
            else:
                left = rul[k] * dt - phase
                keys[1, k] = speeds[scored[k] // n] * max(T[k] - max(left, 0.0), 0.0)
        # survive: before it, the least prognosis term (the most life kept); accomplish: the
        # least remaining, then J and W
        first_key = 0 if mode == 1 else 1
    else:  # J, then W
        first_key = 2
    first = _first_least(keys, absolute, first_key, rows)
    return OK, competing[first], first, n_feasible, fvar, J


@numba.njit(cache=True, inline="always")
def _below(mean, var, critical):  # pragma: no cover - compiled
    """P(fault < critical) of N(mean, var) (``_gaussian_tails``' censored fraction)."""
    sd = math.sqrt(max(var, 0.0))
    if sd > 0.0:
        return 0.5 * math.erfc(-((critical - mean) / sd) / math.sqrt(2.0))
    return 1.0 if mean < critical else 0.0


@numba.njit(cache=True, parallel=True)
def _predict_threads(linearize, paris, params, size, scored, n_ticks, n, cand_nodes, first_len,
                     first_drive, speeds, drive_rate, memo, phase, partial, dt, mean0, var0, q,
                     critical, z_alpha, floor, mean, var, rul, threads
                     ):  # pragma: no cover - compiled
    """:func:`_predict_range` of every scored plan, split over ``threads`` threads."""
    for ch in numba.prange(threads):
        _predict_range(linearize, paris, params, ch * size // threads, (ch + 1) * size // threads,
                       scored, n_ticks, n, cand_nodes, first_len, first_drive, speeds,
                       drive_rate, memo, phase, partial, dt, mean0, var0, q, critical, z_alpha,
                       floor, mean, var, rul)


@numba.njit(cache=True)
def _finish(scored, n, T, D, W, mean, var, rul, speeds, phase, dt, critical, z_alpha, w_time,
            w_terrain, w_prognosis, mode):  # pragma: no cover - compiled
    """The winner and the outcome's tuple, once every scored plan is predicted."""
    status, win, first, n_feasible, fvar, J = _choose(scored, n, T, D, W, mean, var, rul, speeds,
                                                      phase, dt, critical, z_alpha, w_time,
                                                      w_terrain, w_prognosis, mode)
    if status != OK:
        return (status, -1, -1, np.nan, np.nan, np.nan, np.nan, np.nan, np.int64(-1), np.nan,
                np.nan, n_feasible, scored, T, D, W, mean, var, rul, fvar, J)
    return (status, scored[win], win, T[win], D[win], mean[win], var[win], fvar[win], rul[win],
            _below(mean[win], var[win], critical), J[first], n_feasible, scored, T, D, W, mean,
            var, rul, fvar, J)


@numba.njit(cache=True)
def node_indices(nodes, width):  # pragma: no cover - compiled
    """Node indices y (W + 1) + x of node coordinates (n, 2), as ``Planner.node_index``."""
    out = np.empty(nodes.shape[0], dtype=np.int64)
    for k in range(nodes.shape[0]):
        out[k] = np.int64(nodes[k, 1] * (width + 1) + nodes[k, 0])
    return out


@numba.njit(cache=True)
def _scored(dist, width, height, terrain, obstacle, rate, drive_rate, quantum, inf, speeds,
            cand_nodes, length, cell_a, cell_b, belief_terrain, phase, dt, memo, tails, stack,
            stamp):  # pragma: no cover - compiled
    """Step 3 of a replan: the first pieces, every plan's T, D and W and tick count, the
    scored pairs (those that reach the goal), and the scored pairs' prediction arrays (mean,
    var, rul) for step 4 to fill."""
    first_te, first_drive, weight = first_pieces(length, cell_a, cell_b, belief_terrain,
                                                 drive_rate, rate)
    scored, n_ticks, T, D, W = _plans(dist, width, height, terrain, obstacle, rate, quantum,
                                      inf, speeds, cand_nodes, length, first_te, weight, phase,
                                      dt, memo, tails, stack, stamp)
    size = scored.size
    return (first_drive, scored, n_ticks, T, D, W, np.empty(size), np.empty(size),
            np.empty(size, dtype=np.int64))


@numba.njit(cache=True)
def _no_route(scored, T, D, W, mean, var, rul):  # pragma: no cover - compiled
    """The outcome's tuple when no pair reaches the goal."""
    return (NO_ROUTE, -1, -1, np.nan, np.nan, np.nan, np.nan, np.nan, np.int64(-1), np.nan,
            np.nan, 0, scored, T, D, W, mean, var, rul, mean, mean)


@numba.njit(cache=True)
def replan(linearize, paris, dist, width, height, terrain, obstacle, rate, drive_rate, quantum,
           inf, speeds, cand_nodes, length, cell_a, cell_b, belief_terrain, phase, partial, dt,
           memo, tails, stack, stamp, params, mean0, var0, q, critical, z_alpha, floor, w_time,
           w_terrain, w_prognosis, mode):  # pragma: no cover - compiled
    """Steps 3 and 4 of a replan in one call (module docstring), the EKF over the model's
    compiled ``linearize`` (``paris``: the Paris law's, whose body the tick inlines), on one
    thread.  Called through a model's binding
    (:data:`BINDINGS`)."""
    first_drive, scored, n_ticks, T, D, W, mean, var, rul = _scored(
        dist, width, height, terrain, obstacle, rate, drive_rate, quantum, inf, speeds,
        cand_nodes, length, cell_a, cell_b, belief_terrain, phase, dt, memo, tails, stack, stamp)
    size = scored.size
    if size == 0:
        return _no_route(scored, T, D, W, mean, var, rul)
    n = cand_nodes.size
    _predict_range(linearize, paris, params, np.int64(0), size, scored, n_ticks, n, cand_nodes,
                   length, first_drive, speeds, drive_rate, memo, phase, partial, dt, mean0, var0,
                   q, critical, z_alpha, floor, mean, var, rul)
    return _finish(scored, n, T, D, W, mean, var, rul, speeds, phase, dt, critical, z_alpha,
                   w_time, w_terrain, w_prognosis, mode)


@numba.njit(cache=True)
def replan_threads(linearize, paris, dist, width, height, terrain, obstacle, rate, drive_rate,
                   quantum, inf, speeds, cand_nodes, length, cell_a, cell_b, belief_terrain, phase,
                   partial, dt, memo, tails, stack, stamp, params, mean0, var0, q, critical,
                   z_alpha, floor, w_time, w_terrain, w_prognosis, mode,
                   threads):  # pragma: no cover - compiled
    """:func:`replan` with the plans' predictions split over ``threads`` threads (the same
    numbers).  A kernel of its own: a replan that stays on one thread (every paper-size one)
    never compiles the threaded loop."""
    first_drive, scored, n_ticks, T, D, W, mean, var, rul = _scored(
        dist, width, height, terrain, obstacle, rate, drive_rate, quantum, inf, speeds,
        cand_nodes, length, cell_a, cell_b, belief_terrain, phase, dt, memo, tails, stack, stamp)
    size = scored.size
    if size == 0:
        return _no_route(scored, T, D, W, mean, var, rul)
    n = cand_nodes.size
    _predict_threads(linearize, paris, params, size, scored, n_ticks, n, cand_nodes, length,
                     first_drive, speeds, drive_rate, memo, phase, partial, dt, mean0, var0, q,
                     critical, z_alpha, floor, mean, var, rul, threads)
    return _finish(scored, n, T, D, W, mean, var, rul, speeds, phase, dt, critical, z_alpha,
                   w_time, w_terrain, w_prognosis, mode)


# ---- the bindings: a model's compiled linearize passed to replan (cached: numba caches a function
# that passes another as ``module.function``; a function passed in from Python would cost a
# lookup of its address at every call)

@numba.njit(cache=True)
def replan_paris(dist, width, height, terrain, obstacle, rate, drive_rate, quantum, inf, speeds,
                 cand_nodes, length, cell_a, cell_b, belief_terrain, phase, partial, dt, memo,
                 tails, stack, stamp, params, mean0, var0, q, critical, z_alpha, floor, w_time,
                 w_terrain, w_prognosis, mode):  # pragma: no cover - compiled
    """:func:`replan` over the Paris law's linearisation."""
    return replan(paris_kernels.linearize_equation, True, dist, width, height, terrain, obstacle,
                  rate, drive_rate, quantum, inf, speeds, cand_nodes, length, cell_a, cell_b,
                  belief_terrain, phase, partial, dt, memo, tails, stack, stamp, params, mean0,
                  var0, q, critical, z_alpha, floor, w_time, w_terrain, w_prognosis, mode)


@numba.njit(cache=True)
def replan_paris_threads(dist, width, height, terrain, obstacle, rate, drive_rate, quantum, inf,
                         speeds, cand_nodes, length, cell_a, cell_b, belief_terrain, phase,
                         partial, dt, memo, tails, stack, stamp, params, mean0, var0, q,
                         critical, z_alpha, floor, w_time, w_terrain, w_prognosis, mode,
                         threads):  # pragma: no cover - compiled
    """:func:`replan_threads` over the Paris law's linearisation."""
    return replan_threads(paris_kernels.linearize_equation, True, dist, width, height, terrain,
                          obstacle, rate, drive_rate, quantum, inf, speeds, cand_nodes, length,
                          cell_a, cell_b, belief_terrain, phase, partial, dt, memo, tails, stack,
                          stamp, params, mean0, var0, q, critical, z_alpha, floor, w_time,
                          w_terrain, w_prognosis, mode, threads)


#: the compiled ``linearize`` equations the fast path has a binding for, and the bindings (one
#: thread, several threads)
BINDINGS = {paris_kernels.linearize_equation: (replan_paris, replan_paris_threads)}




class FusedReplan:
    """The fast path of one planner: the components' constants for :func:`replan`.

    :meth:`of` gives one when it applies to the planner's components (module docstring), else
    None; :meth:`__call__` runs it on one replan's field and candidates."""

    def __init__(self, fault_model: Any, prognoser: Any, cost_fn: Any, speeds: np.ndarray,
                 dt: float, when_infeasible: str, goal: tuple[int, int]) -> None:
        self.prognoser = prognoser
        self.goal = goal
        self.kernel, self.kernel_threads = BINDINGS[compiled_equation(fault_model, "linearize")]
        self.params = np.ascontiguousarray(fault_model.equation_parameters(), dtype=np.float64)
        self.ekf = (float(fault_model.process_var), float(fault_model.critical),
                    float(prognoser.z_alpha), float(fault_model.floor))
        self.weights = (float(cost_fn.w_time), float(cost_fn.w_terrain),
                        float(cost_fn.w_prognosis))
        self.mode = MODE_CODES[when_infeasible]
        self.speeds = np.ascontiguousarray(speeds, dtype=np.float64)
        self.dt = float(dt)
        self.slowest = float(self.speeds.min())
        self._compiled: set[Any] = set()

    @classmethod
    def of(cls, planner: Any) -> FusedReplan | None:
        """The fast path of ``planner`` (a :class:`~missionsim.planning.step.Planner`), or None
        when one of its components is not the built-in one it computes."""
        from missionsim.planning.costs import WeightedCost
        from missionsim.planning.fields.corner_dijkstra import CornerGraphPlans

        ekf = sys.modules.get("missionsim.health.ekf")  # not imported: not the EKF prognoser
        if not (ekf is not None and type(planner.prognoser) is ekf.EKFPrognoser
                and planner.prognoser.model is planner.fault_model
                and type(planner.cost_fn) is WeightedCost
                and isinstance(planner.strategy, CornerGraphPlans)
                and not planner.strategy.reference
                and planner.unseen_terrain == "belief"
                and planner.when_infeasible in MODE_CODES
                and compiled_equation(planner.fault_model, "linearize") in BINDINGS):
            return None
        return cls(planner.fault_model, planner.prognoser, planner.cost_fn, planner.speeds,
                   planner.dt, planner.when_infeasible, planner.goal)

    def __call__(self, strategy: Any, dist: np.ndarray, cells: Any, tr: Any,
                 targets: np.ndarray, belief_terrain: np.ndarray, position: tuple[float, float],
                 phase: float, partial: float) -> Outcome:
        """Steps 3 and 4 of a replan over the field ``dist`` of the corner-graph strategy
        ``strategy``, the ``cells`` (:class:`~missionsim.planning.rates.CellArrays`), the
        candidates' traversals ``tr`` and node indices ``targets``, the vehicle at ``position``."""
        spec = strategy.spec
        graph = strategy.corner_map(cells)
        paths = strategy.paths
        q, critical, z_alpha, floor = self.ekf
        p = self.prognoser
        # the plan-ticks of the batch, from below: the straight line to the goal at the slowest
        # speed (the threads never change the numbers)
        ticks = math.dist(position, self.goal) / (self.slowest * self.dt)
        args = (dist if dist.flags.c_contiguous else np.ascontiguousarray(dist), spec.width,
                spec.height, graph.terrain, graph.obstacle, graph.rate, graph.drive_rate,
                graph.quantum, graph.inf, self.speeds, targets, tr.length, tr.cell_a, tr.cell_b,
                belief_terrain.reshape(-1), float(phase), float(partial), self.dt, paths.hops,
                paths.tails, paths.stack, np.int32(strategy.stamp), self.params, float(p.mean),
                float(p.var), q, critical, z_alpha, floor, *self.weights, self.mode)
        threads = work_threads(int(targets.size * self.speeds.size * ticks))
        kernel: Any = self.kernel
        if threads > 1:
            kernel, args = self.kernel_threads, (*args, threads)  # type: ignore[assignment]
        if kernel not in self._compiled:
            with warnings.catch_warnings():  # compiling: numba calls first-class functions
                warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)  # "experimental"
                out = Outcome(*kernel(*args))
            self._compiled.add(kernel)
            return out
        return Outcome(*kernel(*args))
