"""CyeEnv: the Cye in its room, driven by the primitives of Table 3 (a Gymnasium env).

A step is one decision period (0.2 s = the paper's 5 Hz by default): the active primitive's
controller runs at the control rate, MuJoCo simulates, and the robot's senses update
(encoders -> odometry, wheel speed and effort -> bumper, nozzle -> coverage grid). A new
primitive replaces the active one: the env obeys, arbitration is `cye.execution`'s job.
Vacuum is a switch, not a motion, so it does not displace the active motion primitive.

Step order follows Gymnasium's v5 MuJoCo envs: simulate -> observe -> reward. Seeds reach the
episode only through `self.np_random` (start pose noise, odometry calibration, random
obstacles), so ``reset(seed=s)`` reproduces an episode exactly.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from cye.envs import world as W
from cye.envs.action_space import ActionBounds, native_action_space, to_primitive
from cye.envs.area_coverage import AreaCoverageController
from cye.envs.bumper import BumpDetector
from cye.envs.controllers import (
    Controller,
    DriveLimits,
    GotoController,
    Sense,
    StopController,
    TimedVelocityController,
    WallFix,
)
from cye.envs.coverage_grid import CoverageGrid
from cye.envs.drive import DiffDrive, heading_error, max_turn_rate
from cye.envs.faces import furniture_faces
from cye.envs.human_viewer import HumanViewer, require_display
from cye.envs.navigation import Navigator
from cye.envs.occupancy import OccupancyGrid
from cye.envs.odometry import Odometry
from cye.envs.odometry_calibration import OdometryCalibration
from cye.envs.pose_uncertainty import PoseUncertainty
from cye.envs.reach import boxes_on_grid, nozzle_reach
from cye.envs.swept_belief import SweptBelief
from cye.errors import CyeError
from cye.types import (
    PRIMITIVE_TYPES,
    AreaCoverage,
    Continue,
    GoHome,
    Goto,
    Move,
    Pose,
    Primitive,
    PrimitiveStatus,
    Stop,
    Turn,
    Vacuum,
)

#: Names of the observation's "primitive" index; 0 means nothing is active.
ACTIVE_NAMES = ("idle",) + tuple(cls.kind for cls in PRIMITIVE_TYPES[1:])
_OPTION_KEYS = {"room", "obstacles", "random_obstacles", "start"}
#: Rows of ``info["planned_path"]``: waypoints past this many are left out of the info (the
#: whole path is `CyeEnv.planned_path`).
MAX_PATH_WAYPOINTS = 128
_OBSTACLE_KEYS = {"x", "y", "half_x", "half_y"}
#: How far (m) a box placed mid-episode must stay from the robot's chassis and wagon.
OBSTACLE_CLEARANCE = 0.01


class CyeEnvError(CyeError, ValueError):
    """Bad input to the env: a constructor argument, a reset option or an obstacle; raised
    before any state changes. (Bad actions raise `cye.envs.action_space.ActionError`, bad room
    files `cye.envs.world.RoomError`.)"""


class CyeEnv(gym.Env):
    """The Cye vacuum robot in a furnished room; actions are primitives (see module doc).

    Boxes the robot's map lacks come from `reset`'s options and can be dropped, moved or
    removed mid-episode with `set_obstacles`, `add_obstacle` and `clear_obstacles`.

    Info: every value has a fixed shape or type, so vector envs stack it: ``true_pose`` (3,),
    ``pose_sigma`` (2,), floats ``sim_time``, ``cleaned_area``, ``coverage``, ``free_area``,
    ``reachable_fraction``, ``coverage_of_reachable``, ints ``rehomes``, ``missed_docks``,
    ``wall_fixes``, ``collisions``, ``bumps``, bool ``collision``; ``planned_path`` is a
    (`MAX_PATH_WAYPOINTS`, 2) array whose first ``planned_path_length`` rows are the waypoints
    being followed (the rest repeat the last one, or are 0 when there is no path; the whole
    path is the `planned_path` property);
    ``primitive`` is a dict (`_primitive_info`: strings, and None where there is no error) and
    ``events`` a list of dicts, which vector envs keep as objects.

    Normalising observations (SB3's ``VecNormalize``): the Dict observation mixes Box keys with
    Discrete ones, which VecNormalize refuses, so name the Box keys::

        keys = [k for k, s in env.observation_space.spaces.items() if isinstance(s, Box)]
        VecNormalize(venv, norm_obs_keys=keys)

    or flatten the observation first with Gymnasium's own ``FlattenObservation`` wrapper (one
    Box; the Discrete keys become one-hot entries).

    Copies: an env pickles and deep-copies (vector envs' workers, checkpointing a world); the
    copy leaves out the renderer and the viewer window, and opens its own when it renders.

    Args:
        room: a bundled room name ("living_room", "empty_room") or a room JSON path.
        decision_period: seconds of sim time per `step` (0.2 s = the paper's 5 Hz).
        control_rate: Hz at which the primitive's controller, odometry and bumper run.
        render_mode: None, "rgb_array" or "human" (MuJoCo's viewer window, through `camera`;
            it needs a display: without one `NoDisplayError` says so and names ``cye serve``,
            the browser console).
        width, height: rendered frame size in pixels.
        camera: what `render` shows: "top" (top-down), "chase" (follows the robot) or
            "map" (the robot's 2-D map picture, `cye.envs.map_render`).
        wheel_radius_error, wheel_base_error: relative std devs of the odometry's per-episode
            calibration residuals (drawn from `np_random` at reset; `cye.envs.odometry`); 0
            for a perfect robot. The robot's pose uncertainty assumes these std devs.
        encoder_noise: std dev (m) of an extra random wheel-travel error per update (0: none;
            not a physical source of the Cye model).
        encoder_ticks: encoder counts per wheel revolution (0: exact angles).
        slip_per_metre: random slip (m per sqrt(m) of wheel travel) the robot's pose
            uncertainty allows for (`cye.envs.pose_uncertainty`).
        self_calibrate: at every dock fix, estimate the calibration residuals from how far
            the odometry had drifted and correct it (`cye.envs.odometry_calibration`); False
            keeps the calibration of the episode's start.
        start_noise: std dev (m; half of it in rad) of the start pose around the dock.
        include_coverage_map: add "coverage" (cleaned fraction per cell) to the observation.
        coverage_cell: cell size (m) of that map.
        range_sensors, n_range_beams: add MuJoCo rangefinders fanned over the front half-plane
            and a "range" observation (an extension: the real Cye had none).
        vacuum_width: width (m) of the floor the nozzle cleans.
        lane_width: AreaCoverage lane spacing (m; the Cye's 0.165 m).
        inflation: obstacle inflation (m) for planning (the robot's half-width plus margin).
        cruise_speed: Goto speed (m/s, at most the Cye's top speed 0.91).
        sweep_speed: vacuuming speed along AreaCoverage's lanes and edge runs (m/s).
        rehome_sigma, rehome_heading: AreaCoverage drives to the dock to re-zero its odometry
            when the pose uncertainty's std dev passes this (m, rad), then resumes.
        dock_capture, dock_capture_heading: how near (m, rad) the robot must truly stand to
            the dock's pose for the dock to take it and fix its pose; a robot that only
            believes it is there has missed the dock, and its odometry stays as it is.
        wall_fixes: AreaCoverage also fixes its pose against the room's walls, the Cye's
            checkpoints: it crawls into a wall squarely ahead at a lane's end, into the two
            walls nearest the dock on the way there, and into each wall before the run that
            cleans the band along it (`cye.envs.area_coverage`). On by default;
            bench/coverage.py measures the robot without them beside it.
        u_turns: AreaCoverage goes from a lane to the next one beside it in one turn (through
            180 degrees while it moves across) instead of two turns in place and a hop. Off
            by default: faster in rooms whose obstacles the map has, but with unknown ones it
            pinned the robot more often.
        max_unknown_obstacles: slots for obstacles that are not on the robot's map.
        trajectory_length: how many poses of the true and odometry trajectories to keep.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 5}

    def __init__(
        self,
        room: str = "living_room",
        decision_period: float = 0.2,
        control_rate: float = 50.0,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 400,
        camera: str = "top",
        wheel_radius_error: float = 0.00015,
        wheel_base_error: float = 0.001,
        encoder_noise: float = 0.0,
        encoder_ticks: int = 2048,
        slip_per_metre: float = 0.0003,
        self_calibrate: bool = True,
        start_noise: float = 0.03,
        include_coverage_map: bool = False,
        coverage_cell: float = 0.25,
        range_sensors: bool = False,
        n_range_beams: int = 5,
        vacuum_width: float = 0.30,
        lane_width: float = 0.165,
        inflation: float = 0.3,
        cruise_speed: float = 0.6,
        sweep_speed: float = 0.8,
        rehome_sigma: float = 0.25,
        rehome_heading: float = math.radians(2.5),
        dock_capture: float = 0.15,
        dock_capture_heading: float = math.radians(15.0),
        wall_fixes: bool = True,
        u_turns: bool = False,
        max_unknown_obstacles: int = 4,
        trajectory_length: int = 20000,
    ) -> None:
        if decision_period <= 0 or control_rate <= 0:
            raise CyeEnvError("decision_period and control_rate must be positive")
        if camera not in ("top", "chase", "map"):
            raise CyeEnvError(f"camera must be 'top', 'chase' or 'map', got {camera!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise CyeEnvError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        if render_mode == "human":
            require_display()  # NoDisplayError (naming `cye serve`) on a headless machine
        for name, speed in (("cruise_speed", cruise_speed), ("sweep_speed", sweep_speed)):
            if not 0.0 < speed <= W.TOP_SPEED:
                raise CyeEnvError(f"{name} must be in (0, {W.TOP_SPEED}], got {speed}")
        if not (rehome_sigma > 0 and rehome_heading > 0):
            raise CyeEnvError("rehome_sigma and rehome_heading must be positive")
        if not (dock_capture > 0 and dock_capture_heading > 0):
            raise CyeEnvError("dock_capture and dock_capture_heading must be positive")
        for name, flag in (
            ("self_calibrate", self_calibrate),
            ("wall_fixes", wall_fixes),
            ("u_turns", u_turns),
            ("include_coverage_map", include_coverage_map),
            ("range_sensors", range_sensors),
        ):
            if not isinstance(flag, bool):  # "no" would switch it on
                raise CyeEnvError(f"{name} must be True or False, got {flag!r}")
        self.render_mode = render_mode
        self.width, self.height, self.camera = width, height, camera
        self.decision_period = decision_period
        self.control_rate = control_rate
        self.calibration = (wheel_radius_error, wheel_base_error, encoder_noise)
        self.encoder_ticks = encoder_ticks
        self.slip_per_metre = slip_per_metre
        self.self_calibrate = self_calibrate
        self.wall_fixes_enabled = wall_fixes
        self.u_turns = u_turns
        self.rehome_sigma = rehome_sigma
        self.rehome_heading = rehome_heading
        self.dock_capture = (dock_capture, dock_capture_heading)
        self.start_noise = start_noise
        self.include_coverage_map = include_coverage_map
        self.coverage_cell = coverage_cell
        self.range_sensors = range_sensors
        self.n_range_beams = n_range_beams
        self.vacuum_width = vacuum_width
        self.lane_width = lane_width
        self.inflation = inflation
        self.limits = DriveLimits(cruise=cruise_speed, sweep=sweep_speed)
        self.max_unknown_obstacles = max_unknown_obstacles
        self.trajectory_length = trajectory_length
        self._renderer: mujoco.Renderer | None = None
        self._viewer: HumanViewer | None = None
        self._build(W.Room.load(room))
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / decision_period)))

    # ------------------------------------------------------------------ construction
    def _build(self, room: W.Room) -> None:
        """Compile the world for `room` and derive everything that depends on it."""
        self.world = W.build_world(
            room, self.max_unknown_obstacles, self.range_sensors, self.n_range_beams
        )
        m = self.model = self.world.model
        self.data = mujoco.MjData(m)
        self.dt_physics = float(m.opt.timestep)
        self.substeps = max(1, int(round(1.0 / (self.control_rate * self.dt_physics))))
        self.dt_control = self.substeps * self.dt_physics
        self.ticks = max(1, int(round(self.decision_period / self.dt_control)))
        self.known_map = W.known_occupancy(self.world)
        # what AreaCoverage may square up against besides the walls (`cye.envs.faces`)
        self._furniture_faces = furniture_faces(room.furniture, W.ROBOT_HEIGHT)
        self.nav = Navigator(self.known_map, inflation=self.inflation)
        self.coverage = CoverageGrid(self.known_map, self.vacuum_width)
        self.odometry = Odometry(
            W.ODOMETRY_WHEEL_RADIUS, W.ODOMETRY_WHEEL_BASE, ticks=self.encoder_ticks
        )
        # what the robot knows of its own dead-reckoning error: its calibration spec
        self.pose_uncertainty = PoseUncertainty(
            W.ODOMETRY_WHEEL_BASE,
            self.calibration[0],
            self.calibration[1],
            slip_per_metre=self.slip_per_metre,
        )
        self.odometry_calibration = OdometryCalibration(self.calibration[0], self.calibration[1])
        torque = float(m.actuator_forcerange[0, 1])
        self.bumper = BumpDetector(torque_limit=torque)
        self.drive = DiffDrive(W.WHEEL_RADIUS, W.WHEEL_BASE, W.MAX_WHEEL_SPEED)
        self.bounds = ActionBounds(
            room.size[0],
            room.size[1],
            W.TOP_SPEED,
            max_turn_rate(W.WHEEL_RADIUS, W.WHEEL_BASE, W.MAX_WHEEL_SPEED),
        )
        self.action_space = native_action_space(self.bounds)
        self.observation_space = self._make_observation_space()
        self._sensor = {
            name: self.world.sensor_adr(name)
            for name in (
                "left_encoder",
                "right_encoder",
                "left_speed",
                "right_speed",
                "left_effort",
                "right_effort",
            )
        }
        self._range_adr = [self.world.sensor_adr(n) for n in self.world.range_sensor_names]
        self._root_qpos = int(
            m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")]
        )
        self._nozzle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "nozzle")
        self._touch_adr = [self.world.sensor_adr(n) for n in self.world.touch_sensor_names]
        self._close_views()  # they show the model being replaced
        self._controller: Controller | None = None
        self._unknown: list[tuple[float, float, float, float]] = []
        self._scratch = mujoco.MjData(m)  # for checks that must not touch `self.data`
        self._started = False  # set by a completed reset

    def _make_observation_space(self) -> spaces.Dict:
        w, h = self.world.room.size
        obs: dict[str, spaces.Space] = {
            "pose": spaces.Box(
                np.array([-1.0, -1.0, -math.pi]),
                np.array([w + 1, h + 1, math.pi]),
                dtype=np.float64,
            ),
            "velocity": spaces.Box(
                np.array([-2.0, -10.0]), np.array([2.0, 10.0]), dtype=np.float64
            ),
            "vacuum": spaces.Discrete(2),
            "bumper": spaces.Discrete(2),
            "primitive": spaces.Discrete(len(ACTIVE_NAMES)),
            "status": spaces.Discrete(len(PrimitiveStatus)),
        }
        if self.include_coverage_map:
            ny = int(math.ceil(h / self.coverage_cell))
            nx = int(math.ceil(w / self.coverage_cell))
            obs["coverage"] = spaces.Box(0.0, 1.0, (ny, nx), dtype=np.float32)
        if self.range_sensors:
            obs["range"] = spaces.Box(0.0, 5.0, (self.n_range_beams,), dtype=np.float64)
        return spaces.Dict(obs)

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode. Options: ``room`` (name), ``obstacles`` (list of
        {x, y, half_x, half_y} boxes not on the known map), ``random_obstacles`` (how many
        to scatter), ``start`` ((x, y, theta); default: the dock)."""
        options = dict(options or {})
        unknown_keys = set(options) - _OPTION_KEYS
        if unknown_keys:
            raise CyeEnvError(
                f"unknown reset option(s) {sorted(unknown_keys)}; known: {sorted(_OPTION_KEYS)}"
            )
        room = None
        if "room" in options and options["room"] != self.world.room.name:
            room = W.Room.load(options["room"])  # raises before any state changes
        obstacles = self._parse_obstacles(options.get("obstacles", ()), room or self.world.room)
        start = self._parse_start(options.get("start"), room or self.world.room)
        world = self.world if room is None else W.build_world(room, len(self.world.unknown_slots))
        if start is not None:
            known = self.known_map if room is None else W.known_occupancy(world)
            self._check_start_is_free(start, known)
        self._check_obstacles_clear_of_start(obstacles, world, start)
        n_random = options.get("random_obstacles", 0)
        if (
            not isinstance(n_random, int | np.integer)
            or n_random < 0
            or (n_random + len(obstacles) > self.max_unknown_obstacles)
        ):
            raise CyeEnvError(
                f"options['random_obstacles']={n_random!r} must be an int >= 0 and, "
                f"with the {len(obstacles)} given, fit the "
                f"{self.max_unknown_obstacles} obstacle slots"
            )
        super().reset(seed=seed)
        if room is not None:
            self._build(room)
        rng = self.np_random

        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        if start is None:
            dx, dy, dth = self.world.room.dock
            noise = self.start_noise * rng.standard_normal(3) * np.array([1.0, 1.0, 0.5])
            start = (dx + noise[0], dy + noise[1], dth + noise[2])
        x, y, th = start
        q = self._root_qpos
        d.qpos[q : q + 3] = (x, y, 0.001)
        d.qpos[q + 3 : q + 7] = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
        obstacles = obstacles + self._random_obstacles(n_random, (x, y), obstacles)
        W.place_unknown_obstacles(self.world, d, obstacles)
        self._unknown = obstacles
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=int(0.2 / self.dt_physics))  # settle onto the floor

        self.odometry.calibrate(rng, *self.calibration)
        self.odometry_calibration.reset()
        self.pose_uncertainty.calibration = self.odometry_calibration.P.copy()
        tx, ty, tth = self._true_pose()
        s = self._sensor
        self.odometry.reset(
            tx, ty, tth, d.sensordata[s["left_encoder"]], d.sensordata[s["right_encoder"]]
        )
        self.bumper.reset()
        self.drive.reset()
        self.nav.reset()
        self.coverage.reset()
        # an AreaCoverage replaced while running: (its rectangle, what it believed swept), so
        # the same rectangle asked for again resumes it (`_apply`)
        self._interrupted_coverage: tuple[tuple[float, ...], SweptBelief] | None = None
        self._reset_uncertainty()
        self.rehomes = 0
        self.missed_docks = 0  # trips that ended where the dock was believed, not where it is
        self.wall_fixes = 0  # checkpoints: the pose fixed against a wall
        self._update_free_floor()
        self.vacuum_on = False
        self.time = 0.0
        self._controller = None
        self._active = 0
        self._status = PrimitiveStatus.IDLE
        self._error: str | None = None
        self._bumped_step = False
        self._pending_bump = False
        self._collided_step = False
        self.collisions = 0
        self.bumps = 0
        self.true_trajectory: deque[tuple[float, float, float]] = deque(
            maxlen=self.trajectory_length
        )
        self.odometry_trajectory: deque[tuple[float, float, float]] = deque(
            maxlen=self.trajectory_length
        )
        self._record()
        self._started = True
        obs, info = self._observation(), self._info(0.0, [])
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: object) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """Run one decision period with `action` (a primitive or a native OneOf action)."""
        primitive = to_primitive(action, self.bounds)  # raises before any state changes
        events: list[dict[str, Any]] = []
        self._apply(primitive, events)
        self._bumped_step = False
        self._collided_step = False
        self._simulate(events)
        obs = self._observation()
        cleaned = self.coverage.take_newly_cleaned()
        info = self._info(cleaned, events)
        reward = self._reward(cleaned, info)
        terminated = self._terminated(info)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    # ------------------------------------------------------------------ primitives
    def _resumed_belief(self, p: AreaCoverage) -> SweptBelief | None:
        """What an interrupted AreaCoverage over the same rectangle believed swept (it is being
        resumed, e.g. after a Stop), else None (a fresh run). Used once."""
        held, self._interrupted_coverage = self._interrupted_coverage, None
        if held is not None and held[0] == (p.x0, p.y0, p.x1, p.y1):
            return held[1]
        return None

    def _apply(self, p: Primitive, events: list[dict[str, Any]]) -> None:
        if isinstance(p, Continue):
            return
        if isinstance(p, Vacuum):
            self.vacuum_on = p.on
            events.append({"kind": "vacuum", "status": "succeeded", "on": p.on})
            return
        if self._controller is not None and self._status is PrimitiveStatus.RUNNING:
            events.append({"kind": self._controller.name, "status": "replaced"})
            if isinstance(self._controller, AreaCoverageController):
                self._interrupted_coverage = (self._controller.rect, self._controller.belief)
        s = self._sense(False)
        if isinstance(p, Stop):
            ctrl: Controller = StopController()
        elif isinstance(p, Goto):
            ctrl = GotoController((p.x, p.y), s, self.nav, self.limits)
        elif isinstance(p, GoHome):
            dx, dy, dth = self.world.room.dock
            ctrl = GotoController((dx, dy), s, self.nav, self.limits, final_heading=dth)
            ctrl.name = "gohome"
        elif isinstance(p, AreaCoverage):
            ctrl = AreaCoverageController(
                p,
                s,
                self.nav,
                self.limits,
                self.lane_width,
                W.NOZZLE_OFFSET,
                dock=self.world.room.dock,
                rehome_sigma=self.rehome_sigma,
                rehome_heading=self.rehome_heading,
                belief=self._resumed_belief(p),
                walls=(0.0, 0.0, *self.world.room.size) if self.wall_fixes_enabled else None,
                furniture=self._furniture_faces,
                u_turns=self.u_turns,
            )
        else:
            assert isinstance(p, Move | Turn)
            ctrl = TimedVelocityController(p, s, self.limits)
        self._controller = ctrl
        self._active = type(p).index
        self._status = ctrl.status
        self._error = ctrl.error
        if ctrl.status is PrimitiveStatus.FAILED:
            events.append({"kind": p.kind, "status": "failed", "error": ctrl.error})

    def _dock(self, events: list[dict[str, Any]]) -> bool:
        """The robot has driven to where it believes the dock is. The dock takes it (and its
        guides seat it, fixing the pose) only when it truly stands within `dock_capture` of
        the dock's pose; else it has missed the dock and nothing is fixed. True if docked."""
        x, y, th = self._true_pose()
        dx, dy, dth = self.world.room.dock
        reach, turn = self.dock_capture
        if math.hypot(x - dx, y - dy) <= reach and abs(heading_error(dth, th)) <= turn:
            self._rezero_at_dock(events)
            return True
        self.missed_docks += 1
        events.append({"kind": "odometry", "status": "missed the dock"})
        return False

    def _rezero_at_dock(self, events: list[dict[str, Any]]) -> None:
        """Docked: the home base fixes the pose, as the real Cye re-zeroed its odometry there;
        how far the odometry had drifted first calibrates it (`self_calibrate`)."""
        x, y, th = self._true_pose()
        if self.self_calibrate:
            self._calibrate_at_dock(th)
        sd, s = self.data.sensordata, self._sensor
        self.odometry.reset(x, y, th, sd[s["left_encoder"]], sd[s["right_encoder"]])
        self._reset_uncertainty()
        events.append({"kind": "odometry", "status": "rezeroed at the dock"})

    def _fix_at_wall(self, fix: WallFix, events: list[dict[str, Any]]) -> None:
        """A checkpoint: the controller measured one coordinate and its heading against a wall
        (the Cye's own way of fixing its pose away from the base); the odometry takes them and
        the pose uncertainty shrinks accordingly (`PoseUncertainty.fix`)."""
        self._propagate_uncertainty()
        o = self.odometry
        sd, s = self.data.sensordata, self._sensor
        x, y = (fix.value, o.y) if fix.axis == 0 else (o.x, fix.value)
        o.reset(x, y, fix.heading, sd[s["left_encoder"]], sd[s["right_encoder"]])
        self.pose_uncertainty.fix(fix.axis, fix.position_sigma, fix.heading_sigma)
        self._travel_theta = o.theta
        u = self.pose_uncertainty
        self._sigma = (u.position_sigma, u.heading_sigma)
        self.wall_fixes += 1
        events.append({"kind": "odometry", "status": "fixed at a wall"})

    def _calibrate_at_dock(self, th: float) -> None:
        """Estimate the calibration residuals from the heading drift the dock reveals and take
        them out of the odometry; the pose uncertainty then assumes what is still unknown.
        The heading alone: the position drift also holds the towed wagon's drag shifting the
        chassis in every turn in place (centimetres, not in the random model)."""
        self._propagate_uncertainty()  # the travel of the period so far
        o, u = self.odometry, self.pose_uncertainty
        drift = heading_error(o.theta, th)
        residuals = self.odometry_calibration.update(
            np.array([drift]), u.J[2:], u.Q[2:, 2:]
        )
        if residuals is not None:
            o.recalibrate(residuals)
            u.calibration = self.odometry_calibration.P.copy()

    def _sense(self, bumped: bool) -> Sense:
        o = self.odometry
        sigma = self._sigma
        return Sense(o.x, o.y, o.theta, o.v, o.omega, self.time, bumped, sigma[0], sigma[1])

    def _propagate_uncertainty(self) -> None:
        """Fold this period's wheel travel into the pose uncertainty (once per period: it is
        consulted between lanes, and the linearisation holds over 0.2 s of motion)."""
        u = self.pose_uncertainty
        u.update(self._travel[0], self._travel[1], self._travel_theta)
        self._travel = [0.0, 0.0]
        self._travel_theta = self.odometry.theta
        self._sigma = (u.position_sigma, u.heading_sigma)

    def _reset_uncertainty(self) -> None:
        self.pose_uncertainty.reset()
        self._travel = [0.0, 0.0]
        self._travel_theta = self.odometry.theta
        self._sigma = (0.0, 0.0)

    def _update_free_floor(self) -> None:
        """The true free floor (the map's, minus the unknown boxes) and the part of it the nozzle
        can reach from where the robot stands (`cye.envs.reach`)."""
        under = boxes_on_grid(self.known_map, self._unknown)
        free = ~self.known_map.occupied & ~under
        self.coverage.set_free(free)
        truth = OccupancyGrid(~free, self.known_map.resolution, self.known_map.origin)
        x, y, _ = self._true_pose()
        self.reachable = nozzle_reach(truth, (x, y))

    def _simulate(self, events: list[dict[str, Any]]) -> None:
        m, d = self.model, self.data
        sd = d.sensordata
        s = self._sensor
        le, re_, ls, rs, lf, rf = (
            s["left_encoder"],
            s["right_encoder"],
            s["left_speed"],
            s["right_speed"],
            s["left_effort"],
            s["right_effort"],
        )
        touch = self._touch_adr
        # a bump felt on the last tick of the previous period reaches the controller now
        bumped, self._pending_bump = self._pending_bump, False
        for _ in range(self.ticks):
            ctrl = self._controller
            if ctrl is not None and self._status is PrimitiveStatus.RUNNING:
                v, omega = ctrl.tick(self._sense(bumped), self.dt_control)
                brake = ctrl.braking
                if ctrl.status is not PrimitiveStatus.RUNNING:
                    self._status = ctrl.status
                    self._error = ctrl.error
                    if ctrl.name == "gohome" and ctrl.status is PrimitiveStatus.SUCCEEDED:
                        self._dock(events)
                    events.append(
                        {
                            "kind": ctrl.name,
                            "status": self._status.name.lower(),
                            "error": ctrl.error,
                        }
                    )
            else:
                v, omega, brake = 0.0, 0.0, True
            if getattr(ctrl, "rezero_requested", False):
                # the coverage run has driven to the dock to re-home (Map-N-Zap's re-zeroing at
                # the base): the dock takes the robot only if it truly stands there
                if self._dock(events):
                    self.rehomes += 1
                    ctrl.rezeroed(self._sense(False))  # type: ignore[union-attr]
                else:
                    ctrl.dock_missed(self._sense(False))  # type: ignore[union-attr]
            fix = getattr(ctrl, "wall_fix", None)
            if fix is not None:  # the coverage run has squared up against a wall: a checkpoint
                ctrl.wall_fix = None  # type: ignore[union-attr]
                self._fix_at_wall(fix, events)
            left, right = self.drive.wheel_speeds(v, omega, self.dt_control, brake)
            d.ctrl[0] = left
            d.ctrl[1] = right
            mujoco.mj_step(m, d, nstep=self.substeps)
            self.time += self.dt_control
            self.odometry.update(sd[le], sd[re_], self.dt_control)
            dl, dr = self.odometry.last_increments
            self._travel[0] += dl
            self._travel[1] += dr
            bumped = self.bumper.update(
                (left, right), (sd[ls], sd[rs]), (sd[lf], sd[rf]), self.dt_control
            )
            if bumped:
                self._bumped_step = True
                self.bumps += 1
                self.pose_uncertainty.bump()
                self._propagate_uncertainty()
            if self.vacuum_on:
                self._stamp_nozzle()
            if not self._collided_step:
                for adr in touch:
                    if sd[adr] > 0:
                        self.collisions += 1
                        self._collided_step = True
                        break
        self._pending_bump = bumped
        self._propagate_uncertainty()
        o = self.odometry
        self.nav.tick(self.time, o.x, o.y)
        self._record()

    def _stamp_nozzle(self) -> None:
        d = self.data
        pos = d.site_xpos[self._nozzle]
        mat = d.site_xmat[self._nozzle]
        # the nozzle spans the wagon's local y axis (second column of the rotation)
        ax, ay = mat[1], mat[4]
        norm = math.hypot(ax, ay) or 1.0
        self.coverage.stamp(pos[0], pos[1], ax / norm, ay / norm)

    # ------------------------------------------------------------------ observation
    def _true_pose(self) -> tuple[float, float, float]:
        q = self._root_qpos
        qw, qz = self.data.qpos[q + 3], self.data.qpos[q + 6]
        qx, qy = self.data.qpos[q + 4], self.data.qpos[q + 5]
        yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        return float(self.data.qpos[q]), float(self.data.qpos[q + 1]), yaw

    @property
    def true_pose(self) -> Pose:
        """Ground-truth pose from the simulator (the robot itself only knows its odometry)."""
        x, y, th = self._true_pose()
        return Pose(x, y, th, self.time)

    @property
    def odometry_pose(self) -> Pose:
        """The robot's dead-reckoning pose estimate."""
        o = self.odometry
        return Pose(o.x, o.y, o.theta, self.time)

    def _record(self) -> None:
        self.true_trajectory.append(self._true_pose())
        o = self.odometry
        self.odometry_trajectory.append((o.x, o.y, o.theta))

    def _observation(self) -> dict[str, Any]:
        o = self.odometry
        space = self.observation_space["pose"]
        pose = np.clip(np.array([o.x, o.y, o.theta]), space.low, space.high)
        vel = np.clip(np.array([o.v, o.omega]), -np.array([2.0, 10.0]), np.array([2.0, 10.0]))
        obs: dict[str, Any] = {
            "pose": pose,
            "velocity": vel,
            "vacuum": int(self.vacuum_on),
            "bumper": int(self._bumped_step),
            "primitive": int(self._active),
            "status": int(self._status),
        }
        if self.include_coverage_map:
            obs["coverage"] = self.coverage_map()
        if self.range_sensors:
            r = np.array([self.data.sensordata[a] for a in self._range_adr])
            obs["range"] = np.where(r < 0, 5.0, np.clip(r, 0.0, 5.0))
        return obs

    def coverage_map(self) -> np.ndarray:
        """Cleaned fraction of the free floor in each `coverage_cell`-sized square (float32)."""
        cov = self.coverage
        k = max(1, int(round(self.coverage_cell / cov.resolution)))
        rows, cols = cov.cleaned.shape
        ny, nx = -(-rows // k), -(-cols // k)  # ceil: a partial cell at the edge counts
        cleaned = np.zeros((ny * k, nx * k), dtype=np.float32)
        free = np.zeros_like(cleaned)
        cleaned[:rows, :cols] = cov.cleaned & cov.free
        free[:rows, :cols] = cov.free
        cleaned = cleaned.reshape(ny, k, nx, k).sum(axis=(1, 3))
        total = free.reshape(ny, k, nx, k).sum(axis=(1, 3))
        return np.divide(cleaned, total, out=np.zeros_like(cleaned), where=total > 0)

    def _info(self, cleaned: float, events: list[dict[str, Any]]) -> dict[str, Any]:
        tx, ty, tth = self._true_pose()
        return {
            "true_pose": np.array([tx, ty, tth]),
            "sim_time": self.time,
            "primitive": self._primitive_info(),
            "events": events,
            "cleaned_area": cleaned,
            "coverage": self.coverage.fraction,
            "free_area": self.coverage.free_area,
            "reachable_fraction": self.reachable_fraction,
            "coverage_of_reachable": self.coverage_of_reachable,
            "pose_sigma": np.array(self._sigma),
            "rehomes": self.rehomes,
            "missed_docks": self.missed_docks,
            "wall_fixes": self.wall_fixes,
            "collision": self._collided_step,
            "collisions": self.collisions,
            "bumps": self.bumps,
            **self._planned_path_info(),
        }

    def _planned_path_info(self) -> dict[str, Any]:
        """The planned path at a fixed shape, so vector envs can stack it: padded to
        `MAX_PATH_WAYPOINTS` rows by repeating its last waypoint (so the padded array draws as
        the same polyline), zeros when there is none (a fresh array: users keep infos)."""
        out = np.zeros((MAX_PATH_WAYPOINTS, 2))
        path = self.planned_path
        n = 0 if path is None else min(len(path), MAX_PATH_WAYPOINTS)
        if n:
            out[:n] = np.asarray(path, dtype=float)[:n]
            out[n:] = out[n - 1]
        return {"planned_path": out, "planned_path_length": n}

    def _primitive_info(self) -> dict[str, Any]:
        """The active (or last) primitive's kind, status and error; for AreaCoverage also its
        `outcome` ("covered" / "partial"), `reason` (a code when it failed), the share of the
        rectangle's reachable free floor it believes `covered`, and that `reachable` share."""
        out: dict[str, Any] = {
            "kind": ACTIVE_NAMES[self._active],
            "status": self._status.name.lower(),
            "error": self._error,
        }
        ctrl = self._controller
        if isinstance(ctrl, AreaCoverageController):
            out.update(
                outcome=ctrl.outcome,
                reason=ctrl.reason,
                covered=ctrl.covered,
                reachable=ctrl.reachable_fraction,
                replans=ctrl.replans,
            )
        return out

    @property
    def reachable_fraction(self) -> float:
        """Share of the free floor the nozzle can reach from where the robot stood at reset
        (or when obstacles were last moved): `cye.envs.reach`."""
        return float((self.reachable & self.coverage.free).sum()) / max(self.coverage.n_free, 1)

    @property
    def coverage_of_reachable(self) -> float:
        """Cleaned share of the free floor the nozzle can reach (`reachable_fraction`)."""
        reach = self.reachable & self.coverage.free
        n = int(reach.sum())
        return float((self.coverage.cleaned & reach).sum()) / n if n else 0.0

    @property
    def planned_path(self) -> np.ndarray | None:
        """Waypoints (N, 2) the active navigation primitive follows, if any."""
        ctrl = self._controller
        if ctrl is None or self._status is not PrimitiveStatus.RUNNING:
            return None
        if isinstance(ctrl, AreaCoverageController):
            return ctrl.planned_path
        return getattr(ctrl, "path", None)

    # ------------------------------------------------------------------ task hooks
    def _reward(self, cleaned: float, info: dict[str, Any]) -> float:
        """Task reward; the base (interactive) env has none."""
        return 0.0

    def _terminated(self, info: dict[str, Any]) -> bool:
        """Task termination; the base (interactive) env never terminates."""
        return False

    # ------------------------------------------------------------------ unknown obstacles
    def _parse_obstacles(
        self, raw: object, room: W.Room, name: str = "options['obstacles']", first: int = 0
    ) -> list[tuple[float, float, float, float]]:
        """Validate boxes given as {x, y[, half_x, half_y]} dicts or 4-sequences; errors name
        the box as ``name[first + i]``."""
        out = []
        if not isinstance(raw, list | tuple):
            raise CyeEnvError(f"{name} must be a list, got {type(raw).__name__}")
        for i, ob in enumerate(raw, start=first):
            if isinstance(ob, dict) and set(ob) - _OBSTACLE_KEYS:
                raise CyeEnvError(
                    f"{name}[{i}] has unknown key(s) {sorted(map(str, set(ob) - _OBSTACLE_KEYS))}"
                    f"; known: {sorted(_OBSTACLE_KEYS)}"
                )
            try:
                if isinstance(ob, dict):
                    vals = (ob["x"], ob["y"], ob.get("half_x", 0.15), ob.get("half_y", 0.15))
                else:
                    vals = tuple(ob)  # type: ignore[arg-type]
                x, y, hx, hy = (float(v) for v in vals)
            except (KeyError, TypeError, ValueError):
                raise CyeEnvError(
                    f"{name}[{i}] must be {{x, y[, half_x, half_y]}} "
                    f"or (x, y, half_x, half_y), got {ob!r}"
                ) from None
            if not all(math.isfinite(v) for v in (x, y, hx, hy)):
                raise CyeEnvError(f"{name}[{i}] must be finite, got {ob!r}")
            if not (0 <= x <= room.size[0] and 0 <= y <= room.size[1]):
                raise CyeEnvError(
                    f"{name}[{i}] at ({x}, {y}) is outside the room "
                    f"[0, {room.size[0]}] x [0, {room.size[1]}]"
                )
            if not (0.02 <= hx <= 1.0 and 0.02 <= hy <= 1.0):
                raise CyeEnvError(f"{name}[{i}] half sizes must be in [0.02, 1.0] m")
            out.append((x, y, hx, hy))
        if first + len(out) > self.max_unknown_obstacles:
            raise CyeEnvError(
                f"at most {self.max_unknown_obstacles} obstacles, got {first + len(out)}"
            )
        return out

    def _parse_start(self, raw: object, room: W.Room) -> tuple[float, float, float] | None:
        if raw is None:
            return None
        try:
            x, y, th = (float(v) for v in raw)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise CyeEnvError(f"options['start'] must be (x, y, theta), got {raw!r}") from None
        if not all(math.isfinite(v) for v in (x, y, th)):
            raise CyeEnvError(f"options['start'] must be finite, got {raw!r}")
        if not (0 < x < room.size[0] and 0 < y < room.size[1]):
            raise CyeEnvError(f"options['start'] ({x}, {y}) is outside the room")
        return x, y, th

    def _check_start_is_free(self, start: tuple[float, float, float], known: Any) -> None:
        row, col = known.world_to_cell(start[0], start[1])
        clearance = known.clearance()[row, col]
        if clearance < W.HALF_WIDTH:
            raise CyeEnvError(
                f"options['start'] ({start[0]:.2f}, {start[1]:.2f}) is {clearance:.2f} m from "
                f"furniture or a wall; the robot needs {W.HALF_WIDTH:.2f} m"
            )

    def _random_obstacles(
        self, n: int, start: tuple[float, float], given: list[tuple[float, float, float, float]]
    ) -> list[tuple[float, float, float, float]]:
        """Scatter `n` boxes on free floor, away from the start, the dock and each other."""
        out: list[tuple[float, float, float, float]] = []
        clearance = self.known_map.clearance()
        w, h = self.world.room.size
        dock = self.world.room.dock
        for _ in range(200 * max(n, 1)):
            if len(out) == n:
                break
            x, y = self.np_random.uniform((0.3, 0.3), (w - 0.3, h - 0.3))
            hx, hy = self.np_random.uniform(0.08, 0.2, size=2)
            row, col = self.known_map.world_to_cell(x, y)
            if clearance[row, col] < max(hx, hy) + 0.1:
                continue
            others = [(o[0], o[1]) for o in given + out] + [start, dock[:2]]
            if all(math.hypot(x - ox, y - oy) > 0.9 for ox, oy in others):
                out.append((float(x), float(y), float(hx), float(hy)))
        if len(out) < n:
            raise CyeEnvError(f"could not place {n} random obstacles on the free floor")
        return out

    @property
    def unknown_obstacles(self) -> list[tuple[float, float, float, float]]:
        """The boxes (x, y, half_x, half_y) in the room now that the robot's map lacks."""
        return list(self._unknown)

    def set_obstacles(self, obstacles: list[Any] | tuple[Any, ...]) -> None:
        """Replace every unknown obstacle now, mid-episode (a box dropped on the robot's path,
        a person stepping in front of it); ``[]`` removes them all.

        `obstacles` is what ``reset(options={"obstacles": ...})`` takes: a list of
        {x, y[, half_x, half_y]} dicts (half sizes default to 0.15 m) or (x, y, half_x,
        half_y) tuples, at most `max_unknown_obstacles`. Everything is validated first: bad
        input raises ValueError naming the box and leaves the world as it was. A new or
        moved box must be at least `OBSTACLE_CLEARANCE` m clear of the robot's chassis and
        wagon where they stand now (one inside the robot would blow up the contact solver);
        a box already in place is not re-checked, so the robot may be pushing against it.

        The simulation sees the change at once (contacts, collision sensors, rangefinders,
        rendering); the robot does not: its known map and planner are not told, so the
        bumper finds the box as it would find any unknown obstacle, and bump marks stay on
        the robot's map after the box is gone. No randomness is used; the next `reset`
        places the obstacles its options say, as always.
        """
        if not self._started:
            raise RuntimeError("call reset() before set_obstacles()")
        boxes = self._parse_obstacles(obstacles, self.world.room, name="obstacles")
        self._check_clear_of_robot(boxes, "obstacles")
        self._place_obstacles(boxes)

    def add_obstacle(self, x: float, y: float, half_x: float = 0.15, half_y: float = 0.15) -> None:
        """Add one unknown box (x, y, half_x, half_y) to those in the room now; the same
        checks and effects as `set_obstacles`, and ValueError when every slot is taken."""
        if not self._started:
            raise RuntimeError("call reset() before add_obstacle()")
        n = len(self._unknown)
        if n >= self.max_unknown_obstacles:
            raise CyeEnvError(
                f"all {self.max_unknown_obstacles} unknown-obstacle slots are taken; "
                "remove one first (set_obstacles, clear_obstacles)"
            )
        box = self._parse_obstacles([(x, y, half_x, half_y)], self.world.room, "obstacles", n)
        self._check_clear_of_robot(box, "obstacles", first=n)
        self._place_obstacles(self._unknown + box)

    def clear_obstacles(self) -> None:
        """Remove every unknown obstacle now (the same as ``set_obstacles([])``)."""
        self.set_obstacles([])

    def _check_obstacles_clear_of_start(
        self,
        boxes: list[tuple[float, float, float, float]],
        world: W.World,
        start: tuple[float, float, float] | None,
    ) -> None:
        """Refuse reset boxes on the robot, as mid-episode ones are: each keeps
        `OBSTACLE_CLEARANCE` m from the chassis and the wagon at the start pose, or, starting
        at the dock (scattered by `start_noise`), that plus 4 x `start_noise` from the dock pose."""
        if not boxes:
            return
        margin = OBSTACLE_CLEARANCE
        if start is None:
            start, margin = world.room.dock, margin + 4.0 * self.start_noise
        m = world.model
        pose = mujoco.MjData(m)
        q = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")])
        x, y, th = start
        pose.qpos[q : q + 3] = (x, y, 0.001)
        pose.qpos[q + 3 : q + 7] = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
        mujoco.mj_kinematics(m, pose)
        for i, box in enumerate(boxes):
            g = W.box_overlaps_robot(world, pose, box, margin)
            if g is not None:
                raise CyeEnvError(
                    self._on_robot_message("options['obstacles']", i, box, world, g, (x, y), margin)
                )

    @staticmethod
    def _on_robot_message(
        name: str,
        i: int,
        box: tuple[float, float, float, float],
        world: W.World,
        geom: int,
        robot: tuple[float, float],
        margin: float,
    ) -> str:
        on_wagon = world.model.geom_bodyid[geom] == world.body("wagon")
        part = "wagon" if on_wagon else "chassis"
        geom_name = mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        x, y, hx, hy = box
        return (
            f"{name}[{i}] at ({x:.2f}, {y:.2f}) with half sizes ({hx:.2f}, {hy:.2f}) "
            f"would overlap the robot's {part} ({geom_name}); the robot is at "
            f"({robot[0]:.2f}, {robot[1]:.2f}): keep boxes {margin:g} m clear of it"
        )

    def _check_clear_of_robot(
        self, boxes: list[tuple[float, float, float, float]], name: str, first: int = 0
    ) -> None:
        """Raise ValueError if a box not already in place would touch the robot as it stands."""
        new = [(i, b) for i, b in enumerate(boxes, start=first) if b not in self._unknown]
        if not new:
            return
        scratch = self._scratch
        scratch.qpos[:] = self.data.qpos
        mujoco.mj_kinematics(self.model, scratch)
        for i, box in new:
            g = W.box_overlaps_robot(self.world, scratch, box, OBSTACLE_CLEARANCE)
            if g is not None:
                rx, ry, _ = self._true_pose()
                raise CyeEnvError(
                    self._on_robot_message(
                        name, i, box, self.world, g, (rx, ry), OBSTACLE_CLEARANCE
                    )
                )

    def _place_obstacles(self, boxes: list[tuple[float, float, float, float]]) -> None:
        """Move the slots to `boxes` and recompute what depends on them (no validation)."""
        W.place_unknown_obstacles(self.world, self.data, boxes)
        self._unknown = list(boxes)
        mujoco.mj_forward(self.model, self.data)
        self._update_free_floor()

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """"rgb_array": an RGB frame from the `camera` ('top', 'chase') or the 2-D map picture
        ('map'). "human": MuJoCo's viewer window shows the current state (opened on the first
        call; reset and step call this themselves, as Gymnasium's MuJoCo envs do) and None is
        returned."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            if self._viewer is None:
                self._viewer = HumanViewer(self.model, self.data, self.camera)
            self._viewer.sync()
            return None
        return self.render_camera(self.camera)

    def render_camera(self, camera: str) -> np.ndarray:
        """RGB array from camera 'top', 'chase' or 'map' (see `cye.envs.map_render`)."""
        if camera == "map":
            from cye.envs.map_render import render_map

            return render_map(self)
        if camera not in ("top", "chase"):
            raise CyeEnvError(f"camera must be 'top', 'chase' or 'map', got {camera!r}")
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    def _close_views(self) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()  # type: ignore[union-attr]
        if getattr(self, "_viewer", None) is not None:
            self._viewer.close()  # type: ignore[union-attr]
        self._renderer = None
        self._viewer = None

    def close(self) -> None:
        """Release the renderer and close the viewer window (safe to call twice)."""
        self._close_views()

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        """Everything but the OpenGL renderer and the viewer window, which cannot be copied:
        a copy (pickle, `copy.deepcopy`, a vector env's worker) opens its own on its first
        `render`. MuJoCo's model and data and the planner pickle themselves."""
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_viewer"] = None
        return state
