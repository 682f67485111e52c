"""Behaviour checks of the fast paths: each one must give exactly what the plain
computation gives (no timing here; timings are measured by hand, see BENCHMARKS.md)."""

import math

import numpy as np
import pytest
from scipy import ndimage

from flykites.agents.base import MapKnowledge
from flykites.agents.interface import MapPatch, MissionSetup
from flykites.config import Config
from flykites.frontier import _label_cells, frontier_cells
from flykites.nav import (_DIRS, NavGraph, _segment_samples, _segments_clear,
                          _segments_clear_traced, traversable)

RES = 0.1
ORIGIN = (0.0, 0.0)


def random_map(seed, h, w, p_occ=0.05, p_unknown=0.1):
    rng = np.random.default_rng(seed)
    m = np.zeros((h, w), dtype=np.int8)
    u = rng.random((h, w))
    m[u < p_occ] = 100
    m[(u >= p_occ) & (u < p_occ + p_unknown)] = -1
    return m


# -- segments ------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_segment_table_gives_the_traced_cells(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((70, 90)) > 0.08
    m = 4000
    r0, c0 = rng.integers(0, 70, m), rng.integers(0, 90, m)
    r1 = np.clip(r0 + rng.integers(-32, 33, m), 0, 69)
    c1 = np.clip(c0 + rng.integers(-32, 33, m), 0, 89)
    fast = _segments_clear(mask, r0, c0, r1, c1)
    slow = _segments_clear_traced(mask, r0, c0, r1, c1)
    np.testing.assert_array_equal(fast, slow)
    assert fast.any() and not fast.all()
    # one-by-one (the table is chosen per call, by the longest segment)
    for i in range(0, m, 97):
        assert _segments_clear(mask, r0[i:i + 1], c0[i:i + 1], r1[i:i + 1], c1[i:i + 1])[0] == slow[i]


def test_segments_leaving_the_mask_or_too_long_are_traced():
    mask = np.ones((20, 20), dtype=bool)
    # an end outside: never clear; a long segment: traced, still clear
    assert not _segments_clear(mask, [5], [5], [5], [25])[0]
    assert not _segments_clear(mask, [-1], [3], [4], [3])[0]
    big = np.ones((5, 200), dtype=bool)
    assert _segments_clear(big, [2], [0], [2], [150])[0]
    big[2, 120] = False
    assert not _segments_clear(big, [2], [0], [2], [150])[0]


def test_traced_samples_are_the_rounded_points():
    starts, rows, cols = _segment_samples(np.array([0]), np.array([0]), np.array([3]), np.array([7]))
    # round half up of k * 3/7 for k = 0..7
    assert list(cols) == list(range(8))
    assert list(rows) == [math.floor(k * 3 / 7 + 0.5) for k in range(8)]


# -- the lattice graph against a plain construction ------------------------------------------
def reference_edges(trav, stride):
    """Edges {(cell_a, cell_b): metres} of the lattice graph, built cell by cell."""
    h, w = trav.shape
    off = stride // 2
    nodes = [(r, c) for r in range(off, h, stride) for c in range(off, w, stride) if trav[r, c]]
    node_set = set(nodes)
    edges = {}
    for r, c in nodes:
        for di, dj in _DIRS:
            r1, c1 = r + stride * di, c + stride * dj
            if (r1, c1) not in node_set:
                continue
            if all(trav[r + k * di, c + k * dj] for k in range(stride + 1)):
                edges[((r, c), (r1, c1))] = stride * RES * math.hypot(di, dj)
    return nodes, edges


@pytest.mark.parametrize("stride", [1, 2, 3, 4])
@pytest.mark.parametrize("seed", [0, 1])
def test_graph_equals_the_plain_construction(stride, seed):
    m = random_map(seed, 41, 37)
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.12, stride=stride)
    nodes, edges = reference_edges(nav.trav, stride)
    n = len(nodes)          # the lattice's nodes come first, a bridge's inner cells after them
    assert [tuple(c) for c in nav.node_cells[:n].tolist()] == nodes
    coo = nav.graph.tocoo()
    got = {(tuple(nav.node_cells[a]), tuple(nav.node_cells[b])): d
           for a, b, d in zip(coo.row, coo.col, coo.data) if a < n and b < n}
    assert got.keys() == edges.keys()
    for key, d in edges.items():
        assert got[key] == pytest.approx(d, abs=1e-12)
    # bridge edges (cut_passages): one fine step between traversable cells, of its length
    for a, b, d in zip(coo.row, coo.col, coo.data):
        if a >= n or b >= n:
            step = np.abs(nav.node_cells[a] - nav.node_cells[b])
            assert step.max() == 1 and nav.trav[tuple(nav.node_cells[a])] and nav.trav[tuple(nav.node_cells[b])]
            assert d == pytest.approx(RES * math.hypot(*step), abs=1e-12)
    # row v lists v's lattice neighbours in direction order (the order dijkstra visits them)
    for v in range(0, n, 7):
        row = [u for u in nav.graph.indices[nav.graph.indptr[v]:nav.graph.indptr[v + 1]] if u < n]
        dirs = []
        for u in row:
            d = (nav.node_cells[u] - nav.node_cells[v]) // stride
            dirs.append(_DIRS.index((int(d[0]), int(d[1]))))
        assert dirs == sorted(dirs)


def test_graph_of_an_empty_or_unknown_map():
    nav = NavGraph(np.full((12, 15), -1, dtype=np.int8), RES, ORIGIN, radius_m=0.1, stride=3)
    assert nav.n_nodes == 0 and nav.graph.shape == (0, 0)
    assert nav.field((0.5, 0.5)) is None


# -- snapping: memo and single-point path ------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_single_and_memoised_snaps_equal_the_vectorised_ones(seed):
    m = random_map(seed, 60, 70, p_occ=0.04)
    rng = np.random.default_rng(seed)
    pts = rng.uniform([-0.5, -0.5], [7.5, 6.5], size=(150, 2))   # some off the map
    vec = NavGraph(m, RES, ORIGIN, radius_m=0.12, stride=3)
    nodes, legs = vec._snap_many(pts, 1.5)
    assert (nodes >= 0).any() and (nodes < 0).any()
    one = NavGraph(m, RES, ORIGIN, radius_m=0.12, stride=3)
    for i, p in enumerate(pts):
        n1, l1 = one.snap_many(p)
        assert n1[0] == nodes[i] and (l1[0] == legs[i] or (math.isinf(l1[0]) and math.isinf(legs[i])))
    # a second, partly memoised batch gives the same answers in the same order
    extra = rng.uniform(0, 6, (10, 2))
    again_nodes, again_legs = one.snap_many(np.concatenate([pts[::-1], extra]))
    np.testing.assert_array_equal(again_nodes[:150], nodes[::-1])
    np.testing.assert_array_equal(again_legs[:150], legs[::-1])
    np.testing.assert_array_equal(again_nodes[150:], vec._snap_many(extra, 1.5)[0])


def test_cache_is_bounded_by_memory_and_stays_exact():
    m = np.zeros((90, 90), dtype=np.int8)
    m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = 100
    big = NavGraph(m, RES, ORIGIN, radius_m=0.12, stride=3)
    tiny = NavGraph(m, RES, ORIGIN, radius_m=0.12, stride=3, cache_mb=24 * big.n_nodes / 2 ** 20)
    assert big.cache_size == 32 and tiny.cache_size == 2
    pts = [(1.0 + 0.6 * i, 2.0 + 0.3 * i) for i in range(8)]
    for p in pts:
        tiny.field(p)
    assert len(tiny._cache) == 2
    for p in pts:
        np.testing.assert_array_equal(tiny.field(p).distances_to(np.array(pts)),
                                      big.field(p).distances_to(np.array(pts)))


# -- frontier labelling ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_frontier_labels_partition_like_ndimage(seed):
    m = random_map(seed, 80, 95, p_occ=0.1, p_unknown=0.35)
    fc = frontier_cells(m)
    flat = np.flatnonzero(fc)
    labels, n = _label_cells(fc, flat)
    ref, n_ref = ndimage.label(fc, structure=np.ones((3, 3), dtype=bool))
    ref_lab = ref.reshape(-1)[flat]
    assert n == n_ref and n > 5
    # same partition, numbered by first cell in row-major order (as ndimage does)
    np.testing.assert_array_equal(labels, ref_lab)


# -- shared map snapshots --------------------------------------------------------------------------
def knowledge():
    setup = MissionSetup(grid_shape=(30, 40), resolution=RES, origin=ORIGIN, robots=("robot_1",),
                         start=(1.0, 1.0))
    return MapKnowledge(setup, Config())


def test_snapshot_is_shared_until_the_map_changes():
    k = knowledge()
    a = k.snapshot()
    assert a is k.snapshot() and not a.flags.writeable
    with pytest.raises(ValueError):
        a[0, 0] = 0
    k.apply(MapPatch(2, 3, np.zeros((4, 5), dtype=np.int8)))
    b = k.snapshot()
    assert b is not a and (b[2:6, 3:8] == 0).all() and (a == -1).all()
    k.apply(MapPatch(2, 3, np.zeros((4, 5), dtype=np.int8)))      # no change: same snapshot
    assert k.snapshot() is b


def test_merging_a_snapshot_twice_changes_nothing_the_second_time():
    sender, receiver = knowledge(), knowledge()
    sender.apply(MapPatch(0, 0, np.zeros((5, 5), dtype=np.int8)))
    snap = sender.snapshot()
    assert receiver.merge(snap) == 25 and receiver.version == 1
    assert receiver.merge(snap) == 0 and receiver.version == 1
    # a writable map is always merged (it may have been changed since)
    other = np.full((30, 40), -1, dtype=np.int8)
    other[10, 10] = 100
    assert receiver.merge(other) == 1
    other[11, 11] = 0
    assert receiver.merge(other) == 1 and receiver.version == 3
    assert receiver.data[10, 10] == 100 and receiver.data[11, 11] == 0


def test_traversable_unchanged_by_the_graph():
    m = random_map(5, 50, 50)
    nav = NavGraph(m, RES, ORIGIN, radius_m=0.25, stride=3)
    np.testing.assert_array_equal(nav.trav, traversable(m, 2.5))


def test_a_large_fleet_shares_a_fleet_wide_field_cache_budget():
    """Each agent's cache of distance fields gets its share of
    ``nav_cache_fleet_mb`` (at most NavGraph's 8 MiB); paths are the same."""
    m = np.zeros((300, 300), dtype=np.int8)
    nodes = NavGraph(m, RES, ORIGIN, 0.15, 3).n_nodes
    per_field = 12 * nodes
    sizes = {}
    for n in (8, 100):
        setup = MissionSetup(grid_shape=m.shape, resolution=RES, origin=ORIGIN,
                             robots=tuple(f"robot_{i}" for i in range(1, n + 1)), start=(1.0, 1.0))
        k = MapKnowledge(setup, Config(nav_cache_fleet_mb=64.0), data=m.copy())
        nav = k.nav(0.0)
        sizes[n] = nav.cache_size
        assert nav.distance((1.0, 1.0), (25.0, 20.0)) == NavGraph(m, RES, ORIGIN, 0.15, 3).distance((1.0, 1.0), (25.0, 20.0))
    assert sizes[8] == min(32, int(8.0 * 2 ** 20) // per_field)
    assert sizes[100] == max(1, int(0.64 * 2 ** 20) // per_field) < sizes[8]
