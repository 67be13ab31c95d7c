"""Dead reckoning drifts from physical sources only, and the robot knows how uncertain it is."""

import math

import gymnasium as gym
import numpy as np
import pytest

from cye.envs.occupancy import OccupancyGrid
from cye.envs.odometry import Odometry
from cye.envs.pose_uncertainty import PoseUncertainty
from cye.envs.rollout import run_primitive
from cye.envs.swept_belief import SweptBelief
from cye.types import Move, Turn


def test_the_encoders_count_whole_ticks():
    odo = Odometry(0.065, 0.394, ticks=2048)
    step = 2 * math.pi / 2048
    assert odo.count(10.5 * step) == pytest.approx(10 * step)
    assert odo.count(-0.5 * step) == pytest.approx(-step)
    odo.reset(0, 0, 0, 0.0, 0.0)
    odo.update(0.4 * step, 0.4 * step, 0.02)  # less than a tick: no travel seen yet
    assert odo.x == 0.0


def test_calibration_residuals_bend_a_straight_drive_as_a_radius_mismatch_does():
    odo = Odometry(0.065, 0.394)
    odo.radius_scale = (1.001, 1.0)  # the left wheel believed 0.1 % larger
    odo.reset(0, 0, 0, 0.0, 0.0)
    for k in range(1, 101):  # both wheels truly roll 10 m
        angle = k * 0.1 / 0.065
        odo.update(angle, angle, 0.1)
    assert odo.theta == pytest.approx(-0.001 * 10.0 / 0.394, rel=0.02)  # 0.1 % x 10 m / b


def _errors(env):
    t, o = env.true_pose, env.odometry_pose
    return math.hypot(o.x - t.x, o.y - t.y), abs(math.remainder(o.theta - t.theta, 2 * math.pi))


def test_a_perfectly_calibrated_robot_barely_drifts_on_open_floor():
    """The model's own artefacts: straight 4 m and two spins in place, no contact."""
    env = gym.make(
        "cye/Interactive-v0",
        room="empty_room",
        wheel_radius_error=0.0,
        wheel_base_error=0.0,
        encoder_ticks=0,
        start_noise=0.0,
    ).unwrapped
    env.reset(seed=0, options={"start": (0.8, 2.5, 0.0)})
    run_primitive(env, Move(v=0.6, duration=4.0 / 0.6))
    run_primitive(env, Move(v=0.0, duration=1.0))
    pos, head = _errors(env)
    assert pos < 0.01 * 4.0 and math.degrees(head) < 0.1  # < 1 % and a tenth of a degree
    env.reset(seed=0, options={"start": (3.0, 2.5, 0.0)})
    run_primitive(env, Turn(omega=1.5, duration=4 * math.pi / 1.5))
    run_primitive(env, Move(v=0.0, duration=1.0))
    _, head = _errors(env)
    assert head < 0.005 * 4 * math.pi  # < 0.5 % of the angle turned


def test_the_pose_uncertainty_grows_with_travel_and_the_dock_zeroes_it():
    u = PoseUncertainty(0.394, radius_error=0.0005, base_error=0.002)
    sigmas = []
    for _ in range(3):
        for _ in range(500):
            u.update(0.01, 0.01, 0.0)
        sigmas.append(u.position_sigma)
    assert sigmas[0] < sigmas[1] < sigmas[2]
    assert u.heading_sigma > 0
    u.reset()
    assert u.position_sigma == 0.0 and u.heading_sigma == 0.0


def test_driving_back_and_forth_cancels_part_of_the_systematic_error():
    """Lanes driven both ways: the radius mismatch bends them opposite ways, which a scalar
    'error grows with distance' bound would miss (the sensitivity J follows the path)."""
    b = 0.394
    there_and_back = PoseUncertainty(b, 0.001, 0.0, slip_per_metre=0.0, slip_per_radian=0.0)
    straight_on = PoseUncertainty(b, 0.001, 0.0, slip_per_metre=0.0, slip_per_radian=0.0)
    theta = 0.0
    for leg in range(2):
        for _ in range(500):
            there_and_back.update(0.01, 0.01, theta)
            straight_on.update(0.01, 0.01, 0.0)
        if leg == 0:  # turn round in place
            for _ in range(100):
                d = math.pi / 100 * b / 2
                there_and_back.update(-d, d, theta)
                theta += math.pi / 100
    assert there_and_back.position_sigma < straight_on.position_sigma


def test_the_wagon_model_lines_up_behind_a_robot_driving_straight():
    belief = SweptBelief(OccupancyGrid(np.zeros((40, 40), dtype=bool), 0.05))
    belief.update(1.0, 1.0, 0.0, 0.0, 0.0, 0.02)
    belief.phi = 1.0  # the wagon swung out
    for k in range(200):
        belief.update(1.0 + 0.01 * k, 1.0, 0.0, 0.5, 0.0, 0.02)
    assert abs(belief.phi) < 0.05
    assert belief.swept.any()


def test_the_wagon_swing_is_predicted_against_a_wall_behind():
    occ = np.zeros((40, 40), dtype=bool)
    occ[:, :4] = True  # a wall at x < 0.2
    grid = OccupancyGrid(occ, 0.05)
    belief = SweptBelief(grid)

    def occupied(pts):
        cols = np.floor(pts[:, 0] / 0.05).astype(int)
        return occ[np.clip(np.floor(pts[:, 1] / 0.05).astype(int), 0, 39), np.clip(cols, 0, 39)]

    # facing away from the wall 0.55 m off it, the wagon trails towards it
    belief.phi = 0.0
    assert not belief.swing_clear(0.75, 1.0, 0.0, math.pi, occupied)
    belief.phi = 0.0
    assert belief.swing_clear(1.6, 1.0, 0.0, math.pi, occupied)


def test_a_turn_round_a_circle_is_checked_where_the_robot_goes_on_it():
    occ = np.zeros((40, 40), dtype=bool)
    occ[:, 20:] = True  # a wall at x > 1.0
    belief = SweptBelief(OccupancyGrid(occ, 0.05))

    def occupied(pts):
        cols = np.clip(np.floor(pts[:, 0] / 0.05).astype(int), 0, 39)
        return occ[np.clip(np.floor(pts[:, 1] / 0.05).astype(int), 0, 39), cols]

    # facing the wall 0.4 m off it: the wagon swings round towards it with room in place and
    # round a circle of half a lane's spacing, but not round one that takes the robot 0.3 m on
    assert belief.swing_clear(0.6, 1.0, 0.0, math.pi, occupied, phi=0.0)
    assert belief.swing_clear(0.6, 1.0, 0.0, math.pi, occupied, phi=0.0, radius=0.0825)
    assert not belief.swing_clear(0.6, 1.0, 0.0, math.pi, occupied, phi=0.0, radius=0.3)
    # driving on as it turns pulls the wagon round after the robot: it swings out less
    in_place = belief.phi_after_turn(0.0, math.pi / 2, phi=0.0)
    assert in_place < belief.phi_after_turn(0.0, math.pi / 2, phi=0.0, radius=0.3) < math.pi / 2


def test_turning_in_place_swings_the_wagon_out_to_the_hitch_pins_stop():
    belief = SweptBelief(OccupancyGrid(np.zeros((40, 40), dtype=bool), 0.05))
    assert belief.phi_after_turn(0.0, 0.0, phi=0.3) == pytest.approx(0.3)
    # the pin behind the axle swings the other way: the wagon turns against the robot
    quarter = belief.phi_after_turn(0.0, math.pi / 2, phi=0.0)
    assert quarter < 0.0
    belief.phi = 0.0
    assert belief.phi_after_turn(0.0, math.pi / 2) == pytest.approx(quarter)  # the model's own
    # until the pin stops it
    assert 3.0 - belief.phi_after_turn(0.0, 3.0, phi=0.0) == pytest.approx(belief.hitch_range)
