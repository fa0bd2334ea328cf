"""Where a map lies on the Earth: its coordinate reference system and geotransform.

A map's cell (i, j), row j = 0 at the bottom, is the GeoTIFF's column ``col = i`` and row
``row = H - 1 - j`` (north-up, first row at the top); a node (corner) (x, y) of missionsim's
grid is the raster point (col, row) = (x, H - y).  The geotransform is the raster's affine
(rasterio's order): map X = a col + b row + c, map Y = d col + e row + f.

It comes from ``map.crs`` and ``map.transform`` when given, else from a GeoTIFF map file's own
header, else none: unit cells with the node (0, 0) at the map's origin (a = 1, e = -1,
f = H: X = x, Y = y) and no CRS.  ``missionsim map export`` writes it into a GeoTIFF, ``map
path`` uses it for the GeoJSON of an executed path, and ``vehicle.start = {x = X, y = Y}``
(a point in map coordinates) is the node nearest to that point.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from missionsim.errors import ConfigError

Transform = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Georef:
    """A map's CRS (None: none known) and the geotransform of its north-up raster."""

    crs: str | None
    transform: Transform
    height: int

    def to_map(self, x: float, y: float) -> tuple[float, float]:
        """Map coordinates of missionsim's point (x, y) (cells, y up from the bottom)."""
        a, b, c, d, e, f = self.transform
        col, row = x, self.height - y
        return a * col + b * row + c, d * col + e * row + f

    def to_grid(self, X: float, Y: float) -> tuple[float, float]:
        """missionsim's point (x, y) of the map coordinates (X, Y)."""
        a, b, c, d, e, f = self.transform
        det = a * e - b * d
        col = (e * (X - c) - b * (Y - f)) / det
        row = (-d * (X - c) + a * (Y - f)) / det
        return col, self.height - row


def unit_transform(height: int) -> Transform:
    """Unit cells, node (0, 0) at map coordinates (0, 0): X = x, Y = y."""
    return (1.0, 0.0, 0.0, 0.0, -1.0, float(height))


def geotiff_header(path: Path) -> tuple[str | None, Transform, int, int]:
    """A GeoTIFF's CRS (as text: ``EPSG:32633`` or WKT), transform, width and height."""
    import rasterio

    with rasterio.open(path) as src:
        crs = src.crs.to_string() if src.crs else None
        t = src.transform
        return crs, (t.a, t.b, t.c, t.d, t.e, t.f), src.width, src.height


def check_crs(crs: str, scenario_file: Any) -> None:
    """ConfigError (``map.crs``) unless PROJ knows ``crs`` (with rasterio installed)."""
    try:
        from rasterio.crs import CRS
    except ImportError:  # pragma: no cover - the CI installs it
        return
    try:
        CRS.from_user_input(crs)
    except Exception as e:
        raise ConfigError(scenario_file, "map.crs", f"{crs!r} is not a coordinate reference "
                          f"system PROJ knows ({e})") from None


def georef_of(map_cfg: Any, height: int, scenario_file: Any = None) -> Georef:
    """The map's georeference: ``map.crs``/``map.transform``, else a GeoTIFF map file's own,
    else unit cells without a CRS."""
    from missionsim.world.raster import is_geotiff

    crs, transform = map_cfg.crs, map_cfg.transform
    if crs is not None:
        check_crs(crs, scenario_file)
    if (crs is None or transform is None) and map_cfg.file is not None \
            and is_geotiff(map_cfg.file):
        own_crs, own, _, _ = geotiff_header(Path(map_cfg.file))
        crs = own_crs if crs is None else crs
        transform = own if transform is None else transform
    return Georef(crs, tuple(transform) if transform is not None  # type: ignore[arg-type]
                  else unit_transform(height), height)


def unloaded_georef(map_cfg: Any, map_file: Path | None,
                    scenario_file: Any) -> tuple[Georef, int]:
    """The georeference and the width of the map a scenario names, before the map is loaded
    (a random map's size, a GeoTIFF's header, a CSV's lines)."""
    from missionsim.world.raster import is_geotiff

    crs, transform = map_cfg.crs, map_cfg.transform
    width, height = int(map_cfg.width), int(map_cfg.height)
    try:
        if map_file is not None and is_geotiff(map_file):
            own_crs, own, width, height = geotiff_header(map_file)
            crs = own_crs if crs is None else crs
            transform = own if transform is None else transform
        elif map_file is not None:
            with open(map_file, encoding="utf-8-sig") as fh:
                lines = [line for line in fh if line.strip()]
            width, height = len(lines[0].split(",")) if lines else 0, len(lines)
    except Exception as e:  # the map's own reader names the problem in full later
        raise ConfigError(scenario_file, "map.file", f"cannot read {map_file}: {e}") from None
    return Georef(crs, tuple(transform) if transform is not None  # type: ignore[arg-type]
                  else unit_transform(height), height), width


def node_of_point(point: Any, georef: Georef, width: int, key: str,
                  scenario_file: Any) -> list[int]:
    """The node nearest to a point in map coordinates (``{x = X, y = Y}``); ConfigError when
    the table is not two numbers or the point is off the map."""
    if set(point) != {"x", "y"} or not all(isinstance(point[k], (int, float))
                                          and not isinstance(point[k], bool) for k in point):
        raise ConfigError(scenario_file, key, "a point in map coordinates is a table of two "
                          f"numbers {{x = X, y = Y}}, got {dict(point)}")
    gx, gy = georef.to_grid(float(point["x"]), float(point["y"]))
    if not (math.isfinite(gx) and math.isfinite(gy)) or not (
            -0.5 <= gx <= width + 0.5 and -0.5 <= gy <= georef.height + 0.5):
        raise ConfigError(scenario_file, key, f"the point ({point['x']}, {point['y']}) is off "
                          f"the map (its cells ({gx:.6g}, {gy:.6g}) of {width} x "
                          f"{georef.height})")
    return [min(max(round(gx), 0), width), min(max(round(gy), 0), georef.height)]


def path_geojson(points: Sequence[tuple[float, float]], start: Sequence[float],
                 goal: Sequence[float], georef: Georef, properties: dict) -> str:
    """A GeoJSON FeatureCollection of an executed path (a LineString through its points) with
    its start and goal (Points), in the map's coordinates.  A CRS other than WGS 84 is named in
    the ``crs`` member that GDAL and QGIS read (RFC 7946 dropped it; they still honour it)."""
    def xy(p: Sequence[float]) -> list[float]:
        return list(georef.to_map(float(p[0]), float(p[1])))

    features = [
        {"type": "Feature", "properties": {**properties, "role": "path"},
         "geometry": {"type": "LineString", "coordinates": [xy(p) for p in points]}},
        {"type": "Feature", "properties": {"role": "start"},
         "geometry": {"type": "Point", "coordinates": xy(start)}},
        {"type": "Feature", "properties": {"role": "goal"},
         "geometry": {"type": "Point", "coordinates": xy(goal)}},
    ]
    out: dict[str, Any] = {"type": "FeatureCollection", "features": features}
    if georef.crs is not None and georef.crs.upper() not in ("EPSG:4326", "OGC:CRS84"):
        name = georef.crs
        if name.upper().startswith("EPSG:"):
            name = f"urn:ogc:def:crs:EPSG::{name.split(':', 1)[1]}"
        out["crs"] = {"type": "name", "properties": {"name": name}}
    return json.dumps(out, indent=1) + "\n"
