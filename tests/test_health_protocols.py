"""The optional members of the components are declared protocols, and a filter runs a model's
compiled kernel only for the equations it was written for."""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim import testing
from missionsim.config import CostConfig
from missionsim.health.battery import CapacityFade
from missionsim.health.ekf import EKFPrognoser
from missionsim.health.exponential import ExponentialDegradation
from missionsim.health.paris import ParisLaw
from missionsim.health.particle import ParticlePrognoser
from missionsim.health.protocols import (
    KERNELS,
    ChecksConfig,
    CompiledEKF,
    CompiledLinearizeTick,
    CompiledParticles,
    PrognosisTerm,
    SeededPrognoser,
    undeclared_kernels,
    uses_kernel,
)
from missionsim.planning.costs import WeightedCost
from missionsim.planning.risk import CVaRCost


def _model(cls):
    return cls(testing.fault_config(cls))


class OwnStep(ParisLaw):
    """Replaces mean_step only: the particle kernel no longer computes its equation."""

    def mean_step(self, fault, drive):
        return super().mean_step(fault, 1.5 * np.asarray(drive))


class OwnStepAndKernel(OwnStep):
    """Brings a particle kernel for its own mean_step (here: the plain path, relabelled)."""

    def particle_predict(self, particles, drives, n_ticks, noise, critical):
        return ParisLaw.particle_predict(self, particles, 1.5 * np.asarray(drives), n_ticks,
                                         noise, critical)


class OwnDrive(ParisLaw):
    """Changes no equation a kernel computes: keeps every kernel."""

    def drive(self, load, duration):
        return 2.0 * super().drive(load, duration)


class Undeclared(CapacityFade):
    def particle_predict(self, particles, drives, n_ticks, noise, critical):
        raise AssertionError("an undeclared kernel must not run")


def test_which_kernels_apply():
    expect = {ParisLaw: set(KERNELS), OwnDrive: set(KERNELS),
              OwnStep: {"linearize_tick", "ekf_predict"},
              OwnStepAndKernel: set(KERNELS), ExponentialDegradation: {"particle_predict"},
              CapacityFade: set(), Undeclared: set()}
    for cls, kernels in expect.items():
        model = _model(cls)
        assert {k for k in KERNELS if uses_kernel(model, k)} == kernels, cls.__name__


def test_the_protocols_say_what_a_component_offers():
    paris, fade = _model(ParisLaw), _model(CapacityFade)
    for proto in (CompiledEKF, CompiledLinearizeTick, CompiledParticles):
        assert isinstance(paris, proto) and not isinstance(fade, proto)
    assert isinstance(_model(ExponentialDegradation), CompiledParticles)
    assert not isinstance(_model(ExponentialDegradation), CompiledEKF)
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


def test_a_subclass_with_its_own_step_runs_the_plain_particle_path():
    sc = missionsim.load_scenario({"name": "p", "prognosis": {"method": "particle",
                                                              "particles": 200}})
    drives = np.full((2, 30), 0.4)
    n_ticks = np.array([30, 12])
    preds = {}
    for cls in (OwnStep, OwnStepAndKernel):
        prog = ParticlePrognoser(_model(cls), sc)
        prog.seed(np.random.default_rng(4))
        assert prog.compiled == (cls is OwnStepAndKernel)
        preds[cls] = prog.predict(drives, n_ticks)
    # the subclass's own equation either way: the plain path and its own kernel agree
    np.testing.assert_allclose(preds[OwnStep].mean, preds[OwnStepAndKernel].mean, rtol=1e-12)
    np.testing.assert_array_equal(preds[OwnStep].rul_ticks, preds[OwnStepAndKernel].rul_ticks)


def test_an_undeclared_kernel_never_runs_and_the_kit_refuses_it():
    model = _model(Undeclared)
    assert undeclared_kernels(model) == ["particle_predict"]
    sc = missionsim.load_scenario({"name": "p", "prognosis": {"method": "particle",
                                                              "particles": 50}})
    ParticlePrognoser(model, sc).predict(np.full((1, 5), 0.5), np.array([5]))
    with pytest.raises(AssertionError, match="not declared in kernel_equations"):
        testing.check_fault_model(Undeclared)
