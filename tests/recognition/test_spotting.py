"""Streaming word spotting (cye.recognition.spotting) on synthetic streams with known HMMs."""

import time

import numpy as np
import pytest
import torch

from cye.recognition.hmm import HMM, GaussianMixtureEmission
from cye.recognition.spotting import (
    Detection,
    WordSpotter,
    align,
    exit_probability,
    expected_frames,
    symbol_accuracy,
)

D = 4
KEYWORDS = {  # three 3-state keywords: a path through feature space each
    "a": [[3, 0, 0, 0], [3, 3, 0, 0], [0, 3, 0, 0]],
    "b": [[0, 0, 3, 0], [0, 0, 3, 3], [0, 0, 0, 3]],
    "c": [[-3, 0, 0, 0], [-3, -3, 0, 0], [0, -3, 0, 0]],
}


def _hmm(means, topology="left-right", stay=0.8, var=0.25):
    K = len(means)
    em = GaussianMixtureEmission(K, D, 1, "diag")
    with torch.no_grad():
        em.means.copy_(torch.tensor(means, dtype=torch.float64).reshape(K, 1, D))
        em.covars.fill_(var)
    m = HMM(em, topology)
    if topology == "left-right":
        A = np.eye(K) * stay + np.eye(K, k=1) * (1 - stay)
        A[-1, -1] = 1.0
        m.set_transitions(transmat=A)
    return m


def _filler():
    m = _hmm([[0, 0, 0, 0]], "ergodic", var=1.0)
    return m


def spotter(**kw):
    kws = {k: _hmm(v) for k, v in KEYWORDS.items()}
    kw.setdefault("exit_prob", 0.2)
    kw.setdefault("insertion_penalty", -5.0)
    return WordSpotter(kws, {"filler": _filler()}, **kw)


def make_stream(rng, labels, frames_per_state=6, gap=20, noise=0.5):
    """Filler noise with keywords at known frames; returns (X, [(label, first, last)])."""
    xs, truth, n = [rng.normal(0, 1.0, (gap, D))], [], gap
    for lab in labels:
        seg = np.concatenate([np.asarray(m, float) + noise * rng.normal(size=(
            frames_per_state + int(rng.integers(-2, 3)), D)) for m in KEYWORDS[lab]])
        truth.append((lab, n, n + len(seg) - 1))
        xs.append(seg)
        n += len(seg)
        g = gap + int(rng.integers(-5, 6))
        xs.append(rng.normal(0, 1.0, (g, D)))
        n += g
    return np.concatenate(xs), truth


def test_finds_keywords_with_their_times():
    rng = np.random.default_rng(0)
    labels = list("abcacbba")
    X, truth = make_stream(rng, labels)
    sp = spotter()
    dets = []
    for i, x in enumerate(X):
        got = sp.push(x, t=i / 60)
        for d in got:
            assert d.end < i + 1  # final only once seen
        dets += got
    dets += sp.flush()
    assert [d.label for d in dets] == labels
    for d, (_, a, b) in zip(dets, truth, strict=True):
        assert abs(d.start - a) <= 2 and abs(d.end - b) <= 2
        assert d.start_time == pytest.approx(d.start / 60) and d.end_time == pytest.approx(
            d.end / 60)
        assert 0.5 < d.confidence <= 1.0 and np.isfinite(d.log_score)


def test_detections_become_final_soon_after_the_keyword():
    rng = np.random.default_rng(1)
    X, truth = make_stream(rng, list("abc"), gap=40)
    sp = spotter()
    emitted_at = {}
    for i, x in enumerate(X):
        for d in sp.push(x):
            emitted_at[d.label] = i
    for lab, _, b in truth:
        assert emitted_at[lab] - b < 20  # a third of a second at 60 Hz


def _emission_delays(sp, X):
    """(label, start, end, frames from the detection's end to the frame that emitted it)."""
    out = []
    for i, x in enumerate(X):
        out += [(d.label, d.start, d.end, i - d.end) for d in sp.push(x)]
    return out + [(d.label, d.start, d.end, None) for d in sp.flush()]


def test_early_commitment_reports_a_designated_keyword_within_two_frames_of_its_end():
    for seed in range(3):
        rng = np.random.default_rng(seed)
        X, truth = make_stream(rng, list("abcab"), gap=40)
        plain = _emission_delays(spotter(), X)
        sp = spotter(commit_margin=10.0, commit_labels=["a"])
        early = _emission_delays(sp, X)
        # the same detections, frame for frame: committing changed no decision here
        assert [d[:3] for d in early] == [d[:3] for d in plain]
        assert [d[0] for d in early] == [t[0] for t in truth]
        for e, p in zip(early, plain, strict=True):
            if e[0] == "a":
                assert e[3] <= 2 < p[3]  # partial traceback alone waits longer
            else:
                assert e[3] == p[3]  # keywords not designated are left alone
        assert sp.n_commits == 2


def test_early_commitment_of_every_keyword_by_default():
    rng = np.random.default_rng(0)
    X, truth = make_stream(rng, list("abcab"), gap=40)
    early = _emission_delays(spotter(commit_margin=10.0), X)
    assert [d[0] for d in early] == [t[0] for t in truth]
    assert all(d[3] is not None and 0 < d[3] <= 2 for d in early)  # never before its end


def test_decode_equals_frame_by_frame_and_flush_closes_a_trailing_keyword():
    rng = np.random.default_rng(2)
    X, truth = make_stream(rng, list("cab"))
    X = X[: truth[-1][2] + 1]  # the stream ends right after the last keyword
    sp = spotter()
    one = [d for x in X for d in sp.push(x)]
    assert [d.label for d in one] == ["c", "a"]
    one += sp.flush()
    assert [d.label for d in one] == ["c", "a", "b"]
    assert spotter().decode(X) == one
    assert sp.n_frames == 0  # flush resets


def test_insertion_penalty_and_threshold_trade_insertions():
    rng = np.random.default_rng(3)
    X, truth = make_stream(rng, list("abcabc"), noise=1.2)
    X = np.concatenate([X, rng.normal(0, 2.0, (600, D))])  # a long noisy tail
    counts = [len(spotter(insertion_penalty=p).decode(X)) for p in (0.0, -10.0, -40.0)]
    assert counts[0] >= counts[1] >= counts[2]
    all_dets = spotter(insertion_penalty=0.0).decode(X)
    strict = spotter(insertion_penalty=0.0, threshold=0.9).decode(X)
    assert len(strict) <= len(all_dets)
    assert all(d.confidence >= 0.9 for d in strict)


def test_bad_frames_never_produce_nan_or_kill_the_stream():
    rng = np.random.default_rng(4)
    X, truth = make_stream(rng, list("abc"))
    Xb = X.copy()
    a = truth[1][1]
    Xb[a + 3] = np.nan  # a missing frame inside keyword 'a'
    Xb[5, 2] = np.inf
    Xb[8] = 1e200  # an absurd glitch
    sp = spotter()
    with pytest.raises(ValueError, match="shape"):
        sp.push(np.zeros(D + 1))
    with pytest.raises(ValueError, match="shape"):
        sp.push(np.zeros((2, D)))
    assert sp.n_frames == 0  # the bad frames changed nothing
    dets = sp.decode(Xb)
    assert [d.label for d in dets] == list("abc")
    assert all(np.isfinite(d.log_score) and np.isfinite(d.confidence) for d in dets)
    assert sp.n_missing >= 2
    # a glove that sends only garbage: nothing emitted, no error
    junk = spotter()
    for _ in range(200):
        assert junk.push(np.full(D, np.nan)) == []
    assert junk.push(None) == []
    assert junk.flush() == [] or all(isinstance(d, Detection) for d in junk.flush())
    with pytest.raises(ValueError):
        spotter().push(np.zeros(D), t=float("nan"))


def test_constructor_validation():
    kws = {k: _hmm(v) for k, v in KEYWORDS.items()}
    with pytest.raises(ValueError):
        WordSpotter({}, {"f": _filler()})
    with pytest.raises(ValueError):
        WordSpotter(kws, {})
    with pytest.raises(ValueError):
        WordSpotter(kws, {"a": _filler()})
    with pytest.raises(ValueError):
        WordSpotter(kws, {"f": _filler()}, insertion_penalty=1.0)
    with pytest.raises(ValueError):
        WordSpotter(kws, {"f": _filler()}, exit_prob=0.0)
    with pytest.raises(ValueError):
        WordSpotter(kws, {"f": _filler()}, threshold=2.0)
    for margin in (0.0, -1.0, float("nan"), 501.0):  # in (0, beam]
        with pytest.raises(ValueError, match="commit_margin"):
            WordSpotter(kws, {"f": _filler()}, commit_margin=margin)
    for labels in (["f"], ["z"], "a"):  # keywords only, as a collection
        with pytest.raises(ValueError, match="commit_labels"):
            WordSpotter(kws, {"f": _filler()}, commit_margin=10.0, commit_labels=labels)


def test_a_keyword_shorter_than_its_duration_bound_is_rejected_and_others_kept():
    rng = np.random.default_rng(11)
    X, truth = make_stream(rng, list("abc"), frames_per_state=6)
    lengths = {lab: b - a + 1 for lab, a, b in truth}
    found = spotter().decode(X)
    assert [d.label for d in found] == list("abc")
    # a bound above the 'a' detection's length rejects it alone (per-label minimum)
    a_len = next(d.end - d.start + 1 for d in found if d.label == "a")
    bounded = spotter(min_frames={"a": a_len + 1}).decode(X)
    assert [d.label for d in bounded] == list("bc")
    assert spotter(min_frames={"a": a_len}).decode(X) == found
    # one number bounds every keyword
    assert spotter(min_frames=max(lengths.values()) + 10).decode(X) == []


def test_a_keyword_that_moves_unlike_its_model_is_rejected_by_the_misfit_bound():
    rng = np.random.default_rng(11)
    X, truth = make_stream(rng, list("abc"), frames_per_state=6)
    _, a0, a1 = truth[0]
    # 'a' performed with a feature its model holds still swinging about (a shape alike, a
    # motion not): it still wins the network, by confidence too
    swung = X.copy()
    swung[a0 : a1 + 1, 3] += 2.0 * np.sin(np.linspace(0.0, 6.0 * np.pi, a1 - a0 + 1))
    assert [d.label for d in spotter().decode(swung)] == list("abc")
    measured = spotter(max_misfit=1e9, misfit_features=[3]).decode(swung)
    assert [d.label for d in measured] == list("abc")
    misfit = {d.label: d.misfit for d in measured}
    assert misfit["a"] > 4.0 > max(misfit["b"], misfit["c"])
    bounded = spotter(max_misfit=4.0, misfit_features=[3])
    assert [d.label for d in bounded.decode(swung)] == list("bc")
    assert [d.label for d in bounded.decode(X)] == list("abc")  # the clean performance stays
    # without a bound the misfit is not measured
    assert {d.misfit for d in spotter().decode(X)} == {0.0}


def test_misfit_bounds_are_validated():
    kws = {k: _hmm(v) for k, v in KEYWORDS.items()}
    for bad in (0.0, -1.0, float("nan"), float("inf"), True, "4"):
        with pytest.raises(ValueError, match="max_misfit"):
            WordSpotter(kws, {"filler": _filler()}, max_misfit=bad)
    for bad in ([], [D], [-1], [1, 1], [0.5], [[0, 1]]):
        with pytest.raises(ValueError, match="misfit_features"):
            WordSpotter(kws, {"filler": _filler()}, max_misfit=4.0, misfit_features=bad)


def test_duration_bounds_are_validated():
    kws = {k: _hmm(v) for k, v in KEYWORDS.items()}
    for bad, match in (({"zz": 3}, "not keywords"), ({"filler": 3}, "not keywords"),
                       ({"a": 0}, "integer >= 1"), ({"a": 2.5}, "integer >= 1"),
                       (0, "integer >= 1"), (True, "integer >= 1")):
        with pytest.raises(ValueError, match=match):
            WordSpotter(kws, {"filler": _filler()}, min_frames=bad)


def test_expected_frames_is_the_mean_time_to_leave_the_model():
    m = _hmm(KEYWORDS["a"], stay=0.8)  # 1 / (1 - 0.8) = 5 frames in each of the first two
    assert expected_frames(m, 0.25) == pytest.approx(5 + 5 + 4)
    assert expected_frames(m, 1.0) == pytest.approx(5 + 5 + 1)
    ergodic = _hmm([[0, 0, 0, 0], [1, 1, 1, 1]], "ergodic")  # exits from every state
    assert expected_frames(ergodic, 0.1) == pytest.approx(10.0)
    # and it agrees with simulating the network's chain
    rng = np.random.default_rng(0)
    A = np.eye(3) * 0.8 + np.eye(3, k=1) * 0.2
    A[-1, -1] = 1.0
    runs = []
    for _ in range(4000):
        s, n = 0, 0
        while True:
            n += 1
            if s == 2 and rng.random() < 0.25:
                break
            s = rng.choice(3, p=A[s]) if s < 2 else 2
        runs.append(n)
    assert np.mean(runs) == pytest.approx(expected_frames(m, 0.25), rel=0.05)
    with pytest.raises(ValueError, match="exit_prob"):
        expected_frames(m, 0.0)


def test_exit_probability_from_alignments():
    m = _hmm(KEYWORDS["a"])
    rng = np.random.default_rng(5)
    seqs = [np.concatenate([np.asarray(mu, float) + 0.3 * rng.normal(size=(5, D))
                            for mu in KEYWORDS["a"]]) for _ in range(4)]
    assert exit_probability(m, seqs) == pytest.approx(1 / 5, rel=0.25)


def test_alignment_counts_like_hresults():
    assert align("abc", "abc") == (3, 0, 0, 0)
    assert align("abc", "axc") == (2, 1, 0, 0)
    assert align("abc", "ac") == (2, 0, 1, 0)
    assert align("abc", "abxc") == (3, 0, 0, 1)
    assert align([], ["a"]) == (0, 0, 0, 1)
    assert symbol_accuracy("abcd", "abxcd") == pytest.approx(0.75)
    assert symbol_accuracy("", "") == 1.0


def test_streaming_is_much_faster_than_real_time():
    rng = np.random.default_rng(6)
    X, _ = make_stream(rng, list("abcabc"))
    sp = spotter()
    t0 = time.perf_counter()
    for x in X:
        sp.push(x)
    per_frame = (time.perf_counter() - t0) / len(X)
    assert 1.0 / per_frame > 20 * 60  # loose on a shared CI core; the bench measures >= 100x
