"""Gesture recognisers trained on simulated users: the one recipe the agent, the scenarios and
the benchmarks share.

`train_gesture_recognizer` draws ``n_users`` users (`cye.recognition.glove.sample_user`), one
random recording of ``n_gestures`` gestures each (`generate_recording`), all from one seeded
generator, and fits a `GestureRecognizer` with its defaults on them. The model is cached per
process and every call returns a fresh deep copy: a caller may adapt (MLLR) or change its copy
without touching anyone else's.

The agent's default (`DEFAULT_TRAINING`: 48 users of 56 gestures) takes about half a minute to
train, so it ships trained, as a saved `GestureRecognizer` (safetensors and JSON, no pickle) in
``cye.assets`` (`DEFAULT_MODEL`), and is loaded from there; `fit_default_model` trains it
afresh (scripts/train_default_gestures.py writes the shipped one, and a test checks that
training afresh still gives it). Other settings are trained on first use.
"""

from __future__ import annotations

import copy
import functools
from importlib.resources import files
from pathlib import Path

import numpy as np

from cye.recognition.gestures import GestureRecognizer
from cye.recognition.glove.generator import generate_recording
from cye.recognition.glove.recording import Recording
from cye.recognition.glove.user import sample_user
from cye.recognition.hmm.runtime import num_threads

__all__ = ["DEFAULT_MODEL", "DEFAULT_TRAINING", "fit_default_model", "simulated_recordings",
           "train_gesture_recognizer"]

#: (seed, n_users, n_gestures, n_iter) of `train_gesture_recognizer`'s defaults.
DEFAULT_TRAINING = (0, 48, 56, 5)
#: Where that recogniser ships, trained (`GestureRecognizer.save`'s folder).
DEFAULT_MODEL = Path(str(files("cye.assets").joinpath("gestures", "default")))


def _count(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def simulated_recordings(seed: int = 0, *, n_users: int = 48, n_gestures: int = 56
                         ) -> list[Recording]:
    """One random recording of ``n_gestures`` gestures for each of ``n_users`` simulated users
    (user ids 0 .. n_users - 1), all drawn from ``numpy.random.default_rng(seed)``."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    n_users, n_gestures = _count("n_users", n_users), _count("n_gestures", n_gestures)
    rng = np.random.default_rng(int(seed))
    users = [sample_user(rng, i) for i in range(n_users)]
    return [generate_recording(u, n_gestures, rng) for u in users]


def _fit(seed: int, n_users: int, n_gestures: int, n_iter: int) -> GestureRecognizer:
    recordings = simulated_recordings(seed, n_users=n_users, n_gestures=n_gestures)
    with num_threads(1):
        return GestureRecognizer(n_iter=n_iter).fit(recordings)


def fit_default_model() -> GestureRecognizer:
    """Train the default recogniser (`DEFAULT_TRAINING`) afresh, as `DEFAULT_MODEL` was."""
    return _fit(*DEFAULT_TRAINING)


@functools.lru_cache(maxsize=4)
def _trained(seed: int, n_users: int, n_gestures: int, n_iter: int) -> GestureRecognizer:
    if (seed, n_users, n_gestures, n_iter) == DEFAULT_TRAINING:
        return GestureRecognizer.load(DEFAULT_MODEL)
    return _fit(seed, n_users, n_gestures, n_iter)


def train_gesture_recognizer(
    seed: int = 0, *, n_users: int = 48, n_gestures: int = 56, n_iter: int = 5
) -> GestureRecognizer:
    """A `GestureRecognizer` (default settings, ``n_iter`` Baum-Welch iterations) trained on
    `simulated_recordings` of ``(seed, n_users, n_gestures)``: a fresh copy of a per-process
    cached model (the last four settings asked for are kept; the defaults' is the shipped
    `DEFAULT_MODEL`). Bad arguments raise ValueError."""
    n_iter = _count("n_iter", n_iter)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    key = (int(seed), _count("n_users", n_users), _count("n_gestures", n_gestures), n_iter)
    return copy.deepcopy(_trained(*key))
