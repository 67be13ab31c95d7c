"""The paper's two demonstration scenarios (§4.1, Figs. 7 and 8), run end to end from signals.

A simulated user (`cye.simulated_user`: espeak-ng speech into a noisy microphone stream, the
glove simulator's two hands) talks and gestures to the `cye.agent.MultimodalAgent` driving the
Cye in the living room; the outcome is judged on the simulator's truth.

Scenario 1 (Fig. 7, sequential programming and adjustment):
  *programming* (episode 1): "Program One"; point at P1 + "Go there"; once the robot is there,
  point at P2 + "Go there"; "Complete".
  *execution* (episode 2: the next run, the robot back on its dock, and a box that is not on
  the robot's map now stands on the second leg): "Execute Program One"; the robot drives to P1,
  then toward P2; as it nears the box the user waives it round (a Waive outranks navigation,
  Table 2 and §3.2): to the box's free side, then along the leg past it, each Waive aimed for
  where the robot will be when it takes effect (it is recognised at its end, ~2 s on); the user
  stops waiving, and Program One resumes (its Goto replans from where the robot is) and
  completes. The Moves are registered in Program One (online modification) and the execution
  updates its CDHMM.
Scenario 2 (Fig. 8): *programming*: "Program Two"; "Vacuum On"; "Cover Area" with a
  two-handed Point (the corners); once the area is done, "Complete". *execution* (episode 2,
  a fresh floor): "Execute Program Two"; the area gets vacuumed.

Variation by seed: the espeak-ng voice (US/British, male/female) and its rate, the glove user
(`sample_user`: body, style, calibration), where the user stands, the targets, the box's size
and place on the leg. Before the first phase the user enrols (`enrolment_recording`: a few
points at known marks, waives and fists; supervised MLLR and the pointing correction, §3.1).
``stop_probe="word"|"fists"`` adds a Stop during the execution (then "Execute Program ..." to
resume it), for the reaction latencies of bench/scenarios.py.

`run_scenario` runs one and returns a `ScenarioResult`: the checks (each a pass flag and a
reason), the metrics (time to complete, reaction latencies, commands understood the first
time), the readable log, and with ``out`` the files: per phase a map picture, a GIF of the top
camera beside the map with what was heard and understood, and ``log.txt``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from cye.agent import AgentConfig, MultimodalAgent, Understanding, train_gesture_recognizer
from cye.recognition.glove import UserProfile, sample_user
from cye.simulated_user import (
    ActionRecord,
    Cue,
    Fists,
    Point,
    PointArea,
    Say,
    SimulatedUser,
    View,
    Waive,
    all_of,
    enrolment_recording,
    heard,
    robot_idle,
)
from cye.types import AreaCoverage, Goto, Move, Stop

if TYPE_CHECKING:
    from cye.envs.cye_env import CyeEnv
    from cye.recognition.gestures import GestureRecognizer
    from cye.recognition.speech import SphinxRecognizer

__all__ = [
    "VOICES",
    "Phase",
    "PhaseResult",
    "Scenario",
    "ScenarioResult",
    "run_scenario",
    "scenario1",
    "scenario2",
]

#: espeak-ng voices the scenarios vary over: US and British, male and female.
VOICES: tuple[str, ...] = ("en-us", "en+f2", "en", "en-us+f2")
StopProbe = Literal["word", "fists"] | None


# ----------------------------------------------------------------------------- data
@dataclass
class Phase:
    """One episode of a scenario: `prepare(context)` returns the env's reset options and the
    user's script (it may use what earlier phases left, e.g. the stored program); the phase
    ends when the script is done and the robot has been idle `settle` s, or at `max_time`."""

    name: str
    title: str
    seed: int
    prepare: Callable[[dict[str, Any]], tuple[dict[str, Any], list[Cue]]]
    max_time: float = 150.0
    settle: float = 1.5


@dataclass
class PhaseResult:
    """What happened in one phase: every step's `Understanding`, the true trajectory
    (`times`, `poses`), the user's actions (ground truth), and facts taken at its end."""

    name: str
    understandings: list[Understanding]
    times: np.ndarray
    poses: np.ndarray
    actions: list[ActionRecord]
    end_time: float
    facts: dict[str, Any] = field(default_factory=dict)
    odometry: np.ndarray | None = None
    collided: np.ndarray | None = None

    def events(self, kind: str | None = None) -> list[tuple[float, Any]]:
        """(time, ExecutionEvent) of the phase, of one kind or all."""
        return [(u.time, e) for u in self.understandings for e in u.execution
                if kind is None or e.kind == kind]

    def commands(self, kind: type) -> list[float]:
        """Times at which a primitive of type `kind` was commanded to the env."""
        return [u.command_time for u in self.understandings if isinstance(u.command, kind)]


@dataclass
class Scenario:
    """A scenario: who the user is, how they speak, and its phases (see module doc)."""

    name: str
    title: str
    seed: int
    user: UserProfile
    voice: str
    rate: int
    phases: list[Phase]
    truth: dict[str, Any]
    check: Callable[[ScenarioResult], dict[str, tuple[bool, str]]]
    enrol: bool = True
    snr_db: float = 30.0


@dataclass
class ScenarioResult:
    """The outcome of `run_scenario` (module doc)."""

    scenario: Scenario
    phases: list[PhaseResult]
    checks: dict[str, tuple[bool, str]] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    log: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """Every check passed."""
        return bool(self.checks) and all(ok for ok, _ in self.checks.values())

    def phase(self, name: str) -> PhaseResult | None:
        """The result of the phase called `name`."""
        return next((p for p in self.phases if p.name == name), None)

    def summary(self) -> str:
        """The checks and metrics as readable lines."""
        lines = [f"{self.scenario.title} (seed {self.scenario.seed}, voice "
                 f"{self.scenario.voice} at {self.scenario.rate} wpm): "
                 + ("SUCCESS" if self.success else "FAILED")]
        for name, (ok, why) in self.checks.items():
            lines.append(f"  [{'x' if ok else ' '}] {name}: {why}")
        for k, v in self.metrics.items():
            if isinstance(v, float):
                v = f"{v:.2f}"
            elif isinstance(v, list):
                v = ", ".join(f"{x:.2f}" for x in v) or "-"
            lines.append(f"  {k}: {v}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- helpers
def _u(rng: np.random.Generator, a: float, b: float) -> float:
    return float(rng.uniform(a, b))


def _stack_has(u: Understanding | None, program: str, states: Sequence[str]) -> bool:
    if u is None:
        return False
    return any(v.label == f"program {program!r}" and v.state in states for v in u.stack)


def _hands_for(user: UserProfile, a: tuple[float, float], b: tuple[float, float]
               ) -> tuple[tuple[float, float], tuple[float, float]]:
    """(left, right): the corner on the user's left goes to the left hand."""
    lx, ly = -math.sin(user.facing), math.cos(user.facing)
    px, py = user.position
    sa = (a[0] - px) * lx + (a[1] - py) * ly
    sb = (b[0] - px) * lx + (b[1] - py) * ly
    return (a, b) if sa >= sb else (b, a)


def _hand_for(user: UserProfile, target: tuple[float, float]) -> Literal["left", "right"]:
    lx, ly = -math.sin(user.facing), math.cos(user.facing)
    side = (target[0] - user.position[0]) * lx + (target[1] - user.position[1]) * ly
    return "left" if side > 0.3 else "right"


def _stored_steps(agent: MultimodalAgent, name: str) -> tuple[Any, ...]:
    p = agent.library.get(name)
    return tuple(p.steps) if p is not None else ()


def _probe_cues(kind: StopProbe, program: str, started_delay: float) -> list[Cue]:
    """A Stop a few seconds into the execution, then the command that resumes the program."""
    if kind is None:
        return []
    action = Say("stop", expect="stop") if kind == "word" else Fists()
    return [
        Cue(action, when=lambda v: _stack_has(v.understanding, program, ("running",)),
            delay=started_delay, label=f"Stop ({kind})", timeout=60.0),
        Cue(Say(f"execute program {program}", expect="program_execute"),
            when=robot_idle(1.0), label=f'say "execute program {program}" (resume)'),
    ]


# ----------------------------------------------------------------------------- scenario 1
def scenario1(seed: int = 0, *, stop_probe: StopProbe = None, enrol: bool = True) -> Scenario:
    """Fig. 7: program two via-points by "Go there" + Point, execute, waive round a box."""
    rng = np.random.default_rng([1, int(seed)])
    voice = VOICES[int(seed) % len(VOICES)]
    rate = int(rng.integers(150, 191))
    p1 = (round(_u(rng, 0.95, 1.2), 2), round(_u(rng, 1.45, 1.7), 2))
    p2 = (round(_u(rng, 4.95, 5.15), 2), round(_u(rng, 1.15, 1.4), 2))
    pos = (_u(rng, 3.0, 3.5), _u(rng, 3.2, 3.5))
    mid = ((p1[0] + p2[0]) / 2, (p1[1] + p2[1]) / 2)
    facing = math.atan2(mid[1] - pos[1], mid[0] - pos[0]) + _u(rng, -0.2, 0.2)
    user = sample_user(rng, 1000 + int(seed)).at(pos, facing)
    frac = _u(rng, 0.55, 0.68)
    size = (round(_u(rng, 0.14, 0.22), 2), round(_u(rng, 0.14, 0.22), 2))
    truth: dict[str, Any] = {"P1": p1, "P2": p2, "box_size": size, "box_fraction": frac}

    def programming(ctx: dict[str, Any]) -> tuple[dict[str, Any], list[Cue]]:
        script = [
            Cue(Say("program one", expect="program_record"), delay=1.0),
            Cue(Point(p1, _hand_for(user, p1), say="go there", expect="goto"),
                when=heard("learning"), delay=0.5),
            Cue(Point(p2, _hand_for(user, p2), say="go there", expect="goto"),
                when=robot_idle(1.0)),
            Cue(Say("complete", expect="program_complete"), when=robot_idle(1.0)),
        ]
        return {}, script

    def execution(ctx: dict[str, Any]) -> tuple[dict[str, Any], list[Cue]]:
        agent: MultimodalAgent = ctx["agent"]
        env: CyeEnv = ctx["env"]
        steps = [s for s in _stored_steps(agent, "one") if isinstance(s, Goto)]
        a = (steps[0].x, steps[0].y) if len(steps) >= 2 else p1
        b = (steps[-1].x, steps[-1].y) if len(steps) >= 2 else p2
        box, geo = _place_box(env, a, b, frac, size)
        truth.update(box=box, detour=geo, leg=(a, b))
        cx, cy = box[0], box[1]
        (ux, uy), (nx, ny) = geo["along"], geo["side"]
        ahead, across = geo["ahead"], geo["across"]

        def along(v: View) -> float:  # how far along the leg, from the box's centre
            return (v.pose[0] - cx) * ux + (v.pose[1] - cy) * uy

        def aside(v: View) -> float:  # how far to the box's freer side, from its centre
            return (v.pose[0] - cx) * nx + (v.pose[1] - cy) * ny

        def on_leg2(v: View) -> bool:
            u = v.understanding
            return u is not None and any(
                x.label == "program 'one'" and x.step >= 1 for x in u.stack)

        straight = math.atan2(uy, ux)
        backward = math.atan2(-uy, -ux)
        last: list[tuple[float, float]] = []  # (time, direction) of the user's waives
        period = 1.7 / user.speed  # how long one of this user's waives takes (s)
        clearance = env.known_map.clearance()

        def room(x: float, y: float) -> float:
            row, col = env.known_map.world_to_cell(x, y)
            return float(clearance[row, col]) if env.known_map.in_bounds(row, col) else 0.0

        def go(p: tuple[float, float], d: float, dist: float) -> tuple[float, float]:
            return (p[0] + dist * math.cos(d), p[1] + dist * math.sin(d))

        seen = {"speed": 0.3, "n": 0.0, "still": 0.0}  # the robot under the user's waives

        def watch(v: View) -> None:
            u = v.understanding
            if u is not None and any(x.task == "move" and x.state == "running" for x in u.stack):
                seen["n"] += 1.0
                k = min(seen["n"], 10.0)
                seen["speed"] += (v.speed - seen["speed"]) / k
                seen["still"] = seen["still"] + 0.2 if v.speed < 0.03 else 0.0

        aside_dir = math.atan2(uy + ny, ux + nx)  # 45 degrees off the leg, to the free side

        def steer(v: View) -> float | None:
            """One waive's direction. A Waive takes effect ~2 s after the user starts it
            (when it has been recognised), so the user judges where the robot will be by
            then: it keeps following the previous Waive at the speed it has been seen to move
            under the waives. To the box's free side, 45 degrees off the leg, until the robot
            is (or by then will be) clear of it sideways; then along the leg (edging back
            toward it, ~17 degrees, once well clear, rather than on into a wall) until it is
            past; then stop. Never toward a wall or furniture (on the robot's map), never
            more than 80 degrees off the robot's heading (a Waive behind the robot makes it
            back up, Table 2's Move with v < 0), except to back the robot off the box if it
            has run into it; a robot stuck elsewhere (against a wall) is waived back toward
            the leg."""
            if last and along(v) > ahead + 0.3:
                return None
            here = (v.pose[0], v.pose[1])
            horizon = period + 0.4
            nxt = go(here, last[-1][1], seen["speed"] * horizon) if last else here
            p = View(v.t, (*nxt, v.pose[2]))
            stuck = seen["still"] >= 1.0
            if stuck and -ahead - 0.5 < along(v) < 0.0 and aside(v) < across + 0.2:
                d = backward  # it ran into the box: back it off (the Move reverses)
                if not (last and last[-1][1] == backward):
                    last.append((v.t, d))
                    return d
            if stuck and aside(v) > across + 0.5:
                d = math.atan2(uy - ny, ux - nx)  # off the wall, back toward the leg
            elif along(v) > 0.0 or aside(v) >= across + 0.45 or aside(p) >= across + 0.5:
                d = straight
                if aside(p) > across + 0.65:  # well clear of it: edge back toward the leg
                    d = math.atan2(uy - 0.3 * ny, ux - 0.3 * nx)
            else:
                d = aside_dir
                if room(*go(nxt, d, 0.4)) < 0.4:
                    d = straight
            heading = v.pose[2] if last else straight  # by the first Move it follows the leg
            off = math.remainder(d - heading, 2 * math.pi)
            if abs(off) > math.radians(80):
                d = heading + math.copysign(math.radians(80), off)
            last.append((v.t, d))
            return d

        def approaching(v: View) -> bool:
            """Waive in time: the robot is on the leg to the box, within 3.2 m of it (a Waive
            takes effect ~2 s after the user starts it)."""
            return -along(v) - ahead < 3.2

        script = [
            Cue(Say("execute program one", expect="program_execute"), delay=1.0),
            *_probe_cues(stop_probe, "one", 0.3),
            Cue(Waive(policy=steer, watch=watch), label="waive round the box", timeout=90.0,
                when=all_of(on_leg2, approaching)),
        ]
        return {"obstacles": [{"x": cx, "y": cy, "half_x": box[2], "half_y": box[3]}]}, script

    phases = [
        Phase("programming", "programming Program One (Fig. 7, steps 1-3)", 2 * int(seed),
              programming),
        Phase("execution", "executing Program One; a box not on the map blocks leg 2 "
              "(Fig. 7, steps 4-5)", 2 * int(seed) + 1, execution),
    ]
    return Scenario("scenario1", "Scenario 1: Program One, waived round an unknown box",
                    int(seed), user, voice, rate, phases, truth, _check1, enrol=enrol)


def _place_box(env: CyeEnv, a: tuple[float, float], b: tuple[float, float], frac: float,
               size: tuple[float, float]) -> tuple[tuple[float, float, float, float],
                                                   dict[str, Any]]:
    """A box on the known-map path a -> b, `frac` of the way along it but at least 2.4 m from
    a and 1.2 m from b, and the geometry of the user's detour: the path's direction there,
    the box's freer side, and the box's half extents along and across the path."""
    path = _known_path(env, a, b)
    seg = np.diff(path, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    total = float(lens.sum())
    s_at = min(max(frac * total, 2.4), max(total - 1.2, 0.5 * total))
    cum = np.concatenate([[0.0], np.cumsum(lens)])
    k = int(min(np.searchsorted(cum, s_at, side="right") - 1, len(lens) - 1))
    ux, uy = (float(v) for v in seg[k] / lens[k])
    cx, cy = (float(v) for v in path[k] + (s_at - cum[k]) * seg[k] / lens[k])
    hx, hy = size
    clearance = env.known_map.clearance()
    best: tuple[float, float, float] | None = None
    for sgn in (1.0, -1.0):  # the side with the most room all along the detour
        nx, ny = -uy * sgn, ux * sgn
        across = hx * abs(nx) + hy * abs(ny)
        room = math.inf
        for f in np.linspace(-1.0, 1.0, 9):
            x = cx + nx * (across + 0.45) + ux * f * 0.8
            y = cy + ny * (across + 0.45) + uy * f * 0.8
            row, col = env.known_map.world_to_cell(x, y)
            c = float(clearance[row, col]) if env.known_map.in_bounds(row, col) else 0.0
            room = min(room, c)
        if best is None or room > best[0]:
            best = (room, nx, ny)
    assert best is not None
    _, nx, ny = best
    geo = {"along": (ux, uy), "side": (nx, ny), "ahead": hx * abs(ux) + hy * abs(uy),
           "across": hx * abs(nx) + hy * abs(ny)}
    return (round(cx, 3), round(cy, 3), hx, hy), geo


def _near(p: Any, q: tuple[float, float]) -> float:
    return math.hypot(p[0] - q[0], p[1] - q[1])


def _check1(r: ScenarioResult) -> dict[str, tuple[bool, str]]:
    t = r.scenario.truth
    out: dict[str, tuple[bool, str]] = {}
    prog, exe = r.phase("programming"), r.phase("execution")
    stored = [s for s in (prog.facts.get("steps_one", ()) if prog else ()) if isinstance(s, Goto)]
    if len(stored) == 2:
        d1, d2 = _near((stored[0].x, stored[0].y), t["P1"]), _near((stored[1].x, stored[1].y),
                                                                   t["P2"])
        out["programmed"] = (d1 < 0.45 and d2 < 0.45,
                             f"Program One = 2 Gotos, {d1:.2f} m and {d2:.2f} m from the points "
                             "the user pointed at")
    else:
        held = prog.facts.get("steps_one") if prog is not None else None
        out["programmed"] = (False, f"Program One holds {held}")
    if exe is None:
        out["executed"] = (False, "no execution phase")
        return out
    box = t.get("box")
    blocked = exe.facts.get("leg2_blocked", False)
    out["box blocks leg 2"] = (bool(blocked), f"box at ({box[0]:.2f}, {box[1]:.2f}), "
                               f"{box[2] * 2:.2f} x {box[3] * 2:.2f} m, on the planned leg"
                               if box else "no box")
    moves_during = exe.facts.get("moves_while_preempted", 0)
    out["waive took over"] = (moves_during > 0,
                              f"{moves_during} period(s) of Move while Program One was "
                              "preempted")
    done = [e for _, e in exe.events("completed") if "program 'one'" in e.message]
    out["resumed and completed"] = (bool(done), "done: program 'one'" if done else
                                    "Program One did not complete")
    if len(stored) == 2:
        p1s = (stored[0].x, stored[0].y)
        dmin = float(np.min(np.hypot(exe.poses[:, 0] - p1s[0], exe.poses[:, 1] - p1s[1])))
        out["visited P1"] = (dmin < 0.35, f"closest approach to P1 {dmin:.2f} m")
    final = exe.facts["final_pose"]
    d_int = _near(final, t["P2"])
    out["arrived at P2"] = (d_int < 0.5, f"stopped {d_int:.2f} m from the P2 the user meant")
    upd = exe.facts.get("model_updates", 0)
    out["CDHMM updated"] = (upd > 0, f"{upd} model update(s) from the execution")
    if exe.facts.get("stop_probe"):
        out.update(_check_probe(exe))
    return out


def _check_probe(ph: PhaseResult) -> dict[str, tuple[bool, str]]:
    lat = ph.facts.get("stop_latency")
    halted = bool(ph.events("halted") or any("halted" in e.message for _, e in ph.events("stop")))
    return {"stop halted the program": (lat is not None and halted,
                                        f"Stop commanded {lat:.2f} s after the Stop ended"
                                        if lat is not None else "no Stop commanded")}


# ----------------------------------------------------------------------------- scenario 2
def scenario2(seed: int = 0, *, stop_probe: StopProbe = None, enrol: bool = True) -> Scenario:
    """Fig. 8: program "Vacuum On" + "Cover Area" (two-handed Point), execute it again."""
    rng = np.random.default_rng([2, int(seed)])
    voice = VOICES[(int(seed) + 1) % len(VOICES)]
    rate = int(rng.integers(150, 191))
    x0, y0 = _u(rng, 1.4, 1.8), _u(rng, 0.9, 1.05)  # open floor, clear of the chairs
    x1, y1 = x0 + _u(rng, 1.1, 1.5), y0 + _u(rng, 0.55, 0.7)
    c0, c1 = (round(x0, 2), round(y0, 2)), (round(x1, 2), round(y1, 2))
    user = sample_user(rng, 2000 + int(seed)).at(
        (_u(rng, 2.0, 2.8), _u(rng, 3.2, 3.6)), -math.pi / 2 + _u(rng, -0.25, 0.25))
    left, right = _hands_for(user, c0, c1)
    truth: dict[str, Any] = {"area": (c0, c1)}

    def programming(ctx: dict[str, Any]) -> tuple[dict[str, Any], list[Cue]]:
        return {}, [
            Cue(Say("program two", expect="program_record"), delay=1.0),
            Cue(Say("vacuum on", expect="vacuum"), when=heard("learning"), delay=0.5),
            Cue(PointArea(left, right), when=robot_idle(0.8)),
            Cue(Say("complete", expect="program_complete"), when=robot_idle(1.0)),
        ]

    def execution(ctx: dict[str, Any]) -> tuple[dict[str, Any], list[Cue]]:
        return {}, [
            Cue(Say("execute program two", expect="program_execute"), delay=1.0),
            *_probe_cues(stop_probe, "two", 8.0),
        ]

    phases = [
        Phase("programming", "programming Program Two (Fig. 8, steps 1-5)", 2 * int(seed),
              programming, max_time=180.0),
        Phase("execution", "executing Program Two again on a fresh floor", 2 * int(seed) + 1,
              execution, max_time=180.0),
    ]
    return Scenario("scenario2", "Scenario 2: Program Two, vacuum an area shown with two hands",
                    int(seed), user, voice, rate, phases, truth, _check2, enrol=enrol)


def _coverage(env: CyeEnv, rect: tuple[float, float, float, float], inset: float) -> float:
    """Cleaned fraction of the free floor inside `rect` shrunk by `inset` on every side."""
    cov = env.coverage
    x0, y0, x1, y1 = rect
    x0, x1 = sorted((x0, x1))
    y0, y1 = sorted((y0, y1))
    x0, y0, x1, y1 = x0 + inset, y0 + inset, x1 - inset, y1 - inset
    if x1 <= x0 or y1 <= y0:
        return 0.0
    km = env.known_map
    r0, c0 = km.world_to_cell(x0, y0)
    r1, c1 = km.world_to_cell(x1, y1)
    free = cov.free[r0 : r1 + 1, c0 : c1 + 1]
    clean = cov.cleaned[r0 : r1 + 1, c0 : c1 + 1] & free
    return float(clean.sum()) / max(1, int(free.sum()))


def _check2(r: ScenarioResult) -> dict[str, tuple[bool, str]]:
    t = r.scenario.truth
    (ax0, ay0), (ax1, ay1) = t["area"]
    out: dict[str, tuple[bool, str]] = {}
    prog, exe = r.phase("programming"), r.phase("execution")
    steps = prog.facts.get("steps_two", ()) if prog else ()
    kinds = [s.kind for s in steps]
    areas = [s for s in steps if isinstance(s, AreaCoverage)]
    if kinds == ["vacuum", "area_coverage"] and steps[0].on:
        a = areas[0]
        got = sorted([(a.x0, a.y0), (a.x1, a.y1)])
        want = sorted([(ax0, ay0), (ax1, ay1)])
        d = max(_near(got[0], want[0]), _near(got[1], want[1]))
        out["programmed"] = (d < 0.45, f"Program Two = vacuum(on), area_coverage; corners "
                             f"within {d:.2f} m of the points the user pointed at")
    else:
        out["programmed"] = (False, f"Program Two holds {kinds}")
    if exe is None:
        out["executed"] = (False, "no execution phase")
        return out
    done = [e for _, e in exe.events("completed") if "program 'two'" in e.message]
    out["re-executed"] = (bool(done), "done: program 'two'" if done else
                          "Program Two did not complete")
    cov = exe.facts.get("coverage_intended", 0.0)
    cov_s = exe.facts.get("coverage_stored", 0.0)
    out["area vacuumed"] = (cov >= 0.85, f"{100 * cov:.1f} % of the area the user showed "
                            f"(inset 0.15 m), {100 * cov_s:.1f} % of the one understood")
    out["vacuum on"] = (bool(exe.facts.get("vacuum_on")), "the vacuum is on at the end")
    if exe.facts.get("stop_probe"):
        out.update(_check_probe(exe))
    return out


# ----------------------------------------------------------------------------- running
def _phase_facts(sc: Scenario, ph: Phase, agent: MultimodalAgent, res: PhaseResult,
                 obs: dict[str, Any], stop_probe: bool) -> None:
    env: CyeEnv = agent.env.unwrapped
    f = res.facts
    f["final_pose"] = _xyt(env)
    f["collisions"] = env.collisions
    f["bumps"] = env.bumps
    f["vacuum_on"] = bool(obs["vacuum"])
    for name in ("one", "two"):
        f[f"steps_{name}"] = _stored_steps(agent, name)
    f["model_updates"] = sum(1 for u in res.understandings for m in u.messages
                             if "CDHMM" in m and "updated" in m)
    f["moves_while_preempted"] = sum(
        1 for u in res.understandings
        if any(v.task == "move" and v.state == "running" for v in u.stack)
        and any(v.state == "preempted" and v.label.startswith("program") for v in u.stack))
    if "box" in sc.truth and ph.name == "execution":
        a, b = sc.truth["leg"]
        cx, cy, hx, hy = sc.truth["box"]
        path = _known_path(env, a, b)
        f["leg2_blocked"] = _path_hits_box(path, (cx, cy, hx + 0.2, hy + 0.2))
    if "area" in sc.truth:
        (x0, y0), (x1, y1) = sc.truth["area"]
        f["coverage_intended"] = _coverage(env, (x0, y0, x1, y1), 0.15)
        areas = [s for s in f.get("steps_two", ()) if isinstance(s, AreaCoverage)]
        if areas:
            a = areas[0]
            f["coverage_stored"] = _coverage(env, (a.x0, a.y0, a.x1, a.y1), 0.15)
    f["stop_probe"] = stop_probe
    if stop_probe:
        f.update(_stop_latency(res))


def _xyt(env: CyeEnv) -> tuple[float, float, float]:
    p = env.true_pose
    return (p.x, p.y, p.theta)


def _known_path(env: CyeEnv, a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
    """The path a -> b planned on the robot's known map (no bumps learned)."""
    from cye.envs.planning import GridPlanner

    return np.asarray(GridPlanner(env.known_map, inflation=env.inflation).plan(a, b).waypoints)


def _path_hits_box(path: np.ndarray, box: tuple[float, float, float, float]) -> bool:
    cx, cy, hx, hy = box
    for p, q in zip(path[:-1], path[1:], strict=True):
        for s in np.linspace(0.0, 1.0, 50):
            x, y = p + s * (q - p)
            if abs(x - cx) <= hx and abs(y - cy) <= hy:
                return True
    return False


def _stop_latency(res: PhaseResult) -> dict[str, Any]:
    """From the end of the user's Stop (the word's audible end, or the later fist's gesture
    end) to the period in which the wheels were commanded to zero (the env's Stop primitive)."""
    rec = next((a for a in res.actions if a.label.startswith("Stop")), None)
    if rec is None:
        return {}
    if rec.kind == "Say":
        end = rec.speech_end
    else:
        grasps = [s["end"] for s in rec.segments if s["name"] == "grasp"]
        end = max(grasps) if grasps else rec.end
    stops = [t for t in res.commands(Stop) if t >= rec.start]
    out: dict[str, Any] = {"stop_kind": "word" if rec.kind == "Say" else "fists",
                           "stop_end": end}
    if stops:
        out["stop_latency"] = stops[0] - end
        # standstill: first period after the command whose true speed is ~0
        i = int(np.searchsorted(res.times, stops[0]))
        v = np.hypot(np.diff(res.poses[:, 0]), np.diff(res.poses[:, 1])) / np.maximum(
            np.diff(res.times), 1e-9)
        still = [res.times[j + 1] for j in range(max(i, 0), len(v)) if v[j] < 0.01]
        if still:
            out["standstill_after"] = still[0] - end
    return out


def _waive_latencies(res: PhaseResult) -> list[float]:
    """Per waiving bout: from the end of its first Waive gesture to the first Move commanded."""
    out = []
    moves = res.commands(Move)
    for a in res.actions:
        if a.kind != "Waive" or not a.segments:
            continue
        first = min(a.segments, key=lambda s: s["start"])
        later = [t for t in moves if t >= first["start"]]
        if later and later[0] < a.end + 5.0:
            out.append(later[0] - first["end"])
    return out


def _frame(env: CyeEnv, u: Understanding | None, lines: list[str], sc: Scenario,
           title: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    top = env.render_camera("top")
    mp = _map_with_user(env, sc, scale=2)
    h = max(top.shape[0], mp.shape[0])
    pad = lambda im: np.pad(im, ((0, h - im.shape[0]), (0, 0), (0, 0)),  # noqa: E731
                            constant_values=255)
    img = np.hstack([pad(top), pad(mp)])
    panel = Image.new("RGB", (img.shape[1], 96), (255, 255, 255))
    d = ImageDraw.Draw(panel)
    d.text((4, 2), title[:80], fill=(0, 0, 0))
    stack = (u.stack_text.splitlines()[0] if u is not None and u.stack_text else "idle")
    d.text((4, 14), f"t={env.time:6.1f}s  stack: {stack}"[:80], fill=(20, 60, 160))
    for k, line in enumerate(lines[-5:]):
        d.text((4, 28 + 13 * k), line[:80], fill=(160, 40, 40) if "! " in line else (0, 0, 0))
    return np.vstack([img, np.asarray(panel)])


def _map_with_user(env: CyeEnv, sc: Scenario, scale: int = 4) -> np.ndarray:
    """The map picture with the user (purple dot), the points they meant (purple crosses) and
    the area they showed (purple frame)."""
    from PIL import Image, ImageDraw

    from cye.envs.map_render import render_map

    img = Image.fromarray(render_map(env, scale=scale))
    d = ImageDraw.Draw(img)
    ny = env.known_map.shape[0]
    res = env.known_map.resolution

    def px(x: float, y: float) -> tuple[float, float]:
        return (x / res * scale, (ny - y / res) * scale)

    purple = (140, 60, 170)
    ux, uy = sc.user.position
    r = 3 * scale / 2
    d.ellipse([px(ux, uy)[0] - r, px(ux, uy)[1] - r, px(ux, uy)[0] + r, px(ux, uy)[1] + r],
              fill=purple)
    for key in ("P1", "P2"):
        if key in sc.truth:
            x, y = px(*sc.truth[key])
            d.line([x - r, y - r, x + r, y + r], fill=purple, width=2)
            d.line([x - r, y + r, x + r, y - r], fill=purple, width=2)
    if "area" in sc.truth:
        (x0, y0), (x1, y1) = sc.truth["area"]
        a, b = px(min(x0, x1), max(y0, y1)), px(max(x0, x1), min(y0, y1))
        d.rectangle([a, b], outline=purple, width=1)
    return np.asarray(img)


def run_scenario(
    sc: Scenario,
    *,
    gestures: GestureRecognizer | None = None,
    speech: SphinxRecognizer | None = None,
    out: str | os.PathLike[str] | None = None,
    video: bool = False,
    frame_every: int = 5,
    progress: Callable[[str, float], None] | None = None,
) -> ScenarioResult:
    """Run `sc` from signals (module doc). `gestures` is copied (the enrolment adapts the
    copy); `out` writes per phase ``map_<phase>.png`` (and ``map.png`` of the last), with
    ``video`` a GIF ``run.gif``, and ``log.txt``; `progress(phase, sim_time)` is called each
    period."""
    import gymnasium as gym

    os.environ.setdefault("MUJOCO_GL", "egl")
    import copy

    import cye  # noqa: F401  (registers the envs)

    rec = copy.deepcopy(gestures) if gestures is not None else train_gesture_recognizer()
    env = gym.make("cye/Interactive-v0", render_mode="rgb_array" if video else None,
                   width=240, height=200)
    agent = MultimodalAgent(env, AgentConfig(), speech=speech, gestures=rec)
    rng = np.random.default_rng([7, sc.seed, len(sc.name)])
    user = SimulatedUser([], sc.user, rng, voice=sc.voice, rate=sc.rate, snr_db=sc.snr_db,
                         sample_rate=agent.sample_rate)
    result = ScenarioResult(sc, [])
    log = result.log
    log.append(f"# {sc.title}, seed {sc.seed}")
    log.append(f"# user {sc.user.user_id} at ({sc.user.position[0]:.2f}, "
               f"{sc.user.position[1]:.2f}) facing {math.degrees(sc.user.facing):.0f} deg, "
               f"voice {sc.voice} at {sc.rate} wpm, {sc.snr_db:.0f} dB SNR")
    if sc.enrol:
        log.append("# enrolment: " + agent.adapt_gestures([enrolment_recording(sc.user, rng)]))
    frames: list[np.ndarray] = []
    outdir = Path(out) if out is not None else None
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
    for ph in sc.phases:
        base = env.unwrapped
        ctx = {"agent": agent, "env": base, "scenario": sc, "results": result.phases}
        options, script = ph.prepare(ctx)
        probe = any(c.label.startswith("Stop") for c in script)
        obs, info = agent.reset(seed=ph.seed, options=options)
        user.restart(0.0, script)
        log.append(f"== {ph.name}: {ph.title}")
        if options.get("obstacles"):
            o = options["obstacles"][0]
            log.append(f"   a box not on the robot's map at ({o['x']:.2f}, {o['y']:.2f}), "
                       f"{2 * o['half_x']:.2f} x {2 * o['half_y']:.2f} m")
        agent.entries.clear()
        u: Understanding = info["understanding"]
        us: list[Understanding] = []
        times, poses = [agent.now], [_xyt(base)]
        odo, hit = [tuple(float(v) for v in obs["pose"])], [False]
        idle_since: float | None = None
        n = 0
        while agent.now < ph.max_time - 1e-9:
            view = user.view(agent.now, _xyt(base), u)
            if user.done:
                idle_since = view.idle_since
                if idle_since is not None and agent.now - idle_since >= ph.settle:
                    break
            inp = user.signals(agent.now, agent.now + agent.period, view)
            obs, _, _, _, info = agent.step(inp)
            u = info["understanding"]
            user.observe(u)
            us.append(u)
            times.append(agent.now)
            poses.append(_xyt(base))
            odo.append(tuple(float(v) for v in obs["pose"]))
            hit.append(bool(info.get("collision", False)))
            n += 1
            if video and n % frame_every == 0:
                frames.append(_frame(base, u, [m for _, m in agent.entries], sc,
                                     f"{sc.title}: {ph.name}"))
            if progress is not None:
                progress(ph.name, agent.now)
        res = PhaseResult(ph.name, us, np.asarray(times), np.asarray(poses),
                          list(user.records), agent.now, odometry=np.asarray(odo),
                          collided=np.asarray(hit))
        user.records.clear()
        _phase_facts(sc, ph, agent, res, obs, probe)
        merged = sorted(user.log + agent.entries, key=lambda x: x[0])
        user.log.clear()
        log += [f"t={t:7.2f}s  {m}" for t, m in merged]
        if not user.done:
            log.append(f"! the user's script did not finish in {ph.max_time:.0f} s "
                       f"(waiting at: {user.current.label if user.current else '?'})")
        result.phases.append(res)
        if outdir is not None:
            from PIL import Image

            p = outdir / f"map_{ph.name}.png"
            Image.fromarray(_map_with_user(base, sc)).save(p)
            result.files.append(p)
        if video:
            frames.append(_frame(base, u, [m for _, m in agent.entries], sc,
                                 f"{sc.title}: {ph.name} (end)"))
    result.checks = sc.check(result)
    result.metrics = _metrics(result)
    log.append("== outcome")
    log += result.summary().splitlines()
    if outdir is not None:
        import shutil

        last = outdir / f"map_{sc.phases[-1].name}.png"
        shutil.copyfile(last, outdir / "map.png")
        result.files.insert(0, outdir / "map.png")
        if video and frames:
            import imageio.v3 as iio

            gif = outdir / "run.gif"
            iio.imwrite(gif, frames, duration=1000 * frame_every * agent.period / 4, loop=0)
            result.files.append(gif)
        lp = outdir / "log.txt"
        lp.write_text("\n".join(log) + "\n", encoding="utf-8")
        result.files.append(lp)
    env.close()
    return result


def _metrics(r: ScenarioResult) -> dict[str, Any]:
    m: dict[str, Any] = {}
    exe = r.phase("execution")
    acts = [a for p in r.phases for a in p.actions if a.expect is not None]
    first = sum(1 for a in acts if a.attempts == 1 and a.outcome == "understood")
    m["commands understood the first time"] = f"{first}/{len(acts)}"
    m["repeats"] = sum(max(0, a.attempts - 1) for a in acts)
    if exe is not None:
        start = next((a for a in exe.actions if a.label.startswith('say "execute')), None)
        done = [t for t, e in exe.events("completed") if "program" in e.message]
        if start is not None and done:
            m["time to complete (s)"] = float(done[-1] - start.speech_end)
        waives = _waive_latencies(exe)
        if waives:
            m["waive latency (s)"] = waives
        if "stop_latency" in exe.facts:
            m["stop latency (s)"] = float(exe.facts["stop_latency"])
            m["stop kind"] = exe.facts["stop_kind"]
            if "standstill_after" in exe.facts:
                m["standstill after stop (s)"] = float(exe.facts["standstill_after"])
        m["collisions (execution)"] = exe.facts.get("collisions", 0)
        m["bumps (execution)"] = exe.facts.get("bumps", 0)
    return m
