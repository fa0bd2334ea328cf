"""Plans over Field D* paths: time, terrain and per-tick drives of every (candidate, speed)
pair whose tail follows the interpolated field (the ``cost_to_go = "field_dstar"`` option)."""

from __future__ import annotations

import numba
import numpy as np

from missionsim.planning.fieldstar import INF, cell_costs, extract_paths
from missionsim.world.geometry import traverse


@numba.njit(cache=True)
def _bin_rows(duration, drive, phase, partial, dt, n_ticks):  # pragma: no cover - compiled
    """drives[r, t] = C_r((t + 1) dt) - C_r(t dt), C_r the cumulative drive of row r, linear
    over each piece: through (0, 0), (phase, partial), then the pieces'."""
    out = np.zeros((duration.shape[0], n_ticks.max()))
    for r in range(duration.shape[0]):
        x0, f0, x1, f1, j, prev = 0.0, 0.0, phase, partial, 0, 0.0
        for t in range(n_ticks[r]):
            q = (t + 1) * dt
            while x1 < q and j < duration.shape[1]:
                x0, f0 = x1, f1
                x1, f1 = x1 + duration[r, j], f1 + drive[r, j]
                j += 1
            cum = f1 if (q >= x1 or x1 <= x0) else f0 + (f1 - f0) * (q - x0) / (x1 - x0)
            out[r, t] = cum - prev
            prev = cum
    return out


def tick_drives(duration: np.ndarray, drive: np.ndarray, phase: float, partial: float,
                dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Bin plans' pieces (rows of ``duration``, ``drive``: (n, m), zero-padded) into health ticks
    from the last tick boundary, ``phase`` ago, the first tick also holding ``partial``, as
    ``Planner._tick_drives``: ((n, horizon) drives, (n,) tick counts)."""
    end = phase + np.cumsum(duration, axis=1)[:, -1]
    n_ticks = np.maximum(1, np.ceil(end / dt - 1e-9)).astype(np.int64)
    return _bin_rows(np.ascontiguousarray(duration, dtype=float),
                     np.ascontiguousarray(drive, dtype=float), float(phase), float(partial),
                     float(dt), n_ticks), n_ticks


def fieldstar_profiles(g: np.ndarray, width: int, height: int, terrain: np.ndarray,
                       obstacle: float, rate: np.ndarray, drive_rate: np.ndarray,
                       speeds: np.ndarray, cand_nodes: np.ndarray, first_len: np.ndarray,
                       first_te: np.ndarray, first_drive: np.ndarray, phase: float,
                       partial: float, dt: float, *, goal: int | None = None,
                       max_points: int | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """T, D, tick counts and per-tick drives of every plan s -> s' -> goal, laid out as
    ``Planner.profiles_reference``: pair p = speed * n + candidate; T = D = +inf, 0 ticks and
    a zero drive row where s' cannot reach the goal; drives (S*n, horizon).

    A plan is the segment s -> s' (pieces ``first_len``, ``first_te`` (n, M) and
    ``first_drive`` (S, n, M)), then :func:`extract_path` from s' at that speed.  Its segments
    are split by :func:`missionsim.world.geometry.traverse`, as in ``polyline_profile``.  A
    piece takes its cell, or on a shared edge the smaller-terrain one (SPEC 2.2, the first on a
    tie), and costs time l / v, terrain te * l and drive l * drive_rate[s, cell].  ``goal``
    defaults to the node where g = 0, ``max_points`` to 4 (W + H).
    """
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
