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


