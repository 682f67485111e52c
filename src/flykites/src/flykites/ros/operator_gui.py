"""The operator's task menu in rviz: one interactive marker per assistance task.

Node ``flykites_operator_gui`` (script ``src/flykites/nodes/flykites_operator_gui``):

* subscribes ``/flykites/status`` (flykites_msgs/MissionStatus): the tasks
  (TaskNews) and the robots' modes;
* serves interactive markers on ``~server`` (default ``/operator_gui``; rviz's
  InteractiveMarkers display reads ``/operator_gui/update``): a cube per task
  at p_k, coloured by status, with a right-click menu
  *Confirm*, *Set duration* > 30 s / 60 s / 120 s, *Declare done*, *Reject*;
* calls the operator node's services (flykites_msgs/srv):
  ``/operator/confirm_task`` (ConfirmTask), ``/operator/set_task_duration``
  (SetTaskDuration), ``/operator/declare_done`` (DeclareTaskDone),
  ``/operator/reject_task`` (RejectTask); the prefix is ``~operator_ns``;
* optionally (``~scene_rate_hz`` > 0, default 1) publishes the display scene
  on ``/flykites/markers`` (visualization_msgs/MarkerArray) from the status
  and the agents' ``/<name>/ground_truth`` (nav_msgs/Odometry).

Choosing a duration before a task is confirmed only sets the duration the
next *Confirm* sends (default 60 s); after confirmation it changes T_k.
"""

import threading
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

from flykites.agents.packets import CLOSED_STATUSES
from flykites.eval.scene import TASK_COLORS

DURATIONS_S: Tuple[float, ...] = (30.0, 60.0, 120.0)
DEFAULT_DURATION_S = 60.0
SERVICE_NAMES: Dict[str, str] = {
    "confirm": "confirm_task", "duration": "set_task_duration",
    "done": "declare_done", "reject": "reject_task",
}
CONFIRM, SET_DURATION, DONE, REJECT = "Confirm", "Set duration", "Declare done", "Reject"
CONFIRMED_STATES = ("confirmed", "assigned", "active")
CLOSED_STATES = CLOSED_STATUSES
REJECT_REASON = "rejected by the operator"


def duration_label(duration_s: float) -> str:
    return "%d s" % int(round(duration_s))


def menu_layout(durations_s: Sequence[float] = DURATIONS_S) -> List[Tuple[str, Optional[str]]]:
    """The menu entries as (label, parent label or None), in display order."""
    entries: List[Tuple[str, Optional[str]]] = [(CONFIRM, None), (SET_DURATION, None)]
    entries.extend((duration_label(d), SET_DURATION) for d in durations_s)
    entries.extend([(DONE, None), (REJECT, None)])
    return entries


@dataclass(frozen=True)
class MenuAction:
    """What a menu choice does: call ``service`` (a SERVICE_NAMES key, or None)
    with ``fields``; ``duration_s`` is the duration the task's menu holds next."""

    service: Optional[str]
    fields: Dict[str, Any] = field(default_factory=dict)
    duration_s: float = DEFAULT_DURATION_S


def menu_action(label: str, task_id: int, status: str, chosen_s: float = DEFAULT_DURATION_S,
                durations_s: Sequence[float] = DURATIONS_S) -> MenuAction:
    """The action of menu entry ``label`` on task ``task_id`` in ``status``.

    Closed tasks (done, rejected, unservable) ignore every entry.

    Raises:
        ValueError: ``label`` is not an entry of :func:`menu_layout`.
    """
    tid = int(task_id)
    durations = {duration_label(d): float(d) for d in durations_s}
    if label not in durations and label not in (CONFIRM, DONE, REJECT, SET_DURATION):
        raise ValueError("unknown menu entry %r" % label)
    if status in CLOSED_STATES or label == SET_DURATION:
        return MenuAction(None, {}, chosen_s)
    if label == CONFIRM:
        return MenuAction("confirm", {"task_id": tid, "duration_s": float(chosen_s)}, chosen_s)
    if label == DONE:
        return MenuAction("done", {"task_id": tid}, chosen_s)
    if label == REJECT:
        return MenuAction("reject", {"task_id": tid, "reason": REJECT_REASON}, chosen_s)
    duration = durations[label]
    if status in CONFIRMED_STATES:
        return MenuAction("duration", {"task_id": tid, "duration_s": duration}, duration)
    return MenuAction(None, {}, duration)


def task_title(task_id: int, status: str, chosen_s: float) -> str:
    """The text above a task's marker."""
    if status in CONFIRMED_STATES or status in CLOSED_STATES:
        return "task %d: %s" % (task_id, status)
    return "task %d: %s (confirm: %s)" % (task_id, status, duration_label(chosen_s))


def marker_name(task_id: int) -> str:
    return "task_%d" % int(task_id)


def task_of(name: str) -> Optional[int]:
    """Inverse of :func:`marker_name` (None for other names)."""
    if not name.startswith("task_"):
        return None
    try:
        return int(name[len("task_"):])
    except ValueError:
        return None


# --------------------------------------------------------------------------- the node

class OperatorGui:
    """The interactive-marker server and its service clients (needs rospy)."""

    def __init__(self, server_ns: str = "/operator_gui", operator_ns: str = "/operator",
                 frame_id: str = "map", service_timeout_s: float = 2.0) -> None:
        import rospy
        from interactive_markers.interactive_marker_server import InteractiveMarkerServer
        from interactive_markers.menu_handler import MenuHandler

        self.rospy = rospy
        self.frame_id = frame_id
        self.timeout_s = service_timeout_s
        self.operator_ns = operator_ns.rstrip("/")
        self.server = InteractiveMarkerServer(server_ns)
        self.menu = MenuHandler()
        self.labels: Dict[int, str] = {}
        handles: Dict[str, int] = {}
        for label, parent in menu_layout():
            parent_handle = handles.get(parent) if parent else None
            cb = None if label == SET_DURATION else self._on_menu
            if parent_handle is None:
                handle = self.menu.insert(label, callback=cb)
            else:
                handle = self.menu.insert(label, parent=parent_handle, callback=cb)
            handles[label] = handle
            self.labels[handle] = label
        self.status: Dict[int, str] = {}
        self.chosen: Dict[int, float] = {}
        self.points: Dict[int, Tuple[float, float]] = {}
        self.calls: List[Tuple[str, Dict[str, Any], bool, str]] = []   # (service, fields, ok, message)
        # Status arrives on a subscriber thread, menu feedback on the server's.
        self.lock = threading.Lock()

    def service_name(self, key: str) -> str:
        return "%s/%s" % (self.operator_ns, SERVICE_NAMES[key])

    # ------------------------------------------------------------ markers
    def _marker(self, task_id: int):
        from visualization_msgs.msg import InteractiveMarker, InteractiveMarkerControl, Marker

        status = self.status[task_id]
        chosen = self.chosen.get(task_id, DEFAULT_DURATION_S)
        x, y = self.points[task_id]
        im = InteractiveMarker()
        im.header.frame_id = self.frame_id
        im.name = marker_name(task_id)
        im.description = task_title(task_id, status, chosen)
        im.scale = 1.0
        im.pose.position.x, im.pose.position.y, im.pose.position.z = x, y, 0.0
        im.pose.orientation.w = 1.0
        cube = Marker(type=Marker.CUBE)
        cube.scale.x = cube.scale.y = cube.scale.z = 0.6
        cube.pose.position.z = 0.3
        cube.pose.orientation.w = 1.0
        r, g, b, a = TASK_COLORS.get(status, TASK_COLORS["discovered"])
        cube.color.r, cube.color.g, cube.color.b, cube.color.a = r, g, b, max(a, 0.8)
        control = InteractiveMarkerControl(interaction_mode=InteractiveMarkerControl.MENU,
                                           always_visible=True, name="menu")
        control.orientation.w = 1.0
        control.markers.append(cube)
        im.controls.append(control)
        return im

    def update_tasks(self, tasks: Sequence[Any]) -> None:
        """Show the TaskNews messages ``tasks`` (replaces the previous set)."""
        with self.lock:
            self._update_tasks(tasks)

    def _update_tasks(self, tasks: Sequence[Any]) -> None:
        seen = set()
        for news in tasks:
            tid = int(news.task_id)
            seen.add(tid)
            point = (float(news.point.x), float(news.point.y))
            if self.status.get(tid) == news.status and self.points.get(tid) == point:
                continue
            self.status[tid], self.points[tid] = news.status, point
            self.server.insert(self._marker(tid))
            self.menu.apply(self.server, marker_name(tid))
        for tid in sorted(set(self.status) - seen):
            self.server.erase(marker_name(tid))
            for table in (self.status, self.points, self.chosen):
                table.pop(tid, None)
        self.server.applyChanges()

    # ------------------------------------------------------------ menu
    def _on_menu(self, feedback) -> None:
        tid = task_of(feedback.marker_name)
        label = self.labels.get(feedback.menu_entry_id)
        with self.lock:
            if tid is None or label is None or tid not in self.status:
                return
            action = menu_action(label, tid, self.status[tid], self.chosen.get(tid, DEFAULT_DURATION_S))
            if action.duration_s != self.chosen.get(tid, DEFAULT_DURATION_S):
                self.chosen[tid] = action.duration_s
                self.server.insert(self._marker(tid))
                self.menu.apply(self.server, marker_name(tid))
                self.server.applyChanges()
        if action.service is not None:
            self.call(action.service, action.fields)

    def call(self, key: str, fields: Dict[str, Any]) -> Tuple[bool, str]:
        """Call operator service ``key`` (SERVICE_NAMES) with request ``fields``."""
        import flykites_msgs.srv as srv
        rospy = self.rospy
        types = {"confirm": srv.ConfirmTask, "duration": srv.SetTaskDuration,
                 "done": srv.DeclareTaskDone, "reject": srv.RejectTask}
        name = self.service_name(key)
        try:
            rospy.wait_for_service(name, timeout=self.timeout_s)
            response = rospy.ServiceProxy(name, types[key])(**fields)
            ok, message = bool(response.ok), str(response.message)
        except (rospy.ROSException, rospy.ServiceException) as exc:
            ok, message = False, "%s: %s" % (name, exc)
        (rospy.loginfo if ok else rospy.logwarn)("%s %s -> %s %s", name, fields, ok, message)
        self.calls.append((key, dict(fields), ok, message))
        return ok, message


class SceneFeed:
    """Publishes /flykites/markers from MissionStatus and the agents' odometry."""

    def __init__(self, rate_hz: float, pose_suffix: str = "ground_truth",
                 operator_name: str = "operator") -> None:
        import rospy
        from nav_msgs.msg import Odometry
        from visualization_msgs.msg import MarkerArray

        self.rospy = rospy
        self.Odometry = Odometry
        self.pose_suffix = pose_suffix
        self.operator_name = operator_name
        self.positions: Dict[str, Tuple[float, float]] = {}
        self.subs: Dict[str, Any] = {}
        self.status = None
        self.pub = rospy.Publisher("/flykites/markers", MarkerArray, queue_size=1, latch=True)
        self.timer = rospy.Timer(rospy.Duration(1.0 / rate_hz), self._tick)
        self._follow(operator_name)

    def _follow(self, name: str) -> None:
        if name in self.subs:
            return

        def on_odom(msg, name=name):
            self.positions[name] = (msg.pose.pose.position.x, msg.pose.pose.position.y)
        self.subs[name] = self.rospy.Subscriber("/%s/%s" % (name, self.pose_suffix), self.Odometry, on_odom,
                                                queue_size=1)

    def on_status(self, status) -> None:
        self.status = status
        for name in status.robots:
            self._follow(name)

    def _tick(self, _event) -> None:
        from flykites.ros.markers import scene_from_status, scene_msg
        if self.status is None:
            return
        scene = scene_from_status(self.status, dict(self.positions), operator_name=self.operator_name)
        self.pub.publish(scene_msg(scene, self.rospy.get_time()))


def main() -> None:
    import rospy
    from flykites_msgs.msg import MissionStatus

    rospy.init_node("flykites_operator_gui")
    gui = OperatorGui(server_ns=rospy.get_param("~server", "/operator_gui"),
                      operator_ns=rospy.get_param("~operator_ns", "/operator"),
                      frame_id=rospy.get_param("~frame_id", "map"),
                      service_timeout_s=float(rospy.get_param("~service_timeout_s", 2.0)))
    rate = float(rospy.get_param("~scene_rate_hz", 1.0))
    feed = SceneFeed(rate, rospy.get_param("~pose_suffix", "ground_truth")) if rate > 0 else None

    def on_status(msg) -> None:
        gui.update_tasks(msg.tasks)
        if feed is not None:
            feed.on_status(msg)

    rospy.Subscriber(rospy.get_param("~status_topic", "/flykites/status"), MissionStatus, on_status,
                     queue_size=1)
    rospy.spin()
