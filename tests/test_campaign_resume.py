"""Durability: a campaign killed with SIGKILL or interrupted with Ctrl-C resumes to the rows of an
uninterrupted one, every run exactly once; existing directories are never overwritten."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
from campaign_kit import ROOT, TESTS, assert_same_rows, write_campaign

import missionsim
from missionsim.campaign import execute_campaign
from missionsim.cli import main
from missionsim.errors import MissionsimError

BODY = ('[[case]]\nname = "time"\n"cost.w_time" = 1.0\n'
        '[[case]]\nname = "weighted"\n"cost.w_time" = 0.2\n"cost.w_terrain" = 0.3\n'
        '"cost.w_prognosis" = 0.5\n')
N_RUNS = 2 * 50


@pytest.fixture(scope="module")
def slow_campaign(tmp_path_factory):
    """100 small missions (about 1 s with 2 workers) and their uninterrupted rows."""
    folder = tmp_path_factory.mktemp("slow")
    path = write_campaign(folder, BODY, replications=50, maps=50, seed=3)
    reference = missionsim.run_campaign(path, workers=2, out=folder / "reference",
                                        progress="quiet")
    return path, reference


def _start(path, out, *extra):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(TESTS)])}
    return subprocess.Popen([sys.executable, "-m", "missionsim", "campaign", str(path), "--out",
                             str(out), "--workers", "2", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_runs(out, at_least, proc, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        runs = out / "runs"
        if runs.is_dir() and sum(1 for p in runs.iterdir() if p.suffix == ".json") >= at_least:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise AssertionError("the campaign wrote no runs in time")


def _run_files(out):
    return sorted(p.name for p in (out / "runs").iterdir())


def test_sigkill_then_resume_equals_an_uninterrupted_campaign(slow_campaign, tmp_path):
    path, reference = slow_campaign
    out = tmp_path / "out"
    proc = _start(path, out, "--quiet")
    _wait_for_runs(out, 8, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    done_before = len(_run_files(out))
    assert 8 <= done_before < N_RUNS, "the campaign finished before it was killed"
    assert not (out / "runs.parquet").exists()
    time.sleep(0.3)  # its workers notice that the campaign is gone and exit
    resumed = _start(path, out, "--resume")
    stdout, stderr = resumed.communicate(timeout=120)
    assert resumed.returncode == 0, stderr
    assert "resuming:" in stderr and f"{N_RUNS}/{N_RUNS} runs" in stderr  # plain progress lines
    # the summary table (a long folder path wraps: an xdist worker's tmp_path is longer)
    assert "weighted" in stdout and "runs.parquet" in stdout.replace("\n", "")
    files = _run_files(out)
    assert files == [f"{i:06d}.json" for i in range(N_RUNS)]  # every run once, no temp files
    runs = pd.read_parquet(out / "runs.parquet")
    assert runs.run.is_unique and len(runs) == N_RUNS
    assert_same_rows(runs, reference)


def test_ctrl_c_leaves_a_resumable_directory(slow_campaign, tmp_path):
    path, reference = slow_campaign
    out = tmp_path / "out"
    proc = _start(path, out, "--quiet")
    _wait_for_runs(out, 5, proc)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr
    assert "--resume" in stderr and "Traceback" not in stderr
    assert len(_run_files(out)) < N_RUNS
    done = execute_campaign(path, workers=2, out=out, resume=True, progress="quiet")
    assert 0 < done.ran < N_RUNS
    assert_same_rows(done.runs, reference)


def test_an_existing_directory_needs_resume_or_force(tmp_path, capsys):
    path = write_campaign(tmp_path, BODY, replications=2, maps=2)
    out = tmp_path / "out"
    (out / "mine").mkdir(parents=True)
    (out / "mine" / "notes.txt").write_text("keep me")
    assert main(["campaign", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "--force" in err and len(err.strip().splitlines()) == 1
    # --force clears only a campaign folder: this one is not
    assert main(["campaign", str(path), "--out", str(out), "--quiet", "--force"]) == 2
    assert "campaign manifest" in capsys.readouterr().err
    (out / "mine" / "notes.txt").unlink()
    (out / "mine").rmdir()
    first = execute_campaign(path, workers=1, out=out, progress="quiet")
    assert first.ran == 4
    (out / "mine").mkdir()
    (out / "mine" / "notes.txt").write_text("keep me")
    again = execute_campaign(path, workers=1, out=out, force=True, progress="quiet")
    assert again.ran == 4
    assert (out / "mine" / "notes.txt").read_text() == "keep me"  # --force clears only its own
    again = execute_campaign(path, workers=1, out=out, resume=True, progress="quiet")
    assert again.ran == 0
    assert_same_rows(again.runs, first.runs)
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["runs"] == 4 and manifest["name"] == "camp"


def test_resume_refuses_another_campaign(tmp_path, capsys):
    path = write_campaign(tmp_path, BODY, replications=2, maps=2)
    out = tmp_path / "out"
    execute_campaign(path, workers=1, out=out, progress="quiet")
    write_campaign(tmp_path, BODY, replications=3, maps=2)  # the same file, one more replication
    assert main(["campaign", str(path), "--out", str(out), "--resume"]) == 2
    assert "another campaign" in capsys.readouterr().err
    with pytest.raises(MissionsimError, match="exclude each other"):
        execute_campaign(path, out=out, resume=True, force=True)


def test_resume_retries_failed_runs(tmp_path, monkeypatch):
    from missionsim import plugins

    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_test_plugins")
    plugins.reset()
    try:
        body = BODY + '[[case]]\nname = "raises"\n"cost.method" = "raise_in_run"\n'
        path = write_campaign(tmp_path, body, replications=2, maps=2)
        first = execute_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")
        assert first.failed == 2
        again = execute_campaign(path, workers=1, out=tmp_path / "out", resume=True,
                                 progress="quiet")
        assert again.ran == 2 and again.failed == 2
    finally:
        plugins.reset()
