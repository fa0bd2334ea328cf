"""The command line's tables never cut a cell: plain and full width when piped, wrapped on a
terminal, and a narrowed campaign table says which columns it left out."""

from __future__ import annotations

import io

import pandas as pd
import pytest
from rich.console import Console
from rich.table import Table

from missionsim import plugins
from missionsim.campaign.summary import summary_table
from missionsim.cli import main
from missionsim.tables import print_table


@pytest.fixture(autouse=True)
def _no_columns(monkeypatch):
    """A pipe with no ``COLUMNS`` (another test of the same worker may have left one set)."""
    monkeypatch.delenv("COLUMNS", raising=False)


def test_plugins_piped_keeps_every_name_whole(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "…" not in out
    for info in plugins.describe():
        assert info.name in out
        for _kind, name, key, own in info.components:
            assert name in out and key in out and all(k in out for k in own)
    assert all(ord(c) < 128 for c in out)  # plain ASCII


def _long_table() -> Table:
    t = Table(title="t")
    t.add_column("plugin")
    t.add_column("chosen by")
    t.add_row("missionsim.health.exponential_with_a_very_long_name", 'fault.model = "exponential"')
    return t


def test_a_terminal_wraps_rather_than_cuts():
    buf = io.StringIO()
    print_table(_long_table(), Console(file=buf, width=40, force_terminal=True,
                                       color_system=None))
    out = buf.getvalue()
    assert "…" not in out and max(len(line) for line in out.splitlines()) <= 40
    first_column = "".join(line.split("│")[1].strip() for line in out.splitlines()
                           if line.count("│") == 3)
    assert "missionsim.health.exponential_with_a_very_long_name" in first_column


def test_piped_output_is_full_width():
    buf = io.StringIO()
    print_table(_long_table(), Console(file=buf, width=40))
    lines = buf.getvalue().splitlines()
    assert any("missionsim.health.exponential_with_a_very_long_name" in line for line in lines)
    assert max(len(line) for line in lines) > 40


def test_a_narrowed_campaign_table_says_what_it_left_out():
    row = {"case": "a-rather-long-case-name", "runs": 10, "ok": 10, "failed": 0,
           "goal_reached": 10, "success_rate": 1.0}
    for m in ("path_length", "travel_steps", "mission_time", "terrain_cost", "fault_eom_true"):
        row.update({f"{m}_mean": 1.0, f"{m}_ci95_low": 0.5, f"{m}_ci95_high": 1.5})
    summary = pd.DataFrame([row])
    console = Console(file=io.StringIO(), width=80, color_system=None)
    console.print(summary_table(summary, ["case"], "campaign x", width=80))
    text = console.file.getvalue()
    assert "left out to fit the terminal" in text and "fault at end" in text
    full = Console(file=io.StringIO(), width=300)
    full.print(summary_table(summary, ["case"], "campaign x", width=None))
    assert "left out" not in full.file.getvalue() and "mission time" in full.file.getvalue()
