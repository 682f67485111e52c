"""What the operator display draws, as plain data (no ROS).

A :class:`Scene` is one moment of a mission as the display shows it: robots
coloured by mode, the operator, planned meeting points, messenger routes,
relay chains with their anchors, tasks, past meetings and returns.
:func:`scene_markers` turns a scene into :class:`MarkerSpec` shapes that map
one to one onto ``visualization_msgs/Marker`` (see :mod:`flykites.ros.markers`
for rospy messages and :mod:`flykites.eval.bag` for bag messages).
:func:`scene_from_trace` rebuilds a scene from a recorded mission.

All coordinates are metres in the map frame; colours are RGBA in 0..1.
"""

import bisect
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

Point = Tuple[float, float]
Point3 = Tuple[float, float, float]
RGBA = Tuple[float, float, float, float]

# Robot colours by RobotState.mode; the operator has its own.
MODE_COLORS: Dict[str, RGBA] = {
    "spread": (0.10, 0.35, 1.00, 1.0),      # blue
    "messenger": (1.00, 0.85, 0.00, 1.0),   # yellow
    "relay": (0.55, 0.10, 0.85, 1.0),       # purple
    "transition": (1.00, 0.50, 0.00, 1.0),  # orange
    "task": (0.00, 0.80, 0.20, 1.0),        # green
    "idle": (0.55, 0.55, 0.55, 1.0),        # grey
    "operator": (1.00, 0.00, 1.00, 1.0),    # magenta
}
UNKNOWN_MODE_COLOR: RGBA = (0.55, 0.55, 0.55, 1.0)

# Task colours by TaskNews.status: red until the operator acts, amber while
# served, green when done, grey when dropped; "undiscovered" is the truth
# before any robot saw the task (recorded missions only).
TASK_COLORS: Dict[str, RGBA] = {
    "undiscovered": (0.90, 0.10, 0.10, 0.35),
    "discovered": (0.90, 0.10, 0.10, 1.0),
    "received": (0.90, 0.10, 0.10, 1.0),
    "confirmed": (1.00, 0.60, 0.10, 1.0),
    "assigned": (1.00, 0.60, 0.10, 1.0),
    "active": (1.00, 0.60, 0.10, 1.0),
    "done": (0.00, 0.85, 0.25, 1.0),
    "rejected": (0.40, 0.40, 0.40, 1.0),
    "unservable": (0.40, 0.40, 0.40, 1.0),
}

MEETING_COLOR: RGBA = (0.10, 0.75, 0.95, 0.9)     # planned meeting points (cyan)
PAST_MEETING_COLOR: RGBA = (0.10, 0.55, 0.75, 0.6)
RETURN_COLOR: RGBA = (1.00, 0.85, 0.00, 0.6)
ROUTE_COLOR: RGBA = (1.00, 0.85, 0.00, 0.9)
CHAIN_COLOR: RGBA = (0.55, 0.10, 0.85, 0.9)
TEXT_COLOR: RGBA = (0.05, 0.05, 0.05, 1.0)   # dark: free cells are drawn white

ROBOT_DIAMETER_M = 0.6
ROBOT_Z_M = 0.3


@dataclass(frozen=True)
class RobotView:
    name: str
    point: Point
    mode: str


@dataclass(frozen=True)
class TaskView:
    task_id: int
    point: Point
    status: str


@dataclass(frozen=True)
class ChainView:
    """A relay chain of task ``task_id``: ``points`` from the operator to the
    task robot (a line strip), ``anchors`` the relay anchor points."""

    task_id: int
    points: Tuple[Point, ...]
    anchors: Tuple[Point, ...] = ()


@dataclass(frozen=True)
class Scene:
    robots: Tuple[RobotView, ...] = ()
    operator: Optional[Point] = None
    meeting_points: Tuple[Point, ...] = ()                 # planned, still ahead
    routes: Tuple[Tuple[str, Tuple[Point, ...]], ...] = ()  # (messenger, polyline)
    chains: Tuple[ChainView, ...] = ()
    tasks: Tuple[TaskView, ...] = ()
    past_meetings: Tuple[Point, ...] = ()
    returns: Tuple[Point, ...] = ()


@dataclass(frozen=True)
class MarkerSpec:
    """One ``visualization_msgs/Marker`` in plain data.

    ``shape`` is one of ``sphere``, ``cylinder``, ``cube``, ``line_strip``,
    ``sphere_list``, ``cube_list``, ``text``.  Single shapes sit at
    ``points[0]``; lists and strips use all ``points``.  ``scale`` is the
    Marker scale in metres (line width in x for strips).
    """

    ns: str
    id: int
    shape: str
    points: Tuple[Point3, ...]
    scale: Tuple[float, float, float]
    color: RGBA
    text: str = ""


def _p3(point: Point, z: float = 0.0) -> Point3:
    return (float(point[0]), float(point[1]), float(z))


def mode_color(mode: str) -> RGBA:
    return MODE_COLORS.get(mode, UNKNOWN_MODE_COLOR)


def scene_markers(scene: Scene) -> List[MarkerSpec]:
    """The marker shapes of one scene, in a stable order with stable ids
    (namespace + index) so a display can replace them frame by frame."""
    out: List[MarkerSpec] = []
    d = ROBOT_DIAMETER_M
    for k, robot in enumerate(scene.robots):
        out.append(MarkerSpec("robots", k, "sphere", (_p3(robot.point, ROBOT_Z_M),), (d, d, d),
                              mode_color(robot.mode)))
        # Labels sit beside the shape (seen from above, z alone would not move them).
        out.append(MarkerSpec("robot_labels", k, "text", (_p3((robot.point[0], robot.point[1] + 0.7), 1.0),),
                              (0.0, 0.0, 0.4), TEXT_COLOR, robot.name))
    if scene.operator is not None:
        out.append(MarkerSpec("operator", 0, "sphere", (_p3(scene.operator, ROBOT_Z_M),),
                              (1.2 * d, 1.2 * d, 1.2 * d), MODE_COLORS["operator"]))
    for k, point in enumerate(scene.meeting_points):
        out.append(MarkerSpec("meeting_points", k, "cylinder", (_p3(point, 0.05),), (0.4, 0.4, 0.1),
                              MEETING_COLOR))
    for k, (_, route) in enumerate(scene.routes):
        if len(route) >= 2:
            out.append(MarkerSpec("routes", k, "line_strip", tuple(_p3(p, 0.1) for p in route),
                                  (0.08, 0.0, 0.0), ROUTE_COLOR))
    for k, chain in enumerate(scene.chains):
        if len(chain.points) >= 2:
            out.append(MarkerSpec("chains", k, "line_strip", tuple(_p3(p, 0.15) for p in chain.points),
                                  (0.12, 0.0, 0.0), CHAIN_COLOR))
        if chain.anchors:
            out.append(MarkerSpec("anchors", k, "sphere_list", tuple(_p3(p, 0.1) for p in chain.anchors),
                                  (0.3, 0.3, 0.3), CHAIN_COLOR))
    for k, task in enumerate(scene.tasks):
        color = TASK_COLORS.get(task.status, TASK_COLORS["discovered"])
        out.append(MarkerSpec("tasks", k, "cube", (_p3(task.point, 0.25),), (0.5, 0.5, 0.5), color))
        out.append(MarkerSpec("task_labels", k, "text", (_p3((task.point[0], task.point[1] - 0.7), 1.0),),
                              (0.0, 0.0, 0.4),
                              TEXT_COLOR, "task %d: %s" % (task.task_id, task.status)))
    if scene.past_meetings:
        out.append(MarkerSpec("past_meetings", 0, "sphere_list",
                              tuple(_p3(p, 0.02) for p in scene.past_meetings), (0.2, 0.2, 0.05),
                              PAST_MEETING_COLOR))
    if scene.returns:
        out.append(MarkerSpec("returns", 0, "cube_list", tuple(_p3(p, 0.02) for p in scene.returns),
                              (0.25, 0.25, 0.05), RETURN_COLOR))
    return out


# --------------------------------------------------------------------------- recorded missions

def _mode_at(history: Sequence[Tuple[float, str]], time_s: float, default: str) -> str:
    """The mode of a (time, mode) change history at ``time_s``."""
    times = [t for t, _ in history]
    k = bisect.bisect_right(times, time_s + 1e-9) - 1
    return history[k][1] if k >= 0 else default


def positions_at(times_s: Sequence[float], positions: np.ndarray, time_s: float) -> np.ndarray:
    """Agent positions (n, 2) at ``time_s`` by linear interpolation of samples
    ``positions`` (T, n, 2) taken at ``times_s`` (T,); clamped at both ends."""
    times = np.asarray(times_s, dtype=float)
    if times.size == 0:
        return np.zeros((positions.shape[1] if positions.ndim == 3 else 0, 2))
    k = int(np.searchsorted(times, time_s, side="right"))
    if k <= 0:
        return positions[0].astype(float)
    if k >= times.size:
        return positions[-1].astype(float)
    t0, t1 = times[k - 1], times[k]
    w = 0.0 if t1 <= t0 else (time_s - t0) / (t1 - t0)
    return (1.0 - w) * positions[k - 1] + w * positions[k]


def task_status_at(entry: Mapping[str, Any], stage_times: Mapping[str, float], time_s: float,
                   end_s: float) -> str:
    """The status of one task at ``time_s`` from its metrics entry (truth:
    discovered_s, chain_ready_s, completed_s) and the agents' stage event
    times (``task_received``, ``task_confirmed``, ``task_assigned``,
    ``task_chain_up``)."""
    def reached(value: Optional[float]) -> bool:
        return value is not None and value <= time_s + 1e-9

    if reached(entry.get("completed_s")):
        return "done"
    if reached(entry.get("chain_ready_s")):
        return "active"
    for kind, status in (("task_chain_up", "active"), ("task_assigned", "assigned"), ("task_confirmed", "confirmed"),
                         ("task_received", "received")):
        if reached(stage_times.get(kind)):
            return status
    if reached(entry.get("discovered_s")):
        if time_s + 1e-9 >= end_s and entry.get("unservable_reason"):
            return "unservable"
        return "discovered"
    return "undiscovered"


def _point(value: Any) -> Optional[Point]:
    try:
        return (float(value[0]), float(value[1]))
    except (TypeError, IndexError, ValueError):
        return None


def plan_overlays(robots: Sequence["RobotView"], plans: Mapping[str, Sequence]
                  ) -> Tuple[List[Point], List[Tuple[str, Tuple[Point, ...]]]]:
    """Planned meeting points (sorted, unique) and each messenger's route up to
    its return, from the robots' confirmed events (packets.PlanEvent)."""
    meeting_points: List[Point] = []
    routes: List[Tuple[str, Tuple[Point, ...]]] = []
    for robot in robots:
        events = sorted(plans.get(robot.name, ()), key=lambda e: e.time_s)
        meeting_points.extend(tuple(e.point) for e in events if e.kind == "meet")
        if robot.mode == "messenger":
            route = [robot.point]
            for e in events:
                route.append(tuple(e.point))
                if e.kind == "return":
                    break
            routes.append((robot.name, tuple(route)))
    return sorted(set(meeting_points)), routes


def scene_from_trace(trace, time_s: float, tasks: Sequence[Mapping[str, Any]] = (),
                     end_s: Optional[float] = None,
                     plans: Optional[Mapping[str, Sequence[Any]]] = None,
                     operator_name: str = "operator") -> Scene:
    """The scene of a recorded mission (sim/recorder.Trace) at ``time_s``.

    Args:
        trace: the mission's Trace (names, times_s, positions, modes, events).
        time_s: the moment to draw, seconds of mission time.
        tasks: the metrics' task entries (``metrics["tasks"]``: id, location,
            discovered_s, chain_ready_s, completed_s, chain, ...).
        end_s: the end of the mission (tasks left open then are unservable).
        plans: optional PlanEvent lists per robot (known at the end only): they
            give planned meetings and messenger routes exactly; without them the
            planned meetings come from the meeting events' ``next_point`` and a
            messenger's route is a straight line to the operator.
    """
    end = float(end_s) if end_s is not None else (trace.times_s[-1] if trace.times_s else time_s)
    pos = trace.positions_array()
    names = list(trace.names)
    xy = positions_at(trace.times_s, pos, time_s) if pos.shape[0] else np.zeros((len(names), 2))
    where = {name: (float(xy[k, 0]), float(xy[k, 1])) for k, name in enumerate(names)}
    operator = where.get(operator_name)
    robots = tuple(RobotView(n, where[n], _mode_at(trace.modes.get(n, ()), time_s, "spread"))
                   for n in names if n != operator_name)

    past: List[Point] = []
    returns: List[Point] = []
    planned: Dict[Tuple[str, str], Tuple[Point, float]] = {}
    stage_times: Dict[int, Dict[str, float]] = {}
    assigned: Dict[int, List[Point]] = {}        # newest anchors per task, p_k first (III-B1)
    for ev in trace.events:
        if ev.time_s > time_s + 1e-9:
            break
        if ev.kind in ("meeting", "spontaneous_meeting"):
            p = _point(ev.get("point"))
            if p is not None:
                past.append(p)
            nxt = _point(ev.get("next_point"))
            if nxt is not None and ev.get("next_time_s") is not None:
                pair = tuple(sorted((ev.agent, str(ev.get("partner", "")))))
                planned[pair] = (nxt, float(ev.get("next_time_s")))  # the newest agreement wins
        elif ev.kind == "return":
            p = _point(ev.get("point"))
            if p is not None:
                returns.append(p)
        tid = ev.get("task_id")
        if tid is not None:
            stage_times.setdefault(int(tid), {}).setdefault(ev.kind, ev.time_s)
            if ev.kind == "task_assigned" and ev.get("anchors"):
                assigned[int(tid)] = [p for p in (_point(a) for a in ev.get("anchors")) if p is not None]

    routes: List[Tuple[str, Tuple[Point, ...]]] = []
    if plans is not None:
        meeting_points, routes = plan_overlays(robots, plans)
    else:
        meeting_points = sorted({p for p, t in planned.values() if t > time_s})
        if operator is not None:
            routes = [(r.name, (r.point, operator)) for r in robots if r.mode == "messenger"]

    task_views: List[TaskView] = []
    chains: List[ChainView] = []
    for entry in tasks:
        tid = int(entry["id"])
        status = task_status_at(entry, stage_times.get(tid, {}), time_s, end)
        task_views.append(TaskView(tid, tuple(entry["location"]), status))
        if status not in ("assigned", "active"):
            continue
        anchors = assigned.get(tid)
        if anchors:
            # The planned chain: operator -> anchors -> p_k; relays stand on anchors[1:].
            head = (operator,) if operator is not None else ()
            chains.append(ChainView(tid, head + tuple(reversed(anchors)), tuple(anchors[1:])))
        elif entry.get("chain"):
            # Only the monitor's true chain (task robot, relays..., operator) is known.
            chain = list(entry["chain"])
            chains.append(ChainView(tid, tuple(where[n] for n in reversed(chain) if n in where),
                                    tuple(where[n] for n in chain[1:-1] if n in where)))
    return Scene(robots=robots, operator=operator, meeting_points=tuple(meeting_points),
                 routes=tuple(routes), chains=tuple(chains), tasks=tuple(task_views),
                 past_meetings=tuple(past), returns=tuple(returns))
