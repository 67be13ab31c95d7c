"""The robot's navigation map: the known map plus obstacles it has bumped into, and its planner.

The Cye plans on what it believes (its odometry pose and this map), not on the simulator's
truth. A bump is evidence, not a wall forever:

* a bump the known map explains (known furniture or a wall within reach of the bumping face)
  adds nothing: it says the robot's pose is off, not that the room changed (`add_bump` returns
  False, and the caller may re-home);
* a bump in free space adds a disc of `bump_radius` to the map (the planner's cost map is
  rebuilt); it is forgotten `bump_memory` seconds later (a box on the floor may be taken away),
  or as soon as the robot's own centre is found inside the disc (it is evidently not there);
* a goal blocked only by bumps clears them (the user's word that the way is clear);
* a robot its own marks wall in forgets those round it (`forget_bumps_near`).
"""

from __future__ import annotations

import math

from cye.envs.occupancy import OccupancyGrid
from cye.envs.planning import GridPlanner, Path, PlanningError

#: Half the chassis' width (m).
ROBOT_HALF_WIDTH = 0.205


class Navigator:
    """Known map + learned obstacles, with a planner kept in sync."""

    def __init__(
        self,
        known: OccupancyGrid,
        inflation: float = 0.25,
        bump_radius: float = 0.15,
        bump_memory: float = 300.0,
        explained_within: float = 0.12,
    ) -> None:
        self.known = known
        self.inflation = inflation
        self.bump_radius = bump_radius
        self.bump_memory = bump_memory
        self.explained_within = explained_within
        self.planner = GridPlanner(known, inflation=inflation)
        self._known_clearance = known.clearance()
        self.bumps: list[tuple[float, float]] = []
        self.bump_times: list[float] = []
        self.now = 0.0
        self.version = 0  # bumped whenever the map changes, so followers can re-check paths

    @property
    def grid(self) -> OccupancyGrid:
        """The map planned on now: the known map plus bumped obstacles."""
        return self.planner.grid

    def reset(self) -> None:
        """Forget learned obstacles."""
        if self.bumps:
            self.planner.replace_grid(self.known)
            self.version += 1
        self.bumps = []
        self.bump_times = []
        self.now = 0.0

    def _known_clearance_at(self, x: float, y: float) -> float:
        row, col = self.known.world_to_cell(x, y)
        if not self.known.in_bounds(row, col):
            return 0.0
        return float(self._known_clearance[row, col])

    def explained_by_map(
        self, x: float, y: float, robot: tuple[float, float] | None = None
    ) -> bool:
        """Whether the known map explains a bump felt at (x, y): known furniture or a wall
        within `explained_within` m of it, or (given the robot's believed centre) within
        `explained_within` m of the robot's side (it brushed a wall it was driving along)."""
        if self._known_clearance_at(x, y) <= self.explained_within:
            return True
        if robot is None:
            return False
        return self._known_clearance_at(*robot) <= ROBOT_HALF_WIDTH + self.explained_within

    def add_bump(self, x: float, y: float, robot: tuple[float, float] | None = None) -> bool:
        """Take a bump felt at (x, y) as evidence; True if it put a new obstacle on the map."""
        if self.explained_by_map(x, y, robot):
            return False
        self.bumps.append((x, y))
        self.bump_times.append(self.now)
        self.planner.add_obstacle_disc(x, y, self.bump_radius)
        self.version += 1
        return True

    def tick(self, t: float, x: float, y: float) -> None:
        """Time passes and the robot believes it stands at (x, y): forget bumps older than
        `bump_memory` and those the robot's centre now lies in."""
        self.now = t
        if not self.bumps:
            return
        inside = 0.5 * self.bump_radius
        keep = [
            k
            for k, ((bx, by), t0) in enumerate(zip(self.bumps, self.bump_times, strict=True))
            if t - t0 <= self.bump_memory and math.hypot(bx - x, by - y) > inside
        ]
        if len(keep) < len(self.bumps):
            self._rebuild([self.bumps[k] for k in keep], [self.bump_times[k] for k in keep])

    def _rebuild(self, bumps: list[tuple[float, float]], times: list[float]) -> None:
        self.bumps, self.bump_times = [], []
        grid = self.known
        for bx, by in bumps:
            grid = grid.with_obstacle_disc(bx, by, self.bump_radius)
        self.planner.replace_grid(grid)
        self.bumps, self.bump_times = list(bumps), list(times)
        self.version += 1

    def newest_bump_near(self, x: float, y: float, radius: float) -> float | None:
        """When the newest bump within `radius` m of (x, y) was laid (s), or None if none is."""
        times = [
            t
            for b, t in zip(self.bumps, self.bump_times, strict=True)
            if (b[0] - x) ** 2 + (b[1] - y) ** 2 <= radius**2
        ]
        return max(times, default=None)

    def forget_bumps_near(self, x: float, y: float, radius: float) -> int:
        """Forget the bumps within `radius` m of (x, y); returns how many. For a goal blocked
        only by bumps (`check_goal`), and for a robot its own marks wall in: it stands there,
        and it got there, so some of them are wrong."""
        kept = [
            (b, t)
            for b, t in zip(self.bumps, self.bump_times, strict=True)
            if (b[0] - x) ** 2 + (b[1] - y) ** 2 > radius**2
        ]
        forgotten = len(self.bumps) - len(kept)
        if forgotten:
            self._rebuild([b for b, _ in kept], [t for _, t in kept])
        return forgotten

    def is_path_free(self, waypoints: object) -> bool:
        """Whether a path (an (N, 2) waypoint array) is still free on the current map."""
        return self.planner.is_path_free(waypoints)  # type: ignore[arg-type]

    def plan(self, start: tuple[float, float], goal: tuple[float, float]) -> Path:
        """Plan on the current map; raises PlanningError when the goal cannot be reached."""
        return self.planner.plan(start, goal)

    def check_goal(self, x: float, y: float) -> str | None:
        """Why (x, y) cannot be a goal (inside or too near an obstacle), or None.

        A goal blocked only by obstacles the robot bumped into (not by known furniture) is
        taken as the user's word that the way is clear now: those bumps are forgotten. The
        odometry drifts, so a bump may well have been marked where nothing stands.
        """
        try:
            self.planner.check_goal((x, y))
            return None
        except PlanningError as err:
            reason = str(err)
        row, col = self.known.world_to_cell(x, y)
        if not self.known.in_bounds(row, col) or self._known_clearance[row, col] <= (
            self.planner.hard_radius
        ):
            return reason
        reach = self.bump_radius + self.planner.hard_radius + self.known.resolution
        self.forget_bumps_near(x, y, reach)
        return None


__all__ = ["Navigator", "Path", "PlanningError"]
