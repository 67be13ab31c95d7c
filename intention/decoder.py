"""Online token-passing Viterbi with dynamic garbage collection (§3.2.2, Fig. 4, Eq. 11–12),
in log space, vectorised over all states of lambda_net.

Per observation o_t (Fig. 4):

1. For every emitting state k: log b_k(o_t) (Eq. 1) and the Mahalanobis distance r_k(o_t)
   (Eq. 12, over (x, y)); psi* = psi of the state with the smallest r (Eq. 11).
2. Pass tokens: k -> k with a_kk b_k, (k - 1) -> k with a_{k-1,k} b_k; s00 -> s00 and s00 -> s_p0
   with a = 1/(P+1) times psi*; the last state -> s_pe and s_pe -> s00 (a = 1) times psi*, so one
   program may follow another. Each state keeps its best incoming token (max, Viterbi).
3. Normalise so that the tokens sum to 1 (log-sum-exp), then floor each log token at `log_floor`
   (the paper's "underflow -> epsilon"): no token is ever -inf or NaN, and a state whose token
   has dropped to the floor can recover when observations fit it again.
4. q_t = argmax (ties go to the lower index, so s00 wins a tie with any s_p0).

Tokens start as 1 in s00 and epsilon elsewhere. Bad observations (NaN/inf, |x| or |y| above
`MAX_COORD`, theta outside (-pi, pi] unless `wrap_angles`) raise ValueError and leave the decoder
state unchanged.

Garbage side: s00 and the start states s_p0 carry only the dynamic garbage density (a start
state's token is a delayed copy of s00's), so an estimate in them has program None and they count
towards `garbage_score`; the end state s_pe is reached from program p's last state, so it counts
for p (with nothing left to suggest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cye.types import Pose, Primitive

from .densities import MAX_COORD
from .network import KIND_END, KIND_GARBAGE, KIND_OFF, KIND_ON, KIND_START, Network

__all__ = ["DEFAULT_LOG_FLOOR", "IntentionDecoder", "IntentionEstimate", "Suggestion"]

#: Floor on normalised log tokens: log(1e-300), just above float64's underflow (Fig. 4's epsilon).
DEFAULT_LOG_FLOOR = math.log(1e-300)

_PHASE = {KIND_GARBAGE: "garbage", KIND_START: "start", KIND_ON: "on", KIND_OFF: "off",
          KIND_END: "end"}
_TWO_PI = 2.0 * math.pi
_EXP_CLIP = -700.0


@dataclass(frozen=True, slots=True)
class Suggestion:
    """What the user is most likely doing: `program` and its primitives from `next_action` on.

    `next_action` is the current action while it is ON, the following one while OFF (the action
    is done), n_actions at the end state; `remaining` = primitives[next_action:]; `score` is the
    program's aggregated token score.
    """

    program: int
    name: str
    next_action: int
    remaining: tuple[Primitive, ...]
    score: float


@dataclass(frozen=True, slots=True)
class IntentionEstimate:
    """The decoder's answer after observation `t` (0-based count of observations so far - 1).

    * `state`: q_t, global index of the most likely state; `program`: its program, or None on the
      garbage side (s00, start states); `action`: its action index (None for s00/start/end);
      `phase`: "garbage", "start", "on", "off" or "end".
    * `log_scores`, `state_scores`: normalised log tokens and tokens over all K states (read-only;
      tokens sum to 1 up to the epsilon floor).
    * `program_scores`: (P,) tokens summed over each program's emitting and end states;
      `garbage_score`: s00 plus all start states. Together they sum to ~1.
    * `suggestion`: the program of q_t with its remaining primitives, or None for garbage.
    """

    t: int
    state: int
    program: int | None
    action: int | None
    phase: str
    log_scores: np.ndarray
    state_scores: np.ndarray
    program_scores: np.ndarray
    garbage_score: float
    suggestion: Suggestion | None

    @property
    def is_garbage(self) -> bool:
        """True when no program explains the observations best (program is None)."""
        return self.program is None


class IntentionDecoder:
    """Online recogniser over a `Network`: call `update(pose)` once per observation (Fig. 4)."""

    def __init__(
        self,
        network: Network,
        *,
        log_floor: float = DEFAULT_LOG_FLOOR,
        wrap_angles: bool = False,
    ) -> None:
        if not isinstance(network, Network):
            raise TypeError("network must be a cye.intention.Network")
        if not (math.isfinite(log_floor) and log_floor < -math.log(network.n_states)):
            raise ValueError("log_floor must be finite and below log(1/K)")
        self.network = network
        self.log_floor = float(log_floor)
        self.wrap_angles = bool(wrap_angles)
        net = network
        self._starts = np.asarray(net.start_index)  # also where each program's block begins
        self._ends = np.asarray(net.end_index)
        self._log_self = np.asarray(net.log_self)
        # arc (k - 1) -> k for k >= 1; s_p0's predecessor is s00, not k - 1: filled in apart
        self._log_in_shift = np.asarray(net.log_in)[1:].copy()
        self._kind = np.asarray(net.state_kind)
        self._program = np.asarray(net.state_program)
        self._action = np.asarray(net.state_action)
        self.reset()

    def reset(self) -> None:
        """Initial tokens: 1 in s00, epsilon everywhere else (Fig. 4, Initialization)."""
        tok = np.full(self.network.n_states, self.log_floor)
        tok[0] = 0.0
        self._tok = tok
        self._t = -1

    @property
    def t(self) -> int:
        """Index of the last observation processed (-1 before the first)."""
        return self._t

    @property
    def log_tokens(self) -> np.ndarray:
        """A copy of the current normalised log tokens (K,)."""
        return self._tok.copy()

    def _observation(self, pose: Pose | ArrayLike) -> tuple[float, float, float]:
        if isinstance(pose, Pose):
            x, y, th = pose.x, pose.y, pose.theta
        else:
            try:
                arr = np.asarray(pose, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"a pose must be a Pose or (x, y, theta), got {pose!r}") from None
            if arr.shape != (3,):
                raise ValueError(f"a pose must have shape (3,) = (x, y, theta), got {arr.shape}")
            x, y, th = (float(v) for v in arr)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            raise ValueError(f"pose contains NaN or inf: ({x}, {y}, {th})")
        if abs(x) > MAX_COORD or abs(y) > MAX_COORD:
            raise ValueError(f"pose |x|, |y| must be <= {MAX_COORD:g} m: ({x}, {y})")
        if not (-math.pi < th <= math.pi):
            if not self.wrap_angles:
                raise ValueError(
                    f"pose theta must lie in (-pi, pi], got {th!r} (wrap it, e.g. with "
                    "cye.types.wrap_angle, or construct the decoder with wrap_angles=True)"
                )
            th = math.atan2(math.sin(th), math.cos(th))
            if th <= -math.pi:
                th = math.pi
        return x, y, th

    def log_densities(self, pose: Pose | ArrayLike) -> tuple[np.ndarray, float]:
        """(emis, log psi*) for one observation: emis (K,) is log b_k(o_t) for emitting states
        (Eq. 1) and log psi* (Eq. 11 of the state nearest by Eq. 12) elsewhere."""
        x, y, th = self._observation(pose)
        return self._emissions(x, y, th)

    def _emissions(self, x: float, y: float, th: float) -> tuple[np.ndarray, float]:
        net = self.network
        ox, oy = x - net._origin[0], y - net._origin[1]
        q = net._F @ np.array([ox * ox, ox * oy, oy * oy, ox, oy, 1.0])  # Eq. 4 / Eq. 12 forms
        log_psi = float(net._log_psi[int(np.argmin(q))])  # Eq. 11 at min r (Eq. 12)
        logb = net._log_norm - 0.5 * q  # Eq. 4
        n1 = net._n_reg1
        if n1:  # Eq. 9, sigma^2 <= pi
            d = np.abs(th - net._mu1)
            d = np.minimum(d, _TWO_PI - d)
            logb[:n1] += net._c1 - net._h1 * (d * d)
        if n1 < len(logb):  # Eq. 9, sigma^2 > pi
            c = np.cos(th - net._mu2)
            b = net._beta
            logb[n1:] += np.log(b[:, 0] + c * (b[:, 1] + c * (b[:, 2] + c * b[:, 3])))
        emis = np.full(net.n_states, log_psi)
        emis[net._dens_to_global] = logb
        return emis, log_psi

    def update(self, pose: Pose | ArrayLike) -> IntentionEstimate:
        """Process one observation o_t = (x, y, theta) and return the estimate (Fig. 4).

        Raises ValueError (decoder state unchanged) for a bad pose, see the module doc.
        """
        x, y, th = self._observation(pose)
        emis, log_psi = self._emissions(x, y, th)
        tok = self._tok
        net = self.network
        la00 = net.log_a00
        new = tok + self._log_self  # recurring arcs k -> k
        inn = np.empty_like(tok)
        inn[0] = -np.inf
        np.add(tok[:-1], self._log_in_shift, out=inn[1:])  # (k - 1) -> k
        inn[self._starts] = tok[0] + la00  # s00 -> s_p0
        np.maximum(new, inn, out=new)
        new += emis
        # s00 <- s00 (a = 1/(P+1)) and s00 <- s_pe (a = 1), both with psi*
        new[0] = max(tok[0] + la00, float(tok[self._ends].max())) + log_psi
        m = float(new.max())
        p = new - m
        # keep exp() out of float64's subnormal range (slow on x86): terms below e^-700 are
        # negligible in the sum and are floored in log space below anyway
        np.maximum(p, _EXP_CLIP, out=p)
        np.exp(p, out=p)
        s = float(p.sum())
        lse = m + math.log(s)
        if not math.isfinite(lse):  # cannot happen for validated poses; never commit NaN
            raise FloatingPointError("non-finite token normalisation; decoder state unchanged")
        new -= lse
        p /= s
        np.maximum(new, self.log_floor, out=new)
        self._tok = new
        self._t += 1
        return self._estimate(new, p)

    def _estimate(self, log_tok: np.ndarray, p: np.ndarray) -> IntentionEstimate:
        net = self.network
        k = int(np.argmax(log_tok))
        kind = int(self._kind[k])
        block = np.add.reduceat(p, self._starts)  # sums over [s_p0 .. s_pe]
        start_p = p[self._starts]
        program_scores = block - start_p
        garbage = float(p[0] + start_p.sum())
        program = None if kind in (KIND_GARBAGE, KIND_START) else int(self._program[k])
        action = int(self._action[k]) if kind in (KIND_ON, KIND_OFF) else None
        suggestion = None
        if program is not None:
            model = net.models[program]
            if kind == KIND_END:
                nxt = model.n_actions
            else:
                nxt = action if kind == KIND_ON else action + 1  # type: ignore[operator]
            suggestion = Suggestion(program, model.name, nxt, model.primitives[nxt:],
                                    float(program_scores[program]))
        log_tok = log_tok.view()
        log_tok.setflags(write=False)
        p.setflags(write=False)
        program_scores.setflags(write=False)
        return IntentionEstimate(
            t=self._t, state=k, program=program, action=action, phase=_PHASE[kind],
            log_scores=log_tok, state_scores=p, program_scores=program_scores,
            garbage_score=garbage, suggestion=suggestion,
        )

    def run(self, poses: ArrayLike) -> list[IntentionEstimate]:
        """`update` over a (T, 3) array of observations, in order; returns the T estimates.

        A bad pose raises as in `update`; the observations before it stay applied.
        """
        arr = np.asarray(poses, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"poses must have shape (T, 3), got {arr.shape}")
        return [self.update(o) for o in arr]
