"""Hook ``missionsim_register_metrics``: a plugin declares its summary columns (label, unit,
direction, format) and every table, figure and paired comparison reads the declaration.

Oracles: win rates and ratios counted by hand on small paired tables."""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest
from rich.console import Console

from missionsim import plugins
from missionsim.campaign.summary import summarize, summary_table
from missionsim.errors import PluginError
from missionsim.hookspecs import hookimpl
from missionsim.metrics import BUILTIN
from missionsim.report import compact_summary
from missionsim.report.paired import paired_differences


class Coverage:
    """A plugin metric where higher is better (a coverage), and one where lower is."""

    @hookimpl
    def missionsim_register_metrics(self, register):
        register("phm_coverage95", label="coverage of the 95% bound", unit="fraction",
                 direction="higher", format="{:.3f}")
        register("phm_spread", label="prediction spread", unit="fault units",
                 direction="lower", format="{:.2f}", table=False)


class Declares:
    def __init__(self, name, **fields):
        self.name, self.fields = name, fields

    @hookimpl
    def missionsim_register_metrics(self, register):
        register(self.name, **self.fields)


def _runs(values: dict[str, list[float]], column: str) -> pd.DataFrame:
    rows = [{"case": case, "replication": r, "seed": r, "status": "ok", "error": None,
             "outcome": "goal_reached", column: x, "run": i}
            for i, (case, xs) in enumerate((c, xs) for c, xs in values.items())
            for r, x in enumerate(xs)]
    return pd.DataFrame(rows)


BASE = [0.80, 0.90, 0.85, 0.70, 0.60]
CASE = [0.95, 0.85, 0.90, 0.90, 0.60]  # higher in pairs 0, 2, 3; lower in 1; a tie in 4


def test_a_higher_is_better_metric_wins_where_the_case_is_higher(missionsim_use):
    missionsim_use(Coverage())
    t = paired_differences(_runs({"plain": BASE, "phm": CASE}, "phm_coverage95"), "plain",
                           ["phm_coverage95"])
    row = t.iloc[0]
    assert row.better == "higher"
    assert row.win_rate == pytest.approx(3 / 5) and row.tie_rate == pytest.approx(1 / 5)
    ratios = np.array(CASE) / np.array(BASE)  # case / baseline: above 1 favours the case
    assert row.median_ratio == pytest.approx(float(np.median(ratios)))
    assert row.mean_diff == pytest.approx(float(np.mean(np.array(CASE) - BASE)))


def test_the_same_numbers_declared_lower_is_better_win_where_the_case_is_lower(missionsim_use):
    missionsim_use(Coverage())
    t = paired_differences(_runs({"plain": BASE, "phm": CASE}, "phm_spread"), "plain",
                           ["phm_spread"])
    row = t.iloc[0]
    assert row.better == "lower" and row.win_rate == pytest.approx(1 / 5)
    assert row.median_ratio == pytest.approx(float(np.median(np.array(BASE) / CASE)))


def test_a_metric_declared_with_no_direction_gets_no_win_rate(missionsim_use):
    missionsim_use(Declares("phm_pit", label="PIT", direction=None))
    row = paired_differences(_runs({"plain": BASE, "phm": CASE}, "phm_pit"), "plain",
                             ["phm_pit"]).iloc[0]
    assert row.better == "not ranked" and np.isnan(row.win_rate) and np.isnan(row.win_ci95_low)
    assert row.mean_diff == pytest.approx(float(np.mean(np.array(CASE) - BASE)))


def test_the_paired_figure_says_higher_and_orients_the_ratio(missionsim_use, monkeypatch,
                                                            tmp_path):
    from missionsim.report import comparisons

    missionsim_use(Coverage())
    figures = []
    monkeypatch.setattr(comparisons, "atomic_save_figure", lambda fig, path: figures.append(fig))
    t = paired_differences(_runs({"plain": BASE, "phm": CASE}, "phm_coverage95"), "plain",
                           ["phm_coverage95"])
    comparisons.paired_figure(t, "phm_coverage95", None, [], "c", tmp_path / "p.png")
    labels = [ax.get_ylabel() for ax in figures[0].axes]
    assert "case - plain: coverage of the 95% bound [fraction]" in labels
    assert "win rate: higher phm_coverage95 than plain [fraction]" in labels
    assert "median of case / plain [-]" in labels
    assert not any("less" in text for text in labels)


def test_labels_and_units_of_a_plugin_metric_reach_the_tables(missionsim_use):
    missionsim_use(Coverage())
    runs = _runs({"plain": BASE, "phm": CASE}, "phm_coverage95")
    summary = summarize(runs, ["case"])
    assert summary.phm_coverage95_mean.tolist() == pytest.approx([np.mean(BASE),
                                                                  np.mean(CASE)])
    report = compact_summary(summary, ["case"])
    heading = "coverage of the 95% bound [fraction]"
    assert heading in report.columns
    assert report[heading].iloc[1].startswith(f"{np.mean(CASE):.3f} [")  # its format
    console = Console(file=io.StringIO(), width=300, color_system=None)
    console.print(summary_table(summary, ["case"], "t"))
    text = console.file.getvalue()
    assert heading in text and f"{np.mean(CASE):.3f} ±" in text


def test_a_metric_with_table_false_stays_out_of_the_tables(missionsim_use):
    missionsim_use(Coverage())
    summary = summarize(_runs({"plain": BASE, "phm": CASE}, "phm_spread"), ["case"])
    assert "phm_spread_mean" in summary  # summary.csv has every numeric column
    assert "prediction spread [fault units]" not in compact_summary(summary, ["case"]).columns


def test_the_built_in_metrics_come_through_the_same_hook():
    reg = plugins.collect(plugins.get_plugin_manager(load_entry_points=False))
    assert list(reg.metrics)[:len(BUILTIN)] == list(BUILTIN)
    assert set(reg.metric_owners[m] for m in BUILTIN) == {"missionsim.metrics"}
    assert reg.metric("accomplished").direction == "higher"
    assert reg.metric("fault_eom_true").heading == "true fault at end [fault units]"
    assert reg.metric("damage").heading == "damage drive K"  # a table heading
    assert reg.metric("damage").axis == "damage drive K [-]"  # every axis has its unit
    unknown = reg.metric("nobody_declared_me")
    assert not unknown.declared and unknown.label == "nobody_declared_me"


def test_an_undeclared_column_is_compared_lower_is_better_and_says_so():
    runs = _runs({"plain": BASE, "phm": CASE}, "undeclared_x")
    row = paired_differences(runs, "plain", ["undeclared_x"]).iloc[0]
    assert row.better == "lower" and row.win_rate == pytest.approx(1 / 5)


@pytest.mark.parametrize("name,fields,message", [
    ("phm_x", {"label": "x", "direction": "up"}, "direction must be 'lower', 'higher' or None"),
    ("phm_x", {"label": ""}, "label must be a non-empty string"),
    ("phm_x", {"label": "x", "format": "{:.2q}"}, "format must format one number"),
    ("path_length", {"label": "mine"}, "already declared by plugin missionsim.metrics"),
    ("case", {"label": "case"}, "is reserved"),
])
def test_bad_declarations_are_plugin_errors(missionsim_use, name, fields, message):
    with pytest.raises(PluginError, match=message):
        missionsim_use(Declares(name, **fields))


def test_missionsim_plugins_lists_what_a_plugin_declares(missionsim_use):
    reg = missionsim_use(Coverage())
    info = next(i for i in plugins.describe(reg) if i.metrics)
    mine = [i for i in plugins.describe(reg) if "phm_coverage95" in i.metrics]
    assert mine and mine[0].metrics == ("phm_coverage95", "phm_spread")
    assert info.name in ("missionsim.metrics", mine[0].name)


def test_a_campaign_compares_a_plugin_metric_in_its_direction_and_records_it(
        monkeypatch, tmp_path, capsys, figures_laid_out_not_rendered):
    """End to end, the plugin in every process (MISSIONSIM_PLUGINS): the paired win rate of a
    higher-is-better metric counts the pairs where the case is higher (counted here from
    runs.parquet), its label and unit reach the terminal table and the report, and
    campaign.json keeps the declaration for a report drawn where the plugin is not loaded."""
    from campaign_kit import TWO_CASES, write_campaign

    from missionsim.cli import main
    from missionsim.report import make_report

    body = TWO_CASES + '[report]\nbaseline = "prognosis"\nmetrics = ["avg_speed"]\n'
    path = write_campaign(tmp_path / "camp", body, replications=2, maps=2)
    out = tmp_path / "out"
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_metric_plugin")
    monkeypatch.setenv("COLUMNS", "250")  # every metric's column fits, whatever the terminal
    plugins.reset()
    try:
        assert main(["campaign", str(path), "--out", str(out), "--workers", "1",
                     "--quiet"]) == 0
        assert "average speed [cells/s]" in capsys.readouterr().out  # the terminal table
    finally:
        plugins.reset()
    # the report, drawn where the plugin is not loaded: campaign.json has the declaration
    monkeypatch.delenv("MISSIONSIM_PLUGINS")
    monkeypatch.setattr(plugins, "_RECORDED", {})
    assert plugins.metric("avg_speed").declared is False
    make_report(out)
    runs = pd.read_parquet(out / "runs.parquet").set_index("replication")
    case, base = runs[runs.case == "time"].avg_speed, runs[runs.case == "prognosis"].avg_speed
    higher, lower = int((case > base).sum()), int((case < base).sum())
    assert higher != lower  # the two directions give different win rates here
    row = pd.read_csv(out / "paired.csv").iloc[0]
    assert (row.metric, row.better) == ("avg_speed", "higher")
    assert row.win_rate == pytest.approx(higher / 2)
    assert "average speed [cells/s]" in (out / "index.html").read_text()
    declared = json.loads((out / "campaign.json").read_text())["metrics"]
    assert declared["avg_speed"]["direction"] == "higher"
