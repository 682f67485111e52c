"""Round trips library type -> ROS message -> wire bytes -> message -> library type."""

import math

import numpy as np
import pytest

pytest.importorskip("rospy", reason="rospy is not installed (run scripts/setup_ros.sh)")
pytest.importorskip("flykites_msgs.msg",
                    reason="flykites_msgs is not built (run scripts/build_catkin.sh)")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import flykites_msgs.msg as fm  # noqa: E402
from geometry_msgs.msg import Pose2D, PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402

from flykites.agents.interface import MapPatch, Packet, Pose  # noqa: E402
from flykites.agents import packets  # noqa: E402
from flykites.agents.packets import (ChainNotice, ChainPing, DataExchange,  # noqa: E402
                                     MeetingAgreement, OperatorState, PlanEvent, RelayAssignment,
                                     RingChange, RobotState, TaskNews)
from flykites.grid import Grid  # noqa: E402
from flykites.ros import convert  # noqa: E402


def wire(msg):
    """The message after a trip through its ROS 1 serialisation."""
    return convert.deserialize(type(msg), convert.serialize(msg))


def random_map(shape, seed):
    rng = np.random.default_rng(seed)
    return rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=shape)


EVENT = PlanEvent("meet", "robot_2", (3.25, -1.5), 120.0)
RELAY_EVENT = PlanEvent("relay", "operator", (0.1, 0.2), 33.3, task_id=4)
STATE = RobotState("robot_1", (1.5, 2.5), 10.0, "messenger", plan=(EVENT, RELAY_EVENT),
                   pred="robot_3", succ="robot_2")
NEWS = TaskNews(7, (4.0, 5.0), "robot_2", 0.75, status="confirmed", duration_s=30.0,
                discovered_s=12.0, received_s=40.0, confirmed_s=52.5, done_s=70.0, stamp_s=52.5, reason="ok")
OPERATOR = OperatorState((0.0, 0.5), (6.0, 7.0), 99.0)
RELAY = RelayAssignment(7, "robot_3", (2.0, 3.0), 1, chain=("robot_2", "robot_3", "robot_1"), stamp_s=60.0,
                        wait_since_s=45.0)
AGREEMENT = MeetingAgreement("robot_1", "robot_2", EVENT, partner_goals=((1.0, 2.0), (3.0, -4.0)),
                             messenger="robot_2", return_event=PlanEvent("return", "operator", (0.0, 0.0), 200.0))
RING = RingChange("robot_3", 61.0, pred="robot_4", succ="-", drop_partner="robot_2",
                  events=(EVENT, RELAY_EVENT), task_id=7)
PING = ChainPing(7, 64.25, linked_since_s=60.5)
NOTICE = ChainNotice(7, "done", 80.0, ring_changes=(RING, RingChange("robot_1", 80.0, succ="robot_3")),
                     relays=(RELAY,))


def full_exchange():
    return DataExchange("robot_1", 55.5, map=random_map((12, 17), seed=3), states=(STATE,),
                        returns=(("robot_1", 10.0), ("robot_2", 20.5)),
                        planned_returns=(("robot_2", 90.0),), tasks=(NEWS,), operator=OPERATOR,
                        relays=(RELAY,), meeting_with="robot_2", heard_s=50.0, ring_changes=(RING,))


def assert_exchange_equal(a: DataExchange, b: DataExchange) -> None:
    for field in ("sender", "stamp_s", "states", "returns", "planned_returns", "tasks",
                  "operator", "relays", "meeting_with", "heard_s", "ring_changes"):
        assert getattr(a, field) == getattr(b, field), field
    if a.map is None:
        assert b.map is None
    else:
        assert b.map.dtype == np.int8 and b.map.shape == a.map.shape
        np.testing.assert_array_equal(a.map, b.map)


@pytest.mark.parametrize("body", [EVENT, RELAY_EVENT, STATE, NEWS, OPERATOR, RELAY, AGREEMENT,
                                  RING, PING, NOTICE, RingChange("robot_2", 0.0),
                                  ChainNotice(3, "rejected", 9.0),
                                  RobotState("robot_4", (0.0, 0.0), 0.0, "idle"),
                                  TaskNews(1, (0.0, 0.0), "robot_1", 1.0),
                                  MeetingAgreement("robot_2", "robot_1", EVENT)],
                         ids=lambda b: type(b).__name__)
def test_packets_types_round_trip(body):
    msg = wire(convert.to_msg(body))
    assert msg._type == "flykites_msgs/" + type(body).__name__
    assert convert.from_msg(msg) == body


def test_message_fields_match_dataclass_fields():
    import dataclasses
    classes = [v for v in vars(packets).values()
               if isinstance(v, type) and dataclasses.is_dataclass(v) and v.__module__ == packets.__name__]
    # every dataclass of packets.py, the relay-mode ones included, has its message
    assert {RingChange, ChainPing, ChainNotice, DataExchange, MeetingAgreement} <= set(classes)
    for cls in classes:
        names = [f.name for f in dataclasses.fields(cls)]
        assert hasattr(fm, cls.__name__), "no flykites_msgs/%s" % cls.__name__
        assert list(getattr(fm, cls.__name__).__slots__) == names, cls.__name__
        assert cls in convert._TO_MSG and "flykites_msgs/" + cls.__name__ in convert._FROM_MSG, cls.__name__


def _ros_type(hint) -> str:
    """The message field type that mirrors a dataclass field annotation."""
    import dataclasses
    import typing
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is np.ndarray:
        return "nav_msgs/OccupancyGrid"
    if dataclasses.is_dataclass(hint):
        return "flykites_msgs/" + hint.__name__
    if origin is typing.Union:                       # Optional[X]: a list of 0 or 1
        inner = [a for a in args if a is not type(None)]
        return _ros_type(inner[0]) + "[]"
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return _ros_type(args[0]) + "[]"
    if origin is tuple and args == (float, float):
        return "geometry_msgs/Point"
    if origin is tuple and args == (str, float):
        return "flykites_msgs/NamedTime"
    return {str: "string", float: "float64", int: "int32", bool: "bool"}[hint]


def test_message_field_types_match_dataclass_annotations():
    """One to one includes the types: an int field is int32, a float float64, a
    point geometry_msgs/Point, a tuple an array, an Optional a list of 0 or 1."""
    import dataclasses
    import typing
    for cls in [v for v in vars(packets).values()
                if isinstance(v, type) and dataclasses.is_dataclass(v) and v.__module__ == packets.__name__]:
        msg = getattr(fm, cls.__name__)
        hints = typing.get_type_hints(cls)
        for name, ros in zip(msg.__slots__, msg._slot_types):
            assert ros == _ros_type(hints[name]), "%s.%s: %s vs %s" % (cls.__name__, name, ros, hints[name])


def test_round_trip_fixtures_set_every_field_away_from_its_default():
    """A field the conversion dropped would come back as its default: the round
    trips only catch that when some fixture sets the field to something else."""
    import dataclasses
    bodies = [EVENT, RELAY_EVENT, STATE, NEWS, OPERATOR, RELAY, AGREEMENT, RING, PING, NOTICE, full_exchange()]
    for cls in {type(b) for b in bodies}:
        for f in dataclasses.fields(cls):
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                continue
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            assert any(not _same(getattr(b, f.name), default) for b in bodies if type(b) is cls), \
                "%s.%s is never set in the fixtures" % (cls.__name__, f.name)


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b)
    return a == b


def test_radio_packet_has_one_slot_per_non_blob_body():
    slots = fm.RadioPacket.__slots__
    assert {"data", "agreement", "ping", "notice", "kind", "blob"} <= set(slots)
    assert fm.RadioPacket._slot_types[slots.index("ping")] == "flykites_msgs/ChainPing[]"
    assert fm.RadioPacket._slot_types[slots.index("notice")] == "flykites_msgs/ChainNotice[]"


def test_data_exchange_round_trip_with_map_and_frame():
    data = full_exchange()
    msg = wire(convert.data_exchange_to_msg(data, resolution=0.1, origin=(-2.0, 3.0)))
    assert len(msg.map) == 1 and len(msg.operator) == 1
    grid_msg = msg.map[0]
    assert grid_msg.header.frame_id == "map"
    assert (grid_msg.info.width, grid_msg.info.height) == (17, 12)
    assert (grid_msg.info.origin.position.x, grid_msg.info.origin.position.y) == (-2.0, 3.0)
    # row 0 of the array is the first row of OccupancyGrid.data (the bottom row)
    assert list(grid_msg.data[:17]) == data.map[0].tolist()
    assert_exchange_equal(data, convert.data_exchange_from_msg(msg))


def test_data_exchange_without_optionals():
    data = DataExchange("operator", 1.0)
    msg = wire(convert.to_msg(data))
    assert msg.map == [] and msg.operator == []
    assert_exchange_equal(data, convert.from_msg(msg))


def test_grid_round_trip_keeps_decimal_resolution():
    grid = Grid(random_map((9, 5), seed=1), resolution=0.1, origin=(1.25, -0.5))
    msg = wire(convert.grid_to_msg(grid, stamp_s=3.0))
    assert msg.header.frame_id == "map" and msg.header.stamp.to_sec() == 3.0
    back = convert.grid_from_msg(msg)
    assert back.resolution == 0.1 and back.origin == (1.25, -0.5)
    np.testing.assert_array_equal(back.data, grid.data)
    assert convert.from_msg(msg).shape == (9, 5)


def test_map_patch_window_corner():
    patch = MapPatch(row0=4, col0=7, data=random_map((3, 6), seed=2))
    msg = wire(convert.patch_to_msg(patch, resolution=0.05, origin=(-1.0, -2.0)))
    assert msg.info.origin.position.x == pytest.approx(-1.0 + 7 * 0.05)
    assert msg.info.origin.position.y == pytest.approx(-2.0 + 4 * 0.05)
    back = convert.patch_from_msg(msg, resolution=0.05, origin=(-1.0, -2.0))
    assert (back.row0, back.col0) == (4, 7)
    np.testing.assert_array_equal(back.data, patch.data)


def test_pose_conversions():
    pose = Pose(1.0, -2.0, 2.5)
    p2 = wire(convert.to_msg(pose))
    assert isinstance(p2, Pose2D) and convert.from_msg(p2) == pose
    stamped = wire(convert.pose_to_stamped(pose, stamp_s=4.5))
    assert isinstance(stamped, PoseStamped) and stamped.header.frame_id == "map"
    back = convert.from_msg(stamped)
    assert (back.x, back.y) == (1.0, -2.0) and back.yaw == pytest.approx(2.5, abs=1e-12)
    odom = Odometry()
    odom.pose.pose = convert.pose_to_geometry(Pose(0.0, 0.0, -math.pi / 2))
    assert convert.pose_from_odometry(odom).yaw == pytest.approx(-math.pi / 2)


@given(yaw=st.floats(min_value=-math.pi + 1e-9, max_value=math.pi))
def test_yaw_quaternion_round_trip(yaw):
    assert convert.quaternion_to_yaw(convert.yaw_to_quaternion(yaw)) == pytest.approx(yaw, abs=1e-9)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
names = st.text(max_size=12)


@settings(max_examples=60, deadline=None)
@given(task_id=st.integers(-2**31, 2**31 - 1), point=st.tuples(finite, finite), robot=names,
       priority=finite, times=st.lists(finite, min_size=6, max_size=6), reason=names)
def test_task_news_round_trip_any_values(task_id, point, robot, priority, times, reason):
    news = TaskNews(task_id, point, robot, priority, "done", *times, reason=reason)
    assert convert.from_msg(wire(convert.to_msg(news))) == news


@pytest.mark.parametrize("body", [STATE, NEWS, OPERATOR, RELAY, EVENT, RING], ids=lambda b: type(b).__name__)
def test_packet_blob_bodies(body):
    packet = Packet("robot_1", "robot_2", body, sent_s=12.5)
    msg = wire(convert.packet_to_msg(packet))
    assert msg.kind == type(body).__name__ and not msg.data and not msg.agreement
    back = convert.msg_to_packet(msg)
    assert (back.src, back.dst, back.sent_s, back.body) == ("robot_1", "robot_2", 12.5, body)


def test_packet_data_agreement_json_and_none():
    data = full_exchange()
    msg = wire(convert.packet_to_msg(Packet("robot_1", None, data, 55.5), resolution=0.2, origin=(1.0, 1.0)))
    assert msg.dst == "" and len(msg.data) == 1 and msg.header.stamp.to_sec() == 55.5
    assert msg.data[0].map[0].info.origin.position.x == 1.0
    back = convert.msg_to_packet(msg)
    assert back.dst is None
    assert_exchange_equal(data, back.body)

    msg = wire(convert.packet_to_msg(Packet("robot_2", "robot_1", AGREEMENT, 3.0)))
    assert len(msg.agreement) == 1 and convert.msg_to_packet(msg).body == AGREEMENT

    hello = {"hello": [1, 2.5, "x"], "n": None}
    assert convert.msg_to_packet(wire(convert.packet_to_msg(Packet("a", "b", hello)))).body == hello
    assert convert.msg_to_packet(wire(convert.packet_to_msg(Packet("a", "b", None)))).body is None


@pytest.mark.parametrize("body, slot", [(PING, "ping"), (NOTICE, "notice"),
                                        (ChainNotice(2, "rejected", 5.0), "notice")],
                         ids=["ping", "notice", "bare_notice"])
def test_packet_chain_bodies_use_their_slots(body, slot):
    packet = Packet("operator", "robot_3", body, sent_s=81.5)
    msg = wire(convert.packet_to_msg(packet))
    assert len(getattr(msg, slot)) == 1 and msg.kind == "" and len(msg.blob) == 0
    others = {"data", "agreement", "ping", "notice"} - {slot}
    assert all(len(getattr(msg, o)) == 0 for o in others)
    back = convert.msg_to_packet(msg)
    assert (back.src, back.dst, back.sent_s, back.body) == ("operator", "robot_3", 81.5, body)


def test_data_exchange_ring_changes_keep_order_and_events():
    changes = (RING, RingChange("robot_1", 62.0, pred="robot_3", events=(RELAY_EVENT,)),
               RingChange("robot_5", 1.0))
    data = DataExchange("operator", 62.0, ring_changes=changes)
    back = convert.from_msg(wire(convert.to_msg(data)))
    assert back.ring_changes == changes
    assert back.ring_changes[0].events[1].task_id == 4


@settings(max_examples=40, deadline=None)
@given(task_id=st.integers(-2**31, 2**31 - 1), stamp=finite, status=names,
       robots=st.lists(names, max_size=3), origin=finite)
def test_chain_bodies_round_trip_any_values(task_id, stamp, status, robots, origin):
    changes = tuple(RingChange(r, stamp, pred=r, drop_partner=status, task_id=task_id) for r in robots)
    notice = ChainNotice(task_id, status, stamp, ring_changes=changes,
                         relays=tuple(RelayAssignment(task_id, r, (stamp, origin), i, chain=tuple(robots))
                                      for i, r in enumerate(robots)))
    assert convert.msg_to_packet(wire(convert.packet_to_msg(Packet("a", "b", notice)))).body == notice
    for since in (stamp, -math.inf):       # -inf: a sender that does not say
        ping = ChainPing(task_id, origin, linked_since_s=since)
        assert convert.msg_to_packet(wire(convert.packet_to_msg(Packet("a", "b", ping)))).body == ping


def test_unsupported_bodies_are_refused():
    with pytest.raises(TypeError):
        convert.packet_to_msg(Packet("a", "b", object()))
    with pytest.raises(TypeError):
        convert.packet_to_msg(Packet("a", "b", {"x": float("nan")}))
    with pytest.raises(TypeError):
        convert.to_msg(object())
    with pytest.raises(ValueError):
        convert.msg_to_packet(fm.RadioPacket(src="a", kind="Unknown", blob=b"\x00"))
    with pytest.raises(ValueError):
        convert.grid_to_msg(Grid(np.zeros(4, dtype=np.int8)))


def test_occupancy_grid_type_is_nav_msgs():
    assert isinstance(convert.grid_to_msg(Grid(np.zeros((2, 2), dtype=np.int8))), OccupancyGrid)
