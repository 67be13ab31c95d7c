"""The `cye` console command.

``cye demo`` runs the main demo on its embedded defaults: a scripted run in the living room
(vacuum on, cover two free areas, go home), writing a map picture and a GIF of the top camera.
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the `cye` command."""
    parser = argparse.ArgumentParser(prog="cye", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="scripted vacuuming run: map PNG + GIF")
    demo.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--frame-every", type=int, default=5, help="decision steps per GIF frame")
    demo.add_argument("--max-steps", type=int, default=6000)
    demo.add_argument("--no-video", action="store_true", help="skip the GIF")
    demo.set_defaults(func=_demo)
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
