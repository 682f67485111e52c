"""The 360 degree range sensor: what a robot's scan adds to its map.

It stands in for a laser scanner with gmapping and perfect localisation
(paper V-A: 10 m range, 0.1 m cells).

Visibility
----------
A *ray* is the 4-connected discrete segment of :mod:`flykites.comm` from the
sensor cell to one of the cells on the rim of the sensing disc (the disc
cells with a 4-neighbour outside it); the rays to all rim cells together pass
through every cell of the disc.  A cell within range is *visible* when some ray
reaches it with every cell before it on that ray free (the sensor cell
included).  Then:

* visible free cells are marked FREE;
* visible obstacle cells -- the first obstacle of an unblocked ray -- are
  marked OCCUPIED (walls are seen);
* an obstacle cell within range that touches (8-neighbourhood) a visible free
  cell is marked OCCUPIED too, so that a wall seen at a grazing angle has no
  gaps that would look like frontiers;
* everything else is UNKNOWN (-1).

Because a ray is 4-connected and only continues through free cells, a cell
marked free is joined to the sensor by a 4-connected path of free cells that
stays within about one cell of a straight line: nothing behind an
8-connected wall, or around a corner, is ever marked free.  Outside the map
counts as obstacle, unknown cells of the truth too.

Speed
-----
The rays from one cell share prefixes; merged, they form a *ray trie* (about
63,000 nodes for a 10 m disc at 0.1 m, twice the number of cells).  Listed in
depth-first order, the descendants of a node are the contiguous range
``(i, end[i])``, so "some earlier cell on my ray is an obstacle" is a single
running maximum of ``end`` over the obstacle nodes.  A scan is then a few
whole-array numpy operations on the window around the robot, with no Python
loop and no per-ray work.
"""

from functools import lru_cache
from typing import List, Sequence, Tuple

import numpy as np

from .agents.interface import MapPatch
from .comm import _walk_offsets, line_of_sight_many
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
        seq_r, seq_c = _walk_offsets(targets)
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
        self._side = 2 * radius + 1
        self._n = len(end)
        # obstacles padded by the radius: the window around any inside cell is a plain slice
        self._blocked = np.pad(truth.data != FREE, radius, mode="constant", constant_values=True)
        cell = (self.offsets[:, 0] + radius) * self._side + self.offsets[:, 1] + radius
        self._node_cell = cell.astype(np.intp)
        # the nodes of each window cell, grouped (CSR): nodes_by_cell[first_node[k]:][:node_count[k]]
        self._nodes_by_cell = np.argsort(cell, kind="stable").astype(np.intp)
        self._node_count = np.bincount(cell, minlength=self._side * self._side).astype(np.intp)
        self._first_node = (np.cumsum(self._node_count) - self._node_count).astype(np.intp)
        self._end = np.asarray(end, dtype=np.int64)
        self._canonical = canonical.ravel().astype(np.intp)
        span = np.arange(-radius, radius + 1)
        self._disc = (span[:, None] ** 2 + span[None, :] ** 2) <= radius * radius

    def visible_nodes(self, window: np.ndarray) -> np.ndarray:
        """Which trie nodes a clear ray reaches, bool (n + 1,); the last entry (cells outside the disc) is False.

        ``window``: bool (2R+1, 2R+1) obstacles around the sensor, centre = sensor cell.
        """
        n = self._n
        if window[self.radius_cells, self.radius_cells]:
            open_ = np.zeros(n + 1, dtype=bool)
            open_[0] = True
            return open_
        # The first obstacle of each branch hides its descendants; deeper obstacles lie in
        # such a range already.  A first obstacle follows a free cell on a 4-connected ray,
        # so the obstacle cells with a free 4-neighbour hold all of them.
        free = ~window
        edge = np.zeros_like(window)
        edge[1:] |= free[:-1]
        edge[:-1] |= free[1:]
        edge[:, 1:] |= free[:, :-1]
        edge[:, :-1] |= free[:, 1:]
        edge &= window
        cells = np.flatnonzero(edge)
        counts = self._node_count[cells]
        total = int(counts.sum())
        # concatenate the node lists of those cells, then restore depth-first order
        shift = np.repeat(self._first_node[cells] - (np.cumsum(counts) - counts), counts)
        idx = np.sort(self._nodes_by_cell[shift + np.arange(total)])
        ends = self._end[idx]
        # a range not inside an earlier one (laminar ranges, depth-first order) is outermost
        outer = np.ones(len(idx), dtype=bool)
        if len(idx) > 1:
            outer[1:] = idx[1:] >= np.maximum.accumulate(ends)[:-1]
        starts, stops = idx[outer] + 1, ends[outer]
        # alternate open / hidden runs: [0, s0) open, [s0, t0) hidden, [t0, s1) open, ...
        bounds = np.empty(2 * len(starts) + 2, dtype=np.int64)
        bounds[0] = 0
        bounds[1:-1:2] = starts
        bounds[2:-1:2] = stops
        bounds[-1] = n
        runs = np.zeros(len(bounds), dtype=bool)
        runs[0:-1:2] = True
        lengths = np.empty(len(bounds), dtype=np.int64)
        lengths[:-1] = np.diff(bounds)
        lengths[-1] = 1                       # the sentinel node for cells outside the disc
        return np.repeat(runs, lengths)

    def scan(self, xy: Point) -> MapPatch:
        """The cells seen from world point ``xy`` (metres), as a window of the grid.

        The patch covers the sensing disc's bounding square clipped to the map;
        values FREE / OCCUPIED / UNKNOWN as in the module docstring.  A sensor
        outside the map sees nothing.
        """
        r, c = self.truth.cell_of(xy)
        radius, side = self.radius_cells, self._side
        h, w = self.truth.shape
        r0, r1 = max(r - radius, 0), min(r + radius + 1, h)
        c0, c1 = max(c - radius, 0), min(c + radius + 1, w)
        if not self.truth.inside((r, c)):
            return MapPatch(r0, c0, np.full((max(r1 - r0, 0), max(c1 - c0, 0)), UNKNOWN, dtype=np.int8))
        window = self._blocked[r:r + side, c:c + side]   # padded coordinates: (r, c) is the centre
        seen = self.visible_nodes(window).take(self._canonical).reshape(side, side)
        # obstacle cells next to a visible free cell: the wall's face, even at grazing angles
        free_seen = seen & ~window
        near = free_seen.copy()
        near[1:] |= free_seen[:-1]
        near[:-1] |= free_seen[1:]
        grown = near.copy()
        grown[:, 1:] |= near[:, :-1]
        grown[:, :-1] |= near[:, 1:]
        seen |= grown & window & self._disc
        # -1 where unseen, else 0 (free) or 100 (obstacle), in int8 arithmetic
        values = seen.view(np.int8) * (window.view(np.int8) * np.int8(OCCUPIED) + np.int8(1)) - np.int8(1)
        a, b = r0 - (r - radius), c0 - (c - radius)
        return MapPatch(r0, c0, values[a:a + (r1 - r0), b:b + (c1 - c0)])


def visible_from(truth: Grid, xy: Point, points: Sequence[Point], range_m: float) -> np.ndarray:
    """Which world points (metres, (n, 2)) a sensor at ``xy`` sees, bool (n,).

    Seen means within ``range_m`` (Euclidean, metres) and
    :func:`flykites.comm.line_of_sight` between the two cells on the truth
    (both cells free).  Used to detect task locations.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    near = np.hypot(pts[:, 0] - xy[0], pts[:, 1] - xy[1]) <= range_m
    out = np.zeros(len(pts), dtype=bool)
    idx = np.flatnonzero(near)
    if len(idx):
        res, (ox, oy) = truth.resolution, truth.origin
        cells = np.stack([np.floor((pts[idx, 1] - oy) / res), np.floor((pts[idx, 0] - ox) / res)],
                         axis=1).astype(np.int64)
        src = np.asarray(truth.cell_of(xy), dtype=np.int64)
        out[idx] = line_of_sight_many(truth.data != FREE, np.broadcast_to(src, cells.shape), cells)
    return out
