"""The `cye` console command.

``cye demo`` runs the main demo on its embedded defaults: scenario 1 of the paper (Fig. 7), from
signals: a simulated user speaks (espeak-ng) and gestures (two simulated data gloves) to the
multimodal agent, which programs "Program One", executes it and is waived round a box that is
not on the robot's map. ``cye demo scenario2`` is Fig. 8 (vacuum an area shown with two hands),
``cye demo vacuum`` the scripted vacuuming run (vacuum on, cover two free areas, go home). Each
writes a map picture and a GIF; the scenarios also a log of what was heard, understood and done.
``cye interactive`` is a terminal session: type commands and floor positions, see the map.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the command imports its heavy dependencies only when it runs
    import numpy as np

    from cye.envs.cye_env import CyeEnv


def _frame(env: CyeEnv) -> np.ndarray:
    """A GIF frame: the top camera beside the robot's map (cleaned floor, plan, trajectory)."""
    import numpy as np

    from cye.envs.map_render import render_map

    return np.hstack([env.render_camera("top"), render_map(env, scale=2)])


def _demo(args: argparse.Namespace) -> int:
    if args.which != "vacuum":
        return _demo_scenario(args)
    return _demo_vacuum(args)


def _demo_scenario(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tqdm import tqdm

    from cye.scenarios import run_scenario, scenario1, scenario2

    build = scenario1 if args.which == "scenario1" else scenario2
    sc = build(args.seed, stop_probe=args.stop)
    with tqdm(desc=args.which, unit="sim s", bar_format="{desc}: {postfix}") as bar:

        def progress(phase: str, t: float) -> None:
            bar.set_postfix_str(f"{phase} t={t:.1f} s")

        result = run_scenario(sc, out=args.out, video=not args.no_video,
                              frame_every=args.frame_every, progress=progress)
    print("\n".join(result.log))
    print("wrote " + ", ".join(str(p) for p in result.files))
    return 0 if result.success else 1


def _demo_vacuum(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym
    import imageio.v3 as iio
    from tqdm import tqdm

    import cye  # noqa: F401  (registers the envs)
    from cye.envs.map_render import save_map_png
    from cye.types import AreaCoverage, Continue, GoHome, PrimitiveStatus, Vacuum

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = gym.make("cye/Vacuum-v0", render_mode="rgb_array", width=240, height=200).unwrapped
    env.reset(seed=args.seed)
    script = [
        Vacuum(on=True),
        AreaCoverage(x0=1.0, y0=1.3, x1=2.4, y1=2.1),
        AreaCoverage(x0=4.3, y0=0.4, x1=5.2, y1=1.5),
        Vacuum(on=False),
        GoHome(),
    ]
    frames, log = [], []
    steps = 0
    with tqdm(total=len(script), desc="demo", unit="primitive") as bar:
        for primitive in script:
            obs, _, _, _, info = env.step(primitive)
            steps += 1
            while obs["status"] == PrimitiveStatus.RUNNING and steps < args.max_steps:
                if steps % args.frame_every == 0:
                    frames.append(_frame(env))
                obs, _, _, _, info = env.step(Continue())
                steps += 1
            done = [e for e in info["events"] if e["kind"] == primitive.kind] or [
                {"status": info["primitive"]["status"], "error": info["primitive"]["error"]}
            ]
            error = done[-1].get("error")
            log.append(
                f"t={info['sim_time']:7.1f}s  {primitive}  -> {done[-1]['status']}"
                + (f" ({error})" if error else "")
            )
            bar.update()
    frames.append(_frame(env))
    map_path = save_map_png(env, out / "map.png")
    gif_path = out / "run.gif"
    if not args.no_video:
        iio.imwrite(
            gif_path, frames, duration=1000 * args.frame_every * env.decision_period / 4, loop=0
        )
    print("\n".join(log))
    print(
        f"cleaned {100 * info['coverage']:.1f} % of the free floor in {info['sim_time']:.0f} s "
        f"of sim time, {info['collisions']} collision step(s), {info['bumps']} bump(s)"
    )
    print(f"wrote {map_path}" + ("" if args.no_video else f" and {gif_path}"))
    env.close()
    return 0


def _train(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from cye.training import (
        TrainConfig,
        TrainingError,
        parse_hyperparams,
        tensorboard_available,
        train,
    )

    try:
        cfg = TrainConfig(
            algo=args.algo,
            env_id=args.env,
            timesteps=args.timesteps,
            seed=args.seed,
            wrapper=args.wrapper,
            n_envs=args.n_envs,
            out=args.out or f"runs/{args.algo}-{args.wrapper}-s{args.seed}",
            resume=args.resume,
            semi_mdp=args.semi_mdp,
            coverage_map=args.coverage_map,
            env_kwargs={
                **parse_hyperparams(args.env_kwargs, "--env-kwargs"),
                **({"room": args.room} if args.room else {}),
            },
            hyperparams=parse_hyperparams(args.hp, "--hp"),
            checkpoint_every=args.checkpoint_every,
            max_minutes=args.max_minutes,
            progress=not args.no_progress,
        )
        result = train(cfg)
    except TrainingError as err:
        print(f"cye train: {err}", file=sys.stderr)
        return 2
    print(
        f"trained {result.timesteps} agent steps ({result.episodes} episodes) in "
        f"{result.wall_s / 60:.1f} min"
        + (" (stopped by --max-minutes)" if result.stopped_by_clock else "")
    )
    logs = result.out / "logs"
    print(
        f"wrote {result.model_path}, checkpoints in {result.out / 'checkpoints'}, logs in {logs}"
        + (f" (tensorboard --logdir {logs})" if tensorboard_available() else " (CSV)")
    )
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from cye.evaluation import EvaluationError, run_evaluation
    from cye.training import TrainingError

    try:
        report = run_evaluation(
            out=args.out,
            seeds=args.seeds,
            baselines=args.baselines,
            ppo_discrete=args.ppo_discrete,
            ppo_lowlevel=args.ppo_lowlevel,
            horizon_s=args.horizon,
            room=args.room,
            workers=args.workers,
            deterministic=args.deterministic,
        )
    except (EvaluationError, TrainingError) as err:
        print(f"cye evaluate: {err}", file=sys.stderr)
        return 2
    print(report.table_markdown())
    print(f"wrote {', '.join(str(p) for p in report.files)}")
    return 0


def _interactive(args: argparse.Namespace) -> int:
    from cye.interactive import main as interactive_main

    return interactive_main(args)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the `cye` command."""
    parser = argparse.ArgumentParser(prog="cye", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo",
        help="the paper's scenarios from speech and glove signals (or the vacuuming run)",
        description="scenario1 (default): Fig. 7, program two via-points, execute, waive round "
        "a box; scenario2: Fig. 8, vacuum an area shown with two hands; vacuum: the scripted "
        "vacuuming run. Writes map PNGs, a GIF and (scenarios) log.txt; exits 1 if a "
        "scenario's checks fail.",
    )
    demo.add_argument("which", nargs="?", default="scenario1",
                      choices=("scenario1", "scenario2", "vacuum"))
    demo.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    demo.add_argument("--seed", type=int, default=0, help="scenario variation (voice, user, ...)")
    demo.add_argument("--frame-every", type=int, default=5, help="decision steps per GIF frame")
    demo.add_argument("--max-steps", type=int, default=6000, help="vacuum run: step limit")
    demo.add_argument("--no-video", action="store_true", help="skip the GIF")
    demo.add_argument("--stop", choices=("word", "fists"), default=None,
                      help="scenarios: the user also stops the execution once (and resumes it)")
    demo.set_defaults(func=_demo)

    ia = sub.add_parser(
        "interactive",
        help="drive the agent from the terminal: commands, WAV files, floor positions",
        description="One command per line: spoken commands typed ('program one'), WAV file "
        "paths, 'point X Y', 'point X1 Y1 and X2 Y2', 'waive DEG [xN]', 'fists', '+' to "
        "join, 'box X Y' / 'box clear' (a box the robot's map lacks), 'wait S', 'run', "
        "'stack', 'help', 'quit'. Writes OUT/map.png after each.",
    )
    ia.add_argument("--out", default="out/interactive", help="where map.png goes")
    ia.add_argument("--seed", type=int, default=0)
    ia.add_argument("--symbols", action="store_true",
                    help="gestures as symbols (no simulated gloves, no gesture recogniser)")
    ia.add_argument("--speak", action="store_true",
                    help="typed commands are spoken by espeak-ng and recognised from audio")
    ia.add_argument("--voice", default="en-us", help="espeak-ng voice for --speak")
    ia.add_argument("--user-at", type=float, nargs=2, default=(3.0, 3.5), metavar=("X", "Y"),
                    help="where the gloved user stands (default: 3.0 3.5)")
    ia.add_argument("--obstacle", type=float, nargs=2, action="extend", default=[],
                    metavar=("X", "Y"), help="a box that is not on the robot's map (repeatable)")
    ia.add_argument("--library", default=None, help="program library JSON (kept between runs)")
    ia.set_defaults(func=_interactive)

    tr = sub.add_parser(
        "train",
        help="train an SB3 agent (PPO, A2C, DQN) on a cye env",
        description="Train PPO, A2C or DQN on a flat action wrapper of a cye env, in parallel "
        "worker processes, with checkpoints (SB3 zips), TensorBoard/CSV logs and Monitor "
        "learning curves. Load checkpoints only from sources you trust.",
    )
    tr.add_argument("--algo", default="ppo", help="ppo, a2c or dqn (default: ppo)")
    tr.add_argument("--env", default="cye/Vacuum-v0", help="env id (default: cye/Vacuum-v0)")
    tr.add_argument(
        "--timesteps",
        type=int,
        default=20_000,
        help="total agent steps of the run, a resumed one included (default: 20000)",
    )
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument(
        "--wrapper",
        default="discrete",
        help="discrete, box or lowlevel (Move/Turn only) (default: discrete)",
    )
    tr.add_argument("--n-envs", type=int, default=2, help="worker processes (default: 2)")
    tr.add_argument("--out", default=None, help="run folder (default: runs/ALGO-WRAPPER-sSEED)")
    tr.add_argument("--resume", default=None, metavar="CKPT", help="SB3 zip to resume from")
    tr.add_argument(
        "--no-semi-mdp",
        dest="semi_mdp",
        action="store_false",
        help="one agent step = one 0.2 s decision period (default: a primitive runs to completion)",
    )
    tr.add_argument(
        "--no-coverage-map",
        dest="coverage_map",
        action="store_false",
        help="leave the cleaned-floor map out of the observation",
    )
    tr.add_argument("--room", default=None, help="living_room (default), empty_room or a JSON")
    tr.add_argument(
        "--env-kwargs",
        nargs="*",
        metavar="KEY=VALUE",
        help="env constructor arguments (JSON values), e.g. collision_penalty=0.005",
    )
    tr.add_argument(
        "--hp", nargs="*", metavar="KEY=VALUE", help="SB3 hyper-parameters (JSON values)"
    )
    tr.add_argument(
        "--checkpoint-every", type=int, default=2_000, help="agent steps (default: 2000)"
    )
    tr.add_argument("--max-minutes", type=float, default=None, help="stop after this wall time")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.set_defaults(func=_train)

    ev = sub.add_parser(
        "evaluate",
        help="coverage against sim time for the baselines: random, scripted, PPO",
        description="Run the baselines on the same seeds for the same sim time: random "
        "primitives, the scripted user program (AreaCoverage over the room's free rectangles), "
        "and PPO runs (cye train) on the discrete primitives and on Move/Turn only. Writes a "
        "table, results.json, coverage-vs-time, learning-curve and coverage-map PNGs.",
    )
    ev.add_argument("--out", default="out/evaluate", help="output folder (default: out/evaluate)")
    ev.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ev.add_argument(
        "--baselines",
        nargs="+",
        default=None,
        help="subset of: random scripted ppo-discrete ppo-lowlevel (default: all "
        "that are available)",
    )
    ev.add_argument(
        "--ppo-discrete",
        default=None,
        metavar="RUN_OR_ZIP",
        help="run folder or SB3 zip of PPO on --wrapper discrete",
    )
    ev.add_argument(
        "--ppo-lowlevel",
        default=None,
        metavar="RUN_OR_ZIP",
        help="run folder or SB3 zip of PPO on --wrapper lowlevel",
    )
    ev.add_argument("--horizon", type=float, default=600.0, help="sim seconds per episode (600)")
    ev.add_argument("--room", default=None, help="living_room (default) or empty_room")
    ev.add_argument("--workers", type=int, default=2, help="episodes run in parallel (2)")
    ev.add_argument(
        "--deterministic",
        action="store_true",
        help="PPO takes its most likely action (default: samples its policy, as in training)",
    )
    ev.set_defaults(func=_evaluate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `cye` console command."""
    args = build_parser().parse_args(argv)
    if getattr(args, "frame_every", 1) < 1:
        print("cye: --frame-every must be >= 1", file=sys.stderr)
        return 2
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
