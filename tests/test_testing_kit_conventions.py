"""The contract kit's one convention for configs (a dict of a section's keys, a config object
deprecated for one release), failure messages that print the values they compared, and a
RUL-censoring check that says which critical fault it used.

Oracles: the FaultConfig the check hands the factory, compared field by field with the dict it
was given; the numbers of the broken components, computed here and looked for in the message."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

from missionsim import testing
from missionsim.config import CostConfig, EstimatorConfig, FaultConfig
from missionsim.health.ekf import EKFPrognoser
from missionsim.health.paris import ParisLaw
from missionsim.planning.costs import WeightedCost
from missionsim.testing.prognosers import out_of_reach
from missionsim.world.estimators import FixedGuess


class Recording(ParisLaw):
    """The Paris law, remembering the configs it was built with."""

    seen: list = []

    def __init__(self, config):
        Recording.seen.append(config)
        super().__init__(config)


class RecordingEKF(EKFPrognoser):
    criticals: list = []

    def __init__(self, fault_model, scenario):
        RecordingEKF.criticals.append(fault_model.critical)
        super().__init__(fault_model, scenario)


def test_check_fault_model_and_check_prognoser_take_the_same_dict():
    keys = {"p1": 6e-5, "process_var": 0.02}
    Recording.seen = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a dict is the convention: no warning
        testing.check_fault_model(Recording, keys)
        first = list(Recording.seen)
        Recording.seen = []
        testing.check_prognoser(EKFPrognoser, Recording, keys, n_mc=20_000)
    for cfg in first + Recording.seen:
        assert (cfg.p1, cfg.process_var) == (6e-5, 0.02)
    assert first[0] == FaultConfig(p1=6e-5, process_var=0.02)


def test_a_fault_config_still_works_for_one_release_with_a_deprecation_warning():
    cfg = FaultConfig(p1=6e-5, process_var=0.02)
    Recording.seen = []
    with pytest.warns(DeprecationWarning, match=r"check_fault_model: pass the \[fault\] keys "
                                                r"as a dict"):
        testing.check_fault_model(Recording, cfg)
    assert Recording.seen[0] == cfg
    with pytest.warns(DeprecationWarning, match="config= is deprecated"):
        testing.check_fault_model(Recording, config=cfg)
    Recording.seen = []
    with pytest.warns(DeprecationWarning, match=r"check_prognoser: pass the \[fault\] keys"):
        testing.check_prognoser(EKFPrognoser, Recording, cfg, n_mc=20_000)
    assert all((c.p1, c.process_var) == (6e-5, 0.02) for c in Recording.seen)


def test_the_cost_and_estimator_checks_follow_the_same_convention():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fn = testing.check_cost_function(WeightedCost, {"w_time": 0.5, "w_terrain": 0.5})
        assert (fn.w_time, fn.w_terrain, fn.w_prognosis) == (0.5, 0.5, 0.0)
        est = testing.check_terrain_estimator(FixedGuess, {"guess": 0.3})
        assert float(est.estimate(np.zeros((8, 10)), np.zeros((8, 10), bool), 1.0)) == 0.3
    with pytest.warns(DeprecationWarning, match=r"pass the \[cost\] keys as a dict"):
        testing.check_cost_function(WeightedCost, CostConfig(w_time=1.0))
    with pytest.warns(DeprecationWarning, match="config= is deprecated"):
        testing.check_terrain_estimator(FixedGuess, config=EstimatorConfig(guess=0.3))


def test_anything_else_is_a_type_error_saying_what_to_pass():
    with pytest.raises(TypeError, match=r"fault must be a dict of \[fault\] keys"):
        testing.check_fault_model(ParisLaw, [("p1", 1e-4)])
    with pytest.raises(TypeError, match=r"cost must be a dict of \[cost\] keys"):
        testing.check_cost_function(WeightedCost, FaultConfig())


def test_the_censoring_check_sets_its_critical_fault_out_of_reach_and_says_so():
    """Not 1e12: the critical fault is out of reach of the Monte Carlo by a stated margin, and
    the user's critical is not used there (it would be reached)."""
    RecordingEKF.criticals = []
    testing.check_prognoser(RecordingEKF, ParisLaw, {"critical": 25.0}, n_mc=20_000)
    mc = testing.monte_carlo(ParisLaw(testing.fault_config(ParisLaw, initial_mean=20.0,
                                                           initial_var=0.1)),
                             20.0, 0.1, testing._drives(ParisLaw(FaultConfig()),
                                                        testing.REFERENCE_LOADS), n=20_000)
    expected = out_of_reach(mc)
    first = RecordingEKF.criticals[0]
    assert first == pytest.approx(expected, rel=0.02)  # the same rule, another MC sample
    peak = float(mc["quantile"].max())
    assert first >= 2 * peak and first >= peak + 10 * float(mc["sd"].max())
    assert all(c < 1e6 for c in RecordingEKF.criticals)  # nothing like 1e12


class NeverCensors(EKFPrognoser):
    def predict(self, drives, n_ticks):
        pred = super().predict(drives, n_ticks)
        return type(pred)(mean=pred.mean, var=pred.var, fvar=pred.fvar,
                          rul_ticks=np.where(pred.rul_ticks < 0, 7, pred.rul_ticks))


def test_the_censoring_failure_prints_the_critical_and_the_ruls():
    with pytest.raises(AssertionError) as failure:
        testing.check_prognoser(NeverCensors, n_mc=20_000)
    text = str(failure.value)
    assert "the RUL must be censored (-1)" in text and "got rul_ticks [7, 7, 7]" in text
    critical = float(re.search(r"critical ([0-9.e+]+) \(set by the check\)", text).group(1))
    peak = float(re.search(r"0.95-quantile peaks at ([0-9.e+]+)", text).group(1))
    assert critical >= 2 * peak


class WrongRisk(EKFPrognoser):
    def __init__(self, fault_model, scenario):
        super().__init__(fault_model, scenario)
        self.z_alpha = 1.0


def test_an_fvar_failure_prints_both_numbers_and_the_allowance():
    with pytest.raises(AssertionError) as failure:
        testing.check_prognoser(WrongRisk, n_mc=20_000)
    text = str(failure.value)
    got, mc = (float(x) for x in re.search(r"FVaR95 ([0-9.]+) vs Monte Carlo ([0-9.]+)",
                                           text).groups())
    off = float(re.search(r"off by ([0-9.e-]+)", text).group(1))
    assert off == pytest.approx(abs(got - mc), rel=1e-3, abs=1e-4)
    assert "allowed: 0.02 relative" in text and "0.25 MC sd" in text


class Negative(ParisLaw):
    def drive(self, loads, durations):
        return -super().drive(loads, durations)


class Shrinks(ParisLaw):
    def truth_step(self, f, k, rng):
        return super().truth_step(f, k, rng) * 0.5 + 0.5 * self.floor


class Unsorted(WeightedCost):
    def score(self, time, terrain, prognosis):
        return -np.asarray(time, dtype=float)


@pytest.mark.parametrize("check,message", [
    (lambda: testing.check_fault_model(Negative),
     r"drive must be finite and >= 0: drive\(load [0-9.]+, duration [0-9.]+\) = -[0-9.e-]+"),
    (lambda: testing.check_fault_model(Shrinks),
     r"the mean of 200000 truth steps is [0-9.]+, mean_step gives [0-9.]+ \(allowed difference"),
    (lambda: testing.check_cost_function(Unsorted),
     r"\(time, terrain, prognosis\) \([0-9.]+, [0-9.]+, [0-9.]+\) scores -[0-9.]+"),
])
def test_failures_print_the_values_they_compared(check, message):
    with pytest.raises(AssertionError, match=message):
        check()


def test_out_of_reach_is_beyond_the_monte_carlo_by_its_rule():
    mc = {"quantile": np.array([1.0, 5.0, 4.0]), "sd": np.array([0.1, 2.0, 0.5])}
    assert out_of_reach(mc) == max(10.0, 5.0 + 20.0)
    near_zero = {"quantile": np.array([0.01, 0.02]), "sd": np.array([0.001, 0.001])}
    assert out_of_reach(near_zero) == pytest.approx(1.02)  # at least 1 fault unit above
    assert math.isfinite(out_of_reach(mc))
