"""The robot's navigation map: the known map plus obstacles it has bumped into, and its planner.

The Cye plans on what it believes (its odometry pose and this map), not on the simulator's
truth. Each bump adds a disc to the map and the planner's cost map is rebuilt.
"""

from __future__ import annotations

from cye.envs.occupancy import OccupancyGrid
from cye.envs.planning import GridPlanner, Path, PlanningError


class Navigator:
    """Known map + learned obstacles, with a planner kept in sync."""

    def __init__(
        self, known: OccupancyGrid, inflation: float = 0.25, bump_radius: float = 0.15
    ) -> None:
        self.known = known
        self.inflation = inflation
        self.bump_radius = bump_radius
        self.planner = GridPlanner(known, inflation=inflation)
        self._known_clearance = known.clearance()
        self.bumps: list[tuple[float, float]] = []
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

    def add_bump(self, x: float, y: float) -> None:
        """Mark an obstacle felt at (x, y) and rebuild the planner's cost map."""
        self.bumps.append((x, y))
        self.planner.add_obstacle_disc(x, y, self.bump_radius)
        self.version += 1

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
        kept = [b for b in self.bumps if (b[0] - x) ** 2 + (b[1] - y) ** 2 > reach**2]
        self.bumps = []
        self.planner.replace_grid(self.known)
        self.version += 1
        for bx, by in kept:
            self.add_bump(bx, by)
        return None


__all__ = ["Navigator", "Path", "PlanningError"]
