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

Two parts live in their own modules and are mixed into :class:`TaskDesk`:
the ring changes of the transitions (:mod:`.ring_transitions`) and the
watch for lost robots (:mod:`.lost_robots`).  The task record is in
:mod:`.task_record`.
"""

import math
import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from ..relay.assignment import InfeasibleAssignment, bottleneck_assignment, relay_robots_after
from ..relay.topology import RelayTopology, operator_advance, relay_topology, topology_with_operator_at
from ..relay.transitions import ring_neighbours
from .base import LINK_MARGIN
from .lost_robots import LostRobotWatch
from .packets import CLOSED_STATUSES, ChainNotice, PlanEvent, RelayAssignment, RingChange, TaskNews
from .ring_transitions import RingTransitions
from .task_record import NOTICE_S, Point, TaskRecord

PING_TIMEOUT_S = 1.6      # a gap in the chain's heartbeat longer than this is a break
REPLAN_CHECK_S = 10.0     # how often tick() looks for chains to re-plan (lost members)
TIGHT_LINK_MARGIN = 0.7   # ... and within 70 % once the chain has dropped pings (flaky links)
# sep takes exploration as over when the operator's map did not grow for this
# many T_h while this share of the fleet brought its data (see _exploration_over).
SEP_QUIET_T_H = 5.0
SEP_QUIET_SHARE = 0.5



def _valid_duration(duration_s: Optional[float], none_ok: bool = False) -> bool:
    """A task duration T_k the operator may give: a finite number of seconds > 0."""
    if duration_s is None:
        return none_ok
    try:
        value = float(duration_s)
    except (TypeError, ValueError):
        return False
    return math.isfinite(value) and value > 0.0

@dataclass(frozen=True)
class DeskOptions:
    """Switches that turn FlyKites into the paper's baselines (V-C)."""

    direct_transition: bool = True       # False: the no-dt baseline
    operator_moves: bool = True          # False: op-sta (operator never moves)
    chains: bool = True                  # False: op-dm (the operator walks to the robot)
    serve_after_exploration: bool = False  # True: sep


class TaskDesk(LostRobotWatch, RingTransitions):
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
        self.next_replan_check_s = 0.0   # when tick() next looks for broken chains to re-plan

    # -- the human's actions (the scripted operator and the rviz GUI call these) ---------
    def confirm_task(self, task_id: int, duration_s: Optional[float] = None) -> bool:
        """Confirm a received task; ``duration_s`` (T_k, finite and > 0)
        replaces the scripted one.  False if the task is not awaiting
        confirmation or the duration is not a positive finite number."""
        rec = self.tasks.get(task_id)
        if rec is None or rec.status != "received" or not _valid_duration(duration_s, none_ok=True):
            return False
        if duration_s is not None:
            rec.duration_s = float(duration_s)
        rec.status = "confirmed"
        rec.confirmed_s = self.op.now
        self.op.log.add(self.op.now, "task_confirmed", task_id=task_id, duration_s=rec.duration_s)
        return True

    def set_task_duration(self, task_id: int, duration_s: float) -> bool:
        rec = self.tasks.get(task_id)
        if rec is None or rec.status in CLOSED_STATUSES or not _valid_duration(duration_s):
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

    def on_ping(self, task_id: int, origin_s: Optional[float] = None,
                linked_since_s: float = -math.inf) -> None:
        """A heartbeat of task ``task_id`` that left the task robot at ``origin_s``
        over links that have all stood since ``linked_since_s`` [s].

        The task robot pings every step and each relay forwards a new ping
        at once, so every step every link carries one ping: a hole in the
        origin times is a step in which some link of the chain was down.
        Until the chain has been re-planned with short links such a hole
        restarts T_k (the chain broke, Def. 2) and asks for that re-plan;
        afterwards lost packets are tolerated while new pings keep coming
        (no new one for PING_TIMEOUT_S is a break, :meth:`tick`), as on any
        radio.  A relay repeats the newest ping it holds in a step that
        brought none (RelayRole._repeat_ping); such a repeat is no news.
        A hole that only a flickering link made is not tolerated: each
        member the ping reaches, and we for the top link, say since when the
        link it came over stood (``ChainPing.linked_since_s``), and T_k
        counts from the latest such start (a soak run counted T_k through a
        one-step flicker, declared the task done 14.5 s before the true chain
        had stood for T_k, and the task was never served)."""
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
                rec.last_origin = origin_s
            return
        hole = origin_s is not None and origin_s - rec.last_origin > 1.5 * self.op.config.dt_s
        if rec.ping_since is None:
            rec.ping_since = now
            rec.status = "active"
            rec.op_from = None        # the chain reached the operator: its place is known
            self.op.log.add(now, "task_chain_up", task_id=task_id)
        elif hole and rec.link_margin > TIGHT_LINK_MARGIN:
            rec.ping_gaps += 1
            rec.ping_since = now
            self._ask_tighten(rec)
        elif linked_since_s > rec.ping_since:
            # A link of the chain was down after T_k started (Def. 2: a break).
            rec.ping_since = linked_since_s
            rec.ping_gaps += 1
            self.op.log.add(now, "task_chain_break", task_id=task_id, linked_since_s=linked_since_s)
            self._ask_tighten(rec)
        elif hole:
            rec.ping_gaps += 1
        rec.last_ping = now
        if origin_s is not None:
            rec.last_origin = origin_s      # newer than the last (the early return above)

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
        if now >= self.next_replan_check_s:
            # Every REPLAN_CHECK_S of the mission clock, whatever the step
            # (the ROS timers do not land on multiples of it).
            self.next_replan_check_s = (math.floor(now / REPLAN_CHECK_S) + 1) * REPLAN_CHECK_S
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

    def _free_chain(self, rec: TaskRecord) -> List[str]:
        """Free the robots still busy with ``rec``'s chain; returns them in chain order."""
        freed = [n for n in rec.chain if self.busy.get(n) == rec.task_id]
        for name in freed:
            self.busy.pop(name, None)
        return freed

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
        if waiting and self._ring_over():
            # Not in the paper: a new ring here would have nothing to
            # explore; its robots met at once, came back and were restarted
            # every few seconds (emporium seed 8: 92 ring changes in 385 s).
            # They stay waiting here, as candidates for relay roles.
            return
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
        if waiting == [messenger] and not self.busy and self._others_lost(messenger):
            # Not in the paper: every other robot is lost (given up, or not
            # heard of for 4 T_h while none serves a task).  The survivor
            # explores alone and comes home every T_h, as a fleet of one
            # does (a ring of one: it is its own neighbour); it waited here
            # for a partner for good (seven of eight dead: 20 % of the cave).
            self._change(RingChange(messenger, now, pred=messenger, succ=messenger, drop_partner="*"))
            self.ring = [messenger]
            self.waiting = [n for n in self.waiting if n != messenger]
            self.op.log.add(now, "ring_of_one", robot=messenger)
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

    def _others_lost(self, name: str) -> bool:
        """Whether every robot but ``name`` is lost to the operator: given up,
        or holding no role and not heard of for 4 T_h (the lost limit of a
        robot without a role; a chain's members are often unheard of longer)."""
        silent_s = 4.0 * self.op.config.return_latency_s
        return all(n in self.dropped or (n not in self.busy and self.op.now - self._last_heard(n) > silent_s)
                   for n in self.op.setup.robots if n != name)

    def _messenger_tells_ring(self, messenger: Optional[str], unfree: Set[str]) -> bool:
        """Whether ``messenger`` can carry a walk of the operator to the
        fleet: it is on the ring, or no ring robot is free to come, or it
        waits here while the ring, of fewer than two robots, has nothing
        left to explore (no new ring starts then, :meth:`insert_waiting`;
        a lone ring robot coming home finds a walked operator by its
        search, as when the waiting robots used to restart the ring
        without it: soak, cave 55, a flaky chain re-planned 214 s later)."""
        if messenger in self.ring or not any(r not in unfree for r in self.ring):
            return True
        return messenger in self.waiting and self._ring_over()

    def _ring_over(self) -> bool:
        """The ring has fewer than two robots and the operator's map no
        reachable frontier: no ring starts at the operator any more (not in
        the paper; :meth:`insert_waiting`, :meth:`_messenger_tells_ring`)."""
        return len(self.ring) < 2 and self._explored()

    def _walk_if_sooner(self, rec: TaskRecord, messenger: str, roles: Dict[str, RelayAssignment],
                        candidates: Sequence[str], topo: RelayTopology, op_target: Optional[Point],
                        standing: bool, unfree: Set[str]) -> Optional[Tuple[Point, RelayTopology]]:
        """Not in the paper, off by default (config ``walk_when_sooner``): the
        operator walks to the task robot itself, as op-dm does, when it would
        link it sooner than the planned chain stands (or at most
        ``walk_margin_s`` later); no relay leaves exploration.  The extreme case of III-B3 (I), a walk along the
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
        # walk_margin_s: a walk keeps every relay exploring, which is worth
        # some time (seeds 0-19, 60 s: BENCHMARKS, "Options that are off by default").
        if not math.isfinite(walk_s) or op.now + walk_s >= chain_s + op.config.walk_margin_s:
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
