"""Hook ``missionsim_register_fault_models``: the built-in fault models and a third-party one."""

from __future__ import annotations

import math

import numpy as np
import pytest

import missionsim
from missionsim import plugins, testing
from missionsim.health.battery import CapacityFade
from missionsim.health.ekf import ekf_predict
from missionsim.health.exponential import ExponentialDegradation
from missionsim.hookspecs import hookimpl


def builtin_fault_models():
    reg = plugins.collect(plugins.get_plugin_manager(load_entry_points=False))
    return {name: reg.get("fault_model", name) for name in reg.names("fault_model")}


def test_builtins_register_through_the_hook():
    pm = plugins.get_plugin_manager(load_entry_points=False)
    names = []
    for impl in pm.hook.missionsim_register_fault_models.get_hookimpls():
        impl.function(register=lambda name, factory: names.append(name))
    assert sorted(names) == ["battery", "exponential", "paris", "rc_battery"]


@pytest.mark.parametrize("name", sorted(builtin_fault_models()))
def test_every_builtin_keeps_the_fault_model_contract(name):
    """A scalar model keeps the fault model contract; one given as its equations (several
    states, rc_battery) the health model contract, from a half-drawn battery."""
    from missionsim.health.equations import has_states

    factory = builtin_fault_models()[name]
    if has_states(factory):
        testing.check_health_model(factory, {"initial_mean": 3800.0, "initial_var": 100.0})
    else:
        testing.check_fault_model(factory)


# ---- the exponential model, against its closed forms -------------------------------------------

def exponential(**keys):
    return ExponentialDegradation(testing.fault_config(ExponentialDegradation, **keys))


def test_exponential_noise_free_growth_is_the_closed_form():
    """f + c grows by exp(sum of drives): the proxy is exact and additive."""
    model = exponential(rate=0.04, load_exponent=2.5, reference_load=20.0, offset=2.0)
    loads = np.array(testing.REFERENCE_LOADS)
    drives = model.drive(loads, np.ones(loads.size))
    np.testing.assert_allclose(drives, 0.04 * (loads / 20.0) ** 2.5, rtol=1e-12)
    f = np.array(3.0)
    for k in drives:
        f = model.mean_step(f, k)
    assert float(f) == pytest.approx((3.0 + 2.0) * math.exp(model.proxy(loads, 1.0).sum()) - 2.0,
                                     rel=1e-10)


def test_exponential_ekf_is_exact_well_above_minus_offset():
    """While P(f < -c) is nil the law is affine, f' = e^K f + (e^K - 1) c, so the EKF's moments
    are the closed form (mean and variance of an affine Gaussian recursion) and match MC."""
    model = exponential(process_var=0.01)
    loads = testing.REFERENCE_LOADS
    drives = model.drive(np.array(loads), np.ones(len(loads)))
    mean, var = 20.0, 0.1
    for k in drives:
        mean, var = math.exp(k) * mean + math.expm1(k) * model.offset, math.exp(2 * k) * var + 0.01
    pred = ekf_predict(model, 20.0, 0.1, np.array([drives]), np.array([len(loads)]), 1.6448536)
    assert pred.mean[0] == pytest.approx(mean, rel=1e-9)
    assert pred.var[0] == pytest.approx(var, rel=1e-9)
    mc = testing.monte_carlo(model, 20.0, 0.1, drives, n=200_000, seed=4)
    assert pred.mean[0] == pytest.approx(mc["mean"][-1], rel=0.001)
    assert math.sqrt(pred.var[0]) == pytest.approx(mc["sd"][-1], rel=0.01)
    assert pred.fvar[0] == pytest.approx(mc["quantile"][-1], rel=0.005)


def test_exponential_grows_from_zero_and_slower_is_gentler():
    model = exponential()
    slow = model.drive(testing.paper_load(0.55, 0.2), 1.0 / 0.2)  # one unit of distance
    fast = model.drive(testing.paper_load(0.55, 0.4), 1.0 / 0.4)
    assert 0 < slow < fast
    assert float(model.mean_step(np.array(0.0), slow)) > 0.0


# ---- the battery capacity-fade model ------------------------------------------------------------

def test_battery_fade_is_the_power_law_of_throughput():
    """Noise-free: f = B (Q0 + sum A)^z along any profile, tick by tick (exact tick map)."""
    model = CapacityFade(testing.fault_config(CapacityFade, fade_coefficient=0.3,
                                              fade_exponent=0.6, load_exponent=2.0))
    loads = np.array(testing.REFERENCE_LOADS)
    drives = model.drive(loads, np.ones(loads.size))
    np.testing.assert_allclose(drives, (loads / 25.0) ** 2.0, rtol=1e-12)
    f, q0 = np.array(2.0), (2.0 / 0.3) ** (1 / 0.6)
    for k in drives:
        f = model.mean_step(f, k)
    assert float(f) == pytest.approx(0.3 * (q0 + drives.sum()) ** 0.6, rel=1e-10)
    # from zero the first tick jumps to B A^z (infinite initial rate), then decelerates
    first = float(model.mean_step(np.array(0.0), drives[0]))
    assert first == pytest.approx(0.3 * drives[0] ** 0.6, rel=1e-12)
    steps = np.diff([float(model.mean_step(np.array(x), 1.0)) - x for x in (1.0, 2.0, 4.0)])
    assert np.all(steps < 0)


# ---- a third-party fault model -----------------------------------------------------------------

class LinearWear:
    """f grows by the drive: f[k+1] = f[k] + K + w, a signed signal with no physical floor."""

    name = "linear"
    floor = -math.inf

    def __init__(self, config):
        self.process_var = config.process_var
        self.critical = config.critical
        self.initial_mean = config.initial_mean
        self.initial_var = config.initial_var

    def drive(self, load, duration):
        return 1e-3 * np.asarray(load, dtype=float) ** 2 * np.asarray(duration, dtype=float)

    proxy = drive

    def mean_step(self, fault, drive):
        return np.asarray(fault, dtype=float) + drive

    def truth_step(self, fault, drive, rng):
        return self.mean_step(fault, drive) + rng.normal(0.0, math.sqrt(self.process_var),
                                                         np.shape(fault))

    def linearize(self, mean, var, drive):
        return np.asarray(mean, dtype=float) + drive, np.ones(np.shape(mean))


class LinearPlugin:
    @hookimpl
    def missionsim_register_fault_models(self, register):
        register("linear", LinearWear)


def test_third_party_model_keeps_the_contract():
    testing.check_fault_model(LinearWear)


@pytest.mark.parametrize("prognoser", ["ekf", "particle"])
def test_third_party_model_is_chosen_by_name_and_drives_the_truth(missionsim_use,
                                                                  missionsim_small_scenario,
                                                                  prognoser):
    missionsim_use(LinearPlugin())
    sc = missionsim_small_scenario(**{"fault.model": "linear", "fault.process_var": 0.0,
                                      "fault.initial_var": 0.0, "fault.initial_mean": 1.0,
                                      "prognosis.method": prognoser, "prognosis.particles": 100})
    result = missionsim.run_mission(sc)
    s = result.summary
    assert s["outcome"] == "goal_reached"
    # noise-free linear wear: the true fault at the end is the start plus the damage driven
    assert s["fault_eom_true"] == pytest.approx(1.0 + s["damage"], rel=1e-9)
    # and the prognosis of the first plan is that of its own drives
    assert result.plans.plan_fvar.iloc[0] > 1.0


class NoFloor(LinearWear):
    """A model written before fault models declared their floor."""

    name = "nofloor"

    def __getattribute__(self, name):
        if name == "floor":
            raise AttributeError(name)
        return super().__getattribute__(name)


def test_a_model_without_a_floor_is_one_clear_error(missionsim_use, missionsim_small_scenario):
    class Plugin:
        @hookimpl
        def missionsim_register_fault_models(self, register):
            register("nofloor", NoFloor)

    missionsim_use(Plugin())
    sc = missionsim_small_scenario(**{"fault.model": "nofloor"})
    with pytest.raises(missionsim.errors.PluginError, match="fault model 'nofloor'.*floor"):
        missionsim.run_mission(sc)
