"""The transport-agnostic agent interface: what an agent observes and how it acts.

This module is the contract between the algorithms and the two transports
(the embedded simulator in :mod:`flykites.sim` and the rospy nodes in
:mod:`flykites.ros`).  An agent is a plain object with a ``name`` and one
method::

    actions = agent.step(observation)

* **Who owns time.**  The transport owns the clock.  It calls ``step`` at a
  fixed period (``Config.dt_s`` of simulated time in the embedded engine, a
  timer on ``/clock`` in ROS) and passes the current time in the observation.
  Agents never sleep, never read a clock, and keep no thread.
* **What an agent sees.**  Only what a real robot would: its own pose (from
  odometry/SLAM), the cells its own sensor just observed (a :class:`MapPatch`,
  in the frame shared by all agents), the status of its last navigation goal,
  the packets its radio received since the last step, which agents its radio
  currently hears, and task detections of its own camera.  Never the ground
  truth, another agent's memory, or the simulator.
* **How it acts.**  By returning actions: :class:`NavigateTo` (a goal and the
  path the agent planned on its own map, which the transport follows, like a
  ``move_base`` goal), :class:`Stop`, and :class:`Send` (a packet for one
  agent, or for every agent in range).
* **How a message crosses the radio.**  A packet sent at step ``k`` is
  delivered into the receiver's ``inbox`` at step ``k + 1`` if and only if the
  communication model links sender and receiver at that moment (Def. 1); it is
  lost otherwise.  There is no acknowledgement and no retransmission below the
  agents: the protocols above tolerate loss.
"""

from dataclasses import dataclass, field
from enum import Enum
from typing import Any, FrozenSet, List, Optional, Protocol, Sequence, Tuple, Union

import numpy as np

Point = Tuple[float, float]

OPERATOR = "operator"


def robot_name(index: int) -> str:
    """Name of robot ``index`` (1-based, as in the paper's ring 1..N)."""
    return f"robot_{index}"


def robot_index(name: str) -> int:
    """Inverse of :func:`robot_name`."""
    return int(name.rsplit("_", 1)[1])


@dataclass(frozen=True)
class Pose:
    """A 2D pose in the shared map frame: metres and radians."""

    x: float
    y: float
    yaw: float = 0.0

    @property
    def xy(self) -> Point:
        return (self.x, self.y)


class NavStatus(Enum):
    """State of the last navigation goal (mirrors actionlib's goal states)."""

    IDLE = 0        # no goal given yet, or stopped
    ACTIVE = 1      # moving along the path
    SUCCEEDED = 2   # reached the goal
    FAILED = 3      # the transport could not follow the path (blocked, stuck)


@dataclass
class MapPatch:
    """Cells observed by a sensor, as a window of the shared grid.

    ``data`` has shape (h, w), int8, values -1 (not observed), 0 (free),
    100 (occupied); it covers rows ``row0 .. row0+h-1`` and columns
    ``col0 .. col0+w-1`` of the mission grid.
    """

    row0: int
    col0: int
    data: np.ndarray


@dataclass(frozen=True)
class TaskDetection:
    """The agent's own sensor saw the location of an assistance task (eq. 2).

    ``task_id`` identifies the event (a marker, a door); ``location`` is p_k in
    metres.  The robot that sees it first becomes i_k.
    """

    task_id: int
    location: Point


@dataclass
class Packet:
    """What crosses the radio.  ``dst`` None means every agent in range."""

    src: str
    dst: Optional[str]
    body: Any
    sent_s: float = 0.0


@dataclass
class Observation:
    """Everything an agent learns in one step."""

    time_s: float
    pose: Pose
    nav: NavStatus = NavStatus.IDLE
    scan: Optional[MapPatch] = None
    inbox: List[Packet] = field(default_factory=list)
    neighbours: FrozenSet[str] = frozenset()
    detections: List[TaskDetection] = field(default_factory=list)


@dataclass(frozen=True)
class NavigateTo:
    """Drive to ``goal`` along ``path`` (waypoints in metres, first near the
    current pose, last equal to ``goal``), planned on the agent's own map."""

    goal: Point
    path: Tuple[Point, ...]


@dataclass(frozen=True)
class Stop:
    """Stop and hold position."""


@dataclass(frozen=True)
class Send:
    """Transmit a packet now."""

    packet: Packet


Action = Union[NavigateTo, Stop, Send]


@dataclass(frozen=True)
class MissionSetup:
    """What every agent knows before the mission starts (the briefing).

    ``grid_shape``, ``resolution`` and ``origin`` fix the shared map frame;
    ``robots`` lists the robot names in ring order 1..N; ``start`` is where
    the fleet and the operator are deployed.
    """

    grid_shape: Tuple[int, int]
    resolution: float
    origin: Point
    robots: Tuple[str, ...]
    start: Point


class Agent(Protocol):
    """A robot or the operator; see the module docstring for the contract."""

    name: str

    def step(self, obs: Observation) -> Sequence[Action]:
        ...  # pragma: no cover


@dataclass(frozen=True)
class AgentEvent:
    """Something an agent did that a monitor counts (a meeting, a return,
    a task stage).  Agents append these to a log; the embedded engine drains
    it each step and the ROS nodes publish it.  It never feeds back into any
    agent's decisions."""

    time_s: float
    agent: str
    kind: str
    data: Tuple[Tuple[str, Any], ...] = ()

    def get(self, key: str, default: Any = None) -> Any:
        for k, v in self.data:
            if k == key:
                return v
        return default


def event(time_s: float, agent: str, kind: str, **data: Any) -> AgentEvent:
    """Build an :class:`AgentEvent` with keyword data (sorted for determinism)."""
    return AgentEvent(time_s, agent, kind, tuple(sorted(data.items())))
