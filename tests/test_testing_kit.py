"""missionsim.testing: the contract checks catch broken components, and the pytest plugin loads
in a plugin author's own test session."""

from __future__ import annotations

import importlib.metadata as md
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

import missionsim
from missionsim import testing
from missionsim.health import paris_kernels
from missionsim.health.base import censored_moments
from missionsim.health.ekf import EKFPrognoser
from missionsim.health.filter_kernels import LINEARIZE, STEP, Equations
from missionsim.health.paris import ParisLaw
from missionsim.health.particle import ParticlePrognoser
from missionsim.health.protocols import compiled_equation
from missionsim.planning.costs import WeightedCost
from missionsim.world.estimators import FixedGuess

ROOT = Path(__file__).resolve().parents[1]


# ---- fault models that break one rule each ------------------------------------------------------

class SqrtTime(ParisLaw):
    def drive(self, load, duration):
        return self.p1 * np.asarray(load) ** self.p3 * np.sqrt(np.asarray(duration, dtype=float))


class FallingProxy(ParisLaw):
    def proxy(self, load, duration):
        return np.asarray(duration, dtype=float) / np.asarray(load, dtype=float)


class TimeProxy(ParisLaw):
    def proxy(self, load, duration):
        return np.asarray(duration, dtype=float) + 0.0 * np.asarray(load, dtype=float)


class FlatJacobian(ParisLaw):
    def linearize(self, mean, var, drive):
        m, _ = super().linearize(mean, var, drive)
        return m, np.ones_like(m)


@numba.njit(STEP, cache=True)
def _faster_step(f, K, params):  # pragma: no cover - compiled
    for i in range(f.size):
        x = f[i]
        f[i] = x + 1.01 * K * math.sqrt(max(x, 0.0))


@numba.njit(LINEARIZE, cache=True)
def _off_linearize(m, v, K, params):  # pragma: no cover - compiled
    mean, jac = paris_kernels.linearize_equation(m, v, K, params)
    return mean * (1.0 + 1e-6), jac


class NoisyKernel(ParisLaw):
    """Its compiled mean_step is not its mean_step."""

    compiled_equations = Equations(mean_step=_faster_step,
                                   linearize=paris_kernels.linearize_equation)


class GrowsStandingStill(ParisLaw):
    def mean_step(self, fault, drive):
        return super().mean_step(fault, drive) + 0.01


class OffTick(ParisLaw):
    """Its compiled linearize is off its linearize by 1e-6."""

    compiled_equations = Equations(mean_step=paris_kernels.mean_step_equation,
                                   linearize=_off_linearize)


class TwiceTheGrowth(ParisLaw):
    """A consistent subclass: its own mean_step and linearize, no kernels of its own."""

    def mean_step(self, fault, drive):
        return super().mean_step(fault, 2.0 * np.asarray(drive))

    def linearize(self, mean, var, drive):
        return super().linearize(mean, var, 2.0 * np.asarray(drive))


def test_a_subclass_gets_the_generic_paths_for_the_methods_it_replaces():
    from missionsim.health.ekf import EKFPrognoser

    model = testing.check_fault_model(TwiceTheGrowth)
    for equation in ("mean_step", "linearize"):
        assert compiled_equation(model, equation) is None, equation
        assert compiled_equation(ParisLaw(testing.fault_config(ParisLaw)), equation), equation
    assert not ParticlePrognoser(model, missionsim.load_scenario({"name": "sub"})).compiled
    # a mission's scalar truth follows the subclass's mean_step: twice the Paris growth
    plain = ParisLaw(testing.fault_config(ParisLaw))
    a = model.truth_step(4.0, 1.0, np.random.default_rng(3))
    b = plain.truth_step(4.0, 2.0, np.random.default_rng(3))
    assert a == pytest.approx(b, rel=1e-12)
    # the EKF estimator predicts with the subclass's linearize
    sc = missionsim.load_scenario({"name": "sub"})
    prog = EKFPrognoser(model, sc)
    prog.predict_tick(1.0)
    m_init, v_init = censored_moments(sc.fault.initial_mean, sc.fault.initial_var, 0.0)
    m0, jac = model.linearize(np.array([m_init]), np.array([v_init]), np.array([1.0]))
    m1, _ = censored_moments(m0, jac * jac * v_init + sc.fault.process_var, 0.0)
    assert prog.mean == pytest.approx(float(m1[0]), rel=1e-12)


@pytest.mark.parametrize("broken,message", [
    (OffTick, "linearize_tick != linearize"),
    (SqrtTime, "drive must be additive over pieces"),
    (FallingProxy, "proxy must not decrease with the load"),
    (TimeProxy, "must rank plans like the noise-free end fault"),
    (FlatJacobian, "Jacobian must be d mean_step/df"),
    (NoisyKernel, "compiled particle_predict != reference"),
    (GrowsStandingStill, "with no drive the noise-free fault must not change"),
])
def test_check_fault_model_catches(broken, message):
    with pytest.raises(AssertionError, match=message):
        testing.check_fault_model(broken)


# ---- prognosers that break one rule each --------------------------------------------------------

class WrongRisk(EKFPrognoser):
    def __init__(self, fault_model, scenario):
        super().__init__(fault_model, scenario)
        self.z_alpha = 1.0  # an 84 % quantile reported as the 95 % one


class PlainEKF(EKFPrognoser):
    """The unguarded EKF: linearised at the mean, so f = 0 is a fixed point of the prediction
    (and it knows nothing of the floor: it starts at N(0, 0.01) as given)."""

    def __init__(self, fault_model, scenario):
        super().__init__(fault_model, scenario)
        self._set(float(fault_model.initial_mean), float(fault_model.initial_var))

    def predict(self, drives, n_ticks):
        from missionsim.health.ekf import gaussian_prediction

        m = self.model
        mean = np.full(drives.shape[0], self.mean)
        var = np.full(drives.shape[0], self.var)
        for t in range(drives.shape[1]):
            on = t < n_ticks
            pos = np.maximum(mean, 1e-12)
            jac = 1 + drives[:, t] * m.p2 * pos ** (m.p2 - 1)
            mean = np.where(on, mean + drives[:, t] * np.maximum(mean, 0) ** m.p2, mean)
            var = np.where(on, np.minimum(jac, 10.0) ** 2 * var + m.process_var, var)
        return gaussian_prediction(mean, var, np.full(mean.size, -1), self.z_alpha, m.critical)


class NeverCensors(EKFPrognoser):
    def predict(self, drives, n_ticks):
        pred = super().predict(drives, n_ticks)
        return type(pred)(mean=pred.mean, var=pred.var, fvar=pred.fvar,
                          rul_ticks=np.where(pred.rul_ticks < 0, 0, pred.rul_ticks))


class IgnoresMeasurements(EKFPrognoser):
    def update(self, measurement):
        pass


@pytest.mark.parametrize("broken,message", [
    (WrongRisk, r"FVaR95 .* vs Monte Carlo .* from N\(20.0"),
    (PlainEKF, r"FVaR95 .* vs Monte Carlo .* from N\(0.0"),
    (NeverCensors, "the RUL must be censored"),
    (IgnoresMeasurements, "must follow the truth"),
])
def test_check_prognoser_catches(broken, message):
    with pytest.raises(AssertionError, match=message):
        testing.check_prognoser(broken, n_mc=50_000)


# ---- cost functions and estimators --------------------------------------------------------------

class SquaredEdges(WeightedCost):
    def edge_weight(self, length, terrain, duration, damage, scales):
        return super().edge_weight(length, terrain, duration, damage, scales) ** 2


class PrefersWorse(WeightedCost):
    def score(self, time, terrain, prognosis):
        return -super().score(time, terrain, prognosis)


class Peeks(FixedGuess):
    def estimate(self, terrain, observed, obstacle):
        return min(float(terrain.mean()), 0.99)


def test_check_cost_function_and_estimator_catch():
    with pytest.raises(AssertionError, match="linear in the piece"):
        testing.check_cost_function(SquaredEdges)
    with pytest.raises(AssertionError, match="no worse in every term"):
        testing.check_cost_function(PrefersWorse)
    with pytest.raises(AssertionError, match="must not read the terrain of unobserved cells"):
        testing.check_terrain_estimator(Peeks)


# ---- the pytest plugin ---------------------------------------------------------------------------

def test_the_kit_is_a_pytest11_entry_point():
    try:
        eps = md.distribution("missionsim").entry_points
    except md.PackageNotFoundError:  # pragma: no cover
        pytest.skip("missionsim is not installed")
    assert {(ep.group, ep.name, ep.value) for ep in eps if ep.group == "pytest11"} == \
        {("pytest11", "missionsim", "missionsim.testing")}


def test_a_plugin_authors_session_gets_the_fixtures(tmp_path):
    """What a plugin author writes in their own repository, run by pytest in a fresh process."""
    (tmp_path / "test_mine.py").write_text(textwrap.dedent('''
        import numpy as np
        import missionsim
        from missionsim import testing
        from missionsim.hookspecs import hookimpl
        from missionsim.health.paris import ParisLaw


        class Mine(ParisLaw):
            name = "mine"


        class Plugin:
            @hookimpl
            def missionsim_register_fault_models(self, register):
                register("mine", Mine)


        def test_contract():
            testing.check_fault_model(Mine)


        def test_mission(missionsim_use, missionsim_small_scenario):
            missionsim_use(Plugin())
            sc = missionsim_small_scenario(**{"fault.model": "mine"})
            assert missionsim.run_mission(sc).summary["outcome"] == "goal_reached"
        '''))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # neither hypothesis', pytest-benchmark's nor xdist's plugin is what this tries (~3 s of CPU)
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-p", "no:hypothesispytest", "-p", "no:benchmark", "-p", "no:xdist",
                          str(tmp_path / "test_mine.py")], capture_output=True, text=True,
                         cwd=tmp_path, env=env, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "2 passed" in run.stdout
