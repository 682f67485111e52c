"""Tests of flykites.nav: traversability, the lattice graph, fields, paths."""

import math
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from flykites.nav import NavGraph, path_is_clear, path_length, travel_time, traversable

RES = 0.1
ORIGIN = (0.0, 0.0)
SHARED = Path(__file__).resolve().parents[1].parent / "shared"


def walled(h, w):
    """All free map of (h, w) cells with a one-cell occupied border."""
    m = np.zeros((h, w), dtype=np.int8)
    m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = 100
    return m


def center(cell):
    r, c = cell
    return (ORIGIN[0] + (c + 0.5) * RES, ORIGIN[1] + (r + 0.5) * RES)


def random_map(seed, h, w, p_occ=0.15, p_unknown=0.1):
    rng = np.random.default_rng(seed)
    m = np.zeros((h, w), dtype=np.int8)
    u = rng.random((h, w))
    m[u < p_occ] = 100
    m[(u >= p_occ) & (u < p_occ + p_unknown)] = -1
    return m


# -- traversable ---------------------------------------------------------------------------
@pytest.mark.parametrize("radius", [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.2, 5.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_traversable_matches_distance_transform(radius, seed):
    m = random_map(seed, 37, 41, p_occ=0.05)
    expected = (m == 0) & (ndimage.distance_transform_edt(m != 100) > radius)
    np.testing.assert_array_equal(traversable(m, radius), expected)


def test_unknown_is_not_inflated_but_never_traversable():
    m = np.zeros((10, 10), dtype=np.int8)
    m[:, 5:] = -1
    m[0, 0] = 100
    trav = traversable(m, 1.5)
    assert trav[5, 4]            # free cell right next to unknown space
    assert not trav[:, 5:].any()  # unknown cells
    assert not trav[1, 1] and not trav[0, 1] and trav[2, 2]  # inflated around the obstacle


# -- graph structure -----------------------------------------------------------------------
def test_every_lattice_edge_is_clear_on_the_fine_grid():
    m = random_map(3, 60, 50, p_occ=0.03)
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.1, stride=3)
    coo = nav.graph.tocoo()
    assert coo.nnz > 0
    a, b = nav.node_points[coo.row], nav.node_points[coo.col]
    assert nav.segments_clear(a, b).all()
    np.testing.assert_allclose(coo.data, np.hypot(*(b - a).T))
    assert (nav.graph != nav.graph.T).nnz == 0


def test_node_of_cell_and_node_points_agree():
    nav = NavGraph(walled(20, 23), RES, ORIGIN, radius_m=0.15, stride=3)
    for i, cell in enumerate(nav.node_cells):
        assert nav.node_of_cell(tuple(cell)) == i
        assert nav.trav[cell[0], cell[1]]
        np.testing.assert_allclose(nav.node_points[i], center(cell))
    assert nav.node_of_cell((2, 2)) is None     # not a lattice position
    assert nav.node_of_cell((1, 1)) is None     # lattice position next to the wall


def test_stride_one_is_the_exact_eight_connected_grid():
    m = random_map(5, 25, 30, p_occ=0.12, p_unknown=0.05)
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.0, stride=1, direct_m=0.0)
    g = nx.Graph()
    free = np.argwhere(nav.trav)
    free_set = {tuple(c) for c in free}
    for r, c in free_set:
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            if (r + dr, c + dc) in free_set:
                g.add_edge((r, c), (r + dr, c + dc), weight=RES * math.hypot(dr, dc))
    src = tuple(free[0])
    ref = nx.single_source_dijkstra_path_length(g, src)
    field = nav.field(center(src))
    assert field is not None
    for cell in free_set:
        d = field.distance_to(center(cell))
        if cell in ref:
            assert d == pytest.approx(ref[cell], abs=1e-9)
        elif cell != src:
            assert math.isinf(d)


# -- paths are collision free (property) -------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10 ** 6), h=st.integers(8, 30), w=st.integers(8, 30),
       stride=st.sampled_from([1, 2, 3, 4]), radius=st.sampled_from([0.0, 0.1, 0.15]),
       p_occ=st.floats(0.0, 0.3), p_unknown=st.floats(0.0, 0.3))
def test_paths_never_cross_occupied_or_unknown(seed, h, w, stride, radius, p_occ, p_unknown):
    m = random_map(seed, h, w, p_occ, p_unknown)
    nav = NavGraph(m, RES, ORIGIN, radius_m=radius, stride=stride)
    rng = np.random.default_rng(seed + 1)
    pts = np.column_stack([rng.uniform(0, w * RES, 6), rng.uniform(0, h * RES, 6)])
    pts = [tuple(p) for p in pts]
    matrix = nav.distance_matrix(pts)
    for i, a in enumerate(pts):
        field = nav.field(a)
        for j, b in enumerate(pts):
            path = field.path_to(b) if field is not None else None
            if path is None:
                continue
            assert path[0] == a and path[-1] == b
            snapped = nav.snap(a) is not None
            # clear on the traversable mask implies only known free cells are
            # crossed; a source inside the inflation band leaves it over free cells
            assert path_is_clear(nav.trav, path if snapped else path[1:], RES, ORIGIN)
            assert snapped or path_is_clear(m == 0, path[:2], RES, ORIGIN)
            length = path_length(path)
            assert length == pytest.approx(field.distance_to(b), abs=1e-9)
            assert length >= math.hypot(b[0] - a[0], b[1] - a[1]) - 1e-9
            assert not snapped or matrix[i, j] <= length + 1e-9   # the matrix has no way out of the band
    assert nav.trav[m != 0].sum() == 0


# -- inflation -------------------------------------------------------------------------------
@pytest.mark.parametrize("stride", [1, 3])
@pytest.mark.parametrize("gap,passable", [(1, False), (2, False), (4, True), (6, True)])
def test_corridor_narrower_than_the_robot_is_not_passed(stride, gap, passable):
    # two rooms split by a wall at column 20 with a door of ``gap`` cells; clearance is
    # measured between cell centres, so a 2-cell door is closer than 1.5 cells to a wall
    m = walled(40, 41)
    m[:, 20] = 100
    m[18:18 + gap, 20] = 0
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.15, stride=stride)
    a, b = center((10, 8)), center((30, 32))
    d = nav.distance(a, b)
    path = nav.path(a, b)
    if passable:
        assert math.isfinite(d) and path is not None
        assert path_is_clear(nav.trav, path, RES, ORIGIN)
    else:
        assert math.isinf(d) and path is None


def door_map(open_door: bool = True) -> np.ndarray:
    """Two rooms split by a wall five cells thick (columns 18-22) with a door
    of three cells (rows 17-19): for a robot of one cell's radius only row 18
    is traversable in it, which holds no lattice node at stride 3 (node rows
    1, 4, ..., 16, 19), and no lattice edge (three cells long) spans the wall."""
    m = walled(40, 41)
    m[:, 18:23] = 100
    if open_door:
        m[17:20, 18:23] = 0
    return m


def test_a_door_narrower_than_the_lattice_is_passed_through_a_fine_bridge():
    from flykites.nav import cut_passages
    m = door_map()
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.1, stride=3)
    lattice_nodes = int((nav.node_index >= 0).sum())
    assert nav.n_nodes > lattice_nodes                           # the bridge's inner cells
    inner = nav.node_cells[lattice_nodes:]
    in_wall = (inner[:, 1] >= 18) & (inner[:, 1] <= 22)
    assert in_wall.sum() == 5 and (inner[in_wall, 0] == 18).all()   # through the door's one traversable row
    a, b = center((10, 8)), center((30, 32))
    path = nav.path(a, b)
    assert path is not None and path_is_clear(nav.trav, path, RES, ORIGIN)
    exact = NavGraph(m, RES, ORIGIN, radius_m=0.1, stride=1).distance(a, b)
    assert exact <= nav.distance(a, b) <= 1.25 * exact          # the lattice approaches the door in steps
    # the lattice alone has the two rooms apart; once bridged there is nothing left to bridge
    lattice_only = nav.graph[:lattice_nodes, :lattice_nodes]
    assert len(cut_passages(nav.trav, nav.node_cells[:lattice_nodes], lattice_only, margin_cells=6)) == 1
    assert cut_passages(nav.trav, nav.node_cells, nav.graph, margin_cells=6) == []


def test_bridges_join_every_lattice_node_the_fine_grid_connects():
    """On cluttered random maps (seeded) every two lattice nodes of one
    4-connected traversable component are joined in the bridged graph.  A
    diagonal lattice edge may cross a corner that splits the fine grid, so one
    lattice component can lie in two fine components; a room bridged to such a
    component used to stay cut off (seeds 39, 40, 42, 44 and 45 here; in a
    mission: a room behind a 0.4 m door whose frontiers no robot could reach)."""
    from scipy.sparse.csgraph import connected_components
    for seed in range(100):
        rng = np.random.default_rng(seed)
        m = np.where(rng.random((40, 40)) < 0.25, 100, 0).astype(np.int8)
        nav = NavGraph(m, RES, ORIGIN, radius_m=0.0, stride=3)     # radius 0: traversable = free
        fine, _ = ndimage.label(nav.trav)
        lattice_nodes = int((nav.node_index >= 0).sum())
        _, comp = connected_components(nav.graph, directed=False)
        node_fine = fine[nav.node_cells[:lattice_nodes, 0], nav.node_cells[:lattice_nodes, 1]]
        for f in np.unique(node_fine):
            parts = np.unique(comp[:lattice_nodes][node_fine == f])
            assert parts.size == 1, f"seed {seed}: fine component {f} split into lattice components {parts}"


def test_no_bridge_through_a_closed_wall():
    nav = NavGraph(door_map(open_door=False), RES, ORIGIN, radius_m=0.1, stride=3)
    assert nav.n_nodes == int((nav.node_index >= 0).sum())
    assert math.isinf(nav.distance(center((10, 8)), center((30, 32))))


# -- accuracy of the lattice -------------------------------------------------------------------
def _pairwise(m, n_points, seed):
    exact = NavGraph(m, RES, ORIGIN, radius_m=0.15, stride=1)
    coarse = NavGraph(m, RES, ORIGIN, radius_m=0.15, stride=3)
    rng = np.random.default_rng(seed)
    cells = np.argwhere(exact.trav)
    pts = np.asarray([center(tuple(c)) for c in cells[rng.choice(len(cells), n_points,
                                                                  replace=False)]])
    euclid = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    return exact.distance_matrix(pts), coarse.distance_matrix(pts), euclid


def test_stride_three_distances_within_15_percent_on_an_open_map():
    m = walled(80, 90)
    d1, d3, euclid = _pairwise(m, 30, seed=7)
    assert np.isfinite(d1).all() and np.isfinite(d3).all()
    off = euclid > 0
    assert (d3[off] >= euclid[off] - 1e-9).all()
    assert (np.abs(d3[off] - d1[off]) <= 0.15 * d1[off]).all()


def test_stride_three_distances_around_obstacles():
    m = walled(80, 90)
    m[20:60, 40:44] = 100  # blocks to go around
    m[50:54, 10:30] = 100
    d1, d3, euclid = _pairwise(m, 30, seed=3)
    both = np.isfinite(d1) & np.isfinite(d3) & (euclid > 0)
    assert both.sum() >= 0.9 * np.isfinite(d1[euclid > 0]).sum()
    assert (d3[both] >= euclid[both] - 1e-9).all()
    # the lattice hugs corners less tightly: a bounded detour of about two lattice steps
    assert (np.abs(d3[both] - d1[both]) <= 0.15 * d1[both] + 0.6).all()
    long = both & (d1 > 5.0)
    assert long.sum() > 50
    assert (np.abs(d3[long] - d1[long]) <= 0.15 * d1[long]).all()


# -- unreachable, cache, matrix, snap ---------------------------------------------------------
def test_unreachable_gives_inf_and_none():
    m = walled(30, 40)
    m[:, 20] = 100
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.15, stride=3)
    a, b = center((15, 8)), center((15, 30))
    field = nav.field(a)
    assert field is not None
    assert math.isinf(field.distance_to(b))
    assert field.path_to(b) is None
    assert nav.path(a, b) is None
    assert math.isinf(nav.distance_matrix([a, b])[0, 1])
    assert nav.field(center((0, 0))) is None  # on the wall


def test_limit_bounds_the_search():
    nav = NavGraph(walled(20, 120), RES, ORIGIN, radius_m=0.15, stride=3)
    a, near, far = center((10, 5)), center((10, 40)), center((10, 110))
    bounded = nav.field(a, limit_m=5.0)
    assert math.isfinite(bounded.distance_to(near))
    assert math.isinf(bounded.distance_to(far))
    full = nav.field(a)
    assert full.distance_to(far) == pytest.approx(10.5, abs=0.35)
    # a cached wider search answers a narrower request with the same bound
    again = nav.field(a, limit_m=5.0)
    assert math.isinf(again.distance_to(far))


def test_distance_matrix_limit_cuts_longer_paths_even_from_a_wider_cache():
    """``limit_m`` makes every pair farther apart on the graph than the limit
    inf, also when the rows come from fields cached by a search without limit."""
    nav = NavGraph(walled(20, 120), RES, ORIGIN, radius_m=0.15, stride=3)
    a, near, far = center((10, 5)), center((10, 40)), center((10, 110))
    full = nav.distance_matrix([a, near, far])               # caches rows with no limit
    assert math.isfinite(full[0, 2]) and full[0, 2] > 5.0
    bounded = nav.distance_matrix([a, near, far], limit_m=5.0)
    assert bounded[0, 1] == pytest.approx(full[0, 1]) and bounded[0, 1] < 5.0
    assert math.isinf(bounded[0, 2]) and math.isinf(bounded[2, 0])
    assert math.isinf(bounded[1, 2])                           # 7 m apart
    fresh = NavGraph(walled(20, 120), RES, ORIGIN, radius_m=0.15, stride=3)
    np.testing.assert_array_equal(fresh.distance_matrix([a, near, far], limit_m=5.0), bounded)


def test_cache_returns_identical_fields():
    nav = NavGraph(walled(40, 40), RES, ORIGIN, radius_m=0.15, stride=3)
    a, b = center((10, 10)), center((30, 25))
    f1 = nav.field(a)
    f2 = nav.field(a)
    assert f1.distances is f2.distances
    assert f1.distance_to(b) == f2.distance_to(b)
    assert f1.path_to(b) == f2.path_to(b)
    # a source in the same lattice cell shares the arrays but not the first leg
    f3 = nav.field((a[0] + 0.01, a[1]))
    assert f3.distances is f1.distances
    # evictions beyond cache_size
    small = NavGraph(walled(40, 40), RES, ORIGIN, radius_m=0.15, stride=3, cache_size=2)
    first = small.field(a).distances
    small.field(center((20, 20)))
    small.field(center((30, 30)))
    assert small.field(a).distances is not first
    np.testing.assert_array_equal(small.field(a).distances, first)


def test_distance_matrix_is_symmetric_and_matches_fields():
    m = walled(50, 60)
    m[10:40, 30] = 100
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.15, stride=3)
    pts = [center(c) for c in [(5, 5), (45, 55), (25, 25), (25, 35), (5, 50), (25, 25)]]
    d = nav.distance_matrix(pts)
    assert d.shape == (6, 6)
    np.testing.assert_array_equal(d, d.T)
    np.testing.assert_array_equal(np.diag(d), 0.0)
    assert d[2, 5] == 0.0
    fresh = NavGraph(m, RES, ORIGIN, radius_m=0.15, stride=3)
    for i, a in enumerate(pts):
        f = fresh.field(a)
        np.testing.assert_allclose(f.distances_to(np.asarray(pts))[np.arange(6) != i],
                                   d[i][np.arange(6) != i], rtol=1e-12)
    # the detour around the wall is longer than the straight line
    assert d[2, 3] > 2.0


def test_snap_none_in_closed_pocket_and_off_map():
    m = walled(40, 40)
    m[18:23, 18:23] = 100   # a closed box ...
    m[19:22, 19:22] = 0     # ... with a free 3x3 pocket inside
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.0, stride=5)
    pocket = center((20, 20))
    assert nav.is_traversable(pocket)
    assert nav.node_of_cell((20, 20)) is None  # stride 5: nodes at 2, 7, ..., 17, 22
    assert nav.snap(pocket) is None
    assert nav.field(pocket) is None
    assert nav.snap(center((10, 10))) is not None
    assert nav.snap((-1.0, 2.0)) is None
    assert nav.snap(center((10, 10)), max_m=0.05) is None or \
        nav.node_of_cell((10, 10)) is not None


def test_path_is_clear_notices_a_new_obstacle():
    m = walled(30, 60)
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.15, stride=3)
    a, b = center((15, 5)), center((15, 55))
    path = nav.path(a, b)
    assert path is not None and path_is_clear(nav.trav, path, RES, ORIGIN)
    seen = m.copy()
    seen[1:22, 30] = 100   # a wall across the way, just observed
    assert not path_is_clear(traversable(seen, 1.5), path, RES, ORIGIN)
    replanned = NavGraph(seen, RES, ORIGIN, radius_m=0.15, stride=3).path(a, b)
    assert replanned is not None
    assert path_is_clear(traversable(seen, 1.5), replanned, RES, ORIGIN)
    assert path_length(replanned) > path_length(path)


def test_small_helpers():
    assert path_length([]) == 0.0
    assert path_length([(0.0, 0.0), (3.0, 4.0), (3.0, 5.0)]) == pytest.approx(6.0)
    assert travel_time(6.0, 0.6) == pytest.approx(10.0)
    assert math.isinf(travel_time(math.inf, 0.6))
    with pytest.raises(ValueError):
        travel_time(1.0, 0.0)
    trav = np.ones((5, 5), dtype=bool)
    assert path_is_clear(trav, [], RES, ORIGIN)
    assert not path_is_clear(trav, [(0.05, 0.05), (0.9, 0.05)], RES, ORIGIN)  # leaves the map


def test_cave_map_paths_are_clear():
    path = SHARED / "maps" / "cave_fingers.png"
    if not path.exists():
        pytest.skip(f"{path} not present (shared maps are needed for this test)")
    from PIL import Image
    grey = np.asarray(Image.open(path).convert("L"))
    m = np.where(np.flipud(grey >= 250), 0, 100).astype(np.int8)
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.15, stride=3)
    rng = np.random.default_rng(0)
    pts = nav.node_points[rng.choice(nav.n_nodes, 6, replace=False)]
    field = nav.field(tuple(pts[0]))
    d = field.distances_to(pts)
    assert np.isfinite(d).all()  # the cave is one connected region
    for p in pts[1:]:
        route = field.path_to(tuple(p))
        assert path_is_clear(nav.trav, route, RES, ORIGIN)
        assert path_length(route) >= math.hypot(*(p - pts[0])) - 1e-9


def test_a_robot_inside_the_inflation_band_drives_out_but_never_through_a_wall():
    """A goal beside unknown space that turns out to be a wall within the
    robot's radius: the robot's own cell is free but not traversable, so it
    snaps to no node; the field still starts there (a straight way out over
    known free cells), and nothing behind a wall is reached that way."""
    data = np.zeros((40, 60), dtype=np.int8)
    data[:3, :] = 100                          # the wall seen once the robot arrived
    data[20, :] = 100                          # a thin wall: a second room above y = 2.1 m
    nav = NavGraph(data, 0.1, (0.0, 0.0), radius_m=0.2)
    inside = (3.05, 0.35)                      # 0.1 m off the wall: free, inside the band
    assert not nav.is_traversable(inside)
    assert nav.snap(inside) is None
    field = nav.field(inside)
    assert field is not None
    assert math.isfinite(field.distance_to((3.0, 1.5)))
    path = field.path_to((3.0, 1.5))
    assert path[0] == inside and path_is_clear(nav.trav, path[1:], 0.1, (0.0, 0.0))
    assert not math.isfinite(field.distance_to((3.0, 3.0)))        # the room behind the thin wall
    assert nav.field((3.05, 0.15)) is None                         # on the wall itself
    blocked = data.copy()
    blocked[4, :] = 100                        # walled in: free cells, but no free way to a node
    assert NavGraph(blocked, 0.1, (0.0, 0.0), radius_m=0.2).field((3.05, 0.35)) is None


def test_distances_from_match_one_field_per_source():
    data = np.zeros((60, 80), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[10:50, 38:42] = 100                      # a wall to walk around
    nav = NavGraph(data, 0.1, (0.0, 0.0), radius_m=0.15, stride=3)
    sources = [(1.0, 1.0), (6.5, 3.0), (2.0, 5.0)]
    targets = [(7.0, 5.0), (1.2, 1.1), (3.0, 3.0), (9.9, 9.9)]   # the last is off the map
    got = nav.distances_from(sources, targets)
    assert got.shape == (3, 4)
    for i, s in enumerate(sources):
        want = nav.field(s).distances_to(np.array(targets))
        np.testing.assert_allclose(got[i], want)
    assert np.isinf(got[:, 3]).all() and got[0, 0] > 6.0 + 0.9   # around the wall, not through it
    assert nav.distances_from([(9.9, 9.9)], targets) is None


def test_a_graph_pool_shares_one_graph_between_identical_maps_only():
    import gc

    from flykites.nav import GraphPool
    pool = GraphPool()
    a = random_map(3, 60, 80)
    same = a.copy()
    other = a.copy()
    other[30, 40] = 100 if other[30, 40] != 100 else 0
    g1 = pool.get(a, 0.1, (0.0, 0.0), 0.15, cache_mb=1.0)
    assert pool.get(same, 0.1, (0.0, 0.0), 0.15, cache_mb=1.0) is g1
    assert pool.get(other, 0.1, (0.0, 0.0), 0.15, cache_mb=1.0) is not g1
    assert pool.get(a, 0.1, (0.0, 0.0), 0.2, cache_mb=1.0) is not g1       # other parameters
    assert (pool.built, pool.shared) == (3, 1)
    # the shared graph answers as one built on its own
    fresh = NavGraph(a, 0.1, (0.0, 0.0), 0.15, cache_mb=1.0)
    pts = [tuple(p) for p in fresh.node_points[:: max(1, fresh.n_nodes // 6)]]
    assert np.array_equal(g1.distance_matrix(pts), fresh.distance_matrix(pts))
    # a graph no agent holds any more is freed
    del g1
    gc.collect()
    pool.get(a, 0.1, (0.0, 0.0), 0.15, cache_mb=1.0)
    assert pool.built == 4
