"""Compare gesture recognisers on the same splits (issue 3's "benchmark scripts comparing
recognizers").

    python bench/recognizers.py            # full run (~10-15 min on 2 cores)
    python bench/recognizers.py --quick    # a smaller run (~2-3 min)
    python bench/recognizers.py --rejection-only   # only (d), ~3 min
    python bench/recognizers.py --recordings DIR... [--held-out K] --skip-real --skip-speed
                                           # (a) on recorded sessions (docs/RECORDINGS.md:
                                           #  cye record, the console, a lab's own data)

Recognisers:
- ``hmm``: this package's torch HMMs (`cye.recognition.GestureRecognizer` on the gloves: one
  left-right HMM per gesture + a filler, streaming token-passing word spotting; plain
  `HMMClassifier` on the real data sets), without and with MLLR (supervised from <= 10
  gestures of the new user, 'diag' and 'full'; unsupervised from the recogniser's transcript);
- ``hmmlearn``: `hmmlearn.hmm.GMMHMM`, one per class, same states, left-right start;
- ``dtw``: 1-NN DTW with dtaidistance (C implementation; z-normalised series, as the UCR/UEA
  archive's baseline);
- ``gru``: a small causal torch GRU (64 units), a frame tagger on the gloves (its running
  outputs are its stream decisions) and a sequence classifier on the real data sets.

Tasks:
(a) the glove vocabulary of Table 1 (`cye.recognition.glove`): users held out from training;
    isolated gestures (ground-truth segments of the held-out users' streams) and continuous
    streams (symbol accuracy ``1 - (S + D + I) / N``, HTK's: negative when insertions
    outnumber the labelled symbols). Baselines without a decoder spot by
    classifying sliding windows (1 s, hop 1/6 s) into gestures or filler and merging runs.
    Point floor error and waive direction error of the recogniser's parameters.
(b) real recordings bundled with aeon: GunPoint, BasicMotions, PickupGestureWiimoteZ on their
    published train/test splits (loaded offline from the installed package). The HMM's number
    of states is chosen by 5-fold cross-validation on the training split.
(c) speed: the spotter's streaming rate against 60 Hz real time; batched scoring and one EM
    iteration of a GMM-HMM, this package against hmmlearn, frames/s on the same data.
(d) rejection (issue 14): false gesture symbols per minute per hand on idle motion (a minute of
    non-gesture movement per user) and on gestures outside the vocabulary (streams decoded by a
    recogniser trained like the measured one without two of the gestures), and the symbol
    accuracy on the vocabulary, on 12 test users drawn apart from training and calibration.
    The calibration rule (``RULE``) sets (threshold, min_duration, max_misfit) on 12
    calibration users (held out from training and test) from the vocabulary and idle motion
    alone: the duration and motion-misfit bounds each keep >= 99 % of the correct detections,
    the threshold is the most accurate one with <= 1 false symbol per minute per hand on idle
    motion. The bench compares the rule's setting with the recogniser's defaults, then
    measures the defaults (and, side by side, the threshold alone and the defaults without the
    misfit bound) on the test users with the evaluation's unknown gestures (turn,
    precision_grasp), which nothing else sees; for this bench's recogniser and the agent's
    default one (`cye.recognition.simulated.train_gesture_recognizer`). Goals: <= 1 false
    symbol per minute per hand, >= 97 % symbol accuracy. ``--rejection-only`` runs (d) alone
    on (a)'s default-users recogniser (~3 min).

Writes ``<out>/recognizers.md`` (tables) and ``<out>/recognizers.png`` (plot).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import torch

warnings.filterwarnings("ignore")
os.environ.setdefault("OMP_NUM_THREADS", "1")
logging.getLogger("hmmlearn").setLevel(logging.ERROR)

from tqdm import tqdm  # noqa: E402

from cye.recognition import GestureRecognizer, HMMClassifier  # noqa: E402
from cye.recognition.glove import (  # noqa: E402
    FILLER,
    GESTURES,
    HANDS,
    GestureEvent,
    generate_recording,
    sample_user,
)
from cye.recognition.hmm import HMM, GaussianMixtureEmission  # noqa: E402
from cye.recognition.hmm.runtime import num_threads  # noqa: E402
from cye.recognition.simulated import train_gesture_recognizer  # noqa: E402
from cye.recognition.spotting import align  # noqa: E402

ROWS: list[dict] = []


def row(task: str, method: str, acc: float | None, train_s: float | None,
        latency_us: float | None, note: str = "") -> None:
    ROWS.append({"task": task, "method": method, "acc": acc, "train_s": train_s,
                 "latency_us": latency_us, "note": note})
    a = "-" if acc is None else f"{100 * acc:6.2f} %"
    tr = "-" if train_s is None else f"{train_s:7.1f} s"
    la = "-" if latency_us is None else f"{latency_us:8.1f} us/frame"
    tqdm.write(f"  {task:28s} {method:26s} {a:>9s} {tr:>9s} {la:>17s} {note}")


# ============================================================================ glove data
def adaptation_script() -> list[GestureEvent]:
    """10 gestures: the vocabulary once with the right hand, a point, grasp and open with the
    left (points at known targets give the pointing correction)."""
    return [GestureEvent(g, "right") for g in GESTURES] + [
        GestureEvent("point", "left"), GestureEvent("grasp", "left"), GestureEvent("open",
                                                                                    "left")]


def make_glove_data(n_train: int, n_test: int, n_gestures: int, seed: int,
                    calibration_error: float = 1.0, variability: float = 1.0) -> dict:
    rng = np.random.default_rng(seed)
    users = [sample_user(rng, i, calibration_error=calibration_error, variability=variability)
             for i in range(n_train + n_test)]
    train = [generate_recording(u, n_gestures, rng) for u in users[:n_train] for _ in range(2)]
    test, adapt = [], []
    for u in users[n_train:]:
        adapt.append(generate_recording(u, adaptation_script(), rng))
        test.append(generate_recording(u, n_gestures, rng))
    return {"train": train, "test": test, "adapt": adapt}


def standardiser(X: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    F = np.concatenate(X)
    return F.mean(0), np.maximum(F.std(0), 1e-6)


def runs_to_symbols(labels: list[str], min_run: int) -> list[str]:
    out, prev, n = [], None, 0
    for lab in [*labels, None]:
        if lab == prev:
            n += 1
            continue
        if prev is not None and prev != FILLER and n >= min_run:
            out.append(prev)
        prev, n = lab, 1
    return out


def stream_acc(ref_recs: list, hyps: dict) -> float:
    N = E = 0
    for i, rec in enumerate(ref_recs):
        for h in HANDS:
            ref = [s.name for s in rec.gestures(h)]
            _, S, D, I = align(ref, hyps[(i, h)])
            N += len(ref)
            E += S + D + I
    return 1.0 - E / max(N, 1)


def windows(F: np.ndarray, win: int, hop: int) -> list[tuple[int, np.ndarray]]:
    return [(s, F[s : s + win]) for s in range(0, max(1, F.shape[0] - win + 1), hop)]


def window_training_set(rec_obj: GestureRecognizer, recs: list, win: int, hop: int,
                        rng: np.random.Generator, max_per_class: int) -> tuple[list, list]:
    """Sliding windows of the training streams labelled by their centre frame."""
    X, y = [], []
    for r in recs:
        for h in HANDS:
            F = rec_obj.features(r, h)
            lab = np.full(F.shape[0], FILLER, dtype=object)
            for s in r.gestures(h):
                lab[s.frames[0] : s.frames[1]] = s.name
            for s, w in windows(F, win, hop):
                X.append(w)
                y.append(lab[s + win // 2])
    y = np.array(y)
    keep = []
    for c in np.unique(y):
        idx = np.flatnonzero(y == c)
        keep.extend(rng.choice(idx, min(len(idx), max_per_class), replace=False))
    keep = np.sort(np.array(keep))
    return [X[i] for i in keep], list(y[keep])


# ============================================================================ baselines
class HmmlearnClassifier:
    """One hmmlearn GMMHMM per class, left-right start (zeros stay zero in EM).

    hmmlearn floors variances at an absolute ``min_covar``, so features are standardised
    first and floored at 1 % of the variance, as this package's toolkit floors them. A class
    model whose EM diverges to NaN is refitted with a 10x larger floor.
    """

    def __init__(self, n_states: int, n_mix: int = 1, n_iter: int = 10, left_right: bool = True
                 ) -> None:
        self.n_states, self.n_mix, self.n_iter, self.lr = n_states, n_mix, n_iter, left_right

    def _model(self, min_covar: float):  # noqa: ANN202
        from hmmlearn.hmm import GMMHMM

        K = self.n_states
        m = GMMHMM(n_components=K, n_mix=self.n_mix, covariance_type="diag", min_covar=min_covar,
                   n_iter=self.n_iter, random_state=0, startprob_prior=1.001,
                   transmat_prior=1.001,  # no all-zero rows for unvisited states
                   init_params="mcw" if self.lr else "stmcw", params="stmcw")
        if self.lr:
            A = np.eye(K) * 0.8 + np.eye(K, k=1) * 0.2
            A[-1, -1] = 1.0
            m.startprob_ = np.eye(K)[0]
            m.transmat_ = A
        return m

    def fit(self, X: list[np.ndarray], y: list) -> HmmlearnClassifier:
        y = np.asarray(y)
        self.mu_, self.sd_ = standardiser(X)
        X = [(x - self.mu_) / self.sd_ for x in X]
        self.classes_ = np.unique(y)
        self.models_ = []
        for c in self.classes_:
            seqs = [x for x, lab in zip(X, y, strict=True) if lab == c]
            for min_covar in (1e-2, 1e-1):  # 1e-2: the toolkit's floor (1 % of variance)
                m = self._model(min_covar)
                m.fit(np.concatenate(seqs), [len(s) for s in seqs])
                if np.isfinite(m.startprob_).all() and np.isfinite(m.means_).all():
                    break
            self.models_.append(m)
        return self

    def log_likelihoods(self, X: list[np.ndarray]) -> np.ndarray:
        out = np.full((len(X), len(self.models_)), -1e300)
        for j, m in enumerate(self.models_):
            for i, x in enumerate(X):
                try:
                    out[i, j] = m.score((x - self.mu_) / self.sd_)
                except ValueError:  # a degenerate model: it never wins
                    pass
        out[~np.isfinite(out)] = -1e300
        return out

    def predict(self, X: list[np.ndarray]) -> np.ndarray:
        return self.classes_[self.log_likelihoods(X).argmax(1)]


class DTW1NN:
    """1-NN under dependent multivariate DTW (dtaidistance), optional Sakoe-Chiba window."""

    def __init__(self, window: float | None = None) -> None:
        self.window = window

    def fit(self, X: list[np.ndarray], y: list) -> DTW1NN:
        self.X_ = [np.ascontiguousarray(x, dtype=np.double) for x in X]
        self.y_ = np.asarray(y)
        return self

    def distances(self, X: list[np.ndarray]) -> np.ndarray:
        from dtaidistance import dtw_ndim

        Q = [np.ascontiguousarray(x, dtype=np.double) for x in X]
        series = Q + self.X_
        n = len(Q)
        kw = {}
        if self.window is not None:
            L = max(len(s) for s in series)
            kw["window"] = max(2, int(self.window * L))
        D = dtw_ndim.distance_matrix_fast(series, block=((0, n), (n, len(series))),
                                          parallel=True, compact=False, **kw)
        return np.asarray(D)[:n, n:]

    def predict(self, X: list[np.ndarray]) -> np.ndarray:
        D = self.distances(X)
        D[~np.isfinite(D)] = np.inf
        return self.y_[D.argmin(1)]


class GRUNet(torch.nn.Module):
    def __init__(self, d_in: int, n_out: int, hidden: int = 64) -> None:
        super().__init__()
        self.gru = torch.nn.GRU(d_in, hidden, batch_first=True)
        self.out = torch.nn.Linear(hidden, n_out)

    def forward(self, x: torch.Tensor, h: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        y, h = self.gru(x, h)
        return self.out(y), h


def train_gru(seqs: list[np.ndarray], targets: list[np.ndarray], n_out: int, *, epochs: int,
              chunk: int | None, seed: int, framewise: bool, lr: float = 3e-3,
              weights: np.ndarray | None = None, desc: str = "gru") -> GRUNet:
    """Train on (T_i, D) sequences; framewise targets (T_i,) or one target per sequence (the
    output at the last frame). Chunks of ``chunk`` frames (framewise) are batched."""
    torch.manual_seed(seed)
    net = GRUNet(seqs[0].shape[1], n_out)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    w = None if weights is None else torch.as_tensor(weights, dtype=torch.float32)
    lossf = torch.nn.CrossEntropyLoss(weight=w)
    rng = np.random.default_rng(seed)
    if framewise:
        Xc, Yc = [], []
        for x, t in zip(seqs, targets, strict=True):
            for s in range(0, len(x) - chunk + 1, chunk // 2):
                Xc.append(x[s : s + chunk])
                Yc.append(t[s : s + chunk])
        Xall = torch.as_tensor(np.stack(Xc), dtype=torch.float32)
        Yall = torch.as_tensor(np.stack(Yc), dtype=torch.long)
    for _ in tqdm(range(epochs), desc=desc, leave=False):
        if framewise:
            perm = rng.permutation(len(Xall))
            for b in range(0, len(perm), 32):
                idx = perm[b : b + 32]
                logits, _ = net(Xall[idx])
                loss = lossf(logits.reshape(-1, n_out), Yall[idx].reshape(-1))
                opt.zero_grad()
                loss.backward()
                opt.step()
        else:
            perm = rng.permutation(len(seqs))
            for b in range(0, len(perm), 16):
                idx = perm[b : b + 16]
                L = [len(seqs[i]) for i in idx]
                xb = torch.nn.utils.rnn.pad_sequence(
                    [torch.as_tensor(seqs[i], dtype=torch.float32) for i in idx],
                    batch_first=True)
                logits, _ = net(xb)
                last = logits[torch.arange(len(idx)), torch.as_tensor(L) - 1]
                loss = lossf(last, torch.as_tensor([int(targets[i]) for i in idx]))
                opt.zero_grad()
                loss.backward()
                opt.step()
    return net


@torch.no_grad()
def gru_predict_last(net: GRUNet, seqs: list[np.ndarray]) -> np.ndarray:
    out = []
    for x in seqs:
        logits, _ = net(torch.as_tensor(x, dtype=torch.float32)[None])
        out.append(int(logits[0, -1].argmax()))
    return np.array(out)


@torch.no_grad()
def gru_step_latency(net: GRUNet, x: np.ndarray, n: int = 300) -> float:
    h = None
    xt = torch.as_tensor(x[:n], dtype=torch.float32)[None]
    t0 = time.perf_counter()
    for i in range(xt.shape[1]):
        _, h = net(xt[:, i : i + 1], h)
    return (time.perf_counter() - t0) / xt.shape[1] * 1e6


# ============================================================================ (a) gloves
def bench_gloves(args: argparse.Namespace, tag: str, calibration_error: float,
                 variability: float, baselines: bool, data: dict | None = None) -> dict:
    """Section (a) on the simulator's users, or on `data` (recorded sessions split by user)."""
    if data is None:
        cfg = (4, 2, 21) if args.quick else (8, 4, 28)
        tqdm.write(f"\n== (a) glove vocabulary [{tag}]: {cfg[0]} training users x 2 streams, "
                   f"{cfg[1]} held-out users, {cfg[2]} gestures per stream")
        data = make_glove_data(*cfg, seed=args.seed, calibration_error=calibration_error,
                               variability=variability)
    else:
        tqdm.write(f"\n== (a) glove vocabulary [{tag}]: {len(data['train'])} training "
                   f"sessions, {len(data['test'])} held-out sessions with their enrolment")
    train, test, adapt = data["train"], data["test"], data["adapt"]
    rec = GestureRecognizer(n_iter=5 if args.quick else 10)
    t0 = time.perf_counter()
    with num_threads(1):
        rec.fit(train)
    t_fit = time.perf_counter() - t0
    Xte, yte = rec.segments(test, include_filler=False)
    user_of = []
    for i, r in enumerate(test):
        for h in HANDS:
            user_of += [i] * len([s for s in r.segments if s.hand == h and s.name != FILLER])
    user_of = np.array(user_of)
    n_frames = sum(len(x) for x in Xte)

    # ---------------------------------------------------------------- ours: isolated
    t0 = time.perf_counter()
    with num_threads(1):
        pred = rec.classifier_.predict(Xte)
    lat = (time.perf_counter() - t0) / n_frames * 1e6
    row(f"glove {tag} isolated", "hmm (SI)", float(np.mean(pred == np.array(yte))), t_fit, lat)
    res: dict = {"tag": tag}
    # per user: SI and adapted, isolated and streams
    variants = {"SI": None, "MLLR diag": dict(kind="diag"), "MLLR full": dict(kind="full"),
                "MLLR diag unsup.": dict(kind="diag", supervised=False)}
    iso = {k: [] for k in variants}
    stream_hyp = {k: {} for k in variants}
    point_err = {"SI": [], "MLLR diag": []}
    waive_err = []
    t_adapt = []
    for i in tqdm(range(len(test)), desc=f"held-out users [{tag}]", leave=False):
        Xi = [x for x, u in zip(Xte, user_of, strict=True) if u == i]
        yi = np.array([c for c, u in zip(yte, user_of, strict=True) if u == i])
        for name, kw in variants.items():
            rec.reset_adaptation()
            if kw is not None:
                t0 = time.perf_counter()
                rec.adapt([adapt[i]], max_gestures=10, **kw)
                t_adapt.append(time.perf_counter() - t0)
            with num_threads(1):
                iso[name].append((rec.classifier_.predict(Xi) == yi).tolist())
            for h in HANDS:
                syms = rec.decode_features(h, test[i].t, rec.features(test[i], h),
                                           test[i].frames[h])
                stream_hyp[name][(i, h)] = [s.name for s in sorted(syms, key=lambda s: s.start)]
                if name in point_err:
                    for s in syms:
                        ref = [g for g in test[i].gestures(h) if g.name == s.name
                               and g.start < s.end and s.start < g.end]
                        if not ref:
                            continue
                        g = ref[0]
                        if s.name == "point" and "x" in s.params:
                            point_err[name].append(math.dist((s.params["x"], s.params["y"]),
                                                             (g.params["x"], g.params["y"])))
                        if s.name == "waive" and name == "SI" and "direction" in s.params:
                            waive_err.append(abs(math.degrees(math.remainder(
                                s.params["direction"] - g.params["direction"], 2 * math.pi))))
    rec.reset_adaptation()
    for name in variants:
        if name != "SI":
            row(f"glove {tag} isolated", f"hmm + {name}", float(np.mean(sum(iso[name], []))),
                None, None, "<= 10 adaptation gestures")
    # streaming latency of the full per-hand pipeline (features + spotter + parameters)
    st = rec.stream()
    frames = list(test[0].iter_frames())
    t0 = time.perf_counter()
    for t, left, right in frames:
        st.push(t, left, right)
    st.flush()
    lat_stream = (time.perf_counter() - t0) / (2 * len(frames)) * 1e6
    res["stream_us"] = lat_stream
    for name in variants:
        acc = stream_acc(test, stream_hyp[name])
        res[f"stream {name}"] = acc
        per_user = [stream_acc([test[i]], {(0, h): stream_hyp[name][(i, h)] for h in HANDS})
                    for i in range(len(test))]
        res[f"users {name}"] = per_user
        row(f"glove {tag} streams", "hmm spotter" + ("" if name == "SI" else f" + {name}"),
            acc, t_fit if name == "SI" else float(np.mean(t_adapt)),
            lat_stream, "per user " + " ".join(f"{100 * a:.0f}" for a in per_user))
    res["point_err"] = {k: float(np.median(v)) if v else float("nan")
                        for k, v in point_err.items()}
    res["waive_err"] = float(np.median(waive_err)) if waive_err else float("nan")
    tqdm.write(f"  point floor error (median): SI {res['point_err']['SI']:.3f} m, after "
               f"adaptation with pointing correction {res['point_err']['MLLR diag']:.3f} m; "
               f"waive direction error (median) {res['waive_err']:.1f} deg")
    if baselines:  # the default users' run: the rejection measurement too
        res["rejection"] = bench_rejection(args, rec, train)
    if not baselines or args.skip_baselines:
        return res

    # ---------------------------------------------------------------- baselines
    Xtr, ytr = rec.segments(train, include_filler=False)
    mu, sd = standardiser(Xtr)
    Z = lambda X: [(x - mu) / sd for x in X]  # noqa: E731
    win, hop = 60, 10
    wrng = np.random.default_rng(args.seed)
    Wx, Wy = window_training_set(rec, train, win, hop, wrng, 60 if args.quick else 150)

    # hmmlearn
    t0 = time.perf_counter()
    hl = HmmlearnClassifier(rec.n_states, n_iter=5 if args.quick else 10).fit(Xtr, ytr)
    t_hl = time.perf_counter() - t0
    t0 = time.perf_counter()
    acc = float(np.mean(hl.predict(Xte) == np.array(yte)))
    row(f"glove {tag} isolated", "hmmlearn GMMHMM", acc, t_hl,
        (time.perf_counter() - t0) / n_frames * 1e6)
    t0 = time.perf_counter()
    hlw = HmmlearnClassifier(4, n_iter=5).fit(Wx, Wy)
    t_hlw = time.perf_counter() - t0
    hyp, t_cls, n_cls = {}, 0.0, 0
    for i, r in enumerate(test):
        for h in HANDS:
            ws = windows(rec.features(r, h), win, hop)
            t0 = time.perf_counter()
            p = hlw.predict([w for _, w in ws])
            t_cls += time.perf_counter() - t0
            n_cls += len(ws)
            hyp[(i, h)] = runs_to_symbols(list(p), 2)
    row(f"glove {tag} streams", "hmmlearn sliding window", stream_acc(test, hyp), t_hlw,
        t_cls / n_cls / hop * 1e6, "1 s windows, hop 1/6 s")

    # DTW
    t0 = time.perf_counter()
    dt = DTW1NN(window=0.2).fit(Z(Xtr), ytr)
    t0 = time.perf_counter()
    acc = float(np.mean(dt.predict(Z(Xte)) == np.array(yte)))
    row(f"glove {tag} isolated", "1-NN DTW (dtaidistance)", acc, 0.0,
        (time.perf_counter() - t0) / n_frames * 1e6, "window 20 %")
    # streams: templates = a class-balanced subset of training windows
    sub = np.random.default_rng(args.seed).permutation(len(Wx))
    per = Counter()
    tx, ty = [], []
    cap = 8 if args.quick else 15
    for j in sub:  # the filler is the most varied class: 4x the templates
        if per[Wy[j]] < cap * (4 if Wy[j] == FILLER else 1):
            per[Wy[j]] += 1
            tx.append(Wx[j])
            ty.append(Wy[j])
    dtw_w = DTW1NN(window=0.2).fit(Z(tx), ty)
    hyp, t_cls, n_cls = {}, 0.0, 0
    for i, r in enumerate(tqdm(test, desc="dtw streams", leave=False)):
        for h in HANDS:
            ws = windows(rec.features(r, h), win, hop)
            t0 = time.perf_counter()
            p = dtw_w.predict(Z([w for _, w in ws]))
            t_cls += time.perf_counter() - t0
            n_cls += len(ws)
            hyp[(i, h)] = runs_to_symbols(list(p), 2)
    row(f"glove {tag} streams", "1-NN DTW sliding window", stream_acc(test, hyp), 0.0,
        t_cls / n_cls / hop * 1e6, f"{len(tx)} templates, 2 cores")

    # GRU frame tagger
    labels = [*GESTURES, FILLER]
    lab_idx = {c: i for i, c in enumerate(labels)}
    seqs, targets = [], []
    for r in train:
        for h in HANDS:
            F = rec.features(r, h)
            y = np.full(F.shape[0], lab_idx[FILLER])
            for s in r.gestures(h):
                y[s.frames[0] : s.frames[1]] = lab_idx[s.name]
            seqs.append((F - mu) / sd)
            targets.append(y)
    t0 = time.perf_counter()
    net = train_gru(seqs, targets, len(labels), epochs=8 if args.quick else 20, chunk=240,
                    seed=args.seed, framewise=True, desc="gru tagger")
    t_gru = time.perf_counter() - t0
    with torch.no_grad():
        pred = []
        for x in Z(Xte):
            logits, _ = net(torch.as_tensor(x, dtype=torch.float32)[None])
            p = torch.softmax(logits[0], -1)[:, : len(GESTURES)].mean(0)
            pred.append(GESTURES[int(p.argmax())])
    lat_gru = gru_step_latency(net, seqs[0])
    row(f"glove {tag} isolated", "GRU tagger", float(np.mean(np.array(pred) == np.array(yte))),
        t_gru, lat_gru)
    hyp = {}
    with torch.no_grad():
        for i, r in enumerate(test):
            for h in HANDS:
                F = (rec.features(r, h) - mu) / sd
                logits, _ = net(torch.as_tensor(F, dtype=torch.float32)[None])
                p = logits[0].argmax(-1).numpy()
                hyp[(i, h)] = runs_to_symbols([labels[k] for k in p], 15)
    row(f"glove {tag} streams", "GRU tagger", stream_acc(test, hyp), t_gru, lat_gru,
        "runs >= 15 frames")
    return res


# ============================================================================ (b) real data
def real_features(x: np.ndarray, smooth: int = 5) -> np.ndarray:
    z = (x - x.mean(0)) / np.maximum(x.std(0), 1e-8)
    if smooth > 1:
        k = np.ones(smooth) / smooth
        z = np.stack([np.convolve(np.pad(c, (smooth // 2, smooth - 1 - smooth // 2),
                                         mode="edge"), k, mode="valid") for c in z.T], 1)
    return np.concatenate([z, 5.0 * np.gradient(z, axis=0)], 1)


def znorm(x: np.ndarray) -> np.ndarray:
    return (x - x.mean(0)) / np.maximum(x.std(0), 1e-8)


def load_aeon(name: str) -> tuple | None:
    try:
        import aeon.datasets as ad
    except ImportError:
        tqdm.write("  aeon is not installed: pip install aeon")
        return None
    except Exception as err:  # installed but broken here (e.g. its numba against coverage)
        tqdm.write(f"  aeon cannot be imported here ({type(err).__name__}: {err})")
        return None
    loader = {"GunPoint": ad.load_gunpoint, "BasicMotions": ad.load_basic_motions,
              "PickupGestureWiimoteZ": ad.load_pickup_gesture_wiimoteZ}[name]
    try:
        Xtr, ytr = loader(split="train")
        Xte, yte = loader(split="test")
    except Exception as err:  # not bundled: say so
        tqdm.write(f"  {name}: not loadable offline from the installed aeon ({err})")
        return None
    conv = lambda X: [np.asarray(x, dtype=np.float64).T for x in X]  # noqa: E731  (T, C)
    return conv(Xtr), np.asarray(ytr), conv(Xte), np.asarray(yte)


def cv_states(Xtr: list[np.ndarray], ytr: np.ndarray, candidates: list[int], folds: int = 5
              ) -> int:
    """The number of states by stratified k-fold cross-validation (scikit-learn's
    GridSearchCV over HMMClassifier, an estimator like any other)."""
    from sklearn.model_selection import GridSearchCV, StratifiedKFold

    search = GridSearchCV(HMMClassifier(n_iter=10), {"n_states": list(candidates)},
                          cv=StratifiedKFold(folds, shuffle=True, random_state=0))
    search.fit(Xtr, ytr)
    return int(search.best_params_["n_states"])


PUBLISHED_DTW = {"GunPoint": 0.907, "BasicMotions": 0.975, "PickupGestureWiimoteZ": 0.66}


def bench_real(args: argparse.Namespace) -> dict:
    tqdm.write("\n== (b) real recordings bundled with aeon (published train/test splits)")
    out = {}
    for name in tqdm(PUBLISHED_DTW, desc="datasets", leave=False):
        d = load_aeon(name)
        if d is None:
            row(name, "-", None, None, None, "not available offline")
            continue
        Xtr, ytr, Xte, yte = d
        n_frames = sum(len(x) for x in Xte)
        Ftr, Fte = [real_features(x) for x in Xtr], [real_features(x) for x in Xte]
        tqdm.write(f"  {name}: {len(Xtr)} train / {len(Xte)} test series, {Xtr[0].shape[1]} "
                   f"channel(s), {len(np.unique(ytr))} classes; published 1-NN DTW "
                   f"{100 * PUBLISHED_DTW[name]:.1f} %")
        t0 = time.perf_counter()
        with num_threads(1):
            K = 8 if args.quick else cv_states(Ftr, ytr, [6, 10])
            clf = HMMClassifier(K, n_iter=20).fit(Ftr, ytr)
        t_fit = time.perf_counter() - t0
        t0 = time.perf_counter()
        with num_threads(1):
            acc = clf.score(Fte, yte)
        row(name, "hmm", acc, t_fit, (time.perf_counter() - t0) / n_frames * 1e6,
            f"{K} states (5-fold CV on train)" if not args.quick else f"{K} states")
        out[name] = {"hmm": acc}
        t0 = time.perf_counter()
        hl = HmmlearnClassifier(K, n_iter=20).fit(Ftr, ytr)
        t_hl = time.perf_counter() - t0
        t0 = time.perf_counter()
        acc = float(np.mean(hl.predict(Fte) == yte))
        row(name, "hmmlearn GMMHMM", acc, t_hl, (time.perf_counter() - t0) / n_frames * 1e6,
            f"{K} states")
        out[name]["hmmlearn"] = acc
        dt = DTW1NN().fit([znorm(x) for x in Xtr], ytr)
        t0 = time.perf_counter()
        acc = float(np.mean(dt.predict([znorm(x) for x in Xte]) == yte))
        row(name, "1-NN DTW (dtaidistance)", acc, 0.0,
            (time.perf_counter() - t0) / n_frames * 1e6, "full window")
        out[name]["dtw"] = acc
        classes = list(np.unique(ytr))
        t0 = time.perf_counter()
        net = train_gru(Ftr, [classes.index(c) for c in ytr], len(classes),
                        epochs=60 if args.quick else 150, chunk=None, seed=args.seed,
                        framewise=False, desc=f"gru {name}")
        t_gru = time.perf_counter() - t0
        pred = np.array(classes)[gru_predict_last(net, Fte)]
        acc = float(np.mean(pred == yte))
        row(name, "GRU", acc, t_gru, gru_step_latency(net, Fte[0]))
        out[name]["gru"] = acc
    return out


# ============================================================================ (c) speed
def bench_speed(args: argparse.Namespace) -> dict:
    """Batched scoring and one EM iteration of a GMM-HMM: frames/s, ours vs hmmlearn."""
    from hmmlearn.hmm import GMMHMM

    tqdm.write("\n== (c) GMM-HMM kernels, same data, same machine")
    rng = np.random.default_rng(args.seed)
    n_seq, T, D, K, M = (100, 100, 20, 8, 2) if args.quick else (400, 150, 20, 8, 2)
    X = [rng.normal(size=(int(T * rng.uniform(0.7, 1.3)), D)) + np.sin(np.arange(D)) for _ in
         range(n_seq)]
    frames = sum(len(x) for x in X)
    em = GaussianMixtureEmission(K, D, M, "diag")
    ours = HMM(em, "ergodic")
    with num_threads(1):
        ours.init_from_data(X, n_segmental=0)
    hl = GMMHMM(n_components=K, n_mix=M, covariance_type="diag", n_iter=1, init_params="",
                params="stmcw", tol=0.0)
    hl.startprob_ = ours.startprob.numpy()
    hl.transmat_ = ours.transmat.numpy()
    hl.means_ = em.means.detach().numpy().copy()
    hl.covars_ = em.covars.detach().numpy().copy()
    hl.weights_ = em.weights.detach().numpy().copy()
    Xc, L = np.concatenate(X), [len(x) for x in X]
    Xt = [torch.as_tensor(x) for x in X]

    def best_of(f, n=3):
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        return min(ts)

    with num_threads(1):
        t_ours_score = best_of(lambda: ours.log_likelihood(Xt))
    t_hl_score = best_of(lambda: hl.score(Xc, L))
    with num_threads(1):
        t_ours_em = best_of(lambda: ours.fit(Xt, n_iter=1, init=False, tol=0.0))
    t_hl_em = best_of(lambda: hl.fit(Xc, L))
    out = {"score_ours": frames / t_ours_score, "score_hl": frames / t_hl_score,
           "em_ours": frames / t_ours_em, "em_hl": frames / t_hl_em}
    tqdm.write(f"  data: {n_seq} sequences, {frames} frames, D={D}, K={K} states, M={M} "
               "mixtures, diag; torch on 1 thread")
    rs, re_ = out["score_ours"] / out["score_hl"], out["em_ours"] / out["em_hl"]
    tqdm.write(f"  scoring:        ours {out['score_ours']:12,.0f} frames/s   hmmlearn "
               f"{out['score_hl']:12,.0f} frames/s   ratio {rs:.1f}x")
    tqdm.write(f"  1 EM iteration: ours {out['em_ours']:12,.0f} frames/s   hmmlearn "
               f"{out['em_hl']:12,.0f} frames/s   ratio {re_:.1f}x")
    return out


# ============================================================================ (d) rejection
THRESHOLDS = (0.0, 0.5, 0.9, 0.97, 0.99, 0.995, 0.999)
DURATION_STEP = 0.05  # the calibration rule's grid of min_duration
MISFIT_STEP = 0.25  # and of max_misfit
KEEP = 0.99  # share of the vocabulary's correct detections each bound must keep
NO_BOUND = float(np.finfo(float).max)  # a max_misfit that measures the misfit, rejects nothing
UNKNOWN = ("turn", "precision_grasp")  # the evaluation's unknown gestures: seen by nothing else
STAND_IN = ("waive", "power_grasp")  # stand-in unknowns on the calibration users: choose nothing
GOAL_RATE, GOAL_ACC = 1.0, 0.97
RULE = (
    "calibration rule (vocabulary and idle motion of the calibration users only; no unknown "
    f"gesture, no test user): for each threshold of {THRESHOLDS}, min_duration = the "
    f"largest multiple of {DURATION_STEP} that keeps >= {KEEP:.0%} of the vocabulary's correct "
    "detections that the threshold keeps (for each labelled gesture the longest detection of "
    f"its label on it), and max_misfit = the smallest multiple of {MISFIT_STEP} that keeps >= "
    f"{KEEP:.0%} of those the threshold and min_duration keep; then the threshold with the best "
    "symbol accuracy among those with <= "
    f"{GOAL_RATE:g} false symbol per minute per hand on idle motion (ties: the higher). Not "
    "stand-in unknowns: the gestures outside the evaluation pair (waive, power_grasp) are long "
    "deliberate motions that a recogniser trained without them spots as whole, confident "
    "performances of a neighbouring gesture, so no (threshold, min_duration) keeps the "
    "vocabulary and rejects them (their rate at the rule's setting is shown below); a bound "
    "read off the vocabulary's own durations and motion follows from what must be kept.")


class _Detections:
    """Every detection of both hands of a recording with the rejection off (threshold 0, no
    duration bound, no misfit bound): (Symbol, frames, misfit); decoded once per (model,
    recording), since the bounds only filter the final path's words."""

    def __init__(self) -> None:
        self._cache: dict = {}

    def __call__(self, model: GestureRecognizer, r) -> list[tuple]:  # noqa: ANN001
        from cye.types import Symbol

        key = (id(model), id(r))
        if key not in self._cache:
            out = []
            for h in HANDS:
                sp = model.spotter(threshold=0.0, min_frames=model.min_frames(0.0),
                                   max_misfit=NO_BOUND)
                for d in sp.decode(model.features(r, h), r.t):
                    out.append((Symbol("gesture", d.label, d.start_time, d.end_time,
                                       d.confidence, h), d.end - d.start + 1, d.misfit))
            self._cache[key] = (model, r, out)  # holding model and r keeps their ids unique
        return self._cache[key][2]


def _setting(dets: _Detections, thr: float, md: float, mm: float | None):  # noqa: ANN202
    """keep(model, recording): the symbols a (threshold, min_duration, max_misfit) setting
    emits (max_misfit None: no misfit bound)."""
    bounds: dict = {}
    mm = NO_BOUND if mm is None else mm

    def keep(model: GestureRecognizer, r) -> list:  # noqa: ANN001
        if id(model) not in bounds:
            bounds[id(model)] = (model, model.min_frames(md))
        mf = bounds[id(model)][1]
        return [s for s, n, m in dets(model, r)
                if s.confidence >= thr and n >= mf[s.name] and m <= mm]
    return keep


def _without(r, names: tuple[str, ...]):  # noqa: ANN001, ANN202
    """A recording whose segments of ``names`` are unlabelled (their frames train nothing)."""
    from dataclasses import replace

    return replace(r, segments=[s for s in r.segments if s.name not in names])


def _on(segs: list, s) -> bool:  # noqa: ANN001
    return any(g.hand == s.source and g.start < s.end and s.start < g.end for g in segs)


def idle_rate(model: GestureRecognizer, users: list[dict], keep) -> float:  # noqa: ANN001
    """False gesture symbols per minute per hand on the users' idle motion."""
    minutes = sum(2 * u["idle"].duration / 60 for u in users)
    return sum(len(keep(model, u["idle"])) for u in users) / max(minutes, 1e-9)


def unknown_rate(open_set: GestureRecognizer, unknown: tuple[str, ...], users: list[dict],
                 keep) -> float:  # noqa: ANN001
    """False symbols per minute per hand (of unknown-gesture time) that ``open_set``, trained
    without the ``unknown`` gestures, emits on them in the users' streams."""
    minutes, n = 0.0, 0
    for u in users:
        segs = [g for g in u["stream"].gestures() if g.name in unknown]
        minutes += sum(g.end - g.start for g in segs) / 60
        n += sum(_on(segs, s) for s in keep(open_set, u["stream"]))
    return n / max(minutes, 1e-9)


def stream_accuracy_of(r, syms: list) -> float:  # noqa: ANN001
    from cye.recognition.gestures import stream_accuracy

    return stream_accuracy(r.segments, syms)["accuracy"]


def accuracy(model: GestureRecognizer, users: list[dict], keep) -> float:  # noqa: ANN001
    """Mean over the users of the stream symbol accuracy on their vocabulary streams."""
    return float(np.mean([stream_accuracy_of(u["stream"], keep(model, u["stream"]))
                          for u in users]))


def _decoded(model: GestureRecognizer, r) -> list:  # noqa: ANN001
    """The symbols ``model`` emits on ``r`` with its own (default) rejection."""
    return [s for h in HANDS for s in model.decode_features(h, r.t, model.features(r, h))]


def correct_lengths(model: GestureRecognizer, users: list[dict], dets: _Detections
                    ) -> list[tuple[str, int, float, float]]:
    """(label, frames, confidence, misfit) of the vocabulary's correct detections on the
    users' streams with the rejection off: for each labelled gesture, the longest detection of
    its label on its hand that overlaps it (a gesture with none is a deletion whatever the
    bounds)."""
    out = []
    for u in users:
        found = dets(model, u["stream"])
        for g in u["stream"].gestures():
            hits = [(k, s.confidence, m) for s, k, m in found if s.source == g.hand
                    and s.name == g.name and s.start < g.end and g.start < s.end]
            if hits:
                out.append((g.name, *max(hits)))
    return out


def calibrate_min_duration(model: GestureRecognizer,
                           correct: list[tuple[str, int, float, float]],
                           threshold: float) -> tuple[float, float, int]:
    """The rule's min_duration at ``threshold``: the largest multiple of DURATION_STEP whose
    bounds (`GestureRecognizer.min_frames`) keep >= KEEP of the correct detections the
    threshold keeps; returns it, the share it keeps and their number."""
    lengths = [(c, n) for c, n, conf, _ in correct if conf >= threshold]
    best, kept_best = 0.0, 1.0
    for k in range(1, int(round(1.0 / DURATION_STEP)) + 1):
        md = round(k * DURATION_STEP, 10)
        mf = model.min_frames(md)
        kept = float(np.mean([n >= mf[c] for c, n in lengths])) if lengths else 0.0
        if kept < KEEP:  # the bounds grow with min_duration: no larger one keeps more
            break
        best, kept_best = md, kept
    return best, kept_best, len(lengths)


def calibrate_max_misfit(model: GestureRecognizer, correct: list[tuple[str, int, float, float]],
                         threshold: float, min_duration: float) -> tuple[float, float]:
    """The rule's max_misfit at (``threshold``, ``min_duration``): the smallest multiple of
    MISFIT_STEP that keeps >= KEEP of the correct detections those two keep; returns it and
    the share it keeps."""
    mf = model.min_frames(min_duration)
    misfits = np.array([m for c, n, conf, m in correct if conf >= threshold and n >= mf[c]])
    if not misfits.size:
        return MISFIT_STEP, 0.0
    q = float(np.quantile(misfits, KEEP, method="higher"))
    bound = max(1, math.ceil(q / MISFIT_STEP - 1e-9)) * MISFIT_STEP
    return bound, float(np.mean(misfits <= bound))


def calibrate(model: GestureRecognizer, users: list[dict], dets: _Detections
              ) -> tuple[tuple[float, float, float] | None, dict]:
    """The rule (RULE) on the calibration ``users``: for each of THRESHOLDS its min_duration
    (`calibrate_min_duration`) and max_misfit (`calibrate_max_misfit`), then the threshold
    with the best symbol accuracy among those with <= GOAL_RATE false symbols per minute per
    hand on idle motion (ties: the higher). Returns (threshold, min_duration, max_misfit),
    None if no threshold meets the idle goal, and {threshold: {min_duration, kept, n,
    max_misfit, kept_misfit, idle, acc}}."""
    correct = correct_lengths(model, users, dets)
    table = {}
    for thr in THRESHOLDS:
        md, kept, n = calibrate_min_duration(model, correct, thr)
        mm, kept_mm = calibrate_max_misfit(model, correct, thr, md)
        keep = _setting(dets, thr, md, mm)
        table[thr] = {"min_duration": md, "kept": kept, "n": n, "max_misfit": mm,
                      "kept_misfit": kept_mm, "idle": idle_rate(model, users, keep),
                      "acc": accuracy(model, users, keep)}
    ok = [t for t, r in table.items() if r["idle"] <= GOAL_RATE]
    if not ok:
        return None, table
    thr = max(ok, key=lambda t: (round(table[t]["acc"], 6), t))
    return (thr, table[thr]["min_duration"], table[thr]["max_misfit"]), table


def joint_rule(tables: dict[str, dict]) -> tuple[float, float, float]:
    """The rule for several recognisers' `calibrate` tables together (the defaults serve
    them all): per threshold the smallest min_duration and the largest max_misfit (each keeps
    >= KEEP), the highest idle rate and the mean accuracy, then the threshold as in
    `calibrate` (the highest threshold when none meets the idle goal)."""
    joint = {t: {"min_duration": min(tb[t]["min_duration"] for tb in tables.values()),
                 "max_misfit": max(tb[t]["max_misfit"] for tb in tables.values()),
                 "idle": max(tb[t]["idle"] for tb in tables.values()),
                 "acc": float(np.mean([tb[t]["acc"] for tb in tables.values()]))}
             for t in THRESHOLDS}
    ok = [t for t, r in joint.items() if r["idle"] <= GOAL_RATE]
    thr = max(ok, key=lambda t: (round(joint[t]["acc"], 6), t)) if ok else max(THRESHOLDS)
    return thr, joint[thr]["min_duration"], joint[thr]["max_misfit"]


def bench_rejection(args: argparse.Namespace, rec: GestureRecognizer, train: list) -> dict:
    """(d): (threshold, min_duration, max_misfit) by the calibration rule (RULE) on
    calibration users, compared with the recogniser's defaults, then measured on test users
    with the evaluation's unknown gestures; this bench's recogniser and the agent's default
    one."""
    from cye.recognition.simulated import simulated_recordings

    n_cal, n_test, idle_s = (2, 2, 30.0) if args.quick else (12, 12, 60.0)
    tqdm.write(f"\n== (d) rejection: {idle_s:.0f} s of idle motion per held-out user; unknown "
               "gestures: streams decoded by a recogniser trained without them")
    tqdm.write(f"  calibration: {n_cal} users outside training and test; evaluation: {n_test} "
               f"other users, unknown gestures {', '.join(UNKNOWN)} (used by no calibration, no "
               "training of a rejection and no choice of a setting)")
    tqdm.write("  " + RULE)

    def users(seed: int, ids: range) -> list[dict]:
        rng = np.random.default_rng(seed)
        out = []
        for i in ids:
            u = sample_user(rng, i)
            out.append({"idle": generate_recording(u, [], rng, lead=idle_s, tail=0.0),
                        "stream": generate_recording(u, 28 if not args.quick else 21, rng)})
        return out

    cal = users(args.seed + 5000, range(5000, 5000 + n_cal))
    test = users(args.seed + 6000, range(6000, 6000 + n_test))
    agent = train_gesture_recognizer(args.seed)
    agent_train = simulated_recordings(args.seed)
    models = {"bench recogniser": (rec, train), "agent's default recogniser": (agent,
                                                                               agent_train)}
    dflt = GestureRecognizer()
    default = (dflt.threshold, dflt.min_duration, dflt.max_misfit)
    dets = _Detections()
    out: dict = {"default": default}
    open_sets, tables = {}, {}
    for name, (model, model_train) in models.items():
        open_sets[name] = {}
        for names in (STAND_IN, UNKNOWN):  # trained like ``model``, without ``names``
            open_sets[name][names] = GestureRecognizer(n_iter=model.n_iter)
            with num_threads(1):
                open_sets[name][names].fit([_without(r, names) for r in model_train])
        own, tables[name] = calibrate(model, cal, dets)
        tqdm.write(f"  {name}, calibration users, per threshold: the rule's min_duration (share "
                   "of the correct detections the threshold keeps that it keeps) and max_misfit "
                   "(share of those it keeps), idle false symbols /min/hand, symbol accuracy")
        for t, r in tables[name].items():
            mark = " <- its own rule" if own is not None and t == own[0] else ""
            tqdm.write(f"    threshold {t:6.3f}: min_duration {r['min_duration']:4.2f} "
                       f"({100 * r['kept']:5.1f} % of {r['n']:3d}), max_misfit "
                       f"{r['max_misfit']:5.2f} ({100 * r['kept_misfit']:5.1f} %), idle "
                       f"{r['idle']:5.2f}, accuracy {100 * r['acc']:6.2f} %{mark}")
    rule = joint_rule(tables)
    tqdm.write(f"  the rule for both recognisers (per threshold the smaller min_duration, the "
               f"larger max_misfit, the higher idle rate, the mean accuracy): threshold "
               f"{rule[0]}, min_duration {rule[1]:g}, max_misfit {rule[2]:g}; "
               f"GestureRecognizer's defaults {default}: "
               f"{'the same' if rule == default else 'DIFFERENT'}")
    thr, md, mm = rule
    out["rule"] = rule
    for name, (model, _) in models.items():
        stand_in = unknown_rate(open_sets[name][STAND_IN], STAND_IN, cal,
                                _setting(dets, thr, md, mm))
        tqdm.write(f"  {name}: stand-in unknowns {', '.join(STAND_IN)} on the calibration users "
                   f"at the rule's setting (shown, chose nothing): {stand_in:.2f} false "
                   "symbols /min/hand")
        test_open = open_sets[name][UNKNOWN]
        te = {"idle": idle_rate(model, test, _decoded),
              "unknown": unknown_rate(test_open, UNKNOWN, test, _decoded),
              "acc": accuracy(model, test, _decoded)}
        met = te["idle"] <= GOAL_RATE and te["unknown"] <= GOAL_RATE and te["acc"] >= GOAL_ACC
        tqdm.write(f"  {name}, test users ({len(test)}), defaults threshold {default[0]}, "
                   f"min_duration {default[1]}, max_misfit {default[2]}: idle "
                   f"{te['idle']:.2f} /min/hand, unknown "
                   f"gestures {te['unknown']:.2f} /min/hand, symbol accuracy "
                   f"{100 * te['acc']:.2f} % (goals <= 1 /min, >= 97 %: "
                   f"{'met' if met else 'NOT met'})")
        compare = {}
        # no bound but the threshold; the defaults without the misfit bound (the rule of
        # before it); the rule's setting
        for setting in dict.fromkeys([(default[0], 0.0, None), (default[0], default[1], None),
                                      rule]):
            keep = _setting(dets, *setting)
            compare[setting] = {"idle": idle_rate(model, test, keep),
                                "unknown": unknown_rate(test_open, UNKNOWN, test, keep),
                                "acc": accuracy(model, test, keep)}
        tqdm.write("    same run, same test users, other settings (threshold, min_duration, "
                   "max_misfit): "
                   + "; ".join(f"{s}: idle {r['idle']:.2f}, unknown {r['unknown']:.2f} "
                               f"/min/hand, {100 * r['acc']:.2f} %" for s, r in compare.items()))
        row(f"rejection {name}", f"thr {default[0]}, dur {default[1]}, misfit {default[2]}",
            te["acc"], None, None,
            f"idle {te['idle']:.2f}/min/hand, unknown {te['unknown']:.2f}/min/hand")
        out[name] = {"calibration": tables[name], "stand_in": stand_in,
                     "test": te, "met": met, "compare": compare}
    return out


def rejection_only(args: argparse.Namespace) -> dict:
    """(d) alone: (a)'s default-users data and recogniser, without the rest of (a)."""
    cfg = (4, 2, 21) if args.quick else (8, 4, 28)
    data = make_glove_data(*cfg, seed=args.seed)
    rec = GestureRecognizer(n_iter=5 if args.quick else 10)
    with num_threads(1):
        rec.fit(data["train"])
    return {"tag": "default users", "rejection": bench_rejection(args, rec, data["train"])}


# ============================================================================ output
def write_report(out: Path, glove: list[dict], real: dict, speed: dict, wall: float,
                 args: argparse.Namespace) -> None:
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# Recogniser comparison (bench/recognizers.py)", "",
             f"Run: `python bench/recognizers.py{' --quick' if args.quick else ''}` "
             f"(seed {args.seed}), {wall / 60:.1f} min wall time, torch "
             f"{torch.__version__} on {os.cpu_count()} cores (shared).", "",
             "| task | method | accuracy | training (s) | latency (us/frame) | note |",
             "|---|---|---:|---:|---:|---|"]
    for r in ROWS:
        a = "-" if r["acc"] is None else f"{100 * r['acc']:.2f} %"
        t = "-" if r["train_s"] is None else f"{r['train_s']:.1f}"
        la = "-" if r["latency_us"] is None else f"{r['latency_us']:.1f}"
        lines.append(f"| {r['task']} | {r['method']} | {a} | {t} | {la} | {r['note']} |")
    lines += ["", "Streams: symbol accuracy 1 - (S + D + I) / N per hand, summed over the "
              "held-out users. Latency: per frame, one hand (streams: the whole "
              "frame -> symbol pipeline; isolated: classification time / frames).", ""]
    for g in (g for g in glove if "stream_us" in g):
        lines.append(f"- glove [{g['tag']}]: streaming {g['stream_us']:.0f} us per hand-frame = "
                     f"{1e6 / g['stream_us'] / 60:.0f}x real time at 60 Hz per hand "
                     f"({1e6 / g['stream_us'] / 120:.0f}x for both gloves) on one core; point "
                     f"floor error (median) {g['point_err']['SI']:.3f} m unadapted, "
                     f"{g['point_err']['MLLR diag']:.3f} m after adaptation; waive direction "
                     f"error (median) {g['waive_err']:.1f} deg.")
    for g in glove:
        rej = g.get("rejection")
        if not rej:
            continue
        for name in ("bench recogniser", "agent's default recogniser"):
            te = rej[name]["test"]
            lines.append(f"- rejection, {name}, default threshold, min_duration and "
                         f"max_misfit {rej['default']}: "
                         f"{te['idle']:.2f} false symbols/min/hand on idle motion, "
                         f"{te['unknown']:.2f} on unknown gestures, symbol accuracy "
                         f"{100 * te['acc']:.2f} % (goals <= 1/min, >= 97 %: "
                         f"{'met' if rej[name]['met'] else 'not met'}); the calibration "
                         f"rule on calibration users gives {rej['rule']}.")
    if speed:
        rs = speed["score_ours"] / speed["score_hl"]
        re_ = speed["em_ours"] / speed["em_hl"]
        lines.append(f"- GMM-HMM kernels: scoring {speed['score_ours']:,.0f} vs hmmlearn "
                     f"{speed['score_hl']:,.0f} frames/s (**{rs:.1f}x**); one EM iteration "
                     f"{speed['em_ours']:,.0f} vs {speed['em_hl']:,.0f} frames/s "
                     f"(**{re_:.1f}x**).")
    if real:
        lines.append("- published 1-NN DTW (UCR/UEA archive): " + ", ".join(
            f"{k} {100 * v:.1f} %" for k, v in PUBLISHED_DTW.items()))
    (out / "recognizers.md").write_text("\n".join(lines) + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    family = {"hmmlearn": "tab:orange", "hmm": "tab:blue", "1-NN": "tab:green",
              "GRU": "tab:red"}  # hmmlearn before hmm: prefixes

    def colour(method: str) -> str:
        for k, c in family.items():
            if method.startswith(k):
                return c
        return "tab:gray"

    rows = [r for r in ROWS if r["acc"] is not None]
    fig, axes = plt.subplots(1, 2, figsize=(14, 0.28 * len(rows) + 1.5),
                             gridspec_kw={"width_ratios": [3, 2]})
    ax = axes[0]
    ypos = np.arange(len(rows))[::-1]
    vals = [100 * max(r["acc"], 0.0) for r in rows]
    ax.barh(ypos, vals, color=[colour(r["method"]) for r in rows])
    for yp, r, v in zip(ypos, rows, vals, strict=True):
        ax.text(v + 0.5, yp, f"{100 * r['acc']:.1f}", va="center", fontsize=6)
    ax.set_yticks(ypos, [f"{r['task']}: {r['method']}" for r in rows], fontsize=6)
    ax.set_xlim(0, 112)
    ax.set_xlabel("accuracy (%)  (streams: 1 - (S+D+I)/N; below 0 drawn at 0)")
    ax.set_title("accuracy on the same splits")
    ax = axes[1]
    for k, c in family.items():
        pts = [(r["latency_us"], 100 * max(r["acc"], 0.0)) for r in rows
               if colour(r["method"]) == c and r["latency_us"]]
        if pts:
            ax.scatter(*zip(*pts, strict=True), color=c, label=k, s=18)
    ax.axvline(1e6 / 60 / 100, color="k", ls="--", lw=0.8)
    ax.text(1e6 / 60 / 100, 3, " 100x real time\n at 60 Hz", fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("cost per frame (us, log)")
    ax.set_ylabel("accuracy (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7)
    ax.set_title("accuracy vs per-frame cost")
    fig.tight_layout()
    fig.savefig(out / "recognizers.png", dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="smaller data, fewer iterations")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("out/bench"))
    p.add_argument("--skip-real", action="store_true", help="skip the aeon data sets")
    p.add_argument("--skip-glove", action="store_true", help="skip the glove vocabulary")
    p.add_argument("--skip-speed", action="store_true", help="skip the kernel timings")
    p.add_argument("--skip-baselines", action="store_true",
                   help="glove vocabulary: this package's recogniser only (and (d) rejection)")
    p.add_argument("--recordings", nargs="+", type=Path, default=None, metavar="DIR",
                   help="(a) on recorded sessions (docs/RECORDINGS.md) instead of the "
                        "simulator's users: sessions split by user, --held-out users tested")
    p.add_argument("--held-out", type=int, default=1,
                   help="with --recordings: users held out for testing (default 1)")
    p.add_argument("--rejection-only", action="store_true",
                   help="only (d) rejection, on (a)'s default-users recogniser")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    glove, real, speed = [], {}, {}
    if args.rejection_only:
        glove.append(rejection_only(args))
    elif args.recordings:
        from cye.recordings import RecordingError
        from cye.recordings.datasets import glove_data

        try:
            data = glove_data(args.recordings, held_out=args.held_out)
        except RecordingError as err:
            p.error(f"--recordings: {err}")
        glove.append(bench_gloves(args, "recordings", 1.0, 1.0,
                                  baselines=not args.skip_baselines, data=data))
    elif not args.skip_glove:
        glove.append(bench_gloves(args, "default users", 1.0, 1.0, baselines=True))
        if not args.quick:
            glove.append(bench_gloves(args, "hard users", 2.0, 1.5, baselines=False))
    if not args.skip_real and not args.rejection_only:
        real = bench_real(args)
    if not args.skip_speed and not args.rejection_only:
        speed = bench_speed(args)
    wall = time.perf_counter() - t0
    write_report(args.out, glove, real, speed, wall, args)
    tqdm.write(f"\nwrote {args.out / 'recognizers.md'} and {args.out / 'recognizers.png'} "
               f"({wall / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
