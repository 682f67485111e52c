"""Tests of flykites.frontier: frontier cells, clusters, goals, gain."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flykites.frontier import Frontier, exclude_near, find_frontiers, frontier_cells
from flykites.nav import NavGraph

RES = 0.1
ORIGIN = (0.0, 0.0)


def nav_of(m, stride=3, radius_m=0.15):
    return NavGraph(m, RES, ORIGIN, radius_m=radius_m, stride=stride)


def room_with_opening():
    """A known 20 x 20 room (walls around) whose right wall has a 10-cell opening
    onto unknown space; the map is 30 x 60 cells."""
    m = np.full((30, 60), -1, dtype=np.int8)
    m[5:26, 5:26] = 100
    m[6:25, 6:25] = 0
    m[10:20, 25] = 0   # the opening, seen as free
    return m


def cell_centers(cells):
    return np.column_stack([ORIGIN[0] + (cells[:, 1] + 0.5) * RES,
                            ORIGIN[1] + (cells[:, 0] + 0.5) * RES])


def check_goals(frontiers, nav, radius_m=1.5):
    for f in frontiers:
        assert 0 <= f.goal_node < nav.n_nodes
        np.testing.assert_allclose(f.goal, nav.node_points[f.goal_node])
        near = np.hypot(*(cell_centers(f.cells) - np.asarray(f.goal)).T)
        assert near.min() <= radius_m + 1e-9


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10 ** 6), h=st.integers(1, 20), w=st.integers(1, 20))
def test_frontier_cells_match_the_definition(seed, h, w):
    rng = np.random.default_rng(seed)
    m = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(h, w))
    got = frontier_cells(m)
    for r in range(h):
        for c in range(w):
            near_unknown = any(0 <= r + dr < h and 0 <= c + dc < w and m[r + dr, c + dc] == -1
                               for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)))
            assert got[r, c] == (m[r, c] == 0 and near_unknown)


def test_room_opening_has_one_frontier_at_the_opening():
    m = room_with_opening()
    nav = nav_of(m)
    frontiers = find_frontiers(m, nav, RES, ORIGIN)
    assert len(frontiers) == 1
    f = frontiers[0]
    assert isinstance(f, Frontier) and f.id == 0
    assert f.size == 10 == len(f.cells)
    assert set(map(tuple, f.cells)) == {(r, 25) for r in range(10, 20)}
    assert f.centroid == pytest.approx((2.55, 1.5))
    check_goals(frontiers, nav)
    assert f.gain > 0


def test_fully_known_closed_map_has_no_frontier():
    m = np.full((30, 40), 100, dtype=np.int8)
    m[1:-1, 1:-1] = 0
    m[10:15, 10:20] = 100
    assert not frontier_cells(m).any()
    assert find_frontiers(m, nav_of(m), RES, ORIGIN) == []


def test_long_frontier_is_split_into_pieces_of_about_cluster_m():
    # a 12 m wide known strip whose top edge borders unknown space
    m = np.full((60, 140), -1, dtype=np.int8)
    m[:30, :] = 0
    m[0, :] = 100
    m[:30, 0] = m[:30, -1] = 100
    nav = nav_of(m)
    frontiers = find_frontiers(m, nav, RES, ORIGIN, cluster_m=3.0)
    total = int(frontier_cells(m).sum())
    assert total == 138
    assert len(frontiers) == 5   # 13.8 m cut into 5 pieces of 2.76 m
    assert sum(f.size for f in frontiers) == total
    for f in frontiers:
        extent = (f.cells.max(axis=0) - f.cells.min(axis=0) + 1) * RES
        assert extent.max() <= 3.0 + 1e-9
        assert extent.max() >= 1.5
    cols = [f.cells[:, 1].min() for f in frontiers]
    assert cols == sorted(cols)                        # ordered by first cell
    assert [f.id for f in frontiers] == list(range(5))
    check_goals(frontiers, nav)
    # a larger cluster length keeps it whole
    assert len(find_frontiers(m, nav, RES, ORIGIN, cluster_m=20.0)) == 1


def test_small_clusters_are_dropped():
    m = np.full((40, 40), 100, dtype=np.int8)
    m[1:-1, 1:-1] = 0
    m[20, 20] = -1          # one unseen cell: 4 frontier cells around it
    m[10, 10:12] = -1       # two unseen cells: 6 frontier cells around them
    nav = nav_of(m)
    sizes = sorted(f.size for f in find_frontiers(m, nav, RES, ORIGIN, min_cells=4))
    assert sizes == [4, 6]
    assert [f.size for f in find_frontiers(m, nav, RES, ORIGIN, min_cells=5)] == [6]
    assert find_frontiers(m, nav, RES, ORIGIN, min_cells=7) == []


def test_goals_are_graph_nodes_in_sight_of_the_frontier():
    # a frontier behind a thin wall: the nodes beyond the wall are near but blind
    m = np.full((40, 60), 100, dtype=np.int8)
    m[1:39, 1:30] = 0        # known left room
    m[1:39, 31:59] = 0       # known right room, separated by the wall at column 30
    m[1:39, 37:59] = -1      # ... most of which is unknown
    nav = nav_of(m)
    frontiers = find_frontiers(m, nav, RES, ORIGIN)
    assert frontiers
    check_goals(frontiers, nav)
    for f in frontiers:
        assert f.goal[0] > 3.1   # on the right of the wall, never in the left room
    # with only the column next to the wall seen, the near nodes are all behind the wall
    m[1:39, 32:59] = -1
    nav = nav_of(m)
    cells = cell_centers(np.argwhere(frontier_cells(m)))
    assert len(cells) == 38
    assert nav.tree.query(cells, distance_upper_bound=1.5)[0].max() < 1.5  # blind neighbours
    assert find_frontiers(m, nav, RES, ORIGIN) == []


def test_pieces_without_a_goal_node_are_dropped():
    # a frontier at the end of a slit too narrow for the robot
    m = np.full((30, 40), 100, dtype=np.int8)
    m[1:29, 1:15] = 0
    m[14:16, 15:38] = 0      # 2-cell slit
    m[14:16, 38] = -1
    nav = nav_of(m)
    assert frontier_cells(m).sum() == 2
    assert find_frontiers(m, nav, RES, ORIGIN, min_cells=1) == []


def test_gain_is_larger_toward_large_unknown_areas():
    m = np.full((80, 120), 100, dtype=np.int8)   # known rock, except:
    m[31:50, 41:60] = 0           # a known room
    m[38:43, 40] = 0              # left door onto a small closet
    m[37:44, 31:40] = 0           # closet, known except ...
    m[38:43, 34:38] = -1          # ... a small unseen patch
    m[38:43, 60] = 0              # right door onto ...
    m[:, 61:] = -1                # ... a large unknown space
    nav = nav_of(m, stride=1, radius_m=0.0)
    frontiers = find_frontiers(m, nav, RES, ORIGIN, min_cells=1, gain_radius_m=1.0)
    right = [f for f in frontiers if f.centroid[0] > 6.0]
    left = [f for f in frontiers if f.centroid[0] < 4.0]
    assert right and left
    assert max(f.gain for f in left) <= 20            # the closet patch
    assert min(f.gain for f in right) > 3 * max(f.gain for f in left)


def test_exclude_near_drops_frontiers_close_to_given_points():
    m = np.full((60, 140), -1, dtype=np.int8)
    m[:30, :] = 0
    m[0, :] = 100
    m[:30, 0] = m[:30, -1] = 100
    nav = nav_of(m)
    frontiers = find_frontiers(m, nav, RES, ORIGIN)
    assert len(frontiers) >= 3
    claimed = [frontiers[1].goal]
    left = exclude_near(frontiers, claimed, radius_m=1.0)
    assert frontiers[1] not in left and len(left) == len(frontiers) - 1
    assert exclude_near(frontiers, [], 1.0) == frontiers
    assert exclude_near(frontiers, [f.goal for f in frontiers], 0.01) == []


def test_find_frontiers_is_deterministic():
    rng = np.random.default_rng(4)
    m = np.zeros((80, 80), dtype=np.int8)
    m[rng.random((80, 80)) < 0.25] = -1
    m[rng.random((80, 80)) < 0.05] = 100
    nav = nav_of(m, radius_m=0.05)
    a = find_frontiers(m, nav, RES, ORIGIN, min_cells=2)
    b = find_frontiers(m, nav_of(m, radius_m=0.05), RES, ORIGIN, min_cells=2)
    assert len(a) == len(b) > 0
    for x, y in zip(a, b):
        assert (x.id, x.goal, x.size, x.gain, x.centroid) == (y.id, y.goal, y.size, y.gain,
                                                               y.centroid)
        np.testing.assert_array_equal(x.cells, y.cells)
    firsts = [tuple(f.cells[0]) for f in a]
    assert firsts == sorted(firsts)
    check_goals(a, nav)


def test_goal_prefers_the_largest_lattice_component():
    # A pocket above a wall with a 2-cell gap: the pocket's lattice node is
    # nearest the frontier but cut off; a main-room node sees the frontier
    # through the gap and is the goal, so the piece gets explored.
    m = np.full((80, 80), -1, dtype=np.int8)
    m[0, :] = m[:41, 0] = m[:41, 79] = 100
    m[1:40, 1:79] = 0                  # main room
    m[40, 1:79] = 100
    m[40, 39:41] = 0                   # the gap, narrower than the robot
    m[41:45, 36] = m[41:45, 43] = 100
    m[41:45, 37:43] = 0                # pocket; unknown above row 44
    nav = nav_of(m)
    pocket = nav.node_of_cell((43, 40))
    assert pocket is not None and nav.component_size[pocket] == 1
    main = nav.node_of_cell((37, 40))
    assert nav.component_size[main] == nav.component_size.max() > 100
    frontiers = find_frontiers(m, nav, RES, ORIGIN)
    assert len(frontiers) == 1
    assert frontiers[0].goal_node == main
    assert nav.field((2.0, 2.0)).distance_to(frontiers[0].goal) < 10.0
