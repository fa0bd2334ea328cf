"""The rate table computes a large batch of few terrain values once per value (the first replan
of a big map) with the numbers of computing every cell, and falls back to every cell for many
values or a NaN."""

from __future__ import annotations

import types

import numpy as np
import pytest

import missionsim
from missionsim.health.paris import ParisLaw
from missionsim.planning.costs import Scales, WeightedCost
from missionsim.planning.rates import RATE_FEW_VALUES, CellRates, RateTable, few_values


def test_few_values_by_hand():
    found, inverse = few_values(np.array([0.5, 0.5, 0.1, 0.5, 0.3, 0.1]), 3)
    np.testing.assert_array_equal(found, [0.5, 0.1, 0.3])
    np.testing.assert_array_equal(inverse, [0, 0, 1, 0, 2, 1])
    assert few_values(np.array([0.5, 0.1, 0.3, 0.2]), 3)[0].size == 0  # too many
    assert few_values(np.array([0.5, np.nan]), 3)[0].size == 0  # NaN


@pytest.mark.parametrize("kind", ["few", "few_and_nan", "many"])
def test_a_whole_map_gets_the_rates_of_every_cell(kind):
    sc = missionsim.load_scenario({"name": "rates"})
    cost = WeightedCost(types.SimpleNamespace(w_time=0.2, w_terrain=0.3, w_prognosis=0.5))
    rates = CellRates(np.array([0.2, 0.25, 0.4]), cost, ParisLaw(sc.fault), Scales(1.3, 2.1, 0.7))
    rng = np.random.default_rng(1)
    values = {"few": [0.1, 0.35, 0.55, 0.75, 1.0], "few_and_nan": [0.1, 0.35, np.nan],
              "many": rng.random(RATE_FEW_VALUES + 1)}[kind]
    terrain = rng.choice(values, size=5000)
    table = RateTable(rates, terrain.size)
    assert table.refresh(terrain, None).size == terrain.size
    rate, drive_rate = rates.rates(terrain)
    np.testing.assert_array_equal(table.cells.rate, rate)
    np.testing.assert_array_equal(table.cells.drive_rate, drive_rate)
    terrain[::7] = 0.55  # a later batch of changed cells, as the sweep reports them
    changed = table.refresh(terrain, None)
    assert changed.size and changed.size < terrain.size
    rate, drive_rate = rates.rates(terrain)
    np.testing.assert_array_equal(table.cells.rate, rate)
    np.testing.assert_array_equal(table.cells.drive_rate, drive_rate)
