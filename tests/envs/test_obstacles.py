"""Unknown obstacles can be dropped, moved and removed mid-episode (`CyeEnv.set_obstacles`).

The world sees a change at once; the robot does not: only its bumper finds the box.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

from cye.envs import world as W
from cye.envs.cye_env import CyeEnvError
from cye.envs.rollout import run_primitive
from cye.envs.world import BEAM_OUTLINE
from cye.errors import CyeError
from cye.types import Continue, Move

START = (2.0, 2.5, 0.0)  # empty room, facing +x; the chassis' front is at x = 2.125
AHEAD = {"x": 2.6, "y": 2.5, "half_x": 0.1, "half_y": 0.3}  # 0.375 m in front of it


def _drive(env, v=0.4, duration=2.0):
    """Run a Move to its end; return the last info."""
    return run_primitive(env, Move(v=v, duration=duration)).info


def _world_state(env):
    d, m = env.data, env.model
    return [
        d.qpos.copy(),
        d.qvel.copy(),
        d.mocap_pos.copy(),
        d.sensordata.copy(),
        m.geom_size.copy(),
        env.unknown_obstacles,
        env.time,
    ]


def _same(a, b):
    return all(
        np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y
        for x, y in zip(a, b, strict=True)
    )


def test_a_box_dropped_ahead_of_a_move_is_bumped_and_collided_with(empty_room):
    empty_room.reset(seed=0, options={"start": START})
    empty_room.set_obstacles([AHEAD])
    assert empty_room.unknown_obstacles == [(2.6, 2.5, 0.1, 0.3)]
    info = _drive(empty_room)
    assert info["bumps"] >= 1 and info["collisions"] >= 1
    assert info["true_pose"][0] < 2.5 - 0.125 + 0.02  # stopped at the box's face
    touch = empty_room._touch_adr[1]  # slot 0's collision sensor (0 is the room's)
    assert empty_room.data.sensordata[touch] > 0
    # the robot's map was not told: the box is unknown to it
    assert not empty_room.known_map.is_occupied(2.6, 2.5)


def test_a_box_larger_than_its_slot_is_solid_to_its_ends(empty_room):
    # a slot is compiled as a 0.15 m box; grown to 0.7 m, its far end must stop the robot too
    # (MuJoCo's mid-phase reads the slot body's bounding box, not only the geom's)
    long_box = {"x": 2.6, "y": 3.1, "half_x": 0.1, "half_y": 0.7}  # ends 0.6 m to either side
    empty_room.reset(seed=0, options={"start": START, "obstacles": [long_box]})
    info = _drive(empty_room)
    assert info["collisions"] >= 1
    assert info["true_pose"][0] < 2.5 - 0.125 + 0.02  # stopped at the box's face


def test_removing_the_box_clears_the_way(empty_room):
    empty_room.reset(seed=0, options={"start": START})
    empty_room.set_obstacles([AHEAD])
    _drive(empty_room)
    empty_room.clear_obstacles()
    assert empty_room.unknown_obstacles == []
    before = empty_room.collisions
    info = _drive(empty_room, duration=2.5)
    assert info["true_pose"][0] > 3.0  # drove through where the box was
    assert info["collisions"] == before and not info["collision"]


def test_the_simulator_sees_a_new_box_at_once():
    env = gym.make("cye/Interactive-v0", room="empty_room", range_sensors=True).unwrapped
    obs, _ = env.reset(seed=0, options={"start": START})
    centre = env._range_adr[len(env._range_adr) // 2]
    assert obs["range"][2] > 3.0
    env.set_obstacles([AHEAD])
    slot = env.world.unknown_geoms[0]
    assert np.allclose(env.data.geom_xpos[slot][:2], (2.6, 2.5))  # what the renderer draws
    edge = START[0] + BEAM_OUTLINE[0]  # the beams start on the robot's outline
    assert env.data.sensordata[centre] == pytest.approx(2.5 - edge, abs=0.01)
    env.set_obstacles([{**AHEAD, "x": 3.6}])  # moved
    assert env.data.sensordata[centre] == pytest.approx(3.5 - edge, abs=0.01)
    env.close()


@pytest.mark.parametrize(
    "obstacles, message",
    [
        ({"x": 1.0, "y": 1.0}, r"obstacles must be a list"),
        ([{"x": 9.0, "y": 1.0}], r"obstacles\[0\] at \(9.0, 1.0\) is outside the room"),
        ([AHEAD, {"x": math.nan, "y": 1.0}], r"obstacles\[1\] must be finite"),
        ([{"x": 1.0}], r"obstacles\[0\] must be \{x, y"),
        ([{"x": 1.0, "y": 1.0, "halfx": 0.3}], r"unknown key\(s\) \['halfx'\]"),
        ([(1.0, 1.0, 2.0, 0.1)], r"half sizes must be in"),
        ([AHEAD] * 5, r"at most 4 obstacles, got 5"),
        ([AHEAD, {"x": 2.1, "y": 2.5}], r"obstacles\[1\] .* would overlap the robot's chassis"),
        ([{"x": 1.6, "y": 2.5, "half_x": 0.05}], r"would overlap the robot's wagon"),
        ([(2.13 + 0.1, 2.5, 0.1, 0.1)], r"keep boxes 0.01 m clear"),  # a touching box
    ],
)
def test_bad_obstacles_raise_and_change_nothing(empty_room, obstacles, message):
    empty_room.reset(seed=0, options={"start": START, "obstacles": [(4.0, 1.0, 0.2, 0.2)]})
    empty_room.step(Continue())
    before = _world_state(empty_room)
    with pytest.raises(ValueError, match=message):
        empty_room.set_obstacles(obstacles)
    assert _same(_world_state(empty_room), before)


def test_add_obstacle_fills_the_free_slots_then_refuses(empty_room):
    empty_room.reset(seed=0, options={"start": START})
    for k in range(4):
        empty_room.add_obstacle(4.0, 0.5 + k, half_y=0.2)
    assert [o[1] for o in empty_room.unknown_obstacles] == [0.5, 1.5, 2.5, 3.5]
    with pytest.raises(ValueError, match="all 4 unknown-obstacle slots are taken"):
        empty_room.add_obstacle(5.0, 4.0)
    empty_room.set_obstacles(empty_room.unknown_obstacles[1:])  # remove the first
    assert len(empty_room.unknown_obstacles) == 3
    with pytest.raises(ValueError, match=r"obstacles\[3\] at \(7.0, 1.0\) is outside"):
        empty_room.add_obstacle(7.0, 1.0)
    assert len(empty_room.unknown_obstacles) == 3


def test_a_box_the_robot_pushes_against_may_stay_while_another_is_added(empty_room):
    empty_room.reset(seed=0, options={"start": START})
    empty_room.set_obstacles([AHEAD])
    _drive(empty_room)  # now pressed against it, within the clearance
    with pytest.raises(ValueError, match="would overlap"):
        empty_room.set_obstacles([{**AHEAD, "x": 2.55}])  # moving it into the robot is refused
    empty_room.add_obstacle(1.0, 4.0)
    assert empty_room.unknown_obstacles[0] == (2.6, 2.5, 0.1, 0.3)


def test_obstacles_need_an_episode(empty_room):
    with pytest.raises(RuntimeError, match=r"reset\(\) before set_obstacles"):
        empty_room.set_obstacles([AHEAD])


def _episode(env, seed, mid=None):
    env.reset(seed=seed, options={"random_obstacles": 1})
    trace = [env.unknown_obstacles]
    for k in range(12):
        if k == 4 and mid is not None:
            env.set_obstacles(mid)
        _, _, _, _, info = env.step(Move(v=0.5, duration=1.0) if k % 6 == 0 else Continue())
        trace.append(info["true_pose"].tolist() + [info["collisions"]])
    return trace


def test_a_reset_afterwards_restores_reset_semantics_and_episodes_stay_deterministic():
    used = gym.make("cye/Interactive-v0").unwrapped
    fresh = gym.make("cye/Interactive-v0").unwrapped
    dropped = [{"x": 1.6, "y": 0.8, "half_x": 0.05, "half_y": 0.4}]  # ahead of the dock
    a = _episode(used, 5, mid=dropped)
    assert a[-1][-1] > 0  # the robot ran into the dropped box
    assert used.unknown_obstacles[0] == (1.6, 0.8, 0.05, 0.4)
    plain = _episode(used, 5)  # the reset puts back what its options say
    assert plain == _episode(fresh, 5) and plain != a
    assert used.unknown_obstacles == fresh.unknown_obstacles == [tuple(plain[0][0])]
    assert _episode(fresh, 5, mid=dropped) == a  # no randomness in set_obstacles
    used.reset(seed=0)
    assert used.unknown_obstacles == []
    slots = used.data.mocap_pos[used.world.unknown_slots]
    assert np.all(slots[:, 2] == W.PARKED_Z)
    fresh.close()
    used.close()


@pytest.mark.parametrize(
    "start, box, part",
    [
        (START, {"x": 2.1, "y": 2.5}, "chassis"),
        (START, {"x": 1.6, "y": 2.5, "half_x": 0.05}, "wagon"),
        (None, {"x": 0.9, "y": 0.75}, "chassis"),  # on the dock, where the robot starts
        (None, {"x": 0.9 + 0.125 + 0.03 + 0.02, "y": 0.75, "half_x": 0.02}, "chassis"),  # noise
    ],
    ids=["on the chassis", "on the wagon", "on the dock", "within the start noise"],
)
def test_a_reset_obstacle_on_the_robot_is_refused_like_a_mid_episode_one(
    empty_room, start, box, part
):
    empty_room.reset(seed=0, options={"start": START, "obstacles": [AHEAD]})
    empty_room.step(Continue())
    before = _world_state(empty_room)
    options = {"obstacles": [box]} | ({"start": start} if start else {})
    with pytest.raises(CyeEnvError, match=f"would overlap the robot's {part}") as err:
        empty_room.reset(seed=1, options=options)
    assert isinstance(err.value, CyeError)
    assert _same(_world_state(empty_room), before)  # nothing changed, not even the seed
    assert empty_room.unknown_obstacles == [tuple(AHEAD.values())]


def test_a_reset_obstacle_just_clear_of_the_start_is_placed(empty_room):
    box = (2.125 + 0.1 + 0.02, 2.5, 0.1, 0.1)  # 0.02 m in front of the chassis
    empty_room.reset(seed=0, options={"start": START, "obstacles": [box]})
    assert empty_room.unknown_obstacles == [box]
