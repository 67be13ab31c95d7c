"""nozzle_reach: the floor the towed nozzle can reach, bounded by the wagon's width."""

import numpy as np
import pytest

from cye.envs.occupancy import OccupancyGrid
from cye.envs.reach import NOZZLE_HALF, WAGON_HALF, nozzle_reach

RES = 0.05


def room(width: float = 3.0, height: float = 2.0) -> OccupancyGrid:
    """A walled room: the outermost ring of cells is wall."""
    occ = np.zeros((round(height / RES), round(width / RES)), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid(occ, RES, (0.0, 0.0))


def test_the_nozzle_misses_the_strip_the_wagon_canister_keeps_from_a_wall():
    grid = room()
    reach = nozzle_reach(grid, (1.5, 1.0))
    middle = reach[:, reach.shape[1] // 2]
    # the first free cell beside the wall (its centre 2.5 cm from the wall) is out of reach:
    # the canister is wider than the nozzle by WAGON_HALF - NOZZLE_HALF each side
    assert WAGON_HALF - NOZZLE_HALF > 0.5 * RES - 1e-9
    assert not middle[1] and not middle[-2]
    assert middle[2] and middle[-3]
    assert middle[2:-2].all()


def test_reach_is_the_connected_region_the_wagon_follows_the_robot_into():
    grid = room(4.0, 2.0)
    occ = grid.occupied.copy()
    occ[:, 40] = True  # a wall across the room...
    occ[18:22, 40] = False  # ...with a 0.2 m gap: too narrow for the 0.41 m robot or its wagon
    walled = OccupancyGrid(occ, RES, (0.0, 0.0))
    reach = nozzle_reach(walled, (1.0, 1.0))
    assert reach[:, :38].any()
    assert not reach[:, 42:].any()


@pytest.mark.parametrize("start", [(1.5, 1.0), (0.1, 0.1)])
def test_reach_never_includes_an_occupied_cell(start):
    grid = room()
    reach = nozzle_reach(grid, start)
    assert reach.any()
    assert not (reach & grid.occupied).any()


def test_a_room_too_narrow_for_the_robot_has_no_reach():
    grid = room(0.4, 2.0)
    assert not nozzle_reach(grid, (0.2, 1.0)).any()
