"""The console through a real browser: headless Chromium (Debian's package) on the page, its
fake microphone playing an espeak-ng WAV. A person's speech, clicks, drags and the Stop button
reach the robot; the paper's scenario 1 can be done by hand; a screenshot is kept."""

import math
import time

import numpy as np
import pytest
from playwright.sync_api import expect

from cye.scenarios.scenario1 import place_box
from cye.user import DetourSteering, View

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def idle(st):
    """Nothing to do and standing still."""
    busy = any(v["state"] in ("running", "queued", "preempted") for v in st["stack"])
    return not busy and not st["stop_in_force"] and abs(st["velocity"][0]) < 0.02


def near(st, p, d=0.35):
    x, y, _ = st["true_pose"]
    return math.hypot(x - p[0], y - p[1]) < d


def entries_after(session, seq, **match):
    return [e for e in session.transcript.since(seq)
            if all(e.get(k) == v for k, v in match.items())]


def test_a_spoken_command_through_the_page_reaches_the_robot(tab, tmp_path):
    s = tab.session
    seq = s.transcript.last_seq
    assert not s.state["vacuum"]
    mic = tab.page.get_by_role("button", name="Microphone")
    mic.click()
    tab.page.get_by_label("open mic").check()
    tab.page.get_by_role("button", name="Microphone: on").wait_for(timeout=10000)
    tab.wait(lambda st: st["vacuum"], 25, "the spoken 'vacuum on'")
    heard = entries_after(s, seq, kind="heard", source="speech", text="vacuum on")
    assert heard and heard[0]["confidence"] >= 0.5
    mic_state = s.state["mic"]
    assert mic_state["rate"] != 16000 or mic_state["channels"] != 1  # the server resampled
    tab.page.locator("#transcript li.heard", has_text="vacuum on").first.wait_for(timeout=5000)
    tab.page.wait_for_function("document.querySelector('#level').value > -50", timeout=10000)
    tab.screenshot(tmp_path, "spoken-command")
    mic.click()  # off again: the later tests hear nothing
    tab.page.get_by_role("button", name="Microphone: off").wait_for(timeout=5000)


def test_stop_from_the_button_halts_the_robot_within_one_period(tab):
    s = tab.session
    period = s.period
    for press in ("button", "space", "escape"):
        tab.say("go forward")
        tab.wait(lambda st: st["velocity"][0] > 0.2, 15, "the Move")
        n = len(s.history)
        if press == "button":
            tab.page.get_by_role("button", name="Stop", exact=True).click()
        elif press == "space":  # the person clicks away from the text box first
            tab.page.evaluate("document.activeElement.blur()")
            tab.page.keyboard.press("Space")
        else:  # Esc stops even while typing
            tab.page.locator("#command").press("Escape")
        tab.wait(lambda st: st["stop_in_force"] or st["command_kind"] == "stop", 5, "the Stop")
        time.sleep(4 * period)
        recs = list(s.history)[n:]
        k = next(i for i, r in enumerate(recs) if any(x["type"] == "StopFists" for x in r.inputs))
        stamp = next(x["t"] for x in recs[k].inputs if x["type"] == "StopFists")
        stop = next(r for r in recs[k:] if r.command == "stop")
        assert stop.t0 - stamp <= period + 1e-6, (stop.t0, stamp)  # the very next period
        assert abs(stop.v) < 0.05  # and by its end the robot stands still
        tab.wait(lambda st: not st["stop_in_force"], 10, "Stop lifted")


def test_with_the_microphone_denied_typing_and_clicking_still_work(chromium, fresh):
    page = chromium.new_page()
    page.add_init_script("navigator.mediaDevices.getUserMedia = () => Promise.reject("
                         "new DOMException('denied by the test', 'NotAllowedError'))")
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(fresh.url)
        page.locator("#role").filter(has_text="controls").wait_for(timeout=15000)
        page.get_by_role("button", name="Microphone").click()
        page.locator("#mic-status").filter(has_text="unavailable").wait_for(timeout=5000)
        page.locator("#command").fill("vacuum on")
        page.locator("#command").press("Enter")
        assert fresh.session.wait_until(lambda st: st["vacuum"], 15)
    finally:
        page.close()
    assert not errors


def test_a_second_tab_watches_while_the_first_controls(new_tab, tab):
    watcher = new_tab(role="watching")
    try:
        # expect() retries until the page has rendered its role (is_visible() would not wait)
        expect(watcher.page.get_by_role("button", name="Take control")).to_be_visible()
        expect(watcher.page.get_by_role("button", name="Stop", exact=True)).to_be_disabled()
        t = tab.session.state["time"]
        tab.page.close()
        watcher.page.get_by_role("button", name="Take control").click()
        watcher.page.locator("#role").filter(has_text="controls").wait_for(timeout=10000)
        # the sim runs on without a controlling tab (its state is published a few times a
        # second, so the takeover can come before the next one)
        watcher.wait(lambda st: st["time"] > t, 10, "the sim running on")
        watcher.say("vacuum on")
        watcher.wait(lambda st: st["vacuum"], 15, "vacuum on from the new controlling tab")
    finally:
        watcher.page.close()


def test_scenario_1_done_by_hand_through_the_page(tab, tmp_path):
    """§4.1, Fig. 7: program two via-points by clicking and "go there", execute the program,
    waive the robot round a box the map lacks, and the program resumes and completes."""
    s, env = tab.session, tab.session.base
    seq = s.transcript.last_seq
    p1, p2 = (1.1, 1.6), (5.05, 1.3)
    # programming: "program one"; point P1 + "go there"; point P2 + "go there"; "complete"
    tab.speed("2")
    tab.say("program one")
    tab.wait(lambda st: st["learning"] == "one", 15, "learning mode")
    tab.page.locator("#learning").filter(has_text="one").wait_for(timeout=5000)
    for p in (p1, p2):
        tab.speed("2")
        tab.click_floor(*p)
        tab.say("go there")
        tab.wait(lambda st: any(v["task"] == "goto" for v in st["stack"]), 15, f"Goto {p}")
        tab.speed("max")
        tab.wait(lambda st, p=p: idle(st) and near(st, p), 90, f"arrival at {p}")
    tab.speed("2")
    tab.say("complete")
    tab.wait(lambda st: any(p["name"] == "one" and len(p["steps"]) == 2
                            for p in st["programs"]), 15, "Program One stored")
    stored = s.agent.library.get("one").steps
    from cye.execution import ProgramLibrary
    on_disk = ProgramLibrary.open(s.library_path).get("one")  # saved as it was stored
    assert on_disk is not None and list(on_disk.steps) == list(stored)
    assert all(math.hypot(g.x - p[0], g.y - p[1]) < 0.1 for g, p in zip(stored, (p1, p2),
                                                                         strict=True))
    tab.page.locator('#programs li[data-program="one"]').wait_for(timeout=5000)
    tab.say("go home")
    tab.speed("max")
    dock = s.geometry["dock"][:2]
    tab.wait(lambda st: idle(st) and near(st, dock, 0.3), 90, "back on the dock")

    # execution, with a box the robot's map lacks on the second leg, placed from the page
    a, b = (stored[0].x, stored[0].y), (stored[1].x, stored[1].y)
    box, _ = place_box(env, a, b, 0.6, (0.18, 0.18))
    tab.speed("2")
    tab.page.get_by_label("Box").check()
    tab.click_floor(box[0], box[1])
    tab.page.get_by_label("Point / waive").check()
    tab.wait(lambda st: len(st["boxes"]) == 1, 10, "the box")
    cx, cy, hx, hy = s.state["boxes"][0]
    assert math.hypot(cx - box[0], cy - box[1]) < 0.05
    _, detour = place_box(env, a, b, 0.6, (hx, hy))
    detour = type(detour)((cx, cy), detour.along, detour.side, detour.ahead, detour.across)
    steering = DetourSteering(detour, waive_period=1.4, clearance=_clearance(env))
    tab.say("execute program one")
    tab.wait(lambda st: any(v["program"] == "one" for v in st["stack"]), 15, "Program One runs")

    # the person waives the robot round the box once it nears it on leg 2, as a glove user
    # would (scenario 1's DetourSteering picks each waive's direction), by dragging the map
    end = time.monotonic() + 120
    last_waive, waiving = -1e9, False
    while time.monotonic() < end:
        st = s.state
        if not any(v["program"] == "one" for v in st["stack"]):
            break
        on_leg2 = any(v["program"] == "one" and v["step"] >= 1 for v in st["stack"])
        view = View(st["time"], tuple(st["true_pose"]), abs(st["velocity"][0]), s.agent.last)
        if on_leg2 and (waiving or steering.approaching(view)):
            waiving = True
            steering.watch(view)
            if st["time"] - last_waive >= steering.waive_period:
                direction = steering(view)
                if direction is None:
                    waiving = False
                    steering.start_within = -1e9  # past the box: no more waives
                else:
                    x, y, _ = st["true_pose"]
                    tab.drag_floor(x, y, direction)
                    last_waive = st["time"]
        time.sleep(0.05)
    else:
        pytest.fail("Program One did not finish:\n" + "\n".join(s.transcript.messages(40)))

    done = entries_after(s, seq, kind="robot", event="completed", program="one")
    assert done, "\n".join(s.transcript.messages(40))
    preempted = entries_after(s, seq, kind="robot", event="preempted", program="one")
    waives = [e for e in entries_after(s, seq, kind="saw", name="waive") if e["console"]]
    moves = entries_after(s, seq, kind="understood", task="move")
    assert preempted and waives and moves, "the waive did not take over"
    tab.wait(lambda st: idle(st), 20, "standing still at the end")
    assert near(s.state, p2, 0.5), s.state["true_pose"]
    tab.wait(lambda st: any(p["name"] == "one" and p["model"] for p in st["programs"]), 10,
             "Program One's CDHMM")
    assert entries_after(s, seq, kind="agent") and any(
        "updated from its execution" in e["text"] for e in entries_after(s, seq, kind="agent"))
    tab.screenshot(tmp_path, "scenario1")


def _clearance(env):
    km = env.known_map
    clearance = km.clearance()

    def room(x, y):
        row, col = km.world_to_cell(x, y)
        return float(clearance[row, col]) if km.in_bounds(row, col) else 0.0
    return room


def test_a_recorded_page_session_replays_to_the_same_requests(tab, tmp_path):
    from cye.console.replay import replay_recording

    s = tab.session
    tab.page.get_by_role("button", name="Record").click()
    tab.wait(lambda st: st["recording"], 15, "recording")
    tab.click_floor(3.0, 2.5)
    tab.say("go there")
    tab.wait(lambda st: any(v["task"] == "goto" for v in st["stack"]), 15, "the Goto")
    tab.page.get_by_role("button", name="Stop", exact=True).click()
    tab.wait(lambda st: st["stop_in_force"], 5, "the Stop")
    folder = s.state["recording"]
    tab.page.get_by_role("button", name="Stop recording").click()
    tab.wait(lambda st: not st["recording"], 15, "the recording saved")
    r = replay_recording(folder)
    assert [q["task"] for q in r.recorded] == ["goto", "stop"]
    assert r.same, (r.recorded, r.replayed)


def test_two_clicks_with_cover_area_and_boxes_placed_and_removed_on_the_page(tab):
    s = tab.session
    seq = s.transcript.last_seq
    tab.speed("1")
    tab.say("cover area")
    tab.click_floor(1.0, 1.3)
    tab.page.wait_for_timeout(400)
    tab.click_floor(2.4, 2.1)
    tab.wait(lambda st: any(v["task"] == "area_coverage" for v in st["stack"]), 20,
             "the AreaCoverage")
    got = entries_after(s, seq, kind="understood", task="area_coverage")[0]["params"]
    corners = (got["x0"], got["y0"], got["x1"], got["y1"])
    assert corners == pytest.approx((1.0, 1.3, 2.4, 2.1), abs=0.02)
    tab.page.get_by_role("button", name="Stop", exact=True).click()
    # boxes: a click in Box mode drops one, a click on it takes it away
    tab.page.get_by_label("Box").check()
    tab.click_floor(4.5, 3.5)
    tab.wait(lambda st: len(st["boxes"]) == 1, 10, "the box")
    tab.click_floor(4.5, 3.5)
    tab.wait(lambda st: not st["boxes"], 10, "the box taken away")
    tab.click_floor(4.5, 3.5)
    tab.click_floor(3.5, 3.5)
    tab.wait(lambda st: len(st["boxes"]) == 2, 10, "two boxes")
    tab.page.get_by_role("button", name="Remove all boxes").click()
    tab.wait(lambda st: not st["boxes"], 10, "every box taken away")
    tab.page.get_by_label("Point / waive").check()


def test_push_to_talk_sends_audio_only_while_held_and_an_uploaded_wav_is_heard(tab, tmp_path):
    from cye.recognition.speech import save_wav, synthesize

    s = tab.session
    tab.page.get_by_role("button", name="Microphone").click()  # push-to-talk is the default
    talk = tab.page.get_by_role("button", name="Hold to talk")
    talk.wait_for(timeout=5000)
    chunks = s.mic.chunks
    tab.page.wait_for_timeout(1500)
    assert s.mic.chunks == chunks  # not held: nothing is sent
    box = talk.bounding_box()
    tab.page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    tab.page.mouse.down()
    try:
        tab.wait(lambda st: st["vacuum"], 25, "'vacuum on' said while the button is held")
    finally:
        tab.page.mouse.up()
    assert s.mic.chunks > chunks
    tab.wait(lambda st: not st["mic"]["receiving"], 5, "the capture closed on release")
    tab.page.get_by_role("button", name="Microphone").click()
    sp = synthesize("go forward")
    quiet = np.zeros(sp.sample_rate // 2, dtype=np.int16)
    save_wav(tmp_path / "go.wav", np.concatenate([quiet, sp.samples, quiet]), sp.sample_rate)
    tab.page.locator("#wav").set_input_files(str(tmp_path / "go.wav"))
    tab.wait(lambda st: any(v["task"] == "move" for v in st["stack"]), 20,
             "the uploaded 'go forward'")


def test_the_decoders_suggestion_is_shown_and_accepted_with_a_click(tab):
    """§3.2's auto-completion: the robot's motion looks like a stored program; the page shows
    the belief and the suggestion with its remaining steps; one click runs the program."""
    s = tab.session
    seq = s.transcript.last_seq
    a, b = (4.2, 3.6), (2.0, 3.4)
    tab.speed("2")
    tab.say("program two")
    tab.wait(lambda st: st["learning"] == "two", 15, "learning mode")
    for p in (a, b):
        tab.speed("2")
        tab.click_floor(*p)
        tab.say("go there")
        tab.wait(lambda st: any(v["task"] == "goto" for v in st["stack"]), 15, f"Goto {p}")
        tab.speed("max")
        tab.wait(lambda st, p=p: idle(st) and near(st, p), 90, f"arrival at {p}")
    tab.speed("2")
    tab.say("complete")
    tab.wait(lambda st: any(p["name"] == "two" and p["model"] for p in st["programs"]), 15,
             "Program Two and its CDHMM")
    tab.say("go home")
    tab.speed("max")
    dock = s.geometry["dock"][:2]
    tab.wait(lambda st: idle(st) and near(st, dock, 0.3), 90, "back on the dock")
    tab.speed("1")
    tab.click_floor(*a)  # the person starts doing what Program Two does
    tab.say("go there")
    accept = tab.page.get_by_role("button", name="Accept: run program two")
    accept.wait_for(timeout=30000)
    assert tab.page.locator("#belief .bar.best").filter(has_text="program two").count() == 1
    assert "goto(2.00, 3.40)" in tab.page.locator("#suggestion").inner_text()
    accept.click()
    tab.wait(lambda st: any(v["program"] == "two" for v in st["stack"]), 10, "Program Two runs")
    assert entries_after(s, seq, kind="console", text="accepted the suggestion: program 'two'")
    tab.speed("max")
    tab.wait(lambda st: idle(st) and near(st, b), 90, "Program Two done")
