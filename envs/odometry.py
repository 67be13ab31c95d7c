"""Dead reckoning from the wheel encoders, as the Cye did it: the pose drifts with wheel slip.

Each update integrates the encoder increments with the midpoint rule. `radius_scale` and
`base_scale` model a loosely calibrated robot (the paper's "loosely calibrated position
sensors"); `tick_noise` adds encoder quantisation-like noise per update.
"""

from __future__ import annotations

import math

import numpy as np


class Odometry:
    """Differential-drive dead reckoning: (x, y, theta) from left/right wheel angles."""

    def __init__(self, wheel_radius: float, wheel_base: float) -> None:
        self.wheel_radius = wheel_radius
        self.wheel_base = wheel_base
        self.radius_scale = (1.0, 1.0)
        self.base_scale = 1.0
        self.tick_noise = 0.0
        self._rng: np.random.Generator | None = None
        self._noise = []
        self._next = 0
        self.reset(0.0, 0.0, 0.0, 0.0, 0.0)

    def calibrate(
        self, rng: np.random.Generator, radius_error: float, base_error: float, tick_noise: float
    ) -> None:
        """Draw this episode's calibration errors (relative std devs) from `rng`."""
        self._rng = rng
        self.radius_scale = tuple(1.0 + radius_error * rng.standard_normal(2))  # type: ignore[assignment]
        self.base_scale = 1.0 + base_error * rng.standard_normal()
        self.tick_noise = tick_noise
        self._noise: list[list[float]] = []
        self._next = 0

    def reset(self, x: float, y: float, theta: float, left: float, right: float) -> None:
        """Set the pose estimate and the encoder readings it corresponds to."""
        self.x, self.y, self.theta = x, y, theta
        self._left, self._right = left, right
        self.v = 0.0
        self.omega = 0.0

    def update(self, left: float, right: float, dt: float) -> None:
        """Integrate new encoder readings (rad) taken `dt` seconds after the previous ones."""
        d_left = (left - self._left) * self.wheel_radius * self.radius_scale[0]
        d_right = (right - self._right) * self.wheel_radius * self.radius_scale[1]
        self._left, self._right = left, right
        if self.tick_noise and self._rng is not None:
            if self._next >= len(self._noise):  # draw in batches: one rng call per 512 ticks
                self._noise = (self._rng.standard_normal((512, 2)) * self.tick_noise).tolist()
                self._next = 0
            noise = self._noise[self._next]
            self._next += 1
            d_left += noise[0]
            d_right += noise[1]
        ds = 0.5 * (d_left + d_right)
        dtheta = (d_right - d_left) / (self.wheel_base * self.base_scale)
        mid = self.theta + 0.5 * dtheta
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.theta = math.atan2(math.sin(self.theta + dtheta), math.cos(self.theta + dtheta))
        if dt > 0:
            self.v = ds / dt
            self.omega = dtheta / dt
