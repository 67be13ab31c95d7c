"""Dead reckoning from the wheel encoders, as the Cye did it.

Its error has the physical sources of a real differential drive (Borenstein & Feng's
systematic / non-systematic split, the model behind UMBmark):

* **encoder resolution**: the encoders count `ticks` per wheel revolution; the odometry sees
  the wheel angle rounded down to a whole count (a bounded error, it does not accumulate);
* **calibration residuals** (systematic): the wheel radii and the wheel base the odometry uses
  differ from the effective ones by relative errors drawn once per episode
  (`calibrate`): a calibrated robot, not a perfect one; what the robot learns of them at its
  dock comes out again (`recalibrate`, `cye.envs.odometry_calibration`);
* **slip** (non-systematic): nothing here; it comes from the simulated tyre contacts (wheels
  spinning against furniture, skidding when the towed wagon pulls), so the encoders report
  wheel turns the floor did not see.

`tick_noise` (off by default) adds a random travel error per update, for studies of a noisier
robot; it has no physical counterpart in the Cye model.
"""

from __future__ import annotations

import math

import numpy as np


class Odometry:
    """Differential-drive dead reckoning: (x, y, theta) from left/right wheel angles (rad)."""

    def __init__(self, wheel_radius: float, wheel_base: float, ticks: int = 0) -> None:
        if ticks < 0:
            raise ValueError(f"ticks must be >= 0 (0: exact angles), got {ticks}")
        self.wheel_radius = wheel_radius
        self.wheel_base = wheel_base
        self.ticks = int(ticks)
        self._tick = 2.0 * math.pi / self.ticks if self.ticks else 0.0
        self.radius_scale = (1.0, 1.0)
        self.base_scale = 1.0
        self.tick_noise = 0.0
        self._rng: np.random.Generator | None = None
        self._noise: list[list[float]] = []
        self._next = 0
        self.distance = 0.0  # |travel| of the axle centre integrated since the last reset (m)
        self.turned = 0.0  # |rotation| integrated since the last reset (rad)
        self.reset(0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def tick_angle(self) -> float:
        """Wheel angle (rad) of one encoder count; 0 when angles are read exactly."""
        return 2.0 * math.pi / self.ticks if self.ticks else 0.0

    def calibrate(
        self,
        rng: np.random.Generator,
        radius_error: float,
        base_error: float,
        tick_noise: float = 0.0,
    ) -> None:
        """Draw this episode's calibration residuals (relative std devs) from `rng`."""
        self._rng = rng
        self.radius_scale = tuple(1.0 + radius_error * rng.standard_normal(2))  # type: ignore[assignment]
        self.base_scale = 1.0 + base_error * rng.standard_normal()
        self.tick_noise = tick_noise
        self._noise = []
        self._next = 0

    def recalibrate(self, residuals: np.ndarray) -> None:
        """Take estimated calibration residuals (e_l, e_r, e_b), relative errors of the radii
        and the wheel base in use, out of the calibration (`cye.envs.odometry_calibration`)."""
        e_l, e_r, e_b = (float(v) for v in residuals)
        left, right = self.radius_scale
        self.radius_scale = (left / (1.0 + e_l), right / (1.0 + e_r))
        self.base_scale /= 1.0 + e_b

    def count(self, angle: float) -> float:
        """The encoder's reading of a wheel angle: whole counts, as an angle (rad)."""
        step = self._tick
        if not step:
            return angle
        return math.floor(angle / step) * step

    def reset(self, x: float, y: float, theta: float, left: float, right: float) -> None:
        """Set the pose estimate and the wheel angles (rad) it corresponds to."""
        self.x, self.y, self.theta = x, y, theta
        self._left, self._right = self.count(left), self.count(right)
        self.v = 0.0
        self.omega = 0.0
        self.last_increments = (0.0, 0.0)

    def update(self, left: float, right: float, dt: float) -> None:
        """Integrate new wheel angles (rad) read `dt` seconds after the previous ones."""
        left, right = self.count(left), self.count(right)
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
        self.last_increments = (d_left, d_right)
        ds = 0.5 * (d_left + d_right)
        dtheta = (d_right - d_left) / (self.wheel_base * self.base_scale)
        mid = self.theta + 0.5 * dtheta
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.theta = math.atan2(math.sin(self.theta + dtheta), math.cos(self.theta + dtheta))
        self.distance += abs(ds)
        self.turned += abs(dtheta)
        if dt > 0:
            self.v = ds / dt
            self.omega = dtheta / dt
