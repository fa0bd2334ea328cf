"""The command line: outputs of `missionsim run`, and one clear line with exit 2 for bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from missionsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper" / "s4_weighted.toml"
SUMMARY_KEYS = {"name", "seed", "outcome", "path_length", "mission_time", "travel_steps",
                "terrain_cost", "fault_eom_mean", "fault_eom_var", "fault_eom_true", "replans",
                "infeasible_replans", "wall_time_s", "config"}
STEP_COLUMNS = ["t", "x", "y", "speed", "terrain", "load", "fault_true", "measurement",
                "fault_mean", "fault_var"]
PLAN_COLUMNS = ["t", "x", "y", "target_x", "target_y", "exec_x", "exec_y", "speed", "candidates",
                "feasible", "cost", "plan_time", "plan_terrain", "plan_fvar", "plan_fault_mean",
                "plan_fault_var", "plan_rul"]


def test_run_writes_the_three_files(tmp_path, capsys):
    assert main(["run", str(PAPER), "--out", str(tmp_path), "--seed", "5"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["seed"] == 5 and summary["outcome"] == "goal_reached"
    assert summary["config"]["cost"]["w_prognosis"] == 0.5
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    plans = pd.read_parquet(tmp_path / "plans.parquet")
    assert list(steps.columns) == STEP_COLUMNS
    assert list(plans.columns)[: len(PLAN_COLUMNS)] == PLAN_COLUMNS
    assert len(steps) == summary["travel_steps"] + 1  # ticks 0..N
    assert len(plans) == summary["replans"]
    assert steps.fault_true.iloc[-1] == pytest.approx(summary["fault_eom_true"])
    # the executed legs chain: each replan starts where the previous one's s'' was
    assert (plans.x.iloc[1:].to_numpy() == plans.exec_x.iloc[:-1].to_numpy()).all()
    assert (plans.y.iloc[1:].to_numpy() == plans.exec_y.iloc[:-1].to_numpy()).all()
    assert (plans.exec_x.iloc[-1], plans.exec_y.iloc[-1]) == (18.0, 15.0)
    out = capsys.readouterr().out.replace("\n", "")  # a long folder path wraps
    assert "goal_reached" in out and "summary.json" in out


def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


BAD = {
    "unknown key": ("[cost]\nw_tme = 1.0\n", "cost.w_tme"),
    "malformed": ("[cost\nw_time = 1\n", "malformed TOML"),
    "out of range": ("[prognosis]\nrisk = 1.5\n", "prognosis.risk"),
    "weights": ("[cost]\nw_time = 0.5\n", "cost"),
    "plugin": ("[prognosis]\nmethod = \"kalman9000\"\n", "prognosis.method"),
    "off map": ("[vehicle]\nstart = [25, 2]\n", "vehicle.start"),
    "missing map": ("[map]\nfile = \"nowhere.csv\"\n", "map.file"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    text, key = BAD[case]
    path = _write(tmp_path, text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and key in err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_ragged_map_file_and_walled_in_start(tmp_path, capsys):
    (tmp_path / "ragged.csv").write_text("0.1,0.1,0.1\n0.1,0.1\n")
    path = _write(tmp_path, "[map]\nfile = \"ragged.csv\"\n[vehicle]\nstart = [0, 0]\ngoal = [2, 2]\n")
    assert main(["run", str(path)]) == 2
    assert "map.file" in capsys.readouterr().err
    (tmp_path / "walled.csv").write_text("1.0,0.1,0.1\n0.1,0.1,0.1\n0.1,0.1,0.1\n")
    path = _write(tmp_path, "[map]\nfile = \"walled.csv\"\n[vehicle]\nstart = [0, 0]\ngoal = [3, 3]\n")
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert "vehicle.start" in err and str(path) in err


def test_missing_scenario_file(tmp_path, capsys):
    path = tmp_path / "absent.toml"
    assert main(["run", str(path)]) == 2
    assert str(path) in capsys.readouterr().err


def test_console_script_exit_code_and_plugins(tmp_path):
    bad = _write(tmp_path, "[fault]\np2 = 1.5\n")
    proc = subprocess.run([sys.executable, "-m", "missionsim", "run", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "fault.p2" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "missionsim", "plugins"], capture_output=True,
                          text=True, env={"COLUMNS": "200", "PATH": ""})
    assert proc.returncode == 0
    for name in ("paris", "ekf", "fixed", "running_average", "weighted"):
        assert name in proc.stdout
