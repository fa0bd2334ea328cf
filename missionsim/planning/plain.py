"""The plain numpy/scipy planner pipeline (``field="reference"``): the oracle the compiled kernels
of :class:`missionsim.planning.step.Planner` are tested against (tests/test_speed_work.py,
tests/test_kernels.py).  Same layouts, same numbers to rounding, many times slower."""

from __future__ import annotations

import math

import numpy as np

from missionsim.world.geometry import load, traverse_reference
from missionsim.world.grid import edge_terrain


def candidates(planner, s: tuple[float, float], belief) -> tuple[np.ndarray, object]:
    """:meth:`Planner.candidates` with numpy segment traversal."""
    x, y, r = s[0], s[1], planner.sensor_range
    xs = np.arange(max(0, math.ceil(x - r - 1e-12)), min(planner.grid.width, math.floor(x + r + 1e-12)) + 1)
    ys = np.arange(max(0, math.ceil(y - r - 1e-12)), min(planner.grid.height, math.floor(y + r + 1e-12)) + 1)
    gx, gy = np.meshgrid(xs, ys)  # row-major in y: sorted by node index y * (W + 1) + x
    nodes = np.stack([gx.ravel(), gy.ravel()], axis=1).astype(float)
    nodes = nodes[(nodes[:, 0] != x) | (nodes[:, 1] != y)]
    if nodes.size == 0:
        return nodes, None
    tr = traverse_reference(np.asarray(s, dtype=float), nodes, planner.grid.width,
                            planner.grid.height)
    ok = ~tr.enters_obstacle(belief.observed_obstacle)
    tr = type(tr)(length=tr.length[ok], cell_a=tr.cell_a[ok], cell_b=tr.cell_b[ok])
    return nodes[ok], tr


def first_pieces(planner, tr, terrain: np.ndarray):
    """Lengths, terrains and per-speed drives (S, n, m) of the pieces of the segments s -> s',
    from the fault model's ``drive``, and the segments' weights (S, n) from the cost function's
    rates of their terrain."""
    first_len = tr.length
    first_te = np.where(first_len > 0, tr.terrain(terrain.ravel()), 0.0)
    v = planner.speeds[:, None, None]
    first_drive = np.where(first_len > 0,
                           planner.fault_model.drive(load(first_te, v), first_len / v), 0.0)
    rate, _ = planner.rates.rates(first_te.ravel())
    weight = (rate.reshape(planner.speeds.size, *first_te.shape) * first_len).sum(axis=2)
    return first_len, first_te, np.ascontiguousarray(first_drive), weight

def profiles(planner, nodes: np.ndarray, tr, terrain: np.ndarray, phase: float, partial: float):
    """:meth:`Planner.profiles` with the explicit corner graph and scipy's Dijkstra: same layout,
    same numbers: (T, D, W, n_ticks, drives)."""
    fields = planner.graph.fields(terrain, planner.grid.obstacle, planner.goal_index, planner.speeds,
                               planner.cost_fn, planner.fault_model, planner.scales)
    first_len, first_te, first_drive, first_weight = first_pieces(planner, tr, terrain)
    edge_te = edge_terrain(terrain.ravel(), planner.graph.cell_a, planner.graph.cell_b)
    node_idx = planner._node_index(nodes)
    n = node_idx.size
    S = planner.speeds.size
    T = np.full(S * n, np.inf)
    D = np.full(S * n, np.inf)
    rows = []
    for k, (speed, field) in enumerate(zip(planner.speeds, fields)):
        reach = np.isfinite(field.cost[node_idx])
        if not reach.any():
            continue
        paths = planner.graph.paths(field, node_idx[reach])
        a, b = paths[:, :-1], paths[:, 1:]
        valid = b >= 0
        a_safe = np.maximum(a, 0)
        eid = np.where(valid, planner.graph.edges_between(a_safe, np.where(valid, b, a_safe)), 0)
        e_len = np.where(valid, planner.graph.length[eid], 0.0)
        e_te = np.where(valid, edge_te[eid], 0.0)
        length = np.concatenate([first_len[reach], e_len], axis=1)
        te = np.concatenate([first_te[reach], e_te], axis=1)
        duration = length / speed
        drive = np.where(length > 0, planner.fault_model.drive(load(te, speed), duration), 0.0)
        pairs = k * n + np.flatnonzero(reach)
        T[pairs] = duration.sum(axis=1)
        D[pairs] = (te * length).sum(axis=1)
        rows.append((pairs, duration, drive))
    tail = np.stack([field.cost[node_idx] for field in fields])  # (S, n), +inf: unreachable
    weight = (first_weight + tail).reshape(-1)
    n_ticks = np.zeros(S * n, dtype=np.int64)
    drives = np.zeros((S * n, 1))
    if rows:
        tick, counts = tick_drives([(d, k) for _, d, k in rows], phase, partial, planner.dt)
        pairs = np.concatenate([p for p, _, _ in rows])
        drives = np.zeros((S * n, tick.shape[1]))
        drives[pairs] = tick
        n_ticks[pairs] = counts
    return T, D, weight, n_ticks, drives

def tick_drives(rows, phase: float, partial: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Bin each plan's drive into health ticks starting at the last tick boundary.

    The first tick holds the drive already applied since that boundary plus the plan's drive
    until the next boundary.  Returns (n, T) drives and each plan's tick count.
    """
    width = max(d.shape[1] for d, _ in rows)
    n = sum(d.shape[0] for d, _ in rows)
    dur = np.zeros((n, width))
    drv = np.zeros((n, width))
    r = 0
    for d, k in rows:
        dur[r:r + d.shape[0], :d.shape[1]] = d
        drv[r:r + d.shape[0], :d.shape[1]] = k
        r += d.shape[0]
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
