"""Maps on the Earth: ``map export`` writes the CRS and geotransform (the keys', or the source
GeoTIFF's), a start or goal may be a point in map coordinates, and ``map path`` exports a
mission's executed path as GeoJSON in the map's coordinates."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from campaign_kit import TINY_SCENARIO

from missionsim.cli import main
from missionsim.config import load_scenario

rasterio = pytest.importorskip("rasterio")

# 10 m cells of a UTM zone 33N map whose top-left corner is (500000, 4650000)
GEO = '[map]\ncrs = "EPSG:32633"\ntransform = [10.0, 0.0, 500000.0, 0.0, -10.0, 4650000.0]\n'
TINY_GEO = TINY_SCENARIO.replace("[map]\n", GEO, 1)
H = 8  # TINY_SCENARIO's map height


def test_export_writes_the_keys_crs_and_geotransform(tmp_path, capsys):
    (tmp_path / "geo.toml").write_text(TINY_GEO)
    out = tmp_path / "geo.tif"
    assert main(["map", "export", str(tmp_path / "geo.toml"), str(out)]) == 0
    assert "EPSG:32633" in capsys.readouterr().out
    with rasterio.open(out) as src:
        assert src.crs.to_epsg() == 32633
        assert tuple(src.transform)[:6] == (10.0, 0.0, 500000.0, 0.0, -10.0, 4650000.0)
        # the map's node (0, 0), its bottom-left corner, is (500000, 4650000 - 10 H)
        assert src.transform @ (0, src.height) == (500000.0, 4650000.0 - 10 * H)


def test_export_of_a_geotiff_map_keeps_the_source_crs_and_geotransform(tmp_path):
    from rasterio.transform import from_origin

    terrain = np.random.default_rng(0).choice([0.1, 0.35, 0.55], size=(6, 9))
    source = tmp_path / "source.tif"
    transform = from_origin(300000.0, 5100000.0, 25.0, 25.0)
    with rasterio.open(source, "w", driver="GTiff", height=6, width=9, count=1,
                       dtype="float64", crs="EPSG:25832", transform=transform) as dst:
        dst.write(terrain, 1)
    (tmp_path / "from-tif.toml").write_text(
        'name = "t"\n[map]\nfile = "source.tif"\n[vehicle]\nstart = [0, 0]\ngoal = [9, 6]\n')
    out = tmp_path / "again.tif"
    assert main(["map", "export", str(tmp_path / "from-tif.toml"), str(out)]) == 0
    with rasterio.open(out) as src:
        assert src.crs.to_epsg() == 25832 and src.transform == transform
        np.testing.assert_array_equal(src.read(1), terrain)


def test_a_start_and_goal_in_map_coordinates_are_their_nearest_nodes(tmp_path):
    # node (i, j) is at X = 500000 + 10 i, Y = 4650000 - 10 (H - j)
    text = TINY_GEO.replace("start = [0, 0]", "start = { x = 500034.0, y = 4649926.0 }") \
        .replace("goal = [9, 7]", "goal = { x = 500089.9, y = 4649990.1 }")
    (tmp_path / "pts.toml").write_text(text)
    scenario = load_scenario(tmp_path / "pts.toml")
    # start: i = 3.4 -> 3, j = 8 - 7.4 = 0.6 -> 1; goal: i = 8.99 -> 9, j = 8 - 0.99 -> 7
    assert scenario.vehicle.start == (3, 1) and scenario.vehicle.goal == (9, 7)


@pytest.mark.parametrize("start, words", [
    ("{ x = 400000.0, y = 4649926.0 }", "vehicle.start: the point (400000.0, 4649926.0) is off"),
    ("{ x = 500034.0 }", "vehicle.start: a point in map coordinates is a table of two numbers"),
])
def test_a_bad_point_is_one_line_naming_the_key(tmp_path, capsys, start, words):
    (tmp_path / "bad.toml").write_text(TINY_GEO.replace("start = [0, 0]", f"start = {start}"))
    assert main(["map", "export", str(tmp_path / "bad.toml"), str(tmp_path / "m.tif")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "bad.toml" in err[0]


def test_an_unknown_crs_is_one_line_naming_the_key(tmp_path, capsys):
    (tmp_path / "crs.toml").write_text(TINY_GEO.replace("EPSG:32633", "EPSG:999999"))
    assert main(["map", "export", str(tmp_path / "crs.toml"), str(tmp_path / "m.tif")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "map.crs" in err[0] and not (tmp_path / "m.tif").exists()


def test_map_path_exports_the_executed_path_as_geojson(tmp_path, capsys):
    (tmp_path / "geo.toml").write_text(TINY_GEO)
    mission = tmp_path / "mission"
    assert main(["run", str(tmp_path / "geo.toml"), "--out", str(mission)]) == 0
    out = tmp_path / "path.geojson"
    assert main(["map", "path", str(mission), str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32633"
    line, start, goal = data["features"]
    plans = pd.read_parquet(mission / "plans.parquet")
    x = np.r_[plans.x, plans.exec_x.iloc[-1]]
    y = np.r_[plans.y, plans.exec_y.iloc[-1]]
    expected = np.c_[500000 + 10 * x, 4650000 - 10 * (H - y)]
    assert line["geometry"]["type"] == "LineString"
    np.testing.assert_allclose(line["geometry"]["coordinates"], expected)
    assert start["geometry"]["coordinates"] == [500000.0, 4650000.0 - 10 * H]
    assert goal["geometry"]["coordinates"] == [500090.0, 4650000.0 - 10 * (H - 7)]
    summary = json.loads((mission / "summary.json").read_text())
    assert line["properties"]["path_length"] == summary["path_length"]
    assert main(["map", "path", str(mission), str(out)]) == 2, "exists: --force to replace"
