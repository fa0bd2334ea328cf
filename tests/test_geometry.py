"""Exact segment traversal and polyline costs (docs/reference.md §2.1, 2.2) against a dense-sampling oracle.

The oracle never calls the code under test: it samples a segment at N midpoints, finds the cell
(or, for a segment lying on a grid line, the pair of cells sharing that edge) each sample lies in,
and integrates terrain * dl.  Obstacle entry of generic segments is checked against exact
Liang-Barsky clipping of the segment to each obstacle cell.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from missionsim.world.geometry import Profile, Traversal, load, polyline_profile, traverse

N_SAMPLES = 100_000


# --------------------------------------------------------------------------- the oracle
def _on_line(a: float, b: float) -> int | None:
    """The grid line a segment's coordinate lies on (both ends on the same integer), or None."""
    if a == b and float(a).is_integer():
        return int(a)
    return None


def sample_cells(p0, p1, width, height, n=N_SAMPLES):
    """Midpoint samples of p0 -> p1: per sample the tuple of cells it lies in / between.

    Returns (keys, dl) where keys is a list of n tuples of flat cell indices (one cell inside a
    cell, two cells on a shared edge, one cell on the map border) -- computed per distinct key
    with numpy for speed.
    """
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    length = math.hypot(*(p1 - p0))
    t = (np.arange(n) + 0.5) / n
    x = p0[0] + t * (p1[0] - p0[0])
    y = p0[1] + t * (p1[1] - p0[1])
    vx = _on_line(p0[0], p1[0])
    hy = _on_line(p0[1], p1[1])
    if vx is not None:
        j = np.minimum(np.floor(y).astype(int), height - 1)
        cols = [c for c in (vx - 1, vx) if 0 <= c < width]
        cells = np.stack([j * width + c for c in cols], axis=1)
    elif hy is not None:
        i = np.minimum(np.floor(x).astype(int), width - 1)
        rows = [r for r in (hy - 1, hy) if 0 <= r < height]
        cells = np.stack([r * width + i for r in rows], axis=1)
    else:
        i = np.minimum(np.floor(x).astype(int), width - 1)
        j = np.minimum(np.floor(y).astype(int), height - 1)
        cells = (j * width + i)[:, None]
    return cells, length / n


def oracle_terrain_cost(p0, p1, terrain, n=N_SAMPLES) -> float:
    h, w = terrain.shape
    cells, dl = sample_cells(p0, p1, w, h, n)
    te = terrain.ravel()[cells].min(axis=1)
    return float(te.sum() * dl)


def oracle_cell_lengths(p0, p1, width, height, n=N_SAMPLES) -> dict:
    """Length of the segment per cell / per shared edge (key: sorted tuple of cells)."""
    cells, dl = sample_cells(p0, p1, width, height, n)
    base = width * height
    if cells.shape[1] == 1:
        code = cells[:, 0]
    else:
        code = np.minimum(cells[:, 0], cells[:, 1]) * base + np.maximum(cells[:, 0], cells[:, 1])
    counts = np.bincount(code)
    out = {}
    for c in np.flatnonzero(counts):
        key = (int(c),) if cells.shape[1] == 1 else (int(c // base), int(c % base))
        out[key] = float(counts[c] * dl)
    return out


def traversal_cell_lengths(tr: Traversal, row: int) -> dict:
    out: dict = {}
    for length, a, b in zip(tr.length[row], tr.cell_a[row], tr.cell_b[row]):
        if length <= 0:
            continue
        key = tuple(sorted(int(c) for c in (a, b) if c >= 0))
        out[key] = out.get(key, 0.0) + float(length)
    return out


def clip_length(p0, p1, box) -> float:
    """Liang-Barsky: length of segment p0->p1 inside the closed box (x0, x1, y0, y1)."""
    x0, x1, y0, y1 = box
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    lo, hi = 0.0, 1.0
    for p, q in ((-dx, p0[0] - x0), (dx, x1 - p0[0]), (-dy, p0[1] - y0), (dy, y1 - p0[1])):
        if p == 0:
            if q < 0:
                return 0.0
            continue
        r = q / p
        if p < 0:
            lo = max(lo, r)
        else:
            hi = min(hi, r)
    return max(0.0, hi - lo) * math.hypot(dx, dy)


def oracle_enters(p0, p1, blocked: np.ndarray) -> bool:
    """Whether p0->p1 enters an obstacle's interior or runs along an edge with obstacles (or the
    map border) on both sides."""
    h, w = blocked.shape
    vx = _on_line(p0[0], p1[0])
    hy = _on_line(p0[1], p1[1])
    if vx is not None or hy is not None:  # on a grid line: the shared-edge rule, densely sampled
        cells, _ = sample_cells(p0, p1, w, h, 20_000)
        flat = blocked.ravel()[cells]
        both = flat.all(axis=1)
        return bool(both.any())
    for j, i in zip(*np.nonzero(blocked)):
        if clip_length(p0, p1, (i, i + 1, j, j + 1)) > 1e-9:
            return True
    return False


# --------------------------------------------------------------------------- generators
def random_point(rng, width, height, kind):
    """A node, or a point on a cell edge (one coordinate integer, the other fractional)."""
    if kind == "node":
        return np.array([rng.integers(0, width + 1), rng.integers(0, height + 1)], dtype=float)
    if rng.random() < 0.5:
        return np.array([float(rng.integers(0, width + 1)), rng.uniform(0, height)])
    return np.array([rng.uniform(0, width), float(rng.integers(0, height + 1))])


def random_terrain(rng, width, height):
    return rng.choice([0.1, 0.35, 0.55, 0.75, 1.0], size=(height, width))


def assert_matches_oracle(p0, p1, terrain):
    h, w = terrain.shape
    tr = traverse(np.asarray(p0, float), np.asarray([p1], float), w, h)
    assert isinstance(tr, Traversal)
    assert tr.length.shape == tr.cell_a.shape == tr.cell_b.shape
    euclid = math.hypot(p1[0] - p0[0], p1[1] - p0[1])
    assert tr.length[0].sum() == pytest.approx(euclid, rel=1e-12, abs=1e-12)
    got = float((tr.terrain(terrain.ravel()) * tr.length)[0].sum())
    want = oracle_terrain_cost(p0, p1, terrain)
    assert got == pytest.approx(want, rel=1e-3, abs=1e-9), (p0, p1)
    # per cell / per shared edge: the lengths agree to a few sample spacings
    mine = traversal_cell_lengths(tr, 0)
    ref = oracle_cell_lengths(p0, p1, w, h)
    dl = euclid / N_SAMPLES
    for key in set(mine) | set(ref):
        assert mine.get(key, 0.0) == pytest.approx(ref.get(key, 0.0), abs=3 * dl + 1e-12), (p0, p1, key)


# --------------------------------------------------------------------------- traversal
@pytest.mark.parametrize("seed", range(4))
def test_random_node_segments_match_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    w, h = 9, 7
    terrain = random_terrain(rng, w, h)
    for _ in range(25):
        p0, p1 = random_point(rng, w, h, "node"), random_point(rng, w, h, "node")
        if np.array_equal(p0, p1):
            continue
        assert_matches_oracle(p0, p1, terrain)


@pytest.mark.parametrize("seed", range(4))
def test_edge_point_to_node_segments_match_dense_sampling(seed):
    rng = np.random.default_rng(100 + seed)
    w, h = 8, 6
    terrain = random_terrain(rng, w, h)
    for _ in range(25):
        p0, p1 = random_point(rng, w, h, "edge"), random_point(rng, w, h, "node")
        if rng.random() < 0.5:
            p0, p1 = p1, p0
        assert_matches_oracle(p0, p1, terrain)


def test_axis_segments_on_grid_lines_take_the_smaller_adjacent_terrain():
    rng = np.random.default_rng(5)
    w, h = 6, 5
    terrain = random_terrain(rng, w, h)
    cases = []
    for x in range(w + 1):  # every vertical grid line, including both borders
        cases.append(((x, 0), (x, h)))
        cases.append(((x, 4), (x, 1)))
        cases.append(((x, 0.25), (x, 3)))     # from an edge point on the line
    for y in range(h + 1):  # every horizontal grid line
        cases.append(((0, y), (w, y)))
        cases.append(((5, y), (2, y)))
        cases.append(((1.6, y), (4, y)))
    for p0, p1 in cases:
        assert_matches_oracle(np.array(p0, float), np.array(p1, float), terrain)


def test_shared_edge_hand_case():
    # 2 x 2 map: a segment along x = 1 from y = 0 to 2 runs between (0, j) and (1, j)
    terrain = np.array([[0.75, 0.35],
                        [0.1, 0.55]])
    tr = traverse(np.array([1.0, 0.0]), np.array([[1.0, 2.0]]), 2, 2)
    cost = float((tr.terrain(terrain.ravel()) * tr.length).sum())
    assert cost == pytest.approx(0.35 * 1 + 0.1 * 1, rel=1e-12)
    # on the left border only one cell is adjacent
    tr = traverse(np.array([0.0, 0.0]), np.array([[0.0, 2.0]]), 2, 2)
    assert float((tr.terrain(terrain.ravel()) * tr.length).sum()) == pytest.approx(0.75 + 0.1)
    # on the top border y = 2
    tr = traverse(np.array([2.0, 2.0]), np.array([[0.0, 2.0]]), 2, 2)
    assert float((tr.terrain(terrain.ravel()) * tr.length).sum()) == pytest.approx(0.1 + 0.55)


@pytest.mark.parametrize("p0,p1,terrain_cells", [
    ((0, 0), (2, 2), [(0, 0), (1, 1)]),
    ((2, 0), (0, 2), [(1, 0), (0, 1)]),
    ((0, 0), (4, 2), [(0, 0), (1, 0), (2, 1), (3, 1)]),
    ((0, 0), (3, 3), [(0, 0), (1, 1), (2, 2)]),
    ((0.5, 0), (2, 3), [(0, 0), (1, 1), (1, 2)]),     # edge point, through corner (1, 1)
])
def test_diagonal_through_corners_has_no_pieces_in_corner_touching_cells(p0, p1, terrain_cells):
    w, h = 4, 3
    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)
    tr = traverse(p0, p1[None, :], w, h)
    touched = {int(a) for a, ln in zip(tr.cell_a[0], tr.length[0]) if ln > 0}
    assert touched == {j * w + i for i, j in terrain_cells}
    assert (tr.cell_b[0][tr.length[0] > 0] == -1).all()
    # every cell not on the path is an obstacle: still nothing is entered
    blocked = np.ones((h, w), dtype=bool)
    for i, j in terrain_cells:
        blocked[j, i] = False
    assert not tr.enters_obstacle(blocked.ravel())[0]
    assert_matches_oracle(p0, p1, np.where(blocked, 1.0, 0.35))


def test_diagonal_between_two_obstacles_does_not_enter_them():
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[0, 1] = True   # cell (1, 0)
    blocked[1, 0] = True   # cell (0, 1)
    tr = traverse(np.array([0.0, 0.0]), np.array([[2.0, 2.0]]), 3, 3)
    assert not tr.enters_obstacle(blocked.ravel())[0]
    assert not oracle_enters((0.0, 0.0), (2.0, 2.0), blocked)
    # but it does enter (1, 1)
    blocked[1, 1] = True
    assert tr.enters_obstacle(blocked.ravel())[0]


def _enters(p0, p1, blocked):
    h, w = blocked.shape
    tr = traverse(np.asarray(p0, float), np.asarray([p1], float), w, h)
    return bool(tr.enters_obstacle(blocked.ravel())[0])


def test_along_obstacle_edge_with_free_other_side_is_allowed():
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[0, :] = True                    # bottom row of cells are obstacles
    assert not _enters((0, 1), (4, 1), blocked)   # along their top edge, row 1 free
    assert not oracle_enters((0.0, 1.0), (4.0, 1.0), blocked)
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[:, 1] = True                    # column 1 obstacles
    assert not _enters((2, 0), (2, 3), blocked)   # along x = 2: column 2 is free
    assert not _enters((1, 3), (1, 0), blocked)   # along x = 1: column 0 is free
    assert not _enters((1, 0.5), (1, 2), blocked)  # from an edge point


def test_along_edge_between_two_obstacles_is_blocked():
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[1, 1] = blocked[1, 2] = True    # cells (1, 1), (2, 1)
    assert _enters((2, 0), (2, 3), blocked)       # x = 2 between them for y in [1, 2]
    assert oracle_enters((2.0, 0.0), (2.0, 3.0), blocked)
    assert _enters((2, 1), (2, 2), blocked)
    assert not _enters((2, 0), (2, 1), blocked)   # stops at their corner
    assert not _enters((2, 2), (2, 3), blocked)
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[0, 1] = blocked[1, 1] = True    # cells (1, 0), (1, 1)
    assert _enters((0, 1), (4, 1), blocked)       # y = 1 between them for x in [1, 2]


def test_along_map_border_next_to_obstacle_is_blocked():
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[1, 0] = True                    # cell (0, 1) on the left border
    assert _enters((0, 0), (0, 3), blocked)
    assert oracle_enters((0.0, 0.0), (0.0, 3.0), blocked)
    assert not _enters((0, 0), (0, 1), blocked)
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[2, 3] = True                    # top-right cell (3, 2)
    assert _enters((4, 3), (0, 3), blocked)       # top border y = 3
    assert _enters((4, 0), (4, 3), blocked)       # right border x = 4
    assert not _enters((0, 3), (3, 3), blocked)
    blocked[2, 3] = False
    assert not _enters((4, 3), (0, 3), blocked)


def test_segment_ending_at_obstacle_corner_does_not_enter():
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[1, 1] = True
    assert not _enters((0, 0), (1, 1), blocked)
    assert not _enters((1, 1), (1, 0), blocked)   # leaves the obstacle's corner along x = 1
    assert _enters((1, 1), (2, 2), blocked)


@pytest.mark.parametrize("seed", range(3))
def test_enters_obstacle_random_segments(seed):
    rng = np.random.default_rng(200 + seed)
    w, h = 8, 6
    blocked = rng.random((h, w)) < 0.3
    p0s, p1s, want = [], [], []
    for _ in range(60):
        kind = "node" if rng.random() < 0.6 else "edge"
        p0, p1 = random_point(rng, w, h, kind), random_point(rng, w, h, "node")
        if np.array_equal(p0, p1):
            continue
        p0s.append(p0)
        p1s.append(p1)
        want.append(oracle_enters(p0, p1, blocked))
    tr = traverse(np.array(p0s), np.array(p1s), w, h)
    got = tr.enters_obstacle(blocked.ravel())
    assert got.tolist() == want


def test_batch_traversal_is_padded_and_matches_single_segments():
    rng = np.random.default_rng(11)
    w, h = 7, 5
    terrain = random_terrain(rng, w, h)
    s = np.array([3.0, 2.0])
    targets = np.array([[0, 0], [7, 5], [3, 5], [6, 2], [4, 3], [0, 5], [3.0, 0.0]], dtype=float)
    tr = traverse(s, targets, w, h)
    assert tr.length.shape[0] == len(targets)
    lengths = np.hypot(*(targets - s).T)
    np.testing.assert_allclose(tr.length.sum(axis=1), lengths, rtol=1e-12)
    assert (tr.length >= 0).all()
    # rows with fewer pieces are padded with zero-length pieces
    assert ((tr.length > 0).sum(axis=1) < tr.length.shape[1]).any()
    te = tr.terrain(terrain.ravel())
    for k, p1 in enumerate(targets):
        single = traverse(s, p1[None, :], w, h)
        assert float((te[k] * tr.length[k]).sum()) == pytest.approx(
            float((single.terrain(terrain.ravel()) * single.length).sum()), rel=1e-12)
        assert float((te[k] * tr.length[k]).sum()) == pytest.approx(
            oracle_terrain_cost(s, p1, terrain), rel=1e-3)
    # an explicit (n, 2) p0 gives the same as the broadcast one
    tr2 = traverse(np.tile(s, (len(targets), 1)), targets, w, h)
    np.testing.assert_allclose(tr2.length, tr.length)


# --------------------------------------------------------------------------- profiles
def test_load_is_paper_eq_14_by_hand():
    assert float(load(1.0, 1.0)) == pytest.approx(100.0, rel=1e-12)
    # 50 * (0.2 * 0.55**0.2 + 0.55 * sqrt(0.2)) = 21.17140...
    assert float(load(0.55, 0.2)) == pytest.approx(21.171404, rel=1e-6)
    # 50 * (0.4 * 0.1**0.2 + 0.1 * sqrt(0.4)) = 15.78143...
    assert float(load(0.1, 0.4)) == pytest.approx(15.78143, rel=1e-5)
    for te, v in ((0.35, 0.25), (0.75, 0.4), (0.1, 0.2)):
        assert float(load(te, v)) == pytest.approx(50 * (v * te ** 0.2 + te * v ** 0.5), rel=1e-12)


def _random_polyline(rng, w, h, n):
    pts = [random_point(rng, w, h, "node")]
    while len(pts) < n:
        p = random_point(rng, w, h, "edge" if rng.random() < 0.5 else "node")
        if not np.array_equal(p, pts[-1]):
            pts.append(p)
    return np.array(pts)


def _point_at(points, s):
    """The point at arc length s along a polyline, and the segment index."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    f = (s - cum[k]) / seg[k]
    return points[k] + f * (points[k + 1] - points[k]), k


@pytest.mark.parametrize("seed", range(4))
def test_polyline_profile_against_oracle(seed):
    rng = np.random.default_rng(300 + seed)
    w, h = 9, 7
    terrain = random_terrain(rng, w, h)
    pts = _random_polyline(rng, w, h, 5)
    speeds = np.array([0.2, 0.25, 0.4, 0.3])
    seg_len = np.hypot(*np.diff(pts, axis=0).T)

    prof = polyline_profile(pts, terrain, 0.25)
    assert isinstance(prof, Profile)
    assert prof.path_length == pytest.approx(seg_len.sum(), rel=1e-12)
    assert prof.time == pytest.approx(seg_len.sum() / 0.25, rel=1e-12)
    want = sum(oracle_terrain_cost(pts[k], pts[k + 1], terrain) for k in range(len(pts) - 1))
    assert prof.terrain_cost == pytest.approx(want, rel=1e-3)
    assert (prof.length > 0).all()

    prof = polyline_profile(pts, terrain, speeds)
    assert prof.time == pytest.approx(float((seg_len / speeds).sum()), rel=1e-12)
    np.testing.assert_allclose(prof.duration, prof.length / prof.speed, rtol=1e-12)
    np.testing.assert_allclose(
        prof.load, 50.0 * (prof.speed * prof.terrain ** 0.2 + prof.terrain * np.sqrt(prof.speed)),
        rtol=1e-12)
    # pieces come in driving order: the midpoint of each piece lies where its terrain says, on
    # the segment whose speed it carries
    cum = np.concatenate([[0.0], np.cumsum(prof.length)])
    for m in range(prof.length.size):
        mid, k = _point_at(pts, 0.5 * (cum[m] + cum[m + 1]))
        assert prof.speed[m] == speeds[k]
        a, b = pts[k], pts[k + 1]
        vx, hy = _on_line(a[0], b[0]), _on_line(a[1], b[1])
        if vx is not None:
            j = min(int(math.floor(mid[1])), h - 1)
            want_te = min(terrain[j, c] for c in (vx - 1, vx) if 0 <= c < w)
        elif hy is not None:
            i = min(int(math.floor(mid[0])), w - 1)
            want_te = min(terrain[r, i] for r in (hy - 1, hy) if 0 <= r < h)
        else:
            want_te = terrain[min(int(math.floor(mid[1])), h - 1), min(int(math.floor(mid[0])), w - 1)]
        assert prof.terrain[m] == want_te


def test_polyline_profile_hand_case():
    # 3 x 2 map; path (0,0) -> (1,1) -> (3,1) -> (3,2)
    terrain = np.array([[0.1, 0.35, 0.55],
                        [0.75, 0.1, 1.0]])
    pts = np.array([[0, 0], [1, 1], [3, 1], [3, 2]], dtype=float)
    prof = polyline_profile(pts, terrain, 0.2)
    # diagonal through (0,0): 0.1*sqrt2; along y=1: min(0.35,0.1) + min(0.55,1.0); along x=3
    # (right border) beside cell (2,1): 1.0
    want = 0.1 * math.sqrt(2) + 0.1 + 0.55 + 1.0
    assert prof.terrain_cost == pytest.approx(want, rel=1e-12)
    assert prof.path_length == pytest.approx(math.sqrt(2) + 3, rel=1e-12)
    assert prof.time == pytest.approx((math.sqrt(2) + 3) / 0.2, rel=1e-12)
    np.testing.assert_allclose(prof.terrain, [0.1, 0.1, 0.55, 1.0])
    np.testing.assert_allclose(prof.load, [50 * (0.2 * t ** 0.2 + t * 0.2 ** 0.5) for t in prof.terrain])


def test_polyline_with_repeated_point_has_no_zero_pieces():
    terrain = np.full((3, 3), 0.35)
    prof = polyline_profile(np.array([[0, 0], [0, 0], [2, 1]], dtype=float), terrain, 0.4)
    assert (prof.length > 0).all()
    assert prof.path_length == pytest.approx(math.sqrt(5))
    assert prof.terrain_cost == pytest.approx(0.35 * math.sqrt(5))


@pytest.mark.parametrize("seed", range(3))
def test_a_legs_pieces_in_one_call_equal_the_batch_functions(seed):
    """leg_pieces (the vehicle's one compiled call a leg) gives the numbers of traverse,
    Traversal.terrain and load, to the bit, on free and grid-line segments."""
    from missionsim.world.geometry import MIN_PIECE, ON_LINE, leg_pieces

    rng = np.random.default_rng(seed)
    w, h = 9, 7
    terrain = rng.choice([0.1, 0.35, 0.55, 0.75, 1.0], size=w * h)
    ends = [(rng.uniform(0, w, 2), rng.uniform(0, h, 2)) for _ in range(40)]
    ends += [((x, x), (rng.uniform(0, h), rng.uniform(0, h))) for x in rng.integers(0, w + 1, 10)]
    ends += [((rng.uniform(0, w), rng.uniform(0, w)), (y, y)) for y in rng.integers(0, h + 1, 10)]
    for (xa, xb), (ya, yb) in ends:
        speed = float(rng.choice([0.2, 0.25, 0.4]))
        tr = traverse(np.array([xa, ya]), np.array([[xb, yb]]), w, h)
        keep = tr.length[0] > 0
        lengths = tr.length[0, keep]
        terrains = tr.terrain(terrain)[0, keep]
        got = leg_pieces(float(xa), float(ya), float(xb), float(yb), w, h, terrain, speed,
                         MIN_PIECE, ON_LINE)
        for a, b in zip(got, (lengths, terrains, lengths / speed, load(terrains, speed))):
            np.testing.assert_array_equal(a, b)
