"""Meeting planner of the spread mode: the constrained two-vehicle routing of eq. (5).

When robots ``i`` and ``j`` meet at the confirmed event ``(t_ij, p_ij)`` they
choose the *next* event ``(t+_ij, p+_ij)`` and split the merged frontiers
``F_ij`` between them (section III-A, step III).  This module is a pure
function of a travel-time matrix; the robot agent builds the matrix from its
navigation graph.

The project's reading of eq. (5)
--------------------------------
* Both routes start at the robots' start nodes (normally node 0 = ``p_ij``) at
  their start times (normally ``t0 = t_ij``).
* Each robot visits, in order, some frontier nodes, all of its confirmed
  events ``tau_i`` (``FixedEvent``: "arrive by ``latest_s``, start no earlier
  than ``earliest_s`` (wait if early), stay ``dwell_s``"), and the common
  meeting node ``p+_ij``.  Confirmed events keep their chronological order;
  the new meeting may fall before, between or after them.
* A frontier is assigned to at most one robot, and only counts if visited
  before the robot's last event (a route ends at its last event: the meeting
  or a confirmed event).
* Both robots are at ``p+_ij`` at ``t+_ij`` (the earlier one waits), then stay
  ``meet_dwell_s``; afterwards each still makes its later confirmed events.
* ``t0 + min_gap_s <= t+_ij <= deadline_s`` with ``deadline_s = t_ij +
  T^_h(t_ij)`` (eq. 5 with eq. 6).  When no plan fits, the deadline is
  relaxed first, to when both robots are through with their confirmed
  events plus the same window (``MeetingPlan.deadline_relaxed``): the pair
  is over-committed, and a messenger among those events carries the
  latency bound.  Only then the gap is relaxed to 0
  (``MeetingPlan.min_gap_relaxed``); relaxing the gap first would have the
  pair "meet" again on the spot, again and again, without moving.
* ``p+_ij`` is one of ``candidate_nodes``; node 0 (``p_ij``, in ``M_ij`` by
  construction) is always admissible as well.
* Objective, lexicographic: the reward of the frontiers visited *before*
  the new meeting, then the total reward, then the earlier meeting, then
  the shorter total travel of both robots.  "Reach the maximum number of
  frontiers" is read as: first the frontiers before the next communication
  event (the ones this meeting really decides; ranking by the total alone
  makes a pair meet again at once, at the same place, and explore only
  afterwards), then those between it and a later confirmed event (so a
  frontier beyond what the deadline allows before the meeting is still
  explored).

``travel_s`` should hold shortest-path travel times (a metric); ``np.inf``
marks unreachable pairs, the diagonal is taken as 0.

Solvers
-------
* :func:`solve_tsptw` (default, approximate): "two TSPTW in sequence" with the
  OR-tools routing library.
* :func:`solve_mip` (exact): one CP-SAT model of both routes.
* :func:`fallback_plan`: the best plan without frontiers, by enumeration.
* :func:`plan_meeting` dispatches, times the call and never raises on an
  infeasible instance.
* :func:`check_plan` lists every violated constraint of a plan.

Both OR-tools models count time in integer milliseconds; durations are
rounded up and windows inwards, so an integer-feasible route is feasible in
seconds up to :data:`TIME_TOL_S` (only windows narrower than 1 ms are rounded
to the nearest millisecond).
"""

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from ortools.constraint_solver import pywrapcp, routing_enums_pb2
from ortools.sat.python import cp_model

_LOG = logging.getLogger(__name__)

TIME_RES_S = 1e-3   # one tick of the integer models
TIME_TOL_S = 2e-3   # slack allowed by check_plan for the tick rounding

FRONTIER = "frontier"
FIXED = "fixed"
MEET = "meet"
_START = "start"     # internal: the start (and end) node of a CP-SAT circuit


@dataclass(frozen=True)
class FixedEvent:
    """A confirmed event of a robot's plan (a meeting with its other ring
    neighbour, a return to the operator).

    Attributes:
        node: index into the travel matrix.
        earliest_s: the robot may not start it before this time (waits if early).
        latest_s: the robot must arrive by this time (a confirmed meeting has
            ``earliest_s == latest_s``).
        dwell_s: time spent there, seconds.
        label: free text for logs.
    """

    node: int
    earliest_s: float
    latest_s: float
    dwell_s: float = 0.0
    label: str = ""


@dataclass(frozen=True)
class MeetingProblem:
    """One instance of eq. (5); times in seconds, nodes index ``travel_s``.

    Attributes:
        t0_s: time of the current meeting ``t_ij``.
        travel_s: (n, n) travel times, ``np.inf`` where unreachable; node 0 is
            the current meeting point ``p_ij``.
        frontier_nodes: frontiers of the merged map (duplicates keep their
            largest reward; non-positive rewards are ignored).
        frontier_reward: reward of each frontier (> 0), same length.
        candidate_nodes: admissible next meeting points ``p+_ij`` (node 0 is
            always added).
        fixed_i, fixed_j: each robot's confirmed events, chronological.
        deadline_s: latest next meeting, ``t_ij + T^_h(t_ij)``.
        min_gap_s: the next meeting is at least this long after ``t0_s``.
        meet_dwell_s: duration of the next meeting.
        start_i, start_j: start nodes.
        start_time_i_s, start_time_j_s: start times (default ``t0_s``).
    """

    t0_s: float
    travel_s: np.ndarray
    frontier_nodes: Tuple[int, ...]
    frontier_reward: Tuple[float, ...]
    candidate_nodes: Tuple[int, ...]
    fixed_i: Tuple[FixedEvent, ...]
    fixed_j: Tuple[FixedEvent, ...]
    deadline_s: float
    min_gap_s: float = 20.0
    meet_dwell_s: float = 0.0
    start_i: int = 0
    start_j: int = 0
    start_time_i_s: Optional[float] = None
    start_time_j_s: Optional[float] = None


@dataclass
class MeetingPlan:
    """The updated plans ``tau+_i, tau+_j`` and the next event.

    ``route_*`` lists the nodes a robot visits after leaving its start, in
    order, with its confirmed events and ``meet_node``; ``arrival_*`` the
    arrival time at each (before any wait); ``kinds_*`` the role of each stop
    (``"frontier"``, ``"fixed"``, ``"meet"``).  ``min_gap_relaxed`` tells that
    the meeting may be earlier than ``t0 + min_gap``.
    """

    meet_node: int
    meet_time_s: float
    route_i: List[int]
    route_j: List[int]
    arrival_i: List[float]
    arrival_j: List[float]
    frontiers_i: List[int]
    frontiers_j: List[int]
    reward: float
    solver: str
    wall_ms: float
    feasible: bool
    kinds_i: List[str] = field(default_factory=list)
    kinds_j: List[str] = field(default_factory=list)
    min_gap_relaxed: bool = False
    reward_before: float = 0.0     # reward of the frontiers visited before the new meeting
    deadline_relaxed: bool = False


# --------------------------------------------------------------------------
# normalised instance and float schedules
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class _Stop:
    kind: str   # FRONTIER, FIXED, MEET (or _START inside the exact model)
    node: int
    ref: int    # index of the FixedEvent for FIXED, else -1


@dataclass(frozen=True)
class _Inst:
    """A validated problem with defaults filled in (robot 0 = i, 1 = j)."""

    d: np.ndarray                      # (n, n) float, zero diagonal
    t0: float
    deadline: float
    gap: float                         # the gap in force (0 once relaxed)
    meet_dwell: float
    frontiers: Tuple[int, ...]
    reward: Dict[int, float]
    meet_nodes: Tuple[int, ...]
    start: Tuple[int, int]
    start_time: Tuple[float, float]
    fixed: Tuple[Tuple[FixedEvent, ...], Tuple[FixedEvent, ...]]

    @property
    def lb(self) -> float:
        return self.t0 + self.gap


def _prepare(problem: MeetingProblem) -> _Inst:
    """Validate the structure of ``problem`` (ValueError if malformed)."""
    d = np.array(problem.travel_s, dtype=float)
    if d.ndim != 2 or d.shape[0] != d.shape[1] or d.shape[0] == 0:
        raise ValueError(f"travel_s must be a square (n, n) array, got shape {d.shape}")
    if np.isnan(d).any() or (d < 0).any():
        raise ValueError("travel_s must hold non-negative times or inf")
    np.fill_diagonal(d, 0.0)
    n = d.shape[0]

    def node_ok(v: int, what: str) -> int:
        if not 0 <= int(v) < n:
            raise ValueError(f"{what} node {v} is outside the travel matrix (n={n})")
        return int(v)

    if len(problem.frontier_nodes) != len(problem.frontier_reward):
        raise ValueError("frontier_nodes and frontier_reward differ in length")
    reward: Dict[int, float] = {}
    for v, w in zip(problem.frontier_nodes, problem.frontier_reward):
        v = node_ok(v, "frontier")
        if math.isfinite(w) and w > 0:
            reward[v] = max(reward.get(v, 0.0), float(w))
    meet = [node_ok(v, "candidate") for v in problem.candidate_nodes]
    meet_nodes = tuple(dict.fromkeys(meet + [0]))
    fixed = (tuple(problem.fixed_i), tuple(problem.fixed_j))
    for events in fixed:
        for ev in events:
            node_ok(ev.node, "fixed event")
            if not (ev.earliest_s <= ev.latest_s and ev.dwell_s >= 0):
                raise ValueError(f"fixed event {ev} needs earliest <= latest and dwell >= 0")
    t0 = float(problem.t0_s)
    st = (t0 if problem.start_time_i_s is None else float(problem.start_time_i_s),
          t0 if problem.start_time_j_s is None else float(problem.start_time_j_s))
    return _Inst(d=d, t0=t0, deadline=float(problem.deadline_s), gap=max(0.0, float(problem.min_gap_s)),
                 meet_dwell=max(0.0, float(problem.meet_dwell_s)),
                 frontiers=tuple(sorted(reward)), reward=reward, meet_nodes=meet_nodes,
                 start=(node_ok(problem.start_i, "start"), node_ok(problem.start_j, "start")),
                 start_time=st, fixed=fixed)


def _walk(inst: _Inst, r: int, stops: Sequence[_Stop],
          meet_time: Optional[float]) -> Tuple[List[float], bool]:
    """Earliest-time schedule of robot ``r`` along ``stops``.

    Returns the arrival times (s) and whether every window holds exactly.  With
    ``meet_time=None`` the walk stops at the meeting stop (its arrival is the
    last entry), which gives the robot's earliest arrival there.
    """
    t, node, ok, arr = inst.start_time[r], inst.start[r], True, []
    for s in stops:
        a = t + inst.d[node, s.node]
        arr.append(float(a))
        if s.kind == FIXED:
            ev = inst.fixed[r][s.ref]
            ok = ok and a <= ev.latest_s
            t = max(a, ev.earliest_s) + ev.dwell_s
        elif s.kind == MEET:
            if meet_time is None:
                return arr, ok and math.isfinite(a)
            ok = ok and a <= meet_time
            t = meet_time + inst.meet_dwell
        else:
            t = a
        node = s.node
        if not math.isfinite(t):
            ok = False
    return arr, ok


def _latest_meet_start(inst: _Inst, r: int, meet_node: int, post: Sequence[_Stop]) -> float:
    """Latest meeting start (s) that keeps the stops after the meeting feasible."""
    la, nxt = math.inf, -1       # latest arrival at the next stop, its node
    for s in reversed(post):
        dep = la - inst.d[s.node, nxt] if nxt >= 0 else math.inf
        if s.kind == FIXED:
            ev = inst.fixed[r][s.ref]
            if ev.earliest_s + ev.dwell_s > dep:
                return -math.inf
            la = min(ev.latest_s, dep - ev.dwell_s)
        else:
            la = dep
        nxt = s.node
    dep = la - inst.d[meet_node, nxt] if nxt >= 0 else math.inf
    return dep - inst.meet_dwell


def _split(stops: Sequence[_Stop]) -> Tuple[List[_Stop], List[_Stop]]:
    k = next(i for i, s in enumerate(stops) if s.kind == MEET)
    return list(stops[:k]), list(stops[k + 1:])


def _travel(inst: _Inst, r: int, stops: Sequence[_Stop]) -> float:
    nodes = [inst.start[r]] + [s.node for s in stops]
    return float(sum(inst.d[a, b] for a, b in zip(nodes[:-1], nodes[1:])))


def _assemble(inst: _Inst, stops_i: Sequence[_Stop], stops_j: Sequence[_Stop],
              solver: str, relaxed: bool) -> Optional[MeetingPlan]:
    """Time both routes (earliest schedule, synchronous meeting); None if infeasible."""
    pre_i, _ = _walk(inst, 0, stops_i, None)
    pre_j, _ = _walk(inst, 1, stops_j, None)
    meet = max(pre_i[-1], pre_j[-1], inst.lb)
    if not (math.isfinite(meet) and meet <= inst.deadline):
        return None
    arr_i, ok_i = _walk(inst, 0, stops_i, meet)
    arr_j, ok_j = _walk(inst, 1, stops_j, meet)
    if not (ok_i and ok_j):
        return None
    node = next(s.node for s in stops_i if s.kind == MEET)
    f_i = [s.node for s in stops_i if s.kind == FRONTIER]
    f_j = [s.node for s in stops_j if s.kind == FRONTIER]
    before = [s.node for stops in (stops_i, stops_j) for s in _split(stops)[0] if s.kind == FRONTIER]
    return MeetingPlan(
        meet_node=node, meet_time_s=float(meet),
        route_i=[s.node for s in stops_i], route_j=[s.node for s in stops_j],
        arrival_i=arr_i, arrival_j=arr_j, frontiers_i=f_i, frontiers_j=f_j,
        reward=float(sum(inst.reward[f] for f in f_i + f_j)), solver=solver, wall_ms=0.0,
        feasible=True, kinds_i=[s.kind for s in stops_i], kinds_j=[s.kind for s in stops_j],
        min_gap_relaxed=relaxed, reward_before=float(sum(inst.reward[f] for f in before)))


def _plan_key(inst: _Inst, plan: MeetingPlan) -> Tuple[float, float, float, float]:
    """Sort key: more reward before the meeting, more reward, earlier meeting, less travel."""
    travel = 0.0
    for start, route in ((inst.start[0], plan.route_i), (inst.start[1], plan.route_j)):
        nodes = [start] + list(route)
        travel += float(sum(inst.d[a, b] for a, b in zip(nodes[:-1], nodes[1:])))
    return (-round(plan.reward_before, 9), -round(plan.reward, 9), round(plan.meet_time_s, 6), round(travel, 6))


def _better(inst: _Inst, a: Optional[MeetingPlan], b: Optional[MeetingPlan]) -> Optional[MeetingPlan]:
    if a is None:
        return b
    if b is None:
        return a
    return b if _plan_key(inst, b) < _plan_key(inst, a) else a


# --------------------------------------------------------------------------
# meeting windows without frontiers, and the fallback
# --------------------------------------------------------------------------

def _meet_tables(inst: _Inst, r: int) -> Tuple[np.ndarray, np.ndarray]:
    """Meeting windows of robot ``r`` without frontiers.

    Returns ``A, B`` of shape (m + 1, len(meet_nodes)), m = number of
    confirmed events: meeting at candidate ``c`` right after the first ``k``
    events, ``A[k, c]`` is the earliest arrival at ``c`` and ``B[k, c]`` the
    latest meeting start that keeps events ``k..m-1`` feasible (inf / -inf
    when the prefix / suffix cannot be made).
    """
    events, d, c = inst.fixed[r], inst.d, np.array(inst.meet_nodes)
    m = len(events)
    dep, node = [inst.start_time[r]], [inst.start[r]]
    for ev in events:                                    # forward over the prefix
        a = dep[-1] + d[node[-1], ev.node]
        dep.append(max(a, ev.earliest_s) + ev.dwell_s if a <= ev.latest_s else math.inf)
        node.append(ev.node)
    la = [math.inf] * (m + 1)                            # backward over the suffix
    for k in range(m - 1, -1, -1):
        ev = events[k]
        nxt = la[k + 1] - d[ev.node, events[k + 1].node] if k + 1 < m else math.inf
        la[k] = -math.inf if ev.earliest_s + ev.dwell_s > nxt else min(ev.latest_s, nxt - ev.dwell_s)
    A = np.array([dep[k] + d[node[k], c] for k in range(m + 1)])
    B = np.array([la[k] - d[c, events[k].node] - inst.meet_dwell if k < m else np.full(len(c), np.inf)
                  for k in range(m + 1)])
    return A, B


def _frontierless(inst: _Inst, solver: str, relaxed: bool) -> Optional[MeetingPlan]:
    """Best plan without frontiers: every candidate and meeting position."""
    (Ai, Bi), (Aj, Bj) = _meet_tables(inst, 0), _meet_tables(inst, 1)
    M = np.maximum(np.maximum(Ai[:, None, :], Aj[None, :, :]), inst.lb)     # (ki, kj, c)
    ok = M <= np.minimum(np.minimum(Bi[:, None, :], Bj[None, :, :]), inst.deadline)
    best = None
    for ki, kj, ci in zip(*np.nonzero(ok)):
        ev_i = [_Stop(FIXED, e.node, k) for k, e in enumerate(inst.fixed[0])]
        ev_j = [_Stop(FIXED, e.node, k) for k, e in enumerate(inst.fixed[1])]
        meet = _Stop(MEET, inst.meet_nodes[ci], -1)
        plan = _assemble(inst, ev_i[:ki] + [meet] + ev_i[ki:], ev_j[:kj] + [meet] + ev_j[kj:],
                         solver, relaxed)
        best = _better(inst, best, plan)
    return best


def _unreachable_plan(inst: _Inst) -> MeetingPlan:
    """Infeasible instance: both do their events, then go back to node 0."""
    arr: List[List[float]] = []
    stops = []
    for r in (0, 1):
        s = [_Stop(FIXED, e.node, k) for k, e in enumerate(inst.fixed[r])] + [_Stop(MEET, 0, -1)]
        t, node, a = inst.start_time[r], inst.start[r], []
        for st in s:
            t = t + inst.d[node, st.node]
            a.append(float(t))
            if st.kind == FIXED:
                ev = inst.fixed[r][st.ref]
                t = max(t, ev.earliest_s) + ev.dwell_s
            node = st.node
        arr.append(a)
        stops.append(s)
    return MeetingPlan(
        meet_node=0, meet_time_s=float(max(arr[0][-1], arr[1][-1])),
        route_i=[s.node for s in stops[0]], route_j=[s.node for s in stops[1]],
        arrival_i=arr[0], arrival_j=arr[1], frontiers_i=[], frontiers_j=[], reward=0.0,
        solver="fallback", wall_ms=0.0, feasible=False,
        kinds_i=[s.kind for s in stops[0]], kinds_j=[s.kind for s in stops[1]])


def _late_deadline(inst: _Inst) -> float:
    """Relaxed deadline: both robots through with their confirmed events (earliest
    schedule), plus the original window."""
    ends = []
    for r in (0, 1):
        t, node = inst.start_time[r], inst.start[r]
        for ev in inst.fixed[r]:
            t = max(t + inst.d[node, ev.node], ev.earliest_s) + ev.dwell_s
            node = ev.node
        ends.append(t)
    late = max(ends) + max(inst.deadline - inst.t0, inst.gap)
    return late if math.isfinite(late) else inst.deadline


def _with_gap_relaxation(inst: _Inst, solve) -> Optional[MeetingPlan]:
    """Run ``solve(inst, relaxed)``; if nothing fits, with the late deadline,
    then without the gap."""
    plan = solve(inst, False)
    if plan is None:
        late = _late_deadline(inst)
        if late > inst.deadline:
            plan = solve(dataclasses.replace(inst, deadline=late), False)
            if plan is not None:
                plan.deadline_relaxed = True
    if plan is None and inst.gap > 0:
        plan = solve(dataclasses.replace(inst, gap=0.0), True)
    return plan


def fallback_plan(problem: MeetingProblem) -> MeetingPlan:
    """The best plan that visits no frontier (earliest meeting, then least travel).

    Every admissible meeting node and every meeting position among the
    confirmed events is tried, first with ``min_gap_s`` and then without.  If
    nothing is feasible the plan has ``feasible=False``: both robots do their
    confirmed events and go back to node 0, and ``meet_time_s`` is when both
    can be there (inf if one cannot reach it).
    """
    t_start = time.perf_counter()
    inst = _prepare(problem)
    plan = _with_gap_relaxation(inst, lambda x, rel: _frontierless(x, "fallback", rel))
    if plan is None:
        plan = _unreachable_plan(inst)
    plan.wall_ms = (time.perf_counter() - t_start) * 1e3
    return plan


# --------------------------------------------------------------------------
# integer time for the OR-tools models
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class _Ticks:
    """Conversion of seconds to integer ticks relative to ``base``."""

    base: float

    def lo(self, t: float) -> int:
        """A lower bound, rounded up."""
        return int(math.ceil((t - self.base) / TIME_RES_S - 1e-6))

    def hi(self, t: float) -> int:
        """An upper bound, rounded down."""
        return int(math.floor((t - self.base) / TIME_RES_S + 1e-6))

    def window(self, lo_s: float, hi_s: float) -> Tuple[int, int]:
        """Inward-rounded window; one narrower than a tick snaps to its middle."""
        a, b = self.lo(lo_s), self.hi(hi_s)
        if a > b and hi_s >= lo_s:
            a = b = int(round(((lo_s + hi_s) / 2 - self.base) / TIME_RES_S))
        return a, b


def _ticks_for(inst: _Inst) -> _Ticks:
    return _Ticks(base=min(inst.t0, *inst.start_time))


def _duration_ticks(x: np.ndarray, big: int) -> np.ndarray:
    """Durations (s) in ticks rounded up; inf becomes ``big``."""
    out = np.full(np.shape(x), big, dtype=np.int64)
    fin = np.isfinite(x)
    out[fin] = np.minimum(np.ceil(np.asarray(x)[fin] / TIME_RES_S - 1e-6), big).astype(np.int64)
    return out


def _horizon(inst: _Inst, tk: _Ticks) -> int:
    ends = [inst.deadline] + [ev.latest_s for evs in inst.fixed for ev in evs] + list(inst.start_time)
    ends = [t for t in ends if math.isfinite(t)] or [tk.base]    # an event at t = inf bounds nothing
    return max(tk.hi(max(ends)), 1) + 1


def _useful_frontiers(inst: _Inst, r: int, meet_windows: Dict[int, Tuple[float, float]]) -> List[int]:
    """Frontiers that robot ``r`` could reach and still leave for some event of its own."""
    sinks = [ev.node for ev in inst.fixed[r]] + list(meet_windows)
    if not sinks or not inst.frontiers:
        return []
    last = max([inst.deadline] + [ev.latest_s for ev in inst.fixed[r]])
    f = np.array(inst.frontiers)
    reach = inst.start_time[r] + inst.d[inst.start[r], f]
    back = inst.d[np.ix_(f, np.array(sinks))].min(axis=1)
    keep = (reach + back <= last) & np.isfinite(back)
    return [int(v) for v in f[keep]]


def _mutual_windows(inst: _Inst) -> Tuple[Dict[int, Tuple[float, float]], Dict[int, Tuple[float, float]]]:
    """Per robot, the seconds window each admissible meeting node allows the OTHER robot.

    ``win[r][c] = (E, L)``: the other robot cannot reach ``c`` before ``E``
    and cannot start the meeting after ``L`` (relaxation over its meeting
    positions, frontiers ignored); only nodes feasible for both are listed.
    """
    tabs = [_meet_tables(inst, 0), _meet_tables(inst, 1)]
    res: List[Dict[int, Tuple[float, float]]] = [{}, {}]
    for ci, c in enumerate(inst.meet_nodes):
        rng = []
        for A, B in tabs:
            a, b = A[:, ci], np.minimum(B[:, ci], inst.deadline)
            ok = np.maximum(a, inst.lb) <= b
            rng.append((float(a[ok].min()), float(b[ok].max())) if ok.any() else None)
        if rng[0] is None or rng[1] is None:
            continue
        lo = max(inst.lb, rng[0][0], rng[1][0])
        hi = min(rng[0][1], rng[1][1])
        if lo > hi:
            continue
        res[0][c] = (max(inst.lb, rng[1][0]), rng[1][1])
        res[1][c] = (max(inst.lb, rng[0][0]), rng[0][1])
    return res[0], res[1]


# --------------------------------------------------------------------------
# approximate solver: two TSPTW in sequence (OR-tools routing)
# --------------------------------------------------------------------------

_MEET_TIME_WEIGHT = 2        # cost per tick of a later meeting (travel costs 1 per tick)
_ROUTING_SOLUTION_LIMIT = 200
_MAX_RESTARTS = 4            # seeded restarts from frontier meeting nodes, earliest meeting first
_MIN_CALL_S = 0.005          # least wall time given to one routing call
# deterministic first solution; see _route_one for the other starts
_FIRST_SOLUTION = "PARALLEL_CHEAPEST_INSERTION"


def _seed_routes(inst: _Inst, r: int, meet_windows: Dict[int, Tuple[float, float]]) -> List[List[_Stop]]:
    """Robot ``r``'s routes without frontiers, one per meeting node of ``meet_windows``
    that it can make (its earliest meeting position), earliest meeting first."""
    A, B = _meet_tables(inst, r)
    found: List[Tuple[float, int, int]] = []
    for ci, c in enumerate(inst.meet_nodes):
        if c not in meet_windows:
            continue
        lo, hi = meet_windows[c]
        for k in range(A.shape[0]):
            m = max(A[k, ci], lo, inst.lb)
            if m <= min(B[k, ci], hi, inst.deadline):
                found.append((m, ci, k))
                break
    events = [_Stop(FIXED, e.node, k) for k, e in enumerate(inst.fixed[r])]
    return [events[:k] + [_Stop(MEET, inst.meet_nodes[ci], -1)] + events[k:] for _, ci, k in sorted(found)]


def _route_one(inst: _Inst, r: int, frontiers: Sequence[int], meet_windows: Dict[int, Tuple[float, float]],
               time_cap_s: float) -> Optional[List[_Stop]]:
    """TSPTW of robot ``r``: optional frontiers, mandatory confirmed events, one meeting node.

    ``meet_windows[c]`` is the (earliest, latest) meeting start at node ``c``
    in seconds.  Dropping a frontier costs more than any travel or meeting
    time, so reward comes first; a later meeting costs ``_MEET_TIME_WEIGHT``
    per tick, travel 1.  The first solution is a parallel cheapest insertion,
    improved by greedy descent, which stops at a local optimum (or at the
    solution limit): the result is deterministic unless the wall-time cap
    ``time_cap_s`` is hit, which normal calls (1-3 ms) never do.  Returns
    the stops in visiting order, or None if no route was found.
    """
    tk = _ticks_for(inst)
    H = _horizon(inst, tk)
    wins = {c: tk.window(lo, hi) for c, (lo, hi) in meet_windows.items()}
    wins = {c: w for c, w in wins.items() if w[0] <= w[1]}
    seeds = [sd for sd in _seed_routes(inst, r, meet_windows)
             if next(x.node for x in sd if x.kind == MEET) in wins]
    if not seeds:
        return None                  # not even a route without frontiers
    stops = ([_Stop(FRONTIER, f, -1) for f in frontiers]
             + [_Stop(FIXED, e.node, k) for k, e in enumerate(inst.fixed[r])]
             + [_Stop(MEET, c, -1) for c in wins])
    nodes = np.array([inst.start[r], inst.start[r]] + [s.node for s in stops])   # model 0 start, 1 end
    svc = np.array([0, 0] + [_duration_ticks(np.array(inst.fixed[r][s.ref].dwell_s), H).item()
                             if s.kind == FIXED else
                             (_duration_ticks(np.array(inst.meet_dwell), H).item() if s.kind == MEET else 0)
                             for s in stops], dtype=np.int64)
    big = H + 1
    dist = _duration_ticks(inst.d[np.ix_(nodes, nodes)], big)
    transit = np.minimum(svc[:, None] + dist, big)
    transit[:, 1] = 0
    is_frontier = np.array([False, False] + [s.kind == FRONTIER for s in stops])
    transit[is_frontier, 1] = big    # frontiers only before the last event (beyond the capacity)
    dist[:, 1] = 0
    transit[1, :] = 0
    dist[1, :] = 0
    # "met" counts the meetings behind the robot (0 before the new meeting, 1 after)
    is_meet = np.array([False, False] + [s.kind == MEET for s in stops])
    met = np.zeros_like(dist)
    met[is_meet, :] = 1

    manager = pywrapcp.RoutingIndexManager(len(nodes), 1, [0], [1])
    routing = pywrapcp.RoutingModel(manager)
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(dist.tolist()))
    routing.AddDimension(routing.RegisterTransitMatrix(transit.tolist()), H, H, False, "time")
    tdim = routing.GetDimensionOrDie("time")
    routing.AddDimension(routing.RegisterTransitMatrix(met.tolist()), 0, 1, True, "met")
    mdim = routing.GetDimensionOrDie("met")
    tdim.CumulVar(routing.Start(0)).SetRange(tk.lo(inst.start_time[r]), tk.lo(inst.start_time[r]))

    rew = [inst.reward[s.node] for s in stops if s.kind == FRONTIER]
    # Lexicographic costs: a frontier after the meeting costs ``after_cost``
    # per unit of reward, a dropped one ``after_cost + time_cost``; either
    # outweighs any travel and meeting-time cost (at most ``time_cost``).
    time_cost = (len(nodes) + _MEET_TIME_WEIGHT + 1) * H
    after_cost = time_cost * (int(math.ceil(sum(rew) / min(rew))) + 1) if rew else 0
    meet_idx, fixed_idx = [], []
    for k, s in enumerate(stops):
        idx = manager.NodeToIndex(k + 2)
        if s.kind == FRONTIER:
            q = inst.reward[s.node] / min(rew)
            routing.AddDisjunction([idx], int(min((after_cost + time_cost) * q, 4e18)))
            mdim.SetCumulVarSoftUpperBound(idx, 0, int(min(after_cost * q, 4e18)))
        elif s.kind == FIXED:
            ev = inst.fixed[r][s.ref]
            tdim.CumulVar(idx).SetRange(*tk.window(ev.earliest_s, ev.latest_s))
            fixed_idx.append(idx)
        else:
            tdim.CumulVar(idx).SetRange(*wins[s.node])
            tdim.SetCumulVarSoftUpperBound(idx, max(tk.lo(inst.lb), 0), _MEET_TIME_WEIGHT)
            meet_idx.append(idx)
    routing.AddDisjunction(meet_idx)                        # exactly one meeting node (no penalty)
    slv = routing.solver()
    for a, b in zip(fixed_idx[:-1], fixed_idx[1:]):         # confirmed events keep their order
        gap = int(transit[manager.IndexToNode(a), manager.IndexToNode(b)])
        slv.Add(tdim.CumulVar(b) >= tdim.CumulVar(a) + gap)

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, _FIRST_SOLUTION)
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GREEDY_DESCENT
    params.solution_limit = _ROUTING_SOLUTION_LIMIT
    params.sat_parameters.catch_sigint_signal = False   # its CP-SAT scheduling (soft bounds) would reset SIGINT too
    params.time_limit.FromMilliseconds(max(1, int(time_cap_s * 1e3)))
    routing.CloseModelWithParameters(params)
    where = {(s.kind, s.node, s.ref): manager.NodeToIndex(k + 2) for k, s in enumerate(stops)}
    best, best_cost = None, None
    # The insertion heuristic settles on the cheapest meeting node first and
    # greedy descent cannot trade it for a farther one; a meeting node that
    # is also a frontier is the typical loss, so the search also starts from
    # those nodes' routes without frontiers (and from the earliest one when
    # the heuristic finds nothing).
    frontier_set = set(frontiers)
    restarts = 0
    for seed in [None] + seeds:
        if seed is None:
            sol = routing.SolveWithParameters(params)
        else:
            if best is not None and next(x.node for x in seed if x.kind == MEET) not in frontier_set:
                continue
            if best is not None and restarts >= _MAX_RESTARTS:
                break
            restarts += 1
            init = routing.ReadAssignmentFromRoutes([[where[(x.kind, x.node, x.ref)] for x in seed]], True)
            sol = routing.SolveFromAssignmentWithParameters(init, params) if init is not None else None
        if sol is not None and (best_cost is None or sol.ObjectiveValue() < best_cost):
            best, best_cost = _read_route(routing, manager, sol, stops), sol.ObjectiveValue()
    return best


def _read_route(routing, manager, sol, stops: List[_Stop]) -> List[_Stop]:
    """The stops of the routing solution, in order."""
    out, idx = [], sol.Value(routing.NextVar(routing.Start(0)))
    while not routing.IsEnd(idx):
        out.append(stops[manager.IndexToNode(idx) - 2])
        idx = sol.Value(routing.NextVar(idx))
    return out


def _fix_order(stops: List[_Stop]) -> List[_Stop]:
    """Confirmed events listed in their own order.

    The models order them by time (dwell plus travel), so two can only come
    out swapped when they are at zero distance and at the same time.
    """
    pos = [k for k, s in enumerate(stops) if s.kind == FIXED]
    evs = sorted((stops[k] for k in pos), key=lambda s: s.ref)
    out = list(stops)
    for k, s in zip(pos, evs):
        out[k] = s
    return out


def _two_stage(inst: _Inst, first: int, relaxed: bool, deadline_wall: float, calls_left: int,
               windows: Tuple[Dict[int, Tuple[float, float]], Dict[int, Tuple[float, float]]]
               ) -> Optional[MeetingPlan]:
    """Route robot ``first`` (choosing the meeting node), then the other one.

    ``windows`` is :func:`_mutual_windows` of ``inst``.
    """
    second = 1 - first
    excluded: List[int] = []
    plan = None
    for _ in range(3):                       # the chosen node, then up to two next-best ones
        win_a = {c: w for c, w in windows[first].items() if c not in excluded}
        if not win_a:
            break
        left = deadline_wall - time.perf_counter()
        if left <= 0:
            break
        cap = max(_MIN_CALL_S, left / max(calls_left, 1))
        stops_a = _route_one(inst, first, _useful_frontiers(inst, first, win_a), win_a, cap)
        calls_left = max(calls_left - 1, 1)
        if stops_a is None:
            break
        stops_a = _fix_order(stops_a)
        pre, post = _split(stops_a)
        c = next(s.node for s in stops_a if s.kind == MEET)
        arr_a, _ = _walk(inst, first, stops_a, None)
        # without its later frontiers the first robot can wait longer for the other
        variants = [stops_a]
        if any(s.kind == FRONTIER for s in post):
            variants.append(pre + [stops_a[len(pre)]] + [s for s in post if s.kind != FRONTIER])
        for sa in variants:
            latest = min(inst.deadline, _latest_meet_start(inst, first, c, _split(sa)[1]))
            win_b = {c: (max(inst.lb, arr_a[-1]), latest)}
            if win_b[c][0] > latest:
                continue
            taken = {s.node for s in sa if s.kind == FRONTIER}
            free = [f for f in _useful_frontiers(inst, second, win_b) if f not in taken]
            left = deadline_wall - time.perf_counter()
            if left <= 0:
                break
            cap = max(_MIN_CALL_S, left / max(calls_left, 1))
            stops_b = _route_one(inst, second, free, win_b, cap)
            calls_left = max(calls_left - 1, 1)
            if stops_b is None:
                continue
            stops_b = _fix_order(stops_b)
            pair = (sa, stops_b) if first == 0 else (stops_b, sa)
            plan = _assemble(inst, pair[0], pair[1], "tsptw", relaxed)
            if plan is not None:
                return plan
        excluded.append(c)
    return plan


def solve_tsptw(problem: MeetingProblem, time_cap_s: float = 0.05) -> MeetingPlan:
    """Approximate eq. (5): two TSPTW in sequence (section III-A, step III).

    Robot ``i`` is routed first: its frontiers are optional (penalty
    proportional to the reward), its confirmed events mandatory in their
    windows, and it picks one meeting node among copies of the admissible
    nodes, each with the window the other robot allows there.  Robot ``j`` is
    then routed to that node with the frontiers left, arriving no earlier
    than ``i`` and no later than ``i`` can wait.  The same is done with ``j``
    first, and the best of the two plans and the frontier-less fallback is
    kept (the second order is skipped when the first takes every frontier at
    the earliest allowed meeting).  If the second robot cannot make it, the
    first one's later frontiers are dropped, then the next-best meeting node
    is tried.  ``time_cap_s`` is a soft budget for the whole call: each
    OR-tools call gets its share of what is left (at least ``_MIN_CALL_S``)
    and no call starts once it is spent; typical calls stop earlier, by the
    solution limit, so the result is deterministic.
    """
    t_start = time.perf_counter()
    inst = _prepare(problem)
    deadline_wall = t_start + max(time_cap_s, 1e-3)

    def run(x: _Inst, relaxed: bool) -> Optional[MeetingPlan]:
        best = _frontierless(x, "fallback", relaxed)
        if best is None:
            return None                      # the meeting alone is impossible (metric travel times)
        windows = _mutual_windows(x)
        useful = set(_useful_frontiers(x, 0, windows[0])) | set(_useful_frontiers(x, 1, windows[1]))
        top = sum(x.reward[f] for f in useful)
        for k, first in enumerate((0, 1) if useful else ()):
            if best.reward_before >= top - 1e-9 and best.meet_time_s <= x.lb + TIME_TOL_S:
                break                        # every frontier at the earliest meeting: unbeatable
            best = _better(x, best, _two_stage(x, first, relaxed, deadline_wall, 4 - 2 * k, windows))
        return best

    plan = _with_gap_relaxation(inst, run)
    if plan is None:
        plan = _unreachable_plan(inst)
    plan.wall_ms = (time.perf_counter() - t_start) * 1e3
    return plan


# --------------------------------------------------------------------------
# exact solver: one CP-SAT model
# --------------------------------------------------------------------------

def _mip(inst: _Inst, relaxed: bool, time_cap_s: float, workers: int) -> Tuple[Optional[MeetingPlan], str]:
    """Exact model; returns (plan or None, CP-SAT status name of the first phase)."""
    t_end = time.perf_counter() + time_cap_s
    tk = _ticks_for(inst)
    H = _horizon(inst, tk)
    windows = _mutual_windows(inst)
    cands = [c for c in inst.meet_nodes if c in windows[0]]
    lb, ub = max(tk.lo(inst.lb), 0), tk.hi(inst.deadline)
    if not cands or lb > ub:
        return None, "INFEASIBLE"
    model = cp_model.CpModel()
    M = model.NewIntVar(lb, ub, "meet")
    y = {c: model.NewBoolVar(f"y{c}") for c in cands}
    model.AddExactlyOne(y.values())
    visit: List[Dict[int, cp_model.IntVar]] = [{}, {}]     # frontier node -> visited literal
    before: List[Dict[int, cp_model.IntVar]] = [{}, {}]    # frontier node -> visited before the meeting
    arcs_all: List[List[Tuple[int, int, cp_model.IntVar]]] = [[], []]
    stops_all: List[List[_Stop]] = [[], []]
    travel_terms = []
    for r in (0, 1):
        fr = _useful_frontiers(inst, r, windows[r])
        # model node 0 is the start and the end of the route
        stops = ([_Stop(_START, inst.start[r], -1)] + [_Stop(FRONTIER, f, -1) for f in fr]
                 + [_Stop(FIXED, e.node, k) for k, e in enumerate(inst.fixed[r])]
                 + [_Stop(MEET, c, -1) for c in cands])
        stops_all[r] = stops
        n = len(stops)
        nodes = np.array([s.node for s in stops])
        dist = _duration_ticks(inst.d[np.ix_(nodes, nodes)], H + 1)
        svc, lo, hi = [0] * n, [0] * n, [H] * n
        lo[0] = hi[0] = tk.lo(inst.start_time[r])
        for u in range(1, n):
            s = stops[u]
            if s.kind == FIXED:
                ev = inst.fixed[r][s.ref]
                svc[u] = int(_duration_ticks(np.array(ev.dwell_s), H).item())
                lo[u], hi[u] = tk.window(ev.earliest_s, ev.latest_s)
            elif s.kind == MEET:
                svc[u] = int(_duration_ticks(np.array(inst.meet_dwell), H).item())
                w_lo, w_hi = tk.window(*windows[r][s.node])
                lo[u], hi[u] = max(lb, w_lo), min(ub, w_hi)
            lo[u] = max(lo[u], lo[0] + int(dist[0, u]))
        events = [u for u in range(1, n) if stops[u].kind in (FIXED, MEET)]
        for u in range(1, n):       # a frontier must leave time to reach a later event
            if stops[u].kind == FRONTIER:
                hi[u] = max([hi[v] - int(dist[u, v]) for v in events if lo[v] <= hi[v]] + [-1])
        if any(lo[u] > hi[u] for u in events if stops[u].kind == FIXED):
            return None, "INFEASIBLE"
        T = [model.NewIntVar(min(lo[u], hi[u]), hi[u], f"T{r}_{u}") for u in range(n)]
        arcs = []
        for u in range(n):
            su = stops[u]
            if su.kind in (FRONTIER, MEET):            # optional node: a self-loop skips it
                skip = model.NewBoolVar(f"skip{r}_{u}")
                arcs.append((u, u, skip))
                if lo[u] > hi[u]:
                    model.Add(skip == 1)
                if su.kind == MEET:
                    model.Add(skip == y[su.node].Not())
                    model.Add(T[u] == M).OnlyEnforceIf(y[su.node])
                else:
                    visit[r][su.node] = skip.Not()
                    b = model.NewBoolVar(f"before{r}_{u}")     # visited before the new meeting
                    model.AddImplication(b, skip.Not())
                    model.Add(T[u] <= M).OnlyEnforceIf(b)
                    before[r][su.node] = b
            for v in range(n):
                sv = stops[v]
                if v == u or (su.kind == MEET and sv.kind == MEET):
                    continue                            # meeting copies exclude each other
                if su.kind == FIXED and sv.kind == FIXED and sv.ref < su.ref:
                    continue                            # confirmed events keep their order
                if v == 0:                              # back to node 0 = end of the route
                    if su.kind in (FIXED, MEET):        # frontiers only before the last event
                        arcs.append((u, 0, model.NewBoolVar(f"x{r}_{u}_0")))
                    continue
                dt = int(dist[u, v])
                if dt > H or lo[u] + svc[u] + dt > hi[v] or lo[v] > hi[v]:
                    continue
                lit = model.NewBoolVar(f"x{r}_{u}_{v}")
                arcs.append((u, v, lit))
                model.Add(T[v] >= T[u] + svc[u] + dt).OnlyEnforceIf(lit)
                travel_terms.append(dt * lit)
        model.AddCircuit(arcs)
        arcs_all[r] = arcs
        fixed_u = [u for u in range(1, n) if stops[u].kind == FIXED]
        for a, b in zip(fixed_u[:-1], fixed_u[1:]):    # order by time (metric travel times)
            model.Add(T[b] >= T[a] + svc[a] + int(dist[a, b]))
    for f in inst.frontiers:                           # each frontier to at most one robot
        lits = [visit[r][f] for r in (0, 1) if f in visit[r]]
        if len(lits) == 2:
            model.AddBoolOr([lits[0].Not(), lits[1].Not()])
    rmax = max(inst.reward.values()) if inst.reward else 1.0
    w = {f: max(1, int(round(inst.reward[f] / rmax * 1e6))) for f in inst.frontiers}
    reward_expr = sum(w[f] * lit for r in (0, 1) for f, lit in visit[r].items())
    before_expr = sum(w[f] * lit for r in (0, 1) for f, lit in before[r].items())
    travel_expr = sum(travel_terms)

    solver = cp_model.CpSolver()
    solver.parameters.num_workers = workers
    solver.parameters.random_seed = 0
    solver.parameters.catch_sigint_signal = False   # else CP-SAT swallows Ctrl-C and resets SIGINT to SIG_DFL
    solver.parameters.linearization_level = 0    # propagation beats the LP on these small circuits
    solver.parameters.cp_model_probing_level = 0
    status_name, best_arcs = "UNKNOWN", None
    # lexicographic objective: reward before the meeting, reward, meeting time, travel
    phases = ((before_expr, True), (reward_expr, True), (M, False), (travel_expr, False))
    for phase, (expr, maximise) in enumerate(phases):
        left = t_end - time.perf_counter()
        if left <= 0:
            break
        if maximise:
            model.Maximize(expr)
        else:
            model.Minimize(expr)
        solver.parameters.max_time_in_seconds = left
        st = solver.Solve(model)
        if phase == 0:
            status_name = solver.StatusName(st)
        if st not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            break
        best_arcs = [[(u, v) for u, v, lit in arcs_all[r] if u != v and solver.BooleanValue(lit)]
                     for r in (0, 1)]
        if st != cp_model.OPTIMAL:
            break
        bound = int(round(solver.ObjectiveValue()))
        model.Add(expr >= bound if maximise else expr <= bound)
        model.ClearHints()
        for r in (0, 1):
            for _, _, lit in arcs_all[r]:
                model.AddHint(lit, solver.BooleanValue(lit))
    if best_arcs is None:
        return None, status_name
    routes = []
    for r in (0, 1):
        nxt = dict(best_arcs[r])
        seq, u = [], nxt[0]
        while u != 0:
            seq.append(stops_all[r][u])
            u = nxt[u]
        routes.append(_fix_order(seq))
    return _assemble(inst, routes[0], routes[1], "mip", relaxed), status_name


def solve_mip(problem: MeetingProblem, time_cap_s: float = 2.0, workers: int = 1) -> MeetingPlan:
    """Exact eq. (5) with CP-SAT (for small instances, about 6 frontiers).

    Per robot: one circuit over {start/end, frontiers, confirmed events,
    meeting copies} (skipped optional nodes take a self-loop), integer arrival
    ticks linked by the chosen arcs, rank variables for the order of the
    confirmed events; one shared meeting choice and time; each frontier to at
    most one robot.  The objective is lexicographic (reward before the
    meeting, reward, meeting time, travel), solved in four phases.  ``workers=1`` with a fixed seed keeps
    the result reproducible when the cap is not hit; a plan found before the
    cap is returned even if not proven optimal.
    """
    t_start = time.perf_counter()
    inst = _prepare(problem)
    t_end = t_start + time_cap_s

    def run(x: _Inst, relaxed: bool) -> Optional[MeetingPlan]:
        plan, status = _mip(x, relaxed, max(t_end - time.perf_counter(), 1e-3), workers)
        if plan is None and status not in ("INFEASIBLE", "MODEL_INVALID"):
            plan = _frontierless(x, "fallback", relaxed)    # cap hit before any solution
        return plan

    plan = _with_gap_relaxation(inst, run)
    if plan is None:
        plan = _unreachable_plan(inst)
    plan.wall_ms = (time.perf_counter() - t_start) * 1e3
    return plan


# --------------------------------------------------------------------------
# dispatcher and validator
# --------------------------------------------------------------------------

def plan_meeting(problem: MeetingProblem, solver: str = "tsptw", time_cap_s: float = 0.05) -> MeetingPlan:
    """Solve eq. (5) with ``solver`` ("tsptw" or "mip"); never raises on an infeasible instance.

    A malformed problem (bad shapes or node indices) raises ValueError; an
    unexpected solver failure is logged and answered with the fallback plan.
    ``wall_ms`` covers the whole call.
    """
    if solver not in ("tsptw", "mip"):
        raise ValueError(f"unknown meeting solver {solver!r} (expected 'tsptw' or 'mip')")
    t_start = time.perf_counter()
    _prepare(problem)
    try:
        plan = solve_tsptw(problem, time_cap_s) if solver == "tsptw" else solve_mip(problem, time_cap_s)
    except Exception:  # a planner failure must not stop the robot: meet without frontiers
        _LOG.exception("meeting solver %s failed; using the fallback plan", solver)
        plan = fallback_plan(problem)
    plan.wall_ms = (time.perf_counter() - t_start) * 1e3
    return plan


def _infer_kinds(inst: _Inst, r: int, route: Sequence[int], meet_node: int,
                 frontiers: Sequence[int]) -> Optional[List[str]]:
    """Roles of the stops of a plan built without ``kinds_*``."""
    events = inst.fixed[r]
    for m in [k for k, v in enumerate(route) if v == meet_node]:
        kinds, e = [], 0
        for k, v in enumerate(route):
            if k == m:
                kinds.append(MEET)
            elif e < len(events) and v == events[e].node:
                kinds.append(FIXED)
                e += 1
            else:
                kinds.append(FRONTIER)
        if e == len(events) and all(v in frontiers for v, kd in zip(route, kinds) if kd == FRONTIER):
            return kinds
    return None


def check_plan(problem: MeetingProblem, plan: MeetingPlan) -> List[str]:
    """Every constraint of eq. (5) that ``plan`` violates (empty list: a valid plan).

    Checks the meeting node and time (gap, deadline), synchronous meeting,
    the confirmed events (all present, in order, in their windows), disjoint
    frontiers, routes ending at an event, arrival times consistent with
    ``travel_s`` (waiting allowed) and the reward.  Times are compared with a
    tolerance of :data:`TIME_TOL_S`.
    """
    inst = _prepare(problem)
    out: List[str] = []
    tol = TIME_TOL_S
    mt = plan.meet_time_s
    if plan.meet_node not in inst.meet_nodes:
        out.append(f"meeting node {plan.meet_node} is not an admissible candidate")
    gap = 0.0 if plan.min_gap_relaxed else inst.gap
    if not (mt >= inst.t0 + gap - tol):
        out.append(f"meeting at {mt:.3f} s is earlier than t0 + gap = {inst.t0 + gap:.3f} s")
    if not (mt <= inst.deadline + tol or plan.deadline_relaxed and mt <= _late_deadline(inst) + tol):
        out.append(f"meeting at {mt:.3f} s is after the deadline {inst.deadline:.3f} s")
    fi, fj = set(plan.frontiers_i), set(plan.frontiers_j)
    if fi & fj:
        out.append(f"frontiers {sorted(fi & fj)} are assigned to both robots")
    for name, fr in (("i", plan.frontiers_i), ("j", plan.frontiers_j)):
        if len(set(fr)) != len(fr):
            out.append(f"robot {name} lists a frontier twice")
        bad = [f for f in fr if f not in inst.reward]
        if bad:
            out.append(f"robot {name}: {bad} are not frontiers")
    exp = sum(inst.reward.get(f, 0.0) for f in fi | fj)
    if abs(exp - plan.reward) > 1e-6 * max(1.0, abs(exp)):
        out.append(f"reward {plan.reward} differs from the frontiers' total {exp}")
    for r, name, route, arr, kinds, fr in (
            (0, "i", plan.route_i, plan.arrival_i, plan.kinds_i, plan.frontiers_i),
            (1, "j", plan.route_j, plan.arrival_j, plan.kinds_j, plan.frontiers_j)):
        if len(arr) != len(route):
            out.append(f"robot {name}: {len(route)} stops but {len(arr)} arrival times")
            continue
        if len(kinds) != len(route):
            kinds = _infer_kinds(inst, r, route, plan.meet_node, fr) or []
            if not kinds:
                out.append(f"robot {name}: cannot match the route to its events and frontiers")
                continue
        if kinds.count(MEET) != 1:
            out.append(f"robot {name}: the route must hold the meeting exactly once")
            continue
        if route[kinds.index(MEET)] != plan.meet_node:
            out.append(f"robot {name}: meets at node {route[kinds.index(MEET)]}, not {plan.meet_node}")
        if kinds and kinds[-1] == FRONTIER:
            out.append(f"robot {name}: the route ends at a frontier, not at an event")
        visited = [v for v, k in zip(route, kinds) if k == FRONTIER]
        if sorted(visited) != sorted(fr):
            out.append(f"robot {name}: frontiers on the route {visited} differ from its list {list(fr)}")
        events = inst.fixed[r]
        n_fixed = kinds.count(FIXED)
        if n_fixed != len(events):
            out.append(f"robot {name}: {n_fixed} confirmed events on the route, {len(events)} expected")
        t, node, e = inst.start_time[r], inst.start[r], 0
        for k, (v, a, kd) in enumerate(zip(route, arr, kinds)):
            dt = inst.d[node, v] if 0 <= v < inst.d.shape[0] else math.inf
            if not math.isfinite(dt):
                out.append(f"robot {name}: stop {k} (node {v}) is unreachable from node {node}")
            elif not (a >= t + dt - tol):
                out.append(f"robot {name}: arrives at node {v} at {a:.3f} s, "
                           f"before {t + dt:.3f} s is possible")
            if kd == FIXED:
                if e < len(events):
                    ev = events[e]
                    if v != ev.node:
                        out.append(f"robot {name}: confirmed event {e} is at node {ev.node}, route has {v}")
                    if not (a <= ev.latest_s + tol):
                        out.append(f"robot {name}: arrives at event {e} ({ev.label}) at {a:.3f} s, "
                                   f"after its latest time {ev.latest_s:.3f} s")
                    t = max(a, ev.earliest_s) + ev.dwell_s
                e += 1
            elif kd == MEET:
                if not (a <= mt + tol):
                    out.append(f"robot {name}: arrives at the meeting at {a:.3f} s, after {mt:.3f} s")
                t = max(a, mt) + inst.meet_dwell
            else:
                t = a
            node = v
    return out


def random_problem(seed: int, n_frontiers: int = 8, n_candidates: int = 6, n_fixed: int = 2,
                   side_m: float = 30.0, speed_mps: float = 0.6, t0_s: float = 1000.0) -> MeetingProblem:
    """A random instance for tests and benchmarks (Euclidean travel times, seeded).

    Node 0 is the current meeting point in the middle of a ``side_m`` square;
    frontiers, candidates and the nodes of the confirmed events are uniform
    points.  Confirmed events alternate between the robots: a confirmed
    meeting (``earliest == latest``) for robot i, a return to the operator
    (a window) for robot j.
    """
    rng = np.random.default_rng(seed)
    n = 1 + n_frontiers + n_candidates + n_fixed
    pts = rng.uniform(0.0, side_m, size=(n, 2))
    pts[0] = side_m / 2
    travel = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2) / speed_mps
    frontiers = tuple(range(1, 1 + n_frontiers))
    cands = tuple(range(1 + n_frontiers, 1 + n_frontiers + n_candidates))
    fixed: Tuple[List[FixedEvent], List[FixedEvent]] = ([], [])
    t_free = [t0_s, t0_s]
    node_free = [0, 0]
    for k in range(n_fixed):
        r = k % 2
        v = 1 + n_frontiers + n_candidates + k
        reach = t_free[r] + travel[node_free[r], v]
        if r == 0:
            t = float(reach + rng.uniform(30.0, 150.0))
            fixed[0].append(FixedEvent(v, t, t, 5.0, "confirmed meeting"))
        else:
            t = float(reach + rng.uniform(40.0, 200.0))
            fixed[1].append(FixedEvent(v, t0_s, t, 10.0, "return to operator"))
        t_free[r], node_free[r] = t + 10.0, v
    return MeetingProblem(
        t0_s=t0_s, travel_s=travel, frontier_nodes=frontiers,
        frontier_reward=tuple(float(x) for x in rng.uniform(1.0, 10.0, n_frontiers)),
        candidate_nodes=cands, fixed_i=tuple(fixed[0]), fixed_j=tuple(fixed[1]),
        deadline_s=float(t0_s + rng.uniform(60.0, 180.0)), min_gap_s=20.0, meet_dwell_s=2.0)
