"""Closed-loop controllers for the primitives of Table 3.

A controller is started with a primitive and then ticked at the control rate with what the
robot knows (`Sense`: odometry pose and velocity, bumper, time); it answers with a body
velocity (v, omega) and keeps a status (running, succeeded, failed + a reason). Controllers
see only the robot's belief, never the simulator's truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cye.envs.drive import heading_error
from cye.envs.navigation import Navigator, PlanningError
from cye.types import Goto, Move, PrimitiveStatus, Turn


@dataclass
class Sense:
    """What a controller may read each control tick: the odometry pose and velocity, the time,
    the bumper, and how uncertain the pose is (std devs, `cye.envs.pose_uncertainty`)."""

    x: float
    y: float
    theta: float
    v: float
    omega: float
    t: float
    bumped: bool
    position_sigma: float = 0.0
    heading_sigma: float = 0.0


@dataclass(frozen=True)
class WallFix:
    """A controller's measurement of its pose against one of the room's walls (squared up
    against it): the coordinate `axis` (0: x, 1: y) is `value` and the heading `heading`, with
    std devs `position_sigma` (m) and `heading_sigma` (rad). The env applies it to the odometry
    and the pose uncertainty (`CyeEnv`), as it applies a dock's fix."""

    axis: int
    value: float
    heading: float
    position_sigma: float
    heading_sigma: float


@dataclass(frozen=True)
class DriveLimits:
    """Speeds the controllers use (the Cye's top speed is 0.91 m/s)."""

    cruise: float = 0.6
    sweep: float = 0.35  # vacuuming speed along coverage lanes
    brake: float = 1.2  # deceleration (m/s^2) planned before a lane's end
    turn_rate: float = 1.5
    lookahead: float = 0.35
    goal_tolerance: float = 0.1
    heading_tolerance: float = 0.08
    rotate_first: float = 0.8  # turn in place when the path is further off than this (rad)


class Controller:
    """Base: a status, a failure reason, and `tick`."""

    name = "idle"

    def __init__(self) -> None:
        self.status = PrimitiveStatus.RUNNING
        self.error: str | None = None

    def tick(self, s: Sense, dt: float) -> tuple[float, float]:
        """One control period: return the body velocity command (v, omega)."""
        raise NotImplementedError

    def _fail(self, reason: str) -> tuple[float, float]:
        self.status = PrimitiveStatus.FAILED
        self.error = reason
        return 0.0, 0.0

    @property
    def braking(self) -> bool:
        """Whether the drive should decelerate at the hard-brake rate."""
        return False


class StopController(Controller):
    """Brake to a standstill; succeeds once the wheels have stopped."""

    name = "stop"

    @property
    def braking(self) -> bool:
        return True

    def tick(self, s: Sense, dt: float) -> tuple[float, float]:
        if abs(s.v) < 0.01 and abs(s.omega) < 0.02:
            self.status = PrimitiveStatus.SUCCEEDED
        return 0.0, 0.0


class TimedVelocityController(Controller):
    """Move(v, direction) or Turn(omega) for a duration (Table 3: "apply velocity")."""

    def __init__(self, primitive: Move | Turn, s: Sense, limits: DriveLimits) -> None:
        super().__init__()
        self.name = primitive.kind
        self.limits = limits
        self.end_time = s.t + primitive.duration
        if isinstance(primitive, Move):
            self.v = primitive.v
            self.omega = 0.0
            # the direction is relative to the heading when the command was given
            self.target = s.theta + primitive.direction if primitive.direction else None
        else:
            self.v = 0.0
            self.omega = primitive.omega
            self.target = None

    def tick(self, s: Sense, dt: float) -> tuple[float, float]:
        if s.t >= self.end_time - 1e-9:
            self.status = PrimitiveStatus.SUCCEEDED
            return 0.0, 0.0
        if self.target is None:
            return self.v, self.omega
        err = heading_error(s.theta, self.target)
        omega = max(-self.limits.turn_rate, min(self.limits.turn_rate, 3.0 * err))
        return self.v * max(0.0, math.cos(err)), omega


class PathFollower:
    """Pure pursuit along waypoints, turning in place first when the path lies behind."""

    def __init__(
        self,
        waypoints: np.ndarray,
        limits: DriveLimits,
        speed: float | None = None,
        tolerance: float | None = None,
    ) -> None:
        self.waypoints = np.asarray(waypoints, dtype=float)
        self.limits = limits
        self.speed = limits.cruise if speed is None else speed
        self.tolerance = limits.goal_tolerance if tolerance is None else tolerance
        self.index = 1 if len(self.waypoints) > 1 else 0
        self.done = False

    def tick(self, s: Sense) -> tuple[float, float]:
        goal = self.waypoints[-1]
        dist_goal = math.hypot(goal[0] - s.x, goal[1] - s.y)
        if dist_goal < self.tolerance:
            self.done = True
            return 0.0, 0.0
        # advance past waypoints we are already close to
        while self.index < len(self.waypoints) - 1:
            wp = self.waypoints[self.index]
            if math.hypot(wp[0] - s.x, wp[1] - s.y) < self.limits.lookahead:
                self.index += 1
            else:
                break
        target = self.waypoints[self.index]
        err = heading_error(s.theta, math.atan2(target[1] - s.y, target[0] - s.x))
        if abs(err) > self.limits.rotate_first:
            return 0.0, math.copysign(self.limits.turn_rate, err)
        speed = min(self.speed, max(0.12, 0.9 * dist_goal))
        speed *= max(0.2, math.cos(err))
        omega = max(
            -self.limits.turn_rate,
            min(
                self.limits.turn_rate,
                2.0 * speed * math.sin(err) / self.limits.lookahead + 1.0 * err,
            ),
        )
        return speed, omega


def bump_point(s: Sense, radius: float) -> tuple[float, float]:
    """Centre of a disc of `radius` just beyond the chassis face that hit (front or back)."""
    reach = 0.125 + radius  # the chassis is 0.25 m deep, the axle at its middle
    sign = 1.0 if s.v >= -0.01 else -1.0
    return s.x + sign * reach * math.cos(s.theta), s.y + sign * reach * math.sin(s.theta)


class LaneFollower:
    """Drives a straight lane a -> b: steers onto the line (a Stanley-style cross-track law)
    and ends only once the lane's full length has been driven, so the trailing nozzle gets
    as far as the lane was planned to take it."""

    def __init__(
        self,
        lane: np.ndarray,
        limits: DriveLimits,
        gain: float = 2.0,
        speed: float | None = None,
    ) -> None:
        self.a = np.asarray(lane[0], dtype=float)
        b = np.asarray(lane[1], dtype=float)
        self.length = float(np.hypot(*(b - self.a)))
        self.ux, self.uy = ((b - self.a) / max(self.length, 1e-9)).tolist()
        self.heading = math.atan2(self.uy, self.ux)
        self.waypoints = np.array([self.a, b])
        self.limits = limits
        self.gain = gain
        self.speed = limits.sweep if speed is None else speed
        self.done = False

    def tick(self, s: Sense) -> tuple[float, float]:
        dx, dy = s.x - self.a[0], s.y - self.a[1]
        along = dx * self.ux + dy * self.uy
        if along >= self.length - 0.01:
            self.done = True
            return 0.0, 0.0
        cross = -dx * self.uy + dy * self.ux  # > 0: left of the lane
        # slow down in time to stop at the lane's end (it is planned where the robot can turn)
        remaining = self.length - along
        speed = min(self.speed, max(0.08, math.sqrt(2.0 * self.limits.brake * remaining)))
        target = self.heading - math.atan2(self.gain * cross, speed)
        err = heading_error(s.theta, target)
        if abs(err) > self.limits.rotate_first:
            return 0.0, math.copysign(self.limits.turn_rate, err)
        omega = max(-self.limits.turn_rate, min(self.limits.turn_rate, 3.0 * err))
        return speed * max(0.3, math.cos(err)), omega


class PolylineFollower:
    """Pure pursuit along a dense polyline, tracking progress by arc length, so a path that
    passes near itself (a loop round the room) is driven to its end, not cut short."""

    def __init__(
        self, path: np.ndarray, limits: DriveLimits, speed: float, max_lateral: float = 0.1
    ) -> None:
        self.path = np.asarray(path, dtype=float)
        self.max_lateral = max_lateral  # m/s^2: v * omega in bends
        seg = np.hypot(*np.diff(self.path, axis=0).T)
        self.s = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.s[-1])
        self.limits = limits
        self.speed = speed
        self.progress = 0.0
        self.done = self.length < 0.05

    @property
    def waypoints(self) -> np.ndarray:
        """The path (for the map picture)."""
        return self.path

    def _point(self, s: float) -> np.ndarray:
        s = min(max(s, 0.0), self.length)
        return np.array(
            [np.interp(s, self.s, self.path[:, 0]), np.interp(s, self.s, self.path[:, 1])]
        )

    def tick(self, s: Sense) -> tuple[float, float]:
        # progress: the nearest path point within a window ahead of the current progress
        lo = np.searchsorted(self.s, self.progress - 0.05)
        hi = np.searchsorted(self.s, self.progress + 0.6)
        window = self.path[lo : hi + 1]
        if len(window):
            k = int(np.argmin(np.hypot(window[:, 0] - s.x, window[:, 1] - s.y)))
            self.progress = max(self.progress, float(self.s[lo + k]))
        remaining = self.length - self.progress
        if remaining < 0.03:
            self.done = True
            return 0.0, 0.0
        target = self._point(self.progress + self.limits.lookahead)
        err = heading_error(s.theta, math.atan2(target[1] - s.y, target[0] - s.x))
        if abs(err) > self.limits.rotate_first:
            return 0.0, math.copysign(self.limits.turn_rate, err)
        speed = min(self.speed, max(0.1, math.sqrt(2.0 * 1.2 * remaining)))
        speed *= max(0.2, math.cos(err))
        omega = 2.0 * speed * math.sin(err) / self.limits.lookahead + 1.0 * err
        if abs(speed * omega) > self.max_lateral:  # bends slowly: the wagon drags the wheels
            speed = max(0.05, self.max_lateral / abs(omega))
            omega = 2.0 * speed * math.sin(err) / self.limits.lookahead + 1.0 * err
        return speed, max(-self.limits.turn_rate, min(self.limits.turn_rate, omega))


class GotoController(Controller):
    """Goto(P): plan on the known map, follow the path, replan after every bump (Table 3).

    On a bump the robot backs off, marks the obstacle on its map in front of its bumper and
    replans from where it now is; after `max_bumps` bumps, or when no path remains, it fails.
    """

    name = "goto"

    def __init__(
        self,
        goal: tuple[float, float],
        s: Sense,
        nav: Navigator,
        limits: DriveLimits,
        max_bumps: int = 8,
        final_heading: float | None = None,
        backoff_time: float = 1.5,
    ) -> None:
        super().__init__()
        self.goal = goal
        self.nav = nav
        self.limits = limits
        self.max_bumps = max_bumps
        self.final_heading = final_heading
        self.backoff_time = backoff_time
        self.bumps = 0
        self.backoff_until = -1.0
        self.follower: PathFollower | None = None
        self.path: np.ndarray | None = None
        reason = nav.check_goal(*goal)
        if reason is not None:
            self._fail(reason)
            return
        self._replan(s)

    def _replan(self, s: Sense) -> None:
        try:
            path = self.nav.plan((s.x, s.y), self.goal)
        except PlanningError as err:
            self._fail(str(err))
            return
        self.path = path.waypoints
        self.map_version = self.nav.version
        self.follower = PathFollower(path.waypoints, self.limits)

    def tick(self, s: Sense, dt: float) -> tuple[float, float]:
        if self.status is not PrimitiveStatus.RUNNING:
            return 0.0, 0.0
        if s.bumped and s.t >= self.backoff_until:
            self.bumps += 1
            self.nav.add_bump(*bump_point(s, self.nav.bump_radius))
            if self.bumps > self.max_bumps:
                return self._fail(f"gave up after {self.bumps} bumps on the way to {self.goal}")
            self.backoff_until = s.t + self.backoff_time
            self.follower = None
        if s.t < self.backoff_until:
            return -0.15, 0.0
        if self.follower is not None and self.nav.version != self.map_version:
            # the map changed (an obstacle was felt): keep the path only if it is still free
            self.map_version = self.nav.version
            rest = np.vstack([[s.x, s.y], self.follower.waypoints[self.follower.index :]])
            if not self.nav.is_path_free(rest[1:] if len(rest) > 2 else rest):
                self.follower = None
        if self.follower is None:
            self._replan(s)
            if self.follower is None:
                return 0.0, 0.0
        v, omega = self.follower.tick(s)
        if self.follower.done:
            if self.final_heading is None:
                self.status = PrimitiveStatus.SUCCEEDED
                return 0.0, 0.0
            err = heading_error(s.theta, self.final_heading)
            if abs(err) < self.limits.heading_tolerance:
                self.status = PrimitiveStatus.SUCCEEDED
                return 0.0, 0.0
            return 0.0, max(-self.limits.turn_rate, min(self.limits.turn_rate, 2.5 * err))
        return v, omega


def make_goto(primitive: Goto, s: Sense, nav: Navigator, limits: DriveLimits) -> GotoController:
    """Goto(P) controller."""
    return GotoController((primitive.x, primitive.y), s, nav, limits)
