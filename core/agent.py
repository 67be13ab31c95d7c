"""The multimodal agent: the paper's Figure 1 end to end, as a Gymnasium wrapper on the env.

`MultimodalAgent` is the only place that knows all four stages. Per decision period (0.2 s) it
takes what the user did during that period and returns the env's observation plus what the
system understood::

    agent = MultimodalAgent(gym.make("cye/Interactive-v0"))
    obs, info = agent.reset(seed=0)
    obs, _, _, _, info = agent.step(UserInput(audio=chunk, glove=GloveFrames(t, left, right)))
    u = info["understanding"]          # an `Understanding`
    u.symbols, u.requests, u.rejected, u.stack, u.suggestion, u.messages

One step (the order matters for causality):

1. **execution -> env**: ``env.step(executor.act())`` runs the robot for the period with what
   the user asked for *before* it; ``executor.observe`` advances the task stack (Fig. 6).
2. **feedback**: the odometry pose goes to the intention decoder (one observation per period,
   the paper's 5 Hz) and to fusion (a Waive's world direction needs the robot's heading); every
   finished program record (a programming run or an execution, `Executor.pop_records`) builds or
   updates that program's CDHMM (Eq. 2-10, Eq. 13-15) and lambda_net is rebuilt.
3. **recognition**: the period's input is turned into timed symbols: audio chunks go through
   pocketsphinx (`SphinxRecognizer.stream`; a period without audio is fed as silence so the
   audio clock stays the sim clock), glove frames through the gesture spotter
   (`GestureRecognizer.stream`), typed text through `TextRecognizer` (timed from the start of
   the period), and ready-made `Symbol`s pass straight through.
4. **intention**: the symbols are fused into `TaskRequest`s (`FusionEngine`, Table 2), which
   are submitted to the executor; they take effect at the next period's `act`.

So a command heard during period k drives the robot from period k + 1 on: the reaction latency
is at most one period plus the recognisers' own delay (measured in bench/scenarios.py).

Models and adaptation:

- program CDHMMs: a programming run (re)builds the program's model; each completed execution
  updates it with Eq. 13-15 (``decay=True``, the paper's n_old := n_new). When online
  modification changed the program's steps, the old statistics of the steps that are still
  there (matched in order) are carried over to the new model and the new execution merged into
  them; the new steps start from this execution alone. With a library file, the models are
  saved next to it (``<library>.cdhmm.npz``) and loaded again.
- recognition: `MultimodalAgent.adapt_gestures` MLLR-adapts the gesture models (and the
  pointing correction) to the current user from a few labelled gestures (supervised) or from
  the user's own recognised stream (unsupervised), as §3.1 describes. The default recogniser is
  the agent's own copy (`train_gesture_recognizer`); one passed in is adapted in place.

Bad input never raises out of `step`: fusion and the executor turn a user's mistake (an unknown
word or program, "complete" outside learning mode, a command while Stop is in force, a point
outside the room) into a message in `Understanding.messages`, marked ``!``, and nothing already
taught is lost. Programmer errors (a frame of the wrong shape, a non-increasing glove time stamp)
raise ValueError.
"""

from __future__ import annotations

import copy
import difflib
import functools
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from cye.execution import (
    ExecutionEvent,
    ExecutionRecord,
    Executor,
    ExecutorConfig,
    ProgramLibrary,
    TaskView,
    describe,
    normalize_name,
)
from cye.intention import (
    FusionConfig,
    FusionEngine,
    FusionEvent,
    IntentionDecoder,
    IntentionEstimate,
    Network,
    ProgramModel,
    Semantics,
    StateModel,
    Suggestion,
    load_network,
    load_semantics,
    save_network,
    to_primitive,
)
from cye.types import Continue, Pose, Primitive, Symbol, TaskRequest

if TYPE_CHECKING:
    from cye.recognition.gestures import GestureRecognizer, GestureStream
    from cye.recognition.glove import Recording
    from cye.recognition.speech import SpeechStream, SphinxRecognizer

__all__ = [
    "AgentConfig",
    "GloveFrames",
    "MultimodalAgent",
    "Understanding",
    "UserInput",
    "default_fusion_config",
    "train_gesture_recognizer",
    "update_program_model",
]


# ----------------------------------------------------------------------------- input / output
@dataclass(frozen=True)
class GloveFrames:
    """Both gloves' frames of one period: time stamps `t` (n,) in sim seconds and the raw
    frames (n, 28) of each hand (`cye.recognition.glove`); a hand may be None (silent)."""

    t: np.ndarray
    left: np.ndarray | None = None
    right: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        object.__setattr__(self, "t", t)
        for hand in ("left", "right"):
            x = getattr(self, hand)
            if x is None:
                continue
            x = np.asarray(x, dtype=np.float64)
            if x.ndim != 2 or x.shape[0] != t.shape[0]:
                raise ValueError(
                    f"GloveFrames.{hand} must have shape ({t.shape[0]}, 28), got {x.shape}"
                )
            object.__setattr__(self, hand, x)

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class UserInput:
    """What the user did during one period (all optional).

    `audio`: microphone samples of the period at `MultimodalAgent.sample_rate` (mono, int16 or
    float in [-1, 1]); `glove`: both gloves' frames; `text`: a typed command (timed as if spoken
    from the start of the period); `symbols`: symbols recognised elsewhere (e.g. a Point typed
    as coordinates in the interactive session), passed to fusion as they are.
    """

    audio: np.ndarray | None = None
    glove: GloveFrames | None = None
    text: str | None = None
    symbols: tuple[Symbol, ...] = ()


@dataclass(frozen=True)
class Understanding:
    """What the system heard, saw, understood and did in one period (`MultimodalAgent.step`).

    `time` is the sim time at the end of the period, `command_time` its start, when `command`
    (the primitive the executor sent to the env, Continue = keep on) took effect.
    """

    time: float
    command_time: float
    command: Primitive
    symbols: tuple[Symbol, ...] = ()
    fusion: tuple[FusionEvent, ...] = ()
    requests: tuple[TaskRequest, ...] = ()
    execution: tuple[ExecutionEvent, ...] = ()
    stack: tuple[TaskView, ...] = ()
    stack_text: str = ""
    learning: str | None = None
    stop_in_force: bool = False
    estimate: IntentionEstimate | None = None
    messages: tuple[str, ...] = ()

    @property
    def suggestion(self) -> Suggestion | None:
        """The intention decoder's suggestion (the program the robot's motion follows)."""
        return self.estimate.suggestion if self.estimate is not None else None

    @property
    def words(self) -> tuple[Symbol, ...]:
        """The word symbols recognised in this period."""
        return tuple(s for s in self.symbols if s.kind == "word")

    @property
    def gestures(self) -> tuple[Symbol, ...]:
        """The gesture symbols recognised in this period."""
        return tuple(s for s in self.symbols if s.kind == "gesture")

    @property
    def rejected(self) -> tuple[FusionEvent, ...]:
        """Fusion's rejections (input that made no task), with their reasons."""
        return tuple(e for e in self.fusion if e.kind == "rejected")

    @property
    def warnings(self) -> tuple[str, ...]:
        """The messages that report a mistake or a problem."""
        return tuple(m for m in self.messages if m.startswith("!"))


def _fmt_symbol(s: Symbol) -> str:
    if s.kind == "word":
        return s.name
    p = s.params
    where = ""
    if "x" in p and "y" in p:
        where = f" at ({p['x']:.2f}, {p['y']:.2f})"
    elif "direction" in p:
        where = f" toward {math.degrees(p['direction']):.0f} deg, {p.get('speed', 0):.2f} m/s"
    return f"{s.name} ({s.source} hand){where}"


def _fmt_request(r: TaskRequest) -> str:
    try:
        p = to_primitive(r)
    except (ValueError, TypeError, KeyError):
        p = None
    what = describe(p) if p is not None else r.task
    if "name" in r.params and p is None:
        what = f"{r.task}({r.params['name']})"
    return f"{what} [priority {r.priority}]"


def _heard_lines(symbols: Sequence[Symbol]) -> list[str]:
    """'heard "go there"' per utterance, 'saw point (right hand) at (x, y)' per gesture."""
    out: list[str] = []
    words: dict[object, list[Symbol]] = {}
    for s in symbols:
        if s.kind == "word":
            words.setdefault(s.params.get("utterance", s.source), []).append(s)
        else:
            out.append(f"saw {_fmt_symbol(s)} [{s.start:.2f}-{s.end:.2f} s]")
    for group in words.values():
        text = " ".join(w.name for w in group)
        conf = min(w.confidence for w in group)
        src = group[0].source
        out.insert(0, f'heard "{text}" ({src}, confidence {conf:.2f}) '
                      f"[{group[0].start:.2f}-{group[-1].end:.2f} s]")
    return out


# ----------------------------------------------------------------------------- configuration
def default_fusion_config() -> FusionConfig:
    """Fusion settings for live recognisers: windows close `latency` = 1.5 s late.

    pocketsphinx decodes an utterance when it has ended (plus ~0.4 s of post-roll), so its
    first word reaches fusion up to ~1.9 s after that word ended ("execute program one" at
    150 wpm); with a shorter latency fusion's pause timer closes the utterance on its first
    word before the others are pushed, and "execute" + "program one" would become a
    rejection and a "program one" (learning mode). The gesture spotter reports a Point
    0.1-0.5 s after it ends. Commands that need no partner (Stop, a Waive's Move) are not
    delayed by this; a deictic's Goto is, by ~2 s after the word."""
    return FusionConfig(latency=1.5)


@dataclass(frozen=True)
class AgentConfig:
    """Settings of `MultimodalAgent` (all optional).

    `sample_rate`: rate of the audio chunks; `speech_options`: keyword arguments of
    `SphinxRecognizer` when the agent builds it (default: 0.15 s of context round an
    utterance and pieces less than 0.25 s apart joined, instead of 0.3 s and 0.4 s: a word
    is ready ~0.1 s sooner after the speaker stops, which is what a spoken Stop waits for;
    measured on 4 espeak-ng voices x 2 rates x 8 commands at 30 dB SNR: 64/64 commands right,
    against 63/64 with the defaults, "stop" ready 0.34 s instead of 0.46 s after its
    audible end, median, in 0.2 s chunks); `fusion`, `executor`: the stages' configs;
    `semantics`: the Table 2 database (default: assets/semantics.json); `intention`: build and
    decode program CDHMMs; `suggest`: announce the decoder's suggestion when it changes;
    `library_path`: the program library file (models are saved beside it); `gesture_seed`:
    seed of the default gesture recogniser's training data.

    The Waive -> Move rows (a 2.5 s Move at 0.15 x the hand's speed, within 0.15-0.3 m/s)
    are the table's own (assets/semantics.json says why).
    """

    sample_rate: int = 16000
    speech_options: Mapping[str, Any] = field(
        default_factory=lambda: {"pad": 0.15, "merge_gap": 0.25})
    fusion: FusionConfig = field(default_factory=default_fusion_config)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    semantics: Semantics | None = None
    intention: bool = True
    suggest: bool = True
    library_path: str | os.PathLike[str] | None = None
    gesture_seed: int = 0


# ----------------------------------------------------------------------------- gesture models
@functools.lru_cache(maxsize=4)
def _trained(seed: int, n_users: int, n_gestures: int, n_iter: int) -> GestureRecognizer:
    from cye.recognition.gestures import GestureRecognizer
    from cye.recognition.glove import generate_recording, sample_user
    from cye.recognition.hmm.runtime import num_threads

    rng = np.random.default_rng(seed)
    users = [sample_user(rng, i) for i in range(n_users)]
    recordings = [generate_recording(u, n_gestures, rng) for u in users]
    with num_threads(1):
        return GestureRecognizer(n_iter=n_iter).fit(recordings)


def train_gesture_recognizer(
    seed: int = 0, *, n_users: int = 5, n_gestures: int = 21, n_iter: int = 5
) -> GestureRecognizer:
    """A gesture recogniser trained on simulated gloves of `n_users` users (`n_gestures`
    gestures each, seeded): a fresh copy of a per-process cached model (~6 s to train once)."""
    return copy.deepcopy(_trained(int(seed), int(n_users), int(n_gestures), int(n_iter)))


# ----------------------------------------------------------------------------- CDHMM update
def update_program_model(old: ProgramModel | None, record: ExecutionRecord) -> ProgramModel:
    """The program's CDHMM after `record` (§3.2.1, §3.2.3).

    A programming run, or no old model: built from this record (Eq. 2-10). An execution of the
    same steps: ``old.update`` (Eq. 13-15, n_old := n_new). An execution whose steps changed
    (online modification inserted some): the old states of the steps still there, matched in
    order, are carried into the new chain and the execution is merged into them; inserted steps
    start from this execution alone. Raises ValueError if the record has no usable frames.
    """
    segs = record.segments()
    name = record.program
    if old is None or record.mode == "programming":
        return ProgramModel.from_executions(record.primitives, [segs], name=name)
    if tuple(old.primitives) == tuple(record.primitives):
        return old.update(segs)
    fresh = ProgramModel.from_executions(record.primitives, [segs], name=name)
    match = difflib.SequenceMatcher(
        a=[repr(p) for p in old.primitives], b=[repr(p) for p in record.primitives],
        autojunk=False,
    )
    mapping: dict[int, int] = {}
    for block in match.get_matching_blocks():
        for k in range(block.size):
            mapping[block.a + k] = block.b + k
    parts = list(fresh.parts)
    for a, b in mapping.items():
        parts[b] = old.parts[a]
    states = [StateModel(mapping[s.action], s.phase, s.stats, s.part)
              for s in old.states if s.action in mapping]
    if not states:
        return fresh
    states.sort(key=lambda s: s.key)
    carried = ProgramModel(
        record.primitives, states, name=name, pos_floor=old.pos_floor,
        sigma_theta_floor=old.sigma_theta_floor, a_min=old.a_min, parts=parts,
    )
    return carried.update(segs)


# ----------------------------------------------------------------------------- the agent
def _as_input(action: UserInput | str | Symbol | Sequence[Symbol] | None) -> UserInput:
    if action is None:
        return UserInput()
    if isinstance(action, UserInput):
        return action
    if isinstance(action, str):
        return UserInput(text=action)
    if isinstance(action, Symbol):
        return UserInput(symbols=(action,))
    if isinstance(action, Sequence) and all(isinstance(s, Symbol) for s in action):
        return UserInput(symbols=tuple(action))
    raise TypeError(
        f"step() takes a UserInput, a text command, Symbols or None, got {type(action).__name__}"
    )


class MultimodalAgent(gym.Wrapper):
    """Speech + two gloves -> the Cye, through recognition, intention and execution (module doc).

    Args:
        env: a cye env (e.g. ``gym.make("cye/Interactive-v0")``).
        config: `AgentConfig`.
        library: the program library (default: `AgentConfig.library_path` opened, else an
            in-memory one). A corrupt library file raises `CorruptLibraryError`.
        speech: a `SphinxRecognizer` (default: built on the first audio chunk).
        gestures: a fitted `GestureRecognizer`, used (and adapted by `adapt_gestures`) in
            place (default: the agent's own copy of `train_gesture_recognizer`, made on the
            first glove frames).

    ``step(action)`` takes a `UserInput` (or a text command, or Symbols, or None) and returns
    ``(obs, 0.0, terminated, truncated, info)`` with ``info["understanding"]`` an
    `Understanding`; `entries` accumulates (time, message) pairs of the readable `log`.
    """

    def __init__(
        self,
        env: gym.Env,
        config: AgentConfig | None = None,
        *,
        library: ProgramLibrary | None = None,
        speech: SphinxRecognizer | None = None,
        gestures: GestureRecognizer | None = None,
    ) -> None:
        super().__init__(env)
        self.config = config if config is not None else AgentConfig()
        cfg = self.config
        self.semantics = cfg.semantics if cfg.semantics is not None else load_semantics()
        if library is None:
            library = (ProgramLibrary.open(cfg.library_path) if cfg.library_path is not None
                       else ProgramLibrary())
        base = env.unwrapped
        self.executor = Executor(library, config=cfg.executor, validate=base.bounds.check)
        self.sample_rate = int(cfg.sample_rate)
        self.speech = speech
        self.gesture_recognizer = gestures
        self.models: dict[str, ProgramModel] = {}
        self.network: Network | None = None
        self.decoder: IntentionDecoder | None = None
        self.entries: list[tuple[float, str]] = []
        self._text = None
        self._speech_stream: SpeechStream | None = None
        self._gesture_stream: GestureStream | None = None
        self._fusion = FusionEngine(self.semantics, cfg.fusion)
        self._estimate: IntentionEstimate | None = None
        self._suggested: str | None = None
        self._candidate: str | None = None
        self._candidate_frames = 0
        self._last: Understanding | None = None
        self._load_models()

    # ------------------------------------------------------------------ properties
    @property
    def library(self) -> ProgramLibrary:
        """The program library (shared with the executor)."""
        return self.executor.library

    @property
    def fusion(self) -> FusionEngine:
        """The fusion engine of the current episode."""
        return self._fusion

    @property
    def now(self) -> float:
        """Sim time (s) of the env."""
        return float(getattr(self.env.unwrapped, "time", 0.0))

    @property
    def period(self) -> float:
        """Seconds of sim time per step."""
        return float(self.env.unwrapped.decision_period)

    @property
    def log(self) -> list[str]:
        """The readable log so far: ``t=  12.40s  message`` lines (`entries` as text)."""
        return [f"t={t:7.2f}s  {m}" for t, m in self.entries]

    @property
    def last(self) -> Understanding | None:
        """The `Understanding` of the latest step (or reset)."""
        return self._last

    @property
    def models_path(self) -> Path | None:
        """Where the program CDHMMs are saved (beside the library file), or None."""
        p = self.library.path
        return None if p is None else Path(p).with_suffix(".cdhmm.npz")

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Reset the env and every stage's state of the episode (streams, fusion, task stack,
        decoder tokens); the program library, the program models and any recognition
        adaptation are kept."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.executor.reset(now=self.now)
        self._fusion = FusionEngine(self.semantics, self.config.fusion)
        self._fusion.update_pose(self._pose(obs))
        self._speech_stream = None
        self._gesture_stream = None
        if self.decoder is not None:
            self.decoder.reset()
        self._estimate = None
        self._suggested = self._candidate = None
        self._candidate_frames = 0
        u = Understanding(time=self.now, command_time=self.now, command=Continue(),
                          stack_text=self.executor.describe_stack(),
                          learning=self.executor.learning)
        self._last = u
        info = dict(info)
        info["understanding"] = u
        return obs, info

    def step(
        self, action: UserInput | str | Symbol | Sequence[Symbol] | None = None
    ) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """One period: execute, feed back, recognise the user's input, fuse, submit (module
        doc). Returns the env's obs, reward 0, its terminated/truncated and info with
        ``info["understanding"]``."""
        inp = _as_input(action)
        ex = self.executor
        t_start = self.now
        command = ex.act()
        obs, _, terminated, truncated, info = self.env.step(command)
        exec_events = list(ex.observe(obs, info))
        now = self.now
        messages: list[str] = []

        # feedback: poses to intention and fusion, records to the CDHMMs
        pose = self._pose(obs)
        self._fusion.update_pose(pose)
        for record in ex.pop_records():
            messages += self._learn(record)
        if self.decoder is not None:
            self._estimate = self.decoder.update(pose)
            messages += self._suggest(self._estimate)

        # recognition
        symbols = self._recognise(inp, t_start, now)

        # intention: fusion -> requests -> executor
        fusion_events: list[FusionEvent] = []
        for s in sorted(symbols, key=lambda s: (s.start, s.end)):
            fusion_events += self._fusion.push(s)
        fusion_events += self._fusion.advance(now)
        requests: list[TaskRequest] = []
        for e in fusion_events:
            if e.kind == "task" and e.request is not None:
                requests.append(e.request)
                exec_events += ex.submit(e.request)

        lines = _heard_lines(symbols)
        for e in fusion_events:
            if e.kind == "task" and e.request is not None:
                lines.append(f"understood {_fmt_request(e.request)} from "
                             + " + ".join(_fmt_symbol(s) for s in e.request.sources))
            elif e.kind == "rejected":
                lines.append(f"! not understood: {e.reason}")
            elif e.kind == "merged":
                lines.append(f"merged: {e.reason}")
        for ev in exec_events:
            lines.append(("! " if ev.level == "warning" else "robot: ") + ev.message)
        lines += messages
        u = Understanding(
            time=now,
            command_time=t_start,
            command=command,
            symbols=tuple(sorted(symbols, key=lambda s: (s.start, s.end))),
            fusion=tuple(fusion_events),
            requests=tuple(requests),
            execution=tuple(exec_events),
            stack=ex.stack,
            stack_text=ex.describe_stack(),
            learning=ex.learning,
            stop_in_force=ex.stop_in_force,
            estimate=self._estimate,
            messages=tuple(lines),
        )
        self.entries += [(now, m) for m in lines]
        self._last = u
        info = dict(info)
        info["understanding"] = u
        return obs, 0.0, terminated, truncated, info

    # ------------------------------------------------------------------ recognition
    def _recognise(self, inp: UserInput, t_start: float, now: float) -> list[Symbol]:
        out: list[Symbol] = list(inp.symbols)
        if inp.text is not None and inp.text.strip():
            if self._text is None:
                from cye.recognition.speech import TextRecognizer

                self._text = TextRecognizer(self.semantics.vocabulary)
            out += self._text.recognize(inp.text, t0=t_start)
        if inp.audio is not None or self._speech_stream is not None:
            out += self._hear(inp.audio, t_start, now)
        if inp.glove is not None and len(inp.glove):
            out += self._see(inp.glove)
        if self._gesture_stream is not None:
            out += self._gesture_stream.tick(now)
        return out

    def _hear(self, audio: np.ndarray | None, t_start: float, now: float) -> list[Symbol]:
        if self._speech_stream is None:
            if self.speech is None:
                from cye.recognition.speech import SphinxRecognizer

                self.speech = SphinxRecognizer(
                    **{"early_words": self._stop_words(), **self.config.speech_options})
            self._speech_stream = self.speech.stream(self.sample_rate, t_start)
        if audio is None:
            audio = np.zeros(int(round((now - t_start) * self.sample_rate)), dtype=np.int16)
        return list(self._speech_stream.feed(np.asarray(audio)))

    def _stop_words(self) -> tuple[str, ...]:
        """Words that alone say Stop in the semantics table: the speech stream reports them
        as soon as they are heard (`SphinxRecognizer` early words), not after the post-roll."""
        return tuple(sorted({
            e.words[0].word for e in self.semantics.entries
            if e.task == "stop" and len(e.words) == 1 and e.words[0].word and not e.gestures
        }))

    def _see(self, glove: GloveFrames) -> list[Symbol]:
        if self._gesture_stream is None:
            self._gesture_stream = self.gestures.stream()
        out: list[Symbol] = []
        stream = self._gesture_stream
        for i, t in enumerate(glove.t):
            left = glove.left[i] if glove.left is not None else None
            right = glove.right[i] if glove.right is not None else None
            out += stream.push(float(t), left, right)
        return out

    @property
    def gestures(self) -> GestureRecognizer:
        """The agent's gesture recogniser (trained on first use if none was given)."""
        if self.gesture_recognizer is None:
            self.gesture_recognizer = train_gesture_recognizer(self.config.gesture_seed)
        return self.gesture_recognizer

    def adapt_gestures(
        self, recordings: Sequence[Recording], *, supervised: bool = True
    ) -> str:
        """Adapt the gesture models to the current user (MLLR, §3.1) from their recordings:
        labelled (supervised: an enrolment with a known transcript, points at known targets
        also fit the pointing correction) or not (unsupervised). The streams of the episode
        restart on the adapted models. Returns a message for the log."""
        from cye.recognition.hmm.runtime import num_threads

        with num_threads(1):
            self.gestures.adapt(list(recordings), supervised=supervised)
        if self._gesture_stream is not None:
            self._gesture_stream.flush()
            self._gesture_stream = None
        n = sum(len(r.gestures()) for r in recordings)
        corr = ", ".join(
            f"{h} pitch {math.degrees(c.pitch):+.1f} deg yaw {math.degrees(c.yaw):+.1f} deg"
            for h, c in sorted(self.gestures.pointing_.items())
        )
        refused = "".join(
            f"; {h} hand's pointing correction not applied: {f.reason}"
            for h, f in sorted(self.gestures.pointing_fit_.items())
            if not f.applied
        )
        msg = (f"recognition: gesture models adapted to this user from {n} gesture(s) "
               f"({'supervised' if supervised else 'unsupervised'} MLLR)"
               + (f"; pointing correction {corr}" if corr else "") + refused)
        self.entries.append((self.now, msg))
        return msg

    # ------------------------------------------------------------------ intention models
    @staticmethod
    def _pose(obs: Mapping[str, Any]) -> Pose:
        x, y, th = (float(v) for v in obs["pose"][:3])
        return Pose(x, y, th)

    def _rebuild(self) -> None:
        if not self.models or not self.config.intention:
            self.network = self.decoder = None
            return
        names = sorted(self.models)
        self.network = Network([self.models[n] for n in names])
        self.decoder = IntentionDecoder(self.network)
        self._suggested = None

    def _learn(self, record: ExecutionRecord) -> list[str]:
        """Feedback: a finished pose record builds or updates its program's CDHMM."""
        if not self.config.intention:
            return []
        key = normalize_name(record.program)
        old = self.models.get(key)
        try:
            model = update_program_model(old, record)
        except ValueError as err:
            return [f"! intention: no model for {record.program!r} from this run ({err})"]
        self.models[key] = model
        self._rebuild()
        how = ("built from the programming run" if old is None or record.mode == "programming"
               else "updated from its execution (Eq. 13-15)")
        msg = (f"intention: CDHMM of program {record.program!r} {how}: "
               f"{model.n_actions} action(s), {model.n_states} state(s), {len(record)} frames")
        self._save_models()
        return [msg]

    def _suggest(self, est: IntentionEstimate) -> list[str]:
        """Announce the decoder's suggestion (§3.2: auto-completion) when a program has been
        the best explanation of the robot's motion for 3 frames in a row, unless the robot is
        executing that very program."""
        if not self.config.suggest:
            return []
        s = est.suggestion
        name = s.name if s is not None and s.remaining else None
        if name != self._candidate:
            self._candidate, self._candidate_frames = name, 0
        self._candidate_frames += 1
        if name is None:
            self._suggested = None
            return []
        if name == self._suggested or self._candidate_frames < 3:
            return []
        running = {normalize_name(v.label[9:-1]) for v in self.executor.stack
                   if v.label.startswith("program ") and v.state in ("running", "preempted")}
        self._suggested = name
        if normalize_name(name) in running:
            return []
        assert s is not None
        nxt = describe(s.remaining[0])
        return [f"intention: the robot's motion looks like program {s.name!r} "
                f"(next step: {nxt}; score {s.score:.2f})"]

    def _save_models(self) -> None:
        path = self.models_path
        if path is None or self.network is None:
            return
        try:
            tmp = path.with_name(f".{path.name}.tmp.npz")
            save_network(tmp, self.network)
            os.replace(tmp, path)
        except OSError as err:
            self.entries.append((self.now, f"! intention: models not saved ({err})"))

    def _load_models(self) -> None:
        path = self.models_path
        if path is None or not path.is_file() or not self.config.intention:
            return
        try:
            net = load_network(path)
        except ValueError as err:
            self.entries.append((self.now, f"! intention: {path} not loaded ({err})"))
            return
        for m in net.models:
            stored = self.library.get(m.name)
            if stored is not None and tuple(stored.steps) == tuple(m.primitives):
                self.models[normalize_name(m.name)] = m
        self._rebuild()

    # ------------------------------------------------------------------ helpers
    def run_until(
        self,
        done: Callable[[Understanding], bool],
        *,
        max_time: float = 120.0,
        inputs: Iterable[UserInput | str | None] | None = None,
    ) -> list[Understanding]:
        """Step (with `inputs` first, then no input) until `done(understanding)` or
        `max_time` sim seconds have passed; return the understandings."""
        out: list[Understanding] = []
        t_end = self.now + max_time
        it = iter(inputs or ())
        while self.now < t_end - 1e-9:
            _, _, _, _, info = self.step(next(it, None))
            u = info["understanding"]
            out.append(u)
            if done(u):
                break
        return out

