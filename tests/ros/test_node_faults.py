"""The ROS nodes facing faults, without a master: a dead agent node under
lockstep, an agent step that raises, malformed radio maps, bad operator
requests, parameters of the wrong type, the radio and a node that left, and
robot maps of another geometry in the monitor."""

import math
import threading
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("flykites_msgs.msg", reason="flykites_msgs is not built (run scripts/build_catkin.sh)")

from flykites.agents.interface import MissionSetup, Packet, Pose  # noqa: E402
from flykites.agents.packets import DataExchange, TaskNews  # noqa: E402
from flykites.config import Config  # noqa: E402
from flykites.errors import InputError  # noqa: E402
from flykites.ros import common  # noqa: E402


class FakeRospy:
    """What the nodes' logic touches of rospy: logs, shutdown, params."""

    class ROSException(Exception):
        pass

    def __init__(self, params=None, now=0.0):
        self.logs = []
        self.down = False
        self.shutdown_reason = None
        self.params = dict(params or {})
        self.now = now

    def _log(self, level, msg, *args):
        self.logs.append((level, msg % args if args else msg))

    def logwarn(self, msg, *args):
        self._log("warn", msg, *args)

    def logerr(self, msg, *args):
        self._log("err", msg, *args)

    def loginfo(self, msg, *args):
        self._log("info", msg, *args)

    def logwarn_throttle(self, _period, msg, *args):
        self._log("warn", msg, *args)

    def logerr_throttle(self, _period, msg, *args):
        self._log("err", msg, *args)

    def is_shutdown(self):
        return self.down

    def signal_shutdown(self, reason):
        self.down = True
        self.shutdown_reason = reason

    def get_param(self, name, default=None):
        return self.params.get(name, default)

    def get_rostime(self):
        return SimpleNamespace(to_sec=lambda: self.now)

    def lines(self, level):
        return [m for lvl, m in self.logs if lvl == level]


SETUP = MissionSetup((40, 120), 0.1, (0.0, 0.0), ("robot_1", "robot_2"), (1.0, 1.0))


# --------------------------------------------------------------------------- 1. lockstep

class FakeSub:
    def __init__(self, connections=1):
        self.connections = connections

    def get_num_connections(self):
        return self.connections


def lockstep_sim(names=("robot_1", "robot_2"), drop_after=3):
    """A SimNode with only its lockstep parts (no master)."""
    from flykites.ros.sim_node import Lockstep, SimNode
    node = SimNode.__new__(SimNode)
    node.rospy = FakeRospy()
    node.config = Config()
    node.core = SimpleNamespace(time_s=0.0)
    node.names = list(names)
    node.done_cv = threading.Condition()
    node.lockstep = Lockstep(node.names, drop_after)
    node.done_subs = {n: FakeSub() for n in names}
    node.step_connected = {n: False for n in names}
    node.lockstep_waits = node.lockstep_timeouts = 0
    return node


def report(node, name, t):
    node._on_done(SimpleNamespace(data=t), name)


def test_lockstep_stops_waiting_for_a_node_that_missed_its_steps_and_waits_again_when_it_is_back():
    node = lockstep_sim(drop_after=3)
    dt = node.config.dt_s
    t = 0.0
    timeouts = []
    for k in range(8):
        t = dt * (k + 1)
        node.core.time_s = t
        report(node, "robot_1", t)          # robot_2's node is dead: it never reports again
        if k == 0:
            report(node, "robot_2", t)
        before = node.lockstep_timeouts
        assert node.wait_agents_stepped(t, 0.05) is (k == 0 or k >= 4)
        timeouts.append(node.lockstep_timeouts - before)
    # 3 steps waited for in vain, then not any more (before the fix: every step, forever)
    assert timeouts == [0, 1, 1, 1, 0, 0, 0, 0]
    dropped = [m for m in node.rospy.lines("warn") if "no longer waits" in m]
    assert len(dropped) == 1 and "robot_2" in dropped[0] and "3 steps" in dropped[0]
    # it comes back: it reports the step before, and it is awaited again
    report(node, "robot_2", t)
    t += dt
    node.core.time_s = t
    report(node, "robot_1", t)
    assert node.wait_agents_stepped(t, 0.05) is False and node.lockstep_timeouts == 4
    assert any("robot_2 steps again" in m for m in node.rospy.lines("info"))
    assert node.lockstep.awaited() == ["robot_1", "robot_2"]


def test_lockstep_does_not_wait_for_a_node_whose_step_topic_lost_its_publisher():
    node = lockstep_sim()
    dt = node.config.dt_s
    for k in range(2):
        t = dt * (k + 1)
        report(node, "robot_1", t)
        report(node, "robot_2", t)
        assert node.wait_agents_stepped(t, 0.05)
    node.done_subs["robot_2"].connections = 0    # rosnode kill /robot_2/flykites_robot
    t = 3 * dt
    report(node, "robot_1", t)
    assert node.wait_agents_stepped(t, 5.0) is True and node.lockstep_timeouts == 0
    assert any("robot_2 is gone" in m for m in node.rospy.lines("warn"))
    # a restarted node connects and steps again: waited for again
    node.done_subs["robot_2"].connections = 1
    report(node, "robot_2", t)
    report(node, "robot_1", 4 * dt)
    assert node.wait_agents_stepped(4 * dt, 0.05) is False
    assert node.lockstep.late(4 * dt) == ["robot_2"]


def test_lockstep_counts_no_misses_before_any_node_stepped():
    from flykites.ros.sim_node import Lockstep
    ls = Lockstep(["a", "b"], drop_after=1)
    assert ls.conclude(0.5) == [] or not ls.started()
    node = lockstep_sim(drop_after=1)
    assert node.wait_agents_stepped(0.5, 5.0) is False     # nobody started: a short wait, nobody dropped
    assert node.lockstep.absent == {}


# --------------------------------------------------------------------------- 2. agent step faults

class FakePub:
    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


class FailingAgent:
    def step(self, obs):
        raise ZeroDivisionError("division by zero in the planner")


def agent_node(agent, now=12.5):
    from flykites.ros.robot_node import AgentNode, MapDiff
    node = AgentNode.__new__(AgentNode)
    node.rospy = FakeRospy(now=now)
    node.agent = agent
    node.setup = SETUP
    node.name = "robot_2"
    node.lock = threading.RLock()
    node.pose = Pose(1.0, 1.0, 0.0)
    node.tf_buffer = None
    node.inbox, node.held, node.detections = [], [], []
    node.neighbours = frozenset()
    node.latest_map = None
    node.diff = MapDiff(SETUP.grid_shape)
    node.goal_sent = node.stopped = False
    node.input_wait_s = 0.0
    node.late_inputs = 0
    node.failure = None
    node.steps = 0
    node.step_wall_s = []
    node.step_pub = FakePub()
    node._Float64 = lambda data: data
    node.map_offset = (0.0, 0.0)
    return node


def test_an_exception_in_the_agents_step_is_logged_and_ends_the_node():
    node = agent_node(FailingAgent())
    node._on_timer(None)            # before the fix the exception escaped (and killed rospy's timer thread)
    (err,) = node.rospy.lines("err")
    assert "robot_2" in err and "t=12.5" in err
    assert "Traceback" in err and "ZeroDivisionError: division by zero in the planner" in err
    assert node.rospy.down and "robot_2" in node.rospy.shutdown_reason
    assert node.failure.startswith("ZeroDivisionError") and node.step_pub.sent == [] and node.steps == 0
    node._on_timer(None)            # no second step on a broken agent
    assert len(node.rospy.lines("err")) == 1
    from flykites.ros.robot_node import exit_on_failure
    with pytest.raises(SystemExit) as stop:
        exit_on_failure(node)
    assert stop.value.code == 1


def test_an_exception_while_the_node_shuts_down_is_no_fault():
    node = agent_node(FailingAgent())
    node.rospy.down = True
    node._step_failed(3.0, RuntimeError("topic was closed"))
    assert node.failure is None and node.rospy.lines("err") == []


def rx_message(body_map):
    from flykites.ros.convert import packet_to_msg
    body = DataExchange("robot_1", 10.0, map=body_map)
    return packet_to_msg(Packet("robot_1", "robot_2", body, sent_s=10.0), 0.1, (0.0, 0.0))


@pytest.mark.parametrize("cells, why", [
    (np.zeros((10, 10), np.int8), "10 x 10"),
    (np.zeros((0, 0), np.int8), "empty"),
])
def test_a_data_exchange_with_a_map_of_another_shape_is_dropped_before_the_agent(cells, why):
    from flykites.agents.robot import FlyKitesRobot
    robot = FlyKitesRobot("robot_2", SETUP, Config())
    node = agent_node(robot)
    node._on_rx(rx_message(cells))
    assert node.inbox == []
    (warn,) = node.rospy.lines("warn")
    assert "robot_2" in warn and "robot_1" in warn and why in warn
    node._on_rx(rx_message(np.zeros(SETUP.grid_shape, np.int8)))    # the mission's shape passes
    assert len(node.inbox) == 1 and node.inbox[0].body.map.shape == SETUP.grid_shape


def test_packet_problem_names_the_shapes():
    from flykites.ros.convert import packet_problem
    ok = Packet("robot_1", None, DataExchange("robot_1", 1.0, map=np.zeros((40, 120), np.int8)))
    assert packet_problem(ok, (40, 120)) is None
    assert packet_problem(Packet("robot_1", None, DataExchange("robot_1", 1.0)), (40, 120)) is None
    assert packet_problem(Packet("robot_1", None, {"x": 1}), (40, 120)) is None
    bad = Packet("robot_1", None, DataExchange("robot_1", 1.0, map=np.zeros((40, 121), np.int8)))
    assert packet_problem(bad, (40, 120)) == "its map is 40 x 121 cells, the mission grid 40 x 120"


def test_a_robot_map_that_cannot_be_placed_is_dropped_with_a_warning():
    from flykites.ros.convert_extra import grid_msg_np
    node = agent_node(None)
    node._on_map(grid_msg_np(np.zeros((5, 5), np.int8), 0.05, (0.0, 0.0)))
    assert node.latest_map is None and "cannot be placed" in node.rospy.lines("warn")[0]
    node._on_map(grid_msg_np(np.zeros((5, 5), np.int8), 0.1, (1.0, 0.5)))    # another extent: placed
    assert node.latest_map.shape == SETUP.grid_shape and node.latest_map[5:10, 10:15].tolist() == [[0] * 5] * 5


# --------------------------------------------------------------------------- 3. operator requests

def desk_operator(*ids):
    from flykites.agents.operator import FlyKitesOperator
    op = FlyKitesOperator(SETUP, Config(), script={4: (1.0, 45.0)})
    for tid in ids:
        op.desk.on_news(TaskNews(tid, (3.0, 2.0), "robot_1", 1.0, "discovered", stamp_s=0.0))
    return op


def test_the_operator_refuses_non_finite_and_off_map_targets():
    from flykites.ros.operator_node import operator_request
    op = desk_operator()
    before = op.target
    ok, msg = operator_request(op, SETUP, "set_target", (math.nan, 0.0))
    assert not ok and "not a finite point" in msg
    ok, msg = operator_request(op, SETUP, "set_target", (1e6, 1e6))
    assert not ok and "off the map" in msg and "[0, 12]" in msg and "[0, 4]" in msg
    assert op.target == before
    assert operator_request(op, SETUP, "set_target", (7.5, 2.25)) == (True, "")
    assert op.target == (7.5, 2.25)


def test_confirm_without_a_duration_takes_the_scripted_one_and_bad_durations_are_refused():
    from flykites.ros.operator_node import operator_request
    op = desk_operator(4, 5)
    for bad in (math.nan, math.inf, -1.0):
        ok, msg = operator_request(op, SETUP, "confirm_task", 4, bad)
        assert not ok and msg.startswith("bad duration"), msg
    assert op.desk.tasks[4].status == "received"
    assert operator_request(op, SETUP, "confirm_task", 4, 0.0) == (True, "")
    assert op.desk.tasks[4].duration_s == 45.0           # the scripted T_k, not 0 s
    assert operator_request(op, SETUP, "confirm_task", 5, 0.0) == (True, "")
    assert op.desk.tasks[5].duration_s == 60.0           # the default T_k
    ok, msg = operator_request(op, SETUP, "confirm_task", 4, 30.0)
    assert not ok and msg == "task 4 is confirmed: only a task that is received can be confirmed"
    ok, msg = operator_request(op, SETUP, "confirm_task", 9, 30.0)
    assert not ok and msg == "unknown task id 9 (tasks the operator knows: 4, 5)"
    for bad in (0.0, -5.0, math.nan):
        ok, msg = operator_request(op, SETUP, "set_task_duration", 4, bad)
        assert not ok and msg.startswith("bad duration") and "> 0" in msg
    assert operator_request(op, SETUP, "set_task_duration", 4, 90.0) == (True, "")
    assert op.desk.tasks[4].duration_s == 90.0


def test_refusals_name_the_state_the_task_is_in():
    from flykites.ros.operator_node import operator_request
    op = desk_operator(4)
    ok, msg = operator_request(op, SETUP, "declare_done", 4)
    assert not ok and msg == "task 4 is received: only a task that is assigned or active can be declared done"
    assert operator_request(op, SETUP, "reject_task", 4, "no way through") == (True, "")
    ok, msg = operator_request(op, SETUP, "reject_task", 4, "again")
    assert not ok and msg == "task 4 is rejected: a closed task cannot be rejected"
    ok, msg = operator_request(op, SETUP, "set_task_duration", 4, 30.0)
    assert not ok and msg == "task 4 is rejected: a closed task cannot be given a new duration"
    ok, msg = operator_request(op, SETUP, "declare_done", 7)
    assert not ok and msg.startswith("unknown task id 7")


# --------------------------------------------------------------------------- 4. parameters

@pytest.mark.parametrize("values, field, expected", [
    ({"dt_s": "0.5"}, "dt_s", "a number"),
    ({"dt_s": None}, "dt_s", "a number"),
    ({"dt_s": [0.5]}, "dt_s", "a number"),
    ({"robot_speed_mps": True}, "robot_speed_mps", "a number"),
    ({"plan_stride_cells": 2.5}, "plan_stride_cells", "a whole number"),
    ({"meeting_solver": 3}, "meeting_solver", "a string"),
])
def test_config_parameters_of_the_wrong_type_are_input_errors(values, field, expected):
    with pytest.raises(InputError) as err:
        common.config_from_dict(values)
    assert err.value.field == field and expected in str(err.value) and "/flykites" in str(err.value)


def test_config_takes_whole_numbers_for_floats():
    cfg = common.config_from_dict({"robot_speed_mps": 1, "dt_s": 0.25})
    assert cfg.robot_speed_mps == 1.0 and isinstance(cfg.robot_speed_mps, float)
    with pytest.raises(InputError):
        common.config_from_dict(["dt_s", 0.5])


@pytest.mark.parametrize("spec, expected", [
    (3.5, "whole number"), (None, "count or a list"), (0, "at least 1"), (-2, "at least 1"), ("0", "at least 1"),
    (["robot_1", "robot_1"], "named twice"), ("a, b, a", "named twice"), ("", "at least one"),
    ([], "at least one"), (["robot 1"], "ROS names"), ([1, 2], "ROS names"), (["operator"], "operator"),
    ({"robot_1": 1}, "count or a list"), (True, "count or a list"),
])
def test_bad_robot_specs_are_input_errors(spec, expected):
    with pytest.raises(InputError) as err:
        common.robot_names(spec)
    assert expected in str(err.value) and "~robots" in str(err.value)


def test_robot_specs_that_are_fine():
    assert common.robot_names(2.0) == ("robot_1", "robot_2")
    assert common.robot_names(["a", "b"]) == ("a", "b")
    assert common.robot_names("[a, b]") == ("a", "b")
    assert common.robot_names(0, allow_none=True) == ()
    with pytest.raises(InputError):
        common.robot_names(-1, allow_none=True)


@pytest.mark.parametrize("value", ["[1]", "abc", "[1, 2, 3]", [1.0], ["x", 2], "[nan, 0]", [True, 1.0], {"x": 1}])
def test_bad_points_name_the_parameter(value):
    with pytest.raises(InputError) as err:
        common.point_param(FakeRospy({"~origin": value}), "~origin")
    assert str(err.value).startswith("~origin: expected [x, y]")


def test_points_that_are_fine():
    assert common.point_param(FakeRospy({"~start": "[1.5, -2]"}), "~start") == (1.5, -2.0)
    assert common.point_param(FakeRospy({"~start": [1, 2]}), "~start") == (1.0, 2.0)
    assert common.point_param(FakeRospy({}), "~start") is None


# --------------------------------------------------------------------------- 5. radio

def test_an_agent_whose_node_left_is_off_the_air():
    from flykites.ros.radio_node import AirWatch, neighbours_of
    air = AirWatch(["robot_1", "robot_2", "operator"])
    pos = {"robot_1": (0.0, 0.0), "robot_2": (1.0, 0.0), "operator": (2.0, 0.0)}
    near = lambda a, b: True  # noqa: E731
    assert air.update({"robot_1": 0, "robot_2": 0, "operator": 0}) == ([], [])
    assert air.on_air(pos) == pos                       # nobody listened yet: as before
    assert air.update({"robot_1": 1, "robot_2": 1, "operator": 1}) == ([], [])
    assert air.update({"robot_1": 1, "robot_2": 0, "operator": 1}) == (["robot_2"], [])
    assert neighbours_of(air.on_air(pos), near) == {"robot_1": ["operator"], "operator": ["robot_1"]}
    assert air.update({"robot_1": 1, "robot_2": 0, "operator": 1}) == ([], [])      # said once
    assert air.update({"robot_1": 1, "robot_2": 1, "operator": 1}) == ([], ["robot_2"])
    assert air.on_air(pos) == pos


def test_the_radio_node_drops_an_agent_that_stopped_listening():
    from flykites.ros.radio_node import AirWatch, RadioNode
    node = RadioNode.__new__(RadioNode)
    node._rospy = FakeRospy()
    node._lock = threading.Lock()
    node._air = AirWatch(["robot_1", "robot_2"])
    node._rx = {"robot_1": FakeSub(1), "robot_2": FakeSub(1)}
    node._positions = {"robot_1": (0.0, 0.0), "robot_2": (1.0, 0.0)}
    node._model = SimpleNamespace(linked=lambda a, b: True)
    sent = {n: FakePub() for n in ("robot_1", "robot_2")}
    node._nbr = sent
    node._Neighbours = lambda names: SimpleNamespace(names=names, header=SimpleNamespace(stamp=None))
    node._rospy.Time = SimpleNamespace(now=lambda: 0)
    node._on_timer(None)
    assert sent["robot_1"].sent[-1].names == ["robot_2"]
    node._rx["robot_2"].connections = 0          # its node died; its body is still published
    node._on_timer(None)
    assert sent["robot_1"].sent[-1].names == []
    assert any("robot_2" in m and "off the air" in m for m in node._rospy.lines("warn"))


# --------------------------------------------------------------------------- 6. monitor

def monitor_node(offsets=None):
    from flykites.grid import Grid
    from flykites.ros.monitor_node import MissionMonitor, MonitorNode
    truth = np.zeros((40, 120), np.int8)
    truth[[0, -1], :] = 100
    truth[:, [0, -1]] = 100
    node = MonitorNode.__new__(MonitorNode)
    node.rospy = FakeRospy()
    node.lock = threading.Lock()
    node.wall0 = None
    node.core = MissionMonitor(Grid(truth, 0.1, (0.0, 0.0)), (1.0, 1.0), 0.15)
    node.frame = common.make_setup((40, 120), 0.1, (0.0, 0.0), ["robot_1"], (0.0, 0.0))
    node.map_offsets = dict(offsets or {})
    node.map_warned = {}
    return node


def test_the_monitor_places_a_gmapping_map_in_the_mission_frame():
    from flykites.ros.convert_extra import grid_msg_np
    node = monitor_node({"robot_1": (2.0, 1.0)})
    cells = np.full((8, 10), 20, np.int8)        # gmapping: a 10 x 8 map, probabilities below 50 are free
    cells[0, 0] = 90
    node._on_robot_map(grid_msg_np(cells, 0.1, (-0.5, -0.5), 4.0), "robot_1")
    # its frame starts at (2, 1) m in the mission frame: cells from (1.5, 0.5) m
    assert node.rospy.lines("warn") == []
    assert node.core.union[5, 15] == 100 and node.core.union[5:13, 16:25].max() == 0
    assert np.count_nonzero(node.core.union >= 0) == 80 and node.core.fleet_cov > 0
    assert node.core.last_time_s == 4.0


def test_the_monitor_drops_a_map_it_cannot_place_with_one_warning():
    from flykites.ros.convert_extra import grid_msg_np
    node = monitor_node()
    for _ in range(3):
        node._on_robot_map(grid_msg_np(np.zeros((8, 10), np.int8), 0.05, (0.0, 0.0), 1.0), "robot_1")
    (warn,) = node.rospy.lines("warn")
    assert "robot_1" in warn and "resolution" in warn
    assert np.count_nonzero(node.core.union >= 0) == 0
    with pytest.raises(ValueError):
        node.core.robot_map(np.zeros((8, 10), np.int8), 1.0)
    node._on_operator_map(grid_msg_np(np.zeros((40, 120), np.int8), 0.1, (0.0, 0.0), 2.0))
    assert node.core.operator_cov > 0.9
