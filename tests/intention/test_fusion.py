"""Fusion of timed words and gestures into task requests (Table 2, §4.1 scenarios)."""

import json
import math

import pytest

from cye.intention.fusion import FusionConfig, FusionEngine, Window, fuse, requests
from cye.intention.semantics import load_semantics, to_primitive
from cye.recognition.speech import TextRecognizer
from cye.types import AreaCoverage, Goto, Move, Pose, Stop, Symbol, Vacuum

POSE = Pose(0.0, 0.0, 0.0)
TEXT = TextRecognizer()


def say(text, t0=0.0):
    return TEXT.recognize(text, t0=t0)


def point(t, x=1.0, y=2.0, hand="right", d=0.4):
    return Symbol("gesture", "point", t, t + d, 1.0, hand, {"x": x, "y": y})


def gesture(name, t, hand="right", d=0.4, **params):
    return Symbol("gesture", name, t, t + d, 1.0, hand, params)


def tasks(symbols, **kw):
    pose = kw.pop("pose", POSE)
    cfg = FusionConfig(**kw) if kw else None
    return requests(fuse(symbols, config=cfg, pose=pose))


def kinds(events):
    return [e.kind for e in events]


@pytest.fixture(scope="module")
def sem():
    return load_semantics()


# ------------------------------------------------------------------ Table 2, row by row


def test_go_there_with_point_is_goto(sem):
    """§3.1: 'Go There' to the 'Yellow Robot' with a Point (scenario 1 of §4.1)."""
    words = say("yellow robot go there")
    there = words[-1]
    (r,) = tasks(words + [point(there.start + 0.1, 2.5, 3.0)])
    assert r.task == "goto" and to_primitive(r) == Goto(2.5, 3.0)
    assert r.priority == sem.priority("goto")
    assert {s.name for s in r.sources} == {"yellow", "robot", "go", "there", "point"}


@pytest.mark.parametrize("deictic", ["this", "that", "there", "here"])
@pytest.mark.parametrize("verb", ["go", "go to", "goto"])
def test_every_deictic_binds(verb, deictic):
    (r,) = tasks(say(f"{verb} {deictic}") + [point(0.2, 4.0, 1.0)])
    assert to_primitive(r) == Goto(4.0, 1.0)


def test_stop_by_voice_and_by_two_fists(sem):
    (r,) = tasks(say("stop"))
    assert to_primitive(r) == Stop() and r.priority == sem.priority("stop")
    (r,) = tasks([gesture("grasp", 1.0, "left"), gesture("grasp", 1.3, "right")])
    assert r.task == "stop" and len(r.sources) == 2
    (r,) = tasks([gesture("grasp", 1.0, "both")])  # one two-handed symbol
    assert r.task == "stop"


def test_one_fist_or_fists_too_far_apart_is_rejected():
    ev = fuse([gesture("grasp", 1.0, "left")])
    assert kinds(ev) == ["rejected"] and "both hands" in ev[0].reason
    ev = fuse([gesture("grasp", 1.0, "left"), gesture("grasp", 3.0, "right")])
    assert kinds(ev) == ["rejected", "rejected"]
    assert requests(ev) == []
    # two fists of the same hand are not two hands
    assert tasks([gesture("grasp", 1.0, "left"), gesture("grasp", 1.1, "left")]) == []


@pytest.mark.parametrize(
    "text,v_sign,direction",
    [("go forward", 1, 0.0), ("move back", -1, 0.0), ("go backward", -1, 0.0),
     ("move left", 1, math.pi / 2), ("go right", 1, -math.pi / 2)],  # fmt: skip
)
def test_go_or_move_with_direction(sem, text, v_sign, direction):
    (r,) = tasks(say(text))
    m = to_primitive(r)
    assert isinstance(m, Move)
    assert m.v == pytest.approx(v_sign * sem.defaults["move_speed"])
    assert m.direction == pytest.approx(direction)
    assert r.priority == sem.priority("move") > sem.priority("goto")


def test_waive_alone_is_move_in_robot_frame():
    w = gesture("waive", 1.0, direction=1.0, speed=1.6)
    (r,) = tasks([w], pose=Pose(0, 0, 0.7))
    m = to_primitive(r)
    assert m.v == pytest.approx(0.15 * 1.6) and m.direction == pytest.approx(0.3)


def test_waive_behind_the_robot_backs_up():
    w = gesture("waive", 1.0, direction=math.pi, speed=1.6)  # robot faces +x, waive toward -x
    (r,) = tasks([w], pose=Pose(0, 0, 0.0))
    assert r.params["v"] == pytest.approx(-0.24) and abs(r.params["direction"]) < 1e-9
    (r,) = tasks([w], pose=Pose(0, 0, 0.0), reverse_behind=False)
    assert r.params["v"] == pytest.approx(0.24) and abs(r.params["direction"]) == pytest.approx(
        math.pi
    )


def test_waive_speed_is_a_fraction_of_the_hands_within_the_tables_bounds(sem):
    """Table 2's Waive row: v = waive_gain x the hand's speed, kept within
    [waive_min_speed, waive_max_speed] (assets/semantics.json says why)."""
    d = sem.defaults
    for speed, want in ((3.0, d["waive_max_speed"]), (0.2, d["waive_min_speed"]),
                        (1.5, d["waive_gain"] * 1.5), (0.0, d["waive_min_speed"])):
        (r,) = tasks([gesture("waive", 0.0, direction=0.0, speed=speed)])
        assert r.params["v"] == pytest.approx(want), speed
        assert r.params["duration"] == d["waive_duration"]


def test_a_bounded_parameter_stays_under_the_robots_limit():
    from cye.intention.semantics import DEFAULT_PATH, SemanticsError, load_semantics

    data = json.loads(DEFAULT_PATH.read_text(encoding="utf-8"))
    (r,) = requests(FusionEngine().process(
        [gesture("waive", 0.0, direction=0.0, speed=100.0)], pose=POSE))
    assert r.params["v"] == pytest.approx(data["defaults"]["waive_max_speed"])
    # a table whose bound would go past the robot's limit is refused, not clipped silently
    data["defaults"]["waive_max_speed"] = 5.0
    with pytest.raises(SemanticsError, match="max_speed"):
        load_semantics(data)


def test_waive_without_pose_is_rejected_not_guessed():
    ev = FusionEngine().process([gesture("waive", 0.0, direction=0.5, speed=0.3)])
    assert kinds(ev) == ["rejected"] and "pose" in ev[0].reason


def test_go_plus_waive_merges_into_the_waive_move():
    ev = fuse(say("go") + [gesture("waive", 0.1, direction=0.0, speed=0.3)], pose=POSE)
    assert kinds(ev) == ["task", "merged"]
    assert ev[1].request is ev[0].request and ev[1].entry == "move.go_waive"


def test_bare_go_without_waive_is_rejected():
    ev = fuse(say("go"), pose=POSE)
    assert kinds(ev) == ["rejected"] and "waive" in ev[0].reason


def test_go_home_vacuum_turn(sem):
    assert [r.task for r in tasks(say("go home"))] == ["gohome"]
    assert to_primitive(tasks(say("vacuum on"))[0]) == Vacuum(True)
    assert to_primitive(tasks(say("vacuum off"))[0]) == Vacuum(False)
    left, right, plain = (tasks(say(t))[0] for t in ("turn left", "turn right", "turn"))
    assert left.params["omega"] > 0 > right.params["omega"]
    assert plain.params["omega"] == left.params["omega"]
    assert left.priority == sem.priority("turn")


def test_cover_area_with_two_hands():
    """Scenario 2 of §4.1: one two-handed gesture, each hand points at a corner."""
    syms = say("cover area", t0=1.0) + [point(1.1, 3.0, 1.0, "right"), point(1.1, 1.0, 2.5, "left")]
    (r,) = tasks(syms)
    assert to_primitive(r) == AreaCoverage(1.0, 2.5, 3.0, 1.0)  # same time: left hand is P0


def test_cover_area_with_points_in_sequence():
    syms = say("cover area", t0=1.0) + [point(1.5, 1.0, 1.0), point(2.8, 2.0, 3.0)]
    (r,) = tasks(syms)
    assert to_primitive(r) == AreaCoverage(1.0, 1.0, 2.0, 3.0)
    syms = [point(0.0, 1.0, 1.0), point(0.8, 2.0, 3.0)] + say("cover area", t0=1.5)
    assert to_primitive(tasks(syms)[0]) == AreaCoverage(1.0, 1.0, 2.0, 3.0)


def test_cover_area_needs_two_points_and_a_real_rectangle():
    ev = fuse(say("cover area") + [point(0.1)])
    assert kinds(ev) == ["rejected", "rejected"]  # the command, then its lone Point
    assert "a point" in ev[0].reason and "no command used it" in ev[1].reason
    ev = fuse(say("cover area") + [point(0.1, 1, 1, "left"), point(0.1, 1.02, 3, "right")])
    assert kinds(ev) == ["rejected"] and "minimum side" in ev[0].reason


def test_program_commands():
    assert [(r.task, dict(r.params)) for r in tasks(
        say("program one") + say("complete", t0=5) + say("execute program one", t0=9)
        + say("complete two", t0=14))] == [  # fmt: skip
        ("program_record", {"name": "one"}),
        ("program_complete", {}),
        ("program_execute", {"name": "one"}),
        ("program_complete", {"name": "two"}),
    ]


@pytest.mark.parametrize("address", ["", "yellow robot ", "robot ", "cye ", "yellow cye "])
def test_addressing_is_optional(address):
    assert [r.task for r in tasks(say(address + "go home"))] == ["gohome"]


def test_an_address_after_the_last_command_rides_along_with_it_and_is_not_lost():
    # "Cye" heard first, then "yes" that began no later: the utterance reads "yes cye"
    eng = FusionEngine(pose=POSE)
    cye = Symbol("word", "cye", 0.0, 1.0, 1.0, "speech")
    yes = Symbol("word", "yes", 0.0, 0.0, 1.0, "speech")
    events = eng.push(cye) + eng.push(yes) + eng.flush()
    (task,) = [e for e in events if e.kind == "task"]
    assert task.request.task == "accept_suggestion"
    assert {id(cye), id(yes)} <= {id(s) for s in task.symbols}


def test_commands_for_the_other_robot_are_rejected():
    ev = fuse(say("green robot go home"))
    assert kinds(ev) == ["rejected"] and "another robot" in ev[0].reason
    assert requests(fuse(say("green robot stop"))) == []


# ------------------------------------------------------------------ timing windows


@pytest.mark.parametrize(
    "dt,ok",
    [(-0.95, True), (-1.2, True), (-3.9, True), (-4.5, False), (0.0, True), (0.45, True),
     (0.6, False)],  # fmt: skip
)
def test_deictic_window(dt, ok):
    """Point from 1.0 s before to 0.5 s after the word binds; a Point leading by up to 4 s too.
    dt < 0: the (0.1 s) Point ends -dt before "there" starts; dt >= 0: it starts dt after
    "there" ends."""
    words = say("go there", t0=10.0)
    there = words[-1]
    if dt < 0:
        p = point(there.start + dt - 0.1, d=0.1)
    else:
        p = point(there.end + dt, d=0.1)
    got = tasks(words + [p])
    assert bool(got) == ok


def test_nearest_point_wins_and_each_point_is_used_once():
    words = say("go there", t0=10.0)
    t = words[-1].start
    (r,) = tasks(words + [point(t - 0.9, 1, 1), point(t + 0.1, 2, 2), point(t - 2.5, 3, 3)])
    assert (r.params["x"], r.params["y"]) == (2, 2)
    # within the window beats a leading one even if the leading one came first
    (r,) = tasks(words + [point(t - 3.0, 3, 3), point(t + 0.3, 4, 4)])
    assert r.params["x"] == 4
    # two deictics, two points: each gets one
    syms = say("go there", t0=0.0) + say("go there", t0=3.0) + [point(0.4, 1, 1), point(3.4, 2, 2)]
    assert [r.params["x"] for r in tasks(syms)] == [1, 2]


def test_window_is_a_parameter():
    words = say("go there", t0=10.0)
    p = point(words[-1].end + 1.0)
    assert tasks(words + [p]) == []
    cfg = FusionConfig(deictic=Window(before=1.0, after=1.5, lead=4.0))
    assert len(requests(fuse(words + [p], config=cfg))) == 1
    with pytest.raises(ValueError):
        Window(before=-1.0)
    with pytest.raises(ValueError):
        FusionConfig(together=float("nan"))


def test_point_without_command_is_dropped_with_reason():
    ev = fuse([point(1.0)])
    assert kinds(ev) == ["rejected"] and "no command used it" in ev[0].reason


def test_deictic_waits_until_its_window_closes():
    eng = FusionEngine(pose=POSE)
    out = []
    for w in say("go there", t0=0.0):
        out += eng.push(w)
    assert out == []  # waiting for a Point
    assert eng.advance(0.8) == []
    late = eng.push(point(1.05))  # within 0.5 s after "there" (ends at 0.65)
    assert late == []
    ev = eng.advance(1.3)
    assert [r.task for r in requests(ev)] == ["goto"]
    # and one that never gets its Point is dropped once a late Point can no longer come:
    # gesture_latency after its window closes
    for w in say("go there", t0=5.0):
        eng.push(w)
    gl = eng.config.gesture_latency
    assert eng.advance(5.65 + 0.5 + gl - 0.05) == []
    ev = eng.advance(5.65 + 0.5 + gl + 0.05)
    assert kinds(ev) == ["rejected"] and "point" in ev[0].reason


def test_typed_go_there_waits_for_a_point_the_recogniser_reports_late():
    """Issue 16: 'program one' / 'go there + point 2 3' in the terminal. The typed words are
    timed from the start of the period (3.4 s); the user's Point lasts from 3.83 s to 5.82 s
    and the gesture recogniser reports it at 6.4 s, after the deictic window (plus the live
    config's 1.5 s latency) has closed. Fusion waits for it, in 0.2 s periods."""
    eng = FusionEngine(config=FusionConfig(latency=1.5), pose=POSE)
    out = []
    for w in say("go there", t0=3.4):
        out += eng.push(w)
    t = 3.6
    while t < 6.4 - 1e-9:
        out += eng.advance(t)
        t = round(t + 0.2, 6)
    assert out == []  # not rejected while the Point may still come
    out += eng.push(Symbol("gesture", "point", 3.83, 5.82, 1.0, "right", {"x": 2.0, "y": 3.0}))
    out += eng.advance(6.4)
    (r,) = requests(out)
    assert to_primitive(r) == Goto(2.0, 3.0)
    assert not [e for e in out if e.kind == "rejected"]


@pytest.mark.parametrize("delay", [0.2, 1.0, 1.6, 2.0, 2.4])
def test_a_point_within_the_gesture_latency_is_taken_a_later_one_is_not(delay):
    cfg = FusionConfig(latency=1.5)  # and gesture_latency 2.5 s
    eng = FusionEngine(config=cfg, pose=POSE)
    for w in say("go there", t0=0.0):
        eng.push(w)
    window_end = 0.65 + cfg.deictic.after  # "there" ends at 0.65 s
    arrive = window_end + delay  # when the recogniser reports the Point
    assert eng.advance(arrive - 0.01) == []
    ev = eng.push(point(0.3))  # made during the words, reported at `arrive`
    ev += eng.advance(max(arrive, window_end + cfg.latency) + 0.01)  # resolved at the close
    assert [r.task for r in requests(ev)] == ["goto"]
    # the same Point past the deadline: the command was already rejected
    eng = FusionEngine(config=cfg, pose=POSE)
    for w in say("go there", t0=0.0):
        eng.push(w)
    ev = eng.advance(window_end + cfg.gesture_latency + 0.05)
    assert kinds(ev) == ["rejected"]
    ev = eng.push(point(0.3)) + eng.advance(window_end + cfg.gesture_latency + 1.0)
    assert requests(ev) == []


def test_a_command_whose_point_is_there_is_not_delayed_by_the_gesture_latency():
    eng = FusionEngine(config=FusionConfig(latency=0.2, gesture_latency=3.0), pose=POSE)
    for w in say("go there", t0=0.0):
        eng.push(w)
    eng.push(point(0.3))
    assert [r.task for r in requests(eng.advance(0.65 + 0.5 + 0.2 + 0.05))] == ["goto"]


def test_late_gestures_with_latency():
    """Speech reaches fusion after its utterance ends; a Point may reach it late too."""
    eng = FusionEngine(config=FusionConfig(latency=1.0), pose=POSE)
    for w in say("go there", t0=0.0):
        eng.push(w)
    assert eng.advance(1.4) == []  # would have closed at 1.15 without latency
    assert eng.push(point(0.5)) == []  # arrives late, timed inside the window
    assert eng.advance(2.1) == []  # closes at 0.65 + 0.5 + 1.0
    assert [r.task for r in requests(eng.advance(2.2))] == ["goto"]


def test_stop_is_not_delayed():
    eng = FusionEngine(pose=POSE)
    (w,) = say("stop", t0=2.0)
    ev = eng.push(Symbol("word", "stop", w.start, w.end, 1.0, "text", {}))  # no 'final' flag
    assert [r.task for r in requests(ev)] == ["stop"]


# ------------------------------------------------------------------ conflicts and bad input


def test_stop_cancels_pending_commands_and_holds():
    ev = fuse(say("go there", t0=0.0) + say("stop", t0=0.8))
    assert kinds(ev) == ["task", "rejected"] and "cancelled by Stop" in ev[1].reason
    ev = fuse(say("stop") + [gesture("waive", 0.5, direction=0.0, speed=0.3)], pose=POSE)
    assert kinds(ev) == ["task", "rejected"] and "suppressed by Stop" in ev[1].reason
    ev = fuse(say("stop") + [gesture("waive", 2.0, direction=0.0, speed=0.3)], pose=POSE)
    assert kinds(ev) == ["task", "task"]


def test_two_commands_in_one_utterance():
    assert [r.task for r in tasks(say("vacuum on go home"))] == ["vacuum", "gohome"]


def test_unknown_and_unparsable_words_reject_the_utterance():
    for text, why in [("go banana", "unknown word"), ("home go", "no command"),
                      ("left", "no command"), ("robot", "addressing only")]:  # fmt: skip
        ev = fuse(say(text))
        assert ev and set(kinds(ev)) == {"rejected"}, text
        assert why in ev[0].reason, (text, ev[0].reason)
    # a Stop is obeyed even in a garbled utterance
    ev = fuse(TEXT.recognize("stop banana") + [])
    assert "stop" in [r.task for r in requests(ev)]


def test_low_confidence_words_reject_the_utterance():
    words = [Symbol("word", w.name, w.start, w.end, 0.2, "speech", w.params)
             for w in say("go home")]  # fmt: skip
    ev = fuse(words)
    assert kinds(ev) == ["rejected"] and "low confidence" in ev[0].reason
    assert len(requests(fuse(words, config=FusionConfig(min_word_confidence=0.1)))) == 1


def doubtful(words, confidence):
    return [Symbol("word", w.name, w.start, w.end, confidence, "speech", w.params) for w in words]


def test_a_doubtful_cover_area_is_confirmed_by_the_two_points_it_needs():
    """Mutual disambiguation: words below `min_word_confidence` (but at least
    `min_supported_confidence`) in a command that needs two gestures or more are issued once
    the gestures come; without them the command is rejected and the reason says what was
    doubtful."""
    words = doubtful(say("cover area", t0=1.0), 0.4)
    pair = [point(1.1, 3.0, 1.0, "right"), point(1.1, 1.0, 2.5, "left")]
    (r,) = tasks(words + pair)
    assert to_primitive(r) == AreaCoverage(1.0, 2.5, 3.0, 1.0)
    (ev,) = fuse(words)
    assert ev.kind == "rejected" and "'cover' 0.40" in ev.reason and "none came" in ev.reason
    go_there = doubtful(say("go there"), 0.35) + [point(0.2, 4.0, 1.0)]
    assert tasks(go_there, min_confirming_gestures=1)[0].task == "goto"


def test_no_gesture_confirms_a_word_too_doubtful_nor_one_point_any_word():
    pair = [point(1.1, 3.0, 1.0, "right"), point(1.1, 1.0, 2.5, "left")]
    assert tasks(doubtful(say("cover area", t0=1.0), 0.25) + pair) == []
    assert tasks(doubtful(say("cover area", t0=1.0), 0.4) + pair,
                 min_supported_confidence=0.5) == []  # fmt: skip
    ev = fuse(doubtful(say("go home"), 0.45) + [point(0.1)])
    assert requests(ev) == [] and "low confidence 'go' 0.45" in ev[0].reason
    # one Point confirms no word (people point as they talk of anything)
    assert tasks(doubtful(say("go there"), 0.45) + [point(0.2, 4.0, 1.0)]) == []
    # nor, where one would, a doubtful Go with a Point meant for another robot
    other = doubtful(say("green robot go there"), 0.45) + [point(0.5)]
    assert tasks(other, min_confirming_gestures=1) == []
    with pytest.raises(ValueError, match="min_supported_confidence"):
        FusionConfig(min_supported_confidence=1.5)
    with pytest.raises(ValueError, match="min_confirming_gestures"):
        FusionConfig(min_confirming_gestures=0)


def test_bad_gestures_are_rejected_or_ignored():
    bad = [
        gesture("point", 0.0, x=float("nan"), y=1.0),
        gesture("point", 0.0, x="left", y=1.0),
        gesture("point", 0.0),
        gesture("waive", 0.0, direction=0.0, speed=-1.0),
        gesture("waive", 0.0, direction=0.0),
    ]
    for g in bad:
        ev = fuse([g], pose=POSE)
        assert kinds(ev) == ["rejected"], g
    for name in ("open", "turn", "power_grasp", "precision_grasp", "thumbs_up"):
        ev = fuse([gesture(name, 0.0)])
        assert kinds(ev) == ["ignored"], name
    ev = FusionEngine().push("not a symbol")  # type: ignore[arg-type]
    assert kinds(ev) == ["rejected"]


def test_low_confidence_gestures():
    g = Symbol("gesture", "waive", 0, 0.4, 0.1, "right", {"direction": 0.0, "speed": 0.3})
    ev = fuse([g], config=FusionConfig(min_gesture_confidence=0.5), pose=POSE)
    assert kinds(ev) == ["rejected"] and "low confidence" in ev[0].reason


def test_case_and_punctuation_of_words_do_not_matter():
    words = TEXT.recognize("Yellow Robot, GO HOME!")
    assert [r.task for r in tasks(words)] == ["gohome"]


def test_incremental_equals_batch():
    syms = (say("yellow robot go there", t0=0.0) + [point(1.0, 2, 3)]
            + say("vacuum on", t0=3.0) + [gesture("waive", 5.0, direction=0.3, speed=0.2)]
            + say("cover area", t0=7.0) + [point(7.2, 1, 1, "left"), point(7.2, 3, 3, "right")]
            + say("stop", t0=10.0))  # fmt: skip
    batch = requests(fuse(syms, pose=POSE))
    eng = FusionEngine(pose=POSE)
    live = []
    for s in sorted(syms, key=lambda s: s.start):
        live += requests(eng.advance(s.start))
        live += requests(eng.push(s))
    live += requests(eng.flush())
    assert [(r.task, dict(r.params)) for r in live] == [(r.task, dict(r.params)) for r in batch]
    assert [r.task for r in batch] == ["goto", "vacuum", "move", "area_coverage", "stop"]
    assert all(b.time >= a.time for a, b in zip(batch, batch[1:], strict=False))


def test_overlapping_utterances_from_two_backends_stay_apart():
    typed = TEXT.recognize("go home", times=[(1.0, 1.3), (1.6, 1.9)])
    spoken = [Symbol("word", w, s, e, 0.9, "speech", {"utterance": 7, "final": f})
              for w, s, e, f in [("vacuum", 1.2, 1.5, False), ("on", 1.7, 2.0, True)]]  # fmt: skip
    assert sorted(r.task for r in tasks(typed + spoken)) == ["gohome", "vacuum"]


def test_a_gesture_of_no_known_hand_is_not_two_fists():
    g = Symbol("gesture", "grasp", 0.0, 0.4, 1.0, "speech", {})
    assert tasks([g]) == []
    eng = FusionEngine(pose=POSE)
    assert requests(eng.process(say("go home"))) and eng.now < math.inf  # usable after flush
    assert [r.task for r in requests(eng.process(say("stop", t0=eng.now + 1)))] == ["stop"]


# ------------------------------------------------------------------ bounded state


def test_the_engines_memory_is_bounded_on_an_endless_stream():
    cfg = FusionConfig(max_utterance_words=8, max_open=3, max_pending=4, max_gestures=6)
    eng = FusionEngine(config=cfg, pose=POSE)
    t = 0.0
    seen = {"words": 0, "utterances": 0, "pending": 0, "gestures": 0}
    rejected = 0
    for i in range(3000):  # fillers that never end an utterance, Points nobody uses,
        t += 0.05  # deictics that wait for them, all in a rush
        if i % 3 == 0:
            ev = eng.push(Symbol("word", "the", t, t + 0.04, 1.0, "speech", {"utterance": i % 5}))
        elif i % 3 == 1:
            ev = eng.push(Symbol("gesture", "point", t, t + 0.04, 1.0, "left", {"x": 1, "y": 1}))
        else:
            ev = [*eng.push(Symbol("word", "go", t, t + 0.02, 1.0, "speech", {"utterance": 9})),
                  *eng.push(Symbol("word", "there", t + 0.02, t + 0.04, 1.0, "speech",
                                   {"utterance": 9, "final": True}))]
        rejected += sum(e.kind == "rejected" for e in ev)
        for k, v in eng.memory.items():
            seen[k] = max(seen[k], v)
    assert seen["words"] <= cfg.max_utterance_words * cfg.max_open
    assert seen["utterances"] <= cfg.max_open
    assert seen["pending"] <= cfg.max_pending
    assert seen["gestures"] <= cfg.max_gestures
    assert rejected > 0  # what was dropped was said


def test_bad_caps_are_refused():
    for bad in (dict(max_pending=0), dict(max_gestures=1.5), dict(max_open=True),
                dict(gesture_latency=-1.0)):
        with pytest.raises(ValueError):
            FusionConfig(**bad)
