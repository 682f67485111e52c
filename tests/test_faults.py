"""Fault injection (flykites.sim.faults): the schedule file, and each fault's effect
on a short 3-robot mission in the rooms world."""

import dataclasses
import math
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flykites.agents.interface import OPERATOR, NavStatus
from flykites.errors import InputError
from flykites.grid import FREE
from flykites.mapping import reachable_mask
from flykites.sensing import RangeSensor
from flykites.sim.faults import (BlockedPath, FaultInjector, FaultSchedule, LinkFlicker, MessageLoss,
                                 OperatorPostpone, OperatorReject, RobotDeath, Stuck, block_cells,
                                 check_schedule, combine_observers, load_faults, path_hits, random_faults)
from flykites.sim.mission import run_mission
from tests.test_bad_input import _mutate

ROBOTS = 3
Positions = List[Tuple[float, Dict[str, Tuple[float, float]]]]


def _run(world, schedule: FaultSchedule, time_limit_s: float = 400.0, extra=None):
    """A flykites mission with the injector as an engine observer; returns
    (result, injector, [(time, {name: xy})] after every step)."""
    injector = FaultInjector(schedule)
    trail: Positions = []

    def record(engine) -> None:
        trail.append((engine.time_s, {n: b.xy for n, b in engine.bodies.items()}))

    observers = [injector, record] + ([extra] if extra is not None else [])
    result = run_mission(world, method="flykites", robots=ROBOTS, seed=0, time_limit_s=time_limit_s,
                         on_step=combine_observers(*observers))
    return result, injector, trail


def _track(trail: Positions, name: str, t0: float, t1: float = math.inf) -> np.ndarray:
    return np.array([pos[name] for t, pos in trail if t0 <= t <= t1])


# ----------------------------------------------------------------------------- the file

def _write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "faults.yaml"
    path.write_text(text)
    return str(path)


def test_load_every_fault_type(tmp_path):
    path = _write(tmp_path, """# every kind once
faults:
  - {type: robot_death, robot: 3, time_s: 300}
  - {type: stuck, robot: 2, time_s: 500, duration_s: 120}
  - {type: message_loss, p: 0.2}
  - {type: link_flicker, p: 0.1}
  - {type: blocked_path, time_s: 400, at: [4.5, 3], radius_m: 0.5}
  - {type: blocked_path, time_s: 410, at: [5, 3]}
  - {type: operator_reject, task: 2}
  - type: operator_postpone
    task: 3
    delay_s: 120
""")
    sched = load_faults(path)
    assert sched.faults == [RobotDeath(3, 300.0), Stuck(2, 500.0, 120.0), MessageLoss(0.2), LinkFlicker(0.1),
                            BlockedPath(400.0, (4.5, 3.0), 0.5), BlockedPath(410.0, (5.0, 3.0), 0.5),
                            OperatorReject(2), OperatorPostpone(3, 120.0)]
    assert [f.line for f in sched.faults] == [3, 4, 5, 6, 7, 8, 9, 10]
    assert sched.loss_p == 0.2 and sched.flicker_p == 0.1
    assert sched.operator_decision(2) == OperatorReject(2)
    assert sched.operator_decision(3) == OperatorPostpone(3, 120.0)
    assert sched.operator_decision(1) is None
    assert sched.to_dicts()[4] == {"type": "blocked_path", "time_s": 400.0, "at": [4.5, 3.0], "radius_m": 0.5}


def test_empty_fault_files(tmp_path):
    assert load_faults(_write(tmp_path, "")).faults == []
    assert load_faults(_write(tmp_path, "faults: []\n")).faults == []
    assert load_faults(_write(tmp_path, "faults:\n")).faults == []


@pytest.mark.parametrize("text,line,field,words", [
    ("faults:\n  - {type: meteor}\n", 2, "type", "unknown fault type"),
    ("faults:\n  - {robot: 1}\n", 2, "type", "missing"),
    ("faults:\n  - {type: robot_death, robot: 1}\n", 2, "time_s", "missing"),
    ("faults:\n  - type: stuck\n    robot: 1\n    time_s: 5\n", 2, "duration_s", "missing"),
    ("faults:\n  - type: stuck\n    robot: two\n    time_s: 5\n    duration_s: 3\n", 3, "robot", "whole number"),
    ("faults:\n  - {type: robot_death, robot: 1.5, time_s: 1}\n", 2, "robot", "whole number"),
    ("faults:\n  - {type: robot_death, robot: 0, time_s: 1}\n", 2, "robot", "from 1"),
    ("faults:\n  - {type: robot_death, robot: true, time_s: 1}\n", 2, "robot", "whole number"),
    ("faults:\n  - {type: robot_death, robot: 1, time_s: -1}\n", 2, "time_s", ">= 0"),
    ("faults:\n  - {type: robot_death, robot: 1, time_s: soon}\n", 2, "time_s", "number"),
    ("faults:\n  - {type: robot_death, robot: 1, time_s: .inf}\n", 2, "time_s", "number"),
    ("faults:\n\n  - type: stuck\n    robot: 1\n    time_s: 5\n    duration_s: -3\n", 6, "duration_s", "> 0"),
    ("faults:\n  - {type: message_loss, p: 1.2}\n", 2, "p", "[0, 1]"),
    ("faults:\n  - {type: link_flicker, p: -0.1}\n", 2, "p", "[0, 1]"),
    ("faults:\n  - {type: message_loss, p: 0.1}\n  - {type: message_loss, p: 0.2}\n", 3, "type", "second"),
    ("faults:\n  - {type: blocked_path, time_s: 4, at: [1]}\n", 2, "at", "[x, y]"),
    ("faults:\n  - {type: blocked_path, time_s: 4, at: [1, 2], radius_m: 0}\n", 2, "radius_m", "> 0"),
    ("faults:\n  - {type: operator_reject, task: x}\n", 2, "task", "whole number"),
    ("faults:\n  - {type: operator_postpone, task: 1, delay_s: -5}\n", 2, "delay_s", "> 0"),
    ("faults:\n  - {type: robot_death, robot: 1, time_s: 1, when: now}\n", 2, "when", "unknown field"),
    ("faults:\n  - just a string\n", 2, "faults", "mapping"),
    ("faults: 3\n", 1, "faults", "list"),
    ("fault:\n  - {type: message_loss, p: 0.1}\n", 1, "faults", "'faults'"),
    ("faults: []\nextra: 1\n", 2, "extra", "unknown key"),
    ("faults:\n  - {type: stuck, robot: 1\n", 3, None, "invalid YAML"),
])
def test_loader_errors_name_line_and_field(tmp_path, text, line, field, words):
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_faults(path)
    err = info.value
    assert err.path == path
    assert err.line == line, str(err)
    assert err.field == field, str(err)
    assert words in err.message, str(err)


def test_binary_fault_file(tmp_path):
    path = tmp_path / "faults.yaml"
    path.write_bytes(bytes(range(256)))
    with pytest.raises(InputError, match="not a text file"):
        load_faults(str(path))


def test_check_schedule_against_mission(rooms_world):
    sched = FaultSchedule([RobotDeath(4, 1.0, line=7)], source="f.yaml")
    with pytest.raises(InputError) as info:
        check_schedule(sched, robots=3)
    assert (info.value.line, info.value.field) == (7, "robot")
    check_schedule(sched, robots=4)
    with pytest.raises(InputError, match="outside the map"):
        check_schedule(FaultSchedule([BlockedPath(1.0, (99.0, 1.0))]), robots=3, world=rooms_world)
    with pytest.raises(InputError, match="no task"):
        check_schedule(FaultSchedule([OperatorReject(5)]), robots=3, task_ids=[1, 2])


def test_random_faults_are_seeded_and_in_range():
    a, b, c = random_faults(4, 8, 1000.0), random_faults(4, 8, 1000.0), random_faults(5, 8, 1000.0)
    assert a.faults == b.faults and a.faults != c.faults
    deaths, stucks = a.of_type(RobotDeath), a.of_type(Stuck)
    assert len(deaths) == 1 and len(stucks) == 1 and deaths[0].robot != stucks[0].robot
    assert 1 <= deaths[0].robot <= 8 and 200.0 <= deaths[0].time_s <= 600.0
    assert 30.0 <= stucks[0].duration_s <= 120.0
    assert 0.0 < a.loss_p <= 0.1 and 0.0 < a.flicker_p <= 0.1
    assert random_faults(1, 1, 100.0).of_type(RobotDeath) == []   # never the only robot


def test_path_hits(rooms_world):
    grid = rooms_world.truth
    mask = np.zeros(grid.shape, dtype=bool)
    mask[grid.cell_of((3.0, 3.0))] = True
    assert path_hits(mask, grid, (1.0, 3.05), [(5.0, 3.05)])
    assert not path_hits(mask, grid, (1.0, 3.05), [(5.0, 3.05)], ahead_m=1.5)
    assert not path_hits(mask, grid, (1.0, 4.0), [(5.0, 4.0), (5.0, 1.0)])


# ----------------------------------------------------------------------------- effects

def test_robot_death_robot_never_moves_and_mission_completes(rooms_world):
    t_death = 40.0
    result, injector, trail = _run(rooms_world, FaultSchedule([RobotDeath(2, t_death)]))
    after = _track(trail, "robot_2", t_death)
    assert len(after) > 10
    assert np.abs(after - after[0]).max() == 0.0
    assert not result.engine.bodies["robot_2"].alive
    assert [(e.type, e.robot) for e in injector.events] == [("robot_death", "robot_2")]
    # the others moved on after the death, and the operator got the map
    assert np.hypot(*(_track(trail, "robot_1", t_death)[-1] - _track(trail, "robot_1", t_death)[0])) > 1.0
    assert result.metrics["operator_coverage"] >= 0.99


def test_stuck_robot_stands_still_then_moves(rooms_world):
    t0, dur = 30.0, 40.0
    # the robot that was driving fastest just before t0 (runs are deterministic)
    free_run = _run(rooms_world, FaultSchedule([]), time_limit_s=t0 + 1)[2]
    speed = {i: np.hypot(*(_track(free_run, f"robot_{i}", t0 - 3, t0)[-1]
                           - _track(free_run, f"robot_{i}", t0 - 3, t0)[0])) for i in range(1, ROBOTS + 1)}
    index = max(speed, key=lambda i: speed[i])
    assert speed[index] > 0.5
    name = f"robot_{index}"
    result, injector, trail = _run(rooms_world, FaultSchedule([Stuck(index, t0, dur)]))
    during = _track(trail, name, t0, t0 + dur - 1.0)
    assert len(during) >= 2 * (dur - 1.0) and np.abs(during - during[0]).max() == 0.0
    later = _track(trail, name, t0 + dur)
    assert np.hypot(later[:, 0] - during[0, 0], later[:, 1] - during[0, 1]).max() > 1.0
    assert [(e.type, e.robot) for e in injector.events] == [("stuck", name)]
    assert result.metrics["operator_map_time_s"] is not None


def test_message_loss(rooms_world):
    result, injector, _ = _run(rooms_world, FaultSchedule([MessageLoss(0.2)]))
    radio = result.metrics["radio"]
    assert result.engine.radio.loss_p == 0.2
    assert radio["lost"] > 0.1 * radio["sent"] > 0
    assert result.metrics["operator_map_time_s"] is not None
    assert injector.events[0].type == "message_loss"


def test_link_flicker(rooms_world):
    dropped = []

    def count(engine) -> None:
        positions = {n: b.xy for n, b in engine.bodies.items() if b.alive}
        dropped.append(len(engine.radio.model.linked_pairs(positions) - engine.links))

    result, _, _ = _run(rooms_world, FaultSchedule([LinkFlicker(0.3)]), extra=count)
    assert result.engine.radio.flicker_p == 0.3
    assert sum(dropped) > 0
    assert result.metrics["operator_map_time_s"] is not None
    baseline: List[int] = []
    result0, _, _ = _run(rooms_world, FaultSchedule([]), time_limit_s=100.0,
                         extra=lambda e: baseline.append(
                             len(e.radio.model.linked_pairs({n: b.xy for n, b in e.bodies.items()}) - e.links)))
    assert sum(baseline) == 0


def test_flaky_chains_get_short_links_and_the_tasks_are_served(rooms_world):
    """Links beyond 0.8 x range drop out 30 % of the steps: a chain planned
    at 95 % of the range never holds T_k, the re-planned one (70 %) does."""
    from flykites.agents.task_desk import TIGHT_LINK_MARGIN
    from tests.test_relay_mode import TASKS
    trail: Positions = []

    def record(engine) -> None:
        trail.append((engine.time_s, {n: b.xy for n, b in engine.bodies.items()}))

    result = run_mission(rooms_world, method="flykites", robots=ROBOTS, seed=0, tasks=TASKS, time_limit_s=1500,
                         faults=FaultSchedule([LinkFlicker(0.3)]), on_step=record)
    m = result.metrics
    assert m["task_completion_pct"] == 100.0
    reach = TIGHT_LINK_MARGIN * result.engine.config.link_range_m
    tightened = {e.get("task_id"): e for e in result.trace.events if e.kind == "task_chain_tightened"}
    assert set(tightened) == {t.id for t in TASKS}
    for task in m["tasks"]:
        anchors = [tuple(a) for a in tightened[task["id"]].get("anchors")]
        assert all(math.dist(a, b) <= reach + 1e-6 for a, b in zip(anchors, anchors[1:]))
        # When the task was completed the planned chain (task robot, relays
        # and the operator, who walked to its new place) stood on those
        # anchors.  The truth's check (Def. 2) may find another chain through
        # a robot standing by (task["chain"]), so the desk's chain is read
        # from its assignment.
        planned = [e for e in result.trace.events if e.kind == "task_assigned" and e.get("task_id") == task["id"]]
        chain = list(planned[-1].get("chain")) + ["operator"]
        pos = next(p for t, p in trail if t >= task["completed_s"])
        assert len(chain) == len(anchors)
        for name, anchor in zip(chain, anchors):
            assert math.dist(pos[name], anchor) <= 0.3, (task["id"], name)


def _point_ahead(xy, path, d: float):
    """The point ``d`` metres along the polyline xy -> path, or None if shorter."""
    pts = [xy] + list(path)
    done = 0.0
    for a, b in zip(pts, pts[1:]):
        seg = math.hypot(b[0] - a[0], b[1] - a[1])
        if seg > 0 and done + seg >= d:
            f = (d - done) / seg
            return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
        done += seg
    return None


def test_blocked_path_replan_and_no_pass_through(rooms_world):
    t_block = 30.0
    # Where will a robot be driving at t_block?  Runs are deterministic, so a
    # fault-free run up to t_block shows the paths the fault will cut.
    paths = {}

    def snapshot(engine) -> None:
        if abs(engine.time_s - t_block) < 1e-9:
            paths.update({n: (b.xy, list(b.path)) for n, b in engine.bodies.items()
                          if b.is_robot and b.nav == NavStatus.ACTIVE})

    _run(rooms_world, FaultSchedule([]), time_limit_s=t_block + 1, extra=snapshot)
    choices = [(n, _point_ahead(xy, p, 2.5)) for n, (xy, p) in sorted(paths.items())]
    choices = [(n, at) for n, at in choices if at is not None]
    assert choices, "no robot drives 2.5 m or more at t_block"
    victim, at = choices[0]
    result, injector, trail = _run(rooms_world, FaultSchedule([BlockedPath(t_block, at, 0.3)]))
    assert injector.blocked is not None and injector.blocked.sum() > 10
    assert ("path_blocked", victim) in [(e.type, e.robot) for e in injector.events]
    replans = [ev for ev in result.trace.events
               if ev.kind == "replan" and ev.agent == victim and ev.time_s >= t_block]
    assert replans and replans[0].time_s <= t_block + 1.0
    grid = result.engine.truth
    assert grid.data[injector.blocked].min() == 100
    for t, pos in trail:
        for name, xy in pos.items():
            if t >= t_block:
                assert not injector.blocked[grid.cell_of(xy)], (t, name, xy)
    assert result.metrics["operator_map_time_s"] is not None


def test_blocked_cells_reach_the_sensor_and_radio(rooms_world):
    """The engine's sensor and link model keep their own copies of the truth's
    obstacles; after a blocked_path they see the new rock like a fresh sensor."""
    result = run_mission(rooms_world, method="flykites", robots=ROBOTS, seed=0, time_limit_s=1.0)
    engine = result.engine
    at = (5.0, 3.0)
    cells = block_cells(engine, at, 0.5)
    assert cells.sum() > 50
    fresh = RangeSensor(engine.truth, engine.sensor.range_m)
    for xy in [(3.0, 3.0), (7.0, 3.3), (5.0, 1.2)]:
        a, b = engine.sensor.scan(xy), fresh.scan(xy)
        assert (a.row0, a.col0) == (b.row0, b.col0) and np.array_equal(a.data, b.data)
    assert not engine.radio.model.linked((3.5, 3.0), (6.5, 3.0))
    assert engine.radio.model.linked((3.5, 5.0), (6.5, 5.0))


def test_one_injector_as_hook_and_observer_applies_each_fault_once(rooms_world, tmp_path):
    from flykites.sim.faults import as_injector
    schedule = FaultSchedule([RobotDeath(1, 5.0), Stuck(2, 5.0, 10.0), MessageLoss(0.1)])
    injector = as_injector(schedule)
    assert as_injector(injector) is injector and as_injector(None) is None
    assert as_injector(_write(tmp_path, "faults:\n  - {type: link_flicker, p: 0.2}\n")).schedule.flicker_p == 0.2
    result = run_mission(rooms_world, robots=ROBOTS, seed=0, time_limit_s=20.0, on_step=injector)
    engine = result.engine
    for _ in range(10):
        injector.before_step(engine)
        engine.step()
    assert [e.type for e in injector.events] == ["message_loss", "robot_death", "stuck"]


EXAMPLE = """faults:
  - {type: robot_death, robot: 3, time_s: 300}
  - type: stuck
    robot: 2
    time_s: 500
    duration_s: 120
  - {type: message_loss, p: 0.2}
  - {type: blocked_path, time_s: 400, at: [4.5, 3], radius_m: 0.5}
  - {type: operator_postpone, task: 3, delay_s: 120}
"""


@settings(max_examples=100, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2 ** 32 - 1), edits=st.integers(1, 10))
def test_fuzzed_fault_files_raise_only_input_error(tmp_path, seed, edits):
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(_mutate(EXAMPLE.encode(), seed, edits))
    try:
        sched = load_faults(str(path))
    except InputError as exc:
        assert exc.path == str(path) and exc.message
        return
    for f in sched.faults:
        assert getattr(f, "time_s", 0.0) >= 0.0 and getattr(f, "robot", 1) >= 1
        assert 0.0 <= getattr(f, "p", 0.0) <= 1.0


def test_the_operator_rejects_one_task_and_postpones_the_other(rooms_world):
    """The human says no to task 1 and "later" (120 s) to task 2: task 1 ends
    unserved with the operator's reason and no chain, task 2 is confirmed
    120 s later than the scripted interaction alone and is served; the
    mission still ends with the full map."""
    from tests.test_relay_mode import TASKS
    schedule = FaultSchedule([OperatorReject(1), OperatorPostpone(2, 120.0)])
    result = run_mission(rooms_world, method="flykites", robots=ROBOTS, seed=0, tasks=TASKS, time_limit_s=2500,
                         faults=schedule)
    m = result.metrics
    tasks = {t["id"]: t for t in m["tasks"]}
    assert tasks[1]["completed_s"] is None and tasks[1]["chain_ready_s"] is None
    assert "rejected" in tasks[1]["unservable_reason"]
    interaction = result.engine.config.operator_interaction_s
    assert tasks[2]["confirmed_s"] >= tasks[2]["received_s"] + interaction + 120.0 - 1e-6
    assert tasks[2]["completed_s"] is not None
    assert m["operator_map_time_s"] is not None
    # metrics.json lists the scripted decisions with the other faults, each at
    # the time the operator received the task and applied it
    decisions = [f for f in m["faults"] if f["type"] in ("operator_reject", "operator_postpone")]
    assert decisions == sorted(
        [{"time_s": tasks[1]["received_s"], "type": "operator_reject", "robot": None, "task": 1},
         {"time_s": tasks[2]["received_s"], "type": "operator_postpone", "robot": None, "task": 2,
          "delay_s": 120.0}], key=lambda f: f["time_s"])


def test_a_task_whose_robot_died_says_so_when_the_mission_hits_its_time_limit(rooms_world):
    """Task 1's robot (robot_2, which finds it at 20.5 s) dies at 40 s and the
    mission ends at its time limit before the operator holds the map: the
    task's reason is its robot's death, not "not served before the mission
    ended" (the monitor records reasons only once the operator holds the map)."""
    from flykites.sim.task_monitor import DEAD_TASK_ROBOT
    from tests.test_relay_mode import TASKS
    result = run_mission(rooms_world, method="flykites", robots=ROBOTS, seed=0, tasks=TASKS, time_limit_s=100.0,
                         faults=FaultSchedule([RobotDeath(2, 40.0)]))
    m = result.metrics
    assert m["operator_map_time_s"] is None and m["sim_s"] == 100.0
    tasks = {t["id"]: t for t in m["tasks"]}
    assert tasks[1]["robot"] == "robot_2" and tasks[1]["discovered_s"] < 40.0
    assert tasks[1]["unservable_reason"] == DEAD_TASK_ROBOT
    assert tasks[2]["unservable_reason"] == "not served before the mission ended"


CORRIDOR_ROCK = ((10.5, 3.25), 1.0)     # seals the rooms world's only corridor from room A to room B


def test_a_rock_that_seals_a_region_off_takes_it_out_of_the_coverage_goal(rooms_world):
    """At 5 s a rock closes the corridor to room B before anyone got there:
    room B can never be explored, so it leaves the reachable area, and the
    mission ends when the operator holds the rest (it used to run to its time
    limit with the operator's coverage stuck at 55 %)."""
    result = run_mission(rooms_world, method="flykites", robots=ROBOTS, seed=0, time_limit_s=600.0,
                         faults=FaultSchedule([BlockedPath(5.0, *CORRIDOR_ROCK)]))
    m = result.metrics
    assert m["operator_map_time_s"] is not None and m["sim_s"] < 600.0
    assert m["operator_coverage"] >= 0.99
    assert m["reachable_area_m2"] < 0.6 * m["free_area_m2"]
    # what remains: the area the operator can reach now, and the few cells
    # beyond the rock its map held at 5 s (seen down the corridor)
    now = reachable_mask(result.engine.truth, rooms_world.operator_start, result.engine.config.robot_radius_m)
    beyond = result.reachable & ~now
    assert not (now & ~result.reachable).any() and np.count_nonzero(beyond) < 0.05 * np.count_nonzero(now)


def test_what_the_operator_held_behind_the_rock_still_counts_as_explored(rooms_world):
    """At 50 s the operator's map holds most of room B (robots brought it);
    then the corridor closes.  Those cells stay in the reachable area (the
    work was done), the rest of room B leaves it, and room A stays."""
    world = dataclasses.replace(rooms_world, truth=rooms_world.truth.copy())
    result = run_mission(world, method="flykites", robots=ROBOTS, seed=0, time_limit_s=50.0)
    engine = result.engine
    before = result.reachable.copy()
    known = engine.agents[OPERATOR].known_map() == FREE
    cells = block_cells(engine, *CORRIDOR_ROCK)
    after = result.reachable                            # edited in place: the recorder's and the metrics' mask
    assert cells.any() and not (after & cells).any()
    xs = engine.truth.origin[0] + (np.arange(engine.truth.shape[1]) + 0.5) * engine.truth.resolution
    room_b = np.broadcast_to(xs[None, :] > 13.0, after.shape) & before
    assert 0 < np.count_nonzero(room_b & ~known) < np.count_nonzero(room_b & known)
    assert np.array_equal(after[room_b], known[room_b])   # held: kept; never seen by the operator: gone
    room_a = np.broadcast_to(xs[None, :] < 8.0, after.shape) & before
    assert np.array_equal(after[room_a], room_a[room_a])
