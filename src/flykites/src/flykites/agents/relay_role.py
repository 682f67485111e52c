"""A FlyKites robot's relay-mode part: roles, chains and the ring changes
of the mode transitions (III-B2, III-C, Def. 2).

:class:`RelayRole` is a mixin of :class:`flykites.agents.robot.FlyKitesRobot`,
which sets up the state these methods use (its ``__init__``, "relay mode")
and calls them from its spread-mode protocol:

* a :class:`RelayAssignment` that reaches the robot (eq. 7's decision) is
  taken by :meth:`RelayRole._take_role`; stage I of III-C1 keeps only the
  meetings that hand the decision on;
* ring changes of stages II/III and of the relay-to-spread transition
  (III-C2) are applied by :meth:`RelayRole._apply_ring_change`;
* in relay mode :meth:`RelayRole._relay_move` drives to the anchor, holds it
  and forwards the chain's heartbeat (Def. 2); end-of-task and re-plan
  notices come down the chain (:meth:`RelayRole._release`,
  :meth:`RelayRole._replanned`);
* a task robot whose task the operator confirmed waits for its role at p_k
  (:meth:`RelayRole._await_at_task`; not in the paper, see
  docs/design-choices.md).
"""

import dataclasses
import math
from typing import List, Optional, Tuple

from .base import AT_POINT_M, CHECK_PERIOD_S, distance, keeps_links
from .interface import OPERATOR, NavStatus, Observation, Packet, Send, Stop
from .packets import ChainNotice, ChainPing, DataExchange, PlanEvent, RelayAssignment, RingChange, TaskNews

Point = Tuple[float, float]

RELAY_GIVE_UP_T_H = 16.0  # a relay without a sign of its chain for this many T_h goes home (the desk's limit)
# The task robot waits at p_k for its first up-neighbour this many T_h from its
# first role for the task (re-plans keep the start): it comes home in time to
# be heard (4 T_h for the way) before the desk presumes it lost at 16 T_h.
TASK_ROBOT_GIVE_UP_T_H = 12.0
# A chain member that saw its chain stand (its up-neighbour in link for
# CHAIN_STOOD_S on end while the heartbeat came from below) and then lost its
# up-neighbour for CHAIN_SILENT_T_H x T_h goes home: the end-of-task or re-plan
# notice sent down the chain missed it (lost packets, a flickering link) and
# the robots above have left.  Holes made by loss or flicker last a step or
# two; 2 T_h is far beyond them.  CHAIN_STOOD_S keeps a robot (or the walking
# operator) that only passes by from counting as the chain.
CHAIN_SILENT_T_H = 2.0
CHAIN_STOOD_S = 20.0
LINK_HOLE_S = 3.0         # a shorter gap in a link (flicker) does not end a run of contact
HEARTBEAT_FRESH_S = 5.0   # a heartbeat forwarded this recently means the chain below stands
# A relay given a new anchor by a re-plan notice holds its old place (where it
# is linked to the relay below) until that relay echoes the notice back, for at
# most this long: leaving at once broke the link before the notice got through,
# and the chain below kept the old anchors for good (soak, emporium 37: a 385 s
# stall).  Past the limit it leaves anyway (the relay below may be dead).
REPLAN_HOLD_S = 30.0
ROLE_MODES = ("transition", "relay", "task")   # a robot in these modes holds a role and is off the ring


class RelayRole:
    """Relay-mode methods of a FlyKites robot (a mixin; see the module docstring)."""

    def _take_role(self, ra: RelayAssignment, from_release: bool = False) -> None:
        """A relay role (eq. 7) or the task-robot role reached us (III-C1
        stage I); ``from_release``: handed on by the end-of-task notice of our
        last role (the direct transition, III-D)."""
        if ra.task_id in self.finished_tasks:
            return
        if ra.stamp_s <= self.abandoned.get(ra.task_id, -math.inf):
            return
        if self.role is not None and self.role.stamp_s >= ra.stamp_s:
            return
        if self._superseded(ra):
            return
        leaves_role = self.role is not None or self.mode in ("relay", "task")
        direct = from_release or leaves_role
        if ra.index == 0 and ra.wait_since_s >= 0.0:
            # The operator's clock: it restarts the wait when it reopens the
            # task or re-plans it for a lost relay, and keeps it through other
            # re-plans; a robot on its own clock gave up while the operator
            # still waited for it (a 600 s stall in the soak).
            self.ask_since_s = ra.wait_since_s
        elif ra.index == 0 and not (self.role is not None and self.role.index == 0 and
                                    self.role.task_id == ra.task_id):
            self.ask_since_s = ra.stamp_s   # a re-plan of our own chain keeps the wait's start
        self.role = ra
        self.role_taken_s = self.now
        self.hold_until = -math.inf      # a re-plan sets it again (_replanned)
        self.mode = "transition"
        self.heading_to = None
        self.goals = []
        self.planned_returns.pop(self.name, None)
        # Stage I: the decision travels along the ring.  Keep the next meeting
        # with our successor (there we hand it on) and with a predecessor that
        # is in the same chain (it keeps its meeting with us for the same
        # reason); every other event is dropped.  That predecessor's meeting
        # is kept however far ahead it is: chain robots need not follow the
        # messenger on the ring, so it may hear the decision only from us
        # (dropping it beyond T_h deadlocked 3 of 150 cave_fingers soak runs).
        keep = []
        for partner in (self.succ, self.pred):
            if partner in ("", "-") or (partner == self.pred and partner not in ra.chain):
                continue
            meets = [e for e in self.plan if e.kind == "meet" and e.partner == partner]
            if meets:
                keep.append(min(meets, key=lambda e: e.time_s))
        # A role handed on by the end-of-task notice (direct) comes after
        # _release has applied the notice's ring change: its handovers with
        # those new neighbours are kept as stage I keeps them.
        self.plan = [] if leaves_role else keep
        if self.handshake is not None and self.handshake.partner not in [e.partner for e in self.plan]:
            self.handshake = None
        self.log.add(self.now, "relay_role", task_id=ra.task_id, index=ra.index, direct=direct)

    def _superseded(self, ra: RelayAssignment) -> bool:
        """We know a newer chain of ``ra``'s task that leaves us out: the
        operator planned the task again with other robots (after a walk back,
        or without a member presumed lost), so ``ra`` is stale.  Not in the
        paper; without it stale roles went on spreading with the fleet's data
        and their robots held anchors of a chain that no longer existed,
        until RELAY_GIVE_UP_T_H (soak, emporium seed 21: the next task's own
        robot held one for 960 s)."""
        return any(o.task_id == ra.task_id and o.stamp_s > ra.stamp_s and o.chain and self.name not in o.chain
                   for o in self.relays.values())

    def _drop_superseded_role(self) -> None:
        """Leave a role :meth:`_superseded` by a newer chain and bring our
        data home, where the operator puts us back into the ring (as after
        :meth:`_give_up_role`, but at once).  A later role for the task is
        still taken."""
        role = self._leave_role_for_home()
        self.log.add(self.now, "role_superseded", task_id=role.task_id, index=role.index)

    def _leave_role_for_home(self) -> RelayAssignment:
        """Leave our role (returned) and bring our data home; a later role
        for the same task is still taken."""
        role = self.role
        self.abandoned[role.task_id] = role.stamp_s
        self.role = None
        self.mode = "spread"
        self.pred = self.succ = ""
        self.plan = [PlanEvent("return", OPERATOR, self._operator_point(), self.now)]
        return role

    def _knows_decision(self, partner: str) -> bool:
        """Evidence (its state, spread in the fleet's data) that ``partner``
        already has our relay decision: a chain member in relay mode, or a
        neighbour that has re-linked the ring without us."""
        ra = self.role
        st = self.states.get(partner)
        if ra is None or st is None or st.stamp_s < ra.stamp_s:
            return False
        if partner in ra.chain:
            return st.mode in ROLE_MODES
        return self.name not in (st.pred, st.succ)

    def _drop_needless_handovers(self) -> None:
        """Stage I of III-C1 keeps a meeting only to hand the decision on;
        once the partner is known to have it, go straight to the anchor
        (called only while we hold a role)."""
        hs_partner = self.handshake.partner if self.handshake is not None else None
        keep = [e for e in self.plan
                if e.kind != "meet" or e.partner == hs_partner or not self._knows_decision(e.partner)]
        if len(keep) < len(self.plan):
            for e in self.plan:
                if e not in keep:
                    self.log.add(self.now, "handover_skipped", partner=e.partner, task_id=self.role.task_id)
            self.plan = keep
            self.heading_to = None

    def _apply_ring_change(self, rc: RingChange) -> None:
        """The operator changed our ring neighbours (III-C1 stage II/III, III-C2)."""
        if rc.stamp_s <= self.applied_change_s:
            return
        if self.role is not None and rc.task_id == self.role.task_id and rc.drop_partner == "*":
            return   # our own re-insertion: applied when we are released
        self.applied_change_s = rc.stamp_s
        if rc.pred:
            self.pred = "" if rc.pred == "-" else rc.pred
        if rc.succ:
            self.succ = "" if rc.succ == "-" else rc.succ
        if rc.drop_partner == "*":
            self.plan = [e for e in self.plan if e.kind == "return"]
        elif rc.drop_partner:
            self.plan = [e for e in self.plan if not (e.kind == "meet" and e.partner == rc.drop_partner)]
        for ev in rc.events:
            if ev.kind == "meet" and self._event_with(ev.partner) is None:
                self.plan.append(ev)
            elif ev.kind == "return" and not any(e.kind == "return" for e in self.plan):
                self.plan.append(ev)
        hs = self.handshake
        if hs is not None and hs.agreement is None and (rc.drop_partner in ("*", hs.partner)):
            self.handshake = None
        self.heading_to = None
        self.log.add(self.now, "ring_change", pred=self.pred, succ=self.succ, task_id=rc.task_id)

    def _release(self, notice: Optional[ChainNotice]) -> None:
        """The task is over: rejoin the ring, or go straight to the next task."""
        role = self.role
        if role is None:
            return
        self.finished_tasks[role.task_id] = self.now
        self.role = None
        self.mode = "spread"
        self.rejoin_task = role.task_id
        self.linger_until = self.now + 1.5
        if notice is not None:
            self._pass_down(notice, role)
        self.log.add(self.now, "task_released", task_id=role.task_id)
        change = None
        if notice is not None:
            change = next((c for c in notice.ring_changes if c.robot == self.name), None)
            for c in notice.ring_changes:
                mine = self.ring_changes.get(c.robot)
                if mine is None or c.stamp_s > mine.stamp_s:
                    self.ring_changes[c.robot] = c
        if change is None:
            change = self.ring_changes.get(self.name)
            if change is not None and change.task_id != role.task_id:
                change = None
        if change is not None:
            self.applied_change_s = -math.inf
            self._apply_ring_change(change)
        else:
            # Nobody to rejoin: bring our data home; the operator puts us back.
            self.pred = self.succ = ""
            self.plan = [PlanEvent("return", OPERATOR, self._operator_point(), self.now)]
        if notice is not None:
            for ra in notice.relays:
                if ra.robot == self.name:
                    self._take_role(ra, from_release=True)

    def _notice_from_data(self, news: TaskNews, data: DataExchange, role: RelayAssignment) -> ChainNotice:
        """The end of ``role``'s task learned from data (the notice down the
        chain was lost): the same notice, rebuilt from the ring changes of
        that task and the newest roles of the chain's robots, so that we pass
        it on to the robots below us, which wait for it."""
        chain = role.chain
        changes = tuple(c for name, c in sorted(self.ring_changes.items())
                        if name in chain and c.task_id == news.task_id)
        roles = tuple(ra for ra in data.relays if ra.robot in chain and ra.task_id != news.task_id)
        return ChainNotice(news.task_id, news.status, news.stamp_s, changes, roles)

    def _replanned(self, notice: ChainNotice) -> None:
        """The operator re-planned our chain (shorter links): take the new
        anchor and pass the notice on toward the task robot."""
        for ra in notice.relays:
            self._note_relay(ra)
        mine = next((ra for ra in notice.relays if ra.robot == self.name), None)
        if mine is None or mine.stamp_s <= self.role.stamp_s:
            return
        self._take_role(mine)
        self._pass_down(notice, mine)
        if mine.index >= 1:              # _pass_down sends to the relay below: hold until it echoes
            self.hold_until = self.forward_until = self.now + REPLAN_HOLD_S

    def _echo_replan(self, src: str, notice: ChainNotice, actions: List) -> None:
        """Tell the relay above (``src``) that its re-plan ``notice`` reached us:
        it holds its old place until then (REPLAN_HOLD_S)."""
        role = self.role
        if role is None or src == OPERATOR or src != self._up_neighbour(role):
            return
        if any(ra.robot == self.name and ra.stamp_s == role.stamp_s for ra in notice.relays):
            actions.append(Send(Packet(self.name, src, notice)))

    def _replan_echoed(self) -> None:
        """The relay below holds the re-plan: go to our new anchor."""
        self.hold_until = -math.inf
        self.forward_until = min(self.forward_until, self.now)    # this step's copy is the last

    def _note_relay(self, ra: RelayAssignment) -> None:
        """Keep the newest relay assignment we know of for (task, robot)."""
        key = (ra.task_id, ra.robot)
        if key not in self.relays or ra.stamp_s > self.relays[key].stamp_s:
            self.relays[key] = ra

    def _pass_down(self, notice: ChainNotice, role: RelayAssignment) -> None:
        """Forward ``notice`` to our neighbour toward the task robot for 3 s (relays only)."""
        if role.index >= 1:
            self.forward_notice = notice
            self.forward_to = role.chain[role.index - 1]
            self.forward_until = self.now + 3.0

    def _nearest_reachable(self, target: Point, within_m: Optional[float] = 2.0) -> Optional[Point]:
        return self.driver.nearest_reachable(self.here, target, self.now, within_m)

    def _chain_neighbour_places(self, role: RelayAssignment) -> List[Point]:
        """Where our chain neighbours stand, as far as we know [m]: the member
        below at its anchor, the member above at its anchor (the operator
        at its place when we are the top).  The task robot's place is p_k
        even before we hold its role; other roles we do not hold are left out."""
        places = []
        for k in (role.index - 1, role.index + 1):
            if k == len(role.chain):
                places.append(self._operator_point())
            elif 0 <= k < len(role.chain):
                ra = self.relays.get((role.task_id, role.chain[k]))
                if ra is not None:
                    places.append(tuple(ra.anchor))
                elif k == 0 and role.task_id in self.tasks:
                    places.append(tuple(self.tasks[role.task_id].point))
        return places

    def _nearest_linked_place(self, role: RelayAssignment, anchor: Point) -> Tuple[Optional[Point], bool]:
        """The reachable place within 2 m of an ``anchor`` we cannot reach
        that keeps both links to the chain neighbours' places (the nearest
        such, see :func:`keeps_links`), else the nearest reachable one; None
        if none.  Also whether the place is known to keep those links (False
        when we know no neighbour's place).  The nearest alone may lie behind
        a corner from a neighbour (the operator's place did: soak run
        cave_fingers 10).  Not in the paper."""
        places = self._chain_neighbour_places(role)
        if not places:
            return self._nearest_reachable(anchor), False
        linked = self.knowledge.link_test()
        keeps = lambda p: keeps_links(p, anchor, places, linked)   # noqa: E731
        place = self.driver.nearest_reachable(self.here, anchor, self.now, prefer=keeps)
        return place, place is not None and keeps(place)

    def _planned_anchor_back(self, role: RelayAssignment) -> bool:
        """Take the planned anchor back once our map shows a way to it, if
        the place we hold instead breaks a link of the chain, or we could not
        tell (we knew no neighbour's place yet); checked every CHECK_PERIOD_S.
        The anchor may have been out of reach only on the map we had when the
        role came (we were far away); held for good, the place kept the chain
        from ever standing (soak, cave 36 with a speed spread: the first relay
        6.4 m from p_k for 480 s).  Not in the paper."""
        hold = self.unlinked_hold
        if hold is None:
            return False
        task_id, stamp_s, planned = hold
        if (task_id, stamp_s) != (role.task_id, role.stamp_s) or distance(role.anchor, planned) < 1e-6:
            self.unlinked_hold = None   # a new role or a re-plan came meanwhile
            return False
        if self.now - self.unlinked_retry_s < CHECK_PERIOD_S:
            return False
        self.unlinked_retry_s = self.now
        field = self.knowledge.nav(self.now).field(self.here)
        if field is None or not math.isfinite(field.distance_to(planned)):
            return False
        self.role = dataclasses.replace(role, anchor=planned)
        self.unlinked_hold = None
        self.heading_to = None
        self.log.add(self.now, "anchor_restored", task_id=role.task_id, anchor=planned, held=role.anchor)
        return True

    def _waited_out(self, since_s: float) -> bool:
        """More than RELAY_GIVE_UP_T_H x T_h have passed since ``since_s``."""
        return self.now - since_s > RELAY_GIVE_UP_T_H * self.config.return_latency_s

    def _give_up_role(self) -> None:
        """A relay whose chain never came up (or whose end of task never
        reached it), or a chain member that could not get to its place, for
        RELAY_GIVE_UP_T_H x T_h goes home with its data; the
        operator re-inserts it (not in the paper: a chain member may die, or
        the decision may not reach the others).  A later role for the same
        task is still taken."""
        role = self._leave_role_for_home()
        self.gave_up_s[role.task_id] = self.now
        self.log.add(self.now, "relay_gave_up", task_id=role.task_id, index=role.index)

    def _track_chain(self, role: RelayAssignment, obs: Observation) -> bool:
        """Note what this step shows of our chain at the anchor; True when it
        fell silent: it stood (up-neighbour in link for CHAIN_STOOD_S on end,
        heartbeat from below fresh; the task robot only needs the first) and
        our up-neighbour has now been out of link for CHAIN_SILENT_T_H x T_h
        (not in the paper: notices down the chain can be lost)."""
        fresh = self.now - self.ping_heard_s <= HEARTBEAT_FRESH_S
        if self._up_neighbour(role) in obs.neighbours:
            if self.now - self.up_seen_s > LINK_HOLE_S:
                self.up_since_s = self.now
            self.up_seen_s = self.now
            if role.index == 0 or fresh:
                # The task robot is linked; a relay needs a sign on both sides:
                # the heartbeat from below alone would keep a relay whose
                # up-side never came forever.
                self.chain_heard_s = self.now
            if self.now - self.up_since_s >= CHAIN_STOOD_S and (role.index == 0 or fresh):
                self.up_linked_s = self.now
            return False
        return math.isfinite(self.up_linked_s) and \
            self.now - self.up_linked_s > CHAIN_SILENT_T_H * self.config.return_latency_s

    def _up_neighbour(self, role: RelayAssignment) -> str:
        return role.chain[role.index + 1] if role.index + 1 < len(role.chain) else OPERATOR

    def _carries_heartbeat(self, task_id: int) -> bool:
        """We are a relay holding our place in ``task_id``'s chain."""
        role = self.role
        return role is not None and role.task_id == task_id and role.index >= 1 and self.mode == "relay"

    def _forward_ping(self, src: str, ping: ChainPing, actions: List) -> None:
        """Pass a heartbeat from the member below on up at once, if it is newer
        than the one we hold, with the run of the link it came over folded
        into its ``linked_since_s`` (none when our view of links lacks the
        sender: over ROS the neighbours topic may lag the packets)."""
        if not self._carries_heartbeat(ping.task_id):
            return
        role, held = self.role, self.ping_held
        if src == role.chain[role.index - 1] and \
                (held is None or held.task_id != ping.task_id or ping.origin_s > held.origin_s):
            since = max(ping.linked_since_s, self.link_since.get(src, -math.inf))
            ping = dataclasses.replace(ping, linked_since_s=since)
            actions.append(Send(Packet(self.name, self._up_neighbour(role), ping)))
            self.ping_held = ping
            self.ping_heard_s = self.ping_sent_s = self.now

    def _repeat_ping(self, actions: List) -> None:
        """In a step that brought no new heartbeat from below, send the newest
        we hold up again (not in the paper).  Without it a ping crossed the
        chain only if every link carried it in its own step, so under
        message loss a five-link chain lost 39 % of them and the operator
        restarted T_k on a standing chain (speed-spread soak, cave_fingers 9).
        A repeat brings the operator nothing new, so a real break still
        stops the heartbeat there (TaskDesk.on_ping)."""
        held = self.ping_held
        if held is None or not self._carries_heartbeat(held.task_id) or self.ping_sent_s >= self.now:
            return
        actions.append(Send(Packet(self.name, self._up_neighbour(self.role), held)))
        self.ping_sent_s = self.now

    def _relay_move(self, obs: Observation, actions: List) -> None:
        """Transition to the anchor, then hold it; the task robot pings."""
        role = self.role
        target = role.anchor
        if self.mode == "transition" and self._waited_out(self.role_taken_s):
            self._give_up_role()       # it never got to its place (blocked on our map)
            return
        if self.now < self.hold_until:
            if self.driver.goal is not None:     # stay linked to the relay below (REPLAN_HOLD_S)
                actions.append(Stop())
                self.driver.goal = None
            return
        if self._planned_anchor_back(role):
            role = self.role
            target = role.anchor
        if distance(self.here, target) > 0.2:
            goal = self.driver.goal
            if self.anchor_way is not None and goal is not None and distance(goal, self.anchor_way) < 1e-6 and \
                    obs.nav == NavStatus.ACTIVE and self.now < self.next_check_s:
                return      # on the way to the anchor through our known map; try it again later
            if not self._head_for(target, obs, actions):
                # The anchor was planned on the operator's map; on ours it may
                # lie behind a gap we cannot pass: hold the nearest place we
                # can reach instead of trying forever.
                alt, linked = self._nearest_linked_place(role, target)
                if alt is not None:
                    self.role = dataclasses.replace(role, anchor=alt)
                    self.log.add(self.now, "anchor_moved", task_id=role.task_id, planned=target, held=alt)
                    if not linked:
                        self.unlinked_hold = (role.task_id, role.stamp_s, target)   # see _planned_anchor_back
                    self._go(alt, actions)
                else:
                    # Or it lies in a part we have not mapped (we held our
                    # last task's place while the others mapped it): drive to
                    # the reachable place nearest to it, which maps the way
                    # on (a relay stood 930 s where its last task ended and
                    # the chain was given up: cave_fingers soak, seed 16).
                    way = self._nearest_reachable(target, within_m=None)
                    self.next_check_s = self.now + CHECK_PERIOD_S
                    if way is not None and distance(way, self.here) > AT_POINT_M and self._head_for(way, obs, actions):
                        self.anchor_way = way
            return
        if self.mode == "transition":
            self.mode = "task" if role.index == 0 else "relay"
            # The task robot's wait runs from its first role (the desk's clock), a relay's from its arrival.
            self.chain_heard_s = self.ask_since_s if role.index == 0 else self.now
            self.up_linked_s = self.up_seen_s = -math.inf
            self.log.add(self.now, "at_anchor", task_id=role.task_id, index=role.index)
        if role.index >= 1 and self._waited_out(self.chain_heard_s):
            self._give_up_role()
            return
        if self._track_chain(role, obs):
            self.log.add(self.now, "chain_silent", task_id=role.task_id, index=role.index)
            self._give_up_role()
            return
        if role.index == 0:
            up = self._up_neighbour(role)
            if up not in obs.neighbours and \
                    self.now - self.chain_heard_s > TASK_ROBOT_GIVE_UP_T_H * self.config.return_latency_s:
                # Nobody came to link us for that long: the decision did not
                # reach the others, a relay could not hold a linked place, or
                # one died; go home and ask again.
                self._give_up_role()
                return
            actions.append(Send(Packet(self.name, up, ChainPing(role.task_id, self.now))))

    def _own_confirmed_task(self) -> Optional[TaskNews]:
        """Our own task, confirmed by the operator (its news reached us), whose
        role has not reached us yet; None if there is none (or we gave a role
        for it up: then the operator hands us the next one at home).  Of
        several, the one whose chain is decided, else the operator's first."""
        if self.role is not None:
            return None
        mine = [n for n in self.tasks.values() if n.robot == self.name and n.status in ("confirmed", "assigned")
                and n.task_id not in self.finished_tasks and not self._role_still_given_up(n)
                and not self._waited_out_at(n.task_id)]
        # The one the operator serves first: a decided chain, else its order (priority, then age).
        return min(mine, key=lambda n: (n.status != "assigned", -n.priority, n.received_s, n.task_id)) \
            if mine else None

    def _waited_out_at(self, task_id: int) -> bool:
        """We stopped waiting at this task's place (or could not reach it)
        and have not given up a role for it since: a role taken and given up
        later makes the operator's re-plan count again (_role_still_given_up)."""
        done = self.await_done.get(task_id)
        return done is not None and self.gave_up_s.get(task_id, -math.inf) <= done

    def _role_still_given_up(self, news: TaskNews) -> bool:
        """We gave up a role for this task of ours and the operator has not
        planned it again since.  News newer than the give-up that says
        "confirmed" (no chain decided) is the operator's re-plan: we then
        wait at p_k for the new chain as for any confirmed task of ours (not
        in the paper).  Ignoring it for good sent the task robot to wait at
        its other task's place while the operator sent the new chain to the
        first one: neither came up for 900 s (cave_fingers soak, seed 48)."""
        given_up_s = self.gave_up_s.get(news.task_id)
        if given_up_s is None:
            return False
        return not (news.status == "confirmed" and news.stamp_s > given_up_s)

    def _await_at_task(self, obs: Observation, actions: List) -> bool:
        """With no event left and our task confirmed, wait for its role at p_k
        (not in the paper): the chain forms there and its relays bring the
        decision within link, while our ring neighbours may have left for
        the very chain (the decision then has no ring path to us).  Gives up
        after TASK_ROBOT_GIVE_UP_T_H x T_h at p_k and goes home.  True while
        it drives there or waits."""
        task = self._own_confirmed_task()
        if task is None:
            self.awaiting = None
            return False
        since = self.awaiting[1] if self.awaiting is not None and self.awaiting[0] == task.task_id else None
        if since is None:
            self.log.add(self.now, "await_role", task_id=task.task_id)
        if since is None or not math.isfinite(since):
            if distance(self.here, task.point) <= AT_POINT_M:
                since = self.now
            else:
                if not self._head_for(task.point, obs, actions):
                    self.await_done[task.task_id] = self.now     # p_k out of reach on our map: go home
                    self.awaiting = None
                    return False
                self.awaiting = (task.task_id, math.inf)
                return True
        if distance(self.here, task.point) > AT_POINT_M and not self._head_for(task.point, obs, actions):
            # We left p_k for a meeting (a ring change gave us one) and have
            # no event left: back to p_k, the wait's clock running on (the
            # robot used to wait wherever it stood, and the chain that formed
            # at p_k without it took it for lost: cave, seed 2, task 4, with
            # spare_visits on); p_k out of reach: go home.
            self.await_done[task.task_id] = self.now
            self.awaiting = None
            return False
        if self.now - since > TASK_ROBOT_GIVE_UP_T_H * self.config.return_latency_s:
            # Home, where the operator hands over any role it decided for us meanwhile.
            self.await_done[task.task_id] = self.now
            self.awaiting = None
            self.log.add(self.now, "await_gave_up", task_id=task.task_id)
            return False
        self.awaiting = (task.task_id, since)
        return True
