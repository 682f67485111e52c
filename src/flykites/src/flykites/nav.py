"""Shortest collision-free paths and travel-time estimates on a robot's own map.

Planning runs on a sub-sampled lattice of the fine occupancy grid (the
navigation function T_Nav used by the meeting planner and the relays, paper
III-A/III-B): lattice nodes sit every ``stride`` cells, and two 8-neighbouring
nodes are joined iff every fine cell on the straight segment between them is
traversable.  A path through node centres is therefore a valid path on the
fine grid (it never touches an occupied or unknown cell, nor a cell closer to
an obstacle than the robot radius), and with ``stride=1`` the graph is the
plain 8-connected fine grid, the exact reference.  Where the lattice falls
apart but the fine grid does not (a door narrower than the spacing), the
parts are joined through fine-grid paths (:func:`cut_passages`).

Conventions: maps are int8 arrays of shape (H, W) with -1 unknown, 0 free,
100 occupied, row 0 at the bottom (see :mod:`flykites.grid`); points are world
(x, y) in metres; cells are (row, col); distances are metres.
"""

import hashlib
import math
import weakref
from collections import OrderedDict
from functools import lru_cache
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from .grid import FREE, OCCUPIED
from .world.raster import grid_graph

Point = Tuple[float, float]
CacheEntry = Tuple[float, np.ndarray, Optional[np.ndarray]]  # (limit_m, distances, predecessors)

# The 8 lattice directions (d_row, d_col); the first four are the "forward"
# half, the last four their opposites.
_DIRS = ((0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1))


# ---------------------------------------------------------------------------------------
# masks and segments
# ---------------------------------------------------------------------------------------
def traversable(map_data: np.ndarray, radius_cells: float) -> np.ndarray:
    """Cells a disc robot of ``radius_cells`` may be centred on.

    Known free cells whose Euclidean distance (cell centre to cell centre) to the
    nearest known occupied cell is ``> radius_cells``; this equals
    ``free & (scipy.ndimage.distance_transform_edt(map != OCCUPIED) > radius_cells)``
    but is computed as a dilation of the occupied mask by the disc, decomposed
    into one horizontal run per row offset: O(radius) shifted ORs instead of a
    full distance transform (~0.5 ms vs ~30 ms on an 800 x 600 map).  Unknown
    cells are not inflated (the robot may approach unknown space, as a costmap
    that allows unknown near frontiers) but are never traversable themselves.

    Args:
        map_data: int8 array (H, W), values -1/0/100.
        radius_cells: robot radius in cells (radius_m / resolution).

    Returns:
        bool array (H, W).
    """
    data = np.asarray(map_data)
    free = data == FREE
    occ = data == OCCUPIED
    r2 = float(radius_cells) ** 2 if radius_cells > 0 else 0.0
    reach = int(math.floor(math.sqrt(r2))) if r2 > 0 else 0
    if not occ.any() or reach == 0:
        return free
    h, w = occ.shape
    # half-width of the disc's run at each row offset: largest k with dr^2 + k^2 <= r^2
    half = []
    for dr in range(reach + 1):
        k = int(math.floor(math.sqrt(max(r2 - dr * dr, 0.0))))
        while k > 0 and dr * dr + k * k > r2:
            k -= 1
        while dr * dr + (k + 1) ** 2 <= r2:
            k += 1
        half.append(k)
    # horizontal dilations occ dilated by runs of half-width 0..reach
    runs = [occ]
    cur = occ
    for k in range(1, max(half) + 1):
        nxt = cur.copy()
        if k < w:
            nxt[:, k:] |= occ[:, :-k]
            nxt[:, :-k] |= occ[:, k:]
        runs.append(nxt)
        cur = nxt
    blocked = runs[half[0]].copy()
    for dr in range(1, reach + 1):
        if dr >= h:
            break
        run = runs[half[dr]]
        blocked[dr:] |= run[:-dr]
        blocked[:-dr] |= run[dr:]
    return free & ~blocked


def cut_passages(trav: np.ndarray, node_cells: np.ndarray, graph: csr_matrix,
                 margin_cells: int, max_bridges: int = 16) -> List[np.ndarray]:
    """Fine-grid paths that join lattice components the fine grid connects.

    A lattice of nodes every few cells misses a passage (a door, a gap
    between two walls) narrower than its spacing: the room behind it is a
    separate component of the lattice although the robot fits through.  For
    each lattice component that shares a component of ``trav`` with a larger
    one (each part of it, where it lies in several components of ``trav``; at
    most ``max_bridges``, largest first), the shortest 8-connected
    path on ``trav`` without corner cutting from its nodes to a node of
    another lattice component, searched within the component's bounding box
    grown by ``margin_cells`` (then 4 and 16 times that, then the whole fine
    component's box: a passage may be a long thin corridor).  Components of
    ``trav`` are 4-connected, which joins exactly the cells that such paths
    join (a diagonal step without corner cutting has a 4-connected detour).

    Args:
        trav: bool (H, W) traversable mask.
        node_cells: int (n, 2) fine [row, col] of the lattice nodes.
        graph: the lattice's CSR (n, n).
        margin_cells: how far (cells) beyond a component's nodes to look first.
        max_bridges: at most this many paths.

    Returns:
        paths, each int (k, 2) fine [row, col], k >= 2, from a node cell of
        one component to a node cell of another.  Empty when the lattice is
        connected wherever the fine grid is (the common case costs one
        connected-components pass on the lattice, no labelling).
    """
    n = node_cells.shape[0]
    if n == 0:
        return []
    count, comp = connected_components(graph, directed=False)
    if count == 1:
        return []
    fine, _ = ndimage.label(trav)
    boxes: List = []          # bounding boxes of the fine components, found only when needed
    node_fine = fine[node_cells[:, 0], node_cells[:, 1]]
    sizes = np.bincount(comp)
    order = np.argsort(comp, kind="stable")
    members_of = np.split(order, np.cumsum(sizes)[:-1])
    # A lattice component may lie in several fine components: a diagonal lattice
    # edge checks only the cells on its diagonal, so it can cross a corner that
    # splits the 4-connected fine grid.  Each (component, fine component) part is
    # bridged on its own; otherwise a room bridged to such a component stayed cut
    # off when that component counted as the main one of its other fine part.
    fines_of = [np.unique(node_fine[m]) for m in members_of]
    # The largest lattice component in each fine component is the one the others join.
    main_of_fine: Dict[int, int] = {}
    by_size = [int(c) for c in np.argsort(-sizes, kind="stable")]
    for c in by_size:
        for f in fines_of[c]:
            main_of_fine.setdefault(int(f), c)
    h, w = trav.shape
    paths: List[np.ndarray] = []
    fine_nodes: Dict[int, np.ndarray] = {}      # the nodes of each split fine component
    for c, f in [(c, int(f)) for c in by_size for f in fines_of[c]]:
        if main_of_fine[f] == c:
            continue
        if len(paths) >= max_bridges:
            break
        members = members_of[c][node_fine[members_of[c]] == f]
        if f not in fine_nodes:
            fine_nodes[f] = np.flatnonzero(node_fine == f)
        pool = fine_nodes[f]
        pr, pc = node_cells[pool, 0], node_cells[pool, 1]
        rows, cols = node_cells[members, 0], node_cells[members, 1]
        windows = [(max(0, rows.min() - m), min(h, rows.max() + m + 1), max(0, cols.min() - m),
                    min(w, cols.max() + m + 1)) for m in (margin_cells, 4 * margin_cells, 16 * margin_cells)]
        windows.append(None)
        for window_box in windows:
            if window_box is None:
                if not boxes:
                    boxes = ndimage.find_objects(fine)
                box = boxes[f - 1]
                window_box = (box[0].start, box[0].stop, box[1].start, box[1].stop)
            r0, r1, c0, c1 = window_box
            others = pool[(pr >= r0) & (pr < r1) & (pc >= c0) & (pc < c1) & (comp[pool] != comp[members[0]])]
            if others.size == 0:
                continue
            ww = c1 - c0
            window = fine[r0:r1, c0:c1] == f
            dist, pred, _ = dijkstra(grid_graph(window, 1.0), directed=True,
                                     indices=(rows - r0) * ww + (cols - c0), min_only=True,
                                     return_predecessors=True)
            ends = (node_cells[others, 0] - r0) * ww + (node_cells[others, 1] - c0)
            best = int(np.argmin(dist[ends]))
            if not np.isfinite(dist[ends[best]]):
                continue
            cell, path = int(ends[best]), []
            while cell >= 0:
                path.append(divmod(cell, ww))
                cell = int(pred[cell])
            paths.append(np.array(path[::-1], dtype=np.int64) + np.array([r0, c0]))
            comp[comp == comp[members[0]]] = comp[others[best]]     # later components may join through it
            break
    return paths


def _segment_samples(r0: np.ndarray, c0: np.ndarray, r1: np.ndarray,
                     c1: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fine cells of the discrete straight segments (r0, c0) -> (r1, c1).

    A segment of ``n = max(|dr|, |dc|)`` steps visits ``n + 1`` cells, the
    rounded points ``start + k/n * (end - start)``, k = 0..n (DDA; exact
    integer arithmetic).  Arrays of shape (m,) in; returns ``(starts (m,),
    rows (t,), cols (t,))`` where segment i owns samples ``starts[i]:`` up to
    the next start.
    """
    r0 = np.asarray(r0, dtype=np.int64).ravel()
    c0 = np.asarray(c0, dtype=np.int64).ravel()
    dr = np.asarray(r1, dtype=np.int64).ravel() - r0
    dc = np.asarray(c1, dtype=np.int64).ravel() - c0
    n = np.maximum(np.abs(dr), np.abs(dc))
    counts = n + 1
    starts = np.cumsum(counts) - counts
    seg = np.repeat(np.arange(r0.size), counts)
    k = np.arange(int(counts.sum())) - starts[seg]
    den = 2 * np.maximum(n, 1)[seg]
    # round half up: floor(k*d/n + 1/2) = floor((2 k d + n) / 2n)
    nn = np.maximum(n, 1)[seg]
    rows = r0[seg] + (2 * k * dr[seg] + nn) // den
    cols = c0[seg] + (2 * k * dc[seg] + nn) // den
    return starts, rows, cols


# Segments up to this many cells along each axis are read from a table of flat-index
# offsets (covers the snap radius and the direct hops of :class:`NavGraph` at 0.1 m).
_TABLE_HALF = 32


@lru_cache(maxsize=4)
def _segment_table(width: int, half: int) -> np.ndarray:
    """Flat-index offsets of the samples of every segment (0, 0) -> (dr, dc), |dr|, |dc| <= half.

    Shape ``(2*half + 1, 2*half + 1, 2*half + 1)``, int64, read-only: entry
    ``[dr + half, dc + half, k]`` is ``row * width + col`` of sample k of
    :func:`_segment_samples` (samples past the end repeat the end cell, which
    changes no "all clear" test).  A constant of ``(width, half)``, cached.
    """
    span = np.arange(-half, half + 1, dtype=np.int64)
    dr, dc = [g.ravel() for g in np.meshgrid(span, span, indexing="ij")]
    n = np.maximum(np.maximum(np.abs(dr), np.abs(dc)), 1)[:, None]
    k = np.minimum(np.arange(2 * half + 1, dtype=np.int64)[None, :], n)
    # the same exact rounding as _segment_samples (translation invariant)
    rows = (2 * k * dr[:, None] + n) // (2 * n)
    cols = (2 * k * dc[:, None] + n) // (2 * n)
    table = (rows * width + cols).reshape(span.size, span.size, -1)
    table.setflags(write=False)
    return table


def _segments_clear(mask: np.ndarray, r0: np.ndarray, c0: np.ndarray, r1: np.ndarray,
                    c1: np.ndarray) -> np.ndarray:
    """Whether every fine cell of each segment lies inside ``mask`` and is True; (m,) bool.

    Short segments with both ends inside the mask (a segment stays in the
    bounding box of its ends) are read from :func:`_segment_table`; the others
    are traced by :func:`_segment_samples`.  Both give the same cells.
    """
    r0 = np.asarray(r0, dtype=np.int64).ravel()
    if r0.size == 0:
        return np.zeros(0, dtype=bool)
    c0 = np.asarray(c0, dtype=np.int64).ravel()
    r1 = np.asarray(r1, dtype=np.int64).ravel()
    c1 = np.asarray(c1, dtype=np.int64).ravel()
    h, w = mask.shape
    dr, dc = r1 - r0, c1 - c0
    steps = int(max(np.abs(dr).max(), np.abs(dc).max()))
    if steps <= _TABLE_HALF and min(r0.min(), r1.min(), c0.min(), c1.min()) >= 0 \
            and max(r0.max(), r1.max()) < h and max(c0.max(), c1.max()) < w:
        return _segments_clear_table(mask, r0, c0, dr, dc, steps)
    return _segments_clear_traced(mask, r0, c0, r1, c1)


def _segments_clear_table(mask: np.ndarray, r0: np.ndarray, c0: np.ndarray, dr: np.ndarray,
                          dc: np.ndarray, steps: int) -> np.ndarray:
    """:func:`_segments_clear` for segments inside the mask of at most ``steps`` <= _TABLE_HALF steps."""
    h, w = mask.shape
    half = _TABLE_HALF
    table = _segment_table(w, half)
    side = 2 * half + 1
    walks = table.reshape(side * side, side)[(dr + half) * side + (dc + half), :steps + 1]
    walks += (r0 * w + c0)[:, None]
    return np.ascontiguousarray(mask).reshape(-1).take(walks).all(axis=1)


def _segments_clear_traced(mask: np.ndarray, r0: np.ndarray, c0: np.ndarray, r1: np.ndarray,
                           c1: np.ndarray) -> np.ndarray:
    """:func:`_segments_clear` by tracing every sample (any length, ends anywhere)."""
    r0 = np.asarray(r0, dtype=np.int64).ravel()
    if r0.size == 0:
        return np.zeros(0, dtype=bool)
    starts, rows, cols = _segment_samples(r0, c0, r1, c1)
    h, w = mask.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    ok = np.zeros(rows.shape, dtype=bool)
    ok[inside] = mask[rows[inside], cols[inside]]
    return np.logical_and.reduceat(ok, starts)


def _cells_of(points: np.ndarray, resolution: float,
              origin: Point) -> Tuple[np.ndarray, np.ndarray]:
    """(rows, cols) int64 of world points (k, 2) [x, y]; not clipped (as Grid.cell_of)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    rows = np.floor((pts[:, 1] - origin[1]) / resolution).astype(np.int64)
    cols = np.floor((pts[:, 0] - origin[0]) / resolution).astype(np.int64)
    return rows, cols


# ---------------------------------------------------------------------------------------
# free functions on paths
# ---------------------------------------------------------------------------------------
def path_length(path: Optional[Sequence[Point]]) -> float:
    """Length in metres of a polyline of world points (0 for fewer than two points)."""
    if path is None or len(path) < 2:
        return 0.0
    pts = np.asarray(path, dtype=float).reshape(-1, 2)
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def path_is_clear(trav: np.ndarray, path: Sequence[Point], resolution: float,
                  origin: Point) -> bool:
    """Whether every fine cell on every segment of ``path`` is traversable.

    Used to notice that a newly seen obstacle blocks the remaining path (then
    the robot replans).  Segments are discretised as in :class:`NavGraph`, so
    any path it returns is clear on the mask it was built on.

    Args:
        trav: bool (H, W) traversable mask (see :func:`traversable`).
        path: world points (x, y) in metres; an empty path is clear.
        resolution: metres per cell.
        origin: world (x, y) of the corner of cell (0, 0).
    """
    if path is None or len(path) == 0:
        return True
    rows, cols = _cells_of(np.asarray(path, dtype=float), resolution, origin)
    if rows.size == 1:
        return bool(_segments_clear(trav, rows, cols, rows, cols)[0])
    return bool(_segments_clear(trav, rows[:-1], cols[:-1], rows[1:], cols[1:]).all())


def travel_time(distance_m: float, speed_mps: float) -> float:
    """Seconds to drive ``distance_m`` at ``speed_mps`` (inf stays inf)."""
    if not speed_mps > 0:
        raise ValueError(f"speed must be > 0 m/s, got {speed_mps!r}")
    return float(distance_m) / float(speed_mps)


# ---------------------------------------------------------------------------------------
# the lattice graph
# ---------------------------------------------------------------------------------------
class NavGraph:
    """Shortest paths on a lattice of traversable cells of one (immutable) map.

    Args:
        map_data: int8 (H, W), values -1/0/100; copied into the traversable mask,
            so later edits of the array do not affect the graph.
        resolution: metres per cell.
        origin: world (x, y) of the corner of cell (0, 0), metres.
        radius_m: robot radius; cells nearer than this to an occupied cell are
            not traversable.
        stride: lattice spacing in cells (1 = the plain 8-connected fine grid).
        cache_size: number of single-source fields kept (LRU, keyed by node).
        cache_mb: memory bound of those fields (MiB; a field is 12 bytes per
            node): on large maps fewer than ``cache_size`` are kept, so that a
            fleet of robots, each with its own graph, stays within memory.
        direct_m: two points at most this far apart (m) whose straight segment
            is traversable are joined directly, bypassing the lattice (removes
            the lattice detour on short hops).

    Attributes:
        trav: bool (H, W) traversable mask.
        node_cells: int32 (n, 2) fine [row, col] of each node: the lattice
            nodes first, then the inner cells of the bridges through passages
            narrower than the lattice (:func:`cut_passages`).
        node_points: float (n, 2) world [x, y] of each node (cell centres).
        node_index: int32 (Hl, Wl) lattice -> node id, -1 where no node.
        graph: scipy CSR (n, n), symmetric, edge weights in metres.
    """

    def __init__(self, map_data: np.ndarray, resolution: float, origin: Point,
                 radius_m: float, stride: int = 3, cache_size: int = 32,
                 direct_m: float = 3.0, cache_mb: float = 8.0) -> None:
        if stride < 1:
            raise ValueError(f"stride must be >= 1, got {stride!r}")
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.radius_m = float(radius_m)
        self.stride = int(stride)
        self.offset = self.stride // 2
        self.direct_m = float(direct_m)
        self.trav = traversable(map_data, self.radius_m / self.resolution)
        # Known free cells, bit-packed (1/8 of a bool grid): only read to let a
        # robot standing in the inflation band (a wall seen after it arrived)
        # drive out of it, see :meth:`field`.
        self._free_bits = np.packbits(np.asarray(map_data) == FREE, axis=None)
        # node -> (limit_m, distances (n,), predecessors (n,) or None until a path is needed)
        self._cache: "OrderedDict[int, CacheEntry]" = OrderedDict()
        # (x, y, max_m) -> (node, leg): snapping is pure on an immutable graph, and the
        # same points (the robot standing still, frontier goals) are snapped again and again
        self._snaps: Dict[Tuple[float, float, float], Tuple[int, float]] = {}
        self._tree = None
        self._component_size: Optional[np.ndarray] = None
        self._build()
        per_field = 12 * max(self.n_nodes, 1)       # float64 distances + int32 predecessors
        self.cache_size = max(1, min(int(cache_size), int(cache_mb * 2 ** 20) // per_field))

    # -- construction -------------------------------------------------------------------
    def _build(self) -> None:
        s, off = self.stride, self.offset
        h, w = self.trav.shape
        hl = (h - off - 1) // s + 1 if h > off else 0
        wl = (w - off - 1) // s + 1 if w > off else 0
        self.lattice_shape = (hl, wl)
        # pad by one stride of False so every shifted slice has the lattice shape
        pad = np.zeros((h + 2 * s, w + 2 * s), dtype=bool)
        pad[s:s + h, s:s + w] = self.trav
        base = s + off

        def lattice_slice(dr: int, dc: int) -> np.ndarray:
            r0, c0 = base + dr, base + dc
            return pad[r0:r0 + s * hl:s, c0:c0 + s * wl:s]

        nodes = np.ascontiguousarray(lattice_slice(0, 0))
        flat_nodes = nodes.reshape(-1)
        n = int(np.count_nonzero(flat_nodes))
        lin = np.flatnonzero(flat_nodes)             # lattice index (row-major) of each node
        index = np.full(hl * wl, -1, dtype=np.int64)
        index[lin] = np.arange(n)
        self.node_index = index.reshape(hl, wl).astype(np.int32)   # int32: a 100-robot fleet holds 100 graphs
        li, lj = np.divmod(lin, max(wl, 1))
        self.node_cells = np.stack([off + s * li, off + s * lj], axis=1).astype(np.int32)
        self.node_points = self._cell_centres(self.node_cells)

        # has[i, j, d]: every fine cell from node (i, j) to its neighbour in direction d is
        # traversable; a forward edge seen from its far end is the backward one (d + 4).
        # One lattice cell of margin takes the backward copies that fall off the lattice
        # (they are all False: the padding has no traversable cell).
        has = np.zeros((hl + 2, wl + 2, 8), dtype=bool)
        wts = np.zeros(8)
        for d, (di, dj) in enumerate(_DIRS[:4]):
            ok = nodes.copy()
            for k in range(1, s + 1):
                ok &= lattice_slice(k * di, k * dj)
            has[1:hl + 1, 1:wl + 1, d] = ok
            has[1 + di:hl + 1 + di, 1 + dj:wl + 1 + dj, d + 4] = ok
            wts[d] = wts[d + 4] = s * self.resolution * math.hypot(di, dj)
        # CSR straight from the (node, direction) table in row-major order, as the
        # neighbours of node v in direction order are row v of the matrix
        has = has[1:hl + 1, 1:wl + 1].reshape(hl * wl, 8)[lin]
        edge = np.flatnonzero(has.reshape(-1))
        node_of, dir_of = edge >> 3, edge & 7
        step = np.array([di * wl + dj for di, dj in _DIRS], dtype=np.int64)
        indices = index[lin[node_of] + step[dir_of]].astype(np.int32)
        indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(node_of, minlength=n), out=indptr[1:])
        self.graph = csr_matrix((wts[dir_of], indices, indptr), shape=(n, n))
        self._bridge(n)

    def _cell_centres(self, cells: np.ndarray) -> np.ndarray:
        """World [x, y] (k, 2) of the centres of fine cells [row, col] (k, 2)."""
        return np.stack([self.origin[0] + (cells[:, 1] + 0.5) * self.resolution,
                         self.origin[1] + (cells[:, 0] + 0.5) * self.resolution], axis=1)

    def _bridge(self, n: int) -> None:
        """Join lattice components through passages narrower than the stride
        (:func:`cut_passages`): the inner cells of each fine path become extra
        nodes (after the lattice ones, with no lattice index, so nothing
        snaps to them), chained by fine 8-neighbour edges."""
        if self.stride == 1:
            return
        paths = cut_passages(self.trav, self.node_cells, self.graph, margin_cells=2 * self.stride)
        if not paths:
            return
        cells: List[Tuple[int, int]] = []
        ids_of: Dict[Tuple[int, int], int] = {}    # fine cell -> extra node (paths may share cells)
        edges = set()
        nxt = n
        for path in paths:
            first = int(self.node_index[(path[0, 0] - self.offset) // self.stride,
                                        (path[0, 1] - self.offset) // self.stride])
            last = int(self.node_index[(path[-1, 0] - self.offset) // self.stride,
                                       (path[-1, 1] - self.offset) // self.stride])
            chain = [first]
            for cell in path[1:-1]:
                key = (int(cell[0]), int(cell[1]))
                if key not in ids_of:
                    ids_of[key] = nxt
                    cells.append(key)
                    nxt += 1
                chain.append(ids_of[key])
            chain.append(last)
            edges.update((min(u, v), max(u, v)) for u, v in zip(chain[:-1], chain[1:]))
        extra = np.array(cells, dtype=np.int32).reshape(-1, 2)
        self.node_cells = np.concatenate([self.node_cells, extra])
        self.node_points = np.concatenate([self.node_points, self._cell_centres(extra)])
        a, b = np.array(sorted(edges), dtype=np.int64).T
        steps = np.abs(self.node_cells[a] - self.node_cells[b]).sum(axis=1)
        wt = np.where(steps == 2, math.sqrt(2.0), 1.0) * self.resolution     # diagonal or straight step
        # Each row keeps its lattice neighbours in direction order (dijkstra's
        # tie-breaking, as without a bridge) and lists the bridge's after them.
        lattice = self.graph
        rows = np.concatenate([np.repeat(np.arange(n), np.diff(lattice.indptr)), a, b])
        cols = np.concatenate([lattice.indices, b, a])
        data = np.concatenate([lattice.data, wt, wt])
        order = np.argsort(rows, kind="stable")
        indptr = np.zeros(nxt + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=nxt), out=indptr[1:])
        self.graph = csr_matrix((data[order], cols[order].astype(np.int32), indptr), shape=(nxt, nxt))

    @classmethod
    def from_grid(cls, grid, radius_m: float, stride: int = 3, **kwargs) -> "NavGraph":
        """Build from a :class:`flykites.grid.Grid`."""
        return cls(grid.data, grid.resolution, grid.origin, radius_m, stride, **kwargs)

    # -- lookups ------------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return int(self.node_points.shape[0])

    @property
    def tree(self):
        """A scipy.spatial.cKDTree over ``node_points`` (built on first use)."""
        if self._tree is None:
            from scipy.spatial import cKDTree
            self._tree = cKDTree(self.node_points, balanced_tree=False, compact_nodes=False)
        return self._tree

    @property
    def component_size(self) -> np.ndarray:
        """int64 (n,): the number of nodes in each node's connected component
        (computed on first use).  The lattice can cut a thin diagonal passage
        that the fine grid still has, leaving small islands of nodes."""
        if self._component_size is None:
            if self.n_nodes == 0:
                self._component_size = np.zeros(0, dtype=np.int64)
            else:
                _, labels = connected_components(self.graph, directed=False)
                self._component_size = np.bincount(labels)[labels].astype(np.int64)
        return self._component_size

    def node_of_cell(self, cell: Tuple[int, int]) -> Optional[int]:
        """The node id sitting exactly on fine cell (row, col), or None."""
        r, c = int(cell[0]), int(cell[1])
        s, off = self.stride, self.offset
        if (r - off) % s or (c - off) % s:
            return None
        i, j = (r - off) // s, (c - off) // s
        hl, wl = self.lattice_shape
        if not (0 <= i < hl and 0 <= j < wl):
            return None
        node = int(self.node_index[i, j])
        return node if node >= 0 else None

    def cell_of(self, point: Point) -> Tuple[int, int]:
        """Fine (row, col) holding world point (x, y); not clipped."""
        rows, cols = _cells_of(np.asarray(point, dtype=float), self.resolution, self.origin)
        return int(rows[0]), int(cols[0])

    def is_traversable(self, point: Point) -> bool:
        r, c = self.cell_of(point)
        h, w = self.trav.shape
        return 0 <= r < h and 0 <= c < w and bool(self.trav[r, c])

    def segments_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether the straight segments a[i] -> b[i] (world, (m, 2)) are traversable; (m,) bool."""
        ra, ca = _cells_of(a, self.resolution, self.origin)
        rb, cb = _cells_of(b, self.resolution, self.origin)
        return _segments_clear(self.trav, ra, ca, rb, cb)

    def snap_many(self, points: np.ndarray, max_m: float = 1.5) -> Tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`snap`: (nodes (k,) int64, -1 if none; legs (k,) metres, inf if none).

        Candidates are the lattice nodes within ``max_m`` of each point (a
        window of the lattice, no tree needed); the nearest one joined to the
        point's fine cell by a traversable straight segment wins (ties: lower id).
        Answers are memoised per point (the graph is immutable).
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        k = pts.shape[0]
        max_m = float(max_m)
        memo = self._snaps
        keys = [(x, y, max_m) for x, y in pts.tolist()]
        found = [memo.get(key) for key in keys]
        missing = [i for i, hit in enumerate(found) if hit is None]
        if not missing:
            nodes = np.fromiter((hit[0] for hit in found), dtype=np.int64, count=k)
            legs = np.fromiter((hit[1] for hit in found), dtype=float, count=k)
            return nodes, legs
        if len(missing) == k:
            nodes, legs = self._snap_many(pts, max_m)
        else:
            nodes = np.fromiter((-1 if hit is None else hit[0] for hit in found), dtype=np.int64, count=k)
            legs = np.fromiter((np.inf if hit is None else hit[1] for hit in found), dtype=float, count=k)
            idx = np.asarray(missing, dtype=np.int64)
            nodes[idx], legs[idx] = self._snap_many(pts[idx], max_m)
        if len(memo) > 8192:      # ~2 MB of Python tuples per graph at most
            memo.clear()
        for i in missing:
            memo[keys[i]] = (int(nodes[i]), float(legs[i]))
        return nodes, legs

    def _snap_many(self, pts: np.ndarray, max_m: float) -> Tuple[np.ndarray, np.ndarray]:
        """:meth:`snap_many` without the memo; ``pts`` float (k, 2)."""
        k = pts.shape[0]
        nodes = np.full(k, -1, dtype=np.int64)
        legs = np.full(k, np.inf)
        if k == 0 or self.n_nodes == 0:
            return nodes, legs
        s, off = self.stride, self.offset
        hl, wl = self.lattice_shape
        rows, cols = _cells_of(pts, self.resolution, self.origin)
        reach = int(math.ceil(max_m / (s * self.resolution))) + 1
        if k == 1:
            return self._snap_one(pts, int(rows[0]), int(cols[0]), reach, max_m)
        span = np.arange(-reach, reach + 1)
        li = ((rows - off) // s)[:, None, None] + span[None, :, None]
        lj = ((cols - off) // s)[:, None, None] + span[None, None, :]
        li, lj = np.broadcast_arrays(li, lj)
        owner = np.broadcast_to(np.arange(k)[:, None, None], li.shape)
        li, lj, owner = li.ravel(), lj.ravel(), owner.ravel()
        inside = (li >= 0) & (li < hl) & (lj >= 0) & (lj < wl)
        li, lj, owner = li[inside], lj[inside], owner[inside]
        cand = self.node_index[li, lj]
        keep = cand >= 0
        cand, owner = cand[keep], owner[keep]
        dist = np.hypot(*(self.node_points[cand] - pts[owner]).T)
        near = dist <= max_m
        cand, owner, dist = cand[near], owner[near], dist[near]
        if cand.size == 0:
            return nodes, legs
        clear = _segments_clear(self.trav, rows[owner], cols[owner],
                                self.node_cells[cand, 0], self.node_cells[cand, 1])
        cand, owner, dist = cand[clear], owner[clear], dist[clear]
        if cand.size == 0:
            return nodes, legs
        order = np.lexsort((cand, dist, owner))
        owner_sorted = owner[order]
        first = np.ones(order.size, dtype=bool)
        first[1:] = owner_sorted[1:] != owner_sorted[:-1]
        best = order[first]
        nodes[owner[best]] = cand[best]
        legs[owner[best]] = dist[best]
        return nodes, legs

    def _snap_one(self, pts: np.ndarray, row: int, col: int, reach: int, max_m: float,
                  mask: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
        """:meth:`_snap_many` of one point (1, 2) in fine cell (row, col): the
        lattice window is a slice, and the same nearest clear node wins.
        ``mask`` (default the traversable cells) is what the segment to the
        node must stay on."""
        nodes = np.full(1, -1, dtype=np.int64)
        legs = np.full(1, np.inf)
        s, off = self.stride, self.offset
        hl, wl = self.lattice_shape
        i0, j0 = (row - off) // s, (col - off) // s
        window = self.node_index[max(i0 - reach, 0):max(min(i0 + reach + 1, hl), 0),
                                 max(j0 - reach, 0):max(min(j0 + reach + 1, wl), 0)]
        cand = window[window >= 0]
        if cand.size == 0:
            return nodes, legs
        dist = np.hypot(*(self.node_points[cand] - pts[[0] * cand.size]).T)
        near = dist <= max_m
        cand, dist = cand[near], dist[near]
        if cand.size == 0:
            return nodes, legs
        ends = self.node_cells[cand]
        clear = _segments_clear(self.trav if mask is None else mask, np.full(cand.size, row),
                                np.full(cand.size, col), ends[:, 0], ends[:, 1])
        cand, dist = cand[clear], dist[clear]
        if cand.size == 0:
            return nodes, legs
        best = np.lexsort((cand, dist))[0]
        nodes[0], legs[0] = cand[best], dist[best]
        return nodes, legs

    def _escape_snap(self, point: Point, max_m: float) -> Tuple[int, float]:
        """(node, leg) for a source on a known free cell that is not
        traversable: the nearest node within ``max_m`` joined to it by a
        straight segment of known free cells; (-1, inf) if none.

        A robot stands there when it reached a goal beside unknown space that
        then turned out to be a wall within its radius: the way out crosses
        the inflation band, never a wall (the move_base analogue is its
        recovery from an inflated start)."""
        h, w = self.trav.shape
        pts = np.asarray(point, dtype=float).reshape(1, 2)
        rows, cols = _cells_of(pts, self.resolution, self.origin)
        row, col = int(rows[0]), int(cols[0])
        if self.n_nodes == 0 or not (0 <= row < h and 0 <= col < w):
            return -1, math.inf
        free = np.unpackbits(self._free_bits, count=h * w).reshape(h, w).astype(bool)
        if not free[row, col]:
            return -1, math.inf
        reach = int(math.ceil(max_m / (self.stride * self.resolution))) + 1
        nodes, legs = self._snap_one(pts, row, col, reach, max_m, mask=free)
        return int(nodes[0]), float(legs[0])

    def _source_node(self, point: Point, max_snap_m: float) -> Tuple[int, float]:
        """(node, leg metres) a search from ``point`` starts at: its snap, else
        the way out of the inflation band over known free cells; (-1, inf) if none."""
        nodes, legs = self.snap_many(np.asarray(point, dtype=float), max_snap_m)
        if nodes[0] >= 0:
            return int(nodes[0]), float(legs[0])
        return self._escape_snap((float(point[0]), float(point[1])), max_snap_m)

    def snap(self, point: Point, max_m: float = 1.5) -> Optional[int]:
        """The nearest node within ``max_m`` joined to the point's fine cell by a
        straight traversable segment, or None (e.g. a closed pocket, or the point
        itself on a non-traversable cell).  The point's cell need not be a node."""
        nodes, _ = self.snap_many(np.asarray(point, dtype=float), max_m)
        return int(nodes[0]) if nodes[0] >= 0 else None

    # -- shortest paths -----------------------------------------------------------------
    def _rows(self, nodes: Sequence[int], limit_m: float,
              skip_last: bool = False) -> Dict[int, np.ndarray]:
        """Graph distances (n,) from each node, using and filling the cache.

        One multi-source dijkstra (without predecessors: they are computed
        later only if a path is asked for) over the nodes not cached.  With
        ``skip_last`` the last uncached node is left out (a symmetric matrix
        gets its row from the columns of the others).
        """
        rows: Dict[int, np.ndarray] = {}
        missing = []
        for v in dict.fromkeys(int(v) for v in nodes):
            entry = self._cache.get(v)
            if entry is not None and entry[0] >= limit_m:
                self._cache.move_to_end(v)
                rows[v] = entry[1]
            else:
                missing.append(v)
        if skip_last and missing:
            missing = missing[:-1]
        if missing:
            dist = dijkstra(self.graph, directed=True, indices=missing, limit=limit_m)
            for row, v in enumerate(missing):
                rows[v] = dist[row]
                self._store(v, limit_m, dist[row], None)
        return rows

    def _store(self, node: int, limit_m: float, dist: np.ndarray,
               pred: Optional[np.ndarray]) -> None:
        self._cache[node] = (limit_m, dist, pred)
        self._cache.move_to_end(node)
        while len(self._cache) > max(self.cache_size, 1):
            self._cache.popitem(last=False)

    def _predecessors(self, node: int, limit_m: float) -> np.ndarray:
        """Predecessor array (n,) of the shortest-path tree from ``node`` (cached)."""
        entry = self._cache.get(node)
        if entry is not None and entry[0] >= limit_m:
            if entry[2] is not None:
                return entry[2]
            limit_m = entry[0]  # keep the wider search of the cached row
        dist, pred = dijkstra(self.graph, directed=True, indices=node,
                              return_predecessors=True, limit=limit_m)
        self._store(node, limit_m, dist, pred)
        return pred

    def field(self, source: Point, limit_m: float = math.inf,
              max_snap_m: float = 1.5) -> Optional["DistanceField"]:
        """Distances and paths from ``source`` to everywhere (single-source dijkstra).

        Fields are cached per snapped node (LRU of ``cache_size``): the graph is
        immutable, so two sources snapping to the same node share the arrays.
        ``limit_m`` bounds the search (graph metres from the source node): farther
        points are reported unreachable.  None if ``source`` snaps to no node.
        """
        node, leg = self._source_node(source, max_snap_m)
        if node < 0:
            return None
        limit_m = float(limit_m)
        entry = self._cache.get(node)
        if entry is None or entry[0] < limit_m:
            self._predecessors(node, limit_m)
            entry = self._cache[node]
        else:
            self._cache.move_to_end(node)
        return DistanceField(self, (float(source[0]), float(source[1])), node, leg,
                             entry[1], limit_m, max_snap_m)

    def _direct(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Straight distances a[i] -> b[i] where short enough and traversable, else inf; (m,)."""
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        d = np.hypot(*(b - a).T)
        out = np.full(d.shape, np.inf)
        near = d <= self.direct_m
        if near.any():
            clear = self.segments_clear(a[near], b[near])
            out[np.flatnonzero(near)[clear]] = d[near][clear]
        return out

    def distance_matrix(self, points: Sequence[Point], limit_m: float = math.inf,
                        max_snap_m: float = 1.5) -> np.ndarray:
        """Symmetric (k, k) metres between all pairs of points; inf if unreachable.

        One multi-source dijkstra over the distinct snapped nodes not yet cached
        (their fields are cached for later :meth:`field` calls).
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        k = pts.shape[0]
        out = np.full((k, k), np.inf)
        if k == 0:
            return out
        nodes, legs = self.snap_many(pts, max_snap_m)
        ok = np.flatnonzero(nodes >= 0)
        if ok.size:
            limit_m = float(limit_m)
            rows = self._rows(nodes[ok], limit_m, skip_last=True)
            for i in ok:
                row = rows.get(int(nodes[i]))
                if row is None:
                    # the row is the transpose of the others' columns, except
                    # between points that share this very node
                    same = ok[nodes[ok] == nodes[i]]
                    out[i, same] = legs[i] + legs[same]
                    continue
                graph_d = row[nodes[ok]]
                if math.isfinite(limit_m):
                    graph_d = np.where(graph_d > limit_m, np.inf, graph_d)
                out[i, ok] = legs[i] + graph_d + legs[ok]
        iu, ju = np.triu_indices(k, 1)
        direct = self._direct(pts[iu], pts[ju])
        out[iu, ju] = np.minimum(out[iu, ju], direct)
        out = np.minimum(out, out.T)
        np.fill_diagonal(out, 0.0)
        return out

    def distances_from(self, sources: Sequence[Point], targets: Sequence[Point],
                       max_snap_m: float = 1.5) -> Optional[np.ndarray]:
        """(s, t) metres from each source to each target along shortest paths; inf if unreachable.

        One multi-source dijkstra without predecessors over the sources' snapped
        nodes not yet cached (cheaper than one :meth:`field` per source when no
        path is needed).  None if a source reaches no node.
        """
        src = np.asarray(sources, dtype=float).reshape(-1, 2)
        dst = np.asarray(targets, dtype=float).reshape(-1, 2)
        starts = [self._source_node(tuple(p), max_snap_m) for p in src]
        if any(node < 0 for node, _ in starts):
            return None
        s_nodes = np.array([node for node, _ in starts], dtype=np.int64)
        s_legs = np.array([leg for _, leg in starts], dtype=float)
        t_nodes, t_legs = self.snap_many(dst, max_snap_m)
        rows = self._rows(s_nodes, math.inf)
        out = np.full((src.shape[0], dst.shape[0]), np.inf)
        ok = np.flatnonzero(t_nodes >= 0)
        for i, node in enumerate(s_nodes):
            out[i, ok] = s_legs[i] + rows[int(node)][t_nodes[ok]] + t_legs[ok]
        ii, jj = np.meshgrid(np.arange(src.shape[0]), np.arange(dst.shape[0]), indexing="ij")
        direct = self._direct(src[ii.ravel()], dst[jj.ravel()]).reshape(out.shape)
        return np.minimum(out, direct)

    def path(self, a: Point, b: Point, max_snap_m: float = 1.5) -> Optional[List[Point]]:
        """A collision-free path a -> b (world points, a first, b last), or None."""
        f = self.field(a, max_snap_m=max_snap_m)
        if f is None:
            if math.isfinite(self._direct(np.asarray(a), np.asarray(b))[0]):
                return [(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))]
            return None
        return f.path_to(b)

    def distance(self, a: Point, b: Point) -> float:
        """Metres along the shortest path a -> b (inf if unreachable)."""
        return float(self.distance_matrix([a, b])[0, 1])


class GraphPool:
    """Navigation graphs shared by the agents of one process whose maps are
    identical.

    After a meeting both partners hold the same merged map, robots standing
    still (relays, robots waiting at the operator) keep it, and late in a
    mission most robots hold the whole map: one graph each would be built
    and kept again and again (about 12 MB each on a 4x-area cave).  A graph
    is pure (its caches change speed only), so sharing one never changes a
    result.  Graphs are held by weak reference: one that no agent holds any
    more is freed.  The simulator makes one pool per mission; a ROS node,
    with one agent, needs none.
    """

    def __init__(self) -> None:
        self._graphs: "weakref.WeakValueDictionary[tuple, NavGraph]" = weakref.WeakValueDictionary()
        self.built = 0
        self.shared = 0

    def get(self, map_data: np.ndarray, resolution: float, origin: Point, radius_m: float,
            stride: int = 3, **kwargs) -> "NavGraph":
        """The graph of ``map_data`` (int8 (H, W)) with these parameters, built
        only if no agent holds one of an identical map."""
        data = np.ascontiguousarray(map_data)
        digest = hashlib.blake2b(memoryview(data).cast("B"), digest_size=16).digest()
        key = (digest, data.shape, float(resolution), tuple(map(float, origin)), float(radius_m), int(stride),
               tuple(sorted(kwargs.items())))
        graph = self._graphs.get(key)
        if graph is None:
            graph = NavGraph(data, resolution, origin, radius_m, stride, **kwargs)
            self._graphs[key] = graph
            self.built += 1
        else:
            self.shared += 1
        return graph


class DistanceField:
    """Shortest distances from one source point, from a single-source dijkstra.

    Attributes:
        source: world (x, y) of the source point.
        source_node: node the source snapped to.
        source_leg_m: straight distance source -> source node.
        distances: (n,) graph metres from the source node to every node (shared
            with the graph's cache: do not modify).
        limit_m: search bound the field was asked with.
    """

    def __init__(self, nav: NavGraph, source: Point, source_node: int, source_leg_m: float,
                 distances: np.ndarray, limit_m: float, max_snap_m: float = 1.5) -> None:
        self.nav = nav
        self.source = source
        self.source_node = source_node
        self.source_leg_m = source_leg_m
        self.distances = distances
        self.limit_m = limit_m
        self.max_snap_m = max_snap_m

    @property
    def predecessors(self) -> np.ndarray:
        """(n,) predecessor node ids of the shortest-path tree (-9999: source or unreached)."""
        return self.nav._predecessors(self.source_node, self.limit_m)

    def _resolve(self, points: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(total metres (k,), goal nodes (k,), direct (k,) bool) for goal points (k, 2)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        nodes, legs = self.nav.snap_many(pts, self.max_snap_m)
        total = np.full(pts.shape[0], np.inf)
        ok = nodes >= 0
        graph_d = self.distances[nodes[ok]]
        if math.isfinite(self.limit_m):
            graph_d = np.where(graph_d > self.limit_m, np.inf, graph_d)
        total[ok] = self.source_leg_m + graph_d + legs[ok]
        direct = self.nav._direct(np.broadcast_to(np.asarray(self.source), pts.shape), pts)
        use_direct = direct <= total
        total = np.where(use_direct, direct, total)
        return total, nodes, use_direct & np.isfinite(direct)

    def distance_to(self, point: Point) -> float:
        """Metres from the source to ``point`` along the shortest path (inf if unreachable)."""
        return float(self._resolve(np.asarray(point, dtype=float))[0][0])

    def distances_to(self, points: np.ndarray) -> np.ndarray:
        """Metres from the source to each of ``points`` (k, 2); (k,) with inf if unreachable."""
        return self._resolve(points)[0]

    def path_to(self, point: Point) -> Optional[List[Point]]:
        """World points: the source, the lattice nodes, then ``point`` exactly.

        None if unreachable."""
        total, nodes, direct = self._resolve(np.asarray(point, dtype=float))
        goal = (float(point[0]), float(point[1]))
        if not math.isfinite(total[0]):
            return None
        if direct[0]:
            return [self.source, goal]
        chain = []
        v = int(nodes[0])
        pred = self.predecessors
        while v >= 0 and v != self.source_node:
            chain.append(v)
            v = int(pred[v])
        if v != self.source_node:
            return None
        chain.append(self.source_node)
        chain.reverse()
        out = [self.source]
        for p in self.nav.node_points[chain]:
            q = (float(p[0]), float(p[1]))
            if q != out[-1]:
                out.append(q)
        if goal != out[-1]:
            out.append(goal)
        return out
