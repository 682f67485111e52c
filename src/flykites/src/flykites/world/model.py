"""The ground-truth world: a FREE/OCCUPIED grid, start positions and its source file."""

import os
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np
from scipy.sparse.csgraph import dijkstra

from ..comm import line_of_sight
from ..config import MAX_RESOLUTION_M, MIN_RESOLUTION_M
from ..errors import InputError
from ..grid import Grid
from . import raster

Point = Tuple[float, float]

MAX_AREA_M2 = 250000.0    # 500 m x 500 m: 25 million cells at 0.1 m, about what fits in memory per robot map
START_SPACING_M = 0.5     # robots stand 0.4-0.6 m apart at the start (paper V-A)
START_MARGIN_M = 0.05     # extra clearance to walls beyond the robot radius
# A non-zero seed moves each start point by up to this much: 0.5 m still gave
# the cave's spread missions of seeds 0, 2 and 3 the very same events.
START_JITTER_M = 1.0


@dataclass
class World:
    """Ground truth of one environment.

    Attributes:
        name: short name (file stem).
        truth: grid whose cells are only FREE (0) or OCCUPIED (100).
        starts: robot start positions (x, y) in metres given by the file (may be empty).
        operator_start: where the operator starts (x, y) in metres.
        source: the file it was read from.
        sensor_range_m: range of a Stage ranger in the file, if any.
        start_names: model names of ``starts`` when the file names them.
    """

    name: str
    truth: Grid
    starts: List[Point]
    operator_start: Point
    source: str
    sensor_range_m: Optional[float] = None
    start_names: List[str] = field(default_factory=list)

    def start_positions(self, n: int, radius_m: float = 0.15, seed: int = 0) -> List[Point]:
        """``n`` robot start points close together near the first start, in metres.

        Every point is a free cell centre with at least ``radius_m + 0.05`` m to the
        nearest obstacle, reachable from the anchor (the first start, else the
        operator start), and at least 0.5 m from the other points.  The file's own
        starts are used first when they satisfy this; the rest are the cells
        nearest the anchor along collision-free paths.

        Seed 0 returns exactly these points in this order.  Any other seed
        shuffles them and moves each to a random allowed cell within
        ``START_JITTER_M`` (same rules, and in line of sight of the first
        point), so that different seeds start different missions: a shuffle
        alone gives the same first merged map.

        Raises:
            InputError: fewer than ``n`` such points exist near the anchor.
        """
        if n <= 0:
            return []
        ok, chosen = self._start_spots(n, radius_m)
        if not seed:
            return chosen
        rng = np.random.default_rng(seed)
        spots = [chosen[int(k)] for k in rng.permutation(n)]
        grid = self.truth
        reach = int(np.ceil(START_JITTER_M / grid.resolution))
        occupied = ~grid.free
        first = grid.cell_of(chosen[0])
        for i, xy in enumerate(spots):
            r0, c0 = grid.cell_of(xy)
            top, left = max(r0 - reach, 0), max(c0 - reach, 0)
            rows, cols = np.nonzero(ok[top:r0 + reach + 1, left:c0 + reach + 1])
            others = spots[:i] + spots[i + 1:]
            for k in rng.permutation(len(rows)):
                cell = (int(rows[k]) + top, int(cols[k]) + left)
                cand = _tidy(grid.center_of(cell))
                if (cand[0] - xy[0]) ** 2 + (cand[1] - xy[1]) ** 2 <= START_JITTER_M ** 2 and \
                        _spaced(cand, others) and line_of_sight(occupied, cell, first):   # all start in link
                    spots[i] = cand
                    break
        return spots

    def _start_spots(self, n: int, radius_m: float) -> Tuple[np.ndarray, List[Point]]:
        """The cells allowed as starts (bool, grid shape) and the ``n`` seed-0 start points."""
        grid = self.truth
        free = grid.free
        clear = raster.clearance_m(free, grid.resolution) >= radius_m + START_MARGIN_M
        anchor_xy = self.starts[0] if self.starts else self.operator_start
        anchor = raster.nearest_true(clear, grid.cell_of(anchor_xy), max_cells=2.0 / grid.resolution)
        if anchor is None:
            raise InputError(self.source, f"no free cell with {radius_m + START_MARGIN_M:.2f} m "
                             f"clearance near the start {anchor_xy}")
        trav = raster.traversable(free, grid.resolution, radius_m)
        # Geodesic distances from the anchor, cut off at a radius that holds many robots.
        graph = raster.grid_graph(trav | clear, grid.resolution)
        limit = max(6.0, 1.5 * START_SPACING_M * np.sqrt(n) * 4)
        dist = dijkstra(graph, indices=anchor[0] * grid.width + anchor[1], limit=limit)
        dist = dist.reshape(grid.shape)
        ok = clear & np.isfinite(dist)
        chosen: List[Point] = []
        for xy in self.starts:
            cell = grid.cell_of(xy)
            if grid.inside(cell) and ok[cell] and _spaced(xy, chosen):
                chosen.append((float(xy[0]), float(xy[1])))
            if len(chosen) == n:
                return ok, chosen
        rows, cols = np.nonzero(ok)
        order = np.lexsort((cols, rows, dist[rows, cols]))
        for k in order:
            xy = _tidy(grid.center_of((int(rows[k]), int(cols[k]))))
            if _spaced(xy, chosen):
                chosen.append(xy)
                if len(chosen) == n:
                    return ok, chosen
        raise InputError(self.source, f"room for only {len(chosen)} of {n} robots near the start")


def _tidy(xy: Point) -> Point:
    """Round a cell centre to micrometres (drops float noise such as 2.5500000000000003)."""
    return (round(float(xy[0]), 6), round(float(xy[1]), 6))


def _spaced(xy: Point, chosen: List[Point], spacing: float = START_SPACING_M) -> bool:
    return all((xy[0] - p[0]) ** 2 + (xy[1] - p[1]) ** 2 >= spacing ** 2 - 1e-9 for p in chosen)


def bottom_left_start(grid: Grid, radius_m: float = 0.15) -> Point:
    """Centre of the free cell nearest the bottom-left corner (MAPS.md convention).

    Only cells with ``radius_m + 0.05`` m clearance that lie in the largest region a
    robot of ``radius_m`` can move in are considered, so a sealed closet in a corner
    is never chosen.

    Raises:
        InputError: the map has no such cell.
    """
    free = grid.free
    trav = raster.traversable(free, grid.resolution, radius_m)
    labels, count = raster.label8(trav)
    if count == 0:
        raise InputError("<map>", "the map has no free space wide enough for a robot")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    main = labels == int(np.argmax(sizes))
    clear = main & (raster.clearance_m(free, grid.resolution) >= radius_m + START_MARGIN_M)
    if not clear.any():
        clear = main
    cell = raster.nearest_true(clear, (0, 0))
    assert cell is not None
    return _tidy(grid.center_of(cell))


def load_world(path: str, resolution: float = 0.1,
               image_resolution: Optional[float] = None) -> World:
    """Load a world by its extension.

    ``.world``: Stage worldfile; ``.yaml``/``.yml``: ROS map_server map;
    ``.png``/``.pgm``: plain image at ``image_resolution`` m/pixel (default 0.1).
    The truth grid has ``resolution`` m/cell (conservative resampling).

    Raises:
        InputError: unknown extension or malformed file (with line and field).
    """
    if not MIN_RESOLUTION_M <= resolution <= MAX_RESOLUTION_M:
        raise InputError("<cli>", f"resolution must be in [{MIN_RESOLUTION_M:g}, {MAX_RESOLUTION_M:g}] m/cell, "
                                  f"got {resolution!r}", field="resolution")
    ext = os.path.splitext(path)[1].lower()
    if ext == ".world":
        from .stage import load_stage_world
        return load_stage_world(path, resolution)
    if ext in (".yaml", ".yml"):
        from .mapserver import load_mapserver
        return load_mapserver(path, resolution)
    if ext in (".png", ".pgm"):
        from .image import load_image_world
        return load_image_world(path, resolution, 0.1 if image_resolution is None else image_resolution)
    raise InputError(path, "unknown world format (expected .world, .yaml, .png or .pgm)")
