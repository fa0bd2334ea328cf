"""Helpers of the fault-injection tests (tests/test_faults_*.py): a small campaign on a map file,
its uninterrupted reference folder, the command line in and out of process, and the check that
a failure is one line."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
from campaign_kit import ROOT, TESTS, assert_same_rows

from missionsim.cli import main

#: A 10x8 map with a few obstacles (row j = 0 first).
MAP_CSV = "\n".join(",".join("1.0" if (i * 7 + j * 3) % 11 == 0 and (i, j) not in
                             ((0, 0), (9, 7)) else f"{0.1 + 0.08 * ((i + 2 * j) % 9):.2f}"
                             for i in range(10)) for j in range(8)) + "\n"

SCENARIO = """\
name = "faulty"
seed = 1
[map]
file = "map.csv"
[vehicle]
start = [0, 0]
goal = [10, 8]
sensor_range = 3
[fault]
critical = 10000.0
"""

CAMPAIGN = """\
name = "faulty"
scenario = "scenario.toml"
seed = 5
replications = 4
[[case]]
name = "time"
"cost.w_time" = 1.0
[[case]]
name = "weighted"
"cost.w_time" = 0.2
"cost.w_terrain" = 0.3
"cost.w_prognosis" = 0.5
"""
N_RUNS = 8


def write_inputs(folder: Path, campaign: str = CAMPAIGN, scenario: str = SCENARIO) -> Path:
    """campaign.toml, scenario.toml and map.csv in ``folder``; the campaign file's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "map.csv").write_text(MAP_CSV)
    (folder / "scenario.toml").write_text(scenario)
    path = folder / "campaign.toml"
    path.write_text(campaign)
    return path


def env(**extra: str) -> dict[str, str]:
    """The environment of a subprocess that imports this checkout and the test plugins."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(TESTS)]), **extra}


def run_cli(*argv: str, driver: list[str] | None = None, timeout: float = 120,
            cwd: Path | None = None, **extra: str) -> subprocess.CompletedProcess:
    """``python -m missionsim ARGV`` (or ``python tests/fault_driver.py DRIVER ARGV``)."""
    head = [sys.executable, str(TESTS / "fault_driver.py"), *driver] if driver is not None \
        else [sys.executable, "-m", "missionsim"]
    return subprocess.run([*head, *argv], capture_output=True, text=True, timeout=timeout,
                          env=env(**extra), cwd=cwd)


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    """The command line in this process: exit code, stdout, stderr."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def resume(capsys, path: Path, out: Path) -> tuple[int, str, str]:
    """``missionsim campaign PATH --out OUT --resume --quiet`` in this process (:func:`cli`)."""
    return cli(capsys, "campaign", path, "--out", out, "--resume", "--quiet")


def entries(folder: Path) -> list[str]:
    """The names in ``folder``, sorted ([] when it is not a folder)."""
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


def shard_campaign(point: str, path: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    """``missionsim campaign PATH --out OUT --workers 2 --quiet EXTRA`` through
    tests/shard_driver.py, killed at ``point`` ("none": not killed)."""
    return subprocess.run([sys.executable, str(TESTS / "shard_driver.py"), point, "campaign",
                           str(path), "--out", str(out), "--workers", "2", "--quiet", *extra],
                          capture_output=True, text=True, timeout=180, env=env())


def one_line(err: str) -> str:
    """The one line of a failure on stderr (and no traceback)."""
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("missionsim: "), err
    return lines[0]


def copy_folder(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def assert_same_table(out: Path, reference: pd.DataFrame) -> None:
    """``out/runs.parquet`` holds exactly the reference rows (wall times aside)."""
    assert_same_rows(pd.read_parquet(out / "runs.parquet"), reference)


class FullDisk:
    """``open`` for missionsim.outputs whose file writes fail with ENOSPC once ``after`` files
    matching ``where`` were written."""

    def __init__(self, where, after: int = 0) -> None:
        self.where = where
        self.left = after

    def __call__(self, path, *args, **kwargs):
        fh = open(path, *args, **kwargs)
        if not self.where(Path(path)):
            return fh
        if self.left > 0:
            self.left -= 1
            return fh

        def write(_data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        fh.write = write
        return fh
