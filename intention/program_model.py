"""lambda_p: the left-right CDHMM of one recorded program (§3.2.1, Fig. 2, Eq. 10) and its model
update (§3.2.3, Eq. 13–15).

Input format
------------
An *execution* of a program with n actions is a sequence of n pairs ``(on, off)``, one per action
phi^{p,a}, in program order: ``on`` is the (T_on, 3) array of poses (x, y, theta) observed while the
action executes (tau^{p,a_ON}), ``off`` the (T_off, 3) array observed after it and before the next
action starts (tau^{p,a_OFF}). Either may be empty (shape (0, 3)). A recorder that labels a pose
stream frame by frame can convert with `segments_from_labels`.

Topology (why not the paper's chain)
------------------------------------
The paper's chain has one state per action: the recurring arc s_a -> s_a carries the ON
observations and the single transition arc s_a -> s_{a+1} the OFF ones. A left-right path takes
that arc once, so it can explain one OFF frame, not a span of them (a robot waiting at a via-point
for the next command produces many). We therefore give each action an ON state and, when any
execution had OFF frames for it, an OFF state, each with its own self-loop and density b (the
density of a state is shared by its self-loop and by the arc entering it):

    s_p0 -> ON_1 -> OFF_1 -> ON_2 -> OFF_2 -> ... -> ON_n -> OFF_n -> s_pe  (-> s00 in lambda_net)

An action without ON (or OFF) frames in every execution gets no ON (or OFF) state. s_p0 and s_pe
are the paper's start and end states; they carry no density of their own (in lambda_net the arcs
into them take the dynamic garbage value psi, Fig. 4).

Sub-states of long actions (``state_frames``)
---------------------------------------------
One Gaussian per action (Fig. 2) summarises a whole Goto or AreaCoverage by one ellipse: a Goto
round a table becomes an ellipse over half the room with a bimodal heading, an AreaCoverage a
blob with a uniform heading, and any motion inside them is "explained" by the program. By
default (``state_frames=STATE_FRAMES``, 10 frames = 2 s at 5 Hz) the ON span of action a is
therefore split in time into ``parts[a] = max(1, round(mean ON length / state_frames))``
consecutive sub-states ON_a.0 -> ON_a.1 -> ..., each execution's ON frames cut into that many
equal-count pieces (``np.array_split``), so the sub-states of different executions cover the
same fraction of the action. ``parts`` is fixed when the model is built and reused by `update`.
Measured on the §4.2 set (scripts/plan_recognition.py, 20 random env trajectories, abandon arcs
off in both): 79.9 % -> 93.7 % of random-trajectory frames garbage, training executions
98.5 -> 99.1 % of frames correct, and after leaving lambda_2 in test 2 garbage wins back after
11 instead of 36 frames. The price: a program is recognised from its beginning (its first
sub-states), not from anywhere along its first action, and K grows (~4.5 states per action
instead of ~2 on the benchmark's generated programs).
``state_frames=None`` gives the paper's one ON state per action.

Transitions (Eq. 10, per state)
-------------------------------
Eq. 10 sets a_ij to the ratio of the numbers of observations on the recurring and on the
transition arc. Applied to each state k of our chain, pooled over the executions that visited it:
of its N_k frames, N_k - E_k are followed by a frame in the same state (recurring arc) and E_k by
the first frame of the next state (transition arc, E_k = number of executions), so

    a_kk = (N_k - E_k) / N_k,      a_k,k+1 = E_k / N_k,

clipped to [a_min, 1 - a_min] (default 0.01) so a state of one frame can still be stayed in.
The expected occupancy of ON_a (its sub-states summed) against OFF_a over action a then equals
the paper's Eq. 10 split |ON| / (|ON| + |OFF|) : |OFF| / (|ON| + |OFF|), which
`ProgramModel.eq10_split` gives literally.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cye.types import PRIMITIVE_TYPES, Primitive

from .densities import (
    POS_FLOOR,
    SIGMA_THETA_FLOOR,
    Density,
    SegmentStats,
    as_poses,
)

__all__ = [
    "A_MIN",
    "STATE_FRAMES",
    "OFF",
    "ON",
    "Execution",
    "ProgramModel",
    "Segment",
    "StateModel",
    "eq10",
    "segments_from_labels",
]

ON = 0
OFF = 1
#: Floor (and 1 - ceiling) of the per-state self-loop probability.
A_MIN = 0.01
#: Default target length (frames) of one ON sub-state (see "Sub-states" in the module doc).
STATE_FRAMES = 10

Segment = tuple[ArrayLike, ArrayLike]
Execution = Sequence[Segment]


def eq10(n_on: float, n_off: float) -> tuple[float, float]:
    """The paper's Eq. 10 for one action: (a_ii, a_ij) = (|ON|, |OFF|) / (|ON| + |OFF|)."""
    total = n_on + n_off
    if total <= 0:
        raise ValueError("Eq. 10 needs at least one ON or OFF observation")
    return n_on / total, n_off / total


def segments_from_labels(
    poses: ArrayLike, action: ArrayLike, on: ArrayLike, n_actions: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convert a labelled pose stream into the per-action ``(on, off)`` execution format.

    `poses` (T, 3); `action` (T,) the index of the program action each frame belongs to (frames
    with a negative index, e.g. before the program starts, are dropped); `on` (T,) True while the
    action executes, False after it and before the next. Frames keep their order.
    """
    o = as_poses(poses)
    act = np.asarray(action)
    flag = np.asarray(on, dtype=bool)
    if act.shape != (len(o),) or flag.shape != (len(o),):
        raise ValueError("action and on must have shape (T,) matching poses")
    if not np.issubdtype(act.dtype, np.integer):
        raise ValueError("action must hold integer indices")
    if np.any(act >= n_actions):
        raise ValueError(f"action index >= n_actions ({n_actions})")
    out = []
    for a in range(n_actions):
        sel = act == a
        out.append((o[sel & flag], o[sel & ~flag]))
    return out


@dataclass(frozen=True, slots=True)
class StateModel:
    """One emitting state of lambda_p: action index, phase (ON or OFF), its statistics, and
    for ON states the sub-state index `part` (0 .. parts[action] - 1; always 0 for OFF)."""

    action: int
    phase: int
    stats: SegmentStats
    part: int = 0

    @property
    def key(self) -> tuple[int, int, int]:
        """(action, phase, part): the state's place in the chain."""
        return (self.action, self.phase, self.part)


def _self_loop(n: float, segments: float, a_min: float) -> float:
    """a_kk = (N_k - E_k) / N_k (Eq. 10 per state), clipped to [a_min, 1 - a_min]."""
    return float(min(max(1.0 - segments / n, a_min), 1.0 - a_min))


def _check_primitives(primitives: Sequence[Primitive]) -> tuple[Primitive, ...]:
    prims = tuple(primitives)
    if not prims:
        raise ValueError("a program needs at least one primitive (got an empty program)")
    for i, p in enumerate(prims):
        if not isinstance(p, PRIMITIVE_TYPES):
            raise TypeError(f"primitive {i} is not a cye.types primitive: {p!r}")
    return prims


def _execution_arrays(
    execution: Execution, n_actions: int, wrap_angles: bool
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Validated (on, off) pose arrays of one execution, one pair per action."""
    segs = list(execution)
    if len(segs) != n_actions:
        raise ValueError(
            f"an execution needs one (on, off) pair per action: {n_actions}, got {len(segs)}"
        )
    out = []
    for a, pair in enumerate(segs):
        if len(pair) != 2:
            raise ValueError(f"action {a}: expected an (on, off) pair of pose arrays")
        on, off = (as_poses(arr, wrap_angles=wrap_angles,
                            name=f"action {a} {'on' if ph == ON else 'off'} poses")
                   for ph, arr in ((ON, pair[0]), (OFF, pair[1])))
        out.append((on, off))
    return out


def _parts(executions: Sequence[list[tuple[np.ndarray, np.ndarray]]], n_actions: int,
           state_frames: int | None) -> tuple[int, ...]:
    """Sub-states per action: round(mean ON length / state_frames), at least 1."""
    if state_frames is None:
        return (1,) * n_actions
    out = []
    for a in range(n_actions):
        lens = [len(ex[a][0]) for ex in executions if len(ex[a][0])]
        mean = sum(lens) / len(lens) if lens else 0.0
        out.append(max(1, int(mean / state_frames + 0.5)))
    return tuple(out)


def _execution_stats(
    arrays: list[tuple[np.ndarray, np.ndarray]], parts: Sequence[int]
) -> dict[tuple[int, int, int], SegmentStats]:
    """SegmentStats of each non-empty (action, phase, part) segment of one execution; the ON
    frames of action a are cut into parts[a] consecutive equal-count pieces."""
    out: dict[tuple[int, int, int], SegmentStats] = {}
    for a, (on, off) in enumerate(arrays):
        for i, piece in enumerate(np.array_split(on, parts[a]) if len(on) else ()):
            if len(piece):
                out[(a, ON, i)] = SegmentStats.from_poses(piece)
        if len(off):
            out[(a, OFF, 0)] = SegmentStats.from_poses(off)
    return out


class ProgramModel:
    """lambda_p (Fig. 2): a program's primitives and its left-right chain of ON/OFF states.

    `parts[a]` is the number of ON sub-states of action a (module doc); by default the largest
    ON part index present + 1. Immutable; `update` returns a new model. Build with
    `from_executions`.
    """

    __slots__ = ("name", "primitives", "states", "parts", "pos_floor", "sigma_theta_floor",
                 "a_min")

    def __init__(
        self,
        primitives: Sequence[Primitive],
        states: Sequence[StateModel],
        *,
        name: str = "",
        pos_floor: float = POS_FLOOR,
        sigma_theta_floor: float = SIGMA_THETA_FLOOR,
        a_min: float = A_MIN,
        parts: Sequence[int] | None = None,
    ) -> None:
        self.primitives = _check_primitives(primitives)
        sts = tuple(states)
        if not sts:
            raise ValueError("a program model needs at least one state (no observations?)")
        keys = [s.key for s in sts]
        if keys != sorted(set(keys)):
            raise ValueError("states must be unique and in (action, phase, part) order")
        n = len(self.primitives)
        if parts is None:
            top = [0] * n
            for s in sts:
                if 0 <= s.action < n:
                    top[s.action] = max(top[s.action], s.part)
            parts = [t + 1 for t in top]
        self.parts = tuple(int(k) for k in parts)
        if len(self.parts) != n or min(self.parts) < 1:
            raise ValueError(f"parts must hold one count >= 1 per action ({n}), got {parts!r}")
        for s in sts:
            if not 0 <= s.action < n or s.phase not in (ON, OFF) or not (
                0 <= s.part < (self.parts[s.action] if s.phase == ON else 1)
            ):
                raise ValueError(f"bad state (action={s.action}, phase={s.phase}, "
                                 f"part={s.part})")
        if not (pos_floor > 0 and sigma_theta_floor > 0 and 0 < a_min < 0.5):
            raise ValueError("pos_floor and sigma_theta_floor must be > 0, a_min in (0, 0.5)")
        self.states = sts
        self.name = str(name)
        self.pos_floor = float(pos_floor)
        self.sigma_theta_floor = float(sigma_theta_floor)
        self.a_min = float(a_min)

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def from_executions(
        cls,
        primitives: Sequence[Primitive],
        executions: Sequence[Execution],
        *,
        name: str = "",
        pos_floor: float = POS_FLOOR,
        sigma_theta_floor: float = SIGMA_THETA_FLOOR,
        a_min: float = A_MIN,
        wrap_angles: bool = False,
        state_frames: int | None = STATE_FRAMES,
    ) -> ProgramModel:
        """Build lambda_p from one or more executions, statistics pooled (Eq. 2–10, Fig. 2).

        Pooling several executions gives exactly the statistics of all their samples together
        (per state). `state_frames` sets the ON sub-states (module doc; None: one per action).
        Raises ValueError for an empty program, no executions, a wrong number of (on, off)
        pairs, or no observation at all; bad poses raise as in `as_poses`.
        """
        prims = _check_primitives(primitives)
        if state_frames is not None and (isinstance(state_frames, bool)
                                         or not isinstance(state_frames, int)
                                         or state_frames < 1):
            raise ValueError(f"state_frames must be an int >= 1 or None, got {state_frames!r}")
        execs = [_execution_arrays(ex, len(prims), wrap_angles) for ex in executions]
        if not execs:
            raise ValueError("need at least one execution of the program")
        parts = _parts(execs, len(prims), state_frames)
        pooled: dict[tuple[int, int, int], SegmentStats] = {}
        for ex in execs:
            for key, st in _execution_stats(ex, parts).items():
                pooled[key] = pooled[key].merge(st) if key in pooled else st
        if not pooled:
            raise ValueError("the executions contain no observations")
        states = [StateModel(a, ph, pooled[(a, ph, i)], i) for (a, ph, i) in sorted(pooled)]
        return cls(
            prims, states, name=name, pos_floor=pos_floor,
            sigma_theta_floor=sigma_theta_floor, a_min=a_min, parts=parts,
        )

    def update(
        self, execution: Execution, *, decay: bool = True, wrap_angles: bool = False
    ) -> ProgramModel:
        """Model update (§3.2.3): merge one new execution's statistics, Eq. 13–15, no old samples.

        decay=True (the paper's n_old = n_new, the default) lets old statistics decay
        geometrically; decay=False pools (see `SegmentStats.merge`). The execution's ON spans
        are cut into the model's `parts`. A segment that is new (e.g. an OFF span where earlier
        executions had none) adds its state.
        """
        arrays = _execution_arrays(execution, len(self.primitives), wrap_angles)
        new = _execution_stats(arrays, self.parts)
        merged = {s.key: s.stats for s in self.states}
        for key, st in new.items():
            merged[key] = merged[key].merge(st, decay=decay) if key in merged else st
        states = [StateModel(a, ph, merged[(a, ph, i)], i) for (a, ph, i) in sorted(merged)]
        return ProgramModel(
            self.primitives, states, name=self.name, pos_floor=self.pos_floor,
            sigma_theta_floor=self.sigma_theta_floor, a_min=self.a_min, parts=self.parts,
        )

    # -- derived quantities ---------------------------------------------------------------------

    @property
    def n_actions(self) -> int:
        """Number of program actions (primitives)."""
        return len(self.primitives)

    @property
    def n_states(self) -> int:
        """Number of emitting (ON/OFF) states; lambda_p has two more (start, end)."""
        return len(self.states)

    def densities(self) -> list[Density]:
        """The regularised density b of each emitting state, in chain order (Eq. 1–9)."""
        return [s.stats.density(self.pos_floor, self.sigma_theta_floor) for s in self.states]

    def self_loops(self) -> np.ndarray:
        """a_kk of each emitting state (Eq. 10 per state); the exit arc has 1 - a_kk."""
        return np.array([_self_loop(s.stats.n, s.stats.segments, self.a_min) for s in self.states])

    def transition_matrix(self) -> np.ndarray:
        """Transitions over [s_p0, states..., s_pe] (left-right; s_pe's row, -> s00, is zero)."""
        k = self.n_states
        a = np.zeros((k + 2, k + 2))
        a[0, 1] = 1.0
        for i, aii in enumerate(self.self_loops(), start=1):
            a[i, i] = aii
            a[i, i + 1] = 1.0 - aii
        return a

    def eq10_split(self) -> list[tuple[float, float] | None]:
        """Per action, the paper's literal Eq. 10 (a_ii, a_ij) from mean ON and OFF frame counts.

        The mean is over the executions that visited each state (ON sub-states summed); None
        for an action without observations. It equals the expected ON : OFF occupancy of our
        two-state action.
        """
        n_on_a = [0.0] * self.n_actions
        n_off_a = [0.0] * self.n_actions
        for s in self.states:  # ON sub-states add up to the action's mean ON length
            (n_on_a if s.phase == ON else n_off_a)[s.action] += s.stats.n / s.stats.segments
        out: list[tuple[float, float] | None] = []
        for a in range(self.n_actions):
            n_on, n_off = n_on_a[a], n_off_a[a]
            out.append(eq10(n_on, n_off) if n_on + n_off > 0 else None)
        return out

    def remaining(self, action: int, phase: int) -> tuple[Primitive, ...]:
        """The primitives still to do in state (action, phase): from `action` on while ON, from
        the next action on while OFF (the action is done)."""
        start = action if phase == ON else action + 1
        return self.primitives[start:]

    def __repr__(self) -> str:
        kinds = ",".join(p.kind for p in self.primitives)
        return f"ProgramModel(name={self.name!r}, [{kinds}], states={self.n_states})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ProgramModel):
            return NotImplemented
        if (self.primitives, self.name, self.pos_floor, self.sigma_theta_floor, self.a_min,
                self.parts) != (other.primitives, other.name, other.pos_floor,
                                other.sigma_theta_floor, other.a_min, other.parts
        ) or len(self.states) != len(other.states):
            return False
        for s, o in zip(self.states, other.states, strict=True):
            a, b = s.stats, o.stats
            if s.key != o.key or (a.n, a.segments) != (b.n, b.segments):
                return False
            for x, y in ((a.mean, b.mean), (a.cov, b.cov), (a.resultant, b.resultant)):
                if not np.array_equal(x, y):
                    return False
        return True

    __hash__ = None  # type: ignore[assignment]

