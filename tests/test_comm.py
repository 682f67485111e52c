"""Link models and the discrete segment they are built on (flykites.comm)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flykites.comm import (LineOfSightModel, PathLossModel, PathLossParams, UnlimitedModel,
                           count_walls, count_walls_many, fit_path_loss, line_of_sight,
                           line_of_sight_many, path_loss_rssi, segment_cells)
from flykites.grid import FREE, OCCUPIED, Grid

cells = st.tuples(st.integers(-3, 22), st.integers(-3, 22))


@st.composite
def occupancy(draw, size=20):
    seed = draw(st.integers(0, 2 ** 31 - 1))
    density = draw(st.floats(0.0, 0.5))
    return np.random.default_rng(seed).random((size, size)) < density


@settings(max_examples=300, deadline=None)
@given(occ=occupancy(), a=cells, b=cells)
def test_line_of_sight_and_walls_are_symmetric(occ, a, b):
    assert line_of_sight(occ, a, b) == line_of_sight(occ, b, a)
    assert count_walls(occ, a, b) == count_walls(occ, b, a)


@settings(max_examples=200, deadline=None)
@given(a=cells, b=cells)
def test_segment_is_a_4_connected_walk_between_the_ends(a, b):
    walk = segment_cells(a, b)
    assert tuple(walk[0]) == a and tuple(walk[-1]) == b
    steps = np.abs(np.diff(walk, axis=0)).sum(axis=1)
    assert np.all(steps == 1)
    assert np.array_equal(segment_cells(b, a), walk[::-1])


@settings(max_examples=200, deadline=None)
@given(a=st.tuples(st.integers(0, 19), st.integers(0, 19)),
       b=st.tuples(st.integers(0, 19), st.integers(0, 19)), seed=st.integers(0, 1000))
def test_line_of_sight_is_blocked_exactly_by_the_segment_cells(a, b, seed):
    walk = {tuple(c) for c in segment_cells(a, b)}
    rng = np.random.default_rng(seed)
    on = sorted(walk)[rng.integers(len(walk))]
    occ = np.zeros((20, 20), dtype=bool)
    occ[on] = True
    assert not line_of_sight(occ, a, b)
    off = [(r, c) for r in range(20) for c in range(20) if (r, c) not in walk]
    occ = np.zeros((20, 20), dtype=bool)
    for k in rng.choice(len(off), size=min(30, len(off)), replace=False):
        occ[off[k]] = True
    assert line_of_sight(occ, a, b)


def test_wall_blocks_line_of_sight_and_counts_once():
    occ = np.zeros((20, 30), dtype=bool)
    occ[:, 10:12] = True                       # one wall, two cells thick
    assert line_of_sight(occ, (5, 2), (15, 9))
    assert not line_of_sight(occ, (5, 2), (7, 20))
    assert count_walls(occ, (5, 2), (7, 20)) == 1
    occ[:, 20] = True
    assert count_walls(occ, (5, 2), (7, 25)) == 2
    assert count_walls(occ, (5, 2), (5, 8)) == 0


def test_a_diagonal_wall_does_not_leak():
    occ = np.zeros((20, 20), dtype=bool)
    for i in range(20):
        occ[i, 19 - i] = True                  # touching only at corners
    for a, b in [((0, 0), (19, 19)), ((2, 5), (17, 14)), ((0, 10), (12, 19))]:
        assert not line_of_sight(occ, a, b)


def test_outside_the_grid_is_occupied():
    occ = np.zeros((10, 10), dtype=bool)
    assert line_of_sight(occ, (0, 0), (9, 9))
    assert not line_of_sight(occ, (0, 0), (10, 3))
    assert not line_of_sight(occ, (-1, 4), (5, 5))
    assert count_walls(occ, (-2, 4), (5, 5)) == 1


def test_many_matches_single():
    rng = np.random.default_rng(3)
    occ = rng.random((40, 40)) < 0.15
    a = rng.integers(-2, 42, (200, 2))
    b = rng.integers(-2, 42, (200, 2))
    los = line_of_sight_many(occ, a, b)
    walls = count_walls_many(occ, a, b)
    assert los.dtype == bool and los.shape == (200,)
    assert 0 < los.sum() < 200
    for i in range(200):
        assert los[i] == line_of_sight(occ, tuple(a[i]), tuple(b[i]))
        assert walls[i] == count_walls(occ, tuple(a[i]), tuple(b[i]))
    assert line_of_sight_many(occ, np.zeros((0, 2), int), np.zeros((0, 2), int)).shape == (0,)


def _room_with_wall():
    """A 10 x 6 m room (0.1 m cells) split at x = 5 m by a wall with no door."""
    data = np.zeros((60, 100), dtype=np.int8)
    data[:, 49:51] = OCCUPIED
    return Grid(data, 0.1, (0.0, 0.0))


def test_los_model_never_links_across_a_wall_or_beyond_range():
    truth = _room_with_wall()
    model = LineOfSightModel(truth, range_m=5.0)
    rng = np.random.default_rng(7)
    xs = np.concatenate([rng.uniform(0.05, 4.85, 12), rng.uniform(5.15, 9.95, 12)])
    positions = {f"robot_{i}": (float(x), float(y)) for i, (x, y) in
                 enumerate(zip(xs, rng.uniform(0.05, 5.95, 24)))}
    pairs = model.linked_pairs(positions)
    assert pairs, "some robots on the same side must be linked"
    for u, v in pairs:
        assert u < v
        (xu, yu), (xv, yv) = positions[u], positions[v]
        assert np.hypot(xu - xv, yu - yv) <= 5.0
        assert (xu < 5.0) == (xv < 5.0)
    # in the open, range alone decides
    free_pairs = LineOfSightModel(Grid(np.zeros((60, 100), np.int8), 0.1)).linked_pairs(positions)
    for u in positions:
        for v in positions:
            if u < v:
                d = np.hypot(positions[u][0] - positions[v][0], positions[u][1] - positions[v][1])
                assert ((u, v) in free_pairs) == (d <= 5.0)


def test_los_model_quality_threshold_and_boundary():
    model = LineOfSightModel(_room_with_wall(), range_m=5.0)
    assert model.threshold == 0.0
    assert model.linked((0.55, 1.05), (0.55, 6.0 - 0.95))        # 4.0 m, same side
    assert model.quality((0.55, 1.05), (0.55, 5.05)) == pytest.approx(1 - 4.0 / 5.0)
    assert model.linked((0.05, 0.55), (4.05, 3.55))               # exactly 5.0 m
    assert not model.linked((0.05, 0.55), (4.06, 3.56))           # just beyond
    assert not model.linked((4.0, 3.0), (6.0, 3.0))              # wall
    assert model.quality((4.0, 3.0), (6.0, 3.0)) == 0.0
    assert not model.linked((4.0, 3.0), (-1.0, 3.0))             # outside the map
    assert model.linked((2.0, 2.0), (2.0, 2.0))


def test_los_model_agrees_with_line_of_sight_on_a_random_map():
    rng = np.random.default_rng(11)
    data = np.where(rng.random((80, 90)) < 0.05, OCCUPIED, FREE).astype(np.int8)
    truth = Grid(data, 0.1, (1.0, -2.0))
    model = LineOfSightModel(truth, range_m=3.0)
    a = np.stack([rng.uniform(1.0, 10.0, 400), rng.uniform(-2.0, 6.0, 400)], axis=1)
    b = a + rng.uniform(-2.5, 2.5, (400, 2))
    got = model.linked_many(a, b)
    for i in range(400):
        ca, cb = truth.cell_of(tuple(a[i])), truth.cell_of(tuple(b[i]))
        want = (np.hypot(*(a[i] - b[i])) <= 3.0
                and line_of_sight(truth.data != FREE, ca, cb))
        assert got[i] == want
    assert 0 < got.sum() < 400


def test_unlimited_model_links_everyone():
    positions = {"operator": (0.0, 0.0), "robot_1": (100.0, 3.0), "robot_2": (-50.0, 9.0)}
    assert UnlimitedModel().linked_pairs(positions) == {
        ("operator", "robot_1"), ("operator", "robot_2"), ("robot_1", "robot_2")}


def test_path_loss_model_counts_walls():
    truth = _room_with_wall()
    model = PathLossModel(truth, p0_dbm=-40.0, exponent=2.0, wall_db=10.0, threshold_dbm=-65.0)
    # 2 m, no wall: -40 - 20 log10(2)
    assert model.quality((1.05, 3.05), (3.05, 3.05)) == pytest.approx(-40 - 20 * np.log10(2.0))
    # 2 m through the wall: 10 dB less
    assert model.quality((4.05, 3.05), (6.05, 3.05)) == pytest.approx(-40 - 20 * np.log10(2.0) - 10)
    # inside d0 the loss is that of d0
    assert model.quality((1.05, 3.05), (1.35, 3.05)) == pytest.approx(-40.0)
    assert model.linked((4.05, 3.05), (6.05, 3.05))
    assert not model.linked((0.05, 3.05), (9.95, 3.05))         # 9.9 m + wall: about -70 dBm
    assert model.quality((4.05, 3.05), (6.05, 3.05)) == model.quality((6.05, 3.05), (4.05, 3.05))


def test_fit_path_loss_recovers_parameters():
    rng = np.random.default_rng(2024)
    n = 400
    d = rng.uniform(0.5, 30.0, n)
    walls = rng.integers(0, 4, n)
    true = dict(p0_dbm=-38.0, exponent=2.7, wall_db=6.5)
    rssi = path_loss_rssi(d, walls, **true) + rng.normal(0.0, 2.0, n)
    fit = fit_path_loss(d, walls, rssi)
    assert fit.p0_dbm == pytest.approx(true["p0_dbm"], abs=0.8)
    assert fit.exponent == pytest.approx(true["exponent"], abs=0.1)
    assert fit.wall_db == pytest.approx(true["wall_db"], abs=0.4)
    assert fit.residual_db == pytest.approx(2.0, abs=0.3)
    model = PathLossModel.from_params(_room_with_wall(), fit, threshold_dbm=-80.0)
    assert model.threshold == -80.0 and model.exponent == fit.exponent
    noiseless = fit_path_loss(d, walls, path_loss_rssi(d, walls, **true))
    assert noiseless.exponent == pytest.approx(2.7, abs=1e-9)
    assert noiseless.residual_db < 1e-9


def test_fit_path_loss_rejects_bad_samples():
    with pytest.raises(ValueError):
        fit_path_loss([1.0, 2.0], [0, 0], [-40.0, -46.0])
    with pytest.raises(ValueError):
        fit_path_loss([1.0, 2.0, 3.0], [0, 0], [-40.0, -46.0, -50.0])
    with pytest.raises(ValueError):
        fit_path_loss([1.0, -2.0, 3.0], [0, 0, 0], [-40.0, -46.0, -50.0])
    assert isinstance(fit_path_loss([1.0, 2.0, 4.0], [0, 0, 0], [-40.0, -46.0, -52.0]),
                      PathLossParams)


def test_long_segments_follow_the_same_rule():
    # beyond the precomputed table (50 cells per axis) the segment is traced instead
    rng = np.random.default_rng(5)
    occ = np.zeros((160, 160), dtype=bool)
    for _ in range(40):
        a, b = tuple(rng.integers(0, 160, 2)), tuple(rng.integers(0, 160, 2))
        walk = segment_cells(a, b)
        inner = [tuple(c) for c in walk[1:-1]]
        if not inner:
            continue
        occ[:] = False
        occ[inner[rng.integers(len(inner))]] = True
        assert not line_of_sight(occ, a, b) and not line_of_sight(occ, b, a)
        occ[:] = True
        occ[tuple(walk.T)] = False
        assert line_of_sight(occ, a, b) and line_of_sight(occ, b, a)
        assert count_walls(occ, a, b) == 0
