"""Shared fixtures. MuJoCo renders headless through EGL here (OSMesa fails)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import pytest  # noqa: E402

import cye  # noqa: E402,F401  (registers the envs)
from cye.types import Continue, PrimitiveStatus  # noqa: E402


def run_until_done(env, primitive, max_steps=3000):
    """Step `primitive`, then Continue until it stops running; return (obs, info, steps)."""
    obs, _, _, _, info = env.step(primitive)
    steps = 1
    while obs["status"] == PrimitiveStatus.RUNNING and steps < max_steps:
        obs, _, _, _, info = env.step(Continue())
        steps += 1
    return obs, info, steps


@pytest.fixture
def living_room():
    env = gym.make("cye/Interactive-v0").unwrapped
    yield env
    env.close()


@pytest.fixture
def empty_room():
    env = gym.make("cye/Interactive-v0", room="empty_room").unwrapped
    yield env
    env.close()
