"""GeoTIFF map files (rasterio): north-up terrain rasters read as the map, elevation rasters
classed by slope, written back by the exporter; every raster here is written by the test.

Oracles: the same terrain as a CSV map (identical missions), planes whose slope is known in
closed form, an analytic surface's gradient for Horn's finite differences."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

rasterio = pytest.importorskip("rasterio")
from rasterio.transform import Affine  # noqa: E402

import missionsim  # noqa: E402
from missionsim.errors import ConfigError  # noqa: E402
from missionsim.world.grid import Grid, grid_for, write_csv_grid, write_map_file  # noqa: E402
from missionsim.world.raster import horn_slope, slope_terrain  # noqa: E402


def write_tif(path, north_up: np.ndarray, cell: float = 1.0, nodata=None, bands: int = 1):
    data = np.asarray(north_up, dtype="float64")
    with rasterio.open(path, "w", driver="GTiff", height=data.shape[0], width=data.shape[1],
                       count=bands, dtype="float64", nodata=nodata,
                       transform=Affine(cell, 0.0, 500000.0, 0.0, -cell, 4200000.0)) as dst:
        for b in range(1, bands + 1):
            dst.write(data, b)
    return path


def scenario(map_file, **map_keys):
    return missionsim.load_scenario({
        "name": "raster", "map": {"file": str(map_file), **map_keys},
        "vehicle": {"start": [1, 1], "goal": [14, 10], "sensor_range": 3},
        "cost": {"w_time": 0.2, "w_terrain": 0.3, "w_prognosis": 0.5},
        "fault": {"critical": 1e4}})


@pytest.fixture(scope="module")
def terrain():
    sc = missionsim.load_scenario({"map": {"width": 15, "height": 11, "seed": 4},
                                   "vehicle": {"start": [1, 1], "goal": [14, 10]}})
    return grid_for(sc).terrain.copy()  # row j = 0 at the bottom


def test_the_same_terrain_as_csv_and_north_up_geotiff_gives_identical_missions(terrain, tmp_path):
    csv = tmp_path / "m.csv"
    write_csv_grid(Grid(terrain=terrain), csv)
    tif = write_tif(tmp_path / "m.tif", terrain[::-1], cell=30.0)  # north-up: top row first
    a = missionsim.run_mission(scenario(csv))
    b = missionsim.run_mission(scenario(tif))
    np.testing.assert_array_equal(grid_for(scenario(tif)).terrain, terrain)
    pd.testing.assert_frame_equal(a.plans, b.plans, check_exact=True)
    pd.testing.assert_frame_equal(a.steps, b.steps, check_exact=True)
    keep = [k for k in a.summary if k not in ("wall_time_s", "config")]
    assert {k: a.summary[k] for k in keep} == {k: b.summary[k] for k in keep}


def test_the_first_raster_row_is_the_top_of_the_map(tmp_path):
    north_up = np.full((4, 5), 0.35)
    north_up[0, :] = 0.75  # the northern row
    grid = grid_for(scenario(write_tif(tmp_path / "o.tif", north_up), )
                    .replace(**{"vehicle.start": [0, 0], "vehicle.goal": [5, 4]}))
    assert np.all(grid.terrain[3] == 0.75) and np.all(grid.terrain[:3] == 0.35)  # y = H - 1


@pytest.mark.parametrize("a,b,cell", [(0.05, 0.0, 30.0), (0.2, 0.3, 10.0), (-0.6, 0.8, 2.0)])
def test_horn_slope_of_a_plane_is_its_angle(a, b, cell):
    """z = a x + b y: every cell's slope is atan(hypot(a, b)), borders included."""
    ys, xs = np.mgrid[0:9, 0:12] * cell
    z = a * xs - b * ys  # rows run north to south: y grows downwards here
    np.testing.assert_allclose(horn_slope(z, cell, cell), math.degrees(math.atan(math.hypot(a, b))),
                               rtol=1e-12)


def test_horn_slope_converges_to_the_analytic_gradient():
    h = 0.01
    ys, xs = np.mgrid[0:200, 0:200] * h
    z = np.sin(xs) * np.cos(2 * ys)
    exact = np.degrees(np.arctan(np.hypot(np.cos(xs) * np.cos(2 * ys),
                                          -2 * np.sin(xs) * np.sin(2 * ys))))
    got = horn_slope(z, h, h)
    np.testing.assert_allclose(got[1:-1, 1:-1], exact[1:-1, 1:-1], atol=0.05)  # degrees


def test_an_elevation_raster_is_classed_by_slope(tmp_path):
    """Four vertical bands of planes with slopes 2, 10, 20, 30 degrees and a cliff: the default
    thresholds (5, 15, 25, 35) give the five default terrain values."""
    cell = 10.0
    slopes = [2.0, 10.0, 20.0, 30.0, 60.0]
    rows, width = 6, 3
    z = np.zeros((rows, width * len(slopes)))
    for k, s in enumerate(slopes):  # each band is a plane rising northwards at its slope
        rise = math.tan(math.radians(s)) * cell
        z[:, k * width:(k + 1) * width] = (rows - np.arange(rows))[:, None] * rise
    tif = write_tif(tmp_path / "dem.tif", z, cell=cell)
    grid = grid_for(scenario(tif, raster="elevation").replace(
        **{"vehicle.start": [0, 0], "vehicle.goal": [3, 6]}))
    for k, want in enumerate([0.1, 0.35, 0.55, 0.75, 1.0]):
        centre = grid.terrain[:, k * width + 1]  # away from the seams between bands
        assert np.all(centre == want), (k, centre)


def test_slope_classes_by_hand():
    t = slope_terrain(np.array([0.0, 4.99, 5.0, 14.9, 15.0, 34.9, 35.0, 89.0]), (5, 15, 25, 35),
                      (0.1, 0.35, 0.55, 0.75, 1.0))
    assert list(t) == [0.1, 0.1, 0.35, 0.35, 0.55, 0.75, 1.0, 1.0]


def test_nodata_cells_are_obstacles(terrain, tmp_path):
    north_up = terrain[::-1].copy()
    north_up[2, 7] = -9999.0
    grid = grid_for(scenario(write_tif(tmp_path / "n.tif", north_up, nodata=-9999.0)))
    assert grid.terrain[terrain.shape[0] - 1 - 2, 7] == 1.0
    assert grid.blocked[terrain.shape[0] - 1 - 2, 7]


def test_bad_rasters_are_one_clear_error(terrain, tmp_path):
    with pytest.raises(ConfigError, match="expected one band"):
        grid_for(scenario(write_tif(tmp_path / "two.tif", terrain, bands=2)))
    fake = tmp_path / "fake.tif"
    fake.write_text("not a raster\n")
    with pytest.raises(ConfigError, match="cannot read GeoTIFF") as err:
        grid_for(scenario(fake))
    assert err.value.key == "map.file"
    with pytest.raises(ConfigError) as err:
        scenario(fake, raster="elevation", slope_thresholds=[5.0, 10.0])
    assert err.value.key == "map.slope_thresholds"
    with pytest.raises(ConfigError) as err:
        scenario(fake, slope_thresholds=[10.0, 5.0, 20.0, 30.0])
    assert err.value.key == "map.slope_thresholds"


@pytest.mark.parametrize("suffix", [".csv", ".tif"])
def test_a_written_map_reads_back_as_the_same_terrain(terrain, tmp_path, suffix):
    path = write_map_file(Grid(terrain=terrain), tmp_path / f"out{suffix}")
    np.testing.assert_array_equal(grid_for(scenario(path)).terrain, terrain)


@pytest.mark.parametrize("suffix", [".csv", ".tif"])
def test_map_export_writes_the_map_a_scenario_drives_on(tmp_path, suffix, capsys):
    from missionsim.cli import main

    sc = tmp_path / "s.toml"
    sc.write_text('name = "e"\n[map]\nwidth = 9\nheight = 7\nseed = 5\n'
                  '[vehicle]\nstart = [0, 0]\ngoal = [9, 7]\n')
    out = tmp_path / f"map{suffix}"
    assert main(["map", "export", str(sc), str(out)]) == 0
    want = grid_for(missionsim.load_scenario(sc)).terrain
    again = missionsim.load_scenario(sc).replace(**{"map.file": str(out)})
    np.testing.assert_array_equal(grid_for(again).terrain, want)
    assert main(["map", "export", str(sc), str(out)]) == 2  # never overwrites without --force
    assert main(["map", "export", str(sc), str(out), "--force"]) == 0
    assert main(["map", "export", str(sc), str(tmp_path / "map.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--force" in err[0] and ".csv, .tif" in err[1]
