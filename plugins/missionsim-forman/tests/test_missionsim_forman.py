"""The Forman plugin keeps missionsim's contracts, and missions run with it."""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim import plugins, testing
from missionsim.errors import ConfigError
from missionsim.health.ekf import EKFPrognoser
from missionsim.health.paris import ParisLaw
from missionsim.health.particle import ParticlePrognoser

forman = pytest.importorskip("missionsim_forman")


def test_contract():
    testing.check_fault_model(forman.FormanLaw)


@pytest.mark.parametrize("prognoser", [EKFPrognoser, ParticlePrognoser], ids=["ekf", "particle"])
def test_builtin_prognosers_predict_it(prognoser):
    testing.check_prognoser(prognoser, forman.FormanLaw, {"fracture": 2000.0})


def test_it_is_the_paris_law_far_from_fracture():
    cfg = testing.fault_config(forman.FormanLaw, fracture=1e12)
    f = np.array([0.0, 1.0, 30.0])
    np.testing.assert_allclose(forman.FormanLaw(cfg).mean_step(f, 0.4),
                               ParisLaw(cfg).mean_step(f, 0.4), rtol=1e-9)


def test_growth_turns_unstable_near_fracture_and_stops_there():
    model = forman.FormanLaw(testing.fault_config(forman.FormanLaw, fracture=100.0))
    paris = ParisLaw(testing.fault_config(forman.FormanLaw))
    f = np.array([10.0, 50.0, 90.0])
    ratio = (model.mean_step(f, 0.01) - f) / (paris.mean_step(f, 0.01) - f)
    np.testing.assert_allclose(ratio, 1.0 / (1.0 - f / 100.0), rtol=1e-9)
    assert model.mean_step(np.array(99.9), 5.0) == 100.0  # never past the fracture threshold


def test_discovered_through_its_entry_point():
    plugins.reset()
    assert "forman" in plugins.available_names("fault_model")
    assert plugins.registry().owners[("fault_model", "forman")] == "missionsim_forman"


def test_fracture_is_its_own_key_and_must_exceed_critical():
    sc = missionsim.load_scenario({"fault": {"model": "forman", "fracture": 800.0}})
    assert dict(sc.fault.params) == {"fracture": 800.0}
    with pytest.raises(ConfigError, match="fault.fracture"):
        missionsim.load_scenario({"fault": {"model": "forman", "fracture": 400.0}})
    with pytest.raises(ConfigError, match="fault.fracture"):
        missionsim.load_scenario({"fault": {"model": "paris", "fracture": 800.0}})


def test_a_mission_runs_with_it(missionsim_small_scenario):
    sc = missionsim_small_scenario(**{"fault.model": "forman", "fault.fracture": 900.0,
                                      "cost.w_time": 0.5, "cost.w_prognosis": 0.5})
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    assert result.summary["config"]["fault"]["fracture"] == 900.0
