"""Relay mode on a small world: tasks served through chains, the baselines'
defining behaviour, and Def. 2 checked from the true state."""

import numpy as np
import pytest

from flykites.agents.interface import OPERATOR
from flykites.config import Config
from flykites.sim.mission import run_mission
from flykites.sim.task_monitor import TaskMonitor
from flykites.world.tasks import TaskSpec

TASKS = [TaskSpec(1, (17.0, 5.0), 2.0, 40.0), TaskSpec(2, (10.0, 10.2), 1.0, 30.0)]


@pytest.fixture(scope="module")
def runs(rooms_world_module):
    out = {}
    for method in ("flykites", "sep", "op-dm", "op-sta", "no-dt"):
        out[method] = run_mission(rooms_world_module, method=method, robots=3, seed=0, tasks=TASKS,
                                  time_limit_s=2500)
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


def test_ring_is_consistent_after_the_transitions(runs):
    """Robots back in spread mode agree pairwise on their ring neighbours."""
    agents = runs["flykites"].engine.agents
    robots = [a for n, a in agents.items() if n != OPERATOR and a.role is None and a.pred and a.succ]
    pairs = 0
    for a in robots:
        # A neighbour still holding a role is not back yet: the operator re-inserts it when released.
        if agents[a.succ].role is None:
            assert agents[a.succ].pred == a.name or not agents[a.succ].pred
            pairs += 1
        if agents[a.pred].role is None:
            assert agents[a.pred].succ == a.name or not agents[a.pred].succ
            pairs += 1
    served = runs["flykites"].metrics["tasks"]
    assert pairs or any(t["completed_s"] == runs["flykites"].metrics["finish_time_s"] for t in served)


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


def test_no_dt_never_goes_relay_to_relay(runs):
    events = runs["no-dt"].trace.events
    assert not [ev for ev in events if ev.kind == "direct_transition"]
    assert not [ev for ev in events if ev.kind == "relay_role" and ev.get("direct")]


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
