"""The range sensor (flykites.sensing)."""

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from flykites.agents.interface import MapPatch
from flykites.grid import FREE, OCCUPIED, UNKNOWN, Grid
from flykites.mapping import apply_patch
from flykites.sensing import RangeSensor, ray_trie, visible_from

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
CAVE = SHARED / "maps" / "cave_fingers.png"


def _full(grid: Grid, patch: MapPatch) -> np.ndarray:
    """The patch written into an otherwise unknown map of the grid's shape."""
    out = np.full(grid.shape, UNKNOWN, dtype=np.int8)
    apply_patch(out, patch)
    return out


def _disc(grid: Grid, cell, radius_cells: int) -> np.ndarray:
    rows, cols = np.indices(grid.shape)
    return (rows - cell[0]) ** 2 + (cols - cell[1]) ** 2 <= radius_cells ** 2


def _reference(grid: Grid, cell, radius_cells: int) -> np.ndarray:
    """Visible cells by walking each cell's own ray in the trie, one cell at a time."""
    offsets, parent, _, canonical = ray_trie(radius_cells)
    blocked = grid.data != FREE
    h, w = grid.shape

    def is_blocked(node):
        r, c = cell[0] + offsets[node][0], cell[1] + offsets[node][1]
        return not (0 <= r < h and 0 <= c < w) or blocked[r, c]

    seen = np.zeros(grid.shape, dtype=bool)
    for (i, j), node in np.ndenumerate(canonical):
        if node >= len(offsets):
            continue
        r, c = cell[0] + i - radius_cells, cell[1] + j - radius_cells
        if not (0 <= r < h and 0 <= c < w):
            continue
        p, clear = parent[node], True
        while p >= 0:
            if is_blocked(p):
                clear = False
                break
            p = parent[p]
        seen[r, c] = clear
    return seen


def _random_caves(seed: int, shape=(60, 70)) -> Grid:
    rng = np.random.default_rng(seed)
    rock = rng.random(shape) < 0.45
    for _ in range(3):                        # smooth the noise into blobs and passages
        rock = ndimage.uniform_filter(rock.astype(float), size=3) > 0.5
    return Grid(np.where(rock, OCCUPIED, FREE).astype(np.int8), 0.1, (0.0, 0.0))


def test_open_room_is_seen_without_holes():
    grid = Grid(np.zeros((300, 300), dtype=np.int8), 0.1, (0.0, 0.0))
    sensor = RangeSensor(grid, range_m=10.0)
    patch = sensor.scan((15.05, 14.95))
    seen = _full(grid, patch)
    disc = _disc(grid, (149, 150), 100)
    assert np.all(seen[disc] == FREE)
    assert np.all(seen[~disc] == UNKNOWN)
    assert (patch.row0, patch.col0, patch.data.shape) == (49, 50, (201, 201))


def test_wall_near_face_is_seen_and_nothing_behind_it():
    data = np.zeros((200, 200), dtype=np.int8)
    data[130:133, 20:180] = OCCUPIED            # a wall 3 m north of the sensor, 0.3 m thick
    grid = Grid(data, 0.1, (0.0, 0.0))
    seen = _full(grid, RangeSensor(grid, 10.0).scan((10.05, 10.05)))
    face = np.zeros_like(seen, dtype=bool)
    face[130, 20:180] = True
    face &= _disc(grid, (100, 100), 100)
    assert np.all(seen[face] == OCCUPIED)
    # behind the wall: cells whose straight line from the sensor crosses it well inside its span
    rows, cols = np.indices(seen.shape)
    behind = rows >= 131
    crossing = 100 + (cols - 100) * (131 - 100) / np.maximum(rows - 100, 1)
    shadow = behind & (crossing > 22) & (crossing < 177)
    assert shadow.sum() > 2000
    assert np.all(seen[shadow] != FREE)
    assert np.all(seen[shadow & (rows >= 133)] == UNKNOWN)
    # while around the wall's ends the sensor does see past it
    assert np.any(seen[133:137, :20] == FREE) and np.any(seen[133:137, 180:] == FREE)
    assert np.all(seen[100:130, 60:140] == FREE)


def test_a_pillar_casts_a_shadow():
    data = np.zeros((200, 200), dtype=np.int8)
    data[98:103, 128:133] = OCCUPIED            # 0.5 m pillar 3 m east of the sensor
    grid = Grid(data, 0.1)
    seen = _full(grid, RangeSensor(grid, 10.0).scan((10.05, 10.05)))
    assert seen[100, 128] == OCCUPIED
    assert np.all(seen[99:102, 134:195] == UNKNOWN)     # straight behind it
    assert np.all(seen[110, 134:195] == FREE)           # beside the shadow


@pytest.mark.parametrize("seed", range(6))
def test_scan_is_truthful_and_never_sees_behind_walls(seed):
    grid = _random_caves(seed)
    sensor = RangeSensor(grid, range_m=2.5)
    free = np.argwhere(grid.data == FREE)
    rng = np.random.default_rng(seed)
    # 4-connected free regions: a marked free cell must share the sensor's region
    regions, _ = ndimage.label(grid.data == FREE)
    for r, c in free[rng.choice(len(free), 5, replace=False)]:
        seen = _full(grid, sensor.scan(grid.center_of((r, c))))
        assert np.all(grid.data[seen == FREE] == FREE)
        assert np.all(grid.data[seen == OCCUPIED] == OCCUPIED)
        assert np.all(seen[~_disc(grid, (r, c), 25)] == UNKNOWN)
        assert np.all(regions[seen == FREE] == regions[r, c])
        # free cells are exactly those whose own ray holds no obstacle before them
        ref = _reference(grid, (r, c), 25)
        assert np.array_equal(seen == FREE, ref & (grid.data == FREE))
        # obstacles: the first ones on clear rays, plus wall faces next to seen free cells
        touches = ndimage.binary_dilation(seen == FREE, structure=np.ones((3, 3), bool))
        want = (ref | touches) & (grid.data == OCCUPIED) & _disc(grid, (r, c), 25)
        assert np.array_equal(seen == OCCUPIED, want)


def test_rays_stay_close_to_straight_lines():
    offsets, parent, end, canonical = ray_trie(30)
    n = len(offsets)
    assert parent[0] == -1 and end[0] == n
    assert np.all(parent[1:] < np.arange(1, n))
    assert np.all(np.abs(offsets[1:] - offsets[parent[1:]]).sum(axis=1) == 1)  # 4-connected
    worst = 0.0
    for (i, j), node in np.ndenumerate(canonical):
        if node >= n:
            assert (i - 30) ** 2 + (j - 30) ** 2 > 900
            continue
        target = np.array([i - 30, j - 30], dtype=float)
        assert np.array_equal(offsets[node], target)
        length2 = max(float(target @ target), 1e-12)
        p = parent[node]
        while p > 0:
            t = np.clip(offsets[p] @ target / length2, 0.0, 1.0)
            worst = max(worst, float(np.hypot(*(offsets[p] - t * target))))
            p = parent[p]
    assert worst < 1.5


def test_scan_at_the_map_border_is_clipped():
    grid = Grid(np.zeros((50, 80), dtype=np.int8), 0.1, (2.0, 3.0))
    sensor = RangeSensor(grid, 2.0)
    patch = sensor.scan((2.05, 3.05))           # cell (0, 0)
    assert (patch.row0, patch.col0, patch.data.shape) == (0, 0, (21, 21))
    assert patch.data[0, 0] == FREE and patch.data[0, 20] == FREE and patch.data[20, 0] == FREE
    seen = _full(grid, patch)
    assert np.array_equal(seen == FREE, _disc(grid, (0, 0), 20))
    empty = sensor.scan((-5.0, -5.0))
    assert np.all(empty.data == UNKNOWN)


def test_sensor_inside_an_obstacle_sees_only_its_cell():
    data = np.zeros((40, 40), dtype=np.int8)
    data[20, 20] = OCCUPIED
    grid = Grid(data, 0.1)
    seen = _full(grid, RangeSensor(grid, 1.0).scan(grid.center_of((20, 20))))
    assert seen[20, 20] == OCCUPIED
    assert np.count_nonzero(seen != UNKNOWN) == 1


def test_visible_from_respects_walls_and_range():
    data = np.zeros((100, 100), dtype=np.int8)
    data[:, 50] = OCCUPIED
    grid = Grid(data, 0.1)
    points = [(3.0, 5.0), (4.9, 9.0), (6.0, 5.0), (0.05, 0.05), (-1.0, 5.0)]
    got = visible_from(grid, (1.0, 5.0), points, range_m=4.0)
    assert got.tolist() == [True, False, False, False, False]
    got = visible_from(grid, (1.0, 5.0), points, range_m=10.0)
    assert got.tolist() == [True, True, False, True, False]
    assert visible_from(grid, (1.0, 5.0), [], 4.0).shape == (0,)


@pytest.mark.skipif(not CAVE.exists(), reason=f"shared map not found: {CAVE}")
def test_scan_on_the_cave_map():
    from PIL import Image

    grey = np.asarray(Image.open(CAVE).convert("L"))
    grid = Grid(np.where(grey[::-1] >= 250, FREE, OCCUPIED).astype(np.int8), 0.1)
    sensor = RangeSensor(grid, 10.0)
    regions, _ = ndimage.label(grid.data == FREE)
    free = np.argwhere(grid.data == FREE)
    rng = np.random.default_rng(5)
    for r, c in free[rng.choice(len(free), 10, replace=False)]:
        seen = _full(grid, sensor.scan(grid.center_of((r, c))))
        assert seen[r, c] == FREE
        assert np.all(grid.data[seen == FREE] == FREE)
        assert np.all(grid.data[seen == OCCUPIED] == OCCUPIED)
        assert np.all(regions[seen == FREE] == regions[r, c])
        # every seen free cell's 8 neighbours are seen or are free cells (frontiers), never
        # an unseen wall
        grown = ndimage.binary_dilation(seen == FREE, structure=np.ones((3, 3), bool))
        assert not np.any(grown & (grid.data == OCCUPIED) & (seen == UNKNOWN)
                          & _disc(grid, (r, c), 100))


def test_sensor_sees_matches_visible_from():
    rng = np.random.default_rng(9)
    grid = _random_caves(9, shape=(80, 80))
    sensor = RangeSensor(grid, 3.0)
    free = np.argwhere(grid.data == FREE)
    points = grid.centers_of(free[rng.choice(len(free), 200, replace=False)])
    points = np.concatenate([points, [[-0.5, 1.0], [9.0, 9.0]]])      # two outside the map
    for r, c in free[rng.choice(len(free), 5, replace=False)]:
        xy = grid.center_of((r, c))
        got = sensor.sees(xy, points)
        assert np.array_equal(got, visible_from(grid, xy, points, 3.0))
        assert not got[-2:].any()
        assert got.any()
