"""ROS 1 bags of embedded-simulator missions, written without ROS.

:func:`write_bag` records a finished mission (``sim.mission.MissionResult``)
with the pure-Python ``rosbags`` library in standard message types, so that
Debian's ``rosbag info`` / ``rosbag play`` and rviz (``config/operator.rviz``)
read it.  Topics (all stamps are mission time, seconds since the start):

===========================  ==========================  =========================================
topic                        type                        content
===========================  ==========================  =========================================
/clock                       rosgraph_msgs/Clock         every tick (``rate_hz``)
/world/map                   nav_msgs/OccupancyGrid      the ground truth, once at t = 0 (latched)
/<robot>/pose                geometry_msgs/PoseStamped   every tick, frame ``map``
/operator/pose               geometry_msgs/PoseStamped   every tick
/tf                          tf2_msgs/TFMessage          map -> <agent>/base_link, every tick
/flykites/events             std_msgs/String             one JSON object per agent event
/flykites/coverage           std_msgs/String             JSON {time_s, fleet, operator}
/flykites/markers            visualization_msgs/MarkerArray  the display scene (``marker_rate_hz``)
/operator/flykites/map       nav_msgs/OccupancyGrid      the operator's final map (latched)
/flykites/metrics            std_msgs/String             metrics.json content, once at the end
===========================  ==========================  =========================================

Poses between the recorder's samples (1 s) are linearly interpolated; the yaw
is the direction of travel.  :func:`read_key_events` reads a bag back and
extracts what a regression test compares (:func:`compare_key_events`).

Run ``python -m flykites.eval.bag --regen-golden tests/golden/rooms_3robots.bag``
to rerun the golden scenario (``scenario.py`` beside the bag) and rewrite it.
"""

import argparse
import importlib.util
import json
import math
import os
import sys
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..outputs import plain
from .scene import MarkerSpec, positions_at, scene_from_trace, scene_markers

MAP_FRAME = "map"
OPERATOR = "operator"
COUNT_KINDS = (("meetings", "meeting"), ("spontaneous_meetings", "spontaneous_meeting"),
               ("missed_meetings", "meeting_missed"), ("returns", "return"))
TASK_TIMES = ("discovered_s", "received_s", "confirmed_s", "chain_ready_s", "completed_s")

_TF_MSG = "geometry_msgs/TransformStamped[] transforms"
_SHAPES = {"cube": 1, "sphere": 2, "cylinder": 3, "line_strip": 4, "cube_list": 6,
           "sphere_list": 7, "text": 9}
_ADD, _DELETEALL = 0, 3


def _typestore():
    """The ROS 1 Noetic type store plus tf2_msgs/TFMessage (not bundled)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS1_NOETIC)
    if "tf2_msgs/msg/TFMessage" not in store.types:
        store.register(get_types_from_msg(_TF_MSG, "tf2_msgs/msg/TFMessage"))
    return store


def event_json(ev) -> str:
    """One AgentEvent as the JSON text of a /flykites/events message."""
    return json.dumps({"time_s": float(ev.time_s), "agent": ev.agent, "kind": ev.kind,
                       "data": plain(dict(ev.data))}, sort_keys=True)


def tick_times(end_s: float, rate_hz: float) -> np.ndarray:
    """Times 0, 1/rate, ... up to and including ``end_s`` (s)."""
    if rate_hz <= 0:
        raise ValueError("rate_hz must be > 0, got %r" % rate_hz)
    step = 1.0 / rate_hz
    times = np.arange(0.0, max(end_s, 0.0) + 1e-9, step)
    if times.size == 0 or end_s - times[-1] > 1e-6:
        times = np.append(times, max(end_s, 0.0))
    return times


def headings(xy: np.ndarray) -> np.ndarray:
    """Yaw (rad) per tick of one agent's path ``xy`` (K, 2): the direction of the
    next move, held while the agent stands still."""
    k = xy.shape[0]
    yaw = np.zeros(k)
    d = np.diff(xy, axis=0)
    moving = np.hypot(d[:, 0], d[:, 1]) > 1e-6
    current = 0.0
    for i in range(k):
        j = min(i, k - 2)
        if k >= 2 and moving[j]:
            current = math.atan2(d[j, 1], d[j, 0])
        yaw[i] = current
    return yaw


class _Messages:
    """Builders of rosbags message objects (ROS 1 layout)."""

    def __init__(self, store) -> None:
        self.store = store
        self.t = store.types

    def time(self, t_s: float):
        t_s = max(float(t_s), 0.0)
        sec = int(math.floor(t_s))
        return self.t["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t_s - sec) * 1e9)) % 1000000000)

    def header(self, t_s: float, frame: str = MAP_FRAME):
        return self.t["std_msgs/msg/Header"](seq=0, stamp=self.time(t_s), frame_id=frame)

    def point(self, x: float, y: float, z: float = 0.0):
        return self.t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z))

    def quat(self, yaw: float):
        return self.t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2.0),
                                                      w=math.cos(yaw / 2.0))

    def pose(self, x: float, y: float, yaw: float, z: float = 0.0):
        return self.t["geometry_msgs/msg/Pose"](position=self.point(x, y, z), orientation=self.quat(yaw))

    def pose_stamped(self, t_s: float, x: float, y: float, yaw: float):
        return self.t["geometry_msgs/msg/PoseStamped"](header=self.header(t_s), pose=self.pose(x, y, yaw))

    def transform(self, t_s: float, child: str, x: float, y: float, yaw: float):
        tr = self.t["geometry_msgs/msg/Transform"](
            translation=self.t["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
            rotation=self.quat(yaw))
        return self.t["geometry_msgs/msg/TransformStamped"](header=self.header(t_s), child_frame_id=child,
                                                            transform=tr)

    def tf(self, transforms: List[Any]):
        return self.t["tf2_msgs/msg/TFMessage"](transforms=transforms)

    def clock(self, t_s: float):
        return self.t["rosgraph_msgs/msg/Clock"](clock=self.time(t_s))

    def string(self, text: str):
        return self.t["std_msgs/msg/String"](data=text)

    def grid(self, t_s: float, data: np.ndarray, resolution: float, origin: Tuple[float, float]):
        data = np.asarray(data)
        height, width = data.shape
        info = self.t["nav_msgs/msg/MapMetaData"](map_load_time=self.time(t_s), resolution=float(resolution),
                                                  width=int(width), height=int(height),
                                                  origin=self.pose(origin[0], origin[1], 0.0))
        # Row 0 at the bottom, row-major: OccupancyGrid's own layout (grid.py).
        return self.t["nav_msgs/msg/OccupancyGrid"](header=self.header(t_s), info=info,
                                                    data=data.astype(np.int8).ravel())

    def color(self, rgba: Sequence[float]):
        return self.t["std_msgs/msg/ColorRGBA"](r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]),
                                                a=float(rgba[3]))

    def marker(self, t_s: float, spec: Optional[MarkerSpec]):
        """A Marker from a spec, or a DELETEALL marker for ``None``."""
        M = self.t["visualization_msgs/msg/Marker"]
        life = self.t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)
        if spec is None:
            return M(header=self.header(t_s), ns="", id=0, type=0, action=_DELETEALL,
                     pose=self.pose(0, 0, 0), scale=self.t["geometry_msgs/msg/Vector3"](x=1.0, y=1.0, z=1.0),
                     color=self.color((0, 0, 0, 0)), lifetime=life, frame_locked=False, points=[],
                     colors=[], text="", mesh_resource="", mesh_use_embedded_materials=False)
        single = spec.shape in ("cube", "sphere", "cylinder", "text")
        at = spec.points[0] if single else (0.0, 0.0, 0.0)
        return M(header=self.header(t_s), ns=spec.ns, id=int(spec.id), type=_SHAPES[spec.shape], action=_ADD,
                 pose=self.pose(at[0], at[1], 0.0, at[2]),
                 scale=self.t["geometry_msgs/msg/Vector3"](x=spec.scale[0], y=spec.scale[1], z=spec.scale[2]),
                 color=self.color(spec.color), lifetime=life, frame_locked=False,
                 points=[] if single else [self.point(*p) for p in spec.points], colors=[],
                 text=spec.text, mesh_resource="", mesh_use_embedded_materials=False)

    def marker_array(self, t_s: float, specs: Sequence[MarkerSpec]):
        markers = [self.marker(t_s, None)] + [self.marker(t_s, s) for s in specs]
        return self.t["visualization_msgs/msg/MarkerArray"](markers=markers)


def _plans(engine) -> Dict[str, Sequence[Any]]:
    out = {}
    for name, agent in getattr(engine, "agents", {}).items():
        plan = getattr(agent, "plan", None)
        if plan is not None:
            out[name] = list(plan)
    return out


def write_bag(path: str, result, rate_hz: float = 2.0, marker_rate_hz: float = 0.5,
              compression: Optional[str] = "bz2") -> Dict[str, int]:
    """Write the mission ``result`` (sim.mission.MissionResult) as a ROS 1 bag.

    Args:
        path: the .bag file to (over)write.
        rate_hz: rate of /clock, poses and /tf (Hz).
        marker_rate_hz: rate of /flykites/markers (Hz); the last frame is at
            the end and uses the robots' final plans.
        compression: ``"bz2"``, ``"lz4"`` or ``None`` (chunks uncompressed).

    Returns:
        messages written per topic.
    """
    from rosbags.rosbag1 import Writer

    store = _typestore()
    mk = _Messages(store)
    trace = result.trace
    truth = result.world.truth
    names = list(trace.names)
    end_s = float(trace.times_s[-1]) if trace.times_s else float(getattr(result.engine, "time_s", 0.0))
    end_s = max(end_s, float(getattr(result.engine, "time_s", end_s)))
    tasks = list(result.metrics.get("tasks") or [])
    ticks = tick_times(end_s, rate_hz)
    pos = trace.positions_array()
    track = (np.stack([positions_at(trace.times_s, pos, t) for t in ticks]) if pos.shape[0]
             else np.zeros((ticks.size, len(names), 2)))  # (K, n, 2)
    yaws = np.stack([headings(track[:, k]) for k in range(len(names))], axis=1) if names else track[..., 0]

    records: List[Tuple[float, int, str, Any]] = []  # (time, order, topic, message)

    def add(t_s: float, topic: str, msg: Any) -> None:
        records.append((float(t_s), len(records), topic, msg))

    add(0.0, "/world/map", mk.grid(0.0, truth.data, truth.resolution, truth.origin))
    for i, t in enumerate(ticks):
        add(t, "/clock", mk.clock(t))
        transforms = []
        for k, name in enumerate(names):
            x, y, yaw = track[i, k, 0], track[i, k, 1], yaws[i, k]
            add(t, "/%s/pose" % name, mk.pose_stamped(t, x, y, yaw))
            transforms.append(mk.transform(t, "%s/base_link" % name, x, y, yaw))
        add(t, "/tf", mk.tf(transforms))
    for ev in trace.events:
        add(ev.time_s, "/flykites/events", mk.string(event_json(ev)))
    last_cov = -math.inf
    n_cov = len(trace.coverage_t)
    for j, (t, fleet, op) in enumerate(zip(trace.coverage_t, trace.fleet_cov, trace.operator_cov)):
        # The recorder samples every step near the goal: thin to the tick rate.
        if t - last_cov + 1e-9 >= 1.0 / rate_hz or j == n_cov - 1:
            last_cov = t
            add(t, "/flykites/coverage", mk.string(json.dumps(
                {"time_s": float(t), "fleet": float(fleet), "operator": float(op)}, sort_keys=True)))
    plans = _plans(result.engine)
    for t in tick_times(end_s, marker_rate_hz):
        final = abs(t - end_s) < 1e-6
        scene = scene_from_trace(trace, float(t), tasks=tasks, end_s=end_s, plans=plans if final else None,
                                 operator_name=OPERATOR)
        add(t, "/flykites/markers", mk.marker_array(t, scene_markers(scene)))
    operator = result.engine.agents.get(OPERATOR) if hasattr(result.engine, "agents") else None
    op_map = operator.known_map() if operator is not None else None
    if op_map is not None:
        add(end_s, "/operator/flykites/map", mk.grid(end_s, op_map, truth.resolution, truth.origin))
    add(end_s, "/flykites/metrics", mk.string(json.dumps(plain(result.metrics), sort_keys=True)))

    types = {"/clock": "rosgraph_msgs/msg/Clock", "/tf": "tf2_msgs/msg/TFMessage",
             "/world/map": "nav_msgs/msg/OccupancyGrid", "/operator/flykites/map": "nav_msgs/msg/OccupancyGrid",
             "/flykites/markers": "visualization_msgs/msg/MarkerArray"}
    latched = {"/world/map", "/operator/flykites/map", "/flykites/metrics"}
    records.sort(key=lambda r: (r[0], r[1]))
    if os.path.exists(path):
        os.remove(path)  # the writer refuses to overwrite
    counts: Dict[str, int] = {}
    writer = Writer(path)
    if compression:
        writer.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
    with writer:
        conns = {}
        for _, _, topic, _ in records:
            if topic in conns:
                continue
            if topic in types:
                msgtype = types[topic]
            elif topic.endswith("/pose"):
                msgtype = "geometry_msgs/msg/PoseStamped"
            else:
                msgtype = "std_msgs/msg/String"
            conns[topic] = (writer.add_connection(topic, msgtype, typestore=store, callerid="/flykites_sim",
                                                  latching=1 if topic in latched else 0), msgtype)
        for t, _, topic, msg in records:
            conn, msgtype = conns[topic]
            writer.write(conn, int(round(t * 1e9)), store.serialize_ros1(msg, msgtype))
            counts[topic] = counts.get(topic, 0) + 1
    return counts


# --------------------------------------------------------------------------- reading back

def read_key_events(path: str) -> Dict[str, Any]:
    """The key events of a mission bag written by :func:`write_bag`.

    Returns a dict with ``topics`` (messages per topic), ``end_s`` (last
    message time, s), ``event_counts`` (per event kind), ``meetings``,
    ``spontaneous_meetings``, ``missed_meetings``, ``returns`` (counts of the
    agents' events), ``tasks`` ({task id: {discovered_s, received_s,
    confirmed_s, chain_ready_s, completed_s}}, from /flykites/metrics when
    present, else discovery from the events), ``final_fleet_coverage`` and
    ``final_operator_coverage`` (last /flykites/coverage sample, 0..1), and
    ``metrics`` (the /flykites/metrics document or None).
    """
    from rosbags.rosbag1 import Reader

    store = _typestore()
    topics: Dict[str, int] = {}
    kinds: Dict[str, int] = {}
    discovered: Dict[int, float] = {}
    coverage: Optional[Dict[str, float]] = None
    metrics: Optional[Dict[str, Any]] = None
    end_ns = 0
    with Reader(path) as reader:
        for conn, stamp, raw in reader.messages():
            topics[conn.topic] = topics.get(conn.topic, 0) + 1
            end_ns = max(end_ns, stamp)
            if conn.topic not in ("/flykites/events", "/flykites/coverage", "/flykites/metrics"):
                continue
            text = store.deserialize_ros1(raw, conn.msgtype).data
            doc = json.loads(text)
            if conn.topic == "/flykites/events":
                kinds[doc["kind"]] = kinds.get(doc["kind"], 0) + 1
                if doc["kind"] == "task_discovered" and "task_id" in doc["data"]:
                    discovered.setdefault(int(doc["data"]["task_id"]), float(doc["time_s"]))
            elif conn.topic == "/flykites/coverage":
                coverage = doc
            else:
                metrics = doc
    if metrics is not None:
        tasks = {int(t["id"]): {key: t.get(key) for key in TASK_TIMES} for t in metrics.get("tasks") or []}
    else:
        tasks = {tid: dict({key: None for key in TASK_TIMES}, discovered_s=t) for tid, t in discovered.items()}
    out: Dict[str, Any] = {"topics": topics, "end_s": end_ns * 1e-9, "event_counts": kinds, "tasks": tasks,
                           "final_fleet_coverage": coverage["fleet"] if coverage else None,
                           "final_operator_coverage": coverage["operator"] if coverage else None,
                           "metrics": metrics}
    for key, kind in COUNT_KINDS:
        out[key] = kinds.get(kind, 0)
    return out


def compare_key_events(actual: Dict[str, Any], golden: Dict[str, Any], count_rel: float = 0.2,
                       count_abs: int = 2, coverage_abs: float = 0.01,
                       time_rel: float = 0.15) -> List[str]:
    """Differences between two :func:`read_key_events` results beyond tolerances.

    Counts (meetings, spontaneous and missed meetings, returns) may differ by
    ``max(count_abs, count_rel * golden)``; final coverages by
    ``coverage_abs``; task stage times (s) and the end time by ``time_rel``
    of the golden value (at least 1 s); a time reached in one bag and not
    in the other is a difference.  Returns human-readable lines, empty when
    the bags agree.
    """
    diffs: List[str] = []
    for key, _ in COUNT_KINDS:
        a, g = int(actual.get(key, 0)), int(golden.get(key, 0))
        if abs(a - g) > max(count_abs, count_rel * g):
            diffs.append("%s: %d, golden %d" % (key, a, g))
    for key in ("final_fleet_coverage", "final_operator_coverage"):
        a, g = actual.get(key), golden.get(key)
        if (a is None) != (g is None) or (a is not None and abs(a - g) > coverage_abs):
            diffs.append("%s: %s, golden %s" % (key, a, g))

    def time_diff(label: str, a: Optional[float], g: Optional[float]) -> None:
        if (a is None) != (g is None):
            diffs.append("%s: %s, golden %s" % (label, a, g))
        elif a is not None and abs(a - g) > max(1.0, time_rel * abs(g)):
            diffs.append("%s: %.1f s, golden %.1f s" % (label, a, g))

    time_diff("end_s", actual.get("end_s"), golden.get("end_s"))
    a_tasks, g_tasks = actual.get("tasks", {}), golden.get("tasks", {})
    if sorted(a_tasks) != sorted(g_tasks):
        diffs.append("task ids: %s, golden %s" % (sorted(a_tasks), sorted(g_tasks)))
    for tid in sorted(set(a_tasks) & set(g_tasks)):
        for key in TASK_TIMES:
            time_diff("task %s %s" % (tid, key), a_tasks[tid].get(key), g_tasks[tid].get(key))
    return diffs


# --------------------------------------------------------------------------- golden bag

def load_scenario(path: str):
    """The module ``path`` (a ``scenario.py`` with ``run() -> MissionResult``
    and optionally ``BAG_OPTIONS``), loaded under a private name."""
    spec = importlib.util.spec_from_file_location("flykites_golden_scenario", path)
    if spec is None or spec.loader is None:
        raise FileNotFoundError(path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def regen_golden(bag_path: str, scenario_path: Optional[str] = None) -> Dict[str, Any]:
    """Rerun the golden scenario and rewrite ``bag_path``; returns its key events."""
    scenario = load_scenario(scenario_path or os.path.join(os.path.dirname(os.path.abspath(bag_path)),
                                                           "scenario.py"))
    result = scenario.run()
    write_bag(bag_path, result, **getattr(scenario, "BAG_OPTIONS", {}))
    return read_key_events(bag_path)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m flykites.eval.bag", description=__doc__.split("\n")[0])
    parser.add_argument("--regen-golden", metavar="BAG", help="rerun scenario.py beside BAG and rewrite BAG")
    parser.add_argument("--scenario", default=None, help="scenario file (default: scenario.py beside BAG)")
    parser.add_argument("--info", metavar="BAG", help="print the key events of BAG as JSON")
    args = parser.parse_args(argv)
    if args.regen_golden:
        keys = regen_golden(args.regen_golden, args.scenario)
        keys.pop("metrics", None)
        print("wrote %s (%d bytes)" % (args.regen_golden, os.path.getsize(args.regen_golden)))
        print(json.dumps(keys, indent=2, sort_keys=True))
        return 0
    if args.info:
        keys = read_key_events(args.info)
        keys.pop("metrics", None)
        print(json.dumps(keys, indent=2, sort_keys=True))
        return 0
    parser.print_usage(sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
