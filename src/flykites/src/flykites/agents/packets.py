"""The data that crosses the radio, as plain dataclasses.

Each type has a one-to-one ROS message in ``flykites_msgs`` (see
:mod:`flykites.ros.convert`).  Bodies are immutable snapshots: a receiver may
keep them without copying.
"""

import math
from dataclasses import dataclass
from typing import Dict, Optional, Tuple

import numpy as np

Point = Tuple[float, float]


@dataclass(frozen=True)
class PlanEvent:
    """One confirmed event of a robot's plan Gamma_i (eq. 1).

    ``kind`` is ``"meet"`` (communication event c_ij with ``partner`` at
    ``point`` at ``time_s``), ``"return"`` (messenger return to the operator,
    ``partner == "operator"``; ``time_s`` is the planned arrival) or ``"relay"``
    (hold the anchor ``point`` of task ``task_id`` from ``time_s`` on).
    """

    kind: str
    partner: str
    point: Point
    time_s: float
    task_id: int = -1


@dataclass(frozen=True)
class RobotState:
    """What one robot last reported about itself (spread through the fleet)."""

    name: str
    point: Point
    stamp_s: float
    mode: str                         # "spread" | "messenger" | "relay" | "transition" | "task" | "idle"
    plan: Tuple[PlanEvent, ...] = ()
    pred: str = ""                     # ring predecessor and successor (they change in transitions)
    succ: str = ""

CLOSED_STATUSES = ("done", "rejected", "unservable")   # a TaskNews status after which nothing more happens


@dataclass(frozen=True)
class TaskNews:
    """What is known of an assistance task phi_k = (p_k, i_k, rho_k, T_k) (eq. 2).

    Times are -1 until they happened.  ``status`` is one of
    ``"discovered"``, ``"received"`` (operator knows), ``"confirmed"``
    (operator gave T_k), ``"assigned"`` (relay roles decided), ``"active"``
    (chain up), ``"done"``, ``"rejected"``, ``"unservable"``.
    """

    task_id: int
    point: Point
    robot: str
    priority: float
    status: str = "discovered"
    duration_s: float = -1.0
    discovered_s: float = -1.0
    received_s: float = -1.0
    confirmed_s: float = -1.0
    done_s: float = -1.0
    stamp_s: float = -1.0              # time of the newest change: the newest news wins
    reason: str = ""


@dataclass(frozen=True)
class OperatorState:
    """Where the operator is and where it is walking to."""

    point: Point
    target: Point
    stamp_s: float


@dataclass(frozen=True)
class RelayAssignment:
    """The relay role of one robot for task ``task_id`` (III-B2, eq. 7)."""

    task_id: int
    robot: str
    anchor: Point
    index: int                         # 0 = the task robot i_k at p_k, 1..L = relays toward the operator
    chain: Tuple[str, ...] = ()        # i_k, i^1 .. i^L
    stamp_s: float = -1.0
    # Index 0: when the operator started the task robot's wait for a chain
    # (its give-up runs from there, the operator's limits too); -1 = unknown.
    wait_since_s: float = -1.0


@dataclass(frozen=True)
class RingChange:
    """A change of one robot's ring neighbours decided by the operator in a
    mode transition (III-C): ``robot`` takes ``pred``/``succ`` (empty =
    unchanged), drops its meeting with ``drop_partner`` and adds ``events``.
    Ring changes spread with every data exchange; the newest per robot wins."""

    robot: str
    stamp_s: float
    pred: str = ""
    succ: str = ""
    drop_partner: str = ""
    events: Tuple[PlanEvent, ...] = ()
    task_id: int = -1


@dataclass(frozen=True)
class ChainPing:
    """Heartbeat from the task robot i_k along its relay chain to the
    operator: the operator counts T_k only while pings arrive (Def. 2).

    ``linked_since_s`` [s] is the latest start of an unbroken run of link
    among the chain's links the ping has crossed, each as the member it
    reached over that link saw it (not in the paper): lost packets leave
    holes in the heartbeat that a flickering link also leaves, and only
    the robots see which it was.  ``-inf`` when nobody said."""

    task_id: int
    origin_s: float
    linked_since_s: float = -math.inf


@dataclass(frozen=True)
class ChainNotice:
    """The operator's word down a relay chain: the task is ``status`` (done
    or rejected), with the ring changes and new relay roles that follow."""

    task_id: int
    status: str
    stamp_s: float
    ring_changes: Tuple[RingChange, ...] = ()
    relays: Tuple[RelayAssignment, ...] = ()


@dataclass(frozen=True)
class DataExchange:
    """The local data D_i a robot (or the operator) sends at a meeting.

    ``map`` is the sender's whole merged map (int8, mission grid shape); a
    transport may compress it.  ``returns`` holds t^i_h (last time robot i
    reached the operator); ``planned_returns`` the arrival times of returns
    already confirmed by some messenger (they count for eq. 6 too).
    """

    sender: str
    stamp_s: float
    map: Optional[np.ndarray] = None
    states: Tuple[RobotState, ...] = ()
    returns: Tuple[Tuple[str, float], ...] = ()
    planned_returns: Tuple[Tuple[str, float], ...] = ()
    tasks: Tuple[TaskNews, ...] = ()
    operator: Optional[OperatorState] = None
    relays: Tuple[RelayAssignment, ...] = ()
    meeting_with: str = ""             # the partner this exchange is a planned meeting with ("" = spontaneous)
    heard_s: float = -1.0              # stamp of the newest data the sender holds from the receiver
    ring_changes: Tuple[RingChange, ...] = ()


@dataclass(frozen=True)
class MeetingAgreement:
    """The outcome of eq. 5, sent by the planning robot to its partner.

    ``next_meeting`` is the new confirmed event c+_ij; ``partner_goals`` the
    frontier goals allotted to the receiver; ``messenger`` names the robot
    that returns to the operator (eq. 6) or is empty.
    """

    planner: str
    partner: str
    next_meeting: PlanEvent
    partner_goals: Tuple[Point, ...] = ()
    messenger: str = ""
    return_event: Optional[PlanEvent] = None


def returns_dict(pairs: Tuple[Tuple[str, float], ...]) -> Dict[str, float]:
    return dict(pairs)


def as_pairs(values: Dict[str, float]) -> Tuple[Tuple[str, float], ...]:
    return tuple(sorted(values.items()))


__all__ = ["CLOSED_STATUSES", "PlanEvent", "RobotState", "TaskNews", "OperatorState", "RelayAssignment",
           "RingChange", "ChainPing", "ChainNotice",
           "DataExchange", "MeetingAgreement", "returns_dict", "as_pairs"]
