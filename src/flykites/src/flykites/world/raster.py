"""Array helpers shared by the world readers: bitmaps to occupancy, resampling,
clearance, reachability and the grid graph used for shortest paths.

All masks are boolean arrays of shape (height, width) indexed ``[row, col]``
with row 0 at the bottom of the world (as :class:`flykites.grid.Grid`).
"""

from typing import Optional, Tuple

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix

from ..grid import FREE, OCCUPIED, Grid

FREE_GREY_MIN = 250  # MAPS.md / Stage convention: a pixel is free iff grey >= 250


def occupied_from_grey(grey: np.ndarray, free_min: int = FREE_GREY_MIN) -> np.ndarray:
    """Occupied mask of an 8-bit grey image (any row order): True where grey < free_min."""
    return np.asarray(grey) < free_min


def image_to_world_rows(mask: np.ndarray) -> np.ndarray:
    """Flip an image-ordered mask (row 0 at the top) to world order (row 0 at the bottom)."""
    return np.ascontiguousarray(mask[::-1])


def resample_occupied(occupied: np.ndarray, pixel_x_m: float, pixel_y_m: float,
                      resolution_m: float, shape: Optional[Tuple[int, int]] = None) -> np.ndarray:
    """Resample an occupied mask to square cells of ``resolution_m``, conservatively.

    Args:
        occupied: bool, shape (h, w), world row order; a pixel covers
            ``pixel_x_m`` x ``pixel_y_m`` metres.
        resolution_m: output cell size in metres.
        shape: output (rows, cols); by default the extent divided by the resolution, rounded.

    Returns:
        bool array: a cell is occupied iff any source pixel overlapping it is
        occupied (so coarsening never opens a wall, and refining is nearest-pixel).
        Cells past the source extent are occupied.
    """
    occ = np.asarray(occupied, dtype=bool)
    h, w = occ.shape
    if shape is None:
        shape = (max(1, int(round(h * pixel_y_m / resolution_m))),
                 max(1, int(round(w * pixel_x_m / resolution_m))))
    rows, cols = shape
    if (rows, cols) == (h, w) and abs(pixel_x_m - resolution_m) < 1e-9 * resolution_m \
            and abs(pixel_y_m - resolution_m) < 1e-9 * resolution_m:
        return occ.copy()
    r0, r1 = _pixel_ranges(rows, resolution_m / pixel_y_m, h)
    c0, c1 = _pixel_ranges(cols, resolution_m / pixel_x_m, w)
    # Integral image: number of occupied pixels in any axis-aligned block in O(1).
    integral = np.zeros((h + 1, w + 1), dtype=np.int64)
    integral[1:, 1:] = np.cumsum(np.cumsum(occ, axis=0), axis=1)
    count = (integral[np.ix_(r1, c1)] - integral[np.ix_(r0, c1)]
             - integral[np.ix_(r1, c0)] + integral[np.ix_(r0, c0)])
    out = count > 0
    # Cells that overlap no source pixel lie outside the bitmap: obstacle.
    out[(r1 <= r0)[:, None] | (c1 <= c0)[None, :]] = True
    return out


def _pixel_ranges(n_out: int, ratio: float, n_in: int) -> Tuple[np.ndarray, np.ndarray]:
    """Half-open source pixel ranges [lo, hi) overlapped by each of n_out cells of ``ratio`` pixels."""
    eps = 1e-6
    idx = np.arange(n_out, dtype=float)
    lo = np.clip(np.floor(idx * ratio + eps), 0, n_in).astype(np.int64)
    hi = np.clip(np.ceil((idx + 1) * ratio - eps), 0, n_in).astype(np.int64)
    return lo, hi


def grid_from_occupied(occupied: np.ndarray, resolution_m: float,
                       origin: Tuple[float, float]) -> Grid:
    """A truth :class:`Grid` (values FREE/OCCUPIED only) from an occupied mask."""
    data = np.where(occupied, OCCUPIED, FREE).astype(np.int8)
    return Grid(data, float(resolution_m), (float(origin[0]), float(origin[1])))


def obstacle_distance_cells(free: np.ndarray) -> np.ndarray:
    """Distance (cells) from each cell centre to the nearest non-free cell centre.

    Outside the array counts as obstacle.  Non-free cells get 0.
    """
    padded = np.pad(np.asarray(free, dtype=bool), 1, constant_values=False)
    return ndimage.distance_transform_edt(padded)[1:-1, 1:-1]


def clearance_m(free: np.ndarray, resolution_m: float) -> np.ndarray:
    """Distance (m) from each cell centre to the nearest edge of an obstacle cell.

    This is the obstacle-centre distance minus half a cell; it is <= 0 on obstacles.
    """
    return obstacle_distance_cells(free) * resolution_m - 0.5 * resolution_m


def traversable(free: np.ndarray, resolution_m: float, radius_m: float) -> np.ndarray:
    """Centres a disc robot of ``radius_m`` may occupy: the free space eroded by a
    disc of that radius (a cell is kept iff every cell within radius is free)."""
    return obstacle_distance_cells(free) > radius_m / resolution_m


def dilate_disc(mask: np.ndarray, radius_cells: float) -> np.ndarray:
    """Binary dilation of ``mask`` by a disc of ``radius_cells`` (cells within that distance)."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return mask.copy()
    return ndimage.distance_transform_edt(~mask) <= radius_cells


EIGHT = np.ones((3, 3), dtype=bool)


def label8(mask: np.ndarray) -> Tuple[np.ndarray, int]:
    """8-connected components of a mask: (labels, count), labels 0 = background."""
    labels, count = ndimage.label(mask, structure=EIGHT)
    return labels, int(count)


def reachable_free(free: np.ndarray, resolution_m: float, radius_m: float,
                   start_cell: Tuple[int, int]) -> np.ndarray:
    """Free cells a disc robot starting at ``start_cell`` can sweep.

    Erode by the radius, take the start's 8-connected component, dilate back by
    the radius and keep only free cells.  Empty if the start is not traversable.
    """
    trav = traversable(free, resolution_m, radius_m)
    labels, _ = label8(trav)
    r, c = start_cell
    if not (0 <= r < free.shape[0] and 0 <= c < free.shape[1]) or labels[r, c] == 0:
        return np.zeros_like(trav)
    component = labels == labels[r, c]
    return dilate_disc(component, radius_m / resolution_m) & np.asarray(free, dtype=bool)


def grid_graph(mask: np.ndarray, resolution_m: float) -> csr_matrix:
    """8-connected graph over the True cells of ``mask``; node = row * width + col.

    Edge weights are metres (resolution, or resolution * sqrt(2) diagonally).
    Diagonal moves that cut a blocked corner are left out.
    """
    mask = np.asarray(mask, dtype=bool)
    h, w = mask.shape
    index = np.arange(h * w).reshape(h, w)
    src, dst, weight = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        # Pairs (r, c) -> (r + dr, c + dc); dr is never negative.
        rs0, rs1 = 0, h - dr
        cs0, cs1 = max(0, -dc), w - max(0, dc)
        a = mask[rs0:rs1, cs0:cs1]
        b = mask[rs0 + dr:rs1 + dr, cs0 + dc:cs1 + dc]
        ok = a & b
        if dr and dc:
            ok &= mask[rs0 + dr:rs1 + dr, cs0:cs1] & mask[rs0:rs1, cs0 + dc:cs1 + dc]
        ia = index[rs0:rs1, cs0:cs1][ok]
        ib = index[rs0 + dr:rs1 + dr, cs0 + dc:cs1 + dc][ok]
        step = resolution_m * (np.sqrt(2.0) if dr and dc else 1.0)
        src.append(ia)
        dst.append(ib)
        weight.append(np.full(ia.shape, step))
    src_a = np.concatenate(src)
    dst_a = np.concatenate(dst)
    wt = np.concatenate(weight)
    n = h * w
    return csr_matrix((np.concatenate([wt, wt]),
                       (np.concatenate([src_a, dst_a]), np.concatenate([dst_a, src_a]))),
                      shape=(n, n))


def nearest_true(mask: np.ndarray, cell: Tuple[int, int],
                 max_cells: Optional[float] = None) -> Optional[Tuple[int, int]]:
    """The True cell of ``mask`` nearest to ``cell`` (Euclidean; ties by row then col)."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return None
    d2 = (rows - cell[0]) ** 2 + (cols - cell[1]) ** 2
    best = int(np.argmin(d2))
    if max_cells is not None and d2[best] > max_cells ** 2:
        return None
    return int(rows[best]), int(cols[best])
