"""The operator's record of one assistance task (II-B), shared by the task
desk and its parts (:mod:`.task_desk`, :mod:`.lost_robots`,
:mod:`.ring_transitions`)."""

import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from .base import LINK_MARGIN
from .packets import ChainNotice, RelayAssignment, TaskNews

Point = Tuple[float, float]

NOTICE_S = 5.0            # an end-of-task or re-plan notice is sent down the chain for this long


@dataclass
class TaskRecord:
    task_id: int
    point: Point
    robot: str
    priority: float
    duration_s: float
    status: str = "received"
    received_s: float = -1.0
    confirm_due_s: float = math.inf
    confirmed_s: float = -1.0
    done_s: float = -1.0
    reason: str = ""
    chain: Tuple[str, ...] = ()
    anchors: List[Point] = field(default_factory=list)
    roles: Dict[str, RelayAssignment] = field(default_factory=dict)
    ping_since: Optional[float] = None
    last_ping: float = -math.inf
    notice: Optional[ChainNotice] = None
    notice_until: float = -math.inf
    op_target: Optional[Point] = None
    link_margin: float = LINK_MARGIN
    last_origin: float = -math.inf     # origin time of the newest ping (the task robot's clock)
    ping_gaps: int = 0                 # pings lost while the chain stood
    tighten: bool = False              # re-plan the chain with shorter links at the next chance
    tighten_retry_s: float = -math.inf
    robot_lost_s: Optional[float] = None   # given up at this time because i_k was presumed lost
    op_from: Optional[Point] = None        # where the operator stood before it walked for this task
    walk_s: float = -math.inf              # when that walk began
    walk_due_s: Optional[float] = None     # a direct transition's walk starts then (after the notice)
    assigned_s: float = -1.0
    # The wait for i_k at p_k counts from its first chain (re-plans keep it)
    # or from when it was last heard of; -1 until then and once i_k came home.
    robot_wait_s: float = -1.0
    # Chain member -> stamp of its first state seen holding its anchor (mode
    # "relay") for the current roles; absent while it is not there.
    held_from_s: Dict[str, float] = field(default_factory=dict)

    def news(self, now: float) -> TaskNews:
        return TaskNews(self.task_id, self.point, self.robot, self.priority, self.status,
                        self.duration_s if self.confirmed_s >= 0 else -1.0, -1.0, self.received_s,
                        self.confirmed_s, self.done_s, now, self.reason)

