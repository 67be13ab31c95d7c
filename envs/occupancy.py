"""A 2-D occupancy grid of the floor: the robot's known map, used by the planners.

Row index = y, column index = x; cell (0, 0) has its lower-left corner at `origin`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class OccupancyGrid:
    """Boolean floor map: ``occupied[row, col]`` is True where the robot cannot be."""

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied, dtype=bool)
        if occ.ndim != 2 or occ.size == 0:
            raise ValueError(f"occupied must be a non-empty 2-D array, got shape {occ.shape}")
        if not (self.resolution > 0 and np.isfinite(self.resolution)):
            raise ValueError(f"resolution must be a positive number, got {self.resolution}")
        occ = occ.copy()
        occ.setflags(write=False)
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) = (ny, nx)."""
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the grid in metres."""
        ny, nx = self.shape
        x0, y0 = self.origin
        return x0, x0 + nx * self.resolution, y0, y0 + ny * self.resolution

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell containing (x, y); may lie outside the grid."""
        return (
            int(np.floor((y - self.origin[1]) / self.resolution)),
            int(np.floor((x - self.origin[0]) / self.resolution)),
        )

    def cell_to_world(self, row: float, col: float) -> tuple[float, float]:
        """Centre (x, y) of cell (row, col)."""
        return (
            self.origin[0] + (col + 0.5) * self.resolution,
            self.origin[1] + (row + 0.5) * self.resolution,
        )

    def cells_to_world(self, cells: np.ndarray) -> np.ndarray:
        """Vectorised `cell_to_world` for an (N, 2) array of (row, col) -> (N, 2) of (x, y)."""
        cells = np.asarray(cells, dtype=float)
        xy = np.empty_like(cells)
        xy[:, 0] = self.origin[0] + (cells[:, 1] + 0.5) * self.resolution
        xy[:, 1] = self.origin[1] + (cells[:, 0] + 0.5) * self.resolution
        return xy

    def in_bounds(self, row: int, col: int) -> bool:
        """Whether (row, col) is a cell of the grid."""
        ny, nx = self.shape
        return 0 <= row < ny and 0 <= col < nx

    def is_occupied(self, x: float, y: float) -> bool:
        """Whether (x, y) is occupied; everything outside the grid counts as occupied."""
        row, col = self.world_to_cell(x, y)
        return not self.in_bounds(row, col) or bool(self.occupied[row, col])

    def clearance(self) -> np.ndarray:
        """Distance (m) from each cell centre to the nearest occupied cell or the grid edge."""
        padded = np.pad(~self.occupied, 1, constant_values=False)
        return ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * self.resolution

    def inflated(self, radius: float) -> OccupancyGrid:
        """The grid with every obstacle (and the border) grown by `radius` metres."""
        if radius < 0:
            raise ValueError(f"radius must be >= 0, got {radius}")
        return OccupancyGrid(self.clearance() <= radius, self.resolution, self.origin)

    def with_obstacle_disc(self, x: float, y: float, radius: float) -> OccupancyGrid:
        """A copy with a disc of `radius` around (x, y) marked occupied (e.g. a bump)."""
        ny, nx = self.shape
        cols = self.origin[0] + (np.arange(nx) + 0.5) * self.resolution
        rows = self.origin[1] + (np.arange(ny) + 0.5) * self.resolution
        disc = (cols[None, :] - x) ** 2 + (rows[:, None] - y) ** 2 <= radius**2
        return OccupancyGrid(self.occupied | disc, self.resolution, self.origin)
