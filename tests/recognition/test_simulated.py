"""One recipe for a gesture recogniser trained on simulated users (cye.recognition.simulated)."""

import inspect

import numpy as np
import pytest
import torch

from cye.recognition.glove import HANDS
from cye.recognition.simulated import (
    DEFAULT_MODEL,
    DEFAULT_TRAINING,
    fit_default_model,
    simulated_recordings,
    train_gesture_recognizer,
)


def test_simulated_recordings_are_seeded_and_one_per_user():
    a = simulated_recordings(3, n_users=2, n_gestures=4)
    b = simulated_recordings(3, n_users=2, n_gestures=4)
    c = simulated_recordings(4, n_users=2, n_gestures=4)
    assert [r.user.user_id for r in a] == [0, 1]
    assert all(len(r.gestures()) >= 4 for r in a)  # two-handed gestures count twice
    for x, y in zip(a, b, strict=True):
        assert all(np.array_equal(x.frames[h], y.frames[h]) for h in HANDS)
    assert not np.array_equal(a[0].frames["right"][:100], c[0].frames["right"][:100])


def test_each_call_returns_its_own_copy_of_one_cached_model():
    a = train_gesture_recognizer(1, n_users=2, n_gestures=8, n_iter=1)
    b = train_gesture_recognizer(1, n_users=2, n_gestures=8, n_iter=1)
    assert a is not b and a.classes_ == b.classes_
    for (la, ma), (lb, mb) in zip(a.models.items(), b.models.items(), strict=True):
        assert la == lb and ma is not mb
        assert torch.equal(ma.emission.means, mb.emission.means)
    # changing one copy leaves the cache (and every other copy) alone
    next(iter(a.models.values())).emission.means.add_(1.0)
    c = train_gesture_recognizer(1, n_users=2, n_gestures=8, n_iter=1)
    m_b, m_c = next(iter(b.models.values())), next(iter(c.models.values()))
    assert torch.equal(m_b.emission.means, m_c.emission.means)


@pytest.mark.parametrize("kwargs", [{"n_users": 0}, {"n_gestures": 2.5}, {"n_iter": True},
                                    {"seed": "0"}])
def test_bad_arguments_are_refused_before_training(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        train_gesture_recognizer(**kwargs)


STALE = "the shipped default recogniser is stale: run python scripts/train_default_gestures.py"


def test_the_shipped_default_recogniser_is_what_training_afresh_gives():
    """The defaults load `DEFAULT_MODEL` instead of training; it must still be their training
    (rerun scripts/train_default_gestures.py after changing what it depends on)."""
    shipped = train_gesture_recognizer()
    fresh = fit_default_model()
    assert shipped.classes_ == fresh.classes_, STALE
    assert shipped.exit_prob_ == pytest.approx(fresh.exit_prob_, rel=1e-6), STALE
    for name in ("threshold", "min_duration", "max_misfit", "n_states", "n_mix", "n_iter"):
        assert getattr(shipped, name) == getattr(fresh, name), STALE
    for (la, ma), (lb, mb) in zip(shipped.models.items(), fresh.models.items(), strict=True):
        assert la == lb
        for a, b in ((ma.emission.means, mb.emission.means),
                     (ma.emission.covars, mb.emission.covars),
                     (ma.transmat, mb.transmat)):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6, msg=STALE)
    assert DEFAULT_TRAINING == (0, 48, 56, 5) and DEFAULT_MODEL.is_dir()


def test_the_defaults_are_the_shipped_training():
    """Defaults that drift from `DEFAULT_TRAINING` would train afresh instead of loading."""
    seed, n_users, n_gestures, n_iter = DEFAULT_TRAINING
    train = inspect.signature(train_gesture_recognizer).parameters
    assert [train[k].default for k in ("seed", "n_users", "n_gestures", "n_iter")] == [
        seed, n_users, n_gestures, n_iter]
    recordings = inspect.signature(simulated_recordings).parameters
    assert [recordings[k].default for k in ("seed", "n_users", "n_gestures")] == [
        seed, n_users, n_gestures]
