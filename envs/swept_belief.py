"""What the robot believes its nozzle has swept, from its own pose estimate.

The Cye knows neither the true pose nor the wagon's angle (it had no hitch sensor), so it
predicts the nozzle with a kinematic trailer model driven by the odometry: the wagon hangs on
a pin `hitch` m behind the axle and trails like a trailer whose wheels are `trailer_length` m
behind the pin,

    d(phi)/dt = (v sin(theta - phi) - hitch * omega * cos(theta - phi)) / trailer_length,

held within the pin's range (`hitch_range`, rad, as in assets/cye.xml), and the nozzle lies
`nozzle_back` m behind the pin along phi. Each update marks the cells under
a nozzle of `width` (a little narrower than the real 0.30 m, to allow for the model's error)
as swept. The coverage planner trims its passes to what is not swept yet.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from .occupancy import OccupancyGrid

#: The radius (m) a turn's centre moves round: one for the whole turn, or one for each angle
#: (rad) turned so far.
Radius = float | Callable[[float], float]
#: How far (m) the wagon's predicted swing must keep off what the map marks (`swing_clear`).
SWING_MARGIN = 0.06


class SweptBelief:
    """Believed-swept cells of a grid (same shape as the robot's map)."""

    def __init__(
        self,
        grid: OccupancyGrid,
        hitch: float = 0.125,
        trailer_length: float = 0.32,
        nozzle_back: float = 0.265,
        width: float = 0.26,
        hitch_range: float = 2.3,
    ) -> None:
        self.resolution = grid.resolution
        self.origin = grid.origin
        self.swept = np.zeros(grid.shape, dtype=bool)
        self.hitch = hitch
        self.trailer_length = trailer_length
        self.hitch_range = hitch_range
        self.nozzle_back = nozzle_back
        n = max(2, int(math.ceil(width / self.resolution)) + 1)
        self._offsets = np.linspace(-width / 2, width / 2, n)
        self.phi: float | None = None

    def _limited(self, theta: float, phi: float) -> float:
        """`phi` held within the hitch pin's range of the robot's heading."""
        d = math.atan2(math.sin(theta - phi), math.cos(theta - phi))
        if abs(d) <= self.hitch_range:
            return phi
        return theta - math.copysign(self.hitch_range, d)

    def nozzle(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """Predicted nozzle centre (x, y) and wagon heading for the robot pose given."""
        phi = theta if self.phi is None else self.phi
        hx, hy = x - self.hitch * math.cos(theta), y - self.hitch * math.sin(theta)
        return hx - self.nozzle_back * math.cos(phi), hy - self.nozzle_back * math.sin(phi), phi

    def update(self, x: float, y: float, theta: float, v: float, omega: float, dt: float) -> None:
        """Advance the wagon model by `dt` at body velocity (v, omega) and mark the nozzle."""
        if self.phi is None:
            self.phi = theta  # assume the wagon trails straight when first seen
        d = math.atan2(math.sin(theta - self.phi), math.cos(theta - self.phi))
        rate = (v * math.sin(d) - self.hitch * omega * math.cos(d)) / self.trailer_length
        self.phi = self._limited(theta, self.phi + rate * dt)
        nx, ny, phi = self.nozzle(x, y, theta)
        ax, ay = -math.sin(phi), math.cos(phi)
        cols = ((nx + self._offsets * ax - self.origin[0]) / self.resolution).astype(np.intp)
        rows = ((ny + self._offsets * ay - self.origin[1]) / self.resolution).astype(np.intp)
        h, w = self.swept.shape
        ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        self.swept[rows[ok], cols[ok]] = True

    def _turning(
        self, theta: float, phi: float, turn: float, radius: Radius = 0.0
    ) -> Iterator[tuple[float, float, float, float]]:
        """(x, y offset of the robot from where it began, its heading, the wagon's heading)
        every 0.05 rad of a turn by `turn` (rad, signed) on which the robot's centre moves
        ahead round `radius` m (0: a turn in place, v = 0; a function: the radius where the
        robot has turned that far, rad): the trailer model."""
        n = max(1, int(math.ceil(abs(turn) / 0.05)))
        step = turn / n
        x = y = 0.0
        for k in range(n):
            r = radius((k + 0.5) * abs(step)) if callable(radius) else radius
            ahead = r * abs(step)  # v dt
            d = math.atan2(math.sin(theta - phi), math.cos(theta - phi))
            phi += (ahead * math.sin(d) - self.hitch * step * math.cos(d)) / self.trailer_length
            x += ahead * math.cos(theta + 0.5 * step)
            y += ahead * math.sin(theta + 0.5 * step)
            theta += step
            phi = self._limited(theta, phi)
            yield x, y, theta, phi

    def phi_after_turn(
        self, theta: float, turn: float, phi: float | None = None, radius: Radius = 0.0
    ) -> float:
        """The wagon's heading the trailer model predicts after turning by `turn` from heading
        `theta` (wagon at `phi`, default: where the model has it now), in place or moving ahead
        round `radius` (`_turning`)."""
        wagon = (theta if self.phi is None else self.phi) if phi is None else phi
        for *_, after in self._turning(theta, wagon, turn, radius):
            wagon = after
        return wagon

    def swing_clear(
        self,
        x: float,
        y: float,
        theta: float,
        turn: float,
        occupied: Callable[[np.ndarray], np.ndarray],
        margin: float = SWING_MARGIN,
        phi: float | None = None,
        radius: Radius = 0.0,
    ) -> bool:
        """Whether turning by `turn` (rad, signed) from (x, y), in place or moving ahead
        round `radius` (`_turning`), keeps the wagon, as the trailer model predicts it (from
        `phi`, default: where the model has it now), `margin` m off the cells `occupied`
        reports for (N, 2) points."""
        wagon = (theta if self.phi is None else self.phi) if phi is None else phi
        along = np.array([-0.08, -0.265, -0.45 - margin])  # the canister, from the pin back
        side = np.array([-0.195 - margin, 0.0, 0.195 + margin])
        a, b = np.meshgrid(along, side)
        a, b = a.ravel(), b.ravel()
        for dx, dy, heading, wagon_heading in self._turning(theta, wagon, turn, radius):
            hx = x + dx - self.hitch * math.cos(heading)
            hy = y + dy - self.hitch * math.sin(heading)
            c, s_ = math.cos(wagon_heading), math.sin(wagon_heading)
            pts = np.stack([hx + a * c - b * s_, hy + a * s_ + b * c], axis=1)
            if occupied(pts).any():
                return False
        return True
