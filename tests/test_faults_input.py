"""Fault injection, part 3: input and environment (absurd values and resource bounds, campaign
input errors, tracebacks that became one line, the recorded config, observer columns, and the
smaller gaps of docs/reliability.md).

Every probe: the exit code and the one line it prints (in well under a second where the input
is at fault); where a campaign runs, its table.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time

import pandas as pd
import pytest
from campaign_kit import ROOT, assert_same_rows
from fault_kit import MAP_CSV, SCENARIO, cli, env, one_line

import missionsim
from missionsim import plugins
from missionsim.campaign import execute_campaign, load_campaign
from missionsim.campaign import spec as campaign_spec
from missionsim.errors import ConfigError, PluginError
from missionsim.health.paris import ParisLaw
from missionsim.hookspecs import hookimpl


def _scenario(folder, text, name="s.toml"):
    (folder / "map.csv").write_text(MAP_CSV)
    path = folder / name
    path.write_text(text)
    return path


# ---- absurd values and resource bounds --------------------------------------------------------

RANDOM = 'name = "absurd"\n'
ABSURD = {  # scenario text -> (key named, words of the reason)
    "a 100000 x 100000 map": (RANDOM + "[map]\nwidth = 100000\nheight = 100000\n"
                              "[vehicle]\ngoal = [5, 5]\n", "map.width",
                              "has 10000000000 cells, more than limits.max_cells = 4194304"),
    "speeds = [1e-9]": (RANDOM + "[vehicle]\nspeeds = [1e-9]\n", "vehicle.speeds",
                        "more than limits.max_plan_ticks = 100000"),
    "dt = 1e-6": (RANDOM + "[health]\ndt = 1e-6\n", "vehicle.speeds",
                  "health.dt = 1e-06 s, more than limits.max_plan_ticks"),
    "speeds = [1e-300]": (RANDOM + "[vehicle]\nspeeds = [1e-300]\n", "vehicle.speeds",
                          "takes 3.6e+301 health ticks"),
    "speeds = [1e300], dt = 1e-300": (RANDOM + "[vehicle]\nspeeds = [1e300]\n"
                                      "[health]\ndt = 1e-300\n", "fault",
                                      "at speed 1e+300 on terrain 1 is not a finite number"),
    "speeds = [1e308], dt = 1e-308": (RANDOM + "[vehicle]\nspeeds = [1e308]\n"
                                      "[health]\ndt = 1e-308\n", "vehicle.speeds",
                                      "speed 1e+308 gives a load that is not a finite number"),
    # physical bounds: a health tick may not span the map, a filter may not overflow
    "dt = 1e300": (RANDOM + "[health]\ndt = 1e300\n", "health.dt",
                   "covers 4e+299 cells, more than limits.max_tick_cells = 10"),
    "speeds = [1e10]": (RANDOM + "[vehicle]\nspeeds = [1e10]\n", "vehicle.speeds",
                        "covers 1e+10 cells, more than limits.max_tick_cells = 10"),
    "speeds = [1e300]": (RANDOM + "[vehicle]\nspeeds = [1e300]\n", "vehicle.speeds",
                         "covers 1e+300 cells"),
    "a tick longer than the map's crossing": (
        RANDOM + "[map]\nwidth = 3\nheight = 3\n[vehicle]\ngoal = [3, 3]\nspeeds = [1.0]\n"
        "[health]\ndt = 7.0\n", "health.dt",
        "covers 7 cells, more than the 6 cells of a crossing of the 3x3 map"),
    "fault.p1 = 1e300": (RANDOM + "[fault]\np1 = 1e300\n", "fault.p1",
                         "one health tick of the filter overflows"),
    "fault.initial_mean = -1e300": (RANDOM + "[fault]\ninitial_mean = -1e300\n",
                                    "fault.initial_mean",
                                    "-1e+300 is beyond the numbers a filter can square"),
    "limits.max_steps = 2**70": (RANDOM + f"[limits]\nmax_steps = {2 ** 70}\n",
                                 "limits.max_steps", "must be a 64-bit integer"),
    "an integer bound printed as an integer": (RANDOM + "[map]\nwidth = 4194304\n",
                                               "map.width", "must be <= 100000, got 4194304"),
    "particles = 100000000": (RANDOM + '[prognosis]\nmethod = "particle"\n'
                              "particles = 100000000\n", "prognosis.particles",
                              "more than limits.max_particle_states = 20000000"),
    "a sensor range of a million": (RANDOM + "[map]\nwidth = 1500\nheight = 1500\n"
                                    "[vehicle]\nsensor_range = 1000000\n",
                                    "vehicle.sensor_range",
                                    "more than limits.max_replan_work = 50000000"),
    "a map file larger than max_cells": (
        'name = "absurd"\n[map]\nfile = "map.csv"\n[limits]\nmax_cells = 20\n'
        "[vehicle]\nstart = [0, 0]\ngoal = [10, 8]\n", "map.file",
        "has more than limits.max_cells = 20 cells (by line 3)"),
}


@pytest.mark.parametrize("case", sorted(ABSURD))
def test_absurd_values_are_rejected_with_the_reason_in_under_a_second(tmp_path, capsys, case):
    text, key, says = ABSURD[case]
    path = _scenario(tmp_path, text)
    missionsim.load_scenario(_scenario(tmp_path, RANDOM, "warm.toml"))  # imports aside
    t0 = time.perf_counter()
    code, _, err = cli(capsys, "run", path, "--out", tmp_path / "out")
    elapsed = time.perf_counter() - t0
    assert code == 2
    line = one_line(err)
    assert line.startswith(f"missionsim: error: {path}: {key}: ") and says in line, line
    assert elapsed < 1.0
    assert not (tmp_path / "out").exists()


SIZE_ONLY = ["a 100000 x 100000 map", "speeds = [1e-9]", "dt = 1e-6", "speeds = [1e-300]",
             "a sensor range of a million", "dt = 1e300", "speeds = [1e10]"]


@pytest.mark.parametrize("case", SIZE_ONLY)
def test_a_scenario_too_big_for_the_machine_fails_before_any_plugin_is_imported(tmp_path, case):
    """A cold process (as the command line starts) rejects it with no compiled or filtering
    library imported: the size bounds need only the sections that no plugin chooses."""
    text, key, _says = ABSURD[case]
    path = _scenario(tmp_path, text)
    probe = textwrap.dedent(f"""
        import sys
        from missionsim.config import load_scenario
        from missionsim.errors import ConfigError
        try:
            load_scenario({str(path)!r})
        except ConfigError as e:
            print(e.key)
        heavy = [m for m in ("numba", "filterpy", "scipy", "missionsim.health.paris")
                 if m in sys.modules]
        print(",".join(heavy) or "none")
    """)
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         env=env(), check=True).stdout.split()
    assert out == [key, "none"]


def test_a_ceiling_is_raised_by_its_key(tmp_path):
    slow = RANDOM + "[vehicle]\nspeeds = [1e-4]\n"
    with pytest.raises(ConfigError, match="limits.max_plan_ticks"):
        missionsim.load_scenario(_scenario(tmp_path, slow))
    raised = missionsim.load_scenario(_scenario(tmp_path, slow + "[limits]\n"
                                                "max_plan_ticks = 1000000\n"))
    assert raised.limits.max_plan_ticks == 1_000_000


def test_a_campaign_of_absurdly_many_runs_fails_at_once(fault_inputs, tmp_path, capsys,
                                                        monkeypatch):
    path = tmp_path / "many.toml"
    path.write_text(fault_inputs.read_text().replace("replications = 4",
                                                     "replications = 100000000")
                    .replace('"scenario.toml"', f'"{fault_inputs.parent / "scenario.toml"}"'))
    t0 = time.perf_counter()
    code, _, err = cli(capsys, "campaign", path, "--out", tmp_path / "out")
    assert time.perf_counter() - t0 < 1.0
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {path}: 200000000 runs (2 cases x 1 sweep "
                             "point x 100000000 replications) are more than max_runs = 100000; "
                             "raise max_runs (a top-level key) to run them")
    # the key raises the ceiling (a default of 5 here, to keep the test small)
    monkeypatch.setattr(campaign_spec, "MAX_RUNS", 5)
    path.write_text(path.read_text().replace("replications = 100000000", "replications = 4"))
    with pytest.raises(ConfigError, match="8 runs .* are more than max_runs = 5"):
        load_campaign(path)
    path.write_text("max_runs = 8\n" + path.read_text())
    assert len(load_campaign(path).runs) == 8


# ---- campaign input errors are input errors ---------------------------------------------------

def _campaign(folder, scenario_text, cases=""):
    folder.mkdir(exist_ok=True)
    _scenario(folder, scenario_text, "base.toml")
    path = folder / "c.toml"
    path.write_text(f'name = "c"\nscenario = "base.toml"\nreplications = 2\n{cases}')
    return path


CAMPAIGN_ERRORS = {  # base scenario, cases -> key and words of the one line
    "a ragged base map": ("ragged", "", "base.toml: map.file: ", "is ragged"),
    "an unconnectable random base map": (
        'name = "b"\n[map]\nterrain_values = [0.1, 1.0]\nprobabilities = [0.05, 0.95]\n',
        "", "base.toml: map.probabilities: ", "connects vehicle.start [3, 2] and vehicle.goal"),
    "a case whose map.file is not a map": (
        SCENARIO, '[[case]]\nname = "bad"\n"map.file" = "notes.txt"\n',
        "c.toml: case[bad].map.file: ", "not a comma-separated list of numbers"),
}


@pytest.mark.parametrize("case", sorted(CAMPAIGN_ERRORS))
def test_campaign_input_errors_are_exit_2_before_the_first_run(tmp_path, capsys, case):
    base, cases, where, says = CAMPAIGN_ERRORS[case]
    folder = tmp_path / "in"
    if base == "ragged":
        base = SCENARIO.replace("map.csv", "ragged.csv")
        folder.mkdir()
        (folder / "ragged.csv").write_text("0.1,0.1,0.1\n0.1,0.1\n")
    path = _campaign(folder, base, cases)
    (folder / "notes.txt").write_text("these are my notes\n")
    code, _, err = cli(capsys, "campaign", path, "--out", tmp_path / "out")
    assert code == 2
    line = one_line(err)
    assert line.startswith(f"missionsim: error: {folder / where}") and says in line, line
    assert not (tmp_path / "out").exists()
    if not cases:  # `run` rejects the base alike
        code, _, err = cli(capsys, "run", folder / "base.toml", "--out", tmp_path / "out")
        assert code == 2 and one_line(err).endswith(line.split(": ", 3)[-1])


class NoFloor(ParisLaw):
    """A fault model without the ``floor`` of the contract."""

    def __getattribute__(self, name):
        if name == "floor":
            raise AttributeError(name)
        return super().__getattribute__(name)


class RegistersNoFloor:
    @hookimpl
    def missionsim_register_fault_models(self, register):
        register("nofloor", NoFloor)


def test_a_broken_fault_model_stops_a_campaign_before_its_first_run(fault_inputs, tmp_path,
                                                                    capsys, missionsim_use):
    missionsim_use(RegistersNoFloor())
    path = tmp_path / "c.toml"
    path.write_text(fault_inputs.read_text().replace('"scenario.toml"', repr(str(
        fault_inputs.parent / "scenario.toml")).replace("'", '"')) +
        '[[case]]\nname = "nofloor"\n"fault.model" = "nofloor"\n')
    code, _, err = cli(capsys, "campaign", path, "--out", tmp_path / "out")
    assert code == 2
    assert one_line(err).startswith(f"missionsim: error: {path}: case 'nofloor': fault model "
                                    "'nofloor' has no attribute 'floor'")
    assert not (tmp_path / "out").exists()


# ---- tracebacks that became one line ----------------------------------------------------------

def test_a_corrupt_runs_table_given_to_report(fault_inputs, tmp_path, capsys):
    out = tmp_path / "out"
    assert execute_campaign(fault_inputs, out=out, workers=1,
                                                progress="quiet").failed == 0
    (out / "runs.parquet").write_bytes(b"PAR1 not really")
    code, _, err = cli(capsys, "report", out)
    assert code == 2
    assert one_line(err).startswith(f"missionsim: error: {out}/runs.parquet: cannot read it as "
                                    "parquet (")


@pytest.mark.parametrize("value", ["abc", "1_0", "0", "-2"])
def test_a_bad_thread_setting(fault_inputs, capsys, monkeypatch, value):
    monkeypatch.setenv("MISSIONSIM_THREADS", value)
    for argv in (["run", fault_inputs.parent / "scenario.toml"], ["campaign", fault_inputs]):
        code, _, err = cli(capsys, *argv)
        assert code == 2
        assert one_line(err) == ("missionsim: error: MISSIONSIM_THREADS: expected a positive "
                                 f"whole number of threads, got {value!r}")


class RaisesOnRegistration:
    @hookimpl
    def missionsim_register_cost_functions(self, register):
        raise RuntimeError("cannot register today")


def test_a_registration_hook_that_raises(fault_inputs, capsys):
    pm = plugins.get_plugin_manager()
    pm.register(RaisesOnRegistration(), name="raiser")
    with pytest.raises(PluginError, match="plugin raiser: missionsim_register_cost_functions "
                                          "raised RuntimeError: cannot register today"):
        plugins.use(pm)
    plugins.reset()


def test_a_registration_hook_that_raises_from_the_command_line(tmp_path):
    (tmp_path / "raiser.py").write_text(textwrap.dedent("""\
        from missionsim.hookspecs import hookimpl

        @hookimpl
        def missionsim_register_prognosers(register):
            raise ValueError("no prognosers here")
        """))
    (tmp_path / "s.toml").write_text('name = "s"\n')
    proc = subprocess.run([sys.executable, "-m", "missionsim", "run", str(tmp_path / "s.toml")],
                          capture_output=True, text=True,
                          env={**env(MISSIONSIM_PLUGINS="raiser"), "PYTHONPATH": str(tmp_path)})
    assert proc.returncode == 2
    assert one_line(proc.stderr).startswith(
        "missionsim: error: plugin raiser: missionsim_register_prognosers raised ValueError: no "
        "prognosers here")


#: Ctrl-C at start-up: KeyboardInterrupt raised by the import of ``module``.
INTERRUPT_AT_IMPORT = textwrap.dedent("""\
    import sys
    class Interrupt:
        def find_spec(self, name, path=None, target=None):
            if name == sys.argv[1]:
                raise KeyboardInterrupt
    sys.meta_path.insert(0, Interrupt())
    from missionsim.cli import main
    sys.exit(main(sys.argv[2:]))
    """)


@pytest.mark.parametrize("module,argv", [
    ("rich", ["plugins"]), ("pluggy", ["plugins"]),
    ("numpy", ["run", str(ROOT / "scenarios" / "paper" / "s1_time.toml")])])
def test_ctrl_c_during_start_up(module, argv):
    proc = subprocess.run([sys.executable, "-c", INTERRUPT_AT_IMPORT, module, *argv],
                          capture_output=True, text=True, env=env())
    assert proc.returncode == 130
    assert one_line(proc.stderr) == "missionsim: interrupted"


def test_a_mission_that_fails_is_exit_1_and_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_test_plugins")
    plugins.reset()
    try:
        path = _scenario(tmp_path, SCENARIO + '[cost]\nmethod = "raise_in_run"\n')
        code, _, err = cli(capsys, "run", path, "--out", tmp_path / "out")
    finally:
        plugins.reset()
    assert code == 1
    line = one_line(err)
    assert line.startswith("missionsim: failed: RuntimeError: boom from the raise_in_run test "
                           "plugin (at missionsim_test_plugins.py:")
    assert line.endswith(" (--debug shows the traceback)")


def test_debug_shows_the_traceback(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MISSIONSIM_THREADS", "abc")
    code, _, err = cli(capsys, "--debug", "run", tmp_path / "x.toml")
    assert code == 2 and "Traceback" in err
    assert err.strip().splitlines()[-1].startswith("missionsim: error: MISSIONSIM_THREADS")


def test_map_files_not_utf8_and_with_a_byte_order_mark(tmp_path, capsys):
    latin = _scenario(tmp_path, SCENARIO.replace("map.csv", "latin.csv"))
    (tmp_path / "latin.csv").write_bytes(MAP_CSV.encode() + b"0.1,0.2\xe9\n")
    code, _, err = cli(capsys, "run", latin, "--out", tmp_path / "a")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {latin}: map.file: {tmp_path / 'latin.csv'}: "
                             "not UTF-8 text (byte 0xe9 on line 9); save it as UTF-8")
    bom = _scenario(tmp_path, SCENARIO.replace("map.csv", "bom.csv"), "bom.toml")
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + MAP_CSV.encode())
    plain = missionsim.run_mission(missionsim.load_scenario(_scenario(tmp_path, SCENARIO,
                                                                      "plain.toml")))
    with_bom = missionsim.run_mission(missionsim.load_scenario(bom))
    pd.testing.assert_frame_equal(with_bom.steps, plain.steps)


# ---- the recorded config is the run's ---------------------------------------------------------

def test_the_recorded_config_reproduces_the_mission(fault_inputs, tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = cli(capsys, "run", fault_inputs.parent / "scenario.toml", "--out", out, "--seed",
                       "7", "--set", "cost.w_time=0.5", "--set", "cost.w_terrain=0.5")
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == summary["config"]["seed"] == 7
    assert summary["config"]["cost"]["w_time"] == 0.5
    again = missionsim.run_mission(missionsim.load_scenario(summary["config"]))
    for key in set(summary) - {"wall_time_s", "config", "provenance", "files"}:
        same = again.summary[key] == summary[key] or (  # NaN: a calibration with no truth
            summary[key] != summary[key] and again.summary[key] != again.summary[key])
        assert same, key
    assert again.summary["config"] == summary["config"]
    pd.testing.assert_frame_equal(again.steps, pd.read_parquet(out / "steps.parquet"))
    code, _, err = cli(capsys, "run", fault_inputs.parent / "scenario.toml", "--set",
                       "cost.w_tme=1")
    assert code == 2 and "cost.w_tme: unknown key" in one_line(err)


# ---- observer columns -------------------------------------------------------------------------

class Claims:
    def __init__(self, column):
        self.column = column

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {self.column: 1}


@pytest.mark.parametrize("column", ["run", "case", "replication", "status", "error", "config",
                                    "fault.p1"])
def test_a_reserved_observer_column_is_rejected_when_the_observer_gives_it(
        missionsim_use, missionsim_small_scenario, column):
    missionsim_use(Claims(column))
    with pytest.raises(PluginError, match=f"summary column '{column}' is reserved"):
        missionsim.run_mission(missionsim_small_scenario())


# ---- the smaller gaps -------------------------------------------------------------------------

def test_an_unknown_name_in_block_plugins(fault_inputs, capsys, monkeypatch):
    monkeypatch.setenv("MISSIONSIM_BLOCK_PLUGINS", "missionsim.health.paris,missionsim.helth.ekf")
    plugins.reset()
    try:
        code, _, err = cli(capsys, "run", fault_inputs.parent / "scenario.toml")
    finally:
        monkeypatch.delenv("MISSIONSIM_BLOCK_PLUGINS")
        plugins.reset()
    assert code == 2
    assert one_line(err).startswith("missionsim: error: MISSIONSIM_BLOCK_PLUGINS: no plugin is "
                                    "named 'missionsim.helth.ekf' (the plugins: ")


def test_map_file_with_random_map_keys(tmp_path, capsys):
    path = _scenario(tmp_path, SCENARIO.replace('file = "map.csv"', 'file = "map.csv"\nwidth = 40'))
    code, _, err = cli(capsys, "run", path)
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {path}: map.width: has no effect with map.file "
                             "(the map file gives the size and the terrain); remove one of the two")


@pytest.mark.parametrize("token", ["1_0", "0_5", "1_0e1"])
def test_a_map_number_is_a_plain_decimal(tmp_path, capsys, token):
    path = _scenario(tmp_path, SCENARIO)
    (tmp_path / "map.csv").write_text(MAP_CSV.replace("0.10", token, 1))
    code, _, err = cli(capsys, "run", path)
    assert code == 2
    assert "not a comma-separated list of numbers" in one_line(err)


def test_a_case_map_file_is_relative_to_the_campaign_file(tmp_path):
    base_dir, camp_dir = tmp_path / "scenarios", tmp_path / "campaigns"
    base_dir.mkdir()
    camp_dir.mkdir()
    _scenario(base_dir, SCENARIO, "base.toml")
    (camp_dir / "other.csv").write_text(MAP_CSV)
    path = camp_dir / "c.toml"
    path.write_text('name = "c"\nscenario = "../scenarios/base.toml"\n'
                    '[[case]]\nname = "here"\n"map.file" = "other.csv"\n')
    campaign = load_campaign(path)
    assert campaign.runs[0].overrides["map.file"] == str(camp_dir / "other.csv")


def test_the_map_draw_error_names_the_scenario_file(tmp_path, capsys):
    path = _scenario(tmp_path, 'name = "b"\n[map]\nterrain_values = [0.1, 1.0]\n'
                     "probabilities = [0.05, 0.95]\n")
    code, _, err = cli(capsys, "run", path)
    assert code == 2
    assert one_line(err).startswith(f"missionsim: error: {path}: map.probabilities: no 20x16 map "
                                    "drawn from map.seed 7 connects")


def test_rows_are_written_when_an_observer_claims_a_reserved_column(fault_inputs, tmp_path,
                                                                   monkeypatch):
    """A campaign whose observer misbehaves fails its runs, one by one, and still writes its
    table: the check is in the mission, not at assembly."""
    (tmp_path / "claims_run.py").write_text(textwrap.dedent("""\
        from missionsim.hookspecs import hookimpl

        @hookimpl
        def missionsim_mission_finished(mission, summary):
            return {"run": 1}
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "claims_run")
    plugins.reset()
    try:
        done = execute_campaign(fault_inputs, out=tmp_path / "out", workers=1,
                                                    progress="quiet")
    finally:
        plugins.reset()
    runs = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    assert_same_rows(runs, done.runs)
    assert (runs.status == "failed").all()
    assert runs.error.str.contains("summary column 'run' is reserved").all()
