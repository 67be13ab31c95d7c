"""The 2-D map picture: known map, unknown obstacles once bumped, trajectory, coverage, plan.

Drawn with numpy and Pillow (fast enough to be a video frame); `save_map_png` writes it.
"""

from __future__ import annotations

import math
from pathlib import Path as FilePath
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image, ImageDraw

if TYPE_CHECKING:
    from cye.envs.cye_env import CyeEnv

FLOOR = (236, 230, 218)
KNOWN = (90, 90, 96)
CLEANED = (140, 200, 140)
BUMPED = (220, 60, 50)
UNKNOWN_TRUTH = (240, 170, 160)
TRUE_PATH = (40, 40, 40)
ODOM_PATH = (230, 140, 20)
PLAN = (40, 110, 230)
ROBOT = (245, 200, 25)


def render_map(env: CyeEnv, scale: int = 4) -> np.ndarray:
    """RGB image of the room, `scale` pixels per map cell, north up."""
    known = env.known_map
    cov = env.coverage
    ny, nx = known.shape
    img = np.empty((ny, nx, 3), dtype=np.uint8)
    img[:] = FLOOR
    img[cov.cleaned & cov.free] = CLEANED
    img[known.occupied] = KNOWN
    learned = env.nav.grid.occupied & ~known.occupied
    img[learned] = BUMPED
    img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)[::-1]  # row 0 = north
    pil = Image.fromarray(img)
    draw = ImageDraw.Draw(pil)
    res = known.resolution

    def px(x: float, y: float) -> tuple[float, float]:
        return (x / res * scale, (ny - y / res) * scale)

    for x, y, hx, hy in env.unknown_obstacles:  # truth, drawn faintly: the robot may not know it
        draw.rectangle([px(x - hx, y + hy), px(x + hx, y - hy)], outline=UNKNOWN_TRUTH, width=2)
    path = env.planned_path
    if path is not None and len(path) > 1:
        draw.line([px(*p) for p in np.asarray(path)], fill=PLAN, width=2)
    for traj, colour in ((env.odometry_trajectory, ODOM_PATH), (env.true_trajectory, TRUE_PATH)):
        if len(traj) > 1:
            draw.line([px(p[0], p[1]) for p in traj], fill=colour, width=2)
    x, y, th = env.true_trajectory[-1] if env.true_trajectory else (0.0, 0.0, 0.0)
    c, s = math.cos(th), math.sin(th)
    corners = [(0.125, 0.205), (0.125, -0.205), (-0.125, -0.205), (-0.125, 0.205)]
    draw.polygon(
        [px(x + c * u - s * v, y + s * u + c * v) for u, v in corners],
        fill=ROBOT,
        outline=(0, 0, 0),
    )
    draw.line([px(x, y), px(x + 0.25 * c, y + 0.25 * s)], fill=(0, 0, 0), width=2)
    dx, dy, _ = env.world.room.dock
    draw.rectangle([px(dx - 0.3, dy + 0.28), px(dx + 0.3, dy - 0.28)], outline=PLAN, width=1)
    return np.asarray(pil)


def save_map_png(env: CyeEnv, path: str | FilePath, scale: int = 4) -> FilePath:
    """Write the map picture to `path` (PNG) and return the path."""
    path = FilePath(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(render_map(env, scale)).save(path)
    return path
