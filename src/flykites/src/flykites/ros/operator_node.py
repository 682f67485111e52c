"""``flykites_operator``: the :class:`flykites.agents.operator.FlyKitesOperator` over ROS.

The same transport as :mod:`flykites.ros.robot_node` (namespace ``operator``;
the operator has no range sensor, so no ``map`` nor ``detections`` input),
plus:

* services ``~confirm_task`` (ConfirmTask), ``~set_task_duration``
  (SetTaskDuration), ``~declare_done`` (DeclareTaskDone), ``~reject_task``
  (RejectTask) and ``~move`` (MoveOperator), under ``/operator/``; each calls
  the operator method of the same purpose (``confirm_task(task_id, duration_s)``,
  ``set_task_duration(task_id, duration_s)``, ``declare_done(task_id)``,
  ``reject_task(task_id, reason)``, ``set_target((x, y))``) when the operator
  object (or its ``desk``) has it, and answers ``ok=False`` with a message
  that says why otherwise (:func:`operator_request`).  Values are checked
  first: a duration must be a finite number > 0 (a ConfirmTask without one,
  ``duration_s`` 0 on the wire, confirms with the scripted or default
  duration); a target must be a finite point on the mission grid.  A
  refusal of the operator names the reason from its task records: an
  unknown task id, or the state the task is in;
* ``/operator/goal`` (geometry_msgs/PoseStamped, rviz's 2D Nav Goal tool of
  ``config/operator.rviz``): the same as ``~move`` to the goal's position;
* ``/operator/flykites/map``: the operator's map M_h, published as soon as it
  changes (checked every step) and at least every ``~map_period_s`` (1 s);
* ``/flykites/status`` (flykites_msgs/MissionStatus) at 1 Hz: task news and
  the robots' modes as the operator knows them.  ``explored_*`` are -1: the
  operator has no ground truth (the monitor publishes the true shares on
  ``/flykites/monitor/status``).
"""

import math
from typing import Any, Callable, Optional, Sequence, Tuple

from flykites.agents.interface import OPERATOR, MissionSetup
from flykites.agents.packets import CLOSED_STATUSES

from .robot_node import AgentNode


def find_method(agent: Any, name: str) -> Optional[Callable]:
    """``agent.<name>`` or ``agent.desk.<name>`` (the task desk), else None."""
    for owner in (agent, getattr(agent, "desk", None)):
        fn = getattr(owner, name, None) if owner is not None else None
        if callable(fn):
            return fn
    return None


def goal_target(pose_stamped: Any) -> Tuple[float, float]:
    """The (x, y) [m, map frame] an rviz 2D Nav Goal asks the operator to walk to."""
    p = pose_stamped.pose.position
    return float(p.x), float(p.y)


def call_operator(agent: Any, method: str, *args: Any) -> Tuple[bool, str]:
    """Call an optional operator method; (ok, message).  A method returning False
    (or raising ValueError/KeyError) is a refusal."""
    fn = find_method(agent, method)
    if fn is None:
        return False, "the operator has no %s()" % method
    try:
        result = fn(*args)
    except (ValueError, KeyError, TypeError) as exc:
        return False, "%s: %s" % (method, exc)
    if result is False:
        return False, "%s refused" % method
    return True, "" if result in (None, True) else str(result)


# method -> (the task states it acts on, what it does): the TaskDesk's rules,
# to explain its refusals (the desk answers only True or False).
TASK_ACTIONS = {
    "confirm_task": (("received",), "confirmed"),
    "set_task_duration": (None, "given a new duration"),        # None: any state but a closed one
    "declare_done": (("assigned", "active"), "declared done"),
    "reject_task": (None, "rejected"),
}


def bad_duration(duration_s: Any, zero_is_default: bool) -> Optional[str]:
    """Why ``duration_s`` [s] is no task duration T_k, or None when it is one
    (0 too when ``zero_is_default``: the scripted or default duration)."""
    try:
        value = float(duration_s)
    except (TypeError, ValueError):
        return "bad duration %r: expected a number of seconds" % (duration_s,)
    if not math.isfinite(value) or value < 0 or (value == 0 and not zero_is_default):
        return "bad duration %r s: expected a finite number of seconds > 0%s" % (
            value, " (or 0 for the scripted duration)" if zero_is_default else "")
    return None


def bad_target(target: Tuple[float, float], setup: MissionSetup) -> Optional[str]:
    """Why the operator cannot be sent to ``target`` (x, y) [m], or None: it must
    be a finite point on the mission grid."""
    x, y = float(target[0]), float(target[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        return "target (%r, %r) is not a finite point" % (x, y)
    x0, y0 = setup.origin
    x1 = x0 + setup.grid_shape[1] * setup.resolution
    y1 = y0 + setup.grid_shape[0] * setup.resolution
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        return "target (%g, %g) is off the map (x in [%g, %g] m, y in [%g, %g] m)" % (x, y, x0, x1, y0, y1)
    return None


def task_refusal(agent: Any, method: str, task_id: int) -> str:
    """Why the operator refused ``method`` for ``task_id``, from its task records
    (read only): an unknown id, or the state the task is in."""
    tasks = getattr(getattr(agent, "desk", None), "tasks", None)
    if not isinstance(tasks, dict):
        return "%s refused task %d" % (method, task_id)
    rec = tasks.get(task_id)
    if rec is None:
        known = ", ".join(str(k) for k in sorted(tasks)) or "none yet"
        return "unknown task id %d (tasks the operator knows: %s)" % (task_id, known)
    status = str(getattr(rec, "status", "?"))
    states, verb = TASK_ACTIONS.get(method, (None, "changed"))
    if states is not None and status not in states:
        return "task %d is %s: only a task that is %s can be %s" % (task_id, status, " or ".join(states), verb)
    if states is None and status in CLOSED_STATUSES:
        return "task %d is %s: a closed task cannot be %s" % (task_id, status, verb)
    return "%s refused task %d (it is %s)" % (method, task_id, status)


def operator_request(agent: Any, setup: MissionSetup, method: str, *args: Any) -> Tuple[bool, str]:
    """One operator service request: check the values, call the operator, and
    say why when it refuses; (ok, message)."""
    if method == "set_target":
        problem = bad_target(args[0], setup)
        if problem is not None:
            return False, problem
        return call_operator(agent, method, (float(args[0][0]), float(args[0][1])))
    task_id = int(args[0])
    rest = list(args[1:])
    if method in ("confirm_task", "set_task_duration"):
        problem = bad_duration(rest[0], zero_is_default=method == "confirm_task")
        if problem is not None:
            return False, problem
        rest[0] = float(rest[0]) or None     # confirm_task(task_id, None): the scripted duration
    ok, message = call_operator(agent, method, task_id, *rest)
    if not ok and message == "%s refused" % method:
        message = task_refusal(agent, method, task_id)
    return ok, message


class OperatorNode(AgentNode):
    def __init__(self, rospy, agent, setup, config, map_period_s: float = 1.0, input_wait_s: float = 0.1) -> None:
        super().__init__(rospy, agent, setup, config, OPERATOR, senses=False, map_period_s=map_period_s,
                         input_wait_s=input_wait_s)
        import flykites_msgs.msg as fm
        import flykites_msgs.srv as fs

        self._fm = fm
        self.status_pub = rospy.Publisher("/flykites/status", fm.MissionStatus, queue_size=2, latch=True)
        self.next_status_s = 0.0
        ns = "/" + OPERATOR + "/"
        self.services = [
            rospy.Service(ns + "confirm_task", fs.ConfirmTask,
                          lambda r: self._serve(fs.ConfirmTaskResponse, "confirm_task",
                                                int(r.task_id), float(r.duration_s))),
            rospy.Service(ns + "set_task_duration", fs.SetTaskDuration,
                          lambda r: self._serve(fs.SetTaskDurationResponse, "set_task_duration",
                                                int(r.task_id), float(r.duration_s))),
            rospy.Service(ns + "declare_done", fs.DeclareTaskDone,
                          lambda r: self._serve(fs.DeclareTaskDoneResponse, "declare_done", int(r.task_id))),
            rospy.Service(ns + "reject_task", fs.RejectTask,
                          lambda r: self._serve(fs.RejectTaskResponse, "reject_task", int(r.task_id),
                                                str(r.reason))),
            rospy.Service(ns + "move", fs.MoveOperator,
                          lambda r: self._serve(fs.MoveOperatorResponse, "set_target",
                                                (float(r.target.x), float(r.target.y)))),
        ]
        from geometry_msgs.msg import PoseStamped
        self.goal_sub = rospy.Subscriber(ns + "goal", PoseStamped, self._on_goal, queue_size=1)

    def _call(self, method: str, *args: Any) -> Tuple[bool, str]:
        with self.lock:     # never concurrently with a step
            return operator_request(self.agent, self.setup, method, *args)

    def _on_goal(self, msg) -> None:
        ok, message = self._call("set_target", goal_target(msg))
        if not ok:
            self.rospy.logwarn("operator goal refused: %s", message)

    def _serve(self, response_type, method: str, *args: Any):
        ok, message = self._call(method, *args)
        if not ok:
            self.rospy.logwarn("operator: %s%s refused: %s", method, args, message)
        return response_type(ok=ok, message=message)

    def after_step(self, now: float) -> None:
        # The operator's map is what the monitor times (operator_map_time_s): publish it
        # at the step it changed, not a period later.
        version = getattr(getattr(self.agent, "knowledge", None), "version", None)
        if version is not None and version != getattr(self, "_map_version", None):
            self._map_version = version
            self.next_map_s = now
        super().after_step(now)
        if now >= self.next_status_s:
            self.next_status_s = now + 1.0
            self.status_pub.publish(self.status(now))

    def status(self, now: float):
        from .convert import make_header, task_news_to_msg
        fm = self._fm
        tasks = getattr(self.agent, "tasks", {}) or {}
        states = getattr(self.agent, "states", {}) or {}
        robots = [r for r in self.setup.robots]
        modes = [states[r].mode if r in states else "unknown" for r in robots]
        return fm.MissionStatus(header=make_header(now), time_s=now, explored_fleet=-1.0,
                                explored_operator=-1.0,
                                tasks=[task_news_to_msg(tasks[k]) for k in sorted(tasks)],
                                robots=robots, modes=modes)


def main(argv: Optional[Sequence[str]] = None) -> None:
    """Entry point of the ``flykites_operator`` node."""
    import sys

    import rospy

    from .common import build_agents, config_param, robot_names, tasks_param
    from .robot_node import exit_on_failure, setup_from_ros

    rospy.init_node("flykites_operator", argv=list(sys.argv if argv is None else argv))
    config = config_param(rospy)
    robots = robot_names(rospy.get_param("~robots", 8))
    setup = setup_from_ros(rospy, robots)
    agents = build_agents(rospy.get_param("~method", "flykites"), setup, config, int(rospy.get_param("~seed", 0)),
                          tasks_param(rospy))
    node = OperatorNode(rospy, agents[OPERATOR], setup, config, float(rospy.get_param("~map_period_s", 1.0)),
                        input_wait_s=float(rospy.get_param("~input_wait_s", 0.1)))
    rospy.spin()
    exit_on_failure(node)


__all__ = ["find_method", "goal_target", "call_operator", "bad_duration", "bad_target", "task_refusal",
           "operator_request", "OperatorNode", "main"]
