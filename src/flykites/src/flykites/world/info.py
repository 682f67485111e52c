"""Facts about a world: areas, connectivity and how many relays each task needs."""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.sparse.csgraph import dijkstra

from ..grid import Grid
from . import raster
from .model import World
from .tasks import TaskSpec

Point = Tuple[float, float]
Cell = Tuple[int, int]


def _line_of_sight(occupied: np.ndarray, a: Cell, b: Cell) -> bool:
    """True if no occupied cell lies on the segment between the centres of a and b.

    Symmetric (the endpoints are put in a canonical order before sampling).
    Samples at half-cell steps, so no cell the segment crosses deeply is missed.
    """
    if tuple(b) < tuple(a):
        a, b = b, a
    n = int(2 * max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 1
    t = np.linspace(0.0, 1.0, n + 1)
    rows = np.rint(a[0] + t * (b[0] - a[0])).astype(np.int64)
    cols = np.rint(a[1] + t * (b[1] - a[1])).astype(np.int64)
    return not bool(occupied[rows, cols].any())


def _path_tree(grid: Grid, source: Cell, radius_m: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shortest collision-free paths from ``source`` for a disc robot.

    Returns (dist_m, predecessors, traversable) over the flattened grid.
    """
    trav = raster.traversable(grid.free, grid.resolution, radius_m)
    graph = raster.grid_graph(trav, grid.resolution)
    dist, pred = dijkstra(graph, indices=source[0] * grid.width + source[1],
                          return_predecessors=True)
    return dist, pred, trav


def _snap(trav: np.ndarray, grid: Grid, xy: Point) -> Optional[Cell]:
    """The traversable cell nearest ``xy`` within 0.5 m (a point hugging a wall)."""
    cell = grid.cell_of(xy)
    if grid.inside(cell) and trav[cell]:
        return cell
    return raster.nearest_true(trav, cell, max_cells=0.5 / grid.resolution)


def _unwind(pred: np.ndarray, width: int, target: int) -> List[Cell]:
    """Cells from ``target`` back to the Dijkstra source."""
    out = []
    node = target
    while node >= 0:
        out.append((node // width, node % width))
        node = int(pred[node])
    return out


def anchors_along(path: Sequence[Cell], occupied: np.ndarray, link_cells: float) -> List[int]:
    """Relay anchors on a path (III-B1): indices into ``path``, first and last included.

    From the current anchor, the next one is the largest later index still in
    line of sight and within ``link_cells`` of it.
    """
    pts = np.asarray(path, dtype=float)
    anchors = [0]
    last = len(path) - 1
    while anchors[-1] < last:
        k = anchors[-1]
        rest = np.arange(k + 1, last + 1)
        d = np.hypot(pts[rest, 0] - pts[k, 0], pts[rest, 1] - pts[k, 1])
        nxt = k + 1  # consecutive path cells always see each other
        for j in rest[d <= link_cells][::-1]:
            if _line_of_sight(occupied, path[k], path[int(j)]):
                nxt = int(j)
                break
        anchors.append(nxt)
    return anchors


def relays_needed(world: World, from_xy: Point, to_xy: Point, link_range_m: float = 5.0,
                  radius_m: float = 0.15) -> Optional[int]:
    """Relays a chain from ``from_xy`` to ``to_xy`` needs on the ground truth.

    The chain follows the shortest collision-free path for a robot of
    ``radius_m``; anchors are placed greedily (III-B1), links need line of sight
    and at most ``link_range_m``.  Returns the number of anchors strictly between
    the two ends, or None if there is no path.
    """
    grid = world.truth
    trav = raster.traversable(grid.free, grid.resolution, radius_m)
    src = _snap(trav, grid, from_xy)
    dst = _snap(trav, grid, to_xy)
    if src is None or dst is None:
        return None
    dist, pred, _ = _path_tree(grid, dst, radius_m)
    node = src[0] * grid.width + src[1]
    if not np.isfinite(dist[node]):
        return None
    path = _unwind(pred, grid.width, node)   # from from_xy to to_xy
    return max(0, len(anchors_along(path, grid.occupied, link_range_m / grid.resolution)) - 2)


def world_info(world: World, tasks: Optional[Sequence[TaskSpec]] = None, robots: int = 8,
               radius_m: float = 0.15, link_range_m: float = 5.0) -> Dict[str, Any]:
    """Summary of a world (JSON-ready).

    Keys: name, width_m, height_m, resolution_m, cells [h, w], free_area_m2,
    reachable_area_m2, components (8-connected free components after erosion by
    the robot radius), start_cells ([row, col] of ``robots`` start positions),
    operator_start, sensor_range_m, tasks (id, location, reachable,
    relays_from_start: relays a chain from the task to the operator start needs).
    """
    grid = world.truth
    res = grid.resolution
    free = grid.free
    trav = raster.traversable(free, res, radius_m)
    _, components = raster.label8(trav)
    op_cell = _snap(trav, grid, world.operator_start)
    reach = (raster.reachable_free(free, res, radius_m, op_cell) if op_cell is not None
             else np.zeros_like(free))
    starts = world.start_positions(robots, radius_m) if robots > 0 else []
    out: Dict[str, Any] = {
        "name": world.name,
        "source": world.source,
        "width_m": round(grid.width * res, 6),
        "height_m": round(grid.height * res, 6),
        "resolution_m": res,
        "cells": [grid.height, grid.width],
        "free_area_m2": round(float(free.sum()) * res * res, 2),
        "reachable_area_m2": round(float(reach.sum()) * res * res, 2),
        "components": components,
        "operator_start": [round(v, 6) for v in world.operator_start],
        "start_cells": [list(grid.cell_of(p)) for p in starts],
        "sensor_range_m": world.sensor_range_m,
        "tasks": [],
    }
    if tasks:
        if op_cell is None:
            dist = pred = None
        else:
            dist, pred, _ = _path_tree(grid, op_cell, radius_m)
        for task in tasks:
            cell = _snap(trav, grid, task.location)
            relays = None
            if cell is not None and dist is not None:
                node = cell[0] * grid.width + cell[1]
                if np.isfinite(dist[node]):
                    path = _unwind(pred, grid.width, node)   # from the task to the start
                    relays = max(0, len(anchors_along(path, grid.occupied, link_range_m / res)) - 2)
            out["tasks"].append({"id": task.id, "location": list(task.location),
                                 "priority": task.priority, "duration_s": task.duration_s,
                                 "reachable": relays is not None, "relays_from_start": relays})
    return out


__all__ = ["relays_needed", "world_info", "anchors_along"]
