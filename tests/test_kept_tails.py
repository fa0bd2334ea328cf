"""The plans' next hops and tails kept across D* Lite's repairs (docs/design.md, "The plans'
tails kept across replans") give every plan the numbers of a walk from scratch.

- Along whole missions on random maps (obstacles, several weights, sensor ranges, a goal in the
  map's middle), every replan's T, D, tick counts and binned drives from the kept memo equal,
  to the bit, those from an empty memo on the same field; and the kept walks visit fewer
  nodes, on a 96 x 96 map under 0.6 (the memo is kept: the test has teeth).
- A floor of -inf (an empty memo, Dijkstra's) keeps nothing across calls.
- Clearing no hop where the field changes (a repair that forgot to) gives different plans:
  the comparison can fail.
"""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim.kernel.mission import build_components
from missionsim.planning import profiles
from missionsim.planning.fields import corner_dijkstra, dstar_lite
from missionsim.planning.profiles import HOP_STAMP, PathMemo
from missionsim.planning.step import Planner
from missionsim.world.grid import grid_for
from missionsim.world.sensing import Belief


def _scenario(size, seed, weights, sensor_range=4, goal=None):
    goal = [size, size] if goal is None else goal
    return missionsim.load_scenario({
        "name": "kept", "seed": seed,
        "map": {"width": size, "height": size, "seed": seed,
                "probabilities": [0.25, 0.2, 0.2, 0.1, 0.25]},
        "vehicle": {"start": [0, 0], "goal": goal, "sensor_range": sensor_range},
        "cost": dict(zip(("w_time", "w_terrain", "w_prognosis"), weights)),
        "fault": {"critical": 1e12}})


def _walk(sc, monkeypatch, steps=400):
    """Replan along the planner's own decisions with the general path (every plan profiled),
    each profile computed twice: on the kept memo and on an empty one.  Returns the nodes the
    kept and the empty walks visited, summed over the replans."""
    real = profiles.corner_plan_profiles
    visited = [0, 0]

    def both(dist, graph, speeds, cand, pieces, phase, partial, dt, paths, stamp):
        kept = real(dist, graph, speeds, cand, pieces, phase, partial, dt, paths, stamp)
        empty = PathMemo.empty(paths.hops.shape[0], paths.hops.shape[1])
        fresh = real(dist, graph, speeds, cand, pieces, phase, partial, dt, empty, np.int32(1))
        for a, b in zip(kept, fresh):
            np.testing.assert_array_equal(a, b)
        visited[0] += int(np.count_nonzero(paths.hops[:, :, HOP_STAMP] == stamp))
        visited[1] += int(np.count_nonzero(empty.hops[:, :, HOP_STAMP] == 1))
        return kept

    monkeypatch.setattr(corner_dijkstra, "corner_plan_profiles", both)
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    belief = Belief(grid, est)
    planner = Planner(grid, sc, fm, prog, cost, field="incremental")
    planner.pruning = planner.fused = None  # the general path: every plan profiled
    assert isinstance(planner.strategy, dstar_lite.CornerDStarLite)
    s = (float(sc.vehicle.start[0]), float(sc.vehicle.start[1]))
    goal = (float(sc.vehicle.goal[0]), float(sc.vehicle.goal[1]))
    rng = np.random.default_rng(0)
    for _ in range(steps):
        belief.sweep(s, sc.vehicle.sensor_range)
        phase = float(rng.uniform(0.0, sc.health.dt))
        d = planner.step(s, belief, phase, 0.1 * phase)
        if d is None or d.execute_to == goal:
            break
        s = d.execute_to
    return visited


@pytest.mark.parametrize("size,seed,weights,sensor_range,goal,share", [
    (40, 0, (1.0, 0.0, 0.0), 4, None, 0.9),
    (32, 1, (0.0, 1.0, 0.0), 2, None, 0.9),
    (36, 2, (0.3, 0.3, 0.4), 3, [20, 17], 0.95),
    (28, 3, (0.5, 0.5, 0.0), 5, None, 0.95),
    (96, 4, (1.0, 0.0, 0.0), 4, None, 0.6),  # the longer the plans, the more is kept
])
def test_kept_tails_equal_a_walk_from_scratch(size, seed, weights, sensor_range, goal, share,
                                              monkeypatch):
    kept, fresh = _walk(_scenario(size, seed, weights, sensor_range, goal), monkeypatch)
    assert fresh > 0 and kept < share * fresh


def test_an_empty_memo_keeps_nothing_across_calls():
    sc = _scenario(16, 0, (1.0, 0.0, 0.0))
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    belief = Belief(grid, est)
    planner = Planner(grid, sc, fm, prog, cost, field="dijkstra")
    planner.pruning = planner.fused = None
    belief.sweep((0.0, 0.0), 4.0)
    planner.step((0.0, 0.0), belief, 0.0, 0.0)
    assert np.all(planner.strategy.paths.tails[:, -1, 0] == -np.inf)


def test_a_repair_that_clears_no_hop_plans_otherwise(monkeypatch):
    """With the hops around changed g left kept (the repair's clearing disabled), some replan's
    kept plans differ from the walk from scratch."""
    monkeypatch.setattr(dstar_lite, "forget_hops", lambda *args: None)
    sc = _scenario(40, 0, (1.0, 0.0, 0.0))
    state_update = dstar_lite.DStarLiteState.update

    def no_clearing(self, terrain, rate, changed, vehicle, targets):
        paths = self.paths
        self.paths = PathMemo.empty(self.lower.size, 0)  # the repair clears nothing ...
        try:
            return state_update(self, terrain, rate, changed, vehicle, targets)
        finally:
            self.paths = paths  # ... while the plans keep their memo

    monkeypatch.setattr(dstar_lite.DStarLiteState, "update", no_clearing)
    with pytest.raises(AssertionError, match="not equal"):
        _walk(sc, monkeypatch)


def test_the_memo_is_zeros_and_leaves_numpys_huge_page_advice_as_it_was():
    import importlib

    multiarray = importlib.import_module("numpy._core.multiarray")
    memo = PathMemo.empty(3, 1000)
    assert not memo.hops.any() and memo.hops.dtype == np.int32 and memo.hops.shape == (3, 1000, 7)
    assert memo.tails.shape == (3, 1001, 2) and np.all(memo.tails[:, -1, 0] == -np.inf)
    assert not memo.tails[:, :-1].any()
    before = multiarray._set_madvise_hugepage(True)
    assert before is True  # numpy's default, restored by sparse_zeros
    multiarray._set_madvise_hugepage(False)
    profiles.sparse_zeros((4,), np.float64)
    assert multiarray._set_madvise_hugepage(True) is False  # restored to what it was
