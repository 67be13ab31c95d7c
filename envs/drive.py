"""Differential drive with the Cye's limits: body velocity (v, omega) <-> wheel speeds."""

from __future__ import annotations

import math


class DiffDrive:
    """Converts a commanded body velocity into wheel speeds, with acceleration limits.

    Commands are slewed to at most `max_accel` (m/s^2) and `max_alpha` (rad/s^2), and wheel
    speeds are scaled down together when one would exceed `max_wheel_speed`, which keeps the
    path's curvature.
    """

    def __init__(
        self,
        wheel_radius: float,
        wheel_base: float,
        max_wheel_speed: float,
        max_accel: float = 1.5,
        max_alpha: float = 6.0,
    ) -> None:
        self.r = wheel_radius
        self.b = wheel_base
        self.max_wheel_speed = max_wheel_speed
        self.max_accel = max_accel
        self.max_alpha = max_alpha
        self.reset()

    def reset(self) -> None:
        """Stand still."""
        self.v = 0.0
        self.omega = 0.0

    def wheel_speeds(
        self, v: float, omega: float, dt: float, brake: bool = False
    ) -> tuple[float, float]:
        """Slew toward (v, omega) over `dt` and return (left, right) wheel speeds in rad/s.

        `brake` doubles the deceleration limits (Stop brakes hard).
        """
        gain = 2.0 if brake else 1.0
        dv = self.max_accel * gain * dt
        dw = self.max_alpha * gain * dt
        self.v += min(max(v - self.v, -dv), dv)
        self.omega += min(max(omega - self.omega, -dw), dw)
        left = (self.v - 0.5 * self.b * self.omega) / self.r
        right = (self.v + 0.5 * self.b * self.omega) / self.r
        peak = max(abs(left), abs(right))
        if peak > self.max_wheel_speed:
            scale = self.max_wheel_speed / peak
            left *= scale
            right *= scale
            self.v *= scale
            self.omega *= scale
        return left, right


def max_turn_rate(wheel_radius: float, wheel_base: float, max_wheel_speed: float) -> float:
    """Largest in-place angular velocity (rad/s)."""
    return 2.0 * wheel_radius * max_wheel_speed / wheel_base


def heading_error(theta: float, target: float) -> float:
    """Signed smallest angle from `theta` to `target`, in (-pi, pi]."""
    return math.atan2(math.sin(target - theta), math.cos(target - theta))
