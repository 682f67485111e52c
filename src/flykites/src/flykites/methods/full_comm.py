"""``full-comm``: the reference explorer without the communication limit.

All robots and the operator share one map instantly (one
:class:`SharedBoard` that every agent writes its scans into), and frontiers
are handed out greedily by travel time: an idle robot takes the reachable
frontier it can reach soonest that no other robot has claimed.  It tells how
much the 5 m line-of-sight limit costs the real method.  It serves no
assistance task (it has no chain to form); tasks it meets are only counted.
"""

import math
from typing import Dict, Tuple

import numpy as np

from ..agents.base import Driver, EventLog, MapKnowledge, ScannedGoals, distance
from ..agents.interface import MissionSetup, NavStatus, Observation, Stop
from ..config import Config

Point = Tuple[float, float]


class SharedBoard:
    """The instantly shared map and the frontier claims of the fleet."""

    def __init__(self, setup: MissionSetup, config: Config) -> None:
        # The graph is rebuilt at most every 2 s of mission time: robots decide
        # often, and a 2 s old graph only misses the newest cells.
        self.knowledge = MapKnowledge(setup, config, min_rebuild_s=2.0)
        self.claims: Dict[str, Point] = {}


class FullCommRobot:
    """A robot of the full-communication reference method."""

    def __init__(self, name: str, setup: MissionSetup, config: Config, board: SharedBoard) -> None:
        self.name = name
        self.setup = setup
        self.config = config
        self.board = board
        self.driver = Driver(board.knowledge, config.robot_speed_mps)
        self.log = EventLog(name)
        self.next_check_s = 0.0
        self.idle = False
        self.scanned = ScannedGoals()   # frontier goals reached and scanned from

    def known_map(self) -> np.ndarray:
        return self.board.knowledge.data

    def drain_events(self):
        return self.log.drain()

    def step(self, obs: Observation):
        knowledge = self.board.knowledge
        knowledge.apply(obs.scan)
        for det in obs.detections:
            self.log.add(obs.time_s, "task_discovered", task_id=det.task_id)
        here = obs.pose.xy
        goal = self.driver.goal
        self.scanned.note(obs.nav, goal, here)
        need = (goal is None or obs.nav in (NavStatus.SUCCEEDED, NavStatus.FAILED, NavStatus.IDLE))
        if not need and obs.time_s >= self.next_check_s:
            # Re-check now and then whether the frontier we drive to still exists.
            self.next_check_s = obs.time_s + 2.0
            knowledge.frontiers(obs.time_s)
            need = not knowledge.is_frontier_goal(goal, radius_m=1.5)
        if not need:
            return []
        return self._choose(here, obs.time_s)

    def _choose(self, here: Point, now_s: float):
        knowledge = self.board.knowledge
        self.board.claims.pop(self.name, None)
        frontiers = self.scanned.unscanned(knowledge.frontiers(now_s))
        nav = knowledge.nav(now_s)
        field = nav.field(here)
        if not frontiers or field is None:
            self.driver.goal = None
            return [Stop()] if not self.idle else []
        goals = np.array([f.goal for f in frontiers], dtype=float)
        dist = field.distances_to(goals)
        claimed = list(self.board.claims.values())
        order = np.lexsort((-np.array([f.gain for f in frontiers]), dist))
        for index in order:
            if not math.isfinite(dist[index]):
                break
            goal = tuple(goals[index])
            if any(distance(goal, c) < 2.0 for c in claimed):
                continue
            action = self.driver.go(here, goal, now_s)
            if action is not None:
                self.board.claims[self.name] = goal
                self.idle = False
                return [action]
        # Every reachable frontier is claimed: help with the nearest one anyway.
        for index in order:
            if math.isfinite(dist[index]):
                action = self.driver.go(here, tuple(goals[index]), now_s)
                if action is not None:
                    self.idle = False
                    return [action]
        self.driver.goal = None
        self.idle = True
        return [Stop()]


class FullCommOperator:
    """The operator of ``full-comm``: static, and its map is the shared one."""

    def __init__(self, name: str, setup: MissionSetup, config: Config, board: SharedBoard) -> None:
        self.name = name
        self.board = board
        self.log = EventLog(name)

    def known_map(self) -> np.ndarray:
        return self.board.knowledge.data

    def drain_events(self):
        return self.log.drain()

    def step(self, obs: Observation):
        return []


def build_full_comm(setup: MissionSetup, config: Config, operator_name: str):
    """Agents of the ``full-comm`` method: name -> agent."""
    board = SharedBoard(setup, config)
    agents = {name: FullCommRobot(name, setup, config, board) for name in setup.robots}
    agents[operator_name] = FullCommOperator(operator_name, setup, config, board)
    return agents
