"""The embedded simulator: one process, a fixed time step, deterministic.

The engine owns the clock and the ground truth.  Each step it

1. moves every body along the path its agent asked for (speed x dt),
2. ray-casts a scan for each robot that moved far enough (the stand-in for
   gmapping with perfect localisation) and checks task detections,
3. computes which pairs the communication model links and delivers the
   packets sent in the previous step to linked receivers only,
4. calls ``agent.step(observation)`` for every agent in a fixed order, and
   applies the returned actions,
5. lets the recorder and the task monitor look at the true state.

Nothing here decides anything for an agent; agents only see their
:class:`~flykites.agents.interface.Observation`.
"""

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from ..agents.interface import (OPERATOR, Agent, MapPatch, NavigateTo, NavStatus, Observation,
                                Packet, Pose, Send, Stop, TaskDetection)
from ..comm import LinkModel
from ..config import Config
from ..mapping import apply_patch
from ..sensing import RangeSensor, visible_from
from .radio import Radio

Point = Tuple[float, float]


# Second entry of the speed draw's seed: a random stream of its own (config speed_spread).
SPEED_STREAM = 1


def speed_factors(robots: Sequence[str], seed: int, spread: float) -> Dict[str, float]:
    """name -> factor on the nominal speed of each robot's true speed.

    Not in the paper (config ``speed_spread``, 0 = off: every factor is 1).
    The seed otherwise moves only the start spots, and on the cave the first
    meeting gathers the robots with the same merged map whatever the spots
    (seeds 0-49, no tasks: 28 different missions); robots of slightly
    different true speeds stay apart.  Factors are uniform in
    ``[1 - spread, 1 + spread]``, drawn in ``robots`` order from a stream of
    their own, so the engine's other random draws stay as they were.
    """
    if spread <= 0.0:
        return {name: 1.0 for name in robots}
    draw = np.random.default_rng([seed, SPEED_STREAM])
    return {name: 1.0 + spread * float(draw.uniform(-1.0, 1.0)) for name in robots}


@dataclass
class Body:
    """The true physical state of one agent (only the engine sees it)."""

    name: str
    x: float
    y: float
    speed: float
    is_robot: bool
    yaw: float = 0.0
    path: List[Point] = field(default_factory=list)
    nav: NavStatus = NavStatus.IDLE
    since_scan_m: float = float("inf")
    odometer_m: float = 0.0
    alive: bool = True
    stuck_until_s: float = -1.0

    @property
    def xy(self) -> Point:
        return (self.x, self.y)

    def advance(self, dt: float, now_s: float) -> float:
        """Move along ``path`` for ``dt`` seconds; returns metres travelled."""
        if self.nav != NavStatus.ACTIVE or not self.alive or now_s < self.stuck_until_s:
            return 0.0
        budget = self.speed * dt
        moved = 0.0
        while self.path and budget > 1e-9:
            tx, ty = self.path[0]
            dx, dy = tx - self.x, ty - self.y
            dist = math.hypot(dx, dy)
            if dist <= budget:
                self.x, self.y = tx, ty
                budget -= dist
                moved += dist
                self.path.pop(0)
            else:
                self.x += dx / dist * budget
                self.y += dy / dist * budget
                moved += budget
                budget = 0.0
            if dist > 1e-9:
                self.yaw = math.atan2(dy, dx)
        if not self.path:
            self.nav = NavStatus.SUCCEEDED
        self.odometer_m += moved
        self.since_scan_m += moved
        return moved


def claim_sightings(truth, name: str, xy: Point, tasks: Sequence[Tuple[int, Point]],
                    owner: Dict[int, str], range_m: float) -> List[TaskDetection]:
    """The tasks robot ``name`` at ``xy`` sees first (line of sight within
    ``range_m``); they bind to it, becoming i_k (eq. 2), and are recorded in
    ``owner`` (task id -> robot), which this updates in place."""
    unseen = [(tid, p) for tid, p in tasks if tid not in owner]
    if not unseen:
        return []
    seen = visible_from(truth, xy, np.array([p for _, p in unseen], dtype=float), range_m)
    found = []
    for (tid, p), ok in zip(unseen, seen):
        if ok:
            owner[tid] = name
            found.append(TaskDetection(tid, (float(p[0]), float(p[1]))))
    return found


def initial_bodies(order: Sequence[str], starts: Dict[str, Point], config: Config,
                   seed: int) -> Dict[str, Body]:
    """name -> :class:`Body` at its start (m), in ``order``: robots at their
    true speeds (:func:`speed_factors`), the operator at its walking speed.
    The embedded engine and the ROS stand-in make their bodies here."""
    factors = speed_factors([n for n in order if n != OPERATOR], seed, config.speed_spread)
    bodies: Dict[str, Body] = {}
    for name in order:
        robot = name != OPERATOR
        speed = config.robot_speed_mps * factors[name] if robot else config.operator_speed_mps
        bodies[name] = Body(name, float(starts[name][0]), float(starts[name][1]), speed, robot)
    return bodies


class Engine:
    """Runs agents against a ground-truth world.

    Args:
        truth: ground-truth grid (FREE/OCCUPIED).
        agents: name -> agent object, robots named ``robot_i`` and one ``operator``.
        starts: name -> start position (m).
        config: mission parameters.
        link_model: the communication model of Def. 1.
        tasks: (task_id, location) of the assistance tasks placed in the world.
        rng_seed: seed of every random choice the engine makes (message loss etc.).
    """

    def __init__(self, truth, agents: Dict[str, Agent], starts: Dict[str, Point], config: Config,
                 link_model: LinkModel, tasks: Sequence[Tuple[int, Point]] = (),
                 rng_seed: int = 0) -> None:
        self.truth = truth
        self.config = config
        self.agents = agents
        self.order = sorted(agents, key=_agent_order)
        self.bodies: Dict[str, Body] = initial_bodies(self.order, starts, config, rng_seed)
        self.sensor = RangeSensor(truth, config.sensor_range_m)
        self.rng = np.random.default_rng(rng_seed)
        self.radio = Radio(link_model, self.rng)
        self.tasks = list(tasks)
        self.task_owner: Dict[int, str] = {}
        self.union_map = np.full(truth.data.shape, -1, dtype=np.int8)
        self.time_s = 0.0
        self.steps = 0
        self.pending: Dict[str, List[Packet]] = {name: [] for name in self.order}
        self.links: Set[Tuple[str, str]] = set()
        self.observers: List[Callable[["Engine"], None]] = []
        self.timing = {"sense_s": 0.0, "radio_s": 0.0, "agents_s": 0.0, "move_s": 0.0}
        self.off_map_moves = 0

    # -- the loop -----------------------------------------------------------------
    def step(self) -> None:
        cfg = self.config
        dt = cfg.dt_s
        t0 = time.perf_counter()
        if self.steps > 0:
            self.time_s += dt
            for body in self.bodies.values():
                body.advance(dt, self.time_s)
        t1 = time.perf_counter()
        scans: Dict[str, Optional[MapPatch]] = {}
        detections: Dict[str, List[TaskDetection]] = {}
        for name in self.order:
            body = self.bodies[name]
            if not body.is_robot or not body.alive:
                continue
            if body.since_scan_m >= cfg.scan_interval_m or body.nav == NavStatus.SUCCEEDED and body.since_scan_m > 0.05:
                patch = self.sensor.scan(body.xy)
                apply_patch(self.union_map, patch)
                scans[name] = patch
                body.since_scan_m = 0.0
                found = self._detect_tasks(name, body)
                if found:
                    detections[name] = found
        t2 = time.perf_counter()
        positions = {n: b.xy for n, b in self.bodies.items() if b.alive}
        self.links = self.radio.update_links(positions)
        inboxes = self.radio.deliver(self.pending, self.links)
        neighbours = self.radio.neighbours(self.links)
        self.pending = {name: [] for name in self.order}
        t3 = time.perf_counter()
        for name in self.order:
            body = self.bodies[name]
            if not body.alive:
                continue
            obs = Observation(time_s=self.time_s, pose=Pose(body.x, body.y, body.yaw), nav=body.nav,
                              scan=scans.get(name), inbox=inboxes.get(name, []),
                              neighbours=frozenset(neighbours.get(name, ())),
                              detections=detections.get(name, []))
            for action in self.agents[name].step(obs):
                self._apply(name, body, action)
        t4 = time.perf_counter()
        for observer in self.observers:
            observer(self)
        self.steps += 1
        self.timing["move_s"] += t1 - t0
        self.timing["sense_s"] += t2 - t1
        self.timing["radio_s"] += t3 - t2
        self.timing["agents_s"] += t4 - t3

    def _apply(self, name: str, body: Body, action) -> None:
        if isinstance(action, Send):
            packet = action.packet
            packet.sent_s = self.time_s
            self.pending[name].append(packet)
        elif isinstance(action, NavigateTo):
            path = [tuple(p) for p in action.path]
            # Drop leading waypoints the body already stands on.
            while path and math.hypot(path[0][0] - body.x, path[0][1] - body.y) < 1e-6:
                path.pop(0)
            body.path = path
            body.nav = NavStatus.ACTIVE if path else NavStatus.SUCCEEDED
        elif isinstance(action, Stop):
            body.path = []
            body.nav = NavStatus.IDLE

    def _detect_tasks(self, name: str, body: Body) -> List[TaskDetection]:
        return claim_sightings(self.truth, name, body.xy, self.tasks, self.task_owner,
                               self.config.task_visibility_m)

    # -- helpers for observers and faults ------------------------------------------
    def kill(self, name: str) -> None:
        """A permanent failure: the body stops moving and its radio goes silent."""
        self.bodies[name].alive = False
        self.bodies[name].nav = NavStatus.FAILED

    def positions(self) -> Dict[str, Point]:
        return {n: b.xy for n, b in self.bodies.items()}


def _agent_order(name: str) -> Tuple[int, int]:
    if name == OPERATOR:
        return (1, 0)
    return (0, int(name.rsplit("_", 1)[1]))
