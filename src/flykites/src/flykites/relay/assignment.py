"""Assignment of relay roles (section III-B2): which robot goes to which anchor.

The messenger solves it centrally: it knows every robot's last planned
meeting (time t_i, place p_i(t_i)) from the ring.  The objective, eq. 7, is
the time when the last anchor is manned, a linear bottleneck assignment
problem (LBAP).
"""

import itertools
from typing import Callable, Collection, List, Sequence, Tuple

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from ..grid import Point


class InfeasibleAssignment(ValueError):
    """No assignment gives every anchor a distinct robot that can reach it."""


def assignment_costs(ready_times: Sequence[float], ready_points: Sequence[Point],
                     anchors: Sequence[Point],
                     travel_time: Callable[[Point, Point], float]) -> np.ndarray:
    """Arrival times of eq. 7: cost[i, a] = t_i + T_Nav(p_i(t_i), p^a), seconds.

    Args:
        ready_times: t_i, when robot i leaves its last meeting, shape (n_robots,).
        ready_points: p_i(t_i), where it leaves from, metres.
        anchors: p^1 .. p^L in metres.
        travel_time: T_Nav in seconds; ``inf`` when unreachable.

    Returns:
        float array, shape (n_robots, n_anchors).
    """
    if len(ready_times) != len(ready_points):
        raise ValueError("ready_times and ready_points differ in length")
    cost = np.empty((len(ready_times), len(anchors)), dtype=float)
    for i, (t, p) in enumerate(zip(ready_times, ready_points)):
        for a, q in enumerate(anchors):
            cost[i, a] = float(t) + float(travel_time(p, q))
    return cost


def _complete_matching(allowed: np.ndarray) -> np.ndarray:
    """Robot per anchor of a maximum matching on the boolean (robots, anchors) mask; -1 if unmatched."""
    return maximum_bipartite_matching(csr_matrix(allowed.astype(np.int8)), perm_type="row")


def bottleneck_assignment(cost: np.ndarray) -> Tuple[np.ndarray, float]:
    """Exact linear bottleneck assignment, eq. 7.

    Every anchor (column) gets a distinct robot (row) so that the largest
    chosen cost is minimal.  Method: binary search over the sorted distinct
    finite costs, testing each threshold by a maximum bipartite matching of
    the entries at or below it.  Among the bottleneck-optimal assignments the
    one with the smallest *sum* of costs is returned (a min-sum assignment on
    the costs with every entry above the bottleneck made prohibitive): it
    brings the other relays in early too and makes the choice unique up to
    exact ties, which eq. 7 alone does not.

    Args:
        cost: float array, shape (n_robots, n_anchors), n_robots >= n_anchors;
            ``cost[i, a]`` is robot i's arrival time at anchor a in seconds;
            ``inf`` means robot i cannot reach anchor a.

    Returns:
        (robot index per anchor, int array of shape (n_anchors,); the
        bottleneck value in seconds).  With no anchors: (empty, -inf).

    Raises:
        InfeasibleAssignment (a ValueError): no complete assignment with
            finite costs exists (including n_robots < n_anchors).
        ValueError: the array is not 2-D or holds NaN or -inf.
    """
    c = np.asarray(cost, dtype=float)
    if c.ndim != 2:
        raise ValueError(f"cost must be 2-D (n_robots, n_anchors), got shape {c.shape}")
    if np.isnan(c).any() or np.isneginf(c).any():
        raise ValueError("cost holds NaN or -inf")
    n_robots, n_anchors = c.shape
    if n_anchors == 0:
        return np.zeros(0, dtype=int), float("-inf")
    if n_robots < n_anchors:
        raise InfeasibleAssignment(f"{n_robots} robots for {n_anchors} anchors")
    finite = np.isfinite(c)
    values = np.unique(c[finite])
    if values.size == 0 or (_complete_matching(finite) < 0).any():
        raise InfeasibleAssignment("no robot set can reach every anchor")
    # Smallest threshold index whose sub-matrix still has a complete matching.
    lo, hi = 0, values.size - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if (_complete_matching(finite & (c <= values[mid])) >= 0).all():
            hi = mid
        else:
            lo = mid + 1
    bottleneck = float(values[lo])
    allowed = finite & (c <= bottleneck)
    # Secondary objective: min-sum among bottleneck-optimal assignments.
    ok = c[allowed]
    span = float(ok.max() - ok.min())
    penalty = bottleneck + n_anchors * span + 1.0  # beats any all-allowed sum
    work = np.where(allowed, c, penalty)
    rows, cols = linear_sum_assignment(work)
    robot_of = np.full(n_anchors, -1, dtype=int)
    robot_of[cols] = rows
    if not allowed[robot_of, np.arange(n_anchors)].all():  # cannot happen: a matching exists
        robot_of = _complete_matching(allowed).astype(int)
    return robot_of, bottleneck


def brute_force_bottleneck(cost: np.ndarray) -> float:
    """Optimal eq. 7 value by trying every injective robot choice (tests only; tiny inputs).

    Returns inf when no finite assignment exists, -inf with no anchors.
    """
    c = np.asarray(cost, dtype=float)
    n_robots, n_anchors = c.shape
    if n_anchors == 0:
        return float("-inf")
    best = float("inf")
    for perm in itertools.permutations(range(n_robots), n_anchors):
        best = min(best, float(max(c[r, a] for a, r in enumerate(perm))))
    return best


def relay_robots_after(messenger: str, ring: Sequence[str], count: int,
                       exclude: Collection[str] = ()) -> List[str]:
    """The ``count`` robots that follow ``messenger`` on the ring (III-B2).

    They finish their last meetings earliest.  The walk starts at the
    messenger's successor, wraps around, skips names in ``exclude`` (e.g. the
    task robot i_k or robots busy with another task) and never returns the
    messenger itself; add it yourself if it should relay too.

    Raises:
        ValueError: the messenger is not on the ring, or fewer than ``count``
            eligible robots exist (reduce the relays first with
            :func:`flykites.relay.topology.operator_advance`).
    """
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    ring = list(ring)
    if messenger not in ring:
        raise ValueError(f"messenger {messenger!r} is not on the ring {ring}")
    start = ring.index(messenger)
    skip = set(exclude) | {messenger}
    chosen = [ring[(start + s) % len(ring)] for s in range(1, len(ring))]
    chosen = [r for r in chosen if r not in skip]
    if len(chosen) < count:
        raise ValueError(f"{count} relays wanted but only {len(chosen)} eligible robots on the ring")
    return chosen[:count]


__all__ = ["InfeasibleAssignment", "assignment_costs", "bottleneck_assignment",
           "brute_force_bottleneck", "relay_robots_after"]
