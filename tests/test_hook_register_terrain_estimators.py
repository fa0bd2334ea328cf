"""Hook ``missionsim_register_terrain_estimators``: the built-ins and a third-party estimator."""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim import plugins, testing
from missionsim.hookspecs import hookimpl


def builtins():
    reg = plugins.collect(plugins.get_plugin_manager(load_entry_points=False))
    return {n: reg.get("terrain_estimator", n) for n in reg.names("terrain_estimator")}


def test_builtins_register_through_the_hook():
    assert sorted(builtins()) == ["expected_rate", "fixed", "frequencies", "running_average"]


def test_expected_rate_matches_the_mean_damage_rate():
    """By definition: L(te*, v)^m equals the mean of L(te, v)^m over the observed free cells,
    and, damage being convex in terrain, te* lies above their mean terrain (Jensen)."""
    from missionsim.config import EstimatorConfig
    from missionsim.world.estimators import ExpectedRate

    def load(te, v):
        return 50.0 * (v * te ** 0.2 + te * v ** 0.5)  # docs/reference.md §2.2, written out here

    rng = np.random.default_rng(1)
    terrain = rng.choice([0.1, 0.35, 0.55, 0.75, 1.0], size=(12, 15))
    observed = rng.random((12, 15)) < 0.5
    for m, v in ((3.0, 0.2), (2.0, 0.4), (5.0, 0.25)):
        est = ExpectedRate(EstimatorConfig(method="expected_rate",
                                           params=(("exponent", m), ("speed", v))))
        te = est.estimate(terrain, observed, 1.0)
        free = terrain[observed & (terrain < 1.0)]
        assert load(te, v) ** m == pytest.approx(np.mean(load(free, v) ** m), rel=1e-9)
        assert free.mean() < te < free.max()
    est = ExpectedRate(EstimatorConfig(method="expected_rate", guess=0.55))
    assert est.estimate(terrain, np.zeros_like(observed), 1.0) == 0.55  # nothing seen yet
    assert est.estimate(np.full((2, 2), 0.35), np.ones((2, 2), bool), 1.0) == 0.35


@pytest.mark.parametrize("name", sorted(builtins()))
def test_every_builtin_keeps_the_estimator_contract(name):
    testing.check_terrain_estimator(builtins()[name])


class Easy:
    """Believes every unknown cell is the easiest terrain (an optimist)."""

    name = "easy"

    def __init__(self, config):
        pass

    def estimate(self, terrain, observed, obstacle):
        return np.full(terrain.shape, 0.1)


class EasyPlugin:
    @hookimpl
    def missionsim_register_terrain_estimators(self, register):
        register("easy", Easy)


def test_third_party_estimator_is_chosen_by_name(missionsim_use, missionsim_small_scenario):
    testing.check_terrain_estimator(Easy)
    missionsim_use(EasyPlugin())
    sc = missionsim_small_scenario(**{"estimator.method": "easy", "cost.w_time": 0.0,
                                      "cost.w_prognosis": 1.0})
    optimist = missionsim.run_mission(sc)
    pessimist = missionsim.run_mission(sc.replace(**{"estimator.method": "fixed",
                                                     "estimator.guess": 0.9}))
    # the optimist predicts less fault for its first plan than the pessimist
    assert optimist.plans.plan_fvar.iloc[0] < pessimist.plans.plan_fvar.iloc[0]
