"""`missionsim report`: the four mission panels drawn from the mission's own files, campaign
figures, an index.html that shows every PNG, and exit 2 for a folder that is neither."""

from __future__ import annotations

import json
import re

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
from campaign_kit import TINY_SCENARIO, TWO_CASES, write_campaign
from matplotlib.patches import Rectangle

from missionsim.cli import main
from missionsim.report.figures import draw_mission, grid_of


@pytest.fixture(scope="module")
def mission_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mission")
    scenario = folder / "tiny.toml"
    scenario.write_text(TINY_SCENARIO)
    assert main(["run", str(scenario), "--out", str(folder / "out")]) == 0
    return folder / "out"


def _looks_drawn(png) -> None:
    image = mpimg.imread(png)
    assert image.shape[0] > 300 and image.shape[1] > 400
    assert image[..., :3].std() > 0.05  # not a blank canvas


def _index_images(index) -> list[str]:
    return re.findall(r"<img src='([^']+)'", index.read_text())


def test_mission_report(mission_dir, capsys):
    assert main(["report", str(mission_dir)]) == 0
    png = mission_dir / "figures" / "mission.png"
    _looks_drawn(png)
    _looks_drawn(mission_dir / "figures" / "prognosis.png")
    _looks_drawn(mission_dir / "figures" / "calibration.png")
    assert _index_images(mission_dir / "index.html") == ["figures/mission.png",
                                                         "figures/prognosis.png",
                                                         "figures/calibration.png"]
    assert "index.html" in capsys.readouterr().out


def test_mission_panels_show_the_mission_files(mission_dir):
    summary = json.loads((mission_dir / "summary.json").read_text())
    steps = pd.read_parquet(mission_dir / "steps.parquet")
    plans = pd.read_parquet(mission_dir / "plans.parquet")
    grid = grid_of(summary["config"])
    fig = draw_mission(summary, steps, plans, grid)
    axes = {ax.get_ylabel(): ax for ax in fig.axes}
    assert {"y [cells]", "fault [fault units]", "load L [-]", "speed [cells/s]"} <= set(axes)
    assert all(ax.get_ylabel() == "" or "[" in ax.get_ylabel() for ax in fig.axes)  # units
    terrain_map = axes["y [cells]"]
    image = terrain_map.get_images()[0].get_array()
    assert np.array_equal(np.asarray(image), grid.terrain)  # the true map, row j=0 at the bottom
    windows = [p for p in terrain_map.patches if isinstance(p, Rectangle)]
    # 13 replans, at most 12 windows: one replan in ceil(12 / 11) = 2, the last one included
    assert len(plans) == 13
    shown = [0, 2, 4, 6, 8, 10, 12]
    reach = summary["config"]["vehicle"]["sensor_range"]
    assert [(w.get_x(), w.get_y()) for w in windows] == [
        (max(0, plans.x[i] - reach), max(0, plans.y[i] - reach)) for i in shown]
    legend = [t.get_text() for t in terrain_map.get_legend().get_texts()]
    assert any("one replan in 2 (7 of 13)" in t for t in legend)
    path = next(line for line in terrain_map.get_lines() if line.get_label() == "path")
    assert list(path.get_xdata()[:-1]) == list(plans.x) and path.get_xdata()[-1] == plans.exec_x.iloc[-1]
    start = next(line for line in terrain_map.get_lines() if line.get_label() == "start")
    assert list(start.get_xydata()[0]) == summary["config"]["vehicle"]["start"]
    fault = axes["fault [fault units]"]
    truth = next(line for line in fault.get_lines() if line.get_label() == "truth")
    assert np.array_equal(truth.get_ydata(), steps.fault_true.to_numpy())
    band = fault.collections[0].get_paths()[0].vertices[:, 1]
    half = 1.959963984540054 * np.sqrt(steps.fault_var.to_numpy())
    assert band.max() == pytest.approx((steps.fault_mean + half).max())
    assert np.array_equal(axes["load L [-]"].get_lines()[0].get_ydata(), steps.load.to_numpy())
    speeds = axes["speed [cells/s]"].get_lines()[0].get_ydata()
    assert list(speeds[:-1]) == list(plans.speed)


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("campaign")
    path = write_campaign(folder, TWO_CASES, replications=4, maps=2)
    out = folder / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "2", "--steps",
                 "--quiet"]) == 0
    return out


def test_campaign_report_and_steps_dataset(campaign_dir, capsys):
    assert main(["report", str(campaign_dir)]) == 0
    names = {"campaign.png", "fault_eom_true.png", "terrain_cost.png", "path_length.png",
             "mission_time.png", "success_rate.png", "fault_trajectories.png",
             "calibration.png"}
    assert {p.name for p in (campaign_dir / "figures").glob("*.png")} == names
    for png in (campaign_dir / "figures").glob("*.png"):
        _looks_drawn(png)
    shown = _index_images(campaign_dir / "index.html")
    assert sorted(shown) == sorted(f"figures/{n}" for n in names)
    html = (campaign_dir / "index.html").read_text()
    assert "prognosis" in html and "true fault at end [fault units]" in html  # the summary table
    assert "<h2>Cases</h2>" in html  # what each case is
    assert "cost.w_prognosis = 1.0" in html and "cost.w_time = 1.0" in html
    steps = pd.read_parquet(campaign_dir / "steps")  # one parquet dataset
    runs = pd.read_parquet(campaign_dir / "runs.parquet")
    assert list(steps.columns[:3]) == ["run", "case", "replication"]
    assert len(steps) == int((runs.travel_steps + 1).sum())
    per_run = steps.groupby("run").fault_true.last()
    assert np.array_equal(per_run.loc[runs.run].to_numpy(), runs.fault_eom_true.to_numpy())


def test_report_of_an_unfinished_campaign(campaign_dir, tmp_path):
    import shutil

    partial = tmp_path / "partial"
    shutil.copytree(campaign_dir, partial)
    (partial / "runs.parquet").unlink()
    for p in sorted((partial / "runs").iterdir())[3:]:
        p.unlink()
    assert main(["report", str(partial)]) == 0
    assert "3 runs of 8" in (partial / "index.html").read_text()


def test_report_of_another_folder_is_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path) in err and len(err.strip().splitlines()) == 1


def test_box_whiskers_are_computed_on_the_axis_scale():
    """On a log axis the whiskers reach the furthest value within 1.5 IQR of the *log* values
    (written out here), not of the values: boxes drawn on log axes show the log data."""
    import matplotlib.pyplot as plt

    from missionsim.report.figures import box_stats

    rng = np.random.default_rng(3)
    v = np.exp(rng.normal(3.0, 1.2, 400))
    fig, ax = plt.subplots()
    ax.set_yscale("log")
    s = box_stats([v], ax.yaxis.get_transform())[0]
    lv = np.log10(v)
    q1, q3 = np.percentile(lv, [25, 75])
    hi = lv[lv <= q3 + 1.5 * (q3 - q1)].max()
    lo = lv[lv >= q1 - 1.5 * (q3 - q1)].min()
    assert s["whishi"] == pytest.approx(10 ** hi) and s["whislo"] == pytest.approx(10 ** lo)
    assert s["med"] == pytest.approx(10 ** np.median(lv), rel=1e-9)  # the middle pair, on the scale
    linear_hi = v[v <= np.percentile(v, 75) + 1.5 * np.subtract(*np.percentile(v, [75, 25]))].max()
    assert s["whishi"] != pytest.approx(linear_hi)  # the old, linear whisker differs here
    plt.close(fig)


@pytest.mark.parametrize("n", [0, 1, 5, 12, 13, 23, 24, 100, 1001])
def test_a_long_mission_shows_at_most_a_dozen_windows_evenly_spaced(n):
    from missionsim.report.figures import WINDOWS_SHOWN, shown_windows

    chosen, k = shown_windows(n)
    if n == 0:
        assert chosen.size == 0
        return
    assert chosen.size <= WINDOWS_SHOWN and chosen[0] == 0 and chosen[-1] == n - 1
    assert (k == 1) == (n <= WINDOWS_SHOWN)
    inner = np.diff(chosen[:-1])
    assert (inner == k).all() and 0 < chosen[-1] - chosen[-2] <= k if n > 1 else True
