"""The ProgPy plugin: its model is ProgPy's, its keys are checked, its estimators run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import missionsim
from missionsim import testing
from missionsim.errors import ConfigError
from missionsim.health import equations

progpy = pytest.importorskip("progpy")
mp = pytest.importorskip("missionsim_progpy")
from progpy.models import BatteryCircuit, ThrownObject  # noqa: E402

NOISE = {"tb": 0.01, "qb": 0.5, "qcp": 0.05, "qcs": 0.05}


@pytest.fixture
def use_plugin(missionsim_use):
    return missionsim_use(mp)


def model(**keys):
    return mp.ProgPyModel(testing.fault_config(None, **keys))


def states_around(m, rng, n=64):
    """States of a part-discharged battery: every leading axis broadcasts."""
    x0, _ = m.initialize()
    return x0 * [1.0, 0.4, 0.0, 0.0] + [0.0, 0.0, 3.0, 30.0] + rng.normal(size=(n, 4)) * [
        3.0, 800.0, 2.0, 20.0]


def progpy_next(pm, x, u, dt):
    out = pm.next_state(pm.StateContainer(x.T.copy()), pm.InputContainer(u.T.copy()), dt)
    return pm.apply_limits(out).matrix.T


def test_names_and_initial_state_are_progpys():
    m = model()
    pm = BatteryCircuit()
    assert (m.states, m.inputs, m.outputs, m.events) == (("tb", "qb", "qcp", "qcs"), ("i",),
                                                         ("t", "v"), ("EOD",))
    x0, cov = m.initialize()
    np.testing.assert_array_equal(x0, [pm.initialize()[s] for s in pm.states])
    np.testing.assert_array_equal(cov, np.zeros((4, 4)))
    assert model(initial_noise=2.0).initialize()[1][1, 1] == 4.0
    assert m.critical == 1.0 and m.event == "EOD"


@pytest.mark.parametrize("compiled", [True, False], ids=["numba", "progpy"])
def test_equations_equal_progpys_own(compiled):
    """The numba transcription and the ProgPy path both give ProgPy's numbers (1e-12)."""
    m = model(compiled=compiled)
    assert (m.kernels is not None) == compiled
    pm = BatteryCircuit()
    rng = np.random.default_rng(4)
    past = np.array([[300.0, 150.0, 5.0, 60.0], [295.0, 90.0, 2.0, 10.0]])  # past EOD
    x = np.concatenate([states_around(m, rng), past])
    u = rng.uniform(0.0, 8.0, size=(x.shape[0], 1))
    for dt in (0.1, 1.0):
        np.testing.assert_allclose(m.next_state(x, u, dt), progpy_next(pm, x, u, dt),
                                   rtol=1e-12, atol=1e-12)
    c = pm.StateContainer(x.T.copy())
    np.testing.assert_allclose(m.output(x), pm.output(c).matrix.T, rtol=1e-12)
    es = pm.event_state(c)["EOD"]
    assert (es < 0).any()  # some states past the event
    np.testing.assert_allclose(m.progpy_event_state(x)[:, 0], es, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m.event_state(x)[:, 0], np.clip(es, 0, 1), rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_array_equal(m.threshold_met(x)[:, 0], pm.threshold_met(c)["EOD"])
    np.testing.assert_allclose(m.health(x), 1.0 - np.clip(es, 0, 1), rtol=1e-12, atol=1e-12)


def test_the_contract_kit_checks_it():
    testing.check_health_model(mp.ProgPyModel, {"process_noise": NOISE,
                                                "measurement_noise": {"t": 0.1, "v": 0.01}},
                               samples=2000)


def test_leading_axes_broadcast_and_limits_hold():
    m = model()
    rng = np.random.default_rng(5)
    x = states_around(m, rng, 12).reshape(3, 4, 4)
    u = np.full((3, 1, 1), 2.5)
    out = m.next_state(x, u, 1.0)
    assert out.shape == (3, 4, 4)
    np.testing.assert_allclose(out[1, 2], m.next_state(x[1, 2], np.array([2.5]), 1.0))
    assert m.output(x).shape == (3, 4, 2) and m.health(x).shape == (3, 4)
    empty = m.next_state(np.array([292.0, 1.0, 0.0, 0.0]), np.array([50.0]), 1.0)
    assert empty[1] == 0.0  # ProgPy's state limit qb >= 0


def test_noisy_step_draws_progpys_normal_noise_from_the_given_generator():
    """x + dt N(0, sd), as ProgPy's 'normal' process noise, from the mission's generator."""
    m = model(process_noise=NOISE)
    x0, _ = m.initialize()
    x = np.repeat(x0[None] * [1, 0.5, 1, 1], 20000, axis=0)
    u = np.full((x.shape[0], 1), 2.0)
    dt = 2.0
    a = m.noisy_step(x, u, dt, np.random.default_rng(9))
    b = m.noisy_step(x, u, dt, np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)  # reproducible
    resid = a - m.next_state(x, u, dt)
    sd = dt * np.array(list(NOISE.values()))
    np.testing.assert_allclose(resid.std(axis=0), sd, rtol=0.03)
    np.testing.assert_allclose(np.diag(m.process_cov(dt)), sd ** 2)
    # ProgPy's own apply_process_noise: the same distribution
    pm = BatteryCircuit(process_noise=NOISE)
    np.random.seed(3)
    theirs = pm.apply_process_noise(pm.StateContainer(x.T.copy()), dt).matrix.T - x
    np.testing.assert_allclose(theirs.std(axis=0), sd, rtol=0.03)


def test_jacobians_of_the_equations():
    """The Jacobian of next_state (the model's, by hand; the kit checks it against central
    differences) has the entries of ProgPy's Euler step worked out by hand."""
    m = model()
    x = states_around(m, np.random.default_rng(6), 3)
    u = np.full((3, 1), 3.0)
    jac = equations.transition_jacobian(m, x, u, 1.0, m.state_scale)
    assert jac.shape == (3, 4, 4)
    pm = BatteryCircuit()
    p = pm.parameters
    # d qcp' / d qcp = 1 - dt (1 / Rp + 1 / Rcp) / Ccp  (icp = i + Vp / Rp - Vcp / Rcp,
    # Vp = Vb - Vcp - Vcs, Vcp = qcp / Ccp, Rcp a function of the state of charge only)
    soc = (p["CMax"] - p["qMax"] + x[:, 1]) / p["CMax"]
    rcp = p["Rcp0"] + p["Rcp1"] * np.exp(p["Rcp2"] * (1.0 - soc))
    np.testing.assert_allclose(jac[:, 2, 2], 1.0 - (1.0 / p["Rp"] + 1.0 / rcp) / p["Ccp"],
                               rtol=1e-6)
    np.testing.assert_allclose(jac[:, 0, 0], 1.0 - p["ha"] / p["Jt"], rtol=1e-6)
    # the health gradient by hand (state of charge or voltage, whichever is the event state)
    # against central differences of the health indicator
    numeric = equations.numeric_jacobian(lambda y: m.health(y)[..., None], x,
                                         m.state_scale)[..., 0, :]
    np.testing.assert_allclose(m.health_gradient(x), numeric, rtol=1e-5, atol=1e-9)
    low = np.array([[300.0, 1000.0, 5.0, 75.2]])  # v = 3.005 V: the voltage's gradient
    assert m.health_gradient(low)[0, 2] > 0
    np.testing.assert_allclose(m.health_gradient(low), equations.numeric_jacobian(
        lambda y: m.health(y)[..., None], low, m.state_scale)[..., 0, :], rtol=1e-5)


def test_any_progpy_model_through_progpys_own_path():
    """A model without a transcription (ThrownObject: 2 states, no input) is stepped by ProgPy."""
    with pytest.raises(mp.ModelProblem, match="exactly one input"):
        model(progpy_model="ThrownObject")
    m = model(progpy_model="progpy_user_model:Drained")
    assert m.kernels is None and m.states == ("q",)
    x = np.array([[10.0], [4.0]])
    np.testing.assert_allclose(m.next_state(x, np.array([[2.0]]), 0.5), [[9.0], [3.0]])
    np.testing.assert_allclose(m.health(x), [0.0, 0.6])
    assert ThrownObject  # the import is ProgPy's


def test_drive_is_the_charge_and_the_tick_input_its_mean_current():
    m = model(idle_current=0.4, amps_per_load=0.05)
    load = testing.paper_load(0.55, 0.4)
    assert m.drive(load, 2.0) == pytest.approx((0.4 + 0.05 * load) * 2.0)
    np.testing.assert_allclose(m.tick_inputs(np.array([3.0, 6.0]), 2.0), [[1.5], [3.0]])
    assert m.proxy(load, 2.0) == m.drive(load, 2.0)


# ---- the scenario keys ---------------------------------------------------------------------

def test_keys_are_read_and_recorded(use_plugin):
    sc = missionsim.load_scenario({"fault": {
        "model": "progpy", "progpy_model": "BatteryCircuit", "process_noise": NOISE,
        "parameters": {"qMax": 7800.0, "x0": {"tb": 292.1, "qb": 3000.0, "qcp": 0.0,
                                              "qcs": 0.0}}}})
    own = dict(sc.fault.params)
    assert own["parameters"]["x0"]["qb"] == 3000.0
    assert dict(own["process_noise"]) == NOISE
    hash(sc)  # the sections stay hashable
    d = sc.to_dict()["fault"]
    assert d["parameters"] == {"qMax": 7800.0, "x0": {"tb": 292.1, "qb": 3000.0, "qcp": 0.0,
                                                       "qcs": 0.0}}
    assert d["process_noise"] == NOISE and d["progpy_model"] == "BatteryCircuit"
    again = sc.replace(**{"fault.parameters.x0.qb": 2500.0})
    assert again.fault.params != sc.fault.params
    assert mp.ProgPyModel(again.fault).initialize()[0][1] == 2500.0


@pytest.mark.parametrize("fault, key, words", [
    ({"progpy_model": "NoSuchModel"}, "fault.progpy_model", "progpy.models has no model"),
    ({"progpy_model": "no_such_module:X"}, "fault.progpy_model", "cannot import module"),
    ({"progpy_model": "numpy:"}, "fault.progpy_model", "not of the form module:Class"),
    ({"progpy_model": "numpy:ndarray"}, "fault.progpy_model", "not a progpy.PrognosticsModel"),
    ({"parameters": {"qmax": 1.0}}, "fault.parameters.qmax", "not a parameter of BatteryCircuit"),
    ({"parameters": {"process_noise": 1.0}}, "fault.parameters.process_noise",
     "fault.process_noise"),
    ({"parameters": {"x0": {"qb": 10.0}}}, "fault.parameters.x0", "no finite value of state tb"),
    ({"parameters": 3}, "fault.parameters", "expected a table"),
    ({"parameters": {"process_noise_dist": "uniform"}}, "fault.parameters.process_noise_dist",
     "normal"),
    ({"process_noise": -1.0}, "fault.process_noise", "must be >= 0"),
    ({"process_noise": {"tb": -1.0}}, "fault.process_noise", "tb: must be >= 0"),
    ({"process_noise": {"soc": 1.0}}, "fault.process_noise", "'soc' is not a state"),
    ({"progpy_event": "EOL"}, "fault.progpy_event", "not an event of BatteryCircuit"),
    ({"measurement_noise": {"v": 0.01}}, "fault.measurement_noise", "t has none"),
])
def test_bad_input_is_one_line_naming_the_key(use_plugin, fault, key, words):
    with pytest.raises(ConfigError) as err:
        missionsim.load_scenario({"fault": {"model": "progpy", **fault}})
    text = str(err.value)
    assert key in text and words in text and "\n" not in text


def test_progpy_prognosers_need_the_progpy_model(use_plugin):
    with pytest.raises(ConfigError, match="prognosis.method.*needs fault.model"):
        missionsim.load_scenario({"prognosis": {"method": "progpy_ukf"}})


# ---- ProgPy's estimators -------------------------------------------------------------------

@pytest.mark.parametrize("prognoser", ["progpy_ukf", "progpy_pf"])
def test_progpys_estimators_track_the_truth(prognoser):
    cls = {"progpy_ukf": mp.ProgPyUKFPrognoser, "progpy_pf": mp.ProgPyPFPrognoser}[prognoser]
    cfg = testing.fault_config(None, process_noise=NOISE, measurement_noise={"t": 0.1,
                                                                             "v": 0.01})
    m = mp.ProgPyModel(cfg)
    sc = testing.scenario_for(cfg, None, **{"prognosis.particles": 40})
    est = cls(m, sc)
    est.seed(np.random.default_rng(2))
    rng = np.random.default_rng(1)
    x, _ = m.initialize()
    sd = np.sqrt(m.measurement_var)
    est.update(m.output(x) + sd * rng.standard_normal(2))
    for _ in range(25):
        x = m.noisy_step(x, m.tick_inputs(4.0, 1.0), 1.0, rng)
        est.predict_tick(4.0)
        est.update(m.output(x) + sd * rng.standard_normal(2))
    assert est.mean == pytest.approx(float(m.health(x)), abs=0.01)
    pred = est.predict(np.array([[4.0] * 10, [8.0] * 10]), np.array([10, 10]))
    # near full charge the event state is the state of charge: the health grows by the
    # charge drawn over the capacity CMax
    grow = pred.mean - est.mean
    np.testing.assert_allclose(grow, np.array([40.0, 80.0]) / 7777.0, rtol=0.1)
    assert pred.samples.shape == (2, 40) and (pred.rul_ticks == -1).all()


# ---- a rover mission -----------------------------------------------------------------------

ROVER = Path(__file__).resolve().parents[3] / "scenarios" / "rover" / "rover.toml"


def test_a_noise_free_rover_mission_is_progpys_own_model_stepped(use_plugin):
    """With fault.process_noise = 0 the true states of a rover mission are ProgPy's model,
    built from the recorded progpy_model and parameters, from its initialize(), stepped with
    next_state under the recorded input.i at health.dt (1e-9 relative)."""
    sc = missionsim.load_scenario(ROVER).replace(**{"fault.process_noise": 0.0,
                                                    "fault.parameters.x0.qb": 450.0})
    result = missionsim.run_mission(sc)
    config = result.summary["config"]
    fault = config["fault"]
    assert fault["progpy_model"] == "BatteryCircuit" and fault["process_noise"] == 0.0
    assert fault["parameters"]["x0"]["qb"] == 450.0 and fault["idle_current"] == 0.5
    steps = result.steps
    pm = getattr(progpy.models, fault["progpy_model"])(**fault["parameters"])
    x = pm.initialize()
    dt = config["health"]["dt"]
    names = [f"state.{s}" for s in pm.states]
    np.testing.assert_allclose(steps[names].iloc[0], [x[s] for s in pm.states], rtol=1e-12)
    for k in range(1, len(steps)):
        x = pm.next_state(x, pm.InputContainer({"i": steps["input.i"].iloc[k]}), dt)
        np.testing.assert_allclose(steps[names].iloc[k], [x[s] for s in pm.states], rtol=1e-9,
                                   err_msg=f"tick {k}")
    assert len(steps) > 20
