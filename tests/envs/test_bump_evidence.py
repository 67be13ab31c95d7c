"""A bump is evidence with a shelf life, not a wall forever (`Navigator`)."""

import gymnasium as gym
import numpy as np
import pytest

from cye.envs.navigation import Navigator


@pytest.fixture
def nav(living_room):
    living_room.reset(seed=0)
    return Navigator(living_room.known_map, inflation=0.3, bump_memory=100.0)


def test_a_bump_in_free_space_goes_on_the_map(nav):
    assert nav.add_bump(2.0, 1.0)
    assert nav.grid.is_occupied(2.0, 1.0) and nav.bumps == [(2.0, 1.0)]


def test_a_bump_the_known_map_explains_adds_nothing(nav):
    assert not nav.add_bump(0.05, 2.0)  # at the west wall
    assert not nav.add_bump(5.7, 2.8)  # the bookshelf
    assert nav.bumps == []
    # brushing a wall with its side: the robot's centre a chassis' half-width off the wall
    assert not nav.add_bump(0.6, 2.0, robot=(0.28, 2.0))


def test_bumps_are_forgotten_after_their_memory(nav):
    nav.tick(10.0, 4.0, 4.0)
    nav.add_bump(2.0, 1.0)
    nav.tick(100.0, 4.0, 4.0)
    assert nav.bumps == [(2.0, 1.0)]
    nav.tick(111.0, 4.0, 4.0)
    assert nav.bumps == [] and not nav.grid.is_occupied(2.0, 1.0)


def test_the_newest_bump_near_a_spot_is_the_latest_laid_within_reach(nav):
    assert nav.newest_bump_near(2.0, 1.0, 1.0) is None  # none laid
    nav.tick(10.0, 4.0, 4.0)
    nav.add_bump(2.0, 1.0)
    nav.tick(20.0, 4.0, 4.0)
    nav.add_bump(2.5, 1.0)
    nav.add_bump(3.5, 2.5)  # laid then too, but out of reach
    assert nav.newest_bump_near(2.0, 1.0, 1.0) == 20.0
    assert nav.newest_bump_near(2.0, 1.0, 0.3) == 10.0
    assert nav.newest_bump_near(0.5, 4.0, 1.0) is None


def test_a_bump_is_contradicted_by_the_robot_standing_where_it_was_marked(nav):
    nav.add_bump(2.0, 1.0)
    nav.add_bump(4.0, 1.0)
    version = nav.version
    nav.tick(1.0, 2.02, 1.01)  # the robot believes it stands inside the first disc
    assert nav.bumps == [(4.0, 1.0)] and nav.version > version


def test_the_env_forgets_stale_bumps_as_time_passes():
    env = gym.make("cye/Interactive-v0", room="empty_room").unwrapped
    env.reset(seed=0)
    env.nav.bump_memory = 1.0
    env.nav.add_bump(4.0, 4.0)
    for _ in range(6):
        env.step((0, 0))
    assert env.nav.bumps == [] and np.all(env.nav.grid.occupied == env.known_map.occupied)


def test_marks_round_a_robot_they_wall_in_can_be_forgotten(nav):
    ring = [(1.6 + 0.45 * np.cos(a), 1.2 + 0.45 * np.sin(a)) for a in np.linspace(0, 6, 8)]
    far = (4.5, 1.0)
    assert all(nav.add_bump(x, y) for x, y in [*ring, far])
    assert nav.forget_bumps_near(1.6, 1.2, radius=1.0) == len(ring)
    assert nav.bumps == [far]  # the mark elsewhere stays
    assert not nav.grid.is_occupied(*ring[0]) and nav.grid.is_occupied(*far)
    assert nav.forget_bumps_near(1.6, 1.2, radius=1.0) == 0
