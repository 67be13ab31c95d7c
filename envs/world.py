"""Builds the MuJoCo world: the Cye (assets/cye.xml) inside a furnished room (assets/rooms/*.json).

The room file is data: walls are derived from its size, furniture is a list of boxes, cylinders
and chairs. Obstacles that are *not* on the robot's known map (the paper's scenario 1) live in a
fixed number of mocap "slots" parked outside the room; `place_unknown_obstacles` moves and
resizes them (at reset, or mid-episode through `CyeEnv.set_obstacles`) without recompiling.
The known 2-D occupancy map is derived from the compiled model's geoms (`known_occupancy`),
never written by hand.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from cye.envs.occupancy import OccupancyGrid
from cye.errors import CyeError

#: Robot facts used by the controllers (see assets/cye.xml and DESIGN.md).
WHEEL_RADIUS = 0.065
WHEEL_BASE = 0.394
#: The wheel radius and base dead reckoning uses, calibrated as on a real robot (a measured
#: straight run and spins in place, the scale part of UMBmark). The treads touch the floor in
#: the wheels' mid-planes (assets/cye.xml), so a wheel rolls its nominal 0.0650 m per radian
#: (0.06498-0.06504 at 0.35-0.91 m/s); spins at 0.5-3 rad/s turn as on a 0.3940-0.3949 m base,
#: the towed wagon's drag making the wheels creep a little. Per-episode calibration residuals
#: on top are `Odometry.calibrate`'s; bench/coverage.py prints the drift that is left.
ODOMETRY_WHEEL_RADIUS = WHEEL_RADIUS
ODOMETRY_WHEEL_BASE = 0.3942
TOP_SPEED = 0.91  # m/s
MAX_WHEEL_SPEED = TOP_SPEED / WHEEL_RADIUS  # rad/s
ROBOT_HEIGHT = 0.145  # top of the lid; furniture above this is driven under
HALF_WIDTH = 0.205
NOZZLE_OFFSET = 0.125 + 0.265  # from the axle centre back to the nozzle, along the wagon

UNKNOWN_SLOT_PREFIX = "unknown_obstacle_"
#: Half extents (m) of the robot's outline in its frame, chassis and tyres: range beams start
#: on it, so a reading is the free distance from the robot's edge.
BEAM_OUTLINE = (0.13, 0.215)
PARKED_Z = -2.0  # unused slots wait below the floor, out of every contact


#: The longest room side (m) a room file may ask for: a whole house floor. The known map has
#: a cell per 5 cm, so such a room is 1000 x 1000 cells (a few tens of MB with the planner's
#: and the coverage grid's arrays); a 1e5 m room would ask for terabytes.
MAX_ROOM_SIDE = 50.0
#: The shortest room side (m): the robot and its wagon must fit and turn.
MIN_ROOM_SIDE = 0.5
#: The dock's centre keeps at least this far (m) from the walls: the robot's half-width.
DOCK_WALL_MARGIN = 0.205
_ROOM_KEYS = {"name", "description", "size", "dock", "furniture", "wall_height", "wall_thickness"}
_FURNITURE_KEYS = {
    "box": ({"name", "type", "pos", "size"}, {"rgba", "yaw"}, 3, 3),
    "cylinder": ({"name", "type", "pos", "size"}, {"rgba"}, 3, 2),
    "chair": ({"name", "type", "pos"}, {"rgba", "yaw"}, 2, 0),
}
_RESERVED_NAMES = {"wall_south", "wall_north", "wall_west", "wall_east", "dock", "floor"}


class RoomError(CyeError, ValueError):
    """A room file that cannot be used: the message names the file, the field and the bound;
    `source` (the file or bundled name) and `field` (e.g. ``"dock.x"``, ``"furniture[2].size"``,
    ``"the file"`` for its top level; None when it cannot be read or parsed) say it as data."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        super().__init__(message)
        self.source, self.field = source, field


class _RoomReader:
    """Checks one room file's fields, naming `source` and the field in every error."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, why: str) -> RoomError:
        return RoomError(f"room {self.source}: {field} {why}", source=self.source, field=field)

    def number(self, field: str, value: object, low: float, high: float) -> float:
        bad = isinstance(value, bool) or not isinstance(value, int | float)
        x = math.nan if bad else float(value)  # type: ignore[arg-type]
        if not (math.isfinite(x) and low <= x <= high):
            raise self.fail(field, f"must be a finite number in [{low:g}, {high:g}], got {value!r}")
        return x

    def numbers(self, field: str, value: object, n: int, low: float, high: float) -> list[float]:
        if not isinstance(value, list | tuple) or len(value) != n:
            raise self.fail(field, f"must be a list of {n} numbers, got {value!r}")
        return [self.number(f"{field}[{i}]", v, low, high) for i, v in enumerate(value)]

    def keys(self, field: str, value: object, required: set[str], optional: set[str]) -> dict:
        if not isinstance(value, dict):
            raise self.fail(field, f"must be an object, got {type(value).__name__}")
        missing, unknown = required - set(value), set(value) - required - optional
        if missing:
            raise self.fail(field, f"lacks {sorted(missing)}")
        if unknown:
            known = sorted(required | optional)
            unknown_names = sorted(map(str, unknown))
            raise self.fail(field, f"has unknown key(s) {unknown_names}; known: {known}")
        return value

    def text(self, field: str, value: object) -> str:
        if not isinstance(value, str):
            raise self.fail(field, f"must be a string, got {value!r}")
        return value


@dataclass(frozen=True)
class Room:
    """A room file: interior size (m), dock pose and furniture (see assets/rooms/).

    Every field is checked on load (`from_dict`), so a bad file is a `RoomError` naming the
    file, the field and the bound, never a MuJoCo warning or a robot somewhere else: sides in
    [`MIN_ROOM_SIDE`, `MAX_ROOM_SIDE`] m, the dock at least `DOCK_WALL_MARGIN` m inside the
    walls, finite numbers everywhere, furniture entries with the keys of their type (box:
    pos [x, y, z] and size [half x, half y, half z]; cylinder: pos and size [radius, half
    height]; chair: pos [x, y]; optional rgba and yaw), unique names, centres inside the room.
    """

    name: str
    size: tuple[float, float]
    dock: tuple[float, float, float]
    furniture: tuple[dict[str, Any], ...] = ()
    wall_height: float = 0.6
    wall_thickness: float = 0.1
    description: str = ""

    @classmethod
    def from_dict(cls, data: object, source: str = "file") -> Room:
        """Validate and build a Room from its JSON dict; errors name `source` and the field."""
        r = _RoomReader(source)
        data = r.keys("the file", data, {"size", "dock"}, _ROOM_KEYS - {"size", "dock"})
        w, h = r.numbers("size", data["size"], 2, MIN_ROOM_SIDE, MAX_ROOM_SIDE)
        dock = r.keys("dock", data["dock"], {"x", "y"}, {"theta"})
        m = DOCK_WALL_MARGIN
        dock_pose = (
            r.number("dock.x", dock["x"], m, w - m),
            r.number("dock.y", dock["y"], m, h - m),
            r.number("dock.theta", dock.get("theta", 0.0), -4 * math.pi, 4 * math.pi),
        )
        wall_height = r.number("wall_height", data.get("wall_height", 0.6), 0.2, 10.0)
        wall_thickness = r.number("wall_thickness", data.get("wall_thickness", 0.1), 0.01, 2.0)
        raw = data.get("furniture", [])
        if not isinstance(raw, list):
            raise r.fail("furniture", f"must be a list, got {type(raw).__name__}")
        furniture, names = [], set()
        for i, item in enumerate(raw):
            furniture.append(cls._furniture(r, f"furniture[{i}]", item, (w, h), names))
        return cls(
            name=r.text("name", data.get("name", "room")),
            size=(w, h),
            dock=dock_pose,
            furniture=tuple(furniture),
            wall_height=wall_height,
            wall_thickness=wall_thickness,
            description=r.text("description", data.get("description", "")),
        )

    @staticmethod
    def _furniture(
        r: _RoomReader, field: str, item: object, room: tuple[float, float], names: set[str]
    ) -> dict[str, Any]:
        kind = item.get("type") if isinstance(item, dict) else None
        if kind not in _FURNITURE_KEYS:
            raise r.fail(f"{field}.type", f"must be one of {sorted(_FURNITURE_KEYS)}, got {kind!r}")
        required, optional, n_pos, n_size = _FURNITURE_KEYS[kind]
        item = r.keys(field, item, required, optional)
        name = r.text(f"{field}.name", item["name"])
        if not name or name in names or name in _RESERVED_NAMES or name.startswith(
            UNKNOWN_SLOT_PREFIX
        ):
            raise r.fail(f"{field}.name", f"must be a new, non-empty name, got {name!r}")
        names.add(name)
        w, h = room
        side = max(w, h)
        pos = r.numbers(f"{field}.pos", item["pos"], n_pos, -side, side)
        r.number(f"{field}.pos[0]", pos[0], 0.0, w)  # the centre is inside the room
        r.number(f"{field}.pos[1]", pos[1], 0.0, h)
        out: dict[str, Any] = {"name": name, "type": kind, "pos": pos}
        if n_size:
            out["size"] = r.numbers(f"{field}.size", item["size"], n_size, 1e-3, side)
        if "yaw" in item:
            out["yaw"] = r.number(f"{field}.yaw", item["yaw"], -4 * math.pi, 4 * math.pi)
        if "rgba" in item:
            out["rgba"] = r.numbers(f"{field}.rgba", item["rgba"], 4, 0.0, 1.0)
        return out

    @classmethod
    def load(cls, name_or_path: str | Path) -> Room:
        """Load a bundled room by name (``"living_room"``) or a room JSON file by path; a
        missing, unreadable or invalid file is a `RoomError` naming it."""
        path = Path(name_or_path)
        if path.suffix != ".json":
            bundled = resources.files("cye.assets") / "rooms" / f"{name_or_path}.json"
            if not bundled.is_file():
                raise RoomError(f"unknown room {name_or_path!r}; bundled rooms: {bundled_rooms()}")
            return cls.from_dict(json.loads(bundled.read_text()), f"{name_or_path!r}")
        try:
            raw = path.read_bytes()
        except OSError as err:
            raise RoomError(
                f"room file {str(path)!r} cannot be read: {err.strerror}", source=repr(str(path))
            ) from None
        try:
            data = json.loads(raw.decode("utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise RoomError(
                f"room file {str(path)!r} is not valid JSON: {err}", source=repr(str(path))
            ) from None
        return cls.from_dict(data, repr(str(path)))


def bundled_rooms() -> list[str]:
    """Names of the rooms shipped in assets/rooms/."""
    folder = resources.files("cye.assets") / "rooms"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


@dataclass
class World:
    """A compiled model plus the ids the env needs, and the room it was built from."""

    model: mujoco.MjModel
    room: Room
    unknown_slots: list[int] = field(default_factory=list)  # mocap ids
    unknown_geoms: list[int] = field(default_factory=list)  # geom ids (one per slot)
    range_sensor_names: list[str] = field(default_factory=list)
    touch_sensor_names: list[str] = field(default_factory=list)

    def body(self, name: str) -> int:
        """Body id by name."""
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)

    def geom(self, name: str) -> int:
        """Geom id by name."""
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name)

    def sensor_adr(self, name: str) -> int:
        """Address of sensor `name` in `data.sensordata`."""
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if sid < 0:
            raise KeyError(f"no sensor named {name!r}")
        return int(self.model.sensor_adr[sid])


def _add_box(
    body: Any, name: str, pos: list[float], size: list[float], rgba: list[float], yaw: float = 0.0
) -> None:
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=pos,
        size=size,
        rgba=rgba,
        euler=[0.0, 0.0, yaw],
    )


def _add_chair(world: Any, item: dict[str, Any]) -> None:
    """A chair: four legs, a seat above the robot's height and a back rest."""
    x, y = (float(v) for v in item["pos"])
    yaw = float(item.get("yaw", 0.0))
    name = item["name"]
    c, s = math.cos(yaw), math.sin(yaw)
    rgba = item.get("rgba", [0.5, 0.35, 0.22, 1])
    for k, (dx, dy) in enumerate(((0.19, 0.19), (0.19, -0.19), (-0.19, 0.19), (-0.19, -0.19))):
        world.add_geom(
            name=f"{name}_leg_{k + 1}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            pos=[x + c * dx - s * dy, y + s * dx + c * dy, 0.22],
            size=[0.02, 0.22],
            rgba=rgba,
        )
    _add_box(world, f"{name}_seat", [x, y, 0.46], [0.22, 0.22, 0.025], rgba, yaw)
    bx, by = x - 0.2 * c, y - 0.2 * s
    _add_box(world, f"{name}_back", [bx, by, 0.7], [0.02, 0.22, 0.22], rgba, yaw)


def build_world(
    room: Room, n_unknown_slots: int = 4, range_sensors: bool = False, n_range_beams: int = 5
) -> World:
    """Compile the Cye inside `room`.

    `range_sensors` adds `n_range_beams` MuJoCo rangefinders fanned over the front half-plane,
    an extension the real Cye lacked (it had only its wheels).
    """
    spec = mujoco.MjSpec.from_file(str(resources.files("cye.assets") / "cye.xml"))
    wb = spec.worldbody
    w, h = room.size
    t, wh = room.wall_thickness, room.wall_height
    wall_rgba = [0.92, 0.9, 0.85, 1]
    for name, pos, size in (
        ("wall_south", [w / 2, -t / 2, wh / 2], [w / 2 + t, t / 2, wh / 2]),
        ("wall_north", [w / 2, h + t / 2, wh / 2], [w / 2 + t, t / 2, wh / 2]),
        ("wall_west", [-t / 2, h / 2, wh / 2], [t / 2, h / 2, wh / 2]),
        ("wall_east", [w + t / 2, h / 2, wh / 2], [t / 2, h / 2, wh / 2]),
    ):
        _add_box(wb, name, pos, size, wall_rgba)
    for item in room.furniture:
        rgba = item.get("rgba", [0.5, 0.4, 0.3, 1])
        if item["type"] == "box":
            _add_box(wb, item["name"], item["pos"], item["size"], rgba, float(item.get("yaw", 0)))
        elif item["type"] == "cylinder":
            wb.add_geom(
                name=item["name"],
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                pos=item["pos"],
                size=item["size"],
                rgba=rgba,
            )
        else:
            _add_chair(wb, item)

    # The dock: a flat visual plate (no collision) where GoHome ends.
    dx, dy, dth = room.dock
    wb.add_geom(
        name="dock",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[dx, dy, 0.002],
        size=[0.3, 0.28, 0.002],
        euler=[0, 0, dth],
        rgba=[0.2, 0.6, 0.9, 0.6],
        contype=0,
        conaffinity=0,
        group=1,
    )

    for k in range(n_unknown_slots):
        body = wb.add_body(
            name=f"{UNKNOWN_SLOT_PREFIX}{k}", mocap=True, pos=[-10.0 - k, -10.0, PARKED_Z]
        )
        body.add_geom(
            name=f"{UNKNOWN_SLOT_PREFIX}{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.15, 0.15, 0.2],
            rgba=[0.85, 0.2, 0.2, 1],
        )

    # Collision sensors, computed by MuJoCo: contacts between the robot (with its wagon) and
    # the walls/furniture (world body), and each unknown-obstacle slot.
    touch = [("touch_room", "world")] + [
        (f"touch_{UNKNOWN_SLOT_PREFIX}{k}", f"{UNKNOWN_SLOT_PREFIX}{k}")
        for k in range(n_unknown_slots)
    ]
    found = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    for name, other in touch:
        spec.add_sensor(
            name=name,
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_XBODY,
            objname="cye",
            reftype=mujoco.mjtObj.mjOBJ_BODY,
            refname=other,
            intprm=[found, 0, 1],
        )

    # frame the whole room (plus a margin) in a 6:5 image at a 60-degree vertical field of view
    half_view = max(h / 2, w / 2 / 1.2) + 0.25
    cam_h = half_view / math.tan(math.radians(30))
    wb.add_camera(name="top", pos=[w / 2, h / 2, cam_h], xyaxes=[1, 0, 0, 0, 1, 0], fovy=60)
    cye = spec.body("cye")
    cye.add_camera(
        name="chase",
        pos=[-1.6, 0, 1.1],
        xyaxes=[0, -1, 0, 0.5, 0, 0.87],
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
        fovy=60,
    )
    wb.add_light(
        name="sun",
        pos=[w / 2, h / 2, 4.0],
        dir=[0, 0, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        diffuse=[0.5, 0.5, 0.5],
        castshadow=False,
    )

    beam_names: list[str] = []
    if range_sensors:
        chassis = spec.body("cye")
        for k, ang in enumerate(np.linspace(-math.pi / 2, math.pi / 2, n_range_beams)):
            name = f"range_{k}"
            # a rangefinder measures along its site's +z axis: point it along `ang` in the
            # plane, from where the beam leaves the robot's outline (chassis and tyres): MuJoCo
            # skips only the site's own body, so a beam starting inside would see the tyres
            c, s_ = math.cos(ang), math.sin(ang)
            r = min(BEAM_OUTLINE[0] / max(abs(c), 1e-9), BEAM_OUTLINE[1] / max(abs(s_), 1e-9))
            chassis.add_site(
                name=name,
                pos=[r * c, r * s_, 0.09],
                zaxis=[math.cos(ang), math.sin(ang), 0.0],
            )
            spec.add_sensor(
                name=name,
                type=mujoco.mjtSensor.mjSENS_RANGEFINDER,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                objname=name,
                cutoff=5.0,
                intprm=[1 << int(mujoco.mjtRayDataField.mjRAYDATA_DIST), 0, 0],
            )
            beam_names.append(name)

    model = spec.compile()
    world = World(
        model=model,
        room=room,
        range_sensor_names=beam_names,
        touch_sensor_names=[name for name, _ in touch],
    )
    for k in range(n_unknown_slots):
        bid = world.body(f"{UNKNOWN_SLOT_PREFIX}{k}")
        world.unknown_slots.append(int(model.body_mocapid[bid]))
        world.unknown_geoms.append(world.geom(f"{UNKNOWN_SLOT_PREFIX}{k}"))
    return world


def known_occupancy(world: World, resolution: float = 0.05) -> OccupancyGrid:
    """Rasterise every collidable world geom that reaches below the robot's height.

    This is the robot's known map (Cye's owner draws it in Map-N-Zap): walls and furniture,
    but not the unknown-obstacle slots. Table tops and chair seats above `ROBOT_HEIGHT` are
    left out, so the robot plans under them, between their legs.
    """
    model = world.model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    w, h = world.room.size
    nx, ny = int(round(w / resolution)), int(round(h / resolution))
    xs = (np.arange(nx) + 0.5) * resolution
    ys = (np.arange(ny) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys)
    occupied = np.zeros((ny, nx), dtype=bool)
    skip = set(world.unknown_geoms)
    robot_root = world.body("cye")
    # a cell is occupied if some of its area is: a wall or box side on a cell edge (the
    # room's walls always are) occupies the cells behind it, not the free ones it touches
    grow = resolution / 2 - 1e-9
    for g in range(model.ngeom):
        if g in skip or model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue
        if model.body_rootid[model.geom_bodyid[g]] == robot_root or model.geom_bodyid[g] != 0:
            continue
        gtype = int(model.geom_type[g])
        if gtype == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        centre, rot, size = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3), model.geom_size[g]
        half_z = size[2] if gtype == mujoco.mjtGeom.mjGEOM_BOX else size[1]
        if centre[2] - half_z > ROBOT_HEIGHT:
            continue  # overhead: driven under
        dx, dy = gx - centre[0], gy - centre[1]
        if gtype == mujoco.mjtGeom.mjGEOM_BOX:
            # express cell centres in the box frame (yaw-only furniture: use the x/y block)
            u = rot[0, 0] * dx + rot[1, 0] * dy
            v = rot[0, 1] * dx + rot[1, 1] * dy
            inside = (np.abs(u) < size[0] + grow) & (np.abs(v) < size[1] + grow)
        elif gtype in (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_SPHERE)):
            inside = dx**2 + dy**2 <= (size[0] + grow * math.sqrt(2)) ** 2
        else:
            raise ValueError(f"known_occupancy: unsupported geom type {gtype} (geom {g})")
        occupied |= inside
    return OccupancyGrid(occupied, resolution, (0.0, 0.0))


def place_unknown_obstacles(
    world: World, data: mujoco.MjData, obstacles: list[tuple[float, float, float, float]]
) -> None:
    """Put boxes (x, y, half_x, half_y) into the unknown-obstacle slots; park the rest.

    Resizing a geom at run time needs its bounding sphere and box updated too, which is what
    MuJoCo's broad phase reads, and its body's bounding box, which its mid-phase reads (a box
    grown past the slot's compiled size was otherwise passed through beyond it).
    """
    if len(obstacles) > len(world.unknown_slots):
        raise ValueError(
            f"at most {len(world.unknown_slots)} unknown obstacles, got {len(obstacles)}"
        )
    model = world.model
    for k, (mocap, geom) in enumerate(zip(world.unknown_slots, world.unknown_geoms, strict=True)):
        if k < len(obstacles):
            x, y, hx, hy = obstacles[k]
            hz = 0.2
            model.geom_size[geom] = (hx, hy, hz)
            model.geom_rbound[geom] = math.sqrt(hx * hx + hy * hy + hz * hz)
            model.geom_aabb[geom] = (0.0, 0.0, 0.0, hx, hy, hz)
            bvh = model.body_bvhadr[model.geom_bodyid[geom]]
            if bvh >= 0:  # the slot's body holds this geom alone, at its origin
                model.bvh_aabb[bvh] = (0.0, 0.0, 0.0, hx, hy, hz)
            data.mocap_pos[mocap] = (x, y, hz)
        else:
            data.mocap_pos[mocap] = (-10.0 - k, -10.0, PARKED_Z)
        data.mocap_quat[mocap] = (1.0, 0.0, 0.0, 0.0)


def robot_geoms(world: World) -> list[int]:
    """Ids of the robot's collidable geoms (chassis, wheels, caster, wagon)."""
    model = world.model
    root = world.body("cye")
    return [
        g
        for g in range(model.ngeom)
        if model.body_rootid[model.geom_bodyid[g]] == root
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def box_overlaps_robot(
    world: World,
    data: mujoco.MjData,
    box: tuple[float, float, float, float],
    margin: float = 0.0,
) -> int | None:
    """The first robot geom whose floor footprint overlaps `box` (x, y, half_x, half_y) grown
    by `margin`, or None. Reads `data.geom_xpos/xmat`, so run `mj_kinematics` first.

    A separating-axis test in the plane between the axis-aligned box and each geom's bounding
    box (`geom_aabb`) projected onto the floor: exact for boxes, a little generous for the
    wheels and caster. Unknown obstacles are 0.4 m tall, so every robot part is in their height.
    """
    model = world.model
    x, y, hx, hy = box
    lo = np.array([x - hx - margin, y - hy - margin])
    hi = np.array([x + hx + margin, y + hy + margin])
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    box_corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
    for g in robot_geoms(world):
        rot = data.geom_xmat[g].reshape(3, 3)
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        corners = (data.geom_xpos[g] + (centre + signs * half) @ rot.T)[:, :2]
        if corners[:, 0].max() < lo[0] or corners[:, 0].min() > hi[0]:
            continue
        if corners[:, 1].max() < lo[1] or corners[:, 1].min() > hi[1]:
            continue
        separated = False
        for axis in rot[:2, :].T:  # the floor projections of the geom's own axes
            if math.hypot(axis[0], axis[1]) < 1e-9:
                continue
            normal = np.array([-axis[1], axis[0]])
            a, b = corners @ normal, box_corners @ normal
            if a.max() < b.min() or a.min() > b.max():
                separated = True
                break
        if not separated:
            return g
    return None
