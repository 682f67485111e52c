"""Operations on occupancy maps: merging, sensor patches, reachable area, coverage.

Maps are int8 arrays, shape (height, width), with ``-1`` unknown, ``0`` free
and ``100`` occupied (see :mod:`flykites.grid`).

Merging is the element-wise maximum.  With the order ``-1 < 0 < 100`` it does
exactly what two robots exchanging maps need: a known cell beats an unknown
one, and where two maps disagree occupied wins (the safe choice for
navigation).  The maximum is a semilattice join, hence commutative,
associative and idempotent: maps received in any order, any number of times,
converge to the same result.
"""

from typing import Optional

import numpy as np
from scipy import ndimage

from .agents.interface import MapPatch
from .grid import FREE, Grid, Point

_EIGHT = np.ones((3, 3), dtype=bool)


def merge(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The merged map of two same-shape maps: ``np.maximum(a, b)`` (see the module docstring)."""
    if a.shape != b.shape:
        raise ValueError(f"maps differ in shape: {a.shape} vs {b.shape}")
    return np.maximum(a, b)


def merge_into(dst: np.ndarray, src: np.ndarray) -> int:
    """Merge ``src`` into ``dst`` in place; returns the number of cells of ``dst`` that changed."""
    if dst.shape != src.shape:
        raise ValueError(f"maps differ in shape: {dst.shape} vs {src.shape}")
    changed = int(np.count_nonzero(src > dst))
    if changed:
        np.maximum(dst, src, out=dst)
    return changed


def apply_patch(dst: np.ndarray, patch: MapPatch) -> int:
    """Merge a sensor patch into map ``dst`` in place; returns the number of changed cells.

    The patch window (``patch.row0``, ``patch.col0``, ``patch.data`` of shape
    (h, w)) is clipped to the map; ``-1`` in the patch carries no information.
    The same law as :func:`merge` is used, so patches commute with each other
    and with map exchanges.
    """
    h, w = patch.data.shape
    r0, c0 = max(patch.row0, 0), max(patch.col0, 0)
    r1, c1 = min(patch.row0 + h, dst.shape[0]), min(patch.col0 + w, dst.shape[1])
    if r0 >= r1 or c0 >= c1:
        return 0
    window = dst[r0:r1, c0:c1]
    src = patch.data[r0 - patch.row0:r1 - patch.row0, c0 - patch.col0:c1 - patch.col0]
    return merge_into(window, src)


def reachable_mask(truth: Grid, start: Point, radius_m: float) -> np.ndarray:
    """The free cells a disc robot of radius ``radius_m`` can reach from ``start``, bool (h, w).

    Definition (the "reachable free area" of the coverage goal):

    1. the robot's centre may stand on a free cell whose distance (cell centre to
       cell centre, :func:`scipy.ndimage.distance_transform_edt`) to the nearest
       non-free cell is greater than the radius; cells outside the map are
       non-free;
    2. the centre moves within the 8-connected component of such cells that
       holds the one nearest ``start`` (world metres);
    3. a free cell is reachable when it lies within the radius of that component,
       i.e. the robot's body can cover it.

    Gaps narrower than the robot are therefore not passed, and free pockets the
    robot cannot enter do not count.  Empty when no cell is traversable.
    """
    free = truth.data == FREE
    # pad with non-free so that the map border acts as a wall
    clearance = ndimage.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1]
    radius_cells = radius_m / truth.resolution
    traversable = clearance > radius_cells
    if not traversable.any():
        return np.zeros(truth.shape, dtype=bool)
    labels, _ = ndimage.label(traversable, structure=_EIGHT)
    r, c = truth.cell_of(start)
    if truth.inside((r, c)) and traversable[r, c]:
        seed = labels[r, c]
    else:
        cells = np.argwhere(traversable)
        nearest = cells[np.argmin((cells[:, 0] - r) ** 2 + (cells[:, 1] - c) ** 2)]
        seed = labels[nearest[0], nearest[1]]
    component = labels == seed
    body = ndimage.distance_transform_edt(~component) <= radius_cells
    return body & free


def coverage(map_data: np.ndarray, reachable: np.ndarray) -> float:
    """Share (0..1) of the reachable cells that ``map_data`` knows to be free."""
    total = int(np.count_nonzero(reachable))
    if total == 0:
        raise ValueError("the reachable mask is empty: coverage is undefined")
    return float(np.count_nonzero(reachable & (map_data == FREE))) / total


def known_free_area_m2(map_data: np.ndarray, resolution: float,
                       mask: Optional[np.ndarray] = None) -> float:
    """Area in square metres of the cells known free (optionally only inside ``mask``)."""
    free = map_data == FREE
    if mask is not None:
        free &= mask
    return float(np.count_nonzero(free)) * resolution * resolution
