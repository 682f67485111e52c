"""Fault injection for the embedded simulator: a YAML schedule and its injector.

Format (YAML)::

    faults:
      - {type: robot_death, robot: 3, time_s: 300}
      - {type: stuck, robot: 2, time_s: 500, duration_s: 120}
      - {type: message_loss, p: 0.2}
      - {type: link_flicker, p: 0.1}
      - {type: blocked_path, time_s: 400, at: [12.0, 3.5], radius_m: 0.5}
      - {type: operator_reject, task: 2}
      - {type: operator_postpone, task: 3, delay_s: 120}

Robots are numbered 1..N as in the ring (``robot_name(i)``); times are
mission seconds; ``at`` is in metres in the world frame.

* ``robot_death``: from ``time_s`` on the robot never moves, senses or talks.
* ``stuck``: the robot's wheels do not turn during ``[time_s, time_s + duration_s)``;
  its software keeps running.
* ``message_loss`` / ``link_flicker``: the radio drops each packet with
  probability ``p`` / links beyond 80 % of the range drop out with probability
  ``p`` per step (:class:`flykites.sim.radio.Radio`), for the whole mission.
* ``blocked_path``: at ``time_s`` the free cells within ``radius_m`` of ``at``
  become obstacles in the ground truth (a rock fall, a closed door), except
  cells under a robot's body.  A region the rock seals off leaves the
  coverage reference (the reachable free area), except what the operator's
  map already holds (:func:`reachable_after_block`).  A robot whose path runs into them gets
  ``NavStatus.FAILED`` with its path cleared, and takes a fresh scan, so it
  replans around the obstacle it now sees (the engine itself does no
  collision checks; the injector plays move_base's part for these cells).
* ``operator_reject`` / ``operator_postpone``: scripted decisions of the
  operator for a task (III-B3); the schedule only stores them
  (:meth:`FaultSchedule.operator_decision`), the operator agent reads them.
"""

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..agents.interface import OPERATOR, NavStatus, robot_name
from ..errors import InputError, did_you_mean
from ..grid import FREE, OCCUPIED
from ..mapping import reachable_mask
from ..yamlio import line_of, load_yaml

Point = Tuple[float, float]

LOOKAHEAD_M = 1.5         # a path is checked this far ahead of the robot (local costmap size)
DEFAULT_RADIUS_M = 0.5    # radius of a blocked_path obstacle when the file gives none


# ----------------------------------------------------------------------------- fault types

@dataclass(frozen=True)
class RobotDeath:
    robot: int
    time_s: float
    line: Optional[int] = field(default=None, compare=False)
    type = "robot_death"


@dataclass(frozen=True)
class Stuck:
    robot: int
    time_s: float
    duration_s: float
    line: Optional[int] = field(default=None, compare=False)
    type = "stuck"


@dataclass(frozen=True)
class MessageLoss:
    p: float
    line: Optional[int] = field(default=None, compare=False)
    type = "message_loss"


@dataclass(frozen=True)
class LinkFlicker:
    p: float
    line: Optional[int] = field(default=None, compare=False)
    type = "link_flicker"


@dataclass(frozen=True)
class BlockedPath:
    time_s: float
    at: Point
    radius_m: float = DEFAULT_RADIUS_M
    line: Optional[int] = field(default=None, compare=False)
    type = "blocked_path"


@dataclass(frozen=True)
class OperatorReject:
    task: int
    line: Optional[int] = field(default=None, compare=False)
    type = "operator_reject"


@dataclass(frozen=True)
class OperatorPostpone:
    task: int
    delay_s: float
    line: Optional[int] = field(default=None, compare=False)
    type = "operator_postpone"


Fault = Union[RobotDeath, Stuck, MessageLoss, LinkFlicker, BlockedPath, OperatorReject,
              OperatorPostpone]
FAULT_TYPES = {cls.type: cls for cls in (RobotDeath, Stuck, MessageLoss, LinkFlicker, BlockedPath,
                                         OperatorReject, OperatorPostpone)}
TIMED = (RobotDeath, Stuck, BlockedPath)

# Per type: (required fields, optional fields) -> field kind.
_FIELDS: Dict[str, Tuple[Dict[str, str], Dict[str, str]]] = {
    "robot_death": ({"robot": "robot", "time_s": "time"}, {}),
    "stuck": ({"robot": "robot", "time_s": "time", "duration_s": "duration"}, {}),
    "message_loss": ({"p": "prob"}, {}),
    "link_flicker": ({"p": "prob"}, {}),
    "blocked_path": ({"time_s": "time", "at": "point"}, {"radius_m": "duration"}),
    "operator_reject": ({"task": "task"}, {}),
    "operator_postpone": ({"task": "task", "delay_s": "duration"}, {}),
}


@dataclass
class FaultSchedule:
    """The faults of one mission, in file order.

    Attributes:
        faults: the fault objects.
        source: the file they came from (for error messages).
    """

    faults: List[Fault] = field(default_factory=list)
    source: str = "<schedule>"

    def of_type(self, cls: type) -> List[Fault]:
        return [f for f in self.faults if isinstance(f, cls)]

    @property
    def loss_p(self) -> float:
        """Packet loss probability (0 when the schedule has no message_loss)."""
        found = self.of_type(MessageLoss)
        return float(found[-1].p) if found else 0.0

    @property
    def flicker_p(self) -> float:
        found = self.of_type(LinkFlicker)
        return float(found[-1].p) if found else 0.0

    def operator_decision(self, task_id: int) -> Optional[Fault]:
        """The scripted operator decision for a task (OperatorReject or
        OperatorPostpone), or None: the operator then decides as usual."""
        for f in self.faults:
            if isinstance(f, (OperatorReject, OperatorPostpone)) and f.task == task_id:
                return f
        return None

    def to_dicts(self) -> List[Dict[str, Any]]:
        """The faults as plain dicts in the file format (for metrics.json and reports)."""
        out = []
        for f in self.faults:
            entry: Dict[str, Any] = {"type": f.type}
            for name in list(_FIELDS[f.type][0]) + list(_FIELDS[f.type][1]):
                value = getattr(f, name)
                entry[name] = list(value) if isinstance(value, tuple) else value
            out.append(entry)
        return out


# ----------------------------------------------------------------------------- loading

def load_faults(path: str) -> FaultSchedule:
    """Read and validate a fault file (format in the module docstring).

    Raises:
        InputError: naming the file, the line and the field, for an unreadable
        or non-YAML file, an unknown type or field, a missing field, a wrong
        type, or a value out of range (p outside [0, 1], negative times,
        non-positive durations or radii, robot index < 1), or a second
        message_loss / link_flicker entry.
    """
    data, lines = load_yaml(path)
    if data is None:
        data = {"faults": []}
    if not isinstance(data, dict) or "faults" not in data:
        raise InputError(path, "expected a mapping with a 'faults' list", line=line_of(lines, ()),
                         field="faults")
    for key in data:
        if key != "faults":
            raise InputError(path, "unknown key (expected only 'faults')",
                             line=line_of(lines, (key,)), field=str(key))
    items = data["faults"]
    if items is None:
        items = []
    if not isinstance(items, list):
        raise InputError(path, "expected a list of faults", line=line_of(lines, ("faults",)),
                         field="faults")
    faults: List[Fault] = []
    once: Dict[str, int] = {}
    for index, item in enumerate(items):
        fault = _parse_fault(path, lines, index, item)
        if fault.type in ("message_loss", "link_flicker"):
            if fault.type in once:
                raise InputError(path, f"a second {fault.type} entry (first on line {once[fault.type]})",
                                 line=fault.line, field="type")
            once[fault.type] = fault.line or 0
        faults.append(fault)
    return FaultSchedule(faults, source=path)


def _parse_fault(path: str, lines: Dict[Tuple[Any, ...], int], index: int, item: Any) -> Fault:
    at = ("faults", index)
    line = line_of(lines, at)
    if not isinstance(item, dict):
        raise InputError(path, f"fault {index + 1}: expected a mapping with a 'type'", line=line,
                         field="faults")
    kind = item.get("type")
    if "type" not in item:
        raise InputError(path, f"fault {index + 1}: missing field", line=line, field="type")
    if not isinstance(kind, str) or kind not in _FIELDS:
        raise InputError(path, f"unknown fault type {kind!r}{did_you_mean(kind, _FIELDS)} "
                               f"(expected one of: {', '.join(sorted(_FIELDS))})",
                         line=line_of(lines, at + ("type",)), field="type")
    required, optional = _FIELDS[kind]
    for key in item:
        if key != "type" and key not in required and key not in optional:
            allowed = ", ".join(["type"] + list(required) + list(optional))
            raise InputError(path, f"unknown field for {kind}"
                                   f"{did_you_mean(key, ['type', *required, *optional])} (expected {allowed})",
                             line=line_of(lines, at + (key,)), field=str(key))
    for key in required:
        if key not in item:
            raise InputError(path, f"fault {index + 1} ({kind}): missing field", line=line, field=key)
    values: Dict[str, Any] = {}
    for key, how in list(required.items()) + list(optional.items()):
        if key in item:
            values[key] = _value(path, line_of(lines, at + (key,)), key, how, item[key])
    return FAULT_TYPES[kind](line=line, **values)


def _value(path: str, line: int, key: str, how: str, value: Any) -> Any:
    """Check one field's type and range; returns the value in its Python type."""
    def fail(message: str) -> InputError:
        return InputError(path, message, line=line, field=key)

    if how in ("robot", "task"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(f"expected a whole number, got {value!r}")
        if how == "robot" and value < 1:
            raise fail(f"robots are numbered from 1, got {value}")
        return int(value)
    if how == "point":
        if not isinstance(value, list) or len(value) != 2 or not all(_is_number(v) for v in value):
            raise fail(f"expected [x, y] in metres, got {value!r}")
        return (float(value[0]), float(value[1]))
    if not _is_number(value):
        raise fail(f"expected a number, got {value!r}")
    value = float(value)
    if how == "prob" and not 0.0 <= value <= 1.0:
        raise fail(f"must be in [0, 1], got {value:g}")
    if how == "time" and value < 0.0:
        raise fail(f"must be >= 0, got {value:g}")
    if how == "duration" and not value > 0.0:
        raise fail(f"must be > 0, got {value:g}")
    return value


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_schedule(schedule: FaultSchedule, robots: int, world: Any = None,
                   task_ids: Optional[Sequence[int]] = None) -> None:
    """Check a schedule against a mission: robot indices <= ``robots``,
    blocked_path centres inside the map of ``world``, task ids among ``task_ids``.

    Raises:
        InputError: naming the fault's file and line.
    """
    src = schedule.source
    for f in schedule.faults:
        if isinstance(f, (RobotDeath, Stuck)) and f.robot > robots:
            raise InputError(src, f"robot {f.robot} does not exist (the mission has {robots} robots)",
                             line=f.line, field="robot")
        if isinstance(f, BlockedPath) and world is not None:
            grid = world.truth
            if not grid.inside(grid.cell_of(f.at)):
                x0, y0 = grid.origin
                w, h = grid.size_m
                raise InputError(src, f"({f.at[0]:g}, {f.at[1]:g}) is outside the map "
                                 f"[{x0:g}, {x0 + w:g}] x [{y0:g}, {y0 + h:g}]", line=f.line, field="at")
        if isinstance(f, (OperatorReject, OperatorPostpone)) and task_ids is not None \
                and f.task not in set(task_ids):
            raise InputError(src, f"no task with id {f.task}", line=f.line, field="task")


# ----------------------------------------------------------------------------- random schedules

def random_faults(seed: int, robots: int, horizon_s: float) -> FaultSchedule:
    """A seeded schedule for soak runs: one robot death (only with >= 2 robots),
    one stuck robot (30-120 s), message loss and link flicker with p in [0.02, 0.1].

    Fault times fall in [0.1, 0.6] x ``horizon_s`` so they happen while the
    fleet is still exploring.
    """
    if robots < 1 or not horizon_s > 0:
        raise ValueError(f"need robots >= 1 and horizon_s > 0, got {robots}, {horizon_s}")
    rng = np.random.default_rng(seed)
    faults: List[Fault] = []
    order = rng.permutation(robots) + 1
    if robots >= 2:
        faults.append(RobotDeath(int(order[0]), round(float(rng.uniform(0.2, 0.6)) * horizon_s, 1)))
    stuck_robot = int(order[1] if robots >= 2 else order[0])
    faults.append(Stuck(stuck_robot, round(float(rng.uniform(0.1, 0.5)) * horizon_s, 1),
                        round(float(rng.uniform(30.0, 120.0)), 1)))
    faults.append(MessageLoss(round(float(rng.uniform(0.02, 0.1)), 3)))
    faults.append(LinkFlicker(round(float(rng.uniform(0.02, 0.1)), 3)))
    return FaultSchedule(faults, source=f"<random seed {seed}>")


# ----------------------------------------------------------------------------- injection

@dataclass(frozen=True)
class InjectedFault:
    """What the injector did: at mission time ``time_s``, fault ``type`` on ``robot``."""

    time_s: float
    type: str
    robot: Optional[str] = None
    detail: Tuple[Tuple[str, Any], ...] = ()

    def as_dict(self) -> Dict[str, Any]:
        out: Dict[str, Any] = {"time_s": self.time_s, "type": self.type, "robot": self.robot}
        out.update(dict(self.detail))
        return out


class FaultInjector:
    """Applies a :class:`FaultSchedule` to an :class:`~flykites.sim.engine.Engine`.

    Use it as a pre-step hook (``injector.before_step(engine)`` right before
    every ``engine.step()``; a fault at ``time_s`` then acts from the first step
    whose time is >= ``time_s``, before that step's motion) or as an engine
    observer (``engine.observers.append(injector)``; the fault then acts after
    the motion of that step), or both: each fault is applied once, by whichever
    comes first.  Either way a robot killed at ``time_s`` stands still at every
    later time.

    Attributes:
        events: :class:`InjectedFault` records, in order.
        blocked: bool mask (grid shape) of the cells made obstacles so far, or None.
    """

    def __init__(self, schedule: FaultSchedule) -> None:
        self.schedule = schedule
        self.events: List[InjectedFault] = []
        self.blocked: Optional[np.ndarray] = None
        self._pending = sorted((f for f in schedule.faults if isinstance(f, TIMED)),
                               key=lambda f: f.time_s)
        self._started = False

    def __call__(self, engine: Any) -> None:
        self._apply(engine, engine.time_s)

    def before_step(self, engine: Any) -> None:
        """Apply the faults due at the time of the step the engine runs next."""
        upcoming = engine.time_s + engine.config.dt_s if engine.steps > 0 else engine.time_s
        self._apply(engine, upcoming)

    def event_dicts(self) -> List[Dict[str, Any]]:
        return [e.as_dict() for e in self.events]

    # -- internals ------------------------------------------------------------------
    def _apply(self, engine: Any, now: float) -> None:
        if not self._started:
            self._start(engine, now)
        while self._pending and self._pending[0].time_s <= now + 1e-9:
            self._inject(engine, self._pending.pop(0), now)
        if self.blocked is not None:
            self._check_paths(engine, now, LOOKAHEAD_M)

    def _start(self, engine: Any, now: float) -> None:
        self._started = True
        robots = sum(1 for b in engine.bodies.values() if b.is_robot)
        check_schedule(self.schedule, robots, _TruthOnly(engine.truth))
        loss, flicker = self.schedule.loss_p, self.schedule.flicker_p
        if loss > 0.0:
            engine.radio.loss_p = loss
            self.events.append(InjectedFault(now, "message_loss", None, (("p", loss),)))
        if flicker > 0.0:
            engine.radio.flicker_p = flicker
            self.events.append(InjectedFault(now, "link_flicker", None, (("p", flicker),)))

    def _inject(self, engine: Any, fault: Fault, now: float) -> None:
        if isinstance(fault, RobotDeath):
            name = robot_name(fault.robot)
            engine.kill(name)
            self.events.append(InjectedFault(now, fault.type, name))
        elif isinstance(fault, Stuck):
            name = robot_name(fault.robot)
            until = fault.time_s + fault.duration_s
            body = engine.bodies[name]
            body.stuck_until_s = max(body.stuck_until_s, until)
            self.events.append(InjectedFault(now, fault.type, name, (("until_s", until),)))
        elif isinstance(fault, BlockedPath):
            cells = block_cells(engine, fault.at, fault.radius_m)
            self.events.append(InjectedFault(now, fault.type, None,
                                             (("at", list(fault.at)), ("cells", int(cells.sum())))))
            if cells.any():
                self.blocked = cells if self.blocked is None else self.blocked | cells
                self._check_paths(engine, now, math.inf)

    def _check_paths(self, engine: Any, now: float, ahead_m: float) -> None:
        """Fail the goal of every moving body whose path runs into blocked cells
        within ``ahead_m`` metres (inf: the whole remaining path)."""
        assert self.blocked is not None
        for name in engine.order:
            body = engine.bodies[name]
            if not body.alive or body.nav != NavStatus.ACTIVE or not body.path:
                continue
            if path_hits(self.blocked, engine.truth, body.xy, body.path, ahead_m):
                body.path = []
                body.nav = NavStatus.FAILED
                body.since_scan_m = math.inf   # scan now: the robot must see what stopped it
                self.events.append(InjectedFault(now, "path_blocked", name))


@dataclass(frozen=True)
class _TruthOnly:
    """What :func:`check_schedule` reads of a world."""

    truth: Any


def block_cells(engine: Any, at: Point, radius_m: float) -> np.ndarray:
    """Turn the free truth cells within ``radius_m`` of ``at`` into obstacles,
    sparing cells within a robot radius (+1 cell) of any body, and refresh the
    engine's sensor and link model caches of the truth.

    Returns:
        bool (h, w): the cells that changed.
    """
    truth = engine.truth
    res = truth.resolution
    h, w = truth.shape
    centres = _cell_centres(truth)
    cells = (np.hypot(centres[0] - at[0], centres[1] - at[1]) <= radius_m) & (truth.data == FREE)
    spare = engine.config.robot_radius_m + res
    for body in engine.bodies.values():
        cells &= np.hypot(centres[0] - body.x, centres[1] - body.y) > spare
    if not cells.any():
        return cells
    truth.data[cells] = OCCUPIED
    _refresh_sensor(engine.sensor, cells)
    blocked = getattr(engine.radio.model, "_blocked", None)
    if isinstance(blocked, np.ndarray) and blocked.shape == (h, w):
        blocked[cells] = True
    # The coverage reference (the recorder's reachable mask, shared with the
    # mission's result) follows the rock, in place.
    for observer in engine.observers:
        reach = getattr(observer, "reachable", None)
        if isinstance(reach, np.ndarray) and reach.shape == (h, w) and reach.dtype == bool:
            reach[...] = reachable_after_block(engine, reach, cells)
    return cells


def reachable_after_block(engine: Any, reachable: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The coverage reference after the rock ``cells`` fell (the truth already
    holds it): the reachable free area as :func:`flykites.mapping.reachable_mask`
    computes it at the start, now from where the operator stands (it may have
    walked past the rock since the start), plus the cells of the old
    reference that the operator's map already holds free.

    A rock that seals a region off leaves it unreachable: without this the
    region stayed in the reference, the coverage goal could never be met and
    the mission ran to its time limit.  What was explored behind the rock
    before it fell still counts as explored, but only what the operator
    holds: that work is done, and it cannot hold the operator back (it is
    known).  What only robots knew may never reach the operator now, and
    the unexplored rest can never be explored: both leave the reference.
    """
    old = reachable & ~cells
    body = engine.bodies.get(OPERATOR)
    operator = engine.agents.get(OPERATOR)
    known = getattr(operator, "known_map", None)
    if body is None:
        return old
    now = reachable_mask(engine.truth, body.xy, engine.config.robot_radius_m)
    if known is not None:
        now |= old & (known() == FREE)
    return now if now.any() else old


def _cell_centres(truth: Any) -> Tuple[np.ndarray, np.ndarray]:
    """(x, y) arrays of shape (h, w): world coordinates of every cell centre."""
    h, w = truth.shape
    res = truth.resolution
    xs = truth.origin[0] + (np.arange(w) + 0.5) * res
    ys = truth.origin[1] + (np.arange(h) + 0.5) * res
    return np.broadcast_to(xs[None, :], (h, w)), np.broadcast_to(ys[:, None], (h, w))


def _refresh_sensor(sensor: Any, cells: np.ndarray) -> None:
    """The RangeSensor keeps padded copies of the truth's obstacles (``_blocked``)
    and of the obstacle cells next to free space (``_edge``), built once; update
    both around the changed cells."""
    blocked = getattr(sensor, "_blocked", None)
    edge = getattr(sensor, "_edge", None)
    pad = getattr(sensor, "_half", None)
    if blocked is None or edge is None or pad is None:
        return
    rows, cols = np.nonzero(cells)
    r0, r1 = rows.min() + pad - 1, rows.max() + pad + 2
    c0, c1 = cols.min() + pad - 1, cols.max() + pad + 2
    blocked[rows + pad, cols + pad] = True
    from scipy import ndimage
    # recompute edge = blocked & (8-neighbour of free) on a window one cell larger
    a0, a1 = max(r0 - 1, 0), min(r1 + 1, blocked.shape[0])
    b0, b1 = max(c0 - 1, 0), min(c1 + 1, blocked.shape[1])
    win = blocked[a0:a1, b0:b1]
    near_free = ndimage.binary_dilation(~win, structure=np.ones((3, 3), dtype=bool))
    inner = (slice(r0 - a0, r1 - a0), slice(c0 - b0, c1 - b0))
    edge[r0:r1, c0:c1] = (near_free & win)[inner]


def path_hits(mask: np.ndarray, grid: Any, start: Point, path: Sequence[Point],
              ahead_m: float = math.inf) -> bool:
    """Whether the polyline ``start -> path[0] -> ...`` (metres) passes over a
    True cell of ``mask`` within its first ``ahead_m`` metres (sampled every
    half cell)."""
    pts = np.vstack([np.asarray(start, dtype=float)[None, :], np.asarray(path, dtype=float)])
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    total = min(float(cum[-1]), ahead_m)
    step = grid.resolution / 2.0
    s = np.append(np.arange(0.0, total, step), total)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    frac = np.where(lengths[k] > 0, (s - cum[k]) / np.where(lengths[k] > 0, lengths[k], 1.0), 0.0)
    xy = pts[k] + seg[k] * frac[:, None]
    res = grid.resolution
    rows = np.floor((xy[:, 1] - grid.origin[1]) / res).astype(np.int64)
    cols = np.floor((xy[:, 0] - grid.origin[0]) / res).astype(np.int64)
    h, w = mask.shape
    ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    return bool(mask[rows[ok], cols[ok]].any())


def as_injector(faults: Any) -> Optional[FaultInjector]:
    """The injector for ``run_mission(faults=...)``: None, a :class:`FaultSchedule`,
    a fault file path, or an injector already in use (returned as is, so a
    caller that also watches it as an observer does not inject twice)."""
    if faults is None:
        return None
    if isinstance(faults, FaultInjector):
        return faults
    if isinstance(faults, FaultSchedule):
        return FaultInjector(faults)
    if isinstance(faults, str):
        return FaultInjector(load_faults(faults))
    raise TypeError(f"expected a FaultSchedule, a FaultInjector or a path, got {type(faults).__name__}")


def combine_observers(*observers: Callable[[Any], None]) -> Callable[[Any], None]:
    """One engine observer that calls ``observers`` in order (for ``run_mission(on_step=...)``)."""
    def observe(engine: Any) -> None:
        for obs in observers:
            obs(engine)
    return observe


__all__ = ["RobotDeath", "Stuck", "MessageLoss", "LinkFlicker", "BlockedPath", "OperatorReject",
           "OperatorPostpone", "Fault", "FaultSchedule", "load_faults", "check_schedule",
           "random_faults", "FaultInjector", "as_injector", "InjectedFault", "block_cells", "path_hits",
           "reachable_after_block",
           "combine_observers"]
