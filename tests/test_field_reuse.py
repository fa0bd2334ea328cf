"""A replan whose sweep changed no cell keeps the last Dijkstra field (CornerDijkstra.REUSE):
the missions are those of a search at every replan, to the bit, and a replan that needs a node
the last search did not settle searches again.

The oracle is the search at every replan (REUSE False), which tests/test_strategies_agree.py
checks against the plain numpy/scipy reference.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import missionsim
from missionsim.planning.fields import corner_dijkstra
from missionsim.planning.fields.base import FieldSpec
from missionsim.planning.fields.corner_dijkstra import CornerDijkstra, settled
from missionsim.planning.fields.corner_graph import Q_INF
from missionsim.planning.profiles import HOP_STAMP, MEMO_COLUMNS
from missionsim.planning.rates import CellArrays

SCENARIOS = ["paper/s1_time.toml", "paper/s2_terrain.toml", "paper/s3_prognosis.toml",
             "paper/s4_weighted.toml", "table1_base.toml"]


def _missions(path, reuse, monkeypatch):
    monkeypatch.setattr(CornerDijkstra, "REUSE", reuse)
    sc = missionsim.load_scenario(f"scenarios/{path}")
    return [missionsim.run_mission(sc, seed=seed, field="dijkstra") for seed in range(4)]


@pytest.mark.parametrize("path", SCENARIOS)
def test_a_kept_field_plans_the_missions_of_a_search_at_every_replan(path, monkeypatch):
    made: list[CornerDijkstra] = []
    init = CornerDijkstra.__init__

    def counted(self, spec):
        init(self, spec)
        made.append(self)

    monkeypatch.setattr(CornerDijkstra, "__init__", counted)
    kept = _missions(path, True, monkeypatch)
    reused = sum(s.reused for s in made)
    searched = _missions(path, False, monkeypatch)
    for a, b in zip(kept, searched):
        pd.testing.assert_frame_equal(a.plans, b.plans, check_exact=True)
        pd.testing.assert_frame_equal(a.steps, b.steps, check_exact=True)
    assert reused > 0  # the kept field was used, not only allowed


def test_settled_needs_every_target_at_every_speed_stamped_by_that_search():
    memo = np.zeros((2, 6, MEMO_COLUMNS), dtype=np.int32)
    memo[:, [0, 2, 3], HOP_STAMP] = 7
    assert settled(memo, np.array([0, 2, 3]), np.int32(7))
    assert not settled(memo, np.array([0, 2, 3]), np.int32(8))  # a later search's
    assert not settled(memo, np.array([0, 4]), np.int32(7))  # node 4 was not settled
    memo[1, 2, HOP_STAMP] = 6  # at the second speed, node 2 is an earlier search's
    assert not settled(memo, np.array([2]), np.int32(7))
    assert settled(memo, np.array([0, 3]), np.int32(7))


def test_a_target_the_last_search_left_unsettled_is_searched_again():
    """On a 12 x 9 map, a search for a target near the goal stops early; a replan with the same
    cells and that target keeps its field, one with a target beyond its bound searches again,
    and both give the full field's distances (a search that settles every node)."""
    width, height = 12, 9
    rng = np.random.default_rng(4)
    terrain = rng.uniform(0.1, 0.9, width * height)
    terrain[rng.choice(width * height, 10, replace=False)] = 1.0  # obstacles
    speeds = np.array([0.2, 0.4])
    rate = np.vstack([terrain / v for v in speeds])
    cells = CellArrays(terrain, rate, rate.copy())
    goal = height * (width + 1) + width  # the corner (width, height)
    spec = FieldSpec(width, height, 1.0, goal, speeds, 1.0, 3.0)
    strategy = CornerDijkstra(spec)
    strategy.prepare(None, 1000.0)
    full = corner_dijkstra.dijkstra(width, height, terrain, 1.0, rate, 1000.0, goal, Q_INF,
                                    np.zeros(0, dtype=np.int64))
    near, far = np.array([goal - 1]), np.array([0])
    nothing = np.zeros(0, dtype=np.int64)

    first = strategy.distances(cells, None, (0.0, 0.0), near)
    assert (first[:, far] > full[:, far]).all()  # the early stop left the far node unsettled
    kept = strategy.distances(cells, nothing, (0.0, 0.0), near)
    assert kept is first and strategy.reused == 1 and strategy.stamp == 1
    # another target the first search settled (within its bound): kept, the full field's
    inside = np.array([goal - (width + 1)])  # the node below the goal
    assert settled(strategy.memo, inside, np.int32(1))
    kept = strategy.distances(cells, nothing, (0.0, 0.0), inside)
    assert kept is first and strategy.reused == 2 and strategy.stamp == 1
    np.testing.assert_array_equal(kept[:, inside], full[:, inside])
    again = strategy.distances(cells, nothing, (0.0, 0.0), far)
    assert strategy.reused == 2 and strategy.stamp == 2
    np.testing.assert_array_equal(again[:, far], full[:, far])
    np.testing.assert_array_equal(again[:, near], full[:, near])
    changed = strategy.distances(cells, np.array([5]), (0.0, 0.0), far)  # a cell changed
    assert strategy.reused == 2 and strategy.stamp == 3
    np.testing.assert_array_equal(changed[:, far], full[:, far])
    strategy.prepare(None, 1000.0)  # a new mission's quantum: nothing is kept across it
    strategy.distances(cells, nothing, (0.0, 0.0), far)
    assert strategy.reused == 2 and strategy.stamp == 4
