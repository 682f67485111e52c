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

import math
import re
from dataclasses import fields
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from flykites.agents.interface import OPERATOR, MissionSetup, NavStatus, robot_name
from flykites.config import Config, load_config
from flykites.errors import InputError, did_you_mean

Point = Tuple[float, float]

_LEGAL_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")     # a ROS base name (a namespace of its own)

# actionlib_msgs/GoalStatus codes (kept here so the pure code needs no ROS import)
PENDING, ACTIVE, PREEMPTED, SUCCEEDED, ABORTED, REJECTED, PREEMPTING, RECALLING, RECALLED, LOST = range(10)


def robot_names(spec: Any, source: str = "~robots", allow_none: bool = False) -> Tuple[str, ...]:
    """Robot names from ``~robots``: a count N (``robot_1 .. robot_N``), a list, or
    a comma-separated string of names or of a single count.

    Raises :class:`InputError` (naming ``source``) for anything else: a count
    that is not a whole number >= 1 (0 only with ``allow_none``: the stand-in
    simulator of stage.launch moves no robot itself), names that are not legal
    ROS names, ``"operator"`` (the operator's namespace) and duplicates."""
    def bad(message: str) -> InputError:
        return InputError(source, message + ", got %r" % (spec,))

    if isinstance(spec, bool) or spec is None:
        raise bad("expected a robot count or a list of names")
    if isinstance(spec, float):
        if not spec.is_integer():
            raise bad("expected a whole number of robots")
        spec = int(spec)
    if isinstance(spec, int):
        if spec < (0 if allow_none else 1):
            raise bad("expected at least %d robot%s" % ((0, "s") if allow_none else (1, "")))
        return tuple(robot_name(i) for i in range(1, spec + 1))
    if isinstance(spec, str):
        parts = [p.strip() for p in spec.strip().strip("[]").split(",") if p.strip()]
        if len(parts) == 1 and parts[0].lstrip("+-").isdigit():
            return robot_names(int(parts[0]), source, allow_none)
    elif isinstance(spec, (list, tuple)):
        parts = list(spec)
    else:
        raise bad("expected a robot count or a list of names")
    names = []
    for part in parts:
        if not isinstance(part, str) or not _LEGAL_NAME.match(part):
            raise bad("robot names must be ROS names (a letter, then letters, digits or '_'); %r is not" % (part,))
        if part == OPERATOR:
            raise bad("%r is the operator's name, not a robot's" % OPERATOR)
        if part in names:
            raise bad("robot %r is named twice" % part)
        names.append(part)
    if not names and not allow_none:
        raise bad("expected at least one robot")
    return tuple(names)


def _typed(source: str, key: str, value: Any, kind: str) -> Any:
    """``value`` as the Config field ``key`` of type ``kind`` takes it, as
    :func:`flykites.config.load_config` reads YAML: whole numbers are
    accepted for float fields, booleans never for numbers."""
    def wrong(expected: str) -> InputError:
        return InputError(source, "expected %s, got %r" % (expected, value), field=key)

    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise wrong("a number")
        return float(value)
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong("a whole number")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise wrong("true or false")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise wrong("a string")
        return value
    return value


def config_from_dict(values: Dict[str, Any], source: str = "/flykites") -> Config:
    """A validated :class:`Config` from a parameter dict (unknown keys and values of
    the wrong type are InputErrors naming the parameter; whole numbers
    are accepted for float fields, as YAML writes them)."""
    if not isinstance(values, dict):
        raise InputError(source, "expected a mapping of parameter names to values, got %r" % (values,))
    known = {f.name: f for f in fields(Config)}
    out: Dict[str, Any] = {}
    for key, value in values.items():
        if key not in known:
            raise InputError(source, f"unknown parameter{did_you_mean(key, known)} "
                                         f"(expected one of: {', '.join(sorted(known))})", field=str(key))
        kind = known[key].type if isinstance(known[key].type, str) else known[key].type.__name__
        out[key] = _typed(source, key, value, kind)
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
    """A ``[x, y]`` parameter in metres, or None when unset; anything but two
    finite numbers is an :class:`InputError` naming the parameter."""
    value = rospy.get_param(name, None)
    if value is None or value == "":
        return None
    return parse_point(value, name)


def parse_point(value: Any, source: str) -> Point:
    """``[x, y]`` (a list, or a string such as ``"[1.5, 2]"``) -> (x, y) in metres."""
    def bad() -> InputError:
        return InputError(source, "expected [x, y] in metres (two finite numbers), got %r" % (value,))

    items = value
    if isinstance(value, str):
        items = [v.strip() for v in value.strip().strip("[]()").split(",")]
    if not isinstance(items, (list, tuple)) or len(items) != 2:
        raise bad()
    out = []
    for item in items:
        if isinstance(item, bool):
            raise bad()
        try:
            number = float(item)
        except (TypeError, ValueError):
            raise bad() from None
        if not math.isfinite(number):
            raise bad()
        out.append(number)
    return (out[0], out[1])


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
           "point_param", "parse_point", "build_agents", "changed_box", "mission_time"]
