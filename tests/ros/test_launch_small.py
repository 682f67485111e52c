"""The whole ROS stack (small.launch: stand-in simulator, radio, 3 robot nodes, the
operator and the monitor) explores a small world, and times it like the embedded
simulator on the same world and seed.

The ROS run is not bit-identical to the embedded one (message timing, and the
meeting planner's wall-time cap under a loaded CPU, change some decisions), but
with the simulator in lockstep with the agents it stays close: the measured
operator_map_time_s differed by 1-11 % over repeated runs at 20x.
"""

import importlib.util
import json
import os
import time
from pathlib import Path

import pytest

from tests.ros.conftest import REPO, wait_for

pytest.importorskip("flykites_msgs.msg", reason="flykites_msgs is not built (run scripts/build_catkin.sh)")

RATE = 20             # simulated seconds per wall second
WALL_LIMIT_S = 180.0  # bounded wall time of the ROS mission
TOLERANCE = 0.15      # operator_map_time_s, ROS vs embedded


def rooms_png(folder: Path) -> Path:
    """The two-room world of tests/conftest.py, as a PNG (shared drawing, loaded by path)."""
    spec = importlib.util.spec_from_file_location("flykites_test_worlds", str(REPO / "tests" / "conftest.py"))
    worlds = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(worlds)
    return worlds.write_png(folder / "rooms.png", worlds.draw_rooms())


@pytest.fixture
def clean_params(roscore):
    """Remove what the launch put on the shared master (use_sim_time would slow later tests)."""
    yield
    import rosgraph
    master = rosgraph.Master("/pytest_cleanup", master_uri=roscore)
    for name in ("/use_sim_time", "/flykites", "/flykites_config", "/actionlib_status_frequency",
                 "/flykites_sim", "/flykites_radio", "/flykites_monitor", "/operator", "/robot_1", "/robot_2",
                 "/robot_3"):
        try:
            master.deleteParam(name)
        except Exception:  # not set: nothing to remove
            pass


def test_small_launch_explores_and_matches_the_embedded_simulator(ros_launcher, clean_params, tmp_path):
    png = rooms_png(tmp_path)
    metrics_path = tmp_path / "metrics.json"
    launch = ros_launcher(["roslaunch", "--wait", str(REPO / "launch" / "small.launch"),
                           "world:=%s" % png, "rate:=%d" % RATE, "seed:=0", "out:=%s" % metrics_path,
                           "shutdown_on_done:=true", "time_limit_s:=1500", "scan_beams:=0"],
                          name="small_launch")
    t0 = time.monotonic()
    finished = wait_for(lambda: not launch.alive(), timeout_s=WALL_LIMIT_S, period_s=0.5)
    wall = time.monotonic() - t0
    assert finished, "the mission did not end within %.0f s:\n%s" % (WALL_LIMIT_S, launch.log()[-4000:])
    assert metrics_path.exists(), launch.log()[-4000:]
    ros = json.loads(metrics_path.read_text())
    assert ros["operator_coverage"] >= 0.99 and ros["operator_map_time_s"] is not None
    assert ros["fleet_coverage"] >= 0.99 and ros["exploration_time_s"] <= ros["operator_map_time_s"]
    assert ros["meetings"] > 0 and ros["planner_calls"] > 0 and ros["robots"] == 3
    assert ros["max_operator_update_gap_s"] is not None
    assert wall <= WALL_LIMIT_S

    from flykites.sim.mission import run_mission
    from flykites.world.model import load_world
    embedded = run_mission(load_world(str(png), image_resolution=0.1), method="flykites", robots=3, seed=0,
                           time_limit_s=1500).metrics
    assert ros["reachable_area_m2"] == pytest.approx(embedded["reachable_area_m2"])
    a, b = ros["operator_map_time_s"], embedded["operator_map_time_s"]
    assert abs(a - b) <= TOLERANCE * b, "operator_map_time_s: ROS %.1f s, embedded %.1f s" % (a, b)
