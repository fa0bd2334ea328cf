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
    assert sorted(builtins()) == ["fixed", "running_average"]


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
