"""What the FlyKites nodes share: parameters, names, the mission setup, nav status.

The pure functions here take plain values; the ``*_param`` helpers read the
ROS parameter server through a ``rospy`` module passed in, so the module
imports without ROS.

Parameters every node understands (private unless noted):

* ``~config`` (or the global ``/flykites_config``): path of ``config/flykites.yaml``,
  loaded with :func:`flykites.config.load_config` exactly as the embedded
  simulator does; without it the ``/flykites`` namespace (a ``rosparam load``
  of the same file) is read; without both, the built-in defaults.
* ``~robots``: the robot count N (robots ``robot_1 .. robot_N``) or a list of names.
* ``~seed``: the mission seed (int).
"""

from dataclasses import fields
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from flykites.agents.interface import MissionSetup, NavStatus, robot_name
from flykites.config import Config, load_config
from flykites.errors import InputError, did_you_mean

Point = Tuple[float, float]

# actionlib_msgs/GoalStatus codes (kept here so the pure code needs no ROS import)
PENDING, ACTIVE, PREEMPTED, SUCCEEDED, ABORTED, REJECTED, PREEMPTING, RECALLING, RECALLED, LOST = range(10)


def robot_names(spec: Any) -> Tuple[str, ...]:
    """Robot names from ``~robots``: a count N (``robot_1 .. robot_N``), a list, or
    a comma-separated string of names or of a single count."""
    if isinstance(spec, bool):
        raise ValueError("robots must be a count or a list of names, got %r" % (spec,))
    if isinstance(spec, int):
        return tuple(robot_name(i) for i in range(1, spec + 1))
    if isinstance(spec, str):
        parts = [p.strip() for p in spec.strip("[]").split(",") if p.strip()]
        if len(parts) == 1 and parts[0].isdigit():
            return robot_names(int(parts[0]))
        return tuple(parts)
    return tuple(str(n) for n in spec)


def config_from_dict(values: Dict[str, Any], source: str = "/flykites") -> Config:
    """A validated :class:`Config` from a parameter dict (unknown keys are errors;
    whole numbers are accepted for float fields, as YAML writes them)."""
    known = {f.name: f for f in fields(Config)}
    out: Dict[str, Any] = {}
    for key, value in values.items():
        if key not in known:
            raise InputError(source, f"unknown parameter{did_you_mean(key, known)} "
                                         f"(expected one of: {', '.join(sorted(known))})", field=str(key))
        kind = known[key].type if isinstance(known[key].type, str) else known[key].type.__name__
        out[key] = float(value) if kind == "float" and isinstance(value, int) else value
    return Config(**out).validate(source)


def tasks_param(rospy) -> str:
    """The ``~tasks`` file, or "" for none (``tasks:=none`` as in ``flykites run``)."""
    path = str(rospy.get_param("~tasks", "") or "")
    return "" if path.strip().lower() in ("", "none") else path


def config_param(rospy) -> Config:
    """The mission :class:`Config` (see the module docstring for the lookup order)."""
    path = rospy.get_param("~config", rospy.get_param("/flykites_config", ""))
    if path:
        return load_config(path)
    values = rospy.get_param("/flykites", None)
    if isinstance(values, dict) and values:
        if set(values) == {"flykites"}:
            values = values["flykites"]
        return config_from_dict(values)
    return Config()


def make_setup(shape: Tuple[int, int], resolution: float, origin: Point,
               robots: Sequence[str], start: Point) -> MissionSetup:
    """The briefing every agent gets (shared map frame, ring order, deployment point)."""
    return MissionSetup(grid_shape=(int(shape[0]), int(shape[1])), resolution=float(resolution),
                        origin=(float(origin[0]), float(origin[1])), robots=tuple(robots),
                        start=(float(start[0]), float(start[1])))


def simple_goal_state(goal_handle: Any) -> int:
    """The state of an actionlib ``ClientGoalHandle`` as the SimpleActionClient
    reports it (LOST with no goal; a cancel on its way does not end the goal)."""
    if goal_handle is None:
        return LOST
    state = goal_handle.get_goal_status()
    if state == RECALLING:
        return PENDING
    if state == PREEMPTING:
        return ACTIVE
    return state


def nav_status_of(goal_state: Optional[int]) -> NavStatus:
    """actionlib goal state of the last goal -> :class:`NavStatus` (None = no goal sent)."""
    if goal_state is None or goal_state in (PREEMPTED, RECALLED, LOST, PREEMPTING, RECALLING):
        return NavStatus.IDLE
    if goal_state in (PENDING, ACTIVE):
        return NavStatus.ACTIVE
    if goal_state == SUCCEEDED:
        return NavStatus.SUCCEEDED
    return NavStatus.FAILED        # ABORTED, REJECTED


def point_param(rospy, name: str) -> Optional[Point]:
    """A ``[x, y]`` parameter in metres, or None when unset."""
    value = rospy.get_param(name, None)
    if value is None or value == "":
        return None
    if isinstance(value, str):
        value = [float(v) for v in value.strip("[]()").split(",")]
    return (float(value[0]), float(value[1]))


def build_agents(method: str, setup: MissionSetup, config: Config, seed: int,
                 tasks_path: str = "") -> Dict[str, Any]:
    """The agents of ``method`` exactly as the embedded simulator builds them
    (every node builds all and keeps its own, so options stay identical).
    ``tasks_path``: the task file whose priorities and durations script the
    simulated human, as ``flykites run`` does."""
    from flykites.agents.interface import OPERATOR
    from flykites.methods import build_method
    options: Dict[str, Any] = {}
    if tasks_path:
        from flykites.world.tasks import load_tasks
        options["script"] = {t.id: (t.priority, t.duration_s) for t in load_tasks(tasks_path)}
    return build_method(method, setup, config, OPERATOR, seed=seed, **options)


def changed_box(old: np.ndarray, new: np.ndarray) -> Optional[Tuple[int, int, int, int]]:
    """Bounding box ``(r0, r1, c0, c1)`` (half-open) of the cells where ``new`` differs
    from ``old`` and is known; None when nothing new is known."""
    diff = (new != old) & (new >= 0)
    if not diff.any():
        return None
    rows = np.flatnonzero(diff.any(axis=1))
    cols = np.flatnonzero(diff.any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def mission_time(rospy) -> float:
    """rospy's clock (sim time under ``use_sim_time``) in seconds."""
    return rospy.get_rostime().to_sec()


__all__ = ["robot_names", "config_from_dict", "config_param", "make_setup", "nav_status_of",
           "point_param", "build_agents", "changed_box", "mission_time"]
