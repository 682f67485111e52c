"""Relay mode on a small world: tasks served through chains, the baselines'
defining behaviour, and Def. 2 checked from the true state."""

import bisect
from typing import Dict, List, Tuple

import numpy as np
import pytest

from flykites.agents.interface import OPERATOR
from flykites.config import Config
from flykites.sim.mission import run_mission
from flykites.sim.task_monitor import TaskMonitor
from flykites.world.tasks import TaskSpec

TASKS = [TaskSpec(1, (17.0, 5.0), 2.0, 40.0), TaskSpec(2, (10.0, 10.2), 1.0, 30.0)]


class RingWatch:
    """Per-step record of every robot's ring state (role held, pred, succ),
    read after the mission at the step of an event."""

    def __init__(self) -> None:
        self.times: List[float] = []
        self.states: List[Dict[str, Tuple[bool, str, str]]] = []

    def __call__(self, engine) -> None:
        self.times.append(engine.time_s)
        self.states.append({n: (a.role is not None, a.pred, a.succ) for n, a in engine.agents.items()
                            if n != OPERATOR})

    def at(self, time_s: float) -> Dict[str, Tuple[bool, str, str]]:
        """The state after the step in which an event stamped ``time_s`` was logged."""
        return self.states[bisect.bisect_left(self.times, time_s - 1e-9)]


@pytest.fixture(scope="module")
def ring_watch() -> RingWatch:
    return RingWatch()


@pytest.fixture(scope="module")
def runs(rooms_world_module, ring_watch):
    out = {}
    for method in ("flykites", "sep", "op-dm", "op-sta", "no-dt"):
        out[method] = run_mission(rooms_world_module, method=method, robots=3, seed=0, tasks=TASKS,
                                  time_limit_s=2500, on_step=ring_watch if method == "flykites" else None)
    return out


def test_both_tasks_done_and_operator_has_the_map(runs):
    m = runs["flykites"].metrics
    assert m["task_completion_pct"] == 100.0
    assert m["operator_coverage"] >= 0.99
    assert m["finish_time_s"] is not None and m["avg_task_latency_s"] > 0
    for task in m["tasks"]:
        # Def. 2: the chain held for the whole T_k, measured on the true positions.
        assert task["completed_s"] - task["chain_ready_s"] >= task["duration_s"] - 1e-6
        assert task["discovered_s"] <= task["received_s"] <= task["confirmed_s"] <= task["chain_ready_s"]
        assert task["chain"][0] == task["robot"] and task["chain"][-1] == OPERATOR


def test_chain_anchors_are_linked_on_the_truth(runs):
    """Every completed chain is made of links of the communication model."""
    result = runs["flykites"]
    model = result.engine.radio.model
    for ev in result.trace.events:
        if ev.kind == "task_assigned":
            anchors = [tuple(a) for a in ev.get("anchors")]
            for a, b in zip(anchors[:-1], anchors[1:]):
                assert model.linked(a, b), (ev.get("task_id"), a, b)


def test_relay_planning_calls_are_timed(runs):
    """Every assignment made was preceded by a timed topology and a timed assignment call."""
    result = runs["flykites"]
    events = result.trace.events
    calls = [e for e in events if e.kind == "relay_planner_call"]
    assigned = [e for e in events if e.kind == "task_assigned"]
    assert assigned
    for stage in ("topology", "assignment"):
        ms = [e.get("wall_ms") for e in calls if e.get("stage") == stage]
        assert len(ms) >= len(assigned) and all(v > 0 for v in ms)
    m = result.metrics
    assert m["relay_planner_calls"] == len(calls)
    assert 0 < m["assignment_ms_p50"] <= m["assignment_ms_p95"] <= m["assignment_ms_max"]
    assert 0 < m["assignment_solve_ms_max"] <= m["assignment_ms_max"]     # the LBAP is part of the call
    assert 0 < m["topology_ms_p50"] <= m["topology_ms_p95"] <= m["topology_ms_max"]


def test_ring_is_consistent_after_the_transitions(runs, ring_watch):
    """Two robots in spread mode meet as ring neighbours that agree on it:
    the planner's succ is its partner, whose pred is the planner.  Checked
    at every such meeting, the ones at which robots released from a chain
    are back in the ring (III-C2, ``task_rejoined``) among them."""
    events = runs["flykites"].trace.events
    checked: List[Tuple[float, str]] = []
    for ev in events:
        if ev.kind != "meeting":
            continue
        state = ring_watch.at(ev.time_s)
        planner, partner = ev.agent, ev.get("partner")
        if state[planner][0] or state[partner][0]:
            continue                     # one of them holds a relay role (a handover meeting)
        assert state[planner][2] == partner and state[partner][1] == planner, (ev.time_s, planner, partner, state)
        checked += [(ev.time_s, planner), (ev.time_s, partner)]
    assert len(checked) >= 4
    # Every robot back in the ring was checked at its rejoining meeting (the
    # partner logs it one step later, when the agreement reaches it).
    dt = runs["flykites"].engine.config.dt_s
    rejoined = [(ev.time_s, ev.agent) for ev in events if ev.kind == "task_rejoined"]
    assert rejoined
    for t, robot in rejoined:
        assert any(name == robot and t - dt - 1e-9 <= m <= t for m, name in checked), (t, robot)


def test_sep_serves_no_task_before_exploration_ends(runs):
    m = runs["sep"].metrics
    explored = m["exploration_time_s"]
    assert explored is not None
    assigned = [ev.time_s for ev in runs["sep"].trace.events if ev.kind == "task_assigned"]
    assert assigned and min(assigned) >= explored


def test_op_sta_operator_never_moves_and_reports_why(runs):
    result = runs["op-sta"]
    k = result.trace.names.index(OPERATOR)
    track = result.trace.positions_array()[:, k, :]
    assert np.allclose(track, track[0])
    for task in result.metrics["tasks"]:
        if task["completed_s"] is None:
            assert "relay" in task["unservable_reason"]


def test_op_dm_forms_no_chain(runs):
    assigned = [ev for ev in runs["op-dm"].trace.events if ev.kind == "task_assigned"]
    assert assigned and all(ev.get("relays") == 0 for ev in assigned)
    assert runs["op-dm"].metrics["task_completion_pct"] == 100.0


@pytest.fixture(scope="module")
def dt_runs(rooms_world_module):
    """Seed 1: the first task ends while the second one waits, so FlyKites'
    operator sends its chain straight on (III-D)."""
    return {method: run_mission(rooms_world_module, method=method, robots=3, seed=1, tasks=TASKS, time_limit_s=2500)
            for method in ("flykites", "no-dt")}


def _roles_at_release(events) -> List[Tuple[str, float, int]]:
    """(robot, time, task) of every relay role taken in the step its robot was released from another."""
    released = {(ev.agent, ev.time_s) for ev in events if ev.kind == "task_released"}
    return [(ev.agent, ev.time_s, ev.get("task_id")) for ev in events
            if ev.kind == "relay_role" and (ev.agent, ev.time_s) in released]


def test_flykites_goes_relay_to_relay_on_this_mission(dt_runs):
    """The premise of the no-dt check below: here FlyKites makes a direct
    transition, and the chain's robots take the new roles as they are released."""
    events = dt_runs["flykites"].trace.events
    direct = [ev.get("task_id") for ev in events if ev.kind == "direct_transition"]
    assert direct
    moved = _roles_at_release(events)
    assert moved and {task for _, _, task in moved} <= set(direct)
    assert dt_runs["flykites"].metrics["task_completion_pct"] == 100.0


def test_no_dt_never_goes_relay_to_relay(dt_runs):
    """The same mission without direct transitions: none is made."""
    events = dt_runs["no-dt"].trace.events
    assert not [ev for ev in events if ev.kind == "direct_transition"]
    assert not [ev for ev in events if ev.kind == "relay_role" and ev.get("direct")]
    assert dt_runs["no-dt"].metrics["task_completion_pct"] == 100.0


def test_a_direct_transition_is_logged_as_direct_by_its_robots(dt_runs):
    """A robot that takes its next role as its last one ends logs the role as direct."""
    events = dt_runs["flykites"].trace.events
    moved = {(robot, t) for robot, t, _ in _roles_at_release(events)}
    assert moved
    for ev in events:
        if ev.kind == "relay_role" and (ev.agent, ev.time_s) in moved:
            assert ev.get("direct"), (ev.agent, ev.time_s)


class _Body:
    def __init__(self, x, y):
        self.x, self.y, self.alive = x, y, True


class _Engine:
    """Just what the task monitor reads: time, bodies, links, task owners."""

    def __init__(self):
        self.time_s = 0.0
        self.bodies = {"robot_1": _Body(5.0, 5.0), "robot_2": _Body(3.0, 5.0), OPERATOR: _Body(1.0, 5.0)}
        self.links = {("robot_1", "robot_2"), (OPERATOR, "robot_2")}
        self.task_owner = {7: "robot_1"}
        self.agents = {}


def test_a_broken_chain_is_not_counted_done_early():
    monitor = TaskMonitor([TaskSpec(7, (5.0, 5.0), 1.0, 10.0)], None, Config())
    engine = _Engine()
    for step in range(40):
        engine.time_s = step * 0.5
        if step == 10:
            engine.links = {("robot_1", "robot_2")}          # the last link drops at t = 5 s
        if step == 12:
            engine.links = {("robot_1", "robot_2"), (OPERATOR, "robot_2")}
        monitor(engine)
    truth = monitor.tasks[7]
    assert truth.breaks == 1
    assert truth.chain_ready_s == 6.0 and truth.completed_s == 16.0   # the 10 s restarted at the repair


def test_flykites_runs_are_reproducible(rooms_world_module):
    a = run_mission(rooms_world_module, method="flykites", robots=3, seed=1, tasks=TASKS[:1], time_limit_s=400)
    b = run_mission(rooms_world_module, method="flykites", robots=3, seed=1, tasks=TASKS[:1], time_limit_s=400)
    assert [(e.time_s, e.agent, e.kind) for e in a.trace.events] == [(e.time_s, e.agent, e.kind)
                                                                     for e in b.trace.events]
