"""Shared fixtures. MuJoCo renders headless through EGL here (OSMesa fails)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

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


@pytest.fixture(scope="module")
def one_torch_thread():
    """Run a module's torch code on one intra-op thread (see recognition/classifier.py)."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def synthetic_gestures(n_per_class, *, seed, D=6, noise=0.35, gain=None, offset=None):
    """Three time-warped trajectory classes in D channels, 30-90 frames each."""
    rng = np.random.default_rng(seed)
    X, y = [], []
    for c, name in enumerate(["circle", "swipe", "zigzag"]):
        for _ in range(n_per_class):
            T = int(rng.integers(30, 90))
            u = np.linspace(0.0, 1.0, T)
            w = u + 0.12 * np.sin(np.pi * u) * rng.uniform(-1, 1)  # speed changes
            if c == 0:
                base = [np.sin(2 * np.pi * w), np.cos(2 * np.pi * w), w]
            elif c == 1:
                base = [np.cos(2 * np.pi * w), np.sin(2 * np.pi * w), 1 - w]
            else:
                base = [np.sin(4 * np.pi * w), w, np.cos(np.pi * w)]
            base = np.stack(base + [0.5 * b for b in base], 1)[:, :D]
            x = base * rng.uniform(0.8, 1.2) + noise * rng.normal(size=(T, D))
            if gain is not None:
                x = x * gain + offset
            X.append(x)
            y.append(name)
    return X, np.array(y)
