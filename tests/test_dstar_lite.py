"""The incremental field (D* Lite) equals the from-scratch field exactly where plans read it;
its indexed heap and the changed cells' corners equal plain references."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from missionsim.config import FaultConfig
from missionsim.health.paris import ParisLaw
from missionsim.planning.costs import Scales, WeightedCost
from missionsim.planning.fields.corner_dijkstra import dijkstra
from missionsim.planning.fields.corner_graph import Q_INF, next_hop, quantum_for
from missionsim.planning.fields.dstar_lite import DStarLiteState
from missionsim.planning.rates import CellRates
from missionsim.world.estimators import FixedGuess
from missionsim.world.grid import Grid
from missionsim.world.sensing import Belief

SPEEDS = np.array([0.2, 0.25, 0.4])
VALUES = np.array([0.1, 0.35, 0.55, 0.75, 1.0])


def _window_nodes(pos, r, w, h):
    x, y = pos
    xs = np.arange(max(0, math.ceil(x - r)), min(w, math.floor(x + r)) + 1)
    ys = np.arange(max(0, math.ceil(y - r)), min(h, math.floor(y + r)) + 1)
    gx, gy = np.meshgrid(xs, ys)
    return (gy.ravel() * (w + 1) + gx.ravel()).astype(np.int64)


def _canonical_path(u, dist, w, h, te, obstacle, rate, quantum):
    path = [u]
    while True:
        v, _, _ = next_hop(u, dist, w, h, te, obstacle, rate, quantum, Q_INF)
        if v < 0:
            return path
        path.append(v)
        u = v


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("weights", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
                                     (0.2, 0.3, 0.5)])
def test_incremental_equals_from_scratch(seed, weights):
    rng = np.random.default_rng(seed)
    w, h = int(rng.integers(8, 24)), int(rng.integers(8, 20))
    terrain = rng.choice(VALUES, size=(h, w), p=[0.25, 0.2, 0.2, 0.15, 0.2])
    grid = Grid(terrain=terrain, obstacle=1.0)
    belief = Belief(grid, FixedGuess(types.SimpleNamespace(guess=0.55)))
    goal = int(rng.integers(0, (w + 1) * (h + 1)))
    cost = WeightedCost(types.SimpleNamespace(w_time=weights[0], w_terrain=weights[1],
                                              w_prognosis=weights[2]))
    rates = CellRates(SPEEDS, cost, ParisLaw(FaultConfig()), Scales(30.0, 2.0, 5.0))
    lower = rates.rates(np.linspace(0.0, 1.0, 65))[0].min(axis=1)
    quantum = quantum_for(float(rates.rates(np.array([1.0]))[0].max()) * math.sqrt(2),
                          (w + 1) * (h + 1))
    r = int(rng.integers(1, 5))
    field = DStarLiteState(w, h, goal, 1.0, quantum, lower, math.sqrt(2) * r, Q_INF)
    te_prev = belief.terrain.ravel().copy()
    pos = (float(rng.integers(0, w + 1)), float(rng.integers(0, h + 1)))
    for _ in range(12):
        belief.sweep(pos, r)
        te = np.ascontiguousarray(belief.terrain.ravel())
        changed = np.flatnonzero(te != te_prev)
        te_prev = te.copy()
        rate, _ = rates.rates(te)
        targets = _window_nodes(pos, r, w, h)
        g = field.update(te, rate, changed, pos, targets)
        full = dijkstra(w, h, te, 1.0, rate, quantum, goal, Q_INF, np.zeros(0, np.int64))
        for s in range(SPEEDS.size):
            np.testing.assert_array_equal(g[s, targets], full[s, targets])
            for t in targets:
                p_inc = _canonical_path(int(t), g[s], w, h, te, 1.0, rate[s], quantum)
                p_ref = _canonical_path(int(t), full[s], w, h, te, 1.0, rate[s], quantum)
                assert p_inc == p_ref
                np.testing.assert_array_equal(g[s, p_inc], full[s, p_inc])
        # a random move, to an edge point now and then
        pos = (float(np.clip(pos[0] + rng.integers(-2, 3), 0, w)),
               float(np.clip(pos[1] + rng.integers(-2, 3), 0, h)))
        if rng.random() < 0.3 and pos[1] < h:
            pos = (pos[0], pos[1] + float(rng.uniform(0.1, 0.9)))


def test_corners_are_the_distinct_corner_nodes_of_the_cells():
    from missionsim.planning.fields.dstar_lite import _corners

    rng = np.random.default_rng(0)
    for w in (1, 5, 17, 1024):
        cells = np.unique(rng.integers(0, w * w, 50))
        want = set()
        for c in cells.tolist():
            i, j = c % w, c // w
            want |= {y * (w + 1) + x for x in (i, i + 1) for y in (j, j + 1)}  # by hand
        np.testing.assert_array_equal(_corners(cells, w), sorted(want))
    assert _corners(np.zeros(0, dtype=np.int64), 5).size == 0


def _reference_heap_ops():
    """D* Lite's indexed heap (planning/fields/heap.py) in plain Python: its oracle, entry for
    entry."""
    def less(h, i, j):
        return h[0][i] < h[0][j] or (h[0][i] == h[0][j] and h[1][i] < h[1][j])

    def swap(h, i, j):
        for a in h[:3]:
            a[i], a[j] = a[j], a[i]
        h[3][h[2][i]], h[3][h[2][j]] = i, j

    def up(h, i):
        while i > 0 and less(h, i, (i - 1) // 2):
            swap(h, i, (i - 1) // 2)
            i = (i - 1) // 2

    def down(h, size, i):
        while 2 * i + 1 < size:
            c = 2 * i + 1
            if c + 1 < size and less(h, c + 1, c):
                c += 1
            if not less(h, c, i):
                break
            swap(h, i, c)
            i = c

    def put(h, size, u, k1, k2):
        i = h[3][u]
        if i < 0:
            h[0][size], h[1][size], h[2][size], h[3][u] = k1, k2, u, size
            up(h, size)
            return size + 1
        h[0][i], h[1][i] = k1, k2
        up(h, i)
        down(h, size, h[3][u])
        return size

    def remove(h, size, u):
        i = h[3][u]
        if i < 0:
            return size
        if i != size - 1:
            swap(h, i, size - 1)
        h[3][u] = -1
        size -= 1
        if i < size:
            moved = h[2][i]
            up(h, i)
            down(h, size, h[3][moved])
        return size

    return put, remove


def test_the_indexed_heap_equals_its_plain_reference():
    from missionsim.planning.fields.heap import heap_remove, heap_set

    put, remove = _reference_heap_ops()
    rng = np.random.default_rng(3)
    n = 300
    arrays = [np.zeros(n, dtype=np.int64) for _ in range(3)] + [np.full(n, -1, dtype=np.int64)]
    ref = [a.tolist() for a in arrays]
    size = ref_size = 0
    for _ in range(4000):
        u = int(rng.integers(0, n))
        k1, k2 = int(rng.integers(0, 40)), int(rng.integers(0, 5))  # many ties
        if rng.random() < 0.3:
            size = heap_remove(*arrays, size, u)
            ref_size = remove(ref, ref_size, u)
        else:
            size = heap_set(*arrays, size, u, k1, k2)
            ref_size = put(ref, ref_size, u, k1, k2)
        assert size == ref_size
        for a, b in zip(arrays, ref):
            assert a[:size].tolist() == b[:size] if a is not arrays[3] else a.tolist() == b
    assert size > 50
