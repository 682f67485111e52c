"""Map merging, sensor patches, reachable area and coverage (flykites.mapping)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flykites.agents.interface import MapPatch
from flykites.grid import FREE, OCCUPIED, UNKNOWN, Grid
from flykites.mapping import (apply_patch, coverage, known_free_area_m2, merge, merge_into,
                              reachable_mask)

VALUES = np.array([UNKNOWN, FREE, OCCUPIED], dtype=np.int8)


@st.composite
def maps(draw, shape=(6, 7)):
    codes = draw(st.lists(st.integers(0, 2), min_size=shape[0] * shape[1],
                          max_size=shape[0] * shape[1]))
    return VALUES[np.asarray(codes)].reshape(shape)


@settings(max_examples=150, deadline=None)
@given(a=maps(), b=maps(), c=maps())
def test_merge_laws(a, b, c):
    assert np.array_equal(merge(a, b), merge(b, a))
    assert np.array_equal(merge(merge(a, b), c), merge(a, merge(b, c)))
    assert np.array_equal(merge(a, a), a)
    m = merge(a, b)
    assert m.dtype == np.int8
    # known beats unknown
    only_a = (a != UNKNOWN) & (b == UNKNOWN)
    assert np.array_equal(m[only_a], a[only_a])
    assert np.all(m[(a == UNKNOWN) & (b == UNKNOWN)] == UNKNOWN)
    # disagreement: occupied wins
    assert np.all(m[((a == FREE) & (b == OCCUPIED)) | ((a == OCCUPIED) & (b == FREE))] == OCCUPIED)


@settings(max_examples=100, deadline=None)
@given(a=maps(), b=maps())
def test_merge_into_counts_changes(a, b):
    dst = a.copy()
    changed = merge_into(dst, b)
    assert np.array_equal(dst, merge(a, b))
    assert changed == int(np.count_nonzero(dst != a))
    assert merge_into(dst, b) == 0


def test_merge_rejects_shape_mismatch():
    with pytest.raises(ValueError):
        merge(np.zeros((2, 3), np.int8), np.zeros((3, 2), np.int8))


def test_apply_patch_clips_to_the_grid():
    dst = np.full((5, 6), UNKNOWN, dtype=np.int8)
    data = np.array([[FREE, OCCUPIED, UNKNOWN],
                     [FREE, FREE, FREE],
                     [OCCUPIED, FREE, FREE]], dtype=np.int8)
    # hangs over the top-left corner by one row and one column
    changed = apply_patch(dst, MapPatch(-1, -1, data))
    want = np.full((5, 6), UNKNOWN, dtype=np.int8)
    want[0:2, 0:2] = data[1:3, 1:3]
    assert np.array_equal(dst, want)
    assert changed == 4
    # hangs over the bottom-right corner; -1 in the patch carries no information
    changed = apply_patch(dst, MapPatch(4, 4, data))
    assert dst[4, 4] == FREE and dst[4, 5] == OCCUPIED
    assert changed == 2
    # entirely outside: nothing happens
    before = dst.copy()
    assert apply_patch(dst, MapPatch(10, 0, data)) == 0
    assert apply_patch(dst, MapPatch(0, -3, data)) == 0
    assert np.array_equal(dst, before)
    # a known cell never returns to unknown, and re-applying changes nothing
    assert apply_patch(dst, MapPatch(-1, -1, np.full((3, 3), UNKNOWN, np.int8))) == 0
    assert apply_patch(dst, MapPatch(-1, -1, data)) == 0


def _two_rooms(gap_cells):
    """Two 3 x 3 m rooms joined through a wall by a door ``gap_cells`` wide (0.1 m cells)."""
    data = np.full((30, 63), FREE, dtype=np.int8)
    data[0, :] = data[-1, :] = OCCUPIED
    data[:, 0] = data[:, -1] = OCCUPIED
    data[:, 31] = OCCUPIED
    top = 15 - gap_cells // 2
    data[top:top + gap_cells, 31] = FREE
    return Grid(data, 0.1, (0.0, 0.0))


def test_reachable_mask_does_not_pass_a_gap_narrower_than_the_robot():
    narrow = _two_rooms(2)                     # 0.2 m door, robot 0.3 m wide
    mask = reachable_mask(narrow, (1.0, 1.5), radius_m=0.15)
    assert mask[15, 5] and not mask[15, 50]
    assert not mask[narrow.data != FREE].any()
    wide = _two_rooms(6)                       # 0.6 m door
    mask = reachable_mask(wide, (1.0, 1.5), radius_m=0.15)
    assert mask[15, 5] and mask[15, 50]
    # the robot's body reaches the free cells along the walls, not only its centre's
    assert mask[1, 1] and mask[1, 30] and mask[28, 61]
    assert mask.sum() == np.count_nonzero(wide.data == FREE)


def test_reachable_mask_starts_from_the_nearest_traversable_cell():
    grid = _two_rooms(2)
    # a start against the wall of the right room (not traversable itself)
    mask = reachable_mask(grid, (5.95, 2.95), radius_m=0.15)
    assert mask[15, 50] and not mask[15, 5]
    # a robot too big for any room reaches nothing
    assert not reachable_mask(grid, (1.0, 1.5), radius_m=2.0).any()


def test_reachable_mask_excludes_a_pocket_the_body_cannot_enter():
    data = np.full((20, 20), FREE, dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[5:15, 12:19] = OCCUPIED
    data[9, 12:19] = FREE                      # a slot 0.1 m wide cut into the block
    grid = Grid(data, 0.1)
    mask = reachable_mask(grid, (0.5, 0.5), radius_m=0.15)
    assert mask[9, 5] and mask[9, 11]          # up to the slot's mouth
    assert not mask[9, 12:19].any()            # but not into it
    assert mask[2, 17] and mask[17, 17]        # around the block


def test_coverage_and_known_free_area():
    reachable = np.zeros((4, 5), dtype=bool)
    reachable[1:3, 1:4] = True                 # 6 cells
    m = np.full((4, 5), UNKNOWN, dtype=np.int8)
    assert coverage(m, reachable) == 0.0
    m[1, 1:4] = FREE
    m[2, 1] = OCCUPIED                         # known but not free: does not count
    m[0, 0] = FREE                             # free but not reachable: does not count
    assert coverage(m, reachable) == pytest.approx(3 / 6)
    m[2, 1:4] = FREE
    assert coverage(m, reachable) == 1.0
    assert known_free_area_m2(m, 0.1) == pytest.approx(7 * 0.01)
    assert known_free_area_m2(m, 0.1, mask=reachable) == pytest.approx(6 * 0.01)
    with pytest.raises(ValueError):
        coverage(m, np.zeros((4, 5), dtype=bool))
