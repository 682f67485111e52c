"""Checks assistance tasks against Def. 2 from the true state, every step.

A task phi_k counts as accomplished only when its robot i_k stands at p_k and
an unbroken chain of linked agents joins i_k to the operator for T_k seconds
(the task's ``duration_s``), measured on the true positions with the
communication model.  A break is recorded and the clock restarts.  Nothing is
assumed from what the agents believe.
"""

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Set, Tuple

from ..agents.interface import OPERATOR
from ..agents.lost_robots import is_provisional
from ..config import Config
from ..world.tasks import TaskSpec

AT_TASK_M = 0.6   # i_k "is at p_k" within this distance (a goal tolerance of move_base size)


@dataclass
class TaskTruth:
    spec: TaskSpec
    robot: Optional[str] = None
    discovered_s: Optional[float] = None
    hold_start_s: Optional[float] = None
    chain_ready_s: Optional[float] = None
    completed_s: Optional[float] = None
    breaks: int = 0
    chain: Tuple[str, ...] = ()
    finished_unserved: bool = False


DEAD_TASK_ROBOT = "its robot died before it was served"


class TaskMonitor:
    def __init__(self, tasks: Sequence[TaskSpec], link_model, config: Config) -> None:
        self.tasks: Dict[int, TaskTruth] = {t.id: TaskTruth(t) for t in tasks}
        self.link_model = link_model
        self.config = config
        self.unservable: Dict[int, str] = {}

    def __call__(self, engine) -> None:
        positions = {n: (b.x, b.y) for n, b in engine.bodies.items() if b.alive}
        self.observe(engine.time_s, positions, engine.task_owner, engine.links)

    def observe(self, now: float, positions: Dict[str, Tuple[float, float]], owners: Dict[int, str],
                links, seen_s: Optional[Dict[int, float]] = None) -> None:
        """Advance every task's Def. 2 clock by one observation of the truth.

        Args:
            now: mission time [s].
            positions: true (x, y) [m] of every living agent (a dead one is absent).
            owners: task id -> the robot that saw it first (i_k).
            links: the linked pairs (a, b) of agent names at ``now``.
            seen_s: task id -> when its owner saw it [s], where known
                (default ``now``: the embedded engine binds a task in the step).
        """
        graph = None
        for tid, truth in self.tasks.items():
            if truth.completed_s is not None:
                continue
            if truth.robot is None and tid in owners:
                truth.robot = owners[tid]
                truth.discovered_s = (seen_s or {}).get(tid, now)
            if truth.robot is None:
                continue
            here = positions.get(truth.robot)
            p = truth.spec.location
            at_task = here is not None and ((here[0] - p[0]) ** 2 + (here[1] - p[1]) ** 2) ** 0.5 <= AT_TASK_M
            chain: Optional[List[str]] = None
            if at_task:
                if graph is None:
                    graph = _adjacency(links)
                chain = _shortest_chain(graph, truth.robot, OPERATOR)
            if chain is not None:
                if truth.hold_start_s is None:
                    truth.hold_start_s = now
                    truth.chain = tuple(chain)
                if now - truth.hold_start_s + 1e-9 >= truth.spec.duration_s:
                    truth.completed_s = now
                    truth.chain_ready_s = truth.hold_start_s
            elif truth.hold_start_s is not None:
                truth.breaks += 1
                truth.hold_start_s = None

    def mark_unservable(self, task_id: int, reason: str) -> None:
        if task_id in self.tasks and self.tasks[task_id].completed_s is None:
            self.unservable[task_id] = reason

    def all_finished(self, engine) -> bool:
        """Every task is accomplished, or was reported unservable by the
        operator, or is moot because its robot died; or the method serves
        no tasks at all.  A task given up because its robot was presumed
        lost is not finished while that robot lives: the operator reopens it
        when the robot is heard of (sep, cave seed 0: the task robot gave its
        wait up 21 s before its chain's decision could reach it, and the
        mission ended while it was on its way home)."""
        if not getattr(engine.agents.get(OPERATOR), "serves_tasks", False):
            return True
        finished = True
        for tid, truth in self.tasks.items():
            if truth.completed_s is not None:
                continue
            reason = self.reason_not_served(tid, engine)
            if reason:
                self.unservable[tid] = reason
                if reason != DEAD_TASK_ROBOT and is_provisional(reason) and self._body(tid, engine) is not None:
                    finished = False   # its robot lives: the task may reopen (the reason stays on record)
                continue
            self.unservable.pop(tid, None)     # the operator opened it again
            return False
        return finished

    def _body(self, task_id: int, engine):
        robot = self.tasks[task_id].robot
        return getattr(engine, "bodies", {}).get(robot) if robot is not None else None

    def reason_not_served(self, task_id: int, engine) -> Optional[str]:
        """Why open task ``task_id`` is not being served: its robot died
        (:data:`DEAD_TASK_ROBOT`: nobody needs it any more, and the operator
        may never hear of it), else the operator's reason (rejected,
        unservable, its robot presumed lost), else None."""
        body = self._body(task_id, engine)
        if body is not None and not body.alive:
            return DEAD_TASK_ROBOT
        ask = getattr(engine.agents.get(OPERATOR), "unservable_reason", None)
        return ask(task_id) if ask is not None else None

    def unserved_reasons(self, engine) -> Dict[int, str]:
        """:meth:`reason_not_served` of every task not accomplished, for the
        end of a mission.  :meth:`all_finished` records reasons only while it
        checks whether the mission is over (once the operator holds the map,
        and only up to the first open task), so a mission that ran to its
        time limit would report a task whose robot died as merely "not served".
        Tasks without a reason are left out."""
        reasons = {tid: self.reason_not_served(tid, engine) for tid, truth in self.tasks.items()
                   if truth.completed_s is None}
        return {tid: r for tid, r in reasons.items() if r}


def _adjacency(links) -> Dict[str, Set[str]]:
    graph: Dict[str, Set[str]] = {}
    for a, b in links:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set()).add(a)
    return graph


def _shortest_chain(graph: Dict[str, Set[str]], src: str, dst: str) -> Optional[List[str]]:
    """Breadth-first chain of linked agents from ``src`` to ``dst`` (eq. 3)."""
    if src == dst:
        return [src]
    parent = {src: ""}
    frontier = [src]
    while frontier:
        nxt = []
        for node in frontier:
            for other in sorted(graph.get(node, ())):
                if other in parent:
                    continue
                parent[other] = node
                if other == dst:
                    chain = [dst]
                    while chain[-1] != src:
                        chain.append(parent[chain[-1]])
                    return chain[::-1]
                nxt.append(other)
        frontier = nxt
    return None
