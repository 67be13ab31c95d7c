"""Multimodal fusion: timed word and gesture symbols of both hands -> prioritised task requests
(§3.2, Table 2; scenarios of §4.1). The patterns, tasks, priorities and parameter bindings come
from the semantics database (`cye.intention.semantics`); this module only does the timing.

Rules (all windows are `FusionConfig` settings):

- **Utterances.** Words are grouped into utterances: by ``params["utterance"]`` when the speech
  backend gives it (its last word carries ``params["final"]``), else by pauses longer than
  ``utterance_gap``. An utterance is parsed left to right into commands (longest pattern first,
  ties by file order); addressing ("Yellow Robot", "Cye") may open each command and fillers
  ("to", "the", "please") are skipped. An utterance closes early when its last command can't be
  extended ("stop"), so Stop is never delayed.
- **Deictics.** "this/that/there/here" bind to the Point nearest in time inside the deictic
  window, ``before`` = 1.0 s before the word to ``after`` = 0.5 s after it; if there is none, to
  the latest Point that led the word by up to ``lead`` = 4.0 s (users who point first, then
  speak). "Cover Area" takes the two nearest Points of the ``pair`` window (0.5 s -> 2.0 s
  after, for Points made in sequence), P0 being the earlier (ties: left hand first).
- **Gestures alone.** A Waive is a Move at once (Table 2, no waiting: user assistance must be
  quick); "Go" + Waive then merges into that Move (event ``merged``). Two Grasps (one per hand,
  at most ``together`` = 0.5 s apart) are a Stop.
- **Incomplete commands** wait for their partner until the window closes (plus ``latency`` for
  late symbols), then are dropped with a ``rejected`` event whose reason says what was missing:
  a deictic without a Point, a Point or a single fist that no command used, a bare "Go".
  A gesture symbol arrives only once the gesture has ended and its recogniser has decided, so
  a Point that *began* inside a deictic's window can reach fusion well after the window closed
  (a two-second Point held while saying "go there" comes ~0.5 s after it ends). A command whose
  gesture is still missing when its window closes therefore waits up to ``gesture_latency``
  after the window's end (counted like ``latency``, whichever is longer) before it is rejected;
  a command whose gestures are there is resolved when its window closes, as before.
- **Bounded state.** The engine's memory is bounded for a stream of any length: an utterance is
  closed at ``max_utterance_words`` words (a run of fillers never ends one otherwise), at most
  ``max_open`` utterances are open (the oldest is closed), at most ``max_pending`` commands
  wait for gestures (the one whose window closes first is resolved at once), and at most
  ``max_gestures`` gestures are kept (the oldest are dropped: a free one with a ``rejected``
  event). Used gestures are forgotten once out of every window.
- **Conflicts.** (1) Stop dominates: when a Stop is issued, every command still waiting for a
  gesture is cancelled, and for ``stop_hold`` = 1.0 s after it no other request is issued (their
  inputs are rejected as "suppressed by Stop"). (2) Each gesture serves at most one request;
  commands are resolved in the order their windows close, each taking the nearest free gesture.
  (3) Low-confidence words, unknown words, an unparsable utterance or one addressed to another
  robot ("Green Robot") reject the whole utterance, except that a Stop found in it is still
  obeyed. A word below ``min_word_confidence`` but at least ``min_supported_confidence`` in a
  command that needs ``min_confirming_gestures`` gestures or more ("cover area": a Point of
  each hand) is confirmed by them instead: the command is issued if its gestures come in their
  windows, else rejected as usual (mutual disambiguation, Oviatt 1999: two hands pointing at
  once are made for "cover area" alone, while people point at things as they talk of anything,
  so one Point confirms no word).
  (4) Requests of equal priority are left to the execution module (first come, first
  served, §3.3).
- **Waive direction.** A Waive gives a direction in the world frame (rad) and a speed (m/s);
  Move wants the robot frame. With the robot's pose (``pose=`` on `FusionEngine.push`, or
  `FusionEngine.update_pose`), direction = wrap(waive - theta); a Waive behind the robot
  (|direction| > pi/2) makes it back up along that line instead of turning round
  (v < 0, direction - pi), unless ``reverse_behind`` is False. No pose: the Waive is rejected.
  Speeds, rates and durations are clipped to the primitive bounds of the table's ``limits``.

Use `fuse` on a finished list of symbols, or a `FusionEngine` on a live stream: `push` each
symbol as it arrives and call `advance` with the current time so windows can close.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from cye.types import Pose, Symbol, TaskRequest, wrap_angle

from .semantics import Entry, GestureSlot, Semantics, load_semantics, to_primitive

__all__ = [
    "EventKind",
    "FusionConfig",
    "FusionEngine",
    "FusionEvent",
    "Window",
    "fuse",
    "requests",
]

EventKind = Literal["task", "rejected", "merged", "ignored"]
_HAND_ORDER = {"left": 0, "right": 1, "both": 2, "unknown": 3}


@dataclass(frozen=True, slots=True)
class Window:
    """A binding window around a word: gestures from `before` s before its start to `after` s
    after its end, else leading by up to `lead` s (§3.1's 'Go There' + 'Point')."""

    before: float = 1.0
    after: float = 0.5
    lead: float = 4.0

    def __post_init__(self) -> None:
        for name in ("before", "after", "lead"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"Window.{name} must be a finite number >= 0, got {v!r}")
        if self.lead < self.before:
            raise ValueError(f"Window.lead ({self.lead}) must be >= Window.before ({self.before})")


@dataclass(frozen=True, slots=True)
class FusionConfig:
    """Timing, acceptance and memory settings of the fusion engine (module doc; times in s).

    `latency`: how late a symbol may reach fusion after it ended (words from a speech backend
    that decodes an utterance once it is over); `gesture_latency`: how long after a command's
    window closes a gesture that began inside it may still arrive (the rest of the gesture plus
    the gesture recogniser's delay after it ends: the default covers a 2 s Point reported
    0.5 s after it ends); the ``max_*`` caps bound the engine's memory."""

    deictic: Window = field(default_factory=Window)
    pair: Window = field(default_factory=lambda: Window(before=1.0, after=2.0, lead=4.0))
    together: float = 0.5
    utterance_gap: float = 0.6
    latency: float = 0.0
    gesture_latency: float = 2.5
    stop_hold: float = 1.0
    min_word_confidence: float = 0.5
    min_supported_confidence: float = 0.3
    min_confirming_gestures: int = 2
    min_gesture_confidence: float = 0.0
    reverse_behind: bool = True
    max_utterance_words: int = 32
    max_open: int = 8
    max_pending: int = 32
    max_gestures: int = 64

    def __post_init__(self) -> None:
        for name in ("together", "utterance_gap", "latency", "gesture_latency", "stop_hold"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"FusionConfig.{name} must be a finite number >= 0, got {v!r}")
        for name in ("max_utterance_words", "max_open", "max_pending", "max_gestures",
                     "min_confirming_gestures"):  # fmt: skip
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"FusionConfig.{name} must be an int >= 1, got {v!r}")
        v = self.min_supported_confidence
        if not (isinstance(v, int | float) and 0.0 <= v <= 1.0):
            raise ValueError(f"FusionConfig.min_supported_confidence must be in [0, 1], got {v!r}")

    def window(self, kind: str) -> Window:
        """The window of an entry's ``window`` kind."""
        if kind == "pair":
            return self.pair
        if kind == "together":
            return Window(before=self.together, after=self.together, lead=self.together)
        return self.deictic


@dataclass(frozen=True, slots=True)
class FusionEvent:
    """What fusion decided: a ``task`` (with its `request`), a ``rejected`` input with the
    reason the user can see, an input ``merged`` into an earlier request, or an ``ignored``
    symbol that no entry of Table 2 uses."""

    kind: EventKind
    time: float
    reason: str = ""
    request: TaskRequest | None = None
    symbols: tuple[Symbol, ...] = ()
    entry: str = ""


def requests(events: Iterable[FusionEvent]) -> list[TaskRequest]:
    """The task requests among `events`, in order."""
    return [e.request for e in events if e.kind == "task" and e.request is not None]


# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class _Gesture:
    symbol: Symbol
    name: str
    hand: str
    params: dict[str, float]
    state: str = "free"  # free | used | done
    used_task: str = ""
    used_request: TaskRequest | None = None
    solo: bool = False  # used by a gesture-only entry (a Waive's Move): words may merge into it


@dataclass(eq=False)
class _Command:
    entry: Entry
    words: tuple[Symbol, ...]
    slots: dict[str, Mapping[str, Any]]
    token_words: dict[int, Symbol]
    close: float
    deadline: float = math.inf
    doubt: str = ""  # low-confidence words its gestures are to confirm (mutual disambiguation)

    @property
    def start(self) -> float:
        return min(w.start for w in self.words)

    def anchor(self, slot: GestureSlot) -> tuple[float, float]:
        """The time span a gesture slot is timed against: its `near` word, else the command's
        own words (without the addressing)."""
        if slot.near is not None and slot.near in self.token_words:
            w = self.token_words[slot.near]
            return w.start, w.end
        core = self.token_words.values()
        return min(w.start for w in core), max(w.end for w in core)


def _gap(a0: float, a1: float, b0: float, b1: float) -> float:
    """Distance in time between intervals [a0, a1] and [b0, b1] (0 if they overlap)."""
    return max(0.0, b0 - a1, a0 - b1)


def _t(x: float) -> str:
    return f"{x:.2f} s"


class FusionEngine:
    """Fuses timed words and gestures into `TaskRequest`s with the semantics of Table 2.

    `push` a symbol as it arrives (words and gestures in any order, their times in seconds on
    one clock), `advance` the clock so windows can close, `flush` at the end of the stream.
    Each returns the `FusionEvent`s decided. Bad symbols never raise: they are rejected.
    """

    def __init__(
        self,
        semantics: Semantics | None = None,
        config: FusionConfig | None = None,
        pose: Pose | None = None,
    ) -> None:
        self.semantics = semantics if semantics is not None else load_semantics()
        self.config = config if config is not None else FusionConfig()
        self.pose = pose
        self.now = -math.inf
        self._open: dict[object, list[Symbol]] = {}  # open utterances by utterance id
        self._gestures: list[_Gesture] = []
        self._pending: list[_Command] = []
        self._stop_until = -math.inf
        self._latest = -math.inf  # latest symbol end seen (the clock after a flush)
        sem = self.semantics
        self._speech_entries = [e for e in sem.entries if e.speech]
        self._gesture_entries = sorted(
            (e for e in sem.entries if not e.speech), key=lambda e: -len(e.gestures)
        )
        self._used_gestures = {g.name for e in sem.entries for g in e.gestures}
        self._solo = {g.name for e in self._gesture_entries for g in e.gestures}
        self._vocab = sem.vocabulary
        self._max_lead = max(
            [self.config.deictic.lead, self.config.pair.lead, self.config.together]
        )

    # ---------------------------------------------------------------- public API

    @property
    def memory(self) -> dict[str, int]:
        """What the engine holds now (bounded by the config's ``max_*``, module doc): words in
        open utterances, open utterances, commands waiting for gestures, gestures kept."""
        return {"words": sum(len(g) for g in self._open.values()), "utterances": len(self._open),
                "pending": len(self._pending), "gestures": len(self._gestures)}

    def update_pose(self, pose: Pose) -> None:
        """Set the robot's latest pose (used to turn a Waive's world direction into Move's)."""
        self.pose = pose

    def push(self, symbol: Symbol, pose: Pose | None = None) -> list[FusionEvent]:
        """Take one word or gesture symbol; return the events it (and the clock) decides."""
        if pose is not None:
            self.pose = pose
        out: list[FusionEvent] = []
        if not isinstance(symbol, Symbol):
            return [FusionEvent("rejected", self._clock(), f"not a Symbol: {symbol!r}")]
        self._latest = max(self._latest, symbol.end)
        if symbol.kind == "word":
            out += self._push_word(symbol)
        else:
            out += self._push_gesture(symbol)
        out += self._tick()
        return out

    def advance(self, now: float) -> list[FusionEvent]:
        """Move the clock to `now` (s); close the windows that ended. Never goes back."""
        if isinstance(now, int | float) and not math.isnan(now) and now > self.now:
            self.now = float(now)
        return self._tick()

    def flush(self) -> list[FusionEvent]:
        """End of stream: close every utterance and window, reject what is left incomplete.
        The engine can go on afterwards, its clock at the latest symbol seen."""
        out: list[FusionEvent] = []
        for key in sorted(self._open, key=lambda k: self._open[k][0].start):
            out += self._close_utterance(key)
        before = self.now
        self.now = math.inf
        out += self._tick()
        self.now = max(before, self._latest)
        return out

    def process(self, symbols: Iterable[Symbol], pose: Pose | None = None) -> list[FusionEvent]:
        """Push `symbols` in order of start time, advancing the clock to each, then flush."""
        if pose is not None:
            self.pose = pose
        out: list[FusionEvent] = []
        items = [s for s in symbols]
        good = sorted(
            (s for s in items if isinstance(s, Symbol)), key=lambda s: (s.start, s.end)
        )
        for s in items:
            if not isinstance(s, Symbol):
                out.append(FusionEvent("rejected", self._clock(), f"not a Symbol: {s!r}"))
        for s in good:
            out += self.advance(s.start)
            out += self.push(s)
        out += self.flush()
        return out

    # ---------------------------------------------------------------- words

    def _clock(self) -> float:
        return self.now if math.isfinite(self.now) else 0.0

    def _push_word(self, w: Symbol) -> list[FusionEvent]:
        """Add a word to its utterance (by ``params["utterance"]``, so overlapping utterances
        from two backends stay apart); close it when final, after a pause, or when complete."""
        out: list[FusionEvent] = []
        key = w.params.get("utterance")
        try:
            hash(key)
        except TypeError:
            key = repr(key)
        group = self._open.get(key)
        if group and w.start - max(x.end for x in group) > self.config.utterance_gap:
            out += self._close_utterance(key)
        if key not in self._open and len(self._open) >= self.config.max_open:
            oldest = min(self._open, key=lambda k: self._open[k][0].start)
            out += self._close_utterance(oldest)  # bounded: close the oldest open utterance
        group = self._open.setdefault(key, [])
        group.append(w)
        group.sort(key=lambda s: (s.start, s.end))
        if (w.params.get("final") is True or len(group) >= self.config.max_utterance_words
                or not self._could_continue(group)):
            out += self._close_utterance(key)
        return out

    def _norm(self, w: Symbol) -> str:
        return w.name.strip().lower()

    def _could_continue(self, words: Sequence[Symbol]) -> bool:
        """True if more words could still complete or extend the utterance's last command."""
        names = [self._norm(w) for w in words if self._norm(w) not in self.semantics.fillers]
        if not names:
            return True
        if any(n not in self._vocab for n in names):
            return False
        cmds, rest = self._parse(names)
        if rest:  # a partial command (or a partial address) at the end
            tail = names[rest[0] :]
            return any(self._prefix(tail, e) for e in self._speech_entries) or (
                self._partial_address(tail)
            )
        if not cmds:
            return True
        _, i, n, _, _ = cmds[-1]
        return any(self._prefix(names[i : i + n], x) for x in self._speech_entries)

    def _partial_address(self, names: Sequence[str]) -> bool:
        sem = self.semantics
        return any(
            len(p) > len(names) and tuple(names) == p[: len(names)]
            for p in sem.address_self + sem.address_others
        )

    def _match(self, names: Sequence[str], i: int, entry: Entry) -> tuple[int, dict[int, int]]:
        """Length of `entry`'s pattern matched at names[i:] (0 if none) and token -> word index."""
        j = i
        where: dict[int, int] = {}
        for k, tok in enumerate(entry.words):
            if j < len(names):
                ok = names[j] == tok.word if tok.word is not None else (
                    names[j] in self.semantics.classes[tok.cls or ""]
                )
            else:
                ok = False
            if ok:
                where[k] = j
                j += 1
            elif not tok.optional:
                return 0, {}
        return j - i, where

    def _prefix(self, names: Sequence[str], entry: Entry) -> bool:
        """True if `names` is matched by the start of `entry`'s pattern with tokens left over,
        i.e. more words could still come ("go" -> "go home", "complete" -> "complete one")."""
        j = 0
        for tok in entry.words:
            if j == len(names):
                return True
            ok = names[j] == tok.word if tok.word is not None else (
                names[j] in self.semantics.classes[tok.cls or ""]
            )
            if ok:
                j += 1
            elif not tok.optional:
                return False
        return False

    def _strip_address(self, names: Sequence[str], i: int) -> tuple[int, str | None]:
        """Skip an addressing phrase at names[i:]; return the new index and 'self'/'other'."""
        sem = self.semantics
        best, who = 0, None
        for kind, phrases in (("self", sem.address_self), ("other", sem.address_others)):
            for p in phrases:
                if len(p) > best and tuple(names[i : i + len(p)]) == p:
                    best, who = len(p), kind
        return i + best, who

    def _parse(
        self, names: Sequence[str]
    ) -> tuple[list[tuple[Entry, int, int, str, int]], list[int]]:
        """Split names into (entry, start, length, addressee, address start) commands, longest
        pattern first (ties: file order); also return the index where parsing failed ([] if
        it did not). An addressing phrase may open each command; it holds until the next."""
        cmds: list[tuple[Entry, int, int, str, int]] = []
        who = "self"
        i = 0
        while i < len(names):
            a = i
            i, addressee = self._strip_address(names, i)
            if addressee:
                who = addressee
            if i >= len(names):
                break
            best: tuple[int, Entry | None] = (0, None)
            for e in self._speech_entries:
                n, _ = self._match(names, i, e)
                if n > best[0]:
                    best = (n, e)
            if best[1] is None:
                return cmds, [i]
            cmds.append((best[1], i, best[0], who, a))
            i += best[0]
        return cmds, []

    def _close_utterance(self, key: object) -> list[FusionEvent]:
        words = self._open.pop(key, [])
        if not words:
            return []
        sem = self.semantics
        kept = [w for w in words if self._norm(w) not in sem.fillers]
        names = [self._norm(w) for w in kept]
        text = " ".join(self._norm(w) for w in words)
        t = max(w.end for w in words)
        problems: list[str] = []
        unknown = sorted({n for n in names if n not in self._vocab})
        if unknown:
            problems.append(f"unknown word(s) {', '.join(repr(u) for u in unknown)}")
        low = [w for w in kept if not (w.confidence >= self.config.min_word_confidence)]
        cmds, fail = self._parse([n if n in self._vocab else "" for n in names])
        doubts = self._supported_doubts(cmds, kept, low) if not unknown and not fail else None
        if low and doubts is None:
            problems.append(
                "low confidence "
                + ", ".join(f"{self._norm(w)!r} {w.confidence:.2f}" for w in low)
                + f" < {self.config.min_word_confidence:.2f}"
            )
        if fail and not unknown:
            rest = " ".join(names[fail[0] :])
            problems.append(f"no command of Table 2 matches {rest!r}")
        if not cmds and not fail:
            problems.append("addressing only, no command")
        ours = [c for c in cmds if c[3] == "self"]
        if len(ours) < len(cmds):
            problems.append("addressed to another robot")
        out: list[FusionEvent] = []
        if problems:
            # a Stop meant for us is still obeyed in a rejected utterance (safety first)
            for e, i, n, _, a in ours:
                if e.task == "stop":
                    out += self._start_command(e, kept[a : i + n], names[a : i + n], i - a)
            out.append(FusionEvent("rejected", t, f"{text!r}: " + "; ".join(problems),
                                   symbols=tuple(words)))  # fmt: skip
            return out
        # fillers ride along with the command they stand in (or next to), and so does an
        # address that ends the utterance
        pos = [k for k, w in enumerate(words) if self._norm(w) not in sem.fillers]
        for c, (e, i, n, _, a) in enumerate(cmds):
            lo = pos[a] if c > 0 else 0
            hi = pos[i + n - 1] + 1 if c < len(cmds) - 1 else len(words)
            fill = [w for w in words[lo:hi] if self._norm(w) in sem.fillers]
            if c == len(cmds) - 1:  # an address after the last command ("yes, Cye") too
                fill += kept[i + n :]
            out += self._start_command(e, kept[a : i + n], names[a : i + n], i - a, fill,
                                       doubt=(doubts or {}).get(c, ""))  # fmt: skip
        return out

    def _supported_doubts(
        self,
        cmds: Sequence[tuple[Entry, int, int, str, int]],
        kept: Sequence[Symbol],
        low: Sequence[Symbol],
    ) -> dict[int, str] | None:
        """Mutual disambiguation (Oviatt 1999): the low-confidence words of `low` are let
        through where each is at least ``min_supported_confidence`` and lies in a command that
        needs ``min_confirming_gestures`` gestures or more, which then confirm it: such a
        command is issued only if they come.
        {command index: what was doubtful} ({} if nothing is low), or None if some low word
        has no such support (the utterance is rejected)."""
        cfg = self.config
        if not low:
            return {}
        if not cmds or any(c[3] != "self" for c in cmds):
            return None
        doubts: dict[int, list[str]] = {}
        for w in low:
            k = next((c for c, (_, i, n, _, a) in enumerate(cmds)
                      if any(x is w for x in kept[a : i + n])), None)  # fmt: skip
            floor = cfg.min_supported_confidence
            if k is None or not (
                len(cmds[k][0].gestures) >= cfg.min_confirming_gestures and w.confidence >= floor
            ):
                return None
            doubts.setdefault(k, []).append(f"{self._norm(w)!r} {w.confidence:.2f}")
        return {k: ", ".join(v) for k, v in doubts.items()}

    def _start_command(
        self,
        entry: Entry,
        words: Sequence[Symbol],
        names: Sequence[str],
        skip: int = 0,
        fillers: Sequence[Symbol] = (),
        doubt: str = "",
    ) -> list[FusionEvent]:
        """Issue a command (words[skip:] matched `entry`; words[:skip] addressed the robot;
        `fillers` were skipped among them) now, or hold it until its gestures' window closes;
        `doubt`: its low-confidence words, which its gestures are to confirm."""
        _, where = self._match(names, skip, entry)
        slots: dict[str, Mapping[str, Any]] = {}
        token_words: dict[int, Symbol] = {}
        for k, j in where.items():
            token_words[k] = words[j]
            tok = entry.words[k]
            if tok.cls is not None:
                slots[tok.cls] = self.semantics.classes[tok.cls][names[j]]
        end = max(w.end for w in words)
        every = tuple(sorted([*words, *fillers], key=lambda w: (w.start, w.end)))
        if not entry.gestures:
            return self._emit(entry, slots, {}, every)
        win = self.config.window(entry.window)
        cmd = _Command(entry, every, slots, token_words, 0.0, doubt=doubt)
        anchors_end = max(cmd.anchor(s)[1] for s in entry.gestures)
        window_end = max(end, anchors_end + win.after)
        cfg = self.config
        cmd.close = window_end + cfg.latency
        cmd.deadline = window_end + max(cfg.latency, cfg.gesture_latency)
        out: list[FusionEvent] = []
        if len(self._pending) >= cfg.max_pending:  # bounded: resolve the first to close now
            first = min(self._pending, key=lambda c: (c.close, c.start))
            self._pending.remove(first)
            out += self._resolve(first, final=True) or []
        self._pending.append(cmd)
        return out

    # ---------------------------------------------------------------- gestures

    def _push_gesture(self, g: Symbol) -> list[FusionEvent]:
        name = g.name.strip().lower()
        t = g.end
        if name not in self.semantics.gestures:
            return [FusionEvent("ignored", t, f"unknown gesture {g.name!r}", symbols=(g,))]
        if not (g.confidence >= self.config.min_gesture_confidence):
            return [
                FusionEvent(
                    "rejected",
                    t,
                    f"gesture {name!r} has low confidence {g.confidence:.2f} "
                    f"< {self.config.min_gesture_confidence:.2f}",
                    symbols=(g,),
                )
            ]
        if name not in self._used_gestures:
            return [
                FusionEvent(
                    "ignored", t, f"no entry of Table 2 uses gesture {name!r}", symbols=(g,)
                )
            ]
        params: dict[str, float] = {}
        for p in self.semantics.gestures[name]:
            v = g.params.get(p) if isinstance(g.params, Mapping) else None
            ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            if not ok:
                return [
                    FusionEvent(
                        "rejected",
                        t,
                        f"gesture {name!r} needs a finite number {p!r}, got {v!r}",
                        symbols=(g,),
                    )
                ]
            params[p] = float(v)  # type: ignore[arg-type]
        if name == "waive" and params.get("speed", 0.0) < 0:
            return [
                FusionEvent(
                    "rejected", t, f"waive speed must be >= 0, got {params['speed']}", symbols=(g,)
                )
            ]
        hand = g.source if g.source in ("left", "right", "both") else "unknown"
        rec = _Gesture(g, name, hand, params)
        out: list[FusionEvent] = []
        while len(self._gestures) >= self.config.max_gestures:  # bounded: drop the oldest
            old = min(self._gestures, key=lambda x: (x.symbol.end, x.symbol.start))
            self._gestures.remove(old)
            if old.state == "free":
                out.append(FusionEvent(
                    "rejected", old.symbol.end,
                    f"{old.name} ({old.hand} hand) at {_t(old.symbol.start)} dropped: more than "
                    f"{self.config.max_gestures} gestures waiting", symbols=(old.symbol,)))
        self._gestures.append(rec)
        return out + self._try_gesture_entries(rec)

    def _slot_fits(self, slot: GestureSlot, g: _Gesture) -> bool:
        return slot.name == g.name and (slot.hand is None or g.hand in (slot.hand, "both"))

    def _try_gesture_entries(self, new: _Gesture) -> list[FusionEvent]:
        """Gesture-only entries (Waive -> Move, two fists -> Stop) fire as soon as complete;
        entries needing more gestures are tried first. A two-handed symbol (source "both")
        fills a left and a right slot at once."""
        tog = self.config.together
        s1 = new.symbol
        for entry in self._gesture_entries:
            for k, slot in enumerate(entry.gestures):
                if not self._slot_fits(slot, new):
                    continue
                chosen: dict[str, _Gesture] = {slot.bind: new}
                for j, other in enumerate(entry.gestures):
                    if j == k:
                        continue
                    if new.hand == "both" and self._slot_fits(other, new):
                        chosen[other.bind] = new
                        continue
                    cands = [
                        g
                        for g in self._gestures
                        if g.state == "free"
                        and g is not new
                        and g not in chosen.values()
                        and self._slot_fits(other, g)
                        and _gap(g.symbol.start, g.symbol.end, s1.start, s1.end) <= tog
                    ]
                    if not cands:
                        break
                    chosen[other.bind] = min(cands, key=lambda g: (
                        _gap(g.symbol.start, g.symbol.end, s1.start, s1.end), g.symbol.start
                    ))  # fmt: skip
                if len(chosen) != len(entry.gestures):
                    continue
                bound = {b: g.params for b, g in chosen.items()}
                syms = tuple(sorted({id(g): g.symbol for g in chosen.values()}.values(),
                                    key=lambda s: (s.start, s.end)))  # fmt: skip
                events = self._emit(entry, {}, bound, syms)
                req = next((e.request for e in events if e.kind == "task"), None)
                for g in chosen.values():
                    g.state = "used" if req is not None else "done"
                    g.used_task = entry.task
                    g.used_request = req
                    g.solo = True
                return events
        return []

    # ---------------------------------------------------------------- resolution

    def _tick(self) -> list[FusionEvent]:
        out: list[FusionEvent] = []
        cfg = self.config
        for key in [k for k, g in self._open.items()
                    if self.now > max(w.end for w in g) + cfg.utterance_gap + cfg.latency]:
            out += self._close_utterance(key)  # fmt: skip
        # resolve commands whose windows have closed, in closing order; one still missing a
        # gesture waits until its deadline for a late one
        waiting: set[int] = set()
        while True:
            due = [c for c in self._pending if c.close < self.now and id(c) not in waiting]
            if not due:
                break
            cmd = min(due, key=lambda c: (c.close, c.start))
            events = self._resolve(cmd, final=self.now > cmd.deadline)
            if events is None:
                waiting.add(id(cmd))
                continue
            self._pending.remove(cmd)
            out += events
        # gestures that nothing can use any more
        for g in list(self._gestures):
            if g.state != "free":
                if g.symbol.end + self._max_lead + cfg.latency < self.now:
                    self._gestures.remove(g)  # forget used gestures once out of every window
                continue
            horizon = self._expiry(g)
            if horizon < self.now and not self._wanted(g):
                g.state = "done"
                self._gestures.remove(g)
                out.append(FusionEvent("rejected", g.symbol.end, self._orphan(g),
                                       symbols=(g.symbol,)))  # fmt: skip
        return out

    def _expiry(self, g: _Gesture) -> float:
        cfg = self.config
        if g.name in self._solo and not any(
            s.name == g.name for e in self._speech_entries for s in e.gestures
        ):
            return g.symbol.end + cfg.together + cfg.latency
        return g.symbol.end + self._max_lead + cfg.latency

    def _wanted(self, g: _Gesture) -> bool:
        """True if a pending command, or the open utterance, could still take `g`."""
        if any(grp[0].start <= g.symbol.end + self._max_lead for grp in self._open.values()):
            return True
        for c in self._pending:
            win = self.config.window(c.entry.window)
            for slot in c.entry.gestures:
                a0, a1 = c.anchor(slot)
                if self._slot_fits(slot, g) and self._in_window(g, a0, a1, win) is not None:
                    return True
        return False

    def _orphan(self, g: _Gesture) -> str:
        who = f"{g.name} ({g.hand} hand) at {_t(g.symbol.start)}"
        if g.name == "point":
            return (
                f"{who}: no command used it (a deictic or 'cover area' within "
                f"{self.config.deictic.lead:.1f} s)"
            )
        if g.name == "grasp":
            return f"{who}: one fist alone; Stop needs a Grasp on both hands"
        return f"{who}: no command used it within its window"

    def _in_window(self, g: _Gesture, a0: float, a1: float, win: Window) -> tuple | None:
        """Sort key of `g` as a candidate for an anchor [a0, a1] (None if outside the window):
        inside [a0 - before, a1 + after] ranks by distance; leading up to `lead` ranks after."""
        s0, s1 = g.symbol.start, g.symbol.end
        d = _gap(a0, a1, s0, s1)
        hand = _HAND_ORDER.get(g.hand, 2)
        if s1 >= a0 - win.before and s0 <= a1 + win.after:
            return (0, d, s0, hand)
        if s1 >= a0 - win.lead and s1 < a0 - win.before:
            return (1, d, s0, hand)
        return None

    def _resolve(self, cmd: _Command, final: bool = True) -> list[FusionEvent] | None:
        """Bind `cmd`'s gestures and issue it, or reject it if one is missing; None (nothing
        done) if one is missing and not `final`, so that it can wait for a late gesture."""
        entry = cmd.entry
        win = self.config.window(entry.window)
        chosen: dict[str, _Gesture] = {}
        merged: list[_Gesture] = []
        missing: list[GestureSlot] = []
        for slot in entry.gestures:
            a0, a1 = cmd.anchor(slot)
            best: tuple | None = None
            best_g: _Gesture | None = None
            for g in self._gestures:
                if not self._slot_fits(slot, g) or g in chosen.values():
                    continue
                if g.state == "free":
                    tier = 0
                elif g.state == "used" and g.solo and g.used_task == entry.task:
                    tier = 1  # already made this very task: merge into it
                else:
                    continue
                key = self._in_window(g, a0, a1, win)
                if key is None:
                    continue
                key = (tier, *key)
                if best is None or key < best:
                    best, best_g = key, g
            if best_g is None:
                missing.append(slot)
            else:
                chosen[slot.bind] = best_g
                if best_g.state == "used":
                    merged.append(best_g)
        if missing and not final:
            return None
        words = " ".join(self._norm(w) for w in cmd.words)
        t = max([cmd.close - self.config.latency] + [w.end for w in cmd.words])
        if missing:
            counts: dict[str, int] = {}
            for s in missing:
                label = s.name + (f" ({s.hand} hand)" if s.hand else "")
                counts[label] = counts.get(label, 0) + 1
            names = " and ".join(f"a {k}" if n == 1 else f"{n} {k}s"
                                 for k, n in counts.items())  # fmt: skip
            doubt = (f"; its low confidence words ({cmd.doubt} < "
                     f"{self.config.min_word_confidence:.2f}) had nothing to confirm them"
                     if cmd.doubt else "")  # fmt: skip
            return [
                FusionEvent(
                    "rejected",
                    t,
                    f"{words!r} needs {names} from {win.before:.1f} s before to {win.after:.1f} s "
                    f"after (or leading by up to {win.lead:.1f} s); none came{doubt}",
                    symbols=cmd.words,
                    entry=entry.id,
                )
            ]
        if merged:
            req = merged[0].used_request
            return [
                FusionEvent(
                    "merged",
                    t,
                    f"{words!r} joins the {entry.task} already made from the "
                    f"{merged[0].name} at {_t(merged[0].symbol.start)}",
                    request=req,
                    symbols=cmd.words,
                    entry=entry.id,
                )
            ]
        # same-name gestures bind in time order (P0 before P1; ties: left hand first)
        by_name: dict[str, list[str]] = {}
        for slot in entry.gestures:
            by_name.setdefault(slot.name, []).append(slot.bind)
        for binds in by_name.values():
            if len(binds) > 1:
                gs = sorted((chosen[b] for b in binds),
                            key=lambda g: (g.symbol.start, _HAND_ORDER.get(g.hand, 2)))  # fmt: skip
                for b, g in zip(binds, gs, strict=True):
                    chosen[b] = g
        bound = {b: g.params for b, g in chosen.items()}
        syms = tuple(sorted(list(cmd.words) + [g.symbol for g in chosen.values()],
                            key=lambda s: (s.start, s.end)))  # fmt: skip
        events = self._emit(entry, cmd.slots, bound, syms)
        req = next((e.request for e in events if e.kind == "task"), None)
        for g in chosen.values():
            g.state = "used" if req is not None else "done"
            g.used_task = entry.task
            g.used_request = req
        return events

    # ---------------------------------------------------------------- building requests

    def _emit(
        self,
        entry: Entry,
        slots: Mapping[str, Mapping[str, Any]],
        bound: Mapping[str, Mapping[str, Any]],
        sources: Sequence[Symbol],
    ) -> list[FusionEvent]:
        t = max(s.end for s in sources)
        if entry.task != "stop" and t <= self._stop_until:
            return [
                FusionEvent(
                    "rejected",
                    t,
                    f"{entry.task} suppressed by Stop (held until {_t(self._stop_until)})",
                    symbols=tuple(sources),
                    entry=entry.id,
                )
            ]
        try:
            params = self._params(entry, slots, bound)
            req = TaskRequest(entry.task, params, entry.priority, t, tuple(sources))
            to_primitive(req)  # validates the parameters against Table 3's primitive
        except (ValueError, TypeError, KeyError) as err:
            return [
                FusionEvent(
                    "rejected", t, f"{entry.task}: {err}", symbols=tuple(sources), entry=entry.id
                )
            ]
        out = [FusionEvent("task", t, entry.table2, request=req, symbols=req.sources,
                           entry=entry.id)]  # fmt: skip
        if entry.task == "stop":
            self._stop_until = max(self._stop_until, t + self.config.stop_hold)
            for c in list(self._pending):
                self._pending.remove(c)
                out.append(
                    FusionEvent(
                        "rejected",
                        t,
                        f"{' '.join(self._norm(w) for w in c.words)!r} cancelled by Stop",
                        symbols=c.words,
                        entry=c.entry.id,
                    )
                )
        return out

    def _params(
        self,
        entry: Entry,
        slots: Mapping[str, Mapping[str, Any]],
        bound: Mapping[str, Mapping[str, Any]],
    ) -> dict[str, Any]:
        sem = self.semantics
        p = sem.evaluate(entry, slots, bound)
        lim = sem.limits
        if entry.heading == "world":
            if self.pose is None:
                raise ValueError("a Waive's direction is in the world frame; no robot pose given")
            d = wrap_angle(float(p["direction"]) - self.pose.theta)
            v = float(p.get("v", 0.0))
            if self.config.reverse_behind and abs(d) > math.pi / 2 + 1e-9:
                d, v = wrap_angle(d - math.pi), -v
            p["direction"], p["v"] = d, v
        if "v" in p:
            p["v"] = max(-lim["max_speed"], min(lim["max_speed"], float(p["v"])))
        if "omega" in p:
            p["omega"] = max(-lim["max_turn_rate"], min(lim["max_turn_rate"], float(p["omega"])))
        if "duration" in p:
            p["duration"] = max(lim["min_duration"], min(lim["max_duration"], float(p["duration"])))
        if entry.task == "area_coverage":
            w = abs(float(p["x1"]) - float(p["x0"]))
            h = abs(float(p["y1"]) - float(p["y0"]))
            if min(w, h) < lim["min_area_side"]:
                raise ValueError(
                    f"the two Points span {w:.2f} x {h:.2f} m, under the "
                    f"{lim['min_area_side']:.2f} m minimum side"
                )
        return p


def fuse(
    symbols: Iterable[Symbol],
    semantics: Semantics | None = None,
    config: FusionConfig | None = None,
    pose: Pose | None = None,
) -> list[FusionEvent]:
    """Fuse a finished list of symbols (any order) into events; see `FusionEngine.process`."""
    return FusionEngine(semantics, config, pose).process(symbols)
