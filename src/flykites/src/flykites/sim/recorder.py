"""Records what happened in a mission: trajectories, coverage, agent events.

The recorder is an engine observer: it reads the true state and the agents'
event logs and maps, and never influences them.
"""

import hashlib
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..agents.interface import OPERATOR, AgentEvent
from ..mapping import coverage


@dataclass
class Trace:
    """Everything a report needs, in plain arrays.

    Attributes:
        names: agent names in recording order.
        times_s: (T,) sample times of ``positions``.
        positions: (T, n_agents, 2) true positions in metres.
        coverage_t: (S,) times of coverage samples; ``fleet_cov`` and
            ``operator_cov`` (S,) fractions of the reachable free area known
            free to the union of robot maps and to the operator.
        events: all agent events, in order.
    """

    names: List[str]
    times_s: List[float] = field(default_factory=list)
    positions: List[np.ndarray] = field(default_factory=list)
    coverage_t: List[float] = field(default_factory=list)
    fleet_cov: List[float] = field(default_factory=list)
    operator_cov: List[float] = field(default_factory=list)
    events: List[AgentEvent] = field(default_factory=list)
    modes: Dict[str, List[Tuple[float, str]]] = field(default_factory=dict)

    def positions_array(self) -> np.ndarray:
        if not self.positions:
            return np.zeros((0, len(self.names), 2))
        return np.stack(self.positions)


def tail_digest(trace: Trace) -> str:
    """Hex digest (16 characters) of the second half of the true trajectories.

    Unless ``speed_spread`` is on, a seed only moves the start spots (and
    draws random faults and tasks), and on the cave the first meeting
    gathers the robots with the same merged scans: two seeds can then become
    one mission within seconds (seeds 4, 16 and 17).  Their first seconds differ, the rest
    does not, so the digest covers the samples from half the mission on (all
    agents, in ``trace.names`` order, to the millimetre): equal digests mean
    the same mission from then on, and with it the same end.
    """
    pos = trace.positions_array()
    times = np.asarray(trace.times_s, dtype=float)
    tail = pos[times >= times[-1] / 2.0] if len(times) else pos
    h = hashlib.sha256(",".join(trace.names).encode())
    h.update(np.round(tail * 1000.0).astype(np.int64).tobytes())
    return h.hexdigest()[:16]


class Recorder:
    """Engine observer that fills a :class:`Trace`.

    Args:
        reachable: bool mask of the reachable free area (the 100 % of coverage).
        sample_interval_s: coverage sampling period.
        position_interval_s: trajectory sampling period.
        coverage_goal: fraction that counts as "explored" (0.99).
    """

    def __init__(self, names: List[str], reachable: np.ndarray, sample_interval_s: float,
                 position_interval_s: float = 1.0, coverage_goal: float = 0.99) -> None:
        self.trace = Trace(names=list(names))
        self.reachable = reachable
        self.sample_interval_s = sample_interval_s
        self.position_interval_s = position_interval_s
        self.coverage_goal = coverage_goal
        self._next_sample = 0.0
        self._next_position = 0.0
        self.exploration_time_s: Optional[float] = None
        self.operator_map_time_s: Optional[float] = None
        self.operator_cov = 0.0
        self.fleet_cov = 0.0

    def __call__(self, engine) -> None:
        now = engine.time_s
        for name in self.trace.names:
            drain = getattr(engine.agents[name], "drain_events", None)
            if drain is not None:
                self.trace.events.extend(drain())
        if now + 1e-9 >= self._next_position:
            self._next_position = now + self.position_interval_s
            self.trace.times_s.append(now)
            self.trace.positions.append(np.array([engine.bodies[n].xy for n in self.trace.names]))
            for name in self.trace.names:
                mode = getattr(engine.agents[name], "mode", None)
                if mode is not None:
                    history = self.trace.modes.setdefault(name, [])
                    if not history or history[-1][1] != mode:
                        history.append((now, mode))
        # Exact first-crossing times need a check every step, but a full-map
        # count is cheap only now and then: sample coarsely, refine near the goal.
        near_goal = self.fleet_cov >= self.coverage_goal - 0.02 or self.operator_cov >= self.coverage_goal - 0.02
        if now + 1e-9 >= self._next_sample or near_goal:
            self._next_sample = now + self.sample_interval_s
            self.sample(engine)

    def sample(self, engine) -> None:
        now = engine.time_s
        self.fleet_cov = coverage(engine.union_map, self.reachable)
        operator = engine.agents.get(OPERATOR)
        op_map = operator.known_map() if operator is not None else None
        self.operator_cov = coverage(op_map, self.reachable) if op_map is not None else 0.0
        self.trace.coverage_t.append(now)
        self.trace.fleet_cov.append(self.fleet_cov)
        self.trace.operator_cov.append(self.operator_cov)
        if self.exploration_time_s is None and self.fleet_cov >= self.coverage_goal:
            self.exploration_time_s = now
        if self.operator_map_time_s is None and self.operator_cov >= self.coverage_goal:
            self.operator_map_time_s = now
