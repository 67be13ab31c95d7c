"""Wall fixes, the Cye's checkpoints: pushing into a wall squares the robot up against it, which
fixes its heading and the coordinate across the wall; a bump sooner than the wall fixes nothing
and marks nothing; a trip to the dock with an uncertain position touches the two walls by the
dock first, and a position grown uncertain is fixed against two walls nearer than the dock; a
run beside each wall, close enough for the nozzle to clean the band along it, begins with a fix
against that wall. On by default."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from cye.envs.area_coverage import CORNER_SIGMA
from cye.envs.pose_uncertainty import PoseUncertainty
from cye.types import AreaCoverage, Continue


def _uncertain():
    u = PoseUncertainty(0.394, radius_error=0.002, base_error=0.004)
    for _ in range(500):
        u.update(0.01, 0.0101, 0.3)  # a long gentle curve
    return u


def test_a_fix_sets_the_measured_coordinate_and_heading_and_keeps_the_other():
    u = _uncertain()
    before = u.covariance
    u.fix(0, 0.01, math.radians(0.5))
    after = u.covariance
    assert after[0, 0] == pytest.approx(0.01**2)
    assert after[2, 2] == pytest.approx(math.radians(0.5) ** 2)
    assert after[1, 1] == pytest.approx(before[1, 1])  # y was not measured
    assert after[0, 1] == after[0, 2] == after[1, 2] == 0.0
    for bad in ((2, 0.01, 0.01), (0, 0.0, 0.01), (1, 0.01, -1.0)):
        with pytest.raises(ValueError, match="axis 0 or 1 and positive std devs"):
            u.fix(*bad)
        assert np.array_equal(u.covariance, after)  # a refused fix changes nothing


def _facing_the_east_wall(obstacles=()):
    env = gym.make("cye/Interactive-v0", room="empty_room", wall_fixes=True).unwrapped
    env.reset(seed=0, options={"start": (5.3, 2.5, 0.05), "obstacles": list(obstacles)})
    env.step(AreaCoverage(0.0, 0.0, 6.0, 5.0))
    env.odometry.theta = 0.0  # it believes it faces the wall squarely: 2.9 deg off
    ctrl = env._controller
    s = replace(env._sense(False), heading_sigma=1.0)
    return env, ctrl, s


def _covering_empty_room(start):
    """AreaCoverage of the whole empty room just begun, the robot at `start` (x, y, theta)."""
    env = gym.make("cye/Interactive-v0", room="empty_room").unwrapped
    env.reset(seed=0, options={"start": start})
    env.step(AreaCoverage(0.0, 0.0, 6.0, 5.0))
    return env, env._controller, env._sense(False)


def _until_fixed_or(env, seconds):
    for _ in range(int(seconds / env.decision_period)):
        env.step(Continue())
        if env.wall_fixes:
            break


def test_pushing_into_a_wall_squares_the_robot_up_and_fixes_its_heading_and_x():
    env, ctrl, s = _facing_the_east_wall()
    assert ctrl._wall_touch(replace(s, heading_sigma=0.0)) == []  # the heading is still good
    steps = ctrl._wall_touch(s)
    assert [k[0] for k in steps] == ["turn", "touch"]
    ctrl._run(s, steps)
    _until_fixed_or(env, 15.0)
    assert env.wall_fixes == 1 and ctrl.wall_fixes == 1
    true, odo = env.true_pose, env.odometry
    assert abs(true.theta) < math.radians(0.3)  # squared up against the wall
    assert abs(math.remainder(odo.theta - true.theta, 2 * math.pi)) < math.radians(0.5)
    assert odo.x == pytest.approx(true.x, abs=0.02)
    assert env.pose_uncertainty.heading_sigma == pytest.approx(math.radians(0.5), rel=1e-3)
    env.close()


def test_a_bump_sooner_than_the_wall_fixes_nothing_and_marks_nothing():
    box = {"x": 5.6, "y": 2.5, "half_x": 0.05, "half_y": 0.3}  # between it and the wall
    env, ctrl, s = _facing_the_east_wall([box])
    ctrl._run(s, ctrl._wall_touch(s))  # its map lacks the box: a touch is planned
    _until_fixed_or(env, 10.0)
    assert env.wall_fixes == 0 and env.nav.bumps == []
    assert env.bumps > 0  # it did bump
    env.close()


def test_something_on_the_map_before_the_wall_rules_a_fix_out():
    env, ctrl, s = _facing_the_east_wall()
    env.nav.add_bump(5.65, 2.5)
    assert ctrl._wall_touch(s) == []
    env.close()


def test_a_trip_home_with_an_uncertain_position_touches_the_two_walls_by_the_dock_first():
    env, ctrl, s = _facing_the_east_wall()
    dx, dy, _ = env.world.room.dock  # (0.9, 0.75) in a 6 x 5 m room: south wall, then west
    fixes = ctrl._home_fix()
    assert [k[0] for k in fixes] == ["goto", "fix", "goto", "fix"]
    assert fixes[0][1] == pytest.approx((dx, 0.55)) and fixes[0][2] == pytest.approx(-math.pi / 2)
    assert fixes[2][1] == pytest.approx((0.55, dy)) and fixes[2][2] == pytest.approx(math.pi)
    ctrl._go_home(replace(s, position_sigma=0.2))
    assert ("fix",) in ctrl.steps and ctrl.steps[-1] == ("docked",)
    ctrl._homing = False
    ctrl._go_home(replace(s, position_sigma=0.01))  # sure enough of itself: straight there
    assert ("fix",) not in ctrl.steps and ctrl.steps[-1] == ("docked",)
    env.close()


@pytest.mark.parametrize("name", ["wall_fixes", "self_calibrate", "range_sensors", "u_turns"])
@pytest.mark.parametrize("value", ["no", 1, None])
def test_a_switch_that_is_no_bool_is_refused(name, value):
    from cye.envs.cye_env import CyeEnvError

    with pytest.raises(CyeEnvError, match=f"{name} must be True or False, got {value!r}"):
        gym.make("cye/Vacuum-v1", room="empty_room", **{name: value})


def test_wall_fixes_are_on_by_default_and_can_be_switched_off(empty_room):
    empty_room.reset(seed=0)
    empty_room.step(AreaCoverage(0.0, 0.0, 6.0, 5.0))
    assert empty_room._controller.walls == (0.0, 0.0, 6.0, 5.0)
    env = gym.make("cye/Interactive-v0", room="empty_room", wall_fixes=False).unwrapped
    env.reset(seed=0)
    env.step(AreaCoverage(0.0, 0.0, 6.0, 5.0))
    ctrl = env._controller
    s = replace(env._sense(False), heading_sigma=1.0, position_sigma=1.0)
    assert ctrl.walls is None and ctrl._wall_touch(s, always=True) == []
    assert ctrl._home_fix() == [] and ctrl._passes("walls") == []
    env.close()


def _wall_round(start, room="empty_room"):
    from cye.envs.area_coverage import ROUNDS
    from cye.types import Vacuum

    env = gym.make("cye/Interactive-v0", room=room, wall_fixes=True).unwrapped
    env.reset(seed=0, options={"start": start})
    env.step(Vacuum(on=True))
    env.step(AreaCoverage(0.0, 0.0, 6.0, 5.0))
    ctrl = env._controller
    ctrl.round = ROUNDS.index("walls")  # the lanes done: the runs beside the walls, from here
    ctrl._replan(env._sense(False))
    return env, ctrl


def _drive_the_run(env, ctrl):
    """Drive the current wall run (at most 90 s): it is left, and its fix was made."""
    run = ctrl.current
    for _ in range(int(90.0 / env.decision_period)):
        env.step(Continue())
        if ctrl.current is not run:
            break
    assert ctrl.current is not run and env.wall_fixes >= 1
    assert not any(why == "no wall fix for a wall run" for _, why in ctrl.skipped)


def test_a_wall_run_begins_with_a_fix_against_its_wall_and_sweeps_the_band_along_it():
    env, ctrl = _wall_round((3.0, 0.8, -math.pi / 2))
    run = ctrl.current
    assert (run.face.axis, run.face.value) == (1, 0.0)  # the nearest: along the south wall
    assert ("fix", 0) in ctrl.steps  # its fix comes before it, and it needs one
    _drive_the_run(env, ctrl)
    # the grid row 10-15 cm off the wall, which lanes and edge runs never reach, is swept
    row = env.coverage.cleaned[2, int(1.5 / 0.05) : int(4.5 / 0.05)]
    assert row.mean() > 0.8
    env.close()


def test_a_wall_run_without_its_fix_is_left_for_the_next():
    env, ctrl = _wall_round((3.0, 0.8, -math.pi / 2))
    run = ctrl.current
    s = env._sense(False)
    ctrl._run(s, [("fixed", ctrl.wall_fixes)])  # the touch fixed nothing
    assert ctrl.current is not run
    assert ctrl.skipped[-1][1] == "no wall fix for a wall run"
    env.close()


def test_a_crawl_that_finds_no_wall_where_the_map_has_one_sends_the_robot_home():
    env, ctrl, s = _facing_the_east_wall()
    ctrl._run(s, ctrl._wall_touch(s))
    ctrl.phase, ctrl.step = "touch", ("touch", 0.0, 0, 5.875, 0.45)
    ctrl._touch_from, ctrl._touch_since = (s.x - 1.0, s.y), None  # a metre crawled, no bump
    ctrl._touch(replace(s, bumped=False))
    assert ctrl.skipped[-1][1] == "no wall where the map has it"
    assert ctrl.steps == [("rehome",)] and ctrl.phase == "reverse"
    env.close()


def test_driving_into_a_wall_the_map_has_puts_the_pose_right_against_two_walls_near_it():
    # the wall says the pose is off; two faces square to each other put both coordinates
    # right, nearer than the dock (a crawl that meets no wall where the map has one sends the
    # robot on to the dock: above)
    env, ctrl, s = _covering_empty_room((5.7, 4.0, 0.0))  # 0.3 m from the east wall, facing it
    lane = ("line", np.array([4.0, 4.0]), np.array([5.8, 4.0]), 0.8)
    ctrl.phase, ctrl.step, ctrl.steps = "drive", lane, []
    ctrl._bumped(replace(s, bumped=True))
    assert ctrl.phase == "reverse" and ctrl.steps == [("check",)]
    assert len(ctrl.nav.bumps) == 0  # the wall is on the map already: no mark
    ctrl._run(s, [("check",)])
    ctrl.tick(s, env.decision_period)
    assert not ctrl._homing and ctrl.steps[-1] == ("resume",)
    assert [k[0] for k in ctrl.steps].count("fix") == 2
    env.close()


def test_an_uncertain_hop_to_the_next_lane_towards_a_wall_close_ahead_fixes_against_it_first():
    env, ctrl, s = _covering_empty_room((3.0, 4.4, 0.0))  # a lane end, 0.6 m from the north wall
    north = np.array([3.0, 4.565])  # the next lane: a hop north
    assert ctrl._hop_fix(replace(s, position_sigma=0.1), north) == [
        ("turn", pytest.approx(math.pi / 2)),
        ("fix",),
    ]
    assert ctrl._hop_fix(replace(s, position_sigma=0.01), north) == []  # sure enough of itself
    south = np.array([3.0, 4.235])  # hopping away from the wall: nothing to fix against
    assert ctrl._hop_fix(replace(s, position_sigma=0.1), south) == []
    env.close()


def test_the_first_lane_of_a_cell_beside_a_wall_begins_with_a_fix_when_the_position_is_uncertain():
    env, ctrl, s = _covering_empty_room((3.0, 3.0, 0.0))
    top = np.array([[4.5, 4.6], [1.0, 4.6]])  # a lane westwards, 0.4 m off the north wall
    (entry, at, heading), fix = ctrl._first_lane_fix(replace(s, position_sigma=0.1), top)
    assert (entry, fix) == ("entry", ("fix",))
    assert np.array_equal(at, top[0]) and heading == pytest.approx(math.pi / 2)  # faces the wall
    assert ctrl._first_lane_fix(replace(s, position_sigma=0.01), top) == []  # sure of itself
    middle = np.array([[4.5, 2.5], [1.0, 2.5]])  # no wall within reach across the lane
    assert ctrl._first_lane_fix(replace(s, position_sigma=0.1), middle) == []
    env.close()


def _living_room(start):
    env = gym.make("cye/Interactive-v0", room="living_room").unwrapped
    env.reset(seed=0, options={"start": start})
    env.step(AreaCoverage(0.0, 0.0, 6.0, 5.0))
    return env, env._controller


def test_the_sofa_is_a_face_to_fix_against_where_the_chassis_is_squarely_in_front_of_it():
    env, ctrl = _living_room((3.0, 3.6, math.pi / 2))
    heading, axis, value, reach = ctrl._wall_ahead(3.0, 3.6, math.pi / 2)
    assert (heading, axis, value) == (pytest.approx(math.pi / 2), 1, pytest.approx(4.05))
    assert reach == pytest.approx(4.05 - 3.6 - 0.125)  # the sofa, not the wall behind it
    assert ctrl._wall_ahead(2.1, 3.6, math.pi / 2) is None  # a corner past the sofa's end
    assert ctrl._wall_ahead(3.0, 3.0, math.pi / 2) is None  # too far to crawl
    env.close()


def test_a_run_beside_the_sofa_fixes_against_it_and_sweeps_the_band_along_its_front():
    env, ctrl = _wall_round((3.0, 3.3, 0.0), room="living_room")
    run = ctrl.current
    assert (run.face.axis, run.face.value) == (1, pytest.approx(4.05))  # the sofa's front
    spot = ctrl.steps[0][1]  # where it faces the sofa for the fix: squarely in front of it
    assert 2.0 + 0.35 <= spot[0] <= 4.0 - 0.35  # with the drive's tolerance to spare
    xs = ctrl.edge_path[:, 0]
    assert xs.min() < 2.0 and xs.max() > 4.0  # the run itself goes past both ends
    _drive_the_run(env, ctrl)
    # the grid row 10-15 cm off the sofa, which lanes and edge runs never reach, is swept
    row = env.coverage.cleaned[int(3.90 / 0.05), int(2.2 / 0.05) : int(3.8 / 0.05)]
    assert row.mean() > 0.8
    env.close()


def test_the_crawl_into_a_wall_drives_most_of_the_way_and_crawls_the_last_of_it():
    from cye.envs.area_coverage import APPROACH_SPEED, CRAWL_SPEED, TOUCH_SLACK

    env, ctrl, s = _facing_the_east_wall()
    reach = 0.45
    ctrl.phase, ctrl.step = "touch", ("touch", 0.0, 0, 5.875, reach)
    ctrl._touch_since = None
    ctrl._touch_from = (s.x, s.y)  # just set off
    assert ctrl._touch(replace(s, bumped=False)) == (APPROACH_SPEED, 0.0)
    ctrl._touch_from = (s.x - (reach - TOUCH_SLACK), s.y)  # where the wall can first be
    assert ctrl._touch(replace(s, bumped=False)) == (CRAWL_SPEED, 0.0)
    env.close()


def _pinned_in_the_open():
    """A robot turning to face north where it cannot: no way round, no spot along the
    heading, no multi-point turn, no marks to forget, and it has backed out as often as it
    may."""
    from cye.envs.area_coverage import MAX_BACK_OUTS

    env, ctrl, s = _covering_empty_room((3.0, 2.5, 0.0))
    ctrl._way_round = lambda *a: None
    ctrl._reposition = lambda *a: None
    ctrl._multi_point_turn = lambda *a: None
    ctrl._forget_pinning_marks = lambda *a: False
    ctrl._forced = MAX_BACK_OUTS
    ctrl.phase, ctrl.step, ctrl._turn_sign = "turn", ("turn", math.pi / 2), 0.0
    return env, ctrl, s


def test_a_robot_pinned_where_it_cannot_turn_goes_to_the_dock_instead_of_replanning_in_place():
    env, ctrl, s = _pinned_in_the_open()
    replans = ctrl.replans
    ctrl._turn(s)
    assert ctrl.skipped[-1][1] == "pinned: to the dock"
    assert ctrl._homing and ("docked",) in ctrl.steps and ctrl.replans == replans
    env.close()


def test_pinned_with_the_dock_out_of_reach_it_turns_anyway_slowly_once_per_spot():
    # every plan from the spot starts with this turn: without it the replans run out there
    from cye.envs.area_coverage import FORCED_TURN_RATE, PINNED_SPOT, TURN_RATE

    env, ctrl, s = _pinned_in_the_open()
    ctrl._home_hold = s.t + 30.0  # the dock is out of reach for now
    v, omega = ctrl._turn(s)
    assert ctrl.skipped[-1][1] == "pinned: turns anyway" and not ctrl._homing
    assert v == 0.0 and 0.0 < omega <= FORCED_TURN_RATE  # the short way, slowly
    # pinned there again: it has turned anyway there once; the pass cannot be entered
    replans = ctrl.replans
    ctrl.phase, ctrl.step, ctrl._turn_sign = "turn", ("turn", -math.pi / 2), 0.0
    ctrl._turn_rate = TURN_RATE
    ctrl._turn(replace(s, x=s.x + 0.5 * PINNED_SPOT))
    assert ctrl.skipped[-1][1] == "no room to turn the wagon round"
    assert ctrl.replans == replans + 1
    env.close()


def test_a_bump_before_the_crawl_gets_going_is_not_the_face_ahead_however_uncertain_the_pose():
    env, ctrl, s = _facing_the_east_wall()
    lost = replace(s, bumped=True, position_sigma=0.3)  # 3 sigma: the wall up to 1 m early
    ctrl._run(s, ctrl._wall_touch(s))
    ctrl.phase, ctrl.step = "touch", ("touch", 0.0, 0, 5.875, 0.45)
    ctrl._touch_from, ctrl._touch_since = (s.x, s.y), None  # not yet under way
    ctrl._touch(lost)  # what it already touches (a wall it scrapes sideways)
    assert ctrl._touch_since is None and ctrl.phase == "reverse"
    ctrl.phase, ctrl.step = "touch", ("touch", 0.0, 0, 5.875, 0.45)
    ctrl._touch_from, ctrl._touch_since = (s.x - 0.1, s.y), None  # 10 cm on: the wall, maybe
    ctrl._touch(lost)
    assert ctrl._touch_since == s.t  # squaring up against it
    env.close()


def test_a_heading_grown_uncertain_is_fixed_against_the_nearest_wall_instead_of_at_the_dock():
    env, ctrl, s = _covering_empty_room((3.0, 4.0, 0.0))  # 1 m from the north wall
    s = replace(s, position_sigma=0.05, heading_sigma=math.radians(3.0))
    assert ctrl._should_rehome(s)
    ctrl._re_zero(s, ctrl.rehome_sigma)
    assert not ctrl._homing and ctrl.checkpoint == (s.x, s.y)
    assert ctrl.steps[-3:] == [("turn", pytest.approx(math.pi / 2)), ("fix",), ("resume",)]
    legs = [k for k in ctrl.steps if k[0] == "line"]
    assert np.asarray(legs[-1][2]) == pytest.approx((3.0, 4.45), abs=0.05)  # 0.55 m off it
    for _ in range(int(30.0 / env.decision_period)):  # drive it: the fix, then on, no dock
        env.step(Continue())
        if env.wall_fixes:
            break
    assert env.wall_fixes == 1 and ctrl.rehomes == 0
    assert env.pose_uncertainty.heading_sigma < math.radians(1.0)
    env.close()


def test_a_position_grown_uncertain_is_fixed_against_two_walls_nearer_than_the_dock():
    # one fix puts right one coordinate; two, against walls square to each other, both (the
    # Cye's corner checkpoint), nearer than the dock at (0.9, 0.75)
    env, ctrl, s = _covering_empty_room((4.5, 4.0, 0.0))
    ctrl._re_zero(replace(s, position_sigma=0.3, heading_sigma=0.1), ctrl.rehome_sigma)
    assert not ctrl._homing and ctrl.checkpoint == (s.x, s.y)
    assert [k[0] for k in ctrl.steps].count("fix") == 2 and ctrl.steps[-1] == ("resume",)
    for _ in range(int(60.0 / env.decision_period)):
        env.step(Continue())
        if ctrl.step is not None and ctrl.step[0] == "resume":
            break
    assert env.wall_fixes == 2 and ctrl.rehomes == 0
    true, odo = env.true_pose, env.odometry
    assert math.hypot(odo.x - true.x, odo.y - true.y) < 0.03
    assert env.pose_uncertainty.position_sigma < CORNER_SIGMA
    env.close()
    # not for a bound tighter than what the trip leaves (the edge runs'), nor near the dock
    env, ctrl, s = _covering_empty_room((4.5, 4.0, 0.0))
    ctrl._re_zero(replace(s, position_sigma=0.3), ctrl.edge_sigma)
    assert ctrl._homing and ctrl.steps[-1] == ("docked",)
    env.close()
    env, ctrl, s = _covering_empty_room((1.5, 1.5, 0.0))
    ctrl._re_zero(replace(s, position_sigma=0.3), ctrl.rehome_sigma)
    assert ctrl._homing and ctrl.steps[-1] == ("docked",)
    env.close()


def test_a_fix_trip_that_fixed_nothing_sends_the_next_one_to_the_dock():
    env, ctrl, s = _covering_empty_room((3.0, 4.0, 0.0))
    uncertain = replace(s, position_sigma=0.05, heading_sigma=math.radians(3.0))
    ctrl._re_zero(uncertain, ctrl.rehome_sigma)
    ctrl._run(s, [("resume",)])  # back, and no fix was made on the way
    ctrl.tick(s, env.decision_period)
    ctrl._re_zero(uncertain, ctrl.rehome_sigma)
    assert ctrl._homing and ctrl.steps[-1] == ("docked",)
    env.close()
