"""The terrain grid: seeded random maps with a connectivity guarantee, and CSV map files.

Cell (i, j) covers x in [i, i+1], y in [j, j+1]; its terrain is ``terrain[j, i]``.  Nodes sit on
cell corners, integer (x, y) with 0 <= x <= W, 0 <= y <= H, and are numbered ``y * (W + 1) + x``.
"""

from __future__ import annotations

import errno
import re
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any, BinaryIO, Protocol

import numpy as np

from missionsim.errors import ConfigError
from missionsim.reading import Unreadable, open_regular


class MapScenario(Protocol):
    """What :func:`grid_for` reads of a scenario (a :class:`missionsim.config.Scenario`): its
    ``[map]``, ``[vehicle]`` and ``[limits]``, its file, and its check of a map it has read.
    The map module names no more of the configuration, which is above it."""

    @property
    def map(self) -> Any: ...
    @property
    def vehicle(self) -> Any: ...
    @property
    def limits(self) -> Any: ...
    @property
    def source(self) -> Any: ...

    def check_map(self, width: int, height: int, file: Any = None) -> None: ...

#: How many derived-seed draws a random map may take before the map settings are judged hopeless.
MAX_MAP_DRAWS = 1000


@dataclass(frozen=True)
class Grid:
    """A W x H terrain raster with its obstacle threshold."""

    terrain: np.ndarray  # (H, W) float
    obstacle: float = 1.0
    draws: int = 1  # how many random draws it took to connect start and goal (1 for a file)

    @property
    def width(self) -> int:
        return int(self.terrain.shape[1])

    @property
    def height(self) -> int:
        return int(self.terrain.shape[0])

    @cached_property
    def blocked(self) -> np.ndarray:
        """(H, W) bool: the obstacle cells."""
        return self.terrain >= self.obstacle

    def node_index(self, x: int, y: int) -> int:
        return y * (self.width + 1) + x

    def contains_node(self, node: tuple[float, float]) -> bool:
        x, y = node
        return 0 <= x <= self.width and 0 <= y <= self.height


def corner_edges(width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The 8-connected corner graph of a W x H grid, each undirected edge once.

    Returns ``(u, v, length, cell_a, cell_b)``: node indices of the two ends, the edge length, and
    the flat indices (``j * W + i``) of the cells the edge runs through (a diagonal) or between
    (an axis edge).  ``cell_b`` is -1 for diagonals and for axis edges on the map border, which
    touch only one cell.
    """
    n1 = width + 1
    us, vs, lens, cas, cbs = [], [], [], [], []

    def cell(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        ok = (i >= 0) & (i < width) & (j >= 0) & (j < height)
        return np.where(ok, j * width + i, -1)

    # horizontal edges (x, y)-(x+1, y): between cells (x, y-1) and (x, y)
    x, y = (a.ravel() for a in np.meshgrid(np.arange(width), np.arange(height + 1)))
    a, b = cell(x, y - 1), cell(x, y)
    us.append(y * n1 + x); vs.append(y * n1 + x + 1); lens.append(np.ones(x.size))
    cas.append(np.where(a >= 0, a, b)); cbs.append(np.where(a >= 0, b, -1))
    # vertical edges (x, y)-(x, y+1): between cells (x-1, y) and (x, y)
    x, y = (a.ravel() for a in np.meshgrid(np.arange(width + 1), np.arange(height)))
    a, b = cell(x - 1, y), cell(x, y)
    us.append(y * n1 + x); vs.append((y + 1) * n1 + x); lens.append(np.ones(x.size))
    cas.append(np.where(a >= 0, a, b)); cbs.append(np.where(a >= 0, b, -1))
    # diagonals through cell (x, y): (x, y)-(x+1, y+1) and (x+1, y)-(x, y+1)
    x, y = (a.ravel() for a in np.meshgrid(np.arange(width), np.arange(height)))
    c = y * width + x
    diag = np.full(x.size, np.sqrt(2.0))
    us.append(y * n1 + x); vs.append((y + 1) * n1 + x + 1); lens.append(diag)
    cas.append(c); cbs.append(np.full(x.size, -1))
    us.append(y * n1 + x + 1); vs.append((y + 1) * n1 + x); lens.append(diag)
    cas.append(c); cbs.append(np.full(x.size, -1))
    return (np.concatenate(us), np.concatenate(vs), np.concatenate(lens),
            np.concatenate(cas).astype(np.int64), np.concatenate(cbs).astype(np.int64))


def edge_terrain(terrain_flat: np.ndarray, cell_a: np.ndarray, cell_b: np.ndarray) -> np.ndarray:
    """Terrain of each corner-graph edge: its cell, or the smaller of the two it runs between."""
    ta = terrain_flat[cell_a]
    tb = np.where(cell_b >= 0, terrain_flat[np.maximum(cell_b, 0)], np.inf)
    return np.minimum(ta, tb)


def nodes_connected(terrain: np.ndarray, obstacle: float, start: tuple[int, int], goal: tuple[int, int]) -> bool:
    """Whether start and goal are joined on the corner graph of the true terrain.

    Every passable edge lies along or through a free cell, and the four corners of a free cell
    are joined by its sides and diagonals, so two nodes are connected exactly when they touch
    free cells of one 8-connected component of free cells.
    """
    free = terrain < obstacle
    if free.size <= SMALL_MAP_CELLS:
        return _joined_by_search(free, start, goal)
    from scipy import ndimage  # on demand: large random maps only (~0.2 s of import)

    labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
    components = [{int(labels[cell]) for cell in _touching(free, node)} for node in (start, goal)]
    return bool(components[0] & components[1])


#: Up to this many cells, :func:`nodes_connected` searches the free cells in Python (a
#: millisecond for a paper map) instead of importing scipy.ndimage for its labelling.
SMALL_MAP_CELLS = 16384


def _touching(free: np.ndarray, node: tuple[int, int]) -> list[tuple[int, int]]:
    """The free cells (row, column) that have the corner ``node`` = (x, y) as a corner."""
    x, y = node
    return [(j, i) for i, j in ((x - 1, y - 1), (x, y - 1), (x - 1, y), (x, y))
            if 0 <= i < free.shape[1] and 0 <= j < free.shape[0] and free[j, i]]


def _joined_by_search(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> bool:
    """:func:`nodes_connected` by a search of the 8-connected free cells from the start's
    (the answer of scipy.ndimage.label's components; tests compare them)."""
    targets = set(_touching(free, goal))
    seen = set(_touching(free, start))
    todo = list(seen)
    height, width = free.shape
    cells = free.tolist()
    while todo:
        j, i = todo.pop()
        if (j, i) in targets:
            return True
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                nj, ni = j + dj, i + di
                if (0 <= nj < height and 0 <= ni < width and cells[nj][ni]
                        and (nj, ni) not in seen):
                    seen.add((nj, ni))
                    todo.append((nj, ni))
    return False


def random_grid(width: int, height: int, seed: int, values: tuple[float, ...],
                probabilities: tuple[float, ...] | None, obstacle: float,
                start: tuple[int, int], goal: tuple[int, int],
                scenario_file: str | Path | None = None) -> Grid:
    """Draw each cell i.i.d. from ``values``; re-draw from a derived seed until start meets goal.

    Draw k (k = 0, 1, ...) uses ``SeedSequence([seed, k])``, so a map is a pure function of its
    seed and settings.
    """
    p = None if probabilities is None else np.asarray(probabilities, dtype=float)
    vals = np.asarray(values, dtype=float)
    for draw in range(MAX_MAP_DRAWS):
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), draw]))
        terrain = rng.choice(vals, size=(height, width), p=p)
        if nodes_connected(terrain, obstacle, start, goal):
            return Grid(terrain=terrain, obstacle=obstacle, draws=draw + 1)
    raise ConfigError(scenario_file, "map.probabilities",
                      f"no {width}x{height} map drawn from map.seed {seed} connects "
                      f"vehicle.start {list(start)} and vehicle.goal {list(goal)} in "
                      f"{MAX_MAP_DRAWS} draws: too many obstacles")


#: A number of a CSV map: what float() reads, less its extras (``1_0``, blanks inside).
_NUMBER = re.compile(r"\s*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\s*")


#: Bytes a CSV map may take per cell (a number of 17 significant digits, its sign, exponent
#: and separator, with room for blanks), over a fixed allowance for short maps.
CSV_BYTES_PER_CELL, CSV_SLACK = 64, 1 << 20


def read_csv_grid(path: Path, obstacle: float, scenario_file: str | Path | None = None,
                  max_cells: int | None = None) -> Grid:
    """Read a CSV map: H lines of W numbers, the first line is row j = 0 (y in [0, 1]).

    UTF-8 text (a byte-order mark is allowed).  The file is read a line at a time, never whole:
    a file larger than ``max_cells`` cells can be (:data:`CSV_BYTES_PER_CELL` bytes a cell) is
    refused from its size, and reading stops with a ConfigError as soon as the separators read
    so far pass ``max_cells`` cells (a one-line file included).  A FIFO or a device is refused
    without waiting (:mod:`missionsim.reading`).
    """
    def bad(message: str) -> ConfigError:
        return ConfigError(scenario_file, "map.file", f"{path}: {message}")

    def too_many(lineno: int) -> ConfigError:
        return bad(f"has more than limits.max_cells = {max_cells} cells (by line {lineno}); "
                   "raise limits.max_cells to read it")

    try:
        fh, size = open_regular(path)
    except Unreadable as exc:
        raise ConfigError(scenario_file, "map.file",
                          f"cannot read map file {path}: {exc}") from None
    rows = []
    cells = 0
    with fh:
        if max_cells is not None and size > max_cells * CSV_BYTES_PER_CELL + CSV_SLACK:
            raise bad(f"is {size} bytes, more than a map of limits.max_cells = {max_cells} "
                      f"cells can be; raise limits.max_cells to read it")
        lineno = 0
        left = [max_cells if max_cells is not None else -1]  # cells the map may still take
        lines = _raw_lines(fh, left)
        while True:
            try:
                raw = next(lines)
            except StopIteration:
                break
            except _TooMany:
                raise too_many(lineno + 1) from None
            try:
                text = raw.decode("utf-8-sig" if lineno == 0 else "utf-8")
            except UnicodeDecodeError as exc:
                at = lineno + raw[:exc.start].count(b"\n") + 1
                raise bad(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} on line {at}); save it "
                          "as UTF-8") from None
            for line in text.splitlines():
                lineno += 1
                if not line.strip():
                    continue
                tokens = line.split(",")
                if not all(_NUMBER.fullmatch(tok) for tok in tokens):
                    raise bad(f"line {lineno}: not a comma-separated list of numbers")
                rows.append(np.array([float(tok) for tok in tokens]))
                cells += len(tokens)
                if max_cells is not None and cells > max_cells:
                    raise too_many(lineno)
            if max_cells is not None:
                left[0] = max_cells - cells
    if not rows:
        raise bad("is empty")
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        row = next(i for i, r in enumerate(rows, 1) if len(r) != len(rows[0]))
        raise bad(f"is ragged: row {row} has {len(rows[row - 1])} values, row 1 has "
                  f"{len(rows[0])}")
    terrain = np.asarray(rows, dtype=float)
    if not np.all(np.isfinite(terrain)) or np.any(terrain < 0):
        raise bad("terrain values must be finite and >= 0")
    return Grid(terrain=terrain, obstacle=obstacle, draws=1)


class _TooMany(Exception):
    """A line's separators so far make more cells than the map may still take."""


def _raw_lines(fh: BinaryIO, left: list[int], piece: int = 1 << 20) -> Iterator[bytes]:
    """The lines of a binary file, each read in pieces of at most ``piece`` bytes; raises
    :class:`_TooMany` as soon as the cells a line's separators so far make (its commas and one)
    pass ``left[0]``, the cells the map may still take (the caller updates it; < 0: no limit),
    before the line is whole."""
    while True:
        parts: list[bytes] = []
        seps = 0
        while True:
            chunk = fh.readline(piece)
            if not chunk:
                break
            parts.append(chunk)
            seps += chunk.count(b",")
            if seps and left[0] >= 0 and seps + 1 > left[0]:
                raise _TooMany()
            if chunk.endswith(b"\n"):
                break
        if not parts:
            return
        yield b"".join(parts)


def write_csv_grid(grid: Grid, path: Path) -> None:
    """Write a grid as a CSV map file (row j = 0 first)."""
    lines = [",".join(repr(float(v)) for v in row) for row in grid.terrain]
    Path(path).write_text("\n".join(lines) + "\n")


def write_map_file(grid: Grid, path: str | Path, georef: Any = None) -> Path:
    """Write a grid as a map file that ``map.file`` reads back to the same terrain: a CSV (row
    j = 0 first) or, for a ``.tif``/``.tiff`` name, a north-up GeoTIFF of terrain values.

    The file is written atomically (a temp file beside it, fsync, rename) and read back before
    it takes the name: a full disk, or a GeoTIFF that GDAL left short, is an OSError naming
    ``path``, and the file that was there before stays as it was.  A GeoTIFF carries
    ``georef``'s CRS and geotransform (:class:`missionsim.world.georef.Georef`; None: unit
    cells, no CRS).
    """
    from missionsim.outputs import atomic_write_file
    from missionsim.world.raster import is_geotiff, read_geotiff_terrain, write_geotiff_grid

    path = Path(path)
    if is_geotiff(path):
        def write(tmp: str) -> None:
            write_geotiff_grid(grid, Path(tmp), georef)

        def read(tmp: str) -> np.ndarray:
            return read_geotiff_terrain(Path(tmp))
    else:
        def write(tmp: str) -> None:
            write_csv_grid(grid, Path(tmp))

        def read(tmp: str) -> np.ndarray:
            try:
                return read_csv_grid(Path(tmp), grid.obstacle).terrain
            except ConfigError as e:
                raise OSError(errno.EIO, f"cannot read it back ({e.message})") from None

    def check(tmp: str) -> None:
        back = read(tmp)
        if back.shape != grid.terrain.shape or not np.array_equal(back, grid.terrain):
            raise OSError(errno.EIO, "the file written does not read back as the map (a full "
                          "disk?)")
    atomic_write_file(path, write, check)
    return path


def node_is_locked(grid: Grid, node: tuple[int, int]) -> bool:
    """True when every cell around a node is an obstacle (or outside the map)."""
    x, y = node
    for i, j in ((x - 1, y - 1), (x, y - 1), (x - 1, y), (x, y)):
        if 0 <= i < grid.width and 0 <= j < grid.height and not grid.blocked[j, i]:
            return False
    return True


def grid_for(scenario: MapScenario) -> Grid:
    """The true map of a scenario: its map file (CSV or GeoTIFF), or its seeded random draw.

    Raises ConfigError for a bad map file, an off-map start or goal, or one walled in by obstacles.
    """
    from missionsim.world.raster import is_geotiff, read_geotiff_map

    m, v = scenario.map, scenario.vehicle
    file = scenario.source
    if m.file is not None:
        if is_geotiff(m.file):
            grid = Grid(terrain=read_geotiff_map(m.file, m, file, scenario.limits.max_cells),
                        obstacle=m.obstacle, draws=1)
        else:
            grid = read_csv_grid(m.file, m.obstacle, file, scenario.limits.max_cells)
        scenario.check_map(grid.width, grid.height, file)
        for key in ("start", "goal"):
            if node_is_locked(grid, getattr(v, key)):
                raise ConfigError(file, f"vehicle.{key}", f"{list(getattr(v, key))} is walled in by obstacles on {m.file}")
        return grid
    args = (m.width, m.height, m.seed, tuple(m.terrain_values),
            None if m.probabilities is None else tuple(m.probabilities), m.obstacle,
            (v.start[0], v.start[1]), (v.goal[0], v.goal[1]), file)
    if m.width * m.height > MEMO_CELLS:
        return random_grid(*args)
    return _random_grid_memo(*args)


#: Random maps of at most this many cells are remembered (the last 16 settings: at most ~40 MB).
MEMO_CELLS = 1 << 18


@lru_cache(maxsize=16)
def _random_grid_memo(*args) -> Grid:
    """:func:`random_grid`, remembered for the last few settings (the replications of a campaign
    share their maps); its arrays are read-only, so no caller can change a shared map."""
    grid = random_grid(*args)
    grid.terrain.setflags(write=False)
    grid.blocked.setflags(write=False)
    return grid
