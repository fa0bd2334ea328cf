"""Fault injection, part 4: what missionsim writes and what it trusts on resume (issue 17).

Symbolic links never followed out of a folder, ``--force`` removing only what missionsim
wrote, one folder rule for ``run``, ``report`` and ``compare``, mission folders that cannot be
read mixed, atomic map exports and figures on a full disk, an unfinished start cleared with
``--force``, foreign runs tables, fingerprints that cover the code and not the paths, and
``[report]`` edits taken on resume.  Every probe checks the exit code, the one line, that
nothing of the user's is lost, and where the campaign goes on, the uninterrupted table.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fault_kit import (
    CAMPAIGN,
    SCENARIO,
    FullDisk,
    assert_same_table,
    cli,
    copy_folder,
    one_line,
    write_inputs,
)

import missionsim
from missionsim import outputs, plugins
from missionsim.errors import MissionsimError, ResultError


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.is_symlink()}


def _no_temp_files(folder: Path) -> None:
    assert not [p for p in folder.rglob(".*.tmp")], list(folder.rglob(".*.tmp"))


# ---- symbolic links out of a campaign folder ---------------------------------------------------

def test_a_symlinked_runs_folder_is_never_followed(fault_reference, fault_inputs, tmp_path,
                                                   capsys):
    """The probe: OUT/runs a link to a user's folder; --resume used to set the user's
    thesis.txt aside, and --force then deleted it."""
    out = copy_folder(fault_reference[0], tmp_path / "out")
    user = tmp_path / "user"
    shutil.move(out / "runs", user)  # the user's folder, holding the records and a thesis
    (user / "thesis.txt").write_text("four years")
    (out / "runs").symlink_to(user, target_is_directory=True)
    before = _snapshot(user)
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--resume", "--quiet")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}/runs: is a symbolic link; a campaign "
                             "keeps its runs in a folder of its own and never follows a link "
                             "out of it: remove the link and resume, or start over with --force "
                             "(which removes the link only)")
    assert _snapshot(user) == before and not (out / "set-aside").exists()
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--force", "--quiet")
    assert code == 0, err
    assert _snapshot(user) == before  # the link went, not what it pointed to
    assert (out / "runs").is_dir() and not (out / "runs").is_symlink()
    assert_same_table(out, fault_reference[1])


def test_set_aside_never_leaves_the_folder(fault_reference, fault_inputs, tmp_path, capsys):
    """A link inside runs/ is set aside as a link (its target stays where it is); a set-aside/
    that is a link is refused before anything moves."""
    out = copy_folder(fault_reference[0], tmp_path / "out")
    thesis = tmp_path / "thesis.txt"
    thesis.write_text("four years")
    (out / "runs" / "thesis.txt").symlink_to(thesis)
    (out / "runs" / "000003.json").unlink()
    (out / "runs" / "000003.json").symlink_to(fault_reference[0] / "runs" / "000003.json")
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--resume", "--quiet")
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 2 and all("a symbolic link, not a run record; set aside in "
                                   f"{out}/set-aside/runs/" in line for line in lines)
    assert thesis.read_text() == "four years"
    assert (out / "set-aside" / "runs" / "thesis.txt").is_symlink()
    assert_same_table(out, fault_reference[1])

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    shutil.rmtree(out / "set-aside")
    (out / "set-aside").symlink_to(elsewhere, target_is_directory=True)
    (out / "runs" / "stray.txt").write_text("a stray")
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--resume", "--quiet")
    assert code == 2
    assert f"{out}/set-aside: is a symbolic link" in one_line(err)
    assert list(elsewhere.iterdir()) == [] and (out / "runs" / "stray.txt").is_file()


def test_force_removes_only_what_missionsim_wrote(fault_reference, fault_inputs, tmp_path,
                                                  capsys):
    """--force removes a file only while .missionsim.json lists it with the digest it has: what
    missionsim wrote there, not a user's file of a name missionsim might write (before: a
    user's map.csv beside a random-map campaign and any figures/*.png went)."""
    out = copy_folder(fault_reference[0], tmp_path / "out")
    code, _, err = cli(capsys, "report", out)
    assert code == 0, err
    written = sorted(p.name for p in (out / "figures").iterdir())
    assert "campaign.png" in written
    (out / "runs" / "notes.txt").write_text("mine")
    (out / "figures" / "sketch.jpg").write_bytes(b"mine")
    (out / "figures" / "my.png").write_bytes(b"my own figure")
    (out / "map.tif").write_bytes(b"my map, a name missionsim might archive")
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--force", "--quiet")
    assert code == 0, err
    assert (out / "runs" / "notes.txt").read_text() == "mine"
    assert (out / "figures" / "sketch.jpg").read_bytes() == b"mine"
    assert (out / "figures" / "my.png").read_bytes() == b"my own figure"
    assert (out / "map.tif").read_bytes() == b"my map, a name missionsim might archive"
    assert not (out / "figures" / "campaign.png").exists()  # the report's: missionsim's own
    assert_same_table(out, fault_reference[1])


def test_force_keeps_a_page_that_is_not_missionsims(fault_reference, fault_inputs, tmp_path,
                                                   capsys):
    out = copy_folder(fault_reference[0], tmp_path / "out")
    (out / "index.html").write_text("<p>my page</p>")
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--force", "--quiet")
    assert code == 0, err
    assert (out / "index.html").read_text() == "<p>my page</p>"


# ---- an unfinished start -----------------------------------------------------------------------

@pytest.mark.parametrize("broken", ["disk full at campaign.json", "truncated campaign.json"])
def test_an_unfinished_start_is_cleared_with_force(fault_reference, fault_inputs, tmp_path, capsys,
                                                   monkeypatch, broken):
    out = tmp_path / "out"
    if broken.startswith("disk full"):
        full = FullDisk(lambda p: p.name.startswith(".campaign.json."))
        monkeypatch.setattr(outputs, "open", full, raising=False)
        code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--quiet")
        assert code == 2
        assert one_line(err) == f"missionsim: error: {out}/campaign.json: No space left on device"
        monkeypatch.undo()
        assert not (out / "campaign.json").exists()
    else:
        out = copy_folder(fault_reference[0], out)
        text = (out / "campaign.json").read_text()
        (out / "campaign.json").write_text(text[: len(text) // 2])
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--quiet")
    assert code == 2 and "exists; continue it with --resume or start over with --force" in err
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--resume", "--quiet")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}: --resume: its campaign.json is missing "
                             "or cannot be read (a start that did not finish?); start over with "
                             "--force")
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--force", "--quiet")
    assert code == 0, err
    assert_same_table(out, fault_reference[1])
    _no_temp_files(out)


def test_a_folder_missionsim_did_not_make_is_still_refused_by_force(fault_inputs, tmp_path,
                                                                    capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "campaign.json").write_text('{"mine": true}')  # no marker: not missionsim's
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--force", "--quiet")
    assert code == 2 and "--force clears only a campaign folder" in one_line(err)
    assert json.loads((out / "campaign.json").read_text()) == {"mine": True}


# ---- one rule for the folders of run, report and compare ---------------------------------------

def test_run_and_report_refuse_a_folder_of_foreign_files(fault_inputs, tmp_path, capsys):
    scenario = fault_inputs.parent / "scenario.toml"
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "index.html").write_text("<p>my page</p>")
    before = _snapshot(out)
    code, _, err = cli(capsys, "run", scenario, "--out", out)
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}: holds 'index.html' and is not a folder "
                             "missionsim made (a mission's, a campaign's or a comparison's); a "
                             "mission writes only into an empty folder or one it made: choose "
                             "another --out")
    assert _snapshot(out) == before
    # a mission folder with the user's page in it: the report never overwrites the page
    mission = tmp_path / "mission"
    assert cli(capsys, "run", scenario, "--out", mission)[0] == 0
    (mission / "index.html").write_text("<p>my page</p>")
    code, _, err = cli(capsys, "report", mission)
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {mission}/index.html: is not a page missionsim "
                             "wrote; missionsim report never overwrites it: move it away")
    assert (mission / "index.html").read_text() == "<p>my page</p>"
    assert not (mission / "figures").exists()
    (mission / "index.html").unlink()
    assert cli(capsys, "report", mission)[0] == 0
    assert cli(capsys, "report", mission)[0] == 0  # its own page: replaced
    for command in ("run", "report", "compare"):  # the help says the rule
        with pytest.raises(SystemExit):
            missionsim.cli.main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "refused" in text, command


def test_report_never_writes_through_a_linked_figures_folder(fault_inputs, tmp_path, capsys):
    mission = tmp_path / "mission"
    assert cli(capsys, "run", fault_inputs.parent / "scenario.toml", "--out", mission)[0] == 0
    user = tmp_path / "user"
    user.mkdir()
    (mission / "figures").symlink_to(user, target_is_directory=True)
    code, _, err = cli(capsys, "report", mission)
    assert code == 2 and f"{mission}/figures: is a link or a file" in one_line(err)
    assert list(user.iterdir()) == []


# ---- mission folders are never read mixed ------------------------------------------------------

def test_a_failed_overwrite_of_a_mission_folder_is_never_loaded(fault_inputs, tmp_path, capsys,
                                                                monkeypatch):
    """The probe: a full disk at summary.json leaves the new steps.parquet beside the old
    summary; load, report and compare refuse the pair."""
    scenario = fault_inputs.parent / "scenario.toml"
    out = tmp_path / "out"
    assert cli(capsys, "run", scenario, "--out", out)[0] == 0
    old_summary = (out / "summary.json").read_bytes()
    monkeypatch.setattr(outputs, "open", FullDisk(lambda p: p.name.startswith(".summary.json.")),
                        raising=False)
    code, _, err = cli(capsys, "run", scenario, "--out", out, "--seed", "3")
    monkeypatch.undo()
    assert code == 2
    assert one_line(err) == f"missionsim: error: {out}/summary.json: No space left on device"
    assert (out / "summary.json").read_bytes() == old_summary
    _no_temp_files(out)
    with pytest.raises(MissionsimError, match="steps.parquet: is not the file summary.json was "
                       "written with"):
        missionsim.load(out)
    for argv in (["report", out], ["compare", out, out, "--out", tmp_path / "cmp"]):
        code, _, err = cli(capsys, *argv)
        assert code == 2 and f"{out}/steps.parquet: is not the file summary.json" in one_line(err)
    assert cli(capsys, "run", scenario, "--out", out, "--seed", "3")[0] == 0  # runs again
    assert missionsim.load(out).summary["seed"] == 3


# ---- atomic map exports and figures on a full disk ---------------------------------------------

def _export(capsys, scenario: Path, target: Path) -> tuple[int, str, str]:
    return cli(capsys, "map", "export", scenario, target, "--force")


@pytest.mark.parametrize("suffix", [".csv", ".tif"])
def test_map_export_on_a_full_disk_keeps_the_old_map(fault_inputs, tmp_path, capsys, monkeypatch,
                                                     suffix):
    """ENOSPC half-way through the CSV; a GeoTIFF that GDAL leaves at 4 KiB without an error
    (what a full disk did): one line, exit 2, the user's map as it was, no temp file."""
    from missionsim.world import grid as grid_module
    from missionsim.world import raster

    scenario = fault_inputs.parent / "scenario.toml"
    target = tmp_path / f"map{suffix}"
    assert _export(capsys, scenario, target)[0] == 0
    old = target.read_bytes()
    bigger = tmp_path / "random.toml"  # another map: a random draw
    bigger.write_text('name = "r"\nseed = 4\n[map]\nwidth = 30\nheight = 20\n'
                      '[vehicle]\nstart = [0, 0]\ngoal = [30, 20]\n')

    if suffix == ".csv":
        def short_write(grid, path):
            Path(path).write_text("0.5,0.5\n")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        monkeypatch.setattr(grid_module, "write_csv_grid", short_write)
    else:
        write = raster.write_geotiff_grid

        def short_write(grid, path, *georef):
            write(grid, path, *georef)
            with open(path, "r+b") as fh:
                fh.truncate(4096)
        monkeypatch.setattr(raster, "write_geotiff_grid", short_write)
    code, stdout, err = _export(capsys, bigger, target)
    assert code == 2 and "wrote" not in stdout
    line = one_line(err)
    assert line.startswith(f"missionsim: error: {target}: cannot write: ")
    assert ("No space left on device" if suffix == ".csv" else "read") in line
    assert target.read_bytes() == old
    _no_temp_files(tmp_path)
    monkeypatch.undo()
    assert _export(capsys, bigger, target)[0] == 0
    from missionsim.config import load_scenario
    from missionsim.world.grid import grid_for

    written = load_scenario({"map": {"file": str(target)}, "vehicle": {"start": [0, 0],
                                                                      "goal": [30, 20]}})
    np.testing.assert_array_equal(grid_for(written).terrain,
                                  grid_for(load_scenario(bigger)).terrain)


@pytest.fixture
def full_tmpfs(tmp_path):
    """A 64 KiB tmpfs (a real full disk), where this process may mount one (root)."""
    mount = tmp_path / "small"
    mount.mkdir()
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)],
                              capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired) as e:
        pytest.skip(f"cannot mount a tmpfs here ({e}); the injected full disks still run")
    if done.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root?); the injected full disks still run")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, timeout=10)


@pytest.mark.parametrize("suffix", [".tif", ".csv"])
def test_map_export_onto_a_real_full_disk(full_tmpfs, tmp_path, capsys, suffix):
    """A 200 x 200 map (320 KB as float64) onto a 64 KiB tmpfs: GDAL's own writes included."""
    scenario = tmp_path / "big.toml"
    scenario.write_text('name = "big"\nseed = 2\n[map]\nwidth = 200\nheight = 200\n'
                        '[vehicle]\nstart = [0, 0]\ngoal = [200, 200]\n')
    target = full_tmpfs / f"map{suffix}"
    target.write_bytes(b"the user's map")
    code, stdout, err = _export(capsys, scenario, target)
    assert code == 2 and "wrote" not in stdout
    assert one_line(err).startswith(f"missionsim: error: {target}: cannot write: ")
    assert target.read_bytes() == b"the user's map"
    assert sorted(p.name for p in full_tmpfs.iterdir()) == [target.name]


def test_a_full_disk_in_report_names_the_figure_and_leaves_no_partial_png(
        fault_inputs, tmp_path, capsys, monkeypatch):
    from matplotlib.figure import Figure

    out = tmp_path / "mission"
    assert cli(capsys, "run", fault_inputs.parent / "scenario.toml", "--out", out)[0] == 0
    save = Figure.savefig

    def full(self, fname, *args, **kwargs):
        Path(fname).write_bytes(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(Figure, "savefig", full)
    code, _, err = cli(capsys, "report", out)
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}/figures/mission.png: No space left on "
                             "device")
    assert list((out / "figures").iterdir()) == [] and not (out / "index.html").exists()
    monkeypatch.setattr(Figure, "savefig", save)
    assert cli(capsys, "report", out)[0] == 0
    assert (out / "figures" / "mission.png").read_bytes()[:4] == b"\x89PNG"


# ---- foreign or broken runs tables ------------------------------------------------------------

@pytest.mark.parametrize("table", [
    pd.DataFrame({"a": [1, 2], "b": ["x", "y"]}),
    "has no column 'status'",
])
def test_a_foreign_runs_table_is_one_line_in_report_compare_and_load(fault_reference, tmp_path,
                                                                     capsys, table):
    out = copy_folder(fault_reference[0], tmp_path / "out")
    if isinstance(table, str):
        pd.read_parquet(out / "runs.parquet").drop(columns=["status"]).to_parquet(
            out / "runs.parquet")
        says = table
    else:
        table.to_parquet(out / "runs.parquet")
        says = "has no column 'case'"
    for argv in (["report", out], ["compare", out, fault_reference[0], "--out", tmp_path / "c"]):
        code, _, err = cli(capsys, *argv)
        assert code == 2
        line = one_line(err)
        assert line.startswith(f"missionsim: error: {out}/runs.parquet: {says}; not a runs "
                               "table of missionsim's"), line
    with pytest.raises(ResultError, match=f"runs.parquet: {says}"):
        missionsim.load(out)


# ---- fingerprints: the code, not the paths -----------------------------------------------------

OBSERVER = '''\
"""An observer written for the test: one column."""
from missionsim.hookspecs import hookimpl


@hookimpl
def missionsim_mission_finished(mission, summary):
    return {"edited_column": VALUE}
'''

COMPONENT = '''\
"""A terrain estimator written for the test."""
from missionsim.hookspecs import hookimpl
from missionsim.world.estimators import FixedGuess


class Guess(FixedGuess):
    name = "edited_guess"
    GUESS = VALUE


@hookimpl
def missionsim_register_terrain_estimators(register):
    register("edited_guess", Guess)
'''


@pytest.fixture
def edited_plugin(tmp_path, monkeypatch):
    """``edited_plugin`` (an observer) and ``edited_component`` (an estimator) written into
    tmp_path and loaded through MISSIONSIM_PLUGINS here and in the workers; a campaign of two
    runs that uses both."""
    folder = tmp_path / "plugins"
    folder.mkdir()
    modules = {"observer": folder / "edited_plugin.py", "component": folder / "edited_component.py"}
    modules["observer"].write_text(OBSERVER.replace("VALUE", "1"))
    modules["component"].write_text(COMPONENT.replace("VALUE", "1"))
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(folder),
                                                      os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "edited_component,edited_plugin")
    plugins.reset()
    path = write_inputs(tmp_path / "inputs", campaign=CAMPAIGN.replace("replications = 4",
                                                                       "replications = 1"),
                        scenario=SCENARIO + '[estimator]\nmethod = "edited_guess"\n')
    yield path, modules
    plugins.reset()
    for name in ("edited_plugin", "edited_component"):
        sys.modules.pop(name, None)


def test_a_plugin_edited_or_dropped_between_start_and_resume_is_refused(edited_plugin, tmp_path,
                                                                        capsys, monkeypatch):
    path, modules = edited_plugin
    out = tmp_path / "out"
    code, _, err = cli(capsys, "campaign", path, "--out", out, "--quiet", "--workers", "1")
    assert code == 0, err
    assert pd.read_parquet(out / "runs.parquet").edited_column.tolist() == [1, 1]
    (out / "runs" / "000001.json").unlink()  # a run still to do
    refused = (f"missionsim: error: {out}: --resume: the folder holds another campaign: "
               "{}; start over with --force or choose another --out")
    for kind, template in (("observer", OBSERVER), ("component", COMPONENT)):
        modules[kind].write_text(template.replace("VALUE", "2"))  # the model changed
        code, _, err = cli(capsys, "campaign", path, "--out", out, "--resume", "--quiet")
        assert code == 2
        assert one_line(err) == refused.format(f"the source of module {modules[kind].stem} "
                                               "changed since it was started")
        modules[kind].write_text(template.replace("VALUE", "1"))  # as it was
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "edited_component")  # the observer dropped
    plugins.reset()
    code, _, err = cli(capsys, "campaign", path, "--out", out, "--resume", "--quiet")
    assert code == 2
    assert one_line(err) == refused.format("the plugin edited_plugin is no longer loaded")
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "edited_component,edited_plugin")
    plugins.reset()
    code, stdout, err = cli(capsys, "campaign", path, "--out", out, "--resume", "--quiet")
    assert code == 0 and err == "" and "(1 runs run now)" in stdout
    assert pd.read_parquet(out / "runs.parquet").edited_column.tolist() == [1, 1]


def test_the_code_table_names_each_module_that_is_not_a_release(edited_plugin):
    from missionsim.campaign import load_campaign
    from missionsim.outputs import file_digest

    path, modules = edited_plugin
    code = load_campaign(path).code
    assert code["plugin edited_plugin"] == code["plugin edited_component"] == "module"
    assert code["module edited_plugin"] == file_digest(modules["observer"])
    assert code["module edited_component"] == file_digest(modules["component"])
    assert code["plugin missionsim.health.paris"] == "built-in"
    # missionsim itself is installed editable here: its component modules are hashed too,
    # an installed release (pluggy, numpy) is named by its version and never hashed
    assert all(not key.startswith(("module pluggy", "module numpy")) for key in code)
    pm = plugins.registry().pm
    for plugin, dist in pm.list_plugin_distinfo():  # entry points: distribution and version
        assert code[f"plugin {pm.get_name(plugin)}"] == f"{dist.project_name} {dist.version}"


def test_a_changed_code_table_is_named_in_one_phrase():
    from missionsim.campaign.code import changed_code

    start = {"module a": "1" * 64, "plugin a": "module", "plugin ukf": "missionsim-ukf 0.1.0"}
    assert changed_code(start, dict(start)) is None
    assert changed_code(start, {**start, "plugin ukf": "missionsim-ukf 0.2.0"}) == (
        "the plugin ukf changed from missionsim-ukf 0.1.0 to missionsim-ukf 0.2.0")
    assert changed_code(start, {**start, "plugin b": "module"}) == (
        "the plugin b was not loaded when it was started")
    dropped = {k: v for k, v in start.items() if not k.endswith(" a")}
    assert changed_code(start, dropped) == "the plugin a is no longer loaded"  # plugins first
    assert changed_code(start, {**start, "module a": "2" * 64}) == (
        "the source of module a changed since it was started")


def test_a_moved_project_folder_still_resumes(fault_reference, tmp_path, capsys):
    """Inputs and output moved together: paths are fingerprinted by their content."""
    project = tmp_path / "project"
    write_inputs(project)
    copy_folder(fault_reference[0], project / "out")
    moved = tmp_path / "moved"
    project.rename(moved)  # the reference campaign ran from yet another folder
    (moved / "out" / "runs" / "000002.json").unlink()
    code, stdout, err = cli(capsys, "campaign", moved / "campaign.toml", "--out", moved / "out",
                            "--resume", "--quiet")
    assert code == 0 and err == "", err
    assert "(1 runs run now)" in stdout
    assert_same_table(moved / "out", fault_reference[1])


def test_report_edits_after_the_start_are_taken_on_resume(fault_reference, tmp_path, capsys):
    inputs = write_inputs(tmp_path / "inputs", campaign=CAMPAIGN + textwrap.dedent("""\
        [report]
        baseline = "time"
        """))
    out = copy_folder(fault_reference[0], tmp_path / "out")
    assert json.loads((out / "campaign.json").read_text())["report"]["baseline"] is None
    code, stdout, err = cli(capsys, "campaign", inputs, "--out", out, "--resume", "--quiet")
    assert code == 0
    assert one_line(err) == (f"missionsim: {out}/campaign.json: [report] changed since the "
                             "campaign was started; the report uses the new settings (they "
                             "change no run)")
    assert "(0 runs run now)" in stdout
    assert json.loads((out / "campaign.json").read_text())["report"]["baseline"] == "time"
    assert_same_table(out, fault_reference[1])
    assert cli(capsys, "report", out)[0] == 0
    assert set(pd.read_csv(out / "paired.csv").baseline) == {"time"}
    code, _, err = cli(capsys, "campaign", inputs, "--out", out, "--resume", "--quiet")
    assert code == 0 and err == ""  # said once
