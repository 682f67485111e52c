"""Relay topology along the task-to-operator path (section III-B1) and the
operator's advance along it (III-B3 (I)).

Pure functions: the path comes from the caller's planner (the shortest
collision-free path from the task location p_k to the operator in the merged
map M_ij) and the communication model Com(.) > c (Def. 1) comes in as a
predicate ``linked(a, b)``.  Points are world (x, y) in metres.

Anchor numbering follows the paper: p^0 = p_k (the task), p^1 .. p^L the
relay positions and p^{L+1} the operator.
"""

import math
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Sequence

import numpy as np

from ..grid import Point

Linked = Callable[[Point, Point], bool]


def densify(path: Sequence[Point], step_m: float) -> List[Point]:
    """The path with points inserted so consecutive points are <= ``step_m`` apart.

    Every original point is kept; each segment of length d gets
    ceil(d / step_m) - 1 evenly spaced interior points.

    Args:
        path: waypoints (x, y) in metres, any length.
        step_m: largest allowed spacing in metres, > 0.
    """
    if not step_m > 0:
        raise ValueError(f"step_m must be > 0, got {step_m!r}")
    pts = [(float(p[0]), float(p[1])) for p in path]
    if len(pts) < 2:
        return pts
    out: List[Point] = [pts[0]]
    for a, b in zip(pts[:-1], pts[1:]):
        pieces = max(1, int(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / step_m - 1e-9)))
        for s in range(1, pieces):
            f = s / pieces
            out.append((a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])))
        out.append(b)
    return out


def greedy_anchors(path: Sequence[Point], linked: Linked,
                   reach_m: Optional[float] = None) -> List[int]:
    """Indices of the anchors along ``path`` chosen greedily (III-B1).

    Starting at index 0 (p_k), the next anchor is the largest index still
    linked to the current anchor, until the last index (the operator).  The
    result includes 0 and ``len(path) - 1``; consecutive anchors are linked
    except where no later point is linked at all: then the very next index is
    taken anyway (so the procedure always ends) and that pair is unlinked.
    Callers densify paths (about 0.3 m spacing) so that this only happens
    with a broken communication model; :func:`unlinked_pairs` finds them.

    Args:
        path: waypoints (x, y) in metres from the task to the operator.
        linked: the communication model, True when Com(a, b) > c (Def. 1).
        reach_m: optional upper bound of the link range in metres: points
            farther than this (Euclidean) from the current anchor are not
            tested, which saves calls of ``linked`` and changes nothing if the
            model never links beyond that distance.

    Returns:
        Increasing indices into ``path``; ``[0]`` for a one-point path and
        ``[]`` for an empty one.
    """
    n = len(path)
    if n == 0:
        return []
    xy = np.asarray(path, dtype=float).reshape(n, 2)
    anchors = [0]
    i = 0
    while i < n - 1:
        later = np.arange(i + 1, n)
        if reach_m is not None:
            d = np.hypot(xy[later, 0] - xy[i, 0], xy[later, 1] - xy[i, 1])
            later = later[d <= reach_m + 1e-9]
        nxt = i + 1  # fallback: step on even when unlinked (see docstring)
        for j in later[::-1]:
            if linked(path[i], path[int(j)]):
                nxt = int(j)
                break
        anchors.append(nxt)
        i = nxt
    return anchors


def unlinked_pairs(path: Sequence[Point], anchor_indices: Sequence[int],
                   linked: Linked) -> List[int]:
    """Positions ``m`` in ``anchor_indices`` whose pair (m, m+1) is not linked."""
    return [m for m in range(len(anchor_indices) - 1)
            if not linked(path[anchor_indices[m]], path[anchor_indices[m + 1]])]


@dataclass
class RelayTopology:
    """The chain p_k, p^1 .. p^L, operator of one assistance task (III-B1).

    Attributes:
        task_location: p_k, metres.
        operator: the operator's position p^{L+1}, metres.
        path: the (densified) path from p_k to the operator, metres.
        anchors: relay positions p^1 .. p^L (task and operator excluded).
        n_relays: L_k, the number of relay robots needed.
        anchor_indices: indices into ``path`` of p^0 .. p^{L+1} (``[0, 0]``
            when the task is at the operator).
        unlinked: positions m in ``anchor_indices`` where p^m and p^{m+1}
            are not linked (empty unless the path was too sparse).
    """

    task_location: Point
    operator: Point
    path: List[Point]
    anchors: List[Point]
    n_relays: int
    anchor_indices: List[int] = field(default_factory=list)
    unlinked: List[int] = field(default_factory=list)

    def anchor(self, index: int) -> Point:
        """Anchor p^index in the paper's numbering (0 = task, L+1 = operator)."""
        if not 0 <= index <= self.n_relays + 1:
            raise IndexError(f"anchor index {index} outside 0..{self.n_relays + 1}")
        return self.path[self.anchor_indices[index]]


def relay_topology(path_from_task_to_operator: Sequence[Point], linked: Linked,
                   step_m: float = 0.3, reach_m: Optional[float] = None) -> RelayTopology:
    """Relay topology of one task: densify the path, then pick anchors greedily (III-B1).

    Args:
        path_from_task_to_operator: waypoints in metres, first p_k, last the operator.
        linked: communication model predicate (Def. 1).
        step_m: densification spacing in metres.
        reach_m: optional link-range bound passed to :func:`greedy_anchors`.
    """
    if len(path_from_task_to_operator) == 0:
        raise ValueError("the path from the task to the operator is empty")
    path = densify(path_from_task_to_operator, step_m)
    idx = greedy_anchors(path, linked, reach_m)
    if len(idx) == 1:  # the task is at the operator: p^0 and p^{L+1} coincide
        idx = [0, 0]
    return RelayTopology(
        task_location=path[0], operator=path[-1], path=path,
        anchors=[path[k] for k in idx[1:-1]], n_relays=max(0, len(idx) - 2),
        anchor_indices=idx, unlinked=unlinked_pairs(path, idx, linked))


def relays_if_operator_at(topology: RelayTopology, anchor_index: int) -> int:
    """Relays needed if the operator stands at anchor p^anchor_index.

    The anchors are pairwise linked along the chain, so with the operator at
    p^m the relays are p^1 .. p^{m-1}: m - 1 of them (0 for m = 0 or 1).
    ``anchor_index`` uses the paper's numbering 0 .. L+1.
    """
    if not 0 <= anchor_index <= topology.n_relays + 1:
        raise IndexError(f"anchor index {anchor_index} outside 0..{topology.n_relays + 1}")
    return max(0, anchor_index - 1)


def operator_advance(topology: RelayTopology, n_available: int) -> Optional[int]:
    """Where the operator should stand so that ``n_available`` relays suffice (III-B3 (I)).

    Returns the anchor index m (paper numbering, 0 .. L+1) farthest from the
    task, i.e. the shortest walk along the topology, with
    ``relays_if_operator_at(topology, m) <= n_available``.  ``L + 1`` means
    the operator stays where it is (L_k <= n_available already).  None only
    if ``n_available < 0``, which a caller should never pass.

    The operator walks back along ``topology.path`` from its end to
    ``topology.path[topology.anchor_indices[m]]``; see :func:`operator_walk`.
    """
    if n_available < 0:
        return None
    return min(topology.n_relays + 1, n_available + 1)


def operator_walk(topology: RelayTopology, anchor_index: int) -> List[Point]:
    """The operator's path (metres) from its position to anchor p^anchor_index along the topology."""
    topology.anchor(anchor_index)  # bounds check
    k = topology.anchor_indices[anchor_index]
    return list(reversed(topology.path[k:]))


def topology_with_operator_at(topology: RelayTopology, anchor_index: int) -> RelayTopology:
    """The topology after the operator moved to anchor p^anchor_index.

    The greedy choice from the task does not depend on the path beyond the
    operator, so the anchors p^1 .. p^{m-1} are kept as they are.
    """
    relays = relays_if_operator_at(topology, anchor_index)  # bounds check
    k = topology.anchor_indices[anchor_index]
    idx = list(topology.anchor_indices[:anchor_index + 1])
    at_task = len(idx) == 1
    if at_task:  # the operator walks to the task itself: one point, linked
        idx = [0, 0]
    return RelayTopology(
        task_location=topology.task_location, operator=topology.path[k],
        path=list(topology.path[:k + 1]), anchors=[topology.path[j] for j in idx[1:-1]],
        n_relays=relays, anchor_indices=idx,
        unlinked=[] if at_task else [m for m in topology.unlinked if m < len(idx) - 1])


__all__ = ["Linked", "densify", "greedy_anchors", "unlinked_pairs", "RelayTopology",
           "relay_topology", "relays_if_operator_at", "operator_advance", "operator_walk",
           "topology_with_operator_at"]
