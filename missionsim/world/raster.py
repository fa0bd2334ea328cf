"""GeoTIFF maps (``map.file = "….tif"``), read and written with rasterio.

A GeoTIFF is *north-up*, as GIS tools write it: its first row is the map's top row, y = H - 1,
so the raster is flipped to missionsim's orientation (row j = 0 at the bottom, as in a CSV map
file, whose first line is y = 0).  ``map.raster`` says what its single band holds:

- ``"terrain"`` (the default): terrain values, read as they are;
- ``"elevation"``: heights, turned into terrain values by their slope.  The slope of each cell
  is Horn's (1981) finite difference over its 3 x 3 neighbourhood (the border extrapolated
  linearly), with the cell size taken from the raster's transform; a cell whose slope in
  degrees is below ``map.slope_thresholds[k]`` (and at or above the previous threshold) takes
  ``map.terrain_values[k]``, a cell at or above the last threshold the last value (so with the
  default values, the obstacle).

Cells holding the raster's nodata value become obstacles.  rasterio is an optional dependency
(``pip install 'missionsim[raster]'``); without it a GeoTIFF map is a one-line error.
"""

from __future__ import annotations

import errno
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from missionsim.errors import ConfigError
from missionsim.reading import Unreadable, open_regular

if TYPE_CHECKING:  # pragma: no cover
    from collections.abc import Sequence

    from missionsim.sections import MapConfig

SUFFIXES = (".tif", ".tiff")


class Terrain(Protocol):
    """What a GeoTIFF is written from: a map's terrain values, row j = 0 at the bottom (a
    :class:`missionsim.world.grid.Grid`, which this module leaves to its caller to build)."""

    @property
    def terrain(self) -> np.ndarray: ...


def is_geotiff(path: str | Path) -> bool:
    return Path(path).suffix.lower() in SUFFIXES


def _rasterio(scenario_file, key: str = "map.file"):
    try:
        import rasterio
    except ImportError:  # pragma: no cover - the CI installs it
        raise ConfigError(scenario_file, key, "reading or writing a GeoTIFF needs rasterio: "
                          "pip install 'missionsim[raster]'") from None
    return rasterio


def horn_slope(elevation: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """Slope in degrees of every cell of a north-up elevation grid (rows: north to south), by
    Horn's 3 x 3 finite differences; the border is extrapolated linearly (exact for a plane)."""
    z = np.pad(np.asarray(elevation, dtype=float), 1, mode="reflect", reflect_type="odd")
    a, b, c = z[:-2, :-2], z[:-2, 1:-1], z[:-2, 2:]
    d, f = z[1:-1, :-2], z[1:-1, 2:]
    g, h, i = z[2:, :-2], z[2:, 1:-1], z[2:, 2:]
    dzdx = ((c + 2 * f + i) - (a + 2 * d + g)) / (8.0 * dx)
    dzdy = ((g + 2 * h + i) - (a + 2 * b + c)) / (8.0 * dy)
    return np.degrees(np.arctan(np.hypot(dzdx, dzdy)))


def slope_terrain(slope: np.ndarray, thresholds: Sequence[float], values: Sequence[float]
                  ) -> np.ndarray:
    """Terrain values by slope class: values[k] for thresholds[k-1] <= slope < thresholds[k]."""
    return np.asarray(values, dtype=float)[np.searchsorted(np.asarray(thresholds, dtype=float),
                                                           slope, side="right")]


def read_geotiff_map(path: Path, map_cfg: MapConfig, scenario_file: Path | None = None,
                     max_cells: int | None = None) -> np.ndarray:
    """The terrain values of a GeoTIFF map file, in missionsim's orientation (row j = 0 at the
    bottom; nodata cells are ``map_cfg.obstacle``); at most ``max_cells`` cells."""
    rasterio = _rasterio(scenario_file)
    check_file(path, max_cells, scenario_file)
    try:
        with rasterio.open(path) as src:
            check_cells(path, (src.height, src.width), max_cells, scenario_file)
            if src.count != 1:
                raise ConfigError(scenario_file, "map.file", f"{path}: expected one band, the "
                                  f"raster has {src.count}")
            band = src.read(1, masked=True)
            transform = src.transform
    except ConfigError:
        raise
    except Exception as exc:  # rasterio's RasterioIOError and friends: not a readable raster
        raise ConfigError(scenario_file, "map.file",
                          f"cannot read GeoTIFF {path}: {exc}") from None
    data = np.ma.getdata(band).astype(float)
    nodata = np.ma.getmaskarray(band)
    if map_cfg.raster == "elevation":
        dx, dy = abs(transform.a), abs(transform.e)
        if not (dx > 0 and dy > 0):
            raise ConfigError(scenario_file, "map.file", f"{path}: the raster's transform has no "
                              f"cell size (a = {transform.a}, e = {transform.e})")
        filled = np.where(nodata, np.nanmean(np.where(nodata, np.nan, data)), data)
        terrain = slope_terrain(horn_slope(filled, dx, dy), map_cfg.slope_thresholds,
                                map_cfg.terrain_values)
    else:
        terrain = data
    terrain = np.where(nodata, float(map_cfg.obstacle), terrain)
    if not np.all(np.isfinite(terrain)) or np.any(terrain < 0):
        raise ConfigError(scenario_file, "map.file",
                          f"{path}: terrain values must be finite and >= 0")
    return np.ascontiguousarray(terrain[::-1])


#: Bytes a GeoTIFF map may take per cell (float64 cells and overviews), over a fixed allowance
#: for its header and tags.
TIFF_BYTES_PER_CELL, TIFF_SLACK = 16, 16 << 20


def check_file(path: Path, max_cells: int | None, scenario_file: Path | None = None) -> None:
    """A GeoTIFF map must be a regular file (a FIFO or a device is refused without waiting)
    no larger than a raster of ``limits.max_cells`` cells can be, before GDAL opens it."""
    try:
        fh, size = open_regular(path)
    except Unreadable as exc:
        raise ConfigError(scenario_file, "map.file", f"cannot read GeoTIFF {path}: {exc}") from None
    fh.close()
    if max_cells is not None and size > max_cells * TIFF_BYTES_PER_CELL + TIFF_SLACK:
        raise ConfigError(scenario_file, "map.file", f"{path} is {size} bytes, more than a "
                          f"raster of limits.max_cells = {max_cells} cells can be; raise "
                          "limits.max_cells to read it")


def check_cells(path: Path, shape: tuple[int, int], max_cells: int | None,
                scenario_file: Path | None = None) -> None:
    """A raster larger than ``limits.max_cells`` is an input error, before it is read."""
    if max_cells is not None and shape[0] * shape[1] > max_cells:
        raise ConfigError(scenario_file, "map.file", f"{path} has {shape[1]} x {shape[0]} cells, "
                          f"more than limits.max_cells = {max_cells}; raise limits.max_cells to "
                          "read it")


def write_geotiff_grid(grid: Terrain, path: Path, georef: Any = None) -> None:
    """Write a grid's terrain as a single-band float GeoTIFF, north-up, with ``georef``'s CRS
    and geotransform (:class:`missionsim.world.georef.Georef`), or (None) cells of unit size
    with the map's origin (0, 0) at the bottom-left corner and no CRS."""
    rasterio = _rasterio(None, "OUT")
    from rasterio.transform import Affine

    terrain = np.asarray(grid.terrain, dtype="float64")[::-1]
    if georef is None:
        transform, crs = Affine(1.0, 0.0, 0.0, 0.0, -1.0, float(terrain.shape[0])), None
    else:
        transform, crs = Affine(*georef.transform), georef.crs
    try:
        with rasterio.open(path, "w", driver="GTiff", height=terrain.shape[0],
                           width=terrain.shape[1], count=1, dtype="float64",
                           transform=transform, crs=crs) as dst:
            dst.write(terrain, 1)
    except rasterio.errors.RasterioError as e:  # GDAL's own writes: a full disk among them
        raise OSError(errno.EIO, f"GDAL could not write the GeoTIFF ({e})", str(path)) from None


def read_geotiff_terrain(path: Path) -> np.ndarray:
    """The terrain of a GeoTIFF that :func:`write_geotiff_grid` wrote, in missionsim's
    orientation; OSError when it cannot be read whole."""
    rasterio = _rasterio(None, "OUT")
    try:
        with rasterio.open(path) as src:
            return np.ascontiguousarray(src.read(1)[::-1])
    except rasterio.errors.RasterioError as e:
        raise OSError(errno.EIO, f"cannot read it back ({e})", str(path)) from None
