"""Deterministic generators of the project's two worlds and a Stage worldfile writer.

* :func:`generate_cave` -- a subterranean cave like the paper's (V-A: 65 m x 57 m,
  about 1903 m^2 of free space): a tree of branching tunnels 1.2-3 m wide grown
  from the bottom-left corner, a few chambers, dead ends and a few loops, with
  rough walls.
* :func:`generate_emporium` -- a shopping building like the paper's (60 m x 50 m,
  about 1737 m^2 free): a grid of corridors between blocks of shops, each shop
  with a door of at least 1 m, a few large halls with shelves.

``scale`` multiplies both dimensions; the free area grows with ``scale**2``
while tunnel, corridor and room sizes stay the same (more of them, not wider).
Both return one region that a 0.3 m robot can traverse everywhere.
"""

import os
from typing import List, Optional, Sequence, Tuple

import numpy as np
from scipy import ndimage

from ..grid import FREE, OCCUPIED, Grid
from . import raster

Point = Tuple[float, float]
RES = 0.1                 # generated grids use the paper's 0.1 m cells
ROBOT_RADIUS_M = 0.15

CAVE_SIZE_M = (65.0, 57.0)
CAVE_FREE_M2 = 1900.0
EMPORIUM_SIZE_M = (60.0, 50.0)
EMPORIUM_FREE_M2 = 1700.0


# ----------------------------------------------------------------------------- cave

MIN_SCALE, MAX_SCALE = 0.2, 5.0    # 13 m to 325 m across: smaller holds no tunnel system, larger no memory


def check_scale(scale: float) -> None:
    """Raise ValueError unless ``MIN_SCALE <= scale <= MAX_SCALE``."""
    if not MIN_SCALE <= scale <= MAX_SCALE:
        raise ValueError(f"scale must be in [{MIN_SCALE:g}, {MAX_SCALE:g}], got {scale!r}")


def generate_cave(seed: int, scale: float = 1.0) -> Tuple[Grid, Point]:
    """A cave of about (65 x 57) * scale metres and 1900 * scale^2 m^2 of free space.

    Tunnels are capsules (segments swept by a disc) of 1.2-3 m width grown as a
    random tree from the bottom-left; each new segment keeps at least ~1.2 m of
    rock to the tunnels it does not join.  Some nodes get chambers, and a few
    short segments close loops between branches.  Wall roughness comes from a
    smooth noise field added to the tunnel radius.

    Returns:
        (grid, start): a FREE/OCCUPIED grid at 0.1 m with origin (0, 0), and the
        start (x, y) in metres near the bottom-left corner.
    """
    check_scale(scale)
    rng = np.random.default_rng(seed)
    width_m, height_m = CAVE_SIZE_M[0] * scale, CAVE_SIZE_M[1] * scale
    target = CAVE_FREE_M2 * scale * scale
    shape = (int(round(height_m / RES)), int(round(width_m / RES)))
    free = np.zeros(shape, dtype=bool)
    rough = _smooth_noise(rng, shape, sigma_cells=8.0) * 0.3   # +-0.3 m of wall roughness
    margin = 1.5

    start = (2.5, 2.5)
    tunnels = _Tunnels(start, 1.6)
    area = _carve_disc(free, start, 1.6, rough)
    wall = 1.0               # metres of rock kept between tunnels that do not join
    min_angle = np.radians(50.0)
    degree = [0]
    weights = _grow_weights(degree)
    fails = 0
    while area < target and fails < 2500:
        fails += 1
        # Prefer tips and lightly branched nodes so tunnels grow long and branch.
        cum = np.cumsum(weights[:len(degree)])
        k = int(np.searchsorted(cum, rng.random() * cum[-1], side="right"))
        a = tunnels.nodes[k]
        # Widths drift along a tunnel rather than jumping: 1.2-3 m overall.
        radius = float(np.clip(min(tunnels.node_radius[k], 1.5) + rng.normal(0.0, 0.25), 0.55, 1.25))
        length = float(rng.uniform(3.5, 8.0))
        angle = float(rng.uniform(0.0, 2.0 * np.pi))
        b = (a[0] + length * np.cos(angle), a[1] + length * np.sin(angle))
        if not (margin + radius <= b[0] <= width_m - margin - radius
                and margin + radius <= b[1] <= height_m - margin - radius):
            continue
        if free[int(b[1] / RES), int(b[0] / RES)]:
            continue  # ends inside another tunnel: the full test below would fail too
        if not tunnels.clear(k, b, radius, wall, min_angle):
            continue
        fails = 0
        b_radius = radius
        if rng.random() < 0.12:
            big = float(rng.uniform(2.0, 3.2))
            if tunnels.disc_clear(k, b, big, wall):
                b_radius = big
        j = tunnels.add_node(b, b_radius)
        tunnels.add_segment(k, j, radius)
        degree[k] += 1
        degree.append(1)
        weights = _grow_weights(degree)
        area += _carve_capsule(free, a, b, radius, rough)
        if b_radius > radius:
            area += _carve_chamber(free, rng, b, b_radius, rough)

    # A few loops: join nodes of distant branches that lie close together.
    n_loops = int(round(5 * scale * scale))
    pts = np.asarray(tunnels.nodes)
    made = 0
    for i in rng.permutation(len(pts)):
        if made >= n_loops:
            break
        d = np.hypot(pts[:, 0] - pts[i, 0], pts[:, 1] - pts[i, 1])
        for j in np.argsort(d):
            if j == i or not 4.0 <= d[j] <= 10.0:
                continue
            if _tree_hops(tunnels, int(i), int(j)) < 8:
                continue  # joining close relatives makes a blob, not a loop
            radius = float(rng.uniform(0.6, 1.0))
            if tunnels.clear(int(i), tunnels.nodes[j], radius, wall, min_angle, j=int(j)):
                tunnels.add_segment(int(i), int(j), radius)
                _carve_capsule(free, tunnels.nodes[i], tunnels.nodes[j], radius, rough)
                made += 1
                break

    # Saturated before the target: widen every tunnel a cell at a time (thin rock
    # between tunnels is >= 1.0 m, so a few cells never merge them).
    inner = np.zeros_like(free)
    m = int(margin / RES)
    inner[m:-m, m:-m] = True
    while free.sum() * RES * RES < 0.98 * target:
        wider = ndimage.binary_dilation(free, structure=raster.EIGHT) & inner
        if wider.sum() == free.sum():
            break            # the whole inner area is free: a tiny scale cannot hold the target
        free = wider
    free = _keep_reachable(free, start)
    return _to_grid(free), _start_near(free, start)


def _grow_weights(degree: List[int]) -> np.ndarray:
    """Growth preference of each node: tips and lightly branched nodes first."""
    deg = np.asarray(degree)
    return np.where(deg <= 1, 3.0, np.where(deg == 2, 1.0, 0.1))


def _smooth_noise(rng: np.random.Generator, shape: Tuple[int, int], sigma_cells: float) -> np.ndarray:
    """Gaussian-filtered white noise scaled to [-1, 1]."""
    field = ndimage.gaussian_filter(rng.standard_normal(shape), sigma_cells, mode="wrap")
    peak = np.abs(field).max()
    return field / peak if peak > 0 else field


def _window(shape: Tuple[int, int], lo: Point, hi: Point) -> Tuple[slice, slice, np.ndarray, np.ndarray]:
    """Row/col slices covering the metre box [lo, hi] and the cell centres inside it."""
    c0 = max(0, int(np.floor(lo[0] / RES)))
    c1 = min(shape[1], int(np.ceil(hi[0] / RES)) + 1)
    r0 = max(0, int(np.floor(lo[1] / RES)))
    r1 = min(shape[0], int(np.ceil(hi[1] / RES)) + 1)
    ys, xs = np.mgrid[r0:r1, c0:c1]
    return slice(r0, r1), slice(c0, c1), (xs + 0.5) * RES, (ys + 0.5) * RES


def _carve_capsule(free: np.ndarray, a: Point, b: Point, radius: float, rough: np.ndarray) -> float:
    """Carve the capsule a-b of ``radius`` (m) into ``free``; returns the new free area (m^2)."""
    pad = radius + 0.5
    rs, cs, x, y = _window(free.shape, (min(a[0], b[0]) - pad, min(a[1], b[1]) - pad),
                           (max(a[0], b[0]) + pad, max(a[1], b[1]) + pad))
    d = _point_segment_distance(x, y, a, b)
    new = (d <= radius + rough[rs, cs]) & ~free[rs, cs]
    free[rs, cs] |= new
    return float(new.sum()) * RES * RES


def _carve_disc(free: np.ndarray, c: Point, radius: float, rough: np.ndarray) -> float:
    return _carve_capsule(free, c, c, radius, rough)


def _carve_chamber(free: np.ndarray, rng: np.random.Generator, c: Point, radius: float,
                   rough: np.ndarray) -> float:
    """An irregular chamber: a disc and two smaller overlapping discs; returns new area."""
    area = _carve_disc(free, c, radius * 0.85, rough)
    for _ in range(2):
        ang = rng.uniform(0, 2 * np.pi)
        off = radius * 0.35
        area += _carve_disc(free, (c[0] + off * np.cos(ang), c[1] + off * np.sin(ang)),
                            radius * 0.6, rough)
    return area


def _point_segment_distance(x: np.ndarray, y: np.ndarray, a: Point, b: Point) -> np.ndarray:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    L2 = dx * dx + dy * dy
    if L2 == 0:
        return np.hypot(x - ax, y - ay)
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / L2, 0.0, 1.0)
    return np.hypot(x - (ax + t * dx), y - (ay + t * dy))


class _Tunnels:
    """Tunnel skeleton: nodes (with disc radii) and segments (with radii), in metres.

    Coordinates live in growing numpy buffers so the clearance tests stay vectorised.
    """

    def __init__(self, start: Point, radius: float) -> None:
        self.nodes: List[Point] = []
        self.node_radius: List[float] = []
        self.neighbours: List[List[int]] = []
        self._xy = np.zeros((64, 2))
        self._nr = np.zeros(64)
        self._seg = np.zeros((64, 2), dtype=np.int64)
        self._sr = np.zeros(64)
        self.n_seg = 0
        self.add_node(start, radius)

    def add_node(self, p: Point, radius: float) -> int:
        n = len(self.nodes)
        if n == len(self._nr):
            self._xy = np.concatenate([self._xy, np.zeros_like(self._xy)])
            self._nr = np.concatenate([self._nr, np.zeros_like(self._nr)])
        self._xy[n] = p
        self._nr[n] = radius
        self.nodes.append((float(p[0]), float(p[1])))
        self.node_radius.append(float(radius))
        self.neighbours.append([])
        return n

    def add_segment(self, i: int, j: int, radius: float) -> None:
        if self.n_seg == len(self._sr):
            self._seg = np.concatenate([self._seg, np.zeros_like(self._seg)])
            self._sr = np.concatenate([self._sr, np.zeros_like(self._sr)])
        self._seg[self.n_seg] = (i, j)
        self._sr[self.n_seg] = radius
        self.n_seg += 1
        self.neighbours[i].append(j)
        self.neighbours[j].append(i)

    def degree(self, i: int) -> int:
        return len(self.neighbours[i])

    def clear(self, i: int, b: Point, radius: float, wall: float, min_angle: float,
              j: Optional[int] = None) -> bool:
        """Can a tunnel of ``radius`` go from node ``i`` to point ``b`` (or node ``j``)
        keeping ``wall`` metres of rock to every tunnel it does not join, and leaving
        its end nodes at least ``min_angle`` away from their other tunnels?"""
        a = self.nodes[i]
        ends = [i] if j is None else [i, j]
        for e in ends:
            other = b if e == i else a
            here = self.nodes[e]
            ang = np.arctan2(other[1] - here[1], other[0] - here[0])
            for o in self.neighbours[e]:
                d = np.arctan2(self.nodes[o][1] - here[1], self.nodes[o][0] - here[0])
                if abs((ang - d + np.pi) % (2 * np.pi) - np.pi) < min_angle:
                    return False
        length = float(np.hypot(b[0] - a[0], b[1] - a[1]))
        t = np.linspace(0.0, 1.0, max(2, int(length / 0.3) + 1))
        pts = np.stack([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], axis=1)
        keep = np.hypot(pts[:, 0] - a[0], pts[:, 1] - a[1]) > self.node_radius[i] + 0.2
        if j is not None:
            keep &= np.hypot(pts[:, 0] - b[0], pts[:, 1] - b[1]) > self.node_radius[j] + 0.2
        pts = pts[keep]
        if pts.size == 0:
            return True
        n = len(self.nodes)
        xy, nr = self._xy[:n], self._nr[:n]
        # Cheap bound first: only tunnels whose node lies near the new segment matter.
        reach = radius + wall + 1.5 + 8.0   # 8 m bounds segment length and chamber radius
        mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
        near = np.hypot(xy[:, 0] - mid[0], xy[:, 1] - mid[1]) < reach + length / 2
        near[ends] = False
        idx = np.nonzero(near)[0]
        if idx.size:
            dn = np.hypot(pts[:, None, 0] - xy[None, idx, 0], pts[:, None, 1] - xy[None, idx, 1])
            if np.any(dn < radius + nr[None, idx] + wall):
                return False
        if self.n_seg == 0:
            return True
        seg = self._seg[:self.n_seg]
        smask = (near[seg[:, 0]] | near[seg[:, 1]])
        for e in ends:
            smask &= (seg[:, 0] != e) & (seg[:, 1] != e)
        if not smask.any():
            return True
        d = _points_segments_distance(pts, xy[seg[smask, 0]], xy[seg[smask, 1]])
        return not np.any(d < radius + self._sr[:self.n_seg][smask][None, :] + wall)

    def disc_clear(self, parent: int, c: Point, radius: float, wall: float) -> bool:
        """Can node ``c`` (child of ``parent``) be a chamber of ``radius``?"""
        n = len(self.nodes)
        xy, nr = self._xy[:n], self._nr[:n]
        mask = np.ones(n, dtype=bool)
        mask[parent] = False
        dn = np.hypot(c[0] - xy[mask, 0], c[1] - xy[mask, 1])
        if np.any(dn < radius + nr[mask] + wall):
            return False
        if self.n_seg == 0:
            return True
        seg = self._seg[:self.n_seg]
        smask = (seg[:, 0] != parent) & (seg[:, 1] != parent)
        if not smask.any():
            return True
        d = _points_segments_distance(np.array([c]), xy[seg[smask, 0]], xy[seg[smask, 1]])
        return not np.any(d < radius + self._sr[:self.n_seg][smask][None, :] + wall)


def _points_segments_distance(pts: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Distances, shape (k, m), from points (k, 2) to segments A[m]-B[m]."""
    d = B - A
    L2 = np.maximum((d * d).sum(axis=1), 1e-12)
    rel = pts[:, None, :] - A[None, :, :]
    t = np.clip((rel * d[None]).sum(axis=2) / L2[None], 0.0, 1.0)
    closest = A[None] + t[..., None] * d[None]
    return np.hypot(pts[:, None, 0] - closest[..., 0], pts[:, None, 1] - closest[..., 1])


def _tree_hops(tunnels: "_Tunnels", i: int, j: int) -> int:
    """Number of segments between nodes i and j along the tunnels (10**6 if not linked)."""
    frontier, seen, hops = [i], {i}, 0
    while frontier:
        if j in seen:
            return hops
        hops += 1
        nxt = []
        for u in frontier:
            for v in tunnels.neighbours[u]:
                if v not in seen:
                    seen.add(v)
                    nxt.append(v)
        frontier = nxt
    return 10 ** 6


def _keep_reachable(free: np.ndarray, start: Point) -> np.ndarray:
    """The free space a 0.3 m robot reaches from ``start``; everything else becomes rock."""
    cell = (int(start[1] / RES), int(start[0] / RES))
    reach = raster.reachable_free(free, RES, ROBOT_RADIUS_M, cell)
    if not reach.any():
        raise RuntimeError("generator produced no traversable start")
    return reach


def _to_grid(free: np.ndarray) -> Grid:
    return Grid(np.where(free, FREE, OCCUPIED).astype(np.int8), RES, (0.0, 0.0))


def _start_near(free: np.ndarray, point: Point) -> Point:
    """Centre of the free cell with >= 0.2 m clearance nearest to ``point``."""
    clear = raster.clearance_m(free, RES) >= ROBOT_RADIUS_M + 0.05
    cell = raster.nearest_true(clear, (int(point[1] / RES), int(point[0] / RES)))
    assert cell is not None
    return (round((cell[1] + 0.5) * RES, 6), round((cell[0] + 0.5) * RES, 6))


# ----------------------------------------------------------------------------- emporium

def generate_emporium(seed: int, scale: float = 1.0) -> Tuple[Grid, Point]:
    """An emporium of about (60 x 50) * scale metres and 1700 * scale^2 m^2 free.

    Full-length corridors (2.4-3.2 m wide) cut the building into blocks two
    shops deep, so every shop (3.5-6.5 m wide, 0.2 m walls, a display island in
    the middle) opens onto a corridor through a door of 1.0-1.6 m; some shops
    also have a door into a neighbour.  A few blocks are halls with rows of shelves.  Shops chosen at
    random are then closed up (service areas, solid) while every remaining room
    stays reachable, until the free area drops to the target.

    Returns:
        (grid, start): FREE/OCCUPIED grid at 0.1 m with origin (0, 0), and the
        start (x, y) in metres near the bottom-left corner.
    """
    check_scale(scale)
    rng = np.random.default_rng(seed)
    W = int(round(EMPORIUM_SIZE_M[0] * scale / RES))
    H = int(round(EMPORIUM_SIZE_M[1] * scale / RES))
    target = EMPORIUM_FREE_M2 * scale * scale
    wall = 2                 # cells (0.2 m) between rooms
    outer = 4                # cells (0.4 m) outer wall
    occ = np.ones((H, W), dtype=bool)
    room_id = np.full((H, W), -1, dtype=np.int64)   # -1: corridor or wall

    xs_blocks, xs_corr = _cuts(rng, outer, W - outer, block=(120, 220), corridor=(24, 32))
    ys_blocks, ys_corr = _cuts(rng, outer, H - outer, block=(90, 130), corridor=(24, 32))
    for (x0, x1) in xs_corr:
        occ[outer:H - outer, x0:x1] = False
    for (y0, y1) in ys_corr:
        occ[y0:y1, outer:W - outer] = False
    n_blocks = len(xs_blocks) * len(ys_blocks)
    n_halls = max(1, int(round(2 * scale * scale)))
    halls = set(rng.choice(n_blocks, size=min(n_halls, n_blocks), replace=False).tolist())
    rooms: List[Tuple[int, int, int, int]] = []   # (r0, r1, c0, c1) interiors, half-open
    is_hall: List[bool] = []
    b = 0
    for (by0, by1) in ys_blocks:
        for (bx0, bx1) in xs_blocks:
            if b in halls:
                new_rooms = [_hall(occ, rng, by0, by1, bx0, bx1, wall)]
            else:
                new_rooms = _shops(occ, rng, by0, by1, bx0, bx1, wall)
            for room in new_rooms:
                r0, r1, c0, c1 = room
                room_id[r0:r1, c0:c1] = len(rooms)
                rooms.append(room)
                is_hall.append(b in halls)
            b += 1
    # Doors: every room onto a corridor (or, failing that, a neighbour), some a second one.
    doors: List[Tuple[int, int, Tuple[slice, slice]]] = []   # (room, other or -1, cells)
    for k, room in enumerate(rooms):
        door = _try_door(occ, rng, room, wall, room_id, want_corridor=True)
        if door is None:
            door = _try_door(occ, rng, room, wall, room_id, want_corridor=False)
        if door is not None:
            doors.append((k, door[0], door[1]))
        if rng.random() < (0.9 if is_hall[k] else 0.3):
            door = _try_door(occ, rng, room, wall, room_id, want_corridor=bool(is_hall[k]))
            if door is not None:
                doors.append((k, door[0], door[1]))
    occ[:outer, :] = occ[-outer:, :] = True
    occ[:, :outer] = occ[:, -outer:] = True

    start = _start_near(~occ, (0.0, 0.0))
    start_room = int(room_id[int(start[1] / RES), int(start[0] / RES)])
    free = _keep_reachable(~occ, start)
    area = free.sum() * RES * RES
    open_rooms = _rooms_reached(doors, set(range(len(rooms))))
    for k in rng.permutation(len(rooms)):
        if area <= target:
            break
        k = int(k)
        if is_hall[k] or k == start_room or not _rooms_connected(doors, open_rooms - {k}):
            continue
        open_rooms.discard(k)
        r0, r1, c0, c1 = rooms[k]
        free[r0:r1, c0:c1] = False
        for a, o, cells in doors:
            if k in (a, o):
                free[cells] = False
        area = free.sum() * RES * RES
    free = _keep_reachable(free, start)
    return _to_grid(free), start


def _rooms_connected(doors: Sequence[Tuple[int, int, Tuple[slice, slice]]], rooms: set) -> bool:
    """True if every room in ``rooms`` reaches the corridors (-1) through open rooms' doors."""
    return rooms <= _rooms_reached(doors, rooms)


def _rooms_reached(doors: Sequence[Tuple[int, int, Tuple[slice, slice]]], rooms: set) -> set:
    """The rooms of ``rooms`` that reach the corridors (-1) through doors of rooms in ``rooms``."""
    adj: dict = {}
    for a, o, _ in doors:
        if a in rooms and (o == -1 or o in rooms):
            adj.setdefault(a, []).append(o)
            adj.setdefault(o, []).append(a)
    seen, stack = {-1}, [-1]
    while stack:
        u = stack.pop()
        for v in adj.get(u, []):
            if v not in seen:
                seen.add(v)
                stack.append(v)
    return seen & rooms


def _cuts(rng: np.random.Generator, lo: int, hi: int, block: Tuple[int, int],
          corridor: Tuple[int, int]) -> Tuple[List[Tuple[int, int]], List[Tuple[int, int]]]:
    """Split [lo, hi) cells into alternating blocks and corridors, starting and ending
    with a block: returns (blocks, corridors) as half-open cell ranges.  Block sizes
    are drawn around the middle of ``block`` and scaled to fill the span exactly."""
    span = hi - lo
    mean_b, mean_c = sum(block) / 2.0, sum(corridor) / 2.0
    n = max(1, int(round((span + mean_c) / (mean_b + mean_c))))
    widths = rng.integers(corridor[0], corridor[1] + 1, size=n - 1)
    sizes = rng.uniform(block[0], block[1], size=n)
    sizes = sizes * (span - widths.sum()) / sizes.sum()
    edges = np.round(np.cumsum(np.concatenate([[0.0], sizes]))).astype(int)
    blocks: List[Tuple[int, int]] = []
    corridors: List[Tuple[int, int]] = []
    pos = lo
    for i in range(n):
        size = int(edges[i + 1] - edges[i])
        end = hi if i == n - 1 else pos + size
        blocks.append((pos, end))
        if i < n - 1:
            corridors.append((end, end + int(widths[i])))
            pos = end + int(widths[i])
    return blocks, corridors


def _split(rng: np.random.Generator, lo: int, hi: int, size: Tuple[int, int], wall: int) -> List[Tuple[int, int]]:
    """Split [lo, hi) into rooms of ``size`` cells separated by ``wall`` cells."""
    out: List[Tuple[int, int]] = []
    pos = lo
    while True:
        s = int(rng.integers(size[0], size[1] + 1))
        if hi - pos - s < size[0] + wall:
            out.append((pos, hi))
            return out
        out.append((pos, pos + s))
        pos += s + wall


def _shops(occ: np.ndarray, rng: np.random.Generator, r0: int, r1: int, c0: int, c1: int,
           wall: int) -> List[Tuple[int, int, int, int]]:
    """Carve a block into two rows of shops (back to back); returns their interiors."""
    rooms = []
    mid = (r0 + r1) // 2 + int(rng.integers(-8, 9))
    for (y0, y1) in ((r0 + wall, mid - wall // 2), (mid + wall - wall // 2, r1 - wall)):
        for (x0, x1) in _split(rng, c0 + wall, c1 - wall, (35, 65), wall):
            occ[y0:y1, x0:x1] = False
            rooms.append((y0, y1, x0, x1))
            # A display island (at most half the room each way) with >= 1.2 m aisles.
            ih = min(y1 - y0 - 24, (y1 - y0) // 2)
            iw = min(x1 - x0 - 24, (x1 - x0) // 2)
            if ih >= 6 and iw >= 6:
                iy, ix = (y0 + y1 - ih) // 2, (x0 + x1 - iw) // 2
                occ[iy:iy + ih, ix:ix + iw] = True
    return rooms


def _hall(occ: np.ndarray, rng: np.random.Generator, r0: int, r1: int, c0: int, c1: int,
          wall: int) -> Tuple[int, int, int, int]:
    """A large hall with rows of shelves (0.6 m deep, aisles >= 1.6 m, 2 m free at the ends)."""
    y0, y1, x0, x1 = r0 + wall, r1 - wall, c0 + wall, c1 - wall
    occ[y0:y1, x0:x1] = False
    pos = x0 + 20
    while pos + 6 + 20 <= x1:
        occ[y0 + 20:y1 - 20, pos:pos + 6] = True
        pos += 6 + int(rng.integers(16, 26))
    return (y0, y1, x0, x1)


def _try_door(occ: np.ndarray, rng: np.random.Generator, room: Tuple[int, int, int, int],
              wall: int, room_id: np.ndarray, want_corridor: bool
              ) -> Optional[Tuple[int, Tuple[slice, slice]]]:
    """Cut a door of 1.0-1.6 m through the ``wall``-cell wall of ``room`` where the
    cells behind it are free and all belong to a corridor (``want_corridor``) or to
    one other room.  Returns (other room or -1, door cells), or None."""
    r0, r1, c0, c1 = room
    H, Wd = occ.shape
    width = int(rng.integers(10, 17))
    for side in rng.permutation(4):
        along = (c0, c1) if side in (0, 1) else (r0, r1)
        if along[1] - along[0] < width + 4:
            continue
        for _ in range(4):
            p = int(rng.integers(along[0] + 2, along[1] - width - 1))
            span = slice(p, p + width)
            if side == 0:
                behind, cut = (slice(r0 - wall - 2, r0 - wall), span), (slice(r0 - wall, r0), span)
            elif side == 1:
                behind, cut = (slice(r1 + wall, r1 + wall + 2), span), (slice(r1, r1 + wall), span)
            elif side == 2:
                behind, cut = (span, slice(c0 - wall - 2, c0 - wall)), (span, slice(c0 - wall, c0))
            else:
                behind, cut = (span, slice(c1 + wall, c1 + wall + 2)), (span, slice(c1, c1 + wall))
            rs, cs = behind
            if rs.start < 0 or cs.start < 0 or rs.stop > H or cs.stop > Wd:
                break
            if occ[behind].any():
                continue
            ids = np.unique(room_id[behind])
            if ids.size != 1 or (int(ids[0]) == -1) != want_corridor:
                continue
            occ[cut] = False
            return int(ids[0]), cut
    return None


# ----------------------------------------------------------------------------- Stage output

def write_stage_world(path_world: str, grid: Grid, starts: Sequence[Point], name: str,
                      sensor_range_m: float = 10.0, comment: Optional[str] = None,
                      robot_radius_m: float = ROBOT_RADIUS_M) -> str:
    """Write ``grid`` as ``<stem>.png`` beside ``path_world`` and a Stage worldfile.

    The worldfile has a window, the floorplan model (bitmap, size, pose centred on
    the grid), ``define flykites_robot position`` with a 360 degree ranger of
    ``sensor_range_m`` and one robot per start named robot_1, robot_2, ...
    ``comment`` lines go at the top (e.g. the generator and its seed).
    Returns the path of the bitmap.
    """
    from PIL import Image

    stem = os.path.splitext(os.path.basename(path_world))[0]
    folder = os.path.dirname(os.path.abspath(path_world))
    os.makedirs(folder, exist_ok=True)
    png_name = stem + ".png"
    png_path = os.path.join(folder, png_name)
    # Image rows run top-down; grid rows bottom-up. Free = white, obstacle = black.
    pixels = np.where(grid.data[::-1] == FREE, 255, 0).astype(np.uint8)
    Image.fromarray(pixels, mode="L").save(png_path, optimize=True)

    size_x, size_y = grid.width * grid.resolution, grid.height * grid.resolution
    cx, cy = grid.origin[0] + size_x / 2.0, grid.origin[1] + size_y / 2.0
    side = 2.0 * robot_radius_m
    lines: List[str] = []
    for text in (comment or "").splitlines():
        lines.append(f"# {text}".rstrip())
    lines += [
        f"# FlyKites world '{name}': {grid.width}x{grid.height} cells of {grid.resolution:g} m, "
        f"bitmap {png_name} (white = free).",
        "",
        "resolution 0.02",
        "interval_sim 100",
        "",
        "window",
        "(",
        "  size [ 800 700 ]",
        f"  center [ {cx!r} {cy!r} ]",
        "  rotate [ 0 0 ]",
        f"  scale {max(4.0, 700.0 / max(size_x, size_y)):.1f}",
        "  show_data 1",
        ")",
        "",
        "define flykites_map model",
        "(",
        '  color "gray30"',
        "  boundary 0",
        "  gui_nose 0",
        "  gui_grid 0",
        "  gui_move 0",
        "  gui_outline 0",
        "  gripper_return 0",
        "  fiducial_return 0",
        "  ranger_return 1",
        "  obstacle_return 1",
        ")",
        "",
        "flykites_map",
        "(",
        f'  name "{name}"',
        f'  bitmap "{png_name}"',
        f"  size [ {size_x!r} {size_y!r} 1.0 ]",
        f"  pose [ {cx!r} {cy!r} 0.0 0.0 ]",
        ")",
        "",
        "define flykites_ranger ranger",
        "(",
        f"  sensor ( range [ 0.0 {float(sensor_range_m)!r} ] fov 360 samples 360 )",
        '  color "blue"',
        "  size [ 0.05 0.05 0.05 ]",
        ")",
        "",
        "define flykites_robot position",
        "(",
        f"  size [ {side!r} {side!r} 0.25 ]",
        '  drive "diff"',
        "  localization \"gps\"",
        "  flykites_ranger ( pose [ 0.0 0.0 0.0 0.0 ] )",
        ")",
        "",
    ]
    for i, (x, y) in enumerate(starts, start=1):
        lines.append(f'flykites_robot ( name "robot_{i}" pose [ {float(x)!r} {float(y)!r} 0.0 0.0 ] '
                     f'color "red" )')
    with open(path_world, "w", encoding="utf-8") as handle:
        handle.write("\n".join(lines) + "\n")
    return png_path


def generate_world_file(kind: str, seed: int, path_world: str, scale: float = 1.0,
                        robots: int = 8) -> str:
    """Generate a cave or emporium and write it as a Stage world with ``robots`` starts."""
    from .model import World

    if kind == "cave":
        grid, start = generate_cave(seed, scale)
    elif kind == "emporium":
        grid, start = generate_emporium(seed, scale)
    else:
        raise ValueError(f"unknown world kind {kind!r}")
    name = os.path.splitext(os.path.basename(path_world))[0]
    world = World(name=name, truth=grid, starts=[start], operator_start=start, source=path_world)
    starts = world.start_positions(robots)
    free_m2 = float(grid.free.sum()) * grid.resolution ** 2
    comment = (f"Generated by flykites.world.generate: generate_{kind}(seed={seed}, scale={scale:g}).\n"
               f"Regenerate: flykites world generate {kind} --seed {seed} --scale {scale:g} "
               f"--out {os.path.basename(path_world)}\n"
               f"Free area {free_m2:.0f} m^2; {robots} robots at the bottom-left.")
    write_stage_world(path_world, grid, starts, name, comment=comment)
    return path_world
