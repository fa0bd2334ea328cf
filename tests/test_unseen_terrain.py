"""prognosis.unseen_terrain (docs/reference.md §2.5) and the estimators' distributions (§2.3):
checked against hand-computed posteriors, scipy root finding, brute-force scans and Monte Carlo,
and against the point-value missions they must reproduce."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import optimize, stats

import missionsim
from missionsim.config import EstimatorConfig
from missionsim.errors import ConfigError
from missionsim.kernel.conformal import calibration_seeds, calibration_table, table_of
from missionsim.kernel.mission import run_mission
from missionsim.planning.uncertainty import (
    conformal_quantile,
    first_crossing,
    mixture_prediction,
    mixture_quantile,
    progress_of,
)
from missionsim.testing import check_terrain_estimator
from missionsim.world.estimators import (
    ExpectedRate,
    FixedGuess,
    FrequencyPosterior,
    RunningAverage,
    TerrainDistribution,
)

VALUES = (0.1, 0.35, 0.55, 0.75, 1.0)


def _observed_map():
    terrain = np.array([[0.1, 0.1, 0.35, 1.0],
                        [0.55, 0.1, 0.75, 0.35]])
    observed = np.array([[True, True, True, True],
                         [False, True, False, False]])
    return terrain, observed


# ---- the estimators' distributions -------------------------------------------------------------

def test_frequencies_is_the_dirichlet_posterior_predictive_by_hand():
    est = FrequencyPosterior(EstimatorConfig(method="frequencies"))
    est.bind_terrain_values(VALUES)
    terrain, observed = _observed_map()
    # observed: 0.1 x3, 0.35 x1, 1.0 x1 -> alpha = 1 + (3, 1, 0, 0, 1) = (4, 2, 1, 1, 2), sum 10
    d = est.distribution(terrain, observed, 1.0)
    np.testing.assert_allclose(d.values, VALUES)
    np.testing.assert_allclose(d.probabilities, [0.4, 0.2, 0.1, 0.1, 0.2])
    # the point value: the mean of a free cell, (0.4*0.1 + 0.2*0.35 + 0.1*0.55 + 0.1*0.75) / 0.8
    assert est.estimate(terrain, observed, 1.0) == pytest.approx(0.24 / 0.8)
    # nothing observed: the uniform prior, whose free mean is the mean of the free values
    none = np.zeros_like(observed)
    assert est.estimate(terrain, none, 1.0) == pytest.approx(np.mean(VALUES[:4]))


def test_frequencies_counts_an_off_support_value_for_the_nearest_and_waits_for_its_support():
    est = FrequencyPosterior(EstimatorConfig(method="frequencies", guess=0.3))
    terrain = np.array([[0.12, 0.5, 0.9]])
    observed = np.ones_like(terrain, dtype=bool)
    assert est.estimate(terrain, observed, 1.0) == 0.3  # no support yet: the guess
    est.bind_terrain_values((0.1, 0.55, 1.0))
    np.testing.assert_array_equal(est.counts(terrain, observed), [1, 1, 1])
    check_terrain_estimator(lambda c: _bound(FrequencyPosterior(c)))


def _bound(est):
    est.bind_terrain_values(VALUES)
    return est


def test_the_builtin_estimators_say_what_their_distribution_is():
    terrain, observed = _observed_map()
    cfg = EstimatorConfig(guess=0.55)
    for est in (FixedGuess(cfg), ExpectedRate(cfg)):  # sure of their one value
        d = est.distribution(terrain, observed, 1.0)
        assert d.probabilities.tolist() == [1.0]
        assert d.values[0] == est.estimate(terrain, observed, 1.0)
    d = RunningAverage(cfg).distribution(terrain, observed, 1.0)  # the observed cells' histogram
    np.testing.assert_allclose(d.values, [0.1, 0.35, 1.0])
    np.testing.assert_allclose(d.probabilities, [0.6, 0.2, 0.2])
    assert d.mean() == pytest.approx(terrain[observed].mean())
    free = d.free(1.0)
    np.testing.assert_allclose(free.probabilities, [0.75, 0.25])
    assert TerrainDistribution.point(2.0).free(1.0).values[0] < 1.0


# ---- the mixture, the crossing, the conformal quantile -------------------------------------------

def test_mixture_quantile_solves_the_mixture_cdf():
    rng = np.random.default_rng(4)
    means = rng.normal(50, 20, size=(7, 5))
    sds = rng.uniform(0.5, 9.0, size=(7, 5))
    sds[0, 0] = 0.0  # a point mass among the components
    q = mixture_quantile(means, sds, 0.95)
    for k in range(5):
        def cdf(x, k=k):
            return np.mean([stats.norm.cdf(x, m, s) if s > 0 else float(x >= m)
                            for m, s in zip(means[:, k], sds[:, k])]) - 0.95
        lo, hi = (means[:, k] + 1.65 * sds[:, k]).min() - 1, (means[:, k] + 1.65 * sds[:, k]).max() + 1
        assert q[k] == pytest.approx(optimize.brentq(cdf, lo, hi, xtol=1e-10), abs=1e-7)


def test_a_mixture_prediction_has_the_mixture_moments_and_samples_of_its_cdf():
    rng = np.random.default_rng(5)
    means, sds = rng.normal(30, 5, size=(6, 3)), rng.uniform(1, 4, size=(6, 3))
    fvar = mixture_quantile(means, sds, 0.9)
    pred = mixture_prediction(means, sds, fvar, np.full(3, -1), 0.9, 40.0)
    draws = means[:, :, None] + sds[:, :, None] * rng.standard_normal((6, 3, 40000))
    draws = draws.transpose(1, 0, 2).reshape(3, -1)  # brute-force Monte Carlo of the mixture
    np.testing.assert_allclose(pred.mean, draws.mean(axis=1), rtol=2e-3)
    np.testing.assert_allclose(pred.var, draws.var(axis=1), rtol=2e-2)
    np.testing.assert_allclose(pred.exceed, (draws >= 40.0).mean(axis=1), atol=5e-3)
    for x in (25.0, 30.0, 36.0):
        exact = np.mean(stats.norm.cdf(x, means, sds), axis=0)
        np.testing.assert_allclose((pred.samples <= x).mean(axis=1), exact, atol=1 / 32)


def test_first_crossing_is_the_first_tick_of_a_brute_force_scan():
    rng = np.random.default_rng(6)
    n, horizon = 40, 60
    paths = np.cumsum(rng.uniform(0, 3, size=(n, horizon)), axis=1)  # growing quantiles
    n_ticks = rng.integers(1, horizon + 1, size=n)
    end = paths[np.arange(n), n_ticks - 1]
    critical = 45.0

    def quantile_at(rows, ticks):
        return paths[rows, ticks - 1]

    rul = first_crossing(quantile_at, end, n_ticks, critical)
    for k in range(n):
        hit = np.flatnonzero(paths[k, : n_ticks[k]] >= critical)
        assert rul[k] == (hit[0] + 1 if hit.size else -1)


def test_the_conformal_quantile_covers_new_exchangeable_scores():
    assert conformal_quantile(np.arange(1.0, 11.0), 0.8) == 9.0    # ceil(11 * 0.8) = 9th of 10
    assert conformal_quantile(np.arange(1.0, 21.0), 0.99) == 20.0  # past n: the largest
    rng = np.random.default_rng(8)
    hits = []
    for _ in range(4000):
        cal = np.sort(rng.lognormal(0.0, 0.6, 60))
        hits.append(rng.lognormal(0.0, 0.6) <= conformal_quantile(cal, 0.95))
    # split conformal: P(cover) = ceil(61 * 0.95) / 61 = 58 / 61 exactly (57 / 61 for the
    # plain empirical quantile); 4000 draws: s.e. 0.0034
    assert abs(np.mean(hits) - 58 / 61) < 0.01


def test_a_table_pools_a_thin_bin_with_its_neighbours():
    progress = np.array([0.01] * 10 + [0.5] * 100 + [0.97] * 3)
    scores = np.concatenate([np.full(10, 1.0), np.linspace(0, 1, 100), np.full(3, 9.0)])
    t = table_of(progress, scores, missions=4, bins=4, min_scores=20)
    assert t.bin_of(0.0) == 0 and t.bin_of(1.0) == 3 and t.bin_of(0.6) == 2
    assert t.scores[2].size == 100                     # its own
    assert t.scores[0].size == 110                     # + bin 2 (bin 1 is empty)
    assert t.scores[3].size == 103 and t.scores[3][-1] == 9.0
    assert progress_of((3.0, 2.0), (3, 2), (18, 15)) == 0.0
    assert progress_of((18.0, 15.0), (3, 2), (18, 15)) == 1.0


# ---- missions ----------------------------------------------------------------------------------

@pytest.fixture
def small(missionsim_small_scenario):
    def make(**dotted):
        return missionsim_small_scenario(**{"cost.w_time": 0.0, "cost.w_terrain": 0.0,
                                            "cost.w_prognosis": 1.0, "vehicle.sensor_range": 2,
                                            **dotted})
    return make


def test_sampled_with_a_sure_estimator_is_the_point_belief(small):
    """A point-mass distribution at the estimate draws the belief itself: the same plans,
    predictions and mission as 'belief' (the mixture of identical Gaussians is that Gaussian)."""
    plain = missionsim.run_mission(small())
    sampled = missionsim.run_mission(small(**{"prognosis.unseen_terrain": "sampled",
                                              "prognosis.terrain_samples": 3}))
    a, b = plain.plans, sampled.plans
    np.testing.assert_array_equal(a[["x", "y", "speed"]], b[["x", "y", "speed"]])
    np.testing.assert_allclose(b.plan_fvar, a.plan_fvar, rtol=1e-9)
    np.testing.assert_allclose(b.plan_fault_mean, a.plan_fault_mean, rtol=1e-12)
    assert sampled.summary["fault_eom_true"] == plain.summary["fault_eom_true"]


def test_sampled_drives_average_to_the_expected_drive_rate(small):
    """The drive of a plan is linear in the cells' drive rates: over many draws of the unseen
    cells, the mean drives tend to those of the expected drive rate at every unseen cell."""
    from missionsim.kernel.mission import build_components
    from missionsim.planning.step import Planner
    from missionsim.planning.uncertainty import Replan, SampledTerrain
    from missionsim.world.grid import grid_for
    from missionsim.world.sensing import Belief

    sc = small(**{"estimator.method": "frequencies", "prognosis.unseen_terrain": "sampled"})
    grid = grid_for(sc)
    fault, prog, est, cost = build_components(sc)
    belief = Belief(grid, est)
    belief.sweep((1.0, 1.0), 2)
    planner = Planner(grid, sc, fault, prog, cost, rng=np.random.default_rng(0))
    planner.prepare(belief.terrain)
    nodes, tr = planner.candidates((1.0, 1.0), belief)
    prof = planner.profiles((1.0, 1.0), nodes, tr, belief.terrain, 0.0, 0.0, belief.changed)
    scored = np.flatnonzero(np.isfinite(prof.time))
    replan = Replan(*planner._replan_inputs, phase=0.0, partial=0.0, scored=scored,
                    position=(1.0, 1.0), belief=belief, m0=0.0)
    sampler = SampledTerrain(4000, np.random.default_rng(1), planner.rates, 0.95, fault.critical)
    mean_drives = np.mean(sampler.draws(replan), axis=0)
    d = est.distribution(grid.terrain, belief.observed, grid.obstacle).free(grid.obstacle)
    _, table = planner.rates.rates(d.values)
    cells = replan.cells
    expected_rate = cells.drive_rate.copy()
    unseen = np.flatnonzero(~belief.observed.reshape(-1))
    expected_rate[:, unseen] = (table @ d.probabilities)[:, None]
    exact = planner.strategy.profiles(replan.dist, cells._replace(drive_rate=expected_rate),
                                      replan.pieces, replan.targets, 0.0, 0.0).drives[scored]
    assert np.abs(mean_drives - exact).max() <= 0.03 * np.abs(exact).max()
    # and a single draw differs from the point belief (the draws spread)
    one = sampler.draws(replan._replace())[0]
    assert not np.allclose(one, prof.drives[scored])


def test_sampled_missions_repeat_with_their_seed(small):
    sc = small(**{"estimator.method": "frequencies", "prognosis.unseen_terrain": "sampled",
                  "prognosis.terrain_samples": 4})
    a, b = missionsim.run_mission(sc, seed=11), missionsim.run_mission(sc, seed=11)
    np.testing.assert_array_equal(a.plans.plan_fvar, b.plans.plan_fvar)
    assert a.summary["fault_eom_true"] == b.summary["fault_eom_true"]


def test_conformal_rescales_the_point_prediction_and_keeps_the_decisions(small):
    """Within a replan the calibrated FVaR is m0 + q (FVaR - m0), q the conformal quantile of
    the replan's progress bin: an increasing affine map, so the missions choose as 'belief'."""
    sc = small(**{"prognosis.unseen_terrain": "conformal",
                  "prognosis.calibration_missions": 20})
    table = calibration_table(sc, run_mission)
    assert table.missions == 20
    conf = missionsim.run_mission(sc)
    plain = missionsim.run_mission(sc.replace(**{"prognosis.unseen_terrain": "belief"}))
    a, b = plain.plans, conf.plans
    np.testing.assert_array_equal(a[["x", "y", "speed", "target_x", "target_y"]],
                                  b[["x", "y", "speed", "target_x", "target_y"]])
    start, goal = (1, 1), (9, 7)
    for row_a, row_b in zip(a.itertuples(), b.itertuples()):
        q = conformal_quantile(table.scores[table.bin_of(progress_of((row_a.x, row_a.y), start,
                                                                     goal))], 0.95)
        m0 = row_a.estimate_mean
        assert row_b.plan_fvar == pytest.approx(m0 + q * (row_a.plan_fvar - m0), rel=1e-9)


def test_calibration_scores_are_the_calibration_missions_own(small):
    """The table holds (truth - m0) / (FVaR - m0) of every replan of its missions, flown on the
    maps and noise of calibration_seeds with no critical fault."""
    sc = small(**{"prognosis.unseen_terrain": "conformal", "prognosis.calibration_missions": 20,
                  "prognosis.calibration_seed": 5})
    table = calibration_table(sc, run_mission)
    scores = []
    i = 0
    while len(scores) < 20:
        map_seed, noise = calibration_seeds(5, i)
        i += 1
        run = sc.replace(**{"map.seed": map_seed, "prognosis.unseen_terrain": "belief",
                            "fault.critical": 1e12})
        try:
            r = missionsim.run_mission(run, seed=noise)
        except ConfigError:
            continue
        if r.summary["outcome"] == "goal_reached":
            p = r.plans
            scale = p.plan_fvar - p.estimate_mean
            scores.append(((r.summary["fault_eom_true"] - p.estimate_mean) / scale)[scale > 0])
    every = np.sort(np.concatenate(scores))
    pooled = np.unique(np.concatenate(table.scores))
    np.testing.assert_allclose(pooled, np.unique(every))
    assert map_seed != sc.map.seed


def test_conformal_needs_a_random_map(small, tmp_path):
    from missionsim.world.grid import grid_for, write_csv_grid

    path = tmp_path / "map.csv"
    write_csv_grid(grid_for(small()), path)
    sc = small(**{"prognosis.unseen_terrain": "conformal"})
    sc = sc.replace(**{"map.file": str(path)})
    with pytest.raises(ConfigError, match="prognosis.unseen_terrain"):
        missionsim.run_mission(sc)


def test_unseen_terrain_keys_are_validated(small):
    with pytest.raises(ConfigError, match="prognosis.unseen_terrain"):
        small(**{"prognosis.unseen_terrain": "guess"})
    with pytest.raises(ConfigError, match="prognosis.terrain_samples"):
        small(**{"prognosis.terrain_samples": 1})
    with pytest.raises(ConfigError, match="prognosis.calibration_missions"):
        small(**{"prognosis.calibration_missions": 5})
    assert math.isfinite(small().prognosis.calibration_seed)


def test_the_kit_refuses_a_distribution_that_peeks_or_does_not_sum_to_one():
    class Peeks(FixedGuess):
        def distribution(self, terrain, observed, obstacle):
            values, counts = np.unique(terrain, return_counts=True)  # every cell, seen or not
            return TerrainDistribution(values, counts / counts.sum())

    class Leaks(FixedGuess):
        def distribution(self, terrain, observed, obstacle):
            return TerrainDistribution(np.array([0.1, 0.5]), np.array([0.5, 0.4]))

    with pytest.raises(AssertionError, match="unobserved"):
        check_terrain_estimator(Peeks)
    with pytest.raises(AssertionError, match="summing to 1"):
        check_terrain_estimator(Leaks)
    check_terrain_estimator(RunningAverage)


def _coverage(sc, maps):
    """Shares of missions whose true end fault is at or below the FVaR95 of the first and the
    middle replan, over random maps ``maps`` (the noise seed = the map index)."""
    first, middle = [], []
    for i in maps:
        r = missionsim.run_mission(sc.replace(**{"map.seed": 70_000 + i}), seed=i)
        if r.summary["outcome"] != "goal_reached":
            continue
        p, truth = r.plans, r.summary["fault_eom_true"]
        first.append(truth <= p.plan_fvar.iloc[0])
        middle.append(truth <= p.plan_fvar.iloc[len(p) // 2])
    return np.mean(first), np.mean(middle), len(first)


def test_conformal_covers_95_percent_on_maps_it_was_not_calibrated_on(small):
    """The issue's check on a small map: with the frequencies estimator the conformal FVaR95
    covers 90-99 % of the missions at the first and the middle replan, on maps and noise none
    of the calibration missions drove, where the point-value one does not."""
    base = small(**{"estimator.method": "frequencies", "vehicle.sensor_range": 2,
                    "prognosis.calibration_missions": 150})
    conf = base.replace(**{"prognosis.unseen_terrain": "conformal"})
    cov_first, cov_mid, n = _coverage(conf, range(240))
    assert n >= 200
    # binomial s.e. at 0.95 with n = 240: 0.014; the band is the issue's
    assert 0.90 <= cov_first <= 0.99 and 0.90 <= cov_mid <= 0.99, (cov_first, cov_mid)
    plain = _coverage(base, range(240))[:2]
    # the point-value prediction on the same missions misses the band (it covers 85 % at the
    # first replan and 72 % at the middle one)
    assert not all(0.90 <= c <= 0.99 for c in plain), plain


def test_the_calibration_flies_the_planners_model_not_the_truths(small):
    """A [truth] is what the vehicle meets: its calibration table is the one of the scenario
    without it (the operator cannot simulate the truth's parameters)."""
    sc = small(**{"prognosis.unseen_terrain": "conformal", "prognosis.calibration_missions": 20})
    wrong = sc.replace(**{"truth.fault.p1": 3 * sc.fault.p1})
    assert calibration_table(wrong, run_mission) is calibration_table(sc, run_mission)
    from missionsim.kernel import conformal

    fresh = conformal._calibrate(wrong, run_mission)  # anew, the truth in its scenario
    for a, b in zip(fresh.scores, calibration_table(sc, run_mission).scores):
        np.testing.assert_array_equal(a, b)


def test_the_calibration_is_no_missions_work(small):
    """The table is computed once per process before the first mission that needs it, outside
    that mission's limits.run_seconds and wall time: a limit far below the calibration's time
    (150 missions) but above one mission's lets every mission finish."""
    from missionsim.kernel import conformal

    sc = small(**{"prognosis.unseen_terrain": "conformal", "prognosis.calibration_missions": 150,
                  "prognosis.calibration_seed": 9, "limits.run_seconds": 0.5})
    missionsim.run_mission(small())  # the compiled kernels loaded: a mission's own time
    conformal._TABLES.clear()
    t0 = __import__("time").perf_counter()
    result = missionsim.run_mission(sc)
    took = __import__("time").perf_counter() - t0
    assert result.summary["outcome"] == "goal_reached"
    assert result.summary["wall_time_s"] < 0.5 < took  # the 150 calibration missions took longer


def test_sampled_needs_an_estimator_with_a_distribution(missionsim_use, small):
    """Refused when the scenario is read (one line naming the key), not mid-mission."""
    from missionsim.hookspecs import hookimpl

    class Sure:
        name = "sure"

        def __init__(self, config):
            self.guess = 0.3

        def estimate(self, terrain, observed, obstacle):
            return self.guess

    class Plugin:
        @hookimpl
        def missionsim_register_terrain_estimators(self, register):
            register("sure", Sure)

    missionsim_use(Plugin())
    with pytest.raises(ConfigError, match="prognosis.unseen_terrain: 'sampled' draws the unseen "
                                          "cells from the terrain estimator's distribution; "
                                          "estimator 'sure' has none"):
        small(**{"estimator.method": "sure", "prognosis.unseen_terrain": "sampled"})
    small(**{"estimator.method": "sure"})  # fine without sampling
