"""Faces: the straight, solid sides on the known map a robot can square up against.

The Cye fixed its pose away from the base by crawling into something it knew was there until
both front corners touched (module doc of `cye.envs.area_coverage`). A room's walls are such
faces, and so is every side of a box of furniture that stands on the floor square to the
room (a sofa, a bookshelf): on the owner's map as surely as a wall. Round furniture, chairs
(legs) and overhead boxes (a table top) give none; nor do the unknown obstacles, which the
robot knows only from its bumps.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: A box counts as square to the room when its yaw is within this (rad) of a quarter turn.
SQUARE_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Face:
    """One face: the coordinate `axis` (0: x, 1: y) is `value` across it, it spans [`lo`,
    `hi`] along the other axis, and `outward` is the heading (rad) of a robot facing it."""

    axis: int
    value: float
    lo: float
    hi: float
    outward: float

    @property
    def inward(self) -> np.ndarray:
        """Unit vector from the face into the free floor before it."""
        return -np.array([math.cos(self.outward), math.sin(self.outward)]).round(12)


def room_faces(walls: Sequence[float]) -> tuple[Face, ...]:
    """The four inner faces of a room's walls (x0, y0, x1, y1): south, east, north, west.
    Walls that are not four finite numbers with x0 < x1 and y0 < y1 raise ValueError."""
    try:
        corners = np.asarray(walls, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        corners = np.full(1, np.nan)
    if corners.shape != (4,) or not np.all(np.isfinite(corners)) or not (
        corners[0] < corners[2] and corners[1] < corners[3]
    ):
        raise ValueError(
            "walls must be four finite numbers (x0, y0, x1, y1) with x0 < x1 and y0 < y1, "
            f"got {walls!r}"
        )
    x0, y0, x1, y1 = (float(v) for v in corners)
    half = 0.5 * math.pi
    return (
        Face(1, y0, x0, x1, -half),
        Face(0, x1, y0, y1, 0.0),
        Face(1, y1, x0, x1, half),
        Face(0, x0, y0, y1, math.pi),
    )


def furniture_faces(furniture: Iterable[dict[str, Any]], height: float) -> tuple[Face, ...]:
    """The four faces of every box of `furniture` (a room file's entries) that reaches below
    `height` (m: the robot's lid; higher ones it drives under) and stands square to the room.
    A face inside another box (the sofa's seat against its back) is listed too: nothing can
    reach it, and a robot looking for a face ahead of it finds the nearer one. A height that
    is not a finite number raises ValueError."""
    if not math.isfinite(height):
        raise ValueError(f"height must be a finite number (m), got {height}")
    out: list[Face] = []
    half = 0.5 * math.pi
    for item in furniture:
        if item.get("type") != "box":
            continue
        (cx, cy, cz), (hx, hy, hz) = item["pos"], item["size"]
        if cz - hz > height:
            continue
        quarter = float(item.get("yaw", 0.0)) / half
        if abs(quarter - round(quarter)) * half > SQUARE_TOLERANCE:
            continue
        if round(quarter) % 2:
            hx, hy = hy, hx
        out += [
            Face(0, cx - hx, cy - hy, cy + hy, 0.0),  # west side: faced heading east
            Face(0, cx + hx, cy - hy, cy + hy, math.pi),
            Face(1, cy - hy, cx - hx, cx + hx, half),
            Face(1, cy + hy, cx - hx, cx + hx, -half),
        ]
    return tuple(out)
