"""Whole-room coverage and dead-reckoning drift of the Cye (issue 12), measured in one run.

    python bench/coverage.py [--quick] [--seeds 0 1 2] [--out docs/results] [--markdown]

1. **Calibration**: the raw `mj_step` rate of the robot's model on this machine, printed beside
   every wall time.
2. **Odometry drift on open floor** (no contact), per source: straight runs (heading error per
   10 m, position error per distance), spins in place (error per angle turned), the lane change
   (two turns in place and a hop) and Borenstein & Feng's UMBmark (a 4 m square driven
   clockwise and counter-clockwise; Emax,syst is the larger distance of the two centres of
   gravity of the return-position errors). Each row for the contact model before this issue
   (a 22 mm cylinder touching the floor at its rims, pyramidal friction cones, soft friction)
   and for the current one, both with a perfect calibration (the model's own artefacts), and
   the current robot with its calibration residuals (median over seeds). A contact row:
   brushing a wall at a shallow angle. The towed wagon falling back in line after a U-turn.
3. **Whole-room AreaCoverage** over both rooms, with and without 3 random obstacles, on every
   seed: coverage of the free floor against sim time beside the ideal line
   T* = free area / (0.165 m x 0.35 m/s), coverage at 1.5 T*, the status AreaCoverage ended
   with, re-homings per 100 m travelled, and the trips to the dock that missed it (the robot
   stood where it believed the dock was, off by more than the dock takes). Writes
   docs/results/coverage_vs_time.png and a map per case
   (docs/results/coverage_map_<room>_<n>obs.png). Where the floor still missed at 1.5 T* lies:
   by distance from the nearest wall or piece of furniture. The heading error each bump adds
   to the odometry (slip under contact, which the encoders do not see), by what the robot was
   doing, beside the std dev the pose uncertainty assumes per bump; and how far from anything
   real the bump marks it puts on its map land.
4. **Wall fixes** (the env's `wall_fixes`, on by default: squaring up against the room's
   walls, the Cye's checkpoints, and the runs beside the walls that begin with one): the same
   runs again with them off; coverage, re-homings and missed docks side by side.
5. **Self-calibration at the dock** (`cye.envs.odometry_calibration`): the obstacle-free runs
   again with it off; re-homings per 100 m and coverage side by side.
6. **Lane changes in one turn** (the env's `u_turns`, off by default): the same runs again
   with it on; coverage per case, re-homings and runs that gave up, side by side.

Goals (issue 12): >= 90 % of the free floor within 1.5 T* on every run; heading error <= 2 deg
per 10 m and <= 1 % of the angle turned, position error <= 2 % of the distance (median over
seeds); at most one re-homing per ~100 m.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from _calibration import mj_step_rate  # noqa: E402  (bench/, beside this script)
from _yardstick import LANE, ideal_time  # noqa: E402

import cye  # noqa: E402,F401
from cye.envs.map_render import save_map_png  # noqa: E402
from cye.envs.occupancy import OccupancyGrid  # noqa: E402
from cye.envs.rollout import steps_of  # noqa: E402
from cye.types import AreaCoverage, Continue, Move, Turn, Vacuum  # noqa: E402

ROOMS = ("living_room", "empty_room")


def wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


# ----------------------------------------------------------------------------- calibration


# ----------------------------------------------------------------------------- drift
def hall(directory: Path, w: float, h: float) -> str:
    """An empty room file of w x h m (the dock in a corner), for drift runs far from walls."""
    path = directory / f"hall_{w:g}x{h:g}.json"
    path.write_text(
        json.dumps(
            {"name": path.stem, "size": [w, h], "dock": {"x": 0.9, "y": 0.75}, "furniture": []}
        )
    )
    return str(path)


def old_contact_model(env) -> None:
    """The contact model before issue 12: the tyre cylinders touch the floor at their rims,
    pyramidal cones, default friction softness; odometry with its fitted 0.4005 m base."""
    m = env.model
    m.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    m.opt.impratio = 1.0
    for side in ("left", "right"):
        tyre = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_tyre")
        tread = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_tread")
        m.geom_conaffinity[tyre] = 3
        m.geom_friction[tyre] = m.geom_friction[tread]
        m.geom_conaffinity[tread] = 0
    env.odometry.wheel_base = 0.4005


def make(room: str, variant: str):
    perfect = variant != "robot"
    kw = dict(wheel_radius_error=0.0, wheel_base_error=0.0, encoder_ticks=0) if perfect else {}
    env = gym.make("cye/Interactive-v0", room=room, start_noise=0.0, **kw).unwrapped
    if variant == "old":
        old_contact_model(env)
    return env


def run(env, primitive) -> None:
    for _ in steps_of(env, primitive, max_steps=None):
        pass


def errors(env) -> tuple[float, float]:
    """(position error m, heading error rad) of the odometry against the truth."""
    t, o = env.true_pose, env.odometry_pose
    return math.hypot(o.x - t.x, o.y - t.y), wrap(o.theta - t.theta)


def straight(env, seed: int, speed: float, distance: float) -> tuple[float, float]:
    """Drive `distance` m straight: (heading error deg per 10 m, position error % of distance)."""
    env.reset(seed=seed, options={"start": (0.8, env.world.room.size[1] / 2, 0.0)})
    x0 = env.true_pose.x
    run(env, Move(v=speed, duration=distance / speed))
    run(env, Move(v=0.0, duration=1.0))
    d = env.true_pose.x - x0
    pos, head = errors(env)
    return math.degrees(abs(head)) * 10.0 / d, 100.0 * pos / d


def spin(env, seed: int, omega: float, revolutions: float) -> float:
    """Turn in place: heading error as % of the angle turned."""
    w, h = env.world.room.size
    env.reset(seed=seed, options={"start": (w / 2, h / 2, 0.0)})
    run(env, Move(v=0.3, duration=2.0))
    run(env, Move(v=0.0, duration=1.0))
    _, e0 = errors(env)
    turned, prev = 0.0, env.true_pose.theta
    spin_turn = Turn(omega=omega, duration=2 * math.pi * revolutions / abs(omega))
    for p in (spin_turn, Move(v=0.0, duration=1.0)):
        for _ in steps_of(env, p):
            th = env.true_pose.theta
            turned += wrap(th - prev)
            prev = th
    _, e1 = errors(env)
    return 100.0 * abs(wrap(e1 - e0)) / abs(turned)


def lane_change(env, seed: int, omega: float = 1.5) -> float:
    """A lane end: 90 deg in place, 0.165 m hop, 90 deg, driven as AreaCoverage does (at rest
    between moves): heading error in deg per lane change."""
    w, h = env.world.room.size
    env.reset(seed=seed, options={"start": (1.0, h / 2, 0.0)})
    run(env, Move(v=0.6, duration=3.0))
    run(env, Move(v=0.0, duration=0.6))
    _, e0 = errors(env)
    for p in (
        Turn(omega=omega, duration=(math.pi / 2) / omega),
        Move(v=0.0, duration=0.5),
        Move(v=0.15, duration=LANE / 0.15),
        Move(v=0.0, duration=0.5),
        Turn(omega=omega, duration=(math.pi / 2) / omega),
        Move(v=0.0, duration=0.5),
        Move(v=0.6, duration=2.0),
        Move(v=0.0, duration=0.6),
    ):
        run(env, p)
    _, e1 = errors(env)
    return math.degrees(abs(wrap(e1 - e0)))


def umbmark(env, seed: int, clockwise: bool, side: float = 4.0, speed: float = 0.35) -> np.ndarray:
    """Drive a `side` m square back to the start; the return-position error (odometry's
    believed end minus where the robot truly is), in the start frame (m)."""
    w, h = env.world.room.size
    x0, y0 = (w - side) / 2, (h - side) / 2
    if clockwise:  # from the square's top left corner: east, then south, inside the hall
        y0 += side
    heading = 0.0
    env.reset(seed=seed, options={"start": (x0, y0, heading)})
    sign = -1.0 if clockwise else 1.0
    for _ in range(4):
        run(env, Move(v=speed, duration=side / speed))
        run(env, Move(v=0.0, duration=0.6))
        # turn in place by 90 deg on the odometry, as the robot would (closed loop)
        heading = wrap(heading + sign * math.pi / 2)
        while abs(wrap(heading - env.odometry_pose.theta)) > 0.01:
            err = wrap(heading - env.odometry_pose.theta)
            run(
                env,
                Turn(omega=math.copysign(max(0.2, min(1.0, 2.0 * abs(err))), err), duration=0.2),
            )
        run(env, Move(v=0.0, duration=0.6))
    t, o = env.true_pose, env.odometry_pose
    return np.array([o.x - t.x, o.y - t.y])


@dataclass
class DriftRow:
    name: str
    unit: str
    values: dict[str, list[float]] = field(default_factory=dict)


def drift_table(seeds: list[int], quick: bool, out: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        long_hall = hall(Path(tmp), 14.0 if not quick else 6.0, 4.0)
        square_hall = hall(Path(tmp), 7.0, 7.0)
        variants = ("old", "new", "robot")
        rows = [
            DriftRow("straight 10 m, 0.35 m/s: heading", "deg / 10 m"),
            DriftRow("straight 10 m, 0.35 m/s: position", "% of distance"),
            DriftRow("straight 10 m, 0.6 m/s: heading", "deg / 10 m"),
            DriftRow("straight 10 m, 0.6 m/s: position", "% of distance"),
            DriftRow("spin in place 1.5 rad/s, 2 rev", "% of angle"),
            DriftRow("spin in place 3 rad/s, 2 rev", "% of angle"),
            DriftRow("lane change (2 x 90 deg + hop)", "deg each"),
            DriftRow("UMBmark 4 m square: Emax,syst", "mm"),
        ]
        distance = 10.0 if not quick else 4.0
        for variant in variants:
            runs = seeds if variant == "robot" else seeds[:1]
            for seed in runs:
                env = make(long_hall, variant)
                revs = 2.0 if not quick else 0.5
                vals = [
                    *straight(env, seed, 0.35, distance),
                    *straight(env, seed, 0.6, distance),
                    spin(env, seed, 1.5, revs),
                    spin(env, seed, 3.0, revs),
                    lane_change(env, seed),
                ]
                env.close()
                env = make(square_hall, variant)
                # Borenstein & Feng drive each way five times; the episode seed fixes the
                # calibration, so repeats differ only by the start noise (none here): once
                cw, ccw = [umbmark(env, seed, True)], [umbmark(env, seed, False)]
                env.close()
                emax = 1000.0 * max(np.hypot(*np.mean(cw, 0)), np.hypot(*np.mean(ccw, 0)))
                vals.append(emax)
                for row, v in zip(rows, vals, strict=True):
                    row.values.setdefault(variant, []).append(v)
    out.append(
        "| open floor, no contact | unit | contact model before issue 12, perfect "
        "calibration | current model, perfect calibration | current robot, calibration "
        f"residuals (median of {len(seeds)} seeds) |"
    )
    out.append("|---|---|---|---|---|")
    for row in rows:
        cells = [f"{statistics.median(row.values[v]):.3f}" for v in variants]
        out.append(f"| {row.name} | {row.unit} | " + " | ".join(cells) + " |")


def contact_rows(out: list[str]) -> None:
    """Brushing a wall: the robot drives at 5 deg into it for 2.4 m (open loop)."""
    out.append("")
    out.append(
        "| contact: driving into a wall at 5 deg, 2.4 m | heading error (deg) | "
        "position error (m) | bumps felt |"
    )
    out.append("|---|---|---|---|")
    for variant in ("old", "new"):
        env = make("empty_room", variant)
        env.reset(seed=0, options={"start": (1.0, 0.30, -math.radians(5.0))})
        b0 = env.bumps
        run(env, Move(v=0.6, duration=4.0))
        run(env, Move(v=0.0, duration=0.5))
        pos, head = errors(env)
        name = "before issue 12" if variant == "old" else "current"
        out.append(f"| {name} | {math.degrees(abs(head)):.2f} | {pos:.3f} | {env.bumps - b0} |")
        env.close()


def nozzle_off_track(env) -> float:
    """How far (m, + to the robot's left) the wagon's nozzle is off the robot's track."""
    t = env.true_pose
    p = env.data.site_xpos[env._nozzle][:2] - np.array([t.x, t.y])
    return math.cos(t.theta) * p[1] - math.sin(t.theta) * p[0]


def wagon_rows(out: list[str]) -> None:
    """How the towed wagon falls back in line behind the robot: after a U-turn in place, the
    nozzle's distance from the robot's track as it drives on straight (current model, perfect
    calibration). It sets how close to a wall the nozzle gets on a run that begins turning."""
    env = make("empty_room", "new")
    env.reset(seed=0, options={"start": (1.0, 2.5, 0.0)})
    run(env, Move(v=0.35, duration=3.0 / 0.35))
    run(env, Move(v=0.0, duration=0.5))
    offsets = [nozzle_off_track(env)]
    run(env, Turn(omega=1.5, duration=math.pi / 1.5))
    run(env, Move(v=0.0, duration=0.5))
    offsets.append(nozzle_off_track(env))
    for _ in range(3):
        run(env, Move(v=0.35, duration=1.0 / 0.35))
        offsets.append(nozzle_off_track(env))
    env.close()
    out.append("")
    out.append(
        "| towed wagon, nozzle off the robot's track (m) | after 3 m straight | after a U-turn "
        "in place | then 1 m on | 2 m on | 3 m on |"
    )
    out.append("|---|---|---|---|---|---|")
    out.append("| current model | " + " | ".join(f"{abs(v):.3f}" for v in offsets) + " |")


# ----------------------------------------------------------------------------- coverage
@dataclass
class CoverageRun:
    room: str
    obstacles: int
    seed: int
    t_star: float
    free_area: float
    reachable: float
    times: list[float]
    curve: list[float]
    at_limit: float
    at_limit_of_reachable: float
    final: float
    end_time: float
    status: str
    outcome: str | None
    rehomes: int
    missed_docks: int
    travelled: float
    bumps: int
    wall: float
    wall_fixes: int = 0
    #: m² of reachable floor not swept at 1.5 T*, per (band, beside) of `missed_floor`
    missed: dict[tuple[str, str], float] = field(default_factory=dict)
    #: (what the robot was doing, heading kick in deg) per bump (`BumpKicks`), and the std dev
    #: (rad) the pose uncertainty adds per bump
    kicks: list[tuple[str, float]] = field(default_factory=list)
    bump_heading: float = 0.0
    #: (what the robot was doing, m to the truth as placed, from the true pose, the wagon's
    #: swing in rad) per bump mark
    marks: list[tuple[str, float, float, float]] = field(default_factory=list)

    @property
    def t90(self) -> float | None:
        for t, c in zip(self.times, self.curve, strict=True):
            if c >= 0.9:
                return t
        return None


#: Distance bands (m, from a cell's centre to the nearest wall or furniture surface) for where
#: the missed floor lies. The first is the grid row along a wall (centres 7.5 cm off it).
BANDS = ((0.05, 0.1), (0.1, 0.15), (0.15, 0.25), (0.25, 0.5), (0.5, math.inf))


def missed_floor(env) -> dict[tuple[str, str], float]:
    """Where the reachable floor not yet swept lies: m² per distance band (`BANDS`) from the
    nearest surface, split by what that surface is (a room wall, or furniture and boxes).
    Distances are measured on the true free floor with the room's border as a wall."""
    cov = env.coverage
    res = cov.resolution
    free = cov.free
    missed = free & env.reachable & ~cov.cleaned
    ny, nx = free.shape
    truth = OccupancyGrid(~free, res, cov.origin)  # the grid's edge counts as a wall
    surface = truth.clearance() - 0.5 * res
    cx = (np.arange(nx) + 0.5) * res
    cy = (np.arange(ny) + 0.5) * res
    to_wall = np.minimum(
        np.minimum(cx, nx * res - cx)[None, :], np.minimum(cy, ny * res - cy)[:, None]
    ) - 0.5 * res
    beside_wall = to_wall <= surface + 1e-9
    out = {}
    for lo, hi in BANDS:
        band = missed & (surface > lo - 1e-9) & (surface < hi - 1e-9)
        key = f"{lo:.2f}–{hi:.2f}" if math.isfinite(hi) else f"> {lo:.2f}"
        out[(key, "wall")] = float((band & beside_wall).sum()) * res * res
        out[(key, "furniture or a box")] = float((band & ~beside_wall).sum()) * res * res
    return out


#: What the robot was doing when it bumped (the coverage controller's phase), as reported.
DOING = {
    "sweep": "sweeping",
    "drive": "driving between passes",
    "turn": "turning in place",
    "uturn": "turning in place",
    "rest": "turning in place",
    "settle": "turning in place",
    "reverse": "reversing",
    "touch": "crawling into a wall (a fix)",
}
#: The rows of the bump tables: each of `DOING`, any other phase, and all of them.
DOING_ROWS = (*dict.fromkeys(DOING.values()), "other", "all")


def doing(env) -> str:
    """What the robot is doing now (`DOING`), from the coverage controller's phase."""
    return DOING.get(getattr(env._controller, "phase", ""), "other")


class BumpKicks:
    """The heading error each bump adds to the odometry (slip under contact, which the
    encoders do not see): the odometry's heading error `AFTER` s after a step with a bump,
    less the error just before it, by what the robot was doing. Dropped where a wall fix or a
    trip to the dock (re-zeroed or missed) came in between. The model adds `bump_heading` of
    std dev per bump (`PoseUncertainty.bump`)."""

    AFTER = 1.0

    def __init__(self, env) -> None:
        self.env = env
        self.kicks: list[tuple[str, float]] = []
        #: bumps still to be measured: (until, error before, group, `_fixes` then)
        self._open: list[tuple[float, float, str, int]] = []

    def _error(self) -> float:
        return math.degrees(wrap(self.env.odometry_pose.theta - self.env.true_pose.theta))

    def _fixes(self, info) -> int:
        """Wall fixes and trips to the dock so far."""
        return info["wall_fixes"] + info["rehomes"] + info["missed_docks"]

    def step(self, action):
        """`env.step(action)`, recording the kicks of the bumps in it."""
        env = self.env
        group = doing(env)
        before, bumps = self._error(), env.bumps
        result = env.step(action)
        info = result[-1]
        fixes = self._fixes(info)
        if env.bumps != bumps:
            self._open.append((env.time + self.AFTER, before, group, fixes))
        still = []
        for until, e0, g, f in self._open:
            if f != fixes:
                continue  # re-zeroed in between: not the bump's
            if env.time >= until - 1e-9:
                self.kicks.append((g, self._error() - e0))
            else:
                still.append((until, e0, g, f))
        self._open = still
        return result


class BumpMarks:
    """Where the bump marks a run puts on its map land against the truth: for each new mark
    (`Navigator.add_bump`: a disc `bump_radius` m beyond the chassis' front, the contact
    taken for straight ahead), the distance from its centre to the nearest true surface (a
    mark centred on what was hit reads 0), as placed (from the odometry pose) and as it would
    lie placed from the true pose (the straight-ahead assumption alone), by what the robot was
    doing and by how far its wagon was swung out (`SWING_ROWS`: the hitch angle on the
    controller's trailer model)."""

    def __init__(self, env) -> None:
        self.env = env
        self.nav = env._controller.nav
        self.belief = env._controller.belief  # its trailer model: the wagon's swing
        self._add = self.nav.add_bump
        self.nav.add_bump = self._logged  # the bench's probe; the run is the same
        #: (group, mark x, y, the same re-placed from the true pose x, y, wagon swing in rad)
        self.placed: list[tuple[str, float, float, float, float, float]] = []

    def _logged(self, x: float, y: float, robot: tuple[float, float] | None = None) -> bool:
        new = self._add(x, y, robot)
        if new:
            o, t = self.env.odometry_pose, self.env.true_pose
            dx, dy, d = x - o.x, y - o.y, t.theta - o.theta
            tx = t.x + math.cos(d) * dx - math.sin(d) * dy
            ty = t.y + math.sin(d) * dx + math.cos(d) * dy
            phi = self.belief.phi  # None until the wagon was first seen
            swing = 0.0 if phi is None else abs(wrap(o.theta - phi))
            self.placed.append((doing(self.env), x, y, tx, ty, swing))
        return new

    def distances(self) -> list[tuple[str, float, float, float]]:
        """(group, distance as placed, distance placed from the true pose (m), wagon swing
        (rad)) per mark."""
        cov = self.env.coverage
        truth = OccupancyGrid(~cov.free, cov.resolution, cov.origin)
        clear = truth.clearance()

        def at(x: float, y: float) -> float:
            r, c = truth.world_to_cell(x, y)
            ny, nx = clear.shape
            return float(clear[min(max(r, 0), ny - 1), min(max(c, 0), nx - 1)])

        return [(g, at(x, y), at(tx, ty), swing) for g, x, y, tx, ty, swing in self.placed]


def coverage_run(
    room: str,
    obstacles: int,
    seed: int,
    horizon: float,
    out_dir: Path | None,
    map_name: str | None,
    self_calibrate: bool = True,
    wall_fixes: bool = True,
    u_turns: bool = False,
) -> CoverageRun:
    env = gym.make(
        "cye/Vacuum-v0",
        room=room,
        max_episode_steps=None,
        self_calibrate=self_calibrate,
        wall_fixes=wall_fixes,
        u_turns=u_turns,
    ).unwrapped
    obs, info = env.reset(seed=seed, options={"random_obstacles": obstacles})
    t_star = ideal_time(info["free_area"])
    limit = 1.5 * t_star
    start = time.perf_counter()
    env.step(Vacuum(on=True))
    w, h = env.world.room.size
    obs, _, _, _, info = env.step(AreaCoverage(x0=0.0, y0=0.0, x1=w, y1=h))
    times, curve = [0.0], [0.0]
    at_limit = at_reach = None
    kicks, marks = BumpKicks(env), BumpMarks(env)
    while obs["status"] == 1 and env.time < horizon * t_star:
        obs, _, _, _, info = kicks.step(Continue())
        if env.time - times[-1] >= 5.0 - 1e-9:
            times.append(env.time)
            curve.append(info["coverage"])
        if at_limit is None and env.time >= limit:
            at_limit, at_reach = info["coverage"], info["coverage_of_reachable"]
            missed = missed_floor(env)
    times.append(env.time)
    curve.append(info["coverage"])
    if at_limit is None:  # it ended before 1.5 T*
        at_limit, at_reach = info["coverage"], info["coverage_of_reachable"]
        missed = missed_floor(env)
    traj = np.array(env.true_trajectory)
    travelled = float(np.hypot(*np.diff(traj[:, :2], axis=0).T).sum())
    if out_dir is not None and map_name is not None:
        save_map_png(env, out_dir / map_name, scale=3)
    prim = info["primitive"]
    result = CoverageRun(
        room,
        obstacles,
        seed,
        t_star,
        info["free_area"],
        info["reachable_fraction"],
        times,
        curve,
        at_limit,
        at_reach,
        info["coverage"],
        env.time,
        prim["status"],
        prim.get("outcome"),
        info["rehomes"],
        info["missed_docks"],
        travelled,
        env.bumps,
        time.perf_counter() - start,
        info["wall_fixes"],
        missed,
        kicks.kicks,
        env.pose_uncertainty.bump_heading,
        marks.distances(),
    )
    env.close()
    return result


def plot(runs: list[CoverageRun], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = sorted({(r.room, r.obstacles) for r in runs})
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.6), squeeze=False)
    for ax, (room, n) in zip(axes[0], cases, strict=True):
        rs = [r for r in runs if (r.room, r.obstacles) == (room, n)]
        t_star = statistics.fmean(r.t_star for r in rs)
        for r in rs:
            ax.plot(np.array(r.times) / 60, 100 * np.array(r.curve), lw=1, label=f"seed {r.seed}")
        tt = np.linspace(0, max(max(r.times) for r in rs), 50)
        ax.plot(tt / 60, 100 * np.minimum(1, tt / t_star), "k--", lw=1, label="ideal (T*)")
        ax.axvline(1.5 * t_star / 60, color="grey", lw=0.8, ls=":")
        ax.axhline(90, color="grey", lw=0.8, ls=":")
        ax.set_title(f"{room}, {n} obstacles", fontsize=9)
        ax.set_xlabel("sim time (min)")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("free floor cleaned (%)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def coverage_table(
    seeds: list[int],
    rooms: tuple[str, ...],
    obstacles: tuple[int, ...],
    horizon: float,
    out_dir: Path | None,
    out: list[str],
) -> list[CoverageRun]:
    runs = []
    for room in rooms:
        for n in obstacles:
            for k, seed in enumerate(seeds):
                name = f"coverage_map_{room}_{n}obs.png" if k == 0 else None
                runs.append(coverage_run(room, n, seed, horizon, out_dir, name))
    out.append(
        "| room | obstacles | seed | free m² | reachable | T* (s) | at 1.5 T* | "
        "of the reachable | time to 90 % | final (time) | status | re-homings | missed docks | "
        "travelled (m) | per 100 m | bumps | wall (s) |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        t90 = f"{r.t90:.0f} s ({r.t90 / r.t_star:.2f} T*)" if r.t90 is not None else "—"
        status = r.status if r.outcome is None else f"{r.status} ({r.outcome})"
        per100 = 100.0 * r.rehomes / max(r.travelled, 1e-9)
        out.append(
            f"| {r.room} | {r.obstacles} | {r.seed} | {r.free_area:.2f} | "
            f"{100 * r.reachable:.1f} % | {r.t_star:.0f} | **{100 * r.at_limit:.1f} %** | "
            f"{100 * r.at_limit_of_reachable:.1f} % | {t90} | "
            f"{100 * r.final:.1f} % ({r.end_time:.0f} s) | {status} | {r.rehomes} | "
            f"{r.missed_docks} | {r.travelled:.0f} | {per100:.2f} | {r.bumps} | {r.wall:.0f} |"
        )
    return runs


def missed_rows(runs: list[CoverageRun], out: list[str]) -> None:
    """Mean m² per run of reachable floor not swept at 1.5 T*, by distance from the nearest
    surface and what it is, per room (`missed_floor`)."""
    keys = list(runs[0].missed)
    bands = list(dict.fromkeys(band for band, _ in keys))
    out.append(
        "| room | beside | " + " | ".join(f"{b} m" for b in bands) + " | all (m² per run) |"
    )
    out.append("|---|---|" + "---|" * (len(bands) + 1))
    for room in dict.fromkeys(r.room for r in runs):
        rs = [r for r in runs if r.room == room]
        for beside in ("wall", "furniture or a box"):
            means = [statistics.fmean(r.missed[(b, beside)] for r in rs) for b in bands]
            cells = " | ".join(f"{m:.2f}" for m in means)
            out.append(f"| {room} | {beside} | {cells} | {sum(means):.2f} |")


def kick_rows(runs: list[CoverageRun], out: list[str]) -> None:
    """The heading kicks at bumps over all the runs (`BumpKicks`), by what the robot was doing,
    beside the std dev the pose uncertainty adds per bump."""
    out.append(
        "| bumped while | contacts | RMS kick (deg) | median abs | 90th percentile | largest | "
        "model's std dev per bump (deg) |"
    )
    out.append("|---|---|---|---|---|---|---|")
    for group in DOING_ROWS:
        k = np.array([k for r in runs for g, k in r.kicks if group in ("all", g)])
        if not len(k):
            continue
        a = np.abs(k)
        out.append(
            f"| {group} | {len(k)} | {math.sqrt(float(np.mean(k**2))):.2f} | "
            f"{np.median(a):.2f} | {np.percentile(a, 90):.2f} | {a.max():.2f} | "
            f"{math.degrees(runs[0].bump_heading):.2f} |"
        )


#: The rows of the mark table by the wagon's swing (rad: the hitch angle) when the mark was put
#: down: (label, from, to). Past about 1.5 rad the wagon is jackknifed, and driving on drags
#: it sideways, which the bumper feels as a bump ahead.
SWING_ROWS = (
    ("under 0.5 rad", 0.0, 0.5),
    ("0.5 to 1.5 rad", 0.5, 1.5),
    ("over 1.5 rad (jackknifed)", 1.5, math.inf),
)


def mark_rows(runs: list[CoverageRun], out: list[str]) -> None:
    """Where the bump marks landed (`BumpMarks`), over all the runs: by what the robot was
    doing when it put them down, and by how far its wagon was swung out."""
    head = (
        " | marks | median m off anything real | 90th percentile | more than 0.15 m off | "
        "placed from the true pose: median | more than 0.15 m off |"
    )
    marks = [m for r in runs for m in r.marks]
    out.append("| marked while" + head)
    out.append("|---|---|---|---|---|---|---|")
    for group in DOING_ROWS:
        _mark_row(group, [m for m in marks if group in ("all", m[0])], out)
    out.append("")
    out.append("| wagon swung out" + head)
    out.append("|---|---|---|---|---|---|---|")
    for label, lo, hi in SWING_ROWS:
        _mark_row(label, [m for m in marks if lo <= m[3] < hi], out)


def _mark_row(label: str, rows: list[tuple[str, float, float, float]], out: list[str]) -> None:
    """One row of `mark_rows` (none for no marks)."""
    if not rows:
        return
    placed = np.array([m[1] for m in rows])
    true = np.array([m[2] for m in rows])
    out.append(
        f"| {label} | {len(rows)} | {np.median(placed):.2f} | "
        f"{np.percentile(placed, 90):.2f} | {100 * np.mean(placed > 0.15):.0f} % | "
        f"{np.median(true):.2f} | {100 * np.mean(true > 0.15):.0f} % |"
    )


def per_100m(runs: list[CoverageRun]) -> float:
    """Re-homings per 100 m travelled, over all the runs together."""
    return 100.0 * sum(r.rehomes for r in runs) / max(sum(r.travelled for r in runs), 1e-9)


def self_calibration_rows(runs: list[CoverageRun], horizon: float, out: list[str]) -> None:
    """The obstacle-free runs again with the odometry's self-calibration at the dock off: how
    often the robot re-homes, and what it cleans, side by side."""
    on = [r for r in runs if r.obstacles == 0]
    off = [coverage_run(r.room, 0, r.seed, horizon, None, None, False) for r in on]
    out.append("| self-calibration at the dock | runs | re-homings per 100 m | mean at 1.5 T* |")
    out.append("|---|---|---|---|")
    for name, rs in (("off", off), ("on (default)", on)):
        mean = statistics.fmean(r.at_limit for r in rs)
        out.append(f"| {name} | {len(rs)} | {per_100m(rs):.2f} | {100 * mean:.1f} % |")
    ratio = per_100m(on) / max(per_100m(off), 1e-9)
    out.append(f"Re-homings with self-calibration / without: **{ratio:.2f}**.")


def wall_fix_rows(runs: list[CoverageRun], horizon: float, out: list[str]) -> None:
    """The same runs again without wall fixes (the env's `wall_fixes`, the Cye's checkpoints,
    with the wall runs that need them): coverage, re-homings and missed docks side by side."""
    on = runs
    off = [
        coverage_run(r.room, r.obstacles, r.seed, horizon, None, None, wall_fixes=False)
        for r in on
    ]
    out.append(
        "| wall fixes | runs | mean at 1.5 T* | of the reachable | re-homings per 100 m | "
        "missed docks | wall fixes |"
    )
    out.append("|---|---|---|---|---|---|---|")
    for name, rs in (("off", off), ("on (default)", on)):
        mean = statistics.fmean(r.at_limit for r in rs)
        reach = statistics.fmean(r.at_limit_of_reachable for r in rs)
        out.append(
            f"| {name} | {len(rs)} | {100 * mean:.1f} % | {100 * reach:.1f} % | "
            f"{per_100m(rs):.2f} | {sum(r.missed_docks for r in rs)} | "
            f"{sum(r.wall_fixes for r in rs)} |"
        )
    ratio = statistics.fmean(r.at_limit for r in on) / statistics.fmean(r.at_limit for r in off)
    out.append(f"Coverage at 1.5 T* with wall fixes / without: **{ratio:.2f}**.")


def u_turn_rows(runs: list[CoverageRun], horizon: float, out: list[str]) -> None:
    """The same runs again with lane changes in one turn (the env's `u_turns`): coverage per
    case, re-homings and the runs that gave up (partial) before 1.5 T*, side by side."""
    off = runs
    on = [
        coverage_run(r.room, r.obstacles, r.seed, horizon, None, None, u_turns=True)
        for r in off
    ]
    cases = list(dict.fromkeys((r.room, r.obstacles) for r in off))
    out.append(
        "| lane changes | runs | "
        + " | ".join(f"{room}, {n} obstacles" for room, n in cases)
        + " | mean at 1.5 T* | re-homings per 100 m | gave up before 1.5 T* |"
    )
    out.append("|---|---|" + "---|" * (len(cases) + 3))
    for name, rs in (("two turns in place and a hop (default)", off), ("one turn", on)):
        per_case = [
            statistics.fmean(r.at_limit for r in rs if (r.room, r.obstacles) == case)
            for case in cases
        ]
        early = sum(r.status == "failed" and r.end_time < 1.5 * r.t_star for r in rs)
        out.append(
            f"| {name} | {len(rs)} | "
            + " | ".join(f"{100 * m:.1f} %" for m in per_case)
            + f" | {100 * statistics.fmean(r.at_limit for r in rs):.1f} % | "
            f"{per_100m(rs):.2f} | {early} |"
        )
    ratio = statistics.fmean(r.at_limit for r in on) / statistics.fmean(r.at_limit for r in off)
    out.append(f"Coverage at 1.5 T* with lane changes in one turn / without: **{ratio:.2f}**.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: one seed, short runs")
    parser.add_argument("--seeds", type=int, nargs="+", default=None)
    parser.add_argument("--rooms", nargs="+", default=list(ROOMS))
    parser.add_argument("--obstacles", type=int, nargs="+", default=[0, 3])
    parser.add_argument("--horizon", type=float, default=2.0, help="run up to this x T*")
    parser.add_argument("--out", type=Path, default=Path("docs/results"))
    parser.add_argument("--markdown", action="store_true", help="(output is Markdown anyway)")
    parser.add_argument("--skip-drift", action="store_true")
    args = parser.parse_args()
    seeds = args.seeds or ([0] if args.quick else list(range(6)))
    t0 = time.perf_counter()
    out: list[str] = []
    rate = mj_step_rate(0.5 if args.quick else 2.0)
    out.append(
        f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, MuJoCo {mujoco.__version__}. Calibration: raw "
        f"`mj_step` of the robot's model **{rate:,.0f} steps/s** (one sim second is "
        f"{1 / 0.004:.0f} steps)."
    )
    out.append("")
    if not args.skip_drift:
        out.append("### Odometry drift")
        out.append("")
        drift_table(seeds, args.quick, out)
        contact_rows(out)
        wagon_rows(out)
        out.append("")
    out.append("### Whole-room AreaCoverage")
    out.append("")
    rooms = tuple(args.rooms[:1]) if args.quick else tuple(args.rooms)
    obstacles = tuple(args.obstacles[:1]) if args.quick else tuple(args.obstacles)
    horizon = 0.5 if args.quick else args.horizon
    out_dir = None if args.quick else args.out
    runs = coverage_table(seeds, rooms, obstacles, horizon, out_dir, out)
    if not args.quick:
        plot(runs, args.out / "coverage_vs_time.png")
        out.append("")
        out.append(
            f"Plot: {args.out / 'coverage_vs_time.png'}; maps: "
            f"{args.out}/coverage_map_<room>_<n>obs.png (first seed of each case)."
        )
        ok = sum(r.at_limit >= 0.9 for r in runs)
        out.append(f"Goal >= 90 % within 1.5 T*: {ok} of {len(runs)} runs.")
        mean = statistics.fmean(r.at_limit for r in runs)
        reach = statistics.fmean(r.at_limit_of_reachable for r in runs)
        near = sum(r.at_limit_of_reachable >= 0.9 for r in runs)
        out.append(
            f"Mean at 1.5 T*: {100 * mean:.1f} % of the free floor, {100 * reach:.1f} % of what "
            f"the nozzle can reach; >= 90 % of the reachable floor: {near} of {len(runs)} runs."
        )
        out.append(f"Re-homings per 100 m over all runs: {per_100m(runs):.2f} (goal <= ~1).")
        missed = sum(r.missed_docks for r in runs)
        trips = missed + sum(r.rehomes for r in runs)
        out.append(
            f"Trips to the dock it missed (its pose off by more than the dock takes): "
            f"{missed} of {trips}."
        )
        out.append("")
        out.append("#### Where the missed floor lies (reachable, not swept at 1.5 T*)")
        out.append("")
        missed_rows(runs, out)
        out.append("")
        out.append("#### Heading kicks at bumps (slip under contact, unseen by the encoders)")
        out.append("")
        kick_rows(runs, out)
        out.append("")
        out.append("#### Where bump marks land (the contact taken for straight ahead)")
        out.append("")
        mark_rows(runs, out)
        out.append("")
        out.append("### Wall fixes (the Cye's checkpoints)")
        out.append("")
        wall_fix_rows(runs, horizon, out)
        if 0 in obstacles:
            out.append("")
            out.append("### Self-calibration of the odometry at the dock")
            out.append("")
            self_calibration_rows(runs, horizon, out)
        out.append("")
        out.append("### Lane changes in one turn (`u_turns`)")
        out.append("")
        u_turn_rows(runs, horizon, out)
    wall = time.perf_counter() - t0
    out.append(f"Wall time {wall:.0f} s (calibration {rate:,.0f} mj_step/s).")
    print("\n".join(out))


if __name__ == "__main__":
    main()
