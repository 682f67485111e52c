"""The ring changes of the relay transitions (III-C): the repair when robots
leave the ring for a chain (III-C1), and at the end of a task the direct
transition to the next one (III-D) or the re-insertion of the released
robots into the ring (III-C2, eq. 8).

:class:`RingTransitions` is a part of :class:`.task_desk.TaskDesk` and works
on its records (``ring``, ``ring_changes``, ``waiting``, ``tasks``).
The project's reading of III-C2: all relay robots wait at the place p_{j*+1}
of the meeting they join (the paper lets them wait on j*'s path, but j*
explores between meetings, so only the meeting place is sure to be visited).
"""

import dataclasses
import math
from typing import Dict, List, Optional, Tuple

from ..relay.topology import operator_advance, topology_with_operator_at
from ..relay.transitions import SpreadEvent, reinsertion_plan, repair_ring, ring_neighbours
from .packets import ChainNotice, PlanEvent, RelayAssignment, RingChange
from .robot import RETRY_GAP_S
from .task_record import NOTICE_S, Point, TaskRecord

RING_CHANGE_STAMP_STEP_S = 1e-3   # a second ring change for a robot in one step is stamped this much later


class RingTransitions:
    """Ring repair, direct transition and re-insertion of the task desk (a
    mixin of :class:`.task_desk.TaskDesk`)."""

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

