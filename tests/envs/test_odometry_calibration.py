"""Self-calibration at the dock: a dock fix measures the calibration residuals through the
sensitivity the pose uncertainty follows along the path; the estimate comes out of the
odometry, and the error bound then assumes only what is still unknown."""

import math

import gymnasium as gym
import numpy as np
import pytest

from cye.envs.odometry import Odometry
from cye.envs.odometry_calibration import OdometryCalibration
from cye.envs.pose_uncertainty import PoseUncertainty
from cye.envs.rollout import run_primitive
from cye.types import GoHome, Move, Turn

R, B = 0.065, 0.394


def _lanes(odometry: Odometry, truth: Odometry, u: PoseUncertainty, lanes: int = 4) -> None:
    """Drive 3 m lanes back and forth (turning in place between them), feeding the same wheel
    angles to a miscalibrated odometry and to a perfect one (the truth)."""
    left = right = 0.0
    step = 0.01 / R

    def advance(dl: float, dr: float) -> None:
        nonlocal left, right
        before = odometry.theta
        left, right = left + dl, right + dr
        odometry.update(left, right, 0.02)
        truth.update(left, right, 0.02)
        u.update(*odometry.last_increments, before)

    for lane in range(lanes):
        for _ in range(300):
            advance(step, step)
        turn = (math.pi / 200) * B / 2 / R * (1 if lane % 2 == 0 else -1)
        for _ in range(200):
            advance(-turn, turn)


def _drifted(residuals: tuple[float, float, float]):
    odometry, truth = Odometry(R, B), Odometry(R, B)
    odometry.radius_scale = (1 + residuals[0], 1 + residuals[1])
    odometry.base_scale = 1 + residuals[2]
    u = PoseUncertainty(B, radius_error=0.001, base_error=0.003)
    _lanes(odometry, truth, u)
    return odometry, truth, u


def _heading_drift(odometry: Odometry, truth: Odometry) -> float:
    d = truth.theta - odometry.theta
    return math.atan2(math.sin(d), math.cos(d))


def test_a_dock_fix_estimates_the_wheel_mismatch_that_bent_the_lanes():
    residuals = (-0.001, 0.001, 0.0)
    odometry, truth, u = _drifted(residuals)
    cal = OdometryCalibration(radius_error=0.001, base_error=0.003)
    before = cal.P.copy()
    estimate = cal.update(np.array([_heading_drift(odometry, truth)]), u.J[2:], u.Q[2:, 2:])
    assert estimate is not None and cal.updates == 1
    mismatch = estimate[1] - estimate[0]  # what bends straight runs
    assert mismatch == pytest.approx(residuals[1] - residuals[0], rel=0.3)
    d = np.array([-1.0, 1.0, 0.0]) / math.sqrt(2.0)
    assert d @ cal.P @ d < 0.5 * (d @ before @ d)  # that direction is now known much better


def test_taking_the_estimate_out_of_the_odometry_stops_the_drift():
    odometry, truth, u = _drifted((-0.001, 0.001, 0.0))
    cal = OdometryCalibration(radius_error=0.001, base_error=0.003)
    estimate = cal.update(np.array([_heading_drift(odometry, truth)]), u.J[2:], u.Q[2:, 2:])
    drift = abs(_heading_drift(odometry, truth))
    odometry.recalibrate(estimate)
    odometry.reset(truth.x, truth.y, truth.theta, 0.0, 0.0)  # the dock's fix
    truth.reset(truth.x, truth.y, truth.theta, 0.0, 0.0)
    _lanes(odometry, truth, PoseUncertainty(B, 0.001, 0.003))
    assert abs(_heading_drift(odometry, truth)) < 0.3 * drift


def test_a_fix_the_model_cannot_explain_is_not_used():
    odometry, truth, u = _drifted((-0.001, 0.001, 0.0))
    cal = OdometryCalibration(radius_error=0.001, base_error=0.003)
    before = cal.P.copy()
    pushed = np.array([_heading_drift(odometry, truth) + math.radians(30.0)])  # it was shoved
    assert cal.update(pushed, u.J[2:], u.Q[2:, 2:]) is None
    assert cal.rejected == 1 and cal.updates == 0
    assert np.array_equal(cal.P, before)


def test_a_fix_without_travel_tells_nothing():
    cal = OdometryCalibration(radius_error=0.001, base_error=0.003)
    assert cal.update(np.zeros(1), np.zeros((1, 3)), np.zeros((1, 1))) is None
    assert cal.updates == 0


def test_negative_calibration_specs_are_refused():
    with pytest.raises(ValueError, match="calibration std devs must be >= 0"):
        OdometryCalibration(radius_error=-0.001, base_error=0.003)


def _drive_lanes_and_go_home(self_calibrate: bool):
    env = gym.make(
        "cye/Interactive-v0",
        room="empty_room",
        wheel_radius_error=0.001,
        wheel_base_error=0.003,
        self_calibrate=self_calibrate,
    ).unwrapped
    env.reset(seed=0, options={"start": (1.0, 1.0, 0.0)})
    env.odometry.radius_scale, env.odometry.base_scale = (1.0 - 0.001, 1.0 + 0.001), 1.0
    spec = env.pose_uncertainty.calibration.copy()
    for k in range(2):
        sign = 1.0 if k % 2 == 0 else -1.0
        run_primitive(env, Move(v=0.5, duration=6.0))
        run_primitive(env, Turn(omega=sign, duration=math.pi / 2))
        run_primitive(env, Move(v=0.3, duration=1.0))
        run_primitive(env, Turn(omega=sign, duration=math.pi / 2))
    run = run_primitive(env, GoHome())
    assert run.info["primitive"]["status"] == "succeeded"
    return env, spec


def test_the_dock_calibrates_the_odometry_and_the_error_bound_then_grows_slower():
    env, spec = _drive_lanes_and_go_home(self_calibrate=True)
    left, right = env.odometry.radius_scale
    assert env.odometry_calibration.updates == 1
    assert abs(right - left) < 0.5 * 0.002  # most of the mismatch is gone
    d = np.array([-1.0, 1.0, 0.0]) / math.sqrt(2.0)
    assert d @ env.pose_uncertainty.calibration @ d < 0.8 * (d @ spec @ d)


def test_without_self_calibration_the_dock_only_rezeroes():
    env, spec = _drive_lanes_and_go_home(self_calibrate=False)
    assert env.odometry.radius_scale == (1.0 - 0.001, 1.0 + 0.001)
    assert env.odometry_calibration.updates == 0
    assert np.array_equal(env.pose_uncertainty.calibration, spec)


@pytest.mark.parametrize(
    "z, J, Q, words",
    [
        ([math.nan], np.ones((1, 3)), np.eye(1), "z must be finite"),
        ([0.01], np.full((1, 3), math.inf), np.eye(1), "J must be finite"),
        ([0.01], np.ones((2, 3)), np.eye(1), "got shapes"),  # J's rows do not match z
        ([0.01, 0.02], np.ones((2, 3)), np.eye(1), "got shapes"),  # nor Q's
        (np.zeros(4), np.ones((4, 3)), np.eye(4), "got shapes"),  # a pose has 3 rows at most
    ],
)
def test_a_malformed_dock_fix_is_refused_and_changes_nothing(z, J, Q, words):
    cal = OdometryCalibration(radius_error=0.001, base_error=0.003)
    before = cal.P.copy()
    with pytest.raises(ValueError, match=words):
        cal.update(np.asarray(z), J, Q)
    assert np.array_equal(cal.P, before) and cal.updates == cal.rejected == 0
