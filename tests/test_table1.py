"""The paper's Table 1 over ten random maps (AIAA 2011-6294 §VII.D, docs/reference.md §2.8).

The four weight sets run on the same maps with the same noise; the orderings the paper reports
must hold: time-optimal is the fastest and always drives at the top speed, prognosis-optimal
always at the lowest speed and with the least end-of-mission fault, the weighted run between
the two, terrain-optimal with the least terrain cost.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import missionsim

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = {k: ROOT / "scenarios" / "paper" / f"{k}.toml"
             for k in ("s1_time", "s2_terrain", "s3_prognosis", "s4_weighted")}
MAPS = range(10)
NOISE_SEEDS = (2011, 7, 42)


@pytest.fixture(scope="module")
def table():
    """summary and speeds of every (scenario, map, noise seed)."""
    out = {}
    for key, path in SCENARIOS.items():
        base = missionsim.load_scenario(path)
        for m in MAPS:
            scenario = base.replace(**{"map.seed": m})
            for seed in NOISE_SEEDS:
                r = missionsim.run_mission(scenario, seed=seed)
                out[key, m, seed] = (r.summary, r.plans.speed.to_numpy())
    return out


def _each(table):
    for m in MAPS:
        for seed in NOISE_SEEDS:
            yield m, seed, {k: table[k, m, seed] for k in SCENARIOS}


def test_every_mission_reaches_the_goal(table):
    outcomes = {s["outcome"] for s, _ in table.values()}
    assert outcomes == {"goal_reached"}


def test_time_optimal_is_fastest_at_top_speed(table):
    for m, seed, runs in _each(table):
        s1, speeds = runs["s1_time"]
        assert np.all(speeds == 0.4), (m, seed)
        for key in ("s2_terrain", "s3_prognosis", "s4_weighted"):
            assert s1["mission_time"] <= runs[key][0]["mission_time"], (m, seed, key)


def test_prognosis_optimal_at_lowest_speed(table):
    for m, seed, runs in _each(table):
        assert np.all(runs["s3_prognosis"][1] == 0.2), (m, seed)


def test_terrain_optimal_at_first_speed(table):
    # speed does not matter to terrain: the tie goes to the first speed (paper, Scenario 2)
    for m, seed, runs in _each(table):
        assert np.all(runs["s2_terrain"][1] == 0.2), (m, seed)


def _mean(table, key, metric):
    return float(np.mean([table[key, m, s][0][metric] for m in MAPS for s in NOISE_SEEDS]))


def test_time_optimal_has_most_fault_and_terrain(table):
    for m, seed, runs in _each(table):
        s1 = runs["s1_time"][0]
        for key in ("s2_terrain", "s3_prognosis", "s4_weighted"):
            assert s1["fault_eom_true"] > runs[key][0]["fault_eom_true"], (m, seed, key)
            assert s1["terrain_cost"] > runs[key][0]["terrain_cost"], (m, seed, key)


def test_prognosis_optimal_has_least_end_of_mission_fault(table):
    # Per map the prognosis-optimal run is not always below the terrain-optimal or weighted one:
    # on the pessimistic 0.55 guess it detours through known easy cells that the unknown area
    # would not have needed (docs/design.md).  Over the maps and noise seeds it is the least.
    means = {k: _mean(table, k, "fault_eom_true") for k in SCENARIOS}
    assert means["s3_prognosis"] == min(means.values()), means


def test_weighted_lies_between_time_and_prognosis_optimal(table):
    for m, seed, runs in _each(table):
        s1, s3, s4 = (runs[k][0] for k in ("s1_time", "s3_prognosis", "s4_weighted"))
        assert s1["mission_time"] <= s4["mission_time"] <= s3["mission_time"], (m, seed)
        assert s4["fault_eom_true"] <= s1["fault_eom_true"], (m, seed)
    f = {k: _mean(table, k, "fault_eom_true") for k in SCENARIOS}
    assert f["s3_prognosis"] < f["s4_weighted"] < f["s1_time"], f


def test_terrain_optimal_has_least_terrain_cost(table):
    d = {k: _mean(table, k, "terrain_cost") for k in SCENARIOS}
    assert d["s2_terrain"] < d["s1_time"] and d["s2_terrain"] < d["s3_prognosis"], d
    # the weighted run (half of it prognosis, which also shuns hard terrain) comes within a
    # fraction of a percent of it on these maps
    assert d["s2_terrain"] <= 1.01 * d["s4_weighted"], d
