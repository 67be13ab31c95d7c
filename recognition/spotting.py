"""Streaming word spotting with a token-passing decoder, as HTK's HVite does it for the paper's
gesture recogniser (§3.1: "we implemented a word spotting technique using the Hidden Markov
Model Toolkit"; §4.1).

The recognition network is a loop: from a null node, a token may enter any keyword (gesture)
model or the filler (garbage) model; at a model's exit it returns to the null node and may enter
the next. Every model is a `cye.recognition.hmm.HMM` (left-right gesture models, an ergodic or
one-state filler). Frame by frame (Young, Russell & Thornton's token passing, 1989):

1. ``log b_j(o_t)`` for every state of every model (all Gaussians at once, numpy), floored at
   ``frame_floor`` nats below the best state of that frame (the "underflow -> epsilon" floor of
   the paper's Fig. 4, which keeps one glitched frame from wiping out the right path); a missing
   frame (NaN) is marginalised out (``log b = 0`` everywhere).
2. Each state keeps its best incoming token (Viterbi): from its predecessors inside the model or,
   for entry states, from the null node, which carries the best exit token of the previous frame
   plus the model's entry log-probability and, for keywords, the insertion penalty (HVite's
   ``-p``).
3. Scores are normalised by their maximum each frame; tokens more than ``beam`` below it are
   pruned.
4. When a token leaves a model, a word-link record (model, first and last frame, score, previous
   record) is made; tokens carry the record of the word before the one they are in. A record is
   *final* once every surviving token descends from it (partial traceback: no future frame can
   change it); the keyword records on the final path are then emitted, in order, once each.
5. Early commitment (``commit_margin``; off by default). Partial traceback waits until every
   rival of a finished word has left the beam, which with a wide beam is long after the evidence
   has decided: after a glove Grasp, the best token's lead over the tokens that do not accept
   "the grasp ended here" grows by ~30 nats a frame, yet they stay inside the 500-nat beam for
   0.1-0.4 s. So a keyword of ``commit_labels`` (default: every keyword) is also committed once
   every token within ``commit_margin`` nats of the best (the null node included) agrees on it:
   (a) they all descend from its record, or (b) they all descend from records of that keyword
   that start on the same frame (they differ only in the frame it ended; the best token's is
   reported, and the path may later settle on a neighbouring end, which is not reported
   again). The tokens that disagree, all more than the margin behind, are pruned there and
   then (a narrower beam, applied once, to that one decision), so the committed word is on
   every surviving path: it is emitted at once and never retracted, the words after it are
   decided as before, and streaming still equals offline decoding. What it can cost: a rival
   more than ``commit_margin`` behind that would have recovered (a likelihood ratio of
   ``e^-margin``). A word is committed only once the best token has left its model (its end
   is known).

Each detection carries a confidence: the segment is rescored by every model (forward algorithm
on the stored emission scores), and the confidence is the softmax over models of their per-frame
average log-likelihoods, taken at the detected label; detections below ``threshold`` are
dropped. The confidence only ranks the models against each other; whether the segment moves
the way its model does is the *motion misfit*: along the detected model's Viterbi path
through the segment, the mean over frames of each checked feature's squared standardised
deviation from its state's mean (the state's mixture matched by one Gaussian), and the
largest of these over the features. Detections above ``max_misfit`` are dropped too.
`align` counts substitutions, deletions and insertions against a reference (HTK's HResults),
for the symbol accuracy ``1 - (S + D + I) / N``.

Bad input: a frame of the wrong shape raises ValueError and changes nothing; NaN/inf frames are
missing frames (see 1.); scores never become NaN (if every token ever dies the decoder restarts
from the null node and counts it in ``n_restarts``). `flush` ends a stream: it closes the best
token's word and returns what was pending (use it when a glove stops sending).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from cye.recognition.hmm.inference import viterbi
from cye.recognition.hmm.model import HMM

__all__ = ["Detection", "WordSpotter", "align", "exit_probability", "expected_frames",
           "symbol_accuracy"]

_NEG = -np.inf
_HUGE = 1e100


@dataclass(frozen=True)
class Detection:
    """A spotted keyword: frames ``start``..``end`` (inclusive, counted from the stream's
    start), their time stamps, the confidence in (0, 1], the path's log score of the word and
    its motion misfit (`WordSpotter`, ``max_misfit``; 0 when the spotter checks none)."""

    label: str
    start: int
    end: int
    start_time: float
    end_time: float
    confidence: float
    log_score: float
    misfit: float = 0.0


def exit_probability(model: HMM, sequences: Sequence[np.ndarray]) -> float:
    """Probability of leaving a left-right model from its last state, ``1 / d`` with ``d``
    the mean number of frames the Viterbi alignments of ``sequences`` spend there (a trained
    model without an exit state keeps its last state forever; HTK's models carry this
    probability on the transition to their non-emitting exit state)."""
    from cye.recognition.hmm.runtime import num_threads

    K = model.n_states
    with torch.no_grad(), num_threads(1):
        paths, _ = model.viterbi([torch.as_tensor(s, dtype=model.dtype) for s in sequences])
    counts = (paths == K - 1).sum(1).double()
    counts = counts[counts > 0]
    d = float(counts.mean()) if counts.numel() else 1.0
    return float(min(1.0, 1.0 / max(d, 1.0)))


def expected_frames(model: HMM, exit_prob: float) -> float:
    """Mean number of frames a token spends in ``model`` from entering it to leaving it, as the
    spotter's network runs it (exit with probability ``exit_prob`` from a left-right model's
    last state, from every state of an ergodic one): the expected time to absorption of the
    Markov chain, ``pi^T (I - Q)^-1 1`` with ``Q`` the transitions that stay inside."""
    if not 0.0 < exit_prob <= 1.0:
        raise ValueError(f"exit_prob must be in (0, 1], got {exit_prob!r}")
    A = model.transmat.detach().cpu().double().numpy()
    pi = model.startprob.detach().cpu().double().numpy()
    K = A.shape[0]
    exits = np.ones(K, dtype=bool)
    if model.topology.kind == "left-right":
        exits[:] = False
        exits[K - 1] = True
    Q = A * np.where(exits, 1.0 - exit_prob, 1.0)[:, None]
    return float(pi @ np.linalg.solve(np.eye(K) - Q, np.ones(K)))


class _Gaussians:
    """All Gaussians of all states, grouped by mixture size, scored per frame."""

    def __init__(self, models: Sequence[HMM], offsets: Sequence[int], n_states: int) -> None:
        self.S = n_states
        groups: dict[tuple[int, str], list[tuple[int, HMM, int]]] = {}
        for m, off in zip(models, offsets, strict=True):
            em = m.emission
            groups.setdefault((em.n_mix, em.covariance_type), []).append((off, m, em.n_states))
        self.groups = []
        for (M, cov), items in groups.items():
            idx, mus, precs, logc, logw = [], [], [], [], []
            for off, m, K in items:
                em = m.emission
                mu = em.means.detach().cpu().double().numpy()  # (K, M, D)
                c = em.covars.detach().cpu().double().numpy()
                w = em.weights.detach().cpu().double().numpy()  # (K, M)
                D = mu.shape[-1]
                idx.extend(range(off, off + K))
                mus.append(mu)
                logw.append(np.log(np.maximum(w, 1e-300)))
                if cov == "diag":
                    precs.append(1.0 / c)
                    logc.append(-0.5 * (D * math.log(2 * math.pi) + np.log(c).sum(-1)))
                else:
                    L = np.linalg.cholesky(c)
                    Linv = np.linalg.inv(L)  # (K, M, D, D)
                    precs.append(Linv)
                    logdet = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(-1)
                    logc.append(-0.5 * (D * math.log(2 * math.pi) + logdet))
            mu = np.concatenate(mus)
            K_all = mu.shape[0]
            D = mu.shape[-1]
            g = {"idx": np.array(idx), "M": M, "cov": cov, "K": K_all}
            prec = np.concatenate(precs)
            if cov == "diag":
                P = prec.reshape(K_all * M, D)
                Q = (prec * mu).reshape(K_all * M, D)
                c0 = (np.concatenate(logc) + np.concatenate(logw)).reshape(-1)
                c0 = c0 - 0.5 * (prec * mu * mu).sum(-1).reshape(-1)
                g.update(P=P, Q2=2.0 * Q, c=c0)
            else:
                Linv = prec.reshape(K_all * M, D, D)
                g.update(Linv=Linv, b=np.einsum("gij,gj->gi", Linv, mu.reshape(-1, D)),
                         c=(np.concatenate(logc) + np.concatenate(logw)).reshape(-1))
            self.groups.append(g)
        self.D = int(models[0].n_features)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = np.empty(self.S)
        for g in self.groups:
            if g["cov"] == "diag":
                lp = g["c"] - 0.5 * (g["P"] @ (x * x) - g["Q2"] @ x)
            else:
                y = g["Linv"] @ x - g["b"]
                lp = g["c"] - 0.5 * np.einsum("gi,gi->g", y, y)
            M = g["M"]
            if M == 1:
                out[g["idx"]] = lp
            else:
                lp = lp.reshape(g["K"], M)
                mx = lp.max(1)
                out[g["idx"]] = mx + np.log(np.exp(lp - mx[:, None]).sum(1))
        return out


def _state_moments(model: HMM, dims: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per state the mean and variance (K, len(dims)) of its emission density on ``dims``
    (a mixture matched by one Gaussian: its mean and total variance)."""
    em = model.emission
    w = em.weights.detach().cpu().double().numpy()[..., None]  # (K, M, 1)
    mu = em.means.detach().cpu().double().numpy()[..., dims]  # (K, M, d)
    var = em.diag_covars().detach().cpu().double().numpy()[..., dims]
    mean = (w * mu).sum(1)
    total = (w * (var + mu * mu)).sum(1) - mean * mean
    return mean, np.maximum(total, 1e-12)


class WordSpotter:
    """Frame-synchronous keyword spotter over a loop of keyword HMMs and filler HMMs.

    Args:
        keywords: label -> left-right `HMM` (e.g. `HMMClassifier.models_`).
        fillers: label -> filler `HMM` (its detections are not emitted).
        exit_prob: per label (or one value for all) the probability of leaving a model from an
            exit state: a left-right model's last state; every state of an ergodic model.
        insertion_penalty: log-probability (<= 0) added when a token enters a keyword model
            (more negative: fewer insertions, more deletions).
        filler_penalty: the same for entering a filler model.
        beam: tokens more than this many nats below the best are pruned.
        threshold: detections whose confidence is below it are not emitted.
        frame_floor: per-frame floor of ``log b`` below the frame's best state (nats).
        check_every: frames between checks for final records (1 = lowest latency); with
            ``commit_margin``, every frame while a word of ``commit_labels`` may be committed.
        min_frames: keyword detections shorter than this many frames are dropped: one number
            for every keyword, or label -> frames (keywords not named get 1). Duration bounds
            reject the short fragments of a keyword model that an unknown gesture's nearest
            model fits (`cye.recognition.gestures`, "Rejection").
        rate: frames per second (for time stamps when `push` gets none).
        history: frames of emission scores and time stamps kept for rescoring (a detection
            longer than this is rescored on its last ``history`` frames).
        commit_margin: early commitment (module docstring, 5.): a keyword is final once every
            token within this many nats of the best agrees on it; None (default): only when
            every surviving token does.
        commit_labels: the keywords whose detection may be committed early (None: all);
            only used with ``commit_margin``.
        max_misfit: keyword detections whose motion misfit (module docstring) exceeds this
            are dropped; None (default): no check.
        misfit_features: indices of the features the misfit checks (default: all).
    """

    def __init__(
        self,
        keywords: Mapping[str, HMM],
        fillers: Mapping[str, HMM],
        *,
        exit_prob: Mapping[str, float] | float = 0.1,
        insertion_penalty: float = 0.0,
        filler_penalty: float = 0.0,
        beam: float = 500.0,
        threshold: float = 0.0,
        frame_floor: float = 500.0,
        check_every: int = 1,
        min_frames: int | Mapping[str, int] = 1,
        rate: float = 60.0,
        history: int = 1200,
        commit_margin: float | None = None,
        commit_labels: Collection[str] | None = None,
        max_misfit: float | None = None,
        misfit_features: Sequence[int] | None = None,
    ) -> None:
        if not keywords:
            raise ValueError("need at least one keyword model")
        if not fillers:
            raise ValueError("need at least one filler model")
        overlap = set(keywords) & set(fillers)
        if overlap:
            raise ValueError(f"labels used for both keywords and fillers: {sorted(overlap)}")
        for name, v in (("beam", beam), ("frame_floor", frame_floor), ("rate", rate)):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        for name, v in (("insertion_penalty", insertion_penalty),
                        ("filler_penalty", filler_penalty)):
            if not (isinstance(v, int | float) and math.isfinite(v) and v <= 0):
                raise ValueError(f"{name} must be a finite log-probability <= 0, got {v!r}")
        if not (0.0 <= threshold <= 1.0):
            raise ValueError(f"threshold must be in [0, 1], got {threshold!r}")
        if int(check_every) < 1 or int(history) < 2:
            raise ValueError("check_every must be >= 1, history >= 2")
        per_label = dict(min_frames) if isinstance(min_frames, Mapping) else dict.fromkeys(
            keywords, min_frames)
        unknown_labels = sorted(set(per_label) - set(keywords))
        if unknown_labels:
            raise ValueError(f"min_frames names labels that are not keywords: {unknown_labels}")
        for label, v in per_label.items():
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"min_frames of {label!r} must be an integer >= 1, got {v!r}")
        if commit_margin is not None and not (
                isinstance(commit_margin, int | float) and math.isfinite(commit_margin)
                and 0 < commit_margin <= beam):
            raise ValueError(f"commit_margin must be a number in (0, beam], got {commit_margin!r}")
        if commit_labels is not None:
            if isinstance(commit_labels, str):
                raise ValueError("commit_labels must be a collection of keyword labels")
            unknown = sorted(set(commit_labels) - set(keywords))
            if unknown:
                raise ValueError(f"commit_labels {unknown} are not keywords")
        if max_misfit is not None and not (
                isinstance(max_misfit, int | float) and not isinstance(max_misfit, bool)
                and math.isfinite(max_misfit) and max_misfit > 0):
            raise ValueError(f"max_misfit must be a finite number > 0 or None, got "
                             f"{max_misfit!r}")
        self.labels = [*keywords, *fillers]
        self.keyword_labels = list(keywords)
        models = [*keywords.values(), *fillers.values()]
        D = models[0].n_features
        if any(m.n_features != D for m in models):
            raise ValueError("all models must have the same feature dimension")
        self.n_features = int(D)
        dims = np.arange(D) if misfit_features is None else np.asarray(misfit_features)
        if (dims.ndim != 1 or dims.size == 0 or dims.dtype.kind not in "iu"
                or dims.min() < 0 or dims.max() >= D or len(set(dims.tolist())) != dims.size):
            raise ValueError(f"misfit_features must be distinct feature indices in [0, {D}), "
                             f"got {misfit_features!r}")
        self.max_misfit = None if max_misfit is None else float(max_misfit)
        self.misfit_features = dims.astype(np.int64)
        self.insertion_penalty = float(insertion_penalty)
        self.filler_penalty = float(filler_penalty)
        self.beam = float(beam)
        self.threshold = float(threshold)
        self.frame_floor = float(frame_floor)
        self.check_every = int(check_every)
        self.min_frames = {k: int(per_label.get(k, 1)) for k in keywords}
        self._min_len = np.array([self.min_frames.get(lab, 1) for lab in [*keywords, *fillers]])
        self.rate = float(rate)
        self.history = int(history)
        self.commit_margin = None if commit_margin is None else float(commit_margin)
        self.commit_labels = list(keywords) if commit_labels is None else list(commit_labels)
        self._commit_k = {self.labels.index(c) for c in self.commit_labels}
        self._build(models, exit_prob)
        self.reset()

    # ------------------------------------------------------------------ network
    def _build(self, models: list[HMM], exit_prob: Mapping[str, float] | float) -> None:
        offsets, S = [], 0
        for m in models:
            offsets.append(S)
            S += m.n_states
        self.S = S
        self.n_keywords = len(self.keyword_labels)
        model_of = np.empty(S, dtype=np.int64)
        exit_lp = np.full(S, _NEG)
        preds: list[list[tuple[int, float]]] = [[] for _ in range(S)]
        log_inner: list[np.ndarray] = []  # per model, (K, K) log transitions inside it
        inner: list[list[tuple[int, float]]] = [[] for _ in range(S)]
        entry_lp = np.full(S, _NEG)  # log pi (no penalty), for rescoring
        for k, (m, off) in enumerate(zip(models, offsets, strict=True)):
            label = self.labels[k]
            K = m.n_states
            model_of[off : off + K] = k
            e = exit_prob if isinstance(exit_prob, int | float) else exit_prob.get(label, 0.1)
            e = float(e)
            if not (0.0 < e <= 1.0):
                raise ValueError(f"exit probability of {label!r} must be in (0, 1], got {e}")
            A = m.transmat.detach().cpu().double().numpy()
            pi = m.startprob.detach().cpu().double().numpy()
            if m.topology.kind == "left-right":
                exits = np.zeros(K, dtype=bool)
                exits[K - 1] = True
            else:
                exits = np.ones(K, dtype=bool)
            keep = np.where(exits, 1.0 - e, 1.0)
            if e >= 1.0:
                keep = np.where(exits, 1e-300, 1.0)
            A = A * keep[:, None]
            with np.errstate(divide="ignore"):
                log_inner.append(np.log(A))
            exit_lp[off : off + K] = np.where(exits, math.log(e), _NEG)
            pen = self.insertion_penalty if k < self.n_keywords else self.filler_penalty
            for j in range(K):
                for i in range(K):
                    if A[i, j] > 0:
                        preds[off + j].append((off + i, math.log(A[i, j])))
                        inner[off + j].append((off + i, math.log(A[i, j])))
                if pi[j] > 0:
                    preds[off + j].append((S, math.log(pi[j]) + pen))  # from the null node
                    entry_lp[off + j] = math.log(pi[j])
        self.model_of = model_of
        self.exit_lp = exit_lp
        self.entry_lp = entry_lp
        self.offsets = np.array([*offsets, S])

        def table(lists: list[list[tuple[int, float]]]) -> tuple[np.ndarray, np.ndarray]:
            P = max(1, max(len(p) for p in lists))
            idx = np.full((S, P), S + 1, dtype=np.int64)  # S + 1: a dead slot
            lp = np.full((S, P), _NEG)
            for j, p in enumerate(lists):
                for q, (i, v) in enumerate(p):
                    idx[j, q], lp[j, q] = i, v
            return idx, lp

        self._pred_idx, self._pred_lp = table(preds)
        self._inner_idx, self._inner_lp = table(inner)
        self._rows = np.arange(S)
        self._gauss = _Gaussians(models, offsets, S)
        self._log_inner = log_inner
        self._moments = [_state_moments(m, self.misfit_features)
                         for m in models[: self.n_keywords]]

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Start a new stream (pending detections are discarded; see `flush`)."""
        S = self.S
        self._delta = np.full(S, _NEG)
        self._start = np.zeros(S, dtype=np.int64)
        self._hist = np.zeros(S, dtype=np.int64)
        self._ext = np.full(S + 2, _NEG)
        self._start_ext = np.zeros(S + 2, dtype=np.int64)
        self._hist_ext = np.zeros(S + 2, dtype=np.int64)
        self._loop = 0.0  # the null node's score for the next frame
        self._loop_hist = 0
        # word-link records: id -> (model, first frame, last frame, absolute score, prev id)
        self._records: dict[int, tuple[int, int, int, float, int]] = {0: (-1, -1, -1, 0.0, 0)}
        self._next_id = 1
        self._final = 0  # the newest final record
        self._offset = 0.0  # sum of the per-frame normalisers
        self.t = 0  # frames seen
        self._logb = np.zeros((self.history, S))
        self._obs = np.full((self.history, len(self.misfit_features)), np.nan)
        self._times = np.zeros(self.history)
        self.n_missing = 0
        self.n_restarts = 0
        self.n_commits = 0
        self._last_commit_rec = 0  # the newest record of a `commit_labels` keyword
        self._skip: tuple[int, int] | None = None  # (record, keyword) emitted by a commit

    @property
    def n_frames(self) -> int:
        """Frames pushed since the last reset."""
        return self.t

    def _time(self, frame: int) -> float:
        if self.t - frame <= self.history and frame >= 0:
            return float(self._times[frame % self.history])
        return frame / self.rate

    # ------------------------------------------------------------------ decoding
    def push(self, x: np.ndarray | None, t: float | None = None) -> list[Detection]:
        """Decode one frame (D,) (None or NaN values: a missing frame) at time ``t`` (s;
        default ``frame / rate``); return the detections that became final."""
        if x is None:
            obs = None
        else:
            obs = np.asarray(x, dtype=np.float64)
            if obs.shape != (self.n_features,):
                raise ValueError(f"a frame must have shape ({self.n_features},), got {obs.shape}")
            if not np.abs(obs).max() < _HUGE:  # NaN, inf or absurd: a missing frame
                obs = None
        if t is not None and not math.isfinite(float(t)):
            raise ValueError(f"time stamp must be finite, got {t}")
        slot = self.t % self.history
        if obs is None:
            logb = np.zeros(self.S)
            self.n_missing += 1
            self._obs[slot] = np.nan
        else:
            logb = self._gauss(obs)
            best = logb.max()
            if not math.isfinite(best):  # overflow on absurd input: treat as missing
                logb = np.zeros(self.S)
                self.n_missing += 1
                self._obs[slot] = np.nan
            else:
                np.maximum(logb, best - self.frame_floor, out=logb)
                self._obs[slot] = obs[self.misfit_features]
        return self._step(logb, t)

    def _step(self, logb: np.ndarray, t: float | None) -> list[Detection]:
        S, n = self.S, self.t
        slot = n % self.history
        self._logb[slot] = logb
        self._times[slot] = float(t) if t is not None else n / self.rate
        ext, sext, hext = self._ext, self._start_ext, self._hist_ext
        ext[:S] = self._delta
        ext[S] = self._loop
        sext[:S] = self._start
        sext[S] = n
        hext[:S] = self._hist
        hext[S] = self._loop_hist
        cand = ext[self._pred_idx] + self._pred_lp
        arg = cand.argmax(1)
        src = self._pred_idx[self._rows, arg]
        delta = cand[self._rows, arg] + logb
        self._start = sext[src]
        self._hist = hext[src]
        top = delta.max()
        if not math.isfinite(top):  # cannot happen with finite emissions; recover anyway
            self.n_restarts += 1
            self._delta = np.full(S, _NEG)
            self._loop, self._loop_hist = 0.0, self._final
            self._skip = None
            self.t += 1
            return []
        delta -= top
        self._offset += top
        delta[delta < -self.beam] = _NEG
        self._delta = delta
        ex = delta + self.exit_lp
        i = int(ex.argmax())
        if math.isfinite(ex[i]):
            rid = self._next_id
            self._next_id += 1
            k = int(self.model_of[i])
            self._records[rid] = (k, int(self._start[i]), n, float(ex[i] + self._offset),
                                  int(self._hist[i]))
            self._loop, self._loop_hist = float(ex[i]), rid
            if k in self._commit_k:
                self._last_commit_rec = rid
        else:
            self._loop, self._loop_hist = _NEG, self._final
        self.t = n + 1
        # between checks, only a word that may be committed early (made since the last final
        # record) is worth a look every frame
        if self.t % self.check_every and not (
                self.commit_margin is not None and self._last_commit_rec > self._final):
            return []
        return self._finalise()

    def _common_ancestor(self, floor: float = _NEG) -> int:
        """The newest record every token scoring above ``floor`` descends from."""
        alive = self._delta > floor
        ids = set(np.unique(self._hist[alive]).tolist())
        if self._loop > floor:
            ids.add(self._loop_hist)
        recs = self._records
        while len(ids) > 1:
            m = max(ids)
            ids.discard(m)
            ids.add(recs[m][4])
        return ids.pop() if ids else self._final

    def _finalise(self) -> list[Detection]:
        anc, early = self._common_ancestor(), 0
        if self.commit_margin is not None and self._last_commit_rec > anc:
            anc, early = self._commit(anc)
        out = self._emit_chain(anc)
        if early:
            k, a, b, score, prev = self._records[early]
            det = self._detection(k, a, b, score - self._records[prev][3])
            if self._accepts(det):
                out.append(det)
            self._skip = (prev, k)
        if self.t % 60 == 0:
            self._collect()
        return out

    def _commit(self, anc: int) -> tuple[int, int]:
        """Early commitment (module docstring, 5.): (the record to make final, ``anc`` or a
        newer one; a keyword record after it to emit now, or 0). Prunes the tokens that
        disagree with the committed word."""
        top = max(float(self._delta.max()), self._loop)
        floor = top - self.commit_margin - 1e-9
        near = self._common_ancestor(floor)
        recs = self._records
        r = near
        while r > anc:  # the stretch that would become final: the newest commit keyword in it
            if self._committable(r) and (recs[r][4], recs[r][0]) != self._skip:
                self._prune(lambda h, r=r: self._descends(h, r))
                self.n_commits += 1
                return r, 0
            r = recs[r][4]
        # do the tokens near the best differ only in where one keyword (after `near`) ended?
        alive = self._delta > floor
        hists = set(np.unique(self._hist[alive]).tolist())
        if self._loop > floor:
            hists.add(self._loop_hist)
        child = {h: self._child_of(h, near) for h in hists}
        kids = set(child.values())
        if 0 in kids or len({recs[c][0] for c in kids}) != 1 or \
                not self._committable(next(iter(kids))):
            return anc, 0
        k = recs[next(iter(kids))][0]
        if self._skip == (near, k):  # committed already
            return anc, 0
        best = int(self._delta.argmax())
        early = child[self._loop_hist if self._loop >= self._delta[best]
                      else int(self._hist[best])]
        self._prune(lambda h: (c := self._child_of(h, near)) > 0 and recs[c][0] == k)
        self.n_commits += 1
        return near, early

    def _committable(self, rid: int) -> bool:
        k, a, b = self._records[rid][:3]
        return k in self._commit_k and b - a + 1 >= self._min_len[k]

    def _descends(self, rid: int, anc: int) -> bool:
        recs = self._records
        while rid > anc:
            rid = recs[rid][4]
        return rid == anc

    def _child_of(self, rid: int, anc: int) -> int:
        """The record on ``rid``'s path whose predecessor is ``anc``; 0 if there is none
        (``rid`` is ``anc``: that token is still inside the word after ``anc``; or ``rid``
        does not descend from ``anc``)."""
        recs = self._records
        while rid > anc and recs[rid][4] != anc:
            rid = recs[rid][4]
        return rid if rid > anc else 0

    def _prune(self, keep: Callable[[int], bool]) -> None:
        """Prune every token (and the null node) whose history record fails ``keep``."""
        alive = np.flatnonzero(np.isfinite(self._delta))
        hist = self._hist[alive]
        ok = {h: keep(h) for h in np.unique(hist).tolist()}
        self._delta[alive[~np.array([ok[h] for h in hist.tolist()], dtype=bool)]] = _NEG
        if not (math.isfinite(self._loop) and keep(self._loop_hist)):
            self._loop, self._loop_hist = _NEG, self._final

    def _emit_chain(self, rid: int) -> list[Detection]:
        if rid == self._final:
            return []
        chain = []
        recs = self._records
        r = rid
        while r != self._final and r != 0:
            chain.append(r)
            r = recs[r][4]
        self._final = rid
        out = []
        for r in reversed(chain):
            k, a, b, score, prev = recs[r]
            if (prev, k) == self._skip:  # committed early (see `_commit`): already emitted
                self._skip = None
                continue
            if k < self.n_keywords and b - a + 1 >= self._min_len[k]:
                det = self._detection(k, a, b, score - recs[prev][3])
                if self._accepts(det):
                    out.append(det)
        return out

    def _collect(self) -> None:
        """Drop word-link records that no token can reach any more."""
        keep = {self._final, 0}
        recs = self._records
        roots = set(np.unique(self._hist[np.isfinite(self._delta)]).tolist())
        if math.isfinite(self._loop):
            roots.add(self._loop_hist)
        for r in roots:
            while r not in keep:
                keep.add(r)
                r = recs[r][4]
        self._records = {r: recs[r] for r in keep}

    def _detection(self, k: int, a: int, b: int, score: float) -> Detection:
        conf = self._confidence(k, a, b)
        # the Viterbi alignment only for what the confidence keeps: the rest is dropped anyway
        checked = self.max_misfit is not None and conf >= self.threshold
        misfit = self._misfit(k, a, b) if checked else 0.0
        return Detection(self.labels[k], a, b, self._time(a), self._time(b), conf, score,
                         misfit)

    def _accepts(self, det: Detection) -> bool:
        return det.confidence >= self.threshold and (
            self.max_misfit is None or det.misfit <= self.max_misfit)

    def _misfit(self, k: int, a: int, b: int) -> float:
        """Motion misfit (module docstring) of keyword k on frames a..b: Viterbi through the
        model on the stored emission scores, then per checked feature the mean over the
        segment's frames of ``(x - mu)^2 / var`` of the path's states; the largest."""
        a = max(a, self.t - self.history)
        n = b - a + 1
        if n <= 0:
            return 0.0
        rows = np.arange(a, b + 1) % self.history
        off, end = int(self.offsets[k]), int(self.offsets[k + 1])
        logb = self._logb[rows, off:end].copy()
        logb[-1] += self.exit_lp[off:end]  # the word ends here: it leaves the model
        paths, _ = viterbi(torch.from_numpy(logb)[None], torch.from_numpy(self.entry_lp[off:end]),
                           torch.from_numpy(self._log_inner[k]), torch.tensor([n]))
        path = paths[0].numpy()
        X = self._obs[rows]
        ok = np.isfinite(X).all(1)
        if not ok.any():
            return 0.0
        mu, var = self._moments[k]
        z2 = (X[ok] - mu[path[ok]]) ** 2 / var[path[ok]]
        return float(z2.mean(0).max())

    def _confidence(self, k: int, a: int, b: int) -> float:
        """Softmax over models of per-frame log-likelihoods of frames a..b (forward algorithm
        on the stored emission scores), at model k."""
        a = max(a, self.t - self.history)
        n = b - a + 1
        if n <= 0:
            return 1.0
        rows = np.arange(a, b + 1) % self.history
        logb = self._logb[rows]
        S = self.S
        alpha = np.full(S + 2, _NEG)
        alpha[:S] = self.entry_lp + logb[0]
        for f in range(1, n):
            c = alpha[self._inner_idx] + self._inner_lp
            mx = c.max(1)
            safe = np.where(np.isfinite(mx), mx, 0.0)
            with np.errstate(divide="ignore"):
                alpha[:S] = safe + np.log(np.exp(c - safe[:, None]).sum(1)) + logb[f]
            alpha[:S][~np.isfinite(mx)] = _NEG
            top = alpha[:S].max()
            if math.isfinite(top):
                alpha[:S] -= top  # a common shift: cancels in the softmax below
        fin = alpha[:S] + self.exit_lp
        ll = np.full(len(self.labels), _NEG)
        for j in range(len(self.labels)):
            seg = fin[self.offsets[j] : self.offsets[j + 1]]
            m = seg.max()
            if math.isfinite(m):
                ll[j] = m + math.log(np.exp(seg - m).sum())
        if not math.isfinite(ll[k]):
            return 0.0
        z = ll / n
        z = z - z[np.isfinite(z)].max()
        p = np.exp(z)
        return float(np.clip(p[k] / p.sum(), 0.0, 1.0))

    def push_many(self, X: np.ndarray, t: np.ndarray | None = None) -> list[Detection]:
        """`push` every row of X (T, D) (time stamps ``t`` (T,) optional)."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise ValueError(f"X must have shape (T, {self.n_features}), got {X.shape}")
        out = []
        for i in range(X.shape[0]):
            out.extend(self.push(X[i], None if t is None else float(t[i])))
        return out

    def flush(self) -> list[Detection]:
        """End the stream: close the best token's current word, return every detection still
        pending, and reset."""
        out: list[Detection] = []
        if self.t > 0:
            ex = self._delta + self.exit_lp
            i = int(ex.argmax())
            if not math.isfinite(ex[i]):
                i = int(self._delta.argmax())
            if math.isfinite(self._delta[i]):
                rid = self._next_id
                self._next_id += 1
                self._records[rid] = (int(self.model_of[i]), int(self._start[i]), self.t - 1,
                                      float(self._delta[i] + self._offset), int(self._hist[i]))
                out = self._emit_chain(rid)
        counts = self.n_restarts, self.n_missing, self.n_commits
        self.reset()
        self.n_restarts, self.n_missing, self.n_commits = counts
        return out

    def decode(self, X: np.ndarray, t: np.ndarray | None = None) -> list[Detection]:
        """All detections of a whole stream X (T, D): reset, push every frame, flush."""
        self.reset()
        out = self.push_many(X, t)
        out.extend(self.flush())
        return out


# ---------------------------------------------------------------------------- scoring
def align(reference: Sequence[str], hypothesis: Sequence[str]) -> tuple[int, int, int, int]:
    """Minimum-edit alignment of two label sequences (HTK's HResults, unit costs): returns
    (hits, substitutions, deletions, insertions)."""
    ref, hyp = list(reference), list(hypothesis)
    R, H = len(ref), len(hyp)
    cost = np.zeros((R + 1, H + 1), dtype=np.int64)
    cost[:, 0] = np.arange(R + 1)
    cost[0, :] = np.arange(H + 1)
    for i in range(1, R + 1):
        for j in range(1, H + 1):
            sub = cost[i - 1, j - 1] + (ref[i - 1] != hyp[j - 1])
            cost[i, j] = min(sub, cost[i - 1, j] + 1, cost[i, j - 1] + 1)
    i, j, hits, subs, dels, ins = R, H, 0, 0, 0, 0
    while i > 0 or j > 0:
        if i > 0 and j > 0 and cost[i, j] == cost[i - 1, j - 1] + (ref[i - 1] != hyp[j - 1]):
            if ref[i - 1] == hyp[j - 1]:
                hits += 1
            else:
                subs += 1
            i, j = i - 1, j - 1
        elif i > 0 and cost[i, j] == cost[i - 1, j] + 1:
            dels += 1
            i -= 1
        else:
            ins += 1
            j -= 1
    return hits, subs, dels, ins


def symbol_accuracy(reference: Sequence[str], hypothesis: Sequence[str]) -> float:
    """``1 - (S + D + I) / N`` (HTK's percent accuracy / 100); 1.0 for two empty sequences."""
    _, s, d, i = align(reference, hypothesis)
    n = len(reference)
    if n == 0:
        return 1.0 if not hypothesis else 0.0
    return 1.0 - (s + d + i) / n
