"""The prognosis view: plans.parquet carries the predicted end-of-mission mean and variance, and
the figure draws exactly the recorded predictions against the truth and the critical line."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from campaign_kit import TINY_SCENARIO
from matplotlib.lines import Line2D
from scipy.stats import norm

import missionsim
from missionsim.report import make_report
from missionsim.report.prognosis import draw_prognosis

ROOT = Path(__file__).resolve().parents[1]


def mission_folder(tmp_path, extra: str = "", name: str = "m"):
    (tmp_path / f"{name}.toml").write_text(TINY_SCENARIO + extra)
    result = missionsim.run_mission(missionsim.load_scenario(tmp_path / f"{name}.toml"))
    return result.save(tmp_path / f"{name}-out", figures=False)


def read(folder):
    return (json.loads((folder / "summary.json").read_text()),
            pd.read_parquet(folder / "steps.parquet"), pd.read_parquet(folder / "plans.parquet"))


def line(fig, label_start: str) -> Line2D:
    """The one line of the figure whose label starts with ``label_start`` ("=" first: equals)."""
    exact = label_start.startswith("=")
    found = [a for ax in fig.axes for a in ax.get_lines()
             if (str(a.get_label()) == label_start[1:] if exact
                 else str(a.get_label()).startswith(label_start))]
    assert len(found) == 1, label_start
    return found[0]


def test_the_ekf_prediction_of_the_chosen_plan_is_gaussian_with_the_recorded_quantile(tmp_path):
    _summary, _steps, plans = read(mission_folder(tmp_path))
    assert plans.plan_fault_var.gt(0).all()
    away = plans.plan_fault_mean > 20 * np.sqrt(plans.plan_fault_var)  # clear of the floor
    assert away.sum() >= 3
    quantile = norm.ppf(0.95, plans.plan_fault_mean, np.sqrt(plans.plan_fault_var))
    np.testing.assert_allclose(plans.plan_fvar[away], quantile[away], rtol=1e-9)


def test_the_figure_draws_the_recorded_predictions_and_the_truth(tmp_path):
    summary, steps, plans = read(mission_folder(tmp_path, "", "eol"))
    fig = draw_prognosis(summary, steps, plans)
    np.testing.assert_array_equal(line(fig, "predicted FVaR").get_ydata(), plans.plan_fvar)
    np.testing.assert_array_equal(line(fig, "predicted mean").get_ydata(),
                                  plans.plan_fault_mean)
    np.testing.assert_array_equal(line(fig, "=true fault").get_ydata(), steps.fault_true)
    censored = plans.plan_rul_censored.to_numpy(bool)
    np.testing.assert_array_equal(line(fig, "predicted RUL").get_ydata(),
                                  plans.plan_rul[~censored])
    np.testing.assert_array_equal(line(fig, "censored").get_ydata(), plans.plan_rul[censored])
    left = line(fig, "mission time left")  # the tiny mission reaches its goal
    np.testing.assert_allclose(left.get_ydata(), summary["mission_time"] - plans.t)
    for ax in fig.axes:
        assert "[" in ax.get_ylabel(), "a unit on every y axis"
    assert "[s]" in fig.axes[-1].get_xlabel()


def test_an_end_of_life_mission_shows_the_critical_line_and_the_true_rul(tmp_path):
    text = (ROOT / "scenarios" / "paper" / "s1_time.toml").read_text()
    critical = 150.0  # the time-optimal paper mission reaches it before its goal
    (tmp_path / "eol.toml").write_text(text.replace("critical = 10000.0",
                                                    f"critical = {critical!r}"))
    result = missionsim.run_mission(missionsim.load_scenario(tmp_path / "eol.toml"))
    assert result.summary["outcome"] == "end_of_life"
    summary, steps, plans = read(result.save(tmp_path / "eol-out", figures=False))
    fig = draw_prognosis(summary, steps, plans)
    assert set(line(fig, "critical fault").get_ydata()) == {critical}
    truth = line(fig, "true RUL")
    np.testing.assert_allclose(truth.get_ydata(), summary["mission_time"] - plans.t)
    infeasible = plans["mode"] != "feasible"
    assert infeasible.any()
    np.testing.assert_array_equal(line(fig, "replan with no feasible").get_xdata(),
                                  plans.t[infeasible])


@pytest.mark.parametrize("keep", [True, False])
def test_the_mission_report_has_the_prognosis_view(tmp_path, keep):
    folder = mission_folder(tmp_path)
    if not keep:  # a folder written before the mean and variance were recorded
        plans = pd.read_parquet(folder / "plans.parquet")
        plans.drop(columns=["plan_fault_mean", "plan_fault_var"]).to_parquet(
            folder / "plans.parquet")
        summary = json.loads((folder / "summary.json").read_text())
        del summary["files"]  # which that version did not write either
        (folder / "summary.json").write_text(json.dumps(summary))
    report = make_report(folder)
    assert folder / "figures" / "prognosis.png" in report.figures
    assert "prognosis.png" in (folder / "index.html").read_text()


def legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend is not None else []


def test_the_legends_sit_beside_the_panels_never_over_a_prediction(tmp_path):
    summary, steps, plans = read(mission_folder(tmp_path))
    fig = draw_prognosis(summary, steps, plans)
    fig.draw_without_rendering()
    for ax in fig.axes:
        box, panel = ax.get_legend().get_window_extent(), ax.get_window_extent()
        assert box.x0 >= panel.x1, ax.get_title()  # wholly right of the data area
        assert box.x1 <= fig.bbox.x1 + 1, "and inside the figure"


def test_no_legend_entry_for_what_never_appears(tmp_path):
    summary, steps, plans = read(mission_folder(tmp_path))
    assert (plans["mode"] == "feasible").all()
    every = plans.assign(plan_rul_censored=True)
    rul = draw_prognosis(summary, steps, every).axes[-1]
    texts = legend_texts(rul)
    assert any(t.startswith("censored") for t in texts)
    assert not any(t.startswith("predicted RUL") for t in texts), "no filled marker shown"
    none = draw_prognosis(summary, steps, plans.assign(plan_rul_censored=False)).axes[-1]
    assert not any(t.startswith("censored") for t in legend_texts(none))
    fault = draw_prognosis(summary, steps, plans).axes[0]
    assert not any("no feasible" in t for t in legend_texts(fault))


def test_a_thin_band_gets_a_panel_of_its_own_and_a_wide_one_does_not(tmp_path):
    from missionsim.report.prognosis import THIN, band_is_thin

    summary, steps, plans = read(mission_folder(tmp_path))
    span = max(plans.plan_fvar.max(), steps.fault_true.max()) * 1.15  # the panel's y range
    for width, thin in ((0.2 * THIN * span, True), (3 * THIN * span, False)):
        wide = plans.assign(plan_fvar=plans.plan_fault_mean + width)
        assert band_is_thin(summary, steps, wide) == thin
        fig = draw_prognosis(summary, steps, wide)
        assert len(fig.axes) == 2 + thin
        if thin:
            drawn = line(fig, "FVaR95 −").get_ydata()
            np.testing.assert_allclose(drawn, wide.plan_fvar - wide.plan_fault_mean)
            assert "[fault units]" in fig.axes[1].get_ylabel()
            assert fig.axes[1].get_ylim()[1] >= width  # seen at its own scale


def test_the_mission_page_has_units_full_precision_and_provenance_as_rows(tmp_path):
    folder = mission_folder(tmp_path)
    summary = json.loads((folder / "summary.json").read_text())
    make_report(folder)
    page = (folder / "index.html").read_text()
    part = page.split("<h2>Summary</h2>")[1]
    cells = [[html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", tr, re.S)]
             for tr in re.findall(r"<tr>(.*?)</tr>", part, re.S)]
    rows = {c[0]: (c[1], c[2]) for c in cells if len(c) == 3}
    assert rows["fault_eom_true"] == (repr(summary["fault_eom_true"]), "fault units")
    assert float(rows["mission_time"][0]) == summary["mission_time"]  # reads back exactly
    assert rows["mission_time"][1] == "s" and rows["path_length"][1] == "cells"
    assert rows["provenance: missionsim"][0] == summary["provenance"]["missionsim"]
    for name, dist in summary["provenance"]["plugins"].items():
        assert rows[f"provenance: plugins: {name}"][0] == dist
    assert "{" not in page.split("<h2>Summary</h2>")[1], "no Python dict printed"
