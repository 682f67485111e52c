"""The radio node: the pure routing rule, then the real node on a private roscore."""

import math
import threading
from typing import Dict, List

import numpy as np
import pytest

from flykites.agents.interface import Packet
from flykites.ros.radio_node import agent_topic, deliver, load_factory, neighbours_of


def within(range_m):
    return lambda a, b: math.hypot(a[0] - b[0], a[1] - b[1]) <= range_m


POSITIONS = {"robot_1": (0.0, 0.0), "robot_2": (3.0, 0.0), "robot_3": (9.0, 0.0), "operator": (0.0, 4.0)}


def test_deliver_directed_and_broadcast():
    to_2 = Packet("robot_1", "robot_2", "a")
    to_3 = Packet("robot_1", "robot_3", "b")       # 9 m: lost
    everyone = Packet("robot_1", None, "c")
    out = deliver([to_2, to_3, everyone], POSITIONS, within(5.0))
    assert out == [("robot_2", to_2), ("operator", everyone), ("robot_2", everyone)]


def test_deliver_unknown_positions_and_self():
    out = deliver([Packet("ghost", None, 1), Packet("robot_1", "ghost", 2), Packet("robot_1", "robot_1", 3)],
                  POSITIONS, within(100.0))
    assert out == []


def test_deliver_empty_dst_is_broadcast_and_uses_sender_to_receiver():
    calls = []

    def linked(a, b):
        calls.append((a, b))
        return b == POSITIONS["robot_3"]

    class Msg:  # a RadioPacket-like object: dst "" is a broadcast
        src, dst = "robot_2", ""

    msg = Msg()
    assert deliver([msg], POSITIONS, linked) == [("robot_3", msg)]
    assert all(a == POSITIONS["robot_2"] for a, _ in calls) and len(calls) == 3


def test_neighbours_of_is_symmetric_and_sorted():
    nbrs = neighbours_of(POSITIONS, within(5.0))
    assert nbrs == {"operator": ["robot_1", "robot_2"], "robot_1": ["operator", "robot_2"],
                    "robot_2": ["operator", "robot_1"], "robot_3": []}


def test_topics_and_factory():
    assert agent_topic("operator", "radio/rx") == "/operator/radio/rx"
    assert load_factory("math:hypot") is math.hypot
    with pytest.raises(ValueError):
        load_factory("no_colon")


# --------------------------------------------------------------------------- real roscore

# World: 20 m x 10 m at 0.1 m, free, with a wall at x in [10.0, 10.2) across the whole height.
RES = 0.1
WALL_COLS = slice(100, 102)


def wall_world() -> np.ndarray:
    data = np.zeros((100, 200), dtype=np.int8)
    data[:, WALL_COLS] = 100
    return data


class Inbox:
    """Collects what a topic receives."""

    def __init__(self) -> None:
        self.items: List = []
        self.lock = threading.Lock()

    def __call__(self, msg) -> None:
        with self.lock:
            self.items.append(msg)

    def snapshot(self) -> List:
        with self.lock:
            return list(self.items)


@pytest.fixture
def radio(ros_client, ros_launcher):
    """The flykites_radio node with robot_1, robot_2 and the operator, and this test's
    publishers and subscribers wired to it."""
    pytest.importorskip("flykites_msgs.msg", reason="flykites_msgs is not built (run scripts/build_catkin.sh)")
    from nav_msgs.msg import OccupancyGrid, Odometry

    from flykites.grid import Grid
    from flykites.ros import convert
    from flykites_msgs.msg import Neighbours, RadioPacket

    rospy = ros_client
    agents = ["robot_1", "robot_2", "operator"]
    wait_for = ros_launcher.wait_for
    proc = ros_launcher.node("flykites_radio", "__name:=radio_under_test",
                                "_agents:=[%s]" % ", ".join(agents), "_range_m:=5.0",
                                "_neighbours_rate_hz:=20.0")
    map_pub = rospy.Publisher("/world/map", OccupancyGrid, queue_size=1, latch=True)
    map_pub.publish(convert.grid_to_msg(Grid(wall_world(), RES, (0.0, 0.0))))
    truth = {n: rospy.Publisher(agent_topic(n, "ground_truth"), Odometry, queue_size=1, latch=True)
             for n in agents}
    tx = {n: rospy.Publisher(agent_topic(n, "radio/tx"), RadioPacket, queue_size=10) for n in agents}
    rx: Dict[str, Inbox] = {n: Inbox() for n in agents}
    nbrs: Dict[str, Inbox] = {n: Inbox() for n in agents}
    rx_subs = {n: rospy.Subscriber(agent_topic(n, "radio/rx"), RadioPacket, rx[n]) for n in agents}
    subs = list(rx_subs.values())
    subs += [rospy.Subscriber(agent_topic(n, "radio/neighbours"), Neighbours, nbrs[n]) for n in agents]

    def place(**where) -> None:
        for name, xy in where.items():
            odom = Odometry()
            odom.header.frame_id = "map"
            odom.pose.pose.position.x, odom.pose.pose.position.y = xy
            odom.pose.pose.orientation.w = 1.0
            truth[name].publish(odom)

    def heard_by(name: str):
        items = nbrs[name].snapshot()
        return items[-1].names if items else None

    def settle(name: str, expected: List[str]) -> None:
        """Wait until the node's neighbour list of ``name`` shows the new placement."""
        ok = wait_for(lambda: heard_by(name) == expected, timeout_s=15.0)
        assert ok, "neighbours of %s: %s, wanted %s\n%s" % (name, heard_by(name), expected, proc.log())

    def send(src: str, dst, body) -> None:
        tx[src].publish(convert.packet_to_msg(Packet(src, dst, body, sent_s=1.0)))

    # Every connection up before the first packet (rospy drops messages sent earlier).
    assert wait_for(lambda: all(p.get_num_connections() > 0 for p in tx.values())
                    and all(s.get_num_connections() > 0 for s in subs), timeout_s=20.0), proc.log()

    class Harness:
        pass

    def leave(name: str) -> None:
        """``name``'s node stops listening on its radio/rx (as when it dies)."""
        rx_subs.pop(name).unregister()

    def come_back(name: str) -> None:
        rx_subs[name] = rospy.Subscriber(agent_topic(name, "radio/rx"), RadioPacket, rx[name])

    h = Harness()
    h.place, h.settle, h.send, h.rx, h.proc, h.wait_for = place, settle, send, rx, proc, wait_for
    h.leave, h.come_back = leave, come_back
    yield h
    for s in subs[len(agents):] + list(rx_subs.values()):
        s.unregister()
    for p in list(truth.values()) + list(tx.values()) + [map_pub]:
        p.unregister()


def bodies(inbox: Inbox) -> List:
    from flykites.ros.convert import msg_to_packet
    return [msg_to_packet(m).body for m in inbox.snapshot()]


def test_radio_node_wall_line_of_sight_and_range(radio):
    # The operator stays 1 m from robot_1 in line of sight: a control receiver.  robot_1's
    # packets are routed in sending order, so once the operator has the later packet the
    # earlier one to robot_2 was decided too.
    radio.place(robot_1=(8.0, 5.0), operator=(7.0, 5.0), robot_2=(6.0, 4.0))
    radio.settle("robot_2", ["operator", "robot_1"])
    radio.send("robot_1", "robot_2", {"case": "near"})
    assert radio.wait_for(lambda: bodies(radio.rx["robot_2"]) == [{"case": "near"}], timeout_s=10.0)

    # robot_2 behind the wall, 3 m away: no line of sight.
    radio.place(robot_2=(11.0, 5.0))
    radio.settle("robot_2", [])
    radio.send("robot_1", "robot_2", {"case": "wall"})
    radio.send("robot_1", None, {"case": "wall-broadcast"})
    radio.send("robot_1", "operator", {"case": "control-1"})
    assert radio.wait_for(lambda: {"case": "control-1"} in bodies(radio.rx["operator"]), timeout_s=10.0)

    # Back in the open (an observable change), then 6.5 m away in line of sight: too far.
    radio.place(robot_2=(6.0, 4.0))
    radio.settle("robot_2", ["operator", "robot_1"])
    radio.place(robot_2=(1.5, 5.0))
    radio.settle("robot_2", [])
    radio.send("robot_1", "robot_2", {"case": "far"})
    radio.send("robot_1", "operator", {"case": "control-2"})
    assert radio.wait_for(lambda: {"case": "control-2"} in bodies(radio.rx["operator"]), timeout_s=10.0)
    radio.wait_for(lambda: False, timeout_s=0.3)  # let any stray delivery on the other topic land

    assert bodies(radio.rx["robot_2"]) == [{"case": "near"}]
    assert bodies(radio.rx["operator"]) == [{"case": "wall-broadcast"}, {"case": "control-1"},
                                            {"case": "control-2"}]
    assert radio.proc.alive(), radio.proc.log()
    assert all(m.src == "robot_1" for m in radio.rx["operator"].snapshot())


def test_an_agent_whose_node_left_is_nobodys_neighbour(radio):
    """robot_2's body stays where it is (its ground truth is still published),
    but nothing listens on its radio/rx any more: it is off the air until
    something listens again."""
    radio.place(robot_1=(8.0, 5.0), operator=(7.0, 5.0), robot_2=(6.0, 4.0))
    radio.settle("robot_1", ["operator", "robot_2"])
    radio.leave("robot_2")
    radio.settle("robot_1", ["operator"])
    radio.settle("operator", ["robot_1"])
    radio.come_back("robot_2")
    radio.settle("robot_1", ["operator", "robot_2"])
    assert radio.wait_for(lambda: "robot_2 no longer listens" in radio.proc.log(), timeout_s=5.0), radio.proc.log()
    assert radio.proc.alive(), radio.proc.log()


class _FakeRospy:
    """Just what RadioNode._publish touches."""

    class ROSException(Exception):
        pass

    def __init__(self):
        self.down = False

    def is_shutdown(self):
        return self.down


class _ClosingTopic:
    """A publisher whose topic rospy closes at shutdown, as a timer still running then sees it."""

    def __init__(self, fake):
        self.fake, self.sent = fake, []

    def publish(self, msg):
        if self.fake.down:
            raise self.fake.ROSException("topic was closed during publish()")
        self.sent.append(msg)


def test_publish_goes_quiet_at_shutdown_but_not_before():
    from flykites.ros.radio_node import RadioNode
    node = RadioNode.__new__(RadioNode)       # no master: only the publishing rule is under test
    fake = _FakeRospy()
    node._rospy = fake
    topic = _ClosingTopic(fake)
    node._publish(topic, "a")
    assert topic.sent == ["a"]
    fake.down = True
    node._publish(topic, "b")                 # shutting down: dropped, no traceback
    assert topic.sent == ["a"]

    class Broken(_ClosingTopic):
        def publish(self, msg):
            raise self.fake.ROSException("a real fault")

    class ClosedMidway(_ClosingTopic):
        def publish(self, msg):
            self.fake.down = True             # shutdown begins while the message is on its way
            super().publish(msg)

    fake.down = False
    node._publish(ClosedMidway(fake), "c")    # no traceback either
    fake.down = False
    with pytest.raises(_FakeRospy.ROSException):
        node._publish(Broken(fake), "d")      # a fault while running still surfaces


class _ParamRospy:
    """A rospy stand-in for the radio's entry point: parameters only."""

    def __init__(self, params):
        self.params = params

    def init_node(self, *args, **kwargs):
        pass

    def get_param(self, name, default=None):
        return self.params.get(name, default)

    def spin(self):
        pass


@pytest.mark.parametrize("params, expected", [
    ({}, 3.5),                                    # the mission config's link range
    ({"~range_m": 7.0}, 7.0),                     # an explicit override wins
])
def test_the_radio_takes_its_range_from_the_mission_config(monkeypatch, tmp_path, params, expected):
    """The agents plan with config.link_range_m and the monitor checks Def. 2 with
    it: the radio node must use the same range unless told otherwise."""
    import sys

    from flykites.ros import radio_node

    cfg = tmp_path / "short_links.yaml"
    cfg.write_text("flykites:\n  link_range_m: 3.5\n")
    made = []
    monkeypatch.setitem(sys.modules, "rospy", _ParamRospy(dict(params, **{"~agents": "robot_1,operator",
                                                                          "~config": str(cfg)})))
    monkeypatch.setattr(radio_node, "RadioNode", lambda agents, range_m, *rest: made.append((agents, range_m)))
    radio_node.main([])
    assert made == [(["robot_1", "operator"], expected)]
