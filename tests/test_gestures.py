"""The gesture recogniser: glove streams -> parameterised `Symbol`s (cye.recognition.gestures)."""

import math

import numpy as np
import pytest
import torch

from cye.recognition import GestureRecognizer
from cye.recognition.gestures import point_position, stream_accuracy, waive_motion
from cye.recognition.glove import (
    FRAME_SIZE,
    GESTURES,
    HANDS,
    GestureEvent,
    generate_recording,
    sample_user,
)
from cye.types import Symbol

# the per-frame recursions are 10-50x slower with torch intra-op threads on shared cores
pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(100)
    users = [sample_user(rng, i) for i in range(6)]
    train = [generate_recording(u, 21, rng) for u in users[:5]]
    rec = GestureRecognizer(n_iter=5).fit(train)
    return rec, users, rng


@pytest.fixture(scope="module")
def new_user(trained):
    rec, users, _ = trained
    rng = np.random.default_rng(7)
    u = sample_user(rng, 99)
    return u, generate_recording(u, 21, rng)


def test_symbols_from_a_held_out_users_stream(trained, new_user):
    rec, _, _ = trained
    _, stream = new_user
    syms = rec.recognize(stream)
    assert all(isinstance(s, Symbol) and s.kind == "gesture" and s.name in GESTURES
               and s.source in HANDS and 0 < s.confidence <= 1 for s in syms)
    acc = stream_accuracy(stream.segments, syms)
    assert acc["N"] == len(stream.gestures()) and acc["accuracy"] >= 0.85
    # every hit is placed at its reference segment's time
    for ref in stream.gestures():
        hit = [s for s in syms if s.source == ref.hand and s.name == ref.name
               and s.start < ref.end and ref.start < s.end]
        if hit:
            assert abs(hit[0].start - ref.start) < 0.35 and abs(hit[0].end - ref.end) < 0.35


def test_streaming_equals_offline_decoding(trained, new_user):
    rec, _, _ = trained
    _, stream = new_user
    online = rec.recognize(stream)
    offline = []
    for h in HANDS:
        offline += rec.decode_features(h, stream.t, rec.features(stream, h), stream.frames[h])
    key = sorted((s.source, s.name, round(s.start, 6), round(s.end, 6)) for s in online)
    assert key == sorted((s.source, s.name, round(s.start, 6), round(s.end, 6)) for s in offline)


def test_point_and_waive_parameters():
    rng = np.random.default_rng(21)
    u = sample_user(rng, calibration_error=0.0)  # a calibrated glove
    script = [GestureEvent("point", "right", target=(2.0, 3.0)),
              GestureEvent("point", "left"),
              GestureEvent("waive", "right", direction=1.0),
              GestureEvent("waive", "left", direction=-2.5)]
    r = generate_recording(u.at((3.0, 1.5), math.pi / 2), script, rng)
    for s in r.gestures():
        raw = r.cut(s)
        if s.name == "point":
            xy = point_position(raw, s.hand, hand_scale=u.hand_scale)
            assert math.dist(xy, (s.params["x"], s.params["y"])) < 0.12
        else:
            d, v = waive_motion(raw)
            err = math.remainder(d - s.params["direction"], 2 * math.pi)
            assert abs(err) < math.radians(12)
            assert v == pytest.approx(s.params["speed"], rel=0.3)
    assert r.gestures()[0].params == {"x": 2.0, "y": 3.0}
    assert point_position(np.full((5, FRAME_SIZE), np.nan), "left") is None
    assert waive_motion(np.zeros((2, FRAME_SIZE))) is None


def test_recognised_points_carry_the_floor_position(trained):
    rec, _, _ = trained
    rng = np.random.default_rng(22)
    u = sample_user(rng, calibration_error=0.0)
    script = [GestureEvent("point", h) for h in ("right", "left", "right")] + [
        GestureEvent("point", "both"), GestureEvent("grasp", "both"),
        GestureEvent("waive", "right", direction=0.3)]
    r = generate_recording(u, script, rng)
    syms = rec.recognize(r)
    points = [s for s in syms if s.name == "point"]
    assert len(points) >= 4
    for s in points:
        ref = [g for g in r.gestures(s.source) if g.name == "point" and g.start < s.end
               and s.start < g.end][0]
        assert math.dist((s.params["x"], s.params["y"]), (ref.params["x"],
                                                          ref.params["y"])) < 0.15
    # two-handed gestures arrive as one symbol per hand, overlapping in time
    grasps = [s for s in syms if s.name == "grasp"]
    assert {s.source for s in grasps} == {"left", "right"}
    assert grasps[0].start < grasps[1].end and grasps[1].start < grasps[0].end
    waives = [s for s in syms if s.name == "waive"]
    assert waives and abs(math.remainder(waives[0].params["direction"] - 0.3, 2 * math.pi)) < 0.3
    assert waives[0].params["speed"] > 0


def test_mllr_adapts_to_a_new_user_from_ten_gestures(trained, new_user):
    rec, _, _ = trained
    u, stream = new_user
    rng = np.random.default_rng(8)
    script = [GestureEvent(g, "right") for g in GESTURES] + [
        GestureEvent("point", "left"), GestureEvent("grasp", "left"),
        GestureEvent("open", "left")]
    adapt = generate_recording(u, script, rng)
    X, y = rec.segments([stream], include_filler=False)

    def mean_loglik():
        ll = rec.classifier_.log_likelihoods(X)
        idx = [list(rec.classifier_.classes_).index(c) for c in y]
        return float(np.mean(ll[np.arange(len(y)), idx]) / np.mean([len(x) for x in X]))

    before = mean_loglik()
    acc_before = rec.score_recordings([stream])["accuracy"]
    si = [m.emission.means.clone() for m in rec.models.values()]
    rec.adapt([adapt], kind="diag", max_gestures=10)
    after = mean_loglik()
    acc_after = rec.score_recordings([stream])["accuracy"]
    assert after > before + 1.0  # nats per frame
    assert acc_after >= acc_before
    assert set(rec.pointing_) <= {"left", "right"} and rec.mllr_ is not None
    rec.reset_adaptation()
    assert all(torch.equal(m.emission.means, mu) for m, mu in zip(rec.models.values(), si,
                                                                     strict=True))
    assert rec.pointing_ == {}
    # unsupervised: the recogniser's own transcript
    rec.adapt([adapt], supervised=False, kind="diag", passes=1)
    assert mean_loglik() > before
    rec.reset_adaptation()
    with pytest.raises(ValueError):
        rec.adapt([adapt], kind="affine")


def test_pointing_correction_from_points_at_known_targets(trained):
    rec, _, _ = trained
    rng = np.random.default_rng(31)
    u = sample_user(rng, calibration_error=2.0)  # a badly calibrated glove
    calib = generate_recording(u, [GestureEvent("point", h) for h in ("right", "left") * 2],
                               rng)
    test = generate_recording(u, [GestureEvent("point", h) for h in ("right", "left") * 3],
                              rng)

    def errors():
        out = []
        for s in test.gestures():
            xy = point_position(test.cut(s), s.hand, correction=rec.pointing_.get(s.hand))
            out.append(math.dist(xy, (s.params["x"], s.params["y"])) if xy else 10.0)
        return np.median(out)

    before = errors()
    rec.adapt([calib], kind="bias")
    after = errors()
    rec.reset_adaptation()
    assert set(rec.pointing_) == set() and after < 0.5 * before and after < 0.2


def test_device_faults_in_the_stream(trained, new_user):
    rec, _, _ = trained
    _, stream = new_user
    # frames lost in transmission are bridged
    lossy = stream.drop_frames(np.random.default_rng(0), 0.05)
    st = rec.stream()
    syms = []
    for t, left, right in lossy.iter_frames():
        syms += st.push(t, left, right)
    syms += st.flush()
    assert stream_accuracy(lossy.segments, syms)["accuracy"] >= 0.8
    assert st.stats["right"]["filled"] > 0
    # bad frames: clear errors, and the stream goes on
    st = rec.stream()
    frames = list(stream.iter_frames())
    st.push(*frames[0])
    with pytest.raises(ValueError, match="shape"):
        st.push(frames[1][0], frames[1][1][:10], None)
    with pytest.raises(ValueError, match="increase"):
        st.push(frames[0][0], frames[0][1], None)
    nan = np.full(FRAME_SIZE, np.nan)
    st.push(frames[1][0], nan, nan)
    # the right glove stops sending in the middle of the stream
    g = [s for s in stream.gestures("right")][2]
    cut = g.frames[1] + 5
    out = []
    for t, left, right in frames[2:cut]:
        out += st.push(t, left, right)
    out += st.tick(frames[cut][0] + 1.0)  # both gloves silent for a second
    assert any(s.name == g.name and s.source == "right" and abs(s.end - g.end) < 0.5
               for s in out)
    assert st.stats["right"]["gaps"] == 1
    more = []
    for t, left, right in frames[cut + 120 :]:  # it comes back: a new stream
        more += st.push(t, left, right)
    more += st.flush()
    assert all(s.start > frames[cut][0] for s in more)
    assert all(np.isfinite(s.confidence) for s in out + more)
    with pytest.raises(ValueError):
        st.push_hand("foot", 0.0, frames[0][1])


def test_unfitted_and_bad_arguments():
    with pytest.raises(RuntimeError):
        GestureRecognizer().stream()
    with pytest.raises(ValueError):
        GestureRecognizer().fit([])
