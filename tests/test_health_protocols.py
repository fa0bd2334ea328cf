"""The optional members of the components are declared protocols, and a filter calls a model's
compiled equation only where the model has not replaced the Python equation it was written for."""

from __future__ import annotations

import numba
import numpy as np
import pytest

import missionsim
from missionsim import testing
from missionsim.config import CostConfig
from missionsim.health.battery import CapacityFade
from missionsim.health.ekf import EKFPrognoser
from missionsim.health.exponential import ExponentialDegradation
from missionsim.health.filter_kernels import STEP, Equations
from missionsim.health.paris import ParisLaw
from missionsim.health.particle import ParticlePrognoser, particle_predict_reference
from missionsim.health.protocols import (
    ChecksConfig,
    ChecksScenario,
    CompiledEKF,
    CompiledEquations,
    CompiledLinearizeTick,
    CompiledParticles,
    PrognosisTerm,
    SeededPrognoser,
    compiled_equation,
    declares,
    undeclared_kernels,
)
from missionsim.planning.costs import WeightedCost
from missionsim.planning.risk import CVaRCost


def _model(cls):
    return cls(testing.fault_config(cls))


class OwnStep(ParisLaw):
    """Replaces mean_step only: the compiled mean_step no longer computes its equation."""

    def mean_step(self, fault, drive):
        return super().mean_step(fault, 1.5 * np.asarray(drive))


@numba.njit(STEP, cache=True)
def _one_and_a_half(f, K, params):  # pragma: no cover - compiled
    for i in range(f.size):
        x = f[i]
        f[i] = x + 1.5 * K * max(x, 0.0) ** params[0]


class OwnStepAndEquation(OwnStep):
    """Brings a compiled mean_step for its own equation (no bindings: the filter's loop is
    called with it directly)."""

    compiled_equations = Equations(mean_step=_one_and_a_half)


class OwnDrive(ParisLaw):
    """Changes no equation: keeps every compiled equation."""

    def drive(self, load, duration):
        return 2.0 * super().drive(load, duration)


class OldKernel(CapacityFade):
    """A plugin of the last release: its own particle loop, declared in kernel_equations."""

    kernel_equations = {"particle_predict": ("mean_step",)}

    def particle_predict(self, particles, drives, n_ticks, noise, critical):
        return particle_predict_reference(self, particles, drives, n_ticks, noise, critical)


class Undeclared(CapacityFade):
    def particle_predict(self, particles, drives, n_ticks, noise, critical):
        raise AssertionError("an undeclared kernel must not run")


def test_which_compiled_equations_apply():
    both = {"mean_step", "linearize"}
    expect = {ParisLaw: both, OwnDrive: both, OwnStep: {"linearize"},
              OwnStepAndEquation: {"mean_step"}, ExponentialDegradation: {"mean_step"},
              CapacityFade: set(), Undeclared: set()}
    for cls, names in expect.items():
        model = _model(cls)
        assert {k for k in both if compiled_equation(model, k) is not None} == names, \
            cls.__name__


def test_the_protocols_say_what_a_component_offers():
    paris, fade = _model(ParisLaw), _model(CapacityFade)
    assert isinstance(paris, CompiledEquations) and not isinstance(fade, CompiledEquations)
    for proto in (CompiledEKF, CompiledLinearizeTick, CompiledParticles):  # the old members
        assert not isinstance(paris, proto) and not isinstance(fade, proto)
    assert isinstance(_model(OldKernel), CompiledParticles)
    sc = missionsim.load_scenario({"name": "p"})
    assert isinstance(ParticlePrognoser(paris, sc), SeededPrognoser)
    assert not isinstance(EKFPrognoser(paris, sc), SeededPrognoser)
    assert isinstance(CVaRCost(CostConfig()), PrognosisTerm)
    assert not isinstance(WeightedCost(CostConfig()), PrognosisTerm)

    class Rule:
        @staticmethod
        def check_config(config):
            return None

    assert isinstance(Rule, ChecksConfig) and not isinstance(ParisLaw, ChecksConfig)


def test_declares_answers_as_isinstance_once_per_class_and_every_time_for_other_factories():
    class Rule:
        @staticmethod
        def check_config(config):
            return None

    class Plain:
        pass

    for factory in (Rule, Plain, ParisLaw, Rule, Plain):  # asked twice: the kept answers
        for proto in (ChecksConfig, ChecksScenario):
            assert declares(factory, proto) is isinstance(factory, proto)

    def build(config):  # a function registered as a factory, given a rule later
        return None

    assert not declares(build, ChecksConfig)
    build.check_config = lambda config: None
    assert declares(build, ChecksConfig)

    class Unhashable:
        __hash__ = None

        def __call__(self, config):
            return None

        @staticmethod
        def check_config(config):
            return None

    assert declares(Unhashable(), ChecksConfig)  # an instance as factory, not kept


def test_a_subclass_with_its_own_step_runs_the_plain_particle_path():
    sc = missionsim.load_scenario({"name": "p", "prognosis": {"method": "particle",
                                                              "particles": 200}})
    drives = np.full((2, 30), 0.4)
    n_ticks = np.array([30, 12])
    preds = {}
    for cls in (OwnStep, OwnStepAndEquation):
        prog = ParticlePrognoser(_model(cls), sc)
        prog.seed(np.random.default_rng(4))
        assert prog.compiled == (cls is OwnStepAndEquation)
        preds[cls] = prog.predict(drives, n_ticks)
    # the subclass's own equation either way: the plain path and its compiled one agree
    np.testing.assert_allclose(preds[OwnStep].mean, preds[OwnStepAndEquation].mean, rtol=1e-12)
    np.testing.assert_array_equal(preds[OwnStep].rul_ticks, preds[OwnStepAndEquation].rul_ticks)


def test_a_model_s_own_filter_loop_still_runs_for_one_release_with_a_warning():
    sc = missionsim.load_scenario({"name": "p", "prognosis": {"method": "particle",
                                                              "particles": 50}})
    with pytest.warns(DeprecationWarning, match="OldKernel.particle_predict"):
        prog = ParticlePrognoser(_model(OldKernel), sc)
    assert prog.old_kernel and not prog.compiled
    prog.seed(np.random.default_rng(1))
    pred = prog.predict(np.full((2, 5), 0.5), np.array([5, 3]))
    assert pred.mean.shape == (2,)
    testing.check_fault_model(OldKernel)


def test_an_undeclared_kernel_never_runs_and_the_kit_refuses_it():
    model = _model(Undeclared)
    assert undeclared_kernels(model) == ["particle_predict"]
    sc = missionsim.load_scenario({"name": "p", "prognosis": {"method": "particle",
                                                              "particles": 50}})
    ParticlePrognoser(model, sc).predict(np.full((1, 5), 0.5), np.array([5]))
    with pytest.raises(AssertionError, match="not declared in kernel_equations"):
        testing.check_fault_model(Undeclared)
