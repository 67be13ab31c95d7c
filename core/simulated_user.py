"""A simulated user: a scenario script in, microphone audio and both gloves' streams out.

The chain runs on signals, not on symbols: what the user "says" is synthesised by espeak-ng
(`cye.recognition.speech.synthesize`), resampled to the microphone's 16 kHz and mixed into a
continuous stream with a little white noise (``snr_db`` below the speech level); what the user's
hands do comes from the glove simulator (`cye.recognition.glove`: a 22-sensor CyberGlove and a
wrist tracker per hand, the user standing at a position in the room): non-gesture movement all
the time, and the scripted gestures spliced in when the user makes them.

A script is a list of `Cue`s, performed in order. A cue waits until the previous one is done
(for a command with ``expect``: until the system has understood it, see below), then until its
``when`` condition holds (the user watches the robot: `robot_idle`, `robot_near`, `heard`, ...),
then ``delay`` seconds, and then the user acts:

- `Say` ("program one"): speech;
- `Point` (a floor target, one hand), optionally saying something while pointing ("go there"
  starts ``say_delay`` s after the arm starts moving, so the deictic falls into the hold);
- `PointArea`: both hands point at two corners (the left hand at the corner on the user's
  left) while saying "cover area";
- `Waive`: the user starts waiving (one Waive gesture after the other, back to back) toward a
  world direction, or toward a floor point as seen from the robot's current position (the
  direction is taken anew for each stroke group); a later `Waive` changes the direction;
  `StopWaiving` ends it after the current gesture;
- `Fists`: two closed fists (Stop, Table 2).

Feedback: a cue with ``expect`` (a task name of the semantics table, e.g. "goto") is confirmed
when fusion makes that task from symbols of the action; if fusion rejects the action's words
(e.g. low confidence) or nothing comes within ``patience`` seconds, or the executor answers
"Stop is in force", the user repeats the action, up to ``retries`` times, as a person would
after "sorry?". Every action is logged with its ground truth (`ActionRecord`: spoken words and
their times, gesture segments and their parameters, attempts), which the scenarios and the
bench compare with what the system understood.

Per period the runner calls ``user.signals(t0, t1, view)`` for the period's `UserInput` and,
after the agent's step, ``user.observe(understanding)``. Randomness comes only from the
generator given (voice jitter-free: espeak-ng is deterministic).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from cye.agent import GloveFrames, Understanding, UserInput
from cye.recognition.glove import (
    FRAME_SIZE,
    HANDS,
    RATE,
    GestureEvent,
    Recording,
    UserProfile,
    generate_recording,
    sample_user,
)
from cye.types import wrap_angle

if TYPE_CHECKING:
    from cye.recognition.speech import Speech

__all__ = [
    "ActionRecord",
    "Condition",
    "Cue",
    "Fists",
    "Point",
    "PointArea",
    "Say",
    "SimulatedUser",
    "StopWaiving",
    "View",
    "Waive",
    "after",
    "all_of",
    "any_of",
    "enrolment_recording",
    "heard",
    "robot_idle",
    "robot_near",
]

Hand = Literal["left", "right"]


# ----------------------------------------------------------------------------- script
@dataclass(frozen=True)
class Say:
    """Speak `text`; ``expect``: the task fusion should make of it (for repeats); a repeat
    uses the next of `rephrase` (if any) and is spoken a little slower."""

    text: str
    expect: str | None = None
    rephrase: tuple[str, ...] = ()


@dataclass(frozen=True)
class Point:
    """Point at floor `target` with `hand`, saying `say` (if any) ``say_delay`` s after the arm
    starts moving."""

    target: tuple[float, float]
    hand: Hand = "right"
    say: str | None = None
    say_delay: float = 0.5
    expect: str | None = None
    rephrase: tuple[str, ...] = ("go here", "go to that")


@dataclass(frozen=True)
class PointArea:
    """Point with both hands at two floor positions (`left`: the left hand's), saying `say`."""

    left: tuple[float, float]
    right: tuple[float, float]
    say: str | None = "cover area"
    say_delay: float = 0.5
    expect: str | None = "area_coverage"
    rephrase: tuple[str, ...] = ()


@dataclass(frozen=True)
class Waive:
    """Start (or redirect) waiving with `hand`: toward world `direction` (rad), toward floor
    point `toward` as seen from the robot's true position, or as `policy(view)` says for each
    gesture (a direction, or None: stop waiving), e.g. a user who anticipates where the robot
    will be by the time the gesture is recognised (`View.ahead`)."""

    direction: float | None = None
    toward: tuple[float, float] | None = None
    policy: Callable[[View], float | None] | None = None
    hand: Hand = "right"
    watch: Callable[[View], None] | None = None  # called every period while waiving

    def __post_init__(self) -> None:
        given = [x is not None for x in (self.direction, self.toward, self.policy)]
        if sum(given) != 1:
            raise ValueError("a Waive needs exactly one of direction, toward or policy")


@dataclass(frozen=True)
class StopWaiving:
    """Stop waiving (after the gesture in progress)."""


@dataclass(frozen=True)
class Fists:
    """Make two closed fists (Stop); ``expect`` defaults to the Stop task."""

    expect: str | None = "stop"


Action = Say | Point | PointArea | Waive | StopWaiving | Fists


@dataclass
class View:
    """What the user sees at time `t`: the robot (true pose, velocity and speed), what the
    system said (the latest `Understanding`), since when the robot has been idle, and every
    execution event kind heard since the user's last action (`heard`)."""

    t: float
    pose: tuple[float, float, float]
    speed: float = 0.0
    understanding: Understanding | None = None
    idle_since: float | None = None
    heard: tuple[str, ...] = ()
    velocity: tuple[float, float] = (0.0, 0.0)

    def ahead(self, seconds: float) -> tuple[float, float]:
        """Where the robot will be in `seconds` if it keeps its velocity."""
        return (self.pose[0] + self.velocity[0] * seconds,
                self.pose[1] + self.velocity[1] * seconds)


Condition = Callable[[View], bool]


def robot_idle(for_s: float = 1.0) -> Condition:
    """The robot has stood still with nothing to do (no task running or waiting; halted
    programs do not count; Stop lifted) for `for_s` s."""
    return lambda v: v.idle_since is not None and v.t - v.idle_since >= for_s - 1e-9


def robot_near(xy: Sequence[float], radius: float) -> Condition:
    """The robot's true position is within `radius` m of `xy`."""
    x, y = float(xy[0]), float(xy[1])
    return lambda v: math.hypot(v.pose[0] - x, v.pose[1] - y) <= radius


def heard(kind: str) -> Condition:
    """The system has reported an execution event `kind` (e.g. "stored") since the cue was
    armed."""
    return lambda v: kind in v.heard


def after(t: float) -> Condition:
    """Sim time has reached `t`."""
    return lambda v: v.t >= t


def all_of(*conds: Condition) -> Condition:
    """All conditions hold."""
    return lambda v: all(c(v) for c in conds)


def any_of(*conds: Condition) -> Condition:
    """Any condition holds."""
    return lambda v: any(c(v) for c in conds)


@dataclass(frozen=True)
class Cue:
    """One step of a script (module doc): `action` once the previous cue is done, `when` holds
    (checked each period, given up after `timeout` s) and `delay` s have passed."""

    action: Action
    when: Condition | None = None
    delay: float = 0.0
    timeout: float = 120.0
    label: str = ""
    retries: int = 2
    patience: float = 4.0


# ----------------------------------------------------------------------------- ground truth
@dataclass
class ActionRecord:
    """What the user did for one cue (ground truth), and how it went.

    `start`/`end`: when the action's signals began and ended (s); `words`: (word, start, end)
    spoken; `speech_end`: when audible speech ended (energy); `segments`: the glove simulator's
    gesture segments (hand, name, start, end, params); `attempts`: how often it was performed;
    `outcome`: "done", "understood", "not understood" or "timed out" (the condition never held).
    """

    label: str
    kind: str
    armed: float
    start: float = math.nan
    end: float = math.nan
    words: list[tuple[str, float, float]] = field(default_factory=list)
    speech_end: float = math.nan
    segments: list[dict[str, Any]] = field(default_factory=list)
    attempts: int = 0
    outcome: str = "pending"
    expect: str | None = None
    detail: dict[str, Any] = field(default_factory=dict)


# ----------------------------------------------------------------------------- audio
def _speech_end(samples: np.ndarray, rate: int) -> float:
    """Seconds from the start of `samples` to the end of audible speech (last 10 ms frame above
    5 % of the loudest frame's rms)."""
    x = samples.astype(np.float64)
    n = max(1, int(0.01 * rate))
    k = len(x) // n
    if k == 0:
        return len(x) / rate
    e = np.sqrt(np.mean(x[: k * n].reshape(k, n) ** 2, axis=1))
    act = np.flatnonzero(e > 0.05 * max(float(e.max()), 1e-9))
    return (int(act[-1]) + 1) * n / rate if act.size else 0.0


class _Microphone:
    """A continuous 16 kHz stream: white noise plus the utterances placed on it."""

    def __init__(self, rate: int, noise_rms: float, rng: np.random.Generator) -> None:
        self.rate = rate
        self.noise_rms = noise_rms
        self.rng = rng
        self.clips: list[tuple[int, np.ndarray]] = []

    def place(self, t: float, samples: np.ndarray) -> None:
        self.clips.append((int(round(t * self.rate)), samples.astype(np.float64)))

    def chunk(self, t0: float, t1: float) -> np.ndarray:
        a, b = int(round(t0 * self.rate)), int(round(t1 * self.rate))
        out = self.rng.normal(0.0, self.noise_rms, b - a)
        keep = []
        for s, x in self.clips:
            e = s + len(x)
            lo, hi = max(a, s), min(b, e)
            if lo < hi:
                out[lo - a : hi - a] += x[lo - s : hi - s]
            if e > b:
                keep.append((s, x))
        self.clips = keep
        return np.clip(np.round(out), -32768, 32767).astype(np.int16)


# ----------------------------------------------------------------------------- gloves
class _Gloves:
    """Both gloves' frames on the global 60 Hz grid (frame n at n / 60 s): generated ahead as
    non-gesture movement, gestures spliced in (a short blend from the last frame keeps the
    stream continuous)."""

    BLEND = 12  # frames (0.2 s)

    def __init__(self, user: UserProfile, rng: np.random.Generator) -> None:
        self.user = user
        self.rng = rng
        self.base = 0  # global index of buf[0]
        self.buf = {h: np.zeros((0, FRAME_SIZE)) for h in HANDS}
        self.last: dict[str, np.ndarray | None] = {h: None for h in HANDS}
        self.emitted = 0  # frames handed out so far
        self.gesture_until = 0  # the buffer holds scripted gestures up to this index

    @property
    def end(self) -> int:
        return self.base + len(self.buf["left"])

    def _tail(self, hand: str) -> np.ndarray | None:
        b = self.buf[hand]
        return b[-1] if len(b) else self.last[hand]

    def _append(self, rec: Recording) -> None:
        for h in HANDS:
            new = np.array(rec.frames[h], dtype=np.float64)
            prev = self._tail(h)
            if prev is not None and len(new):
                k = min(self.BLEND, len(new))
                w = np.linspace(1.0, 0.0, k + 1)[1:, None]
                d = prev - new[0]
                d[25:28] = (d[25:28] + np.pi) % (2 * np.pi) - np.pi
                new[:k] += w * d
                new[:k, :22] = np.clip(np.round(new[:k, :22]), 0.0, 255.0)
                new[:, 25:28] = (new[:, 25:28] + np.pi) % (2 * np.pi) - np.pi
            self.buf[h] = np.concatenate([self.buf[h], new])

    def truncate(self, n: int) -> None:
        """Drop the frames from global index `n` on (never frames already handed out)."""
        n = max(n, self.emitted)
        k = n - self.base
        for h in HANDS:
            self.buf[h] = self.buf[h][:k]

    def fill_to(self, n: int) -> None:
        """Non-gesture movement until frame `n` exists."""
        while self.end < n:
            rec = generate_recording(self.user, [], self.rng, lead=3.0, tail=0.0,
                                     t0=self.end / RATE)
            self._append(rec)

    def gesture(self, n: int, event: GestureEvent, tail: float = 0.4) -> Recording:
        """Splice `event` in from frame `n`; return its recording (times on the global grid)."""
        self.truncate(n)
        self.fill_to(n)
        self.truncate(n)
        rec = generate_recording(self.user, [event], self.rng, lead=0.0, tail=tail, t0=n / RATE)
        self._append(rec)
        self.gesture_until = self.end
        return rec

    def take(self, t0: float, t1: float) -> GloveFrames:
        a = max(self.emitted, int(math.ceil(t0 * RATE - 1e-9)))
        b = int(math.ceil(t1 * RATE - 1e-9))
        self.fill_to(b)
        i, j = a - self.base, b - self.base
        left, right = self.buf["left"][i:j], self.buf["right"][i:j]
        t = np.arange(a, b) / RATE
        self.emitted = b
        for h in HANDS:
            if j > 0:
                self.last[h] = self.buf[h][j - 1].copy()
            self.buf[h] = self.buf[h][j:]
        self.base = b
        return GloveFrames(t, left.copy(), right.copy())


def enrolment_recording(
    user: UserProfile,
    rng: np.random.Generator,
    targets: Sequence[tuple[float, float]] | None = None,
) -> Recording:
    """A short labelled glove recording for supervised adaptation (§3.1): the user points at
    marks on the floor with each hand, waives, makes a fist with each hand (one hand at a time:
    the transcript is known)."""
    x, y = user.position
    c, s = math.cos(user.facing), math.sin(user.facing)
    if targets is None:
        rel = [(1.5, 0.6), (1.5, -0.6), (2.5, 0.9), (2.5, -0.9), (3.0, 0.3), (2.0, -0.2),
               (1.2, 0.0), (3.0, -0.6)]
        targets = [(min(max(x + c * f - s * l, 0.3), 5.7), min(max(y + s * f + c * l, 0.3), 4.7))
                   for f, l in rel]
    script = []
    for k, tg in enumerate(targets):
        script.append(GestureEvent("point", "left" if k % 2 == 0 else "right",
                                   target=tuple(tg), gap=0.8))
    script += [GestureEvent("waive", "right", direction=user.facing + 0.5, gap=0.8),
               GestureEvent("waive", "left", direction=user.facing - 0.5, gap=0.8),
               GestureEvent("grasp", "right", gap=0.8), GestureEvent("grasp", "left", gap=0.8)]
    return generate_recording(user, script, rng, lead=0.8, tail=0.8)


# ----------------------------------------------------------------------------- the user
class SimulatedUser:
    """Performs a script of `Cue`s as audio and glove signals (module doc).

    Args:
        script: the cues.
        user: the glove user (`sample_user`), standing at its ``position`` facing ``facing``.
        rng: the generator all randomness comes from.
        voice, rate: the espeak-ng voice and words per minute.
        snr_db: speech level over the microphone's white noise.
        sample_rate: the microphone's rate (the agent's `sample_rate`).
        reaction: seconds between a cue becoming due and the user acting.
    """

    def __init__(
        self,
        script: Sequence[Cue],
        user: UserProfile | None = None,
        rng: np.random.Generator | None = None,
        *,
        voice: str = "en-us",
        rate: int = 170,
        snr_db: float = 30.0,
        sample_rate: int = 16000,
        reaction: float = 0.3,
        gloves: bool = True,
    ) -> None:
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.user = user if user is not None else sample_user(self.rng)
        self.voice, self.rate = voice, int(rate)
        self.sample_rate = int(sample_rate)
        self.reaction = float(reaction)
        self.script = list(script)
        self.mic = _Microphone(self.sample_rate, 3000.0 / 10 ** (snr_db / 20.0), self.rng)
        self.gloves = _Gloves(self.user, self.rng) if gloves else None
        self.records: list[ActionRecord] = []
        self.log: list[tuple[float, str]] = []
        self._speech_cache: dict[str, Speech] = {}
        self.restart(0.0)

    # ------------------------------------------------------------------ script state
    def restart(self, t: float = 0.0, script: Sequence[Cue] | None = None) -> None:
        """Begin (or begin again, e.g. after an env reset: the sim clock restarts) at sim time
        `t`, optionally with a new script. The microphone and gloves restart too."""
        if script is not None:
            self.script = list(script)
        self._i = 0
        self._armed_at = t
        self._due_at: float | None = None
        self._busy_until = t
        self._pending: ActionRecord | None = None  # performed, awaiting the system's answer
        self._pending_action: Action | None = None
        self._heard: list[str] = []
        self._waive: Waive | None = None
        self._idle_since: float | None = None
        self._prev_pose: tuple[float, float, float] | None = None
        self._prev_t: float | None = None
        self.mic.clips = []
        if self.gloves is not None:
            self.gloves = _Gloves(self.user, self.rng)
            n = int(math.ceil(t * RATE - 1e-9))
            self.gloves.base = self.gloves.emitted = n

    @property
    def done(self) -> bool:
        """The whole script has been performed (and confirmed) and the user is quiet."""
        return self._i >= len(self.script) and self._pending is None and self._waive is None

    @property
    def current(self) -> Cue | None:
        """The cue the user is waiting to perform (None when done)."""
        return self.script[self._i] if self._i < len(self.script) else None

    # ------------------------------------------------------------------ per period
    def view(self, t: float, true_pose: Sequence[float], u: Understanding | None) -> View:
        """The user's view at `t` (tracks how long the robot has stood idle)."""
        pose = (float(true_pose[0]), float(true_pose[1]), float(true_pose[2]))
        speed, vel = 0.0, (0.0, 0.0)
        if self._prev_pose is not None and self._prev_t is not None and t > self._prev_t:
            dt = t - self._prev_t
            vel = ((pose[0] - self._prev_pose[0]) / dt, (pose[1] - self._prev_pose[1]) / dt)
            speed = math.hypot(*vel)
        self._prev_pose, self._prev_t = pose, t
        idle = (u is not None and not u.stop_in_force and speed < 0.02
                and not any(v.state != "halted" for v in u.stack))
        if idle:
            if self._idle_since is None:
                self._idle_since = t
        else:
            self._idle_since = None
        return View(t, pose, speed, u, self._idle_since, tuple(self._heard), vel)

    def signals(self, t0: float, t1: float, view: View) -> UserInput:
        """The user's audio and glove frames for the period [t0, t1), after deciding (at t0,
        on `view`) whether to act."""
        self._decide(t0, view)
        self._waiving(t0, t1, view)
        audio = self.mic.chunk(t0, t1)
        glove = self.gloves.take(t0, t1) if self.gloves is not None else None
        return UserInput(audio=audio, glove=glove)

    def observe(self, u: Understanding) -> None:
        """The system's answer for the period: confirms or refutes the pending action."""
        for ev in u.execution:
            self._heard.append(ev.kind)
        rec = self._pending
        if rec is None or rec.expect is None:
            return
        lo, hi = rec.start - 0.05, rec.end + 0.6
        for ev in u.execution:  # "Stop is in force" or "cannot do that": say / show it again
            if ev.kind == "rejected" and ev.data.get("reason") in ("stop_in_force", "invalid") \
                    and ev.data.get("task") == rec.expect:
                rec.detail.setdefault("rejections", []).append(ev.message)
                rec.outcome = "retry"
                return
        for e in u.fusion:
            if e.kind in ("task", "merged") and e.request is not None and \
                    e.request.task == rec.expect and any(
                        lo <= s.end and s.start <= hi for s in e.request.sources):
                rec.outcome = "understood"
                rec.detail["request"] = e.request
                rec.detail["understood_at"] = u.time
                return
            if e.kind == "rejected" and any(
                    s.kind == "word" and lo <= s.end and s.start <= hi for s in e.symbols):
                rec.detail.setdefault("rejections", []).append(e.reason)
                rec.outcome = "retry"

    # ------------------------------------------------------------------ internals
    def _decide(self, t: float, view: View) -> None:
        rec = self._pending
        if rec is not None:
            cue = self.script[self._i - 1]
            if rec.outcome == "understood":
                self._pending = None
            elif t < self._busy_until:
                return
            elif rec.outcome == "retry" or t > rec.end + cue.patience:
                if rec.attempts <= cue.retries:
                    rec.outcome = "pending"
                    self._perform(cue.action, t + self.reaction, rec)
                    return
                rec.outcome = "not understood"
                self._pending = None
            else:
                return
            self._armed_at = t
        if self._i >= len(self.script) or t < self._busy_until:
            return
        cue = self.script[self._i]
        if self._due_at is None:
            if cue.when is not None and not cue.when(view):
                if t - self._armed_at > cue.timeout:
                    self.records.append(ActionRecord(cue.label or type(cue.action).__name__,
                                                     type(cue.action).__name__, self._armed_at,
                                                     outcome="timed out"))
                    self._advance(t)
                return
            self._due_at = t + cue.delay
        if t + 1e-9 < self._due_at:
            return
        rec = ActionRecord(cue.label or self._label(cue.action), type(cue.action).__name__,
                           self._armed_at, expect=getattr(cue.action, "expect", None))
        self.records.append(rec)
        self._perform(cue.action, t + self.reaction, rec)
        self._advance(t)
        if rec.expect is not None:
            self._pending = rec

    def _advance(self, t: float) -> None:
        self._i += 1
        self._due_at = None
        self._armed_at = t

    @staticmethod
    def _label(a: Action) -> str:
        if isinstance(a, Say):
            return f'say "{a.text}"'
        if isinstance(a, Point):
            tgt = f"({a.target[0]:.2f}, {a.target[1]:.2f})"
            return f"point at {tgt}" + (f' + "{a.say}"' if a.say else "")
        if isinstance(a, PointArea):
            return (f"point at ({a.left[0]:.2f}, {a.left[1]:.2f}) and "
                    f"({a.right[0]:.2f}, {a.right[1]:.2f})" + (f' + "{a.say}"' if a.say else ""))
        if isinstance(a, Waive):
            if a.toward is not None:
                return f"waive toward ({a.toward[0]:.2f}, {a.toward[1]:.2f})"
            if a.policy is not None:
                return "waive"
            return f"waive toward {math.degrees(a.direction or 0.0):.0f} deg"
        if isinstance(a, StopWaiving):
            return "stop waiving"
        return "make two fists"

    def _utterance(self, text: str, rephrase: Sequence[str], attempt: int) -> tuple[str, int]:
        """What to say on attempt `attempt` (1-based): the text, then its rephrasings, each
        repeat 10 % slower (people speak slower and differently when not understood)."""
        options = [text, *rephrase]
        k = attempt - 1
        rate = max(80, int(round(self.rate * 0.9**k)))
        return options[min(k, len(options) - 1)], rate

    def _speak(self, text: str, t: float, rec: ActionRecord, rephrase: Sequence[str] = ()
               ) -> float:
        from cye.recognition.speech import synthesize
        from cye.recognition.speech.audio import to_model_rate

        text, rate = self._utterance(text, rephrase, max(1, rec.attempts))
        rec.detail.setdefault("said", []).append(text)
        sp = self._speech_cache.get(f"{text}@{rate}")
        if sp is None:
            sp = self._speech_cache[f"{text}@{rate}"] = synthesize(text, self.voice, rate)
        x = to_model_rate(sp.samples, sp.sample_rate)
        self.mic.place(t, x)
        rec.words = [(w.word, t + w.start, t + w.end) for w in sp.words]
        rec.speech_end = t + _speech_end(x, self.sample_rate)
        return t + len(x) / self.sample_rate

    def _gesture(self, t: float, event: GestureEvent, rec: ActionRecord) -> float:
        if self.gloves is None:
            return t
        n = int(math.ceil(t * RATE - 1e-9))
        r = self.gloves.gesture(n, event)
        segs = [{"hand": s.hand, "name": s.name, "start": s.start, "end": s.end,
                 "params": dict(s.params)} for s in r.gestures()]
        rec.segments += segs
        return max(s["end"] for s in segs) if segs else t

    def _perform(self, a: Action, t: float, rec: ActionRecord) -> None:
        rec.attempts += 1
        self._heard = []
        self.log.append((t, f"user: {rec.label}" + (f" (attempt {rec.attempts})"
                                                     if rec.attempts > 1 else "")))
        rec.start = t
        rec.segments = []
        rec.words = []
        end = t
        if isinstance(a, Say):
            end = self._speak(a.text, t, rec, a.rephrase)
        elif isinstance(a, Point):
            end = self._gesture(t, GestureEvent("point", a.hand, target=tuple(a.target), gap=0.0),
                                rec)
            if a.say:
                end = max(end, self._speak(a.say, t + a.say_delay / self.user.speed, rec,
                                           a.rephrase))
        elif isinstance(a, PointArea):
            end = self._gesture(t, GestureEvent("point", "both",
                                                target=(tuple(a.left), tuple(a.right)), gap=0.0),
                                rec)
            if a.say:
                end = max(end, self._speak(a.say, t + a.say_delay / self.user.speed, rec,
                                           a.rephrase))
        elif isinstance(a, Fists):
            self._waive = None  # the hands stop waiving to make the fists
            end = self._gesture(t, GestureEvent("grasp", "both", gap=0.0), rec)
        elif isinstance(a, Waive):
            self._waive = a
            rec.end = t
            rec.outcome = "done"
            self._waive_rec = rec
            self._next_waive = t
            return
        elif isinstance(a, StopWaiving):
            self._waive = None
            rec.end = t
            rec.outcome = "done"
            return
        rec.end = end
        if rec.expect is None:
            rec.outcome = "done"
        self._busy_until = end

    def _waiving(self, t0: float, t1: float, view: View) -> None:
        a = self._waive
        if a is None or self.gloves is None:
            return
        if a.watch is not None:
            a.watch(view)
        if t1 + 0.1 < self._next_waive:
            return
        start = max(self._next_waive, t0)
        rec = self._waive_rec
        if a.policy is not None:
            d = a.policy(view)
            if d is None:
                self._waive = None
                rec.detail["stopped"] = t0
                self.log.append((t0, "user: stops waiving"))
                return
            direction = float(d)
        elif a.toward is not None:
            direction = math.atan2(a.toward[1] - view.pose[1], a.toward[0] - view.pose[0])
        else:
            direction = float(a.direction or 0.0)
        direction = wrap_angle(direction)
        n = int(math.ceil(start * RATE - 1e-9))
        r = self.gloves.gesture(n, GestureEvent("waive", a.hand, direction=direction, gap=0.0),
                                tail=0.0)
        for s in r.gestures():
            rec.segments.append({"hand": s.hand, "name": s.name, "start": s.start,
                                 "end": s.end, "params": dict(s.params)})
        rec.end = max(rec.end, max((s.end for s in r.gestures()), default=start))
        self._next_waive = self.gloves.end / RATE
