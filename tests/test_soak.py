"""The soak: a short fault-injected soak on the rooms world, and its failure detectors."""

import argparse
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tests.conftest import draw_rooms, write_png
from flykites.agents.interface import OPERATOR
from flykites.errors import InputError
from flykites.sim.faults import FaultInjector, FaultSchedule, RobotDeath, combine_observers
from flykites.sim.mission import run_mission
from flykites.sim.soak import FAILURE_KINDS, RunSpec, SoakWatch, run_one, soak
from flykites.sim.soak_cli import add_commands


@pytest.fixture(scope="module")
def rooms_file(tmp_path_factory) -> str:
    return str(write_png(tmp_path_factory.mktemp("soak") / "rooms.png", draw_rooms()))


def test_short_soak_writes_reports(rooms_file, tmp_path):
    out = tmp_path / "soak"
    report = soak(2, [rooms_file], faults="random", out=str(out), workers=2, time_limit_s=250.0, robots=3)
    assert [(Path(r.world).name, r.seed) for r in report.runs] == [("rooms.png", 0), ("rooms.png", 1)]
    for r in report.runs:
        assert "raised" not in r.failures, r.details
        assert set(r.failures) <= set(FAILURE_KINDS)
        assert 0 < r.sim_s <= 250.0
        kinds = [e["type"] for e in r.injected]
        assert "robot_death" in kinds and "stuck" in kinds and "message_loss" in kinds
        assert r.tasks == 3            # no task file beside rooms.png: three random tasks
    data = json.loads((out / "soak.json").read_text())
    assert data["runs_total"] == 2 and data["settings"]["robots"] == 3
    assert data["counts"] == {k: sum(1 for r in report.runs if k in r.failures) for k in FAILURE_KINDS}
    text = (out / "soak.md").read_text()
    assert "| deadlock |" in text and text.count("| rooms.png |") == 2
    # A failed run keeps its trace (here: 250 s leave tasks unserved), a passing one does not.
    for r in report.runs:
        folder = out / "traces" / f"rooms.png-{r.seed}"
        assert (r.trace is not None) == bool(r.failures or r.early_ends) == folder.is_dir()
        if r.trace:
            assert r.trace == str(folder) and f"`{folder}`" in text
            assert json.loads((folder / "metrics.json").read_text())["seed"] == r.seed
            assert json.loads((folder / "faults.json").read_text()) == r.injected
            assert (folder / "events.jsonl").stat().st_size > 0 and (folder / "trajectories.npz").exists()
    assert any(r.trace for r in report.runs)
    # every run was also appended as it finished (kept if the soak is stopped midway)
    lines = [json.loads(line) for line in (out / "soak.partial.jsonl").read_text().splitlines()]
    assert sorted((r["seed"], r["failures"]) for r in lines) == sorted((r.seed, r.failures) for r in report.runs)
    # seeded: the same run again gives the same schedule and the same outcome
    again = run_one(RunSpec(world=rooms_file, seed=1, robots=3, time_limit_s=250.0))
    assert again.injected == report.runs[1].injected
    assert again.failures == report.runs[1].failures and again.sim_s == report.runs[1].sim_s


def test_a_dead_fleet_is_a_deadlock(rooms_world):
    schedule = FaultSchedule([RobotDeath(i, 10.0) for i in (1, 2, 3)])
    watch = SoakWatch(deadlock_s=100.0)
    run_mission(rooms_world, robots=3, seed=0, time_limit_s=200.0,
                on_step=combine_observers(FaultInjector(schedule), watch))
    assert watch.deadlock_at_s is not None and 10.0 <= watch.deadlock_at_s <= 20.0
    assert watch.longest_stall_s >= 100.0


def test_a_healthy_run_has_no_deadlock_and_loses_nothing(rooms_world):
    watch = SoakWatch(deadlock_s=100.0, grace_s=30.0)
    result = run_mission(rooms_world, robots=3, seed=0, time_limit_s=400.0, on_step=watch)
    assert result.metrics["operator_map_time_s"] is not None
    assert watch.deadlock_at_s is None and not watch.shrank
    assert watch.snapshots                      # meetings were seen
    assert not watch.missing_cells(result.engine, result.reachable).any()


def _fake_engine(op_map: np.ndarray, robot_map: np.ndarray, alive: bool = True):
    agents = {OPERATOR: SimpleNamespace(known_map=lambda: op_map),
              "robot_1": SimpleNamespace(known_map=lambda: robot_map)}
    bodies = {"robot_1": SimpleNamespace(alive=alive, is_robot=True, xy=(0.0, 0.0)),
              OPERATOR: SimpleNamespace(alive=True, is_robot=False, xy=(0.0, 0.0))}
    truth = SimpleNamespace(data=np.zeros(op_map.shape, dtype=np.int8), resolution=0.1)
    return SimpleNamespace(time_s=0.0, agents=agents, bodies=bodies, truth=truth, observers=[],
                           union_map=np.full(op_map.shape, -1, dtype=np.int8))


def test_lost_map_data_detectors():
    shape = (10, 10)
    op_map = np.full(shape, -1, dtype=np.int8)
    robot_map = np.full(shape, -1, dtype=np.int8)
    robot_map[:5] = 0
    reach = np.ones(shape, dtype=bool)
    engine = _fake_engine(op_map, robot_map)
    watch = SoakWatch(grace_s=50.0)
    watch._snapshot("robot_1", 0.0, robot_map)
    engine.time_s = 40.0
    assert not watch.missing_cells(engine, reach).any()        # still within the grace time
    engine.time_s = 60.0
    assert watch.missing_cells(engine, reach).sum() == 50      # the operator never got it
    op_map[:5, :3] = 0
    assert watch.missing_cells(engine, reach).sum() == 35
    engine.bodies["robot_1"].alive = False                     # only live robots' data counts
    assert not watch.missing_cells(engine, reach).any()
    # the operator's known area shrinking is caught by the sampled count
    engine.bodies["robot_1"].alive = True
    watch(engine)
    op_map[:5, :3] = -1
    engine.time_s = 70.0
    watch(engine)
    assert watch.shrank and watch.shrank[0][1:] == (15, 0)


def test_snapshots_are_pruned():
    watch = SoakWatch(grace_s=50.0)
    grid = np.zeros((4, 4), dtype=np.int8)
    for t in range(0, 500, 10):
        watch._snapshot("robot_1", float(t), grid)
    times = [t for t, _ in watch.snapshots["robot_1"]]
    assert times[0] == 440.0 and times[-1] == 490.0 and len(times) == 6


def test_run_one_reports_an_exception_as_raised(tmp_path):
    result = run_one(RunSpec(world=str(tmp_path / "gone.png"), seed=0, robots=2, time_limit_s=10.0))
    assert result.failures == ["raised"] and "gone.png" in result.details["raised"]


def test_soak_command(rooms_file, tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="flykites")
    add_commands(parser.add_subparsers(dest="command"))
    out = tmp_path / "cli"
    args = parser.parse_args(["soak", "--seeds", "1", "--first-seed", "3", "--worlds", rooms_file,
                              "--out", str(out), "--workers", "0", "--time-limit", "60", "--robots", "2"])
    code = args.func(args)
    report = json.loads((out / "soak.json").read_text())
    assert report["settings"]["seeds"] == [3]
    assert code == (1 if report["runs_failed"] else 0)
    captured = capsys.readouterr()
    assert "soak: 1 runs" in captured.out
    assert ("kept the traces of 1 run(s)" in captured.out) == bool(report["runs_failed"])
    assert "soak [" in captured.err and "1/1 runs" in captured.err     # the progress bar
    bad = parser.parse_args(["soak", "--seeds", "1", "--worlds", str(tmp_path / "none.world"), "--out",
                             str(tmp_path / "x")])
    with pytest.raises(InputError, match="none.world"):
        bad.func(bad)
    assert not (tmp_path / "x").exists()
    # a fault file that does not fit the fleet is bad input, not a failed run of the soak
    faults = tmp_path / "f.yaml"
    faults.write_text("faults:\n  - {type: robot_death, robot: 5, time_s: 4}\n")
    bad = parser.parse_args(["soak", "--seeds", "1", "--worlds", rooms_file, "--faults", str(faults),
                             "--robots", "2", "--out", str(tmp_path / "y")])
    with pytest.raises(InputError) as err:
        bad.func(bad)
    assert err.value.path == str(faults) and err.value.line == 2 and err.value.field == "robot"
    assert not (tmp_path / "y").exists()


def test_a_soak_runs_with_a_parameter_file(rooms_file, tmp_path):
    """``--config``: every run uses the file's parameters (here robots at a
    sixth of their speed map less in the same minute); a bad file stops the
    soak before any run, naming the file and line."""
    slow = tmp_path / "slow.yaml"
    slow.write_text("flykites:\n  robot_speed_mps: 0.1\n")
    spec = RunSpec(world=rooms_file, seed=0, robots=2, time_limit_s=60.0)
    fast_run = run_one(spec)
    slow_run = run_one(RunSpec(world=rooms_file, seed=0, robots=2, time_limit_s=60.0, config_path=str(slow)))
    assert "raised" not in fast_run.failures + slow_run.failures, (fast_run.details, slow_run.details)
    assert slow_run.operator_coverage < fast_run.operator_coverage
    bad = tmp_path / "bad.yaml"
    bad.write_text("flykites:\n  robot_speed_mps: fast\n")
    with pytest.raises(InputError, match="bad.yaml:2: robot_speed_mps"):
        soak(1, [rooms_file], config_path=str(bad), out=str(tmp_path / "never"), workers=0)
    assert not (tmp_path / "never").exists()


def test_a_task_given_up_for_a_living_robot_is_unserved_but_not_that_of_a_dead_one():
    from flykites.sim.soak import RunResult, judge
    grid = np.zeros((10, 10), dtype=np.int8)
    operator = SimpleNamespace(serves_tasks=True, known_map=lambda: grid)
    engine = SimpleNamespace(truth=SimpleNamespace(data=grid, resolution=0.1), time_s=900.0,
                             bodies={"robot_1": SimpleNamespace(alive=True), "robot_2": SimpleNamespace(alive=False)},
                             agents={OPERATOR: operator})
    tasks = [{"id": 1, "robot": "robot_1", "completed_s": None, "unservable_reason": "the task robot robot_1 was lost"},
             {"id": 2, "robot": "robot_2", "completed_s": None, "unservable_reason": "the task robot robot_2 was lost"},
             {"id": 3, "robot": "robot_1", "completed_s": 500.0},
             {"id": 4, "robot": "robot_1", "completed_s": None,
              "unservable_reason": "the task location cannot be reached on the explored map"}]
    metrics = {"operator_map_time_s": 800.0, "sim_s": 900.0, "operator_coverage": 1.0, "tasks": tasks}
    result = SimpleNamespace(metrics=metrics, engine=engine, reachable=np.ones((10, 10), dtype=bool))
    out = RunResult(world="w", seed=0)
    judge(out, result, SoakWatch())
    assert out.failures == ["unserved_task"]
    assert "[1]" in out.details["unserved_task"]          # alive: it was servable
    assert out.tasks_not_served == 1                        # the report's count agrees
    assert "[2]" in out.details["task_robot_dead"]        # dead: nobody needs help there


def test_the_task_of_a_robot_that_died_does_not_hold_the_mission_open():
    from flykites.config import Config
    from flykites.sim.task_monitor import DEAD_TASK_ROBOT, TaskMonitor
    from flykites.world.tasks import TaskSpec
    monitor = TaskMonitor([TaskSpec(1, (3.0, 3.0), 1.0, 30.0)], None, Config())
    operator = SimpleNamespace(serves_tasks=True, unservable_reason=lambda tid: None)
    engine = SimpleNamespace(agents={OPERATOR: operator}, bodies={"robot_2": SimpleNamespace(alive=True)})
    monitor.tasks[1].robot = "robot_2"                 # robot_2 saw it first: it needs help there
    assert not monitor.all_finished(engine)
    engine.bodies["robot_2"].alive = False
    assert monitor.all_finished(engine) and monitor.unservable[1] == DEAD_TASK_ROBOT


def test_a_task_given_up_for_a_robot_presumed_lost_holds_the_mission_open_while_it_lives():
    """sep, cave seed 0: the task robot gave its wait up just before its
    chain's decision reached it, the operator presumed it lost, and the
    mission ended while the robot was on its way home (80 % of tasks)."""
    from flykites.agents.lost_robots import presumed_lost_reason
    from flykites.config import Config
    from flykites.sim.task_monitor import DEAD_TASK_ROBOT, TaskMonitor
    from flykites.world.tasks import TaskSpec
    monitor = TaskMonitor([TaskSpec(1, (3.0, 3.0), 1.0, 30.0)], None, Config())
    reasons = {1: presumed_lost_reason("robot_2")}
    operator = SimpleNamespace(serves_tasks=True, unservable_reason=reasons.get)
    engine = SimpleNamespace(agents={OPERATOR: operator}, bodies={"robot_2": SimpleNamespace(alive=True)})
    monitor.tasks[1].robot = "robot_2"
    assert not monitor.all_finished(engine)            # alive: the task may reopen
    reasons[1] = "no path from the operator to the task"
    assert monitor.all_finished(engine)                # a final reason ends it
    reasons[1] = presumed_lost_reason("robot_2")
    engine.bodies["robot_2"].alive = False
    assert monitor.all_finished(engine) and monitor.unservable[1] == DEAD_TASK_ROBOT


def test_a_task_the_operator_declares_done_before_the_true_chain_held_it_is_an_early_end():
    from flykites.agents.interface import event
    from flykites.config import Config
    from flykites.sim.recorder import Recorder
    from flykites.sim.soak import RunResult, judge
    from flykites.sim.task_monitor import TaskMonitor
    from flykites.world.tasks import TaskSpec
    recorder = Recorder([OPERATOR], np.ones((4, 4), dtype=bool), sample_interval_s=5.0)
    monitor = TaskMonitor([TaskSpec(1, (0.0, 0.0), 1.0, 60.0), TaskSpec(2, (0.0, 0.0), 1.0, 60.0)], None, Config())
    monitor.tasks[2].completed_s = 90.0                     # the truth: task 2 held T_k, task 1 did not
    grid = np.zeros((4, 4), dtype=np.int8)
    engine = _fake_engine(grid, grid)
    engine.observers = [recorder, monitor]
    watch = SoakWatch()
    engine.time_s = 100.0
    recorder.trace.events += [event(100.0, OPERATOR, "task_done", task_id=2),
                              event(100.0, "robot_1", "task_done", task_id=1)]   # only the operator's word counts
    watch(engine)
    assert watch.early_ends == []
    engine.time_s = 100.5
    recorder.trace.events.append(event(100.5, OPERATOR, "task_done", task_id=1))
    watch(engine)
    assert watch.early_ends == [(100.5, 1)]
    metrics = {"operator_map_time_s": 80.0, "sim_s": 100.5, "operator_coverage": 1.0,
               "tasks": [{"id": 1, "robot": "robot_1", "completed_s": None, "unservable_reason": "x"},
                         {"id": 2, "robot": "robot_1", "completed_s": 90.0}]}
    out = RunResult(world="w", seed=0)
    judge(out, SimpleNamespace(metrics=metrics, engine=engine, reachable=np.ones((4, 4), dtype=bool)), watch)
    assert out.early_ends == 1 and "task 1 at t=100.5 s" in out.details["early_ends"]
