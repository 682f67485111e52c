"""The ROS nodes' logic without a master: stand-in simulator, map diffs, monitor,
operator service dispatch, parameter helpers and the extra conversions."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("flykites_msgs.msg", reason="flykites_msgs is not built (run scripts/build_catkin.sh)")

from flykites.agents.interface import OPERATOR, AgentEvent, NavStatus, TaskDetection, event  # noqa: E402
from flykites.config import Config  # noqa: E402
from flykites.errors import InputError  # noqa: E402
from flykites.grid import Grid  # noqa: E402
from flykites.ros import common, convert_extra  # noqa: E402
from flykites.ros.monitor_node import MissionMonitor, write_metrics  # noqa: E402
from flykites.ros.operator_node import call_operator, goal_target  # noqa: E402
from flykites.ros.robot_node import MapDiff  # noqa: E402
from flykites.ros.sim_node import StandIn, laser_ranges, plan_for_goal  # noqa: E402


def corridor(width_m: float = 12.0, height_m: float = 4.0, res: float = 0.1) -> Grid:
    """A walled box: free inside a one-cell border, a wall at x = 8 m with a door at y in [1, 2] m."""
    h, w = int(height_m / res), int(width_m / res)
    data = np.full((h, w), 100, dtype=np.int8)
    data[1:-1, 1:-1] = 0
    data[:, 80:82] = 100
    data[10:20, 80:82] = 0
    return Grid(data, res, (0.0, 0.0))


# --------------------------------------------------------------------------- laser

def test_laser_ranges_measure_distance_to_walls():
    g = corridor()
    blocked = g.data != 0
    ranges = laser_ranges(blocked, g.resolution, g.origin, (4.0, 3.0, 0.0), n_beams=4, range_max=10.0)
    # beams at yaw - pi, -pi/2, 0, pi/2: west wall (cell 0 ends at 0.1 m), south, the x = 8 m wall, north
    assert ranges[0] == pytest.approx(3.9, abs=0.06)
    assert ranges[1] == pytest.approx(2.9, abs=0.06)
    assert ranges[2] == pytest.approx(4.0, abs=0.06)
    assert ranges[3] == pytest.approx(0.9, abs=0.06)


def test_laser_ranges_inf_beyond_range_and_rotate_with_yaw():
    g = Grid(np.zeros((200, 200), dtype=np.int8), 0.1, (0.0, 0.0))
    g.data[:, 150] = 100
    blocked = g.data != 0
    r = laser_ranges(blocked, 0.1, (0.0, 0.0), (9.0, 10.0, 0.0), n_beams=8, range_max=8.0)
    assert r[4] == pytest.approx(15.0 - 9.0, abs=0.06)   # straight ahead: wall at x = 15 m
    assert math.isinf(r[0])                                # behind: the map edge is 9 m away, beyond range
    assert math.isinf(r[6])                                # north: the map edge is 10 m away
    rotated = laser_ranges(blocked, 0.1, (0.0, 0.0), (9.0, 10.0, math.pi / 2), n_beams=8, range_max=8.0)
    assert rotated[2] == pytest.approx(r[4], abs=1e-6)     # the same beam seen a quarter turn earlier


# --------------------------------------------------------------------------- stand-in

def test_plan_for_goal_accepts_only_a_plan_ending_at_the_goal():
    plan = [(0.0, 0.0), (1.0, 0.0), (2.0, 1.0)]
    assert plan_for_goal(plan, (2.0, 1.02)) == plan
    assert plan_for_goal(plan, (2.5, 1.0)) is None
    assert plan_for_goal(None, (0.0, 0.0)) is None and plan_for_goal([], (0.0, 0.0)) is None


def stand_in(tasks=()):
    cfg = Config()
    return StandIn(corridor(), cfg, {"robot_1": (2.05, 1.55), OPERATOR: (1.55, 1.55)}, tasks), cfg


def test_stand_in_scans_on_the_first_step_and_after_travel():
    sim, cfg = stand_in()
    sim.step()
    known = np.count_nonzero(sim.maps["robot_1"] >= 0)
    assert np.count_nonzero(sim.maps["robot_1"] == 0) > 0
    assert OPERATOR not in sim.maps          # the operator carries no range sensor
    assert sim.set_goal("robot_1", (6.05, 1.55), [(2.05, 1.55), (6.05, 1.55)])
    steps = 0
    while sim.bodies["robot_1"].nav == NavStatus.ACTIVE:
        sim.step()
        steps += 1
    # 4 m at 0.6 m/s in 0.5 s steps
    assert steps == math.ceil(4.0 / (cfg.robot_speed_mps * cfg.dt_s))
    assert sim.bodies["robot_1"].xy == pytest.approx((6.05, 1.55))
    assert np.count_nonzero(sim.maps["robot_1"] >= 0) > known
    assert sim.time_s == pytest.approx(steps * cfg.dt_s)


def test_stand_in_draws_the_true_speeds_of_the_embedded_engine():
    from flykites.sim.engine import speed_factors
    cfg = Config(speed_spread=0.05)
    starts = {"robot_1": (2.05, 1.55), "robot_2": (2.55, 1.55), OPERATOR: (1.55, 1.55)}
    sim = StandIn(corridor(), cfg, starts, seed=7)
    factors = speed_factors(["robot_1", "robot_2"], 7, 0.05)
    assert {n: sim.bodies[n].speed for n in ("robot_1", "robot_2")} == \
        {n: cfg.robot_speed_mps * f for n, f in factors.items()}
    assert len(set(factors.values())) == 2 and sim.bodies[OPERATOR].speed == cfg.operator_speed_mps
    assert StandIn(corridor(), Config(), starts, seed=7).bodies["robot_1"].speed == 0.6


def test_stand_in_plans_itself_on_the_robots_map_and_aborts_into_the_unknown():
    sim, _ = stand_in()
    sim.step()
    assert sim.set_goal("robot_1", (5.05, 2.55), plan=[(0.0, 0.0), (9.0, 9.0)])   # plan ends elsewhere
    assert sim.self_planned["robot_1"] and sim.bodies["robot_1"].path[-1] == pytest.approx((5.05, 2.55))
    # far behind the wall nothing is known: no path on the robot's own map
    assert not sim.set_goal("robot_1", (11.5, 3.5), plan=None)
    assert sim.bodies["robot_1"].nav == NavStatus.IDLE


def test_stand_in_binds_a_task_to_the_first_robot_that_sees_it():
    sim, _ = stand_in(tasks=[(7, (5.0, 2.0)), (8, (11.0, 3.5))])
    found = sim.step()
    assert [d.task_id for d in found["robot_1"]] == [7]
    assert sim.task_owner == {7: "robot_1"}
    sim.bodies["robot_1"].since_scan_m = 10.0
    assert sim.step()["robot_1"] == []                  # not reported twice; task 8 hidden by the wall


# --------------------------------------------------------------------------- robot node helpers

def test_map_diff_patches_only_new_knowledge():
    diff = MapDiff((5, 6))
    m = np.full((5, 6), -1, dtype=np.int8)
    m[1:3, 2:4] = 0
    p = diff.patch(m.copy())
    assert (p.row0, p.col0, p.data.shape) == (1, 2, (2, 2))
    assert diff.patch(m.copy()) is None
    m2 = m.copy()
    m2[4, 5] = 100
    p2 = diff.patch(m2)
    assert (p2.row0, p2.col0) == (4, 5) and p2.data.tolist() == [[100]]


def test_nav_status_and_robot_names_and_config():
    assert common.nav_status_of(None) == NavStatus.IDLE
    assert common.nav_status_of(common.PENDING) == NavStatus.ACTIVE
    assert common.nav_status_of(common.SUCCEEDED) == NavStatus.SUCCEEDED
    assert common.nav_status_of(common.ABORTED) == NavStatus.FAILED
    assert common.nav_status_of(common.PREEMPTED) == NavStatus.IDLE
    assert common.robot_names(3) == ("robot_1", "robot_2", "robot_3")
    assert common.robot_names("2") == ("robot_1", "robot_2")
    assert common.robot_names("a, b") == ("a", "b")
    cfg = common.config_from_dict({"robot_speed_mps": 1, "dt_s": 0.25})
    assert cfg.robot_speed_mps == 1.0 and cfg.dt_s == 0.25
    with pytest.raises(InputError):
        common.config_from_dict({"no_such_field": 1})


class _Handle:
    def __init__(self, state: int) -> None:
        self.state = state

    def get_goal_status(self) -> int:
        return self.state


def test_goal_state_reads_like_the_simple_action_client():
    """The robot node keeps its own move_base goal handle; its state maps as
    SimpleActionClient.get_state does (a cancel on its way is not yet the end)."""
    assert common.simple_goal_state(None) == common.LOST
    assert common.simple_goal_state(_Handle(common.RECALLING)) == common.PENDING
    assert common.simple_goal_state(_Handle(common.PREEMPTING)) == common.ACTIVE
    assert common.simple_goal_state(_Handle(common.SUCCEEDED)) == common.SUCCEEDED
    assert common.nav_status_of(common.simple_goal_state(None)) == NavStatus.IDLE
    assert common.nav_status_of(common.simple_goal_state(_Handle(common.PREEMPTING))) == NavStatus.ACTIVE


# --------------------------------------------------------------------------- operator services

class DeskOperator:
    def __init__(self):
        self.calls = []

    def confirm_task(self, task_id, duration_s):
        self.calls.append(("confirm", task_id, duration_s))
        return True

    def reject_task(self, task_id, reason):
        if task_id < 0:
            raise ValueError("no such task")
        return False


def test_call_operator_dispatches_and_reports_missing_methods():
    op = DeskOperator()
    assert call_operator(op, "confirm_task", 3, 60.0) == (True, "")
    assert op.calls == [("confirm", 3, 60.0)]
    ok, msg = call_operator(op, "declare_done", 3)
    assert not ok and "declare_done" in msg
    assert call_operator(op, "reject_task", 1, "x")[0] is False
    ok, msg = call_operator(op, "reject_task", -1, "x")
    assert not ok and "no such task" in msg


def test_the_reject_service_call_reaches_the_real_operator_with_its_reason():
    """The RejectTask service passes (task_id, reason): the operator agent itself
    (not only the desk behind it) takes both, and the reason is kept."""
    from flykites.agents.interface import MissionSetup
    from flykites.agents.operator import FlyKitesOperator
    from flykites.agents.packets import TaskNews

    setup = MissionSetup((40, 120), 0.1, (0.0, 0.0), ("robot_1",), (1.0, 1.0))
    op = FlyKitesOperator(setup, Config(), script={})
    op.desk.on_news(TaskNews(4, (3.0, 2.0), "robot_1", 1.0, "discovered", stamp_s=0.0))
    assert call_operator(op, "reject_task", 4, "the door is welded shut") == (True, "")
    assert op.unservable_reason(4) == "the door is welded shut"
    assert call_operator(op, "reject_task", 4, "again")[0] is False      # already closed
    assert call_operator(op, "reject_task", 9, "unknown")[0] is False


def test_an_rviz_goal_sets_the_operators_walk_target():
    from geometry_msgs.msg import PoseStamped

    from flykites.agents.interface import MissionSetup
    from flykites.agents.operator import FlyKitesOperator

    setup = MissionSetup((40, 120), 0.1, (0.0, 0.0), ("robot_1",), (1.0, 1.0))
    op = FlyKitesOperator(setup, Config(), script={})
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x, goal.pose.position.y = 7.5, 2.25
    assert call_operator(op, "set_target", goal_target(goal)) == (True, "")
    assert op.target == (7.5, 2.25)
    assert op.state.target == (7.5, 2.25)


# --------------------------------------------------------------------------- monitor

def test_monitor_times_coverage_and_counts_events(tmp_path):
    g = corridor()
    mon = MissionMonitor(g, (2.05, 1.55), 0.15, coverage_goal=0.99)
    half = np.where(mon.reachable, 0, -1).astype(np.int8)
    half[:, 40:] = -1
    mon.robot_map(half, 10.0)
    assert mon.exploration_time_s is None and 0.2 < mon.fleet_cov < 0.8
    full = np.where(mon.reachable, 0, -1).astype(np.int8)
    mon.robot_map(full, 20.0)
    assert mon.exploration_time_s == 20.0 and mon.operator_map_time_s is None
    for t, kind, data in [(1.0, "meeting", {}), (2.0, "planner_call", {"wall_ms": 10.0}),
                          (3.0, "planner_call", {"wall_ms": 30.0}), (4.0, "return", {}),
                          (5.0, "task_received", {"task_id": 2})]:
        mon.event(event(t, "robot_1", kind, **data))
    mon.detection(2, "robot_1", 4.5)
    mon.operator_map_at(full, 30.0)
    assert mon.done and mon.operator_map_time_s == 30.0
    m = mon.metrics(wall_s=3.0, world="corridor")
    assert m["meetings"] == 1 and m["returns"] == 1 and m["planner_calls"] == 2
    assert m["planner_ms_p50"] == pytest.approx(20.0)
    assert m["tasks"] == [{"id": 2, "robot": "robot_1", "discovered_s": 4.5, "events": {"task_received": 5.0}}]
    assert m["rtf"] == pytest.approx(10.0) and m["world"] == "corridor"
    out = tmp_path / "m.json"
    write_metrics(str(out), m)
    assert json.loads(out.read_text())["operator_map_time_s"] == 30.0


def test_the_monitor_writes_its_events_in_the_embedded_runs_format(tmp_path):
    """``~events_out`` gets the events.jsonl lines of an embedded run, so
    flykites diverge can read a ROS run beside one."""
    import threading
    from types import SimpleNamespace

    from flykites.ros.monitor_node import MonitorNode
    from flykites.sim.trace_files import read_events
    mon = MissionMonitor(corridor(), (2.05, 1.55), 0.15, coverage_goal=0.99)
    mon.event(event(1.0, "robot_1", "meeting", partner="robot_2", point=(2.5, 1.5)))
    mon.event(event(2.5, "operator", "task_chain_break", task_id=1, linked_since_s=-math.inf))
    path = tmp_path / "events.jsonl"
    node = SimpleNamespace(out="", written=False, lock=threading.Lock(), core=mon,
                           rospy=SimpleNamespace(get_param=lambda name, default: str(path)
                                                 if name == "~events_out" else default))
    MonitorNode.write(node)
    back = read_events(str(path))
    assert [(e["time_s"], e["agent"], e["kind"]) for e in back] == [(1.0, "robot_1", "meeting"),
                                                                    (2.5, "operator", "task_chain_break")]
    assert back[0]["data"] == {"partner": "robot_2", "point": [2.5, 1.5]}
    assert back[1]["data"]["linked_since_s"] == -math.inf


def test_monitor_checks_tasks_from_true_poses_and_waits_for_them():
    from flykites.comm import LineOfSightModel
    from flykites.world.tasks import TaskSpec
    g = corridor()
    tasks = [TaskSpec(1, (10.0, 3.0), 1.0, 2.0), TaskSpec(2, (11.0, 1.0), 0.5, 2.0)]
    mon = MissionMonitor(g, (2.05, 1.55), 0.15, coverage_goal=0.99, tasks=tasks,
                         link_model=LineOfSightModel(g, 5.0))
    full = np.where(mon.reachable, 0, -1).astype(np.int8)
    mon.operator_map_at(full, 1.0)
    assert mon.operator_map_time_s == 1.0 and not mon.done   # the tasks are still open
    mon.detection(1, "robot_1", 1.0)
    # robot_1 at the task behind the wall, the operator beyond the link range: no chain
    for k in range(4):
        mon.poses({"robot_1": (10.0, 3.0), OPERATOR: (2.0, 3.0), "robot_2": (6.0, 3.0)}, 2.0 + 0.5 * k)
    assert mon.task_monitor.tasks[1].hold_start_s is None
    # robot_2 relays through the door: linked chain operator - robot_2 - robot_1 (5 m links)
    chain_pose = {"robot_1": (10.0, 3.0), OPERATOR: (5.0, 1.5), "robot_2": (8.1, 1.5)}
    for k in range(4):
        mon.poses(chain_pose, 4.0 + 0.5 * k)
    assert mon.task_monitor.tasks[1].completed_s is None        # held 1.5 s < T_k = 2 s
    mon.poses({"robot_1": (10.0, 3.0), OPERATOR: (2.0, 3.0), "robot_2": (6.0, 3.0)}, 6.0)
    assert mon.task_monitor.tasks[1].breaks == 1                # the break restarts the clock
    for k in range(5):
        mon.poses(chain_pose, 6.5 + 0.5 * k)
    assert mon.task_monitor.tasks[1].completed_s == 8.5
    assert not mon.done
    mon.event(event(9.0, OPERATOR, "task_unservable", task_id=2, reason="needs 9 relays"))
    assert mon.done
    m = mon.metrics()
    assert m["task_completion_pct"] == 50.0 and m["finish_time_s"] is None
    assert m["avg_task_latency_s"] == pytest.approx(7.5)
    by_id = {t["id"]: t for t in m["tasks"]}
    assert by_id[1]["chain"] == ["robot_1", "robot_2", OPERATOR]
    assert by_id[2]["unservable_reason"] == "needs 9 relays"


def test_monitor_keeps_the_mission_open_for_a_task_whose_robot_was_only_presumed_lost():
    from flykites.agents.lost_robots import presumed_lost_reason
    from flykites.comm import LineOfSightModel
    from flykites.world.tasks import TaskSpec
    g = corridor()
    mon = MissionMonitor(g, (2.05, 1.55), 0.15, coverage_goal=0.99, tasks=[TaskSpec(1, (10.0, 3.0), 1.0, 2.0)],
                         link_model=LineOfSightModel(g, 5.0))
    mon.operator_map_at(np.where(mon.reachable, 0, -1).astype(np.int8), 1.0)
    mon.event(event(2.0, OPERATOR, "task_unservable", task_id=1, reason=presumed_lost_reason("robot_1")))
    assert not mon.done                          # it reopens when robot_1 is heard of
    mon.event(event(3.0, OPERATOR, "task_unservable", task_id=1, reason="no path to the task"))
    assert mon.done


# --------------------------------------------------------------------------- conversions

def test_event_round_trip_keeps_points_and_numbers():
    ev = event(12.5, "robot_2", "meeting", partner="robot_3", point=(1.5, 2.0), reward=np.float64(3.0),
               feasible=True)
    back = convert_extra.event_from_msg(convert_extra.event_to_msg(ev))
    assert back == AgentEvent(12.5, "robot_2", "meeting",
                              (("feasible", True), ("partner", "robot_3"), ("point", (1.5, 2.0)),
                               ("reward", 3.0)))


def test_detection_path_and_numpy_grid_round_trips():
    det = TaskDetection(4, (1.25, -2.5))
    msg = convert_extra.detection_to_msg(det, "robot_1", 3.0)
    assert convert_extra.detection_from_msg(msg) == det and msg.robot == "robot_1"
    pts = [(0.0, 0.0), (1.5, 2.25)]
    assert convert_extra.path_from_msg(convert_extra.path_to_msg(pts, 1.0)) == pts
    data = np.array([[-1, 0, 100], [0, 0, 100]], dtype=np.int8)
    gmsg = convert_extra.grid_msg_np(data, 0.1, (1.0, 2.0), 5.0)
    import io
    buf = io.BytesIO()
    gmsg.serialize(buf)
    plain = convert_extra.NumpyOccupancyGrid()
    plain.deserialize(buf.getvalue())
    assert np.array_equal(convert_extra.grid_array_np(plain), data)
    assert convert_extra.grid_geometry(plain) == ((2, 3), 0.1, (1.0, 2.0))


def test_to_mission_frame_places_and_thresholds_a_foreign_map():
    src = np.array([[0, 30, 70], [-1, 100, 10]], dtype=np.int8)
    out = convert_extra.to_mission_frame(src, 0.1, (0.2, 0.1), (4, 6), 0.1, (0.0, 0.0))
    assert out[1, 2:5].tolist() == [0, 0, 100] and out[2, 2:5].tolist() == [-1, 100, 0]
    assert np.count_nonzero(out >= 0) == 5
    with pytest.raises(ValueError):
        convert_extra.to_mission_frame(src, 0.05, (0.0, 0.0), (4, 6), 0.1, (0.0, 0.0))


def test_radio_bodies_without_a_message_round_trip_exactly():
    import dataclasses

    import flykites_msgs.msg as fm

    from flykites.agents import packets
    body = packets.DataExchange(sender="robot_1", stamp_s=3.0, map=np.array([[-1, 0], [100, 0]], dtype=np.int8),
                                returns=(("robot_1", 2.0),), meeting_with="robot_2")
    assert not convert_extra.message_drops_fields(body)
    if "ring_changes" in {f.name for f in dataclasses.fields(packets.DataExchange)} and \
            "ring_changes" not in fm.DataExchange.__slots__:
        lossy = dataclasses.replace(body, ring_changes=(packets.RingChange("robot_1", 1.0, pred="robot_3"),))
        assert convert_extra.message_drops_fields(lossy)
        again = convert_extra.dataclass_body_from_blob(convert_extra.dataclass_body_to_blob(lossy))
        assert again.ring_changes == lossy.ring_changes
    if hasattr(packets, "ChainPing"):       # task-layer bodies flykites_msgs has no message for
        for since in (-math.inf, 38.0):    # -inf (not said) is no JSON number: it must not come back as None
            ping = packets.ChainPing(task_id=2, origin_s=40.5, linked_since_s=since)
            assert convert_extra.dataclass_body_from_blob(convert_extra.dataclass_body_to_blob(ping)) == ping
    back = convert_extra.dataclass_body_from_blob(convert_extra.dataclass_body_to_blob(body))
    assert back.returns == body.returns and back.meeting_with == "robot_2"
    assert np.array_equal(back.map, body.map) and back.map.dtype == np.int8
    news = packets.TaskNews(3, (1.0, 2.0), "robot_1", 2.0)
    assert convert_extra.dataclass_body_from_blob(convert_extra.dataclass_body_to_blob(news)) == news
    with pytest.raises(ValueError):
        convert_extra.dataclass_body_from_blob(b'{"__dc__": "Popen", "f": {}}')
