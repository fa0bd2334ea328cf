"""Components are chosen by name from what the plugins registered, built-ins included."""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim import plugins
from missionsim.errors import ConfigError
from missionsim.hookspecs import hookimpl
from missionsim.planning.costs import WeightedCost


def test_builtins_register_through_the_hooks():
    reg = plugins.collect(plugins.get_plugin_manager(load_entry_points=False))
    assert reg.names("fault_model") == ["battery", "exponential", "paris", "rc_battery"]
    assert reg.names("prognoser") == ["adaptive", "ekf", "particle"]
    assert reg.names("terrain_estimator") == ["expected_rate", "fixed", "frequencies",
                                            "running_average"]
    assert reg.names("cost_function") == ["chance", "cvar", "weighted"]
    assert reg.owners[("prognoser", "ekf")] == "missionsim.health.ekf"
    assert reg.owners[("prognoser", "adaptive")] == "missionsim.health.adaptive"


class SlowestCost(WeightedCost):
    """A cost that always prefers the slowest plan (to see that the named one is used)."""

    name = "slowest"

    def score(self, time, terrain, prognosis):
        return -time


class SlowestPlugin:
    @hookimpl
    def missionsim_register_cost_functions(self, register):
        register("slowest", SlowestCost)


@pytest.fixture
def slowest():
    pm = plugins.get_plugin_manager()
    pm.register(SlowestPlugin(), name="slowest-plugin")
    plugins.use(pm)
    try:
        yield
    finally:
        plugins.reset()


def test_a_registered_component_is_chosen_by_name(slowest):
    assert "slowest" in plugins.available_names("cost_function")
    sc = missionsim.load_scenario({"name": "p", "cost": {"method": "slowest"},
                                   "fault": {"critical": 1e9}, "limits": {"max_steps": 60}})
    plans = missionsim.run_mission(sc).plans
    assert (plans.speed == 0.2).all()


def test_unknown_component_lists_available_names():
    with pytest.raises(ConfigError) as err:
        missionsim.load_scenario({"name": "p", "cost": {"method": "slowest"}})
    assert "cost.method" in str(err.value) and "weighted" in str(err.value)


def test_running_average_estimator_uses_observed_mean():
    import types

    from missionsim.world.estimators import RunningAverage
    est = RunningAverage(types.SimpleNamespace(guess=0.55))
    terrain = np.array([[0.1, 0.35], [1.0, 0.55]])
    observed = np.array([[True, True], [False, False]])
    assert est.estimate(terrain, observed, 1.0) == pytest.approx(0.225)
    assert est.estimate(terrain, np.zeros_like(observed), 1.0) == 0.55
    # never an obstacle, even when only obstacles were seen
    assert est.estimate(np.ones((2, 2)), np.ones((2, 2), bool), 1.0) < 1.0
