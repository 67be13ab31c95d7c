"""AreaCoverage(P0, P1) (Table 3): clean the free floor of a rectangle, as Map-N-Zap's patches did.

The controller plans on what the robot knows (its map with the obstacles it has felt, its
odometry pose, what it believes it has swept: `SweptBelief`) and runs in rounds, each planned
afresh for what is still to do (`cye.envs.coverage_cells`):

1. **lanes**: boustrophedon cells, lanes along the rectangle's longer side;
2. **walls** (given the room's `walls`): a straight run beside each room wall with the chassis
   2 cm off it (`WALL_OFFSET`), for the band along it that no other pass gets the nozzle to,
   and beside each side of box furniture on the known map (`furniture`: a sofa's front,
   `cye.envs.faces`) 4.5 cm off it (`FURNITURE_OFFSET`: the run passes the side's end).
   No pose but a fresh fix is good enough for that, so each run begins with a wall fix
   against its own face, which puts right the heading and the coordinate across it;
   the one along it must be within `WALL_RUN_SIGMA` (else the robot re-homes first). A run
   whose fix fails is left out, and one that touches its room wall says the pose is off: the
   robot re-homes. Runs end `WALL_END_CLEARANCE` short of what stands ahead on the known map
   (`MARK_END_CLEARANCE` short of a bump mark, which lies where a contact was guessed to be),
   drifting off the wall over their last stretch, so that the wagon has room to swing round
   (`_wall_run_path`);
3. **edges**: runs along the walls and furniture, for the bands lanes cannot reach
   (the nozzle trails the robot, and the wagon swings out when it turns), and straight runs
   beside the hull of each island of things too close together to pass between (a chair and
   the table legs by it, `island_hulls`), whose legs have no sides of their own;
4. **cross lanes**: lanes the other way, for what is left (pieces an obstacle cut off);
5. **sides**: straight runs beside every straight side of the walls and furniture, unrounded,
   for the bands still left: recesses and gaps between furniture the edge runs' rounding drops.
   They go into corners (stopping 0.45 m short of what stands ahead), where the wagon has less
   room, so they come last.

An edge or side run whose band an earlier pass has swept since the round was planned is left
out when its turn comes (`still_needed`). After the lanes, so is any pass whose band holds less
than `MIN_PASS_GAIN` m² still to sweep (`band_area`): the way to it and its turns cost about as
much as a pass that sweeps far more. Once every round is done, the rounds after the lanes run
again with every pass.

A pass is a short sequence of steps: get to its entry (a planned Goto, or a short straight hop),
turn in place to its heading, sweep it. With `u_turns`, from a lane's end to the next lane of
its cell, where that one runs back beside it, the robot goes round in one turn instead
(`_u_turn`): through 180 degrees while its centre moves across, mostly while it faces across,
so that it moves on only 2 cm (a half-circle would take it 8 cm on, into the wall the lane
ends by). Faster, but off by default: with obstacles the map lacks it pinned the robot more
often (docs/RESULTS.md, issue 12's notes). Every turn is checked against the map with the
wagon's predicted swing (`SweptBelief.swing_clear`) and ends with the robot at rest: setting
off while still turning drags the wagon sideways and the wheels slip (bench/coverage.py
measures it). Where the robot stands too close to something to turn, it first arcs clear of
it; where no spot along its heading lets the wagon swing round either (pinned between a wall
and a bump mark, the wagon jackknifed), it plans a multi-point turn: partial turns with short
drives ahead or back between them (`_multi_point_turn`), or a partial turn and then on (or
back) to the heading where both keep the wagon off the map by the multi-point turn's margin (a
"lone pivot": planned on the trailer model to the centimetre, it is not tried again where one
bumped).

A bump always makes the robot back off a little first. Driving ahead into something new, it puts it
on its map (`Navigator.add_bump`) and plans the round again; on a cell's lane it backs off further,
until the chassis' corners clear what it touched (`LANE_BACKOFF`), and the cell's next lanes on
this side of the find come first (`order_passes`' `carry_on`): the nearest-first order alone took
the robot round to the piece beyond, and back for the pieces on this side one by one. A bump the
known map explains (a wall) says the pose is off: the robot puts it right (two wall fixes, or the
dock: below). A bump while turning (a chassis corner or the swinging wagon met something) drops
that way into the pass for the round, and a second one where the first came makes the robot back
out of the spot first (every plan from there turns there); but one turning at a lane's end, by the
face the lane ran up to, is most likely a corner meeting that face with the pose off along the
lane, and a wall fix against it puts the pose right before the robot turns again (`_lane_end_fix`).
Whether a bump came turning or driving ahead, the robot tells by what it was doing (the turn rate
it asked for), not by how fast the impact spun it: a corner clipped driving straight yaws the robot
like a turn. Replans are bounded: `max_replans` (12) in a row without the swept floor growing leave
the rest of a round to the next ones; in the last round they begin the rounds again from the dock
(the way there gets the robot out of where it is stuck: a pocket it cannot turn in), at most
`max_restarts` (2) times and while `RESTART_SHARE` of the reachable floor is left, and else end the
run; `max_total_replans` (150) in all end it; halfway through a run of fruitless ones the robot
goes home and starts afresh from there (if its pose has drifted half-way to the re-homing bound:
otherwise the trip re-zeroes nothing). A pass driven to its end that swept next to nothing new (its
band lies where the trailing nozzle cannot get) is not planned again in its round. Backing out of a
spot never pushes the wagon into what the map has behind it: with no room behind, the robot goes
ahead instead (`_room_behind`; the short back-off after a bump stays), and a bump while reversing
(the wagon behind meeting what the map lacks) ends the reverse where it came: pushing on jackknifes
the wagon and slips the wheels, and the pose with them. A robot its own bump marks cut off from the
room (no path to a pass, nor to the dock) forgets the marks round it, as one replan, instead of
counting every pass as unreachable. So a robot boxed in by obstacles ends, partial, instead of
trying forever.

**Re-homing**: before every lane and pass the pose uncertainty the env propagates
(`cye.envs.pose_uncertainty`) is checked; past `rehome_sigma` (m) or `rehome_heading` (rad), or
past `edge_sigma` before the edge runs (the first, 0.28 m from the free floor's edge, passes
the chassis' 0.205 m half-width 7.5 cm from the walls: closer, the robot scrapes them with the
pose error and heading kicks it has), the robot drives to its dock, which re-zeroes the
odometry (the env does it when the controller asks, `rezero_requested`), and resumes with the
pass nearest to where it stopped (its check point). The dock takes the robot only if it truly
stands there (the env's `dock_capture`): a robot whose pose is off has missed it
(`dock_missed`), looks for it at the `DOCK_SEARCH` spots round where it believes it is, and
else carries on without it for `HOME_HOLD` s. Where only the heading has grown too uncertain
(the position within its bound), a wall fix puts it right as well as the dock would, and
nearer: the robot squares up against the nearest face from `HOME_FIX_STANDOFF` m in front of
it and resumes (`_fix_trip`); a trip that fixed nothing sends the next one to the dock. Where
the position has, two faces square to each other nearer than the dock put both coordinates
right (`_corner_trip`, the Cye's corner checkpoint), unless the bound is below what such a
trip leaves (`CORNER_SIGMA`: the edge runs'); so does a bump against the known map.
A way home that keeps bumping straight ahead means the map is not where the robot believes
(`lost`), and a dock it cannot get to now (no path on the map, or the wagon hitting things on
the way) is out of reach for the moment: it carries on as it can and tries the dock again
`HOME_HOLD` s later.

**Wall fixes** (given the room's `walls`; the env's `wall_fixes`): the Cye's checkpoints. Once
the heading's uncertainty is `TOUCH_SHARE` of its re-homing bound, a lane that ends facing a
room wall squarely is followed by a crawl into it: pushing on after the bump squares the chassis
up against the wall, which fixes the heading and the coordinate across the wall (`WallFix`,
applied by the env). A trip to the dock with an uncertain position first fixes both coordinates
against the two walls nearest the dock, so that it arrives where the dock's guides catch it.
Every wall run begins with one (the walls round), and a hop to the next lane that heads for a
room wall close ahead, with the position uncertain, is preceded by one against that wall
(`HOP_FIX_SIGMA`): the lanes there keep the chassis only a few centimetres off it. So is, past
that uncertainty, the first lane of a cell that runs beside a wall (`_first_lane_fix`): a robot
further over than it believes turns its wagon into the wall at the lane's end and pins itself in
the corner. Faces are the room's walls and the sides of its box furniture. The crawl drives most
of the way (`APPROACH_SPEED`); one that meets no wall where the map has one says the pose is
off: the robot re-homes. A robot pinned where it cannot turn at all (backing out did not help)
goes to the dock, whose way there turns anyway, slowly; with the dock out of reach for the
moment, it turns anyway there itself, slowly, once per spot (a bump stops it).

It ends SUCCEEDED when it believes `success_fraction` of the rectangle's reachable free floor
swept, otherwise FAILED with ``outcome = "partial"`` and the fraction believed swept
(`covered`); bad input (no area, no free floor, nothing reachable) fails at once with a
`reason` code, and nothing moves.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from shapely.geometry.base import BaseGeometry

from cye.envs.controllers import (
    Controller,
    DriveLimits,
    LaneFollower,
    PolylineFollower,
    Sense,
    WallFix,
)
from cye.envs.coverage_cells import (
    Cell,
    EdgePass,
    WallRun,
    band_area,
    edge_passes,
    entry_exit,
    lane_cells,
    order_passes,
    side_passes,
    still_needed,
    target_region,
    wall_runs,
)
from cye.envs.coverage_plan import free_space_of
from cye.envs.drive import heading_error
from cye.envs.faces import Face, room_faces
from cye.envs.navigation import Navigator, PlanningError
from cye.envs.reach import nozzle_reach
from cye.envs.swept_belief import SWING_MARGIN, SweptBelief
from cye.types import AreaCoverage, PrimitiveStatus

#: The rounds of a coverage run, in order (module doc).
ROUNDS = ("lanes", "walls", "edges", "cross", "sides")
#: Clearance (m, on the map) the robot needs to turn in place: its chassis corners are 0.24 m
#: from its centre, and an obstacle's true surface lies up to a grid cell beyond what the map
#: marks. (The towed wagon's swing is checked on its own, `SweptBelief.swing_clear`.)
TURN_CLEARANCE = 0.22
#: Cells of the first lane round whose lanes are shorter than this (m) on average are left to
#: the cross lanes.
MIN_MEAN_LANE = 1.2
#: Bumps driving straight on one trip to the dock before the robot concludes it is lost (and
#: bumps turning before it carries on without the dock).
MAX_HOME_BUMPS = 3
#: Newly swept cells (of 5 cm) that count as progress, resetting the run of fruitless replans.
PROGRESS_CELLS = 40
#: A pass driven to its end that added fewer cells than this to what the robot believes swept
#: is not planned again in its round (its band lies where the trailing nozzle cannot get).
FUTILE_CELLS = 8
#: Half the chassis' width, and its front face ahead of the axle (m).
ROBOT_HALF_WIDTH = 0.205
CHASSIS_FRONT = 0.125
#: Clearance (m) of the points where edge runs are joined and left: room for the wagon to swing.
LEAD_CLEARANCE = 0.45
#: Where a turn in place has no room, the robot tries these spots along its heading (m; < 0:
#: behind), the nearest first.
REPOSITION_STEPS = (0.2, -0.15, 0.4, -0.3, 0.6)
#: Pinned (no spot along the heading lets the wagon swing round either): a multi-point turn of
#: up to `PIVOT_DEPTH` (partial turn, short move) pairs, turns from `PIVOTS` (deg) and moves
#: from `PIVOT_MOVES` (m; < 0: back), the wagon's swing checked `PIVOT_MARGIN` m off the map
#: (whose cells already overstate what they hold by up to one); a partial turn may also be
#: followed by the turn to the heading at once (a lone pivot).
PIVOTS = (20, -20, 40, -40, 60, -60, 90, -90)
PIVOT_MOVES = (0.2, -0.15, 0.4, -0.3)
PIVOT_DEPTH, PIVOT_MARGIN = 2, 0.0
#: Wall fixes (the Cye's checkpoints: it crawled into a wall and squared up against it): once the
#: pose uncertainty is `TOUCH_SHARE` of the re-homing bound, a lane that ends facing one of the
#: room's walls (heading within `TOUCH_ALIGN` rad of its normal) at most `TOUCH_REACH` m ahead
#: of the chassis, with nothing on the map between, is followed by a crawl into the wall at
#: `CRAWL_SPEED` m/s and `SQUARE_TIME` s of pushing on after the bump, which brings both front
#: corners to the wall; the heading and the coordinate across the wall are then known within
#: `WALL_FIX_SIGMA` (m, rad). A bump sooner than the wall can be (`TOUCH_SLACK` m and 3 sigma)
#: is something else; none by as much past it, and the fix is given up.
TOUCH_SHARE, TOUCH_ALIGN, TOUCH_REACH = 0.8, math.radians(15.0), 0.8
#: A face is squared up against only where it reaches this far (m) past both front corners.
FACE_MARGIN = 0.05
CRAWL_SPEED, SQUARE_TIME, TOUCH_SLACK = 0.1, 1.0, 0.1
#: A touch must have crawled this far (m; half its reach where that is less) before its bump.
TOUCH_MIN_CRAWL = 0.05
#: The crawl's way up to `TOUCH_SLACK` and APPROACH_STOP m short of where the map has the wall
#: is driven at APPROACH_SPEED m/s (a pose further off meets the wall at that speed: the fix
#: is the wall's, not the odometry's).
APPROACH_SPEED, APPROACH_STOP = 0.3, 0.05
#: Past this position uncertainty (m), a hop to the next lane that heads for a room wall close
#: ahead is preceded by a wall fix against it (`_hop_fix`)
HOP_FIX_SIGMA = 0.04
WALL_FIX_SIGMA = (0.01, math.radians(0.5))
#: A trip to the dock with the pose more uncertain than this (m) first fixes it against the wall
#: nearest the dock, from this far (m) off it (`_home_fix`).
HOME_FIX_SIGMA, HOME_FIX_STANDOFF = 0.05, 0.55
#: About what a corner trip (`_corner_trip`) leaves the position uncertainty at (m): the way
#: from its first fix to its second, and back, errs again. A tighter bound sends the robot to
#: the dock, which re-zeroes it.
CORNER_SIGMA = 0.06
#: Bump marks within this distance (m) of a robot they cut off from the room (or pin where it
#: stands, once per spot of PINNED_SPOT m) are forgotten.
WALLED_IN, PINNED_SPOT = 1.0, 0.5
#: Fruitless replans send the robot home only once its pose uncertainty is this share of the
#: re-homing bound (`_stuck`).
STUCK_SHARE = 0.5
#: Reversing, the wagon trails this far (m) behind its hitch, and keeps this clearance (m, on
#: the map: its 0.195 m half-width less a grid cell) from what it would be pushed into.
WAGON_REACH, WAGON_CLEARANCE = 0.45, 0.15
#: A lane change is one turn (`_u_turn`) where the next lane runs back (within `U_TURN_ALIGN`
#: rad) `U_TURN_SPACING` m beside the robot, beginning from `U_TURN_BEHIND` m behind it to
#: `U_TURN_AHEAD` m ahead of it.
U_TURN_ALIGN, U_TURN_SPACING, U_TURN_BEHIND, U_TURN_AHEAD = 0.15, (0.1, 0.35), 0.3, 0.03
#: The power of the sine in the lane change's radius (`u_turn_radius`), and the integral of
#: its next power over a half-turn (how far across a unit radius moves it).
U_TURN_SHAPE = 8
_SIN_POWER_INTEGRAL = (
    2.0 * math.prod(range(2, U_TURN_SHAPE + 1, 2)) / math.prod(range(1, U_TURN_SHAPE + 2, 2))
)
#: Heading error (rad) beyond which the followers turn in place before driving on.
ROTATE_FIRST = 0.35
#: Turn rate (rad/s) in place.
TURN_RATE = 1.5
#: Deceleration (rad/s^2) a turn in place plans to stop on its heading with: gently, for the
#: towed wagon swinging behind must come to rest with the robot.
TURN_BRAKE = 1.0
#: A turn in place ends within this (rad) of its heading, then the robot comes to rest.
TURN_TOLERANCE = 0.03
#: At rest: |omega| (rad/s) and |v| (m/s) below these, for at least SETTLE_TIME s.
REST_OMEGA, REST_V, SETTLE_TIME = 0.03, 0.02, 0.15
#: Where no turn is possible, the robot backs out `BACK_OUT` m along its track, at most this many
#: times in a row; homing, or with the dock out of reach, it turns anyway at `FORCED_TURN_RATE`
#: (a bump stops it).
MAX_BACK_OUTS = 2
BACK_OUT = 0.4
FORCED_TURN_RATE = 0.6
#: Wall runs (`wall_runs`) keep the robot's centre this far (m) from the wall: the chassis' half
#: width and 2 cm, which leaves the nozzle 7.5 cm off the wall.
WALL_OFFSET = ROBOT_HALF_WIDTH + 0.02
#: and this far from a side of furniture, whose end the chassis' corner passes on its way in
#: (the follower still settling onto the run): 4.5 cm, the nozzle 10 cm off it
FURNITURE_OFFSET = ROBOT_HALF_WIDTH + 0.045
#: and end this far (m, the centre) short of what stands ahead on the known map: room for the
#: wagon to swing round when it turns away; MARK_END_CLEARANCE short of a bump mark, which
#: lies where a contact was guessed to be
WALL_END_CLEARANCE, MARK_END_CLEARANCE = 0.45, 0.75
#: A wall run starts with the position's uncertainty at most this (m; else the robot re-homes)
WALL_RUN_SIGMA = 0.1
#: A wall run's fix is made FIX_STANDOFF m in from the run (facing the wall) at the first spot
#: of FIX_SPOTS (m along the run from its start) whose clearance, and the clearance TOW_ROOM m
#: behind it (the wagon's), is FIX_CLEARANCE; the robot merges onto the run over FIX_MERGE m,
#: and drifts off it as much over its last FIX_MERGE m (`_wall_run_path`).
FIX_STANDOFF, FIX_MERGE = 0.1, 0.3
FIX_SPOTS, FIX_CLEARANCE, TOW_ROOM = (-0.5, -0.25, 0.0, 0.25, 0.5), 0.3, 0.35
#: An edge run is still driven when at least MIN_NEEDED m of its band (EDGE_BAND m wide) needs it.
EDGE_BAND, MIN_NEEDED = 0.24, 0.25
#: After the lanes round, a pass is driven only if its band (PASS_BAND m wide about its path)
#: holds at least MIN_PASS_GAIN m² of floor still to sweep: the way there and its turns cost
#: about as much as a pass that sweeps many times more.
PASS_BAND, MIN_PASS_GAIN = 0.205, 0.1
#: Steps that are decisions, taken on the next tick (after a back-off, an escape, a fix trip).
CONTROL_STEPS = ("next", "replan", "carry_on", "rehome", "check", "leave", "lost", "resume")
#: Speed (m/s) of the short straight hops between lanes.
HOP_SPEED = 0.3
#: A bump felt while steering faster than this (rad/s) is taken for the turn's (a chassis
#: corner or the swinging wagon meeting something), not for something straight ahead.
WAGON_BUMP_OMEGA = 0.5
#: After a bump the robot reverses this long (s) at this speed (m/s): pushing the towed wagon
#: back far would jackknife it.
BACKOFF_TIME = 0.5
BACKOFF_SPEED = 0.12
#: After a bump ahead on a lane into something new, it reverses this far (m) instead, along
#: the lane it just swept (within this long, s): the chassis' front corners (0.24 m from the
#: centre) then clear the spot it touched (`CHASSIS_FRONT` ahead of the centre) by 3 cm, and
#: the turn into the next lane does not clip what it found.
LANE_BACKOFF, LANE_BACKOFF_TIME = 0.15, 3.0
#: The drive slews from ahead to reverse within this (s): a bump sooner is not from behind.
REVERSE_SLEW = 0.5
#: Where the robot looks for a dock that did not take it: offsets (m; along the dock's heading,
#: to its left) from where it believes the dock is, tried in turn; a trip finds the dock if its
#: pose is off by less than about these plus the dock's capture.
DOCK_SEARCH = ((0.0, 0.2), (0.0, -0.2), (0.2, 0.0), (-0.2, 0.0), (0.0, 0.4), (0.0, -0.4))
#: A stalled last round begins the rounds again (from the dock) while this share of the
#: reachable floor is left to sweep.
RESTART_SHARE = 0.05
#: When the dock cannot be reached (no path, or the wagon keeps hitting things on the way), the
#: robot carries on and tries again no sooner than this (s of sim time) later.
HOME_HOLD = 60.0


class AreaCoverageController(Controller):
    """AreaCoverage(P0, P1): clean a rectangle's free floor (module doc)."""

    name = "area_coverage"

    def __init__(
        self,
        primitive: AreaCoverage,
        s: Sense,
        nav: Navigator,
        limits: DriveLimits,
        lane_width: float,
        nozzle_offset: float,
        *,
        dock: tuple[float, float, float] | None = None,
        rehome_sigma: float = 0.25,
        rehome_heading: float = math.radians(2.5),
        edge_sigma: float = 0.03,
        edge_offsets: tuple[float, ...] = (0.28, 0.48),
        lane_margin: float = 0.32,
        corner_radius: float = 0.5,
        max_replans: int = 12,
        max_total_replans: int = 150,
        max_rehomes: int = 10,
        max_restarts: int = 2,
        success_fraction: float = 0.9,
        belief: SweptBelief | None = None,
        walls: tuple[float, float, float, float] | None = None,
        furniture: Sequence[Face] = (),
        u_turns: bool = False,
    ) -> None:
        super().__init__()
        self.u_turns = u_turns
        self.nav = nav
        self.limits = replace(
            limits,
            rotate_first=min(limits.rotate_first, ROTATE_FIRST),
            turn_rate=TURN_RATE,
        )
        self.lane_width = lane_width
        self.nozzle_offset = nozzle_offset
        self.dock = dock
        self.rehome_sigma = rehome_sigma
        self.rehome_heading = rehome_heading
        self.edge_sigma = edge_sigma
        self.edge_offsets = edge_offsets
        self.lane_margin = lane_margin
        self.corner_radius = corner_radius
        self.max_replans = max_replans
        self.max_total_replans = max_total_replans
        self._stalled = 0
        self._progress_mark = 0
        self._round_stalled = False  # the run of fruitless replans passed its bound: next round
        self._restart = False  # the last round stalled: from the dock, the rounds once more
        self.restarts = 0
        self.max_restarts = max_restarts
        self._pass_mark = 0  # swept cells when the current pass began
        self._ends: tuple[np.ndarray, np.ndarray] = (np.zeros(2), np.zeros(2))
        self._forced = 0
        self.max_rehomes = max_rehomes
        self.success_fraction = success_fraction
        self.rect = (primitive.x0, primitive.y0, primitive.x1, primitive.y1)
        self.reason: str | None = None
        self.outcome: str | None = None
        self.covered = 0.0
        self.replans = 0
        self.rehomes = 0
        self.wall_contacts = 0
        self.rezero_requested = False
        #: the room's walls (x0, y0, x1, y1), and with them the faces it may square up
        #: against (the walls' and the `furniture` faces), and a fix for the env
        self.walls = walls
        self.wall_faces: tuple[Face, ...] = () if walls is None else room_faces(walls)
        self.furniture_faces: tuple[Face, ...] = () if walls is None else tuple(furniture)
        self.faces = (*self.wall_faces, *self.furniture_faces)
        self.wall_fix: WallFix | None = None
        self.wall_fixes = 0
        self._touch_from: tuple[float, float] = (0.0, 0.0)
        self._touch_since: float | None = None
        self._unpinned_at: list[tuple[float, float, float]] = []  # (x, y, t) marks forgotten
        self._forced_turn_at: list[tuple[float, float]] = []  # where it turned anyway
        self._pivot_bumped_at: list[tuple[float, float]] = []  # where a lone pivot bumped
        self._turn_bump_at: tuple[float, float] | None = None  # where it last bumped turning
        self._lane_end: float | None = None  # heading of the lane just ended, till the next
        self.round = -1
        self.plan: list[tuple[Any, Any]] = []
        self.current: Any = None
        self._thorough = False  # rounds again, with the passes MIN_PASS_GAIN left out
        self.lanes: list[np.ndarray] = []
        self.edge_path: np.ndarray | None = None
        self.steps: list[tuple[Any, ...]] = []
        self.step: tuple[Any, ...] | None = None
        self.phase = "idle"
        self.follower: LaneFollower | PolylineFollower | None = None
        self.checkpoint: tuple[float, float] | None = None
        # the env's belief of the episode when given (a resumed run knows what was swept)
        self.belief = SweptBelief(nav.grid) if belief is None else belief
        self._until = -1.0
        self._turn_sign = 0.0
        self._edges_checked = False
        self._clear_cache: tuple[int, np.ndarray] | None = None
        self._known_free_cache: BaseGeometry | None = None
        self._homing = False
        self._home_hold = -math.inf  # no trip to the dock before this time (s)
        self._fix_hold = -math.inf  # no fix trip (`_fix_trip`) before this time (s)
        self._trip_fixes = 0  # wall fixes there are to be once the fix trip under way is done
        self._dock_try = 0  # 0: the dock itself; k: the k-th DOCK_SEARCH spot
        self._home_bumps = self._home_turn_bumps = 0
        self._blocked: list[tuple[float, float]] = []  # entries it could not turn into
        self._turn_rate = TURN_RATE
        self._steering = 0.0  # the turn rate (rad/s) the follower asked for last
        self._backing = False  # reversing, the robot is under way backwards
        self._reverse_from = 0.0  # when the reverse began
        self._reverse_at = (0.0, 0.0)  # and where
        self.skipped: list[tuple[float, str]] = []  # (time, why) of every pass dropped
        self._target, self._reachable = self._target_cells(s)
        if self.status is PrimitiveStatus.FAILED:
            return
        self._advance(s)

    # ------------------------------------------------------------------ set-up
    def _refuse(self, reason: str, message: str) -> None:
        self.reason = reason
        self._fail(message)

    def _target_cells(self, s: Sense) -> tuple[np.ndarray, np.ndarray]:
        """The rectangle's free cells on the map, and those the nozzle can reach from here."""
        grid = self.nav.grid
        x0, y0, x1, y1 = self.rect
        w, h = abs(x1 - x0), abs(y1 - y0)
        empty = np.zeros(grid.shape, dtype=bool)
        if not all(math.isfinite(v) for v in self.rect) or w < 1e-6 or h < 1e-6:
            self._refuse(
                "empty_area",
                f"the rectangle ({x0:.2f}, {y0:.2f}) - ({x1:.2f}, {y1:.2f}) has no area "
                f"({w:.2f} m x {h:.2f} m): give two opposite corners",
            )
            return empty, empty
        res = grid.resolution
        ny, nx = grid.shape
        cx = grid.origin[0] + (np.arange(nx) + 0.5) * res
        cy = grid.origin[1] + (np.arange(ny) + 0.5) * res
        inside = ((cx >= min(x0, x1)) & (cx <= max(x0, x1)))[None, :] & (
            (cy >= min(y0, y1)) & (cy <= max(y0, y1))
        )[:, None]
        target = inside & ~grid.occupied
        if not target.any():
            self._refuse(
                "no_free_floor",
                f"no free floor to cover in the rectangle ({x0:.2f}, {y0:.2f}) - "
                f"({x1:.2f}, {y1:.2f}): it lies inside furniture or walls",
            )
            return empty, empty
        reach = nozzle_reach(grid, (s.x, s.y)) & target
        if not reach.any():
            self._refuse(
                "unreachable",
                f"the free floor in the rectangle ({x0:.2f}, {y0:.2f}) - ({x1:.2f}, {y1:.2f}) "
                "cannot be reached by the robot from where it is",
            )
        return target, reach

    @property
    def reachable_fraction(self) -> float:
        """Share of the rectangle's free floor (on the map) the nozzle can reach."""
        n = int(self._target.sum())
        return float(self._reachable.sum()) / n if n else 0.0

    # ------------------------------------------------------------------ planning
    def _passes(self, kind: str) -> list[Any]:
        grid = self.nav.grid
        need = self._need
        if not need.any():
            return []
        free = free_space_of(grid)
        if kind == "walls":
            if not self.faces:
                return []
            wide = 2.0 * self._fix_half_span  # a fix spot in front of it
            runs: list[Any] = []
            for faces, offset in (
                (self.wall_faces, WALL_OFFSET),
                (self.furniture_faces, FURNITURE_OFFSET),
            ):
                runs += wall_runs(
                    grid,
                    need,
                    [f for f in faces if f.hi - f.lo >= wide],
                    offset,
                    region=target_region(self.rect, 0.1),
                    end_clearance=WALL_END_CLEARANCE,
                    extend=self.nozzle_offset,
                    free=free,
                    known_free=self._known_free,
                    marked_end_clearance=MARK_END_CLEARANCE,
                )
            return runs
        if kind in ("edges", "sides"):
            runs = {"region": target_region(self.rect, 0.1), "extend": self.nozzle_offset}
            if kind == "sides":
                return side_passes(grid, need, self.edge_offsets, free=free, **runs)
            islands = side_passes(
                grid, need, self.edge_offsets[:1], islands_only=True, free=free, **runs
            )
            return islands + edge_passes(
                grid, need, self.edge_offsets, corner_radius=self.corner_radius, free=free, **runs
            )
        x0, y0, x1, y1 = self.rect
        along = 0 if abs(x1 - x0) >= abs(y1 - y0) else 1
        cells = lane_cells(
            grid,
            need,
            self.rect,
            lane_width=self.lane_width,
            lane_margin=self.lane_margin,
            extend=self.nozzle_offset,
            axis=along if kind == "lanes" else 1 - along,
            free=free,
        )
        if kind == "lanes":  # short lanes are mostly turning: the cross round does them across
            cells = [c for c in cells if c.length / len(c.stretches) >= MIN_MEAN_LANE]
        return cells

    @property
    def _known_free(self) -> BaseGeometry:
        """The free floor of the known map, without the bump marks (shapely; it never changes
        during a run, so it is made once)."""
        if self._known_free_cache is None:
            self._known_free_cache = free_space_of(self.nav.known)
        return self._known_free_cache

    @property
    def _need(self) -> np.ndarray:
        """The reachable floor of the rectangle not yet believed swept (grid cells)."""
        return self._reachable & ~self.belief.swept

    def _gain(self, variant: np.ndarray | tuple[np.ndarray, ...]) -> float:
        """Floor (m²) still to sweep in the `PASS_BAND` of a pass driven as `variant` (a
        cell's lanes, or a run's path)."""
        paths = list(variant) if isinstance(variant, tuple) else [variant]
        return band_area(paths, self._need, self.nav.grid, PASS_BAND)

    def _still_needed(self, path: np.ndarray) -> bool:
        return still_needed(path, self._need, self.nav.grid, EDGE_BAND) >= MIN_NEEDED

    def _replan(
        self,
        s: Sense,
        start: tuple[float, float] | None = None,
        carry_on: np.ndarray | None = None,
    ) -> None:
        """Plan the current round again for what is left (ordered from `start`, default: here;
        first the cell that carries on with the lane `carry_on`, if one does:
        `order_passes`) and go on with it."""
        if self._restart:  # the last round stalled: out of the spot by the dock, then afresh
            self._restart = False
            self.round, self.plan = -1, []
            self._go_home(s)
            return
        if self._round_stalled:  # this round keeps failing: leave the rest of it
            self._round_stalled = False
            self.plan = []
            self._advance(s)
            return
        here = (s.x, s.y) if start is None else start
        passes = self._passes(ROUNDS[self.round]) if self.round >= 0 else []
        self.plan = order_passes(passes, here, self._blocked, carry_on=carry_on)
        self._advance(s)

    def _count(self, why: str, t: float) -> bool:
        """Count one replan; False (and the run finished) past the bounds: `max_replans` in a
        row without the swept floor growing in the last round, or `max_total_replans` in all.
        In an earlier round that many leave the rest of the round for the next ones (the
        next replan moves on)."""
        self.replans += 1
        swept = int(self.belief.swept.sum())
        if swept - self._progress_mark >= PROGRESS_CELLS:
            self._progress_mark, self._stalled = swept, 0
        self._stalled += 1
        last = self.round >= len(ROUNDS) - 1
        if self._stalled > self.max_replans and last and self._can_restart(t):
            self.restarts += 1
            self.skipped.append((round(t, 1), f"rounds begun again ({why})"))
            self._stalled, self._restart = 0, True
            return True
        if (self._stalled > self.max_replans and last) or self.replans >= self.max_total_replans:
            self._finish(f"gave up after {self._stalled} replans without progress ({why})")
            return False
        if self._stalled > self.max_replans:
            self.skipped.append((round(t, 1), f"{ROUNDS[self.round]} round left ({why})"))
            self._stalled, self._round_stalled = 0, True
        return True

    def _can_restart(self, t: float) -> bool:
        """Whether a stalled last round may begin the rounds again, from the dock (tried even
        if a recent trip failed: the way there gets the robot out of where it is stuck):
        restarts are left (`max_restarts`), and at least `RESTART_SHARE` of the reachable floor
        is still to sweep."""
        if self.restarts >= self.max_restarts or self.dock is None:
            return False
        left = int(self._need.sum())
        return left >= RESTART_SHARE * int(self._reachable.sum())

    def _stuck(self, s: Sense) -> bool:
        """Half the bound of fruitless replans used up: leave the spot for the dock (once per
        run of them) and resume from there, away from what it kept running into; only when
        the pose has drifted `STUCK_SHARE` of the way to the re-homing bound, so that the trip
        also re-zeroes something (else it only costs time and counts as a re-homing)."""
        if self._stalled != self.max_replans // 2 or self._homing or not self._can_home(s.t):
            return False
        if (
            s.position_sigma < STUCK_SHARE * self.rehome_sigma
            and s.heading_sigma < STUCK_SHARE * self.rehome_heading
        ):
            return False
        self._go_home(s)
        return True

    def _advance(self, s: Sense) -> None:
        """Go on: the next pass of the plan, else the next round, else finish."""
        self.steps, self.step = [], None
        self.follower = None
        while True:
            if self.plan:
                wall_run = isinstance(self.plan[0][0], WallRun)  # it fixes its own pose
                edge = isinstance(self.plan[0][0], EdgePass) and not wall_run
                first_edge = edge and not self._edges_checked
                if self._should_rehome(s, edge=first_edge, wall_run=wall_run):
                    self._re_zero(s, self._position_bound(first_edge, wall_run))
                    return
                self._edges_checked |= first_edge
                self.current, variant = self.plan.pop(0)
                self._pass_mark = int(self.belief.swept.sum())
                self._ends = entry_exit(variant)
                if edge and not self._still_needed(variant):
                    continue  # an earlier pass (a parallel side's) swept its band
                if self.round > 0 and not self._thorough and self._gain(variant) < MIN_PASS_GAIN:
                    continue  # getting there costs more than it sweeps
                if isinstance(self.current, Cell):
                    self.lanes = list(variant)
                    self.edge_path = None
                    entry, heading = self.lanes[0][0], _heading(*self.lanes[0])
                    fix = self._first_lane_fix(s, self.lanes[0])
                    self._run(s, [*fix, ("entry", entry, heading), ("sweep",)])
                    return
                elif isinstance(self.current, WallRun):  # its pose fixed against its face first
                    self.lanes = []
                    spot, self.edge_path = self._wall_run_path(self.current, variant)
                    entry, heading = self.edge_path[0], _heading(*self.edge_path[:2])
                    fix = [("entry", spot, self.current.face.outward), ("fix", self.wall_fixes)]
                    self._run(s, [*fix, ("entry", entry, heading), ("sweep",)])
                    return
                else:
                    self.lanes = []
                    self.edge_path = self._with_leads(variant)
                    entry = self.edge_path[0]
                    heading = _heading(entry, self.edge_path[1])
                self._run(s, [("entry", entry, heading), ("sweep",)])
                return
            self.round += 1
            self._blocked = []
            if self.round >= len(ROUNDS) and not self._thorough:
                self._thorough = True  # the rounds after the lanes again, every pass this time
                self.round = 1
            if self.round >= len(ROUNDS):
                self._finish()
                return
            self.plan = order_passes(self._passes(ROUNDS[self.round]), (s.x, s.y))

    def _pass_done(self, s: Sense) -> None:
        """The current pass is driven to its end: go on. One that swept next to nothing new
        is not planned again this round (both its ends are blocked), or a replan would send
        the robot down it again."""
        if int(self.belief.swept.sum()) - self._pass_mark < FUTILE_CELLS:
            self.skipped.append((round(s.t, 1), "a pass swept nothing new"))
            ends = self._ends
            self._blocked += [tuple(ends[0]), tuple(ends[1])]
        self._advance(s)

    def _lane_done(self, s: Sense) -> None:
        self._forced = 0
        done = self.lanes.pop(0)
        self._lane_end = _heading(*done)
        if not self.lanes:
            self._pass_done(s)
            return
        if self._should_rehome(s):
            self._re_zero(s, self.rehome_sigma)
            return
        lane = self.lanes[0]
        touch = self._wall_touch(s) or self._hop_fix(s, lane[0])
        uturn = self._u_turn(s, lane) if self.u_turns and not touch else None
        if uturn is not None:
            self._run(s, [*uturn, ("sweep",)])
            return
        self._run(s, [*touch, ("entry", lane[0], _heading(*lane)), ("sweep",)])

    def _u_turn(self, s: Sense, lane: np.ndarray) -> list[tuple[Any, ...]] | None:
        """Steps of one turn on to the next lane, where it runs back beside this one: the
        robot turns through 180 degrees while its centre moves across to the next lane
        (`u_turn_radius`), instead of two turns in place and a hop between them. None where
        the lanes do not lie so (the next one begins further on: the wagon would swing round
        nearer the wall this lane ends by), or the way or the wagon's swing lacks room (then:
        turn, hop, turn)."""
        heading = _heading(*lane)
        if abs(heading_error(s.theta + math.pi, heading)) > U_TURN_ALIGN:
            return None
        c, si = math.cos(s.theta), math.sin(s.theta)
        dx, dy = lane[0][0] - s.x, lane[0][1] - s.y
        along, left = dx * c + dy * si, -dx * si + dy * c
        if not U_TURN_SPACING[0] <= abs(left) <= U_TURN_SPACING[1]:
            return None
        if not -U_TURN_BEHIND <= along <= U_TURN_AHEAD:
            return None
        sign, radius = math.copysign(1.0, left), u_turn_radius(abs(left))
        # half-way round, furthest on: a little ahead and half-way across; then the next lane
        on = radius(0.5 * math.pi) / (U_TURN_SHAPE + 1)
        mid = (s.x + on * c - 0.5 * left * si, s.y + on * si + 0.5 * left * c)
        end = (s.x - left * si, s.y + left * c)
        if min(self._clearance_at(*mid), self._clearance_at(*end)) < TURN_CLEARANCE:
            return None
        turn = sign * math.pi
        if not self.belief.swing_clear(s.x, s.y, s.theta, turn, self._occupied, radius=radius):
            return None
        return [("uturn", heading, sign, abs(left))]

    # ------------------------------------------------------------------ steps
    def _run(self, s: Sense, steps: list[tuple[Any, ...]]) -> None:
        """Replace the step queue with `steps` and start the first."""
        self.steps = list(steps)
        self._next_step(s)

    def _next_step(self, s: Sense) -> None:
        """Start the next queued step (expanding 'entry' into how to get there)."""
        self.follower = None
        self._steering = 0.0
        if not self.steps:
            self.step = None
            self.phase = "idle"
            return
        step = self.steps.pop(0)
        kind = step[0]
        self.step = step
        if kind == "entry":
            self.steps[:0] = self._entry_steps(s, np.asarray(step[1], dtype=float), step[2])
            self._next_step(s)
            return
        if kind == "goto":
            # a planned path, driven as straight legs with turns in place between them
            goal = (float(step[1][0]), float(step[1][1]))
            try:
                path = self.nav.plan((s.x, s.y), goal).waypoints
            except PlanningError:
                if self._walled_in(s):  # by its own bump marks: they are forgotten
                    self.skipped.append((round(s.t, 1), "walled in by its own bump marks"))
                    if self._count("walled in by its own bump marks", s.t) and not self._stuck(s):
                        self._replan(s)
                    return
                if self._homing:  # the dock cannot be reached now: carry on, try later
                    self._home_hold = s.t + HOME_HOLD
                    self._homing = False
                    self._replan(s, self.checkpoint)
                else:
                    self._cannot(s, "a pass could not be reached")
                return
            legs: list[tuple[Any, ...]] = []
            for a, b in zip(path[:-1], path[1:], strict=True):
                if math.hypot(*(b - a)) > 0.02:
                    legs += [("turn", _heading(a, b)), ("line", a, b, self.limits.cruise)]
            if step[2] is not None:
                legs.append(("turn", step[2]))
            self.steps[:0] = legs
            self._next_step(s)
            return
        if kind in ("turn", "uturn"):
            self.phase = "rest"  # come to rest first: the wagon must not be coasting
            if kind == "uturn":
                self._turn_sign = step[2]  # towards the next lane
            else:
                self._turn_sign = step[3] if len(step) > 3 else 0.0  # a planned pivot's way round
            self._turn_rate = self.limits.turn_rate
            self._until = s.t + SETTLE_TIME
            return
        if kind == "line":
            self.phase = "drive"
            self.follower = LaneFollower(np.array([step[1], step[2]]), self.limits, speed=step[3])
            return
        if kind == "fix":  # a wall fix from where the robot now stands, if it can
            touch = self._wall_touch(s, always=True)
            if len(step) > 1:  # a wall run's: without the fix it is not driven
                touch.append(("fixed", step[1]))
            self.steps[:0] = touch
            self._next_step(s)
            return
        if kind == "fixed":  # the wall fix a wall run needs: else leave the run
            if self.wall_fixes > step[1]:
                self._next_step(s)
            else:
                self.skipped.append((round(s.t, 1), "no wall fix for a wall run"))
                self._block_entry()
                self._advance(s)
            return
        if kind == "touch":
            self.phase = "touch"
            self._touch_from, self._touch_since = (s.x, s.y), None
            return
        if kind == "path":
            self.phase = "drive"
            self.follower = PolylineFollower(step[1], self.limits, step[2])
            return
        if kind == "reverse":
            self.phase = "reverse"
            self._backing, self._reverse_from, self._reverse_at = False, s.t, (s.x, s.y)
            self._until = s.t + step[1]
            return
        if kind == "back_out":
            # out of a spot with no room to turn: back along the track, or, with the wagon
            # against something behind, ahead where the map has room
            if self._room_behind(s, BACK_OUT):
                self.steps.insert(0, ("reverse", BACK_OUT / BACKOFF_SPEED))
            else:
                ahead = self._room_ahead(s, BACK_OUT)
                if ahead is not None:
                    self.steps.insert(0, ("line", (s.x, s.y), ahead, HOP_SPEED))
            self._next_step(s)
            return
        if kind == "sweep":
            self.phase = "sweep"
            self._lane_end = None
            if self.lanes:
                self.follower = LaneFollower(self.lanes[0], self.limits)
            else:
                self.follower = PolylineFollower(self.edge_path, self.limits, self.limits.sweep)
            return
        if kind == "docked":
            self.phase = "docked"
            self.rezero_requested = True
            return
        if kind in CONTROL_STEPS:
            self.phase = "control"  # acted on by the next tick
            return
        raise AssertionError(f"unknown step {kind!r}")

    def _entry_steps(self, s: Sense, entry: np.ndarray, heading: float) -> list[tuple[Any, ...]]:
        """How to get to `entry` facing `heading` from here: a planned Goto when it is far or
        not in sight, else turn, hop straight there and turn; first arc clear of whatever
        stands too close to turn in place."""
        out: list[tuple[Any, ...]] = []
        if self._clearance_at(s.x, s.y) < TURN_CLEARANCE:
            escape = self._escape_path(s)
            if escape is not None:
                return [("path", escape, 0.25), ("entry", entry, heading)]
            out.append(("reverse", BACKOFF_TIME))
        distance = math.hypot(entry[0] - s.x, entry[1] - s.y)
        if distance > 0.6 or not self.nav.planner.is_segment_free((s.x, s.y), entry):
            return out + [("goto", entry, None), ("turn", heading)]
        if distance > 0.03:
            toward = math.atan2(entry[1] - s.y, entry[0] - s.x)
            out += [("turn", toward), ("line", (s.x, s.y), entry, HOP_SPEED)]
        return out + [("turn", heading)]

    def _cannot(self, s: Sense, why: str) -> None:
        """The current pass cannot be entered from here: remember where (for this round),
        count it, and plan the round again without that way in."""
        self.skipped.append((round(s.t, 1), why))
        self._block_entry()
        if self._count(why, s.t) and not self._stuck(s):
            self._replan(s)

    def _block_entry(self) -> None:
        """Remember the entry of the lane or run now being started as one not to use again (a
        run's own entry, which the plan knows it by, not its lead-in)."""
        if self.lanes:
            self._blocked.append(tuple(self.lanes[0][0]))
        elif self.edge_path is not None:
            self._blocked.append(tuple(self._ends[0]))

    # ------------------------------------------------------------------ clearance
    def _clearance(self) -> np.ndarray:
        """The map's clearance (m): distance from each cell to the nearest occupied one."""
        if self._clear_cache is None or self._clear_cache[0] != self.nav.version:
            self._clear_cache = (self.nav.version, self.nav.grid.clearance())
        return self._clear_cache[1]

    def _clearance_at(self, x: float, y: float) -> float:
        grid = self.nav.grid
        row, col = grid.world_to_cell(x, y)
        if not grid.in_bounds(row, col):
            return 0.0
        return float(self._clearance()[row, col])

    def _occupied(self, pts: np.ndarray) -> np.ndarray:
        grid = self.nav.grid
        res = grid.resolution
        cols = np.floor((pts[:, 0] - grid.origin[0]) / res).astype(np.intp)
        rows = np.floor((pts[:, 1] - grid.origin[1]) / res).astype(np.intp)
        ny, nx = grid.shape
        inside = (rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)
        out = ~inside
        out[inside] = grid.occupied[rows[inside], cols[inside]]
        return out

    def _forget_pinning_marks(self, s: Sense) -> bool:
        """Pinned with no multi-point turn out: the bump marks within `WALLED_IN` m are
        evidence, not walls (a wagon's knock while turning reads as a bump ahead), and the
        robot stands where it does: they are forgotten, once per spot (`PINNED_SPOT` m), and
        there again only once a mark was laid near it since. True if any were."""
        here = [t for x, y, t in self._unpinned_at if _same_spot(s, ((x, y),))]
        if here:
            newest = self.nav.newest_bump_near(s.x, s.y, WALLED_IN)
            if newest is None or newest <= max(here):
                return False
        self._unpinned_at.append((s.x, s.y, s.t))
        if self.nav.forget_bumps_near(s.x, s.y, WALLED_IN) == 0:
            return False
        self.skipped.append((round(s.t, 1), "pinned by its own bump marks"))
        return True

    def _walled_in(self, s: Sense) -> bool:
        """A pass could not be planned to: when the dock cannot be either, the robot is cut off
        from the room on its map, most likely by bump marks round it (evidence, not walls: it
        got where it stands). Those within `WALLED_IN` m are forgotten; True if any were."""
        if self.dock is None or not self.nav.bumps:
            return False
        try:
            self.nav.plan((s.x, s.y), (self.dock[0], self.dock[1]))
            return False  # it can get away: the pass is what cannot be reached
        except PlanningError:
            pass
        return self.nav.forget_bumps_near(s.x, s.y, WALLED_IN) > 0

    def _room_behind(self, s: Sense, distance: float) -> bool:
        """Whether the robot can reverse `distance` m from where it stands (`_room_behind_at`)."""
        phi = s.theta if self.belief.phi is None else self.belief.phi
        return self._room_behind_at(s.x, s.y, s.theta, phi, distance)

    def _room_behind_at(self, x: float, y: float, theta: float, phi: float, d: float) -> bool:
        """Whether the robot at (x, y, theta), its wagon trailing at `phi`, can reverse `d` m:
        its centre keeps the chassis' half-width from everything on the map (or the clearance
        it has there, if less), and the wagon behind it keeps clear of what it would be pushed
        into."""
        c, si = math.cos(theta), math.sin(theta)
        if not self._clear_from(x, y, theta, -d, min(ROBOT_HALF_WIDTH, self._clearance_at(x, y))):
            return False
        hx = x - (d + self.belief.hitch) * c
        hy = y - (d + self.belief.hitch) * si
        for k in np.arange(0.0, WAGON_REACH + 1e-9, 0.05):
            p = (hx - k * math.cos(phi), hy - k * math.sin(phi))
            if self._clearance_at(*p) < WAGON_CLEARANCE:
                return False
        return True

    def _room_ahead(self, s: Sense, distance: float) -> np.ndarray | None:
        """The point `distance` m straight ahead when the chassis keeps its half-width from
        everything on the map on the way there; else None."""
        if not self._clear_from(s.x, s.y, s.theta, distance, ROBOT_HALF_WIDTH):
            return None
        return np.array([s.x + distance * math.cos(s.theta), s.y + distance * math.sin(s.theta)])

    def _clear_from(
        self, x: float, y: float, theta: float, distance: float, clearance: float
    ) -> bool:
        """Whether the robot's centre keeps `clearance` from everything on the map all the way
        `distance` m from (x, y) along `theta` (< 0: backwards), sampled every 5 cm."""
        c, si = math.cos(theta), math.sin(theta)
        sign = math.copysign(1.0, distance)
        for d in np.arange(0.05, abs(distance) + 1e-9, 0.05):
            if self._clearance_at(x + sign * d * c, y + sign * d * si) < clearance:
                return False
        return True

    def _with_leads(self, path: np.ndarray, lead_in: bool = True) -> np.ndarray:
        """An edge path with a lead-in (unless not `lead_in`) and a lead-out: the robot merges
        onto it and leaves it on a gentle slant, never turning in place beside the wall it
        follows (the swinging wagon would hit it)."""
        out = [np.asarray(path, dtype=float)]
        for end, sign in ((0, -1.0), (-1, 1.0))[0 if lead_in else 1 :]:
            a = path[end]
            b = path[min(6, len(path) - 1)] if end == 0 else path[max(len(path) - 7, 0)]
            t = (a - b) if end == -1 else (b - a)
            norm = float(np.hypot(*t))
            if norm < 1e-9:
                continue
            t = t / norm
            n = np.array([-t[1], t[0]])
            if self._clearance_at(*(a - 0.15 * n)) > self._clearance_at(*(a + 0.15 * n)):
                n = -n  # the inward side is where there is more room
            for along, inward in ((0.5, 0.3), (0.35, 0.2)):
                p = a + sign * along * t + inward * n
                if self._clearance_at(*p) >= LEAD_CLEARANCE:
                    out.insert(0 if end == 0 else len(out), p[None, :])
                    break
        return np.vstack(out)

    def _wall_run_path(self, run: WallRun, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the robot faces a wall run's face for its fix, and the run's path with its way
        on and off. The spot is `FIX_STANDOFF` m in from the run, at the first of `FIX_SPOTS`
        (m along the run from its start, moved in front of the face where the run begins past
        its end, by the drive's goal tolerance more than `_wall_ahead` asks) with room to turn
        there, wagon and all (the last of them otherwise). The path begins there and merges
        onto the run `FIX_MERGE` m further on; from a spot further along than the last of
        `FIX_SPOTS` (a sofa's side, the run starting past its end) the robot goes back to the
        run's own start, in the open past the face, merging onto it with an edge run's
        lead-in. Over its last `FIX_MERGE` m it drifts `FIX_STANDOFF` in again, to where the
        chassis' corners clear the face when it turns in place; an edge run's lead-out follows
        where there is room for one."""
        path = np.asarray(path, dtype=float)
        t = path[-1] - path[0]
        length = float(np.hypot(*t))
        t = t / max(length, 1e-9)
        face = run.face
        inward = face.inward
        along = (path - path[0]) @ t
        half = self._fix_half_span
        side = 1 - face.axis  # the coordinate along the face
        for a in FIX_SPOTS:
            spot = path[0] + a * t + FIX_STANDOFF * inward
            spot[side] = min(max(spot[side], face.lo + half), face.hi - half)
            if (
                self._clearance_at(*spot) >= FIX_CLEARANCE
                and self._clearance_at(*(spot - TOW_ROOM * t)) >= FIX_CLEARANCE
            ):
                break
        a = float((spot - path[0]) @ t)
        past_end = a > FIX_SPOTS[-1] + 1e-9  # fixed on the face, the run begun past its end
        keep = along >= (0.0 if past_end else a + FIX_MERGE)
        if keep.sum() < 2:
            return spot, np.vstack([spot[None, :], path[-1:] + FIX_STANDOFF * inward])
        path, along = path[keep], along[keep]
        drift = np.clip((along - (length - FIX_MERGE)) / FIX_MERGE, 0.0, 1.0)
        path = path + (FIX_STANDOFF * drift)[:, None] * inward
        if past_end:  # merging onto it, the wagon falls in line before the face begins
            return spot, self._with_leads(path)
        return spot, np.vstack([spot[None, :], self._with_leads(path, lead_in=False)])

    @property
    def _fix_half_span(self) -> float:
        """How far (m) along a face a fix spot keeps from its ends: the chassis' half-width,
        `FACE_MARGIN`, and the drive's goal tolerance (the drive there may stop short)."""
        return ROBOT_HALF_WIDTH + FACE_MARGIN + self.limits.goal_tolerance

    def _escape_path(self, s: Sense) -> np.ndarray | None:
        """A short forward arc out of a tight spot (no room to turn in place): the smallest
        turn away whose point 0.4 m on has room; None when there is none."""
        here = self._clearance_at(s.x, s.y)
        for k in (0, 1, -1, 2, -2, 3, -3):
            ang = s.theta + math.radians(10.0) * k
            p = np.array([s.x + 0.4 * math.cos(ang), s.y + 0.4 * math.sin(ang)])
            mid = np.array([s.x + 0.2 * math.cos(ang), s.y + 0.2 * math.sin(ang)])
            near = np.array([s.x + 0.1 * math.cos(ang), s.y + 0.1 * math.sin(ang)])
            if (
                self._clearance_at(*p) >= LEAD_CLEARANCE
                and self._clearance_at(*mid) >= here
                and self._clearance_at(*near) >= here
            ):
                return np.array([[s.x, s.y], mid, p])
        return None

    def _way_round(
        self,
        x: float,
        y: float,
        theta: float,
        heading: float,
        *,
        phi: float | None = None,
        margin: float = SWING_MARGIN,
    ) -> float | None:
        """The sign of a turn in place at (x, y) from `theta` to `heading` that keeps the wagon
        (trailing at `phi`, default: the model's) `margin` m off the map, the short way tried
        first; None when neither way is clear."""
        err = heading_error(theta, heading)
        for turn in (err, err - math.copysign(2.0 * math.pi, err)):
            if self.belief.swing_clear(x, y, theta, turn, self._occupied, margin=margin, phi=phi):
                return math.copysign(1.0, turn)
        return None

    def _reposition(self, s: Sense, heading: float) -> list[tuple[Any, ...]] | None:
        """Steps to a spot along the current heading (ahead up to 0.6 m, or back up to 0.3 m)
        where turning to `heading` keeps the wagon clear, the nearest first; else the escape
        arc; None when nothing helps. Driving ahead also lines the wagon up behind."""
        c, si = math.cos(s.theta), math.sin(s.theta)
        for d in REPOSITION_STEPS:
            p = np.array([s.x + d * c, s.y + d * si])
            k = np.linspace(0.0, 1.0, 5)[:, None]
            line = np.array([s.x, s.y]) + k * (p - np.array([s.x, s.y]))
            if min(self._clearance_at(*q) for q in line) < ROBOT_HALF_WIDTH:
                continue
            # the wagon trails straighter after a drive ahead
            phi = s.theta if d > 0 else None
            if self._way_round(p[0], p[1], s.theta, heading, phi=phi) is not None:
                if d > 0:
                    return [("line", (s.x, s.y), p, 0.2)]
                return [("reverse", -d / BACKOFF_SPEED)]
        escape = self._escape_path(s)
        return [("path", escape, 0.25)] if escape is not None else None

    def _multi_point_turn(self, s: Sense, heading: float) -> list[tuple[Any, ...]] | None:
        """Steps out of a spot where the robot is pinned: up to `PIVOT_DEPTH` partial turns in
        place, each followed by a short drive ahead or back, after which the wagon has room to
        swing round to `heading` (breadth first: the fewest moves, the smallest turns first),
        or by that turn at once (a lone pivot, marked ``"lone"``: not where one bumped). The
        swing is checked `PIVOT_MARGIN` off the map; None when no such sequence exists."""

        def swing(x: float, y: float, theta: float, phi: float, turn: float) -> bool:
            return self.belief.swing_clear(
                x, y, theta, turn, self._occupied, margin=PIVOT_MARGIN, phi=phi
            )

        # a pivot alone (no move after it) is planned on the model's wagon to the centimetre:
        # not again where one bumped
        lone = not _same_spot(s, self._pivot_bumped_at)
        phi0 = s.theta if self.belief.phi is None else self.belief.phi
        frontier: list[tuple[tuple[float, float, float, float], list[tuple[Any, ...]]]]
        frontier = [((s.x, s.y, s.theta, phi0), [])]
        for _ in range(PIVOT_DEPTH):
            deeper = []
            for (x, y, theta, phi), steps in frontier:
                for deg in PIVOTS:
                    turn = math.radians(deg)
                    if not swing(x, y, theta, phi, turn):
                        continue
                    th = theta + turn
                    ph = self.belief.phi_after_turn(theta, turn, phi)
                    pivot = ("turn", th, "again", math.copysign(1.0, turn))
                    if lone and (
                        sign := self._way_round(x, y, th, heading, phi=ph, margin=PIVOT_MARGIN)
                    ):  # the pivot alone: then the wagon has room to swing round from here
                        lone_pivot = (*pivot[:2], "lone", pivot[3])
                        return [*steps, lone_pivot, ("turn", heading, "lone", sign)]
                    for d in PIVOT_MOVES:
                        if d > 0:
                            if not self._clear_from(x, y, th, d, ROBOT_HALF_WIDTH):
                                continue
                        elif not self._room_behind_at(x, y, th, ph, -d):
                            continue
                        to = (x + d * math.cos(th), y + d * math.sin(th))
                        move = (
                            ("line", (x, y), to, HOP_SPEED)
                            if d > 0
                            else ("reverse", -d / BACKOFF_SPEED)
                        )
                        after = th if d > 0 else ph  # driving ahead lines the wagon up behind
                        plan = [*steps, pivot, move]
                        sign = self._way_round(
                            to[0], to[1], th, heading, phi=after, margin=PIVOT_MARGIN
                        )
                        if sign is not None:
                            return [*plan, ("turn", heading, "again", sign)]
                        deeper.append(((to[0], to[1], th, after), plan))
            frontier = deeper
        return None

    # ------------------------------------------------------------------ wall fixes
    def _wall_touch(
        self, s: Sense, always: bool = False, direction: float | None = None
    ) -> list[tuple[Any, ...]]:
        """Steps of a wall fix from here (module doc), or none: the heading is still good enough
        (unless `always`), or no face (a room wall, a side of furniture) stands squarely ahead
        (or towards `direction`) with nothing on the map before it."""
        if not self.faces or (
            not always and s.heading_sigma <= TOUCH_SHARE * self.rehome_heading
        ):
            return []
        ahead = self._wall_ahead(s.x, s.y, s.theta if direction is None else direction)
        if ahead is None:
            return []
        heading, axis, face, reach = ahead
        sign = round(math.cos(heading)) if axis == 0 else round(math.sin(heading))
        if not self._clear_before(s.x, s.y, heading, reach):
            return []
        return [("turn", heading), ("touch", heading, axis, face - sign * CHASSIS_FRONT, reach)]

    def _lane_end_fix(self, s: Sense) -> list[tuple[Any, ...]]:
        """Steps of a wall fix against the face the lane just ended by (`_wall_touch`), once per
        lane end, or none: a bump turning there is most likely a chassis corner (0.24 m from the
        centre) meeting that face, the pose off along the lane by more than the margin the
        lanes leave the corners (a fix that meets something sooner fixes nothing: `_touch`)."""
        heading, self._lane_end = self._lane_end, None
        if heading is None or not self.lanes or self._homing:
            return []
        return self._wall_touch(s, always=True, direction=heading)

    def _clear_before(self, x: float, y: float, heading: float, reach: float) -> bool:
        """Whether the map has nothing in the chassis' width from its front, at (x, y) facing
        `heading`, to `reach` m ahead of it (less 2.5 cm: the face it would touch there)."""
        c, si = math.cos(heading), math.sin(heading)
        along = np.arange(0.0, reach - 0.025, 0.05) + CHASSIS_FRONT
        side = np.array([-ROBOT_HALF_WIDTH, 0.0, ROBOT_HALF_WIDTH])
        a, b = (m.ravel() for m in np.meshgrid(along, side))
        pts = np.stack([x + a * c - b * si, y + a * si + b * c], axis=1)
        return not (len(pts) and self._occupied(pts).any())

    def _hop_fix(self, s: Sense, entry: np.ndarray) -> list[tuple[Any, ...]]:
        """Steps of a wall fix before the hop to the next lane, or none: where the hop heads
        squarely for a face within `TOUCH_REACH` (`_wall_ahead`) and the position's uncertainty has
        passed `HOP_FIX_SIGMA` (the lanes keep the chassis only `lane_margin` minus its
        half-width off a wall), the robot turns to face it and fixes the coordinate across it
        (a lane end fixes the other one)."""
        if not self.faces or s.position_sigma <= HOP_FIX_SIGMA:
            return []
        ahead = self._wall_ahead(s.x, s.y, math.atan2(entry[1] - s.y, entry[0] - s.x))
        return [] if ahead is None else [("turn", ahead[0]), ("fix",)]

    def _first_lane_fix(self, s: Sense, lane: np.ndarray) -> list[tuple[Any, ...]]:
        """Steps of a wall fix at the entry of a cell's first lane, or none: where the lane
        runs beside a face (`_wall_ahead`) within `TOUCH_REACH` of its entry and the position's
        uncertainty has passed `HOP_FIX_SIGMA`, the robot faces that wall at the entry and
        fixes the coordinate across it before it sweeps. The lane keeps the chassis only
        `lane_margin` minus its half-width off the wall, and the wagon swings towards it at
        the lane's end: a robot further over than it believes pins itself in the corner."""
        if not self.faces or s.position_sigma <= HOP_FIX_SIGMA:
            return []
        entry = lane[0]
        along = _heading(*lane)
        near = [
            ahead
            for side in (0.5 * math.pi, -0.5 * math.pi)
            if (ahead := self._wall_ahead(entry[0], entry[1], along + side)) is not None
        ]
        if not near:
            return []
        heading = min(near, key=lambda a: a[3])[0]
        return [("entry", entry, heading), ("fix",)]

    def _wall_ahead(
        self, x: float, y: float, direction: float
    ) -> tuple[float, int, float, float] | None:
        """The face (a room wall, a side of a sofa) squarely ahead of (x, y) looking along
        `direction` (within `TOUCH_ALIGN` of its normal), wide enough for both front corners
        (`FACE_MARGIN` to spare either side), the nearest such one, if the chassis' front is
        at most `TOUCH_REACH` from it: (the heading facing it, the axis across it, its
        coordinate, that distance), or None. (What else stands in between the map tells.)"""
        heading = math.remainder(
            round(direction / (0.5 * math.pi)) * 0.5 * math.pi, 2.0 * math.pi
        )
        if abs(heading_error(direction, heading)) > TOUCH_ALIGN:
            return None
        best: tuple[float, int, float, float] | None = None
        span = ROBOT_HALF_WIDTH + FACE_MARGIN
        for face in self.faces:
            if abs(heading_error(face.outward, heading)) > 1e-6:
                continue
            here, side = (x, y) if face.axis == 0 else (y, x)
            if not face.lo <= side - span <= side + span <= face.hi:
                continue
            sign = round(math.cos(heading)) if face.axis == 0 else round(math.sin(heading))
            reach = sign * (face.value - here) - CHASSIS_FRONT
            if reach > 0.0 and (best is None or reach < best[3]):
                best = (heading, face.axis, face.value, reach)
        return best if best is not None and best[3] <= TOUCH_REACH else None

    def _touch(self, s: Sense) -> tuple[float, float]:
        """Crawl into the wall ahead and push on until squared up against it, then ask the env
        for the fix and reverse to where the crawl began."""
        _, heading, axis, value, reach = self.step
        crawled = math.hypot(s.x - self._touch_from[0], s.y - self._touch_from[1])
        slack = TOUCH_SLACK + 3.0 * s.position_sigma
        if self._touch_since is None:
            # a bump before it has got going is what it already touched (a wall it scrapes
            # sideways), not the face ahead, however uncertain the pose
            if s.bumped and crawled >= max(reach - slack, min(0.5 * reach, TOUCH_MIN_CRAWL)):
                self._touch_since = s.t
            elif s.bumped or crawled > reach + slack:
                # sooner than the wall can be (something the map lacks, or the pose far off),
                # or no wall where the map has it: no fix, and no mark either; no wall there
                # means the pose is off, which the dock puts right
                back = ("reverse", crawled / BACKOFF_SPEED)
                if not s.bumped and not self._homing and self._can_home(s.t):
                    self.skipped.append((round(s.t, 1), "no wall where the map has it"))
                    self._run(s, [back, ("rehome",)])
                    return 0.0, 0.0
                self.steps.insert(0, back)
                self._next_step(s)
                return 0.0, 0.0
            # most of the way at APPROACH_SPEED, the rest crawling
            near = crawled >= reach - TOUCH_SLACK - APPROACH_STOP
            return (CRAWL_SPEED if near else APPROACH_SPEED), 0.0
        if s.t - self._touch_since < SQUARE_TIME:
            return CRAWL_SPEED, 0.0
        self.wall_fix = WallFix(axis, value, heading, *WALL_FIX_SIGMA)
        self.wall_fixes += 1
        self.steps.insert(0, ("reverse", crawled / BACKOFF_SPEED))
        self._next_step(s)
        return 0.0, 0.0

    # ------------------------------------------------------------------ re-homing
    def _can_home(self, t: float) -> bool:
        """Whether a trip to the dock is possible now: there is one, re-homings are left, and
        no recent trip failed or got lost (`HOME_HOLD`)."""
        return (
            self.dock is not None
            and self.rehomes < self.max_rehomes
            and t >= self._home_hold
        )

    def _should_rehome(self, s: Sense, edge: bool = False, wall_run: bool = False) -> bool:
        """Whether the pose is too uncertain for what comes next: the edge runs keep only a few
        centimetres from the walls they follow, so they start with at most `edge_sigma`; a wall
        run's fix puts right the coordinate across its wall, not the one along it, which must
        be within `WALL_RUN_SIGMA` for the run to stop short of what stands at its end."""
        if not self._can_home(s.t):
            return False
        bound = self._position_bound(edge, wall_run)
        return s.position_sigma > bound or s.heading_sigma > self.rehome_heading

    def _position_bound(self, edge: bool, wall_run: bool) -> float:
        """The position uncertainty (m) what comes next may start with (`_should_rehome`)."""
        return self.edge_sigma if edge else WALL_RUN_SIGMA if wall_run else self.rehome_sigma

    def _re_zero(self, s: Sense, bound: float) -> None:
        """Put the pose right before going on: where only its heading has grown too uncertain
        (the position within `bound`), with a wall fix against the nearest face (`_fix_trip`);
        else, for a bound above `CORNER_SIGMA`, against two faces square to each other
        (`_corner_trip`) where they are nearer than the dock; else at the dock; then resume
        here (the check point)."""
        trip, fixes = None, 0
        if s.position_sigma <= bound:
            trip, fixes = self._fix_trip(s), 1
        elif bound > CORNER_SIGMA:
            trip, fixes = self._corner_trip(s), 2
        self._take_trip(s, trip, fixes)

    def _take_trip(self, s: Sense, trip: list[tuple[Any, ...]] | None, fixes: int) -> None:
        """Set off on a fix trip that makes `fixes` wall fixes, then resume here (the check
        point); without a trip, to the dock."""
        if trip is None:
            self._go_home(s)
            return
        self.checkpoint = (s.x, s.y)
        self._trip_fixes = self.wall_fixes + fixes
        self._run(s, [*trip, ("resume",)])

    def _fix_trip(self, s: Sense) -> list[tuple[Any, ...]] | None:
        """Steps of a trip to the nearest face (a room wall, a side of furniture) to fix the
        heading against it (`_nearest_fix`); None when there is none, or a recent trip fell
        short of its fixes."""
        if s.t < self._fix_hold:
            return None
        best = self._nearest_fix(s.x, s.y)
        if best is None:
            return None
        _, spot, face = best
        return [("goto", spot, face.outward), ("fix",)]

    def _corner_trip(self, s: Sense) -> list[tuple[Any, ...]] | None:
        """Steps of a trip that fixes both coordinates (and the heading) against two faces
        square to each other, the nearer one first: the Cye's corner checkpoint, which puts
        the pose right as the dock does. None when there are no such faces, a recent trip fell
        short of its fixes, or the way round them and back is no shorter than to the dock and
        back."""
        if s.t < self._fix_hold or self.dock is None:
            return None
        margin = 2.0 * s.position_sigma
        here = (s.x, s.y)
        best: tuple[float, list[tuple[Any, ...]]] | None = None
        for first in (0, 1):
            a = self._nearest_fix(*here, margin=margin, axis=first)
            if a is None:
                continue
            b = self._nearest_fix(*a[1], margin=margin, axis=1 - first)
            if b is None:
                continue
            length = a[0] + b[0] + math.dist(b[1], here)
            if best is None or length < best[0]:
                goto_a, goto_b = (("goto", f[1], f[2].outward) for f in (a, b))
                best = (length, [goto_a, ("fix",), goto_b, ("fix",)])
        if best is None or best[0] >= 2.0 * math.dist(here, self.dock[:2]):
            return None
        return best[1]

    def _nearest_fix(
        self, x: float, y: float, margin: float = 0.0, axis: int | None = None
    ) -> tuple[float, tuple[float, float], Face] | None:
        """The nearest spot to (x, y) to fix the pose against a face (of `axis` across, if
        given) from: `HOME_FIX_STANDOFF` m in front of it, across from (x, y), `margin` m
        more than `_fix_half_span` from its ends (a pose that far off still meets it), where
        the map has room to turn and nothing between the spot and the face: (the distance,
        the spot, the face), or None."""
        span = self._fix_half_span + margin
        best: tuple[float, tuple[float, float], Face] | None = None
        for face in self.faces:
            if face.hi - face.lo < 2.0 * span or axis not in (None, face.axis):
                continue
            along = min(max(y if face.axis == 0 else x, face.lo + span), face.hi - span)
            spot = self._fix_spot(face, along)
            distance = math.hypot(spot[0] - x, spot[1] - y)
            if best is not None and distance >= best[0]:
                continue
            if self._clearance_at(*spot) < TURN_CLEARANCE or not self._clear_before(
                *spot, face.outward, HOME_FIX_STANDOFF - CHASSIS_FRONT
            ):
                continue
            best = (distance, spot, face)
        return best

    def _go_home(self, s: Sense) -> None:
        """Drive to the dock (or, looking for a missed one, to the next `DOCK_SEARCH` spot
        round it) and ask to be re-zeroed there."""
        assert self.dock is not None
        if not self._homing:  # a fresh trip: resume here afterwards
            self.checkpoint = (s.x, s.y)
            self._home_bumps = self._home_turn_bumps = 0
            self._dock_try = 0
        self._homing = True
        dx, dy, dth = self.dock
        if self._dock_try:
            along, left = DOCK_SEARCH[self._dock_try - 1]
            dx += along * math.cos(dth) - left * math.sin(dth)
            dy += along * math.sin(dth) + left * math.cos(dth)
        steps: list[tuple[Any, ...]] = [("goto", (dx, dy), dth), ("docked",)]
        if not self._dock_try and s.position_sigma > HOME_FIX_SIGMA:
            steps[:0] = self._home_fix()
        if self._clearance_at(s.x, s.y) < TURN_CLEARANCE:
            escape = self._escape_path(s)
            steps[:0] = [("path", escape, 0.25)] if escape is not None else [("back_out",)]
        self._run(s, steps)

    def _home_fix(self) -> list[tuple[Any, ...]]:
        """On the way to the dock: wall fixes against the nearest wall across each axis, each
        from `HOME_FIX_STANDOFF` m off it in line with the dock (the Cye's corner checkpoint),
        so that the robot arrives where the dock's guides catch it; none without known walls."""
        if self.walls is None or self.dock is None:
            return []
        dock = self.dock[:2]

        def gap(face: Face) -> float:
            return abs(face.value - dock[face.axis])

        # per axis the nearer of its two walls (on a tie the one at the lower coordinate)
        nearest = [
            min((f for f in self.wall_faces if f.axis == axis), key=lambda f: (gap(f), f.value))
            for axis in (0, 1)
        ]
        steps: list[tuple[Any, ...]] = []
        for face in sorted(nearest, key=gap):
            steps += [("goto", self._fix_spot(face, dock[1 - face.axis]), face.outward), ("fix",)]
        return steps

    def _fix_spot(self, face: Face, along: float) -> tuple[float, float]:
        """Where the robot faces `face` for a fix: `HOME_FIX_STANDOFF` m in front of it, at
        `along` (the coordinate along it)."""
        across = face.value + HOME_FIX_STANDOFF * float(face.inward[face.axis])
        return (across, along) if face.axis == 0 else (along, across)

    def dock_missed(self, s: Sense) -> None:
        """Called by the env when the robot stands where it believes the dock is and the dock
        has not taken it (its pose is off by more than the dock's guides catch): look for it
        round there (`DOCK_SEARCH`), then carry on without it for `HOME_HOLD` s."""
        self.rezero_requested = False
        if self._dock_try < len(DOCK_SEARCH):
            self._dock_try += 1
            self._go_home(s)
            return
        self.skipped.append((round(s.t, 1), "missed the dock"))
        self._homing = False
        self._home_hold = s.t + HOME_HOLD
        self._replan(s, self.checkpoint)

    def rezeroed(self, s: Sense) -> None:
        """Called by the env once the dock has re-zeroed the odometry: resume at the check point
        (the plan of the current round is made again, starting with the pass nearest to it)."""
        self.rezero_requested = False
        self._homing = False
        self.rehomes += 1
        self._replan(s, self.checkpoint)

    # ------------------------------------------------------------------ end
    def _finish(self, why: str | None = None) -> None:
        self.phase = "done"
        self.steps, self.step = [], None
        self.follower = None
        n = int(self._reachable.sum())
        self.covered = float((self.belief.swept & self._reachable).sum()) / n if n else 0.0
        if why is None and self.covered >= self.success_fraction:
            self.outcome = "covered"
            self.status = PrimitiveStatus.SUCCEEDED
            return
        self.outcome = "partial"
        self.reason = "boxed_in" if why else "partial"
        detail = why or "the rest could not be reached"
        self._fail(
            f"partial coverage: {100 * self.covered:.0f} % of the reachable free floor in the "
            f"rectangle swept ({detail})"
        )

    # ------------------------------------------------------------------ bumps
    def _bumped(self, s: Sense) -> tuple[float, float]:
        """A bump: always back off first (briefly: the towed wagon). Driving ahead into
        something new: put it on the map and plan the round again. A bump the known map
        explains (a wall) means the pose is off: re-home (brushing the wall an edge run follows:
        leave it at a slant instead; a wall run, 2 cm off a wall it was just fixed against,
        re-homes). Turning in place or on a tight arc (a chassis corner, 0.24 m from the
        centre, or the swinging wagon met something, where the bump does not say): nothing to
        mark; drop the pass (at a lane's end, by the face it ran up to: a wall fix first)."""
        if not self._count("bumps", s.t):
            return 0.0, 0.0
        # what it was doing, not how the impact spun it: a corner clipped driving straight
        # yaws the robot as fast as a turn would
        turning = self.phase in ("turn", "uturn") or abs(self._steering) > WAGON_BUMP_OMEGA
        after: tuple[Any, ...]
        if self._homing and turning:
            # the wagon swung into something on the way home: back out and try again, and
            # after a few tries carry on without the dock for a while
            self._home_turn_bumps += 1
            if self._home_turn_bumps > MAX_HOME_BUMPS:
                self._home_hold = s.t + HOME_HOLD
                self._homing = False
                self._run(s, [("reverse", BACKOFF_TIME), ("replan",)])
                return -BACKOFF_SPEED, 0.0
            else:
                self._run(s, [("back_out",), ("rehome",)])
            return 0.0, 0.0
        if self._homing:
            self._home_bumps += 1
            if self._home_bumps > MAX_HOME_BUMPS:  # lost: the map is not where it believes
                self._homing = False
                after = ("lost",)
            else:
                after = ("rehome",)
        elif turning and (fix := self._lane_end_fix(s)):
            # the turn at a lane's end clipped the face the lane ran up to: the pose is off
            # along the lane. A wall fix against that face puts it right, and then the turn
            lane = self.lanes[0]
            steps = [*fix, ("entry", lane[0], _heading(*lane)), ("sweep",)]
            self._run(s, [("reverse", BACKOFF_TIME), *steps])
            return -BACKOFF_SPEED, 0.0
        elif turning or (self.phase == "drive" and self.step[0] == "path"):
            # a chassis corner or the swinging wagon: where, the bump does not say
            self.skipped.append((round(s.t, 1), "bumps while turning"))
            if self.step is not None and self.step[0] == "turn" and self.step[2:3] == ("lone",):
                self._pivot_bumped_at.append((s.x, s.y))
            self._block_entry()
            last, self._turn_bump_at = self._turn_bump_at, (s.x, s.y)
            if last is not None and _same_spot(s, (last,)):
                # again where it bumped turning last: every plan from here turns there, so
                # first out of the spot (along its track, or ahead where the map has room)
                self._run(s, [("reverse", BACKOFF_TIME), ("back_out",), ("replan",)])
                return -BACKOFF_SPEED, 0.0
            after = ("replan",)
        else:
            # it was driving forwards (its speed may read back for a moment after the impact)
            reach = CHASSIS_FRONT + self.nav.bump_radius
            ahead = (s.x + reach * math.cos(s.theta), s.y + reach * math.sin(s.theta))
            edge = self.phase == "sweep" and self.edge_path is not None
            new = self.nav.add_bump(*ahead, robot=(s.x, s.y) if edge else None)
            can_home = self._can_home(s.t)
            if new and self.phase == "sweep" and len(self.lanes) > 1:
                # on a cell's lane: its next lane, on this side of what it found, next
                back = ("reverse", LANE_BACKOFF_TIME, LANE_BACKOFF)
                self._run(s, [back, ("carry_on", self.lanes[1])])
                return -BACKOFF_SPEED, 0.0
            if new:
                after = ("replan",)
            elif self.phase == "sweep" and self.edge_path is not None:
                # brushing the wall it follows; a wall run, 2 cm from a room wall after a fix,
                # touches it only with its pose off (or runs into the wall ahead): to the dock
                self.wall_contacts += 1
                wall_run = isinstance(self.current, WallRun)
                room_wall = wall_run and self.current.face in self.wall_faces
                after = ("rehome",) if room_wall and can_home else ("leave",)
            else:
                after = ("check",) if can_home else ("replan",)
        self._run(s, [("reverse", BACKOFF_TIME), after])
        return -BACKOFF_SPEED, 0.0

    # ------------------------------------------------------------------ tick
    def tick(self, s: Sense, dt: float) -> tuple[float, float]:
        if self.status is not PrimitiveStatus.RUNNING:
            return 0.0, 0.0
        self.belief.update(s.x, s.y, s.theta, s.v, s.omega, dt)
        if self.rezero_requested:
            return 0.0, 0.0
        # control steps queued after a bump's back-off or an escape
        if self.step is not None and self.step[0] in CONTROL_STEPS:
            kind = self.step[0]
            if kind == "lost":  # the dock is not where it believes: carry on without it a while
                self._home_hold = s.t + HOME_HOLD
                self._replan(s)
            elif kind == "leave":  # arc away from the wall, then the next pass
                escape = self._escape_path(s)
                self._run(s, [("path", escape, 0.25), ("next",)] if escape is not None else [])
                if escape is None:
                    self._advance(s)
            elif kind == "next":
                self._advance(s)
            elif kind == "resume":  # back from a fix trip (one short of its fixes: the dock next)
                if self.wall_fixes < self._trip_fixes:
                    self._fix_hold = s.t + HOME_HOLD
                self._replan(s, self.checkpoint)
            elif kind == "check":  # the pose is off: against two faces, or at the dock
                self._take_trip(s, self._corner_trip(s), 2)
            elif kind == "replan":
                if not self._stuck(s):
                    self._replan(s)
            elif kind == "carry_on":
                if not self._stuck(s):
                    self._replan(s, carry_on=self.step[1])
            else:
                self._go_home(s)
            return 0.0, 0.0
        if s.bumped and self.phase in ("turn", "uturn", "drive", "sweep"):
            return self._bumped(s)
        if self.phase == "reverse":
            # a bump once under way backwards (or still stuck after REVERSE_SLEW s) is the wagon
            # behind backing into something; one sooner is the drive still pushing ahead while
            # it slews round. Stop there and go on
            self._backing |= s.v < -0.5 * BACKOFF_SPEED or s.t >= self._reverse_from + REVERSE_SLEW
            if s.t < self._until and not (s.bumped and self._backing) and not self._backed(s):
                return -BACKOFF_SPEED, 0.0
            self._next_step(s)
            return 0.0, 0.0
        if self.phase == "rest":
            if abs(s.omega) < REST_OMEGA and abs(s.v) < REST_V and s.t >= self._until:
                self.phase = "uturn" if self.step[0] == "uturn" else "turn"
            return 0.0, 0.0
        if self.phase == "turn":
            return self._turn(s)
        if self.phase == "uturn":
            return self._uturn(s)
        if self.phase == "touch":
            return self._touch(s)
        if self.phase == "settle":
            if abs(s.omega) < REST_OMEGA and abs(s.v) < REST_V and s.t >= self._until:
                self._next_step(s)
            return 0.0, 0.0
        if self.phase in ("drive", "sweep"):
            assert self.follower is not None
            v, omega = self.follower.tick(s)
            self._steering = omega
            if self.follower.done:
                if self.phase == "sweep":
                    if self.lanes:
                        self._lane_done(s)
                    else:
                        self._pass_done(s)
                else:
                    self._next_step(s)
            return v, omega
        return 0.0, 0.0

    def _backed(self, s: Sense) -> bool:
        """Whether a reverse step with a distance (its third item) has backed that far."""
        if self.step is None or len(self.step) < 3:
            return False
        dx, dy = s.x - self._reverse_at[0], s.y - self._reverse_at[1]
        return -(dx * math.cos(s.theta) + dy * math.sin(s.theta)) >= self.step[2]

    def _turn(self, s: Sense) -> tuple[float, float]:
        """Turn in place to the step's heading, the way the wagon has room for, then rest."""
        err = heading_error(s.theta, self.step[1])
        if abs(err) < TURN_TOLERANCE:
            self._forced = 0
            self.phase = "settle"
            self._until = s.t + SETTLE_TIME
            return 0.0, 0.0
        if not self._turn_sign:
            sign = self._way_round(s.x, s.y, s.theta, self.step[1])
            if sign is not None:
                self._turn_sign = sign
            else:
                moves = self._reposition(s, self.step[1]) if len(self.step) < 3 else None
                if moves is None and len(self.step) < 3:
                    pivots = self._multi_point_turn(s, self.step[1])
                    if pivots is not None:
                        self.steps[:0] = pivots
                        self._next_step(s)
                        return 0.0, 0.0
                    if self._forget_pinning_marks(s):
                        return 0.0, 0.0  # and look again, on the map without them
                if moves is not None:
                    # drive a little along the heading to where the wagon has room, try again
                    self.steps[:0] = moves + [(self.step[0], self.step[1], "again")]
                    self._next_step(s)
                    return 0.0, 0.0
                if self._homing:  # turn anyway, slowly: the dock fixes the pose
                    self._turn_sign = math.copysign(1.0, err)
                    self._turn_rate = FORCED_TURN_RATE
                elif self._forced < MAX_BACK_OUTS and len(self.step) < 3:
                    # no room where it stands: back out slowly along its track, then go on
                    self._forced += 1
                    self._run(s, [("back_out",), ("replan",)])
                    return 0.0, 0.0
                elif self._can_home(s.t):
                    # pinned where it stands, backing out did not help: every plan from here
                    # starts with this turn. The way to the dock turns anyway, slowly, and the
                    # dock puts right the pose that most likely drove it in here
                    self.skipped.append((round(s.t, 1), "pinned: to the dock"))
                    self._forced = 0
                    self._block_entry()
                    self._go_home(s)
                    return 0.0, 0.0
                elif not _same_spot(s, self._forced_turn_at):
                    # the same, with the dock out of reach for now: every plan from here
                    # starts with this turn, and the robot got in here; turn anyway, slowly
                    self.skipped.append((round(s.t, 1), "pinned: turns anyway"))
                    self._forced_turn_at.append((s.x, s.y))
                    self._turn_sign = math.copysign(1.0, err)
                    self._turn_rate = FORCED_TURN_RATE
                else:
                    self._cannot(s, "no room to turn the wagon round")
                    return 0.0, 0.0
        if self._turn_sign * err < 0:  # going the long way round
            err += self._turn_sign * 2.0 * math.pi
        return 0.0, math.copysign(self._turn_speed(err), err)

    def _turn_speed(self, err: float) -> float:
        """The turn rate (rad/s) with `err` rad still to turn: as fast as allowed, braking at
        TURN_BRAKE to stop on the heading."""
        return max(0.25, min(self._turn_rate, math.sqrt(2.0 * TURN_BRAKE * abs(err))))

    def _uturn(self, s: Sense) -> tuple[float, float]:
        """Go round on to the next lane (`_u_turn`): turning as a turn in place does, the
        centre moving ahead at the turn rate times `u_turn_radius`, then come to rest."""
        err = heading_error(s.theta, self.step[1])
        if self._turn_sign * err < -0.5 * math.pi:  # still more than half-way to go
            err += self._turn_sign * 2.0 * math.pi
        if abs(err) < TURN_TOLERANCE or self._turn_sign * err < 0:
            self.phase = "settle"
            self._until = s.t + SETTLE_TIME
            return 0.0, 0.0
        rate = self._turn_speed(err)
        self._steering = self._turn_sign * rate
        return rate * u_turn_radius(self.step[3])(math.pi - abs(err)), self._steering

    @property
    def planned_path(self) -> np.ndarray | None:
        """Waypoints of what the robot follows now (for the map picture)."""
        if self.follower is not None:
            return self.follower.waypoints
        return None


def u_turn_radius(spacing: float) -> Callable[[float], float]:
    """The radius (m) a lane change's centre moves round where it has turned that far
    (rad, 0 to pi): R sin^n, n = `U_TURN_SHAPE`, which moves it `spacing` m across but only
    R / (n + 1) on (a half-circle would take it on by half the spacing, and its chassis into
    the wall the lane ends by): it moves mostly while it faces across."""
    scale = spacing / _SIN_POWER_INTEGRAL
    return lambda turned: scale * math.sin(turned) ** U_TURN_SHAPE


def _same_spot(s: Sense, spots: Sequence[tuple[float, float]]) -> bool:
    """Whether the robot stands within `PINNED_SPOT` m of one of `spots`."""
    return any(math.hypot(s.x - x, s.y - y) < PINNED_SPOT for x, y in spots)


def _heading(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(float(b[1] - a[1]), float(b[0] - a[0]))


__all__ = ["ROUNDS", "AreaCoverageController"]
