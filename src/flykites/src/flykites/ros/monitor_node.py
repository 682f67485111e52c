"""``flykites_monitor``: the key metrics of ``flykites run``, computed from ROS topics.

It reads the truth (``/world/map``, ``/world/start``), the robots' sensed maps
(``/robot_<i>/map``), the operator's map (``/operator/flykites/map``), the
agents' events (``/flykites/events``) and task detections, and never talks to
an agent.  Times are the message stamps (mission time).

Metrics (same keys as :mod:`flykites.sim.metrics` where they exist):
coverage of the operator's map and of the union of the robot maps against the
reachable free area (:func:`flykites.mapping.reachable_mask`), the first times
they reach ``coverage_goal`` (``operator_map_time_s``, ``exploration_time_s``),
meetings, spontaneous meetings, missed meetings, returns, replans, planner
calls with their wall-time percentiles, the longest operator update gap, and
one entry per task with the first time of every task event.

Parameters: ``~robots``, ``~out`` (metrics.json path, "" = none),
``~shutdown_on_done`` (end the node, and with ``required="true"`` the launch,
once the mission is done), ``~time_limit_s`` (sim; also ends it),
``~world_name``, ``~seed``, ``~tasks`` (task file: the monitor then checks
Def. 2 from ``/<agent>/ground_truth`` every ``dt_s`` of mission time with the
radio's link model ``~link_model`` and ``~range_m``, writes Table I's task
columns, and the mission is done only when every task is finished).
Publishes ``/flykites/monitor/status`` (flykites_msgs/MissionStatus) every
second of mission time.

A robot's map is placed in the mission frame (the truth's grid) as the robot
node places it (:func:`flykites.ros.convert_extra.map_in_mission_frame`): a
map of another size or origin (gmapping's) is shifted into the grid, the
origin of its frame taken from the robot node's ``map_offset`` parameter
(``/<robot>/flykites_robot/map_offset``, as stage.launch sets it; ``[0, 0]``
when unset).  A map that cannot be placed (another resolution, cells that do
not fill it) is dropped, with one warning per robot.
"""

import os
import threading
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from flykites.agents.interface import OPERATOR, AgentEvent
from flykites.agents.lost_robots import is_provisional
from flykites.grid import Grid
from flykites.mapping import coverage, known_free_area_m2, reachable_mask
from flykites.outputs import write_json
from flykites.sim.metrics import task_entries, task_summary
from flykites.sim.task_monitor import TaskMonitor
from flykites.sim.trace_files import write_events

Point = Tuple[float, float]


def _percentile(values: List[float], q: float) -> Optional[float]:
    return float(np.percentile(values, q)) if values else None


class MissionMonitor:
    """Metrics from maps and events (pure; fed by :class:`MonitorNode` or a test).

    Args:
        truth: ground-truth grid.
        start: deployment point (m); the reachable area is counted from it.
        radius_m: robot radius (m).
        coverage_goal: share (0..1) that counts as explored.
        tasks: the mission's task specs; with them the monitor checks Def. 2
            from the true poses (:meth:`poses`) exactly as the embedded
            simulator does, and the mission is done only when every task is
            accomplished or reported unservable (for a reason other than its
            robot presumed lost: that task may reopen).
        link_model: the radio's :class:`flykites.comm.LinkModel` (needed with ``tasks``).
    """

    def __init__(self, truth: Grid, start: Point, radius_m: float, coverage_goal: float = 0.99,
                 tasks: Sequence = (), link_model=None) -> None:
        if tasks and link_model is None:
            raise ValueError("checking tasks needs the radio's link model")
        self.truth = truth
        self.task_monitor = TaskMonitor(list(tasks), link_model, None) if tasks else None
        self.reachable = reachable_mask(truth, start, radius_m)
        self.goal = coverage_goal
        self.union = np.full(truth.shape, -1, dtype=np.int8)
        self.operator_map = np.full(truth.shape, -1, dtype=np.int8)
        self.fleet_cov = 0.0
        self.operator_cov = 0.0
        self.exploration_time_s: Optional[float] = None
        self.operator_map_time_s: Optional[float] = None
        self.events: List[AgentEvent] = []
        self.detections: Dict[int, Tuple[str, float]] = {}
        self.last_time_s = 0.0

    def _tick(self, t: float) -> None:
        self.last_time_s = max(self.last_time_s, t)

    def robot_map(self, data: np.ndarray, t: float) -> None:
        """A robot's sensed map at mission time ``t`` (s); int8 (h, w) of the truth's shape."""
        if np.shape(data) != self.union.shape:
            raise ValueError("a robot map of %s cells, the mission grid has %s" % (np.shape(data),
                                                                                 self.union.shape))
        np.maximum(self.union, data, out=self.union)
        self.fleet_cov = coverage(self.union, self.reachable)
        if self.exploration_time_s is None and self.fleet_cov >= self.goal:
            self.exploration_time_s = t
        self._tick(t)

    def operator_map_at(self, data: np.ndarray, t: float) -> None:
        """The operator's map M_h at mission time ``t`` (s)."""
        self.operator_map = np.array(data, dtype=np.int8, copy=True)
        self.operator_cov = coverage(self.operator_map, self.reachable)
        if self.operator_map_time_s is None and self.operator_cov >= self.goal:
            self.operator_map_time_s = t
        self._tick(t)

    def event(self, ev: AgentEvent) -> None:
        self.events.append(ev)
        tid = ev.get("task_id")
        if tid is not None and self.task_monitor is not None:
            if ev.kind in ("task_unservable", "task_rejected"):
                self.task_monitor.mark_unservable(int(tid), str(ev.get("reason", ev.kind)))
            elif ev.kind in ("task_confirmed", "task_assigned", "task_reopened"):   # it came back
                self.task_monitor.unservable.pop(int(tid), None)
        self._tick(ev.time_s)

    def poses(self, positions: Dict[str, Point], t: float) -> None:
        """True (x, y) [m] of every agent at mission time ``t`` [s]: one Def. 2 check."""
        self._tick(t)
        if self.task_monitor is None:
            return
        links = self.task_monitor.link_model.linked_pairs(positions)   # as the engine's radio does
        owners = {tid: robot for tid, (robot, _seen) in self.detections.items()}
        seen = {tid: seen_s for tid, (_robot, seen_s) in self.detections.items()}
        self.task_monitor.observe(t, positions, owners, links, seen)

    def tasks_finished(self) -> bool:
        """Every task accomplished (from the truth) or reported unservable by
        the operator, for a reason other than its robot presumed lost: that
        task reopens when the robot is heard of, and no robot dies here (the
        embedded simulator ends such a mission only once the robot died)."""
        if self.task_monitor is None:
            return True
        unservable = self.task_monitor.unservable
        return all(truth.completed_s is not None or
                   (tid in unservable and not is_provisional(unservable[tid]))
                   for tid, truth in self.task_monitor.tasks.items())

    def detection(self, task_id: int, robot: str, t: float) -> None:
        if task_id not in self.detections:
            self.detections[task_id] = (robot, t)

    @property
    def done(self) -> bool:
        """The operator holds the map and every task is finished (as ``run_mission`` ends)."""
        return self.operator_map_time_s is not None and self.tasks_finished()

    def metrics(self, wall_s: Optional[float] = None, **extra: Any) -> Dict[str, Any]:
        """The metrics dict (JSON-ready); ``extra`` keys are added as given."""
        kinds: Dict[str, int] = {}
        for ev in self.events:
            kinds[ev.kind] = kinds.get(ev.kind, 0) + 1
        planner_ms = [float(ev.get("wall_ms")) for ev in self.events
                      if ev.kind == "planner_call" and ev.get("wall_ms") is not None]
        res = self.truth.resolution
        updates = sorted(ev.time_s for ev in self.events if ev.kind == "operator_update")
        gap = round(float(np.diff([0.0] + updates).max()), 2) if updates else None
        sim_s = self.last_time_s
        out = dict(extra)
        out.update({
            "reachable_area_m2": round(float(np.count_nonzero(self.reachable)) * res * res, 2),
            "explored_area_m2": round(known_free_area_m2(self.union, res, self.reachable), 2),
            "operator_area_m2": round(known_free_area_m2(self.operator_map, res, self.reachable), 2),
            "fleet_coverage": round(self.fleet_cov, 4),
            "operator_coverage": round(self.operator_cov, 4),
            "exploration_time_s": self.exploration_time_s,
            "operator_map_time_s": self.operator_map_time_s,
            "tasks": self.task_entries(),
            **self.task_columns(),
            "meetings": kinds.get("meeting", 0),
            "spontaneous_meetings": kinds.get("spontaneous_meeting", 0),
            "missed_meetings": kinds.get("meeting_missed", 0),
            "returns": kinds.get("return", 0),
            "replans": kinds.get("replan", 0),
            "max_operator_update_gap_s": gap,
            "planner_calls": len(planner_ms),
            "planner_ms_p50": _percentile(planner_ms, 50),
            "planner_ms_p95": _percentile(planner_ms, 95),
            "planner_ms_max": max(planner_ms) if planner_ms else None,
            "events": dict(sorted(kinds.items())),
            "sim_s": round(sim_s, 2),
        })
        if wall_s is not None:
            out["wall_s"] = round(wall_s, 3)
            out["rtf"] = round(sim_s / wall_s, 2) if wall_s > 0 else None
        return out

    def task_columns(self) -> Dict[str, Any]:
        """Table I's task columns (as :func:`flykites.sim.metrics.task_summary`); empty without task specs."""
        if self.task_monitor is None:
            return {}
        return task_summary(self.task_entries(), self.operator_map_time_s)

    def task_entries(self) -> List[Dict[str, Any]]:
        """Per task: with task specs, the embedded simulator's entries (stages
        T1-T5 from the truth); without, who saw it first and when, and the
        first time of each task event kind."""
        if self.task_monitor is not None:
            return task_entries(self.task_monitor, self.events)
        by_task: Dict[int, Dict[str, float]] = {}
        for ev in self.events:
            tid = ev.get("task_id")
            if tid is None:
                continue
            slot = by_task.setdefault(int(tid), {})
            slot.setdefault(ev.kind, ev.time_s)
        out = []
        for tid in sorted(set(by_task) | set(self.detections)):
            robot, seen = self.detections.get(tid, (None, None))
            out.append({"id": tid, "robot": robot, "discovered_s": seen,
                        "events": dict(sorted(by_task.get(tid, {}).items()))})
        return out


def write_metrics(path: str, metrics: Dict[str, Any]) -> None:
    """Write ``metrics`` as JSON atomically (a reader never sees half a file)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    write_json(path, metrics, sort_keys=True)


class MonitorNode:
    """The rospy side of :class:`MissionMonitor`."""

    def __init__(self, rospy, robots: Sequence[str], config, out: str, shutdown_on_done: bool,
                 time_limit_s: float, extra: Dict[str, Any]) -> None:
        from geometry_msgs.msg import PointStamped
        from std_msgs.msg import String

        import flykites_msgs.msg as fm

        from .common import tasks_param
        from .convert_extra import NumpyOccupancyGrid, grid_array_np, grid_geometry

        self.rospy = rospy
        self.robots = list(robots)
        self.out = out
        self.shutdown_on_done = shutdown_on_done
        self.time_limit_s = time_limit_s
        self.extra = dict(extra)
        self.lock = threading.Lock()
        self.written = False
        self.modes: Dict[str, str] = {}
        self._fm = fm
        truth_msg = rospy.wait_for_message("/world/map", NumpyOccupancyGrid)
        shape, res, origin = grid_geometry(truth_msg)
        truth = Grid(grid_array_np(truth_msg).copy(), res, origin)
        start = rospy.get_param("~start", None)
        if start is None:
            p = rospy.wait_for_message("/world/start", PointStamped).point
            start = (p.x, p.y)
        tasks = []
        tasks_path = tasks_param(rospy)
        if tasks_path:
            from flykites.world.tasks import load_tasks
            tasks = load_tasks(tasks_path)
        link_model = None
        if tasks:
            from .radio_node import load_factory
            factory = load_factory(rospy.get_param("~link_model", "flykites.comm:LineOfSightModel"))
            link_model = factory(truth, float(rospy.get_param("~range_m", config.link_range_m)))
        self.core = MissionMonitor(truth, (float(start[0]), float(start[1])), config.robot_radius_m,
                                   config.coverage_goal, tasks=tasks, link_model=link_model)
        self.positions: Dict[str, Point] = {}
        from .common import make_setup, point_param
        self.frame = make_setup(truth.shape, truth.resolution, truth.origin, self.robots, (0.0, 0.0))
        self.map_offsets: Dict[str, Point] = {
            n: point_param(rospy, "/%s/flykites_robot/map_offset" % n) or (0.0, 0.0) for n in self.robots}
        self.map_warned: Dict[str, bool] = {}
        self.wall0: Optional[float] = None
        self.status_pub = rospy.Publisher("/flykites/monitor/status", fm.MissionStatus, queue_size=2, latch=True)
        self.subs = [rospy.Subscriber("/flykites/events", fm.AgentEvent, self._on_event, queue_size=500),
                     rospy.Subscriber("/operator/flykites/map", NumpyOccupancyGrid, self._on_operator_map,
                                      queue_size=5)]
        for n in self.robots:
            self.subs.append(rospy.Subscriber("/%s/map" % n, NumpyOccupancyGrid, self._on_robot_map,
                                              callback_args=n, queue_size=5))
            self.subs.append(rospy.Subscriber("/%s/detections" % n, fm.TaskDetection, self._on_detection,
                                              queue_size=20))
            self.subs.append(rospy.Subscriber("/%s/flykites/mode" % n, String, self._on_mode, callback_args=n,
                                              queue_size=2))
        if tasks:
            # Def. 2 is checked from the true poses every engine step of mission time.
            from nav_msgs.msg import Odometry
            for n in self.robots + [OPERATOR]:
                self.subs.append(rospy.Subscriber("/%s/ground_truth" % n, Odometry, self._on_pose,
                                                  callback_args=n, queue_size=2))
            self.task_timer = rospy.Timer(rospy.Duration(config.dt_s), self._on_task_timer)
        rospy.on_shutdown(self.write)
        self.timer = rospy.Timer(rospy.Duration(1.0), self._on_timer)

    def _on_pose(self, msg, name: str) -> None:
        p = msg.pose.pose.position
        with self.lock:
            self.positions[name] = (p.x, p.y)

    def _on_task_timer(self, _event) -> None:
        now = self.rospy.get_rostime().to_sec()
        with self.lock:
            if self.positions:
                self.core.poses(dict(self.positions), now)

    def _stamp(self, msg) -> float:
        return msg.header.stamp.to_sec()

    def _started(self) -> None:
        if self.wall0 is None and self.rospy.get_rostime().to_sec() > 0.0:
            self.wall0 = time.monotonic()

    def _on_event(self, msg) -> None:
        from .convert_extra import event_from_msg
        with self.lock:
            self.core.event(event_from_msg(msg))

    def _placed(self, msg, name: str) -> Optional[np.ndarray]:
        """``name``'s map message in the mission grid, or None (one warning) when it cannot be placed."""
        from .convert_extra import map_in_mission_frame
        try:
            return map_in_mission_frame(msg, self.frame, self.map_offsets.get(name, (0.0, 0.0)))
        except ValueError as exc:
            if not self.map_warned.get(name):
                self.map_warned[name] = True
                self.rospy.logwarn("flykites_monitor: dropped %s's map: it cannot be placed in the mission "
                                   "grid (%s); later ones that cannot either are dropped without a word",
                                   name, exc)
            return None

    def _on_robot_map(self, msg, name: str) -> None:
        cells = self._placed(msg, name)
        if cells is None:
            return
        with self.lock:
            self._started()
            self.core.robot_map(cells, self._stamp(msg))

    def _on_operator_map(self, msg) -> None:
        cells = self._placed(msg, OPERATOR)
        if cells is None:
            return
        with self.lock:
            self._started()
            self.core.operator_map_at(cells, self._stamp(msg))

    def _on_detection(self, msg) -> None:
        with self.lock:
            self.core.detection(int(msg.task_id), msg.robot, self._stamp(msg))

    def _on_mode(self, msg, name: str) -> None:
        self.modes[name] = msg.data

    def metrics(self) -> Dict[str, Any]:
        wall = time.monotonic() - self.wall0 if self.wall0 is not None else None
        with self.lock:
            return self.core.metrics(wall, **self.extra)

    def write(self) -> None:
        if self.out and not self.written:
            write_metrics(self.out, self.metrics())
            self.written = True
        events_out = self.rospy.get_param("~events_out", "")
        if events_out:
            # The embedded runs' events.jsonl format, so flykites diverge reads both.
            with self.lock:
                events = list(self.core.events)
            write_events(events_out, events)

    def _on_timer(self, _event) -> None:
        from .convert import make_header
        now = self.rospy.get_rostime().to_sec()
        self._started()
        with self.lock:
            self.core._tick(now)
            msg = self._fm.MissionStatus(header=make_header(now), time_s=now,
                                         explored_fleet=self.core.fleet_cov,
                                         explored_operator=self.core.operator_cov,
                                         robots=self.robots, modes=[self.modes.get(r, "") for r in self.robots])
            done = self.core.done or now >= self.time_limit_s
        self.status_pub.publish(msg)
        if done and not self.written:
            self.write()
            self.rospy.loginfo("flykites_monitor: %s at t=%.1f s; metrics in %s",
                               "operator holds the map" if self.core.done else "time limit", now,
                               self.out or "(not written)")
            if self.shutdown_on_done:
                self.rospy.signal_shutdown("mission finished")


def main(argv: Optional[Sequence[str]] = None) -> None:
    """Entry point of the ``flykites_monitor`` node."""
    import sys

    import rospy

    from .common import config_param, robot_names

    rospy.init_node("flykites_monitor", argv=list(sys.argv if argv is None else argv))
    config = config_param(rospy)
    robots = robot_names(rospy.get_param("~robots", 8))
    extra = {"world": rospy.get_param("~world_name", ""), "method": rospy.get_param("~method", "flykites"),
             "robots": len(robots), "seed": int(rospy.get_param("~seed", 0)), "transport": "ros"}
    MonitorNode(rospy, robots, config, rospy.get_param("~out", ""),
                bool(rospy.get_param("~shutdown_on_done", False)),
                float(rospy.get_param("~time_limit_s", config.time_limit_s)), extra)
    rospy.spin()


__all__ = ["MissionMonitor", "write_metrics", "MonitorNode", "main"]
