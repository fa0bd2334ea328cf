"""Fault injection, part 2: output folders (safe deletion, files in the way, folders that
cannot be written, a full disk, names that cannot be folders).

Every probe: the exit code, the one line it prints, nothing of the user's lost, and (where the
campaign can go on) a final table identical to an uninterrupted run.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest
from fault_kit import (
    SCENARIO,
    FullDisk,
    assert_same_table,
    cli,
    copy_folder,
    env,
    one_line,
    write_inputs,
)

from missionsim import outputs
from missionsim.campaign.store import OWNED


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


# ---- safe deletion ----------------------------------------------------------------------------

def test_force_never_clears_a_folder_that_is_not_a_campaigns(tmp_path, capsys, monkeypatch):
    """The probe: a folder of the user's whose names match a campaign's own files."""
    folder = tmp_path / "work"
    write_inputs(folder)
    (folder / "figures").mkdir()
    (folder / "figures" / "plot.png").write_bytes(b"\x89PNG mine")
    (folder / "index.html").write_text("<p>mine</p>")
    (folder / "notes.txt").write_text("mine")
    before = _snapshot(folder)
    monkeypatch.chdir(folder)
    code, _, err = cli(capsys, "campaign", "campaign.toml", "--out", ".", "--force", "--quiet")
    assert code == 2
    assert "--force clears only a campaign folder" in one_line(err)
    assert _snapshot(folder) == before


def test_force_never_clears_a_campaigns_own_inputs(fault_reference, tmp_path, capsys):
    out = copy_folder(fault_reference[0], tmp_path / "out")
    (out / "map.csv").write_text((fault_reference[0].parent / "map.csv").read_text())
    before = _snapshot(out)
    # the copies in the folder are a campaign of their own: campaign.toml reads scenario.toml
    code, _, err = cli(capsys, "campaign", out / "campaign.toml", "--out", out, "--force",
                       "--quiet")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}: --out would overwrite "
                             f"{out / 'campaign.toml'}, which this campaign reads; choose "
                             "another --out")
    assert _snapshot(out) == before


def test_force_clears_only_a_campaigns_own_files(fault_reference, fault_inputs, tmp_path, capsys):
    out = copy_folder(fault_reference[0], tmp_path / "out")
    (out / "mine.txt").write_text("mine")
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--force", "--quiet")
    assert code == 0, err
    assert (out / "mine.txt").read_text() == "mine"
    assert {p.name for p in out.iterdir()} <= {*OWNED, "mine.txt"}
    assert_same_table(out, fault_reference[1])


def test_run_overwrites_only_a_missions_files(fault_inputs, tmp_path, capsys):
    scenario = fault_inputs.parent / "scenario.toml"
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"mine": true}')
    code, _, err = cli(capsys, "run", scenario, "--out", out)
    assert code == 2
    assert "holds summary.json, which is not a mission's" in one_line(err)
    assert json.loads((out / "summary.json").read_text()) == {"mine": True}
    (out / "summary.json").unlink()
    assert cli(capsys, "run", scenario, "--out", out)[0] == 0
    assert cli(capsys, "run", scenario, "--out", out, "--seed", "3")[0] == 0  # its own: fine
    assert json.loads((out / "summary.json").read_text())["seed"] == 3


# ---- files in the way -------------------------------------------------------------------------

def test_out_is_a_file(fault_inputs, tmp_path, capsys):
    out = tmp_path / "out"
    out.write_text("mine")
    for argv in (["run", fault_inputs.parent / "scenario.toml"],
                 ["campaign", fault_inputs, "--quiet"]):
        code, _, err = cli(capsys, *argv, "--out", out)
        assert code == 2
        assert one_line(err) == (f"missionsim: error: {out}: exists and is not a folder; choose "
                                 "another --out")
    assert out.read_text() == "mine"


def test_reports_is_a_file(fault_inputs, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("reports").write_text("mine")
    for argv, name in ((["run", fault_inputs.parent / "scenario.toml"], "faulty"),
                       (["campaign", fault_inputs, "--quiet"], "faulty")):
        code, _, err = cli(capsys, *argv)
        assert code == 2
        assert one_line(err) == (f"missionsim: error: reports/{name}: cannot create the folder: "
                                 "reports is a file, not a folder; choose another --out")
    assert Path("reports").read_text() == "mine"


def test_runs_is_a_file(fault_reference, fault_inputs, tmp_path, capsys):
    out = copy_folder(fault_reference[0], tmp_path / "out")
    for p in (out / "runs").iterdir():
        p.unlink()
    (out / "runs").rmdir()
    (out / "runs").write_text("mine")
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--resume", "--quiet")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}/runs: is not a folder, and a campaign "
                             "keeps its runs there; move it away and resume, or start over "
                             "with --force")
    assert (out / "runs").read_text() == "mine"


# ---- folders that cannot be written -----------------------------------------------------------

#: Run the command line as ``nobody`` when started as root: import what it needs as root
#: (the interpreter may live where nobody may not read), then drop to nobody's ids.
AS_NOBODY = textwrap.dedent("""\
    import os, sys
    import missionsim.cli, missionsim.campaign, missionsim.outputs, missionsim.report
    import missionsim.campaign.executors, missionsim.kernel.mission, missionsim.world.grid
    import missionsim.health.paris_kernels  # compiled on demand: its cache is root's to write
    import rich.console, rich.table, rich.progress, rich.live, pyarrow.parquet
    import encodings.utf_8_sig, multiprocessing.connection, multiprocessing.popen_fork
    import multiprocessing.context, socket, json, fcntl, tomllib
    from missionsim import plugins
    from missionsim.kernel import mission
    plugins.registry()
    if "NOBODY_CACHE" in os.environ:  # numba's cache folder for nobody (after root's imports)
        os.environ["NUMBA_CACHE_DIR"] = os.environ.pop("NOBODY_CACHE")
    run = mission.run_mission
    def watched(*a, **k):
        print("MISSION RAN", flush=True)
        return run(*a, **k)
    mission.run_mission = watched
    if os.geteuid() == 0:
        os.setgroups([])
        os.setgid(65534)
        os.setuid(65534)
    sys.exit(missionsim.cli.main(sys.argv[1:]))
    """)


@pytest.fixture
def read_only(tmp_path):
    """A folder the command line cannot write (as ``nobody`` when the tests run as root)."""
    folder = Path(tempfile.mkdtemp(prefix="missionsim-ro-"))  # not under pytest's own, 0700
    try:
        fault_inputs = write_inputs(folder / "in")
        for p in [folder, *folder.rglob("*")]:
            p.chmod(0o755 if p.is_dir() else 0o644)
        out = folder / "out"
        out.mkdir()
        out.chmod(0o555)
        probe = subprocess.run([sys.executable, "-c", AS_NOBODY, "--version"],
                               capture_output=True, text=True, env=env(), cwd=folder)
        if "usage" not in probe.stderr + probe.stdout and probe.returncode != 0:
            pytest.skip("cannot run the command line as a user without write permission "
                        f"(as root: cannot drop to nobody): {probe.stderr.strip()[-200:]}")
        yield fault_inputs, out
    finally:
        for p in [folder, *folder.rglob("*")]:
            if p.is_dir():
                p.chmod(0o755)
        shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.parametrize("command", ["run", "campaign"])
def test_a_read_only_folder_is_one_line_before_any_mission(read_only, command):
    fault_inputs, out = read_only
    target = fault_inputs.parent / "scenario.toml" if command == "run" else fault_inputs
    cache = fault_inputs.parent.parent / "numba"  # numba may keep its kernels: only the folder
    cache.mkdir()
    cache.chmod(0o777)
    proc = subprocess.run([sys.executable, "-c", AS_NOBODY, command, str(target), "--out",
                           str(out)], capture_output=True, text=True,
                          env=env(NOBODY_CACHE=str(cache)),
                          cwd=fault_inputs.parent, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert one_line(proc.stderr) == f"missionsim: error: {out}/.missionsim.lock: Permission denied"
    assert "MISSION RAN" not in proc.stdout
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("command", ["run", "campaign"])
def test_no_folder_for_the_compiled_kernels_is_one_line_before_anything(read_only, command):
    """nobody, with no home, may write neither the kernels' __pycache__ nor a user cache: one
    line naming NUMBA_CACHE_DIR, exit 2, no mission, nothing written; not numba's "cannot
    cache function" traceback at a kernel's first use."""
    fault_inputs, out = read_only
    out.chmod(0o777)  # the output folder is writable: the cache is the only problem
    target = fault_inputs.parent / "scenario.toml" if command == "run" else fault_inputs
    environ = {k: v for k, v in env(HOME="/nonexistent").items()
               if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    proc = subprocess.run([sys.executable, "-c", AS_NOBODY, command, str(target), "--out",
                           str(out)], capture_output=True, text=True, env=environ,
                          cwd=fault_inputs.parent, timeout=120)
    assert proc.returncode == 2, proc.stderr
    line = one_line(proc.stderr)
    assert line.startswith("missionsim: error: numba cannot keep the compiled kernels: none of "
                           ), line
    assert line.endswith("set NUMBA_CACHE_DIR to a folder this user can write"), line
    assert "MISSION RAN" not in proc.stdout
    assert list(out.iterdir()) == []


def test_an_unwritable_folder_fails_before_the_mission(fault_inputs, tmp_path, capsys, monkeypatch):
    """The same, in this process (whoever runs the tests): the folder refuses the lock file."""
    from missionsim import lock
    from missionsim.kernel import mission

    out = tmp_path / "out"
    real_open = os.open

    def refuse(path, *args, **kwargs):
        if str(path).endswith(lock.LOCK_NAME):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, *args, **kwargs)
    monkeypatch.setattr(lock.os, "open", refuse)
    monkeypatch.setattr(mission, "run_mission", lambda *a, **k: pytest.fail("the mission ran"))
    code, _, err = cli(capsys, "run", fault_inputs.parent / "scenario.toml", "--out", out)
    assert code == 2
    assert one_line(err) == f"missionsim: error: {out}/.missionsim.lock: Permission denied"


# ---- a full disk ------------------------------------------------------------------------------

def test_a_full_disk_during_a_campaign_then_resume(fault_reference, fault_inputs, tmp_path, capsys,
                                                   monkeypatch):
    out = tmp_path / "out"
    monkeypatch.setattr(outputs, "open", FullDisk(lambda p: p.parent.name == "runs", after=3),
                        raising=False)
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--quiet", "--workers", "1")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}/runs/000003.json: No space left on "
                             "device")
    assert sorted(p.name for p in (out / "runs").iterdir()) == [f"{i:06d}.json"
                                                                 for i in range(3)]  # no temp
    monkeypatch.undo()  # space again
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--quiet", "--resume")
    assert code == 0 and err == ""
    assert_same_table(out, fault_reference[1])


def test_a_full_disk_when_a_mission_is_written(fault_inputs, tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    monkeypatch.setattr(outputs, "open", FullDisk(lambda p: "summary.json" in p.name),
                        raising=False)
    code, stdout, err = cli(capsys, "run", fault_inputs.parent / "scenario.toml", "--out", out)
    assert code == 2
    assert one_line(err) == f"missionsim: error: {out}/summary.json: No space left on device"
    assert sorted(p.name for p in out.iterdir()) == ["plans.parquet", "steps.parquet"]


# ---- names that cannot be folders -------------------------------------------------------------

@pytest.mark.parametrize("name,says", [
    ("a\\u0000b", "must not contain a control character ('\\x00')"),
    ("two\\nlines", "must not contain a control character ('\\n')"),
    ("x" * 300, "must be at most 255 bytes long (it becomes a folder name), got 300"),
])
def test_a_name_that_cannot_be_a_folder(tmp_path, capsys, name, says):
    folder = tmp_path / "in"
    write_inputs(folder)
    scenario = folder / "named.toml"
    scenario.write_text(SCENARIO.replace('name = "faulty"', f'name = "{name}"'))
    campaign = folder / "named-campaign.toml"
    campaign.write_text((folder / "campaign.toml").read_text().replace(
        'name = "faulty"', f'name = "{name}"'))
    for argv in (["run", scenario], ["campaign", campaign]):
        code, _, err = cli(capsys, *argv)
        assert code == 2
        line = one_line(err)
        assert line.startswith(f"missionsim: error: {argv[1]}: name: ") and says in line
    assert not (tmp_path / "reports").exists()
