"""Mode transitions between the spread and the relay mode (section III-C).

Pure bookkeeping on ring orders and planned meetings.  A ring is a sequence
of robot names in cyclic order: each robot's predecessor is the previous
name, its successor the next, the last one's successor the first.

Spread -> relay (III-C1): the relay robots leave the ring and the remaining
robots J keep their cyclic order; j^1 and j^{L-bar} become neighbours
(:func:`repair_ring`, :func:`new_links`).

Relay -> spread (III-C2): when the messenger is back at time t_r and the
task needs t_w more seconds, eq. 8 (:func:`relay_to_spread_ok`) says
whether the relays can still reach the spread robots' planned meetings;
:func:`reinsertion_plan` then splices them into the ring.

Project reading of III-C2 (the paper is terse here):

* The meeting c_j is the planned meeting of spread robot j with its ring
  predecessor, so c_{j*} = (j*-1 meets j*) and the subsequent event
  c_{j*+1} = (j* meets j*+1), the next meeting of j* with its successor.
  Robot j* walks from p_{j*} to p_{j*+1} between them, which is why the
  relays wait on the path between those two places.
* Eq. 8 per candidate: every relay robot i satisfies
  t_r + t_w + T_Nav(p_i, p_{j*}) <= t_{j*}; the earliest such event is c_{j*}.
* The meeting times are made attendable by both sides:
  c(j*, i_0) happens at max(t^_{i_0}, t_{j*} + T_Nav(p_{j*}, p^_{i_0})) and
  c(i_{l-1}, i_l) at max(t^_{i_l}, time of c(i_{l-2}, i_{l-1}) +
  T_Nav(p^_{i_{l-1}}, p^_{i_l})), instead of the bare t^_{i_l}.
* i_L takes over c_{j*+1} unchanged; the plan is feasible only if i_L can
  reach it in time.  If the earliest candidate fails, later ones are tried;
  if all fail, the first candidate's plan is returned with feasible False.
* "Nearest point" p^_i is the Euclidean-nearest vertex of the densified
  path unless a ``nearest`` function is given.
"""

import math
from dataclasses import dataclass, field
from typing import (Callable, Collection, Dict, List, NamedTuple, Optional, Sequence,
                    Tuple, Union)

import numpy as np

from ..grid import Point
from .topology import densify

TravelTime = Callable[[Point, Point], float]


# --- rings -----------------------------------------------------------------

def check_ring(ring: Sequence[str]) -> None:
    """Raise ValueError if a name occurs twice (a ring is one simple cycle)."""
    seen = set()
    for name in ring:
        if name in seen:
            raise ValueError(f"{name!r} occurs twice in the ring {list(ring)}")
        seen.add(name)


def ring_neighbours(ring: Sequence[str], name: str) -> Tuple[str, str]:
    """(predecessor, successor) of ``name``; a lone robot is its own neighbour."""
    ring = list(ring)
    if name not in ring:
        raise ValueError(f"{name!r} is not on the ring {ring}")
    k = ring.index(name)
    return ring[k - 1], ring[(k + 1) % len(ring)]


def ring_links(ring: Sequence[str]) -> List[Tuple[str, str]]:
    """The (predecessor, successor) pairs of the ring, one per member, in ring order."""
    ring = list(ring)
    return [(ring[k], ring[(k + 1) % len(ring)]) for k in range(len(ring))]


def repair_ring(ring: Sequence[str], leaving: Collection[str]) -> List[str]:
    """The ring of the robots that stay, in their cyclic order (III-C1, stages II-III).

    Removing the relays from j^1 .. j^{L-bar} relinks j^{L-bar} -> j^1 (and
    any other gap the same way); see :func:`new_links` for the pairs that need
    a new meeting by eq. 5.
    """
    check_ring(ring)
    gone = set(leaving)
    return [r for r in ring if r not in gone]


def new_links(old_ring: Sequence[str], new_ring: Sequence[str]) -> List[Tuple[str, str]]:
    """(predecessor, successor) pairs of ``new_ring`` that were not pairs of ``old_ring``.

    These are the neighbours that must agree on a fresh meeting (eq. 5),
    e.g. c(j^{L-bar}, j^1) after :func:`repair_ring`.
    """
    old = set(ring_links(old_ring))
    return [link for link in ring_links(new_ring) if link not in old]


def insert_after(ring: Sequence[str], anchor: str, names: Sequence[str]) -> List[str]:
    """``ring`` with ``names`` (in that order) inserted right after ``anchor``."""
    ring = list(ring)
    if anchor not in ring:
        raise ValueError(f"{anchor!r} is not on the ring {ring}")
    k = ring.index(anchor) + 1
    out = ring[:k] + list(names) + ring[k:]
    check_ring(out)
    return out


# --- relay -> spread -------------------------------------------------------

@dataclass(frozen=True)
class SpreadEvent:
    """A planned meeting of spread robots: ``pred`` meets its ring successor
    ``succ`` at ``point`` (metres) at ``time_s`` (seconds)."""

    time_s: float
    point: Point
    pred: str
    succ: str


class PlannedEvent(NamedTuple):
    """A new meeting: ring predecessor ``pred`` meets ``succ`` at ``point`` at ``time_s``."""

    pred: str
    succ: str
    time_s: float
    point: Point


EventLike = Union[SpreadEvent, Tuple[float, Point]]


def _time_point(event: EventLike) -> Tuple[float, Point]:
    if isinstance(event, SpreadEvent):
        return event.time_s, event.point
    return float(event[0]), event[1]


def relay_to_spread_ok(t_r: float, t_w: float, anchors: Sequence[Point],
                       spread_events: Sequence[EventLike], travel_time: TravelTime) -> bool:
    """Eq. 8: t_r + t_w + max_{l,j} T_Nav(p^l, p*_j) <= max_j t*_j.

    Args:
        t_r: when the messenger is back with the news, seconds.
        t_w: remaining task time given by the operator, seconds.
        anchors: relay positions p^l, metres.
        spread_events: the spread robots' last planned meetings (t*_j, p*_j),
            as pairs or :class:`SpreadEvent`.
        travel_time: T_Nav in seconds.

    Returns False without spread events (nothing to rejoin).  With no anchors
    the travel term is 0.
    """
    if not spread_events:
        return False
    pairs = [_time_point(e) for e in spread_events]
    latest = max(t for t, _ in pairs)
    worst = max((float(travel_time(a, p)) for a in anchors for _, p in pairs), default=0.0)
    return t_r + t_w + worst <= latest


@dataclass
class ReinsertionPlan:
    """How the relay robots rejoin the ring (III-C2).

    Attributes:
        feasible: True if every new meeting is attendable in time.
        reason: why not (or a short note when trivially feasible).
        order: relay robots i_0 .. i_L by arrival time on the path.
        new_ring: the spread ring with ``order`` inserted between j* and j*+1.
        events: new meetings c(j*, i_0), c(i_0, i_1), .., c(i_{L-1}, i_L),
            c(i_L, j*+1) as (pred, succ, time_s, point); the last one is the
            old c_{j*+1} with i_L in place of j*.
        j_star, j_next: the robots j* and j*+1 (None if no candidate).
        trigger: the event c_{j*}; replaced: the event c_{j*+1}, which j*
            drops from its plan and j*+1 now attends with i_L.
        path: the densified path from p_{j*} to p_{j*+1}, metres.
        arrival: t^_i per relay robot, seconds.
        meeting_points: p^_i per relay robot, metres.
    """

    feasible: bool
    reason: str
    order: List[str] = field(default_factory=list)
    new_ring: List[str] = field(default_factory=list)
    events: List[PlannedEvent] = field(default_factory=list)
    j_star: Optional[str] = None
    j_next: Optional[str] = None
    trigger: Optional[SpreadEvent] = None
    replaced: Optional[SpreadEvent] = None
    path: List[Point] = field(default_factory=list)
    arrival: Dict[str, float] = field(default_factory=dict)
    meeting_points: Dict[str, Point] = field(default_factory=dict)


def ring_from_events(events: Sequence[SpreadEvent]) -> List[str]:
    """The ring implied by the (pred, succ) links of planned meetings.

    Raises ValueError if the links do not form one simple cycle.
    """
    succ_of: Dict[str, str] = {}
    for e in sorted(events, key=lambda e: (e.pred, e.succ)):
        if e.pred == e.succ:
            continue
        if succ_of.get(e.pred, e.succ) != e.succ:
            raise ValueError(f"{e.pred!r} has two successors: {succ_of[e.pred]!r} and {e.succ!r}")
        succ_of[e.pred] = e.succ
    if not succ_of:
        return sorted({e.pred for e in events})
    start = min(succ_of)
    ring = [start]
    while True:
        nxt = succ_of.get(ring[-1])
        if nxt is None:
            raise ValueError(f"the meetings do not close a ring (no successor of {ring[-1]!r})")
        if nxt == start:
            break
        if nxt in ring:
            raise ValueError("the meetings form more than one cycle")
        ring.append(nxt)
    if set(ring) != set(succ_of) | set(succ_of.values()):
        raise ValueError("the meetings form more than one cycle")
    return ring


def _euclid_nearest(p: Point, path: Sequence[Point]) -> int:
    xy = np.asarray(path, dtype=float).reshape(-1, 2)
    return int(np.argmin(np.hypot(xy[:, 0] - p[0], xy[:, 1] - p[1])))


def reinsertion_plan(t_r: float, t_w: float, relay_positions: Dict[str, Point],
                     spread_events: Sequence[SpreadEvent], travel_time: TravelTime,
                     path_between: Callable[[Point, Point], List[Point]],
                     ring: Optional[Sequence[str]] = None, step_m: float = 0.3,
                     nearest: Optional[Callable[[Point, Sequence[Point]], int]] = None,
                     ) -> ReinsertionPlan:
    """Plan the relay robots' return to the spread ring (III-C2, steps I-III).

    Args:
        t_r: when the messenger is back, seconds; t_w: remaining task time, seconds.
            The relays leave their anchors at t_r + t_w.
        relay_positions: name -> current position p_i (its anchor), metres.
        spread_events: planned meetings among the spread robots.
        travel_time: T_Nav in seconds (``inf`` if unreachable).
        path_between: collision-free path planner, metres.
        ring: the spread ring J; if None it is rebuilt from the events'
            links (:func:`ring_from_events`).  Relay names in it are removed.
        step_m: densification of the path p_{j*}, metres.
        nearest: index of the point of a path nearest to a position
            (default: Euclidean nearest vertex).

    See the module docstring for the project's reading of the paper.
    """
    release = float(t_r) + float(t_w)
    relays = sorted(relay_positions)
    if ring is None:
        spread_ring = ring_from_events(spread_events) if spread_events else []
    else:
        spread_ring = list(ring)
    spread_ring = repair_ring(spread_ring, relays)
    if not relays:
        return ReinsertionPlan(True, "no relay robots", new_ring=spread_ring)
    if not spread_events or not spread_ring:
        return ReinsertionPlan(False, "no planned spread meetings to rejoin", new_ring=spread_ring)
    pick = nearest or _euclid_nearest
    events = sorted(spread_events, key=lambda e: (e.time_s, e.pred, e.succ))
    first_failure: Optional[ReinsertionPlan] = None
    for e in events:
        if e.pred == e.succ or e.succ not in spread_ring:
            continue
        # Step (I): eq. 8 for every relay robot, then the subsequent event c_{j*+1}.
        if any(release + float(travel_time(relay_positions[i], e.point)) > e.time_s
               for i in relays):
            continue
        j_star = e.succ
        j_next = ring_neighbours(spread_ring, j_star)[1]
        if j_next == j_star:
            continue
        later = [f for f in events if f is not e and f.pred == j_star and f.succ == j_next
                 and f.time_s >= e.time_s]
        if not later:
            continue
        f = later[0]
        plan = _splice(release, relay_positions, relays, e, f, spread_ring, travel_time,
                       path_between, step_m, pick)
        if plan.feasible:
            return plan
        if first_failure is None:
            first_failure = plan
    if first_failure is not None:
        return first_failure
    return ReinsertionPlan(False, "no planned meeting satisfies eq. 8 with a subsequent "
                           "meeting of the same robot with its successor", new_ring=spread_ring)


def _splice(release: float, positions: Dict[str, Point], relays: List[str],
            trigger: SpreadEvent, target: SpreadEvent, spread_ring: List[str],
            travel_time: TravelTime, path_between: Callable[[Point, Point], List[Point]],
            step_m: float, pick: Callable[[Point, Sequence[Point]], int]) -> ReinsertionPlan:
    """Steps (II) and (III) for a chosen pair c_{j*} = trigger, c_{j*+1} = target."""
    j_star, j_next = target.pred, target.succ
    path = densify(path_between(trigger.point, target.point) or [trigger.point, target.point],
                   step_m)
    # Step (II): nearest point on the path and arrival time, then the order.
    index: Dict[str, int] = {}
    arrival: Dict[str, float] = {}
    points: Dict[str, Point] = {}
    for i in relays:
        k = pick(positions[i], path)
        index[i], points[i] = k, path[k]
        arrival[i] = release + float(travel_time(positions[i], path[k]))
    order = sorted(relays, key=lambda i: (arrival[i], index[i], i))
    # Step (III): chain of meetings, each attendable by both robots.
    new_events: List[PlannedEvent] = []
    prev_name, prev_time, prev_point = j_star, float(trigger.time_s), trigger.point
    for i in order:
        when = max(arrival[i], prev_time + float(travel_time(prev_point, points[i])))
        new_events.append(PlannedEvent(prev_name, i, when, points[i]))
        prev_name, prev_time, prev_point = i, when, points[i]
    handover_eta = prev_time + float(travel_time(prev_point, target.point))
    new_events.append(PlannedEvent(prev_name, j_next, float(target.time_s), target.point))
    feasible = math.isfinite(handover_eta) and handover_eta <= target.time_s
    if feasible:
        reason = "ok"
    elif not math.isfinite(handover_eta):
        reason = "a relay robot cannot reach the path between the meetings"
    else:
        reason = (f"{prev_name} reaches the meeting with {j_next} at {handover_eta:.1f} s, "
                  f"after its planned time {target.time_s:.1f} s")
    return ReinsertionPlan(
        feasible=feasible, reason=reason, order=order,
        new_ring=insert_after(spread_ring, j_star, order), events=new_events,
        j_star=j_star, j_next=j_next, trigger=trigger, replaced=target, path=path,
        arrival=arrival, meeting_points=points)


__all__ = ["TravelTime", "check_ring", "ring_neighbours", "ring_links", "repair_ring",
           "new_links", "insert_after", "SpreadEvent", "PlannedEvent", "relay_to_spread_ok",
           "ReinsertionPlan", "ring_from_events", "reinsertion_plan"]
