"""``flykites_sim``: the stand-in for Stage + gmapping + move_base, as one ROS node.

It moves every body with the embedded engine's kinematics
(:class:`flykites.sim.engine.Body`), senses with the same
:class:`flykites.sensing.RangeSensor` and scan rule (a scan after every
``scan_interval_m`` of travel and on arrival), binds each task to the first
robot that sees it (:func:`flykites.sensing.visible_from`), and steps a fixed
``dt_s`` of simulated time, publishing ``/clock`` at ``~rate`` simulated
seconds per wall second.

Topics, for every robot ``robot_<i>`` (and the operator where marked *):

* ``map`` (nav_msgs/OccupancyGrid, latched): the robot's own sensed map (what
  gmapping gives), republished when a scan changed it;
* ``odom`` * (nav_msgs/Odometry) and tf ``map -> <n>/odom -> <n>/base_link``;
* ``ground_truth`` * (nav_msgs/Odometry, frame ``map``) for the radio and the monitor;
* ``base_scan`` (sensor_msgs/LaserScan) ray-cast on the truth;
* ``detections`` (flykites_msgs/TaskDetection) when the robot first sees a task;
  also for the ``~external_robots`` that another simulator moves (Stage): their
  poses come from their ``ground_truth`` (nav_msgs/Odometry, frame ``map``) and
  this node only binds tasks to them;
* ``move_base`` * (move_base_msgs/MoveBaseAction server): the body follows the
  path last published on ``flykites/plan`` (nav_msgs/Path) when it ends at the
  goal, else a path planned on the robot's own map (the operator: on the
  truth); succeeded on arrival, aborted when no path exists, preempt stops.

Plus ``/world/map`` (the truth, latched) and ``/world/start`` (the deployment
point, latched geometry_msgs/PointStamped).

Parameters: ``~world`` (path, any format of :func:`flykites.world.model.load_world`),
``~robots``, ``~external_robots`` (0; robots ``robot_<robots+1>`` on, moved by
another simulator), ``~tasks`` (optional task file), ``~seed``, ``~rate`` (default 10),
``~scan_beams`` (360; 0 = no LaserScan), ``~time_limit_s`` (sim seconds, default
the config's), ``~wait_for_agents`` (true: hold the clock at 0 until every
agent and the radio listen), ``~wait_timeout_s`` (wall, 120), ``~publish_clock``
(true; false steps on an existing clock), ``~operator`` (true), ``~image_resolution``,
``~lockstep`` (true), ``~lockstep_timeout_s`` (wall, 5), ``~lockstep_drop_after`` (3).

Lockstep: after each step the clock waits (at most ``~lockstep_timeout_s``
wall seconds) until every agent node reported that step on
``<n>/flykites/step``.  A node whose step topic lost its publisher (the node
was killed or crashed) is not waited for from then on, nor is one that missed
``~lockstep_drop_after`` steps in a row (one warning names it); either is
waited for again as soon as it reports a recent step (:class:`Lockstep`).
"""

import math
import time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from flykites.agents.interface import OPERATOR, NavStatus, TaskDetection
from flykites.config import Config
from flykites.grid import FREE, Grid
from flykites.mapping import apply_patch
from flykites.nav import NavGraph
from flykites.sensing import RangeSensor
from flykites.sim.engine import Body, claim_sightings, initial_bodies

Point = Tuple[float, float]

PLAN_MATCH_M = 0.05      # a published plan serves a goal when its last point is this close


# --------------------------------------------------------------------------- pure parts

def laser_ranges(blocked: np.ndarray, resolution: float, origin: Point, pose: Tuple[float, float, float],
                 n_beams: int = 360, range_max: float = 10.0) -> np.ndarray:
    """Ranges (float32, (n_beams,), metres) of a 360 degree scan from ``pose`` (x, y, yaw).

    Beam ``k`` points at ``yaw - pi + k * 2 pi / n_beams``; each beam is sampled every
    half cell of ``blocked`` (bool (h, w), True = obstacle; outside the map blocks)
    and reports the distance of the first blocked sample, ``inf`` when none is
    within ``range_max``.
    """
    x, y, yaw = pose
    angles = yaw - math.pi + np.arange(n_beams) * (2.0 * math.pi / n_beams)
    steps = np.arange(0.5, range_max / resolution * 2.0 + 1.0) * (resolution / 2.0)
    steps = steps[steps <= range_max]
    px = x + np.cos(angles)[:, None] * steps[None, :]
    py = y + np.sin(angles)[:, None] * steps[None, :]
    cols = np.floor((px - origin[0]) / resolution).astype(np.int64)
    rows = np.floor((py - origin[1]) / resolution).astype(np.int64)
    h, w = blocked.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    hit = ~inside
    hit[inside] = blocked[rows[inside], cols[inside]]
    first = np.argmax(hit, axis=1)
    any_hit = hit[np.arange(n_beams), first]
    out = np.where(any_hit, steps[first], np.inf)
    return out.astype(np.float32)


def plan_for_goal(plan: Optional[Sequence[Point]], goal: Point, tol_m: float = PLAN_MATCH_M) -> Optional[List[Point]]:
    """The published plan if it ends at ``goal`` (within ``tol_m`` metres), else None."""
    if not plan:
        return None
    end = plan[-1]
    if math.hypot(end[0] - goal[0], end[1] - goal[1]) > tol_m:
        return None
    return [(float(p[0]), float(p[1])) for p in plan]


class Lockstep:
    """Which agent nodes the clock waits for, and which it has stopped waiting for.

    The clock waits at every step until each awaited node reported its step
    (:meth:`report`).  A node that missed ``drop_after`` steps in a row, or
    whose node is gone (:meth:`gone`: its step topic lost its publisher), is
    no longer waited for: one warning names it, and the mission goes on at
    full pace without it (a dead robot is a lost robot to the others).  It is
    waited for again once it reports a step of the previous step time or
    later (it came back, or was only slow for a while).  No ROS here.
    """

    EPS = 1e-6

    def __init__(self, names: Sequence[str], drop_after: int = 3) -> None:
        self.done_s: Dict[str, float] = {n: -1.0 for n in names}
        self.misses: Dict[str, int] = {n: 0 for n in names}
        self.absent: Dict[str, str] = {}        # name -> why it is not waited for
        self.drop_after = max(int(drop_after), 1)

    def report(self, name: str, t: float) -> None:
        """Node ``name`` stepped at time ``t``."""
        if name in self.done_s:
            self.done_s[name] = max(self.done_s[name], float(t))

    def started(self) -> bool:
        """Whether any node reported a step yet."""
        return any(v >= 0 for v in self.done_s.values())

    def rejoin(self, t_prev: float) -> List[str]:
        """The absent nodes that reported a step at ``t_prev`` or later: they are
        awaited again (returned, for a log line)."""
        back = [n for n in sorted(self.absent) if self.done_s[n] >= t_prev - self.EPS]
        for n in back:
            del self.absent[n]
            self.misses[n] = 0
        return back

    def gone(self, name: str, why: str) -> bool:
        """Stop waiting for ``name`` at once (its node left); True if it was awaited."""
        if name in self.absent or name not in self.done_s:
            return False
        self.absent[name] = why
        return True

    def awaited(self) -> List[str]:
        return [n for n in self.done_s if n not in self.absent]

    def stepped(self, t: float) -> bool:
        """Every awaited node reported its step at ``t``."""
        return all(self.done_s[n] >= t - self.EPS for n in self.awaited())

    def late(self, t: float) -> List[str]:
        return sorted(n for n in self.awaited() if self.done_s[n] < t - self.EPS)

    def conclude(self, t: float) -> List[str]:
        """After the wait for step ``t``: count the misses; returns the nodes that
        are dropped now (``drop_after`` misses in a row)."""
        dropped = []
        for n in self.awaited():
            if self.done_s[n] >= t - self.EPS:
                self.misses[n] = 0
                continue
            self.misses[n] += 1
            if self.misses[n] >= self.drop_after:
                self.absent[n] = "no step for %d steps in a row" % self.misses[n]
                dropped.append(n)
        return dropped


class StandIn:
    """The simulated bodies, their sensors and their sensed maps (no ROS here).

    Args:
        truth: ground-truth grid.
        config: mission parameters (speeds, sensor range, scan interval, dt).
        starts: name -> start (x, y) metres; ``operator`` is the operator, others robots.
        tasks: (task_id, location) of the assistance tasks.
        seed: draws the robots' true speeds when ``config.speed_spread`` is on
            (the embedded engine's draw).
    """

    def __init__(self, truth: Grid, config: Config, starts: Dict[str, Point],
                 tasks: Sequence[Tuple[int, Point]] = (), seed: int = 0) -> None:
        self.truth = truth
        self.config = config
        self.order = sorted(starts, key=lambda n: (1, 0) if n == OPERATOR else (0, int(n.rsplit("_", 1)[1])))
        self.bodies: Dict[str, Body] = initial_bodies(self.order, starts, config, seed)
        self.maps: Dict[str, np.ndarray] = {n: np.full(truth.shape, -1, dtype=np.int8)
                                            for n in self.order if n != OPERATOR}
        self.sensor = RangeSensor(truth, config.sensor_range_m)
        self.blocked = truth.data != FREE
        self.tasks = list(tasks)
        self.task_owner: Dict[int, str] = {}
        self.time_s = 0.0
        self.steps = 0
        self.self_planned: Dict[str, bool] = {}
        self._truth_nav: Optional[NavGraph] = None

    # -- goals ------------------------------------------------------------------------
    def plan_path(self, name: str, goal: Point) -> Optional[List[Point]]:
        """A path to ``goal`` planned on the robot's own sensed map (the operator: the truth)."""
        body = self.bodies[name]
        cfg = self.config
        if name == OPERATOR:
            if self._truth_nav is None:
                self._truth_nav = NavGraph(self.truth.data, self.truth.resolution, self.truth.origin,
                                           cfg.robot_radius_m, cfg.plan_stride_cells)
            nav = self._truth_nav
        else:
            nav = NavGraph(self.maps[name], self.truth.resolution, self.truth.origin,
                           cfg.robot_radius_m, cfg.plan_stride_cells)
        return nav.path(body.xy, goal)

    def set_goal(self, name: str, goal: Point, plan: Optional[Sequence[Point]]) -> bool:
        """Start following ``plan`` (if it ends at ``goal``) or a self-planned path;
        False when no path exists (the body then stops)."""
        path = plan_for_goal(plan, goal)
        self.self_planned[name] = path is None
        if path is None:
            path = self.plan_path(name, goal)
        if path is None:
            self.stop(name)
            return False
        self.follow(name, path)
        return True

    def follow(self, name: str, path: Sequence[Point]) -> None:
        """Drive along ``path`` (as the engine applies a NavigateTo)."""
        body = self.bodies[name]
        pts = [(float(p[0]), float(p[1])) for p in path]
        while pts and math.hypot(pts[0][0] - body.x, pts[0][1] - body.y) < 1e-6:
            pts.pop(0)
        body.path = pts
        body.nav = NavStatus.ACTIVE if pts else NavStatus.SUCCEEDED

    def stop(self, name: str) -> None:
        body = self.bodies[name]
        body.path = []
        body.nav = NavStatus.IDLE

    # -- time -------------------------------------------------------------------------
    def step(self) -> Dict[str, List[TaskDetection]]:
        """One engine step: advance (not on the first step), then scan robots that
        travelled ``scan_interval_m`` or just arrived.  Returns the robots that scanned,
        each with its new task detections; their maps in :attr:`maps` are updated."""
        cfg = self.config
        if self.steps > 0:
            self.time_s += cfg.dt_s
            for body in self.bodies.values():
                body.advance(cfg.dt_s, self.time_s)
        scanned: Dict[str, List[TaskDetection]] = {}
        for name in self.order:
            body = self.bodies[name]
            if not body.is_robot or not body.alive:
                continue
            if body.since_scan_m >= cfg.scan_interval_m or \
                    body.nav == NavStatus.SUCCEEDED and body.since_scan_m > 0.05:
                apply_patch(self.maps[name], self.sensor.scan(body.xy))
                body.since_scan_m = 0.0
                scanned[name] = self._detect(name, body)
        self.steps += 1
        return scanned

    def _detect(self, name: str, body: Body) -> List[TaskDetection]:
        return self.sightings(name, body.xy)

    def sightings(self, name: str, xy: Point) -> List[TaskDetection]:
        """The tasks robot ``name`` at ``xy`` (m, map frame) is first to see: the
        first robot to see a task's location gets it (eq. 2), as in the engine.
        Also called for robots another simulator moves (their true poses)."""
        return claim_sightings(self.truth, name, xy, self.tasks, self.task_owner,
                               self.config.task_visibility_m)

    def scan_of(self, name: str, n_beams: int) -> np.ndarray:
        b = self.bodies[name]
        return laser_ranges(self.blocked, self.truth.resolution, self.truth.origin, (b.x, b.y, b.yaw),
                            n_beams, self.config.sensor_range_m)


# --------------------------------------------------------------------------- ROS plumbing

class SimNode:
    """The rospy side of :class:`StandIn` (see the module docstring)."""

    def __init__(self, rospy, world, config: Config, robots: Sequence[str],
                 tasks: Sequence[Tuple[int, Point]], rate: float, scan_beams: int = 360,
                 with_operator: bool = True, publish_clock: bool = True, seed: int = 0,
                 external: Sequence[str] = (), lockstep_drop_after: int = 3) -> None:
        import actionlib
        import tf2_ros
        from geometry_msgs.msg import PointStamped, TransformStamped
        from move_base_msgs.msg import MoveBaseAction
        from nav_msgs.msg import Odometry, Path
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import LaserScan

        import flykites_msgs.msg as fm

        from .convert import make_header, point_to_msg
        from .convert_extra import NumpyOccupancyGrid, grid_msg_np

        self.rospy = rospy
        self.config = config
        self.rate = float(rate)
        self.scan_beams = int(scan_beams)
        self.publish_clock = publish_clock
        starts = dict(zip(robots, world.start_positions(len(robots), config.robot_radius_m, seed=seed)))
        if with_operator:
            starts[OPERATOR] = world.operator_start
        self.core = StandIn(world.truth, config, starts, tasks, seed=seed)
        self.world = world
        self.names = list(self.core.order)
        self.robots = [n for n in self.names if n != OPERATOR]
        self._Odometry, self._LaserScan, self._TransformStamped = Odometry, LaserScan, TransformStamped
        self._Clock = Clock
        self._make_header = make_header
        self._grid_msg = grid_msg_np
        self._detection_msg = fm.TaskDetection
        self._point_to_msg = point_to_msg

        truth = world.truth
        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10) if publish_clock else None
        self.world_pub = rospy.Publisher("/world/map", NumpyOccupancyGrid, queue_size=1, latch=True)
        self.start_pub = rospy.Publisher("/world/start", PointStamped, queue_size=1, latch=True)
        self.world_pub.publish(grid_msg_np(truth.data, truth.resolution, truth.origin))
        self.start_pub.publish(PointStamped(header=make_header(0.0, "map"),
                                            point=point_to_msg(world.operator_start)))
        self.odom_pub = {n: rospy.Publisher("/%s/odom" % n, Odometry, queue_size=5) for n in self.names}
        self.gt_pub = {n: rospy.Publisher("/%s/ground_truth" % n, Odometry, queue_size=5) for n in self.names}
        self.map_pub = {n: rospy.Publisher("/%s/map" % n, NumpyOccupancyGrid, queue_size=2, latch=True)
                        for n in self.robots}
        self.laser_pub = {n: rospy.Publisher("/%s/base_scan" % n, LaserScan, queue_size=2)
                          for n in self.robots} if self.scan_beams > 0 else {}
        self.external = [n for n in external if n not in self.names]
        self.det_pub = {n: rospy.Publisher("/%s/detections" % n, fm.TaskDetection, queue_size=10)
                        for n in self.robots + self.external}
        # Robots of another simulator: their latest true (x, y), for the sightings only.
        self.external_xy: Dict[str, Optional[Point]] = {n: None for n in self.external}
        self.external_subs = [rospy.Subscriber("/%s/ground_truth" % n, Odometry, self._on_external_pose,
                                               callback_args=n, queue_size=5) for n in self.external]
        self.tf = tf2_ros.TransformBroadcaster()
        self.static_tf = tf2_ros.StaticTransformBroadcaster()
        self.static_tf.sendTransform([self._transform(0.0, "map", "%s/odom" % n, 0.0, 0.0, 0.0)
                                      for n in self.names])
        self.plans: Dict[str, Optional[List[Point]]] = {n: None for n in self.names}
        self.plan_subs = [rospy.Subscriber("/%s/flykites/plan" % n, Path, self._on_plan, callback_args=n,
                                           queue_size=5) for n in self.names]
        self.servers = {}
        for n in self.names:
            server = actionlib.SimpleActionServer("/%s/move_base" % n, MoveBaseAction, auto_start=False)
            server.start()
            self.servers[n] = server
        self.goal_of: Dict[str, Optional[Point]] = {n: None for n in self.names}
        self.wall_start: Optional[float] = None
        # Lockstep: the latest step time each agent node reports on <n>/flykites/step.
        from std_msgs.msg import Float64
        import threading
        self.done_cv = threading.Condition()
        self.lockstep = Lockstep(self.names, lockstep_drop_after)
        self.done_subs = {n: rospy.Subscriber("/%s/flykites/step" % n, Float64, self._on_done, callback_args=n,
                                              queue_size=5) for n in self.names}
        self.step_connected: Dict[str, bool] = {n: False for n in self.names}
        self.lockstep_waits = 0
        self.lockstep_timeouts = 0

    @property
    def done_s(self) -> Dict[str, float]:
        return self.lockstep.done_s

    # -- callbacks ----------------------------------------------------------------------
    def _on_done(self, msg, name: str) -> None:
        with self.done_cv:
            self.lockstep.report(name, float(msg.data))
            self.done_cv.notify_all()

    def _check_connections(self) -> None:
        """An agent node that published its steps and has no connection on its step
        topic anymore is gone (killed, crashed): not waited for from now on."""
        for n, sub in self.done_subs.items():
            connected = sub.get_num_connections() > 0
            if connected:
                self.step_connected[n] = True
            elif self.step_connected[n]:
                self.step_connected[n] = False
                if self.lockstep.gone(n, "its node left"):
                    self.rospy.logwarn("flykites_sim: t=%.1f s: the node of %s is gone; the clock no longer "
                                       "waits for it (until it steps again)", self.core.time_s, n)

    def wait_agents_stepped(self, t: float, timeout_s: float) -> bool:
        """Block until every awaited agent node reported its step at time ``t`` (or
        ``timeout_s`` wall seconds): the clock never outruns the agents, as in the
        embedded engine.  Nodes gone or silent for ``lockstep_drop_after`` steps
        are not waited for (:class:`Lockstep`)."""
        ls = self.lockstep
        with self.done_cv:
            for n in ls.rejoin(t - self.config.dt_s):
                self.rospy.loginfo("flykites_sim: t=%.1f s: %s steps again; the clock waits for it again", t, n)
        self._check_connections()
        with self.done_cv:
            if not ls.started():
                timeout_s = min(timeout_s, 0.5)    # the agents' first timer tick may skip this step
            deadline = time.monotonic() + timeout_s
            ok = ls.stepped(t)
            while not ok and not self.rospy.is_shutdown() and time.monotonic() < deadline:
                ok = self.done_cv.wait_for(lambda: ls.stepped(t),
                                           timeout=min(0.1, max(deadline - time.monotonic(), 0.0)))
            if self.rospy.is_shutdown():
                return ok
            late = ls.late(t)
            dropped = ls.conclude(t) if ls.started() else []
        self.lockstep_waits += 1
        if not ok:
            self.lockstep_timeouts += 1
            self.rospy.logwarn("flykites_sim: t=%.1f s: no step from %s within %.1f s", t, ", ".join(late),
                               timeout_s)
        for n in dropped:
            self.rospy.logwarn("flykites_sim: t=%.1f s: %s missed %d steps in a row; the clock no longer "
                               "waits for it (until it steps again)", t, n, ls.misses[n])
        return ok

    def _on_external_pose(self, msg, name: str) -> None:
        p = msg.pose.pose.position
        self.external_xy[name] = (float(p.x), float(p.y))

    def _on_plan(self, msg, name: str) -> None:
        from .convert_extra import path_from_msg
        self.plans[name] = path_from_msg(msg)

    # -- helpers ------------------------------------------------------------------------
    def _transform(self, stamp_s: float, parent: str, child: str, x: float, y: float, yaw: float):
        t = self._TransformStamped()
        t.header = self._make_header(stamp_s, parent)
        t.child_frame_id = child
        t.transform.translation.x, t.transform.translation.y = float(x), float(y)
        t.transform.rotation.z, t.transform.rotation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
        return t

    def _odometry(self, stamp_s: float, name: str, frame: str, child: str):
        from .convert import yaw_to_quaternion
        b = self.core.bodies[name]
        msg = self._Odometry(header=self._make_header(stamp_s, frame), child_frame_id=child)
        msg.pose.pose.position.x, msg.pose.pose.position.y = b.x, b.y
        msg.pose.pose.orientation = yaw_to_quaternion(b.yaw)
        if b.nav == NavStatus.ACTIVE and b.path:
            msg.twist.twist.linear.x = b.speed
        return msg

    def _serve_goals(self) -> None:
        """New goals and preempts that arrived since the last step (applied before moving,
        like the engine applies an agent's actions before the next advance)."""
        for n, server in self.servers.items():
            if server.is_new_goal_available():
                goal = server.accept_new_goal()
                p = goal.target_pose.pose.position
                target = (float(p.x), float(p.y))
                self.goal_of[n] = target
                if not self.core.set_goal(n, target, self.plans.get(n)):
                    server.set_aborted(text="no path to the goal on the robot's map")
                    self.goal_of[n] = None
            if server.is_active() and server.is_preempt_requested():
                self.core.stop(n)
                server.set_preempted()
                self.goal_of[n] = None
            elif server.is_active() and self.core.self_planned.get(n):
                # The agent's plan may arrive after its goal: switch to it then.
                plan = plan_for_goal(self.plans.get(n), self.goal_of[n] or (math.inf, math.inf))
                if plan is not None:
                    self.core.follow(n, plan)
                    self.core.self_planned[n] = False

    def _finish_goals(self) -> None:
        for n, server in self.servers.items():
            if server.is_active() and self.core.bodies[n].nav == NavStatus.SUCCEEDED:
                server.set_succeeded()
                self.goal_of[n] = None

    def _publish(self, scanned: Dict[str, List[TaskDetection]]) -> None:
        now = self.core.time_s
        truth = self.world.truth
        for n, found in scanned.items():
            self.map_pub[n].publish(self._grid_msg(self.core.maps[n], truth.resolution, truth.origin, now))
            self._publish_detections(n, found, now)
        for n, xy in list(self.external_xy.items()):
            if xy is not None:
                self._publish_detections(n, self.core.sightings(n, xy), now)
        transforms = []
        for n in self.names:
            b = self.core.bodies[n]
            self.odom_pub[n].publish(self._odometry(now, n, "%s/odom" % n, "%s/base_link" % n))
            self.gt_pub[n].publish(self._odometry(now, n, "map", "%s/base_link" % n))
            transforms.append(self._transform(now, "%s/odom" % n, "%s/base_link" % n, b.x, b.y, b.yaw))
        self.tf.sendTransform(transforms)
        for n, pub in self.laser_pub.items():
            if pub.get_num_connections() == 0:
                continue     # ray casting is cheap, but free is cheaper
            msg = self._LaserScan(header=self._make_header(now, "%s/base_link" % n))
            msg.angle_min, msg.angle_max = -math.pi, math.pi - 2.0 * math.pi / self.scan_beams
            msg.angle_increment = 2.0 * math.pi / self.scan_beams
            msg.range_min, msg.range_max = 0.0, float(self.config.sensor_range_m)
            msg.scan_time = float(self.config.dt_s)
            msg.ranges = self.core.scan_of(n, self.scan_beams).tolist()
            pub.publish(msg)

    def _publish_detections(self, name: str, found: Sequence[TaskDetection], now: float) -> None:
        for det in found:
            self.det_pub[name].publish(self._detection_msg(header=self._make_header(now, "map"),
                                                           task_id=int(det.task_id),
                                                           location=self._point_to_msg(det.location),
                                                           robot=name))

    def wait_for_agents(self, timeout_s: float) -> bool:
        """Hold the clock at 0 until every agent's node listens to its odometry and the
        radio to its ground truth (agent nodes subscribe last, when ready)."""
        deadline = time.monotonic() + timeout_s
        self._publish_clock()
        while time.monotonic() < deadline and not self.rospy.is_shutdown():
            if all(self.odom_pub[n].get_num_connections() > 0 and self.gt_pub[n].get_num_connections() > 0
                   for n in self.names):
                return True
            time.sleep(0.05)
        missing = [n for n in self.names if self.odom_pub[n].get_num_connections() == 0]
        self.rospy.logwarn("flykites_sim: starting without %s", ", ".join(missing) or "the radio")
        return False

    def _publish_clock(self) -> None:
        if self.clock_pub is not None:
            import genpy
            self.clock_pub.publish(self._Clock(clock=genpy.Time.from_sec(self.core.time_s)))

    def step(self) -> None:
        self._serve_goals()
        scanned = self.core.step()
        # Results before the odometry: an agent that has the pose of this step has them too.
        self._finish_goals()
        self._publish(scanned)
        self._publish_clock()

    def run(self, time_limit_s: float, lockstep: bool = True, lockstep_timeout_s: float = 5.0) -> None:
        """Step at ``rate`` sim seconds per wall second until ``time_limit_s`` of sim time.
        When behind, steps run back to back (no catch-up burst beyond one period).
        With ``lockstep`` the next step also waits until every agent stepped at the
        current time (then ``rate`` is an upper bound)."""
        period = self.config.dt_s / self.rate
        self.wall_start = time.monotonic()
        next_wall = self.wall_start
        last_report = self.wall_start
        while not self.rospy.is_shutdown() and self.core.time_s < time_limit_s:
            self.step()
            if lockstep and self.core.steps > 1:
                self.wait_agents_stepped(self.core.time_s, lockstep_timeout_s)
            next_wall += period
            now = time.monotonic()
            if next_wall > now:
                time.sleep(next_wall - now)
            else:
                next_wall = now
            if now - last_report > 30.0:
                last_report = now
                self.rospy.loginfo("flykites_sim: t=%.1f s, real-time factor %.1f", self.core.time_s,
                                   self.core.time_s / max(now - self.wall_start, 1e-9))
        self.rospy.loginfo("flykites_sim: stopped at t=%.1f s (%d lockstep waits, %d timed out)",
                           self.core.time_s, self.lockstep_waits, self.lockstep_timeouts)


def main(argv: Optional[Sequence[str]] = None) -> None:
    """Entry point of the ``flykites_sim`` node."""
    import sys

    import rospy

    from flykites.world.model import load_world
    from flykites.world.tasks import load_tasks

    from .common import config_param, robot_names, tasks_param

    rospy.init_node("flykites_sim", argv=list(sys.argv if argv is None else argv))
    config = config_param(rospy)
    image_res = rospy.get_param("~image_resolution", None)
    world = load_world(rospy.get_param("~world"), resolution=config.resolution_m,
                       image_resolution=float(image_res) if image_res not in (None, "") else None)
    robots = robot_names(rospy.get_param("~robots", 8), allow_none=True)
    external = robot_names(len(robots) + int(rospy.get_param("~external_robots", 0)), "~external_robots",
                           allow_none=True)[len(robots):]
    tasks_path = tasks_param(rospy)
    tasks = [(t.id, t.location) for t in load_tasks(tasks_path, world)] if tasks_path else []
    publish_clock = bool(rospy.get_param("~publish_clock", True))
    node = SimNode(rospy, world, config, robots, tasks, float(rospy.get_param("~rate", 10.0)),
                   int(rospy.get_param("~scan_beams", 360)), bool(rospy.get_param("~operator", True)),
                   publish_clock, int(rospy.get_param("~seed", 0)), external,
                   int(rospy.get_param("~lockstep_drop_after", 3)))
    limit = float(rospy.get_param("~time_limit_s", config.time_limit_s))
    if publish_clock:
        if rospy.get_param("~wait_for_agents", True):
            node.wait_for_agents(float(rospy.get_param("~wait_timeout_s", 120.0)))
        node.run(limit, bool(rospy.get_param("~lockstep", True)),
                 float(rospy.get_param("~lockstep_timeout_s", 5.0)))
        rospy.spin()
    else:
        # Another clock (stageros) owns time: step on a timer of that clock.
        rospy.Timer(rospy.Duration(config.dt_s),
                    lambda _e: node.step() if node.core.time_s < limit else None)
        rospy.spin()


__all__ = ["laser_ranges", "plan_for_goal", "StandIn", "SimNode", "main"]
