"""Speech commands bench (issue 4): pocketsphinx on espeak-ng voices, then fusion.

For every voice x speed and noise level (clean, 30, 20, 10 dB SNR, white noise) it prints
sentence accuracy, word error rate, task accuracy after fusion (the right TaskRequest, with
the Points / Waives a user would make at the spoken words' times) and the real-time factor, all
in one run so the columns compare on a busy machine, and task accuracy beside it with gestures
confirming no doubtful word (`FusionConfig.min_supported_confidence` off); then out-of-grammar
sentences (how many are rejected rather than turned into a task, said alone, while pointing and
while pointing with both hands: what the gestures' confirming costs) and the goals:

  python bench/speech.py            # 4 voices x 2 speeds x 4 noise levels, 30 sentences each
  python bench/speech.py --quick    # 4 voices, 1 speed, 8 sentences: a smoke run

Goals: >= 97 % task accuracy on the en-us voices in clean speech; >= 90 % over all voices at
20 dB SNR; RTF <= 0.1. ``--dump FILE`` writes per-word features (for calibrating confidence).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import random
import statistics
import sys
import time
import zlib
from importlib.metadata import version

import numpy as np
from tqdm import tqdm

from cye.intention.fusion import FusionConfig, FusionEngine, requests
from cye.intention.semantics import load_semantics
from cye.recognition.speech import (
    SphinxRecognizer,
    TextRecognizer,
    add_noise,
    grammar_sentences,
    synthesize,
)
from cye.recognition.speech.audio import to_model_rate
from cye.types import Pose, Symbol

VOICES = {  # US and British, male and female (espeak-ng voice + variant)
    "en-us (US m)": "en-us",
    "en-us+f2 (US f)": "en-us+f2",
    "en (GB m)": "en",
    "en+f2 (GB f)": "en+f2",
}
SPEEDS = (150, 200)  # words per minute
NOISE = (None, 30.0, 20.0, 10.0)  # SNR in dB; None = clean
GARBAGE = [
    "banana pizza",
    "what time is it",
    "hello there",
    "please open the window",
    "the quick brown fox",
    "i like turtles",
    "call my mother",
    "where are my keys",
    "good morning everybody",
    "play some music",
]
LEAD = 0.6  # s of silence before and after each sentence
POSE = Pose(1.0, 1.0, 0.4)


def scenario(text: str, times: list[tuple[str, float, float]], rng: random.Random) -> list[Symbol]:
    """The gestures a user makes with `text`: a Point at each deictic, two Points (one per
    hand) with "cover area", a Waive with a bare "go"; timed at the spoken words."""
    out: list[Symbol] = []
    names = [w for w, _, _ in times]
    for k, (w, s, e) in enumerate(times):
        if w in ("this", "that", "there", "here"):
            t = (s + e) / 2 + rng.uniform(-0.3, 0.2)
            out.append(Symbol("gesture", "point", t, t + 0.4, 1.0, "right",
                              {"x": round(rng.uniform(0.5, 5.5), 2),
                               "y": round(rng.uniform(0.5, 4.5), 2)}))  # fmt: skip
        elif w == "area" and k > 0 and names[k - 1] == "cover":
            t = s + rng.uniform(-0.2, 0.2)
            x0, y0 = rng.uniform(0.5, 2.5), rng.uniform(0.5, 2.0)
            out.append(Symbol("gesture", "point", t, t + 0.5, 1.0, "left",
                              {"x": round(x0, 2), "y": round(y0, 2)}))  # fmt: skip
            out.append(Symbol("gesture", "point", t + 0.05, t + 0.55, 1.0, "right",
                              {"x": round(x0 + rng.uniform(0.8, 2.5), 2),
                               "y": round(y0 + rng.uniform(0.8, 2.0), 2)}))  # fmt: skip
    bare_go = [w for w in names if w not in ("yellow", "robot", "cye", "green")] in (
        ["go"], ["goto"], ["go", "to"]
    )
    if bare_go:
        s = next(s for w, s, _ in times if w in ("go", "goto"))
        out.append(Symbol("gesture", "waive", s + 0.1, s + 0.6, 1.0, "right",
                          {"direction": round(rng.uniform(-3.1, 3.1), 3),
                           "speed": round(rng.uniform(0.1, 0.6), 2)}))  # fmt: skip
    return out


def task_key(reqs) -> list:
    return [(r.task, tuple(sorted((k, round(float(v), 4) if not isinstance(v, str) else v)
                                  for k, v in r.params.items()))) for r in reqs]  # fmt: skip


SEMANTICS = load_semantics()


#: Fusion without mutual disambiguation (gestures never confirm a doubtful word), for the
#: side-by-side columns.
UNCONFIRMED = FusionConfig(min_supported_confidence=FusionConfig().min_word_confidence)


def fuse(words: list[Symbol], gestures: list[Symbol], config: FusionConfig | None = None) -> list:
    eng = FusionEngine(SEMANTICS, config=config, pose=POSE)
    return requests(eng.process(list(words) + list(gestures)))


def pointing(times: list[tuple[str, float, float]], both: bool) -> list[Symbol]:
    """A speaker who points while talking (out of grammar): a right-hand Point at the middle
    of the sentence, or one with each hand (the gesture of "cover area")."""
    t = (times[0][1] + times[-1][2]) / 2 if times else LEAD
    out = [Symbol("gesture", "point", t, t + 0.5, 1.0, "right", {"x": 2.0, "y": 2.0})]
    if both:
        out.append(Symbol("gesture", "point", t, t + 0.5, 1.0, "left", {"x": 1.0, "y": 1.0}))
    return out


def seed_of(*parts: object) -> int:
    return zlib.crc32(repr(parts).encode())


def wer_counts(ref: list[str], hyp: list[str]) -> tuple[int, list[bool]]:
    """Edit distance and, per hypothesis word, whether it aligns with an equal ref word."""
    n, m = len(ref), len(hyp)
    d = [[0] * (m + 1) for _ in range(n + 1)]
    for i in range(n + 1):
        d[i][0] = i
    for j in range(m + 1):
        d[0][j] = j
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1,
                          d[i - 1][j - 1] + (ref[i - 1] != hyp[j - 1]))  # fmt: skip
    ok = [False] * m
    i, j = n, m
    while i > 0 and j > 0:
        if d[i][j] == d[i - 1][j - 1] + (ref[i - 1] != hyp[j - 1]):
            ok[j - 1] = ref[i - 1] == hyp[j - 1]
            i, j = i - 1, j - 1
        elif d[i][j] == d[i - 1][j] + 1:
            i -= 1
        else:
            j -= 1
    return d[n][m], ok


def pick_sentences(n: int, rng: random.Random) -> list[str]:
    """n grammar sentences, spread over the commands (addressed to us or to nobody)."""
    ours = [s for s in grammar_sentences() if not s.startswith("green")]
    by_cmd: dict[str, list[str]] = {}
    for s in ours:
        core = s
        for a in ("yellow robot ", "yellow cye ", "robot ", "cye "):
            if core.startswith(a):
                core = core[len(a):]
        by_cmd.setdefault(core.split()[0] + (" " + core.split()[1] if len(core.split()) > 1
                                               and core.split()[0] == "go" else ""), []).append(s)
    groups = sorted(by_cmd)
    out: list[str] = []
    k = 0
    while len(out) < n:
        g = by_cmd[groups[k % len(groups)]]
        out.append(g[rng.randrange(len(g))])
        k += 1
    rng.shuffle(out)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small smoke run")
    parser.add_argument("--sentences", type=int, default=None, help="sentences per condition")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cmn", choices=("batch", "live"), default="batch")
    parser.add_argument("--no-garbage-model", action="store_true",
                        help="word confidence without the phone-loop comparison")
    parser.add_argument("--dump", default=None,
                        help="write per-word features (JSON lines; phone loop on every utterance)")
    parser.add_argument("--errors", action="store_true", help="list every wrong task")
    parser.add_argument("--pad", type=float, default=None,
                        help="context (s) decoded round an utterance (default: the recogniser's)")
    parser.add_argument("--merge-gap", type=float, default=None,
                        help="pieces of speech closer than this (s) are one utterance")
    args = parser.parse_args()
    n_sent = args.sentences or (8 if args.quick else 30)
    speeds = SPEEDS[:1] if args.quick else SPEEDS
    noise = (None, 20.0) if args.quick else NOISE
    garbage = GARBAGE[:3] if args.quick else GARBAGE
    rng = random.Random(args.seed)
    print(f"python {platform.python_version()} on {platform.machine()}, {os.cpu_count()} CPUs; "
          f"pocketsphinx {version('pocketsphinx')}, espeakng-loader {version('espeakng-loader')}; "
          f"cmn={args.cmn}, garbage model={'off' if args.no_garbage_model else 'on'}")
    t_init = time.perf_counter()
    seg_opts = {k: v for k, v in (("pad", args.pad), ("merge_gap", args.merge_gap))
                if v is not None}
    rec = SphinxRecognizer(cmn=args.cmn, garbage_model=not args.no_garbage_model,
                           garbage_gate=math.inf if args.dump else None, **seg_opts)
    print(f"segmentation: pad {rec.cfg.pad} s, merge_gap {rec.cfg.merge_gap} s")
    print(f"recogniser ready in {time.perf_counter() - t_init:.2f} s")
    sentences = pick_sentences(n_sent, rng)
    text = TextRecognizer()
    conds = [(label, voice, speed) for label, voice in VOICES.items() for speed in speeds]
    total = len(conds) * len(noise) * (len(sentences) + len(garbage))
    bar = tqdm(total=total, desc="decoding", unit="utt", file=sys.stderr)
    results: dict[tuple[str, int, float | None], dict[str, list]] = {}
    dump = open(args.dump, "w") if args.dump else None
    errors: list[str] = []
    for label, voice, speed in conds:
        for sent_i, sentence in enumerate(sentences + garbage):
            is_garbage = sent_i >= len(sentences)
            sp = synthesize(sentence, voice, speed)
            x = to_model_rate(sp.samples, sp.sample_rate)
            pad = np.zeros(int(LEAD * 16000), dtype=np.int16)
            x = np.concatenate([pad, x, pad])
            times = [(w.word, w.start + LEAD, w.end + LEAD) for w in sp.words]
            grng = random.Random(seed_of(sentence, voice, speed, args.seed))
            gestures = [] if is_garbage else scenario(sentence, times, grng)
            if is_garbage:
                expected = []
            else:
                ref_words = text.recognize(sentence, times=[(s, e) for _, s, e in times]) if (
                    len(times) == len(sentence.split())) else text.recognize(sentence, t0=LEAD)
                expected = task_key(fuse(ref_words, gestures))
            for snr in noise:
                nrng = np.random.default_rng(seed_of(sentence, voice, speed, snr, args.seed))
                y = add_noise(x, snr, rng=nrng)
                t0, c0 = time.perf_counter(), time.process_time()
                utts = rec.decode(y, 16000)
                dt, dc = time.perf_counter() - t0, time.process_time() - c0
                words = [w for u in utts for w in u.words]
                hyp = [w.name for w in words]
                got = task_key(fuse(words, gestures))
                r = results.setdefault((label, speed, snr), {k: [] for k in (
                    "sent", "err", "nref", "task", "task_off", "time", "cpu", "dur", "garb_task",
                    "garb_point", "garb_pair", "garb_point_off", "garb_pair_off")})  # fmt: skip
                if is_garbage:
                    r["garb_task"].append(bool(got))
                    for both, key in ((False, "garb_point"), (True, "garb_pair")):
                        r[key].append(bool(fuse(words, pointing(times, both))))
                        r[key + "_off"].append(
                            bool(fuse(words, pointing(times, both), UNCONFIRMED)))
                else:
                    ref = sentence.split()
                    e, ok = wer_counts(ref, hyp)
                    r["sent"].append(hyp == ref)
                    r["err"].append(e)
                    r["nref"].append(len(ref))
                    r["task"].append(got == expected)
                    r["task_off"].append(task_key(fuse(words, gestures, UNCONFIRMED)) == expected)
                    if dump:
                        for w, good in zip(words, ok, strict=True):
                            dump.write(json.dumps({
                                "ok": good, "garbage": False, "acoustic": w.params["acoustic"],
                                "ratio": next(u.garbage_ratio for u in utts if w in u.words),
                                "conf": w.confidence, "snr": snr, "voice": voice}) + "\n")
                if is_garbage and dump:
                    for u in utts:
                        for w in u.words:
                            dump.write(json.dumps({
                                "ok": False, "garbage": True, "acoustic": w.params["acoustic"],
                                "ratio": u.garbage_ratio, "conf": w.confidence, "snr": snr,
                                "voice": voice}) + "\n")
                r["time"].append(dt)
                r["cpu"].append(dc)
                if args.errors and (got != expected if not is_garbage else bool(got)):
                    errors.append(f"{label} {speed} {snr}: {sentence!r} -> "
                                  f"{' '.join(hyp)!r}: {expected} -> {got}")
                r["dur"].append(len(y) / 16000)
                bar.update()
    bar.close()
    if dump:
        dump.close()

    def pct(v: list) -> str:
        return f"{100 * sum(v) / len(v):5.1f}" if v else "   - "

    cols = ["clean" if s is None else f"{s:.0f} dB" for s in noise]
    print(f"\n{len(sentences)} grammar sentences (+ {len(garbage)} out-of-grammar) per voice, "
          f"speed and noise level; {LEAD} s of silence around each.")
    for metric, title in (("sent", "sentence accuracy %"), ("wer", "word error rate %"),
                          ("task", "task accuracy after fusion %"),
                          ("task_off", "  the same, gestures confirm nothing %"),
                          ("rtf", "real-time factor (wall clock)"),
                          ("cpu", "real-time factor (CPU time)"),
                          ("garb_task", "out-of-grammar sentences rejected %"),
                          ("garb_point", "  the same, the speaker pointing %"),
                          ("garb_pair", "  the same, pointing with both hands %")):  # fmt: skip
        print(f"\n{title:38s}" + "".join(f"{c:>9s}" for c in cols))
        for label, _, speed in conds:
            row = []
            for snr in noise:
                r = results[(label, speed, snr)]
                if metric == "sent":
                    row.append(pct(r["sent"]))
                elif metric in ("task", "task_off"):
                    row.append(pct(r[metric]))
                elif metric == "wer":
                    row.append(f"{100 * sum(r['err']) / max(1, sum(r['nref'])):5.1f}")
                elif metric == "rtf":
                    row.append(f"{sum(r['time']) / sum(r['dur']):5.3f}")
                elif metric == "cpu":
                    row.append(f"{sum(r['cpu']) / sum(r['dur']):5.3f}")
                else:
                    row.append(pct([not g for g in r[metric]]))
            print(f"  {label + f' {speed} wpm':36s}" + "".join(f"{v:>9s}" for v in row))

    def pooled(keys, field):
        v = [x for k in keys for x in results[k][field]]
        return 100 * sum(v) / len(v) if v else float("nan")

    us_clean = [(lab, sp, None) for lab, v, sp in conds if v.startswith("en-us")]
    all_20 = [(lab, sp, 20.0) for lab, _, sp in conds] if 20.0 in noise else []
    rtf = sum(sum(r["time"]) for r in results.values()) / sum(
        sum(r["dur"]) for r in results.values())
    rtf_max = max(sum(r["time"]) / sum(r["dur"]) for r in results.values())
    cpu = sum(sum(r["cpu"]) for r in results.values()) / sum(
        sum(r["dur"]) for r in results.values())
    a = pooled(us_clean, "task")
    b = pooled(all_20, "task") if all_20 else float("nan")
    print("\ngoals")
    print(f"  task accuracy, en-us voices, clean   {a:5.1f} %   (goal >= 97 %)  "
          f"{'met' if a >= 97 else 'NOT met'}")
    if all_20:
        print(f"  task accuracy, all voices, 20 dB SNR {b:5.1f} %   (goal >= 90 %)  "
              f"{'met' if b >= 90 else 'NOT met'}")
    cpu_max = max(sum(r["cpu"]) / sum(r["dur"]) for r in results.values())
    print(f"  real-time factor, mean               {rtf:5.3f}     (goal <= 0.1)  "
          f"{'met' if rtf <= 0.1 and cpu_max <= 0.1 else 'NOT met'}; worst cell {rtf_max:.3f} "
          f"wall clock, {cpu_max:.3f} CPU; mean CPU {cpu:.3f}")
    def overall(field: str, negate: bool = False) -> float:
        v = [x != negate for r in results.values() for x in r[field]]
        return 100 * statistics.mean(v)

    print(f"  overall: sentence {overall('sent'):.1f} %, task {overall('task'):.1f} % "
          f"({overall('task_off'):.1f} % with gestures confirming nothing), out-of-grammar "
          f"rejected {overall('garb_task', True):.1f} % ({overall('garb_point', True):.1f} % "
          f"with a Point, {overall('garb_pair', True):.1f} % with two; with gestures confirming "
          f"nothing {overall('garb_point_off', True):.1f} % and "
          f"{overall('garb_pair_off', True):.1f} %)")
    if args.errors:
        print("\nwrong tasks (expected -> got):")
        for e in errors:
            print("  " + e)


if __name__ == "__main__":
    main()
