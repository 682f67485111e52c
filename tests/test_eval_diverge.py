"""Tests of flykites.sim.trace_files (a run's events and trajectories on disk)
and flykites.eval.diverge (where two runs of one seed part)."""

import json
import math
import shutil

import numpy as np
import pytest

from flykites.agents.interface import event
from flykites.cli import main
from flykites.config import Config
from flykites.errors import InputError
from flykites.eval.diverge import (Parting, _phase_summary, describe_parting, diverge, first_event_difference,
                                   first_moved, pair_row, parting_of, task_effects)
from flykites.sim.mission import run_mission
from flykites.sim.trace_files import (EVENTS_FILE, TRAJECTORIES_FILE, event_line, read_events,
                                      read_trajectories, write_events, write_trace_files, write_trajectories)
from flykites.world.tasks import TaskSpec

TASK = TaskSpec(1, (17.0, 5.0), 2.0, 40.0)


# ------------------------------------------------------------------ files

def test_events_round_trip_with_points_infinities_and_numpy_values(tmp_path):
    evs = [event(0.0, "robot_1", "meeting", partner="robot_2", point=(2.55, 2.55), next_time_s=np.float64(61.5)),
           event(3.5, "operator", "task_chain_break", task_id=1, linked_since_s=-math.inf),
           event(4.0, "robot_2", "planner_call", wall_ms=12.25, feasible=np.bool_(True))]
    path = str(tmp_path / EVENTS_FILE)
    write_events(path, evs)
    back = read_events(path)
    assert back == [json.loads(event_line(e)) for e in evs]
    assert back[0]["data"]["point"] == [2.55, 2.55] and back[0]["data"]["next_time_s"] == 61.5
    assert back[1]["data"]["linked_since_s"] == -math.inf
    assert back[2]["data"]["feasible"] is True


def test_a_bad_event_line_is_reported_with_its_number(tmp_path):
    path = tmp_path / EVENTS_FILE
    path.write_text('{"time_s": 0.0, "agent": "robot_1", "kind": "meeting", "data": {}}\n\n'
                    '{"time_s": 1.0, "agent": "robot_1"}\n')
    with pytest.raises(InputError) as err:
        read_events(str(path))
    assert err.value.line == 3 and "time_s, agent and kind" in str(err.value)
    path.write_text('{"time_s": 0.0, "agent": "robot_1", "kind": "meeting"}\nnot json\n')
    with pytest.raises(InputError) as err:
        read_events(str(path))
    assert err.value.line == 2
    with pytest.raises(InputError, match="cannot read the event log"):
        read_events(str(tmp_path / "absent.jsonl"))


def test_trajectories_round_trip_to_the_millimetre(tmp_path):
    pos = np.array([[[1.0, 2.0], [3.0004, 4.0]], [[1.5, 2.0], [3.0, 4.0006]]])
    path = str(tmp_path / TRAJECTORIES_FILE)
    write_trajectories(path, ["robot_1", "operator"], np.array([0.0, 1.0]), pos)
    names, times, mm = read_trajectories(path)
    assert names == ["robot_1", "operator"] and times.tolist() == [0.0, 1.0]
    assert mm.tolist() == [[[1000, 2000], [3000, 4000]], [[1500, 2000], [3000, 4001]]]
    (tmp_path / "bad.npz").write_bytes(b"not a zip file")
    with pytest.raises(InputError, match="not a trajectory file"):
        read_trajectories(str(tmp_path / "bad.npz"))
    # A truncated archive, an empty file and a single array under the name.
    (tmp_path / "cut.npz").write_bytes(open(path, "rb").read()[:200])
    (tmp_path / "empty.npz").write_bytes(b"")
    np.save(str(tmp_path / "one.npy"), np.zeros(3))
    shutil.copy(str(tmp_path / "one.npy"), str(tmp_path / "one.npz"))
    for name in ("cut.npz", "empty.npz", "one.npz"):
        with pytest.raises(InputError, match="not a trajectory file"):
            read_trajectories(str(tmp_path / name))
    with pytest.raises(InputError, match="no trajectory file"):
        read_trajectories(str(tmp_path / "absent.npz"))


# ------------------------------------------------------------------ pure functions

def rec(t, agent="robot_1", kind="meeting", **data):
    return {"time_s": t, "agent": agent, "kind": kind, "data": data}


def test_the_first_differing_event_ignores_wall_clock_fields():
    base = [rec(0.0), rec(1.0, kind="planner_call", wall_ms=3.0, solve_ms=1.0), rec(2.0, partner="robot_2")]
    assert first_event_difference(base, [rec(0.0), rec(1.0, kind="planner_call", wall_ms=9.0, solve_ms=2.0),
                                         rec(2.0, partner="robot_2")]) is None
    assert first_event_difference(base, [rec(0.0), rec(1.0, kind="planner_call", wall_ms=3.0),
                                         rec(2.0, partner="robot_3")]) == 2
    assert first_event_difference(base, [rec(0.0), rec(1.5, kind="planner_call", wall_ms=3.0)]) == 1
    assert first_event_difference(base, base[:2]) == 2           # one log ends first


def test_first_moved_names_the_agents_that_moved_otherwise():
    names = ["robot_1", "robot_2", "operator"]
    times = np.arange(4.0)
    pos = np.zeros((4, 3, 2), dtype=np.int32)
    other = pos.copy()
    other[2, 1, 0] = 1                                            # a millimetre is within the tolerance
    assert first_moved((names, times, pos), (names, times, other)) == (None, ())
    other[3, 1, 0] = 5
    other[3, 2, 1] = -7
    assert first_moved((names, times, pos), (names, times, other)) == (3.0, ("robot_2", "operator"))


def test_tasks_are_split_by_the_base_runs_times_at_the_parting():
    base = {"tasks": [{"id": 1, "discovered_s": 10.0, "completed_s": 50.0},
                      {"id": 2, "discovered_s": 40.0, "completed_s": 200.0},
                      {"id": 3, "discovered_s": 150.0, "completed_s": 300.0},
                      {"id": 4, "discovered_s": None, "completed_s": None}]}
    other = {"tasks": [{"id": 1, "discovered_s": 10.0, "completed_s": 50.0},
                       {"id": 2, "discovered_s": 40.0, "completed_s": 180.0},
                       {"id": 3, "discovered_s": 120.0, "completed_s": None},
                       {"id": 4, "discovered_s": None, "completed_s": None}]}
    effects = {e.task_id: e for e in task_effects(base, other, 100.0)}
    assert [effects[i].phase for i in (1, 2, 3, 4)] == ["before", "open", "later", "later"]
    assert effects[1].change_s == 0.0 and effects[2].change_s == -20.0
    assert effects[3].change_s == math.inf and effects[4].change_s == 0.0
    assert {e.phase for e in task_effects(base, other, None)} == {"before"}


def test_tasks_one_run_never_completed_read_as_infinite_not_nan():
    base = {"tasks": [{"id": 1, "discovered_s": 200.0, "completed_s": None},
                      {"id": 2, "discovered_s": 210.0, "completed_s": 300.0}],
            "finish_time_s": None}
    other = {"tasks": [{"id": 1, "discovered_s": 200.0, "completed_s": 250.0},
                       {"id": 2, "discovered_s": 210.0, "completed_s": None}],
             "finish_time_s": None}
    effects = task_effects(base, other, 100.0)
    assert [e.change_s for e in effects] == [-math.inf, math.inf]
    row = pair_row(0, Parting(100.0), effects, base, other)
    assert row[5] == "±∞" and row[6] == "0.0"          # later tasks: one each way; neither run finished
    text = _phase_summary(effects, "later")
    assert "nan" not in text and "median ±∞" in text and "(-∞..+∞)" in text and "1-1" in text


def test_the_parting_is_described_by_what_came_first():
    assert "one mission" in describe_parting(Parting(None))
    moved = Parting(5.0, event_s=9.0, base_event=rec(9.0), other_event=rec(9.5), moved_s=5.0, moved=("robot_2",))
    assert describe_parting(moved) == "robot_2 moved differently at 5.0 s"
    assert "sample times differ" in describe_parting(Parting(4.0, moved_s=4.0))
    logged = Parting(9.0, event_s=9.0, base_event=rec(9.0), other_event=None)
    assert describe_parting(logged) == "robot_1 meeting at 9.0 s / (log ends)"


# ------------------------------------------------------------------ real missions

def _run_folder(folder, world, config):
    res = run_mission(world, method="flykites", robots=3, seed=1, tasks=[TASK], time_limit_s=500, config=config)
    folder.mkdir()
    with open(folder / "metrics.json", "w", encoding="utf-8") as handle:
        json.dump(res.metrics, handle)
    write_trace_files(str(folder), res.trace)
    return res


@pytest.fixture(scope="module")
def three_runs(rooms_world_module, tmp_path_factory):
    root = tmp_path_factory.mktemp("diverge")
    base = _run_folder(root / "base", rooms_world_module, Config())
    _run_folder(root / "again", rooms_world_module, Config())
    _run_folder(root / "slow_t2", rooms_world_module, Config(operator_interaction_s=25.0))
    return root, base


def test_runs_with_other_agents_are_named_by_their_folders(three_runs, tmp_path):
    root, _ = three_runs
    shutil.copytree(root / "again", tmp_path / "renamed")
    names, times, pos = read_trajectories(str(root / "again" / TRAJECTORIES_FILE))
    write_trajectories(str(tmp_path / "renamed" / TRAJECTORIES_FILE), ["x"] + names[1:], times, pos / 1000.0)
    with pytest.raises(InputError) as err:
        parting_of(str(root / "base"), str(tmp_path / "renamed"))
    assert err.value.path == str(tmp_path / "renamed") and "not two runs of one mission" in str(err.value)


def test_two_runs_of_one_seed_are_one_mission(three_runs):
    root, _ = three_runs
    p = parting_of(str(root / "base"), str(root / "again"))
    assert p.time_s is None and p.event_index is None and p.moved_s is None


def test_a_slower_operator_parts_the_runs_at_the_first_confirmation(three_runs):
    root, base = three_runs
    confirmed = next(e.time_s for e in base.trace.events if e.kind == "task_confirmed")
    p = parting_of(str(root / "base"), str(root / "slow_t2"))
    # Both runs are one mission until the base operator confirms after 10 s;
    # the other one takes 25 s, so that event is the first difference.
    assert p.time_s == confirmed and p.event_s == confirmed
    assert p.base_event["kind"] == "task_confirmed" and p.other_event["kind"] != "task_confirmed"
    assert p.moved_s is None or p.moved_s >= confirmed
    effects = task_effects(json.loads((root / "base" / "metrics.json").read_text()),
                           json.loads((root / "slow_t2" / "metrics.json").read_text()), p.time_s)
    assert [(e.task_id, e.phase) for e in effects] == [(1, "open")]


def test_the_diverge_command_reads_run_folders_and_compare_folders(three_runs, tmp_path, capsys):
    root, _ = three_runs
    assert main(["diverge", str(root / "base"), str(root / "again")]) == 0
    assert "one mission throughout" in capsys.readouterr().out
    for name, source in (("a", "base"), ("b", "slow_t2")):
        shutil.copytree(root / source, tmp_path / name / "runs" / "rooms" / "flykites" / "1")
    out = tmp_path / "diverge.md"
    assert main(["diverge", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out)]) == 0
    text = out.read_text()
    assert "### rooms / flykites" in text and "1 of 1 missions part" in text and "open tasks: 1" in text
    with pytest.raises(InputError, match="one of each"):
        diverge(str(tmp_path / "a"), str(root / "base"))
    shutil.copytree(tmp_path / "a", tmp_path / "a_no_log")
    (tmp_path / "a_no_log" / "runs" / "rooms" / "flykites" / "1" / EVENTS_FILE).unlink()
    with pytest.raises(InputError, match="no events.jsonl"):
        diverge(str(tmp_path / "a_no_log"), str(tmp_path / "b"))
    # A seed that failed on one side is named, not dropped silently.
    failed = tmp_path / "b" / "runs" / "rooms" / "flykites" / "2"
    failed.mkdir()
    (failed / "error.txt").write_text("Traceback ...\nRuntimeError: boom\n")
    shutil.copytree(root / "again", tmp_path / "a" / "runs" / "rooms" / "flykites" / "2")
    text = diverge(str(tmp_path / "a"), str(tmp_path / "b"))
    assert "1 of 1 missions part" in text and "left out, a failed run: seed 2 (OTHER)" in text
    shutil.rmtree(tmp_path / "b" / "runs" / "rooms" / "flykites" / "1")
    text = diverge(str(tmp_path / "a"), str(tmp_path / "b"))
    assert "every seed both folders hold failed in one of them: seed 2 (OTHER)" in text


def test_a_missing_folder_is_named_as_missing(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "metrics.json").write_text("{}")
    with pytest.raises(InputError) as err:
        diverge(str(tmp_path / "nope"), str(tmp_path / "run"))
    assert err.value.path == str(tmp_path / "nope") and "no such folder" in err.value.message
