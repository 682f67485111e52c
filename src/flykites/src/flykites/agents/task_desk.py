"""The operator's side of the assistance tasks (II-B, III-B, III-C, Alg. 1).

The desk keeps every task the operator has heard of and its stage:
``received`` (stage T1 ends), ``confirmed`` (the human gave T_k: stage T2),
``assigned`` (relay topology and roles decided), ``active`` (pings arrive
through the chain), ``done``; or ``rejected`` / ``unservable`` with a reason.

Assignment happens when a robot (the messenger) is in contact, since the
messenger has just brought the newest plans of the fleet (III-B2):

* relay topology (III-B1): the shortest path from p_k to the operator on the
  operator's map, anchors chosen greedily with line of sight on that map
  (unknown cells block, a 5 % range margin);
* operator movement (III-B3 (I)): with more relays needed than robots free,
  the operator walks along the topology to the anchor that makes the chain
  short enough;
* relay roles (eq. 7): the messenger and the robots that follow it on the
  ring, assigned to anchors by a bottleneck assignment of their arrival
  times (each robot's next confirmed meeting is where it will learn of its
  role);
* ring repair (III-C1): for each block of leaving robots the outside
  predecessor and successor are linked; the successor takes over the
  predecessor's meeting with the block.

When the chain has held for T_k the task is done; the relay robots either go
straight to the next queued task (direct transition, unless disabled: the
``no-dt`` baseline) or rejoin the ring by the re-insertion of III-C2.
The project's reading of III-C2: all relay robots wait at the place p_{j*+1}
of the meeting they join (the paper lets them wait on j*'s path, but j*
explores between meetings, so only the meeting place is sure to be visited).
"""

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from ..relay.assignment import InfeasibleAssignment, bottleneck_assignment, relay_robots_after
from ..relay.topology import RelayTopology, operator_advance, relay_topology, topology_with_operator_at
from ..relay.transitions import SpreadEvent, reinsertion_plan, repair_ring, ring_neighbours
from .base import LINK_MARGIN
from .packets import CLOSED_STATUSES, ChainNotice, PlanEvent, RelayAssignment, RingChange, TaskNews
from .relay_role import RELAY_GIVE_UP_T_H, TASK_ROBOT_GIVE_UP_T_H
from .robot import RETRY_GAP_S

Point = Tuple[float, float]

PING_TIMEOUT_S = 1.6      # a gap in the chain's heartbeat longer than this is a break
TIGHT_LINK_MARGIN = 0.7   # ... and within 70 % once the chain has dropped pings (flaky links)
RING_CHANGE_STAMP_STEP_S = 1e-3   # a second ring change for a robot in one step is stamped this much later
WALK_BACK_T_H = 8.0       # an operator nobody reached for this many T_h after walking for a chain walks back
WALK_KNOWN_S = 30.0       # ... unless a robot reached it this long after the walk began (the messenger has left)
NOTICE_S = 5.0            # an end-of-task or re-plan notice is sent down the chain for this long
# The first relay of a forming chain holds an anchor linked to p_k, where i_k
# waits; linked robots exchange data every spontaneous cooldown (30 s), and
# the chain carries it here.  A relay that stood there this many T_h with no
# news since of an i_k last heard of at p_k means i_k is gone (dead or stuck).
TASK_ROBOT_ABSENT_T_H = 3.0
# News of a task robot presumed lost, stamped less than the shortest lost
# limit (TASK_ROBOT_ABSENT_T_H) before its task was given up, shows it was
# not yet silent that long then: the loss was premature, and the task reopens
# on such news even when others carry it in late (the robot was out of
# everyone's reach).  News of a robot that died at least that long before
# the give-up can never do so; one that died later was still alive then,
# and its reopened task meets the lost limits again.
LOST_NEWS_WINDOW_T_H = TASK_ROBOT_ABSENT_T_H
# A relay of a forming chain whose down-neighbour (the member next toward the
# operator) has held its anchor this many T_h by its own states, with no news
# of the relay since, is not at its anchor, where the two would be linked:
# from then on it is judged like a robot without a role (presumed lost after
# 4 T_h without news).  A live one is still on its way; relays in Table I's
# missions reached their anchors at most 230 s after their down-neighbour.
RELAY_ABSENT_T_H = 6.0
# sep takes exploration as over when the operator's map did not grow for this
# many T_h while this share of the fleet brought its data (see _exploration_over).
SEP_QUIET_T_H = 5.0
SEP_QUIET_SHARE = 0.5
PRESUMED_LOST_PREFIX = "the task robot "   # the start of the reason a task is given up for its robot presumed lost


def presumed_lost_reason(robot: str) -> str:
    """The unservable reason of a task given up because its robot was
    presumed lost: provisional, the task reopens when the robot is heard of."""
    return f"{PRESUMED_LOST_PREFIX}{robot} was lost"


def is_provisional(reason: str) -> bool:
    """Whether an unservable ``reason`` is :func:`presumed_lost_reason`'s:
    the task reopens when its robot is heard of, so it does not end a mission."""
    return reason.startswith(PRESUMED_LOST_PREFIX)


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


@dataclass(frozen=True)
class DeskOptions:
    """Switches that turn FlyKites into the paper's baselines (V-C)."""

    direct_transition: bool = True       # False: the no-dt baseline
    operator_moves: bool = True          # False: op-sta (operator never moves)
    chains: bool = True                  # False: op-dm (the operator walks to the robot)
    serve_after_exploration: bool = False  # True: sep


class TaskDesk:
    """Task bookkeeping and relay planning of the operator agent."""

    def __init__(self, operator, script: Dict[int, Tuple[float, float]], options: DeskOptions) -> None:
        self.op = operator
        self.script = script            # task_id -> (priority, duration_s): the scripted human
        self.options = options
        self.tasks: Dict[int, TaskRecord] = {}
        self.ring: List[str] = list(operator.setup.robots)
        self.ring_changes: Dict[str, RingChange] = {}
        self.busy: Dict[str, int] = {}   # robot -> task it serves
        self.dropped: Dict[str, float] = {}   # robot presumed lost -> when it was taken off the ring
        self.rejected: Dict[int, str] = {}
        self.waiting: List[str] = []     # released robots waiting at the operator to rejoin
        self.postponed: Dict[int, float] = {}
        self.map_version = -1            # sep: the operator map's version when it last grew ...
        self.quiet_since_s = 0.0         # ... when that was ...
        self.quiet_visitors: Set[str] = set()   # ... and who brought data since without growing it
        self.exploration_over_s: Optional[float] = None   # sep: when it took exploration as over

    # -- the human's actions (the scripted operator and the rviz GUI call these) ---------
    def confirm_task(self, task_id: int, duration_s: Optional[float] = None) -> bool:
        rec = self.tasks.get(task_id)
        if rec is None or rec.status != "received":
            return False
        if duration_s is not None:
            rec.duration_s = float(duration_s)
        rec.status = "confirmed"
        rec.confirmed_s = self.op.now
        self.op.log.add(self.op.now, "task_confirmed", task_id=task_id, duration_s=rec.duration_s)
        return True

    def set_task_duration(self, task_id: int, duration_s: float) -> bool:
        rec = self.tasks.get(task_id)
        if rec is None or rec.status in CLOSED_STATUSES or not duration_s > 0:
            return False
        rec.duration_s = float(duration_s)
        return True

    def declare_done(self, task_id: int) -> bool:
        rec = self.tasks.get(task_id)
        if rec is None or rec.status not in ("assigned", "active"):
            return False
        self._finish(rec, "done")
        return True

    def reject_task(self, task_id: int, reason: str = "rejected by the operator") -> bool:
        rec = self.tasks.get(task_id)
        if rec is None or rec.status in CLOSED_STATUSES:
            return False
        if rec.status in ("assigned", "active"):
            self._finish(rec, "rejected")
        rec.status = "rejected"
        rec.reason = reason
        self.op.log.add(self.op.now, "task_rejected", task_id=task_id, reason=reason)
        return True

    def unservable_reason(self, task_id: int) -> Optional[str]:
        rec = self.tasks.get(task_id)
        if rec is None or rec.status not in ("rejected", "unservable"):
            return None
        return rec.reason

    # -- news and heartbeat ------------------------------------------------------------
    def on_news(self, news: TaskNews) -> None:
        if news.task_id in self.tasks:
            return
        priority, duration = self.script.get(news.task_id, (news.priority, 60.0))
        now = self.op.now
        rec = TaskRecord(news.task_id, tuple(news.point), news.robot, priority, duration,
                         received_s=now, confirm_due_s=now + self.op.config.operator_interaction_s
                         + self.postponed.get(news.task_id, 0.0))
        self.tasks[news.task_id] = rec
        self.op.log.add(now, "task_received", task_id=news.task_id, robot=news.robot)
        if news.task_id in self.rejected:
            self.reject_task(news.task_id, self.rejected[news.task_id])

    def on_ping(self, task_id: int, origin_s: Optional[float] = None) -> None:
        """A heartbeat of task ``task_id`` that left the task robot at ``origin_s``.

        The task robot pings every step and each relay forwards a new ping
        at once, so every step every link carries one ping: a hole in the
        origin times is a step in which some link of the chain was down.
        Until the chain has been re-planned with short links such a hole
        restarts T_k (the chain broke, Def. 2) and asks for that re-plan;
        afterwards lost packets are tolerated while new pings keep coming
        (no new one for PING_TIMEOUT_S is a break, :meth:`tick`), as on any
        radio.  A relay repeats the newest ping it holds in a step that
        brought none (RelayRole._repeat_ping); such a repeat is no news."""
        rec = self.tasks.get(task_id)
        if rec is None or rec.status not in ("assigned", "active"):
            return
        if origin_s is not None and origin_s <= rec.last_origin:
            return      # a relay's repeat of a heartbeat we hold: nothing new came up the chain
        now = self.op.now
        op = self.op
        if rec.ping_since is None and op.is_walking():
            # Still walking to the place the chain was planned for: its top
            # link is at the range limit on the way and comes and goes, so
            # T_k starts only there (a soak run counted from such a ping,
            # ended 3 s before the true chain had stood for T_k, and the task
            # was never served).
            rec.last_ping = now
            if origin_s is not None:
                rec.last_origin = max(rec.last_origin, origin_s)
            return
        if rec.ping_since is None:
            rec.ping_since = now
            rec.status = "active"
            rec.op_from = None        # the chain reached the operator: its place is known
            self.op.log.add(now, "task_chain_up", task_id=task_id)
        elif origin_s is not None and origin_s - rec.last_origin > 1.5 * self.op.config.dt_s:
            rec.ping_gaps += 1
            if rec.link_margin > TIGHT_LINK_MARGIN:
                rec.ping_since = now
                self._ask_tighten(rec)
        rec.last_ping = now
        if origin_s is not None:
            rec.last_origin = max(rec.last_origin, origin_s)

    def _ask_tighten(self, rec: TaskRecord) -> None:
        if not rec.tighten and rec.link_margin > TIGHT_LINK_MARGIN:
            rec.tighten = True
            self.op.log.add(self.op.now, "task_chain_flaky", task_id=rec.task_id, gaps=rec.ping_gaps)

    # -- every step ----------------------------------------------------------------------
    def tick(self) -> None:
        now = self.op.now
        self._note_anchor_holds()
        for rec in self.tasks.values():
            if rec.walk_due_s is not None and now >= rec.walk_due_s:
                rec.walk_due_s = None
                if rec.status in ("assigned", "active") and rec.op_target is not None:
                    self.op.set_target(rec.op_target, link_to=self._chain_top(rec))
        if int(now * 2) % 20 == 0:     # every 10 s
            self._replan_broken()
        for rec in self._by_priority():
            if rec.status == "received" and now >= rec.confirm_due_s:
                self.confirm_task(rec.task_id)
            if rec.status == "active" and now - rec.last_ping > PING_TIMEOUT_S:
                rec.ping_since = None
                rec.status = "assigned"
                rec.ping_gaps += 1
                self.op.log.add(now, "task_chain_break", task_id=rec.task_id)
                self._ask_tighten(rec)
            if rec.status == "active" and rec.ping_since is not None and \
                    now - rec.ping_since >= rec.duration_s + PING_TIMEOUT_S:
                # The last ping left the task robot at most one hop-delay ago:
                # waiting PING_TIMEOUT_S longer makes sure T_k fully elapsed there.
                self._finish(rec, "done")
        self.tighten_chains()

    def _last_heard(self, name: str) -> float:
        """Newest mission time [s] the operator has news of robot ``name``: its state or its return."""
        st = self.op.states.get(name)
        return max(st.stamp_s if st is not None else 0.0, self.op.returns.get(name, 0.0))

    def _heard_alive_after(self, name: str, lost_s: float) -> bool:
        """Whether the operator's news of robot ``name``, presumed lost at
        mission time ``lost_s`` [s], undoes the loss: news newer than the
        loss, or news within LOST_NEWS_WINDOW_T_H before it that is not
        past the 4 T_h lost limit now (older news would only lose the
        robot again at once).  A task reopened before its confirmation
        whose news passes that limit during T2 is given up again: once per
        piece of news, so it cannot flip back and forth."""
        t_h = self.op.config.return_latency_s
        heard = self._last_heard(name)
        return heard > lost_s or (heard > lost_s - LOST_NEWS_WINDOW_T_H * t_h and self.op.now - heard <= 4.0 * t_h)

    def _asked(self, name: str) -> List[TaskRecord]:
        """Robot ``name``'s own tasks the operator knows that wait for their chain."""
        return [r for r in self.tasks.values() if r.robot == name and r.status in ("received", "confirmed")]

    def _asks(self, name: str) -> bool:
        """Robot ``name`` has a task of its own the operator knows that waits for its chain."""
        return bool(self._asked(name))

    def lost_robots(self) -> List[str]:
        """Robots nobody has heard of for 4 T_h: presumed lost (dead or stuck
        for good); they get no role, and a task that needs one is re-planned."""
        op = self.op
        horizon = 4.0 * op.config.return_latency_s
        lost = []
        for name in op.setup.robots:
            heard = self._last_heard(name)
            task = self.tasks.get(self.busy[name]) if name in self.busy else None
            if task is not None and name == task.robot:
                if task.status == "assigned" and self._task_robot_absent(task):
                    lost.append(name)
                    continue
                # i_k waits at p_k from the first chain it was given: re-plans
                # (relays that gave up) must not keep a dead i_k alive forever.
                heard = max(heard, task.robot_wait_s)
            elif task is not None and task.roles:
                # A new chain starts a new wait for its relays: count from its assignment.
                heard = max([heard] + [ra.stamp_s for ra in task.roles.values()])
            asked = self._asked(name) if task is None else []
            if asked:
                if all(heard < (r.confirmed_s if r.confirmed_s >= 0.0 else op.now) - horizon for r in asked):
                    # Its newest news was past the lost limit already when
                    # its task was confirmed (or now, for a task not yet
                    # confirmed): a live i_k explores until it
                    # learns of the confirmation, so its silence then was not
                    # the wait at p_k (not in the paper; without this a dead
                    # i_k held its chain's relays for 16 T_h: soak,
                    # cave_fingers 12).  If it was only out of reach, its
                    # task reopens when it is heard of (_reopen_heard).
                    lost.append(name)
                    continue
                # It waits at p_k for its chain, out of everyone's way and
                # reach: silence is expected.  A dead one is found when its
                # chain is assigned (the "assigned" limit below).
                continue
            elif task is None:
                limit = horizon
            elif task.status == "assigned":
                # It may wait at its anchor (or at p_k) for the others, out of
                # everyone's reach until the chain is up: a transition can take
                # many T_h, and a false loss would cost the task.  A relay whose
                # down-neighbour stands without it is not waiting there.
                limit = horizon if self._relay_absent(task, name) else 4.0 * horizon
            else:
                continue                  # a standing chain talks through its heartbeat
            if op.now - heard > limit:
                lost.append(name)
        return lost

    def _holds_anchor(self, rec: TaskRecord, member: str) -> bool:
        """The operator's newest state of chain member ``member`` shows it in
        relay mode at its anchor for ``rec``'s current roles."""
        role = rec.roles.get(member)
        st = self.op.states.get(member)
        return role is not None and st is not None and st.mode == "relay" and st.stamp_s >= role.stamp_s \
            and math.hypot(st.point[0] - role.anchor[0], st.point[1] - role.anchor[1]) <= 0.5

    def _note_anchor_holds(self) -> None:
        """Start or stop each chain member's held-since clock from the states
        the operator has now (every step, so the clock does not depend on
        when it is read)."""
        for rec in self.tasks.values():
            for member in [m for m in rec.held_from_s if not self._holds_anchor(rec, m)]:
                del rec.held_from_s[member]
            for member in rec.roles:
                if member not in rec.held_from_s and self._holds_anchor(rec, member):
                    rec.held_from_s[member] = self.op.states[member].stamp_s

    def _anchor_held_s(self, rec: TaskRecord, member: str) -> Optional[float]:
        """How long [s] chain member ``member`` has held its anchor for
        ``rec``'s current roles by its own states the operator has (from the
        first such state seen at a step to the newest), or None while it is
        not there."""
        if not self._holds_anchor(rec, member):
            return None
        stamp_s = self.op.states[member].stamp_s
        return stamp_s - rec.held_from_s.get(member, stamp_s)

    def _silent_beside(self, rec: TaskRecord, name: str, neighbour: str, absent_s: float) -> bool:
        """``neighbour`` has held its anchor ``absent_s`` [s] by its own states
        and the operator has had no news of ``name`` for that long before the
        newest of them."""
        held = self._anchor_held_s(rec, neighbour)
        return held is not None and held >= absent_s and \
            self._last_heard(name) < self.op.states[neighbour].stamp_s - absent_s

    def _task_robot_absent(self, rec: TaskRecord) -> bool:
        """i_k is gone (dead, or stuck elsewhere): it was last heard of at
        p_k, the chain's first relay has held its anchor, linked to p_k (it
        would exchange data with i_k every spontaneous cooldown), for
        TASK_ROBOT_ABSENT_T_H x T_h by its own states, and the operator has
        had no news of i_k for that long (not in the paper: without this the
        relays of a dead i_k hold their anchors for RELAY_GIVE_UP_T_H x T_h).
        An i_k last heard of elsewhere may still be on its way (a soak run
        gave up a live one that wandered for a way to p_k, and the mission
        ended without its task), so it is waited for as before; a wrong guess
        here is undone when i_k is heard of (:meth:`_reopen_heard`)."""
        if len(rec.chain) < 2 or rec.chain[1] not in rec.roles:
            return False
        op = self.op
        if self._anchor_held_s(rec, rec.chain[1]) is None:
            return False
        task_robot = op.states.get(rec.robot)
        if task_robot is None or math.hypot(task_robot.point[0] - rec.point[0],
                                            task_robot.point[1] - rec.point[1]) > op.config.link_range_m:
            return False
        return self._silent_beside(rec, rec.robot, rec.chain[1], TASK_ROBOT_ABSENT_T_H * op.config.return_latency_s)

    def _relay_absent(self, rec: TaskRecord, name: str) -> bool:
        """Relay ``name`` of ``rec``'s forming chain is not at its anchor: its
        down-neighbour (the next member toward the operator) has held its own
        anchor, linked to ``name``'s, for RELAY_ABSENT_T_H x T_h by its own
        states, and the operator has had no news of ``name`` for that long
        (not in the paper: without this a dead relay held the others for
        16 T_h; soak, cave_fingers 48).  The last relay, linked to the
        operator itself, is left to the 16 T_h limit."""
        k = rec.chain.index(name) if name in rec.chain else 0
        if k == 0 or k + 1 >= len(rec.chain):
            return False
        return self._silent_beside(rec, name, rec.chain[k + 1], RELAY_ABSENT_T_H * self.op.config.return_latency_s)

    def _replan_broken(self) -> None:
        """An assigned chain with a lost member never comes up: plan it again.
        A robot taken off the ring as lost that is heard of again (it was only
        out of reach) goes back in after its reported predecessor."""
        self._restore_heard()
        self._reopen_heard()
        self._walk_back_if_unheard()
        lost = set(self.lost_robots())
        if not lost:
            return
        for rec in self.tasks.values():
            if rec.status in ("confirmed", "received") and rec.robot in lost:
                self._unservable(rec, presumed_lost_reason(rec.robot))
                rec.robot_lost_s = self.op.now
            if rec.status == "assigned" and lost & set(rec.chain):
                if rec.robot in lost:
                    # Its chain never came up and nobody heard of i_k: give
                    # the task up now (freeing the chain for other tasks).  An
                    # i_k that was only waiting at p_k for a chain whose
                    # decision never reached the others gives up too and
                    # comes home: then the task reopens (_reopen_heard).
                    self._unservable(rec, presumed_lost_reason(rec.robot))
                    rec.robot_lost_s = self.op.now
                else:
                    rec.status = "confirmed"
                    # A lost relay explains why i_k, holding at p_k behind it,
                    # was not heard of: its wait restarts with the new chain
                    # (each such re-plan costs a robot, so they are few).
                    rec.robot_wait_s = -1.0
                    self.op.log.add(self.op.now, "task_replanned", task_id=rec.task_id,
                                    lost=sorted(lost & set(rec.chain)))
                self._free_chain(rec)
        for name in lost:
            if name in self.ring:
                self.dropped[name] = self.op.now
        self.ring = [n for n in self.ring if n not in lost]

    def _free_chain(self, rec: TaskRecord) -> List[str]:
        """Free the robots still busy with ``rec``'s chain; returns them in chain order."""
        freed = [n for n in rec.chain if self.busy.get(n) == rec.task_id]
        for name in freed:
            self.busy.pop(name, None)
        return freed

    def member_back(self, name: str) -> None:
        """Robot ``name``, of a chain that never came up, reached the operator
        in spread mode later than it waits for its chain (a relay
        ``RELAY_GIVE_UP_T_H`` after the assignment, the task robot
        ``TASK_ROBOT_GIVE_UP_T_H`` after its first one): it gave up its role,
        so the task is planned again without waiting for the others."""
        op = self.op
        st = op.states.get(name)
        rec = self.tasks.get(self.busy.get(name, -1))
        if st is None or rec is None or rec.status != "assigned" or st.mode not in ("spread", "messenger"):
            return
        if name == rec.robot:
            waited = st.stamp_s - rec.robot_wait_s > TASK_ROBOT_GIVE_UP_T_H * op.config.return_latency_s
        else:
            waited = st.stamp_s > rec.assigned_s + RELAY_GIVE_UP_T_H * op.config.return_latency_s
        if not waited:
            return
        if name == rec.robot:
            rec.robot_wait_s = -1.0      # home: its next chain starts a new wait
        rec.status = "confirmed"
        self._free_chain(rec)
        op.log.add(op.now, "task_replanned", task_id=rec.task_id, gave_up=[name])

    def _walk_back_if_unheard(self) -> None:
        """The operator walked for a chain that never came up and no robot
        has reached it since, for WALK_BACK_T_H x T_h: the decision (and the
        operator's new place) did not get through to the fleet (not in the
        paper).  It walks back to where the fleet last knew it and plans the
        task again.  A robot that reached it after the walk began knows (and
        spreads) the new place: then it stays, however long the next
        messenger takes."""
        op = self.op
        heard = max(list(op.returns.values()) + [r.last_ping for r in self.tasks.values()] + [-math.inf])
        for rec in self._by_priority():
            # A chain planned again after the walk ("confirmed") keeps the
            # walk's origin: with nobody coming, no new chain forms there.
            if rec.status not in ("assigned", "confirmed") or rec.op_from is None:
                continue
            if heard > rec.walk_s + WALK_KNOWN_S:
                rec.op_from = None
                continue
            if op.now - max(heard, rec.assigned_s) <= WALK_BACK_T_H * op.config.return_latency_s:
                continue
            back = rec.op_from
            rec.op_from = rec.op_target = None
            if rec.status == "assigned":
                rec.status = "confirmed"
                self._free_chain(rec)
            op.set_target(back)
            op.log.add(op.now, "operator_walk_back", task_id=rec.task_id, target=back)
            return

    def _reopen_heard(self) -> None:
        """A task given up because its robot was presumed lost is opened
        again when news shows that robot alive (:meth:`_heard_alive_after`:
        it was only out of reach): it still needs help."""
        for rec in self._by_priority():
            if rec.status == "unservable" and rec.robot_lost_s is not None and \
                    self._heard_alive_after(rec.robot, rec.robot_lost_s):
                if rec.confirmed_s < 0.0:
                    # Given up before the operator confirmed it: back to the
                    # operator's desk (T2 again).  Reopened as "confirmed",
                    # its confirmation was skipped and the lost rule counted
                    # from now, so its robot, waiting at p_k, could be
                    # presumed lost again and again.
                    rec.status = "received"
                    rec.confirm_due_s = self.op.now + self.op.config.operator_interaction_s
                else:
                    rec.status = "confirmed"
                rec.reason = ""
                rec.robot_lost_s = None
                rec.robot_wait_s = -1.0
                rec.link_margin = LINK_MARGIN
                self.op.log.add(self.op.now, "task_reopened", task_id=rec.task_id, robot=rec.robot)

    def _restore_heard(self) -> None:
        op = self.op
        for name, dropped_s in sorted(self.dropped.items()):
            st = op.states.get(name)
            if self._last_heard(name) <= dropped_s or name in self.ring or name in self.busy or name in self.waiting:
                continue
            if st is None or st.mode not in ("spread", "messenger"):
                continue      # a robot in a role or on its way home is re-inserted by the transitions
            del self.dropped[name]
            k = self.ring.index(st.pred) + 1 if st.pred in self.ring else len(self.ring)
            self.ring.insert(k, name)
            op.log.add(op.now, "ring_restored", robot=name, after=st.pred)

    def standing_chains(self, besides: Optional[TaskRecord] = None) -> List[TaskRecord]:
        """Tasks whose chain is assigned or up, other than ``besides``."""
        return [r for r in self.tasks.values() if r is not besides and r.status in ("assigned", "active")]

    def _by_priority(self) -> List[TaskRecord]:
        return sorted(self.tasks.values(), key=lambda r: (-r.priority, r.received_s, r.task_id))

    def chain_neighbour(self, rec: TaskRecord) -> Optional[str]:
        """The chain member the operator talks to (the last relay, or i_k)."""
        return rec.chain[-1] if rec.chain else None

    def pending_notices(self) -> List[Tuple[str, ChainNotice]]:
        """Notices still being sent down finished chains; they carry every
        role given since to a robot of that chain (a new task may have been
        assigned to it after the notice was first made)."""
        out = []
        roles = self.active_roles()
        for rec in self.tasks.values():
            if rec.notice is not None and self.op.now <= rec.notice_until and rec.chain:
                if rec.notice.status == "replan":
                    out.append((rec.chain[-1], rec.notice))
                    continue
                mine = tuple(r for r in roles if r.robot in rec.chain and r.task_id != rec.task_id)
                notice = rec.notice
                if mine != notice.relays:
                    notice = ChainNotice(notice.task_id, notice.status, notice.stamp_s, notice.ring_changes, mine)
                    rec.notice = notice
                out.append((rec.chain[-1], notice))
        return out

    # -- assignment (III-B) ----------------------------------------------------------------
    def insert_waiting(self, messenger: str) -> None:
        """Put the robots waiting at the operator into the ring right after
        ``messenger``: they all join its next meeting with its successor
        (the messenger stands here, so its plan is the newest there is)."""
        waiting = [n for n in self.waiting if n not in self.busy]
        now = self.op.now
        if len(waiting) >= 2 and len(self.ring) < 2 and messenger in waiting:
            # Every robot (but at most one, which comes home by itself once
            # it misses its partners) served tasks: the ring starts again at
            # the operator.
            ring = waiting
            for k, name in enumerate(ring):
                pred, succ = ring[k - 1], ring[(k + 1) % len(ring)]
                events = tuple(PlanEvent("meet", p, self.op.here, now + 5.0)
                               for p in sorted({pred, succ}) if p != name)
                self._change(RingChange(name, now, pred=pred if pred != name else "-",
                                        succ=succ if succ != name else "-", drop_partner="*", events=events))
            self.ring = list(ring)
            self.waiting = []
            self.op.log.add(now, "ring_restart", order=list(ring))
            return
        waiting = [n for n in waiting if n != messenger]
        st = self.op.states.get(messenger)
        if not waiting or messenger not in self.ring or st is None or len(self.ring) < 1:
            return
        succ = ring_neighbours(self.ring, messenger)[1] if len(self.ring) > 1 else messenger
        meets = [e for e in st.plan if e.kind == "meet" and e.partner == succ and e.time_s > now]
        if succ == messenger or not meets:
            # The messenger is alone in the ring: start a new ring here, with
            # everyone meeting at the operator as at the mission start.
            ev = PlanEvent("meet", messenger, self.op.here, now + 5.0)
            succ = messenger
        else:
            ev = min(meets, key=lambda e: e.time_s)
        order = [messenger] + waiting + [succ]
        tid = self.ring_changes[waiting[0]].task_id if waiting[0] in self.ring_changes else -1
        # In a ring of two the one meeting of messenger and successor is also
        # the successor's link back to the messenger, which the new ring keeps
        # (succ -> messenger): both keep it, or the decision of a chain
        # could no longer travel that way (soak, cave 4: a relay never
        # learnt its role from its predecessor, 1147 s after the assignment).
        two_ring = succ != messenger and ring_neighbours(self.ring, messenger)[0] == succ
        for k, name in enumerate(order):
            pred = order[k - 1] if k > 0 else ""
            nxt = order[k + 1] if k + 1 < len(order) else ""
            events = []
            if k > 0:
                events.append(PlanEvent("meet", pred, ev.point, ev.time_s))
            if k + 1 < len(order):
                events.append(PlanEvent("meet", nxt, ev.point, ev.time_s))
            if name == messenger and k == 0:
                drop = "*" if succ == messenger else ("" if two_ring else succ)
                self._change(RingChange(name, now, succ=nxt, pred=order[-2] if succ == messenger else "",
                                        drop_partner=drop,
                                        events=tuple(events) + ((PlanEvent("meet", order[-2], ev.point, ev.time_s),)
                                                                if succ == messenger else ()), task_id=tid))
            elif name == succ and succ == messenger:
                continue
            elif name == succ:
                self._change(RingChange(name, now, pred=pred, drop_partner="" if two_ring else messenger,
                                        events=tuple(events), task_id=tid))
            else:
                self._change(RingChange(name, now, pred=pred, succ=nxt, drop_partner="*", events=tuple(events),
                                        task_id=tid))
        # A waiting robot that the ring still lists (its news crossed a ring
        # change) stands here with no meeting: its new place is the one true.
        ring = [n for n in self.ring if n not in waiting]
        k = ring.index(messenger)
        self.ring = ring[:k + 1] + waiting + ring[k + 1:]
        self.waiting = [n for n in self.waiting if n not in waiting]
        self.op.log.add(now, "reinsertion", task_id=tid, j_star=messenger, j_next=succ, order=waiting)

    def try_assign(self, messenger: str) -> None:
        """Serve the most urgent confirmed task the fleet can serve now."""
        if self.options.serve_after_exploration and not self._exploration_over(messenger):
            return
        for rec in self._by_priority():
            if rec.status != "confirmed":
                continue
            if self._assign(rec, messenger):
                return

    def tighten_chains(self, messenger: Optional[str] = None) -> None:
        """Re-plan, once, a standing chain that dropped pings, with links of
        at most TIGHT_LINK_MARGIN of the range (links near the range limit
        are the ones that flicker).

        The project's addition to III-B: the same robots serve, on anchors of
        the new topology, and the operator walks along it (III-B3 (I)) so
        that they suffice.  A walk to a place out of link of the current one
        waits, like every walk of the operator, for a ``messenger`` on the
        ring, which takes the new place to the fleet (unless the ring is
        empty); a shorter one is made at once (a robot coming home still
        finds the operator).  Another chain standing stays linked: the walk
        waits while it would take the operator out of link of that chain's
        last relay.  The new roles travel down the chain in a "replan"
        notice."""
        pending = [rec for rec in self._by_priority() if rec.tighten and rec.status in ("assigned", "active")]
        if not pending:
            return
        # Free to walk: a ring messenger takes the new place along, or no
        # ring robot is left that would come looking for the operator.
        # A ring whose robots all hold at their own tasks (or are lost) sends
        # no messenger either: waiting for one stalled a flaky chain for good
        # (soak, cave seed 1: the ring's only robot held at its task).
        on_ring = self._messenger_tells_ring(messenger, self._held_away())
        now = self.op.now
        for rec in pending:
            if not on_ring and now < rec.tighten_retry_s:
                continue
            others = self.standing_chains(besides=rec)
            # Planned from where the operator will stand: a walk it is on
            # goes on (a chain planned mid-walk had its top link at the range
            # limit when the walk ended, and flickered for good).
            op = self.op
            topo = self._topology(rec, fresh_map=True, margin=TIGHT_LINK_MARGIN,
                                  origin=op.target if op.is_walking() else None)
            relays = list(rec.chain[1:])
            if topo is None:
                rec.tighten = False
                continue
            if topo.n_relays <= len(relays):
                m = topo.n_relays + 1
            elif self.options.operator_moves:
                m = operator_advance(topo, len(relays))
            else:
                rec.tighten = False          # op-sta: the operator may not walk
                continue
            walk = m < topo.n_relays + 1
            if walk:
                topo = topology_with_operator_at(topo, m)
                linked, _ = self.linked_on_map()
                # Walking away from another chain's last relay would break it.
                if (not on_ring and not linked(self.op.here, topo.operator)) or \
                        not all(linked(topo.operator, self._chain_top(r)) for r in others):
                    rec.tighten_retry_s = now + 10.0
                    continue
            rec.tighten = False
            rec.link_margin = TIGHT_LINK_MARGIN
            self._replan_roles(rec, topo, walk)

    @staticmethod
    def _chain_top(rec: TaskRecord) -> Point:
        """The place of ``rec``'s chain member next to the operator."""
        return tuple(rec.anchors[-1]) if rec.anchors else rec.point

    def _replan_roles(self, rec: TaskRecord, topo: RelayTopology, walk: bool) -> None:
        """New anchors for the robots of ``rec``'s chain, in chain order from
        the task outward; relays beyond the new L_k stand at the last anchor
        (or at the operator's new place), where they are harmless."""
        op = self.op
        now = op.now
        ends = list(topo.anchors) or [topo.operator]
        roles = {rec.robot: RelayAssignment(rec.task_id, rec.robot, rec.point, 0, rec.chain, now,
                                            wait_since_s=rec.robot_wait_s)}
        for i, name in enumerate(rec.chain[1:], start=1):
            roles[name] = RelayAssignment(rec.task_id, name, ends[min(i, len(ends)) - 1], i, rec.chain, now)
        rec.roles = roles
        rec.anchors = list(topo.anchors)
        rec.status = "assigned"
        rec.ping_since = None
        rec.notice = ChainNotice(rec.task_id, "replan", now, (), tuple(roles[n] for n in rec.chain))
        rec.notice_until = now + NOTICE_S
        if walk:
            rec.op_target = topo.operator
            op.set_target(topo.operator, link_to=self._chain_top(rec))
        op.log.add(now, "task_chain_tightened", task_id=rec.task_id, relays=topo.n_relays,
                   anchors=[list(rec.point)] + [list(a) for a in topo.anchors] + [list(topo.operator)],
                   operator_moves=walk)

    def _exploration_over(self, messenger: str) -> bool:
        """sep's gate: serve only once exploration is over (V-C).  The
        operator cannot know that it is; it takes it as over when its map
        has no reachable frontier (:meth:`_explored`), or when its map did
        not grow for SEP_QUIET_T_H x T_h while SEP_QUIET_SHARE of the fleet
        brought data.  Not in the paper: a frontier that no scan resolves
        from any place a robot gets to (hidden behind a pillar) kept sep
        from serving at all on willow.  Called on each robot's delivery;
        once over, exploration stays over (sep explores first, then serves)."""
        op = self.op
        if self.exploration_over_s is not None:
            return True
        if op.knowledge.version != self.map_version:
            self.map_version = op.knowledge.version
            self.quiet_since_s = op.now
            self.quiet_visitors = set()
        else:
            self.quiet_visitors.add(messenger)
        quiet = op.now - self.quiet_since_s >= SEP_QUIET_T_H * op.config.return_latency_s and \
            len(self.quiet_visitors) >= SEP_QUIET_SHARE * len(op.setup.robots)
        if quiet or self._explored():
            self.exploration_over_s = op.now
            op.log.add(op.now, "exploration_over", quiet=quiet)
        return self.exploration_over_s is not None

    def _explored(self) -> bool:
        op = self.op
        nav = op.knowledge.nav(op.now, force=True)
        frontiers = op.knowledge.frontiers(op.now)
        field_ = nav.field(op.here)
        if field_ is None:
            return False
        pts = np.array([f.goal for f in frontiers], dtype=float).reshape(-1, 2)
        return not np.isfinite(field_.distances_to(pts)).any() if len(pts) else True

    def linked_on_map(self, margin: float = LINK_MARGIN) -> Tuple[Callable[[Point, Point], bool], float]:
        """(linked(a, b), reach): whether two places [m] are linked on the
        operator's map (line of sight through known-free cells, within
        ``margin`` x the link range), and that reach [m]."""
        return self.op.knowledge.link_test(margin), self.op.config.link_range_m * margin

    def _assign(self, rec: TaskRecord, messenger: str) -> bool:
        op = self.op
        standing = bool(self.standing_chains())
        walking = op.is_walking() or \
            any(r.walk_due_s is not None for r in self.tasks.values())
        if standing and walking:
            # The operator is walking for a chain: a chain planned from where
            # it stands now would lose its link when it arrives.
            return False
        # A walk toward the fleet goes on (the fleet was told of its target):
        # the chain is planned from where the operator will stand.
        topo = self._topology(rec, fresh_map=True, origin=op.target if walking else None)
        if topo is None:
            if self._explored() and not walking:
                self._unservable(rec, "the task location cannot be reached on the explored map")
            return False
        if rec.robot in self.busy:
            return False          # the task robot serves another task right now
        # Robots that can serve: on the ring or waiting here (a chain that
        # ended with no ring to rejoin leaves its robots here), not those
        # holding at their own task out of reach.
        unfree = self._unfree(rec.robot)
        available = len([r for r in self.ring + self.waiting if r not in unfree])
        op_target: Optional[Point] = None
        if not self.options.chains:
            # op-dm: no chain; the operator walks until it links the task robot.
            m = operator_advance(topo, 0)
            op_target = topo.anchor(m)
            topo = topology_with_operator_at(topo, m)
        elif topo.n_relays > available or (self.options.operator_moves and not standing and
                                           topo.n_relays > max(1, int(available * op.config.max_relay_fraction))):
            # The operator walks when the chain needs more robots than are
            # free, or (III-B3) more than max_relay_fraction of them while no
            # other chain stands (walking away would break that chain; with
            # robots enough the task is served in parallel from here).
            if not self.options.operator_moves:
                self._unservable(rec, f"needs {topo.n_relays} relay robots, only {available} can serve "
                                      f"and the operator stays where it is")
                return False
            m = operator_advance(topo, max(1, int(available * op.config.max_relay_fraction)))
            op_target = topo.anchor(m)
            topo = topology_with_operator_at(topo, m)
        if op_target is not None and standing:
            return False          # walking away would break the chains already standing
        if op_target is not None and self.options.chains and not self._messenger_tells_ring(messenger, unfree):
            # Only a messenger on the ring (its next meetings are with ring
            # neighbours) carries the decision and the operator's new place
            # to the others; a robot waiting here to rejoin would leave the
            # fleet heading for where the operator used to be.  Wait for the
            # next ring messenger (if any robot of the ring can come: those
            # holding at their own tasks find the operator through the chain).
            return False
        L = topo.n_relays
        candidates = self._candidates(messenger, L, unfree)
        if len(candidates) < L:
            return False
        roles = self._assign_roles(rec, candidates, topo.anchors)
        if roles is None:
            return False
        walk = self._walk_if_sooner(rec, messenger, roles, candidates, topo, op_target, standing, unfree)
        if walk is not None:
            op_target, topo = walk
            roles = {}
        self._commit(rec, roles, topo, op_target)
        return True

    def _messenger_tells_ring(self, messenger: Optional[str], unfree: Set[str]) -> bool:
        """Whether ``messenger`` can carry a walk of the operator to the
        fleet: it is on the ring, or no ring robot is free to come."""
        return messenger in self.ring or not any(r not in unfree for r in self.ring)

    def _walk_if_sooner(self, rec: TaskRecord, messenger: str, roles: Dict[str, RelayAssignment],
                        candidates: Sequence[str], topo: RelayTopology, op_target: Optional[Point],
                        standing: bool, unfree: Set[str]) -> Optional[Tuple[Point, RelayTopology]]:
        """Not in the paper, off by default (config ``walk_when_sooner``): the
        operator walks to the task robot itself, as op-dm does, when it would
        link it sooner than the planned chain stands; no relay leaves
        exploration.  The extreme case of III-B3 (I), a walk along the
        topology to its last anchor.  The chain's time is estimated as the
        decision travels in stage I of III-C1: each relay learns it at its
        next meeting with its predecessor once that one has it (else a T_h
        later), then drives to its anchor; the operator walks at its own
        speed.  Returns (walk target, topology with the operator there), or
        None to keep the chain."""
        op = self.op
        if not op.config.walk_when_sooner or not roles or not self.options.chains or \
                not self.options.operator_moves or standing:
            return None
        if not self._messenger_tells_ring(messenger, unfree):
            return None         # only a ring messenger carries the walk to the others (see _assign)
        nav = op.knowledge.nav(op.now)
        here = nav.field(op.here)
        if here is None:
            return None
        m0 = operator_advance(topo, 0)
        target = topo.anchor(m0)
        walk_s = here.distance_to(target) / op.config.operator_speed_mps
        learn = op.now
        chain_s = op.now + (here.distance_to(op_target) / op.config.operator_speed_mps
                            if op_target is not None else 0.0)
        for name in [c for c in candidates if c in roles]:
            t, p = self._ready(name)
            learn = t if t >= learn else learn + op.config.return_latency_s
            anchor_field = nav.field(roles[name].anchor)
            drive_m = anchor_field.distance_to(p) if anchor_field is not None else math.inf
            chain_s = max(chain_s, learn + drive_m / op.config.robot_speed_mps)
        if not math.isfinite(walk_s) or op.now + walk_s >= chain_s:
            return None
        op.log.add(op.now, "walk_instead_of_chain", task_id=rec.task_id, walk_s=walk_s,
                   chain_s=chain_s - op.now)
        return target, topology_with_operator_at(topo, m0)

    def _topology(self, rec: TaskRecord, fresh_map: bool, margin: Optional[float] = None,
                  origin: Optional[Point] = None) -> Optional[RelayTopology]:
        """III-B1 on the operator's map: the shortest path from p_k to the
        operator (or to ``origin``, where it will stand), anchors chosen
        greedily within ``margin`` (default ``rec.link_margin``) of the link
        range; None if p_k cannot be reached."""
        op = self.op
        t0 = time.perf_counter()
        nav = op.knowledge.nav(op.now, force=fresh_map)
        field_ = nav.field(op.here if origin is None else origin)
        path = field_.path_to(rec.point) if field_ is not None else None
        topo = None
        if path is not None:
            linked, reach = self.linked_on_map(rec.link_margin if margin is None else margin)
            topo = relay_topology(list(reversed(path)), linked, step_m=0.3, reach_m=reach)
        op.log.add(op.now, "relay_planner_call", stage="topology", task_id=rec.task_id,
                   wall_ms=(time.perf_counter() - t0) * 1e3)
        return topo

    def _commit(self, rec: TaskRecord, roles: Dict[str, RelayAssignment], topo: RelayTopology,
                op_target: Optional[Point], walk_delay_s: float = 0.0) -> None:
        """Record an assignment: the chain i_k, i^1..i^L, the roles stamped
        now, the busy robots, the ring repair around them (III-C1) and the
        operator's walk, if any."""
        op = self.op
        now = op.now
        chain = (rec.robot,) + tuple(sorted(roles, key=lambda n: roles[n].index))
        if rec.robot_wait_s < 0.0:
            rec.robot_wait_s = now
        rec.roles = {n: RelayAssignment(rec.task_id, n, roles[n].anchor, roles[n].index, chain, now)
                     for n in roles}
        rec.roles[rec.robot] = RelayAssignment(rec.task_id, rec.robot, rec.point, 0, chain, now,
                                               wait_since_s=rec.robot_wait_s)
        rec.chain = chain
        rec.anchors = list(topo.anchors)
        rec.status = "assigned"
        rec.op_target = op_target
        rec.assigned_s = now
        if op_target is not None and rec.op_from is None:
            rec.op_from = op.target   # kept through re-plans: where the fleet last knew the operator
            rec.walk_s = now
        for name in chain:
            self.busy[name] = rec.task_id
        self._repair_ring(list(chain), rec.task_id)   # robots already off the ring are skipped
        if op_target is not None and walk_delay_s > 0.0:
            rec.walk_due_s = now + walk_delay_s
        elif op_target is not None:
            op.set_target(op_target, link_to=self._chain_top(rec))
        op.log.add(now, "task_assigned", task_id=rec.task_id, relays=topo.n_relays, chain=list(chain),
                   anchors=[list(rec.point)] + [list(a) for a in topo.anchors] + [list(topo.operator)],
                   operator_moves=op_target is not None)

    def _candidates(self, messenger: str, count: int, exclude: Set[str]) -> List[str]:
        """III-B2: the messenger and the robots that follow it on the ring
        (as the robots report it, else as the operator records it), none of
        ``exclude`` (:meth:`_unfree`).  A messenger off the ring (it is
        rejoining) offers the free robots in ring order instead; the
        bottleneck assignment then picks among them."""
        if count <= 0:
            return []
        if self.options.serve_after_exploration:
            # After exploration there are no ring meetings left to carry the
            # decision: take robots the operator heard from recently.
            horizon = 2.0 * self.op.config.return_latency_s
            recent = [n for n in self.ring + self.waiting if n not in exclude
                      and self.op.now - self.op.returns.get(n, -math.inf) <= horizon]
            if len(recent) >= count:
                return recent
        # The ring as the robots report it first, then the operator's: a
        # reported ring can be a short cycle split off the operator's (a
        # re-insertion whose ring change has reached only some robots) with
        # too few robots for the chain.  The decision also travels in any
        # robot's data, so the operator's order serves then (cave, seed 11:
        # the task robot stood here with its news, and the chain was
        # decided only after it had left, on the next messenger).
        reported = self._reported_ring(messenger)
        for ring in [r for r in (reported, self.ring) if r is not None and messenger in r]:
            try:
                if messenger not in exclude:
                    return [messenger] + relay_robots_after(messenger, ring, count - 1,
                                                            exclude=exclude | {messenger})
                return relay_robots_after(messenger, ring, count, exclude=exclude)
            except ValueError:
                continue
        if messenger in self.ring:
            return []
        free = [n for n in self.ring + self.waiting if n not in exclude]
        return free if len(free) >= count else []

    def _unfree(self, task_robot: str) -> Set[str]:
        """Robots that cannot be relays for ``task_robot``'s task now: busy,
        presumed lost, that task robot, and robots whose own task waits for
        its chain (they hold at their p_k once they know it is confirmed,
        out of the ring's reach) unless they are here."""
        return set(self.busy) | {task_robot} | self._held_away()

    def _held_away(self) -> Set[str]:
        """Robots that will not come to the operator: presumed lost, or
        holding at their own task's p_k out of the ring's reach (its chain
        waits) unless they are here."""
        held = set(self.lost_robots())
        held |= {n for n in self.op.setup.robots if self._asks(n) and n not in self.op.contacts_now}
        return held

    def _reported_ring(self, messenger: str) -> Optional[List[str]]:
        """The ring as the robots report it (each state names its successor),
        walked from the messenger; None unless the walk closes into a cycle of
        robots the operator counts on the ring.  The decision travels along
        the robots' own links, so the relays must follow those, not the
        operator's record, when the two differ (a ring change still on its way)."""
        walk, closed = self.reported_walk(messenger)
        return walk if closed and len(walk) >= 2 else None

    def reported_walk(self, messenger: str) -> Tuple[List[str], bool]:
        """The messenger, then each reported successor (a robot the operator
        counts on the ring), up to the first break; and whether the walk
        came back to the messenger (closed into a cycle)."""
        walk = [messenger]
        while True:
            st = self.op.states.get(walk[-1])
            nxt = st.succ if st is not None else ""
            if nxt == messenger:
                return walk, True
            if nxt in ("", "-") or nxt in walk or nxt not in self.ring:
                return walk, False
            walk.append(nxt)

    def _ready(self, name: str) -> Tuple[float, Point]:
        """When and where robot ``name`` will learn of its role: now if it is
        here, else at its next confirmed meeting with its predecessor."""
        op = self.op
        if name in op.contacts_now:
            return op.now, op.states[name].point if name in op.states else op.here
        st = op.states.get(name)
        if st is None:
            return op.now, op.here
        meets = [e for e in st.plan if e.kind == "meet" and e.partner == st.pred and e.time_s >= op.now - 60.0]
        if meets:
            e = min(meets, key=lambda e: e.time_s)
            return max(e.time_s, op.now), e.point
        return max(st.stamp_s, op.now), st.point

    def _assign_roles(self, rec: TaskRecord, candidates: Sequence[str],
                      anchors: Sequence[Point]) -> Optional[Dict[str, RelayAssignment]]:
        if not anchors:
            return {}
        op = self.op
        t0 = time.perf_counter()
        nav = op.knowledge.nav(op.now)
        speed = op.config.robot_speed_mps
        ready = [self._ready(name) for name in candidates]
        metres = nav.distances_from(anchors, [p for _, p in ready])    # (anchors, candidates)
        if metres is None:
            return None
        cost = np.array([t for t, _ in ready])[:, None] + metres.T / speed    # eq. 7
        t1 = time.perf_counter()
        try:
            robot_of_anchor, _ = bottleneck_assignment(cost)
        except InfeasibleAssignment:
            return None
        finally:
            # wall_ms: the whole call, T_Nav included; solve_ms: the LBAP alone
            t2 = time.perf_counter()
            op.log.add(op.now, "relay_planner_call", stage="assignment", task_id=rec.task_id,
                       size=list(cost.shape), wall_ms=(t2 - t0) * 1e3, solve_ms=(t2 - t1) * 1e3)
        roles = {}
        for a, i in enumerate(robot_of_anchor):
            name = candidates[int(i)]
            roles[name] = RelayAssignment(rec.task_id, name, tuple(anchors[a]), a + 1)
        return roles

    def _repair_ring(self, leaving: List[str], task_id: int) -> None:
        """III-C1: link the outside neighbours of every block of leaving robots."""
        ring = self.ring
        remaining = repair_ring(ring, leaving)
        now = self.op.now
        changes: Dict[str, RingChange] = {}

        def add(change: RingChange) -> None:
            # A robot whose two neighbours both leave (in two blocks) gets
            # a change for each side: merge them, or the second one would
            # replace the first and leave it linked to a leaving robot on
            # that side, keeping its meeting with it.
            old = changes.get(change.robot)
            if old is not None:
                events = old.events + tuple(e for e in change.events
                                            if all(e.partner != o.partner for o in old.events))
                change = RingChange(change.robot, now, pred=change.pred or old.pred, succ=change.succ or old.succ,
                                    drop_partner="*", events=events, task_id=task_id)
            changes[change.robot] = change

        if len(remaining) >= 2:
            for k, name in enumerate(ring):
                if name in leaving:
                    continue
                nxt = ring[(k + 1) % len(ring)]
                if nxt not in leaving:
                    continue
                first = nxt
                j = (k + 1) % len(ring)
                while ring[j] in leaving:
                    last = ring[j]
                    j = (j + 1) % len(ring)
                succ = ring[j]
                t, p = self._meeting_between(name, first)
                ev_pred = PlanEvent("meet", succ, p, t)
                ev_succ = PlanEvent("meet", name, p, t)
                add(RingChange(name, now, succ=succ, drop_partner=first, events=(ev_pred,), task_id=task_id))
                add(RingChange(succ, now, pred=name, drop_partner=last, events=(ev_succ,), task_id=task_id))
        for change in changes.values():
            self._change(change)
        self.ring = remaining

    def _meeting_between(self, a: str, b: str) -> Tuple[float, Point]:
        """The confirmed meeting of ``a`` with ``b`` as the operator knows it."""
        op = self.op
        for name, partner in ((a, b), (b, a)):
            st = op.states.get(name)
            if st is None:
                continue
            for e in st.plan:
                if e.kind == "meet" and e.partner == partner:
                    return e.time_s, e.point
        st = op.states.get(a)
        return (op.now + op.config.return_latency_s, st.point if st is not None else op.here)

    def _change(self, change: RingChange) -> None:
        """Issue ``change``; a robot applies only a change newer than its
        last one, so a second change for it in the same step gets a stamp
        just after the first.  Equal stamps lost it: on the cave (seed 0,
        speed_spread 0.02) a re-insertion and a new chain's ring repair
        both changed robot_4 at 1339.5 s, robot_4 kept the first (the
        re-inserted robots hear it at once), never dropped the robot that
        had left for the chain, and that relay kept meeting it as its
        handover for 960 s instead of going to its anchor."""
        old = self.ring_changes.get(change.robot)
        if old is not None and change.stamp_s <= old.stamp_s:
            change = dataclasses.replace(change, stamp_s=old.stamp_s + RING_CHANGE_STAMP_STEP_S)
        self.ring_changes[change.robot] = change

    # -- completion and the way back (III-C2) ------------------------------------------------
    def _finish(self, rec: TaskRecord, status: str) -> None:
        op = self.op
        now = op.now
        if status == "done":
            rec.status = "done"
            rec.done_s = now
            op.log.add(now, "task_done", task_id=rec.task_id)
        released = self._free_chain(rec)
        new_roles: Tuple[RelayAssignment, ...] = ()
        if self.options.direct_transition and status == "done":
            new_roles = self._direct_transition(released)
            released = [n for n in released if n not in {r.robot for r in new_roles}]
        changes = self._reinsert(rec, released)
        rec.notice = ChainNotice(rec.task_id, rec.status, now, tuple(changes), new_roles)
        rec.notice_until = now + NOTICE_S

    def _direct_transition(self, released: List[str]) -> Tuple[RelayAssignment, ...]:
        """Relay robots go straight to the next queued task (Alg. 1, III-D):
        the most urgent confirmed one only (serving a later one first would
        keep the robots, and the operator, from the one that waits longest)."""
        rec = next((r for r in self._by_priority() if r.status == "confirmed"), None)
        if rec is None or not self._assign_direct(rec, released):
            return ()
        self.op.log.add(self.op.now, "direct_transition", task_id=rec.task_id)
        return tuple(rec.roles[n] for n in rec.chain if n in released)

    def _lone_meeting(self, rec: TaskRecord, released: List[str]) -> Optional[Tuple[PlanEvent, str]]:
        """The next meeting the only robot left on the ring expects with a
        released robot (from its last reported plan; relays report none),
        moved on by the retry rule of missed meetings to a time that robot
        can make from its anchor; None if there is no such robot."""
        if len(self.ring) != 1:
            return None
        op = self.op
        lone = self.ring[0]
        st = op.states.get(lone)
        if st is None:
            return None
        for ev in sorted((e for e in st.plan if e.kind == "meet" and e.partner in released),
                         key=lambda e: e.time_s):
            field_ = op.knowledge.nav(op.now).field(tuple(ev.point))
            role = rec.roles.get(ev.partner)
            if field_ is None or role is None:
                continue
            arrive = op.now + field_.distance_to(role.anchor) / op.config.robot_speed_mps * op.config.nav_slack
            t = ev.time_s
            while t < arrive:
                t += op.config.meeting_wait_s + RETRY_GAP_S     # the robots' own retry times (robot._missed)
            return PlanEvent("meet", lone, tuple(ev.point), t), ev.partner
        return None

    def _assign_direct(self, rec: TaskRecord, released: List[str]) -> bool:
        """Serve ``rec`` with the robots just released from a chain.

        When they are too few from here, the operator walks along the new
        topology until they suffice (III-B3 (I)), unless another chain
        stands.  The decision and the operator's new place reach the
        released robots through the old chain's notice, without a ring
        messenger; a task robot that is not one of them holds at p_k, where
        the chain comes to it, and ring robots that come home to an empty
        place look for the operator at the end of the newest chain they know
        (``_search_operator``).  Requiring i_k among the released robots, as
        an earlier version did, left the next task waiting for a ring
        messenger (cave seed 12: 171 s) and gave higher latencies: twenty
        seeds, BENCHMARKS.md, "Twenty seeds"."""
        topo = self._topology(rec, fresh_map=False)
        if topo is None or rec.robot in self.busy:
            return False
        candidates = [n for n in released if n != rec.robot]
        op_target: Optional[Point] = None
        if topo.n_relays > len(candidates):
            if not (self.options.operator_moves and self.options.chains):
                return False
            if self.standing_chains(besides=rec):
                return False
            m = operator_advance(topo, len(candidates))
            op_target = topo.anchor(m)
            topo = topology_with_operator_at(topo, m)
            if topo.n_relays > len(candidates):
                return False
        roles = self._assign_roles(rec, candidates, topo.anchors)
        if roles is None:
            return False
        # The operator stays until the end-of-task notice, which carries the
        # new roles down the old chain, has been sent: walking at once can
        # take it out of link of the chain before the notice gets through.
        self._commit(rec, roles, topo, op_target, walk_delay_s=NOTICE_S)
        return True

    def _reinsert(self, rec: TaskRecord, released: List[str]) -> List[RingChange]:
        """III-C2: put the released robots back into the ring (eq. 8)."""
        if not released:
            return []
        op = self.op
        now = op.now
        nav = op.knowledge.nav(now)
        speed = op.config.robot_speed_mps
        positions = {n: (rec.roles[n].anchor if n in rec.roles else op.here) for n in released}
        events = []
        for name in self.ring:
            st = op.states.get(name)
            if st is None:
                continue
            for e in st.plan:
                if e.kind == "meet" and e.partner in self.ring and e.time_s > now:
                    pred, succ = (name, e.partner) if ring_neighbours(self.ring, name)[1] == e.partner \
                        else (e.partner, name)
                    events.append(SpreadEvent(e.time_s, tuple(e.point), pred, succ))
        events = sorted(set(events), key=lambda e: (e.time_s, e.pred, e.succ))
        fields = {}

        def travel(a: Point, b: Point) -> float:
            key = (round(b[0], 2), round(b[1], 2))
            if key not in fields:
                fields[key] = nav.field(b)
            f = fields[key]
            return math.inf if f is None else f.distance_to(a) / speed * op.config.nav_slack

        plan = None
        if len(self.ring) >= 2 and events:
            try:
                plan = reinsertion_plan(now, 0.0, positions, events, travel, lambda a, b: [b], ring=self.ring)
            except ValueError:
                plan = None
        changes: List[RingChange] = []
        if plan is None or not plan.feasible:
            # No spread meeting can be joined in time (eq. 8 fails for all):
            # the robot explores alone, outside the ring ("-" = no neighbour),
            # and brings its data home by itself.
            # The project's fallback: the released robots come to the operator
            # and join the ring behind the next messenger, whose plan is fresh.
            # A ring of one robot is joined by the released robot that still
            # holds a meeting with it (its handover meeting, III-C1 stage I).
            keep = self._lone_meeting(rec, released)
            keeper = keep[1] if keep is not None else None
            if keep is not None:
                lone = self.ring[0]
                changes.append(RingChange(keeper, now, pred=lone, succ=lone, drop_partner="*", events=(keep[0],),
                                          task_id=rec.task_id))
                self.ring = [lone, keeper]
                if keeper in self.waiting:
                    self.waiting.remove(keeper)
            for name in released:
                if name == keeper:
                    continue
                changes.append(RingChange(name, now, pred="-", succ="-", drop_partner="*",
                                          events=(PlanEvent("return", "operator", op.here, now),),
                                          task_id=rec.task_id))
                if name not in self.waiting:
                    self.waiting.append(name)
            for c in changes:
                self._change(c)
            op.log.add(now, "reinsertion_deferred", task_id=rec.task_id,
                       reason=plan.reason if plan is not None else "no spread ring")
            return changes
        by_robot: Dict[str, List[PlanEvent]] = {}
        for ev in plan.events:
            by_robot.setdefault(ev.pred, []).append(PlanEvent("meet", ev.succ, tuple(ev.point), ev.time_s))
            by_robot.setdefault(ev.succ, []).append(PlanEvent("meet", ev.pred, tuple(ev.point), ev.time_s))
        new_ring = plan.new_ring
        for name in released:
            pred, succ = ring_neighbours(new_ring, name)
            changes.append(RingChange(name, now, pred=pred, succ=succ, drop_partner="*",
                                      events=tuple(by_robot.get(name, ())), task_id=rec.task_id))
        j_star, j_next = plan.j_star, plan.j_next
        first, last = plan.order[0], plan.order[-1]
        # Dropping j_next's meetings drops c_{j*+1}; in a ring of two the
        # trigger c_{j*} is a meeting with j_next too, and it stays the link
        # j_next -> j_star of the new ring: both keep it (see insert_waiting).
        kept = plan.trigger if plan.trigger is not None and plan.trigger.pred == j_next else None

        def keep_with(partner: str) -> Tuple[PlanEvent, ...]:
            return (PlanEvent("meet", partner, tuple(kept.point), kept.time_s),) if kept is not None else ()

        star_events = tuple(e for e in by_robot.get(j_star, ()) if e.partner == first)
        next_events = tuple(e for e in by_robot.get(j_next, ()) if e.partner == last)
        changes.append(RingChange(j_star, now, succ=first, drop_partner=j_next,
                                  events=keep_with(j_next) + star_events, task_id=rec.task_id))
        changes.append(RingChange(j_next, now, pred=last, drop_partner=j_star,
                                  events=keep_with(j_star) + next_events, task_id=rec.task_id))
        self.ring = list(new_ring)
        self.waiting = [n for n in self.waiting if n not in self.ring]
        for c in changes:
            self._change(c)
        op.log.add(now, "reinsertion", task_id=rec.task_id, j_star=j_star, j_next=j_next, order=list(plan.order))
        return changes

    def _unservable(self, rec: TaskRecord, reason: str) -> None:
        rec.status = "unservable"
        rec.reason = reason
        self.op.log.add(self.op.now, "task_unservable", task_id=rec.task_id, reason=reason)

    def active_roles(self) -> Tuple[RelayAssignment, ...]:
        out = []
        for rec in self.tasks.values():
            if rec.status in ("assigned", "active"):
                out.extend(rec.roles[n] for n in sorted(rec.roles))
        return tuple(out)

    def news(self) -> Tuple[TaskNews, ...]:
        return tuple(self.tasks[k].news(self.op.now) for k in sorted(self.tasks))
