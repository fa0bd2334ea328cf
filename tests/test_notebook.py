"""Results in a notebook: MissionResult and CampaignResult show a table and a figure as HTML,
plot() gives the figure, save(dir) writes the files a run or a campaign writes."""

from __future__ import annotations

import json

import matplotlib.figure
import numpy as np
import pandas as pd
import pytest
from campaign_kit import TINY_SCENARIO, TWO_CASES, figures_laid_out_not_rendered, write_campaign

import missionsim
from missionsim.cli import main
from missionsim.report.prognosis import band_is_thin


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    folder = tmp_path_factory.mktemp("nb")
    (folder / "tiny.toml").write_text(TINY_SCENARIO)
    return missionsim.run_mission(missionsim.load_scenario(folder / "tiny.toml"))


def test_a_mission_shows_its_summary_and_figure(mission):
    html = mission._repr_html_()
    assert "<table>" in html and "data:image/png;base64," in html
    assert str(mission.summary["outcome"]) in html and "path_length" in html
    assert html.count("data:image/png;base64,") == 2, "the mission figure and the prognosis view"
    fig = mission.plot()
    assert isinstance(fig, matplotlib.figure.Figure) and len(fig.axes) >= 4
    view = mission.plot_prognosis()
    thin = band_is_thin(mission.summary, mission.steps, mission.plans)
    assert isinstance(view, matplotlib.figure.Figure) and len(view.axes) == 2 + thin


def test_a_mission_saves_what_run_writes_and_loads_back(mission, tmp_path,
                                                        figures_laid_out_not_rendered):
    out = mission.save(tmp_path / "m")
    assert {p.name for p in out.iterdir()} >= {"summary.json", "steps.parquet", "plans.parquet",
                                              "index.html", "figures"}
    again = missionsim.load(out)
    pd.testing.assert_frame_equal(again.steps, mission.steps)
    pd.testing.assert_frame_equal(again.plans, mission.plans)
    assert again.summary["fault_eom_true"] == mission.summary["fault_eom_true"]
    assert json.loads((out / "summary.json").read_text())["config"] == mission.summary["config"]


def test_a_campaign_loads_shows_plots_and_saves(tmp_path):
    path = write_campaign(tmp_path, TWO_CASES, replications=2, maps=None)
    out = tmp_path / "c"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    result = missionsim.load(out)
    assert len(result.runs) == 4 and set(result.summary.case) == {"time", "prognosis"}
    html = result._repr_html_()
    assert "data:image/png;base64," in html and "prognosis" in html
    assert isinstance(result.plot(), matplotlib.figure.Figure)
    with figures_laid_out_not_rendered():  # its tables and page are read, not its images
        saved = result.save(tmp_path / "copy")
    pd.testing.assert_frame_equal(pd.read_parquet(saved / "runs.parquet"), result.runs)
    assert (saved / "index.html").is_file() and (saved / "summary.csv").is_file()


def test_save_never_overwrites_what_is_not_a_mission(mission, tmp_path):
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "summary.json").write_text("my notes\n")
    with pytest.raises(missionsim.MissionsimError, match="not a mission"):
        mission.save(busy)
    assert (busy / "summary.json").read_text() == "my notes\n"


def test_load_of_another_folder_is_a_clear_error(tmp_path):
    with pytest.raises(missionsim.MissionsimError, match="not a mission folder"):
        missionsim.load(tmp_path)


def test_panels_draw_on_the_users_axes_and_figures_into_a_subfigure(mission):
    from matplotlib.figure import Figure

    fig = Figure()
    left, right = fig.subplots(1, 2)
    assert mission.plot_path(ax=left, color="black", lw=3.0) is left
    path = next(line for line in left.get_lines() if line.get_label() == "path")
    assert path.get_color() == "black" and path.get_linewidth() == 3.0
    assert mission.plot_fault(ax=right) is right and right.get_ylabel() == "fault [fault units]"
    outer = Figure(layout="constrained")
    top, bottom = outer.subfigures(2, 1)
    assert mission.plot(fig=top) is top and mission.plot_prognosis(fig=bottom) is bottom
    assert len(top.axes) >= 4 and len(outer.axes) == len(top.axes) + len(bottom.axes)
    alone = mission.plot_path()  # no ax: a figure of its own, pyplot's untouched
    assert alone.figure is not fig and alone.figure.axes[0] is alone


def test_a_returned_figure_is_a_png_for_ipython(mission):
    png = mission.plot()._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    mission.plot(), mission.plot_prognosis(), mission.plot_calibration()
    assert plt.get_fignums() == before


def test_a_campaign_metric_on_the_users_axes(tmp_path):
    from matplotlib.figure import Figure

    path = write_campaign(tmp_path, TWO_CASES, replications=2, maps=None)
    out = tmp_path / "c"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    result = missionsim.load(out)
    ax = Figure().subplots()
    assert result.plot_metric("path_length", ax=ax, marker="x") is ax
    assert [t.get_text() for t in ax.get_xticklabels()] == ["time", "prognosis"]
    dots = ax.collections
    np.testing.assert_allclose(sorted(np.concatenate([d.get_offsets()[:, 1] for d in dots])),
                               sorted(result.runs.path_length))
    assert ax.get_ylabel() == "path length [cells]"
