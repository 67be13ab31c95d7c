"""Which floor the towed nozzle can reach at all: a grid computation.

The robot's centre can be wherever the floor is free for `half_width` m around it (the chassis
is 0.41 m wide), in the region connected to where the robot stands. The nozzle lies across the
towed wagon's canister, `nozzle_half` m either side of its axis, and the canister is wider than
the nozzle (0.39 m against 0.30 m): the wagon's axis keeps `wagon_half` m from everything, so
the nozzle never gets closer than `wagon_half - nozzle_half` (4.5 cm) to a wall or a piece of
furniture. The axis can be wherever the canister fits, in the region connected to the robot's
(the wagon follows the robot through every gap it passes), within `tow` m of a place the
robot's centre can be. The reachable floor is that region grown by `nozzle_half`, within the
free floor: the floor under a chair between legs the robot cannot pass, a strip behind
furniture standing close to a wall, and the last centimetres along every wall are not.

It errs both ways, by little: it lets the wagon stand at any angle to the robot, so it counts
corners the trailing nozzle gets into only by a manoeuvre a planner may not find; and on the
grid it counts the cell touching a wall as out of reach, though a canister scraping the wall
passes over its inner few millimetres.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from .occupancy import OccupancyGrid

#: Half the chassis' width (m).
HALF_WIDTH = 0.205
#: Half the wagon canister's width (m).
WAGON_HALF = 0.195
#: Half the nozzle's width (m).
NOZZLE_HALF = 0.15
#: Distance (m) from the robot's centre to the nozzle with the wagon trailing straight.
TOW = 0.39


def _disc(radius: float, res: float) -> np.ndarray:
    k = int(math.ceil(radius / res))
    yy, xx = np.mgrid[-k : k + 1, -k : k + 1]
    return (xx**2 + yy**2) * res * res <= radius**2


def nozzle_reach(
    grid: OccupancyGrid,
    start: tuple[float, float],
    half_width: float = HALF_WIDTH,
    nozzle_half: float = NOZZLE_HALF,
    wagon_half: float = WAGON_HALF,
    tow: float = TOW,
) -> np.ndarray:
    """Bool mask (grid shape) of the free cells the nozzle can reach from `start` (x, y)."""
    res = grid.resolution
    # a cell centre with grid clearance c is at least c - res/2 from the obstacle's surface
    surface = grid.clearance() - 0.5 * res
    labels, n = ndimage.label(surface >= half_width)
    if n == 0:
        return np.zeros(grid.shape, dtype=bool)
    row, col = grid.world_to_cell(*start)
    ny, nx = grid.shape
    row, col = min(max(row, 0), ny - 1), min(max(col, 0), nx - 1)
    here = labels[row, col]
    if here == 0:  # standing in a tight spot: the nearest region the centre can be in
        _, (rr, cc) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
        here = labels[rr[row, col], cc[row, col]]
    robot = labels == here
    wagon_labels, _ = ndimage.label(surface >= wagon_half)
    joined = np.unique(wagon_labels[robot])
    axis = np.isin(wagon_labels, joined[joined > 0])
    axis &= ndimage.binary_dilation(robot, structure=_disc(tow, res))
    # a cell counts once the nozzle touches it
    return ndimage.binary_dilation(axis, structure=_disc(nozzle_half + 0.5 * res, res)) & (
        ~grid.occupied
    )


def boxes_on_grid(
    grid: OccupancyGrid, boxes: list[tuple[float, float, float, float]]
) -> np.ndarray:
    """Bool mask of the cells that overlap one of the boxes (x, y, hx, hy) with some area."""
    ny, nx = grid.shape
    res = grid.resolution
    cx = grid.origin[0] + (np.arange(nx) + 0.5) * res
    cy = grid.origin[1] + (np.arange(ny) + 0.5) * res
    out = np.zeros(grid.shape, dtype=bool)
    for x, y, hx, hy in boxes:
        reach_x, reach_y = hx + 0.5 * res - 1e-9, hy + 0.5 * res - 1e-9  # touching is not under
        out |= (np.abs(cx - x) < reach_x)[None, :] & (np.abs(cy - y) < reach_y)[:, None]
    return out
