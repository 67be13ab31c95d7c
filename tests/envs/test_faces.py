"""Faces a robot can square up against: a room's walls, and the sides of box furniture that
stands on the floor square to the room."""

import math

import gymnasium as gym
import pytest

from cye.envs.faces import Face, furniture_faces, room_faces
from cye.types import AreaCoverage


def test_a_room_has_the_inner_faces_of_its_four_walls_each_faced_from_inside():
    south, east, north, west = room_faces((0.0, 0.0, 6.0, 5.0))
    assert south == Face(1, 0.0, 0.0, 6.0, -math.pi / 2)  # faced heading south
    assert east == Face(0, 6.0, 0.0, 5.0, 0.0)
    assert north == Face(1, 5.0, 0.0, 6.0, math.pi / 2)
    assert west == Face(0, 0.0, 0.0, 5.0, math.pi)
    for face in (south, east, north, west):  # inward points back into the room
        assert face.inward @ [math.cos(face.outward), math.sin(face.outward)] == -1.0


@pytest.mark.parametrize(
    "walls, message",
    [
        ((0.05, 0.05, 5.95), r"walls must be four finite numbers .* got \(0.05, 0.05"),
        ((0.05, math.nan, 5.95, 4.95), r"walls must be four finite numbers"),
        (("a", 0.05, 5.95, 4.95), r"walls must be four finite numbers"),
        ((5.95, 0.05, 0.05, 4.95), r"with x0 < x1 and y0 < y1, got \(5.95"),
    ],
)
def test_walls_that_are_no_rectangle_are_refused(walls, message):
    with pytest.raises(ValueError, match=message):
        room_faces(walls)


def _box(name, pos, size, **extra):
    return {"name": name, "type": "box", "pos": pos, "size": size, **extra}


def test_a_box_on_the_floor_has_four_faces_spanning_its_sides():
    faces = furniture_faces([_box("shelf", [5.8, 2.8, 0.9], [0.18, 0.6, 0.9])], height=0.145)
    west, east, south, north = faces
    assert west == Face(0, pytest.approx(5.62), pytest.approx(2.2), pytest.approx(3.4), 0.0)
    assert east.outward == math.pi and east.value == pytest.approx(5.98)
    assert (south.axis, south.value, south.outward) == (1, pytest.approx(2.2), math.pi / 2)
    assert (north.lo, north.hi) == (pytest.approx(5.62), pytest.approx(5.98))


def test_a_box_turned_a_quarter_turn_swaps_its_extents():
    (west, *_) = furniture_faces(
        [_box("bed", [2.0, 2.0, 0.2], [1.0, 0.5, 0.2], yaw=math.pi / 2)], height=0.145
    )
    assert (west.value, west.lo, west.hi) == pytest.approx((1.5, 1.0, 3.0))


def test_what_the_robot_drives_under_or_cannot_square_up_against_has_no_face():
    furniture = [
        _box("table_top", [3.6, 2.3, 0.72], [0.6, 0.4, 0.02]),  # overhead
        _box("crate", [1.0, 1.0, 0.2], [0.2, 0.2, 0.2], yaw=0.5),  # not square to the walls
        {"name": "plant", "type": "cylinder", "pos": [5.6, 0.4, 0.25], "size": [0.18, 0.25]},
        {"name": "chair", "type": "chair", "pos": [2.55, 2.3]},  # legs
    ]
    assert furniture_faces(furniture, height=0.145) == ()


def test_coverage_in_the_living_room_may_square_up_against_the_sofa():
    env = gym.make("cye/Interactive-v0", room="living_room").unwrapped
    env.reset(seed=0)
    env.step(AreaCoverage(0.0, 0.0, 6.0, 5.0))
    sofa_front = Face(1, pytest.approx(4.05), pytest.approx(2.0), pytest.approx(4.0), math.pi / 2)
    assert sofa_front in env._controller.furniture_faces
    assert env._controller.wall_faces == room_faces((0.0, 0.0, 6.0, 5.0))
    env.close()


@pytest.mark.parametrize("height", [math.nan, math.inf])
def test_a_height_that_is_no_number_is_refused(height):
    with pytest.raises(ValueError, match="height must be a finite number"):
        furniture_faces([_box("shelf", [5.8, 2.8, 0.9], [0.18, 0.6, 0.9])], height=height)
