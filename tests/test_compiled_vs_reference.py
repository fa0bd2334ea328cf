"""Compiled kernels agree with their plain references."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import missionsim
from missionsim.config import FaultConfig
from missionsim.health.ekf import ekf_predict, ekf_predict_reference
from missionsim.health.paris import ParisLaw
from missionsim.kernel.mission import build_components
from missionsim.planning import profiles
from missionsim.planning.fields import corner_dijkstra, corner_graph
from missionsim.planning.fields.corner_graph import Q_INF
from missionsim.planning.fields.reference import CornerGraph
from missionsim.planning.step import Planner
from missionsim.world.grid import grid_for
from missionsim.world.sensing import Belief

WEIGHTS = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.2, 0.3, 0.5)]


def _planner(map_seed, weights, estimator="fixed", field="auto"):
    sc = missionsim.load_scenario({
        "name": "k", "map": {"seed": map_seed, "width": 16, "height": 12,
                             "probabilities": [0.2, 0.2, 0.2, 0.1, 0.3]},
        "vehicle": {"start": [1, 1], "goal": [14, 10]},
        "cost": dict(zip(("w_time", "w_terrain", "w_prognosis"), weights)),
        "estimator": {"method": estimator}})
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    planner = Planner(grid, sc, fm, prog, cost, field=field)
    return planner, Belief(grid, est)


def _swept(map_seed):
    """A weighted planner after one sweep at (5, 4): the planner, the flat belief terrain and
    its rates."""
    planner, belief = _planner(map_seed, (0.2, 0.3, 0.5))
    belief.sweep((5.0, 4.0), 4)
    planner.prepare(belief.terrain)
    te = belief.terrain.ravel()
    rate, _ = planner.rates.rates(te)
    return planner, te, rate


@pytest.mark.parametrize("weights", WEIGHTS)
@pytest.mark.parametrize("map_seed", [0, 1, 2])
def test_compiled_fields_equal_scipy(map_seed, weights):
    planner, belief = _planner(map_seed, weights)
    rng = np.random.default_rng(map_seed)
    g = CornerGraph(planner.grid.width, planner.grid.height)
    for _ in range(4):
        belief.sweep((float(rng.integers(0, 17)), float(rng.integers(0, 13))), 4)
        planner.prepare(belief.terrain)
        g.quantum = planner.quantum
        costs = g.edge_weights(belief.terrain, planner.grid.obstacle, planner.speeds,
                               planner.cost_fn, planner.fault_model, planner.scales)
        te = belief.terrain.ravel()
        rate, _ = planner.rates.rates(te)
        dist = corner_dijkstra.dijkstra(planner.grid.width, planner.grid.height, te,
                                        planner.grid.obstacle, rate, planner.quantum,
                                        planner.goal_index, Q_INF, np.zeros(0, np.int64))
        for k, q in enumerate(costs.qweight):
            # exact integers: the compiled Dijkstra and scipy's agree to the last unit
            np.testing.assert_array_equal(dist[k], g.reference_distances(q, planner.goal_index))
            # and the quantised field is the float field to within the quantum
            ref = g.fields(belief.terrain, planner.grid.obstacle, planner.goal_index,
                           planner.speeds, planner.cost_fn, planner.fault_model, planner.scales)[k]
            fin = dist[k] < Q_INF
            np.testing.assert_array_equal(fin, np.isfinite(ref.cost))
            np.testing.assert_array_equal(dist[k][fin] / g.quantum, ref.cost[fin])
            # canonical next hops: every reachable node but the goal steps to a neighbour whose
            # distance plus the edge's weight is its own
            hop = g.canonical_next_hop(dist[k], q)
            nodes = np.flatnonzero(fin & (dist[k] > 0))
            assert (hop[nodes] >= 0).all()
            eids = g.edges_between(nodes, hop[nodes])
            np.testing.assert_array_equal(dist[k][nodes], dist[k][hop[nodes]] + q[eids])


@pytest.mark.parametrize("weights", WEIGHTS)
@pytest.mark.parametrize("state", [((1.0, 1.0), 0.0, 0.0), ((6.5, 4.0), 0.37, 0.02),
                                   ((9.0, 7.25), 0.999, 1.3), ((13.0, 9.0), 0.5, 0.0)])
def test_compiled_profiles_equal_reference(weights, state):
    planner, belief = _planner(3, weights, estimator="running_average")
    reference, _ = _planner(3, weights, estimator="running_average", field="reference")
    position, phase, partial = state
    belief.sweep((1.0, 1.0), 4)
    belief.sweep(position, 4)
    planner.prepare(belief.terrain)
    reference.prepare(belief.terrain)
    nodes, tr = planner.candidates(position, belief)
    T, D, W, n, drives = planner.profiles(position, nodes, tr, belief.terrain, phase, partial)
    T0, D0, W0, n0, drives0 = reference.profiles(position, nodes, tr, belief.terrain, phase,
                                                 partial)
    np.testing.assert_array_equal(np.isfinite(T), np.isfinite(T0))
    ok = np.isfinite(T0)
    np.testing.assert_array_equal(np.isfinite(W), ok)
    np.testing.assert_allclose(T[ok], T0[ok], rtol=1e-12)
    np.testing.assert_allclose(D[ok], D0[ok], rtol=1e-12)
    np.testing.assert_allclose(W[ok], W0[ok], rtol=1e-12)
    np.testing.assert_array_equal(n[ok], n0[ok])
    np.testing.assert_allclose(drives[ok], drives0[ok], rtol=1e-9, atol=1e-10)
    # every plan's tick drives add up to its whole drive, the partial tick included
    assert np.all(drives[ok].sum(axis=1) >= partial - 1e-12)


@pytest.mark.parametrize("state", [(0.0, 0.01), (-1.0, 0.005), (5.0, 0.1), (0.0, 0.0)])
def test_compiled_ekf_prediction_equals_reference(state):
    model = ParisLaw(FaultConfig(critical=300.0))
    rng = np.random.default_rng(7)
    drives = rng.uniform(0.0, 2.5, size=(150, 120))
    n_ticks = rng.integers(1, 121, size=150)
    a = ekf_predict(model, *state, drives, n_ticks, 1.645)
    b = ekf_predict_reference(model, *state, drives, n_ticks, 1.645)
    np.testing.assert_allclose(a.mean, b.mean, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.var, b.var, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(a.rul_ticks, b.rul_ticks)


def test_compiled_traversal_equals_numpy_traversal():
    from missionsim.world.geometry import traverse, traverse_reference

    rng = np.random.default_rng(11)
    w, h = 20, 16
    for _ in range(400):
        n = int(rng.integers(1, 60))
        p0 = rng.integers(0, [w + 1, h + 1], size=2).astype(float)
        if rng.random() < 0.5:  # a point on a cell edge
            axis = int(rng.integers(2))
            p0[axis] = min(p0[axis] + rng.uniform(0.01, 0.99), (w, h)[axis])
        p1 = rng.integers(0, [w + 1, h + 1], size=(n, 2)).astype(float)
        if rng.random() < 0.3:  # segments along a grid line
            p1[:, int(rng.integers(2))] = p0[0]
        a, b = traverse(p0, p1, w, h), traverse_reference(p0, p1, w, h)
        np.testing.assert_array_equal(a.length, b.length)
        pos = b.length > 0
        np.testing.assert_array_equal(a.cell_a[pos], b.cell_a[pos])
        np.testing.assert_array_equal(a.cell_b[pos], b.cell_b[pos])


@pytest.mark.parametrize("map_seed", [0, 1, 2, 3])
def test_dijkstra_stopped_at_targets_reads_the_same_paths(map_seed):
    planner, te, rate = _swept(map_seed)
    rng = np.random.default_rng(map_seed)
    w, h, obstacle = planner.grid.width, planner.grid.height, planner.grid.obstacle
    full = corner_dijkstra.dijkstra(w, h, te, obstacle, rate, planner.quantum,
                                    planner.goal_index, Q_INF, np.zeros(0, np.int64))
    targets = rng.choice(full.shape[1], size=12, replace=False).astype(np.int64)
    part = corner_dijkstra.dijkstra(w, h, te, obstacle, rate, planner.quantum,
                                    planner.goal_index, Q_INF, targets)
    for s in range(rate.shape[0]):
        np.testing.assert_array_equal(part[s, targets], full[s, targets])
        for t in targets:
            paths = []
            for dist in (part[s], full[s]):
                u, path = int(t), [int(t)]
                while True:
                    v, _, _ = corner_graph.next_hop(u, dist, w, h, te, obstacle, rate[s],
                                                    planner.quantum, Q_INF)
                    if v < 0:
                        break
                    path.append(v)
                    u = v
                paths.append(path)
            assert paths[0] == paths[1]


def test_threaded_kernels_give_the_serial_numbers():
    from missionsim.health import filter_kernels, paris_kernels

    model = ParisLaw(FaultConfig(critical=300.0))
    rng = np.random.default_rng(3)
    drives = rng.uniform(0.0, 2.5, size=(101, 400))
    n_ticks = rng.integers(0, 401, size=101)
    args = (0.0, 0.01, drives, n_ticks.astype(np.int64), model.process_var, model.critical,
            1.645, model.floor)
    params = model.equation_parameters()
    serial = paris_kernels.EQUATIONS.bindings.ekf_predict(params, *args)
    threaded = paris_kernels.EQUATIONS.bindings.ekf_predict_threads(params, *args, 2)
    for a, b in zip(serial, threaded):
        np.testing.assert_array_equal(a, b)
    # the bindings are the filter's loops over the law's equation, and so are the unbound calls
    for a, b in zip(serial, filter_kernels.ekf_predict(paris_kernels.linearize_equation, params,
                                                       *args)):
        np.testing.assert_array_equal(a, b)
    # binning: the same plans split over two threads
    planner, belief = _planner(3, (0.2, 0.3, 0.5))
    belief.sweep((6.0, 5.0), 4)
    planner.prepare(belief.terrain)
    nodes, tr = planner.candidates((6.0, 5.0), belief)
    T, D, _, n, drives = planner.profiles((6.0, 5.0), nodes, tr, belief.terrain, 0.4, 0.1)
    cells, _ = planner.window.cells(belief.terrain, None)
    first_len, _, first_drive, _ = planner.window.first_pieces(tr, belief.terrain, cells)
    again = np.zeros_like(drives)
    profiles._bin_pairs_threads(again, T, n, nodes.shape[0], planner.node_index(nodes),
                                first_len, first_drive, planner.speeds, cells.drive_rate,
                                planner.strategy.paths.hops, 0.4, 0.1, planner.dt, 2)
    np.testing.assert_array_equal(again, drives)


@pytest.mark.parametrize("map_seed", [0, 1, 2, 3])
def test_compiled_window_equals_reference(map_seed):
    """The compiled candidates and first pieces equal the numpy ones, at nodes, on cell edges
    and inside cells, near the border and next to observed obstacles."""
    planner, belief = _planner(map_seed, (0.2, 0.3, 0.5))
    reference, _ = _planner(map_seed, (0.2, 0.3, 0.5), field="reference")
    rng = np.random.default_rng(map_seed)
    points = [(0.0, 0.0), (16.0, 12.0), (3.5, 7.0), (8.0, 0.25)]
    points += [(float(x), float(y)) for x, y in rng.uniform(0, [16, 12], size=(8, 2))]
    for k, s in enumerate(points):
        belief.sweep(s, 4)
        if k == 0:
            planner.prepare(belief.terrain)
            reference.prepare(belief.terrain)
        cells, _ = planner.window.cells(belief.terrain, None)
        nodes, tr = planner.candidates(s, belief)
        nodes0, tr0 = reference.candidates(s, belief)
        np.testing.assert_array_equal(nodes, nodes0)
        np.testing.assert_array_equal(tr.length, tr0.length)
        np.testing.assert_array_equal(tr.cell_a, tr0.cell_a)
        np.testing.assert_array_equal(tr.cell_b, tr0.cell_b)
        length, te, drive, weight = planner.window.first_pieces(tr, belief.terrain, cells)
        cells0, _ = reference.window.cells(belief.terrain, None)
        length0, te0, drive0, weight0 = reference.window.first_pieces(tr, belief.terrain, cells0)
        np.testing.assert_array_equal(te, te0)
        np.testing.assert_allclose(drive, drive0, rtol=1e-13, atol=0.0)
        np.testing.assert_allclose(weight, weight0, rtol=1e-12, atol=0.0)


def test_memoised_rates_equal_direct_rates():
    """The rates the planner writes for changed cells, computed and then served from the memo
    by terrain value, are CellRates.rates of those cells' terrain."""
    planner, belief = _planner(4, (0.2, 0.3, 0.5))
    belief.sweep((5.0, 5.0), 4)
    planner.prepare(belief.terrain)
    planner.window.cells(belief.terrain, None)
    terrain = belief.terrain.copy()
    cells = np.arange(44, dtype=np.int64)
    for values in ([0.1, 0.55, 0.1, 0.999], [0.999, 0.35, 0.1, 0.55]):  # new values, then memo
        terrain.ravel()[cells[-4:]] = values
        table, _ = planner.window.cells(terrain, cells)
        rate0, drive_rate0 = planner.rates.rates(terrain.ravel()[cells])
        np.testing.assert_array_equal(table.rate[:, cells], rate0)
        np.testing.assert_array_equal(table.drive_rate[:, cells], drive_rate0)


@pytest.mark.parametrize("p2", [0.5, 0.3])
def test_scalar_tick_paths_equal_array_paths(p2):
    from missionsim.health.ekf import tick_linearizer

    model = ParisLaw(FaultConfig(p2=p2, critical=300.0))
    tick = tick_linearizer(model)
    assert tick != model.linearize  # the compiled equation
    rng = np.random.default_rng(11)
    for mean, var, drive in zip(rng.normal(0.0, 2.0, 200), rng.uniform(1e-6, 1.0, 200),
                                rng.uniform(0.0, 3.0, 200)):
        m, j = tick(mean, var, drive)
        m0, j0 = model.linearize(np.array([mean]), np.array([var]), np.array([drive]))
        assert m == pytest.approx(float(m0[0]), rel=1e-13, abs=1e-15)
        assert j == pytest.approx(float(j0[0]), rel=1e-13)
    # the scalar truth step draws the same noise and gives the same numbers as the array one
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    f, g = 0.3, np.array(0.3)
    for drive in rng.uniform(0.0, 3.0, 100):
        f = model.truth_step(f, float(drive), a)
        g = model.truth_step(g, float(drive), b)
        assert isinstance(f, float) and f == float(g)


def test_edge_cells_follow_the_explicit_graph():
    """The cell an edge of the implicit graph takes is the explicit corner graph's: a diagonal
    its own cell, an axis edge the smaller terrain beside it, blocked at the obstacle threshold.
    NaN terrain (only a plugin estimator could produce it) never wins an axis edge and does not
    block a diagonal (the comparisons of the original rule)."""
    from missionsim.world.grid import corner_edges

    rng = np.random.default_rng(8)
    w, h = 7, 5
    for with_nan in (False, True):
        values = [0.1, 0.55, 1.0, np.nan] if with_nan else [0.1, 0.55, 0.75, 1.0]
        terrain = rng.choice(values, size=w * h)
        u, v, _, cell_a, cell_b = corner_edges(w, h)
        for e in range(u.size):
            x, y = u[e] % (w + 1), u[e] // (w + 1)
            dx, dy = v[e] % (w + 1) - x, v[e] // (w + 1) - y
            got = corner_graph.edge_cell(x, y, dx, dy, w, h, terrain, 1.0)
            cells = [c for c in (cell_a[e], cell_b[e]) if c >= 0]
            if dx != 0 and dy != 0:
                want = -1 if terrain[cells[0]] >= 1.0 else cells[0]
            else:
                finite = [c for c in cells if not np.isnan(terrain[c])]
                best = min(finite, key=lambda c: (terrain[c], cells.index(c)), default=-1)
                want = best if best >= 0 and terrain[best] < 1.0 else -1
            assert got == want, (e, x, y, dx, dy)


def test_a_mission_result_takes_frames_or_rows():
    from missionsim.kernel.mission import MissionResult

    steps = pd.DataFrame({"t": [0.0]})
    result = MissionResult({"name": "x", "outcome": "goal_reached"}, steps, [], None, None)
    assert result.steps is steps and result.plans.empty
    assert "goal_reached" in repr(result)


def test_compiled_weighted_score_equals_the_numpy_expression():
    from missionsim.planning.costs import minmax, weighted_score

    rng = np.random.default_rng(4)
    for _ in range(300):
        n = int(rng.integers(1, 300))
        T, D, P = rng.uniform(0, 100, n), rng.uniform(0, 10, n), rng.uniform(0, 1e3, n)
        if rng.random() < 0.3:
            D[:] = 3.0  # a term equal for all pairs becomes 0
        w = rng.dirichlet([1.0, 1.0, 1.0])
        want = w[0] * minmax(T) + w[1] * minmax(D) + w[2] * minmax(P)
        np.testing.assert_array_equal(weighted_score(T, D, P, *w), want)


@pytest.mark.parametrize("map_seed", [0, 1, 2])
def test_dijkstra_leaves_the_canonical_next_hops(map_seed):
    """The hops the search records for the nodes it settles are next_hop's on the final field."""
    planner, te, rate = _swept(map_seed)
    rng = np.random.default_rng(map_seed)
    w, h, obstacle = planner.grid.width, planner.grid.height, planner.grid.obstacle
    n = (w + 1) * (h + 1)
    for targets in (np.zeros(0, np.int64), rng.choice(n, size=10, replace=False)):
        memo = np.zeros((rate.shape[0], n, profiles.MEMO_COLUMNS), dtype=np.int32)
        dist = corner_dijkstra.dijkstra_hops(w, h, te, obstacle, rate, planner.quantum,
                                             planner.goal_index, Q_INF,
                                             targets.astype(np.int64), memo, np.int32(7))
        np.testing.assert_array_equal(
            dist, corner_dijkstra.dijkstra(w, h, te, obstacle, rate, planner.quantum,
                                           planner.goal_index, Q_INF, targets.astype(np.int64)))
        for s in range(rate.shape[0]):
            settled = np.flatnonzero(memo[s, :, 3] == 7)
            assert targets.size or settled.size == np.count_nonzero(dist[s] < Q_INF)
            for u in settled:
                v, cell, length = corner_graph.next_hop(u, dist[s], w, h, te, obstacle,
                                                        rate[s], planner.quantum, Q_INF)
                assert (memo[s, u, 0], memo[s, u, 1], memo[s, u, 2]) == (v, cell, int(length > 1))


@pytest.mark.parametrize("seed", range(4))
def test_compiled_tick_binning_equals_the_reference(seed):
    """The one compiled tick binning (piece by piece) and the numpy one (the cumulative drive
    interpolated at the tick boundaries) bin the same plans to the same numbers."""
    rng = np.random.default_rng(seed)
    n, m = 40, 12
    duration = rng.uniform(0.0, 2.0, size=(n, m)) * (rng.random((n, m)) < 0.8)
    duration[:, m // 2:] *= rng.random((n, 1)) < 0.5  # zero-padded rows
    drive = duration * rng.uniform(0.0, 3.0, size=(n, m))
    phase, partial, dt = float(rng.uniform(0.0, 0.5)), float(rng.uniform(0.0, 0.1)), 0.5
    got, n_got = profiles.tick_drives(duration, drive, phase, partial, dt)
    want, n_want = profiles.tick_drives_reference(duration, drive, phase, partial, dt)
    np.testing.assert_array_equal(n_got, n_want)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got.sum(axis=1), partial + drive.sum(axis=1), rtol=1e-9)
