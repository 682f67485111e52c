"""The 360 degree range sensor: what a robot's scan adds to its map.

It stands in for a laser scanner with gmapping and perfect localisation
(paper V-A: 10 m range, 0.1 m cells).

Visibility
----------
A *ray* is the 4-connected discrete segment of :mod:`flykites.comm` from the
sensor cell to one of the cells on the rim of the sensing disc (the disc cells
with a 4-neighbour outside it); the rays to all rim cells together pass
through every cell of the disc.  Each cell is judged on its own ray: of the
rays through it, the one passing closest to the cell's centre.  A cell within
range is *visible* when every cell before it on its ray is free (the sensor
cell included).  Then:

* visible free cells are marked FREE;
* visible obstacle cells -- the first obstacle on a clear ray -- are marked
  OCCUPIED (walls are seen);
* an obstacle cell within range that touches (8-neighbourhood) a visible free
  cell is marked OCCUPIED too, so that a wall seen at a grazing angle has no
  gaps that would look like frontiers;
* everything else is UNKNOWN (-1).

A ray is 4-connected and the part of it before a visible cell is free, so a
cell marked free is joined to the sensor by a 4-connected path of free cells
that stays within 1.4 cells of the straight segment between the two cell
centres (measured for 10 m at 0.1 m): nothing behind an 8-connected wall or
around a corner is marked free, and an open disc is seen without holes.
Outside the map counts as obstacle, and so do unknown cells of the truth.

Speed
-----
The rays from one cell share prefixes; merged, they form a *ray trie* (about
63,000 nodes for a 10 m disc at 0.1 m, twice the number of cells), built once
per radius.  Listed in depth-first order, the descendants of a node are the
contiguous range ``(i, end[i])``.  The nodes hidden by obstacles are the union
of the ranges of the obstacle nodes; only obstacle cells with a free neighbour
(found once for the whole map) can start such a range, and the outermost
ranges follow from one running maximum over those few hundred nodes.  A scan
is then a handful of numpy operations on the window around the robot, with no
Python loop and no per-ray work.
"""

from functools import lru_cache
from typing import List, Sequence, Tuple

import numpy as np
from scipy import ndimage

from .agents.interface import MapPatch
from .comm import segment_offsets, line_of_sight_many
from .grid import FREE, OCCUPIED, UNKNOWN, Grid, Point


@lru_cache(maxsize=8)
def ray_trie(radius_cells: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ray trie of a disc of ``radius_cells`` (see the module docstring).

    Returns ``(offsets, parent, end, canonical)``; nodes are in depth-first order
    with the root (the sensor cell) first:

    * ``offsets``: int (n, 2) [drow, dcol] of each node's cell;
    * ``parent``: int (n,) index of the previous node on the ray (-1 for the root);
    * ``end``: int (n,) one past the last descendant, so that the descendants of
      node ``i`` are exactly ``i+1 .. end[i]-1``;
    * ``canonical``: int (2R+1, 2R+1), for each cell of the disc's bounding
      square (row-major, offset -R first) the node that decides its visibility,
      i.e. the cell on the ray passing closest to the cell's centre; ``n`` (one
      past the last node) for cells outside the disc.

    The arrays are read-only and cached: the trie depends on the radius only.
    """
    radius = int(radius_cells)
    if radius < 0:
        raise ValueError(f"radius_cells must be >= 0, got {radius_cells!r}")
    r2 = radius * radius
    span = np.arange(-radius, radius + 1)
    dr, dc = [g.ravel() for g in np.meshgrid(span, span, indexing="ij")]

    def in_disc(r: np.ndarray, c: np.ndarray) -> np.ndarray:
        return r * r + c * c <= r2

    disc = in_disc(dr, dc)
    rim = disc & ~(in_disc(dr + 1, dc) & in_disc(dr - 1, dc) & in_disc(dr, dc + 1) & in_disc(dr, dc - 1))
    targets = np.stack([dr[rim], dc[rim]], axis=1)
    targets = targets[np.argsort(np.arctan2(targets[:, 0], targets[:, 1]), kind="stable")]
    if len(targets):
        seq_r, seq_c = segment_offsets(targets)
    else:
        seq_r = seq_c = np.zeros((0, 1))

    # insert every ray into a trie keyed by (parent node, cell); for each cell remember
    # the node on the ray that passes closest to the cell's centre
    index = {}
    cells: List[Tuple[int, int]] = [(0, 0)]
    parents: List[int] = [-1]
    children: List[List[int]] = [[]]
    best = {(0, 0): (0.0, 0)}
    for (tr, tc), rows, cols in zip(targets.tolist(), seq_r.astype(np.int64).tolist(),
                                    seq_c.astype(np.int64).tolist()):
        norm = float(np.hypot(tr, tc))
        node, last = 0, (0, 0)
        for cell in zip(rows, cols):
            if cell == last:
                continue
            last = cell
            if cell[0] * cell[0] + cell[1] * cell[1] > r2:
                break
            child = index.get((node, cell))
            if child is None:
                child = len(cells)
                index[(node, cell)] = child
                cells.append(cell)
                parents.append(node)
                children.append([])
                children[node].append(child)
            node = child
            miss = abs(tr * cell[1] - tc * cell[0]) / norm
            if cell not in best or miss < best[cell][0]:
                best[cell] = (miss, node)

    # depth-first order and subtree ends
    order: List[int] = []
    stack = [0]
    while stack:
        node = stack.pop()
        order.append(node)
        stack.extend(reversed(children[node]))
    order_arr = np.asarray(order, dtype=np.int64)
    n = len(order_arr)
    rank = np.empty(n, dtype=np.int64)
    rank[order_arr] = np.arange(n)
    parent_old = np.asarray(parents, dtype=np.int64)
    size = np.ones(n, dtype=np.int64)
    for node in order[::-1]:
        if parent_old[node] >= 0:
            size[parent_old[node]] += size[node]
    offsets = np.asarray(cells, dtype=np.int64)[order_arr]
    parent = np.where(parent_old[order_arr] >= 0, rank[np.maximum(parent_old[order_arr], 0)], -1)
    end = np.arange(n) + size[order_arr]
    canonical = np.full((2 * radius + 1, 2 * radius + 1), n, dtype=np.int64)
    for (r, c), (_, node) in best.items():
        canonical[r + radius, c + radius] = rank[node]
    for arr in (offsets, parent, end, canonical):
        arr.setflags(write=False)
    return offsets, parent, end, canonical


class RangeSensor:
    """A 360 degree range sensor on a ground-truth grid (paper V-A: 10 m).

    Args:
        truth: the ground truth; cells other than FREE block the view.
        range_m: sensing range in metres; a cell is within range when its centre
            is at most ``range_m`` from the centre of the sensor cell.
    """

    def __init__(self, truth: Grid, range_m: float = 10.0) -> None:
        if not range_m > 0:
            raise ValueError(f"range_m must be > 0, got {range_m!r}")
        self.truth = truth
        self.range_m = float(range_m)
        self.radius_cells = int(np.floor(self.range_m / truth.resolution + 1e-9))
        radius = self.radius_cells
        self.offsets, self.parent, end, canonical = ray_trie(radius)
        self._n = len(end)
        # The window is the disc's square plus a one-cell frame, so every disc cell has its
        # 8 neighbours in it; the map is padded with obstacles so a window is a plain slice.
        self._half = radius + 1
        side = self._side = 2 * self._half + 1
        blocked = np.pad(truth.data != FREE, self._half, mode="constant", constant_values=True)
        free = ~blocked
        near_free = ndimage.binary_dilation(free, structure=np.ones((3, 3), dtype=bool))
        self._blocked = blocked
        # obstacle cells with a free 8-neighbour: they hold every first obstacle of a ray
        # (rays are 4-connected) and every wall face; static, so found once
        self._edge = near_free & blocked
        cell = (self.offsets[:, 0] + self._half) * side + self.offsets[:, 1] + self._half
        # the nodes of each window cell (CSR): nodes_by_cell[first_node[k]:][:node_count[k]]
        self._nodes_by_cell = np.argsort(cell, kind="stable").astype(np.intp)
        self._node_count = np.bincount(cell, minlength=side * side).astype(np.intp)
        self._first_node = (np.cumsum(self._node_count) - self._node_count).astype(np.intp)
        self._end = np.asarray(end, dtype=np.int64)
        framed = np.full((side, side), self._n, dtype=np.intp)
        framed[1:-1, 1:-1] = canonical
        self._canonical = framed.ravel()
        span = np.arange(-self._half, self._half + 1)
        self._disc = ((span[:, None] ** 2 + span[None, :] ** 2) <= radius * radius).ravel()
        self._neighbours = np.array([-side - 1, -side, -side + 1, -1, 1, side - 1, side, side + 1],
                                    dtype=np.intp)

    def _open_nodes(self, edge_cells: np.ndarray) -> np.ndarray:
        """Which trie nodes a clear ray reaches, bool (n + 1,); the last entry is False.

        ``edge_cells``: flat window indices of the obstacle cells with a free
        neighbour.  The first obstacle of each branch hides its descendants, and
        deeper obstacles lie in such a range already, so these cells' nodes suffice.
        """
        n = self._n
        counts = self._node_count[edge_cells]
        # concatenate the node lists of the edge cells, then restore depth-first order
        shift = np.repeat(self._first_node[edge_cells] - (np.cumsum(counts) - counts), counts)
        idx = np.sort(self._nodes_by_cell[shift + np.arange(int(counts.sum()))])
        ends = self._end[idx]
        # a range not inside an earlier one (ranges are laminar) is outermost
        outer = np.ones(len(idx), dtype=bool)
        if len(idx) > 1:
            outer[1:] = idx[1:] >= np.maximum.accumulate(ends)[:-1]
        # alternate open / hidden runs: [0, i0] open, (i0, end0) hidden, [end0, i1] open, ...
        bounds = np.empty(2 * int(outer.sum()) + 2, dtype=np.int64)
        bounds[0] = 0
        bounds[1:-1:2] = idx[outer] + 1
        bounds[2:-1:2] = ends[outer]
        bounds[-1] = n
        runs = np.zeros(len(bounds), dtype=bool)
        runs[0:-1:2] = True
        lengths = np.empty(len(bounds), dtype=np.int64)
        lengths[:-1] = np.diff(bounds)
        lengths[-1] = 1                       # the sentinel node of cells outside the disc
        return np.repeat(runs, lengths)

    def scan(self, xy: Point) -> MapPatch:
        """The cells seen from world point ``xy`` (metres), as a window of the grid.

        The patch covers the sensing disc's bounding square clipped to the map;
        values FREE / OCCUPIED / UNKNOWN as in the module docstring.  A sensor
        outside the map sees nothing.
        """
        r, c = self.truth.cell_of(xy)
        radius, half, side = self.radius_cells, self._half, self._side
        h, w = self.truth.shape
        r0, r1 = max(r - radius, 0), min(r + radius + 1, h)
        c0, c1 = max(c - radius, 0), min(c + radius + 1, w)
        if not self.truth.inside((r, c)):
            return MapPatch(r0, c0, np.full((max(r1 - r0, 0), max(c1 - c0, 0)), UNKNOWN, dtype=np.int8))
        # in padded coordinates the window starting at (r, c) is centred on the sensor
        window = self._blocked[r:r + side, c:c + side].ravel()
        centre = half * side + half
        if window[centre]:
            seen = np.zeros(side * side, dtype=bool)   # inside an obstacle: sees only that
            seen[centre] = True
        else:
            edge = np.flatnonzero(self._edge[r:r + side, c:c + side])
            edge = edge[self._disc[edge]]
            seen = self._open_nodes(edge).take(self._canonical)
            # wall faces: edge cells with a visible free 8-neighbour, even at grazing angles
            around = edge[:, None] + self._neighbours
            face = (seen.take(around) & ~window.take(around)).any(axis=1)
            seen[edge[face]] = True
        # -1 where unseen, else 0 (free) or 100 (obstacle), in int8 arithmetic
        values = seen.view(np.int8) * (window.view(np.int8) * np.int8(OCCUPIED) + np.int8(1)) - np.int8(1)
        values = values.reshape(side, side)
        a, b = r0 - (r - half), c0 - (c - half)
        return MapPatch(r0, c0, values[a:a + (r1 - r0), b:b + (c1 - c0)])


    def sees(self, xy: Point, points: Sequence[Point]) -> np.ndarray:
        """:func:`visible_from` with this sensor's truth and range, reusing its obstacle map."""
        return _visible(self.truth, self._blocked, self._half, xy, points, self.range_m)


def visible_from(truth: Grid, xy: Point, points: Sequence[Point], range_m: float) -> np.ndarray:
    """Which world points (metres, (n, 2)) a sensor at ``xy`` sees, bool (n,).

    Seen means within ``range_m`` (Euclidean, metres) and
    :func:`flykites.comm.line_of_sight` between the two cells on the truth
    (both cells free).  Used to detect task locations.
    """
    return _visible(truth, truth.data != FREE, 0, xy, points, range_m)


def _visible(truth: Grid, blocked: np.ndarray, pad: int, xy: Point, points: Sequence[Point],
             range_m: float) -> np.ndarray:
    """:func:`visible_from` on ``blocked``, the truth's obstacles padded by ``pad`` cells."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    out = np.hypot(pts[:, 0] - xy[0], pts[:, 1] - xy[1]) <= range_m
    idx = np.flatnonzero(out)
    if len(idx):
        res, (ox, oy) = truth.resolution, truth.origin
        cells = np.stack([np.floor((pts[idx, 1] - oy) / res), np.floor((pts[idx, 0] - ox) / res)],
                         axis=1).astype(np.int64)
        h, w = truth.shape
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
        src = np.asarray(truth.cell_of(xy), dtype=np.int64)
        if not truth.inside((int(src[0]), int(src[1]))):
            inside[:] = False
        out[idx] = inside & line_of_sight_many(blocked, np.broadcast_to(src + pad, cells.shape),
                                                cells + pad)
    return out
