"""Whole-area coverage plans: edge passes along the boundaries, boustrophedon cells inside.

The Cye tows its nozzle 0.39 m behind the axle on a wagon that swings when it turns in place,
so plain boustrophedon lanes leave a band along every wall: the robot must turn well before a
wall, and its nozzle never reaches the wall ahead. A plan here has three kinds of pass:

* **edge passes** follow the boundary of the free floor at a fixed offset (a wall-following
  run, its corners rounded to `corner_radius` so the robot arcs round them instead of turning
  in place next to a wall); they clean the bands lanes cannot reach;
* **side passes** are straight runs beside each straight side of that boundary, nothing
  rounded: they reach recesses and gaps the rounding drops, and go into corners;
* **cells** of a boustrophedon cell decomposition (Choset & Pignon 1997), computed at lane
  resolution: parallel lanes one lane width apart are clipped to the floor where the robot can
  turn in place (`lane_margin` from everything), and consecutive lanes whose free intervals
  overlap one-to-one form a cell, swept back and forth with short hops between lanes; a split
  or merge of the free intervals (an obstacle's leading or trailing edge) starts new cells.

Passes are trimmed to what still needs cleaning: `need` (a boolean grid, e.g. the target's
free floor minus what the robot believes it has swept), so a plan can be recomputed at any time
(after a bump, after a trip to the dock) and covers only the rest. `order_passes` orders them
greedily by the transit from where the robot is, choosing each pass's direction and entry.

Shapely does the geometry; the grid is the robot's map (`OccupancyGrid`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import LineString, box
from shapely.geometry.base import BaseGeometry

from .coverage_plan import free_space_of, line_intervals
from .faces import Face
from .occupancy import OccupancyGrid

__all__ = [
    "Cell",
    "EdgePass",
    "Pass",
    "WallRun",
    "edge_passes",
    "lane_cells",
    "order_passes",
    "side_passes",
    "still_needed",
    "wall_runs",
]

#: Needed stretches closer than this (m) along a pass are driven as one.
MERGE_GAP = 0.4
#: Stretches shorter than this (m) are not worth a pass.
MIN_RUN = 0.25
#: Sampling step (m) along passes when testing what still needs cleaning.
SAMPLE = 0.05
#: How far (m) past a clipped run's end it looks for what stopped it.
PAST_END = 0.03
#: A cell carrying on with a lane (`order_passes`) is entered no more than this (m) behind
#: where the robot stands, along the lane's heading (beyond that: past what it ran into).
CARRY_ON_BEHIND = 0.3


@dataclass(frozen=True)
class EdgePass:
    """A run along a boundary: a polyline (N, 2) driven in either direction."""

    path: np.ndarray

    @property
    def length(self) -> float:
        """Length of the polyline (m)."""
        return float(np.hypot(*np.diff(self.path, axis=0).T).sum())

    def variants(self) -> list[np.ndarray]:
        """The ways to drive it: forwards or backwards."""
        return [self.path, self.path[::-1]]


@dataclass(frozen=True)
class WallRun(EdgePass):
    """A straight run beside a face (a room wall, a side of a sofa), close enough for the
    nozzle to reach the band along it, begun with a wall fix against that same `face`
    (`wall_runs`)."""

    face: Face


@dataclass(frozen=True)
class Cell:
    """A boustrophedon cell: consecutive lanes, swept back and forth.

    Each stretch is (offset, need_lo, need_hi, free_lo, free_hi) along the lane `axis`: the
    lane at `offset` must sweep [need_lo, need_hi] and may run within [free_lo, free_hi]. A
    lane is driven from `start_extend` before its needed stretch to `extend` beyond it (the
    nozzle trails the robot), so the lanes depend on the direction they are driven in.
    """

    stretches: tuple[tuple[float, float, float, float, float], ...]
    axis: int
    extend: float = 0.39
    start_extend: float = 0.39

    def _lane(self, stretch: tuple[float, ...], forward: bool) -> np.ndarray:
        off, lo, hi, f_lo, f_hi = stretch
        if forward:
            s, e = max(lo - self.start_extend, f_lo), min(hi + self.extend, f_hi)
        else:
            s, e = min(hi + self.start_extend, f_hi), max(lo - self.extend, f_lo)
        pts = [(s, off), (e, off)] if self.axis == 0 else [(off, s), (off, e)]
        return np.array(pts, dtype=float)

    @property
    def lanes(self) -> tuple[np.ndarray, ...]:
        """The lanes of the first variant (first lane forwards, then alternating)."""
        return self.variants()[0]

    @property
    def length(self) -> float:
        """Total lane length (m) of the first variant."""
        return float(sum(np.hypot(*(lane[1] - lane[0])) for lane in self.lanes))

    def variants(self) -> list[tuple[np.ndarray, ...]]:
        """Sweep from either end of the cell, the first lane either way (lanes alternate)."""
        out = []
        for order in (self.stretches, self.stretches[::-1]):
            for first in (True, False):
                out.append(
                    tuple(self._lane(st, (k % 2 == 0) == first) for k, st in enumerate(order))
                )
        return out


Pass = EdgePass | Cell


# ----------------------------------------------------------------------------- sampling
def _needed(need: np.ndarray, grid: OccupancyGrid, pts: np.ndarray) -> np.ndarray:
    """For each point (N, 2): whether its cell still needs cleaning (off-grid: no)."""
    res = grid.resolution
    cols = np.floor((pts[:, 0] - grid.origin[0]) / res).astype(np.intp)
    rows = np.floor((pts[:, 1] - grid.origin[1]) / res).astype(np.intp)
    ny, nx = need.shape
    ok = (rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)
    out = np.zeros(len(pts), dtype=bool)
    out[ok] = need[rows[ok], cols[ok]]
    return out


def _runs(
    flags: np.ndarray, s: np.ndarray, gap: float, min_len: float
) -> list[tuple[float, float]]:
    """Stretches [s_lo, s_hi] of arc length where `flags` is True, merged across gaps < `gap`."""
    idx = np.flatnonzero(flags)
    if len(idx) == 0:
        return []
    runs: list[list[float]] = [[s[idx[0]], s[idx[0]]]]
    for i in idx[1:]:
        if s[i] - runs[-1][1] <= gap:
            runs[-1][1] = s[i]
        else:
            runs.append([s[i], s[i]])
    return [(lo, hi) for lo, hi in runs if hi - lo >= min_len]


def _band_needed(
    line: LineString, need: np.ndarray, grid: OccupancyGrid, half_band: float
) -> tuple[np.ndarray, np.ndarray]:
    """Arc-length samples along `line` and whether the band of +-`half_band` there needs it."""
    length = line.length
    n = max(2, int(math.ceil(length / SAMPLE)) + 1)
    s = np.linspace(0.0, length, n)
    pts = shapely.get_coordinates(shapely.line_interpolate_point(line, s))
    ahead = shapely.get_coordinates(
        shapely.line_interpolate_point(line, np.minimum(s + 0.01, length))
    )
    behind = shapely.get_coordinates(
        shapely.line_interpolate_point(line, np.maximum(s - 0.01, 0.0))
    )
    tangent = ahead - behind
    tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-12)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    flags = np.zeros(n, dtype=bool)
    for k in np.linspace(-half_band, half_band, 5):
        flags |= _needed(need, grid, pts + k * normal)
    return s, flags


# ----------------------------------------------------------------------------- edges
def edge_passes(
    grid: OccupancyGrid,
    need: np.ndarray,
    offsets: Sequence[float],
    *,
    region: BaseGeometry | None = None,
    corner_radius: float = 0.35,
    band: float = 0.24,
    extend: float = 0.39,
    corner_keepout: float = 0.3,
    max_island: float = 6.0,
    island_offset: float = 0.4,
    free: BaseGeometry | None = None,
) -> list[EdgePass]:
    """Runs along the free floor's boundary at each of `offsets` (m) from it.

    The boundary path at offset d is the boundary of the free floor eroded by d, with its
    corners rounded to `corner_radius` (an opening). Only the parts within `region` (e.g. the
    target rectangle, grown a little) are kept, and of those only the stretches whose band
    (+- `band` / 2 around the path) still has `need`ed cells; each stretch is extended by
    `extend` (the nozzle's trailing distance) along the path at both ends, so whichever way it
    is driven the nozzle gets to its end. Where the path bends (a corner: more than 20 degrees
    within 0.8 m) it is left out, `corner_keepout` m either side: the robot arcs round a corner
    with its wagon swinging wide, so edge runs are straight and the robot joins and leaves them
    at a slant, away from the wall. A loop without corners (round a pillar), or round a small
    island (a chair: at most `max_island` m round, at offsets of at least `island_offset`, where
    the wagon cutting the bends stays clear) is driven whole.
    """
    free = free_space_of(grid) if free is None else free
    out: list[EdgePass] = []
    for d in offsets:
        body = free.buffer(-(d + corner_radius), quad_segs=8).buffer(corner_radius, quad_segs=8)
        if body.is_empty:
            continue
        rings = []
        for poly in shapely.get_parts(body):
            rings.append(poly.exterior)
            rings.extend(poly.interiors)
        for ring in rings:
            line = LineString(ring.coords)
            pieces = [line] if region is None else _parts(line.intersection(region))
            for piece in pieces:
                if piece.length < MIN_RUN:
                    continue
                closed = piece.is_ring
                s, flags = _band_needed(piece, need, grid, band / 2)
                straight = _straight(piece, s, closed, corner_keepout)
                island = closed and piece.length <= max_island and d >= island_offset
                if closed and (straight.all() or island):
                    runs = _runs(flags, s, MERGE_GAP, MIN_RUN)
                    if runs and runs[0][0] <= SAMPLE and runs[-1][1] >= piece.length - SAMPLE:
                        if len(runs) == 1:  # the whole loop, once round and a little more
                            path = _substring(piece, 0.0, piece.length + extend, closed=True)
                            out.append(EdgePass(path))
                            continue
                        lo, _ = runs.pop(0)  # a stretch across the ring's start: join its ends
                        runs[-1] = (runs[-1][0], piece.length + lo)
                    for lo, hi in runs:
                        path = _substring(piece, lo - extend, hi + extend, closed=True)
                        out.append(EdgePass(path))
                    continue
                # straight stretches only (corners are arcs the swinging wagon may hit)
                for s_lo, s_hi in _runs(straight, s, 1.5 * SAMPLE, MIN_RUN):
                    inside = (s >= s_lo) & (s <= s_hi)
                    for lo, hi in _runs(flags & inside, s, MERGE_GAP, MIN_RUN):
                        a, b = max(lo - extend, s_lo), min(hi + extend, s_hi)
                        out.append(EdgePass(_substring(piece, a, b, closed=False)))
    return out


def _straight(line: LineString, s: np.ndarray, closed: bool, keepout: float) -> np.ndarray:
    """For arc-length samples `s` along `line`: False within `keepout` of a bend."""
    length = line.length
    if closed:
        ahead, behind = np.mod(s + 0.4, length), np.mod(s - 0.4, length)
    else:
        ahead, behind = np.minimum(s + 0.4, length), np.maximum(s - 0.4, 0.0)
    p = shapely.get_coordinates(shapely.line_interpolate_point(line, s))
    pa = shapely.get_coordinates(shapely.line_interpolate_point(line, ahead))
    pb = shapely.get_coordinates(shapely.line_interpolate_point(line, behind))
    h1 = np.arctan2(p[:, 1] - pb[:, 1], p[:, 0] - pb[:, 0])
    h2 = np.arctan2(pa[:, 1] - p[:, 1], pa[:, 0] - p[:, 0])
    bend = np.abs(np.angle(np.exp(1j * (h2 - h1)))) > math.radians(20.0)
    if not bend.any():
        return np.ones(len(s), dtype=bool)
    near = np.zeros(len(s), dtype=bool)
    for sb in s[bend]:
        d = np.abs(s - sb)
        if closed:
            d = np.minimum(d, length - d)
        near |= d <= keepout
    return ~near


def _parts(geom: BaseGeometry) -> list[LineString]:
    """The line pieces of an intersection, with touching pieces merged."""
    if geom.is_empty:
        return []
    lines = [g for g in shapely.get_parts(geom) if g.geom_type in ("LineString", "LinearRing")]
    if len(lines) > 1:
        merged = shapely.line_merge(shapely.MultiLineString(lines))
        lines = [g for g in shapely.get_parts(merged)]
    return [LineString(g.coords) for g in lines]


def _substring(line: LineString, a: float, b: float, closed: bool) -> np.ndarray:
    """Points of `line` from arc length a to b (a ring wraps round), every ~SAMPLE m."""
    length = line.length
    n = max(2, int(math.ceil((b - a) / SAMPLE)) + 1)
    s = np.linspace(a, b, n)
    s = np.mod(s, length) if closed else np.clip(s, 0.0, length)
    return shapely.get_coordinates(shapely.line_interpolate_point(line, s))


def side_passes(
    grid: OccupancyGrid,
    need: np.ndarray,
    offsets: Sequence[float],
    *,
    region: BaseGeometry | None = None,
    band: float = 0.24,
    extend: float = 0.39,
    min_side: float = 0.3,
    end_clearance: float = 0.45,
    island_gap: float = 0.41,
    islands_only: bool = False,
    free: BaseGeometry | None = None,
) -> list[EdgePass]:
    """Straight runs beside every side of the free floor's boundary, and of the convex hull
    of each island of things closer together than `island_gap` (`island_hulls`: a chair and
    the table's legs beside it), at each of `offsets` (m).

    Each side of the (slightly simplified) boundary at least `min_side` long, walls and
    furniture alike, gives a line parallel to it at offset d on the free side, running past the
    side's ends into any corner and clipped to where the robot's centre keeps d from everything
    (so a run stops where something stands in its way, and a corridor narrower than 2 d has
    none), and cut back where something stands ahead so the centre keeps `end_clearance`
    from it. Of the pieces alongside the side, the stretches whose band (+- `band` / 2) still
    has `need`ed cells are kept, extended by `extend` (the nozzle trails) within the piece.
    Unlike `edge_passes` nothing is rounded off, so a recess or a gap between two pieces of
    furniture gets its runs as long as the robot fits; and the legs of a chair, each too small
    to have a side, have their hull's (only those with `islands_only`).
    """
    free = free_space_of(grid) if free is None else free
    outline = free.simplify(0.5 * grid.resolution)
    # each ring with the region it bounds and whether the free floor lies inside it
    rings = [
        (ring, poly, True)
        for poly in ([] if islands_only else shapely.get_parts(outline))
        for ring in [poly.exterior, *poly.interiors]
    ]
    rings += [(hull.exterior, hull, False) for hull in island_hulls(free, island_gap)]
    out: list[EdgePass] = []
    for d in offsets:
        allowed = _centre_room(free, d)
        if allowed.is_empty:
            continue
        for ring, poly, inside in rings:
            xy = np.asarray(ring.coords)
            for a, b in zip(xy[:-1], xy[1:], strict=True):
                length = float(np.hypot(*(b - a)))
                if length < min_side:
                    continue
                t = (b - a) / length
                n = np.array([-t[1], t[0]])
                mid = 0.5 * (a + b)
                if poly.contains(shapely.Point(*(mid + 0.02 * n))) != inside:
                    n = -n  # the free side
                reach = d + 0.6
                line = LineString([a + d * n - reach * t, b + d * n + reach * t])
                for part in _clipped(line, allowed, max(end_clearance - d, 0.0), region):
                    out.extend(_side_runs(part, a, t, length, need, grid, band, extend))
    return out


def island_hulls(free: BaseGeometry, gap: float) -> list[BaseGeometry]:
    """Convex hulls of the islands in the free floor: obstacles standing free of the walls
    (the holes of `free`), grouped where they stand closer than `gap` (m: the chassis' width,
    which nothing passes between), for groups of at least two (a chair's legs; one box has
    its own sides). A gap that is not a finite number >= 0 raises ValueError."""
    if not (math.isfinite(gap) and gap >= 0):
        raise ValueError(f"gap must be a finite number >= 0, got {gap}")
    holes = [
        shapely.Polygon(ring)
        for poly in shapely.get_parts(free)
        for ring in poly.interiors
    ]
    if len(holes) < 2:
        return []
    grown = shapely.get_parts(shapely.union_all([h.buffer(0.5 * gap) for h in holes]))
    out = []
    for group in grown:
        members = [h for h in holes if group.contains(h.representative_point())]
        if len(members) >= 2:
            out.append(shapely.union_all(members).convex_hull)
    return out


def _centre_room(free: BaseGeometry, offset: float) -> BaseGeometry:
    """Where the robot's centre may be to keep `offset` m from everything outside `free`
    (5 mm to spare, for an edge that lies on a grid line)."""
    return free.buffer(-(offset - 0.005), quad_segs=8)


def _clipped(
    line: LineString,
    allowed: BaseGeometry,
    gap: float,
    region: BaseGeometry | None,
    marked: tuple[BaseGeometry, float] | None = None,
) -> Iterator[LineString]:
    """The pieces of a straight run's `line` where the robot's centre may be (`allowed`), each
    cut back by `gap` where something stopped it (`_short_of_ends`; `marked`: where only a
    bump mark did), within `region`."""
    for piece in _parts(line.intersection(allowed)):
        piece = _short_of_ends(piece, line, gap, marked)
        if piece is not None:
            yield from ([piece] if region is None else _parts(piece.intersection(region)))


def _short_of_ends(
    piece: LineString,
    line: LineString,
    gap: float,
    marked: tuple[BaseGeometry, float] | None = None,
) -> LineString | None:
    """`piece` of `line` cut back by `gap` at each end where something stopped it (not at the
    line's own ends): the robot's centre then keeps `end_clearance` from what stands ahead, room
    to leave the run at a slant. With `marked` (where the centre may be on the map without
    the robot's bump marks, and a gap), an end that only a bump mark stopped, the line going on
    there on that map, is cut back by that gap instead."""
    a = line.project(shapely.Point(piece.coords[0]))
    b = line.project(shapely.Point(piece.coords[-1]))
    lo, hi = min(a, b), max(a, b)

    def cut(beyond: float) -> float:
        beyond = min(max(beyond, 0.0), line.length)
        if marked is not None and marked[0].contains(line.interpolate(beyond)):
            return marked[1]
        return gap

    if lo > 1e-6:
        lo += cut(lo - PAST_END)
    if hi < line.length - 1e-6:
        hi -= cut(hi + PAST_END)
    if hi - lo < MIN_RUN:
        return None
    return shapely.ops.substring(line, lo, hi)


def _side_runs(
    part: LineString,
    a: np.ndarray,
    t: np.ndarray,
    length: float,
    need: np.ndarray,
    grid: OccupancyGrid,
    band: float,
    extend: float,
) -> list[EdgePass]:
    """The needed stretches of one clipped piece of a side's run (`side_passes`)."""
    if part.length < MIN_RUN:
        return []
    ends = shapely.get_coordinates(part)
    proj = (ends - a) @ t
    if proj.max() < 0.0 or proj.min() > length:
        return []  # a piece beyond the side's ends: another side's
    s, flags = _band_needed(part, need, grid, band / 2)
    return [
        EdgePass(_substring(part, max(lo - extend, 0.0), min(hi + extend, part.length), False))
        for lo, hi in _runs(flags, s, MERGE_GAP, MIN_RUN)
    ]


def wall_runs(
    grid: OccupancyGrid,
    need: np.ndarray,
    faces: Sequence[Face],
    offset: float,
    *,
    region: BaseGeometry | None = None,
    band: Sequence[float] = (0.08, 0.12, 0.16, 0.2),
    extend: float = 0.39,
    end_clearance: float = 0.45,
    min_run: float = 0.5,
    free: BaseGeometry | None = None,
    known_free: BaseGeometry | None = None,
    marked_end_clearance: float | None = None,
) -> list[WallRun]:
    """Straight runs `offset` m off each of `faces` (the room's walls, `room_faces`, and the
    sides of its box furniture, `furniture_faces`; off the face's edge on the map), where the
    robot's centre keeps that far from everything on the map, cut back where something stands
    ahead so the centre keeps `end_clearance` from it (as `side_passes`); past a face's ends
    the run goes on as far as the floor lets it, for the trailing nozzle. Of each, the
    stretches at least `min_run` long where the band between it and the face (the cells
    `band` m off it, alongside it) still has `need`ed cells the nozzle can get to (`extend` m
    in from the piece's ends: it trails) are kept, extended by `extend` within the piece.

    The run keeps only a couple of centimetres between chassis and face, which the pose after
    a wall fix allows (the across-face coordinate and the heading to about a centimetre and a
    tenth of a degree, bench/coverage.py) and no other pose does: the controller fixes its pose
    against the face first. With `known_free` (the free floor of the known map, without the
    robot's bump marks) and `marked_end_clearance`, a run that only a bump mark stops keeps
    that much from it instead: a mark lies where a contact was guessed to be, and the wagon
    swinging round at the run's end needs room the map cannot vouch for there. An offset that
    is not positive raises ValueError, and so does one of the two without the other."""
    if not (math.isfinite(offset) and offset > 0):
        raise ValueError(f"offset must be a finite number > 0, got {offset}")
    if (known_free is None) != (marked_end_clearance is None):
        raise ValueError("known_free and marked_end_clearance go together: give both or neither")
    free = free_space_of(grid) if free is None else free
    allowed = _centre_room(free, offset)
    if allowed.is_empty:
        return []
    marked = None
    if known_free is not None and marked_end_clearance is not None:
        marked = (_centre_room(known_free, offset), max(marked_end_clearance - offset, 0.0))
    out: list[WallRun] = []
    for face in faces:
        n = face.inward
        along = np.array([1.0, 0.0]) if face.axis == 1 else np.array([0.0, 1.0])
        reach = offset + 0.6  # past the face's ends, as far as the floor lets it
        # from the face's edge on the map: a face off the grid's lines lies up to a cell
        # further out there (a cell is occupied if any of it is)
        k = (face.value - grid.origin[face.axis]) / grid.resolution
        k = math.floor(k + 1e-6) if n[face.axis] < 0 else math.ceil(k - 1e-6)
        base = np.zeros(2)
        base[face.axis] = grid.origin[face.axis] + k * grid.resolution + offset * n[face.axis]
        line = LineString([base + (face.lo - reach) * along, base + (face.hi + reach) * along])
        for part in _clipped(line, allowed, max(end_clearance - offset, 0.0), region, marked):
            if part.length < MIN_RUN:
                continue
            s = np.linspace(0.0, part.length, max(2, int(math.ceil(part.length / SAMPLE)) + 1))
            pts = shapely.get_coordinates(shapely.line_interpolate_point(part, s))
            # the nozzle trails `extend` behind: it sweeps the band only that far in from
            # the piece's ends, whichever way the run is driven; and only the band
            # alongside the face is its own
            beside = (pts @ along >= face.lo) & (pts @ along <= face.hi)
            flags = (s >= extend) & (s <= part.length - extend) & beside
            wanted = np.zeros(len(s), dtype=bool)
            for off in band:
                wanted |= _needed(need, grid, pts - (offset - off) * n)
            for lo, hi in _runs(flags & wanted, s, MERGE_GAP, min_run):
                a, b = max(lo - extend, 0.0), min(hi + extend, part.length)
                path = _substring(part, a, b, False)
                out.append(WallRun(path, face=face))
    return out


def still_needed(path: np.ndarray, need: np.ndarray, grid: OccupancyGrid, band: float) -> float:
    """Length (m) along a pass whose band (+- `band` / 2) still has `need`ed cells."""
    line = LineString(path)
    if line.length < 1e-9:
        return 0.0
    _, flags = _band_needed(line, need, grid, band / 2)
    return float(flags.mean()) * line.length


def band_area(
    paths: Sequence[np.ndarray], need: np.ndarray, grid: OccupancyGrid, band: float
) -> float:
    """Area (m²) of `need`ed cells whose centres lie within `band` / 2 of any of `paths` (the
    floor a pass would sweep that is still to sweep)."""
    lines = [np.asarray(p, dtype=float) for p in paths]
    lines = [p for p in lines if len(p) >= 2]
    if not lines:
        return 0.0
    rows, cols = np.nonzero(need)
    x, y = grid.cell_to_world(rows, cols)
    area = shapely.MultiLineString(lines).buffer(band / 2)
    return float(shapely.contains_xy(area, x, y).sum()) * grid.resolution**2


# ----------------------------------------------------------------------------- cells
def lane_cells(
    grid: OccupancyGrid,
    need: np.ndarray,
    rect: Sequence[float],
    *,
    lane_width: float = 0.165,
    lane_margin: float = 0.28,
    lane_side: float = 0.38,
    extend: float = 0.39,
    start_extend: float | None = None,
    axis: int | None = None,
    free: BaseGeometry | None = None,
) -> list[Cell]:
    """Boustrophedon cells of lanes over the `need`ed part of `rect` (x0, y0, x1, y1).

    Lanes run along `axis` (0: x, 1: y; default the rectangle's longer side), one
    `lane_width` apart and `lane_width` / 2 inside its edges; each is clipped to where the robot
    can turn in place at its ends (`lane_margin` from the map's obstacles) and to where nothing
    stands within `lane_side` beside it (turning in place between lanes swings the towed wagon
    out sideways by about a third of a metre), then trimmed to the stretches whose lane band
    still has `need`ed cells. Stretches of consecutive lanes that overlap one
    to one are a cell (the decomposition's connectivity test); each lane of a cell is extended
    by `extend` where it ends (the nozzle trails) and `start_extend` (default: `extend`, so a
    lane starts where its neighbour ended) where it starts, within its free interval.
    """
    start_extend = extend if start_extend is None else start_extend
    x0, y0, x1, y1 = (float(v) for v in rect)
    xlo, xhi, ylo, yhi = min(x0, x1), max(x0, x1), min(y0, y1), max(y0, y1)
    if axis is None:
        axis = 0 if (xhi - xlo) >= (yhi - ylo) else 1
    free = free_space_of(grid) if free is None else free
    allowed = free.buffer(-lane_margin, quad_segs=8)
    a_lo, a_hi = (xlo, xhi) if axis == 0 else (ylo, yhi)
    c_lo, c_hi = (ylo, yhi) if axis == 0 else (xlo, xhi)
    span = c_hi - c_lo
    n = max(1, math.ceil(span / lane_width - 1e-9))
    if n == 1:
        offsets = np.array([0.5 * (c_lo + c_hi)])
    else:
        offsets = c_lo + lane_width / 2 + np.arange(n) * (span - lane_width) / (n - 1)
    spacing = span / n if n > 1 else lane_width

    def point(s: float, off: float) -> tuple[float, float]:
        return (s, off) if axis == 0 else (off, s)

    # per lane: (offset, [(need_lo, need_hi, free_lo, free_hi), ...]) along the axis
    lanes: list[tuple[float, list[tuple[float, float, float, float]]]] = []
    for off in offsets:
        line = LineString([point(a_lo - extend, off), point(a_hi + extend, off)])
        stretches = []
        for f_lo, f_hi in _side_free(
            line_intervals(line.intersection(allowed), axis), off, axis, grid, lane_side
        ):
            lo, hi = max(f_lo, a_lo), min(f_hi, a_hi)
            if hi - lo < 1e-6:
                continue
            seg = LineString([point(lo, off), point(hi, off)])
            s, flags = _band_needed(seg, need, grid, 0.5 * spacing)
            for r_lo, r_hi in _runs(flags, s, MERGE_GAP, 0.0):
                stretches.append((lo + r_lo, lo + r_hi, f_lo, f_hi))
        stretches = [st for st in stretches if st[1] - st[0] >= 0.5 * MIN_RUN]
        lanes.append((float(off), stretches))

    # connectivity: consecutive non-empty lanes, stretches overlapping one to one
    cells: list[list[tuple[float, tuple[float, float, float, float]]]] = []
    open_cells: list[int] = []  # indices into `cells` extendable by the next lane
    last_off: float | None = None
    for off, stretches in lanes:
        if not stretches:
            continue
        if last_off is not None and abs(off - last_off) > 2.5 * spacing:
            open_cells = []
        last_off = off
        links = [
            [j for j, st in enumerate(stretches) if _overlap(cells[c][-1][1], st)]
            for c in open_cells
        ]
        claimed = [sum(j in lk for lk in links) for j in range(len(stretches))]
        new_open = []
        for j, st in enumerate(stretches):
            owners = [open_cells[i] for i, lk in enumerate(links) if j in lk]
            if (
                len(owners) == 1
                and claimed[j] == 1
                and len(links[open_cells.index(owners[0])]) == 1
            ):
                cells[owners[0]].append((off, st))
                new_open.append(owners[0])
            else:
                cells.append([(off, st)])
                new_open.append(len(cells) - 1)
        open_cells = new_open

    return [
        Cell(tuple((off, *st) for off, st in members), axis, extend, start_extend)
        for members in cells
    ]


def _side_free(
    intervals: list[tuple[float, float]],
    off: float,
    axis: int,
    grid: OccupancyGrid,
    side: float,
    passage: float = 0.25,
    end_zone: float = 0.75,
) -> list[tuple[float, float]]:
    """The parts of a lane's free intervals the robot can drive and turn at the ends of.

    Along the lane the map must be free `passage` m either side (the robot passes between
    table legs); over the last `end_zone` m before each end, `side` m either side (it turns in
    place there, and the towed wagon swings out sideways).
    """
    out = []
    res = 0.5 * grid.resolution

    def blocked(s: np.ndarray, half: float) -> np.ndarray:
        flags = np.zeros(len(s), dtype=bool)
        for k in np.linspace(-half, half, max(3, int(math.ceil(2 * half / res)))):
            pts = np.stack([s, np.full_like(s, off + k)], axis=1)
            flags |= ~_needed(~grid.occupied, grid, pts if axis == 0 else pts[:, ::-1])
        return flags

    for lo, hi in intervals:
        s = np.linspace(lo, hi, max(2, int(math.ceil((hi - lo) / SAMPLE)) + 1))
        narrow = blocked(s, side)
        for a, b in _runs(~blocked(s, passage), s - lo, 1.5 * SAMPLE, MIN_RUN):
            a, b = lo + a, lo + b
            inside = np.flatnonzero((s >= a - 1e-9) & (s <= b + 1e-9))
            ss, nn = s[inside], narrow[inside]
            # the last point of each end whose end zone is clear
            ok_end = [
                j for j in range(len(ss)) if not nn[(ss >= ss[j] - end_zone) & (ss <= ss[j])].any()
            ]
            ok_start = [
                j for j in range(len(ss)) if not nn[(ss <= ss[j] + end_zone) & (ss >= ss[j])].any()
            ]
            if not ok_end or not ok_start:
                continue
            new_a, new_b = ss[min(ok_start)], ss[max(ok_end)]
            if new_b - new_a >= MIN_RUN:
                out.append((float(new_a), float(new_b)))
    return out


def _overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Whether two stretches (need_lo, need_hi, ...) overlap along the lane axis."""
    return min(a[1], b[1]) - max(a[0], b[0]) > -0.05


# ----------------------------------------------------------------------------- order
def entry_exit(variant: np.ndarray | tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Where a pass variant starts and ends."""
    if isinstance(variant, tuple):
        return variant[0][0], variant[-1][1]
    return variant[0], variant[-1]


def order_passes(
    passes: Sequence[Pass],
    start: Sequence[float],
    avoid: Sequence[Sequence[float]] = (),
    avoid_radius: float = 0.3,
    carry_on: np.ndarray | None = None,
    carry_on_reach: float = 2.0,
) -> list[tuple[Pass, np.ndarray | tuple[np.ndarray, ...]]]:
    """Greedy order: from `start`, always the pass (and way of driving it) whose entry is
    nearest to where the previous one ended. Ways of driving a pass that enter it within
    `avoid_radius` of a point in `avoid` (where the robot could not turn in) are not used; a
    pass with no other way is left out. Returns (pass, variant) pairs.

    With a `carry_on` lane (the next lane of a cell whose lane ran into something new), the
    first pass is the cell that carries on with it on the robot's side of what it found, where
    there is one: the way of driving a cell whose first lane runs along the `carry_on` lane's
    heading and is entered within `carry_on_reach` of `start`, not beyond it (the nearest
    such). The nearest-first order alone would as soon take the robot round to the cell's
    piece beyond the find, and the pieces back on this side later, one by one."""
    blocked = np.asarray(avoid, dtype=float).reshape(-1, 2)

    def usable(v: np.ndarray | tuple[np.ndarray, ...]) -> bool:
        a, _ = entry_exit(v)
        return not len(blocked) or bool(np.min(np.hypot(*(blocked - a).T)) > avoid_radius)

    left = [(p, [v for v in p.variants() if usable(v)]) for p in passes]
    left = [(p, vs) for p, vs in left if vs]
    here = np.asarray(start, dtype=float)
    out = []
    first = None if carry_on is None else _carrying_on(left, carry_on, here, carry_on_reach)
    if first is not None:
        out.append((left.pop(first[0])[0], first[1]))
        here = entry_exit(first[1])[1]
    while left:
        best = None
        for i, (_, variants) in enumerate(left):
            for v in variants:
                a, _ = entry_exit(v)
                d = float(np.hypot(*(a - here)))
                if best is None or d < best[0]:
                    best = (d, i, v)
        assert best is not None
        _, i, v = best
        out.append((left.pop(i)[0], v))
        here = entry_exit(v)[1]
    return out


def _carrying_on(
    left: list[tuple[Pass, list[Any]]], lane: np.ndarray, start: np.ndarray, reach: float
) -> tuple[int, tuple[np.ndarray, ...]] | None:
    """(index in `left`, variant) of the cell that carries on with `lane` (`order_passes`)."""
    lane = np.asarray(lane, dtype=float)
    u = (lane[1] - lane[0]) / max(float(np.hypot(*(lane[1] - lane[0]))), 1e-9)
    best: tuple[float, int, tuple[np.ndarray, ...]] | None = None
    for i, (p, variants) in enumerate(left):
        if not isinstance(p, Cell):
            continue
        for v in variants:
            a, b = v[0]
            if float(np.dot(b - a, u)) <= 0.0 or float(np.dot(a - start, u)) < -CARRY_ON_BEHIND:
                continue  # driven the other way, or entered beyond what the lane ran into
            d = float(np.hypot(*(a - start)))
            if d <= reach and (best is None or d < best[0]):
                best = (d, i, v)
    return None if best is None else (best[1], best[2])


def target_region(rect: Sequence[float], grow: float) -> BaseGeometry:
    """The rectangle (x0, y0, x1, y1) grown by `grow` (m), as a shapely polygon."""
    x0, y0, x1, y1 = (float(v) for v in rect)
    return box(min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)).buffer(grow, join_style="mitre")
