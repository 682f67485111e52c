"""The operator display as visualization_msgs messages (rospy/genpy types).

The geometry is decided in :mod:`flykites.eval.scene` (ROS-free); this module
only turns :class:`~flykites.eval.scene.MarkerSpec` shapes into
``visualization_msgs/Marker`` and builds scenes from ROS-side data
(``flykites_msgs/MissionStatus`` plus agent positions).
"""

from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import genpy
from geometry_msgs.msg import Point as PointMsg
from geometry_msgs.msg import Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from flykites.eval.scene import (ChainView, MarkerSpec, RobotView, Scene, TaskView, plan_overlays,
                                 scene_markers)

Point = Tuple[float, float]

MAP_FRAME = "map"
MARKER_TOPIC = "/flykites/markers"

SHAPE_TYPES: Dict[str, int] = {
    "cube": Marker.CUBE, "sphere": Marker.SPHERE, "cylinder": Marker.CYLINDER,
    "line_strip": Marker.LINE_STRIP, "cube_list": Marker.CUBE_LIST, "sphere_list": Marker.SPHERE_LIST,
    "text": Marker.TEXT_VIEW_FACING,
}
_SINGLE = ("cube", "sphere", "cylinder", "text")


def _header(stamp_s: float, frame_id: str) -> Header:
    return Header(stamp=genpy.Time.from_sec(max(float(stamp_s), 0.0)), frame_id=frame_id)


def spec_to_marker(spec: MarkerSpec, stamp_s: float = 0.0, frame_id: str = MAP_FRAME) -> Marker:
    """One MarkerSpec -> visualization_msgs/Marker (action ADD, no lifetime)."""
    single = spec.shape in _SINGLE
    at = spec.points[0] if single else (0.0, 0.0, 0.0)
    return Marker(header=_header(stamp_s, frame_id), ns=spec.ns, id=int(spec.id), type=SHAPE_TYPES[spec.shape],
                  action=Marker.ADD,
                  pose=Pose(position=PointMsg(x=at[0], y=at[1], z=at[2]),
                            orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                  scale=Vector3(x=spec.scale[0], y=spec.scale[1], z=spec.scale[2]),
                  color=ColorRGBA(r=spec.color[0], g=spec.color[1], b=spec.color[2], a=spec.color[3]),
                  points=[] if single else [PointMsg(x=p[0], y=p[1], z=p[2]) for p in spec.points],
                  text=spec.text, frame_locked=False)


def delete_all_marker(stamp_s: float = 0.0, frame_id: str = MAP_FRAME) -> Marker:
    """A DELETEALL marker: clears the previous frame before the new one."""
    return Marker(header=_header(stamp_s, frame_id), action=Marker.DELETEALL)


def markers_to_msg(specs: Sequence[MarkerSpec], stamp_s: float = 0.0, frame_id: str = MAP_FRAME,
                   clear: bool = True) -> MarkerArray:
    """A MarkerArray of ``specs``, led by a DELETEALL when ``clear``."""
    markers = [delete_all_marker(stamp_s, frame_id)] if clear else []
    markers.extend(spec_to_marker(s, stamp_s, frame_id) for s in specs)
    return MarkerArray(markers=markers)


def scene_msg(scene: Scene, stamp_s: float = 0.0, frame_id: str = MAP_FRAME) -> MarkerArray:
    """The whole display of ``scene`` as one MarkerArray (see eval.scene.scene_markers)."""
    return markers_to_msg(scene_markers(scene), stamp_s, frame_id)


def scene_from_status(status, positions: Mapping[str, Point], operator_name: str = "operator",
                      plans: Optional[Mapping[str, Sequence]] = None,
                      relays: Sequence = ()) -> Scene:
    """A scene from a flykites_msgs/MissionStatus and agent positions.

    Args:
        status: MissionStatus (robots, modes, tasks as TaskNews messages).
        positions: (x, y) metres per agent name; robots without one are not drawn.
        plans: optional PlanEvent lists (packets.PlanEvent) per robot: the
            planned meeting points and the messenger routes.
        relays: optional packets.RelayAssignment of active chains (anchors).
    """
    modes = dict(zip(status.robots, status.modes))
    robots = tuple(RobotView(n, tuple(positions[n]), modes[n]) for n in status.robots if n in positions)
    tasks = tuple(TaskView(int(t.task_id), (float(t.point.x), float(t.point.y)), t.status) for t in status.tasks)
    meeting_points, routes = plan_overlays(robots, plans or {})
    chains = []
    operator = tuple(positions[operator_name]) if operator_name in positions else None
    by_task: Dict[int, List] = {}
    for ra in relays:
        by_task.setdefault(int(ra.task_id), []).append(ra)
    for tid in sorted(by_task):
        roles = sorted(by_task[tid], key=lambda r: -r.index)   # operator side first
        anchors = tuple(tuple(r.anchor) for r in roles)
        points = ((operator,) if operator is not None else ()) + anchors
        chains.append(ChainView(tid, points, tuple(tuple(r.anchor) for r in roles if r.index > 0)))
    return Scene(robots=robots, operator=operator, meeting_points=tuple(meeting_points),
                 routes=tuple(routes), chains=tuple(chains), tasks=tasks)
