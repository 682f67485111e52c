"""Conversions between the library's plain types and ROS 1 messages.

Every type of :mod:`flykites.agents.packets` has a one-to-one message in
``flykites_msgs`` with the same field names; points become
``geometry_msgs/Point`` with ``z = 0``; optional fields become arrays of 0 or
1 element; ``(name, time)`` pairs become ``flykites_msgs/NamedTime``.  Maps are
``nav_msgs/OccupancyGrid`` in the frame ``"map"`` (row 0 at the bottom, as in
:mod:`flykites.grid`).

The generic entry points are :func:`to_msg` / :func:`from_msg` (dispatch on the
type) and :func:`packet_to_msg` / :func:`msg_to_packet` for the radio envelope.
"""

import io
import json
import math
from typing import Any, Callable, Dict, Optional, Tuple, Type

import numpy as np

import genpy
from geometry_msgs.msg import Point as PointMsg
from geometry_msgs.msg import Pose as PoseMsg
from geometry_msgs.msg import Pose2D, PoseStamped, Quaternion
from nav_msgs.msg import MapMetaData, OccupancyGrid, Odometry
from std_msgs.msg import Header

import flykites_msgs.msg as fm

from flykites.agents.interface import MapPatch, Packet, Pose
from flykites.agents.packets import (ChainNotice, ChainPing, DataExchange, MeetingAgreement, OperatorState,
                                     PlanEvent, RelayAssignment, RingChange, RobotState, TaskNews)
from flykites.grid import Grid

Point = Tuple[float, float]

MAP_FRAME = "map"
JSON_KIND = "json"


# --------------------------------------------------------------------------- geometry

def point_to_msg(point: Point) -> PointMsg:
    """(x, y) metres -> geometry_msgs/Point with z = 0."""
    return PointMsg(x=float(point[0]), y=float(point[1]), z=0.0)


def point_from_msg(msg: PointMsg) -> Point:
    """geometry_msgs/Point -> (x, y) metres (z dropped)."""
    return (float(msg.x), float(msg.y))


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """A rotation of ``yaw`` radians about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def quaternion_to_yaw(q: Quaternion) -> float:
    """The yaw (radians, in (-pi, pi]) of a quaternion; roll and pitch are ignored."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_to_msg(pose: Pose) -> Pose2D:
    """interface.Pose -> geometry_msgs/Pose2D (metres, radians)."""
    return Pose2D(x=float(pose.x), y=float(pose.y), theta=float(pose.yaw))


def pose_from_msg(msg: Pose2D) -> Pose:
    return Pose(float(msg.x), float(msg.y), float(msg.theta))


def pose_to_geometry(pose: Pose) -> PoseMsg:
    """interface.Pose -> geometry_msgs/Pose (z = 0, rotation about z)."""
    return PoseMsg(position=PointMsg(x=float(pose.x), y=float(pose.y), z=0.0),
                   orientation=yaw_to_quaternion(float(pose.yaw)))


def pose_from_geometry(msg: PoseMsg) -> Pose:
    return Pose(float(msg.position.x), float(msg.position.y), quaternion_to_yaw(msg.orientation))


def pose_to_stamped(pose: Pose, stamp_s: float = 0.0, frame_id: str = MAP_FRAME) -> PoseStamped:
    """interface.Pose -> geometry_msgs/PoseStamped at time ``stamp_s`` (seconds)."""
    return PoseStamped(header=make_header(stamp_s, frame_id), pose=pose_to_geometry(pose))


def pose_from_stamped(msg: PoseStamped) -> Pose:
    return pose_from_geometry(msg.pose)


def pose_from_odometry(msg: Odometry) -> Pose:
    """The pose part of a nav_msgs/Odometry (e.g. ``/<name>/ground_truth``)."""
    return pose_from_geometry(msg.pose.pose)


def make_header(stamp_s: float = 0.0, frame_id: str = "") -> Header:
    """A std_msgs/Header at ``stamp_s`` seconds (negative times are clamped to 0)."""
    return Header(stamp=genpy.Time.from_sec(max(float(stamp_s), 0.0)), frame_id=frame_id)


# --------------------------------------------------------------------------- grids

def _resolution_from_msg(value: float) -> float:
    # MapMetaData.resolution is float32: 0.1 arrives as 0.10000000149; 7 significant
    # digits give back the decimal value that was sent.
    return float("%.7g" % value)


def _grid_msg(data: np.ndarray, resolution: float, origin: Point, stamp_s: float,
              frame_id: str) -> OccupancyGrid:
    data = np.asarray(data)
    if data.ndim != 2:
        raise ValueError("an occupancy grid must be 2-D, got shape %s" % (data.shape,))
    height, width = data.shape
    info = MapMetaData(map_load_time=genpy.Time.from_sec(max(float(stamp_s), 0.0)),
                       resolution=float(resolution), width=int(width), height=int(height),
                       origin=PoseMsg(position=PointMsg(x=float(origin[0]), y=float(origin[1]), z=0.0),
                                      orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
    # Row-major with row 0 at the bottom: exactly OccupancyGrid's layout.
    return OccupancyGrid(header=make_header(stamp_s, frame_id), info=info,
                         data=data.astype(np.int8, copy=False).ravel().tolist())


def _grid_array(msg: OccupancyGrid) -> np.ndarray:
    """The cells of an OccupancyGrid, int8, shape (height, width)."""
    return np.asarray(msg.data, dtype=np.int8).reshape(int(msg.info.height), int(msg.info.width))


def grid_to_msg(grid: Grid, stamp_s: float = 0.0, frame_id: str = MAP_FRAME) -> OccupancyGrid:
    """A whole :class:`Grid` -> nav_msgs/OccupancyGrid (origin = corner of cell (0, 0))."""
    return _grid_msg(grid.data, grid.resolution, grid.origin, stamp_s, frame_id)


def grid_from_msg(msg: OccupancyGrid) -> Grid:
    """nav_msgs/OccupancyGrid -> :class:`Grid` (the origin's rotation must be identity)."""
    return Grid(_grid_array(msg), _resolution_from_msg(msg.info.resolution),
                (float(msg.info.origin.position.x), float(msg.info.origin.position.y)))


def patch_to_msg(patch: MapPatch, resolution: float, origin: Point, stamp_s: float = 0.0,
                 frame_id: str = MAP_FRAME) -> OccupancyGrid:
    """A sensor window of the mission grid (``resolution`` m/cell, corner ``origin``) ->
    an OccupancyGrid whose ``info.origin`` is the window's own corner."""
    corner = (origin[0] + patch.col0 * resolution, origin[1] + patch.row0 * resolution)
    return _grid_msg(patch.data, resolution, corner, stamp_s, frame_id)


def patch_from_msg(msg: OccupancyGrid, resolution: float, origin: Point) -> MapPatch:
    """Inverse of :func:`patch_to_msg` for a mission grid with ``resolution`` and ``origin``."""
    col0 = int(round((msg.info.origin.position.x - origin[0]) / resolution))
    row0 = int(round((msg.info.origin.position.y - origin[1]) / resolution))
    return MapPatch(row0, col0, _grid_array(msg))


# --------------------------------------------------------------------------- packets.py bodies

def plan_event_to_msg(event: PlanEvent) -> fm.PlanEvent:
    return fm.PlanEvent(kind=event.kind, partner=event.partner, point=point_to_msg(event.point),
                        time_s=float(event.time_s), task_id=int(event.task_id))


def plan_event_from_msg(msg: fm.PlanEvent) -> PlanEvent:
    return PlanEvent(kind=msg.kind, partner=msg.partner, point=point_from_msg(msg.point),
                     time_s=float(msg.time_s), task_id=int(msg.task_id))


def robot_state_to_msg(state: RobotState) -> fm.RobotState:
    return fm.RobotState(name=state.name, point=point_to_msg(state.point),
                         stamp_s=float(state.stamp_s), mode=state.mode,
                         plan=[plan_event_to_msg(e) for e in state.plan],
                         pred=state.pred, succ=state.succ)


def robot_state_from_msg(msg: fm.RobotState) -> RobotState:
    return RobotState(name=msg.name, point=point_from_msg(msg.point), stamp_s=float(msg.stamp_s),
                      mode=msg.mode, plan=tuple(plan_event_from_msg(e) for e in msg.plan),
                      pred=msg.pred, succ=msg.succ)


def task_news_to_msg(news: TaskNews) -> fm.TaskNews:
    return fm.TaskNews(task_id=int(news.task_id), point=point_to_msg(news.point), robot=news.robot,
                       priority=float(news.priority), status=news.status,
                       duration_s=float(news.duration_s), discovered_s=float(news.discovered_s),
                       received_s=float(news.received_s), confirmed_s=float(news.confirmed_s),
                       done_s=float(news.done_s), stamp_s=float(news.stamp_s), reason=news.reason)


def task_news_from_msg(msg: fm.TaskNews) -> TaskNews:
    return TaskNews(task_id=int(msg.task_id), point=point_from_msg(msg.point), robot=msg.robot,
                    priority=float(msg.priority), status=msg.status,
                    duration_s=float(msg.duration_s), discovered_s=float(msg.discovered_s),
                    received_s=float(msg.received_s), confirmed_s=float(msg.confirmed_s),
                    done_s=float(msg.done_s), stamp_s=float(msg.stamp_s), reason=msg.reason)


def operator_state_to_msg(state: OperatorState) -> fm.OperatorState:
    return fm.OperatorState(point=point_to_msg(state.point), target=point_to_msg(state.target),
                            stamp_s=float(state.stamp_s))


def operator_state_from_msg(msg: fm.OperatorState) -> OperatorState:
    return OperatorState(point=point_from_msg(msg.point), target=point_from_msg(msg.target),
                         stamp_s=float(msg.stamp_s))


def relay_assignment_to_msg(relay: RelayAssignment) -> fm.RelayAssignment:
    return fm.RelayAssignment(task_id=int(relay.task_id), robot=relay.robot,
                              anchor=point_to_msg(relay.anchor), index=int(relay.index),
                              chain=list(relay.chain), stamp_s=float(relay.stamp_s),
                              wait_since_s=float(relay.wait_since_s))


def relay_assignment_from_msg(msg: fm.RelayAssignment) -> RelayAssignment:
    return RelayAssignment(task_id=int(msg.task_id), robot=msg.robot,
                           anchor=point_from_msg(msg.anchor), index=int(msg.index),
                           chain=tuple(msg.chain), stamp_s=float(msg.stamp_s),
                           wait_since_s=float(msg.wait_since_s))


def ring_change_to_msg(change: RingChange) -> fm.RingChange:
    return fm.RingChange(robot=change.robot, stamp_s=float(change.stamp_s), pred=change.pred,
                         succ=change.succ, drop_partner=change.drop_partner,
                         events=[plan_event_to_msg(e) for e in change.events],
                         task_id=int(change.task_id))


def ring_change_from_msg(msg: fm.RingChange) -> RingChange:
    return RingChange(robot=msg.robot, stamp_s=float(msg.stamp_s), pred=msg.pred, succ=msg.succ,
                      drop_partner=msg.drop_partner,
                      events=tuple(plan_event_from_msg(e) for e in msg.events),
                      task_id=int(msg.task_id))


def chain_ping_to_msg(ping: ChainPing) -> fm.ChainPing:
    return fm.ChainPing(task_id=int(ping.task_id), origin_s=float(ping.origin_s),
                        linked_since_s=float(ping.linked_since_s))


def chain_ping_from_msg(msg: fm.ChainPing) -> ChainPing:
    return ChainPing(task_id=int(msg.task_id), origin_s=float(msg.origin_s),
                     linked_since_s=float(msg.linked_since_s))


def chain_notice_to_msg(notice: ChainNotice) -> fm.ChainNotice:
    return fm.ChainNotice(task_id=int(notice.task_id), status=notice.status,
                          stamp_s=float(notice.stamp_s),
                          ring_changes=[ring_change_to_msg(c) for c in notice.ring_changes],
                          relays=[relay_assignment_to_msg(r) for r in notice.relays])


def chain_notice_from_msg(msg: fm.ChainNotice) -> ChainNotice:
    return ChainNotice(task_id=int(msg.task_id), status=msg.status, stamp_s=float(msg.stamp_s),
                       ring_changes=tuple(ring_change_from_msg(c) for c in msg.ring_changes),
                       relays=tuple(relay_assignment_from_msg(r) for r in msg.relays))


def _named_times_to_msg(pairs: Tuple[Tuple[str, float], ...]) -> list:
    return [fm.NamedTime(name=name, time_s=float(t)) for name, t in pairs]


def _named_times_from_msg(msgs: list) -> Tuple[Tuple[str, float], ...]:
    return tuple((m.name, float(m.time_s)) for m in msgs)


def data_exchange_to_msg(data: DataExchange, resolution: float = 0.1,
                         origin: Point = (0.0, 0.0)) -> fm.DataExchange:
    """``resolution`` (m/cell) and ``origin`` (m) place ``data.map`` in the map frame;
    they are the mission's (MissionSetup), since the dataclass holds only the cells."""
    maps = [] if data.map is None else [_grid_msg(data.map, resolution, origin, data.stamp_s, MAP_FRAME)]
    return fm.DataExchange(
        sender=data.sender, stamp_s=float(data.stamp_s), map=maps,
        states=[robot_state_to_msg(s) for s in data.states],
        returns=_named_times_to_msg(data.returns),
        planned_returns=_named_times_to_msg(data.planned_returns),
        tasks=[task_news_to_msg(t) for t in data.tasks],
        operator=[] if data.operator is None else [operator_state_to_msg(data.operator)],
        relays=[relay_assignment_to_msg(r) for r in data.relays],
        meeting_with=data.meeting_with, heard_s=float(data.heard_s),
        ring_changes=[ring_change_to_msg(c) for c in data.ring_changes])


def data_exchange_from_msg(msg: fm.DataExchange) -> DataExchange:
    return DataExchange(
        sender=msg.sender, stamp_s=float(msg.stamp_s),
        map=_grid_array(msg.map[0]) if msg.map else None,
        states=tuple(robot_state_from_msg(s) for s in msg.states),
        returns=_named_times_from_msg(msg.returns),
        planned_returns=_named_times_from_msg(msg.planned_returns),
        tasks=tuple(task_news_from_msg(t) for t in msg.tasks),
        operator=operator_state_from_msg(msg.operator[0]) if msg.operator else None,
        relays=tuple(relay_assignment_from_msg(r) for r in msg.relays),
        meeting_with=msg.meeting_with, heard_s=float(msg.heard_s),
        ring_changes=tuple(ring_change_from_msg(c) for c in msg.ring_changes))


def meeting_agreement_to_msg(agreement: MeetingAgreement) -> fm.MeetingAgreement:
    ret = agreement.return_event
    return fm.MeetingAgreement(planner=agreement.planner, partner=agreement.partner,
                               next_meeting=plan_event_to_msg(agreement.next_meeting),
                               partner_goals=[point_to_msg(p) for p in agreement.partner_goals],
                               messenger=agreement.messenger,
                               return_event=[] if ret is None else [plan_event_to_msg(ret)])


def meeting_agreement_from_msg(msg: fm.MeetingAgreement) -> MeetingAgreement:
    return MeetingAgreement(planner=msg.planner, partner=msg.partner,
                            next_meeting=plan_event_from_msg(msg.next_meeting),
                            partner_goals=tuple(point_from_msg(p) for p in msg.partner_goals),
                            messenger=msg.messenger,
                            return_event=plan_event_from_msg(msg.return_event[0]) if msg.return_event else None)


# --------------------------------------------------------------------------- generic dispatch

_TO_MSG: Dict[type, Callable[[Any], Any]] = {
    PlanEvent: plan_event_to_msg,
    RobotState: robot_state_to_msg,
    TaskNews: task_news_to_msg,
    OperatorState: operator_state_to_msg,
    RelayAssignment: relay_assignment_to_msg,
    RingChange: ring_change_to_msg,
    ChainPing: chain_ping_to_msg,
    ChainNotice: chain_notice_to_msg,
    DataExchange: data_exchange_to_msg,
    MeetingAgreement: meeting_agreement_to_msg,
    Pose: pose_to_msg,
    Grid: grid_to_msg,
}

# Keyed by the ROS type name ("pkg/Name"), which every genpy message carries in ``_type``.
_FROM_MSG: Dict[str, Callable[[Any], Any]] = {
    "flykites_msgs/PlanEvent": plan_event_from_msg,
    "flykites_msgs/RobotState": robot_state_from_msg,
    "flykites_msgs/TaskNews": task_news_from_msg,
    "flykites_msgs/OperatorState": operator_state_from_msg,
    "flykites_msgs/RelayAssignment": relay_assignment_from_msg,
    "flykites_msgs/RingChange": ring_change_from_msg,
    "flykites_msgs/ChainPing": chain_ping_from_msg,
    "flykites_msgs/ChainNotice": chain_notice_from_msg,
    "flykites_msgs/DataExchange": data_exchange_from_msg,
    "flykites_msgs/MeetingAgreement": meeting_agreement_from_msg,
    "geometry_msgs/Pose2D": pose_from_msg,
    "geometry_msgs/Pose": pose_from_geometry,
    "geometry_msgs/PoseStamped": pose_from_stamped,
    "nav_msgs/Odometry": pose_from_odometry,
    "nav_msgs/OccupancyGrid": grid_from_msg,
}

# Bodies carried as serialised messages in RadioPacket.blob; kind = the type's name.
_BLOB_BODIES = (PlanEvent, RobotState, TaskNews, OperatorState, RelayAssignment, RingChange)
_BLOB_TYPES: Dict[str, Type[genpy.Message]] = {
    t.__name__: getattr(fm, t.__name__) for t in _BLOB_BODIES}


def to_msg(obj: Any) -> genpy.Message:
    """The ROS message of a packets.py body, a Pose (Pose2D) or a Grid (OccupancyGrid).

    Maps inside a DataExchange get resolution 0.1 m and origin (0, 0); call
    :func:`data_exchange_to_msg` to give the mission's.  MapPatch needs the
    mission frame: use :func:`patch_to_msg`.
    """
    try:
        convert = _TO_MSG[type(obj)]
    except KeyError:
        raise TypeError("no ROS message for %s" % type(obj).__name__) from None
    return convert(obj)


def from_msg(msg: genpy.Message) -> Any:
    """Inverse of :func:`to_msg`; also reads Pose, PoseStamped and Odometry as a Pose."""
    try:
        convert = _FROM_MSG[msg._type]
    except (KeyError, AttributeError):
        raise TypeError("no library type for %s" % getattr(msg, "_type", type(msg).__name__)) from None
    return convert(msg)


def serialize(msg: genpy.Message) -> bytes:
    """The ROS 1 wire bytes of a message."""
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return buffer.getvalue()


def deserialize(msg_type: Type[genpy.Message], data: bytes) -> genpy.Message:
    msg = msg_type()
    msg.deserialize(data)
    return msg


def packet_to_msg(packet: Packet, resolution: float = 0.1, origin: Point = (0.0, 0.0),
                  stamp_s: Optional[float] = None) -> fm.RadioPacket:
    """interface.Packet -> flykites_msgs/RadioPacket.

    A DataExchange body goes in ``data``, a MeetingAgreement in ``agreement``,
    a ChainPing in ``ping``, a ChainNotice in ``notice``, the other packets.py bodies as serialised messages in ``blob`` with
    ``kind`` = their type name, and JSON values (dict, list, str, numbers) as
    ``kind = "json"``; ``None`` is no body.  ``dst`` None becomes "".
    ``resolution``/``origin`` place a DataExchange map; the header stamp is
    ``stamp_s`` or else ``sent_s``.
    """
    msg = fm.RadioPacket(header=make_header(packet.sent_s if stamp_s is None else stamp_s),
                         src=packet.src, dst=packet.dst or "", sent_s=float(packet.sent_s))
    body = packet.body
    if body is None:
        pass
    elif isinstance(body, DataExchange):
        msg.data = [data_exchange_to_msg(body, resolution, origin)]
    elif isinstance(body, MeetingAgreement):
        msg.agreement = [meeting_agreement_to_msg(body)]
    elif isinstance(body, ChainPing):
        msg.ping = [chain_ping_to_msg(body)]
    elif isinstance(body, ChainNotice):
        msg.notice = [chain_notice_to_msg(body)]
    elif type(body) in _BLOB_BODIES:
        msg.kind = type(body).__name__
        msg.blob = serialize(_TO_MSG[type(body)](body))
    else:
        try:
            text = json.dumps(body, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError):
            raise TypeError("cannot send a %s over the radio" % type(body).__name__) from None
        msg.kind = JSON_KIND
        msg.blob = text.encode("utf-8")
    return msg


def packet_problem(packet: Packet, grid_shape: Tuple[int, int]) -> Optional[str]:
    """Why a received packet cannot go to an agent of the mission grid
    ``grid_shape`` (rows, cols), or None when it can: a DataExchange whose map
    is empty or of another shape (the agents merge maps cell by cell, and a
    sender with another grid is not of this mission)."""
    body = packet.body
    if isinstance(body, DataExchange) and body.map is not None:
        shape = tuple(int(n) for n in np.shape(body.map))
        if len(shape) != 2 or 0 in shape:
            return "its map is empty (%s cells)" % (" x ".join(str(n) for n in shape) or "no")
        if shape != (int(grid_shape[0]), int(grid_shape[1])):
            return "its map is %d x %d cells, the mission grid %d x %d" % (shape[0], shape[1], grid_shape[0],
                                                                             grid_shape[1])
    return None


def msg_to_packet(msg: fm.RadioPacket) -> Packet:
    """flykites_msgs/RadioPacket -> interface.Packet (inverse of :func:`packet_to_msg`;
    JSON lists come back as lists, not tuples)."""
    body: Any = None
    if msg.data:
        body = data_exchange_from_msg(msg.data[0])
    elif msg.agreement:
        body = meeting_agreement_from_msg(msg.agreement[0])
    elif msg.ping:
        body = chain_ping_from_msg(msg.ping[0])
    elif msg.notice:
        body = chain_notice_from_msg(msg.notice[0])
    elif msg.kind == JSON_KIND:
        body = json.loads(bytes(msg.blob).decode("utf-8"))
    elif msg.kind in _BLOB_TYPES:
        body = _FROM_MSG["flykites_msgs/" + msg.kind](deserialize(_BLOB_TYPES[msg.kind], bytes(msg.blob)))
    elif msg.kind:
        raise ValueError("unknown RadioPacket kind %r" % msg.kind)
    return Packet(src=msg.src, dst=msg.dst or None, body=body, sent_s=float(msg.sent_s))


__all__ = [
    "MAP_FRAME", "point_to_msg", "point_from_msg", "yaw_to_quaternion", "quaternion_to_yaw",
    "pose_to_msg", "pose_from_msg", "pose_to_geometry", "pose_from_geometry", "pose_to_stamped",
    "pose_from_stamped", "pose_from_odometry", "make_header", "grid_to_msg", "grid_from_msg",
    "patch_to_msg", "patch_from_msg", "plan_event_to_msg", "plan_event_from_msg",
    "robot_state_to_msg", "robot_state_from_msg", "task_news_to_msg", "task_news_from_msg",
    "operator_state_to_msg", "operator_state_from_msg", "relay_assignment_to_msg",
    "relay_assignment_from_msg", "ring_change_to_msg", "ring_change_from_msg", "chain_ping_to_msg",
    "chain_ping_from_msg", "chain_notice_to_msg", "chain_notice_from_msg", "data_exchange_to_msg", "data_exchange_from_msg",
    "meeting_agreement_to_msg", "meeting_agreement_from_msg", "to_msg", "from_msg",
    "serialize", "deserialize", "packet_to_msg", "msg_to_packet", "packet_problem",
]
