"""What every robot agent has: its own map, its pose, and navigation on it.

:class:`MapKnowledge` is a robot's (or the operator's) local map M_i with a
lazily rebuilt navigation graph.  :class:`Driver` turns a goal into a
:class:`NavigateTo` with a path planned on that map and notices when the
transport reports a failure.  :class:`ScannedGoals` remembers the goals a
robot reached and scanned from.
"""

import math
import weakref
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Set, Tuple

import numpy as np

from ..comm import line_of_sight
from ..config import Config
from ..frontier import Frontier, find_frontiers
from ..mapping import apply_patch, merge_into
from ..nav import DistanceField, GraphPool, NavGraph
from .interface import AgentEvent, MapPatch, MissionSetup, NavigateTo, NavStatus, event

Point = Tuple[float, float]

AT_POINT_M = 0.6          # "at" a goal or a meeting point
CHECK_PERIOD_S = 2.0      # a robot re-checks its way (reachability, timing) at most this often
LINK_MARGIN = 0.95        # chain places are linked within 95 % of the link range
LINK_SLACK_M = 0.1        # a place held instead of a planned one may lengthen a link by this much


def _goal_key(goal: Point) -> Point:
    """A goal (x, y) metres rounded to 0.1 mm: frontier goals are navigation
    nodes, whose coordinates repeat exactly across map updates."""
    return (round(goal[0], 4), round(goal[1], 4))


class ScannedGoals:
    """The goals a robot reached and scanned from (the transport scans on
    arrival), and the frontiers whose goal is not one of them.

    A frontier still there after that scan cannot be resolved from its goal
    (its unknown side hides behind a pillar or a corner as seen from there);
    going back only stood the robot there again (willow: every full-comm
    robot for the whole mission, FlyKites robots until their next meeting).
    A goal elsewhere for the same piece (the map changed) is tried.  Not in
    the paper.
    """

    def __init__(self) -> None:
        self._keys: Set[Point] = set()

    def note(self, nav: NavStatus, goal: Optional[Point], here: Point) -> None:
        """Record ``goal`` if the transport reports it reached and we stand at it."""
        if nav == NavStatus.SUCCEEDED and goal is not None and distance(goal, here) <= AT_POINT_M:
            self._keys.add(_goal_key(goal))

    def unscanned(self, frontiers: Sequence[Frontier]) -> List[Frontier]:
        """The frontiers whose goal we have not scanned from, in their order."""
        return [f for f in frontiers if _goal_key(f.goal) not in self._keys]


def link_runs(previous: Dict[str, float], neighbours: Iterable[str], now: float) -> Dict[str, float]:
    """For each agent in link this step (``Observation.neighbours``), the
    time [s] since which it has been in link without a hole, given the same
    map of the last step: one step out of link starts a new run."""
    return {n: previous.get(n, now) for n in neighbours}


def distance(a: Point, b: Point) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def keeps_links(place: Point, planned: Point, neighbours: Sequence[Point],
                linked: Callable[[Point, Point], bool]) -> bool:
    """Whether ``place`` [m], held instead of the ``planned`` one, keeps its
    links to every neighbour place: ``linked`` on the map, and no longer
    than the planned link (+ LINK_SLACK_M).  A re-planned chain's links are
    kept short on purpose (flickering links, TIGHT_LINK_MARGIN of the task
    desk); the link range alone let a relay lengthen one to 4.3 m, where
    links flicker, and the true chain never held T_k (soak run cave_fingers 10)."""
    return all(linked(place, q) and distance(place, q) <= distance(planned, q) + LINK_SLACK_M
               for q in neighbours)


class MapKnowledge:
    """A local map (int8, mission grid shape) with cached planning structures.

    The navigation graph and the frontiers are rebuilt only when asked for and
    the map changed, and at most every ``min_rebuild_s`` seconds of mission
    time: a slightly stale graph is still correct (known free cells stay
    free), it only misses the newest cells.

    :meth:`snapshot` gives the map to send: one read-only copy per map
    version, shared by every packet until the map changes (a fleet that
    meets all at once would otherwise hold one full copy per packet).
    Merging a read-only map that was merged before is skipped: the merge is
    idempotent and the local map only grows, so it cannot change anything.
    """

    def __init__(self, setup: MissionSetup, config: Config,
                 data: Optional[np.ndarray] = None, min_rebuild_s: float = 0.0,
                 graphs: Optional[GraphPool] = None) -> None:
        self.setup = setup
        self.config = config
        self.graphs = graphs
        self.data = data if data is not None else np.full(setup.grid_shape, -1, dtype=np.int8)
        self.version = 0
        self.min_rebuild_s = min_rebuild_s
        self._nav: Optional[NavGraph] = None
        self._nav_version = -1
        self._nav_time = -math.inf
        self._frontiers: List[Frontier] = []
        self._frontier_key: Tuple[int, int] = (-1, -1)
        self.graph_builds = 0
        self._snapshot: Optional[np.ndarray] = None
        self._snapshot_version = -1
        # id -> read-only map merged before (arrays are unhashable; entries die with them)
        self._merged: "weakref.WeakValueDictionary[int, np.ndarray]" = weakref.WeakValueDictionary()

    # -- updates ------------------------------------------------------------------
    def apply(self, patch: Optional[MapPatch]) -> int:
        if patch is None:
            return 0
        changed = apply_patch(self.data, patch)
        if changed:
            self.version += 1
        return changed

    def merge(self, other: Optional[np.ndarray]) -> int:
        """Merge another map (int8, same shape) into ours; returns the number of changed cells."""
        if other is None:
            return 0
        frozen = not other.flags.writeable
        if frozen and self._merged.get(id(other)) is other:
            return 0
        changed = merge_into(self.data, other)
        if changed:
            self.version += 1
        if frozen:
            self._merged[id(other)] = other
        return changed

    def link_test(self, margin: float = 1.0) -> Callable[[Point, Point], bool]:
        """linked(a, b): whether places ``a`` and ``b`` [m] are linked on this
        map as it is now (Def. 1 on the local map: line of sight through
        known-free cells, unknown and occupied ones block, within ``margin``
        x the link range).  Make one per batch of tests: it holds a copy of
        the blocking cells."""
        blocking = self.data != 0
        res, origin = self.setup.resolution, self.setup.origin
        reach = self.config.link_range_m * margin

        def cell(p: Point) -> Tuple[int, int]:
            return (int(math.floor((p[1] - origin[1]) / res)), int(math.floor((p[0] - origin[0]) / res)))

        def linked(a: Point, b: Point) -> bool:
            return math.hypot(a[0] - b[0], a[1] - b[1]) <= reach and line_of_sight(blocking, cell(a), cell(b))
        return linked

    def snapshot(self) -> np.ndarray:
        """A read-only copy of the map as it is now (int8, mission grid shape).

        The same array is returned until the map changes, so packets sent to
        many receivers share it; receivers must not write to it.
        """
        if self._snapshot is None or self._snapshot_version != self.version:
            snap = self.data.copy()
            snap.setflags(write=False)
            self._snapshot, self._snapshot_version = snap, self.version
        return self._snapshot

    # -- planning structures ---------------------------------------------------------
    def nav(self, now_s: float, force: bool = False) -> NavGraph:
        stale = self._nav is None or self._nav_version != self.version
        due = force or self._nav is None or now_s - self._nav_time >= self.min_rebuild_s
        if stale and due:
            # Each agent's share of the fleet's distance-field budget, at most
            # NavGraph's own 8 MiB: a 100-robot fleet would otherwise hold 800 MiB
            # of cached fields.  Caching changes speed only, never a result.
            share = self.config.nav_cache_fleet_mb / max(1, len(self.setup.robots))
            build = self.graphs.get if self.graphs is not None else NavGraph
            self._nav = build(self.data, self.setup.resolution, self.setup.origin,
                              self.config.robot_radius_m, self.config.plan_stride_cells,
                              cache_mb=min(8.0, share))
            self._nav_version = self.version
            self._nav_time = now_s
            self.graph_builds += 1
        assert self._nav is not None
        return self._nav

    def frontiers(self, now_s: float) -> List[Frontier]:
        nav = self.nav(now_s)
        key = (self._nav_version, id(nav))
        if key != self._frontier_key:
            cfg = self.config
            self._frontiers = find_frontiers(self.data, nav, self.setup.resolution, self.setup.origin,
                                             min_cells=cfg.frontier_min_cells,
                                             cluster_m=cfg.frontier_cluster_m)
            self._frontier_key = key
        return self._frontiers

    def is_frontier_goal(self, goal: Point, radius_m: float = 1.0) -> bool:
        """Whether some current frontier still has its goal near ``goal``."""
        return any(distance(f.goal, goal) <= radius_m for f in self._frontiers)

    def known_free_cells(self) -> int:
        return int(np.count_nonzero(self.data == 0))


class Driver:
    """Plans paths on a :class:`MapKnowledge` and issues navigation actions."""

    def __init__(self, knowledge: MapKnowledge, speed_mps: float) -> None:
        self.knowledge = knowledge
        self.speed = speed_mps
        self.goal: Optional[Point] = None
        self.path: Tuple[Point, ...] = ()
        self.failures = 0

    def travel_time(self, field: Optional[DistanceField], point: Point) -> float:
        if field is None:
            return math.inf
        return field.distance_to(point) / self.speed

    def go(self, here: Point, goal: Point, now_s: float) -> Optional[NavigateTo]:
        """A NavigateTo along a path planned on the robot's own map, or None
        (counted as a failure) if the goal is unreachable on that map."""
        if distance(here, goal) < 1e-6:
            self.goal, self.path = goal, (goal,)
            return NavigateTo(goal, (goal,))
        nav = self.knowledge.nav(now_s)
        field = nav.field(here)
        path = field.path_to(goal) if field is not None else None
        if path is None:
            nav = self.knowledge.nav(now_s, force=True)
            field = nav.field(here)
            path = field.path_to(goal) if field is not None else None
        if path is None:
            self.failures += 1
            return None
        self.goal, self.path = goal, tuple(tuple(p) for p in path)
        return NavigateTo(goal, self.path)

    def nearest_reachable(self, here: Point, target: Point, now_s: float,
                          within_m: Optional[float] = 2.0,
                          prefer: Optional[Callable[[Point], bool]] = None) -> Optional[Point]:
        """The node of our navigation graph nearest to ``target`` (metres)
        among those within ``within_m`` of it (None: at any distance) that
        we can reach from ``here``; None if none.  With ``prefer``, the
        nearest such node for which ``prefer(node)`` holds comes first (the
        nearest of all when none does)."""
        nav = self.knowledge.nav(now_s)
        field = nav.field(here)
        if field is None or nav.n_nodes == 0:
            return None
        if within_m is None:
            near = [int(i) for i in np.flatnonzero(np.isfinite(field.distances))]
        else:
            near = [i for i in nav.tree.query_ball_point(target, within_m) if math.isfinite(field.distances[i])]
        if not near:
            return None
        near.sort(key=lambda i: distance(tuple(nav.node_points[i]), target))   # stable: ties keep their order
        points = [(float(nav.node_points[i][0]), float(nav.node_points[i][1])) for i in near]
        if prefer is not None:
            for point in points:
                if prefer(point):
                    return point
        return points[0]


class EventLog:
    """Append-only log of :class:`AgentEvent` drained by the transport."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._events: List[AgentEvent] = []

    def add(self, time_s: float, kind: str, **data) -> None:
        self._events.append(event(time_s, self.name, kind, **data))

    def drain(self) -> List[AgentEvent]:
        out, self._events = self._events, []
        return out
