"""AreaCoverage: bad input fails at once without moving; the run re-homes, resumes and ends
with a status that tells the truth; a boxed-in robot gives up within its replanning bound."""

import math

import gymnasium as gym
import numpy as np
import pytest

from cye.envs.area_coverage import BACKOFF_SPEED, CHASSIS_FRONT, ROUNDS, TURN_TOLERANCE
from cye.envs.rollout import run_primitive
from cye.types import AreaCoverage, PrimitiveStatus, Vacuum

WALLS, EDGES, LAST = ROUNDS.index("walls"), ROUNDS.index("edges"), len(ROUNDS) - 1


def _pose(env):
    p = env.true_pose
    return np.array([p.x, p.y, p.theta])


@pytest.mark.parametrize(
    "rect, reason, words",
    [
        ((2.0, 2.0, 2.0, 3.0), "empty_area", "has no area"),  # zero width
        ((1.0, 1.0, 1.0, 1.0), "empty_area", "has no area"),  # a point
        ((2.2, 4.2, 3.8, 4.8), "no_free_floor", "inside furniture"),  # the sofa
        ((5.65, 2.3, 5.95, 3.3), "no_free_floor", "inside furniture"),  # the bookshelf
        ((2.45, 2.2, 2.65, 2.4), "unreachable", "cannot be reached"),  # between a chair's legs
    ],
)
def test_bad_rectangles_fail_at_once_with_a_reason_and_no_motion(living_room, rect, reason, words):
    living_room.reset(seed=0)
    before = _pose(living_room)
    obs, _, _, _, info = living_room.step(AreaCoverage(*rect))
    assert obs["status"] == PrimitiveStatus.FAILED
    assert info["primitive"]["reason"] == reason
    assert words in info["primitive"]["error"]
    for _ in range(3):  # nothing drives: the failed primitive leaves the wheels still
        obs, *_ = living_room.step((0, 0))
    assert np.allclose(_pose(living_room), before, atol=2e-3)


def test_a_rectangle_outside_the_room_is_refused_before_anything_is_simulated(living_room):
    living_room.reset(seed=0)
    before = living_room.data.qpos.copy()
    with pytest.raises(ValueError, match=r"AreaCoverage\.x1=7 is outside \[0, 6\]"):
        living_room.step(AreaCoverage(5.0, 1.0, 7.0, 2.0))
    assert np.array_equal(living_room.data.qpos, before)


def test_a_covered_rectangle_succeeds_and_says_how_much_it_believes_covered(empty_room):
    empty_room.reset(seed=1, options={"start": (1.5, 1.5, 0.0)})
    empty_room.step(Vacuum(on=True))
    run = run_primitive(empty_room, AreaCoverage(2.0, 1.5, 4.0, 3.5))
    prim = run.info["primitive"]
    assert prim["status"] == "succeeded" and prim["outcome"] == "covered"
    assert prim["covered"] >= 0.9  # its own belief, from odometry and the wagon model
    assert empty_room.coverage.fraction_of(2.0, 1.5, 4.0, 3.5) >= 0.9  # the truth agrees


@pytest.mark.parametrize("u_turns", [True, False])
def test_with_u_turns_the_robot_goes_on_to_the_next_lane_beside_it_in_one_turn(
    u_turns, monkeypatch
):
    # two turns in place and a hop between them took about 5 s a lane; one turn through 180
    # degrees while moving across does the same in one turn's time (off by default)
    from cye.envs.area_coverage import AreaCoverageController
    from cye.envs.drive import heading_error

    starts = []  # where each lane after such a turn begins, and that lane
    tick = AreaCoverageController.tick

    def watched(self, s, dt):
        came_round = self.phase == "settle" and self.step is not None and self.step[0] == "uturn"
        out = tick(self, s, dt)
        if came_round and self.phase == "sweep":
            starts.append((s.x, s.y, s.theta, np.array(self.lanes[0])))
        return out

    monkeypatch.setattr(AreaCoverageController, "tick", watched)
    env = gym.make("cye/Interactive-v0", room="empty_room", u_turns=u_turns).unwrapped
    env.reset(seed=1, options={"start": (1.5, 1.5, 0.0)})
    env.step(Vacuum(on=True))
    run = run_primitive(env, AreaCoverage(2.0, 1.5, 4.0, 3.5))
    assert run.info["primitive"]["outcome"] == "covered"
    assert env.coverage.fraction_of(2.0, 1.5, 4.0, 3.5) >= 0.9
    env.close()
    if not u_turns:
        assert starts == []
        return
    assert len(starts) >= 8  # 2 m across, lanes 0.165 m apart: nearly every change
    for x, y, theta, (a, b) in starts:  # on the lane's line, facing along it
        u = (b - a) / np.hypot(*(b - a))
        assert abs(-(x - a[0]) * u[1] + (y - a[1]) * u[0]) < 0.03
        assert abs(heading_error(theta, math.atan2(u[1], u[0]))) < TURN_TOLERANCE + 0.02
        assert (np.array([x, y]) - a) @ u < 0.03  # not past its beginning


def test_a_one_turn_lane_change_is_planned_only_where_the_next_lane_runs_back_beside_it(
    empty_room,
):
    ctrl, sense = _controller(empty_room)  # at (2, 2) facing east
    ctrl.belief.phi = 0.0
    back = np.array([[2.0, 2.165], [0.5, 2.165]])
    assert ctrl._u_turn(sense, back) == [("uturn", math.pi, 1.0, pytest.approx(0.165))]
    right = np.array([[2.0, 1.835], [0.5, 1.835]])
    assert ctrl._u_turn(sense, right) == [("uturn", math.pi, -1.0, pytest.approx(0.165))]
    # one that begins a little behind: the robot sweeps on to its beginning
    assert ctrl._u_turn(sense, np.array([[1.8, 2.165], [0.5, 2.165]]))[0][0] == "uturn"
    # not for one that begins further on (the wagon would swing round nearer the wall the
    # lane ends by), one the same way, one further across, nor where the wagon lacks room
    assert ctrl._u_turn(sense, np.array([[2.2, 2.165], [0.5, 2.165]])) is None
    assert ctrl._u_turn(sense, np.array([[2.0, 2.165], [3.5, 2.165]])) is None
    assert ctrl._u_turn(sense, np.array([[2.0, 2.6], [0.5, 2.6]])) is None
    by_wall = replace_pose(sense, 5.8, 2.0, 0.0)
    assert ctrl._u_turn(by_wall, np.array([[5.8, 2.165], [1.0, 2.165]])) is None


def test_a_boxed_in_robot_ends_partial_within_its_replanning_bound(empty_room):
    # four boxes round the robot: it can feel its way but not out
    boxes = [
        {"x": 3.0, "y": 3.0, "half_x": 0.6, "half_y": 0.1},
        {"x": 3.0, "y": 1.8, "half_x": 0.6, "half_y": 0.1},
        {"x": 2.3, "y": 2.4, "half_x": 0.1, "half_y": 0.7},
        {"x": 3.7, "y": 2.4, "half_x": 0.1, "half_y": 0.7},
    ]
    empty_room.reset(seed=0, options={"start": (3.0, 2.4, 0.0), "obstacles": boxes})
    empty_room.step(Vacuum(on=True))
    run = run_primitive(empty_room, AreaCoverage(0.0, 0.0, 6.0, 5.0), max_steps=5000)
    prim = run.info["primitive"]
    assert prim["status"] == "failed" and prim["outcome"] == "partial"
    assert prim["covered"] < 0.5
    ctrl = empty_room._controller
    assert ctrl.replans <= ctrl.max_total_replans
    assert run.elapsed_time < 900.0  # it gave up; it did not try forever


def test_an_uncertain_pose_sends_the_robot_to_its_dock_and_it_resumes(empty_room):
    # a tight bound on the pose uncertainty: the robot must re-home during the run
    env = gym.make("cye/Interactive-v0", room="empty_room", rehome_sigma=0.02).unwrapped
    env.reset(seed=0, options={"start": (2.0, 2.0, 0.0)})
    env.step(Vacuum(on=True))
    run = run_primitive(env, AreaCoverage(2.0, 1.0, 5.0, 4.0), max_steps=6000)
    assert {"kind": "odometry", "status": "rezeroed at the dock"} in run.events
    assert run.info["rehomes"] >= 1
    # after the dock it went back and finished the rectangle
    assert run.info["primitive"]["status"] == "succeeded", run.info["primitive"]
    assert env.coverage.fraction_of(2.0, 1.0, 5.0, 4.0) >= 0.85
    dock = env.world.room.dock
    end = run.info["true_pose"]
    assert math.hypot(end[0] - dock[0], end[1] - dock[1]) > 0.5  # it did not stay docked


def test_an_unreachable_part_of_the_rectangle_is_not_held_against_it(living_room):
    # a rectangle reaching under a chair: the part between its legs cannot be cleaned
    living_room.reset(seed=0)
    living_room.step(Vacuum(on=True))
    obs, _, _, _, info = living_room.step(AreaCoverage(1.9, 1.8, 2.7, 2.8))
    assert 0.0 < info["primitive"]["reachable"] < 1.0


def test_a_stopped_coverage_resumed_over_the_same_rectangle_keeps_what_it_swept(empty_room):
    from cye.types import Continue, Stop

    empty_room.reset(seed=1, options={"start": (1.5, 1.5, 0.0)})
    empty_room.step(Vacuum(on=True))
    rect = AreaCoverage(2.0, 1.5, 4.0, 3.5)
    empty_room.step(rect)
    for _ in range(150):  # 30 s of lanes
        empty_room.step(Continue())
    first = empty_room._controller
    swept = int(first.belief.swept.sum())
    assert swept > 0 and first.status is PrimitiveStatus.RUNNING
    run_primitive(empty_room, Stop())
    run = run_primitive(empty_room, rect)  # the executor resumes the step it halted
    assert empty_room._controller.belief is first.belief  # it knew what it had swept
    prim = run.info["primitive"]
    assert prim["status"] == "succeeded" and prim["covered"] >= 0.9
    # a different rectangle (or the same one after the run ended) starts from nothing
    empty_room.step(AreaCoverage(2.0, 1.5, 4.0, 3.0))
    assert empty_room._controller.belief is not first.belief


# --------------------------------------------------------------- the controller's own bounds
def _controller(env, rect=(0.0, 0.0, 6.0, 5.0), at=(2.0, 2.0)):
    from cye.envs.area_coverage import AreaCoverageController
    from cye.envs.world import NOZZLE_OFFSET

    env.reset(seed=0, options={"start": (*at, 0.0)})
    sense = env._sense(False)
    ctrl = AreaCoverageController(
        AreaCoverage(*rect),
        sense,
        env.nav,
        env.limits,
        env.lane_width,
        NOZZLE_OFFSET,
        dock=env.world.room.dock,
    )
    return ctrl, sense


def replace_pose(sense, x, y, theta):
    from dataclasses import replace

    return replace(sense, x=x, y=y, theta=theta)


def _entries(plan):
    from cye.envs.coverage_cells import entry_exit

    return [entry_exit(variant)[0] for _, variant in plan]


def test_a_pass_that_swept_nothing_new_is_not_planned_again_in_its_round(empty_room):
    # a pass whose band the trailing nozzle cannot get to would otherwise be the nearest pass
    # again after every replan, and the robot would drive it for ever
    ctrl, sense = _controller(empty_room)
    ctrl.round = EDGES  # the edge runs: several passes in one round
    ctrl._replan(sense)
    assert ctrl.plan
    start, end = (np.asarray(p) for p in ctrl._ends)
    ctrl._pass_done(sense)  # driven to its end: nothing was swept in the meantime
    assert ctrl.round == EDGES
    assert ctrl.skipped[-1][1] == "a pass swept nothing new"
    ctrl._replan(sense)
    entries = [ctrl._ends[0]] + _entries(ctrl.plan)
    assert min(np.hypot(*(np.array(entries) - start).T)) > 0.3
    assert min(np.hypot(*(np.array(entries) - end).T)) > 0.3


def test_a_pass_after_the_lanes_that_would_sweep_next_to_nothing_waits_for_the_rounds_again(
    empty_room,
):
    # the way to a pass and its turns cost about as much as a pass that sweeps much more: the
    # rounds after the lanes leave out what sweeps less than MIN_PASS_GAIN, then do it all
    from cye.envs.area_coverage import MIN_PASS_GAIN
    from cye.envs.coverage_cells import EdgePass, order_passes

    ctrl, sense = _controller(empty_room)
    small = EdgePass(np.array([[1.0, 2.0], [4.0, 2.0]]))
    large = EdgePass(np.array([[1.0, 3.5], [4.0, 3.5]]))
    grid, swept = ctrl.nav.grid, ctrl.belief.swept
    swept[:] = True
    row = grid.world_to_cell(0.0, 2.0)[0]
    x0, x1 = grid.world_to_cell(2.0, 0.0)[1], grid.world_to_cell(2.4, 0.0)[1]
    swept[row - 1 : row + 2, x0:x1] = False  # a patch of 0.4 m by 0.15 m on the small one
    swept[grid.world_to_cell(0.0, 3.4)[0] : grid.world_to_cell(0.0, 3.6)[0], :] = False
    ctrl.round = EDGES
    ctrl.plan = order_passes([small, large], (sense.x, sense.y))
    assert ctrl.plan[0][0] is small  # the nearer one, and its band has a patch to sweep
    assert 0.0 < ctrl._gain(small.path) < MIN_PASS_GAIN and ctrl._still_needed(small.path)
    ctrl._advance(sense)
    assert ctrl.current is large and ctrl.round == EDGES
    # once every round is done, the rounds after the lanes again, every pass this time
    ctrl._passes = lambda kind: [small]
    ctrl.round, ctrl.plan = LAST, []
    ctrl._advance(sense)
    assert ctrl.current is small and ctrl.round == WALLS
    assert ctrl.status is PrimitiveStatus.RUNNING
    ctrl.plan = []
    ctrl.round = LAST
    ctrl._advance(sense)  # and after those, the run ends
    assert ctrl.status is not PrimitiveStatus.RUNNING


def test_fruitless_replans_leave_a_round_for_the_next_and_end_the_run_only_in_the_last(
    empty_room,
):
    ctrl, sense = _controller(empty_room)
    assert ctrl.round == 0
    for _ in range(ctrl.max_replans + 1):  # the swept floor does not grow meanwhile
        assert ctrl._count("test", sense.t)
    assert ctrl.status is PrimitiveStatus.RUNNING
    assert ctrl.skipped[-1][1] == "lanes round left (test)"
    ctrl._replan(sense)
    assert ctrl.round == EDGES  # the edge runs, not the lanes again (no walls known)
    ctrl.round = LAST  # the last round, its restarts used up: the same bound ends the run
    ctrl.restarts = ctrl.max_restarts
    for _ in range(ctrl.max_replans):
        assert ctrl._count("test", sense.t)
    assert not ctrl._count("test", sense.t)
    assert ctrl.status is PrimitiveStatus.FAILED and ctrl.outcome == "partial"


def test_a_dock_it_could_not_reach_is_tried_again_a_while_later(empty_room, monkeypatch):
    from dataclasses import replace

    from cye.envs.area_coverage import HOME_HOLD
    from cye.envs.navigation import PlanningError

    ctrl, sense = _controller(empty_room)
    unsure = replace(sense, position_sigma=1.0)
    assert ctrl._should_rehome(unsure)

    def no_path(*_):
        raise PlanningError("no path (test)")

    monkeypatch.setattr(ctrl.nav, "plan", no_path)
    ctrl._go_home(unsure)
    assert not ctrl._homing  # it carries on with the coverage
    assert not ctrl._should_rehome(replace(unsure, t=unsure.t + 1.0))
    assert ctrl._should_rehome(replace(unsure, t=unsure.t + HOME_HOLD + 1.0))


def test_with_the_wagon_against_a_wall_behind_the_robot_backs_out_ahead(empty_room):
    # facing away from the south wall, 0.45 m off it: the wagon trailing behind touches it
    ctrl, sense = _controller(empty_room, at=(3.0, 0.45))
    near_wall = replace_pose(sense, 3.0, 0.45, math.pi / 2)
    assert not ctrl._room_behind(near_wall, 0.4)
    ctrl._run(near_wall, [("back_out",), ("replan",)])
    assert ctrl.step[0] == "line"  # driving ahead, not pushing the wagon into the wall
    assert ctrl.follower.heading == pytest.approx(math.pi / 2, abs=1e-6)
    # in the open it backs out along its track
    open_floor = replace_pose(sense, 3.0, 2.5, math.pi / 2)
    assert ctrl._room_behind(open_floor, 0.4)
    ctrl._run(open_floor, [("back_out",), ("replan",)])
    assert ctrl.phase == "reverse"


def test_a_robot_pinned_between_a_wall_and_a_bump_mark_gets_out_by_a_multi_point_turn(
    empty_room,
):
    # empty room, 3 obstacles, seed 1: backed against the east wall, the wagon jackknifed, a
    # box's mark ahead; no spot along its heading lets the wagon swing round, so it used to give
    # the pass up (and, pass after pass, the run at 23 % of the floor)
    from cye.envs.area_coverage import PIVOT_MARGIN
    from cye.envs.drive import heading_error

    ctrl, sense = _controller(empty_room, at=(5.79, 1.37))
    empty_room.nav.add_bump(5.405, 1.381)
    pinned = replace_pose(sense, 5.79, 1.3707, 3.0814)
    ctrl.belief.phi = 0.78
    heading = -1.81
    err = heading_error(pinned.theta, heading)
    for turn in (err, err - math.copysign(2 * math.pi, err)):
        assert not ctrl.belief.swing_clear(pinned.x, pinned.y, pinned.theta, turn, ctrl._occupied)
    assert ctrl._reposition(pinned, heading) is None

    ctrl._run(pinned, [("turn", heading)])
    ctrl.phase = "turn"
    assert ctrl._turn(pinned) == (0.0, 0.0)
    assert not ctrl.skipped  # nothing given up
    plan = [ctrl.step, *ctrl.steps]
    assert plan[0][0] == "turn" and len(plan[0]) == 4  # a partial turn, its way round fixed
    assert plan[-1][:2] == ("turn", heading) and plan[-1][3] in (-1.0, 1.0)
    # replayed on the trailer model, every turn of the plan keeps the wagon off the map
    x, y, theta, phi = pinned.x, pinned.y, pinned.theta, ctrl.belief.phi
    for step in plan:
        if step[0] == "turn":
            turn = heading_error(theta, step[1])
            if math.copysign(1.0, turn) != step[3]:
                turn -= math.copysign(2 * math.pi, turn)
            assert ctrl.belief.swing_clear(
                x, y, theta, turn, ctrl._occupied, margin=PIVOT_MARGIN, phi=phi
            )
            phi = ctrl.belief.phi_after_turn(theta, turn, phi)
            theta = step[1]
        elif step[0] == "reverse":
            x -= step[1] * BACKOFF_SPEED * math.cos(theta)
            y -= step[1] * BACKOFF_SPEED * math.sin(theta)
        else:
            (x, y), phi = step[2], theta
    assert theta == pytest.approx(heading)


def test_a_pinned_robot_turns_where_the_wagon_has_room_at_the_pivots_margin_until_it_bumps(
    living_room,
):
    # living room, 3 obstacles, seed 16, 14 s in: 0.4 m off the south wall, a box's mark ahead;
    # the turn has no room with the swing margin of a turn in the open, but has with the
    # multi-point turn's (a pivot, then on to the heading); where such a lone pivot bumped,
    # the map misses what the wagon meets: no lone pivot there again
    from dataclasses import replace

    ctrl, sense = _controller(living_room, at=(4.5568, 0.4048))
    living_room.nav.add_bump(4.882, 0.405)
    pinned = replace_pose(sense, 4.5568, 0.4048, -0.0006)
    ctrl.belief.phi = 0.0004
    heading = 2.6535
    assert ctrl._way_round(pinned.x, pinned.y, pinned.theta, heading) is None
    plan = ctrl._multi_point_turn(pinned, heading)
    assert [step[0] for step in plan] == ["turn", "turn"] and plan[-1][1] == heading
    assert plan[0][2] == plan[1][2] == "lone"

    ctrl._run(pinned, plan)
    ctrl.phase = "turn"  # at rest, turning
    assert ctrl.step == plan[0]
    ctrl._bumped(replace(pinned, bumped=True))
    assert ctrl.skipped[-1][1] == "bumps while turning"
    again = ctrl._multi_point_turn(pinned, heading)
    assert again is None or "lone" not in [step[2] for step in again if len(step) > 2]


def test_a_robot_pinned_with_no_way_out_forgets_the_marks_round_it_once_per_spot(empty_room):
    # ... and at that spot again only once a mark was laid there since
    from dataclasses import replace

    from cye.envs.area_coverage import PINNED_SPOT

    ctrl, sense = _controller(empty_room, at=(5.7, 4.6))
    empty_room.nav.add_bump(5.4, 4.45)  # a wagon's knock read as something ahead
    assert ctrl._forget_pinning_marks(sense)
    assert empty_room.nav.bumps == []
    assert ctrl.skipped[-1][1] == "pinned by its own bump marks"
    later = replace_pose(sense, 5.7 - 0.5 * PINNED_SPOT, 4.6, 0)
    assert not ctrl._forget_pinning_marks(later)  # nothing new: it forgot them here before
    empty_room.nav.now = sense.t + 5.0
    empty_room.nav.add_bump(5.4, 4.45)  # felt again since: evidence again, forgotten again
    assert ctrl._forget_pinning_marks(replace(later, t=sense.t + 5.0))
    assert empty_room.nav.bumps == []
    empty_room.nav.add_bump(6.0, 4.6)  # laid then, but more than WALLED_IN m off: kept
    assert not ctrl._forget_pinning_marks(replace(later, t=sense.t + 6.0))


def test_a_robot_its_own_bump_marks_wall_in_forgets_them_instead_of_every_pass(empty_room):
    ctrl, sense = _controller(empty_room, at=(3.0, 2.5))
    for a in np.linspace(0.0, 2 * math.pi, 12, endpoint=False):
        empty_room.nav.add_bump(3.0 + 0.5 * math.cos(a), 2.5 + 0.5 * math.sin(a))
    replans = ctrl.replans
    ctrl._run(sense, [("goto", (1.0, 1.0), None)])  # no way out on its map
    assert empty_room.nav.bumps == []
    assert ctrl.skipped[-1][1] == "walled in by its own bump marks"
    assert ctrl.replans == replans + 1  # counted once, not once per pass
    assert ctrl.status is PrimitiveStatus.RUNNING


def test_a_run_it_could_not_get_into_is_not_planned_again_from_the_same_side(empty_room):
    ctrl, sense = _controller(empty_room)
    ctrl.round = EDGES  # the edge runs: each is joined on a lead-in, away from its own entry
    ctrl._replan(sense)
    entry = np.asarray(ctrl._ends[0])
    assert np.hypot(*(ctrl.edge_path[0] - entry)) > 0.3  # the lead-in starts elsewhere
    ctrl._cannot(sense, "no room to turn the wagon round")
    assert ctrl.round == EDGES
    entries = [ctrl._ends[0]] + _entries(ctrl.plan)
    assert min(np.hypot(*(np.array(entries) - entry).T)) > 0.3


def test_fruitless_replans_send_the_robot_home_only_when_the_dock_would_also_fix_its_pose(
    empty_room,
):
    from dataclasses import replace

    ctrl, sense = _controller(empty_room)
    ctrl._stalled = ctrl.max_replans // 2  # halfway through a run of fruitless replans
    assert not ctrl._stuck(replace(sense, position_sigma=0.01))  # sure of its pose: stays
    assert not ctrl._homing
    assert ctrl._stuck(replace(sense, position_sigma=0.8 * ctrl.rehome_sigma))
    assert ctrl._homing


def test_a_corner_clipped_driving_straight_goes_on_the_map_though_the_impact_spins_the_robot(
    empty_room,
):
    from dataclasses import replace

    ctrl, sense = _controller(empty_room, at=(3.0, 2.5))
    ctrl.phase, ctrl.step = "sweep", ("sweep",)
    ctrl._steering = 0.0  # following a straight lane
    spun = replace(sense, omega=1.2, bumped=True)  # the clipped corner yaws it, fast
    ctrl._bumped(spun)
    assert len(empty_room.nav.bumps) == 1  # something stands ahead: it is marked
    assert ctrl.skipped == [] or ctrl.skipped[-1][1] != "bumps while turning"
    # steering round a tight arc, the same bump is taken for the wagon's swing: no mark
    ctrl, sense = _controller(empty_room, at=(3.0, 2.5))
    ctrl.phase, ctrl.step = "sweep", ("sweep",)
    ctrl._steering = 1.0
    ctrl._bumped(replace(sense, omega=1.2, bumped=True))
    assert empty_room.nav.bumps == []
    assert ctrl.skipped[-1][1] == "bumps while turning"


def test_a_lane_run_into_something_new_backs_off_clear_of_it_and_its_cell_carries_on_this_side(
    empty_room,
):
    from dataclasses import replace

    from cye.envs.area_coverage import LANE_BACKOFF

    ctrl, sense = _controller(empty_room, at=(3.0, 2.5))
    assert len(ctrl.lanes) > 1  # sweeping the lanes round's first cell
    ctrl.phase, ctrl.step = "sweep", ("sweep",)
    ctrl._steering = 0.0
    next_lane = ctrl.lanes[1]
    ctrl._bumped(replace(sense, bumped=True))
    (mark,) = empty_room.nav.bumps
    assert ctrl.step[0] == "reverse" and ctrl.steps[0][0] == "carry_on"
    # it backs off until the chassis' corners clear the spot it touched, however slowly the
    # drive gets under way backwards with the wagon behind
    slow = replace(sense, t=sense.t + 2.0, x=3.0 - 0.5 * LANE_BACKOFF, v=-0.05)
    assert ctrl.tick(slow, 0.1) == (-BACKOFF_SPEED, 0.0)
    backed = replace(sense, t=sense.t + 2.1, x=3.0 - LANE_BACKOFF - 0.01, v=-0.05)
    assert ctrl.tick(backed, 0.1) == (0.0, 0.0) and ctrl.step[0] == "carry_on"
    ctrl.tick(backed, 0.1)
    # the cell's next lane on this side of the mark comes next, running away from it
    heading = math.atan2(*(next_lane[1] - next_lane[0])[::-1])
    lane = ctrl.lanes[0]
    assert abs(math.atan2(*(lane[1] - lane[0])[::-1]) - heading) < 1e-6
    assert np.sign(mark[0] - lane[0][0]) == np.sign(mark[0] - backed.x)  # not beyond it
    assert math.hypot(*(lane[0] - (backed.x, backed.y))) < 2.0


def test_a_lane_end_turn_that_clips_the_wall_ahead_fixes_the_pose_against_it_then_turns(
    empty_room,
):
    from dataclasses import replace

    from cye.envs.area_coverage import AreaCoverageController
    from cye.envs.world import NOZZLE_OFFSET

    # at a lane's end, believed 0.32 m off the east wall (6 m), the next lane back beside it
    empty_room.reset(seed=0, options={"start": (5.68, 2.5, 0.0)})
    sense = empty_room._sense(False)
    ctrl = AreaCoverageController(
        AreaCoverage(0.0, 0.0, 6.0, 5.0),
        sense,
        empty_room.nav,
        empty_room.limits,
        empty_room.lane_width,
        NOZZLE_OFFSET,
        walls=(0.0, 0.0, 6.0, 5.0),
    )
    ended, nxt = np.array([[0.32, 2.5], [5.68, 2.5]]), np.array([[5.68, 2.665], [0.32, 2.665]])
    ctrl.lanes = [ended, nxt]
    ctrl._lane_done(sense)
    assert ctrl.step[0] == "turn"  # on to the next lane: first a turn in place
    ctrl.phase = "turn"
    ctrl._bumped(replace(sense, bumped=True))  # a chassis corner meets the wall: the pose is off
    assert ctrl.step[0] == "reverse"
    assert [step[0] for step in ctrl.steps] == ["turn", "touch", "entry", "sweep"]
    assert ctrl.steps[0][1] == 0.0 and ctrl.steps[1][2:4] == (0, 6.0 - CHASSIS_FRONT)
    assert np.array_equal(ctrl.steps[2][1], nxt[0])  # then the next lane, as it was to be
    assert empty_room.nav.bumps == [] and ctrl.lanes[0] is nxt  # no mark, the pass goes on
    # once per lane end: another bump turning there drops the way in, as any bump turning
    ctrl.phase, ctrl.step = "turn", ("turn", 0.5 * math.pi)
    ctrl._bumped(replace(sense, bumped=True))
    assert ctrl.skipped[-1][1] == "bumps while turning"


def test_a_second_bump_turning_where_the_first_came_backs_the_robot_out_of_the_spot(empty_room):
    from dataclasses import replace

    ctrl, sense = _controller(empty_room, at=(3.0, 2.5))
    bumped = replace(sense, bumped=True)
    ctrl.phase, ctrl.step = "turn", ("turn", 0.0)
    ctrl._bumped(bumped)
    assert ctrl.steps == [("replan",)]  # the first: back off a little, plan again
    ctrl.phase, ctrl.step = "turn", ("turn", 0.0)
    ctrl._bumped(replace(bumped, x=3.1))  # again, a few centimetres on
    assert ctrl.steps == [("back_out",), ("replan",)]  # out of the spot before it turns again
    ctrl.phase, ctrl.step = "turn", ("turn", 0.0)
    ctrl._bumped(replace(bumped, x=4.0, y=3.5))  # a fresh spot: a little back-off again
    assert ctrl.steps == [("replan",)]


def test_backing_into_something_ends_the_reverse_there_and_the_robot_goes_on(empty_room):
    from dataclasses import replace

    from cye.envs.area_coverage import REVERSE_SLEW

    ctrl, sense = _controller(empty_room, at=(3.0, 2.5))
    t0 = sense.t
    ctrl._run(sense, [("reverse", 3.0), ("replan",)])
    # a bump while the drive still slews round from ahead is the impact ahead, not behind
    echo = replace(sense, t=t0 + 0.1, bumped=True)
    assert ctrl.tick(echo, 0.1) == (-BACKOFF_SPEED, 0.0) and ctrl.phase == "reverse"
    # once under way backwards, a bump is the wagon behind meeting something: stop there
    assert ctrl.tick(replace(sense, t=t0 + 0.2, v=-0.1), 0.1) == (-BACKOFF_SPEED, 0.0)
    assert ctrl.tick(replace(sense, t=t0 + 0.3, v=-0.1, bumped=True), 0.1) == (0.0, 0.0)
    assert ctrl.step == ("replan",)
    # stuck against something behind from the start: after the slew a bump counts too
    ctrl, sense = _controller(empty_room, at=(3.0, 2.5))
    ctrl._run(sense, [("reverse", 3.0), ("replan",)])
    stuck = replace(sense, t=sense.t + REVERSE_SLEW, bumped=True)
    assert ctrl.tick(stuck, 0.1) == (0.0, 0.0) and ctrl.step == ("replan",)


def test_a_stalled_last_round_begins_the_rounds_again_from_the_dock_while_floor_is_left(
    empty_room,
):
    ctrl, sense = _controller(empty_room)
    ctrl.round = LAST  # the last round, stalling: much of the room is still to sweep
    for _ in range(ctrl.max_replans + 1):
        assert ctrl._count("test", sense.t)
    assert ctrl.status is PrimitiveStatus.RUNNING and ctrl.restarts == 1
    assert ctrl.skipped[-1][1] == "rounds begun again (test)"
    ctrl._replan(sense)
    assert ctrl._homing  # out of the spot it is stuck in, by the dock
    ctrl.rezeroed(sense)
    assert ctrl.round == 0 and ctrl.lanes  # the lanes again, for what is left
    # nothing (next to nothing) left to sweep: the stalled last round ends the run
    ctrl, sense = _controller(empty_room)
    ctrl.round = LAST
    ctrl.belief.swept[:] = True
    for _ in range(ctrl.max_replans):
        assert ctrl._count("test", sense.t)
    assert not ctrl._count("test", sense.t)
    assert ctrl.restarts == 0 and ctrl.status is PrimitiveStatus.FAILED


def test_a_missed_dock_is_looked_for_round_where_it_should_be_then_left_for_a_while(
    empty_room, monkeypatch
):
    from cye.envs.area_coverage import DOCK_SEARCH, HOME_HOLD

    ctrl, sense = _controller(empty_room)
    goals = []
    plan = ctrl.nav.plan
    monkeypatch.setattr(ctrl.nav, "plan", lambda a, b: goals.append(b) or plan(a, b))
    ctrl._go_home(sense)
    dx, dy, _ = ctrl.dock
    assert goals == [(dx, dy)]
    for _ in DOCK_SEARCH:
        ctrl.dock_missed(sense)
        assert ctrl._homing
    goals = goals[1:]
    spots = {(round(x - dx, 3), round(y - dy, 3)) for x, y in goals}
    assert len(spots) == len(DOCK_SEARCH)  # each try somewhere else round the dock
    assert max(math.hypot(*o) for o in spots) == pytest.approx(0.4)
    ctrl.dock_missed(sense)  # not there either: carry on without it
    assert not ctrl._homing and ctrl.skipped[-1][1] == "missed the dock"
    assert ctrl._home_hold == pytest.approx(sense.t + HOME_HOLD)
    assert ctrl.checkpoint == (sense.x, sense.y)  # it resumes where it left the coverage
