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

from cye.envs.coverage_plan import plan_lanes
from cye.envs.drive import heading_error
from cye.envs.navigation import Navigator, PlanningError
from cye.envs.occupancy import OccupancyGrid
from cye.types import AreaCoverage, Goto, Move, PrimitiveStatus, Turn


@dataclass
class Sense:
    """What a controller may read each control tick."""

    x: float
    y: float
    theta: float
    v: float
    omega: float
    t: float
    bumped: bool


@dataclass(frozen=True)
class DriveLimits:
    """Speeds the controllers use (the Cye's top speed is 0.91 m/s)."""

    cruise: float = 0.6
    sweep: float = 0.35  # vacuuming speed along coverage lanes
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

    def __init__(self, lane: np.ndarray, limits: DriveLimits, gain: float = 2.0) -> None:
        self.a = np.asarray(lane[0], dtype=float)
        b = np.asarray(lane[1], dtype=float)
        self.length = float(np.hypot(*(b - self.a)))
        self.ux, self.uy = ((b - self.a) / max(self.length, 1e-9)).tolist()
        self.heading = math.atan2(self.uy, self.ux)
        self.waypoints = np.array([self.a, b])
        self.limits = limits
        self.gain = gain
        self.done = False

    def tick(self, s: Sense) -> tuple[float, float]:
        dx, dy = s.x - self.a[0], s.y - self.a[1]
        along = dx * self.ux + dy * self.uy
        if along >= self.length - 0.01:
            self.done = True
            return 0.0, 0.0
        cross = -dx * self.uy + dy * self.ux  # > 0: left of the lane
        speed = self.limits.sweep
        target = self.heading - math.atan2(self.gain * cross, speed)
        err = heading_error(s.theta, target)
        if abs(err) > self.limits.rotate_first:
            return 0.0, math.copysign(self.limits.turn_rate, err)
        omega = max(-self.limits.turn_rate, min(self.limits.turn_rate, 3.0 * err))
        return speed * max(0.3, math.cos(err)), omega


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
    ) -> None:
        super().__init__()
        self.goal = goal
        self.nav = nav
        self.limits = limits
        self.max_bumps = max_bumps
        self.final_heading = final_heading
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
            self.backoff_until = s.t + 1.5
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


class AreaCoverageController(Controller):
    """AreaCoverage(P0, P1): boustrophedon lanes at the vacuum's lane width, around known
    obstacles; the robot overshoots each lane by the nozzle's trailing distance so the towed
    nozzle reaches the lane's end."""

    name = "area_coverage"

    def __init__(
        self,
        primitive: AreaCoverage,
        s: Sense,
        nav: Navigator,
        limits: DriveLimits,
        lane_width: float,
        nozzle_offset: float,
        turn_clearance: float = 0.5,
    ) -> None:
        super().__init__()
        self.nav = nav
        self.limits = limits
        rect = (primitive.x0, primitive.y0, primitive.x1, primitive.y1)
        try:
            self.lanes = plan_lanes(
                rect, nav.grid, lane_width=lane_width, margin=nav.inflation, extend=nozzle_offset
            )
        except ValueError as err:
            self.lanes = []
            self._fail(str(err))
            return
        if not self.lanes:
            self._fail(f"no free floor to cover in the rectangle {rect}")
            return
        self.lanes = [
            pull_back_ends(lane, nav.grid, turn_clearance, nozzle_offset) for lane in self.lanes
        ]
        self.lane = 0
        self.phase = "approach"
        self.hop_tolerance = 0.03
        self.swept = 0  # lanes started; none at all means the primitive failed
        self.sub: GotoController | None = None
        self.hop: PathFollower | None = None
        self.follower: LaneFollower | None = None
        self._start_lane(s)

    @property
    def remaining_lanes(self) -> int:
        """Lanes not yet finished."""
        return len(self.lanes) - getattr(self, "lane", 0)

    def _start_lane(self, s: Sense) -> None:
        """Get onto the lane's start: plan there if it is far, else hop straight to it
        (a lane change is a 90-degree turn, a short drive and another turn), then align."""
        start, end = self.lanes[self.lane]
        self.heading = math.atan2(end[1] - start[1], end[0] - start[0])
        distance = math.hypot(start[0] - s.x, start[1] - s.y)
        self.sub = None
        self.hop = None
        if distance > 0.5:
            self.phase = "approach"
            self.sub = GotoController((float(start[0]), float(start[1])), s, self.nav, self.limits)
            if self.sub.status is PrimitiveStatus.FAILED:
                self._next_lane(s)  # this lane's start is unreachable: skip it
        else:
            self._hop(s)

    def _hop(self, s: Sense) -> None:
        start = self.lanes[self.lane][0]
        if math.hypot(start[0] - s.x, start[1] - s.y) > self.hop_tolerance:
            self.phase = "hop"
            self.hop = PathFollower(
                np.array([[s.x, s.y], start]),
                self.limits,
                speed=self.limits.sweep,
                tolerance=self.hop_tolerance,
            )
        else:
            self.phase = "align"

    def _next_lane(self, s: Sense) -> None:
        self.lane += 1
        self.sub = None
        self.follower = None
        if self.lane >= len(self.lanes):
            if self.swept:
                self.status = PrimitiveStatus.SUCCEEDED
            else:
                self._fail(f"none of the {len(self.lanes)} lanes could be reached")
            return
        self._start_lane(s)

    def tick(self, s: Sense, dt: float) -> tuple[float, float]:
        if self.status is not PrimitiveStatus.RUNNING:
            return 0.0, 0.0
        if self.phase == "approach":
            assert self.sub is not None
            v, omega = self.sub.tick(s, dt)
            if self.sub.status is PrimitiveStatus.SUCCEEDED:
                self._hop(s)
            elif self.sub.status is PrimitiveStatus.FAILED:
                self._next_lane(s)
            return v, omega
        if self.phase == "hop":
            assert self.hop is not None
            v, omega = self.hop.tick(s)
            if self.hop.done:
                self.phase = "align"
            return v, omega
        if self.phase == "align":
            err = heading_error(s.theta, self.heading)
            if abs(err) < self.limits.heading_tolerance:
                self.phase = "sweep"
                self.swept += 1
                self.follower = LaneFollower(self.lanes[self.lane], self.limits)
                return 0.0, 0.0
            return 0.0, max(-self.limits.turn_rate, min(self.limits.turn_rate, 2.5 * err))
        assert self.follower is not None
        if s.bumped:
            self.nav.add_bump(*bump_point(s, self.nav.bump_radius))
            self._next_lane(s)
            return -0.1, 0.0
        v, omega = self.follower.tick(s)
        if self.follower.done:
            self._next_lane(s)
        return v, omega


def pull_back_ends(
    lane: np.ndarray, grid: OccupancyGrid, clearance: float, max_pull: float, step: float = 0.05
) -> np.ndarray:
    """Shorten a lane's overshoot where the robot could not turn at its end.

    Turning in place swings the towed wagon round the robot (up to ~0.58 m from its centre),
    so a lane should end where there is `clearance` to every known obstacle; each end is
    moved back along the lane, by at most `max_pull` (the overshoot beyond the rectangle),
    until there is. The rectangle itself is always swept.
    """
    lane = np.array(lane, dtype=float)
    room = grid.clearance()
    length = float(np.hypot(*(lane[1] - lane[0])))
    if length < 1e-9:
        return lane
    unit = (lane[1] - lane[0]) / length
    for end, sign in ((1, -1.0), (0, 1.0)):
        pulled = 0.0
        while pulled + step <= min(max_pull, length / 2):
            row, col = grid.world_to_cell(*lane[end])
            if grid.in_bounds(row, col) and room[row, col] >= clearance:
                break
            lane[end] += sign * step * unit
            pulled += step
    return lane


def make_goto(primitive: Goto, s: Sense, nav: Navigator, limits: DriveLimits) -> GotoController:
    """Goto(P) controller."""
    return GotoController((primitive.x, primitive.y), s, nav, limits)
