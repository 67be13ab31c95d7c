"""Env throughput: raw MuJoCo vs the env, per wrapper, and Goto planning time (issue 2).

Everything is measured side by side in one run, so the ratios hold on a noisy machine:
  python bench/env_throughput.py [--seconds 3]
Goals: env cost <= 1.5x raw physics while a plain velocity primitive is active; a Goto plan
across the room < 5 ms.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402

import cye  # noqa: E402,F401
from cye.envs.wrappers import BoxPrimitives, DiscretePrimitives, RunToCompletion  # noqa: E402
from cye.types import Continue, Goto, Move  # noqa: E402


def timed(fn, seconds: float) -> tuple[int, float]:
    """Call fn() until `seconds` pass; return (calls, elapsed)."""
    n, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        fn()
        n += 1
    return n, elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    args = parser.parse_args()

    env = gym.make("cye/Interactive-v0").unwrapped
    env.reset(seed=0, options={"start": (1.0, 2.5, 0.0)})
    per_step = env.ticks * env.substeps
    m, d = env.model, env.data

    # raw physics of the very same model, driving straight like the Move below
    raw_data = mujoco.MjData(m)
    raw_data.qpos[:] = d.qpos
    raw_data.ctrl[:] = 4.0

    def raw_chunk() -> None:
        mujoco.mj_step(m, raw_data, nstep=per_step)
        if raw_data.qpos[0] > 5.0:
            raw_data.qpos[:] = d.qpos

    def raw_loop() -> None:
        for _ in range(per_step):
            mujoco.mj_step(m, raw_data)
        if raw_data.qpos[0] > 5.0:
            raw_data.qpos[:] = d.qpos

    def env_move() -> None:
        obs, *_ = env.step(Continue())
        if obs["pose"][0] > 5.0 or obs["status"] != 1:
            env.reset(seed=0, options={"start": (1.0, 2.5, 0.0)})
            env.step(Move(v=0.26, duration=60.0))

    env.step(Move(v=0.26, duration=60.0))
    # interleave short rounds of raw physics and env, so that load from other processes hits
    # both alike; the ratio is taken per round and its median reported
    rounds = max(3, int(args.seconds / 0.3))
    chunk, loop, envs, ratios = [], [], [], []
    for _ in range(rounds):
        n, t = timed(raw_chunk, 0.1)
        chunk.append(n * per_step / t)
        n, t = timed(raw_loop, 0.1)
        loop.append(n * per_step / t)
        n, t = timed(env_move, 0.1)
        envs.append(n * per_step / t)
        ratios.append(chunk[-1] / envs[-1])
    raw_sps = statistics.median(chunk)
    raw_loop_sps = statistics.median(loop)
    env_sps = statistics.median(envs)
    ratio = statistics.median(ratios)
    native_steps = env_sps / per_step

    rows = [("native (Move active)", native_steps)]
    for name, wrapper, action in (
        ("DiscretePrimitives", DiscretePrimitives, 0),
        ("BoxPrimitives", BoxPrimitives, None),
    ):
        wenv = wrapper(gym.make("cye/Vacuum-v0"))
        wenv.reset(seed=0)
        act = action if action is not None else wenv.action_space.sample()
        n, t = timed(lambda w=wenv, a=act: w.step(a), args.seconds)
        rows.append((name, n / t))

    semi = RunToCompletion(gym.make("cye/Interactive-v0").unwrapped)
    semi.reset(seed=0)
    goals = [Goto(x=5.0, y=1.0), Goto(x=1.2, y=2.5)]
    sim_time = 0.0

    def semi_step(k=[0]) -> None:  # noqa: B006  (a counter)
        nonlocal sim_time
        *_, info = semi.step(goals[k[0] % 2])
        sim_time += info["elapsed_time"]
        k[0] += 1

    n, t = timed(semi_step, args.seconds)
    rows.append(("RunToCompletion (Goto legs)", n / t))

    plan_times, plan_cpu = [], []
    dock = env.world.room.dock
    for _ in range(200):
        start, cpu = time.perf_counter(), time.process_time()
        env.nav.plan(dock[:2], (5.3, 4.0))
        plan_times.append(time.perf_counter() - start)
        plan_cpu.append(time.process_time() - cpu)
    plan_ms = 1e3 * statistics.median(plan_times)
    # CPU time is what the planner itself costs; wall time also counts waiting for a core
    plan_cpu_ms = 1e3 * sum(plan_cpu) / len(plan_cpu)

    print(
        f"machine: {platform.machine()} {platform.processor() or ''} "
        f"python {platform.python_version()}"
        f" mujoco {mujoco.__version__} cores {os.cpu_count()}"
    )
    print(
        f"model: timestep {m.opt.timestep} s, {per_step} physics steps per env step "
        f"({env.ticks} control ticks x {env.substeps})"
    )
    print(f"raw mj_step, nstep chunks     : {raw_sps:12,.0f} physics steps/s")
    print(f"raw mj_step, python loop      : {raw_loop_sps:12,.0f} physics steps/s")
    print(f"env physics (Move active)     : {env_sps:12,.0f} physics steps/s")
    print(f"ratio env cost / raw (chunks) : {ratio:12.2f}x   (goal <= 1.5; {rounds} rounds)")
    print(f"ratio env cost / raw (loop)   : {raw_loop_sps / env_sps:12.2f}x")
    for name, rate in rows:
        print(f"env.step/s {name:<27}: {rate:10,.0f}")
    print(f"RunToCompletion sim time/wall : {sim_time / args.seconds:10,.0f}x real time")
    print(f"Goto plan dock -> far corner  : {plan_ms:10.2f} ms wall, median of 200  (goal < 5)")
    print(f"                     CPU time : {plan_cpu_ms:10.2f} ms mean of 200")
    print(f"load average during the run   : {os.getloadavg()[0]:10.2f} (on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
