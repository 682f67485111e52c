"""Communication (link) models: who can talk to whom (Def. 1 of the paper).

Two robots ``i, j`` are neighbours when ``Com_ij(p_i, p_j) > c`` (Def. 1).  A
:class:`LinkModel` supplies ``Com`` as :meth:`LinkModel.quality` and ``c`` as
:attr:`LinkModel.threshold`.  Three models are provided:

* :class:`LineOfSightModel` -- the paper's default (V-A): line of sight on the
  ground truth and at most 5 m apart.
* :class:`PathLossModel` -- log-distance path loss with a per-wall term, whose
  parameters can be fitted to a user's own radio measurements
  (:func:`fit_path_loss`).
* :class:`UnlimitedModel` -- everyone hears everyone (full-communication
  reference method).

The discrete segment
--------------------
All geometry is on grid cells ``(row, col)``.  The *discrete segment* between
cells ``a`` and ``b`` is a 4-connected walk: with ``n = max(|dr|, |dc|)``, the
samples ``a + k/n (b - a)`` for ``k = 0..n`` are rounded to the nearest cell
(halves round up; computed exactly), and between two consecutive samples
that differ in both row and column the *corner* cell ``(max row, column of
the lower-row sample)`` is inserted.  Consequences:

* both endpoints are part of the segment (``a`` or ``b`` occupied means no line
  of sight);
* it is exactly symmetric: the samples of ``b -> a`` are those of ``a -> b`` in
  reverse order (same rational points, same rounding) and the corner rule does
  not depend on the direction;
* being 4-connected, it cannot slip diagonally between two obstacle cells that
  touch at a corner: any 8-connected wall blocks it;
* cells outside the grid count as occupied.

Segments of up to 50 cells per axis (the paper's 5 m at 0.1 m) are read from a
table of flat-index offsets built once per grid width (cached, ~4 MB), so a
query for all pairs of a fleet is a few array operations.
"""

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import lru_cache
from typing import Dict, Sequence, Set, Tuple

import numpy as np

from .grid import FREE, Grid

Point = Tuple[float, float]
Cell = Tuple[int, int]

# Segments up to this many cells along each axis are read from a precomputed table
# (5 m at 0.1 m cells, the paper's radio range); longer ones are traced.
_TABLE_HALF = 50


# --------------------------------------------------------------------------- segments


def segment_offsets(d: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Row and column offsets of the discrete segments from (0, 0) to ``d``, float (n, 2*m + 1) each.

    Column ``2k`` is sample ``k``, column ``2k+1`` the corner between samples
    ``k`` and ``k+1``; ``m`` is the longest walk's sample count and shorter walks
    repeat their end cell.  ``d``: int (n, 2) [drow, dcol].  The walk is
    translation invariant, so offsets from ``a`` are all that is needed.
    """
    d = np.asarray(d, dtype=np.int64).reshape(-1, 2)
    if len(d) == 0:
        return np.zeros((0, 1)), np.zeros((0, 1))
    n = np.abs(d).max(axis=1)
    np.maximum(n, 1, out=n)
    m = int(n.max())
    k = np.minimum(np.arange(m + 1, dtype=np.float64), n[:, None])   # (n, m+1)
    nf = n.astype(np.float64)[:, None]
    two_n = 2.0 * nf
    # round(k d / n) half up = floor((2 k d + n) / 2n); float is exact here: numerator and
    # denominator are integers far below 2**53 and a non-integer quotient is >= 1/2n from one
    rows = np.floor((k * (2.0 * d[:, :1]) + nf) / two_n)
    cols = np.floor((k * (2.0 * d[:, 1:]) + nf) / two_n)
    r0, r1 = rows[:, :-1], rows[:, 1:]
    seq_r = np.empty((len(d), 2 * m + 1))
    seq_c = np.empty_like(seq_r)
    seq_r[:, 0::2] = rows
    seq_c[:, 0::2] = cols
    np.maximum(r0, r1, out=seq_r[:, 1::2])                          # corner: max row,
    seq_c[:, 1::2] = np.where(r0 < r1, cols[:, :-1], cols[:, 1:])   # column of the lower sample
    return seq_r, seq_c


@lru_cache(maxsize=4)
def _walk_table(width: int, half: int) -> np.ndarray:
    """Flat-index offsets of every segment from (0, 0) to (dr, dc), |dr|, |dc| <= half.

    Shape (2*half + 1, 2*half + 1, 2*half + 3), int32, read-only: entry
    ``[dr + half, dc + half]`` lists the cells of the segment in the layout of
    :func:`segment_offsets` as ``row * width + col`` offsets.  A constant of
    ``(width, half)``, cached (about 4 MB for half = 50).
    """
    span = np.arange(-half, half + 1)
    d = np.stack(np.meshgrid(span, span, indexing="ij"), axis=-1).reshape(-1, 2)
    seq_r, seq_c = segment_offsets(d)
    table = (seq_r * width + seq_c).astype(np.int32).reshape(len(span), len(span), -1)
    table.setflags(write=False)
    return table


def _occupancy_inside(occupied: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`_segment_occupancy` for int64 (n, 2) ends that all lie inside the grid."""
    w = occupied.shape[1]
    flat = np.ascontiguousarray(occupied).reshape(-1)
    d = b - a
    base = (a[:, 0] * w + a[:, 1])[:, None]
    if len(d) and np.abs(d).max() <= _TABLE_HALF:
        table = _walk_table(w, _TABLE_HALF)
        row = (d[:, 0] + _TABLE_HALF) * table.shape[1] + (d[:, 1] + _TABLE_HALF)
        walks = table.reshape(-1, table.shape[2]).take(row, axis=0)
        walks += base
        return flat.take(walks)
    seq_r, seq_c = segment_offsets(d)
    return flat.take((seq_r * w + seq_c).astype(np.intp) + base)


def _segment_occupancy(occupied: np.ndarray, a_cells: np.ndarray, b_cells: np.ndarray) -> np.ndarray:
    """Occupancy along the discrete segments a_cells[i] -> b_cells[i], bool (n, k).

    ``a_cells``/``b_cells``: int (n, 2) [row, col].  Along each row: the walk
    in order (layout of :func:`segment_offsets`, possibly with its end repeated).
    Out-of-grid cells read as True.
    """
    a = np.asarray(a_cells, dtype=np.int64).reshape(-1, 2)
    b = np.asarray(b_cells, dtype=np.int64).reshape(-1, 2)
    h, w = occupied.shape
    ends = np.concatenate([a, b])
    if (ends.min(axis=0) >= 0).all() and ends[:, 0].max() < h and ends[:, 1].max() < w:
        # a walk stays in the bounding box of its ends: no bounds checks needed
        return _occupancy_inside(occupied, a, b)
    seq_r, seq_c = segment_offsets(b - a)
    rows = (seq_r + a[:, :1]).astype(np.intp)
    cols = (seq_c + a[:, 1:]).astype(np.intp)
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    out = np.ones(rows.shape, dtype=bool)
    out[inside] = occupied[rows[inside], cols[inside]]
    return out


def segment_cells(a: Cell, b: Cell) -> np.ndarray:
    """The cells of the discrete segment from ``a`` to ``b`` in walking order, int (k, 2).

    Consecutive duplicates are removed; see the module docstring for the rule.
    """
    a_arr = np.asarray(a, dtype=np.int64)
    b_arr = np.asarray(b, dtype=np.int64)
    d = b_arr - a_arr
    n = max(int(np.abs(d).max()), 1)
    k = np.arange(n + 1)
    pts = (2 * (a_arr[None, :] * n + k[:, None] * d[None, :]) + n) // (2 * n)
    cells = [tuple(pts[0])]
    for p, q in zip(pts[:-1], pts[1:]):
        if p[0] != q[0] and p[1] != q[1]:
            cells.append((max(p[0], q[0]), p[1] if p[0] < q[0] else q[1]))
        cells.append(tuple(q))
    out = [cells[0]]
    for cell in cells[1:]:
        if cell != out[-1]:
            out.append(cell)
    return np.asarray(out, dtype=np.int64).reshape(-1, 2)


def line_of_sight(occupied: np.ndarray, a: Cell, b: Cell) -> bool:
    """True iff no cell of the discrete segment a..b (endpoints included) is occupied.

    ``occupied``: bool (h, w); ``a``, ``b``: (row, col).  Symmetric:
    ``line_of_sight(o, a, b) == line_of_sight(o, b, a)``.  Out-of-grid cells are
    occupied.
    """
    return bool(line_of_sight_many(occupied, np.asarray([a]), np.asarray([b]))[0])


def line_of_sight_many(occupied: np.ndarray, a_cells: np.ndarray, b_cells: np.ndarray) -> np.ndarray:
    """Vectorised :func:`line_of_sight` for pairs ``a_cells[i], b_cells[i]`` (int (n, 2)), bool (n,)."""
    a = np.asarray(a_cells).reshape(-1, 2)
    if len(a) == 0:
        return np.zeros(0, dtype=bool)
    return ~_segment_occupancy(occupied, a, b_cells).any(axis=1)


def _runs(seq: np.ndarray) -> np.ndarray:
    """Number of maximal True runs per row of a bool (n, k) array, int (n,)."""
    return seq[:, 0].astype(np.int64) + np.count_nonzero(~seq[:, :-1] & seq[:, 1:], axis=1)


def count_walls(occupied: np.ndarray, a_cell: Cell, b_cell: Cell) -> int:
    """Number of distinct obstacle runs crossed by the discrete segment a..b.

    A run is a maximal stretch of occupied cells along the walk (free -> occupied
    transitions, plus one if the walk starts inside an obstacle), so the count
    is symmetric in ``a`` and ``b``.  Out-of-grid cells are occupied.
    """
    return int(count_walls_many(occupied, np.asarray([a_cell]), np.asarray([b_cell]))[0])


def count_walls_many(occupied: np.ndarray, a_cells: np.ndarray, b_cells: np.ndarray) -> np.ndarray:
    """Vectorised :func:`count_walls`, int (n,)."""
    a = np.asarray(a_cells).reshape(-1, 2)
    if len(a) == 0:
        return np.zeros(0, dtype=np.int64)
    return _runs(_segment_occupancy(occupied, a, b_cells))


def _cells_of(grid: Grid, xy: np.ndarray) -> np.ndarray:
    """Cells (row, col), int (n, 2), of world points xy (n, 2) in metres; not clipped."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    col = np.floor((xy[:, 0] - grid.origin[0]) / grid.resolution)
    row = np.floor((xy[:, 1] - grid.origin[1]) / grid.resolution)
    return np.stack([row, col], axis=1).astype(np.int64)


def _blocking(truth: Grid) -> np.ndarray:
    """Cells that stop a radio wave: everything not known free (unknown truth is rock)."""
    return truth.data != FREE


# --------------------------------------------------------------------------- models


class LinkModel(ABC):
    """``Com_ij`` and its threshold ``c`` of Def. 1: linked iff quality > threshold.

    Subclasses implement :meth:`quality_many`; the scalar and pairwise methods
    derive from it.  Quality and links are symmetric in the two positions.
    """

    threshold: float = 0.0

    @abstractmethod
    def quality_many(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        """Link quality for each pair of world points a_xy[i], b_xy[i] (metres, (n, 2)), float (n,)."""

    def quality(self, a: Point, b: Point) -> float:
        """Link quality between world points a and b (metres)."""
        return float(self.quality_many(np.asarray([a], dtype=float), np.asarray([b], dtype=float))[0])

    def linked(self, a: Point, b: Point) -> bool:
        """Def. 1: quality strictly above the threshold."""
        return self.quality(a, b) > self.threshold

    def linked_many(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`linked`, bool (n,)."""
        return self.quality_many(a_xy, b_xy) > self.threshold

    def linked_pairs(self, positions: Dict[str, Point]) -> Set[Tuple[str, str]]:
        """All linked pairs ``(u, v)`` with ``u < v`` among named world positions."""
        names = sorted(positions)
        if len(names) < 2:
            return set()
        xy = np.asarray([positions[name] for name in names], dtype=float)
        i, j = np.triu_indices(len(names), k=1)
        ok = self.linked_many(xy[i], xy[j])
        return {(names[p], names[q]) for p, q in zip(i[ok], j[ok])}


class LineOfSightModel(LinkModel):
    """The paper's radio (V-A): line of sight on the ground truth and within ``range_m``.

    ``quality = 1 - d / range`` for a linked pair (d = Euclidean distance in
    metres), 0 otherwise, and ``threshold = 0`` (strict, Def. 1).  The reach is
    stretched by one part in 1e9 so that a pair exactly ``range_m`` apart still
    has a positive quality, i.e. linked iff LOS and ``d <= range_m``.  Unknown
    cells of the truth block like walls.
    """

    def __init__(self, truth: Grid, range_m: float = 5.0) -> None:
        if not range_m > 0:
            raise ValueError(f"range_m must be > 0, got {range_m!r}")
        self.truth = truth
        self.range_m = float(range_m)
        self.threshold = 0.0
        self._reach = self.range_m * (1.0 + 1e-9)
        self._blocked = _blocking(truth)
        self._origin = np.asarray(truth.origin, dtype=float)
        self._shape = np.asarray(truth.shape, dtype=np.int64)

    def quality_many(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        a_xy = np.asarray(a_xy, dtype=float).reshape(-1, 2)
        b_xy = np.asarray(b_xy, dtype=float).reshape(-1, 2)
        n = len(a_xy)
        diff = a_xy - b_xy
        d = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        q = np.zeros(n)
        # cells [row, col] of both ends at once; an end outside the grid is occupied,
        # so only pairs with both ends inside can link
        cells = np.floor((np.concatenate([a_xy, b_xy]) - self._origin) / self.truth.resolution)
        cells = cells[:, ::-1].astype(np.int64)
        inside = ((cells >= 0) & (cells < self._shape)).all(axis=1)
        near = np.flatnonzero((d <= self._reach) & inside[:n] & inside[n:])
        if len(near):
            los = ~_occupancy_inside(self._blocked, cells[near], cells[near + n]).any(axis=1)
            q[near[los]] = 1.0 - d[near[los]] / self._reach
        return q


@dataclass(frozen=True)
class PathLossParams:
    """Fitted log-distance path-loss parameters.

    Attributes:
        p0_dbm: received power at the reference distance d0 (dBm).
        exponent: path-loss exponent n (dimensionless, ~2 in free space).
        wall_db: attenuation per wall crossed (dB).
        residual_db: root-mean-square residual of the fit (dB).
        d0_m: reference distance (metres).
    """

    p0_dbm: float
    exponent: float
    wall_db: float
    residual_db: float = 0.0
    d0_m: float = 1.0


def path_loss_rssi(distance_m: np.ndarray, walls: np.ndarray, p0_dbm: float, exponent: float,
                   wall_db: float, d0_m: float = 1.0) -> np.ndarray:
    """Received power in dBm: ``p0 - 10 n log10(max(d, d0)/d0) - wall_db * walls``."""
    d = np.maximum(np.asarray(distance_m, dtype=float), d0_m)
    return p0_dbm - 10.0 * exponent * np.log10(d / d0_m) - wall_db * np.asarray(walls, dtype=float)


def fit_path_loss(distances: Sequence[float], walls: Sequence[float], rssi: Sequence[float],
                  d0_m: float = 1.0) -> PathLossParams:
    """Fit :func:`path_loss_rssi` to measurements by linear least squares.

    Args:
        distances: metres between the radios, shape (n,).
        walls: walls crossed (e.g. from :func:`count_walls` on the map), shape (n,).
        rssi: measured received power in dBm, shape (n,).
        d0_m: reference distance in metres.

    The model is linear in (p0, n, wall_db), so ``numpy.linalg.lstsq`` gives the
    exact optimum.  Without any sample that crosses a wall the wall term is not
    identifiable and comes out 0 (minimum-norm solution).
    """
    d = np.asarray(distances, dtype=float).ravel()
    w = np.asarray(walls, dtype=float).ravel()
    y = np.asarray(rssi, dtype=float).ravel()
    if not (len(d) == len(w) == len(y)):
        raise ValueError(f"distances, walls and rssi differ in length: {len(d)}, {len(w)}, {len(y)}")
    if len(d) < 3:
        raise ValueError(f"need at least 3 samples to fit 3 parameters, got {len(d)}")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(w)) and np.all(np.isfinite(y))):
        raise ValueError("samples must be finite numbers")
    if np.any(d <= 0) or np.any(w < 0):
        raise ValueError("distances must be > 0 and walls >= 0")
    design = np.stack([np.ones_like(d), -10.0 * np.log10(np.maximum(d, d0_m) / d0_m), -w], axis=1)
    coef, _, _, _ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ coef
    return PathLossParams(p0_dbm=float(coef[0]), exponent=float(coef[1]), wall_db=float(coef[2]),
                          residual_db=float(math.sqrt(float(np.mean(residual ** 2)))), d0_m=float(d0_m))


class PathLossModel(LinkModel):
    """Log-distance path loss with a per-wall attenuation on the ground truth.

    ``quality`` is the predicted RSSI in dBm
    (``p0 - 10 n log10(max(d, d0)/d0) - wall_db * walls``, walls counted by
    :func:`count_walls` between the two cells); linked iff RSSI > ``threshold_dbm``.
    """

    def __init__(self, truth: Grid, p0_dbm: float, exponent: float, wall_db: float,
                 threshold_dbm: float, d0_m: float = 1.0) -> None:
        if not d0_m > 0:
            raise ValueError(f"d0_m must be > 0, got {d0_m!r}")
        self.truth = truth
        self.p0_dbm = float(p0_dbm)
        self.exponent = float(exponent)
        self.wall_db = float(wall_db)
        self.threshold = float(threshold_dbm)
        self.d0_m = float(d0_m)
        self._blocked = _blocking(truth)

    @classmethod
    def from_params(cls, truth: Grid, params: PathLossParams, threshold_dbm: float) -> "PathLossModel":
        """A model from fitted parameters (:func:`fit_path_loss`)."""
        return cls(truth, params.p0_dbm, params.exponent, params.wall_db, threshold_dbm, params.d0_m)

    def quality_many(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        a_xy = np.asarray(a_xy, dtype=float).reshape(-1, 2)
        b_xy = np.asarray(b_xy, dtype=float).reshape(-1, 2)
        d = np.hypot(a_xy[:, 0] - b_xy[:, 0], a_xy[:, 1] - b_xy[:, 1])
        walls = count_walls_many(self._blocked, _cells_of(self.truth, a_xy), _cells_of(self.truth, b_xy))
        return path_loss_rssi(d, walls, self.p0_dbm, self.exponent, self.wall_db, self.d0_m)


class UnlimitedModel(LinkModel):
    """Every pair is linked (quality 1 > threshold 0): the full-communication reference."""

    def __init__(self) -> None:
        self.threshold = 0.0

    def quality_many(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        return np.ones(len(np.asarray(a_xy, dtype=float).reshape(-1, 2)))
