"""Occupancy grids with nav_msgs/OccupancyGrid values and their coordinates.

Cell values: ``UNKNOWN = -1``, ``FREE = 0``, ``OCCUPIED = 100`` (int8).
Arrays are indexed ``[row, col]`` with row 0 at the *bottom* of the world
(y grows with the row index), exactly like ``nav_msgs/OccupancyGrid.data``
reshaped to ``(height, width)``.  World coordinates are metres; the cell
``(r, c)`` covers ``[origin_x + c*res, origin_x + (c+1)*res) x [origin_y + r*res, ...)``.
"""

from dataclasses import dataclass
from typing import Tuple

import numpy as np

UNKNOWN = np.int8(-1)
FREE = np.int8(0)
OCCUPIED = np.int8(100)

Cell = Tuple[int, int]
Point = Tuple[float, float]


@dataclass
class Grid:
    """An occupancy grid.

    Attributes:
        data: int8 array, shape (height, width), values -1/0/100.
        resolution: metres per cell.
        origin: world (x, y) in metres of the corner of cell (0, 0).
    """

    data: np.ndarray
    resolution: float = 0.1
    origin: Point = (0.0, 0.0)

    @property
    def shape(self) -> Tuple[int, int]:
        return self.data.shape  # type: ignore[return-value]

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def size_m(self) -> Point:
        """(width, height) in metres."""
        return (self.width * self.resolution, self.height * self.resolution)

    def cell_of(self, point: Point) -> Cell:
        """The (row, col) of the cell holding world point (x, y); not clipped."""
        x, y = point
        return (int(np.floor((y - self.origin[1]) / self.resolution)),
                int(np.floor((x - self.origin[0]) / self.resolution)))

    def center_of(self, cell: Cell) -> Point:
        """World (x, y) of the centre of a cell."""
        r, c = cell
        return (self.origin[0] + (c + 0.5) * self.resolution,
                self.origin[1] + (r + 0.5) * self.resolution)

    def centers_of(self, cells: np.ndarray) -> np.ndarray:
        """World coordinates, shape (n, 2) [x, y], of cells given as shape (n, 2) [row, col]."""
        cells = np.asarray(cells, dtype=float).reshape(-1, 2)
        return np.stack([self.origin[0] + (cells[:, 1] + 0.5) * self.resolution,
                         self.origin[1] + (cells[:, 0] + 0.5) * self.resolution], axis=1)

    def inside(self, cell: Cell) -> bool:
        r, c = cell
        return 0 <= r < self.height and 0 <= c < self.width

    def copy(self) -> "Grid":
        return Grid(self.data.copy(), self.resolution, self.origin)

    def like(self, fill: int = -1) -> "Grid":
        """An all-``fill`` grid with the same geometry."""
        return Grid(np.full(self.shape, fill, dtype=np.int8), self.resolution, self.origin)

    @property
    def free(self) -> np.ndarray:
        return self.data == FREE

    @property
    def occupied(self) -> np.ndarray:
        return self.data == OCCUPIED

    @property
    def known(self) -> np.ndarray:
        return self.data != UNKNOWN
