"""Rejection of the gesture recogniser (cye.recognition.gestures, "Rejection"): the confidence
threshold, the duration bound relative to each gesture model's expected duration, and the
motion misfit bound."""

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from cye.recognition import GestureRecognizer
from cye.recognition.gestures import stream_accuracy
from cye.recognition.glove import HANDS, GestureEvent, generate_recording, sample_user
from cye.recognition.spotting import expected_frames

pytestmark = pytest.mark.usefixtures("one_torch_thread")

UNKNOWN = ("turn", "precision_grasp")


@pytest.fixture(scope="module")
def open_set():
    """A recogniser trained on 5 simulated users without two of the gestures, which are then
    unknown to it; and a held-out user."""
    rng = np.random.default_rng(21)
    users = [sample_user(rng, i) for i in range(6)]
    train = [generate_recording(u, 21, rng) for u in users[:5]]
    train = [replace(r, segments=[s for s in r.segments if s.name not in UNKNOWN])
             for r in train]
    return GestureRecognizer(n_iter=5).fit(train), users[5], rng


def _symbols(rec, recording):
    return [s for h in HANDS for s in rec.decode_features(h, recording.t,
                                                          rec.features(recording, h))]


def test_min_frames_are_a_fraction_of_each_models_expected_duration(open_set):
    rec, _, _ = open_set
    floor = max(3, rec.n_states // 2)
    bounds = rec.min_frames()
    assert set(bounds) == set(rec.classes_)
    for c, m in zip(rec.classes_, rec.classifier_.models_, strict=True):
        expect = expected_frames(m, rec.exit_prob_[c])
        assert bounds[c] == max(floor, math.ceil(rec.min_duration * expect - 1e-9))
    # the slow gestures (waive's strokes) get a longer bound than a quick fist
    assert bounds["waive"] > bounds["grasp"]
    assert rec.min_frames(0.0) == dict.fromkeys(rec.classes_, floor)
    for bad in (-0.1, 1.5, float("nan"), "0.5"):
        with pytest.raises(ValueError, match="min_duration"):
            rec.min_frames(bad)


def test_no_emitted_gesture_is_shorter_than_its_bound(open_set):
    rec, user, _ = open_set
    stream = generate_recording(user, 14, np.random.default_rng(3))
    bounds = rec.min_frames()
    syms = _symbols(rec, stream)
    dt = stream.t[1] - stream.t[0]
    assert syms
    for s in syms:
        assert round((s.end - s.start) / dt) + 1 >= bounds[s.name]


def test_unknown_gestures_and_idle_motion_are_rejected_and_the_vocabulary_kept(open_set):
    rec, user, _ = open_set
    rng = np.random.default_rng(5)
    unknown = generate_recording(user, [GestureEvent(g, h) for g in UNKNOWN
                                        for h in ("left", "right", "right")], rng)
    idle = generate_recording(user, [], rng, lead=30.0, tail=0.0)
    known = generate_recording(user, [GestureEvent(g, h) for g in rec.classes_
                                      for h in ("left", "right")], rng)
    # with the defaults at most one false symbol on 6 unknown gestures and 30 s of idle motion
    assert len(_symbols(rec, unknown)) + len(_symbols(rec, idle)) <= 1
    # while the vocabulary is still recognised
    assert stream_accuracy(known.segments, _symbols(rec, known))["accuracy"] >= 0.9


def test_the_default_duration_bound_keeps_the_vocabularys_confident_performances(open_set):
    rec, user, _ = open_set
    stream = generate_recording(user, [GestureEvent(g, h) for g in rec.classes_
                                       for h in ("left", "right")], np.random.default_rng(8))
    bounds = rec.min_frames()
    lengths = []  # frames of each performed gesture's longest confident detection of its label
    for h in HANDS:
        sp = rec.spotter(min_frames=rec.min_frames(0.0))  # the threshold on, the bound off
        found = sp.decode(rec.features(stream, h), stream.t)
        for g in stream.gestures(h):
            n = [d.end - d.start + 1 for d in found if d.label == g.name
                 and d.start_time < g.end and g.start < d.end_time]
            if n:
                lengths.append((g.name, max(n)))
    assert len(lengths) >= 0.8 * len(stream.gestures())
    kept = [n >= bounds[c] for c, n in lengths]
    assert sum(kept) >= len(kept) - 1  # the bound drops at most one performance


@pytest.fixture(scope="module")
def agent_open_set():
    """The agent's default recogniser (`simulated_recordings`, 16 users) trained without the
    unknown gestures."""
    from cye.recognition.simulated import simulated_recordings

    train = [replace(r, segments=[s for s in r.segments if s.name not in UNKNOWN])
             for r in simulated_recordings(0)]
    return GestureRecognizer(n_iter=5).fit(train)


def test_turns_taken_for_power_grasps_are_rejected_by_the_misfit_bound(agent_open_set):
    """A recogniser without the turn explains many users' turns (a grip, the wrist rolling) as
    a power grasp (a grip held still), at full confidence and length: only the motion tells."""
    rec = agent_open_set
    unbounded = copy.deepcopy(rec)
    unbounded.max_misfit = None
    rng = np.random.default_rng(99)
    false = {"bounded": 0, "unbounded": 0}
    kept = {"bounded": 0, "unbounded": 0}
    for i in range(8):
        user = sample_user(rng, 100 + i)
        turns = generate_recording(user, [GestureEvent("turn", h) for h in
                                          ("left", "right") * 3], np.random.default_rng(i))
        known = generate_recording(user, [GestureEvent(g, h) for g in rec.classes_
                                          for h in ("left", "right")],
                                   np.random.default_rng(50 + i))
        for name, r in (("bounded", rec), ("unbounded", unbounded)):
            false[name] += len(_symbols(r, turns))
            kept[name] += len(_symbols(r, known))
    assert false["unbounded"] >= 8  # 48 turns: the threshold and duration bound pass many
    assert false["bounded"] <= 2
    assert kept["bounded"] >= kept["unbounded"] - 2  # of 80 vocabulary gestures
