"""Typed commands -> the same timed word symbols as the speech recogniser (§3.1).

`TextRecognizer` splits a typed line into words and times them as if spoken at a steady pace
from `t0` (or at the times given), so fusion treats "go there" typed at t = 5 s like the
spoken one. Unknown words are kept (fusion rejects them with the reason) unless ``strict``.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Sequence

from cye.types import Symbol

__all__ = ["TextRecognizer"]

_WORD = re.compile(r"[A-Za-z][A-Za-z']*")


class TextRecognizer:
    """A text backend for typed commands with the speech backend's output type.

    Each word lasts `word_duration` s with `gap` s between words; confidence 1.0,
    ``source="text"``, params ``utterance`` (one id per call) and ``final`` (last word).
    """

    def __init__(
        self,
        vocabulary: frozenset[str] | None = None,
        *,
        word_duration: float = 0.3,
        gap: float = 0.05,
        strict: bool = False,
    ) -> None:
        if not (word_duration > 0 and gap >= 0):
            raise ValueError("word_duration must be > 0 and gap >= 0")
        self.vocabulary = vocabulary
        self.word_duration = float(word_duration)
        self.gap = float(gap)
        self.strict = strict
        self._ids = itertools.count()

    def words(self, text: str) -> list[str]:
        """The lower-case words of `text` (punctuation dropped)."""
        if not isinstance(text, str):
            raise TypeError(f"text must be a string, got {type(text).__name__}")
        return [w.lower() for w in _WORD.findall(text)]

    def recognize(
        self,
        text: str,
        t0: float = 0.0,
        times: Sequence[tuple[float, float]] | None = None,
    ) -> list[Symbol]:
        """Word symbols for `text`, starting at `t0` s (or at the (start, end) `times`, one
        pair per word). With ``strict``, a word outside `vocabulary` raises ValueError."""
        names = self.words(text)
        if self.strict and self.vocabulary is not None:
            bad = [w for w in names if w not in self.vocabulary]
            if bad:
                raise ValueError(f"unknown word(s) {bad}; known: {sorted(self.vocabulary)}")
        if times is not None and len(times) != len(names):
            raise ValueError(f"{len(names)} words but {len(times)} (start, end) times")
        uid = f"text-{next(self._ids)}"
        out = []
        t = float(t0)
        for k, w in enumerate(names):
            if times is not None:
                start, end = times[k]
            else:
                start, end = t, t + self.word_duration
                t = end + self.gap
            out.append(
                Symbol(
                    kind="word",
                    name=w,
                    start=start,
                    end=end,
                    confidence=1.0,
                    source="text",
                    params={"utterance": uid, "final": k == len(names) - 1},
                )
            )
        return out
