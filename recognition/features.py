"""Gesture features from one hand's glove and tracker frames, batch or one frame at a time.

The paper's recogniser (§4.1) built its gesture "phonemes" over finger-joint positions, joint
velocities and the hand's Cartesian position and velocity. Per frame this module computes, for
one hand (`FEATURE_NAMES`, 53 values):

- the 22 joint angles (rad) of the glove's raw values under a `GloveCalibration` (the nominal
  one unless the user's is known; a wrong calibration is what MLLR then absorbs);
- their velocities (rad/s);
- the wrist position relative to a slowly moving reference (an exponential average with time
  constant ``reference_tau``, so that where the user stands does not matter): horizontal
  distance and height difference (m);
- the wrist velocity: horizontal speed and vertical velocity (m/s), invariant to the direction
  the user faces;
- the forearm's elevation and anatomical roll (rad; the left hand's roll is mirrored so that one
  model set serves both hands) and the rates of elevation, roll and azimuth (rad/s).

Velocities are causal differences over two frames, ``(x_t - x_{t-2}) / (t_t - t_{t-2})`` using
the actual time stamps (one frame at the start of a stream, zero on its first frame), so a
streaming recogniser sees exactly what a batch one sees (`FeatureExtractor.push` and
`FeatureExtractor.transform` agree to rounding).

Bad input: a frame with a wrong shape raises ValueError; a frame that cannot be a reading of the
devices (NaN, which marks a missing frame, infinite values, or physically impossible ones such as
a raw glove value of 1e300: `cye.recognition.glove.device.frame_fault`) is dropped: its features
are all NaN, the extractor's state is left as it was (the next good frame carries on from the
last good one; the decoder marginalises the frame out), and ``n_dropped`` counts the faulty
(not the missing) ones. A time stamp that does not
increase raises ValueError. A gap longer than ``max_gap`` seconds (a glove that stopped
sending) restarts the extractor: velocities start from zero again and the position reference
from the new position.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

from cye.recognition.glove.device import (
    FRAME_SIZE,
    GLOVE,
    N_SENSORS,
    NOMINAL_CALIBRATION,
    ORIENTATION,
    POSITION,
    RATE,
    SENSOR_NAMES,
    GloveCalibration,
    Hand,
    valid_frames,
)

__all__ = ["FEATURE_NAMES", "MOTION_FEATURES", "N_FEATURES", "FeatureExtractor",
           "hand_features"]

FEATURE_NAMES: tuple[str, ...] = (
    *(f"{n}" for n in SENSOR_NAMES),
    *(f"d_{n}" for n in SENSOR_NAMES),
    "rel_horizontal", "rel_height",
    "speed_horizontal", "velocity_z",
    "elevation", "roll", "d_elevation", "d_roll", "d_azimuth",
)
N_FEATURES = len(FEATURE_NAMES)
#: Indices of the arm's motion features: the wrist's velocity and the forearm's rates, from the
#: tracker, in physical units whatever the user's glove calibration. Whether a segment moves the
#: way a gesture model does is judged on them (`cye.recognition.spotting`, motion misfit): the
#: joint angles carry the calibration's offsets and the joint velocities its gains (one
#: simulated user's mis-scaled abduction sensor departs from every model on that velocity).
MOTION_FEATURES: tuple[int, ...] = tuple(
    FEATURE_NAMES.index(n)
    for n in ("speed_horizontal", "velocity_z", "d_elevation", "d_roll", "d_azimuth"))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def check_frame(hand: str, t: float, frame: np.ndarray,
                last_t: float | None) -> tuple[float, np.ndarray]:
    """Validate one glove frame of `hand` at time `t` after `last_t`: (t, frame as float64).

    Raises ValueError for a frame of the wrong shape, a non-finite time stamp, or one that
    does not increase; NaN values inside the frame are allowed (a missing frame)."""
    x = np.asarray(frame, dtype=np.float64)
    if x.shape != (FRAME_SIZE,):
        raise ValueError(f"a {hand} glove frame must have shape ({FRAME_SIZE},), got {x.shape}")
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"time stamp must be finite, got {t}")
    if last_t is not None and t <= last_t:
        raise ValueError(f"{hand} glove time stamps must increase: {t} after {last_t}")
    return t, x


class FeatureExtractor:
    """Features of one hand's stream (see the module docstring).

    Args:
        hand: 'left' or 'right' (mirrors roll and azimuth of the left hand).
        calibration: the glove calibration used to turn raw values into angles.
        rate: nominal frame rate (Hz), used for the first velocity after a restart.
        reference_tau: time constant (s) of the wrist position reference.
        max_gap: a gap between frames longer than this (s) restarts the extractor.
    """

    def __init__(
        self,
        hand: Hand,
        calibration: GloveCalibration = NOMINAL_CALIBRATION,
        *,
        rate: float = RATE,
        reference_tau: float = 3.0,
        max_gap: float = 0.5,
    ) -> None:
        if hand not in ("left", "right"):
            raise ValueError(f"hand must be 'left' or 'right', got {hand!r}")
        if not (rate > 0 and reference_tau > 0 and max_gap > 0):
            raise ValueError("rate, reference_tau and max_gap must be > 0")
        self.hand = hand
        self.calibration = calibration
        self.rate = float(rate)
        self.reference_tau = float(reference_tau)
        self.max_gap = float(max_gap)
        self._m = 1.0 if hand == "right" else -1.0
        self.n_dropped = 0  # frames that were no device reading (not reset by `reset`)
        self.reset()

    def reset(self) -> None:
        """Forget the stream (velocities and the reference start afresh)."""
        self._hist: list[tuple[float, np.ndarray]] = []  # up to 2 previous (t, base vector)
        self._ref: np.ndarray | None = None
        self._last_t: float | None = None
        self.n_restarts = 0

    def _base(self, frames: np.ndarray) -> np.ndarray:
        """Per frame: 22 angles, position (3), elevation, anatomical roll, anatomical azimuth."""
        out = np.empty(frames.shape[:-1] + (N_SENSORS + 6,))
        cal = self.calibration
        out[..., :N_SENSORS] = (frames[..., GLOVE] - cal.offset) / cal.gain
        out[..., N_SENSORS : N_SENSORS + 3] = frames[..., POSITION]
        ori = frames[..., ORIENTATION]
        out[..., N_SENSORS + 3] = ori[..., 1]
        out[..., N_SENSORS + 4] = _wrap(self._m * ori[..., 2])
        out[..., N_SENSORS + 5] = _wrap(self._m * ori[..., 0])
        return out

    @staticmethod
    def _assemble(base: np.ndarray, dbase: np.ndarray, rel: np.ndarray) -> np.ndarray:
        n = N_SENSORS
        ang, el_roll = base[..., :n], base[..., n + 3 : n + 5]
        dang, dpos, dori = dbase[..., :n], dbase[..., n : n + 3], dbase[..., n + 3 :]
        return np.concatenate([
            ang, dang,
            np.hypot(rel[..., 0:1], rel[..., 1:2]), rel[..., 2:3],
            np.hypot(dpos[..., 0:1], dpos[..., 1:2]), dpos[..., 2:3],
            el_roll, dori,
        ], -1)

    @staticmethod
    def _diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = a - b
        d[..., -2:] = _wrap(d[..., -2:])  # roll and azimuth wrap
        return d

    def push(self, t: float, frame: np.ndarray) -> np.ndarray:
        """Features (53,) of one frame at time ``t`` (s); all NaN if the frame is dropped
        (module docstring)."""
        t, x = check_frame(self.hand, t, frame, self._last_t)
        if not valid_frames(x):
            self._last_t = t
            if not np.isnan(x).any():  # NaN marks a missing frame; anything else is a fault
                self.n_dropped += 1
            return np.full(N_FEATURES, np.nan)
        if self._hist and t - self._hist[-1][0] > self.max_gap:
            self._hist.clear()
            self._ref = None
            self.n_restarts += 1
        self._last_t = t
        base = self._base(x)
        n = N_SENSORS
        pos = base[n : n + 3]
        out = np.empty(N_FEATURES)
        if not self._hist:
            self._ref = pos.copy()
            out[n : 2 * n] = 0.0
            out[2 * n + 2 : 2 * n + 4] = 0.0
            out[2 * n + 6 :] = 0.0
        else:
            t0, b0 = self._hist[0]
            d = (base - b0) / (t - t0)
            d[-2:] = ((base[-2:] - b0[-2:] + np.pi) % (2 * np.pi) - np.pi) / (t - t0)
            alpha = 1.0 - math.exp(-(t - self._hist[-1][0]) / self.reference_tau)
            self._ref += alpha * (pos - self._ref)
            out[n : 2 * n] = d[:n]
            out[2 * n + 2] = math.hypot(d[n], d[n + 1])
            out[2 * n + 3] = d[n + 2]
            out[2 * n + 6 :] = d[n + 3 :]
        if len(self._hist) >= 2:
            self._hist.pop(0)
        self._hist.append((t, base))
        rel = pos - self._ref
        out[:n] = base[:n]
        out[2 * n] = math.hypot(rel[0], rel[1])
        out[2 * n + 1] = rel[2]
        out[2 * n + 4 : 2 * n + 6] = base[n + 3 : n + 5]
        return out

    def transform(self, t: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """Features (T, 53) of a whole stream, from a fresh start (the extractor is reset first
        and left at the stream's end). Regular streams are computed vectorised; streams with
        dropped frames, gaps or irregular time stamps frame by frame, with the same result."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        X = np.asarray(frames, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != FRAME_SIZE or X.shape[0] != t.shape[0]:
            raise ValueError(f"frames must have shape (len(t), {FRAME_SIZE}), got {X.shape} "
                             f"for {t.shape[0]} time stamps")
        self.reset()
        T = t.shape[0]
        if T == 0:
            return np.zeros((0, N_FEATURES))
        dt = np.diff(t)
        regular = (T < 3 or np.allclose(dt, dt[0], rtol=1e-6, atol=1e-9)) and (
            T < 2 or 0 < dt[0] <= self.max_gap)
        if not (regular and np.isfinite(t).all() and valid_frames(X).all()):
            return np.stack([self.push(t[i], X[i]) for i in range(T)])
        base = self._base(X)
        dbase = np.zeros_like(base)
        if T > 1:
            dbase[1] = self._diff(base[1:2], base[0:1])[0] / (t[1] - t[0])
        if T > 2:
            dbase[2:] = self._diff(base[2:], base[:-2]) / (t[2:] - t[:-2])[:, None]
        pos = base[:, N_SENSORS : N_SENSORS + 3]
        ref = pos.copy()
        if T > 1:
            alpha = 1.0 - math.exp(-dt[0] / self.reference_tau)
            # ref_i = ref_{i-1} + alpha (pos_i - ref_{i-1}), ref_0 = pos_0
            zi = ((1.0 - alpha) * pos[0])[None, :]
            ref[1:] = lfilter([alpha], [1.0, -(1.0 - alpha)], pos[1:], axis=0, zi=zi)[0]
        # leave the streaming state where the stream ends
        self._hist = [(float(t[i]), base[i]) for i in range(max(0, T - 2), T)]
        self._ref = ref[-1].copy()
        self._last_t = float(t[-1])
        return self._assemble(base, dbase, pos - ref)


def hand_features(
    t: np.ndarray,
    frames: np.ndarray,
    hand: Hand,
    calibration: GloveCalibration = NOMINAL_CALIBRATION,
    **kwargs: float,
) -> np.ndarray:
    """Features (T, 53) of one hand's stream: ``FeatureExtractor(hand, ...).transform``."""
    return FeatureExtractor(hand, calibration, **kwargs).transform(t, frames)
