"""Health models given as their equations: the two-state battery, the state filters, the state
path of a mission, and the contract kit's check of several-state models."""

from __future__ import annotations

import math

import numpy as np
import pytest

import missionsim
from missionsim import testing
from missionsim.errors import ConfigError
from missionsim.health import equations
from missionsim.health.ekf import EKFPrognoser, StateEKF, ekf_predict_reference, state_ekf_predict
from missionsim.health.exponential import ExponentialDegradation
from missionsim.health.paris import ParisLaw
from missionsim.health.particle import (
    ParticlePrognoser,
    StateParticles,
    particle_predict_reference,
    state_particle_predict,
)
from missionsim.health.rc_battery import RCBattery

HALF_DRAWN = {"initial_mean": 3800.0, "initial_var": 100.0}


def _battery(**keys):
    return RCBattery(testing.fault_config(RCBattery, **{**HALF_DRAWN, **keys}))


def test_the_kit_passes_the_battery_and_the_scalar_models_as_one_state_models():
    testing.check_health_model(RCBattery, HALF_DRAWN)
    testing.check_health_model(ParisLaw, {"initial_mean": 5.0, "initial_var": 0.5},
                               fails_within=None)
    testing.check_health_model(ExponentialDegradation,
                               {"initial_mean": 5.0, "initial_var": 0.5, "critical": 1e6},
                               fails_within=None)


class WrongOutputJacobian(RCBattery):
    def output_jacobian(self, x):
        return 1.01 * super().output_jacobian(x)


class DoubleNoise(RCBattery):
    def noisy_step(self, x, u, dt, rng):
        mean = self.next_state(x, u, dt)
        return self.apply_limits(mean + math.sqrt(2.0 * self.process_var)
                                 * rng.standard_normal(np.shape(mean)) * np.array([1.0, 0.0]))


class EventBeyondOne(RCBattery):
    def event_state(self, x):
        return 2.0 * super().event_state(x)


class RowsOnly(RCBattery):
    def output(self, x):
        x = np.asarray(x, dtype=float)
        return np.atleast_1d(self._voltage(x[..., 0], x[..., 1]).reshape(-1)[:1])


class NeverFails(RCBattery):
    def threshold_met(self, x):
        return np.zeros(np.shape(x)[:-1] + (1,), dtype=bool)


class OptimisticHealth(RCBattery):
    """A health indicator that has not reached critical when the battery is empty."""

    def health(self, x):
        return 0.5 * super().health(x)


@pytest.mark.parametrize("broken,message", [
    (WrongOutputJacobian, "output_jacobian != central differences"),
    (DoubleNoise, "variances .* must be process_cov"),
    (EventBeyondOne, r"event states must lie in \[0, 1\]"),
    (RowsOnly, "output of .* states must be"),
    (NeverFails, "no event threshold met"),
    (OptimisticHealth, "must be at least critical"),
])
def test_the_kit_catches_a_broken_several_state_model(broken, message):
    with pytest.raises(AssertionError, match=message):
        testing.check_health_model(broken, HALF_DRAWN)


def test_the_battery_is_the_exact_solution_of_its_circuit():
    m = _battery()
    x = np.array([1000.0, 0.02])
    i, dt = 3.0, 2.0
    q, vp = m.next_state(x, np.array([i]), dt)
    assert q == pytest.approx(1000.0 + 6.0, rel=1e-15)
    # dv_p/dt = (r1 i - v_p) / tau, solved over dt: r1 i + (v_p - r1 i) e^(-dt / tau)
    assert vp == pytest.approx(m.r1 * i + (0.02 - m.r1 * i) * math.exp(-dt / m.tau), rel=1e-13)
    # two ticks of dt are one tick of 2 dt under a constant current
    twice = m.next_state(m.next_state(x, np.array([i]), dt), np.array([i]), dt)
    np.testing.assert_allclose(twice, m.next_state(x, np.array([i]), 2 * dt), rtol=1e-13)
    Q = m.capacity
    expect_v = m.e0 - m.k * Q / (Q - q) + m.a * math.exp(-m.b * q / Q) - vp
    assert m.output(np.array([q, vp]))[0] == pytest.approx(expect_v, rel=1e-14)
    # the drive is the charge: (idle + amps_per_load L) dt, and a tick's current its mean
    assert m.drive(25.0, 2.0) == pytest.approx((m.idle_current + m.amps_per_load * 25.0) * 2.0)
    assert m.tick_inputs(np.array(7.0), 2.0)[0] == pytest.approx(3.5)


def test_the_state_filters_of_a_one_state_model_give_the_scalar_filters_numbers():
    """The state EKF (central differences) and the state particle prediction through the
    one-state equations of the Paris law equal the scalar filters clear of the floor."""
    model = ParisLaw(testing.fault_config(ParisLaw, critical=80.0))
    rng = np.random.default_rng(5)
    drives = rng.uniform(0.0, 0.3, size=(7, 25))
    n_ticks = np.array([25, 1, 9, 25, 17, 3, 22])
    ref = ekf_predict_reference(model, 20.0, 0.5, drives, n_ticks, 1.6448536269514722)
    got = state_ekf_predict(model, np.array([20.0]), np.array([[0.5]]), drives, n_ticks, 1.0,
                            1.6448536269514722)
    np.testing.assert_allclose(got.mean, ref.mean, rtol=1e-9)
    np.testing.assert_allclose(got.var, ref.var, rtol=1e-6)
    np.testing.assert_array_equal(got.rul_ticks, ref.rul_ticks)
    start = rng.normal(20.0, 1.0, 300)
    noise = 0.1 * rng.standard_normal((25, 300))
    f, first = particle_predict_reference(model, start, drives, n_ticks, noise, 80.0)
    h, first_s = state_particle_predict(model, start[:, None], drives, n_ticks, noise[:, :, None],
                                        1.0)
    np.testing.assert_allclose(h, f, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(first_s, first)


def test_the_filters_choose_the_state_path_for_a_several_state_model():
    sc = missionsim.load_scenario({"name": "b", "fault": {"model": "rc_battery", **HALF_DRAWN}})
    m = _battery()
    assert isinstance(EKFPrognoser(m, sc), StateEKF)
    assert isinstance(ParticlePrognoser(m, sc), StateParticles)
    assert not isinstance(EKFPrognoser(ParisLaw(sc.fault), sc), StateEKF)
    assert equations.has_states(m) and not equations.has_states(ParisLaw(sc.fault))


def test_the_state_ekf_update_is_the_kalman_update_of_the_linear_output():
    """Oracle: the Kalman gain and covariance of z = H x + v by hand (H the output Jacobian)."""
    sc = missionsim.load_scenario({"name": "b", "fault": {"model": "rc_battery", **HALF_DRAWN},
                                   "health": {"measurement_var": 1e-4}})
    m = _battery()
    ekf = StateEKF(m, sc)
    ekf.P = np.array([[400.0, 0.0], [0.0, 1e-4]])
    x, P = ekf.x.copy(), ekf.P.copy()
    H = m.output_jacobian(x)
    z = m.output(x) + 0.01
    ekf.update(z)
    S = H @ P @ H.T + 1e-4
    K = P @ H.T / S
    np.testing.assert_allclose(ekf.x, x + (K * 0.01).ravel(), rtol=1e-12)
    np.testing.assert_allclose(ekf.P, (np.eye(2) - K @ H) @ P, rtol=1e-9, atol=1e-15)


def _battery_scenario(**dotted):
    sc = missionsim.load_scenario("scenarios/paper/s4_weighted.toml")
    keys = {"fault.model": "rc_battery", "fault.initial_mean": 5500.0, "fault.initial_var": 100.0,
            "health.measurement_var": 1e-4, **dotted}
    return sc.replace(**keys)


def test_a_battery_mission_records_its_states_inputs_and_outputs_and_replays_exactly():
    """With no process noise, the true states of a mission are the model stepped by
    next_state under the recorded currents, from the recorded first state."""
    sc = _battery_scenario(**{"fault.process_var": 0.0, "fault.polarization_var": 0.0,
                              "fault.initial_var": 0.0})
    result = missionsim.run_mission(sc, seed=3)
    steps = result.steps
    for column in ("state.charge", "state.polarization", "input.i", "output.v"):
        assert column in steps.columns
    assert np.isnan(steps["measurement"]).all()
    m = RCBattery(sc.fault)
    x = steps[["state.charge", "state.polarization"]].to_numpy()
    u = steps[["input.i"]].to_numpy()
    for k in range(1, len(steps)):
        np.testing.assert_allclose(x[k], m.next_state(x[k - 1], u[k], sc.health.dt),
                                   rtol=1e-12, atol=1e-15)
    # the charge drawn is the sum of the currents times dt: the vehicle's drive
    assert x[-1, 0] - x[0, 0] == pytest.approx(float(u[1:, 0].sum() * sc.health.dt), rel=1e-12)
    np.testing.assert_allclose(steps["fault_true"], m.health(x), rtol=1e-12)
    assert result.summary["outcome"] in ("goal_reached", "end_of_life")


def test_a_nearly_empty_battery_fails_at_end_of_discharge_and_the_planner_knows_it():
    sc = _battery_scenario(**{"fault.initial_mean": 7400.0})
    result = missionsim.run_mission(sc, seed=1)
    assert result.summary["outcome"] == "end_of_life"
    last = result.steps.iloc[-1]
    assert last["output.v"] <= RCBattery(sc.fault).v_eod + 0.05  # at the threshold (+ noise)
    assert (result.plans["feasible"] < result.plans["candidates"]).any()


def test_the_particle_filter_runs_a_battery_mission_reproducibly():
    sc = _battery_scenario(**{"prognosis.method": "particle", "prognosis.particles": 100})
    a = missionsim.run_mission(sc, seed=2)
    b = missionsim.run_mission(sc, seed=2)
    assert a.summary["fault_eom_mean"] == b.summary["fault_eom_mean"]
    assert abs(a.summary["fault_eom_mean"] - a.summary["fault_eom_true"]) < 0.05


def test_the_paper_measurement_is_refused_for_a_model_measured_through_outputs():
    with pytest.raises(ConfigError, match="health.measurement"):
        missionsim.load_scenario({"name": "b", "fault": {"model": "rc_battery"},
                                  "health": {"measurement": "paper"}})
