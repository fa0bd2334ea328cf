"""One receding-horizon step (docs/reference.md §2.4 steps 2 and 7): the implementation area, the exit point
s'', and the candidate set, checked against hand computation and dense sampling."""

from __future__ import annotations

import types

import numpy as np
import pytest

import missionsim
from missionsim.kernel.mission import build_components
from missionsim.planning.execution import exit_point, implementation_box
from missionsim.planning.step import Planner
from missionsim.world.estimators import FixedGuess
from missionsim.world.grid import Grid
from missionsim.world.sensing import Belief


# --------------------------------------------------------------------------- implementation area
@pytest.mark.parametrize("s,box", [
    ((3.0, 2.0), (2.0, 4.0, 1.0, 3.0)),      # node: 2 x 2 cells
    ((0.0, 0.0), (-1.0, 1.0, -1.0, 1.0)),    # map corner node (cells beyond the map are moot)
    ((3.0, 2.5), (2.0, 4.0, 2.0, 3.0)),      # on a vertical edge: cells (2, 2), (3, 2)
    ((2.25, 4.0), (2.0, 3.0, 3.0, 5.0)),     # on a horizontal edge: cells (2, 3), (2, 4)
])
def test_implementation_box(s, box):
    assert tuple(implementation_box(s)) == box


# --------------------------------------------------------------------------- exit point
@pytest.mark.parametrize("s,target,want", [
    ((3, 2), (7, 2), (4, 2)),            # along a grid line: exits at the next node
    ((3, 2), (3, 0), (3, 1)),
    ((3, 2), (7, 4), (4, 2.5)),          # slope 1/2: through the right side of the box
    ((3, 2), (5, 6), (3.5, 3)),          # slope 2: through the top
    ((3, 2), (0, 1), (2, 5 / 3)),        # to the left
    ((3, 2), (6, 5), (4, 3)),            # through a corner: a node
    ((3, 2), (1, 0), (2, 1)),
    ((3, 2), (4, 3), (4, 3)),            # target on the box: the target
    ((3, 2), (2, 2), (2, 2)),
    ((3, 2.5), (6, 4.5), (3.75, 3)),     # from a vertical edge
    ((3, 2.5), (3, 7), (3, 3)),          # along the edge's line: the node above
    ((3, 2.5), (3, 0), (3, 2)),
    ((3, 2.5), (1, 2), (2, 2.25)),
    ((3, 2.5), (5, 3.5), (4, 3)),        # through a corner from an edge point
    ((3, 2.5), (4, 3), (4, 3)),          # target on the box corner
    ((2.25, 4), (5, 7), (3, 4.8181818181818183)),   # from a horizontal edge
])
def test_exit_point_hand_cases(s, target, want):
    got = exit_point(tuple(map(float, s)), tuple(map(float, target)))
    assert got[0] == pytest.approx(want[0], abs=1e-12)
    assert got[1] == pytest.approx(want[1], abs=1e-12)
    # an exit point lies on a cell edge: at least one coordinate is an exact integer, and a
    # node (both coordinates within rounding of integers) is returned exactly
    assert float(got[0]).is_integer() or float(got[1]).is_integer()
    if all(abs(c - round(c)) < 1e-9 for c in want):
        assert got == (float(round(want[0])), float(round(want[1])))


def test_exit_through_a_corner_from_a_non_dyadic_edge_point():
    # s = (0, 1/3) -> (4, 3) passes exactly through node (1, 1); float rounding must not turn
    # that corner into a point a hair off the node
    assert exit_point((0.0, 1.0 / 3.0), (4.0, 3.0)) == (1.0, 1.0)
    # s = (2, 2/3) -> (6, 3): y = 1 is reached at t = 1/7, before x = 3 (t = 1/4)
    got = exit_point((2.0, 2.0 / 3.0), (6.0, 3.0))
    assert got[1] == 1.0 and got[0] == pytest.approx(2.0 + 4.0 / 7.0, abs=1e-12)


def _random_start(rng, w, h):
    if rng.random() < 0.4:
        return (float(rng.integers(1, w)), float(rng.integers(1, h)))
    if rng.random() < 0.5:
        return (float(rng.integers(1, w)), float(rng.uniform(1, h - 1)))
    return (float(rng.uniform(1, w - 1)), float(rng.integers(1, h)))


def test_exit_point_properties_by_dense_sampling():
    rng = np.random.default_rng(3)
    n = 4000
    for _ in range(300):
        s = _random_start(rng, 12, 10)
        target = (float(rng.integers(0, 13)), float(rng.integers(0, 11)))
        if target == s:
            continue
        e = exit_point(s, target)
        x0, x1, y0, y1 = implementation_box(s)
        tol = 1e-12
        # e lies on the segment s -> target
        d = np.subtract(target, s)
        f = np.dot(np.subtract(e, s), d) / np.dot(d, d)
        assert -tol <= f <= 1 + tol
        assert np.allclose(np.add(s, f * d), e, atol=1e-9)
        # everything up to e stays in the closed box
        t = (np.arange(n) + 0.5) / n * f
        pts = np.asarray(s) + t[:, None] * d
        assert (pts[:, 0] >= x0 - tol).all() and (pts[:, 0] <= x1 + tol).all()
        assert (pts[:, 1] >= y0 - tol).all() and (pts[:, 1] <= y1 + tol).all()
        in_box = x0 - tol <= target[0] <= x1 + tol and y0 - tol <= target[1] <= y1 + tol
        if in_box:
            assert e == target
        else:
            # e is on the box boundary, and just beyond it the segment has left the box
            on = [abs(e[0] - x0) < 1e-12, abs(e[0] - x1) < 1e-12,
                  abs(e[1] - y0) < 1e-12, abs(e[1] - y1) < 1e-12]
            assert any(on)
            beyond = np.asarray(s) + min(1.0, f + 1e-6) * d
            assert not (x0 < beyond[0] < x1 and y0 < beyond[1] < y1)
            assert not (x0 <= beyond[0] <= x1 and y0 <= beyond[1] <= y1)
        assert float(e[0]).is_integer() or float(e[1]).is_integer()


# --------------------------------------------------------------------------- candidates
#   terrain rows j = 0 (bottom) .. 5; 1.0 is an obstacle
TERRAIN = np.array([
    [0.1, 0.35, 0.55, 0.1, 0.75, 0.1, 0.35, 0.1],
    [0.35, 1.0, 0.1, 0.55, 0.1, 1.0, 0.1, 0.55],
    [0.1, 0.1, 1.0, 1.0, 0.35, 0.1, 0.1, 0.1],
    [0.55, 0.1, 0.1, 0.35, 1.0, 0.1, 0.75, 0.1],
    [0.1, 1.0, 0.35, 0.1, 0.1, 0.1, 1.0, 0.35],
    [0.1, 0.1, 0.55, 0.1, 0.1, 0.35, 0.1, 0.1],
])
W, H = 8, 6


def observed_cells(sweeps, width, height):
    """docs/reference.md §2.3: cells whose centre is within R of the position in both axes."""
    obs = np.zeros((height, width), dtype=bool)
    for (x, y), r in sweeps:
        for j in range(height):
            for i in range(width):
                if abs(i + 0.5 - x) <= r and abs(j + 0.5 - y) <= r:
                    obs[j, i] = True
    return obs


def segment_clear(s, p, blocked, n=20000) -> bool:
    """Dense sampling: reject a sample strictly inside a blocked cell, or on a cell edge whose
    in-map neighbours are all blocked (a sample on a node touches a corner: nothing entered)."""
    h, w = blocked.shape
    t = (np.arange(n) + 0.5) / n
    x = s[0] + t * (p[0] - s[0])
    y = s[1] + t * (p[1] - s[1])
    xi, yi = x == np.floor(x), y == np.floor(y)
    i = np.minimum(np.floor(x).astype(int), w - 1)
    j = np.minimum(np.floor(y).astype(int), h - 1)

    def blk(ii, jj):  # outside the map counts as blocked (there is nothing to drive on)
        ok = (ii >= 0) & (ii < w) & (jj >= 0) & (jj < h)
        return np.where(ok, blocked[np.clip(jj, 0, h - 1), np.clip(ii, 0, w - 1)], True)

    xv = x.astype(int)
    yv = y.astype(int)
    inside = ~xi & ~yi & blk(i, j)
    on_v = xi & ~yi & blk(xv - 1, j) & blk(xv, j)
    on_h = yi & ~xi & blk(i, yv - 1) & blk(i, yv)
    return not (inside | on_v | on_h).any()


def oracle_candidates(s, r, blocked):
    h, w = blocked.shape
    out = []
    for y in range(h + 1):
        for x in range(w + 1):
            if (x, y) == tuple(s) or abs(x - s[0]) > r or abs(y - s[1]) > r:
                continue
            if segment_clear(s, (x, y), blocked):
                out.append((x, y))
    return out


def make_planner(terrain, start, goal, r, obstacle=1.0):
    h, w = terrain.shape
    sc = missionsim.load_scenario({
        "name": "t", "map": {"width": w, "height": h, "obstacle": obstacle},
        "vehicle": {"start": list(start), "goal": list(goal), "sensor_range": r}})
    fault_model, prognoser, _estimator, cost_fn = build_components(sc)
    grid = Grid(terrain=terrain, obstacle=obstacle)
    belief = Belief(grid, FixedGuess(types.SimpleNamespace(guess=0.55)))
    return Planner(grid, sc, fault_model, prognoser, cost_fn), belief, grid


@pytest.mark.parametrize("s,r", [
    ((3.0, 2.0), 2),
    ((3.0, 2.0), 3),
    ((4.0, 3.0), 2),
    ((0.0, 0.0), 3),
    ((8.0, 6.0), 2),
    ((3.0, 1.5), 2),      # on a vertical edge
    ((6.0, 2.5), 3),
    ((4.5, 3.0), 2),      # on a horizontal edge
    ((1.0, 4.25), 2),
])
def test_candidates_match_dense_sampling(s, r):
    planner, belief, grid = make_planner(TERRAIN, (0, 0), (8, 6), r)
    belief.sweep(s, r)
    blocked = observed_cells([(s, r)], W, H) & (TERRAIN >= 1.0)
    np.testing.assert_array_equal(belief.observed, observed_cells([(s, r)], W, H))
    nodes, tr = planner.candidates(s, belief)
    got = [tuple(int(c) for c in p) for p in nodes]
    want = oracle_candidates(s, r, blocked)
    assert got == sorted(want, key=lambda p: p[1] * (W + 1) + p[0])   # sorted by node index
    assert set(got) == set(want)
    assert tuple(s) not in got
    # every candidate's traversal is its straight segment from s
    np.testing.assert_allclose(tr.length.sum(axis=1), np.hypot(*(nodes - np.asarray(s)).T),
                               rtol=1e-12)
    # the set really is pruned by obstacles in these cases, but not emptied
    window = [(x, y) for x in range(W + 1) for y in range(H + 1)
              if abs(x - s[0]) <= r and abs(y - s[1]) <= r and (x, y) != tuple(s)]
    assert 0 < len(want) < len(window)


def test_candidates_hand_case():
    # 3 x 3 map, the centre cell (1, 1) is an obstacle; from node (0, 0), R = 3
    terrain = np.full((3, 3), 0.35)
    terrain[1, 1] = 1.0
    planner, belief, _ = make_planner(terrain, (0, 0), (3, 3), 3)
    belief.sweep((0.0, 0.0), 3)
    nodes, _ = planner.candidates((0.0, 0.0), belief)
    got = {tuple(int(c) for c in p) for p in nodes}
    everything = {(x, y) for x in range(4) for y in range(4)} - {(0, 0)}
    # blocked: the diagonals through the centre cell
    cut = {(2, 2), (3, 3), (3, 2), (2, 3)}
    assert got == everything - cut
    assert (1, 1) in got and (1, 2) in got and (2, 1) in got   # its corners and edges are fine
    assert (3, 3) not in got                                   # the goal, behind the obstacle


def test_candidates_along_edges_between_obstacles():
    # a 2 x 2 obstacle block over x in [1, 3], y in [0, 2] on a 4 x 3 map
    terrain = np.full((3, 4), 0.1)
    terrain[0:2, 1:3] = 1.0
    blocked = terrain >= 1.0
    planner, belief, _ = make_planner(terrain, (0, 0), (4, 3), 4)
    belief.sweep((2.0, 1.5), 4)

    def cands(s):
        nodes, _ = planner.candidates(s, belief)
        got = {tuple(int(c) for c in p) for p in nodes}
        assert got == set(oracle_candidates(s, 4, blocked))
        return got

    got = cands((2.0, 3.0))                   # top border, above the block's middle
    assert (2, 2) in got                      # x = 2, y in [2, 3]: free cells on both sides
    assert (2, 1) not in got and (2, 0) not in got   # x = 2, y in [0, 2]: between obstacles
    assert (0, 1) in got                      # diagonal through the block's corner (1, 2)
    assert (4, 1) in got                      # diagonal through its corner (3, 2)
    assert (1, 0) not in got and (3, 1) not in got
    got = cands((0.0, 2.0))
    assert (4, 2) in got                      # along the block's top edge, free above
    assert (0, 0) in got and (1, 0) in got    # through the free cells (0, 0), (0, 1)
    assert (2, 0) not in got                  # through obstacle (1, 0)
    got = cands((2.0, 0.0))                   # a node walled in by the block and the border
    assert got == set()
    got = cands((4.0, 0.0))
    assert (4, 3) in got and (3, 0) in got    # right border beside free cells (3, j)
    assert (2, 0) not in got                  # bottom border beside obstacle (2, 0)


def test_candidates_are_judged_on_observed_terrain_only():
    planner, belief, _ = make_planner(TERRAIN, (0, 0), (8, 6), 2)
    belief.sweep((0.0, 0.0), 2)                  # observed: cells with centres within 2 of (0, 0)
    s = (3.0, 2.0)
    nodes, _ = planner.candidates(s, belief)     # no sweep at s: (2, 2), (3, 2) are unknown
    got = [tuple(int(c) for c in p) for p in nodes]
    blocked = observed_cells([((0.0, 0.0), 2)], W, H) & (TERRAIN >= 1.0)
    assert set(got) == set(oracle_candidates(s, 2, blocked))
    assert (3, 4) in got                         # straight up through unknown obstacle cells
    belief.sweep(s, 2)
    nodes, _ = planner.candidates(s, belief)
    assert (3, 4) not in {tuple(int(c) for c in p) for p in nodes}


def test_goal_is_a_candidate_when_in_the_window():
    planner, belief, _ = make_planner(TERRAIN, (0, 0), (5, 2), 2)
    s = (4.0, 3.0)
    belief.sweep(s, 2)
    nodes, _ = planner.candidates(s, belief)
    got = {tuple(int(c) for c in p) for p in nodes}
    assert (5, 2) in got                          # through free cell (4, 2)
    assert (5, 4) not in got                      # through obstacle (4, 3)
