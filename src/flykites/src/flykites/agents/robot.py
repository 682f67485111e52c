"""The FlyKites robot agent: spread mode (III-A) as a protocol state machine.

Each robot keeps its own map M_i, a ring predecessor and successor, and a
plan of confirmed events (eq. 1): meetings c_ij with its two ring
neighbours and, when it is the messenger, a return to the operator.

Between events it explores frontiers it can reach and still be on time.  At
a meeting both robots send their data D_i (map, states and plans, return
times t^i_h, task news, the operator's position), merge, and the
predecessor solves eq. 5 (with the return rule of eq. 6) and sends the
agreement; then they part (IV).  Robots that meet by chance exchange data
but plan nothing (Remark 1).  A partner who does not come within
``meeting_wait_s`` is counted as missed and the robot goes on; both sides
then apply the same rule and retry at the same place later.

The relay-mode roles (III-B/C) are layered on top by
:mod:`flykites.agents.relay_role`.
"""

import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Set, Tuple

import numpy as np

from ..config import Config
from ..nav import GraphPool
from ..spread.coordination import EXCHANGE_S, next_meeting
from .base import AT_POINT_M, CHECK_PERIOD_S, Driver, EventLog, MapKnowledge, ScannedGoals, distance, link_runs
from .interface import (OPERATOR, MissionSetup, NavStatus, Observation, Packet, Send, Stop)
from .packets import (CLOSED_STATUSES, ChainNotice, ChainPing, DataExchange, MeetingAgreement, OperatorState,
                      PlanEvent, RelayAssignment, RingChange, RobotState, TaskNews, as_pairs)
from .operator_search import OperatorSearch
from .relay_role import ROLE_MODES, RelayRole

Point = Tuple[float, float]

EARLY_S = 120.0           # a planned meeting may start this early if the partner is already in range
HANDSHAKE_TIMEOUT_S = 15.0
# A partner in link without a hole that sent nothing for this long is not busy
# (with its other neighbour, or as a messenger waiting at the operator for a
# relay decision: silent to us for 50 s on cave seed 13) but gone: its node died
# while its body, and so its place on the radio, stayed (ROS).  A handshake
# with it that times out counts as a missed meeting, so it is given up after
# GIVE_UP_MISSES.
SILENT_PARTNER_S = 120.0
SPARE_VISIT_S = 30.0     # a robot with time to spare before a meeting visits the operator at most this often
VISIT_GAP_S = 5.0        # contacts with the operator this close together are one visit (one "return" logged)
SPONTANEOUS_COOLDOWN_S = 30.0
RETRY_GAP_S = 60.0        # a missed meeting is retried at the same place this much later
DECISION_WAIT_S = 5.0     # how long past the operator's interaction time a messenger waits for it
SPARE_S = 10.0            # time to spare at a meeting point that is worth a frontier detour
GIVE_UP_MISSES = 3        # consecutive misses after which a ring partner counts as lost
SCHEDULED_RETURN = -2     # PlanEvent.task_id of a lone robot's periodic return (leave in time, not at once)


@dataclass
class Handshake:
    """A planned exchange in progress with ``partner`` (a meeting or a return)."""

    event: PlanEvent
    partner: str
    planner: bool
    started_s: float
    got_data: bool = False
    agreement: Optional[MeetingAgreement] = None
    acked: bool = False
    last_sent_s: float = -math.inf
    settled: bool = False      # planner role checked against the partner's ring view


def newer_task(a: Optional[TaskNews], b: TaskNews) -> TaskNews:
    return b if a is None or b.stamp_s > a.stamp_s else a


class FlyKitesRobot(RelayRole, OperatorSearch):
    """One robot of the FlyKites fleet (the same object runs in the embedded
    engine and inside the ``flykites_robot`` ROS node)."""

    def __init__(self, name: str, setup: MissionSetup, config: Config,
                 graphs: Optional[GraphPool] = None) -> None:
        self.name = name
        self.setup = setup
        self.config = config
        self.knowledge = MapKnowledge(setup, config, min_rebuild_s=1.0, graphs=graphs)
        self.driver = Driver(self.knowledge, config.robot_speed_mps)
        self.log = EventLog(name)
        ring = list(setup.robots)
        k = ring.index(name)
        self.pred = ring[k - 1] if len(ring) > 1 else ""
        self.succ = ring[(k + 1) % len(ring)] if len(ring) > 1 else ""
        # Initially all robots stand together at the start (III-A2): the
        # first meetings happen there at t = 0.  Robot 1's meeting with robot
        # N comes last, when N has its other plan, so the ring plans in a chain.
        self.plan: List[PlanEvent] = []
        if self.succ:
            self.plan.append(PlanEvent("meet", self.succ, setup.start, 0.0))
        if self.pred and self.pred != self.succ:
            self.plan.append(PlanEvent("meet", self.pred, setup.start, 0.0))
        self.goals: List[Point] = []
        self.avoid: List[Point] = []
        self.returns: Dict[str, float] = {r: 0.0 for r in ring}
        self.planned_returns: Dict[str, float] = {}
        self.states: Dict[str, RobotState] = {}
        self.tasks: Dict[int, TaskNews] = {}
        self.relays: Dict[Tuple[int, str], RelayAssignment] = {}
        self.operator = OperatorState(setup.start, setup.start, 0.0)
        self.operator_heard = self.operator      # the newest real news of the operator (not a search guess)
        self.mode = "spread"
        self.handshake: Optional[Handshake] = None
        self.last_contact: Dict[str, float] = {}
        self.at_operator_s = -math.inf      # last step in contact with the operator
        self.last_sent: Dict[str, float] = {}       # when we last sent our data to each agent
        self.map_sent: Dict[str, Tuple[int, float]] = {}   # receiver -> (map version, stamp) of the last packet carrying our map
        self.heard: Dict[str, float] = {}          # newest data stamp received from each agent
        self.partner_heard: Dict[str, float] = {}  # newest of our stamps each agent says it holds
        self.last_heard: Dict[str, float] = {}     # agent -> when a packet of it last reached us
        self.prev_neighbours: frozenset = frozenset()
        self.link_since: Dict[str, float] = {}   # agent in link -> since when, without a hole (base.link_runs)
        self.together: Dict[str, bool] = {}   # still in range since our last meeting (not yet parted, IV)
        self.misses: Dict[str, int] = {}
        self.searched: List[Point] = []     # places the operator was looked for in vain
        self.missed_at: List[Point] = []    # places where a return found no operator
        self.chain_heard_s = -math.inf      # when our relay chain last showed it stands (or we reached the anchor)
        self.up_linked_s = -math.inf        # when we last saw our up-neighbour while our chain stood (at the anchor)
        self.up_since_s = math.inf          # since when our up-neighbour has been in link (holes <= 3 s)
        self.up_seen_s = -math.inf          # when we last saw our up-neighbour in link
        self.ping_heard_s = -math.inf       # when we last forwarded a new heartbeat from below
        self.ping_held: Optional[ChainPing] = None   # the newest heartbeat from below (repeated up, see RelayRole)
        self.ping_sent_s = -math.inf        # the step in which we last sent a heartbeat up
        self.last_search_s = -math.inf      # when we last counted a wait for the operator as a miss
        self.role_taken_s = -math.inf       # when our current relay role reached us
        self.ask_since_s = -math.inf        # stamp of our first task-robot role for the task we wait at
        self.awaiting: Optional[Tuple[int, float]] = None   # (our confirmed task, since) held at p_k without a role
        self.answered: Dict[str, float] = {}   # when we last answered a meeting request we have no event for
        self.await_done: Dict[int, float] = {}   # task -> when we stopped waiting at its p_k (not again)
        self.news_sent: Set[int] = set()   # discovered tasks a messenger of ours (or our partner) carries home
        self.abandoned: Dict[int, float] = {}   # task -> stamp of the role we gave up
        self.gave_up_s: Dict[int, float] = {}   # task -> when we gave that role up
        self.heading_to: Optional[PlanEvent] = None   # the event we are driving to, if any
        self.next_check_s = 0.0
        self.anchor_way: Optional[Point] = None   # a known place on the way to an anchor off our map
        # (task, role stamp, planned anchor) while we hold a place that breaks a chain link instead of it
        self.unlinked_hold: Optional[Tuple[int, float, Point]] = None
        self.unlinked_retry_s = -math.inf   # when we last tried that planned anchor again
        self.return_way: Optional[Tuple[Point, Point]] = None   # (operator point off our map, the place we head for)
        self.return_way_tried_s = -math.inf    # when we last tried the operator point itself
        self.scanned = ScannedGoals()   # frontier goals we reached and scanned from
        self.here: Point = setup.start
        self.now = 0.0
        self.finished = False
        # relay mode (III-B, III-C)
        self.role: Optional[RelayAssignment] = None
        self.finished_tasks: Dict[int, float] = {}
        self.ring_changes: Dict[str, RingChange] = {}
        self.applied_change_s = -math.inf
        self.rejoin_task: Optional[int] = None
        self.forward_notice: Optional[ChainNotice] = None
        self.forward_until = -math.inf
        self.forward_to = ""
        self.hold_until = -math.inf      # hold our place until the relay below (forward_to) echoes a re-plan
        self.linger_until = -math.inf

    # ---------------------------------------------------------------- interface
    def known_map(self) -> np.ndarray:
        return self.knowledge.data

    def drain_events(self):
        return self.log.drain()

    def step(self, obs: Observation):
        self.now = now = obs.time_s
        self.here = obs.pose.xy
        self.link_since = link_runs(self.link_since, obs.neighbours, now)
        self.knowledge.apply(obs.scan)
        self.scanned.note(obs.nav, self.driver.goal, self.here)
        actions: List = []
        for det in obs.detections:
            self._on_detection(det, now)
        for packet in obs.inbox:
            self._on_packet(packet, obs, actions)
        self._repeat_ping(actions)
        if self.forward_notice is not None and now <= self.forward_until:
            actions.append(Send(Packet(self.name, self.forward_to, self.forward_notice)))
        self._spontaneous(obs, actions)
        self._events(obs, actions)
        if self._awaiting_decision(obs):
            # The operator is deciding on a task we (or someone) just brought:
            # stay and keep our data coming, so the relay decision is made
            # with us here and leaves with us (instead of waiting for the
            # next messenger, a T_h later).
            if self.driver.goal is not None:
                actions.append(Stop())
                self.driver.goal = None
            if now - self.last_contact.get(OPERATOR, -math.inf) >= 2.0:
                self._send_data(OPERATOR, actions, meeting_with=OPERATOR)
            return actions
        if self.role is not None and self.mode == "transition" and self.plan:
            self._drop_needless_handovers()
        if self.handshake is None and now >= self.linger_until:
            if self.role is not None and not (self.mode == "transition" and self.plan):
                self._relay_move(obs, actions)
            else:
                self._move(obs, actions)
        return actions

    def _awaiting_decision(self, obs: Observation) -> bool:
        if OPERATOR not in obs.neighbours or self.role is not None or self.handshake is not None:
            return False
        window = self.config.operator_interaction_s + DECISION_WAIT_S
        return any(n.status == "received" and 0.0 <= self.now - n.received_s <= window
                   for n in self.tasks.values())

    # ---------------------------------------------------------------- data
    def my_state(self) -> RobotState:
        return RobotState(self.name, self.here, self.now, self.mode, tuple(self.plan), self.pred, self.succ)

    def data_packet(self, meeting_with: str = "", to: str = "") -> DataExchange:
        states = dict(self.states)
        states[self.name] = self.my_state()
        # The map goes along when it changed since we last sent it to the
        # receiver, or while the receiver has not confirmed that packet (the
        # stamp it says it holds from us): after a lost packet it would
        # otherwise lack our map until ours changes (soak, cave 30: a
        # messenger's map never reached the operator).  A map it already
        # holds costs it nothing (MapKnowledge.merge).
        version = self.knowledge.version
        last = self.map_sent.get(to)
        send_map = last is None or last[0] != version or self.partner_heard.get(to, -1.0) < last[1]
        if to and send_map:
            self.map_sent[to] = (version, self.now)
        return DataExchange(sender=self.name, stamp_s=self.now,
                            map=self.knowledge.snapshot() if send_map else None,
                            states=tuple(states[k] for k in sorted(states)),
                            returns=as_pairs(self.returns), planned_returns=as_pairs(self.planned_returns),
                            tasks=tuple(self.tasks[k] for k in sorted(self.tasks)),
                            operator=self.operator,
                            relays=tuple(self.relays[k] for k in sorted(self.relays)),
                            meeting_with=meeting_with, heard_s=self.heard.get(to, -1.0),
                            ring_changes=tuple(self.ring_changes[k] for k in sorted(self.ring_changes)))

    def _send_data(self, to: str, actions: List, meeting_with: str = "") -> None:
        actions.append(Send(Packet(self.name, to, self.data_packet(meeting_with, to))))
        self.last_contact[to] = self.last_sent[to] = self.now

    def _absorb(self, data: DataExchange) -> None:
        """Merge another agent's data D_j into ours (maps: known beats unknown)."""
        self.knowledge.merge(data.map)
        for st in data.states:
            if st.name == self.name:
                continue
            mine = self.states.get(st.name)
            if mine is None or st.stamp_s > mine.stamp_s:
                self.states[st.name] = st
        for name, t in data.returns:
            if t > self.returns.get(name, -math.inf):
                self.returns[name] = t
        for name, t in data.planned_returns:
            if math.isfinite(t) and self.returns.get(name, -math.inf) < t and \
                    t > self.planned_returns.get(name, -math.inf):
                self.planned_returns[name] = t
        for name in [n for n, t in self.planned_returns.items() if self.returns.get(n, -math.inf) >= t - 1.0]:
            del self.planned_returns[name]
        for news in data.tasks:
            self.tasks[news.task_id] = newer_task(self.tasks.get(news.task_id), news)
        # The operator's own word ends a search even when it is no newer than
        # the news our guess replaced (it had not moved since): two robots
        # that found it kept their guess, a task's place, and drove there just
        # before it planned a chain for them (soak, cave 40: 700 s late).
        if data.operator is not None and (data.operator.stamp_s > self.operator.stamp_s or
                                          data.sender == OPERATOR and self.operator is not self.operator_heard):
            self.operator = self.operator_heard = data.operator
        for news in data.tasks:
            if news.status in ("confirmed", "assigned", "active") and \
                    news.stamp_s > self.finished_tasks.get(news.task_id, math.inf):
                # Given up too early (its robot presumed lost) and opened
                # again, perhaps assigned at once: take its roles below.
                del self.finished_tasks[news.task_id]
        held = self.role
        for ra in data.relays:
            self._note_relay(ra)
        for ra in data.relays:          # after all are noted: a newer chain may leave ours out (_superseded)
            if ra.robot == self.name:
                self._take_role(ra)
        if self.role is not None and self._superseded(self.role):
            self._drop_superseded_role()
        for rc in data.ring_changes:
            mine = self.ring_changes.get(rc.robot)
            if mine is None or rc.stamp_s > mine.stamp_s:
                self.ring_changes[rc.robot] = rc
                if rc.robot == self.name:
                    self._apply_ring_change(rc)
        for news in data.tasks:
            if news.status in CLOSED_STATUSES and news.task_id not in self.finished_tasks:
                self.finished_tasks[news.task_id] = news.stamp_s
                if self.role is not None and self.role.task_id == news.task_id:
                    self._release(self._notice_from_data(news, data, self.role))
                elif held is not None and held.task_id == news.task_id and self.role is not held:
                    # We took our next role straight from these data: the
                    # robots below us in the old chain still wait for the end.
                    self._pass_down(self._notice_from_data(news, data, held), held)

    def _on_detection(self, det, now: float) -> None:
        if det.task_id in self.tasks:
            return
        self.tasks[det.task_id] = TaskNews(det.task_id, det.location, self.name, priority=1.0,
                                           status="discovered", discovered_s=now, stamp_s=now)
        self.log.add(now, "task_discovered", task_id=det.task_id)

    # ---------------------------------------------------------------- radio
    def _on_packet(self, packet: Packet, obs: Observation, actions: List) -> None:
        body = packet.body
        src = packet.src
        self.last_heard[src] = self.now
        if isinstance(body, DataExchange):
            told_s = self.operator.stamp_s
            self._absorb(body)
            self.last_contact[src] = self.now
            self.heard[src] = max(self.heard.get(src, -1.0), body.stamp_s)
            self.partner_heard[src] = max(self.partner_heard.get(src, -1.0), body.heard_s)
            if src == OPERATOR:
                self._returned(actions)
                if self.operator.stamp_s > told_s:
                    # It told us a new target: echo at once, it walks only
                    # once a robot holds the target (FlyKitesOperator._announce).
                    self._send_data(OPERATOR, actions, meeting_with=OPERATOR)
            hs = self.handshake
            if hs is not None and hs.partner == src:
                hs.got_data = True
            elif body.meeting_with == self.name and self._event_with(src) is not None and hs is None:
                # The partner reached our meeting first: join the handshake.
                self._start_handshake(self._event_with(src), actions)
                self.handshake.got_data = True
            elif body.meeting_with == self.name and src != OPERATOR and self._event_with(src) is None and \
                    self.now - self.answered.get(src, -math.inf) >= SPONTANEOUS_COOLDOWN_S:
                # It asks for a meeting we do not have (our ring views differ).
                # Its packets keep our spontaneous cooldown from ever running
                # out, so answer with our data: our view then reaches it and
                # it counts the miss instead of asking for good.
                self.answered[src] = self.now
                self._send_data(src, actions)
        elif isinstance(body, ChainPing):
            self._forward_ping(src, body, actions)
        elif isinstance(body, ChainNotice):
            if self.role is not None and body.task_id == self.role.task_id and body.status == "replan":
                if self.now < self.hold_until and src == self.forward_to:
                    self._replan_echoed()
                else:
                    self._replanned(body)
                    self._echo_replan(src, body, actions)
            elif self.role is not None and body.task_id == self.role.task_id:
                self._release(body)
            elif body.task_id in self.finished_tasks:
                # A later copy of the notice may carry a new role for us.
                if self.forward_notice is not None and self.forward_notice.task_id == body.task_id:
                    self.forward_notice = body
                    self.forward_until = max(self.forward_until, self.now + 1.0)
                for ra in body.relays:
                    if ra.robot == self.name:
                        self._take_role(ra)
        elif isinstance(body, MeetingAgreement):
            hs = self.handshake
            if body.partner == self.name:
                if hs is not None and hs.partner == src and not hs.planner:
                    self._adopt_agreement(body)
                # Echo as an acknowledgement (also for a retransmitted agreement).
                actions.append(Send(Packet(self.name, src, body)))
            elif body.planner == self.name and hs is not None and hs.planner and hs.partner == src:
                hs.acked = True

    def _returned(self, actions: List) -> None:
        """We are in contact with the operator: our data reached it."""
        self.searched = []
        self.missed_at = []
        first = self.now - self.returns.get(self.name, -math.inf) > 5.0
        # A robot that follows the walking operator stays in one visit (the
        # operator's data may already have stamped ``returns`` for us).
        visit = self.now - self.at_operator_s > VISIT_GAP_S
        self.at_operator_s = self.now
        self.returns[self.name] = self.now
        self.planned_returns.pop(self.name, None)
        ret = [e for e in self.plan if e.kind == "return"]
        if ret:
            self.plan = [e for e in self.plan if e.kind != "return"]
            if visit:
                self.log.add(self.now, "return", point=self.here)
            if self.handshake is not None and self.handshake.partner == OPERATOR:
                self.handshake = None
            if self.mode == "messenger":
                self.mode = "spread"
        elif first:
            self.log.add(self.now, "operator_contact", point=self.here)

    def _spontaneous(self, obs: Observation, actions: List) -> None:
        """Remark 1: exchange data with robots met by chance, plan nothing."""
        for other in sorted(obs.neighbours):
            if other == OPERATOR:
                if self.now - self.last_contact.get(OPERATOR, -math.inf) >= SPONTANEOUS_COOLDOWN_S:
                    self._send_data(OPERATOR, actions, meeting_with=OPERATOR)
                continue
            if self.handshake is not None and self.handshake.partner == other:
                continue
            if self._event_with(other) is not None and self._event_with(other).time_s - EARLY_S <= self.now:
                continue   # a planned meeting with it is due: that is not spontaneous
            # Its packets reset our cooldown too: when its copy of our data is
            # old, send anyway (once per cooldown), else a robot that keeps
            # sending first (one waiting beside a relay) never hears back.
            stale = self.now - self.partner_heard.get(other, -math.inf) >= SPONTANEOUS_COOLDOWN_S and \
                self.now - self.last_sent.get(other, -math.inf) >= SPONTANEOUS_COOLDOWN_S
            if stale or self.now - self.last_contact.get(other, -math.inf) >= SPONTANEOUS_COOLDOWN_S:
                self._send_data(other, actions)
                if self.name < other and other not in self.prev_neighbours:
                    self.log.add(self.now, "spontaneous_meeting", partner=other, point=self.here)
        self.prev_neighbours = obs.neighbours

    # ---------------------------------------------------------------- events
    def _event_with(self, partner: str) -> Optional[PlanEvent]:
        for e in self.plan:
            if e.kind == "meet" and e.partner == partner:
                return e
        return None

    def next_event(self) -> Optional[PlanEvent]:
        return min(self.plan, key=lambda e: (e.time_s, e.partner)) if self.plan else None

    def _is_planner(self, partner: str) -> bool:
        if self.pred == self.succ:
            return self.name < partner
        return partner == self.succ

    def _settle_planner(self, partner: str, mine: bool) -> bool:
        """Who plans, once the partner's data (with its ring view) is here.

        The predecessor plans (``_is_planner``).  Ring changes that reached
        the two robots differently can make both think the other plans (every
        handshake then times out: a deadlock seen under faults) or both think
        they plan (two different next meetings).  Each side sees both views
        now, so both apply the same rule: if exactly one believes it plans,
        it does; otherwise the smaller name plans."""
        st = self.states.get(partner)
        if st is None or st.stamp_s < (self.handshake.started_s if self.handshake else -math.inf) - 1.0:
            return mine
        theirs = (partner < self.name) if st.pred == st.succ else (st.succ == self.name)
        if mine != theirs:
            return mine
        return self.name < partner

    def _start_handshake(self, ev: PlanEvent, actions: List) -> None:
        self.handshake = Handshake(ev, ev.partner, self._is_planner(ev.partner), self.now)
        actions.append(Stop())
        self._send_data(ev.partner, actions, meeting_with=ev.partner)
        self.handshake.last_sent_s = self.now

    def _events(self, obs: Observation, actions: List) -> None:
        hs = self.handshake
        if hs is not None:
            self._continue_handshake(hs, obs, actions)
            return
        ev = self.next_event()
        for other in list(self.together):
            if other not in obs.neighbours:
                del self.together[other]
        if ev is None:
            return
        for other in list(self.together):
            if other not in obs.neighbours:
                del self.together[other]
        if ev.kind == "meet":
            # Early only once the pair has parted (step IV); else at the planned time.
            start_s = ev.time_s if self.together.get(ev.partner) else ev.time_s - EARLY_S
            if ev.partner in obs.neighbours and self.now >= start_s and self._may_meet(ev):
                self._start_handshake(ev, actions)
            elif self.now > ev.time_s + self.config.meeting_wait_s:
                self._missed(ev)
        elif ev.kind == "return":
            if OPERATOR in obs.neighbours:
                if self.now - self.last_contact.get(OPERATOR, -math.inf) >= 2.0:
                    self._send_data(OPERATOR, actions, meeting_with=OPERATOR)
            elif self._at_return_place() and self.now > ev.time_s + self.config.meeting_wait_s:
                self.plan.remove(ev)
                self.log.add(self.now, "return_missed", point=self.here)
                if self.mode == "messenger":
                    self.mode = "spread"
                self._search_operator()

    def _may_meet(self, ev: PlanEvent) -> bool:
        """The planner of a pair first settles an earlier-or-equal meeting
        in which it is the partner (so plans are made in a chain, not in
        conflict); robot 1's initial meeting with robot N is the exception."""
        if not self._is_planner(ev.partner):
            return True
        for other in self.plan:
            if other is ev or other.kind != "meet":
                continue
            if not self._is_planner(other.partner) and other.time_s <= ev.time_s:
                if self.now - max(other.time_s, 0.0) > HANDSHAKE_TIMEOUT_S * 2:
                    continue   # that partner is late: do not wait for it here
                if other.time_s == 0.0 and self.setup.robots.index(self.name) == 0:
                    continue
                return False
        return True

    def _continue_handshake(self, hs: Handshake, obs: Observation, actions: List) -> None:
        partner = hs.partner
        partner_has_ours = self.partner_heard.get(partner, -1.0) >= hs.started_s
        if not (hs.got_data and partner_has_ours) and hs.agreement is None:
            if partner in obs.neighbours and self.now - hs.last_sent_s >= 1.0:
                self._send_data(partner, actions, meeting_with=partner)
                hs.last_sent_s = self.now
        if hs.got_data and not hs.settled:
            hs.planner = self._settle_planner(partner, hs.planner)
            hs.settled = True
        if not hs.got_data:
            pass
        elif hs.planner and hs.agreement is None:
            self._plan_with(hs, actions)
        elif hs.planner and not hs.acked:
            if partner in obs.neighbours and self.now - hs.last_sent_s >= 1.0:
                actions.append(Send(Packet(self.name, partner, hs.agreement)))
                hs.last_sent_s = self.now
        if hs.planner and hs.acked:
            self.handshake = None
        elif self.now - hs.started_s > HANDSHAKE_TIMEOUT_S:
            self.handshake = None
            if hs.planner and hs.agreement is not None:
                return   # adopted already; the partner will catch up or miss it
            self.log.add(self.now, "handshake_timeout", partner=partner)
            st = self.states.get(partner)
            if hs.event in self.plan and self.now - max(self.last_heard.get(partner, -math.inf),
                                                 self.link_since.get(partner, self.now)) > SILENT_PARTNER_S:
                self._missed(hs.event)   # in link all along but silent: gone, not busy
            elif hs.event in self.plan and st is not None and st.stamp_s >= hs.started_s and \
                    not any(e.kind == "meet" and e.partner == self.name for e in st.plan):
                # The partner is here, talks, but has no meeting with us (its
                # ring view differs from ours): count it as a miss, so such a
                # partner is left after GIVE_UP_MISSES.  A partner that is
                # only busy with its other neighbour is simply asked again.
                self._missed(hs.event)

    def _plan_with(self, hs: Handshake, actions: List) -> None:
        """Steps (I)-(III) of a meeting, on the planner's side (eq. 5, eq. 6)."""
        partner = hs.partner
        now = self.now
        nav = self.knowledge.nav(now, force=True)
        frontiers = self._reachable(self.knowledge.frontiers(now), nav)
        mine = [e for e in self.plan if e is not hs.event and e.kind in ("meet", "return")]
        theirs_state = self.states.get(partner)
        theirs = [e for e in (theirs_state.plan if theirs_state else ())
                  if e.kind in ("meet", "return") and not (e.kind == "meet" and e.partner == self.name)]
        self.plan = [e for e in self.plan if e is not hs.event]
        if self.role is not None or (theirs_state is not None and theirs_state.mode in ROLE_MODES):
            # Stage I of III-C1: we hand the relay decision (it travels in
            # our data) to our successor and leave for the anchor.  Or the
            # partner has left the ring for a chain (its data says so): plan
            # no next meeting with it either (not in the paper).  A relay
            # keeps only the meetings that hand its decision on, never one
            # with a predecessor outside its chain, so a new meeting only
            # kept it from its anchor: on cave seed 11 a relay met its
            # predecessor four times in 540 s, exploring in between, until
            # the operator took it for lost (T3 732.5 s).  The ring repair
            # tells us our new successor.
            agreement = MeetingAgreement(self.name, partner, PlanEvent("handover", partner, self.here, now))
            self._finish_meeting(hs, agreement, [], actions)
            return
        if not frontiers:
            # Nothing left to explore here: no next meeting; both bring their data home.
            agreement = MeetingAgreement(self.name, partner, PlanEvent("none", partner, self.here, now))
            self._finish_meeting(hs, agreement, [], actions)
            self._plan_final_return()
            return
        decision = next_meeting(nav, frontiers, self.here, now, mine, theirs, self.returns,
                                self.planned_returns, self._operator_point(), self.config,
                                allow_return=not any(e.kind == "return" for e in self.plan),
                                news_for_operator=self.config.task_news_goes_home and
                                any(n.robot in (self.name, partner) for n in self._unsent_news()))
        for plan in decision.plans:
            self.log.add(now, "planner_call", wall_ms=plan.wall_ms, solver=plan.solver, feasible=plan.feasible,
                         reward=plan.reward)
        meet = PlanEvent("meet", partner, tuple(decision.meet_point), decision.meet_time_s)
        ret = decision.return_event
        if ret is not None:
            self.plan.append(ret)
            self.planned_returns[self.name] = ret.time_s
            self.mode = "messenger"
            self.news_sent.update(n.task_id for n in self._unsent_news())
            self.log.add(now, "messenger", arrival_s=ret.time_s)
        self.plan.append(meet)
        self.goals = list(decision.goals_i)
        self.avoid = list(decision.goals_j)
        agreement = MeetingAgreement(self.name, partner, meet, tuple(decision.goals_j),
                                     messenger=self.name if ret is not None else "", return_event=ret)
        self._finish_meeting(hs, agreement, decision.goals_i, actions)

    def _finish_meeting(self, hs: Handshake, agreement: MeetingAgreement, goals, actions: List) -> None:
        hs.agreement = agreement
        hs.last_sent_s = self.now
        actions.append(Send(Packet(self.name, hs.partner, agreement)))
        self.misses[hs.partner] = 0
        self.together[hs.partner] = True
        self._rejoined()
        self.log.add(self.now, "meeting", partner=hs.partner, point=self.here,
                     next_time_s=agreement.next_meeting.time_s, next_point=agreement.next_meeting.point)

    def _rejoined(self) -> None:
        if self.rejoin_task is not None and self.role is None:
            self.log.add(self.now, "task_rejoined", task_id=self.rejoin_task)
            self.rejoin_task = None

    def _adopt_agreement(self, agreement: MeetingAgreement) -> None:
        """Partner side: take the new confirmed event and our frontier goals."""
        planner = agreement.planner
        self.plan = [e for e in self.plan if not (e.kind == "meet" and e.partner == planner)]
        if agreement.next_meeting.kind == "meet" and self.role is not None and planner not in self.role.chain:
            # We hold a role and the planner, outside our chain, did not know
            # it yet: no new meeting (see _plan_with); the way to the anchor
            # goes on.
            self.log.add(self.now, "meeting_declined", partner=planner, task_id=self.role.task_id)
        elif agreement.next_meeting.kind == "meet":
            nm = agreement.next_meeting
            self.plan.append(PlanEvent("meet", planner, nm.point, nm.time_s))
            self.goals = list(agreement.partner_goals)
        elif agreement.next_meeting.kind == "handover":
            pass   # the planner left for a relay role; a ring change tells us our new neighbour
        else:
            self.goals = []
            self._plan_final_return()
        if agreement.return_event is not None:
            self.planned_returns[planner] = agreement.return_event.time_s
            self.news_sent.update(n.task_id for n in self._unsent_news())   # it carries our data home
        self.misses[planner] = 0
        self.together[planner] = True
        self.handshake = None
        self._rejoined()

    def _unsent_news(self) -> List[TaskNews]:
        """Tasks discovered but not yet heard of by the operator, that no
        messenger we know of carries home."""
        return [n for n in self.tasks.values() if n.status == "discovered" and n.task_id not in self.news_sent]

    def _plan_final_return(self) -> None:
        if not any(e.kind == "return" for e in self.plan):
            last = max([e.time_s for e in self.plan] + [self.now])
            self.plan.append(PlanEvent("return", OPERATOR, self._operator_point(), last + 1.0))

    # ---------------------------------------------------------------- misses and reach
    def _reachable(self, frontiers, nav):
        """Frontiers whose goal can be reached from here on our map and that
        a scan from their goal may still resolve (:class:`ScannedGoals`): the
        others (behind a gap narrower than the robot) do not keep us exploring."""
        field = nav.field(self.here)
        frontiers = self.scanned.unscanned(frontiers)
        if field is None or not frontiers:
            return []
        dist = field.distances_to(np.array([f.goal for f in frontiers], dtype=float))
        return [f for f, d in zip(frontiers, dist) if math.isfinite(d)]

    def _missed(self, ev: PlanEvent) -> None:
        """The partner did not come within the wait limit: go on, retry later
        at the same place (both sides apply the same rule)."""
        self.plan.remove(ev)
        if self.role is not None:
            self.log.add(self.now, "meeting_missed", partner=ev.partner, point=ev.point)
            return   # leaving for a relay role: the decision also travels with the others' data
        count = self.misses.get(ev.partner, 0) + 1
        if self._own_confirmed_task() is not None:
            # Our task is confirmed: our chain, not this partner, is what we
            # wait for, and it forms at p_k (see _await_at_task).
            count = max(count, GIVE_UP_MISSES)
        self.misses[ev.partner] = count
        self.log.add(self.now, "meeting_missed", partner=ev.partner, point=ev.point)
        if count >= GIVE_UP_MISSES:
            # The partner is lost (dead, stuck, or gone to a role we never
            # heard of): leave it; with no meeting left we go home and the
            # operator re-inserts us into the ring.
            if self.pred == ev.partner:
                self.pred = ""
            if self.succ == ev.partner:
                self.succ = ""
            self.log.add(self.now, "partner_lost", partner=ev.partner)
            return
        # A fixed period keeps the retries of both partners (and of a robot
        # that takes over the meeting in a ring change) on the same times.
        retry = ev.time_s + self.config.meeting_wait_s + RETRY_GAP_S
        self.plan.append(PlanEvent("meet", ev.partner, ev.point, retry))

    def _operator_point(self) -> Point:
        return tuple(self.operator.target)

    # ---------------------------------------------------------------- motion
    def _move(self, obs: Observation, actions: List) -> None:
        now = self.now
        ev = self.next_event()
        if ev is None and self.role is None:
            if (len(self.setup.robots) == 1 or self.pred == self.succ == self.name) and not self.finished:
                # Alone (a fleet of one, or the operator's ring of one when
                # every other robot is lost): explore and return every T_h (eq. 6).
                due = max(now, self.returns.get(self.name, 0.0) + self.config.return_latency_s,
                          self._nearest_round_trip_end_s())
                self.plan.append(PlanEvent("return", OPERATOR, self._operator_point(), due,
                                           task_id=SCHEDULED_RETURN))
                ev = self.next_event()
            elif self._await_at_task(obs, actions):
                return
            elif distance(self.here, self._operator_point()) > self.config.link_range_m:
                # No confirmed event left (our ring neighbours left, or
                # exploration is over and a restarted ring's meeting was
                # missed): go home, the operator re-inserts us into the ring.
                self.plan.append(PlanEvent("return", OPERATOR, self._operator_point(), now))
                if now - self.at_operator_s > VISIT_GAP_S:
                    self.log.add(now, "orphan_return")
                ev = self.next_event()
        if ev is None and self.role is None and OPERATOR not in obs.neighbours and \
                distance(self.here, self._operator_point()) <= self.config.link_range_m and \
                now - max(self.last_contact.get(OPERATOR, -math.inf), self.last_search_s) \
                > self.config.return_latency_s:
            # Nothing to do but wait for the operator here, and it has not
            # come for T_h: count it as a missed return (look elsewhere at
            # the second miss).
            self.last_search_s = now
            self.log.add(now, "return_missed", point=self.here)
            self._search_operator()
            if distance(self.here, self._operator_point()) > self.config.link_range_m:
                self.plan.append(PlanEvent("return", OPERATOR, self._operator_point(), now))
                ev = self.next_event()
        goal = self.driver.goal
        idle = goal is None or obs.nav in (NavStatus.SUCCEEDED, NavStatus.FAILED, NavStatus.IDLE)
        if obs.nav == NavStatus.FAILED:
            self.log.add(now, "replan", reason="navigation failed")
        if ev is not None:
            target = self._operator_point() if ev.kind == "return" else ev.point
            if self.heading_to is ev:
                if idle and distance(self.here, target) > AT_POINT_M:
                    self._go_to_event(ev, target, actions)
                elif idle and ev.kind == "meet" and ev.time_s - now > SPARE_S and now >= self.next_check_s:
                    # Early at the meeting point: a frontier whose round trip
                    # still fits before the meeting beats waiting (_explore
                    # only picks such frontiers; else it keeps us here).
                    self.next_check_s = now + CHECK_PERIOD_S
                    self.heading_to = None
                    self._explore(ev, actions)
                return
            if now >= self.next_check_s or idle:
                self.next_check_s = now + CHECK_PERIOD_S
                if self._must_leave(ev, target):
                    self.heading_to = ev
                    self._go_to_event(ev, target, actions)
                    return
        if not idle and now < self.next_check_s - CHECK_PERIOD_S + 0.01:
            return
        if not idle and goal is not None and self.knowledge.is_frontier_goal(goal, 1.5):
            return
        self._explore(ev, actions)

    def _nearest_round_trip_end_s(self) -> float:
        """When a trip to the nearest reachable frontier and on to the
        operator would end [s] (-inf if none): alone, with every frontier
        beyond half of T_h, a return every T_h would leave none in reach
        and the robot would wait beside the operator for good."""
        nav = self.knowledge.nav(self.now)
        here_field = nav.field(self.here)
        home_field = nav.field(self._operator_point())
        frontiers = self.scanned.unscanned(self.knowledge.frontiers(self.now))
        if here_field is None or home_field is None or not frontiers:
            return -math.inf
        pts = np.array([f.goal for f in frontiers], dtype=float)
        way = here_field.distances_to(pts) + home_field.distances_to(pts)
        if not np.isfinite(way).any():
            return -math.inf
        trip_s = float(np.min(way[np.isfinite(way)])) / self.config.robot_speed_mps * self.config.nav_slack
        return self.now + trip_s + EXCHANGE_S + CHECK_PERIOD_S

    def _must_leave(self, ev: PlanEvent, target: Point) -> bool:
        if ev.kind == "return" and ev.task_id != SCHEDULED_RETURN:
            return True   # a messenger goes home right away
        field = self.knowledge.nav(self.now).field(target)
        if field is None:
            return True
        t = field.distance_to(self.here) / self.config.robot_speed_mps * self.config.nav_slack
        return self.now + t + 2.0 * CHECK_PERIOD_S >= ev.time_s

    def _explore(self, ev: Optional[PlanEvent], actions: List) -> None:
        """Next frontier: first the ones allotted by the last meeting plan,
        then any other reachable frontier that still lets us be on time."""
        now = self.now
        frontiers = self.scanned.unscanned(self.knowledge.frontiers(now))
        nav = self.knowledge.nav(now)
        here_field = nav.field(self.here)
        if here_field is None:
            return
        if ev is not None and ev.kind == "meet" and self.config.task_news_goes_home and \
                any(n.robot == self.name for n in self._unsent_news()) and self._visit_fits(ev, nav):
            # Not in the paper (config task_news_goes_home): we found a task
            # and the way to the operator and on to our meeting fits, so the
            # news goes home now (T1) instead of with a later messenger.
            self._visit_operator("news_return", ev)
            return
        target = None
        if ev is not None:
            target = self._operator_point() if ev.kind == "return" else ev.point
        ev_field = nav.field(target) if target is not None else None
        speed = self.config.robot_speed_mps
        slack = self.config.nav_slack
        live = [g for g in self.goals if self.knowledge.is_frontier_goal(g, 1.5)]
        self.goals = live
        candidates: List[Tuple[float, Point]] = []
        any_reachable = False       # a frontier we can reach on our map, in time or not
        # near_frontier_m acts only with no role and no task open that we
        # know of: with it on while tasks were open, chains formed later
        # (emporium, ten seeds: transition median 203.7 -> 373.1 s).
        near_m = self.config.near_frontier_m
        calm = near_m > 0 and self.role is None and \
            all(n.status in CLOSED_STATUSES for n in self.tasks.values())
        if frontiers:
            pts = np.array([f.goal for f in frontiers], dtype=float)
            d_here = here_field.distances_to(pts)
            d_event = ev_field.distances_to(pts) if ev_field is not None else np.zeros(len(pts))
            any_reachable = bool(np.isfinite(d_here).any())
            for k, f in enumerate(frontiers):
                if not math.isfinite(d_here[k]) or not math.isfinite(d_event[k]):
                    continue
                if ev is not None and now + (d_here[k] + d_event[k]) / speed * slack + EXCHANGE_S > ev.time_s:
                    continue
                if any(distance(f.goal, a) < 2.0 for a in self.avoid):
                    continue
                allotted = any(distance(f.goal, g) < 1.5 for g in live)
                # Not in the paper (config near_frontier_m, off by default):
                # a frontier found on the way, this near, goes first; left
                # for later it is often far from every later plan (cave,
                # spread only: a dead end's mouth seen mid-route was reached
                # 980 s later, and the operator's 99 % waited for it).
                near = calm and d_here[k] <= near_m
                score = d_here[k] / speed - (f.gain + 1.0) * 0.05 - (1000.0 if allotted or near else 0.0)
                candidates.append((score, tuple(f.goal)))
        candidates.sort()
        for _, goal in candidates[:3]:
            if self._go(goal, actions):
                return
        if ev is not None and not self.finished and not any_reachable and self._home_when_explored():
            return
        if ev is not None and ev.kind == "meet" and self.config.spare_visits and \
                now - self.at_operator_s >= SPARE_VISIT_S and self._visit_fits(ev, nav):
            # Not in the paper (config spare_visits, off by default): nothing
            # to explore before the meeting, but a visit to the operator fits
            # (and it has not heard from us for SPARE_VISIT_S), so our data
            # goes home now instead of with the next messenger.  Spread only
            # it helped (cave median 1710.5 -> 1633.0 s over ten seeds); with
            # tasks the missions finished later.
            self._visit_operator("spare_return", ev)
            return
        if target is not None:
            self.heading_to = ev
            self._go_to_event(ev, target, actions)
        elif not self.finished and not any_reachable:
            self.finished = True
            self._plan_final_return()

    def _home_when_explored(self) -> bool:
        """Not in the paper (config home_when_explored); called with no
        reachable frontier left on our map: the map we hold is the whole
        place, so it goes to the operator now instead of after our confirmed
        meetings (the paper's rule, which kept finished robots waiting at
        far meeting points for minutes).  The partners count the meetings
        as missed and go on.  True if we turned home."""
        if not self.config.home_when_explored or self.role is not None:
            return False
        if self._own_confirmed_task() is not None or \
                distance(self.here, self._operator_point()) <= self.config.link_range_m:
            return False
        for ev in [e for e in self.plan if e.kind == "meet"]:
            self.plan.remove(ev)
            self.log.add(self.now, "meeting_dropped", partner=ev.partner, point=ev.point)
        self.finished = True
        self._plan_final_return()
        self.heading_to = None
        return True

    def _visit_operator(self, kind: str, before: PlanEvent) -> None:
        """Go to the operator now, before meeting ``before`` (logged as ``kind``)."""
        self.plan.append(PlanEvent("return", OPERATOR, self._operator_point(), self.now))
        self.log.add(self.now, kind, before=before.partner)
        self.heading_to = None

    def _visit_fits(self, ev: PlanEvent, nav) -> bool:
        """Whether we can go to the operator and still be at meeting ``ev`` on time."""
        if self.role is not None:
            return False
        if self._own_confirmed_task() is not None:
            return False    # our chain forms at p_k: a task robot away from it is taken for lost
        home = nav.field(self._operator_point())
        if home is None:
            return False
        way = (home.distance_to(self.here) + home.distance_to(ev.point)) / self.config.robot_speed_mps \
            * self.config.nav_slack
        return math.isfinite(way) and self.now + way + 2.0 * EXCHANGE_S + CHECK_PERIOD_S <= ev.time_s

    def _head_for(self, target: Point, obs: Observation, actions: List) -> bool:
        """Drive to ``target``: a new goal only when idle or heading elsewhere.
        False if ``target`` is out of reach on our map."""
        goal = self.driver.goal
        idle = goal is None or obs.nav in (NavStatus.SUCCEEDED, NavStatus.FAILED, NavStatus.IDLE)
        return not (idle or distance(goal, target) > 1e-6) or self._go(target, actions)

    def _go_to_event(self, ev: PlanEvent, target: Point, actions: List) -> bool:
        """Drive to ``target``, the place of event ``ev``.  A return whose
        operator point is off our map (the operator's target, planned on its
        map, lies where ours has a gap) heads for the reachable place nearest
        to it instead: a robot that retried the point every step stood still
        for the rest of the mission (willow, seed 4).  Not in the paper.
        The point itself is tried again every CHECK_PERIOD_S (the map may
        have filled the gap), not every step."""
        detour = ev.kind == "return" and self.return_way is not None and self.return_way[0] == target
        if not detour or self.now - self.return_way_tried_s >= CHECK_PERIOD_S:
            self.return_way_tried_s = self.now
            if self._go(target, actions):
                return True
        if ev.kind != "return":
            return False
        if self.return_way is None or self.return_way[0] != target:
            way = self._nearest_reachable(target, within_m=None)
            if way is None:
                return False
            self.return_way = (target, way)
            self.log.add(self.now, "return_detour", target=target, way=way)
        way = self.return_way[1]
        return distance(way, self.here) > AT_POINT_M and self._go(way, actions)

    def _at_return_place(self) -> bool:
        """At the operator's point, or at the nearest place to it we can
        reach when it is off our map (see _go_to_event)."""
        target = self._operator_point()
        if distance(self.here, target) < AT_POINT_M:
            return True
        way = self.return_way
        return way is not None and way[0] == target and distance(self.here, way[1]) < AT_POINT_M

    def _go(self, goal: Point, actions: List) -> bool:
        action = self.driver.go(self.here, goal, self.now)
        if action is None:
            self.log.add(self.now, "replan", reason="goal unreachable")
            return False
        actions.append(action)
        return True
