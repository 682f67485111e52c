"""The operator agent: its own map M_h and position, fed only by messengers.

Robots in range send their data; the operator merges it, answers with its
own data (its map, its news, its position: what the messenger brings back)
and may walk (III-B3):

* (II) toward the fleet, so messengers have shorter returns: after an
  update, if the newest known robot positions are on average farther than
  ``2 * operator_step_m``, it walks up to ``operator_step_m`` along its own
  map toward them.  Its new target is told to the robot standing next
  to it, which spreads it (robots go to the newest target they know).  The
  operator starts the walk only once a robot's data echoes the new target
  (:meth:`FlyKitesOperator._announce`): a robot passing by may leave before
  the answer reaches it, and then nobody would know where the operator went.
  When the fleet is around it but every frontier lies beyond a round trip
  of T_h, it walks toward the nearest frontier instead.

The assistance-task side (confirm, set duration, declare done, relay
assignment) lives in :class:`flykites.agents.task_desk.TaskDesk`, which the
operator owns; the scripted operator of the simulator and the ROS operator
GUI call the same methods.
"""

import math
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..config import Config
from ..nav import GraphPool
from .base import Driver, EventLog, MapKnowledge, distance, keeps_links, link_runs
from .interface import OPERATOR, MissionSetup, NavStatus, Observation, Packet, Send
from .packets import ChainPing, DataExchange, OperatorState, RobotState, TaskNews, as_pairs
from .task_desk import DeskOptions, TaskDesk

Point = Tuple[float, float]

REPLY_COOLDOWN_S = 2.0
RING_CHANGE_CROSSING_S = 3.0   # a robot's state made this soon after a ring change may predate it


class FlyKitesOperator:
    """The human operator's side of the protocol (scripted in simulation)."""

    def __init__(self, setup: MissionSetup, config: Config, move: bool = True,
                 script: Optional[Dict[int, Tuple[float, float]]] = None,
                 desk_options: Optional[DeskOptions] = None, serves_tasks: bool = True,
                 graphs: Optional[GraphPool] = None) -> None:
        self.name = OPERATOR
        self.setup = setup
        self.config = config
        self.knowledge = MapKnowledge(setup, config, min_rebuild_s=5.0, graphs=graphs)
        self.driver = Driver(self.knowledge, config.operator_speed_mps)
        self.log = EventLog(OPERATOR)
        self.move_enabled = move
        self.here: Point = setup.start
        self.target: Point = setup.start
        self.state = OperatorState(setup.start, setup.start, 0.0)
        self.returns: Dict[str, float] = {r: 0.0 for r in setup.robots}
        self.states: Dict[str, RobotState] = {}
        self.heard: Dict[str, float] = {}          # newest data stamp received from each robot
        self.tasks: Dict[int, TaskNews] = {}
        self.last_reply: Dict[str, float] = {}
        self.now = 0.0
        self.mode = "operator"
        self.serves_tasks = serves_tasks
        options = desk_options or DeskOptions(operator_moves=move)
        self.desk = TaskDesk(self, script or {}, options)
        self.contacts_now: set = set()
        self.link_since: Dict[str, float] = {}   # agent in link -> since when, without a hole (base.link_runs)
        self._pending_walk: Optional[Point] = None
        self._walk_link_to: Optional[Point] = None  # the chain member the walk's end must see (set_target)
        self._announced: Optional[Point] = None     # a walk of our own, told but not yet echoed

    def _on_ping(self, src: str, ping: ChainPing) -> None:
        """A chain's heartbeat from ``src``: the run of the top link, as we
        see it, joins those of the links below (see RelayRole._forward_ping)."""
        since = max(ping.linked_since_s, self.link_since.get(src, -math.inf))
        self.desk.on_ping(ping.task_id, ping.origin_s, since)

    def known_map(self) -> np.ndarray:
        return self.knowledge.data

    def drain_events(self):
        return self.log.drain()

    def step(self, obs: Observation):
        self.now = obs.time_s
        self.here = obs.pose.xy
        self.link_since = link_runs(self.link_since, obs.neighbours, self.now)
        actions: List = []
        updated = []
        for packet in obs.inbox:
            body = packet.body
            if isinstance(body, DataExchange):
                self._absorb(packet.src, body)
                updated.append(packet.src)
            elif isinstance(body, ChainPing):
                self._on_ping(packet.src, body)
        self.contacts_now = set(updated)
        if self.serves_tasks:
            self.desk.tick()
        for src in sorted(set(updated)):
            self.log.add(self.now, "operator_update", robot=src)
            self._after_update(src)
        self._drop_announcement_for_chains()
        for src in sorted(set(updated)):
            if self.now - self.last_reply.get(src, -math.inf) >= REPLY_COOLDOWN_S:
                actions.append(Send(Packet(OPERATOR, src, self.data_packet(src))))
                self.last_reply[src] = self.now
        if self.serves_tasks:
            for dst, notice in self.desk.pending_notices():
                actions.append(Send(Packet(OPERATOR, dst, notice)))
        if self.driver.goal is not None and obs.nav in (NavStatus.SUCCEEDED, NavStatus.IDLE, NavStatus.FAILED):
            self.driver.goal = None
            if self.is_walking():
                # Stopped short of the target (a failed walk): we stand here
                # now, which is where the desk plans chains from and where
                # T_k may start (TaskDesk.on_ping).  A walk announced
                # meanwhile stays announced, told from here: its echo would
                # otherwise start a walk that our state does not show.
                self.target = self.here
                told = self._announced if self._announced is not None else self.here
                self.state = OperatorState(self.here, told, self.now)
        return actions + self._walk()

    # -- data ---------------------------------------------------------------------
    def _absorb(self, src: str, data: DataExchange) -> None:
        self.knowledge.merge(data.map)
        self.heard[src] = max(self.heard.get(src, -1.0), data.stamp_s)
        if self._announced is not None and data.operator is not None and \
                data.operator.stamp_s >= self.state.stamp_s:
            # A robot holds our announced target and will spread it: go.
            self.target = self._pending_walk = self._announced
            self._walk_link_to = None
            self._announced = None
        self.returns[src] = self.now
        for name, t in data.returns:
            self.returns[name] = max(self.returns.get(name, -math.inf), t)
        for st in data.states:
            mine = self.states.get(st.name)
            if mine is None or st.stamp_s > mine.stamp_s:
                self.states[st.name] = st
        for news in data.tasks:
            mine = self.tasks.get(news.task_id)
            if mine is None or news.stamp_s > mine.stamp_s:
                self.tasks[news.task_id] = news
            if self.serves_tasks:
                self.desk.on_news(news)

    def data_packet(self, to: str = "") -> DataExchange:
        """Our data D_h for robot ``to``; ``heard_s`` tells it the newest of
        its stamps we hold, so it knows its map reached us."""
        states = tuple(self.states[k] for k in sorted(self.states))
        tasks = dict((k, v) for k, v in self.tasks.items())
        for news in self.desk.news():
            tasks[news.task_id] = news
        return DataExchange(sender=OPERATOR, stamp_s=self.now, map=self.knowledge.snapshot(), states=states,
                            returns=as_pairs(self.returns),
                            tasks=tuple(tasks[k] for k in sorted(tasks)),
                            operator=self.state, meeting_with="", heard_s=self.heard.get(to, -1.0),
                            relays=self.desk.active_roles(),
                            ring_changes=tuple(self.desk.ring_changes[k] for k in sorted(self.desk.ring_changes)))

    def _after_update(self, src: str) -> None:
        """A robot's data arrived: serve a task through it, or follow the fleet."""
        if self.serves_tasks:
            self.desk.member_back(src)
            st = self.states.get(src)
            if st is not None and src not in self.desk.busy and src not in self.desk.waiting and \
                    not any(e.kind == "meet" for e in st.plan) and st.stamp_s >= self.now - 5.0 and \
                    not st.pred == st.succ == src and \
                    not self._ring_change_unseen(src):
                # A robot with no meeting left is off the ring: it waits here to be re-inserted.
                self.desk.waiting.append(src)
                if src in self.desk.ring:
                    self.desk.ring.remove(src)
            if src not in self.desk.busy:
                self.desk.insert_waiting(src)
            self.desk.tighten_chains(src)
            self.desk.try_assign(src)
        busy = bool(self.desk.standing_chains())
        told = self._announced is not None and self.now - self.state.stamp_s < self.config.return_latency_s
        if self.move_enabled and self.desk.options.operator_moves and not busy and self._pending_walk is None \
                and not told and self._carries_news(src):
            self._follow_fleet()

    def _ring_change_unseen(self, src: str) -> bool:
        """Whether robot ``src``'s state predates our newest ring change for
        it: the change gives it a meeting still ahead, and the state was
        made less than RING_CHANGE_CROSSING_S after it (the two cross on the
        link).  Taking it for a robot off the ring then re-inserted it a
        second time, behind a messenger it is already linked to: a
        two-robot ring split off the fleet (cave, seed 0, t = 247 s).  A
        later state without meetings is believed: the robot applied the
        change and lost those meetings since (blocking it until their time
        kept robots idle beside the operator, cave soak run 31)."""
        change = self.desk.ring_changes.get(src)
        st = self.states.get(src)
        return change is not None and st is not None and st.stamp_s < change.stamp_s + RING_CHANGE_CROSSING_S \
            and any(e.kind == "meet" and e.time_s > self.now for e in change.events)

    def _carries_news(self, src: str) -> bool:
        """Whether robot ``src`` can take our new position to the fleet: it is
        on the ring with a meeting ahead.  Walking away after the visit of a
        robot that only waits here would leave the others heading for where
        the operator used to be.  (The walk itself waits for the echo, see
        :meth:`_announce`.)"""
        st = self.states.get(src)
        return src in self.desk.ring and st is not None and any(e.kind == "meet" for e in st.plan)

    # -- the human's actions (scripted in simulation, services in ROS) -------------------
    def confirm_task(self, task_id: int, duration_s: Optional[float] = None) -> bool:
        return self.desk.confirm_task(task_id, duration_s)

    def set_task_duration(self, task_id: int, duration_s: float) -> bool:
        return self.desk.set_task_duration(task_id, duration_s)

    def declare_done(self, task_id: int) -> bool:
        return self.desk.declare_done(task_id)

    def reject_task(self, task_id: int, reason: str = "rejected by the operator") -> bool:
        return self.desk.reject_task(task_id, reason)

    def unservable_reason(self, task_id: int) -> Optional[str]:
        return self.desk.unservable_reason(task_id)

    # -- movement (III-B3) ----------------------------------------------------------
    def _follow_fleet(self) -> None:
        pts = [st.point for st in self.states.values() if st.name != OPERATOR]
        if not pts:
            return
        centre = tuple(np.mean(np.array(pts, dtype=float), axis=0))
        if distance(centre, self.here) < self.config.operator_step_m:
            self._follow_frontiers()
            return
        nav = self.knowledge.nav(self.now, force=True)
        field = nav.field(self.here)
        if field is None:
            return
        # Walk toward the known robot position nearest the centre (it lies on
        # the known map, the centre may not).
        goal_robot = min(pts, key=lambda p: distance(p, centre))
        path = field.path_to(goal_robot)
        if not path:
            return
        self._announce(_point_along(path, self.config.operator_step_m))

    def _follow_frontiers(self) -> None:
        """The fleet is around us but every frontier of our map lies beyond
        a round trip of T_h (with the travel-time slack): the meeting plans
        (eq. 5, meetings within t_ij + T^_h) then fit no frontier and the
        robots only meet here again and again.  Walk up to
        ``operator_step_m`` toward the nearest frontier (III-B3 (II), the
        main exploration direction; not in the paper's words)."""
        frontiers = self.knowledge.frontiers(self.now)
        if not frontiers:
            return
        field = self.knowledge.nav(self.now).field(self.here)
        if field is None:
            return
        d = field.distances_to(np.array([f.goal for f in frontiers], dtype=float))
        if not np.isfinite(d).any():
            return
        c = self.config
        round_trip_m = 0.5 * c.return_latency_s * c.robot_speed_mps / c.nav_slack
        k = int(np.argmin(d))
        if d[k] <= round_trip_m:
            return
        path = field.path_to(tuple(frontiers[k].goal))
        if path:
            self._announce(_point_along(path, c.operator_step_m))

    def is_walking(self) -> bool:
        """Whether we have a target we have not reached (more than 0.5 m away):
        the desk then plans chains from the target, not from here."""
        return distance(self.here, self.target) > 0.5

    def set_target(self, target: Point, link_to: Optional[Point] = None) -> bool:
        """Walk to ``target`` now (the operator's "move" action; also the rviz
        goal, and the desk's walks along a relay topology, which give the
        place of the chain member next to the operator as ``link_to``)."""
        target = (float(target[0]), float(target[1]))
        if not all(math.isfinite(v) for v in target):
            return False   # the rviz goal or the move service passed NaN or inf
        self._walk_link_to = None if link_to is None else (float(link_to[0]), float(link_to[1]))
        self.target = target
        self.state = OperatorState(self.here, target, self.now)
        self._pending_walk = target
        self._announced = None
        return True

    def _drop_announcement_for_chains(self) -> None:
        """A chain planned from where we stand (or standing) while a walk of
        our own was told but not yet begun: the walk would stretch its top
        link, so stay, and tell the robots so from now on (the newest
        operator state wins; robots that heard the walk look here too)."""
        if self._announced is None or not self.desk.standing_chains():
            return
        self._announced = None
        # A walk already under way goes on (the announcement never moved self.target).
        self.state = OperatorState(self.here, self.target, self.now)
        self.log.add(self.now, "operator_announce_dropped")

    def _announce(self, target: Point) -> None:
        """A walk of our own choosing (III-B3 (II)): tell ``target`` in our
        answers, but start walking only once a robot's data echoes it (see
        :meth:`_absorb`; not in the paper).  A robot passing by may leave
        before our answer reaches it; a soak run lost the operator for good
        when it walked away on such a visit.  Until the echo we stay where
        we stood, where robots that heard the target but miss us look too
        (:meth:`FlyKitesRobot._search_operator`).  An announcement nobody
        echoed for T_h is replaced by the next one."""
        target = (float(target[0]), float(target[1]))
        # self.target (where the desk plans chains from) moves only with the
        # walk: until then we stand where the walk under way ends (here when
        # we stand), so that is the point we tell.  Telling where we were
        # sent the fleet 5.3 m wide of an operator that announced in
        # mid-walk and then waited at its walk's end for an echo that never
        # came (emporium, seed 4, operator_step_m 24: nobody found it from
        # 1344 s to the 6000 s limit).
        self.state = OperatorState(self.target, target, self.now)
        self._announced = target
        self.log.add(self.now, "operator_announce", target=target)

    def _walk(self) -> List:
        target = self._pending_walk
        if target is None:
            return []
        self._pending_walk = None
        self.log.add(self.now, "operator_move", target=target)
        action = self.driver.go(self.here, target, self.now)
        if action is None:
            # A place planned on the map (a chain's, or a re-planned one) may
            # lie just off our navigation graph: hold the nearest place we
            # can reach, as a relay does (RelayRole._relay_move).  Else,
            # on soak run cave_fingers 10, the operator stayed 4.5 m from a
            # task robot, a link that came and went, under a chain re-planned
            # for 3.5 m.  Not in the paper.  Of such places, one that keeps
            # the link to the chain's top member (base.keeps_links) comes
            # first: the nearest one, 0.21 m off, had no line of sight to the
            # last relay 2.3 m away, and the chain never stood (the same map
            # and seed with speed_spread 0.05: its relay gave up 960 s after
            # reaching its anchor).
            prefer = None
            if self._walk_link_to is not None:
                linked = self.knowledge.link_test()
                top = self._walk_link_to
                prefer = lambda place: keeps_links(place, target, (top,), linked)    # noqa: E731
            alt = self.driver.nearest_reachable(self.here, target, self.now, prefer=prefer)
            action = self.driver.go(self.here, alt, self.now) if alt is not None else None
            if action is None:
                self.target = self.here
                self.state = OperatorState(self.here, self.here, self.now)
                return []
            self.log.add(self.now, "operator_place_moved", planned=target, held=alt)
            self.target = alt
            self.state = OperatorState(self.here, alt, self.now)
        return [action]


def _point_along(path, max_m: float) -> Point:
    """The point ``max_m`` metres along a polyline (or its end)."""
    left = max_m
    for a, b in zip(path[:-1], path[1:]):
        seg = distance(a, b)
        if seg >= left:
            f = left / seg if seg > 0 else 0.0
            return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
        left -= seg
    return tuple(path[-1])
