"""Assistance task files (paper II: phi_k = (p_k, rho_k, T_k)).

Format (YAML)::

    tasks:
      - {id: 1, location: [12.5, 30.0], priority: 2, duration_s: 60}
      - id: 2
        location: [40.0, 8.5]
        priority: 1
        duration_s: 45

``location`` is in metres in the world frame, ``priority`` > 0 (rho_k; larger
is more urgent), ``duration_s`` > 0 (T_k, how long the chain must hold).
"""

import math
import os
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError, did_you_mean
from ..yamlio import line_of, load_yaml
from . import raster
from .model import World

TASK_FIELDS = ("id", "location", "priority", "duration_s")
MAX_TASK_ID = 2 ** 31 - 1      # int32 in flykites_msgs
TASK_CLEARANCE_M = 0.4   # tasks stand this far from walls so a robot can reach them


@dataclass(frozen=True)
class TaskSpec:
    """One assistance task: id, location (x, y) in metres, priority rho, duration T in seconds."""

    id: int
    location: Tuple[float, float]
    priority: float
    duration_s: float


def tasks_never_seen(world: World, tasks: Sequence["TaskSpec"], radius_m: float, range_m: float) -> List[int]:
    """Ids of the tasks no robot can ever see (eq. 2): no free cell that a robot
    of radius ``radius_m`` reaches from the operator start lies in the task
    location's line of sight within ``range_m`` metres.  Line of sight is
    symmetric, so one scan from each task location decides.  A mission with
    such a task cannot end before its time limit."""
    from ..sensing import RangeSensor
    grid = world.truth
    reach = raster.reachable_free(grid.free, grid.resolution, radius_m, grid.cell_of(world.operator_start))
    sensor = RangeSensor(grid, range_m)
    never = []
    for t in tasks:
        patch = sensor.scan(t.location)
        h, w = patch.data.shape
        window = reach[patch.row0:patch.row0 + h, patch.col0:patch.col0 + w]
        if not (window & (patch.data == 0)).any():
            never.append(t.id)
    return never


def tasks_file_beside(world_path: str) -> Optional[str]:
    """The task file found by default for a world: ``X.tasks.yaml`` beside
    ``X.world`` (or ``X.yaml``, ``X.png``), or None when there is none."""
    candidate = os.path.splitext(world_path)[0] + ".tasks.yaml"
    return candidate if os.path.exists(candidate) else None


def load_tasks_beside(world_path: str, world: Optional[World] = None) -> List["TaskSpec"]:
    """The tasks of :func:`tasks_file_beside` (for tools that need a task file).

    Raises:
        InputError: there is no ``X.tasks.yaml`` beside the world, or it is bad.
    """
    path = tasks_file_beside(world_path)
    if path is None:
        expected = os.path.splitext(world_path)[0] + ".tasks.yaml"
        raise InputError(world_path, f"no task file beside the world (expected {expected})")
    return load_tasks(path, world)


def load_tasks(path: str, world: Optional[World] = None) -> List[TaskSpec]:
    """Read and validate a task file.

    Checks: a top-level ``tasks`` list of mappings with exactly the fields
    id (unique int, 0 .. 2^31 - 1), location (two numbers), priority (> 0), duration_s (> 0);
    with ``world`` also that each location is inside the map on a free cell.

    Raises:
        InputError: naming the file, the line and the field.
    """
    data, lines = load_yaml(path)
    if not isinstance(data, dict) or "tasks" not in data:
        raise InputError(path, "expected a mapping with a 'tasks' list", line=line_of(lines, ()),
                         field="tasks")
    items = data["tasks"]
    if items is None:
        items = []
    if not isinstance(items, list):
        raise InputError(path, "expected a list of tasks", line=line_of(lines, ("tasks",)),
                         field="tasks")
    for key in data:
        if key != "tasks":
            raise InputError(path, "unknown key (expected only 'tasks')",
                             line=line_of(lines, (key,)), field=str(key))
    tasks: List[TaskSpec] = []
    seen: Dict[int, int] = {}
    for index, item in enumerate(items):
        at = ("tasks", index)
        if not isinstance(item, dict):
            raise InputError(path, f"task {index + 1}: expected a mapping with {', '.join(TASK_FIELDS)}",
                             line=line_of(lines, at), field="tasks")
        for key in item:
            if key not in TASK_FIELDS:
                raise InputError(path, f"unknown task field{did_you_mean(key, TASK_FIELDS)} "
                                       f"(expected {', '.join(TASK_FIELDS)})",
                                 line=line_of(lines, at + (key,)), field=str(key))
        for key in TASK_FIELDS:
            if key not in item:
                raise InputError(path, f"task {index + 1}: missing field", line=line_of(lines, at),
                                 field=key)

        def fail(key: str, message: str) -> InputError:
            return InputError(path, message, line=line_of(lines, at + (key,)), field=key)

        tid = item["id"]
        if isinstance(tid, bool) or not isinstance(tid, int):
            raise fail("id", f"expected a whole number, got {tid!r}")
        if not 0 <= tid <= MAX_TASK_ID:
            # The messages carry ids as int32, and -1 means "no task" in plan events.
            raise fail("id", f"expected a whole number from 0 to {MAX_TASK_ID}, got {tid}")
        if tid in seen:
            raise fail("id", f"duplicate task id {tid} (first on line {seen[tid]})")
        seen[tid] = line_of(lines, at + ("id",))
        loc = item["location"]
        if not isinstance(loc, list) or len(loc) != 2 or not all(_is_number(v) for v in loc):
            raise fail("location", f"expected [x, y] in metres, got {loc!r}")
        xy = (float(loc[0]), float(loc[1]))
        for key in ("priority", "duration_s"):
            value = item[key]
            if not _is_number(value):
                raise fail(key, f"expected a number, got {value!r}")
            if not value > 0:
                raise fail(key, f"must be > 0, got {value!r}")
        if world is not None:
            grid = world.truth
            cell = grid.cell_of(xy)
            if not grid.inside(cell):
                x0, y0 = grid.origin
                w, h = grid.size_m
                raise fail("location", f"({xy[0]:g}, {xy[1]:g}) is outside the map "
                           f"[{x0:g}, {x0 + w:g}] x [{y0:g}, {y0 + h:g}] of {world.source}")
            if grid.data[cell] != 0:
                raise fail("location", f"({xy[0]:g}, {xy[1]:g}) is on an obstacle of {world.source}")
        tasks.append(TaskSpec(tid, xy, float(item["priority"]), float(item["duration_s"])))
    return tasks


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def save_tasks(path: str, tasks: Sequence[TaskSpec], comment: Optional[str] = None) -> None:
    """Write tasks in the format :func:`load_tasks` reads (one flow mapping per task)."""
    out: List[str] = []
    for text in (comment or "").splitlines():
        out.append(f"# {text}".rstrip())
    out.append("tasks:")
    for t in tasks:
        out.append(f"  - {{id: {int(t.id)}, location: [{_num(t.location[0])}, {_num(t.location[1])}], "
                   f"priority: {_num(t.priority)}, duration_s: {_num(t.duration_s)}}}")
    if not tasks:
        out[-1] = "tasks: []"
    with open(path, "w", encoding="utf-8") as handle:
        handle.write("\n".join(out) + "\n")


def _num(value: float) -> str:
    value = float(value)
    return str(int(value)) if value.is_integer() else repr(value)


def random_tasks(world: World, k: int, seed: int, min_separation_m: float = 8.0,
                 radius_m: float = 0.15) -> List[TaskSpec]:
    """``k`` deterministic tasks spread over the reachable free space.

    Candidates are cells reachable from the operator start by a robot of
    ``radius_m`` with >= 0.4 m clearance to walls.  The first is drawn with
    ``seed``; each next one is the candidate farthest from those already chosen
    and from the operator start (farthest-point sampling), which must be
    >= ``min_separation_m`` away.
    Durations are 30-90 s (multiples of 5), priorities 1-3.

    Raises:
        InputError: fewer than ``k`` tasks fit with that separation.
    """
    if k <= 0:
        return []
    rng = np.random.default_rng(seed)
    grid = world.truth
    reach = raster.reachable_free(grid.free, grid.resolution, radius_m,
                                  grid.cell_of(world.operator_start))
    ok = reach & (raster.clearance_m(grid.free, grid.resolution) >= TASK_CLEARANCE_M)
    cells = np.argwhere(ok)
    if cells.shape[0] == 0:
        raise InputError(world.source, "no reachable free cell for tasks")
    pts = grid.centers_of(cells)
    chosen = [int(rng.integers(pts.shape[0]))]
    # The operator start counts as taken, so no task lands beside it.
    sx, sy = world.operator_start
    d = np.minimum(np.hypot(pts[:, 0] - sx, pts[:, 1] - sy),
                   np.hypot(pts[:, 0] - pts[chosen[0], 0], pts[:, 1] - pts[chosen[0], 1]))
    while len(chosen) < k:
        nxt = int(np.argmax(d))
        if d[nxt] < min_separation_m:
            raise InputError(world.source, f"only {len(chosen)} of {k} tasks fit "
                             f"{min_separation_m:g} m apart")
        chosen.append(nxt)
        d = np.minimum(d, np.hypot(pts[:, 0] - pts[nxt, 0], pts[:, 1] - pts[nxt, 1]))
    out = []
    for i, c in enumerate(chosen, start=1):
        out.append(TaskSpec(i, (round(float(pts[c, 0]), 6), round(float(pts[c, 1]), 6)),
                            float(rng.integers(1, 4)), float(5 * rng.integers(6, 19))))
    return out


__all__ = ["TaskSpec", "load_tasks", "load_tasks_beside", "tasks_file_beside", "save_tasks", "random_tasks", "TASK_CLEARANCE_M"]
