"""The contract at the bottom of the house: the types hooks and plugins receive are one set of
objects, reached from their old homes too; a mission result draws and saves through the
presenter table, which a fresh interpreter finds filled by the package alone; the map asks the
scenario to check a map it has read."""

from __future__ import annotations

import subprocess
import sys

import pytest

import missionsim
from missionsim import contracts, presenters
from missionsim.errors import ConfigError
from missionsim.health import base
from missionsim.kernel import mission as kernel_mission
from missionsim.kernel import records


def test_the_old_homes_name_the_contract_s_objects():
    assert base.Prediction is contracts.Prediction
    assert base.FaultModel is contracts.FaultModel and base.Prognoser is contracts.Prognoser
    assert records.Tick is contracts.Tick and records.Replan is contracts.Replan
    assert records.StepRow is contracts.StepRow and kernel_mission.Tick is contracts.Tick
    row = records.new_step_row(tuple(float(i) for i in range(10)))
    tick = records.tick_of(7, row, 0.5)
    assert tick.number == 7 and tick.drive == 0.5 and tick.load == row.load
    assert tick.fault_var == row.fault_var and len(tick) == len(row) + 2


def test_a_mission_draws_and_saves_through_the_table(monkeypatch, missionsim_small_scenario,
                                                      tmp_path):
    result = missionsim.run_mission(missionsim_small_scenario())
    calls = []
    for name in presenters.NAMES:
        monkeypatch.setitem(presenters._TABLE, name,
                            lambda *args, name=name, **kw: calls.append((name, args, kw)) or name)
    assert result.plot() == "mission_figure"
    assert result.plot_prognosis() == "prognosis_figure"
    assert result.plot_calibration() == "calibration_figure"
    assert result.plot_path(color="k") == "path_axes"
    assert result.plot_fault() == "fault_axes"
    assert result.save(tmp_path, False) == "save_mission"
    assert result._repr_html_() == "mission_html"
    assert [n for n, *_ in calls] == list(presenters.NAMES)
    assert calls[0][2] == {"fig": None} and calls[3][2] == {"ax": None, "color": "k"}
    assert calls[5][1] == (result, tmp_path, False)
    assert all(args[0] is result for _, args, _ in calls)


def test_the_package_fills_the_table_and_the_kernel_imports_no_report():
    code = ("import sys, missionsim.kernel.mission as m; from missionsim import presenters; "
            "print(sorted(presenters._TABLE) == sorted(presenters.NAMES), "
            "any(k.startswith('missionsim.report') for k in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["True", "False"]


def test_an_unknown_presenter_is_refused():
    with pytest.raises(ValueError, match="no presenter is called 'plot_3d'"):
        presenters.register("plot_3d", print)


def test_the_scenario_checks_a_map_it_read(missionsim_small_scenario):
    sc = missionsim_small_scenario(**{"vehicle.goal": [10, 8]})
    sc.check_map(10, 8)  # the goal on the corner node: on the map
    with pytest.raises(ConfigError, match=r"vehicle.goal.*off the 9x8 map"):
        sc.check_map(9, 8)
    with pytest.raises(ConfigError, match="limits.max_cells"):
        sc.check_map(10, 10 * sc.limits.max_cells)
