"""The gesture recogniser: two gloves' streams in, timed and parameterised gesture symbols out
(the gesture half of the paper's multi-modal recognition module, §3.1, Table 1, §4.1).

`GestureRecognizer` holds one left-right HMM per gesture of `cye.recognition.glove.GESTURES`
and a filler (garbage) model for non-gesture movement, trained on labelled recordings over the
features of `cye.recognition.features` (the paper's finger-joint angles, joint velocities and the
hand's Cartesian position and velocity). Both hands share the models (the features mirror the
left hand). `GestureRecognizer.stream` gives a `GestureStream` that takes the gloves' frames one
at a time and returns `cye.types.Symbol`s once the word spotter (`cye.recognition.spotting`) has
made them final::

    Symbol(kind="gesture", name="point", start, end, confidence, source="right",
           params={"x": 2.1, "y": 3.0})

Parameters (§3.1: "the direction and velocity of the hand for a waiving gesture, or the
designated x-y coordinates on the floor for a pointing gesture"):

- point: ``{"x", "y"}``, where the extension of the index finger meets the floor (§4.1, [12]):
  the median over the frames where the hand is held still; no params if the ray never meets
  the floor within 20 m;
- waive: ``{"direction", "speed"}``, the world-frame direction (rad) of the hand's strokes (the
  principal axis of its horizontal velocity, signed by the faster strokes) and the peak speed
  (m/s) of the strokes that way.

Two-handed gestures (Table 1's relative position specification, Table 2's two closed fists) are
two per-hand symbols with ``source="left"`` and ``"right"`` that overlap in time; combining them
is fusion's job.

Latency: a symbol is emitted once the spotter has made it final. The Stop (two Grasps) must halt
the robot within 0.3 s of the later fist's end, but partial traceback alone makes a Grasp final
0.1-0.4 s after its end (its rivals stay inside the wide beam); so Grasps are committed early
(``commit_margin``, ``commit_labels``; `cye.recognition.spotting`, 5.): typically 1-3 frames
(<= 0.1 s) after the fist's end; on the benchmark streams the symbols are the same as
without it (a Grasp's end may move by a frame).

Rejection (idle motion and gestures outside the vocabulary): a spotted gesture is emitted only
if (a) its confidence (`cye.recognition.spotting`: the softmax over all models of their
per-frame log-likelihoods of the segment) reaches ``threshold``, (b) it lasts at least
``min_duration`` times its model's expected duration (`GestureRecognizer.min_frames`), and (c)
its motion misfit (`cye.recognition.spotting`: along the model's Viterbi path, the largest over
the arm's motion features `MOTION_FEATURES` of the mean squared standardised deviation) is at
most ``max_misfit``. Why these three and not a garbage model of non-vocabulary motion or Lee &
Kim's threshold model: (a) already rejects idle motion, which the filler model explains better
than any gesture. An unknown gesture is a deliberate hand shape that neither the filler nor any
gesture fits. The spotter explains it either as filler around a short burst of the nearest
gesture (the approach towards that gesture's shape), often with a confidence near 1, which (b)
rejects: a real performance passes through all of its model's left-right states, and the
model's own expected duration (from its transitions and exit probability, no extra data) is the
natural scale. Or as a whole performance of a gesture with the same hand shape but another
motion (a turn, a grip with the wrist rolling, as a power grasp, which holds still), which only
(c) sees: the confidence ranks the models against each other, the misfit asks whether the
segment moves like the one that won. (c) looks at the tracker's rates only: the joint angles
carry the user's calibration offsets and the joint velocities its gains, which MLLR adapts but a
rejection bound must not punish. A Lee & Kim threshold model (an ergodic model of all gesture
states) was tried on the same detections: its likelihood ratio separated unknown gestures less
cleanly from correct ones of the held-out users, whose fit is looser, and a garbage model would
have to be trained on made-up "unknown" motion, which the evaluation's unknown gestures must not
be. The defaults come from a calibration rule that sees neither the evaluation's unknown
gestures nor its test users (bench/recognizers.py, "(d) rejection", ``RULE``): on simulated
users held out from training and test, ``min_duration`` is the largest multiple of 0.05 that
keeps at least 99 % of the vocabulary's correct detections that pass the threshold,
``max_misfit`` the smallest multiple of 0.25 that keeps 99 % of those that pass both, and
``threshold`` is the one of a fixed grid with the best symbol accuracy among those with at most
one false symbol per minute per hand on idle motion, for the bench's recogniser and the agent's
default one together. The rule asks only for vocabulary and idle motion, which can be recorded
honestly: a bound must keep what is known, and what it rejects of the unknown is then measured,
not fitted. Stand-in unknowns (gestures held out of a recogniser) would not calibrate it: the
gestures left outside the evaluation's pair are long deliberate motions that the recogniser
spots as whole, confident performances of a neighbouring gesture. The bench then measures the
operating point on other users with the evaluation's unknown gestures.

Adaptation (§3.1): `GestureRecognizer.adapt` estimates a global MLLR transform of all Gaussian
means (keyword and filler models together) from a few gestures of a new user, supervised (their
labelled segments) or unsupervised (the recogniser's own transcript); with points at known
targets it also estimates the pointing correction (offsets of wrist pitch and yaw) that an
uncalibrated glove needs for accurate floor positions, applied when the points support it
(however large) and otherwise refused with a reason (`GestureRecognizer.adapt`,
`PointingFit`).

Bad input and device faults (`GestureStream`): a frame of the wrong shape or a time stamp that
does not increase raises ValueError and changes nothing; a frame with NaN is a missing frame;
frames lost in transmission (a gap of up to ``max_gap`` seconds) are filled in as missing frames;
a longer gap, or `GestureStream.tick` finding a glove silent for ``timeout`` seconds, ends that
hand's stream (pending symbols are emitted) and the next frame starts a new one. A frame that
cannot be a device reading (infinite or impossible values, e.g. 1e300 from a corrupt serial line)
is dropped: decoded as missing, left out of the symbols' parameters, counted in
``GestureStream.stats`` (a warning names the first); the stream goes on at the next good frame.

Persistence: `GestureRecognizer.save` / `GestureRecognizer.load` store a fitted (and possibly
adapted) recogniser in a folder of safetensors files, without pickle (format in `save`).
"""

from __future__ import annotations

import copy
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cye.recognition.classifier import HMMClassifier
from cye.recognition.features import MOTION_FEATURES, FeatureExtractor, check_frame
from cye.recognition.glove.device import (
    FRAME_SIZE,
    GLOVE,
    HANDS,
    NOMINAL_CALIBRATION,
    ORIENTATION,
    POSITION,
    RATE,
    GloveCalibration,
    Hand,
    floor_intersection,
    frame_fault,
    index_ray,
    valid_frames,
)
from cye.recognition.glove.recording import FILLER, Recording, Segment
from cye.recognition.hmm.io import errors_naming, load_tensors, save_tensors
from cye.recognition.hmm.mllr import (
    MLLR_KINDS,
    accumulate_mean_stats,
    estimate_transform,
    transform_means,
)
from cye.recognition.hmm.model import HMM
from cye.recognition.hmm.runtime import num_threads
from cye.recognition.spotting import Detection, WordSpotter, exit_probability, expected_frames
from cye.types import Symbol

__all__ = [
    "GestureRecognizer",
    "GestureStream",
    "PointingCorrection",
    "PointingFit",
    "point_position",
    "stream_accuracy",
    "waive_motion",
]

_WRIST_PITCH, _WRIST_YAW = 20, 21


@dataclass(frozen=True)
class PointingCorrection:
    """Offsets (rad) added to the measured wrist pitch and yaw before the index-finger ray is
    cast: to first order they absorb the calibration offsets of every sensor in the pointing
    chain (wrist, index MCP/PIP/DIP, index abduction)."""

    pitch: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class PointingFit:
    """How `GestureRecognizer.adapt` fitted one hand's `PointingCorrection`: from
    ``n_points`` points at known targets, their floor error (m, RMS over the points) without
    and with the fitted ``correction``; ``applied``: whether it is in use; ``reason``: why
    (or why not), for the user."""

    hand: str
    n_points: int
    correction: PointingCorrection
    rms_before: float
    rms_after: float
    applied: bool
    reason: str


def point_position(
    frames: np.ndarray,
    hand: Hand,
    *,
    calibration: GloveCalibration = NOMINAL_CALIBRATION,
    correction: PointingCorrection | None = None,
    hand_scale: float = 1.0,
    t: np.ndarray | None = None,
    hold_speed: float = 0.15,
) -> tuple[float, float] | None:
    """Floor position (x, y) pointed at during a Point segment's raw frames (n, 28) (§4.1).

    The index finger's ray (`cye.recognition.glove.index_ray`) is cast for every frame where
    the wrist moves slower than ``hold_speed`` m/s (all frames if none does) and the median of
    its floor intersections is returned; None if no ray meets the floor.
    """
    X = np.asarray(frames, dtype=np.float64)
    X = X[valid_frames(X)]
    if X.shape[0] == 0:
        return None
    ang = calibration.to_angles(X[:, GLOVE])
    if correction is not None:
        ang[:, _WRIST_PITCH] += correction.pitch
        ang[:, _WRIST_YAW] += correction.yaw
    tip, d = index_ray(X[:, POSITION], X[:, ORIENTATION], ang, hand, hand_scale)
    xy = floor_intersection(tip, d)
    pos = X[:, POSITION]
    if X.shape[0] >= 3:
        dt = 1.0 / RATE
        speed = np.linalg.norm(np.gradient(pos, axis=0), axis=1) / dt
        still = speed < hold_speed
        if still.sum() >= 3:
            xy = xy[still]
    ok = np.isfinite(xy).all(1)
    if not ok.any():
        return None
    med = np.median(xy[ok], axis=0)
    return float(med[0]), float(med[1])


def waive_motion(frames: np.ndarray, t: np.ndarray | None = None) -> tuple[float, float] | None:
    """World direction (rad) and speed (m/s) of a Waive's strokes from its raw frames (n, 28).

    The strokes' axis is the principal axis of the horizontal wrist velocity (refitted twice on
    the frames moving within 30 degrees of it, which leaves out the approach); its sign is that
    of the velocity's third moment along it (the strokes towards the direction are the fast
    ones); the speed is the strokes' peak velocity along it (98th percentile over the segment).
    None for fewer than 4 valid frames.
    """
    X = np.asarray(frames, dtype=np.float64)
    ok = valid_frames(X)
    if ok.sum() < 4:
        return None
    X = X[ok]
    tt = (np.arange(len(ok)) / RATE)[ok] if t is None else np.asarray(t, dtype=np.float64)[ok]
    p = X[:, POSITION][:, :2]
    v = np.gradient(p, tt, axis=0)
    axis = np.linalg.eigh(v.T @ v)[1][:, -1]
    for _ in range(2):  # refit on the frames moving along the axis (not the approach/return)
        sp = np.linalg.norm(v, axis=1)
        along = (np.abs(v @ axis) > 0.87 * sp) & (sp > 0.1)
        if along.sum() < 4:
            break
        va = v[along]
        axis = np.linalg.eigh(va.T @ va)[1][:, -1]
    proj = v @ axis
    sp = np.linalg.norm(v, axis=1)
    along = (np.abs(proj) > 0.87 * sp) & (sp > 0.1)
    if np.sum(proj[along] ** 3) < 0:
        axis, proj = -axis, -proj
    speed = float(max(0.0, np.percentile(proj, 98)))
    return float(math.atan2(axis[1], axis[0])), speed


def stream_accuracy(reference: Sequence[Segment], symbols: Sequence[Symbol]) -> dict[str, float]:
    """Symbol accuracy ``1 - (S + D + I) / N`` per hand and overall of recognised symbols
    against a recording's gesture segments (each hand's sequences aligned separately, as
    HResults aligns each utterance); returns {'accuracy', 'N', 'S', 'D', 'I'}."""
    from cye.recognition.spotting import align

    tot = {"N": 0, "S": 0, "D": 0, "I": 0}
    for hand in HANDS:
        ref = [s.name for s in sorted(reference, key=lambda s: s.start)
               if s.hand == hand and s.name != FILLER]
        hyp = [s.name for s in sorted(symbols, key=lambda s: s.start) if s.source == hand]
        _, S, D, I = align(ref, hyp)
        tot["N"] += len(ref)
        tot["S"] += S
        tot["D"] += D
        tot["I"] += I
    n = max(tot["N"], 1)
    return {"accuracy": 1.0 - (tot["S"] + tot["D"] + tot["I"]) / n, **{k: float(v) for k, v in
                                                                        tot.items()}}


#: The default ``max_misfit``: the calibration rule's (module docstring, "Rejection").
MAX_MISFIT = 5.75


class GestureRecognizer:
    """Gesture HMMs + a filler model over glove features, with streaming spotting and MLLR.

    Class attributes (set on an instance to change them): ``pointing_max_rms`` (m) and
    ``pointing_max_unchecked`` (rad), the acceptance rule of the pointing correction (`adapt`).

    Args:
        n_states: states per gesture model (left-right).
        n_mix: Gaussians per gesture state.
        max_jump: the largest forward jump inside a gesture model.
        covariance_type: 'diag' or 'full'.
        filler_states: states of the (ergodic) filler model.
        filler_mix: Gaussians per filler state.
        n_iter: Baum-Welch iterations of the gesture models.
        filler_iter: Baum-Welch iterations of the filler (initialised by k-means without
            segmental refinement: it is ergodic).
        insertion_penalty: log-probability added at each gesture's start (HVite ``-p``).
        threshold: minimum confidence of an emitted symbol (`cye.recognition.spotting`). The
            default comes from the calibration rule of the module docstring ("Rejection"),
            set with ``min_duration``; the benchmark (bench/recognizers.py, "(d) rejection")
            applies the rule and measures the operating point on other users.
        min_duration: a spotted gesture lasting less than this fraction of its model's
            expected duration (`min_frames`) is rejected; the default is the calibration
            rule's (module docstring, "Rejection"); 0 turns the bound off.
        max_misfit: a spotted gesture whose motion departs further than this from its model
            (the spotter's motion misfit over `MOTION_FEATURES`) is rejected; the default is
            the calibration rule's (module docstring, "Rejection"); None turns the check off.
        beam: pruning beam of the spotter (nats).
        commit_margin: the spotter's early commitment (`cye.recognition.spotting`, 5.): a
            gesture of ``commit_labels`` is reported as soon as every token within this many
            nats of the best agrees that it has ended (None: only once every rival token is
            pruned, which can take 0.3 s after a Grasp and more).
        commit_labels: the gestures committed early: by default the Grasp, whose two-fisted
            form is the Stop (Table 2) and must halt the robot at once; the others are fused
            with speech, which is slower than their recognition anyway (and committing every
            gesture early made more insertions for users the models fit badly). Labels
            outside the trained vocabulary are ignored.
        calibration: per hand ('left'/'right') the glove calibration, if the user's is known
            (default: `NOMINAL_CALIBRATION`).
        hand_scale: the user's hand size relative to the model hand (pointing geometry).
        random_state: seed of the model initialisation.
    """

    pointing_max_rms: float = 0.75
    pointing_max_unchecked: float = 0.5

    def __init__(
        self,
        *,
        n_states: int = 8,
        n_mix: int = 1,
        max_jump: int = 1,
        covariance_type: str = "diag",
        filler_states: int = 6,
        filler_mix: int = 6,
        n_iter: int = 10,
        filler_iter: int = 5,
        insertion_penalty: float = -20.0,
        threshold: float = 0.995,
        min_duration: float = 0.45,
        max_misfit: float | None = MAX_MISFIT,
        beam: float = 1000.0,
        commit_margin: float | None = 50.0,
        commit_labels: Sequence[str] = ("grasp",),
        calibration: Mapping[str, GloveCalibration] | None = None,
        hand_scale: float = 1.0,
        random_state: int = 0,
    ) -> None:
        self.n_states = n_states
        self.n_mix = n_mix
        self.max_jump = max_jump
        self.covariance_type = covariance_type
        self.filler_states = filler_states
        self.filler_mix = filler_mix
        self.n_iter = n_iter
        self.filler_iter = filler_iter
        self.insertion_penalty = insertion_penalty
        self.threshold = threshold
        self.min_duration = min_duration
        self.max_misfit = max_misfit
        self.beam = beam
        self.commit_margin = commit_margin
        self.commit_labels = tuple(commit_labels)
        self.calibration = dict(calibration) if calibration else {}
        self.hand_scale = hand_scale
        self.random_state = random_state
        self.pointing_: dict[str, PointingCorrection] = {}
        self.pointing_fit_: dict[str, PointingFit] = {}

    # ------------------------------------------------------------------ data
    def _calibration(self, hand: str) -> GloveCalibration:
        return self.calibration.get(hand, NOMINAL_CALIBRATION)

    def features(self, recording: Recording, hand: Hand) -> np.ndarray:
        """Features (T, 53) of one hand of a recording."""
        fe = FeatureExtractor(hand, self._calibration(hand))
        return fe.transform(recording.t, recording.frames[hand])

    def segments(
        self, recordings: Sequence[Recording], *, include_filler: bool = True
    ) -> tuple[list[np.ndarray], list[str]]:
        """Feature sequences and labels of all labelled segments of both hands."""
        X, y = [], []
        for rec in recordings:
            for hand in HANDS:
                F = self.features(rec, hand)
                for s in rec.segments:
                    if s.hand != hand or (s.name == FILLER and not include_filler):
                        continue
                    a, b = s.frames
                    seg = F[a:b]
                    seg = seg[np.isfinite(seg).all(1)]
                    if seg.shape[0] >= 2:
                        X.append(seg)
                        y.append(s.name)
        return X, y

    # ------------------------------------------------------------------ training
    def fit(self, recordings: Sequence[Recording]) -> GestureRecognizer:
        """Train the gesture models on the labelled gesture segments of ``recordings`` (both
        hands) and the filler model on their non-gesture segments."""
        if not recordings:
            raise ValueError("need at least one recording")
        X, y = self.segments(recordings)
        yk = np.array(y)
        gx = [x for x, lab in zip(X, y, strict=True) if lab != FILLER]
        gy = yk[yk != FILLER]
        fx = [x for x, lab in zip(X, y, strict=True) if lab == FILLER]
        if not gx or not fx:
            raise ValueError("the recordings need both gesture and filler segments")
        clf = HMMClassifier(self.n_states, self.n_mix, self.covariance_type, "left-right",
                            max_jump=self.max_jump, n_iter=self.n_iter,
                            random_state=self.random_state)
        clf.fit(gx, gy)
        fil = HMMClassifier(self.filler_states, self.filler_mix, self.covariance_type,
                            "ergodic", n_iter=self.filler_iter, n_segmental=0,
                            random_state=self.random_state)
        fil.fit(fx, [FILLER] * len(fx))
        self.classifier_ = clf
        self.filler_ = fil
        self.classes_ = [str(c) for c in clf.classes_]
        exits = {}
        for c, model in zip(self.classes_, clf.models_, strict=True):
            exits[c] = exit_probability(model, [x for x, lab in zip(gx, gy, strict=True)
                                                if lab == c])
        exits[FILLER] = 1.0 / max(2.0, float(np.mean([len(x) for x in fx])))
        self.exit_prob_ = exits
        self._si = None
        self.mllr_ = None
        self.pointing_ = {}
        self.pointing_fit_ = {}
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "classifier_"):
            raise RuntimeError("this GestureRecognizer is not fitted yet; call fit first")

    @property
    def models(self) -> dict[str, HMM]:
        """Label -> HMM, gestures then the filler."""
        self._check_fitted()
        out = dict(zip(self.classes_, self.classifier_.models_, strict=True))
        out[FILLER] = self.filler_.models_[0]
        return out

    def spotter(self, **overrides: Any) -> WordSpotter:
        """A fresh `WordSpotter` over the current (possibly adapted) models."""
        self._check_fitted()
        m = self.models
        kw = {"insertion_penalty": self.insertion_penalty, "threshold": self.threshold,
              "beam": self.beam, "min_frames": self.min_frames(), "check_every": 3,
              "commit_margin": self.commit_margin,
              "commit_labels": [c for c in self.commit_labels if c in m],
              "max_misfit": self.max_misfit, "misfit_features": MOTION_FEATURES}
        kw.update(overrides)
        return WordSpotter({k: v for k, v in m.items() if k != FILLER}, {FILLER: m[FILLER]},
                           exit_prob=self.exit_prob_, **kw)

    def min_frames(self, min_duration: float | None = None) -> dict[str, int]:
        """Gesture -> the fewest frames a spotted gesture may last: ``min_duration`` (default:
        the recogniser's) times the expected duration of its (possibly adapted) model in the
        spotter's network (`cye.recognition.spotting.expected_frames`), and at least
        ``max(3, n_states // 2)``."""
        self._check_fitted()
        ratio = self.min_duration if min_duration is None else min_duration
        if not (isinstance(ratio, int | float) and 0.0 <= ratio <= 1.0):
            raise ValueError(f"min_duration must be a fraction in [0, 1], got {ratio!r}")
        floor = max(3, self.n_states // 2)
        return {c: max(floor, math.ceil(ratio * expected_frames(m, self.exit_prob_[c]) - 1e-9))
                for c, m in zip(self.classes_, self.classifier_.models_, strict=True)}

    def stream(self, **kwargs: float) -> GestureStream:
        """A streaming session for both gloves (see `GestureStream`)."""
        return GestureStream(self, **kwargs)

    def recognize(self, recording: Recording, **kwargs: float) -> list[Symbol]:
        """Run a recording through a stream, frame by frame, and return all symbols."""
        s = self.stream(**kwargs)
        out: list[Symbol] = []
        for t, left, right in recording.iter_frames():
            out.extend(s.push(t, left, right))
        out.extend(s.flush())
        return out

    def decode_features(self, hand: Hand, t: np.ndarray, F: np.ndarray,
                        frames: np.ndarray | None = None) -> list[Symbol]:
        """Spot gestures in precomputed features (T, 53) of one hand (offline, fast path)."""
        sp = self.spotter()
        dets = sp.decode(F, t)
        return [self._symbol(hand, d, None if frames is None else
                             frames[d.start : d.end + 1]) for d in dets]

    # ------------------------------------------------------------------ symbols
    def _symbol(self, hand: Hand, det: Detection, raw: np.ndarray | None,
                times: np.ndarray | None = None) -> Symbol:
        params: dict[str, float] = {}
        if raw is not None and det.label == "point":
            xy = point_position(raw, hand, calibration=self._calibration(hand),
                                correction=self.pointing_.get(hand),
                                hand_scale=self.hand_scale)
            if xy is not None:
                params = {"x": xy[0], "y": xy[1]}
        elif raw is not None and det.label == "waive":
            dv = waive_motion(raw, times)
            if dv is not None:
                params = {"direction": dv[0], "speed": dv[1]}
        return Symbol(kind="gesture", name=det.label, start=det.start_time, end=det.end_time,
                      confidence=det.confidence, source=hand, params=params)

    # ------------------------------------------------------------------ adaptation
    def adapt(
        self,
        recordings: Sequence[Recording],
        *,
        supervised: bool = True,
        kind: str = "diag",
        n_iter: int = 3,
        ridge: float = 1e-2,
        passes: int = 2,
        max_gestures: int | None = None,
        pointing: bool = True,
    ) -> GestureRecognizer:
        """MLLR-adapt all Gaussian means (gestures and filler, one global transform, HTK's
        HAdapt/HERest) to a new user's recordings.

        Args:
            recordings: the new user's recordings.
            supervised: use their labelled segments (a known transcript); False: the
                recogniser's own transcript, re-recognised ``passes`` times.
            kind: 'diag' (a gain and offset per feature: the glove's calibration), 'full' or
                'bias'.
            n_iter: EM iterations per transform estimate.
            max_gestures: use only the first this many gesture segments (in time order), and
                the non-gesture segments that start before the last of them ends.
            pointing: with supervised points that carry their targets, also estimate the
                `PointingCorrection` of each hand (below).

        The transform always maps the speaker-independent means, so adapting again starts
        afresh; `reset_adaptation` restores them.

        Pointing correction: per hand with points, the offsets are fitted to all its points,
        however large (a glove can be off by 30 deg and more), and applied when the data
        support them: the fit brings the points closer to their targets, leaves them within
        ``pointing_max_rms`` m (RMS) of them (else the points disagree with each other or
        with any wrist offset), turns the wrist by less than 90 deg, and, from a single point
        (which any correction fits exactly), is at most ``pointing_max_unchecked`` rad. A
        refused fit removes that hand's old correction (it may be another user's) and warns
        (UserWarning) with the reason; either way ``pointing_fit_[hand]`` (`PointingFit`)
        tells what was fitted and why it was or was not applied. Hands without points keep
        their correction.
        """
        self._check_fitted()
        if kind not in MLLR_KINDS:
            raise ValueError(f"kind must be one of {MLLR_KINDS}, got {kind!r}")
        if not recordings:
            raise ValueError("need at least one adaptation recording")
        feats = {(i, h): self.features(rec, h) for i, rec in enumerate(recordings)
                 for h in HANDS}
        models = list(self.models.values())
        if self._si is None:
            self._si = [m.emission.means.clone() for m in models]
        work = copy.deepcopy(models)
        for m, mu in zip(work, self._si, strict=True):
            m.emission.means.copy_(mu)
        labels = [*self.classes_, FILLER]
        W = None
        for _ in range(1 if supervised else max(1, int(passes))):
            if supervised:
                segs_by_rec = [(i, s) for i, rec in enumerate(recordings) for s in rec.segments]
            else:  # the current models' own transcript
                segs_by_rec = []
                tmp = self._with_models(work)
                for i, rec in enumerate(recordings):
                    for h in HANDS:
                        for sym in tmp.decode_features(h, rec.t, feats[(i, h)]):
                            a = int(np.searchsorted(rec.t, sym.start - 1e-9))
                            b = int(np.searchsorted(rec.t, sym.end + 1e-9))
                            segs_by_rec.append((i, Segment(sym.name, h, sym.start, sym.end,
                                                           (a, b))))
            gest = [(i, s) for i, s in sorted(segs_by_rec, key=lambda x: x[1].start)
                    if s.name != FILLER]
            if max_gestures is not None:
                gest = gest[: int(max_gestures)]
            chosen = set(map(id, (s for _, s in gest)))
            # the non-gesture frames around the chosen gestures count too (they come free)
            until: dict[int, float] = {}
            for i, s in gest:
                until[i] = max(until.get(i, -math.inf), s.end)
            data: dict[str, list[torch.Tensor]] = {lab: [] for lab in labels}
            for i, s in segs_by_rec:
                if s.name != FILLER and id(s) not in chosen:
                    continue
                if s.name == FILLER and s.start > until.get(i, -math.inf):
                    continue
                x = feats[(i, s.hand)][s.frames[0] : s.frames[1]]
                x = x[np.isfinite(x).all(1)]
                if x.shape[0] >= 2 and s.name in data:
                    data[s.name].append(torch.as_tensor(x, dtype=work[0].dtype))
            if not any(data[lab] for lab in self.classes_):
                raise ValueError("no gesture segments to adapt on")
            W = self._estimate(work, labels, data, kind, int(n_iter), float(ridge))
        self._install(work)
        self.mllr_ = W
        if supervised and pointing:
            self._fit_pointing(recordings, max_gestures)
        return self

    def _estimate(self, work: list[HMM], labels: list[str], data: dict[str, list[torch.Tensor]],
                  kind: str, n_iter: int, ridge: float) -> torch.Tensor:
        D = work[0].n_features
        si_flat = torch.cat([mu.reshape(-1, D) for mu in self._si])
        var = torch.cat([m.emission.diag_covars().reshape(-1, D) for m in work])
        W = None
        with torch.no_grad(), num_threads(1):
            for _ in range(n_iter):
                occ, s1 = [], []
                for m, lab in zip(work, labels, strict=True):
                    o, f = accumulate_mean_stats(m, data[lab])
                    occ.append(o.reshape(-1))
                    s1.append(f.reshape(-1, D))
                W = estimate_transform(si_flat, var, torch.cat(occ), torch.cat(s1), kind=kind,
                                       ridge=ridge)
                for m, mu in zip(work, self._si, strict=True):
                    cls = torch.zeros(mu.shape[:2], dtype=torch.long)
                    m.emission.means.copy_(transform_means(mu, W[None], cls))
        assert W is not None
        return W

    def _install(self, work: list[HMM]) -> None:
        for m, w in zip(self.models.values(), work, strict=True):
            m.emission.means.copy_(w.emission.means)

    def _with_models(self, work: list[HMM]) -> GestureRecognizer:
        tmp = copy.copy(self)
        tmp.classifier_ = copy.copy(self.classifier_)
        tmp.classifier_.models_ = work[:-1]
        tmp.filler_ = copy.copy(self.filler_)
        tmp.filler_.models_ = [work[-1]]
        return tmp

    def reset_adaptation(self) -> GestureRecognizer:
        """Restore the speaker-independent means and forget the pointing correction."""
        self._check_fitted()
        if self._si is not None:
            for m, mu in zip(self.models.values(), self._si, strict=True):
                m.emission.means.copy_(mu)
        self._si = None
        self.mllr_ = None
        self.pointing_ = {}
        self.pointing_fit_ = {}
        return self

    def _fit_pointing(self, recordings: Sequence[Recording], max_gestures: int | None) -> None:
        """Per hand with points at known targets: the wrist pitch/yaw offsets that make the
        points' rays meet their targets (least squares, Gauss-Newton on the 2 offsets with a
        numerical Jacobian), applied or refused by the rule in `adapt`; the outcome is in
        ``pointing_fit_``."""
        pts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {h: [] for h in HANDS}
        # (start, recording) orders them; a two-handed gesture's segments may tie on both
        allg = sorted(((s.start, i, s) for i, r in enumerate(recordings) for s in r.gestures()),
                      key=lambda x: x[:2])
        if max_gestures is not None:
            allg = allg[: int(max_gestures)]
        for _, i, s in allg:
            if s.name == "point" and "x" in s.params:
                pts[s.hand].append((recordings[i].cut(s), np.array([s.params["x"],
                                                                    s.params["y"]])))
        for hand, items in pts.items():
            if not items:
                continue
            fit = self._pointing_fit(hand, items)
            self.pointing_fit_[hand] = fit
            if fit.applied:
                self.pointing_[hand] = fit.correction
            else:
                self.pointing_.pop(hand, None)
                warnings.warn(f"pointing correction of the {hand} hand not applied: "
                              f"{fit.reason}", UserWarning, stacklevel=3)

    def _pointing_fit(self, hand: Hand,
                      items: list[tuple[np.ndarray, np.ndarray]]) -> PointingFit:
        def resid(cv: np.ndarray) -> np.ndarray:
            r = []
            for raw, target in items:
                xy = point_position(raw, hand, calibration=self._calibration(hand),
                                    correction=PointingCorrection(*cv),
                                    hand_scale=self.hand_scale)
                r.append(np.full(2, 5.0) if xy is None else np.subtract(xy, target))
            return np.concatenate(r)

        def rms(r: np.ndarray) -> float:  # floor distance, RMS over the points
            return float(np.sqrt(np.mean(np.sum(r.reshape(-1, 2) ** 2, 1))))

        c = np.zeros(2)
        r0 = resid(c)
        before = rms(r0)
        best, best_rms = c, before
        for _ in range(30):
            J = np.stack([(resid(c + e) - r0) / 1e-4 for e in np.eye(2) * 1e-4], 1)
            step = np.linalg.lstsq(J.T @ J + 1e-3 * np.eye(2), -J.T @ r0, rcond=None)[0]
            step = np.clip(step, -0.2, 0.2)
            c = c + step
            r0 = resid(c)
            if rms(r0) < best_rms:
                best, best_rms = c, rms(r0)
            if np.abs(step).max() < 1e-5:
                break
        n = len(items)
        size = float(np.abs(best).max())
        corr = PointingCorrection(float(best[0]), float(best[1]))
        deg = f"pitch {math.degrees(corr.pitch):+.1f} deg, yaw {math.degrees(corr.yaw):+.1f} deg"
        if size >= math.pi / 2:
            ok, why = False, (f"the fit ({deg}) turns the wrist by 90 deg or more: not a "
                              "calibration offset")
        elif not best_rms < before:
            ok, why = False, (f"no correction brings the points closer to their targets "
                              f"({before:.2f} m RMS)")
        elif best_rms > self.pointing_max_rms:
            ok, why = False, (f"with the best correction ({deg}) the {n} point(s) still miss "
                              f"their targets by {best_rms:.2f} m RMS (> "
                              f"{self.pointing_max_rms:.2f} m): the points disagree")
        elif n == 1 and size > self.pointing_max_unchecked:
            ok, why = False, (f"one point fits any correction exactly, and {deg} exceeds "
                              f"{math.degrees(self.pointing_max_unchecked):.0f} deg: point at "
                              f"a second target with the {hand} hand to confirm it")
        else:
            ok, why = True, (f"{deg} from {n} point(s): floor error {before:.2f} -> "
                             f"{best_rms:.2f} m RMS")
        return PointingFit(hand, n, corr, before, best_rms, ok, why)

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike) -> None:
        """Write the fitted (possibly adapted) recogniser to the folder ``path`` (created if
        need be; its three files are overwritten). No pickle: tensors are raw safetensors
        arrays, everything else JSON in the files' headers (`cye.recognition.hmm.io`).

        Format (recogniser version 1)::

            path/
              recognizer.safetensors  header (format "cye.GestureRecognizer"):
                  version             the safetensors container version (hmm.io)
                  recognizer_version  1
                  config              constructor arguments except ``calibration``
                  classes             gesture names, in the order of the gesture models
                  filler              the filler model's label
                  exit_prob           label -> exit probability of the spotter
                  calibrated_hands    hands with a user calibration (below)
                  adapted             whether speaker-independent means are kept (MLLR)
                  pointing            hand -> {"pitch", "yaw"}: the pointing corrections
                tensors:
                  calibration.<hand>.gain, calibration.<hand>.offset   (22,) float64
                      the glove calibration of each calibrated hand: with ``hand_scale``
                      (config) all the features depend on; they have no fitted
                      normalisation of their own
                  si_means.<i>   speaker-independent means of model i (the gestures in
                      ``classes`` order, then the filler), if adapted
                  mllr.W         the global MLLR transform (D, D+1), if adapted
              gestures.safetensors    `HMMClassifier.save` of the gesture models (current,
                                      possibly adapted, means)
              filler.safetensors      `HMMClassifier.save` of the filler model
        """
        self._check_fitted()
        folder = Path(path)
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{folder} exists and is not a folder")
        folder.mkdir(parents=True, exist_ok=True)
        config = {}
        for k in _CONFIG:
            v = getattr(self, k)
            config[k] = v.item() if isinstance(v, np.generic) else v
        tensors: dict[str, torch.Tensor] = {}
        for hand, cal in sorted(self.calibration.items()):
            tensors[f"calibration.{hand}.gain"] = torch.as_tensor(cal.gain, dtype=torch.float64)
            tensors[f"calibration.{hand}.offset"] = torch.as_tensor(cal.offset,
                                                                    dtype=torch.float64)
        adapted = self._si is not None
        if adapted:
            for i, mu in enumerate(self._si):
                tensors[f"si_means.{i}"] = mu
            if self.mllr_ is not None:
                tensors["mllr.W"] = self.mllr_
        header = {
            "format": _FORMAT,
            "recognizer_version": _VERSION,
            "config": config,
            "classes": list(self.classes_),
            "filler": FILLER,
            "exit_prob": {str(k): float(v) for k, v in self.exit_prob_.items()},
            "calibrated_hands": sorted(self.calibration),
            "adapted": adapted,
            "pointing": {h: {"pitch": float(c.pitch), "yaw": float(c.yaw)}
                         for h, c in sorted(self.pointing_.items())},
        }
        self.classifier_.save(folder / _FILES["gestures"])
        self.filler_.save(folder / _FILES["filler"])
        save_tensors(folder / _FILES["recognizer"], tensors, header)

    @classmethod
    def load(cls, path: str | os.PathLike) -> GestureRecognizer:
        """Read a recogniser written by `save` (a folder). A missing folder raises
        FileNotFoundError; a missing, corrupt or truncated file in it, a wrong version, or a
        missing, inconsistent or out-of-range entry (config values, calibrations, model
        parameters: `cye.recognition.hmm.io.check_hmm`) raises ValueError naming the file and
        the entry. Reads only
        safetensors arrays and JSON: never pickle, never executes code."""
        folder = Path(path)
        if not folder.exists():
            raise FileNotFoundError(f"no such gesture recogniser folder: {folder}")
        if not folder.is_dir():
            raise ValueError(f"{folder} is not a gesture recogniser folder (see "
                             "GestureRecognizer.save)")
        files = {k: folder / v for k, v in _FILES.items()}
        for f in files.values():
            if not f.is_file():
                raise ValueError(f"{f} is missing: {folder} is not a complete gesture "
                                 "recogniser folder")
        main = files["recognizer"]
        with errors_naming(main):
            tensors, header = load_tensors(main, expect_format=_FORMAT)
            version = header["recognizer_version"]
            if version != _VERSION:
                raise ValueError(f"recogniser version {version!r}, this code reads {_VERSION}")
            if header["filler"] != FILLER:
                raise ValueError(f"filler label {header['filler']!r}, expected {FILLER!r}")
            config = dict(header["config"])
            config.setdefault("max_misfit", None)  # saved before the check existed: as then
            unknown = sorted(set(config) - set(_CONFIG))
            if unknown:
                raise ValueError(f"unknown config entries {unknown}")
            _check_config(config)
            calibration = {}
            for h in header["calibrated_hands"]:
                if h not in HANDS:
                    raise ValueError(f"calibrated_hands names an unknown hand {h!r}")
                try:
                    calibration[h] = GloveCalibration(tensors[f"calibration.{h}.gain"].numpy(),
                                                      tensors[f"calibration.{h}.offset"].numpy())
                except ValueError as exc:
                    raise ValueError(f"calibration.{h}: {exc}") from None
            rec = cls(**config, calibration=calibration)
        with errors_naming(files["gestures"]):
            rec.classifier_ = HMMClassifier.load(files["gestures"])
        with errors_naming(files["filler"]):
            rec.filler_ = HMMClassifier.load(files["filler"])
            if [str(c) for c in rec.filler_.classes_] != [FILLER] or \
                    len(rec.filler_.models_) != 1:
                raise ValueError(f"the filler classifier must hold one {FILLER!r} model")
        with errors_naming(main):
            classes = [str(c) for c in header["classes"]]
            if classes != [str(c) for c in rec.classifier_.classes_]:
                raise ValueError(f"gesture names {classes} do not match those of "
                                 f"{files['gestures'].name}")
            rec.classes_ = classes
            exits = {str(k): float(v) for k, v in header["exit_prob"].items()}
            bad = sorted(k for k, v in exits.items() if not 0.0 < v <= 1.0)
            if bad:
                raise ValueError(f"exit_prob of {bad} must lie in (0, 1]")
            if set(exits) != {*classes, FILLER}:
                raise ValueError(f"exit_prob has labels {sorted(exits)}, expected "
                                 f"{sorted({*classes, FILLER})}")
            rec.exit_prob_ = exits
            models = list(rec.models.values())
            D = {m.n_features for m in models}
            if len(D) != 1:
                raise ValueError(f"the models have different feature dimensions {sorted(D)}")
            rec._si = None
            rec.mllr_ = None
            if header["adapted"]:
                si = [tensors[f"si_means.{i}"] for i in range(len(models))]
                for i, (m, mu) in enumerate(zip(models, si, strict=True)):
                    if mu.shape != m.emission.means.shape:
                        raise ValueError(f"si_means.{i} has shape {tuple(mu.shape)}, the model "
                                         f"has means {tuple(m.emission.means.shape)}")
                    if not bool(torch.isfinite(mu).all()):
                        raise ValueError(f"si_means.{i} has NaN or infinite values")
                rec._si = [mu.to(dtype=m.dtype, device=m.device)
                           for m, mu in zip(models, si, strict=True)]
                if "mllr.W" in tensors:
                    rec.mllr_ = tensors["mllr.W"]
            pointing = {}
            for h, c in header["pointing"].items():
                if h not in HANDS:
                    raise ValueError(f"pointing correction for unknown hand {h!r}")
                pitch, yaw = float(c["pitch"]), float(c["yaw"])
                if not (abs(pitch) < math.pi and abs(yaw) < math.pi):
                    raise ValueError(f"pointing.{h} must be finite offsets below pi rad, got "
                                     f"pitch {pitch!r}, yaw {yaw!r}")
                pointing[h] = PointingCorrection(pitch, yaw)
            rec.pointing_ = pointing
        return rec

    # ------------------------------------------------------------------ evaluation
    def score_recordings(self, recordings: Sequence[Recording]) -> dict[str, float]:
        """Stream symbol accuracy over recordings (see `stream_accuracy`), fast offline path."""
        tot = {"N": 0.0, "S": 0.0, "D": 0.0, "I": 0.0}
        for rec in recordings:
            syms = []
            for h in HANDS:
                syms += self.decode_features(h, rec.t, self.features(rec, h))
            r = stream_accuracy(rec.segments, syms)
            for k in tot:
                tot[k] += r[k]
        return {"accuracy": 1.0 - (tot["S"] + tot["D"] + tot["I"]) / max(tot["N"], 1.0), **tot}


_FORMAT = "cye.GestureRecognizer"
_VERSION = 1
_FILES = {"recognizer": "recognizer.safetensors", "gestures": "gestures.safetensors",
          "filler": "filler.safetensors"}
_CONFIG = ("n_states", "n_mix", "max_jump", "covariance_type", "filler_states", "filler_mix",
           "n_iter", "filler_iter", "insertion_penalty", "threshold", "min_duration",
           "max_misfit", "beam",
           "commit_margin", "commit_labels", "hand_scale", "random_state")


_FLOAT_CONFIG = {"insertion_penalty": (-math.inf, 0.0), "threshold": (0.0, 1.0),
                 "min_duration": (0.0, 1.0),
                 "beam": (1e-9, math.inf), "hand_scale": (1e-9, math.inf)}
_OPTIONAL_FLOAT_CONFIG = ("commit_margin", "max_misfit")  # None (off) or a number > 0
_INT_CONFIG = {"n_states": 1, "n_mix": 1, "max_jump": 1, "filler_states": 1, "filler_mix": 1,
               "n_iter": 0, "filler_iter": 0}


def _check_config(config: dict[str, Any]) -> None:
    """Raise ValueError naming the entry of a saved recogniser's config that has the wrong
    type or lies out of range."""
    for key, value in config.items():
        if key in _INT_CONFIG:
            if isinstance(value, bool) or not isinstance(value, int) or value < _INT_CONFIG[key]:
                raise ValueError(f"config.{key} must be an integer >= {_INT_CONFIG[key]}, got "
                                 f"{value!r}")
        elif key in _FLOAT_CONFIG or key in _OPTIONAL_FLOAT_CONFIG:
            if key in _OPTIONAL_FLOAT_CONFIG and value is None:
                continue
            lo, hi = _FLOAT_CONFIG.get(key, (1e-9, math.inf))
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"config.{key} must be a finite number in [{lo:g}, {hi:g}], "
                                 f"got {value!r}")
        elif key == "covariance_type" and value not in ("diag", "full"):
            raise ValueError(f"config.covariance_type must be 'diag' or 'full', got {value!r}")
        elif key == "commit_labels" and not (
                isinstance(value, list) and all(isinstance(v, str) for v in value)):
            raise ValueError(f"config.commit_labels must be a list of labels, got {value!r}")
        elif key == "random_state" and (isinstance(value, bool) or not isinstance(value, int)):
            raise ValueError(f"config.random_state must be an integer, got {value!r}")


class _HandDecoder:
    def __init__(self, rec: GestureRecognizer, hand: Hand, max_gap: float) -> None:
        self.rec, self.hand, self.max_gap = rec, hand, max_gap
        self.fe = FeatureExtractor(hand, rec._calibration(hand), max_gap=max_gap)
        self.sp = rec.spotter()
        H = self.sp.history
        self.raw = np.full((H, FRAME_SIZE), np.nan)
        self.times = np.zeros(H)
        self.last_t: float | None = None
        self.n_gaps = 0
        self.n_filled = 0
        self.n_dropped = 0

    def _record(self, t: float, frame: np.ndarray | None) -> None:
        n = self.sp.n_frames  # index the spotter gives this frame
        slot = n % self.sp.history
        self.raw[slot] = np.nan if frame is None else frame
        self.times[slot] = t

    def push(self, t: float, frame: np.ndarray) -> list[Symbol]:
        t, x = check_frame(self.hand, t, frame, self.last_t)
        out: list[Symbol] = []
        if self.last_t is not None:
            gap = t - self.last_t
            if gap > self.max_gap:
                out.extend(self.flush())
                self.n_gaps += 1
            elif gap > 1.5 / RATE:
                k = int(round(gap * RATE)) - 1
                for j in range(1, k + 1):
                    tj = self.last_t + gap * j / (k + 1)
                    self._record(tj, None)
                    out.extend(self._symbols(self.sp.push(None, tj)))
                    self.n_filled += 1
        dropped = self.fe.n_dropped
        f = self.fe.push(t, x)
        if self.fe.n_dropped > dropped:  # no device reading: neither decoded nor measured
            if self.n_dropped == 0:
                warnings.warn(f"{self.hand} glove frame at t = {t:.3f} s dropped: "
                              f"{frame_fault(x)} (further drops are counted in "
                              "GestureStream.stats)", UserWarning, stacklevel=3)
            self.n_dropped += 1
            self._record(t, None)
        else:
            self._record(t, x)
        out.extend(self._symbols(self.sp.push(f, t)))
        self.last_t = t
        return out

    def _symbols(self, dets: list[Detection]) -> list[Symbol]:
        out = []
        H = self.sp.history
        for d in dets:
            a = max(d.start, d.end - H + 1)
            rows = np.arange(a, d.end + 1) % H
            out.append(self.rec._symbol(self.hand, d, self.raw[rows], self.times[rows]))
        return out

    def flush(self) -> list[Symbol]:
        out = self._symbols(self.sp.flush())
        self.fe.reset()
        self.last_t = None
        self.raw[:] = np.nan
        return out


class GestureStream:
    """A streaming session over both gloves (see the module docstring for faults).

    Args:
        recognizer: a fitted `GestureRecognizer` (its models at the time of the call).
        max_gap: longest gap (s) between a glove's frames that is bridged with missing frames.
        timeout: `tick` ends a glove's stream after this many silent seconds.
    """

    def __init__(self, recognizer: GestureRecognizer, *, max_gap: float = 0.5,
                 timeout: float = 0.5) -> None:
        recognizer._check_fitted()
        if not (max_gap > 0 and timeout > 0):
            raise ValueError("max_gap and timeout must be > 0")
        self.timeout = float(timeout)
        self.hands = {h: _HandDecoder(recognizer, h, float(max_gap)) for h in HANDS}

    def push(self, t: float, left: np.ndarray | None = None,
             right: np.ndarray | None = None) -> list[Symbol]:
        """Frames of both gloves at time ``t`` (None: that glove sent nothing); returns the
        symbols that became final, ordered by end time."""
        out: list[Symbol] = []
        for hand, frame in (("left", left), ("right", right)):
            if frame is not None:
                out.extend(self.hands[hand].push(t, frame))
        return sorted(out, key=lambda s: s.end)

    def push_hand(self, hand: Hand, t: float, frame: np.ndarray) -> list[Symbol]:
        """One glove's frame at time ``t``."""
        if hand not in self.hands:
            raise ValueError(f"hand must be 'left' or 'right', got {hand!r}")
        return self.hands[hand].push(t, frame)

    def tick(self, now: float) -> list[Symbol]:
        """Call now and then with the current time: a glove silent for more than ``timeout``
        seconds has its stream ended and its pending symbols returned."""
        out: list[Symbol] = []
        for dec in self.hands.values():
            if dec.last_t is not None and now - dec.last_t > self.timeout:
                out.extend(dec.flush())
                dec.n_gaps += 1
        return sorted(out, key=lambda s: s.end)

    def flush(self) -> list[Symbol]:
        """End both streams; return every pending symbol."""
        out: list[Symbol] = []
        for dec in self.hands.values():
            out.extend(dec.flush())
        return sorted(out, key=lambda s: s.end)

    @property
    def stats(self) -> dict[str, dict[str, int]]:
        """Per hand: frames decoded, missing frames (dropped and bridged ones included),
        bridged frames, dropped frames (no device reading), gaps/timeouts, restarts."""
        return {h: {"frames": d.sp.n_frames, "missing": d.sp.n_missing, "filled": d.n_filled,
                    "dropped": d.n_dropped, "gaps": d.n_gaps, "restarts": d.sp.n_restarts}
                for h, d in self.hands.items()}
