"""Two data gloves with wrist trackers, as in the paper's demonstration (§4.1): a device model,
a user model and a generator of labelled continuous recordings.

No public CyberGlove recordings are at hand, so this module simulates the hardware the paper
used, per hand:

- a 22-sensor CyberGlove [1]: three flexion sensors per finger (for the thumb: rotation across
  the palm, MCP, IP), four abductions (thumb-index, middle-index, ring-middle, pinky-ring), palm
  arch, wrist pitch (flexion) and wrist yaw (abduction), in the device's own order
  (`SENSOR_NAMES`). Each sensor reports an 8-bit raw value, ``raw = gain * angle + offset``
  (device units per radian), quantised and clipped to 0..255. The *nominal* calibration
  (`NOMINAL_CALIBRATION`) is what the software assumes; every user's true calibration differs
  per sensor in gain and offset (glove fit, hand size), which is the mismatch MLLR corrects
  (§3.1).
- a Polhemus 6-DoF tracker at the wrist: position (m) and orientation (azimuth, elevation, roll,
  rad) of the forearm frame in the world frame (z up, floor at z = 0). A Fastrak updates at
  120 Hz shared over its receivers, i.e. 60 Hz for two: the recording rate here (`RATE`).

One hand's frame is a row of `FRAME_SIZE` = 28 numbers: 22 raw glove values, x, y, z, azimuth,
elevation, roll (`GLOVE`, `POSITION`, `ORIENTATION` slice it).

Frames. World: x, y on the floor, z up. Forearm (tracker) frame: x along the forearm towards the
fingers, z out of the back of the hand, y = z x x (towards the thumb of a right hand held palm
down); its orientation is ``Rz(azimuth) Ry(elevation) Rx(roll)``, so a positive elevation points
the forearm below the horizontal, and a positive roll turns a right palm up (supination; for the
left hand supination is a negative roll). The hand frame follows from the forearm's through wrist
yaw and pitch; a finger flexes about the hand's y axis (towards the palm). `index_ray` is the
forward kinematics of the index finger; the line from its MCP knuckle through its tip is the
"extension of the index finger" whose intersection with the floor gives a Point's position
(§4.1 and [12]).

Vocabulary: Table 1's one-handed gestures `GESTURES` (Point, Waive, Open, Grasp = closed fist,
Turn, Power Grasp, Precision Grasp) and non-gesture movement (`FILLER`) between them; the
two-handed ones are two Points (the corners of an area) and two Grasps (Stop, Table 2's "two
'Closed' fists"), performed by both hands at about the same time.

Users (`UserProfile`, `sample_user`) differ in height, hand size, speed, amplitude, style (their
own version of every hand shape), glove calibration, glove and tracker noise, and where they stand.
`generate_recording` turns a script of `GestureEvent`s (or a random one, `random_script`) into a
`Recording`: time stamps, both hands' frames and the labelled `Segment`s. Randomness comes only
from the `numpy.random.Generator` passed in.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

__all__ = [
    "FILLER",
    "FRAME_SIZE",
    "GESTURES",
    "GLOVE",
    "HANDS",
    "NOMINAL_CALIBRATION",
    "N_SENSORS",
    "ORIENTATION",
    "POSITION",
    "RATE",
    "ROOM",
    "SENSOR_NAMES",
    "GestureEvent",
    "GloveCalibration",
    "Recording",
    "Segment",
    "UserProfile",
    "floor_intersection",
    "generate_recording",
    "index_ray",
    "random_script",
    "rotation",
    "sample_user",
]

Hand = Literal["left", "right"]
HANDS: tuple[Hand, Hand] = ("left", "right")
RATE = 60.0  # Hz: the paper's gesture rate (§4.1)
SENSOR_NAMES: tuple[str, ...] = (
    "thumb_rotation", "thumb_mcp", "thumb_ip", "thumb_index_abduction",
    "index_mcp", "index_pip", "index_dip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_index_abduction",
    "ring_mcp", "ring_pip", "ring_dip", "ring_middle_abduction",
    "pinky_mcp", "pinky_pip", "pinky_dip", "pinky_ring_abduction",
    "palm_arch", "wrist_pitch", "wrist_yaw",
)
N_SENSORS = len(SENSOR_NAMES)
_S = {n: i for i, n in enumerate(SENSOR_NAMES)}
GLOVE = slice(0, N_SENSORS)
POSITION = slice(N_SENSORS, N_SENSORS + 3)
ORIENTATION = slice(N_SENSORS + 3, N_SENSORS + 6)
FRAME_SIZE = N_SENSORS + 6
GESTURES: tuple[str, ...] = (
    "point", "waive", "open", "grasp", "turn", "power_grasp", "precision_grasp",
)
FILLER = "filler"
ROOM = ((0.0, 0.0), (6.0, 5.0))  # floor bounds (m): the living room's 6 x 5 m
_FLEX = [i for i, n in enumerate(SENSOR_NAMES) if not n.endswith("abduction")
         and n not in ("wrist_pitch", "wrist_yaw")]
_ABD = [i for i, n in enumerate(SENSOR_NAMES) if n.endswith("abduction")]


# ----------------------------------------------------------------------------- device
@dataclass(frozen=True)
class GloveCalibration:
    """Per-sensor linear calibration of a CyberGlove: ``raw = gain * angle_rad + offset``."""

    gain: np.ndarray
    offset: np.ndarray

    def __post_init__(self) -> None:
        g = np.asarray(self.gain, dtype=np.float64).reshape(-1)
        o = np.asarray(self.offset, dtype=np.float64).reshape(-1)
        if g.shape != (N_SENSORS,) or o.shape != (N_SENSORS,):
            raise ValueError(f"gain and offset must have {N_SENSORS} entries, got "
                             f"{g.shape} and {o.shape}")
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(o)) and np.all(g > 0)):
            raise ValueError("calibration gains must be finite and > 0, offsets finite")
        object.__setattr__(self, "gain", g)
        object.__setattr__(self, "offset", o)

    def to_raw(self, angles: np.ndarray) -> np.ndarray:
        """Unquantised raw values of joint angles (..., 22) in radians."""
        return angles * self.gain + self.offset

    def to_angles(self, raw: np.ndarray) -> np.ndarray:
        """Joint angles (rad) of raw values (..., 22) under this calibration."""
        return (np.asarray(raw, dtype=np.float64) - self.offset) / self.gain


def _nominal() -> GloveCalibration:
    gain = np.full(N_SENSORS, 120.0)  # ~2.1 units per degree over a ~110 degree flexion range
    offset = np.full(N_SENSORS, 40.0)  # down to -19 degrees of hyperextension
    gain[_ABD] = 150.0
    offset[_ABD] = 60.0
    gain[[_S["wrist_pitch"], _S["wrist_yaw"]]] = 100.0
    offset[[_S["wrist_pitch"], _S["wrist_yaw"]]] = 128.0
    return GloveCalibration(gain, offset)


#: The calibration the recogniser assumes when it is given no user calibration.
NOMINAL_CALIBRATION = _nominal()


def rotation(azimuth: np.ndarray, elevation: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """``Rz(azimuth) Ry(elevation) Rx(roll)`` (..., 3, 3); see the module docstring."""
    a, e, r = (np.asarray(v, dtype=np.float64) for v in (azimuth, elevation, roll))
    ca, sa, ce, se, cr, sr = np.cos(a), np.sin(a), np.cos(e), np.sin(e), np.cos(r), np.sin(r)
    R = np.empty(np.broadcast(a, e, r).shape + (3, 3))
    R[..., 0, 0] = ca * ce
    R[..., 0, 1] = ca * se * sr - sa * cr
    R[..., 0, 2] = ca * se * cr + sa * sr
    R[..., 1, 0] = sa * ce
    R[..., 1, 1] = sa * se * sr + ca * cr
    R[..., 1, 2] = sa * se * cr - ca * sr
    R[..., 2, 0] = -se
    R[..., 2, 1] = ce * sr
    R[..., 2, 2] = ce * cr
    return R


def _rz(a: np.ndarray) -> np.ndarray:
    z = np.zeros_like(a)
    return rotation(a, z, z)


def _ry(b: np.ndarray) -> np.ndarray:
    z = np.zeros_like(b)
    return rotation(z, b, z)


def _mirror(hand: str) -> float:
    if hand not in HANDS:
        raise ValueError(f"hand must be 'left' or 'right', got {hand!r}")
    return 1.0 if hand == "right" else -1.0


# hand geometry at scale 1 (m), right hand, hand frame at the wrist joint
_INDEX_MCP = np.array([0.090, 0.022, -0.005])
_INDEX_LINKS = np.array([0.045, 0.026, 0.020])


def index_ray(
    position: np.ndarray,
    orientation: np.ndarray,
    angles: np.ndarray,
    hand: Hand,
    scale: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The index finger's tip and unit direction (MCP knuckle -> tip) in the world frame.

    Args:
        position: wrist (tracker) positions (..., 3), m.
        orientation: tracker azimuth, elevation, roll (..., 3), rad.
        angles: glove joint angles (..., 22), rad (wrist pitch/yaw and the index MCP, PIP,
            DIP and middle-index abduction are used).
        hand: 'left' or 'right' (the left hand's geometry is the right's mirrored in y).
        scale: hand size relative to the model hand (segment lengths scale with it).

    Returns ``(tip, direction)``, both (..., 3). The line through them is the extension of the
    index finger of §4.1.
    """
    m = _mirror(hand)
    pos = np.asarray(position, dtype=np.float64)
    ori = np.asarray(orientation, dtype=np.float64)
    ang = np.asarray(angles, dtype=np.float64)
    R_arm = rotation(ori[..., 0], ori[..., 1], ori[..., 2])
    R_hand = R_arm @ _rz(m * ang[..., _S["wrist_yaw"]]) @ _ry(ang[..., _S["wrist_pitch"]])
    R_abd = _rz(m * ang[..., _S["middle_index_abduction"]])
    q = np.cumsum(ang[..., [_S["index_mcp"], _S["index_pip"], _S["index_dip"]]], axis=-1)
    # each link along x of its own frame, flexed about y: (cos q, 0, -sin q)
    links = np.stack([np.cos(q), np.zeros_like(q), -np.sin(q)], -1) * _INDEX_LINKS[:, None]
    chain = links.sum(-2)  # (..., 3) in the abducted MCP frame
    tip_hand = _INDEX_MCP * np.array([1.0, m, 1.0]) + (R_abd @ chain[..., None])[..., 0]
    tip_hand = tip_hand * scale
    direction = (R_hand @ (R_abd @ chain[..., None]))[..., 0]
    direction = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    tip = pos + (R_hand @ tip_hand[..., None])[..., 0]
    return tip, direction


def floor_intersection(
    origin: np.ndarray, direction: np.ndarray, *, floor_z: float = 0.0,
    max_range: float = 20.0,
) -> np.ndarray:
    """Where rays meet the plane z = floor_z: (..., 2) x, y; NaN for rays that do not point
    down towards it or meet it farther than ``max_range`` metres."""
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (floor_z - o[..., 2]) / d[..., 2]
    ok = (d[..., 2] < -1e-6) & (s > 0) & (s <= max_range)
    xy = o[..., :2] + np.where(ok, s, np.nan)[..., None] * d[..., :2]
    return xy


# ----------------------------------------------------------------------------- users
_GAIN_SIGMA = 0.15
_OFFSET_SIGMA = 12.0
_STYLE_DEG = 8.0
_JITTER_DEG = 4.0
@dataclass(frozen=True)
class UserProfile:
    """One user of the gloves: body, style, calibration and noise (see `sample_user`).

    ``style`` maps every gesture (and 'rest') to that user's own offsets (22,) rad from the
    canonical hand shape; ``calibration`` maps 'left'/'right' to the user's true
    `GloveCalibration`; ``position`` (x, y) and ``facing`` (rad) place the user in the room.
    """

    user_id: int
    height: float
    hand_scale: float
    speed: float
    amplitude: float
    style: dict[str, np.ndarray]
    calibration: dict[str, GloveCalibration]
    glove_noise: float
    tracker_noise_pos: float
    tracker_noise_rot: float
    position: tuple[float, float]
    facing: float

    def at(self, position: tuple[float, float], facing: float) -> UserProfile:
        """The same user standing elsewhere."""
        return replace(self, position=(float(position[0]), float(position[1])),
                       facing=float(facing))


def sample_user(
    rng: np.random.Generator,
    user_id: int = 0,
    *,
    calibration_error: float = 1.0,
    variability: float = 1.0,
    room: tuple[tuple[float, float], tuple[float, float]] = ROOM,
) -> UserProfile:
    """Draw a user as real users differ.

    ``calibration_error`` scales the calibration mismatch (per sensor: gain x lognormal with
    sigma 0.15, offset + N(0, 12 units), about 6 degrees of flexion); 0 gives a user whose
    glove matches `NOMINAL_CALIBRATION`. ``variability`` scales style (the user's own version
    of every hand shape: N(0, 8 degrees) per joint; each repetition adds N(0, 4 degrees)),
    speed and amplitude differences.
    Height 1.55-1.95 m, hand scale 0.85-1.15, speed 0.75-1.35x, amplitude 0.8-1.2x, glove noise
    0.3-1.0 units, tracker noise 0.5-1.5 mm and 0.1-0.3 degrees.
    """
    v = float(variability)
    ce = float(calibration_error)
    style = {name: np.deg2rad(rng.normal(0.0, _STYLE_DEG * v, N_SENSORS))
             for name in (*GESTURES, "rest")}
    cal = {}
    for hand in HANDS:
        gain = NOMINAL_CALIBRATION.gain * np.exp(rng.normal(0.0, _GAIN_SIGMA * ce, N_SENSORS))
        offset = NOMINAL_CALIBRATION.offset + rng.normal(0.0, _OFFSET_SIGMA * ce, N_SENSORS)
        cal[hand] = GloveCalibration(gain, offset)
    (x0, y0), (x1, y1) = room
    return UserProfile(
        user_id=int(user_id),
        height=float(np.clip(1.75 + 0.1 * v * rng.normal(), 1.55, 1.95)),
        hand_scale=float(np.clip(1.0 + 0.07 * v * rng.normal(), 0.85, 1.15)),
        speed=float(np.clip(np.exp(0.15 * v * rng.normal()), 0.75, 1.35)),
        amplitude=float(np.clip(1.0 + 0.1 * v * rng.normal(), 0.8, 1.2)),
        style=style,
        calibration=cal,
        glove_noise=float(rng.uniform(0.3, 1.0)),
        tracker_noise_pos=float(rng.uniform(0.0005, 0.0015)),
        tracker_noise_rot=float(np.deg2rad(rng.uniform(0.1, 0.3))),
        position=(float(rng.uniform(x0 + 0.8, x1 - 0.8)), float(rng.uniform(y0 + 0.8, y1 - 0.8))),
        facing=float(rng.uniform(-np.pi, np.pi)),
    )


# ----------------------------------------------------------------------------- hand shapes
def _shape(**deg: float) -> np.ndarray:
    a = np.zeros(N_SENSORS)
    for k, v in deg.items():
        if k == "fingers":  # (mcp, pip, dip) for index..pinky
            for f in ("index", "middle", "ring", "pinky"):
                for j, jn in enumerate(("mcp", "pip", "dip")):
                    a[_S[f"{f}_{jn}"]] = v[j]
        elif k == "abd":
            for n in ("middle_index_abduction", "ring_middle_abduction", "pinky_ring_abduction"):
                a[_S[n]] = v
        else:
            a[_S[k]] = v
    return np.deg2rad(a)


def _with(base: np.ndarray, **deg: float) -> np.ndarray:
    a = base.copy()
    for k, v in deg.items():
        a[_S[k]] = np.deg2rad(v)
    return a


_SHAPES: dict[str, np.ndarray] = {}
_SHAPES["rest"] = _shape(fingers=(20, 30, 15), abd=8, thumb_rotation=15, thumb_mcp=15,
                         thumb_ip=15, thumb_index_abduction=25, palm_arch=10, wrist_pitch=5)
_SHAPES["open"] = _shape(fingers=(0, 3, 2), abd=18, thumb_rotation=0, thumb_mcp=0, thumb_ip=0,
                         thumb_index_abduction=50, palm_arch=0, wrist_pitch=-40)
_SHAPES["waive"] = _with(_SHAPES["open"], wrist_pitch=-10, palm_arch=5)
_SHAPES["grasp"] = _shape(fingers=(85, 100, 55), abd=0, thumb_rotation=50, thumb_mcp=45,
                          thumb_ip=40, thumb_index_abduction=5, palm_arch=35, wrist_pitch=0)
_SHAPES["point"] = _with(_SHAPES["grasp"], index_mcp=2, index_pip=4, index_dip=2,
                         middle_index_abduction=10, thumb_rotation=40, thumb_mcp=35,
                         thumb_ip=30, thumb_index_abduction=10, palm_arch=25, wrist_pitch=0)
_SHAPES["power_grasp"] = _shape(fingers=(55, 65, 35), abd=3, thumb_rotation=55, thumb_mcp=30,
                                thumb_ip=25, thumb_index_abduction=40, palm_arch=30,
                                wrist_pitch=5)
_SHAPES["precision_grasp"] = _with(
    _shape(fingers=(30, 35, 20), abd=5, thumb_rotation=60, thumb_mcp=25, thumb_ip=15,
           thumb_index_abduction=30, palm_arch=30, wrist_pitch=10),
    index_mcp=45, index_pip=45, index_dip=20, middle_mcp=40, middle_pip=45)
_SHAPES["turn"] = _shape(fingers=(40, 50, 30), abd=10, thumb_rotation=45, thumb_mcp=25,
                         thumb_ip=20, thumb_index_abduction=35, palm_arch=25, wrist_pitch=0)

# arm placement of each gesture's held pose: wrist offset from the shoulder in the body frame
# (forward, outward, up) in m at height 1.75 m, forearm azimuth relative to the facing
# direction (deg, inward positive), elevation (deg, + = below horizontal), anatomical roll
# (deg, + = supination, 0 = palm down)
_ARM = {
    "rest": ((0.30, -0.02, -0.45), 10.0, 5.0, 40.0),
    "open": ((0.42, 0.00, -0.12), 0.0, -15.0, 0.0),
    "waive": ((0.36, 0.02, -0.20), 5.0, 0.0, 60.0),
    "grasp": ((0.36, 0.00, -0.28), 10.0, 10.0, 45.0),
    "power_grasp": ((0.45, -0.03, -0.30), 15.0, 15.0, 80.0),
    "precision_grasp": ((0.40, -0.02, -0.32), 15.0, 25.0, 20.0),
    "turn": ((0.38, 0.00, -0.24), 10.0, 10.0, 50.0),
}
# base durations (s) at speed 1: approach, hold/action, release
_DUR = {
    "point": (0.45, 0.65, 0.40),
    "waive": (0.30, 1.10, 0.30),
    "open": (0.35, 0.50, 0.35),
    "grasp": (0.35, 0.45, 0.35),
    "turn": (0.35, 0.90, 0.35),
    "power_grasp": (0.40, 0.45, 0.35),
    "precision_grasp": (0.40, 0.45, 0.35),
}
_LIMITS = (np.deg2rad(-20.0), np.deg2rad(115.0))


# ----------------------------------------------------------------------------- recordings
@dataclass(frozen=True)
class Segment:
    """A labelled stretch of one hand's stream: a gesture of `GESTURES` or `FILLER`.

    ``start``/``end`` are the time stamps (s) of its first and last frame, ``frames`` the
    (first, last + 1) frame indices into the recording; ``params`` holds the ground truth of a
    gesture's parameters: ``{"x", "y"}`` (the floor target) for a point, ``{"direction",
    "speed"}`` (world frame, rad; the peak speed of the strokes that way, m/s) for a waive;
    ``both`` marks half of a two-handed gesture.
    """

    name: str
    hand: Hand
    start: float
    end: float
    frames: tuple[int, int]
    params: dict[str, float] = field(default_factory=dict)
    both: bool = False


@dataclass
class Recording:
    """Both hands' 60 Hz frames with their labelled segments.

    ``t`` (T,) time stamps (s); ``frames[hand]`` (T, 28) raw frames (see the module docstring);
    ``segments`` in time order (each hand's segments tile its stream); ``user`` who made it;
    ``truth[hand]`` the noise-free joint angles (T, 22) (for tests and diagnostics only).
    """

    t: np.ndarray
    frames: dict[str, np.ndarray]
    segments: list[Segment]
    user: UserProfile
    truth: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    def gestures(self, hand: Hand | None = None) -> list[Segment]:
        """The gesture (non-filler) segments, of one hand or both, in time order."""
        return [s for s in self.segments if s.name != FILLER and (hand is None or s.hand == hand)]

    def cut(self, segment: Segment) -> np.ndarray:
        """The raw frames (n, 28) of one segment."""
        a, b = segment.frames
        return self.frames[segment.hand][a:b]

    def iter_frames(self) -> Iterator[tuple[float, np.ndarray, np.ndarray]]:
        """``(t, left_frame, right_frame)`` in time order, as the devices deliver them."""
        for i in range(len(self)):
            yield float(self.t[i]), self.frames["left"][i], self.frames["right"][i]

    def drop_frames(self, rng: np.random.Generator, probability: float) -> Recording:
        """A copy with each frame lost with ``probability`` (a lossy serial link); time stamps
        keep their gaps; segment frame indices are re-mapped."""
        keep = rng.random(len(self)) >= probability
        keep[0] = keep[-1] = True
        idx = np.flatnonzero(keep)
        segs = []
        for s in self.segments:
            a = int(np.searchsorted(idx, s.frames[0]))
            b = int(np.searchsorted(idx, s.frames[1]))
            if b <= a:
                continue
            segs.append(replace(s, frames=(a, b), start=float(self.t[idx[a]]),
                                end=float(self.t[idx[b - 1]])))
        return Recording(self.t[idx].copy(), {h: f[idx].copy() for h, f in self.frames.items()},
                         segs, self.user, {h: a[idx].copy() for h, a in self.truth.items()})


@dataclass(frozen=True)
class GestureEvent:
    """One scripted gesture: ``name`` from `GESTURES`, ``hand`` 'left', 'right' or 'both'.

    ``target`` is a point's floor position (x, y) (for 'both': a pair of positions, left hand's
    first); ``direction`` a waive's world direction (rad). Unset parameters are drawn at random.
    ``gap`` is the non-gesture time (s) before it (None: random 0.6-2.5 s).
    """

    name: str
    hand: Literal["left", "right", "both"] = "right"
    target: Any = None
    direction: float | None = None
    gap: float | None = None

    def __post_init__(self) -> None:
        if self.name not in GESTURES:
            raise ValueError(f"unknown gesture {self.name!r}; known: {GESTURES}")
        if self.hand not in ("left", "right", "both"):
            raise ValueError(f"hand must be 'left', 'right' or 'both', got {self.hand!r}")
        if self.hand == "both" and self.name not in ("point", "grasp"):
            raise ValueError("two-handed gestures are two points (an area) or two grasps (stop)")


def random_script(
    rng: np.random.Generator,
    n_gestures: int,
    *,
    two_handed: float = 0.15,
    left: float = 0.3,
    vocabulary: Sequence[str] = GESTURES,
) -> list[GestureEvent]:
    """A random script of ``n_gestures`` events: the vocabulary in shuffled rounds (so that
    every gesture occurs about equally often), a fraction ``two_handed`` as two-handed gestures
    (two points or two grasps) and a fraction ``left`` of the rest with the left hand."""
    events: list[GestureEvent] = []
    pool: list[str] = []
    while len(events) < n_gestures:
        if not pool:
            pool = list(rng.permutation(list(vocabulary)))
        name = str(pool.pop())
        if name in ("point", "grasp") and rng.random() < two_handed * len(vocabulary) / 2:
            events.append(GestureEvent(name, "both"))
        else:
            events.append(GestureEvent(name, "left" if rng.random() < left else "right"))
    return events


@dataclass
class _State:
    angles: np.ndarray
    pos: np.ndarray
    ori: np.ndarray  # azimuth, elevation, roll (tracker)

    def copy(self) -> _State:
        return _State(self.angles.copy(), self.pos.copy(), self.ori.copy())


def _minjerk(n: int) -> np.ndarray:
    tau = np.arange(1, n + 1) / n
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def _smooth_noise(rng: np.random.Generator, n: int, dim: int, sigma: float,
                  frames: float = 8.0) -> np.ndarray:
    """Low-pass noise (n, dim) with standard deviation about ``sigma``."""
    if n == 0:
        return np.zeros((0, dim))
    k = max(1, int(frames))
    w = rng.normal(size=(n + 2 * k, dim))
    kernel = np.hanning(2 * k + 1)
    kernel /= np.sqrt((kernel**2).sum())
    out = np.stack([np.convolve(w[:, d], kernel, mode="same") for d in range(dim)], 1)
    return sigma * out[k : k + n]


class _Body:
    """Where a user's shoulders and hands are, in the world frame."""

    def __init__(self, user: UserProfile) -> None:
        self.user = user
        phi = user.facing
        self.fwd = np.array([math.cos(phi), math.sin(phi), 0.0])
        self.left = np.array([-math.sin(phi), math.cos(phi), 0.0])
        self.k = user.height / 1.75
        self.base = np.array([user.position[0], user.position[1], 0.0])

    def shoulder(self, hand: str) -> np.ndarray:
        out = -_mirror(hand)  # the right shoulder is on the body's right (-left)
        up = np.array([0.0, 0.0, 0.82 * self.user.height])
        return self.base + out * 0.19 * self.k * self.left + up

    def place(self, hand: str, offset: Sequence[float]) -> np.ndarray:
        f, o, u = (float(v) * self.k for v in offset)
        return self.shoulder(hand) + f * self.fwd - _mirror(hand) * o * self.left + u * np.array(
            [0.0, 0.0, 1.0])

    def orientation(self, hand: str, az_in: float, el: float, roll_anat: float) -> np.ndarray:
        m = _mirror(hand)
        return np.array([self.user.facing + m * math.radians(az_in), math.radians(el),
                         m * math.radians(roll_anat)])


class _HandTrack:
    """One hand's noise-free trajectory, built piece by piece."""

    def __init__(self, hand: Hand, user: UserProfile, body: _Body, rng: np.random.Generator
                 ) -> None:
        self.hand, self.user, self.body, self.rng = hand, user, body, rng
        self.angles: list[np.ndarray] = []
        self.pos: list[np.ndarray] = []
        self.ori: list[np.ndarray] = []
        self.segments: list[tuple[str, int, int, dict[str, float], bool]] = []
        self.n = 0
        self.state = self.rest_state()

    # poses ------------------------------------------------------------------
    def shape(self, name: str, jitter_deg: float = _JITTER_DEG) -> np.ndarray:
        a = _SHAPES[name] + self.user.style[name]
        a = a + np.deg2rad(self.rng.normal(0.0, jitter_deg, N_SENSORS))
        return np.clip(a, *_LIMITS)

    def arm(self, name: str, jitter: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        off, az, el, roll = _ARM[name]
        r = self.rng
        off = np.asarray(off) + jitter * r.normal(0.0, 0.03, 3)
        pos = self.body.place(self.hand, off)
        ori = self.body.orientation(self.hand, az + jitter * r.normal(0, 6), el + jitter * r.normal(
            0, 6), roll + jitter * r.normal(0, 10))
        return pos, ori

    def rest_state(self) -> _State:
        pos, ori = self.arm("rest")
        return _State(self.shape("rest"), pos, ori)

    # pieces -----------------------------------------------------------------
    def _append(self, angles: np.ndarray, pos: np.ndarray, ori: np.ndarray) -> None:
        self.angles.append(angles)
        self.pos.append(pos)
        self.ori.append(ori)
        self.n += angles.shape[0]
        self.state = _State(angles[-1].copy(), pos[-1].copy(), ori[-1].copy())

    def move_to(self, goal: _State, n: int) -> None:
        """Minimum-jerk motion to ``goal`` in exactly ``n`` frames."""
        if n <= 0:
            return
        s = _minjerk(n)[:, None]
        a0, p0, o0 = self.state.angles, self.state.pos, self.state.ori
        dori = goal.ori - o0
        dori[0] = (dori[0] + np.pi) % (2 * np.pi) - np.pi
        self._append(a0 + s * (goal.angles - a0), p0 + s * (goal.pos - p0), o0 + s * dori)

    def hold(self, n: int, tremor: float = 1.0) -> None:
        """Hold the current pose for exactly ``n`` frames, with a little tremor."""
        if n <= 0:
            return
        r = self.rng
        st = self.state
        a = st.angles + _smooth_noise(r, n, N_SENSORS, np.deg2rad(0.6) * tremor)
        p = st.pos + _smooth_noise(r, n, 3, 0.002 * tremor)
        o = st.ori + _smooth_noise(r, n, 3, np.deg2rad(0.3) * tremor)
        self._append(np.clip(a, *_LIMITS), p, o)

    def label(self, name: str, start: int, params: dict[str, float] | None = None,
              both: bool = False) -> None:
        self.segments.append((name, start, self.n, dict(params or {}), both))

    def filler(self, n: int) -> None:
        """Exactly ``n`` frames of non-gesture movement: a drifting relaxed hand, the arm moving
        about, and now and then a gesture-like fragment (a half-closed hand, a raised arm, a
        turn of the wrist, spread fingers)."""
        if n <= 0:
            return
        start = self.n
        r = self.rng
        left = int(n)
        while left > 0:
            d = min(left, int(r.uniform(0.4, 1.2) * RATE))
            if left - d < 0.3 * RATE:
                d = left
            goal = self.rest_state()
            kind = r.random()
            if kind < 0.12:  # half-closed hand
                frac = r.uniform(0.2, 0.5)
                goal.angles = goal.angles + frac * (self.shape("grasp") - goal.angles)
            elif kind < 0.22:  # raise the arm (scratch, gesture while talking)
                goal.pos = goal.pos + np.array([0, 0, r.uniform(0.1, 0.3) * self.body.k])
                goal.ori[1] += np.deg2rad(r.uniform(-30, 0))
            elif kind < 0.30:  # turn the wrist a little
                goal.ori[2] += _mirror(self.hand) * np.deg2rad(r.uniform(-35, 35))
            elif kind < 0.38:  # spread the fingers a bit
                goal.angles = goal.angles + 0.35 * (self.shape("open") - goal.angles)
            goal.angles = np.clip(goal.angles + np.deg2rad(r.normal(0, 6, N_SENSORS)), *_LIMITS)
            goal.pos = goal.pos + r.normal(0, 0.05, 3) * self.body.k
            if r.random() < 0.5 and d >= 4:
                m = max(1, int(d * r.uniform(0.4, 0.8)))
                self.move_to(goal, m)
                self.hold(d - m, tremor=2.0)
            else:
                self.move_to(goal, d)
            left -= d
        if self.segments and self.segments[-1][0] == FILLER and self.segments[-1][2] == start:
            name, a, _, p, b = self.segments[-1]
            self.segments[-1] = (name, a, self.n, p, b)
        else:
            self.label(FILLER, start)

    def gesture(self, name: str, *, target: tuple[float, float] | None = None,
                direction: float | None = None, both: bool = False,
                time_scale: float = 1.0) -> None:
        r = self.rng
        sp = self.user.speed * math.exp(r.normal(0.0, 0.1))
        d_app, d_act, d_rel = (max(3, int(round(x / sp * time_scale * RATE)))
                               for x in _DUR[name])
        start = self.n
        params: dict[str, float] = {}
        if name == "point":
            if target is None:
                raise ValueError("a point needs a target")
            goal = self.point_pose(target)
            self.move_to(goal, d_app)
            self.hold(d_act, tremor=0.5)
            params = {"x": float(target[0]), "y": float(target[1])}
        elif name == "waive":
            if direction is None:
                raise ValueError("a waive needs a direction")
            params = self.waive(direction, d_app, d_act)
        elif name == "turn":
            pos, ori = self.arm("turn")
            goal = _State(self.shape("turn"), pos, ori)
            self.move_to(goal, d_app)
            n = d_act
            cycles = 1.5 + r.integers(0, 2) * 0.5
            amp = np.deg2rad(35.0) * self.user.amplitude * math.exp(r.normal(0, 0.1))
            phase = np.linspace(0.0, 2 * np.pi * cycles, n)
            st = self.state
            o = np.repeat(st.ori[None], n, 0)
            o[:, 2] += _mirror(self.hand) * amp * np.sin(phase)
            a = st.angles + _smooth_noise(r, n, N_SENSORS, np.deg2rad(0.8))
            p = st.pos + _smooth_noise(r, n, 3, 0.003)
            self._append(np.clip(a, *_LIMITS), p, o)
        else:
            pos, ori = self.arm(name)
            goal = _State(self.shape(name), pos, ori)
            self.move_to(goal, d_app)
            self.hold(d_act)
        self.move_to(self.rest_state(), d_rel)
        self.label(name, start, params, both)

    def point_pose(self, target: tuple[float, float]) -> _State:
        """The arm pose whose index-finger ray meets the floor at ``target`` (see
        `index_ray`): solved in closed form for the forearm orientation, iterated for the wrist
        position on the extended arm."""
        u = self.user
        hand = self.hand
        m = _mirror(hand)
        ang = self.shape("point")
        roll = m * np.deg2rad(self.rng.normal(10.0, 12.0))
        T = np.array([target[0], target[1], 0.0])
        S = self.body.shoulder(hand) + np.array([0.0, 0.0, -0.04])
        L = 0.33 * u.height * self.rng.uniform(0.9, 1.0)
        tip0, d0 = index_ray(np.zeros(3), np.zeros(3), ang, hand, u.hand_scale)
        R = np.eye(3)
        p = S + L * (T - S) / np.linalg.norm(T - S)
        ori = np.zeros(3)
        for _ in range(8):
            w_tip = p + R @ tip0
            want = (T - w_tip) / np.linalg.norm(T - w_tip)
            ori = _solve_orientation(d0, want, roll)
            R = rotation(*ori)
            p = S + L * R[:, 0]
        return _State(ang, p, ori)

    def waive(self, direction: float, d_app: int, d_act: int) -> dict[str, float]:
        r = self.rng
        pos, ori = self.arm("waive")
        goal = _State(self.shape("waive"), pos, ori)
        u = np.array([math.cos(direction), math.sin(direction), 0.0])
        amp = 0.14 * self.user.amplitude * math.exp(r.normal(0, 0.1)) * self.body.k
        self.move_to(goal, d_app)
        n_strokes = int(r.integers(2, 4))
        period = d_act / n_strokes
        seg_n = max(3, int(round(0.4 * period)))
        ret_n = max(3, int(round(period)) - seg_n)
        for _ in range(n_strokes):
            for k, sign in ((seg_n, 1.0), (ret_n, -1.0)):
                st = self.state
                s = _minjerk(k)[:, None]
                p = st.pos + sign * s * amp * u + _smooth_noise(r, k, 3, 0.002)
                a = st.angles.copy()[None].repeat(k, 0)
                a[:, _S["wrist_pitch"]] += -sign * np.deg2rad(20.0) * np.sin(np.pi * s[:, 0])
                a = a + _smooth_noise(r, k, N_SENSORS, np.deg2rad(0.8))
                self._append(np.clip(a, *_LIMITS), p, np.repeat(st.ori[None], k, 0))
        return {"direction": float(math.atan2(math.sin(direction), math.cos(direction))),
                "speed": float(1.875 * amp / (seg_n / RATE))}  # min-jerk peak = 1.875 x mean


def _solve_orientation(d_local: np.ndarray, want: np.ndarray, roll: float) -> np.ndarray:
    """(azimuth, elevation, roll) with ``rotation(...) @ d_local == want`` for the given roll."""
    v = rotation(0.0, 0.0, roll) @ d_local
    r = math.hypot(v[0], v[2])
    phi = math.atan2(v[0], v[2])
    c = float(np.clip(want[2] / max(r, 1e-9), -1.0, 1.0))
    cands = [math.acos(c) - phi, -math.acos(c) - phi]
    cands = [(e + np.pi) % (2 * np.pi) - np.pi for e in cands]
    el = min(cands, key=abs)
    w = rotation(0.0, el, 0.0) @ v
    az = math.atan2(want[1], want[0]) - math.atan2(w[1], w[0])
    return np.array([(az + np.pi) % (2 * np.pi) - np.pi, el, roll])


def _random_target(rng: np.random.Generator, user: UserProfile,
                   room: tuple[tuple[float, float], tuple[float, float]]) -> tuple[float, float]:
    (x0, y0), (x1, y1) = room
    for _ in range(100):
        d = rng.uniform(1.0, 3.5)
        a = user.facing + rng.uniform(-1.0, 1.0)
        x = user.position[0] + d * math.cos(a)
        y = user.position[1] + d * math.sin(a)
        if x0 + 0.2 <= x <= x1 - 0.2 and y0 + 0.2 <= y <= y1 - 0.2:
            return float(x), float(y)
    return float(np.clip(x, x0 + 0.2, x1 - 0.2)), float(np.clip(y, y0 + 0.2, y1 - 0.2))


def generate_recording(
    user: UserProfile,
    script: Sequence[GestureEvent] | int,
    rng: np.random.Generator,
    *,
    lead: float = 1.0,
    tail: float = 1.0,
    room: tuple[tuple[float, float], tuple[float, float]] = ROOM,
    t0: float = 0.0,
) -> Recording:
    """Both hands' raw frames at 60 Hz for a script of gestures (or ``n`` random ones).

    Between gestures both hands make non-gesture movements; during a one-handed gesture the
    other hand does too. Each gesture's segment runs from the start of the approach to the end
    of the return towards rest; `FILLER` segments tile the rest of each hand's stream. Points
    aim at random floor positions 1-3.5 m in front of the user (inside ``room``) unless the event
    names them; waives go in random directions. The frames are the device readings: glove raw
    values through the user's calibration, quantised, with noise; tracker pose with noise.
    """
    if isinstance(script, int | np.integer):
        script = random_script(rng, int(script))
    body = _Body(user)
    tracks = {h: _HandTrack(h, user, body, rng) for h in HANDS}

    def sync() -> None:
        n = max(tr.n for tr in tracks.values())
        for tr in tracks.values():
            tr.filler(n - tr.n)

    def sec(x: float) -> int:
        return int(round(x * RATE))

    for tr in tracks.values():
        tr.filler(sec(lead))
    for ev in script:
        gap = ev.gap if ev.gap is not None else float(rng.uniform(0.6, 2.5))
        sync()
        for tr in tracks.values():
            tr.filler(max(1, sec(gap)))
        sync()
        hands = HANDS if ev.hand == "both" else (ev.hand,)
        targets: dict[str, tuple[float, float]] = {}
        if ev.name == "point":
            if ev.hand == "both":
                if ev.target is not None:
                    targets = {h: tuple(map(float, p)) for h, p in zip(HANDS, ev.target,
                                                                       strict=True)}
                else:
                    a, b = _random_target(rng, user, room), _random_target(rng, user, room)
                    # the left hand takes the corner on the user's left
                    la = np.dot(np.subtract(a, user.position), body.left[:2])
                    lb = np.dot(np.subtract(b, user.position), body.left[:2])
                    targets = {"left": a, "right": b} if la >= lb else {"left": b, "right": a}
            else:
                targets = {ev.hand: ev.target or _random_target(rng, user, room)}
        direction = ev.direction
        if ev.name == "waive" and direction is None:
            direction = user.facing + float(rng.uniform(-2.0, 2.0))
        ts = float(np.exp(rng.normal(0, 0.05)))
        for h in hands:
            if ev.hand == "both":  # the two hands start within 0.12 s of each other
                tracks[h].filler(int(rng.integers(0, sec(0.12) + 1)))
            tracks[h].gesture(ev.name, target=targets.get(h), direction=direction,
                              both=ev.hand == "both",
                              time_scale=ts * float(np.exp(rng.normal(0, 0.04))))
    sync()
    for tr in tracks.values():
        tr.filler(sec(tail))
    sync()
    return _render(tracks, user, rng, t0)


def _render(tracks: dict[str, _HandTrack], user: UserProfile, rng: np.random.Generator,
            t0: float) -> Recording:
    n = tracks["right"].n
    t = t0 + np.arange(n) / RATE
    frames, truth, segments = {}, {}, []
    for h, tr in tracks.items():
        ang = np.concatenate(tr.angles)
        pos = np.concatenate(tr.pos)
        ori = np.concatenate(tr.ori)
        cal = user.calibration[h]
        raw = cal.to_raw(ang) + rng.normal(0.0, user.glove_noise, ang.shape)
        raw = np.clip(np.round(raw), 0.0, 255.0)
        p = pos + rng.normal(0.0, user.tracker_noise_pos, pos.shape)
        o = ori + rng.normal(0.0, user.tracker_noise_rot, ori.shape)
        o = (o + np.pi) % (2 * np.pi) - np.pi
        frames[h] = np.concatenate([raw, p, o], 1)
        truth[h] = ang
        # merge consecutive fillers
        merged: list[list[Any]] = []
        for name, a, b, params, both in tr.segments:
            if b <= a:
                continue
            if merged and name == FILLER and merged[-1][0] == FILLER:
                merged[-1][2] = b
            else:
                merged.append([name, a, b, params, both])
        for name, a, b, params, both in merged:
            segments.append(Segment(name, h, float(t[a]), float(t[b - 1]), (a, b), params, both))
    segments.sort(key=lambda s: (s.start, s.hand))
    return Recording(t, frames, segments, user, truth)
