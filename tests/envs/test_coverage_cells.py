"""Whole-area coverage plans: boustrophedon cells, edge and side runs, the order of passes."""

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString

from cye.envs.coverage_cells import (
    Cell,
    EdgePass,
    band_area,
    edge_passes,
    island_hulls,
    lane_cells,
    order_passes,
    side_passes,
    still_needed,
    wall_runs,
)
from cye.envs.coverage_plan import free_space_of
from cye.envs.faces import Face, room_faces
from cye.envs.occupancy import OccupancyGrid

RES = 0.05


def room(w=6.0, h=5.0, boxes=()):
    """A walled room (the border cells occupied) with axis-aligned boxes (x0, y0, x1, y1)."""
    ny, nx = int(round(h / RES)), int(round(w / RES))
    occ = np.zeros((ny, nx), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for x0, y0, x1, y1 in boxes:
        occ[int(y0 / RES) : int(np.ceil(y1 / RES)), int(x0 / RES) : int(np.ceil(x1 / RES))] = True
    return OccupancyGrid(occ, RES)


def test_an_open_room_is_one_cell_of_alternating_lanes_one_lane_width_apart():
    grid = room()
    cells = lane_cells(grid, ~grid.occupied, (0, 0, 6, 5))
    assert len(cells) == 1
    lanes = cells[0].lanes
    ys = np.array([lane[0, 1] for lane in lanes])
    assert np.all(np.abs(np.diff(ys)) <= 0.165 + 1e-9)
    directions = np.sign([lane[1, 0] - lane[0, 0] for lane in lanes])
    assert np.all(directions[1:] == -directions[:-1])
    # every lane keeps room to turn at its ends, and the wagon's swing from the side walls
    for lane in lanes:
        assert grid.clearance()[grid.world_to_cell(*lane[1])] >= 0.27


def test_an_obstacle_splits_the_room_into_cells_around_it():
    grid = room(boxes=[(2.5, 2.0, 3.5, 3.0)])
    cells = lane_cells(grid, ~grid.occupied, (0, 0, 6, 5))
    assert len(cells) >= 4  # below, above, and either side of it
    obstacle = shapely.box(2.5, 2.0, 3.5, 3.0)
    for cell in cells:
        for lane in cell.lanes:
            assert LineString(lane).distance(obstacle) >= 0.2


def test_only_what_is_still_needed_gets_lanes():
    grid = room()
    need = ~grid.occupied
    need[:, : int(3.0 / RES)] = False  # the west half is clean already
    cells = lane_cells(grid, need, (0, 0, 6, 5))
    lo = min(min(lane[:, 0]) for c in cells for lane in c.lanes)
    assert lo > 3.0 - 0.39 - 0.05  # lanes start no further west than the nozzle needs


def test_cell_variants_sweep_from_either_end_and_either_way():
    grid = room()
    cell = lane_cells(grid, ~grid.occupied, (0, 0, 6, 2))[0]
    entries = {tuple(np.round(v[0][0], 2)) for v in cell.variants()}
    assert len(cell.variants()) == 4 and len(entries) == 4


def test_edge_runs_follow_the_walls_straight_and_leave_out_the_corners():
    grid = room()
    runs = edge_passes(grid, ~grid.occupied, [0.23])
    assert runs and all(isinstance(r, EdgePass) for r in runs)
    for run in runs:
        d = np.diff(run.path, axis=0)
        heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        assert np.ptp(heading) < np.radians(15)  # straight
        assert np.all(run.path[:, 0] > 0.2) and np.all(run.path[:, 1] > 0.2)
    corner = np.array([0.28, 0.28])
    nearest = min(np.min(np.hypot(*(r.path - corner).T)) for r in runs)
    assert nearest > 0.3


def test_a_loop_round_a_small_island_is_driven_whole():
    grid = room(boxes=[(2.9, 2.4, 3.1, 2.6)])  # a 0.2 m pillar
    runs = edge_passes(grid, ~grid.occupied, [0.45])
    loops = [r for r in runs if np.hypot(*(r.path.mean(0) - (3.0, 2.5))) < 0.1]
    assert len(loops) == 1 and loops[0].length > 2 * np.pi * 0.5


def test_side_runs_are_straight_beside_every_wall_and_stop_short_of_what_stands_ahead():
    grid = room()
    runs = side_passes(grid, ~grid.occupied, [0.23])
    assert len(runs) == 4  # one per wall
    clear = grid.clearance()
    for run in runs:
        d = np.diff(run.path, axis=0)
        assert np.ptp(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))) < 1e-6  # straight
        dist = [clear[grid.world_to_cell(*p)] for p in run.path]
        assert min(dist) >= 0.2  # the chassis (0.205 m half-width) clears the wall it follows
        # into the corners, but the centre keeps 0.45 m from the wall ahead
        for end in (run.path[0], run.path[-1]):
            ahead = min(end[0] - 0.05, 5.95 - end[0], end[1] - 0.05, 4.95 - end[1], key=abs)
            assert 0.2 <= abs(ahead) <= 0.5


def test_wall_runs_keep_close_beside_each_room_wall_and_stop_short_of_what_stands_ahead():
    # the border cells are the walls here: their faces are 5 cm in
    walls, offset = room_faces((0.05, 0.05, 5.95, 4.95)), 0.225
    grid = room(boxes=[(4.5, 0.05, 5.0, 0.6)])  # a box against the south wall
    runs = wall_runs(grid, ~grid.occupied, walls, offset, end_clearance=0.75)
    south = [r for r in runs if r.face == walls[0]]
    assert south and all(np.allclose(r.path[:, 1], 0.05 + offset) for r in south)
    assert all(r.face.outward == pytest.approx(-np.pi / 2) for r in south)  # facing the wall
    for r in south:  # the centre keeps 0.75 m from the west wall and the box ahead
        xs = r.path[:, 0]
        assert xs.min() >= 0.05 + 0.75 - 0.01 and xs.max() <= 4.5 - 0.75 + 0.01  # (the map)
        assert np.ptp(xs) > 2.0
    for wall in walls[1:]:  # one run along each other wall
        (r,) = [r for r in runs if r.face == wall]
        across = r.path[:, 1 - wall.axis]
        assert np.allclose(np.abs(r.path[:, wall.axis] - wall.value), offset)
        assert np.ptp(across) > 2.5  # most of the wall's length
    # the band along the walls swept already: no wall runs
    need = ~grid.occupied & (grid.clearance() > 0.3)
    assert wall_runs(grid, need, walls, offset) == []


def test_a_wall_run_stops_further_short_of_a_bump_mark_than_of_the_known_map():
    # a mark lies where a contact was guessed to be: the wagon's swing round at the run's end
    # gets the room the map cannot vouch for
    (south, *_), offset = room_faces((0.05, 0.05, 9.95, 4.95)), 0.225
    box, mark = (8.5, 0.05, 9.0, 0.6), (3.9, 0.05, 4.2, 0.5)  # both against the south wall
    known, marked = room(w=10.0, boxes=[box]), room(w=10.0, boxes=[box, mark])
    known_free = free_space_of(known)
    runs = wall_runs(
        marked,
        ~marked.occupied,
        [south],
        offset,
        end_clearance=0.45,
        known_free=known_free,
        marked_end_clearance=0.75,
    )
    (west_lo, west_hi), (east_lo, east_hi) = sorted(
        (r.path[:, 0].min(), r.path[:, 0].max()) for r in runs
    )
    assert west_lo == pytest.approx(0.05 + 0.45, abs=0.01)  # the west wall: on the map
    assert west_hi == pytest.approx(3.9 - 0.75, abs=0.01)  # the mark
    assert east_lo == pytest.approx(4.2 + 0.75, abs=0.01)
    assert east_hi == pytest.approx(8.5 - 0.45, abs=0.01)  # the box on the known map
    # without the known map every end keeps the same clearance
    plain = wall_runs(marked, ~marked.occupied, [south], offset, end_clearance=0.45)
    assert sorted(r.path[:, 0].max() for r in plain)[0] == pytest.approx(3.9 - 0.45, abs=0.01)
    with pytest.raises(ValueError, match="give both or neither"):
        wall_runs(marked, ~marked.occupied, [south], offset, known_free=known_free)


@pytest.mark.parametrize("offset", [0.0, -0.1, np.inf, np.nan])
def test_wall_runs_refuse_an_offset_that_is_not_positive(offset):
    grid = room()
    with pytest.raises(ValueError, match="offset must be a finite number > 0"):
        wall_runs(grid, ~grid.occupied, room_faces((0.05, 0.05, 5.95, 4.95)), offset)


def test_a_run_beside_a_sofa_goes_past_its_ends_for_the_nozzle_and_keeps_off_its_edge_on_the_map():
    # a sofa whose front (y = 3.62) lies off the grid's lines: the map has it from y = 3.60
    grid = room(boxes=[(2.0, 3.6, 4.0, 4.5)])
    front = Face(1, 3.62, 2.0, 4.0, np.pi / 2)
    need = ~grid.occupied & (grid.clearance() < 0.25)  # the bands along everything
    (run,) = wall_runs(grid, need, [front], 0.225, extend=0.39)
    assert run.face == front
    assert np.allclose(run.path[:, 1], 3.60 - 0.225)  # from the map's edge: it fits there
    xs = run.path[:, 0]
    assert xs.min() <= 2.0 - 0.3 and xs.max() >= 4.0 + 0.3  # the nozzle trails to both ends
    # only the band alongside the face is the run's: swept there, no run
    beside = np.zeros_like(need)
    beside[:, int(2.0 / RES) : int(4.0 / RES)] = True
    assert wall_runs(grid, need & ~beside, [front], 0.225) == []


def test_a_chair_and_the_table_legs_by_it_are_one_island_whose_hull_gets_side_runs():
    legs = [(x, y, x + 0.05, y + 0.05) for x in (2.35, 2.75, 3.05) for y in (2.1, 2.5)]
    grid = room(boxes=[*legs, (4.5, 1.0, 4.9, 1.4)])  # and a lone box, which has its own sides
    (hull,) = island_hulls(free_space_of(grid), 0.41)
    assert hull.bounds == pytest.approx((2.35, 2.1, 3.1, 2.55))
    need = ~grid.occupied & (grid.clearance() < 0.3)

    def beside_chair(runs):
        return [r for r in runs if shapely.Polygon(hull).distance(LineString(r.path)) < 0.35]

    runs = beside_chair(side_passes(grid, need, [0.28]))
    assert len(runs) >= 3  # beside the legs, each too small to have a side of its own
    for r in runs:  # straight, 0.28 m off the hull
        assert shapely.Polygon(hull).distance(LineString(r.path)) == pytest.approx(0.28, abs=0.03)
    assert beside_chair(side_passes(grid, need, [0.28], island_gap=0.0)) == []


def test_side_runs_reach_a_recess_that_rounded_edge_runs_leave_out():
    # a 1.0 m wide recess between two boxes against the top wall
    grid = room(boxes=[(1.0, 3.9, 2.0, 5.0), (3.0, 3.9, 4.0, 5.0)])
    need = ~grid.occupied
    inside = shapely.box(2.1, 4.0, 2.9, 4.95)

    def in_recess(runs):
        return [r for r in runs if LineString(r.path).intersection(inside).length > 0.3]

    assert in_recess(side_passes(grid, need, [0.23]))
    assert not in_recess(edge_passes(grid, need, [0.23], corner_radius=0.5))


def test_a_pass_whose_band_is_swept_is_no_longer_needed():
    grid = room()
    path = np.array([[1.0, 0.28], [4.0, 0.28]])
    need = ~grid.occupied
    assert still_needed(path, need, grid, 0.24) == pytest.approx(3.0)
    need[:, : int(2.5 / RES)] = False  # swept up to x = 2.5
    assert still_needed(path, need, grid, 0.24) == pytest.approx(1.5, abs=0.06)
    need[:, :] = False
    assert still_needed(path, need, grid, 0.24) == 0.0


def test_the_floor_a_pass_would_sweep_is_what_its_band_holds_still_to_sweep():
    grid = room()
    lane = np.array([[1.0, 2.0], [4.0, 2.0]])
    need = ~grid.occupied
    assert band_area([lane], need, grid, 0.2) == pytest.approx(3.0 * 0.2, rel=0.1)
    # two lanes of a cell count each band once, however the band is split among them
    other = lane + [0.0, 1.0]
    assert band_area([lane, other], need, grid, 0.2) == pytest.approx(1.2, rel=0.1)
    need[:, : int(2.5 / RES)] = False  # swept up to x = 2.5
    assert band_area([lane], need, grid, 0.2) == pytest.approx(1.5 * 0.2, rel=0.1)
    need[:, :] = False
    assert band_area([lane], need, grid, 0.2) == 0.0
    assert band_area([], ~grid.occupied, grid, 0.2) == 0.0


def test_passes_are_ordered_by_the_nearest_entry():
    a = EdgePass(np.array([[5.0, 1.0], [5.0, 3.0]]))
    b = EdgePass(np.array([[1.0, 1.0], [1.0, 3.0]]))
    order = order_passes([a, b], (1.0, 3.2))
    assert order[0][0] is b and np.allclose(order[0][1][0], (1.0, 3.0))  # b driven backwards
    assert order[1][0] is a and np.allclose(order[1][1][0], (5.0, 1.0))  # then from b's end


def test_a_cell_whose_lane_ran_into_something_carries_on_this_side_of_it_first():
    # the lane at y = 0.4 ran into a box at x = 3.3 and the robot backed off to x = 3.1: the
    # cell's piece on this side (its next lanes running back) comes before the piece beyond,
    # although the nearest entry is the piece beyond's
    here = (3.1, 0.4)
    this_side = Cell(((0.57, 0.5, 2.0, 0.3, 3.0), (0.73, 0.5, 2.0, 0.3, 3.0)), axis=0)
    beyond = Cell(((0.4, 3.9, 5.6, 3.5, 5.7), (0.57, 3.9, 5.6, 3.5, 5.7)), axis=0)
    assert order_passes([this_side, beyond], here)[0][0] is beyond
    next_lane = np.array([[5.68, 0.57], [0.32, 0.57]])  # the cell's next lane, running back
    order = order_passes([this_side, beyond], here, carry_on=next_lane)
    assert [p for p, _ in order] == [this_side, beyond]
    first = order[0][1][0]
    assert np.allclose(first, [[2.39, 0.57], [0.3, 0.57]])  # its first lane runs back, too
    # nothing on this side within reach: the nearest first, as before
    far = Cell(((2.0, 0.5, 1.0, 0.3, 1.5),), axis=0)
    order = order_passes([far, beyond], here, carry_on=next_lane, carry_on_reach=1.0)
    assert order[0][0] is beyond


def test_nothing_needed_means_no_passes():
    grid = room()
    need = np.zeros(grid.shape, dtype=bool)
    assert lane_cells(grid, need, (0, 0, 6, 5)) == []
    assert edge_passes(grid, need, [0.23]) == []
    assert side_passes(grid, need, [0.23]) == []


def test_a_cell_lane_ends_where_the_nozzle_gets_to_the_end_of_what_is_needed():
    cell = Cell(((1.0, 0.5, 2.0, 0.4, 2.6),), axis=0, extend=0.39)
    (lane,) = cell.lanes
    assert np.allclose(lane, [[0.4, 1.0], [2.39, 1.0]])  # start at the free end, 0.39 beyond


@pytest.mark.parametrize("gap", [-0.1, np.nan, np.inf])
def test_an_island_gap_that_is_no_distance_is_refused(gap):
    grid = room(boxes=[(2.0, 2.0, 2.05, 2.05), (2.2, 2.0, 2.25, 2.05)])
    with pytest.raises(ValueError, match="gap must be a finite number >= 0"):
        island_hulls(free_space_of(grid), gap)
