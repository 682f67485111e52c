"""``flykites_robot``: one :class:`flykites.agents.robot.FlyKitesRobot` over ROS topics.

The node is the transport of the agent contract (:mod:`flykites.agents.interface`):
on a timer of ``dt_s`` (sim time under ``use_sim_time``) it builds an
:class:`Observation` from what the robot's own stack offers and turns the
returned actions into ROS:

================  =============================================================
time              rospy's clock
pose              ``odom`` (nav_msgs/Odometry, in the map frame with the
                  stand-in) or tf ``map -> <n>/base_link`` (``~pose_source: tf``)
scan              the cells of ``map`` (gmapping or the stand-in) that changed
                  since the last step, as a MapPatch of the mission grid
nav               state of the last ``move_base`` goal (actionlib client)
inbox             ``radio/rx`` (flykites_msgs/RadioPacket)
neighbours        ``radio/neighbours`` (flykites_msgs/Neighbours)
detections        ``detections`` (flykites_msgs/TaskDetection)
NavigateTo        ``flykites/plan`` (nav_msgs/Path), then a MoveBaseGoal
Stop              cancel the goal
Send              ``radio/tx`` (flykites_msgs/RadioPacket)
================  =============================================================

Topics are relative to the agent's name (``/<n>/...``).  Events go to
``/flykites/events`` (flykites_msgs/AgentEvent), the agent's mode to
``flykites/mode`` (std_msgs/String, latched) and its merged map to
``flykites/map`` every ``~map_period_s`` (5 s) when it changed.

The mission frame (grid shape, resolution, origin) comes from ``/world/map``
and the deployment point from ``/world/start``, or from the parameters
``~grid_shape`` ``[h, w]``, ``~resolution``, ``~origin`` ``[x, y]`` and
``~start`` ``[x, y]`` (a real robot has no world map).
"""

import threading
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from flykites.agents.interface import (MapPatch, MissionSetup, NavigateTo, NavStatus, Observation, Pose,
                                       Send, Stop, TaskDetection)
from flykites.config import Config

from .common import changed_box, nav_status_of, simple_goal_state

Point = Tuple[float, float]


class MapDiff:
    """Turns successive whole maps (mission frame) into patches of what changed."""

    def __init__(self, shape: Tuple[int, int]) -> None:
        self.last = np.full(shape, -1, dtype=np.int8)

    def patch(self, new: np.ndarray) -> Optional[MapPatch]:
        """The window of ``new`` holding every known cell that differs from the last
        map given (None when nothing changed); ``new`` becomes the last map."""
        box = changed_box(self.last, new)
        self.last = new
        if box is None:
            return None
        r0, r1, c0, c1 = box
        return MapPatch(r0, c0, new[r0:r1, c0:c1].copy())


class AgentNode:
    """Runs one agent object; subclasses add what only the operator has."""

    def __init__(self, rospy, agent: Any, setup: MissionSetup, config: Config, name: str,
                 senses: bool = True, pose_source: str = "odom", map_period_s: float = 5.0,
                 map_offset: Point = (0.0, 0.0), input_wait_s: float = 0.1) -> None:
        import actionlib
        from move_base_msgs.msg import MoveBaseAction
        from nav_msgs.msg import Odometry, Path
        from rospy.numpy_msg import numpy_msg
        from std_msgs.msg import Float64, String

        import flykites_msgs.msg as fm

        from .convert_extra import NumpyOccupancyGrid

        self.rospy = rospy
        self.agent = agent
        self.setup = setup
        self.config = config
        self.name = name
        self.lock = threading.RLock()
        self.pose: Optional[Pose] = None
        self.inbox: List = []
        self.held: List = []     # packets of the current step, read in the next one
        self.neighbours: frozenset = frozenset()
        self.detections: List[TaskDetection] = []
        self.latest_map: Optional[np.ndarray] = None
        self.diff = MapDiff(setup.grid_shape)
        self.goal_sent = False
        self.stopped = False
        self.last_mode: Optional[str] = None
        self.map_period_s = float(map_period_s)
        self.map_offset = (float(map_offset[0]), float(map_offset[1]))
        self.next_map_s = 0.0
        self.published_map: Optional[np.ndarray] = None
        self.steps = 0
        self.step_wall_s: List[float] = []
        self.fresh = threading.Condition()
        self.odom_stamp = -1.0
        self.neighbours_stamp = -1.0
        self.heard_radio = False
        self.input_wait_s = float(input_wait_s)
        self.late_inputs = 0     # steps run on the previous step's inputs (the wait timed out)
        self.failure: Optional[str] = None   # why the agent's step failed (the node then shuts down)

        ns = "/" + name
        self.plan_pub = rospy.Publisher(ns + "/flykites/plan", Path, queue_size=5)
        self.tx_pub = rospy.Publisher(ns + "/radio/tx", fm.RadioPacket, queue_size=50)
        self.event_pub = rospy.Publisher("/flykites/events", fm.AgentEvent, queue_size=200)
        self.mode_pub = rospy.Publisher(ns + "/flykites/mode", String, queue_size=2, latch=True)
        self.map_pub = rospy.Publisher(ns + "/flykites/map", NumpyOccupancyGrid, queue_size=1, latch=True)
        self._String = String
        self._Float64 = Float64
        self.step_pub = rospy.Publisher(ns + "/flykites/step", Float64, queue_size=5)
        # The plain ActionClient with our own goal handle, not the
        # SimpleActionClient: the latter's send_goal sets its handle only
        # after the goal is out, so a fast server's first status for it is
        # logged as an error ("a goal handle that we're not tracking",
        # ros/actionlib#206).  We read the goal's state, never callbacks.
        self.client = actionlib.ActionClient(ns + "/move_base", MoveBaseAction)
        self.client.wait_for_server()
        self.goal_handle = None
        self.subs = [rospy.Subscriber(ns + "/radio/rx", numpy_msg(fm.RadioPacket), self._on_rx, queue_size=100),
                     rospy.Subscriber(ns + "/radio/neighbours", fm.Neighbours, self._on_neighbours,
                                      queue_size=5)]
        if senses:
            self.subs.append(rospy.Subscriber(ns + "/detections", fm.TaskDetection, self._on_detection,
                                              queue_size=20))
            self.subs.append(rospy.Subscriber(ns + "/map", NumpyOccupancyGrid, self._on_map, queue_size=1))
        if pose_source == "tf":
            import tf2_ros
            self.tf_buffer = tf2_ros.Buffer()
            self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        else:
            self.tf_buffer = None
        # The step timer exists before the odometry subscription, which the
        # simulator waits for before it starts the clock: every agent then
        # ticks at the first step, not one step late when its timer came
        # after the clock moved.
        self.timer = rospy.Timer(rospy.Duration(config.dt_s), self._on_timer)
        self.subs.append(rospy.Subscriber(ns + "/odom", Odometry, self._on_odom, queue_size=1))

    # -- inputs -------------------------------------------------------------------------
    def _on_odom(self, msg) -> None:
        from .convert import pose_from_odometry
        if self.tf_buffer is None:
            self.pose = pose_from_odometry(msg)
        with self.fresh:
            self.odom_stamp = msg.header.stamp.to_sec()
            self.fresh.notify_all()

    def _tf_pose(self) -> Optional[Pose]:
        from .convert import quaternion_to_yaw
        try:
            t = self.tf_buffer.lookup_transform("map", "%s/base_link" % self.name, self.rospy.Time(0))
        except Exception:   # not yet available: keep the last pose
            return self.pose
        tr = t.transform
        return Pose(tr.translation.x, tr.translation.y, quaternion_to_yaw(tr.rotation))

    def _on_rx(self, msg) -> None:
        from .convert import msg_to_packet, packet_problem
        try:
            packet = msg_to_packet(msg)
        except (ValueError, TypeError) as exc:
            self.rospy.logwarn_throttle(5.0, "%s: dropped a packet: %s" % (self.name, exc))
            return
        problem = packet_problem(packet, self.setup.grid_shape)
        if problem is not None:
            self.rospy.logwarn_throttle(5.0, "%s: dropped a packet from %s: %s" % (self.name, packet.src, problem))
            return
        with self.lock:
            self.inbox.append(packet)

    def _on_neighbours(self, msg) -> None:
        self.neighbours = frozenset(msg.names)
        with self.fresh:
            self.neighbours_stamp = msg.header.stamp.to_sec()
            self.heard_radio = True
            self.fresh.notify_all()

    def wait_inputs(self, now: float) -> bool:
        """Wait (at most ``input_wait_s`` wall seconds) for the pose and the radio's
        neighbours of time ``now``: the clock, the odometry and the radio travel on
        different connections, and the engine gives an agent the inputs of the step
        it runs in.  Messages the simulator sends before the odometry (maps, goal
        results) have then arrived too."""
        eps = 1e-6

        def ready() -> bool:
            return self.odom_stamp >= now - eps and (not self.heard_radio or self.neighbours_stamp >= now - eps)

        with self.fresh:
            return self.fresh.wait_for(ready, timeout=self.input_wait_s)

    def _on_detection(self, msg) -> None:
        from .convert_extra import detection_from_msg
        with self.lock:
            self.detections.append(detection_from_msg(msg))

    def _on_map(self, msg) -> None:
        from .convert_extra import map_in_mission_frame
        try:
            self.latest_map = map_in_mission_frame(msg, self.setup, self.map_offset)
        except ValueError as exc:
            self.rospy.logwarn_throttle(30.0, "%s: dropped a map that cannot be placed in the mission grid: %s"
                                        % (self.name, exc))

    def nav_status(self) -> NavStatus:
        if self.stopped or not self.goal_sent:
            return NavStatus.IDLE
        return nav_status_of(simple_goal_state(self.goal_handle))

    # -- the step -----------------------------------------------------------------------
    def observe(self, now: float) -> Optional[Observation]:
        pose = self._tf_pose() if self.tf_buffer is not None else self.pose
        if pose is None:
            return None
        with self.lock:
            # As in the embedded engine, a packet sent in the step that runs
            # now is read in the next one (Engine delivers the previous
            # step's packets): the radio may forward it before or after
            # this node's step begins, and that race must not change the
            # protocol.  A held packet is read next step whatever its stamp
            # (a real robot's clock may disagree with the sender's).
            fresh = [p for p in self.inbox if p.sent_s >= now - 1e-6]
            inbox = self.held + [p for p in self.inbox if p.sent_s < now - 1e-6]
            self.inbox, self.held = [], fresh
            detections, self.detections = self.detections, []
        scan = self.diff.patch(self.latest_map) if self.latest_map is not None else None
        return Observation(time_s=now, pose=pose, nav=self.nav_status(), scan=scan, inbox=inbox,
                           neighbours=self.neighbours, detections=detections)

    def _on_timer(self, _event) -> None:
        import time as _time
        if self.rospy.is_shutdown() or self.failure is not None:
            return
        now = self.rospy.get_rostime().to_sec()
        wall0 = _time.perf_counter()
        if self.input_wait_s > 0 and not self.wait_inputs(now):
            self.late_inputs += 1
            self.rospy.logwarn_throttle(10.0, "%s: t=%.1f s: stepped without this step's pose or neighbours "
                                        "(%d times so far; raise ~input_wait_s on a loaded machine)"
                                        % (self.name, now, self.late_inputs))
        try:
            with self.lock:
                obs = self.observe(now)
                if obs is None:
                    return
                actions = self.agent.step(obs)
                for action in actions:
                    self.apply(action, now)
                self.after_step(now)
        except Exception as exc:    # a bug in the agent (or its transport): see _step_failed
            self._step_failed(now, exc)
            return
        self.step_pub.publish(self._Float64(data=now))
        self.steps += 1
        self.step_wall_s.append(_time.perf_counter() - wall0)

    def _step_failed(self, now: float, exc: BaseException) -> None:
        """An exception in the agent's step ends the node.

        rospy's Timer thread dies of an uncaught exception without a word, and
        the node would stay registered without ever stepping again.  Stepping
        on is not safe either: the step may have stopped halfway, with part of
        its state updated (a merged map, a plan half sent), and an agent that
        acts on such a state can mislead the whole fleet.  So the error is
        logged with its traceback, the node shuts down and :func:`main` exits
        with status 1: roslaunch reports the death, and the others see what
        the protocol is made for, a robot that is no longer heard (the
        simulator's clock and the radio stop counting on it)."""
        import traceback
        if self.rospy.is_shutdown():
            return      # the node is going down anyway (a publisher closed under the step): no fault
        self.failure = "%s: %s" % (type(exc).__name__, exc)
        self.rospy.logerr("%s: the agent's step failed at t=%.1f s; shutting the node down:\n%s"
                          % (self.name, now, "".join(traceback.format_exception(type(exc), exc,
                                                                                 exc.__traceback__))))
        self.rospy.signal_shutdown("%s: the agent's step failed at t=%.1f s (%s)" % (self.name, now, self.failure))

    def apply(self, action: Any, now: float) -> None:
        from geometry_msgs.msg import PoseStamped
        from move_base_msgs.msg import MoveBaseGoal

        from .convert import make_header, packet_to_msg, point_to_msg
        from .convert_extra import path_to_msg

        if isinstance(action, NavigateTo):
            self.plan_pub.publish(path_to_msg(action.path, now))
            target = PoseStamped(header=make_header(now, "map"))
            target.pose.position = point_to_msg(action.goal)
            target.pose.orientation.w = 1.0
            # A new goal replaces the old one without a cancel, as move_base's
            # own server preempts it (the SimpleActionClient did the same).
            self.goal_handle = self.client.send_goal(MoveBaseGoal(target_pose=target))
            self.goal_sent, self.stopped = True, False
        elif isinstance(action, Stop):
            if self.goal_sent and not self.stopped and self.nav_status() == NavStatus.ACTIVE:
                self.goal_handle.cancel()
            self.stopped = True
        elif isinstance(action, Send):
            packet = action.packet
            packet.sent_s = now
            # Every packets.py body has its flykites_msgs message (tests/ros/test_convert.py
            # checks the fields match); anything else is a bug worth a log line, not a crash.
            try:
                msg = packet_to_msg(packet, self.setup.resolution, self.setup.origin)
            except TypeError as exc:
                self.rospy.logerr_throttle(5.0, "%s: cannot send: %s" % (self.name, exc))
                return
            self.tx_pub.publish(msg)

    def after_step(self, now: float) -> None:
        """Events, mode, and now and then the merged map (for rviz and the monitor)."""
        from .convert_extra import event_to_msg, grid_msg_np
        drain = getattr(self.agent, "drain_events", None)
        if drain is not None:
            for ev in drain():
                self.event_pub.publish(event_to_msg(ev))
        mode = getattr(self.agent, "mode", None)
        if mode is not None and mode != self.last_mode:
            self.mode_pub.publish(self._String(data=str(mode)))
            self.last_mode = mode
        if now >= self.next_map_s and hasattr(self.agent, "known_map"):
            self.next_map_s = now + self.map_period_s
            data = self.agent.known_map()
            if self.published_map is None or not np.array_equal(data, self.published_map):
                self.published_map = data.copy()
                self.map_pub.publish(grid_msg_np(self.published_map, self.setup.resolution,
                                                 self.setup.origin, now))


def setup_from_ros(rospy, robots: Sequence[str], timeout_s: float = 60.0) -> MissionSetup:
    """The mission frame from parameters or the latched ``/world/map`` and ``/world/start``."""
    from geometry_msgs.msg import PointStamped

    from .common import make_setup, point_param
    from .convert_extra import NumpyOccupancyGrid, grid_geometry

    shape = rospy.get_param("~grid_shape", None)
    if shape:
        res = float(rospy.get_param("~resolution", 0.1))
        origin = point_param(rospy, "~origin") or (0.0, 0.0)
        start = point_param(rospy, "~start") or (0.0, 0.0)
        return make_setup((int(shape[0]), int(shape[1])), res, origin, robots, start)
    msg = rospy.wait_for_message("/world/map", NumpyOccupancyGrid, timeout=timeout_s)
    shape_, res, origin = grid_geometry(msg)
    start = point_param(rospy, "~start")
    if start is None:
        p = rospy.wait_for_message("/world/start", PointStamped, timeout=timeout_s).point
        start = (float(p.x), float(p.y))
    return make_setup(shape_, res, origin, robots, start)


def main(argv: Optional[Sequence[str]] = None) -> None:
    """Entry point of the ``flykites_robot`` node (param ``~name``, default the namespace)."""
    import sys

    import rospy

    from .common import build_agents, config_param, point_param, robot_names

    rospy.init_node("flykites_robot", argv=list(sys.argv if argv is None else argv))
    name = rospy.get_param("~name", "") or rospy.get_namespace().strip("/")
    config = config_param(rospy)
    robots = robot_names(rospy.get_param("~robots", 8))
    if name not in robots:
        raise SystemExit("flykites_robot: %r is not one of the robots %s" % (name, ", ".join(robots)))
    setup = setup_from_ros(rospy, robots)
    agents = build_agents(rospy.get_param("~method", "flykites"), setup, config, int(rospy.get_param("~seed", 0)))
    node = AgentNode(rospy, agents[name], setup, config, name, senses=True,
                     pose_source=rospy.get_param("~pose_source", "odom"),
                     map_period_s=float(rospy.get_param("~map_period_s", 5.0)),
                     map_offset=point_param(rospy, "~map_offset") or (0.0, 0.0),
                     input_wait_s=float(rospy.get_param("~input_wait_s", 0.1)))
    rospy.spin()
    exit_on_failure(node)


def exit_on_failure(node: "AgentNode") -> None:
    """Exit with status 1 when the node ended because its agent's step failed
    (roslaunch then reports the process as died, not finished cleanly)."""
    if node.failure is not None:
        raise SystemExit(1)


__all__ = ["MapDiff", "AgentNode", "setup_from_ros", "exit_on_failure", "main"]
