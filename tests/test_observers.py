"""Observers: chosen per scenario (``[observers] use``), carried into campaign workers when
registered at run time (or refused in one line), and per-tick columns in the steps."""

from __future__ import annotations

import math
import threading
import types

import numpy as np
import pandas as pd
import pytest
from campaign_kit import write_campaign

import missionsim
from missionsim import plugins
from missionsim.errors import ConfigError, MissionsimError, PluginError
from missionsim.hookspecs import hookimpl
from missionsim.kernel.records import STEP_COLUMNS
from missionsim.mission_files import write_mission


class Margin:
    """Per tick: how far the estimate is from the truth (None at t = 0); per mission: its
    largest absolute value."""

    tick_columns = {"est_error": "fault_mean - fault_true", "twice_speed": "2 x speed"}

    @hookimpl
    def missionsim_tick(self, mission, tick):
        err = tick.fault_mean - tick.fault_true
        mission.store["worst"] = max(mission.store.get("worst", 0.0), abs(err))
        if tick.number == 0:
            return {"twice_speed": 2 * tick.speed}  # est_error left out: NaN
        return {"est_error": err, "twice_speed": np.float64(2 * tick.speed)}

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {"worst_error": mission.store["worst"]}


class Counter:
    @hookimpl
    def missionsim_replanned(self, mission, plan):
        mission.store["n"] = mission.store.get("n", 0) + 1

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {"replans_counted": mission.store.get("n", 0)}


@pytest.fixture
def registered():
    """``registered(obj, name)``: plugins.register for this test; the registry is reset after."""
    plugins.reset()
    try:
        yield plugins.register
    finally:
        plugins.reset()


# ---- per-tick columns -------------------------------------------------------------------------

def test_tick_columns_land_in_the_steps_and_steps_parquet(registered, missionsim_small_scenario,
                                                          tmp_path):
    registered(Margin(), "margin")
    result = missionsim.run_mission(missionsim_small_scenario(**{"cost.w_prognosis": 0.5,
                                                                 "cost.w_time": 0.5}))
    steps = result.steps
    assert list(steps.columns) == [*STEP_COLUMNS, "est_error", "twice_speed"]
    assert math.isnan(steps.est_error.iloc[0])  # not returned at t = 0
    np.testing.assert_array_equal(steps.est_error.iloc[1:],
                                  (steps.fault_mean - steps.fault_true).iloc[1:])
    np.testing.assert_array_equal(steps.twice_speed, 2 * steps.speed)
    assert result.summary["worst_error"] == pytest.approx(
        np.abs(steps.fault_mean - steps.fault_true).max())
    written = pd.read_parquet(write_mission(result, tmp_path / "m") / "steps.parquet")
    pd.testing.assert_frame_equal(written, steps)
    assert missionsim.load(tmp_path / "m").steps.est_error.iloc[1:].equals(
        steps.est_error.iloc[1:])


def test_tick_columns_do_not_change_the_mission(registered, missionsim_small_scenario):
    sc = missionsim_small_scenario(**{"cost.w_prognosis": 0.5, "cost.w_time": 0.5})
    plain = missionsim.run_mission(sc)
    registered(Margin(), "margin")
    watched = missionsim.run_mission(sc)
    assert watched.steps[STEP_COLUMNS].equals(plain.steps) and watched.plans.equals(plain.plans)


class Returns:
    def __init__(self, value, columns=None):
        self.value = value
        if columns is not None:
            self.tick_columns = columns

    @hookimpl
    def missionsim_tick(self, mission, tick):
        return self.value


@pytest.mark.parametrize("plugin,message", [
    (Returns({"a": 1.0}), "declares no tick_columns"),
    (Returns({"b": 1.0}, ["a"]), "'b', which is not one of its tick_columns"),
    (Returns({"a": "high"}, ["a"]), "tick column 'a' must be a number or None, got str"),
    (Returns([1.0], ["a"]), "must return a dict of its tick columns or None, got list"),
    (Returns(None, ["speed"]), "tick column 'speed' clashes with a built-in column"),
    (Returns(None, ["run"]), "tick column 'run' clashes with a built-in column"),
    (Returns(None, "a"), "tick_columns must be a list of column names"),
])
def test_bad_tick_columns_are_plugin_errors(registered, missionsim_small_scenario, plugin,
                                            message):
    registered(plugin, "bad")
    with pytest.raises(PluginError, match=f"plugin bad: .*{message}"):
        missionsim.run_mission(missionsim_small_scenario())


def test_two_observers_may_not_claim_one_tick_column(registered, missionsim_small_scenario):
    registered(Returns(None, ["a"]), "first")
    registered(Returns(None, ["a"]), "second")
    with pytest.raises(PluginError, match="tick column 'a' clashes with the tick column of "
                                          "plugin"):
        missionsim.run_mission(missionsim_small_scenario())


# ---- chosen per scenario -----------------------------------------------------------------------

def test_a_scenario_chooses_its_observers(registered, missionsim_small_scenario):
    registered(Margin(), "margin")
    registered(Counter(), "counter")
    every = missionsim.run_mission(missionsim_small_scenario()).summary
    assert {"worst_error", "replans_counted"} <= set(every)
    assert every["replans_counted"] == every["replans"]
    only = missionsim.run_mission(missionsim_small_scenario(**{"observers.use": ["counter"]}))
    assert "replans_counted" in only.summary and "worst_error" not in only.summary
    assert list(only.steps.columns) == STEP_COLUMNS  # margin's tick columns are not there
    assert only.summary["config"]["observers"] == {"use": ["counter"]}
    none = missionsim.run_mission(missionsim_small_scenario(**{"observers.use": []}))
    assert not {"worst_error", "replans_counted"} & set(none.summary)
    # the default chooses none in particular: the resolved scenario leaves the section out
    assert "observers" not in every["config"]


def test_an_unknown_observer_is_a_config_error_naming_the_known(registered,
                                                                missionsim_small_scenario):
    registered(Counter(), "counter")
    with pytest.raises(ConfigError, match=r"observers.use: item 2: no observer plugin is named "
                                          r"'countr' \(the observers: counter;"):
        missionsim_small_scenario(**{"observers.use": ["counter", "countr"]})
    with pytest.raises(ConfigError, match="observers.use: must not repeat a value"):
        missionsim_small_scenario(**{"observers.use": ["counter", "counter"]})


def test_observers_use_in_a_file_and_on_the_command_line(tmp_path, monkeypatch, capsys):
    from missionsim.cli import main

    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_observer_plugin")
    plugins.reset()
    try:
        path = tmp_path / "s.toml"
        path.write_text('[map]\nwidth = 10\nheight = 8\n[vehicle]\nstart = [1, 1]\n'
                        'goal = [9, 7]\n[observers]\nuse = ["missionsim_observer_plugin"]\n')
        assert main(["run", str(path), "--out", str(tmp_path / "a")]) == 0
        out = capsys.readouterr().out
        assert "top_speed" in out and "replans_seen" in out  # in the terminal summary too
        assert main(["run", str(path), "--out", str(tmp_path / "b"), "--set",
                     "observers.use=[]"]) == 0
        assert "top_speed" not in capsys.readouterr().out
        path.write_text('[observers]\nuse = ["nobody"]\n')
        assert main(["run", str(path)]) == 2
        err = capsys.readouterr().err
        assert f"{path}: observers.use: item 1: no observer plugin is named 'nobody'" in err
    finally:
        plugins.reset()


# ---- carried into campaign workers ----------------------------------------------------------

#: an observer class as a notebook defines it: in a module no worker can import
NOTEBOOK_CELL = '''
from missionsim.hookspecs import hookimpl

class TopSpeed:
    tick_columns = ["speed_cm"]

    @hookimpl
    def missionsim_tick(self, mission, tick):
        mission.store["top"] = max(mission.store.get("top", 0.0), tick.speed)
        return {"speed_cm": 100 * tick.speed}

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {"top_speed": mission.store["top"]}
'''


def notebook_observer():
    cell = types.ModuleType("notebook_cell_1")  # never in sys.modules: pickled by value
    exec(compile(NOTEBOOK_CELL, "<cell>", "exec"), cell.__dict__)
    return cell.TopSpeed()


@pytest.mark.parametrize("workers,executor", [(2, "process"), (1, "process"), (2, "dask")])
def test_a_registered_observer_reaches_the_workers(registered, tmp_path, workers, executor):
    if executor == "dask":
        pytest.importorskip("distributed")
    registered(notebook_observer(), "top")
    path = write_campaign(tmp_path / "camp", '[[case]]\nname = "time"\n"cost.w_time" = 1.0\n'
                          '[[case]]\nname = "unwatched"\n"observers.use" = []\n',
                          replications=2, maps=2)
    runs = missionsim.run_campaign(path, workers=workers, out=tmp_path / "out",
                                   progress="quiet", steps=True, executor=executor)
    assert (runs.status == "ok").all() and len(runs) == 4
    time = runs[runs.case == "time"]
    assert (time.top_speed == 0.4).all()  # time-optimal: the top speed throughout
    assert runs[runs.case == "unwatched"].top_speed.isna().all()
    steps = pd.read_parquet(tmp_path / "out" / "steps", filters=[("case", "==", "time")])
    assert "speed_cm" in steps.columns and len(steps) > 0
    np.testing.assert_allclose(steps.speed_cm, 100 * steps.speed, rtol=1e-12)


class Locked:
    def __init__(self):
        self.lock = threading.Lock()

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {"x": 1}


def test_an_observer_that_cannot_be_pickled_is_refused_in_one_line(registered, tmp_path):
    registered(Locked(), "locked")
    path = write_campaign(tmp_path / "camp", "", replications=1, maps=None)
    with pytest.raises(MissionsimError) as err:
        missionsim.run_campaign(path, workers=2, out=tmp_path / "out", progress="quiet")
    text = str(err.value)
    assert text.startswith("plugin locked: registered in this process, it cannot be carried "
                           "to the campaign's workers: pickling it failed (TypeError: ")
    assert "\n" not in text
    assert not (tmp_path / "out").exists()  # refused before the folder was touched


def test_a_module_that_cannot_be_imported_by_name_is_refused(registered, tmp_path):
    module = types.ModuleType("made_in_memory")
    exec("from missionsim.hookspecs import hookimpl\n@hookimpl\n"
         "def missionsim_mission_finished(mission, summary):\n    return {'y': 2}\n",
         module.__dict__)
    registered(module)
    path = write_campaign(tmp_path / "camp", "", replications=1, maps=None)
    with pytest.raises(MissionsimError, match="plugin made_in_memory: the module "
                                              "'made_in_memory', registered in this process, "
                                              "cannot be imported by its name"):
        missionsim.run_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")


def test_a_carried_plugin_that_breaks_in_the_worker_stops_the_campaign(registered, tmp_path):
    """Pickled here, it fails to unpickle there: one error, not a failed row per run."""
    registered(BreaksOnUnpickling(), "fragile")
    path = write_campaign(tmp_path / "camp", "", replications=2, maps=None)
    with pytest.raises(MissionsimError, match="a campaign worker could not start: plugin "
                                              "fragile, registered in the campaign's process, "
                                              "cannot be loaded in a worker: RuntimeError: "
                                              "not here"):
        missionsim.run_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")


def _refuse():
    raise RuntimeError("not here")


class BreaksOnUnpickling:
    def __reduce__(self):
        return (_refuse, ())

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {"z": 3}


def test_register_names_and_refuses_a_second_plugin_of_one_name(registered):
    assert registered(Counter()) == "Counter"
    with pytest.raises(PluginError, match="plugin 'Counter' is registered already"):
        registered(Counter())
    plugins.unregister("Counter")
    assert "Counter" not in plugins.observer_names(plugins.registry())


def test_observer_columns_in_the_campaigns_terminal_summary(monkeypatch, tmp_path, capsys):
    from missionsim.cli import main

    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_observer_plugin")
    monkeypatch.setenv("COLUMNS", "400")
    plugins.reset()
    try:
        path = write_campaign(tmp_path / "camp", '[[case]]\nname = "time"\n'
                              '"cost.w_time" = 1.0\n', replications=2, maps=None)
        assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--workers", "1",
                     "--quiet"]) == 0
    finally:
        plugins.reset()
    out = capsys.readouterr().out
    head = next(line for line in out.splitlines() if "case" in line and "success" in line)
    assert head.index("top_speed") < head.index("fault at end")  # the fault at end stays last
    row = next(line for line in out.splitlines() if line.strip("| ").startswith("time "))
    cells = [c.strip() for c in row.strip("|").split("|")]
    heads = [c.strip() for c in head.strip("|").split("|")]
    assert cells[heads.index("top_speed")] == "0.4 ± 0"  # the time-optimal top speed
