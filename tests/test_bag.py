"""ROS 1 bags of embedded missions: written, read back, accepted by rosbag, and
compared with the committed golden bag (tests/golden/rooms_3robots.bag)."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="the pure-Python rosbags library is not installed (pip install rosbags)")

from flykites.eval.bag import (compare_key_events, event_json, headings, load_scenario, read_key_events,  # noqa: E402
                               tick_times, write_bag)
from flykites.eval.scene import MODE_COLORS, TASK_COLORS, Scene, TaskView, scene_from_trace, scene_markers  # noqa: E402

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
GOLDEN_BAG = GOLDEN_DIR / "rooms_3robots.bag"
SCENARIO = load_scenario(str(GOLDEN_DIR / "scenario.py"))


@pytest.fixture(scope="module")
def golden_run(rooms_world_module):
    return SCENARIO.run(rooms_world_module)


@pytest.fixture(scope="module")
def bag_path(golden_run, tmp_path_factory):
    path = tmp_path_factory.mktemp("bag") / "rooms.bag"
    write_bag(str(path), golden_run, **SCENARIO.BAG_OPTIONS)
    return path


def test_tick_times_and_headings():
    assert tick_times(2.0, 2.0).tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert tick_times(1.2, 1.0).tolist() == [0.0, 1.0, 1.2]
    with pytest.raises(ValueError):
        tick_times(1.0, 0.0)
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    yaw = headings(xy)
    assert yaw[0] == pytest.approx(0.0) and yaw[1] == pytest.approx(0.0)   # stands still: yaw held
    assert yaw[2] == pytest.approx(np.pi / 2) and yaw[3] == pytest.approx(np.pi / 2)


def test_event_json_converts_tuples_and_numpy():
    from flykites.agents.interface import event
    doc = json.loads(event_json(event(3.5, "robot_1", "meeting", point=(np.float64(1.5), 2.0),
                                      partner="robot_2", n=np.int64(4), bad=float("nan"))))
    assert doc == {"time_s": 3.5, "agent": "robot_1", "kind": "meeting",
                   "data": {"bad": None, "n": 4, "partner": "robot_2", "point": [1.5, 2.0]}}


def test_bag_round_trip_matches_metrics(golden_run, bag_path):
    m = golden_run.metrics
    keys = read_key_events(str(bag_path))
    assert keys["meetings"] == m["meetings"]
    assert keys["spontaneous_meetings"] == m["spontaneous_meetings"]
    assert keys["missed_meetings"] == m["missed_meetings"]
    assert keys["returns"] == m["returns"]
    assert sum(keys["event_counts"].values()) == len(golden_run.trace.events)
    assert keys["final_fleet_coverage"] == pytest.approx(m["fleet_coverage"], abs=1e-4)
    assert keys["final_operator_coverage"] == pytest.approx(m["operator_coverage"], abs=1e-4)
    assert keys["end_s"] == pytest.approx(m["sim_s"], abs=0.01)
    assert sorted(keys["tasks"]) == [t["id"] for t in m["tasks"]]
    for task in m["tasks"]:
        assert keys["tasks"][task["id"]]["discovered_s"] == task["discovered_s"]
        assert keys["tasks"][task["id"]]["completed_s"] == task["completed_s"]
    topics = keys["topics"]
    ticks = len(tick_times(m["sim_s"], SCENARIO.BAG_OPTIONS["rate_hz"]))
    for name in golden_run.trace.names:
        assert topics["/%s/pose" % name] == ticks
    assert topics["/clock"] == topics["/tf"] == ticks
    assert topics["/world/map"] == 1 and topics["/operator/flykites/map"] == 1
    assert topics["/flykites/markers"] >= 2
    assert bag_path.stat().st_size < 2e6


def test_bag_contents_decode(golden_run, bag_path):
    from rosbags.rosbag1 import Reader
    from flykites.eval.bag import _typestore
    store = _typestore()
    truth = golden_run.world.truth
    with Reader(str(bag_path)) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        (conn, _, raw), = list(reader.messages([by_topic["/world/map"]]))
        grid = store.deserialize_ros1(raw, conn.msgtype)
        assert (grid.info.height, grid.info.width) == truth.data.shape
        assert np.array_equal(np.asarray(grid.data).reshape(truth.data.shape), truth.data)
        first = [store.deserialize_ros1(r, c.msgtype) for c, _, r in reader.messages([by_topic["/tf"]])][0]
        frames = sorted(t.child_frame_id for t in first.transforms)
        assert frames == sorted("%s/base_link" % n for n in golden_run.trace.names)
        start = dict(zip(golden_run.trace.names, golden_run.trace.positions[0]))
        for t in first.transforms:
            xy = start[t.child_frame_id.split("/")[0]]
            assert (t.transform.translation.x, t.transform.translation.y) == pytest.approx(tuple(xy))
        last = [store.deserialize_ros1(r, c.msgtype) for c, _, r in reader.messages([by_topic["/flykites/markers"]])][-1]
    assert last.markers[0].action == 3                          # DELETEALL leads every frame
    robots = [mk for mk in last.markers if mk.ns == "robots"]
    assert len(robots) == len(golden_run.trace.names) - 1       # every robot, operator apart
    operator = [mk for mk in last.markers if mk.ns == "operator"]
    assert len(operator) == 1 and (operator[0].color.r, operator[0].color.g, operator[0].color.b) == (1.0, 0.0, 1.0)


def test_scene_of_the_recording(golden_run):
    """Mode colours and task states follow the recorded events."""
    trace, m = golden_run.trace, golden_run.metrics
    end = m["sim_s"]
    start = scene_from_trace(trace, 0.0, tasks=m["tasks"], end_s=end)
    assert all(r.mode == "spread" for r in start.robots)
    assert [t.status for t in start.tasks] == ["undiscovered"]
    task = m["tasks"][0]
    seen = scene_from_trace(trace, task["discovered_s"] + 0.1, tasks=m["tasks"], end_s=end)
    assert seen.tasks[0].status in ("discovered", "received", "confirmed")
    messengers = [(t, n) for n, hist in trace.modes.items() for t, mode in hist if mode == "messenger"]
    if messengers:
        t, name = messengers[0]
        scene = scene_from_trace(trace, t + 0.01, tasks=m["tasks"], end_s=end)
        assert {r.name: r.mode for r in scene.robots}[name] == "messenger"
        assert any(route[0] == name for route in scene.routes)
    if task["completed_s"] is not None:
        done = scene_from_trace(trace, end, tasks=m["tasks"], end_s=end)
        assert done.tasks[0].status == "done"
    if task["chain_ready_s"] is not None:
        active = scene_from_trace(trace, task["chain_ready_s"] + 0.5, tasks=m["tasks"], end_s=end)
        assert active.chains and len(active.chains[0].points) >= 2


def test_scene_markers_colours():
    from flykites.eval.scene import RobotView
    scene = Scene(robots=(RobotView("robot_1", (1.0, 2.0), "relay"), RobotView("robot_2", (3.0, 2.0), "spread")),
                  operator=(0.0, 0.0), tasks=(TaskView(4, (5.0, 5.0), "done"),), meeting_points=((2.0, 2.0),))
    specs = scene_markers(scene)
    robots = [s for s in specs if s.ns == "robots"]
    assert [s.color for s in robots] == [MODE_COLORS["relay"], MODE_COLORS["spread"]]
    assert robots[0].points[0][:2] == (1.0, 2.0)
    (task,) = [s for s in specs if s.ns == "tasks"]
    assert task.color == TASK_COLORS["done"]
    assert [s.shape for s in specs if s.ns == "meeting_points"] == ["cylinder"]
    ids = [(s.ns, s.id) for s in specs]
    assert len(ids) == len(set(ids))


def test_compare_key_events_tolerances():
    golden = {"meetings": 10, "spontaneous_meetings": 0, "missed_meetings": 0, "returns": 5,
              "final_fleet_coverage": 1.0, "final_operator_coverage": 0.98, "end_s": 200.0,
              "tasks": {1: {"discovered_s": 50.0, "received_s": None, "confirmed_s": None,
                            "chain_ready_s": None, "completed_s": None}}}
    assert compare_key_events(dict(golden), golden) == []
    near = dict(golden, meetings=12, returns=7, final_operator_coverage=0.975, end_s=225.0)
    assert compare_key_events(near, golden) == []
    far = dict(golden, meetings=13, final_fleet_coverage=0.98, end_s=240.0,
               tasks={1: dict(golden["tasks"][1], completed_s=100.0)})
    diffs = compare_key_events(far, golden)
    assert len(diffs) == 4 and diffs[0].startswith("meetings")


def test_golden_bag_matches(bag_path):
    if not GOLDEN_BAG.exists():
        pytest.skip("no golden bag: run scripts/regen_golden.sh")
    golden = read_key_events(str(GOLDEN_BAG))
    actual = read_key_events(str(bag_path))
    diffs = compare_key_events(actual, golden)
    assert not diffs, ("the golden mission changed (if on purpose, run scripts/regen_golden.sh):\n  "
                       + "\n  ".join(diffs))


def test_rosbag_info_accepts_the_bag(bag_path):
    if shutil.which("rosbag") is None:
        pytest.skip("Debian's rosbag (python3-rosbag) is not installed")
    out = subprocess.run(["rosbag", "info", "--yaml", str(bag_path)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, timeout=60)
    assert out.returncode == 0, out.stderr.decode(errors="replace")
    import yaml
    info = yaml.safe_load(out.stdout)
    topics = {t["topic"]: t for t in info["topics"]}
    assert topics["/tf"]["type"] == "tf2_msgs/TFMessage"
    assert topics["/flykites/markers"]["type"] == "visualization_msgs/MarkerArray"
    assert topics["/world/map"]["messages"] == 1
    assert info["compression"] == "bz2"
