"""The command line's conventions: --version, help on every argument with examples, --set for
run and campaign (validated like the file), campaign --dry-run writing nothing, and a --help
that imports none of the engine."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pandas as pd
import pytest
from campaign_kit import TWO_CASES, write_campaign

from missionsim.cli import _parser, main
from missionsim.provenance import missionsim_version


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"missionsim {missionsim_version()}"


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield name, sub
                yield from _subparsers(sub)


def test_every_command_has_a_description_examples_and_help_on_every_argument():
    parser = _parser()
    assert "receding-horizon" in parser.description and "exit codes" in parser.epilog
    commands = dict(_subparsers(parser))
    assert {"run", "campaign", "report", "compare", "plugins", "map", "export"} <= set(commands)
    for name, sub in commands.items():
        assert sub.description or sub.epilog, name
        if name != "map":
            assert sub.epilog and sub.epilog.startswith("examples:"), name
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            assert action.help and action.help != argparse.SUPPRESS, (name, action.dest)


def test_help_imports_none_of_the_engine():
    """``missionsim --help`` needs argparse, not numpy, pandas, numba or rich: the commands
    import what they need when they run (bench/cli_startup.py times it)."""
    code = ("import sys\nfrom missionsim.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\nheavy = [m for m in ('numpy', 'pandas', 'numba', "
            "'scipy', 'simpy', 'rich', 'matplotlib') if m in sys.modules]\n"
            "print('HEAVY', heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60).stdout
    assert "HEAVY []" in out, out


def test_campaign_set_changes_every_run(tmp_path, capsys):
    path = write_campaign(tmp_path, TWO_CASES, replications=2, maps=None)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet",
                 "--set", "fault.critical=0.05", "--set", "fault.initial_mean=1.0"]) == 0
    runs = pd.read_parquet(out / "runs.parquet")
    assert (runs.outcome == "end_of_life").all()  # past the critical fault from the start
    base = json.loads((out / "campaign.json").read_text())["base"]
    assert base["fault"]["critical"] == 0.05
    # a resume with other overrides is another campaign
    capsys.readouterr()
    assert main(["campaign", str(path), "--out", str(out), "--quiet", "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err


@pytest.mark.parametrize("setting,words", [
    ("cost.w_time=0.5", "case[time] varies cost.w_time"),
    ("cost.w_tme=1", "cost.w_tme: unknown key"),
    ("fault.critical=-1", "fault.critical: must be > 0"),
])
def test_campaign_set_is_validated(tmp_path, capsys, setting, words):
    path = write_campaign(tmp_path, TWO_CASES, replications=1, maps=None)
    assert main(["campaign", str(path), "--out", str(tmp_path / "o"), "--set", setting]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]
    assert not (tmp_path / "o").exists()


def test_a_malformed_set_is_a_usage_error(tmp_path, capsys):
    path = write_campaign(tmp_path, TWO_CASES, replications=1, maps=None)
    with pytest.raises(SystemExit) as stop:
        main(["campaign", str(path), "--set", "nokey"])
    assert stop.value.code == 2
    assert "expected KEY=VALUE" in capsys.readouterr().err.strip().splitlines()[-1]


def test_dry_run_says_what_it_would_run_and_writes_nothing(tmp_path, capsys):
    body = TWO_CASES + '[sweep]\n"vehicle.sensor_range" = [2, 3]\n'
    path = write_campaign(tmp_path, body, replications=3, maps=3)
    out = tmp_path / "out"
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["campaign", str(path), "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "12 runs" in text and "case time: cost.w_time = 1.0" in text
    assert "sweep vehicle.sensor_range: [2, 3]" in text and str(out) in text
    assert "nothing was written" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == before and not out.exists()
