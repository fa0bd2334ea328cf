"""Fault injection, round 2 of the bounds: inputs read within bounds (a device, a FIFO, a file
too large, a one-line map beyond ``max_cells``), integers a table cannot store, observer
columns of several kinds, plugin code that exits or raises KeyboardInterrupt, a per-run wall-time
limit, SIGTERM, the Dask worker cap, a dry run of 10^18 runs, and one-line usage errors.

Each checks the exit code and that stderr is one line with no traceback (``one_line``)."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest
from campaign_kit import assert_same_rows
from fault_kit import SCENARIO, cli, env, one_line, run_cli, write_inputs

import missionsim
from missionsim.campaign import load_campaign
from missionsim.campaign.records import summary_problem
from missionsim.cli import main
from missionsim.errors import ConfigError, PluginError
from missionsim.hookspecs import hookimpl
from missionsim.world.grid import grid_for, read_csv_grid

STOP = {"MISSIONSIM_PLUGINS": "missionsim_stop_plugins"}

#: the address space a probe may take: far less than reading /dev/zero whole would
MEMORY = 1 << 30


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def _cli_limited(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    """``python -m missionsim ARGV`` under a 1 GB address-space limit and a 60 s timeout (a
    blocked read fails the test by the timeout)."""
    return subprocess.run([sys.executable, "-m", "missionsim", *argv], capture_output=True,
                          text=True, timeout=60, env=env(), cwd=cwd, preexec_fn=_limited)


# ---- inputs within bounds ---------------------------------------------------------------------

@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("command", ["run", "campaign"])
@pytest.mark.parametrize("what", ["/dev/zero", "a FIFO"])
def test_a_device_or_a_fifo_as_input_is_one_line_in_bounded_memory(tmp_path, fifo, command,
                                                                   what):
    """Before: ``run /dev/zero`` read until the kernel killed it, ``run`` on a FIFO waited for a
    writer forever."""
    path = "/dev/zero" if what == "/dev/zero" else str(fifo)
    kind = "a character device" if what == "/dev/zero" else "a FIFO (named pipe)"
    proc = _cli_limited(command, path, cwd=tmp_path)
    assert proc.returncode == 2
    file = "scenario file" if command == "run" else "campaign file"
    assert one_line(proc.stderr) == (f"missionsim: error: {path}: cannot read {file}: it is "
                                     f"{kind}, not a regular file")


@pytest.mark.parametrize("what", ["/dev/zero", "a FIFO"])
def test_a_map_file_that_is_a_device_or_a_fifo_says_what_it_is(tmp_path, fifo, what):
    target = "/dev/zero" if what == "/dev/zero" else str(fifo)
    kind = "a character device" if what == "/dev/zero" else "a FIFO (named pipe)"
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.replace('file = "map.csv"', f"file = {json.dumps(target)}"))
    proc = _cli_limited("run", str(path), cwd=tmp_path)
    assert proc.returncode == 2
    assert one_line(proc.stderr) == (f"missionsim: error: {path}: map.file: {target} is {kind}, "
                                     "not a map file")
    with pytest.raises(ConfigError, match="FIFO|character device"):  # the reader itself too
        read_csv_grid(Path(target), 1.0, path)


def test_a_campaigns_base_scenario_that_is_a_device(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\nscenario = "/dev/zero"\n')
    with pytest.raises(ConfigError, match="scenario: the base scenario /dev/zero is a character "
                                          "device, not a file"):
        load_campaign(path)


@pytest.mark.parametrize("command", ["run", "campaign"])
def test_an_input_file_larger_than_its_limit_is_refused_from_its_size(tmp_path, capsys, command):
    from missionsim.reading import MAX_TEXT_BYTES

    path = tmp_path / "big.toml"
    with open(path, "wb") as fh:  # sparse: no disk, no time
        fh.truncate(MAX_TEXT_BYTES + 1)
    t0 = time.perf_counter()
    code, _, err = cli(capsys, command, path)
    assert code == 2 and time.perf_counter() - t0 < 1.0
    file = "scenario file" if command == "run" else "campaign file"
    assert one_line(err) == (f"missionsim: error: {path}: cannot read {file}: it is "
                             f"{MAX_TEXT_BYTES + 1} bytes, more than a {file} may be "
                             f"({MAX_TEXT_BYTES} bytes)")


PEAK = textwrap.dedent("""\
    import resource, sys
    from missionsim.config import load_scenario
    from missionsim.errors import ConfigError
    from missionsim.world.grid import grid_for
    grid_for(load_scenario(sys.argv[1]))  # warm: every import and the small map
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    try:
        grid_for(load_scenario(sys.argv[2]))
    except ConfigError as e:
        print(e.key, "|", e.message)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print((after - before) // 1024)
    """)


def test_a_one_line_map_beyond_max_cells_is_refused_while_it_is_read(tmp_path):
    """A 20 MB one-line CSV (5 million cells, more than the default limits.max_cells): before,
    it was read and split whole (a peak of 800 MB) before the cells were counted."""
    write_inputs(tmp_path)
    cells = 5_000_000
    with open(tmp_path / "big.csv", "w") as fh:
        fh.write(",".join(["1.0"] * cells) + "\n")
    assert (tmp_path / "big.csv").stat().st_size >= 20e6
    big = tmp_path / "big.toml"
    big.write_text(SCENARIO.replace("map.csv", "big.csv"))
    out = subprocess.run([sys.executable, "-c", PEAK, str(tmp_path / "scenario.toml"), str(big)],
                         capture_output=True, text=True, env=env(), check=True).stdout
    said, grew = out.strip().splitlines()
    assert said.startswith(f"map.file | {tmp_path / 'big.csv'}: has more than limits.max_cells "
                           "= 4194304 cells (by line 1)")
    assert int(grew) < 60, f"the peak memory grew by {grew} MB reading the map"


def test_a_map_file_larger_than_max_cells_can_be_is_refused_from_its_size(tmp_path, capsys):
    from missionsim.world.grid import CSV_BYTES_PER_CELL, CSV_SLACK

    write_inputs(tmp_path)
    size = 20 * CSV_BYTES_PER_CELL + CSV_SLACK + 1
    with open(tmp_path / "map.csv", "r+b") as fh:
        fh.truncate(size)  # the map, then a sparse tail of NULs
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO + "[limits]\nmax_cells = 20\n")
    code, _, err = cli(capsys, "run", path, "--out", tmp_path / "out")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {path}: map.file: {tmp_path / 'map.csv'}: is "
                             f"{size} bytes, more than a map of limits.max_cells = 20 cells can "
                             "be; raise limits.max_cells to read it")


def test_a_geotiff_larger_than_max_cells_can_be_is_refused_before_gdal_opens_it(tmp_path):
    pytest.importorskip("rasterio")
    from missionsim.world.raster import TIFF_BYTES_PER_CELL, TIFF_SLACK

    size = 20 * TIFF_BYTES_PER_CELL + TIFF_SLACK + 1
    with open(tmp_path / "map.tif", "wb") as fh:
        fh.truncate(size)  # sparse, and no TIFF at all: GDAL would say so, were it asked
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.replace("map.csv", "map.tif") + "[limits]\nmax_cells = 20\n")
    scenario = missionsim.load_scenario(path)  # a map file is read by grid_for
    with pytest.raises(ConfigError, match=f"map.tif is {size} bytes, more than a raster of "
                                          "limits.max_cells = 20 cells can be"):
        grid_for(scenario)


def test_a_seed_beyond_64_bits_on_the_command_line(fault_inputs, tmp_path, capsys):
    code, _, err = cli(capsys, "run", fault_inputs.parent / "scenario.toml", "--seed", 2 ** 64,
                       "--out", tmp_path / "out")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: --seed: must be >= 0 and a 64-bit integer, got "
                             f"{2 ** 64}")


def test_a_byte_order_mark_at_the_start_of_a_toml_file_is_accepted(tmp_path):
    campaign = write_inputs(tmp_path)
    plain = missionsim.load_scenario(tmp_path / "scenario.toml")
    for path in (tmp_path / "scenario.toml", campaign):
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert missionsim.load_scenario(tmp_path / "scenario.toml") == plain
    assert load_campaign(campaign).base == plain

    # and the campaign runs, its archived copy read back (it crashed there)
    small = campaign.with_name("small.toml")
    small.write_bytes(b"\xef\xbb\xbf" + b'name = "bom"\nscenario = "scenario.toml"\n'
                      b"replications = 2\n")
    done = missionsim.run_campaign(small, workers=1, out=tmp_path / "out", progress="quiet")
    assert len(done) == 2 and (done.status == "ok").all()
    assert load_campaign(tmp_path / "out" / "campaign.toml").name == "bom"


# ---- integers a table cannot store ------------------------------------------------------------

@pytest.mark.parametrize("body,key", [
    ('[[case]]\nname = "big"\n"limits.max_steps" = {big}\n', "limits.max_steps"),
    ("[sweep]\nseed = [1, {big}]\n", "seed"),
    ("seed = {big}\n", "seed"),
])
def test_an_integer_beyond_64_bits_is_refused_before_the_first_run(tmp_path, capsys, body, key):
    """Before: every run completed and the assembly of runs.parquet failed for good."""
    big = 2 ** 70 if "max_steps" in body else 2 ** 100
    text = 'name = "c"\nscenario = "scenario.toml"\n' + body.format(big=big)
    campaign = write_inputs(tmp_path, campaign=text)
    code, _, err = cli(capsys, "campaign", campaign, "--out", tmp_path / "out", "--quiet")
    assert code == 2
    line = one_line(err)
    assert f"{key}: must be a 64-bit integer (at most {2 ** 63 - 1}), got {big}" in line, line
    assert not (tmp_path / "out").exists()


# ---- observer columns ------------------------------------------------------------------------

class Huge:
    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {"tag": 2 ** 70}


def test_an_observer_integer_beyond_64_bits_is_its_plugins_error(missionsim_use,
                                                                  missionsim_small_scenario):
    missionsim_use(Huge())
    with pytest.raises(PluginError, match="summary column 'tag' is 1180591620717411303424, "
                                          "beyond a 64-bit integer"):
        missionsim.run_mission(missionsim_small_scenario())


def test_a_record_holding_an_integer_beyond_64_bits_is_not_trusted(fault_reference):
    record = json.loads(next((fault_reference[0] / "runs").glob("*.json")).read_text())
    summary = record["summary"]
    assert summary_problem(summary) is None
    assert summary_problem({**summary, "tag": 2 ** 70}) == (
        "its summary's 'tag' is 1180591620717411303424, beyond a 64-bit integer")


KINDS = textwrap.dedent("""\
    name = "kinds"
    scenario = "scenario.toml"
    [sweep]
    "fault.critical" = [10000.0, 10001.0, 10002.0, 10003.0]
    """)


def test_an_observer_column_of_several_kinds_is_written_as_text(tmp_path):
    """An observer gives an int in some runs and a str in others: before, runs.parquet failed
    with ArrowInvalid for good; now the column is text and the table is written."""
    campaign = write_inputs(tmp_path, campaign=KINDS)
    proc = run_cli("campaign", str(campaign), "--out", str(tmp_path / "out"), "--workers", "1",
                   "--quiet", **STOP, MISSIONSIM_TEST_STOP="kinds")
    assert proc.returncode == 0, proc.stderr
    runs = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    assert (runs.status == "ok").all()
    assert runs.tag.tolist() == ["0", "r1", "2", "r3"]  # the plugin's rule, by hand
    again = run_cli("campaign", str(campaign), "--out", str(tmp_path / "out"), "--resume",
                    "--quiet", **STOP, MISSIONSIM_TEST_STOP="kinds")
    assert again.returncode == 0, again.stderr
    assert_same_rows(pd.read_parquet(tmp_path / "out" / "runs.parquet"), runs)


def test_one_kind_per_column():
    from missionsim.columns import one_kind

    nan = float("nan")
    assert one_kind([1, "a", None, 2.5]) == ["1", "a", None, "2.5"]
    assert one_kind([True, 2, nan])[:2] == [1, 2]
    assert one_kind(["a", "b"]) == ["a", "b"]
    assert one_kind([1, 2.5, None]) == [1, 2.5, None]


# ---- plugin code that stops the process ------------------------------------------------------

@pytest.mark.parametrize("mode,raised", [("exit0", "SystemExit(0)"),
                                         ("keyboard", "KeyboardInterrupt()")])
def test_a_hook_that_exits_is_its_plugins_error(fault_inputs, tmp_path, mode, raised):
    """Before: a hook's sys.exit(0) made ``run`` exit 0 with an empty folder."""
    proc = run_cli("run", str(fault_inputs.parent / "scenario.toml"), "--out",
                   str(tmp_path / "out"), **STOP, MISSIONSIM_TEST_STOP=mode)
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert line.startswith(f"missionsim: error: plugin missionsim_stop_plugins: raised {raised} "
                           "(at missionsim_stop_plugins.py:"), line
    assert not (tmp_path / "out" / "summary.json").exists()


class Exits:
    @hookimpl
    def missionsim_replanned(self, mission, plan):
        raise SystemExit(3)


def test_run_mission_turns_a_hooks_system_exit_into_a_plugin_error(missionsim_use,
                                                                   missionsim_small_scenario):
    missionsim_use(Exits())
    with pytest.raises(PluginError, match=r"raised SystemExit\(3\) \(at test_faults_bounds.py:"):
        missionsim.run_mission(missionsim_small_scenario())


@pytest.mark.parametrize("mode", ["keyboard", "exit0"])
def test_a_keyboard_interrupt_in_the_workers_fails_the_runs_in_one_line(fault_inputs, tmp_path,
                                                                        mode):
    """Before: a plugin's KeyboardInterrupt in the workers gave 514 stderr lines and 21
    tracebacks.  Each run fails with the plugin's error; Ctrl-C itself is the parent's."""
    proc = run_cli("campaign", str(fault_inputs), "--out", str(tmp_path / "out"), "--workers",
                   "2", "--quiet", **STOP, MISSIONSIM_TEST_STOP=mode)
    assert proc.returncode == 1
    assert one_line(proc.stderr) == (f"missionsim: 8 of 8 runs failed (status and error in "
                                     f"{tmp_path / 'out'}/runs.parquet)")
    runs = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    assert (runs.status == "failed").all()
    assert runs.error.str.startswith("PluginError: plugin missionsim_stop_plugins: raised ").all()


def _wait_for(path: Path, proc: subprocess.Popen, seconds: float = 60) -> None:
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < seconds, f"{path} never appeared"
        time.sleep(0.05)


def test_sigterm_is_one_line_and_exit_143(fault_inputs, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "missionsim", "run",
                             str(fault_inputs.parent / "scenario.toml"), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env(**STOP, MISSIONSIM_TEST_STOP="sleep",
                                    MISSIONSIM_TEST_ASLEEP=str(tmp_path / "asleep")))
    _wait_for(tmp_path / "asleep", proc)  # the mission runs, in a hook that sleeps
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert one_line(err) == "missionsim: terminated (SIGTERM)"


def test_sigterm_stops_a_campaign_in_one_line_and_resume_completes(fault_inputs, fault_reference,
                                                                  tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "missionsim", "campaign", str(fault_inputs),
                             "--out", str(out), "--workers", "2", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env(MISSIONSIM_PLUGINS="missionsim_fault_plugins",
                                    MISSIONSIM_TEST_SLOW="0.3"))
    _wait_for(out / "runs" / "000000.json", proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert one_line(err) == (f"missionsim: terminated; the finished runs are kept: continue with "
                             f"missionsim campaign {fault_inputs} --out {out} --resume")
    # the resume loads the plugins the start did (the fingerprint names them)
    done = run_cli("campaign", str(fault_inputs), "--out", str(out), "--resume", "--quiet",
                   MISSIONSIM_PLUGINS="missionsim_fault_plugins")
    assert done.returncode == 0, done.stderr
    assert_same_rows(pd.read_parquet(out / "runs.parquet"), fault_reference[1])


# ---- a per-run wall-time limit ----------------------------------------------------------------

STUCK = textwrap.dedent("""\
    name = "stuck"
    scenario = "scenario.toml"
    [[case]]
    name = "runs"
    [[case]]
    name = "hangs"
    "fault.critical" = 10001.0
    "limits.run_seconds" = 3.0
    [[case]]
    name = "sleeps"
    "fault.critical" = 10002.0
    "limits.run_seconds" = 3.0
    """)


def test_a_run_past_its_run_seconds_fails_and_the_campaign_goes_on(tmp_path):
    """A hook that sleeps is woken by the mission's timer; one that swallows the timer is
    killed with its worker, which is replaced.  Before: the campaign stalled forever."""
    campaign = write_inputs(tmp_path, campaign=STUCK)
    t0 = time.monotonic()
    proc = run_cli("campaign", str(campaign), "--out", str(tmp_path / "out"), "--workers", "2",
                   "--quiet", timeout=90, **STOP, MISSIONSIM_TEST_STOP="stuck")
    assert time.monotonic() - t0 < 60
    assert proc.returncode == 1
    assert one_line(proc.stderr).startswith("missionsim: 2 of 3 runs failed")
    runs = pd.read_parquet(tmp_path / "out" / "runs.parquet").set_index("case")
    assert runs.loc["runs", "status"] == "ok"
    limit = "RunTimeout: the mission took more than limits.run_seconds = 3 s"
    assert runs.loc["sleeps", "error"].startswith(f"{limit} (at ")
    assert runs.loc["hangs", "error"] == f"{limit}; its worker did not stop and was killed"


def test_run_seconds_stops_a_single_mission(fault_inputs, tmp_path):
    proc = run_cli("run", str(fault_inputs.parent / "scenario.toml"), "--out",
                   str(tmp_path / "out"), "--set", "limits.run_seconds=1.5", **STOP,
                   MISSIONSIM_TEST_STOP="sleep")
    assert proc.returncode == 1
    assert one_line(proc.stderr).startswith("missionsim: failed: RunTimeout: the mission took "
                                            "more than limits.run_seconds = 1.5 s")


# ---- workers, dry runs, usage ----------------------------------------------------------------

def test_a_local_dask_cluster_takes_at_most_the_cpus(fault_inputs, tmp_path, capsys):
    pytest.importorskip("distributed")
    from missionsim.campaign.executors import local_dask_workers

    most = local_dask_workers()
    code, _, err = cli(capsys, "campaign", fault_inputs, "--executor", "dask", "--workers",
                       most + 1, "--out", tmp_path / "out")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: --workers: a local Dask cluster takes at most "
                             f"{most} workers here (the CPUs available, at least 2; each is a "
                             f"process of its own), got {most + 1}; use --workers {most} or a "
                             "--scheduler")
    assert not (tmp_path / "out").exists()


def test_a_dry_run_of_10_18_runs_counts_them_at_once(tmp_path, capsys):
    sweep = "".join(f'"{key}" = [{", ".join(str(v) for v in range(1, 1001))}]\n'
                    for key in ("map.seed", "seed", "vehicle.sensor_range", "limits.max_steps",
                                "prognosis.particles", "estimator.guess"))
    campaign = write_inputs(tmp_path, campaign='name = "huge"\nscenario = "scenario.toml"\n'
                            f"max_runs = {10 ** 18}\n[sweep]\n{sweep}")
    t0 = time.perf_counter()
    code, out, err = cli(capsys, "campaign", campaign, "--dry-run", "--out", tmp_path / "out")
    assert code == 0 and err == ""
    assert time.perf_counter() - t0 < 5.0
    lines = out.splitlines()
    assert lines[0] == (f"campaign huge: {10 ** 18} runs (1 case x {10 ** 18} sweep points x 1 "
                        "replications)")
    assert "counted, not checked one by one" in lines[2]
    assert "sweep seed: [1, 2, 3, ..., 1000] (1000 values)" in lines
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv,says", [
    (["run"], "the following arguments are required: scenario (usage: missionsim run --help)"),
    (["campaign", "c.toml", "--workers", "x"],
     "argument --workers: expected a whole number, got 'x' (usage: missionsim campaign --help)"),
    (["nope"], "argument COMMAND: invalid choice: 'nope'"),
])
def test_a_usage_error_is_one_line(capsys, argv, says):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith("missionsim: error: ") and says in line, line


@pytest.mark.parametrize("where", ["csv", "random"])
def test_an_elevation_raster_without_a_geotiff_is_refused(tmp_path, capsys, where):
    """map.raster = "elevation" classes the heights of a GeoTIFF; on a CSV map or a random map
    it would be ignored, so it is refused with one line naming the key."""
    write_inputs(tmp_path)
    text = (tmp_path / "scenario.toml").read_text()
    if where == "random":
        text = text.replace('file = "map.csv"', "width = 12\nheight = 10")
    path = tmp_path / "s.toml"
    path.write_text(text.replace("[map]\n", '[map]\nraster = "elevation"\n', 1))
    code, _, err = cli(capsys, "run", path, "--out", tmp_path / "out")
    assert code == 2
    line = one_line(err)
    assert f"{path}: map.raster: 'elevation' reads the heights of a GeoTIFF" in line
    assert ("a CSV map (map.csv)" if where == "csv" else "a random map") in line


def test_a_signal_that_lands_in_a_finaliser_comes_again(monkeypatch):
    """Python runs a handler between any two bytecodes, a __del__ or a weak reference's callback
    included, where the raised exception is printed and dropped: there the handler has the
    signal delivered once more instead (a SIGTERM was once lost at a run's start, inside
    importlib's module-lock callback)."""
    from missionsim import interrupts

    sent = []
    monkeypatch.setattr(os, "kill", lambda pid, sig: sent.append((pid, sig)))
    monkeypatch.setattr(interrupts, "RETRY_SECONDS", 0.0)

    def __del__():  # a finaliser's frame (called here, not by the garbage collector)
        interrupts._on_sigterm(signal.SIGTERM, sys._getframe())  # must not raise here

    __del__()
    for _ in range(100):
        if sent:
            break
        time.sleep(0.01)
    assert sent == [(os.getpid(), signal.SIGTERM)]
    with pytest.raises(interrupts.Terminated):  # in plain code it raises at once
        interrupts._on_sigterm(signal.SIGTERM, sys._getframe())
    with pytest.raises(interrupts.Interrupted):
        interrupts._on_sigint(signal.SIGINT, sys._getframe())
