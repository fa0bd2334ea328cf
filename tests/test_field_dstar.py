"""Field D* (missionsim.planning.fields.field_dstar, its paths and plan profiles) against
independent oracles.

- The compiled field equals the plain reference.
- Uniform cost: the Euclidean cost <= g <= the octile (8-connected) cost, with equality on axis
  and diagonal lines, strictly below octile off them, and the closed form at offset (2, 1).
- Random maps: g <= the corner-graph distance (scipy Dijkstra; a diagonal runs through its cell,
  an axis edge takes the cheaper of its cells) and >= the Euclidean cost at the least rate,
  with the same unreachable nodes.
- Paths end at the goal and enter no obstacle (dense sampling).  Under uniform cost they cost
  at least the exact any-angle optimum (shortest path on the visibility graph of the nodes)
  and are within a few percent of it.
- Plan profiles: T, D and drives against geometry.polyline_profile and brute-force tick binning.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from missionsim.planning import profiles as fp
from missionsim.planning.fields import field_dstar as fs
from missionsim.planning.fields.field_dstar_paths import extract_path
from missionsim.world.geometry import polyline_profile, traverse

VALUES = np.array([0.1, 0.35, 0.55, 0.75, 1.0])
OBSTACLE = 1.0


def random_map(seed, speeds=2):
    rng = np.random.default_rng(seed)
    w, h = int(rng.integers(6, 13)), int(rng.integers(5, 11))
    terrain = rng.choice(VALUES, size=w * h, p=[0.25, 0.2, 0.2, 0.15, 0.2])
    rate = rng.uniform(0.2, 2.0, (speeds, w * h))
    return w, h, terrain, rate, int(rng.integers((w + 1) * (h + 1)))


def graph_distances(n_nodes, edges, goal):
    """Dijkstra distances to ``goal`` over undirected [(a, b, weight)], inf weights dropped."""
    a, b, wt = (np.array(col, dtype=float) for col in zip(*edges))
    ok = np.isfinite(wt)
    m = coo_matrix((wt[ok], (a[ok].astype(int), b[ok].astype(int))), shape=(n_nodes, n_nodes))
    return dijkstra(m.tocsr(), directed=False, indices=goal)


def corner_distances(w, h, terrain, rate_s, goal):
    """The 8-connected corner graph with the Field D* edge rule, built here from scratch."""
    def cost(i, j):
        if not (0 <= i < w and 0 <= j < h) or terrain[j * w + i] >= OBSTACLE:
            return math.inf
        return rate_s[j * w + i]

    w1, edges = w + 1, []
    for y in range(h + 1):
        for x in range(w + 1):
            n = y * w1 + x
            if x < w:
                edges.append((n, n + 1, min(cost(x, y - 1), cost(x, y))))
            if y < h:
                edges.append((n, n + w1, min(cost(x - 1, y), cost(x, y))))
            if x < w and y < h:
                edges.append((n, n + w1 + 1, math.sqrt(2.0) * cost(x, y)))
                edges.append((n + 1, n + w1, math.sqrt(2.0) * cost(x, y)))
    return graph_distances(w1 * (h + 1), edges, goal)


def visibility_distances(w, h, terrain, goal):
    """Exact any-angle shortest lengths under uniform cost: with whole-cell obstacles an optimal
    path bends only at nodes, so it is a shortest path on the graph of mutually visible nodes."""
    n = (w + 1) * (h + 1)
    xy = np.stack([np.arange(n) % (w + 1), np.arange(n) // (w + 1)], axis=1).astype(float)
    a, b = np.triu_indices(n, 1)
    ok = ~traverse(xy[a], xy[b], w, h).enters_obstacle(terrain >= OBSTACLE)
    d = np.hypot(*(xy[a] - xy[b]).T)
    return graph_distances(n, list(zip(a[ok], b[ok], d[ok])), goal)


def segment_is_free(p, q, w, h, terrain, samples=400):
    """Dense sampling: inside a cell the cell must be free, on a cell edge one of its two
    cells (docs/reference.md §2.2)."""
    t = (np.arange(samples) + 0.5) / samples
    x, y = p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])
    free = terrain.reshape(h, w) < OBSTACLE

    def ok(i, j):
        inside = (i >= 0) & (i < w) & (j >= 0) & (j < h)
        return inside & free[np.clip(j, 0, h - 1), np.clip(i, 0, w - 1)]

    on_x, on_y = np.abs(x - np.round(x)) < 1e-9, np.abs(y - np.round(y)) < 1e-9
    i, j = np.floor(x).astype(int), np.floor(y).astype(int)
    X, Y = np.round(x).astype(int), np.round(y).astype(int)
    good = np.where(on_x & on_y, True,
                    np.where(on_x, ok(X - 1, j) | ok(X, j),
                             np.where(on_y, ok(i, Y - 1) | ok(i, Y), ok(i, j))))
    return bool(good.all())


def path_cost(points, w, h, terrain, rate_s):
    """Exact cost: each piece's length times its cell's rate, the cheaper cell on an edge."""
    cost = np.where(terrain >= OBSTACLE, np.inf, rate_s)
    tr = traverse(points[:-1], points[1:], w, h)
    rb = np.where(tr.cell_b >= 0, cost[np.maximum(tr.cell_b, 0)], np.inf)
    per = np.where(tr.length > 0, np.minimum(cost[tr.cell_a], rb), 0.0)
    return float((tr.length * per).sum())


def node_xy(n, w):
    return np.array([n % (w + 1), n // (w + 1)], dtype=float)


# ---- the field ----------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(4))
def test_compiled_field_equals_reference(seed):
    w, h, terrain, rate, goal = random_map(seed)
    g = fs.field_dstar(w, h, terrain, OBSTACLE, rate, goal)
    ref = fs.field_dstar_reference(w, h, terrain, OBSTACLE, rate, goal)
    assert g.shape == (2, (w + 1) * (h + 1))
    assert np.array_equal(np.isinf(g), np.isinf(ref)) and np.isfinite(ref).sum() > 10
    np.testing.assert_allclose(g[np.isfinite(g)], ref[np.isfinite(ref)], rtol=1e-12, atol=0)
    assert g[0, goal] == 0.0


def test_uniform_field_between_euclid_and_octile():
    w, h, gx, gy, c = 16, 12, 6, 5, 0.7
    g = fs.field_dstar(w, h, np.zeros(w * h), OBSTACLE, np.full((1, w * h), c), gy * (w + 1) + gx)[0]
    dx, dy = np.meshgrid(np.arange(w + 1) - gx, np.arange(h + 1) - gy)
    dx, dy = np.abs(dx).ravel(), np.abs(dy).ravel()
    euclid = c * np.hypot(dx, dy)
    octile = c * (np.maximum(dx, dy) + (math.sqrt(2.0) - 1.0) * np.minimum(dx, dy))
    assert np.all(g >= euclid * (1 - 1e-12)) and np.all(g <= octile * (1 + 1e-12))
    lattice = (dx == 0) | (dy == 0) | (dx == dy)
    np.testing.assert_allclose(g[lattice], euclid[lattice], rtol=1e-12)
    assert np.all(octile[~lattice] - g[~lattice] > 0.01)  # the point of the interpolation
    # offset (2, 1): across the cell to its side at y = f / sqrt(c^2 - f^2), f = (sqrt 2 - 1) c
    n21 = (gy + 1) * (w + 1) + gx + 2
    assert g[n21] == pytest.approx(c * (math.sqrt(2.0) + math.sqrt(2.0 * math.sqrt(2.0) - 2.0)))


def test_cheap_edge_then_across_the_dear_cell():
    """Cells of cost B below y = 1, C above, B < C / sqrt 2: from (0, 1) to the goal (1, 2) the
    optimum runs along y = 1 to x = 1 - B / sqrt(C^2 - B^2), then straight to the goal, for
    B + sqrt(C^2 - B^2) (the critical angle of refraction)."""
    B, C, w, h = 0.2, 1.0, 2, 2
    rate = np.array([[B, B, C, C]])
    goal, start = 2 * (w + 1) + 1, 1 * (w + 1)
    g = fs.field_dstar(w, h, np.zeros(w * h), OBSTACLE, rate, goal)[0]
    assert g[start] == pytest.approx(B + math.sqrt(C * C - B * B), rel=1e-12)
    p = extract_path(g, w, h, np.zeros(w * h), OBSTACLE, rate[0], start, goal, 10)
    np.testing.assert_allclose(p, [[0, 1], [1 - B / math.sqrt(C * C - B * B), 1], [1, 2]],
                               rtol=0, atol=1e-12)
    assert path_cost(p, w, h, np.zeros(w * h), rate[0]) == pytest.approx(g[start], rel=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_random_field_below_corner_graph(seed):
    w, h, terrain, rate, goal = random_map(seed + 10)
    g = fs.field_dstar(w, h, terrain, OBSTACLE, rate, goal)
    xy = np.stack([np.arange(g.shape[1]) % (w + 1), np.arange(g.shape[1]) // (w + 1)], axis=1)
    euclid = np.hypot(*(xy - node_xy(goal, w)).T)
    for s in range(2):
        corner = corner_distances(w, h, terrain, rate[s], goal)
        assert np.array_equal(np.isfinite(g[s]), np.isfinite(corner))
        fin = np.isfinite(corner)
        assert np.all(g[s][fin] <= corner[fin] + 1e-9)
        least = rate[s][terrain < OBSTACLE].min()
        assert np.all(g[s][fin] >= least * euclid[fin] - 1e-9)


# ---- paths --------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(3))
def test_paths_end_at_goal_and_avoid_obstacles(seed):
    w, h, terrain, rate, goal = random_map(seed + 20)
    g = fs.field_dstar(w, h, terrain, OBSTACLE, rate, goal)
    least = rate[0][terrain < OBSTACLE].min()
    for start in np.flatnonzero(np.isfinite(g[0])):
        p = extract_path(g[0], w, h, terrain, OBSTACLE, rate[0], start, goal, 4 * (w + h))
        assert np.array_equal(p[0], node_xy(start, w)) and np.array_equal(p[-1], node_xy(goal, w))
        assert np.all((p == np.floor(p)).any(axis=1))  # nodes or points on cell edges
        for a, b in zip(p[:-1], p[1:]):
            lo = np.minimum(a, b)  # one step stays in the closure of one cell
            assert np.all(np.maximum(a, b) <= np.floor(lo) + 1.0 + 1e-12)
            assert segment_is_free(a, b, w, h, terrain), (start, a, b)
        euclid = float(np.hypot(*(node_xy(start, w) - node_xy(goal, w))))
        assert path_cost(p, w, h, terrain, rate[0]) >= least * euclid - 1e-9


@pytest.mark.parametrize("p_obstacle", [0.0, 0.2])
def test_uniform_paths_near_the_any_angle_optimum(p_obstacle):
    rng = np.random.default_rng(7)
    w, h = 14, 11
    terrain = np.where(rng.random(w * h) < p_obstacle, OBSTACLE, 0.3)
    goal = 4 * (w + 1) + 9
    rate = np.full(w * h, 0.8)
    g = fs.field_dstar(w, h, terrain, OBSTACLE, rate, goal)[0]
    best = 0.8 * visibility_distances(w, h, terrain, goal)
    assert np.array_equal(np.isfinite(g), np.isfinite(best))
    ratio = []
    for start in np.flatnonzero(np.isfinite(g) & (g > 0)):
        cost = path_cost(extract_path(g, w, h, terrain, OBSTACLE, rate, start, goal, 100),
                         w, h, terrain, rate)
        assert cost >= best[start] * (1 - 1e-12)
        if p_obstacle == 0.0:  # the interpolated field over-estimates, the path does not
            assert cost <= g[start] * (1 + 1e-12)
        ratio.append(cost / best[start])
    assert max(ratio) < (1.02 if p_obstacle == 0.0 else 1.05) and np.median(ratio) < 1.005


def test_paths_rarely_dearer_than_the_corner_graph():
    """With terrain-driven rates the any-angle path beats the 8-connected one on average."""
    rng = np.random.default_rng(3)
    w, h = 16, 12
    terrain = rng.choice(VALUES, size=w * h, p=[0.25, 0.2, 0.2, 0.15, 0.2])
    rate = np.stack([0.3 + terrain, 1.0 / (0.3 + terrain)])
    goal = 9 * (w + 1) + 12
    g = fs.field_dstar(w, h, terrain, OBSTACLE, rate, goal)
    for s in range(2):
        corner = corner_distances(w, h, terrain, rate[s], goal)
        starts = np.flatnonzero(np.isfinite(g[s]) & (g[s] > 0))
        ratio = np.array([path_cost(extract_path(g[s], w, h, terrain, OBSTACLE, rate[s], u,
                                                    goal, 4 * (w + h)), w, h, terrain, rate[s])
                          / corner[u] for u in starts])
        assert ratio.max() < 1.02 and ratio.mean() < 0.995


def test_corner_graph_steps_only():
    """max_points = 0: every step is a corner-graph step down the field."""
    w, h, terrain, rate, goal = random_map(5, speeds=1)
    g = fs.field_dstar(w, h, terrain, OBSTACLE, rate, goal)[0]
    for start in np.flatnonzero(np.isfinite(g)):
        p = extract_path(g, w, h, terrain, OBSTACLE, rate[0], start, goal, 0)
        assert np.all(p == np.round(p)) and np.array_equal(p[-1], node_xy(goal, w))
        assert np.all(np.abs(np.diff(p, axis=0)).max(axis=1) == 1)
        nodes = (p[:, 1] * (w + 1) + p[:, 0]).astype(int)
        assert np.all(np.diff(g[nodes]) < 0)


def test_unreachable_start_raises():
    w, h = 5, 4
    terrain = np.zeros(w * h)
    terrain[[0, 1, w, w + 1]] = OBSTACLE  # node (1, 1) is walled in
    g = fs.field_dstar(w, h, terrain, OBSTACLE, np.ones((1, w * h)), (w + 1) * (h + 1) - 1)[0]
    assert np.isinf(g[w + 2])
    with pytest.raises(ValueError):
        extract_path(g, w, h, terrain, OBSTACLE, np.ones(w * h), w + 2, g.size - 1, 10)


# ---- plan profiles ------------------------------------------------------------------------------

def brute_bins(pieces, phase, partial, dt, n_ticks):
    """Drive per tick by overlap: a piece (duration d, drive q) spreads q evenly over d."""
    bins = np.zeros(n_ticks)
    bins[0] = partial
    tau = phase
    for d, q in pieces:
        if d <= 0:
            continue
        for k in range(n_ticks):
            bins[k] += q * max(0.0, min(tau + d, (k + 1) * dt) - max(tau, k * dt)) / d
        tau += d
    return bins


def pocket_map():
    """A 10 x 8 map whose cell (7, 5) is ringed by obstacles: its corners cannot reach out."""
    rng = np.random.default_rng(11)
    w, h = 10, 8
    terrain = rng.choice(VALUES[:-1], size=(h, w))
    terrain[4:7, 6:9] = OBSTACLE
    terrain[5, 7] = 0.35
    return w, h, terrain.ravel()


def test_profiles_match_polyline_profile_and_brute_binning():
    w, h, terrain = pocket_map()
    speeds = np.array([0.2, 0.4])
    rate = (0.3 + terrain)[None, :] / speeds[:, None]
    drive_rate = (terrain[None, :] + 0.1) ** 2 * speeds[:, None] ** 1.5  # a function of terrain
    goal = 1 * (w + 1) + 1
    g = fs.field_dstar(w, h, terrain, OBSTACLE, rate, goal)
    rng = np.random.default_rng(5)
    pocket = [y * (w + 1) + x for y in (5, 6) for x in (7, 8)]
    others = np.setdiff1d(np.arange(g.shape[1]), pocket + [goal])
    cand = np.concatenate([rng.choice(others, 10, replace=False), pocket[1:3], [goal]])
    n = cand.size
    first_len = rng.uniform(0.0, 1.5, (n, 3)) * (rng.random((n, 3)) < 0.8)
    first_te = rng.choice(VALUES[:-1], (n, 3)) * (first_len > 0)
    first_drive = rng.uniform(0.0, 0.3, (2, n, 3)) * (first_len > 0)
    phase, partial, dt = 0.37, 0.05, 0.8
    T, D, n_ticks, drives = fp.field_dstar_profiles(
        g, w, h, terrain, OBSTACLE, rate, drive_rate, speeds, cand, first_len, first_te,
        first_drive, phase, partial, dt)
    assert T.shape == D.shape == n_ticks.shape == (2 * n,)
    assert drives.shape == (2 * n, n_ticks.max()) and n_ticks.dtype == np.int64
    te2d = terrain.reshape(h, w)
    for s, v in enumerate(speeds):
        for c, node in enumerate(cand):
            p = s * n + c  # speed-major
            if node in pocket:
                assert np.isinf(T[p]) and np.isinf(D[p]) and n_ticks[p] == 0
                assert not drives[p].any()
                continue
            path = extract_path(g[s], w, h, terrain, OBSTACLE, rate[s], node, goal, 4 * (w + h))
            pieces = [(first_len[c, m] / v, first_drive[s, c, m]) for m in range(3)]
            time, ter = first_len[c].sum() / v, (first_te[c] * first_len[c]).sum()
            if len(path) > 1:
                prof = polyline_profile(path, te2d, v)
                time, ter = time + prof.time, ter + prof.terrain_cost
                drv = prof.length * (prof.terrain + 0.1) ** 2 * v ** 1.5
                pieces += list(zip(prof.duration, drv))
            assert T[p] == pytest.approx(time, rel=1e-12)
            assert D[p] == pytest.approx(ter, rel=1e-12)
            k = max(1, math.ceil((phase + time) / dt - 1e-9))
            assert n_ticks[p] == k
            np.testing.assert_allclose(drives[p, :k], brute_bins(pieces, phase, partial, dt, k),
                                       rtol=1e-9, atol=1e-12)
            assert not drives[p, k:].any()
            assert drives[p].sum() == pytest.approx(partial + sum(q for _, q in pieces), rel=1e-9)
    assert np.isinf(T).sum() == 4  # the two pocket nodes at both speeds


def test_profiles_when_no_candidate_reaches_the_goal():
    w, h, terrain = pocket_map()
    rate = np.ones((1, w * h))
    g = fs.field_dstar(w, h, terrain, OBSTACLE, rate, 0)
    cand = np.array([5 * (w + 1) + 7, 5 * (w + 1) + 8])
    T, D, n_ticks, drives = fp.field_dstar_profiles(
        g, w, h, terrain, OBSTACLE, rate, rate, np.array([0.3]), cand, np.ones((2, 1)),
        np.ones((2, 1)), np.ones((1, 2, 1)), 0.0, 0.0, 1.0)
    assert np.isinf(T).all() and np.isinf(D).all() and not n_ticks.any()
    assert drives.shape == (2, 1) and not drives.any()
