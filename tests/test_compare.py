"""`missionsim compare`: missions overlaid on one map; campaigns side by side, paired where they
share maps and noise seeds."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from campaign_kit import (
    TINY_SCENARIO,
    TWO_CASES,
    figures_laid_out_not_rendered,
    made_once,
    write_campaign,
)
from test_report import _index_images, _looks_drawn

from missionsim.cli import main


@pytest.fixture(scope="module")
def missions(tmp_path_factory):
    folder = tmp_path_factory.mktemp("missions")
    (folder / "tiny.toml").write_text(TINY_SCENARIO)
    outs = []
    for name, weights in (("time", "1.0, 0.0, 0.0"), ("prognosis", "0.0, 0.0, 1.0")):
        w = dict(zip(("w_time", "w_terrain", "w_prognosis"), map(float, weights.split(","))))
        sc = folder / f"{name}.toml"
        sc.write_text(TINY_SCENARIO + "[cost]\n" + "".join(f"{k} = {v}\n" for k, v in w.items()))
        out = folder / name
        assert main(["run", str(sc), "--out", str(out)]) == 0
        outs.append(out)
    return outs


def test_missions_overlaid_on_one_map(missions, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", *map(str, missions), "--out", str(out)]) == 0
    assert _index_images(out / "index.html") == ["figures/missions.png"]
    _looks_drawn(out / "figures" / "missions.png")
    html = (out / "index.html").read_text()
    assert "time" in html and "prognosis" in html and "on 1 map" in html
    assert json.loads((out / "compare.json").read_text())["kind"] == "compare"
    # drawing again into the same comparison folder is fine
    assert main(["compare", *map(str, missions), "--out", str(out)]) == 0


def test_compare_refuses_mixed_or_foreign_folders(missions, tmp_path, capsys):
    assert main(["compare", str(missions[0]), "--out", str(tmp_path / "a")]) == 2
    assert main(["compare", str(missions[0]), str(tmp_path), "--out", str(tmp_path / "b")]) == 2
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    assert main(["compare", *map(str, missions), "--out", str(busy)]) == 2
    assert (busy / "notes.txt").read_text() == "mine"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("missionsim: error:") for line in err)


def _campaign(folder, guess: float, seed: int):
    base = TINY_SCENARIO + f"[estimator]\nguess = {guess}\n"
    path = write_campaign(folder, TWO_CASES, replications=4, maps=2, seed=seed, scenario=base)
    out = folder / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return out


def test_campaigns_side_by_side_are_paired_on_shared_maps_and_seeds(campaigns, compared,
                                                                    tmp_path):
    a, b, _ = campaigns.values()  # the same maps and noise, another guess
    out, _ = compared  # `missionsim compare a b`
    c = _campaign(tmp_path / "c", 0.35, seed=12)  # other maps and noise
    table = pd.read_csv(out / "paired.csv")
    assert set(table["compared case"]) == {"time", "prognosis"} and (table.pairs == 4).all()
    runs_a, runs_b = pd.read_parquet(a / "runs.parquet"), pd.read_parquet(b / "runs.parquet")
    row = table[(table["compared case"] == "prognosis") & (table.metric == "damage")].iloc[0]
    x = runs_b[runs_b.case == "prognosis"].set_index("replication").damage
    y = runs_a[runs_a.case == "prognosis"].set_index("replication").damage
    assert row.mean_diff == pytest.approx((x - y).groupby(x.index % 2).mean().mean())
    for png in (out / "figures").glob("*.png"):
        _looks_drawn(png)
    assert "paired_damage_prognosis.png" in {p.name for p in (out / "figures").glob("*.png")}
    out2 = tmp_path / "cmp2"
    with figures_laid_out_not_rendered():  # its page is read, not its images
        assert main(["compare", str(a), str(c), "--out", str(out2)]) == 0
    assert not (out2 / "paired.csv").exists()
    assert "share no map and noise seed" in (out2 / "index.html").read_text()
    assert np.isfinite(row.diff_ci95_low)


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    """Three campaigns on the same maps and noise: ``a``; ``b``, whose base scenario guesses
    another terrain for unseen cells; ``a-set``, ``a`` run with ``--set`` of the sensor range;
    under folder names long enough to crowd the figures' x axes.  Made once for both xdist
    workers (``compared`` below reads them)."""
    return {name: Path(out) for name, out in made_once(tmp_path_factory, "compare-campaigns",
                                                       _three_campaigns).items()}


def _three_campaigns(folder):
    a = _campaign(folder / "a", 0.55, seed=11)
    b = _campaign(folder / "b", 0.35, seed=11)
    path = write_campaign(folder / "s", TWO_CASES, replications=4, maps=2, seed=11,
                          scenario=TINY_SCENARIO + "[estimator]\nguess = 0.55\n")
    s = folder / "s" / "out"
    assert main(["campaign", str(path), "--out", str(s), "--workers", "1", "--quiet",
                 "--set", "vehicle.sensor_range=2"]) == 0
    named = {}
    for name, out in (("a-long-campaign-name-one", a), ("b-long-campaign-name-two", b),
                      ("a-with-a-shorter-sensor-range", s)):
        named[name] = out.rename(folder / name)
    return named


@pytest.fixture(scope="module")
def compared(campaigns, tmp_path_factory):
    """`missionsim compare a b` of the campaigns above, run once (for both xdist workers) for
    the tests that read its folder or what it printed (drawing the comparison's figures is
    most of a compare's time): the folder and the terminal's text (400 columns wide)."""
    a, b, _ = campaigns.values()

    def make(folder):
        out = folder / "cmp"
        text = io.StringIO()
        with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(text):
            mp.setenv("COLUMNS", "400")
            assert main(["compare", str(a), str(b), "--out", str(out)]) == 0
        return [out, text.getvalue()]
    out, text = made_once(tmp_path_factory, "compare-a-b", make)
    return Path(out), text


def test_the_settings_diff_says_what_differs_and_nothing_else(campaigns):
    import missionsim

    a, b, s = campaigns.values()
    c = missionsim.compare([a, b])
    assert c.settings.setting.tolist() == ["scenario: estimator.guess"]
    assert c.settings.iloc[0].tolist() == ["scenario: estimator.guess", "0.55", "0.35"]
    d = missionsim.compare([a, s])
    # the resolved scenario, and the --set the campaign folder recorded (campaign.json "set")
    assert d.settings.setting.tolist() == ["scenario: vehicle.sensor_range",
                                           "--set vehicle.sensor_range"]
    assert d.settings.iloc[0, 1:].tolist() == ["3", "2"]  # TINY_SCENARIO's, the --set's
    assert missionsim.compare([a, a.parent / a.name]).settings.empty


def test_the_terminal_shows_the_diff_and_the_paired_table_that_paired_csv_has(compared):
    out, text = compared
    assert "what differs" in text and "scenario: estimator.guess" in text
    assert "paired differences against a-long-campaign-name-one" in text
    paired = pd.read_csv(out / "paired.csv")
    lines = [line for line in text.splitlines() if "true fault at end" in line]
    assert len(lines) == (paired.metric == "fault_eom_true").sum() == 2
    for case, line in zip(("time", "prognosis"), lines):
        row = paired[(paired.metric == "fault_eom_true")
                     & (paired["compared case"] == case)].iloc[0]
        assert case in line and f"{row.mean_diff:.4g} [{row.diff_ci95_low:.4g}, " in line
    settings = pd.read_csv(out / "settings.csv", dtype=str)
    assert settings.setting.tolist() == ["scenario: estimator.guess"]
    assert "What differs" in (out / "index.html").read_text()


def test_python_compare_and_load_give_the_tables_the_folder_has_until_a_folder_goes(
        campaigns, tmp_path, figures_laid_out_not_rendered):
    """One comparison written from Python (its figures are most of its time): what load gives
    back equals what compare returned and the folder has; once a compared folder is gone, load
    is one clear error."""
    import shutil

    import missionsim

    a, b, _ = campaigns.values()
    copy = tmp_path / b.name
    shutil.copytree(b, copy)
    out = tmp_path / "cmp"
    c = missionsim.compare([a, copy], out=out)
    pd.testing.assert_frame_equal(c.paired.reset_index(drop=True),
                                  pd.read_csv(out / "paired.csv"), check_dtype=False)
    again = missionsim.load(out)
    assert type(again) is type(c) and again.labels == c.labels
    pd.testing.assert_frame_equal(again.paired, c.paired)
    pd.testing.assert_frame_equal(again.settings, c.settings)
    assert "Paired differences" in again._repr_html_()
    shutil.rmtree(copy)
    with pytest.raises(missionsim.MissionsimError, match="no longer a mission or a campaign"):
        missionsim.load(out)


def test_a_case_has_one_colour_in_every_campaign(campaigns):
    import missionsim

    c = missionsim.compare(list(campaigns.values()))
    colours = c.colours
    names = list(colours)
    assert len(names) == 6
    by_case: dict = {}
    for n in names:
        by_case.setdefault(n.split(": ", 1)[1], set()).add(tuple(colours[n]))
    assert set(by_case) == {"time", "prognosis"}
    assert all(len(v) == 1 for v in by_case.values())  # one colour per case ...
    assert by_case["time"] != by_case["prognosis"]  # ... and cases apart
    fig = c.plot()
    ax = fig.axes[0]
    faces = [tuple(p.get_edgecolor()) for p in ax.patches]
    ticks = [t.get_text().split(": ", 1)[1] for t in ax.get_xticklabels()]
    assert ticks[:2] == ["time", "time"], "a case's campaigns side by side"
    assert [tuple(colours[n]) for n in [t.get_text() for t in ax.get_xticklabels()]] == faces


def test_no_two_x_labels_of_the_comparison_overlap(campaigns):
    """Level labels: their boxes do not overlap.  Slanted ones (parallel lines of text whose
    boxes overlap by nature): the distance between two neighbours' lines, the tick spacing
    times the sine of the angle, is at least the text's height."""
    import math

    import missionsim

    fig = missionsim.compare(list(campaigns.values())).plot()
    fig.draw_without_rendering()
    checked = 0
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        labels = [t for t in ax.get_xticklabels() if t.get_text()]
        ticks = ax.transData.transform([(x, 0) for x in ax.get_xticks()])[:, 0]
        for (left, right), (x0, x1) in zip(zip(labels, labels[1:]), zip(ticks, ticks[1:])):
            angle = math.radians(left.get_rotation())
            if angle == 0:
                assert not left.get_window_extent().overlaps(right.get_window_extent())
            else:
                height = left.get_fontsize() * fig.dpi / 72
                assert (x1 - x0) * math.sin(angle) >= height, ax.get_title()
            checked += 1
    assert checked >= 5 * 5


def test_missions_compared_say_which_keys_differ(missions):
    import missionsim

    c = missionsim.compare(missions)
    assert c.kind == "mission" and c.summary.mission.tolist() == ["time", "prognosis"]
    assert set(c.settings.setting) == {"scenario: cost.w_time", "scenario: cost.w_prognosis"}
    row = c.settings.set_index("setting").loc["scenario: cost.w_time"]
    assert row.tolist() == ["1.0", "0.0"]
    assert len(c.plot().axes) >= 4
