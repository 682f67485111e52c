"""Conversions the ROS nodes need beyond :mod:`flykites.ros.convert`.

* agent events <-> ``flykites_msgs/AgentEvent`` (data as a JSON object);
* task detections <-> ``flykites_msgs/TaskDetection``;
* paths (waypoints in metres) <-> ``nav_msgs/Path``;
* occupancy grids as *numpy* messages (``rospy.numpy_msg``): the cells are
  serialised straight from the int8 array instead of through a Python list,
  which is what makes whole 650 x 570 maps at several hertz affordable.

Only the modules of :mod:`flykites.ros` import ROS message classes.
"""

import base64
import json
import math
from typing import Any, List, Sequence, Tuple

import numpy as np

import genpy
from geometry_msgs.msg import Point as PointMsg
from geometry_msgs.msg import Pose as PoseMsg
from geometry_msgs.msg import PoseStamped, Quaternion
from nav_msgs.msg import MapMetaData, OccupancyGrid, Path
from rospy.numpy_msg import numpy_msg

import flykites_msgs.msg as fm

from flykites.agents.interface import AgentEvent, TaskDetection
from flykites.outputs import plain
from flykites.ros.convert import MAP_FRAME, make_header, point_from_msg, point_to_msg

Point = Tuple[float, float]

NumpyOccupancyGrid = numpy_msg(OccupancyGrid)


# --------------------------------------------------------------------------- events

def event_to_msg(ev: AgentEvent) -> fm.AgentEvent:
    """interface.AgentEvent -> flykites_msgs/AgentEvent (``data`` a JSON object, keys sorted)."""
    data = {k: plain(v) for k, v in ev.data}
    return fm.AgentEvent(header=make_header(ev.time_s), time_s=float(ev.time_s), agent=ev.agent,
                         kind=ev.kind, data=json.dumps(data, sort_keys=True))


def event_from_msg(msg: fm.AgentEvent) -> AgentEvent:
    """Inverse of :func:`event_to_msg`; JSON lists come back as tuples (points)."""
    raw = json.loads(msg.data) if msg.data else {}

    def back(v: Any) -> Any:
        return tuple(back(x) for x in v) if isinstance(v, list) else v

    return AgentEvent(float(msg.time_s), msg.agent, msg.kind,
                      tuple(sorted((k, back(v)) for k, v in raw.items())))


# --------------------------------------------------------------------------- detections

def detection_to_msg(det: TaskDetection, robot: str, stamp_s: float) -> fm.TaskDetection:
    return fm.TaskDetection(header=make_header(stamp_s, MAP_FRAME), task_id=int(det.task_id),
                            location=point_to_msg(det.location), robot=robot)


def detection_from_msg(msg: fm.TaskDetection) -> TaskDetection:
    return TaskDetection(int(msg.task_id), point_from_msg(msg.location))


# --------------------------------------------------------------------------- paths

def path_to_msg(points: Sequence[Point], stamp_s: float = 0.0, frame_id: str = MAP_FRAME) -> Path:
    """Waypoints (x, y) in metres -> nav_msgs/Path (identity orientations)."""
    header = make_header(stamp_s, frame_id)
    poses = [PoseStamped(header=header,
                         pose=PoseMsg(position=PointMsg(x=float(x), y=float(y), z=0.0),
                                      orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
             for x, y in points]
    return Path(header=header, poses=poses)


def path_from_msg(msg: Path) -> List[Point]:
    return [(float(p.pose.position.x), float(p.pose.position.y)) for p in msg.poses]


# --------------------------------------------------------------------------- numpy grids

def grid_msg_np(data: np.ndarray, resolution: float, origin: Point, stamp_s: float = 0.0,
                frame_id: str = MAP_FRAME):
    """An OccupancyGrid (numpy_msg class) whose ``data`` is the int8 array itself.

    ``data``: (h, w) int8, row 0 at the bottom; ``origin``: corner of cell (0, 0) in metres.
    Publish it on a publisher created with :data:`NumpyOccupancyGrid`.
    """
    data = np.ascontiguousarray(data, dtype=np.int8)
    height, width = data.shape
    stamp = genpy.Time.from_sec(max(float(stamp_s), 0.0))
    info = MapMetaData(map_load_time=stamp, resolution=float(resolution), width=int(width),
                       height=int(height),
                       origin=PoseMsg(position=PointMsg(x=float(origin[0]), y=float(origin[1]), z=0.0),
                                      orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
    return NumpyOccupancyGrid(header=make_header(stamp_s, frame_id), info=info, data=data.ravel())


def grid_array_np(msg) -> np.ndarray:
    """The cells of an OccupancyGrid (numpy or plain message), int8 (height, width)."""
    return np.asarray(msg.data, dtype=np.int8).reshape(int(msg.info.height), int(msg.info.width))


def grid_geometry(msg) -> Tuple[Tuple[int, int], float, Point]:
    """(shape (h, w), resolution m/cell, origin (x, y) m) of an OccupancyGrid."""
    res = float("%.7g" % msg.info.resolution)   # float32 on the wire
    return ((int(msg.info.height), int(msg.info.width)), res,
            (float(msg.info.origin.position.x), float(msg.info.origin.position.y)))


def to_mission_frame(cells: np.ndarray, resolution: float, origin: Point,
                     shape: Tuple[int, int], mission_res: float, mission_origin: Point) -> np.ndarray:
    """Place a map of another extent (e.g. gmapping's growing map) into the mission grid.

    Values are normalised to -1/0/100 (gmapping's probabilities: >= 50 occupied,
    0..49 free).  The resolutions must agree; the offset is rounded to whole cells
    and what falls outside the mission grid is dropped.  Returns int8 ``shape``.
    """
    if abs(resolution - mission_res) > 1e-6:
        raise ValueError("map resolution %.4f m differs from the mission's %.4f m" % (resolution, mission_res))
    src = np.where(cells < 0, -1, np.where(cells >= 50, 100, 0)).astype(np.int8)
    out = np.full(shape, -1, dtype=np.int8)
    dr = int(round((origin[1] - mission_origin[1]) / mission_res))
    dc = int(round((origin[0] - mission_origin[0]) / mission_res))
    h, w = src.shape
    r0, c0 = max(dr, 0), max(dc, 0)
    r1, c1 = min(dr + h, shape[0]), min(dc + w, shape[1])
    if r0 < r1 and c0 < c1:
        out[r0:r1, c0:c1] = src[r0 - dr:r1 - dr, c0 - dc:c1 - dc]
    return out


def map_in_mission_frame(msg, setup: Any, offset: Point = (0.0, 0.0)) -> np.ndarray:
    """The cells of an OccupancyGrid (e.g. ``/<robot>/map``: the stand-in's, in the
    mission frame, or gmapping's, of another size and origin) in the mission grid
    of ``setup`` (a MissionSetup: ``grid_shape``, ``resolution``, ``origin``).
    ``offset`` (m) is the origin of the map's frame in the mission frame (the
    robot's ``~map_offset``).  A map of the mission's geometry is taken as it is;
    any other goes through :func:`to_mission_frame`.  Raises ValueError when the
    map cannot be placed (another resolution, cells that do not fill the grid)."""
    shape, res, origin = grid_geometry(msg)
    origin = (origin[0] + float(offset[0]), origin[1] + float(offset[1]))
    if len(msg.data) != shape[0] * shape[1]:
        raise ValueError("%d cells for a %d x %d map" % (len(msg.data), shape[1], shape[0]))
    cells = grid_array_np(msg)
    mission_shape = (int(setup.grid_shape[0]), int(setup.grid_shape[1]))
    if shape != mission_shape or abs(res - setup.resolution) > 1e-9 or \
            max(abs(origin[0] - setup.origin[0]), abs(origin[1] - setup.origin[1])) > 1e-6:
        cells = to_mission_frame(cells, res, origin, mission_shape, setup.resolution, setup.origin)
    return cells


# --------------------------------------------------------------------------- other radio bodies
# Tagged JSON for a packets.py body (or field) that has no flykites_msgs message yet.
# Today no type needs it: every packets.py dataclass, RingChange, ChainPing and
# ChainNotice included, has its message and goes through flykites.ros.convert, and
# the nodes no longer send this kind.  It stays as the stopgap for a body added to
# packets.py before its message (message_drops_fields tells when that is the case).

DATACLASS_KIND = "flykites_dataclass"


def _encode(value: Any) -> Any:
    """Tagged JSON of a packets.py dataclass tree (tuples, arrays and dataclasses tagged)."""
    import dataclasses
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"__dc__": type(value).__name__,
                "f": {f.name: _encode(getattr(value, f.name)) for f in dataclasses.fields(value)}}
    if isinstance(value, np.ndarray):
        # raw bytes in base64: a 650 x 570 map costs milliseconds, not a 370k-item JSON list
        return {"__nd__": value.dtype.str, "shape": list(value.shape),
                "b64": base64.b64encode(np.ascontiguousarray(value).tobytes()).decode("ascii")}
    if isinstance(value, tuple):
        return {"__t__": [_encode(v) for v in value]}
    if isinstance(value, list):
        return [_encode(v) for v in value]
    if isinstance(value, dict):
        return {"__d__": [[_encode(k), _encode(v)] for k, v in value.items()]}
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        return {"__f__": repr(float(value))}      # +-inf and nan are not JSON; plain() would make them None
    return plain(value)


def _decode(value: Any) -> Any:
    from flykites.agents import packets
    if isinstance(value, list):
        return [_decode(v) for v in value]
    if not isinstance(value, dict):
        return value
    if "__dc__" in value:
        cls = getattr(packets, value["__dc__"], None)
        if cls is None or not isinstance(cls, type):
            raise ValueError("unknown radio body %r" % value["__dc__"])
        return cls(**{k: _decode(v) for k, v in value["f"].items()})
    if "__nd__" in value:
        raw = base64.b64decode(value["b64"])
        return np.frombuffer(raw, dtype=np.dtype(value["__nd__"])).reshape(value["shape"]).copy()
    if "__t__" in value:
        return tuple(_decode(v) for v in value["__t__"])
    if "__d__" in value:
        return {_decode(k): _decode(v) for k, v in value["__d__"]}
    if "__f__" in value:
        return float(value["__f__"])
    return value


def message_drops_fields(body: Any) -> bool:
    """Whether :func:`flykites.ros.convert.packet_to_msg` would lose part of ``body``: a
    dataclass field without a slot in the flykites_msgs message of the same name holds
    a non-default value (fields added to packets.py before their message)."""
    import dataclasses
    if not dataclasses.is_dataclass(body):
        return False
    msg_type = getattr(fm, type(body).__name__, None)
    if msg_type is None:
        return False
    slots = set(msg_type.__slots__)
    for f in dataclasses.fields(body):
        if f.name in slots:
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)  # type: ignore
        if getattr(body, f.name) != default:
            return True
    return False


def dataclass_body_to_blob(body: Any) -> bytes:
    """A radio body of :mod:`flykites.agents.packets` that :mod:`flykites.ros.convert` has
    no message for yet, as tagged JSON bytes (exact round trip, classes looked up only
    in ``flykites.agents.packets``)."""
    return json.dumps(_encode(body), sort_keys=True).encode("utf-8")


def dataclass_body_from_blob(blob: bytes) -> Any:
    return _decode(json.loads(bytes(blob).decode("utf-8")))


__all__ = ["DATACLASS_KIND", "message_drops_fields", "dataclass_body_to_blob", "dataclass_body_from_blob", "NumpyOccupancyGrid", "event_to_msg", "event_from_msg", "detection_to_msg",
           "detection_from_msg", "path_to_msg", "path_from_msg", "grid_msg_np", "grid_array_np",
           "grid_geometry", "to_mission_frame", "map_in_mission_frame"]
