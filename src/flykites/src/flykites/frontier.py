"""Frontier cells and clusters of a robot's local map (paper III-A, frontier-based exploration).

A frontier cell is a known free cell 4-adjacent to an unknown cell: the
boundary of the explored area that the paper finds by a BFS over its local
map M_i; here it is one vectorised test with shifted arrays.  Frontier cells
are grouped 8-connected, small groups are dropped as noise, long ones are cut
into pieces of about ``cluster_m``, and each piece gets a goal: a navigation
graph node near it from which it is in line of sight.

Conventions: maps are int8 (H, W), -1 unknown, 0 free, 100 occupied, row 0 at
the bottom; cells are [row, col]; points are world (x, y) metres.
"""

from dataclasses import dataclass
from typing import List, Sequence, Tuple

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .grid import FREE, UNKNOWN
from .nav import NavGraph, _segments_clear

Point = Tuple[float, float]


@dataclass(eq=False)
class Frontier:
    """One frontier piece.

    Attributes:
        id: index in the list returned by :func:`find_frontiers`.
        cells: int64 (n, 2) [row, col] of its frontier cells, row-major order.
        centroid: world (x, y) metres, mean of the cell centres.
        goal: world (x, y) metres of a NavGraph node within ``goal_radius_m``
            of some cell and in line of sight (through known free cells) of it.
        size: number of cells.
        gain: information-gain proxy: unknown cells within a square of half-side
            ``gain_radius_m`` around the centroid.
        goal_node: the NavGraph node id of ``goal``.
    """

    id: int
    cells: np.ndarray
    centroid: Point
    goal: Point
    size: int
    gain: float
    goal_node: int = -1


def frontier_cells(map_data: np.ndarray) -> np.ndarray:
    """Known free cells 4-adjacent to an unknown cell; bool (H, W).

    Cells outside the map count as not unknown (the map covers the world).
    """
    data = np.asarray(map_data)
    unknown = data == UNKNOWN
    near = np.zeros_like(unknown)
    near[1:] |= unknown[:-1]
    near[:-1] |= unknown[1:]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    return near & (data == FREE)


def _label_cells(mask: np.ndarray, flat: np.ndarray) -> Tuple[np.ndarray, int]:
    """8-connected component labels 1..n of the True cells of ``mask`` (H, W).

    ``flat``: their flat indices, ascending.  Returns (labels (k,) int, n).
    The same partition as ``scipy.ndimage.label(mask, structure=ones((3, 3)))``
    (labels numbered by first cell in row-major order), found as connected
    components of the sparse graph of the few frontier cells: labelling the
    whole map costs more than the frontier cells are.
    """
    h, w = mask.shape
    k = flat.size
    rows, cols = np.divmod(flat, w)
    src, dst = [], []
    # the four "forward" neighbours (right, up-left, up, up-right) cover every 8-adjacent pair
    for dr, dc in ((0, 1), (1, -1), (1, 0), (1, 1)):
        r, c = rows + dr, cols + dc
        ok = (r < h) & (c >= 0) & (c < w)
        idx = np.flatnonzero(ok)
        hit = mask.reshape(-1)[r[idx] * w + c[idx]]
        idx = idx[hit]
        src.append(idx)
        dst.append(np.searchsorted(flat, r[idx] * w + c[idx]))
    a, b = np.concatenate(src), np.concatenate(dst)
    graph = coo_matrix((np.ones(a.size, dtype=np.int8), (a, b)), shape=(k, k))
    n, labels = connected_components(graph, directed=False)
    return labels + 1, int(n)


def _box_counts(mask: np.ndarray, rows: np.ndarray, cols: np.ndarray, half: int) -> np.ndarray:
    """Number of True cells of ``mask`` in the square [r-half, r+half] x [c-half, c+half]
    (clipped to the map) around each (rows[i], cols[i]); (k,) float.

    A box filter sampled at k points: k window sums are cheaper than an
    integral image of the whole map when k is small (frontier pieces).
    """
    h, w = mask.shape
    r0 = np.clip(rows - half, 0, h)
    r1 = np.clip(rows + half + 1, 0, h)
    c0 = np.clip(cols - half, 0, w)
    c1 = np.clip(cols + half + 1, 0, w)
    return np.array([np.count_nonzero(mask[a:b, c:d]) for a, b, c, d in zip(r0, r1, c0, c1)],
                    dtype=float)


def _split_bins(labels: np.ndarray, rows: np.ndarray, cols: np.ndarray, n_labels: int,
                bin_cells: int) -> np.ndarray:
    """Piece key per cell: clusters whose bounding box is longer than ``bin_cells``
    are cut by an even grid of about ``bin_cells`` over their own bounding box."""
    big = np.iinfo(np.int64).max
    rmin = np.full(n_labels + 1, big)
    cmin = np.full(n_labels + 1, big)
    rmax = np.full(n_labels + 1, -1)
    cmax = np.full(n_labels + 1, -1)
    np.minimum.at(rmin, labels, rows)
    np.minimum.at(cmin, labels, cols)
    np.maximum.at(rmax, labels, rows)
    np.maximum.at(cmax, labels, cols)
    ext_r = (rmax - rmin + 1)[labels]
    ext_c = (cmax - cmin + 1)[labels]
    nb_r = np.maximum(1, np.ceil(ext_r / bin_cells)).astype(np.int64)
    nb_c = np.maximum(1, np.ceil(ext_c / bin_cells)).astype(np.int64)
    br = np.minimum((rows - rmin[labels]) * nb_r // ext_r, nb_r - 1)
    bc = np.minimum((cols - cmin[labels]) * nb_c // ext_c, nb_c - 1)
    # bins per axis never exceed the map size, so this key is unique per (label, br, bc)
    span = int(max(rows.max(initial=0), cols.max(initial=0))) + 2
    return (labels.astype(np.int64) * span + br) * span + bc


def find_frontiers(map_data: np.ndarray, nav: NavGraph, resolution: float, origin: Point,
                   min_cells: int = 4, cluster_m: float = 3.0, gain_radius_m: float = 3.0,
                   goal_radius_m: float = 1.5, goal_candidates: int = 4,
                   goal_samples: int = 8) -> List[Frontier]:
    """Frontier pieces of ``map_data`` with goals on ``nav`` (built from the same map).

    Args:
        map_data: int8 (H, W), -1/0/100.
        nav: navigation graph of this map; goals are its nodes.
        resolution: metres per cell; origin: world (x, y) of cell (0, 0)'s corner.
        min_cells: 8-connected clusters with fewer cells are dropped.
        cluster_m: clusters longer than this (bounding box side, metres) are cut
            into pieces of about this size.
        gain_radius_m: half-side (m) of the square in which unknown cells are counted.
        goal_radius_m: a goal node is at most this far from some cell of its piece.
        goal_candidates: nearest nodes examined per sampled cell (KD-tree query).
        goal_samples: cells per piece whose nearest nodes are examined (evenly
            spread over the piece; all cells of small pieces).

    Returns:
        Frontiers sorted by the (row, col) of their first cell, ids 0..; pieces
        with no reachable goal node are dropped.  The goal is the node nearest
        the piece's centroid among the candidate nodes (the ``goal_candidates``
        nearest nodes within ``goal_radius_m`` of each sampled cell) that see
        that cell along a straight line of known free cells, taken from the
        largest connected component of ``nav`` that holds any candidate.
    """
    data = np.asarray(map_data)
    fc = frontier_cells(data)
    flat = np.flatnonzero(fc)
    if flat.size == 0 or nav.n_nodes == 0:
        return []
    rows, cols = np.divmod(flat, data.shape[1])
    lab, n_labels = _label_cells(fc, flat)
    sizes = np.bincount(lab, minlength=n_labels + 1)
    keep = sizes[lab] >= min_cells
    rows, cols, lab = rows[keep], cols[keep], lab[keep]
    if rows.size == 0:
        return []
    bin_cells = max(1, int(round(cluster_m / resolution)))
    key = _split_bins(lab, rows, cols, n_labels, bin_cells)
    _, piece = np.unique(key, return_inverse=True)
    piece = piece.ravel()
    n_pieces = int(piece.max()) + 1
    counts = np.bincount(piece, minlength=n_pieces)
    xs = origin[0] + (cols + 0.5) * resolution
    ys = origin[1] + (rows + 0.5) * resolution
    cx = np.bincount(piece, weights=xs, minlength=n_pieces) / counts
    cy = np.bincount(piece, weights=ys, minlength=n_pieces) / counts

    # goal candidates: the nearest nodes of up to ``goal_samples`` cells spread over each
    # piece (cells are row-major within a piece), in line of sight over known free cells
    by_piece = np.argsort(piece, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(counts)])
    step = np.maximum(1, -(-counts // max(1, int(goal_samples))))
    rank = np.empty(rows.size, dtype=np.int64)
    rank[by_piece] = np.arange(rows.size) - bounds[piece[by_piece]]
    sample = np.flatnonzero(rank % step[piece] == 0)
    k = max(1, int(goal_candidates))
    _, idx = nav.tree.query(np.stack([xs[sample], ys[sample]], axis=1), k=k,
                            distance_upper_bound=goal_radius_m)
    idx = np.asarray(idx).reshape(sample.size, k)
    cell_of_pair = np.repeat(sample, k)
    node_of_pair = idx.ravel()
    found = node_of_pair < nav.n_nodes
    cell_of_pair, node_of_pair = cell_of_pair[found], node_of_pair[found]
    sight = _segments_clear(data == FREE, rows[cell_of_pair], cols[cell_of_pair],
                            nav.node_cells[node_of_pair, 0], nav.node_cells[node_of_pair, 1])
    cell_of_pair, node_of_pair = cell_of_pair[sight], node_of_pair[sight]
    pair_piece = piece[cell_of_pair]
    d_centroid = np.hypot(nav.node_points[node_of_pair, 0] - cx[pair_piece],
                          nav.node_points[node_of_pair, 1] - cy[pair_piece])
    # Nodes of the largest lattice component first: a goal on an island the
    # lattice cut off (a thin diagonal passage at a half-seen door) is never
    # reached, and the piece would stay unexplored for good.
    island = -nav.component_size[node_of_pair]
    order = np.lexsort((node_of_pair, d_centroid, island, pair_piece))
    sorted_piece = pair_piece[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = sorted_piece[1:] != sorted_piece[:-1]
    goal_node = np.full(n_pieces, -1, dtype=np.int64)
    goal_node[sorted_piece[first]] = node_of_pair[order[first]]

    # information gain proxy: unknown cells around the centroid (integral image)
    c_rows = np.floor((cy - origin[1]) / resolution).astype(np.int64)
    c_cols = np.floor((cx - origin[0]) / resolution).astype(np.int64)
    half = max(0, int(round(gain_radius_m / resolution)))
    gain = _box_counts(data == UNKNOWN, c_rows, c_cols, half)

    # deterministic order: row-major index of each piece's first cell
    flat = rows.astype(np.int64) * data.shape[1] + cols
    first_cell = np.full(n_pieces, np.iinfo(np.int64).max)
    np.minimum.at(first_cell, piece, flat)
    cells_rc = np.stack([rows, cols], axis=1).astype(np.int64)
    out: List[Frontier] = []
    for p in np.argsort(first_cell, kind="stable"):
        g = int(goal_node[p])
        if g < 0:
            continue
        cells = cells_rc[by_piece[bounds[p]:bounds[p + 1]]]
        out.append(Frontier(id=len(out), cells=cells,
                            centroid=(float(cx[p]), float(cy[p])),
                            goal=(float(nav.node_points[g, 0]), float(nav.node_points[g, 1])),
                            size=int(counts[p]), gain=float(gain[p]), goal_node=g))
    return out


def exclude_near(frontiers: Sequence[Frontier], points: Sequence[Point],
                 radius_m: float) -> List[Frontier]:
    """The frontiers whose goal is farther than ``radius_m`` from every point
    (e.g. the goals other robots already chase)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0 or len(frontiers) == 0:
        return list(frontiers)
    goals = np.asarray([f.goal for f in frontiers], dtype=float).reshape(-1, 2)
    d = np.hypot(goals[:, None, 0] - pts[None, :, 0], goals[:, None, 1] - pts[None, :, 1])
    far = (d > radius_m).all(axis=1)
    return [f for f, ok in zip(frontiers, far) if ok]
