"""Intervals by the unit of replication (missionsim.campaign.intervals) against independent
oracles: scipy's t interval over the per-map means, numbers worked out by hand, and brute-force
simulations of many synthetic campaigns with a strong map effect, where the per-run interval
is too narrow and the one over the maps covers the true mean 95% of the time."""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd
import pytest
from rich.console import Console
from scipy import stats

from missionsim.campaign.intervals import (
    effective_size,
    map_units,
    mean_ci,
    proportion_ci,
    unit_text,
    wilson,
)
from missionsim.campaign.summary import summarize, summary_table
from missionsim.report.paired import paired_differences

Z = stats.norm.ppf(0.975)


def _map_means_t(x: np.ndarray, units: np.ndarray) -> tuple[float, float]:
    means = pd.Series(x).groupby(units).mean().to_numpy()
    return stats.t.interval(0.95, means.size - 1, loc=means.mean(), scale=stats.sem(means))


@pytest.mark.parametrize("maps,seeds", [(2, 3), (7, 4), (50, 4)])
def test_equal_runs_per_map_give_the_t_interval_over_the_map_means(maps, seeds):
    rng = np.random.default_rng(maps)
    units = np.repeat(np.arange(maps), seeds)
    x = rng.normal(0, 3, maps)[units] + rng.normal(10, 1, units.size)
    ci = mean_ci(x, units)
    assert ci.n == maps * seeds and ci.mean == pytest.approx(x.mean())
    assert ci.sd == pytest.approx(x.std(ddof=1))  # the runs' spread, not the mean's
    assert (ci.low, ci.high) == pytest.approx(_map_means_t(x, units), rel=1e-12)


@pytest.mark.parametrize("n", [2, 9, 200])
def test_one_run_per_map_is_the_per_run_t_interval(n):
    x = np.random.default_rng(n).gamma(2.0, 3.0, n)
    want = stats.t.interval(0.95, n - 1, loc=x.mean(), scale=stats.sem(x))
    assert tuple(mean_ci(x, np.arange(n))[3:]) == pytest.approx(want, rel=1e-12)
    assert tuple(mean_ci(x)[3:]) == pytest.approx(want, rel=1e-12)
    hits = x > 6
    assert proportion_ci(hits, np.arange(n) * 7) == pytest.approx(wilson(hits.sum(), n),
                                                                  rel=1e-12)


def test_unequal_maps_by_hand():
    """Three maps with 2, 1 and 3 runs; the pooled mean and the cluster-robust variance."""
    x = np.array([1.0, 3.0, 5.0, 6.0, 8.0, 10.0])
    units = np.array(["a", "a", "b", "c", "c", "c"])
    # mean 33 / 6 = 5.5; residual sums per map: -7, -0.5, 7.5; 49 + 0.25 + 56.25 = 105.5
    var = 3 / 2 * 105.5 / 36
    half = stats.t.ppf(0.975, 2) * math.sqrt(var)
    ci = mean_ci(np.append(x, np.nan), np.append(units, "d"))  # a NaN (failed run) is left out, map too
    assert ci.mean == 5.5 and ci.n == 6
    assert (ci.low, ci.high) == pytest.approx((5.5 - half, 5.5 + half), rel=1e-12)
    # the per-map means' interval would centre on (2 + 5 + 8) / 3 = 5: the pooled mean is kept
    assert ci.mean != pytest.approx(5.0)
    assert math.isnan(mean_ci(x[:2], units[:2]).low)  # one map: nothing to measure spread with


def test_effective_size_by_hand():
    """Four maps of three runs, all or nothing on each: deff = 11/3, a third of the runs."""
    hits = np.repeat([True, False, True, False], 3)
    units = np.repeat(np.arange(4), 3)
    # p = 1/2; residual sums ±1.5, squares 9; cluster variance 4/3 · 9 / 144 = 1/12;
    # the per-run one (1/4) / 11; deff = 11/3
    n_eff = 12 / (11 / 3) * (stats.t.ppf(0.975, 11) / stats.t.ppf(0.975, 3)) ** 2
    assert effective_size(hits, units) == pytest.approx(n_eff, rel=1e-12)
    low, high = proportion_ci(hits, units)
    centre = (0.5 + Z * Z / (2 * n_eff)) / (1 + Z * Z / n_eff)
    w = Z * math.sqrt(0.25 / n_eff + Z * Z / (4 * n_eff ** 2)) / (1 + Z * Z / n_eff)
    assert (low, high) == pytest.approx((centre - w, centre + w), rel=1e-12)
    assert high - low > 2 * (wilson(6, 12)[1] - 0.5)  # wider than the per-run Wilson


@pytest.mark.parametrize("units", [None, np.repeat(np.arange(50), 4)])
def test_no_success_is_not_a_point(units):
    hits = np.zeros(200, dtype=bool)
    low, high = proportion_ci(hits, units)
    assert low == 0.0 and high > 0.0
    assert wilson(0, 200)[1] == pytest.approx(Z * Z / (200 + Z * Z))
    low, high = proportion_ci(~hits, units)
    assert high == 1.0 and low < 1.0
    # over the maps a little wider than over the runs: 49 degrees of freedom, not 199
    if units is not None:
        assert proportion_ci(hits, units)[1] > wilson(0, 200)[1]


def test_a_paired_win_rate_with_no_wins_has_an_interval():
    rows = [{"case": c, "replication": r, "status": "ok", "damage": 10.0 + r % 4 + (c == "a")}
            for c in ("b", "a") for r in range(16)]
    row = paired_differences(pd.DataFrame(rows), "b", ["damage"], maps=4).iloc[0]
    assert row.win_rate == 0.0 and row.units == 4
    assert row.win_ci95_low == 0.0 and 0.0 < row.win_ci95_high < 1.0


def _campaigns(rng: np.random.Generator, sizes: np.ndarray, n: int, tau: float = 1.0,
               sigma: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """``n`` synthetic campaigns: a run's value is 0 + its map's effect (sd tau) + noise."""
    units = np.repeat(np.arange(sizes.size), sizes)
    x = rng.normal(0, tau, (n, sizes.size))[:, units] + rng.normal(0, sigma, (n, units.size))
    return x, units


def _coverage(x: np.ndarray, units: np.ndarray | None, truth: float = 0.0) -> float:
    cis = [mean_ci(row, units) for row in x]
    return float(np.mean([c.low <= truth <= c.high for c in cis]))


def test_with_a_strong_map_effect_only_the_interval_over_maps_covers():
    """6 maps x 5 seeds, intra-map correlation 0.8: 4000 campaigns.  Over the maps the
    interval is exact (t over 6 map means): 95%.  Over the runs it covers about 2/3; with the
    maps as clusters but t on N - 1 degrees of freedom instead of G - 1, about 90%."""
    x, units = _campaigns(np.random.default_rng(20261220), np.full(6, 5), 4000)
    assert 0.94 <= _coverage(x, units) <= 0.96
    assert _coverage(x, None) < 0.75
    wrong_df = [abs(r.mean()) <= stats.t.ppf(0.975, 29) / stats.t.ppf(0.975, 5)
                * (mean_ci(r, units).high - r.mean()) for r in x]
    assert np.mean(wrong_df) < 0.92


def test_unequal_runs_per_map_still_cover():
    """30 maps with 1 to 8 runs each (a failed run leaves a map short): the pooled mean with
    the cluster-robust variance covers ~95%; the per-run interval does not."""
    rng = np.random.default_rng(7)
    x, units = _campaigns(rng, rng.integers(1, 9, 30), 3000)
    assert 0.925 <= _coverage(x, units) <= 0.965
    assert _coverage(x, None) < 0.85


def test_success_rates_cover_when_maps_decide():
    """Per-map success probabilities from Beta(0.6, 2.4) (mean 0.2, intra-map correlation
    0.25), 40 maps x 5 seeds, 3000 campaigns: the clustered Wilson covers the true 0.2 about
    95%; the per-run Wilson (deff ≈ 2 ignored) about 83%."""
    rng = np.random.default_rng(11)
    units = np.repeat(np.arange(40), 5)
    p_map = rng.beta(0.6, 2.4, (3000, 40))
    hits = rng.random((3000, 200)) < p_map[:, units]
    covered = [(lo <= 0.2 <= hi) for lo, hi in (proportion_ci(h, units) for h in hits)]
    naive = [(lo <= 0.2 <= hi) for lo, hi in (proportion_ci(h) for h in hits)]
    assert 0.93 <= np.mean(covered) <= 0.97
    assert np.mean(naive) < 0.88


def test_rare_successes_cover_and_are_never_a_point():
    """A rare success (mean 0.02, concentrated on few maps): the upper bound stays above 0
    in every campaign, including those with no success at all."""
    rng = np.random.default_rng(5)
    units = np.repeat(np.arange(50), 4)
    p_map = rng.beta(0.2, 9.8, (2000, 50))
    hits = rng.random((2000, 200)) < p_map[:, units]
    cis = np.array([proportion_ci(h, units) for h in hits])
    assert (cis[:, 1] > 0).all() and (cis[:, 1] > cis[:, 0]).all()
    assert (hits.sum(axis=1) == 0).any()
    assert np.mean((cis[:, 0] <= 0.02) & (0.02 <= cis[:, 1])) >= 0.92


def _runs(maps: int | None, seeds: int) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    rows = []
    n = (maps or 1) * seeds
    effect = rng.normal(0, 20, maps or 1)
    for r in range(n):
        row = {"case": "c", "replication": r, "seed": r, "status": "ok",
               "outcome": "goal_reached" if r % 3 else "end_of_life",
               "fault_eom_true": 100 + effect[r % (maps or 1)] + rng.normal(0, 2), "run": r}
        if maps:
            row["map.seed"] = 1000 + r % maps
        rows.append(row)
    return pd.DataFrame(rows)


def _render(table) -> str:
    console = Console(file=io.StringIO(), width=250)
    console.print(table)
    return " ".join(console.file.getvalue().split())  # the caption wraps


def test_the_summary_takes_the_map_as_the_unit_and_says_so():
    runs = _runs(5, 4)
    s = summarize(runs, ["case"], ["map.seed"]).iloc[0]
    assert (s.runs, s.maps) == (20, 5)
    units = runs["map.seed"].to_numpy()
    assert (s.fault_eom_true_ci95_low, s.fault_eom_true_ci95_high) == pytest.approx(
        _map_means_t(runs.fault_eom_true.to_numpy(), units))
    hits = (runs.outcome == "goal_reached").to_numpy()
    assert (s.success_ci95_low, s.success_ci95_high) == pytest.approx(
        proportion_ci(hits, units))
    assert "map.seed_mean" not in s  # an input, not a metric, even when not excluded
    assert "map.seed_mean" not in summarize(runs, ["case"]).columns
    text = _render(summary_table(summarize(runs, ["case"]), ["case"], "t"))
    assert "20 runs each: 5 maps × 4 seeds" in text and "map as the unit" in text


def test_on_one_fixed_map_the_intervals_are_the_per_run_ones_about_that_map():
    runs = _runs(None, 12)
    s = summarize(runs, ["case"]).iloc[0]
    x = runs.fault_eom_true.to_numpy()
    assert s.maps == 1
    assert (s.fault_eom_true_ci95_low, s.fault_eom_true_ci95_high) == pytest.approx(
        stats.t.interval(0.95, 11, loc=x.mean(), scale=stats.sem(x)))
    assert (s.success_ci95_low, s.success_ci95_high) == wilson(8, 12)
    text = _render(summary_table(summarize(runs, ["case"]), ["case"], "t"))
    assert "1 map × 12 seeds" in text and "about that map" in text
    # one map named in a column (a campaign with maps = 1) is the same design
    assert map_units(runs.assign(**{"map.seed": 5})) is None


def test_unit_text():
    assert unit_text(200, 50) == "50 maps × 4 seeds"
    assert unit_text(50, 50) == "50 maps × 1 seed"
    assert unit_text(7, 1) == "1 map × 7 seeds"
    assert unit_text(10, 4) == "10 runs on 4 maps"


def test_a_table_of_groups_on_different_designs_names_each_rows_unit():
    runs = pd.concat([_runs(5, 4), _runs(None, 12).assign(case="fixed")], ignore_index=True)
    summary = summarize(runs, ["case"])
    assert list(summary.maps) == [5, 1]
    text = _render(summary_table(summary, ["case"], "t"))
    assert "maps × seeds" in text and "5 maps × 4 seeds" in text and "1 map × 12 seeds" in text
    assert "runs each" not in text and "over the runs where on one" in text
