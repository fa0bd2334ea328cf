"""Hook ``missionsim_register_prognosers``: the EKF, the particle prognoser, the adaptive one
(tests/test_adaptive.py holds its own), a third-party one.

Oracles: brute-force Monte Carlo of the truth model (via :mod:`missionsim.testing`), the numpy
reference of the compiled particle kernels, filterpy's systematic resampling, numpy's quantile,
the conjugate Gaussian posterior of one measurement.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.monte_carlo import resampling

import missionsim
from missionsim import plugins, testing
from missionsim.health import filter_kernels
from missionsim.health.adaptive import AdaptivePrognoser
from missionsim.health.base import Prediction
from missionsim.health.battery import CapacityFade
from missionsim.health.ekf import EKFPrognoser
from missionsim.health.exponential import ExponentialDegradation
from missionsim.health.paris import ParisLaw
from missionsim.health.particle import (
    ParticlePrognoser,
    particle_predict_reference,
    particle_statistics,
    systematic_resample,
)
from missionsim.hookspecs import hookimpl

MODELS = {"paris": ParisLaw, "exponential": ExponentialDegradation, "battery": CapacityFade}
#: a state well clear of zero along the reference profile (the fade grows slowly from 20 %)
CLEAR = {"battery": (2.0, 0.01)}


def test_builtins_register_through_the_hook():
    pm = plugins.get_plugin_manager(load_entry_points=False)
    names = []
    for impl in pm.hook.missionsim_register_prognosers.get_hookimpls():
        impl.function(register=lambda name, factory: names.append(name))
    assert sorted(names) == ["adaptive", "ekf", "particle"]


@pytest.mark.parametrize("model", sorted(MODELS))
@pytest.mark.parametrize("prognoser", [EKFPrognoser, ParticlePrognoser], ids=["ekf", "particle"])
def test_every_builtin_keeps_the_prognoser_contract(prognoser, model):
    testing.check_prognoser(prognoser, MODELS[model], clear=CLEAR.get(model, (20.0, 0.1)))


@pytest.mark.parametrize("keys", [{}, {"p2": 0.3}], ids=["paper", "p2=0.3"])
def test_the_adaptive_prognoser_keeps_the_contract_with_p1_known(keys):
    """The kit's Monte Carlo knows p1, so the adaptive prognoser is checked with p1 known (its
    prior sd 0); it learns the Paris law's p1 and refuses other fault models."""
    testing.check_prognoser(AdaptivePrognoser, ParisLaw, keys,
                            prognosis={"p1_log_sd": 0.0, "p1_walk_var": 0.0})


# ---- the particle kernels ----------------------------------------------------------------------

@pytest.mark.parametrize("model,keys", [("paris", {}), ("paris", {"p2": 0.3}),
                                        ("exponential", {"offset": 0.5})])
def test_compiled_particle_kernel_equals_the_numpy_reference(model, keys):
    factory = MODELS[model]
    m = factory(testing.fault_config(factory, **keys))
    rng = np.random.default_rng(7)
    drives = rng.uniform(0.0, 2.0, (9, 50))
    n_ticks = np.array([50, 1, 2, 49, 13, 50, 30, 7, 25])
    start = rng.normal(0.5, 1.0, 400)
    noise = 0.1 * rng.standard_normal((50, 400))
    f, first = filter_kernels.run_particle_predict(
        m.compiled_equations, m.equation_parameters(), start, drives, n_ticks.astype(np.int64),
        noise, 20.0, float(m.floor))
    f_ref, first_ref = particle_predict_reference(m, start, drives, n_ticks, noise, 20.0)
    np.testing.assert_allclose(f, f_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(first, first_ref)
    assert (first > 0).any() and (first < 0).any()


def test_reference_is_the_plain_recursion_plan_by_plan():
    """The batched reference equals a per-particle Python loop of max(0, f + K max(f, 0)^p2 + w)."""
    m = ParisLaw(testing.fault_config(ParisLaw))
    rng = np.random.default_rng(3)
    drives = rng.uniform(0.0, 1.0, (3, 12))
    n_ticks = np.array([12, 4, 9])
    start = rng.normal(1.0, 1.0, 20)
    noise = rng.normal(0.0, 0.1, (12, 20))
    f, first = particle_predict_reference(m, start, drives, n_ticks, noise, 3.0)
    for k in range(3):
        for i in range(20):
            x, hit = start[i], -1
            for t in range(n_ticks[k]):
                x = max(x + drives[k, t] * max(x, 0.0) ** 0.5 + noise[t, i], 0.0)
                if hit < 0 and x >= 3.0:
                    hit = t + 1
            assert f[k, i] == pytest.approx(x, rel=1e-12, abs=1e-12)
            assert first[k, i] == hit


def test_statistics_are_the_empirical_quantile_tail_mean_and_censored_rul():
    rng = np.random.default_rng(5)
    f_end = rng.gamma(3.0, 10.0, (4, 1000))
    first = rng.integers(1, 60, (4, 1000))
    first[rng.random((4, 1000)) < np.array([[0.0], [0.3], [0.96], [1.0]])] = -1
    pred = particle_statistics(f_end, first, 0.95, 50.0)
    np.testing.assert_allclose(pred.fvar, np.quantile(f_end, 0.95, axis=1, method="inverted_cdf"))
    top = np.sort(f_end, axis=1)[:, 950:]  # the worst 5 %
    np.testing.assert_allclose(pred.cvar, top.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(pred.mean, f_end.mean(axis=1))
    np.testing.assert_allclose(pred.var, f_end.var(axis=1))
    np.testing.assert_allclose(pred.exceed, (f_end >= 50.0).mean(axis=1))
    np.testing.assert_allclose(pred.censored_fraction, (first < 0).mean(axis=1))
    # censored particles are kept, not dropped: the RUL is the tick by which 5 % have failed,
    # counting the censored ones as not failed
    for k in range(4):
        passage = np.sort(np.where(first[k] < 0, 10**9, first[k]))
        expect = passage[50] if passage[50] < 10**9 else -1
        assert pred.rul_ticks[k] == expect
    assert pred.rul_ticks[2] == -1 and pred.rul_ticks[3] == -1  # more than 95 % censored
    assert pred.rul_samples is first


def test_rul_is_where_the_particle_quantile_reaches_critical():
    """Oracle: the 0.95-quantile of the particles after every tick, from a plain loop."""
    model = ParisLaw(testing.fault_config(ParisLaw, critical=60.0))
    rng = np.random.default_rng(2)
    start = rng.normal(5.0, 0.3, 1000)
    drives = np.full(40, testing._drives(model, [testing.paper_load(0.55, 0.25)])[0])
    noise = 0.1 * rng.standard_normal((40, 1000))
    f, first = particle_predict_reference(model, start, drives[None, :], np.array([40]), noise,
                                          60.0)
    pred = particle_statistics(f, first, 0.95, 60.0)
    x = start.copy()
    expect = -1
    for t in range(40):
        x = np.maximum(x + drives[t] * np.sqrt(np.maximum(x, 0)) + noise[t], 0.0)
        if np.quantile(x, 0.95, method="inverted_cdf") >= 60.0:
            expect = t + 1
            break
    assert expect > 0 and pred.rul_ticks[0] == expect


# ---- the particle filter -----------------------------------------------------------------------

def test_systematic_resample_equals_filterpys(monkeypatch):
    rng = np.random.default_rng(0)
    for n in (5, 100, 1000):
        w = rng.gamma(0.3, 1.0, n)
        w /= w.sum()
        u = float(rng.random())
        monkeypatch.setattr(resampling, "random", lambda u=u: u)

        class Fixed:
            def random(self, u=u):
                return u

        np.testing.assert_array_equal(systematic_resample(w, Fixed()),
                                      resampling.systematic_resample(w))


def particle(n=1000, mean0=0.0, var0=0.01, **prognosis):
    cfg = testing.fault_config(ParisLaw, initial_mean=mean0, initial_var=var0)
    sc = testing.scenario_for(cfg, ParticlePrognoser,
                              **{"prognosis.particles": n,
                                 **{f"prognosis.{k}": v for k, v in prognosis.items()}})
    prog = ParticlePrognoser(ParisLaw(cfg), sc)
    prog.seed(np.random.default_rng(1))
    return prog


def test_one_update_gives_the_conjugate_gaussian_posterior():
    """Prior N(1, 0.01) (clear of the floor), z = f + N(0, 0.01), z = 1.15: the posterior is
    N(1.075, 0.005)."""
    prog = particle(n=40_000, mean0=1.0)
    prog.update(1.15)
    assert prog.mean == pytest.approx(1.075, abs=4 * math.sqrt(0.005 / 40_000) * 2)
    assert prog.var == pytest.approx(0.005, rel=0.05)


def test_one_update_at_the_floor_gives_the_posterior_by_quadrature():
    """Prior max(0, N(0, 0.01)): half its mass sits on 0.  With z = 0.15 the posterior's mean
    and variance are those of p(f | z) ∝ N(z; f, 0.01) p(f), integrated numerically."""
    from scipy import integrate, stats

    prog = particle(n=40_000)
    assert np.all(prog.particles >= 0.0) and np.mean(prog.particles == 0.0) == pytest.approx(
        0.5, abs=0.02)
    prog.update(0.15)
    like = stats.norm(0.15, 0.1).pdf
    prior = stats.norm(0.0, 0.1).pdf
    atom = 0.5 * like(0.0)  # the mass at f = 0
    mass = atom + integrate.quad(lambda f: like(f) * prior(f), 0.0, np.inf)[0]
    m1 = integrate.quad(lambda f: f * like(f) * prior(f), 0.0, np.inf)[0] / mass
    m2 = integrate.quad(lambda f: f * f * like(f) * prior(f), 0.0, np.inf)[0] / mass
    assert prog.mean == pytest.approx(m1, abs=4 * math.sqrt((m2 - m1 * m1) / 40_000) * 2)
    assert prog.var == pytest.approx(m2 - m1 * m1, rel=0.05)


def test_resampling_follows_the_effective_sample_size():
    prog = particle(n=2000, resample_threshold=0.5)
    prog.update(0.0)  # the prior is close to the likelihood: ESS stays high
    assert prog.resamples == 0 and not np.allclose(prog.weights, prog.weights[0])
    prog.update(0.6)  # a surprising measurement: ESS collapses, the filter resamples
    assert prog.resamples == 1 and np.allclose(prog.weights, 1 / 2000)


def test_a_mission_with_particles_is_reproducible(missionsim_small_scenario):
    sc = missionsim_small_scenario(**{"prognosis.method": "particle", "prognosis.particles": 200,
                                      "cost.w_time": 0.4, "cost.w_prognosis": 0.6})
    a = missionsim.run_mission(sc, seed=5)
    b = missionsim.run_mission(sc, seed=5)
    c = missionsim.run_mission(sc, seed=6)
    assert a.summary["outcome"] == "goal_reached"
    np.testing.assert_array_equal(a.steps.fault_mean, b.steps.fault_mean)
    assert not np.array_equal(a.steps.fault_mean, c.steps.fault_mean)
    frac = a.plans.plan_rul_censored_fraction
    assert ((frac >= 0) & (frac <= 1)).all()
    assert (a.plans.plan_rul_censored == (a.plans.plan_rul == a.plans.plan_time)).all()


# ---- a third-party prognoser -------------------------------------------------------------------

class Oracle:
    """Says every plan ends at the same fault; records what the planner asks."""

    name = "oracle"
    calls: list = []

    def __init__(self, fault_model, scenario):
        self.mean, self.var = 0.0, 0.01

    def predict_tick(self, drive):
        pass

    def update(self, measurement):
        pass

    def predict(self, drives, n_ticks):
        Oracle.calls.append((drives.shape, n_ticks.copy()))
        n = drives.shape[0]
        return Prediction(mean=np.zeros(n), var=np.ones(n), fvar=drives.sum(axis=1),
                          rul_ticks=np.full(n, -1))


class OraclePlugin:
    @hookimpl
    def missionsim_register_prognosers(self, register):
        register("oracle", Oracle)


def test_third_party_prognoser_is_chosen_by_name(missionsim_use, missionsim_small_scenario):
    missionsim_use(OraclePlugin())
    Oracle.calls.clear()
    sc = missionsim_small_scenario(**{"prognosis.method": "oracle"})
    result = missionsim.run_mission(sc)
    assert len(Oracle.calls) == result.summary["replans"]
    shape, n_ticks = Oracle.calls[0]
    assert shape[0] == result.plans.candidates.iloc[0] and shape[1] == n_ticks.max()
    # without the optional extras the censored fraction is unknown, not invented
    assert result.plans.plan_rul_censored_fraction.isna().all()
