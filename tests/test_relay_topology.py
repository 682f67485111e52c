"""Relay topology (III-B1) and the operator's advance (III-B3 (I))."""

import math

import pytest

from flykites.relay.topology import (densify, greedy_anchors, operator_advance, operator_walk,
                                     relay_topology, relays_if_operator_at,
                                     topology_with_operator_at)

RANGE_M = 5.0
# Inside of an L-shaped corridor: blocks line of sight around the corner.
BLOCK = (0.0, 9.5, 0.5, 20.0)  # x0, x1, y0, y1


def _blocked(a, b, box=BLOCK, samples=200):
    x0, x1, y0, y1 = box
    for s in range(samples + 1):
        f = s / samples
        x, y = a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
        if x0 < x < x1 and y0 < y < y1:
            return True
    return False


def range_only(a, b):
    return math.hypot(b[0] - a[0], b[1] - a[1]) <= RANGE_M + 1e-9


def range_and_los(a, b):
    return range_only(a, b) and not _blocked(a, b)


def test_densify_spacing_and_keeps_points():
    path = [(0.0, 0.0), (3.0, 0.0), (3.0, 4.0), (3.0, 4.0), (-1.0, 1.0)]
    dense = densify(path, 0.3)
    gaps = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(dense[:-1], dense[1:])]
    assert max(gaps) <= 0.3 + 1e-9
    for p in path:
        assert p in dense
    assert dense[0] == path[0] and dense[-1] == path[-1]
    assert densify([(1.0, 2.0)], 0.3) == [(1.0, 2.0)]
    with pytest.raises(ValueError):
        densify(path, 0.0)


@pytest.mark.parametrize("path", [
    [(0.0, 0.0), (20.0, 0.0)],                      # straight line
    [(0.0, 0.0), (10.0, 0.0), (10.0, 12.0)],        # corner around the block
])
def test_anchors_are_linked_along_the_chain_and_greedy(path):
    dense = densify(path, 0.3)
    idx = greedy_anchors(dense, range_and_los)
    assert idx[0] == 0 and idx[-1] == len(dense) - 1
    assert idx == sorted(set(idx))
    for a, b in zip(idx[:-1], idx[1:]):
        assert range_and_los(dense[a], dense[b])
        # greedy: nothing beyond the next anchor is linked to the current one
        assert not any(range_and_los(dense[a], dense[j]) for j in range(b + 1, len(dense)))
    # a range bound gives the same anchors with fewer model calls
    assert greedy_anchors(dense, range_and_los, reach_m=RANGE_M) == idx


def test_corner_needs_an_anchor_at_the_corner():
    path = [(0.0, 0.0), (6.0, 0.0), (6.0, 6.0)]
    box = (0.0, 5.5, 0.5, 20.0)

    def walled(a, b):
        return range_only(a, b) and not _blocked(a, b, box)

    topo = relay_topology(path, walled)
    # line of sight is blocked across the corner, so some anchor sits near it
    assert any(abs(x - 6.0) < 1.0 and abs(y) < 1.0 for x, y in topo.anchors)
    # without the wall the same path needs fewer relays (the link cuts the corner)
    open_topo = relay_topology(path, range_only)
    assert open_topo.n_relays == 2
    assert topo.n_relays == 3


def test_straight_20m_at_5m_range_needs_3_relays():
    topo = relay_topology([(0.0, 0.0), (20.0, 0.0)], range_only, step_m=0.25)
    assert topo.n_relays == 3
    assert len(topo.anchors) == 3
    for (x, y), want in zip(topo.anchors, (5.0, 10.0, 15.0)):
        assert x == pytest.approx(want) and y == pytest.approx(0.0)
    assert topo.task_location == (0.0, 0.0) and topo.operator == (20.0, 0.0)
    assert topo.anchor(0) == topo.task_location and topo.anchor(4) == topo.operator
    assert topo.unlinked == []


def test_short_path_needs_no_relay_and_single_point_path():
    topo = relay_topology([(0.0, 0.0), (4.0, 0.0)], range_only)
    assert topo.n_relays == 0 and topo.anchors == [] and topo.anchor_indices[0] == 0
    one = relay_topology([(2.0, 2.0)], range_only)
    assert one.n_relays == 0 and one.anchor_indices == [0, 0]
    assert one.anchor(0) == one.anchor(1) == (2.0, 2.0)
    assert operator_advance(one, 0) == 1
    with pytest.raises(ValueError):
        relay_topology([], range_only)


def test_unlinked_steps_are_taken_and_recorded():
    path = [(0.0, 0.0), (10.0, 0.0), (20.0, 0.0)]
    assert greedy_anchors(path, range_only) == [0, 1, 2]
    topo = relay_topology(path, range_only, step_m=100.0)  # no densification
    assert topo.n_relays == 1 and topo.unlinked == [0, 1]


def test_operator_advance_reduces_relays_to_available():
    topo = relay_topology([(0.0, 0.0), (40.0, 0.0)], range_only, step_m=0.25)
    assert topo.n_relays == 7
    for available in range(0, 10):
        m = operator_advance(topo, available)
        assert m is not None
        assert relays_if_operator_at(topo, m) <= available
        if m < topo.n_relays + 1:
            # the shortest walk: one anchor farther would need too many relays
            assert relays_if_operator_at(topo, m + 1) > available
        moved = topology_with_operator_at(topo, m)
        assert moved.n_relays == relays_if_operator_at(topo, m)
        assert moved.operator == topo.anchor(m)
        # recomputing from scratch at the new operator position agrees
        again = relay_topology(moved.path, range_only, step_m=0.25)
        assert again.anchors == moved.anchors
        walk = operator_walk(topo, m)
        assert walk[0] == topo.operator and walk[-1] == topo.anchor(m)
    assert operator_advance(topo, 100) == topo.n_relays + 1  # no move needed
    at_task = topology_with_operator_at(topo, 0)
    assert at_task.n_relays == 0 and at_task.operator == topo.task_location
    assert operator_advance(topo, -1) is None
    with pytest.raises(IndexError):
        relays_if_operator_at(topo, topo.n_relays + 2)


def test_moved_operator_keeps_only_the_unlinked_pairs_of_the_shorter_chain():
    """After the operator moves to p^m, ``unlinked`` names only pairs of the
    chain p^0 .. p^m (positions < m), never one beyond the new operator."""
    path = [(0.0, 0.0), (10.0, 0.0), (20.0, 0.0), (30.0, 0.0)]
    topo = relay_topology(path, range_only, step_m=100.0)    # no densification: every step unlinked
    assert topo.unlinked == [0, 1, 2] and topo.n_relays == 2
    for m in (1, 2):
        moved = topology_with_operator_at(topo, m)
        assert moved.unlinked == list(range(m))
        assert all(k < len(moved.anchor_indices) - 1 for k in moved.unlinked)
    linked_at_end = relay_topology([(0.0, 0.0), (10.0, 0.0), (14.0, 0.0)], range_only, step_m=100.0)
    assert linked_at_end.unlinked == [0]
    assert topology_with_operator_at(linked_at_end, 1).unlinked == [0]


def test_operator_moved_to_the_task_leaves_no_unlinked_pair():
    """With the operator at p_k itself, p^0 and p^1 are one point: linked."""
    topo = relay_topology([(0.0, 0.0), (10.0, 0.0), (20.0, 0.0)], range_only, step_m=100.0)
    assert topo.unlinked == [0, 1]
    at_task = topology_with_operator_at(topo, 0)
    assert at_task.anchor_indices == [0, 0]
    assert at_task.unlinked == relay_topology(at_task.path, range_only, step_m=100.0).unlinked == []
