"""Intention recognition (issue 5): quality and speed of the program CDHMMs and the online decoder.

    python bench/intention.py [--quick] [--data out/plan_recognition/dataset.npz]

Quality (per-frame program accuracy against ground truth, garbage precision / recall with garbage
as the positive class, observations after a program starts until it is the top suggestion, and
observations after the user leaves a program until garbage wins back):
  * the simulator's §4.2 set (scripts/plan_recognition.py; read from its dataset.npz if present,
    else recorded here): the three test sequences, every execution held out in turn (its program
    rebuilt from the other three), and extra random trajectories;
  * a larger generated set (cye.intention.synthetic): many random programs of ~10 actions, 5
    executions each, 4 to build lambda_p, the 5th held out and embedded in a stream: random walk,
    drive to the program's start, the execution (whole, or abandoned half-way), random walk;
  each for the paper's configuration (one ON state per action, no abandon arcs, a_{s00,*} =
  1/(P+1)) and ours (the defaults), plus settings under consideration.
Speed (one core): per-observation latency of IntentionDecoder.update for P = 3 ... 10,000
programs of ~10 actions; beside it, in the same run, hmmlearn re-decoding the whole sequence at
each new frame (the only way a batch HMM library tracks a stream) on the same lambda_net (a
BaseHMM with lambda_net's exact log densities and its dense transition matrix), as a ratio.
Goal: <= 1 ms per observation at P = 1,000.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # one core: before numpy is imported
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cye.intention import IntentionDecoder, Network, ProgramModel  # noqa: E402
from cye.intention.synthetic import (  # noqa: E402
    flatten,
    random_program,
    random_walk,
    simulate,
    trajectory,
)
from cye.types import Goto  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _load_script() -> Any:
    spec = importlib.util.spec_from_file_location(
        "plan_recognition", ROOT / "scripts" / "plan_recognition.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["plan_recognition"] = mod
    spec.loader.exec_module(mod)
    return mod


PR = _load_script()

#: Configurations compared: (name, ProgramModel kw, Network kw, IntentionDecoder kw).
PAPER = ("paper (Fig. 2-4)", {"state_frames": None}, {}, {"log_abandon": None})
OURS = ("ours (defaults)", {}, {}, {})
CANDIDATES = [("ours + garbage_loop 0.9", {}, {"garbage_loop": 0.9}, {})]


# --------------------------------------------------------------------------- metrics


@dataclass
class Stream:
    """Observations and the ground-truth program per frame (-1: garbage)."""

    poses: np.ndarray
    truth: np.ndarray
    name: str = ""


def run_decoder(net: Network, poses: np.ndarray, **kw: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: the decoded program (-1 garbage) and the top suggestion's program."""
    dec = IntentionDecoder(net, **kw)
    pred = np.empty(len(poses), dtype=np.int64)
    sugg = np.empty(len(poses), dtype=np.int64)
    for t, o in enumerate(poses):
        e = dec.update(o)
        pred[t] = -1 if e.program is None else e.program
        sugg[t] = -1 if e.suggestion is None else e.suggestion.program
    return pred, sugg


def _runs(lab: np.ndarray) -> list[tuple[int, int, int]]:
    """(label, start, stop) of maximal runs."""
    out, s = [], 0
    for t in range(1, len(lab) + 1):
        if t == len(lab) or lab[t] != lab[s]:
            out.append((int(lab[s]), s, t))
            s = t
    return out


def metrics(streams: Sequence[Stream], preds: Sequence[tuple[np.ndarray, np.ndarray]]
            ) -> dict[str, Any]:
    """Frame accuracy, garbage precision / recall, latency to top suggestion, win-back."""
    truth = np.concatenate([s.truth for s in streams])
    pred = np.concatenate([p for p, _ in preds])
    tp = np.sum((pred == -1) & (truth == -1))
    lat, missed, back, back_missed = [], 0, [], 0
    for s, (p, sugg) in zip(streams, preds, strict=True):
        runs = _runs(s.truth)
        for i, (lab, a, b) in enumerate(runs):
            if lab >= 0:
                hit = np.flatnonzero(sugg[a:b] == lab)
                if len(hit):
                    lat.append(int(hit[0]))
                else:
                    missed += 1
            elif i > 0 and runs[i - 1][0] >= 0:  # the user left a program
                hit = np.flatnonzero(p[a:b] == -1)
                if len(hit):
                    back.append(int(hit[0]))
                else:
                    back_missed += 1
    has_garbage = bool(np.any(truth == -1))  # else precision / recall are not defined
    return {
        "frames": len(truth),
        "accuracy": float(np.mean(pred == truth)),
        "garbage_precision": float(tp / max(1, np.sum(pred == -1))) if has_garbage else None,
        "garbage_recall": float(tp / np.sum(truth == -1)) if has_garbage else None,
        "latency": lat, "missed": missed, "winback": back, "winback_missed": back_missed,
    }


def _fmt_lat(v: list[int], missed: int) -> str:
    if not v:
        return f"- ({missed} never)" if missed else "-"
    s = f"{np.median(v):.0f} / {np.mean(v):.1f}"
    return s + (f" ({missed} never)" if missed else "")


def quality_row(set_name: str, cfg: str, m: dict[str, Any]) -> str:
    """One markdown row of the quality table."""
    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.1f}"

    return (f"| {set_name} | {cfg} | {m['frames']} | {100 * m['accuracy']:.1f} | "
            f"{pct(m['garbage_precision'])} | {pct(m['garbage_recall'])} | "
            f"{_fmt_lat(m['latency'], m['missed'])} | "
            f"{_fmt_lat(m['winback'], m['winback_missed'])} |")


QUALITY_HEAD = (
    "| set | configuration | frames | frame accuracy % | garbage precision % | "
    "garbage recall % | frames to top suggestion (median / mean) | "
    "frames to garbage after leaving (median / mean) |\n|---|---|---|---|---|---|---|---|")


# --------------------------------------------------------------------------- §4.2 set


def sim_set(data: Path | None, n_random: int) -> tuple[dict[str, list[Any]], list[Any], list[Any]]:
    """(recordings per program, the three test sequences, extra random trajectories)."""
    env = PR.make_env()
    if data is not None and data.exists():
        recs, tests = PR.load_dataset(data)
        print(f"§4.2 set: read {data}")
    else:
        print("§4.2 set: recording in the simulator (no dataset.npz given or found)")
        recs = PR.record_programs(env, 4, 0, progress=True)
        tests = [recs["lambda_1"][0], PR.test_sequence_2(env, 7), PR.test_sequence_3(env, 11)]
    extra = [PR.test_sequence_3(env, 100 + i) for i in tqdm(range(n_random), desc="random traj")]
    return recs, tests, extra


def build_sim(recs: dict[str, list[Any]], model_kw: dict[str, Any], net_kw: dict[str, Any],
              hold: tuple[str, int] | None = None) -> Network:
    """lambda_net of the §4.2 set like the script (first execution, then Eq. 13-15 updates),
    optionally without execution `hold` = (program, index)."""
    progs = PR.programs()
    models = []
    for name, rs in recs.items():
        use = [r for i, r in enumerate(rs) if hold != (name, i)]
        m = ProgramModel.from_executions(progs[name], [use[0].execution()], name=name,
                                         **model_kw)
        for r in use[1:]:
            m = m.update(r.execution(), decay=True)
        models.append(m)
    return Network(models, **net_kw)


def sim_quality(recs: dict[str, list[Any]], tests: list[Any], extra: list[Any],
                configs: Sequence[tuple[str, dict, dict, dict]]) -> list[str]:
    """Rows for the §4.2 set: test sequences + random trajectories, and held-out executions."""
    rows = []
    names = list(recs)
    for cfg, mkw, nkw, dkw in tqdm(configs, desc="§4.2 configs"):
        net = build_sim(recs, mkw, nkw)
        streams = [Stream(t.poses, t.program, t.name) for t in [*tests, *extra]]
        preds = [run_decoder(net, s.poses, **dkw) for s in streams]
        rows.append(quality_row(f"§4.2 tests 1-3 + {len(extra)} random trajectories", cfg,
                                metrics(streams, preds)))
        h_streams, h_preds = [], []
        for p, name in enumerate(names):
            for i, r in enumerate(recs[name]):
                net_h = build_sim(recs, mkw, nkw, hold=(name, i))
                h_streams.append(Stream(r.poses, np.full(len(r), p), r.name))
                h_preds.append(run_decoder(net_h, r.poses, **dkw))
        rows.append(quality_row(f"§4.2 held-out executions ({len(h_streams)})", cfg,
                                metrics(h_streams, h_preds)))
    return rows


def floor_sweep(recs: dict[str, list[Any]], tests: list[Any], extra: list[Any]) -> list[str]:
    """The log-floor / abandon trade-off on real env trajectories (the default's justification)."""
    rows = ["| log floor | abandon arcs | random trajectories garbage % | test 2: frames to "
            "garbage after leaving lambda_2 | training executions: frames correct % |",
            "|---|---|---|---|---|"]
    net = build_sim(recs, {}, {})
    randoms = [tests[2], *extra]
    training = [r for rs in recs.values() for r in rs]
    for floor, ab in [(1e-300, None), (1e-300, -30.0), (1e-300, -20.0), (1e-300, -10.0),
                      (1e-50, -20.0), (1e-20, -20.0), (1e-10, -20.0), (1e-20, None)]:
        kw = {"log_floor": math.log(floor), "log_abandon": ab}
        g = np.mean([np.mean(run_decoder(net, t.poses, **kw)[0] == -1) for t in randoms])
        p2, _ = run_decoder(net, tests[1].poses, **kw)
        leg = np.flatnonzero(tests[1].program == -1)
        hit = np.flatnonzero(p2[leg] == -1)
        wb = str(int(hit[0])) if len(hit) else "never"
        acc = np.mean(np.concatenate([run_decoder(net, r.poses, **kw)[0] == r.program
                                      for r in training]))
        rows.append(f"| {floor:.0e} | {'off' if ab is None else f'e^{ab:.0f}'} | "
                    f"{100 * g:.1f} | {wb} | {100 * acc:.1f} |")
    return rows


# --------------------------------------------------------------------------- generated set


BOUNDS = (0.0, 0.0, 15.0, 15.0)
HOME = (1.0, 1.0)


def synth_programs(rng: np.random.Generator, P: int, n_actions: int = 10
                   ) -> list[tuple[list[Any], tuple[float, float, float]]]:
    """P random programs; half of them start at HOME facing east (the dock: shared beginnings),
    half at a random pose."""
    out = []
    for p in range(P):
        if p % 2 == 0:
            start = (*HOME, 0.0)
        else:
            start = (float(rng.uniform(1, 14)), float(rng.uniform(1, 14)),
                     float(rng.uniform(-np.pi, np.pi)))
        st = start[:2]
        out.append((random_program(rng, n_actions, start=st, bounds=BOUNDS), start))
    return out


def synth_execute(rng: np.random.Generator, prog: list[Any], start: tuple[float, float, float]
                  ) -> list[tuple[np.ndarray, np.ndarray]]:
    """One execution with variability (jittered path, start noise, noisy poses)."""
    st = (start[0] + rng.normal(0, 0.05), start[1] + rng.normal(0, 0.05),
          start[2] + rng.normal(0, 0.1))
    return simulate(prog, rng, start=st, home=start[:2], via_jitter=0.1, off_frames=(0, 5))


def synth_set(P: int, seed: int = 1) -> tuple[list[Any], list[list[Any]], list[Stream]]:
    """Programs, 4 training executions each, and one test stream per program (module doc)."""
    rng = np.random.default_rng(seed)
    progs = synth_programs(rng, P)
    train, streams = [], []
    for p, (prog, start) in enumerate(tqdm(progs, desc=f"generated set (P={P})")):
        execs = [synth_execute(rng, prog, start) for _ in range(5)]
        train.append(execs[:4])
        held, _, _ = flatten(execs[4])
        if p % 3 == 2:  # the user abandons the program half-way
            held = held[: max(5, len(held) // 2)]
        a = (float(rng.uniform(1, 14)), float(rng.uniform(1, 14)), float(rng.uniform(-3, 3)))
        walk = random_walk(rng, int(rng.integers(40, 80)), start=a, bounds=BOUNDS)
        drive = np.array(trajectory(Goto(*start[:2]), walk[-1], rng))
        drive[:, 2] = np.arctan2(np.sin(drive[:, 2]), np.cos(drive[:, 2]))
        after = random_walk(rng, 40, start=held[-1], bounds=BOUNDS)
        poses = np.vstack([walk, drive, held, after])
        truth = np.concatenate([np.full(len(walk) + len(drive), -1), np.full(len(held), p),
                                np.full(len(after), -1)])
        streams.append(Stream(poses, truth, f"program {p}"))
    return progs, train, streams


def synth_quality(P: int, configs: Sequence[tuple[str, dict, dict, dict]]) -> list[str]:
    """Rows for the generated set."""
    progs, train, streams = synth_set(P)
    rows = []
    for cfg, mkw, nkw, dkw in configs:
        models = []
        for (prog, _), execs in zip(progs, train, strict=True):
            m = ProgramModel.from_executions(prog, execs[:1], **mkw)
            for ex in execs[1:]:
                m = m.update(ex, decay=True)
            models.append(m)
        net = Network(models, **nkw)
        preds = [run_decoder(net, s.poses, **dkw)
                 for s in tqdm(streams, desc=f"decode {cfg}", leave=False)]
        rows.append(quality_row(f"generated, P={P}, {len(streams)} streams "
                                f"(K={net.n_states})", cfg, metrics(streams, preds)))
    return rows


# --------------------------------------------------------------------------- speed


def speed_network(P: int, seed: int = 2) -> Network:
    """lambda_net of P random programs of 10 actions (one simulated execution each)."""
    rng = np.random.default_rng(seed)
    models = []
    for prog, start in tqdm(synth_programs(rng, P), desc=f"build P={P}", leave=False):
        models.append(ProgramModel.from_executions(prog, [synth_execute(rng, prog, start)]))
    return Network(models)


def speed_stream(net: Network, n: int, seed: int = 3) -> np.ndarray:
    """A stream of n observations: executions of the network's first programs and walks."""
    rng = np.random.default_rng(seed)
    parts = []
    k = 0
    while sum(len(x) for x in parts) < n:
        m = net.models[k % net.n_programs]
        k += 1
        ex = simulate(m.primitives, rng, start=(*HOME, 0.0), home=HOME)
        parts += [flatten(ex)[0], random_walk(rng, 50, start=(7.0, 7.0, 0.0), bounds=BOUNDS)]
    return np.vstack(parts)[:n]


def time_updates(net: Network, poses: np.ndarray) -> np.ndarray:
    """Per-observation latency (s) of IntentionDecoder.update over `poses`."""
    dec = IntentionDecoder(net)
    for o in poses[:20]:
        dec.update(o)
    out = np.empty(len(poses))
    for t, o in enumerate(poses):
        t0 = time.perf_counter()
        dec.update(o)
        out[t] = time.perf_counter() - t0
    return out


def hmmlearn_model(net: Network, log_abandon: float | None) -> Any:
    """hmmlearn's closest equivalent of lambda_net: a BaseHMM whose emissions are lambda_net's
    exact log densities (psi* for s00 / s_p0 / s_pe, `Network.log_emissions`) and whose
    transition matrix is lambda_net's, dense (with the abandon arcs)."""
    from hmmlearn.base import BaseHMM

    class NetworkHMM(BaseHMM):
        def _compute_log_likelihood(self, X: np.ndarray) -> np.ndarray:
            return net.log_emissions(X)[0]

        def _check(self) -> None:  # rows sum to 1 + exp(log_abandon): skip the sum check
            pass

    hmm = NetworkHMM(n_components=net.n_states)
    start = np.zeros(net.n_states)
    start[0] = 1.0
    hmm.startprob_ = start
    hmm.transmat_ = net.transition_matrix(log_abandon)
    return hmm


def time_hmmlearn(net: Network, poses: np.ndarray, stride: int) -> tuple[float, float]:
    """Mean seconds per new frame when re-decoding O[:t] for t = 1..T (sampled every `stride`
    frames), and how often its last state equals the online decoder's q_t."""
    hmm = hmmlearn_model(net, IntentionDecoder(net).log_abandon)
    dec = IntentionDecoder(net)
    online = np.array([dec.update(o).state for o in poses])
    ts, agree = [], []
    for t in tqdm(range(1, len(poses) + 1, stride), desc=f"hmmlearn K={net.n_states}",
                  leave=False):
        t0 = time.perf_counter()
        _, states = hmm.decode(poses[:t], algorithm="viterbi")
        ts.append(time.perf_counter() - t0)
        agree.append(states[-1] == online[t - 1])
    return float(np.mean(ts)), float(np.mean(agree))


def speed(sizes: Sequence[int], hmm_sizes: dict[int, tuple[int, int]], n_obs: int) -> list[str]:
    """The speed table: ours vs hmmlearn re-decoding, same run."""
    rows = ["| P programs | K states | update median µs | p90 µs | mean µs | hmmlearn re-decode "
            "per frame (T frames) | ratio hmmlearn / ours | same q_t % |",
            "|---|---|---|---|---|---|---|---|"]
    for P in sizes:
        net = speed_network(P)
        n = n_obs if P < 10000 else max(200, n_obs // 5)
        lat = time_updates(net, speed_stream(net, n))
        med = float(np.median(lat))
        hm = "n/a"
        ratio = agree = "-"
        if P in hmm_sizes:
            T, stride = hmm_sizes[P]
            per, ag = time_hmmlearn(net, speed_stream(net, T, seed=4), stride)
            hm = f"{1e3 * per:.2f} ms (T={T})"
            ratio = f"{per / med:,.0f}x"
            agree = f"{100 * ag:.0f}"
        else:
            gb = net.n_states ** 2 * 8 / 1e9
            hm = f"not run (dense K x K matrix {gb:,.1f} GB)" if gb > 1 else "not run"
        rows.append(f"| {P:,} | {net.n_states:,} | {1e6 * med:.0f} | "
                    f"{1e6 * np.percentile(lat, 90):.0f} | {1e6 * lat.mean():.0f} | {hm} | "
                    f"{ratio} | {agree} |")
        print(rows[-1], file=sys.stderr, flush=True)  # progress; the table is printed at the end
    return rows


# --------------------------------------------------------------------------- main


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see the module doc."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (about a minute)")
    ap.add_argument("--data", type=Path, default=ROOT / "out/plan_recognition/dataset.npz",
                    help="dataset.npz written by scripts/plan_recognition.py")
    args = ap.parse_args(argv)
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        pinned = f"pinned to CPU {cpu}"
    except (AttributeError, OSError):
        pinned = "not pinned"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cpu_name = platform.processor() or platform.machine()
    print(f"# bench/intention.py{' --quick' if args.quick else ''}: {cpu_name}, "
          f"{os.cpu_count()} CPUs, {pinned}, numpy {np.__version__}, load average {load:.2f}")
    t0 = time.perf_counter()
    configs = [PAPER, OURS, *CANDIDATES]

    recs, tests, extra = sim_set(args.data, 3 if args.quick else 10)
    q_rows = sim_quality(recs, tests, extra, configs)
    sweep = floor_sweep(recs, tests, extra)
    q_rows += synth_quality(20 if args.quick else 100, configs)

    sizes = [3, 10, 100, 1000] if args.quick else [3, 10, 100, 1000, 10000]
    hmm_sizes = {3: (100, 1), 10: (100, 1)} if args.quick else {
        3: (200, 1), 10: (200, 1), 100: (100, 10)}
    s_rows = speed(sizes, hmm_sizes, 500 if args.quick else 2000)

    print("\n## Quality\n")
    print(QUALITY_HEAD)
    print("\n".join(q_rows))
    print("\n## Log floor and abandon arcs on the §4.2 set (defaults otherwise)\n")
    print("\n".join(sweep))
    print("\n## Speed (one core; hmmlearn re-decodes O[:t] at every new frame t, mean over "
          "t = 1..T)\n")
    print("\n".join(s_rows))
    print(f"\nload average now {os.getloadavg()[0]:.2f}; total {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
