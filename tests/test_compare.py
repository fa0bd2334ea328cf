"""`missionsim compare`: missions overlaid on one map; campaigns side by side, paired where they
share maps and noise seeds."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from campaign_kit import TINY_SCENARIO, TWO_CASES, write_campaign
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


def test_campaigns_side_by_side_are_paired_on_shared_maps_and_seeds(tmp_path):
    a = _campaign(tmp_path / "a", 0.55, seed=11)
    b = _campaign(tmp_path / "b", 0.35, seed=11)  # the same maps and noise, another guess
    c = _campaign(tmp_path / "c", 0.35, seed=12)  # other maps and noise
    out = tmp_path / "cmp"
    assert main(["compare", str(a), str(b), "--out", str(out)]) == 0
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
    assert main(["compare", str(a), str(c), "--out", str(out2)]) == 0
    assert not (out2 / "paired.csv").exists()
    assert "share no map and noise seed" in (out2 / "index.html").read_text()
    assert np.isfinite(row.diff_ci95_low)
