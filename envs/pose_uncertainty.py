"""How far the robot's dead reckoning may be off: a pose covariance propagated along the path.

The robot knows its own error model (`cye.envs.odometry`), not its errors. Dead reckoning
integrates wheel travel d_l, d_r into (x, y, theta); its error has two parts:

* **systematic**: the calibration residuals e = (e_l, e_r, e_b) (relative errors of the left
  and right wheel radius and of the wheel base) are fixed for the episode, so their effect
  on the pose is linear in e and follows the path: ``delta_pose = J e``. J (3 x 3) is
  propagated with the linearised odometry update, J' = A J + B C, where A = d pose' / d pose,
  B = d pose' / d(ds, dtheta) and C = d(ds, dtheta) / d e (the error analysis behind
  Borenstein & Feng's UMBmark). Driving lanes back and forth cancels part of it, which a scalar
  "error grows with distance" bound would miss.
* **random** (slip, quantisation): each wheel's travel errs by a white error of variance
  ``slip_per_metre**2 * |d|``, the heading by one of variance ``slip_per_radian**2 * |dtheta|``
  (the wheels creep while the towed wagon's drag swings round in a turn); bumps add a heading
  and a position kick. Q' = A Q A^T + B N B^T.

``cov = J P J^T + Q``, with P the covariance of the calibration residuals: the spec,
diag(sigma_e^2), until the robot has calibrated itself at the dock
(`cye.envs.odometry_calibration`), which sets `calibration`. `reset` (a dock fix) zeroes J and
Q; `fix` (a wall fix: one coordinate and the heading measured) leaves the other coordinate's
variance in Q (the systematic part's effect from there on is propagated afresh in J).
"""

from __future__ import annotations

import math

import numpy as np


class PoseUncertainty:
    """Propagates the dead-reckoning pose covariance (x, y, theta) of a differential drive."""

    def __init__(
        self,
        wheel_base: float,
        radius_error: float,
        base_error: float,
        slip_per_metre: float = 0.0003,
        slip_per_radian: float = 0.002,
        bump_heading: float = math.radians(1.0),
        bump_position: float = 0.02,
    ) -> None:
        self.wheel_base = wheel_base
        #: covariance P (3 x 3) of the calibration residuals (e_l, e_r, e_b)
        self.calibration = np.diag([radius_error**2, radius_error**2, base_error**2])
        self.slip_per_metre = slip_per_metre
        self.slip_per_radian = slip_per_radian
        self.bump_heading = bump_heading
        self.bump_position = bump_position
        self.reset()

    def reset(self) -> None:
        """The pose is known exactly (the dock fixed it)."""
        self.J = np.zeros((3, 3))
        self.Q = np.zeros((3, 3))
        self.travelled = 0.0  # |ds| summed since the fix (m)

    def update(self, d_left: float, d_right: float, theta_before: float) -> None:
        """One odometry step: wheel travels (m) and the heading before the step (rad)."""
        b = self.wheel_base
        ds = 0.5 * (d_left + d_right)
        dth = (d_right - d_left) / b
        mid = theta_before + 0.5 * dth
        c, s = math.cos(mid), math.sin(mid)
        A = np.array([[1.0, 0.0, -ds * s], [0.0, 1.0, ds * c], [0.0, 0.0, 1.0]])
        B = np.array([[c, -0.5 * ds * s], [s, 0.5 * ds * c], [0.0, 1.0]])
        # d(ds, dtheta) / d(e_l, e_r, e_b): the odometry counts travel the wheels did not make
        C = np.array([[-0.5 * d_left, -0.5 * d_right, 0.0], [d_left / b, -d_right / b, dth]])
        self.J = A @ self.J + B @ C
        k2 = self.slip_per_metre**2
        W = np.array([[0.5, 0.5], [-1.0 / b, 1.0 / b]])  # wheel errors -> (ds, dtheta)
        N = (W * np.array([k2 * abs(d_left), k2 * abs(d_right)])) @ W.T
        N[1, 1] += self.slip_per_radian**2 * abs(dth)
        self.Q = A @ self.Q @ A.T + B @ N @ B.T
        self.travelled += abs(ds)

    def fix(self, axis: int, position: float, heading: float) -> None:
        """A wall fix measured coordinate `axis` (0: x, 1: y) and the heading, with std devs
        `position` (m) and `heading` (rad): those two now err by that much, independently; the
        other coordinate keeps its variance (not shrunk through its modelled correlation with
        the heading: what drifts it is not all in the model)."""
        if axis not in (0, 1) or position <= 0 or heading <= 0:
            raise ValueError(
                f"a fix needs axis 0 or 1 and positive std devs, got {axis}, {position}, {heading}"
            )
        other = 1 - axis
        after = np.zeros((3, 3))
        after[other, other] = self.covariance[other, other]
        after[axis, axis], after[2, 2] = position**2, heading**2
        self.Q = after
        self.J = np.zeros((3, 3))

    def bump(self) -> None:
        """A contact: the wheels may have slipped while the robot pushed."""
        self.Q = self.Q + np.diag(
            [self.bump_position**2, self.bump_position**2, self.bump_heading**2]
        )

    @property
    def covariance(self) -> np.ndarray:
        """(3, 3) covariance of (x, y, theta)."""
        return self.J @ self.calibration @ self.J.T + self.Q

    @property
    def position_sigma(self) -> float:
        """Std dev (m) of the position error along its worst direction."""
        cov = self.covariance
        a, b, c = cov[0, 0], cov[0, 1], cov[1, 1]
        top = 0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b)  # the larger eigenvalue
        return math.sqrt(max(top, 0.0))

    @property
    def heading_sigma(self) -> float:
        """Std dev (rad) of the heading error."""
        return float(math.sqrt(max(self.covariance[2, 2], 0.0)))
